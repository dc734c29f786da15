//! The paper's 1-D robot-and-cart world, a second domain on the same core.
//!
//! A robot (a point) and a cart (an interval of width [`CartWorld::cart_width`]) live on a
//! line. The robot can attach to the cart's left or right handle (one gripper, two grasps)
//! when it stands next to that handle; attached, it pushes or pulls the cart to one of a set of
//! candidate positions (a discretisation of the line plus the cart's goal); it must then detach
//! and walk to its own goal. Neither may leave the line or cross a wall, and the free robot
//! cannot pass through the cart. The cart never moves on its own.
//!
//! The minimal plan is attach (grasp) - push (move object) - detach (release) - go (move arm).

use rand_chacha::ChaCha8Rng;

use crate::domain::{Action, Candidate, Counters, Domain, RequestError};
use crate::plan::{PlanStep, StepKind};
use crate::stance::{Attachment, GraspId, Stance, Switch};
use crate::state::{StateKey, WorldState};
use crate::store::Sample;

const EPS: f64 = 1e-6;
const TAG_GO_TO_GOAL: u32 = 0;
const TAG_PUSH: u32 = 1;
const HANDLES: [GraspId; 2] = [0, 1];

/// The 1-D world and its goal.
#[derive(Clone, Debug, PartialEq)]
pub struct CartWorld {
    /// Lower end of the line.
    pub lo: f64,
    /// Upper end of the line.
    pub hi: f64,
    /// Walls: closed intervals neither robot nor cart may touch.
    pub walls: Vec<(f64, f64)>,
    /// Width of the cart (centred on its position).
    pub cart_width: f64,
    /// Number of candidate cart positions spread over the line (the goal is added).
    pub cart_positions: usize,
    /// Where the cart must end.
    pub cart_goal: f64,
    /// Where the robot must end.
    pub robot_goal: f64,
    /// Spacing of path points.
    pub resolution: f64,
    candidates: Vec<f64>,
}

impl CartWorld {
    /// A world on `[lo, hi]` with a cart of width 1 and `cart_positions` candidate positions.
    pub fn new(lo: f64, hi: f64, cart_positions: usize, cart_goal: f64, robot_goal: f64) -> Self {
        let mut w = CartWorld {
            lo,
            hi,
            walls: Vec::new(),
            cart_width: 1.0,
            cart_positions,
            cart_goal,
            robot_goal,
            resolution: 0.25,
            candidates: Vec::new(),
        };
        w.rebuild();
        w
    }

    /// Add a wall.
    pub fn with_wall(mut self, a: f64, b: f64) -> Self {
        self.walls.push((a.min(b), a.max(b)));
        self
    }

    fn rebuild(&mut self) {
        let n = self.cart_positions.max(2);
        let half = self.cart_width / 2.0;
        let (a, b) = (self.lo + half, self.hi - half);
        let mut c: Vec<f64> = (0..n)
            .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
            .collect();
        c.push(self.cart_goal);
        c.sort_by(f64::total_cmp);
        c.dedup_by(|x, y| (*x - *y).abs() < EPS);
        self.candidates = c;
    }

    /// The start state: robot at `robot`, cart at `cart`, robot detached.
    pub fn start(robot: f64, cart: f64) -> WorldState {
        WorldState {
            stance: Stance::free::<1>(),
            object: vec![cart],
            robot: vec![robot],
        }
    }

    fn offset(&self, g: GraspId) -> f64 {
        let d = self.cart_width / 2.0 + 0.5;
        if g == 0 {
            -d
        } else {
            d
        }
    }

    fn in_wall(&self, a: f64, b: f64) -> bool {
        let (a, b) = (a.min(b), a.max(b));
        self.walls.iter().any(|&(w0, w1)| a <= w1 && b >= w0)
    }

    fn on_line(&self, a: f64, b: f64) -> bool {
        a.min(b) >= self.lo - EPS && a.max(b) <= self.hi + EPS
    }

