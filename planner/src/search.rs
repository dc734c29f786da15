//! The discrete search over stances: breadth-first (the published baseline) and A*.
//!
//! Both searches grow the same graph: a node is a world state; its successors are the
//! domain's [`Candidate`]s, each one switch of stance (through a sampled state in the stance
//! intersection, reached by [`Domain::reachable`]) or one move within the stance. A state key
//! ([`StateKey`]) is kept once, the first time it is reached. Every step costs one, so both
//! searches return plans with the fewest steps the sampled graph allows:
//!
//! * BFS expands level by level and checks every successor of a node when it expands it
//!   (eager, as in the published method); the goal test is made when a state is generated.
//! * A* orders successors by `g + h` with the domain's admissible, consistent heuristic and
//!   checks a successor only when it is popped (lazy edge evaluation): expensive IK, collision
//!   and path checks are spent only on successors that could lie on a shortest plan. The goal
//!   test is made when a state is popped, which keeps the plan optimal in steps.
//!
//! Randomness (intersection sampling, sampling-based path planners) is drawn from a stream
//! derived from the seed and the intersection or move being sampled, so that the samples do
//! not depend on the order in which a search visits things, and a run is deterministic for a
//! given seed.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashSet, VecDeque};
use std::str::FromStr;
use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::domain::{Action, Candidate, Counters, Domain, Reason, RequestError};
use crate::plan::{Plan, PlanStep};
use crate::state::{StateKey, WorldState};
use crate::store::{Fnv, IntersectionKey, Sample, StateStore};

/// Which search to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SearchKind {
    /// Breadth-first search, eager successor checks.
    Bfs,
    /// A* with the domain's heuristic, lazy successor checks.
    AStar,
}

impl SearchKind {
    /// The name used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            SearchKind::Bfs => "bfs",
            SearchKind::AStar => "astar",
        }
    }
}

impl FromStr for SearchKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "bfs" => Ok(SearchKind::Bfs),
            "astar" | "a*" => Ok(SearchKind::AStar),
            other => Err(format!("unknown search `{other}` (expected bfs or astar)")),
        }
    }
}

/// Search settings.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchConfig {
    /// Which search.
    pub kind: SearchKind,
    /// Seed of every random stream.
    pub seed: u64,
    /// Cap on the world states sampled per stance intersection.
    pub samples_per_intersection: usize,
    /// Give up after this many expansions.
    pub max_expansions: usize,
    /// Give up after this much time.
    pub time_limit: Option<Duration>,
    /// How many times a found plan may be rejected by [`Domain::finalize_step`] (the rejected
    /// step is removed from the graph and the search runs again) before giving up.
    pub max_repairs: usize,
}

impl Default for SearchConfig {
    fn default() -> Self {
        SearchConfig {
            kind: SearchKind::AStar,
            seed: 1,
            samples_per_intersection: 3,
            max_expansions: 200_000,
            time_limit: Some(Duration::from_secs(60)),
            max_repairs: 20,
        }
    }
}

/// What a search did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SearchStats {
    /// Nodes expanded (their successors enumerated).
    pub expanded: u64,
    /// Successors proposed by the domain.
    pub generated: u64,
    /// Successors checked (IK / collisions / paths asked of the domain).
    pub checked: u64,
    /// Successors skipped because their state key was already reached.
    pub duplicates: u64,
    /// Stance intersections sampled (each at most once).
    pub intersections_sampled: u64,
    /// Times an already sampled intersection was reused.
    pub intersections_reused: u64,
    /// Plans rejected by the final checks of their steps and searched again.
    pub repairs: u64,
    /// World states kept in the store.
    pub samples_stored: u64,
    /// The domain's work counters (IK calls, collision queries, ...).
    pub counters: Counters,
    /// Wall-clock time of the search, in milliseconds.
    pub elapsed_ms: f64,
}

