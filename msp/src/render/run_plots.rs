//! Plots of an executed run (`msp run --render DIR`), drawn with `plotters` from the run's
//! recordings in DIR (`sim.jsonl`, `executor.jsonl`, `launcher.jsonl`; the format is in
//! `docs/ARCHITECTURE.md`, "Run recordings"):
//!
//! - [`JOINTS_PNG`]: for each arm of the scene (`[[robot.arms]]`), each joint's position and
//!   velocity against time, measured (the simulator's joints) and commanded (the command the
//!   simulator follows), with the URDF limits: position limits as solid lines, velocity limits
//!   dashed.
//! - [`CHAIR_PNG`]: the chair angle as planned (the executor's expected angle), as estimated
//!   (the estimates the launcher received) and as simulated (the simulator's truth), with
//!   divergences, replans and faults as labelled vertical lines.
//! - [`LATENESS_PNG`]: the executor's wake-up lateness per cycle as a histogram on a log count
//!   axis, the control period marked.
//!
//! Where it sits: after the run, in the launcher ([`crate::run`]); it reads the recordings
//! only, never the processes. Time zero is the launcher's start (the report's times), every
//! series on the one clock the recordings share (`CLOCK_MONOTONIC`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use executor::record::ExecutorLine;
use model::scene::Scene;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::de::DeserializeOwned;
use sim::record::SimLine;

use crate::run::record::{LauncherLine, EXECUTOR_FILE, LAUNCHER_FILE, SIM_FILE};

/// Joint positions and velocities, per arm.
pub const JOINTS_PNG: &str = "joints.png";
/// The chair angle: planned, estimated, simulated, with events.
pub const CHAIR_PNG: &str = "chair.png";
/// The executor's cycle lateness.
pub const LATENESS_PNG: &str = "lateness.png";

/// The chair angle as planned (the executor's expected angle).
pub const PLANNED: RGBColor = RGBColor(30, 90, 200);
/// The chair angle as estimated.
pub const ESTIMATED: RGBColor = RGBColor(240, 130, 0);
/// An estimate the estimator flagged stale (no measurement accepted recently).
pub const STALE: RGBColor = RGBColor(150, 150, 150);
/// The chair angle as simulated (the truth).
pub const SIMULATED: RGBColor = RGBColor(20, 140, 60);
/// A divergence (the executor stops).
pub const DIVERGENCE: RGBColor = RGBColor(210, 30, 30);
/// A new plan after a divergence.
pub const REPLAN: RGBColor = RGBColor(140, 50, 180);
/// A fault (the executor gives up).
pub const FAULT: RGBColor = RGBColor(90, 0, 0);
/// A joint as measured.
pub const MEASURED: RGBColor = RGBColor(30, 90, 200);
/// A joint as commanded.
pub const COMMANDED: RGBColor = RGBColor(240, 130, 0);
/// A URDF limit (position solid, velocity dashed).
pub const LIMIT: RGBColor = RGBColor(210, 30, 30);
/// The histogram's bars.
pub const BAR: RGBColor = RGBColor(60, 110, 170);

/// Size of [`CHAIR_PNG`] (px).
pub const CHAIR_SIZE: (u32, u32) = (1200, 560);
/// Size of [`LATENESS_PNG`] (px).
pub const LATENESS_SIZE: (u32, u32) = (900, 480);
/// One joint's panel in [`JOINTS_PNG`] (px); the picture is (2 x arms) panels wide, one row
/// per joint of the longest arm, under a [`JOINTS_TITLE_PX`] title band.
pub const JOINT_PANEL: (u32, u32) = (380, 160);
/// Height of the title band of [`JOINTS_PNG`] (px).
pub const JOINTS_TITLE_PX: u32 = 40;

const FONT_FAMILY: &str = "sans-serif";
// Text sizes are even: plotters' ab_glyph text places each glyph at `size / 2 + top` rounded
// toward zero, which for an odd size puts round and flat glyphs on different baselines.

/// Registers the bundled font with plotters (its text goes through `ab_glyph`; no system
/// font is needed).
fn register_font() -> anyhow::Result<()> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, super::canvas::FONT).is_ok()
    });
    if !ok {
        bail!("the bundled font does not parse");
    }
    Ok(())
}

/// One simulator sample.
#[derive(Debug, Clone)]
struct SimSample {
    t: f64,
    chair_angle: f64,
    q: Vec<f64>,
    qd: Vec<f64>,
    q_cmd: Vec<f64>,
}

