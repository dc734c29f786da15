//! Offline processing of an observations file (the `msp estimate` command's core), synthetic
//! observation files, and the accuracy workload of `msp bench estimate`.

use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::detection::{
    Detection, DetectionJson, FrameJson, ObservationsJson, PoseJson, TruthJson,
};
use crate::filter::{AngleFilter, FilterCounters, UpdateOutcome};
use crate::frame::{Estimator, JointMeasurement, TagRejection, TagStatus};
use crate::synthetic::{self, ChairState, Noise};
use crate::ChairGeometry;

/// Per-tag line of a report.
#[derive(Debug, Clone, Serialize)]
pub struct TagReport {
    /// Tag id.
    pub id: u32,
    /// Link name, if the id is known.
    pub link: Option<String>,
    /// Whether the tag was used.
    pub used: bool,
    /// Why it was rejected.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rejected: Option<TagRejection>,
    /// Orientation error against the fitted chair (deg), when known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rot_err_deg: Option<f64>,
    /// Position error against the fitted chair (m), when known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trans_err_m: Option<f64>,
}

/// Filtered state after a frame.
#[derive(Debug, Clone, Serialize)]
pub struct FilteredReport {
    /// Angle (deg).
    pub angle_deg: f64,
    /// Rate (deg/s).
    pub rate_deg_s: f64,
    /// Posterior std (deg).
    pub angle_std_deg: f64,
    /// Confidence in [0, 1].
    pub confidence: f64,
    /// Stale.
    pub stale: bool,
    /// What the filter did with this frame.
    pub update: Option<UpdateOutcome>,
}

/// Report on one frame.
#[derive(Debug, Clone, Serialize)]
pub struct FrameReport {
    /// Frame time (s).
    pub time: f64,
    /// The single-frame error, if the estimate failed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Chair angle (rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub angle_rad: Option<f64>,
    /// Chair angle (deg).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub angle_deg: Option<f64>,
    /// Its std from the tags' noise (deg).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub angle_std_deg: Option<f64>,
    /// Residual (deg).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub residual_deg: Option<f64>,
    /// Base link pose in the robot frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base_pose: Option<PoseJson>,
    /// Frame quality in [0, 1].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub quality: Option<f64>,
    /// Flag names.
    pub flags: Vec<&'static str>,
    /// Joint measurements.
    pub joints: Vec<JointReport>,
    /// Per-tag outcomes.
    pub tags: Vec<TagReport>,
    /// Filter state after this frame.
    pub filtered: FilteredReport,
    /// Angle error against the file's truth (deg), if it has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth_error_deg: Option<f64>,
}

/// A joint measurement in a report.
#[derive(Debug, Clone, Serialize)]
pub struct JointReport {
    /// Link name of the joint's child.
    pub link: String,
    /// Implied chair angle (deg).
    pub angle_deg: f64,
    /// Residual (deg).
    pub residual_deg: f64,
    /// Whether it was fused.
    pub used: bool,
}

/// Report on a whole observations file.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Per frame.
    pub frames: Vec<FrameReport>,
    /// Filter counters at the end.
    pub counters: FilterCounters,
    /// Frames whose single-frame estimate succeeded.
    pub frames_ok: usize,
}

/// Why an observations file cannot be processed at all.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ObservationsError {
    /// Unsupported format version.
    #[error("observations version {0} is not supported (expected 1)")]
    Version(u32),
    /// A frame has no camera pose and there is no default.
    #[error("frame {frame} (t = {time}): no camera pose in the frame, the file or the scene")]
    NoCameraPose {
        /// Frame index.
        frame: usize,
        /// Its time.
        time: f64,
    },
    /// A camera pose is NaN or its quaternion is not unit.
    #[error("frame {frame}: the camera pose is not finite or not a unit quaternion")]
    BadCameraPose {
        /// Frame index (or the file-level pose if `usize::MAX`).
        frame: usize,
    },
}

fn deg(r: f64) -> f64 {
    r.to_degrees()
}

