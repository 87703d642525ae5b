//! A validator for SIB files from any encoder (`sibap validate`).
//!
//! In the manner of the Khronos glTF validator: a report of *issues*, each with a
//! stable code, a severity, the absolute byte offset it concerns and a message.
//!
//! - **Errors** are violations of the spec's MUSTs. Both independent readers run (the
//!   nom streaming decoder and the binrw model, [`crate::decoder`] and [`crate::model`]); the first
//!   error is reported with the spec's error-code name (`BAD_CRC`, ...), its offset and
//!   message. A disagreement between the readers (a bug in this crate, never in the
//!   file) is reported as `E_READERS_DISAGREE`.
//! - **Warnings** flag files that are valid but break a SHOULD of the spec or waste
//!   space in a way an encoder should avoid.
//! - **Infos** are observations (no skeleton, unknown ancillary chunks, ...).
//!
//! Issue codes are stable; see [`ISSUE_CODES`].

#[allow(unused_imports)]
use crate::prelude::*;

use crate::decoder::{list_chunks, ChunkInfo};
use crate::error::SibError;
use crate::format::{
    dense_payload_len, sparse_payload_len, FileHeader, MAX_INDEX_BITS, VERSION_MINOR_MASKED_POSE, VERSION_MINOR_PREFIX, VERSION_MINOR_SORTED_COLUMNS,
};
use crate::model::{read_each, ModelVisit};
use crate::predictive::ResidualCoder;
use crate::{read_header, DecoderOptions, Event, Limits, Segment, SegmentBody, SibFile, StreamDecoder};

/// How serious an issue is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Severity {
    /// A violation of a MUST: the file is invalid.
    Error,
    /// Valid, but breaks a SHOULD or wastes space.
    Warning,
    /// An observation.
    Info,
}

impl Severity {
    /// `error`, `warning` or `info`.
    pub fn name(self) -> &'static str {
        match self {
            Severity::Error => "error",
            Severity::Warning => "warning",
            Severity::Info => "info",
        }
    }
}

/// One finding.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Issue {
    /// Stable code: a spec error-code name for errors, `W_...` / `I_...` otherwise.
    pub code: String,
    /// Error, warning or info.
    pub severity: Severity,
    /// Absolute byte offset in the file of what the issue concerns.
    pub offset: u64,
    /// What is wrong, in one line.
    pub message: String,
}

/// What the file holds, when it could be read.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Summary {
    /// `1.<version_minor>`.
    pub version: String,
    /// The `profile` field.
    pub profile: u8,
    /// `frame_count` (`n`).
    pub frames: u32,
    /// `source_dofs` (`M`).
    pub source_dofs: u16,
    /// `coded_dofs` (`m`).
    pub coded_dofs: usize,
    /// `fdf` (`F`).
    pub fdf: u16,
    /// `index_bits` (`b`).
    pub index_bits: u8,
    /// `segment_frames` (`n_d`).
    pub segment_frames: u16,
    /// Number of segments.
    pub segments: usize,
    /// Dense (mode 0) segments.
    pub dense_segments: usize,
    /// Sparse (mode 1) segments.
    pub sparse_segments: usize,
    /// SIB 1.1 mode 2.
    pub predictive_segments: usize,
    /// Segments with an anchor.
    pub anchored_segments: usize,
    /// Whether the file has a `skel` chunk.
    pub skeleton: bool,
    /// Ancillary chunks other than `skel`.
    pub ancillary_chunks: usize,
}

/// A validation report (serialise it with any serde format).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Report {
    /// `sibap <version>`.
    pub validator: String,
    /// The spec version the validator checks against.
    pub spec: String,
    /// Size of the file in bytes.
    pub file_size: u64,
    /// No error-severity issue.
    pub valid: bool,
    /// Error-severity issues.
    pub errors: usize,
    /// Warnings.
    pub warnings: usize,
    /// Infos.
    pub infos: usize,
    #[cfg_attr(feature = "serde", serde(flatten))]
    /// A compact file (spec 14): what its expansion is. Offsets in `issues` are the
    /// compact file's; `summary` describes the expansion.
    pub compact: Option<CompactSummary>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    /// What the file holds, when both readers accepted it.
    pub summary: Option<Summary>,
    /// Every finding, sorted by severity, then offset; per segment, at most
    /// [`MAX_SEGMENT_ISSUES_PER_CODE`] of one code and then one issue of that code
    /// that counts the rest (which `errors`, `warnings` and `infos` include).
    pub issues: Vec<Issue>,
}

