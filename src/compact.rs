//! Compact SIB (spec section 14, SIB 1.5): a second container for files of a few
//! dozen bytes, such as short MPEG-4 BAP gestures.
//!
//! Every SIB 1.x file costs at least 68 bytes before it codes a value (signature,
//! three chunk frames, the fixed `HEAD` fields). A compact file keeps SIB's fields and
//! segment payloads and drops what they imply: the numbers of `HEAD` become LEB128
//! varints, `first_frame`, `row_count` and the chunk frames go, and one CRC-32 at the
//! end replaces the per-chunk ones.
//!
//! A compact file is decoded by **expanding** it to the SIB 1.x file it stands for
//! (spec 14.5) and decoding that, chunk by chunk, with the reference decoder. So every
//! rule of spec sections 3-8, every limit and all of the decoder's hardening apply to
//! it unchanged; an error of the expansion is reported at the compact byte it came
//! from (spec 14.6). The expansion is never held whole: one chunk at a time is built
//! and fed to a [`StreamDecoder`], so memory is the decoder's bound plus one chunk.
//!
//! ```
//! # fn main() -> Result<(), sibap::SibError> {
//! # let sib = sibap::doc_example_file();
//! let file = sibap::SibFile::read(&sib, &Default::default())?;
//! let compact = sibap::compact::write(&file, sibap::compact::Streams::Smallest)?;
//! assert!(compact.bytes.len() < sib.len());
//! let frames = sibap::compact::decode(&compact.bytes, Default::default())?.frames;
//! assert_eq!(frames, sibap::decode(&sib, Default::default())?.frames);
//! # Ok(()) }
//! ```

#[allow(unused_imports)]
use crate::prelude::*;

use crate::decoder::{collect_decoded, Decoded, DecoderOptions, Event, StreamDecoder};
use crate::error::{ErrorCode, SibError};
use crate::format::{bit, FileHeader, COLUMNS_SORTED, DONE, HEAD, POSE_MASKED, SEGM, SIGNATURE, VERSION_MAJOR, VERSION_MINOR_PREFIX};
use crate::limits::Limits;

/// The first four bytes of a compact file: SIB's first three and `c`. A SIB 1.x
/// reader rejects them with `BAD_SIGNATURE` (byte 3 is not `B`).
pub const MAGIC: [u8; 4] = [0x8A, b'S', b'I', b'c'];
/// Bytes of the trailing CRC-32.
pub const CRC_BYTES: usize = 4;
/// The shortest compact file: magic, `form`, CRC (spec 14.3).
pub const MIN_FILE_BYTES: usize = MAGIC.len() + 1 + CRC_BYTES;

/// `form` bit 0: `profile` 1 (MPEG-4 BAP), else 0.
pub const FORM_BAP: u8 = 0x01;
/// `form` bit 1: the coded DOFs are a count and a gap list, not a `dof_mask`.
pub const FORM_DOF_LIST: u8 = 0x02;
/// `form` bit 2: `column_order` is written (else the coded DOFs in increasing order).
pub const FORM_ORDER_LISTED: u8 = 0x04;
/// `form` bits 3-4: the pose form, one of `POSE_ALL`, `POSE_MASK`, `POSE_LIST`.
pub const FORM_POSE_SHIFT: u8 = 3;
/// `form` bit 5: `index_bits` and `fdf` are written (else 8 and 0).
pub const FORM_INDEXED: u8 = 0x20;
/// `form` bit 6: `rate_den` is written (else 1).
pub const FORM_RATE_DEN: u8 = 0x40;
/// `form` bit 7: reserved, MUST be 0.
pub const FORM_RESERVED: u8 = 0x80;
/// Pose form 0: all `M` values.
pub const POSE_ALL: u8 = 0;
/// Pose form 1: a `pose_mask` and one value per set bit.
pub const POSE_MASK: u8 = 1;
/// Pose form 2: a count `p`, a gap list of `p` DOFs, `p` values.
pub const POSE_LIST: u8 = 2;
/// `index_bits` when [`FORM_INDEXED`] is clear.
pub const IMPLIED_INDEX_BITS: u8 = 8;

/// The longest varint: 5 bytes hold `2^32 - 1`.
const VARINT_MAX_BYTES: usize = 5;

