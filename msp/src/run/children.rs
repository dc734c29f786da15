//! The launcher's child processes: started in order, each with its standard output (the one
//! JSON line of counters a process prints at shutdown) and standard error collected by a
//! reader thread, stopped with SIGINT (then SIGKILL after a grace period), and never left
//! behind: [`Children`] stops what is still running when it is dropped (any error path, a
//! panic), every child gets `PR_SET_PDEATHSIG` (it receives SIGTERM if the launcher dies
//! without cleaning up, e.g. SIGKILL), and the launcher's own SIGINT/SIGTERM only sets a flag
//! ([`install_signal_flag`]) that its loop polls, so it always gets to stop its children.

use std::io::{BufRead, BufReader, Read};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Lines of a child's standard error kept for the report (the last ones).
const STDERR_TAIL: usize = 40;

/// Set by the launcher's SIGINT / SIGTERM handler.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    // Only an atomic store: async-signal-safe.
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Makes SIGINT and SIGTERM set a flag ([`interrupted`]) instead of ending the launcher, so
/// that it stops its children and reports. (A Ctrl-C on a terminal reaches the children too:
/// they are in the launcher's process group and shut down by themselves.)
pub fn install_signal_flag() {
    let handler: extern "C" fn(libc::c_int) = on_signal;
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: `on_signal` only stores to an atomic, which is async-signal-safe; the
        // sigaction struct is zeroed (empty mask, no flags) before its handler is set.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = handler as libc::sighandler_t;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(sig, &action, std::ptr::null_mut());
        }
    }
}

/// Whether the launcher received SIGINT or SIGTERM.
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// One running (or finished) child process.
pub struct ChildProcess {
    /// Its binary's name (`sim`, `estimator`, ...).
    pub name: String,
    child: Child,
    status: Option<ExitStatus>,
    stdout: Option<JoinHandle<String>>,
    stderr_tail: Arc<Mutex<Vec<String>>>,
    stderr: Option<JoinHandle<()>>,
}

/// What a child left when it ended.
#[derive(Debug, Clone)]
pub struct Finished {
    /// Its binary's name.
    pub name: String,
    /// Process id it ran with.
    pub pid: u32,
    /// Exit code (`None` when a signal ended it).
    pub code: Option<i32>,
    /// The signal that ended it, if one did.
    pub signal: Option<i32>,
    /// The last JSON object it printed on standard output, if any.
    pub report: Option<serde_json::Value>,
    /// The last lines of its standard error.
    pub stderr_tail: Vec<String>,
}

impl ChildProcess {
    /// Process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The exit status if it has ended (non-blocking).
    pub fn try_status(&mut self) -> std::io::Result<Option<ExitStatus>> {
        if self.status.is_none() {
            self.status = self.child.try_wait()?;
        }
        Ok(self.status)
    }

    /// Sends `signal` unless it has already been reaped (a reaped pid may belong to another
    /// process by now).
    pub fn signal(&mut self, signal: libc::c_int) {
        if matches!(self.try_status(), Ok(None)) {
            // SAFETY: kill(2) with the pid of our own unreaped child and a valid signal.
            unsafe {
                libc::kill(self.child.id() as libc::pid_t, signal);
            }
        }
    }

    /// Waits up to `grace` for it to end, then kills it (SIGKILL) and waits.
    pub fn wait_or_kill(&mut self, grace: Duration) -> ExitStatus {
        let until = Instant::now() + grace;
        loop {
            match self.try_status() {
                Ok(Some(s)) => return s,
                Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(5)),
                _ => break,
            }
        }
        let _ = self.child.kill();
        let status = self.child.wait();
        match status {
            Ok(s) => {
                self.status = Some(s);
                s
            }
            // `wait` fails only if the child was reaped already, which `try_status` records.
            Err(_) => self
                .status
                .unwrap_or_else(|| std::os::unix::process::ExitStatusExt::from_raw(libc::SIGKILL)),
        }
    }

    /// Stops it (SIGINT, SIGKILL after `grace`) and collects what it printed.
    pub fn finish(mut self, grace: Duration) -> Finished {
        self.signal(libc::SIGINT);
        let status = self.wait_or_kill(grace);
        let stdout = self
            .stdout
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        if let Some(h) = self.stderr.take() {
            let _ = h.join();
        }
        // The report is the last line that is a JSON object (anything else is not ours).
        let report = stdout
            .lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .rfind(serde_json::Value::is_object);
        let stderr_tail = self
            .stderr_tail
            .lock()
            .map(|t| t.clone())
            .unwrap_or_default();
        use std::os::unix::process::ExitStatusExt;
        Finished {
            name: self.name.clone(),
            pid: self.child.id(),
            code: status.code(),
            signal: status.signal(),
            report,
            stderr_tail,
        }
    }
}

impl Drop for ChildProcess {
    fn drop(&mut self) {
        if matches!(self.try_status(), Ok(None)) {
            self.signal(libc::SIGINT);
            self.wait_or_kill(Duration::from_secs(2));
        }
    }
}

/// Puts process `pid` (its main thread, and the threads it creates from then on) under
/// SCHED_FIFO at `priority`. Fails (with the system's reason) where that is not permitted.
pub fn set_fifo(pid: u32, priority: i32) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    let pid = libc::pid_t::try_from(pid).map_err(|_| format!("pid {pid} out of range"))?;
    // SAFETY: a valid sched_param for a process id this launcher started.
    if unsafe { libc::sched_setscheduler(pid, libc::SCHED_FIFO, &param) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error().to_string())
    }
}

/// Starts `path` with `args`: standard input closed, standard output and error collected, and
/// SIGTERM delivered to it should the launcher die first.
pub fn spawn(name: &str, path: &Path, args: &[String]) -> std::io::Result<ChildProcess> {
    let mut cmd = Command::new(path);
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    // SAFETY: the closure runs in the child between fork and exec and only calls prctl(2),
    // which is async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let mut child = cmd.spawn()?;
    let stdout = child.stdout.take().map(|mut out| {
        std::thread::spawn(move || {
            let mut text = String::new();
            let _ = out.read_to_string(&mut text);
            text
        })
    });
    let tail = Arc::new(Mutex::new(Vec::new()));
    let stderr = child.stderr.take().map(|err| {
        let tail = Arc::clone(&tail);
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                if let Ok(mut t) = tail.lock() {
                    if t.len() == STDERR_TAIL {
                        t.remove(0);
                    }
                    t.push(line);
                }
            }
        })
    });
    Ok(ChildProcess {
        name: name.to_string(),
        child,
        status: None,
        stdout,
        stderr_tail: tail,
        stderr,
    })
}
