//! The interface between the generic search and a planning domain.
//!
//! The split follows OMPL's: the domain owns the state space (what the variables mean), state
//! validity (kinematics, collisions) and the motion validator (`reachable`: is there a path
//! from one world state to another within a stance), and the samplers; the search
//! ([`crate::search`]) owns the discrete graph over stances and knows nothing of chairs.

use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::plan::{PlanStep, StepKind};
use crate::stance::{GraspId, Stance, Switch};
use crate::state::{StateKey, WorldState};
use crate::store::Sample;

/// Work counters a domain increments while it answers the search (the search adds them to its
/// statistics).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Counters {
    /// Inverse-kinematics solves (cache hits not counted).
    pub ik_calls: u64,
    /// IK answers served from a cache.
    pub ik_cache_hits: u64,
    /// Collision queries on whole world states.
    pub collision_queries: u64,
    /// Calls of [`Domain::reachable`] and [`Domain::realize_move`].
    pub reachable_calls: u64,
    /// World states drawn by intersection samplers.
    pub samples_drawn: u64,
    /// Free-arm paths that needed RRT-Connect after the straight line collided.
    pub rrt_calls: u64,
}

impl Counters {
    /// Add another set of counters to this one.
    pub fn add(&mut self, o: &Counters) {
        self.ik_calls += o.ik_calls;
        self.ik_cache_hits += o.ik_cache_hits;
        self.collision_queries += o.collision_queries;
        self.reachable_calls += o.reachable_calls;
        self.samples_drawn += o.samples_drawn;
        self.rrt_calls += o.rrt_calls;
    }
}

/// A domain's own error, as the core carries it (shared, so that a failure can be cloned).
pub type Reason = std::sync::Arc<dyn std::error::Error + Send + Sync>;

/// Why a request cannot be planned, found before searching.
#[derive(Clone, Debug, thiserror::Error)]
pub enum RequestError {
    /// The request is malformed (a start state off its limits, a goal outside the joint range);
    /// the source is the domain's error.
    #[error("invalid request: {0}")]
    Invalid(#[source] Reason),
    /// The request is well formed but its goal cannot be reached with these models (for
    /// example no pair of grasps can hold the object at the goal); the source is the domain's
    /// error.
    #[error("goal unreachable: {0}")]
    Unreachable(#[source] Reason),
    /// The time limit passed while the request was being checked.
    #[error("time limit")]
    TimeLimit,
}

impl RequestError {
    /// An invalid request, for the domain's error `e`.
    pub fn invalid(e: impl std::error::Error + Send + Sync + 'static) -> RequestError {
        RequestError::Invalid(std::sync::Arc::new(e))
    }

    /// An unreachable goal, for the domain's error `e`.
    pub fn unreachable(e: impl std::error::Error + Send + Sync + 'static) -> RequestError {
        RequestError::Unreachable(std::sync::Arc::new(e))
    }
}

/// What a successor does, before it is checked.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Change stance by one grasp or one release, through a state in the intersection of the
    /// two stances (the object does not move).
    Switch(Switch),
    /// Stay in the stance and move: the object to `target_object` (closed-chain step) or the
    /// free arms (for example to a goal posture). `tag` is the domain's own label.
    Move {
        /// The object state at the end of the move.
        target_object: Vec<f64>,
        /// A domain-defined label for the kind of move.
        tag: u32,
    },
}

/// A successor of a world state as the domain proposes it: cheap to make, checked later.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// What it does.
    pub action: Action,
    /// The key the successor will have if it is feasible (used for duplicate detection and
    /// the heuristic before any expensive check).
    pub predicted: StateKey,
}

/// A planning domain: models, samplers and the feasibility of one step.
///
/// Contract: [`Domain::key`] of a state returned by [`Domain::realize_move`], or of a sample
/// returned by [`Domain::sample_intersection`] placed in the switch's target stance, equals the
/// candidate's `predicted` key.
pub trait Domain {
    /// Number of grippers.
    fn grippers(&self) -> usize;

    /// Names of the grippers, by index.
    fn gripper_names(&self) -> Vec<String>;

    /// Names of the robot variables, in world-state order.
    fn robot_joint_names(&self) -> Vec<String>;

    /// Names of the object variables, in world-state order.
    fn object_joint_names(&self) -> Vec<String>;

    /// Name of a grasp.
    fn grasp_name(&self, grasp: GraspId) -> String;

