//! Multi-step manipulation planning (Pflueger & Sukhatme): a discrete search over stances
//! layered on continuous planners that say whether each step is feasible.
//!
//! Where it sits: the executor sends a plan request (the current robot state, a fresh estimate
//! of the object's state, the goal); this crate searches for a sequence of grasps, releases,
//! arm motions and object motions that reaches the goal, and hands back a [`plan::Plan`] whose
//! every step carries its full joint path, which the executor time-parameterises and runs.
//!
//! The crate has two layers:
//!
//! * a generic core that knows nothing of chairs (the modules directly under `src/`):
//!   [`stance`] (per-gripper attachments and adjacency), [`state`] (world states and their
//!   keys), [`store`] (sampled world states indexed by stance intersection, capped),
//!   [`domain`] (the trait a domain implements: successors, intersection samplers,
//!   `reachable`, heuristic), [`search`] (BFS and A*), [`motion`] (joint-space interpolation,
//!   path certification at a stated motion bound, RRT-Connect: the motion planning every
//!   domain uses), [`mod@plan`] (the output) and [`wire`] (the plan as an `ipc_types` message);
//! * domains, under [`domains`] (`src/domains/`): [`domains::chair`], the PR2 and the folding
//!   chair (IK, collisions through `model`, free-arm paths, closed-chain steps), and
//!   [`domains::cart`], the paper's 1-D robot-and-cart world, which proves the core generic;
//!   each names its own steps;
//! * [`node`], the `planner` process: the wire request as a start state, the domain kept
//!   alive between requests (warm start), the loop on a `WaitSet`; [`reuse`], the plans it
//!   answered kept and joined by a replan whose start lies on one (retrieve and repair);
//! * [`validate`], an independent replay of a chair plan through `model` (it shares no
//!   planner code: its own collision pairs, its own motion resolution, its own interpolation).
//!
//! Method, heuristic and measured figures: `docs/PLANNER.md`.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod domain;
pub mod domains;
pub mod motion;
pub mod node;
pub mod plan;
pub mod reuse;
pub mod search;
pub mod stance;
pub mod state;
pub mod store;
pub mod validate;
pub mod wire;

/// The chair domain at its old path (`planner::chair`), which the executor, the simulator and
/// the CLI import.
pub use domains::chair;

pub use domain::{Action, Candidate, Counters, Domain, Reason, RequestError};
pub use plan::{Plan, PlanStep, StepKind};
pub use search::{plan, Failure, SearchConfig, SearchKind, SearchOutcome, SearchStats};
pub use stance::{Attachment, GraspId, Stance, Switch};
pub use state::{StateKey, WorldState};
