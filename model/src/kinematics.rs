//! Serial chains cut out of the tree for the solvers: forward kinematics of the tip and the
//! geometric Jacobian, with fixed joints folded into the moving ones so the inner loops touch
//! only what moves, and a provable bound on where the tip can reach ([`ReachBound`]), which
//! lets the inverse kinematics refuse a target no configuration attains without iterating.

use nalgebra::{Isometry3, Matrix6xX, Unit, Vector3, Vector6};

use crate::error::ModelError;
use crate::tree::{JointKind, JointLimits, RobotModel};

/// Most variables a [`Chain`] may have; solvers keep fixed-size workspaces of this size.
pub const MAX_CHAIN_DOF: usize = 12;

#[derive(Clone, Debug)]
struct Segment {
    /// Fixed transform from the previous moving joint's frame to this joint's frame.
    pre: Isometry3<f64>,
    axis: Unit<Vector3<f64>>,
    prismatic: bool,
    /// Index of the chain variable that drives this joint.
    var: usize,
    multiplier: f64,
    offset: f64,
}

/// A moving joint's axis and origin in the chain base frame, for one Jacobian evaluation.
#[derive(Clone, Copy, Default)]
struct JointFrame {
    axis: Vector3<f64>,
    origin: Vector3<f64>,
    prismatic: bool,
    var: usize,
    multiplier: f64,
}

/// A serial chain from a base link to a tip link of a [`RobotModel`].
///
/// Its variables are the model variables that drive joints on the path, in path order; a mimic
/// joint on the path counts towards its leader. Joint values passed to a chain are chain
/// variables, not whole-model vectors.
#[derive(Clone, Debug)]
pub struct Chain {
    base: String,
    tip: String,
    segments: Vec<Segment>,
    tail: Isometry3<f64>,
    variable_indices: Vec<usize>,
    variable_names: Vec<String>,
    limits: Vec<JointLimits>,
    continuous: Vec<bool>,
    reach: Option<ReachBound>,
}

/// A provable outer bound on the tip poses a [`Chain`] attains, over every value of every
/// variable (joint limits ignored, which only makes the bound larger).
///
/// The *wrist point* `W` is the point where the trailing revolute axes meet (for the PR2 arm,
/// forearm roll, wrist flex and wrist roll meet at the wrist flex origin; without such a
/// group, a point on the last axis, or the tip itself): it is fixed in the tip frame, so a
/// target pose fixes where `W` must be. Before the wrist, each revolute joint `i` turns
/// everything after it about an axis through its origin `o_i`, so the distance from `o_i` to
/// the next joint's origin `o_(i+1)` (fixed after joint `i`) never changes, and by the triangle
/// inequality `|W - o_1| <= sum |o_(i+1) - o_i| =: reach` whatever the joints do. The first joint
/// carries `o_1` round a circle about its axis. A target whose wrist point lies further than
/// `reach` from that circle has no solution. Chains with a prismatic joint before the wrist get
/// no bound (`Chain::reach_bound` is `None`).
#[derive(Clone, Debug, PartialEq)]
pub struct ReachBound {
    /// The wrist point in the tip frame.
    wrist_in_tip: Vector3<f64>,
    /// Where the shoulder point `o_1` can be: a circle (centre, unit axis, radius) in the base
    /// frame; radius 0 and any axis when it does not move.
    circle: (Vector3<f64>, Vector3<f64>, f64),
    /// Largest distance of the wrist point from the shoulder point (m).
    reach: f64,
}

/// Distance (m) within which a point counts as lying on a joint axis when the wrist point is
/// found: far below any link length, far above the rounding of the frames.
const ON_AXIS: f64 = 1e-9;

