//! The reference decoder: a streaming parser (nom) the caller drives, pull style
//! ([`StreamDecoder::update`]: one unit of work per call, data borrowed) or push style
//! ([`StreamDecoder::feed`]: a callback per event), and the whole-buffer and
//! into-a-slice entry points built on it (spec section 7).
//!
//! Bytes are split into chunks with nom's *streaming* parsers: an `Incomplete` answer
//! means "wait for more bytes", never an error. Once a whole chunk is present and its
//! CRC verified, its payload is checked field by field in the spec's order and, for
//! a segment, decoded into frames. The decoder holds at most one chunk plus the pose
//! (spec 7.2): a chunk that arrives whole inside one `feed` call is parsed in place,
//! without being copied; `update` copies each chunk once, since the caller may drop
//! its input between calls while the chunk's frames are still being handed out.

#[allow(unused_imports)]
use crate::prelude::*;

use alloc::collections::VecDeque;
use nom::bytes::streaming::take;
use nom::number::streaming::le_u32;
use nom::Parser;

use crate::error::{err, ErrorCode, SibError};
use crate::format::FrameRate;
use crate::format::*;
#[cfg(all(feature = "simd", target_arch = "x86_64"))]
use crate::kernels;
use crate::limits::Limits;
use crate::predictive::{
    check_stream_into, has_stream, step_of_code, ColumnCoding, Predictor, ResidualCoder, RowDecoder, RowPosition, MODEL_COUNT, RESIDUAL_CACHE_BYTES,
    STREAM_HEAD,
};
use crate::prefix::{check_prefix_stream, CachedColumn, CodeSet, Cursor, PrefixCache, PrefixRows, CODE_SET_BYTES, WINDOW_RESIDUALS};
use crate::skel::parse_skel;
use crate::skel::Skeleton;

/// What the decoder reports while it works, in file order: `Header`, then
/// `Frame { index: 0 }` (the initial pose), an optional `Skeleton`, then each segment's
/// frames (or, in recovery mode, `Lost` ranges), `Skipped` chunks where they occur,
/// and `End`.
///
/// Data is borrowed from the decoder: copy what must outlive the call. Later versions
/// may report more kinds of event, so the enum is `#[non_exhaustive]`.
#[derive(Debug)]
#[non_exhaustive]
pub enum Event<'a> {
    /// `HEAD` was read and validated.
    Header(&'a FileHeader),
    /// `skel` was read and validated, with the hierarchy level of each joint.
    Skeleton(&'a Skeleton, &'a [u8]),
    /// Frame `index` (all `M` source DOFs, source order) is reconstructed.
    Frame {
        /// The frame number, `0..frame_count`.
        index: u32,
        /// The `M` values of the frame, in source DOF order.
        values: &'a [f32],
    },
    /// Recovery mode: frames `first_frame .. first_frame + count` cannot be
    /// reconstructed (a damaged segment and the unanchored segments after it).
    Lost {
        /// The first frame lost.
        first_frame: u32,
        /// How many frames are lost.
        count: u32,
    },
    /// An ancillary chunk the decoder does not know was skipped.
    Skipped {
        /// The chunk's type.
        chunk_type: [u8; 4],
        /// Absolute offset of the chunk (its `length` field).
        offset: u64,
        /// Its payload length.
        length: u32,
    },
    /// `DONE` was read: the file is complete and valid.
    End,
}

/// What to do after a damaged segment (spec 7.3).
///
/// Further policies may be added, so the enum is `#[non_exhaustive]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum Recovery {
    /// Stop at the first error (the default).
    #[default]
    Strict,
    /// Report the lost frames and resume at the next anchored segment.
    ResumeAtAnchor,
    /// [`Recovery::ResumeAtAnchor`], and in the whole-buffer [`decode`] also what the
    /// spec keeps fatal once `HEAD` is read (a truncated file, a damaged chunk
    /// framing, a damaged `DONE`): the decode ends there with the frames
    /// reconstructed so far, the rest of the `n` frames are reported lost
    /// ([`Decoded::lost`]) and the error is kept in [`Decoded::stopped_by`]. So a
    /// truncated file yields its intact leading segments. Not a spec mode (spec 7.3
    /// keeps these errors fatal); a streaming decoder behaves as in
    /// `ResumeAtAnchor` (its caller has the frames already when the error comes).
    Salvage,
}

/// Decoder configuration.
///
/// `#[non_exhaustive]`: build it from [`DecoderOptions::default`] (or
/// [`DecoderOptions::new`]) and the `with_*` builders.
///
/// ```
/// use sibap::{DecoderOptions, Limits, Recovery};
/// let opts = DecoderOptions::new().with_limits(Limits::small()).with_recovery(Recovery::ResumeAtAnchor);
/// assert_eq!(opts.recovery, Recovery::ResumeAtAnchor);
/// ```
#[derive(Clone, Copy, Debug, Default)]
#[non_exhaustive]
pub struct DecoderOptions {
    /// Resource limits (spec 8); the defaults are the spec's.
    pub limits: Limits,
    /// Strict (the default) or recovery mode.
    pub recovery: Recovery,
    /// Run the scalar reference loops even where the `simd` feature's kernels could
    /// (for differential tests and fuzzing); no effect without that feature.
    pub force_scalar: bool,
}

impl DecoderOptions {
    /// The defaults: the spec's limits, strict mode, SIMD kernels where available.
    pub const fn new() -> Self {
        DecoderOptions { limits: Limits::new(), recovery: Recovery::Strict, force_scalar: false }
    }
    /// These options with `limits`.
    pub fn with_limits(mut self, limits: Limits) -> Self {
        self.limits = limits;
        self
    }
    /// These options with `recovery`.
    pub fn with_recovery(mut self, recovery: Recovery) -> Self {
        self.recovery = recovery;
        self
    }
    /// These options with the scalar path forced on or off.
    pub fn with_force_scalar(mut self, force_scalar: bool) -> Self {
        self.force_scalar = force_scalar;
        self
    }
}

/// One chunk split off the input.
struct ChunkRef<'a> {
    chunk_type: [u8; 4],
    payload: &'a [u8],
    crc_ok: bool,
    /// Bytes the whole chunk occupies, framing included.
    total: usize,
}

fn is_letter(b: u8) -> bool {
    b.is_ascii_alphabetic()
}

/// Split one chunk off the front of `input` (which starts at absolute offset `at`).
/// `Ok(None)`: not enough bytes yet.
fn split_chunk<'a>(input: &'a [u8], at: u64, limits: &Limits) -> Result<Option<ChunkRef<'a>>, SibError> {
    let framing = (le_u32::<_, nom::error::Error<&[u8]>>, take(4usize)).parse(input);
    let (rest, (length, ty)) = match framing {
        Ok(v) => v,
        Err(nom::Err::Incomplete(_)) => return Ok(None),
        Err(_) => unreachable!("streaming le_u32/take fail only with Incomplete"),
    };
    let chunk_type: [u8; 4] = [ty[0], ty[1], ty[2], ty[3]];
    if !chunk_type.iter().all(|&b| is_letter(b)) {
        return err(ErrorCode::BadChunkType, at + 4, format!("chunk type {chunk_type:02X?} is not four ASCII letters"));
    }
    if length > limits.max_chunk_bytes {
        return err(ErrorCode::LimitExceeded, at, format!("chunk length {length} exceeds the limit of {} bytes", limits.max_chunk_bytes));
    }
    // A chunk whose size does not fit `usize` (32-bit targets, raised limits) can
    // never be present: wait for bytes that never come (TRUNCATED at the end).
    let (Some(body_len), Some(total)) = ((length as usize).checked_add(4), (length as usize).checked_add(12)) else { return Ok(None) };
    let body = take::<_, _, nom::error::Error<&[u8]>>(body_len).parse(rest);
    let (_, body) = match body {
        Ok(v) => v,
        Err(nom::Err::Incomplete(_)) => return Ok(None),
        Err(_) => unreachable!("streaming take fails only with Incomplete"),
    };
    let (payload, crc_bytes) = body.split_at(length as usize);
    let stored = u32::from_le_bytes([crc_bytes[0], crc_bytes[1], crc_bytes[2], crc_bytes[3]]);
    let mut hasher = crc32fast::Hasher::new();
    hasher.update(&chunk_type);
    hasher.update(payload);
    Ok(Some(ChunkRef { chunk_type, payload, crc_ok: hasher.finalize() == stored, total }))
}

/// Parse and validate a `HEAD` payload starting at absolute offset `base`.
pub(crate) fn parse_head(p: &[u8], base: u64, limits: &Limits) -> Result<FileHeader, SibError> {
    use nom::number::complete::{le_u16 as u16c, le_u32 as u32c, u8 as u8c};
    if p.len() < HEAD_FIXED {
        return err(ErrorCode::BadLength, base, format!("HEAD payload is {} bytes, at least {HEAD_FIXED} needed", p.len()));
    }
    type E<'a> = nom::error::Error<&'a [u8]>;
    let (_, (major, minor, profile, bits, num, den, n, src, coded, fdf, nd)) =
        (u8c::<_, E>, u8c, u8c, u8c, u32c, u32c, u32c, u16c, u16c, u16c, u16c).parse_complete(p).expect("24 bytes are present");
    if major != VERSION_MAJOR {
        return err(ErrorCode::UnsupportedVersion, base, format!("version {major}.{minor} is not supported (this decoder reads 1.x)"));
    }
    // Bit 7 is POSE_MASKED (SIB 1.2, R-HEAD-15), bit 6 COLUMNS_SORTED (SIB 1.3,
    // R-HEAD-16); bits 0-5 are the profile (R-HEAD-2).
    let pose_masked = profile & POSE_MASKED != 0;
    let columns_sorted = profile & COLUMNS_SORTED != 0;
    let profile = Profile::from_code(profile & PROFILE_BITS)
        .ok_or_else(|| SibError::new(ErrorCode::BadField, base + 2, format!("profile {} is not 0 or 1", profile & PROFILE_BITS)))?;
    if !(1..=MAX_INDEX_BITS).contains(&bits) {
        return err(ErrorCode::BadField, base + 3, format!("index_bits {bits} is not in 1..=16"));
    }
    if num == 0 {
        return err(ErrorCode::BadField, base + 4, "rate_num must be at least 1");
    }
    if den == 0 {
        return err(ErrorCode::BadField, base + 8, "rate_den must be at least 1");
    }
    if n == 0 {
        return err(ErrorCode::BadField, base + 12, "frame_count must be at least 1");
    }
    if n > limits.max_frames {
        return err(ErrorCode::LimitExceeded, base + 12, format!("frame_count {n} exceeds the limit {}", limits.max_frames));
    }
    if src == 0 || (profile == Profile::Mpeg4Bap && src > MPEG4_MAX_DOFS) {
        return err(ErrorCode::BadField, base + 16, format!("source_dofs {src} is out of range for the profile"));
    }
    if src as u32 > limits.max_source_dofs {
        return err(ErrorCode::LimitExceeded, base + 16, format!("source_dofs {src} exceeds the limit {}", limits.max_source_dofs));
    }
    if 4 * n as u64 * src as u64 > limits.max_decoded_bytes {
        return err(ErrorCode::LimitExceeded, base + 12, format!("decoded size 4*{n}*{src} exceeds the limit of {} bytes", limits.max_decoded_bytes));
    }
    if coded > src {
        return err(ErrorCode::BadField, base + 18, format!("coded_dofs {coded} exceeds source_dofs {src}"));
    }
    if fdf > coded {
        return err(ErrorCode::BadField, base + 20, format!("fdf {fdf} exceeds coded_dofs {coded}"));
    }
    if nd == 0 {
        return err(ErrorCode::BadField, base + 22, "segment_frames must be at least 1");
    }
    let (src_u, coded_u) = (src as usize, coded as usize);
    let mask_len = src_u.div_ceil(8);
    // `O`: column_order's bytes, none when the columns are sorted (R-HEAD-16).
    let order_len = column_order_len(coded_u, columns_sorted);
    // Where the pose_mask starts when POSE_MASKED is set (after column_order).
    let pose_mask_at = HEAD_FIXED + mask_len + order_len;
    let expected = if pose_masked {
        // 4.1 step 12a: the pose mask must be present before its bits can say how
        // many values follow; 12b then checks the exact length.
        let least = pose_mask_at + mask_len;
        if p.len() < least {
            return err(ErrorCode::BadLength, base, format!("HEAD payload is {} bytes, its fields and pose_mask need at least {least}", p.len()));
        }
        let pose_mask = &p[pose_mask_at..least];
        let stored = (0..src_u).filter(|&k| bit(pose_mask, k)).count();
        head_payload_len_of(src_u, coded_u, columns_sorted, Some(stored))
    } else {
        head_payload_len_of(src_u, coded_u, columns_sorted, None)
    };
    if p.len() != expected {
        return err(ErrorCode::BadLength, base, format!("HEAD payload is {} bytes, its fields say {expected}", p.len()));
    }
    let mask = &p[HEAD_FIXED..HEAD_FIXED + mask_len];
    let mask_at = base + HEAD_FIXED as u64;
    let set: u32 = mask.iter().map(|b| b.count_ones()).sum();
    if !padding_is_zero(mask, src_u) {
        return err(ErrorCode::BadDofMask, mask_at, "dof_mask padding bits are not zero");
    }
    if set != coded as u32 {
        return err(ErrorCode::BadDofMask, base + 18, format!("coded_dofs is {coded} but dof_mask has {set} bits set"));
    }
    let order_at = HEAD_FIXED + mask_len;
    let mut seen = vec![false; src_u];
    let mut column_order = Vec::with_capacity(coded_u);
    if columns_sorted {
        // The set bits, in increasing order (R-HEAD-16); steps 13-14 made them valid.
        column_order.extend((0..src).filter(|&k| bit(mask, k as usize)));
    }
    for j in (0..coded_u).filter(|_| !columns_sorted) {
        let o = order_at + 2 * j;
        let k = u16::from_le_bytes([p[o], p[o + 1]]);
        let ku = k as usize;
        if ku >= src_u || !bit(mask, ku) || seen[ku] {
            return err(ErrorCode::BadDofMask, base + o as u64, format!("column_order[{j}] = {k} is not a distinct coded DOF"));
        }
        seen[ku] = true;
        column_order.push(k);
    }
    let pose_at = order_at + order_len;
    let initial_pose: Vec<f32> = if pose_masked {
        let pose_mask = &p[pose_at..pose_at + mask_len];
        if !padding_is_zero(pose_mask, src_u) {
            return err(ErrorCode::BadDofMask, base + pose_at as u64, "pose_mask padding bits are not zero");
        }
        // The stored values, in increasing k; a clear bit is +0.0 (R-HEAD-15).
        let mut values = pose_at + mask_len;
        let mut pose = vec![0.0f32; src_u];
        for (k, slot) in pose.iter_mut().enumerate().filter(|(k, _)| bit(pose_mask, *k)) {
            let v = f32::from_le_bytes(p[values..values + 4].try_into().expect("4 bytes"));
            if !v.is_finite() {
                return err(ErrorCode::NonFinite, base + values as u64, format!("initial value of source DOF {k} is not finite"));
            }
            *slot = v;
            values += 4;
        }
        pose
    } else {
        let pose_bytes = &p[pose_at..pose_at + 4 * src_u];
        let pose: Vec<f32> = pose_bytes.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect();
        if let Some(k) = pose.iter().position(|v| !v.is_finite()) {
            return err(ErrorCode::NonFinite, base + (pose_at + 4 * k) as u64, format!("initial_pose[{k}] is not finite"));
        }
        pose
    };
    Ok(FileHeader {
        version_minor: minor,
        profile,
        columns_sorted,
        pose_masked,
        index_bits: bits,
        frame_rate: FrameRate::new(num, den),
        frame_count: n,
        source_dofs: src,
        fdf,
        segment_frames: nd,
        column_order,
        initial_pose,
    })
}

