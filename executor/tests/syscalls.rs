//! No system call in any cycle: the executor's cycle (with the in-process plant and the
//! virtual clock's loop around it) runs under a seccomp filter that traps every system call,
//! over the whole fold with a knocked chair, its stop, the plan request and the hand-over of
//! a new plan. A cycle that locks a contended mutex (`futex`), sleeps, blocks, reads or writes
//! a file or a socket, or asks the kernel for memory (`brk`, `mmap`) makes a system call; the
//! allocation test (`alloc.rs`) shows no allocation, this one shows no kernel entry at all
//! (the clock is virtual here; the process loop's own sleep to its deadline is outside the
//! cycle).
//!
//! A seccomp filter cannot be removed once installed, so the test runs in a child process
//! (this test binary again, in its child mode): the child plans the fold, runs the scenario
//! once unfiltered to plan its answer to the request (the runs are deterministic, so the
//! second run's request is the same), installs the filter on its thread, runs the scenario
//! again, checks it and ends itself by `exit_group`, the one call the filter lets through
//! besides writes to the report descriptor. A trapped call ends the child with its number on
//! that descriptor.

#![cfg(all(
    target_os = "linux",
    any(target_arch = "x86_64", target_arch = "aarch64")
))]

mod common;

use common::seccomp::{
    assert_passed, finish, install_filter, is_child, run_child, trapped_call, Allow, PASSED,
    TRAPPED, WRONG,
};
use common::*;
use executor::{Reason, Record, State};

/// The scenario of `alloc.rs`: the fold with the chair knocked at cycle 1500 while the left
/// arm is in its transfer, a stop, a request and a new plan.
fn knocked_fold() -> Run {
    let mut run = harness(fold_plan(), config());
    run.h.plant.faults.chair_bump = Some((1500, 0.15));
    run
}

/// The child: plans, then runs the scenario under the filter.
fn child() -> ! {
    // the answer to the scenario's request, planned unfiltered
    let mut first = knocked_fold();
    let mut n = 0;
    while !first.h.out.request_ready {
        first.h.step();
        n += 1;
        assert!(n < 20_000, "no request");
    }
    let r = first.h.out.request;
    answer(&mut first, &r, fold_plan());
    let mut answer_plan = <ipc_types::Plan as ipc_types::Message>::new_boxed();
    std::mem::swap(&mut answer_plan, &mut first.h.plan);

    let mut run = knocked_fold();
    install_filter(Allow::Nothing);
    // from here on the thread makes no call but the report and the exit
    let (mut cycles, mut handed) = (0u64, false);
    while cycles < 200_000 {
        run.h.step();
        cycles += 1;
        if run.h.out.request_ready && !handed {
            // the same request as the unfiltered run's (deterministic runs): hand over its
            // answer by swapping boxes (no copy, no allocation, no free)
            if run.h.out.request.request_id != r.request_id {
                finish(
                    WRONG,
                    b"the filtered run's request differs from the unfiltered run's\n",
                );
            }
            std::mem::swap(&mut run.h.plan, &mut answer_plan);
            run.h.plan_ready = true;
            handed = true;
        }
        let s = run.h.exec.state();
        if s == State::Done || s == State::Fault {
            break;
        }
    }
    // count the transitions without allocating: the queue holds the whole run
    let (mut steps_done, mut stops, mut accepted) = (0, 0, 0);
    while let Some(rec) = run.queue.pop() {
        if let Record::Transition(t) = rec {
            match t.reason {
                Reason::StepDone => steps_done += 1,
                Reason::ChairMoved => stops += 1,
                Reason::PlanAccepted => accepted += 1,
                _ => {}
            }
        }
    }
    let ok = run.h.exec.state() == State::Done
        && handed
        && cycles >= 10_000
        && steps_done >= 4
        && stops == 1
        && accepted == 2;
    if ok {
        finish(PASSED, b"passed: the whole run without a system call\n");
    }
    finish(
        WRONG,
        b"the filtered run did not go as checked (not done, no stop, or no new plan)\n",
    );
}

#[test]
fn no_cycle_makes_a_system_call_through_steps_a_stop_and_a_new_plan() {
    if is_child() {
        child();
    }
    let out = run_child("no_cycle_makes_a_system_call_through_steps_a_stop_and_a_new_plan");
    assert_passed(&out, "passed: the whole run without a system call");
}

/// The instrument traps: a cycle-like stretch that makes one system call (a `getpid`) ends
/// the child with that call's number reported.
#[test]
fn the_filter_traps_a_system_call_and_names_it() {
    if is_child() {
        install_filter(Allow::Nothing);
        // SAFETY: getpid has no preconditions
        unsafe {
            libc::syscall(libc::SYS_getpid);
        }
        finish(PASSED, b"not trapped\n");
    }
    let out = run_child("the_filter_traps_a_system_call_and_names_it");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(TRAPPED), "{stdout}");
    assert_eq!(trapped_call(&out), Some(libc::SYS_getpid), "{stdout}");
}
