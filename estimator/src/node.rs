//! The `estimator` process loop: tag detections in, chair estimates out, over iceoryx2.
//!
//! Where it sits: the camera (the `sim` process) publishes [`TagDetections`] and notifies the
//! topic's event service; this loop sleeps on an iceoryx2 `WaitSet` with that listener
//! attached (`attach_notification`) and a timer (`attach_interval`). On a frame it converts
//! the detections ([`crate::ipc`]), runs the single-frame [`Estimator`] and the
//! [`AngleFilter`], and publishes the filtered [`ChairEstimate`] (notifying its event service)
//! for the executor and the planner. When no frame came for a tick it publishes the filter's
//! prediction anyway, so that the estimate's age grows and it turns stale where the
//! receivers can see it. It stops on SIGINT or SIGTERM (the `WaitSet` reports them) or after
//! [`NodeConfig::duration`].

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use ipc_types::{
    drain_notifications, open_event_service, open_service, process_node, topic_listener,
    ChairEstimate, MessagePublisher, MessageSubscriber, ServiceNames, TagDetections, Topic,
    TransportError,
};
use model::scene::Scene;
use nalgebra::Isometry3;
use serde::Serialize;
use thiserror::Error;

use crate::detection::Detection;
use crate::filter::AngleFilter;
use crate::frame::{Estimator, EstimatorConfig, MAX_DETECTIONS};
use crate::geometry::ChairGeometry;
use crate::ipc::{detections_from_wire, estimate_to_wire, TagCounts};

/// Settings of the `estimator` process loop.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// Instance prefix of the service names.
    pub instance: String,
    /// The camera (optical) frame in the robot frame.
    pub camera_pose: Isometry3<f64>,
    /// Without a frame for this long, the filter's prediction is published (its age shows).
    pub tick: Duration,
    /// Stop after this much wall time; `None` runs until a signal.
    pub duration: Option<Duration>,
}

/// Counters of a finished run (printed as the process's JSON report line).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct NodeReport {
    /// Frames received.
    pub frames: u64,
    /// Frames from which no trustworthy measurement came.
    pub frames_failed: u64,
    /// Measurements the filter refused (gates, jumps, time going back).
    pub measurements_rejected: u64,
    /// Estimates published.
    pub estimates: u64,
    /// Estimates published on the timer because no frame came.
    pub stale_ticks: u64,
    /// Tags used, summed over frames.
    pub tags_used: u64,
    /// Tags rejected (unknown, duplicated, invalid, outliers), summed over frames.
    pub tags_rejected: u64,
    /// Messages dropped because they failed validation.
    pub rejected_messages: u64,
    /// Messages lost (gaps in the sequence numbers).
    pub lost_messages: u64,
}

/// Why the estimator process stopped with an error.
#[derive(Debug, Error)]
pub enum NodeError {
    /// The instance prefix is not a valid service name prefix.
    #[error("--instance: {0}")]
    Names(#[from] ipc_types::NameError),
    /// The scene's chair or camera does not make an estimator.
    #[error("scene: {0}")]
    Scene(String),
    /// Opening, publishing or receiving failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The WaitSet could not be made or failed while waiting.
    #[error("waitset: {0}")]
    WaitSet(String),
}

/// The estimator for a scene's chair and tags, and the camera pose in the robot frame (through
/// the robot's rest posture when the camera is mounted on a robot link: the head does not
/// move while the chair is handled).
pub fn from_scene(scene: &Scene) -> Result<(Estimator, Isometry3<f64>), NodeError> {
    let geom = ChairGeometry::from_urdf_file(&scene.chair.urdf, &scene.tags)
        .map_err(|e| NodeError::Scene(format!("chair {}: {e}", scene.chair.urdf.display())))?;
    let camera = match &scene.camera.link {
        None => scene.camera.pose,
        Some(_) => {
            let robot = model::RobotModel::from_urdf_file(&scene.robot.urdf).map_err(|e| {
                NodeError::Scene(format!("robot {}: {e}", scene.robot.urdf.display()))
            })?;
            scene
                .camera_pose_at_rest(&robot)
                .map_err(|e| NodeError::Scene(format!("camera pose: {e}")))?
        }
    };
    Ok((Estimator::new(geom, EstimatorConfig::default()), camera))
}

/// The per-frame work, separate from the transport so that it can be tested alone.
#[derive(Debug)]
pub struct FrameProcessor<'a> {
    estimator: &'a Estimator,
    filter: AngleFilter,
    camera_pose: Isometry3<f64>,
    detections: [Detection; MAX_DETECTIONS],
    last_used: u32,
    /// Capture time of the last frame, and when it arrived.
    last_frame: Option<(f64, Instant)>,
    started: Instant,
}

impl<'a> FrameProcessor<'a> {
    /// A processor with a fresh filter.
    pub fn new(estimator: &'a Estimator, filter: AngleFilter, camera_pose: Isometry3<f64>) -> Self {
        let blank = Detection::from_pose(0, &Isometry3::identity());
        FrameProcessor {
            estimator,
            filter,
            camera_pose,
            detections: [blank; MAX_DETECTIONS],
            last_used: 0,
            last_frame: None,
            started: Instant::now(),
        }
    }

