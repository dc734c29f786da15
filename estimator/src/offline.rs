//! Offline processing of an observations file (the `msp estimate` command's core), synthetic
//! observation files, and the accuracy workload of `msp bench estimate`.

use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::detection::{
    Detection, DetectionJson, FrameJson, ObservationsJson, PoseJson, PoseProblem, TruthJson,
};
use crate::filter::{AngleFilter, FilterCounters, UpdateOutcome};
use crate::frame::{project_onto_axis, Estimator, JointMeasurement, TagRejection, TagStatus};
use crate::synthetic::{self, ChairState, Noise, SyntheticChair};

/// Prints a number with sensible precision: three decimals, or scientific notation with
/// four significant digits when it is very large or very small (not 309 digits for 1e308).
pub fn fmt_num(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-3..1e6).contains(&x.abs()) {
        format!("{x:.3e}")
    } else {
        format!("{x:.3}")
    }
}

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
    /// Normalised squared error (chi-square, 6 dof) with the detection's own uncertainty.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chi2: Option<f64>,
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
    /// The angle is the still-chair mean (rate 0), not the constant-rate estimate.
    pub still: bool,
    /// What the filter did with this frame.
    pub update: Option<UpdateOutcome>,
}

/// Errors of one estimate against the frame's truth.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TruthError {
    /// Estimated minus true angle (deg).
    pub angle_deg: f64,
    /// The same in reported standard deviations.
    pub angle_sigma: f64,
    /// Distance between the estimated and true base origin (mm).
    pub base_mm: f64,
    /// Angle of the base orientation error (deg).
    pub base_rot_deg: f64,
    /// Its component about the robot frame's z axis (deg): the yaw error.
    pub yaw_deg: f64,
}

impl TruthError {
    /// The errors of an estimate (angle, angle std, base pose) against a true state.
    pub fn of(angle: f64, angle_std: f64, base: &Isometry3<f64>, truth: &ChairState) -> Self {
        let e = angle - truth.angle;
        let rot = base.rotation * truth.base_pose.rotation.inverse();
        let (yaw, _) = project_onto_axis(&rot, &nalgebra::Vector3::z());
        Self {
            angle_deg: e.to_degrees(),
            angle_sigma: e / angle_std,
            base_mm: (base.translation.vector - truth.base_pose.translation.vector).norm() * 1e3,
            base_rot_deg: rot.angle().to_degrees(),
            yaw_deg: yaw.to_degrees(),
        }
    }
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
    /// Its standard deviation from the fit's covariance (deg).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub angle_std_deg: Option<f64>,
    /// The closed-form (quaternion-projection) angle that started the fit (deg).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub angle_initial_deg: Option<f64>,
    /// Residual of the closed-form angle (deg).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub residual_deg: Option<f64>,
    /// Base link pose in the robot frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base_pose: Option<PoseJson>,
    /// Standard deviation of the base position along the robot frame's x, y, z (mm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base_position_std_mm: Option<[f64; 3]>,
    /// Standard deviation of the base orientation about the robot frame's x, y, z (deg).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base_rotation_std_deg: Option<[f64; 3]>,
    /// The fit's 7 × 7 covariance, row-major, SI units: angle (rad), base position x y z (m,
    /// robot frame), base rotation vector x y z (rad, robot frame, applied on the left).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub covariance: Option<Vec<f64>>,
    /// Square roots of the residual variance factors (position, rotation) that scaled the
    /// covariance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_scale: Option<[f64; 2]>,
    /// Gauss-Newton iterations of the fit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub iterations: Option<usize>,
    /// Frame quality in [0, 1].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub quality: Option<f64>,
    /// Flag names.
    pub flags: Vec<&'static str>,
    /// Body-pair measurements.
    pub joints: Vec<JointReport>,
    /// Per-tag outcomes.
    pub tags: Vec<TagReport>,
    /// Filter state after this frame.
    pub filtered: FilteredReport,
    /// The frame's truth (its own, else the file's), if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth: Option<TruthJson>,
    /// Angle error against the truth (deg), if there is one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth_error_deg: Option<f64>,
    /// Every error against the truth, if there is one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth_error: Option<TruthError>,
}

