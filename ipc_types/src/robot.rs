//! Robot messages: [`JointCommand`] / [`GripperCommand`] (executor → sim or drivers) and
//! [`JointState`] / [`GripperState`] (sim or drivers → executor), all at the control rate.
//!
//! Joint order is the robot model's order (the `model` crate's joint list for the robot); a
//! message carries the first `count` joints of it.

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::capacity::{MAX_GRIPPERS, MAX_JOINTS};
use crate::check;
use crate::error::{Field, MessageError};
use crate::message::{impl_default, impl_message, used_slices, Header};
use crate::names::Topic;

/// Copies `items` into the front of `dst` (a message's counted array) and returns the count
/// to store in the message; refuses more items than the array holds (`{ctx}.count`).
fn fill<T: Copy>(ctx: &'static str, dst: &mut [T], items: &[T]) -> Result<u32, MessageError> {
    let n = items.len();
    if n > dst.len() {
        return Err(MessageError::CountAboveCapacity {
            field: Field::new(ctx, "count"),
            count: n as u64,
            capacity: dst.len() as u64,
        });
    }
    dst[..n].copy_from_slice(items);
    Ok(n as u32)
}

/// A builder's slice `path` must be as long as the first one (`expected`).
fn same_len(
    ctx: &'static str,
    path: &'static str,
    found: usize,
    expected: usize,
) -> Result<(), MessageError> {
    if found != expected {
        return Err(MessageError::LengthMismatch {
            field: Field::new(ctx, path),
            found: found as u64,
            expected: expected as u64,
        });
    }
    Ok(())
}

/// Measured joint state. Published by `sim` (or the drivers) at the control rate; received by
/// `executor`, which also copies it into each [`crate::PlanRequest`]. `header.stamp` is the
/// measurement time.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.JointState.v2")]
pub struct JointState {
    /// Schema version, sequence, measurement time.
    pub header: Header,
    /// Number of used joints (at most [`MAX_JOINTS`]).
    pub count: u32,
    /// Zero; explicit padding.
    pub reserved: u32,
    /// Joint positions (rad or m); entries at `count` and above are ignored.
    pub positions: [f64; MAX_JOINTS],
    /// Joint velocities (rad/s or m/s).
    pub velocities: [f64; MAX_JOINTS],
}

impl_message!(JointState, Topic::JointState);
impl_default!(JointState);
used_slices! {
    JointState, count <= MAX_JOINTS, len = "joints";
    /// Used positions.
    positions: f64;
    /// Used velocities.
    velocities: f64;
}

impl JointState {
    /// A state from slices of equal length, at most [`MAX_JOINTS`] long.
    pub fn from_slice(
        stamp: f64,
        positions: &[f64],
        velocities: &[f64],
    ) -> Result<Self, MessageError> {
        let mut m = Self::default();
        m.header.stamp = stamp;
        m.count = fill("JointState", &mut m.positions, positions)?;
        same_len(
            "JointState",
            "velocities",
            velocities.len(),
            positions.len(),
        )?;
        fill("JointState", &mut m.velocities, velocities)?;
        Ok(m)
    }

    pub(crate) fn check(&self, ctx: &'static str) -> Result<(), MessageError> {
        self.header.check(ctx)?;
        let n = check::count(Field::new(ctx, "count"), self.count, MAX_JOINTS)?;
        check::finite_all(Field::new(ctx, "positions[]"), &self.positions[..n])?;
        check::finite_all(Field::new(ctx, "velocities[]"), &self.velocities[..n])?;
        Ok(())
    }
}

/// Commanded joint setpoints. Published by `executor` at the fixed control rate (e.g. 1 kHz);
/// received by `sim` (or the drivers). `header.stamp` is the time the setpoint is for.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.JointCommand.v2")]
pub struct JointCommand {
    /// Schema version, sequence, setpoint time.
    pub header: Header,
    /// Number of used joints (at most [`MAX_JOINTS`]).
    pub count: u32,
    /// Zero; explicit padding.
    pub reserved: u32,
    /// Position setpoints (rad or m).
    pub positions: [f64; MAX_JOINTS],
    /// Velocity feed-forward (rad/s or m/s).
    pub velocities: [f64; MAX_JOINTS],
    /// Acceleration feed-forward (rad/s² or m/s²).
    pub accelerations: [f64; MAX_JOINTS],
}

impl_message!(JointCommand, Topic::JointCommand);
impl_default!(JointCommand);
used_slices! {
    JointCommand, count <= MAX_JOINTS, len = "joints";
    /// Used position setpoints.
    positions: f64;
    /// Used velocity feed-forward.
    velocities: f64;
    /// Used acceleration feed-forward.
    accelerations: f64;
}

impl JointCommand {
    /// A command from slices of equal length, at most [`MAX_JOINTS`] long.
    pub fn from_slices(
        stamp: f64,
        positions: &[f64],
        velocities: &[f64],
        accelerations: &[f64],
    ) -> Result<Self, MessageError> {
        let mut m = Self::default();
        m.header.stamp = stamp;
        m.count = fill("JointCommand", &mut m.positions, positions)?;
        let n = positions.len();
        same_len("JointCommand", "velocities", velocities.len(), n)?;
        same_len("JointCommand", "accelerations", accelerations.len(), n)?;
        fill("JointCommand", &mut m.velocities, velocities)?;
        fill("JointCommand", &mut m.accelerations, accelerations)?;
        Ok(m)
    }