/// The validated layout of one segment, ready to decode.
struct SegmentPlan<'p> {
    first_frame: u32,
    rows: usize,
    mode: CodingMode,
    anchor: Option<&'p [u8]>,
    /// Row bytes (after the table).
    data: &'p [u8],
    /// Largest |value| the segment can add in one row, for the overflow pre-check.
    max_abs_value: f64,
    /// Mode 2: column codings, steps and where the stream is.
    predictive: Option<PredictivePlan<'p>>,
    /// The segment row `data` starts at: 0, except for the one-row plans of the pull
    /// API ([`StreamDecoder::update`]), where mode 2 then keeps `P2` and reads the
    /// residuals of row `first_row`.
    first_row: usize,
    /// A one-row plan of the pull API: mode 2 records in `PredictivePlan::resume`
    /// where the stream stands after the row (a whole-segment plan never does, so an
    /// overflow dry run cannot move the real run's starting point).
    pull: bool,
}

/// Pull mode ([`StreamDecoder::update`]): a validated segment (anchor applied,
/// overflow excluded) whose rows are reconstructed one per call, from the chunk the
/// decoder holds.
struct Deferred {
    first_frame: u32,
    rows: usize,
    mode: CodingMode,
    /// Where the row data starts in the chunk's payload (it runs to the payload's end).
    data_from: usize,
    predictive: Option<DeferredPredictive>,
    /// The next row, and (sparse) its byte offset in the row data.
    next_row: usize,
    q: usize,
}

/// A [`PredictivePlan`] held across pull calls: the stream as an offset into the
/// segment's payload instead of a borrow of it.
struct DeferredPredictive {
    groups: [Vec<(u16, f32)>; 3],
    columns: Vec<ColumnCoding>,
    slots: Vec<usize>,
    /// Where the stream starts in the payload (it runs to the payload's end).
    stream_from: usize,
    stream_at: u64,
    cached_rows: usize,
    coder: ResidualCoder,
    resume: RowPosition,
}

impl DeferredPredictive {
    fn hold(pp: PredictivePlan<'_>, payload_len: usize) -> Self {
        let PredictivePlan { groups, columns, slots, stream, stream_at, cached_rows, coder, resume } = pp;
        DeferredPredictive { groups, columns, slots, stream_from: payload_len - stream.len(), stream_at, cached_rows, coder, resume: resume.get() }
    }
    fn plan(self, payload: &[u8]) -> PredictivePlan<'_> {
        let DeferredPredictive { groups, columns, slots, stream_from, stream_at, cached_rows, coder, resume } = self;
        PredictivePlan { groups, columns, slots, stream: &payload[stream_from..], stream_at, cached_rows, coder, resume: core::cell::Cell::new(resume) }
    }
}

/// What a predictive segment (mode 2) needs beyond the common plan.
struct PredictivePlan<'p> {
    /// Per predictor (0 previous, 1 half slope, 2 slope), its columns as
    /// `(source DOF, step)`: a row runs three branch-free loops. A row of residuals
    /// (and `Body::prev`) holds the groups' columns in this order.
    groups: [Vec<(u16, f32)>; 3],
    /// The predicted columns' codings.
    columns: Vec<ColumnCoding>,
    /// Where predicted column `j`'s residual sits in a row: its place in `groups`.
    slots: Vec<usize>,
    /// The stream (after the float block) and its absolute offset.
    stream: &'p [u8],
    stream_at: u64,
    /// Rows whose residuals the checking pass left in `Body::residuals`.
    cached_rows: usize,
    /// Mode 2 or mode 3.
    coder: ResidualCoder,
    /// Mode 2: where decoding resumes after the cached rows (the stream was checked
    /// whole); a pull plan moves it on after each row past the cache. (Mode 3 keeps
    /// its column positions in `Body::prefix_resume`.)
    resume: core::cell::Cell<RowPosition>,
}

/// The decoding state after `HEAD`.
// The SIMD fields are unused in a build without the `simd` feature.
#[cfg_attr(not(all(feature = "simd", target_arch = "x86_64")), allow(dead_code))]
struct Body {
    header: FileHeader,
    pose: Vec<f32>,
    next_frame: u32,
    seen_segment: bool,
    seen_skel: bool,
    /// Recovery mode: the first frame not reconstructed since a damaged segment.
    lost_from: Option<u32>,
    /// Table scratch, padded to 256 entries so a `u8` index needs no bounds check.
    table8: Box<[f32; 256]>,
    /// Table scratch for 2-byte indices.
    table16: Vec<f32>,
    /// Pose copy for the rare overflow dry run.
    scratch: Vec<f32>,
    /// Mode 2: the residuals of a segment's first rows, kept by the pass that checks
    /// the whole stream before any frame of the segment is output (at most
    /// `RESIDUAL_CACHE_BYTES`; later rows are decoded again, row by row, as they are
    /// output); one row of residuals; and each column's previous value `P2`.
    residuals: Vec<i32>,
    row: Vec<i32>,
    prev: Vec<f32>,
    /// Mode 3: the prefix codes of the models in use (the process's under `std`), each
    /// coded column's stream position after the cached rows (a pull run moves it on),
    /// and a copy a whole-segment run reads from (so an overflow dry run moves
    /// nothing).
    codes: CodeSet,
    prefix_resume: Vec<Cursor>,
    prefix_work: Vec<Cursor>,
    /// Mode 3: the residuals of a segment's first rows (the counterpart of
    /// `residuals`), and, per predicted column, how many of its escapes the rows
    /// output so far held (the row loop reads the cache in row order).
    prefix_cache: PrefixCache,
    prefix_escapes_read: Vec<usize>,
    /// Whether the SIMD kernels run (`kernels::available()`); otherwise the scalar loops.
    simd: bool,
    /// `Limits::max_alloc_bytes`, charged before a predictive segment's buffers grow.
    max_alloc: u64,
    /// Column-order working state of the SIMD kernels (`M + PAD` values).
    col_state: Vec<f32>,
    /// State position of each source DOF (`M` entries, each `< M + PAD`).
    src_map: Vec<i32>,
    /// Pull mode: the segment whose rows are being handed out.
    deferred: Option<Deferred>,
}

/// Where [`Body::run_rows`] puts each reconstructed row.
enum Rows<'a> {
    /// Nowhere: the overflow dry run.
    Discard,
    /// One call per row with the pose (the streaming path: `Event::Frame`).
    Emit(&'a mut dyn FnMut(&[f32])),
    /// Row `r` of the segment into `out[r * M .. (r + 1) * M]` ([`decode_into`]).
    Into(&'a mut [f32]),
}

impl Rows<'_> {
    /// Output row `r`, held in the source-order `pose`.
    #[inline]
    fn put(&mut self, r: usize, pose: &[f32]) {
        match self {
            Rows::Discard => {}
            Rows::Emit(e) => e(pose),
            Rows::Into(out) => out[r * pose.len()..(r + 1) * pose.len()].copy_from_slice(pose),
        }
    }

    /// Output row `r`, held in the column-order `state` of the SIMD kernels (`pose`
    /// is updated only when the sink needs it).
    ///
    /// # Safety
    /// AVX2 available; `src_map` is `Body::src_map` and `state` `Body::col_state`.
    #[cfg(all(feature = "simd", target_arch = "x86_64"))]
    #[inline]
    unsafe fn put_columns(&mut self, r: usize, state: &[f32], src_map: &[i32], pose: &mut [f32]) {
        let m = pose.len();
        match self {
            Rows::Discard => {}
            Rows::Emit(e) => {
                kernels::write_frame(state, src_map, pose);
                e(pose)
            }
            Rows::Into(out) => kernels::write_frame(state, src_map, &mut out[r * m..(r + 1) * m]),
        }
    }
}

/// Whether the SIMD kernels run: the `simd` feature on x86-64, AVX2 detected, and the
/// caller did not ask for the scalar reference path.
fn use_simd(opts: &DecoderOptions) -> bool {
    #[cfg(all(feature = "simd", target_arch = "x86_64"))]
    {
        !opts.force_scalar && kernels::available()
    }
    #[cfg(not(all(feature = "simd", target_arch = "x86_64")))]
    {
        let _ = opts;
        false
    }
}

/// Bytes of the decoder's working state for `M` source DOFs (pose, its overflow copy,
/// the column-order state and map, the `HEAD` check's flags, the column order, the
/// 256-entry table), charged to `Limits::max_alloc_bytes` at `HEAD`.
fn body_state_bytes(source_dofs: usize) -> u64 {
    let src = source_dofs as u64;
    4 * src + 4 * src + 4 * (src + PAD as u64) + 4 * src + src + 2 * src + 4 * 256 + 4 * src
}

/// Bytes per predicted column of a predictive segment's buffers beyond its residual
/// cache: its coding (3, held in 4), one row of residuals (4), its previous value (4),
/// its entry in a predictor group (8), its row slot (8), its step while planning (4),
/// its entry in the stream plan (24), twice (the
/// checking pass and the output pass each plan the stream).
const PREDICTIVE_BYTES_PER_COLUMN: u64 = 4 + 4 + 4 + 8 + 8 + 4 + 2 * 24;

