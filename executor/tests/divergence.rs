//! Each divergence kind injected into the plant during the fold is detected within its
//! configured number of cycles; the stop stays within limits and ends at zero velocity; the
//! plan request carries the current state; a new plan (from the real planner, from that
//! request) is followed to the goal.

mod common;

use common::*;
use executor::plant::PlantConfig;
use executor::telemetry::Record;
use executor::{Reason, State};
use ipc_types::{PlanRequest, StepKind, NO_GRASP};

/// The first transition with a divergence reason.
fn divergence(recs: &[executor::Record]) -> executor::telemetry::Transition {
    *transitions(recs)
        .iter()
        .find(|t| t.to == State::Stopping)
        .expect("a divergence was detected")
}

/// Runs until the request goes out; checks the stop and returns the request.
fn until_request(
    run: &mut Run,
    cmds: &mut Vec<Cmd>,
    recs: &mut Vec<executor::Record>,
) -> PlanRequest {
    let ok = run.h.out.request_ready || run_until(run, 20_000, cmds, recs, |h| h.out.request_ready);
    assert!(ok, "no plan request: {:#?}", transitions(recs));
    let last = cmds.last().unwrap();
    assert!(
        last.v.iter().all(|&v| v == 0.0),
        "not at rest when replanning"
    );
    assert!(last.a.iter().all(|&a| a == 0.0));
    check_limits(cmds, run.h.exec.limits(), config().dt()).unwrap();
    run.h.out.request
}

fn check_request(run: &Run, r: &PlanRequest, stance: [u32; 2]) {
    // the request carries the joint state measured at the start of its cycle; the plant has
    // since applied that cycle's command, the last (sub-micro-radian) step of the stop
    for (a, b) in r.robot.positions().iter().zip(run.h.plant.joints()) {
        assert!((a - b).abs() < 1e-6, "request joints {a} vs measured {b}");
    }
    assert_eq!(r.grippers.grippers().len(), 2);
    assert_eq!(r.stance(), &stance);
    let (_, folded) = chair_limits();
    assert_eq!(r.goal_angle, folded);
    assert!(r.request_id > 0);
}

/// Answers the request with the planner and runs the new plan to the goal.
fn follow_new_plan(
    run: &mut Run,
    r: &PlanRequest,
    cmds: &mut Vec<Cmd>,
    recs: &mut Vec<executor::Record>,
) -> planner::Plan {
    let plan = answer(run, r, fold_plan());
    let ok = run_until(run, 200_000, cmds, recs, |h| {
        is_state(h, State::Done) || is_state(h, State::Fault)
    });
    assert!(ok);
    assert_eq!(run.h.exec.state(), State::Done, "{:#?}", transitions(recs));
    let accepted = transitions(recs)
        .iter()
        .filter(|t| t.reason == Reason::PlanAccepted)
        .count();
    assert_eq!(accepted, 2, "the new plan was not taken");
    check_limits(cmds, run.h.exec.limits(), config().dt()).unwrap();
    let (_, folded) = chair_limits();
    assert!(
        (run.h.plant.chair_angle() - folded).abs() < 0.02,
        "chair at {}",
        run.h.plant.chair_angle()
    );
    plan
}

#[test]
fn a_blocked_joint_is_a_tracking_error_within_n_cycles() {
    let cfg = config();
    let mut run = harness(fold_plan(), cfg.clone());
    let j = busiest_joint();
    run.h.plant.faults.blocked_joint = Some((300, j));
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    run_until(&mut run, 20_000, &mut cmds, &mut recs, |h| {
        h.exec.state() == State::Stopping
    });
    let d = divergence(&recs);
    assert_eq!(d.reason, Reason::TrackingError);
    // independently: the measured joint (frozen from the state after cycle 299) against the
    // command of the cycle before
    let frozen = cmds[299].q[j];
    let k1 = (301..cmds.len())
        .find(|&k| (frozen - cmds[k - 1].q[j]).abs() > cfg.monitor.tracking_error)
        .expect("the error exceeds the threshold");
    let n = u64::from(cfg.monitor.tracking_cycles);
    assert!(
        d.cycle >= k1 as u64 && d.cycle < k1 as u64 + n,
        "exceeded at cycle {k1}, detected at {}",
        d.cycle
    );
    run.h.plant.faults.blocked_joint = None;
    let r = until_request(&mut run, &mut cmds, &mut recs);
    check_request(&run, &r, [NO_GRASP, NO_GRASP]);
    follow_new_plan(&mut run, &r, &mut cmds, &mut recs);
}

/// A joint that stays blocked through the stop (an arm stalled against the chair): the arm
/// comes to rest short of the held command, so after `settle_cycles` the executor holds it
/// where it is (the command moves to the measured joints, within the limits, and settles),
/// and the request carries those joints; before, the replan faulted with `NotSettled`.
/// Unblocked after the request, the new plan from there is followed to the goal.
#[test]
fn an_arm_blocked_through_the_stop_is_held_where_it_is_and_replanned_from_there() {
    let cfg = config();
    let mut run = harness(fold_plan(), cfg.clone());
    let j = busiest_joint();
    run.h.plant.faults.blocked_joint = Some((300, j));
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    let r = until_request(&mut run, &mut cmds, &mut recs);
    assert_eq!(divergence(&recs).reason, Reason::TrackingError);
    let t = transitions(&recs);
    let stopped = t
        .iter()
        .find(|t| t.reason == Reason::StopComplete)
        .expect("the stop completed");
    let hold = t
        .iter()
        .find(|t| t.reason == Reason::HoldAtMeasured)
        .unwrap_or_else(|| panic!("held where it is: {t:#?}"));
    assert_eq!((hold.from, hold.to), (State::Replanning, State::Replanning));
    assert_eq!(
        hold.cycle,
        stopped.cycle + u64::from(cfg.monitor.settle_cycles),
        "after the settle wait"
    );
    assert_eq!(run.h.exec.holds_at_measured(), 1);
    // the stop held the command past the blocked joint; the request carries where it is
    let held = cmds[stopped.cycle as usize].q[j];
    let at = run.h.plant.joints()[j];
    assert!(
        (held - at).abs() > cfg.monitor.tracking_error,
        "held {held}, blocked at {at}"
    );
    assert!((r.robot.positions()[j] - at).abs() < 1e-9);
    check_request(&run, &r, [NO_GRASP, NO_GRASP]);
    run.h.plant.faults.blocked_joint = None;
    follow_new_plan(&mut run, &r, &mut cmds, &mut recs);
}

