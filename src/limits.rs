//! Resource limits against hostile input (spec section 8).

#[allow(unused_imports)]
use crate::prelude::*;

/// Bounds a decoder enforces before it allocates or waits for data. Every count read
/// from a file is checked against these and against the bytes actually present.
///
/// The struct is `#[non_exhaustive]` (later versions may bound more resources):
/// outside this crate, start from [`Limits::new`] (the spec's defaults),
/// [`Limits::small`] or [`Limits::unlimited`] and change fields with the `with_*`
/// builders or by assignment.
///
/// ```
/// let limits = sibap::Limits::new().with_max_frames(1000).with_max_chunk_bytes(1 << 20);
/// assert_eq!(limits.max_frames, 1000);
/// assert_eq!(limits.max_source_dofs, sibap::Limits::default().max_source_dofs);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[non_exhaustive]
pub struct Limits {
    /// Largest accepted `source_dofs` (M).
    pub max_source_dofs: u32,
    /// Largest accepted `frame_count` (n).
    pub max_frames: u32,
    /// Largest `4 * n * M` a whole-file decode will allocate for its output.
    pub max_decoded_bytes: u64,
    /// Largest accepted chunk payload; a streaming decoder buffers at most this much.
    pub max_chunk_bytes: u32,
    /// Largest accepted `skel` joint count.
    pub max_joints: u32,
    /// Largest total a reader allocates for its own state and model in proportion to
    /// counts read from the file (the decoded frames apart: `max_decoded_bytes`),
    /// charged before each such allocation; `LIMIT_EXCEEDED` when a file would take
    /// more. (Not charged: what the process keeps for mode 3 under `std`, built once
    /// per model and shared by every reader: at most 240 prefix codes and 240 window
    /// tables, 8.6 MiB in all, a table only for a model some segment used on at least
    /// 64 residuals.)
    pub max_alloc_bytes: u64,
}

impl Default for Limits {
    /// The spec's defaults (section 8), as [`Limits::new`].
    fn default() -> Self {
        Limits::new()
    }
}

impl Limits {
    /// The spec's defaults (section 8): 1024 source DOFs, 2^24 frames, 1 GiB decoded,
    /// 16 MiB per chunk, 1024 joints, 1 GiB of working memory.
    pub const fn new() -> Self {
        Limits { max_source_dofs: 1024, max_frames: 1 << 24, max_decoded_bytes: 1 << 30, max_chunk_bytes: 16 << 20, max_joints: 1024, max_alloc_bytes: 1 << 30 }
    }

    /// Small limits for fuzzing and for pipelines that only accept short clips.
    pub const fn small() -> Self {
        Limits { max_source_dofs: 300, max_frames: 100_000, max_decoded_bytes: 64 << 20, max_chunk_bytes: 1 << 20, max_joints: 300, max_alloc_bytes: 64 << 20 }
    }

    /// No limit beyond what the format itself can express (for trusted input, e.g.
    /// checking a file this process just wrote).
    pub const fn unlimited() -> Self {
        Limits {
            max_source_dofs: u16::MAX as u32,
            max_frames: u32::MAX,
            max_decoded_bytes: u64::MAX,
            max_chunk_bytes: u32::MAX,
            max_joints: u16::MAX as u32,
            max_alloc_bytes: u64::MAX,
        }
    }

    /// These limits with `max_source_dofs` (M).
    pub const fn with_max_source_dofs(mut self, max_source_dofs: u32) -> Self {
        self.max_source_dofs = max_source_dofs;
        self
    }

    /// These limits with `max_frames` (n).
    pub const fn with_max_frames(mut self, max_frames: u32) -> Self {
        self.max_frames = max_frames;
        self
    }

    /// These limits with `max_decoded_bytes` (`4·n·M`).
    pub const fn with_max_decoded_bytes(mut self, max_decoded_bytes: u64) -> Self {
        self.max_decoded_bytes = max_decoded_bytes;
        self
    }

    /// These limits with `max_chunk_bytes` (every chunk `length`).
    pub const fn with_max_chunk_bytes(mut self, max_chunk_bytes: u32) -> Self {
        self.max_chunk_bytes = max_chunk_bytes;
        self
    }

    /// These limits with `max_joints` (`skel` joint count).
    pub const fn with_max_joints(mut self, max_joints: u32) -> Self {
        self.max_joints = max_joints;
        self
    }

    /// These limits with `max_alloc_bytes` (working memory charged before allocation).
    pub const fn with_max_alloc_bytes(mut self, max_alloc_bytes: u64) -> Self {
        self.max_alloc_bytes = max_alloc_bytes;
        self
    }
}
