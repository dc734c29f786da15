//! The `u8` code enums ([`crate::StepKind`], [`crate::PlanStatus`], [`crate::ExecutorState`],
//! [`crate::DivergenceKind`]): messages carry them as plain `u8` fields (any bit pattern must be
//! a valid message), and these enums decode them. One macro defines each enum with its `ALL`
//! table and its `from_code` / `code` conversions, so the four cannot drift apart.

/// Defines a `#[repr(u8)]` enum whose variants have explicit codes, with:
///
/// - `ALL`: every variant, in declaration order (declare them in code order);
/// - `from_code(u8) -> Option<Self>`: the variant with that code, `None` for any other byte
///   (a `match` on the declared codes, so it does not depend on the codes being `0..n`);
/// - `code(self) -> u8`: the code written into a message.
///
/// `$what` is the plural noun the generated docs use ("kinds", "statuses", ...).
macro_rules! code_enum {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident ($what:literal) {
            $( $(#[$vmeta:meta])* $variant:ident = $code:literal ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[repr(u8)]
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        $vis enum $name {
            $( $(#[$vmeta])* $variant = $code ),+
        }

        impl $name {
            #[doc = concat!("All ", $what, ", by code.")]
            pub const ALL: [$name; [$($code),+].len()] = [$($name::$variant),+];

            #[doc = concat!("The ", stringify!($name), " with this code, if any.")]
            pub fn from_code(code: u8) -> Option<Self> {
                match code {
                    $( $code => Some($name::$variant), )+
                    _ => None,
                }
            }

            #[doc = concat!("The code of this ", stringify!($name), " in a message.")]
            pub const fn code(self) -> u8 {
                self as u8
            }
        }
    };
}
pub(crate) use code_enum;

#[cfg(test)]
mod tests {
    use crate::{DivergenceKind, ExecutorState, PlanStatus, StepKind};

    /// `ALL` is in code order, `from_code` inverts `code`, and every other byte decodes to
    /// `None`: checked over all 256 bytes for each enum.
    fn check<T: Copy + PartialEq + core::fmt::Debug>(
        all: &[T],
        from_code: fn(u8) -> Option<T>,
        code: fn(T) -> u8,
    ) {
        for (i, &v) in all.iter().enumerate() {
            assert_eq!(usize::from(code(v)), i, "{v:?} is not at its code in ALL");
        }
        for byte in 0..=u8::MAX {
            match from_code(byte) {
                Some(v) => assert_eq!(code(v), byte),
                None => assert!(usize::from(byte) >= all.len()),
            }
        }
    }

    #[test]
    fn codes_round_trip() {
        check(&StepKind::ALL, StepKind::from_code, StepKind::code);
        check(&PlanStatus::ALL, PlanStatus::from_code, PlanStatus::code);
        check(
            &ExecutorState::ALL,
            ExecutorState::from_code,
            ExecutorState::code,
        );
        check(
            &DivergenceKind::ALL,
            DivergenceKind::from_code,
            DivergenceKind::code,
        );
        assert_eq!(StepKind::ALL.len(), 4);
        assert_eq!(PlanStatus::ALL.len(), 5);
        assert_eq!(ExecutorState::ALL.len(), 6);
        assert_eq!(DivergenceKind::ALL.len(), 7);
        assert_eq!(PlanStatus::from_code(4), Some(PlanStatus::TooLarge));
        assert_eq!(
            DivergenceKind::from_code(6),
            Some(DivergenceKind::StaleJointState)
        );
        assert_eq!(DivergenceKind::from_code(7), None);
    }
}
