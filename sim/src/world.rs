//! The simulated world: the robot's joints and grippers, the chair, and the camera.

use nalgebra::{Isometry3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use thiserror::Error;

use ipc_types::capacity::MAX_TAGS_PER_FRAME;
use ipc_types::{
    GripperCommand, GripperReading, GripperState, JointCommand, JointState, TagDetection,
    TagDetections,
};
use model::collision::{AllowReason, Allowances, CollisionScratch, CollisionWorld, Part};
use model::grasps::GraspSet;
use model::scene::{Intrinsics, Scene};
use model::{Arm, ArmError, JointLimits, LinkId, ModelError, RobotModel};

use crate::camera::{self, CameraConfig, CameraTag};
use crate::fault::Fault;

/// Smallest change of a joint command from the first one that counts as the robot's first
/// motion (rad or m): a jerk-limited start passes it within a few milliseconds, and a command
/// that only repeats the held posture never does.
const FIRST_MOTION_RAD: f64 = 1e-6;

/// How the simulated robot behaves. Every threshold of the simulator lives here.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Time constant of the joints' first-order lag behind their commands (s); each joint
    /// also moves no faster than its URDF velocity limit.
    pub joint_time_constant: f64,
    /// Speed at which a gripper opens or closes (m/s of finger opening). The default, 0.2 m/s,
    /// is the velocity limit of the public PR2 description's `l_gripper_joint` and
    /// `r_gripper_joint` (the prismatic gap between the fingers, which the project's URDF
    /// models as the fingers' revolute joints instead).
    pub gripper_speed: f64,
    /// A closing gripper attaches to a grasp when its tool frame is this close to it (m) ...
    pub attach_distance: f64,
    /// ... and turned from it by at most this much (rad).
    pub attach_angle: f64,
    /// Finger opening at which a gripper closing on a grasp meets the tube (m).
    pub grasp_width: f64,
    /// A held grasp is lost when the hand is pulled this far from it (m).
    pub break_distance: f64,
    /// A hand whose tool frame is this close to a free grasp (m) touches that grasp's chair
    /// link without pushing it: fingers around a tube they approach or have just let go
    /// brush it, as the planner lets them (its validator's approach zone is 0.1 m too).
    pub hand_contact_zone: f64,
    /// Without a joint command for this long (s), the robot holds where it is.
    pub command_timeout: f64,
    /// Seed of the camera's noise and dropouts.
    pub seed: u64,
    /// The camera.
    pub camera: CameraConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            joint_time_constant: 0.01,
            gripper_speed: 0.2,
            attach_distance: 0.01,
            attach_angle: 10_f64.to_radians(),
            grasp_width: 0.025,
            break_distance: 0.03,
            hand_contact_zone: 0.1,
            command_timeout: 0.1,
            seed: 7,
            camera: CameraConfig::default(),
        }
    }
}

