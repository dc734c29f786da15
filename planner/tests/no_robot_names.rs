//! No library source names a PR2 link or joint: the robot is described once, in the scene
//! (`[[robot.arms]]`, `torso_joint`), and read through `model::arms`. Test modules (from
//! `#[cfg(test)]` on) may use the project's assets by name.

use std::path::{Path, PathBuf};

/// Names of the PR2's arm links and joints that only the scene may write.
const PR2_NAMES: [&str; 3] = ["gripper_tool_frame", "_shoulder_pan_", "torso_lift_link"];

/// The library crates whose sources are checked (every crate that reads the arms).
const CRATES: [&str; 5] = ["model", "planner", "executor", "sim", "estimator"];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Every `file:line: text` of the library sources under `src` (before a `#[cfg(test)]`) that
/// contains one of [`PR2_NAMES`].
fn hits(src: &Path) -> Vec<String> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for (i, line) in text.lines().enumerate() {
            if line.trim_start().starts_with("#[cfg(test)]") {
                break;
            }
            if PR2_NAMES.iter().any(|n| line.contains(n)) {
                out.push(format!("{}:{}: {}", f.display(), i + 1, line.trim()));
            }
        }
    }
    out
}

#[test]
fn library_sources_name_no_pr2_link_or_joint() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut found = Vec::new();
    for c in CRATES {
        let src = root.join(c).join("src");
        assert!(src.is_dir(), "{} is not a directory", src.display());
        found.extend(hits(&src));
    }
    assert!(
        found.is_empty(),
        "library sources name PR2 links or joints (they belong in the scene file):\n{}",
        found.join("\n")
    );
}

#[test]
fn the_check_finds_a_name() {
    let dir = std::env::temp_dir().join(format!("msp-no-robot-names-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("a.rs"),
        "fn f() {}\nconst T: &str = \"l_gripper_tool_frame\";\n#[cfg(test)]\nconst U: &str = \"torso_lift_link\";\n",
    )
    .unwrap();
    let found = hits(&dir);
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(found[0].contains("a.rs:2:"), "{found:?}");
}
