//! No heap allocation in any cycle: a counting global allocator over more than 10,000 cycles of
//! the fold that include step changes, a divergence (a knocked chair), the stop, the plan
//! request and the hand-over of a new plan; and over the cycles of an arm blocked through its
//! stop, held where it is and replanned. Planning (between cycles) is not counted.

mod common;

use common::*;
use executor::{Reason, State};

#[global_allocator]
static GLOBAL: executor::alloc_count::Counting = executor::alloc_count::Counting;

/// One cycle of the harness; the allocations made in it.
fn counted_cycle(run: &mut Run) -> u64 {
    let before = executor::alloc_count::allocations();
    executor::alloc_count::set_counting(true);
    run.h.step();
    executor::alloc_count::set_counting(false);
    executor::alloc_count::allocations() - before
}

#[test]
fn no_cycle_allocates_through_steps_a_stop_and_a_new_plan() {
    // the instrument counts: one boxed value while counting is one allocation
    let before = executor::alloc_count::allocations();
    executor::alloc_count::set_counting(true);
    let b = std::hint::black_box(Box::new(7u64));
    executor::alloc_count::set_counting(false);
    assert_eq!(executor::alloc_count::allocations() - before, 1);
    drop(b);
    let mut run = harness(fold_plan(), config());
    // knocked while the left arm is still in its transfer to the back's pre-grasp (clear of
    // the chair: a bump into its open fingers at the grasp would be a start in collision,
    // which the planner refuses)
    run.h.plant.faults.chair_bump = Some((1500, 0.15));
    let mut recs = Vec::new();
    let (mut cycles, mut during) = (0u64, 0u64);
    let mut answered = false;
    // the counter is per process; tests in this binary run one at a time (one test)
    for _ in 0..200_000 {
        during += counted_cycle(&mut run);
        cycles += 1;
        if run.h.out.request_ready {
            let r = run.h.out.request;
            answer(&mut run, &r, fold_plan());
            answered = true;
        }
        drain(&run.queue, &mut recs);
        if run.h.exec.state() == State::Done || run.h.exec.state() == State::Fault {
            break;
        }
    }
    let t = transitions(&recs);
    assert_eq!(run.h.exec.state(), State::Done, "{t:#?}");
    assert!(answered);
    assert!(cycles >= 10_000, "only {cycles} cycles");
    let count = |r: Reason| t.iter().filter(|x| x.reason == r).count();
    assert!(count(Reason::StepDone) >= 4, "step changes");
    assert_eq!(count(Reason::ChairMoved), 1, "the stop");
    assert_eq!(count(Reason::PlanAccepted), 2, "the new plan");
    assert_eq!(during, 0, "{during} allocations in {cycles} cycles");

    // an arm blocked through its stop: held where it is (the command moved to the measured
    // joints), then replanned
    let mut run = harness(fold_plan(), config());
    run.h.plant.faults.blocked_joint = Some((300, busiest_joint()));
    let mut recs = Vec::new();
    let (mut cycles, mut during) = (0u64, 0u64);
    for _ in 0..20_000 {
        during += counted_cycle(&mut run);
        cycles += 1;
        drain(&run.queue, &mut recs);
        if run.h.out.request_ready || run.h.exec.state() == State::Fault {
            break;
        }
    }
    let t = transitions(&recs);
    assert!(run.h.out.request_ready, "{t:#?}");
    assert_eq!(run.h.exec.holds_at_measured(), 1, "{t:#?}");
    assert_eq!(during, 0, "{during} allocations in {cycles} cycles");
}
