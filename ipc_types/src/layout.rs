//! The byte layout of every message and of every struct inside one, and the settings of every
//! service, as data: what a client in another language (Python with `ctypes`, C, C++) needs
//! to mirror the types without reading the Rust source.
//!
//! `docs/IPC.md` carries these tables as [`markdown`] renders them; a test compares the two so
//! the doc cannot go stale (`cargo run -p ipc_types --example layout -- --write docs/IPC.md`
//! rewrites it). The field lists are written here by name only: offsets come from
//! [`core::mem::offset_of!`], sizes and type names from the fields' real types, and a test
//! checks that the fields of each type tile it exactly (the types have no padding, see
//! [`crate::Message`]), so a field missing here or listed out of order fails it.

use core::mem::{align_of, offset_of, size_of};

use crate::capacity::{
    MAX_GRIPPERS, MAX_JOINTS, MAX_PLANNED_JOINTS, MAX_PLAN_POINTS, MAX_PLAN_STEPS,
    MAX_TAGS_PER_FRAME, PLAN_ROW_LEN,
};
use crate::message::{Header, SCHEMA_VERSION};
use crate::names::{Topic, MAX_INSTANCE_PREFIX_LEN, SAMPLE_SENT_EVENT_ID};
use crate::plan::{Plan, PlanRequest, PlanStatus, PlanStep, StepKind, NO_ARM, NO_GRASP};
use crate::robot::{
    GripperCommand, GripperReading, GripperSetpoint, GripperState, JointCommand, JointState,
};
use crate::sensing::{ChairEstimate, TagDetection, TagDetections};
use crate::status::{CycleStats, DivergenceKind, ExecutorState, ExecutorStatus};

/// One field of a [`TypeLayout`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldLayout {
    /// The field's name.
    pub name: &'static str,
    /// Its type in Rust syntax without module paths: `u32`, `[f64; 32]`, `Header`,
    /// `[TagDetection; 32]`, `[[f64; 33]; 4096]`.
    pub type_name: String,
    /// Byte offset from the start of the enclosing type.
    pub offset: usize,
    /// Size in bytes.
    pub size: usize,
}

/// The layout of one `#[repr(C)]` type of the schema.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TypeLayout {
    /// The Rust type name (`JointState`).
    pub name: &'static str,
    /// The name iceoryx2 compares when a port connects: `msp.<name>.v<SCHEMA_VERSION>`. A
    /// client's payload type must report exactly this name (and this size and alignment).
    pub iceoryx2_type_name: String,
    /// `size_of`, bytes.
    pub size: usize,
    /// `align_of`, bytes.
    pub align: usize,
    /// The fields in memory order.
    pub fields: Vec<FieldLayout>,
}

/// The publish-subscribe and event settings of one topic's services.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceLayout {
    /// The topic.
    pub topic: Topic,
    /// The payload type's name.
    pub payload: &'static str,
}

/// `core::any::type_name` without module paths: `ipc_types::message::Header` → `Header`.
fn short_type_name(full: &str) -> String {
    let mut out = String::with_capacity(full.len());
    let mut ident_start = 0;
    let mut chars = full.chars().peekable();
    while let Some(c) = chars.next() {
        if c == ':' && chars.peek() == Some(&':') {
            chars.next();
            out.truncate(ident_start); // drop the path segment before `::`
        } else {
            out.push(c);
            if !(c.is_alphanumeric() || c == '_') {
                ident_start = out.len();
            }
        }
    }
    out
}

/// A field's layout; `_get` only carries the field's type (`|m: &T| &m.field`).
fn field<T, F>(name: &'static str, offset: usize, _get: fn(&T) -> &F) -> FieldLayout {
    FieldLayout {
        name,
        type_name: short_type_name(core::any::type_name::<F>()),
        offset,
        size: size_of::<F>(),
    }
}

/// The [`TypeLayout`] of `$ty` with the named fields, in memory order.
macro_rules! type_layout {
    ($ty:ident { $($field:ident),+ $(,)? }) => {
        TypeLayout {
            name: stringify!($ty),
            iceoryx2_type_name: format!("msp.{}.v{}", stringify!($ty), SCHEMA_VERSION),
            size: size_of::<$ty>(),
            align: align_of::<$ty>(),
            fields: vec![$(
                field::<$ty, _>(stringify!($field), offset_of!($ty, $field), |m: &$ty| &m.$field)
            ),+],
        }
    };
}

