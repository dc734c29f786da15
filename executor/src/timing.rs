//! The fixed-rate loop: absolute deadlines on a [`Clock`], overruns measured and counted, and
//! never a burst: a cycle that ends after its successor's deadline skips the deadlines it
//! missed (counted in [`LoopStats::missed`]) and waits for the next one in the future, so two
//! cycles never start closer than one period.

use std::time::Duration;

use crate::clock::Clock;

/// What one wake-up was.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wake {
    /// Cycle number (0 for the first).
    pub cycle: u64,
    /// The deadline this cycle was released at (ns on the loop's clock).
    pub deadline_ns: u64,
    /// When the loop woke (ns).
    pub woke_ns: u64,
    /// Deadlines skipped just before this cycle because the previous one overran.
    pub missed_before: u64,
}

impl Wake {
    /// Wake-up lateness: how long after its deadline the cycle started (ns).
    pub fn lateness_ns(&self) -> u64 {
        self.woke_ns.saturating_sub(self.deadline_ns)
    }
}

/// Counters of a [`FixedRateLoop`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LoopStats {
    /// Cycles started.
    pub cycles: u64,
    /// Cycles whose work ended after the next deadline.
    pub overruns: u64,
    /// Deadlines skipped because of overruns.
    pub missed: u64,
    /// Largest wake-up lateness (ns).
    pub max_lateness_ns: u64,
    /// Sum of wake-up lateness (ns), for the mean.
    pub total_lateness_ns: u64,
    /// Cycles whose work was measured (every cycle but the one under way).
    pub worked: u64,
    /// Shortest work of a cycle, from its wake-up to the next [`FixedRateLoop::wait`] (ns;
    /// 0 before a cycle was measured).
    pub min_work_ns: u64,
    /// Longest work of a cycle (ns).
    pub max_work_ns: u64,
    /// The cycle (0-based, as [`Wake::cycle`] counts) whose work was the longest: to find in a
    /// run's log what that cycle did.
    pub max_work_cycle: u64,
    /// Sum of the work of the measured cycles (ns), for the mean.
    pub total_work_ns: u64,
    /// Cycles whose work alone took longer than the period.
    pub work_over_period: u64,
}

impl LoopStats {
    /// The work figures as the wire's [`ipc_types::CycleStats`] (seconds), for `period`.
    pub fn cycle_stats(&self, period: f64) -> ipc_types::CycleStats {
        ipc_types::CycleStats {
            period,
            min: self.min_work_ns as f64 * 1e-9,
            mean: self.total_work_ns as f64 * 1e-9 / self.worked.max(1) as f64,
            max: self.max_work_ns as f64 * 1e-9,
            cycles: self.cycles,
            overruns: self.work_over_period,
        }
    }
}

/// A loop released at `start + k * period` on its clock.
#[derive(Debug)]
pub struct FixedRateLoop<C: Clock> {
    clock: C,
    period_ns: u64,
    next_ns: Option<u64>,
    woke_ns: Option<u64>,
    stats: LoopStats,
}

impl<C: Clock> FixedRateLoop<C> {
    /// A loop with this period (the first deadline is one period after the first call to
    /// [`Self::wait`]).
    pub fn new(clock: C, period: Duration) -> Self {
        FixedRateLoop {
            clock,
            period_ns: period.as_nanos().max(1) as u64,
            next_ns: None,
            woke_ns: None,
            stats: LoopStats::default(),
        }
    }

    /// The clock.
    pub fn clock(&self) -> &C {
        &self.clock
    }

    /// The counters so far.
    pub fn stats(&self) -> LoopStats {
        self.stats
    }

    /// Ends the previous cycle (counting an overrun if its work ran past the next deadline)
    /// and sleeps until the next deadline. Allocation-free.
    pub fn wait(&mut self) -> Wake {
        let now = self.clock.now_ns();
        if let Some(woke) = self.woke_ns {
            let work = now.saturating_sub(woke);
            let st = &mut self.stats;
            st.min_work_ns = if st.worked == 0 {
                work
            } else {
                st.min_work_ns.min(work)
            };
            if work > st.max_work_ns {
                st.max_work_ns = work;
                // the cycle that is ending: the one the last wake-up released
                st.max_work_cycle = st.cycles.saturating_sub(1);
            }
            st.total_work_ns += work;
            st.worked += 1;
            if work > self.period_ns {
                st.work_over_period += 1;
            }
        }
        let mut next = self.next_ns.unwrap_or(now + self.period_ns);
        let mut missed = 0;
        if now > next {
            // the work ran past the deadline: skip every deadline already passed instead of
            // running the missed cycles back to back
            missed = (now - next) / self.period_ns + 1;
            next += missed * self.period_ns;
            self.stats.overruns += 1;
            self.stats.missed += missed;
        }
        self.clock.sleep_until(next);
        let woke = self.clock.now_ns();
        self.woke_ns = Some(woke);
        let wake = Wake {
            cycle: self.stats.cycles,
            deadline_ns: next,
            woke_ns: woke,
            missed_before: missed,
        };
        self.stats.cycles += 1;
        let late = wake.lateness_ns();
        self.stats.max_lateness_ns = self.stats.max_lateness_ns.max(late);
        self.stats.total_lateness_ns += late;
        self.next_ns = Some(next + self.period_ns);
        wake
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::VirtualClock;

    #[test]
    fn an_overrun_skips_missed_deadlines_instead_of_bursting() {
        let clock = VirtualClock::new(0);
        let mut l = FixedRateLoop::new(clock.clone(), Duration::from_millis(1));
        let mut starts = Vec::new();
        for k in 0..20u64 {
            let w = l.wait();
            starts.push(w.woke_ns);
            // cycle 5 works for 2.5 periods
            clock.advance(if k == 5 { 2_500_000 } else { 100_000 });
        }
        let s = l.stats();
        assert_eq!(s.overruns, 1);
        assert_eq!(s.missed, 2);
        for w in starts.windows(2) {
            assert!(w[1] - w[0] >= 1_000_000, "burst: {starts:?}");
        }
        // deadlines stay on the original grid
        assert!(starts.iter().all(|t| t % 1_000_000 == 0));
    }

    #[test]
    fn the_work_of_each_cycle_is_measured_from_its_wake_up_to_the_next_wait() {
        let clock = VirtualClock::new(0);
        let mut l = FixedRateLoop::new(clock.clone(), Duration::from_millis(1));
        let work = [100_000u64, 300_000, 50_000, 1_200_000, 200_000];
        for w in work {
            l.wait();
            clock.advance(w);
        }
        l.wait();
        let s = l.stats();
        assert_eq!(s.worked, 5);
        assert_eq!(s.min_work_ns, 50_000);
        assert_eq!(s.max_work_ns, 1_200_000);
        assert_eq!(s.max_work_cycle, 3, "the fourth cycle worked longest");
        assert_eq!(s.total_work_ns, work.iter().sum::<u64>());
        assert_eq!(s.work_over_period, 1);
        let c = s.cycle_stats(0.001);
        assert!((c.mean - 370e-6).abs() < 1e-12);
        assert!((c.max - 1.2e-3).abs() < 1e-12);
        assert_eq!(c.overruns, 1);
    }
}
