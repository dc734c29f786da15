//! What the launcher sees of a running system: it subscribes to [`ExecutorStatus`] and
//! [`ChairEstimate`] like any UI would, and turns the stream into events (plans received,
//! divergences, replans and their reasons) with launcher-side times.

use std::time::Instant;

use iceoryx2::prelude::*;
use ipc_types::{
    cleanup_dead_nodes, open_service, ChairEstimate, DivergenceKind, ExecutorState, ExecutorStatus,
    MessageSubscriber, ServiceNames, TransportError,
};
use serde::Serialize;

use super::record::LauncherRecorder;

/// A plan the executor started executing.
#[derive(Debug, Clone, Serialize)]
pub struct SeenPlan {
    /// The plan request it answers (1 = the first plan).
    pub request: u64,
    /// Steps in it.
    pub steps: u32,
    /// Launcher time (s since start) the executor entered `WaitingForPlan` for it.
    pub requested_at_s: Option<f64>,
    /// Launcher time (s since start) the executor started executing it.
    pub started_at_s: f64,
}

/// A divergence the executor reported (it stops, then replans or gives up).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeenDivergence {
    /// Launcher time (s since start).
    pub at_s: f64,
    /// `tracking_error`, `chair_mismatch`, `grasp_failed`, `stale_estimate`, `invalid_input`.
    pub reason: String,
    /// Step being executed (0-based) and the plan's step count.
    pub step_index: u32,
    /// Steps of the plan being executed.
    pub step_count: u32,
    /// The largest joint tracking error then (rad or m).
    pub tracking_error: f64,
    /// |estimated - expected| chair angle then (rad).
    pub chair_error: f64,
}

/// The snake_case name of an executor state.
pub fn state_name(state: ExecutorState) -> &'static str {
    match state {
        ExecutorState::Idle => "idle",
        ExecutorState::WaitingForPlan => "waiting_for_plan",
        ExecutorState::Executing => "executing",
        ExecutorState::Stopping => "stopping",
        ExecutorState::Done => "done",
        ExecutorState::Failed => "failed",
    }
}

/// The launcher's subscriptions and what it has seen.
pub struct Monitor {
    // Field order = drop order: the ports go before the node that owns them.
    status: MessageSubscriber<ipc::Service, ExecutorStatus>,
    estimate: MessageSubscriber<ipc::Service, ChairEstimate>,
    _node: Node<ipc::Service>,
    start: Instant,
    /// The newest valid status.
    pub last_status: Option<ExecutorStatus>,
    /// The newest valid chair estimate.
    pub last_estimate: Option<ChairEstimate>,
    /// Plans in the order they started.
    pub plans: Vec<SeenPlan>,
    /// Divergences in order.
    pub divergences: Vec<SeenDivergence>,
    /// Launcher time of the first `Executing` status.
    pub first_executing_s: Option<f64>,
    /// Launcher time the executor reached `Done` or `Failed`.
    pub finished_s: Option<f64>,
    waiting_since_s: Option<f64>,
    /// Statuses received.
    pub statuses: u64,
    /// Messages the launcher itself dropped as invalid.
    pub rejected: u64,
    /// Where the estimates received go (`msp run --render`).
    recorder: Option<LauncherRecorder>,
}

impl Monitor {
    /// Opens the launcher's node and subscriptions under `names`. `start` is time zero of the
    /// report.
    pub fn new(names: &ServiceNames, start: Instant) -> anyhow::Result<Monitor> {
        // iceoryx2's notes (no config file: defaults) would break the progress display.
        set_log_level_from_env_or(LogLevel::Error);
        // What crashed processes (of any earlier run) left behind goes first.
        cleanup_dead_nodes::<ipc::Service>(Config::global_config())
            .map_err(|e| anyhow::anyhow!("iceoryx2: listing nodes: {e:?}"))?;
        let node_name =
            NodeName::new("msp-run").map_err(|e| anyhow::anyhow!("iceoryx2: node name: {e:?}"))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .create::<ipc::Service>()
            .map_err(|e| anyhow::anyhow!("iceoryx2: create node: {e:?}"))?;
        let status = MessageSubscriber::new(&open_service::<_, ExecutorStatus>(&node, names)?)?;
        let estimate = MessageSubscriber::new(&open_service::<_, ChairEstimate>(&node, names)?)?;
        Ok(Monitor {
            status,
            estimate,
            _node: node,
            start,
            last_status: None,
            last_estimate: None,
            plans: Vec::new(),
            divergences: Vec::new(),
            first_executing_s: None,
            finished_s: None,
            waiting_since_s: None,
            statuses: 0,
            rejected: 0,
            recorder: None,
        })
    }

    /// Records every estimate received from now on to `recorder`.
    pub fn record_to(&mut self, recorder: LauncherRecorder) {
        self.recorder = Some(recorder);
    }

    /// Ends the recording, if there is one: `Some(Err)` names what could not be written.
    pub fn finish_recording(&mut self) -> Option<Result<(), String>> {
        self.recorder.as_mut().map(LauncherRecorder::finish)
    }

    fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Receives everything waiting and updates the events.
    pub fn poll(&mut self) -> Result<(), TransportError> {
        loop {
            match self.estimate.receive() {
                Ok(Some(s)) => {
                    if let Some(r) = &mut self.recorder {
                        r.estimate(s.payload());
                    }
                    self.last_estimate = Some(*s.payload());
                }
                Ok(None) => break,
                Err(TransportError::InvalidIncoming { .. }) => self.rejected += 1,
                Err(e) => return Err(e),
            }
        }
        loop {
            let status = match self.status.receive() {
                Ok(Some(s)) => *s.payload(),
                Ok(None) => break,
                Err(TransportError::InvalidIncoming { .. }) => {
                    self.rejected += 1;
                    continue;
                }
                Err(e) => return Err(e),
            };
            self.statuses += 1;
            self.observe(status);
        }
        Ok(())
    }

    fn observe(&mut self, s: ExecutorStatus) {
        let now = self.now_s();
        let prev = self.last_status;
        let prev_state = prev.and_then(|p| p.state());
        let state = s.state();
        if state != prev_state {
            match state {
                Some(ExecutorState::WaitingForPlan) => self.waiting_since_s = Some(now),
                Some(ExecutorState::Stopping) => self.divergence(&s, now),
                Some(ExecutorState::Done | ExecutorState::Failed) => {
                    if state == Some(ExecutorState::Failed)
                        && s.divergence() != Some(DivergenceKind::None)
                        && prev_state != Some(ExecutorState::Stopping)
                    {
                        self.divergence(&s, now);
                    }
                    self.finished_s.get_or_insert(now);
                }
                _ => {}
            }
        }
        if state == Some(ExecutorState::Executing)
            && self
                .plans
                .last()
                .is_none_or(|p| p.request != s.plan_request_id)
        {
            self.first_executing_s.get_or_insert(now);
            self.plans.push(SeenPlan {
                request: s.plan_request_id,
                steps: s.step_count,
                requested_at_s: self.waiting_since_s.take(),
                started_at_s: now,
            });
        }
        self.last_status = Some(s);
    }

    fn divergence(&mut self, s: &ExecutorStatus, now: f64) {
        self.divergences.push(SeenDivergence {
            at_s: now,
            reason: s
                .divergence()
                .unwrap_or(DivergenceKind::None)
                .name()
                .to_string(),
            step_index: s.step_index,
            step_count: s.step_count,
            tracking_error: s.tracking_error,
            chair_error: s.chair_error,
        });
    }
}