/// Padding lanes after the column-order state, for the SIMD kernels' last group.
#[cfg(all(feature = "simd", target_arch = "x86_64"))]
const PAD: usize = kernels::PAD;
#[cfg(not(all(feature = "simd", target_arch = "x86_64")))]
const PAD: usize = 0;

enum State {
    Signature(usize),
    Header,
    Body(Box<Body>),
    Done,
    Failed(SibError),
}

/// The chunk-level state machine shared by every entry point.
struct Machine {
    opts: DecoderOptions,
    state: State,
}

type Sink<'s> = dyn FnMut(Event<'_>) + 's;

/// Recovery mode: frames `first_frame .. first_frame + count` are lost. Streaming, an
/// `Event::Lost`; into `direct` ([`decode_into`]), they repeat the last frame output,
/// which is the one before `first_frame` (frames are reconstructed in order, and a
/// segment is output whole or not at all).
/// The event is sent in both cases, so that [`decode_into`] can report the ranges.
fn lost(sink: &mut Sink<'_>, direct: Option<&mut [f32]>, m: usize, first_frame: u32, count: u32) {
    // Nothing lost (a damaged segment followed by an intact copy of itself): no event.
    if count == 0 {
        return;
    }
    if let Some(out) = direct {
        let last = first_frame as usize - 1;
        for i in first_frame as usize..(first_frame + count) as usize {
            out.copy_within(last * m..(last + 1) * m, i * m);
        }
    }
    sink(Event::Lost { first_frame, count });
}

impl Machine {
    /// `direct`: the whole `n * M` output of [`decode_into`]; segment rows are written
    /// there instead of being sent to the sink as `Event::Frame`.
    ///
    /// `defer`: the pull API; a segment is validated and prepared but its rows are
    /// left in `Body::deferred`.
    fn on_chunk(&mut self, c: &ChunkRef<'_>, at: u64, sink: &mut Sink<'_>, direct: Option<&mut [f32]>, defer: bool) -> Result<(), SibError> {
        let limits = self.opts.limits;
        let recovery = self.opts.recovery != Recovery::Strict;
        let crc_at = at + 8 + c.payload.len() as u64;
        match &mut self.state {
            State::Header => {
                if !c.crc_ok {
                    return err(ErrorCode::BadCrc, crc_at, "chunk CRC does not match");
                }
                if c.chunk_type != HEAD {
                    return err(ErrorCode::MissingHeader, at, format!("first chunk is {:?}, not HEAD", String::from_utf8_lossy(&c.chunk_type)));
                }
                let header = parse_head(c.payload, at + 8, &limits)?;
                // Budget (spec 8): the working state below grows with M; charged before
                // it is allocated.
                let state = body_state_bytes(header.source_dofs as usize);
                if state > limits.max_alloc_bytes {
                    return err(
                        ErrorCode::LimitExceeded,
                        at + 8 + 16,
                        format!("the decoder's state for these DOFs takes {state} bytes, over max_alloc_bytes {}", limits.max_alloc_bytes),
                    );
                }
                sink(Event::Header(&header));
                match direct {
                    Some(out) => out[..header.initial_pose.len()].copy_from_slice(&header.initial_pose),
                    None => sink(Event::Frame { index: 0, values: &header.initial_pose }),
                }
                let pose = header.initial_pose.clone();
                let (m, src) = (header.coded_dofs(), header.source_dofs as usize);
                // Source DOF -> state position: coded DOF `column_order[j]` at `j`, the
                // uncoded DOFs (in source order) from `m + PAD` on.
                let mut src_map = vec![-1i32; src];
                for (j, &c) in header.column_order.iter().enumerate() {
                    src_map[c as usize] = j as i32;
                }
                for (at, slot) in ((m + PAD) as i32..).zip(src_map.iter_mut().filter(|s| **s < 0)) {
                    *slot = at;
                }
                self.state = State::Body(Box::new(Body {
                    pose,
                    next_frame: 1,
                    seen_segment: false,
                    seen_skel: false,
                    lost_from: None,
                    table8: Box::new([0.0; 256]),
                    table16: Vec::new(),
                    scratch: Vec::new(),
                    residuals: Vec::new(),
                    row: Vec::new(),
                    prev: Vec::new(),
                    codes: CodeSet::default(),
                    prefix_resume: Vec::new(),
                    prefix_work: Vec::new(),
                    prefix_cache: PrefixCache::default(),
                    prefix_escapes_read: Vec::new(),
                    deferred: None,
                    simd: use_simd(&self.opts),
                    max_alloc: limits.max_alloc_bytes,
                    col_state: vec![0.0; src + PAD],
                    src_map,
                    header,
                }));
                Ok(())
            }
            State::Body(body) => {
                if !c.crc_ok {
                    if recovery {
                        body.lose();
                        return Ok(());
                    }
                    return err(ErrorCode::BadCrc, crc_at, "chunk CRC does not match");
                }
                match c.chunk_type {
                    HEAD => err(ErrorCode::DuplicateHeader, at, "a second HEAD chunk"),
                    SKEL => {
                        if body.seen_segment || body.seen_skel {
                            return err(ErrorCode::ChunkOrder, at, "skel must come once, before the first SEGM");
                        }
                        body.seen_skel = true;
                        let (skel, levels) = parse_skel(c.payload, at + 8, body.header.source_dofs as usize, &limits)?;
                        sink(Event::Skeleton(&skel, &levels));
                        Ok(())
                    }
                    SEGM => {
                        body.seen_segment = true;
                        match body.segment(c.payload, at, sink, direct, defer) {
                            Err(e) if recovery => {
                                let _ = e;
                                body.lose();
                                Ok(())
                            }
                            r => r,
                        }
                    }
                    DONE => {
                        if !c.payload.is_empty() {
                            return err(ErrorCode::BadField, at + 8, "DONE payload must be empty");
                        }
                        let n = body.header.frame_count;
                        if let Some(from) = body.lost_from.take() {
                            lost(sink, direct, body.header.source_dofs as usize, from, n - from);
                        } else if body.next_frame < n {
                            return err(ErrorCode::FrameCount, at, format!("DONE after {} of {n} frames", body.next_frame));
                        }
                        self.state = State::Done;
                        sink(Event::End);
                        Ok(())
                    }
                    t if t[0].is_ascii_uppercase() => {
                        err(ErrorCode::UnknownCriticalChunk, at, format!("unknown critical chunk {:?}", String::from_utf8_lossy(&t)))
                    }
                    t => {
                        sink(Event::Skipped { chunk_type: t, offset: at, length: c.payload.len() as u32 });
                        Ok(())
                    }
                }
            }
            State::Signature(_) | State::Done | State::Failed(_) => unreachable!("on_chunk runs only in Header/Body"),
        }
    }
}

impl Body {
    fn lose(&mut self) {
        if self.lost_from.is_none() {
            self.lost_from = Some(self.next_frame);
        }
    }

    /// Validate one `SEGM` payload (chunk at absolute offset `at`) in the spec's order,
    /// then decode it, emitting its frames.
    ///
    /// `defer` (the pull API): prepare the segment and leave its rows in
    /// `self.deferred` instead of decoding them.
    fn segment(&mut self, p: &[u8], at: u64, sink: &mut Sink<'_>, direct: Option<&mut [f32]>, defer: bool) -> Result<(), SibError> {
        let plan = self.plan_segment(p, at + 8)?;
        let Some(plan) = plan else { return Ok(()) };
        let mut direct = direct;
        if let Some(from) = self.lost_from.take() {
            lost(sink, direct.as_deref_mut(), self.header.source_dofs as usize, from, plan.first_frame - from);
            self.next_frame = plan.first_frame;
        }
        if defer {
            self.prepare_segment(&plan, at)?;
            self.next_frame = plan.first_frame + plan.rows as u32;
            let data_from = p.len() - plan.data.len(); // `data` is a suffix of the payload
            let SegmentPlan { first_frame, rows, mode, predictive, .. } = plan;
            let predictive = predictive.map(|pp| DeferredPredictive::hold(pp, p.len()));
            self.deferred = Some(Deferred { first_frame, rows, mode, data_from, predictive, next_row: 0, q: 0 });
            return Ok(());
        }
        self.decode_segment(&plan, at, sink, direct)
    }

    /// Pull mode: reconstruct the next row of the deferred segment into `self.pose`
    /// (`payload`: the payload of the segment's chunk); its frame index, or `None` when
    /// no row is left.
    fn step_deferred(&mut self, payload: &[u8]) -> Option<u32> {
        let mut d = self.deferred.take()?;
        let h = &self.header;
        let (m, f, w) = (h.coded_dofs(), h.fdf as usize, h.index_width());
        let data = &payload[d.data_from..];
        let r = d.next_row;
        // The bytes of row `r` alone (validated by `plan_segment`).
        let row = match d.mode {
            CodingMode::Dense => {
                let len = 4 * f + w * (m - f);
                &data[r * len..(r + 1) * len]
            }
            CodingMode::Sparse => {
                let mask_len = m.div_ceil(8);
                let (pf, pi) = count_present(&data[d.q..d.q + mask_len], m, f);
                let len = mask_len + 4 * pf + w * pi;
                let row = &data[d.q..d.q + len];
                d.q += len;
                row
            }
            CodingMode::Predictive | CodingMode::PredictivePrefix => &data[4 * r * f..4 * (r + 1) * f],
        };
        let index = d.first_frame + r as u32;
        let plan = SegmentPlan {
            first_frame: index,
            rows: 1,
            mode: d.mode,
            anchor: None,
            data: row,
            max_abs_value: 0.0,
            predictive: d.predictive.take().map(|dp| dp.plan(payload)),
            first_row: r,
            pull: true,
        };
        let mut pose = core::mem::take(&mut self.pose);
        // Finite: `prepare_segment` ran the overflow check on the whole segment.
        self.run_rows(&plan, &mut pose, Rows::Discard);
        self.pose = pose;
        d.predictive = plan.predictive.map(|pp| DeferredPredictive::hold(pp, payload.len()));
        d.next_row += 1;
        if d.next_row < d.rows {
            self.deferred = Some(d);
        }
        Some(index)
    }

