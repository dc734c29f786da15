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