/// What [`Report::compact`] says of a compact file.
#[derive(Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct CompactSummary {
    /// `"compact"`: in JSON, the report of a compact file says so first.
    pub container: &'static str,
    /// The size of its SIB 1.x expansion (spec 14.5), when it expands.
    pub expansion_bytes: Option<u64>,
}

/// Every non-error issue code with its severity and meaning. Error issues use the
/// names of spec section 9 plus `E_READERS_DISAGREE`.
pub const ISSUE_CODES: &[(&str, Severity, &str)] = &[
    ("E_READERS_DISAGREE", Severity::Error, "the two reference readers disagree about this file (a bug in sibap; please report it)"),
    ("W_UNUSED_TABLE_ENTRIES", Severity::Warning, "a segment table has entries no index uses (spec 12: SHOULD NOT)"),
    ("W_ANCHOR_MISMATCH", Severity::Warning, "an anchor differs from the pose a decoder starting at frame 0 holds there (spec 7.1: SHOULD)"),
    ("W_INDEX_WIDER_THAN_NEEDED", Severity::Warning, "index_bits > 8 although every table fits 8-bit indices: every index costs a byte more than needed"),
    ("I_SEGMENT_MODE_NOT_SMALLEST", Severity::Info, "the other coding mode (dense or sparse) would store the segment in fewer bytes with the same frames"),
    ("I_DUPLICATE_TABLE_ENTRIES", Severity::Info, "a segment table holds the same value (bit pattern) more than once"),
    ("I_NO_SKELETON", Severity::Info, "no skel chunk: players and tools cannot pose the skeleton (spec 12: SHOULD write skel when known)"),
    ("I_UNKNOWN_ANCILLARY_CHUNK", Severity::Info, "an ancillary chunk this validator does not know was skipped"),
    ("I_MINOR_VERSION", Severity::Info, "version_minor is newer than 1.4; the file is read as 1.4"),
    (
        "W_PREDICTIVE_IN_1_0",
        Severity::Warning,
        "predictive (mode 2) segments in a file that says version 1.0: a 1.0 decoder rejects them (spec 11: SHOULD set version_minor >= 1)",
    ),
    (
        "W_MASKED_POSE_BEFORE_1_2",
        Severity::Warning,
        "a masked initial pose (POSE_MASKED, SIB 1.2) in a file that says version 1.0 or 1.1: a 1.1 decoder rejects it (spec 11: SHOULD set version_minor to 2)",
    ),
    (
        "W_SORTED_COLUMNS_BEFORE_1_3",
        Severity::Warning,
        "sorted columns (COLUMNS_SORTED, SIB 1.3) in a file that says version 1.0, 1.1 or 1.2: a 1.2 decoder rejects it (spec 11: SHOULD set version_minor to 3)",
    ),
    (
        "W_PREFIX_MODE_BEFORE_1_4",
        Severity::Warning,
        "prefix-coded predictive (mode 3, SIB 1.4) segments in a file that says version 1.0-1.3: a 1.3 decoder rejects them (spec 11: SHOULD set version_minor to 4)",
    ),
    ("I_SUBNORMAL_VALUES", Severity::Info, "the file stores subnormal values: a decoder that flushes subnormals to zero is not bit-exact"),
    ("I_DOFS_WITHOUT_CHANNEL", Severity::Info, "the skeleton names no channel for some source DOFs"),
];

fn issue(code: &str, severity: Severity, offset: u64, message: impl Into<String>) -> Issue {
    Issue { code: code.into(), severity, offset, message: message.into() }
}

/// Validate a file with the default limits of spec section 8.
pub fn validate(bytes: &[u8]) -> Report {
    validate_with(bytes, &Limits::default())
}

/// CRC-32 of each segment's frames (their `f32` bits, little-endian), segment by
/// segment: how the two readers' outputs are compared without holding either.
fn frame_hashes(frames: &mut [crc32fast::Hasher], values: &[f32], scratch: &mut Vec<u8>) {
    scratch.clear();
    scratch.extend(values.iter().flat_map(|v| v.to_bits().to_le_bytes()));
    if let Some(h) = frames.last_mut() {
        h.update(scratch);
    }
}

