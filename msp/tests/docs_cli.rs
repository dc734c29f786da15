//! The docs agree with the code: the fold plan shown in README.md and docs/PLANNER.md is what
//! `msp plan --scenario fold --validate` prints, step for step.

mod common;

use common::*;

/// The lines of the fold's human output that the docs show: the header, the steps and the
/// validation line (the statistics line carries timings and is left out of the docs).
fn fold_output() -> Vec<String> {
    let o = msp(&["plan", "--scenario", "fold", "--validate"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter(|l| !l.trim_start().starts_with("regrasps mid-motion"))
        .map(str::to_owned)
        .collect()
}

#[test]
fn the_docs_show_the_fold_the_planner_finds() {
    let out = fold_output();
    assert!(out.len() >= 8, "{out:?}");
    let shown = format!(
        "$ msp plan --scenario fold --validate\n{}\n",
        out.join("\n")
    );
    for doc in ["README.md", "docs/PLANNER.md"] {
        let text = std::fs::read_to_string(root().join(doc)).unwrap();
        assert!(
            text.contains(&shown),
            "{doc} does not show the real fold output; paste this:\n{shown}"
        );
    }
}
