//! A structured description of a SIB file, for `sibap inspect` and for snapshots.

#[allow(unused_imports)]
use crate::prelude::*;

use crate::decoder::{list_chunks, read_header, ChunkInfo};
use crate::error::SibError;
use crate::format::{bit, CodingMode, FileHeader, HEAD_FIXED};
use crate::limits::Limits;
use crate::model::{read_each, ModelVisit, SegmentBody};

#[derive(Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
/// A structured description of a file ([`inspect`]).
pub struct Inspection {
    /// Size of the file in bytes.
    pub file_bytes: u64,
    /// The first error of the file, if any (strict reading).
    pub error: Option<SibError>,
    /// Every chunk the framing walk found, in file order (it stops at a framing error).
    pub chunks: Vec<ChunkInfo>,
    /// The header, when `HEAD` could be read.
    pub header: Option<HeaderSummary>,
    /// The skeleton, when the file is valid and has a `skel` chunk.
    pub skeleton: Option<SkeletonSummary>,
    /// One record per segment (empty unless the whole file is valid).
    pub segments: Vec<SegmentSummary>,
    /// A compact file (spec 14): it is described through its expansion.
    #[cfg_attr(feature = "serde", serde(flatten))]
    pub compact: Option<CompactDescription>,
}

/// What [`Inspection::compact`] says of a compact file.
#[derive(Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct CompactDescription {
    /// `"compact"`: in JSON, the description of a compact file says so.
    pub container: &'static str,
    /// The size of its SIB 1.x expansion (spec 14.5), when it expands.
    pub expansion_bytes: Option<u64>,
    /// Whose offsets `chunks` and `segments` give: `"expansion"`; when the file does
    /// not expand, `"compact"` (only `error` has one, the compact file's).
    pub offsets: &'static str,
}

#[derive(Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
/// What `HEAD` says, in display form.
pub struct HeaderSummary {
    /// `1.<version_minor>`.
    pub version: String,
    /// The `profile` field.
    pub profile: super::format::Profile,
    /// `index_bits` (`b`).
    pub index_bits: u8,
    /// Bytes per index, `ceil(b/8)`.
    pub index_bytes: usize,
    /// Frame rate as text (`30` or `30000/1001`).
    pub frame_rate: String,
    /// `frame_count` (`n`).
    pub frame_count: u32,
    /// `n` divided by the frame rate.
    pub duration_seconds: f64,
    /// `source_dofs` (`M`).
    pub source_dofs: u16,
    /// `coded_dofs` (`m`).
    pub coded_dofs: usize,
    /// `fdf` (`F`).
    pub fdf: u16,
    /// `segment_frames` (`n_d`).
    pub segment_frames: u16,
    /// Number of `SEGM` chunks the file must have, `ceil((n-1)/n_d)`.
    pub segment_count: usize,
    /// `column_order`: the source DOF of each coded column.
    pub column_order: Vec<u16>,
    /// Source DOFs not coded (constant at their initial value).
    pub uncoded_dofs: Vec<u16>,
    /// SIB 1.2 `POSE_MASKED` (R-HEAD-15): with the flag, `p`, the number of initial
    /// values the file stores (the set bits of its `pose_mask`; a `+0.0` may be among
    /// them). `None`, and left out of the JSON, without the flag, so reports of such
    /// files read as before.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub initial_values_stored: Option<usize>,
    /// SIB 1.3 `COLUMNS_SORTED` (R-HEAD-16): `column_order` is not stored (it is the
    /// increasing set bits of `dof_mask`). Left out of the JSON when false, so reports
    /// of other files read as before.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "core::ops::Not::not"))]
    pub columns_sorted: bool,
}

#[derive(Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
/// What `skel` says, in display form.
pub struct SkeletonSummary {
    /// Naming convention of the source files (BVH or Acclaim).
    pub convention: crate::skel::Convention,
    /// Number of joints.
    pub joints: usize,
    /// Centimetres per length unit, when known.
    pub cm_per_unit: Option<f32>,
    /// Whether angles are in degrees (else radians).
    pub degrees: bool,
    /// `name(parent, level, channels)` per joint.
    pub joint_list: Vec<String>,
}

#[derive(Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
/// One segment (`SEGM` chunk).
pub struct SegmentSummary {
    /// Segment index, from 0.
    pub index: usize,
    /// Offset of the chunk's length field.
    pub offset: u64,
    /// Payload bytes.
    pub payload_bytes: u32,
    /// First frame it reconstructs.
    pub first_frame: u32,
    /// `row_count`.
    pub rows: u16,
    /// Coding mode.
    pub mode: CodingMode,
    /// Whether it carries an anchor.
    pub anchored: bool,
    /// `table_len` (0 in mode 2).
    pub table_len: usize,
    /// Coded values present in the rows (dense: rows * m).
    pub values_present: usize,
    /// Values dropped by sparse row masks.
    pub values_dropped: usize,
}

