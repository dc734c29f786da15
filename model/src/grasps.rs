//! Grasp sets: where a gripper may hold an object, one pose per grasp, each tied to one object
//! link.
//!
//! # File format (TOML)
//!
//! ```toml
//! # optional
//! [defaults]
//! finger_links_allowed = true   # finger links may touch the grasped link while holding it
//! half_turn_symmetric = true    # the grasps hold the same way turned half a turn about x
//!                               # (default false)
//! opening = 0.025               # the fingers' opening while a grasp is held (m): the width
//!                               # of the feature they close on (optional)
//!
//! [[grasp]]
//! id = "back_top_center"        # unique, non-empty
//! link = "chair_back"           # the object link the grasp belongs to
//! xyz = [0.0, 0.0, 0.85]        # tool-frame position in the link frame (m)
//! rpy = [1.5707963267948966, 1.5707963267948966, 0.0]   # URDF roll, pitch, yaw (rad)
//! description = "top bar from above"                     # optional
//! half_turn_symmetric = false   # optional, overrides the default for this grasp
//! opening = 0.03                # optional, overrides the default for this grasp
//! ```
//!
//! Each grasp is the pose of the gripper's tool frame (the arm's `tip` in the scene) in the frame of
//! its link at the moment the object is held: the tool frame's +x axis points out of the palm
//! (the approach direction), the fingers close along its y axis, and for a grasp around a tube
//! the tube runs along its z axis. Orientations use the URDF convention
//! `R = Rz(yaw) * Ry(pitch) * Rx(roll)`, i.e. [`UnitQuaternion::from_euler_angles`]`(r, p, y)`.
//!
//! Loading rejects an empty set, duplicate or empty ids, empty link names, arrays that do not
//! have three entries, non-finite numbers, numbers outside their physical range
//! ([`crate::ranges`]: positions within 100 m, angles within one turn) and unknown keys; every error names the source (file
//! path or `<string>`) and, where it applies, the grasp id.

use std::collections::HashSet;
use std::fmt;
use std::path::Path;

use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use serde::Deserialize;
use thiserror::Error;

use crate::error::Num;
use crate::ranges::{self, PhysicalRange};

/// Name used in errors for grasp sets parsed from a string rather than a file.
const INLINE_SOURCE: &str = "<string>";

/// Tolerance (rad) under which two grasp orientations count as equal when densifying.
const SAME_ROTATION_TOL: f64 = 1e-6;
/// Tolerance (m) for the distance of a grasp from a tube line when densifying.
const ON_LINE_TOL: f64 = 1e-6;