/// Reader 1: the streaming decoder over the whole buffer (chunks parsed in place),
/// each segment's frames hashed as they come. Memory: the decoder's bound (spec 7.2)
/// plus 4 bytes per segment.
fn decoder_pass(bytes: &[u8], limits: &Limits) -> Result<(FileHeader, Vec<u32>), SibError> {
    let mut header: Option<FileHeader> = None;
    let mut hashes: Vec<crc32fast::Hasher> = Vec::new();
    let mut scratch = Vec::new();
    let mut dec = StreamDecoder::new(DecoderOptions::default().with_limits(*limits));
    dec.feed(bytes, &mut |ev| match ev {
        Event::Header(h) => header = Some(h.clone()),
        Event::Frame { index, values } if index > 0 => {
            let nd = header.as_ref().map_or(1, |h| h.segment_frames as u32);
            if (index - 1) % nd == 0 {
                hashes.push(crc32fast::Hasher::new());
            }
            frame_hashes(&mut hashes, values, &mut scratch);
        }
        _ => {}
    })?;
    dec.finish()?;
    Ok((header.expect("DONE implies HEAD"), hashes.into_iter().map(|h| h.finalize()).collect()))
}

/// What reader 2 (the model reader, one segment at a time) found: the file without
/// its segments, each segment's frame hash, and the summary counts.
struct ModelPass {
    file: SibFile,
    hashes: Vec<u32>,
    segments: usize,
    sparse: usize,
    predictive: usize,
    anchored: usize,
    /// Index of the first predictive segment.
    first_predictive: Option<usize>,
    /// Index of the first mode-3 (prefix-coded) segment.
    first_prefix: Option<usize>,
    /// Subnormal values stored in segments: (offset of the first segment holding one, count).
    subnormal: Option<(u64, usize)>,
    widest_table: usize,
    index_cells: usize,
    /// Per-segment issues, in segment order, at most [`MAX_SEGMENT_ISSUES_PER_CODE`]
    /// per code.
    issues: Vec<Issue>,
    /// Per code past that many: severity, the first unlisted one's offset, how many.
    omitted: Vec<(&'static str, Severity, u64, usize)>,
}

/// Per-segment issues of one code listed in a report; the others are counted in one
/// more issue of the same code. A file of many small segments could otherwise make
/// the report (a message of ~200 bytes per segment) larger than the file, against
/// the validator's bound (spec 7.2: the input and a bound that does not grow with
/// the frame count).
pub const MAX_SEGMENT_ISSUES_PER_CODE: usize = 32;

impl ModelPass {
    /// Record a per-segment issue: listed while its code has fewer than
    /// [`MAX_SEGMENT_ISSUES_PER_CODE`], else only counted (its message never built).
    fn note(&mut self, code: &'static str, severity: Severity, offset: u64, message: impl FnOnce() -> String) {
        let listed = self.issues.iter().filter(|i| i.code == code).count();
        if listed < MAX_SEGMENT_ISSUES_PER_CODE {
            self.issues.push(issue(code, severity, offset, message()));
        } else if let Some(o) = self.omitted.iter_mut().find(|o| o.0 == code) {
            o.3 += 1;
        } else {
            self.omitted.push((code, severity, offset, 1));
        }
    }

    /// One issue per code with unlisted ones, naming how many and where they start.
    fn omitted_issues(&self) -> impl Iterator<Item = Issue> + '_ {
        self.omitted.iter().map(|&(code, severity, offset, count)| {
            issue(
                code,
                severity,
                offset,
                format!("{count} more {code} issues in later segments, from byte {offset} on, are not listed; the counts include them"),
            )
        })
    }
}