    /// Returns `None` for a segment skipped while lost (recovery mode, no anchor).
    fn plan_segment<'p>(&mut self, p: &'p [u8], base: u64) -> Result<Option<SegmentPlan<'p>>, SibError> {
        let h = &self.header;
        let (n, nd) = (h.frame_count, h.segment_frames as u32);
        if p.len() < SEGM_FIXED {
            return err(ErrorCode::BadLength, base, format!("SEGM payload is {} bytes, at least {SEGM_FIXED} needed", p.len()));
        }
        let first_frame = u32::from_le_bytes([p[0], p[1], p[2], p[3]]);
        let rows = u16::from_le_bytes([p[4], p[5]]) as usize;
        let (mode, flags) = (p[6], p[7]);
        let table_len = u32::from_le_bytes([p[8], p[9], p[10], p[11]]) as usize;
        if let Some(from) = self.lost_from {
            // Lost: only an anchored segment at a segment boundary past the loss can resume.
            let boundary = first_frame >= 1 && (first_frame - 1) % nd == 0;
            if flags & 1 == 0 || !boundary || first_frame < from || first_frame >= n {
                return Ok(None);
            }
        } else if first_frame != self.next_frame || first_frame >= n {
            return err(ErrorCode::SegmentOrder, base, format!("segment first_frame is {first_frame}, expected {} (of {n} frames)", self.next_frame));
        }
        let want_rows = nd.min(n - first_frame) as usize;
        if rows != want_rows {
            return err(ErrorCode::BadRowCount, base + 4, format!("row_count is {rows}, expected {want_rows}"));
        }
        let mode = CodingMode::from_code(mode).ok_or_else(|| {
            SibError::new(
                ErrorCode::UnknownCodingMode,
                base + 6,
                format!("coding mode {mode} is not defined in SIB 1.4 (0 dense, 1 sparse, 2 predictive, 3 predictive with prefix codes)"),
            )
        })?;
        if flags & !1 != 0 {
            return err(ErrorCode::BadField, base + 7, format!("segment flags {flags:#04x} set reserved bits"));
        }
        let bits = h.index_bits;
        if table_len > 1usize << bits {
            return err(ErrorCode::BadTableLen, base + 8, format!("table_len {table_len} exceeds 2^{bits}"));
        }
        if mode.is_predictive() && table_len != 0 {
            return err(ErrorCode::BadTableLen, base + 8, format!("a predictive segment has no table; table_len is {table_len}, must be 0"));
        }
        let anchored = flags & 1 == 1;
        let (m, f, w) = (h.coded_dofs(), h.fdf as usize, h.index_width());
        match mode {
            CodingMode::Dense => {
                let want = dense_payload_len(m, f, w, rows, table_len, anchored);
                if p.len() != want {
                    return err(ErrorCode::BadLength, base, format!("dense SEGM payload is {} bytes, its fields say {want}", p.len()));
                }
            }
            CodingMode::Sparse => {
                let least = sparse_payload_len(m, w, rows, table_len, anchored, 0, 0);
                if p.len() < least {
                    return err(ErrorCode::BadLength, base, format!("sparse SEGM payload is {} bytes, at least {least} needed", p.len()));
                }
            }
            CodingMode::Predictive | CodingMode::PredictivePrefix => {
                let least = predictive_payload_len(m, f, rows, anchored, 0);
                if p.len() < least {
                    return err(ErrorCode::BadLength, base, format!("predictive SEGM payload is {} bytes, at least {least} needed", p.len()));
                }
            }
        }
        let mut pos = SEGM_FIXED;
        let mut max_abs = 0f64;
        let anchor = if anchored {
            let a = &p[pos..pos + 4 * m];
            check_finite(a, base + pos as u64, "anchor")?;
            pos += 4 * m;
            Some(a)
        } else {
            None
        };
        let table = &p[pos..pos + 4 * table_len];
        max_abs = max_abs.max(check_finite(table, base + pos as u64, "table entry")?);
        self.load_table(table, w);
        pos += 4 * table_len;
        let data = &p[pos..];
        let data_at = base + pos as u64;
        match mode {
            CodingMode::Dense => {
                let row_len = 4 * f + w * (m - f);
                if f == 0 {
                    // All indices: one pass over the segment (the same first failure).
                    check_indices(&data[..rows * row_len], w, table_len, data_at)?;
                } else {
                    for (r, row) in data.chunks_exact(row_len.max(1)).take(rows).enumerate() {
                        let row_at = data_at + (r * row_len) as u64;
                        max_abs = max_abs.max(check_finite(&row[..4 * f], row_at, "float column")?);
                        check_indices(&row[4 * f..], w, table_len, row_at + 4 * f as u64)?;
                    }
                }
            }
            CodingMode::Sparse => {
                let mask_len = m.div_ceil(8);
                let mut q = 0usize;
                for _ in 0..rows {
                    if data.len() - q < mask_len {
                        return err(ErrorCode::BadLength, base, "a sparse row runs past the end of the payload");
                    }
                    let mask = &data[q..q + mask_len];
                    if !padding_is_zero(mask, m) {
                        return err(ErrorCode::BadField, data_at + q as u64, "row mask padding bits are not zero");
                    }
                    let (pf, pi) = count_present(mask, m, f);
                    let need = 4 * pf + w * pi;
                    q += mask_len;
                    if data.len() - q < need {
                        return err(ErrorCode::BadLength, base, "a sparse row runs past the end of the payload");
                    }
                    max_abs = max_abs.max(check_finite(&data[q..q + 4 * pf], data_at + q as u64, "float column")?);
                    check_indices(&data[q + 4 * pf..q + need], w, table_len, data_at + (q + 4 * pf) as u64)?;
                    q += need;
                }
                if q != data.len() {
                    return err(ErrorCode::BadLength, data_at + q as u64, format!("{} bytes left after the last sparse row", data.len() - q));
                }
            }
            CodingMode::Predictive | CodingMode::PredictivePrefix => {
                let coder = if mode == CodingMode::Predictive { ResidualCoder::Rans } else { ResidualCoder::Prefix };
                let (plan, max_value) = self.plan_predictive(data, data_at, base, rows, coder)?;
                let data = &data[3 * (m - f)..];
                return Ok(Some(SegmentPlan {
                    first_frame,
                    rows,
                    mode,
                    anchor,
                    data,
                    max_abs_value: max_value,
                    predictive: Some(plan),
                    first_row: 0,
                    pull: false,
                }));
            }
        }
        Ok(Some(SegmentPlan { first_frame, rows, mode, anchor, data, max_abs_value: max_abs, predictive: None, first_row: 0, pull: false }))
    }

    /// Mode 2 (spec 5.3) after the fixed part and anchor: column parameters, float
    /// block, stream length, then the whole stream checked (every rule of 5.3.5), so
    /// that a bad stream fails before any frame of the segment is output. The check
    /// keeps the residuals of the first rows (at most `RESIDUAL_CACHE_BYTES`) and the
    /// stream position after them; the rest are decoded again, one row at a time, as
    /// the rows are output (spec 7.2: "or it decodes the stream twice"). Returns the
    /// plan and the largest |value| one row can add.
    fn plan_predictive<'p>(
        &mut self,
        data: &'p [u8],
        data_at: u64,
        base: u64,
        rows: usize,
        coder: ResidualCoder,
    ) -> Result<(PredictivePlan<'p>, f64), SibError> {
        let h = &self.header;
        let (m, f) = (h.coded_dofs(), h.fdf as usize);
        let mut columns = Vec::with_capacity(m - f);
        for (j, b) in data[..3 * (m - f)].chunks_exact(3).enumerate() {
            let at = data_at + 3 * j as u64;
            let Some(predictor) = Predictor::from_code(b[1]) else {
                return err(ErrorCode::BadField, at + 1, format!("predictor {} is not defined (0, 1, 2)", b[1]));
            };
            if b[2] as usize >= MODEL_COUNT {
                return err(ErrorCode::BadField, at + 2, format!("model {} is not defined (0..=240)", b[2]));
            }
            columns.push(ColumnCoding { step_code: b[0], predictor, model: b[2] });
        }
        let floats_at = 3 * (m - f);
        let floats = &data[floats_at..floats_at + 4 * rows * f];
        let max_abs = check_finite(floats, data_at + floats_at as u64, "float column")?;
        let stream_at = floats_at + 4 * rows * f;
        let stream = &data[stream_at..];
        let ok = match (has_stream(&columns), coder) {
            (false, _) => stream.is_empty(),
            (true, ResidualCoder::Rans) => stream.len() >= STREAM_HEAD && (stream.len() - STREAM_HEAD) % 2 == 0,
            (true, ResidualCoder::Prefix) => !stream.is_empty(),
        };
        if !ok {
            let rule = match coder {
                ResidualCoder::Rans => "16 plus an even count",
                ResidualCoder::Prefix => "at least 1 byte",
            };
            return err(ErrorCode::BadLength, base, format!("predictive stream is {} bytes; it must be empty without models, else {rule}", stream.len()));
        }
        let stream_at = data_at + stream_at as u64;
        let c = columns.len();
        // Model 0 everywhere: every residual is 0 and there is nothing to check or keep.
        // (Mode 3 caches a byte per residual, and 4 more per escape.)
        let per_residual = match coder {
            ResidualCoder::Rans => 4,
            ResidualCoder::Prefix => PrefixCache::BYTES_PER_RESIDUAL,
        };
        let cached_rows = if has_stream(&columns) && c > 0 { rows.min(RESIDUAL_CACHE_BYTES / (per_residual * c)) } else { 0 };
        // Budget (spec 8): the cache, one row, the column plans; charged before they
        // are allocated, with the state charged at HEAD.
        let prefix = match coder {
            ResidualCoder::Rans => 0,
            ResidualCoder::Prefix => {
                CODE_SET_BYTES + (2 * core::mem::size_of::<Cursor>() + 2 * core::mem::size_of::<usize>()) as u64 * c as u64 + WINDOW_RESIDUALS as u64
            }
        };
        let need = body_state_bytes(h.source_dofs as usize) + (per_residual * cached_rows * c) as u64 + PREDICTIVE_BYTES_PER_COLUMN * c as u64 + prefix;
        if need > self.max_alloc {
            return err(
                ErrorCode::LimitExceeded,
                base,
                format!("decoding this predictive segment takes {need} bytes, over max_alloc_bytes {}", self.max_alloc),
            );
        }
        // Rows are laid out by predictor group (previous, half slope, slope; column
        // order within each), the order the output loops read them.
        let steps: Vec<f32> = columns.iter().map(|c| step_of_code(c.step_code)).collect();
        let mut groups: [Vec<(u16, f32)>; 3] = Default::default();
        let mut slots = vec![0usize; c];
        let mut next = 0;
        for (g, group) in groups.iter_mut().enumerate() {
            for (j, (col, &step)) in columns.iter().zip(&steps).enumerate().filter(|(_, (col, _))| col.predictor as usize == g) {
                let _ = col;
                group.push((h.column_order[f + j], step));
                slots[j] = next;
                next += 1;
            }
        }
        // The checking pass appends each cached row whole (no zeroing of the cache);
        // `row` is zero at the model-0 columns, which no row writes.
        self.row.clear();
        self.row.resize(c, 0);
        let resume = match coder {
            ResidualCoder::Rans => check_stream_into(&columns, rows, stream, stream_at, &slots, &mut self.residuals, cached_rows, &mut self.row)?,
            ResidualCoder::Prefix => {
                // Mode 3 keeps each column's position at the cache's end in `Body`
                // (`prefix_resume`), not in the plan's `RowPosition`.
                self.codes.prepare(&columns, rows);
                check_prefix_stream(&columns, &self.codes, rows, stream, stream_at, &mut self.prefix_cache, cached_rows, &mut self.prefix_resume)?;
                RowPosition::default()
            }
        };
        // Only the float columns count for the overflow pre-check: a predicted column
        // cannot overflow (|q·step| < 2^41, spec 5.3.2).
        Ok((PredictivePlan { groups, columns, slots, stream, stream_at, cached_rows, coder, resume: core::cell::Cell::new(resume) }, max_abs))
    }

    fn load_table(&mut self, table: &[u8], width: usize) {
        if width == 1 {
            // Entries past table_len stay whatever they were: validation guarantees no
            // index reaches them (the SIMD kernels may read them for padding lanes, whose
            // sums are never output).
            for (slot, c) in self.table8.iter_mut().zip(table.chunks_exact(4)) {
                *slot = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
            }
        } else {
            self.table16.clear();
            self.table16.extend(table.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])));
        }
    }

    fn decode_segment(&mut self, plan: &SegmentPlan<'_>, at: u64, sink: &mut Sink<'_>, direct: Option<&mut [f32]>) -> Result<(), SibError> {
        self.prepare_segment(plan, at)?;
        let mut pose = core::mem::take(&mut self.pose);
        match direct {
            Some(out) => {
                let m = pose.len();
                let first = plan.first_frame as usize;
                self.run_rows(plan, &mut pose, Rows::Into(&mut out[first * m..(first + plan.rows) * m]));
            }
            None => {
                let mut first = plan.first_frame;
                let mut emit = |values: &[f32]| {
                    sink(Event::Frame { index: first, values });
                    first += 1;
                };
                self.run_rows(plan, &mut pose, Rows::Emit(&mut emit));
            }
        }
        self.pose = pose;
        self.next_frame = plan.first_frame + plan.rows as u32;
        Ok(())
    }

    /// Before a segment's first row: apply its anchor, and fail with `OVERFLOW` if a
    /// row would not be finite (R-DEC-2), so that no frame of it is output.
    fn prepare_segment(&mut self, plan: &SegmentPlan<'_>, at: u64) -> Result<(), SibError> {
        let cols = &self.header.column_order;
        if let Some(anchor) = plan.anchor {
            for (c, v) in cols.iter().zip(anchor.chunks_exact(4)) {
                self.pose[*c as usize] = f32::from_le_bytes([v[0], v[1], v[2], v[3]]);
            }
        }
        // Overflow (spec R-DEC-2): no frame of a segment that overflows may be output.
        // |pose| + rows * max|value| below f32::MAX proves it cannot; otherwise decode
        // once without output to find out.
        let max_pose = cols.iter().map(|&c| self.pose[c as usize].abs() as f64).fold(0.0, f64::max);
        // (Mode 2: predicted columns cannot overflow, spec 5.3.2; `max_abs_value` holds
        // the float columns only.)
        if max_pose + plan.rows as f64 * plan.max_abs_value >= 1.0e38 {
            let mut scratch = core::mem::take(&mut self.scratch);
            scratch.clear();
            scratch.extend_from_slice(&self.pose);
            let ok = self.run_rows(plan, &mut scratch, Rows::Discard);
            self.scratch = scratch;
            if !ok {
                return err(ErrorCode::Overflow, at, "a reconstructed value is not finite");
            }
        }
        Ok(())
    }

    /// The hot loop: per value one look-up (or float read) and one addition, one
    /// function per coding mode. Returns whether every coded value is finite at the end.
    fn run_rows(&mut self, plan: &SegmentPlan<'_>, pose: &mut [f32], rows: Rows<'_>) -> bool {
        match plan.mode {
            CodingMode::Dense => self.run_dense_rows(plan, pose, rows),
            CodingMode::Sparse => self.run_sparse_rows(plan, pose, rows),
            CodingMode::Predictive | CodingMode::PredictivePrefix => self.run_predictive_rows(plan, pose, rows),
        }
    }

    /// Mode 2 and 3: per row, the float columns as in dense mode, then every other
    /// coded column predicted from its last two values plus its residual times its
    /// step.
    fn run_predictive_rows(&mut self, plan: &SegmentPlan<'_>, pose: &mut [f32], mut rows: Rows<'_>) -> bool {
        let pp = plan.predictive.as_ref().expect("a predictive plan");
        if let Rows::Into(out) = &mut rows {
            if plan.first_row == 0 && !plan.pull && plan.rows <= pp.cached_rows {
                return self.rebuild_columns(plan, pp, pose, out);
            }
        }
        let h = &self.header;
        let f = h.fdf as usize;
        let (float_cols, coded_cols) = h.column_order.split_at(f);
        let c = coded_cols.len();
        // P2 := P1 at the segment's first row (spec 5.3.2), so a segment decodes alone.
        // (A one-row plan of the pull API past row 0 keeps the `P2` of the row before.)
        let [previous, half, slope] = &pp.groups;
        if plan.first_row == 0 {
            self.prev.clear();
            self.prev.extend(previous.iter().chain(half).chain(slope).map(|&(k, _)| pose[k as usize]));
        }
        let floats = &plan.data[..4 * plan.rows * f];
        let (_, prev) = self.prev.split_at_mut(previous.len());
        let (prev_half, prev_slope) = prev.split_at_mut(half.len());
        // Rows past the cached ones: decoded again from where the cache ends, one row
        // at a time into `row` (entries of model-0 columns stay 0), by the reader of
        // the segment's mode. A whole-segment run reads from a copy of mode 3's
        // positions, so an overflow dry run moves nothing.
        let mut rest = match pp.coder {
            ResidualCoder::Rans => Rest::Rans(RowDecoder::resume_to(&pp.columns, pp.stream, pp.stream_at, pp.resume.get(), Some(&pp.slots))),
            ResidualCoder::Prefix => {
                let cursors = if plan.pull {
                    &mut self.prefix_resume
                } else {
                    self.prefix_work.clear();
                    self.prefix_work.extend_from_slice(&self.prefix_resume);
                    &mut self.prefix_work
                };
                Rest::Prefix(PrefixRows::new(&pp.columns, &self.codes, pp.stream, &pp.slots), cursors)
            }
        };
        if plan.first_row == 0 {
            self.prefix_escapes_read.clear();
            self.prefix_escapes_read.resize(c, 0);
        }
        let row = &mut self.row;
        row.clear();
        row.resize(c, 0);
        for r in 0..plan.rows {
            for (&k, v) in float_cols.iter().zip(floats[4 * r * f..].chunks_exact(4)) {
                add(pose, k, f32::from_le_bytes([v[0], v[1], v[2], v[3]]));
            }
            // Columns are independent, so any order gives the spec's result (5.3.2).
            let at_row = plan.first_row + r;
            let q: &[i32] = match (&mut rest, at_row < pp.cached_rows) {
                (Rest::Rans(_), true) => &self.residuals[at_row * c..(at_row + 1) * c],
                (Rest::Prefix(..), true) => {
                    for (j, (&s, read)) in pp.slots.iter().zip(self.prefix_escapes_read.iter_mut()).enumerate() {
                        row[s] = self.prefix_cache.residual(j, at_row, read);
                    }
                    &row[..]
                }
                // The checking pass read these same bytes without error.
                (Rest::Rans(rows), false) => {
                    let ok = rows.next_row(row);
                    debug_assert!(ok.is_ok(), "a checked stream decodes again");
                    &row[..]
                }
                (Rest::Prefix(rows, cursors), false) => {
                    rows.next_row(cursors, row);
                    &row[..]
                }
            };
            let (q_previous, q) = q.split_at(previous.len());
            let (q_half, q_slope) = q.split_at(half.len());
            for (&(k, step), &q) in previous.iter().zip(q_previous) {
                add(pose, k, q as f32 * step);
            }
            for ((&(k, step), &q), p2) in half.iter().zip(q_half).zip(prev_half.iter_mut()) {
                let p1 = get(pose, k);
                set(pose, k, Predictor::HalfSlope.predict(p1, *p2) + q as f32 * step);
                *p2 = p1;
            }
            for ((&(k, step), &q), p2) in slope.iter().zip(q_slope).zip(prev_slope.iter_mut()) {
                let p1 = get(pose, k);
                set(pose, k, Predictor::Slope.predict(p1, *p2) + q as f32 * step);
                *p2 = p1;
            }
            rows.put(r, pose);
        }
        if let (true, Rest::Rans(rows)) = (plan.pull, &rest) {
            pp.resume.set(rows.position());
        }
        h.column_order.iter().all(|&k| pose[k as usize].is_finite())
    }

    /// [`run_predictive_rows`](Self::run_predictive_rows) for a whole segment whose
    /// residuals are all in the cache, into `out` (`decode_into`): column by column
    /// instead of row by row, four columns of one predictor at a time (four
    /// independent chains of additions). Each value is the same binary32 operations
    /// on the same operands as in the row loop, so the output is the same bits.
    fn rebuild_columns(&self, plan: &SegmentPlan<'_>, pp: &PredictivePlan<'_>, pose: &mut [f32], out: &mut [f32]) -> bool {
        let h = &self.header;
        let (m, f, rows) = (pose.len(), h.fdf as usize, plan.rows);
        if rows == 0 {
            return true;
        }
        let out = &mut out[..rows * m];
        // The DOFs outside the mask keep their value (`src_map` puts them past the
        // coded columns).
        let coded = h.coded_dofs();
        for (k, _) in self.src_map.iter().enumerate().filter(|(_, &at)| at as usize >= coded) {
            let v = pose[k];
            out.iter_mut().skip(k).step_by(m).for_each(|o| *o = v);
        }
        let floats = &plan.data[..4 * rows * f];
        for (i, &k) in h.column_order[..f].iter().enumerate() {
            let k = k as usize;
            let mut v = pose[k];
            for (o, b) in out.iter_mut().skip(k).step_by(m).zip(floats[4 * i..].chunks_exact(4).step_by(f)) {
                v += f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                *o = v;
            }
            pose[k] = v;
        }
        // Mode 2's cache holds slot `s`'s residual of row `t` at `t * c + s`; mode 3's
        // is column by column, in column order.
        let c = pp.columns.len();
        let mut column_of = vec![0; c];
        for (j, &s) in pp.slots.iter().enumerate() {
            column_of[s] = j;
        }
        let mut slot = 0;
        for (group, predictor) in pp.groups.iter().zip([Predictor::Previous, Predictor::HalfSlope, Predictor::Slope]) {
            let mut fours = group.chunks_exact(4);
            for four in &mut fours {
                let four: &[(u16, f32); 4] = four.try_into().expect("four columns");
                self.rebuild_predicted(pp, predictor, four, core::array::from_fn(|i| slot + i), &column_of, rows, pose, out);
                slot += 4;
            }
            for one in fours.remainder() {
                self.rebuild_predicted(pp, predictor, core::array::from_ref(one), [slot], &column_of, rows, pose, out);
                slot += 1;
            }
        }
        h.column_order.iter().all(|&k| pose[k as usize].is_finite())
    }

    /// [`rebuild_lanes`] for the predicted columns in `slots`, with the prediction
    /// and the cache's layout chosen once, not per value.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn rebuild_predicted<const N: usize>(
        &self,
        pp: &PredictivePlan<'_>,
        predictor: Predictor,
        cols: &[(u16, f32); N],
        slots: [usize; N],
        column_of: &[usize],
        rows: usize,
        pose: &mut [f32],
        out: &mut [f32],
    ) {
        fn with<const N: usize>(
            predictor: Predictor,
            cols: &[(u16, f32); N],
            q: impl FnMut(usize, usize) -> i32,
            rows: usize,
            pose: &mut [f32],
            out: &mut [f32],
        ) {
            match predictor {
                Predictor::Previous => rebuild_lanes(|p1, _| p1, cols, q, rows, pose, out),
                Predictor::HalfSlope => rebuild_lanes(|p1, p2| Predictor::HalfSlope.predict(p1, p2), cols, q, rows, pose, out),
                Predictor::Slope => rebuild_lanes(|p1, p2| Predictor::Slope.predict(p1, p2), cols, q, rows, pose, out),
            }
        }
        match pp.coder {
            ResidualCoder::Rans => {
                let c = pp.columns.len();
                let q = &self.residuals[..rows * c];
                with(predictor, cols, |i, t| q[t * c + slots[i]], rows, pose, out)
            }
            ResidualCoder::Prefix => {
                let lanes = slots.map(|s| self.prefix_cache.column(column_of[s]));
                match predictor {
                    Predictor::Previous => rebuild_escaped(|p1, _| p1, cols, lanes, rows, pose, out),
                    Predictor::HalfSlope => rebuild_escaped(|p1, p2| Predictor::HalfSlope.predict(p1, p2), cols, lanes, rows, pose, out),
                    Predictor::Slope => rebuild_escaped(|p1, p2| Predictor::Slope.predict(p1, p2), cols, lanes, rows, pose, out),
                }
            }
        }
    }

    /// Copy `pose` into the column-order state of the SIMD kernels.
    #[cfg(all(feature = "simd", target_arch = "x86_64"))]
    fn columns_in(&mut self, pose: &[f32]) {
        let m = self.header.coded_dofs();
        for (&k, &v) in self.src_map.iter().zip(pose) {
            self.col_state[k as usize] = v;
        }
        // Padding lanes absorb the tail of each group; start them from zero.
        self.col_state[m..m + PAD].fill(0.0);
    }

    /// Copy the column-order state back into `pose`; whether every coded value is finite.
    #[cfg(all(feature = "simd", target_arch = "x86_64"))]
    fn columns_out(&self, pose: &mut [f32]) -> bool {
        for (p, &k) in pose.iter_mut().zip(&self.src_map) {
            *p = self.col_state[k as usize];
        }
        self.col_state[..self.header.coded_dofs()].iter().all(|v| v.is_finite())
    }

    /// Mode 0 (dense): every row holds every coded column.
    fn run_dense_rows(&mut self, plan: &SegmentPlan<'_>, pose: &mut [f32], mut rows: Rows<'_>) -> bool {
        let h = &self.header;
        let (m, f, w) = (h.coded_dofs(), h.fdf as usize, h.index_width());
        #[cfg(all(feature = "simd", target_arch = "x86_64"))]
        if self.simd && w == 1 && m > 0 {
            self.columns_in(pose);
            let (table, src_map, state) = (&*self.table8, &self.src_map[..], &mut self.col_state[..]);
            // SAFETY: `self.simd` means AVX2 and POPCNT were detected; `state` has
            // `M + PAD >= m + PAD` values; `plan_segment` checked that `data` holds
            // `rows` rows of `4 f + (m - f)` bytes.
            unsafe { kernels::dense_rows(plan.data, plan.rows, (m, f), table, state, |r, s| rows.put_columns(r, s, src_map, pose)) };
            return self.columns_out(pose);
        }
        let cols = &h.column_order[..];
        let (float_cols, index_cols) = cols.split_at(f);
        let row_len = 4 * f + w * (m - f);
        if row_len == 0 {
            // No coded columns: every frame is the initial pose.
            for r in 0..plan.rows {
                rows.put(r, pose);
            }
        } else {
            for (r, row) in plan.data.chunks_exact(row_len).enumerate() {
                let (floats, indices) = row.split_at(4 * f);
                for (&c, v) in float_cols.iter().zip(floats.chunks_exact(4)) {
                    add(pose, c, f32::from_le_bytes([v[0], v[1], v[2], v[3]]));
                }
                if w == 1 {
                    let table = &*self.table8;
                    for (&c, &i) in index_cols.iter().zip(indices) {
                        add(pose, c, table[i as usize]);
                    }
                } else {
                    for (&c, i) in index_cols.iter().zip(indices.chunks_exact(2)) {
                        add(pose, c, self.table16[u16::from_le_bytes([i[0], i[1]]) as usize]);
                    }
                }
                rows.put(r, pose);
            }
        }
        cols.iter().all(|&c| pose[c as usize].is_finite())
    }

    /// Mode 1 (sparse): each row has a mask of the coded columns it holds.
    fn run_sparse_rows(&mut self, plan: &SegmentPlan<'_>, pose: &mut [f32], mut rows: Rows<'_>) -> bool {
        let h = &self.header;
        let (m, f, w) = (h.coded_dofs(), h.fdf as usize, h.index_width());
        #[cfg(all(feature = "simd", target_arch = "x86_64"))]
        if self.simd && w == 1 && f == 0 && m > 0 {
            self.columns_in(pose);
            let (table, src_map, state) = (&*self.table8, &self.src_map[..], &mut self.col_state[..]);
            // SAFETY: `self.simd` means AVX2 and POPCNT were detected; `state` has
            // `M + PAD >= m + PAD` values; `plan_segment` validated every row (mask
            // padding bits zero, one index byte per set bit).
            unsafe { kernels::sparse_rows(plan.data, plan.rows, m, table, state, |r, s| rows.put_columns(r, s, src_map, pose)) };
            return self.columns_out(pose);
        }
        let cols = &h.column_order[..];
        let mask_len = m.div_ceil(8);
        let mut q = 0usize;
        let d = plan.data;
        for r in 0..plan.rows {
            let mask = &d[q..q + mask_len];
            q += mask_len;
            // Walk the set bits only: an absent value costs nothing. (Validation
            // has checked that the padding bits are zero, so every `j < m`, and
            // that the row holds exactly the values its mask announces.)
            for (byte, &bits) in mask.iter().enumerate() {
                let mut bits = bits;
                while bits != 0 {
                    let j = byte * 8 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    let c = cols[j];
                    let v = if j < f {
                        let v = f32::from_le_bytes([d[q], d[q + 1], d[q + 2], d[q + 3]]);
                        q += 4;
                        v
                    } else if w == 1 {
                        q += 1;
                        self.table8[d[q - 1] as usize]
                    } else {
                        q += 2;
                        self.table16[u16::from_le_bytes([d[q - 2], d[q - 1]]) as usize]
                    };
                    add(pose, c, v);
                }
            }
            rows.put(r, pose);
        }
        cols.iter().all(|&c| pose[c as usize].is_finite())
    }
}

