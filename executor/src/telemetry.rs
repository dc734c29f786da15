//! Telemetry out of the real-time loop: the cycle pushes fixed-size [`Record`]s into a
//! lock-free bounded queue (crossbeam `ArrayQueue`, allocated at start-up; a full queue drops
//! the record and counts it, the loop never blocks), and a non-real-time thread ([`Drain`])
//! pops them and hands them to a sink (a log, a file, a test's collector).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam::queue::ArrayQueue;
use ipc_types::capacity::MAX_GRIPPERS;

use crate::machine::{Reason, State};

/// One cycle's figures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleRecord {
    /// Cycle number.
    pub cycle: u64,
    /// State after the cycle.
    pub state: State,
    /// Largest |measured - commanded| joint error this cycle.
    pub tracking_error: f64,
    /// |chair estimate - expected angle| (0 without a fresh estimate).
    pub chair_error: f64,
    /// Chair angle the command holds the chair at (the plan's expected angle).
    pub chair_angle: f64,
    /// Per gripper: distance of its tool frame from the grasp point it holds (m; 0 when free
    /// or without a closure model).
    pub closure_error: [f64; MAX_GRIPPERS],
}

/// A state change, with its reason and cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// Cycle number.
    pub cycle: u64,
    /// State before.
    pub from: State,
    /// State after.
    pub to: State,
    /// Why.
    pub reason: Reason,
}

/// The end of a plan step, with its parameterised and its executed duration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepEnd {
    /// Cycle number of the cycle that ended the step.
    pub cycle: u64,
    /// The step.
    pub step: u32,
    /// Its duration as parameterised (motion and gripper settle, s).
    pub planned_s: f64,
    /// Time from its first cycle to the cycle that ended it (s).
    pub executed_s: f64,
}

/// What the loop reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Record {
    /// Every cycle.
    Cycle(CycleRecord),
    /// Every state change.
    Transition(Transition),
    /// Every finished step.
    StepEnd(StepEnd),
}

/// The queue between the loop and the drain.
pub type TelemetryQueue = Arc<ArrayQueue<Record>>;

/// A new queue of `capacity` records (the only allocation of the telemetry path).
pub fn queue(capacity: usize) -> TelemetryQueue {
    Arc::new(ArrayQueue::new(capacity.max(1)))
}

/// A thread that empties the queue into a sink until stopped.
#[derive(Debug)]
pub struct Drain {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

impl Drain {
    /// Starts draining `queue` into `sink` every `poll`.
    pub fn spawn(
        queue: TelemetryQueue,
        poll: Duration,
        mut sink: impl FnMut(Record) + Send + 'static,
    ) -> std::io::Result<Drain> {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = std::thread::Builder::new()
            .name("executor-telemetry".into())
            .spawn(move || loop {
                let stopping = flag.load(Ordering::Acquire);
                while let Some(r) = queue.pop() {
                    sink(r);
                }
                if stopping {
                    break;
                }
                std::thread::sleep(poll);
            })?;
        Ok(Drain {
            stop,
            handle: Some(handle),
        })
    }

    /// Stops the thread after it has drained what is queued.
    pub fn stop(mut self) {
        self.finish();
    }

    fn finish(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(h) = self.handle.take() {
            // a panicking sink is the sink's problem; the loop is unaffected
            let _ = h.join();
        }
    }
}

impl Drop for Drain {
    fn drop(&mut self) {
        self.finish();
    }
}