/// Validate a file against the given decoder limits.
///
/// Memory: the input, the chunk list, and per segment a frame hash, plus what one
/// segment's model takes (mode-2 residuals are never stored: they are decoded row by
/// row) and O(M): neither reader holds the decoded frames, and each decodes them
/// once.
pub fn validate_with(bytes: &[u8], limits: &Limits) -> Report {
    if crate::compact::is_compact(bytes) {
        return validate_compact(bytes, limits);
    }
    let mut issues = Vec::new();
    let mut summary = None;
    let (chunks, _) = list_chunks(bytes, limits);
    let decoded = decoder_pass(bytes, limits);
    let model = model_pass(bytes, limits, &chunks);
    match (&decoded, &model) {
        (Err(e), Err(m)) => {
            issues.push(issue(e.code.name(), Severity::Error, e.offset, e.message.clone()));
            if e.code != m.code || e.offset != m.offset {
                issues.push(issue(
                    "E_READERS_DISAGREE",
                    Severity::Error,
                    m.offset,
                    format!("the decoder reports {} at byte {}, the model reader {} at byte {}", e.code, e.offset, m.code, m.offset),
                ));
            }
        }
        (Err(e), Ok(_)) | (Ok(_), Err(e)) => {
            let (who, other) = if decoded.is_err() { ("decoder", "model reader") } else { ("model reader", "decoder") };
            issues.push(issue(e.code.name(), Severity::Error, e.offset, e.message.clone()));
            issues.push(issue("E_READERS_DISAGREE", Severity::Error, e.offset, format!("the {who} rejects the file ({e}) but the {other} accepts it")));
        }
        (Ok((header, hashes)), Ok(pass)) => {
            if *header != pass.file.header || *hashes != pass.hashes {
                issues.push(issue("E_READERS_DISAGREE", Severity::Error, 0, "the decoder and the model reader decode different frames"));
            }
            summary = Some(summarise(pass));
            advise(bytes, pass, &chunks, &mut issues);
        }
    }
    issues.sort_by_key(|i| (i.severity, i.offset));
    // Unlisted per-segment issues count too (each code's summary issue stands for one).
    // (Listed only when both readers accept the file, as the other segment issues.)
    let advised = summary.is_some();
    let omitted = |s: Severity| match (&model, advised) {
        (Ok(p), true) => p.omitted.iter().filter(|o| o.1 == s).map(|o| o.3 - 1).sum::<usize>(),
        _ => 0,
    };
    let count = |s: Severity| issues.iter().filter(|i| i.severity == s).count() + omitted(s);
    let errors = count(Severity::Error);
    Report {
        validator: format!("sibap {}", env!("CARGO_PKG_VERSION")),
        spec: crate::conformance::SPEC_VERSION.into(),
        file_size: bytes.len() as u64,
        valid: errors == 0,
        errors,
        warnings: count(Severity::Warning),
        infos: count(Severity::Info),
        compact: None,
        summary,
        issues,
    }
}

/// [`validate_with`] of a compact file (spec 14), by its two readers, as a SIB file
/// is checked by two: `compact::expand` (the reference decoder, fed the expansion
/// chunk by chunk) and the model's own `SibFile::read_compact`. When the file
/// expands, the report is the one on its expansion with every offset mapped to the
/// compact byte it came from (`compact::compact_offsets`, spec 14.6).
///
/// Memory: the expansion (`compact::expansion_bound` of the input) besides what
/// validating it takes.
fn validate_compact(bytes: &[u8], limits: &Limits) -> Report {
    let expanded = crate::compact::expand(bytes, limits);
    let model = SibFile::read_compact(bytes, limits).map(|_| ());
    let mut report = match &expanded {
        Ok(sib) => {
            let mut report = validate_with(sib, limits);
            let at: Vec<u64> = report.issues.iter().map(|i| i.offset).collect();
            for (issue, offset) in report.issues.iter_mut().zip(crate::compact::compact_offsets(bytes, &at)) {
                issue.offset = offset;
            }
            report
        }
        Err(e) => {
            let issues = vec![issue(e.code.name(), Severity::Error, e.offset, e.message.clone())];
            Report {
                validator: format!("sibap {}", env!("CARGO_PKG_VERSION")),
                spec: crate::conformance::SPEC_VERSION.into(),
                file_size: 0,
                valid: false,
                errors: 1,
                warnings: 0,
                infos: 0,
                compact: None,
                summary: None,
                issues,
            }
        }
    };
    let disagreement = match (&expanded, &model) {
        (Ok(_), Ok(())) => None,
        (Err(e), Err(m)) if (e.code, e.offset) == (m.code, m.offset) => None,
        (Err(e), Err(m)) => Some((m.offset, format!("the decoder reports {} at byte {}, the model reader {} at byte {}", e.code, e.offset, m.code, m.offset))),
        (Ok(_), Err(m)) => Some((m.offset, format!("the model reader rejects the compact file ({m}) but the decoder accepts it"))),
        (Err(e), Ok(())) => Some((e.offset, format!("the decoder rejects the compact file ({e}) but the model reader accepts it"))),
    };
    if let Some((offset, message)) = disagreement {
        report.issues.push(issue("E_READERS_DISAGREE", Severity::Error, offset, message));
        report.errors += 1;
        report.valid = false;
    }
    // Sorted as the validator sorts: the map keeps the order of most offsets, not all.
    report.issues.sort_by_key(|i| (i.severity, i.offset));
    report.file_size = bytes.len() as u64;
    report.compact = Some(CompactSummary { container: "compact", expansion_bytes: expanded.as_ref().ok().map(|x| x.len() as u64) });
    report
}

fn summarise(pass: &ModelPass) -> Summary {
    let h = &pass.file.header;
    Summary {
        version: format!("1.{}", h.version_minor),
        profile: h.profile as u8,
        frames: h.frame_count,
        source_dofs: h.source_dofs,
        coded_dofs: h.coded_dofs(),
        fdf: h.fdf,
        index_bits: h.index_bits,
        segment_frames: h.segment_frames,
        segments: pass.segments,
        dense_segments: pass.segments - pass.sparse - pass.predictive,
        sparse_segments: pass.sparse,
        predictive_segments: pass.predictive,
        anchored_segments: pass.anchored,
        skeleton: pass.file.skeleton.is_some(),
        ancillary_chunks: pass.file.ancillary.len(),
    }
}