/// What [`Body::run_predictive_rows`] reads the rows past the residual cache with.
enum Rest<'a> {
    Rans(RowDecoder<'a>),
    Prefix(PrefixRows<'a>, &'a mut Vec<Cursor>),
}

/// [`rebuild_lanes`] from mode 3's cache: the rows between escapes (of any of the
/// `N` columns) in a loop that reads one byte per residual, with one bounds check
/// per row; each escape's row apart.
#[inline(always)]
fn rebuild_escaped<const N: usize>(
    predict: impl Fn(f32, f32) -> f32 + Copy,
    cols: &[(u16, f32); N],
    lanes: [CachedColumn<'_>; N],
    rows: usize,
    pose: &mut [f32],
    out: &mut [f32],
) {
    let m = pose.len();
    let ks = cols.map(|(k, _)| k as usize);
    let steps = cols.map(|(_, step)| step);
    assert!(ks.iter().all(|&k| k < m) && lanes.iter().all(|l| l.lane.len() >= rows) && out.len() >= rows * m);
    // P2 := P1 at the segment's first row (spec 5.3.2).
    let mut p1 = ks.map(|k| pose[k]);
    let mut p2 = p1;
    let mut next_escape = [0usize; N];
    let mut from = 0;
    loop {
        let until = (0..N).map(|i| lanes[i].escapes.get(next_escape[i]).map_or(rows, |e| e.0 as usize)).min().unwrap_or(rows);
        let q = lanes.map(|l| &l.lane[from..until]);
        for (t, row) in (from..until).zip(out[from * m..until * m].chunks_exact_mut(m)) {
            // Whole arrays, so that the N lanes may share vector instructions.
            let r: [f32; N] = core::array::from_fn(|i| q[i][t - from] as f32);
            let v: [f32; N] = core::array::from_fn(|i| predict(p1[i], p2[i]) + r[i] * steps[i]);
            p2 = p1;
            p1 = v;
            for i in 0..N {
                row[ks[i]] = v[i];
            }
        }
        if until == rows {
            break;
        }
        let row = &mut out[until * m..(until + 1) * m];
        for i in 0..N {
            let r = lanes[i].residual(until, &mut next_escape[i]);
            let v = predict(p1[i], p2[i]) + r as f32 * steps[i];
            p2[i] = p1[i];
            p1[i] = v;
            row[ks[i]] = v;
        }
        from = until + 1;
    }
    for (k, v) in ks.into_iter().zip(p1) {
        pose[k] = v;
    }
}

/// `N` predicted columns of one predictor, every row of the segment into `out`
/// (`M = pose.len()` values per row): column `i` is `(source DOF, step)`, its
/// residual of row `t` is `q(i, t)` (called for the rows in order), and `pose` holds
/// each column's value before the segment and gets its last.
#[inline(always)]
fn rebuild_lanes<const N: usize>(
    predict: impl Fn(f32, f32) -> f32,
    cols: &[(u16, f32); N],
    mut q: impl FnMut(usize, usize) -> i32,
    rows: usize,
    pose: &mut [f32],
    out: &mut [f32],
) {
    let m = pose.len();
    let ks = cols.map(|(k, _)| k as usize);
    let steps = cols.map(|(_, step)| step);
    // P2 := P1 at the segment's first row (spec 5.3.2).
    let mut p1 = ks.map(|k| pose[k]);
    let mut p2 = p1;
    for (t, row) in out.chunks_exact_mut(m).take(rows).enumerate() {
        // Whole arrays, so that the N lanes may share vector instructions.
        let r: [f32; N] = core::array::from_fn(|i| q(i, t) as f32);
        let v: [f32; N] = core::array::from_fn(|i| predict(p1[i], p2[i]) + r[i] * steps[i]);
        p2 = p1;
        p1 = v;
        for i in 0..N {
            row[ks[i]] = v[i];
        }
    }
    for (k, v) in ks.into_iter().zip(p1) {
        pose[k] = v;
    }
}

/// `pose[c]`, for a `c` from the validated column order (see [`add`]).
#[inline(always)]
fn get(pose: &[f32], c: u16) -> f32 {
    // In bounds: every column_order entry is < source_dofs = pose.len() (see `add`).
    pose[c as usize]
}

/// `pose[c] = v`, for a `c` from the validated column order (see [`add`]).
#[inline(always)]
fn set(pose: &mut [f32], c: u16, v: f32) {
    pose[c as usize] = v
}

/// `pose[c] += v`. `c` comes from a validated `column_order` (every entry `< M`,
/// spec R-HEAD-11) and `pose` has `M` entries, so the index is always in bounds.
#[inline(always)]
fn add(pose: &mut [f32], c: u16, v: f32) {
    // The bounds check stays: the scalar path is the reference and has no `unsafe`.
    // (`Body::header.column_order` is only built by `parse_head`, which rejects any
    // entry >= source_dofs, and `pose.len() == source_dofs`, so it never fails.)
    pose[c as usize] += v
}

/// Check a run of `f32` values is finite; returns the largest magnitude.
///
/// Works on the bit patterns: with the sign cleared, IEEE 754 ordering of finite
/// values equals integer ordering and every non-finite value is `>= 0x7F80_0000`, so
/// one integer max over the run (which vectorises) answers both questions.
fn check_finite(bytes: &[u8], at: u64, what: &str) -> Result<f64, SibError> {
    const EXP_ALL_ONES: u32 = 0x7F80_0000;
    // (This form, a `try_into` word and a compare-select, vectorises; `Iterator::max`
    // or building the word byte by byte does not.)
    let mut max_bits = 0u32;
    for c in bytes.chunks_exact(4) {
        let v = u32::from_le_bytes(c.try_into().expect("4 bytes")) & 0x7FFF_FFFF;
        max_bits = if v > max_bits { v } else { max_bits };
    }
    if max_bits >= EXP_ALL_ONES {
        let i = bytes.chunks_exact(4).position(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]) & 0x7FFF_FFFF >= EXP_ALL_ONES).expect("max found one");
        return err(ErrorCode::NonFinite, at + 4 * i as u64, format!("{what} is not finite"));
    }
    Ok(f32::from_bits(max_bits) as f64)
}

