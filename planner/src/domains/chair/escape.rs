//! Leaving a start in contact: the escape step of a free arm that the chair was knocked into.
//!
//! A chair knocked while nobody holds it can come to rest against an arm (in the closed-loop
//! fold, a knock 1 s into the first transfer put the seat on the left forearm), or within the
//! motion margin of it, from where no motion can be certified. The start check refuses both
//! (`StartInCollision`, `StartNearChair`). When every contact and every such near pair is
//! between links of one free arm and the chair, this module looks for a straight joint-space
//! motion of that arm out of them:
//!
//! * directions: each of the arm's joints, either way, and the line toward the arm's rest
//!   posture;
//! * along each, the shortest move (in steps of [`STEP_RAD`], at most [`MAX_RAD`], inside the
//!   joint limits) to a state at least twice the motion margin clear of everything, the start's
//!   contacts included;
//! * the moves in order of how far they move the arm's points (the motion bound), the first
//!   that the domain's conservative advancement certifies under the escape's own allowances
//!   (`escape_allowances`): the pairs in contact at the start, the pairs of the arm closer
//!   than the *floor* (the motion margin less the certification's least step: 2.5 mm of the
//!   3 mm), and the hand's links against the chair links the arm is against or near may touch;
//!   every other pair of the arm within the margin at the start, and every other link of the
//!   arm against those chair links, keeps the floor (a per-pair floor of
//!   `model::collision::Allowances::allow_down_to`, certified like the margin, with a finer
//!   least step so that a pair starting just above its floor can leave it); all other pairs
//!   keep the margin.
//!
//! So a pair that does not touch at the start comes no nearer than the floor along the
//! polyline, unless it was already nearer or is the hand against the chair link it is
//! against. Before (until 2026-12-25) every pair within the margin and every link of the arm
//! against those chair links was let touch, so nothing bounded how near a pair that started
//! 2.5-3 mm away came: a fold planned with 4 RRT-Connect candidates gave a knocked start whose
//! escape took the left elbow from 2.5-3 mm to 1.8 mm of the seat, and the validator refused
//! the plan (`planner/tests/escape.rs`). The executor's tube (up to 2.9 mm, `docs/EXECUTOR.md`)
//! is not part of the floor: along an escape, pairs closer than the margin are not certified
//! to stay apart in execution, only along the polyline.
//!
//! The step is a `move_arm` step first in the plan; the search plans on from its end. The
//! independent validator has its own rule for it (`crate::validate`): the pairs it finds in
//! contact or within its motion step at a plan's start, and the moving arm's links against the
//! chair links among them, may touch along a first `move_arm` step, and must keep its
//! clearance at the step's end. Nothing here shows that a contact pair does not go deeper
//! before it separates: along a straight move out, in a direction chosen because it ends
//! clear, it is allowed to touch.

use model::collision::Part;
use model::LinkId;
use nalgebra::Isometry3;

use super::failures::ChairRequestError;
use super::{ChairDomain, ARMS, ARM_DOF, ROBOT_DOF};
use crate::domain::Counters;
use crate::motion::densify_into;
use crate::plan::{PlanStep, StepKind};
use crate::stance::GraspId;
use crate::state::WorldState;

/// What an escape lets near: the pairs that may touch, and the pairs that keep a floor (m) of
/// their own instead of the margin.
struct EscapeAllowances {
    touching: Vec<(Part, Part)>,
    floors: Vec<(Part, Part, f64)>,
}

/// Step of the search along each escape direction (rad, joint-space Euclidean).
const STEP_RAD: f64 = 0.01;
/// Least step of the escape's certification (m of motion bound; the search's is
/// [`MotionCheck::min_step`](crate::motion::MotionCheck::min_step)): a pair that starts a
/// little above its floor takes steps of the order of its height above it until it separates.
const ESCAPE_MIN_STEP: f64 = 1e-5;
/// Most joints an escape direction moves together (see `escape_directions`).
const ESCAPE_JOINTS: usize = 2;
/// Longest escape (rad, joint-space Euclidean): a knock that buries an arm deeper than this is
/// not left by a short straight move.
const MAX_RAD: f64 = 0.4;

