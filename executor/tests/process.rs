//! The `executor` binary as a process, against the simulator (the `sim` library's process
//! loop in a thread of this test) and a stand-in planner that takes the request and dies: the
//! executor asks for a plan once it has joint state, a fresh chair estimate and a planner,
//! notices that the planner is gone (or silent past its plan timeout), faults with the arms
//! at rest, and exits 1 with its report.

mod common;

use std::process::Child;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use ipc_types::{
    open_service, ChairEstimate, GripperCommand, MessagePublisher, MessageSubscriber, Plan,
    PlanRequest, ServiceNames,
};
use model::scene::Scene;

const BIN: &str = env!("CARGO_BIN_EXE_executor");

/// The simulator's process loop in a thread (10 s) under `instance`, and a fresh estimate of
/// the chair where the scene puts it, as the estimator would publish it.
fn world(instance: &str) -> (JoinHandle<Result<(), String>>, ChairEstimate) {
    let scene = Scene::from_file(common::assets().join("scene.toml")).unwrap();
    let world = common::sim_loop(&scene, &[], instance, 0.002, 10.0);
    (world, common::fresh_estimate(&scene))
}

/// The executor binary under `instance`, folding, with `plan_timeout` (s).
fn executor(instance: &str, plan_timeout: &str) -> Child {
    ipc_types::process::spawn_reporting(
        BIN,
        &[
            "--instance",
            instance,
            "--goal",
            "fold",
            "--plan-timeout",
            plan_timeout,
            "--startup-timeout",
            "30",
        ],
    )
    .unwrap()
}

/// A stand-in planner: subscribed to the requests, then publishing plans (the planner
/// process's order), answering nothing.
struct StandIn {
    requests: MessageSubscriber<ipc::Service, PlanRequest>,
    _plans: MessagePublisher<ipc::Service, Plan>,
}

impl StandIn {
    fn new(node: &Node<ipc::Service>, names: &ServiceNames) -> StandIn {
        let requests =
            MessageSubscriber::new(&open_service::<_, PlanRequest>(node, names).unwrap()).unwrap();
        let plans = MessagePublisher::new(&open_service::<_, Plan>(node, names).unwrap()).unwrap();
        StandIn {
            requests,
            _plans: plans,
        }
    }
}

/// The executor's report: the last line of its standard output, after it exits 1.
fn fault_report(child: Child) -> serde_json::Value {
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(1), "a fault exits 1");
    serde_json::from_str(
        String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .last()
            .unwrap(),
    )
    .unwrap()
}

