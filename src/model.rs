//! An owned model of a SIB file, read and written with binrw.
//!
//! This is the second, independent reader of the format: it parses with binrw into
//! owned structures and checks every rule of the spec itself, while
//! [`super::decoder`] parses with nom and decodes on the fly. The two must accept
//! exactly the same files, produce the same frames, and reject the same files with
//! the same error code and offset (tested on every file the suite builds, and
//! fuzzed by the `differential` target).
//!
//! The writer is canonical: one model gives one byte sequence (`HEAD`, `skel`,
//! ancillary chunks in their recorded places, `SEGM`s, `DONE`).

#[allow(unused_imports)]
use crate::prelude::*;

use binrw::io::Cursor as IoCursor;
use binrw::{BinRead, BinWrite};

use crate::error::{err, ErrorCode, SibError};
use crate::format::FrameRate;
use crate::format::*;
use crate::limits::Limits;
use crate::predictive::{
    apply_row, check_stream, encode_residuals, has_stream, step_of_code, ColumnCoding, Predictor, ResidualCoder, RowDecoder, MODEL_COUNT, STREAM_HEAD,
};
use crate::prefix::encode_prefix_stream;
use crate::skel::write_skel;
use crate::skel::Skeleton;

#[derive(BinRead, BinWrite, Debug)]
#[brw(little)]
struct ChunkFrame {
    length: u32,
    chunk_type: [u8; 4],
}

#[derive(BinRead, BinWrite, Debug)]
#[brw(little)]
struct HeadFixed {
    version_major: u8,
    version_minor: u8,
    profile: u8,
    index_bits: u8,
    rate_num: u32,
    rate_den: u32,
    frame_count: u32,
    source_dofs: u16,
    coded_dofs: u16,
    fdf: u16,
    segment_frames: u16,
}

#[derive(BinRead, BinWrite, Debug)]
#[brw(little)]
struct SegFixed {
    first_frame: u32,
    row_count: u16,
    mode: u8,
    flags: u8,
    table_len: u32,
}

/// The rows of a segment.
#[derive(Clone, Debug, PartialEq)]
pub enum SegmentBody {
    /// `rows * F` floats and `rows * (m - F)` indices, row by row.
    Dense {
        /// `rows * F` float differences, row by row.
        floats: Vec<f32>,
        /// `rows * (m - F)` table indices, row by row.
        indices: Vec<u16>,
    },
    /// `rows * ceil(m/8)` mask bytes; the floats and indices present, in file order.
    Sparse {
        /// `rows * ceil(m/8)` row-mask bytes.
        masks: Vec<u8>,
        /// The float differences present (mask bits below `F`), in file order.
        floats: Vec<f32>,
        /// The indices present (mask bits from `F` on), in file order.
        indices: Vec<u16>,
    },
    /// SIB 1.1 mode 2: per coded column `j >= F` its coding, `rows * F` float
    /// differences, and `rows * (m - F)` residuals row by row (0 where the column's
    /// model is 0). The writer entropy-codes the residuals (canonical rANS stream).
    Predictive {
        /// Per predicted column `j = F..m`: step, predictor, model.
        columns: Vec<ColumnCoding>,
        /// `rows * F` float differences, row by row.
        floats: Vec<f32>,
        /// `rows * (m - F)` quantized residuals, row by row.
        residuals: Vec<i32>,
        /// How the residuals are coded: mode 2 (rANS) or mode 3 (prefix codes).
        coder: ResidualCoder,
    },
}

/// One `SEGM` chunk.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// The first frame it reconstructs, `1 + s·n_d` (R-SEG-1).
    pub first_frame: u32,
    /// `row_count` `r` (R-SEG-2).
    pub rows: u16,
    /// Absolute values of the coded columns (column order) before the first row.
    pub anchor: Option<Vec<f32>>,
    /// The lookup table (empty in a predictive segment).
    pub table: Vec<f32>,
    /// The rows.
    pub body: SegmentBody,
}

impl Segment {
    /// The coding mode of the body.
    pub fn mode(&self) -> CodingMode {
        match self.body {
            SegmentBody::Dense { .. } => CodingMode::Dense,
            SegmentBody::Sparse { .. } => CodingMode::Sparse,
            SegmentBody::Predictive { coder, .. } => coder.mode(),
        }
    }

    /// Payload bytes of this segment in the file (spec 5.1, 5.2, 5.3). For a
    /// predictive segment this entropy-codes the residuals (an unencodable or
    /// inconsistent body counts an empty stream).
    pub fn payload_len(&self, header: &FileHeader) -> usize {
        let (m, f, w) = (header.coded_dofs(), header.fdf as usize, header.index_width());
        match &self.body {
            SegmentBody::Dense { .. } => dense_payload_len(m, f, w, self.rows as usize, self.table.len(), self.anchor.is_some()),
            SegmentBody::Sparse { floats, indices, .. } => {
                sparse_payload_len(m, w, self.rows as usize, self.table.len(), self.anchor.is_some(), floats.len(), indices.len())
            }
            SegmentBody::Predictive { columns, residuals, coder, .. } => {
                // (Only a consistent model has a stream: the stream writers need one
                // residual per row and column.)
                let consistent = residuals.len() == self.rows as usize * columns.len();
                let stream = if consistent { encode_stream(*coder, columns, self.rows as usize, residuals).map_or(0, |s| s.len()) } else { 0 };
                predictive_payload_len(m, f, self.rows as usize, self.anchor.is_some(), stream) + 4 * self.table.len()
            }
        }
    }
}

