//! The chair estimates, received beside the loop (`node::EstimateLink`): an estimator that
//! comes up after the link is met by the link's thread; the cycle's side takes the newest
//! estimate only, once; an invalid one is counted and not handed over; and taking estimates
//! makes no system call while the estimator comes up and publishes (a seccomp filter on the
//! taking thread, `common::seccomp`: before the link, the cycle polled the estimates'
//! subscriber itself and mapped a late estimator's memory in a cycle).

mod common;

use std::time::Duration;

use executor::node::{EstimateLink, ESTIMATE_LINK_POLL};
use iceoryx2::prelude::*;
use ipc_types::{open_service, ChairEstimate, MessagePublisher, ServiceNames};

fn names(tag: &str) -> ServiceNames {
    ServiceNames::new(&format!("execest{tag}_{}", std::process::id())).unwrap()
}

fn estimate(angle: f64) -> ChairEstimate {
    ChairEstimate {
        angle,
        ..Default::default()
    }
}

/// Waits up to 5 s for the link to have received `count` estimates in all.
fn wait_received(link: &EstimateLink, count: u64) {
    common::wait_for(
        ESTIMATE_LINK_POLL,
        || (link.received() >= count).then_some(()),
        || format!("{} of {count} estimates received", link.received()),
    );
}

#[test]
fn estimates_are_received_beside_the_loop_and_handed_over_newest_only() {
    let names = names("newest");
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let link = EstimateLink::spawn(&names, ESTIMATE_LINK_POLL).unwrap();
    assert!(link.take().is_none(), "an estimate before any was sent");
    // an estimator that comes up after the link
    let mut est =
        MessagePublisher::new(&open_service::<_, ChairEstimate>(&node, &names).unwrap()).unwrap();
    for k in 0..5u32 {
        est.send_copy(&estimate(0.1 * f64::from(k))).unwrap();
        wait_received(&link, u64::from(k) + 1);
        let got = link.take().expect("the estimate was handed over");
        assert_eq!(got.angle, 0.1 * f64::from(k));
        assert!(link.take().is_none(), "estimate {k} handed over twice");
    }
    // two estimates before the cycle looks: only the newer is handed over
    let before = link.received();
    est.send_copy(&estimate(1.0)).unwrap();
    wait_received(&link, before + 1);
    est.send_copy(&estimate(1.5)).unwrap();
    wait_received(&link, before + 2);
    assert_eq!(link.take().map(|e| e.angle), Some(1.5));
    assert!(link.take().is_none(), "the older estimate was handed over");
    // an invalid estimate (NaN angle) is counted and not handed over
    let rejected = link.rejected();
    let mut bad = ipc_types::loan_empty(est.raw()).unwrap();
    *bad.payload_mut() = estimate(f64::NAN);
    bad.payload_mut().header.schema_version = ipc_types::SCHEMA_VERSION;
    bad.payload_mut().header.sequence = est.next_sequence();
    bad.send().unwrap();
    common::wait_for(
        ESTIMATE_LINK_POLL,
        || (link.rejected() != rejected).then_some(()),
        || "the invalid estimate was not counted".into(),
    );
    assert!(link.take().is_none(), "an invalid estimate was handed over");
    assert_eq!(link.lost(), 0);
    drop(link);
}

#[cfg(all(
    target_os = "linux",
    any(target_arch = "x86_64", target_arch = "aarch64")
))]
mod no_system_call {
    use super::*;
    use common::seccomp::{assert_passed, finish, install_filter, is_child, run_child, Allow};
    use common::seccomp::{PASSED, WRONG};
    use executor::clock::MonotonicClock;
    use executor::timing::FixedRateLoop;

    /// Estimates the late estimator sends, 5 ms apart.
    const SENT: u32 = 200;

    /// The child: the link, an estimator thread that comes up 300 ms later, and this thread
    /// taking estimates every millisecond under the filter.
    fn child() -> ! {
        let names = names("late");
        let link = EstimateLink::spawn(&names, ESTIMATE_LINK_POLL).unwrap();
        let estimator_names = names.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(300));
            let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
            let mut est = MessagePublisher::new(
                &open_service::<_, ChairEstimate>(&node, &estimator_names).unwrap(),
            )
            .unwrap();
            for k in 1..=SENT {
                est.send_copy(&estimate(f64::from(k))).unwrap();
                std::thread::sleep(Duration::from_millis(5));
            }
            // the node stays until the process ends
            std::mem::forget((node, est));
        });
        executor::node::warm_clock();
        let mut lp = FixedRateLoop::new(MonotonicClock, Duration::from_millis(1));
        let (mut taken, mut last) = (0u32, 0.0f64);
        install_filter(Allow::LoopSleep);
        // from here on this thread makes no call but the loop's sleep, the clock, the report
        // and the exit
        for _ in 0..3_000 {
            lp.wait();
            if let Some(e) = link.take() {
                if e.angle <= last {
                    finish(WRONG, b"an estimate handed over out of order\n");
                }
                last = e.angle;
                taken += 1;
            }
            if last == f64::from(SENT) {
                break;
            }
        }
        if last != f64::from(SENT) || taken < SENT / 2 {
            finish(WRONG, b"the late estimator's estimates did not all come\n");
        }
        // the link is left to the process's end (dropping it would call the kernel)
        std::mem::forget(link);
        finish(
            PASSED,
            b"passed: estimates from a late estimator taken without a system call\n",
        );
    }

    #[test]
    fn taking_estimates_makes_no_system_call_while_a_late_estimator_comes_up() {
        if is_child() {
            child();
        }
        let out = run_child(
            "no_system_call::taking_estimates_makes_no_system_call_while_a_late_estimator_comes_up",
        );
        assert_passed(
            &out,
            "passed: estimates from a late estimator taken without a system call",
        );
    }
}
