//! `msp bench estimate`: time per single-frame estimate and accuracy over random chair states.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use estimator::offline::Workload;
use estimator::synthetic::{self, Noise, SyntheticChair};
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

/// Accuracy and time of one workload.
#[derive(Serialize)]
struct Part {
    us_per_estimate: f64,
    cpu_us_per_estimate: f64,
    rms_deg: f64,
    max_deg: f64,
    base_rms_mm: f64,
    base_max_mm: f64,
    yaw_rms_deg: f64,
    reported_std_deg: f64,
    max_sigma: f64,
    failures: usize,
}

impl Part {
    fn measure(est: &Estimator, w: &Workload) -> Self {
        let a = w.accuracy(est);
        let (us_per_estimate, cpu_us_per_estimate) = time_per_estimate(est, w);
        Part {
            us_per_estimate,
            cpu_us_per_estimate,
            rms_deg: a.rms_deg,
            max_deg: a.max_deg,
            base_rms_mm: a.base_rms_mm,
            base_max_mm: a.base_max_mm,
            yaw_rms_deg: a.yaw_rms_deg,
            reported_std_deg: a.reported_std_deg,
            max_sigma: a.max_sigma,
            failures: a.failures,
        }
    }
}

/// One noise level: clean and with one outlier per link.
#[derive(Serialize)]
struct Level {
    rot_noise_deg: f64,
    trans_noise_mm: f64,
    #[serde(flatten)]
    clean: Part,
    outliers: Part,
}

#[derive(Serialize)]
struct BenchReport {
    tags: usize,
    samples: usize,
    seed: u64,
    chair: String,
    /// The reference level (0.5 deg / 2 mm, the estimator's default uncertainty).
    rot_noise_deg: f64,
    trans_noise_m: f64,
    #[serde(flatten)]
    reference: Part,
    outliers: Part,
    /// Every level of `Noise::levels()`, each detection stating its noise.
    levels: Vec<Level>,
}

/// CPU time of the calling thread (s): unlike the wall clock, not inflated when other
/// processes share the cores.
fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec and CLOCK_THREAD_CPUTIME_ID exists on Linux;
    // on failure `ts` stays zero and the figure reads 0.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// (wall-clock, thread CPU) microseconds per estimate over at least 0.3 s of repeats.
fn time_per_estimate(est: &Estimator, w: &Workload) -> (f64, f64) {
    let mut n = 0usize;
    let start = Instant::now();
    let cpu0 = thread_cpu_seconds();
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
    let cpu = thread_cpu_seconds() - cpu0;
    (
        start.elapsed().as_secs_f64() * 1e6 / n as f64,
        cpu * 1e6 / n as f64,
    )
}

/// Runs `msp bench estimate`.
pub fn run_bench_estimate(args: &BenchEstimateArgs) -> anyhow::Result<ExitCode> {
    let (est, generator, camera, chair): (Estimator, SyntheticChair, Isometry3<f64>, String) =
        if args.reference_chair {
            (
                Estimator::new(synthetic::reference_chair(), EstimatorConfig::default()),
                SyntheticChair::reference(),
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
            let (e, c, tags) = crate::estimate::load_scene_estimator(&args.scene, None)?;
            let g = SyntheticChair::for_geometry(e.geometry(), &tags)?;
            (e, g, c, args.scene.display().to_string())
        };
    let keep = args
        .max_tags
        .unwrap_or(usize::MAX)
        .min(generator.tag_count());
    let kept: Vec<u32> = generator.tag_ids().take(keep).collect();
    let workload = |noise: &Noise, outliers: bool, seed: u64| {
        let mut w = Workload::generate(&generator, camera, args.samples, noise, outliers, seed);
        w.retain(|id| kept.contains(&id));
        w
    };
    let noise = Noise::reference();
    let reference = Part::measure(&est, &workload(&noise, false, args.seed));
    let outliers = Part::measure(&est, &workload(&noise, true, args.seed + 1));
    let levels = Noise::levels()
        .iter()
        .enumerate()
        .map(|(k, n)| {
            let seed = args.seed + 10 + 2 * k as u64;
            Level {
                rot_noise_deg: n.rot_sigma.to_degrees(),
                trans_noise_mm: n.trans_sigma * 1e3,
                clean: Part::measure(&est, &workload(n, false, seed)),
                outliers: Part::measure(&est, &workload(n, true, seed + 1)),
            }
        })
        .collect();
    let report = BenchReport {
        tags: keep,
        samples: args.samples,
        seed: args.seed,
        chair,
        rot_noise_deg: noise.rot_sigma.to_degrees(),
        trans_noise_m: noise.trans_sigma,
        reference,
        outliers,
        levels,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let line = |what: &str, p: &Part| {
            println!(
                "{what}: {:.2} us/estimate ({:.2} us CPU), angle rms {:.3} deg (reported {:.3}), max {:.3} deg ({:.2} sigma), base rms {:.2} mm, max {:.2} mm, yaw rms {:.3} deg, {} failures",
                p.us_per_estimate, p.cpu_us_per_estimate, p.rms_deg, p.reported_std_deg, p.max_deg, p.max_sigma, p.base_rms_mm, p.base_max_mm, p.yaw_rms_deg, p.failures
            )
        };
        println!(
            "estimate ({} tags, {} samples, chair {})",
            report.tags, report.samples, report.chair
        );
        line("reference noise", &report.reference);
        line("with one outlier per link", &report.outliers);
        for l in &report.levels {
            line(
                &format!("{:.1} deg / {:.0} mm", l.rot_noise_deg, l.trans_noise_mm),
                &l.clean,
            );
            line("  with one outlier per link", &l.outliers);
        }
    }
    Ok(ExitCode::SUCCESS)
}
