//! A candidate container for very small files, measured here and not in the spec:
//! *compact SIB*, the same header fields and segment payloads as SIB 1.x without the
//! per-chunk framing (issue 14, part 4; `docs/proposals/compact-container.md`).
//!
//! Every SIB 1.x file costs at least 68 bytes: the 8-byte signature, 12 bytes of
//! framing for each of `HEAD`, `SEGM` and `DONE`, and 24 fixed `HEAD` bytes. Seven
//! MPEG-4 BAP gestures of the corpus are baseline streams of 27-66 bytes, so no flag
//! inside SIB 1.x can make them smaller. A compact file keeps what decoding needs:
//!
//! - a 4-byte magic, then one `form` byte and the `HEAD` numbers as LEB128 varints
//!   (`index_bits` and `fdf` only when they are not 8 and 0, `rate_den` only when it is
//!   not 1);
//! - the coded DOFs as a `dof_mask` or as a list of gaps, the column order only when
//!   it is not increasing, the initial pose whole, masked, or as a list of gaps;
//! - per segment a varint length (not for the last, which runs to the CRC), a `mode_flags` byte and the SIB 1.x payload after
//!   `first_frame`, `row_count` and (modes 2, 3) `table_len`, which the header implies;
//! - predictive segments in mode 2 (the rANS stream, unchanged) or in the candidate
//!   mode 3 of [`crate::prefix_mode`] (static prefix codes: a 1-column segment of a
//!   few rows takes 1-6 bytes where the four rANS states alone take 16);
//! - one CRC-32 of everything before it.
//!
//! A compact file is read by *expanding* it to the SIB 1.x file it stands for
//! ([`expand`]) and decoding that with the reference decoder, so every rule of the
//! spec and its hardening apply to the expansion; a mode-3 segment expands to the
//! mode-2 segment with the same residuals (the frames are the same, bit for bit).
//! [`to_compact`] writes one from a SIB 1.x file. Both are research code: bounded
//! and panic-free on any input (`tests/compact.rs`), but errors carry offsets into
//! the compact bytes only for the compact layer; a rule of the expansion reports the
//! expansion's offset.

use crate::prefix_mode::{self, PrefixCode, MAX_CODE_BITS, STREAM_SLACK, ZERO_RUN, ZERO_RUNS};
use sibap::format::{bit, CodingMode, FrameRate, Profile, DONE, SEGM};
use sibap::model::SegmentBody;
use sibap::predictive::{encode_residuals, residual_of, ColumnCoding, Predictor, COLUMN_PARAMS};
use sibap::{FileHeader, Limits, SibError, SibFile};

/// The first four bytes: SIB's first byte and `SIc` ("SIB compact"); a SIB 1.x
/// reader rejects them with `BAD_SIGNATURE` (byte 3 is not `B`).
pub const MAGIC: [u8; 4] = [0x8A, b'S', b'I', b'c'];
/// Bytes of the trailing CRC-32.
pub const CRC_BYTES: usize = 4;

/// `form` bit 0: the MPEG-4 BAP profile (else generic).
const FORM_BAP: u8 = 0x01;
/// `form` bit 1: the coded DOFs are a varint count and gaps, not a `dof_mask`.
const FORM_DOF_LIST: u8 = 0x02;
/// `form` bit 2: `column_order` is written (it is not increasing).
const FORM_ORDER_LISTED: u8 = 0x04;
/// `form` bits 3-4: how the initial pose is stored (`POSE_*`).
const FORM_POSE_SHIFT: u8 = 3;
/// `form` bit 5: `index_bits` and `fdf` are written (else 8 and 0: they matter only
/// to SIB 1.0's modes and to float columns, which the predictive encoder never uses).
const FORM_INDEXED: u8 = 0x20;
/// `form` bit 6: `rate_den` is written (else 1).
const FORM_RATE_DEN: u8 = 0x40;
const FORM_KNOWN: u8 = 0x7F;
/// `index_bits` and `fdf` when [`FORM_INDEXED`] is clear.
const IMPLIED_INDEX_BITS: u8 = 8;
/// Every `M` value, as SIB's `initial_pose`.
const POSE_ALL: u8 = 0;
/// A `pose_mask` of `ceil(M/8)` bytes and the stored values, as SIB 1.2.
const POSE_MASK: u8 = 1;
/// A varint count `p`, `p` gaps, the stored values.
const POSE_LIST: u8 = 2;

