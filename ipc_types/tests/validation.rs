//! Validation of every message type: valid samples pass, each kind of corruption is rejected
//! with the right field, and no bit pattern makes `validate` panic.

mod common;

use common::*;
use ipc_types::capacity::*;
use ipc_types::*;
use proptest::prelude::*;

#[test]
fn samples_are_valid() {
    tag_detections().validate().unwrap();
    chair_estimate().validate().unwrap();
    joint_state(15).validate().unwrap();
    joint_command(MAX_JOINTS).validate().unwrap();
    gripper_state().validate().unwrap();
    gripper_command().validate().unwrap();
    plan_request().validate().unwrap();
    plan().validate().unwrap();
    executor_status().validate().unwrap();
    // empty messages too
    TagDetections::default().validate().unwrap();
    ChairEstimate::default().validate().unwrap();
    JointState::default().validate().unwrap();
    JointCommand::default().validate().unwrap();
    GripperState::default().validate().unwrap();
    GripperCommand::default().validate().unwrap();
    PlanRequest::default().validate().unwrap();
    Plan::new_boxed().validate().unwrap();
    ExecutorStatus::default().validate().unwrap();
}

#[test]
fn message_sizes() {
    let sizes = [
        ("TagDetections", size_of::<TagDetections>()),
        ("ChairEstimate", size_of::<ChairEstimate>()),
        ("JointCommand", size_of::<JointCommand>()),
        ("JointState", size_of::<JointState>()),
        ("GripperCommand", size_of::<GripperCommand>()),
        ("GripperState", size_of::<GripperState>()),
        ("PlanRequest", size_of::<PlanRequest>()),
        ("Plan", size_of::<Plan>()),
        ("ExecutorStatus", size_of::<ExecutorStatus>()),
    ];
    for (name, size) in sizes {
        println!("{name:>15}: {size:>9} bytes");
        if name == "Plan" {
            assert!(size < 2 << 20, "Plan is {size} bytes");
        } else {
            assert!(size <= 4096, "{name} is {size} bytes");
        }
    }
    // the layouts the docs promise (docs/IPC.md); a change here needs a SCHEMA_VERSION bump
    assert_eq!(size_of::<Header>(), 24);
    assert_eq!(size_of::<TagDetection>(), 72);
    assert_eq!(size_of::<TagDetections>(), 24 + 8 + 72 * MAX_TAGS_PER_FRAME);
    assert_eq!(size_of::<JointState>(), 24 + 8 + 16 * MAX_JOINTS);
    assert_eq!(size_of::<JointCommand>(), 24 + 8 + 24 * MAX_JOINTS);
    assert_eq!(size_of::<PlanStep>(), 32);
    assert_eq!(
        size_of::<Plan>(),
        24 + 24 + 2 * MAX_PLANNED_JOINTS + 32 * MAX_PLAN_STEPS + 8 * PLAN_ROW_LEN * MAX_PLAN_POINTS
    );
}

#[test]
fn type_names_carry_the_schema_version() {
    fn name<T: ZeroCopySend>() -> &'static str {
        // SAFETY: `type_name` only returns the static name.
        unsafe { <T as ZeroCopySend>::type_name() }
    }
    let suffix = format!(".v{SCHEMA_VERSION}");
    for n in [
        name::<TagDetections>(),
        name::<ChairEstimate>(),
        name::<JointCommand>(),
        name::<JointState>(),
        name::<GripperCommand>(),
        name::<GripperState>(),
        name::<PlanRequest>(),
        name::<Plan>(),
        name::<ExecutorStatus>(),
    ] {
        assert!(n.starts_with("msp.") && n.ends_with(&suffix), "{n}");
    }
}

