//! The conformance suite (`conformance/manifest.json`) run against the reference
//! decoder and validator in every way they can be called: whole file, into a
//! buffer, streaming push and pull in pieces, the model reader, the runner's own
//! judgement, and the validator's full report. Its tests are the test command of the
//! mutation run over the decoder and the validator (`conformance/README.md`,
//! "Mutation score"): a mutant of either that changes a result any vector pins
//! fails here.
//!
//! It depends on the format crate alone so that a mutant rebuilds two small crates.

use sibap::conformance::Manifest;
use std::path::PathBuf;

/// The suite's directory, `conformance/` at the repository root.
pub fn suite_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../conformance")
}

/// The committed manifest.
pub fn manifest() -> Manifest {
    let text = std::fs::read_to_string(suite_dir().join("manifest.json")).expect("conformance/manifest.json");
    serde_json::from_str(&text).expect("the manifest parses")
}

/// A file of the suite, by its path relative to the suite directory.
pub fn read(rel: &str) -> Vec<u8> {
    std::fs::read(suite_dir().join(rel)).unwrap_or_else(|e| panic!("conformance/{rel}: {e}"))
}
