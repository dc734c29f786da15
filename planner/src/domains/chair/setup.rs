//! Loading and set-up of the chair domain: the models, the scene's arms, the grasp set and the
//! tuning ([`ChairSetup`], [`ChairConfig`]), read from a scene file ([`SetupPaths`]).

use model::collision::{CollisionWorld, Part};
use model::{LinkId, RobotModel};
use nalgebra::Isometry3;

use super::{ARMS, ARM_DOF};
use crate::motion::FreePathConfig;

/// Errors setting up the chair domain.
#[derive(Debug, thiserror::Error)]
pub enum ChairError {
    /// A model query failed (missing link or joint, bad chain).
    #[error("model: {0}")]
    Model(#[from] model::ModelError),
    /// The chair model does not have exactly one independent variable.
    #[error("the chair model must have exactly one independent joint variable, it has {0}")]
    ChairDof(usize),
    /// A grasp names a link the chair does not have.
    #[error("grasp `{grasp}` is on link `{link}`, which the chair model does not have")]
    UnknownGraspLink {
        /// The grasp.
        grasp: String,
        /// The link.
        link: String,
    },
    /// A rest posture has the wrong length.
    #[error("rest posture of the {arm} arm has {got} values, expected {ARM_DOF}")]
    RestLength {
        /// The arm.
        arm: String,
        /// Its length.
        got: usize,
    },
    /// The scene's arms do not fit the robot.
    #[error("arms: {0}")]
    Arm(#[from] model::arms::ArmError),
    /// The scene does not describe the two arms the domain plans for, of [`ARM_DOF`] joints
    /// each, from one base link.
    #[error(
        "the chair domain needs {ARMS} arms of {ARM_DOF} chain joints from one base link: {0}"
    )]
    ArmLayout(String),
    /// No grasps.
    #[error("the grasp set is empty")]
    NoGrasps,
    /// The scene file could not be loaded.
    #[error("scene: {0}")]
    Scene(#[from] model::scene::SceneError),
    /// The grasp file could not be loaded.
    #[error("grasps: {0}")]
    Grasps(#[from] model::grasps::GraspError),
    /// The option values are unusable.
    #[error("bad option: {0}")]
    BadOption(String),
}

/// One grasp on the chair.
#[derive(Clone, Debug, PartialEq)]
pub struct ChairGrasp {
    /// Its name.
    pub name: String,
    /// The chair link it is on.
    pub link: String,
    /// The gripper tool frame's pose in that link's frame.
    pub pose: Isometry3<f64>,
    /// For a half-turn-symmetric grasp (`model::grasps::Grasp::half_turn_symmetric`), its
    /// other form: `pose` turned half a turn about the approach axis, which holds the chair
    /// the same way.
    pub turned: Option<Isometry3<f64>>,
    /// The fingers' opening while it is held (m; `model::grasps::Grasp::opening`): collision
    /// checks of a state that holds it put that gripper's fingers there. `None`: open.
    pub opening: Option<f64>,
}

impl ChairGrasp {
    /// The tool-frame poses (link frame) that hold this grasp: `pose`, then `turned`.
    pub fn poses(&self) -> impl Iterator<Item = Isometry3<f64>> + '_ {
        std::iter::once(self.pose).chain(self.turned)
    }
}

/// Everything the chair domain is built from: models, where things are, grasps.
#[derive(Clone, Debug)]
pub struct ChairSetup {
    /// The robot (PR2).
    pub robot: RobotModel,
    /// The chair.
    pub chair: RobotModel,
    /// The robot root's pose in the world frame (the floor is the world's `z = 0` plane).
    pub robot_base: Isometry3<f64>,
    /// The chair's root (back) pose in the robot's root frame.
    pub chair_pose: Isometry3<f64>,
    /// The robot joint held fixed during planning (the scene's `torso_joint`).
    pub torso_joint: String,
    /// Its value during planning (the scene's `torso_lift`).
    pub torso: f64,
    /// The arms, in gripper order (the scene's `[[robot.arms]]`).
    pub arms: Vec<model::arms::Arm>,
    /// Rest posture of each arm (left, right), chain variable order.
    pub rest: [Vec<f64>; ARMS],
    /// The grasp set.
    pub grasps: Vec<ChairGrasp>,
}

/// Where the setup files are. `None` fields fall back to what the scene file names.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SetupPaths {
    /// The scene file (robot base, torso value, rest postures, chair pose, default files).
    pub scene: std::path::PathBuf,
    /// Robot URDF instead of the scene's.
    pub robot: Option<std::path::PathBuf>,
    /// Chair URDF instead of the scene's.
    pub object: Option<std::path::PathBuf>,
    /// Grasp file instead of the scene's.
    pub grasps: Option<std::path::PathBuf>,
    /// Densify the grasp set (`GraspSet::densified(n)`), for the scaling benchmark.
    pub densify: usize,
}