/// Only an arm at rest is held where it is, and once: a joint that creeps on by itself after
/// the stop (a back-driven joint, a failing brake) faults `NotSettled` after `settle_cycles`,
/// with no hold; an arm held where it stopped that moves on and stops short again is not held a
/// second time (`NotSettled` after the move to the measured joints and `settle_cycles`).
#[test]
fn an_arm_still_moving_or_stopped_short_twice_is_not_held_and_faults_not_settled() {
    let cfg = config();
    let j = busiest_joint();
    let settle = u64::from(cfg.monitor.settle_cycles);
    for held_first in [false, true] {
        let mut run = harness(fold_plan(), cfg.clone());
        let (mut cmds, mut recs) = (Vec::new(), Vec::new());
        if held_first {
            run.h.plant.faults.blocked_joint = Some((300, j));
            assert!(run_until(&mut run, 20_000, &mut cmds, &mut recs, |h| {
                h.exec.holds_at_measured() == 1
            }));
            // as the command comes to it the arm creeps 10 mrad and stops again: at rest, short
            // of where it was held
            run.h.plant.faults.blocked_joint = None;
            run.h.plant.faults.drifting_joint = Some((cmds.len() as u64, j, 0.1));
            run_until(&mut run, 100, &mut cmds, &mut recs, |_| false);
            run.h.plant.faults.drifting_joint = None;
            run.h.plant.faults.blocked_joint = Some((cmds.len() as u64, j));
        } else {
            run.h.plant.faults.drifting_joint = Some((300, j, 0.1));
        }
        assert!(run_until(&mut run, 20_000, &mut cmds, &mut recs, |h| {
            is_state(h, State::Fault)
        }));
        let t = transitions(&recs);
        let fault = t.last().unwrap();
        assert_eq!(fault.reason, Reason::NotSettled, "{t:#?}");
        assert_eq!(divergence(&recs).reason, Reason::TrackingError);
        assert_eq!(
            run.h.exec.holds_at_measured(),
            u32::from(held_first),
            "{t:#?}"
        );
        // the wait that ran out: from the stop's end, or from the end of the move to the
        // measured joints (the command at rest from then on)
        let waited_from = if held_first {
            let hold = t
                .iter()
                .find(|t| t.reason == Reason::HoldAtMeasured)
                .unwrap();
            let moving = |c: u64| cmds[c as usize].v.iter().any(|&v| v != 0.0);
            let last_moving = (hold.cycle..fault.cycle)
                .rev()
                .find(|&c| moving(c))
                .expect("the command moved to the measured joints");
            last_moving + 1
        } else {
            t.iter()
                .find(|t| t.reason == Reason::StopComplete)
                .expect("the stop completed")
                .cycle
        };
        assert_eq!(fault.cycle, waited_from + settle, "{t:#?}");
        assert!(!run.h.out.request_ready, "no request from a moving arm");
        let last = cmds.last().unwrap();
        assert!(last.v.iter().all(|&v| v == 0.0), "the command holds still");
        check_limits(&cmds, run.h.exec.limits(), cfg.dt()).unwrap();
    }
}

/// The hold is decided on a fresh joint state: a state a few cycles late when the settle wait
/// runs out (a busy simulator or driver) delays the decision to the first fresh one, and the
/// arm is held where it is rather than faulted `NotSettled` (the likely cause of a closed-loop
/// block run on a busy machine that ended `NotSettled` with its arm blocked, so at rest: the
/// decision took a state one cycle old).
#[test]
fn a_joint_state_late_when_the_settle_wait_ends_delays_the_hold_and_does_not_fault() {
    let cfg = config();
    let settle = u64::from(cfg.monitor.settle_cycles);
    let mut run = harness(fold_plan(), cfg.clone());
    run.h.plant.faults.blocked_joint = Some((300, busiest_joint()));
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    assert!(run_until(&mut run, 20_000, &mut cmds, &mut recs, |h| {
        is_state(h, State::Replanning)
    }));
    let stopped = transitions(&recs)
        .iter()
        .find(|t| t.reason == Reason::StopComplete)
        .expect("the stop completed")
        .cycle;
    // silent from two cycles before the wait runs out to three after it (under the
    // joint-state timeout)
    let (from, until) = (stopped + settle - 2, stopped + settle + 3);
    assert!(until - from < u64::from(cfg.monitor.joint_state_timeout_cycles));
    run.h.plant.faults.silent_joints_from = Some(from);
    run.h.plant.faults.silent_joints_until = Some(until);
    let r = until_request(&mut run, &mut cmds, &mut recs);
    let t = transitions(&recs);
    assert!(t.iter().all(|t| t.to != State::Fault), "{t:#?}");
    let hold = t
        .iter()
        .find(|t| t.reason == Reason::HoldAtMeasured)
        .unwrap_or_else(|| panic!("held where it is: {t:#?}"));
    assert!(
        (until..until + 3).contains(&hold.cycle),
        "held at cycle {}, the state back at {until}",
        hold.cycle
    );
    assert_eq!(run.h.exec.holds_at_measured(), 1);
    assert!(r.request_id > 0);
    check_request(&run, &r, [NO_GRASP, NO_GRASP]);
}

/// The move to the measured joints ends first, like a stop: a planner lost during it faults
/// `PlannerLost` when it has ended, and a joint state silent during it is waited for after it;
/// either way every command stays within the limits and the arms come to rest.
#[test]
fn a_planner_lost_or_a_silent_joint_state_during_the_hold_waits_for_its_end() {
    for lost in [true, false] {
        let cfg = config();
        let mut run = harness(fold_plan(), cfg.clone());
        run.h.plant.faults.blocked_joint = Some((300, busiest_joint()));
        let (mut cmds, mut recs) = (Vec::new(), Vec::new());
        assert!(run_until(&mut run, 20_000, &mut cmds, &mut recs, |h| {
            h.exec.holds_at_measured() == 1
        }));
        let hold_at = cmds.len() as u64;
        // the move is under way
        run_until(&mut run, 20, &mut cmds, &mut recs, |_| false);
        assert!(cmds.last().unwrap().v.iter().any(|&v| v != 0.0));
        if lost {
            run.h.exec.report_planner_lost();
            assert!(run_until(&mut run, 20_000, &mut cmds, &mut recs, |h| {
                is_state(h, State::Fault)
            }));
            let t = transitions(&recs);
            let fault = t.last().unwrap();
            assert_eq!(fault.reason, Reason::PlannerLost, "{t:#?}");
            assert!(fault.cycle > hold_at + 10, "after the move: {t:#?}");
        } else {
            let k = cmds.len() as u64;
            run.h.plant.faults.silent_joints_from = Some(k);
            run.h.plant.faults.silent_joints_until = Some(k + 30);
            let r = until_request(&mut run, &mut cmds, &mut recs);
            let t = transitions(&recs);
            assert!(t.iter().all(|t| t.to != State::Fault), "{t:#?}");
            assert!(r.request_id > 0);
        }
        let last = cmds.last().unwrap();
        assert!(last.v.iter().all(|&v| v == 0.0), "at rest");
        check_limits(&cmds, run.h.exec.limits(), cfg.dt()).unwrap();
    }
}

#[test]
fn a_knocked_chair_is_detected_and_replanned_from_its_new_angle() {
    let cfg = config();
    let mut run = harness(fold_plan(), cfg.clone());
    run.h.plant.faults.chair_bump = Some((500, 0.15));
    let expected = fold_plan().steps[0].object_from[0];
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    let mut k1 = None;
    for k in 0..20_000u64 {
        if let Some(e) = run.h.plant.inputs().chair {
            if k1.is_none() && (e.angle - expected).abs() > cfg.monitor.chair_error {
                k1 = Some(k);
            }
        }
        let w = run.h.step();
        cmds.push(record(&run.h, w.cycle));
        drain(&run.queue, &mut recs);
        if run.h.exec.state() == State::Stopping || run.h.exec.state() == State::Replanning {
            break;
        }
    }
    let d = divergence(&recs);
    assert_eq!(d.reason, Reason::ChairMoved);
    let k1 = k1.unwrap();
    assert!(
        d.cycle >= k1 && d.cycle < k1 + u64::from(cfg.monitor.chair_cycles),
        "seen at {k1}, detected at {}",
        d.cycle
    );
    let r = until_request(&mut run, &mut cmds, &mut recs);
    check_request(&run, &r, [NO_GRASP, NO_GRASP]);
    assert!((r.chair.angle - run.h.plant.chair_angle()).abs() < 1e-12);
    follow_new_plan(&mut run, &r, &mut cmds, &mut recs);
}

