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
//!   that the domain's conservative advancement certifies with only these allowed to touch:
//!   the arm's pairs in contact or within the motion margin at the start (the advancement
//!   could not leave the start past a pair within its margin), and every link of the arm
//!   against the chair links it starts against.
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

/// Step of the search along each escape direction (rad, joint-space Euclidean).
const STEP_RAD: f64 = 0.01;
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
        let mut pairs: Vec<(Part, Part)> =
            self.collision
                .contact_pairs(&start.robot, theta, &stance, extra);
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
        // allowed along the escape: the arm's pairs within the margin at the start
        // (conservative advancement could not leave the start past them), and every link of
        // the arm against the chair links it starts against or near (a move out of the seat
        // turns other links of the hand toward it: a fingertip 3.4 mm from it blocked every
        // move)
        let moved = self.links_moved_by(arm);
        let mut near: Vec<(Part, Part)> = within
            .into_iter()
            .filter(|&(x, y, _)| {
                [x, y]
                    .iter()
                    .any(|p| matches!(p, Part::Robot(l) if moved.contains(l)))
            })
            .map(|(x, y, _)| (x, y))
            .collect();
        let mut against: Vec<Part> = pairs
            .iter()
            .flat_map(|&(x, y)| [x, y])
            .filter(|p| matches!(p, Part::Object(_)))
            .collect();
        against.sort();
        against.dedup();
        for &c in &against {
            for &l in &moved {
                near.push((Part::Robot(l), c));
            }
        }
        let (mut tried, mut cleared) = (0, 0);
        let mut found = None;
        for pairs_of_joints in [false, true] {
            let directions = self.escape_directions(arm, &q0, pairs_of_joints);
            tried += directions.len();
            let mut moves = self.escape_moves(start, arm, &directions, extra, counters);
            cleared += moves.len();
            moves.sort_by(|a, b| a.0.total_cmp(&b.0));
            self.collision.set_escape(&stance, extra, &near);
            found = moves
                .into_iter()
                .find(|(_, q)| self.arm_segment_free(start, arm, &q0, q, extra, counters));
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

    /// Unit joint-space directions to try for arm `arm` from `q0`: each joint either way, and
    /// toward the rest posture (when not already there); with `pairs_of_joints`, instead every
    /// pair of joints moved together, each either way (the second try, when no move of the
    /// first is certified).
    fn escape_directions(&self, arm: usize, q0: &[f64], pairs_of_joints: bool) -> Vec<Vec<f64>> {
        let mut out = Vec::new();
        if pairs_of_joints {
            let h = std::f64::consts::FRAC_1_SQRT_2;
            for i in 0..ARM_DOF {
                for j in i + 1..ARM_DOF {
                    for (si, sj) in [(h, h), (h, -h), (-h, h), (-h, -h)] {
                        let mut d = vec![0.0; ARM_DOF];
                        d[i] = si;
                        d[j] = sj;
                        out.push(d);
                    }
                }
            }
            return out;
        }
        let rest = &self.setup.rest[arm];
        let to_rest: Vec<f64> = rest.iter().zip(q0).map(|(r, q)| r - q).collect();
        let n = to_rest.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n > 1e-9 {
            out.push(to_rest.iter().map(|x| x / n).collect());
        }
        for j in 0..ARM_DOF {
            for sign in [1.0, -1.0] {
                let mut d = vec![0.0; ARM_DOF];
                d[j] = sign;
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