impl ChairDomain {
    /// The escape step from `start` and the state it ends in, when `start` is refused only for
    /// contacts between links of one free arm and the chair and a certified straight move of
    /// that arm leaves them (see the module docs). `None` for a start refused for anything but
    /// a collision; `Some(Err(why))` when no escape was found.
    pub(crate) fn escape_step(
        &mut self,
        start: &WorldState,
        counters: &mut Counters,
    ) -> Option<Result<(PlanStep, WorldState), String>> {
        if !matches!(
            self.check_start(start),
            Err(ChairRequestError::StartInCollision { .. }
                | ChairRequestError::StartNearChair { .. })
        ) {
            return None;
        }
        Some(self.find_escape(start, counters))
    }

    /// The pairs of a free arm's link and a chair link closer than the motion margin in
    /// `start` (`extra`: the approach contact it may have), each as (arm part, chair part,
    /// distance), nearest first.
    pub(crate) fn free_arm_near_chair(
        &mut self,
        start: &WorldState,
        extra: Option<(usize, GraspId)>,
    ) -> Vec<(Part, Part, f64)> {
        let within =
            self.collision
                .pairs_within_margin(&start.robot, start.object[0], &start.stance, extra);
        self.free_arm_chair_pairs(start, &within)
    }

    /// Of `within` (pairs within the margin in `start`), those of a free arm's link and a
    /// chair link, as (arm part, chair part, distance), nearest first.
    fn free_arm_chair_pairs(
        &self,
        start: &WorldState,
        within: &[(Part, Part, f64)],
    ) -> Vec<(Part, Part, f64)> {
        let mut out: Vec<(Part, Part, f64)> = within
            .iter()
            .copied()
            .filter_map(|(a, b, d)| match (a, b) {
                (Part::Robot(_), Part::Object(_)) => Some((a, b, d)),
                (Part::Object(_), Part::Robot(_)) => Some((b, a, d)),
                _ => None,
            })
            .collect();
        if out.is_empty() {
            return out;
        }
        let free: Vec<LinkId> = (0..ARMS)
            .filter(|&a| start.stance.get(a).grasp().is_none())
            .flat_map(|a| self.links_moved_by(a))
            .collect();
        out.retain(|(a, _, _)| matches!(a, Part::Robot(l) if free.contains(l)));
        out.sort_by(|x, y| x.2.total_cmp(&y.2));
        out
    }

    fn find_escape(
        &mut self,
        start: &WorldState,
        counters: &mut Counters,
    ) -> Result<(PlanStep, WorldState), String> {
        let theta = start.object[0];
        let stance = start.stance;
        let extra = self.start_approach(start);
        // what must be left: the contacts, and the free arms' pairs with the chair within the
        // margin, all of one free arm and the chair
        let contacts = self
            .collision
            .contact_pairs(&start.robot, theta, &stance, extra);
        let mut pairs: Vec<(Part, Part)> = contacts.clone();
        let within = self
            .collision
            .pairs_within_margin(&start.robot, theta, &stance, extra);
        for (a, b, _) in self.free_arm_chair_pairs(start, &within) {
            if !pairs.contains(&(a, b)) && !pairs.contains(&(b, a)) {
                pairs.push((a, b));
            }
        }
        let arm = (0..ARMS)
            .filter(|&a| stance.get(a).grasp().is_none())
            .find(|&a| {
                let moved = self.links_moved_by(a);
                !pairs.is_empty()
                    && pairs.iter().all(|&(x, y)| match (x, y) {
                        (Part::Robot(l), Part::Object(_)) | (Part::Object(_), Part::Robot(l)) => {
                            moved.contains(&l)
                        }
                        _ => false,
                    })
            })
            .ok_or_else(|| {
                format!(
                    "the {} contact(s) and near pair(s) are not all between one free arm and the chair",
                    pairs.len()
                )
            })?;
        let (a0, a1) = (arm * ARM_DOF, (arm + 1) * ARM_DOF);
        let q0 = start.robot[a0..a1].to_vec();
        let moved = self.links_moved_by(arm);
        let allow = self.escape_allowances(arm, &moved, &contacts, &within, &pairs);
        // a pair that starts just above its floor leaves it only by steps finer than the
        // search's least step
        let mut cfg = self.opts.free_path;
        cfg.motion.min_step = ESCAPE_MIN_STEP;
        let (mut tried, mut cleared) = (0, 0);
        let mut found = None;
        for joints in 1..=ESCAPE_JOINTS {
            let directions = self.escape_directions(arm, &q0, joints);
            tried += directions.len();
            let mut moves = self.escape_moves(start, arm, &directions, extra, counters);
            cleared += moves.len();
            moves.sort_by(|a, b| a.0.total_cmp(&b.0));
            self.collision
                .set_escape(&stance, extra, &allow.touching, &allow.floors);
            found = moves.into_iter().find(|(_, q)| {
                self.arm_segment_free_with(start, arm, &q0, q, extra, &cfg, counters)
            });
            self.collision.clear_escape();
            if found.is_some() {
                break;
            }
        }
        let (_, q) = found.ok_or_else(|| {
            format!(
                "of {tried} straight moves of the {} arm, {cleared} clear the contact within \
                 {MAX_RAD} rad and none is certified",
                self.setup.arm_name(arm)
            )
        })?;
        let mut row0 = start.robot.clone();
        row0.push(theta);
        let mut arm_rows = Vec::new();
        densify_into(&q0, &q, self.opts.free_path.resolution, &mut arm_rows);
        let mut rows = vec![row0.clone()];
        for r in arm_rows {
            let mut row = row0.clone();
            row[a0..a1].copy_from_slice(&r);
            rows.push(row);
        }
        let mut end = start.clone();
        end.robot[a0..a1].copy_from_slice(&q);
        let step = self.make_step(StepKind::MoveArm, Some(arm), None, theta, theta, rows);
        Ok((step, end))
    }