/// Reader 2: the model reader, one segment at a time ([`crate::model::read_each`]):
/// each segment's frames hashed, and its warnings and infos found while the segment
/// and the pose before it are at hand.
fn model_pass(bytes: &[u8], limits: &Limits, chunks: &[ChunkInfo]) -> Result<ModelPass, SibError> {
    let segm_at: Vec<u64> = chunks.iter().filter(|c| c.chunk_type == "SEGM").map(|c| c.offset).collect();
    let mut hashes: Vec<crc32fast::Hasher> = Vec::new();
    let mut scratch = Vec::new();
    let mut pass = ModelPass {
        file: SibFile { header: placeholder_header(), skeleton: None, segments: Vec::new(), ancillary: Vec::new() },
        hashes: Vec::new(),
        segments: 0,
        sparse: 0,
        predictive: 0,
        anchored: 0,
        first_predictive: None,
        first_prefix: None,
        subnormal: None,
        widest_table: 0,
        index_cells: 0,
        issues: Vec::new(),
        omitted: Vec::new(),
    };
    // The pose before the segment being read, and the last frame seen.
    let mut before: Option<Vec<f32>> = None;
    let mut last: Vec<f32> = Vec::new();
    let mut header: Option<FileHeader> = None;
    let file = read_each(bytes, limits, false, &mut |v| match v {
        ModelVisit::Frame(p) => {
            if hashes.len() == pass.segments {
                // The first frame of a segment.
                hashes.push(crc32fast::Hasher::new());
            }
            frame_hashes(&mut hashes, p, &mut scratch);
            last.clear();
            last.extend_from_slice(p);
        }
        ModelVisit::Segment(seg) => {
            if hashes.len() == pass.segments {
                // A segment with no rows cannot exist (row_count >= 1), but keep the
                // hashes aligned with the segments regardless.
                hashes.push(crc32fast::Hasher::new());
            }
            let s = pass.segments;
            let h = header.get_or_insert_with(|| header_of(bytes, limits));
            let pose = before.take().unwrap_or_else(|| h.initial_pose.clone());
            segment_advice(h, &seg, s, segm_at.get(s).copied().unwrap_or(0), pose, &mut pass);
            before = Some(last.clone());
        }
    })?;
    pass.hashes = hashes.into_iter().map(|h| h.finalize()).collect();
    pass.file = file;
    Ok(pass)
}

/// A header to fill a model before its real one is known (replaced before use).
fn placeholder_header() -> FileHeader {
    FileHeader {
        version_minor: 0,
        profile: crate::format::Profile::Generic,
        columns_sorted: false,
        pose_masked: false,
        index_bits: 8,
        frame_rate: crate::format::FrameRate::new(1, 1),
        frame_count: 1,
        source_dofs: 1,
        fdf: 0,
        segment_frames: 1,
        column_order: Vec::new(),
        initial_pose: vec![0.0],
    }
}

/// The header of a file whose `HEAD` the model reader has accepted.
fn header_of(bytes: &[u8], limits: &Limits) -> FileHeader {
    read_header(bytes, limits).expect("the model reader accepted HEAD")
}

