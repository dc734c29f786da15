//! `msp demo`, the main job, as a newcomer runs it: the fold in closed loop across the four
//! processes, with the injected slip seen, replanned and recovered from, and the reachability
//! map that explains the fold's regrasp.

mod common;

#[path = "../src/run/binaries.rs"]
#[allow(dead_code)]
mod binaries;

use common::*;

#[test]
fn the_demo_folds_across_processes_through_a_slip() {
    // The process binaries as `cargo test --workspace` builds them (the launcher's own rule,
    // see `binaries`); then the demo need not run Cargo itself.
    binaries::locate(&binaries::PROCESS_BINARIES, binaries::Build::WorkspaceTests)
        .unwrap_or_else(|e| panic!("{e}"));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_msp"))
        .args(["demo", "--json"])
        .current_dir(root())
        .env_remove("CARGO")
        .output()
        .expect("msp runs");
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(&o);
    let run = &v["run"];
    assert_eq!(run["success"], true, "{run}");
    assert_eq!(run["faults"][0], "slip@1", "{run}");
    assert!(run["replans"].as_u64().unwrap() >= 1, "{run}");
    assert!(
        run["replan_reasons"]
            .as_array()
            .unwrap()
            .iter()
            .any(|r| r["reason"] == "grasp_failed"),
        "{run}"
    );
    assert!(
        run["final_angle_error_deg"].as_f64().unwrap() < 3.0,
        "{run}"
    );
    // The map shows why: from-above seat grasps reachable unfolded, from-below ones only lifted.
    let cells = v["map"]["cells"].as_array().unwrap();
    let ok = |grasp_prefix: &str, angle: f64| {
        cells.iter().any(|c| {
            c["grasp"].as_str().unwrap().starts_with(grasp_prefix)
                && (c["angle"].as_f64().unwrap() - angle).abs() < 1e-9
                && c["result"] == "ok"
        })
    };
    assert!(ok("seat_front_top", 0.0));
    assert!(!ok("seat_front_bottom", 0.0));
    assert!(ok("seat_front_bottom", 1.45));
    assert!(!ok("seat_front_top", 1.45));
}
