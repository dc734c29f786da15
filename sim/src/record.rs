//! `sim --record FILE`: the simulated truth as JSON lines, for `msp run --render` to plot.
//!
//! Where it sits: the `sim` process's loop ([`crate::node::run_recording`]) hands the world to
//! a [`SimRecorder`] after each step; it writes one [`SimLine::Sample`] every
//! [`RECORD_PERIOD_S`] of simulated time (every 10th cycle at the default 1 kHz), after one
//! [`SimLine::Header`] naming the joints. Every line carries `t`, seconds on
//! `CLOCK_MONOTONIC` ([`ipc_types::monotonic_s`]), the clock the executor's recording and the
//! launcher's use too, so that the series of different processes line up. The loop is not
//! real time; a buffered write every 10 ms costs it nothing it would miss.
//!
//! The format (`docs/ARCHITECTURE.md`, "Run recordings") is these types serialised with
//! `serde_json`, one object per line, tagged by `kind`.

use std::borrow::Cow;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::world::Sim;

/// Simulated time between two samples (s).
pub const RECORD_PERIOD_S: f64 = 0.01;

/// One line of a `sim` recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SimLine<'a> {
    /// The first line: what the vectors of the samples hold.
    Header {
        /// `sim`.
        process: Cow<'a, str>,
        /// The robot's joint variables, in the order of `q`, `qd` and `q_cmd`.
        joints: Vec<String>,
        /// Simulated time between samples (s).
        every_s: f64,
    },
    /// The world after one step.
    Sample {
        /// `CLOCK_MONOTONIC` (s) when it was written.
        t: f64,
        /// Simulated time (s).
        sim_time: f64,
        /// The chair's true angle (rad).
        chair_angle: f64,
        /// Joint positions (rad or m).
        q: Cow<'a, [f64]>,
        /// Joint velocities (rad/s or m/s).
        qd: Cow<'a, [f64]>,
        /// The positions the joints follow: the last command, clamped to the limits.
        q_cmd: Cow<'a, [f64]>,
    },
}

/// Writes a `sim` recording.
#[derive(Debug)]
pub struct SimRecorder {
    path: PathBuf,
    out: BufWriter<File>,
    every: u64,
    lines: u64,
}

impl SimRecorder {
    /// Creates `path` (truncating it) and writes the header for `sim`, whose loop runs every
    /// `period` seconds of simulated time.
    pub fn create(path: &Path, sim: &Sim, period: f64) -> std::io::Result<SimRecorder> {
        let file = File::create(path)?;
        let every = (RECORD_PERIOD_S / period).round().max(1.0) as u64;
        let mut r = SimRecorder {
            path: path.to_path_buf(),
            out: BufWriter::new(file),
            every,
            lines: 0,
        };
        let joints = sim
            .setup()
            .robot()
            .variables()
            .iter()
            .map(|v| v.name.clone())
            .collect();
        r.write(&SimLine::Header {
            process: "sim".into(),
            joints,
            every_s: every as f64 * period,
        })?;
        Ok(r)
    }

    /// The file it writes.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Lines written so far.
    pub fn lines(&self) -> u64 {
        self.lines
    }

    /// After loop cycle `cycle` (0-based): a sample on every `every`-th cycle.
    pub fn after_cycle(&mut self, cycle: u64, sim: &Sim) -> std::io::Result<()> {
        if !cycle.is_multiple_of(self.every) {
            return Ok(());
        }
        let line = SimLine::Sample {
            t: ipc_types::monotonic_s(),
            sim_time: sim.time(),
            chair_angle: sim.chair_angle(),
            q: Cow::Borrowed(sim.joints()),
            qd: Cow::Borrowed(sim.joint_velocities()),
            q_cmd: Cow::Borrowed(sim.targets()),
        };
        self.write(&line)
    }

    fn write(&mut self, line: &SimLine<'_>) -> std::io::Result<()> {
        serde_json::to_writer(&mut self.out, line)?;
        self.out.write_all(b"\n")?;
        self.lines += 1;
        Ok(())
    }

    /// Flushes what is buffered (the file is complete up to the last sample).
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{SimConfig, SimSetup};

    #[test]
    fn a_recording_has_its_header_then_a_sample_every_10_ms_on_the_monotonic_clock() {
        let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets");
        let scene = model::scene::Scene::from_file(assets.join("scene.toml")).unwrap();
        let setup = SimSetup::from_scene(&scene).unwrap();
        let n = setup.robot().dof();
        let mut sim = Sim::new(setup, SimConfig::default(), &[], 0.1).unwrap();
        let dir = std::env::temp_dir().join(format!("msp_sim_record_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("sim.jsonl");
        let before = ipc_types::monotonic_s();
        let mut rec = SimRecorder::create(&path, &sim, 0.001).unwrap();
        for cycle in 0..50 {
            sim.step(0.001);
            rec.after_cycle(cycle, &sim).unwrap();
        }
        rec.flush().unwrap();
        let after = ipc_types::monotonic_s();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<SimLine<'static>> = text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), 1 + 5, "a header and cycles 0, 10, 20, 30, 40");
        match &lines[0] {
            SimLine::Header {
                joints, every_s, ..
            } => {
                assert_eq!(joints.len(), n);
                assert!((every_s - 0.01).abs() < 1e-12);
            }
            l => panic!("first line {l:?}"),
        }
        let mut last_t = before;
        for (k, l) in lines[1..].iter().enumerate() {
            match l {
                SimLine::Sample {
                    t,
                    sim_time,
                    chair_angle,
                    q,
                    qd,
                    q_cmd,
                } => {
                    assert!(*t >= last_t && *t <= after, "t on CLOCK_MONOTONIC");
                    last_t = *t;
                    assert!((sim_time - 0.001 * (10 * k + 1) as f64).abs() < 1e-9);
                    assert!((chair_angle - 0.1).abs() < 1e-9, "nobody moved the chair");
                    assert_eq!((q.len(), qd.len(), q_cmd.len()), (n, n, n));
                }
                l => panic!("not a sample: {l:?}"),
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