/// Warnings and infos of one segment (table use, anchor, the cheaper mode, stored
/// subnormals); `pose` is the pose before the segment.
fn segment_advice(h: &FileHeader, seg: &Segment, s: usize, at: u64, mut pose: Vec<f32>, pass: &mut ModelPass) {
    let m = h.coded_dofs();
    pass.segments += 1;
    match seg.body {
        SegmentBody::Sparse { .. } => pass.sparse += 1,
        SegmentBody::Predictive { coder, .. } => {
            pass.predictive += 1;
            pass.first_predictive.get_or_insert(s);
            if coder == ResidualCoder::Prefix {
                pass.first_prefix.get_or_insert(s);
            }
        }
        SegmentBody::Dense { .. } => {}
    }
    pass.anchored += seg.anchor.is_some() as usize;
    let floats = match &seg.body {
        SegmentBody::Dense { floats, .. } | SegmentBody::Sparse { floats, .. } | SegmentBody::Predictive { floats, .. } => floats,
    };
    let n = seg.anchor.iter().flatten().chain(&seg.table).chain(floats).filter(|v| v.is_subnormal()).count();
    if n > 0 {
        pass.subnormal.get_or_insert((at, 0)).1 += n;
    }
    let anchor_at = at + 8 + 12;
    let table_at = anchor_at + if seg.anchor.is_some() { 4 * m as u64 } else { 0 };
    let label = format!("segment {s} (frames {}..{})", seg.first_frame, seg.first_frame + seg.rows as u32 - 1);
    let l = seg.table.len();
    pass.widest_table = pass.widest_table.max(l);
    let indices = match &seg.body {
        SegmentBody::Dense { indices, .. } | SegmentBody::Sparse { indices, .. } => indices,
        // Mode 2 has no table; the table checks below see nothing to report.
        SegmentBody::Predictive { .. } => &Vec::new(),
    };
    pass.index_cells += indices.len();
    let mut used = vec![false; l];
    for &i in indices {
        used[i as usize] = true;
    }
    let unused: Vec<usize> = (0..l).filter(|&i| !used[i]).collect();
    if !unused.is_empty() {
        let list: Vec<String> = unused.iter().take(8).map(|i| i.to_string()).collect();
        let more = if unused.len() > 8 { ", ..." } else { "" };
        pass.note("W_UNUSED_TABLE_ENTRIES", Severity::Warning, table_at + 4 * unused[0] as u64, || {
            format!("{label}: {} of {l} table entries are never used (entries {}{more}); they cost {} bytes", unused.len(), list.join(", "), 4 * unused.len())
        });
    }
    let mut seen = alloc::collections::BTreeMap::new();
    let mut dups = 0;
    let mut first_dup = None;
    for (i, v) in seg.table.iter().enumerate() {
        if seen.insert(v.to_bits(), i).is_some() {
            dups += 1;
            first_dup.get_or_insert(i);
        }
    }
    if let Some(i) = first_dup {
        pass.note("I_DUPLICATE_TABLE_ENTRIES", Severity::Info, table_at + 4 * i as u64, || {
            format!("{label}: {dups} table entries repeat an earlier entry's value")
        });
    }
    if let Some(a) = &seg.anchor {
        let diff: Vec<usize> = (0..m).filter(|&j| a[j].to_bits() != pose[h.column_order[j] as usize].to_bits()).collect();
        if let Some(&j) = diff.first() {
            let c = h.column_order[j] as usize;
            pass.note("W_ANCHOR_MISMATCH", Severity::Warning, anchor_at + 4 * j as u64, || {
                format!(
                    "{label}: the anchor differs from the continuously decoded pose in {} of {m} columns (first: column {j}, DOF {c}: anchor {:e}, decoded {:e}); decoding from here and from frame 0 gives different frames",
                    diff.len(),
                    a[j],
                    pose[c]
                )
            });
        }
        for (j, &c) in h.column_order.iter().enumerate() {
            pose[c as usize] = a[j];
        }
    }
    if let Some((current, other, other_size, size)) = cheaper_mode(h, seg, pose) {
        pass.note("I_SEGMENT_MODE_NOT_SMALLEST", Severity::Info, at, || {
            format!("{label} is {current} ({size} payload bytes); {other} coding would take {other_size} bytes for the same frames")
        });
    }
}

