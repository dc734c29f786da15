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
//! * a generic core that knows nothing of chairs: [`stance`] (per-gripper attachments and
//!   adjacency), [`state`] (world states and their keys), [`store`] (sampled world states
//!   indexed by stance intersection, capped), [`domain`] (the trait a domain implements:
//!   successors, intersection samplers, `reachable`, heuristic), [`search`] (BFS and A*) and
//!   [`mod@plan`] (the output);
//! * domains: [`chair`], the PR2 and the folding chair (IK, collisions through `model`,
//!   free-arm paths with RRT-Connect, closed-chain steps), and [`toy`], the paper's 1-D
//!   robot-and-cart world, which proves the core generic;
//! * [`node`], the `planner` process: the wire request as a start state, the domain kept
//!   alive between requests (warm start), the loop on a `WaitSet`;
//! * [`validate`], an independent replay of a chair plan through `model`.
//!
//! Method, heuristic and measured figures: `docs/PLANNER.md`.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod chair;
pub mod domain;
pub mod node;
pub mod plan;
pub mod search;
pub mod stance;
pub mod state;
pub mod store;
pub mod toy;
pub mod validate;
pub mod wire;

pub use domain::{Action, Candidate, Counters, Domain, RequestError};
pub use plan::{Plan, PlanStep, StepKind};
pub use search::{plan, Failure, SearchConfig, SearchKind, SearchOutcome, SearchStats};
pub use stance::{Attachment, GraspId, Stance, Switch};
pub use state::{StateKey, WorldState};