/// The stream of a predictive segment's residuals: mode 2's rANS or mode 3's prefix
/// codes.
fn encode_stream(coder: ResidualCoder, columns: &[ColumnCoding], rows: usize, residuals: &[i32]) -> Result<Vec<u8>, crate::predictive::Unencodable> {
    match coder {
        ResidualCoder::Rans => encode_residuals(columns, rows, residuals),
        ResidualCoder::Prefix => encode_prefix_stream(columns, rows, residuals),
    }
}

/// An ancillary chunk the model does not interpret, kept so a tool can copy it.
#[derive(Clone, Debug, PartialEq)]
pub struct AncillaryChunk {
    /// How many `SEGM` chunks precede it.
    pub after_segments: usize,
    /// Its type (first letter lowercase).
    pub chunk_type: [u8; 4],
    /// Its payload.
    pub data: Vec<u8>,
}

/// A whole SIB file as owned data.
#[derive(Clone, Debug, PartialEq)]
pub struct SibFile {
    /// The `HEAD` chunk.
    pub header: FileHeader,
    /// The `skel` chunk: the skeleton and each joint's hierarchy level.
    pub skeleton: Option<(Skeleton, Vec<u8>)>,
    /// The `SEGM` chunks, in order.
    pub segments: Vec<Segment>,
    /// Unknown ancillary chunks, with their positions.
    pub ancillary: Vec<AncillaryChunk>,
}

fn binrw_never_fails<T>(r: binrw::BinResult<T>) -> T {
    // Reads below happen only after the bytes were proven present; writes go to a Vec.
    r.expect("binrw on bytes known to be present / into a Vec cannot fail")
}

fn f32_at(p: &[u8], o: usize) -> f32 {
    f32::from_le_bytes([p[o], p[o + 1], p[o + 2], p[o + 3]])
}

/// Read `count` finite f32 values from `p` at `o`, erroring at the first non-finite.
fn finite_run(p: &[u8], o: usize, count: usize, base: u64, what: &str) -> Result<Vec<f32>, SibError> {
    let mut out = Vec::with_capacity(count);
    for i in 0..count {
        let v = f32_at(p, o + 4 * i);
        if !v.is_finite() {
            return err(ErrorCode::NonFinite, base + (o + 4 * i) as u64, format!("{what} is not finite"));
        }
        out.push(v);
    }
    Ok(out)
}

/// What [`read_each`] reports while it reads.
pub(crate) enum ModelVisit<'a> {
    /// A frame of the segment being read (frame 0, the initial pose, is not sent).
    Frame(&'a [f32]),
    /// A segment, read and checked, after its frames.
    Segment(Segment),
}

impl SibFile {
    /// Read and fully validate a file (strict mode: the first error is returned).
    ///
    /// The model holds every segment's values; mode-2 residuals (4 bytes each, which
    /// a stream may code in zero bits) are charged to `limits.max_alloc_bytes` before
    /// they are decoded.
    pub fn read(bytes: &[u8], limits: &Limits) -> Result<SibFile, SibError> {
        let mut segments = Vec::new();
        let mut file = read_each(bytes, limits, true, &mut |v| {
            if let ModelVisit::Segment(s) = v {
                segments.push(s)
            }
        })?;
        file.segments = segments;
        Ok(file)
    }
}

