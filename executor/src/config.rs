//! The executor's one configuration type: loop period, the acceleration and jerk limits (the
//! URDF gives positions and velocities, see [`crate::limits`]), the path tube, the gripper
//! handling and every divergence threshold.

use std::time::Duration;

/// Acceleration and jerk limit of one joint (rad/s², rad/s³, or m/s², m/s³).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointDynamics {
    /// Largest |acceleration|.
    pub acceleration: f64,
    /// Largest |jerk|.
    pub jerk: f64,
}

/// Gripper handling of grasp and release steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GripperConfig {
    /// Opening commanded to open a gripper (m). It must be the opening the plans were
    /// certified with for a free hand: the scene's `max_opening`, which the executor process
    /// takes from the scene ([`crate::node::Models::open_opening`]); the default is the PR2
    /// scene's.
    pub open: f64,
    /// Opening commanded to close a gripper on a grasp (m; below any object's width, the effort
    /// limit stops the fingers on the object).
    pub closed: f64,
    /// Effort limit of the command (N).
    pub effort: f64,
    /// Time given to the fingers after a command before the state is first judged (s). From
    /// then on the gripper is judged every cycle until it has a result: a closing gripper holds
    /// (holding, opening at least `empty_below`) or has closed on nothing (opening below
    /// `empty_below`); an opening one lets go and comes within `open_within` of `open`.
    pub settle_s: f64,
    /// A gripper whose opening is below this after closing has closed on nothing (m).
    pub empty_below: f64,
    /// An opening gripper counts as open within this of [`GripperConfig::open`] (m): the arm
    /// backs off only with the fingers as open as the planner certified the path for.
    pub open_within: f64,
    /// Longest time a gripper may take to reach a result after its command (s); past it the
    /// gripper is stuck and the executor faults ([`crate::Reason::GripperStuck`]): no new plan
    /// helps a gripper that does not move.
    pub timeout_s: f64,
}

/// Divergence thresholds, each with the reason it reports ([`crate::Reason`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MonitorConfig {
    /// Largest |measured - commanded| of any joint (rad or m) before it counts as tracking error.
    pub tracking_error: f64,
    /// Consecutive cycles above [`Self::tracking_error`] that make a divergence.
    pub tracking_cycles: u32,
    /// Largest distance of the chair estimate from the angles the plan commanded over the
    /// [`Self::chair_lag_s`] before the estimate's frame (rad).
    pub chair_error: f64,
    /// How far behind the command a chair that follows it may be seen (s), beyond the age the
    /// estimate states (its frame's, plus the time since it arrived): the camera's frame
    /// interval, the estimator's filtering and the plant's own lag. A fresh estimate is judged
    /// by its distance from the range of the chair angles commanded over this window before its
    /// frame, so a chair moving as commanded but seen late is not a divergence; a chair that
    /// does not move with the command (knocked, or slipping out of a grasp) leaves the range.
    pub chair_lag_s: f64,
    /// Consecutive cycles (with a fresh estimate) above [`Self::chair_error`] that make a
    /// divergence.
    pub chair_cycles: u32,
    /// Cycles without a new joint state after which the arms are stopped at once.
    pub joint_state_timeout_cycles: u32,
    /// Cycles a replan whose joint state is silent (a stop for [`Self::joint_state_timeout_cycles`]
    /// that ended before the stream came back) waits for it, the arms held at rest, before it
    /// gives up with `Fault` (`StaleJointState`): the request carries the measured joints. A
    /// scheduling hiccup of the robot's state stream (the simulator descheduled 16-36 ms on a
    /// busy machine) then costs a stop and a replan, not the task.
    pub joint_state_recovery_cycles: u32,
    /// A chair estimate older than this (its own age plus the time since it arrived, s), or
    /// flagged stale, is stale: no chair step starts on it.
    pub chair_max_age_s: f64,
    /// Cycles a chair step waits for a fresh estimate before it gives up and replans.
    pub chair_wait_cycles: u32,
    /// Cycles after a stop within which the measured joints must reach the held command
    /// (within half of `start_tolerance`) before the plan request is sent. Where they have
    /// not, but every measured planned joint is at rest (below [`Self::rest_velocity`]), the
    /// arm is held where it is instead (a blocked arm, an arm stalled against the chair): the
    /// command moves to the measured joints by a jerk-limited straight line, once per request,
    /// and waits this many cycles again. Otherwise `Fault` (`NotSettled`).
    pub settle_cycles: u32,
    /// A measured joint slower than this (rad/s or m/s) is at rest, for holding an arm that
    /// did not reach its command where it is ([`Self::settle_cycles`]).
    pub rest_velocity: f64,
    /// A plan request with nothing held waits for a fresh chair estimate whose published
    /// standard deviation is at most this (rad): the start's chair angle then comes from the
    /// estimate alone, and the plan is certified at that angle. The default, 1.5 mrad, puts
    /// the chair's points within 1 mm of where the plan has them at one standard deviation
    /// (0.672 m/rad on the project's chair, `planner::ChairDomain::chair_point_bound`), a
    /// third of the planner's 3 mm margin; the estimator's still-chair mean gets there in
    /// about half a second at rest in the project's scene, and an estimate of a few frames
    /// does not (5-6 mrad). A request whose grippers hold a link the chair joint moves does
    /// not wait: the planner takes the angle the grasps imply
    /// (`planner::node::NodeSettings::held_angle_window_rad`). One that holds only links the
    /// joint does not move (the chair's back, in the fold's first grasp) waits as one with
    /// nothing held.
    pub request_chair_std: f64,
    /// Cycles a plan request waits for such an estimate; past them it goes out with the
    /// freshest estimate there is (counted, [`crate::Executor::unsettled_requests`]): a chair
    /// seen less precisely is still planned for within the planner's margins, where holding
    /// the arms still forever would end the task.
    pub request_chair_wait_cycles: u32,
}

