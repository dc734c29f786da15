//! # ipc_types — the messages the msp processes exchange
//!
//! The system runs as separate OS processes that exchange zero-copy messages over
//! [iceoryx2](https://docs.rs/iceoryx2) shared memory (no broker). This crate is the contract
//! between them: message types, their capacities, service names and small transport helpers.
//!
//! ```text
//!             TagDetections (camera rate)            ChairEstimate
//!    sim  ─────────────────────────────▶ estimator ───────────────▶ executor, planner
//!    sim  ◀──── JointCommand, GripperCommand (fixed rate, e.g. 1 kHz) ──── executor
//!    sim  ───── JointState, GripperState (fixed rate) ─────────────────▶ executor
//!    executor ── PlanRequest (robot state + fresh chair estimate + goal) ──▶ planner
//!    planner  ── Plan (steps, each with its path) ─────────────────────────▶ executor
//!    executor ── ExecutorStatus (step, progress, divergence, timing) ──▶ launcher / UI
//! ```
//!
//! `sim` stands in for the robot drivers and the camera; a real robot's drivers would speak
//! the same messages. `docs/IPC.md` has the table of messages with rates and sizes.
//!
//! ## Rules the types follow
//!
//! - `#[repr(C)]`, fixed capacity (no heap pointers), deriving iceoryx2's [`ZeroCopySend`]
//!   with a type name ending in `.v{SCHEMA_VERSION}` (iceoryx2 then refuses to connect peers
//!   built against another schema).
//! - Only integers, floats and arrays/structs of them (flags and enums are `u8` codes, never
//!   `bool` or Rust enums), with explicit `reserved` fields instead of padding, so *any* bit
//!   pattern is a valid value: a corrupted sample can be read and rejected without undefined
//!   behaviour. This is checked at compile time: every message and every struct inside one
//!   derives [`bytemuck::Zeroable`] and [`bytemuck::Pod`] (the derive rejects padding and
//!   fields that are not `Pod`), and [`Message`] requires `Pod`. Zeroing and copying messages
//!   in place therefore needs no `unsafe` (the one left is iceoryx2's `assume_init` in
//!   [`loan_empty`]).
//! - Every message starts with a [`Header`]: `schema_version` ([`SCHEMA_VERSION`]),
//!   `sequence` (per publisher) and `stamp` (seconds).
//! - Every message has `validate()` (see [`Message::validate`]): schema version, NaN/inf,
//!   counts above capacity, out-of-range indices, non-unit quaternions, invalid codes. It
//!   never panics; a receiver drops an invalid message and logs the [`MessageError`].
//! - All capacities are in [`capacity`] (project rule: message capacities come from here).
//! - Constructors (`from_slice`, `push`, `Plan::push_step`) reject what does not fit, and
//!   accessors return slices of the used length only.
//!
//! ## Example
//!
//! ```
//! use ipc_types::{JointState, MessageError};
//!
//! let js = JointState::from_slice(0.5, &[0.1, 0.2], &[0.0, 0.0])?;
//! assert_eq!(js.positions(), &[0.1, 0.2]);
//! js.validate()?;
//!
//! let mut bad = js;
//! bad.positions[1] = f64::NAN;
//! let err = bad.validate().unwrap_err();
//! assert_eq!(err.field().to_string(), "JointState.positions[1]");
//! # Ok::<(), MessageError>(())
//! ```
//!
//! ## Services
//!
//! Each message type travels on one publish-subscribe service ([`ServiceNames`], settings
//! [`Topic::qos`]) with an event service beside it ([`ServiceNames::event`],
//! [`Topic::event_qos`]): a publisher made with [`MessagePublisher::with_notifier`] signals it
//! after each send, so that the planner and the estimator can sleep on an iceoryx2 `WaitSet`
//! ([`topic_listener`], see [`transport`]). [`layout`] describes every type's bytes and every
//! service's settings for clients in other languages (`docs/IPC.md` carries its tables).
//!
//! See `examples/echo.rs` for a publisher and a subscriber over iceoryx2, and
//! `examples/python/joint_state.py` at the repository root for a Python client.

#![warn(missing_docs)]
// The one `unsafe` left is in `transport::loan_empty` (allowed there, with its SAFETY note).
#![deny(unsafe_code)]

pub mod capacity;
mod check;
pub mod clock;
mod codes;
pub mod error;
pub mod layout;
mod message;
pub mod names;
mod plan;
pub mod process;
mod robot;
mod sensing;
mod status;
pub mod transport;

pub use clock::{monotonic_ns, monotonic_s};
pub use error::{Field, MessageError};
pub use iceoryx2::prelude::ZeroCopySend;
pub use message::{Header, Message, SCHEMA_VERSION};
pub use names::{EventQos, NameError, Qos, ServiceNames, Topic, SAMPLE_SENT_EVENT_ID};
pub use plan::{Plan, PlanRequest, PlanStatus, PlanStep, StepKind, NO_ARM, NO_GRASP};
pub use robot::{
    GripperCommand, GripperReading, GripperSetpoint, GripperState, JointCommand, JointState,
};
pub use sensing::{ChairEstimate, TagDetection, TagDetections};
pub use status::{CycleStats, DivergenceKind, ExecutorState, ExecutorStatus};
pub use transport::{
    cleanup_dead_nodes, drain_notifications, loan_empty, open_event_service, open_service,
    process_node, topic_listener, CleanupReport, MessagePublisher, MessageSubscriber,
    TransportError,
};
