//! Scene files: which robot and object are used, where the object stands, where the camera is
//! and where the AR tags are stuck on the object.
//!
//! # File format (TOML)
//!
//! Paths are relative to the directory of the scene file (for [`Scene::from_toml_str`], to the
//! `base_dir` given). Poses are tables `{ xyz = [x, y, z], rpy = [roll, pitch, yaw] }` in
//! metres and radians with the URDF convention `R = Rz(yaw) * Ry(pitch) * Rx(roll)`.
//!
//! ```toml
//! [robot]
//! urdf = "pr2.urdf"
//! torso_joint = "torso_lift_joint"      # the joint held fixed while planning
//! torso_lift = 0.2                      # its value (m)
//! base_pose = { xyz = [0, 0, 0], rpy = [0, 0, 0] }   # base_footprint in the world; optional
//!
//! [robot.rest]                          # rest joint state: joint name = value (rad or m)
//! r_elbow_flex_joint = -0.5
//!
//! [[robot.arms]]                        # one per arm, in gripper order (crate::arms::ArmSpec)
//! name = "left"
//! base = "torso"                       # the chain's base link (IK targets are in its frame)
//! tip = "l_tool"                        # the tool frame (grasp poses are its poses)
//! hand = "l_palm"                       # the hand: this link and every link below it
//! gripper_joint = "l_finger_joint"
//! gripper_open = 0.548
//! gripper_closed = 0.0
//! max_opening = 0.09
//!
//! [chair]
//! urdf = "folding_chair.urdf"
//! grasps = "chair_grasps.toml"
//! pose = { xyz = [0.8, 0, 0], rpy = [0, 0, 3.141592653589793] }  # chair_back in base_footprint
//!
//! [camera]
//! link = "head_tilt_link"               # optional; without it the pose is in base_footprint
//! pose = { xyz = [0.0682, 0.03, 0.1146], rpy = [-1.5707963267948966, 0, -1.5707963267948966] }
//! intrinsics = { fx = 320.0, fy = 320.0, cx = 320.5, cy = 240.5, width = 640, height = 480 }
//!
//! [[tags]]
//! id = 0
//! link = "chair_back"
//! size = 0.08                           # black-square edge length (m)
//! xyz = [0.02, 0, 0.73]                 # tag centre in the link frame
//! rpy = [0, 1.5707963267948966, 0]      # tag z axis = outward normal
//! ```
//!
//! Loading rejects non-finite numbers, numbers outside their physical range
//! ([`crate::ranges`]: positions within 100 m, angles within one turn, tag sizes from 1 mm to
//! 1 m), arrays that are not three long, empty names, duplicate
//! tag ids, tag sizes that are not positive, non-positive intrinsics and unknown keys; each
//! error names the source and the offending field.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use serde::Deserialize;
use thiserror::Error;

use crate::error::Num;
use crate::grasps::pose_from_xyz_rpy;
use crate::ranges::{self, PhysicalRange};