/// What went wrong building the world or applying a message to it.
#[derive(Debug, Error)]
pub enum SimError {
    /// A model file is broken or a name in the scene is unknown.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// An arm description does not fit the robot.
    #[error(transparent)]
    Arm(#[from] ArmError),
    /// The grasp file is broken.
    #[error(transparent)]
    Grasps(#[from] model::grasps::GraspError),
    /// A setting is out of its range.
    #[error("sim config: {0}")]
    Config(String),
    /// A command carries more joints or grippers than the robot has.
    #[error("{message}: {count} entries, the robot has {capacity}")]
    TooMany {
        /// Which message.
        message: &'static str,
        /// Entries it carries.
        count: usize,
        /// Entries the robot has.
        capacity: usize,
    },
    /// A value in a command is NaN or infinite.
    #[error("{message}: entry {index} is not finite")]
    NotFinite {
        /// Which message.
        message: &'static str,
        /// The entry.
        index: usize,
    },
    /// A fault names an arm the robot does not have.
    #[error("fault `{fault}` names arm `{arm}`, which the scene does not describe")]
    UnknownArm {
        /// The fault as written.
        fault: String,
        /// The arm it names.
        arm: String,
    },
}

/// Something that happened in the world, for the run's report and for tests.
#[derive(Debug, Clone, PartialEq)]
pub enum SimEvent {
    /// A gripper closed on a grasp and holds it.
    Attached {
        /// When (s).
        time: f64,
        /// The arm.
        arm: usize,
        /// Index into the grasp set.
        grasp: usize,
    },
    /// A gripper closed at a grasp point, but an injected slip made it close on nothing.
    Slipped {
        /// When (s).
        time: f64,
        /// The arm.
        arm: usize,
    },
    /// A gripper let its grasp go (opened) or lost it (pulled away).
    Detached {
        /// When (s).
        time: f64,
        /// The arm.
        arm: usize,
        /// Index into the grasp set.
        grasp: usize,
        /// Whether it was pulled away rather than opened.
        lost: bool,
    },
    /// The chair was knocked to another angle.
    Bumped {
        /// When (s).
        time: f64,
        /// The angle before (rad).
        from: f64,
        /// The angle after (rad): the knock's, or where a robot link stopped the chair.
        to: f64,
        /// The angle the knock would have turned the chair to, unstopped (rad).
        knocked_to: f64,
        /// The robot link and chair link that stopped the chair short of `knocked_to`.
        stopped_by: Option<(LinkId, LinkId)>,
    },
    /// An arm moved into the chair while nothing held its joint still (nobody held it, or a
    /// hand held only its back) and turned it about its joint: the seat and legs give way as a
    /// real chair's would. Consecutive steps of one push are one event.
    Pushed {
        /// When the push began (s).
        time: f64,
        /// When it last turned the chair (s).
        until: f64,
        /// The angle before (rad).
        from: f64,
        /// The angle after (rad).
        to: f64,
        /// The robot link that pushed and the chair link it pushed.
        by: (LinkId, LinkId),
    },
    /// An arm moved into a chair that could not give way (its back, which stands on the
    /// ground, a seat at its joint limit or held against another link, a seat or legs a hand
    /// holds): the robot's joints stayed where they were in that step, as an arm stalls
    /// against an obstacle.
    /// Consecutive steps of one jam are one event.
    Jammed {
        /// When the jam began (s).
        time: f64,
        /// The last step it held the robot (s).
        until: f64,
        /// The robot link and the chair link it ran into.
        by: (LinkId, LinkId),
    },
    /// An arm stopped following its commands.
    Blocked {
        /// When (s).
        time: f64,
        /// The arm.
        arm: usize,
    },
    /// The simulator stalled (an injected `stall`): nothing was simulated or published for
    /// that long.
    Stalled {
        /// When (s).
        time: f64,
        /// For how long (s).
        duration: f64,
    },
    /// No joint command arrived within the timeout: the robot holds.
    CommandTimeout {
        /// When (s).
        time: f64,
    },
    /// A gripper closed with no free grasp within the attach tolerance (no fault involved):
    /// how far the nearest free grasp was says why.
    Missed {
        /// When (s).
        time: f64,
        /// The arm.
        arm: usize,
        /// The nearest free grasp by position (index into the grasp set), if any is free.
        nearest: Option<usize>,
        /// Distance from the tool frame to that grasp (m).
        distance: f64,
        /// Rotation between the tool frame and that grasp (rad).
        angle: f64,
    },
}

/// The models and scene facts the world is made of.
#[derive(Debug, Clone)]
pub struct SimSetup {
    robot: RobotModel,
    arms: Vec<Arm>,
    chair: RobotModel,
    chair_pose: Isometry3<f64>,
    chair_limits: JointLimits,
    grasps: GraspSet,
    grasp_links: Vec<LinkId>,
    tags: Vec<CameraTag>,
    camera_link: Option<LinkId>,
    camera_offset: Isometry3<f64>,
    intrinsics: Option<Intrinsics>,
    rest: Vec<f64>,
    occluders: Shapes,
    /// A knocked chair turns until a robot link gets in its way: only robot-chair pairs.
    contacts: Shapes,
}

/// Steps of a knocked chair's sweep toward its angle (rad): at the chair's farthest point,
/// about half a metre from its joint, 2.5 mm, thinner than any link of the robot. The contact
/// within the step is then found by bisection to [`KNOCK_CONTACT`]. A knock of 0.9 rad with
/// nothing in its way takes about 0.9 ms once (release build), inside the executor's joint
/// state timeout (10 cycles).
const KNOCK_STEP: f64 = 0.005;

/// How close to contact a knocked chair comes to rest (rad of the chair's angle; about 2 um).
const KNOCK_CONTACT: f64 = 5e-6;

/// The farthest a push turns the chair in one step (rad): a link moving 3 m/s for a 10 ms
/// step moves 3 cm, 0.06 rad of the seat half a metre from its joint. A contact that no turn
/// within it clears is a jam.
const PUSH_REACH: f64 = 0.2;

/// The robot link and the chair link of a robot-chair pair.
fn robot_chair(pair: (Part, Part)) -> Option<(LinkId, LinkId)> {
    match pair {
        (Part::Robot(r), Part::Object(c)) | (Part::Object(c), Part::Robot(r)) => Some((r, c)),
        _ => None,
    }
}

/// Allowances for exactly `pairs` (the pairs already touching, which neither push nor stop).
fn allowing(pairs: &[(Part, Part)]) -> Allowances {
    let mut allow = Allowances::none();
    for &(a, b) in pairs {
        allow.allow(a, b);
    }
    allow
}

/// Bisects between a `free` chair angle and a `blocked` one (in contact `at_blocked`) to
/// within [`KNOCK_CONTACT`] of contact; `hit(angle)` is the contact at an angle, if any.
/// Returns the free angle nearest contact and the contact at the blocked end.
fn bisect_to_contact<T>(
    mut free: f64,
    mut blocked: f64,
    mut at_blocked: T,
    mut hit: impl FnMut(f64) -> Option<T>,
) -> (f64, T) {
    while (blocked - free).abs() > KNOCK_CONTACT {
        let mid = 0.5 * (free + blocked);
        match hit(mid) {
            Some(p) => (blocked, at_blocked) = (mid, p),
            None => free = mid,
        }
    }
    (free, at_blocked)
}

/// The robot's and the chair's collision shapes (from their URDFs): as occluders, which hide
/// the tags behind them from the camera, and with only the robot-chair pairs checked, where a
/// knocked chair stops.
#[derive(Clone)]
struct Shapes(CollisionWorld);

impl std::fmt::Debug for Shapes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shapes")
            .field("bodies", &self.0.body_count())
            .field("pairs", &self.0.checked_pair_count())
            .finish()
    }
}

impl SimSetup {
    /// Loads the robot, the chair and its grasps named by `scene`, and resolves its arms.
    pub fn from_scene(scene: &Scene) -> Result<Self, SimError> {
        if scene.robot.arms.is_empty() {
            return Err(SimError::Config(
                "the scene describes no arms ([[robot.arms]])".into(),
            ));
        }
        let arms = &scene.robot.arms;
        let robot = RobotModel::from_urdf_file(&scene.robot.urdf)?;
        let chair = RobotModel::from_urdf_file(&scene.chair.urdf)?;
        let grasps = GraspSet::from_file(&scene.chair.grasps)?;
        let arms = model::arms::resolve_arms(arms, &robot)?;
        if chair.dof() != 1 {
            return Err(SimError::Config(format!(
                "the chair must have one joint variable, `{}` has {}",
                chair.name(),
                chair.dof()
            )));
        }
        let chair_limits = chair.variables()[0].limits;
        let grasp_links = grasps
            .iter()
            .map(|g| chair.link_id(&g.link))
            .collect::<Result<Vec<_>, _>>()?;
        let tags = scene
            .tags
            .iter()
            .map(|t| CameraTag::resolve(t, &chair))
            .collect::<Result<Vec<_>, _>>()?;
        let camera_link = match &scene.camera.link {
            Some(l) => Some(robot.link_id(l)?),
            None => None,
        };
        let rest = scene.rest_configuration(&robot)?;
        // in the robot frame, as the camera and the tags are placed; the chair stands where
        // the scene puts it (a bump turns its joint, it does not move its base)
        let occluders = Shapes(CollisionWorld::new(
            robot.clone(),
            Isometry3::identity(),
            Some((chair.clone(), scene.chair.pose)),
            false,
        )?);
        let contacts = Shapes(robot_chair_pairs_only(&occluders.0, &robot, &chair));
        Ok(SimSetup {
            robot,
            arms,
            chair,
            chair_pose: scene.chair.pose,
            chair_limits,
            grasps,
            grasp_links,
            tags,
            camera_link,
            camera_offset: scene.camera.pose,
            intrinsics: scene.camera.intrinsics,
            rest,
            occluders,
            contacts,
        })
    }

