//! Prints the layout tables of `docs/IPC.md` (constants, codes, services, every type's fields
//! with offsets and sizes), generated from the Rust types by `ipc_types::layout`.
//!
//! ```text
//! cargo run -p ipc_types --example layout                          # print them
//! cargo run -p ipc_types --example layout -- --write docs/IPC.md   # update the doc in place
//! ```
//!
//! The `layout_doc` test fails while the doc differs from what this prints.

use std::process::ExitCode;

use ipc_types::layout::{generated_section, markdown, BEGIN_GENERATED, END_GENERATED};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.as_slice() {
        [] => {
            print!("{}", markdown());
            ExitCode::SUCCESS
        }
        [flag, path] if flag == "--write" => match write(path) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(1)
            }
        },
        _ => {
            eprintln!("usage: layout [--write PATH]");
            ExitCode::from(2)
        }
    }
}

/// Replaces the generated section of the markdown file at `path`.
fn write(path: &str) -> Result<(), String> {
    let doc = std::fs::read_to_string(path).map_err(|e| format!("reading {path}: {e}"))?;
    let (old, range) = generated_section(&doc).ok_or_else(|| {
        format!("{path} has no section between {BEGIN_GENERATED:?} and {END_GENERATED:?}")
    })?;
    let new = markdown();
    if old == new {
        println!("{path} is up to date");
        return Ok(());
    }
    let mut updated = doc.clone();
    updated.replace_range(range, &new);
    std::fs::write(path, updated).map_err(|e| format!("writing {path}: {e}"))?;
    println!("updated {path}");
    Ok(())
}
