//! Constructors and accessors.

mod common;

use common::*;
use ipc_types::capacity::*;
use ipc_types::*;

#[test]
fn joint_builders() {
    let js = JointState::from_slice(1.0, &[1.0, 2.0], &[3.0, 4.0]).unwrap();
    assert_eq!(js.len(), 2);
    assert_eq!(js.velocities(), &[3.0, 4.0]);
    assert_eq!(js.header.schema_version, SCHEMA_VERSION);
    assert!(matches!(
        JointState::from_slice(0.0, &[0.0; MAX_JOINTS + 1], &[0.0; MAX_JOINTS + 1]),
        Err(MessageError::CountAboveCapacity {
            count: 33,
            capacity: 32,
            ..
        })
    ));
    assert!(matches!(
        JointState::from_slice(0.0, &[0.0; 3], &[0.0; 2]),
        Err(MessageError::LengthMismatch {
            found: 2,
            expected: 3,
            ..
        })
    ));
    assert!(JointCommand::from_slices(0.0, &[0.0; 3], &[0.0; 3], &[0.0; 4]).is_err());
    let jc = joint_command(4);
    assert_eq!(jc.accelerations().len(), 4);
    assert!(GripperState::from_slice(0.0, &[GripperReading::default(); MAX_GRIPPERS + 1]).is_err());
    assert!(GripperCommand::from_slice(0.0, &[GripperSetpoint::default(); MAX_GRIPPERS]).is_ok());
    assert!(gripper_state().grippers()[0].is_holding());
}

#[test]
fn tag_frame_fills_up() {
    let mut t = TagDetections::new(0.0, 0);
    for i in 0..MAX_TAGS_PER_FRAME {
        t.push(TagDetection::new(i as u32, [0.0; 3], [1.0, 0.0, 0.0, 0.0]))
            .unwrap();
    }
    assert!(t
        .push(TagDetection::new(99, [0.0; 3], [1.0, 0.0, 0.0, 0.0]))
        .is_err());
    assert_eq!(t.detections().len(), MAX_TAGS_PER_FRAME);
    t.validate().unwrap();
    assert_eq!(tag_detections().detections()[1].weight(), Some(0.8));
    assert_eq!(tag_detections().detections()[0].weight(), None);
}

#[test]
fn plan_request_stance() {
    let r = plan_request();
    assert_eq!(r.stance(), &[3, NO_GRASP]);
    assert!(PlanRequest::new(
        0.0,
        1,
        0.0,
        joint_state(2),
        gripper_state(),
        chair_estimate(),
        &[1]
    )
    .is_err());
    assert!(ChairEstimate::default().is_stale());
}

#[test]
fn plan_builder_and_accessors() {
    let p = plan();
    assert_eq!(p.steps().len(), 4);
    assert_eq!(p.point_count, 36);
    assert_eq!(p.status(), Some(PlanStatus::Ok));
    assert_eq!(p.joint_ids().len(), PLAN_JOINTS);
    let s1 = p.steps()[1];
    assert_eq!(s1.kind(), Some(StepKind::MoveObject));
    assert_eq!(s1.arm(), None);
    assert_eq!(s1.grasp(), None);
    assert_eq!((s1.first_point, s1.point_count), (10, 20));
    let rows: Vec<&[f64]> = p.step_rows(1).unwrap().collect();
    assert_eq!(rows.len(), 20);
    assert!(rows.iter().all(|r| r.len() == PLAN_JOINTS + 1));
    assert_eq!(rows[0][PLAN_JOINTS], 1.2);
    assert!((rows[19][PLAN_JOINTS] - 0.6).abs() < 1e-12);
    assert_eq!(p.row(35).map(|r| r.len()), Some(PLAN_JOINTS + 1));
    assert!(p.row(36).is_none());
    assert!(p.step_rows(4).is_none());
    assert!(format!("{p:?}").len() < 10_000);
}