/// Does `bytes` begin with the compact magic? (A reader of both containers chooses
/// by this, spec 14.1; anything else is read as SIB 1.x.)
pub fn is_compact(bytes: &[u8]) -> bool {
    bytes.starts_with(&MAGIC)
}

/// Bytes of `v` as a varint.
pub fn varint_len(v: u64) -> usize {
    (64 - (v | 1).leading_zeros() as usize).div_ceil(7)
}

/// Append `v` as a LEB128 varint (7 bits a byte, low group first).
pub fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push(v as u8 | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

// ---------------------------------------------------------------------------------
// Reading compact fields
// ---------------------------------------------------------------------------------

/// Why a varint could not be read.
enum VarintFault {
    /// The bytes ended inside it.
    Short,
    /// Longer than its shortest form, over 5 bytes, or over `2^32 - 1` or the field's bound.
    Bad,
}

/// A cursor over the compact bytes before the CRC, reporting the spec's offsets.
struct Fields<'a> {
    bytes: &'a [u8],
    at: usize,
    /// Offset of the CRC: no field reaches it.
    end: usize,
}

impl<'a> Fields<'a> {
    fn truncated(&self) -> SibError {
        SibError::new(ErrorCode::Truncated, self.end as u64, "the compact file ends inside a field, before its CRC")
    }

    fn take(&mut self, n: usize) -> Result<(usize, &'a [u8]), SibError> {
        let at = self.at;
        match at.checked_add(n).filter(|&e| e <= self.end) {
            Some(e) => {
                self.at = e;
                Ok((at, &self.bytes[at..e]))
            }
            None => Err(self.truncated()),
        }
    }

    /// A varint ending before `limit`, at most `max`.
    fn varint_before(&mut self, limit: usize, max: u64) -> Result<u64, VarintFault> {
        let mut v = 0u64;
        for i in 0..VARINT_MAX_BYTES {
            let b = *self.bytes[..limit].get(self.at + i).ok_or(VarintFault::Short)?;
            v |= ((b & 0x7F) as u64) << (7 * i);
            if b & 0x80 == 0 {
                // Shortest form: a last byte of 0 after others adds nothing.
                if (i > 0 && b == 0) || v > max.min(u32::MAX as u64) {
                    return Err(VarintFault::Bad);
                }
                self.at += i + 1;
                return Ok(v);
            }
        }
        Err(VarintFault::Bad)
    }

    /// A header varint: `TRUNCATED` at the CRC if it runs into it, `BAD_FIELD` at its
    /// first byte if it breaks a varint rule or exceeds `max`.
    fn varint(&mut self, max: u64, what: &str) -> Result<(usize, u64), SibError> {
        let at = self.at;
        match self.varint_before(self.end, max) {
            Ok(v) => Ok((at, v)),
            Err(VarintFault::Short) => Err(self.truncated()),
            Err(VarintFault::Bad) => Err(bad_field(at, what, max)),
        }
    }

    /// `count` increasing indices below `bound`, as gaps (spec 14.2).
    fn gap_list(&mut self, count: usize, bound: u64, what: &str) -> Result<Vec<(usize, u16)>, SibError> {
        // `count <= bound <= 65535` was checked by the caller.
        let mut out = Vec::with_capacity(count);
        let mut next = 0u64;
        for _ in 0..count {
            let (at, gap) = self.varint(u32::MAX as u64, what)?;
            let k = next + gap;
            if k >= bound {
                return Err(SibError::new(ErrorCode::BadField, at as u64, format!("{what}: index {k} is not below {bound}")));
            }
            out.push((at, k as u16));
            next = k + 1;
        }
        Ok(out)
    }
}

fn bad_field(at: usize, what: &str, max: u64) -> SibError {
    SibError::new(ErrorCode::BadField, at as u64, format!("{what}: a varint longer than its shortest form, or above {}", max.min(u32::MAX as u64)))
}

/// Bits set among the first `bits` bits of `mask`.
fn popcount(mask: &[u8], bits: usize) -> usize {
    (0..bits).filter(|&k| bit(mask, k)).count()
}

/// A mask of `bits` bits with `ks` set.
fn mask_of(ks: impl Iterator<Item = u16>, bits: usize) -> Vec<u8> {
    let mut mask = vec![0u8; bits.div_ceil(8)];
    for k in ks {
        mask[k as usize >> 3] |= 1 << (k & 7);
    }
    mask
}

