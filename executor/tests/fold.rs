//! The whole chair fold, planned by the real planner and run on the in-process plant with the
//! virtual clock: limits, path tube and step timing at every cycle; determinism; late cycles.

mod common;

use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};

use common::*;
use executor::State;
use ipc_types::ExecutorState;

const MAX_CYCLES: u64 = 200_000;

#[test]
fn the_fold_runs_within_limits_in_the_tube_and_on_time() {
    let p = fold_plan();
    let wire = wire_plan(p);
    let mut run = harness(p, config());
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    let done = run_until(&mut run, MAX_CYCLES, &mut cmds, &mut recs, |h| {
        is_state(h, State::Done) || is_state(h, State::Fault)
    });
    let t = transitions(&recs);
    assert!(
        done,
        "the fold did not finish in {MAX_CYCLES} cycles: {t:#?}"
    );
    assert_eq!(
        run.h.exec.state(),
        State::Done,
        "transitions: {t:#?}, path error {:?}",
        run.h.exec.path_error()
    );
    let dt = config().period.as_secs_f64();
    check_limits(&cmds, run.h.exec.limits(), dt).unwrap();
    // every executing cycle inside the tube of its step's polyline
    let tol = config().path_tolerance;
    let mut worst: f64 = 0.0;
    for c in cmds.iter().filter(|c| c.state == ExecutorState::Executing) {
        let d = tube_distance(&wire, c.step as usize, &c.q);
        worst = worst.max(d);
        assert!(
            d <= tol * (1.0 + 1e-9),
            "cycle {}: {d} rad from the polyline of step {}",
            c.cycle,
            c.step
        );
    }
    // each step ends within one cycle of its parameterised duration
    let ends = step_ends(&recs);
    assert_eq!(ends.len(), wire.steps().len());
    for e in &ends {
        let late = e.executed_s - e.planned_s;
        assert!(
            (-1e-9..dt + 1e-9).contains(&late),
            "step {} ended {late} s after its parameterised {} s",
            e.step,
            e.planned_s
        );
    }
    // the chair is folded, both grippers as the plan leaves them
    let (_, folded) = chair_limits();
    assert!(
        (run.h.plant.chair_angle() - folded).abs() < 0.02,
        "chair at {} instead of {folded}",
        run.h.plant.chair_angle()
    );
    // the closure error stays small while the grippers hold the chair: within 1 mm, well
    // inside the 2 mm within which the planner takes a start's hands to be at their grasps
    // (a request from a stop anywhere in a chair step must meet it)
    let mut closure: f64 = 0.0;
    for r in &recs {
        if let executor::Record::Cycle(c) = r {
            closure = closure.max(c.closure_error.iter().cloned().fold(0.0, f64::max));
        }
    }
    assert!(closure < 1e-3, "closure error up to {closure} m");
    assert_eq!(run.h.exec.closure_error_max(), closure);
    eprintln!(
        "fold: {} cycles, worst tube distance {worst:.2e} rad, worst closure {closure:.2e} m",
        cmds.len()
    );
}

fn command_hash(p: &planner::Plan) -> (u64, usize) {
    let mut run = harness(p, config());
    let mut h = DefaultHasher::new();
    let mut n = 0;
    for _ in 0..MAX_CYCLES {
        run.h.step();
        while run.queue.pop().is_some() {}
        let j = &run.h.out.joints;
        for x in j
            .positions()
            .iter()
            .chain(j.velocities())
            .chain(j.accelerations())
        {
            x.to_bits().hash(&mut h);
        }
        for g in run.h.out.grippers.grippers() {
            g.opening.to_bits().hash(&mut h);
        }
        n += 1;
        if run.h.exec.state() == State::Done {
            break;
        }
    }
    (h.finish(), n)
}

#[test]
fn two_runs_give_bit_identical_command_streams() {
    let p = fold_plan();
    let a = command_hash(p);
    let b = command_hash(p);
    assert_eq!(a, b);
    assert!(a.1 > 1000);
}