/// Runs the estimator and the filter over every frame of `obs`. `default_camera` is used for
/// frames (and files) that give no camera pose.
pub fn process(
    est: &Estimator,
    obs: &ObservationsJson,
    default_camera: Option<Isometry3<f64>>,
) -> Result<Report, ObservationsError> {
    if obs.version != 1 {
        return Err(ObservationsError::Version(obs.version));
    }
    let file_cam = match &obs.camera_pose {
        Some(p) => Some(
            p.to_isometry()
                .ok_or(ObservationsError::BadCameraPose { frame: usize::MAX })?,
        ),
        None => default_camera,
    };
    let geom = est.geometry();
    let mut filter = AngleFilter::default();
    let mut frames = Vec::with_capacity(obs.frames.len());
    let mut frames_ok = 0;
    let mut dets: Vec<Detection> = Vec::new();
    for (fi, f) in obs.frames.iter().enumerate() {
        let cam = match &f.camera_pose {
            Some(p) => p
                .to_isometry()
                .ok_or(ObservationsError::BadCameraPose { frame: fi })?,
            None => file_cam.ok_or(ObservationsError::NoCameraPose {
                frame: fi,
                time: f.time,
            })?,
        };
        dets.clear();
        dets.extend(f.detections.iter().map(DetectionJson::to_detection));
        let link_name = |l: Option<usize>| l.map(|l| geom.links()[l].name.clone());
        let mut rep = FrameReport {
            time: f.time,
            error: None,
            angle_rad: None,
            angle_deg: None,
            angle_std_deg: None,
            residual_deg: None,
            base_pose: None,
            quality: None,
            flags: Vec::new(),
            joints: Vec::new(),
            tags: Vec::new(),
            filtered: FilteredReport {
                angle_deg: f64::NAN,
                rate_deg_s: f64::NAN,
                angle_std_deg: f64::NAN,
                confidence: 0.0,
                stale: true,
                update: None,
            },
            truth_error_deg: None,
        };
        match est.estimate(&cam, &dets) {
            Ok(m) => {
                frames_ok += 1;
                rep.angle_rad = Some(m.angle);
                rep.angle_deg = Some(deg(m.angle));
                rep.angle_std_deg = Some(deg(m.angle_std));
                rep.residual_deg = Some(deg(m.residual));
                rep.base_pose = Some(PoseJson::from_isometry(&m.base_pose));
                rep.quality = Some(m.quality);
                rep.flags = m.flags.names().collect();
                rep.joints = m
                    .joints()
                    .iter()
                    .map(|j: &JointMeasurement| JointReport {
                        link: geom.links()[j.link].name.clone(),
                        angle_deg: deg(j.angle),
                        residual_deg: deg(j.residual),
                        used: j.used,
                    })
                    .collect();
                rep.tags = m
                    .tags()
                    .iter()
                    .map(|t| {
                        let (used, rejected, errs) = match t.status {
                            TagStatus::Used { rot_err, trans_err } => {
                                (true, None, Some((rot_err, trans_err)))
                            }
                            TagStatus::Rejected(
                                r @ TagRejection::Outlier { rot_err, trans_err },
                            ) => (false, Some(r), Some((rot_err, trans_err))),
                            TagStatus::Rejected(r) => (false, Some(r), None),
                        };
                        TagReport {
                            id: t.tag_id,
                            link: link_name(t.link),
                            used,
                            rejected,
                            rot_err_deg: errs.map(|e| deg(e.0)),
                            trans_err_m: errs.map(|e| e.1),
                        }
                    })
                    .collect();
                rep.filtered.update = Some(filter.update(f.time, &m));
                if let Some(t) = &obs.truth {
                    rep.truth_error_deg = Some(deg(m.angle - t.angle));
                }
            }
            Err(e) => {
                filter.record_failure(f.time);
                rep.error = Some(e.to_string());
                rep.tags = f
                    .detections
                    .iter()
                    .map(|d| TagReport {
                        id: d.id,
                        link: link_name(geom.tag_index(d.id).map(|t| geom.tags()[t].link)),
                        used: false,
                        rejected: None,
                        rot_err_deg: None,
                        trans_err_m: None,
                    })
                    .collect();
            }
        }
        let fe = filter.estimate(f.time);
        rep.filtered.angle_deg = deg(fe.angle);
        rep.filtered.rate_deg_s = deg(fe.rate);
        rep.filtered.angle_std_deg = deg(fe.angle_std);
        rep.filtered.confidence = fe.confidence;
        rep.filtered.stale = fe.stale;
        frames.push(rep);
    }
    Ok(Report {
        frames,
        counters: filter.counters(),
        frames_ok,
    })
}

/// What [`synthetic_observations`] generates.
#[derive(Debug, Clone, Copy)]
pub struct SyntheticFile {
    /// The (static) chair state.
    pub state: ChairState,
    /// Camera pose in the robot frame.
    pub camera_pose: Isometry3<f64>,
    /// Detection noise.
    pub noise: Noise,
    /// Number of frames.
    pub n_frames: usize,
    /// Frame rate (Hz).
    pub rate_hz: f64,
    /// In this frame, one tag per link is replaced by a gross outlier (30 deg, 5 cm).
    pub outlier_frame: Option<usize>,
    /// Random seed.
    pub seed: u64,
}

