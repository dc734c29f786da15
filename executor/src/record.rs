//! `executor --record FILE`: what the loop did, as JSON lines, for `msp run --render` to plot.
//!
//! Where it sits: beside the telemetry path ([`crate::telemetry`]). The loop itself does no
//! I/O and allocates nothing: per cycle it only fills a fixed-bin [`LatenessHistogram`] and,
//! when the loop's deadline grid moves (the first cycle, an overrun that skipped deadlines),
//! pushes a [`GridShift`] into a bounded lock-free queue ([`CycleGrid`]). The drain thread
//! hands every telemetry [`Record`] to an [`ExecutorRecorder`], which writes transitions, step
//! ends and every [`RECORD_EVERY_S`]-th second's cycle record, each stamped with its cycle's
//! deadline on `CLOCK_MONOTONIC` (from the cycle number and the grid shifts: exact, no
//! drift), the clock the `sim` recording and the launcher use too. The histogram is written
//! once, after the loop has ended.
//!
//! The format (`docs/ARCHITECTURE.md`, "Run recordings") is [`ExecutorLine`] serialised with
//! `serde_json`, one object per line, tagged by `kind`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crossbeam::queue::ArrayQueue;
use serde::{Deserialize, Serialize};

use crate::machine::State;
use crate::telemetry::Record;
use crate::timing::Wake;

/// Time between two recorded cycle records (s): every 10th cycle at 1 kHz.
pub const RECORD_EVERY_S: f64 = 0.01;

/// Upper bin edges of the lateness histogram (µs); one more bin holds everything above the
/// last edge. A 1-2-5 series: the bins stay readable on a log axis from 1 µs to 0.1 s.
pub const LATENESS_EDGES_US: [u64; 16] = [
    1, 2, 5, 10, 20, 50, 100, 200, 500, 1_000, 2_000, 5_000, 10_000, 20_000, 50_000, 100_000,
];

/// Bins of the lateness histogram.
pub const LATENESS_BINS: usize = LATENESS_EDGES_US.len() + 1;

/// Wake-up lateness per cycle, counted into fixed bins ([`LATENESS_EDGES_US`]); filled by the
/// loop without allocating.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LatenessHistogram {
    counts: [u64; LATENESS_BINS],
}

impl LatenessHistogram {
    /// Counts one cycle that woke `lateness_ns` after its deadline. Bin `i` holds lateness
    /// below `LATENESS_EDGES_US[i]` and at or above the edge before it.
    pub fn record(&mut self, lateness_ns: u64) {
        let bin = LATENESS_EDGES_US.partition_point(|&edge| edge * 1_000 <= lateness_ns);
        self.counts[bin] += 1;
    }

    /// Cycles per bin.
    pub fn counts(&self) -> &[u64; LATENESS_BINS] {
        &self.counts
    }

    /// Cycles counted.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }
}

/// From cycle `from_cycle` on, cycle `c` is released at `origin_ns + c * period`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GridShift {
    /// First cycle the origin holds for.
    pub from_cycle: u64,
    /// `CLOCK_MONOTONIC` ns of the (virtual) deadline of cycle 0.
    pub origin_ns: u64,
}

/// Shifts of the loop's deadline grid that the recorder has not read yet (kept only when
/// the grid moves, so a small queue is plenty: one entry per overrun).
const GRID_SHIFTS: usize = 4096;

/// The loop's side of the cycle-to-time map: call [`CycleGrid::on_wake`] with every
/// [`Wake`]; allocation-free.
#[derive(Debug)]
pub struct CycleGrid {
    period_ns: u64,
    origin_ns: Option<u64>,
    shifts: Arc<ArrayQueue<GridShift>>,
    /// Shifts dropped because the queue was full (their cycles' times are then off by the
    /// skipped deadlines).
    pub dropped: u64,
}

impl CycleGrid {
    /// A grid for a loop of `period`; the recorder reads the shifts from [`Self::shifts`].
    pub fn new(period: Duration) -> CycleGrid {
        CycleGrid {
            period_ns: period.as_nanos().max(1) as u64,
            origin_ns: None,
            shifts: Arc::new(ArrayQueue::new(GRID_SHIFTS)),
            dropped: 0,
        }
    }

