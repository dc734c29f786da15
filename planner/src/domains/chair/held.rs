//! The chair angle that a start state's held grasps imply.
//!
//! A gripper that holds a chair link the chair joint moves fixes the chair angle through the
//! arm's kinematics. The joint encoders give that angle far more precisely than a camera
//! estimate, which lags while the chair moves and is noisy when it rests. The planner node
//! starts a request whose grippers hold such a link from this angle rather than from the
//! estimate (`crate::node`). A stop in a chair step leaves the hands on the closed chain at
//! the angle the executor commanded, while the estimate lags the moving chair, or holds the
//! angle of the last frame the estimator accepted where the camera sees no tag on a moving
//! link (before the scene's front-tube tags, from about 45 to 80 degrees of the fold). From
//! such an estimate the held grasps are centimetres from the hands, and a
//! closed chain planned from there does not hold the chair (the independent validator refuses
//! it).

use nalgebra::{Isometry3, Vector3};

use super::reachability::AT_GRASP_TOL;
use super::{ChairDomain, ARM_DOF};
use crate::stance::GraspId;
use crate::state::WorldState;

/// Samples of the coarse scan over the search window (the golden-section refinement then
/// brackets the best sample with its two neighbours).
const SCAN_SAMPLES: usize = 33;
/// The refinement stops when its bracket is this narrow (rad).
const ANGLE_RESOLUTION: f64 = 1e-9;
/// A grasp whose target moves less than this (m) over the window is on a link the chair joint
/// does not move (the chair's base): it says nothing of the angle.
const MOVES_AT_LEAST: f64 = 1e-6;

/// The chair angle a start's held grasps imply, and how well they agree with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldAngle {
    /// The angle (rad) that brings the held grasps nearest the tool frames.
    pub angle: f64,
    /// At that angle, the largest distance (m) from a holding arm's tool frame to its grasp.
    pub residual_m: f64,
    /// The held grasps on links the chair joint moves (those that fix the angle).
    pub grasps: usize,
}

impl HeldAngle {
    /// The distance (m) within which a tool frame is at its grasp: the domain's at-grasp
    /// tolerance, where a grasp step ends.
    pub const TOLERANCE_M: f64 = AT_GRASP_TOL;

    /// Whether every holding tool frame is at its grasp at [`HeldAngle::angle`] (within
    /// [`HeldAngle::TOLERANCE_M`]).
    pub fn hands_at_grasps(&self) -> bool {
        self.residual_m < Self::TOLERANCE_M
    }
}

/// One held grasp that fixes the angle: its arm's tool position, its link and the grasp pose
/// in the form the arm holds.
struct Hold {
    tool: Vector3<f64>,
    link: model::LinkId,
    pose: Isometry3<f64>,
}

impl ChairDomain {
    /// The chair angle within `window` rad of `start`'s angle (the estimate) that brings the
    /// grasps `start`'s stance holds nearest the arms' tool frames, for the held grasps on links
    /// the chair joint moves; `None` when no held grasp is on such a link (nothing held, or only
    /// the chair's base). The window is clipped to the chair joint's range. Each half-turn
    /// symmetric grasp is taken in the form nearer its arm's tool frame, as the planner holds
    /// it ([`ChairDomain::grasp_target_near`]).
    pub fn held_angle(&self, start: &WorldState, window: f64) -> Option<HeldAngle> {
        let estimate = *start.object.first()?;
        if !estimate.is_finite() || !window.is_finite() || window < 0.0 {
            return None;
        }
        let (lo, hi) = self.chair_joint_range(estimate, window);
        // an estimate beyond the joint's range (noise at a limit) has no link poses
        let inside = estimate.clamp(lo, hi);
        let holds: Vec<Hold> = start
            .stance
            .held()
            .filter_map(|(arm, g)| self.hold(start, arm, g, inside))
            .filter(|h| {
                let at = |theta| self.hold_target(h, theta);
                match (at(lo), at(hi), at(0.5 * (lo + hi))) {
                    (Some(a), Some(b), Some(m)) => {
                        (a - b).norm().max((a - m).norm()) > MOVES_AT_LEAST
                    }
                    _ => false,
                }
            })
            .collect();
        if holds.is_empty() {
            return None;
        }
        let cost = |theta: f64| -> f64 {
            holds
                .iter()
                .map(|h| {
                    self.hold_target(h, theta)
                        .map_or(f64::INFINITY, |t| (t - h.tool).norm_squared())
                })
                .sum()
        };
        let angle = minimise_on(lo, hi, cost);
        let residual_m = holds
            .iter()
            .map(|h| {
                self.hold_target(h, angle)
                    .map_or(f64::INFINITY, |t| (t - h.tool).norm())
            })
            .fold(0.0, f64::max);
        Some(HeldAngle {
            angle,
            residual_m,
            grasps: holds.len(),
        })
    }