/// Why a grasp set could not be loaded or checked.
#[derive(Debug, Error)]
pub enum GraspError {
    /// The grasp file could not be read.
    #[error("{path}: cannot read grasp file: {source}")]
    Io {
        /// The file that was being read.
        path: String,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not valid TOML or does not have the grasp-file shape.
    #[error("{path}: invalid grasp file: {message}")]
    Parse {
        /// Source of the text (file path or `<string>`).
        path: String,
        /// The TOML/serde message, with its line and column.
        message: String,
    },
    /// The file holds no grasp.
    #[error("{path}: the grasp set is empty (expected at least one [[grasp]])")]
    Empty {
        /// Source of the text.
        path: String,
    },
    /// Two grasps share an id.
    #[error("{path}: duplicate grasp id \"{id}\"")]
    DuplicateId {
        /// Source of the text.
        path: String,
        /// The repeated id.
        id: String,
    },
    /// A required string is empty (the id, or the link of grasp `id`).
    #[error("{path}: grasp \"{id}\": field `{field}` must not be empty")]
    EmptyField {
        /// Source of the text.
        path: String,
        /// The grasp id (may itself be empty when the id is the empty field).
        id: String,
        /// The empty field.
        field: &'static str,
    },
    /// `xyz` or `rpy` does not have exactly three numbers.
    #[error("{path}: grasp \"{id}\": `{field}` must have 3 numbers, found {len}")]
    BadArrayLength {
        /// Source of the text.
        path: String,
        /// The grasp id.
        id: String,
        /// `xyz` or `rpy`.
        field: &'static str,
        /// The number of entries found.
        len: usize,
    },
    /// A number is NaN or infinite.
    #[error("{path}: grasp \"{id}\": `{field}` contains a non-finite number")]
    NonFinite {
        /// Source of the text.
        path: String,
        /// The grasp id.
        id: String,
        /// `xyz` or `rpy`.
        field: &'static str,
    },
    /// A number lies outside its physical range (see [`crate::ranges`]).
    #[error("{path}: grasp \"{id}\": `{field}` value {} is outside the physical range {range}", Num(*.value))]
    OutOfRange {
        /// Source of the text.
        path: String,
        /// The grasp id.
        id: String,
        /// `xyz` or `rpy`.
        field: &'static str,
        /// The value found.
        value: f64,
        /// The range it must lie in.
        range: PhysicalRange,
    },
    /// A grasp refers to a link the object model does not have.
    #[error("grasp \"{id}\" refers to unknown link \"{link}\" (object links: {known})")]
    UnknownLink {
        /// The grasp id.
        id: String,
        /// The link it names.
        link: String,
        /// The links the object model has, comma separated.
        known: String,
    },
}

/// One way of holding an object: the gripper tool-frame pose in the frame of one object link.
#[derive(Debug, Clone, PartialEq)]
pub struct Grasp {
    /// Unique id within its set (e.g. `"back_top_center"`).
    pub id: String,
    /// The object link this grasp belongs to.
    pub link: String,
    /// Pose of the gripper tool frame in the link frame when the object is held.
    pub pose: Isometry3<f64>,
    /// Free-text description (empty when the file gives none).
    pub description: String,
    /// Whether the tool frame turned half a turn about its approach axis (x) holds the object
    /// the same way: a two-finger gripper symmetric under that turn (the PR2's) around a
    /// feature symmetric under it (a round tube, which runs along tool z, reversed). Then
    /// [`turned_pose`](Self::turned_pose) is this grasp too, and a planner may take whichever
    /// of the two the arm reaches with less motion. From the file's `half_turn_symmetric`
    /// (per grasp, or the `[defaults]`; false when neither says).
    pub half_turn_symmetric: bool,
    /// The fingers' opening while the grasp is held (m): the width of what they close on.
    /// Collision checks of a state that holds the grasp put the fingers there (a free gripper
    /// moves open). From the file's `opening` (per grasp, or the `[defaults]`); `None` when
    /// neither says, and checks then take the fingers open, the widest they are commanded.
    pub opening: Option<f64>,
}

impl Grasp {
    /// The approach direction (tool-frame +x, pointing out of the palm) in the link frame.
    pub fn approach(&self) -> Vector3<f64> {
        self.pose.rotation * Vector3::x()
    }

    /// The finger closing direction (tool-frame +y) in the link frame.
    pub fn closing(&self) -> Vector3<f64> {
        self.pose.rotation * Vector3::y()
    }

    /// The pose turned half a turn about the tool frame's x axis (the approach): the fingers
    /// swapped, the approach the same.
    pub fn turned_pose(&self) -> Isometry3<f64> {
        self.pose * half_turn_about_x()
    }

    /// The tool-frame poses (link frame) that hold the object this way: the pose, and its
    /// [`turned_pose`](Self::turned_pose) when the grasp is half-turn symmetric.
    pub fn poses(&self) -> impl Iterator<Item = Isometry3<f64>> + '_ {
        std::iter::once(self.pose).chain(self.half_turn_symmetric.then(|| self.turned_pose()))
    }
}

/// Half a turn about the tool frame's x axis.
fn half_turn_about_x() -> Isometry3<f64> {
    Isometry3::from_parts(
        nalgebra::Translation3::identity(),
        nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    )
}

/// Set-wide settings from the optional `[defaults]` table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspDefaults {
    /// Whether the finger links may touch the grasped link while it is held (collision
    /// checkers should then skip finger-vs-grasped-link pairs). Defaults to `true`.
    pub finger_links_allowed: bool,
    /// [`Grasp::half_turn_symmetric`] for the grasps that do not say. Defaults to `false`.
    pub half_turn_symmetric: bool,
    /// [`Grasp::opening`] for the grasps that do not say. Defaults to `None`.
    pub opening: Option<f64>,
}

