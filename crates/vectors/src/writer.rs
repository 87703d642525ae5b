//! The generator's own writer: logical header, segments and chunks.
//!
//! Every field of `HEAD` is held raw ([`Head`]) so invalid headers can be written;
//! segments ([`Seg`], with [`Pred`] for modes 2 and 3), chunks ([`Chunk`], CRC
//! computed unless overridden) and files ([`File`]) are written byte by byte, not with
//! the model's canonical writer. A [`Clip`] also computes its expected output with a
//! literal implementation of spec 7.1 and 5.3.2 ([`Clip::frames`]), or that of a
//! decoder making one of the mistakes of [`Decoder`].

use crate::{prefix, rans};
use sibap::format::{DONE, HEAD, SEGM, SIGNATURE, SKEL};

/// Every field of `HEAD`, raw, so invalid headers can be written.
#[derive(Clone, Debug)]
pub(crate) struct Head {
    pub(crate) major: u8,
    pub(crate) minor: u8,
    pub(crate) profile: u8,
    pub(crate) bits: u8,
    pub(crate) num: u32,
    pub(crate) den: u32,
    pub(crate) n: u32,
    pub(crate) src: u16,
    pub(crate) coded: u16,
    pub(crate) fdf: u16,
    pub(crate) nd: u16,
    pub(crate) mask: Vec<u8>,
    pub(crate) order: Vec<u16>,
    pub(crate) pose: Vec<f32>,
    /// SIB 1.2 `pose_mask` (R-HEAD-15), written raw: when present it replaces the
    /// `4M`-byte `initial_pose` by these bytes and then `pose[k]` for each `k < M`
    /// whose bit is set (the `profile` byte is as given: [`Head::masked`] sets bit 7).
    pub(crate) pose_mask: Option<Vec<u8>>,
    /// SIB 1.3 `COLUMNS_SORTED` (R-HEAD-16): `order` is not written (it must be the
    /// mask's increasing bits; [`Head::sorted`] sets bit 6 of `profile`).
    pub(crate) sorted: bool,
}

impl Head {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(profile: u8, bits: u8, n: u32, src: u16, order: Vec<u16>, fdf: u16, nd: u16, pose: Vec<f32>) -> Head {
        let mut mask = vec![0u8; (src as usize).div_ceil(8)];
        for &k in &order {
            mask[k as usize >> 3] |= 1 << (k & 7);
        }
        assert_eq!(pose.len(), src as usize);
        Head {
            major: 1,
            minor: 0,
            profile,
            bits,
            num: 30,
            den: 1,
            n,
            src,
            coded: order.len() as u16,
            fdf,
            nd,
            mask,
            order,
            pose,
            pose_mask: None,
            sorted: false,
        }
    }
    /// This header with a masked initial pose (SIB 1.2): `POSE_MASKED` (bit 7 of
    /// `profile`) set, version 1.2, and the given mask; every value whose bit is clear
    /// becomes `+0.0`, which is what a decoder outputs for it (so [`Clip::frames`]
    /// stays the literal spec 7.1 from `pose`).
    pub(crate) fn masked(mut self, pose_mask: Vec<u8>) -> Head {
        assert_eq!(pose_mask.len(), self.mask.len());
        for (k, v) in self.pose.iter_mut().enumerate() {
            if (pose_mask[k >> 3] >> (k & 7)) & 1 == 0 {
                *v = 0.0;
            }
        }
        self.profile |= 0x80;
        self.minor = 2;
        self.pose_mask = Some(pose_mask);
        self
    }
    /// This header with sorted columns (SIB 1.3): `COLUMNS_SORTED` (bit 6 of
    /// `profile`) set, version 1.3, the column order sorted (so it is the one a reader
    /// builds from the mask, and [`Clip::frames`] stays the literal spec 7.1) and not
    /// written.
    pub(crate) fn sorted(mut self) -> Head {
        self.order.sort_unstable();
        self.profile |= 0x40;
        self.minor = 3;
        self.sorted = true;
        self
    }
    pub(crate) fn m(&self) -> usize {
        self.order.len()
    }
    pub(crate) fn w(&self) -> usize {
        (self.bits as usize).div_ceil(8)
    }
    pub(crate) fn payload(&self) -> Vec<u8> {
        let mut p = vec![self.major, self.minor, self.profile, self.bits];
        for v in [self.num, self.den, self.n] {
            p.extend_from_slice(&v.to_le_bytes());
        }
        for v in [self.src, self.coded, self.fdf, self.nd] {
            p.extend_from_slice(&v.to_le_bytes());
        }
        p.extend_from_slice(&self.mask);
        for v in self.order.iter().filter(|_| !self.sorted) {
            p.extend_from_slice(&v.to_le_bytes());
        }
        match &self.pose_mask {
            None => {
                for v in &self.pose {
                    p.extend_from_slice(&v.to_le_bytes());
                }
            }
            Some(pm) => {
                p.extend_from_slice(pm);
                for (k, v) in self.pose.iter().enumerate() {
                    if (pm[k >> 3] >> (k & 7)) & 1 == 1 {
                        p.extend_from_slice(&v.to_le_bytes());
                    }
                }
            }
        }
        p
    }
    /// Masked header: offset of the stored value of source DOF `k` inside the payload
    /// (after the pose mask and the values of the set bits before `k`).
    pub(crate) fn stored_value_at(&self, k: usize) -> usize {
        let pm = self.pose_mask.as_ref().expect("a masked header");
        let before = (0..k).filter(|&i| (pm[i >> 3] >> (i & 7)) & 1 == 1).count();
        self.pose_at() + pm.len() + 4 * before
    }
    /// Offset of `initial_pose` (masked: of `pose_mask`) inside the payload.
    pub(crate) fn pose_at(&self) -> usize {
        24 + self.mask.len() + if self.sorted { 0 } else { 2 * self.order.len() }
    }
    pub(crate) fn segment_count(&self) -> usize {
        (self.n as usize - 1).div_ceil(self.nd as usize)
    }
}

