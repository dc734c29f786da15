//! The robot is described once, in the scene: a copy of the PR2 and of the chair with every
//! link and joint renamed (a prefix added to every name and every reference to one), with a
//! scene and a grasp file that differ from the project's only in those names, plans the same
//! fold as the original. Nothing in the planner (or the validator) may know a link by name.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use planner::chair::{ChairConfig, ChairDomain, ChairSetup, SetupPaths};
use planner::validate::{validate_chair_plan, ValidationConfig};
use planner::{plan, Plan, SearchConfig, StepKind};

const PREFIX: &str = "zz_";

fn assets() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets")
}

/// The values of every `attr="..."` attribute of a URDF, for the attributes that name or
/// reference a link or a joint.
fn urdf_names(text: &str) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    for attr in [" name=\"", " link=\"", " joint=\""] {
        for (at, _) in text.match_indices(attr) {
            let rest = &text[at + attr.len()..];
            if let Some(end) = rest.find('"') {
                names.insert(rest[..end].to_string());
            }
        }
    }
    names
}

/// The URDF with the prefix added to every `name`, `link` (parent and child links) and
/// `joint` (mimic leaders) attribute.
fn rename_urdf(text: &str) -> String {
    let mut out = text.to_string();
    for attr in [" name=\"", " link=\"", " joint=\""] {
        out = out.replace(attr, &format!("{attr}{PREFIX}"));
    }
    out
}

/// A TOML file (scene or grasps) with every quoted string and every key that is one of
/// `names` prefixed, and the given paths replaced.
fn rename_toml(text: &str, names: &BTreeSet<String>, paths: &[(&str, &Path)]) -> String {
    let mut lines = Vec::new();
    for line in text.lines() {
        let mut l = line.to_string();
        let trimmed = l.trim_start();
        if let Some((key, _)) = trimmed.split_once('=') {
            let key = key.trim();
            if names.contains(key) {
                l = l.replacen(key, &format!("{PREFIX}{key}"), 1);
            }
        }
        for n in names {
            l = l.replace(&format!("\"{n}\""), &format!("\"{PREFIX}{n}\""));
        }
        for (from, to) in paths {
            l = l.replace(&format!("\"{from}\""), &format!("\"{}\"", to.display()));
        }
        lines.push(l);
    }
    lines.join("\n") + "\n"
}

fn fold(setup: &ChairSetup) -> Plan {
    let goal = setup.chair.variables()[0].limits.upper;
    let from = setup.chair.variables()[0].limits.lower;
    let mut d = ChairDomain::new(setup.clone(), ChairConfig::default(), goal)
        .expect("the chair domain builds");
    let start = d.start_at_rest(from);
    let out = plan(&mut d, start, &SearchConfig::default());
    let plan = out.result.expect("the fold is found");
    let rep = validate_chair_plan(
        &plan,
        setup,
        [None, None],
        goal,
        &ValidationConfig::default(),
    )
    .expect("the validator starts");
    assert!(rep.valid, "the fold fails validation: {:#?}", rep.errors);
    plan
}

#[test]
fn a_renamed_robot_and_chair_plan_the_same_fold() {
    let dir = std::env::temp_dir().join(format!("msp-renamed-robot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let read = |f: &str| std::fs::read_to_string(assets().join(f)).unwrap();
    let (robot, chair) = (read("pr2.urdf"), read("folding_chair.urdf"));
    let mut names = urdf_names(&robot);
    names.extend(urdf_names(&chair));
    assert!(
        names.len() > 50,
        "the PR2 and the chair name their links and joints"
    );
    let (robot_path, chair_path, grasps_path, scene_path) = (
        dir.join("robot.urdf"),
        dir.join("chair.urdf"),
        dir.join("grasps.toml"),
        dir.join("scene.toml"),
    );
    std::fs::write(&robot_path, rename_urdf(&robot)).unwrap();
    std::fs::write(&chair_path, rename_urdf(&chair)).unwrap();
    std::fs::write(
        &grasps_path,
        rename_toml(&read("chair_grasps.toml"), &names, &[]),
    )
    .unwrap();
    let scene = rename_toml(
        &read("scene.toml"),
        &names,
        &[
            ("pr2.urdf", &robot_path),
            ("folding_chair.urdf", &chair_path),
            ("chair_grasps.toml", &grasps_path),
        ],
    );
    std::fs::write(&scene_path, &scene).unwrap();

    let original = ChairSetup::load(&SetupPaths {
        scene: assets().join("scene.toml"),
        ..SetupPaths::default()
    })
    .expect("the project's assets load");
    let renamed = ChairSetup::load(&SetupPaths {
        scene: scene_path,
        ..SetupPaths::default()
    })
    .expect("the renamed copies load");
    // the copy really is renamed: no link of either model keeps its name
    for l in renamed.robot.links().iter().chain(renamed.chair.links()) {
        assert!(
            l.name.starts_with(PREFIX),
            "link `{}` kept its name",
            l.name
        );
    }
    for a in &renamed.arms {
        assert!(a.spec().tip.starts_with(PREFIX) && a.spec().base.starts_with(PREFIX));
    }

    let (a, b) = (fold(&original), fold(&renamed));
    let kinds = |p: &Plan| p.steps.iter().map(|s| s.kind).collect::<Vec<StepKind>>();
    assert_eq!(a.steps.len(), b.steps.len(), "same number of steps");
    assert_eq!(kinds(&a), kinds(&b), "same step kinds");
    let arms = |p: &Plan| p.steps.iter().map(|s| s.arm.clone()).collect::<Vec<_>>();
    assert_eq!(arms(&a), arms(&b), "the same arms take the same steps");
    let grasps = |p: &Plan| p.steps.iter().map(|s| s.grasp.clone()).collect::<Vec<_>>();
    assert_eq!(
        grasps(&a),
        grasps(&b),
        "the same grasps (named by the grasp set)"
    );
    assert!(b.robot_joints.iter().all(|j| j.starts_with(PREFIX)));
    std::fs::remove_dir_all(&dir).ok();
}
