//! `msp plan --start-joints ... --start-grasps ...`: replanning from the middle of a plan from
//! the command line. The state after step 3 of the fold (joints and grasps as `msp plan --json
//! --paths` prints them) plans to the end of the fold; unknown joints, values off their limits,
//! unknown grasps and grasps the given joints do not hold are bad input (exit 2).

mod common;

use common::*;
use serde_json::Value;

/// The fold's plan with its paths.
fn fold() -> Value {
    let o = msp(&["plan", "--scenario", "fold", "--json", "--paths"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    json(&o)
}

/// `NAME=VALUE,...` for the last row of step `k` (0-based) of a plan printed with `--paths`.
fn joints_after(plan: &Value, k: usize) -> String {
    let names = plan["joint_names"].as_array().unwrap();
    let row = plan["steps"][k]["path"].as_array().unwrap().last().unwrap();
    names
        .iter()
        .zip(row.as_array().unwrap())
        .map(|(n, v)| format!("{}={}", n.as_str().unwrap(), v))
        .collect::<Vec<_>>()
        .join(",")
}

#[test]
fn planning_from_the_state_after_step_3_finishes_the_fold() {
    let plan = fold();
    let steps = plan["steps"].as_array().unwrap();
    assert_eq!(steps[2]["kind"], "move_chair", "step 3 moves the chair");
    let joints = joints_after(&plan, 2);
    let grasps = format!(
        "left={},right={}",
        steps[0]["grasp"].as_str().unwrap(),
        steps[1]["grasp"].as_str().unwrap()
    );
    assert_eq!(steps[0]["arm"], "left");
    assert_eq!(steps[1]["arm"], "right");
    let o = msp(&[
        "plan",
        "--start-joints",
        &joints,
        "--start-grasps",
        &grasps,
        "--json",
        "--validate",
        "--paths",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v = json(&o);
    assert_eq!(v["found"], true);
    assert_eq!(v["validation"]["valid"], true, "{}", v["validation"]);
    let mid = steps[2]["chair_to"].as_f64().unwrap();
    assert_eq!(
        v["from"].as_f64().unwrap(),
        mid,
        "starts where step 3 ended"
    );
    assert_eq!(v["to"].as_f64().unwrap(), plan["to"].as_f64().unwrap());
    let rest = v["steps"].as_array().unwrap();
    // The rest of the fold: fewer steps than from the start, ending with the chair folded,
    // and never grasping with the left arm, which holds the back already.
    assert!(rest.len() < steps.len(), "{} steps", rest.len());
    let last = rest.last().unwrap();
    assert_eq!(last["kind"], "move_chair");
    assert_eq!(last["chair_to"], plan["to"]);
    assert!(rest
        .iter()
        .all(|s| !(s["kind"] == "grasp" && s["arm"] == "left")));
    // The first step starts from the given joints.
    let first = v["steps"][0]["path"][0].as_array().unwrap();
    let given = plan["steps"][2]["path"].as_array().unwrap().last().unwrap();
    assert_eq!(first, given.as_array().unwrap());
}

#[test]
fn start_state_errors_name_the_problem() {
    let plan = fold();
    let joints = joints_after(&plan, 2);
    let good_grasps = "left=back_top_front_center,right=seat_front_top_center";
    let simple: [(&str, &str, &[&str]); 7] = [
        (
            "--start-joints",
            "l_elbow_flexx_joint=0.1",
            &["l_elbow_flexx_joint", "not a joint"],
        ),
        (
            "--start-joints",
            "head_pan_joint=0.1",
            &["head_pan_joint", "not an arm joint"],
        ),
        (
            "--start-joints",
            "l_elbow_flex_joint=0.5",
            &["l_elbow_flex_joint", "0.5", "limits"],
        ),
        (
            "--start-joints",
            "l_forearm_roll_joint=1e300",
            &["l_forearm_roll_joint", "1e300", "rad"],
        ),
        (
            "--start-joints",
            "l_elbow_flex_joint=abc",
            &["l_elbow_flex_joint", "abc"],
        ),
        ("--start-grasps", "left=no_such_grasp", &["no_such_grasp"]),
        (
            "--start-grasps",
            "middle=back_top_front_center",
            &["middle"],
        ),
    ];
    for (flag, value, names) in simple {
        bad_input(&["plan", flag, value], &[&[flag], names].concat());
    }
    // The rest posture does not hold the back.
    bad_input(
        &["plan", "--start-grasps", "left=back_top_front_center"],
        &[
            "--start-grasps",
            "left arm does not hold",
            "back_top_front_center",
            "tolerance",
        ],
    );
    // The joints after step 3 hold the back and the seat top, not the seat from below.
    bad_input(
        &[
            "plan",
            "--start-joints",
            &joints,
            "--start-grasps",
            "left=back_top_front_center,right=seat_front_bottom_center",
        ],
        &["right arm does not hold", "seat_front_bottom_center"],
    );
    // The same arm joints at another chair angle do not hold the seat.
    let arms_only: String = joints
        .split(',')
        .filter(|j| !j.starts_with("seat_joint="))
        .collect::<Vec<_>>()
        .join(",");
    bad_input(
        &[
            "plan",
            "--from",
            "0.2",
            "--start-joints",
            &arms_only,
            "--start-grasps",
            good_grasps,
        ],
        &["right arm does not hold", "seat_front_top_center", "0.200"],
    );
    bad_input(
        &[
            "plan",
            "--from",
            "0.2",
            "--start-joints",
            &joints,
            "--start-grasps",
            good_grasps,
        ],
        &["--from", "disagree"],
    );
}