/// A body-pair measurement in a report.
#[derive(Debug, Clone, Serialize)]
pub struct JointReport {
    /// The two links' names.
    pub links: [String; 2],
    /// Radians of relative rotation per radian of chair angle.
    pub rate: f64,
    /// Implied chair angle (deg).
    pub angle_deg: f64,
    /// Its standard deviation from the tags' stated noise (deg).
    pub angle_std_deg: f64,
    /// Residual (deg).
    pub residual_deg: f64,
    /// Whether it entered the closed-form angle.
    pub used: bool,
}

/// Scores of the frames that have a truth.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TruthSummary {
    /// Frames with a truth.
    pub frames: usize,
    /// Of them, frames with an estimate.
    pub estimated: usize,
    /// RMS angle error (deg).
    pub rms_deg: f64,
    /// Largest angle error (deg).
    pub max_deg: f64,
    /// Largest angle error in reported standard deviations.
    pub max_sigma: f64,
    /// RMS base position error (mm).
    pub base_rms_mm: f64,
    /// Largest base position error (mm).
    pub base_max_mm: f64,
    /// RMS yaw error of the base (deg).
    pub yaw_rms_deg: f64,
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
    /// Scores against the truth, when some frame has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth_summary: Option<TruthSummary>,
}

/// Most distance (m) of the camera from the robot frame's origin that a file may state.
pub const MAX_CAMERA_DISTANCE: f64 = 100.0;
/// Most distance (m) of the chair's base from the robot frame's origin that a truth may state.
pub const MAX_TRUTH_DISTANCE: f64 = 100.0;

/// Why an observations file cannot be processed at all (bad input: the CLI exits 2).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ObservationsError {
    /// Unsupported format version.
    #[error("observations version {0} is not supported (expected 1)")]
    Version(u32),
    /// A frame has no camera pose and there is no default.
    #[error("frame {frame} (t = {time:.3} s): no camera pose in the frame, the file or the scene")]
    NoCameraPose {
        /// Frame index.
        frame: usize,
        /// Its time.
        time: f64,
    },
    /// A camera pose is unusable.
    #[error("{place}: camera_pose: {problem}")]
    BadCameraPose {
        /// `the file-level camera_pose` or `frame N (t = T s)`.
        place: String,
        /// What is wrong.
        problem: PoseProblem,
    },
    /// A frame's time stamp is not finite.
    #[error("frame {frame}: time {time} is not a finite number of seconds")]
    BadTime {
        /// Frame index.
        frame: usize,
        /// The value.
        time: f64,
    },
    /// A detection's translation is outside the physical range.
    #[error("frame {frame} (t = {time:.3} s), detection {index} (tag {id}): translation {} m from the camera is outside the physical range [0, {max}] m", fmt_num(*distance))]
    TagTooFar {
        /// Frame index.
        frame: usize,
        /// Its time.
        time: f64,
        /// Index of the detection in the frame.
        index: usize,
        /// Its tag id.
        id: u32,
        /// Its distance (m).
        distance: f64,
        /// The limit (m).
        max: f64,
    },
    /// A truth is unusable.
    #[error("{place}: truth: {problem}")]
    BadTruth {
        /// `the file-level truth` or `frame N (t = T s)`.
        place: String,
        /// What is wrong.
        problem: String,
    },
}

fn deg(r: f64) -> f64 {
    r.to_degrees()
}

fn place(frame: Option<(usize, f64)>) -> String {
    match frame {
        None => "the file level".to_string(),
        Some((i, t)) => format!("frame {i} (t = {t:.3} s)"),
    }
}

fn check_truth(
    t: &TruthJson,
    frame: Option<(usize, f64)>,
) -> Result<ChairState, ObservationsError> {
    let bad = |problem: String| ObservationsError::BadTruth {
        place: place(frame),
        problem,
    };
    if !(t.angle.is_finite() && t.angle.abs() <= std::f64::consts::TAU) {
        return Err(bad(format!(
            "angle {} rad is outside the physical range [-2π, 2π] rad",
            fmt_num(t.angle)
        )));
    }
    let base_pose = t
        .base_pose
        .check(MAX_TRUTH_DISTANCE)
        .map_err(|p| bad(format!("base_pose: {p}")))?;
    Ok(ChairState {
        base_pose,
        angle: t.angle,
    })
}

