//! World states and the keys the search uses to recognise configurations it has seen.

use crate::stance::Stance;

/// A world state: a stance, the object's joint state and the robot's joint state.
///
/// The vectors are the domain's own variables (for the chair: the seat angle; both arms'
/// joints), in the order the domain's [`crate::domain::Domain::robot_joint_names`] and
/// [`crate::domain::Domain::object_joint_names`] give.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldState {
    /// What each gripper holds.
    pub stance: Stance,
    /// The object's independent joint variables.
    pub object: Vec<f64>,
    /// The robot's planned joint variables.
    pub robot: Vec<f64>,
}

/// The discrete identity of a world state for duplicate detection: its configuration (stance
/// plus the object state, quantised by the domain) plus a domain-defined summary of the robot
/// state (0 when the robot's posture does not matter to the goal).
///
/// The search keeps one world state per key: the first one it reaches.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct StateKey {
    /// The stance.
    pub stance: Stance,
    /// The object state as a domain-defined index (for example the index of the chair angle
    /// in the list of candidate angles).
    pub object: u64,
    /// A domain-defined summary of the robot state (for example "at its goal posture").
    pub robot: u64,
}

impl StateKey {
    /// A key whose robot summary is 0.
    pub fn config(stance: Stance, object: u64) -> StateKey {
        StateKey {
            stance,
            object,
            robot: 0,
        }
    }
}
