//! `ipc_types::layout` describes the types completely, and `docs/IPC.md` carries exactly the
//! tables it generates (so a client written from the doc matches the Rust types).

use ipc_types::layout::{generated_section, layouts, markdown, services};
use ipc_types::*;

const DOC: &str = include_str!("../../docs/IPC.md");

#[test]
fn fields_tile_each_type() {
    for t in layouts() {
        let mut end = 0;
        for f in &t.fields {
            assert_eq!(
                f.offset, end,
                "{}.{}: gap or overlap before it (a field missing from the list, or out of order)",
                t.name, f.name
            );
            end = f.offset + f.size;
        }
        assert_eq!(end, t.size, "{}: fields do not reach its end", t.name);
        assert!(t.size.is_multiple_of(t.align), "{}", t.name);
    }
}

/// The iceoryx2 type name a Rust peer reports, read from the `ZeroCopySend` derive (calling
/// `type_name` is safe; `unsafe` is about implementing it).
fn iceoryx2_name<T: ZeroCopySend>() -> &'static str {
    #[allow(unsafe_code)]
    unsafe {
        <T as ZeroCopySend>::type_name()
    }
}

#[test]
fn layouts_name_the_real_types() {
    let all = layouts();
    let expect = [
        (iceoryx2_name::<TagDetections>(), size_of::<TagDetections>()),
        (iceoryx2_name::<ChairEstimate>(), size_of::<ChairEstimate>()),
        (iceoryx2_name::<JointCommand>(), size_of::<JointCommand>()),
        (iceoryx2_name::<JointState>(), size_of::<JointState>()),
        (
            iceoryx2_name::<GripperCommand>(),
            size_of::<GripperCommand>(),
        ),
        (iceoryx2_name::<GripperState>(), size_of::<GripperState>()),
        (iceoryx2_name::<PlanRequest>(), size_of::<PlanRequest>()),
        (iceoryx2_name::<Plan>(), size_of::<Plan>()),
        (
            iceoryx2_name::<ExecutorStatus>(),
            size_of::<ExecutorStatus>(),
        ),
        (iceoryx2_name::<Header>(), size_of::<Header>()),
        (iceoryx2_name::<TagDetection>(), size_of::<TagDetection>()),
        (
            iceoryx2_name::<GripperSetpoint>(),
            size_of::<GripperSetpoint>(),
        ),
        (
            iceoryx2_name::<GripperReading>(),
            size_of::<GripperReading>(),
        ),
        (iceoryx2_name::<PlanStep>(), size_of::<PlanStep>()),
        (iceoryx2_name::<CycleStats>(), size_of::<CycleStats>()),
    ];
    assert_eq!(all.len(), expect.len());
    for (t, (name, size)) in all.iter().zip(expect) {
        assert_eq!(t.iceoryx2_type_name, name);
        assert_eq!(t.size, size, "{}", t.name);
    }
    // the messages come first, in service order
    for (svc, t) in services().iter().zip(&all) {
        assert_eq!(svc.payload, t.name);
    }
    assert_eq!(services().len(), Topic::ALL.len());
    // a spot check of offsets and types a client depends on
    let js = &all[3];
    let names: Vec<_> = js.fields.iter().map(|f| f.name).collect();
    assert_eq!(
        names,
        ["header", "count", "reserved", "positions", "velocities"]
    );
    assert_eq!(js.fields[3].offset, 32);
    assert_eq!(js.fields[3].type_name, "[f64; 32]");
    assert_eq!(all[0].fields[3].type_name, "[TagDetection; 32]");
    assert_eq!(all[7].fields[9].type_name, "[[f64; 33]; 4096]");
}

#[test]
fn ipc_doc_has_the_generated_tables() {
    let (in_doc, _) = generated_section(DOC).expect("docs/IPC.md has the generated section");
    let generated = markdown();
    if in_doc != generated {
        let first_diff = in_doc
            .lines()
            .zip(generated.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(in_doc.lines().count().min(generated.lines().count()));
        panic!(
            "docs/IPC.md is stale (first differing line of the section: {}):\n  doc:       {:?}\n  generated: {:?}\n\
             update it with `cargo run -p ipc_types --example layout -- --write docs/IPC.md`",
            first_diff + 1,
            in_doc.lines().nth(first_diff),
            generated.lines().nth(first_diff),
        );
    }
}
