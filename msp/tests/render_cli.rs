//! The pictures (`msp plan --render`, `msp grasps --render`) and the grasp report they draw:
//! each picture is a PNG that decodes to the documented size; the grasp picture of the
//! unfolded chair shows feasible (green) and infeasible (red) grippers; a plan's strip has one
//! panel per step, counted from the picture's panel borders; and every verdict of
//! `msp grasps --json` is what the planner's own search finds when it tries that grasp.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use planner::chair::{ChairConfig, ChairDomain, ChairSetup, SetupPaths};
use planner::{Attachment, Counters, Domain, Switch, WorldState};
use rand::SeedableRng;

/// Panel sizes as the render modules document them (`msp/src/render/`).
const PLAN_PANEL: (u32, u32) = (400, 380);
const GRASP_PANEL: (u32, u32) = (420, 380);
const GRASP_LEGEND: u32 = 52;

/// A decoded RGB(A) picture.
struct Picture {
    width: u32,
    height: u32,
    /// RGB per pixel, row by row.
    rgb: Vec<[u8; 3]>,
}

impl Picture {
    fn at(&self, x: u32, y: u32) -> [u8; 3] {
        self.rgb[(y * self.width + x) as usize]
    }
}

/// Decodes a PNG file with the `png` crate (not the renderer's own code).
fn decode(path: &Path) -> Picture {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .expect("a PNG header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("PNG pixel data");
    let channels = match info.color_type {
        png::ColorType::Rgba => 4,
        png::ColorType::Rgb => 3,
        other => panic!("unexpected colour type {other:?}"),
    };
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    let rgb = buf[..info.buffer_size()]
        .chunks(channels)
        .map(|p| {
            if channels == 4 {
                assert_eq!(p[3], 255, "the pictures are opaque");
            }
            [p[0], p[1], p[2]]
        })
        .collect();
    Picture {
        width: info.width,
        height: info.height,
        rgb,
    }
}

fn temp_png(name: &str) -> PathBuf {
    // Any file of this test run, in its own directory.

    let dir = std::env::temp_dir().join(format!("msp-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A pixel of the feasible colour (green, shaded or not) and of the infeasible one (red).
fn greenish(p: [u8; 3]) -> bool {
    p[1] >= 90 && p[1] as i32 >= p[0] as i32 + 50 && p[1] as i32 >= p[2] as i32 + 50
}
fn reddish(p: [u8; 3]) -> bool {
    p[0] >= 90 && p[0] as i32 >= p[1] as i32 + 50 && p[0] as i32 >= p[2] as i32 + 50
}

/// Counts the green and red pixels in rows `0..rows` of a picture.
fn colour_counts(pic: &Picture, rows: u32) -> (usize, usize) {
    let (mut g, mut r) = (0, 0);
    for y in 0..rows {
        for x in 0..pic.width {
            let p = pic.at(x, y);
            g += greenish(p) as usize;
            r += reddish(p) as usize;
        }
    }
    (g, r)
}

/// Panels of a strip, counted from the picture: columns entirely of the border colour (pure
/// black) form runs, one at each edge and one between neighbouring panels.
fn panels_in_strip(pic: &Picture) -> usize {
    let border_col: Vec<bool> = (0..pic.width)
        .map(|x| (0..pic.height).all(|y| pic.at(x, y) == [0, 0, 0]))
        .collect();
    let runs = border_col
        .iter()
        .enumerate()
        .filter(|(i, b)| **b && (*i == 0 || !border_col[i - 1]))
        .count();
    runs.saturating_sub(1)
}

/// Runs `msp grasps --angles ANGLES --render FILE --json`; returns the JSON and the picture.
fn grasps_picture(name: &str, angles: &str) -> (serde_json::Value, Picture) {
    let file = temp_png(name);
    let o = msp(&[
        "grasps",
        "--angles",
        angles,
        "--render",
        file.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    (json(&o), decode(&file))
}

#[test]
fn the_grasp_picture_of_the_unfolded_chair_shows_feasible_and_infeasible_grasps() {
    let (v, pic) = grasps_picture("grasps0.png", "0");
    let checks = v["checks"].as_array().unwrap();
    assert!(checks.iter().any(|c| c["feasible"] == true));
    assert!(checks.iter().any(|c| c["feasible"] == false));
    // one angle: one column; two arms: two rows; the legend below
    assert_eq!(
        (pic.width, pic.height),
        (GRASP_PANEL.0, 2 * GRASP_PANEL.1 + GRASP_LEGEND)
    );
    // Both colours in the panels themselves, not only in the legend's swatches.
    let (green, red) = colour_counts(&pic, 2 * GRASP_PANEL.1);
    assert!(
        green > 50,
        "feasible-coloured pixels in the panels: {green}"
    );
    assert!(red > 50, "infeasible-coloured pixels in the panels: {red}");
    // And the legend has both swatches.
    let (lg, lr) = (
        colour_counts(&pic, pic.height).0 - green,
        colour_counts(&pic, pic.height).1 - red,
    );
    assert!(
        lg > 100 && lr > 100,
        "legend swatches: {lg} green, {lr} red"
    );
}

#[test]
fn the_grasp_picture_has_a_panel_per_arm_and_angle() {
    let (v, pic) = grasps_picture("grasps3.png", "0,0.75,1.5");
    assert_eq!(v["angles"].as_array().unwrap().len(), 3);
    assert_eq!(
        (pic.width, pic.height),
        (3 * GRASP_PANEL.0, 2 * GRASP_PANEL.1 + GRASP_LEGEND)
    );
}

/// Plans with `extra` arguments and a picture; returns the step count and the picture.
fn plan_and_render(name: &str, extra: &[&str]) -> (usize, Picture) {
    let file = temp_png(name);
    let mut args = vec!["plan", "--json", "--render", file.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = msp(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["found"], true);
    (v["steps"].as_array().unwrap().len(), decode(&file))
}

#[test]
fn a_plan_strip_has_one_keyframe_panel_per_step() {
    let (steps, pic) = plan_and_render("fold.png", &["--scenario", "fold"]);
    // The fold needs its regrasp: at least grasp, grasp, move, release, grasp, move.
    assert!(steps >= 6, "{steps} steps");
    assert_eq!(
        (pic.width, pic.height),
        (steps as u32 * PLAN_PANEL.0, PLAN_PANEL.1)
    );
    assert_eq!(panels_in_strip(&pic), steps);
    // A plan of fewer steps makes a strip of fewer panels.
    let (short, pic2) = plan_and_render("short.png", &["--from", "0", "--to", "0.4"]);
    assert!(short < steps, "{short} steps from 0 to 0.4 rad");
    assert_eq!(pic2.width, short as u32 * PLAN_PANEL.0);
    assert_eq!(panels_in_strip(&pic2), short);
    // No gripper glyphs in a plan picture: the grasp colours are the grasp picture's alone,
    // so finding them there means something.
    let (g, r) = colour_counts(&pic, pic.height);
    assert!(
        g < 20 && r < 20,
        "{g} green and {r} red pixels in the plan strip"
    );
}

#[test]
fn grasps_rejects_bad_angles() {
    for bad in ["2.0", "nan", "x"] {
        let o = msp(&["grasps", "--angles", bad]);
        assert_eq!(o.status.code(), Some(2), "--angles {bad}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(bad) || stderr(&o).to_lowercase().contains("angle"),
            "--angles {bad}: {}",
            stderr(&o)
        );
    }
}

#[test]
fn the_grasp_json_agrees_with_the_planner_for_every_grasp_and_angle() {
    let angles = [0.0, 0.3, 0.75, 1.2, 1.5];
    let text: Vec<String> = angles.iter().map(|a| a.to_string()).collect();
    let o = msp(&["grasps", "--angles", &text.join(","), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(&o);
    let checks = v["checks"].as_array().unwrap();

    // The planner as `msp plan` builds it, asked the way its search asks: from the rest
    // posture at that chair angle, sample the intersection of "free" and "holding the grasp",
    // then check the grasp step to each sample.
    let setup = ChairSetup::load(&SetupPaths {
        scene: root().join("assets/scene.toml"),
        ..SetupPaths::default()
    })
    .unwrap();
    let names: Vec<String> = setup.grasps.iter().map(|g| g.name.clone()).collect();
    let mut domain = ChairDomain::new(setup, ChairConfig::default(), 0.0).unwrap();
    let arms = domain.gripper_names();
    assert_eq!(checks.len(), arms.len() * angles.len() * names.len());
    let mut seen = std::collections::HashSet::new();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let (mut feasible, mut infeasible) = (0, 0);
    for c in checks {
        let arm = arms.iter().position(|a| *a == c["arm"]).unwrap();
        let name = c["grasp"].as_str().unwrap();
        let g = names.iter().position(|n| n == name).unwrap() as u32;
        let angle = c["angle"].as_f64().unwrap();
        assert!(angles.contains(&angle));
        assert!(seen.insert((arm, g, angle.to_bits())), "{c} twice");

        let start = domain.start_at_rest(angle);
        let to = start.stance.with(arm, Attachment::Holding(g)).unwrap();
        let mut counters = Counters::default();
        let mut samples = Vec::new();
        domain.sample_intersection(
            &start,
            Switch::Grasp {
                gripper: arm,
                grasp: g,
            },
            &to,
            3,
            &mut rng,
            &mut counters,
            &mut samples,
        );
        let reachable = samples.iter().any(|s| {
            let state = WorldState {
                stance: to,
                object: s.object.clone(),
                robot: s.robot.clone(),
            };
            domain.reachable(&start, &state, &mut counters).is_some()
        });
        assert_eq!(c["feasible"], reachable, "{c}");
        match c["verdict"].as_str().unwrap() {
            "feasible" => feasible += 1,
            // no IK solution, or every one collides: the sampler finds nothing
            "out_of_reach" => assert!(samples.is_empty(), "{c}"),
            "collides" => {
                assert!(samples.is_empty(), "{c}");
                assert!(!c["collisions"].as_array().unwrap().is_empty(), "{c}");
            }
            // a collision-free grasp posture, but the step to it fails
            "pregrasp_blocked" => assert!(!samples.is_empty(), "{c}"),
            other => panic!("verdict {other}"),
        }
        if c["feasible"] == false {
            infeasible += 1;
            assert!(!c["reason"].as_str().unwrap().is_empty(), "{c}");
        }
    }
    // The check means something only if both outcomes occur.
    assert!(feasible > 0 && infeasible > 0);
}

#[test]
fn nothing_is_drawn_without_a_plan_and_an_unwritable_picture_is_bad_input() {
    let file = temp_png("none.png");
    // A well-formed request with no answer: without the grasps from below nothing can hold the
    // seat at the folded angle.
    let text = std::fs::read_to_string(root().join("assets/chair_grasps.toml")).unwrap();
    let mut kept = String::new();
    for block in text.split("[[grasp]]").skip(1) {
        if !block.contains("bottom") {
            kept.push_str("[[grasp]]");
            kept.push_str(block);
        }
    }
    let grasps = temp_png("no_bottom.toml");
    std::fs::write(&grasps, kept).unwrap();
    let o = msp(&[
        "plan",
        "--grasps",
        grasps.to_str().unwrap(),
        "--render",
        file.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(!file.exists());
    assert!(stderr(&o).contains("not drawn"), "{}", stderr(&o));
    let o = msp(&[
        "grasps",
        "--angles",
        "0",
        "--render",
        "/nonexistent-dir/g.png",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("/nonexistent-dir/g.png"),
        "{}",
        stderr(&o)
    );
}

/// `msp run --render DIR` where DIR cannot be created (a path under a regular file): bad
/// input naming the flag and the directory, reported before any process starts (the error
/// is the launcher's own, not a process refusing its flags).
#[test]
fn run_render_into_a_directory_that_cannot_be_made_is_bad_input() {
    let file = write_temp("render_not_a_dir", "a file, not a directory");
    let dir = file.join("plots");
    let d = dir.display().to_string();
    let err = bad_input(&["run", "--goal", "0.6", "--render", &d], &["--render", &d]);
    assert!(err.contains("cannot create the directory"), "{err}");
    assert!(!dir.exists());
}
