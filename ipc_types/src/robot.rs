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
use crate::message::{impl_default, impl_message, Header};
use crate::names::Topic;

fn too_many(ctx: &'static str, path: &'static str, n: usize, cap: usize) -> MessageError {
    MessageError::CountAboveCapacity {
        field: Field::new(ctx, path),
        count: n as u64,
        capacity: cap as u64,
    }
}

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
#[type_name("msp.JointState.v1")]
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

impl JointState {
    /// A state from slices of equal length, at most [`MAX_JOINTS`] long.
    pub fn from_slice(
        stamp: f64,
        positions: &[f64],
        velocities: &[f64],
    ) -> Result<Self, MessageError> {
        let n = positions.len();
        if n > MAX_JOINTS {
            return Err(too_many("JointState", "count", n, MAX_JOINTS));
        }
        same_len("JointState", "velocities", velocities.len(), n)?;
        let mut m = Self::default();
        m.header.stamp = stamp;
        m.count = n as u32;
        m.positions[..n].copy_from_slice(positions);
        m.velocities[..n].copy_from_slice(velocities);
        Ok(m)
    }

    /// Number of used joints, clamped to the capacity.
    pub fn len(&self) -> usize {
        (self.count as usize).min(MAX_JOINTS)
    }

    /// Whether no joint is used.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Used positions.
    pub fn positions(&self) -> &[f64] {
        &self.positions[..self.len()]
    }

    /// Used velocities.
    pub fn velocities(&self) -> &[f64] {
        &self.velocities[..self.len()]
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
#[type_name("msp.JointCommand.v1")]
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

impl JointCommand {
    /// A command from slices of equal length, at most [`MAX_JOINTS`] long.
    pub fn from_slices(
        stamp: f64,
        positions: &[f64],
        velocities: &[f64],
        accelerations: &[f64],
    ) -> Result<Self, MessageError> {
        let n = positions.len();
        if n > MAX_JOINTS {
            return Err(too_many("JointCommand", "count", n, MAX_JOINTS));
        }
        same_len("JointCommand", "velocities", velocities.len(), n)?;
        same_len("JointCommand", "accelerations", accelerations.len(), n)?;
        let mut m = Self::default();
        m.header.stamp = stamp;
        m.count = n as u32;
        m.positions[..n].copy_from_slice(positions);
        m.velocities[..n].copy_from_slice(velocities);
        m.accelerations[..n].copy_from_slice(accelerations);
        Ok(m)
    }

    /// Number of used joints, clamped to the capacity.
    pub fn len(&self) -> usize {
        (self.count as usize).min(MAX_JOINTS)
    }

    /// Whether no joint is used.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Used position setpoints.
    pub fn positions(&self) -> &[f64] {
        &self.positions[..self.len()]
    }

    /// Used velocity feed-forward.
    pub fn velocities(&self) -> &[f64] {
        &self.velocities[..self.len()]
    }

    /// Used acceleration feed-forward.
    pub fn accelerations(&self) -> &[f64] {
        &self.accelerations[..self.len()]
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
#[type_name("msp.GripperSetpoint.v1")]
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
#[type_name("msp.GripperCommand.v1")]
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

impl GripperCommand {
    /// A command for `setpoints.len()` grippers (at most [`MAX_GRIPPERS`]).
    pub fn from_slice(stamp: f64, setpoints: &[GripperSetpoint]) -> Result<Self, MessageError> {
        let n = setpoints.len();
        if n > MAX_GRIPPERS {
            return Err(too_many("GripperCommand", "count", n, MAX_GRIPPERS));
        }
        let mut m = Self::default();
        m.header.stamp = stamp;
        m.count = n as u32;
        m.grippers[..n].copy_from_slice(setpoints);
        Ok(m)
    }

    /// Used setpoints.
    pub fn grippers(&self) -> &[GripperSetpoint] {
        &self.grippers[..(self.count as usize).min(MAX_GRIPPERS)]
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
#[type_name("msp.GripperReading.v1")]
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
#[type_name("msp.GripperState.v1")]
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

impl GripperState {
    /// A state for `readings.len()` grippers (at most [`MAX_GRIPPERS`]).
    pub fn from_slice(stamp: f64, readings: &[GripperReading]) -> Result<Self, MessageError> {
        let n = readings.len();
        if n > MAX_GRIPPERS {
            return Err(too_many("GripperState", "count", n, MAX_GRIPPERS));
        }
        let mut m = Self::default();
        m.header.stamp = stamp;
        m.count = n as u32;
        m.grippers[..n].copy_from_slice(readings);
        Ok(m)
    }

    /// Used readings.
    pub fn grippers(&self) -> &[GripperReading] {
        &self.grippers[..(self.count as usize).min(MAX_GRIPPERS)]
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
