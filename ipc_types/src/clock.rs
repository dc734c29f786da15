//! The one clock every process stamps its records with: `CLOCK_MONOTONIC`, which is
//! system-wide on Linux (the same reading in every process of the machine), so that series
//! recorded by different processes (`sim --record`, `executor --record`, the launcher's
//! estimates) line up on one time axis without exchanging offsets.
//!
//! Message headers keep their own stamps (the simulator's clock or this one, see
//! [`crate::Header::stamp`]); this is for recordings and anything else that crosses processes.

/// Now on `CLOCK_MONOTONIC`, in nanoseconds since an arbitrary fixed origin (boot).
pub fn monotonic_ns() -> u64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
    // CLOCK_MONOTONIC never reads negative: both fields are >= 0.
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}

/// Now on `CLOCK_MONOTONIC`, in seconds (see [`monotonic_ns`]).
pub fn monotonic_s() -> f64 {
    monotonic_ns() as f64 * 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_never_goes_back_and_follows_std_instant() {
        let i0 = std::time::Instant::now();
        let a = monotonic_ns();
        std::thread::sleep(std::time::Duration::from_millis(20));
        let b = monotonic_ns();
        let elapsed = i0.elapsed().as_nanos() as u64;
        assert!(b > a);
        // `Instant` is CLOCK_MONOTONIC on Linux: the two intervals agree to well under 1 ms
        assert!(b - a <= elapsed + 1_000_000, "{} vs {elapsed}", b - a);
        assert!(b - a >= 20_000_000);
    }
}
