//! The `executor` process's cycle (`node::Ports::cycle`: the newest inputs taken from
//! iceoryx2, the machine's cycle, commands, status and plan requests published) allocates
//! nothing. It runs against the simulator's and the planner's process loops (threads of this
//! test, over real iceoryx2 services), through the first plan's hand-over, a grasp that closes
//! on nothing (the simulator's injected slip), the stop, the back-off, the plan request and the
//! second plan's hand-over, up to the end of the new plan's first step, with the planner
//! coming up after the loop has started (the plan link's thread meets it, `node::PlanLink`).
//! Counting is per thread (`alloc_count`): the simulator and the planner threads allocate as
//! they like; this thread's work between cycles (publishing the chair estimate, as the
//! estimator process would) is not counted.

mod common;

use std::time::{Duration, Instant};

use common::process::{replanned_after_slip, start};
use executor::clock::MonotonicClock;
use executor::timing::FixedRateLoop;
use executor::{Reason, State};

// the executor binary's allocator; it counts what it hands to the system allocator
#[global_allocator]
static GLOBAL: executor::rt_alloc::RtPool = executor::rt_alloc::RtPool;

/// How long after the executor's loop the planner starts.
const PLANNER_LATE: Duration = Duration::from_secs(1);

#[test]
fn the_process_cycle_allocates_nothing_through_plans_a_failed_grasp_and_a_replan() {
    // the planner started a second after the loop, as a planner process that comes up after
    // the executor (the plan link's thread, not a cycle, meets it)
    let mut rig = start("execalloc", PLANNER_LATE);

    // as `executor::node::run` does before its loop
    executor::rt_alloc::init();
    executor::rt_alloc::enter_loop_thread();
    executor::node::warm_clock();
    let mut lp = FixedRateLoop::new(MonotonicClock, rig.cfg.period);
    let started = Instant::now();
    let mut transitions = Vec::new();
    let (mut cycles, mut allocations) = (0u64, 0u64);
    let finished = loop {
        assert!(
            started.elapsed() < Duration::from_secs(50),
            "no second plan's first step within 50 s (estimate fresh {}, planner {}): \
             {transitions:#?}",
            rig.ports.chair_fresh(),
            rig.ports.planner_present()
        );
        let wake = lp.wait();
        // the estimate and the start condition, as `executor::node::run` and the estimator do
        assert!(
            rig.before_cycle(wake.cycle),
            "publishing the chair estimate failed"
        );
        let before = executor::alloc_count::allocations();
        executor::alloc_count::set_counting(true);
        let r = rig
            .ports
            .cycle(&mut rig.exec, wake.cycle, 20, Duration::from_secs(20));
        executor::alloc_count::set_counting(false);
        allocations += executor::alloc_count::allocations() - before;
        r.unwrap();
        cycles += 1;
        transitions.extend(rig.transitions.try_iter());
        if replanned_after_slip(&transitions, cycles) {
            break true;
        }
        if matches!(rig.exec.state(), State::Fault | State::Done) {
            break false;
        }
    };
    rig.drain.stop();
    transitions.extend(rig.transitions.try_iter());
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
    // the other loops end at their duration; they only need to have run without an error (the
    // rest of the rig drops here)
}