    /// Estimates from one frame, updates the filter and writes the estimate at the frame's
    /// capture time into `out`.
    pub fn frame(
        &mut self,
        frame: &TagDetections,
        report: &mut NodeReport,
        out: &mut ChairEstimate,
    ) {
        let time = frame.header.stamp;
        let n = detections_from_wire(frame, &mut self.detections);
        report.frames += 1;
        let rejected = match self
            .estimator
            .estimate(&self.camera_pose, &self.detections[..n])
        {
            Ok(m) => {
                use crate::filter::UpdateOutcome as U;
                match self.filter.update(time, &m) {
                    U::Initialised | U::Accepted | U::Reacquired => {
                        self.last_used = m.used_count() as u32;
                    }
                    U::RejectedResidual | U::RejectedJump | U::RejectedTime => {
                        report.measurements_rejected += 1;
                    }
                }
                report.tags_used += m.used_count() as u64;
                m.rejected_count() as u32
            }
            Err(e) => {
                report.frames_failed += 1;
                tracing::debug!("frame at {time} s: {e}");
                self.filter.record_failure(time);
                n as u32
            }
        };
        report.tags_rejected += u64::from(rejected);
        self.last_frame = Some((time, Instant::now()));
        let e = self.filter.estimate(time);
        estimate_to_wire(
            &e,
            TagCounts {
                used: self.last_used,
                rejected,
            },
            out,
        );
    }

    /// Whether no frame arrived for `tick`.
    pub fn quiet_for(&self, tick: Duration) -> bool {
        match self.last_frame {
            Some((_, at)) => at.elapsed() >= tick,
            None => self.started.elapsed() >= tick,
        }
    }

    /// The filter's prediction now (the last frame's time plus the wall time since it came)
    /// into `out`, with no tags counted.
    pub fn tick(&mut self, out: &mut ChairEstimate) {
        let now = match self.last_frame {
            Some((t, at)) => t + at.elapsed().as_secs_f64(),
            None => self.started.elapsed().as_secs_f64(),
        };
        let e = self.filter.estimate(now);
        estimate_to_wire(
            &e,
            TagCounts {
                used: self.last_used,
                rejected: 0,
            },
            out,
        );
    }
}

/// Runs the estimator behind its services until a signal (or `duration`).
pub fn run(
    estimator: &Estimator,
    filter: AngleFilter,
    config: &NodeConfig,
) -> Result<NodeReport, NodeError> {
    let names = ServiceNames::new(&config.instance)?;
    let (node, cleaned) = process_node::<ipc::Service>("estimator")?;
    if cleaned.cleaned > 0 {
        tracing::info!("removed what {} dead node(s) left behind", cleaned.cleaned);
    }
    let mut frames = MessageSubscriber::new(&open_service::<_, TagDetections>(&node, &names)?)?;
    let listener = topic_listener(&node, &names, Topic::TagDetections)?;
    let mut estimates = MessagePublisher::with_notifier(
        &open_service::<_, ChairEstimate>(&node, &names)?,
        &open_event_service(&node, &names, Topic::ChairEstimate)?,
    )?;
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| NodeError::WaitSet(format!("{e:?}")))?;
    let frame_guard = waitset
        .attach_notification(&listener)
        .map_err(|e| NodeError::WaitSet(format!("{e:?}")))?;
    let tick_guard = waitset
        .attach_interval(config.tick)
        .map_err(|e| NodeError::WaitSet(format!("{e:?}")))?;

    let mut proc = FrameProcessor::new(estimator, filter, config.camera_pose);
    let mut report = NodeReport::default();
    let started = Instant::now();
    // every sample waiting, estimated and answered in order (a frame from a publisher that
    // does not notify is picked up at the next tick); on a tick with nothing received and no
    // frame for a tick, the filter's prediction
    let mut pump = |proc: &mut FrameProcessor<'_>,
                    report: &mut NodeReport,
                    on_tick: bool|
     -> Result<(), NodeError> {
        let mut received = 0;
        loop {
            match frames.receive() {
                Ok(Some(sample)) => {
                    let frame = sample.payload();
                    estimates.send_with(|out| {
                        proc.frame(frame, report, out);
                        Ok(())
                    })?;
                    report.estimates += 1;
                    received += 1;
                }
                Ok(None) => break,
                Err(TransportError::InvalidIncoming { sequence, error }) => {
                    tracing::warn!("dropped TagDetections #{sequence}: {error}");
                }
                Err(e) => return Err(e.into()),
            }
        }
        if on_tick && received == 0 && proc.quiet_for(config.tick) {
            estimates.send_with(|out| {
                proc.tick(out);
                Ok(())
            })?;
            report.estimates += 1;
            report.stale_ticks += 1;
        }
        report.rejected_messages = frames.rejected();
        report.lost_messages = frames.lost();
        Ok(())
    };
    let on_event = |id: WaitSetAttachmentId<ipc::Service>| -> Result<bool, NodeError> {
        if id.has_event_from(&frame_guard) {
            drain_notifications(&listener)?;
            pump(&mut proc, &mut report, false)?;
        } else if id.has_event_from(&tick_guard) {
            if config.duration.is_some_and(|d| started.elapsed() >= d) {
                return Ok(false);
            }
            pump(&mut proc, &mut report, true)?;
        }
        Ok(true)
    };
    let r = ipc_types::process::wait_until_done(&waitset, on_event, NodeError::WaitSet)?;
    tracing::info!("estimator stops: {r:?}");
    Ok(report)
}