fn check_indices(bytes: &[u8], width: usize, table_len: usize, at: u64) -> Result<(), SibError> {
    let bad = |i: usize, v: usize| err(ErrorCode::IndexOutOfRange, at + (i * width) as u64, format!("index {v} is not below table_len {table_len}"));
    if width == 1 {
        // Fast path: one pass for the maximum, a second only to locate a failure. (A
        // plain fold, unlike `Iterator::max`, compiles to a vectorised byte maximum:
        // ~0.1 instead of ~2 instructions per index.)
        if !bytes.is_empty() && bytes.iter().fold(0u8, |a, &b| a.max(b)) as usize >= table_len {
            let i = bytes.iter().position(|&b| b as usize >= table_len).expect("max found one");
            return bad(i, bytes[i] as usize);
        }
    } else {
        for (i, c) in bytes.chunks_exact(2).enumerate() {
            let v = u16::from_le_bytes([c[0], c[1]]) as usize;
            if v >= table_len {
                return bad(i, v);
            }
        }
    }
    Ok(())
}

/// Set bits of `mask`, 8 bytes per `count_ones` (without POPCNT a byte-wise count
/// costs as much per byte as this does per word).
fn ones(mask: &[u8]) -> usize {
    let mut chunks = mask.chunks_exact(8);
    let mut n: usize = chunks.by_ref().map(|c| u64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]).count_ones() as usize).sum();
    let rest = chunks.remainder();
    if !rest.is_empty() {
        let mut w = [0u8; 8];
        w[..rest.len()].copy_from_slice(rest);
        n += u64::from_le_bytes(w).count_ones() as usize;
    }
    n
}

fn count_present(mask: &[u8], m: usize, f: usize) -> (usize, usize) {
    let total = ones(mask);
    let floats = if f == m {
        total
    } else if f == 0 {
        0
    } else {
        let full = f / 8;
        let mut c = ones(&mask[..full]);
        if f % 8 != 0 {
            c += (mask[full] & ((1u8 << (f % 8)) - 1)).count_ones() as usize;
        }
        c
    };
    (floats, total - floats)
}

/// The streaming decoder. Offer it bytes in pieces of any size, in one of two styles:
///
/// - **pull** ([`update`](Self::update), in the manner of image-png's
///   `StreamingDecoder::update`): each call does at most one unit of work (the
///   header, the initial pose, the skeleton, one frame, a skipped chunk, a lost
///   range, the end) and returns how many input bytes it consumed and what it
///   completed, with the frame data borrowed from the decoder. The caller decides
///   when to call again and may stop at any frame;
/// - **push** ([`feed`](Self::feed)): it calls a sink with every event the bytes
///   complete.
///
/// Both report the same events in the same order for any split of the input, and
/// hold at most one chunk plus the pose (spec 7.2; a predictive segment adds its
/// residuals). Once failed, a decoder stays failed and returns the same error.
pub struct StreamDecoder {
    machine: Machine,
    /// Bytes of an incomplete chunk carried over between calls; in pull mode, also
    /// the whole chunk whose units are being reported (`held`).
    pending: Vec<u8>,
    /// Absolute file offset of `pending[0]` (or of the next byte when empty).
    pending_at: u64,
    /// Pull mode: what the chunk in `pending` still has to report, in order.
    units: VecDeque<Unit>,
    /// Pull mode: `pending` holds a whole chunk already processed.
    held: bool,
    /// Pull mode: the skeleton of the `skel` chunk, kept to be lent out.
    skeleton: Option<(Skeleton, Vec<u8>)>,
    /// Frames `0..k` were reconstructed (output, or written into the buffer of
    /// [`decode_into`]) when the decoder failed: what [`Recovery::Salvage`] keeps.
    reconstructed_at_failure: u32,
}