/// Why a search found no plan.
#[derive(Clone, Debug, thiserror::Error)]
pub enum Failure {
    /// The request itself is invalid or its goal plainly impossible (the domain's error).
    #[error("invalid request: {0}")]
    InvalidRequest(#[source] Reason),
    /// The domain found before searching that the goal cannot be reached (the domain's error).
    #[error("goal unreachable: {0}")]
    Unreachable(#[source] Reason),
    /// Every reachable state was expanded without reaching the goal; the text is the domain's
    /// account of what failed most ([`Domain::explain_failure`]) or the number of states.
    #[error("no plan: the search graph was exhausted ({0})")]
    Exhausted(String),
    /// The expansion limit was hit.
    #[error("no plan within the limit of {0} expansions")]
    ExpansionLimit(usize),
    /// The time limit was hit.
    #[error("time limit: no plan within {0} ms")]
    TimeLimit(u128),
}

impl PartialEq for Failure {
    /// Two failures are equal when they are of the same kind and say the same (a domain's
    /// error has no equality of its own).
    fn eq(&self, other: &Failure) -> bool {
        std::mem::discriminant(self) == std::mem::discriminant(other)
            && self.to_string() == other.to_string()
    }
}

/// What checking a candidate successor gave.
enum Accepted {
    /// Not reachable, or its configuration was already reached.
    No,
    /// A new node (its index).
    Node(usize),
    /// A new node that satisfies the goal.
    Goal(usize),
}

/// The result of a search: the plan or why there is none, and what the search did either
/// way.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchOutcome {
    /// Which search ran.
    pub kind: SearchKind,
    /// The plan, or why none was found.
    pub result: Result<Plan, Failure>,
    /// Statistics.
    pub stats: SearchStats,
}

impl SearchOutcome {
    /// Whether a plan was found.
    pub fn found(&self) -> bool {
        self.result.is_ok()
    }

    /// The plan, if one was found.
    pub fn plan(&self) -> Option<&Plan> {
        self.result.as_ref().ok()
    }

    /// Why no plan was found, if none was.
    pub fn failure(&self) -> Option<&Failure> {
        self.result.as_ref().err()
    }
}

struct Node {
    state: WorldState,
    parent: Option<usize>,
    step: Option<PlanStep>,
    g: u32,
}

struct Search<'d, D: Domain> {
    domain: &'d mut D,
    cfg: &'d SearchConfig,
    store: StateStore,
    nodes: Vec<Node>,
    closed: HashSet<StateKey>,
    rejected: HashSet<(StateKey, StateKey)>,
    stats: SearchStats,
    counters: Counters,
    sample_buf: Vec<Sample>,
    started: Instant,
}

/// Plan from `start` with the search `cfg.kind`.
pub fn plan<D: Domain>(domain: &mut D, start: WorldState, cfg: &SearchConfig) -> SearchOutcome {
    let started = Instant::now();
    let mut s = Search {
        domain,
        cfg,
        store: StateStore::new(cfg.samples_per_intersection),
        nodes: Vec::new(),
        closed: HashSet::new(),
        rejected: HashSet::new(),
        stats: SearchStats::default(),
        counters: Counters::default(),
        sample_buf: Vec::new(),
        started,
    };
    s.domain
        .set_deadline(cfg.time_limit.and_then(|t| started.checked_add(t)));
    let result = match s.domain.check_request(&start, &mut s.counters) {
        Err(RequestError::Invalid(reason)) => match s.domain.escape(&start, &mut s.counters) {
            Some(Ok((step, from))) => s.plan_after_escape(&start, step, from),
            Some(Err(why)) => Err(Failure::InvalidRequest(std::sync::Arc::new(NoEscape {
                refused: reason,
                why,
            }))),
            None => Err(Failure::InvalidRequest(reason)),
        },
        Err(e) => Err(refusal(e, cfg)),
        Ok(()) => s.search_and_repair(start),
    };
    s.stats.samples_stored = s.store.len() as u64;
    s.stats.counters = s.counters;
    s.stats.elapsed_ms = started.elapsed().as_secs_f64() * 1e3;
    SearchOutcome {
        kind: cfg.kind,
        result,
        stats: s.stats,
    }
}

