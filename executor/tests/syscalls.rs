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

use common::*;
use executor::{Reason, Record, State};

/// Environment variable that puts this test binary in its child mode.
const CHILD: &str = "EXECUTOR_SYSCALL_TEST_CHILD";
/// The descriptor the child reports on (its standard output, duplicated: nothing in the
/// project writes to it).
const REPORT_FD: i32 = 977;
/// The child's exit code when every check passed.
const PASSED: i32 = 42;
/// The child's exit code when a system call was trapped.
const TRAPPED: i32 = 3;
/// The child's exit code when the scenario did not go as checked.
const WRONG: i32 = 4;

#[cfg(target_arch = "x86_64")]
const AUDIT_ARCH: u32 = 0xC000_003E;
#[cfg(target_arch = "aarch64")]
const AUDIT_ARCH: u32 = 0xC000_00B7;
const PR_SET_NO_NEW_PRIVS: libc::c_int = 38;

/// Writes `msg` to the report descriptor (a raw call the filter lets through).
fn report(msg: &[u8]) {
    // SAFETY: a write of a valid buffer to a descriptor; the result is not needed
    unsafe {
        libc::syscall(libc::SYS_write, REPORT_FD, msg.as_ptr(), msg.len());
    }
}

/// Ends the process with `code` (`exit_group`, allowed by the filter).
fn exit_group(code: i32) -> ! {
    // SAFETY: ends the process; nothing is left to run
    unsafe {
        libc::syscall(libc::SYS_exit_group, code);
    }
    unreachable!("exit_group returned")
}

/// The SIGSYS handler: reports the trapped call's number and ends the child. It makes no
/// call but the two the filter allows, and allocates nothing.
extern "C" fn trapped(_sig: libc::c_int, info: *mut libc::siginfo_t, _ctx: *mut libc::c_void) {
    // siginfo for SIGSYS: signo, errno, code (12 bytes, padded to 16), then the call's
    // address (8 bytes) and its number (int) at offset 24 (`man 2 seccomp`, SECCOMP_RET_TRAP)
    // SAFETY: the kernel passes a valid siginfo for a SIGSYS it raised
    let nr = unsafe { *(info as *const u8).add(24).cast::<i32>() };
    let mut buf = *b"system call trapped in the cycle: nr           \n";
    let mut v = nr.unsigned_abs();
    let mut i = buf.len() - 2;
    loop {
        buf[i] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
        i -= 1;
    }
    report(&buf);
    exit_group(TRAPPED);
}

/// Installs the handler for SIGSYS, then the filter on this thread: `exit_group` and
/// `write` to [`REPORT_FD`] pass, every other call (and any other architecture's) traps.
fn install_filter() {
    use libc::{sock_filter, sock_fprog, BPF_ABS, BPF_JEQ, BPF_JMP, BPF_K, BPF_LD, BPF_RET, BPF_W};
    // SAFETY: a sigaction with a valid handler; zeroed fields are valid for the struct
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = trapped as *const () as usize;
        sa.sa_flags = libc::SA_SIGINFO;
        assert_eq!(libc::sigaction(libc::SIGSYS, &sa, std::ptr::null_mut()), 0);
    }
    let stmt = |code: u32, k: u32| sock_filter {
        code: code as u16,
        jt: 0,
        jf: 0,
        k,
    };
    let jeq = |k: u32, jt: u8, jf: u8| sock_filter {
        code: (BPF_JMP | BPF_JEQ | BPF_K) as u16,
        jt,
        jf,
        k,
    };
    // struct seccomp_data: nr (0), arch (4), instruction pointer (8), args (16, 24, ...);
    // the low word of args[0] is at 16 on these little-endian targets
    let prog = [
        stmt(BPF_LD | BPF_W | BPF_ABS, 4),
        jeq(AUDIT_ARCH, 1, 0),
        stmt(BPF_RET | BPF_K, libc::SECCOMP_RET_TRAP),
        stmt(BPF_LD | BPF_W | BPF_ABS, 0),
        jeq(libc::SYS_exit_group as u32, 0, 1),
        stmt(BPF_RET | BPF_K, libc::SECCOMP_RET_ALLOW),
        jeq(libc::SYS_write as u32, 0, 3),
        stmt(BPF_LD | BPF_W | BPF_ABS, 16),
        jeq(REPORT_FD as u32, 0, 1),
        stmt(BPF_RET | BPF_K, libc::SECCOMP_RET_ALLOW),
        stmt(BPF_RET | BPF_K, libc::SECCOMP_RET_TRAP),
    ];
    let fprog = sock_fprog {
        len: prog.len() as u16,
        filter: prog.as_ptr() as *mut sock_filter,
    };
    // SAFETY: prctl and seccomp with valid arguments; the program outlives the call (the
    // kernel copies it)
    unsafe {
        assert_eq!(libc::prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0), 0);
        let r = libc::syscall(
            libc::SYS_seccomp,
            libc::SECCOMP_SET_MODE_FILTER,
            0,
            &fprog as *const sock_fprog,
        );
        assert_eq!(r, 0, "seccomp: {}", std::io::Error::last_os_error());
    }
}