    /// The robot model.
    pub fn robot(&self) -> &RobotModel {
        &self.robot
    }

    /// The chair model.
    pub fn chair(&self) -> &RobotModel {
        &self.chair
    }

    /// The arms, in the scene's order (the gripper index of the messages).
    pub fn arms(&self) -> &[Arm] {
        &self.arms
    }

    /// The grasp set.
    pub fn grasps(&self) -> &GraspSet {
        &self.grasps
    }

    /// The robot's rest joint vector (the scene's rest posture).
    pub fn rest(&self) -> &[f64] {
        &self.rest
    }

    /// The chair joint's limits.
    pub fn chair_limits(&self) -> JointLimits {
        self.chair_limits
    }

    /// Pose of grasp `grasp` (the tool frame holding it) in the robot frame, chair at `angle`.
    pub fn grasp_pose(&self, grasp: usize, angle: f64) -> Isometry3<f64> {
        let mut scratch = vec![Isometry3::identity(); self.chair.links().len()];
        self.grasp_pose_with(grasp, angle, &mut scratch)
    }

    /// [`SimSetup::grasp_pose`] with the chair's link poses computed into `scratch` (one per
    /// chair link).
    fn grasp_pose_with(
        &self,
        grasp: usize,
        angle: f64,
        scratch: &mut [Isometry3<f64>],
    ) -> Isometry3<f64> {
        self.chair.link_poses_into(&[angle], scratch);
        self.chair_pose * scratch[self.grasp_links[grasp].0] * self.grasps.as_slice()[grasp].pose
    }

    /// The angle (rad) between the tool frame's orientation `tool` and grasp `grasp`'s at
    /// chair `angle`: for a half-turn-symmetric grasp, the nearer of its two forms (either
    /// holds the chair). Position is the same for both forms.
    fn grasp_rotation_error(
        &self,
        grasp: usize,
        angle: f64,
        tool: &UnitQuaternion<f64>,
        scratch: &mut [Isometry3<f64>],
    ) -> f64 {
        self.chair.link_poses_into(&[angle], scratch);
        let link = self.chair_pose * scratch[self.grasp_links[grasp].0];
        self.grasps.as_slice()[grasp]
            .poses()
            .map(|p| (link * p).rotation.angle_to(tool))
            .fold(f64::INFINITY, f64::min)
    }
}

/// One gripper's simulated state.
#[derive(Debug, Clone, Copy)]
struct Gripper {
    opening: f64,
    target: f64,
    effort: f64,
    held: Option<usize>,
    /// Whether the current closing motion already decided what it closes on.
    closing_decided: bool,
}

/// The simulated robot, chair and camera, advanced by [`Sim::step`].
///
/// Joints follow their commanded positions with a first-order lag inside their limits; a
/// gripper that closes within tolerance of a grasp point attaches to it; the chair's angle
/// follows the held links (least squares on the angle) only while the hands hold two chair
/// links that the joint moves relative to each other (the chair's rules: its back stays on the
/// ground, its joint moves only when both links it connects are held); the camera reports the
/// chair's tags at its rate. After [`SimConfig::command_timeout`] without a joint command the
/// robot holds still.
#[derive(Debug)]
pub struct Sim {
    setup: SimSetup,
    config: SimConfig,
    q: Vec<f64>,
    qd: Vec<f64>,
    target: Vec<f64>,
    grippers: Vec<Gripper>,
    angle: f64,
    time: f64,
    last_command: f64,
    holding_after_timeout: bool,
    /// The first joint command's targets (`None` before one came), and when a command first
    /// differed from them: the robot's first motion, from which `+SECONDS` faults count.
    first_command: Option<Vec<f64>>,
    first_motion: Option<f64>,
    faults: Vec<(Fault, bool)>,
    closings: usize,
    blocked: Vec<bool>,
    next_frame: f64,
    frame_sequence: u64,
    rng: ChaCha8Rng,
    events: Vec<SimEvent>,
    robot_poses: Vec<Isometry3<f64>>,
    chair_poses: Vec<Isometry3<f64>>,
    occlusion: CollisionScratch,
    contact: CollisionScratch,
    /// Robot-chair pairs in contact at the current state (`None`: not known since the state
    /// was set from outside): they do not push, as a knock's do not stop it.
    touching: Option<Vec<(Part, Part)>>,
    /// The robot's joints before the current step's motion (scratch).
    q_before: Vec<f64>,
    occluded: u64,
    occluded_by_chair: u64,
}

impl Sim {
    /// A world at the rest posture with the chair at `angle`, grippers open, nothing held.
    pub fn new(
        setup: SimSetup,
        config: SimConfig,
        faults: &[Fault],
        angle: f64,
    ) -> Result<Sim, SimError> {
        check_config(&config)?;
        for f in faults {
            if let Fault::Block { arm: Some(a), .. } = f {
                if !setup.arms.iter().any(|arm| arm.name() == a) {
                    return Err(SimError::UnknownArm {
                        fault: f.to_string(),
                        arm: a.clone(),
                    });
                }
            }
        }
        let lim = setup.chair_limits;
        if !angle.is_finite() || !lim.contains(angle, 1e-6) {
            return Err(SimError::Config(format!(
                "chair angle {angle} is outside the joint's range [{}, {}]",
                lim.lower, lim.upper
            )));
        }
        let mut q = setup.rest.clone();
        let grippers = setup
            .arms
            .iter()
            .map(|arm| {
                let open = arm.spec().max_opening;
                q[arm.gripper_variable()] = arm.gripper_value(open);
                Gripper {
                    opening: open,
                    target: open,
                    effort: 0.0,
                    held: None,
                    closing_decided: false,
                }
            })
            .collect();
        let n = q.len();
        Ok(Sim {
            robot_poses: vec![Isometry3::identity(); setup.robot.links().len()],
            occlusion: setup.occluders.0.scratch(),
            contact: setup.contacts.0.scratch(),
            touching: None,
            q_before: q.clone(),
            occluded: 0,
            occluded_by_chair: 0,
            chair_poses: vec![Isometry3::identity(); setup.chair.links().len()],
            blocked: vec![false; setup.arms.len()],
            faults: faults.iter().map(|f| (f.clone(), false)).collect(),
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            setup,
            config,
            target: q.clone(),
            qd: vec![0.0; n],
            q,
            grippers,
            angle: angle.clamp(lim.lower, lim.upper),
            time: 0.0,
            last_command: 0.0,
            holding_after_timeout: false,
            first_command: None,
            first_motion: None,
            closings: 0,
            next_frame: 0.0,
            frame_sequence: 0,
            events: Vec::new(),
        })
    }

