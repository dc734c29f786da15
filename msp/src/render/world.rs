//! The chair task's world as a [`Scene`]: the PR2 and the chair from their URDF collision
//! geometry, posed by `model`'s forward kinematics at the setup's poses, and small grippers at
//! grasp poses.

use anyhow::Context;
use model::Geometry;
use nalgebra::{Isometry3, Translation3, Vector3};
use planner::chair::ChairSetup;

use super::canvas::Rgb;
use super::scene::Scene;

/// Colour of a PR2 link, by its name: light shells on the upper arms, dark grippers and
/// wrists, mid grey elsewhere.
fn robot_color(link: &str, _g: &Geometry) -> Rgb {
    if link.contains("gripper") || link.contains("wrist") {
        Rgb(72, 74, 82)
    } else if link.contains("shoulder") || link.contains("upper_arm") {
        Rgb(214, 214, 220)
    } else if link.contains("forearm") || link.contains("elbow") {
        Rgb(168, 172, 182)
    } else if link.contains("torso") || link.contains("head") {
        Rgb(186, 186, 194)
    } else {
        Rgb(118, 122, 134)
    }
}

/// Colour of a chair shape: boxes are the wooden seat and back boards, round shapes the steel
/// tubes.
fn chair_color(_link: &str, g: &Geometry) -> Rgb {
    match g {
        Geometry::Box { .. } => Rgb(198, 164, 116),
        _ => Rgb(104, 120, 150),
    }
}

/// The robot's full joint vector for named values; every joint not named is as in the
/// setup's base configuration (torso at its planning height, everything else 0).
pub fn robot_configuration(
    setup: &ChairSetup,
    names: &[String],
    values: &[f64],
) -> anyhow::Result<Vec<f64>> {
    let mut q = setup.base_configuration();
    for (name, v) in names.iter().zip(values) {
        let i = setup
            .robot
            .variable_index(name)
            .with_context(|| format!("the robot has no joint `{name}`"))?;
        q[i] = *v;
    }
    Ok(q)
}

/// The pose of the chair's root in the world.
fn chair_root(setup: &ChairSetup) -> Isometry3<f64> {
    setup.robot_base * setup.chair_pose
}

/// The robot at `robot_q` (full joint vector) and the chair at `chair_q`.
pub fn world_scene(setup: &ChairSetup, robot_q: &[f64], chair_q: &[f64]) -> Scene {
    let mut scene = Scene::new();
    scene.add_model(&setup.robot, robot_q, &setup.robot_base, robot_color);
    scene.add_model(&setup.chair, chair_q, &chair_root(setup), chair_color);
    scene
}

/// The world pose of grasp `g`'s tool frame with the chair at `chair_q`.
pub fn grasp_pose(setup: &ChairSetup, g: usize, chair_q: &[f64]) -> anyhow::Result<Isometry3<f64>> {
    let grasp = setup
        .grasps
        .get(g)
        .with_context(|| format!("no grasp #{g}"))?;
    let link = setup.chair.link_id(&grasp.link)?;
    Ok(chair_root(setup) * setup.chair.link_pose(chair_q, link)? * grasp.pose)
}

/// A small gripper at a tool-frame pose (tool x is the approach direction, the fingers close
/// along tool y): a palm behind the tool point, two fingers reaching to it, and a stub of the
/// wrist behind the palm to show where the hand comes from.
pub fn add_gripper(scene: &mut Scene, tool: &Isometry3<f64>, color: Rgb) {
    let part = |x: f64, y: f64, size: [f64; 3]| {
        (
            tool * Translation3::new(x, y, 0.0),
            Geometry::Box {
                size: Vector3::from(size),
            },
        )
    };
    for (pose, g) in [
        part(-0.048, 0.0, [0.026, 0.056, 0.022]),
        part(-0.014, 0.024, [0.044, 0.008, 0.014]),
        part(-0.014, -0.024, [0.044, 0.008, 0.014]),
        part(-0.085, 0.0, [0.048, 0.014, 0.014]),
    ] {
        scene.add_geometry(&g, &pose, color);
    }
}
