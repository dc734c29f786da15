//! Physical ranges of the numbers the model reads from its input files (grasp sets, scene
//! files) and from the command line: the one place they are stated. A value outside them is a
//! typo or a hostile file (a grasp 1e308 m away, a chair turned by 1e300 rad), never a chair on
//! a floor in front of a robot, and it is refused with the range named instead of being carried
//! into kinematics where it would only show up as a failed IK or a 309-digit number.

use std::fmt;

use crate::error::Num;

/// A closed interval of physically meaningful values, with its unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicalRange {
    /// Smallest accepted value.
    pub lower: f64,
    /// Largest accepted value.
    pub upper: f64,
    /// The unit, as messages print it.
    pub unit: &'static str,
}

impl PhysicalRange {
    /// Whether `v` lies in the range (NaN never does).
    pub fn contains(&self, v: f64) -> bool {
        v >= self.lower && v <= self.upper
    }
}

impl fmt::Display for PhysicalRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "[{}, {}] {}",
            Num(self.lower),
            Num(self.upper),
            self.unit
        )
    }
}

/// Any position or offset in a scene or grasp file (a pose's `xyz`, a tag's centre): a
/// manipulation scene fits in a room, and 100 m leaves room for any real layout.
pub const POSITION: PhysicalRange = PhysicalRange {
    lower: -100.0,
    upper: 100.0,
    unit: "m",
};

/// Any angle written in a file or on the command line (a pose's `rpy`, the value of a
/// continuous joint): one turn either way covers every orientation, written any usual way.
pub const ANGLE: PhysicalRange = PhysicalRange {
    lower: -std::f64::consts::TAU,
    upper: std::f64::consts::TAU,
    unit: "rad",
};

/// A gripper's finger opening (the gap between the fingers): from closed to a metre, wider
/// than any gripper a manipulator carries.
pub const OPENING: PhysicalRange = PhysicalRange {
    lower: 0.0,
    upper: 1.0,
    unit: "m",
};

/// The edge length of an AR tag's black square: positive, and no larger than a poster.
pub const TAG_SIZE: PhysicalRange = PhysicalRange {
    lower: 1e-3,
    upper: 1.0,
    unit: "m",
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_hold_their_ends_and_print_compactly() {
        assert!(POSITION.contains(100.0) && POSITION.contains(-100.0));
        assert!(!POSITION.contains(1e308) && !POSITION.contains(f64::NAN));
        assert!(ANGLE.contains(std::f64::consts::PI) && !ANGLE.contains(1e300));
        assert!(!TAG_SIZE.contains(0.0) && TAG_SIZE.contains(0.08));
        assert_eq!(POSITION.to_string(), "[-100, 100] m");
        assert_eq!(
            ANGLE.to_string(),
            "[-6.283185307179586, 6.283185307179586] rad"
        );
    }

    #[test]
    fn numbers_print_compactly() {
        assert_eq!(Num(1e308).to_string(), "1e308");
        assert_eq!(Num(-1.5e300).to_string(), "-1.5e300");
        assert_eq!(Num(0.25).to_string(), "0.25");
        assert_eq!(Num(0.0).to_string(), "0");
        assert_eq!(Num(2e-7).to_string(), "2e-7");
        assert_eq!(format!("{:.3}", Num(1e308)), "1.000e308");
        assert_eq!(format!("{:.3}", Num(0.5)), "0.500");
        assert_eq!(format!("{:.3}", Num(2e-7)), "0.000");
        assert_eq!(Num(f64::NAN).to_string(), "NaN");
    }
}