/// What [`StreamDecoder::update`] completed.
#[derive(Debug)]
pub enum Progress<'a> {
    /// Every byte offered was consumed and no unit of work was completed: call again
    /// with the next bytes (or [`StreamDecoder::finish`] at the end of the input).
    NeedMore,
    /// One unit of work was completed. Its data is borrowed from the decoder until
    /// the next call.
    Event(Event<'a>),
}

/// A unit of work of the pull API whose data the decoder holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Unit {
    /// `Event::Header`, from `Body::header`.
    Header,
    /// `Event::Frame { index: 0 }`, from `Body::header.initial_pose`.
    InitialPose,
    /// `Event::Skeleton`, from `StreamDecoder::skeleton`.
    Skeleton,
    Lost {
        first_frame: u32,
        count: u32,
    },
    Skipped {
        chunk_type: [u8; 4],
        offset: u64,
        length: u32,
    },
    /// The rows of `Body::deferred`, one frame per call.
    Rows,
    End,
}

impl StreamDecoder {
    /// A decoder at the start of a file.
    pub fn new(opts: DecoderOptions) -> Self {
        StreamDecoder {
            machine: Machine { opts, state: State::Signature(0) },
            pending: Vec::new(),
            pending_at: 0,
            units: VecDeque::new(),
            held: false,
            skeleton: None,
            reconstructed_at_failure: 0,
        }
    }

    /// The header, once `HEAD` has been read.
    pub fn header(&self) -> Option<&FileHeader> {
        match &self.machine.state {
            State::Body(b) => Some(&b.header),
            _ => None,
        }
    }

    /// Whether `DONE` has been read.
    pub fn is_done(&self) -> bool {
        matches!(self.machine.state, State::Done)
    }

    /// Offer the next bytes of the file and do at most one unit of work (pull style).
    ///
    /// Returns the number of bytes of `input` consumed and what was completed. On
    /// [`Progress::Event`] the caller continues with `&input[consumed..]` (which may
    /// be empty: the decoder may still have frames of the last chunk to report);
    /// on [`Progress::NeedMore`] all of `input` was consumed. The decoder copies each
    /// chunk it needs into its buffer (at most one chunk, `max_chunk_bytes`), so the
    /// caller may reuse or drop `input` between calls. Stopping early is dropping the
    /// decoder; [`finish`](Self::finish) checks that the file was complete.
    ///
    /// ```
    /// # fn main() -> Result<(), sibap::SibError> {
    /// # let bytes = sibap::doc_example_file();
    /// use sibap::{DecoderOptions, Event, Progress, StreamDecoder};
    /// let mut dec = StreamDecoder::new(DecoderOptions::default());
    /// let mut input = &bytes[..];
    /// // Stop after frame 1, without reading the rest.
    /// let second = loop {
    ///     let (used, progress) = dec.update(input)?;
    ///     input = &input[used..];
    ///     match progress {
    ///         Progress::Event(Event::Frame { index: 1, values }) => break values.to_vec(),
    ///         Progress::Event(_) => {}
    ///         Progress::NeedMore => unreachable!("the whole file was offered"),
    ///     }
    /// };
    /// assert_eq!(second, [0.5, 12.0]);
    /// # Ok(()) }
    /// ```
    pub fn update(&mut self, input: &[u8]) -> Result<(usize, Progress<'_>), SibError> {
        if let State::Failed(e) = &self.machine.state {
            return Err(e.clone());
        }
        match self.pull(input) {
            Ok(used) => Ok((used, self.next_unit())),
            Err(e) => {
                self.units.clear();
                self.fail(e.clone());
                Err(e)
            }
        }
    }

    /// Offer the next bytes of the file (push style): `sink` is called with each event
    /// as soon as it is known. Events [`update`](Self::update) completed but has not
    /// yet returned are sent first.
    pub fn feed(&mut self, data: &[u8], sink: &mut dyn FnMut(Event<'_>)) -> Result<(), SibError> {
        while !self.units.is_empty() {
            if let Progress::Event(e) = self.next_unit() {
                sink(e);
            }
        }
        self.release_held();
        self.feed_with(data, sink, None)
    }

    /// [`feed`](Self::feed), with segment rows written straight into `direct` (the
    /// whole `n * M` output) instead of being sent to the sink as `Event::Frame`.
    fn feed_with(&mut self, mut data: &[u8], sink: &mut dyn FnMut(Event<'_>), direct: Option<&mut [f32]>) -> Result<(), SibError> {
        if let State::Failed(e) = &self.machine.state {
            return Err(e.clone());
        }
        let result = self.feed_inner(&mut data, sink, direct);
        if let Err(e) = &result {
            self.fail(e.clone());
        }
        result
    }

    /// Enter the failed state, noting how many frames were reconstructed before.
    fn fail(&mut self, e: SibError) {
        if let State::Body(b) = &self.machine.state {
            // Frames from a pending lost range on were never written.
            self.reconstructed_at_failure = b.lost_from.unwrap_or(b.next_frame);
        }
        self.machine.state = State::Failed(e);
    }

    /// Signal the end of input: fails with `TRUNCATED` unless `DONE` was read.
    pub fn finish(&mut self) -> Result<(), SibError> {
        match &self.machine.state {
            State::Failed(e) => Err(e.clone()),
            State::Done => Ok(()),
            _ => {
                let end = self.pending_at + self.pending.len() as u64;
                let e = SibError::new(ErrorCode::Truncated, end, "input ends before the DONE chunk");
                self.fail(e.clone());
                Err(e)
            }
        }
    }

    /// Match the signature, byte by byte so a wrong file fails at once.
    fn signature(&mut self, data: &mut &[u8]) -> Result<(), SibError> {
        while let State::Signature(matched) = self.machine.state {
            let Some((&b, rest)) = data.split_first() else { return Ok(()) };
            if b != SIGNATURE[matched] {
                return err(ErrorCode::BadSignature, 0, "not a SIB file (signature mismatch)");
            }
            *data = rest;
            self.pending_at += 1;
            self.machine.state = if matched + 1 == SIGNATURE.len() { State::Header } else { State::Signature(matched + 1) };
        }
        Ok(())
    }

    /// Pull mode: consume bytes until a chunk leaves units to report (or the input
    /// ends); returns the bytes consumed.
    fn pull(&mut self, input: &[u8]) -> Result<usize, SibError> {
        if !self.units.is_empty() {
            return Ok(0);
        }
        self.release_held();
        let mut data = input;
        self.signature(&mut data)?;
        while !data.is_empty() {
            if matches!(self.machine.state, State::Done) {
                return err(ErrorCode::TrailingData, self.pending_at, "bytes after the DONE chunk");
            }
            // Every chunk is assembled in `pending`, taking only the bytes it needs (it
            // holds at most the framing, then one chunk). It grows geometrically, so
            // bytes fed one at a time cost O(1) allocation each, and never past twice
            // what has arrived (a declared length is not trusted before it is checked).
            let need = Self::bytes_needed(&self.pending);
            let take_now = need.min(data.len());
            grow(&mut self.pending, take_now, need);
            self.pending.extend_from_slice(&data[..take_now]);
            data = &data[take_now..];
            if self.pending.len() < 8 {
                continue;
            }
            let limits = self.machine.opts.limits;
            let Some(chunk) = split_chunk(&self.pending, self.pending_at, &limits)? else { continue };
            let (mut units, mut skeleton) = (core::mem::take(&mut self.units), None);
            let mut record = |event: Event<'_>| {
                units.push_back(match event {
                    Event::Header(_) => Unit::Header,
                    // In pull mode only the initial pose comes through the sink.
                    Event::Frame { .. } => Unit::InitialPose,
                    Event::Skeleton(s, levels) => {
                        skeleton = Some((s.clone(), levels.to_vec()));
                        Unit::Skeleton
                    }
                    Event::Lost { first_frame, count } => Unit::Lost { first_frame, count },
                    Event::Skipped { chunk_type, offset, length } => Unit::Skipped { chunk_type, offset, length },
                    Event::End => Unit::End,
                })
            };
            let result = self.machine.on_chunk(&chunk, self.pending_at, &mut record, None, true);
            self.units = units;
            if skeleton.is_some() {
                self.skeleton = skeleton;
            }
            result?;
            if matches!(&self.machine.state, State::Body(b) if b.deferred.is_some()) {
                self.units.push_back(Unit::Rows);
            }
            self.held = true;
            if !self.units.is_empty() {
                break;
            }
            self.release_held();
        }
        Ok(input.len() - data.len())
    }

    /// Pull mode: drop the chunk whose units have all been reported (and the
    /// skeleton lent out from it).
    fn release_held(&mut self) {
        if self.held {
            self.pending_at += self.pending.len() as u64;
            self.pending.clear();
            self.held = false;
            self.skeleton = None;
        }
    }

    /// Pull mode: report the next unit (each call removes one unit or one row).
    fn next_unit(&mut self) -> Progress<'_> {
        let StreamDecoder { machine, pending, units, skeleton, .. } = self;
        let Some(&unit) = units.front() else { return Progress::NeedMore };
        if unit != Unit::Rows {
            units.pop_front();
        }
        let body = match &mut machine.state {
            State::Body(b) => Some(&mut **b),
            _ => None,
        };
        let event = match (unit, body) {
            (Unit::Header, Some(b)) => Event::Header(&b.header),
            (Unit::InitialPose, Some(b)) => Event::Frame { index: 0, values: &b.header.initial_pose },
            (Unit::Skeleton, _) => match skeleton {
                Some((s, levels)) => Event::Skeleton(s, levels),
                None => return Progress::NeedMore,
            },
            (Unit::Lost { first_frame, count }, _) => Event::Lost { first_frame, count },
            (Unit::Skipped { chunk_type, offset, length }, _) => Event::Skipped { chunk_type, offset, length },
            (Unit::End, _) => Event::End,
            (Unit::Rows, Some(b)) => {
                let payload = pending.get(8..pending.len().saturating_sub(4)).unwrap_or_default();
                let index = b.step_deferred(payload);
                if b.deferred.is_none() {
                    units.pop_front();
                }
                match index {
                    Some(index) => Event::Frame { index, values: &b.pose },
                    None => return Progress::NeedMore,
                }
            }
            // (Header, initial pose and rows exist only in the body state.)
            (Unit::Rows, None) => {
                units.pop_front();
                return Progress::NeedMore;
            }
            (Unit::Header | Unit::InitialPose, None) => return Progress::NeedMore,
        };
        Progress::Event(event)
    }