/// Why a scene file could not be loaded.
#[derive(Debug, Error)]
pub enum SceneError {
    /// The scene file could not be read.
    #[error("{path}: cannot read scene file: {source}")]
    Io {
        /// The file that was being read.
        path: String,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not valid TOML or does not have the scene-file shape.
    #[error("{path}: invalid scene file: {message}")]
    Parse {
        /// Source of the text.
        path: String,
        /// The TOML/serde message, with its line and column.
        message: String,
    },
    /// A number is NaN or infinite.
    #[error("{path}: `{field}` is not a finite number")]
    NonFinite {
        /// Source of the text.
        path: String,
        /// Dotted name of the field (e.g. `chair.pose.xyz`).
        field: String,
    },
    /// A number lies outside its physical range (see [`crate::ranges`]).
    #[error("{path}: `{field}` value {} is outside the physical range {range}", Num(*.value))]
    OutOfRange {
        /// Source of the text.
        path: String,
        /// Dotted name of the field.
        field: String,
        /// The value found.
        value: f64,
        /// The range it must lie in.
        range: PhysicalRange,
    },
    /// An `xyz` or `rpy` array does not have three numbers.
    #[error("{path}: `{field}` must have 3 numbers, found {len}")]
    BadArrayLength {
        /// Source of the text.
        path: String,
        /// Dotted name of the field.
        field: String,
        /// Entries found.
        len: usize,
    },
    /// A required string is empty.
    #[error("{path}: `{field}` must not be empty")]
    EmptyField {
        /// Source of the text.
        path: String,
        /// Dotted name of the field.
        field: String,
    },
    /// Two tags share an id.
    #[error("{path}: duplicate tag id {id}")]
    DuplicateTagId {
        /// Source of the text.
        path: String,
        /// The repeated id.
        id: u32,
    },
    /// A tag size is not a finite number within [`crate::ranges::TAG_SIZE`].
    #[error("{path}: tag {id}: size must lie in {}, found {}", ranges::TAG_SIZE, Num(*.size))]
    BadTagSize {
        /// Source of the text.
        path: String,
        /// The tag id.
        id: u32,
        /// The size given.
        size: f64,
    },
    /// Camera intrinsics are out of range.
    #[error("{path}: camera intrinsics: {message}")]
    BadIntrinsics {
        /// Source of the text.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// The whole scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The robot and its fixed planning values.
    pub robot: RobotSection,
    /// The chair model, its grasps and its pose.
    pub chair: ChairSection,
    /// The camera used for tag detection.
    pub camera: CameraSection,
    /// The AR tags on the chair.
    pub tags: Vec<TagPlacement>,
}

/// The `[robot]` section.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSection {
    /// The robot URDF, resolved against the scene file's directory.
    pub urdf: PathBuf,
    /// Pose of the robot's root (`base_footprint`) in the world frame.
    pub base_pose: Isometry3<f64>,
    /// The joint held fixed while planning (the PR2's torso lift).
    pub torso_joint: String,
    /// The value [`RobotSection::torso_joint`] is held at while planning (m or rad).
    pub torso_lift: f64,
    /// Rest joint state, joint name to value (rad or m); joints not listed rest at 0.
    pub rest: BTreeMap<String, f64>,
    /// The robot's arms (`[[robot.arms]]`), in gripper-index order; resolve them against the
    /// robot with [`crate::arms::resolve_arms`].
    pub arms: Vec<crate::arms::ArmSpec>,
}

/// The `[chair]` section.
#[derive(Debug, Clone, PartialEq)]
pub struct ChairSection {
    /// The chair URDF, resolved against the scene file's directory.
    pub urdf: PathBuf,
    /// The chair grasp file, resolved against the scene file's directory.
    pub grasps: PathBuf,
    /// Pose of the chair's base link (`chair_back`) in the robot frame (`base_footprint`).
    pub pose: Isometry3<f64>,
}

/// Pinhole intrinsics of the camera (pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along image x.
    pub fx: f64,
    /// Focal length along image y.
    pub fy: f64,
    /// Principal point, x.
    pub cx: f64,
    /// Principal point, y.
    pub cy: f64,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
}

/// The `[camera]` section.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSection {
    /// The robot link the camera is mounted on; `None` means `pose` is in the robot frame.
    pub link: Option<String>,
    /// Pose of the camera optical frame (z forward, x right, y down) in `link`'s frame (or in
    /// the robot frame).
    pub pose: Isometry3<f64>,
    /// Pinhole intrinsics, if given.
    pub intrinsics: Option<Intrinsics>,
}

