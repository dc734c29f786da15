//! Shared test helpers: valid sample messages, random bytes, unique instance prefixes.
#![allow(dead_code)]

use std::sync::atomic::{AtomicU32, Ordering};

use ipc_types::*;

/// A prefix unique to this process and call, so parallel tests (and repeated runs) never
/// share a service.
pub fn unique_prefix(test: &str) -> String {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    format!("ipc_types_test/{}_{n}_{test}", std::process::id())
}

/// xorshift64*, deterministic from a seed.
pub struct XorShift(u64);

impl XorShift {
    pub fn new(seed: u64) -> Self {
        Self(seed ^ 0x9E37_79B9_7F4A_7C15 | 1)
    }
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

/// The message's bytes, for corruption tests (`Message` types are `bytemuck::Pod`: no
/// padding, any bit pattern valid).
pub fn bytes_mut<T: Message>(msg: &mut T) -> &mut [u8] {
    bytemuck::bytes_of_mut(msg)
}

pub fn fill_random<T: Message>(msg: &mut T, rng: &mut XorShift) {
    for b in bytes_mut(msg) {
        *b = rng.next_u64() as u8;
    }
}

pub fn tag_detections() -> TagDetections {
    let s = std::f64::consts::FRAC_1_SQRT_2;
    TagDetections::from_slice(
        1.25,
        0,
        &[
            TagDetection::new(3, [0.1, -0.2, 1.5], [1.0, 0.0, 0.0, 0.0]),
            TagDetection::new(7, [0.3, 0.0, 1.4], [s, 0.0, s, 0.0]).with_weight(0.8),
            TagDetection::new(11, [-0.2, 0.1, 1.6], [0.5, 0.5, 0.5, 0.5]).with_weight(2.0),
        ],
    )
    .unwrap()
}

pub fn chair_estimate() -> ChairEstimate {
    ChairEstimate {
        header: Header::new(1.3),
        base_position: [0.8, 0.0, 0.0],
        base_orientation: [0.0, 0.0, 0.0, 1.0],
        angle: 1.2,
        angle_rate: -0.05,
        angle_std: 0.01,
        residual: 0.002,
        confidence: 0.9,
        age: 0.03,
        flags: 0,
        tags_used: 5,
        tags_rejected: 1,
        stale: 0,
        reserved: [0; 3],
    }
}

pub fn joint_state(n: usize) -> JointState {
    let p: Vec<f64> = (0..n).map(|i| 0.1 * i as f64).collect();
    let v: Vec<f64> = (0..n).map(|i| -0.01 * i as f64).collect();
    JointState::from_slice(2.0, &p, &v).unwrap()
}

pub fn joint_command(n: usize) -> JointCommand {
    let p: Vec<f64> = (0..n).map(|i| 0.2 * i as f64).collect();
    let v: Vec<f64> = (0..n).map(|i| 0.02 * i as f64).collect();
    let a: Vec<f64> = (0..n).map(|i| -0.3 * i as f64).collect();
    JointCommand::from_slices(2.001, &p, &v, &a).unwrap()
}

pub fn gripper_state() -> GripperState {
    GripperState::from_slice(
        2.0,
        &[
            GripperReading {
                opening: 0.0,
                effort: 20.0,
                holding: 1,
                reserved: [0; 7],
            },
            GripperReading {
                opening: 0.08,
                effort: 0.0,
                holding: 0,
                reserved: [0; 7],
            },
        ],
    )
    .unwrap()
}

pub fn gripper_command() -> GripperCommand {
    GripperCommand::from_slice(
        2.0,
        &[
            GripperSetpoint {
                opening: 0.0,
                max_effort: 40.0,
            },
            GripperSetpoint {
                opening: 0.09,
                max_effort: 10.0,
            },
        ],
    )
    .unwrap()
}

pub fn plan_request() -> PlanRequest {
    PlanRequest::new(
        2.5,
        42,
        0.0,
        joint_state(15),
        gripper_state(),
        chair_estimate(),
        &[3, NO_GRASP],
    )
    .unwrap()
}

pub const PLAN_JOINTS: usize = 15;

fn rows(n: usize, chair_from: f64, chair_to: f64, phase: f64) -> Vec<Vec<f64>> {
    (0..n)
        .map(|r| {
            let t = if n > 1 {
                r as f64 / (n - 1) as f64
            } else {
                0.0
            };
            let mut row: Vec<f64> = (0..PLAN_JOINTS)
                .map(|j| phase + 0.01 * j as f64 * t)
                .collect();
            row.push(chair_from + (chair_to - chair_from) * t);
            row
        })
        .collect()
}

/// A four-step plan: grasp, chair move, release, arm move.
pub fn plan() -> Box<Plan> {
    let mut p = Plan::new_boxed();
    p.header.stamp = 3.0;
    let ids: Vec<u16> = (0..PLAN_JOINTS as u16).collect();
    p.begin(42, PlanStatus::Ok, &ids).unwrap();
    p.push_step(
        StepKind::Grasp,
        Some(0),
        Some(3),
        1.2,
        1.2,
        rows(10, 1.2, 1.2, 0.0),
    )
    .unwrap();
    p.push_step(
        StepKind::MoveObject,
        None,
        None,
        1.2,
        0.6,
        rows(20, 1.2, 0.6, 1.0),
    )
    .unwrap();
    p.push_step(
        StepKind::Release,
        Some(0),
        Some(3),
        0.6,
        0.6,
        rows(1, 0.6, 0.6, 2.0),
    )
    .unwrap();
    p.push_step(
        StepKind::MoveArm,
        Some(1),
        None,
        0.6,
        0.6,
        rows(5, 0.6, 0.6, 3.0),
    )
    .unwrap();
    p
}

pub fn executor_status() -> ExecutorStatus {
    ExecutorStatus {
        header: Header::new(4.0),
        plan_request_id: 42,
        progress: 0.25,
        tracking_error: 0.003,
        chair_error: 0.01,
        timing: CycleStats {
            period: 0.001,
            min: 0.0001,
            mean: 0.0002,
            max: 0.0009,
            cycles: 1000,
            overruns: 0,
        },
        step_index: 1,
        step_count: 4,
        plans_requested: 1,
        state: ExecutorState::Executing as u8,
        divergence: DivergenceKind::None as u8,
        reserved: [0; 2],
    }
}
