//! A seccomp filter that traps every system call of the thread that installs it, for the tests
//! that show a cycle makes none (`syscalls.rs`, `node_syscalls.rs`). A filter cannot be
//! removed, so each such test runs in a child process (its own test binary again, in child
//! mode, [`run_child`]); a trapped call ends the child with [`TRAPPED`] and the call's number
//! on [`REPORT_FD`], which the parent reads from the child's standard output.

#![cfg(all(
    target_os = "linux",
    any(target_arch = "x86_64", target_arch = "aarch64")
))]

/// Environment variable that puts a test binary in its child mode.
pub const CHILD: &str = "EXECUTOR_SYSCALL_TEST_CHILD";
/// The descriptor the child reports on (its standard output, duplicated: nothing in the
/// project writes to it).
pub const REPORT_FD: i32 = 977;
/// The child's exit code when every check passed.
pub const PASSED: i32 = 42;
/// The child's exit code when a system call was trapped.
pub const TRAPPED: i32 = 3;
/// The child's exit code when the scenario did not go as checked.
pub const WRONG: i32 = 4;

#[cfg(target_arch = "x86_64")]
const AUDIT_ARCH: u32 = 0xC000_003E;
#[cfg(target_arch = "aarch64")]
const AUDIT_ARCH: u32 = 0xC000_00B7;
const PR_SET_NO_NEW_PRIVS: libc::c_int = 38;

/// What the filter lets through besides the report and the exit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Allow {
    /// Nothing else.
    Nothing,
    /// The fixed-rate loop's own sleep to its deadline, `clock_nanosleep(CLOCK_MONOTONIC,
    /// TIMER_ABSTIME, ...)` and no other form, and reading the clock (`clock_gettime`, which
    /// the vDSO answers without entering the kernel where the clock source allows it, as on
    /// the project's machines).
    LoopSleep,
}

/// Whether this process is a test's child.
pub fn is_child() -> bool {
    std::env::var_os(CHILD).is_some()
}