/// [`SibFile::read`] one segment at a time: each segment's frames and then the
/// segment itself go to `visit` and are not kept (the returned model has no
/// segments). With `keep_residuals` false, a predictive segment's residuals are
/// checked and decoded row by row but not stored (its `residuals` are empty), so the
/// memory is one segment's values + O(m), whatever the frame count.
pub(crate) fn read_each(bytes: &[u8], limits: &Limits, keep_residuals: bool, visit: &mut dyn FnMut(ModelVisit<'_>)) -> Result<SibFile, SibError> {
    {
        let len = bytes.len();
        if len < 8 {
            return if SIGNATURE.starts_with(bytes) {
                err(ErrorCode::Truncated, len as u64, "input ends inside the signature")
            } else {
                err(ErrorCode::BadSignature, 0, "not a SIB file")
            };
        }
        if bytes[..8] != SIGNATURE {
            return err(ErrorCode::BadSignature, 0, "not a SIB file");
        }
        let mut pos = 8usize;
        let mut header: Option<FileHeader> = None;
        let mut skeleton = None;
        let mut segment_count = 0usize;
        let mut budget = limits.max_alloc_bytes;
        let mut ancillary = Vec::new();
        let mut pose: Vec<f32> = Vec::new();
        let mut frames_done = 1u32;
        loop {
            if len - pos < 8 {
                return err(ErrorCode::Truncated, len as u64, "input ends before the DONE chunk");
            }
            let mut cur = IoCursor::new(&bytes[pos..]);
            let frame = binrw_never_fails(ChunkFrame::read(&mut cur));
            let ty = frame.chunk_type;
            if !ty.iter().all(u8::is_ascii_alphabetic) {
                return err(ErrorCode::BadChunkType, pos as u64 + 4, "chunk type is not four ASCII letters");
            }
            if frame.length > limits.max_chunk_bytes {
                return err(ErrorCode::LimitExceeded, pos as u64, "chunk length exceeds the limit");
            }
            let plen = frame.length as usize;
            if plen.checked_add(4).is_none_or(|need| len - pos - 8 < need) {
                return err(ErrorCode::Truncated, len as u64, "input ends inside a chunk");
            }
            let payload = &bytes[pos + 8..pos + 8 + plen];
            let stored = binrw_never_fails(u32::read_le(&mut IoCursor::new(&bytes[pos + 8 + plen..])));
            let mut crc = crc32fast::Hasher::new();
            crc.update(&ty);
            crc.update(payload);
            if crc.finalize() != stored {
                return err(ErrorCode::BadCrc, (pos + 8 + plen) as u64, "chunk CRC does not match");
            }
            let at = pos as u64;
            let base = at + 8;
            let Some(h) = header.as_ref() else {
                if ty != HEAD {
                    return err(ErrorCode::MissingHeader, at, "first chunk is not HEAD");
                }
                let h = read_head(payload, base, limits)?;
                pose = h.initial_pose.clone();
                header = Some(h);
                pos += 12 + plen;
                continue;
            };
            match &ty {
                b"HEAD" => return err(ErrorCode::DuplicateHeader, at, "a second HEAD chunk"),
                b"skel" => {
                    if segment_count != 0 || skeleton.is_some() {
                        return err(ErrorCode::ChunkOrder, at, "skel must come once, before the first SEGM");
                    }
                    skeleton = Some(crate::model_skel::read_skel(payload, base, h.source_dofs as usize, limits)?);
                }
                b"SEGM" => {
                    let (seg, stream) = read_segment(payload, base, h, frames_done, keep_residuals.then_some(&mut budget))?;
                    if !apply_segment(h, &seg, stream, &mut pose, &mut |p| visit(ModelVisit::Frame(p))) {
                        return err(ErrorCode::Overflow, at, "a reconstructed value is not finite");
                    }
                    frames_done += seg.rows as u32;
                    segment_count += 1;
                    visit(ModelVisit::Segment(seg));
                }
                b"DONE" => {
                    if plen != 0 {
                        return err(ErrorCode::BadField, base, "DONE payload must be empty");
                    }
                    if frames_done < h.frame_count {
                        return err(ErrorCode::FrameCount, at, "DONE before the last frame");
                    }
                    let end = pos + 12;
                    if end != len {
                        return err(ErrorCode::TrailingData, end as u64, "bytes after the DONE chunk");
                    }
                    break;
                }
                t if t[0].is_ascii_uppercase() => return err(ErrorCode::UnknownCriticalChunk, at, "unknown critical chunk"),
                t => ancillary.push(AncillaryChunk { after_segments: segment_count, chunk_type: *t, data: payload.to_vec() }),
            }
            pos += 12 + plen;
        }
        // (The loop breaks only at DONE, which comes after HEAD.)
        let header = header.ok_or_else(|| SibError::new(ErrorCode::MissingHeader, 8, "no HEAD chunk"))?;
        Ok(SibFile { header, skeleton, segments: Vec::new(), ancillary })
    }
}

impl SibFile {
    /// The canonical bytes of this model, after checking that they form a valid file
    /// that a decoder with the default limits (spec 8) accepts ([ENC-2]): the bytes
    /// are read back with [`SibFile::read`] and [`Limits::default`], so any rule of the
    /// spec the model breaks is reported with its code. Errors in the model that bytes
    /// cannot carry (predictive residuals that do not fit) are reported at offset 0.
    pub fn write(&self) -> Result<Vec<u8>, SibError> {
        self.write_with(&Limits::default())
    }

    /// The canonical bytes of this model, after checking that they form a valid file
    /// within `limits` (as [`SibFile::write`] with other limits). Limits above
    /// [`Limits::default`], e.g. [`Limits::unlimited`], can produce a non-portable file
    /// that default decoders reject; only callers that ask for one should pass them.
    pub fn write_with(&self, limits: &Limits) -> Result<Vec<u8>, SibError> {
        // A masked pose writes a mask of the values present, so a pose of the wrong
        // length would still give a consistent HEAD (missing values read as +0.0):
        // refuse it here, as the unmasked layout's length check does on reading.
        let h = &self.header;
        if h.pose_masked && h.initial_pose.len() != h.source_dofs as usize {
            return err(ErrorCode::BadLength, 0, format!("initial_pose has {} values for {} source DOFs", h.initial_pose.len(), h.source_dofs));
        }
        // Sorted columns (R-HEAD-16) write no column order, so one that is not
        // increasing would be read back as another: refuse it.
        if h.columns_sorted && !h.column_order_is_sorted() {
            return err(ErrorCode::BadDofMask, 0, "columns_sorted is set but column_order is not increasing");
        }
        for (s, seg) in self.segments.iter().enumerate() {
            if let SegmentBody::Predictive { columns, residuals, .. } = &seg.body {
                let expect = seg.rows as usize * columns.len();
                if residuals.len() != expect || columns.len() != self.header.coded_dofs().saturating_sub(self.header.fdf as usize) {
                    return err(
                        ErrorCode::BadLength,
                        0,
                        format!("segment {s}: {} residuals and {} column codings for {expect} values", residuals.len(), columns.len()),
                    );
                }
                if let Err(e) = encode_residuals(columns, seg.rows as usize, residuals) {
                    return err(ErrorCode::BadField, 0, format!("segment {s}: residuals cannot be coded: {e:?}"));
                }
            }
        }
        let bytes = self.to_bytes_unchecked();
        SibFile::read(&bytes, limits)?;
        Ok(bytes)
    }

    /// The canonical bytes, without validation (for building invalid test vectors).
    ///
    /// Total: any model gives bytes. Where a model's parts do not fit each other the
    /// bytes hold what is there (missing values are not invented, except that a
    /// sparse row short of a present value writes NaN or index `0xFFFF`, and a
    /// predictive body whose residuals cannot be coded writes no stream), which
    /// [`SibFile::write`] would reject.
    pub fn to_bytes_unchecked(&self) -> Vec<u8> {
        let mut out = IoCursor::new(Vec::new());
        binrw_never_fails(SIGNATURE.write(&mut out));
        let h = &self.header;
        write_chunk(&mut out, HEAD, &head_payload(h));
        if let Some((skel, levels)) = &self.skeleton {
            // A skeleton that does not fit the layout is written empty, which the
            // validating `write` then rejects with BAD_SKELETON.
            write_chunk(&mut out, SKEL, &write_skel(skel, levels).unwrap_or_default());
        }
        for k in 0..=self.segments.len() {
            for a in self.ancillary.iter().filter(|a| a.after_segments == k) {
                write_chunk(&mut out, a.chunk_type, &a.data);
            }
            if let Some(seg) = self.segments.get(k) {
                write_chunk(&mut out, SEGM, &segment_payload(h, seg));
            }
        }
        write_chunk(&mut out, DONE, &[]);
        out.into_inner()
    }

    /// The decoded frames: `n * M` values, frame by frame (spec 7.1).
    ///
    /// Total: for a model whose parts do not fit each other (possible only for one
    /// built by hand; [`SibFile::read`] gives consistent models) the output stops
    /// before the first segment that does not fit the header, or is empty when the
    /// header itself is inconsistent. [`SibFile::try_frames`] reports that case.
    pub fn frames(&self) -> Vec<f32> {
        let mut out = Vec::new();
        let _ = self.frames_into(&mut out);
        out
    }

    /// The decoded frames, or which part of the model does not fit (a `BAD_FIELD`,
    /// `BAD_LENGTH`, `BAD_DOF_MASK` or `INDEX_OUT_OF_RANGE` at offset 0 naming the
    /// segment). Only the model's shape is checked, not every rule of the spec: a
    /// consistent model whose values overflow decodes to its non-finite frames.
    pub fn try_frames(&self) -> Result<Vec<f32>, SibError> {
        let mut out = Vec::new();
        self.frames_into(&mut out)?;
        Ok(out)
    }

    fn frames_into(&self, out: &mut Vec<f32>) -> Result<(), SibError> {
        let h = &self.header;
        header_fits(h)?;
        let m = h.source_dofs as usize;
        let rows: usize = self.segments.iter().map(|s| s.rows as usize).sum();
        // A hint only: a hand-built model may claim more than memory holds.
        let _ = out.try_reserve(rows.saturating_add(1).saturating_mul(m));
        let mut pose = h.initial_pose.clone();
        out.extend_from_slice(&pose);
        for (s, seg) in self.segments.iter().enumerate() {
            segment_fits(h, seg).map_err(|e| SibError::new(e.code, 0, format!("segment {s}: {}", e.message)))?;
            for_each_row(h, seg, None, &mut pose, &mut |p| out.extend_from_slice(p));
        }
        Ok(())
    }
}

/// Whether a header's parts fit each other as [`for_each_row`] needs: the initial
/// pose has `M` values, every column order entry is below `M`, `F <= m`.
fn header_fits(h: &FileHeader) -> Result<(), SibError> {
    let src = h.source_dofs as usize;
    if h.initial_pose.len() != src {
        return err(ErrorCode::BadLength, 0, format!("initial_pose has {} values for {src} source DOFs", h.initial_pose.len()));
    }
    if let Some(j) = h.column_order.iter().position(|&k| k as usize >= src) {
        return err(ErrorCode::BadDofMask, 0, format!("column_order[{j}] is not below source_dofs {src}"));
    }
    if h.fdf as usize > h.coded_dofs() {
        return err(ErrorCode::BadField, 0, format!("fdf {} exceeds coded_dofs {}", h.fdf, h.coded_dofs()));
    }
    Ok(())
}

/// Whether a segment's parts fit the header as [`for_each_row`] needs (lengths of
/// the anchor and of the body's vectors, indices inside the table).
fn segment_fits(h: &FileHeader, seg: &Segment) -> Result<(), SibError> {
    let (m, f, rows) = (h.coded_dofs(), h.fdf as usize, seg.rows as usize);
    let count = |what: &str, got: usize, want: usize| {
        if got == want {
            Ok(())
        } else {
            err(ErrorCode::BadLength, 0, format!("{what}: {got} values, the header and row count say {want}"))
        }
    };
    let indices_fit = |indices: &[u16]| match indices.iter().position(|&i| i as usize >= seg.table.len()) {
        Some(k) => err(ErrorCode::IndexOutOfRange, 0, format!("index {k} is {}, the table has {} entries", indices[k], seg.table.len())),
        None => Ok(()),
    };
    if let Some(a) = &seg.anchor {
        count("anchor", a.len(), m)?;
    }
    match &seg.body {
        SegmentBody::Dense { floats, indices } => {
            count("floats", floats.len(), rows * f)?;
            count("indices", indices.len(), rows * (m - f))?;
            indices_fit(indices)
        }
        SegmentBody::Sparse { masks, floats, indices } => {
            let mask_len = m.div_ceil(8);
            count("mask bytes", masks.len(), rows * mask_len)?;
            let (mut pf, mut pi) = (0, 0);
            for row in masks.chunks(mask_len.max(1)) {
                pf += (0..f).filter(|&j| bit(row, j)).count();
                pi += (f..m).filter(|&j| bit(row, j)).count();
            }
            count("floats", floats.len(), pf)?;
            count("indices", indices.len(), pi)?;
            indices_fit(indices)
        }
        SegmentBody::Predictive { columns, floats, residuals, .. } => {
            count("column codings", columns.len(), m - f)?;
            count("floats", floats.len(), rows * f)?;
            count("residuals", residuals.len(), rows * columns.len())
        }
    }
}

fn write_chunk(out: &mut IoCursor<Vec<u8>>, chunk_type: [u8; 4], payload: &[u8]) {
    binrw_never_fails(ChunkFrame { length: payload.len() as u32, chunk_type }.write(out));
    binrw_never_fails(payload.write(out));
    let mut crc = crc32fast::Hasher::new();
    crc.update(&chunk_type);
    crc.update(payload);
    binrw_never_fails(crc.finalize().write_le(out));
}

fn head_payload(h: &FileHeader) -> Vec<u8> {
    let mut out = IoCursor::new(Vec::with_capacity(h.head_payload_len()));
    let fixed = HeadFixed {
        version_major: VERSION_MAJOR,
        version_minor: h.version_minor,
        profile: h.profile_byte(),
        index_bits: h.index_bits,
        rate_num: h.frame_rate.num,
        rate_den: h.frame_rate.den,
        frame_count: h.frame_count,
        source_dofs: h.source_dofs,
        coded_dofs: h.column_order.len() as u16,
        fdf: h.fdf,
        segment_frames: h.segment_frames,
    };
    binrw_never_fails(fixed.write(&mut out));
    binrw_never_fails(h.dof_mask().write(&mut out));
    if !h.columns_sorted {
        binrw_never_fails(h.column_order.write_le(&mut out));
    }
    if h.pose_masked {
        // SIB 1.2 (R-HEAD-15): the mask of the values that are not +0.0 (bit for bit,
        // so a -0.0 is stored), then those values in increasing k.
        binrw_never_fails(h.pose_mask().write(&mut out));
        let stored: Vec<f32> = h.initial_pose.iter().copied().filter(|v| v.to_bits() != 0).collect();
        binrw_never_fails(stored.write_le(&mut out));
    } else {
        binrw_never_fails(h.initial_pose.write_le(&mut out));
    }
    out.into_inner()
}

fn write_index(out: &mut IoCursor<Vec<u8>>, width: usize, v: u16) {
    if width == 1 {
        binrw_never_fails((v as u8).write_le(out));
    } else {
        binrw_never_fails(v.write_le(out));
    }
}

fn segment_payload(h: &FileHeader, seg: &Segment) -> Vec<u8> {
    let (m, f, w) = (h.coded_dofs(), h.fdf as usize, h.index_width());
    // Capacity from the values present (not from the header's counts, which a
    // hand-built model may inflate; nor `payload_len`, which would code the stream).
    let present = match &seg.body {
        SegmentBody::Dense { floats, indices } => 4 * floats.len() + w * indices.len(),
        SegmentBody::Sparse { masks, floats, indices } => masks.len() + 4 * floats.len() + w * indices.len(),
        SegmentBody::Predictive { columns, floats, residuals, .. } => 3 * columns.len() + 4 * floats.len() + residuals.len(),
    };
    let fixed = SEGM_FIXED + 4 * seg.anchor.as_ref().map_or(0, Vec::len) + 4 * seg.table.len();
    let mut out = IoCursor::new(Vec::with_capacity(fixed + present));
    let fixed = SegFixed {
        first_frame: seg.first_frame,
        row_count: seg.rows,
        mode: seg.mode() as u8,
        flags: seg.anchor.is_some() as u8,
        table_len: seg.table.len() as u32,
    };
    binrw_never_fails(fixed.write(&mut out));
    if let Some(a) = &seg.anchor {
        binrw_never_fails(a.write_le(&mut out));
    }
    binrw_never_fails(seg.table.write_le(&mut out));
    match &seg.body {
        SegmentBody::Dense { floats, indices } => {
            let mut fl = floats.iter();
            let mut ix = indices.iter();
            for _ in 0..seg.rows {
                for v in fl.by_ref().take(f) {
                    binrw_never_fails(v.write_le(&mut out));
                }
                for &i in ix.by_ref().take(m.saturating_sub(f)) {
                    write_index(&mut out, w, i);
                }
            }
        }
        SegmentBody::Sparse { masks, floats, indices } => {
            let mask_len = m.div_ceil(8);
            let mut fl = floats.iter();
            let mut ix = indices.iter();
            for row in masks.chunks(mask_len.max(1)).take(seg.rows as usize) {
                binrw_never_fails(row.write(&mut out));
                for j in (0..m).filter(|&j| bit(row, j)) {
                    if j < f {
                        binrw_never_fails(fl.next().copied().unwrap_or(f32::NAN).write_le(&mut out));
                    } else {
                        write_index(&mut out, w, ix.next().copied().unwrap_or(u16::MAX));
                    }
                }
            }
        }
        SegmentBody::Predictive { columns, floats, residuals, coder } => {
            for c in columns {
                binrw_never_fails([c.step_code, c.predictor as u8, c.model].write(&mut out));
            }
            binrw_never_fails(floats.write_le(&mut out));
            // Unencodable residuals (only in deliberately invalid models) write no stream.
            let stream = if residuals.len() == seg.rows as usize * columns.len() {
                encode_stream(*coder, columns, seg.rows as usize, residuals).unwrap_or_default()
            } else {
                Vec::new()
            };
            binrw_never_fails(stream.write(&mut out));
        }
    }
    out.into_inner()
}

/// Validate a `HEAD` payload (spec section 4), independently of the nom decoder.
fn read_head(p: &[u8], base: u64, limits: &Limits) -> Result<FileHeader, SibError> {
    if p.len() < HEAD_FIXED {
        return err(ErrorCode::BadLength, base, "HEAD payload shorter than its fixed part");
    }
    let hf = binrw_never_fails(HeadFixed::read(&mut IoCursor::new(p)));
    if hf.version_major != VERSION_MAJOR {
        return err(ErrorCode::UnsupportedVersion, base, "unsupported major version");
    }
    // The profile byte: bit 7 POSE_MASKED (R-HEAD-15), bit 6 COLUMNS_SORTED
    // (R-HEAD-16), bits 0-5 the profile (R-HEAD-2).
    let pose_masked = hf.profile >= 0x80;
    let columns_sorted = (hf.profile / 0x40) % 2 == 1;
    let Some(profile) = Profile::from_code(hf.profile % 0x40) else { return err(ErrorCode::BadField, base + 2, "bad profile") };
    if hf.index_bits == 0 || hf.index_bits > MAX_INDEX_BITS {
        return err(ErrorCode::BadField, base + 3, "bad index_bits");
    }
    if hf.rate_num == 0 {
        return err(ErrorCode::BadField, base + 4, "rate_num is 0");
    }
    if hf.rate_den == 0 {
        return err(ErrorCode::BadField, base + 8, "rate_den is 0");
    }
    if hf.frame_count == 0 {
        return err(ErrorCode::BadField, base + 12, "frame_count is 0");
    }
    if hf.frame_count > limits.max_frames {
        return err(ErrorCode::LimitExceeded, base + 12, "frame_count over the limit");
    }
    let src = hf.source_dofs as usize;
    if src == 0 || (profile == Profile::Mpeg4Bap && hf.source_dofs > MPEG4_MAX_DOFS) {
        return err(ErrorCode::BadField, base + 16, "bad source_dofs");
    }
    if hf.source_dofs as u32 > limits.max_source_dofs {
        return err(ErrorCode::LimitExceeded, base + 16, "source_dofs over the limit");
    }
    if (hf.frame_count as u64) * (src as u64) * 4 > limits.max_decoded_bytes {
        return err(ErrorCode::LimitExceeded, base + 12, "decoded size over the limit");
    }
    if hf.coded_dofs > hf.source_dofs {
        return err(ErrorCode::BadField, base + 18, "coded_dofs > source_dofs");
    }
    if hf.fdf > hf.coded_dofs {
        return err(ErrorCode::BadField, base + 20, "fdf > coded_dofs");
    }
    if hf.segment_frames == 0 {
        return err(ErrorCode::BadField, base + 22, "segment_frames is 0");
    }
    let m = hf.coded_dofs as usize;
    let mask_len = src.div_ceil(8);
    // The column order's bytes: none when sorted (R-HEAD-16), else m u16.
    let order_bytes = if columns_sorted { 0 } else { 2 * m };
    let values_from = HEAD_FIXED + 2 * mask_len + order_bytes;
    // Masked (4.1 steps 12a, 12b): the pose mask must be there, then its first M bits
    // say how many values follow.
    let stored = if pose_masked {
        if p.len() < values_from {
            return err(ErrorCode::BadLength, base, "HEAD payload ends before the end of pose_mask");
        }
        let pm = &p[values_from - mask_len..values_from];
        let full: usize = pm[..src / 8].iter().map(|b| b.count_ones() as usize).sum();
        let tail = if src % 8 == 0 { 0 } else { (pm[src / 8] & ((1u8 << (src % 8)) - 1)).count_ones() as usize };
        Some(full + tail)
    } else {
        None
    };
    let want = match stored {
        Some(count) => values_from + 4 * count,
        None => HEAD_FIXED + mask_len + order_bytes + 4 * src,
    };
    if p.len() != want {
        return err(ErrorCode::BadLength, base, "HEAD payload length does not match its fields");
    }
    let mask = &p[HEAD_FIXED..HEAD_FIXED + mask_len];
    if !padding_is_zero(mask, src) {
        return err(ErrorCode::BadDofMask, base + HEAD_FIXED as u64, "dof_mask padding bits set");
    }
    if (0..src).filter(|&k| bit(mask, k)).count() != m {
        return err(ErrorCode::BadDofMask, base + 18, "coded_dofs differs from the dof_mask");
    }
    let order: Vec<u16> = if columns_sorted {
        (0..src).filter(|&k| bit(mask, k)).map(|k| k as u16).collect()
    } else {
        let mut cur = IoCursor::new(&p[HEAD_FIXED + mask_len..]);
        binrw_never_fails(Vec::<u16>::read_options(&mut cur, binrw::Endian::Little, binrw::VecArgs { count: m, inner: () }))
    };
    let mut used = vec![false; src];
    for (j, &k) in order.iter().enumerate() {
        let k = k as usize;
        if k >= src || !bit(mask, k) || used[k] {
            return err(ErrorCode::BadDofMask, base + (HEAD_FIXED + mask_len + 2 * j) as u64, "column_order entry invalid");
        }
        used[k] = true;
    }
    let initial_pose = match stored {
        None => finite_run(p, HEAD_FIXED + mask_len + order_bytes, src, base, "initial_pose value")?,
        Some(count) => {
            let pm = &p[values_from - mask_len..values_from];
            if !padding_is_zero(pm, src) {
                return err(ErrorCode::BadDofMask, base + (values_from - mask_len) as u64, "pose_mask padding bits set");
            }
            let values = finite_run(p, values_from, count, base, "stored initial value")?;
            // Scatter: the i-th stored value belongs to the i-th set bit; clear bits are +0.0.
            let mut next = values.into_iter();
            (0..src).map(|k| if bit(pm, k) { next.next().unwrap_or(0.0) } else { 0.0 }).collect()
        }
    };
    Ok(FileHeader {
        version_minor: hf.version_minor,
        profile,
        columns_sorted,
        pose_masked,
        index_bits: hf.index_bits,
        frame_rate: FrameRate::new(hf.rate_num, hf.rate_den),
        frame_count: hf.frame_count,
        source_dofs: hf.source_dofs,
        fdf: hf.fdf,
        segment_frames: hf.segment_frames,
        column_order: order,
        initial_pose,
    })
}

fn read_index(p: &[u8], o: usize, width: usize) -> u16 {
    if width == 1 {
        p[o] as u16
    } else {
        u16::from_le_bytes([p[o], p[o + 1]])
    }
}

/// What [`read_segment`] returns: the segment, and (residuals not stored) its mode-2
/// stream with the stream's file offset.
type SegmentRead<'p> = (Segment, Option<(&'p [u8], u64)>);