/// `mode_flags` bits 0-3: the mode; bit 4: an anchor.
const MODE_BITS: u8 = 0x0F;
const ANCHOR_BIT: u8 = 0x10;
/// The candidate prefix-code mode.
pub const MODE_PREFIX: u8 = 3;

/// How [`to_compact`] codes the residuals of a predictive segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StreamChoice {
    /// Mode 2's rANS stream, as in the SIB file.
    Rans,
    /// Mode 3's prefix-coded stream.
    Prefix,
    /// Whichever is smaller, segment by segment (ties: rANS).
    Smaller,
}

/// Why a compact file cannot be written or read.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CompactError {
    #[error("not a compact SIB file (the first 4 bytes are not 8A 53 49 63)")]
    BadMagic,
    #[error("the input ends at byte {0}, inside a field")]
    Truncated(usize),
    #[error("byte {at}: {what}")]
    BadField { at: usize, what: &'static str },
    #[error("byte {0}: the prefix-coded stream is not valid")]
    BadStream(usize),
    #[error("byte {0}: the CRC-32 does not match")]
    BadCrc(usize),
    #[error("byte {0}: data after the last segment")]
    TrailingData(usize),
    #[error("the SIB 1.x file: {0}")]
    Sib(SibError),
}

impl From<SibError> for CompactError {
    fn from(e: SibError) -> Self {
        CompactError::Sib(e)
    }
}

/// What [`to_compact`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct Compacted {
    pub bytes: Vec<u8>,
    /// Ancillary chunks of the SIB file (`skel` included) left out: they change no frame.
    pub dropped_ancillary: usize,
    /// Predictive segments written in mode 3.
    pub prefix_segments: usize,
}

fn put_uv(out: &mut Vec<u8>, v: u64) {
    leb128::write::unsigned(out, v).expect("writing to a Vec does not fail");
}

fn uv_len(v: u64) -> usize {
    (64 - (v | 1).leading_zeros() as usize).div_ceil(7)
}

/// Bytes of a gap list of increasing indices (`k0`, then `k_i - k_{i-1} - 1`).
fn gaps_len(ks: &[usize]) -> usize {
    ks.iter().enumerate().map(|(i, &k)| uv_len((if i == 0 { k } else { k - ks[i - 1] - 1 }) as u64)).sum()
}

fn put_gaps(out: &mut Vec<u8>, ks: &[usize]) {
    for (i, &k) in ks.iter().enumerate() {
        put_uv(out, (if i == 0 { k } else { k - ks[i - 1] - 1 }) as u64);
    }
}

/// The SIB file's chunk payloads of type `SEGM`, in order (the file is valid).
fn segment_payloads(bytes: &[u8]) -> Vec<&[u8]> {
    let mut at = sibap::format::SIGNATURE.len();
    let mut out = Vec::new();
    while at + 8 <= bytes.len() {
        let len = u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes")) as usize;
        if bytes[at + 4..at + 8] == SEGM {
            out.push(&bytes[at + 8..at + 8 + len]);
        }
        at += 12 + len;
    }
    out
}

