//! No system call in the `executor` process's cycle (`node::Ports::cycle`: the newest inputs
//! taken from iceoryx2, the machine's cycle, commands, status and plan requests published),
//! under a seccomp filter on the loop thread (`common::seccomp`) that lets through only the
//! loop's own sleep to its absolute deadline and reading the clock: against the simulator's
//! and the planner's process loops (threads of the child, unfiltered, over real iceoryx2
//! services), through the first plan's hand-over, a grasp that closes on nothing (the
//! simulator's injected slip), the stop, the back-off, the plan request and the second plan's
//! hand-over, up to the end of the new plan's first step (the scenario of `node_alloc.rs`,
//! with the planner up before the loop, as `executor::node::run` waits for it). The planner's
//! wake-up for a request is a system call, made by the notifier thread beside the loop
//! (`node::RequestNotifier`), not by the cycle. The loop thread's work between cycles
//! (publishing the chair estimate, as the estimator process would) is under the filter too.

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

/// The child: the processes' loops as threads, then the executor's loop under the filter.
fn child() -> ! {
    // the planner started with the loops, as `executor::node::run` waits for it: a peer that
    // appears later is connected inside the cycle that first meets it (mapping its memory is
    // a system call, `docs/EXECUTOR.md`)
    let mut rig = start("execsyscall", Duration::ZERO);
    // every subscriber connected to its publishers before the loop, the planner's included
    assert!(
        rig.ports
            .connect_before_loop(Duration::from_secs(30), rig.cfg.period)
            .unwrap(),
        "no planner within 30 s"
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
    install_filter(Allow::LoopSleep);
    // from here on this thread makes no call but the loop's sleep, the clock, the report and
    // the exit
    let finished = loop {
        if started.elapsed() > Duration::from_secs(50) {
            finish(WRONG, b"no second plan's first step within 50 s\n");
        }
        let wake = lp.wait();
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
    if finished && rig.ports.plans_requested >= 2 && cycles > 3_000 {
        finish(
            PASSED,
            b"passed: the process cycle through two plans and a stop without a system call\n",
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
        "passed: the process cycle through two plans and a stop without a system call",
    );
}
