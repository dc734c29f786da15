//! An in-process plant for deterministic tests and benchmarks: the robot's joints follow the
//! commands (one cycle of latency), the grippers close on the grasp point nearest the tool frame,
//! the chair follows the held grasps (its angle is the one that best closes the chain, found by
//! a golden-section search on the forward kinematics of the measured joints, not by reading the
//! executor's command), and a camera-rate chair estimate is published. Faults can be injected:
//! a blocked joint, a silent joint-state stream, a grasp that closes on nothing, a slipped grasp
//! (the chair stops following), a bumped chair, a stale estimate.
//!
//! [`Harness`] wires an [`Executor`], a [`Plant`] and a [`FixedRateLoop`] together. Everything
//! here is allocation-free after construction, so the allocation test can count whole cycles.

use ipc_types::capacity::{MAX_GRIPPERS, MAX_JOINTS};
use ipc_types::{
    ChairEstimate, GripperCommand, GripperReading, GripperState, JointCommand, JointState, Plan,
};

use crate::clock::Clock;
use crate::closure::ClosureModel;
use crate::machine::{Executor, Inputs, Outputs};
use crate::timing::{FixedRateLoop, Wake};

/// Faults to inject, each from a cycle on.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Faults {
    /// From this cycle, this joint stays where it is (a blocked arm).
    pub blocked_joint: Option<(u64, usize)>,
    /// From this cycle, this joint creeps at this speed (rad/s) whatever its command (a
    /// back-driven joint, a failing brake): it never comes to rest.
    pub drifting_joint: Option<(u64, usize, f64)>,
    /// From this cycle, no joint state is published.
    pub silent_joints_from: Option<u64>,
    /// With [`Self::silent_joints_from`]: the cycle the joint state comes back (a gap, as of
    /// a descheduled state publisher); `None`, it never does.
    pub silent_joints_until: Option<u64>,
    /// This gripper closes on nothing (fully closed, not holding).
    pub grasp_miss: Option<usize>,
    /// From this cycle the chair no longer follows the grippers (a slipped grasp that the
    /// gripper still reports as holding).
    pub chair_slips_from: Option<u64>,
    /// At this cycle the chair is knocked by this angle (rad).
    pub chair_bump: Option<(u64, f64)>,
    /// From this cycle the estimator flags its estimates stale.
    pub estimate_stale_from: Option<u64>,
    /// Until this cycle the estimates carry this standard deviation (rad), and 0 after it: an
    /// estimator that has seen only a few frames, then settles (`None`: always 0).
    pub unsettled_estimate: Option<(u64, f64)>,
}

/// Plant settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantConfig {
    /// Finger speed (m/s).
    pub gripper_speed: f64,
    /// Width of the chair's tubes where grasped (m): a closing gripper stops there.
    pub object_width: f64,
    /// A gripper closing within this distance of a grasp point takes it (m).
    pub grasp_capture: f64,
    /// Cycles between two chair estimates (camera rate).
    pub estimate_every: u64,
    /// Range searched around the previous chair angle for the one that closes the chain (rad).
    pub chair_search: f64,
    /// Cycles by which each chair estimate is late: it reports the angle the chair had that
    /// many cycles before (the camera's and the estimator's latency; at most
    /// [`MAX_ESTIMATE_LATENCY`]).
    pub estimate_latency: usize,
    /// The age each chair estimate states (s): 0 for an estimator that does not say how late it
    /// is, `estimate_latency` periods for one that does.
    pub estimate_age_s: f64,
}

/// The largest [`PlantConfig::estimate_latency`] (cycles).
pub const MAX_ESTIMATE_LATENCY: usize = 255;

impl Default for PlantConfig {
    fn default() -> Self {
        PlantConfig {
            gripper_speed: 0.5,
            object_width: 0.03,
            grasp_capture: 0.02,
            estimate_every: 33,
            chair_search: 0.02,
            estimate_latency: 0,
            estimate_age_s: 0.0,
        }
    }
}

/// The simulated robot, grippers, chair and estimator.
#[derive(Debug)]
pub struct Plant {
    cfg: PlantConfig,
    n: usize,
    q: [f64; MAX_JOINTS],
    v: [f64; MAX_JOINTS],
    ng: usize,
    readings: [GripperReading; MAX_GRIPPERS],
    target: [f64; MAX_GRIPPERS],
    held: [Option<u32>; MAX_GRIPPERS],
    grasp_count: u32,
    chair: f64,
    chair_limits: (f64, f64),
    model: ClosureModel,
    /// Injected faults.
    pub faults: Faults,
    cycle: u64,
    seq_estimate: u64,
    js: JointState,
    gs: GripperState,
    est: ChairEstimate,
    fresh_estimate: bool,
    /// The chair angle of the last cycles (a ring; the newest at `past_at`).
    past_chair: [f64; MAX_ESTIMATE_LATENCY + 1],
    past_at: usize,
}

