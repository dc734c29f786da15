//! Grasp feasibility as a picture (`msp grasps --render FILE.png`): one panel per arm (rows:
//! left, right) and chair angle (columns), the robot at rest and the chair at that angle,
//! every grasp candidate drawn as a small gripper at its pose, [`FEASIBLE`] green when the
//! planner's checks pass for that arm and [`INFEASIBLE`] red otherwise, and a legend below.
//!
//! The picture is [`PANEL_WIDTH`] pixels wide per angle and [`PANEL_HEIGHT`] high per arm,
//! plus [`LEGEND_HEIGHT`] for the legend.

use std::path::Path;

use planner::chair::ChairSetup;

use super::canvas::{Canvas, Rgb};
use super::scene::View;
use super::world::{add_gripper, grasp_pose, world_scene};

/// Width of one panel (px).
pub const PANEL_WIDTH: u32 = 420;
/// Height of one panel (px).
pub const PANEL_HEIGHT: u32 = 380;
/// Height of the legend band under the panels (px).
pub const LEGEND_HEIGHT: u32 = 52;
/// Colour of a feasible grasp (before shading).
pub const FEASIBLE: Rgb = Rgb(40, 190, 70);
/// Colour of an infeasible grasp (before shading).
pub const INFEASIBLE: Rgb = Rgb(220, 40, 40);

/// What one panel shows: an arm, a chair angle, and whether each grasp (by index in the
/// setup's grasp set) is feasible for that arm there.
#[derive(Clone, Debug)]
pub struct GraspPanel {
    /// The arm (`left` or `right`).
    pub arm: String,
    /// The chair angle (rad).
    pub angle: f64,
    /// Per grasp of the setup, in order: feasible or not.
    pub feasible: Vec<bool>,
}

/// Draws the panels, `columns` per row (row by row, in the order given), the robot at
/// `rest_q` (full joint vector), and writes the picture to `file` as PNG.
pub fn render_grasps(
    setup: &ChairSetup,
    rest_q: &[f64],
    panels: &[GraspPanel],
    columns: usize,
    file: &Path,
) -> anyhow::Result<()> {
    anyhow::ensure!(
        columns > 0 && !panels.is_empty(),
        "nothing to draw: no chair angle"
    );
    let rows = panels.len().div_ceil(columns) as u32;
    let width = PANEL_WIDTH * columns as u32;
    let mut out = Canvas::new(
        width,
        PANEL_HEIGHT * rows + LEGEND_HEIGHT,
        Rgb(255, 255, 255),
    )?;
    let view = View::three_quarter_chair();
    for (k, p) in panels.iter().enumerate() {
        let mut chair = setup.chair.zero_configuration();
        if let Some(v) = chair.first_mut() {
            *v = p.angle;
        }
        let mut scene = world_scene(setup, rest_q, &chair);
        for (g, ok) in p.feasible.iter().enumerate() {
            let pose = grasp_pose(setup, g, &chair)?;
            add_gripper(&mut scene, &pose, if *ok { FEASIBLE } else { INFEASIBLE });
        }
        let n_ok = p.feasible.iter().filter(|x| **x).count();
        let labels = [
            format!("{} arm, chair {:.2} rad", p.arm, p.angle),
            format!("{n_ok} of {} grasps feasible", p.feasible.len()),
        ];
        let c = super::panel(&scene, &view, &labels, PANEL_WIDTH, PANEL_HEIGHT)?;
        let (col, row) = ((k % columns) as u32, (k / columns) as u32);
        out.draw_canvas((col * PANEL_WIDTH) as i32, (row * PANEL_HEIGHT) as i32, &c);
    }
    legend(&mut out, PANEL_HEIGHT * rows);
    out.save_png(file)
}

/// The legend band whose top is at `y`: a swatch and a sentence per colour, one per line.
fn legend(out: &mut Canvas, y: u32) {
    let px = 14.0;
    for (i, (color, text)) in [
        (
            FEASIBLE,
            "feasible: IK reaches it, collision-free, pre-grasp clear",
        ),
        (
            INFEASIBLE,
            "infeasible: out of reach, collides or pre-grasp blocked (msp grasps --json)",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let base = y as f32 + 20.0 + 22.0 * i as f32;
        out.rect(12, (base - 13.0) as i32, 16, 16, color);
        out.text(36.0, base, text, px, Rgb(30, 32, 40));
    }
}
