//! `msp bench estimate`: time per single-frame estimate and accuracy over random chair states.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use estimator::offline::Workload;
use estimator::synthetic::{self, Noise};
use estimator::{Estimator, EstimatorConfig};
use nalgebra::Isometry3;
use serde::Serialize;

/// Arguments of `msp bench estimate`.
#[derive(clap::Args, Debug)]
pub struct BenchEstimateArgs {
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Number of random chair states.
    #[arg(long, default_value_t = 1000, value_parser = crate::output::positive_count)]
    pub samples: usize,
    /// Random seed.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,
    /// Scene file (tags, camera, chair URDF).
    #[arg(long, default_value = "assets/scene.toml")]
    pub scene: PathBuf,
    /// Use the estimator crate's built-in 8-tag reference chair instead of the scene.
    #[arg(long)]
    pub reference_chair: bool,
    /// Keep only the first N tags of the chair (in scene order) in every frame.
    #[arg(long)]
    pub max_tags: Option<usize>,
}

#[derive(Serialize)]
struct Part {
    us_per_estimate: f64,
    rms_deg: f64,
    max_deg: f64,
    failures: usize,
}

#[derive(Serialize)]
struct BenchReport {
    us_per_estimate: f64,
    rms_deg: f64,
    max_deg: f64,
    tags: usize,
    samples: usize,
    seed: u64,
    rot_noise_deg: f64,
    trans_noise_m: f64,
    chair: String,
    failures: usize,
    outliers: Part,
}

fn time_per_estimate(est: &Estimator, w: &Workload) -> f64 {
    let mut n = 0usize;
    let start = Instant::now();
    loop {
        for (_, dets) in &w.cases {
            let r = est.estimate(&w.camera_pose, std::hint::black_box(dets));
            std::hint::black_box(&r);
            n += 1;
        }
        if start.elapsed().as_secs_f64() > 0.3 {
            break;
        }
    }
    start.elapsed().as_secs_f64() * 1e6 / n as f64
}

/// Runs `msp bench estimate`.
pub fn run_bench_estimate(args: &BenchEstimateArgs) -> anyhow::Result<ExitCode> {
    let (est, camera, chair): (Estimator, Isometry3<f64>, String) = if args.reference_chair {
        (
            Estimator::new(synthetic::reference_chair(), EstimatorConfig::default()),
            Isometry3::from_parts(
                nalgebra::Translation3::new(0.05, 0.0, 1.3),
                nalgebra::UnitQuaternion::from_euler_angles(
                    -2.2,
                    0.0,
                    -std::f64::consts::FRAC_PI_2,
                ),
            ),
            "reference".into(),
        )
    } else {
        let (e, c) = crate::estimate::load_scene_estimator(&args.scene, None)?;
        (e, c, args.scene.display().to_string())
    };
    let noise = Noise::reference();
    let geom = est.geometry();
    let keep = args.max_tags.unwrap_or(usize::MAX).min(geom.tags().len());
    let trim = |mut w: Workload| {
        for (_, d) in &mut w.cases {
            d.truncate(keep);
        }
        w
    };
    let clean = trim(Workload::generate(
        geom,
        camera,
        args.samples,
        &noise,
        false,
        args.seed,
    ));
    let dirty = trim(Workload::generate(
        geom,
        camera,
        args.samples,
        &noise,
        true,
        args.seed + 1,
    ));
    let a = clean.accuracy(&est);
    let b = dirty.accuracy(&est);
    let report = BenchReport {
        us_per_estimate: time_per_estimate(&est, &clean),
        rms_deg: a.rms_deg,
        max_deg: a.max_deg,
        tags: keep,
        samples: args.samples,
        seed: args.seed,
        rot_noise_deg: noise.rot_sigma.to_degrees(),
        trans_noise_m: noise.trans_sigma,
        chair,
        failures: a.failures,
        outliers: Part {
            us_per_estimate: time_per_estimate(&est, &dirty),
            rms_deg: b.rms_deg,
            max_deg: b.max_deg,
            failures: b.failures,
        },
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "estimate ({} tags, {} samples, chair {}): {:.2} us/estimate, angle error rms {:.3} deg, max {:.3} deg, {} failures",
            report.tags, report.samples, report.chair, report.us_per_estimate, report.rms_deg, report.max_deg, report.failures
        );
        println!(
            "with one outlier per link: {:.2} us/estimate, rms {:.3} deg, max {:.3} deg, {} failures",
            report.outliers.us_per_estimate,
            report.outliers.rms_deg,
            report.outliers.max_deg,
            report.outliers.failures
        );
    }
    Ok(ExitCode::SUCCESS)
}