    /// The queue the recorder reads.
    pub fn shifts(&self) -> Arc<ArrayQueue<GridShift>> {
        self.shifts.clone()
    }

    /// Notes where `wake`'s cycle sits on the clock (pushes a shift when the grid moved).
    pub fn on_wake(&mut self, wake: &Wake) {
        // deadlines only move forward past the grid, so this never underflows
        let origin = wake
            .deadline_ns
            .saturating_sub(wake.cycle.saturating_mul(self.period_ns));
        if self.origin_ns != Some(origin) {
            self.origin_ns = Some(origin);
            let shift = GridShift {
                from_cycle: wake.cycle,
                origin_ns: origin,
            };
            if self.shifts.push(shift).is_err() {
                self.dropped += 1;
            }
        }
    }
}

/// The snake_case name of a state and its step (for [`State::Executing`]).
pub fn state_name(state: State) -> (&'static str, Option<u32>) {
    match state {
        State::Idle => ("idle", None),
        State::Executing { step } => ("executing", Some(step)),
        State::Stopping => ("stopping", None),
        State::Replanning => ("replanning", None),
        State::Done => ("done", None),
        State::Fault => ("fault", None),
    }
}

/// One line of an `executor` recording. `t` is always `CLOCK_MONOTONIC` seconds: the deadline
/// of the record's cycle (for [`ExecutorLine::Lateness`], when it was written).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ExecutorLine {
    /// The first line.
    Header {
        /// `executor`.
        process: String,
        /// Control period (s).
        period_s: f64,
        /// Cycles between two recorded cycle lines.
        cycle_every: u64,
    },
    /// A cycle record (every `cycle_every`-th cycle).
    Cycle {
        /// Deadline of the cycle (s).
        t: f64,
        /// Cycle number.
        cycle: u64,
        /// State after the cycle ([`state_name`]).
        state: String,
        /// Step, while executing.
        step: Option<u32>,
        /// The chair angle the plan expects (rad).
        chair_angle: f64,
        /// |estimate - expected| (rad).
        chair_error: f64,
        /// Largest joint tracking error (rad or m).
        tracking_error: f64,
    },
    /// A state change.
    Transition {
        /// Deadline of the cycle (s).
        t: f64,
        /// Cycle number.
        cycle: u64,
        /// State before ([`state_name`]).
        from: String,
        /// State after.
        to: String,
        /// Step after, when executing.
        step: Option<u32>,
        /// Why (the executor's `Reason`, e.g. `GraspEmpty`).
        reason: String,
        /// Whether the reason is a divergence (the executor stops and replans).
        divergence: bool,
    },
    /// A finished plan step.
    StepEnd {
        /// Deadline of the cycle that ended it (s).
        t: f64,
        /// Cycle number.
        cycle: u64,
        /// The step.
        step: u32,
        /// Duration as parameterised (s).
        planned_s: f64,
        /// Duration as executed (s).
        executed_s: f64,
    },
    /// The wake-up lateness of every cycle of the run (the last line).
    Lateness {
        /// When it was written (s).
        t: f64,
        /// Upper bin edges (µs); the last bin has no upper edge.
        edges_us: Vec<u64>,
        /// Cycles per bin (`edges_us.len() + 1` bins).
        counts: Vec<u64>,
    },
}

/// A JSON-lines file written by a thread that cannot stop on an error: the first write error
/// is kept (later writes are skipped) and reported by [`JsonLines::finish`].
#[derive(Debug)]
pub struct JsonLines {
    path: PathBuf,
    out: BufWriter<File>,
    error: Option<std::io::Error>,
}

