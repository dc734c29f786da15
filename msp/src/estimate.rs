//! `msp estimate`: the chair estimator over an observations file (see docs/ESTIMATOR.md).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use estimator::detection::ObservationsJson;
use estimator::offline;
use estimator::{ChairGeometry, Estimator, EstimatorConfig, TagSpec};
use model::scene::Scene;
use model::RobotModel;
use nalgebra::Isometry3;

/// Arguments of `msp estimate`.
#[derive(clap::Args, Debug)]
pub struct EstimateArgs {
    /// Observations file (JSON, format in docs/ESTIMATOR.md).
    #[arg(long)]
    pub observations: PathBuf,
    /// Print the full report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Scene file: tag placements, camera, chair URDF.
    #[arg(long, default_value = "assets/scene.toml")]
    pub scene: PathBuf,
    /// Override of the chair URDF named by the scene.
    #[arg(long)]
    pub chair: Option<PathBuf>,
}

/// The estimator for a scene, and the camera pose in the robot frame computed from the scene
/// (through the robot's rest posture when the camera is mounted on a robot link).
pub(crate) fn load_scene_estimator(
    scene_path: &Path,
    chair: Option<&Path>,
) -> anyhow::Result<(Estimator, Isometry3<f64>, Vec<TagSpec>)> {
    let scene = Scene::from_file(scene_path)
        .with_context(|| format!("reading scene {}", scene_path.display()))?;
    let tags: Vec<TagSpec> = scene.tags.clone();
    let urdf = chair.map_or_else(|| scene.chair.urdf.clone(), Path::to_path_buf);
    let geom = ChairGeometry::from_urdf_file(&urdf, &tags)
        .with_context(|| format!("chair geometry from {}", urdf.display()))?;
    let camera = match &scene.camera.link {
        None => scene.camera.pose,
        Some(_) => {
            let robot = RobotModel::from_urdf_file(&scene.robot.urdf)
                .with_context(|| format!("robot URDF {}", scene.robot.urdf.display()))?;
            scene
                .camera_pose_at_rest(&robot)
                .context("camera pose at the robot's rest posture")?
        }
    };
    Ok((
        Estimator::new(geom, EstimatorConfig::default()),
        camera,
        tags,
    ))
}

/// Runs `msp estimate`.
pub fn run_estimate(args: &EstimateArgs) -> anyhow::Result<ExitCode> {
    let (est, camera, _) = load_scene_estimator(&args.scene, args.chair.as_deref())?;
    let text = std::fs::read_to_string(&args.observations)
        .with_context(|| format!("reading {}", args.observations.display()))?;
    let obs: ObservationsJson = serde_json::from_str(&text)
        .with_context(|| format!("parsing {}", args.observations.display()))?;
    let report = offline::process(&est, &obs, Some(camera))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        for f in &report.frames {
            let used: Vec<String> = f
                .tags
                .iter()
                .filter(|t| t.used)
                .map(|t| t.id.to_string())
                .collect();
            let rejected: Vec<String> = f
                .tags
                .iter()
                .filter(|t| !t.used)
                .map(|t| match &t.rejected {
                    Some(r) => format!("{} ({})", t.id, rejection_name(r)),
                    None => t.id.to_string(),
                })
                .collect();
            match (&f.error, f.angle_deg, &f.base_pose) {
                (Some(e), _, _) => println!("t={:.3}s  no estimate: {e}", f.time),
                (None, Some(a), Some(b)) => {
                    let ps = f.base_position_std_mm.unwrap_or([f64::NAN; 3]);
                    let rs = f.base_rotation_std_deg.unwrap_or([f64::NAN; 3]);
                    println!(
                        "t={:.3}s  angle {:.2} deg (+-{:.2}; closed form {:.2}), residual {:.2} deg, quality {:.2}, base xyz [{:.4}, {:.4}, {:.4}] m (+-[{:.1}, {:.1}, {:.1}] mm) q_xyzw [{:.4}, {:.4}, {:.4}, {:.4}] (+-[{:.2}, {:.2}, {:.2}] deg)",
                        f.time,
                        a,
                        f.angle_std_deg.unwrap_or(f64::NAN),
                        f.angle_initial_deg.unwrap_or(f64::NAN),
                        f.residual_deg.unwrap_or(f64::NAN),
                        f.quality.unwrap_or(0.0),
                        b.translation[0], b.translation[1], b.translation[2],
                        ps[0], ps[1], ps[2],
                        b.rotation_xyzw[0], b.rotation_xyzw[1], b.rotation_xyzw[2], b.rotation_xyzw[3],
                        rs[0], rs[1], rs[2],
                    );
                    if !f.flags.is_empty() {
                        println!("          flags: {}", f.flags.join(", "));
                    }
                }
                _ => {}
            }
            println!(
                "          used [{}]  rejected [{}]  filtered {:.2} deg, {:.2} deg/s, confidence {:.2}{}{}",
                used.join(", "),
                rejected.join(", "),
                f.filtered.angle_deg,
                f.filtered.rate_deg_s,
                f.filtered.confidence,
                if f.filtered.stale { ", STALE" } else { "" },
                f.truth_error
                    .map(|e| format!(
                        ", error vs truth {:.2} deg ({:.1} sigma), base {:.1} mm, yaw {:.2} deg",
                        e.angle_deg, e.angle_sigma, e.base_mm, e.yaw_deg
                    ))
                    .unwrap_or_default(),
            );
        }
        let c = report.counters;
        println!(
            "{} of {} frames estimated; filter: {} accepted, {} rejected (residual), {} rejected (jump), {} reacquisitions",
            report.frames_ok,
            report.frames.len(),
            c.accepted,
            c.rejected_residual,
            c.rejected_jump,
            c.reacquisitions
        );
    }
    if let Some(t) = &report.truth_summary {
        if !args.json {
            println!(
                "against the truth ({} of {} frames estimated): angle rms {:.3} deg, max {:.3} deg ({:.2} sigma); base rms {:.2} mm, max {:.2} mm; yaw rms {:.3} deg",
                t.estimated, t.frames, t.rms_deg, t.max_deg, t.max_sigma, t.base_rms_mm, t.base_max_mm, t.yaw_rms_deg
            );
        }
    }
    // The rule (docs/ESTIMATOR.md): 0 when every frame gave an estimate, 1 when some frame
    // gave none (the report still covers every frame; stderr names them), 2 for bad input.
    let failed: Vec<String> = report
        .frames
        .iter()
        .enumerate()
        .filter_map(|(i, f)| {
            f.error
                .as_ref()
                .map(|e| format!("frame {i} (t = {:.3} s): {e}", f.time))
        })
        .collect();
    if failed.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        Ok(crate::output::no_answer(&format!(
            "{} of {} frames gave no estimate:\n  {}",
            failed.len(),
            report.frames.len(),
            failed.join("\n  ")
        )))
    }
}

fn rejection_name(r: &estimator::TagRejection) -> &'static str {
    use estimator::TagRejection::*;
    match r {
        UnknownId => "unknown id",
        Duplicate => "duplicate",
        NonFinite => "NaN",
        NonUnitQuaternion { .. } => "non-unit quaternion",
        TooFar { .. } => "too far",
        BadUncertainty => "bad uncertainty",
        Outlier { .. } => "outlier",
    }
}