/// A chair estimate the launcher received.
#[derive(Debug, Clone, Copy)]
struct Estimate {
    t: f64,
    angle: f64,
    stale: bool,
}

/// A marked moment of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Seconds since time zero.
    pub t: f64,
    /// What to write beside the line.
    pub label: String,
    /// Its colour ([`DIVERGENCE`], [`REPLAN`], [`FAULT`]).
    pub color: RGBColor,
}

/// A run's recordings, read from DIR; times in seconds since the launcher's start.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    joints: Vec<String>,
    sim: Vec<SimSample>,
    /// (t, expected angle) of the executor's recorded cycles while it had a plan.
    planned: Vec<(f64, f64)>,
    estimated: Vec<Estimate>,
    /// Divergences, replans and faults.
    pub events: Vec<Event>,
    /// (upper bin edges in µs, counts) of the lateness histogram; the period (µs).
    lateness: Option<(Vec<u64>, Vec<u64>)>,
    period_us: Option<f64>,
}

/// The lines of a JSON-lines file, `None` if it does not exist. A last line that does not
/// parse is a write cut short (a killed process) and is left out; any other bad line is an
/// error naming the file and line.
fn read_lines<T: DeserializeOwned>(path: &Path) -> anyhow::Result<Option<Vec<T>>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::with_capacity(lines.len());
    for (i, line) in lines.iter().enumerate() {
        match serde_json::from_str(line) {
            Ok(v) => out.push(v),
            Err(_) if i + 1 == lines.len() && !text.ends_with('\n') => {}
            Err(e) => bail!("{} line {}: {e}", path.display(), i + 1),
        }
    }
    Ok(Some(out))
}

impl Recording {
    /// Reads the recordings in `dir` (a missing file leaves its series empty).
    pub fn load(dir: &Path) -> anyhow::Result<Recording> {
        let launcher: Vec<LauncherLine> = read_lines(&dir.join(LAUNCHER_FILE))?.unwrap_or_default();
        let sim: Vec<SimLine<'static>> = read_lines(&dir.join(SIM_FILE))?.unwrap_or_default();
        let exec: Vec<ExecutorLine> = read_lines(&dir.join(EXECUTOR_FILE))?.unwrap_or_default();

        // time zero: the launcher's start, else the earliest sample of any series
        let t0 = launcher
            .iter()
            .find_map(|l| match l {
                LauncherLine::Header { t0, .. } => Some(*t0),
                _ => None,
            })
            .or_else(|| {
                let sim_t = sim.iter().filter_map(|l| match l {
                    SimLine::Sample { t, .. } => Some(*t),
                    _ => None,
                });
                let exec_t = exec.iter().filter_map(exec_time);
                sim_t.chain(exec_t).min_by(f64::total_cmp)
            })
            .unwrap_or(0.0);

        let mut r = Recording::default();
        for l in sim {
            match l {
                SimLine::Header { joints, .. } => r.joints = joints,
                SimLine::Sample {
                    t,
                    chair_angle,
                    q,
                    qd,
                    q_cmd,
                    ..
                } => r.sim.push(SimSample {
                    t: t - t0,
                    chair_angle,
                    q: q.into_owned(),
                    qd: qd.into_owned(),
                    q_cmd: q_cmd.into_owned(),
                }),
            }
        }
        if let Some(bad) = r.sim.iter().find(|s| {
            s.q.len() != r.joints.len()
                || s.qd.len() != r.joints.len()
                || s.q_cmd.len() != r.joints.len()
        }) {
            bail!(
                "{}: a sample at {:.3} s has {} positions for the {} joints of its header",
                dir.join(SIM_FILE).display(),
                bad.t,
                bad.q.len(),
                r.joints.len()
            );
        }
        for l in launcher {
            if let LauncherLine::Estimate {
                t, angle, stale, ..
            } = l
            {
                r.estimated.push(Estimate {
                    t: t - t0,
                    angle,
                    stale,
                });
            }
        }
        let mut replanning = false;
        for l in exec {
            match l {
                ExecutorLine::Header { period_s, .. } => r.period_us = Some(period_s * 1e6),
                ExecutorLine::Cycle {
                    t,
                    state,
                    chair_angle,
                    ..
                } => {
                    // before the first plan the expected angle means nothing
                    if state != "idle" {
                        r.planned.push((t - t0, chair_angle));
                    }
                }
                ExecutorLine::Transition {
                    t,
                    from,
                    to,
                    reason,
                    divergence,
                    ..
                } => {
                    let t = t - t0;
                    if to == "fault" {
                        r.events.push(Event {
                            t,
                            label: format!("fault: {reason}"),
                            color: FAULT,
                        });
                    } else if divergence {
                        r.events.push(Event {
                            t,
                            label: reason,
                            color: DIVERGENCE,
                        });
                        replanning = true;
                    } else if from == "replanning" && to == "executing" && replanning {
                        r.events.push(Event {
                            t,
                            label: "replan".into(),
                            color: REPLAN,
                        });
                        replanning = false;
                    }
                }
                ExecutorLine::StepEnd { .. } => {}
                ExecutorLine::Lateness {
                    edges_us, counts, ..
                } => {
                    if counts.len() != edges_us.len() + 1 {
                        bail!(
                            "{}: the lateness histogram has {} counts for {} bin edges (expected \
                             one more count than edges)",
                            dir.join(EXECUTOR_FILE).display(),
                            counts.len(),
                            edges_us.len()
                        );
                    }
                    r.lateness = Some((edges_us, counts));
                }
            }
        }
        Ok(r)
    }