/// One value of a row: dropped (sparse only), a raw float (columns < F) or an index.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Cell {
    Drop,
    F(f32),
    I(u16),
}

#[derive(Clone, Debug)]
pub(crate) struct Seg {
    pub(crate) first: u32,
    pub(crate) rows: u16,
    pub(crate) mode: u8,
    pub(crate) flags: u8,
    /// `table_len` as written; normally `table.len()`.
    pub(crate) table_len: u32,
    pub(crate) anchor: Option<Vec<f32>>,
    pub(crate) table: Vec<f32>,
    /// `rows` rows of `m` cells, coded-column order (modes 0 and 1).
    pub(crate) cells: Vec<Vec<Cell>>,
    /// Modes 2 and 3: the predictive body (then `cells` is empty and `table` too).
    /// The two modes share it; `mode` says which stream is written (rANS, or prefix
    /// codes: spec 5.4, "only the stream differs").
    pub(crate) pred: Option<Pred>,
}

/// The body of a predictive segment (spec 5.3; mode 3, 5.4, is the same body with
/// another stream), as the generator writes it.
#[derive(Clone, Debug)]
pub(crate) struct Pred {
    /// Per predicted column `j = F..m`: `[step_code, predictor, model]`, written as given.
    pub(crate) cols: Vec<[u8; 3]>,
    /// `r * F` float differences, row by row.
    pub(crate) floats: Vec<f32>,
    /// `r * (m - F)` residuals, row by row (0 in columns of model 0).
    pub(crate) q: Vec<i32>,
    /// The stream as written when it is not the generator's encoding of `q`
    /// (invalid vectors; a mode-3 parse of the zeros other than longest first).
    pub(crate) stream: Option<Vec<u8>>,
}