impl Default for GraspDefaults {
    fn default() -> Self {
        Self {
            finger_links_allowed: true,
            half_turn_symmetric: false,
            opening: None,
        }
    }
}

/// An ordered, non-empty set of grasps with unique ids.
///
/// The index of a grasp (its position in the file) is stable and can be used as a compact
/// grasp reference (for instance in fixed-size messages).
#[derive(Debug, Clone, PartialEq)]
pub struct GraspSet {
    grasps: Vec<Grasp>,
    defaults: GraspDefaults,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    #[serde(default)]
    defaults: Option<RawDefaults>,
    #[serde(default)]
    grasp: Vec<RawGrasp>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDefaults {
    #[serde(default = "default_true")]
    finger_links_allowed: bool,
    #[serde(default)]
    half_turn_symmetric: bool,
    #[serde(default)]
    opening: Option<f64>,
}

fn default_true() -> bool {
    true
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGrasp {
    id: String,
    link: String,
    xyz: Vec<f64>,
    rpy: Vec<f64>,
    #[serde(default)]
    description: String,
    #[serde(default)]
    half_turn_symmetric: Option<bool>,
    #[serde(default)]
    opening: Option<f64>,
}

/// Checks an opening of grasp `id` (`<defaults>` for the defaults' own): finite and within
/// [`ranges::OPENING`].
fn opening(path: &str, id: &str, v: Option<f64>) -> Result<Option<f64>, GraspError> {
    let Some(v) = v else { return Ok(None) };
    if !v.is_finite() {
        return Err(GraspError::NonFinite {
            path: path.to_owned(),
            id: id.to_owned(),
            field: "opening",
        });
    }
    if !ranges::OPENING.contains(v) {
        return Err(GraspError::OutOfRange {
            path: path.to_owned(),
            id: id.to_owned(),
            field: "opening",
            value: v,
            range: ranges::OPENING,
        });
    }
    Ok(Some(v))
}

/// Checks a 3-vector field of grasp `id`: three finite numbers within `range`.
fn vec3(
    path: &str,
    id: &str,
    field: &'static str,
    v: &[f64],
    range: PhysicalRange,
) -> Result<[f64; 3], GraspError> {
    let arr: [f64; 3] = v.try_into().map_err(|_| GraspError::BadArrayLength {
        path: path.to_owned(),
        id: id.to_owned(),
        field,
        len: v.len(),
    })?;
    if arr.iter().any(|x| !x.is_finite()) {
        return Err(GraspError::NonFinite {
            path: path.to_owned(),
            id: id.to_owned(),
            field,
        });
    }
    if let Some(&value) = arr.iter().find(|x| !range.contains(**x)) {
        return Err(GraspError::OutOfRange {
            path: path.to_owned(),
            id: id.to_owned(),
            field,
            value,
            range,
        });
    }
    Ok(arr)
}

pub(crate) use crate::tree::pose_from_xyz_rpy;

impl GraspSet {
    /// Parses a grasp set from TOML text (errors name the source as `<string>`).
    pub fn from_toml_str(text: &str) -> Result<Self, GraspError> {
        Self::parse(text, INLINE_SOURCE)
    }

    /// Reads and parses a grasp file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, GraspError> {
        let path = path.as_ref();
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| GraspError::Io {
            path: shown.clone(),
            source,
        })?;
        Self::parse(&text, &shown)
    }

