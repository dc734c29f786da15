//! The `sim` process: the simulated world behind iceoryx2 services.
//!
//! Every period it takes the newest [`JointCommand`] and [`GripperCommand`] (older queued ones
//! are skipped; invalid ones are dropped and counted), advances the world, publishes
//! [`JointState`] and [`GripperState`], and at camera rate [`TagDetections`]. The loop sleeps
//! to absolute deadlines (no drift) and stops on SIGINT or SIGTERM, which iceoryx2's node
//! reports. It never blocks on a peer: a dead executor only means no more commands, after
//! which the world holds still ([`crate::SimConfig::command_timeout`]).

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use ipc_types::{
    open_event_service, open_service, process_node, GripperCommand, GripperState, JointCommand,
    JointState, MessagePublisher, MessageSubscriber, ServiceNames, TagDetections, Topic,
    TransportError,
};
use thiserror::Error;

use crate::record::SimRecorder;
use crate::world::Sim;

/// Settings of the `sim` process loop.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// Instance prefix of the service names.
    pub instance: String,
    /// Loop period (s).
    pub period: f64,
    /// Stop after this much simulated time (s); `None` runs until a signal.
    pub duration: Option<f64>,
}

/// Counters of a finished run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NodeReport {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles that woke up after their deadline had passed by a whole period.
    pub overruns: u64,
    /// Commands dropped because they failed validation or did not fit the robot.
    pub rejected: u64,
    /// Commands skipped because a newer one was queued behind them.
    pub skipped: u64,
    /// Longest wall-clock time between two consecutive joint-state publications (us): how
    /// long the simulated robot went silent at worst (this process descheduled, or its host
    /// stalled), which a subscriber's joint-state timeout is judged against.
    pub max_publish_gap_us: u64,
}

/// Why the process loop stopped with an error.
#[derive(Debug, Error)]
pub enum NodeError {
    /// The instance prefix is not a valid service name prefix.
    #[error("--instance: {0}")]
    Names(#[from] ipc_types::NameError),
    /// iceoryx2 could not create the node or a port.
    #[error("iceoryx2: {0}")]
    Ipc(String),
    /// Opening, publishing or receiving failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// Writing the recording failed.
    #[error("--record {path}: {source}")]
    Record {
        /// The recording's path.
        path: String,
        /// What went wrong.
        source: std::io::Error,
    },
    /// The period is not a positive number of seconds up to one.
    #[error("period {0} s is outside (0, 1] s")]
    Period(f64),
}

/// Keeps the newest valid message of a subscriber, counting what it drops.
fn newest<T: ipc_types::Message + Copy>(
    sub: &mut MessageSubscriber<ipc::Service, T>,
    report: &mut NodeReport,
) -> Result<Option<T>, NodeError> {
    let mut last = None;
    loop {
        match sub.receive() {
            Ok(Some(sample)) => {
                if last.is_some() {
                    report.skipped += 1;
                }
                last = Some(*sample.payload());
            }
            Ok(None) => return Ok(last),
            Err(TransportError::InvalidIncoming { sequence, error }) => {
                report.rejected += 1;
                tracing::warn!("dropped {} #{sequence}: {error}", T::TOPIC.suffix());
            }
            Err(e) => return Err(e.into()),
        }
    }
}

/// Runs the world behind its services until a signal (or `duration`).
pub fn run(mut sim: Sim, config: &NodeConfig) -> Result<NodeReport, NodeError> {
    run_on(&mut sim, config)
}

/// [`run`] on a borrowed world, which the caller reads afterwards (the final chair angle and
/// the events for the `sim` process's report).
pub fn run_on(sim: &mut Sim, config: &NodeConfig) -> Result<NodeReport, NodeError> {
    run_recording(sim, config, None)
}

/// [`run_on`], writing the world after each step to `record` (`sim --record`), which is
/// flushed when the loop ends.
pub fn run_recording(
    sim: &mut Sim,
    config: &NodeConfig,
    mut record: Option<&mut SimRecorder>,
) -> Result<NodeReport, NodeError> {
    if !(config.period > 0.0 && config.period <= 1.0) {
        return Err(NodeError::Period(config.period));
    }
    let names = ServiceNames::new(&config.instance)?;
    let (node, cleaned) = process_node::<ipc::Service>("sim")?;
    if cleaned.cleaned > 0 {
        tracing::info!("removed what {} dead node(s) left behind", cleaned.cleaned);
    }
    let mut joint_cmd = MessageSubscriber::new(&open_service::<_, JointCommand>(&node, &names)?)?;
    let mut gripper_cmd =
        MessageSubscriber::new(&open_service::<_, GripperCommand>(&node, &names)?)?;
    let mut joint_state = MessagePublisher::new(&open_service::<_, JointState>(&node, &names)?)?;
    let mut gripper_state =
        MessagePublisher::new(&open_service::<_, GripperState>(&node, &names)?)?;
    // the estimator sleeps on a WaitSet until a frame comes: notify after each one
    let mut tags = MessagePublisher::with_notifier(
        &open_service::<_, TagDetections>(&node, &names)?,
        &open_event_service(&node, &names, Topic::TagDetections)?,
    )?;

    let period = Duration::from_secs_f64(config.period);
    let mut report = NodeReport::default();
    let start = Instant::now();
    let mut deadline = start;
    let mut last_publish: Option<Instant> = None;
    // `wait(0)` returns at once; it fails only when SIGINT or SIGTERM arrived.
    while node.wait(Duration::ZERO).is_ok() {
        if let Some(cmd) = newest(&mut joint_cmd, &mut report)? {
            if let Err(e) = sim.apply_joint_command(&cmd) {
                report.rejected += 1;
                tracing::warn!("joint command refused: {e}");
            }
        }
        if let Some(cmd) = newest(&mut gripper_cmd, &mut report)? {
            if let Err(e) = sim.apply_gripper_command(&cmd) {
                report.rejected += 1;
                tracing::warn!("gripper command refused: {e}");
            }
        }
        if let Some(stall) = sim.take_stall() {
            // a descheduled process: nothing runs for that long, and the deadline then starts
            // again from now (an overrun, no burst)
            std::thread::sleep(Duration::from_secs_f64(stall));
        }
        sim.step(config.period);
        let js = sim.joint_state();
        joint_state.send_copy(&js)?;
        let sent = Instant::now();
        if let Some(t) = last_publish {
            let gap = u64::try_from((sent - t).as_micros()).unwrap_or(u64::MAX);
            report.max_publish_gap_us = report.max_publish_gap_us.max(gap);
        }
        last_publish = Some(sent);
        let gs = sim.gripper_state();
        gripper_state.send_copy(&gs)?;
        if let Some(frame) = sim.camera_frame() {
            tags.send_copy(&frame)?;
        }
        if let Some(r) = record.as_deref_mut() {
            r.after_cycle(report.cycles, sim)
                .map_err(|e| record_error(r, e))?;
        }
        report.cycles += 1;
        if config.duration.is_some_and(|d| sim.time() >= d) {
            break;
        }
        deadline += period;
        let now = Instant::now();
        if now >= deadline + period {
            // Late by a whole period: count it and start again from now, never burst.
            report.overruns += 1;
            deadline = now;
        } else if deadline > now {
            std::thread::sleep(deadline - now);
        }
    }
    if let Some(r) = record {
        r.flush().map_err(|e| record_error(r, e))?;
    }
    Ok(report)
}

fn record_error(r: &SimRecorder, source: std::io::Error) -> NodeError {
    NodeError::Record {
        path: r.path().display().to_string(),
        source,
    }
}