/// One AR tag stuck on a chair link.
#[derive(Debug, Clone, PartialEq)]
pub struct TagPlacement {
    /// Tag id (unique in the scene).
    pub id: u32,
    /// The chair link the tag is on.
    pub link: String,
    /// Pose of the tag centre in the link frame; the tag's z axis is its outward normal.
    pub pose: Isometry3<f64>,
    /// Edge length of the tag's black square (m).
    pub size: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    robot: RawRobot,
    chair: RawChair,
    camera: RawCamera,
    #[serde(default)]
    tags: Vec<RawTag>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPose {
    xyz: Vec<f64>,
    rpy: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    urdf: PathBuf,
    #[serde(default)]
    base_pose: Option<RawPose>,
    torso_joint: String,
    torso_lift: f64,
    #[serde(default)]
    rest: BTreeMap<String, f64>,
    #[serde(default)]
    arms: Vec<crate::arms::ArmSpec>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawChair {
    urdf: PathBuf,
    grasps: PathBuf,
    pose: RawPose,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCamera {
    #[serde(default)]
    link: Option<String>,
    pose: RawPose,
    #[serde(default)]
    intrinsics: Option<RawIntrinsics>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawIntrinsics {
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    width: u32,
    height: u32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTag {
    id: u32,
    link: String,
    xyz: Vec<f64>,
    rpy: Vec<f64>,
    size: f64,
}

/// Validation context: the source name for errors.
struct Ctx<'a> {
    path: &'a str,
}

impl Ctx<'_> {
    fn finite(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(SceneError::NonFinite {
                path: self.path.to_owned(),
                field: field.to_owned(),
            })
        }
    }

    fn in_range(&self, field: &str, v: f64, range: PhysicalRange) -> Result<f64, SceneError> {
        self.finite(field, v)?;
        if range.contains(v) {
            Ok(v)
        } else {
            Err(SceneError::OutOfRange {
                path: self.path.to_owned(),
                field: field.to_owned(),
                value: v,
                range,
            })
        }
    }

    fn vec3(&self, field: &str, v: &[f64], range: PhysicalRange) -> Result<[f64; 3], SceneError> {
        let arr: [f64; 3] = v.try_into().map_err(|_| SceneError::BadArrayLength {
            path: self.path.to_owned(),
            field: field.to_owned(),
            len: v.len(),
        })?;
        for x in arr {
            self.in_range(field, x, range)?;
        }
        Ok(arr)
    }

    fn pose(&self, field: &str, p: &RawPose) -> Result<Isometry3<f64>, SceneError> {
        let xyz = self.vec3(&format!("{field}.xyz"), &p.xyz, ranges::POSITION)?;
        let rpy = self.vec3(&format!("{field}.rpy"), &p.rpy, ranges::ANGLE)?;
        Ok(pose_from_xyz_rpy(xyz, rpy))
    }

    fn non_empty(&self, field: &str, s: &str) -> Result<(), SceneError> {
        if s.trim().is_empty() {
            Err(SceneError::EmptyField {
                path: self.path.to_owned(),
                field: field.to_owned(),
            })
        } else {
            Ok(())
        }
    }

    fn path_field(&self, field: &str, base: &Path, p: &Path) -> Result<PathBuf, SceneError> {
        self.non_empty(field, &p.to_string_lossy())?;
        Ok(base.join(p))
    }

    fn intrinsics(&self, r: &RawIntrinsics) -> Result<Intrinsics, SceneError> {
        for (name, v) in [("fx", r.fx), ("fy", r.fy), ("cx", r.cx), ("cy", r.cy)] {
            self.finite(&format!("camera.intrinsics.{name}"), v)?;
        }
        let bad = |message: String| SceneError::BadIntrinsics {
            path: self.path.to_owned(),
            message,
        };
        if r.fx <= 0.0 || r.fy <= 0.0 {
            return Err(bad(format!(
                "focal lengths must be positive (fx = {}, fy = {})",
                Num(r.fx),
                Num(r.fy)
            )));
        }
        if r.width == 0 || r.height == 0 {
            return Err(bad(format!(
                "image size must be positive ({} x {})",
                r.width, r.height
            )));
        }
        Ok(Intrinsics {
            fx: r.fx,
            fy: r.fy,
            cx: r.cx,
            cy: r.cy,
            width: r.width,
            height: r.height,
        })
    }
}

impl Scene {
    /// The robot's rest joint vector: the scene's rest posture, with the torso joint
    /// ([`RobotSection::torso_joint`], which the robot must have) at its planning value, and
    /// every other variable at 0. A rest
    /// entry that names no variable of `robot` is an error naming it, a value off its joint's
    /// limits (a continuous joint's limits being [`ranges::ANGLE`]) an error naming both.
    pub fn rest_configuration(
        &self,
        robot: &crate::RobotModel,
    ) -> Result<Vec<f64>, crate::ModelError> {
        for (name, &value) in &self.robot.rest {
            let joint = robot.joint_by_name(name)?;
            if joint.kind == crate::JointKind::Continuous && !ranges::ANGLE.contains(value) {
                return Err(crate::ModelError::OutOfLimits {
                    joint: name.clone(),
                    value,
                    lower: ranges::ANGLE.lower,
                    upper: ranges::ANGLE.upper,
                });
            }
        }
        let mut q = robot
            .configuration_from_named(self.robot.rest.iter().map(|(k, v)| (k.as_str(), *v)))?;
        q[robot.variable_index(&self.robot.torso_joint)?] = self.robot.torso_lift;
        robot.check_configuration(&q)?;
        Ok(q)
    }

    /// The camera's pose in the robot frame (the frame the chair pose is given in) with the
    /// robot at rest: through `camera.link` when the camera is mounted on the robot.
    pub fn camera_pose_at_rest(
        &self,
        robot: &crate::RobotModel,
    ) -> Result<Isometry3<f64>, crate::ModelError> {
        match &self.camera.link {
            None => Ok(self.camera.pose),
            Some(link) => {
                let q = self.rest_configuration(robot)?;
                Ok(robot.link_pose(&q, robot.link_id(link)?)? * self.camera.pose)
            }
        }
    }

    /// Reads a scene file; relative paths in it are resolved against its directory.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, SceneError> {
        let path = path.as_ref();
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: shown.clone(),
            source,
        })?;
        let base = path.parent().unwrap_or_else(|| Path::new(""));
        Self::parse(&text, base, &shown)
    }

    /// Parses a scene from TOML text; relative paths in it are resolved against `base_dir`.
    /// Errors name the source as `<string>`.
    pub fn from_toml_str(text: &str, base_dir: impl AsRef<Path>) -> Result<Self, SceneError> {
        Self::parse(text, base_dir.as_ref(), "<string>")
    }

    fn parse(text: &str, base: &Path, path: &str) -> Result<Self, SceneError> {
        let raw: RawScene = toml::from_str(text).map_err(|e| SceneError::Parse {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        let cx = Ctx { path };

        let robot = RobotSection {
            urdf: cx.path_field("robot.urdf", base, &raw.robot.urdf)?,
            base_pose: match &raw.robot.base_pose {
                Some(p) => cx.pose("robot.base_pose", p)?,
                None => Isometry3::identity(),
            },
            torso_joint: {
                cx.non_empty("robot.torso_joint", &raw.robot.torso_joint)?;
                raw.robot.torso_joint
            },
            torso_lift: cx.finite("robot.torso_lift", raw.robot.torso_lift)?,
            rest: raw.robot.rest,
            arms: raw.robot.arms,
        };
        for (i, arm) in robot.arms.iter().enumerate() {
            for (field, v) in [
                ("name", &arm.name),
                ("base", &arm.base),
                ("tip", &arm.tip),
                ("hand", &arm.hand),
                ("gripper_joint", &arm.gripper_joint),
            ] {
                cx.non_empty(&format!("robot.arms[{i}].{field}"), v)?;
            }
            for (field, v) in [
                ("gripper_open", arm.gripper_open),
                ("gripper_closed", arm.gripper_closed),
                ("max_opening", arm.max_opening),
            ] {
                cx.finite(&format!("robot.arms[{i}].{field}"), v)?;
            }
        }
        for (joint, v) in &robot.rest {
            cx.non_empty("robot.rest (joint name)", joint)?;
            cx.finite(&format!("robot.rest.{joint}"), *v)?;
        }

        let chair = ChairSection {
            urdf: cx.path_field("chair.urdf", base, &raw.chair.urdf)?,
            grasps: cx.path_field("chair.grasps", base, &raw.chair.grasps)?,
            pose: cx.pose("chair.pose", &raw.chair.pose)?,
        };

        if let Some(link) = &raw.camera.link {
            cx.non_empty("camera.link", link)?;
        }
        let camera = CameraSection {
            pose: cx.pose("camera.pose", &raw.camera.pose)?,
            intrinsics: raw
                .camera
                .intrinsics
                .as_ref()
                .map(|i| cx.intrinsics(i))
                .transpose()?,
            link: raw.camera.link,
        };

        let mut seen = HashSet::new();
        let mut tags = Vec::with_capacity(raw.tags.len());
        for t in raw.tags {
            if !seen.insert(t.id) {
                return Err(SceneError::DuplicateTagId {
                    path: path.to_owned(),
                    id: t.id,
                });
            }
            cx.non_empty(&format!("tags[id = {}].link", t.id), &t.link)?;
            if !ranges::TAG_SIZE.contains(t.size) {
                return Err(SceneError::BadTagSize {
                    path: path.to_owned(),
                    id: t.id,
                    size: t.size,
                });
            }
            tags.push(TagPlacement {
                id: t.id,
                pose: cx.pose(
                    &format!("tags[id = {}]", t.id),
                    &RawPose {
                        xyz: t.xyz,
                        rpy: t.rpy,
                    },
                )?,
                link: t.link,
                size: t.size,
            });
        }

        Ok(Scene {
            robot,
            chair,
            camera,
            tags,
        })
    }

    /// The tag with this id, if any.
    pub fn tag(&self, id: u32) -> Option<&TagPlacement> {
        self.tags.iter().find(|t| t.id == id)
    }

    /// The tags on one chair link, in file order.
    pub fn tags_on<'a>(&'a self, link: &'a str) -> impl Iterator<Item = &'a TagPlacement> + 'a {
        self.tags.iter().filter(move |t| t.link == link)
    }
}

