//! The simulator: it stands in for the PR2's drivers and its head camera.
//!
//! Where it sits in the pipeline: the executor streams [`ipc_types::JointCommand`]s and
//! [`ipc_types::GripperCommand`]s at its fixed rate; the simulator integrates them
//! ([`Sim::apply_joint_command`], [`Sim::step`]) and answers with [`ipc_types::JointState`] and
//! [`ipc_types::GripperState`]; at camera rate it renders the chair's AR tags as
//! [`ipc_types::TagDetections`] for the estimator ([`Sim::camera_frame`]). A real robot replaces
//! it with drivers that speak the same messages.
//!
//! The world follows the chair's rules (`docs/ARCHITECTURE.md`): the chair's back stays on the
//! ground, its joint moves only while the hands hold two links that the joint moves relative to
//! each other, and then it follows the hands (least squares on the angle); a gripper closing
//! within tolerance of a grasp point attaches to it; a hand pulled away loses its grasp.
//! [`Fault`]s inject what the executor must survive: a slipping grasp, a bumped chair (it
//! turns until a robot link is in its way), a blocked arm. Contacts are resolved without
//! forces, quasi-statically. The joints follow their commands with a first-order lag, never
//! faster than the URDF's velocity limits (so no step is longer than a tube is thick). An arm
//! that moves into the chair pushes its seat and legs about the joint to where they clear it
//! ([`SimEvent::Pushed`]) where nothing holds the seat still: nobody holds the chair, or a hand
//! holds only its back. Where the chair cannot give way (its back, which stands on the ground,
//! a seat at its limit or held against another link, a seat or legs a hand holds) the arm
//! stalls in that step ([`SimEvent::Jammed`]); a hand near a free grasp brushes that grasp's
//! link without pushing it (the planner lets it touch there), and a holding hand's fingers wrap
//! their tube. While two hands hold two of the chair's bodies, the chair follows the hands
//! alone and an arm passes through it. The library is used without IPC by tests; the `sim`
//! process is a thin shell.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod camera;
pub mod fault;
pub mod node;
pub mod record;
mod world;

pub use camera::CameraConfig;
pub use fault::{Fault, FaultParseError, FaultTime};
pub use world::{Sim, SimConfig, SimError, SimEvent, SimSetup};