/// `p` of a masked `HEAD` in `bytes` (whose `HEAD` [`read_header`] accepted, so the
/// payload starts at 16 and holds the whole pose mask): its set bits among the first M.
fn stored_initial_values(h: &FileHeader, bytes: &[u8]) -> usize {
    let src = h.source_dofs as usize;
    let at = 16 + HEAD_FIXED + src.div_ceil(8) + h.column_order_len();
    let mask = bytes.get(at..at + src.div_ceil(8)).unwrap_or(&[]);
    (0..src).filter(|&k| bit(mask, k)).count()
}

fn header_summary(h: &FileHeader, bytes: &[u8]) -> HeaderSummary {
    let coded: alloc::collections::BTreeSet<u16> = h.column_order.iter().copied().collect();
    HeaderSummary {
        version: format!("1.{}", h.version_minor),
        profile: h.profile,
        index_bits: h.index_bits,
        index_bytes: h.index_width(),
        frame_rate: h.frame_rate.to_string(),
        frame_count: h.frame_count,
        duration_seconds: h.frame_count as f64 / h.frame_rate.fps(),
        source_dofs: h.source_dofs,
        coded_dofs: h.coded_dofs(),
        fdf: h.fdf,
        segment_frames: h.segment_frames,
        segment_count: h.segment_count(),
        column_order: h.column_order.clone(),
        uncoded_dofs: (0..h.source_dofs).filter(|k| !coded.contains(k)).collect(),
        initial_values_stored: h.pose_masked.then(|| stored_initial_values(h, bytes)),
        columns_sorted: h.columns_sorted,
    }
}

/// Describe a file. Never fails: problems are reported in [`Inspection::error`].
///
/// Memory: the input, the chunk list and one record per segment, plus one segment's
/// values at a time (the model reader runs segment by segment and keeps no
/// residuals), whatever the frame count.
///
/// A compact file (spec 14) is described through its expansion: `file_bytes` is its
/// own size, chunks and segments are the expansion's, and [`Inspection::compact`]
/// says so; one that does not expand has only its `error`, at its compact offset.
pub fn inspect(bytes: &[u8]) -> Inspection {
    if crate::compact::is_compact(bytes) {
        return match crate::compact::expand(bytes, &Limits::default()) {
            Ok(expansion) => Inspection {
                file_bytes: bytes.len() as u64,
                compact: Some(CompactDescription { container: "compact", expansion_bytes: Some(expansion.len() as u64), offsets: "expansion" }),
                ..inspect(&expansion)
            },
            Err(e) => Inspection {
                file_bytes: bytes.len() as u64,
                error: Some(e),
                chunks: Vec::new(),
                header: None,
                skeleton: None,
                segments: Vec::new(),
                compact: Some(CompactDescription { container: "compact", expansion_bytes: None, offsets: "compact" }),
            },
        };
    }
    let limits = Limits::default();
    let (chunks, framing_error) = list_chunks(bytes, &limits);
    let mut out = Inspection { file_bytes: bytes.len() as u64, error: None, chunks, header: None, skeleton: None, segments: Vec::new(), compact: None };
    // (first_frame, rows, mode, anchored, table_len, values present) per segment.
    let mut seen: Vec<(u32, u16, CodingMode, bool, usize, Option<usize>)> = Vec::new();
    let model = read_each(bytes, &limits, false, &mut |v| {
        if let ModelVisit::Segment(seg) = v {
            let present = match &seg.body {
                SegmentBody::Sparse { floats, indices, .. } => Some(floats.len() + indices.len()),
                SegmentBody::Dense { .. } | SegmentBody::Predictive { .. } => None,
            };
            seen.push((seg.first_frame, seg.rows, seg.mode(), seg.anchor.is_some(), seg.table.len(), present));
        }
    });
    match model {
        Ok(file) => {
            let h = &file.header;
            out.header = Some(header_summary(h, bytes));
            out.skeleton = file.skeleton.as_ref().map(|(s, levels)| SkeletonSummary {
                convention: s.convention,
                joints: s.joints.len(),
                cm_per_unit: s.cm_per_unit,
                degrees: s.degrees,
                joint_list: s
                    .joints
                    .iter()
                    .zip(levels)
                    .map(|(j, l)| {
                        let parent = j.parent.map_or("-".to_string(), |p| s.joints[p].name.clone());
                        format!("{}(parent {parent}, level {l}, {} channels)", j.name, j.channels.len())
                    })
                    .collect(),
            });
            let segm_chunks = out.chunks.iter().filter(|c| c.chunk_type == "SEGM");
            for (i, (&(first_frame, rows, mode, anchored, table_len, present), c)) in seen.iter().zip(segm_chunks).enumerate() {
                let m = h.coded_dofs();
                // Dense and predictive rows hold every coded column.
                let present = present.unwrap_or(rows as usize * m);
                out.segments.push(SegmentSummary {
                    index: i,
                    offset: c.offset,
                    payload_bytes: c.length,
                    first_frame,
                    rows,
                    mode,
                    anchored,
                    table_len,
                    values_present: present,
                    values_dropped: rows as usize * m - present,
                });
            }
        }
        Err(e) => {
            out.header = read_header(bytes, &limits).ok().as_ref().map(|h| header_summary(h, bytes));
            out.error = Some(framing_error.filter(|f| f.offset < e.offset).unwrap_or(e));
        }
    }
    out
}