impl Plant {
    /// A plant at joints `q0` with open grippers and the chair at `chair0` (within
    /// `chair_limits`); `model` gives the grippers' and grasp points' kinematics, `grasps` is
    /// the size of its grasp set.
    pub fn new(
        cfg: PlantConfig,
        q0: &[f64],
        model: ClosureModel,
        grasps: u32,
        chair0: f64,
        chair_limits: (f64, f64),
        open: f64,
    ) -> Plant {
        let n = q0.len().min(MAX_JOINTS);
        let mut q = [0.0; MAX_JOINTS];
        q[..n].copy_from_slice(&q0[..n]);
        let ng = model.grippers().min(MAX_GRIPPERS);
        let reading = GripperReading {
            opening: open,
            ..GripperReading::default()
        };
        Plant {
            cfg,
            n,
            q,
            v: [0.0; MAX_JOINTS],
            ng,
            readings: [reading; MAX_GRIPPERS],
            target: [open; MAX_GRIPPERS],
            held: [None; MAX_GRIPPERS],
            grasp_count: grasps,
            chair: chair0,
            chair_limits,
            model,
            faults: Faults::default(),
            cycle: 0,
            seq_estimate: 0,
            js: JointState::default(),
            gs: GripperState::default(),
            est: ChairEstimate::default(),
            fresh_estimate: false,
            past_chair: [chair0; MAX_ESTIMATE_LATENCY + 1],
            past_at: 0,
        }
    }

    /// The true chair angle.
    pub fn chair_angle(&self) -> f64 {
        self.chair
    }

    /// The true joint positions.
    pub fn joints(&self) -> &[f64] {
        &self.q[..self.n]
    }

    /// What each gripper really holds.
    pub fn held(&self) -> &[Option<u32>] {
        &self.held[..self.ng]
    }