/// A knock that lands the chair on the free left arm (0.44 rad, about 1.4 s into the first
/// transfer; the cycles where it does were found by knocking every 30 cycles, and move with
/// the transfer the planner finds): the request's start is in contact with the chair, the new
/// plan first moves that arm out of the contact (the planner's escape), and the executor
/// follows it to the goal.
#[test]
fn a_chair_knocked_onto_a_free_arm_is_escaped_and_the_fold_reaches_the_goal() {
    let cfg = config();
    let (_, folded) = chair_limits();
    for at in [1390u64, 1420, 1450] {
        let mut run = harness(fold_plan(), cfg.clone());
        run.h.plant.faults.chair_bump = Some((at, 0.44));
        let (mut cmds, mut recs) = (Vec::new(), Vec::new());
        let r = until_request(&mut run, &mut cmds, &mut recs);
        assert_eq!(divergence(&recs).reason, Reason::ChairMoved);
        check_request(&run, &r, [NO_GRASP, NO_GRASP]);
        let start = start_from_request(&r, fold_plan());
        let mut d = planner::chair::ChairDomain::new(
            setup().clone(),
            planner::chair::ChairConfig::default(),
            folded,
        )
        .unwrap();
        let contacts = d.start_contacts(&start);
        assert!(
            contacts.iter().all(|c| c.starts_with("robot/l_")) && !contacts.is_empty(),
            "knock at cycle {at}: the seat on the left arm, {contacts:?}"
        );
        let plan = follow_new_plan(&mut run, &r, &mut cmds, &mut recs);
        assert_eq!(plan.steps[0].kind, planner::StepKind::MoveArm);
        assert_eq!(plan.steps[0].arm.as_deref(), Some("left"));
    }
}

#[test]
fn a_grasp_that_closes_on_nothing_is_detected_after_the_settle_time_reopened_backed_off_and_replanned(
) {
    let cfg = config();
    let mut run = harness(fold_plan(), cfg.clone());
    let g = fold_plan().steps[0].gripper.unwrap();
    run.h.plant.faults.grasp_miss = Some(g);
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    run_until(&mut run, 20_000, &mut cmds, &mut recs, |h| {
        h.exec.state() != State::Executing { step: 0 } && h.exec.state() != State::Idle
    });
    let d = divergence(&recs);
    assert_eq!(d.reason, Reason::GraspEmpty);
    let close = cmds
        .iter()
        .find(|c| c.grip[g] == cfg.gripper.closed)
        .unwrap()
        .cycle;
    let settle = (cfg.gripper.settle_s / cfg.dt()).ceil() as u64;
    assert!(
        d.cycle >= close + settle - 1 && d.cycle <= close + settle + 1,
        "closed at {close}, detected at {}",
        d.cycle
    );
    run.h.plant.faults.grasp_miss = None;
    let r = until_request(&mut run, &mut cmds, &mut recs);
    check_request(&run, &r, [NO_GRASP, NO_GRASP]);
    assert_eq!(r.grippers.grippers()[g].holding, 0);
    // the gripper was opened again before the request ...
    assert!(
        cmds.last().unwrap().grip[g] == cfg.gripper.open,
        "the gripper is still commanded closed"
    );
    // ... and the arm backed off along the grasp's approach to the pre-grasp pose, the row
    // where the plan says the approach begins (a state of the plan: the planner joins it
    // again without a search), not along the whole step
    let wire = wire_plan(fold_plan());
    let approach = wire.steps()[0]
        .approach_start()
        .expect("the planner states the grasp's approach");
    assert!(
        approach > 0,
        "the grasp step has a transfer before its approach"
    );
    let pre_grasp = &fold_plan().steps[0].path[approach];
    let q = cmds.last().unwrap().q.clone();
    for (k, &id) in wire.joint_ids().iter().enumerate() {
        assert!(
            (q[id as usize] - pre_grasp[k]).abs() < cfg.path_tolerance,
            "joint {id} at {} rad, the approach begins at {} rad",
            q[id as usize],
            pre_grasp[k]
        );
    }
    // every back-off command stayed inside the limits and inside the step's tube
    check_limits(&cmds, run.h.exec.limits(), cfg.dt()).unwrap();
    let from = close as usize;
    for c in &cmds[from..] {
        let d = tube_distance(&wire, 0, &c.q);
        assert!(d <= cfg.path_tolerance + 1e-9, "left the tube by {d} rad");
    }
    follow_new_plan(&mut run, &r, &mut cmds, &mut recs);
}

/// Fingers that need longer than the settle time to reach the chair (0.55 s here against
/// 0.3 s) still grasp: the gripper is judged each cycle until it holds or closes on nothing,
/// never on a fixed timer (the cause of spurious empty grasps against the simulator, whose
/// fingers needed 0.30 s, the settle time to the cycle).
#[test]
fn a_gripper_slower_than_the_settle_time_still_grasps_and_the_fold_completes() {
    let cfg = config();
    let plant = executor::plant::PlantConfig {
        gripper_speed: 0.1,
        ..Default::default()
    };
    let travel = (cfg.gripper.open - plant.object_width) / plant.gripper_speed;
    assert!(
        travel > 1.5 * cfg.gripper.settle_s,
        "the test needs a slow gripper"
    );
    let mut run = harness_with(fold_plan(), cfg, plant);
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    let done = run_until(&mut run, 200_000, &mut cmds, &mut recs, |h| {
        is_state(h, State::Done) || is_state(h, State::Fault)
    });
    let t = transitions(&recs);
    assert!(done, "the fold did not finish: {t:#?}");
    assert_eq!(run.h.exec.state(), State::Done, "{t:#?}");
    assert!(
        t.iter().all(|t| t.to != State::Stopping),
        "a divergence with a slow gripper: {t:#?}"
    );
}

/// The fold on a plant whose fingers (almost) do not move, and the first grasp's gripper.
fn fold_with_a_stuck_gripper() -> (executor::ExecutorConfig, Run, usize) {
    let cfg = config();
    let plant = executor::plant::PlantConfig {
        gripper_speed: 1e-9,
        ..Default::default()
    };
    let run = harness_with(fold_plan(), cfg.clone(), plant);
    (cfg, run, fold_plan().steps[0].gripper.unwrap())
}

/// A gripper that does not move faults the executor at `gripper.timeout_s` after its command
/// (no new plan helps it), holding the arms where they are.
#[test]
fn a_stuck_gripper_faults_at_the_gripper_timeout() {
    let (cfg, mut run, g) = fold_with_a_stuck_gripper();
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    let done = run_until(&mut run, 50_000, &mut cmds, &mut recs, |h| {
        is_state(h, State::Fault) || is_state(h, State::Done)
    });
    let t = transitions(&recs);
    assert!(done, "{t:#?}");
    let fault = t.last().unwrap();
    assert_eq!(fault.to, State::Fault, "{t:#?}");
    let close = cmds
        .iter()
        .find(|c| c.grip[g] == cfg.gripper.closed)
        .unwrap()
        .cycle;
    assert_gripper_stuck(fault, close, &cfg, &cmds);
}