impl ChairSetup {
    /// The robot's joint vector with the torso at its planning height and every other joint
    /// at 0 (arm joints are filled in by whoever plans or replays them).
    pub fn base_configuration(&self) -> Vec<f64> {
        let mut q = self.robot.zero_configuration();
        // [`ChairSetup::load`] checked that the robot has the torso joint
        if let Ok(i) = self.robot.variable_index(&self.torso_joint) {
            q[i] = self.torso;
        }
        q
    }

    /// The name of arm (gripper) `i`, or `?` for an index past the arms.
    pub fn arm_name(&self, i: usize) -> &str {
        self.arms.get(i).map_or("?", |a| a.name())
    }

    /// The planner's collision world of this setup: the robot at its base pose, the chair at
    /// its pose, the floor, and the allowed-collision matrix (pairs that provably cannot touch,
    /// and pairs in contact in every one of `acm_samples` random states, a fixed seed). The
    /// validator builds its own world and does not use this one. The chair has no
    /// floor-contact model (its back legs stand on the floor, its leg frame swings through it
    /// when folding): chair-floor pairs are not checked.
    pub fn collision_world(&self, acm_samples: usize) -> Result<CollisionWorld, model::ModelError> {
        let mut world = CollisionWorld::new(
            self.robot.clone(),
            self.robot_base,
            Some((self.chair.clone(), self.robot_base * self.chair_pose)),
            true,
        )?;
        world.compute_allowed_collisions(acm_samples, 7);
        for k in 0..self.chair.links().len() {
            world.allow(
                Part::Object(LinkId(k)),
                Part::Floor,
                model::collision::AllowReason::User,
            );
        }
        Ok(world)
    }

    /// Load the setup from a scene file and the models and grasps it names (or the overrides).
    pub fn load(paths: &SetupPaths) -> Result<ChairSetup, ChairError> {
        let scene = model::scene::Scene::from_file(&paths.scene)?;
        let robot_path = paths.robot.clone().unwrap_or(scene.robot.urdf.clone());
        let chair_path = paths.object.clone().unwrap_or(scene.chair.urdf.clone());
        let grasp_path = paths.grasps.clone().unwrap_or(scene.chair.grasps.clone());
        let robot = RobotModel::from_urdf_file(&robot_path)?;
        let chair = RobotModel::from_urdf_file(&chair_path)?;
        let mut set = model::grasps::GraspSet::from_file(&grasp_path)?;
        if paths.densify > 0 {
            set = set.densified(paths.densify);
        }
        let names: Vec<&str> = chair.links().iter().map(|l| l.name.as_str()).collect();
        set.validate_links(&names)?;
        let rest_q = scene.rest_configuration(&robot)?;
        let arms = model::arms::resolve_arms(&scene.robot.arms, &robot)?;
        if arms.len() != ARMS {
            return Err(ChairError::ArmLayout(format!(
                "the scene describes {}",
                arms.len()
            )));
        }
        let mut rest: [Vec<f64>; ARMS] = [vec![0.0; ARM_DOF], vec![0.0; ARM_DOF]];
        for (r, arm) in rest.iter_mut().zip(&arms) {
            if arm.chain().dof() != ARM_DOF {
                return Err(ChairError::ArmLayout(format!(
                    "arm `{}` has {}",
                    arm.name(),
                    arm.chain().dof()
                )));
            }
            arm.chain().extract(&rest_q, r);
        }
        if arms[0].base() != arms[1].base() {
            return Err(ChairError::ArmLayout(format!(
                "arms `{}` and `{}` start from different links",
                arms[0].name(),
                arms[1].name()
            )));
        }
        let grasps = set
            .iter()
            .map(|g| ChairGrasp {
                name: g.id.clone(),
                link: g.link.clone(),
                pose: g.pose,
                turned: g.half_turn_symmetric.then(|| g.turned_pose()),
                opening: g.opening,
            })
            .collect();
        Ok(ChairSetup {
            robot,
            chair,
            robot_base: scene.robot.base_pose,
            chair_pose: scene.chair.pose,
            torso_joint: scene.robot.torso_joint,
            torso: scene.robot.torso_lift,
            arms,
            rest,
            grasps,
        })
    }
}

