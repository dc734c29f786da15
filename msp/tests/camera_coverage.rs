//! The scene's tags let the estimator measure the chair angle over the chair's whole range,
//! through the simulated camera: the simulator's visibility rules (in front of the camera,
//! facing it within the view angle, inside the image, not hidden by the robot's links or the
//! chair's own) and the
//! estimator's own geometry meet here. A band of angles where no tag on a link the chair joint moves is seen would leave the
//! estimate stale there: a chair step stopped in it could not be resumed, since no chair step
//! starts on a stale estimate.

use std::path::PathBuf;

use estimator::frame::MAX_DETECTIONS;
use estimator::ipc::detections_from_wire;
use estimator::Detection;
use model::scene::Scene;
use nalgebra::Isometry3;
use sim::{CameraConfig, Sim, SimConfig, SimSetup};

fn scene() -> Scene {
    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets");
    Scene::from_file(assets.join("scene.toml")).expect("the project's scene loads")
}

/// Every camera frame over 0.2 s at `angle`: the angle each gives (or why none) and the ids
/// seen.
fn frames_at(
    scene: &Scene,
    camera: CameraConfig,
    seed: u64,
    angle: f64,
) -> Vec<(Result<f64, String>, Vec<u32>)> {
    let (est, camera_pose) = estimator::node::from_scene(scene).expect("estimator for the scene");
    let setup = SimSetup::from_scene(scene).expect("simulator for the scene");
    let config = SimConfig {
        camera,
        seed,
        ..SimConfig::default()
    };
    let mut sim = Sim::new(setup, config, &[], angle).expect("a chair angle in range");
    let mut out = Vec::new();
    let mut dets = [Detection::from_pose(0, &Isometry3::identity()); MAX_DETECTIONS];
    for _ in 0..200 {
        sim.step(0.001);
        if let Some(frame) = sim.camera_frame() {
            let n = detections_from_wire(&frame, &mut dets);
            let ids = dets[..n].iter().map(|d| d.tag_id).collect();
            let angle = est
                .estimate(&camera_pose, &dets[..n])
                .map(|m| m.angle)
                .map_err(|e| e.to_string());
            out.push((angle, ids));
        }
    }
    out
}

/// The simulator's camera without noise or dropouts (occlusion on).
fn noise_free() -> CameraConfig {
    CameraConfig {
        rot_sigma: 0.0,
        trans_sigma: 0.0,
        dropout: 0.0,
        ..CameraConfig::default()
    }
}

fn range(scene: &Scene) -> Vec<f64> {
    let lim = SimSetup::from_scene(scene)
        .expect("simulator")
        .chair_limits();
    let n = ((lim.upper - lim.lower).to_degrees().ceil()) as usize;
    (0..=n)
        .map(|i| lim.lower + (lim.upper - lim.lower) * i as f64 / n as f64)
        .collect()
}

#[test]
fn every_chair_angle_is_measured_from_a_noise_free_frame() {
    let scene = scene();
    let exact = noise_free();
    let mut blind = Vec::new();
    for angle in range(&scene) {
        for (measured, ids) in frames_at(&scene, exact, 1, angle) {
            match measured {
                Ok(a) => assert!(
                    (a - angle).abs() < 1e-6,
                    "at {:.1} deg the estimate is {:.4} deg (tags {ids:?})",
                    angle.to_degrees(),
                    a.to_degrees()
                ),
                Err(e) => {
                    let line = format!("{:.1} deg, tags {ids:?}: {e}", angle.to_degrees());
                    if blind.last() != Some(&line) {
                        blind.push(line);
                    }
                }
            }
        }
    }
    assert!(
        blind.is_empty(),
        "frames with no angle:\n{}",
        blind.join("\n")
    );
}

#[test]
fn every_chair_angle_is_measured_through_the_cameras_noise_and_dropouts() {
    let scene = scene();
    let mut frames = 0;
    let mut failed = 0;
    for (i, angle) in range(&scene).into_iter().enumerate() {
        let mut best = f64::INFINITY;
        for (measured, _) in frames_at(&scene, CameraConfig::default(), 100 + i as u64, angle) {
            frames += 1;
            match measured {
                Ok(a) => best = best.min((a - angle).abs()),
                Err(_) => failed += 1,
            }
        }
        assert!(
            best < 1f64.to_radians(),
            "at {:.1} deg no frame of 0.2 s measured the angle within 1 deg (best {:.2} deg)",
            angle.to_degrees(),
            best.to_degrees()
        );
    }
    // a frame fails only when dropouts take every moving-link tag it would show
    assert!(
        failed * 20 <= frames,
        "{failed} of {frames} noisy frames gave no angle"
    );
}