    /// The end of the time axis: the last sample of any series (s).
    fn t_end(&self) -> f64 {
        let sim = self.sim.iter().map(|s| s.t);
        let pts = self.planned.iter().map(|p| p.0);
        let est = self.estimated.iter().map(|e| e.t);
        let ev = self.events.iter().map(|e| e.t);
        sim.chain(pts)
            .chain(est)
            .chain(ev)
            .fold(0.0_f64, f64::max)
            .max(1e-3)
    }
}

fn exec_time(l: &ExecutorLine) -> Option<f64> {
    match l {
        ExecutorLine::Cycle { t, .. }
        | ExecutorLine::Transition { t, .. }
        | ExecutorLine::StepEnd { t, .. } => Some(*t),
        _ => None,
    }
}

/// Draws the three plots of the recordings in `dir` into `dir`, with the arms and limits of
/// `scene`'s robot; the files written.
pub fn render_run(dir: &Path, scene: &Scene) -> anyhow::Result<Vec<PathBuf>> {
    register_font()?;
    let rec = Recording::load(dir)?;
    let robot = model::RobotModel::from_urdf_file(&scene.robot.urdf)
        .with_context(|| format!("robot URDF {}", scene.robot.urdf.display()))?;
    let arms = model::arms::resolve_arms(&scene.robot.arms, &robot)
        .map_err(|e| anyhow::anyhow!("the scene's arms: {e}"))?;
    let arm_joints: Vec<ArmJoints> = arms
        .iter()
        .map(|a| ArmJoints {
            name: a.name().to_string(),
            joints: a
                .joint_variables()
                .iter()
                .map(|&v| {
                    let var = &robot.variables()[v];
                    JointInfo {
                        name: var.name.clone(),
                        limits: var.limits,
                    }
                })
                .collect(),
        })
        .collect();
    let joints = dir.join(JOINTS_PNG);
    draw_joints(&rec, &arm_joints, &joints)?;
    let chair = dir.join(CHAIR_PNG);
    draw_chair(&rec, &chair)?;
    let lateness = dir.join(LATENESS_PNG);
    draw_lateness(&rec, &lateness)?;
    Ok(vec![joints, chair, lateness])
}

/// A joint as the plots need it: its name and URDF limits.
#[derive(Debug, Clone)]
pub struct JointInfo {
    /// Joint (variable) name, as the simulator's header lists it.
    pub name: String,
    /// Its URDF limits: position (±inf for a continuous joint: not drawn) and velocity
    /// (drawn at ±).
    pub limits: model::JointLimits,
}

/// An arm and its joints, base to tip.
#[derive(Debug, Clone)]
pub struct ArmJoints {
    /// The arm's name in the scene.
    pub name: String,
    /// Its joints.
    pub joints: Vec<JointInfo>,
}

/// A line of a chart: one or more runs of points (a run is drawn joined, runs apart), or
/// dots.
struct Series {
    name: Option<String>,
    color: RGBColor,
    width: u32,
    runs: Vec<Vec<(f64, f64)>>,
    dots: bool,
}

impl Series {
    /// One joined line.
    fn line(name: Option<&str>, color: RGBColor, width: u32, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.map(str::to_string),
            color,
            width,
            runs: vec![points],
            dots: false,
        }
    }
}

