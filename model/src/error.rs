//! The one error type of the model crate: every failure names the file, link, joint or value
//! that caused it, so a user with a broken URDF knows what to fix.

use std::fmt;

use thiserror::Error;

/// A number as messages print it: in plain decimal in the ranges people write (1e-4 to 1e6, and
/// zero), in scientific notation outside them, so that a hostile 1e308 reads `1e308` and not as
/// 309 digits. A precision (`{:.3}`) is kept in both forms; a small value printed with a
/// precision stays in plain decimal (`0.000`), as a fixed-width column expects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Num(pub f64);

/// Magnitude from which [`Num`] switches to scientific notation.
const NUM_LARGE: f64 = 1e6;
/// Magnitude under which [`Num`] without a precision switches to scientific notation.
const NUM_SMALL: f64 = 1e-4;

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        let a = v.abs();
        let plain = !v.is_finite()
            || a == 0.0
            || (a < NUM_LARGE && (a >= NUM_SMALL || f.precision().is_some()));
        match (plain, f.precision()) {
            (true, Some(p)) => write!(f, "{v:.p$}"),
            (true, None) => write!(f, "{v}"),
            (false, Some(p)) => write!(f, "{v:.p$e}"),
            (false, None) => write!(f, "{v:e}"),
        }
    }
}

/// What went wrong while loading a model or querying it.
#[derive(Debug, Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file that was asked for.
        path: String,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },
    /// The text is not a URDF that urdf-rs can parse (malformed XML, a missing attribute, an
    /// unknown joint type, a non-numeric value).
    #[error("malformed URDF: {0}")]
    Parse(String),
    /// A URDF file's content is wrong: the file, and what is wrong with it.
    #[error("{path}: {error}")]
    InFile {
        /// The file.
        path: String,
        /// What is wrong with its content.
        error: Box<ModelError>,
    },
    /// The XML nests elements deeper than [`crate::tree::MAX_URDF_DEPTH`]: refused before
    /// parsing, because the parser recurses once per level and a deep enough document
    /// overflows the stack (a real URDF nests about six levels).
    #[error(
        "the URDF nests elements more than {limit} levels deep (at line {line}); a URDF needs \
         about six, and deeper documents are refused before parsing"
    )]
    TooDeep {
        /// The depth limit.
        limit: usize,
        /// The line where the limit was passed.
        line: usize,
    },
    /// The robot has no links at all.
    #[error("the URDF has no links")]
    NoLinks,
    /// Two links share one name.
    #[error("duplicate link name `{0}`")]
    DuplicateLink(String),
    /// Two joints share one name.
    #[error("duplicate joint name `{0}`")]
    DuplicateJoint(String),
    /// A joint names a parent or child link that the file does not define.
    #[error("joint `{joint}` names link `{link}`, which does not exist")]
    MissingLink {
        /// The joint whose parent or child is missing.
        joint: String,
        /// The link name it used.
        link: String,
    },
    /// A link is the child of more than one joint.
    #[error("link `{link}` is the child of two joints (`{first}` and `{second}`)")]
    TwoParents {
        /// The link.
        link: String,
        /// The first joint that claims it.
        first: String,
        /// The second joint that claims it.
        second: String,
    },
    /// More than one link has no parent: the file describes a forest, not a tree.
    #[error("the URDF has {count} root links ({names}); a kinematic tree has exactly one")]
    MultipleRoots {
        /// How many roots.
        count: usize,
        /// Their names, comma separated.
        names: String,
    },
    /// The joints form a cycle, so some links are not reachable from the root.
    #[error("the joints form a cycle: links {0} are not reachable from the root")]
    Cycle(String),
    /// A joint type that this model does not support (floating, planar, spherical).
    #[error("joint `{joint}` has type {kind}, which the model does not support")]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its type as written.
        kind: String,
    },
    /// A number in the file is NaN or infinite where a finite value is needed.
    #[error("joint `{joint}`: {what} is not finite")]
    NonFinite {
        /// The joint (or link) it belongs to.
        joint: String,
        /// Which value.
        what: String,
    },
    /// A joint axis of zero length.
    #[error("joint `{0}` has a zero-length axis")]
    ZeroAxis(String),
    /// Lower limit above upper limit.
    #[error("joint `{joint}` has lower limit {} above upper limit {}", Num(*.lower), Num(*.upper))]
    InvertedLimits {
        /// The joint.
        joint: String,
        /// Its lower limit.
        lower: f64,
        /// Its upper limit.
        upper: f64,
    },
    /// A revolute or prismatic joint without a `<limit>` element.
    #[error("joint `{0}` is {1} but has no <limit> (lower and upper are required; a revolute joint without limits should be type=\"continuous\")")]
    MissingLimits(String, String),
    /// A mimic joint whose leader does not exist, is fixed, or leads back to itself.
    #[error("mimic joint `{joint}`: {reason}")]
    BadMimic {
        /// The mimic joint.
        joint: String,
        /// What is wrong with its leader.
        reason: String,
    },
    /// A link name that the model does not have.
    #[error("unknown link `{0}`")]
    UnknownLink(String),
    /// A joint name that the model does not have.
    #[error("unknown joint `{0}`")]
    UnknownJoint(String),
    /// A joint that is fixed or a mimic follower was given a value.
    #[error("joint `{0}` is not an independent variable (fixed or mimic)")]
    NotAVariable(String),
    /// A joint vector of the wrong length.
    #[error("expected {expected} joint values, got {got}")]
    WrongLength {
        /// The model's or chain's number of variables.
        expected: usize,
        /// The number supplied.
        got: usize,
    },
    /// A joint value that is NaN or infinite.
    #[error("joint `{joint}` value {} is not finite", Num(*.value))]
    NonFiniteValue {
        /// The joint.
        joint: String,
        /// The value given.
        value: f64,
    },
    /// A joint value outside the joint's limits.
    #[error(
        "joint `{joint}` value {} is outside its limits [{}, {}]",
        Num(*.value),
        Num(*.lower),
        Num(*.upper)
    )]
    OutOfLimits {
        /// The joint.
        joint: String,
        /// The value given.
        value: f64,
        /// The lower limit.
        lower: f64,
        /// The upper limit.
        upper: f64,
    },
    /// A chain was asked between links where the base is not an ancestor of the tip.
    #[error("link `{base}` is not an ancestor of `{tip}`: no serial chain between them")]
    NoChain {
        /// The requested base.
        base: String,
        /// The requested tip.
        tip: String,
    },
    /// A chain has more variables than the solvers' fixed capacity.
    #[error("chain `{base}` -> `{tip}` has {dof} variables; at most {max} are supported")]
    ChainTooLong {
        /// The requested base.
        base: String,
        /// The requested tip.
        tip: String,
        /// Its number of variables.
        dof: usize,
        /// The capacity.
        max: usize,
    },
    /// A collision element whose geometry cannot be turned into a primitive shape.
    #[error("link `{link}`: {reason}")]
    BadGeometry {
        /// The link.
        link: String,
        /// What is wrong.
        reason: String,
    },
}
