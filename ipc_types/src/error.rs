//! Errors found when validating or building a message.

use core::fmt;

/// Which field of which message an error is about, without allocating.
///
/// `path` may contain up to two `[]` placeholders that [`fmt::Display`] fills with `index` and
/// `sub_index`: `Field { message: "TagDetections", path: "detections[].position[]", index:
/// Some(3), sub_index: Some(1) }` prints `TagDetections.detections[3].position[1]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// The message (or `Outer.inner` for a message embedded in another).
    pub message: &'static str,
    /// Field path inside the message, with `[]` for array indices.
    pub path: &'static str,
    /// First array index, if the path has one.
    pub index: Option<usize>,
    /// Second array index, if the path has two.
    pub sub_index: Option<usize>,
}

impl Field {
    /// A field without indices.
    pub const fn new(message: &'static str, path: &'static str) -> Self {
        Self {
            message,
            path,
            index: None,
            sub_index: None,
        }
    }

    /// The same field at array index `i` (first `[]`).
    pub const fn at(mut self, i: usize) -> Self {
        self.index = Some(i);
        self
    }

    /// The same field at second array index `j` (second `[]`).
    pub const fn sub(mut self, j: usize) -> Self {
        self.sub_index = Some(j);
        self
    }
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.", self.message)?;
        let mut indices = [self.index, self.sub_index].into_iter();
        let mut parts = self.path.split("[]").peekable();
        while let Some(part) = parts.next() {
            f.write_str(part)?;
            if parts.peek().is_some() {
                match indices.next().flatten() {
                    Some(i) => write!(f, "[{i}]")?,
                    None => f.write_str("[]")?,
                }
            }
        }
        Ok(())
    }
}

/// Why a message (received or being built) is not acceptable.
///
/// Every variant names the field and the offending value. Validation never panics, whatever
/// bytes the message holds.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum MessageError {
    /// The sender was built against another layout of the messages.
    #[error("{message}.header.schema_version: {found}, expected {expected}")]
    SchemaVersion {
        /// The message.
        message: &'static str,
        /// Version found in the message.
        found: u32,
        /// This crate's [`crate::SCHEMA_VERSION`].
        expected: u32,
    },
    /// NaN or infinity where a finite number is required.
    #[error("{field}: not finite ({value})")]
    NotFinite {
        /// The field.
        field: Field,
        /// The value found.
        value: f64,
    },
    /// A number outside its allowed interval.
    #[error("{field}: {value} outside [{min}, {max}]")]
    OutOfRange {
        /// The field.
        field: Field,
        /// The value found.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// A count larger than the array it counts.
    #[error("{field}: count {count} exceeds capacity {capacity}")]
    CountAboveCapacity {
        /// The count field.
        field: Field,
        /// The count found (or asked for, when building).
        count: u64,
        /// The capacity (from [`crate::capacity`]).
        capacity: u64,
    },
    /// An index (or the end of an index range) outside what it indexes.
    #[error("{field}: index {index} out of range (must be below {limit})")]
    IndexOutOfRange {
        /// The field.
        field: Field,
        /// The index found (for a range: its end).
        index: u64,
        /// The exclusive upper limit.
        limit: u64,
    },
    /// A quaternion whose norm is not 1 within [`crate::capacity::QUATERNION_NORM_TOLERANCE`].
    #[error(
        "{field}: quaternion norm {norm}, expected 1 +- {}",
        crate::capacity::QUATERNION_NORM_TOLERANCE
    )]
    NonUnitQuaternion {
        /// The field.
        field: Field,
        /// The norm found.
        norm: f64,
    },
    /// An enum or flag code that names nothing.
    #[error("{field}: invalid code {code}")]
    InvalidCode {
        /// The field.
        field: Field,
        /// The code found.
        code: u64,
    },
    /// A value that appears twice where values must be unique.
    #[error("{field}: duplicate value {value}")]
    Duplicate {
        /// The field.
        field: Field,
        /// The repeated value.
        value: u64,
    },
    /// Builders: slices that must have the same length do not.
    #[error("{field}: length {found}, expected {expected}")]
    LengthMismatch {
        /// The field.
        field: Field,
        /// Length given.
        found: u64,
        /// Length required.
        expected: u64,
    },
    /// A value that contradicts another field (the reason says which rule).
    #[error("{field}: value {value} is inconsistent: {reason}")]
    Inconsistent {
        /// The field.
        field: Field,
        /// The value found.
        value: u64,
        /// The rule it breaks.
        reason: &'static str,
    },
}

impl MessageError {
    /// The field the error is about (the message name for a schema mismatch).
    pub fn field(&self) -> Field {
        match *self {
            MessageError::SchemaVersion { message, .. } => {
                Field::new(message, "header.schema_version")
            }
            MessageError::NotFinite { field, .. }
            | MessageError::OutOfRange { field, .. }
            | MessageError::CountAboveCapacity { field, .. }
            | MessageError::IndexOutOfRange { field, .. }
            | MessageError::NonUnitQuaternion { field, .. }
            | MessageError::InvalidCode { field, .. }
            | MessageError::Duplicate { field, .. }
            | MessageError::LengthMismatch { field, .. }
            | MessageError::Inconsistent { field, .. } => field,
        }
    }
}