    /// The largest distance (m) from a holding arm's tool frame to its grasp, over every grasp
    /// `start`'s stance holds (on any chair link), with the chair at the domain's pose and at
    /// the angle the held grasps imply ([`ChairDomain::held_angle`]; where none fixes it, at
    /// `start`'s angle clipped to the joint's range). `None` when nothing is held. A gripper
    /// holding the chair ties it to the hand: while this is within
    /// [`HeldAngle::TOLERANCE_M`], the arms' encoders say that the chair is where the domain
    /// has it, more precisely than a camera that sees few of its tags while the arms hold it.
    pub fn held_grasps_residual(&self, start: &WorldState, window: f64) -> Option<f64> {
        let estimate = *start.object.first()?;
        if !estimate.is_finite() || start.stance.held().next().is_none() {
            return None;
        }
        let angle = match self.held_angle(start, window) {
            Some(h) => h.angle,
            None if self.chair_continuous => estimate,
            None => estimate.clamp(self.chair_limits.0, self.chair_limits.1),
        };
        let worst = start
            .stance
            .held()
            .map(|(arm, g)| {
                self.hold(start, arm, g, angle)
                    .and_then(|h| self.hold_target(&h, angle).map(|t| (t - h.tool).norm()))
                    .unwrap_or(f64::INFINITY)
            })
            .fold(0.0, f64::max);
        Some(worst)
    }

    /// The window `[estimate - window, estimate + window]` clipped to the chair joint's range
    /// (a continuous joint has none).
    fn chair_joint_range(&self, estimate: f64, window: f64) -> (f64, f64) {
        let (mut lo, mut hi) = (estimate - window, estimate + window);
        if !self.chair_continuous {
            let (jl, jh) = self.chair_limits;
            lo = lo.max(jl);
            hi = hi.min(jh);
        }
        (lo, hi.max(lo))
    }

    /// Arm `arm` of `start` holding grasp `g`, in the form nearer its tool frame at chair angle
    /// `theta` (the form cannot change while it is held).
    fn hold(&self, start: &WorldState, arm: usize, g: GraspId, theta: f64) -> Option<Hold> {
        let chain = &self.arms.arms.get(arm)?.chain;
        let q = start.robot.get(arm * ARM_DOF..(arm + 1) * ARM_DOF)?;
        let tool = chain.fk(q);
        let link = self.grasp_link(g)?;
        let (pose, _) = self.grasp_form_near(g, theta, 0.0, &tool.rotation)?;
        Some(Hold {
            tool: tool.translation.vector,
            link,
            pose,
        })
    }

    /// Where hold `h`'s grasp is at chair angle `theta` (the chains' base frame).
    fn hold_target(&self, h: &Hold, theta: f64) -> Option<Vector3<f64>> {
        self.arms
            .target(&self.setup.chair, h.link, &h.pose, theta, 0.0)
            .map(|t| t.translation.vector)
    }
}

/// The minimiser of `f` on `[lo, hi]`: the best of a uniform scan, refined by golden-section
/// search between its two neighbours. The grasp points move on arcs about the chair's joints,
/// so over less than half a turn the cost has one basin, which the scan brackets; the scan
/// also keeps a minimum at an end of the window.
fn minimise_on(lo: f64, hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    if hi <= lo {
        return lo;
    }
    let step = (hi - lo) / (SCAN_SAMPLES - 1) as f64;
    let at = |i: usize| (lo + step * i as f64).min(hi);
    let best = (0..SCAN_SAMPLES)
        .map(|i| (i, f(at(i))))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(0, |(i, _)| i);
    let (mut a, mut b) = (
        at(best.saturating_sub(1)),
        at((best + 1).min(SCAN_SAMPLES - 1)),
    );
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = b - ratio * (b - a);
    let mut d = a + ratio * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    while b - a > ANGLE_RESOLUTION {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - ratio * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + ratio * (b - a);
            fd = f(d);
        }
    }
    let mid = 0.5 * (a + b);
    let best_sample = at(best);
    if f(best_sample) < f(mid) {
        best_sample
    } else {
        mid
    }
}

#[cfg(test)]
mod tests {
    use super::minimise_on;

    #[test]
    fn the_minimiser_finds_an_inner_minimum_and_an_end() {
        let x = minimise_on(-1.0, 1.0, |t| (t - 0.123_456_789).powi(2));
        assert!((x - 0.123_456_789).abs() < 1e-8, "{x}");
        // a minimum beyond the window: its end
        let x = minimise_on(0.0, 0.5, |t| (t - 0.9).powi(2));
        assert!((x - 0.5).abs() < 1e-8, "{x}");
        // an empty window
        assert_eq!(minimise_on(0.3, 0.3, |t| t), 0.3);
        // a cost that is not smooth (the largest of two arcs' errors)
        let x = minimise_on(0.0, 1.0, |t: f64| {
            (t - 0.4).abs().max(0.5 * (t - 0.42).abs())
        });
        assert!((x - 0.61 / 1.5).abs() < 1e-7, "{x}");
    }
}