/// Runs test `name` of this binary in its child mode and returns what it did.
pub fn run_child(name: &str) -> std::process::Output {
    let exe = std::env::current_exe().expect("the test binary's path");
    std::process::Command::new(exe)
        .args([name, "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD, "1")
        .output()
        .expect("the child runs")
}

/// Writes `msg` to the report descriptor (a raw call the filter lets through).
pub fn report(msg: &[u8]) {
    // SAFETY: a write of a valid buffer to a descriptor; the result is not needed
    unsafe {
        libc::syscall(libc::SYS_write, REPORT_FD, msg.as_ptr(), msg.len());
    }
}

/// Ends the process with `code` (`exit_group`, allowed by the filter).
pub fn exit_group(code: i32) -> ! {
    // SAFETY: ends the process; nothing is left to run
    unsafe {
        libc::syscall(libc::SYS_exit_group, code);
    }
    unreachable!("exit_group returned")
}

/// Reports `msg` and ends the child with `code`.
pub fn finish(code: i32, msg: &[u8]) -> ! {
    report(msg);
    exit_group(code)
}

/// The SIGSYS handler: reports the trapped call's number and ends the child. It makes no
/// call but the two the filter allows, and allocates nothing.
extern "C" fn trapped(_sig: libc::c_int, info: *mut libc::siginfo_t, _ctx: *mut libc::c_void) {
    // siginfo for SIGSYS: signo, errno, code (12 bytes, padded to 16), then the call's
    // address (8 bytes) and its number (int) at offset 24 (`man 2 seccomp`, SECCOMP_RET_TRAP)
    // SAFETY: the kernel passes a valid siginfo for a SIGSYS it raised
    let (nr, addr) = unsafe {
        let base = info as *const u8;
        (*base.add(24).cast::<i32>(), *base.add(16).cast::<u64>())
    };
    // "... call at 0x<hex> nr <decimal>": the address of the instruction after the call (for
    // `addr2line`, less the binary's load address) and the call's number
    let mut buf = *b"system call trapped in the cycle: call at 0x0000000000000000 nr           \n";
    let hex = b"0123456789abcdef";
    for k in 0..16 {
        buf[44 + k] = hex[((addr >> (60 - 4 * k)) & 0xf) as usize];
    }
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
    finish(TRAPPED, &buf);
}

/// One instruction of the filter, its jumps to labels resolved by [`assemble`].
enum Ins {
    /// Load the 32-bit word at this offset of `struct seccomp_data`.
    Load(u32),
    /// Compare with a constant: to the first label if equal, else to the second.
    Jeq(u32, &'static str, &'static str),
    /// Return this action.
    Ret(u32),
    /// A jump target.
    Label(&'static str),
}

/// The BPF program of `prog`: labels dropped, each jump's offsets counted from the next
/// instruction to its label's.
fn assemble(prog: &[Ins]) -> Vec<libc::sock_filter> {
    use libc::{BPF_ABS, BPF_JEQ, BPF_JMP, BPF_K, BPF_LD, BPF_RET, BPF_W};
    // where each label points: the index of the instruction after it
    let mut labels = Vec::new();
    let mut count = 0;
    for ins in prog {
        match ins {
            Ins::Label(l) => labels.push((*l, count)),
            _ => count += 1,
        }
    }
    let target = |l: &str| {
        labels
            .iter()
            .find(|(n, _)| *n == l)
            .unwrap_or_else(|| panic!("no label {l}"))
            .1
    };
    let mut out = Vec::new();
    for ins in prog {
        let here = out.len();
        let f = match *ins {
            Ins::Label(_) => continue,
            Ins::Load(off) => libc::sock_filter {
                code: (BPF_LD | BPF_W | BPF_ABS) as u16,
                jt: 0,
                jf: 0,
                k: off,
            },
            Ins::Jeq(k, t, f) => libc::sock_filter {
                code: (BPF_JMP | BPF_JEQ | BPF_K) as u16,
                jt: (target(t) - here - 1) as u8,
                jf: (target(f) - here - 1) as u8,
                k,
            },
            Ins::Ret(action) => libc::sock_filter {
                code: (BPF_RET | BPF_K) as u16,
                jt: 0,
                jf: 0,
                k: action,
            },
        };
        out.push(f);
    }
    out
}

/// Installs the SIGSYS handler, then the filter on this thread: `exit_group`, `write` to
/// [`REPORT_FD`] and what `allow` names pass; every other call (and any call of another
/// architecture) traps.
pub fn install_filter(allow: Allow) {
    // SAFETY: a sigaction with a valid handler; zeroed fields are valid for the struct
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = trapped as *const () as usize;
        sa.sa_flags = libc::SA_SIGINFO;
        assert_eq!(libc::sigaction(libc::SIGSYS, &sa, std::ptr::null_mut()), 0);
    }
    // struct seccomp_data: nr (0), arch (4), instruction pointer (8), args (16, 24, ...); the
    // low word of an argument is at its offset on these little-endian targets
    let mut prog = vec![
        Ins::Load(4),
        Ins::Jeq(AUDIT_ARCH, "arch", "trap"),
        Ins::Label("arch"),
        Ins::Load(0),
        Ins::Jeq(libc::SYS_exit_group as u32, "allow", "not_exit"),
        Ins::Label("not_exit"),
        Ins::Jeq(libc::SYS_write as u32, "write", "not_write"),
        Ins::Label("not_write"),
    ];
    if allow == Allow::LoopSleep {
        prog.extend([
            Ins::Jeq(libc::SYS_clock_gettime as u32, "allow", "not_gettime"),
            Ins::Label("not_gettime"),
            Ins::Jeq(libc::SYS_clock_nanosleep as u32, "sleep", "trap"),
            Ins::Label("sleep"),
            Ins::Load(16),
            Ins::Jeq(libc::CLOCK_MONOTONIC as u32, "monotonic", "trap"),
            Ins::Label("monotonic"),
            Ins::Load(24),
            Ins::Jeq(libc::TIMER_ABSTIME as u32, "allow", "trap"),
        ]);
    }
    prog.extend([
        Ins::Ret(libc::SECCOMP_RET_TRAP),
        Ins::Label("write"),
        Ins::Load(16),
        Ins::Jeq(REPORT_FD as u32, "allow", "trap"),
        Ins::Label("allow"),
        Ins::Ret(libc::SECCOMP_RET_ALLOW),
        Ins::Label("trap"),
        Ins::Ret(libc::SECCOMP_RET_TRAP),
    ]);
    let filter = assemble(&prog);
    let fprog = libc::sock_fprog {
        len: filter.len() as u16,
        filter: filter.as_ptr() as *mut libc::sock_filter,
    };
    // SAFETY: dup2 of standard output to the report descriptor, prctl and seccomp with valid
    // arguments; the program outlives the call (the kernel copies it)
    unsafe {
        assert_eq!(libc::dup2(1, REPORT_FD), REPORT_FD);
        assert_eq!(libc::prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0), 0);
        let r = libc::syscall(
            libc::SYS_seccomp,
            libc::SECCOMP_SET_MODE_FILTER,
            0,
            &fprog as *const libc::sock_fprog,
        );
        assert_eq!(
            r,
            0,
            "seccomp filter refused: {}",
            std::io::Error::last_os_error()
        );
    }
}

/// Checks a child's end: exit code [`PASSED`] and `expect` in its report, or a panic that
/// shows what the child said.
pub fn assert_passed(out: &std::process::Output, expect: &str) {
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(PASSED),
        "child {:?}\nstdout:\n{stdout}\nstderr:\n{stderr}",
        out.status
    );
    assert!(stdout.contains(expect), "{stdout}");
}

/// The number a trapped child reported (the report follows the test harness's own
/// "test ... " on the same line), if any.
pub fn trapped_call(out: &std::process::Output) -> Option<i64> {
    let stdout = String::from_utf8_lossy(&out.stdout);
    let at = stdout.find("system call trapped in the cycle:")?;
    stdout[at..]
        .lines()
        .next()?
        .split_whitespace()
        .last()?
        .parse()
        .ok()
}
