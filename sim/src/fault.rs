//! Faults the simulator can inject, as written on the command line (`--fault KIND@WHEN`).
//!
//! They are what the executor must survive: a grasp that closes on nothing, a chair knocked to
//! another angle, an arm that stops following its commands, a robot that goes silent.

use std::fmt;
use std::str::FromStr;

use thiserror::Error;

/// When a timed fault fires, as written after its `@`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultTime {
    /// `SECONDS`: at that simulated time (s since the simulator started).
    At(f64),
    /// `+SECONDS`: that long after the robot's first motion, the first joint command that
    /// differs from the first one the simulator received ([`crate::Sim::first_motion`]). A
    /// fault then lands at the same point of the plan however long the start-up took (the
    /// executor waits for a settled chair estimate before it asks for the first plan).
    AfterMotion(f64),
}

impl FaultTime {
    /// Whether the fault is due at simulated time `now`, the robot having first moved at
    /// `first_motion` (`None`: not yet).
    pub fn due(self, now: f64, first_motion: Option<f64>) -> bool {
        match self {
            FaultTime::At(t) => now >= t,
            FaultTime::AfterMotion(t) => first_motion.is_some_and(|m| now >= m + t),
        }
    }
}

impl fmt::Display for FaultTime {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FaultTime::At(t) => write!(f, "{t}"),
            FaultTime::AfterMotion(t) => write!(f, "+{t}"),
        }
    }
}

/// One injected fault.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// `slip@N`: the N-th gripper closing of the run (counted from 1, over all grippers) closes
    /// on nothing, even when the gripper is at a grasp point.
    Slip {
        /// Which closing (1 = the first).
        closing: usize,
    },
    /// `bump@SECONDS:DEGREES`: at that simulated time (or, `bump@+SECONDS:DEGREES`, that long
    /// after the robot first moved) the chair is knocked by that many degrees (clamped to the
    /// joint's range), and stops short where a robot link is in its way (links already
    /// touching it do not stop it); grasps it pulls away from the hands are lost.
    Bump {
        /// When.
        at: FaultTime,
        /// By how much (rad; positive folds).
        delta: f64,
    },
    /// `block@[+]SECONDS[:ARM]`: from that time on the arm (the first arm when none is named)
    /// stops following its commands and stays where it is.
    Block {
        /// When.
        at: FaultTime,
        /// The arm's name, `None` for the first arm.
        arm: Option<String>,
    },
    /// `stall@[+]SECONDS:MILLISECONDS`: at that simulated time the simulator process stops for
    /// that long, as a robot driver that the operating system deschedules: no joint state,
    /// gripper state or camera frame, and no simulated time, then it goes on from the wall
    /// clock (the cycles missed are not made up).
    Stall {
        /// When.
        at: FaultTime,
        /// For how long (ms).
        duration_ms: f64,
    },
}

/// Why a `--fault` argument was refused.
#[derive(Debug, Error, PartialEq)]
#[error(
    "--fault `{text}`: {reason} (expected slip@N, bump@[+]SECONDS:DEGREES, block@[+]SECONDS[:ARM] or stall@[+]SECONDS:MILLISECONDS; +SECONDS counts from the robot's first motion)"
)]
pub struct FaultParseError {
    /// The argument as given.
    pub text: String,
    /// What is wrong with it.
    pub reason: String,
}

/// Longest simulated time a fault may be scheduled at (s): a day, far beyond any run.
const MAX_FAULT_TIME: f64 = 86_400.0;
/// Longest stall (ms): ten seconds, far beyond any timeout of the executor's.
const MAX_STALL_MS: f64 = 10_000.0;