impl ReachBound {
    /// The bound of a chain of `segments` with tip offset `tail` after the last one, from the
    /// frames at the joint values `offset` (any configuration gives the same bound).
    fn of(segments: &[Segment], tail: &Isometry3<f64>) -> Option<ReachBound> {
        // Frames of the segments' joints in the base frame (after `pre`, before the motion).
        let mut frames = Vec::with_capacity(segments.len());
        let mut pose = Isometry3::identity();
        for s in segments {
            pose *= s.pre;
            frames.push(pose);
            pose *= Chain::segment_motion_value(s, s.offset);
        }
        let tip = pose * tail;
        let n = segments.len();
        let origin = |i: usize| frames[i].translation.vector;
        let axis = |i: usize| frames[i].rotation * segments[i].axis.into_inner();
        let revolute = |i: usize| !segments[i].prismatic;
        let on_axis = |i: usize, p: &Vector3<f64>| {
            let d = p - origin(i);
            (d - axis(i) * axis(i).dot(&d)).norm() <= ON_AXIS
        };
        // The wrist point and the first segment of the group of axes through it.
        let (wrist, mut k) = if n >= 2 && revolute(n - 1) && revolute(n - 2) {
            match axes_meet(origin(n - 2), axis(n - 2), origin(n - 1), axis(n - 1)) {
                Some(w) => (w, n - 2),
                None => (origin(n - 1), n - 1),
            }
        } else if n >= 1 && revolute(n - 1) {
            (origin(n - 1), n - 1)
        } else {
            (tip.translation.vector, n)
        };
        while k > 0 && revolute(k - 1) && on_axis(k - 1, &wrist) {
            k -= 1;
        }
        if (0..k).any(|i| !revolute(i)) {
            return None;
        }
        let wrist_in_tip = tip.inverse_transform_point(&wrist.into()).coords;
        if k == 0 {
            // every joint turns about the wrist point: it stays where it is
            return Some(ReachBound {
                wrist_in_tip,
                circle: (wrist, Vector3::z(), 0.0),
                reach: 0.0,
            });
        }
        // The points o_1 .. o_(k-1), W; o_1 turns about the first axis.
        let mut points: Vec<Vector3<f64>> = (1..k).map(origin).collect();
        points.push(wrist);
        let reach = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        let (o0, u0) = (origin(0), axis(0));
        let rel = points[0] - o0;
        let along = u0.dot(&rel);
        let circle = (o0 + u0 * along, u0, (rel - u0 * along).norm());
        Some(ReachBound {
            wrist_in_tip,
            circle,
            reach,
        })
    }

    /// The wrist point in the tip frame (fixed whatever the joints do).
    pub fn wrist_in_tip(&self) -> Vector3<f64> {
        self.wrist_in_tip
    }

    /// Largest distance of the wrist point from the shoulder point (m).
    pub fn reach(&self) -> f64 {
        self.reach
    }

    /// How far (m) the wrist point of a tip pose `target` (base frame) lies from the circle
    /// that the shoulder point can be on; at most [`reach`](Self::reach) for every attainable
    /// pose.
    pub fn wrist_distance(&self, target: &Isometry3<f64>) -> f64 {
        let w = target * nalgebra::Point3::from(self.wrist_in_tip);
        let (c, u, radius) = self.circle;
        let rel = w.coords - c;
        let h = u.dot(&rel);
        let rho = (rel - u * h).norm();
        (h * h + (rho - radius) * (rho - radius)).sqrt()
    }
}

/// The point where two axis lines (point, unit direction) meet, if they do (within
/// [`ON_AXIS`]) and are not parallel.
fn axes_meet(
    p1: Vector3<f64>,
    u1: Vector3<f64>,
    p2: Vector3<f64>,
    u2: Vector3<f64>,
) -> Option<Vector3<f64>> {
    let b = u1.dot(&u2);
    let denom = 1.0 - b * b;
    if denom < 1e-12 {
        return None;
    }
    let r = p1 - p2;
    let (d, e) = (u1.dot(&r), u2.dot(&r));
    let s = (b * e - d) / denom;
    let t = (e - b * d) / denom;
    let (c1, c2) = (p1 + u1 * s, p2 + u2 * t);
    ((c1 - c2).norm() <= ON_AXIS).then(|| (c1 + c2) / 2.0)
}