impl Seg {
    pub(crate) fn new(first: u32, mode: u8, anchor: Option<Vec<f32>>, table: Vec<f32>, cells: Vec<Vec<Cell>>) -> Seg {
        Seg { first, rows: cells.len() as u16, mode, flags: anchor.is_some() as u8, table_len: table.len() as u32, anchor, table, cells, pred: None }
    }
    /// A predictive (mode 2) segment of `rows` rows.
    pub(crate) fn predictive(first: u32, rows: u16, anchor: Option<Vec<f32>>, pred: Pred) -> Seg {
        Seg { first, rows, mode: 2, flags: anchor.is_some() as u8, table_len: 0, anchor, table: vec![], cells: vec![], pred: Some(pred) }
    }
    /// A prefix-coded (mode 3) segment of `rows` rows.
    pub(crate) fn prefix(first: u32, rows: u16, anchor: Option<Vec<f32>>, pred: Pred) -> Seg {
        Seg { mode: 3, ..Seg::predictive(first, rows, anchor, pred) }
    }
    /// This predictive segment in mode 3: the same columns, floats and residuals,
    /// so the same frames (spec 5.4), with the prefix-coded stream.
    pub(crate) fn into_prefix(mut self) -> Seg {
        assert!(self.mode == 2 && self.pred.as_ref().is_some_and(|p| p.stream.is_none()), "a mode-2 segment with the generator's stream");
        self.mode = 3;
        self
    }
    /// The stream as written: the override, else the generator's encoding of the
    /// residuals in the segment's mode.
    pub(crate) fn stream(&self) -> Vec<u8> {
        let pr = self.pred();
        if let Some(s) = &pr.stream {
            return s.clone();
        }
        match self.mode {
            2 => rans::encode(&pr.cols, self.rows as usize, &pr.q),
            3 => prefix::encode(&pr.cols, self.rows as usize, &pr.q),
            m => panic!("a predictive body in a segment of mode {m}"),
        }
    }
    pub(crate) fn pred(&self) -> &Pred {
        self.pred.as_ref().expect("a predictive segment")
    }
    pub(crate) fn pred_mut(&mut self) -> &mut Pred {
        self.pred.as_mut().expect("a predictive segment")
    }
    /// Modes 2 and 3: offset of the float block inside the payload.
    pub(crate) fn floats_at(&self) -> usize {
        self.data_at() + 3 * self.pred().cols.len()
    }
    /// Modes 2 and 3: offset of the stream inside the payload (mode 2: its first state).
    pub(crate) fn stream_at(&self) -> usize {
        self.floats_at() + 4 * self.pred().floats.len()
    }
    /// Offset of the rows inside the payload.
    pub(crate) fn data_at(&self) -> usize {
        12 + self.anchor.as_ref().map_or(0, |a| 4 * a.len()) + 4 * self.table.len()
    }
    pub(crate) fn table_at(&self) -> usize {
        12 + self.anchor.as_ref().map_or(0, |a| 4 * a.len())
    }
    pub(crate) fn payload(&self, h: &Head) -> Vec<u8> {
        let w = h.w();
        let mut p = Vec::new();
        p.extend_from_slice(&self.first.to_le_bytes());
        p.extend_from_slice(&self.rows.to_le_bytes());
        p.push(self.mode);
        p.push(self.flags);
        p.extend_from_slice(&self.table_len.to_le_bytes());
        for v in self.anchor.iter().flatten().chain(&self.table) {
            p.extend_from_slice(&v.to_le_bytes());
        }
        if let Some(pr) = &self.pred {
            for c in &pr.cols {
                p.extend_from_slice(c);
            }
            for v in &pr.floats {
                p.extend_from_slice(&v.to_le_bytes());
            }
            p.extend_from_slice(&self.stream());
            return p;
        }
        let put = |p: &mut Vec<u8>, c: &Cell| match *c {
            Cell::F(v) => p.extend_from_slice(&v.to_le_bytes()),
            Cell::I(i) if w == 1 => p.push(i as u8),
            Cell::I(i) => p.extend_from_slice(&i.to_le_bytes()),
            Cell::Drop => {}
        };
        for row in &self.cells {
            if self.mode == 1 {
                let mut mask = vec![0u8; row.len().div_ceil(8)];
                for (j, c) in row.iter().enumerate() {
                    if *c != Cell::Drop {
                        mask[j >> 3] |= 1 << (j & 7);
                    }
                }
                p.extend_from_slice(&mask);
            }
            for c in row {
                assert!(self.mode == 1 || *c != Cell::Drop, "a dense row cannot drop a value");
                put(&mut p, c);
            }
        }
        p
    }
}

