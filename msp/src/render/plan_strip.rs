//! A plan as a strip of keyframes (`msp plan --render FILE.png`): one panel per step, left to
//! right, each showing the world at the end of that step (the step boundary it reaches) and
//! labelled with the step's number, kind, arm and grasp and the chair angle it moved through.
//! A plan without steps is drawn as one panel of its start.
//!
//! The picture is [`PANEL_WIDTH`] pixels wide per panel and [`PANEL_HEIGHT`] high.

use std::path::Path;

use anyhow::Context;
use planner::chair::ChairSetup;
use planner::Plan;

use super::canvas::{Canvas, Rgb};
use super::scene::View;
use super::world::{robot_configuration, world_scene};

/// Width of one keyframe panel (px).
pub const PANEL_WIDTH: u32 = 400;
/// Height of the strip (px).
pub const PANEL_HEIGHT: u32 = 380;

/// The label of step `i` (0-based): `3. move_chair both -` over `chair 0.00 -> 0.50 rad`.
fn step_labels(plan: &Plan, i: usize) -> [String; 2] {
    let s = &plan.steps[i];
    let angle = |v: &[f64]| v.first().map_or("?".to_string(), |a| format!("{a:.2}"));
    [
        format!(
            "{}. {} {} {}",
            i + 1,
            planner::chair::step_name(s.kind),
            s.arm.as_deref().unwrap_or("both"),
            s.grasp.as_deref().unwrap_or("-")
        ),
        format!(
            "chair {} \u{2192} {} rad",
            angle(&s.object_from),
            angle(&s.object_to)
        ),
    ]
}

/// The robot and chair joint vectors of a plan row (robot variables then object variables).
fn row_state(setup: &ChairSetup, plan: &Plan, row: &[f64]) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let n = plan.robot_joints.len();
    anyhow::ensure!(
        row.len() == plan.row_width(),
        "a path row has {} values, the plan names {}",
        row.len(),
        plan.row_width()
    );
    let robot = robot_configuration(setup, &plan.robot_joints, &row[..n])?;
    let mut chair = setup.chair.zero_configuration();
    for (name, v) in plan.object_joints.iter().zip(&row[n..]) {
        let i = setup
            .chair
            .variable_index(name)
            .with_context(|| format!("the chair has no joint `{name}`"))?;
        chair[i] = *v;
    }
    Ok((robot, chair))
}

/// Draws the plan's keyframe strip and writes it to `file` as PNG.
pub fn render_plan(setup: &ChairSetup, plan: &Plan, file: &Path) -> anyhow::Result<()> {
    let view = View::three_quarter();
    let mut frames: Vec<([String; 2], Vec<f64>)> = Vec::new();
    for (i, step) in plan.steps.iter().enumerate() {
        let last = step
            .path
            .last()
            .with_context(|| format!("step {} has an empty path", i + 1))?;
        frames.push((step_labels(plan, i), last.clone()));
    }
    if frames.is_empty() {
        let mut row = plan.start_robot.clone();
        row.extend_from_slice(&plan.start_object);
        frames.push((
            ["start (the plan has no steps)".to_string(), String::new()],
            row,
        ));
    }
    let mut strip = Canvas::new(
        PANEL_WIDTH * frames.len() as u32,
        PANEL_HEIGHT,
        Rgb(255, 255, 255),
    )?;
    for (k, (labels, row)) in frames.iter().enumerate() {
        let (robot, chair) = row_state(setup, plan, row)?;
        let scene = world_scene(setup, &robot, &chair);
        let p = super::panel(&scene, &view, labels, PANEL_WIDTH, PANEL_HEIGHT)?;
        strip.draw_canvas((k as u32 * PANEL_WIDTH) as i32, 0, &p);
    }
    strip.save_png(file)
}
