//! The owned model's reader of compact files (spec 14), written from the spec apart
//! from `compact.rs`, so that the differential fuzz target and the second-reader tests
//! compare two readings of the compact layer as they compare two of SIB 1.x.
//!
//! `compact.rs` feeds its expansion to the streaming decoder chunk by chunk. This
//! reader instead parses the whole compact file first, stopping at its first fault,
//! builds the expansion of everything before that fault at once, with a table of
//! where each of its bytes came from, and reads it with [`SibFile::read`]. Spec 14.6's
//! order of checks then decides between the two faults: an error the expansion shows
//! before its end came first (it lies in `HEAD` or in an earlier segment, which the
//! spec checks before the faulty field is read); one at its end only says that the
//! expansion stops there, so the compact fault stands.
//!
//! Memory: the compact file's expansion (at most `compact::expansion_bound` of the
//! input, 21 bytes per input byte and 16 KiB) and its offset table (at most 5 spans
//! of 16 bytes per segment, and a segment takes at least 2 bytes but for the last),
//! besides what [`SibFile::read`] holds.

#[allow(unused_imports)]
use crate::prelude::*;

use crate::error::{ErrorCode, SibError};
use crate::limits::Limits;
use crate::model::SibFile;

/// A run of expansion bytes: copied from compact offset `from` on, or made from the
/// compact field at `from`.
struct Span {
    at: u32,
    len: u32,
    from: u32,
    copied: bool,
}

/// The expansion as it is built, and where its bytes came from.
#[derive(Default)]
struct Expansion {
    bytes: Vec<u8>,
    spans: Vec<Span>,
}

impl Expansion {
    fn put(&mut self, bytes: &[u8], from: usize, copied: bool) {
        // Offsets fit in u32: a compact file's expansion is at most 21 times its
        // bytes plus 16 KiB, and inputs are in memory. Made bytes from one field join
        // one span, so a segment takes 4 or 5.
        let (at, len, from) = (self.bytes.len() as u32, bytes.len() as u32, from as u32);
        match self.spans.last_mut() {
            Some(last) if !copied && !last.copied && last.from == from && last.at + last.len == at => last.len += len,
            _ => self.spans.push(Span { at, len, from, copied }),
        }
        self.bytes.extend_from_slice(bytes);
    }
    /// A chunk whose payload `body` writes; the frame maps to `frame_from`, the CRC
    /// to `crc_from`.
    fn chunk(&mut self, kind: &[u8; 4], frame_from: usize, crc_from: usize, body: impl FnOnce(&mut Expansion)) {
        let start = self.bytes.len();
        self.put(&[0, 0, 0, 0], frame_from, false);
        self.put(kind, frame_from, false);
        body(self);
        let len = (self.bytes.len() - start - 8) as u32;
        self.bytes[start..start + 4].copy_from_slice(&len.to_le_bytes());
        let crc = crc32fast::hash(&self.bytes[start + 4..]);
        self.put(&crc.to_le_bytes(), crc_from, false);
    }
    /// Spec 14.6's offset map.
    fn compact_offset(&self, offset: u64) -> u64 {
        let o = offset.min(u32::MAX as u64) as u32;
        let span = match self.spans.binary_search_by(|s| s.at.cmp(&o)) {
            Ok(i) => &self.spans[i],
            Err(0) => return 0,
            Err(i) => &self.spans[i - 1],
        };
        if span.copied && o < span.at + span.len {
            (span.from + (o - span.at)) as u64
        } else {
            span.from as u64
        }
    }
}

fn fail<T>(code: ErrorCode, at: usize, what: &str) -> Result<T, SibError> {
    Err(SibError::new(code, at as u64, what))
}