impl RobotModel {
    /// The serial chain from link `base` to link `tip`.
    pub fn chain(&self, base: &str, tip: &str) -> Result<Chain, ModelError> {
        let base_id = self.link_id(base)?;
        let tip_id = self.link_id(tip)?;
        let path = self.path(base_id, tip_id)?;
        let mut segments = Vec::new();
        let mut pre = Isometry3::identity();
        let mut variable_indices: Vec<usize> = Vec::new();
        for jid in path {
            let j = &self.joints()[jid.0];
            if j.kind == JointKind::Fixed {
                pre *= j.origin;
                continue;
            }
            let (model_var, multiplier, offset) = match (j.variable, j.mimic) {
                (Some(v), _) => (v, 1.0, 0.0),
                (None, Some(m)) => match self.joints()[m.leader.0].variable {
                    Some(v) => (v, m.multiplier, m.offset),
                    None => continue,
                },
                (None, None) => continue,
            };
            let var = match variable_indices.iter().position(|&v| v == model_var) {
                Some(p) => p,
                None => {
                    variable_indices.push(model_var);
                    variable_indices.len() - 1
                }
            };
            segments.push(Segment {
                pre: pre * j.origin,
                axis: j.axis,
                prismatic: j.kind == JointKind::Prismatic,
                var,
                multiplier,
                offset,
            });
            pre = Isometry3::identity();
        }
        if variable_indices.len() > MAX_CHAIN_DOF || segments.len() > 2 * MAX_CHAIN_DOF {
            return Err(ModelError::ChainTooLong {
                base: base.into(),
                tip: tip.into(),
                dof: variable_indices.len(),
                max: MAX_CHAIN_DOF,
            });
        }
        let vars = self.variables();
        let reach = ReachBound::of(&segments, &pre);
        Ok(Chain {
            reach,
            base: base.to_string(),
            tip: tip.to_string(),
            segments,
            tail: pre,
            variable_names: variable_indices
                .iter()
                .map(|&v| vars[v].name.clone())
                .collect(),
            limits: variable_indices.iter().map(|&v| vars[v].limits).collect(),
            continuous: variable_indices
                .iter()
                .map(|&v| vars[v].continuous)
                .collect(),
            variable_indices,
        })
    }
}

impl Chain {
    /// Name of the base link.
    pub fn base(&self) -> &str {
        &self.base
    }

    /// Name of the tip link.
    pub fn tip(&self) -> &str {
        &self.tip
    }

    /// Number of chain variables.
    pub fn dof(&self) -> usize {
        self.variable_indices.len()
    }

    /// For each chain variable, its index in the model's joint vector.
    pub fn variable_indices(&self) -> &[usize] {
        &self.variable_indices
    }

    /// Names of the chain variables.
    pub fn variable_names(&self) -> &[String] {
        &self.variable_names
    }

    /// Limits of the chain variables.
    pub fn limits(&self) -> &[JointLimits] {
        &self.limits
    }

    /// Which chain variables are continuous joints (no limits, wrap around).
    pub fn continuous(&self) -> &[bool] {
        &self.continuous
    }

    /// Puts each continuous joint of `q` on the turn nearest its value in `reference` (the
    /// same link poses: a continuous joint's value is an angle, and a move between the two
    /// then turns it the short way, at most half a turn).
    pub fn nearest_turns(&self, q: &mut [f64], reference: &[f64]) {
        for ((v, &r), &c) in q.iter_mut().zip(reference).zip(&self.continuous) {
            if c {
                *v = r + crate::math::wrap_angle(*v - r);
            }
        }
    }

    /// The chain variable that turns the tip about its own x axis, if there is one: the last
    /// moving joint, continuous and revolute, driven one to one by a variable that drives no
    /// other joint, whose axis runs along the tip's x axis through the tip's origin (the PR2's
    /// wrist roll, for its gripper tool frame). Changing that variable by `a` rotates the tip
    /// by `a` about its x axis and moves nothing else, at every configuration: the joint is the
    /// last one, so its axis is fixed in the tip frame. Read from the model, not assumed.
    pub fn tip_roll(&self) -> Option<usize> {
        let last = self.segments.last()?;
        let var = last.var;
        if last.prismatic
            || !self.continuous.get(var).copied().unwrap_or(false)
            || (last.multiplier.abs() - 1.0).abs() > 1e-12
            || self.segments.iter().filter(|s| s.var == var).count() != 1
        {
            return None;
        }
        // the axis in the tip frame and its distance from the tip origin, fixed by `tail`
        let tail_inv = self.tail.inverse();
        let axis = tail_inv.rotation * last.axis.into_inner();
        let origin = tail_inv.translation.vector;
        let off_axis = origin - axis * axis.dot(&origin);
        (axis.cross(&Vector3::x()).norm() < 1e-9 && off_axis.norm() < 1e-9).then_some(var)
    }

