//! No system call in the `executor` process's cycle (`node::Ports::cycle`: the newest inputs
//! taken from iceoryx2, the machine's cycle, commands, status and plan requests published),
//! under a seccomp filter on the loop thread (`common::seccomp`) that lets through only the
//! loop's own sleep to its absolute deadline and reading the clock: against the simulator's
//! and the planner's process loops (threads of the child, unfiltered, over real iceoryx2
//! services), through the first plan's hand-over, a grasp that closes on nothing (the
//! simulator's injected slip), the stop, the back-off, the plan request and the second plan's
//! hand-over, up to the end of the new plan's first step (the scenario of `node_alloc.rs`),
//! with the planner coming up a second after the loop started, as a planner process that
//! comes up late or is restarted. Meeting the planner (mapping its plan segment, connecting to
//! its request subscriber), publishing the requests, waking the planner and receiving the
//! plans are system calls, made by the plan link's thread beside the loop (`node::PlanLink`),
//! not by the cycle. The loop thread's work between cycles (publishing the chair estimate, as
//! the estimator process would) is under the filter too.

#![cfg(all(
    target_os = "linux",
    any(target_arch = "x86_64", target_arch = "aarch64")
))]

mod common;

use std::time::{Duration, Instant};

use common::process::{replanned_after_slip, start};
use common::seccomp::{
    assert_passed, finish, install_filter, is_child, run_child, Allow, PASSED, WRONG,
};
use executor::clock::MonotonicClock;
use executor::timing::FixedRateLoop;
use executor::State;

// the executor binary's allocator: the loop thread's requests come from its static pools, so
// an allocation there asks nothing of the kernel
#[global_allocator]
static GLOBAL: executor::rt_alloc::RtPool = executor::rt_alloc::RtPool;

/// How long after the executor's loop the planner starts.
const PLANNER_LATE: Duration = Duration::from_secs(1);

/// The child: the processes' loops as threads, then the executor's loop under the filter.
fn child() -> ! {
    // the planner a second after the loop started: the plan link's thread meets it
    let mut rig = start("execsyscall", PLANNER_LATE);
    // the simulator's publishers connected before the loop; no planner there yet
    assert!(
        !rig.ports
            .connect_before_loop(Duration::ZERO, rig.cfg.period)
            .unwrap(),
        "the planner was there before the loop"
    );
    // as `executor::node::run` does before its loop
    executor::rt_alloc::init();
    executor::rt_alloc::enter_loop_thread();
    executor::node::warm_clock();
    let mut lp = FixedRateLoop::new(MonotonicClock, rig.cfg.period);
    let started = Instant::now();
    // room for every transition of the run, so that collecting them never grows the vector
    let mut transitions = Vec::with_capacity(4096);
    let mut cycles = 0u64;
    let mut planner_before = true;
    install_filter(Allow::LoopSleep);
    // from here on this thread makes no call but the loop's sleep, the clock, the report and
    // the exit
    let finished = loop {
        if started.elapsed() > Duration::from_secs(50) {
            finish(WRONG, b"no second plan's first step within 50 s\n");
        }
        let wake = lp.wait();
        if cycles == 0 {
            // (reading the service's shared state: no system call)
            planner_before = rig.ports.planner_present();
        }
        // the estimate and the start condition, as `executor::node::run` and the estimator do
        if !rig.before_cycle(wake.cycle) {
            finish(WRONG, b"publishing the chair estimate failed\n");
        }
        if rig
            .ports
            .cycle(&mut rig.exec, wake.cycle, 20, Duration::from_secs(20))
            .is_err()
        {
            finish(WRONG, b"the process cycle failed\n");
        }
        cycles += 1;
        while transitions.len() < transitions.capacity() {
            match rig.transitions.try_recv() {
                Ok(t) => transitions.push(t),
                Err(_) => break,
            }
        }
        if replanned_after_slip(&transitions, cycles) {
            break true;
        }
        if matches!(rig.exec.state(), State::Fault | State::Done) {
            break false;
        }
    };
    if planner_before {
        finish(WRONG, b"the planner was there at the loop's first cycle\n");
    }
    if finished && rig.ports.plans_requested >= 2 && cycles > 3_000 {
        finish(
            PASSED,
            b"passed: the process cycle through a late planner, two plans and a stop without a system call\n",
        );
    }
    // the loops and ports are left to the process's end (dropping them would call the kernel)
    std::mem::forget(rig);
    finish(
        WRONG,
        b"the run ended early (a fault or done before the replan's step)\n",
    );
}

#[test]
fn the_process_cycle_makes_no_system_call_through_plans_a_failed_grasp_and_a_replan() {
    if is_child() {
        child();
    }
    let out = run_child(
        "the_process_cycle_makes_no_system_call_through_plans_a_failed_grasp_and_a_replan",
    );
    assert_passed(
        &out,
        "passed: the process cycle through a late planner, two plans and a stop without a system call",
    );
}