/// The compact bytes before the CRC, read front to back.
struct Cursor<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    /// A varint (spec 14.2, [R-CMP-3]) ending before `limit`: `Ok(None)` if the bytes
    /// end inside it.
    fn uv_before(&mut self, limit: usize, bound: u64) -> Result<Option<u64>, SibError> {
        let start = self.pos;
        let mut value = 0u64;
        let mut shift = 0;
        loop {
            if self.pos >= limit {
                return Ok(None);
            }
            let byte = self.b[self.pos];
            self.pos += 1;
            value |= u64::from(byte & 0x7F) << shift;
            let used = self.pos - start;
            if byte < 0x80 {
                let shortest = used == 1 || byte != 0;
                if !shortest || value > u64::from(u32::MAX) || value > bound {
                    return fail(ErrorCode::BadField, start, "varint: not its shortest form, or above its bound");
                }
                return Ok(Some(value));
            }
            if used == 5 {
                return fail(ErrorCode::BadField, start, "varint: longer than 5 bytes");
            }
            shift += 7;
        }
    }
    /// A header varint ([R-CMP-7]: one that runs into the CRC is `TRUNCATED` there).
    fn uv(&mut self, bound: u64) -> Result<(usize, u64), SibError> {
        let at = self.pos;
        match self.uv_before(self.b.len(), bound)? {
            Some(v) => Ok((at, v)),
            None => fail(ErrorCode::Truncated, self.b.len(), "compact header: ends inside a varint"),
        }
    }
    fn bytes(&mut self, n: usize) -> Result<(usize, &'a [u8]), SibError> {
        if self.b.len() - self.pos < n {
            return fail(ErrorCode::Truncated, self.b.len(), "compact header: ends inside a field");
        }
        let at = self.pos;
        self.pos += n;
        Ok((at, &self.b[at..at + n]))
    }
    /// A gap list ([R-CMP-4]) as a mask of `bits` bits.
    fn gaps_as_mask(&mut self, count: u64, bits: usize) -> Result<Vec<u8>, SibError> {
        let mut mask = vec![0u8; bits.div_ceil(8)];
        let mut previous: Option<u64> = None;
        for _ in 0..count {
            let (at, gap) = self.uv(u64::from(u32::MAX))?;
            let index = previous.map_or(gap, |p| p + 1 + gap);
            if index >= bits as u64 {
                return fail(ErrorCode::BadField, at, "gap list: an index not below M");
            }
            mask[index as usize / 8] |= 1 << (index % 8);
            previous = Some(index);
        }
        Ok(mask)
    }
}

fn ones(mask: &[u8], bits: usize) -> usize {
    (0..bits).filter(|&k| mask[k / 8] >> (k % 8) & 1 == 1).count()
}

impl SibFile {
    /// Read and fully validate a compact file (spec 14): the model of its expansion.
    /// Errors are at compact offsets, as `compact::decode` reports them.
    pub fn read_compact(bytes: &[u8], limits: &Limits) -> Result<SibFile, SibError> {
        let magic = crate::compact::MAGIC;
        if bytes.len() < 4 && magic.starts_with(bytes) {
            return fail(ErrorCode::Truncated, bytes.len(), "input ends inside the compact magic");
        }
        if !bytes.starts_with(&magic) {
            return fail(ErrorCode::BadSignature, 0, "not a compact file");
        }
        if bytes.len() < 9 {
            return fail(ErrorCode::Truncated, bytes.len(), "a compact file has at least 9 bytes");
        }
        let end = bytes.len() - 4;
        if crc32fast::hash(&bytes[..end]).to_le_bytes() != bytes[end..] {
            return fail(ErrorCode::BadCrc, end, "compact CRC-32 mismatch");
        }
        let (x, fault) = expand_until_fault(&bytes[..end])?;
        match (SibFile::read(&x.bytes, limits), fault) {
            (Ok(file), None) => Ok(file),
            (Err(e), Some(f)) if e.offset as usize >= x.bytes.len() => Err(f),
            (Err(e), _) => Err(SibError { offset: x.compact_offset(e.offset), ..e }),
            (Ok(_), Some(f)) => Err(f), // not reached: an expansion without DONE fails
        }
    }
}