/// Where a process finds a file given on its command line: `path` as given when it exists
/// (absolute, or relative to the working directory), else relative to `workspace` (the
/// repository root a binary was built in), so that `--scene assets/scene.toml`, the default of
/// every binary, works from the repository root and from a crate directory (where `cargo test`
/// runs integration tests). A path found in neither is returned as given, so that loading it
/// reports it by the name the user wrote.
pub fn resolve_path(path: &Path, workspace: &Path) -> PathBuf {
    if path.is_absolute() || path.exists() {
        return path.to_path_buf();
    }
    let there = workspace.join(path);
    if there.exists() {
        there
    } else {
        path.to_path_buf()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    const SCENE: &str = r#"
        [robot]
        urdf = "pr2.urdf"
        torso_joint = "torso_lift_joint"
        torso_lift = 0.2
        [robot.rest]
        r_elbow_flex_joint = -1.5
        l_elbow_flex_joint = -1.5

        [chair]
        urdf = "folding_chair.urdf"
        grasps = "sub/chair_grasps.toml"
        pose = { xyz = [0.8, 0.0, 0.0], rpy = [0.0, 0.0, 3.141592653589793] }

        [camera]
        link = "head_tilt_link"
        pose = { xyz = [0.07, 0.03, 0.11], rpy = [-1.5707963267948966, 0.0, -1.5707963267948966] }
        intrinsics = { fx = 320.0, fy = 320.0, cx = 320.5, cy = 240.5, width = 640, height = 480 }

        [[tags]]
        id = 3
        link = "chair_back"
        size = 0.08
        xyz = [0.01, 0.0, 0.73]
        rpy = [0.0, 1.5707963267948966, 0.0]

        [[tags]]
        id = 7
        link = "chair_seat"
        size = 0.06
        xyz = [0.2, 0.0, 0.0]
        rpy = [0.0, 0.0, 0.0]
    "#;

    fn err(text: &str) -> SceneError {
        match Scene::from_toml_str(text, "/base") {
            Ok(_) => panic!("expected an error for:\n{text}"),
            Err(e) => e,
        }
    }

    #[test]
    fn parses_a_scene() {
        let s = Scene::from_toml_str(SCENE, "/assets").unwrap();
        assert_eq!(s.robot.urdf, PathBuf::from("/assets/pr2.urdf"));
        assert_eq!(s.robot.base_pose, Isometry3::identity());
        assert_eq!(s.robot.torso_lift, 0.2);
        assert_eq!(s.robot.rest.len(), 2);
        assert_eq!(s.robot.rest["r_elbow_flex_joint"], -1.5);
        assert_eq!(
            s.chair.grasps,
            PathBuf::from("/assets/sub/chair_grasps.toml")
        );
        // yaw = pi: the chair's +x points along the robot's -x.
        let fwd = s.chair.pose.rotation * Vector3::x();
        assert!((fwd + Vector3::x()).norm() < 1e-12);
        assert!((s.chair.pose.translation.vector.x - 0.8).abs() < 1e-12);
        assert_eq!(s.camera.link.as_deref(), Some("head_tilt_link"));
        // Optical frame: z forward = link x.
        let z = s.camera.pose.rotation * Vector3::z();
        assert!((z - Vector3::x()).norm() < 1e-12);
        let k = s.camera.intrinsics.unwrap();
        assert_eq!((k.width, k.height), (640, 480));
        assert_eq!(s.tags.len(), 2);
        let t = s.tag(3).unwrap();
        assert_eq!(t.link, "chair_back");
        assert_eq!(t.size, 0.08);
        // Tag normal (z) along the link's +x.
        assert!((t.pose.rotation * Vector3::z() - Vector3::x()).norm() < 1e-12);
        assert!(s.tag(4).is_none());
        assert_eq!(s.tags_on("chair_seat").count(), 1);
    }

    #[test]
    fn optional_parts_default() {
        let text = r#"
            [robot]
            urdf = "pr2.urdf"
            torso_joint = "torso_lift_joint"
            torso_lift = 0.0
            base_pose = { xyz = [1.0, 2.0, 0.0], rpy = [0.0, 0.0, 0.5] }
            [chair]
            urdf = "c.urdf"
            grasps = "g.toml"
            pose = { xyz = [0, 0, 0], rpy = [0, 0, 0] }
            [camera]
            pose = { xyz = [0, 0, 1.5], rpy = [0, 0, 0] }
        "#;
        let s = Scene::from_toml_str(text, "").unwrap();
        assert!(s.robot.rest.is_empty());
        assert!(s.camera.link.is_none());
        assert!(s.camera.intrinsics.is_none());
        assert!(s.tags.is_empty());
        assert!((s.robot.base_pose.translation.vector.y - 2.0).abs() < 1e-12);
        assert_eq!(s.robot.urdf, PathBuf::from("pr2.urdf"));
    }

    #[test]
    fn rejects_duplicate_tag_ids() {
        let text = SCENE.replace("id = 7", "id = 3");
        let e = err(&text);
        assert!(matches!(e, SceneError::DuplicateTagId { id: 3, .. }));
        assert!(e.to_string().contains("duplicate tag id 3"));
    }

    #[test]
    fn rejects_bad_tag_sizes() {
        for bad in ["0.0", "-0.05", "nan", "inf"] {
            let text = SCENE.replace("size = 0.06", &format!("size = {bad}"));
            let e = err(&text);
            assert!(
                matches!(e, SceneError::BadTagSize { id: 7, .. }),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn rejects_non_finite_values() {
        let e = err(&SCENE.replace("torso_lift = 0.2", "torso_lift = nan"));
        assert!(matches!(&e, SceneError::NonFinite { field, .. } if field == "robot.torso_lift"));
        let e = err(&SCENE.replace("xyz = [0.8, 0.0, 0.0]", "xyz = [inf, 0.0, 0.0]"));
        assert!(matches!(&e, SceneError::NonFinite { field, .. } if field == "chair.pose.xyz"));
        let e = err(&SCENE.replace("r_elbow_flex_joint = -1.5", "r_elbow_flex_joint = -inf"));
        assert!(
            matches!(&e, SceneError::NonFinite { field, .. } if field == "robot.rest.r_elbow_flex_joint")
        );
        let e = err(&SCENE.replace("fx = 320.0", "fx = nan"));
        assert!(
            matches!(&e, SceneError::NonFinite { field, .. } if field == "camera.intrinsics.fx")
        );
        let e = err(&SCENE.replace("xyz = [0.2, 0.0, 0.0]", "xyz = [0.2, nan, 0.0]"));
        assert!(e.to_string().contains("tags[id = 7].xyz"), "{e}");
    }

    #[test]
    fn rejects_values_outside_their_physical_range() {
        let e = err(&SCENE.replace(
            "rpy = [0.0, 0.0, 3.141592653589793]",
            "rpy = [0.0, 0.0, 1e300]",
        ));
        assert!(
            matches!(&e, SceneError::OutOfRange { field, value, .. } if field == "chair.pose.rpy" && *value == 1e300)
        );
        let msg = e.to_string();
        assert!(msg.contains("1e300") && msg.contains("rad"), "{msg}");
        assert!(msg.len() < 200, "no 301-digit numbers: {msg}");
        let e = err(&SCENE.replace("xyz = [0.8, 0.0, 0.0]", "xyz = [1e308, 0.0, 0.0]"));
        assert!(matches!(&e, SceneError::OutOfRange { field, .. } if field == "chair.pose.xyz"));
        let e = err(&SCENE.replace("size = 0.06", "size = 1e300"));
        assert!(matches!(e, SceneError::BadTagSize { id: 7, .. }), "{e}");
    }

    #[test]
    fn rejects_wrong_array_length() {
        let e = err(&SCENE.replace("xyz = [0.8, 0.0, 0.0]", "xyz = [0.8, 0.0]"));
        assert!(
            matches!(&e, SceneError::BadArrayLength { field, len: 2, .. } if field == "chair.pose.xyz")
        );
    }

    #[test]
    fn rejects_bad_intrinsics() {
        let e = err(&SCENE.replace("fy = 320.0", "fy = 0.0"));
        assert!(matches!(e, SceneError::BadIntrinsics { .. }));
        let e = err(&SCENE.replace("width = 640", "width = 0"));
        assert!(matches!(e, SceneError::BadIntrinsics { .. }));
    }

    #[test]
    fn rejects_empty_names() {
        let e = err(&SCENE.replace("link = \"chair_seat\"", "link = \"\""));
        assert!(matches!(&e, SceneError::EmptyField { field, .. } if field == "tags[id = 7].link"));
        let e = err(&SCENE.replace("urdf = \"pr2.urdf\"", "urdf = \"\""));
        assert!(matches!(&e, SceneError::EmptyField { field, .. } if field == "robot.urdf"));
        let e = err(&SCENE.replace("link = \"head_tilt_link\"", "link = \"\""));
        assert!(matches!(&e, SceneError::EmptyField { field, .. } if field == "camera.link"));
    }

    #[test]
    fn rejects_bad_toml_missing_and_unknown_fields() {
        assert!(matches!(err("[robot"), SceneError::Parse { .. }));
        let e = err(&SCENE.replace("torso_lift = 0.2", ""));
        assert!(matches!(&e, SceneError::Parse { message, .. } if message.contains("torso_lift")));
        let e = err(&SCENE.replace("size = 0.08", "size = 0.08\ncolour = 1"));
        assert!(matches!(&e, SceneError::Parse { message, .. } if message.contains("colour")));
        let e = err(&SCENE.replace("id = 3", "id = -3"));
        assert!(matches!(e, SceneError::Parse { .. }));
    }

    #[test]
    fn file_paths_resolve_against_the_scene_directory() {
        let dir = std::env::temp_dir().join(format!("scene_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("scene.toml");
        std::fs::write(&file, SCENE).unwrap();
        let s = Scene::from_file(&file).unwrap();
        assert_eq!(s.robot.urdf, dir.join("pr2.urdf"));
        assert_eq!(s.chair.urdf, dir.join("folding_chair.urdf"));
        std::fs::write(&file, SCENE.replace("id = 7", "id = 3")).unwrap();
        let e = Scene::from_file(&file).unwrap_err();
        assert!(e.to_string().contains("scene.toml"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
        let e = Scene::from_file(dir.join("missing.toml")).unwrap_err();
        assert!(matches!(e, SceneError::Io { .. }));
    }
}
