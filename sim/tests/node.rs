//! The sim's process loop over real iceoryx2 services (in a thread of the test process, with
//! its own instance prefix): it publishes state, follows commands, and drops invalid ones.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use ipc_types::{
    open_service, JointCommand, JointState, MessagePublisher, MessageSubscriber, ServiceNames,
};
use model::scene::Scene;
use sim::node::{run, NodeConfig};
use sim::{Sim, SimConfig, SimSetup};

#[test]
fn publishes_state_follows_commands_and_counts_invalid_ones() {
    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets");
    let scene = Scene::from_file(assets.join("scene.toml")).unwrap();
    let setup = SimSetup::from_scene(&scene).unwrap();
    let joint = setup.arms()[0].joint_variables()[0];
    let sim = Sim::new(setup, SimConfig::default(), &[], 0.0).unwrap();
    let instance = format!("simtest_{}", std::process::id());
    let config = NodeConfig {
        instance: instance.clone(),
        period: 0.001,
        duration: Some(1.5),
    };
    let world = std::thread::spawn(move || run(sim, &config).map_err(|e| e.to_string()));

    let names = ServiceNames::new(&instance).unwrap();
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let mut state =
        MessageSubscriber::new(&open_service::<_, JointState>(&node, &names).unwrap()).unwrap();
    let mut cmd =
        MessagePublisher::new(&open_service::<_, JointCommand>(&node, &names).unwrap()).unwrap();

    let mut first: Option<JointState> = None;
    let mut last: Option<JointState> = None;
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(20) {
        while let Ok(Some(s)) = state.receive() {
            let s = *s.payload();
            if first.is_none() {
                first = Some(s);
            }
            last = Some(s);
        }
        if let Some(f) = first {
            let mut q = f.positions().to_vec();
            q[joint] += 0.2;
            let z = vec![0.0; q.len()];
            cmd.send_copy(&JointCommand::from_slices(0.0, &q, &z, &z).unwrap())
                .unwrap();
            // An invalid one: sent raw, past the sender-side validation.
            let mut bad = JointCommand::from_slices(0.0, &q, &z, &z).unwrap();
            bad.positions[0] = f64::NAN;
            let sample = cmd.raw().loan_uninit().unwrap().write_payload(bad);
            sample.send().unwrap();
        }
        if world.is_finished() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let report = world.join().unwrap().unwrap();
    let (first, last) = (first.expect("state arrived"), last.unwrap());
    assert_eq!(first.len(), 19, "every robot variable");
    assert!(
        (last.positions()[joint] - first.positions()[joint] - 0.2).abs() < 1e-3,
        "the joint followed the command"
    );
    assert!(report.rejected >= 1, "{report:?}");
    assert!(report.cycles >= 1400, "{report:?}");
}
