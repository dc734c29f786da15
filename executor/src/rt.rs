//! Optional real-time set-up of the thread that runs the loop: SCHED_FIFO priority,
//! `mlockall(MCL_CURRENT | MCL_FUTURE)`, CPU affinity, a pre-faulted stack, the timer slack
//! (`prctl(PR_SET_TIMERSLACK)`) and a CPU wake-up latency request (`/dev/cpu_dma_latency`, held
//! by [`CpuLatency`] for as long as it lives). Each is tried on its own; one that is not
//! permitted (no CAP_SYS_NICE, a memlock limit, a CPU outside the container's set, no access to
//! the PM QoS device) is skipped with a warning, and the loop runs anyway.
//!
//! The last two are what `cyclictest` does by default, and on an idle machine they decide the
//! wake-up lateness: without a latency request an idle CPU enters a deep idle state (in a
//! virtual machine, the vCPU halts and the host deschedules it) and the wake-up pays for leaving
//! it; a loaded CPU never gets there, which is why the two only differed unloaded.

use std::io::Write;

/// What to set up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct RtConfig {
    /// SCHED_FIFO priority (1..=99), or none.
    pub fifo_priority: Option<i32>,
    /// Lock current and future memory.
    pub lock_memory: bool,
    /// Pin the calling thread to this CPU.
    pub cpu: Option<usize>,
    /// Touch this many bytes of stack so the loop never page-faults on it.
    pub prefault_stack_bytes: usize,
    /// Timer slack of the calling thread (ns; the kernel's default is 50 us, cyclictest sets
    /// 1 ns). The kernel ignores it for SCHED_FIFO threads, so it matters when the priority is
    /// not permitted.
    pub timer_slack_ns: Option<u64>,
    /// Ask the kernel's PM QoS for CPU wake-up latency at most this (us; cyclictest asks for
    /// 0), held until the report's [`RtReport::cpu_latency`] is dropped.
    pub cpu_latency_us: Option<i32>,
}

/// What was applied and what was skipped (with the reason).
#[derive(Debug, Default)]
pub struct RtReport {
    /// Set-ups that took effect.
    pub applied: Vec<&'static str>,
    /// Set-ups skipped, each with why.
    pub warnings: Vec<String>,
    /// The CPU latency request, if made: keep it alive for as long as the loop runs.
    pub cpu_latency: Option<CpuLatency>,
}

/// A PM QoS CPU wake-up latency request (`/dev/cpu_dma_latency`); the kernel drops it when the
/// file is closed, that is when this is dropped.
#[derive(Debug)]
pub struct CpuLatency {
    _file: std::fs::File,
}

impl CpuLatency {
    /// Requests wake-up latency at most `us` microseconds (0: the CPU only polls when idle).
    pub fn request(us: i32) -> std::io::Result<Self> {
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/cpu_dma_latency")?;
        // the device takes a binary 32-bit value
        file.write_all(&us.to_ne_bytes())?;
        Ok(CpuLatency { _file: file })
    }
}

fn last_os_error() -> String {
    std::io::Error::last_os_error().to_string()
}

/// Applies `config` to the calling thread. Never fails: what is not permitted is reported.
pub fn setup_realtime(config: &RtConfig) -> RtReport {
    let mut r = RtReport::default();
    if let Some(p) = config.fifo_priority {
        let param = libc::sched_param { sched_priority: p };
        // SAFETY: a valid sched_param; pid 0 is the calling thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
            r.applied.push("SCHED_FIFO");
        } else {
            r.warnings.push(format!(
                "SCHED_FIFO priority {p} skipped: {}",
                last_os_error()
            ));
        }
    }
    if config.lock_memory {
        // SAFETY: plain syscall with flag arguments.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            r.applied.push("mlockall");
        } else {
            r.warnings
                .push(format!("mlockall skipped: {}", last_os_error()));
        }
    }
    if let Some(cpu) = config.cpu {
        // SAFETY: cpu_set_t is plain data, zeroed then filled with CPU_SET; pid 0 is the
        // calling thread.
        let ok = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            if cpu < libc::CPU_SETSIZE as usize {
                libc::CPU_SET(cpu, &mut set);
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
            } else {
                false
            }
        };
        if ok {
            r.applied.push("affinity");
        } else {
            r.warnings.push(format!(
                "affinity to CPU {cpu} skipped: {}",
                last_os_error()
            ));
        }
    }
    if let Some(ns) = config.timer_slack_ns {
        // 0 would reset to the default slack, so at least 1 ns is asked for
        let ns = ns.max(1) as libc::c_ulong;
        // SAFETY: plain prctl with integer arguments.
        if unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, ns, 0, 0, 0) } == 0 {
            r.applied.push("timer slack");
        } else {
            r.warnings
                .push(format!("timer slack {ns} ns skipped: {}", last_os_error()));
        }
    }
    if let Some(us) = config.cpu_latency_us {
        match CpuLatency::request(us) {
            Ok(c) => {
                r.cpu_latency = Some(c);
                r.applied.push("cpu latency");
            }
            Err(e) => r
                .warnings
                .push(format!("cpu latency request of {us} us skipped: {e}")),
        }
    }
    if config.prefault_stack_bytes > 0 {
        prefault_stack(config.prefault_stack_bytes);
        r.applied.push("prefaulted stack");
    }
    r
}

/// Writes `bytes` of stack in 4 KiB pages so that they are resident (and locked, after
/// `mlockall`).
fn prefault_stack(bytes: usize) {
    const CHUNK: usize = 16 * 1024;
    #[inline(never)]
    fn touch(remaining: usize) {
        let mut buf = [0u8; CHUNK];
        for i in (0..CHUNK).step_by(4096) {
            // volatile so the writes are not optimised away
            // SAFETY: `i` is inside `buf`.
            unsafe { std::ptr::write_volatile(buf.as_mut_ptr().add(i), 1) };
        }
        std::hint::black_box(&buf);
        if remaining > CHUNK {
            touch(remaining - CHUNK);
        }
    }
    touch(bytes);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slack_ns() -> i32 {
        // SAFETY: PR_GET_TIMERSLACK takes no pointer and returns the slack.
        unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) }
    }

    #[test]
    fn timer_slack_is_set_on_the_calling_thread() {
        // in a thread of its own, so the test harness's threads keep their slack
        std::thread::spawn(|| {
            let before = slack_ns();
            let r = setup_realtime(&RtConfig {
                timer_slack_ns: Some(1),
                ..RtConfig::default()
            });
            assert_eq!(r.applied, vec!["timer slack"], "{:?}", r.warnings);
            assert_eq!(slack_ns(), 1, "slack was {before} ns");
        })
        .join()
        .unwrap();
    }

    #[test]
    fn an_unavailable_request_is_a_warning_not_a_failure() {
        let r = setup_realtime(&RtConfig {
            cpu_latency_us: Some(0),
            ..RtConfig::default()
        });
        // either the device accepted it and the request is held, or a warning says why not
        assert_eq!(r.cpu_latency.is_some(), r.applied.contains(&"cpu latency"));
        assert_eq!(r.cpu_latency.is_none(), r.warnings.len() == 1);
    }
}
