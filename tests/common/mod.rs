//! Helpers shared by the integration tests (`mod common;` in each test file).

use std::path::{Path, PathBuf};

/// The CMU corpus at `../shared/corpus`, or `None` with a loud note: tests that need
/// real files return early when it is absent (it is never copied into the repository).
pub fn corpus() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/corpus");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("SKIPPED: corpus not found at {} (tests that need real files did not run)", dir.display());
        None
    }
}
