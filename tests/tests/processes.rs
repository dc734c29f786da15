//! The closed loop across real OS processes: `msp run` (and the four process binaries it
//! starts, `sim`, `estimator`, `planner`, `executor`) as a user runs them, faults injected,
//! processes killed, hostile messages, another OS user.
//!
//! The binaries are found and built by the launcher's own rule (`msp/src/run/binaries.rs`,
//! included here): beside this test executable's profile directory, built with `$CARGO build`
//! first. A missing binary fails the test (it never skips).
//!
//! Each test has its own instance prefix. They run one at a time ([`serial`]): each starts
//! four processes with a 1 kHz loop among them, and the machines have two cores. Where the
//! whole fold is not the point, a test folds only part way (`--goal`).

#[path = "../../msp/src/run/binaries.rs"]
#[allow(dead_code)]
mod binaries;
#[path = "../../msp/src/run/children.rs"]
#[allow(dead_code)]
mod children;

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use ipc_types::{
    open_service, ChairEstimate, ExecutorState, ExecutorStatus, GripperCommand, GripperState,
    JointCommand, JointState, Message, MessagePublisher, MessageSubscriber, Plan, PlanRequest,
    ServiceNames, TagDetections,
};
use serde_json::Value;

/// Partial fold for the tests whose point is not the whole fold (rad).
const PART_FOLD: f64 = 0.5;

/// The workspace root (the default asset paths resolve there).
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// One process test at a time.
fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// This test's own instance prefix.
fn instance(test: &str) -> String {
    format!("msp_tests/{}_{test}", std::process::id())
}

/// The `msp` binary and the four process binaries, built if stale (once per test process).
fn binaries() -> Vec<PathBuf> {
    static PATHS: std::sync::OnceLock<Vec<PathBuf>> = std::sync::OnceLock::new();
    PATHS
        .get_or_init(|| {
            let mut names = vec!["msp"];
            names.extend(binaries::PROCESS_BINARIES);
            binaries::locate(&names, binaries::Build::WorkspaceTests)
                .unwrap_or_else(|e| panic!("{e}"))
        })
        .clone()
}

/// One binary (of the package of the same name), built if stale.
fn binary(name: &str) -> PathBuf {
    binaries::locate(&[name], binaries::Build::WorkspaceTests)
        .unwrap_or_else(|e| panic!("{e}"))
        .remove(0)
}

fn msp() -> PathBuf {
    binaries().remove(0)
}

/// Runs `msp run --json --instance I ARGS` and returns its output and report.
fn msp_run(instance: &str, args: &[&str]) -> (Output, Value) {
    let out = Command::new(msp())
        .args(["run", "--json", "--instance", instance])
        .args(args)
        .current_dir(root())
        .env_remove("CARGO") // built above; the launcher need not run cargo again
        .output()
        .expect("msp runs");
    let v: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "msp run printed no JSON report ({e}): {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (out, v)
}

/// No process of the run panicked, each left its report line (unless it was killed).
fn assert_no_panic(v: &Value) {
    for p in v["processes"].as_array().expect("processes") {
        assert!(p["panicked"].is_null(), "{} panicked: {}", p["name"], p);
    }
}

fn show(v: &Value) -> String {
    serde_json::to_string_pretty(v).unwrap_or_default()
}

/// The report line of the process `name` in a run report.
fn report_of<'a>(v: &'a Value, name: &str) -> &'a Value {
    v["processes"]
        .as_array()
        .and_then(|ps| ps.iter().find(|p| p["name"] == name))
        .map(|p| &p["report"])
        .unwrap_or_else(|| panic!("no {name} in {}", show(v)))
}

fn reasons(v: &Value) -> Vec<String> {
    v["replan_reasons"]
        .as_array()
        .expect("replan_reasons")
        .iter()
        .map(|r| r["reason"].as_str().unwrap_or("?").to_string())
        .collect()
}

/// Asserts that the run made no replan, but for stops the executor had to make because the
/// simulated robot went silent: a `stale_joint_state` replan is the executor's right answer to
/// a joint-state stream that stopped for its timeout, and on a shared 2-core machine the
/// simulator's process is sometimes descheduled that long (a clean-clone CI run saw the
/// executor's wake-ups up to 20-36 ms late and one such stop in each of the fold and the
/// unfold). Such a replan passes only when the simulator itself measured a gap between two
/// joint-state publications of at least the executor's timeout less one period; any other
/// reason, or a stale stop without that gap, fails.
fn assert_no_replan_but_a_silent_sim(v: &Value) {
    let why = reasons(v);
    if why.is_empty() {
        assert_eq!(v["replans"], 0, "{}", show(v));
        return;
    }
    assert!(
        why.iter().all(|r| r == "stale_joint_state"),
        "replans {why:?}: {}",
        show(v)
    );
    assert_sim_went_silent(v);
}

/// Asserts that the simulator measured a gap between two joint-state publications of at least
/// the executor's timeout less one period: what makes a `stale_joint_state` stop the right
/// answer and not a fault of the executor.
fn assert_sim_went_silent(v: &Value) {
    // both figures are read on every run, so that a report without them fails here and not
    // only on the day a stop needs them
    let gap_s = report_of(v, "sim")["max_publish_gap_us"]
        .as_u64()
        .expect("the sim reports its longest publication gap") as f64
        * 1e-6;
    assert!(gap_s > 0.0, "a run publishes more than one joint state");
    let exec = report_of(v, "executor");
    let timeout_s = exec["joint_state_timeout_s"]
        .as_f64()
        .expect("the executor reports its joint-state timeout");
    let period_s = v["cycle"]["period_us"].as_f64().expect("cycle.period_us") * 1e-6;
    assert!(
        gap_s >= timeout_s - period_s,
        "a stale_joint_state stop, but the sim's longest silence was {gap_s} s against the \
         executor's timeout {timeout_s} s: {}",
        show(v)
    );
    eprintln!(
        "the sim went silent for {:.1} ms (timeout {:.1} ms): replans {:?}",
        gap_s * 1e3,
        timeout_s * 1e3,
        reasons(v)
    );
}