/// A compact file for the SIB 1.x file `sib` (read with the default limits).
pub fn to_compact(sib: &[u8], choice: StreamChoice) -> Result<Compacted, CompactError> {
    let file = SibFile::read(sib, &Limits::default())?;
    let h = &file.header;
    let (big_m, m) = (h.source_dofs as usize, h.coded_dofs());
    let mut out = MAGIC.to_vec();

    let mut coded: Vec<usize> = h.column_order.iter().map(|&k| k as usize).collect();
    coded.sort_unstable();
    let dof_list = uv_len(m as u64) + gaps_len(&coded) < big_m.div_ceil(8);
    let order_listed = !h.column_order_is_sorted();
    // The pose forms' sizes; the smallest wins (ties: the earlier form).
    let stored: Vec<usize> = (0..big_m).filter(|&k| h.initial_pose[k].to_bits() != 0).collect();
    let sizes = [4 * big_m, big_m.div_ceil(8) + 4 * stored.len(), uv_len(stored.len() as u64) + gaps_len(&stored) + 4 * stored.len()];
    let pose = (0..3).min_by_key(|&i| (sizes[i], i)).expect("three forms") as u8;

    let indexed = (h.index_bits, h.fdf) != (IMPLIED_INDEX_BITS, 0);
    let flag = |on: bool, bit: u8| if on { bit } else { 0 };
    let form = (h.profile == Profile::Mpeg4Bap) as u8
        | flag(dof_list, FORM_DOF_LIST)
        | flag(order_listed, FORM_ORDER_LISTED)
        | pose << FORM_POSE_SHIFT
        | flag(indexed, FORM_INDEXED)
        | flag(h.frame_rate.den != 1, FORM_RATE_DEN);
    out.push(form);
    if indexed {
        put_uv(&mut out, h.index_bits as u64);
    }
    put_uv(&mut out, h.frame_rate.num as u64);
    if h.frame_rate.den != 1 {
        put_uv(&mut out, h.frame_rate.den as u64);
    }
    put_uv(&mut out, h.frame_count as u64);
    put_uv(&mut out, big_m as u64);
    if dof_list {
        put_uv(&mut out, m as u64);
    }
    if indexed {
        put_uv(&mut out, h.fdf as u64);
    }
    put_uv(&mut out, h.segment_frames as u64);
    if dof_list {
        put_gaps(&mut out, &coded);
    } else {
        out.extend_from_slice(&h.dof_mask());
    }
    if order_listed {
        for &k in &h.column_order {
            put_uv(&mut out, k as u64);
        }
    }
    let values: Vec<usize> = if pose == POSE_ALL { (0..big_m).collect() } else { stored.clone() };
    match pose {
        POSE_MASK => out.extend_from_slice(&h.pose_mask()),
        POSE_LIST => {
            put_uv(&mut out, stored.len() as u64);
            put_gaps(&mut out, &stored);
        }
        _ => {}
    }
    for &k in &values {
        out.extend_from_slice(&h.initial_pose[k].to_le_bytes());
    }

    let mut prefix_segments = 0;
    let last = file.segments.len().saturating_sub(1);
    for (s, (seg, payload)) in file.segments.iter().zip(segment_payloads(sib)).enumerate() {
        let mode = payload[6];
        let anchor = payload[7] & 1;
        let mut body = Vec::with_capacity(payload.len());
        match (&seg.body, choice) {
            (SegmentBody::Predictive { columns, residuals, .. }, StreamChoice::Prefix | StreamChoice::Smaller) => {
                let mut prefix = prefix_mode::encode_stream(columns, seg.rows as usize, residuals);
                prefix.truncate(prefix.len() - STREAM_SLACK);
                let head = 12 + 4 * m * anchor as usize + COLUMN_PARAMS * columns.len() + 4 * seg.rows as usize * h.fdf as usize;
                let rans = payload.len() - head;
                if choice == StreamChoice::Prefix || prefix.len() < rans {
                    body.push(MODE_PREFIX | anchor << 4);
                    body.extend_from_slice(&payload[12..head]);
                    body.extend_from_slice(&prefix);
                    prefix_segments += 1;
                } else {
                    body.push(mode | anchor << 4);
                    body.extend_from_slice(&payload[12..]);
                }
            }
            _ => {
                body.push(mode | anchor << 4);
                if mode != CodingMode::Predictive as u8 {
                    put_uv(&mut body, u32::from_le_bytes(payload[8..12].try_into().expect("4 bytes")) as u64);
                }
                body.extend_from_slice(&payload[12..]);
            }
        }
        // The last segment runs to the CRC: its length is implied.
        if s != last {
            put_uv(&mut out, body.len() as u64);
        }
        out.extend_from_slice(&body);
    }
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    let dropped_ancillary = file.ancillary.len() + file.skeleton.is_some() as usize;
    Ok(Compacted { bytes: out, dropped_ancillary, prefix_segments })
}