    /// The models the world is made of.
    pub fn setup(&self) -> &SimSetup {
        &self.setup
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The robot's joint positions (the model's variable order).
    pub fn joints(&self) -> &[f64] {
        &self.q
    }

    /// The robot's joint velocities (the model's variable order; rad/s or m/s).
    pub fn joint_velocities(&self) -> &[f64] {
        &self.qd
    }

    /// Places the robot at `q` (e.g. a start state), at rest, with its commands at `q`.
    pub fn set_joints(&mut self, q: &[f64]) -> Result<(), SimError> {
        self.setup.robot.check_configuration(q)?;
        self.q.copy_from_slice(q);
        self.target.copy_from_slice(q);
        self.qd.iter_mut().for_each(|v| *v = 0.0);
        self.touching = None;
        Ok(())
    }

    /// The joint positions the robot follows (the model's variable order): the last joint
    /// command clamped to the limits, or where it holds after a command timeout.
    pub fn targets(&self) -> &[f64] {
        &self.target
    }

    /// The chair's angle (rad).
    pub fn chair_angle(&self) -> f64 {
        self.angle
    }

    /// What each gripper holds (index into the grasp set).
    pub fn held(&self) -> impl Iterator<Item = Option<usize>> + '_ {
        self.grippers.iter().map(|g| g.held)
    }

    /// Everything that happened so far.
    pub fn events(&self) -> &[SimEvent] {
        &self.events
    }

    /// Takes a joint command: its first `count` entries are the robot's first `count`
    /// variables. The gripper joints' entries are ignored (the grippers follow
    /// [`GripperCommand`]s).
    pub fn apply_joint_command(&mut self, cmd: &JointCommand) -> Result<(), SimError> {
        let p = cmd.positions();
        if p.len() > self.q.len() {
            return Err(SimError::TooMany {
                message: "JointCommand",
                count: p.len(),
                capacity: self.q.len(),
            });
        }
        if let Some(index) = p.iter().position(|v| !v.is_finite()) {
            return Err(SimError::NotFinite {
                message: "JointCommand",
                index,
            });
        }
        let vars = self.setup.robot.variables();
        for (i, v) in p.iter().enumerate() {
            if self.setup.arms.iter().any(|a| a.gripper_variable() == i) {
                continue;
            }
            let lim = vars[i].limits;
            self.target[i] = v.clamp(lim.lower, lim.upper);
        }
        self.last_command = self.time;
        self.holding_after_timeout = false;
        match &self.first_command {
            None => self.first_command = Some(self.target.clone()),
            Some(first) if self.first_motion.is_none() => {
                if first
                    .iter()
                    .zip(&self.target)
                    .any(|(a, b)| (a - b).abs() > FIRST_MOTION_RAD)
                {
                    self.first_motion = Some(self.time);
                }
            }
            Some(_) => {}
        }
        Ok(())
    }

    /// When a joint command first differed from the first one received (by more than
    /// 1 µrad in some joint): the robot's first motion, `None` before it (s of simulated time).
    pub fn first_motion(&self) -> Option<f64> {
        self.first_motion
    }

    /// Takes a gripper command: entry `i` is arm `i`'s target opening.
    pub fn apply_gripper_command(&mut self, cmd: &GripperCommand) -> Result<(), SimError> {
        let g = cmd.grippers();
        if g.len() > self.grippers.len() {
            return Err(SimError::TooMany {
                message: "GripperCommand",
                count: g.len(),
                capacity: self.grippers.len(),
            });
        }
        if let Some(index) = g
            .iter()
            .position(|s| !s.opening.is_finite() || !s.max_effort.is_finite())
        {
            return Err(SimError::NotFinite {
                message: "GripperCommand",
                index,
            });
        }
        for (i, s) in g.iter().enumerate() {
            let max = self.setup.arms[i].spec().max_opening;
            let target = s.opening.clamp(0.0, max);
            let gr = &mut self.grippers[i];
            if target < gr.target {
                // A new closing motion: what it closes on is decided when it gets there.
                gr.closing_decided = false;
            }
            gr.target = target;
            gr.effort = s.max_effort.max(0.0);
        }
        Ok(())
    }

    /// Advances the world by `dt` seconds.
    pub fn step(&mut self, dt: f64) {
        if !(dt.is_finite() && dt > 0.0) {
            return;
        }
        self.time += dt;
        self.fire_faults();
        if self.time - self.last_command > self.config.command_timeout
            && !self.holding_after_timeout
        {
            self.holding_after_timeout = true;
            self.target.copy_from_slice(&self.q);
            self.events
                .push(SimEvent::CommandTimeout { time: self.time });
        }
        let alpha = 1.0 - (-dt / self.config.joint_time_constant).exp();
        self.q_before.copy_from_slice(&self.q);
        let vars = self.setup.robot.variables();
        for (i, var) in vars.iter().enumerate() {
            if self.setup.arms.iter().any(|a| a.gripper_variable() == i) {
                // The gripper joints follow the gripper's opening (step_grippers), which also
                // sets their velocity.
                continue;
            }
            let blocked = self
                .setup
                .arms
                .iter()
                .zip(&self.blocked)
                .any(|(a, b)| *b && a.joint_variables().contains(&i));
            let old = self.q[i];
            let new = if blocked {
                old
            } else {
                let lim = var.limits;
                // no faster than the URDF's velocity limit: a motor cannot, and a step longer
                // than a tube is thick would let a stalled arm jump through the chair
                let mut delta = alpha * (self.target[i] - old);
                if lim.velocity > 0.0 {
                    delta = delta.clamp(-lim.velocity * dt, lim.velocity * dt);
                }
                (old + delta).clamp(lim.lower, lim.upper)
            };
            self.q[i] = new;
            self.qd[i] = (new - old) / dt;
        }
        self.resolve_contacts();
        self.step_grippers(dt);
        self.follow_chair();
        self.touching = self.contacts_now();
    }

    /// The robot-chair pairs in contact at the current state (`None` if the state is not one
    /// the collision world takes, which the world never makes).
    fn contacts_now(&self) -> Option<Vec<(Part, Part)>> {
        self.setup
            .contacts
            .0
            .contacts(&self.q, &[self.angle], &Allowances::none())
            .ok()
    }

    /// After the joints moved this step: a robot link that came into contact with the chair
    /// pushes the seat and legs about the joint to where they clear it ([`Sim::push`]), if
    /// nothing holds the joint still; where they cannot give way, the robot's joints go back
    /// to where they were ([`SimEvent::Jammed`]). A hand on the back leaves the joint free (the
    /// seat turns under a push, the back stands on the ground either way); a hand on the seat
    /// or the legs holds it still, so a contact there or with the back is a jam. Pairs in
    /// contact before the step (the fingers of a grasp just let go) do not push. While two
    /// hands hold two of the chair's bodies its joint follows the hands alone and nothing is
    /// resolved here: an arm moving into a chair held so passes through it.
    fn resolve_contacts(&mut self) {
        if self.q == self.q_before {
            return;
        }
        // the chair bodies the hands hold: two of them, and the chair follows the hands; one,
        // the back (it stands on the ground anyway), and the seat still turns; one, the seat
        // or the legs, and the hand holds the joint still
        let chair = &self.setup.chair;
        let back = chair.rigid_root(chair.root_link());
        let mut held_body: Option<LinkId> = None;
        for k in self.grippers.iter().filter_map(|g| g.held) {
            let body = chair.rigid_root(self.setup.grasp_links[k]);
            if held_body.is_some_and(|b| b != body) {
                return;
            }
            held_body = Some(body);
        }
        let joint_free = held_body.is_none_or(|b| b == back);
        let touching = match self.touching.take() {
            Some(t) => t,
            None => {
                // the state before this step's motion, set from outside
                let after = std::mem::replace(&mut self.q, self.q_before.clone());
                let t = self.contacts_now().unwrap_or_default();
                self.q = after;
                t
            }
        };
        let mut allow = allowing(&touching);
        self.touching = Some(touching);
        let by = loop {
            let world = &self.setup.contacts.0;
            let Ok(Some(pair)) =
                world.first_collision(&mut self.contact, &self.q, &[self.angle], &allow)
            else {
                return;
            };
            let Some(by) = robot_chair(pair) else {
                return;
            };
            if !self.hand_may_touch(by) {
                break by;
            }
            allow.allow(pair.0, pair.1);
        };
        let from = self.angle;
        let pushed = if joint_free {
            self.push(by.1, &allow)
        } else {
            None
        };
        match pushed {
            Some(to) => {
                self.angle = to;
                match self.events.last_mut() {
                    Some(SimEvent::Pushed {
                        until,
                        to: last_to,
                        by: last_by,
                        ..
                    }) if *last_by == by && *last_to == from => {
                        *until = self.time;
                        *last_to = to;
                    }
                    _ => self.events.push(SimEvent::Pushed {
                        time: self.time,
                        until: self.time,
                        from,
                        to,
                        by,
                    }),
                }
            }
            None => {
                for i in 0..self.q.len() {
                    if self.setup.arms.iter().any(|a| a.gripper_variable() == i) {
                        continue;
                    }
                    self.q[i] = self.q_before[i];
                    self.qd[i] = 0.0;
                }
                match self.events.last_mut() {
                    Some(SimEvent::Jammed {
                        until, by: last_by, ..
                    }) if *last_by == by => *until = self.time,
                    _ => self.events.push(SimEvent::Jammed {
                        time: self.time,
                        until: self.time,
                        by,
                    }),
                }
            }
        }
    }

    /// Whether robot link `by.0` may touch chair link `by.1` without pushing it: a link of a
    /// hand that holds a grasp on that chair link (its fingers wrap the tube), or of a hand
    /// within [`SimConfig::hand_contact_zone`] of a free grasp on it (fingers around a tube
    /// they approach or have just let go, as the planner lets them touch it there). Poses at
    /// the current joints.
    fn hand_may_touch(&mut self, (robot_link, chair_link): (LinkId, LinkId)) -> bool {
        let Some(arm) = self
            .setup
            .arms
            .iter()
            .position(|a| a.is_hand_link(robot_link))
        else {
            return false;
        };
        if self.grippers[arm]
            .held
            .is_some_and(|k| self.setup.grasp_links[k] == chair_link)
        {
            return true;
        }
        self.setup
            .robot
            .link_poses_into(&self.q, &mut self.robot_poses);
        let tool = self.setup.robot_base_tool(&self.robot_poses, arm);
        let held: Vec<usize> = self.grippers.iter().filter_map(|g| g.held).collect();
        (0..self.setup.grasps.len()).any(|k| {
            self.setup.grasp_links[k] == chair_link
                && !held.contains(&k)
                && (self
                    .setup
                    .grasp_pose_with(k, self.angle, &mut self.chair_poses)
                    .translation
                    .vector
                    - tool.translation.vector)
                    .norm()
                    < self.config.hand_contact_zone
        })
    }

    /// Where the chair turns to when a robot link, moved into `link`, pushes it: the nearest
    /// angle, in either direction within [`PUSH_REACH`] and the joint's range, at which the
    /// robot (at its new joints) clears the chair, found in [`KNOCK_STEP`]s and bisected to
    /// [`KNOCK_CONTACT`] from contact. A direction is taken only if, on its way there, the
    /// chair also clears the robot as it was before the step: the chair gives way ahead of
    /// the link, never through it (back toward where the link came from, which would let a
    /// thin link pass through the seat). `None` where the chair cannot give way: `link` is
    /// the back, which stands on the ground, or neither direction clears.
    fn push(&mut self, link: LinkId, allow: &Allowances) -> Option<f64> {
        let chair = &self.setup.chair;
        if chair.rigid_root(link) == chair.rigid_root(chair.root_link()) {
            return None;
        }
        let lim = self.setup.chair_limits;
        let world = &self.setup.contacts.0;
        let scratch = &mut self.contact;
        let (q, before, from) = (&self.q, &self.q_before, self.angle);
        let mut hits = |joints: &[f64], angle: f64| {
            !matches!(
                world.first_collision(scratch, joints, &[angle], allow),
                Ok(None)
            )
        };
        // the sweep in each direction: still open (not blocked behind), and how far it got
        let mut open = [true, true];
        let mut k = 1;
        while open.iter().any(|o| *o) {
            let turn = k as f64 * KNOCK_STEP;
            if turn > PUSH_REACH + 1e-12 {
                return None;
            }
            for (d, sign) in [1.0f64, -1.0].into_iter().enumerate() {
                if !open[d] {
                    continue;
                }
                let angle = from + sign * turn;
                if angle < lim.lower || angle > lim.upper || hits(before, angle) {
                    open[d] = false;
                    continue;
                }
                if !hits(q, angle) {
                    // free: bisect back toward contact
                    let blocked = from + sign * (turn - KNOCK_STEP);
                    let (free, ()) =
                        bisect_to_contact(angle, blocked, (), |a| hits(q, a).then_some(()));
                    return Some(free);
                }
            }
            k += 1;
        }
        None
    }

    fn fire_faults(&mut self) {
        for k in 0..self.faults.len() {
            if self.faults[k].1 {
                continue;
            }
            match self.faults[k].0.clone() {
                Fault::Bump { at, delta } if at.due(self.time, self.first_motion) => {
                    self.faults[k].1 = true;
                    let lim = self.setup.chair_limits;
                    let from = self.angle;
                    let knocked_to = (from + delta).clamp(lim.lower, lim.upper);
                    let (to, stopped_by) = self.knock(from, knocked_to);
                    self.angle = to;
                    self.touching = None;
                    self.events.push(SimEvent::Bumped {
                        time: self.time,
                        from,
                        to,
                        knocked_to,
                        stopped_by,
                    });
                }
                Fault::Block { at, arm } if at.due(self.time, self.first_motion) => {
                    self.faults[k].1 = true;
                    let i = arm
                        .and_then(|a| self.setup.arms.iter().position(|x| x.name() == a))
                        .unwrap_or(0);
                    if i < self.blocked.len() {
                        self.blocked[i] = true;
                        self.events.push(SimEvent::Blocked {
                            time: self.time,
                            arm: i,
                        });
                    }
                }
                _ => {}
            }
        }
    }

    /// Where a chair knocked from `from` toward `to` comes to rest: at `to`, or where a robot
    /// link first gets in its way (a real arm stops a chair; it does not let it through). Pairs
    /// already touching at `from` (the fingers of a held grasp, a link the chair rests against)
    /// do not stop it. The sweep is sampled every [`KNOCK_STEP`], then bisected.
    fn knock(&mut self, from: f64, to: f64) -> (f64, Option<(LinkId, LinkId)>) {
        let world = &self.setup.contacts.0;
        let touching = allowing(
            &world
                .contacts(&self.q, &[from], &Allowances::none())
                .unwrap_or_default(),
        );
        let scratch = &mut self.contact;
        let q = &self.q;
        let mut hit = |angle: f64| {
            world
                .first_collision(scratch, q, &[angle], &touching)
                .ok()
                .flatten()
        };
        let mut free = from;
        loop {
            let next = if (to - free).abs() <= KNOCK_STEP {
                to
            } else {
                free + KNOCK_STEP * (to - free).signum()
            };
            let Some(pair) = hit(next) else {
                if next == to {
                    return (to, None);
                }
                free = next;
                continue;
            };
            let (free, pair) = bisect_to_contact(free, next, pair, &mut hit);
            return (free, robot_chair(pair));
        }
    }

    /// The stall due now, if any (s): an injected `stall` whose time has come, which fires
    /// once. The process loop stops for that long (`crate::node`); the world does not change.
    pub fn take_stall(&mut self) -> Option<f64> {
        let time = self.time;
        let first_motion = self.first_motion;
        for (f, fired) in &mut self.faults {
            if let Fault::Stall { at, duration_ms } = f {
                if !*fired && at.due(time, first_motion) {
                    *fired = true;
                    let duration = *duration_ms / 1e3;
                    self.events.push(SimEvent::Stalled { time, duration });
                    return Some(duration);
                }
            }
        }
        None
    }

    fn slip_now(&mut self) -> bool {
        let n = self.closings;
        let mut slip = false;
        for (f, fired) in &mut self.faults {
            if let Fault::Slip { closing } = f {
                if *closing == n && !*fired {
                    *fired = true;
                    slip = true;
                }
            }
        }
        slip
    }

    fn step_grippers(&mut self, dt: f64) {
        self.setup
            .robot
            .link_poses_into(&self.q, &mut self.robot_poses);
        for a in 0..self.grippers.len() {
            let g = self.grippers[a];
            let tool = self.setup.robot_base_tool(&self.robot_poses, a);
            let mut g2 = g;
            if let Some(grasp) = g.held {
                if g.target > g.opening + 1e-9 {
                    // Opening: the grasp is let go.
                    g2.held = None;
                    self.events.push(SimEvent::Detached {
                        time: self.time,
                        arm: a,
                        grasp,
                        lost: false,
                    });
                } else {
                    g2.opening = self.config.grasp_width.min(g.opening);
                }
            }
            if g2.held.is_none() {
                let step = self.config.gripper_speed * dt;
                let next = if g2.target > g2.opening {
                    (g2.opening + step).min(g2.target)
                } else {
                    (g2.opening - step).max(g2.target)
                };
                let closing = next < g2.opening;
                if closing && next <= self.config.grasp_width && !g2.closing_decided {
                    g2.closing_decided = true;
                    self.closings += 1;
                    let at = self.grasp_at(&tool);
                    if let Some(grasp) = at {
                        if self.slip_now() {
                            self.events.push(SimEvent::Slipped {
                                time: self.time,
                                arm: a,
                            });
                            g2.opening = next;
                        } else {
                            g2.held = Some(grasp);
                            g2.opening = self.config.grasp_width;
                            self.events.push(SimEvent::Attached {
                                time: self.time,
                                arm: a,
                                grasp,
                            });
                        }
                    } else {
                        // Closed on nothing; a scheduled slip for this closing is used up.
                        self.slip_now();
                        let (nearest, distance, angle) = match self.nearest_free_grasp(&tool) {
                            Some((k, d, r)) => (Some(k), d, r),
                            None => (None, f64::INFINITY, f64::INFINITY),
                        };
                        self.events.push(SimEvent::Missed {
                            time: self.time,
                            arm: a,
                            nearest,
                            distance,
                            angle,
                        });
                        g2.opening = next;
                    }
                } else {
                    g2.opening = next;
                }
            }
            let arm = &self.setup.arms[a];
            let v = arm.gripper_variable();
            let value = arm.gripper_value(g2.opening);
            self.qd[v] = (value - self.q[v]) / dt;
            self.q[v] = value;
            self.grippers[a] = g2;
        }
    }

    /// The free grasp (held by no gripper) whose pose `tool` is within the attach tolerance of.
    fn grasp_at(&mut self, tool: &Isometry3<f64>) -> Option<usize> {
        let mut best: Option<(usize, f64)> = None;
        for k in 0..self.setup.grasps.len() {
            if self.grippers.iter().any(|g| g.held == Some(k)) {
                continue;
            }
            let pose = self
                .setup
                .grasp_pose_with(k, self.angle, &mut self.chair_poses);
            let d = (pose.translation.vector - tool.translation.vector).norm();
            let r = self.setup.grasp_rotation_error(
                k,
                self.angle,
                &tool.rotation,
                &mut self.chair_poses,
            );
            if d <= self.config.attach_distance
                && r <= self.config.attach_angle
                && best.is_none_or(|(_, bd)| d < bd)
            {
                best = Some((k, d));
            }
        }
        best.map(|(k, _)| k)
    }

    /// The free grasp nearest to `tool` by position: (index, distance in m, rotation in rad).
    fn nearest_free_grasp(&mut self, tool: &Isometry3<f64>) -> Option<(usize, f64, f64)> {
        let mut best: Option<(usize, f64, f64)> = None;
        for k in 0..self.setup.grasps.len() {
            if self.grippers.iter().any(|g| g.held == Some(k)) {
                continue;
            }
            let pose = self
                .setup
                .grasp_pose_with(k, self.angle, &mut self.chair_poses);
            let d = (pose.translation.vector - tool.translation.vector).norm();
            if best.is_none_or(|(_, bd, _)| d < bd) {
                let r = self.setup.grasp_rotation_error(
                    k,
                    self.angle,
                    &tool.rotation,
                    &mut self.chair_poses,
                );
                best = Some((k, d, r));
            }
        }
        best
    }

    /// Moves the chair as the held links allow, then drops grasps pulled too far from the hand.
    fn follow_chair(&mut self) {
        self.setup
            .robot
            .link_poses_into(&self.q, &mut self.robot_poses);
        let held: Vec<(usize, usize)> = self
            .grippers
            .iter()
            .enumerate()
            .filter_map(|(a, g)| g.held.map(|k| (a, k)))
            .collect();
        let links: Vec<LinkId> = held
            .iter()
            .map(|(_, k)| self.setup.chair.rigid_root(self.setup.grasp_links[*k]))
            .collect();
        let moves = links.len() >= 2 && links.iter().any(|l| *l != links[0]);
        if moves {
            self.angle = self.best_angle(&held);
        }
        for (a, k) in held {
            let tool = self.setup.robot_base_tool(&self.robot_poses, a);
            let pose = self
                .setup
                .grasp_pose_with(k, self.angle, &mut self.chair_poses);
            if (pose.translation.vector - tool.translation.vector).norm()
                > self.config.break_distance
            {
                self.grippers[a].held = None;
                self.events.push(SimEvent::Detached {
                    time: self.time,
                    arm: a,
                    grasp: k,
                    lost: true,
                });
            }
        }
    }

    /// Sum of squared distances from each holding tool frame to its grasp at `angle`.
    fn closure_cost(&mut self, held: &[(usize, usize)], angle: f64) -> f64 {
        let mut cost = 0.0;
        for &(a, k) in held {
            let tool = self.setup.robot_base_tool(&self.robot_poses, a);
            let pose = self.setup.grasp_pose_with(k, angle, &mut self.chair_poses);
            cost += (pose.translation.vector - tool.translation.vector).norm_squared();
        }
        cost
    }

    /// The chair angle that best fits the held grasps to the hands: Newton steps on the
    /// closure cost with central differences, from the current angle, inside the joint range.
    fn best_angle(&mut self, held: &[(usize, usize)]) -> f64 {
        let lim = self.setup.chair_limits;
        let h = 1e-4;
        let mut x = self.angle;
        for _ in 0..8 {
            let f0 = self.closure_cost(held, x);
            let fp = self.closure_cost(held, x + h);
            let fm = self.closure_cost(held, x - h);
            let g = (fp - fm) / (2.0 * h);
            let c = (fp - 2.0 * f0 + fm) / (h * h);
            let step = if c > 1e-12 {
                -g / c
            } else {
                -g.signum() * 0.01
            };
            let next = (x + step.clamp(-0.2, 0.2)).clamp(lim.lower, lim.upper);
            if (next - x).abs() < 1e-10 {
                x = next;
                break;
            }
            x = next;
        }
        x
    }

    /// The robot's measured joint state.
    pub fn joint_state(&self) -> JointState {
        let mut m = JointState::default();
        m.header.stamp = self.time;
        let n = self.q.len().min(ipc_types::capacity::MAX_JOINTS);
        m.count = n as u32;
        m.positions[..n].copy_from_slice(&self.q[..n]);
        m.velocities[..n].copy_from_slice(&self.qd[..n]);
        m
    }

    /// The grippers' measured state: opening, effort, and whether each holds something.
    pub fn gripper_state(&self) -> GripperState {
        let mut m = GripperState::default();
        m.header.stamp = self.time;
        let n = self.grippers.len().min(ipc_types::capacity::MAX_GRIPPERS);
        m.count = n as u32;
        for (out, g) in m.grippers[..n].iter_mut().zip(&self.grippers) {
            *out = GripperReading {
                opening: g.opening,
                effort: if g.held.is_some() { g.effort } else { 0.0 },
                holding: g.held.is_some() as u8,
                reserved: [0; 7],
            };
        }
        m
    }

    /// Tags the camera would have seen but for a robot or chair link in the line of sight,
    /// summed over the frames so far.
    pub fn tags_occluded(&self) -> u64 {
        self.occluded
    }

    /// Of [`Sim::tags_occluded`], the tags whose line of sight a chair link blocked first (the
    /// folded seat in front of the back's tags).
    pub fn tags_occluded_by_chair(&self) -> u64 {
        self.occluded_by_chair
    }

    /// The camera's frame when one is due at the current time (camera rate), else `None`.
    pub fn camera_frame(&mut self) -> Option<TagDetections> {
        if self.time + 1e-12 < self.next_frame {
            return None;
        }
        self.next_frame += 1.0 / self.config.camera.rate_hz;
        while self.next_frame <= self.time {
            self.next_frame += 1.0 / self.config.camera.rate_hz;
        }
        self.frame_sequence += 1;
        self.setup
            .robot
            .link_poses_into(&self.q, &mut self.robot_poses);
        self.setup
            .chair
            .link_poses_into(&[self.angle], &mut self.chair_poses);
        let camera = match self.setup.camera_link {
            Some(l) => self.robot_poses[l.0] * self.setup.camera_offset,
            None => self.setup.camera_offset,
        };
        let to_camera = camera.inverse();
        let mut frame = TagDetections::new(self.time, 0);
        frame.header.sequence = self.frame_sequence;
        for t in &self.setup.tags {
            let in_camera = to_camera * self.setup.chair_pose * self.chair_poses[t.link.0] * t.pose;
            if !camera::visible(
                &in_camera,
                &self.config.camera,
                self.setup.intrinsics.as_ref(),
            ) {
                continue;
            }
            if self.config.camera.occlusion {
                // the line of sight from the camera to the tag's centre, past the robot's
                // links but the camera's own and the chair's links but the tag's own (the tag
                // lies on its surface; a tag facing away is the view angle's to drop)
                let eye = camera.translation.vector.into();
                let tag = (self.setup.chair_pose * self.chair_poses[t.link.0] * t.pose)
                    .translation
                    .vector
                    .into();
                let own = self.setup.camera_link.map(Part::Robot);
                let on = Part::Object(t.link);
                let hidden = self.setup.occluders.0.segment_blocked(
                    &mut self.occlusion,
                    &self.q,
                    &[self.angle],
                    &eye,
                    &tag,
                    &|p| Some(p) == own || p == on,
                );
                if let Some(part) = hidden {
                    self.occluded += 1;
                    self.occluded_by_chair += u64::from(matches!(part, Part::Object(_)));
                    continue;
                }
            }
            if self.rng.random::<f64>() < self.config.camera.dropout {
                continue;
            }
            let seen = camera::perturb(&in_camera, &self.config.camera, &mut self.rng);
            let q = seen.rotation.quaternion();
            let p = seen.translation.vector;
            if frame.detections().len() < MAX_TAGS_PER_FRAME {
                // `push` cannot fail below the capacity.
                let _ = frame.push(TagDetection::new(
                    t.id,
                    [p.x, p.y, p.z],
                    [q.w, q.i, q.j, q.k],
                ));
            }
        }
        Some(frame)
    }
}

