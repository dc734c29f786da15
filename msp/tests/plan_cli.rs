//! `msp plan` as a user meets it: the fold plans with a mid-motion regrasp, `--paths` carries
//! the joint paths, a grasp set that cannot reach the goal gives `found: false` with the reason
//! and exit code 1, and bad input (a goal off the chair's limits, a broken input file) gives
//! exit code 2 (never a panic).

mod common;

use common::*;

#[test]
fn fold_plans_with_a_regrasp_and_validates() {
    for search in ["astar", "bfs"] {
        let o = msp(&[
            "plan",
            "--scenario",
            "fold",
            "--search",
            search,
            "--json",
            "--validate",
        ]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let v = json(&o);
        assert_eq!(v["found"], true);
        assert_eq!(v["search"], search);
        assert!(v["regrasps_mid_motion"].as_u64().unwrap() >= 1);
        assert_eq!(v["validation"]["valid"], true);
        let steps = v["steps"].as_array().unwrap();
        assert_eq!(steps.len(), 6);
        let kinds: Vec<&str> = steps.iter().map(|s| s["kind"].as_str().unwrap()).collect();
        assert!(kinds.contains(&"move_chair") && kinds.contains(&"release"));
        for s in steps {
            assert!(s["path_len"].as_u64().unwrap() >= 1);
            assert!(s.get("path").is_none(), "paths only with --paths");
        }
        assert!(v["plan_ms"].as_f64().unwrap() > 0.0);
        assert!(v["expanded"].as_u64().unwrap() > 0);
    }
}

#[test]
fn paths_carry_joint_names_once_and_one_row_per_point() {
    let o = msp(&["plan", "--scenario", "unfold", "--json", "--paths"]);
    assert_eq!(o.status.code(), Some(0));
    let v = json(&o);
    let names = v["joint_names"].as_array().unwrap();
    assert_eq!(names.len(), 15);
    assert_eq!(names[14], "seat_joint");
    for s in v["steps"].as_array().unwrap() {
        let rows = s["path"].as_array().unwrap();
        assert_eq!(rows.len() as u64, s["path_len"].as_u64().unwrap());
        assert!(rows.iter().all(|r| r.as_array().unwrap().len() == 15));
    }
}

#[test]
fn goal_outside_the_range_is_bad_input_with_exit_2() {
    // README's rule: a value off its limits is bad input (exit 2), not "no plan" (exit 1).
    let o = msp(&["plan", "--from", "0", "--to", "2.0", "--json"]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("--to 2 rad is outside the seat_joint range [0, 1.5]"),
        "{err}"
    );
    assert!(o.stdout.is_empty(), "no report for bad input");
    let o = msp(&["plan", "--from", "-0.5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--from -0.5 rad is outside"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_grasp_set_that_cannot_fold_is_found_false_and_exit_1() {
    // only the grasps from above: nothing reaches the seat at the folded angle
    let text = std::fs::read_to_string(root().join("assets/chair_grasps.toml")).unwrap();
    let mut kept = String::new();
    for block in text.split("[[grasp]]").skip(1) {
        if !block.contains("bottom") {
            kept.push_str("[[grasp]]");
            kept.push_str(block);
        }
    }
    let dir = std::env::temp_dir().join(format!("msp-plan-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("no_bottom.toml");
    std::fs::write(&p, kept).unwrap();
    let o = msp(&["plan", "--json", "--grasps", p.to_str().unwrap()]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v = json(&o);
    assert_eq!(v["found"], false);
    assert!(v["reason"].as_str().unwrap().contains("cannot do it"));
    // The reason goes to stderr too, also when the report is JSON.
    assert!(stderr(&o).contains("cannot do it"), "{}", stderr(&o));
    assert!(v["stats"]["counters"]["ik_calls"].as_u64().unwrap() > 0);
}

#[test]
fn broken_input_is_an_error_with_exit_2() {
    let o = msp(&["plan", "--grasps", "does/not/exist.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("exist.toml"));
}