#[test]
fn schema_mismatch_is_rejected() {
    let mut m = joint_state(3);
    m.header.schema_version = SCHEMA_VERSION + 1;
    assert_eq!(
        m.validate(),
        Err(MessageError::SchemaVersion {
            message: "JointState",
            found: SCHEMA_VERSION + 1,
            expected: SCHEMA_VERSION
        })
    );
    let mut r = plan_request();
    r.chair.header.schema_version = 0;
    assert!(matches!(
        r.validate(),
        Err(MessageError::SchemaVersion {
            message: "PlanRequest.chair",
            ..
        })
    ));
}

#[test]
fn non_finite_values_are_rejected_with_their_field() {
    let mut m = joint_state(5);
    m.velocities[4] = f64::INFINITY;
    let e = m.validate().unwrap_err();
    assert!(matches!(e, MessageError::NotFinite { value, .. } if value == f64::INFINITY));
    assert_eq!(e.field().to_string(), "JointState.velocities[4]");
    // unused slots are not looked at
    let mut m = joint_state(5);
    m.positions[5] = f64::NAN;
    m.validate().unwrap();

    let mut t = tag_detections();
    t.detections[1].position[2] = f64::NAN;
    assert_eq!(
        t.validate().unwrap_err().field().to_string(),
        "TagDetections.detections[1].position[2]"
    );

    let mut p = plan();
    p.points[12][PLAN_JOINTS] = f64::NAN; // chair angle column of row 12
    assert_eq!(
        p.validate().unwrap_err().field().to_string(),
        format!("Plan.points[12][{PLAN_JOINTS}]")
    );

    let mut h = executor_status();
    h.header.stamp = f64::NAN;
    assert_eq!(
        h.validate().unwrap_err().field().to_string(),
        "ExecutorStatus.header.stamp"
    );

    let mut r = plan_request();
    r.robot.positions[0] = f64::NEG_INFINITY;
    assert_eq!(
        r.validate().unwrap_err().field().to_string(),
        "PlanRequest.robot.positions[0]"
    );
}

#[test]
fn counts_above_capacity_are_rejected() {
    let mut m = joint_command(3);
    m.count = MAX_JOINTS as u32 + 1;
    assert_eq!(
        m.validate(),
        Err(MessageError::CountAboveCapacity {
            field: Field::new("JointCommand", "count"),
            count: MAX_JOINTS as u64 + 1,
            capacity: MAX_JOINTS as u64
        })
    );
    // accessors stay in bounds on an invalid message
    assert_eq!(m.positions().len(), MAX_JOINTS);

    let mut t = tag_detections();
    t.count = u32::MAX;
    assert!(matches!(
        t.validate(),
        Err(MessageError::CountAboveCapacity { .. })
    ));
    assert_eq!(t.detections().len(), MAX_TAGS_PER_FRAME);

    let mut p = plan();
    p.point_count = MAX_PLAN_POINTS as u32 + 1;
    assert!(matches!(
        p.validate(),
        Err(MessageError::CountAboveCapacity { .. })
    ));
    let mut p = plan();
    p.step_count = MAX_PLAN_STEPS as u32 + 1;
    assert!(matches!(
        p.validate(),
        Err(MessageError::CountAboveCapacity { .. })
    ));
}

#[test]
fn plan_indices_are_checked() {
    // a step's point range beyond the plan's point count
    let mut p = plan();
    let last = p.steps().len() - 1;
    p.steps[last].point_count += 1;
    let e = p.validate().unwrap_err();
    assert!(
        matches!(
            e,
            MessageError::IndexOutOfRange {
                index: 37,
                limit: 37,
                ..
            }
        ),
        "{e}"
    );
    assert!(p.step_rows(last).is_none());

    let mut p = plan();
    p.steps[0].first_point = u32::MAX;
    p.steps[0].point_count = u32::MAX;
    assert!(matches!(
        p.validate(),
        Err(MessageError::IndexOutOfRange { .. })
    ));
    assert!(p.step_rows(0).is_none());

    let mut p = plan();
    p.steps[1].point_count = 0;
    assert!(matches!(
        p.validate(),
        Err(MessageError::Inconsistent { .. })
    ));

    let mut p = plan();
    p.steps[0].arm = MAX_GRIPPERS as u8;
    assert!(matches!(
        p.validate(),
        Err(MessageError::IndexOutOfRange { .. })
    ));

    let mut p = plan();
    p.steps[1].arm = 0; // chair move must not name an arm
    assert!(matches!(
        p.validate(),
        Err(MessageError::Inconsistent { .. })
    ));

    let mut p = plan();
    p.steps[2].grasp = NO_GRASP; // release must name a grasp
    assert!(matches!(
        p.validate(),
        Err(MessageError::Inconsistent { .. })
    ));

    let mut p = plan();
    p.joint_ids[3] = MAX_JOINTS as u16;
    assert!(matches!(
        p.validate(),
        Err(MessageError::IndexOutOfRange { .. })
    ));
    let mut p = plan();
    p.joint_ids[3] = p.joint_ids[2];
    assert_eq!(
        p.validate(),
        Err(MessageError::Duplicate {
            field: Field::new("Plan", "joint_ids[]").at(3),
            value: 2
        })
    );
}