/// Validate a `SEGM` payload (spec section 5), independently of the nom decoder.
/// `keep`: the budget mode-2 residuals are charged to before they are stored; with
/// `None` they are checked but not stored, and the stream (with its offset) is
/// returned for [`for_each_row`] to decode again row by row.
fn read_segment<'p>(p: &'p [u8], base: u64, h: &FileHeader, next_frame: u32, keep: Option<&mut u64>) -> Result<SegmentRead<'p>, SibError> {
    if p.len() < SEGM_FIXED {
        return err(ErrorCode::BadLength, base, "SEGM payload shorter than its fixed part");
    }
    let sf = binrw_never_fails(SegFixed::read(&mut IoCursor::new(p)));
    let n = h.frame_count;
    if sf.first_frame != next_frame || sf.first_frame >= n {
        return err(ErrorCode::SegmentOrder, base, "segment out of order");
    }
    let rows = sf.row_count as usize;
    if rows != (h.segment_frames as u32).min(n - sf.first_frame) as usize {
        return err(ErrorCode::BadRowCount, base + 4, "wrong row_count");
    }
    let Some(mode) = CodingMode::from_code(sf.mode) else { return err(ErrorCode::UnknownCodingMode, base + 6, "unknown coding mode") };
    if sf.flags > 1 {
        return err(ErrorCode::BadField, base + 7, "reserved flag bits set");
    }
    let table_len = sf.table_len as usize;
    if sf.table_len as u64 > 1u64 << h.index_bits {
        return err(ErrorCode::BadTableLen, base + 8, "table_len over 2^b");
    }
    if mode.is_predictive() && table_len != 0 {
        return err(ErrorCode::BadTableLen, base + 8, "a predictive segment has no table: table_len must be 0");
    }
    let anchored = sf.flags == 1;
    let (m, f, w) = (h.coded_dofs(), h.fdf as usize, h.index_width());
    let mask_len = m.div_ceil(8);
    let fixed_part = SEGM_FIXED + if anchored { 4 * m } else { 0 } + 4 * table_len;
    let length_ok = match mode {
        CodingMode::Dense => p.len() == fixed_part + rows * (4 * f + w * (m - f)),
        CodingMode::Sparse => p.len() >= fixed_part + rows * mask_len,
        CodingMode::Predictive | CodingMode::PredictivePrefix => p.len() >= predictive_payload_len(m, f, rows, anchored, 0),
    };
    if !length_ok {
        return err(ErrorCode::BadLength, base, "SEGM payload length does not match its fields");
    }
    let mut o = SEGM_FIXED;
    let anchor = if anchored {
        let a = finite_run(p, o, m, base, "anchor value")?;
        o += 4 * m;
        Some(a)
    } else {
        None
    };
    let table = finite_run(p, o, table_len, base, "table entry")?;
    o += 4 * table_len;
    let index_at = |p: &[u8], o: usize| -> Result<u16, SibError> {
        let v = read_index(p, o, w);
        if v as usize >= table_len {
            return err(ErrorCode::IndexOutOfRange, base + o as u64, "index beyond the table");
        }
        Ok(v)
    };
    let body = match mode {
        CodingMode::Dense => {
            let mut floats = Vec::with_capacity(rows * f);
            let mut indices = Vec::with_capacity(rows * (m - f));
            for _ in 0..rows {
                floats.extend(finite_run(p, o, f, base, "float column")?);
                o += 4 * f;
                for _ in f..m {
                    indices.push(index_at(p, o)?);
                    o += w;
                }
            }
            SegmentBody::Dense { floats, indices }
        }
        CodingMode::Sparse => {
            let mut masks = Vec::with_capacity(rows * mask_len);
            let (mut floats, mut indices) = (Vec::new(), Vec::new());
            for _ in 0..rows {
                if p.len() - o < mask_len {
                    return err(ErrorCode::BadLength, base, "sparse row past the payload end");
                }
                let mask = &p[o..o + mask_len];
                if !padding_is_zero(mask, m) {
                    return err(ErrorCode::BadField, base + o as u64, "row mask padding bits set");
                }
                let present: Vec<usize> = (0..m).filter(|&j| bit(mask, j)).collect();
                let need: usize = present.iter().map(|&j| if j < f { 4 } else { w }).sum();
                masks.extend_from_slice(mask);
                o += mask_len;
                if p.len() - o < need {
                    return err(ErrorCode::BadLength, base, "sparse row past the payload end");
                }
                // Floats of a row precede its indices because columns < F come first.
                for &j in &present {
                    if j < f {
                        floats.extend(finite_run(p, o, 1, base, "float column")?);
                        o += 4;
                    } else {
                        indices.push(index_at(p, o)?);
                        o += w;
                    }
                }
            }
            if o != p.len() {
                return err(ErrorCode::BadLength, base + o as u64, "bytes left after the last sparse row");
            }
            SegmentBody::Sparse { masks, floats, indices }
        }
        CodingMode::Predictive | CodingMode::PredictivePrefix => {
            let coder = if mode == CodingMode::Predictive { ResidualCoder::Rans } else { ResidualCoder::Prefix };
            let mut columns = Vec::with_capacity(m - f);
            for j in 0..m - f {
                let b = &p[o + 3 * j..o + 3 * j + 3];
                let Some(predictor) = Predictor::from_code(b[1]) else {
                    return err(ErrorCode::BadField, base + (o + 3 * j + 1) as u64, "predictor above 2");
                };
                if b[2] as usize >= MODEL_COUNT {
                    return err(ErrorCode::BadField, base + (o + 3 * j + 2) as u64, "model id above 240");
                }
                columns.push(ColumnCoding { step_code: b[0], predictor, model: b[2] });
            }
            o += 3 * (m - f);
            let floats = finite_run(p, o, rows * f, base, "float column")?;
            o += 4 * rows * f;
            let rest = p.len() - o;
            let stream_ok = match (has_stream(&columns), coder) {
                (false, _) => rest == 0,
                (true, ResidualCoder::Rans) => rest >= STREAM_HEAD && (rest - STREAM_HEAD) % 2 == 0,
                (true, ResidualCoder::Prefix) => rest >= 1,
            };
            if !stream_ok {
                return err(ErrorCode::BadLength, base, "predictive stream length does not match its columns");
            }
            let mut residuals = Vec::new();
            let stream_at = base + o as u64;
            match keep {
                Some(budget) => {
                    // Charged before the allocation: a stream codes model-0 residuals
                    // in zero bits, so their count is bounded by no byte present.
                    let need = 4 * rows as u64 * columns.len() as u64;
                    if need > *budget {
                        return err(ErrorCode::LimitExceeded, base, format!("the model's residuals would take {need} bytes, over max_alloc_bytes"));
                    }
                    *budget -= need;
                    match coder {
                        ResidualCoder::Rans => crate::model_rans::decode_residuals(&columns, rows, &p[o..], stream_at, &mut residuals)?,
                        ResidualCoder::Prefix => crate::model_prefix::decode_residuals(&columns, rows, &p[o..], stream_at, &mut residuals)?,
                    }
                }
                None => {
                    match coder {
                        ResidualCoder::Rans => {
                            let mut row = vec![0; columns.len()];
                            check_stream(&columns, rows, &p[o..], stream_at, &mut [], &mut row)?;
                        }
                        ResidualCoder::Prefix => crate::model_prefix::check_stream(&columns, rows, &p[o..], stream_at)?,
                    }
                    let seg = Segment {
                        first_frame: sf.first_frame,
                        rows: sf.row_count,
                        anchor,
                        table,
                        body: SegmentBody::Predictive { columns, floats, residuals, coder },
                    };
                    return Ok((seg, Some((&p[o..], stream_at))));
                }
            }
            SegmentBody::Predictive { columns, floats, residuals, coder }
        }
    };
    Ok((Segment { first_frame: sf.first_frame, rows: sf.row_count, anchor, table, body }, None))
}

