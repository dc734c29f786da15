//! The Python example (`examples/python/joint_state.py`, written from `docs/IPC.md` alone)
//! against a Rust publisher over real iceoryx2 services: it must use the same iceoryx2 version,
//! mirror the Rust layout, and read exactly what Rust sent.
//!
//! Ignored by default because it needs the PyPI `iceoryx2` package: `.ci/run` installs it in a
//! virtual environment and runs `MSP_PYTHON=<its python> cargo test -p ipc_types --test
//! python_client -- --ignored` (it prints `skipped: <reason>` when the package cannot be
//! installed). `MSP_PYTHON` defaults to `python3`.

mod common;

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use common::unique_prefix;
use iceoryx2::prelude::*;
use ipc_types::layout::layouts;
use ipc_types::*;
use serde_json::Value;

/// How long to wait for the Python process before failing (a bound on a hang).
const HANG: Duration = Duration::from_secs(30);

fn python() -> String {
    std::env::var("MSP_PYTHON").unwrap_or_else(|_| "python3".into())
}

fn repo_file(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(path)
}

fn script() -> PathBuf {
    repo_file("examples/python/joint_state.py")
}

/// The iceoryx2 version the Rust side is built with, from `Cargo.lock`.
fn rust_iceoryx2_version() -> String {
    let lock = std::fs::read_to_string(repo_file("Cargo.lock")).expect("read Cargo.lock");
    let mut lines = lock.lines();
    while let Some(line) = lines.next() {
        if line == "name = \"iceoryx2\"" {
            let version = lines.next().expect("a version line after the name");
            return version
                .strip_prefix("version = \"")
                .and_then(|v| v.strip_suffix('"'))
                .expect("version = \"...\"")
                .to_owned();
        }
    }
    panic!("iceoryx2 not in Cargo.lock");
}

/// Kills the child if the test fails before it exits.
struct Reaped(Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
#[ignore = "needs the PyPI iceoryx2 package; .ci/run installs it and runs this"]
fn python_package_matches_the_rust_side() {
    let out = Command::new(python())
        .args([
            "-c",
            "import importlib.metadata as m; print(m.version('iceoryx2'))",
        ])
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "the iceoryx2 Python package is not importable with {}: {}",
        python(),
        String::from_utf8_lossy(&out.stderr)
    );
    let python_version = String::from_utf8(out.stdout).unwrap().trim().to_owned();
    assert_eq!(
        python_version,
        rust_iceoryx2_version(),
        "the Python package must be the iceoryx2 release the Rust side uses"
    );
}

#[test]
#[ignore = "needs the PyPI iceoryx2 package; .ci/run installs it and runs this"]
fn python_ctypes_layout_matches_rust() {
    let out = Command::new(python())
        .arg(script())
        .arg("--layout")
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let py: Value = serde_json::from_slice(&out.stdout).expect("JSON layout");
    for t in layouts()
        .iter()
        .filter(|t| ["Header", "JointState"].contains(&t.name))
    {
        let p = &py[t.name];
        assert_eq!(p["size"], t.size, "{} size", t.name);
        assert_eq!(p["align"], t.align, "{} alignment", t.name);
        let fields = p["fields"].as_array().expect("fields");
        assert_eq!(fields.len(), t.fields.len(), "{} fields", t.name);
        for (pf, rf) in fields.iter().zip(&t.fields) {
            assert_eq!(pf[0], rf.name, "{}", t.name);
            assert_eq!(pf[1], rf.offset, "{}.{} offset", t.name, rf.name);
            assert_eq!(pf[2], rf.size, "{}.{} size", t.name, rf.name);
        }
    }
}

/// Message `i`. Its values are dyadic fractions, so that they survive the trip through
/// Python's JSON and `serde_json`'s parser (not correctly rounded by default) bit for bit.
fn joint_state(i: usize) -> JointState {
    let q: Vec<f64> = (0..7)
        .map(|j| 0.125 * i as f64 - 0.0625 * j as f64)
        .collect();
    let v: Vec<f64> = (0..7).map(|j| -0.5 + 0.125 * j as f64).collect();
    JointState::from_slice(1.0 + 0.25 * i as f64, &q, &v).unwrap()
}

#[test]
#[ignore = "needs the PyPI iceoryx2 package; .ci/run installs it and runs this"]
fn python_reads_what_rust_publishes() {
    const COUNT: usize = 5;
    let names = ServiceNames::new(&unique_prefix("python")).unwrap();
    let mut child = Reaped(
        Command::new(python())
            .arg(script())
            .args(["--instance", names.prefix(), "--count"])
            .arg(COUNT.to_string())
            .args(["--timeout", "20"])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start the Python example"),
    );
    let (tx, rx) = mpsc::channel();
    let stdout = child.0.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let next = || -> Value {
        let line = rx
            .recv_timeout(HANG)
            .expect("a line from the Python example");
        serde_json::from_str(&line).unwrap_or_else(|e| panic!("not JSON: {line:?}: {e}"))
    };
    assert_eq!(next(), serde_json::json!({"ready": true}));

    {
        cleanup_dead_nodes::<ipc::Service>(Config::global_config()).unwrap();
        let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
        // Python created the services with the documented settings; Rust opens them with its own
        let service = open_service::<_, JointState>(&node, &names).unwrap();
        let events = open_event_service(&node, &names, Topic::JointState).unwrap();
        let mut publisher = MessagePublisher::with_notifier(&service, &events).unwrap();
        let mut publisher_seen = None;
        for i in 0..COUNT {
            let sent = joint_state(i);
            assert_eq!(publisher.send_copy(&sent).unwrap(), i as u64);
            let got = next();
            assert_eq!(got["sequence"], i as u64);
            assert_eq!(got["stamp"].as_f64(), Some(sent.header.stamp));
            let as_f64 = |v: &Value| -> Vec<f64> {
                v.as_array()
                    .expect("array")
                    .iter()
                    .map(|x| x.as_f64().expect("number"))
                    .collect()
            };
            assert_eq!(as_f64(&got["positions"]), sent.positions());
            assert_eq!(as_f64(&got["velocities"]), sent.velocities());
            let publisher_id = got["publisher"].clone();
            assert_eq!(
                *publisher_seen.get_or_insert(publisher_id.clone()),
                publisher_id
            );
        }
        assert_eq!(
            next(),
            serde_json::json!({"received": COUNT, "lost": 0, "rejected": 0})
        );
        let status = child.0.wait().expect("wait for Python");
        assert!(status.success(), "Python exited with {status}");
    }
}
