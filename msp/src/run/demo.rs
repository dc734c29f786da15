//! The closed-loop part of `msp demo`: the fold across the four processes with one injected
//! slip (the first gripper closing of the run closes on nothing), so that a newcomer sees the
//! failed grasp, the executor's stop, the replan from the fresh chair estimate and the
//! finished fold.

use std::path::Path;

use super::{launch, Launch, RunArgs, RunReport};
use crate::plan::Scenario;

/// The fault the demo injects.
pub const DEMO_FAULT: &str = "slip@1";

/// Runs the demo's fold with [`DEMO_FAULT`]; `None` when a process refused its input (its
/// message is already printed).
pub fn closed_loop(scene: &Path, json: bool) -> anyhow::Result<Option<RunReport>> {
    let fault: sim::Fault = DEMO_FAULT
        .parse()
        .map_err(|e| anyhow::anyhow!("demo fault: {e}"))?;
    let args = RunArgs {
        scenario: Scenario::Fold,
        faults: vec![fault],
        kills: Vec::new(),
        goal: None,
        json,
        instance: None,
        timeout: 180.0,
        scene: scene.to_path_buf(),
        no_rt: false,
        render: None,
    };
    Ok(match launch(&args, Some("demo"))? {
        Launch::Report(r) => Some(*r),
        Launch::BadInput(_) => None,
    })
}