impl JsonLines {
    /// Creates (truncates) `path`.
    pub fn create(path: &Path) -> std::io::Result<JsonLines> {
        Ok(JsonLines {
            path: path.to_path_buf(),
            out: BufWriter::new(File::create(path)?),
            error: None,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends `line` as one JSON object and a newline (buffered).
    pub fn write(&mut self, line: &impl Serialize) {
        if self.error.is_some() {
            return;
        }
        let r = serde_json::to_writer(&mut self.out, line)
            .map_err(std::io::Error::from)
            .and_then(|()| self.out.write_all(b"\n"));
        if let Err(e) = r {
            self.error = Some(e);
        }
    }

    /// Writes out what is buffered.
    pub fn flush(&mut self) {
        if let Err(e) = self.out.flush() {
            self.error.get_or_insert(e);
        }
    }

    /// Flushes; the first error of the whole file, naming it.
    pub fn finish(&mut self) -> Result<(), String> {
        self.flush();
        match &self.error {
            None => Ok(()),
            Some(e) => Err(format!("{}: {e}", self.path.display())),
        }
    }
}

/// Writes an `executor` recording from the drain thread.
#[derive(Debug)]
pub struct ExecutorRecorder {
    out: JsonLines,
    shifts: Arc<ArrayQueue<GridShift>>,
    known: Vec<GridShift>,
    period_ns: u64,
    every: u64,
    last_flush: Instant,
}

/// How often the drain thread flushes the file (a killed executor loses at most this much).
const FLUSH_EVERY: Duration = Duration::from_millis(200);

impl ExecutorRecorder {
    /// Creates `path` (truncating it) and writes the header; `grid` is the loop's.
    pub fn create(
        path: &Path,
        period: Duration,
        grid: &CycleGrid,
    ) -> std::io::Result<ExecutorRecorder> {
        let every = (RECORD_EVERY_S / period.as_secs_f64()).round().max(1.0) as u64;
        let mut r = ExecutorRecorder {
            out: JsonLines::create(path)?,
            shifts: grid.shifts(),
            known: Vec::new(),
            period_ns: grid.period_ns,
            every,
            last_flush: Instant::now(),
        };
        r.out.write(&ExecutorLine::Header {
            process: "executor".into(),
            period_s: period.as_secs_f64(),
            cycle_every: every,
        });
        Ok(r)
    }

    /// The file it writes.
    pub fn path(&self) -> &Path {
        self.out.path()
    }

    /// The deadline of `cycle` (s on `CLOCK_MONOTONIC`). Every shift pushed before the
    /// record of `cycle` was popped is visible here (same loop thread, queue order), so the
    /// newest shift at or before `cycle` is the right one; a record from before the first
    /// wake (a start asked for) takes the first shift's grid.
    fn time_s(&mut self, cycle: u64) -> f64 {
        while let Some(s) = self.shifts.pop() {
            self.known.push(s);
        }
        let shift = self
            .known
            .iter()
            .rev()
            .find(|s| s.from_cycle <= cycle)
            .or(self.known.first());
        match shift {
            Some(s) => (s.origin_ns + cycle * self.period_ns) as f64 * 1e-9,
            None => ipc_types::monotonic_s(),
        }
    }

    /// Writes what the plots need of `record`: transitions, step ends, every
    /// `cycle_every`-th cycle.
    pub fn record(&mut self, record: &Record) {
        let line = match *record {
            Record::Cycle(c) if c.cycle.is_multiple_of(self.every) => {
                let (state, step) = state_name(c.state);
                ExecutorLine::Cycle {
                    t: self.time_s(c.cycle),
                    cycle: c.cycle,
                    state: state.into(),
                    step,
                    chair_angle: c.chair_angle,
                    chair_error: c.chair_error,
                    tracking_error: c.tracking_error,
                }
            }
            Record::Cycle(_) => return,
            Record::Transition(tr) => {
                let (to, step) = state_name(tr.to);
                ExecutorLine::Transition {
                    t: self.time_s(tr.cycle),
                    cycle: tr.cycle,
                    from: state_name(tr.from).0.into(),
                    to: to.into(),
                    step,
                    reason: format!("{:?}", tr.reason),
                    divergence: tr.reason.divergence() != ipc_types::DivergenceKind::None,
                }
            }
            Record::StepEnd(s) => ExecutorLine::StepEnd {
                t: self.time_s(s.cycle),
                cycle: s.cycle,
                step: s.step,
                planned_s: s.planned_s,
                executed_s: s.executed_s,
            },
        };
        self.out.write(&line);
        if self.last_flush.elapsed() >= FLUSH_EVERY {
            self.last_flush = Instant::now();
            self.out.flush();
        }
    }

    /// Writes the lateness histogram (after the loop) and flushes; the first write error of
    /// the whole recording, if any.
    pub fn finish(&mut self, lateness: &LatenessHistogram) -> Result<(), String> {
        self.out.write(&ExecutorLine::Lateness {
            t: ipc_types::monotonic_s(),
            edges_us: LATENESS_EDGES_US.to_vec(),
            counts: lateness.counts().to_vec(),
        });
        self.out.finish().map_err(|e| format!("--record {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::telemetry::{CycleRecord, Transition};

    #[test]
    fn lateness_falls_into_the_bin_of_its_edges() {
        let mut h = LatenessHistogram::default();
        for ns in [
            0,
            999,
            1_000,
            4_999,
            5_000,
            150_000,
            100_000_000,
            7_000_000_000,
        ] {
            h.record(ns);
        }
        let c = h.counts();
        assert_eq!(c[0], 2, "below 1 µs: {c:?}");
        assert_eq!(c[1], 1, "[1, 2) µs");
        assert_eq!(c[2], 1, "[2, 5) µs");
        assert_eq!(c[3], 1, "[5, 10) µs");
        assert_eq!(c[7], 1, "[100, 200) µs");
        assert_eq!(c[LATENESS_BINS - 1], 2, "at or above 100 ms");
        assert_eq!(h.total(), 8);
    }

    fn wake(cycle: u64, deadline_ns: u64) -> Wake {
        Wake {
            cycle,
            deadline_ns,
            woke_ns: deadline_ns + 3_000,
            missed_before: 0,
        }
    }

    fn lines(path: &Path) -> Vec<ExecutorLine> {
        std::fs::read_to_string(path)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    }

    #[test]
    fn records_are_stamped_with_their_cycles_deadline_across_an_overrun() {
        let dir = std::env::temp_dir().join(format!("msp_exec_record_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("executor.jsonl");
        let period = Duration::from_millis(1);
        let mut grid = CycleGrid::new(period);
        let mut rec = ExecutorRecorder::create(&path, period, &grid).unwrap();
        let cycle = |c: u64, state| {
            Record::Cycle(CycleRecord {
                cycle: c,
                state,
                tracking_error: 0.0,
                chair_error: 0.0,
                chair_angle: 0.25,
                closure_error: [0.0; ipc_types::capacity::MAX_GRIPPERS],
            })
        };
        // cycles 0..20 on the grid from 5 s; cycle 20 skipped 3 deadlines
        for c in 0..30u64 {
            let deadline = 5_000_000_000 + (c + if c >= 20 { 3 } else { 0 }) * 1_000_000;
            grid.on_wake(&wake(c, deadline));
            rec.record(&cycle(c, State::Executing { step: 1 }));
        }
        rec.record(&Record::Transition(Transition {
            cycle: 25,
            from: State::Executing { step: 1 },
            to: State::Stopping,
            reason: crate::machine::Reason::GraspEmpty,
        }));
        let mut h = LatenessHistogram::default();
        h.record(3_000);
        rec.finish(&h).unwrap();
        let got = lines(&path);
        assert!(matches!(
            got[0],
            ExecutorLine::Header {
                cycle_every: 10,
                ..
            }
        ));
        let times: Vec<(u64, f64)> = got
            .iter()
            .filter_map(|l| match l {
                ExecutorLine::Cycle { cycle, t, .. } => Some((*cycle, *t)),
                _ => None,
            })
            .collect();
        assert_eq!(times.iter().map(|x| x.0).collect::<Vec<_>>(), [0, 10, 20]);
        assert!((times[0].1 - 5.0).abs() < 1e-9);
        assert!((times[1].1 - 5.010).abs() < 1e-9);
        assert!((times[2].1 - 5.023).abs() < 1e-9, "after the overrun");
        let tr = got
            .iter()
            .find_map(|l| match l {
                ExecutorLine::Transition {
                    t,
                    to,
                    reason,
                    divergence,
                    ..
                } => Some((*t, to.clone(), reason.clone(), *divergence)),
                _ => None,
            })
            .unwrap();
        assert!((tr.0 - 5.028).abs() < 1e-9);
        assert_eq!(
            (tr.1.as_str(), tr.2.as_str(), tr.3),
            ("stopping", "GraspEmpty", true)
        );
        match got.last().unwrap() {
            ExecutorLine::Lateness {
                counts, edges_us, ..
            } => {
                assert_eq!(counts.len(), edges_us.len() + 1);
                assert_eq!(counts[2], 1, "3 µs is in [2, 5) µs");
            }
            l => panic!("last line {l:?}"),
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