/// Apply a segment to the pose, sending each frame to `emit`; returns whether every
/// coded value stays finite.
fn apply_segment(h: &FileHeader, seg: &Segment, stream: Option<(&[u8], u64)>, pose: &mut [f32], emit: &mut dyn FnMut(&[f32])) -> bool {
    let mut last_finite = true;
    for_each_row(h, seg, stream, pose, &mut |p| {
        last_finite = h.column_order.iter().all(|&c| p[c as usize].is_finite());
        emit(p)
    });
    last_finite
}

/// A checked stream decoded again row by row (the model's bounded-memory path).
enum StreamRows<'a> {
    Rans(RowDecoder<'a>),
    Prefix(crate::model_prefix::RowReader<'a>),
}

/// Run the decoding process of spec 7.1 over one segment, calling `emit` per frame.
/// `stream`: a predictive segment read without its residuals ([`read_segment`] with
/// no budget) decodes them from its (checked) stream, one row at a time.
fn for_each_row(h: &FileHeader, seg: &Segment, stream: Option<(&[u8], u64)>, pose: &mut [f32], emit: &mut dyn FnMut(&[f32])) {
    let (m, f) = (h.coded_dofs(), h.fdf as usize);
    let cols = &h.column_order;
    if let Some(a) = &seg.anchor {
        for (j, &c) in cols.iter().enumerate() {
            pose[c as usize] = a[j];
        }
    }
    match &seg.body {
        SegmentBody::Dense { floats, indices } => {
            for r in 0..seg.rows as usize {
                for j in 0..m {
                    let v = if j < f { floats[r * f + j] } else { seg.table[indices[r * (m - f) + j - f] as usize] };
                    pose[cols[j] as usize] += v;
                }
                emit(pose);
            }
        }
        SegmentBody::Sparse { masks, floats, indices } => {
            let mask_len = m.div_ceil(8);
            let (mut fi, mut ii) = (0, 0);
            for r in 0..seg.rows as usize {
                let mask = &masks[r * mask_len..(r + 1) * mask_len];
                for j in (0..m).filter(|&j| bit(mask, j)) {
                    let v = if j < f {
                        fi += 1;
                        floats[fi - 1]
                    } else {
                        ii += 1;
                        seg.table[indices[ii - 1] as usize]
                    };
                    pose[cols[j] as usize] += v;
                }
                emit(pose);
            }
        }
        SegmentBody::Predictive { columns, floats, residuals, coder } => {
            let steps: Vec<f32> = columns.iter().map(|c| step_of_code(c.step_code)).collect();
            let mut prev: Vec<f32> = cols[f..].iter().map(|&c| pose[c as usize]).collect();
            let c = columns.len();
            let mut rows = stream.map(|(s, at)| {
                let reader = match coder {
                    ResidualCoder::Rans => StreamRows::Rans(RowDecoder::new(columns, s, at).expect("a checked stream")),
                    ResidualCoder::Prefix => StreamRows::Prefix(crate::model_prefix::RowReader::new(columns, s, seg.rows as usize)),
                };
                (reader, vec![0i32; c])
            });
            for r in 0..seg.rows as usize {
                for j in 0..f {
                    pose[cols[j] as usize] += floats[r * f + j];
                }
                let q = match &mut rows {
                    Some((dec, row)) => {
                        match dec {
                            StreamRows::Rans(dec) => {
                                let _ = dec.next_row(row);
                            }
                            StreamRows::Prefix(dec) => dec.next_row(row),
                        }
                        &row[..]
                    }
                    None => &residuals[r * c..(r + 1) * c],
                };
                apply_row(pose, &cols[f..], columns, &steps, &mut prev, q);
                emit(pose);
            }
        }
    }
}
