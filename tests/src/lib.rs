//! Workspace-level tests of the multi-step manipulation planner: the project's models against
//! the public reference description, and (as they arrive) whole scenarios that start the real
//! processes. The tests live in `tests/`; this library only holds their shared helpers.

use std::path::PathBuf;

/// Path of a file under the workspace's `assets/` folder.
pub fn asset(relative: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../assets")
        .join(relative)
}
