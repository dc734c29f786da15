//! The header every message starts with, and the [`Message`] trait shared by all of them.

use core::fmt::Debug;

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::check;
use crate::error::{Field, MessageError};
use crate::names::Topic;

/// Version of the message layouts in this crate. Bump it on any change of a message's fields,
/// of a capacity in [`crate::capacity`], or of the meaning of a code.
///
/// It is checked twice: iceoryx2 refuses to open a service whose type name differs (the type
/// names end in `.v{SCHEMA_VERSION}`), and [`Message::validate`] rejects a message whose
/// `header.schema_version` differs.
pub const SCHEMA_VERSION: u32 = 2;

/// The first field of every message.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Zeroable, Pod, ZeroCopySend)]
#[type_name("msp.Header.v2")]
pub struct Header {
    /// Must equal [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Zero; keeps the layout free of implicit padding.
    pub reserved: u32,
    /// Per-publisher counter, incremented by one per message sent (see
    /// [`crate::transport::MessagePublisher`]); gaps tell the receiver it lost messages.
    pub sequence: u64,
    /// Time the content refers to, seconds on the system clock (the simulator's clock or
    /// `CLOCK_MONOTONIC`); finite and not negative.
    pub stamp: f64,
}

impl Header {
    /// A header with the current schema version, sequence 0 and the given stamp.
    pub const fn new(stamp: f64) -> Self {
        Self {
            schema_version: SCHEMA_VERSION,
            reserved: 0,
            sequence: 0,
            stamp,
        }
    }

    pub(crate) fn check(&self, message: &'static str) -> Result<(), MessageError> {
        if self.schema_version != SCHEMA_VERSION {
            return Err(MessageError::SchemaVersion {
                message,
                found: self.schema_version,
                expected: SCHEMA_VERSION,
            });
        }
        check::range(
            Field::new(message, "header.stamp"),
            self.stamp,
            0.0,
            f64::MAX,
        )
    }
}

mod sealed {
    /// Keeps [`super::Message`] implemented by this crate's types only. It is an ordinary
    /// (safe) trait: soundness does not depend on it (see [`super::Message`]).
    pub trait Sealed {}
}
pub(crate) use sealed::Sealed;

/// What all message types have in common. Sealed: implemented by this crate's types only,
/// so that every `T: Message` is one of the schema's types with its own [`Topic`].
///
/// The sealing is not what makes the zero-copy handling sound: the [`bytemuck::Pod`] bound
/// is. It is derived (`#[derive(Zeroable, Pod)]`) on every message and every struct inside
/// one, and the derive checks at compile time that the type is `repr(C)`, has no padding and
/// that all its fields are `Pod` (integers, floats and arrays/structs of them). So every bit
/// pattern, all zeros in particular, is a valid value (a corrupted shared-memory sample can
/// be read and rejected without undefined behaviour, a message can be zeroed in place), and
/// every byte is initialised (a message can be copied as bytes).
///
/// `Pod` implies `Copy`, but never copy a [`crate::Plan`] by value (about 1 MiB): use
/// [`Message::boxed_copy`] or build it in place.
pub trait Message:
    ZeroCopySend + Debug + Sized + 'static + Pod + Zeroable + sealed::Sealed
{
    /// The type's name, used in error messages.
    const NAME: &'static str;
    /// The service this type travels on.
    const TOPIC: Topic;

    /// The header.
    fn header(&self) -> &Header;
    /// The header, mutable.
    fn header_mut(&mut self) -> &mut Header;
    /// Checks a received (or about to be sent) message: schema version, finite numbers, counts
    /// within capacity, indices within range, unit quaternions, valid codes. Never panics.
    fn validate(&self) -> Result<(), MessageError>;

    /// An empty message on the heap (all counts zero, current schema version), built without
    /// going through the stack (a [`crate::Plan`] is about 1 MiB): a zeroed heap allocation
    /// ([`bytemuck::zeroed_box`]).
    fn new_boxed() -> Box<Self> {
        let mut b = bytemuck::zeroed_box::<Self>();
        b.header_mut().schema_version = SCHEMA_VERSION;
        b
    }

    /// Resets `self` in place to the empty message (all zeros, current schema version).
    fn reset(&mut self) {
        bytemuck::write_zeroes(self);
        self.header_mut().schema_version = SCHEMA_VERSION;
    }

    /// Copies `self` into a new heap allocation without a stack temporary (byte copy into a
    /// zeroed allocation).
    fn boxed_copy(&self) -> Box<Self> {
        let mut b = bytemuck::zeroed_box::<Self>();
        bytemuck::bytes_of_mut(&mut *b).copy_from_slice(bytemuck::bytes_of(self));
        b
    }
}

/// A zeroed value with the current schema version (for the small message types' `Default`).
pub(crate) fn empty<T: Message>() -> T {
    let mut v = T::zeroed();
    v.header_mut().schema_version = SCHEMA_VERSION;
    v
}

/// Implements [`Message`] (and its seal) for a message type whose inherent `check(&self, ctx)`
/// does the validation. The type must derive `Zeroable` and `Pod`.
macro_rules! impl_message {
    ($ty:ident, $topic:expr) => {
        impl $crate::message::Sealed for $ty {}
        impl $crate::message::Message for $ty {
            const NAME: &'static str = stringify!($ty);
            const TOPIC: $crate::names::Topic = $topic;
            fn header(&self) -> &$crate::message::Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut $crate::message::Header {
                &mut self.header
            }
            fn validate(&self) -> Result<(), $crate::error::MessageError> {
                self.check(stringify!($ty))
            }
        }
        impl $ty {
            /// Checks the message (see [`Message::validate`](crate::Message::validate)).
            pub fn validate(&self) -> Result<(), $crate::error::MessageError> {
                self.check(stringify!($ty))
            }
        }
    };
}
pub(crate) use impl_message;

macro_rules! impl_default {
    ($ty:ident) => {
        impl Default for $ty {
            /// The empty message: counts zero, stamp zero, current schema version.
            fn default() -> Self {
                $crate::message::empty()
            }
        }
    };
}
pub(crate) use impl_default;

/// Implements the accessors of a message's counted array fields: each `$field()` returns the
/// used part of the array field of the same name, its first `$count` entries, clamped to the
/// capacity `$cap` so that it stays in bounds on an unvalidated message. With
/// `len = "<noun>"` it also implements `len()` (the clamped count) and `is_empty()`.
macro_rules! used_slices {
    (
        $ty:ident, $count:ident <= $cap:ident $(, len = $what:literal)?;
        $( $(#[doc = $doc:literal])+ $field:ident: $elem:ty; )+
    ) => {
        impl $ty {
            $(
                #[doc = concat!(
                    "Number of used ", $what, " (`", stringify!($count), "`), clamped to [`",
                    stringify!($cap), "`]."
                )]
                pub fn len(&self) -> usize {
                    (self.$count as usize).min($cap)
                }

                #[doc = concat!("Whether no ", $what, " is used.")]
                pub fn is_empty(&self) -> bool {
                    (self.$count as usize).min($cap) == 0
                }
            )?
            $(
                $(#[doc = $doc])+
                #[doc = ""]
                #[doc = concat!(
                    "The first `", stringify!($count), "` entries of `", stringify!($field),
                    "`, at most [`", stringify!($cap), "`] (in bounds even on an unvalidated \
                     message)."
                )]
                pub fn $field(&self) -> &[$elem] {
                    &self.$field[..(self.$count as usize).min($cap)]
                }
            )+
        }
    };
}
pub(crate) use used_slices;