    /// Chain variables drawn uniformly within the limits (continuous joints over one turn),
    /// written into `out` (at least [`dof`](Self::dof) long).
    pub fn random_configuration_into(&self, rng: &mut impl rand::Rng, out: &mut [f64]) {
        for ((o, l), &c) in out.iter_mut().zip(&self.limits).zip(&self.continuous) {
            *o = crate::tree::sample_variable(l, c, rng);
        }
    }

    /// Chain variables drawn uniformly within the limits.
    pub fn random_configuration(&self, rng: &mut impl rand::Rng) -> Vec<f64> {
        let mut q = vec![0.0; self.dof()];
        self.random_configuration_into(rng, &mut q);
        q
    }

    /// Copies the chain variables out of a whole-model joint vector.
    pub fn extract(&self, model_q: &[f64], out: &mut [f64]) {
        for (o, &i) in out.iter_mut().zip(&self.variable_indices) {
            *o = model_q[i];
        }
    }

    /// Writes chain variables into a whole-model joint vector.
    pub fn insert(&self, q: &[f64], model_q: &mut [f64]) {
        for (&v, &i) in q.iter().zip(&self.variable_indices) {
            model_q[i] = v;
        }
    }

    /// Checks chain variables: length, finite, within limits.
    pub fn check(&self, q: &[f64]) -> Result<(), ModelError> {
        if q.len() != self.dof() {
            return Err(ModelError::WrongLength {
                expected: self.dof(),
                got: q.len(),
            });
        }
        for ((name, l), &value) in self.variable_names.iter().zip(&self.limits).zip(q) {
            if !value.is_finite() {
                return Err(ModelError::NonFiniteValue {
                    joint: name.clone(),
                    value,
                });
            }
            if !l.contains(value, 1e-9) {
                return Err(ModelError::OutOfLimits {
                    joint: name.clone(),
                    value,
                    lower: l.lower,
                    upper: l.upper,
                });
            }
        }
        Ok(())
    }

    /// The provable bound on where the tip reaches (`None` for a chain with a prismatic joint
    /// before its wrist point).
    pub fn reach_bound(&self) -> Option<&ReachBound> {
        self.reach.as_ref()
    }

    #[inline]
    fn segment_motion(s: &Segment, q: &[f64]) -> Isometry3<f64> {
        Self::segment_motion_value(s, s.multiplier * q[s.var] + s.offset)
    }

    #[inline]
    fn segment_motion_value(s: &Segment, value: f64) -> Isometry3<f64> {
        if s.prismatic {
            Isometry3::from_parts(
                nalgebra::Translation3::from(s.axis.into_inner() * value),
                nalgebra::UnitQuaternion::identity(),
            )
        } else {
            Isometry3::from_parts(
                nalgebra::Translation3::identity(),
                nalgebra::UnitQuaternion::from_axis_angle(&s.axis, value),
            )
        }
    }

    /// Pose of the tip in the base frame. `q` holds the chain variables.
    #[inline]
    pub fn fk(&self, q: &[f64]) -> Isometry3<f64> {
        debug_assert_eq!(q.len(), self.dof());
        let mut pose = Isometry3::identity();
        for s in &self.segments {
            pose = pose * s.pre * Self::segment_motion(s, q);
        }
        pose * self.tail
    }

    /// Tip pose and geometric Jacobian (rows: linear velocity, then angular velocity, both in
    /// the base frame; one column per chain variable), written into `columns` without
    /// allocating. `columns` needs at least [`dof`](Self::dof) entries.
    #[inline]
    pub fn fk_jacobian_into(&self, q: &[f64], columns: &mut [Vector6<f64>]) -> Isometry3<f64> {
        debug_assert_eq!(q.len(), self.dof());
        for c in columns.iter_mut().take(self.dof()) {
            *c = Vector6::zeros();
        }
        // First pass: joint frames and axes in the base frame; store axis and origin in the
        // column temporarily, then fold in the tip position once it is known.
        let mut pose = Isometry3::identity();
        let mut frames = [JointFrame::default(); MAX_CHAIN_DOF * 2];
        let n = self.segments.len().min(frames.len());
        for (k, s) in self.segments.iter().take(n).enumerate() {
            pose *= s.pre;
            let axis = pose.rotation * s.axis.into_inner();
            frames[k] = JointFrame {
                axis,
                origin: pose.translation.vector,
                prismatic: s.prismatic,
                var: s.var,
                multiplier: s.multiplier,
            };
            pose *= Self::segment_motion(s, q);
        }
        let tip = pose * self.tail;
        let p_tip = tip.translation.vector;
        for f in frames.iter().take(n) {
            let col = &mut columns[f.var];
            if f.prismatic {
                col.fixed_rows_mut::<3>(0).axpy(f.multiplier, &f.axis, 1.0);
            } else {
                let lin = f.axis.cross(&(p_tip - f.origin));
                col.fixed_rows_mut::<3>(0).axpy(f.multiplier, &lin, 1.0);
                col.fixed_rows_mut::<3>(3).axpy(f.multiplier, &f.axis, 1.0);
            }
        }
        tip
    }

