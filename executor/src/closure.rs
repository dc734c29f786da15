//! Closure error of the closed chain: for each gripper that holds a grasp, the distance between
//! its tool frame (forward kinematics of the commanded joints) and the grasp point on the chair
//! at the chair angle the command holds it at. Reported every cycle; allocation-free after
//! construction. The arms' chains and the grasp set are given by the caller (from the scene and
//! the grasp file), so no robot's names are written here.

use ipc_types::capacity::MAX_GRIPPERS;
use model::{Chain, LinkId, RobotModel};
use nalgebra::Isometry3;

use crate::config::ConfigError;

/// One grasp: the chair link it is on and the tool frame's pose in that link's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspPoint {
    /// Chair link name.
    pub link: String,
    /// Tool frame pose in the link frame.
    pub pose: Isometry3<f64>,
}

/// Forward kinematics of the grippers and of the chair's grasp points.
#[derive(Clone, Debug)]
pub struct ClosureModel {
    arms: Vec<Chain>,
    chair: RobotModel,
    chair_pose: Isometry3<f64>,
    grasps: Vec<(LinkId, Isometry3<f64>)>,
    chain_q: Vec<f64>,
    chair_q: Vec<f64>,
    chair_links: Vec<Isometry3<f64>>,
}

impl ClosureModel {
    /// `tips[g]` is gripper `g`'s tool frame link in `robot`; the chains start at the robot's
    /// root link. `chair_pose` is the chair root in the robot root frame; `grasps` is the grasp
    /// set, indexed by grasp id. The chair must have one joint variable.
    pub fn new(
        robot: &RobotModel,
        tips: &[&str],
        chair: RobotModel,
        chair_pose: Isometry3<f64>,
        grasps: &[GraspPoint],
    ) -> Result<ClosureModel, ConfigError> {
        if tips.len() > MAX_GRIPPERS {
            return Err(ConfigError::Closure(format!(
                "{} grippers, messages carry at most {MAX_GRIPPERS}",
                tips.len()
            )));
        }
        if chair.dof() != 1 {
            return Err(ConfigError::Closure(format!(
                "the chair has {} joint variables, the closure check needs exactly one",
                chair.dof()
            )));
        }
        let root = robot.link_name(robot.root_link()).to_string();
        let arms = tips
            .iter()
            .map(|t| robot.chain(&root, t))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| ConfigError::Closure(e.to_string()))?;
        let grasps = grasps
            .iter()
            .map(|g| {
                chair
                    .link_id(&g.link)
                    .map(|l| (l, g.pose))
                    .map_err(|e| ConfigError::Closure(e.to_string()))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let dof = arms.iter().map(Chain::dof).max().unwrap_or(0);
        let links = chair.links().len();
        Ok(ClosureModel {
            arms,
            chair,
            chair_pose,
            grasps,
            chain_q: vec![0.0; dof],
            chair_q: vec![0.0; 1],
            chair_links: vec![Isometry3::identity(); links],
        })
    }

    /// Number of grippers.
    pub fn grippers(&self) -> usize {
        self.arms.len()
    }

    /// Gripper `g`'s tool frame pose in the robot root frame for robot joints `q`.
    pub fn tool_pose(&mut self, g: usize, q: &[f64]) -> Isometry3<f64> {
        let chain = &self.arms[g];
        let cq = &mut self.chain_q[..chain.dof()];
        chain.extract(q, cq);
        chain.fk(cq)
    }

    /// Grasp `id`'s tool frame pose on the chair at angle `theta`, in the robot root frame
    /// (`None` for an unknown id).
    pub fn grasp_pose(&mut self, id: u32, theta: f64) -> Option<Isometry3<f64>> {
        let &(link, pose) = self.grasps.get(id as usize)?;
        self.chair_q[0] = theta;
        self.chair
            .link_poses_into(&self.chair_q, &mut self.chair_links);
        Some(self.chair_pose * self.chair_links[link.0] * pose)
    }

    /// Number of grasps (ids `0..n`).
    pub fn grasp_count(&self) -> usize {
        self.grasps.len()
    }

    /// Whether grasp `id`'s point moves when the chair joint does (it is on a link the joint
    /// moves): held, such a grasp fixes the chair angle through the arm's joints. Compared at
    /// chair angles 0 and 1 rad; `false` for an unknown id.
    pub fn grasp_moves_with_chair(&mut self, id: u32) -> bool {
        match (self.grasp_pose(id, 0.0), self.grasp_pose(id, 1.0)) {
            (Some(a), Some(b)) => {
                (a.translation.vector - b.translation.vector).norm() > 1e-9
                    || a.rotation.angle_to(&b.rotation) > 1e-9
            }
            _ => false,
        }
    }

    /// For each gripper holding a grasp (`held[g]`), the distance (m) of its tool frame from
    /// the grasp point at chair angle `theta`; 0 for free grippers. Unknown grasp ids give
    /// `inf` (the closure cannot be checked).
    pub fn errors(&mut self, q: &[f64], theta: f64, held: &[Option<u32>], out: &mut [f64]) {
        for (g, o) in out.iter_mut().enumerate() {
            *o = 0.0;
            let Some(Some(id)) = held.get(g).copied() else {
                continue;
            };
            if g >= self.arms.len() {
                continue;
            }
            let tool = self.tool_pose(g, q);
            *o = match self.grasp_pose(id, theta) {
                Some(p) => (tool.translation.vector - p.translation.vector).norm(),
                None => f64::INFINITY,
            };
        }
    }
}