/// Asserts a successful run: exit 0, the executor done, the simulated chair at the goal.
fn assert_success(out: &Output, v: &Value) {
    assert!(
        out.status.success(),
        "{}\n{}",
        show(v),
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(v["success"], true, "{}", show(v));
    assert_eq!(v["final_angle_source"], "sim", "{}", show(v));
    let err = v["final_angle_error_deg"].as_f64().expect("final error");
    assert!(err < 3.0, "final chair error {err}°: {}", show(v));
    let pids: Vec<u64> = ["sim", "estimator", "planner", "executor"]
        .iter()
        .map(|n| v["pids"][n].as_u64().expect("pid"))
        .collect();
    let mut distinct = pids.clone();
    distinct.dedup();
    assert_eq!(distinct.len(), 4, "four separate processes: {pids:?}");
    assert!(!v["plans"].as_array().expect("plans").is_empty());
    for p in v["plans"].as_array().expect("plans") {
        assert!(p["plan_ms"].as_f64().is_some_and(|ms| ms >= 0.0), "{p}");
    }
    assert_no_panic(v);
    assert_every_stop_is_listed(v);
    assert_no_contact_but_after_a_knock(v);
}

/// How long after a knock (s of simulated time) an arm may still run into the chair: a chair
/// knocked into a moving arm is pushed (or, where it cannot give way, holds the arm: a jam)
/// until the executor has seen it move (a few camera frames) or the arm's tracking error, and
/// stopped the arm (pushes 0.05-0.37 s and a jam 6 ms after the knock in the fault sweeps,
/// `BENCHMARKS.md`, "A fault sweep").
const CONTACT_AFTER_KNOCK_S: f64 = 0.5;

/// Asserts that no robot link ran into the chair where the planner had not let it: every jam
/// (an arm held back by the chair) and every push (an arm moving the seat) begins within
/// [`CONTACT_AFTER_KNOCK_S`] of a knock, or is by a pair an escape let touch (a plan's first
/// step out of a contact, `plan_requests[].escaped_contacts`). The certified motions hold on
/// the simulated robot, fingers included (a free gripper opened less than the planner checked
/// it jammed a finger on the chair's back).
fn assert_no_contact_but_after_a_knock(v: &Value) {
    let sim = report_of(v, "sim");
    let knocks: Vec<f64> = sim["knocks"]
        .as_array()
        .expect("the simulator's knocks")
        .iter()
        .map(|k| k["time"].as_f64().expect("a knock's time"))
        .collect();
    // "robot/LINK / object/LINK (0.2 mm)" as the simulator writes a pair: "LINK / LINK"
    let escaped: Vec<String> = v["plan_requests"]
        .as_array()
        .expect("plan_requests")
        .iter()
        .flat_map(|r| {
            r["escaped_contacts"]
                .as_array()
                .cloned()
                .unwrap_or_default()
        })
        .filter_map(|c| {
            let c = c.as_str()?;
            let pair = c.split(" (").next()?;
            Some(pair.replace("robot/", "").replace("object/", ""))
        })
        .collect();
    for kind in ["jams", "pushes"] {
        for c in sim[kind].as_array().expect("the simulator's contacts") {
            let t = c["time"].as_f64().expect("a contact's time");
            let by = c["by"].as_str().expect("a contact's pair");
            assert!(
                knocks
                    .iter()
                    .any(|&k| t >= k && t - k <= CONTACT_AFTER_KNOCK_S)
                    || escaped.iter().any(|e| e == by),
                "{kind}: {c} neither just after a knock nor by an escape's pair {escaped:?} ({sim})"
            );
        }
    }
}

/// Asserts that the report lists every stop the executor made, each once, from the executor's
/// own transitions (a stop of a few cycles can fall between two statuses the launcher reads),
/// and that a successful run replanned once for each.
fn assert_every_stop_is_listed(v: &Value) {
    let exec = report_of(v, "executor");
    let stopped: Vec<(u64, String)> = exec["transitions"]
        .as_array()
        .expect("the executor's transitions")
        .iter()
        .filter(|t| t["to"] == "Stopping")
        .map(|t| {
            let why = t["divergence"]
                .as_str()
                .unwrap_or_else(|| panic!("a stop names its divergence: {t}"));
            (t["cycle"].as_u64().expect("cycle"), why.to_string())
        })
        .collect();
    let listed: Vec<(u64, String)> = v["replan_reasons"]
        .as_array()
        .expect("replan_reasons")
        .iter()
        .map(|r| {
            (
                r["cycle"].as_u64().expect("a stop's cycle"),
                r["reason"].as_str().expect("reason").to_string(),
            )
        })
        .collect();
    assert_eq!(listed, stopped, "{}", show(v));
    assert_eq!(
        v["replans"],
        stopped.len(),
        "a replan per stop: {}",
        show(v)
    );
}

/// A node of the test's own, to watch and to publish on a run's services.
fn node() -> Node<ipc::Service> {
    set_log_level_from_env_or(LogLevel::Error);
    NodeBuilder::new()
        .create::<ipc::Service>()
        .expect("iceoryx2 node")
}

/// The fold from unfolded to folded, across the four processes: the goal is reached, with
/// one plan and no replan (but for a stop the simulator's silence forced:
/// [`assert_no_replan_but_a_silent_sim`]), the simulated chair within 3° of the goal; no closing missed its
/// grasp, the executor's loop allocated only from its pool, and real-time scheduling (the
/// default) is reported per process.
#[test]
fn fold_succeeds() {
    let _g = serial();
    let (out, v) = msp_run(&instance("fold"), &["--scenario", "fold"]);
    assert_success(&out, &v);
    assert_no_replan_but_a_silent_sim(&v);
    assert_eq!(v["scenario"], "fold");
    // every closing found its grasp: the sim saw no miss, and its list of misses is empty
    let sim = report_of(&v, "sim");
    assert_eq!(sim["events"]["missed"], 0, "{sim}");
    assert_eq!(sim["misses"], serde_json::json!([]), "{sim}");
    // the executor's loop thread took its small allocations from the pool, none beside it
    let exec = report_of(&v, "executor");
    assert!(exec["pool_served"].as_u64().unwrap() > 0, "{exec}");
    assert_eq!(exec["pool_fallbacks"], 0, "{exec}");
    // the planner (started before the executor) was connected before the loop's first cycle
    assert_eq!(exec["planner_connected_before_loop"], true, "{exec}");
    assert_first_request_settled(&v);
    assert_commands_on_the_closed_chain(&v);
    // real-time scheduling by default: applied where permitted (root here), else the reason
    let rt = &v["realtime"];
    let said = |k: &str| {
        rt[k]
            .as_str()
            .unwrap_or_else(|| panic!("realtime.{k}: {rt}"))
    };
    assert!(said("sim").starts_with("SCHED_FIFO 70"), "{rt}");
    assert!(said("executor").contains("SCHED_FIFO"), "{rt}");
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } == 0 {
        assert_eq!(said("sim"), "SCHED_FIFO 70", "{rt}");
        let applied = exec["rt_applied"].as_array().unwrap();
        assert!(applied.iter().any(|a| a == "SCHED_FIFO"), "{exec}");
        assert!(applied.iter().any(|a| a == "mlockall"), "{exec}");
    }
}

/// While the grippers held the chair, the executor's commands kept every holding tool frame
/// within 1 mm of its grasp at the commanded chair angle (`closure_error_max_m`; 1-5 µm
/// measured): well inside the 2 mm within which the planner takes a start's hands to be at
/// their grasps, which a request from a stop anywhere in a chair step must meet.
fn assert_commands_on_the_closed_chain(v: &Value) {
    let ex = report_of(v, "executor");
    let worst = ex["closure_error_max_m"].as_f64();
    assert!(
        worst.is_some_and(|w| w < 1e-3),
        "closure error up to {worst:?} m: {ex}"
    );
}