impl SimSetup {
    fn robot_base_tool(&self, robot_poses: &[Isometry3<f64>], arm: usize) -> Isometry3<f64> {
        robot_poses[self.arms[arm].tip().0]
    }
}

/// `world` with every robot-robot and chair-chair pair left unchecked, so that a query sees
/// only what stops a knocked chair.
fn robot_chair_pairs_only(
    world: &CollisionWorld,
    robot: &RobotModel,
    chair: &RobotModel,
) -> CollisionWorld {
    let mut w = world.clone();
    let within = |n: usize, part: fn(LinkId) -> Part| {
        (0..n).flat_map(move |a| (a + 1..n).map(move |b| (part(LinkId(a)), part(LinkId(b)))))
    };
    let pairs: Vec<(Part, Part)> = within(robot.links().len(), Part::Robot)
        .chain(within(chair.links().len(), Part::Object))
        .collect();
    w.allow_all(&pairs, AllowReason::User);
    w
}

fn check_config(c: &SimConfig) -> Result<(), SimError> {
    let positive = [
        ("joint_time_constant", c.joint_time_constant, 10.0),
        ("gripper_speed", c.gripper_speed, 10.0),
        ("attach_distance", c.attach_distance, 1.0),
        ("attach_angle", c.attach_angle, std::f64::consts::PI),
        ("grasp_width", c.grasp_width, 1.0),
        ("break_distance", c.break_distance, 1.0),
        ("hand_contact_zone", c.hand_contact_zone, 1.0),
        ("command_timeout", c.command_timeout, 3600.0),
        ("camera.rate_hz", c.camera.rate_hz, 1000.0),
        (
            "camera.max_view_angle",
            c.camera.max_view_angle,
            std::f64::consts::FRAC_PI_2,
        ),
    ];
    for (name, v, max) in positive {
        if !(v.is_finite() && v > 0.0 && v <= max) {
            return Err(SimError::Config(format!(
                "{name} = {v} is outside (0, {max}]"
            )));
        }
    }
    let nonneg = [
        ("camera.rot_sigma", c.camera.rot_sigma, 1.0),
        ("camera.trans_sigma", c.camera.trans_sigma, 1.0),
        ("camera.dropout", c.camera.dropout, 1.0),
        ("camera.min_depth", c.camera.min_depth, 10.0),
    ];
    for (name, v, max) in nonneg {
        if !(v.is_finite() && (0.0..=max).contains(&v)) {
            return Err(SimError::Config(format!(
                "{name} = {v} is outside [0, {max}]"
            )));
        }
    }
    Ok(())
}
