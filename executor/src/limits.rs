//! Per-joint kinematic limits of the whole robot, in the robot model's joint order (the
//! `JointState` / `JointCommand` order): position and velocity from the URDF through `model`,
//! acceleration and jerk from [`ExecutorConfig`]. Built once at start-up.

use ipc_types::capacity::MAX_JOINTS;
use model::RobotModel;

use crate::config::{ConfigError, ExecutorConfig};

/// Limits of every robot joint (entries at [`Limits::len`] and above are unused).
#[derive(Clone, Debug, PartialEq)]
pub struct Limits {
    n: usize,
    /// Lowest position (`-inf` for continuous joints).
    pub lower: [f64; MAX_JOINTS],
    /// Highest position (`+inf` for continuous joints).
    pub upper: [f64; MAX_JOINTS],
    /// Largest |velocity| (URDF).
    pub velocity: [f64; MAX_JOINTS],
    /// Largest |acceleration| (config).
    pub acceleration: [f64; MAX_JOINTS],
    /// Largest |jerk| (config).
    pub jerk: [f64; MAX_JOINTS],
}

impl Limits {
    /// The limits of `robot`'s joint variables with the dynamics of `config`.
    pub fn new(robot: &RobotModel, config: &ExecutorConfig) -> Result<Limits, ConfigError> {
        let vars = robot.variables();
        if vars.len() > MAX_JOINTS {
            return Err(ConfigError::TooManyJoints(vars.len()));
        }
        for (name, _) in &config.dynamics_overrides {
            if !vars.iter().any(|v| &v.name == name) {
                return Err(ConfigError::UnknownJoint(name.clone()));
            }
        }
        let mut l = Limits {
            n: vars.len(),
            lower: [0.0; MAX_JOINTS],
            upper: [0.0; MAX_JOINTS],
            velocity: [0.0; MAX_JOINTS],
            acceleration: [0.0; MAX_JOINTS],
            jerk: [0.0; MAX_JOINTS],
        };
        for (i, v) in vars.iter().enumerate() {
            if !(v.limits.velocity.is_finite() && v.limits.velocity > 0.0) {
                return Err(ConfigError::NoVelocityLimit {
                    joint: v.name.clone(),
                    value: v.limits.velocity,
                });
            }
            let d = config
                .dynamics_overrides
                .iter()
                .find(|(n, _)| n == &v.name)
                .map_or(config.dynamics, |(_, d)| *d);
            l.lower[i] = v.limits.lower;
            l.upper[i] = v.limits.upper;
            l.velocity[i] = v.limits.velocity;
            l.acceleration[i] = d.acceleration;
            l.jerk[i] = d.jerk;
        }
        Ok(l)
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the robot has no joints.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
}
