//! The `planner` binary as a process: it answers every request on its instance's services,
//! with a plan (the fold from the rest posture), again faster from its kept domain (warm
//! start, reported), and with `InvalidRequest` for a request it cannot plan; it stops on
//! SIGTERM with its report line.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use ipc_types::{
    open_event_service, open_service, GripperReading, GripperState, JointState, MessagePublisher,
    MessageSubscriber, Plan, PlanRequest, PlanStatus, ServiceNames, Topic, NO_GRASP,
};
use planner::chair::{ChairSetup, SetupPaths};

const BIN: &str = env!("CARGO_BIN_EXE_planner");

fn fold_request(setup: &ChairSetup, id: u64) -> PlanRequest {
    let robot = &setup.robot;
    let mut q = setup.base_configuration();
    for (arm, tip) in ["l_gripper_tool_frame", "r_gripper_tool_frame"]
        .iter()
        .enumerate()
    {
        let chain = robot.chain("torso_lift_link", tip).unwrap();
        for (k, &v) in chain.variable_indices().iter().enumerate() {
            q[v] = setup.rest[arm][k];
        }
    }
    let js = JointState::from_slice(0.0, &q, &vec![0.0; q.len()]).unwrap();
    let open = GripperReading {
        opening: 0.08,
        ..GripperReading::default()
    };
    let gs = GripperState::from_slice(0.0, &[open, open]).unwrap();
    let chair = planner::node::fresh_chair_estimate(&setup.chair_pose, 0.0, 0.0);
    let folded = setup.chair.variables()[0].limits.upper;
    PlanRequest::new(0.0, id, folded, js, gs, chair, &[NO_GRASP, NO_GRASP]).unwrap()
}

fn wait_plan(sub: &mut MessageSubscriber<ipc::Service, Plan>, id: u64) -> Box<Plan> {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(120) {
        if let Ok(Some(s)) = sub.receive() {
            if s.payload().request_id == id {
                return ipc_types::Message::boxed_copy(s.payload());
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("no answer to request {id}");
}

#[test]
fn answers_every_request_warm_after_the_first_and_reports() {
    let instance = format!("plantest_{}", std::process::id());
    let child = ipc_types::process::spawn_reporting(BIN, &["--instance", &instance]).unwrap();
    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets");
    let setup = ChairSetup::load(&SetupPaths {
        scene: assets.join("scene.toml"),
        ..SetupPaths::default()
    })
    .unwrap();

    let names = ServiceNames::new(&instance).unwrap();
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let request_service = open_service::<_, PlanRequest>(&node, &names).unwrap();
    let mut requests = MessagePublisher::with_notifier(
        &request_service,
        &open_event_service(&node, &names, Topic::PlanRequest).unwrap(),
    )
    .unwrap();
    // requests have no history: send once the planner subscribes (after building its domain)
    let t0 = Instant::now();
    while request_service.dynamic_config().number_of_subscribers() == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the planner never subscribed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut plans =
        MessageSubscriber::new(&open_service::<_, Plan>(&node, &names).unwrap()).unwrap();

    let first = fold_request(&setup, 1);
    requests.send_copy(&first).unwrap();
    let p1 = wait_plan(&mut plans, 1);
    assert_eq!(p1.status(), Some(PlanStatus::Ok));
    assert!(p1.steps().len() >= 4, "{} steps", p1.steps().len());

    requests.send_copy(&fold_request(&setup, 2)).unwrap();
    let p2 = wait_plan(&mut plans, 2);
    assert_eq!(p2.status(), Some(PlanStatus::Ok));

    let mut bad = fold_request(&setup, 3);
    bad.stance[0] = 999;
    requests.send_copy(&bad).unwrap();
    let p3 = wait_plan(&mut plans, 3);
    assert_eq!(p3.status(), Some(PlanStatus::InvalidRequest));
    assert!(p3.steps().is_empty());

    let (status, out) = ipc_types::process::terminate_and_collect(child).unwrap();
    assert_eq!(status.code(), Some(0), "{out}");
    let r: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    assert_eq!(r["process"], "planner");
    assert_eq!(r["answered"], 3, "{r}");
    assert_eq!(r["plans_found"], 2, "{r}");
    let reqs = r["requests"].as_array().unwrap();
    assert_eq!(reqs[0]["reused"]["domain_kept"], false, "{r}");
    assert_eq!(reqs[1]["reused"]["domain_kept"], true, "{r}");
    assert!(
        reqs[1]["reused"]["ik_cache_hits"].as_u64().unwrap() > 0,
        "the second request reuses the first one's IK: {r}"
    );
    // the same start again: the kept plan is joined at its first step, whole
    assert_eq!(reqs[0]["reused"]["plan_reused"], false, "{r}");
    assert_eq!(reqs[1]["reused"]["plan_reused"], true, "{r}");
    assert_eq!(reqs[1]["reused"]["joined_step"], 0, "{r}");
    assert_eq!(reqs[1]["reused"]["steps_reused"], reqs[0]["steps"], "{r}");
    assert_eq!(r["plans_reused"], 1, "{r}");
    assert!(
        reqs[1]["reused"]["ik_calls"].as_u64().unwrap()
            < reqs[0]["reused"]["ik_calls"].as_u64().unwrap(),
        "{r}"
    );
    assert_eq!(reqs[2]["status"], "invalid_request", "{r}");
    assert!(
        reqs[2]["reason"].as_str().unwrap().contains("grasp 999"),
        "{r}"
    );
}

#[test]
fn bad_flags_exit_2_naming_the_flag() {
    let cases: &[(&[&str], &str)] = &[
        (&["--time-limit", "0"], "--time-limit"),
        (&["--threads", "0"], "--threads"),
        (&["--search", "dfs"], "--search"),
        (&["--scene", "/nonexistent.toml"], "--scene"),
    ];
    ipc_types::process::check_flag_errors(BIN, &format!("planbad_{}", std::process::id()), cases)
        .unwrap_or_else(|e| panic!("{e}"));
}