/// A chunk as written: the CRC is computed unless overridden.
#[derive(Clone, Debug)]
pub(crate) struct Chunk {
    pub(crate) ty: [u8; 4],
    pub(crate) payload: Vec<u8>,
    /// `length` as written, when it is not the payload length.
    pub(crate) length: Option<u32>,
    pub(crate) crc: Option<u32>,
}

impl Chunk {
    pub(crate) fn new(ty: [u8; 4], payload: Vec<u8>) -> Chunk {
        Chunk { ty, payload, length: None, crc: None }
    }
    pub(crate) fn crc_value(&self) -> u32 {
        crc32(&self.ty, &self.payload)
    }
}

/// CRC-32 (ISO 3309 / PNG) of `ty` followed by `payload`.
pub fn crc32(ty: &[u8], payload: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(ty);
    h.update(payload);
    h.finalize()
}

/// A file: the signature, chunks, and bytes after them.
#[derive(Clone, Debug)]
pub(crate) struct File {
    pub(crate) signature: Vec<u8>,
    pub(crate) chunks: Vec<Chunk>,
    pub(crate) trailing: Vec<u8>,
}

impl File {
    pub(crate) fn bytes(&self) -> Vec<u8> {
        let mut out = self.signature.clone();
        for c in &self.chunks {
            out.extend_from_slice(&c.length.unwrap_or(c.payload.len() as u32).to_le_bytes());
            out.extend_from_slice(&c.ty);
            out.extend_from_slice(&c.payload);
            out.extend_from_slice(&c.crc.unwrap_or_else(|| c.crc_value()).to_le_bytes());
        }
        out.extend_from_slice(&self.trailing);
        out
    }
    /// Absolute offset of chunk `i` (its `length` field).
    pub(crate) fn at(&self, i: usize) -> u64 {
        (self.signature.len() + self.chunks[..i].iter().map(|c| 12 + c.payload.len()).sum::<usize>()) as u64
    }
    /// Absolute offset of chunk `i`'s payload.
    pub(crate) fn payload_at(&self, i: usize) -> u64 {
        self.at(i) + 8
    }
    pub(crate) fn crc_at(&self, i: usize) -> u64 {
        self.payload_at(i) + self.chunks[i].payload.len() as u64
    }
    pub(crate) fn end(&self) -> u64 {
        self.at(self.chunks.len())
    }
}

/// A clip: header, optional skel payload and segments (valid unless a vector
/// edits it).
#[derive(Clone, Debug)]
pub(crate) struct Clip {
    pub(crate) head: Head,
    pub(crate) skel: Option<Vec<u8>>,
    pub(crate) segs: Vec<Seg>,
}

impl Clip {
    pub(crate) fn file(&self) -> File {
        let mut chunks = vec![Chunk::new(HEAD, self.head.payload())];
        if let Some(s) = &self.skel {
            chunks.push(Chunk::new(SKEL, s.clone()));
        }
        for s in &self.segs {
            chunks.push(Chunk::new(SEGM, s.payload(&self.head)));
        }
        chunks.push(Chunk::new(DONE, Vec::new()));
        File { signature: SIGNATURE.to_vec(), chunks, trailing: Vec::new() }
    }

    /// Spec 7.1 (and 5.3.2 for predictive segments), literally: the expected output,
    /// or the index of the first segment whose pose is not finite after its last row
    /// (for a [`Decoder::Prefix`] mistake, also the first segment whose stream it
    /// rejects).
    pub(crate) fn frames(&self) -> Result<Vec<f32>, usize> {
        self.frames_as(Decoder::Conforming)
    }