// ---------------------------------------------------------------------------------
// Building the expansion, one chunk at a time, with its offset map
// ---------------------------------------------------------------------------------

/// A run of expansion bytes and the compact bytes they came from (spec 14.6).
#[derive(Clone, Copy, Debug)]
struct Piece {
    /// Expansion offset of the run's first byte.
    start: u64,
    len: u64,
    /// The compact offset: of the copied bytes, or of the field they were made from.
    from: u64,
    /// Copied byte for byte (an offset inside maps inside), or made from a field
    /// (every offset maps to the field).
    copied: bool,
}

/// One chunk of the expansion and where each of its bytes came from.
struct Chunk {
    bytes: Vec<u8>,
    pieces: Vec<Piece>,
    /// Expansion offset of `bytes[0]`.
    base: u64,
}

impl Chunk {
    fn new(base: u64) -> Self {
        Chunk { bytes: Vec::new(), pieces: Vec::new(), base }
    }
    fn push(&mut self, bytes: &[u8], from: usize, copied: bool) {
        let start = self.base + self.bytes.len() as u64;
        self.pieces.push(Piece { start, len: bytes.len() as u64, from: from as u64, copied });
        self.bytes.extend_from_slice(bytes);
    }
    fn made(&mut self, bytes: &[u8], from: usize) {
        self.push(bytes, from, false)
    }
    fn copied(&mut self, bytes: &[u8], from: usize) {
        self.push(bytes, from, true)
    }
    /// Frame `payload` (built by `fill`) as a chunk of type `kind`; its frame maps to
    /// `frame_from`, its CRC to `crc_from`.
    fn framed(base: u64, kind: [u8; 4], frame_from: usize, crc_from: usize, fill: impl FnOnce(&mut Chunk)) -> Chunk {
        let mut c = Chunk::new(base);
        c.made(&[0; 4], frame_from);
        c.made(&kind, frame_from);
        fill(&mut c);
        let payload_len = (c.bytes.len() - 8) as u32;
        c.bytes[..4].copy_from_slice(&payload_len.to_le_bytes());
        let crc = crc32fast::hash(&c.bytes[4..]);
        c.made(&crc.to_le_bytes(), crc_from);
        c
    }
    /// The compact offset of expansion offset `offset`, which lies in this chunk or
    /// just past its end.
    fn compact_offset(&self, offset: u64) -> u64 {
        let i = self.pieces.partition_point(|p| p.start <= offset);
        match i.checked_sub(1).map(|i| self.pieces[i]) {
            Some(p) if p.copied && offset - p.start < p.len => p.from + (offset - p.start),
            Some(p) => p.from,
            None => self.pieces.first().map_or(0, |p| p.from),
        }
    }
}

/// The header numbers the segments need.
struct Shape {
    frames: u64,
    segment_frames: u64,
}

/// Walk a compact file, handing each chunk of its expansion to `chunk` in order
/// (spec 14.5) until it returns `Ok(false)`. Compact-layer errors carry compact
/// offsets; `chunk`'s errors are mapped through the chunk's pieces.
fn expand_chunks(bytes: &[u8], chunk: &mut dyn FnMut(&Chunk) -> Result<bool, SibError>) -> Result<(), SibError> {
    // 14.1: the magic; a proper prefix of it is a truncated file.
    let head = &bytes[..bytes.len().min(MAGIC.len())];
    if head != &MAGIC[..head.len()] {
        return Err(SibError::new(ErrorCode::BadSignature, 0, "not a compact SIB file (it does not begin with 8A 53 49 63)"));
    }
    if bytes.len() < MIN_FILE_BYTES {
        return Err(SibError::new(ErrorCode::Truncated, bytes.len() as u64, "a compact file has at least 9 bytes (magic, form, CRC)"));
    }
    let end = bytes.len() - CRC_BYTES;
    let stored = u32::from_le_bytes(bytes[end..].try_into().expect("4 bytes"));
    if crc32fast::hash(&bytes[..end]) != stored {
        return Err(SibError::new(ErrorCode::BadCrc, end as u64, "the CRC-32 of the compact file does not match its bytes"));
    }
    let mut r = Fields { bytes, at: MAGIC.len(), end };
    let mut emit = |c: &Chunk| chunk(c).map_err(|e| SibError { offset: c.compact_offset(e.offset), ..e });

    let (head, shape) = read_head(&mut r)?;
    if !emit(&head)? {
        return Ok(());
    }
    let mut base = head.base + head.bytes.len() as u64;

    let segments = if shape.frames >= 2 && shape.segment_frames >= 1 { (shape.frames - 1).div_ceil(shape.segment_frames) } else { 0 };
    for s in 0..segments {
        let first = 1 + s * shape.segment_frames;
        let rows = shape.segment_frames.min(shape.frames - first);
        let c = read_segment(&mut r, base, s + 1 == segments, first as u32, rows as u16)?;
        if !emit(&c)? {
            return Ok(());
        }
        base += c.bytes.len() as u64;
    }
    if r.at != end {
        return Err(SibError::new(ErrorCode::TrailingData, r.at as u64, "bytes between the last field and the CRC"));
    }
    emit(&Chunk::framed(base, DONE, end, end, |_| {})).map(|_| ())
}