/// The expansion of `c` (the compact bytes before the CRC) up to its first fault
/// after the header, and that fault. A fault of the header itself is returned as the
/// error: nothing of the expansion is checked before the header is whole.
fn expand_until_fault(c: &[u8]) -> Result<(Expansion, Option<SibError>), SibError> {
    let mut r = Cursor { b: c, pos: 4 };
    let form = r.bytes(1)?.1[0];
    let pose_form = form >> 3 & 3;
    if form & 0x80 != 0 || pose_form == 3 {
        return fail(ErrorCode::BadField, 4, "form: reserved bit 7, or pose form 3");
    }
    let indexed = form & 0x20 != 0;
    let b = if indexed { r.uv(255)? } else { (4, 8) };
    let rate_num = r.uv(u64::from(u32::MAX))?;
    let rate_den = if form & 0x40 != 0 { r.uv(u64::from(u32::MAX))? } else { (rate_num.0, 1) };
    let n = r.uv(u64::from(u32::MAX))?;
    let big_m = r.uv(65535)?;
    let mm = big_m.1 as usize;
    let listed_m = if form & 0x02 != 0 { Some(r.uv(big_m.1)?) } else { None };
    let f = if indexed { r.uv(65535)? } else { (4, 0) };
    let nd = r.uv(65535)?;
    let (mask_from, mask_copied, dof_mask) = match listed_m {
        Some((at, count)) => (at, false, r.gaps_as_mask(count, mm)?),
        None => {
            let (at, mask) = r.bytes(mm.div_ceil(8))?;
            (at, true, mask.to_vec())
        }
    };
    let m = ones(&dof_mask, mm);
    let mut order = Vec::new();
    if form & 0x04 != 0 {
        for _ in 0..m {
            order.push(r.uv(65535)?);
        }
    }
    let mut pose: Vec<(Vec<u8>, usize, bool)> = Vec::new();
    let stored = match pose_form {
        0 => mm,
        1 => {
            let (at, mask) = r.bytes(mm.div_ceil(8))?;
            pose.push((mask.to_vec(), at, true));
            ones(mask, mm)
        }
        _ => {
            let (at, p) = r.uv(big_m.1)?;
            pose.push((r.gaps_as_mask(p, mm)?, at, false));
            p as usize
        }
    };
    let (values_at, values) = r.bytes(4 * stored)?;
    pose.push((values.to_vec(), values_at, true));

    let mut x = Expansion::default();
    x.put(&crate::format::SIGNATURE, 0, false);
    let profile = (form & 1) | if form & 0x04 == 0 { 0x40 } else { 0 } | if pose_form != 0 { 0x80 } else { 0 };
    x.chunk(b"HEAD", 4, 4, |h| {
        h.put(&[1, 4, profile], 4, false);
        h.put(&[b.1 as u8], b.0, false);
        h.put(&(rate_num.1 as u32).to_le_bytes(), rate_num.0, false);
        h.put(&(rate_den.1 as u32).to_le_bytes(), rate_den.0, false);
        h.put(&(n.1 as u32).to_le_bytes(), n.0, false);
        h.put(&(big_m.1 as u16).to_le_bytes(), big_m.0, false);
        h.put(&(m as u16).to_le_bytes(), listed_m.map_or(mask_from, |(at, _)| at), false);
        h.put(&(f.1 as u16).to_le_bytes(), f.0, false);
        h.put(&(nd.1 as u16).to_le_bytes(), nd.0, false);
        h.put(&dof_mask, mask_from, mask_copied);
        for &(at, k) in &order {
            h.put(&(k as u16).to_le_bytes(), at, false);
        }
        for (bytes, from, copied) in &pose {
            h.put(bytes, *from, *copied);
        }
    });

    // Segments (spec 14.4).
    let count = if n.1 >= 2 && nd.1 >= 1 { (n.1 - 1).div_ceil(nd.1) } else { 0 };
    for s in 0..count {
        let last = s + 1 == count;
        let s0 = r.pos;
        let seg_len = if last {
            if r.pos == c.len() {
                return Ok((x, Some(SibError::new(ErrorCode::Truncated, c.len() as u64, "the last segment is empty"))));
            }
            c.len() - r.pos
        } else {
            match r.uv(u64::from(u32::MAX)) {
                Ok((_, len)) if len == 0 || len as usize > c.len() - r.pos => {
                    return Ok((x, Some(SibError::new(ErrorCode::BadLength, s0 as u64, "segment length 0 or past the CRC"))))
                }
                Ok((_, len)) => len as usize,
                Err(e) => return Ok((x, Some(e))),
            }
        };
        let seg_end = r.pos + seg_len;
        let mf_at = r.pos;
        let mf = c[mf_at];
        r.pos += 1;
        let mode = mf & 0x0F;
        let table = if mode <= 1 {
            let at = r.pos;
            match r.uv_before(seg_end, u64::from(u32::MAX)) {
                Ok(Some(v)) => (at, v as u32),
                Ok(None) => return Ok((x, Some(SibError::new(ErrorCode::BadLength, s0 as u64, "segment ends inside table_len")))),
                Err(e) => return Ok((x, Some(e))),
            }
        } else {
            (mf_at, 0)
        };
        let first = 1 + s * nd.1;
        let rows = nd.1.min(n.1 - first);
        let body_at = r.pos;
        x.chunk(b"SEGM", s0, seg_end, |p| {
            p.put(&(first as u32).to_le_bytes(), s0, false);
            p.put(&(rows as u16).to_le_bytes(), s0, false);
            p.put(&[mode, mf >> 4], mf_at, false);
            p.put(&table.1.to_le_bytes(), table.0, false);
            p.put(&c[body_at..seg_end], body_at, true);
        });
        r.pos = seg_end;
    }
    if r.pos != c.len() {
        return Ok((x, Some(SibError::new(ErrorCode::TrailingData, r.pos as u64, "bytes before the CRC after the last field"))));
    }
    x.chunk(b"DONE", c.len(), c.len(), |_| {});
    Ok((x, None))
}