    /// The geometric Jacobian as a 6 x dof matrix (linear rows first), in the base frame.
    pub fn jacobian(&self, q: &[f64]) -> Matrix6xX<f64> {
        let mut cols = [Vector6::zeros(); MAX_CHAIN_DOF];
        self.fk_jacobian_into(q, &mut cols);
        Matrix6xX::from_columns(&cols[..self.dof()])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Translation3, UnitQuaternion};
    use rand::{Rng, SeedableRng};

    fn pr2() -> RobotModel {
        RobotModel::from_urdf_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/pr2.urdf"))
            .unwrap()
    }

    /// `nearest_turns` moves only the continuous joints (the forearm and wrist rolls), by whole
    /// turns, to within half a turn of the reference, and keeps the tool pose.
    #[test]
    fn nearest_turns_moves_continuous_joints_by_whole_turns_only() {
        let m = pr2();
        let chain = m.chain("torso_lift_link", "r_gripper_tool_frame").unwrap();
        let tau = std::f64::consts::TAU;
        let reference = [0.1, 0.2, -0.3, -1.0, -3.5, -1.0, -3.6];
        let mut q = [0.2, 0.1, -0.4, -1.1, -3.5 + 2.5, -0.9, 0.7];
        let before = q;
        chain.nearest_turns(&mut q, &reference);
        let mut moved = 0;
        for i in 0..q.len() {
            let d = q[i] - before[i];
            if chain.continuous()[i] {
                assert!((q[i] - reference[i]).abs() <= std::f64::consts::PI + 1e-12);
                let turns = d / tau;
                assert!((turns - turns.round()).abs() < 1e-12, "joint {i} by {d}");
                moved += usize::from(d != 0.0);
            } else {
                assert_eq!(d, 0.0, "joint {i} is not continuous");
            }
        }
        // the wrist roll 0.7 is 4.3 rad from -3.6: one turn down
        assert_eq!(moved, 1);
        assert!((q[6] - (0.7 - tau)).abs() < 1e-12);
        let (a, b) = (chain.fk(&before), chain.fk(&q));
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-9);
    }

    /// The PR2's wrist roll turns the gripper tool frame about its own x axis (the approach):
    /// a half turn of it is the tool frame rotated by pi about x, at any configuration. Chains
    /// that end elsewhere have no such joint.
    #[test]
    fn the_wrist_roll_turns_the_tool_frame_about_its_approach_axis() {
        let m = pr2();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for p in ["l", "r"] {
            let chain = m
                .chain("torso_lift_link", &format!("{p}_gripper_tool_frame"))
                .unwrap();
            assert_eq!(chain.tip_roll(), Some(6));
            let half = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
            for _ in 0..100 {
                let q = chain.random_configuration(&mut rng);
                let mut turned = q.clone();
                turned[6] += std::f64::consts::PI;
                let (a, b) = (chain.fk(&q) * half, chain.fk(&turned));
                assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
                assert!(a.rotation.angle_to(&b.rotation) < 1e-9);
            }
        }
        // chains that end at a limited joint: the wrist flex, the upper arm roll, a finger
        for tip in [
            "r_wrist_flex_link",
            "r_upper_arm_link",
            "r_gripper_l_finger_link",
        ] {
            assert_eq!(
                m.chain("torso_lift_link", tip).unwrap().tip_roll(),
                None,
                "{tip}"
            );
        }
    }

    /// The PR2 arm's wrist point is the wrist flex origin (where forearm roll, wrist flex and
    /// wrist roll meet), 0.18 m behind the tool frame, and it reaches the upper arm (0.4 m)
    /// plus the forearm (0.321 m) from the shoulder lift origin, which the shoulder pan carries
    /// round a circle of 0.1 m: the URDF's numbers.
    #[test]
    fn the_pr2_arm_has_a_spherical_wrist_and_reaches_upper_arm_plus_forearm() {
        let m = pr2();
        for p in ["l", "r"] {
            let chain = m
                .chain("torso_lift_link", &format!("{p}_gripper_tool_frame"))
                .unwrap();
            let b = chain
                .reach_bound()
                .expect("an all-revolute chain has a bound");
            assert!((b.wrist_in_tip() - Vector3::new(-0.18, 0.0, 0.0)).norm() < 1e-12);
            assert!((b.reach() - 0.721).abs() < 1e-12, "{}", b.reach());
            assert!((b.circle.2 - 0.1).abs() < 1e-12);
        }
    }

    /// No pose the chain attains lies beyond the bound: forward kinematics of random
    /// configurations, inside the limits and far outside them (the bound ignores limits), for
    /// both arms and for chains that start or end elsewhere (a shorter group at the wrist, a
    /// chain through the torso's prismatic joint, which gets no bound).
    #[test]
    fn no_attainable_pose_lies_beyond_the_reach_bound() {
        let m = pr2();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let mut closest = f64::INFINITY;
        for (base, tip) in [
            ("torso_lift_link", "l_gripper_tool_frame"),
            ("torso_lift_link", "r_gripper_tool_frame"),
            ("torso_lift_link", "r_wrist_flex_link"),
            ("r_shoulder_pan_link", "r_forearm_link"),
            ("r_upper_arm_link", "r_gripper_palm_link"),
        ] {
            let chain = m.chain(base, tip).unwrap();
            let b = chain.reach_bound().unwrap();
            for k in 0..3000 {
                let q: Vec<f64> = if k % 2 == 0 {
                    chain.random_configuration(&mut rng)
                } else {
                    (0..chain.dof())
                        .map(|_| rng.random_range(-7.0..7.0))
                        .collect()
                };
                let d = b.wrist_distance(&chain.fk(&q));
                assert!(
                    d <= b.reach() + 1e-12,
                    "{base} -> {tip}: {d} > {}",
                    b.reach()
                );
                closest = closest.min(b.reach() - d);
            }
        }
        // the bound is tight: the arm stretched out attains it
        assert!(closest < 0.01, "{closest}");
        // the torso's prismatic joint before the wrist: no bound is claimed
        let through_torso = m.chain("base_link", "r_gripper_tool_frame").unwrap();
        assert!(through_torso.reach_bound().is_none());
    }

    /// Targets just beyond the bound are refused without an iteration; the same wrist point
    /// just inside is left to the solver.
    #[test]
    fn ik_refuses_a_target_beyond_reach_before_iterating() {
        let m = pr2();
        let chain = m.chain("torso_lift_link", "r_gripper_tool_frame").unwrap();
        let solver = crate::ik::IkSolver::new(chain.clone(), crate::ik::IkConfig::default());
        let b = chain.reach_bound().unwrap().clone();
        // The arm stretched straight ahead: the wrist point at the reach, tool along +x.
        let (c, _, r) = b.circle;
        let wrist = c + Vector3::new(r + b.reach(), 0.0, 0.0);
        let at = |dx: f64| {
            Isometry3::from_parts(
                Translation3::from(wrist + Vector3::new(dx + 0.18, 0.0, 0.0)),
                UnitQuaternion::identity(),
            )
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let seed = vec![0.0; chain.dof()];
        match solver.solve(&at(1e-3), &seed, &mut rng) {
            Err(crate::ik::IkError::OutOfReach { distance, reach }) => {
                assert!(distance > reach && reach > b.reach(), "{distance} {reach}");
            }
            other => panic!("{other:?}"),
        }
        let sol = solver.solve(&at(-1e-3), &seed, &mut rng).unwrap();
        let tip = chain.fk(&sol.q) * Point3::origin();
        assert!((tip.coords - at(-1e-3).translation.vector).norm() < 1e-5);
    }
}