/// `fault` is `GripperStuck`, one gripper timeout after cycle `since` (to the cycle), with the
/// arms at rest.
fn assert_gripper_stuck(
    fault: &executor::telemetry::Transition,
    since: u64,
    cfg: &executor::ExecutorConfig,
    cmds: &[Cmd],
) {
    assert_eq!(fault.reason, Reason::GripperStuck, "{fault:?}");
    let timeout = (cfg.gripper.timeout_s / cfg.dt()).ceil() as u64;
    assert!(
        fault.cycle + 1 >= since + timeout && fault.cycle <= since + timeout + 1,
        "the wait began at {since}, faulted at {}",
        fault.cycle
    );
    let last = cmds.last().unwrap();
    assert!(last.v.iter().all(|&v| v == 0.0), "the arms hold still");
}

/// The planner lost while a step runs at speed (the node reports it; here the test does): the
/// arms stop on their path within the limits, come to rest, and the executor faults with
/// `PlannerLost` without asking for a plan. Lost while replanning: a fault at once.
#[test]
fn a_planner_lost_mid_step_stops_the_arms_on_the_path_and_faults_at_rest() {
    let cfg = config();
    let wire = wire_plan(fold_plan());
    let mut run = harness(fold_plan(), cfg.clone());
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    // well into step 0, the arms moving
    run_until(&mut run, 20_000, &mut cmds, &mut recs, |h| {
        h.exec.state() == State::Executing { step: 0 }
            && h.out.joints.velocities().iter().any(|v| v.abs() > 0.2)
    });
    let moving = cmds
        .last()
        .unwrap()
        .v
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        moving > 0.2,
        "the arms move when the planner is lost ({moving} rad/s)"
    );
    let lost_at = cmds.len();
    run.h.exec.report_planner_lost();
    let mut asked = false;
    let done = run_until(&mut run, 20_000, &mut cmds, &mut recs, |h| {
        asked |= h.out.request_ready;
        is_state(h, State::Fault)
    });
    let t = transitions(&recs);
    assert!(done, "{t:#?}");
    assert!(!asked, "no plan is asked for without a planner");
    let stop = t.iter().find(|t| t.to == State::Stopping).expect("a stop");
    assert_eq!(stop.reason, Reason::PlannerLost);
    assert_eq!(
        stop.cycle, lost_at as u64,
        "the stop begins in the next cycle"
    );
    let fault = t.last().unwrap();
    assert_eq!(
        (fault.to, fault.reason),
        (State::Fault, Reason::PlannerLost)
    );
    check_limits(&cmds, run.h.exec.limits(), cfg.dt()).unwrap();
    for c in &cmds[lost_at..] {
        let d = tube_distance(&wire, 0, &c.q);
        assert!(d <= cfg.path_tolerance + 1e-9, "left the tube by {d} rad");
    }
    let last = cmds.last().unwrap();
    assert!(last.v.iter().all(|&v| v == 0.0), "at rest at the fault");
    assert!(last.a.iter().all(|&a| a == 0.0));

    // lost while waiting for a plan: the fault comes in the next cycle
    let mut run = harness(fold_plan(), cfg.clone());
    run.h.plan_ready = false;
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    run_until(&mut run, 100, &mut cmds, &mut recs, |h| {
        is_state(h, State::Replanning)
    });
    run.h.exec.report_planner_lost();
    run_until(&mut run, 1, &mut cmds, &mut recs, |_| true);
    let fault = *transitions(&recs).last().unwrap();
    assert_eq!(
        (fault.to, fault.reason),
        (State::Fault, Reason::PlannerLost)
    );
}

/// A joint state that never comes back: the arms stop at once (in the `joint_state_timeout_cycles`-th
/// cycle without one), the replan waits `joint_state_recovery_cycles` for the stream with the
/// arms held, and faults at rest.
#[test]
fn a_silent_joint_state_stops_at_once_and_faults() {
    let cfg = config();
    let mut run = harness(fold_plan(), cfg.clone());
    run.h.plant.faults.silent_joints_from = Some(400);
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    run_until(&mut run, 20_000, &mut cmds, &mut recs, |h| {
        h.exec.state() == State::Fault
    });
    let d = divergence(&recs);
    assert_eq!(d.reason, Reason::StaleJointState);
    let k = u64::from(cfg.monitor.joint_state_timeout_cycles);
    // the last joint state arrives in cycle 399; cycle 399 + k is the k-th without one
    assert_eq!(d.cycle, 399 + k);
    let last = transitions(&recs).last().copied().unwrap();
    assert_eq!(
        (last.to, last.reason),
        (State::Fault, Reason::StaleJointState)
    );
    // the status names the divergence with its own wire code
    assert_eq!(
        run.h.out.status.divergence(),
        Some(ipc_types::DivergenceKind::StaleJointState)
    );
    let c = cmds.last().unwrap();
    assert!(c.v.iter().all(|&v| v == 0.0));
    // it was moving when the stream stopped, so the stop took more than one cycle
    assert!(last.cycle > d.cycle);
    check_limits(&cmds, run.h.exec.limits(), cfg.dt()).unwrap();
}

/// A gap in the joint state longer than the timeout and than the stop it causes (a state
/// publisher descheduled on a busy machine; here from the first cycles of the fold, so the
/// stop is short): the arms stop at once, the stop ends inside the gap, the replan waits with
/// the arms held until the stream is back, then asks for a plan with the joints measured
/// after the gap, and the new plan is followed to the goal. Before, a stop that ended inside
/// the gap was a `Fault`.
#[test]
fn a_gap_in_the_joint_state_stops_then_replans_when_it_is_back() {
    let cfg = config();
    let (from, until) = (5, 300);
    let mut run = harness(fold_plan(), cfg.clone());
    run.h.plant.faults.silent_joints_from = Some(from);
    run.h.plant.faults.silent_joints_until = Some(until);
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    let r = until_request(&mut run, &mut cmds, &mut recs);
    let d = divergence(&recs);
    assert_eq!(d.reason, Reason::StaleJointState);
    let k = u64::from(cfg.monitor.joint_state_timeout_cycles);
    assert_eq!(d.cycle, from - 1 + k);
    let stopped = transitions(&recs)
        .iter()
        .find(|t| t.reason == Reason::StopComplete)
        .map(|t| t.cycle)
        .expect("the stop completes");
    assert!(
        stopped < until,
        "the stop ended in cycle {stopped}, after the gap"
    );
    let request_cycle = cmds.last().unwrap().cycle;
    assert!(
        (until..until + 5).contains(&request_cycle),
        "the request left in cycle {request_cycle}, the stream came back in cycle {until}"
    );
    check_request(&run, &r, [NO_GRASP, NO_GRASP]);
    assert!(transitions(&recs).iter().all(|t| t.to != State::Fault));
    follow_new_plan(&mut run, &r, &mut cmds, &mut recs);
}

/// A first plan asked for before any joint state came: no request leaves with an empty robot
/// state (the planner would refuse it); the request waits for the first joint state, and
/// with none within the joint-state timeout the executor faults. With the joint state, the
/// request carries it.
#[test]
fn no_plan_request_leaves_before_the_first_joint_state() {
    let cfg = config();
    let k = u64::from(cfg.monitor.joint_state_timeout_cycles);
    let (_, folded) = chair_limits();
    for silent in [true, false] {
        let mut run = harness(fold_plan(), cfg.clone());
        run.h.plan_ready = false;
        if silent {
            run.h.plant.faults.silent_joints_from = Some(0);
        }
        run.h.exec.request_plan(folded);
        let (mut cmds, mut recs) = (Vec::new(), Vec::new());
        let mut request = None;
        run_until(&mut run, 2 * k + 5, &mut cmds, &mut recs, |h| {
            if h.out.request_ready {
                request = Some(h.out.request);
            }
            request.is_some() || h.exec.state() == State::Fault
        });
        if silent {
            assert!(request.is_none(), "a request left without a joint state");
            let last = *transitions(&recs).last().unwrap();
            assert_eq!(
                (last.to, last.reason),
                (State::Fault, Reason::StaleJointState)
            );
            assert!(last.cycle <= k + 1, "faulted at cycle {}", last.cycle);
        } else {
            let r = request.expect("the request leaves with the joint state");
            assert_eq!(r.robot.len(), run.h.plant.joints().len());
        }
    }
}