/// A horizontal line across a chart (a limit).
struct Level {
    y: f64,
    color: RGBColor,
    dashed: bool,
}

/// A chart of values against time.
struct TimeChart<'a> {
    title: String,
    title_px: u32,
    y_desc: &'a str,
    t_end: f64,
    series: Vec<Series>,
    levels: Vec<Level>,
    events: &'a [Event],
    legend: bool,
}

fn plot_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> anyhow::Error {
    anyhow::anyhow!("plotting: {e}")
}

/// The y range that shows every point and level, padded; never empty.
fn y_range(c: &TimeChart<'_>) -> (f64, f64) {
    let ys = c
        .series
        .iter()
        .flat_map(|s| s.runs.iter().flatten().map(|p| p.1))
        .chain(c.levels.iter().map(|l| l.y))
        .filter(|y| y.is_finite());
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
        (lo.min(y), hi.max(y))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.06).max(1e-3);
    (lo - pad, hi + pad)
}

fn draw_time_chart(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    c: &TimeChart<'_>,
) -> anyhow::Result<()> {
    let (y0, y1) = y_range(c);
    let x1 = c.t_end;
    let mut chart = ChartBuilder::on(area)
        .caption(&c.title, (FONT_FAMILY, c.title_px))
        .margin(6)
        .x_label_area_size(30)
        .y_label_area_size(52)
        .build_cartesian_2d(0.0..x1, y0..y1)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_labels(8)
        .y_labels(5)
        .x_desc("time (s)")
        .y_desc(c.y_desc)
        .label_style((FONT_FAMILY, 12))
        .axis_desc_style((FONT_FAMILY, 12))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(plot_error)?;
    for l in &c.levels {
        let pts = [(0.0, l.y), (x1, l.y)];
        let style = l.color.stroke_width(1);
        if l.dashed {
            chart
                .draw_series(DashedLineSeries::new(pts, 6, 4, style))
                .map_err(plot_error)?;
        } else {
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(plot_error)?;
        }
    }
    for (i, e) in c.events.iter().enumerate() {
        chart
            .draw_series(LineSeries::new(
                [(e.t, y0), (e.t, y1)],
                e.color.stroke_width(2),
            ))
            .map_err(plot_error)?;
        if c.legend {
            // labels in three rows, so that close events stay legible
            let row = (i % 3) as f64;
            let y = y1 - (y1 - y0) * (0.03 + 0.06 * row);
            chart
                .draw_series(std::iter::once(Text::new(
                    e.label.clone(),
                    (e.t + x1 * 0.004, y),
                    (FONT_FAMILY, 14).into_font().color(&e.color),
                )))
                .map_err(plot_error)?;
        }
    }
    for s in &c.series {
        let style = s.color.stroke_width(s.width);
        // a series without points gets no legend entry
        for (k, run) in s.runs.iter().filter(|r| !r.is_empty()).enumerate() {
            let drawn = if s.dots {
                chart.draw_series(
                    run.iter()
                        .map(|&p| Circle::new(p, s.width, s.color.filled())),
                )
            } else {
                chart.draw_series(LineSeries::new(run.iter().copied(), style))
            }
            .map_err(plot_error)?;
            // one legend entry per series
            if k == 0 {
                if let Some(name) = &s.name {
                    let color = s.color;
                    let entry = drawn.label(name.clone());
                    if s.dots {
                        entry.legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
                    } else {
                        entry.legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                        });
                    }
                }
            }
        }
    }
    if c.legend {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(120, 120, 120))
            .label_font((FONT_FAMILY, 14))
            .draw()
            .map_err(plot_error)?;
    }
    Ok(())
}

/// Draws into an RGB buffer of `size` and writes it as PNG to `path`.
fn draw_png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        draw(&root)?;
        root.present().map_err(plot_error)?;
    }
    super::canvas::write_png(path, size.0, size.1, &rgb)
}