/// A reader over the compact bytes that reports offsets.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], CompactError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len()).ok_or(CompactError::Truncated(self.bytes.len()))?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, CompactError> {
        Ok(self.take(1)?[0])
    }
    /// A minimal LEB128 varint of at most `max`.
    fn uv(&mut self, max: u64, what: &'static str) -> Result<u64, CompactError> {
        let start = self.at;
        let mut rest = &self.bytes[self.at..];
        let before = rest.len();
        let v = match leb128::read::unsigned(&mut rest) {
            Ok(v) => v,
            Err(leb128::read::Error::IoError(_)) => return Err(CompactError::Truncated(self.bytes.len())),
            Err(leb128::read::Error::Overflow) => return Err(CompactError::BadField { at: start, what }),
        };
        self.at += before - rest.len();
        if self.at - start != uv_len(v) {
            return Err(CompactError::BadField { at: start, what: "a varint longer than its shortest form" });
        }
        if v > max {
            return Err(CompactError::BadField { at: start, what });
        }
        Ok(v)
    }
    fn f32(&mut self, what: &'static str) -> Result<f32, CompactError> {
        let at = self.at;
        let v = f32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes"));
        if !v.is_finite() {
            return Err(CompactError::BadField { at, what });
        }
        Ok(v)
    }
    /// `count` increasing indices below `bound`, as gaps.
    fn gaps(&mut self, count: usize, bound: usize, what: &'static str) -> Result<Vec<usize>, CompactError> {
        let mut out = Vec::with_capacity(count.min(self.bytes.len()));
        let mut next = 0usize;
        for _ in 0..count {
            let at = self.at;
            let k = next + self.uv(u16::MAX as u64, what)? as usize;
            if k >= bound {
                return Err(CompactError::BadField { at, what });
            }
            out.push(k);
            next = k + 1;
        }
        Ok(out)
    }
    /// The set bits of a `bits`-bit mask, whose padding must be 0.
    fn mask(&mut self, bits: usize, what: &'static str) -> Result<Vec<usize>, CompactError> {
        let at = self.at;
        let mask = self.take(bits.div_ceil(8))?;
        if bits % 8 != 0 && mask[bits / 8] >> (bits % 8) != 0 {
            return Err(CompactError::BadField { at, what });
        }
        Ok((0..bits).filter(|&k| bit(mask, k)).collect())
    }
}

/// Bits of a mode-3 stream, most significant first.
struct Bits<'a> {
    bytes: &'a [u8],
    /// Offset of `bytes[0]` in the compact file.
    base: usize,
    bit: usize,
}

impl Bits<'_> {
    fn next(&mut self) -> Result<u32, CompactError> {
        let byte = *self.bytes.get(self.bit / 8).ok_or(CompactError::BadStream(self.base + self.bytes.len()))?;
        let b = byte >> (7 - self.bit % 8) & 1;
        self.bit += 1;
        Ok(b as u32)
    }
    fn read(&mut self, n: u32) -> Result<u32, CompactError> {
        (0..n).try_fold(0u32, |v, _| Ok(v << 1 | self.next()?))
    }
    fn symbol(&mut self, code: &PrefixCode) -> Result<usize, CompactError> {
        let mut v = 0u32;
        for len in 1..=MAX_CODE_BITS as usize {
            v = v << 1 | self.next()?;
            if let Some(s) = code.symbol_of_code(v, len) {
                return Ok(s);
            }
        }
        // Not reached: the codes are complete (`codes_are_complete`), so every 15-bit
        // pattern starts a code.
        Err(CompactError::BadStream(self.base + self.bit / 8))
    }
}

