//! The executor's tube is covered by the planner's certificate: the planner certifies every
//! row polyline with each checked pair at least its margin apart, and a joint-space deviation
//! of `d` rad from that polyline moves no point of the arms more than `reach * d`, where
//! `reach` is the Euclidean norm of the arms' per-variable motion bounds (Cauchy-Schwarz on
//! `sum_j w_j |dq_j|`). So the default tube times that reach must not exceed the margin, the
//! start tolerance must leave the chair splines part of the tube, and the planner's IK keeps
//! its rows at least a tube's width inside the joint limits. The two defaults live in
//! different crates (and processes); this is where they meet.

use std::path::PathBuf;

use executor::ExecutorConfig;
use model::motion::MotionBound;
use planner::chair::{ChairConfig, ChairSetup, SetupPaths};
use planner::motion::MotionCheck;

fn setup() -> ChairSetup {
    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets");
    ChairSetup::load(&SetupPaths {
        scene: assets.join("scene.toml"),
        ..SetupPaths::default()
    })
    .expect("the project's assets load")
}

#[test]
fn the_default_tube_is_inside_the_planners_margin() {
    let s = setup();
    let bound = MotionBound::new(&s.robot);
    let w = bound.per_variable();
    // every arm variable the planner moves (a chair step moves both arms at once)
    let reach = s
        .arms
        .iter()
        .flat_map(|a| a.chain().variable_indices().to_vec())
        .map(|v| w[v] * w[v])
        .sum::<f64>()
        .sqrt();
    assert!(
        reach > 1.0 && reach < 5.0,
        "two PR2 arms reach {reach} m/rad"
    );
    let cfg = ExecutorConfig::default();
    let margin = MotionCheck::default().margin;
    assert!(
        cfg.path_tolerance * reach <= margin,
        "a {} rad tube moves a point up to {:.4} m, beyond the planner's {margin} m margin",
        cfg.path_tolerance,
        cfg.path_tolerance * reach
    );
    assert!(cfg.start_tolerance < 0.5 * cfg.path_tolerance);
    // rows kept this far inside the joint limits: any path within the tube stays inside them
    assert!(ChairConfig::default().ik_limit_margin >= cfg.path_tolerance);
}