    /// The plant's outputs for this cycle, as the executor's inputs (no plan).
    pub fn inputs(&self) -> Inputs<'_> {
        let silent = self
            .faults
            .silent_joints_from
            .is_some_and(|c| self.cycle >= c)
            && self
                .faults
                .silent_joints_until
                .is_none_or(|c| self.cycle < c);
        Inputs {
            joints: (!silent).then_some(&self.js),
            grippers: Some(&self.gs),
            chair: self.fresh_estimate.then_some(&self.est),
            plan: None,
        }
    }

    fn publish(&mut self) {
        let stamp = self.cycle as f64 * 1e-3;
        self.js.header.stamp = stamp;
        self.js.count = self.n as u32;
        self.js.positions[..self.n].copy_from_slice(&self.q[..self.n]);
        self.js.velocities[..self.n].copy_from_slice(&self.v[..self.n]);
        self.gs.header.stamp = stamp;
        self.gs.count = self.ng as u32;
        self.gs.grippers[..self.ng].copy_from_slice(&self.readings[..self.ng]);
        let ring = MAX_ESTIMATE_LATENCY + 1;
        self.past_at = (self.past_at + 1) % ring;
        self.past_chair[self.past_at] = self.chair;
        let late = self.cfg.estimate_latency.min(MAX_ESTIMATE_LATENCY);
        let seen = self.past_chair[(self.past_at + ring - late) % ring];
        self.fresh_estimate = self.cycle.is_multiple_of(self.cfg.estimate_every.max(1));
        if self.fresh_estimate {
            self.seq_estimate += 1;
            let e = &mut self.est;
            e.header.stamp = stamp;
            e.header.sequence = self.seq_estimate;
            e.angle = seen;
            e.angle_rate = 0.0;
            e.age = self.cfg.estimate_age_s;
            e.confidence = 1.0;
            e.angle_std = match self.faults.unsettled_estimate {
                Some((until, std)) if self.cycle < until => std,
                _ => 0.0,
            };
            e.tags_used = 3;
            e.stale = u8::from(
                self.faults
                    .estimate_stale_from
                    .is_some_and(|c| self.cycle >= c),
            );
        }
    }

    /// Publishes the initial state (before the first cycle).
    pub fn start(&mut self) {
        self.publish();
    }

    fn closure_cost(&mut self, theta: f64) -> f64 {
        let mut e = [0.0; MAX_GRIPPERS];
        let held = self.held;
        let q = self.q;
        self.model
            .errors(&q[..self.n], theta, &held[..self.ng], &mut e[..self.ng]);
        e.iter().map(|x| x * x).sum()
    }

    /// The chair angle near the current one that best closes the chain (golden section).
    fn follow_chair(&mut self) {
        let (lo0, hi0) = self.chair_limits;
        let (mut lo, mut hi) = (
            (self.chair - self.cfg.chair_search).max(lo0),
            (self.chair + self.cfg.chair_search).min(hi0),
        );
        let r = 0.618_033_988_749_894_9;
        let mut x1 = hi - r * (hi - lo);
        let mut x2 = lo + r * (hi - lo);
        let (mut f1, mut f2) = (self.closure_cost(x1), self.closure_cost(x2));
        for _ in 0..48 {
            if f1 < f2 {
                hi = x2;
                x2 = x1;
                f2 = f1;
                x1 = hi - r * (hi - lo);
                f1 = self.closure_cost(x1);
            } else {
                lo = x1;
                x1 = x2;
                f1 = f2;
                x2 = lo + r * (hi - lo);
                f2 = self.closure_cost(x2);
            }
        }
        self.chair = 0.5 * (lo + hi);
    }

    /// Applies one cycle's commands and publishes the resulting state.
    pub fn apply(&mut self, cmd: &JointCommand, grip: &GripperCommand, dt: f64) {
        let n = cmd.len().min(self.n);
        let blocked = self
            .faults
            .blocked_joint
            .filter(|&(c, _)| self.cycle >= c)
            .map(|(_, j)| j);
        let drifting = self
            .faults
            .drifting_joint
            .filter(|&(c, _, _)| self.cycle >= c);
        for i in 0..n {
            if let Some((_, _, speed)) = drifting.filter(|&(_, d, _)| d == i) {
                self.q[i] += speed * dt;
                self.v[i] = speed;
                continue;
            }
            if Some(i) == blocked {
                self.v[i] = 0.0;
                continue;
            }
            self.q[i] = cmd.positions[i];
            self.v[i] = cmd.velocities[i];
        }
        for (g, sp) in grip.grippers().iter().enumerate().take(self.ng) {
            self.target[g] = sp.opening;
        }
        for g in 0..self.ng {
            let r = &mut self.readings[g];
            let closing = self.target[g] < r.opening;
            let stop_at = if closing && self.faults.grasp_miss != Some(g) && self.held[g].is_none()
            {
                // take the nearest grasp point within reach, if any
                let tool = self.model.tool_pose(g, &self.q[..self.n]);
                let mut best = None;
                for id in 0..self.grasp_count {
                    if let Some(p) = self.model.grasp_pose(id, self.chair) {
                        let d = (tool.translation.vector - p.translation.vector).norm();
                        if d <= self.cfg.grasp_capture && best.is_none_or(|(_, bd)| d < bd) {
                            best = Some((id, d));
                        }
                    }
                }
                best.map(|(id, _)| (id, self.cfg.object_width))
            } else {
                None
            };
            let step = self.cfg.gripper_speed * dt;
            if closing && self.held[g].is_some() {
                // the fingers rest on the object
            } else if closing {
                let floor = stop_at.map_or(self.target[g], |(_, w)| w.max(self.target[g]));
                r.opening = (r.opening - step).max(floor);
                if let Some((id, w)) = stop_at {
                    if r.opening <= w {
                        self.held[g] = Some(id);
                        r.holding = 1;
                        r.effort = 20.0;
                    }
                }
            } else if self.target[g] > r.opening {
                r.opening = (r.opening + step).min(self.target[g]);
                self.held[g] = None;
                r.holding = 0;
                r.effort = 0.0;
            }
        }
        let slipped = self
            .faults
            .chair_slips_from
            .is_some_and(|c| self.cycle >= c);
        if self.held[..self.ng].iter().filter(|h| h.is_some()).count() >= 2 && !slipped {
            self.follow_chair();
        }
        if let Some((c, d)) = self.faults.chair_bump {
            if c == self.cycle {
                self.chair += d;
            }
        }
        self.cycle += 1;
        self.publish();
    }
}

/// An executor, a plant and a fixed-rate loop, run one cycle at a time.
pub struct Harness<C: Clock> {
    /// The executor.
    pub exec: Executor,
    /// The plant.
    pub plant: Plant,
    /// The loop.
    pub lp: FixedRateLoop<C>,
    /// The last cycle's outputs.
    pub out: Outputs,
    /// A plan to hand over in the next cycle (set [`Harness::plan_ready`]).
    pub plan: Box<Plan>,
    /// Hand [`Harness::plan`] over in the next cycle.
    pub plan_ready: bool,
    dt: f64,
}

impl<C: Clock> Harness<C> {
    /// Wires the three together; the plant publishes its initial state.
    pub fn new(exec: Executor, mut plant: Plant, lp: FixedRateLoop<C>) -> Self {
        plant.start();
        let dt = exec.config().dt();
        Harness {
            exec,
            plant,
            lp,
            out: Outputs::default(),
            plan: <Plan as ipc_types::Message>::new_boxed(),
            plan_ready: false,
            dt,
        }
    }

    /// One cycle: wait for the deadline, run the executor on the plant's outputs, apply the
    /// commands to the plant.
    pub fn step(&mut self) -> Wake {
        let wake = self.lp.wait();
        let mut inputs = self.plant.inputs();
        if self.plan_ready {
            inputs.plan = Some(&mut self.plan);
            self.plan_ready = false;
        }
        self.exec.cycle(inputs, &mut self.out);
        self.plant
            .apply(&self.out.joints, &self.out.grippers, self.dt);
        wake
    }
}
