//! The `estimator` binary as a process: it sleeps on its WaitSet, turns the simulator's camera
//! frames (the `sim` library publishing on this test's own instance) into chair estimates
//! that match the simulated chair, publishes a stale-flagged estimate on its timer when frames
//! stop, rejects and counts an invalid frame, and stops on SIGTERM with its report line.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use ipc_types::{
    open_event_service, open_service, ChairEstimate, MessagePublisher, MessageSubscriber,
    ServiceNames, TagDetections, Topic,
};
use model::scene::Scene;
use sim::{Sim, SimConfig, SimSetup};

const BIN: &str = env!("CARGO_BIN_EXE_estimator");

fn newest(sub: &mut MessageSubscriber<ipc::Service, ChairEstimate>) -> Option<ChairEstimate> {
    let mut last = None;
    while let Ok(Some(s)) = sub.receive() {
        last = Some(*s.payload());
    }
    last
}

#[test]
fn estimates_the_simulated_chair_goes_stale_without_frames_and_reports() {
    let instance = format!("esttest_{}", std::process::id());
    let child =
        ipc_types::process::spawn_reporting(BIN, &["--instance", &instance, "--tick", "0.05"])
            .unwrap();

    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets");
    let scene = Scene::from_file(assets.join("scene.toml")).unwrap();
    let truth = 0.6;
    let mut world = Sim::new(
        SimSetup::from_scene(&scene).unwrap(),
        SimConfig::default(),
        &[],
        truth,
    )
    .unwrap();

    let names = ServiceNames::new(&instance).unwrap();
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let mut camera = MessagePublisher::with_notifier(
        &open_service::<_, TagDetections>(&node, &names).unwrap(),
        &open_event_service(&node, &names, Topic::TagDetections).unwrap(),
    )
    .unwrap();
    let mut est =
        MessageSubscriber::new(&open_service::<_, ChairEstimate>(&node, &names).unwrap()).unwrap();

    // wait until the process is up: its timer publishes (stale) estimates
    let t0 = Instant::now();
    let mut first = None;
    while first.is_none() && t0.elapsed() < Duration::from_secs(30) {
        first = newest(&mut est);
        std::thread::sleep(Duration::from_millis(10));
    }
    let first = first.expect("the estimator publishes on its timer");
    assert!(first.is_stale(), "no frame yet: {first:?}");

    // one second of camera frames at 30 Hz, in real time
    let mut sent = 0;
    let mut fresh = None;
    while world.time() < 1.0 {
        world.step(0.01);
        if let Some(frame) = world.camera_frame() {
            camera.send_copy(&frame).unwrap();
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(10));
        if let Some(e) = newest(&mut est) {
            if !e.is_stale() {
                fresh = Some(e);
            }
        }
    }
    // an invalid frame, sent raw past the sender-side validation
    let mut bad = TagDetections::new(world.time(), 0);
    bad.count = 1_000;
    let sample = camera.raw().loan_uninit().unwrap().write_payload(bad);
    sample.send().unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let fresh = fresh.expect("fresh estimates while frames come");
    assert!(
        (fresh.angle - truth).abs() < 1f64.to_radians(),
        "estimated {} rad, the chair is at {truth} rad",
        fresh.angle
    );
    assert!(fresh.confidence > 0.0 && fresh.tags_used >= 3, "{fresh:?}");
    let pos = fresh.base_position;
    let want = scene.chair.pose.translation.vector;
    assert!(
        ((pos[0] - want.x).powi(2) + (pos[1] - want.y).powi(2) + (pos[2] - want.z).powi(2)).sqrt()
            < 0.02,
        "base at {pos:?}, the scene has it at {want:?}"
    );

    // no frames for longer than the filter's staleness limit (0.5 s): the timer shows it
    std::thread::sleep(Duration::from_millis(800));
    let late = newest(&mut est).expect("the timer keeps publishing");
    assert!(late.is_stale() && late.age > 0.5, "{late:?}");

    let (status, out) = ipc_types::process::terminate_and_collect(child).unwrap();
    assert_eq!(status.code(), Some(0), "{out}");
    let r: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    assert_eq!(r["process"], "estimator");
    assert_eq!(r["frames"], sent, "{r}");
    assert_eq!(r["rejected_messages"], 1, "{r}");
    assert!(r["stale_ticks"].as_u64().unwrap() >= 2, "{r}");
    assert!(r["estimates"].as_u64().unwrap() >= sent, "{r}");
}

#[test]
fn bad_flags_exit_2_naming_the_flag() {
    let cases: &[(&[&str], &str)] = &[
        (&["--tick", "0"], "--tick"),
        (&["--duration", "-3"], "--duration"),
        (&["--scene", "/nonexistent.toml"], "--scene"),
    ];
    ipc_types::process::check_flag_errors(BIN, &format!("estbad_{}", std::process::id()), cases)
        .unwrap_or_else(|e| panic!("{e}"));
}
