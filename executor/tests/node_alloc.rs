//! The `executor` process's cycle (`node::Ports::cycle`: the newest inputs taken from
//! iceoryx2, the machine's cycle, commands, status and plan requests published) allocates
//! nothing. It runs against the simulator's and the planner's process loops (threads of this
//! test, over real iceoryx2 services), through the first plan's hand-over, a grasp that closes
//! on nothing (the simulator's injected slip), the stop, the back-off, the plan request and the
//! second plan's hand-over, up to the end of the new plan's first step, with the planner
//! coming up after the loop has started (its connection is made inside a cycle). Counting is per thread
//! (`alloc_count`): the simulator and the planner threads allocate as they like; this thread's
//! work between cycles (publishing the chair estimate, as the estimator process would) is not
//! counted.

mod common;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use executor::clock::MonotonicClock;
use executor::node::{Models, Ports};
use executor::telemetry::{self, Drain, Record};
use executor::timing::FixedRateLoop;
use executor::{Executor, ExecutorConfig, Reason, State};
use iceoryx2::prelude::*;
use ipc_types::{open_service, ChairEstimate, MessagePublisher, ServiceNames};
use model::scene::Scene;
use planner::chair::{ChairConfig, ChairSetup, SetupPaths};
use planner::node::{NodeConfig as PlannerConfig, NodeSettings, Planner};
use planner::SearchConfig;

// the executor binary's allocator; it counts what it hands to the system allocator
#[global_allocator]
static GLOBAL: executor::rt_alloc::RtPool = executor::rt_alloc::RtPool;

/// How long after the executor's loop the planner starts.
const PLANNER_LATE: Duration = Duration::from_secs(1);