/// The residuals (`rows × columns.len()`, row by row) of a mode-3 stream that starts
/// at offset `base` of the compact file (proposal rules P-2 to P-4).
fn prefix_residuals(columns: &[ColumnCoding], rows: usize, stream: &[u8], base: usize) -> Result<Vec<i32>, CompactError> {
    let c = columns.len();
    // A code takes at least one bit and stands for at most 16 residuals, so a stream
    // of S bytes holds at most 128·S of them: nothing is allocated past that.
    let coded = columns.iter().filter(|col| col.model != 0).count();
    if (rows as u64) * coded as u64 > 128 * stream.len() as u64 {
        return Err(CompactError::BadStream(base + stream.len()));
    }
    let mut out = vec![0i32; rows * c];
    let mut bits = Bits { bytes: stream, base, bit: 0 };
    for (j, col) in columns.iter().enumerate().filter(|(_, col)| col.model != 0) {
        let code = prefix_mode::code(col.model);
        let mut t = 0;
        while t < rows {
            let first_bit = bits.bit;
            let s = bits.symbol(code)?;
            if s >= ZERO_RUN {
                let run = ZERO_RUNS[s - ZERO_RUN];
                if t + run > rows {
                    return Err(CompactError::BadStream(base + first_bit / 8));
                }
                t += run;
                continue;
            }
            let raw = if s >= 31 { bits.read(4 + (s as u32 - 31) / 2)? } else { 0 };
            out[t * c + j] = residual_of(s, raw);
            t += 1;
        }
    }
    let used = bits.bit.div_ceil(8);
    if bits.bit % 8 != 0 && stream[bits.bit / 8] & (0xFF >> (bits.bit % 8)) != 0 {
        return Err(CompactError::BadStream(base + bits.bit / 8));
    }
    if used < stream.len() {
        return Err(CompactError::BadStream(base + used));
    }
    Ok(out)
}

fn chunk(out: &mut Vec<u8>, kind: [u8; 4], payload: &[u8]) {
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(&kind);
    out.extend_from_slice(payload);
    let mut crc = crc32fast::Hasher::new();
    crc.update(&kind);
    crc.update(payload);
    out.extend_from_slice(&crc.finalize().to_le_bytes());
}