    /// Whether the free robot can walk from `a` to `b` with the cart at `cart`.
    fn walk_clear(&self, a: f64, b: f64, cart: f64) -> bool {
        let half = self.cart_width / 2.0;
        let (lo, hi) = (a.min(b), a.max(b));
        self.on_line(a, b)
            && !self.in_wall(a, b)
            && !(lo < cart + half - EPS && hi > cart - half + EPS)
    }

    /// The straight path of robot and cart, one row (robot, cart) per `resolution` of the
    /// larger change.
    fn path(&self, r0: f64, r1: f64, c0: f64, c1: f64) -> Vec<Vec<f64>> {
        let mut rows = vec![vec![r0, c0]];
        crate::motion::densify_into(&[r0, c0], &[r1, c1], self.resolution, &mut rows);
        rows
    }

    fn qkey(x: f64) -> u64 {
        (x * 1e6).round() as i64 as u64
    }

    fn unkey(k: u64) -> f64 {
        k as i64 as f64 / 1e6
    }

    fn robot_key(&self, r: f64) -> u64 {
        u64::from((r - self.robot_goal).abs() < EPS)
    }

    fn step(
        &self,
        kind: StepKind,
        grasp: Option<GraspId>,
        path: Vec<Vec<f64>>,
        c0: f64,
        c1: f64,
    ) -> PlanStep {
        PlanStep::new(
            kind,
            (kind != StepKind::MoveObject).then(|| (0, "robot".to_string())),
            grasp.map(|g| (g, self.grasp_name(g))),
            vec![c0],
            vec![c1],
            path,
        )
    }
}

/// Why the cart world refuses a request.
#[derive(Debug, thiserror::Error)]
pub enum CartRequestError {
    /// The start state is not one robot value, one cart value and one gripper.
    #[error("the cart world has one robot variable, one cart variable, one gripper")]
    Shape,
    /// The start state is not finite.
    #[error("start state is not finite")]
    NonFinite,
    /// The start is off the line.
    #[error("start (robot {robot}, cart {cart}) is off the line [{lo}, {hi}]")]
    StartOffLine {
        /// Robot position.
        robot: f64,
        /// Cart position.
        cart: f64,
        /// Line start.
        lo: f64,
        /// Line end.
        hi: f64,
    },
    /// The cart's goal is off the line.
    #[error("cart goal {goal} is off the line [{lo}, {hi}]")]
    CartGoalOffLine {
        /// The goal.
        goal: f64,
        /// Line start.
        lo: f64,
        /// Line end.
        hi: f64,
    },
    /// The robot's goal is off the line.
    #[error("robot goal {goal} is off the line [{lo}, {hi}]")]
    RobotGoalOffLine {
        /// The goal.
        goal: f64,
        /// Line start.
        lo: f64,
        /// Line end.
        hi: f64,
    },
}

impl CartWorld {
    fn check(&self, start: &WorldState) -> Result<(), CartRequestError> {
        let half = self.cart_width / 2.0;
        let (lo, hi) = (self.lo, self.hi);
        if start.robot.len() != 1 || start.object.len() != 1 || start.stance.grippers() != 1 {
            return Err(CartRequestError::Shape);
        }
        let (robot, cart) = (start.robot[0], start.object[0]);
        if !robot.is_finite() || !cart.is_finite() {
            return Err(CartRequestError::NonFinite);
        }
        if !self.on_line(cart - half, cart + half) || !self.on_line(robot, robot) {
            return Err(CartRequestError::StartOffLine {
                robot,
                cart,
                lo,
                hi,
            });
        }
        if !self.on_line(self.cart_goal - half, self.cart_goal + half) {
            return Err(CartRequestError::CartGoalOffLine {
                goal: self.cart_goal,
                lo,
                hi,
            });
        }
        if !self.on_line(self.robot_goal, self.robot_goal) {
            return Err(CartRequestError::RobotGoalOffLine {
                goal: self.robot_goal,
                lo,
                hi,
            });
        }
        Ok(())
    }
}

impl Domain for CartWorld {
    fn grippers(&self) -> usize {
        1
    }

    fn gripper_names(&self) -> Vec<String> {
        vec!["robot".into()]
    }

