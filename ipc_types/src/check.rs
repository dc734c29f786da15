//! Validation helpers shared by the message types. None of them panics.

use crate::capacity::QUATERNION_NORM_TOLERANCE;
use crate::error::{Field, MessageError};

pub(crate) type Res = Result<(), MessageError>;

pub(crate) fn finite(field: Field, v: f64) -> Res {
    if v.is_finite() {
        Ok(())
    } else {
        Err(MessageError::NotFinite { field, value: v })
    }
}

/// Every element finite; the element index goes to the field's next free index slot.
pub(crate) fn finite_all(field: Field, values: &[f64]) -> Res {
    for (i, &v) in values.iter().enumerate() {
        if !v.is_finite() {
            let field = if field.index.is_none() {
                field.at(i)
            } else {
                field.sub(i)
            };
            return Err(MessageError::NotFinite { field, value: v });
        }
    }
    Ok(())
}

/// Finite and within `[min, max]`.
pub(crate) fn range(field: Field, v: f64, min: f64, max: f64) -> Res {
    finite(field, v)?;
    range_inf(field, v, min, max)
}

/// Not NaN and within `[min, max]` (infinities allowed if the bounds allow them).
pub(crate) fn range_inf(field: Field, v: f64, min: f64, max: f64) -> Res {
    if v.is_nan() {
        return Err(MessageError::NotFinite { field, value: v });
    }
    if v < min || v > max {
        return Err(MessageError::OutOfRange {
            field,
            value: v,
            min,
            max,
        });
    }
    Ok(())
}

/// A count within its capacity; returns it as `usize`.
pub(crate) fn count(field: Field, count: u32, capacity: usize) -> Result<usize, MessageError> {
    let c = count as usize;
    if c > capacity {
        return Err(MessageError::CountAboveCapacity {
            field,
            count: u64::from(count),
            capacity: capacity as u64,
        });
    }
    Ok(c)
}

/// A 0/1 flag.
pub(crate) fn flag(field: Field, v: u8) -> Res {
    if v > 1 {
        return Err(MessageError::InvalidCode {
            field,
            code: u64::from(v),
        });
    }
    Ok(())
}

/// An enum code that decodes (`decode` is the enum's `from_code`); returns the decoded value.
pub(crate) fn code<T>(
    field: Field,
    code: u8,
    decode: fn(u8) -> Option<T>,
) -> Result<T, MessageError> {
    decode(code).ok_or(MessageError::InvalidCode {
        field,
        code: u64::from(code),
    })
}

/// A finite unit quaternion (any order of components).
pub(crate) fn unit_quaternion(field: Field, q: &[f64; 4]) -> Res {
    finite_all(field, q)?;
    let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    let deviation = (norm - 1.0).abs();
    if deviation.is_nan() || deviation > QUATERNION_NORM_TOLERANCE {
        return Err(MessageError::NonUnitQuaternion { field, norm });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_display_fills_indices() {
        let f = Field::new("TagDetections", "detections[].position[]")
            .at(3)
            .sub(1);
        assert_eq!(f.to_string(), "TagDetections.detections[3].position[1]");
        let f = Field::new("JointState", "positions[]");
        assert_eq!(f.to_string(), "JointState.positions[]");
        assert_eq!(Field::new("A", "b").to_string(), "A.b");
    }

    #[test]
    fn quaternion_checks() {
        let f = Field::new("X", "q[]");
        assert!(unit_quaternion(f, &[1.0, 0.0, 0.0, 0.0]).is_ok());
        assert!(unit_quaternion(f, &[1.0005, 0.0, 0.0, 0.0]).is_ok());
        assert!(matches!(
            unit_quaternion(f, &[1.01, 0.0, 0.0, 0.0]),
            Err(MessageError::NonUnitQuaternion { .. })
        ));
        assert!(matches!(
            unit_quaternion(f, &[f64::NAN, 0.0, 0.0, 0.0]),
            Err(MessageError::NotFinite { .. })
        ));
        // overflowing norm is rejected, not a panic
        assert!(unit_quaternion(f, &[1e300, 1e300, 0.0, 0.0]).is_err());
    }
}
