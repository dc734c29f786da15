//! The `executor` process's parts against the simulator's and the planner's process loops,
//! threads of the test over real iceoryx2 services (`node_alloc.rs`, `node_syscalls.rs`): the
//! simulated robot with its first grasp closing on nothing (`slip@1`), the planner as its
//! process runs it, and the executor's ports, machine and telemetry drain as
//! `executor::node::run` assembles them.

use std::sync::mpsc::Receiver;
use std::thread::JoinHandle;
use std::time::Duration;

use executor::node::{Models, Ports};
use executor::telemetry::{self, Drain, Record, Transition};
use executor::{Executor, ExecutorConfig};
use iceoryx2::prelude::*;
use ipc_types::{open_service, ChairEstimate, MessagePublisher, ServiceNames};
use model::scene::Scene;
use planner::chair::{ChairConfig, ChairSetup, SetupPaths};
use planner::node::{NodeConfig as PlannerConfig, NodeSettings, Planner};
use planner::SearchConfig;

/// The running loops and the executor's parts.
pub struct ProcessRig {
    /// The simulator's loop (ends at its duration).
    pub sim: JoinHandle<Result<(), String>>,
    /// The planner's loop (ends at its duration).
    pub planner: JoinHandle<Result<(), planner::node::NodeError>>,
    /// The executor's ports.
    pub ports: Ports,
    /// The executor's machine.
    pub exec: Executor,
    /// Its configuration (the defaults).
    pub cfg: ExecutorConfig,
    /// The telemetry drain thread.
    pub drain: Drain,
    /// The transitions the drain passes on.
    pub transitions: Receiver<Transition>,
    /// A publisher of chair estimates, as the estimator process would have.
    pub estimate: MessagePublisher<ipc::Service, ChairEstimate>,
    /// A fresh estimate of the chair where the scene puts it, open.
    pub fresh: ChairEstimate,
    /// The executor's node (dropped last).
    pub node: Node<ipc::Service>,
    /// Whether the first plan was asked for.
    pub requested: bool,
}

impl ProcessRig {
    /// The loop's work before cycle `cycle`: the chair estimate every 30 cycles (as the
    /// estimator would publish it), and the first plan asked for once the start condition of
    /// `executor::node::run` holds (a fresh estimate and a planner there). Whether the
    /// estimate could be published.
    pub fn before_cycle(&mut self, cycle: u64) -> bool {
        let sent = !cycle.is_multiple_of(30) || self.estimate.send_copy(&self.fresh).is_ok();
        if !self.requested && self.ports.chair_fresh() && self.ports.planner_present() {
            self.exec.request_plan(1.5);
            self.requested = true;
        }
        sent
    }
}

/// Starts the simulator's and the planner's loops (the planner `planner_late` after this call)
/// on instance `{prefix}_{pid}`, then opens the executor's ports and waits for the first joint
/// state.
pub fn start(prefix: &str, planner_late: Duration) -> ProcessRig {
    let instance = format!("{prefix}_{}", std::process::id());
    let assets = super::assets();
    let scene = Scene::from_file(assets.join("scene.toml")).unwrap();

    // the simulated robot, with the first gripper closing on nothing
    let slip: sim::Fault = "slip@1".parse().unwrap();
    let sim = super::sim_loop(&scene, &[slip], &instance, 0.001, 60.0);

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
    let planner = std::thread::spawn(move || {
        std::thread::sleep(planner_late);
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
    let exec = Executor::new(
        cfg.clone(),
        &models.robot,
        models.grippers,
        first.positions(),
        models.closure.clone(),
        queue.clone(),
    )
    .unwrap();
    let (tx, transitions) = std::sync::mpsc::channel();
    let drain = Drain::spawn(queue, Duration::from_millis(10), move |r| {
        if let Record::Transition(t) = r {
            let _ = tx.send(t);
        }
    })
    .unwrap();
    // the test stops before the chair moves, so the scene's open chair stays fresh
    let estimate =
        MessagePublisher::new(&open_service::<_, ChairEstimate>(&node, &names).unwrap()).unwrap();
    let fresh = super::fresh_estimate(&scene);
    ProcessRig {
        sim,
        planner,
        ports,
        exec,
        cfg,
        drain,
        transitions,
        estimate,
        fresh,
        node,
        requested: false,
    }
}

/// Whether the run is done: the plan accepted after the failed grasp's stop has run 1,000
/// cycles or finished a step (a stop for a silent joint state on a busy machine, replanned
/// too, adds transitions; the sooner the end, the less such noise can end the run).
pub fn replanned_after_slip(transitions: &[Transition], cycles: u64) -> bool {
    use executor::Reason;
    let Some(k) = transitions
        .iter()
        .position(|t| t.reason == Reason::GraspEmpty)
    else {
        return false;
    };
    let after = &transitions[k..];
    after
        .iter()
        .find(|t| t.reason == Reason::PlanAccepted)
        .is_some_and(|a| {
            cycles >= a.cycle + 1_000 || after.iter().any(|t| t.reason == Reason::StepDone)
        })
}