/// Everything the executor is configured with.
#[derive(Clone, Debug, PartialEq)]
pub struct ExecutorConfig {
    /// Control period (default 1 ms).
    pub period: Duration,
    /// Acceleration and jerk limits of every joint without an override.
    pub dynamics: JointDynamics,
    /// Per-joint overrides, by the joint's name in the robot model.
    pub dynamics_overrides: Vec<(String, JointDynamics)>,
    /// Radius of the tube around each step's polyline (joint space, Euclidean, rad) the
    /// executed joint vector stays in. The planner certifies the polyline with every pair at
    /// least its margin apart (3 mm), and a deviation of `d` rad moves no point of the two PR2
    /// arms more than 2.62 m/rad times `d` (`model::motion::MotionBound`): the default,
    /// 1.1 mrad (2.9 mm), is what that margin covers (`docs/EXECUTOR.md`, "The tube and the
    /// certificate"; `msp/tests/tube_certificate.rs` checks the two defaults together).
    pub path_tolerance: f64,
    /// Largest distance (joint space, Euclidean) between the joints at hand-over and a new
    /// plan's first row; a plan farther away is rejected. A replan request waits until the
    /// measured joints are within half of it of the held command (a new plan starts from them).
    pub start_tolerance: f64,
    /// Gripper handling.
    pub gripper: GripperConfig,
    /// Divergence thresholds.
    pub monitor: MonitorConfig,
    /// Replans in a row without progress after which a divergence ends in `Fault`: the count
    /// starts again whenever a grasp, release or chair step is completed (not a `move_arm`
    /// step, which changes neither what is held nor the chair), so that a long task survives
    /// disturbances that it recovers from, while one it cannot get past (a grasp that keeps
    /// closing on nothing, a chair step that cannot start) gives up.
    pub max_replans: u32,
    /// Replans toward one goal after which a divergence ends in `Fault`, progress or not: a
    /// bound on a task that keeps recovering and keeps being disturbed.
    pub max_replans_per_goal: u32,
    /// Capacity of the telemetry queue (records; a full queue drops and counts).
    pub telemetry_capacity: usize,
    /// Units of a chair step's preparation (one spline fit, one piece's interval bounds or one
    /// timing of its segments, [`crate::path::ChairPath::prepare_some`]) done per cycle, in the
    /// gripper wait of the grasp step before it and while the step waits to start. One cycle
    /// doing all of the fold's second chair step took up to 0.6 ms of the 1 ms period; spread
    /// one unit per cycle, its longest cycle took about 150 us (release build), and done ahead
    /// in the gripper wait the chair steps start as soon as with an unbounded budget.
    pub chair_prep_units: u32,
}