/// The first plan request waited for a settled chair estimate (`monitor.request_chair_std`,
/// 1.5 mrad by default) and carried one: its published deviation is within it, its angle
/// within 4 of those deviations of the simulated truth (the scenario's start; the first
/// estimates of a few frames were 3-8 mrad off, beyond 4 of these at the threshold), and the
/// executor sent no request unsettled.
fn assert_first_request_settled(v: &Value) {
    let first = &v["plan_requests"][0];
    let std = first["estimate_std_rad"]
        .as_f64()
        .expect("estimate_std_rad");
    let angle = first["estimate_rad"].as_f64().expect("estimate_rad");
    let start = v["start_angle"].as_f64().expect("start_angle");
    assert!(std <= 0.0015, "the first request's estimate: {first}");
    assert!((angle - start).abs() <= 4.0 * std, "{first}, start {start}");
    let exec = report_of(v, "executor");
    assert_eq!(exec["unsettled_requests"], 0, "{exec}");
    assert!(exec["chair_settle_waits"].as_u64().unwrap() > 0, "{exec}");
}

/// The unfold from folded to unfolded, with ordinary scheduling (`--no-rt`): the goal is
/// reached, no replan (as in the fold), and no process asked for real-time scheduling.
#[test]
fn unfold_succeeds() {
    let _g = serial();
    let (out, v) = msp_run(&instance("unfold"), &["--scenario", "unfold", "--no-rt"]);
    assert_success(&out, &v);
    assert_no_replan_but_a_silent_sim(&v);
    assert!(v["goal_angle"].as_f64().unwrap() < v["start_angle"].as_f64().unwrap());
    // `--no-rt`: ordinary scheduling for every process, so nothing to say
    assert_eq!(v["realtime"], serde_json::json!({}), "{}", show(&v));
    let exec = report_of(&v, "executor");
    assert_eq!(exec["rt_applied"], serde_json::json!([]), "{exec}");
    assert_first_request_settled(&v);
    assert_commands_on_the_closed_chain(&v);
}

/// A grasp that closes on nothing (`slip@1`, the first gripper closing): the executor sees the
/// failed grasp, stops, replans, and still reaches the (partial) fold goal.
#[test]
fn slip_replans_then_succeeds() {
    let _g = serial();
    let goal = PART_FOLD.to_string();
    let (out, v) = msp_run(&instance("slip"), &["--goal", &goal, "--fault", "slip@1"]);
    assert_success(&out, &v);
    assert!(v["replans"].as_u64().unwrap() >= 1, "{}", show(&v));
    assert!(
        reasons(&v).iter().any(|r| r == "grasp_failed"),
        "{}",
        show(&v)
    );
    let sim = &v["processes"][0]["report"];
    assert!(sim["events"]["slipped"].as_u64().unwrap() >= 1, "{sim}");
}

/// The simulator stalled three times for 30 ms during the fold (`stall@+S:30`, S seconds after
/// the robot first moved, so that each lands in the same step however long the start-up took;
/// a descheduled
/// robot driver, three times the executor's joint-state timeout): each stall that comes while
/// the arms move stops them (`stale_joint_state`), the executor replans from where they stopped
/// (near the first grasp's approach, in the first chair step with the chair held, in the
/// regrasp), and the fold still reaches the goal. The planner answers every request. (A stop
/// in the last chair step is the next test's.)
#[test]
fn simulator_stalls_stop_the_arms_and_the_fold_still_succeeds() {
    let _g = serial();
    let (out, v) = msp_run(
        &instance("stall"),
        &[
            "--scenario",
            "fold",
            "--fault",
            "stall@+2.6:30",
            "--fault",
            "stall@+5.4:30",
            "--fault",
            "stall@+8.3:30",
        ],
    );
    assert_success(&out, &v);
    let sim = report_of(&v, "sim");
    assert_eq!(sim["events"]["stalled"], 3, "{sim}");
    assert_stall_stops(&v, 2);
}

/// Asserts that a run with simulator stalls made at least `stops` replans, each for the stale
/// joint state of a simulator that really went silent, and that the planner answered every
/// request.
fn assert_stall_stops(v: &Value, stops: usize) {
    let why = reasons(v);
    assert!(
        why.len() >= stops,
        "the stalls stopped the arms {} times, not at least {stops}: {}",
        why.len(),
        show(v)
    );
    assert!(
        why.iter().all(|r| r == "stale_joint_state"),
        "replans {why:?}: {}",
        show(v)
    );
    assert_sim_went_silent(v);
    for a in report_of(v, "planner")["requests"]
        .as_array()
        .expect("the planner's answers")
    {
        assert_eq!(a["status"], "ok", "{a}");
    }
}

/// The chair angles (rad) of the last chair step's middle, where the seat's top-face tags have
/// turned beyond the camera's view angle and its underside tag is not yet in view: only the
/// tags on the seat's front tube (14, 15) show the angle there (`assets/scene.toml`).
const SEAT_FACE_BAND: (f64, f64) = (0.95, 1.1);

/// The simulator process of `instance` (its command line names the instance), if running.
fn sim_pid(instance: &str) -> Option<i32> {
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|e| {
        let pid: i32 = e.file_name().to_str()?.parse().ok()?;
        let cmdline = std::fs::read(e.path().join("cmdline")).ok()?;
        let mut args = cmdline.split(|b| *b == 0).map(String::from_utf8_lossy);
        let exe = args.next()?;
        let ours = exe.rsplit('/').next() == Some("sim") && args.any(|a| a == instance);
        ours.then_some(pid)
    })
}