    fn check(&self, ctx: &'static str) -> Result<(), MessageError> {
        self.header.check(ctx)?;
        let n = check::count(Field::new(ctx, "count"), self.count, MAX_JOINTS)?;
        check::finite_all(Field::new(ctx, "positions[]"), &self.positions[..n])?;
        check::finite_all(Field::new(ctx, "velocities[]"), &self.velocities[..n])?;
        check::finite_all(Field::new(ctx, "accelerations[]"), &self.accelerations[..n])?;
        Ok(())
    }
}

/// Setpoint for one gripper.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.GripperSetpoint.v2")]
pub struct GripperSetpoint {
    /// Target opening between the fingers (m, >= 0).
    pub opening: f64,
    /// Largest effort the gripper may apply (N, >= 0).
    pub max_effort: f64,
}

/// Commanded gripper setpoints, index = gripper index (PR2: 0 left, 1 right). Published by
/// `executor`; received by `sim` (or the drivers).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.GripperCommand.v2")]
pub struct GripperCommand {
    /// Schema version, sequence, setpoint time.
    pub header: Header,
    /// Number of used grippers (at most [`MAX_GRIPPERS`]).
    pub count: u32,
    /// Zero; explicit padding.
    pub reserved: u32,
    /// Per-gripper setpoints.
    pub grippers: [GripperSetpoint; MAX_GRIPPERS],
}

impl_message!(GripperCommand, Topic::GripperCommand);
impl_default!(GripperCommand);
used_slices! {
    GripperCommand, count <= MAX_GRIPPERS;
    /// Used setpoints.
    grippers: GripperSetpoint;
}

impl GripperCommand {
    /// A command for `setpoints.len()` grippers (at most [`MAX_GRIPPERS`]).
    pub fn from_slice(stamp: f64, setpoints: &[GripperSetpoint]) -> Result<Self, MessageError> {
        let mut m = Self::default();
        m.header.stamp = stamp;
        m.count = fill("GripperCommand", &mut m.grippers, setpoints)?;
        Ok(m)
    }

    fn check(&self, ctx: &'static str) -> Result<(), MessageError> {
        self.header.check(ctx)?;
        let n = check::count(Field::new(ctx, "count"), self.count, MAX_GRIPPERS)?;
        for (i, g) in self.grippers[..n].iter().enumerate() {
            check::range(
                Field::new(ctx, "grippers[].opening").at(i),
                g.opening,
                0.0,
                f64::MAX,
            )?;
            check::range(
                Field::new(ctx, "grippers[].max_effort").at(i),
                g.max_effort,
                0.0,
                f64::MAX,
            )?;
        }
        Ok(())
    }
}

/// Measured state of one gripper.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.GripperReading.v2")]
pub struct GripperReading {
    /// Opening between the fingers (m, >= 0).
    pub opening: f64,
    /// Effort being applied (N).
    pub effort: f64,
    /// 1 when the gripper holds something (closed on an object, not on itself), else 0.
    pub holding: u8,
    /// Zero; explicit padding.
    pub reserved: [u8; 7],
}

impl GripperReading {
    /// Whether the gripper reports holding something.
    pub fn is_holding(&self) -> bool {
        self.holding != 0
    }
}

/// Measured gripper states, index = gripper index. Published by `sim` (or the drivers);
/// received by `executor`, which also copies it into each [`crate::PlanRequest`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.GripperState.v2")]
pub struct GripperState {
    /// Schema version, sequence, measurement time.
    pub header: Header,
    /// Number of used grippers (at most [`MAX_GRIPPERS`]).
    pub count: u32,
    /// Zero; explicit padding.
    pub reserved: u32,
    /// Per-gripper readings.
    pub grippers: [GripperReading; MAX_GRIPPERS],
}

impl_message!(GripperState, Topic::GripperState);
impl_default!(GripperState);
used_slices! {
    GripperState, count <= MAX_GRIPPERS;
    /// Used readings.
    grippers: GripperReading;
}

impl GripperState {
    /// A state for `readings.len()` grippers (at most [`MAX_GRIPPERS`]).
    pub fn from_slice(stamp: f64, readings: &[GripperReading]) -> Result<Self, MessageError> {
        let mut m = Self::default();
        m.header.stamp = stamp;
        m.count = fill("GripperState", &mut m.grippers, readings)?;
        Ok(m)
    }

    pub(crate) fn check(&self, ctx: &'static str) -> Result<(), MessageError> {
        self.header.check(ctx)?;
        let n = check::count(Field::new(ctx, "count"), self.count, MAX_GRIPPERS)?;
        for (i, g) in self.grippers[..n].iter().enumerate() {
            check::range(
                Field::new(ctx, "grippers[].opening").at(i),
                g.opening,
                0.0,
                f64::MAX,
            )?;
            check::finite(Field::new(ctx, "grippers[].effort").at(i), g.effort)?;
            check::flag(Field::new(ctx, "grippers[].holding").at(i), g.holding)?;
        }
        Ok(())
    }
}