impl Default for ExecutorConfig {
    fn default() -> Self {
        ExecutorConfig {
            period: Duration::from_millis(1),
            // the PR2 arm controllers are run well below these; they keep a 1 rad move under
            // a second while the jerk stays smooth at 1 kHz
            dynamics: JointDynamics {
                acceleration: 6.0,
                jerk: 60.0,
            },
            dynamics_overrides: Vec::new(),
            path_tolerance: 0.0011,
            start_tolerance: 0.0004,
            gripper: GripperConfig {
                open: 0.09,
                closed: 0.0,
                effort: 50.0,
                settle_s: 0.3,
                empty_below: 0.004,
                open_within: 0.005,
                timeout_s: 2.0,
            },
            monitor: MonitorConfig {
                tracking_error: 0.05,
                tracking_cycles: 5,
                chair_error: 0.08,
                chair_lag_s: 0.1,
                chair_cycles: 3,
                joint_state_timeout_cycles: 10,
                joint_state_recovery_cycles: 500,
                chair_max_age_s: 0.2,
                chair_wait_cycles: 500,
                settle_cycles: 500,
                rest_velocity: 0.01,
                request_chair_std: 0.0015,
                request_chair_wait_cycles: 2000,
            },
            max_replans: 3,
            max_replans_per_goal: 12,
            telemetry_capacity: 8192,
            chair_prep_units: 1,
        }
    }
}

/// A configuration value that cannot be used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ConfigError {
    /// A value that must be positive and finite is not.
    #[error("config `{name}` must be positive and finite, it is {value}")]
    NotPositive {
        /// The field.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A value outside the range it must be in.
    #[error("config `{name}` must be within {range}, it is {value}")]
    OutOfRange {
        /// The field.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The range it must be in.
        range: &'static str,
    },
    /// A count that must be at least 1 is 0.
    #[error("config `{0}` must be at least 1")]
    ZeroCount(&'static str),
    /// A dynamics override names a joint the robot model does not have.
    #[error("dynamics override for `{0}`, which is not a joint variable of the robot model")]
    UnknownJoint(String),
    /// A joint's URDF velocity limit is missing or not positive.
    #[error(
        "joint `{joint}` has velocity limit {value} in the URDF; the executor needs a positive one"
    )]
    NoVelocityLimit {
        /// The joint.
        joint: String,
        /// Its limit.
        value: f64,
    },
    /// The robot has more joints than a message carries.
    #[error("the robot has {0} joint variables, messages carry at most {max}", max = ipc_types::capacity::MAX_JOINTS)]
    TooManyJoints(usize),
    /// The gripper timeout leaves no time after the settle time.
    #[error("config `gripper.timeout_s` ({timeout}) must be above `gripper.settle_s` ({settle})")]
    GripperTimeout {
        /// The settle time (s).
        settle: f64,
        /// The timeout (s).
        timeout: f64,
    },
    /// The start tolerance is not below the path tolerance (it uses part of the tube).
    #[error("config `start_tolerance` ({start}) must be below `path_tolerance` ({path})")]
    StartTolerance {
        /// The start tolerance.
        start: f64,
        /// The path tolerance.
        path: f64,
    },
    /// The closure model does not fit the robot or chair.
    #[error("closure model: {0}")]
    Closure(String),
}