/// Runs the executor against the simulator and a stand-in planner that takes the first
/// request and then dies (`dies`) or stays subscribed without answering. Returns the
/// executor's report and how long it took to exit after the request.
fn against_stand_in_planner(dies: bool, plan_timeout: &str) -> (serde_json::Value, Duration) {
    let instance = format!("exectest_{}_{dies}", std::process::id());
    let (world, fresh) = world(&instance);
    let names = ServiceNames::new(&instance).unwrap();
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let mut estimate =
        MessagePublisher::new(&open_service::<_, ChairEstimate>(&node, &names).unwrap()).unwrap();
    let mut planner = Some(StandIn::new(&node, &names));
    let mut grips =
        MessageSubscriber::new(&open_service::<_, GripperCommand>(&node, &names).unwrap()).unwrap();
    let child = executor(&instance, plan_timeout);
    let t0 = Instant::now();
    let mut request = None;
    let mut grip = None;
    while request.is_none() && t0.elapsed() < Duration::from_secs(30) {
        estimate.send_copy(&fresh).unwrap();
        if let Some(Ok(Some(s))) = planner.as_mut().map(|p| p.requests.receive()) {
            request = Some(*s.payload());
        }
        while let Some(s) = grips.receive().unwrap() {
            grip = Some(*s.payload());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let request = request.expect("the executor asks for a plan");
    // both grippers free: commanded open to the scene's opening, where the planner and its
    // validator check a free hand's fingers (an opening of the executor's own left the
    // simulated fingers 5 mm less open than certified, and one touched the chair's back)
    let grip = grip.expect("the executor commands the grippers");
    let scene = Scene::from_file(common::assets().join("scene.toml")).unwrap();
    assert_eq!(grip.grippers().len(), scene.robot.arms.len());
    for (s, arm) in grip.grippers().iter().zip(&scene.robot.arms) {
        assert_eq!(s.opening, arm.max_opening, "{} gripper", arm.name);
    }
    assert_eq!(request.request_id, 1);
    assert_eq!(request.stance(), &[ipc_types::NO_GRASP; 2]);
    assert!(!request.chair.is_stale());
    if dies {
        planner = None;
    }
    let t1 = Instant::now();
    let r = fault_report(child);
    let waited = t1.elapsed();
    drop(planner);
    assert_eq!(r["process"], "executor");
    assert_eq!(r["outcome"], "fault", "{r}");
    assert_eq!(r["plans_requested"], 1, "{r}");
    world.join().unwrap().unwrap();
    (r, waited)
}

/// A subscriber to the requests that publishes no plans (a logger, a test's watcher) is not a
/// planner: requests have no history, so one sent while only it listens never reaches the
/// planner that comes up later, and the plan timeout ends the run in a fault (two of five
/// closed-loop bump runs under load did so, the test's request watcher subscribed before the
/// planner). The executor sends its first request only once a process both subscribes to the
/// requests and publishes plans, and that planner gets it.
#[test]
fn the_first_request_waits_for_a_planner_not_for_any_subscriber() {
    let instance = format!("exectest_{}_watcher", std::process::id());
    let (world, fresh) = world(&instance);
    let names = ServiceNames::new(&instance).unwrap();
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let mut estimate =
        MessagePublisher::new(&open_service::<_, ChairEstimate>(&node, &names).unwrap()).unwrap();
    let mut watcher =
        MessageSubscriber::new(&open_service::<_, PlanRequest>(&node, &names).unwrap()).unwrap();
    let child = executor(&instance, "20");
    // joint state, fresh estimates and a request subscriber, for 2 s: no request
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(2) {
        estimate.send_copy(&fresh).unwrap();
        assert!(
            watcher.receive().unwrap().is_none(),
            "a request went out with no planner there"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut planner = StandIn::new(&node, &names);
    let mut request = None;
    while request.is_none() && t0.elapsed() < Duration::from_secs(30) {
        estimate.send_copy(&fresh).unwrap();
        if let Some(s) = planner.requests.receive().unwrap() {
            request = Some(*s.payload());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let request = request.expect("the planner gets the first request");
    assert_eq!(request.request_id, 1);
    let seen = watcher.receive().unwrap().map(|s| s.payload().request_id);
    assert_eq!(seen, Some(1), "the watcher sees the same request");
    // the planner leaves without answering: the executor faults at rest
    drop(planner);
    let r = fault_report(child);
    assert_eq!(r["plans_requested"], 1, "{r}");
    let last = r["transitions"].as_array().unwrap().last().unwrap().clone();
    assert_eq!(last["reason"], "PlannerLost", "{r}");
    world.join().unwrap().unwrap();
}

/// A planner that leaves (its subscription goes; a killed one's is removed by the executor's
/// dead-node sweeper) is noticed at once: the executor faults at rest with `PlannerLost`
/// instead of waiting out its plan timeout.
#[test]
fn a_planner_that_dies_after_the_request_is_a_fault_at_rest() {
    let (r, waited) = against_stand_in_planner(true, "20");
    assert!(
        waited < Duration::from_secs(5),
        "the planner's absence is noticed well before the 20 s plan timeout: {waited:?}"
    );
    assert_eq!(r["planner_timeouts"], 0, "{r}");
    let last = r["transitions"].as_array().unwrap().last().unwrap().clone();
    assert_eq!(last["to"], "Fault", "{r}");
    assert_eq!(last["reason"], "PlannerLost", "{r}");
}

/// A planner that stays subscribed and never answers (hung) is answered `TimedOut` for it
/// after the plan timeout: the executor faults at rest.
#[test]
fn a_planner_that_never_answers_times_out_and_faults() {
    let (r, waited) = against_stand_in_planner(false, "1");
    assert!(
        waited >= Duration::from_millis(900) && waited < Duration::from_secs(10),
        "the 1 s plan timeout decides: {waited:?}"
    );
    assert_eq!(r["planner_timeouts"], 1, "{r}");
    let last = r["transitions"].as_array().unwrap().last().unwrap().clone();
    assert_eq!(last["to"], "Fault", "{r}");
    assert!(
        last["reason"].as_str().unwrap().starts_with("PlanFailed"),
        "{r}"
    );
}

#[test]
fn bad_flags_exit_2_naming_the_flag() {
    let cases: &[(&[&str], &str)] = &[
        (&["--goal", "sideways"], "--goal"),
        (&["--goal", "9"], "--goal"),
        (&["--goal", "fold", "--period", "0"], "--period"),
        (
            &["--goal", "fold", "--plan-timeout", "-1"],
            "--plan-timeout",
        ),
        (
            &["--goal", "fold", "--scene", "/nonexistent.toml"],
            "--scene",
        ),
        (
            &[
                "--goal",
                "fold",
                "--record",
                "/nonexistent/dir/executor.jsonl",
            ],
            "--record /nonexistent/dir/executor.jsonl",
        ),
    ];
    ipc_types::process::check_flag_errors(BIN, &format!("execbad_{}", std::process::id()), cases)
        .unwrap_or_else(|e| panic!("{e}"));
}