#[test]
fn the_process_cycle_allocates_nothing_through_plans_a_failed_grasp_and_a_replan() {
    let instance = format!("execalloc_{}", std::process::id());
    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets");
    let scene = Scene::from_file(assets.join("scene.toml")).unwrap();

    // the simulated robot, with the first gripper closing closing on nothing
    let slip: sim::Fault = "slip@1".parse().unwrap();
    let world = sim::Sim::new(
        sim::SimSetup::from_scene(&scene).unwrap(),
        sim::SimConfig::default(),
        &[slip],
        0.0,
    )
    .unwrap();
    let sim_cfg = sim::node::NodeConfig {
        instance: instance.clone(),
        period: 0.001,
        duration: Some(60.0),
    };
    let sim =
        std::thread::spawn(move || sim::node::run(world, &sim_cfg).map_err(|e| e.to_string()));

    // the planner, as its process runs it
    let setup = ChairSetup::load(&SetupPaths {
        scene: assets.join("scene.toml"),
        ..SetupPaths::default()
    })
    .unwrap();
    let mut planner = Planner::new(
        setup,
        ChairConfig::default(),
        SearchConfig::default(),
        NodeSettings::default(),
    )
    .unwrap();
    let planner_cfg = PlannerConfig {
        instance: instance.clone(),
        tick: Duration::from_millis(50),
        duration: Some(Duration::from_secs(60)),
    };
    // started a second after the loop, as a planner process that comes up after the executor:
    // the executor's subscribers meet its publisher inside a counted cycle (iceoryx2 sets the
    // connection up there, 480 bytes, from the loop thread's large-block pool)
    let planner_thread = std::thread::spawn(move || {
        std::thread::sleep(PLANNER_LATE);
        planner::node::run(&mut planner, &planner_cfg).map(|_| ())
    });

    // the executor process's parts, as `executor::node::run` assembles them
    let models = Models::from_scene(&scene).unwrap();
    let names = ServiceNames::new(&instance).unwrap();
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let mut ports = Ports::open(&node, &names, &models.gripper_joints).unwrap();
    let cfg = ExecutorConfig::default();
    let first = ports
        .first_joint_state(Duration::from_secs(30), cfg.period)
        .unwrap()
        .expect("the simulator publishes joint states");
    let queue = telemetry::queue(cfg.telemetry_capacity);
    let mut exec = Executor::new(
        cfg.clone(),
        &models.robot,
        models.grippers,
        first.positions(),
        models.closure.clone(),
        queue.clone(),
    )
    .unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let drain = Drain::spawn(queue, Duration::from_millis(10), move |r| {
        if let Record::Transition(t) = r {
            let _ = tx.send(t);
        }
    })
    .unwrap();

    // a fresh estimate of the chair where the scene puts it, open, as the estimator would
    // publish it (the test stops before the chair moves)
    let mut estimate =
        MessagePublisher::new(&open_service::<_, ChairEstimate>(&node, &names).unwrap()).unwrap();
    let fresh = common::fresh_estimate(&scene);

    // as `executor::node::run` does before its loop
    executor::rt_alloc::init();
    executor::rt_alloc::enter_loop_thread();
    let mut lp = FixedRateLoop::new(MonotonicClock, cfg.period);
    let started = Instant::now();
    let mut requested = false;
    let mut transitions = Vec::new();
    let (mut cycles, mut allocations) = (0u64, 0u64);
    let finished = loop {
        assert!(
            started.elapsed() < Duration::from_secs(50),
            "no second plan's first step within 50 s (estimate fresh {}, planner {}): \
             {transitions:#?}",
            ports.chair_fresh(),
            ports.planner_present()
        );
        let wake = lp.wait();
        if wake.cycle.is_multiple_of(30) {
            estimate.send_copy(&fresh).unwrap();
        }
        // the start condition of `executor::node::run`
        if !requested && ports.chair_fresh() && ports.planner_present() {
            exec.request_plan(1.5);
            requested = true;
        }
        let before = executor::alloc_count::allocations();
        executor::alloc_count::set_counting(true);
        let r = ports.cycle(&mut exec, wake.cycle, 20, Duration::from_secs(20));
        executor::alloc_count::set_counting(false);
        allocations += executor::alloc_count::allocations() - before;
        r.unwrap();
        cycles += 1;
        transitions.extend(rx.try_iter());
        // done once the plan accepted after the failed grasp's stop has run 1,000 cycles or
        // finished a step (a stop for a silent joint state on a busy machine, replanned too,
        // adds transitions; the sooner the end, the less such noise can end the run)
        let after_slip = transitions
            .iter()
            .position(|t| t.reason == Reason::GraspEmpty)
            .map(|k| &transitions[k..]);
        let replanned =
            after_slip.and_then(|t| t.iter().find(|t| t.reason == Reason::PlanAccepted));
        if let (Some(t), Some(a)) = (after_slip, replanned) {
            if cycles >= a.cycle + 1_000 || t.iter().any(|t| t.reason == Reason::StepDone) {
                break true;
            }
        }
        if matches!(exec.state(), State::Fault | State::Done) {
            break false;
        }
    };
    drain.stop();
    transitions.extend(rx.try_iter());
    assert!(finished, "the run ended early: {transitions:#?}");
    assert!(
        transitions.iter().any(|t| t.reason == Reason::GraspEmpty),
        "the slip was seen: {transitions:#?}"
    );
    let pool = executor::rt_alloc::pool_stats();
    assert_eq!(
        allocations, 0,
        "{allocations} system allocations in {cycles} cycles (pool: {pool:?})"
    );
    // iceoryx2 allocates per loaned sample: the pool took every one (two commands a cycle)
    assert!(pool.served >= 2 * cycles, "{pool:?} in {cycles} cycles");
    assert_eq!(pool.fallbacks, 0, "{pool:?}");
    assert!(cycles > 3_000, "only {cycles} cycles");
    drop(ports);
    drop(estimate);
    drop(node);
    // the other loops end at their duration; they only need to have run without an error
    let _ = sim;
    let _ = planner_thread;
}