/// The failure of a request the domain's checks refused.
fn refusal(e: RequestError, cfg: &SearchConfig) -> Failure {
    match e {
        RequestError::Invalid(reason) => Failure::InvalidRequest(reason),
        RequestError::Unreachable(reason) => Failure::Unreachable(reason),
        RequestError::TimeLimit => Failure::TimeLimit(cfg.time_limit.map_or(0, |t| t.as_millis())),
    }
}

/// A start refused as invalid that the domain's escape ([`Domain::escape`]) could not leave.
#[derive(Debug, thiserror::Error)]
#[error("{refused}; no escape: {why}")]
struct NoEscape {
    /// Why the start was refused.
    refused: Reason,
    /// Why no escape was found.
    why: String,
}

impl<D: Domain> Search<'_, D> {
    /// The plan from `start` that begins with the domain's escape `step` to `from`
    /// ([`Domain::escape`]): `from` passes the request's checks, and the search plans on from
    /// it.
    fn plan_after_escape(
        &mut self,
        start: &WorldState,
        step: PlanStep,
        from: WorldState,
    ) -> Result<Plan, Failure> {
        match self.domain.check_request(&from, &mut self.counters) {
            Err(e) => Err(refusal(e, self.cfg)),
            Ok(()) => {
                let mut plan = self.search_and_repair(from)?;
                plan.steps.insert(0, step);
                plan.start_robot = start.robot.clone();
                plan.start_object = start.object.clone();
                Ok(plan)
            }
        }
    }
}

/// Entry of the A* open list: a candidate successor of an expanded node, not yet checked.
struct OpenEntry {
    f: u32,
    g: u32,
    seq: u64,
    parent: usize,
    candidate: usize,
}

impl PartialEq for OpenEntry {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for OpenEntry {}
impl PartialOrd for OpenEntry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for OpenEntry {
    /// Max-heap order: smallest f first, then deepest g, then first inserted.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .f
            .cmp(&self.f)
            .then(self.g.cmp(&other.g))
            .then(other.seq.cmp(&self.seq))
    }
}

