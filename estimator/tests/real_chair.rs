//! The estimator on the project's chair URDF (assets/folding_chair.urdf), and the offline
//! observations-file path.

use std::path::PathBuf;

use estimator::detection::ObservationsJson;
use estimator::offline::{self, SyntheticFile, Workload};
use estimator::synthetic::{ChairState, Noise, SyntheticChair};
use estimator::{ChairGeometry, Estimator, EstimatorConfig, TagSpec};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

fn assets() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets")
}

fn iso(x: f64, y: f64, z: f64, r: f64, p: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, yaw),
    )
}

/// Tags on the real chair's links (independent of the scene file).
fn tags() -> Vec<TagSpec> {
    let h = std::f64::consts::FRAC_PI_2;
    let t = |id, link: &str, pose| TagSpec {
        id,
        link: link.into(),
        pose,
        size: 0.05,
    };
    vec![
        t(0, "chair_back", iso(0.007, 0.1, 0.78, 0.0, h, 0.0)),
        t(1, "chair_back", iso(0.007, -0.1, 0.78, 0.0, h, 0.0)),
        t(2, "chair_back", iso(0.007, 0.0, 0.66, 0.0, h, 0.0)),
        t(10, "chair_seat", iso(0.3, 0.1, 0.001, 0.0, 0.0, 0.0)),
        t(11, "chair_seat", iso(0.3, -0.1, 0.001, 0.0, 0.0, 0.0)),
        t(12, "chair_seat", iso(0.12, 0.0, 0.001, 0.0, 0.0, 0.0)),
        t(20, "chair_legs", iso(0.2, 0.25, -0.16, -h, 0.0, 0.0)),
        t(21, "chair_legs", iso(0.2, -0.25, -0.16, h, 0.0, 0.0)),
    ]
}

fn geometry() -> ChairGeometry {
    ChairGeometry::from_urdf_file(assets().join("folding_chair.urdf"), &tags()).unwrap()
}

fn camera() -> Isometry3<f64> {
    iso(0.05, 0.0, 1.3, -2.2, 0.0, -std::f64::consts::FRAC_PI_2)
}

#[test]
fn loads_the_chair_urdf() {
    let g = geometry();
    assert_eq!(g.base_link(), "chair_back");
    assert_eq!(g.joint().name, "seat_joint");
    assert_eq!(g.joint().child_link, "chair_seat");
    assert_eq!((g.joint().lower, g.joint().upper), (0.0, 1.5));
    let legs = g.links().iter().find(|l| l.name == "chair_legs").unwrap();
    assert!((legs.multiplier - 0.6).abs() < 1e-12);
    // back-seat (rate 1), back-legs (0.6) and seat-legs (1.6: the axes are opposite).
    let mut rates: Vec<f64> = g.pairs().iter().map(|p| p.rate).collect();
    rates.sort_by(f64::total_cmp);
    assert_eq!(rates.len(), 3);
    for (r, want) in rates.iter().zip([0.6, 1.0, 1.6]) {
        assert!((r - want).abs() < 1e-9, "{rates:?}");
    }
}

#[test]
fn accuracy_on_the_real_chair() {
    let g = geometry();
    let chair = SyntheticChair::for_geometry(&g, &tags()).unwrap();
    let est = Estimator::new(g.clone(), EstimatorConfig::default());
    for outliers in [false, true] {
        let w = Workload::generate(&chair, camera(), 1000, &Noise::reference(), outliers, 9);
        let a = w.accuracy(&est);
        eprintln!("real chair, outliers {outliers}: {a:?}");
        assert_eq!(a.failures, 0);
        assert!(a.rms_deg <= 0.5 && a.max_deg <= 2.0, "{a:?}");
    }
}

#[test]
fn observations_file_round_trip() {
    let g = geometry();
    let est = Estimator::new(g.clone(), EstimatorConfig::default());
    let spec = SyntheticFile {
        state: ChairState {
            base_pose: iso(0.9, 0.1, 0.0, 0.0, 0.0, 3.0),
            angle: 0.6,
        },
        camera_pose: camera(),
        noise: Noise::reference(),
        n_frames: 10,
        rate_hz: 30.0,
        outlier_frame: Some(4),
        seed: 1,
    };
    let chair = SyntheticChair::for_geometry(&g, &tags()).unwrap();
    let obs = offline::synthetic_observations(&chair, &spec);
    let text = serde_json::to_string_pretty(&obs).unwrap();
    let back: ObservationsJson = serde_json::from_str(&text).unwrap();
    let rep = offline::process(&est, &back, None).unwrap();
    assert_eq!(rep.frames_ok, 10);
    assert!(rep.frames[4].tags.iter().filter(|t| !t.used).count() == 3);
    let last = rep.frames.last().unwrap();
    assert!((last.filtered.angle_deg - 0.6_f64.to_degrees()).abs() < 0.5);
    assert!(!last.filtered.stale);
    serde_json::to_string(&rep).unwrap();
}

#[test]
fn scene_tags_meet_the_accuracy_bounds() {
    let scene = model::scene::Scene::from_file(assets().join("scene.toml")).unwrap();
    let tags: Vec<TagSpec> = scene.tags.clone();
    let g = ChairGeometry::from_urdf_file(&scene.chair.urdf, &tags).unwrap();
    let chair = SyntheticChair::for_geometry(&g, &tags).unwrap();
    let est = Estimator::new(g.clone(), EstimatorConfig::default());
    for outliers in [false, true] {
        let w = Workload::generate(&chair, camera(), 1000, &Noise::reference(), outliers, 21);
        let a = w.accuracy(&est);
        assert_eq!(a.failures, 0);
        assert!(a.rms_deg <= 0.5 && a.max_deg <= 2.0, "{a:?}");
    }
}