/// Every row of the fold plan, the arms where the plan puts them: the tags the robot's links
/// and the chair's own hide from the camera (the simulator's occlusion) leave the angle measured in every
/// noise-free frame, and the test says how many tags each step had hidden.
#[test]
fn every_row_of_the_fold_is_measured_with_the_arms_in_the_cameras_view() {
    use planner::chair::{ChairConfig, ChairDomain, ChairSetup, SetupPaths};
    use planner::{SearchConfig, SearchKind};
    let scene = scene();
    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets");
    let chair = ChairSetup::load(&SetupPaths {
        scene: assets.join("scene.toml"),
        ..SetupPaths::default()
    })
    .expect("the project's assets load");
    let lim = SimSetup::from_scene(&scene)
        .expect("simulator")
        .chair_limits();
    let mut domain = ChairDomain::new(chair.clone(), ChairConfig::default(), lim.upper)
        .expect("the fold's domain");
    let start = domain.start_at_rest(lim.lower);
    let out = planner::plan(
        &mut domain,
        start,
        &SearchConfig {
            kind: SearchKind::AStar,
            ..SearchConfig::default()
        },
    );
    let plan = out.result.expect("the planner finds the fold");
    let (est, camera_pose) = estimator::node::from_scene(&scene).expect("estimator");
    let setup = SimSetup::from_scene(&scene).expect("simulator");
    let columns: Vec<usize> = plan
        .robot_joints
        .iter()
        .map(|n| {
            setup
                .robot()
                .variable_index(n)
                .expect("a planned joint of the robot")
        })
        .collect();
    let exact = noise_free();
    let mut dets = [Detection::from_pose(0, &Isometry3::identity()); MAX_DETECTIONS];
    let mut blind = Vec::new();
    let mut hidden_somewhere = 0;
    for (k, step) in plan.steps.iter().enumerate() {
        let mut hidden = 0;
        for (r, row) in step.path.iter().enumerate() {
            let angle = row[columns.len()];
            let config = SimConfig {
                camera: exact,
                ..SimConfig::default()
            };
            let mut sim = Sim::new(setup.clone(), config, &[], angle).expect("an angle in range");
            let mut q = sim.joints().to_vec();
            for (c, &v) in columns.iter().enumerate() {
                q[v] = row[c];
            }
            sim.set_joints(&q).expect("the plan's joints are in range");
            let frame = sim.camera_frame().expect("a frame at time 0");
            hidden += sim.tags_occluded();
            // the same view with nothing hidden: what the arms hide is exactly what is missing
            let see_through = SimConfig {
                camera: CameraConfig {
                    occlusion: false,
                    ..exact
                },
                ..SimConfig::default()
            };
            let mut bare = Sim::new(setup.clone(), see_through, &[], angle).expect("in range");
            bare.set_joints(&q).expect("in range");
            let all = bare.camera_frame().expect("a frame at time 0");
            let ids = |f: &ipc_types::TagDetections| -> Vec<u32> {
                f.detections().iter().map(|d| d.tag_id).collect()
            };
            let (seen, unhidden) = (ids(&frame), ids(&all));
            assert!(
                seen.iter().all(|t| unhidden.contains(t)),
                "{seen:?} {unhidden:?}"
            );
            assert_eq!(
                (unhidden.len() - seen.len()) as u64,
                sim.tags_occluded(),
                "step {k} row {r}"
            );
            let n = detections_from_wire(&frame, &mut dets);
            if let Err(e) = est.estimate(&camera_pose, &dets[..n]) {
                blind.push(format!(
                    "step {k} row {r} ({:.1} deg): {e}",
                    angle.to_degrees()
                ));
            }
        }
        eprintln!(
            "step {k} ({:?}): {hidden} tags hidden over {} rows",
            step.kind,
            step.path.len()
        );
        hidden_somewhere += hidden;
    }
    assert!(
        blind.is_empty(),
        "rows with no angle:\n{}",
        blind.join("\n")
    );
    // the occlusion is live: the arms reaching for the chair hide some tags
    assert!(hidden_somewhere > 0, "no tag was ever hidden by the arms");
}

/// The first noise-free frame at `angle` with the arms at rest: the ids seen and the tags the
/// chair's own links hid.
fn first_frame(scene: &Scene, camera: CameraConfig, angle: f64) -> (Vec<u32>, u64) {
    let setup = SimSetup::from_scene(scene).expect("simulator for the scene");
    let config = SimConfig {
        camera,
        ..SimConfig::default()
    };
    let mut sim = Sim::new(setup, config, &[], angle).expect("a chair angle in range");
    loop {
        sim.step(0.001);
        if let Some(frame) = sim.camera_frame() {
            let mut ids: Vec<u32> = frame.detections().iter().map(|d| d.tag_id).collect();
            ids.sort_unstable();
            return (ids, sim.tags_occluded_by_chair());
        }
    }
}

/// The chair's own links hide the tags behind them: as the seat folds up in front of the back,
/// it hides the back's tags 1 and 2 (from about 63 degrees) and then 0, and hides nothing
/// while the chair is open. What is hidden is exactly what the view without occlusion adds.
#[test]
fn the_folding_seat_hides_the_backs_tags_behind_it() {
    let scene = scene();
    let exact = noise_free();
    let open = CameraConfig {
        occlusion: false,
        ..exact
    };
    let hidden_at = |deg: f64| {
        let (seen, by_chair) = first_frame(&scene, exact, deg.to_radians());
        let (all, none) = first_frame(&scene, open, deg.to_radians());
        assert_eq!(none, 0, "without occlusion nothing is hidden");
        assert!(
            seen.iter().all(|i| all.contains(i)),
            "{seen:?} within {all:?}"
        );
        let hidden: Vec<u32> = all.into_iter().filter(|i| !seen.contains(i)).collect();
        assert_eq!(
            hidden.len() as u64,
            by_chair,
            "at {deg} deg every hidden tag ({hidden:?}) is hidden by the chair"
        );
        hidden
    };
    assert_eq!(hidden_at(30.0), Vec::<u32>::new());
    assert_eq!(hidden_at(70.0), vec![1, 2]);
    assert!(hidden_at(85.0).contains(&0));
}