/// A grasp that closes on nothing right before a chair step: the chair step's preparation had
/// begun in that grasp's gripper wait (ahead of it); the stop drops it with the plan, the
/// request holds the grasp taken before, and the new plan's chair steps prepare their own and
/// reach the goal.
#[test]
fn a_grasp_empty_before_a_chair_step_drops_its_preparation_ahead() {
    let cfg = config();
    let mut run = harness(fold_plan(), cfg.clone());
    let chair_step = first_chair_step() as usize;
    let grasp = &fold_plan().steps[chair_step - 1];
    assert_eq!(
        grasp.kind,
        planner::StepKind::Grasp,
        "a grasp before the chair step"
    );
    let g = grasp.gripper.unwrap();
    let first = &fold_plan().steps[0];
    assert_ne!(
        first.gripper,
        Some(g),
        "the other gripper took the first grasp"
    );
    run.h.plant.faults.grasp_miss = Some(g);
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    assert!(run_until(&mut run, 50_000, &mut cmds, &mut recs, |h| {
        h.exec.state() == State::Stopping
    }));
    assert_eq!(divergence(&recs).reason, Reason::GraspEmpty);
    let ahead = run.h.exec.chair_prep_cycles();
    assert!(
        ahead > 0,
        "the chair step's preparation began in the gripper wait"
    );
    run.h.plant.faults.grasp_miss = None;
    let r = until_request(&mut run, &mut cmds, &mut recs);
    let mut stance = [NO_GRASP; 2];
    stance[first.gripper.unwrap()] = first.grasp_id.unwrap();
    check_request(&run, &r, stance);
    follow_new_plan(&mut run, &r, &mut cmds, &mut recs);
    assert!(
        run.h.exec.chair_prep_cycles() > ahead,
        "the new plan's chair steps prepared their own"
    );
}

/// The first plan request waits for a chair estimate as precise as
/// `monitor.request_chair_std` (the plan is certified at the angle it carries): estimates of
/// 5 mrad until cycle 400 hold it back, and it leaves with the first settled one. An estimate
/// that never settles holds it back `monitor.request_chair_wait_cycles`, no longer; then it
/// leaves with the freshest estimate there is, counted as unsettled.
#[test]
fn a_plan_request_waits_for_a_settled_chair_estimate() {
    let cfg = config();
    let (_, folded) = chair_limits();
    let wait = u64::from(cfg.monitor.request_chair_wait_cycles);
    let every = executor::plant::PlantConfig::default().estimate_every;
    for settles_at in [Some(400), None] {
        let mut run = harness(fold_plan(), cfg.clone());
        run.h.plan_ready = false;
        run.h.plant.faults.unsettled_estimate = Some((settles_at.unwrap_or(u64::MAX), 0.005));
        // the harness published the plant's first estimate before the fault was set
        run.h.plant.start();
        run.h.exec.request_plan(folded);
        let (mut cmds, mut recs) = (Vec::new(), Vec::new());
        assert!(run_until(&mut run, 2 * wait, &mut cmds, &mut recs, |h| {
            h.out.request_ready
        }));
        let at = cmds.last().unwrap().cycle;
        let r = run.h.out.request;
        match settles_at {
            Some(c) => {
                assert!(
                    (c..=c + every).contains(&at),
                    "the request left in cycle {at}; estimates settle from cycle {c}"
                );
                assert!(r.chair.angle_std <= cfg.monitor.request_chair_std);
                assert_eq!(run.h.exec.unsettled_requests(), 0);
            }
            None => {
                assert!(
                    (wait..=wait + 1).contains(&at),
                    "the request left in cycle {at}, after a wait of {wait}"
                );
                assert_eq!(r.chair.angle_std, 0.005, "the freshest estimate");
                assert_eq!(run.h.exec.unsettled_requests(), 1);
            }
        }
        assert!(run.h.exec.chair_settle_waits() + 1 >= at);
        check_request(&run, &r, [NO_GRASP, NO_GRASP]);
    }
}

/// The fold's first chair step.
fn first_chair_step() -> u32 {
    fold_plan()
        .steps
        .iter()
        .position(|s| s.kind == planner::StepKind::MoveObject)
        .expect("the fold moves the chair") as u32
}

/// With the chair held, a replan does not wait for a precise estimate (the planner takes the
/// angle the held grasps imply): a gap in the joint state during the first chair step, with
/// every estimate at 5 mrad, is replanned as soon as the stream is back.
#[test]
fn a_replan_with_the_chair_held_does_not_wait_for_a_settled_estimate() {
    let cfg = config();
    let mut run = harness(fold_plan(), cfg.clone());
    let chair_step = first_chair_step();
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    assert!(run_until(&mut run, 50_000, &mut cmds, &mut recs, |h| {
        h.exec.state() == State::Executing { step: chair_step }
    }));
    let now = cmds.last().unwrap().cycle;
    let until = now + 300;
    run.h.plant.faults.unsettled_estimate = Some((u64::MAX, 0.005));
    run.h.plant.faults.silent_joints_from = Some(now + 1);
    run.h.plant.faults.silent_joints_until = Some(until);
    let waits = run.h.exec.chair_settle_waits();
    let r = until_request(&mut run, &mut cmds, &mut recs);
    assert_eq!(divergence(&recs).reason, Reason::StaleJointState);
    let at = cmds.last().unwrap().cycle;
    assert!(
        (until..until + 5).contains(&at),
        "the request left in cycle {at}, the stream came back in cycle {until}"
    );
    assert_eq!(r.chair.angle_std, 0.005);
    assert_eq!(
        run.h.exec.chair_settle_waits(),
        waits,
        "no wait for the estimate"
    );
    assert_eq!(run.h.exec.unsettled_requests(), 0);
    assert!(
        r.stance().iter().all(|&g| g != NO_GRASP),
        "{:?}",
        r.stance()
    );
}

/// A grasp on a link the chair joint does not move (the fold's first, on the chair's back)
/// does not fix the chair angle: a replan with only it held waits for a settled estimate as
/// one with nothing held does. A gap in the joint state during the second grasp, with
/// estimates at 5 mrad until 400 cycles after the stream is back, is replanned with the first
/// settled estimate.
#[test]
fn a_replan_holding_only_the_chairs_frame_waits_for_a_settled_estimate() {
    let cfg = config();
    let mut model = closure_model();
    let first = &fold_plan().steps[0];
    let (g0, id0) = (first.gripper.unwrap(), first.grasp_id.unwrap());
    assert!(
        !model.grasp_moves_with_chair(id0),
        "the fold's first grasp is on a link the chair joint does not move"
    );
    let mut run = harness(fold_plan(), cfg.clone());
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    assert!(run_until(&mut run, 50_000, &mut cmds, &mut recs, |h| {
        h.exec.state() == State::Executing { step: 1 }
    }));
    let now = cmds.last().unwrap().cycle;
    let (until, settles) = (now + 300, now + 700);
    run.h.plant.faults.unsettled_estimate = Some((settles, 0.005));
    run.h.plant.faults.silent_joints_from = Some(now + 1);
    run.h.plant.faults.silent_joints_until = Some(until);
    let r = until_request(&mut run, &mut cmds, &mut recs);
    assert_eq!(divergence(&recs).reason, Reason::StaleJointState);
    let at = cmds.last().unwrap().cycle;
    let every = executor::plant::PlantConfig::default().estimate_every;
    assert!(
        (settles..=settles + every).contains(&at),
        "the request left in cycle {at}; estimates settle from cycle {settles}"
    );
    assert!(r.chair.angle_std <= cfg.monitor.request_chair_std);
    let mut stance = [NO_GRASP; 2];
    stance[g0] = id0;
    check_request(&run, &r, stance);
    follow_new_plan(&mut run, &r, &mut cmds, &mut recs);
}

