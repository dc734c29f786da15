//! Hostile input through the command line, as a new user's trial found it: each is a clear
//! error (exit code 2, one `error:` line naming the problem and the field), never a crash
//! (exit 134 from a stack overflow, a panic) and never accepted silently.

mod common;

use common::*;

/// A URDF whose elements nest `depth` levels deep.
fn deep_urdf(depth: usize) -> String {
    format!(
        "<robot name=\"deep\">\n<link name=\"a\"/>\n{}{}\n</robot>\n",
        "<x>".repeat(depth),
        "</x>".repeat(depth)
    )
}

/// `msp urdf ik` of the PR2's left tool frame to `target`.
fn ik_args(target: &str) -> Vec<&str> {
    vec![
        "urdf",
        "ik",
        "assets/pr2.urdf",
        "--tip",
        "l_gripper_tool_frame",
        "--target",
        target,
    ]
}

#[test]
fn a_urdf_nested_20000_levels_deep_is_refused_everywhere_it_is_read() {
    let p = write_temp("deep.urdf", &deep_urdf(20_000));
    let p = p.to_str().unwrap();
    bad_input(&["urdf", "check", p], &["deep.urdf", "levels deep"]);
    bad_input(&["urdf", "fk", p, "--tip", "a"], &["levels deep"]);
    bad_input(&["plan", "--robot", p], &["deep.urdf", "levels deep"]);
    bad_input(&["plan", "--object", p], &["deep.urdf", "levels deep"]);
    bad_input(
        &[
            "estimate",
            "--chair",
            p,
            "--observations",
            "assets/examples/observations_static.json",
        ],
        &["deep.urdf", "levels deep"],
    );
    let o = msp(&["urdf", "check", p, "--json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(json(&o)["problems"].to_string().contains("levels deep"));
}

#[test]
fn a_kinematic_chain_20000_links_long_is_checked_without_a_crash() {
    let mut text = String::from("<robot name=\"long\">\n<link name=\"l0\"/>\n");
    for i in 1..=20_000 {
        text.push_str(&format!(
            "<link name=\"l{i}\"/><joint name=\"j{i}\" type=\"fixed\"><parent link=\"l{}\"/><child link=\"l{i}\"/></joint>\n",
            i - 1
        ));
    }
    text.push_str("</robot>\n");
    let p = write_temp("long.urdf", &text);
    let o = msp(&["urdf", "check", p.to_str().unwrap()]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(out.contains("20001 links") && out.contains("[depth 19999] `- j20000"));
    assert!(
        out.len() < 5_000_000,
        "indentation is capped: {} bytes",
        out.len()
    );
}

#[test]
fn huge_finite_values_in_files_are_refused_with_the_range_named() {
    let grasps = std::fs::read_to_string(root().join("assets/chair_grasps.toml")).unwrap();
    let (head, tail) = grasps.split_once("xyz = [").unwrap();
    let far = format!("{head}xyz = [1e308, {}", tail.split_once(',').unwrap().1);
    let g = write_temp("far_grasp.toml", &far);
    let err = bad_input(
        &["plan", "--grasps", g.to_str().unwrap()],
        &["far_grasp.toml", "xyz", "1e308", "[-100, 100] m"],
    );
    assert!(err.len() < 400, "numbers print compactly: {err}");

    let scene = std::fs::read_to_string(root().join("assets/scene.toml")).unwrap();
    let spun = scene.replace(
        "rpy = [0.0, 0.0, 3.141592653589793] }",
        "rpy = [0.0, 0.0, 1e300] }",
    );
    assert_ne!(spun, scene, "the chair pose line is in the scene");
    // Beside the original, so its relative model paths resolve.
    let s = root().join(format!("assets/spun_scene_{}.toml", std::process::id()));
    std::fs::write(&s, spun).unwrap();
    let err = bad_input(
        &["plan", "--scene", s.to_str().unwrap()],
        &["chair.pose.rpy", "1e300", "rad"],
    );
    std::fs::remove_file(&s).unwrap();
    assert!(err.len() < 400, "numbers print compactly: {err}");
}

#[test]
fn huge_values_on_the_command_line_are_refused_compactly() {
    let err = bad_input(
        &["plan", "--from", "1e308"],
        &["--from", "1e308", "seat_joint"],
    );
    assert!(err.len() < 300, "{err}");
    let err = bad_input(&["plan", "--to", "-1e300"], &["--to", "-1e300"]);
    assert!(err.len() < 300, "{err}");
    bad_input(&ik_args("1e308 0 0 1 0 0 0"), &["target position", "1e308"]);
    let mut seeded = ik_args("0.5 0.2 1.0 1 0 0 0");
    seeded.extend(["--seed", "l_elbow_flex_joint=1e308"]);
    bad_input(
        &seeded,
        &["--seed", "l_elbow_flex_joint", "1e308", "limits"],
    );
    for (joints, names) in [
        (
            "l_forearm_roll_joint=1e300",
            ["--joints", "l_forearm_roll_joint", "continuous", "1e300"],
        ),
        (
            "l_elbow_flex_joint=1e308",
            ["--joints", "l_elbow_flex_joint", "1e308", "limits"],
        ),
    ] {
        let fk = [
            "urdf",
            "fk",
            "assets/pr2.urdf",
            "--tip",
            "l_gripper_tool_frame",
            "--joints",
            joints,
        ];
        let err = bad_input(&fk, &names);
        assert!(err.len() < 300, "{err}");
    }
}

#[test]
fn errors_are_printed_once() {
    let err = bad_input(
        &["plan", "--grasps", "does/not/exist.toml"],
        &["exist.toml"],
    );
    assert_eq!(err.matches("exist.toml").count(), 1, "{err}");
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    let err = bad_input(&["urdf", "check", "does/not/exist.urdf"], &["exist.urdf"]);
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    let bad = write_temp("broken.urdf", "<robot name=\"r\"><link name=\"a\">");
    let err = bad_input(
        &["urdf", "check", bad.to_str().unwrap()],
        &["broken.urdf", "malformed URDF"],
    );
    assert_eq!(err.matches("malformed URDF").count(), 1, "{err}");
}

#[test]
fn ik_without_a_solution_says_why_on_stderr() {
    // A pose out of reach: exit 1 and the reason on stderr, also when the report is JSON.
    for extra in [None, Some("--json")] {
        let mut args = ik_args("5 0 0 1 0 0 0");
        args.extend(extra);
        let o = msp(&args);
        assert_eq!(o.status.code(), Some(1));
        assert!(stderr(&o).contains("no solution"), "{}", stderr(&o));
    }
}

#[test]
fn zero_counts_are_refused_with_the_flag_named() {
    for flag in ["--samples", "--threads", "--angles"] {
        let o = msp(&["plan", flag, "0"]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{flag}: {err}");
        assert!(
            err.contains(flag) && err.contains("at least 1"),
            "{flag}: {err}"
        );
    }
    for args in [
        ["bench", "estimate", "--samples"],
        ["bench", "plan", "--runs"],
        ["bench", "fk", "--states"],
        ["bench", "ik", "--targets"],
    ] {
        let o = msp(&[args[0], args[1], args[2], "0"]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(args[2]) && err.contains("at least 1"),
            "{args:?}: {err}"
        );
    }
}
