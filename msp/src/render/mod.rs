//! Pictures of plans and grasps, drawn from the project's own models.
//!
//! Where it sits: after planning, for people. `msp plan --render FILE.png` draws a plan as a
//! strip of keyframes ([`plan_strip`]); `msp grasps --render FILE.png` draws every grasp
//! candidate at some chair angles, green when the planner's checks pass and red otherwise
//! ([`grasp_map`]). Both draw the robot and the chair from their URDF collision shapes posed
//! by `model`'s forward kinematics ([`world`]), as shaded polygons from a fixed three-quarter
//! view ([`scene`]), onto a raster [`canvas`] (tiny-skia, with text from a bundled font).
//! `msp run --render DIR` plots the executed run from its recordings ([`run_plots`], with
//! `plotters` and the same bundled font).

pub mod canvas;
pub mod grasp_map;
pub mod plan_strip;
pub mod run_plots;
pub mod scene;
pub mod world;

use canvas::{Canvas, Rgb};
use scene::{Scene, View};

/// Background of a panel's picture area.
const BACKGROUND: Rgb = Rgb(246, 246, 242);
/// The panel borders: pure black, used nowhere else, so that panels can be found in a picture.
pub const BORDER: Rgb = Rgb(0, 0, 0);
/// Width of a panel border (px).
pub const BORDER_PX: u32 = 2;
/// Colour of label text.
const INK: Rgb = Rgb(30, 32, 40);
/// Height of the label band at the top of a panel (px), for two lines of text.
const LABEL_BAND: u32 = 46;
/// Label text size (px).
const LABEL_PX: f32 = 15.0;

/// One panel: the scene seen through the view under up to two lines of labels, framed by a
/// [`BORDER_PX`] border of [`BORDER`].
fn panel(
    scene: &Scene,
    view: &View,
    labels: &[String],
    width: u32,
    height: u32,
) -> anyhow::Result<Canvas> {
    let mut out = Canvas::new(width, height, BACKGROUND)?;
    let picture_h = height.saturating_sub(LABEL_BAND + BORDER_PX).max(1);
    let picture_w = width.saturating_sub(2 * BORDER_PX).max(1);
    let mut picture = Canvas::new(picture_w, picture_h, BACKGROUND)?;
    scene::draw(scene, view, &mut picture);
    out.draw_canvas(BORDER_PX as i32, LABEL_BAND as i32, &picture);
    for (i, line) in labels.iter().take(2).enumerate() {
        let y = 8.0 + LABEL_PX * (i as f32 + 1.0) + 2.0 * i as f32;
        out.text(10.0, y, line, LABEL_PX, INK);
    }
    out.frame(0, 0, width, height, BORDER_PX, BORDER);
    Ok(out)
}