impl FromStr for Fault {
    type Err = FaultParseError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let err = |reason: &str| FaultParseError {
            text: text.to_string(),
            reason: reason.to_string(),
        };
        let (kind, when) = text.split_once('@').ok_or_else(|| err("missing `@`"))?;
        let time = |s: &str| -> Result<FaultTime, FaultParseError> {
            let (after_motion, s) = match s.strip_prefix('+') {
                Some(rest) => (true, rest),
                None => (false, s),
            };
            let t: f64 = s.parse().map_err(|_| err("the time is not a number"))?;
            if !(0.0..=MAX_FAULT_TIME).contains(&t) {
                return Err(err("the time must be within [0, 86400] s"));
            }
            Ok(if after_motion {
                FaultTime::AfterMotion(t)
            } else {
                FaultTime::At(t)
            })
        };
        match kind {
            "slip" => {
                let closing: usize = when
                    .parse()
                    .map_err(|_| err("the closing number is not a whole number"))?;
                if closing == 0 {
                    return Err(err("closings are counted from 1"));
                }
                Ok(Fault::Slip { closing })
            }
            "bump" => {
                let (t, deg) = when
                    .split_once(':')
                    .ok_or_else(|| err("missing `:DEGREES`"))?;
                let deg: f64 = deg.parse().map_err(|_| err("the angle is not a number"))?;
                if !(-360.0..=360.0).contains(&deg) {
                    return Err(err("the angle must be within [-360, 360] degrees"));
                }
                Ok(Fault::Bump {
                    at: time(t)?,
                    delta: deg.to_radians(),
                })
            }
            "block" => {
                let (t, arm) = match when.split_once(':') {
                    Some((t, arm)) if !arm.is_empty() => (t, Some(arm.to_string())),
                    Some(_) => return Err(err("the arm name after `:` is empty")),
                    None => (when, None),
                };
                Ok(Fault::Block { at: time(t)?, arm })
            }
            "stall" => {
                let (t, ms) = when
                    .split_once(':')
                    .ok_or_else(|| err("missing `:MILLISECONDS`"))?;
                let ms: f64 = ms
                    .parse()
                    .map_err(|_| err("the duration is not a number"))?;
                if !(ms > 0.0 && ms <= MAX_STALL_MS) {
                    return Err(err("the duration must be within (0, 10000] ms"));
                }
                Ok(Fault::Stall {
                    at: time(t)?,
                    duration_ms: ms,
                })
            }
            _ => Err(err("unknown fault kind")),
        }
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fault::Slip { closing } => write!(f, "slip@{closing}"),
            Fault::Bump { at, delta } => write!(f, "bump@{at}:{}", delta.to_degrees()),
            Fault::Block { at, arm: None } => write!(f, "block@{at}"),
            Fault::Block { at, arm: Some(a) } => write!(f, "block@{at}:{a}"),
            Fault::Stall { at, duration_ms } => write!(f, "stall@{at}:{duration_ms}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_each_kind_and_prints_it_back() {
        for text in [
            "slip@2",
            "bump@3.5:20",
            "block@4",
            "block@1.5:right",
            "stall@2.5:30",
            "bump@+0.5:20",
            "block@+1.5:left",
            "stall@+2:30",
        ] {
            let f: Fault = text.parse().unwrap();
            assert_eq!(f.to_string(), text);
        }
        assert_eq!(
            "bump@1:-10".parse::<Fault>().unwrap(),
            Fault::Bump {
                at: FaultTime::At(1.0),
                delta: -10f64.to_radians()
            }
        );
        assert_eq!(
            "stall@+2.5:30".parse::<Fault>().unwrap(),
            Fault::Stall {
                at: FaultTime::AfterMotion(2.5),
                duration_ms: 30.0
            }
        );
    }

    /// An absolute time is due from that time on; a time after the first motion only once
    /// the robot has moved, and then counted from that motion.
    #[test]
    fn a_time_after_the_first_motion_waits_for_it() {
        assert!(!FaultTime::At(1.0).due(0.99, None));
        assert!(FaultTime::At(1.0).due(1.0, None));
        let after = FaultTime::AfterMotion(0.5);
        assert!(!after.due(100.0, None), "no motion yet");
        assert!(!after.due(1.49, Some(1.0)));
        assert!(after.due(1.5, Some(1.0)));
    }

    #[test]
    fn bad_faults_say_what_is_wrong() {
        for (text, says) in [
            ("slip", "missing `@`"),
            ("slip@0", "from 1"),
            ("slip@x", "whole number"),
            ("bump@1", "DEGREES"),
            ("bump@1:1e300", "[-360, 360]"),
            ("bump@NaN:3", "[0, 86400]"),
            ("block@-1", "[0, 86400]"),
            ("block@+-1", "[0, 86400]"),
            ("bump@+:3", "not a number"),
            ("block@1:", "empty"),
            ("stall@1", "MILLISECONDS"),
            ("stall@1:0", "(0, 10000]"),
            ("stall@1:NaN", "(0, 10000]"),
            ("stall@1:20000", "(0, 10000]"),
            ("melt@1", "unknown"),
        ] {
            let e = text.parse::<Fault>().unwrap_err().to_string();
            assert!(e.contains(says), "{text}: {e}");
        }
    }
}