/// A synthetic observations file of a static chair (see [`SyntheticFile`]).
pub fn synthetic_observations(geom: &ChairGeometry, spec: &SyntheticFile) -> ObservationsJson {
    let SyntheticFile {
        ref state,
        ref camera_pose,
        ref noise,
        n_frames,
        rate_hz,
        outlier_frame,
        seed,
    } = *spec;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut dets = Vec::new();
    let mut frames = Vec::with_capacity(n_frames);
    for k in 0..n_frames {
        synthetic::detections(geom, state, camera_pose, noise, &mut rng, &mut dets);
        if outlier_frame == Some(k) {
            for l in 0..geom.links().len() {
                if let Some(d) = dets.iter_mut().find(|d| {
                    geom.tag_index(d.tag_id)
                        .is_some_and(|t| geom.tags()[t].link == l)
                }) {
                    synthetic::make_outlier(d, 30.0_f64.to_radians(), 0.05, &mut rng);
                }
            }
        }
        frames.push(FrameJson {
            time: k as f64 / rate_hz,
            camera_pose: None,
            detections: dets.iter().map(DetectionJson::from_detection).collect(),
        });
    }
    ObservationsJson {
        version: 1,
        description: None,
        camera_pose: Some(PoseJson::from_isometry(camera_pose)),
        frames,
        truth: Some(TruthJson {
            angle: state.angle,
            base_pose: PoseJson::from_isometry(&state.base_pose),
        }),
    }
}

/// A fixed set of synthetic frames (random chair states, reference noise), for accuracy
/// and timing.
#[derive(Debug, Clone)]
pub struct Workload {
    /// Camera pose of every case.
    pub camera_pose: Isometry3<f64>,
    /// (true state, detections) per case.
    pub cases: Vec<(ChairState, Vec<Detection>)>,
}

/// Accuracy of a workload.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Accuracy {
    /// RMS angle error (deg).
    pub rms_deg: f64,
    /// Largest angle error (deg).
    pub max_deg: f64,
    /// Cases whose estimate failed.
    pub failures: usize,
    /// Cases.
    pub samples: usize,
}

impl Workload {
    /// `n` random states with `noise`; with `outliers`, one tag per link (that has tags) is
    /// replaced by a gross outlier (rotation 20–180 deg, translation 0–10 cm).
    pub fn generate(
        geom: &ChairGeometry,
        camera_pose: Isometry3<f64>,
        n: usize,
        noise: &Noise,
        outliers: bool,
        seed: u64,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut cases = Vec::with_capacity(n);
        for _ in 0..n {
            let state = synthetic::random_state(geom, &mut rng);
            let mut dets = Vec::new();
            synthetic::detections(geom, &state, &camera_pose, noise, &mut rng, &mut dets);
            if outliers {
                for l in 0..geom.links().len() {
                    let idx: Vec<usize> = (0..dets.len())
                        .filter(|&i| {
                            geom.tag_index(dets[i].tag_id)
                                .is_some_and(|t| geom.tags()[t].link == l)
                        })
                        .collect();
                    if idx.is_empty() {
                        continue;
                    }
                    let k = idx[rng.random_range(0..idx.len())];
                    let rot = rng.random_range(20.0_f64..180.0).to_radians();
                    let tr = rng.random_range(0.0..0.10);
                    synthetic::make_outlier(&mut dets[k], rot, tr, &mut rng);
                }
            }
            cases.push((state, dets));
        }
        Self { camera_pose, cases }
    }

    /// Runs the estimator on every case and measures the angle error.
    pub fn accuracy(&self, est: &Estimator) -> Accuracy {
        let (mut sq, mut max, mut n, mut failures) = (0.0, 0.0_f64, 0usize, 0usize);
        for (state, dets) in &self.cases {
            match est.estimate(&self.camera_pose, dets) {
                Ok(m) => {
                    let e = deg(m.angle - state.angle);
                    sq += e * e;
                    max = max.max(e.abs());
                    n += 1;
                }
                Err(_) => failures += 1,
            }
        }
        Accuracy {
            rms_deg: if n > 0 {
                (sq / n as f64).sqrt()
            } else {
                f64::NAN
            },
            max_deg: max,
            failures,
            samples: self.cases.len(),
        }
    }
}
