//! The plan handed back to whoever asked (the executor, the CLI): a list of steps, each with its
//! full joint path. Consuming a [`Plan`] needs nothing else from the planner.

use serde::{Deserialize, Serialize};

/// What a step does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepKind {
    /// A free arm moves along `path` to a grasp pose, then its gripper closes on the grasp. If
    /// the arm has just released another grasp, the path first backs off from it (the gripper is
    /// already open), then goes to the new grasp's pre-grasp pose and approaches.
    Grasp,
    /// A gripper opens, letting its grasp go, and its arm backs off along `path` to the
    /// pre-grasp pose; nothing else moves.
    Release,
    /// A free arm moves along `path` (for example to a goal posture); nothing is grasped.
    MoveArm,
    /// The object's joint moves (a closed-chain step: two grippers hold the two links the
    /// joint connects, and both arms follow `path`). A domain names it in its own words
    /// ([`crate::Domain::step_name`]).
    MoveObject,
}

impl StepKind {
    /// The kind's generic name (`grasp`, `release`, `move_arm`, `move_object`); a domain may
    /// name its steps otherwise ([`crate::Domain::step_name`]).
    pub fn generic_name(self) -> &'static str {
        match self {
            StepKind::Grasp => "grasp",
            StepKind::Release => "release",
            StepKind::MoveArm => "move_arm",
            StepKind::MoveObject => "move_object",
        }
    }
}

/// One step of a plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanStep {
    /// What the step does.
    pub kind: StepKind,
    /// The gripper index that grasps, releases or moves (none for an object move).
    pub gripper: Option<usize>,
    /// The gripper's name (for the PR2: `left` / `right`).
    pub arm: Option<String>,
    /// The grasp taken or released (its name in the grasp set).
    pub grasp: Option<String>,
    /// The grasp's index in the domain's grasp set.
    pub grasp_id: Option<u32>,
    /// Object joint state at the start of the step.
    pub object_from: Vec<f64>,
    /// Object joint state at the end of the step.
    pub object_to: Vec<f64>,
    /// The joint path: one row per point, each row the robot variables then the object
    /// variables, in the order of [`Plan::robot_joints`] then [`Plan::object_joints`]. The first
    /// row is the state at the start of the step, the last the state at its end.
    pub path: Vec<Vec<f64>>,
}

impl PlanStep {
    /// A step of `kind` by `gripper` (its index and name; none for an object move), taking or
    /// releasing `grasp` (its index and name), moving the object from `object_from` to
    /// `object_to` along `path`.
    pub fn new(
        kind: StepKind,
        gripper: Option<(usize, String)>,
        grasp: Option<(u32, String)>,
        object_from: Vec<f64>,
        object_to: Vec<f64>,
        path: Vec<Vec<f64>>,
    ) -> PlanStep {
        let (gripper, arm) = gripper.unzip();
        let (grasp_id, grasp) = grasp.unzip();
        PlanStep {
            kind,
            gripper,
            arm,
            grasp,
            grasp_id,
            object_from,
            object_to,
            path,
        }
    }

    /// Number of points in the path.
    pub fn path_len(&self) -> usize {
        self.path.len()
    }

    /// In a grasp step, the row where its approach begins (the pre-grasp pose): the approach
    /// is the step's last straight segment, densified at equal intervals, so it starts where
    /// the rows stop moving by the last row's interval (the other arms and the object do not
    /// move in a grasp step: their intervals are zero throughout). Were the transfer before it
    /// on the same line, the row found would lie on the transfer, which was certified with the
    /// gripper open too. `None` for other steps and for paths of fewer than two rows.
    pub fn approach_row(&self) -> Option<usize> {
        let rows = &self.path;
        let n = rows.len();
        let width = rows.first()?.len();
        if self.kind != StepKind::Grasp || n < 2 || rows.iter().any(|r| r.len() != width) {
            return None;
        }
        let diff = |i: usize, k: usize| rows[i + 1][k] - rows[i][k];
        let scale = (0..width).fold(0.0f64, |m, k| m.max(diff(n - 2, k).abs()));
        let mut j = n - 2;
        while j > 0
            && (0..width).all(|k| (diff(j - 1, k) - diff(n - 2, k)).abs() <= 1e-9 + 1e-6 * scale)
        {
            j -= 1;
        }
        Some(j)
    }
}

/// A multi-step plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Names of the robot variables, in path-row order.
    pub robot_joints: Vec<String>,
    /// Names of the object variables, after the robot's in each path row.
    pub object_joints: Vec<String>,
    /// Names of the grippers, by index.
    pub grippers: Vec<String>,
    /// The robot state the plan starts from.
    pub start_robot: Vec<f64>,
    /// The object state the plan starts from.
    pub start_object: Vec<f64>,
    /// The steps, in execution order.
    pub steps: Vec<PlanStep>,
}

impl Plan {
    /// Width of a path row (robot variables plus object variables).
    pub fn row_width(&self) -> usize {
        self.robot_joints.len() + self.object_joints.len()
    }

    /// Number of grasp changes made while the object's first variable is strictly between
    /// `from` and `to` (for the chair: regrasps mid-fold). A change of grip is a release then
    /// a new grasp; it is counted once, by its grasp step, when that step's object state is
    /// strictly inside the open interval (with a small tolerance).
    pub fn regrasps_mid_motion(&self, from: f64, to: f64) -> usize {
        let (lo, hi) = if from <= to { (from, to) } else { (to, from) };
        let eps = 1e-6;
        self.steps
            .iter()
            .filter(|s| s.kind == StepKind::Grasp)
            .filter(|s| {
                s.object_from
                    .first()
                    .is_some_and(|&x| x > lo + eps && x < hi - eps)
            })
            .count()
    }
}