    fn parse(text: &str, path: &str) -> Result<Self, GraspError> {
        let raw: RawFile = toml::from_str(text).map_err(|e| GraspError::Parse {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        if raw.grasp.is_empty() {
            return Err(GraspError::Empty {
                path: path.to_owned(),
            });
        }
        let defaults = match raw.defaults {
            Some(d) => GraspDefaults {
                finger_links_allowed: d.finger_links_allowed,
                half_turn_symmetric: d.half_turn_symmetric,
                opening: opening(path, "<defaults>", d.opening)?,
            },
            None => GraspDefaults::default(),
        };
        let mut seen = HashSet::new();
        let mut grasps = Vec::with_capacity(raw.grasp.len());
        for g in raw.grasp {
            if g.id.trim().is_empty() {
                return Err(GraspError::EmptyField {
                    path: path.to_owned(),
                    id: g.id,
                    field: "id",
                });
            }
            if g.link.trim().is_empty() {
                return Err(GraspError::EmptyField {
                    path: path.to_owned(),
                    id: g.id,
                    field: "link",
                });
            }
            if !seen.insert(g.id.clone()) {
                return Err(GraspError::DuplicateId {
                    path: path.to_owned(),
                    id: g.id,
                });
            }
            let xyz = vec3(path, &g.id, "xyz", &g.xyz, ranges::POSITION)?;
            let rpy = vec3(path, &g.id, "rpy", &g.rpy, ranges::ANGLE)?;
            let held_opening = opening(path, &g.id, g.opening)?.or(defaults.opening);
            grasps.push(Grasp {
                pose: pose_from_xyz_rpy(xyz, rpy),
                id: g.id,
                link: g.link,
                description: g.description,
                half_turn_symmetric: g
                    .half_turn_symmetric
                    .unwrap_or(defaults.half_turn_symmetric),
                opening: held_opening,
            });
        }
        Ok(Self { grasps, defaults })
    }

    /// The settings of the `[defaults]` table (or their defaults).
    pub fn defaults(&self) -> GraspDefaults {
        self.defaults
    }

    /// All grasps, in file order.
    pub fn iter(&self) -> std::slice::Iter<'_, Grasp> {
        self.grasps.iter()
    }

    /// The grasps as a slice, in file order.
    pub fn as_slice(&self) -> &[Grasp] {
        &self.grasps
    }

    /// Number of grasps.
    pub fn len(&self) -> usize {
        self.grasps.len()
    }

    /// Whether the set is empty (never true for a loaded set; kept for API completeness).
    pub fn is_empty(&self) -> bool {
        self.grasps.is_empty()
    }

    /// The grasp at `index`, if any.
    pub fn get(&self, index: usize) -> Option<&Grasp> {
        self.grasps.get(index)
    }

    /// The index and grasp with this id, if any.
    pub fn find(&self, id: &str) -> Option<(usize, &Grasp)> {
        self.grasps.iter().enumerate().find(|(_, g)| g.id == id)
    }

    /// The grasps that belong to `link`, with their indices, in file order.
    pub fn on_link<'a>(&'a self, link: &'a str) -> impl Iterator<Item = (usize, &'a Grasp)> + 'a {
        self.grasps
            .iter()
            .enumerate()
            .filter(move |(_, g)| g.link == link)
    }

    /// Checks that every grasp names one of `link_names` (the links of the object model).
    ///
    /// The first grasp whose link is unknown gives [`GraspError::UnknownLink`].
    pub fn validate_links(&self, link_names: &[&str]) -> Result<(), GraspError> {
        for g in &self.grasps {
            if !link_names.contains(&g.link.as_str()) {
                return Err(GraspError::UnknownLink {
                    id: g.id.clone(),
                    link: g.link.clone(),
                    known: link_names.join(", "),
                });
            }
        }
        Ok(())
    }

    /// A larger grasp set for scaling benchmarks: the original grasps (same indices), followed by
    /// `n` extra grasps inserted between each pair of neighbouring grasps on the same tube.
    ///
    /// How: grasps are grouped into *tube lines*: same link, same orientation (within 1e-6 rad)
    /// and positions on one line along the tool-frame z axis (the tube axis of a grasp that
    /// closes across a tube; within 1e-6 m). Grasps whose offset is along another axis (e.g. the
    /// left and right uprights, which lie along the closing axis) are never joined. Each line is
    /// sorted along its axis, and between consecutive grasps `a`, `b` the new grasps
    /// `k = 1..=n` sit at `a + (b - a) * k / (n + 1)` with the common orientation; their ids are
    /// `"{a.id}~{b.id}~{k}"`. `n = 0` gives a copy of the set.
    pub fn densified(&self, n: usize) -> GraspSet {
        let mut out = self.grasps.clone();
        if n > 0 {
            for line in self.tube_lines() {
                for pair in line.windows(2) {
                    let (a, b) = (&self.grasps[pair[0]], &self.grasps[pair[1]]);
                    let (pa, pb) = (a.pose.translation.vector, b.pose.translation.vector);
                    for k in 1..=n {
                        let s = k as f64 / (n + 1) as f64;
                        let p = pa + (pb - pa) * s;
                        out.push(Grasp {
                            id: format!("{}~{}~{}", a.id, b.id, k),
                            link: a.link.clone(),
                            pose: Isometry3::from_parts(Translation3::from(p), a.pose.rotation),
                            description: format!(
                                "interpolated {k}/{} of the way from {} to {}",
                                n + 1,
                                a.id,
                                b.id
                            ),
                            half_turn_symmetric: a.half_turn_symmetric,
                            opening: a.opening,
                        });
                    }
                }
            }
        }
        GraspSet {
            grasps: out,
            defaults: self.defaults,
        }
    }

    /// Groups grasp indices into tube lines (see [`GraspSet::densified`]), each sorted along
    /// its tube axis; only lines with at least two grasps are returned.
    fn tube_lines(&self) -> Vec<Vec<usize>> {
        let mut lines: Vec<Vec<usize>> = Vec::new();
        for (i, g) in self.grasps.iter().enumerate() {
            let slot = lines.iter_mut().find(|line| {
                let r = &self.grasps[line[0]];
                r.link == g.link
                    && r.pose.rotation.angle_to(&g.pose.rotation) < SAME_ROTATION_TOL
                    && distance_from_line(r, g.pose.translation.vector.into()) < ON_LINE_TOL
            });
            match slot {
                Some(line) => line.push(i),
                None => lines.push(vec![i]),
            }
        }
        lines.retain(|l| l.len() > 1);
        for line in &mut lines {
            let r = &self.grasps[line[0]];
            let axis = r.pose.rotation * Vector3::z();
            let origin = r.pose.translation.vector;
            line.sort_by(|&i, &j| {
                let ti = (self.grasps[i].pose.translation.vector - origin).dot(&axis);
                let tj = (self.grasps[j].pose.translation.vector - origin).dot(&axis);
                ti.total_cmp(&tj)
            });
        }
        lines
    }
}