#[test]
fn a_stale_chair_estimate_starts_no_chair_step() {
    let cfg = config();
    let mut run = harness(fold_plan(), cfg.clone());
    let chair_step = first_chair_step();
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    run_until(&mut run, 50_000, &mut cmds, &mut recs, |h| {
        h.exec.state()
            == State::Executing {
                step: chair_step - 1,
            }
    });
    run.h.plant.faults.estimate_stale_from = Some(0);
    let begin = cmds.len();
    run_until(&mut run, 50_000, &mut cmds, &mut recs, |h| {
        h.out.request_ready
    });
    let d = divergence(&recs);
    assert_eq!(d.reason, Reason::StaleChairEstimate);
    // while the chair step waited, nothing moved and the chair angle command did not change
    let waiting: Vec<&Cmd> = cmds[begin..]
        .iter()
        .filter(|c| c.step == chair_step && c.state == ipc_types::ExecutorState::Executing)
        .collect();
    assert!(waiting.len() as u64 >= u64::from(cfg.monitor.chair_wait_cycles));
    for w in waiting.windows(2) {
        assert_eq!(w[0].q, w[1].q);
        assert!(w[1].v.iter().all(|&v| v == 0.0));
    }
    let r = run.h.out.request;
    assert_eq!(
        r.chair.stale, 1,
        "the request carries the freshest (stale) estimate"
    );
    let held: Vec<u32> = fold_plan().steps[..chair_step as usize]
        .iter()
        .filter(|s| s.kind == planner::StepKind::Grasp)
        .map(|s| s.grasp_id.unwrap())
        .collect();
    let mut expect = [NO_GRASP; 2];
    for s in &fold_plan().steps[..chair_step as usize] {
        if s.kind == planner::StepKind::Grasp {
            expect[s.gripper.unwrap()] = s.grasp_id.unwrap();
        }
    }
    assert_eq!(held.len(), 2);
    check_request(&run, &r, expect);
}

#[test]
fn a_slipped_grasp_shows_as_a_chair_that_does_not_follow() {
    let cfg = config();
    let mut run = harness(fold_plan(), cfg.clone());
    let wire = wire_plan(fold_plan());
    let chair_step = wire
        .steps()
        .iter()
        .position(|s| s.kind() == Some(StepKind::MoveObject))
        .unwrap() as u32;
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    run_until(&mut run, 50_000, &mut cmds, &mut recs, |h| {
        h.exec.state() == State::Executing { step: chair_step }
    });
    run.h.plant.faults.chair_slips_from = Some(0);
    // independently: the last estimate seen (while younger than the configured age) against
    // the range of the chair commands of chair_lag_s before its frame (the plant's estimates
    // state no age of their own, so the frame is the cycle the estimate came)
    let mut last_est: Option<(f64, usize)> = None;
    let mut k1 = None;
    for _ in 0..20_000 {
        let k = cmds.len();
        if let Some(e) = run.h.plant.inputs().chair {
            last_est = Some((e.angle, k));
        }
        if let (Some((a, at)), None) = (last_est, k1) {
            let age = (k - at) as f64 * cfg.dt();
            let fresh = age <= cfg.monitor.chair_max_age_s;
            let newest = (age / cfg.dt()).floor() as usize;
            let oldest = ((age + cfg.monitor.chair_lag_s) / cfg.dt()).ceil() as usize;
            if fresh
                && chair_window_error(&recs, newest, oldest + 1 - newest, a)
                    > cfg.monitor.chair_error
            {
                k1 = Some(k as u64);
            }
        }
        let w = run.h.step();
        cmds.push(record(&run.h, w.cycle));
        drain(&run.queue, &mut recs);
        if run.h.exec.state() != (State::Executing { step: chair_step }) {
            break;
        }
    }
    let d = divergence(&recs);
    assert_eq!(d.reason, Reason::ChairNotFollowing);
    let k1 = k1.expect("the error exceeded the threshold");
    assert!(
        d.cycle >= k1 && d.cycle < k1 + u64::from(cfg.monitor.chair_cycles),
        "exceeded at {k1}, detected at {}",
        d.cycle
    );
    let r = until_request(&mut run, &mut cmds, &mut recs);
    let mut expect = [NO_GRASP; 2];
    for s in &fold_plan().steps[..chair_step as usize] {
        if s.kind == planner::StepKind::Grasp {
            expect[s.gripper.unwrap()] = s.grasp_id.unwrap();
        }
    }
    check_request(&run, &r, expect);
    assert!((r.chair.angle - run.h.plant.chair_angle()).abs() < 1e-9);
}

/// The chair commands of the telemetry's cycle records, the newest first.
fn chair_commands(recs: &[executor::Record]) -> impl Iterator<Item = f64> + '_ {
    recs.iter().rev().filter_map(|r| match r {
        executor::Record::Cycle(c) => Some(c.chair_angle),
        _ => None,
    })
}

/// The distance of chair angle `a` from the range of `window` chair commands (the
/// telemetry's cycle records) after the newest `skip`, 0 inside it.
fn chair_window_error(recs: &[executor::Record], skip: usize, window: usize, a: f64) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for c in chair_commands(recs).skip(skip).take(window) {
        lo = lo.min(c);
        hi = hi.max(c);
    }
    (lo - a).max(a - hi).max(0.0)
}

/// The whole fold with every chair estimate late by `latency` cycles and a tight chair
/// threshold; the run's outcome, and the largest distance of an estimate from the chair command
/// of the cycle before it (what a monitor without the lag window would have judged).
fn fold_with_late_estimates(latency: usize) -> (State, Vec<Record>, f64) {
    fold_with_late_estimates_stating(latency, 0.0)
}

/// [`fold_with_late_estimates`] with each estimate stating `age_s` as its age.
fn fold_with_late_estimates_stating(latency: usize, age_s: f64) -> (State, Vec<Record>, f64) {
    let mut cfg = config();
    cfg.monitor.chair_error = 0.03;
    let plant = PlantConfig {
        estimate_latency: latency,
        estimate_age_s: age_s,
        ..PlantConfig::default()
    };
    let mut run = harness_with(fold_plan(), cfg, plant);
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    let mut worst = 0.0f64;
    for _ in 0..60_000 {
        if let Some(e) = run.h.plant.inputs().chair {
            if let Some(p) = chair_commands(&recs).next() {
                worst = worst.max((e.angle - p).abs());
            }
        }
        let w = run.h.step();
        cmds.push(record(&run.h, w.cycle));
        drain(&run.queue, &mut recs);
        let s = run.h.exec.state();
        if s == State::Done || s == State::Fault || s == State::Stopping {
            return (s, recs, worst);
        }
    }
    (run.h.exec.state(), recs, worst)
}

