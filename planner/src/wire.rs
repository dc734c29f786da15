//! The planner's [`Plan`] converted to the wire [`ipc_types::Plan`], the only plan type the
//! executor consumes.
//!
//! Where it sits: the planner answers a plan request with a [`Plan`] (names, `Vec` rows); the
//! executor reads fixed-capacity messages. This module writes one into the other in place
//! (into a loaned sample or a boxed message), mapping joint names to their index in the robot
//! model's joint vector (the `JointState` order), and answers a typed [`WireError::TooLarge`]
//! when the plan does not fit the capacities of `ipc_types::capacity`.

use ipc_types::capacity::{MAX_PLANNED_JOINTS, MAX_PLAN_POINTS, MAX_PLAN_STEPS};
use ipc_types::{Message, MessageError, PlanStatus};
use model::RobotModel;

use crate::plan::{Plan, StepKind};

/// What does not fit a wire plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Capacity {
    /// Planned joints per row ([`MAX_PLANNED_JOINTS`]).
    Joints,
    /// Steps ([`MAX_PLAN_STEPS`]).
    Steps,
    /// Path rows summed over all steps ([`MAX_PLAN_POINTS`]).
    Points,
}

impl std::fmt::Display for Capacity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Capacity::Joints => "planned joints",
            Capacity::Steps => "steps",
            Capacity::Points => "path points",
        })
    }
}