#[test]
fn codes_out_of_range_are_rejected() {
    let mut p = plan();
    p.steps[0].kind = 4;
    assert_eq!(
        p.validate(),
        Err(MessageError::InvalidCode {
            field: Field::new("Plan", "steps[].kind").at(0),
            code: 4
        })
    );
    let mut p = plan();
    p.status = 200;
    assert!(matches!(
        p.validate(),
        Err(MessageError::InvalidCode { .. })
    ));

    let mut s = executor_status();
    s.state = 6;
    assert!(matches!(
        s.validate(),
        Err(MessageError::InvalidCode { .. })
    ));
    let mut s = executor_status();
    // the first code past `StaleJointState`
    s.divergence = 7;
    assert!(matches!(
        s.validate(),
        Err(MessageError::InvalidCode { .. })
    ));
    let mut s = executor_status();
    s.step_index = 5;
    assert!(matches!(
        s.validate(),
        Err(MessageError::IndexOutOfRange { .. })
    ));
    let mut s = executor_status();
    s.timing.mean = 1.0;
    assert!(matches!(s.validate(), Err(MessageError::OutOfRange { .. })));

    let mut g = gripper_state();
    g.grippers[1].holding = 2;
    assert!(matches!(
        g.validate(),
        Err(MessageError::InvalidCode { code: 2, .. })
    ));
    let mut c = chair_estimate();
    c.stale = 7;
    assert!(matches!(
        c.validate(),
        Err(MessageError::InvalidCode { .. })
    ));
    let mut t = tag_detections();
    t.detections[0].has_weight = 3;
    assert!(matches!(
        t.validate(),
        Err(MessageError::InvalidCode { .. })
    ));
}

#[test]
fn quaternions_and_ranges() {
    let mut t = tag_detections();
    t.detections[2].orientation = [0.5, 0.5, 0.5, 0.51];
    let e = t.validate().unwrap_err();
    assert!(matches!(e, MessageError::NonUnitQuaternion { .. }), "{e}");
    assert_eq!(
        e.field().to_string(),
        "TagDetections.detections[2].orientation[]"
    );
    t.detections[2].orientation = [0.5, 0.5, 0.5, 0.5004];
    t.validate().unwrap();

    let mut c = chair_estimate();
    c.base_orientation = [0.0; 4];
    assert!(
        matches!(c.validate(), Err(MessageError::NonUnitQuaternion { norm, .. }) if norm == 0.0)
    );
    let mut c = chair_estimate();
    c.confidence = 1.5;
    assert!(matches!(c.validate(), Err(MessageError::OutOfRange { .. })));
    let mut c = chair_estimate();
    c.age = f64::INFINITY; // allowed: never measured
    c.validate().unwrap();
    c.age = f64::NAN;
    assert!(c.validate().is_err());

    let mut t = tag_detections();
    t.detections[1].weight = 0.0;
    assert!(matches!(t.validate(), Err(MessageError::OutOfRange { .. })));
}

