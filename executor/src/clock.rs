//! Time for the fixed-rate loop: the [`Clock`] trait, the real [`MonotonicClock`]
//! (`clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`: absolute deadlines, so sleeping never
//! accumulates drift) and the [`VirtualClock`] of the deterministic tests (sleeping jumps to the
//! deadline; a test advances it to model compute time or a plant that is late).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// A monotonic clock in nanoseconds that can sleep until an absolute time.
pub trait Clock {
    /// Now, in nanoseconds since an arbitrary fixed origin.
    fn now_ns(&self) -> u64;
    /// Returns at or after `deadline_ns` (at once if it has passed).
    fn sleep_until(&mut self, deadline_ns: u64);
}

/// `CLOCK_MONOTONIC` through libc.
#[derive(Clone, Copy, Debug, Default)]
pub struct MonotonicClock;

fn timespec(ns: u64) -> libc::timespec {
    libc::timespec {
        tv_sec: (ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (ns % 1_000_000_000) as libc::c_long,
    }
}

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        // the clock every process's recordings are stamped with (one time axis for all)
        ipc_types::monotonic_ns()
    }

    fn sleep_until(&mut self, deadline_ns: u64) {
        let ts = timespec(deadline_ns);
        loop {
            // SAFETY: `ts` is a valid timespec; the remainder pointer may be null with
            // TIMER_ABSTIME (an interrupted absolute sleep is simply repeated).
            let rc = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    std::ptr::null_mut(),
                )
            };
            if rc != libc::EINTR {
                break;
            }
        }
    }
}

/// A clock that only moves when told: [`Clock::sleep_until`] jumps to the deadline, and
/// [`VirtualClock::advance`] models time spent working. Clones share the same time, so a plant
/// can make a cycle late while the loop owns the clock.
#[derive(Clone, Debug, Default)]
pub struct VirtualClock {
    now: Arc<AtomicU64>,
}

impl VirtualClock {
    /// A clock at time `start_ns`.
    pub fn new(start_ns: u64) -> Self {
        VirtualClock {
            now: Arc::new(AtomicU64::new(start_ns)),
        }
    }

    /// Moves time forward by `ns`.
    pub fn advance(&self, ns: u64) {
        self.now.fetch_add(ns, Ordering::SeqCst);
    }
}

impl Clock for VirtualClock {
    fn now_ns(&self) -> u64 {
        self.now.load(Ordering::SeqCst)
    }

    fn sleep_until(&mut self, deadline_ns: u64) {
        self.now.fetch_max(deadline_ns, Ordering::SeqCst);
    }
}