/// The SIB 1.x file a compact file stands for. `limits` bound what the compact
/// header may declare (source DOFs, frames), as a SIB reader's would.
pub fn expand(bytes: &[u8], limits: &Limits) -> Result<Vec<u8>, CompactError> {
    if bytes.len() < MAGIC.len() || bytes[..4] != MAGIC {
        return Err(if MAGIC.starts_with(bytes) { CompactError::Truncated(bytes.len()) } else { CompactError::BadMagic });
    }
    if bytes.len() < MAGIC.len() + 1 + CRC_BYTES {
        return Err(CompactError::Truncated(bytes.len()));
    }
    let body_end = bytes.len() - CRC_BYTES;
    if crc32fast::hash(&bytes[..body_end]) != u32::from_le_bytes(bytes[body_end..].try_into().expect("4 bytes")) {
        return Err(CompactError::BadCrc(body_end));
    }
    let mut r = Reader { bytes: &bytes[..body_end], at: MAGIC.len() };
    let form = r.u8()?;
    let pose = (form >> FORM_POSE_SHIFT) & 3;
    if form & !FORM_KNOWN != 0 || pose > POSE_LIST {
        return Err(CompactError::BadField { at: 4, what: "unknown form bits" });
    }
    let index_bits = if form & FORM_INDEXED != 0 { r.uv(16, "index_bits above 16")? as u8 } else { IMPLIED_INDEX_BITS };
    let rate_num = r.uv(u32::MAX as u64, "rate_num above 2^32 - 1")? as u32;
    let rate_den = if form & FORM_RATE_DEN != 0 { r.uv(u32::MAX as u64, "rate_den above 2^32 - 1")? as u32 } else { 1 };
    let at_n = r.at;
    let frame_count = r.uv(limits.max_frames as u64, "frame_count above the limit")? as u32;
    let big_m = r.uv(limits.max_source_dofs.min(u16::MAX as u32) as u64, "source_dofs above the limit")? as usize;
    let m_listed = if form & FORM_DOF_LIST != 0 { Some(r.uv(big_m as u64, "coded_dofs above source_dofs")? as usize) } else { None };
    let fdf = if form & FORM_INDEXED != 0 { r.uv(u16::MAX as u64, "fdf above 65535")? as u16 } else { 0 };
    let segment_frames = r.uv(u16::MAX as u64, "segment_frames above 65535")? as u16;
    if 4 * frame_count as u64 * big_m as u64 > limits.max_decoded_bytes {
        return Err(CompactError::BadField { at: at_n, what: "4·n·M above the decoded-bytes limit" });
    }
    let coded = match m_listed {
        Some(m) => r.gaps(m, big_m, "a coded DOF out of range")?,
        None => r.mask(big_m, "dof_mask padding bits set")?,
    };
    let m = coded.len();
    let column_order: Vec<u16> = if form & FORM_ORDER_LISTED != 0 {
        let mut order = Vec::with_capacity(m);
        let mut seen = vec![false; big_m];
        for _ in 0..m {
            let at = r.at;
            let k = r.uv(u16::MAX as u64, "column_order entry")? as usize;
            if k >= big_m || !coded.contains(&k) || std::mem::replace(&mut seen[k], true) {
                return Err(CompactError::BadField { at, what: "column_order entry uncoded or repeated" });
            }
            order.push(k as u16);
        }
        order
    } else {
        coded.iter().map(|&k| k as u16).collect()
    };
    let stored: Vec<usize> = match pose {
        POSE_ALL => (0..big_m).collect(),
        POSE_MASK => r.mask(big_m, "pose_mask padding bits set")?,
        _ => {
            let p = r.uv(big_m as u64, "more stored values than source DOFs")? as usize;
            r.gaps(p, big_m, "a stored initial value's DOF out of range")?
        }
    };
    let mut initial_pose = vec![0f32; big_m];
    for &k in &stored {
        initial_pose[k] = r.f32("initial value NaN or infinite")?;
    }
    let header = FileHeader {
        version_minor: sibap::format::VERSION_MINOR_SORTED_COLUMNS,
        profile: if form & FORM_BAP != 0 { Profile::Mpeg4Bap } else { Profile::Generic },
        columns_sorted: form & FORM_ORDER_LISTED == 0,
        pose_masked: pose != POSE_ALL,
        index_bits,
        frame_rate: FrameRate::new(rate_num, rate_den),
        frame_count,
        source_dofs: big_m as u16,
        fdf,
        segment_frames,
        column_order,
        initial_pose,
    };
    // The HEAD checks of the spec (ranges, limits) run on the expansion; the header's
    // own fields were bounded above so that nothing here allocates past them.
    let head = SibFile { header: header.clone(), skeleton: None, segments: Vec::new(), ancillary: Vec::new() }.to_bytes_unchecked();
    let mut out = head[..head.len() - 12].to_vec();
    let (n, nd) = (frame_count as u64, segment_frames.max(1) as u64);
    let segments = if segment_frames == 0 { 0 } else { n.saturating_sub(1).div_ceil(nd) };
    let f = fdf as usize;
    let c = m.saturating_sub(f);
    for s in 0..segments {
        let at = r.at;
        let len = if s + 1 == segments { r.bytes.len() - r.at } else { r.uv(u32::MAX as u64, "segment length above 2^32 - 1")? as usize };
        if len > limits.max_chunk_bytes as usize {
            return Err(CompactError::BadField { at, what: "segment longer than the chunk limit" });
        }
        let base = r.at;
        let mut seg = Reader { bytes: &r.bytes[..base + len.min(r.bytes.len() - base)], at: base };
        r.take(len)?;
        let mode_flags = seg.u8()?;
        let (mode, anchor) = (mode_flags & MODE_BITS, mode_flags & ANCHOR_BIT != 0);
        if mode_flags & !(MODE_BITS | ANCHOR_BIT) != 0 || mode > MODE_PREFIX {
            return Err(CompactError::BadField { at: base, what: "unknown mode or flag" });
        }
        let first = 1 + s * nd;
        let rows = nd.min(n - first) as usize;
        let mut payload = Vec::with_capacity(12 + len);
        payload.extend_from_slice(&(first as u32).to_le_bytes());
        payload.extend_from_slice(&(rows as u16).to_le_bytes());
        payload.push(mode.min(CodingMode::Predictive as u8));
        payload.push(anchor as u8);
        if mode < CodingMode::Predictive as u8 {
            let table_len = seg.uv(u32::MAX as u64, "table_len above 2^32 - 1")? as u32;
            payload.extend_from_slice(&table_len.to_le_bytes());
        } else {
            payload.extend_from_slice(&0u32.to_le_bytes());
        }
        if mode == MODE_PREFIX {
            let fixed = 4 * m * anchor as usize + COLUMN_PARAMS * c + 4 * rows * f;
            let params = seg.take(fixed)?;
            let cols_at = 4 * m * anchor as usize;
            let mut columns = Vec::with_capacity(c);
            for (i, p) in params[cols_at..cols_at + COLUMN_PARAMS * c].chunks_exact(COLUMN_PARAMS).enumerate() {
                let at = base + 1 + cols_at + COLUMN_PARAMS * i;
                let predictor = Predictor::from_code(p[1]).ok_or(CompactError::BadField { at: at + 1, what: "predictor above 2" })?;
                if p[2] as usize >= sibap::predictive::MODEL_COUNT {
                    return Err(CompactError::BadField { at: at + 2, what: "model above 240" });
                }
                columns.push(ColumnCoding { step_code: p[0], predictor, model: p[2] });
            }
            let stream = seg.take(seg.bytes.len() - seg.at)?;
            let residuals = prefix_residuals(&columns, rows, stream, seg.at - stream.len())?;
            let rans = encode_residuals(&columns, rows, &residuals).map_err(|_| CompactError::BadStream(seg.at - stream.len()))?;
            payload.extend_from_slice(params);
            payload.extend_from_slice(&rans);
        } else {
            payload.extend_from_slice(seg.take(seg.bytes.len() - seg.at)?);
        }
        chunk(&mut out, SEGM, &payload);
    }
    if r.at != r.bytes.len() {
        return Err(CompactError::TrailingData(r.at));
    }
    chunk(&mut out, DONE, &[]);
    Ok(out)
}

