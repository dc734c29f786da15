//! Writes `assets/examples/observations_static.json`: 10 frames at 30 Hz of the scene's chair
//! at 0.6 rad (base pose from the scene), seen by the scene's camera (robot rest posture), with
//! the reference noise (0.5 deg, 2 mm per axis, seed 7) and one outlier per link in frame 4.
//!
//! Run from the workspace root: `cargo run -p estimator --example make_observations`.

use estimator::offline::{synthetic_observations, SyntheticFile};
use estimator::synthetic::{ChairState, Noise, SyntheticChair};
use estimator::TagSpec;
use model::scene::Scene;
use model::RobotModel;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scene = Scene::from_file("assets/scene.toml")?;
    let tags: Vec<TagSpec> = scene.tags.clone();
    let chair = SyntheticChair::new(&RobotModel::from_urdf_file(&scene.chair.urdf)?, &tags)?;
    let robot = RobotModel::from_urdf_file(&scene.robot.urdf)?;
    let camera = scene.camera_pose_at_rest(&robot)?;
    let spec = SyntheticFile {
        state: ChairState {
            base_pose: scene.chair.pose,
            angle: 0.6,
        },
        camera_pose: camera,
        noise: Noise::reference(),
        n_frames: 10,
        rate_hz: 30.0,
        outlier_frame: Some(4),
        seed: 7,
    };
    let mut obs = synthetic_observations(&chair, &spec);
    obs.description = Some(
        "Synthetic: scene chair at 0.6 rad, scene base pose, scene camera (rest posture); noise 0.5 deg / 2 mm per axis, seed 7; frame 4 has one outlier per link (30 deg, 5 cm). Made by `cargo run -p estimator --example make_observations`.".into(),
    );
    std::fs::create_dir_all("assets/examples")?;
    std::fs::write(
        "assets/examples/observations_static.json",
        serde_json::to_string_pretty(&obs)? + "\n",
    )?;
    println!("wrote assets/examples/observations_static.json");
    Ok(())
}