/// Distance of `p` from the line through `reference`'s position along its tool z axis.
fn distance_from_line(reference: &Grasp, p: Point3<f64>) -> f64 {
    let axis = reference.pose.rotation * Vector3::z();
    let d = p.coords - reference.pose.translation.vector;
    (d - axis * d.dot(&axis)).norm()
}

impl<'a> IntoIterator for &'a GraspSet {
    type Item = &'a Grasp;
    type IntoIter = std::slice::Iter<'a, Grasp>;
    fn into_iter(self) -> Self::IntoIter {
        self.grasps.iter()
    }
}

impl fmt::Display for Grasp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let t = self.pose.translation.vector;
        write!(
            f,
            "{} on {} at ({:.3}, {:.3}, {:.3})",
            self.id, self.link, t.x, t.y, t.z
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    const TWO: &str = r#"
        [[grasp]]
        id = "a"
        link = "chair_back"
        xyz = [0.0, 0.1, 0.85]
        rpy = [1.5707963267948966, 1.5707963267948966, 0.0]
        description = "top bar"

        [[grasp]]
        id = "b"
        link = "chair_seat"
        xyz = [0.44, 0.0, -0.0125]
        rpy = [0.0, 0.0, 0.0]
    "#;

    fn err(text: &str) -> GraspError {
        match GraspSet::from_toml_str(text) {
            Ok(_) => panic!("expected an error for:\n{text}"),
            Err(e) => e,
        }
    }

    fn one(id: &str, link: &str, xyz: &str, rpy: &str) -> String {
        format!("[[grasp]]\nid = \"{id}\"\nlink = \"{link}\"\nxyz = {xyz}\nrpy = {rpy}\n")
    }

    #[test]
    fn parses_grasps_in_order() {
        let set = GraspSet::from_toml_str(TWO).unwrap();
        assert_eq!(set.len(), 2);
        assert!(!set.is_empty());
        assert!(set.defaults().finger_links_allowed);
        let (i, a) = set.find("a").unwrap();
        assert_eq!(i, 0);
        assert_eq!(a.link, "chair_back");
        assert_eq!(a.description, "top bar");
        assert!((a.pose.translation.vector - Vector3::new(0.0, 0.1, 0.85)).norm() < 1e-12);
        // roll = pitch = pi/2: approach (tool x) points down, fingers close along link x.
        assert!((a.approach() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        assert!((a.closing() - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
        let b = set.get(1).unwrap();
        assert_eq!(b.id, "b");
        assert_eq!(b.description, "");
        assert!(set.get(2).is_none());
        assert!(set.find("zzz").is_none());
        assert_eq!(set.iter().count(), 2);
        assert_eq!((&set).into_iter().count(), 2);
        let on_seat: Vec<_> = set.on_link("chair_seat").map(|(i, _)| i).collect();
        assert_eq!(on_seat, vec![1]);
        assert_eq!(set.on_link("chair_legs").count(), 0);
    }

    #[test]
    fn rpy_follows_the_urdf_convention() {
        let text = one("g", "l", "[1, 2, 3]", "[0.1, 0.2, 0.3]");
        let set = GraspSet::from_toml_str(&text).unwrap();
        let r = set.get(0).unwrap().pose.rotation.to_rotation_matrix();
        let rx = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), 0.1);
        let ry = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), 0.2);
        let rz = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3);
        let expected = rz * ry * rx;
        assert!((r.matrix() - expected.matrix()).norm() < 1e-12);
    }

    #[test]
    fn defaults_table_is_read() {
        let text = format!(
            "[defaults]\nfinger_links_allowed = false\n{}",
            one("g", "l", "[0, 0, 0]", "[0, 0, 0]")
        );
        let set = GraspSet::from_toml_str(&text).unwrap();
        assert!(!set.defaults().finger_links_allowed);
        assert!(!set.defaults().half_turn_symmetric);
        assert!(!set.get(0).unwrap().half_turn_symmetric);
        assert_eq!(set.get(0).unwrap().poses().count(), 1);
    }

    /// `half_turn_symmetric` comes from the defaults unless a grasp says otherwise; the turned
    /// pose keeps the position and the approach and reverses the closing direction.
    #[test]
    fn half_turn_symmetry_is_read_per_grasp_over_the_defaults() {
        let text = format!(
            "[defaults]\nhalf_turn_symmetric = true\n{}{}half_turn_symmetric = false\n",
            one("a", "l", "[0.1, 0.2, 0.3]", "[0.3, -0.2, 1.0]"),
            one("b", "l", "[0, 0, 0]", "[0, 0, 0]")
        );
        let set = GraspSet::from_toml_str(&text).unwrap();
        let (a, b) = (set.get(0).unwrap(), set.get(1).unwrap());
        assert!(a.half_turn_symmetric && !b.half_turn_symmetric);
        assert_eq!(b.poses().count(), 1);
        let poses: Vec<_> = a.poses().collect();
        assert_eq!(poses.len(), 2);
        let t = a.turned_pose();
        assert_eq!(poses[1], t);
        assert!((t.translation.vector - a.pose.translation.vector).norm() < 1e-15);
        assert!((t.rotation * Vector3::x() - a.approach()).norm() < 1e-12);
        assert!((t.rotation * Vector3::y() + a.closing()).norm() < 1e-12);
        assert!((a.pose.rotation.angle_to(&t.rotation) - std::f64::consts::PI).abs() < 1e-9);
    }

    /// `opening` comes from the defaults unless a grasp says otherwise, is `None` where
    /// neither says, and must be a finite opening of at most a metre.
    #[test]
    fn the_held_opening_is_read_per_grasp_over_the_defaults() {
        let text = format!(
            "[defaults]\nopening = 0.025\n{}{}opening = 0.04\n",
            one("a", "l", "[0, 0, 0]", "[0, 0, 0]"),
            one("b", "l", "[0, 0, 0]", "[0, 0, 0]")
        );
        let set = GraspSet::from_toml_str(&text).unwrap();
        assert_eq!(set.defaults().opening, Some(0.025));
        assert_eq!(set.get(0).unwrap().opening, Some(0.025));
        assert_eq!(set.get(1).unwrap().opening, Some(0.04));
        let none = GraspSet::from_toml_str(TWO).unwrap();
        assert!(none.iter().all(|g| g.opening.is_none()));
        assert_eq!(none.defaults().opening, None);
        for (text, what) in [
            (
                format!(
                    "[defaults]\nopening = 2.0\n{}",
                    one("a", "l", "[0, 0, 0]", "[0, 0, 0]")
                ),
                "<defaults>",
            ),
            (
                format!(
                    "{}opening = -0.01\n",
                    one("a", "l", "[0, 0, 0]", "[0, 0, 0]")
                ),
                "a",
            ),
        ] {
            match err(&text) {
                GraspError::OutOfRange { id, field, .. } => {
                    assert_eq!((id.as_str(), field), (what, "opening"));
                }
                e => panic!("{e}"),
            }
        }
        let nan = format!("{}opening = nan\n", one("a", "l", "[0, 0, 0]", "[0, 0, 0]"));
        assert!(matches!(
            err(&nan),
            GraspError::NonFinite {
                field: "opening",
                ..
            }
        ));
    }

    #[test]
    fn rejects_empty_set() {
        assert!(matches!(err(""), GraspError::Empty { .. }));
        assert!(matches!(
            err("[defaults]\nfinger_links_allowed = true\n"),
            GraspError::Empty { .. }
        ));
    }

    #[test]
    fn rejects_duplicate_ids() {
        let text = format!(
            "{}{}",
            one("dup", "l", "[0, 0, 0]", "[0, 0, 0]"),
            one("dup", "l", "[1, 0, 0]", "[0, 0, 0]")
        );
        let e = err(&text);
        assert!(matches!(&e, GraspError::DuplicateId { id, .. } if id == "dup"));
        assert!(e.to_string().contains("<string>"));
        assert!(e.to_string().contains("dup"));
    }

    #[test]
    fn rejects_wrong_array_length() {
        let e = err(&one("short", "l", "[0, 0]", "[0, 0, 0]"));
        assert!(matches!(
            &e,
            GraspError::BadArrayLength { id, field: "xyz", len: 2, .. } if id == "short"
        ));
        let e = err(&one("long", "l", "[0, 0, 0]", "[0, 0, 0, 0]"));
        assert!(matches!(
            &e,
            GraspError::BadArrayLength {
                field: "rpy",
                len: 4,
                ..
            }
        ));
        assert!(e.to_string().contains("long"));
    }

    #[test]
    fn rejects_non_finite_numbers() {
        let e = err(&one("n", "l", "[nan, 0, 0]", "[0, 0, 0]"));
        assert!(matches!(&e, GraspError::NonFinite { id, field: "xyz", .. } if id == "n"));
        let e = err(&one("i", "l", "[0, 0, 0]", "[0, inf, 0]"));
        assert!(matches!(&e, GraspError::NonFinite { field: "rpy", .. }));
    }

    #[test]
    fn rejects_values_outside_their_physical_range() {
        let e = err(&one("far", "l", "[1e308, 0, 0]", "[0, 0, 0]"));
        assert!(matches!(&e, GraspError::OutOfRange { id, field: "xyz", .. } if id == "far"));
        let msg = e.to_string();
        assert!(
            msg.contains("1e308") && msg.contains("[-100, 100] m"),
            "{msg}"
        );
        assert!(msg.len() < 200, "no 309-digit numbers: {msg}");
        let e = err(&one("spun", "l", "[0, 0, 0]", "[0, 0, 1e300]"));
        assert!(matches!(&e, GraspError::OutOfRange { field: "rpy", .. }));
        GraspSet::from_toml_str(&one("edge", "l", "[100, -100, 0]", "[6.28, -6.28, 0]")).unwrap();
    }

    #[test]
    fn rejects_empty_id_and_link() {
        let e = err(&one("", "l", "[0, 0, 0]", "[0, 0, 0]"));
        assert!(matches!(e, GraspError::EmptyField { field: "id", .. }));
        let e = err(&one("g", " ", "[0, 0, 0]", "[0, 0, 0]"));
        assert!(matches!(&e, GraspError::EmptyField { id, field: "link", .. } if id == "g"));
    }

    #[test]
    fn rejects_bad_toml_and_unknown_keys() {
        assert!(matches!(err("[[grasp]\n"), GraspError::Parse { .. }));
        let text = format!("{}colour = \"red\"\n", one("g", "l", "[0,0,0]", "[0,0,0]"));
        let e = err(&text);
        assert!(matches!(&e, GraspError::Parse { message, .. } if message.contains("colour")));
        // Missing required field.
        let e = err("[[grasp]]\nid = \"g\"\nlink = \"l\"\nxyz = [0,0,0]\n");
        assert!(matches!(&e, GraspError::Parse { message, .. } if message.contains("rpy")));
    }

    #[test]
    fn file_errors_name_the_path() {
        let e = GraspSet::from_file("/nonexistent/grasps.toml").unwrap_err();
        assert!(matches!(e, GraspError::Io { .. }));
        assert!(e.to_string().contains("/nonexistent/grasps.toml"));

        let dir = std::env::temp_dir().join(format!("grasps_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("bad.toml");
        std::fs::write(&file, one("g", "l", "[0, 0]", "[0, 0, 0]")).unwrap();
        let e = GraspSet::from_file(&file).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("bad.toml") && msg.contains("\"g\""), "{msg}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn validate_links_names_grasp_and_link() {
        let set = GraspSet::from_toml_str(TWO).unwrap();
        set.validate_links(&["chair_back", "chair_seat", "chair_legs"])
            .unwrap();
        let e = set.validate_links(&["chair_back"]).unwrap_err();
        assert!(
            matches!(&e, GraspError::UnknownLink { id, link, .. } if id == "b" && link == "chair_seat")
        );
    }

    /// Three grasps on one bar (offset along the tool z axis), two grasps on two uprights
    /// (offset along the closing axis) and one lone grasp.
    fn bar_and_uprights() -> GraspSet {
        // approach -z, closing +x: tool z = -y, so a bar along y.
        let down = format!("[{FRAC_PI_2}, {FRAC_PI_2}, 0.0]");
        let text = [
            one("bar_l", "back", "[0, 0.12, 0.85]", &down),
            one("bar_c", "back", "[0, 0.0, 0.85]", &down),
            one(
                "up_l",
                "back",
                "[0, 0.21, 0.7]",
                "[3.141592653589793, 0, 3.141592653589793]",
            ),
            one(
                "up_r",
                "back",
                "[0, -0.21, 0.7]",
                "[3.141592653589793, 0, 3.141592653589793]",
            ),
            one("bar_r", "back", "[0, -0.12, 0.85]", &down),
            one("seat", "seat", "[0, -0.12, 0.85]", &down),
        ]
        .concat();
        GraspSet::from_toml_str(&text).unwrap()
    }

    #[test]
    fn densified_interpolates_along_tubes_only() {
        let set = bar_and_uprights();
        assert_eq!(set.densified(0), set);
        let dense = set.densified(3);
        // bar: 3 grasps -> 2 gaps x 3; uprights are not joined; seat grasp is alone.
        assert_eq!(dense.len(), set.len() + 6);
        for (i, g) in set.iter().enumerate() {
            assert_eq!(dense.get(i), Some(g), "originals keep their indices");
        }
        let mut ids = HashSet::new();
        for g in dense.iter() {
            assert!(ids.insert(g.id.clone()), "unique id {}", g.id);
        }
        let bar_rot = set.find("bar_c").unwrap().1.pose.rotation;
        for g in dense.iter().skip(set.len()) {
            assert_eq!(g.link, "back");
            assert!(g.pose.rotation.angle_to(&bar_rot) < 1e-12);
            let t = g.pose.translation.vector;
            assert!((t.z - 0.85).abs() < 1e-12 && t.x.abs() < 1e-12);
            assert!(t.y.abs() < 0.12 && t.y.abs() > 0.0);
        }
        // Sorted along the bar: the first gap is between bar_r and bar_c or bar_c and bar_l.
        let (_, first) = dense
            .find("bar_r~bar_c~1")
            .or(dense.find("bar_l~bar_c~1"))
            .unwrap();
        assert!((first.pose.translation.vector.y.abs() - 0.09).abs() < 1e-12);
        assert!(dense.iter().all(|g| !g.id.starts_with("up_l~")));
    }
}
