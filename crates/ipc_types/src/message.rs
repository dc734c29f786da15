//! The header every message starts with, and the [`Message`] trait shared by all of them.

use core::fmt::Debug;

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
pub const SCHEMA_VERSION: u32 = 1;

/// The first field of every message.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("msp.Header.v1")]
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
    /// Implemented only for this crate's message types, whose fields are all integers, floats
    /// and arrays or structs of them: every bit pattern (in particular all zeros) is a valid
    /// value, so a corrupted shared-memory sample can be read without undefined behaviour and
    /// a message can be zero-initialised in place.
    ///
    /// # Safety
    /// Only for `repr(C)` types made of integers, floats and arrays/structs thereof.
    pub unsafe trait AnyBitPattern {}
}
pub(crate) use sealed::AnyBitPattern;

/// What all message types have in common. Sealed: implemented by this crate's types only.
pub trait Message: ZeroCopySend + Debug + Sized + 'static + sealed::AnyBitPattern {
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
    /// going through the stack (a [`crate::Plan`] is about 1 MiB).
    fn new_boxed() -> Box<Self> {
        let layout = std::alloc::Layout::new::<Self>();
        // SAFETY: message types are never zero-sized; the allocation is zeroed, which is a
        // valid `Self` (AnyBitPattern), and has `Self`'s layout, so `Box` may own it.
        let mut b = unsafe {
            let ptr = std::alloc::alloc_zeroed(layout).cast::<Self>();
            if ptr.is_null() {
                std::alloc::handle_alloc_error(layout);
            }
            Box::from_raw(ptr)
        };
        b.header_mut().schema_version = SCHEMA_VERSION;
        b
    }

    /// Resets `self` in place to the empty message (all zeros, current schema version).
    fn reset(&mut self) {
        // SAFETY: AnyBitPattern guarantees all zeros is a valid value.
        unsafe { core::ptr::write_bytes(self as *mut Self, 0, 1) };
        self.header_mut().schema_version = SCHEMA_VERSION;
    }

    /// Copies `self` into a new heap allocation without a stack temporary.
    fn boxed_copy(&self) -> Box<Self> {
        let mut b = Box::<Self>::new_uninit();
        // SAFETY: the destination is a fresh allocation of one `Self`, the source a valid
        // `Self`; every bit pattern is valid (AnyBitPattern), so a byte copy is a valid value.
        unsafe {
            core::ptr::copy_nonoverlapping(self as *const Self, b.as_mut_ptr(), 1);
            b.assume_init()
        }
    }
}

/// A zeroed value with the current schema version (for the small message types' `Default`).
pub(crate) fn empty<T: Message>() -> T {
    // SAFETY: AnyBitPattern guarantees all zeros is a valid value.
    let mut v: T = unsafe { core::mem::zeroed() };
    v.header_mut().schema_version = SCHEMA_VERSION;
    v
}

/// Implements [`Message`], `AnyBitPattern` and `Default` (small types) for a message type
/// whose inherent `check(&self, ctx)` does the validation.
macro_rules! impl_message {
    ($ty:ident, $topic:expr) => {
        // SAFETY: the type is repr(C) and made of integers, floats and arrays/structs of them.
        unsafe impl $crate::message::AnyBitPattern for $ty {}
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