/// Warnings and infos for a file both readers accepted: those of the file as a whole,
/// then the segments' (found by [`model_pass`]).
fn advise(bytes: &[u8], pass: &ModelPass, chunks: &[ChunkInfo], issues: &mut Vec<Issue>) {
    let file = &pass.file;
    let h = &file.header;
    let head_at = chunks.first().map_or(8, |c| c.offset) + 8;
    let w = h.index_width();
    let src = h.source_dofs as usize;
    let mask_len = src.div_ceil(8);

    if h.version_minor > VERSION_MINOR_PREFIX {
        issues.push(issue("I_MINOR_VERSION", Severity::Info, head_at + 1, format!("version 1.{} is newer than 1.4; it is read as 1.4", h.version_minor)));
    }
    if let (Some(s), true) = (pass.first_prefix, h.version_minor < VERSION_MINOR_PREFIX) {
        issues.push(issue(
            "W_PREFIX_MODE_BEFORE_1_4",
            Severity::Warning,
            head_at + 1,
            format!(
                "segment {s} is prefix-coded (mode 3, SIB 1.4) but the file says version 1.{}; a 1.0-1.3 decoder rejects it (set version_minor to 4)",
                h.version_minor
            ),
        ));
    }
    if h.columns_sorted && h.version_minor < VERSION_MINOR_SORTED_COLUMNS {
        issues.push(issue(
            "W_SORTED_COLUMNS_BEFORE_1_3",
            Severity::Warning,
            head_at + 1,
            format!(
                "the columns are sorted (profile bit 6, SIB 1.3) but the file says version 1.{}; a 1.0-1.2 decoder rejects it (set version_minor to 3)",
                h.version_minor
            ),
        ));
    }
    if h.pose_masked && h.version_minor < VERSION_MINOR_MASKED_POSE {
        issues.push(issue(
            "W_MASKED_POSE_BEFORE_1_2",
            Severity::Warning,
            head_at + 1,
            format!(
                "the initial pose is masked (profile bit 7, SIB 1.2) but the file says version 1.{}; a 1.0 or 1.1 decoder rejects it (set version_minor to 2)",
                h.version_minor
            ),
        ));
    }
    if h.version_minor == 0 {
        if let Some(s) = pass.first_predictive {
            issues.push(issue(
                "W_PREDICTIVE_IN_1_0",
                Severity::Warning,
                head_at + 1,
                format!("segment {s} is predictive (mode 2, SIB 1.1) but the file says version 1.0; a 1.0 decoder rejects it (set version_minor to 1)"),
            ));
        }
    }
    // Unknown ancillary chunks.
    for c in chunks.iter().skip(1) {
        let t = c.chunk_type.as_bytes();
        if t[0].is_ascii_lowercase() && c.chunk_type != "skel" {
            issues.push(issue(
                "I_UNKNOWN_ANCILLARY_CHUNK",
                Severity::Info,
                c.offset,
                format!("ancillary chunk `{}` ({} bytes) is not defined by SIB 1.3 and was skipped", c.chunk_type, c.length),
            ));
        }
    }
    match &file.skeleton {
        None => {
            let at = chunks.get(1).map_or(bytes.len() as u64, |c| c.offset);
            issues.push(issue("I_NO_SKELETON", Severity::Info, at, "no skel chunk: the DOFs have no skeleton or names"));
        }
        Some((skel, _)) => {
            let mut named = vec![false; src];
            for ch in skel.joints.iter().flat_map(|j| &j.channels) {
                named[ch.dof] = true;
            }
            let missing = named.iter().filter(|n| !**n).count();
            if missing > 0 {
                let at = chunks.iter().find(|c| c.chunk_type == "skel").map_or(0, |c| c.offset);
                let first = named.iter().position(|n| !*n).unwrap_or(0);
                issues.push(issue(
                    "I_DOFS_WITHOUT_CHANNEL",
                    Severity::Info,
                    at,
                    format!("{missing} of {src} source DOFs have no channel in the skeleton (first: DOF {first})"),
                ));
            }
        }
    }

    // Subnormal values stored anywhere. (A subnormal is never +0.0, so in a masked
    // pose it is stored, after the values of the set bits before it: the offset is
    // counted from the file's own pose_mask, which may also mark +0.0 values.)
    let pose_at = head_at + 24 + mask_len as u64 + h.column_order_len() as u64;
    let is_sub = |v: &f32| v.is_subnormal();
    let value_at = |k: usize| -> u64 {
        if !h.pose_masked {
            return pose_at + 4 * k as u64;
        }
        let from = pose_at as usize;
        let pose_mask = bytes.get(from..from + mask_len).unwrap_or(&[]);
        let before = (0..k).filter(|&i| crate::format::bit(pose_mask, i)).count();
        pose_at + mask_len as u64 + 4 * before as u64
    };
    let mut subnormal = h.initial_pose.iter().position(is_sub).map(|k| (value_at(k), h.initial_pose.iter().filter(|v| is_sub(v)).count()));
    if let Some((at, n)) = pass.subnormal {
        subnormal.get_or_insert((at, 0)).1 += n;
    }
    if let Some((at, n)) = subnormal {
        issues.push(issue(
            "I_SUBNORMAL_VALUES",
            Severity::Info,
            at,
            format!("{n} stored values are subnormal: a decoder that flushes subnormals to zero will not be bit-exact"),
        ));
    }

    // Per segment: unused/duplicate table entries, anchors, the cheaper mode.
    issues.extend(pass.issues.iter().cloned());
    issues.extend(pass.omitted_issues());
    let (widest_table, index_cells) = (pass.widest_table, pass.index_cells);
    if w > 1 && widest_table <= 256 && index_cells > 0 {
        let narrow = (1..=MAX_INDEX_BITS).find(|&b| widest_table <= 1 << b).unwrap_or(8);
        issues.push(issue(
            "W_INDEX_WIDER_THAN_NEEDED",
            Severity::Warning,
            head_at + 3,
            format!(
                "index_bits is {} but no table has more than {widest_table} entries: with index_bits {narrow} each of the {index_cells} indices would take 1 byte instead of {w}",
                h.index_bits
            ),
        ));
    }
}