    fn robot_joint_names(&self) -> Vec<String> {
        vec!["robot_x".into()]
    }

    fn object_joint_names(&self) -> Vec<String> {
        vec!["cart_x".into()]
    }

    fn step_name(&self, kind: StepKind) -> &'static str {
        match kind {
            StepKind::MoveObject => "move_cart",
            other => other.generic_name(),
        }
    }

    fn grasp_name(&self, grasp: GraspId) -> String {
        if grasp == 0 {
            "left_handle".into()
        } else {
            "right_handle".into()
        }
    }

    fn check_request(
        &mut self,
        start: &WorldState,
        _counters: &mut Counters,
    ) -> Result<(), RequestError> {
        self.rebuild();
        self.check(start).map_err(RequestError::invalid)
    }

    fn is_goal(&self, s: &WorldState) -> bool {
        s.stance.holding_count() == 0
            && (s.object[0] - self.cart_goal).abs() < EPS
            && (s.robot[0] - self.robot_goal).abs() < EPS
    }
    fn key(&self, s: &WorldState) -> StateKey {
        StateKey {
            stance: s.stance,
            object: Self::qkey(s.object[0]),
            robot: self.robot_key(s.robot[0]),
        }
    }

    fn candidates(&mut self, s: &WorldState, out: &mut Vec<Candidate>, _counters: &mut Counters) {
        let c = s.object[0];
        match s.stance.get(0) {
            Attachment::Free => {
                for g in HANDLES {
                    let Ok(to) = s.stance.with(0, Attachment::Holding(g)) else {
                        continue;
                    };
                    out.push(Candidate {
                        action: Action::Switch(Switch::Grasp {
                            gripper: 0,
                            grasp: g,
                        }),
                        predicted: StateKey {
                            stance: to,
                            object: Self::qkey(c),
                            robot: self.robot_key(c + self.offset(g)),
                        },
                    });
                }
                if (s.robot[0] - self.robot_goal).abs() >= EPS {
                    out.push(Candidate {
                        action: Action::Move {
                            target_object: vec![c],
                            tag: TAG_GO_TO_GOAL,
                        },
                        predicted: StateKey {
                            stance: s.stance,
                            object: Self::qkey(c),
                            robot: 1,
                        },
                    });
                }
            }
            Attachment::Holding(g) => {
                let Ok(to) = s.stance.with(0, Attachment::Free) else {
                    return;
                };
                out.push(Candidate {
                    action: Action::Switch(Switch::Release {
                        gripper: 0,
                        grasp: g,
                    }),
                    predicted: StateKey {
                        stance: to,
                        object: Self::qkey(c),
                        robot: self.robot_key(s.robot[0]),
                    },
                });
                for &p in &self.candidates {
                    if (p - c).abs() < EPS {
                        continue;
                    }
                    out.push(Candidate {
                        action: Action::Move {
                            target_object: vec![p],
                            tag: TAG_PUSH,
                        },
                        predicted: StateKey {
                            stance: s.stance,
                            object: Self::qkey(p),
                            robot: self.robot_key(p + self.offset(g)),
                        },
                    });
                }
            }
        }
    }

    fn sample_intersection(
        &mut self,
        from: &WorldState,
        switch: Switch,
        _to: &Stance,
        max: usize,
        _rng: &mut ChaCha8Rng,
        counters: &mut Counters,
        out: &mut Vec<Sample>,
    ) {
        if max == 0 {
            return;
        }
        let c = from.object[0];
        let r = match switch {
            Switch::Grasp { grasp, .. } => c + self.offset(grasp),
            Switch::Release { .. } => from.robot[0],
        };
        counters.collision_queries += 1;
        if self.on_line(r, r) && !self.in_wall(r, r) {
            counters.samples_drawn += 1;
            out.push(Sample {
                object: vec![c],
                robot: vec![r],
            });
        }
    }

    fn reachable(
        &mut self,
        from: &WorldState,
        to: &WorldState,
        counters: &mut Counters,
    ) -> Option<PlanStep> {
        let c = from.object[0];
        if (to.object[0] - c).abs() > EPS {
            return None;
        }
        let sw = from.stance.switch_to(&to.stance)?;
        let (r0, r1) = (from.robot[0], to.robot[0]);
        match sw {
            Switch::Release { grasp, .. } => ((r0 - r1).abs() < EPS)
                .then(|| self.step(StepKind::Release, Some(grasp), vec![vec![r0, c]], c, c)),
            Switch::Grasp { grasp, .. } => {
                counters.collision_queries += 1;
                self.walk_clear(r0, r1, c)
                    .then(|| self.step(StepKind::Grasp, Some(grasp), self.path(r0, r1, c, c), c, c))
            }
        }
    }

    fn realize_move(
        &mut self,
        from: &WorldState,
        target_object: &[f64],
        tag: u32,
        _rng: &mut ChaCha8Rng,
        counters: &mut Counters,
    ) -> Option<(WorldState, PlanStep)> {
        let (r0, c0) = (from.robot[0], from.object[0]);
        let c1 = *target_object.first()?;
        counters.collision_queries += 1;
        match (tag, from.stance.get(0)) {
            (TAG_GO_TO_GOAL, Attachment::Free) => {
                let r1 = self.robot_goal;
                if (c1 - c0).abs() > EPS || !self.walk_clear(r0, r1, c0) {
                    return None;
                }
                let step = self.step(StepKind::MoveArm, None, self.path(r0, r1, c0, c0), c0, c0);
                Some((
                    WorldState {
                        stance: from.stance,
                        object: vec![c0],
                        robot: vec![r1],
                    },
                    step,
                ))
            }
            (TAG_PUSH, Attachment::Holding(g)) => {
                let half = self.cart_width / 2.0;
                let r1 = c1 + self.offset(g);
                let lo = (c0 - half).min(c1 - half).min(r0).min(r1);
                let hi = (c0 + half).max(c1 + half).max(r0).max(r1);
                if !self.on_line(lo, hi) || self.in_wall(lo, hi) {
                    return None;
                }
                let step = self.step(
                    StepKind::MoveObject,
                    None,
                    self.path(r0, r1, c0, c1),
                    c0,
                    c1,
                );
                Some((
                    WorldState {
                        stance: from.stance,
                        object: vec![c1],
                        robot: vec![r1],
                    },
                    step,
                ))
            }
            _ => None,
        }
    }

    fn heuristic(&self, key: &StateKey) -> u32 {
        let c = Self::unkey(key.object);
        let holding = key.stance.holding_count() > 0;
        let robot_at_goal = key.robot == 1;
        if (c - self.cart_goal).abs() >= EPS {
            // attach (unless attached), push, detach, and walk unless the detach point is the
            // robot's goal
            let d = self.cart_width / 2.0 + 0.5;
            let walk = HANDLES.iter().all(|&g| {
                (self.cart_goal + if g == 0 { -d } else { d } - self.robot_goal).abs() >= EPS
            });
            u32::from(!holding) + 2 + u32::from(walk)
        } else {
            u32::from(holding) + u32::from(!robot_at_goal)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::{plan, Failure, SearchConfig, SearchKind};

    fn cfg(kind: SearchKind) -> SearchConfig {
        SearchConfig {
            kind,
            ..SearchConfig::default()
        }
    }

    fn kinds(outcome: &crate::SearchOutcome) -> Vec<StepKind> {
        outcome
            .plan()
            .as_ref()
            .map(|p| p.steps.iter().map(|s| s.kind).collect())
            .unwrap_or_default()
    }

    #[test]
    fn bfs_and_astar_find_attach_push_detach_go() {
        for n in [5, 11, 41] {
            let mut bfs_world = CartWorld::new(0.0, 10.0, n, 7.3, 1.0);
            let mut astar_world = bfs_world.clone();
            let start = CartWorld::start(0.0, 3.0);
            let b = plan(&mut bfs_world, start.clone(), &cfg(SearchKind::Bfs));
            let a = plan(&mut astar_world, start, &cfg(SearchKind::AStar));
            let expected = vec![
                StepKind::Grasp,
                StepKind::MoveObject,
                StepKind::Release,
                StepKind::MoveArm,
            ];
            assert_eq!(kinds(&b), expected, "bfs n={n}: {:?}", b.failure());
            assert_eq!(kinds(&a), expected, "astar n={n}: {:?}", a.failure());
            let p = a.plan().unwrap();
            // the robot took the left handle (it cannot pass the cart) and the cart is at its goal
            assert_eq!(p.steps[0].grasp.as_deref(), Some("left_handle"));
            assert!((p.steps[1].object_to[0] - 7.3).abs() < 1e-9);
            let last = p.steps.last().unwrap().path.last().unwrap();
            assert!((last[0] - 1.0).abs() < 1e-9 && (last[1] - 7.3).abs() < 1e-9);
            // paths are continuous from step to step
            for w in p.steps.windows(2) {
                assert_eq!(w[0].path.last(), w[1].path.first());
            }
            assert!(
                a.stats.checked <= b.stats.checked,
                "A* checks no more than BFS: {} vs {}",
                a.stats.checked,
                b.stats.checked
            );
        }
    }

    #[test]
    fn pulling_needs_the_far_handle_and_a_detour_is_impossible() {
        // robot right of the cart, cart goal to the left: the robot takes the right handle
        let mut w = CartWorld::new(0.0, 10.0, 11, 2.0, 9.0);
        let outcome = plan(&mut w, CartWorld::start(8.0, 5.0), &cfg(SearchKind::AStar));
        assert!(outcome.found(), "{:?}", outcome.failure());
        assert_eq!(
            outcome.result.unwrap().steps[0].grasp.as_deref(),
            Some("right_handle")
        );
        // robot left of the cart, its goal right of the cart's goal: it can never pass the cart
        let mut w = CartWorld::new(0.0, 10.0, 11, 7.0, 9.0);
        let outcome = plan(&mut w, CartWorld::start(0.0, 3.0), &cfg(SearchKind::Bfs));
        assert!(!outcome.found());
        assert!(matches!(outcome.failure(), Some(Failure::Exhausted(_))));
    }

    #[test]
    fn wall_makes_goal_unreachable_with_reason_and_stats() {
        for kind in [SearchKind::Bfs, SearchKind::AStar] {
            let mut w = CartWorld::new(0.0, 10.0, 11, 8.0, 1.0).with_wall(6.0, 6.2);
            let outcome = plan(&mut w, CartWorld::start(0.0, 3.0), &cfg(kind));
            assert!(!outcome.found());
            assert!(
                matches!(outcome.failure(), Some(Failure::Exhausted(_))),
                "{:?}",
                outcome.failure()
            );
            assert!(outcome.stats.expanded > 1);
            assert!(outcome.stats.counters.collision_queries > 0);
        }
    }

    #[test]
    fn goal_off_the_line_is_an_invalid_request() {
        let mut w = CartWorld::new(0.0, 10.0, 11, 12.0, 1.0);
        let outcome = plan(&mut w, CartWorld::start(0.0, 3.0), &cfg(SearchKind::AStar));
        assert!(!outcome.found());
        match outcome.failure() {
            Some(Failure::InvalidRequest(r)) => assert!(
                matches!(
                    r.downcast_ref::<CartRequestError>(),
                    Some(CartRequestError::CartGoalOffLine { .. })
                ),
                "{r}"
            ),
            f => panic!("unexpected {f:?}"),
        }
    }

    #[test]
    fn search_is_deterministic() {
        let mut w1 = CartWorld::new(0.0, 10.0, 21, 7.3, 1.0);
        let mut w2 = w1.clone();
        let a = plan(&mut w1, CartWorld::start(0.0, 3.0), &cfg(SearchKind::Bfs));
        let b = plan(&mut w2, CartWorld::start(0.0, 3.0), &cfg(SearchKind::Bfs));
        assert_eq!(a.plan(), b.plan());
        assert_eq!(a.stats.expanded, b.stats.expanded);
    }
}