    /// What an escape from `start` leaves, named (`robot/link / object/link`): the pairs of
    /// parts in contact that its stance, and the approach a free gripper may be on, do not
    /// allow, then each free arm's link within the motion margin of the chair, with its
    /// distance (`... (1.2 mm)`). Empty for a start free of both, or of another shape.
    pub fn start_contacts(&mut self, start: &WorldState) -> Vec<String> {
        if start.robot.len() != ROBOT_DOF || start.object.len() != 1 {
            return Vec::new();
        }
        let extra = self.start_approach(start);
        let touching =
            self.collision
                .contact_pairs(&start.robot, start.object[0], &start.stance, extra);
        let near = self.free_arm_near_chair(start, extra);
        let c = &self.collision;
        let mut out: Vec<String> = touching.iter().map(|&(a, b)| c.pair_name(a, b)).collect();
        for (a, b, d) in near {
            if !touching.contains(&(a, b)) && !touching.contains(&(b, a)) {
                out.push(format!("{} ({:.1} mm)", c.pair_name(a, b), d * 1e3));
            }
        }
        out
    }

    /// What an escape of arm `arm` (whose joints move the links `moved`) may come near along
    /// its move out of a start with
    /// `contacts` (pairs touching), `within` (pairs within the margin, with their distances)
    /// and `leave` (the contacts and near pairs the escape leaves, all of that arm and the
    /// chair). Returns the pairs that may touch and those that keep a floor of their own
    /// instead of the margin (see the module docs): the floor is the margin less
    /// [`MotionCheck::min_step`](crate::motion::MotionCheck::min_step) (2.5 mm by default).
    /// May touch: the contacts, every pair of the arm already closer than the floor, and the
    /// hand's links against the chair links the arm is against or near (as a hand approaching
    /// a grasp may touch the link it grasps: a move out of the seat turns the fingers toward
    /// it, and a fingertip 3.4 mm from the seat blocked every move). Keep the floor: the arm's
    /// other pairs within the margin, and its other links against those chair links.
    fn escape_allowances(
        &self,
        arm: usize,
        moved: &[LinkId],
        contacts: &[(Part, Part)],
        within: &[(Part, Part, f64)],
        leave: &[(Part, Part)],
    ) -> EscapeAllowances {
        let floor = self.collision.margin() - self.opts.free_path.motion.min_step;
        let is_moved = |p: &Part| matches!(p, Part::Robot(l) if moved.contains(l));
        let same =
            |(a, b): (Part, Part), (x, y): (Part, Part)| (a, b) == (x, y) || (a, b) == (y, a);
        let mut touching: Vec<(Part, Part)> = contacts.to_vec();
        let mut floors: Vec<(Part, Part, f64)> = Vec::new();
        for &(x, y, d) in within {
            if !(is_moved(&x) || is_moved(&y)) || touching.iter().any(|&p| same(p, (x, y))) {
                continue;
            }
            if d < floor {
                touching.push((x, y));
            } else {
                floors.push((x, y, floor));
            }
        }
        let mut against: Vec<Part> = leave
            .iter()
            .flat_map(|&(x, y)| [x, y])
            .filter(|p| matches!(p, Part::Object(_)))
            .collect();
        against.sort();
        against.dedup();
        let hand = &self.arms.arms[arm];
        for &c in &against {
            for &l in moved {
                let pair = (Part::Robot(l), c);
                if touching.iter().any(|&p| same(p, pair)) {
                    continue;
                }
                if hand.spec.is_hand_link(l) {
                    floors.retain(|&(x, y, _)| !same((x, y), pair));
                    touching.push(pair);
                } else if !floors.iter().any(|&(x, y, _)| same((x, y), pair)) {
                    floors.push((pair.0, pair.1, floor));
                }
            }
        }
        EscapeAllowances { touching, floors }
    }

