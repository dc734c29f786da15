//! The `sim` binary as a process: it publishes joint state on its instance's services, stops
//! on SIGTERM with its report line, ends by itself after `--duration`, and refuses bad flags
//! with exit code 2 and a message naming the flag.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use ipc_types::{open_service, JointState, MessageSubscriber, ServiceNames};

const BIN: &str = env!("CARGO_BIN_EXE_sim");

fn instance(test: &str) -> String {
    format!("simbin_{}_{test}", std::process::id())
}

fn report(stdout: &str) -> serde_json::Value {
    let line = stdout.lines().last().expect("a report line");
    serde_json::from_str(line).expect("the report line is JSON")
}

#[test]
fn publishes_joint_state_and_stops_on_sigterm_with_its_report() {
    let inst = instance("sigterm");
    let child =
        ipc_types::process::spawn_reporting(BIN, &["--instance", &inst, "--period", "0.002"])
            .unwrap();
    let names = ServiceNames::new(&inst).unwrap();
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let mut sub =
        MessageSubscriber::new(&open_service::<_, JointState>(&node, &names).unwrap()).unwrap();
    let t0 = Instant::now();
    let mut got = None;
    while got.is_none() && t0.elapsed() < Duration::from_secs(30) {
        if let Ok(Some(s)) = sub.receive() {
            got = Some(*s.payload());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let js = got.expect("the sim publishes joint state");
    assert_eq!(js.len(), 19, "every robot variable");
    let (status, out) = ipc_types::process::terminate_and_collect(child).unwrap();
    assert_eq!(status.code(), Some(0), "a clean stop: {out}");
    let r = report(&out);
    assert_eq!(r["process"], "sim");
    assert!(r["cycles"].as_u64().unwrap() >= 1, "{r}");
    assert_eq!(
        r["chair_angle"].as_f64(),
        Some(0.0),
        "nobody moved the chair: {r}"
    );
}

#[test]
fn runs_for_its_duration_with_faults_and_reports() {
    let out = Command::new(BIN)
        .args([
            "--instance",
            &instance("duration"),
            "--duration",
            "0.5",
            "--period",
            "0.005",
            "--angle",
            "0.3",
            "--fault",
            "bump@0.2:10",
        ])
        .stderr(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let r = report(&String::from_utf8(out.stdout).unwrap());
    assert_eq!(r["cycles"], 100, "{r}");
    assert_eq!(r["events"]["bumped"], 1, "{r}");
    let angle = r["chair_angle"].as_f64().unwrap();
    assert!((angle - (0.3 + 10f64.to_radians())).abs() < 1e-9, "{r}");
    // the knock, reported: nothing in its way with the arms at rest
    let knock = &r["knocks"][0];
    let knocked_to = knock["knocked_to_deg"].as_f64().unwrap();
    assert!(
        (knocked_to - (0.3f64.to_degrees() + 10.0)).abs() < 1e-9,
        "{r}"
    );
    assert_eq!(knock["to_deg"], knock["knocked_to_deg"], "{r}");
    assert!(knock["stopped_by"].is_null(), "{r}");
    // no arm moved: nothing pushed or jammed, and the report says so
    assert_eq!(r["pushes"], serde_json::json!([]), "{r}");
    assert_eq!(r["jams"], serde_json::json!([]), "{r}");
    assert_eq!(
        (&r["events"]["pushed"], &r["events"]["jammed"]),
        (&0.into(), &0.into()),
        "{r}"
    );
}

#[test]
fn bad_flags_exit_2_naming_the_flag() {
    let cases: &[(&[&str], &str)] = &[
        (&["--period", "0"], "--period"),
        (&["--duration", "-1"], "--duration"),
        (&["--fault", "melt@1"], "--fault"),
        (&["--fault", "block@1:nose"], "--fault"),
        (&["--angle", "9"], "--angle"),
        (&["--scene", "/nonexistent/scene.toml"], "--scene"),
        (&["--seed", "x"], "--seed"),
        (
            &["--record", "/nonexistent/dir/sim.jsonl"],
            "/nonexistent/dir/sim.jsonl",
        ),
    ];
    ipc_types::process::check_flag_errors(BIN, &instance("bad"), cases)
        .unwrap_or_else(|e| panic!("{e}"));
    let out = Command::new(BIN)
        .args(["--instance", "iox2_reserved", "--duration", "0.01"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8(out.stderr)
        .unwrap()
        .contains("--instance"));
}