fn draw_chair(rec: &Recording, path: &Path) -> anyhow::Result<()> {
    let deg = |pts: &[(f64, f64)]| -> Vec<(f64, f64)> {
        pts.iter().map(|&(t, a)| (t, a.to_degrees())).collect()
    };
    let simulated: Vec<(f64, f64)> = rec
        .sim
        .iter()
        .map(|s| (s.t, s.chair_angle.to_degrees()))
        .collect();
    // fresh estimates as lines, broken where the estimator flagged them stale (drawn as dots)
    let mut fresh: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut stale = Vec::new();
    let mut was_stale = true;
    for e in &rec.estimated {
        let p = (e.t, e.angle.to_degrees());
        if e.stale {
            stale.push(p);
        } else if was_stale {
            fresh.push(vec![p]);
        } else if let Some(run) = fresh.last_mut() {
            run.push(p);
        }
        was_stale = e.stale;
    }
    let chart = TimeChart {
        title: "chair angle: planned, estimated, simulated".into(),
        title_px: 18,
        y_desc: "chair angle (deg)",
        t_end: rec.t_end(),
        series: vec![
            Series::line(Some("simulated (truth)"), SIMULATED, 4, simulated),
            Series {
                name: Some("estimated".into()),
                color: ESTIMATED,
                width: 2,
                runs: fresh,
                dots: false,
            },
            Series {
                name: Some("estimated, flagged stale".into()),
                color: STALE,
                width: 2,
                runs: vec![stale],
                dots: true,
            },
            Series::line(
                Some("planned (executor's expected)"),
                PLANNED,
                2,
                deg(&rec.planned),
            ),
        ],
        levels: Vec::new(),
        events: &rec.events,
        legend: true,
    };
    draw_png(path, CHAIR_SIZE, |root| draw_time_chart(root, &chart))
}

/// The size of [`JOINTS_PNG`] for `arms`.
pub fn joints_size(arms: &[ArmJoints]) -> (u32, u32) {
    let rows = arms
        .iter()
        .map(|a| a.joints.len())
        .max()
        .unwrap_or(0)
        .max(1) as u32;
    let cols = 2 * arms.len().max(1) as u32;
    (cols * JOINT_PANEL.0, JOINTS_TITLE_PX + rows * JOINT_PANEL.1)
}

fn draw_joints(rec: &Recording, arms: &[ArmJoints], path: &Path) -> anyhow::Result<()> {
    let index: BTreeMap<&str, usize> = rec
        .joints
        .iter()
        .enumerate()
        .map(|(i, n)| (n.as_str(), i))
        .collect();
    if !rec.sim.is_empty() {
        if let Some(j) = arms
            .iter()
            .flat_map(|a| &a.joints)
            .find(|j| !index.contains_key(j.name.as_str()))
        {
            bail!(
                "the simulator's recording has no joint `{}` of the scene's arms",
                j.name
            );
        }
    }
    let size = joints_size(arms);
    let t_end = rec.t_end();
    let rows = (size.1 - JOINTS_TITLE_PX) / JOINT_PANEL.1;
    draw_png(path, size, |root| {
        let (title, body) = root.split_vertically(JOINTS_TITLE_PX);
        title
            .draw(&Text::new(
                "joints: measured (blue) and commanded (orange); URDF limits red, \
                 velocity limits dashed",
                (12, 12),
                (FONT_FAMILY, 18),
            ))
            .map_err(plot_error)?;
        let cells = body.split_evenly((rows as usize, 2 * arms.len().max(1)));
        for (a, arm) in arms.iter().enumerate() {
            for (r, joint) in arm.joints.iter().enumerate() {
                let i = index.get(joint.name.as_str()).copied();
                let series_of = |f: &dyn Fn(&SimSample) -> f64| -> Vec<(f64, f64)> {
                    rec.sim.iter().map(|s| (s.t, f(s))).collect()
                };
                let (q, q_cmd, qd) = match i {
                    Some(i) => (
                        series_of(&|s| s.q[i]),
                        series_of(&|s| s.q_cmd[i]),
                        series_of(&|s| s.qd[i]),
                    ),
                    None => (Vec::new(), Vec::new(), Vec::new()),
                };
                let mut pos_levels = Vec::new();
                for y in [joint.limits.lower, joint.limits.upper] {
                    if y.is_finite() {
                        pos_levels.push(Level {
                            y,
                            color: LIMIT,
                            dashed: false,
                        });
                    }
                }
                let pos = TimeChart {
                    title: format!("{}: {} (rad)", arm.name, joint.name),
                    title_px: 12,
                    y_desc: "position",
                    t_end,
                    series: vec![
                        Series::line(None, COMMANDED, 3, q_cmd),
                        Series::line(None, MEASURED, 1, q),
                    ],
                    levels: pos_levels,
                    events: &[],
                    legend: false,
                };
                let vel_levels = if joint.limits.velocity.is_finite() && joint.limits.velocity > 0.0
                {
                    vec![
                        Level {
                            y: joint.limits.velocity,
                            color: LIMIT,
                            dashed: true,
                        },
                        Level {
                            y: -joint.limits.velocity,
                            color: LIMIT,
                            dashed: true,
                        },
                    ]
                } else {
                    Vec::new()
                };
                let vel = TimeChart {
                    title: format!("{}: {} (rad/s)", arm.name, joint.name),
                    title_px: 12,
                    y_desc: "velocity",
                    t_end,
                    series: vec![Series::line(None, MEASURED, 1, qd)],
                    levels: vel_levels,
                    events: &[],
                    legend: false,
                };
                let cols = 2 * arms.len();
                draw_time_chart(&cells[r * cols + 2 * a], &pos)?;
                draw_time_chart(&cells[r * cols + 2 * a + 1], &vel)?;
            }
        }
        Ok(())
    })
}

