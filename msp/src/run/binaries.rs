//! Where the launcher finds the process binaries (`sim`, `estimator`, `planner`, `executor`),
//! and how it makes sure they are built.
//!
//! `cargo run --release -- demo` builds only the `msp` binary (Cargo builds the packages that
//! `cargo run` names, no more). The process binaries are bins of their own crates, so the
//! launcher looks for them **beside its own executable** (`target/<profile>/`), and when it was
//! started by Cargo (Cargo sets `CARGO` for the programs it runs) it first runs
//! `$CARGO build [--release] -p sim -p estimator -p planner -p executor --bins` on this
//! workspace in its own profile: a no-op when they are fresh, a rebuild when they are stale.
//! Started any other way, a missing binary is an error that names it and the command that
//! builds it.
//!
//! The integration tests of the `tests` crate include this file (`#[path]`), so they find and
//! build the binaries by the same rule: one place for it. They build with
//! [`Build::WorkspaceTests`] (`$CARGO test --workspace --no-run`): the binaries exactly as
//! `cargo test --workspace` builds them, so that under that command (CI's) the build is a
//! no-op. A narrower `cargo build -p ...` there would resolve the dependencies' features for
//! another set of packages and compile many of them a second time.

use std::ffi::OsString;
use std::fmt;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The process binaries of the closed loop, in start order; each is the bin of the crate of
/// the same name.
pub const PROCESS_BINARIES: [&str; 4] = ["sim", "estimator", "planner", "executor"];

/// The workspace manifest, known when this file is compiled (every crate that includes it sits
/// one level below the workspace root).
fn workspace_manifest() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("Cargo.toml")
}

/// Why the binaries could not be found or built.
#[derive(Debug)]
pub enum LocateError {
    /// The path of the running executable is unknown.
    CurrentExe(std::io::Error),
    /// `cargo build` failed (or could not be started).
    Build {
        /// The command as run.
        command: String,
        /// What went wrong.
        reason: String,
    },
    /// A binary is not there.
    Missing {
        /// Its name.
        name: String,
        /// Where it was looked for.
        path: PathBuf,
        /// The command that builds it.
        build: String,
    },
}

impl fmt::Display for LocateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LocateError::CurrentExe(e) => write!(f, "cannot find the running executable: {e}"),
            LocateError::Build { command, reason } => write!(f, "`{command}` failed: {reason}"),
            LocateError::Missing { name, path, build } => write!(
                f,
                "process binary `{name}` not found at {} (build it with `{build}` from the \
                 workspace root)",
                path.display()
            ),
        }
    }
}

impl std::error::Error for LocateError {}

/// The directory of the running executable's profile (`target/<profile>`): the executable's
/// own directory, or its parent for a test executable in `target/<profile>/deps`.
pub fn profile_dir() -> Result<PathBuf, LocateError> {
    let exe = std::env::current_exe().map_err(LocateError::CurrentExe)?;
    let mut dir = exe
        .parent()
        .map(Path::to_path_buf)
        .ok_or_else(|| LocateError::CurrentExe(std::io::Error::other("no parent directory")))?;
    if dir.file_name().is_some_and(|n| n == "deps") {
        dir.pop();
    }
    Ok(dir)
}

/// The Cargo flags that select the profile `dir` belongs to (`target/debug` is the `dev`
/// profile, `target/release` the `release` one, any other directory a custom profile).
fn profile_flags(dir: &Path) -> Vec<String> {
    match dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") | None => Vec::new(),
        Some("release") => vec!["--release".into()],
        Some(other) => vec!["--profile".into(), other.into()],
    }
}

/// How Cargo builds the binaries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Build {
    /// `cargo build [profile] -p NAME... --bins`: just the binaries asked for (the launcher).
    Bins,
    /// `cargo test --workspace --no-run`: every binary as `cargo test --workspace` builds it
    /// (the process tests; see the module docs).
    #[allow(dead_code)] // built only by the `tests` crate, which includes this file
    WorkspaceTests,
}

/// The Cargo arguments (after `cargo`) that build `packages`' bins in the profile of `dir`.
fn build_args(dir: &Path, packages: &[&str], how: Build) -> Vec<String> {
    let mut words = Vec::new();
    match how {
        Build::Bins => {
            words.push("build".to_string());
            words.extend(profile_flags(dir));
            for p in packages {
                words.push("-p".into());
                words.push((*p).to_string());
            }
            words.push("--bins".into());
        }
        Build::WorkspaceTests => {
            words.extend(["test", "--workspace", "--no-run"].map(String::from));
            words.extend(profile_flags(dir));
        }
    }
    words
}

/// The command line that builds `packages`' bins in the profile of `dir`, as a person types it
/// at the workspace root.
pub fn build_command_line(dir: &Path, packages: &[&str], how: Build) -> String {
    let mut words = vec!["cargo".to_string()];
    words.extend(build_args(dir, packages, how));
    words.join(" ")
}

/// Finds the bins `names` (of the packages of the same names) beside the running executable,
/// building them first with `$CARGO` (as `how` says) when Cargo started this process. Returns
/// their paths in the order of `names`.
pub fn locate(names: &[&str], how: Build) -> Result<Vec<PathBuf>, LocateError> {
    let dir = profile_dir()?;
    if let Some(cargo) = std::env::var_os("CARGO") {
        build(&cargo, &dir, names, how)?;
    }
    names
        .iter()
        .map(|name| {
            let path = dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
            if path.is_file() {
                Ok(path)
            } else {
                Err(LocateError::Missing {
                    name: (*name).to_string(),
                    path,
                    build: build_command_line(&dir, names, how),
                })
            }
        })
        .collect()
}

/// Runs Cargo to build `packages`' bins in the profile of `dir`. Its progress goes to
/// standard error (standard output stays free for the caller's report).
fn build(cargo: &OsString, dir: &Path, packages: &[&str], how: Build) -> Result<(), LocateError> {
    let mut cmd = Command::new(cargo);
    cmd.args(build_args(dir, packages, how))
        .arg("--manifest-path")
        .arg(workspace_manifest())
        .stdout(std::process::Stdio::null());
    let command = build_command_line(dir, packages, how);
    match cmd.status() {
        Ok(s) if s.success() => Ok(()),
        Ok(s) => Err(LocateError::Build {
            command,
            reason: format!("exit status {s}"),
        }),
        Err(e) => Err(LocateError::Build {
            command,
            reason: e.to_string(),
        }),
    }
}