/// The compact header (spec 14.3) as the signature and `HEAD` chunk of the expansion.
fn read_head(r: &mut Fields) -> Result<(Chunk, Shape), SibError> {
    const FORM_AT: usize = 4;
    let (_, form) = r.take(1)?;
    let form = form[0];
    let pose_form = (form >> FORM_POSE_SHIFT) & 3;
    if form & FORM_RESERVED != 0 || pose_form == 3 {
        return Err(SibError::new(ErrorCode::BadField, FORM_AT as u64, "form: bit 7 is set, or bits 3-4 are 3"));
    }
    let u8_max = u8::MAX as u64;
    let u16_max = u16::MAX as u64;
    let u32_max = u32::MAX as u64;
    let index_bits = if form & FORM_INDEXED != 0 { r.varint(u8_max, "index_bits")? } else { (FORM_AT, IMPLIED_INDEX_BITS as u64) };
    let rate_num = r.varint(u32_max, "rate_num")?;
    let rate_den = if form & FORM_RATE_DEN != 0 { r.varint(u32_max, "rate_den")? } else { (rate_num.0, 1) };
    let frames = r.varint(u32_max, "frame_count")?;
    let dofs = r.varint(u16_max, "source_dofs")?;
    let big_m = dofs.1 as usize;
    let listed = if form & FORM_DOF_LIST != 0 { Some(r.varint(dofs.1, "coded_dofs")?) } else { None };
    let fdf = if form & FORM_INDEXED != 0 { r.varint(u16_max, "fdf")? } else { (FORM_AT, 0) };
    let segment_frames = r.varint(u16_max, "segment_frames")?;

    // The coded DOFs: the expansion's `coded_dofs` and `dof_mask`.
    let (mask_at, dof_mask, mask_copied, m) = match listed {
        Some((at, m)) => {
            let ks = r.gap_list(m as usize, dofs.1, "coded DOF")?;
            (at, mask_of(ks.iter().map(|&(_, k)| k), big_m), false, m as usize)
        }
        None => {
            let (at, mask) = r.take(big_m.div_ceil(8))?;
            (at, mask.to_vec(), true, popcount(mask, big_m))
        }
    };
    let m_from = listed.map_or(mask_at, |(at, _)| at);
    let order: Vec<(usize, u64)> =
        if form & FORM_ORDER_LISTED != 0 { (0..m).map(|_| r.varint(u16_max, "column_order entry")).collect::<Result<_, _>>()? } else { Vec::new() };

    let pose = read_pose(r, pose_form, big_m)?;

    let profile = (form & FORM_BAP) | if form & FORM_ORDER_LISTED == 0 { COLUMNS_SORTED } else { 0 } | if pose_form != POSE_ALL { POSE_MASKED } else { 0 };
    let head = Chunk::framed(SIGNATURE.len() as u64, HEAD, FORM_AT, FORM_AT, |h| {
        h.made(&[VERSION_MAJOR, VERSION_MINOR_PREFIX, profile], FORM_AT);
        h.made(&[index_bits.1 as u8], index_bits.0);
        h.made(&(rate_num.1 as u32).to_le_bytes(), rate_num.0);
        h.made(&(rate_den.1 as u32).to_le_bytes(), rate_den.0);
        h.made(&(frames.1 as u32).to_le_bytes(), frames.0);
        h.made(&(dofs.1 as u16).to_le_bytes(), dofs.0);
        h.made(&(m as u16).to_le_bytes(), m_from);
        h.made(&(fdf.1 as u16).to_le_bytes(), fdf.0);
        h.made(&(segment_frames.1 as u16).to_le_bytes(), segment_frames.0);
        h.push(&dof_mask, mask_at, mask_copied);
        for &(at, k) in &order {
            h.made(&(k as u16).to_le_bytes(), at);
        }
        for (bytes, from, copied) in &pose {
            h.push(bytes, *from, *copied);
        }
    });
    // The signature and `HEAD` go to the decoder as one piece of input.
    let mut c = Chunk::new(0);
    c.made(&SIGNATURE, 0);
    for p in &head.pieces {
        let at = (p.start - head.base) as usize;
        c.push(&head.bytes[at..at + p.len as usize], p.from as usize, p.copied);
    }
    Ok((c, Shape { frames: frames.1, segment_frames: segment_frames.1 }))
}