/// The frames of a compact file: its expansion, decoded by the reference decoder.
pub fn decode(bytes: &[u8]) -> Result<Vec<f32>, CompactError> {
    let sib = expand(bytes, &Limits::default())?;
    Ok(sibap::decode(&sib, sibap::DecoderOptions::default())?.frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn varint_lengths_match_the_writer() {
        for v in [0u64, 1, 127, 128, 16383, 16384, u32::MAX as u64] {
            let mut out = Vec::new();
            put_uv(&mut out, v);
            assert_eq!(out.len(), uv_len(v), "{v}");
        }
    }

    #[test]
    fn codes_are_complete() {
        for model in 1..=240u8 {
            let kraft: u32 = prefix_mode::code(model).lengths.iter().map(|&l| 1u32 << (15 - l)).sum();
            assert_eq!(kraft, 1 << 15, "model {model}");
        }
    }

    #[test]
    fn the_bit_reader_decodes_every_code_of_every_model() {
        for model in 1..=240u8 {
            let code = prefix_mode::code(model);
            for s in 0..prefix_mode::SYMBOLS {
                let len = code.lengths[s] as u32;
                // The code, left-aligned in a byte string, read back.
                let v = code.codes[s] << (32 - len);
                let bytes = v.to_be_bytes();
                let mut bits = Bits { bytes: &bytes, base: 0, bit: 0 };
                assert_eq!(bits.symbol(code).unwrap(), s, "model {model} symbol {s}");
                assert_eq!(bits.bit, len as usize);
            }
        }
    }
}
