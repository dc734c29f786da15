//! The executor of the multi-step manipulation planner: a fixed-rate loop that
//! time-parameterises each plan step, watches for divergence and asks for a new plan.
//!
//! Where it sits: the planner answers a plan request with a wire [`ipc_types::Plan`] (the
//! executor never sees the planner's own type; `planner::wire` converts). The executor runs
//! each step at a fixed rate with jerk-limited timing ([`path`], [`profile`]: rsruckig),
//! streams joint and gripper commands to the robot (or the simulator), monitors divergence
//! (tracking error, the chair estimate against the angle the plan expects, grasps that hold
//! nothing, stale inputs), stops the arms along their path on divergence and sends a plan
//! request from the current state and the freshest chair estimate ([`machine`]).
//!
//! * [`clock`] and [`timing`]: the loop on absolute deadlines (monotonic or virtual clock),
//!   overruns counted, never a burst; [`rt`]: optional real-time set-up.
//! * [`machine`]: the cycle and the state machine; [`config`]: every limit and threshold;
//!   [`limits`]: URDF limits through `model` plus the configured dynamics.
//! * [`telemetry`]: a lock-free queue out of the loop and the thread that drains it;
//!   [`record`]: the drain's recording of a run (`executor --record`) for the run plots.
//! * [`node`]: the `executor` process over iceoryx2 (the loop polls its subscribers, never
//!   waits on IPC; a silent planner is answered `TimedOut` for it).
//! * [`closure`]: closed-chain closure error; [`plant`]: an in-process plant and a harness for
//!   deterministic tests.
//!
//! No heap allocation happens in a cycle after [`Executor::new`]; in the `executor` process,
//! what iceoryx2 allocates while publishing comes from the loop thread's pool ([`rt_alloc`]). The methods are stated in
//! `docs/EXECUTOR.md`; the process shell (IPC, [`node`]) is a thin layer on top.

#![warn(missing_docs)]

pub mod alloc_count;
pub mod clock;
pub mod closure;
pub mod config;
pub mod limits;
pub mod machine;
pub mod node;
pub mod path;
pub mod plant;
pub mod profile;
pub mod record;
pub mod rt;
pub mod rt_alloc;
pub mod telemetry;
pub mod timing;

pub use clock::{Clock, MonotonicClock, VirtualClock};
pub use closure::{ClosureModel, GraspPoint};
pub use config::{ConfigError, ExecutorConfig, GripperConfig, JointDynamics, MonitorConfig};
pub use limits::Limits;
pub use machine::{Executor, Inputs, Outputs, Reason, Rejection, State};
pub use telemetry::{Record, TelemetryQueue};
pub use timing::{FixedRateLoop, LoopStats, Wake};