/// The messages, one per [`Topic`] in [`Topic::ALL`] order, then the structs inside them.
pub fn layouts() -> Vec<TypeLayout> {
    vec![
        type_layout!(TagDetections {
            header,
            camera_id,
            count,
            detections
        }),
        type_layout!(ChairEstimate {
            header,
            base_position,
            base_orientation,
            angle,
            angle_rate,
            angle_std,
            residual,
            confidence,
            age,
            flags,
            tags_used,
            tags_rejected,
            stale,
            reserved
        }),
        type_layout!(JointCommand {
            header,
            count,
            reserved,
            positions,
            velocities,
            accelerations
        }),
        type_layout!(JointState {
            header,
            count,
            reserved,
            positions,
            velocities
        }),
        type_layout!(GripperCommand {
            header,
            count,
            reserved,
            grippers
        }),
        type_layout!(GripperState {
            header,
            count,
            reserved,
            grippers
        }),
        type_layout!(PlanRequest {
            header,
            request_id,
            goal_angle,
            robot,
            grippers,
            chair,
            stance
        }),
        type_layout!(Plan {
            header,
            request_id,
            status,
            reserved,
            step_count,
            point_count,
            joint_count,
            joint_ids,
            steps,
            points
        }),
        type_layout!(ExecutorStatus {
            header,
            plan_request_id,
            progress,
            tracking_error,
            chair_error,
            timing,
            step_index,
            step_count,
            plans_requested,
            state,
            divergence,
            reserved
        }),
        type_layout!(Header {
            schema_version,
            reserved,
            sequence,
            stamp
        }),
        type_layout!(TagDetection {
            tag_id,
            has_weight,
            reserved,
            position,
            orientation,
            weight
        }),
        type_layout!(GripperSetpoint {
            opening,
            max_effort
        }),
        type_layout!(GripperReading {
            opening,
            effort,
            holding,
            reserved
        }),
        type_layout!(PlanStep {
            kind,
            arm,
            approach_points,
            grasp,
            first_point,
            point_count,
            chair_from,
            chair_to
        }),
        type_layout!(CycleStats {
            period,
            min,
            mean,
            max,
            cycles,
            overruns
        }),
    ]
}

/// The payload type of each topic, in [`Topic::ALL`] order.
pub fn services() -> Vec<ServiceLayout> {
    Topic::ALL
        .iter()
        .map(|&topic| ServiceLayout {
            topic,
            payload: topic_payload(topic),
        })
        .collect()
}

fn topic_payload(topic: Topic) -> &'static str {
    use crate::Message;
    match topic {
        Topic::TagDetections => TagDetections::NAME,
        Topic::ChairEstimate => ChairEstimate::NAME,
        Topic::JointCommand => JointCommand::NAME,
        Topic::JointState => JointState::NAME,
        Topic::GripperCommand => GripperCommand::NAME,
        Topic::GripperState => GripperState::NAME,
        Topic::PlanRequest => PlanRequest::NAME,
        Topic::Plan => Plan::NAME,
        Topic::ExecutorStatus => ExecutorStatus::NAME,
    }
}

/// `1083504` → `1 083 504`.
fn grouped(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(' ');
        }
        out.push(c);
    }
    out
}