/// The pose fields (spec 14.3, `POSE`) as the expansion's pose bytes: (bytes, compact
/// offset, copied).
fn read_pose(r: &mut Fields, pose_form: u8, big_m: usize) -> Result<Vec<(Vec<u8>, usize, bool)>, SibError> {
    let mut out = Vec::new();
    let p = match pose_form {
        POSE_ALL => big_m,
        POSE_MASK => {
            let (at, mask) = r.take(big_m.div_ceil(8))?;
            out.push((mask.to_vec(), at, true));
            popcount(mask, big_m)
        }
        _ => {
            let (at, p) = r.varint(big_m as u64, "stored initial values")?;
            let ks = r.gap_list(p as usize, big_m as u64, "stored initial value's DOF")?;
            out.push((mask_of(ks.iter().map(|&(_, k)| k), big_m), at, false));
            p as usize
        }
    };
    let (at, values) = r.take(4 * p)?;
    out.push((values.to_vec(), at, true));
    Ok(out)
}

/// Segment `s` (spec 14.4) as the expansion's `SEGM` chunk.
fn read_segment(r: &mut Fields, base: u64, last: bool, first_frame: u32, rows: u16) -> Result<Chunk, SibError> {
    let s0 = r.at;
    let len = if last {
        r.end - r.at
    } else {
        let (_, len) = r.varint(u32::MAX as u64, "segment length")?;
        len as usize
    };
    if len == 0 && last {
        return Err(r.truncated());
    }
    if len == 0 || len > r.end - r.at {
        return Err(SibError::new(ErrorCode::BadLength, s0 as u64, format!("segment length {len}: 0, or past the CRC")));
    }
    let seg_end = r.at + len;
    let mf_at = r.at;
    let mode_flags = r.bytes[mf_at];
    r.at += 1;
    let (mode, flags) = (mode_flags & 0x0F, mode_flags >> 4);
    let table_len = if mode <= 1 {
        let at = r.at;
        match r.varint_before(seg_end, u32::MAX as u64) {
            Ok(v) => (at, v as u32),
            Err(VarintFault::Short) => return Err(SibError::new(ErrorCode::BadLength, s0 as u64, "the segment ends inside table_len")),
            Err(VarintFault::Bad) => return Err(bad_field(at, "table_len", u32::MAX as u64)),
        }
    } else {
        (mf_at, 0)
    };
    let body_at = r.at;
    r.at = seg_end;
    Ok(Chunk::framed(base, SEGM, s0, seg_end, |c| {
        c.made(&first_frame.to_le_bytes(), s0);
        c.made(&rows.to_le_bytes(), s0);
        c.made(&[mode, flags], mf_at);
        c.made(&table_len.1.to_le_bytes(), table_len.0);
        c.copied(&r.bytes[body_at..seg_end], body_at);
    }))
}

// ---------------------------------------------------------------------------------
// Decoding
// ---------------------------------------------------------------------------------

/// Decode a compact file: its expansion, chunk by chunk, through the reference
/// decoder. Errors are at compact offsets (spec 14.6). `opts.recovery` applies to the
/// expansion's segments; a fault of the compact layer always ends the decode.
pub fn decode(bytes: &[u8], opts: DecoderOptions) -> Result<Decoded, SibError> {
    collect_decoded(opts, &mut |dec, sink| feed(bytes, dec, sink))
}