impl<D: Domain> Search<'_, D> {
    fn over_limits(&self) -> Option<Failure> {
        if self.stats.expanded as usize >= self.cfg.max_expansions {
            return Some(Failure::ExpansionLimit(self.cfg.max_expansions));
        }
        if let Some(t) = self.cfg.time_limit {
            if self.started.elapsed() > t {
                return Some(Failure::TimeLimit(t.as_millis()));
            }
        }
        None
    }

    fn exhausted(&self) -> Failure {
        let detail = self.domain.explain_failure().unwrap_or_else(|| {
            format!(
                "{} states reached, none satisfies the goal",
                self.nodes.len()
            )
        });
        Failure::Exhausted(detail)
    }

    fn push_node(
        &mut self,
        state: WorldState,
        parent: Option<usize>,
        step: Option<PlanStep>,
    ) -> usize {
        let g = parent.map_or(0, |p| self.nodes[p].g + 1);
        self.nodes.push(Node {
            state,
            parent,
            step,
            g,
        });
        self.nodes.len() - 1
    }

    fn candidates_of(&mut self, node: usize) -> Vec<Candidate> {
        let mut out = Vec::new();
        self.domain
            .candidates(&self.nodes[node].state, &mut out, &mut self.counters);
        self.stats.generated += out.len() as u64;
        out
    }

    /// Check one candidate successor of `parent`: sample its intersection (once) and try the
    /// samples with `reachable`, or carry out the move.
    fn realize(&mut self, parent: usize, cand: &Candidate) -> Option<(WorldState, PlanStep)> {
        let from = self.nodes[parent].state.clone();
        if !self.rejected.is_empty()
            && self
                .rejected
                .contains(&(self.domain.key(&from), cand.predicted))
        {
            return None;
        }
        self.stats.checked += 1;
        match &cand.action {
            Action::Switch(sw) => {
                let to_stance = from.stance.apply(*sw).ok()?;
                let object_key = self.domain.key(&from).object;
                let key = IntersectionKey::new(from.stance, to_stance, object_key);
                if self.store.is_sampled(&key) {
                    self.stats.intersections_reused += 1;
                } else {
                    let mut rng = ChaCha8Rng::seed_from_u64(self.cfg.seed ^ key.stable_hash());
                    self.sample_buf.clear();
                    let room = self.store.room(&key);
                    self.domain.sample_intersection(
                        &from,
                        *sw,
                        &to_stance,
                        room,
                        &mut rng,
                        &mut self.counters,
                        &mut self.sample_buf,
                    );
                    self.stats.intersections_sampled += 1;
                    self.store.insert_sampled(key, self.sample_buf.drain(..));
                }
                let ids: Vec<_> = self.store.intersection(&key).to_vec();
                for id in ids {
                    let Some(sample) = self.store.get(id) else {
                        continue;
                    };
                    let to = WorldState {
                        stance: to_stance,
                        object: sample.object.clone(),
                        robot: sample.robot.clone(),
                    };
                    self.counters.reachable_calls += 1;
                    if let Some(step) = self.domain.reachable(&from, &to, &mut self.counters) {
                        return Some((to, step));
                    }
                }
                None
            }
            Action::Move { target_object, tag } => {
                let from_key = self.domain.key(&from);
                let mut h = Fnv::new();
                for k in [from_key, cand.predicted] {
                    h.write_u64(k.object);
                    h.write_u64(k.robot);
                    for a in k.stance.attachments() {
                        h.write_u64(a.grasp().map_or(u64::MAX, u64::from));
                    }
                }
                h.write_u64(*tag as u64);
                let mut rng = ChaCha8Rng::seed_from_u64(self.cfg.seed ^ h.finish());
                self.counters.reachable_calls += 1;
                self.domain
                    .realize_move(&from, target_object, *tag, &mut rng, &mut self.counters)
            }
        }
    }

    fn bfs(&mut self, start: WorldState) -> Result<usize, Failure> {
        let start_key = self.domain.key(&start);
        let goal_at_start = self.domain.is_goal(&start);
        let root = self.push_node(start, None, None);
        self.closed.insert(start_key);
        if goal_at_start {
            return Ok(root);
        }
        let mut queue = VecDeque::from([root]);
        while let Some(n) = queue.pop_front() {
            if let Some(f) = self.over_limits() {
                return Err(f);
            }
            self.stats.expanded += 1;
            let mut cands = self.candidates_of(n);
            let before = cands.len();
            cands.retain(|c| !self.closed.contains(&c.predicted));
            self.stats.duplicates += (before - cands.len()) as u64;
            let state = self.nodes[n].state.clone();
            self.domain.prepare(&state, &cands, &mut self.counters);
            for cand in cands {
                // a single expansion may check thousands of successors (a dense grasp set)
                if let Some(f) = self.over_limits() {
                    return Err(f);
                }
                match self.accept(n, &cand) {
                    Accepted::Goal(child) => return Ok(child),
                    Accepted::Node(child) => queue.push_back(child),
                    Accepted::No => {}
                }
            }
        }
        Err(self.exhausted())
    }

    fn astar(&mut self, start: WorldState) -> Result<usize, Failure> {
        let start_key = self.domain.key(&start);
        let goal_at_start = self.domain.is_goal(&start);
        let root = self.push_node(start, None, None);
        self.closed.insert(start_key);
        if goal_at_start {
            return Ok(root);
        }
        let mut cands: Vec<Candidate> = Vec::new();
        let mut open = BinaryHeap::new();
        let mut seq = 0u64;
        let mut frontier = Some(root);
        loop {
            if let Some(n) = frontier.take() {
                self.stats.expanded += 1;
                let g = self.nodes[n].g + 1;
                for cand in self.candidates_of(n) {
                    if self.closed.contains(&cand.predicted) {
                        self.stats.duplicates += 1;
                        continue;
                    }
                    let f = g + self.domain.heuristic(&cand.predicted);
                    cands.push(cand);
                    open.push(OpenEntry {
                        f,
                        g,
                        seq,
                        parent: n,
                        candidate: cands.len() - 1,
                    });
                    seq += 1;
                }
            }
            if let Some(f) = self.over_limits() {
                return Err(f);
            }
            let Some(entry) = open.pop() else {
                return Err(self.exhausted());
            };
            let cand = cands[entry.candidate].clone();
            match self.accept(entry.parent, &cand) {
                Accepted::Goal(child) => return Ok(child),
                Accepted::Node(child) => frontier = Some(child),
                Accepted::No => {}
            }
        }
    }

    /// Checks a candidate successor of node `parent` (skipping configurations already closed)
    /// and, when it is reachable, adds it to the graph and closes its configuration.
    fn accept(&mut self, parent: usize, cand: &Candidate) -> Accepted {
        if self.closed.contains(&cand.predicted) {
            self.stats.duplicates += 1;
            return Accepted::No;
        }
        let Some((state, step)) = self.realize(parent, cand) else {
            return Accepted::No;
        };
        let key = self.domain.key(&state);
        if !self.closed.insert(key) {
            self.stats.duplicates += 1;
            return Accepted::No;
        }
        let goal = self.domain.is_goal(&state);
        let child = self.push_node(state, Some(parent), Some(step));
        if goal {
            Accepted::Goal(child)
        } else {
            Accepted::Node(child)
        }
    }

    /// Search; when a plan is found, finish the lazy checks of its steps; if one fails, remove
    /// that edge and search again (the store and the domain's caches are kept).
    fn search_and_repair(&mut self, start: WorldState) -> Result<Plan, Failure> {
        loop {
            self.nodes.clear();
            self.closed.clear();
            let goal = match self.cfg.kind {
                SearchKind::Bfs => self.bfs(start.clone())?,
                SearchKind::AStar => self.astar(start.clone())?,
            };
            let mut chain = Vec::new();
            let mut at = Some(goal);
            while let Some(i) = at {
                chain.push(i);
                at = self.nodes[i].parent;
            }
            chain.reverse();
            let mut bad = None;
            for w in chain.windows(2) {
                let (parent, child) = (w[0], w[1]);
                let Some(mut step) = self.nodes[child].step.take() else {
                    continue;
                };
                let ok = self.domain.finalize_step(
                    &self.nodes[parent].state,
                    &self.nodes[child].state,
                    &mut step,
                    &mut self.counters,
                );
                self.nodes[child].step = Some(step);
                if !ok {
                    bad = Some((parent, child));
                    break;
                }
            }
            match bad {
                None => return Ok(self.trace(&chain)),
                Some((parent, child)) => {
                    let edge = (
                        self.domain.key(&self.nodes[parent].state),
                        self.domain.key(&self.nodes[child].state),
                    );
                    self.rejected.insert(edge);
                    self.stats.repairs += 1;
                    if self.stats.repairs as usize > self.cfg.max_repairs {
                        return Err(Failure::Exhausted(format!(
                            "{} plans were found but a step of each failed its final path check",
                            self.stats.repairs
                        )));
                    }
                }
            }
        }
    }

    fn trace(&mut self, chain: &[usize]) -> Plan {
        let steps = chain
            .iter()
            .filter_map(|&i| self.nodes[i].step.take())
            .collect();
        let root = chain.first().copied().unwrap_or(0);
        let start = &self.nodes[root].state;
        Plan {
            robot_joints: self.domain.robot_joint_names(),
            object_joints: self.domain.object_joint_names(),
            grippers: self.domain.gripper_names(),
            start_robot: start.robot.clone(),
            start_object: start.object.clone(),
            steps,
        }
    }
}