/// Microseconds as a bin label writes them: `500`, `1k`, `20k`.
fn short_us(us: u64) -> String {
    if us >= 1000 && us.is_multiple_of(1000) {
        format!("{}k", us / 1000)
    } else {
        us.to_string()
    }
}

/// A bin's label: its range in µs (`<1`, `1-2`, ..., `50k-100k`, `>=100k`).
fn bin_label(edges: &[u64], bin: usize) -> String {
    let lo = bin
        .checked_sub(1)
        .and_then(|b| edges.get(b))
        .copied()
        .map(short_us);
    match (lo, edges.get(bin).copied().map(short_us)) {
        (None, Some(hi)) => format!("<{hi}"),
        (Some(lo), Some(hi)) => format!("{lo}-{hi}"),
        (Some(lo), None) if bin == edges.len() => format!(">={lo}"),
        _ => String::new(),
    }
}

fn draw_lateness(rec: &Recording, path: &Path) -> anyhow::Result<()> {
    let (edges, counts) = rec.lateness.clone().unwrap_or_default();
    let total: u64 = counts.iter().sum();
    let max = counts.iter().copied().max().unwrap_or(0).max(1);
    let bins = counts.len().max(1);
    draw_png(path, LATENESS_SIZE, |root| {
        let title = match rec.period_us {
            Some(p) => {
                format!("executor wake-up lateness, {total} cycles (period {p:.0} us, red line)")
            }
            None => format!("executor wake-up lateness, {total} cycles"),
        };
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT_FAMILY, 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(
                (0..bins).into_segmented(),
                (0.5..max as f64 * 2.0).log_scale(),
            )
            .map_err(plot_error)?;
        let labels = edges.clone();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(bins)
            .x_label_formatter(&|x: &SegmentValue<usize>| match x {
                SegmentValue::CenterOf(b) => bin_label(&labels, *b),
                _ => String::new(),
            })
            .y_label_formatter(&|y: &f64| format!("{y:.0}"))
            .x_desc("lateness (us)")
            .y_desc("cycles (log)")
            .label_style((FONT_FAMILY, 10))
            .axis_desc_style((FONT_FAMILY, 14))
            .draw()
            .map_err(plot_error)?;
        chart
            .draw_series(
                counts
                    .iter()
                    .enumerate()
                    .filter(|(_, &c)| c > 0)
                    .map(|(i, &c)| {
                        let mut bar = Rectangle::new(
                            [
                                (SegmentValue::Exact(i), 0.5),
                                (SegmentValue::Exact(i + 1), c as f64),
                            ],
                            BAR.filled(),
                        );
                        bar.set_margin(0, 0, 4, 4);
                        bar
                    }),
            )
            .map_err(plot_error)?;
        if let Some(p) = rec.period_us {
            // the bin edge at the period: lateness past it is a missed deadline
            if let Some(k) = edges.iter().position(|&e| e as f64 >= p) {
                let x = SegmentValue::Exact(k + 1);
                chart
                    .draw_series(LineSeries::new(
                        [(x.clone(), 0.5), (x, max as f64 * 2.0)],
                        LIMIT.stroke_width(2),
                    ))
                    .map_err(plot_error)?;
            }
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A decoded PNG: size and RGB pixels (decoded by the `png` crate, not by the plots).
    fn decode(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
        let file = std::fs::File::open(path).unwrap();
        let mut reader = png::Decoder::new(std::io::BufReader::new(file))
            .read_info()
            .unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        let px = buf[..info.buffer_size()]
            .chunks(3)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        (info.width, info.height, px)
    }

    fn count(px: &[[u8; 3]], c: RGBColor) -> usize {
        px.iter().filter(|p| **p == [c.0, c.1, c.2]).count()
    }

    /// A hand-written recording of a short run: the chair follows the plan from 0 to 0.4 rad
    /// over 2 s with a slip at 1 s (divergence, then a replan at 1.5 s).
    fn fixture(dir: &Path, joints: &[&str]) {
        let t0 = 1000.0;
        let mut launcher =
            format!("{{\"kind\":\"header\",\"process\":\"launcher\",\"t0\":{t0}}}\n");
        let mut sim = format!(
            "{{\"kind\":\"header\",\"process\":\"sim\",\"joints\":{},\"every_s\":0.01}}\n",
            serde_json::to_string(joints).unwrap()
        );
        let mut exec = String::from(
            "{\"kind\":\"header\",\"process\":\"executor\",\"period_s\":0.001,\"cycle_every\":10}\n",
        );
        let n = joints.len();
        for k in 0..=200 {
            let t = k as f64 * 0.01;
            let angle = 0.2 * t;
            let q: Vec<f64> = (0..n).map(|j| 0.1 * j as f64 + 0.3 * t).collect();
            let qd = vec![0.3; n];
            sim.push_str(&format!(
                "{{\"kind\":\"sample\",\"t\":{},\"sim_time\":{t},\"chair_angle\":{angle},\
                 \"q\":{q:?},\"qd\":{qd:?},\"q_cmd\":{q:?}}}\n",
                t0 + t
            ));
            if k % 3 == 0 {
                // stale between 1.2 and 1.4 s (no measurement accepted), held at 0.1 rad
                let stale = (1.2..1.4).contains(&t);
                launcher.push_str(&format!(
                    "{{\"kind\":\"estimate\",\"t\":{},\"angle\":{},\"angle_std\":0.01,\
                     \"confidence\":0.9,\"stale\":{stale}}}\n",
                    t0 + t,
                    if stale { 0.1 } else { angle + 0.02 }
                ));
            }
            exec.push_str(&format!(
                "{{\"kind\":\"cycle\",\"t\":{},\"cycle\":{},\"state\":\"executing\",\"step\":1,\
                 \"chair_angle\":{angle},\"chair_error\":0.0,\"tracking_error\":0.0}}\n",
                t0 + t,
                k * 10
            ));
        }
        exec.push_str(&format!(
            "{{\"kind\":\"transition\",\"t\":{},\"cycle\":1000,\"from\":\"executing\",\
             \"to\":\"stopping\",\"step\":null,\"reason\":\"GraspEmpty\",\"divergence\":true}}\n\
             {{\"kind\":\"transition\",\"t\":{},\"cycle\":1200,\"from\":\"stopping\",\
             \"to\":\"replanning\",\"step\":null,\"reason\":\"StopComplete\",\"divergence\":false}}\n\
             {{\"kind\":\"transition\",\"t\":{},\"cycle\":1500,\"from\":\"replanning\",\
             \"to\":\"executing\",\"step\":0,\"reason\":\"PlanAccepted\",\"divergence\":false}}\n",
            t0 + 1.0,
            t0 + 1.2,
            t0 + 1.5
        ));
        let mut counts = vec![0u64; 17];
        counts[2] = 1500;
        counts[3] = 400;
        counts[6] = 3;
        exec.push_str(&format!(
            "{{\"kind\":\"lateness\",\"t\":{},\"edges_us\":[1,2,5,10,20,50,100,200,500,1000,\
             2000,5000,10000,20000,50000,100000],\"counts\":{counts:?}}}\n",
            t0 + 2.1
        ));
        // the launcher's file cut short mid-line, as a killed process leaves it
        launcher.push_str("{\"kind\":\"estimate\",\"t\":10");
        std::fs::write(dir.join(LAUNCHER_FILE), launcher).unwrap();
        std::fs::write(dir.join(SIM_FILE), sim).unwrap();
        std::fs::write(dir.join(EXECUTOR_FILE), exec).unwrap();
    }

    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("msp_run_plots_{}_{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_recorded_run_draws_three_pictures_with_their_series_and_events() {
        let dir = temp_dir("fixture");
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let scene = Scene::from_file(root.join("assets/scene.toml")).unwrap();
        let robot = model::RobotModel::from_urdf_file(&scene.robot.urdf).unwrap();
        let names: Vec<&str> = robot.variables().iter().map(|v| v.name.as_str()).collect();
        fixture(&dir, &names);

        let rec = Recording::load(&dir).unwrap();
        let labels: Vec<(&str, RGBColor)> = rec
            .events
            .iter()
            .map(|e| (e.label.as_str(), e.color))
            .collect();
        assert_eq!(labels, [("GraspEmpty", DIVERGENCE), ("replan", REPLAN)]);
        assert!(
            (rec.events[0].t - 1.0).abs() < 1e-9,
            "time zero is the launcher's start"
        );
        assert_eq!(
            rec.estimated.len(),
            67,
            "the cut-short last line is left out"
        );
        assert_eq!(rec.estimated.iter().filter(|e| e.stale).count(), 7);

        let files = render_run(&dir, &scene).unwrap();
        let names: Vec<String> = files
            .iter()
            .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, [JOINTS_PNG, CHAIR_PNG, LATENESS_PNG]);

        let (w, h, chair) = decode(&dir.join(CHAIR_PNG));
        assert_eq!((w, h), CHAIR_SIZE);
        for (what, c) in [
            ("estimated", ESTIMATED),
            ("estimated, stale", STALE),
            ("planned", PLANNED),
            ("simulated", SIMULATED),
            ("divergence", DIVERGENCE),
            ("replan", REPLAN),
        ] {
            assert!(count(&chair, c) > 50, "{what} colour in chair.png");
        }

        let arms = model::arms::resolve_arms(&scene.robot.arms, &robot).unwrap();
        assert_eq!(arms.len(), 2);
        let (w, h, joints) = decode(&dir.join(JOINTS_PNG));
        let expected_rows = arms
            .iter()
            .map(|a| a.joint_variables().len())
            .max()
            .unwrap();
        assert_eq!(
            (w, h),
            (
                4 * JOINT_PANEL.0,
                JOINTS_TITLE_PX + expected_rows as u32 * JOINT_PANEL.1
            )
        );
        for (what, c) in [
            ("measured", MEASURED),
            ("commanded", COMMANDED),
            ("limit", LIMIT),
        ] {
            assert!(count(&joints, c) > 500, "{what} colour in joints.png");
        }

        let (w, h, lat) = decode(&dir.join(LATENESS_PNG));
        assert_eq!((w, h), LATENESS_SIZE);
        assert!(count(&lat, BAR) > 500, "the histogram's bars");
        assert!(count(&lat, LIMIT) > 20, "the period's line");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn taller_bars_for_larger_counts() {
        // the bar of 1500 cycles is taller than the one of 3 (log axis, both drawn)
        let dir = temp_dir("bars");
        let mut counts = vec![0u64; 17];
        counts[2] = 1500;
        counts[8] = 3;
        let rec = Recording {
            lateness: Some((executor::record::LATENESS_EDGES_US.to_vec(), counts)),
            period_us: Some(1000.0),
            ..Recording::default()
        };
        register_font().unwrap();
        let path = dir.join(LATENESS_PNG);
        draw_lateness(&rec, &path).unwrap();
        let (w, h, px) = decode(&path);
        let column_height = |x0: u32, x1: u32| {
            (x0..x1)
                .map(|x| {
                    (0..h)
                        .filter(|&y| px[(y * w + x) as usize] == [BAR.0, BAR.1, BAR.2])
                        .count()
                })
                .max()
                .unwrap_or(0)
        };
        // the plot spans x in [~70, ~890]: bins are ~48 px wide
        let left = column_height(0, w / 2 - 100);
        let right = column_height(w / 2, w);
        assert!(left > right && right > 0, "{left} vs {right}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_sample_that_does_not_fit_its_header_is_named() {
        let dir = temp_dir("bad");
        std::fs::write(
            dir.join(SIM_FILE),
            "{\"kind\":\"header\",\"process\":\"sim\",\"joints\":[\"a\",\"b\"],\"every_s\":0.01}\n\
             {\"kind\":\"sample\",\"t\":1.0,\"sim_time\":0.0,\"chair_angle\":0.0,\"q\":[0.0],\
             \"qd\":[0.0],\"q_cmd\":[0.0]}\n",
        )
        .unwrap();
        let e = Recording::load(&dir).unwrap_err().to_string();
        assert!(
            e.contains("sim.jsonl") && e.contains("1 positions for the 2 joints"),
            "{e}"
        );
        std::fs::write(dir.join(EXECUTOR_FILE), "{\"kind\":\"cycle\"}\n{}\n").unwrap();
        let e = Recording::load(&dir).unwrap_err().to_string();
        assert!(e.contains("executor.jsonl line 1"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