/// A chair seen late while it follows the command is not a divergence: every estimate 80 ms
/// late (inside the 100 ms `chair_lag_s`) and a 0.03 rad threshold, the fold completes, though
/// the late estimates were farther than the threshold from the command of their cycle.
#[test]
fn a_chair_seen_late_while_it_follows_is_not_a_divergence() {
    assert!(config().monitor.chair_lag_s >= 0.08);
    let (state, recs, worst) = fold_with_late_estimates(80);
    let t = transitions(&recs);
    assert_eq!(state, State::Done, "{t:#?}");
    assert!(t.iter().all(|x| x.reason != Reason::ChairNotFollowing));
    assert!(
        worst > 0.03,
        "the lag should show against the command: {worst}"
    );
}

/// The window is a bound, not a blindfold: estimates 200 ms late (twice `chair_lag_s`) with
/// the same threshold are a chair that does not follow.
#[test]
fn a_chair_seen_later_than_the_lag_window_does_not_follow() {
    let (state, recs, _) = fold_with_late_estimates(200);
    assert_eq!(state, State::Stopping);
    assert_eq!(divergence(&recs).reason, Reason::ChairNotFollowing);
}

/// An estimate judged against the commands of its own age: every estimate 150 ms late, beyond
/// the 100 ms `chair_lag_s`, and saying so (its `age`), with the same 0.03 rad threshold: the
/// fold completes. Before, the window did not reach back by the estimate's age, and such
/// estimates of a chair that followed were a divergence, as the same ones without their age
/// still are (an estimator starved for a frame or two under load read as a chair not
/// following, in one CI run).
#[test]
fn a_late_estimate_that_states_its_age_is_judged_at_that_age() {
    let period = config().dt();
    let (state, recs, worst) = fold_with_late_estimates_stating(150, 150.0 * period);
    let t = transitions(&recs);
    assert_eq!(state, State::Done, "{t:#?}");
    assert!(worst > 0.03, "the lag should show: {worst}");
    let (state, recs, _) = fold_with_late_estimates(150);
    assert_eq!(state, State::Stopping);
    assert_eq!(divergence(&recs).reason, Reason::ChairNotFollowing);
}

/// Runs until the next plan request, a fault or the goal; whether one came.
fn run_to_next_request(
    run: &mut Run,
    cmds: &mut Vec<Cmd>,
    recs: &mut Vec<executor::Record>,
) -> bool {
    run_until(run, 200_000, cmds, recs, |h| {
        h.out.request_ready || is_state(h, State::Fault) || is_state(h, State::Done)
    })
}

#[test]
fn divergences_without_progress_use_up_the_replans_and_fault() {
    let cfg = config();
    let mut run = harness(fold_plan(), cfg.clone());
    // a gripper that closes on nothing for good: every plan's first grasp fails
    run.h.plant.faults.grasp_miss = fold_plan().steps[0].gripper;
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    let mut requests = 0;
    let mut r = until_request(&mut run, &mut cmds, &mut recs);
    while run.h.out.request_ready {
        requests += 1;
        assert!(
            requests <= cfg.max_replans,
            "more requests than max_replans"
        );
        run.h.out.request_ready = false;
        answer(&mut run, &r, fold_plan());
        run_to_next_request(&mut run, &mut cmds, &mut recs);
        r = run.h.out.request;
    }
    assert_eq!(requests, cfg.max_replans);
    assert_eq!(run.h.exec.state(), State::Fault);
    let t = transitions(&recs);
    assert_eq!(
        t.last().unwrap().reason,
        Reason::AttemptsExhausted,
        "{t:#?}"
    );
    let stops = t.iter().filter(|t| t.to == State::Stopping).count() as u32;
    assert_eq!(stops, cfg.max_replans + 1);
    assert!(t.iter().all(|t| t.reason != Reason::StepDone));
    assert!(t
        .iter()
        .filter(|t| t.to == State::Stopping)
        .all(|t| t.reason == Reason::GraspEmpty));
    check_limits(&cmds, run.h.exec.limits(), cfg.dt()).unwrap();
}

/// Two gaps in the joint state, the second after the replanned fold has completed a step: with
/// one replan allowed in a row, the second stop still replans (the completed step renewed the
/// count) and the fold reaches the goal; with one replan per goal it faults.
#[test]
fn a_completed_step_renews_the_replans_in_a_row_but_not_those_per_goal() {
    for per_goal in [12, 1] {
        let mut cfg = config();
        cfg.max_replans = 1;
        cfg.max_replans_per_goal = per_goal;
        let mut run = harness(fold_plan(), cfg.clone());
        run.h.plant.faults.silent_joints_from = Some(5);
        run.h.plant.faults.silent_joints_until = Some(300);
        let (mut cmds, mut recs) = (Vec::new(), Vec::new());
        let r = until_request(&mut run, &mut cmds, &mut recs);
        answer(&mut run, &r, fold_plan());
        let ok = run_until(
            &mut run,
            200_000,
            &mut cmds,
            &mut recs,
            |h| matches!(h.exec.state(), State::Executing { step } if step >= 1),
        );
        assert!(
            ok,
            "the new plan completed no step: {:#?}",
            transitions(&recs)
        );
        // the second gap, in the new plan's second step
        let now = cmds.last().unwrap().cycle;
        run.h.plant.faults.silent_joints_from = Some(now + 50);
        run.h.plant.faults.silent_joints_until = Some(now + 350);
        assert!(run_to_next_request(&mut run, &mut cmds, &mut recs));
        let t = transitions(&recs);
        let stops: Vec<_> = t.iter().filter(|t| t.to == State::Stopping).collect();
        assert_eq!(stops.len(), 2, "{t:#?}");
        assert!(stops.iter().all(|t| t.reason == Reason::StaleJointState));
        if per_goal == 1 {
            assert_eq!(run.h.exec.state(), State::Fault);
            assert_eq!(t.last().unwrap().reason, Reason::AttemptsExhausted);
            continue;
        }
        let r = run.h.out.request;
        check_request(&run, &r, r.stance().try_into().unwrap());
        answer(&mut run, &r, fold_plan());
        let ok = run_until(&mut run, 200_000, &mut cmds, &mut recs, |h| {
            is_state(h, State::Done) || is_state(h, State::Fault)
        });
        assert!(ok);
        assert_eq!(run.h.exec.state(), State::Done, "{:#?}", transitions(&recs));
        check_limits(&cmds, run.h.exec.limits(), cfg.dt()).unwrap();
    }
}

/// Runs until gripper `g` is commanded closed, then silences the joint state for the 15
/// cycles after it (a stop while the fingers close); the close command's cycle.
fn gap_from_the_close_command(
    run: &mut Run,
    g: usize,
    cmds: &mut Vec<Cmd>,
    recs: &mut Vec<executor::Record>,
) -> u64 {
    let closed = config().gripper.closed;
    let ok = run_until(run, 20_000, cmds, recs, |h| {
        h.out.grippers.grippers()[g].opening == closed
    });
    assert!(ok, "the first grasp never closed");
    let now = cmds.last().unwrap().cycle;
    run.h.plant.faults.silent_joints_from = Some(now + 1);
    run.h.plant.faults.silent_joints_until = Some(now + 16);
    now
}

