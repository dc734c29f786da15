//! What every `msp` process binary (`sim`, `estimator`, `planner`, `executor`) does the same way
//! around its loop: logs to standard error, and an exit code with one message for a failure.
//! (Its iceoryx2 node comes from [`crate::process_node`].)

use std::process::ExitCode;

/// Logs to standard error through `tracing`, filtered by `RUST_LOG` (default `info`), in colour
/// only on a terminal. Standard output stays for the process's JSON report line.
pub fn init_logging() {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
}

/// The process's exit: `Ok(code)` as is; `Err((code, message))` prints `error: message` once on
/// standard error and exits with `code` (2 for bad input, 1 for a failure).
pub fn exit_with(result: Result<ExitCode, (u8, String)>) -> ExitCode {
    match result {
        Ok(code) => code,
        Err((code, message)) => {
            eprintln!("error: {message}");
            ExitCode::from(code)
        }
    }
}

/// Stops a child `msp` process as a supervisor does (SIGTERM, which every process binary
/// answers with a clean shutdown), waits for it, and returns its exit status and standard
/// output, whose last line is its JSON report. The child must have been started with its
/// standard output piped.
pub fn terminate_and_collect(
    mut child: std::process::Child,
) -> std::io::Result<(std::process::ExitStatus, String)> {
    use std::io::Read;
    let pid = i32::try_from(child.id())
        .ok()
        .and_then(rustix::process::Pid::from_raw)
        .ok_or_else(|| std::io::Error::other(format!("pid {} out of range", child.id())))?;
    rustix::process::kill_process(pid, rustix::process::Signal::TERM)?;
    let mut out = String::new();
    if let Some(mut stdout) = child.stdout.take() {
        stdout.read_to_string(&mut out)?;
    }
    let status = child.wait()?;
    Ok((status, out))
}

/// A duration flag checked as every process binary checks one: finite, positive, at most `max`
/// seconds; otherwise the error (exit code 2) names the flag and the range.
pub fn seconds(flag: &str, v: f64, max: f64) -> Result<std::time::Duration, (u8, String)> {
    if v.is_finite() && v > 0.0 && v <= max {
        Ok(std::time::Duration::from_secs_f64(v))
    } else {
        Err((2, format!("{flag} {v}: must be within (0, {max}] s")))
    }
}

/// Runs a process's `WaitSet` until `on_event` says stop (`Ok(false)`) or fails: the first
/// error of the callback ends the wait and is returned as is; a failure of the wait itself is
/// `wait_failed(message)`. Returns how the wait ended (a signal, or the callback's stop).
pub fn wait_until_done<S: iceoryx2::service::Service, E>(
    waitset: &iceoryx2::waitset::WaitSet<S>,
    mut on_event: impl FnMut(iceoryx2::waitset::WaitSetAttachmentId<S>) -> Result<bool, E>,
    wait_failed: impl FnOnce(String) -> E,
) -> Result<iceoryx2::waitset::WaitSetRunResult, E> {
    use iceoryx2::prelude::CallbackProgression;
    let mut failure = None;
    let result = waitset.wait_and_process(|id| match on_event(id) {
        Ok(true) => CallbackProgression::Continue,
        Ok(false) => CallbackProgression::Stop,
        Err(e) => {
            failure = Some(e);
            CallbackProgression::Stop
        }
    });
    if let Some(e) = failure {
        return Err(e);
    }
    result.map_err(|e| wait_failed(format!("{e:?}")))
}

/// Prints a process's report as the one JSON line on standard output that the launcher reads
/// (`msp run`), with `"process": process` added. A report that is not a JSON object, or that
/// cannot be serialised, is a failure (exit code 1).
pub fn print_report(process: &str, report: &impl serde::Serialize) -> Result<(), (u8, String)> {
    let mut line = serde_json::to_value(report).map_err(|e| (1, e.to_string()))?;
    let Some(fields) = line.as_object_mut() else {
        return Err((1, format!("the {process} report is not a JSON object")));
    };
    fields.insert("process".into(), process.into());
    println!("{line}");
    Ok(())
}

/// Starts a process binary as a supervisor or a test does: standard input closed, standard
/// output (its JSON report line) on a pipe for [`terminate_and_collect`], its log discarded.
pub fn spawn_reporting(bin: &str, args: &[&str]) -> std::io::Result<std::process::Child> {
    std::process::Command::new(bin)
        .args(args)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
}

/// Runs `bin --instance INSTANCE FLAGS...` once per case `(FLAGS, says)` and checks what every
/// process binary promises for bad input: exit code 2 and an error on standard error that
/// contains `says` (the flag, or the value, it names). The first case that breaks the promise
/// is the error, with the process's exit status and standard error.
pub fn check_flag_errors(
    bin: &str,
    instance: &str,
    cases: &[(&[&str], &str)],
) -> Result<(), String> {
    for (flags, says) in cases {
        let out = std::process::Command::new(bin)
            .args(["--instance", instance])
            .args(*flags)
            .stdin(std::process::Stdio::null())
            .output()
            .map_err(|e| format!("{bin} {flags:?}: cannot run: {e}"))?;
        let err = String::from_utf8_lossy(&out.stderr);
        if out.status.code() != Some(2) || !err.contains(says) {
            return Err(format!(
                "{bin} {flags:?}: exit {:?} (want 2), standard error should name {says:?}: {err}",
                out.status.code()
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_binary_that_does_not_exit_2_breaks_the_promise() {
        // `false` exits 1 whatever it is given
        let e = check_flag_errors("false", "proc_test", &[(&["--period", "0"], "--period")])
            .unwrap_err();
        assert!(e.contains("want 2") && e.contains("--period"), "{e}");
        let e = check_flag_errors("/nonexistent/bin", "proc_test", &[(&[], "x")]).unwrap_err();
        assert!(e.contains("cannot run"), "{e}");
        assert!(check_flag_errors("false", "proc_test", &[]).is_ok());
    }
}