/// Watches the chair estimates of `instance` and, at the first fresh one inside
/// [`SEAT_FACE_BAND`], stops the simulator process for `stall` (SIGSTOP, then SIGCONT), as a
/// descheduled robot driver; also collects the plan requests. Returns the estimate's angle at
/// the stall (`None`: no fresh estimate came inside the band) and the requests.
fn stall_sim_in_band(
    instance: &str,
    stall: Duration,
    until: Instant,
    done: &dyn Fn() -> bool,
) -> (Option<f64>, Vec<PlanRequest>) {
    let node = node();
    let names = ServiceNames::new(instance).expect("names");
    let mut estimates = MessageSubscriber::new(
        &open_service::<_, ChairEstimate>(&node, &names).expect("chair_estimate service"),
    )
    .expect("subscriber");
    let mut requests = MessageSubscriber::new(
        &open_service::<_, PlanRequest>(&node, &names).expect("plan_request service"),
    )
    .expect("subscriber");
    let mut stalled = None;
    let mut seen = Vec::new();
    while Instant::now() < until && !done() {
        while let Ok(Some(e)) = estimates.receive() {
            let e = *e.payload();
            let inside = (SEAT_FACE_BAND.0..=SEAT_FACE_BAND.1).contains(&e.angle);
            if stalled.is_none() && inside && e.stale == 0 {
                if let Some(pid) = sim_pid(instance) {
                    // SAFETY: signals to a process of this test's own run
                    unsafe { libc::kill(pid, libc::SIGSTOP) };
                    std::thread::sleep(stall);
                    unsafe { libc::kill(pid, libc::SIGCONT) };
                    stalled = Some(e.angle);
                }
            }
        }
        while let Ok(Some(r)) = requests.receive() {
            seen.push(*r.payload());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    (stalled, seen)
}

/// A stop in the middle of the last chair step, with both hands on the chair, is resumed: the
/// simulator is stopped for 30 ms once the chair estimate is inside [`SEAT_FACE_BAND`], the
/// executor stops the arms for the stale joint state, and its request carries a fresh estimate
/// from there, both grasps held. The plan from it reaches the goal. Before the scene's
/// front-tube tags the estimator measured no angle there (the estimate went stale at about 45
/// degrees): the stall was never injected, and with a timed one the executor found every
/// resumed chair step on a stale estimate and gave up (`AttemptsExhausted`).
#[test]
fn a_stop_in_the_last_chair_step_is_resumed_from_a_fresh_estimate() {
    let _g = serial();
    let inst = instance("band");
    let done = std::sync::atomic::AtomicBool::new(false);
    let ((stalled, requests), (out, v)) = std::thread::scope(|s| {
        let watcher = s.spawn(|| {
            stall_sim_in_band(
                &inst,
                Duration::from_millis(30),
                Instant::now() + Duration::from_secs(200),
                &|| done.load(std::sync::atomic::Ordering::SeqCst),
            )
        });
        // Give the watcher its subscriptions before the run starts.
        std::thread::sleep(Duration::from_millis(200));
        let r = msp_run(&inst, &["--scenario", "fold"]);
        done.store(true, std::sync::atomic::Ordering::SeqCst);
        (watcher.join().expect("watcher"), r)
    });
    let at = stalled.unwrap_or_else(|| {
        panic!(
            "no fresh chair estimate came inside {SEAT_FACE_BAND:?} rad: {}",
            show(&v)
        )
    });
    assert_success(&out, &v);
    eprintln!("the simulator stalled at a chair estimate of {at:.3} rad");
    assert_stall_stops(&v, 1);
    assert_commands_on_the_closed_chain(&v);
    let held = |r: &PlanRequest| r.stance[..2].iter().all(|g| *g != ipc_types::NO_GRASP);
    let resumed = requests
        .iter()
        .find(|r| held(r) && r.chair.angle > SEAT_FACE_BAND.0 - 0.05)
        .unwrap_or_else(|| {
            panic!(
                "no request with both grasps held past {:.2} rad (chair angles {:?})",
                SEAT_FACE_BAND.0,
                requests.iter().map(|r| r.chair.angle).collect::<Vec<_>>()
            )
        });
    assert_eq!(resumed.chair.stale, 0, "the request's estimate is fresh");
    // the hands hold the chair where the planner has it: its pose stays (the camera's pose of
    // a chair held half folded, from few tags, was once beyond the pose tolerance, and taken)
    let answer = v["plan_requests"]
        .as_array()
        .and_then(|a| {
            a.iter()
                .find(|q| q["request_id"].as_u64() == Some(resumed.request_id))
        })
        .unwrap_or_else(|| panic!("no answer to request {}", resumed.request_id));
    assert_eq!(answer["chair_pose_from"], "grasps", "{answer}");
    eprintln!(
        "the resumed request's pose estimate was {:.1} mm, {:.3} rad from the planner's",
        answer["pose_offset_m"].as_f64().unwrap_or(f64::NAN) * 1e3,
        answer["pose_offset_rad"].as_f64().unwrap_or(f64::NAN)
    );
    assert!(
        resumed.chair.angle < SEAT_FACE_BAND.1 + 0.2,
        "the request's chair angle {:.3} rad is past the band",
        resumed.chair.angle
    );
    // the arms reaching for the chair hide some of its tags from the camera
    let hidden = report_of(&v, "sim")["tags_occluded"].as_u64();
    assert!(
        hidden.is_some_and(|h| h > 0),
        "the sim reports the tags the arms hid: {hidden:?}"
    );
    let est = report_of(&v, "estimator");
    let (frames, failed) = (est["frames"].as_u64(), est["frames_failed"].as_u64());
    let (frames, failed) = (frames.expect("frames"), failed.expect("frames_failed"));
    assert!(
        failed * 20 <= frames,
        "{failed} of {frames} frames gave no angle: {est}"
    );
}

/// Watches a run's plan requests (the planner's input) from the test's own subscriber.
fn watch_requests(instance: &str, until: Instant, done: &dyn Fn() -> bool) -> Vec<PlanRequest> {
    let node = node();
    let names = ServiceNames::new(instance).expect("names");
    let mut sub = MessageSubscriber::new(
        &open_service::<_, PlanRequest>(&node, &names).expect("plan_request service"),
    )
    .expect("subscriber");
    let mut seen = Vec::new();
    while Instant::now() < until && !done() {
        while let Ok(Some(s)) = sub.receive() {
            seen.push(*s.payload());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    seen
}

/// The chair knocked by 20° while the robot reaches for it: the executor sees the chair
/// estimate disagree with the plan, stops, and replans **from the fresh estimate** (the
/// second plan request carries a chair angle near the bumped one, not the planned one), then
/// reaches the goal. The knock comes 0.5 s after the robot first moved (`bump@+0.5`), while
/// the left arm is still near its rest posture. About 1 s in, the seat knocked 20° can land
/// on the left forearm, a start in contact that the planner leaves by an escape step first
/// (`executor/tests/divergence.rs::a_chair_knocked_onto_a_free_arm_is_escaped_and_the_fold_reaches_the_goal`
/// pins that down on the virtual clock; here the contact depends on the processes' timing).
/// The replan's request waits for a settled estimate of the knocked chair
/// (`monitor.request_chair_std`).
#[test]
fn bump_replans_from_the_fresh_estimate() {
    let _g = serial();
    let inst = instance("bump");
    let bump_deg: f64 = 20.0;
    let done = std::sync::atomic::AtomicBool::new(false);
    let (requests, (out, v)) = std::thread::scope(|s| {
        let watcher = s.spawn(|| {
            watch_requests(&inst, Instant::now() + Duration::from_secs(200), &|| {
                done.load(std::sync::atomic::Ordering::SeqCst)
            })
        });
        // Give the watcher its subscription before the first request goes out.
        std::thread::sleep(Duration::from_millis(200));
        let r = msp_run(&inst, &["--fault", &format!("bump@+0.5:{bump_deg}")]);
        done.store(true, std::sync::atomic::Ordering::SeqCst);
        (watcher.join().expect("watcher"), r)
    });
    assert_success(&out, &v);
    assert!(v["replans"].as_u64().unwrap() >= 1, "{}", show(&v));
    assert!(
        reasons(&v).iter().any(|r| r == "chair_mismatch"),
        "{}",
        show(&v)
    );
    // replan k is request k + 1; a stop for a silent simulator (on a busy machine) may come
    // before the knock's, and only then
    let why = reasons(&v);
    let knock = why.iter().position(|r| r == "chair_mismatch").unwrap();
    if why.iter().any(|r| r != "chair_mismatch") {
        assert!(
            why.iter()
                .all(|r| r == "chair_mismatch" || r == "stale_joint_state"),
            "replans {why:?}: {}",
            show(&v)
        );
        assert_sim_went_silent(&v);
    }
    assert!(
        requests.len() >= knock + 2,
        "{} plan requests seen",
        requests.len()
    );
    let start = v["start_angle"].as_f64().unwrap();
    let replan_chair = requests[knock + 1].chair.angle;
    assert!(
        (replan_chair - (start + bump_deg.to_radians())).abs() < 5f64.to_radians(),
        "the replan's chair angle {:.1}° is not the bumped one ({:.1}°)",
        replan_chair.to_degrees(),
        (start + bump_deg.to_radians()).to_degrees()
    );
    // the simulator's report names the knock: its target, and where the chair came to rest
    // (short of it only where a robot link was in the way), which the replan's estimate follows
    let knocks = report_of(&v, "sim")["knocks"]
        .as_array()
        .expect("the simulator reports its knocks");
    assert_eq!(knocks.len(), 1, "{}", show(&v));
    let target = knocks[0]["knocked_to_deg"].as_f64().unwrap();
    assert!(
        (target - (start.to_degrees() + bump_deg)).abs() < 1e-6,
        "knocked to {target}°"
    );
    let rest = knocks[0]["to_deg"].as_f64().unwrap();
    assert!(
        (replan_chair.to_degrees() - rest).abs() < 5.0,
        "the replan's chair angle {:.1}° is not where the knock left the chair ({rest:.1}°)",
        replan_chair.to_degrees()
    );
}

/// An arm that stops following its commands: the executor sees the tracking error, stops,
/// holds the arm where it came to rest (the stop's command is past it; before, the replan
/// faulted `NotSettled` there) and replans from there; the arm stays blocked, so the replans
/// run out (`AttemptsExhausted`) unless a plan gets through; nothing panics and the report
/// says which.
#[test]
fn block_diverges_then_stops() {
    let _g = serial();
    let goal = PART_FOLD.to_string();
    let (out, v) = msp_run(
        &instance("block"),
        &["--goal", &goal, "--fault", "block@+0.8"],
    );
    assert_no_panic(&v);
    assert!(
        reasons(&v).iter().any(|r| r == "tracking_error"),
        "{}",
        show(&v)
    );
    let exec = report_of(&v, "executor");
    assert!(
        exec["holds_at_measured"].as_u64().unwrap() >= 1,
        "{}",
        show(&v)
    );
    assert!(v["replans"].as_u64().unwrap() >= 1, "{}", show(&v));
    if v["success"] != true {
        assert_eq!(out.status.code(), Some(1), "{}", show(&v));
        assert_eq!(v["outcome"], "executor_failed", "{}", show(&v));
        let last = exec["transitions"]
            .as_array()
            .and_then(|t| t.last())
            .expect("transitions");
        assert_eq!(last["reason"], "AttemptsExhausted", "{}", show(&v));
    }
}

/// The joint state a run's simulator publishes, watched from outside.
struct JointWatch {
    /// (launcher-independent) receive time and message, in order.
    states: Vec<(Instant, JointState)>,
}

fn watch_joints(instance: &str, until: Instant, done: &dyn Fn() -> bool) -> JointWatch {
    let node = node();
    let names = ServiceNames::new(instance).expect("names");
    let mut sub = MessageSubscriber::new(
        &open_service::<_, JointState>(&node, &names).expect("joint_state service"),
    )
    .expect("subscriber");
    let mut states = Vec::new();
    while Instant::now() < until && !done() {
        while let Ok(Some(s)) = sub.receive() {
            states.push((Instant::now(), *s.payload()));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    JointWatch { states }
}

/// The robot's joint limits in `JointState` order (the robot model's variable order).
fn joint_limits() -> Vec<(f64, f64)> {
    let robot = model::RobotModel::from_urdf_file(root().join("assets/pr2.urdf")).expect("PR2");
    robot
        .variables()
        .iter()
        .map(|v| (v.limits.lower, v.limits.upper))
        .collect()
}

/// The planner killed (SIGKILL) 1.5 s into execution, while the arms move: the executor's
/// dead-node sweeper removes the dead planner's ports, the executor reports the planner lost,
/// stops the arms on their path (every joint stays within its limits and the arms come to
/// rest), faults with `PlannerLost` (exit 1, `executor_failed`), and nothing panics.
#[test]
fn planner_killed_mid_run_the_executor_stops_and_reports() {
    let _g = serial();
    let inst = instance("planner_killed");
    let goal = PART_FOLD.to_string();
    let done = std::sync::atomic::AtomicBool::new(false);
    let (watch, (out, v)) = std::thread::scope(|s| {
        let watcher = s.spawn(|| {
            watch_joints(&inst, Instant::now() + Duration::from_secs(200), &|| {
                done.load(std::sync::atomic::Ordering::SeqCst)
            })
        });
        std::thread::sleep(Duration::from_millis(200));
        let r = msp_run(&inst, &["--goal", &goal, "--kill", "planner@1.5"]);
        done.store(true, std::sync::atomic::Ordering::SeqCst);
        (watcher.join().expect("watcher"), r)
    });
    assert_eq!(out.status.code(), Some(1), "{}", show(&v));
    assert_eq!(v["success"], false);
    assert_eq!(v["outcome"], "executor_failed", "{}", show(&v));
    assert_eq!(v["kills"][0], "planner@1.5");
    assert_no_panic(&v);
    let executor = v["processes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "executor")
        .unwrap();
    assert_eq!(executor["exit_code"], 1, "{executor}");
    let transitions = executor["report"]["transitions"].as_array().unwrap();
    // a stop for a silent simulator (a busy machine) may come first, and only then
    let stops: Vec<&Value> = transitions
        .iter()
        .filter(|t| t["to"] == "Stopping")
        .collect();
    let stop = stops
        .iter()
        .find(|t| t["reason"] != "StaleJointState")
        .unwrap_or_else(|| panic!("the arms were stopped: {executor}"));
    if stops.iter().any(|t| t["reason"] == "StaleJointState") {
        assert_sim_went_silent(&v);
    }
    assert_eq!(stop["reason"], "PlannerLost", "{executor}");
    let last = transitions.last().unwrap();
    assert_eq!(last["to"], "Fault", "{executor}");
    assert_eq!(last["reason"], "PlannerLost", "{executor}");
    // one request for the plan, and one for each stop for a silent simulator before the
    // planner was lost; none after it
    let stale_before = stops
        .iter()
        .take_while(|t| t["reason"] == "StaleJointState")
        .count();
    assert_eq!(
        executor["report"]["plans_requested"],
        1 + stale_before as u64,
        "no plan is asked for without a planner: {executor}"
    );

    let limits = joint_limits();
    assert!(
        watch.states.len() > 100,
        "{} joint states",
        watch.states.len()
    );
    for (_, js) in &watch.states {
        for (i, (&q, &(lo, hi))) in js.positions().iter().zip(&limits).enumerate() {
            assert!(
                q >= lo - 1e-6 && q <= hi + 1e-6,
                "joint {i} at {q} outside [{lo}, {hi}]"
            );
        }
    }
    let (_, last) = watch.states.last().unwrap();
    let vmax = last.velocities().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(vmax < 1e-3, "arms still moving at {vmax} rad/s at the end");
}

/// The executor killed (SIGKILL) mid-motion: without commands the simulator holds the robot
/// where it is after its command timeout (positions stop changing, velocities zero) and
/// counts the timeout.
#[test]
fn executor_killed_the_sim_holds() {
    let _g = serial();
    let inst = instance("executor_killed");
    let bins = binaries();
    let common = ["--instance".to_string(), inst.clone()];
    let mut procs = Vec::new();
    for (name, path) in binaries::PROCESS_BINARIES.iter().zip(&bins[1..]) {
        let mut a = common.to_vec();
        if *name == "executor" {
            a.extend(["--goal".to_string(), "fold".to_string()]);
        }
        procs.push(
            children::spawn(name, path, &a).unwrap_or_else(|e| panic!("starting {name}: {e}")),
        );
    }
    let node = node();
    let names = ServiceNames::new(&inst).unwrap();
    let mut status =
        MessageSubscriber::new(&open_service::<_, ExecutorStatus>(&node, &names).unwrap()).unwrap();
    let mut joints =
        MessageSubscriber::new(&open_service::<_, JointState>(&node, &names).unwrap()).unwrap();
    // Wait until the arms are moving along a plan.
    let until = Instant::now() + Duration::from_secs(60);
    let mut moving = false;
    while !moving {
        assert!(Instant::now() < until, "the executor never started moving");
        while let Ok(Some(s)) = status.receive() {
            if s.state() == Some(ExecutorState::Executing) && s.progress > 0.2 {
                moving = true;
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut executor = procs.pop().unwrap();
    executor.signal(libc::SIGKILL);
    executor.wait_or_kill(Duration::from_secs(5));
    // The executor is dead: the newest joint state's stamp is the simulator's time (its own
    // clock, which runs slower than the wall clock when the machine is loaded) at which no more
    // commands can come, apart from those already queued, which it takes within a cycle.
    let mut dead_at = None;
    while let Ok(Some(s)) = joints.receive() {
        dead_at = Some(s.payload().header.stamp);
    }
    let dead_at = dead_at.expect("the simulator publishes joint states");
    // After the sim's command timeout (0.1 s of sim time by default) plus slack, the robot
    // holds: collect 300 joint states stamped later than that, in sim time.
    let hold_from = dead_at + 0.1 + 0.05;
    let mut late: Vec<JointState> = Vec::new();
    let until = Instant::now() + Duration::from_secs(20);
    while late.len() < 300 {
        assert!(
            Instant::now() < until,
            "{} joint states stamped after {hold_from:.3} s in 20 s",
            late.len()
        );
        while let Ok(Some(s)) = joints.receive() {
            if s.payload().header.stamp > hold_from {
                late.push(*s.payload());
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    // The first joint state that still moves, if any: judged after the processes are stopped,
    // so that the failure message can show the simulator's report.
    let first = late[0].positions().to_vec();
    let moving = late.iter().find_map(|js| {
        let moved = js
            .positions()
            .iter()
            .zip(&first)
            .position(|(q, q0)| (q - q0).abs() >= 1e-9);
        let fast = js.velocities().iter().position(|v| v.abs() >= 1e-9);
        moved.or(fast).map(|j| {
            format!(
                "joint {j} at {:.3} s (executor dead at {dead_at:.3} s): position {} (first {}), \
                 velocity {} rad/s",
                js.header.stamp,
                js.positions()[j],
                first[j],
                js.velocities()[j]
            )
        })
    });
    let mut finished = Vec::new();
    while let Some(p) = procs.pop() {
        finished.push(p.finish(Duration::from_secs(5)));
    }
    let sim = finished.iter().find(|f| f.name == "sim").unwrap();
    let report = sim.report.as_ref().expect("sim report line");
    assert!(
        moving.is_none(),
        "the robot still moves: {moving:?}; sim: {report}"
    );
    assert!(
        report["events"]["command_timeouts"].as_u64().unwrap() >= 1,
        "{report}"
    );
    for f in &finished {
        assert!(
            !f.stderr_tail.iter().any(|l| l.contains("panicked")),
            "{}: {:?}",
            f.name,
            f.stderr_tail
        );
    }
}

/// Sends one message of every kind that fails validation (NaN in the first field after the
/// header), bypassing the sender-side check, on its topic's service.
struct Hostile {
    tags: MessagePublisher<ipc::Service, TagDetections>,
    estimate: MessagePublisher<ipc::Service, ChairEstimate>,
    joint_cmd: MessagePublisher<ipc::Service, JointCommand>,
    joint_state: MessagePublisher<ipc::Service, JointState>,
    gripper_cmd: MessagePublisher<ipc::Service, GripperCommand>,
    gripper_state: MessagePublisher<ipc::Service, GripperState>,
    request: MessagePublisher<ipc::Service, PlanRequest>,
    plan: MessagePublisher<ipc::Service, Plan>,
    status: MessagePublisher<ipc::Service, ExecutorStatus>,
    _node: Node<ipc::Service>,
}

/// Publishes a message that fails validation: a wrong schema version (every receiver checks
/// it first), a sequence number and the header's stamp NaN.
fn send_bad<T: Message>(p: &MessagePublisher<ipc::Service, T>) {
    let mut s = ipc_types::loan_empty(p.raw()).expect("loan");
    let h = s.payload_mut().header_mut();
    h.schema_version = ipc_types::SCHEMA_VERSION + 1;
    h.stamp = f64::NAN;
    assert!(s.payload().validate().is_err());
    s.send().expect("send");
}

impl Hostile {
    fn new(instance: &str) -> Hostile {
        let node = node();
        let n = ServiceNames::new(instance).unwrap();
        macro_rules! publisher {
            ($t:ty) => {
                MessagePublisher::new(&open_service::<_, $t>(&node, &n).unwrap()).unwrap()
            };
        }
        Hostile {
            tags: publisher!(TagDetections),
            estimate: publisher!(ChairEstimate),
            joint_cmd: publisher!(JointCommand),
            joint_state: publisher!(JointState),
            gripper_cmd: publisher!(GripperCommand),
            gripper_state: publisher!(GripperState),
            request: publisher!(PlanRequest),
            plan: publisher!(Plan),
            status: publisher!(ExecutorStatus),
            _node: node,
        }
    }

    fn send_all(&self) {
        send_bad(&self.tags);
        send_bad(&self.estimate);
        send_bad(&self.joint_cmd);
        send_bad(&self.joint_state);
        send_bad(&self.gripper_cmd);
        send_bad(&self.gripper_state);
        send_bad(&self.request);
        send_bad(&self.plan);
        send_bad(&self.status);
    }
}

/// Malformed messages published on every service of a running system (all nine topics,
/// every 50 ms): each receiving process drops and counts them (the report's
/// `rejected_messages` is non-zero for the sim, the estimator, the planner, the executor and
/// the launcher), and the run still reaches its goal.
#[test]
fn malformed_messages_are_rejected_and_counted_the_run_succeeds() {
    let _g = serial();
    let inst = instance("malformed");
    let goal = PART_FOLD.to_string();
    let done = std::sync::atomic::AtomicBool::new(false);
    let (sent, (out, v)) = std::thread::scope(|s| {
        let sender = s.spawn(|| {
            let hostile = Hostile::new(&inst);
            let mut sent = 0u64;
            while !done.load(std::sync::atomic::Ordering::SeqCst) {
                hostile.send_all();
                sent += 1;
                std::thread::sleep(Duration::from_millis(50));
            }
            sent
        });
        std::thread::sleep(Duration::from_millis(100));
        let r = msp_run(&inst, &["--goal", &goal]);
        done.store(true, std::sync::atomic::Ordering::SeqCst);
        (sender.join().expect("sender"), r)
    });
    assert!(sent > 10, "{sent} bursts sent");
    assert_success(&out, &v);
    for who in ["sim", "estimator", "planner", "executor", "launcher"] {
        let n = v["rejected_messages"][who].as_u64().unwrap_or(0);
        assert!(n > 0, "{who} rejected nothing: {}", show(&v));
    }
}

/// What the other-user probe found, as one JSON line on stdout.
const PROBE_ENV: &str = "MSP_PROBE_INSTANCE";

/// The probe (run as another OS user by the next test; ignored otherwise): tries to open the
/// instance's `JointCommand` service and publish a command, and to open each of the shared
/// memory files listed in `MSP_PROBE_SHM` for writing; prints what happened.
#[test]
#[ignore = "run by other_user_cannot_open_the_services_or_command"]
fn probe_other_user() {
    let Ok(inst) = std::env::var(PROBE_ENV) else {
        return;
    };
    let mut out = serde_json::Map::new();
    let published = (|| -> Result<(), String> {
        let node = NodeBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| format!("node: {e:?}"))?;
        let names = ServiceNames::new(&inst).map_err(|e| e.to_string())?;
        let service =
            open_service::<_, JointCommand>(&node, &names).map_err(|e| format!("open: {e}"))?;
        let mut publisher = MessagePublisher::new(&service).map_err(|e| format!("{e}"))?;
        let cmd = JointCommand::from_slices(0.0, &[0.0], &[0.0], &[0.0]).unwrap();
        publisher.send_copy(&cmd).map_err(|e| format!("{e}"))?;
        Ok(())
    })();
    out.insert(
        "published".into(),
        match published {
            Ok(()) => Value::Bool(true),
            Err(e) => Value::String(e),
        },
    );
    let shm = std::env::var("MSP_PROBE_SHM").unwrap_or_default();
    let mut opened = 0;
    let mut denied = 0;
    for path in shm.split(':').filter(|p| !p.is_empty()) {
        match std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
        {
            Ok(_) => opened += 1,
            Err(e) if e.kind() == std::io::ErrorKind::PermissionDenied => denied += 1,
            Err(_) => {}
        }
    }
    out.insert("shm_opened".into(), opened.into());
    out.insert("shm_denied".into(), denied.into());
    println!("PROBE {}", Value::Object(out));
}

/// Runs the probe test of this executable as `user` (via `setpriv`), returns its JSON line.
fn probe_as(user: Option<(u32, u32)>, inst: &str, shm: &[PathBuf]) -> Value {
    let exe = std::env::current_exe().unwrap();
    let mut cmd = match user {
        Some((uid, gid)) => {
            let mut c = Command::new("setpriv");
            c.args([
                format!("--reuid={uid}"),
                format!("--regid={gid}"),
                "--clear-groups".to_string(),
            ])
            .arg(&exe);
            c
        }
        None => Command::new(&exe),
    };
    let shm: Vec<String> = shm.iter().map(|p| p.display().to_string()).collect();
    let out = cmd
        .args(["probe_other_user", "--exact", "--ignored", "--nocapture"])
        .env(PROBE_ENV, inst)
        .env("MSP_PROBE_SHM", shm.join(":"))
        .current_dir("/")
        .output()
        .expect("probe runs");
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find_map(|l| l.strip_prefix("PROBE "))
        .unwrap_or_else(|| {
            panic!(
                "probe printed nothing: {text}\n{}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    serde_json::from_str(line).expect("probe JSON")
}

/// A process of another OS user (`nobody`) cannot open a running system's services or publish
/// a command, and cannot open its shared memory for writing (iceoryx2 creates it owner-only:
/// its `dev_permissions` feature is off). Control: the same probe as the owner publishes. Runs
/// where the test runs as root (it must change user); elsewhere it prints why it is skipped.
#[test]
fn other_user_cannot_open_the_services_or_command() {
    let _g = serial();
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        println!("skipped: not root, cannot run a process as another user");
        return;
    }
    if Command::new("setpriv").arg("--version").output().is_err() {
        println!("skipped: no setpriv on this machine");
        return;
    }
    let inst = instance("other_user");
    let started = std::time::SystemTime::now() - Duration::from_secs(1);
    let sim = children::spawn(
        "sim",
        &binary("sim"),
        &["--instance".to_string(), inst.clone()],
    )
    .expect("sim starts");
    // The sim's services exist once it publishes.
    let node = node();
    let names = ServiceNames::new(&inst).unwrap();
    let mut js =
        MessageSubscriber::new(&open_service::<_, JointState>(&node, &names).unwrap()).unwrap();
    let until = Instant::now() + Duration::from_secs(30);
    while !matches!(js.receive(), Ok(Some(_))) {
        assert!(Instant::now() < until, "the sim never published");
        std::thread::sleep(Duration::from_millis(5));
    }
    // The shared memory segments of this run: iceoryx2's files in /dev/shm created since the
    // sim started (iceoryx2's one machine-wide id counter, `..._node..._global_mgmt`, is older
    // and open to all by design; it holds no data of a service).
    let shm: Vec<PathBuf> = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(Result::ok)
                .filter(|e| {
                    e.file_name()
                        .to_str()
                        .is_some_and(|n| n.starts_with("iox2"))
                        && e.metadata()
                            .and_then(|m| m.modified())
                            .is_ok_and(|t| t >= started)
                })
                .map(|e| e.path())
                .collect()
        })
        .unwrap_or_default();
    assert!(
        !shm.is_empty(),
        "no iceoryx2 shared memory found in /dev/shm"
    );
    for p in &shm {
        use std::os::unix::fs::PermissionsExt;
        if let Ok(m) = std::fs::metadata(p) {
            assert_eq!(
                m.permissions().mode() & 0o077,
                0,
                "{} is open to group or others",
                p.display()
            );
        }
    }
    let owner = probe_as(None, &inst, &[]);
    assert_eq!(
        owner["published"], true,
        "control: the owner publishes: {owner}"
    );
    let other = probe_as(Some((65534, 65534)), &inst, &shm);
    println!("as the owner: {owner}; as nobody: {other}");
    assert_ne!(
        other["published"], true,
        "nobody published a command: {other}"
    );
    assert_eq!(
        other["shm_opened"], 0,
        "nobody opened shared memory: {other}"
    );
    assert!(other["shm_denied"].as_u64().unwrap() > 0, "{other}");
    let f = sim.finish(Duration::from_secs(5));
    assert_eq!(f.code, Some(0), "{:?}", f.stderr_tail);
}

/// `msp bench ipc --json`: both transports, each spinning and waiting, measured in one run, with
/// the fields BENCHMARKS.md records (the figures themselves are a benchmark's, not asserted
/// here).
#[test]
fn bench_ipc_reports_both_transports() {
    let _g = serial();
    let out = Command::new(binary("msp"))
        .args([
            "bench",
            "ipc",
            "--json",
            "--round-trips",
            "500",
            "--rounds",
            "2",
        ])
        .env_remove("CARGO")
        .output()
        .expect("msp runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    for k in [
        "iceoryx2_p50_us",
        "iceoryx2_p99_us",
        "iceoryx2_max_us",
        "uds_p50_us",
        "uds_p99_us",
        "uds_max_us",
    ] {
        let x = v[k].as_f64().unwrap_or(f64::NAN);
        assert!(x > 0.0 && x.is_finite(), "{k} = {x}: {v}");
    }
    assert!(v["iceoryx2_p50_us"].as_f64() <= v["iceoryx2_p99_us"].as_f64());
    // every variant measured, its percentiles in order; the goal's figures are the spinning
    // iceoryx2 pair's and the blocking socket's
    for variant in [
        "iceoryx2_spin",
        "iceoryx2_yield",
        "uds_blocking",
        "uds_spin",
    ] {
        let f = &v[variant];
        let p: Vec<f64> = ["p50_us", "p99_us", "p999_us", "max_us"]
            .iter()
            .map(|k| f[*k].as_f64().unwrap_or(f64::NAN))
            .collect();
        assert!(
            p[0] > 0.0 && p.windows(2).all(|w| w[0] <= w[1]) && p[3].is_finite(),
            "{variant}: {f}"
        );
    }
    assert_eq!(v["iceoryx2_p99_us"], v["iceoryx2_spin"]["p99_us"]);
    assert_eq!(v["uds_p99_us"], v["uds_blocking"]["p99_us"]);
    assert!(v["pinned"].is_boolean(), "{v}");
    assert_eq!(v["round_trips"], 500);
}

/// Reads a PNG's size and RGB pixels with the `png` crate (not the launcher's code).
fn decode_png(path: &std::path::Path) -> (u32, u32, Vec<[u8; 3]>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("PNG pixel data");
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    let px = buf[..info.buffer_size()]
        .chunks(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, px)
}

/// `msp run --render DIR` on a part fold: the simulator and the executor record the run, the
/// launcher draws its three plots into DIR and lists them in the report; each decodes at the
/// size `msp/src/render/run_plots.rs` documents, and the chair plot shows the estimated
/// angle's colour (the estimates the launcher recorded).
#[test]
fn a_rendered_run_draws_its_three_plots() {
    let _g = serial();
    let dir = std::env::temp_dir().join(format!("msp_tests_render_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let dir_s = dir.display().to_string();
    let (out, v) = msp_run(&instance("render"), &["--goal", "0.6", "--render", &dir_s]);
    assert_success(&out, &v);
    assert_eq!(v["render"]["dir"], dir_s.as_str(), "{}", show(&v));
    assert!(v["render"]["errors"].is_null(), "{}", show(&v));
    let files: Vec<&str> = v["render"]["files"]
        .as_array()
        .expect("render.files")
        .iter()
        .map(|f| f.as_str().expect("a path"))
        .collect();
    let names: Vec<String> = files
        .iter()
        .map(|f| {
            let p = std::path::Path::new(f);
            assert_eq!(p.parent(), Some(dir.as_path()), "{f}");
            p.file_name().unwrap().to_string_lossy().into_owned()
        })
        .collect();
    assert_eq!(names, ["joints.png", "chair.png", "lateness.png"]);
    // two arms of seven joints: 4 panels of 380 x 160 under a 40 px title
    assert_eq!(decode_png(&dir.join("joints.png")).0, 4 * 380);
    assert_eq!(decode_png(&dir.join("joints.png")).1, 40 + 7 * 160);
    let (w, h, chair) = decode_png(&dir.join("chair.png"));
    assert_eq!((w, h), (1200, 560));
    let estimated = [240, 130, 0];
    assert!(
        chair.iter().filter(|p| **p == estimated).count() > 50,
        "the estimated angle is drawn"
    );
    assert_eq!(
        {
            let (w, h, _) = decode_png(&dir.join("lateness.png"));
            (w, h)
        },
        (900, 480)
    );
    // the recordings behind them: the simulator's at 100 Hz of its own time for the whole
    // run (a simulator that overran on a busy machine, counted as its `overruns`, simulated
    // less time than the executor executed: 689 samples for 7.9 s executed once)
    let sim_lines = std::fs::read_to_string(dir.join("sim.jsonl"))
        .expect("sim.jsonl")
        .lines()
        .count();
    let sim_time = report_of(&v, "sim")["sim_time_s"]
        .as_f64()
        .expect("sim_time_s");
    assert!(
        sim_lines as f64 >= 99.0 * sim_time,
        "{sim_lines} samples for {sim_time} s simulated"
    );
    let executed = v["executed_s"].as_f64().expect("executed_s");
    assert!(
        sim_time >= 0.5 * executed,
        "the simulator ran {sim_time} s of the {executed} s executed"
    );
    let exec = std::fs::read_to_string(dir.join("executor.jsonl")).expect("executor.jsonl");
    assert!(
        exec.lines()
            .last()
            .is_some_and(|l| l.contains("\"lateness\"")),
        "the histogram closes the executor's recording"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