/// The tables `docs/IPC.md` carries between its `BEGIN GENERATED` and `END GENERATED` lines:
/// constants, code enums, services and their settings, and every type's fields with types,
/// offsets and sizes.
pub fn markdown() -> String {
    let mut s = String::new();
    let mut line = |text: String| {
        s.push_str(&text);
        s.push('\n');
    };
    line("### Constants".into());
    line(String::new());
    line("| name | value |".into());
    line("| --- | ---: |".into());
    for (name, value) in [
        ("SCHEMA_VERSION", SCHEMA_VERSION as usize),
        ("MAX_JOINTS", MAX_JOINTS),
        ("MAX_TAGS_PER_FRAME", MAX_TAGS_PER_FRAME),
        ("MAX_GRIPPERS", MAX_GRIPPERS),
        ("MAX_PLAN_STEPS", MAX_PLAN_STEPS),
        ("MAX_PLAN_POINTS", MAX_PLAN_POINTS),
        ("MAX_PLANNED_JOINTS", MAX_PLANNED_JOINTS),
        ("PLAN_ROW_LEN", PLAN_ROW_LEN),
        ("MAX_INSTANCE_PREFIX_LEN", MAX_INSTANCE_PREFIX_LEN),
        ("NO_GRASP (u32)", NO_GRASP as usize),
        ("NO_ARM (u8)", NO_ARM as usize),
        ("SAMPLE_SENT_EVENT_ID", SAMPLE_SENT_EVENT_ID),
    ] {
        line(format!("| `{name}` | {value} |"));
    }
    line(String::new());

    line("### Codes".into());
    line(String::new());
    line("| field | code | meaning |".into());
    line("| --- | ---: | --- |".into());
    let mut codes = |field: &str, names: Vec<(u8, String)>| {
        for (code, name) in names {
            line(format!("| {field} | {code} | `{name}` |"));
        }
    };
    codes(
        "`PlanStep.kind` (`StepKind`)",
        StepKind::ALL
            .iter()
            .map(|k| (k.code(), format!("{k:?}")))
            .collect(),
    );
    codes(
        "`Plan.status` (`PlanStatus`)",
        PlanStatus::ALL
            .iter()
            .map(|k| (k.code(), format!("{k:?}")))
            .collect(),
    );
    codes(
        "`ExecutorStatus.state` (`ExecutorState`)",
        ExecutorState::ALL
            .iter()
            .map(|k| (k.code(), format!("{k:?}")))
            .collect(),
    );
    codes(
        "`ExecutorStatus.divergence` (`DivergenceKind`)",
        DivergenceKind::ALL
            .iter()
            .map(|k| (k.code(), format!("{k:?}")))
            .collect(),
    );
    line(String::new());

    line("### Services".into());
    line(String::new());
    line(
        "Publish-subscribe service `{prefix}<suffix>`, event service `{prefix}<suffix>/event` \
         beside it. iceoryx2 defaults for everything not listed (safe overflow on: a full \
         subscriber queue drops its oldest sample)."
            .into(),
    );
    line(String::new());
    line(
        "| suffix | payload | publishers | subscribers | buffer | borrowed | history | \
         event notifiers | event listeners | max event id |"
            .into(),
    );
    line("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |".into());
    for svc in services() {
        let q = svc.topic.qos();
        let e = svc.topic.event_qos();
        line(format!(
            "| `{}` | `{}` | {} | {} | {} | {} | {} | {} | {} | {} |",
            svc.topic.suffix(),
            svc.payload,
            q.max_publishers,
            q.max_subscribers,
            q.subscriber_max_buffer_size,
            q.subscriber_max_borrowed_samples,
            q.history_size,
            e.max_notifiers,
            e.max_listeners,
            e.event_id_max_value,
        ));
    }
    line(String::new());

    line("### Layouts".into());
    line(String::new());
    line(
        "Little-endian (x86-64, aarch64), `#[repr(C)]`, no implicit padding: each table's \
         fields tile the type exactly. The messages come first, in service order, then the \
         structs inside them."
            .into(),
    );
    for t in layouts() {
        line(String::new());
        line(format!(
            "#### `{}`: iceoryx2 type name `{}`, {} bytes, alignment {}",
            t.name,
            t.iceoryx2_type_name,
            grouped(t.size),
            t.align
        ));
        line(String::new());
        line("| offset | size | field | type |".into());
        line("| ---: | ---: | --- | --- |".into());
        for f in &t.fields {
            line(format!(
                "| {} | {} | `{}` | `{}` |",
                grouped(f.offset),
                grouped(f.size),
                f.name,
                f.type_name
            ));
        }
    }
    s
}

/// The line before the generated tables in `docs/IPC.md`.
pub const BEGIN_GENERATED: &str =
    "<!-- BEGIN GENERATED by `cargo run -p ipc_types --example layout -- --write docs/IPC.md` -->";
/// The line after the generated tables in `docs/IPC.md`.
pub const END_GENERATED: &str = "<!-- END GENERATED -->";

/// The text between the [`BEGIN_GENERATED`] and [`END_GENERATED`] lines of `doc` (what
/// [`markdown`] must equal), with the byte range it occupies; `None` without both markers.
pub fn generated_section(doc: &str) -> Option<(&str, core::ops::Range<usize>)> {
    let begin = doc.find(BEGIN_GENERATED)? + BEGIN_GENERATED.len();
    let begin = begin + usize::from(doc[begin..].starts_with('\n'));
    let end = begin + doc[begin..].find(END_GENERATED)?;
    Some((&doc[begin..end], begin..end))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_names() {
        assert_eq!(short_type_name("ipc_types::message::Header"), "Header");
        assert_eq!(
            short_type_name("[ipc_types::sensing::TagDetection; 32]"),
            "[TagDetection; 32]"
        );
        assert_eq!(short_type_name("[[f64; 33]; 4096]"), "[[f64; 33]; 4096]");
        assert_eq!(short_type_name("u8"), "u8");
    }

    #[test]
    fn sections() {
        let doc = format!("intro\n{BEGIN_GENERATED}\nA\nB\n{END_GENERATED}\nrest\n");
        let (text, range) = generated_section(&doc).unwrap();
        assert_eq!(text, "A\nB\n");
        assert_eq!(&doc[range], "A\nB\n");
        assert!(generated_section("no markers").is_none());
        assert!(generated_section(BEGIN_GENERATED).is_none());
    }

    #[test]
    fn grouping() {
        assert_eq!(grouped(0), "0");
        assert_eq!(grouped(544), "544");
        assert_eq!(grouped(2336), "2 336");
        assert_eq!(grouped(1083504), "1 083 504");
    }
}