/// The scenario of `alloc.rs`: the fold with the chair knocked at cycle 1500 while the left
/// arm is in its transfer, a stop, a request and a new plan.
fn knocked_fold() -> Run {
    let mut run = harness(fold_plan(), config());
    run.h.plant.faults.chair_bump = Some((1500, 0.15));
    run
}

/// The child: plans, then runs the scenario under the filter.
fn child() -> ! {
    // SAFETY: dup of the child's standard output to a fixed descriptor number
    unsafe {
        assert_eq!(libc::dup2(1, REPORT_FD), REPORT_FD);
    }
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
    install_filter();
    // from here on the thread makes no call but the report and the exit
    let (mut cycles, mut handed) = (0u64, false);
    while cycles < 200_000 {
        run.h.step();
        cycles += 1;
        if run.h.out.request_ready && !handed {
            // the same request as the unfiltered run's (deterministic runs): hand over its
            // answer by swapping boxes (no copy, no allocation, no free)
            if run.h.out.request.request_id != r.request_id {
                report(b"the filtered run's request differs from the unfiltered run's\n");
                exit_group(WRONG);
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
        report(b"passed: the whole run without a system call\n");
        exit_group(PASSED);
    }
    report(b"the filtered run did not go as checked (not done, no stop, or no new plan)\n");
    exit_group(WRONG);
}

/// Runs test `name` of this binary in its child mode and returns what it did.
fn run_child(name: &str) -> std::process::Output {
    let exe = std::env::current_exe().expect("the test binary's path");
    std::process::Command::new(exe)
        .args([name, "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD, "1")
        .output()
        .expect("the child runs")
}

#[test]
fn no_cycle_makes_a_system_call_through_steps_a_stop_and_a_new_plan() {
    if std::env::var_os(CHILD).is_some() {
        child();
    }
    let out = run_child("no_cycle_makes_a_system_call_through_steps_a_stop_and_a_new_plan");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(PASSED),
        "child {:?}\nstdout:\n{stdout}\nstderr:\n{stderr}",
        out.status
    );
    assert!(stdout.contains("passed: the whole run without a system call"));
}

/// The instrument traps: a cycle-like stretch that makes one system call (a `getpid`) ends
/// the child with that call's number reported.
#[test]
fn the_filter_traps_a_system_call_and_names_it() {
    if std::env::var_os(CHILD).is_some() {
        // SAFETY: dup of standard output to the report descriptor
        unsafe {
            assert_eq!(libc::dup2(1, REPORT_FD), REPORT_FD);
        }
        install_filter();
        // SAFETY: getpid has no preconditions
        unsafe {
            libc::syscall(libc::SYS_getpid);
        }
        report(b"not trapped\n");
        exit_group(PASSED);
    }
    let out = run_child("the_filter_traps_a_system_call_and_names_it");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(TRAPPED), "{stdout}");
    let expected = format!("system call trapped in the cycle: nr {}", libc::SYS_getpid);
    // the report follows the test harness's own "test ... " on the same line
    let line = stdout
        .find("system call trapped")
        .and_then(|at| stdout[at..].lines().next())
        .unwrap_or_default()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    assert_eq!(line, expected, "{stdout}");
}
