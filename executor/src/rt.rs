//! Optional real-time set-up of the thread that runs the loop: SCHED_FIFO priority,
//! `mlockall(MCL_CURRENT | MCL_FUTURE)`, CPU affinity and a pre-faulted stack. Each is tried on
//! its own; one that is not permitted (no CAP_SYS_NICE, a memlock limit, a CPU outside the
//! container's set) is skipped with a warning, and the loop runs anyway.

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
}

/// What was applied and what was skipped (with the reason).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RtReport {
    /// Set-ups that took effect.
    pub applied: Vec<&'static str>,
    /// Set-ups skipped, each with why.
    pub warnings: Vec<String>,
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