#[test]
fn late_cycles_are_counted_as_misses_and_never_burst() {
    let p = fold_plan();
    let mut run = harness(p, config());
    let period = config().period.as_nanos() as u64;
    let (mut cmds, mut recs) = (Vec::new(), Vec::new());
    let mut starts = Vec::new();
    let mut late = 0;
    for k in 0..6000u64 {
        let w = run.h.step();
        starts.push(w.woke_ns);
        cmds.push(record(&run.h, w.cycle));
        drain(&run.queue, &mut recs);
        // the plant is late in every 500th cycle: the cycle's work takes 2.5 periods
        if k % 500 == 250 {
            run.clock.advance(period * 5 / 2);
            late += 1;
        } else {
            run.clock.advance(period / 10);
        }
    }
    let s = run.h.lp.stats();
    assert_eq!(s.overruns, late);
    assert_eq!(
        s.missed,
        2 * late,
        "each 2.5-period cycle skips 2 deadlines"
    );
    for w in starts.windows(2) {
        assert!(w[1] - w[0] >= period, "two cycles closer than a period");
    }
    // the executor advances its profiles one period per executed cycle: no jump in the stream
    check_limits(&cmds, run.h.exec.limits(), config().period.as_secs_f64()).unwrap();
}

/// A chair step's spline is prepared over several cycles, one unit of work per cycle by
/// default (`chair_prep_units`), not in one, and ahead: in the gripper wait of the grasp step
/// before it, while the arms hold at the grasp pose. The fold's chair steps then move within
/// two cycles of being entered, as with an unbounded budget, where they used to wait 14 and
/// 19 cycles for their own preparation; the preparation took many cycles with one unit each
/// and one per step with an unbounded budget; and the spline, and so each chair step's
/// motion, is the same either way (its parameterised duration less the wait).
#[test]
fn a_chair_steps_preparation_is_spread_over_the_gripper_wait_before_it() {
    let p = fold_plan();
    let wire = wire_plan(p);
    let dt = config().period.as_secs_f64();
    // per chair step: the cycles from entering it to its first moving command, and its
    // parameterised motion (s); and the cycles that did preparation work
    let chair_steps = |cfg: executor::ExecutorConfig| {
        let mut run = harness(p, cfg);
        let (mut cmds, mut recs) = (Vec::new(), Vec::new());
        run_until(&mut run, MAX_CYCLES, &mut cmds, &mut recs, |h| {
            is_state(h, State::Done) || is_state(h, State::Fault)
        });
        assert_eq!(run.h.exec.state(), State::Done);
        let ends = step_ends(&recs);
        let mut out = Vec::new();
        for (s, st) in wire.steps().iter().enumerate() {
            if st.kind() != Some(ipc_types::StepKind::MoveObject) {
                continue;
            }
            let of_step: Vec<&Cmd> = cmds
                .iter()
                .filter(|c| c.state == ExecutorState::Executing && c.step as usize == s)
                .collect();
            let first = of_step[0];
            let wait = of_step
                .iter()
                .position(|c| c.q != first.q)
                .expect("the chair step moves") as u64;
            let end = ends.iter().find(|e| e.step as usize == s).expect("ended");
            out.push((wait, end.planned_s - wait as f64 * dt));
        }
        (out, run.h.exec.chair_prep_cycles())
    };
    let (spread, spread_cycles) = chair_steps(config());
    let (whole, whole_cycles) = chair_steps(executor::ExecutorConfig {
        chair_prep_units: u32::MAX,
        ..config()
    });
    eprintln!(
        "chair steps (wait cycles, motion s): spread {spread:?} in {spread_cycles} cycles, \
         whole {whole:?} in {whole_cycles}"
    );
    assert_eq!(spread.len(), 2, "the fold has two chair steps");
    assert_eq!(
        whole_cycles, 2,
        "one cycle per chair step with an unbounded budget"
    );
    assert!(
        spread_cycles > 20,
        "one unit per cycle: {spread_cycles} cycles of preparation"
    );
    for (s, w) in spread.iter().zip(&whole) {
        assert!(
            w.0 <= 2,
            "with an unbounded budget the step moves at once: {w:?}"
        );
        assert!(s.0 <= 2, "prepared ahead, the step moves at once: {s:?}");
        assert!(
            (s.1 - w.1).abs() < 1e-9,
            "the same motion: {s:?} against {w:?}"
        );
    }
}