/// A stop while a grasp step's gripper closes (here a 15-cycle joint-state gap from the cycle
/// the close is commanded, shorter than the fingers take): the fingers go on closing during
/// the stop, the request waits for them and says the gripper holds the grasp (the executor's
/// own record too), and the plan from there, which starts with the chair held, reaches the
/// goal. Before, the request left as soon as the joint state was back and said the gripper was
/// free; the fingers then closed on the chair, and the new plan's retreat pulled it.
#[test]
fn a_grasp_closed_during_a_stop_is_held_in_the_request() {
    let cfg = config();
    let mut run = harness(fold_plan(), cfg.clone());
    let step = &fold_plan().steps[0];
    let g = step.gripper.unwrap();
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    let now = gap_from_the_close_command(&mut run, g, &mut cmds, &mut recs);
    let r = until_request(&mut run, &mut cmds, &mut recs);
    let sent = cmds.last().unwrap().cycle;
    assert!(
        sent > now + 30,
        "the request left in cycle {sent}, the close began in {now}"
    );
    assert_eq!(divergence(&recs).reason, Reason::StaleJointState);
    assert!(
        transitions(&recs)
            .iter()
            .all(|t| t.reason != Reason::StepDone),
        "the grasp step was stopped before it ended"
    );
    assert!(
        r.grippers.grippers()[g].is_holding(),
        "the gripper took the grasp"
    );
    let mut stance = [NO_GRASP; 2];
    stance[g] = step.grasp_id.unwrap();
    check_request(&run, &r, stance);
    assert_eq!(run.h.exec.held()[g], step.grasp_id);
    follow_new_plan(&mut run, &r, &mut cmds, &mut recs);
}

/// A chair step that cannot start (the estimate stale for good) behind a `move_arm` step, as a
/// replan's connection puts one: the `move_arm` step completes every time, yet the replans in
/// a row are not renewed by it, and the executor gives up after `max_replans`.
#[test]
fn a_move_arm_step_completed_is_no_progress_for_the_replan_budget() {
    let cfg = config();
    let mut run = harness(fold_plan(), cfg.clone());
    run.h.plant.faults.estimate_stale_from = Some(0);
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    let mut r = until_request(&mut run, &mut cmds, &mut recs);
    assert_eq!(divergence(&recs).reason, Reason::StaleChairEstimate);
    let mut requests = 0;
    while run.h.out.request_ready {
        requests += 1;
        assert!(
            requests <= cfg.max_replans,
            "more requests than max_replans"
        );
        run.h.out.request_ready = false;
        // the plan from the request, behind a connection that stays where the arms are
        let start = start_from_request(&r, fold_plan());
        let mut p = plan_from(start.clone(), r.goal_angle);
        let mut row = start.robot.clone();
        row.extend_from_slice(&start.object);
        let theta = start.object.clone();
        let connection = planner::PlanStep::new(
            planner::StepKind::MoveArm,
            Some((0, setup().arm_name(0).to_string())),
            None,
            theta.clone(),
            theta,
            vec![row.clone(), row],
        );
        p.steps.insert(0, connection);
        planner::wire::write_wire(&p, &setup().robot, r.request_id, &mut run.h.plan).unwrap();
        run.h.plan_ready = true;
        run_to_next_request(&mut run, &mut cmds, &mut recs);
        r = run.h.out.request;
    }
    assert_eq!(requests, cfg.max_replans);
    let t = transitions(&recs);
    assert_eq!(
        t.last().unwrap().reason,
        Reason::AttemptsExhausted,
        "{t:#?}"
    );
    // every answered plan's connection completed, and only those steps did since the first stop
    let first_stop = t.iter().position(|t| t.to == State::Stopping).unwrap();
    let done = t[first_stop..]
        .iter()
        .filter(|t| t.reason == Reason::StepDone)
        .count() as u32;
    assert_eq!(done, cfg.max_replans, "{t:#?}");
}

/// A stop while the gripper closes, with fingers that never get there: the request waits for
/// them, sends nothing, and the executor faults `GripperStuck` from `Replanning` once
/// `gripper.timeout_s` has passed since the stop ended, the arms at rest.
#[test]
fn a_gripper_still_moving_after_a_stop_faults_at_the_gripper_timeout_without_a_request() {
    let (cfg, mut run, g) = fold_with_a_stuck_gripper();
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    gap_from_the_close_command(&mut run, g, &mut cmds, &mut recs);
    let mut requests = 0;
    let done = run_until(&mut run, 20_000, &mut cmds, &mut recs, |h| {
        requests += u32::from(h.out.request_ready);
        is_state(h, State::Fault) || is_state(h, State::Done)
    });
    let t = transitions(&recs);
    assert!(done, "{t:#?}");
    assert_eq!(requests, 0, "a request went out while the fingers moved");
    assert_eq!(divergence(&recs).reason, Reason::StaleJointState);
    let fault = *t.last().unwrap();
    assert_eq!(
        (fault.from, fault.to),
        (State::Replanning, State::Fault),
        "{t:#?}"
    );
    let replanning = t
        .iter()
        .find(|t| t.reason == Reason::StopComplete)
        .expect("the stop completed")
        .cycle;
    assert_gripper_stuck(&fault, replanning, &cfg, &cmds);
}

/// A stop anywhere in a chair step leaves the hands at their grasps: for gaps of 30 cycles in
/// the joint state every 100 cycles through both of the fold's chair steps, the commands from
/// the gap to the request keep each holding tool frame within 1 mm of its grasp at the
/// commanded angle (the executor's closure error), and the planner's domain finds the
/// request's hands within its at-grasp tolerance of the grasps the request says they hold
/// (the fit the planner makes before it plans from such a start; above it the request is
/// refused and the task ends in `Fault`).
#[test]
fn a_stop_anywhere_in_a_chair_step_leaves_the_hands_at_their_grasps() {
    let cfg = config();
    let p = fold_plan();
    let (_, folded) = chair_limits();
    let domain = planner::chair::ChairDomain::new(
        setup().clone(),
        planner::chair::ChairConfig::default(),
        folded,
    )
    .unwrap();
    let mut stops = 0;
    for (k, _) in p
        .steps
        .iter()
        .enumerate()
        .filter(|(_, s)| s.kind == planner::StepKind::MoveObject)
    {
        let step = State::Executing { step: k as u32 };
        let mut off = 5;
        loop {
            let mut run = harness(p, cfg.clone());
            let (mut cmds, mut recs) = (Vec::new(), Vec::new());
            assert!(run_until(&mut run, 50_000, &mut cmds, &mut recs, |h| {
                h.exec.state() == step
            }));
            run_until(&mut run, off, &mut cmds, &mut recs, |_| false);
            if run.h.exec.state() != step {
                break;
            }
            let at = cmds.last().unwrap().cycle;
            run.h.plant.faults.silent_joints_from = Some(at + 1);
            run.h.plant.faults.silent_joints_until = Some(at + 31);
            let r = until_request(&mut run, &mut cmds, &mut recs);
            let mut worst: f64 = 0.0;
            for rec in &recs {
                if let Record::Cycle(c) = rec {
                    if c.cycle > at {
                        worst = worst.max(c.closure_error.iter().cloned().fold(0.0, f64::max));
                    }
                }
            }
            assert!(
                worst < 1e-3,
                "step {k}, gap {off} cycles in: closure error up to {worst} m"
            );
            let start = start_from_request(&r, p);
            assert!(
                start.stance.held().count() == 2,
                "step {k}: both grasps held in {:?}",
                r.stance()
            );
            let residual = domain
                .held_grasps_residual(&start, std::f64::consts::FRAC_PI_2)
                .unwrap();
            assert!(
                residual < planner::chair::HeldAngle::TOLERANCE_M,
                "step {k}, gap {off} cycles in: the hands are {residual} m from their grasps"
            );
            stops += 1;
            off += 100;
        }
    }
    assert!(stops > 30, "{stops} stops");
}