/// Tuning of the chair domain.
#[derive(Clone, Debug, PartialEq)]
pub struct ChairConfig {
    /// Number of candidate chair angles spread over the joint range (the goal is added).
    pub angles: usize,
    /// Chair-angle step of the closed-chain interpolation the search explores (rad).
    pub chain_step: f64,
    /// Largest chair-angle step between two rows of a closed-chain step of a found plan (rad):
    /// the search's grid rows with IK-solved rows inserted between them, every motion between
    /// two rows certified. Fine enough (0.0125 rad) that the executor's spline through the
    /// rows stays within its 1.1 mrad tube of the rows' polyline (through the 0.05 rad grid
    /// rows alone it needed 3.6 mrad; `docs/EXECUTOR.md`, "The tube and the certificate").
    pub row_step: f64,
    /// Smoothing passes over the rows of a found plan's closed-chain steps (each row but the
    /// ends solved again from the mean of its neighbours; see `dense_chain_path`).
    pub row_smoothing: usize,
    /// Largest change of any arm joint between consecutive closed-chain points (rad).
    pub max_jump: f64,
    /// Pre-grasp distance, backed off along the tool frame's x axis (m).
    pub approach: f64,
    /// Free-arm path settings.
    pub free_path: FreePathConfig,
    /// IK solutions kept per arm, grasp and chair angle.
    pub ik_solutions: usize,
    /// Random restarts of IK when sampling a grasp.
    pub ik_restarts: usize,
    /// Distance every IK solution keeps from the arm joints' limits (rad;
    /// `IkConfig::limit_margin`). At least the executor's tube (1.1 mrad): every IK-solved row
    /// (grasp states, closed-chain rows) then keeps it, so does a closed-chain step's polyline,
    /// and any path within the tube of it stays inside the limits.
    /// Without it, rows that sat on a limit made the executor's spline overshoot it and stop
    /// on either side (three stops in the fold's second chair step). 2 mrad.
    pub ik_limit_margin: f64,
    /// Require every gripper to have released at the goal.
    pub release_at_goal: bool,
    /// Samples for the always-in-contact part of the allowed-collision matrix (the other pairs
    /// are skipped only when provably unable to touch).
    pub acm_samples: usize,
    /// Threads (1: none) for sampling the grasp intersections of an expanded state in
    /// parallel (BFS), and for the RRT-Connect runs of a blocked transfer
    /// ([`crate::motion::FreePathConfig::candidates`], each worker with its own collision
    /// scratch). The samples and the runs are the same as with one thread, so plans do not
    /// change (`tests/chair.rs`).
    pub threads: usize,
    /// Lazy edge evaluation: certify a grasp step's transfer path (the long free-arm motion, and
    /// RRT-Connect if it is blocked) and the motion between a closed-chain step's points only
    /// once the step lies on a plan that reaches the goal.
    pub lazy_paths: bool,
}

impl Default for ChairConfig {
    fn default() -> Self {
        ChairConfig {
            angles: 16,
            chain_step: 0.05,
            row_step: 0.0125,
            row_smoothing: 2,
            max_jump: 0.35,
            approach: 0.08,
            free_path: FreePathConfig::default(),
            ik_solutions: 2,
            ik_restarts: 8,
            ik_limit_margin: 0.002,
            release_at_goal: false,
            acm_samples: 1000,
            lazy_paths: true,
            threads: 1,
        }
    }
}