/// Checks a whole file before any estimate: version, time stamps, camera poses (finite, unit
/// quaternion, within [`MAX_CAMERA_DISTANCE`]), detections within the estimator's
/// `max_tag_distance`, truths. Returns the file-level camera and truth.
fn check_file(
    est: &Estimator,
    obs: &ObservationsJson,
) -> Result<(Option<Isometry3<f64>>, Option<ChairState>), ObservationsError> {
    if obs.version != 1 {
        return Err(ObservationsError::Version(obs.version));
    }
    let camera = |p: &PoseJson, frame| {
        p.check(MAX_CAMERA_DISTANCE)
            .map_err(|problem| ObservationsError::BadCameraPose {
                place: place(frame),
                problem,
            })
    };
    let file_cam = obs
        .camera_pose
        .as_ref()
        .map(|p| camera(p, None))
        .transpose()?;
    let file_truth = obs
        .truth
        .as_ref()
        .map(|t| check_truth(t, None))
        .transpose()?;
    let max = est.config().max_tag_distance;
    for (fi, f) in obs.frames.iter().enumerate() {
        if !f.time.is_finite() {
            return Err(ObservationsError::BadTime {
                frame: fi,
                time: f.time,
            });
        }
        let at = Some((fi, f.time));
        if let Some(p) = &f.camera_pose {
            camera(p, at)?;
        }
        if let Some(t) = &f.truth {
            check_truth(t, at)?;
        }
        for (k, d) in f.detections.iter().enumerate() {
            let distance = crate::detection::length(&nalgebra::Vector3::from(d.translation));
            // NaN detections are the estimator's per-tag rejection; a finite but absurd one is
            // a corrupted file.
            if distance.is_finite() && distance > max {
                return Err(ObservationsError::TagTooFar {
                    frame: fi,
                    time: f.time,
                    index: k,
                    id: d.id,
                    distance,
                    max,
                });
            }
        }
    }
    Ok((file_cam, file_truth))
}