    fn feed_inner(&mut self, data: &mut &[u8], sink: &mut dyn FnMut(Event<'_>), mut direct: Option<&mut [f32]>) -> Result<(), SibError> {
        self.signature(data)?;
        loop {
            if data.is_empty() {
                return Ok(());
            }
            if matches!(self.machine.state, State::Done) {
                return err(ErrorCode::TrailingData, self.pending_at, "bytes after the DONE chunk");
            }
            if self.pending.is_empty() {
                // Zero-copy path: parse whole chunks straight from the caller's bytes.
                let used = self.run_chunks(data, sink, direct.as_deref_mut())?;
                self.pending.extend_from_slice(&data[used..]);
                return Ok(());
            }
            // Complete the pending chunk, taking only the bytes it still needs, so
            // feeding one byte at a time costs O(1) per byte.
            let mut pending = core::mem::take(&mut self.pending);
            let need = Self::bytes_needed(&pending);
            let take_now = need.min(data.len());
            // Geometric growth (see `grow`): linear total allocation for any split.
            grow(&mut pending, take_now, need);
            pending.extend_from_slice(&data[..take_now]);
            *data = &data[take_now..];
            let used = self.run_chunks(&pending, sink, direct.as_deref_mut())?;
            pending.drain(..used);
            self.pending = pending;
        }
    }

    /// How many more bytes the incomplete chunk in `pending` needs (at least 1).
    fn bytes_needed(pending: &[u8]) -> usize {
        if pending.len() < 8 {
            return 8 - pending.len();
        }
        let len = u32::from_le_bytes([pending[0], pending[1], pending[2], pending[3]]) as usize;
        len.saturating_add(12).saturating_sub(pending.len()).max(1)
    }

    /// Process every complete chunk at the front of `input`; returns bytes consumed.
    fn run_chunks(&mut self, input: &[u8], sink: &mut dyn FnMut(Event<'_>), mut direct: Option<&mut [f32]>) -> Result<usize, SibError> {
        let mut used = 0;
        while used < input.len() {
            if matches!(self.machine.state, State::Done) {
                return err(ErrorCode::TrailingData, self.pending_at, "bytes after the DONE chunk");
            }
            let limits = self.machine.opts.limits;
            let Some(chunk) = split_chunk(&input[used..], self.pending_at, &limits)? else { break };
            self.machine.on_chunk(&chunk, self.pending_at, sink, direct.as_deref_mut(), false)?;
            used += chunk.total;
            self.pending_at += chunk.total as u64;
        }
        Ok(used)
    }
}

/// Make room for `take_now` more bytes of a chunk that still needs `need`: capacity
/// doubles (so bytes fed one at a time cost O(1) allocation each) but never goes past
/// the chunk's end (so the buffer holds at most one chunk, spec 7.2).
fn grow(pending: &mut Vec<u8>, take_now: usize, need: usize) {
    if pending.capacity() - pending.len() < take_now {
        let extra = pending.capacity().max(64).max(take_now).min(need);
        pending.reserve_exact(extra);
    }
}

/// A whole file decoded into memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Decoded {
    /// The validated `HEAD`.
    pub header: FileHeader,
    /// The `skel` chunk, if the file has one: the skeleton and each joint's level.
    pub skeleton: Option<(Skeleton, Vec<u8>)>,
    /// `n * M` values, frame by frame, source DOF order. In recovery mode a lost
    /// frame (see [`Decoded::lost`]) repeats the last frame reconstructed before it,
    /// so the output keeps `n` rows.
    pub frames: Vec<f32>,
    /// Recovery mode: the frames that could not be reconstructed, as ranges of frame
    /// indices in increasing order (empty in strict mode, and for an intact file).
    pub lost: Vec<core::ops::Range<u32>>,
    /// [`Recovery::Salvage`]: the error that ended the decode early (the frames from
    /// there on are in [`Decoded::lost`]); `None` when the file was read to `DONE`.
    pub stopped_by: Option<SibError>,
}

impl Decoded {
    /// Number of lost frames (the total length of [`Decoded::lost`]).
    pub fn lost_frames(&self) -> u64 {
        self.lost.iter().map(|r| (r.end - r.start) as u64).sum()
    }
}

/// Record frames `from..to` as lost, merged with a range that ends at `from`.
fn note_lost(lost: &mut Vec<core::ops::Range<u32>>, from: u32, to: u32) {
    if from >= to {
        return;
    }
    match lost.last_mut() {
        Some(r) if r.end == from => r.end = to,
        _ => lost.push(from..to),
    }
}

/// Append `count` copies of the last frame (`m` values) to `frames`: how a lost frame
/// appears in the whole-buffer output.
fn repeat_last(frames: &mut Vec<f32>, m: usize, count: u32) {
    // Exactly the n rows the header declared (and checked), no geometric overshoot.
    frames.reserve_exact((count as usize).saturating_mul(m));
    let last = frames.len().saturating_sub(m);
    for _ in 0..count {
        frames.extend_from_within(last..last + m);
    }
}

/// Decode a whole file held in memory.
///
/// Memory: the output (`4·n·M` bytes, grown as segments arrive, never past that)
/// plus the streaming decoder's bound (spec 7.2).
pub fn decode(bytes: &[u8], opts: DecoderOptions) -> Result<Decoded, SibError> {
    collect_decoded(opts, &mut |dec, sink| dec.feed(bytes, sink))
}

/// Feeds a decoder its input, sending each event to the sink it is given.
pub(crate) type Drive<'a> = dyn FnMut(&mut StreamDecoder, &mut dyn FnMut(Event<'_>)) -> Result<(), SibError> + 'a;

/// Collect the events `drive` makes a fresh decoder send into a [`Decoded`], as
/// [`decode`] does: `drive` feeds the input (SIB bytes, or a compact file's
/// expansion chunk by chunk), then the decoder is finished.
pub(crate) fn collect_decoded(opts: DecoderOptions, drive: &mut Drive<'_>) -> Result<Decoded, SibError> {
    let mut header = None;
    let mut skeleton = None;
    let mut frames: Vec<f32> = Vec::new();
    let mut lost = Vec::new();
    let mut total = 0usize;
    let mut dec = StreamDecoder::new(opts);
    let result = drive(&mut dec, &mut |ev| match ev {
        Event::Header(h) => {
            total = (h.frame_count as usize).saturating_mul(h.source_dofs as usize);
            header = Some(h.clone())
        }
        Event::Skeleton(s, l) => skeleton = Some((s.clone(), l.to_vec())),
        Event::Frame { values, .. } => {
            // Grown geometrically but never past the declared output, which HEAD
            // checked against `max_decoded_bytes` (spec 8), and only as frames come.
            if frames.capacity() - frames.len() < values.len() {
                let want = (2 * frames.capacity()).max(frames.len() + values.len()).min(total.max(frames.len() + values.len()));
                frames.reserve_exact(want - frames.len());
            }
            frames.extend_from_slice(values)
        }
        Event::Lost { first_frame, count } => {
            // Recovery: lost frames repeat the last good pose, so the output keeps n rows.
            let m = header.as_ref().map_or(0, |h: &FileHeader| h.source_dofs as usize);
            note_lost(&mut lost, first_frame, first_frame + count);
            repeat_last(&mut frames, m, count);
        }
        Event::Skipped { .. } | Event::End => {}
    });
    match result.and_then(|()| dec.finish()) {
        // (`finish` succeeded, so DONE was read, which implies HEAD.)
        Ok(()) => match header {
            Some(header) => Ok(Decoded { header, skeleton, frames, lost, stopped_by: None }),
            None => err(ErrorCode::MissingHeader, 8, "no HEAD chunk"),
        },
        Err(e) => match header {
            Some(h) if opts.recovery == Recovery::Salvage => {
                // Keep what was reconstructed; the rest of the n frames are lost.
                let m = h.source_dofs as usize;
                let done = (frames.len() / m.max(1)) as u32;
                note_lost(&mut lost, done, h.frame_count);
                repeat_last(&mut frames, m, h.frame_count - done);
                Ok(Decoded { header: h, skeleton, frames, lost, stopped_by: Some(e) })
            }
            _ => Err(e),
        },
    }
}

/// Why [`decode_into`] failed (`#[non_exhaustive]`: later versions may add reasons).
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum DecodeIntoError {
    /// The file is invalid.
    File(SibError),
    /// The caller's buffer does not hold exactly `frame_count * source_dofs` values.
    OutputSize {
        /// Values the file decodes to.
        needed: usize,
        /// Values the buffer holds.
        got: usize,
    },
}

impl From<SibError> for DecodeIntoError {
    fn from(e: SibError) -> Self {
        DecodeIntoError::File(e)
    }
}

impl core::fmt::Display for DecodeIntoError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DecodeIntoError::File(e) => e.fmt(f),
            DecodeIntoError::OutputSize { needed, got } => write!(f, "output buffer holds {got} values, the file decodes to {needed}"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for DecodeIntoError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            DecodeIntoError::File(e) => Some(e),
            DecodeIntoError::OutputSize { .. } => None,
        }
    }
}

/// Read and validate only the header, e.g. to size the buffer for [`decode_into`].
pub fn read_header(bytes: &[u8], limits: &Limits) -> Result<FileHeader, SibError> {
    if bytes.len() < 8 || bytes[..8] != SIGNATURE {
        let short = bytes.len() < 8 && SIGNATURE.starts_with(bytes);
        return if short {
            err(ErrorCode::Truncated, bytes.len() as u64, "input ends inside the signature")
        } else {
            err(ErrorCode::BadSignature, 0, "not a SIB file (signature mismatch)")
        };
    }
    match split_chunk(&bytes[8..], 8, limits)? {
        None => err(ErrorCode::Truncated, bytes.len() as u64, "input ends inside the HEAD chunk"),
        Some(c) if !c.crc_ok => err(ErrorCode::BadCrc, 8 + 8 + c.payload.len() as u64, "chunk CRC does not match"),
        Some(c) if c.chunk_type != HEAD => err(ErrorCode::MissingHeader, 8, "first chunk is not HEAD"),
        Some(c) => parse_head(c.payload, 16, limits),
    }
}

/// What [`decode_into`] filled the caller's buffer with.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct DecodedInto {
    /// The validated `HEAD`.
    pub header: FileHeader,
    /// Recovery mode: the frames that could not be reconstructed, as ranges of frame
    /// indices in increasing order (empty in strict mode and for an intact file).
    /// Their rows in the buffer repeat the last frame reconstructed before them, as in
    /// [`Decoded::frames`].
    pub lost: Vec<core::ops::Range<u32>>,
    /// [`Recovery::Salvage`]: the error that ended the decode early; `None` when the
    /// file was read to `DONE`.
    pub stopped_by: Option<SibError>,
}

impl DecodedInto {
    /// Number of lost frames (the total length of [`DecodedInto::lost`]).
    pub fn lost_frames(&self) -> u64 {
        self.lost.iter().map(|r| (r.end - r.start) as u64).sum()
    }
}

/// Decode a whole file into a caller-provided buffer of exactly `n * M` values,
/// without allocating per frame. In recovery mode the result names the lost frames,
/// exactly as [`decode`] does.
pub fn decode_into(bytes: &[u8], out: &mut [f32], opts: DecoderOptions) -> Result<DecodedInto, DecodeIntoError> {
    let header = read_header(bytes, &opts.limits)?;
    let m = header.source_dofs as usize;
    let needed = (header.frame_count as usize).saturating_mul(m);
    if out.len() != needed {
        return Err(DecodeIntoError::OutputSize { needed, got: out.len() });
    }
    let mut dec = StreamDecoder::new(opts);
    let mut lost = Vec::new();
    // Frames go straight into `out` (no event, no pose copy per frame).
    let result = dec
        .feed_with(
            bytes,
            &mut |ev| {
                if let Event::Lost { first_frame, count } = ev {
                    note_lost(&mut lost, first_frame, first_frame + count);
                }
            },
            Some(&mut *out),
        )
        .and_then(|()| dec.finish());
    match result {
        Ok(()) => Ok(DecodedInto { header, lost, stopped_by: None }),
        // `read_header` accepted HEAD, so the decoder failed after it, with frame 0
        // (the initial pose) at least in `out`.
        Err(e) if opts.recovery == Recovery::Salvage => {
            // As `decode`: keep what was reconstructed, the rest of the n frames repeat
            // the last of them and are lost.
            let done = dec.reconstructed_at_failure.max(1).min(header.frame_count);
            let last = (done as usize - 1) * m;
            for i in done as usize..header.frame_count as usize {
                out.copy_within(last..last + m, i * m);
            }
            note_lost(&mut lost, done, header.frame_count);
            Ok(DecodedInto { header, lost, stopped_by: Some(e) })
        }
        Err(e) => Err(e.into()),
    }
}

/// One chunk of a file, as listed by [`list_chunks`].
#[derive(Clone, Debug)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct ChunkInfo {
    /// The four type letters (lossily decoded; the framing check has made them ASCII).
    pub chunk_type: String,
    /// Absolute offset of the chunk (its `length` field).
    pub offset: u64,
    /// Payload length.
    pub length: u32,
    /// Whether the stored CRC matches.
    pub crc_ok: bool,
}

/// Walk the chunk framing only (no payload checks), for inspection tools. Stops at the
/// first framing problem, returning what was listed and the error.
pub fn list_chunks(bytes: &[u8], limits: &Limits) -> (Vec<ChunkInfo>, Option<SibError>) {
    let mut out = Vec::new();
    // As the decoders (spec 3.1): a wrong byte is BAD_SIGNATURE, a proper prefix of
    // the signature TRUNCATED at the file length.
    let head = &bytes[..bytes.len().min(8)];
    if head != &SIGNATURE[..head.len()] {
        return (out, Some(SibError::new(ErrorCode::BadSignature, 0, "not a SIB file")));
    }
    if bytes.len() < 8 {
        return (out, Some(SibError::new(ErrorCode::Truncated, bytes.len() as u64, "the input ends inside the signature")));
    }
    let mut at = 8usize;
    while at < bytes.len() {
        match split_chunk(&bytes[at..], at as u64, limits) {
            Ok(Some(c)) => {
                out.push(ChunkInfo {
                    chunk_type: String::from_utf8_lossy(&c.chunk_type).into_owned(),
                    offset: at as u64,
                    length: c.payload.len() as u32,
                    crc_ok: c.crc_ok,
                });
                at += c.total;
            }
            Ok(None) => return (out, Some(SibError::new(ErrorCode::Truncated, bytes.len() as u64, "input ends inside a chunk"))),
            Err(e) => return (out, Some(e)),
        }
    }
    (out, None)
}