/// If the other coding mode stores segment `seg` in fewer bytes with bit-identical
/// frames: (current mode, other mode, other size, current size). `pose` is the pose
/// before the first row (anchor applied).
fn cheaper_mode(h: &FileHeader, seg: &Segment, mut pose: Vec<f32>) -> Option<(&'static str, &'static str, usize, usize)> {
    let (m, f, w) = (h.coded_dofs(), h.fdf as usize, h.index_width());
    let cols = &h.column_order;
    let rows = seg.rows as usize;
    let anchored = seg.anchor.is_some();
    let l = seg.table.len();
    if let SegmentBody::Predictive { .. } = seg.body {
        // A table mode cannot code a predictive segment's values exactly in general
        // (and its residuals are not kept: see `model_pass`).
        return None;
    }
    let size = seg.payload_len(h);
    match &seg.body {
        SegmentBody::Dense { floats, indices } => {
            // Sparse: drop every value whose addition leaves the pose's bits unchanged.
            let (mut pf, mut pi) = (0, 0);
            for r in 0..rows {
                for j in 0..m {
                    let v = if j < f { floats[r * f + j] } else { seg.table[indices[r * (m - f) + j - f] as usize] };
                    let c = cols[j] as usize;
                    let sum = pose[c] + v;
                    if sum.to_bits() != pose[c].to_bits() {
                        if j < f {
                            pf += 1;
                        } else {
                            pi += 1;
                        }
                    }
                    pose[c] = sum;
                }
            }
            let other = sparse_payload_len(m, w, rows, l, anchored, pf, pi);
            (other < size).then_some(("dense", "sparse", other, size))
        }
        SegmentBody::Sparse { masks, floats, indices } => {
            // Dense: a dropped index column needs a table entry that adds nothing:
            // -0.0 always, +0.0 unless the pose value is -0.0.
            let has_neg_zero = seg.table.iter().any(|v| v.to_bits() == 0x8000_0000);
            let has_pos_zero = seg.table.iter().any(|v| v.to_bits() == 0);
            let mask_len = m.div_ceil(8);
            let (mut fi, mut ii) = (0, 0);
            let mut need_entry = false;
            for r in 0..rows {
                let mask = &masks[r * mask_len..(r + 1) * mask_len];
                for j in 0..m {
                    let c = cols[j] as usize;
                    let present = (mask[j >> 3] >> (j & 7)) & 1 == 1;
                    if present {
                        let v = if j < f {
                            fi += 1;
                            floats[fi - 1]
                        } else {
                            ii += 1;
                            seg.table[indices[ii - 1] as usize]
                        };
                        pose[c] += v;
                    } else if j >= f && !has_neg_zero && !(has_pos_zero && pose[c].to_bits() != 0x8000_0000) {
                        need_entry = true;
                    }
                }
            }
            let l2 = l + need_entry as usize;
            if l2 > 1usize << h.index_bits {
                return None;
            }
            let other = dense_payload_len(m, f, w, rows, l2, anchored);
            (other < size).then_some(("sparse", "dense", other, size))
        }
        // A table mode cannot code a predictive segment's values exactly in general.
        SegmentBody::Predictive { .. } => None,
    }
}

impl Report {
    /// The report as text: one line per issue (`severity code @offset message`).
    pub fn to_text(&self, file: &str) -> String {
        let mut s = String::new();
        match self.compact.as_ref().map(|c| c.expansion_bytes) {
            Some(Some(n)) => s.push_str(&format!(
                "container: compact (SIB 1.5), {} bytes; its expansion, a SIB file of {n} bytes, is validated; offsets are the compact file's\n",
                self.file_size
            )),
            Some(None) => {
                s.push_str(&format!("container: compact (SIB 1.5), {} bytes; it does not expand: the error is at a compact offset\n", self.file_size))
            }
            None => {}
        }
        for i in &self.issues {
            s.push_str(&format!("{:<7} {:<28} @{:<8} {}\n", i.severity.name(), i.code, i.offset, i.message));
        }
        s.push_str(&format!(
            "{file}: {} ({} error{}, {} warning{}, {} info{})\n",
            if self.valid { "valid" } else { "INVALID" },
            self.errors,
            if self.errors == 1 { "" } else { "s" },
            self.warnings,
            if self.warnings == 1 { "" } else { "s" },
            self.infos,
            if self.infos == 1 { "" } else { "s" },
        ));
        s
    }
}