/// Runs the estimator and the filter over every frame of `obs`. `default_camera` is used for
/// frames (and files) that give no camera pose. The whole file is checked first.
pub fn process(
    est: &Estimator,
    obs: &ObservationsJson,
    default_camera: Option<Isometry3<f64>>,
) -> Result<Report, ObservationsError> {
    let (file_cam, file_truth) = check_file(est, obs)?;
    let file_cam = file_cam.or(default_camera);
    let geom = est.geometry();
    let mut filter = AngleFilter::default();
    let mut frames = Vec::with_capacity(obs.frames.len());
    let mut frames_ok = 0;
    let mut dets: Vec<Detection> = Vec::new();
    let mut scored: Vec<Option<TruthError>> = Vec::new();
    for (fi, f) in obs.frames.iter().enumerate() {
        let cam = match &f.camera_pose {
            Some(p) => p.check(MAX_CAMERA_DISTANCE).map_err(|problem| {
                ObservationsError::BadCameraPose {
                    place: place(Some((fi, f.time))),
                    problem,
                }
            })?,
            None => file_cam.ok_or(ObservationsError::NoCameraPose {
                frame: fi,
                time: f.time,
            })?,
        };
        let truth = match &f.truth {
            Some(t) => Some(check_truth(t, Some((fi, f.time)))?),
            None => file_truth,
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
            angle_initial_deg: None,
            residual_deg: None,
            base_pose: None,
            base_position_std_mm: None,
            base_rotation_std_deg: None,
            covariance: None,
            noise_scale: None,
            iterations: None,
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
                still: false,
                update: None,
            },
            truth: truth.map(|t| TruthJson {
                angle: t.angle,
                base_pose: PoseJson::from_isometry(&t.base_pose),
            }),
            truth_error_deg: None,
            truth_error: None,
        };
        match est.estimate(&cam, &dets) {
            Ok(m) => {
                frames_ok += 1;
                rep.angle_rad = Some(m.angle);
                rep.angle_deg = Some(deg(m.angle));
                rep.angle_std_deg = Some(deg(m.angle_std));
                rep.angle_initial_deg = Some(deg(m.angle_initial));
                rep.residual_deg = Some(deg(m.residual));
                rep.base_pose = Some(PoseJson::from_isometry(&m.base_pose));
                rep.base_position_std_mm = Some((m.base_position_std * 1e3).into());
                rep.base_rotation_std_deg = Some(m.base_rotation_std.map(deg).into());
                // Row-major (nalgebra stores column-major; the matrix is symmetric anyway).
                rep.covariance = Some(m.covariance.transpose().iter().copied().collect());
                rep.noise_scale = Some(m.noise_scale);
                rep.iterations = Some(m.iterations);
                rep.quality = Some(m.quality);
                rep.flags = m.flags.names().collect();
                rep.joints = m
                    .joints()
                    .iter()
                    .map(|j: &JointMeasurement| JointReport {
                        links: j.links.map(|l| geom.links()[l].name.clone()),
                        rate: j.rate,
                        angle_deg: deg(j.angle),
                        angle_std_deg: deg(j.angle_std),
                        residual_deg: deg(j.residual),
                        used: j.used,
                    })
                    .collect();
                rep.tags = m
                    .tags()
                    .iter()
                    .map(|t| {
                        let (used, rejected, errs) = match t.status {
                            TagStatus::Used {
                                rot_err,
                                trans_err,
                                chi2,
                            } => (true, None, Some((rot_err, trans_err, chi2))),
                            TagStatus::Rejected(
                                r @ TagRejection::Outlier {
                                    rot_err,
                                    trans_err,
                                    chi2,
                                },
                            ) => (false, Some(r), Some((rot_err, trans_err, chi2))),
                            TagStatus::Rejected(r) => (false, Some(r), None),
                        };
                        TagReport {
                            id: t.tag_id,
                            link: link_name(t.link),
                            used,
                            rejected,
                            rot_err_deg: errs.map(|e| deg(e.0)),
                            trans_err_m: errs.map(|e| e.1),
                            chi2: errs.map(|e| e.2),
                        }
                    })
                    .collect();
                rep.filtered.update = Some(filter.update(f.time, &m));
                if let Some(t) = &truth {
                    let e = TruthError::of(m.angle, m.angle_std, &m.base_pose, t);
                    rep.truth_error_deg = Some(e.angle_deg);
                    rep.truth_error = Some(e);
                }
                if truth.is_some() {
                    scored.push(rep.truth_error);
                }
            }
            Err(e) => {
                filter.record_failure(f.time);
                rep.error = Some(e.to_string());
                if truth.is_some() {
                    scored.push(None);
                }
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
                        chi2: None,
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
        rep.filtered.still = fe.still;
        frames.push(rep);
    }
    let truth_summary = (!scored.is_empty()).then(|| {
        let mut s = Scores::default();
        for e in scored.iter().flatten() {
            s.add(e);
        }
        s.summary(scored.len())
    });
    Ok(Report {
        frames,
        counters: filter.counters(),
        frames_ok,
        truth_summary,
    })
}

/// Running sums of [`TruthError`]s.
#[derive(Debug, Clone, Copy, Default)]
struct Scores {
    n: usize,
    angle_sq: f64,
    angle_max: f64,
    sigma_max: f64,
    base_sq: f64,
    base_max: f64,
    yaw_sq: f64,
}

impl Scores {
    fn add(&mut self, e: &TruthError) {
        self.n += 1;
        self.angle_sq += e.angle_deg * e.angle_deg;
        self.angle_max = self.angle_max.max(e.angle_deg.abs());
        self.sigma_max = self.sigma_max.max(e.angle_sigma.abs());
        self.base_sq += e.base_mm * e.base_mm;
        self.base_max = self.base_max.max(e.base_mm);
        self.yaw_sq += e.yaw_deg * e.yaw_deg;
    }

    fn rms(&self, sq: f64) -> f64 {
        if self.n > 0 {
            (sq / self.n as f64).sqrt()
        } else {
            f64::NAN
        }
    }

    fn summary(&self, frames: usize) -> TruthSummary {
        TruthSummary {
            frames,
            estimated: self.n,
            rms_deg: self.rms(self.angle_sq),
            max_deg: self.angle_max,
            max_sigma: self.sigma_max,
            base_rms_mm: self.rms(self.base_sq),
            base_max_mm: self.base_max,
            yaw_rms_deg: self.rms(self.yaw_sq),
        }
    }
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

/// A synthetic observations file of a static chair (see [`SyntheticFile`]), with the truth
/// at the file level and in every frame.
pub fn synthetic_observations(chair: &SyntheticChair, spec: &SyntheticFile) -> ObservationsJson {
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
    let truth = TruthJson {
        angle: state.angle,
        base_pose: PoseJson::from_isometry(&state.base_pose),
    };
    for k in 0..n_frames {
        chair.detections(state, camera_pose, noise, &mut rng, &mut dets);
        if outlier_frame == Some(k) {
            // The first detection of every link becomes a 30 deg, 5 cm outlier.
            let mut seen: Vec<&str> = Vec::new();
            for d in dets.iter_mut() {
                if let Some(link) = chair.tag_link(d.tag_id) {
                    if !seen.contains(&link) {
                        seen.push(link);
                        synthetic::make_outlier(d, 30.0_f64.to_radians(), 0.05, &mut rng);
                    }
                }
            }
        }
        frames.push(FrameJson {
            time: k as f64 / rate_hz,
            camera_pose: None,
            detections: dets.iter().map(DetectionJson::from_detection).collect(),
            truth: Some(truth.clone()),
        });
    }
    ObservationsJson {
        version: 1,
        description: None,
        camera_pose: Some(PoseJson::from_isometry(camera_pose)),
        frames,
        truth: Some(truth),
    }
}

/// A fixed set of synthetic frames (random chair states), for accuracy and timing.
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
    /// RMS of the reported angle standard deviations (deg).
    pub reported_std_deg: f64,
    /// Largest angle error in reported standard deviations.
    pub max_sigma: f64,
    /// RMS base position error (mm).
    pub base_rms_mm: f64,
    /// Largest base position error (mm).
    pub base_max_mm: f64,
    /// RMS yaw error of the base about the robot frame's z axis (deg).
    pub yaw_rms_deg: f64,
    /// Cases whose estimate failed.
    pub failures: usize,
    /// Cases.
    pub samples: usize,
}

impl Workload {
    /// `n` random states seen with `noise`; with `outliers`, one tag per link (that has tags)
    /// is replaced by a gross outlier (rotation 20–180 deg, translation 0–10 cm).
    pub fn generate(
        chair: &SyntheticChair,
        camera_pose: Isometry3<f64>,
        n: usize,
        noise: &Noise,
        outliers: bool,
        seed: u64,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut cases = Vec::with_capacity(n);
        for _ in 0..n {
            let state = chair.random_state(&mut rng);
            let mut dets = Vec::new();
            chair.detections(&state, &camera_pose, noise, &mut rng, &mut dets);
            if outliers {
                chair.one_outlier_per_link(&mut dets, &mut rng);
            }
            cases.push((state, dets));
        }
        Self { camera_pose, cases }
    }

    /// Keeps only detections for which `keep(tag id)` holds (e.g. the back hidden).
    pub fn retain(&mut self, keep: impl Fn(u32) -> bool) {
        for (_, d) in &mut self.cases {
            d.retain(|d| keep(d.tag_id));
        }
    }

    /// Runs the estimator on every case and measures its errors.
    pub fn accuracy(&self, est: &Estimator) -> Accuracy {
        let mut s = Scores::default();
        let (mut std_sq, mut failures) = (0.0, 0usize);
        for (state, dets) in &self.cases {
            match est.estimate(&self.camera_pose, dets) {
                Ok(m) => {
                    s.add(&TruthError::of(m.angle, m.angle_std, &m.base_pose, state));
                    std_sq += deg(m.angle_std).powi(2);
                }
                Err(_) => failures += 1,
            }
        }
        let t = s.summary(self.cases.len());
        Accuracy {
            rms_deg: t.rms_deg,
            max_deg: t.max_deg,
            reported_std_deg: s.rms(std_sq),
            max_sigma: t.max_sigma,
            base_rms_mm: t.base_rms_mm,
            base_max_mm: t.base_max_mm,
            yaw_rms_deg: t.yaw_rms_deg,
            failures,
            samples: self.cases.len(),
        }
    }
}