/// Why a plan could not be written as a wire plan.
#[derive(Debug, thiserror::Error)]
pub enum WireError {
    /// The plan has more of something than the message can carry (the planner answers
    /// [`PlanStatus::TooLarge`]).
    #[error("the plan has {count} {what}, the wire plan carries at most {capacity}")]
    TooLarge {
        /// What overflows.
        what: Capacity,
        /// How many the plan has.
        count: usize,
        /// The capacity.
        capacity: usize,
    },
    /// A planned joint is not a variable of the robot model.
    #[error("planned joint `{0}` is not a joint variable of the robot model")]
    UnknownJoint(String),
    /// The wire plan carries exactly one object variable (the chair angle).
    #[error("the plan has {0} object variables, the wire plan carries exactly one")]
    ObjectVariables(usize),
    /// A step's gripper index does not fit the message's `u8` code.
    #[error("step {step}: gripper index {gripper} does not fit a wire plan")]
    Gripper {
        /// The step.
        step: usize,
        /// Its gripper index.
        gripper: usize,
    },
    /// A step lacks what its kind needs (a gripper, a grasp id, an object state).
    #[error("step {step}: {what}")]
    Step {
        /// The step.
        step: usize,
        /// What is missing.
        what: &'static str,
    },
    /// The message rejected the content (a row of the wrong width, a NaN, ...).
    #[error("wire plan: {0}")]
    Message(#[from] MessageError),
}

fn wire_kind(kind: StepKind) -> ipc_types::StepKind {
    match kind {
        StepKind::Grasp => ipc_types::StepKind::Grasp,
        StepKind::Release => ipc_types::StepKind::Release,
        StepKind::MoveArm => ipc_types::StepKind::MoveArm,
        StepKind::MoveObject => ipc_types::StepKind::MoveObject,
    }
}

/// Checks that `plan` fits the wire capacities, before anything is written.
fn check_fits(plan: &Plan) -> Result<(), WireError> {
    let too_large = |what, count, capacity| {
        if count > capacity {
            Err(WireError::TooLarge {
                what,
                count,
                capacity,
            })
        } else {
            Ok(())
        }
    };
    too_large(
        Capacity::Joints,
        plan.robot_joints.len(),
        MAX_PLANNED_JOINTS,
    )?;
    too_large(Capacity::Steps, plan.steps.len(), MAX_PLAN_STEPS)?;
    let points: usize = plan.steps.iter().map(|s| s.path.len()).sum();
    too_large(Capacity::Points, points, MAX_PLAN_POINTS)?;
    if plan.object_joints.len() != 1 {
        return Err(WireError::ObjectVariables(plan.object_joints.len()));
    }
    Ok(())
}

/// Writes `plan` into `out` (a loaned sample or a boxed message) as the answer to request
/// `request_id`, with status [`PlanStatus::Ok`]. Joint ids are the planned joints' indices in
/// `robot`'s joint vector. On error `out` holds no usable plan (answer with a status instead).
pub fn write_wire(
    plan: &Plan,
    robot: &RobotModel,
    request_id: u64,
    out: &mut ipc_types::Plan,
) -> Result<(), WireError> {
    check_fits(plan)?;
    let mut ids = [0u16; MAX_PLANNED_JOINTS];
    for (id, name) in ids.iter_mut().zip(&plan.robot_joints) {
        let v = robot
            .variable_index(name)
            .map_err(|_| WireError::UnknownJoint(name.clone()))?;
        // a model variable index below MAX_JOINTS is checked by `begin`; larger ones do not
        // fit a u16 only for absurd models, which `begin` then rejects by value
        *id = u16::try_from(v).unwrap_or(u16::MAX);
    }
    out.begin(request_id, PlanStatus::Ok, &ids[..plan.robot_joints.len()])?;
    for (s, step) in plan.steps.iter().enumerate() {
        let kind = wire_kind(step.kind);
        let arm = match step.gripper {
            Some(g) => Some(u8::try_from(g).map_err(|_| WireError::Gripper {
                step: s,
                gripper: g,
            })?),
            None => None,
        };
        if kind.uses_one_arm() && arm.is_none() {
            return Err(WireError::Step {
                step: s,
                what: "a one-arm step names no gripper",
            });
        }
        let grasp = if kind.names_grasp() {
            Some(step.grasp_id.ok_or(WireError::Step {
                step: s,
                what: "a grasp or release step names no grasp id",
            })?)
        } else {
            None
        };
        let (Some(&from), Some(&to)) = (step.object_from.first(), step.object_to.first()) else {
            return Err(WireError::Step {
                step: s,
                what: "the step has no object state",
            });
        };
        let index = out.push_step(
            kind,
            if kind.uses_one_arm() { arm } else { None },
            grasp,
            from,
            to,
            step.path.iter(),
        )?;
        // a grasp's approach, so that an arm whose grasp closed on nothing backs off along it
        let approach = step
            .approach_row()
            .and_then(|j| u16::try_from(step.path.len() - j).ok());
        if let Some(points) = approach.filter(|p| *p >= 2) {
            out.set_approach(index, points)?;
        }
    }
    Ok(())
}

/// [`write_wire`] into a new boxed message (about 1 MiB: never put one on the stack).
pub fn to_wire(
    plan: &Plan,
    robot: &RobotModel,
    request_id: u64,
) -> Result<Box<ipc_types::Plan>, WireError> {
    let mut out = ipc_types::Plan::new_boxed();
    write_wire(plan, robot, request_id, &mut out)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::PlanStep;

    fn robot() -> RobotModel {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/pr2.urdf");
        RobotModel::from_urdf_file(&path).expect("the project's PR2 loads")
    }

    fn arm_joints(robot: &RobotModel, n: usize) -> Vec<String> {
        robot.variables()[..n]
            .iter()
            .map(|v| v.name.clone())
            .collect()
    }

    fn step(kind: StepKind, rows: Vec<Vec<f64>>, gripper: Option<usize>) -> PlanStep {
        let first = *rows[0].last().unwrap();
        let last = *rows[rows.len() - 1].last().unwrap();
        PlanStep {
            kind,
            gripper,
            arm: gripper.map(|g| format!("g{g}")),
            grasp: None,
            grasp_id: matches!(kind, StepKind::Grasp | StepKind::Release).then_some(3),
            object_from: vec![first],
            object_to: vec![last],
            path: rows,
        }
    }

    fn plan(robot: &RobotModel, joints: usize, steps: Vec<PlanStep>) -> Plan {
        Plan {
            robot_joints: arm_joints(robot, joints),
            object_joints: vec!["seat_joint".into()],
            grippers: vec!["g0".into(), "g1".into()],
            start_robot: vec![0.0; joints],
            start_object: vec![0.0],
            steps,
        }
    }

    fn rows(n: usize, width: usize, chair: impl Fn(usize) -> f64) -> Vec<Vec<f64>> {
        (0..n)
            .map(|r| {
                let mut row: Vec<f64> = (0..width).map(|j| (r * 31 + j) as f64 * 1e-3).collect();
                row.push(chair(r));
                row
            })
            .collect()
    }

    #[test]
    fn round_trip_keeps_every_value_and_code() {
        let robot = robot();
        let p = plan(
            &robot,
            4,
            vec![
                step(StepKind::Grasp, rows(5, 4, |_| 0.0), Some(1)),
                step(StepKind::MoveObject, rows(7, 4, |r| r as f64 * 0.1), None),
                step(StepKind::Release, rows(2, 4, |_| 0.6), Some(0)),
                step(StepKind::MoveArm, rows(3, 4, |_| 0.6), Some(0)),
            ],
        );
        let w = to_wire(&p, &robot, 42).unwrap();
        w.validate().unwrap();
        assert_eq!(w.request_id, 42);
        assert_eq!(w.status(), Some(PlanStatus::Ok));
        for (id, name) in w.joint_ids().iter().zip(&p.robot_joints) {
            assert_eq!(robot.variables()[*id as usize].name, *name);
        }
        assert_eq!(w.steps().len(), p.steps.len());
        for (s, (ws, ps)) in w.steps().iter().zip(&p.steps).enumerate() {
            assert_eq!(ws.kind(), Some(wire_kind(ps.kind)));
            assert_eq!(ws.arm().map(usize::from), ps.gripper);
            assert_eq!(ws.grasp(), ps.grasp_id);
            assert_eq!(ws.chair_from, ps.object_from[0]);
            assert_eq!(ws.chair_to, ps.object_to[0]);
            let got: Vec<Vec<f64>> = w.step_rows(s).unwrap().map(|r| r.to_vec()).collect();
            assert_eq!(got, ps.path, "rows of step {s} differ");
        }
    }

    #[test]
    fn too_many_points_steps_or_joints_is_a_typed_error() {
        let robot = robot();
        let big = plan(
            &robot,
            2,
            vec![
                step(
                    StepKind::MoveArm,
                    rows(MAX_PLAN_POINTS - 1, 2, |_| 0.0),
                    Some(0),
                ),
                step(StepKind::MoveArm, rows(2, 2, |_| 0.0), Some(0)),
            ],
        );
        match to_wire(&big, &robot, 1) {
            Err(WireError::TooLarge {
                what: Capacity::Points,
                count,
                capacity,
            }) => assert_eq!((count, capacity), (MAX_PLAN_POINTS + 1, MAX_PLAN_POINTS)),
            other => panic!("expected TooLarge points, got {other:?}"),
        }
        // exactly at capacity fits
        let full = plan(
            &robot,
            2,
            vec![step(
                StepKind::MoveArm,
                rows(MAX_PLAN_POINTS, 2, |_| 0.0),
                Some(0),
            )],
        );
        assert_eq!(
            to_wire(&full, &robot, 1).unwrap().point_count as usize,
            MAX_PLAN_POINTS
        );
        let many = plan(
            &robot,
            2,
            (0..=MAX_PLAN_STEPS)
                .map(|_| step(StepKind::MoveArm, rows(1, 2, |_| 0.0), Some(0)))
                .collect(),
        );
        assert!(matches!(
            to_wire(&many, &robot, 1),
            Err(WireError::TooLarge {
                what: Capacity::Steps,
                ..
            })
        ));
        let mut wide = plan(&robot, 2, vec![]);
        wide.robot_joints = (0..=MAX_PLANNED_JOINTS).map(|i| format!("j{i}")).collect();
        assert!(matches!(
            to_wire(&wide, &robot, 1),
            Err(WireError::TooLarge {
                what: Capacity::Joints,
                ..
            })
        ));
    }

    #[test]
    fn unknown_joints_and_bad_rows_are_named() {
        let robot = robot();
        let mut p = plan(
            &robot,
            2,
            vec![step(StepKind::MoveArm, rows(2, 2, |_| 0.0), Some(0))],
        );
        p.robot_joints[1] = "no_such_joint".into();
        assert!(matches!(
            to_wire(&p, &robot, 1),
            Err(WireError::UnknownJoint(n)) if n == "no_such_joint"
        ));
        let mut p = plan(
            &robot,
            2,
            vec![step(StepKind::MoveArm, rows(2, 2, |_| 0.0), Some(0))],
        );
        p.steps[0].path[1].push(0.0);
        assert!(matches!(to_wire(&p, &robot, 1), Err(WireError::Message(_))));
        let mut p = plan(
            &robot,
            2,
            vec![step(StepKind::MoveArm, rows(2, 2, |_| 0.0), Some(0))],
        );
        p.steps[0].path[0][0] = f64::NAN;
        assert!(matches!(to_wire(&p, &robot, 1), Err(WireError::Message(_))));
        let mut p = plan(&robot, 2, vec![]);
        p.object_joints.push("other".into());
        assert!(matches!(
            to_wire(&p, &robot, 1),
            Err(WireError::ObjectVariables(2))
        ));
    }

    #[test]
    fn the_wire_plan_has_the_size_ipc_md_states() {
        // docs/IPC.md: the Plan is ~1.03 MiB; writing it in place needs no second copy.
        assert_eq!(std::mem::size_of::<ipc_types::Plan>(), 1_083_504);
    }
}