impl ExecutorConfig {
    /// Checks every value; the executor is built only from a valid configuration.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = |name: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(ConfigError::NotPositive { name, value })
            }
        };
        positive("period", self.period.as_secs_f64())?;
        positive("dynamics.acceleration", self.dynamics.acceleration)?;
        positive("dynamics.jerk", self.dynamics.jerk)?;
        for (_, d) in &self.dynamics_overrides {
            positive("dynamics_overrides.acceleration", d.acceleration)?;
            positive("dynamics_overrides.jerk", d.jerk)?;
        }
        positive("path_tolerance", self.path_tolerance)?;
        positive("start_tolerance", self.start_tolerance)?;
        if self.start_tolerance >= self.path_tolerance {
            return Err(ConfigError::StartTolerance {
                start: self.start_tolerance,
                path: self.path_tolerance,
            });
        }
        positive("gripper.open", self.gripper.open)?;
        positive("gripper.effort", self.gripper.effort)?;
        positive("gripper.settle_s", self.gripper.settle_s)?;
        positive("gripper.empty_below", self.gripper.empty_below)?;
        positive("gripper.open_within", self.gripper.open_within)?;
        positive("gripper.timeout_s", self.gripper.timeout_s)?;
        if self.gripper.timeout_s <= self.gripper.settle_s {
            return Err(ConfigError::GripperTimeout {
                settle: self.gripper.settle_s,
                timeout: self.gripper.timeout_s,
            });
        }
        if !(self.gripper.closed.is_finite() && self.gripper.closed >= 0.0) {
            return Err(ConfigError::NotPositive {
                name: "gripper.closed",
                value: self.gripper.closed,
            });
        }
        let m = &self.monitor;
        positive("monitor.tracking_error", m.tracking_error)?;
        positive("monitor.chair_error", m.chair_error)?;
        positive("monitor.chair_max_age_s", m.chair_max_age_s)?;
        positive("monitor.request_chair_std", m.request_chair_std)?;
        positive("monitor.rest_velocity", m.rest_velocity)?;
        if !(m.chair_lag_s.is_finite() && (0.0..=1.0).contains(&m.chair_lag_s)) {
            return Err(ConfigError::OutOfRange {
                name: "monitor.chair_lag_s",
                value: m.chair_lag_s,
                range: "0..=1 s",
            });
        }
        for (name, n) in [
            ("monitor.tracking_cycles", m.tracking_cycles),
            ("monitor.chair_cycles", m.chair_cycles),
            (
                "monitor.joint_state_timeout_cycles",
                m.joint_state_timeout_cycles,
            ),
            (
                "monitor.joint_state_recovery_cycles",
                m.joint_state_recovery_cycles,
            ),
            ("monitor.chair_wait_cycles", m.chair_wait_cycles),
            ("monitor.settle_cycles", m.settle_cycles),
            (
                "monitor.request_chair_wait_cycles",
                m.request_chair_wait_cycles,
            ),
        ] {
            if n == 0 {
                return Err(ConfigError::ZeroCount(name));
            }
        }
        if self.telemetry_capacity == 0 {
            return Err(ConfigError::ZeroCount("telemetry_capacity"));
        }
        if self.chair_prep_units == 0 {
            return Err(ConfigError::ZeroCount("chair_prep_units"));
        }
        Ok(())
    }

    /// The period in seconds.
    pub fn dt(&self) -> f64 {
        self.period.as_secs_f64()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The defaults validate; a threshold that cannot be used is refused by name.
    #[test]
    fn bad_monitor_values_are_refused_by_name() {
        assert_eq!(ExecutorConfig::default().validate(), Ok(()));
        for lag in [f64::NAN, -0.01, 1.5, f64::INFINITY] {
            let mut c = ExecutorConfig::default();
            c.monitor.chair_lag_s = lag;
            match c.validate() {
                Err(e @ ConfigError::OutOfRange { name, .. }) => {
                    assert_eq!(name, "monitor.chair_lag_s");
                    assert!(e.to_string().contains("monitor.chair_lag_s"), "{e}");
                }
                other => panic!("chair_lag_s {lag}: {other:?}"),
            }
        }
        let mut c = ExecutorConfig::default();
        c.monitor.chair_lag_s = 0.0;
        assert_eq!(c.validate(), Ok(()), "no lag window is allowed");
        c.monitor.chair_error = 0.0;
        assert!(matches!(
            c.validate(),
            Err(ConfigError::NotPositive {
                name: "monitor.chair_error",
                ..
            })
        ));
        // a request that waits for no estimate precision, or not at all, is a mistake
        let mut c = ExecutorConfig::default();
        c.monitor.request_chair_std = f64::NAN;
        assert!(matches!(
            c.validate(),
            Err(ConfigError::NotPositive {
                name: "monitor.request_chair_std",
                ..
            })
        ));
        // no measured speed is below a rest speed of zero (or NaN): no arm would be held
        for v in [0.0, -0.01, f64::NAN, f64::INFINITY] {
            let mut c = ExecutorConfig::default();
            c.monitor.rest_velocity = v;
            match c.validate() {
                Err(e @ ConfigError::NotPositive { name, .. }) => {
                    assert_eq!(name, "monitor.rest_velocity");
                    assert!(e.to_string().contains("monitor.rest_velocity"), "{e}");
                }
                other => panic!("rest_velocity {v}: {other:?}"),
            }
        }
        let mut c = ExecutorConfig::default();
        c.monitor.request_chair_wait_cycles = 0;
        assert_eq!(
            c.validate(),
            Err(ConfigError::ZeroCount("monitor.request_chair_wait_cycles"))
        );
        // a chair step whose preparation gets no work per cycle would never start
        let c = ExecutorConfig {
            chair_prep_units: 0,
            ..ExecutorConfig::default()
        };
        assert_eq!(
            c.validate(),
            Err(ConfigError::ZeroCount("chair_prep_units"))
        );
    }
}