    /// The output of a conforming decoder, or of one of the [`Decoder`] mistakes
    /// (so a vector can assert that it tells them apart).
    pub(crate) fn frames_as(&self, dec: Decoder) -> Result<Vec<f32>, usize> {
        let h = &self.head;
        let mut pose = h.pose.clone();
        let mut out = pose.clone();
        // The pose before the previous row, for the decoder that carries P2 over.
        let mut before_prev = pose.clone();
        for (s, seg) in self.segs.iter().enumerate() {
            if let Some(a) = &seg.anchor {
                for (j, &c) in h.order.iter().enumerate() {
                    pose[c as usize] = a[j];
                }
                before_prev = pose.clone();
            }
            let mut frames = Vec::new();
            if let Some(pr) = &seg.pred {
                let f = h.fdf as usize;
                let c = h.m() - f;
                let rows = seg.rows as usize;
                let q = match (seg.mode, dec) {
                    (3, Decoder::Prefix(how)) => match prefix::decode_as(&pr.cols, rows, &seg.stream(), how) {
                        Ok((q, _)) => q,
                        Err(_) => return Err(s),
                    },
                    (3, _) => {
                        let q = prefix::decode(&pr.cols, rows, &seg.stream()).expect("a prefix-coded segment of a valid clip decodes");
                        assert_eq!(q, pr.q, "the generator's prefix coder round-trips");
                        q
                    }
                    _ => {
                        let q = rans::decode(&pr.cols, rows, &seg.stream()).expect("a predictive segment of a valid clip decodes");
                        assert_eq!(q, pr.q, "the generator's rANS coder round-trips");
                        q
                    }
                };
                // P2 := P1 at the segment's first row (spec 5.3.2).
                let mut p2: Vec<f32> =
                    h.order[f..].iter().map(|&k| if dec == Decoder::CarriesP2 { before_prev[k as usize] } else { pose[k as usize] }).collect();
                for r in 0..seg.rows as usize {
                    before_prev = pose.clone();
                    for j in 0..f {
                        pose[h.order[j] as usize] += pr.floats[r * f + j];
                    }
                    #[allow(clippy::needless_range_loop)] // predicted column j: its coding, its pose two rows back, its source DOF
                    for j in 0..c {
                        let k = h.order[f + j] as usize;
                        let [code, predictor, _] = pr.cols[j];
                        let (p1, s) = (pose[k], rans::step(code));
                        let p = match (predictor, dec) {
                            (0, _) => p1,
                            (1, _) => p1 + (p1 - p2[j]) * 0.5,
                            (2, Decoder::Reassociates) => (p1 + p1) - p2[j],
                            (2, _) => p1 + (p1 - p2[j]),
                            _ => unreachable!("predictor {predictor} in a valid clip"),
                        };
                        p2[j] = p1;
                        let qf = q[r * c + j] as f32;
                        pose[k] = if dec == Decoder::Fused { qf.mul_add(s, p) } else { p + qf * s };
                    }
                    frames.extend_from_slice(&pose);
                }
            } else {
                for row in &seg.cells {
                    before_prev = pose.clone();
                    for (j, cell) in row.iter().enumerate() {
                        let v = match *cell {
                            Cell::Drop => continue,
                            Cell::F(v) => v,
                            Cell::I(i) => seg.table[i as usize],
                        };
                        let c = h.order[j] as usize;
                        pose[c] += v;
                    }
                    frames.extend_from_slice(&pose);
                }
            }
            if h.order.iter().any(|&c| !pose[c as usize].is_finite()) {
                return Err(s);
            }
            out.extend_from_slice(&frames);
        }
        Ok(out)
    }

    /// The pose before segment `s` (what an anchor SHOULD hold), coded columns.
    pub(crate) fn pose_before(&self, s: usize) -> Vec<f32> {
        let mut c = self.clone();
        c.segs.truncate(s);
        let frames = c.frames().expect("finite");
        let m = self.head.src as usize;
        let last = &frames[frames.len() - m..];
        self.head.order.iter().map(|&k| last[k as usize]).collect()
    }
}

/// A decoder [`Clip::frames_as`] imitates: the conforming one, or one that makes a
/// mistake a mode-2 vector is built to catch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Decoder {
    Conforming,
    /// Computes `p + q * s` with a fused multiply-add (R-PRED-5 forbids it).
    Fused,
    /// Computes the slope prediction as `(P1 + P1) - P2` (not in the order given).
    Reassociates,
    /// Keeps `P2` from the previous segment instead of `P2 = P1` at a segment's first row.
    CarriesP2,
    /// Reads mode-3 streams with one of the mistakes of [`prefix::Reader`].
    Prefix(prefix::Reader),
}