    /// Along each of `directions` from arm `arm`'s joints in `start`, the shortest move (in
    /// steps of [`STEP_RAD`], at most [`MAX_RAD`], inside the joint limits) to a state at least
    /// twice the margin clear over the arm's pairs: its motion bound (m) and the arm's joints
    /// there.
    fn escape_moves(
        &mut self,
        start: &WorldState,
        arm: usize,
        directions: &[Vec<f64>],
        extra: Option<(usize, GraspId)>,
        counters: &mut Counters,
    ) -> Vec<(f64, Vec<f64>)> {
        let (a0, a1) = (arm * ARM_DOF, (arm + 1) * ARM_DOF);
        let q0 = &start.robot[a0..a1];
        let clear = 2.0 * self.collision.margin();
        let mut moves = Vec::new();
        for d in directions {
            let mut robot = start.robot.clone();
            for k in 1..=(MAX_RAD / STEP_RAD).round() as usize {
                let s = k as f64 * STEP_RAD;
                let q: Vec<f64> = q0.iter().zip(d).map(|(q, d)| q + s * d).collect();
                if self.arms.arms[arm].chain.check(&q).is_err() {
                    break;
                }
                robot[a0..a1].copy_from_slice(&q);
                let c = self.collision.arm_clearance(
                    &robot,
                    start.object[0],
                    &start.stance,
                    extra,
                    arm,
                    clear,
                    counters,
                );
                if c >= clear {
                    moves.push((self.collision.motion_bound(a0..a1, q0, &q), q));
                    break;
                }
            }
        }
        moves
    }

    /// Unit joint-space directions to try for arm `arm` from `q0` that move `joints` of its
    /// joints together, each either way, all at the same rate: with one joint, also the line
    /// toward the rest posture (when not already there). One joint first, then two, then
    /// three, each try only when no move of the one before is certified.
    fn escape_directions(&self, arm: usize, q0: &[f64], joints: usize) -> Vec<Vec<f64>> {
        let mut out = Vec::new();
        if joints == 1 {
            let rest = &self.setup.rest[arm];
            let to_rest: Vec<f64> = rest.iter().zip(q0).map(|(r, q)| r - q).collect();
            let n = to_rest.iter().map(|x| x * x).sum::<f64>().sqrt();
            if n > 1e-9 {
                out.push(to_rest.iter().map(|x| x / n).collect());
            }
        }
        let rate = 1.0 / (joints as f64).sqrt();
        // every set of `joints` joints (as bit masks, in increasing order), every sign pattern
        for set in 0u32..(1 << ARM_DOF) {
            if set.count_ones() as usize != joints {
                continue;
            }
            for signs in 0u32..(1 << joints) {
                let mut d = vec![0.0; ARM_DOF];
                let mut k = 0;
                for (j, x) in d.iter_mut().enumerate() {
                    if set & (1 << j) != 0 {
                        *x = if signs & (1 << k) == 0 { rate } else { -rate };
                        k += 1;
                    }
                }
                out.push(d);
            }
        }
        out
    }

    /// The robot links whose pose arm `arm`'s joints change (from the robot model).
    fn links_moved_by(&self, arm: usize) -> Vec<LinkId> {
        let robot = &self.setup.robot;
        let q = self.collision.q_full().to_vec();
        let mut moved_q = q.clone();
        for &v in self.arms.arms[arm].spec.joint_variables() {
            moved_q[v] += 0.3;
        }
        let n = robot.links().len();
        let (mut a, mut b) = (
            vec![Isometry3::identity(); n],
            vec![Isometry3::identity(); n],
        );
        robot.link_poses_into(&q, &mut a);
        robot.link_poses_into(&moved_q, &mut b);
        (0..n)
            .filter(|&i| {
                (a[i].translation.vector - b[i].translation.vector).norm() > 1e-9
                    || a[i].rotation.angle_to(&b[i].rotation) > 1e-9
            })
            .map(LinkId)
            .collect()
    }
}