/// Decode a compact file push-style: `sink` gets the events of its expansion, as
/// [`StreamDecoder::feed`] gives them (offsets in events are the expansion's).
/// The whole file must be given: its CRC, checked first, is at its end.
pub fn decode_events(bytes: &[u8], opts: DecoderOptions, sink: &mut dyn FnMut(Event<'_>)) -> Result<(), SibError> {
    let mut dec = StreamDecoder::new(opts);
    feed(bytes, &mut dec, sink)?;
    dec.finish()
}

fn feed(bytes: &[u8], dec: &mut StreamDecoder, sink: &mut dyn FnMut(Event<'_>)) -> Result<(), SibError> {
    expand_chunks(bytes, &mut |c| dec.feed(&c.bytes, sink).map(|()| true))
}

/// The validated header of a compact file (its expansion's `HEAD`, spec 14.5), read
/// without any segment: e.g. to size the output buffer. Faults of the segments are
/// not seen.
pub fn read_header(bytes: &[u8], limits: &Limits) -> Result<FileHeader, SibError> {
    let mut header = None;
    let mut dec = StreamDecoder::new(DecoderOptions::default().with_limits(*limits));
    expand_chunks(bytes, &mut |c| {
        dec.feed(&c.bytes, &mut |ev| {
            if let Event::Header(h) = ev {
                header = Some(h.clone())
            }
        })?;
        Ok(header.is_none())
    })?;
    header.ok_or_else(|| SibError::new(ErrorCode::MissingHeader, 0, "no header"))
}

/// The SIB 1.x file a compact file stands for (spec 14.5), checked by decoding it.
/// Its size is at most [`expansion_bound`] of the input.
pub fn expand(bytes: &[u8], limits: &Limits) -> Result<Vec<u8>, SibError> {
    let mut out = Vec::new();
    let mut dec = StreamDecoder::new(DecoderOptions::default().with_limits(*limits));
    expand_chunks(bytes, &mut |c| {
        dec.feed(&c.bytes, &mut |_| {})?;
        out.extend_from_slice(&c.bytes);
        Ok(true)
    })?;
    dec.finish()?;
    Ok(out)
}

/// The compact offsets of expansion offsets `offsets` (for reports made on the
/// expansion, such as the validator's), in one walk of the file. An offset past the
/// expansion maps to the compact CRC. `bytes` must expand (`expand` succeeded).
pub fn compact_offsets(bytes: &[u8], offsets: &[u64]) -> Vec<u64> {
    let mut out: Vec<u64> = vec![bytes.len().saturating_sub(CRC_BYTES) as u64; offsets.len()];
    let _ = expand_chunks(bytes, &mut |c| {
        let end = c.base + c.bytes.len() as u64;
        for (o, m) in offsets.iter().zip(out.iter_mut()) {
            if (c.base..end).contains(o) {
                *m = c.compact_offset(*o);
            }
        }
        Ok(true)
    });
    out
}

/// An upper bound of a compact file's expansion, in bytes. A segment's `SEGM` chunk
/// adds at most 23 bytes (its frame, `first_frame`, `row_count`, `mode`, `flags`,
/// `table_len`) to the segment's bytes, which are at least 2 but for the last; the
/// header adds the signature, `HEAD`'s frame and fixed fields, two masks of at most
/// 8192 bytes made from a few, and 2 bytes per 1-byte column order entry; `DONE` adds 12.
pub const fn expansion_bound(compact_bytes: usize) -> usize {
    const HEADER: usize = 8 + 12 + 24 + 2 * 8192 + 12;
    HEADER + 21 * compact_bytes
}

// ---------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------

/// How [`write()`] codes the residuals of predictive segments.
#[cfg(feature = "binrw")]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Streams {
    /// Each segment in mode 2 or 3, whichever is smaller (ties: as it was). The
    /// residuals, and so the frames, are unchanged.
    #[default]
    Smallest,
    /// As in the SIB file.
    Keep,
}

/// What [`write()`] wrote.
#[cfg(feature = "binrw")]
#[derive(Clone, Debug, PartialEq)]
pub struct Written {
    /// The compact file.
    pub bytes: Vec<u8>,
    /// Chunks of the SIB file left out (`skel` and ancillary chunks): a compact file
    /// has none, and they change no frame.
    pub dropped_chunks: usize,
    /// Predictive segments written in mode 3.
    pub prefix_segments: usize,
}

/// A compact file with the frames of `file` (spec 14.8): the smallest form
/// of each field, segment payloads as the canonical writer makes them.
#[cfg(feature = "binrw")]
pub fn write(file: &crate::SibFile, streams: Streams) -> Result<Written, SibError> {
    use crate::model::SegmentBody;
    use crate::predictive::{encode_residuals, ResidualCoder};
    use crate::prefix::encode_prefix_stream;

    let mut file = file.clone();
    let dropped_chunks = file.ancillary.len() + file.skeleton.is_some() as usize;
    file.skeleton = None;
    file.ancillary.clear();
    let mut prefix_segments = 0;
    for seg in &mut file.segments {
        if let SegmentBody::Predictive { columns, residuals, coder, .. } = &mut seg.body {
            if streams == Streams::Smallest {
                let rows = seg.rows as usize;
                let rans = encode_residuals(columns, rows, residuals).map(|s| s.len());
                let prefix = encode_prefix_stream(columns, rows, residuals).map(|s| s.len());
                *coder = match (rans, prefix) {
                    (Ok(a), Ok(b)) if b < a => ResidualCoder::Prefix,
                    (Ok(a), Ok(b)) if a < b => ResidualCoder::Rans,
                    (Err(_), Ok(_)) => ResidualCoder::Prefix,
                    (Ok(_), Err(_)) => ResidualCoder::Rans,
                    _ => *coder,
                };
            }
            prefix_segments += (*coder == ResidualCoder::Prefix) as usize;
        }
    }
    let sib = file.write()?;
    Ok(Written { bytes: from_sib_parts(&file.header, &sib), dropped_chunks, prefix_segments })
}

/// The compact bytes of a valid SIB file `sib` without ancillary chunks, whose header is `h`.
#[cfg(feature = "binrw")]
fn from_sib_parts(h: &crate::FileHeader, sib: &[u8]) -> Vec<u8> {
    let (big_m, m) = (h.source_dofs as usize, h.coded_dofs());
    let mut out = MAGIC.to_vec();
    let mut coded: Vec<usize> = h.column_order.iter().map(|&k| k as usize).collect();
    coded.sort_unstable();
    let gaps = |ks: &[usize]| -> Vec<u64> { ks.iter().enumerate().map(|(i, &k)| (if i == 0 { k } else { k - ks[i - 1] - 1 }) as u64).collect() };
    let coded_gaps = gaps(&coded);
    let dof_list = varint_len(m as u64) + coded_gaps.iter().map(|&g| varint_len(g)).sum::<usize>() < big_m.div_ceil(8);
    let order_listed = !h.column_order_is_sorted();
    // The smallest pose form (ties: the lower form).
    let stored: Vec<usize> = (0..big_m).filter(|&k| h.initial_pose[k].to_bits() != 0).collect();
    let stored_gaps = gaps(&stored);
    let list_len = varint_len(stored.len() as u64) + stored_gaps.iter().map(|&g| varint_len(g)).sum::<usize>();
    let sizes = [4 * big_m, big_m.div_ceil(8) + 4 * stored.len(), list_len + 4 * stored.len()];
    let pose = (0..3u8).min_by_key(|&i| (sizes[i as usize], i)).expect("three forms");
    let indexed = (h.index_bits, h.fdf) != (IMPLIED_INDEX_BITS, 0);
    let on = |b: bool, bit: u8| if b { bit } else { 0 };
    out.push(
        on(h.profile == crate::Profile::Mpeg4Bap, FORM_BAP)
            | on(dof_list, FORM_DOF_LIST)
            | on(order_listed, FORM_ORDER_LISTED)
            | pose << FORM_POSE_SHIFT
            | on(indexed, FORM_INDEXED)
            | on(h.frame_rate.den != 1, FORM_RATE_DEN),
    );
    if indexed {
        put_varint(&mut out, h.index_bits as u64);
    }
    put_varint(&mut out, h.frame_rate.num as u64);
    if h.frame_rate.den != 1 {
        put_varint(&mut out, h.frame_rate.den as u64);
    }
    put_varint(&mut out, h.frame_count as u64);
    put_varint(&mut out, big_m as u64);
    if dof_list {
        put_varint(&mut out, m as u64);
    }
    if indexed {
        put_varint(&mut out, h.fdf as u64);
    }
    put_varint(&mut out, h.segment_frames as u64);
    if dof_list {
        coded_gaps.iter().for_each(|&g| put_varint(&mut out, g));
    } else {
        out.extend_from_slice(&h.dof_mask());
    }
    if order_listed {
        h.column_order.iter().for_each(|&k| put_varint(&mut out, k as u64));
    }
    let values: Vec<usize> = match pose {
        POSE_ALL => (0..big_m).collect(),
        POSE_MASK => {
            out.extend_from_slice(&h.pose_mask());
            stored
        }
        _ => {
            put_varint(&mut out, stored.len() as u64);
            stored_gaps.iter().for_each(|&g| put_varint(&mut out, g));
            stored
        }
    };
    for k in values {
        out.extend_from_slice(&h.initial_pose[k].to_le_bytes());
    }
    // Segments: the SEGM payloads after `first_frame`, `row_count`, `mode`, `flags`
    // and `table_len`, which the compact fields imply or carry.
    let payloads: Vec<&[u8]> = sib_chunks(sib).filter(|(kind, _)| *kind == SEGM).map(|(_, p)| p).collect();
    for (s, p) in payloads.iter().enumerate() {
        let (mode, flags) = (p[6], p[7]);
        let mut body = vec![mode | flags << 4];
        if mode <= 1 {
            put_varint(&mut body, u32::from_le_bytes(p[8..12].try_into().expect("4 bytes")) as u64);
        }
        body.extend_from_slice(&p[12..]);
        if s + 1 != payloads.len() {
            put_varint(&mut out, body.len() as u64);
        }
        out.extend_from_slice(&body);
    }
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// The (type, payload) of each chunk of a valid SIB file.
#[cfg(feature = "binrw")]
fn sib_chunks(sib: &[u8]) -> impl Iterator<Item = ([u8; 4], &[u8])> {
    let mut at = SIGNATURE.len();
    core::iter::from_fn(move || {
        let frame = sib.get(at..at + 8)?;
        let len = u32::from_le_bytes(frame[..4].try_into().expect("4 bytes")) as usize;
        let kind: [u8; 4] = frame[4..8].try_into().expect("4 bytes");
        let payload = sib.get(at + 8..at + 8 + len)?;
        at += 12 + len;
        Some((kind, payload))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn varints_are_leb128_and_their_lengths_match() {
        for (v, bytes) in [(0u64, &[0x00][..]), (127, &[0x7F]), (128, &[0x80, 0x01]), (300, &[0xAC, 0x02]), (u32::MAX as u64, &[0xFF, 0xFF, 0xFF, 0xFF, 0x0F])]
        {
            let mut out = Vec::new();
            put_varint(&mut out, v);
            assert_eq!(out, bytes, "{v}");
            assert_eq!(varint_len(v), bytes.len(), "{v}");
            let mut r = Fields { bytes: &out, at: 0, end: out.len() };
            assert_eq!(r.varint(u32::MAX as u64, "v").unwrap(), (0, v));
        }
    }

    #[test]
    fn varints_off_their_shortest_form_or_bound_are_bad_fields() {
        for (bytes, max) in [
            (&[0x80, 0x00][..], u32::MAX as u64),
            (&[0xFF, 0xFF, 0xFF, 0xFF, 0x10], u32::MAX as u64),
            (&[0x80, 0x80, 0x80, 0x80, 0x80, 0x01], u32::MAX as u64),
            (&[0x11], 0x10),
        ] {
            let mut r = Fields { bytes, at: 0, end: bytes.len() };
            let e = r.varint(max, "v").unwrap_err();
            assert_eq!((e.code, e.offset), (ErrorCode::BadField, 0), "{bytes:02X?}");
        }
        let mut r = Fields { bytes: &[0x80], at: 0, end: 1 };
        assert_eq!(r.varint(9, "v").unwrap_err().code, ErrorCode::Truncated);
    }

    #[test]
    fn offsets_inside_copied_runs_map_inside_and_made_bytes_map_to_their_field() {
        let mut c = Chunk::new(100);
        c.made(&[0; 6], 7);
        c.copied(&[1, 2, 3], 40);
        c.made(&[0; 4], 43);
        assert_eq!(c.compact_offset(100), 7);
        assert_eq!(c.compact_offset(105), 7);
        assert_eq!(c.compact_offset(106), 40);
        assert_eq!(c.compact_offset(108), 42);
        assert_eq!(c.compact_offset(109), 43);
        assert_eq!(c.compact_offset(200), 43);
    }
}
