//! The SIB conformance vector generator (`sibap conformance generate`, or this
//! crate's binary: `cargo run -p sibap-vectors -- generate [--check]`): vector
//! definitions and the deterministic generator. The manifest model and the runner
//! live in the format crate ([`sibap::conformance`]).
//!
//! Every vector is built here from first principles: the generator writes chunks
//! byte by byte with its own little writer (not the model's canonical writer) and
//! computes the expected frames with its own literal implementation of spec 7.1, so
//! the committed vectors are a third, independent statement of the format next to the
//! nom decoder and the binrw model. Invalid vectors state the error code and offset
//! they must fail with, worked out from the layout tables of `spec/SIB.md`.
//!
//! Naming (see `conformance/README.md`): `v-AREA-DETAIL` for valid files (decode to
//! the frames in the `.f32` beside them), `x-CODE-DETAIL` for invalid files, where
//! `CODE` is the short form of the error code the file must be rejected with
//! ([`code_token`]).
//!
//! Layout: `writer` (the little chunk and file writer),
//! `rans` (mode 2 stated once more), `prefix` (mode 3 stated once more: code lengths,
//! stream writer, bit-level reader), `rng`, `skel`, `clips` (seeded segments and the
//! base clips), `builder`, [`REQUIREMENTS`], the definitions by concern (`valid`,
//! `limits`, `framing`, `head`, `segments`, `skel_invalid`, `predictive_valid`,
//! `predictive_invalid`, `pose_mask`, `sorted_columns`, `prefix_valid`,
//! `prefix_invalid`, `compact` (compact files, SIB 1.5: the generator's own compact
//! writer and the `v-compact-*` / `x-CODE-compact-*` vectors), `corpus`), [`manifest()`] and the coverage table, and
//! [`generate`] (the suite directory: plan, check, atomic writes).
//!
//! [`manifest()`] takes the SHA-256 function as a parameter; [`generate`] passes
//! [`generate::sha256_hex`] and writes the manifest as JSON.

use std::path::Path;

use sibap::conformance::f32_bytes;
pub use sibap::conformance::{code_token, SPEC_VERSION};
use sibap::ErrorCode;

mod builder;
mod clips;
mod compact;
mod corpus;
mod framing;
pub mod generate;
mod head;
mod limits;
mod manifest;
mod pose_mask;
mod predictive_invalid;
mod predictive_valid;
mod prefix;
mod prefix_invalid;
mod prefix_valid;
mod rans;
mod requirements;
mod rng;
mod segments;
mod skel;
mod skel_invalid;
mod sorted_columns;
mod valid;
mod writer;

pub use builder::frames_before_error;
pub use corpus::corpus_vectors;
pub use manifest::{coverage_markdown, manifest, spec_labels, vector_files, with_coverage, COVERAGE_BEGIN, COVERAGE_END};
pub use requirements::REQUIREMENTS;
pub use writer::crc32;

/// Bumped whenever a vector is added, changed or removed (with a note in
/// `conformance/CHANGES.md`).
pub const SUITE_VERSION: u32 = 9;

// ---------------------------------------------------------------------------------
// Vectors

/// One conformance vector, in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Vector {
    /// File stem, e.g. `v-dense-b8-basic`.
    pub name: String,
    /// What the vector exercises, one sentence.
    pub exercises: String,
    /// Spec labels (`R-...`) and unlabelled requirements (`U-...`) it covers.
    pub clauses: Vec<String>,
    /// The file.
    pub bytes: Vec<u8>,
    pub expect: Expect,
    /// `synthetic`, or the corpus motion it was encoded from.
    pub origin: String,
}

/// What a decoder must do with a vector.
#[derive(Clone, Debug, PartialEq)]
pub enum Expect {
    /// Decode to exactly these `frame_count * source_dofs` values.
    Decode { frames: Vec<f32>, frame_count: u32, source_dofs: u16 },
    /// Reject with `code` at `offset`. A streaming decoder has output
    /// `frames_before_error` frames before it fails (spec 7.2, R-DEC-2).
    /// `skel_ignored`: the frames a decoder that does not interpret `skel` outputs
    /// instead (spec 6 lets it skip the chunk), when the only fault is in `skel`.
    Reject { code: ErrorCode, offset: u64, frames_before_error: u32, skel_ignored: Option<Vec<f32>> },
}

impl Vector {
    pub fn is_valid(&self) -> bool {
        matches!(self.expect, Expect::Decode { .. })
    }
    /// The expected raw output (little-endian f32, frame by frame), if any.
    pub fn output_bytes(&self) -> Option<Vec<u8>> {
        match &self.expect {
            Expect::Decode { frames, .. } => Some(f32_bytes(frames)),
            Expect::Reject { .. } => None,
        }
    }
    pub fn skel_ignored_bytes(&self) -> Option<Vec<u8>> {
        match &self.expect {
            Expect::Reject { skel_ignored: Some(frames), .. } => Some(f32_bytes(frames)),
            _ => None,
        }
    }
}

/// The synthetic vectors (everything except those made from corpus motions), in a
/// fixed order.
pub fn synthetic_vectors() -> Vec<Vector> {
    let mut b = builder::Builder { out: Vec::new() };
    valid::valid_vectors(&mut b);
    framing::invalid_framing(&mut b);
    head::invalid_head(&mut b);
    segments::invalid_segments(&mut b);
    skel_invalid::invalid_skel(&mut b);
    predictive_valid::valid_predictive(&mut b);
    predictive_invalid::invalid_predictive(&mut b);
    pose_mask::valid_pose_mask(&mut b);
    pose_mask::invalid_pose_mask(&mut b);
    sorted_columns::valid_sorted_columns(&mut b);
    sorted_columns::invalid_sorted_columns(&mut b);
    prefix_valid::valid_prefix(&mut b);
    prefix_invalid::invalid_prefix(&mut b);
    compact::valid_compact(&mut b);
    compact::invalid_compact(&mut b);
    b.out
}

/// Every vector: the synthetic ones and, when `corpus` is given, those from corpus
/// motions. Sorted by name.
pub fn all_vectors(corpus: Option<&Path>) -> Result<Vec<Vector>, String> {
    let mut v = synthetic_vectors();
    if let Some(dir) = corpus {
        v.extend(corpus_vectors(dir)?);
    }
    v.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(v)
}