#[test]
fn plan_builder_rolls_back_on_error() {
    let mut p = plan();
    let before = p.boxed_copy();
    // wrong row width
    assert!(matches!(
        p.push_step(StepKind::MoveArm, Some(0), None, 0.0, 0.0, [vec![0.0; 3]]),
        Err(MessageError::LengthMismatch { .. })
    ));
    // NaN in a row
    let mut row = vec![0.0; PLAN_JOINTS + 1];
    row[2] = f64::NAN;
    assert!(p
        .push_step(StepKind::MoveArm, Some(0), None, 0.0, 0.0, [row])
        .is_err());
    // no rows
    assert!(p
        .push_step(
            StepKind::MoveArm,
            Some(0),
            None,
            0.0,
            0.0,
            Vec::<Vec<f64>>::new()
        )
        .is_err());
    // grasp without a grasp id, chair move with an arm
    let ok_row = vec![vec![0.0; PLAN_JOINTS + 1]];
    assert!(p
        .push_step(StepKind::Grasp, Some(0), None, 0.0, 0.0, &ok_row)
        .is_err());
    assert!(p
        .push_step(StepKind::MoveObject, Some(1), None, 0.0, 0.0, &ok_row)
        .is_err());
    assert_eq!(
        (p.step_count, p.point_count),
        (before.step_count, before.point_count)
    );
    assert_eq!(p.steps(), before.steps());
    p.validate().unwrap();

    // too many points
    let big = vec![vec![0.0; PLAN_JOINTS + 1]; MAX_PLAN_POINTS];
    assert!(matches!(
        p.push_step(StepKind::MoveArm, Some(0), None, 0.0, 0.0, &big),
        Err(MessageError::CountAboveCapacity { .. })
    ));
    assert_eq!(p.point_count, before.point_count);
    // exactly full is fine
    let rest = MAX_PLAN_POINTS - p.point_count as usize;
    p.push_step(StepKind::MoveArm, Some(0), None, 0.0, 0.0, &big[..rest])
        .unwrap();
    assert_eq!(p.point_count as usize, MAX_PLAN_POINTS);
    p.validate().unwrap();
}

#[test]
fn plan_step_limit_and_joint_ids() {
    let mut p = Plan::new_boxed();
    assert!(p.begin(1, PlanStatus::Ok, &[0, 1, 1]).is_err());
    assert!(p.begin(1, PlanStatus::Ok, &[0, 40]).is_err());
    assert!(p
        .begin(1, PlanStatus::Ok, &[0; MAX_PLANNED_JOINTS + 1])
        .is_err());
    p.begin(1, PlanStatus::Ok, &[4, 2]).unwrap();
    for _ in 0..MAX_PLAN_STEPS {
        p.push_step(StepKind::Release, Some(1), Some(0), 0.0, 0.0, [[0.0; 3]])
            .unwrap();
    }
    assert!(matches!(
        p.push_step(StepKind::Release, Some(1), Some(0), 0.0, 0.0, [[0.0; 3]]),
        Err(MessageError::CountAboveCapacity { .. })
    ));
    p.validate().unwrap();
    // begin() resets in place
    p.begin(2, PlanStatus::Infeasible, &[]).unwrap();
    assert_eq!(p.steps().len(), 0);
    p.validate().unwrap();
}

#[test]
fn reset_returns_to_empty() {
    let mut m = joint_state(4);
    m.reset();
    assert_eq!(m, JointState::default());
    let mut p = plan();
    p.reset();
    assert!(*p == *Plan::new_boxed());
}

#[test]
fn a_grasp_step_states_its_approach_and_only_a_grasp_step_may() {
    // the sample plan: grasp (10 rows), chair move, release, arm move
    let mut p = plan();
    assert_eq!(
        p.steps()[0].approach_start(),
        None,
        "not stated by push_step"
    );
    p.set_approach(0, 4).unwrap();
    assert_eq!(p.steps()[0].approach_points, 4);
    assert_eq!(p.steps()[0].approach_start(), Some(6));
    p.validate().unwrap();
    // the whole step is an approach (no transfer before it)
    p.set_approach(0, 10).unwrap();
    assert_eq!(p.steps()[0].approach_start(), Some(0));
    // refused, the step left as it was: fewer than 2 rows, more than the step's, other kinds
    for (s, points) in [(0, 1), (0, 11), (1, 3), (2, 1), (3, 2), (4, 2)] {
        assert!(p.set_approach(s, points).is_err(), "step {s}, {points}");
    }
    assert_eq!(p.steps()[0].approach_points, 10);
    assert_eq!(p.steps()[3].approach_points, 0);
    // a received plan with an approach on a chair move is refused, naming the field
    let mut bad = p.boxed_copy();
    bad.steps[1].approach_points = 3;
    let e = bad.validate().unwrap_err();
    assert!(e.to_string().contains("steps[1].approach_points"), "{e}");
    let mut long = p.boxed_copy();
    long.steps[0].approach_points = 11;
    assert!(long.validate().is_err());
    assert_eq!(long.steps()[0].approach_start(), None);
}