    /// The domain's name for a kind of step (in plans shown to people and in JSON output).
    /// The default is the kind's generic name ([`StepKind::generic_name`]).
    fn step_name(&self, kind: StepKind) -> &'static str {
        kind.generic_name()
    }

    /// Check that a start state is valid and that the goal is not plainly impossible (for
    /// example outside the joint range); the error names the problem.
    fn check_request(
        &mut self,
        start: &WorldState,
        counters: &mut Counters,
    ) -> Result<(), RequestError>;

    /// A step that takes a start [`Domain::check_request`] refuses as invalid to a state it
    /// accepts, by the domain's own rule, with the state it ends in (for the chair: a free arm
    /// that the chair was knocked into, moved out of the contact). `None`, the default, when
    /// the domain has no escape for that kind of start; `Some(Err(why))` when it looked for
    /// one and found none. The search then plans from the step's end, the step first in the
    /// plan.
    fn escape(
        &mut self,
        _start: &WorldState,
        _counters: &mut Counters,
    ) -> Option<Result<(PlanStep, WorldState), String>> {
        None
    }

    /// Whether a world state satisfies the goal.
    fn is_goal(&self, state: &WorldState) -> bool;

    /// The discrete identity of a world state.
    fn key(&self, state: &WorldState) -> StateKey;

    /// Append the successors of a world state to `out`, cheaply (no IK, no collision checks).
    fn candidates(&mut self, state: &WorldState, out: &mut Vec<Candidate>, counters: &mut Counters);

    /// Called by an eager search (BFS) with the successors of `state` it is about to check, in
    /// order, after removing those already reached: a domain may do their expensive work ahead,
    /// for example sample their intersections in parallel. The default does nothing.
    fn prepare(&mut self, _state: &WorldState, _checks: &[Candidate], _counters: &mut Counters) {}

    /// When the search will give up (`None`: never). A domain whose checks can take long
    /// (sampling loops, IK restarts, path planning) stops them at this instant, without
    /// caching what it did not finish, so that the search honours its time limit.
    fn set_deadline(&mut self, _deadline: Option<std::time::Instant>) {}

    /// Sample up to `max` world states in the intersection of `from.stance` and `to` (which
    /// differ by `switch`), at `from`'s object state. Appended to `out`. Each is valid in both
    /// stances (IK solved for a new grasp, collision-free).
    #[allow(clippy::too_many_arguments)]
    fn sample_intersection(
        &mut self,
        from: &WorldState,
        switch: Switch,
        to: &Stance,
        max: usize,
        rng: &mut ChaCha8Rng,
        counters: &mut Counters,
        out: &mut Vec<Sample>,
    );

    /// `reachable(a, b)`: whether the robot can go from `from` to `to` within `from.stance`
    /// (`to` is in an adjacent stance, reached by one switch at the end), and the step that
    /// does it, with its path.
    fn reachable(
        &mut self,
        from: &WorldState,
        to: &WorldState,
        counters: &mut Counters,
    ) -> Option<PlanStep>;

    /// Carry out an [`Action::Move`] from `from`: the end state and the step, or `None` if it
    /// is infeasible.
    fn realize_move(
        &mut self,
        from: &WorldState,
        target_object: &[f64],
        tag: u32,
        rng: &mut ChaCha8Rng,
        counters: &mut Counters,
    ) -> Option<(WorldState, PlanStep)>;

    /// A lower bound on the number of steps from a state with this key to the goal. It must
    /// never overestimate (admissible) and must drop by at most one per step (consistent).
    fn heuristic(&self, key: &StateKey) -> u32;

    /// Complete the checks of a step that [`Domain::reachable`] left for later (lazy edge
    /// evaluation: for example the free-arm transfer path, checked only once the step lies on
    /// a plan that reaches the goal). May replace the step's path. `false` rejects the step; the
    /// search then removes that edge and searches again. The default accepts every step.
    fn finalize_step(
        &mut self,
        _from: &WorldState,
        _to: &WorldState,
        _step: &mut PlanStep,
        _counters: &mut Counters,
    ) -> bool {
        true
    }

    /// After a search exhausted the graph, an explanation of why the goal was not reached, if
    /// the domain can tell (for example which closed-chain moves failed and how).
    fn explain_failure(&self) -> Option<String> {
        None
    }
}
