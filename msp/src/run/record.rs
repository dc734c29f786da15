//! The launcher's part of a run recording (`msp run --render DIR`): it starts the processes
//! with `--record DIR/sim.jsonl` and `--record DIR/executor.jsonl` and writes
//! `DIR/launcher.jsonl` itself: a [`LauncherLine::Header`] with its start time, then every
//! [`ipc_types::ChairEstimate`] its [`super::monitor::Monitor`] receives (the estimator's
//! output as any subscriber sees it). Every `t` is `CLOCK_MONOTONIC` seconds
//! ([`ipc_types::monotonic_s`]), the clock of the other two files; the estimate's is the time
//! it was received (the launcher polls every 10 ms).

use std::path::Path;

use executor::record::JsonLines;
use ipc_types::ChairEstimate;
use serde::{Deserialize, Serialize};

/// The recording files in DIR, by process.
pub const SIM_FILE: &str = "sim.jsonl";
/// The executor's recording.
pub const EXECUTOR_FILE: &str = "executor.jsonl";
/// The launcher's recording.
pub const LAUNCHER_FILE: &str = "launcher.jsonl";

/// One line of the launcher's recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LauncherLine {
    /// The first line.
    Header {
        /// `launcher`.
        process: String,
        /// When the launcher started (s): time zero of the plots and of the report's times.
        t0: f64,
    },
    /// A chair estimate received.
    Estimate {
        /// When it was received (s).
        t: f64,
        /// Estimated chair angle (rad).
        angle: f64,
        /// Its standard deviation (rad).
        angle_std: f64,
        /// Confidence in `[0, 1]`.
        confidence: f64,
        /// Flagged stale by the estimator.
        stale: bool,
    },
}

/// Writes `launcher.jsonl`; the first write error is kept and reported by [`Self::finish`].
#[derive(Debug)]
pub struct LauncherRecorder {
    out: JsonLines,
}

impl LauncherRecorder {
    /// Creates `path` with its header; `t0` is the launcher's start on `CLOCK_MONOTONIC`.
    pub fn create(path: &Path, t0: f64) -> std::io::Result<LauncherRecorder> {
        let mut out = JsonLines::create(path)?;
        out.write(&LauncherLine::Header {
            process: "launcher".into(),
            t0,
        });
        Ok(LauncherRecorder { out })
    }

    /// Records an estimate received now.
    pub fn estimate(&mut self, e: &ChairEstimate) {
        self.out.write(&LauncherLine::Estimate {
            t: ipc_types::monotonic_s(),
            angle: e.angle,
            angle_std: e.angle_std,
            confidence: e.confidence,
            stale: e.is_stale(),
        });
    }

    /// Flushes; the first write error, naming the file.
    pub fn finish(&mut self) -> Result<(), String> {
        self.out.finish()
    }
}