#[test]
fn errors_display_field_and_value() {
    let mut m = joint_state(2);
    m.positions[1] = f64::NAN;
    assert_eq!(
        m.validate().unwrap_err().to_string(),
        "JointState.positions[1]: not finite (NaN)"
    );
    let mut p = plan();
    p.steps[3].kind = 9;
    assert_eq!(
        p.validate().unwrap_err().to_string(),
        "Plan.steps[3].kind: invalid code 9"
    );
}

/// Writes a NaN at every 8-byte-aligned offset of a valid message (one at a time): each
/// result is Ok (an unused slot or a non-float field) or Err, never a panic; and every float
/// that matters is caught.
fn nan_sweep<T: Message>(valid: &T) -> (usize, usize) {
    let mut msg = valid.boxed_copy();
    let (mut ok, mut err) = (0, 0);
    for off in (0..size_of::<T>()).step_by(8) {
        let saved: [u8; 8] = bytes_mut(&mut *msg)[off..off + 8].try_into().unwrap();
        bytes_mut(&mut *msg)[off..off + 8].copy_from_slice(&f64::NAN.to_ne_bytes());
        match msg.validate() {
            Ok(()) => ok += 1,
            Err(_) => err += 1,
        }
        bytes_mut(&mut *msg)[off..off + 8].copy_from_slice(&saved);
    }
    msg.validate().unwrap();
    (ok, err)
}

#[test]
fn nan_at_every_offset_never_panics() {
    let (_, e) = nan_sweep(&joint_state(15));
    // header (schema word, stamp) and 15 positions + 15 velocities; NaN's low half is 0, so
    // on the count word it reads as count 0 (valid), and any sequence number is valid
    assert_eq!(e, 2 + 30);
    nan_sweep(&tag_detections());
    nan_sweep(&chair_estimate());
    nan_sweep(&joint_command(MAX_JOINTS));
    nan_sweep(&gripper_state());
    nan_sweep(&gripper_command());
    nan_sweep(&plan_request());
    nan_sweep(&*plan());
    nan_sweep(&executor_status());
}

/// Random bytes, or a valid message with a few random bytes overwritten.
fn fuzz<T: Message>(valid: &T, seed: u64, flips: usize) {
    let mut rng = XorShift::new(seed);
    let mut msg = T::new_boxed();
    fill_random(&mut *msg, &mut rng);
    let _ = msg.validate();
    // with the right schema version, to get past the first check
    msg.header_mut().schema_version = SCHEMA_VERSION;
    msg.header_mut().stamp = 0.0;
    let _ = msg.validate();

    let mut msg = valid.boxed_copy();
    let n = size_of::<T>();
    for _ in 0..flips {
        let i = rng.below(n);
        bytes_mut(&mut *msg)[i] = rng.next_u64() as u8;
    }
    let _ = msg.validate();
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn small_messages_never_panic(seed in any::<u64>(), flips in 1usize..24) {
        fuzz(&tag_detections(), seed, flips);
        fuzz(&chair_estimate(), seed, flips);
        fuzz(&joint_state(20), seed, flips);
        fuzz(&joint_command(7), seed, flips);
        fuzz(&gripper_state(), seed, flips);
        fuzz(&gripper_command(), seed, flips);
        fuzz(&plan_request(), seed, flips);
        fuzz(&executor_status(), seed, flips);
    }

    #[test]
    fn builders_reject_what_does_not_fit(n in 0usize..80, m in 0usize..80) {
        let p = vec![0.5; n];
        let v = vec![0.0; m];
        let r = JointState::from_slice(0.0, &p, &v);
        prop_assert_eq!(r.is_ok(), n <= MAX_JOINTS && n == m);
        if let Ok(js) = r {
            prop_assert_eq!(js.positions(), &p[..]);
            prop_assert!(js.validate().is_ok());
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn plans_never_panic(seed in any::<u64>(), flips in 1usize..64) {
        let valid = plan();
        fuzz(&*valid, seed, flips);
    }
}
