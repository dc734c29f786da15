//! Shared pieces of command output: JSON printing, pose and number formatting, error
//! messages, and the parsers of count flags.

use std::process::ExitCode;

use nalgebra::Isometry3;
use serde::Serialize;

pub use model::error::Num;

/// One line for an error and its causes, each said once. Error types in this workspace often
/// quote their cause in their own message *and* return it as `source()` (thiserror's
/// `#[error("scene: {0}")]` with `#[from]`), so printing the whole chain would repeat it (a
/// missing file came out three times); a cause already quoted by the text before it is left
/// out.
pub fn error_message(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

/// Ends a command whose request was well formed but has no answer: the reason on stderr (also
/// when the report went to stdout as JSON), exit code 1.
pub fn no_answer(reason: &str) -> ExitCode {
    eprintln!("no answer: {reason}");
    ExitCode::from(1)
}

/// Parses a count flag that must be at least 1 (`--samples`, `--threads`, ...), so that 0 is
/// refused with the flag named instead of being accepted silently.
pub fn positive_count(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("not a whole number ({e})")),
    }
}

/// Prints a value as pretty JSON on standard output.
pub fn print_json<T: Serialize>(value: &T) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}

/// A pose as the CLI prints it: translation and rotation matrix.
#[derive(Serialize, Debug)]
pub struct PoseJson {
    /// x, y, z in metres.
    pub translation: [f64; 3],
    /// Row-major rotation matrix.
    pub rotation: [[f64; 3]; 3],
}

impl From<&Isometry3<f64>> for PoseJson {
    fn from(p: &Isometry3<f64>) -> Self {
        let t = p.translation.vector;
        let r = p.rotation.to_rotation_matrix();
        let m = r.matrix();
        PoseJson {
            translation: [t.x, t.y, t.z],
            rotation: [
                [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
                [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
            ],
        }
    }
}
