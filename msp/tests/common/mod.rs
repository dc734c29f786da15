//! What the `msp` command-line tests share: running the binary from the workspace root,
//! reading its JSON, and writing input files of their own.
#![allow(dead_code)] // each test file uses its own part

use std::path::PathBuf;
use std::process::{Command, Output};

/// The workspace root, where the default asset paths resolve.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Runs `msp` with `args` from the workspace root.
pub fn msp(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_msp"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("msp runs")
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Standard output as JSON (the test fails with both streams shown when it is not).
pub fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "not JSON ({e}): {}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    })
}

/// Writes `text` to a file of this test process's own temporary folder.
pub fn write_temp(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("msp-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temporary folder");
    let p = dir.join(name);
    std::fs::write(&p, text).expect("temporary file");
    p
}

/// Runs a bad-input case and asserts what every one must give: exit code 2, exactly one line on
/// stderr starting `error:` that names each of `names`, and no panic. Returns stderr.
pub fn bad_input(args: &[&str], names: &[&str]) -> String {
    let o = msp(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    assert!(err.starts_with("error: "), "{args:?}: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{args:?}: one line: {err}"
    );
    for n in names {
        assert!(err.contains(n), "{args:?}: `{n}` not named in: {err}");
    }
    err
}
