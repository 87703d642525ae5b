//! Compact files (SIB 1.5, spec 14) stated once more, and their vectors
//! (`v-compact-*`, `x-CODE-compact-*`).
//!
//! The generator's own compact writer, from the rules of the container (not the
//! format crate's `sibap::compact::write`): a compact file is written as a list of
//! named [`Part`]s (the magic, `form`, each header varint, each gap, each
//! `column_order` entry, each initial value, and per segment its `length`,
//! `mode_flags`, `table_len` and body), so that an invalid vector edits one part and
//! states its expected offset as the sum of the parts before it. The segment bodies
//! are the generator's own SIB `SEGM` payloads ([`Seg::payload`]) from offset 12 on.
//!
//! Expected results come from the rules, not from a decoder:
//! - valid vectors decode to the frames of the clip they stand for, computed by the
//!   generator's literal spec 7.1 ([`Clip::frames`]);
//! - an invalid vector's code and offset follow from the compact layer's rules
//!   (magic, length, CRC, varints, form, gap lists, segment lengths, `table_len`,
//!   trailing bytes), or, for a fault that the expansion's SIB decoder finds, from the
//!   SIB rule (spec 4.1, 5, 5.3.6, 5.4.5) and the offset map: a byte copied from the
//!   compact file reports at that byte, the end of a copied segment body at the
//!   segment's end, and a made byte at the compact field it was made from (a `HEAD`
//!   field at its varint, a `SEGM` chunk's offset, `first_frame` and `row_count` at
//!   the segment's first byte, `mode` and `flags` at `mode_flags`);
//! - the frames output before the error: none for a fault of the header or the
//!   expansion's `HEAD` (frame 0 is output once `HEAD` is accepted, as for SIB files),
//!   else frame 0 and the rows of every segment before the faulty one.

use crate::builder::{mask_of, Builder};
use crate::clips::{base, dense, gen_pred, gen_segments, head_basic, in_mode_3, pose, pred_cols, pred_head, sparse, Plan, PredPlan};
use crate::writer::{Cell, Clip, Head, Pred, Seg};
use crate::{prefix, rans, Expect, Vector};
use sibap::ErrorCode;

/// The first four bytes of a compact file: SIB's first three and `c`.
pub(crate) const MAGIC: [u8; 4] = [0x8A, b'S', b'I', b'c'];
const FORM_BAP: u8 = 0x01;
const FORM_DOF_LIST: u8 = 0x02;
const FORM_ORDER_LISTED: u8 = 0x04;
const FORM_POSE_SHIFT: u8 = 3;
const FORM_INDEXED: u8 = 0x20;
const FORM_RATE_DEN: u8 = 0x40;
const FORM_RESERVED: u8 = 0x80;

/// Does `bytes` begin with the compact magic (a reader of both containers reads it
/// as compact)?
pub(crate) fn is_compact(bytes: &[u8]) -> bool {
    bytes.starts_with(&MAGIC)
}

/// `v` as an unsigned LEB128 varint in its shortest form: 7 bits a byte, the low
/// group first, the high bit set on every byte but the last.
pub(crate) fn uv(mut v: u64) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let low = (v & 0x7F) as u8;
        v >>= 7;
        if v == 0 {
            out.push(low);
            return out;
        }
        out.push(low | 0x80);
    }
}

/// The value of the varint `bytes` (written by [`uv`]).
fn read_uv(bytes: &[u8]) -> u64 {
    bytes.iter().enumerate().map(|(i, &b)| ((b & 0x7F) as u64) << (7 * i)).sum()
}

/// The gaps of increasing indices `ks`: the first index, then each index minus the
/// previous one minus 1.
fn gaps(ks: &[usize]) -> Vec<u64> {
    ks.iter().enumerate().map(|(i, &k)| if i == 0 { k as u64 } else { (k - ks[i - 1] - 1) as u64 }).collect()
}

// ---------------------------------------------------------------------------------
// The file as named parts

/// One field of a compact file, as written.
#[derive(Clone, Debug)]
pub(crate) struct Part {
    pub(crate) name: String,
    pub(crate) bytes: Vec<u8>,
}

/// A compact file: its parts, then the CRC-32 of every byte before it (little-endian),
/// computed unless overridden.
#[derive(Clone, Debug)]
pub(crate) struct CFile {
    pub(crate) parts: Vec<Part>,
    pub(crate) crc: Option<u32>,
    /// The rows of each segment (`row_count` of the SIB segment it stands for).
    pub(crate) rows: Vec<u32>,
}

impl CFile {
    fn from_parts(parts: &[(&str, Vec<u8>)]) -> CFile {
        CFile { parts: parts.iter().map(|(n, b)| Part { name: n.to_string(), bytes: b.clone() }).collect(), crc: None, rows: Vec::new() }
    }
    fn index(&self, name: &str) -> usize {
        self.parts.iter().position(|p| p.name == name).unwrap_or_else(|| panic!("no part {name:?}"))
    }
    pub(crate) fn has(&self, name: &str) -> bool {
        self.parts.iter().any(|p| p.name == name)
    }
    /// Offset of part `name`'s first byte.
    pub(crate) fn at(&self, name: &str) -> u64 {
        self.parts[..self.index(name)].iter().map(|p| p.bytes.len() as u64).sum()
    }
    /// `end`: the offset of the CRC (the length of the parts).
    pub(crate) fn end(&self) -> u64 {
        self.parts.iter().map(|p| p.bytes.len() as u64).sum()
    }
    pub(crate) fn get(&self, name: &str) -> &[u8] {
        &self.parts[self.index(name)].bytes
    }
    pub(crate) fn get_mut(&mut self, name: &str) -> &mut Vec<u8> {
        let i = self.index(name);
        &mut self.parts[i].bytes
    }
    pub(crate) fn set(&mut self, name: &str, bytes: Vec<u8>) {
        *self.get_mut(name) = bytes;
    }
    pub(crate) fn remove(&mut self, name: &str) {
        let i = self.index(name);
        self.parts.remove(i);
    }
    /// Drop every part after `name`.
    pub(crate) fn cut_after(&mut self, name: &str) {
        let i = self.index(name);
        self.parts.truncate(i + 1);
    }
    pub(crate) fn push(&mut self, name: &str, bytes: Vec<u8>) {
        self.parts.push(Part { name: name.into(), bytes });
    }
    /// The bytes before the CRC.
    pub(crate) fn body(&self) -> Vec<u8> {
        self.parts.iter().flat_map(|p| p.bytes.iter().copied()).collect()
    }
    pub(crate) fn crc_value(&self) -> u32 {
        crc32fast::hash(&self.body())
    }
    pub(crate) fn bytes(&self) -> Vec<u8> {
        let mut out = self.body();
        out.extend_from_slice(&self.crc.unwrap_or_else(|| self.crc_value()).to_le_bytes());
        out
    }
    /// Segment `s`'s `length` rewritten to the bytes of its other parts (after an edit).
    pub(crate) fn relength(&mut self, s: usize) {
        let name = format!("seg{s} length");
        let prefix = format!("seg{s} ");
        let len: usize = self.parts.iter().filter(|p| p.name.starts_with(&prefix) && p.name != name).map(|p| p.bytes.len()).sum();
        self.set(&name, uv(len as u64));
    }
    /// The first byte of segment `s` (`s0`: its `length`, or for the last segment its
    /// `mode_flags`).
    pub(crate) fn s0(&self, s: usize) -> u64 {
        let prefix = format!("seg{s} ");
        let i = self.parts.iter().position(|p| p.name.starts_with(&prefix)).expect("segment s");
        self.parts[..i].iter().map(|p| p.bytes.len() as u64).sum()
    }
    /// The end of segment `s` (the next segment's first byte, or `end`).
    pub(crate) fn seg_end(&self, s: usize) -> u64 {
        let prefix = format!("seg{s} ");
        let i = self.parts.iter().rposition(|p| p.name.starts_with(&prefix)).expect("segment s");
        self.parts[..=i].iter().map(|p| p.bytes.len() as u64).sum()
    }
    /// Frames a decoder has output when segment `s` fails: frame 0 and the rows of the
    /// segments before `s`.
    pub(crate) fn frames_before(&self, s: usize) -> u32 {
        1 + self.rows[..s].iter().sum::<u32>()
    }
}

// ---------------------------------------------------------------------------------
// What a compact file stands for, and the forms it is written in

/// One segment of the SIB file a compact file stands for: `mode`, `flags`,
/// `table_len`, its rows and its `SEGM` payload from offset 12 on.
#[derive(Clone, Debug)]
pub(crate) struct SegBody {
    pub(crate) mode: u8,
    pub(crate) flags: u8,
    pub(crate) table_len: u32,
    pub(crate) rows: u32,
    pub(crate) body: Vec<u8>,
}

/// The SIB 1.x file a compact file stands for: its header fields (the column order
/// and the full initial pose) and its segments.
#[derive(Clone, Debug)]
pub(crate) struct Source {
    pub(crate) bap: bool,
    pub(crate) bits: u8,
    pub(crate) num: u32,
    pub(crate) den: u32,
    pub(crate) n: u32,
    pub(crate) src: u16,
    pub(crate) fdf: u16,
    pub(crate) nd: u16,
    pub(crate) order: Vec<u16>,
    pub(crate) pose: Vec<f32>,
    pub(crate) segs: Vec<SegBody>,
}

impl Source {
    /// The clip as the generator's SIB writer writes it (header fields, and each
    /// segment's payload after its first 12 bytes).
    pub(crate) fn of_clip(clip: &Clip) -> Source {
        let h = &clip.head;
        assert!(h.profile & 0x3F <= 1, "profile 0 or 1");
        let segs = clip
            .segs
            .iter()
            .enumerate()
            .map(|(s, seg)| {
                let p = seg.payload(h);
                let first = 1 + s as u32 * h.nd as u32;
                assert_eq!(u32::from_le_bytes(p[0..4].try_into().unwrap()), first, "first_frame is implied");
                assert_eq!(u16::from_le_bytes([p[4], p[5]]) as u32, (h.nd as u32).min(h.n - first), "row_count is implied");
                SegBody { mode: p[6], flags: p[7], table_len: u32::from_le_bytes(p[8..12].try_into().unwrap()), rows: seg.rows as u32, body: p[12..].to_vec() }
            })
            .collect();
        Source {
            bap: h.profile & 0x3F == 1,
            bits: h.bits,
            num: h.num,
            den: h.den,
            n: h.n,
            src: h.src,
            fdf: h.fdf,
            nd: h.nd,
            order: h.order.clone(),
            pose: h.pose.clone(),
            segs,
        }
    }

    /// The source DOFs whose initial value is not `+0.0` (what a smallest pose form
    /// stores).
    fn nonzero(&self) -> Vec<usize> {
        (0..self.src as usize).filter(|&k| self.pose[k].to_bits() != 0).collect()
    }
}

/// How the pose is written (`form` bits 3-4).
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Pose {
    /// 0: all `M` values.
    All,
    /// 1: `pose_mask` and the values of these DOFs.
    Mask(Vec<usize>),
    /// 2: `p`, a gap list and the values of these DOFs.
    List(Vec<usize>),
}

/// The choices a writer makes (the `form` byte but `BAP`, which the profile decides).
#[derive(Clone, Debug)]
pub(crate) struct Form {
    pub(crate) dof_list: bool,
    pub(crate) order_listed: bool,
    pub(crate) pose: Pose,
    pub(crate) indexed: bool,
    pub(crate) rate_den: bool,
}

impl Form {
    /// Every bit clear: a `dof_mask`, sorted columns, the whole pose, implied
    /// `index_bits`, `fdf` and `rate_den`.
    pub(crate) fn plain() -> Form {
        Form { dof_list: false, order_listed: false, pose: Pose::All, indexed: false, rate_den: false }
    }
    /// The smallest form of `src` (each optional field written only when it differs
    /// from the implied value, the list where it is shorter than the mask, and the
    /// pose form of fewest bytes, ties to the lower form).
    pub(crate) fn smallest(src: &Source) -> Form {
        let big_m = src.src as usize;
        let mask_len = big_m.div_ceil(8);
        let list_len = |ks: &[usize]| uv(ks.len() as u64).len() + gaps(ks).iter().map(|&g| uv(g).len()).sum::<usize>();
        let mut coded: Vec<usize> = src.order.iter().map(|&k| k as usize).collect();
        coded.sort_unstable();
        let stored = src.nonzero();
        let sizes = [4 * big_m, mask_len + 4 * stored.len(), list_len(&stored) + 4 * stored.len()];
        let pose = match (0..3).min_by_key(|&i| (sizes[i], i)).expect("three forms") {
            0 => Pose::All,
            1 => Pose::Mask(stored),
            _ => Pose::List(stored),
        };
        Form {
            dof_list: list_len(&coded) < mask_len,
            order_listed: !src.order.windows(2).all(|w| w[0] < w[1]),
            pose,
            indexed: (src.bits, src.fdf) != (8, 0),
            rate_den: src.den != 1,
        }
    }
    fn pose_form(&self) -> u8 {
        match self.pose {
            Pose::All => 0,
            Pose::Mask(_) => 1,
            Pose::List(_) => 2,
        }
    }
}

/// The compact file of `src` in `form`. Every field the form leaves out must have its
/// implied value, and a DOF whose initial value is not stored must be `+0.0` (the
/// value a reader gives it).
pub(crate) fn write(src: &Source, form: &Form) -> CFile {
    let big_m = src.src as usize;
    if !form.indexed {
        assert_eq!((src.bits, src.fdf), (8, 0), "index_bits 8 and fdf 0 are implied without INDEXED");
    }
    if !form.rate_den {
        assert_eq!(src.den, 1, "rate_den 1 is implied without RATE_DEN");
    }
    let sorted = src.order.windows(2).all(|w| w[0] < w[1]);
    assert!(form.order_listed || sorted, "without ORDER_LISTED the column order is the coded DOFs in increasing order");
    let form_byte = (src.bap as u8 * FORM_BAP)
        | (form.dof_list as u8 * FORM_DOF_LIST)
        | (form.order_listed as u8 * FORM_ORDER_LISTED)
        | (form.pose_form() << FORM_POSE_SHIFT)
        | (form.indexed as u8 * FORM_INDEXED)
        | (form.rate_den as u8 * FORM_RATE_DEN);
    let mut f = CFile::from_parts(&[("magic", MAGIC.to_vec()), ("form", vec![form_byte])]);
    if form.indexed {
        f.push("index_bits", uv(src.bits as u64));
    }
    f.push("rate_num", uv(src.num as u64));
    if form.rate_den {
        f.push("rate_den", uv(src.den as u64));
    }
    f.push("frame_count", uv(src.n as u64));
    f.push("source_dofs", uv(big_m as u64));
    if form.dof_list {
        f.push("coded_dofs", uv(src.order.len() as u64));
    }
    if form.indexed {
        f.push("fdf", uv(src.fdf as u64));
    }
    f.push("segment_frames", uv(src.nd as u64));
    let mut coded: Vec<usize> = src.order.iter().map(|&k| k as usize).collect();
    coded.sort_unstable();
    if form.dof_list {
        for (i, g) in gaps(&coded).into_iter().enumerate() {
            f.push(&format!("dof {i}"), uv(g));
        }
    } else {
        f.push("dof_mask", mask_of(big_m, &coded));
    }
    if form.order_listed {
        for (j, &k) in src.order.iter().enumerate() {
            f.push(&format!("order {j}"), uv(k as u64));
        }
    }
    let stored: Vec<usize> = match &form.pose {
        Pose::All => (0..big_m).collect(),
        Pose::Mask(ks) => {
            f.push("pose_mask", mask_of(big_m, ks));
            ks.clone()
        }
        Pose::List(ks) => {
            f.push("p", uv(ks.len() as u64));
            for (i, g) in gaps(ks).into_iter().enumerate() {
                f.push(&format!("pose dof {i}"), uv(g));
            }
            ks.clone()
        }
    };
    for k in (0..big_m).filter(|k| !stored.contains(k)) {
        assert_eq!(src.pose[k].to_bits(), 0, "DOF {k}'s initial value is not stored, so it must be +0.0");
    }
    for &k in &stored {
        f.push(&format!("value {k}"), src.pose[k].to_le_bytes().to_vec());
    }
    let count = if src.n >= 2 && src.nd >= 1 { (src.n as usize - 1).div_ceil(src.nd as usize) } else { 0 };
    assert_eq!(src.segs.len(), count, "ceil((n - 1) / n_d) segments");
    for (s, seg) in src.segs.iter().enumerate() {
        assert!(seg.mode < 16 && seg.flags < 16, "mode and flags fit mode_flags");
        let len = 1 + if seg.mode <= 1 { uv(seg.table_len as u64).len() } else { 0 } + seg.body.len();
        if s + 1 != count {
            f.push(&format!("seg{s} length"), uv(len as u64));
        }
        f.push(&format!("seg{s} mode_flags"), vec![seg.mode | seg.flags << 4]);
        if seg.mode <= 1 {
            f.push(&format!("seg{s} table_len"), uv(seg.table_len as u64));
        } else {
            assert_eq!(seg.table_len, 0, "modes 2 and 3 have no table");
        }
        f.push(&format!("seg{s} body"), seg.body.clone());
        f.rows.push(seg.rows);
    }
    f
}

/// The compact file of `clip` in `form`.
pub(crate) fn write_clip(clip: &Clip, form: &Form) -> CFile {
    write(&Source::of_clip(clip), form)
}

/// The DOFs whose initial value a masked header stores.
fn stored_of(h: &Head) -> Vec<usize> {
    let pm = h.pose_mask.as_ref().expect("a masked header");
    (0..h.src as usize).filter(|&k| (pm[k >> 3] >> (k & 7)) & 1 == 1).collect()
}

// ---------------------------------------------------------------------------------
// The SIB file of an encoder, read back (for the corpus vector)

fn u16_at(p: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([p[at], p[at + 1]])
}

fn u32_at(p: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(p[at..at + 4].try_into().expect("4 bytes"))
}

impl Source {
    /// A valid SIB 1.x file read back by the generator (spec 3, 4 and 5's layout; no
    /// check: the file is the reference encoder's). `skel` and ancillary chunks are
    /// left out: a compact file has none, and they change no frame.
    pub(crate) fn of_sib(sib: &[u8]) -> Source {
        assert_eq!(sib[..8], sibap::format::SIGNATURE, "a SIB file");
        let mut at = 8;
        let mut head: Option<Source> = None;
        while at + 12 <= sib.len() {
            let len = u32_at(sib, at) as usize;
            let ty = &sib[at + 4..at + 8];
            let p = &sib[at + 8..at + 8 + len];
            at += 12 + len;
            match ty {
                b"HEAD" => {
                    let (profile, bits) = (p[2], p[3]);
                    let big_m = u16_at(p, 16) as usize;
                    let m = u16_at(p, 18) as usize;
                    let mask = &p[24..24 + big_m.div_ceil(8)];
                    let mut o = 24 + mask.len();
                    let set = |mask: &[u8]| -> Vec<usize> { (0..big_m).filter(|&k| (mask[k >> 3] >> (k & 7)) & 1 == 1).collect() };
                    let order: Vec<u16> = if profile & 0x40 != 0 {
                        set(mask).into_iter().map(|k| k as u16).collect()
                    } else {
                        let order = (0..m).map(|j| u16_at(p, o + 2 * j)).collect();
                        o += 2 * m;
                        order
                    };
                    let mut pose = vec![0.0f32; big_m];
                    if profile & 0x80 != 0 {
                        let pm = &p[o..o + big_m.div_ceil(8)];
                        o += pm.len();
                        for (i, k) in set(pm).into_iter().enumerate() {
                            pose[k] = f32::from_bits(u32_at(p, o + 4 * i));
                        }
                    } else {
                        for (k, v) in pose.iter_mut().enumerate() {
                            *v = f32::from_bits(u32_at(p, o + 4 * k));
                        }
                    }
                    head = Some(Source {
                        bap: profile & 0x3F == 1,
                        bits,
                        num: u32_at(p, 4),
                        den: u32_at(p, 8),
                        n: u32_at(p, 12),
                        src: big_m as u16,
                        fdf: u16_at(p, 20),
                        nd: u16_at(p, 22),
                        order,
                        pose,
                        segs: Vec::new(),
                    });
                }
                b"SEGM" => {
                    let h = head.as_mut().expect("HEAD first");
                    h.segs.push(SegBody { mode: p[6], flags: p[7], table_len: u32_at(p, 8), rows: u16_at(p, 4) as u32, body: p[12..].to_vec() });
                }
                _ => {}
            }
        }
        head.expect("a HEAD chunk")
    }

    /// Each mode-2 segment recoded in mode 3 where that is smaller (the same
    /// columns, floats and residuals, so the same frames: spec 5.4), by the
    /// generator's rANS decoder and prefix coder. Returns how many were recoded.
    pub(crate) fn smallest_streams(&mut self) -> usize {
        let (m, f) = (self.order.len(), self.fdf as usize);
        let c = m - f;
        let mut recoded = 0;
        for seg in self.segs.iter_mut().filter(|s| s.mode == 2) {
            let r = seg.rows as usize;
            let cols_at = if seg.flags & 1 == 1 { 4 * m } else { 0 };
            let stream_at = cols_at + 3 * c + 4 * r * f;
            let cols: Vec<[u8; 3]> = seg.body[cols_at..cols_at + 3 * c].chunks_exact(3).map(|x| [x[0], x[1], x[2]]).collect();
            let q = rans::decode(&cols, r, &seg.body[stream_at..]).expect("the encoder's mode-2 stream decodes");
            let pfx = prefix::encode(&cols, r, &q);
            assert_eq!(prefix::decode(&cols, r, &pfx).as_ref(), Ok(&q), "the generator's prefix coder round-trips");
            if pfx.len() < seg.body.len() - stream_at {
                seg.body.truncate(stream_at);
                seg.body.extend_from_slice(&pfx);
                seg.mode = 3;
                recoded += 1;
            }
        }
        recoded
    }
}

/// The compact vectors made from corpus motions (they need the corpus to be rebuilt,
/// like the other `v-corpus-*` vectors): the BAP gesture `ask` (19 frames, one coded
/// DOF of 33) through the predictive encoder with its default goal, written by the
/// generator in the smallest forms, its segment in mode 3 if that is smaller.
pub(crate) fn corpus_compact(corpus: &std::path::Path) -> Result<Vec<Vector>, String> {
    use sibap_encoder::predictive::{encode_predictive, PredictiveOptions};
    let (name, file) = ("v-compact-corpus-bap-ask", "bap/ask.bap");
    let motion = sibap_motion::load(&corpus.join(file), None, None).map_err(|e| format!("{name}: {e}"))?;
    let frames = motion.values.len() / motion.dof_count();
    let enc = encode_predictive(&motion, &PredictiveOptions::default()).map_err(|e| format!("{name}: encoding {file}: {e}"))?;
    let mut src = Source::of_sib(&enc.bytes);
    let pfx = src.smallest_streams();
    let form = Form::smallest(&src);
    let c = write(&src, &form);
    let bytes = c.bytes();
    let h = &enc.file.header;
    Ok(vec![Vector {
        name: name.into(),
        exercises: format!(
            "all {frames} frames of ask.bap (MPEG-4 BAP, M = {}, m = {}) as a compact file of {} bytes (the encoder's SIB file: {}): profile 1, the smallest forms (form byte 0x{:02X}), segments: {}, recoded from mode 2 to mode 3 where smaller (the same residuals): {pfx}",
            h.source_dofs,
            h.coded_dofs(),
            bytes.len(),
            enc.bytes.len(),
            c.get("form")[0],
            src.segs.len()
        ),
        clauses: crate::builder::clauses(&["R-CMP-4", "R-CMP-12", "R-HEAD-2", "R-HEAD-15", "R-DEC-1"]),
        expect: Expect::Decode { frames: enc.decoded.clone(), frame_count: h.frame_count, source_dofs: h.source_dofs },
        bytes,
        origin: format!("corpus: {file}, frames 0..{frames}, predictive encoder (default goal), written compact by the generator (smallest forms, mode 3 where smaller)"),
    }])
}

// ---------------------------------------------------------------------------------
// The clips of the vectors

/// Dense, b = 8, F = 0: [`base`] (25 frames, M = m = 6, three segments of 8 rows).
fn clip_dense() -> Clip {
    base()
}

fn clip_sparse() -> Clip {
    let head = head_basic(25, 6, 0, 8, 8);
    let segs = gen_segments(&head, 201, |_| sparse(8));
    Clip { head, skel: None, segs }
}

/// Mode 2: 17 frames, M = m = 5, two segments of 8 rows, every predictor.
fn clip_mode2() -> Clip {
    let head = pred_head(17, 5, (0..5).collect(), 0, 8, 0xC0);
    let segs = gen_pred(&head, 202, &[], |s| Some(PredPlan { anchor: false, cols: pred_cols(5, s) }));
    Clip { head, skel: None, segs }
}

/// Mode 3: the same shape with other residuals.
fn clip_mode3() -> Clip {
    let head = pred_head(17, 5, (0..5).collect(), 0, 8, 0xC1);
    let segs = gen_pred(&head, 203, &[], |s| Some(PredPlan { anchor: false, cols: pred_cols(5, s + 1) }));
    in_mode_3(Clip { head, skel: None, segs })
}

fn clip_order_listed() -> Clip {
    let head = Head::new(0, 8, 17, 6, vec![3, 0, 5, 1, 4, 2], 0, 8, pose(6, 204));
    let segs = gen_segments(&head, 204, |_| dense(12));
    Clip { head, skel: None, segs }
}

/// b = 12 (two-byte indices) and F = 2.
fn clip_indexed() -> Clip {
    let head = Head::new(0, 12, 17, 6, (0..6).collect(), 2, 8, pose(6, 205));
    let segs = gen_segments(&head, 205, |_| dense(20));
    Clip { head, skel: None, segs }
}

/// M = 12, initial values stored for DOFs 1, 4, 5 and 11.
fn clip_pose_mask() -> Clip {
    let head = Head::new(0, 8, 17, 12, (0..12).collect(), 0, 8, pose(12, 206)).masked(mask_of(12, &[1, 4, 5, 11]));
    let segs = gen_segments(&head, 206, |_| dense(10));
    Clip { head, skel: None, segs }
}

/// M = 30, m = 5, initial values stored for DOFs 2, 10 and 29.
fn clip_pose_list() -> Clip {
    let head = Head::new(0, 8, 17, 30, vec![0, 1, 2, 10, 29], 0, 8, pose(30, 207)).masked(mask_of(30, &[2, 10, 29]));
    let segs = gen_segments(&head, 207, |_| dense(10));
    Clip { head, skel: None, segs }
}

/// M = 20, m = 3 (DOFs 2, 9, 17).
fn clip_dof_list() -> Clip {
    let head = Head::new(0, 8, 17, 20, vec![2, 9, 17], 0, 8, pose(20, 208));
    let segs = gen_segments(&head, 208, |_| dense(8));
    Clip { head, skel: None, segs }
}

fn clip_one_frame() -> Clip {
    Clip { head: head_basic(1, 5, 0, 1, 8), skel: None, segs: Vec::new() }
}

// ---------------------------------------------------------------------------------
// Valid vectors

fn valid(b: &mut Builder, name: &str, exercises: &str, cl: &[&str], clip: &Clip, form: &Form) -> CFile {
    let c = write_clip(clip, form);
    let frames = clip.frames().expect("a valid clip");
    b.valid_bytes(name, exercises, cl, c.bytes(), frames, clip.head.n, clip.head.src);
    c
}

pub(crate) fn valid_compact(b: &mut Builder) {
    let plain = Form::plain();
    let c = valid(
        b,
        "v-compact-dense",
        "a compact file with every form bit clear (dof_mask, sorted columns, all M initial values, index_bits 8, fdf 0 and rate_den 1 implied): 25 frames, M = m = 6, three dense segments of 8 rows",
        &["R-CMP-1", "R-CMP-2", "R-CMP-3", "R-CMP-5", "R-CMP-8", "R-CMP-9", "R-CMP-12", "R-SEG-10", "R-DEC-1"],
        &clip_dense(),
        &plain,
    );
    assert_eq!(c.get("form"), [0]);
    valid(
        b,
        "v-compact-sparse",
        "sparse (mode 1) segments in a compact file: mode_flags 0x01, then table_len",
        &["R-CMP-10", "R-CMP-12", "R-SEG-12"],
        &clip_sparse(),
        &plain,
    );
    valid(
        b,
        "v-compact-mode2",
        "predictive (mode 2, rANS) segments in a compact file: mode_flags 0x02, no table_len, the body from the column block on",
        &["R-CMP-12", "R-PRED-1", "R-PRED-5", "R-PRED-8"],
        &clip_mode2(),
        &plain,
    );
    valid(
        b,
        "v-compact-mode3",
        "prefix-coded (mode 3) segments in a compact file: mode_flags 0x03, no table_len; the expansion is SIB 1.4",
        &["R-CMP-12", "R-PRED-1", "R-PFX-4"],
        &clip_mode3(),
        &plain,
    );
    {
        let head = head_basic(25, 6, 0, 8, 8);
        let segs = gen_segments(&head, 209, |s| Plan { sparse: s == 2, anchor: s >= 1, table_len: 12, drop: 40 });
        valid(
            b,
            "v-compact-anchor",
            "anchored segments in a compact file: mode_flags 0x10 (dense) and 0x11 (sparse), the anchor's values first in the body",
            &["R-CMP-12", "R-SEG-6"],
            &Clip { head, skel: None, segs },
            &plain,
        );
    }
    {
        let c = valid(
            b,
            "v-compact-one-frame",
            "n = 1: a compact file of the header alone, no segment (the frame is the initial pose)",
            &["R-CMP-11", "R-CMP-12", "R-HEAD-5"],
            &clip_one_frame(),
            &plain,
        );
        assert!(c.rows.is_empty());
    }
    {
        let head = Head::new(1, 8, 13, 40, vec![0, 3, 7, 20, 39], 0, 6, pose(40, 210));
        let segs = gen_segments(&head, 210, |_| dense(8));
        valid(
            b,
            "v-compact-form-bap",
            "form bit 0 (BAP) alone: profile 1, M = 40",
            &["R-CMP-12", "R-HEAD-2", "R-HEAD-6"],
            &Clip { head, skel: None, segs },
            &plain,
        );
    }
    valid(
        b,
        "v-compact-form-dof-list",
        "form bit 1 (DOF_LIST) alone: M = 20, coded_dofs 3 and the gap list 2, 6, 7 (DOFs 2, 9, 17) in place of a dof_mask",
        &["R-CMP-4", "R-CMP-12", "R-HEAD-7"],
        &clip_dof_list(),
        &Form { dof_list: true, ..Form::plain() },
    );
    valid(
        b,
        "v-compact-form-order-listed",
        "form bit 2 (ORDER_LISTED) alone: the column order 3, 0, 5, 1, 4, 2 written as varints (COLUMNS_SORTED clear in the expansion)",
        &["R-CMP-12", "R-HEAD-11"],
        &clip_order_listed(),
        &Form { order_listed: true, ..Form::plain() },
    );
    valid(
        b,
        "v-compact-pose-mask",
        "pose form 1 (form 0x08): a pose_mask of M = 12 bits and the values of DOFs 1, 4, 5, 11; the others are +0.0",
        &["R-CMP-12", "R-HEAD-15"],
        &clip_pose_mask(),
        &Form { pose: Pose::Mask(stored_of(&clip_pose_mask().head)), ..Form::plain() },
    );
    valid(
        b,
        "v-compact-pose-list",
        "pose form 2 (form 0x10): p = 3, the gap list 2, 7, 18 (DOFs 2, 10, 29 of M = 30) and their values; the others are +0.0",
        &["R-CMP-4", "R-CMP-12", "R-HEAD-15"],
        &clip_pose_list(),
        &Form { pose: Pose::List(stored_of(&clip_pose_list().head)), ..Form::plain() },
    );
    valid(
        b,
        "v-compact-form-indexed",
        "form bit 5 (INDEXED) alone: index_bits 12 (two-byte indices) and fdf 2 (two float columns) written",
        &["R-CMP-12", "R-HEAD-3", "R-HEAD-8", "R-SEG-8"],
        &clip_indexed(),
        &Form { indexed: true, ..Form::plain() },
    );
    {
        let mut head = head_basic(17, 4, 0, 8, 8);
        (head.num, head.den) = (30000, 1001);
        let segs = gen_segments(&head, 211, |_| dense(8));
        valid(
            b,
            "v-compact-form-rate-den",
            "form bit 6 (RATE_DEN) alone: rate 30000/1001 (rate_num a 3-byte varint)",
            &["R-CMP-3", "R-CMP-12", "R-HEAD-4"],
            &Clip { head, skel: None, segs },
            &Form { rate_den: true, ..Form::plain() },
        );
    }
    {
        // Every form bit: BAP, DOF_LIST, ORDER_LISTED, pose form 2, INDEXED, RATE_DEN;
        // a dense anchored, a sparse, a mode-2 and an anchored mode-3 segment.
        let mut head = Head::new(1, 10, 30, 50, vec![31, 4, 17, 45, 9], 1, 8, pose(50, 212)).masked(mask_of(50, &[4, 9, 33]));
        (head.num, head.den) = (24000, 1001);
        let table = gen_segments(&head, 212, |s| if s == 0 { Plan { anchor: true, ..dense(10) } } else { sparse(10) });
        let mut segs = gen_pred(&head, 213, &table, |s| (s >= 2).then(|| PredPlan { anchor: s == 3, cols: pred_cols(4, s) }));
        segs[3] = segs[3].clone().into_prefix();
        let clip = Clip { head, skel: None, segs };
        let stored = stored_of(&clip.head);
        let c = valid(
            b,
            "v-compact-form-all",
            "every form bit set (0x77: BAP, DOF_LIST, ORDER_LISTED, pose form 2, INDEXED, RATE_DEN): M = 50, column order 31, 4, 17, 45, 9, b = 10, F = 1, rate 24000/1001; segments of modes 0 (anchored), 1, 2 and 3 (anchored)",
            &["R-CMP-4", "R-CMP-6", "R-CMP-12", "R-HEAD-2", "R-HEAD-11", "R-HEAD-15", "R-SEG-3", "R-SEG-6"],
            &clip,
            &Form { dof_list: true, order_listed: true, pose: Pose::List(stored), indexed: true, rate_den: true },
        );
        assert_eq!(c.get("form"), [0x77]);
    }
    {
        // Several segments, the first over 127 bytes (a 2-byte length), modes 0-3.
        let head = head_basic(40, 8, 0, 12, 8);
        let table = gen_segments(&head, 214, |s| if s == 0 { dense(30) } else { sparse(12) });
        let mut segs = gen_pred(&head, 215, &table, |s| (s >= 2).then(|| PredPlan { anchor: false, cols: pred_cols(8, s) }));
        segs[2] = segs[2].clone().into_prefix();
        let c = valid(
            b,
            "v-compact-segments",
            "four segments of 12, 12, 12 and 3 rows in modes 0, 1, 3 and 2; the first segment's length a 2-byte varint, the last segment without a length",
            &["R-CMP-3", "R-CMP-8", "R-CMP-9", "R-CMP-12", "R-SEG-1", "R-SEG-2", "R-SEG-3"],
            &Clip { head, skel: None, segs },
            &plain,
        );
        assert_eq!(c.get("seg0 length").len(), 2, "a 2-byte segment length");
        assert!(!c.has("seg3 length"));
    }
    {
        let mut head = head_basic(9, 3, 0, 8, 8);
        head.num = u32::MAX;
        let segs = gen_segments(&head, 216, |_| dense(4));
        let c = valid(
            b,
            "v-compact-varint-5-bytes",
            "rate_num 2^32 - 1: the longest varint, 5 bytes (FF FF FF FF 0F)",
            &["R-CMP-3", "R-HEAD-4"],
            &Clip { head, skel: None, segs },
            &plain,
        );
        assert_eq!(c.get("rate_num"), [0xFF, 0xFF, 0xFF, 0xFF, 0x0F]);
    }
    {
        // m = 0: no coded DOF; a mode-0 segment of empty rows, then a mode-2
        // segment without predicted columns: the last segment is 1 byte.
        let head = Head::new(0, 8, 5, 4, vec![], 0, 2, vec![0.25, -1.0, 1.5, 2.0]).masked(mask_of(4, &[2]));
        let segs =
            vec![Seg::new(1, 0, None, vec![], vec![vec![]; 2]), Seg::predictive(3, 2, None, Pred { cols: vec![], floats: vec![], q: vec![], stream: None })];
        let c = valid(
            b,
            "v-compact-no-coded-dofs",
            "m = 0 (DOF_LIST with coded_dofs 0 and no gap), one stored initial value (1.5 for DOF 2); a dense segment of two empty rows, then a 1-byte last segment (mode 2, no predicted column, no stream)",
            &["R-CMP-4", "R-CMP-9", "R-CMP-12", "R-HEAD-7", "R-PRED-4"],
            &Clip { head, skel: None, segs },
            &Form { dof_list: true, pose: Pose::List(vec![2]), ..Form::plain() },
        );
        assert_eq!(c.get("seg1 mode_flags"), [0x02]);
        assert_eq!(c.seg_end(1) - c.s0(1), 1, "a 1-byte last segment");
    }
    {
        // A writer's other choices: INDEXED with the implied 8 and 0, RATE_DEN with
        // 1, DOF_LIST longer than the mask, ORDER_LISTED with an increasing order and
        // the list pose form storing every value (zeros too).
        let clip = clip_dense();
        let all: Vec<usize> = (0..6).collect();
        let f = Form { dof_list: true, order_listed: true, pose: Pose::List(all), indexed: true, rate_den: true };
        valid(
            b,
            "v-compact-form-explicit-defaults",
            "the clip of v-compact-dense in the other forms (0x76): index_bits 8, fdf 0 and rate_den 1 written although implied, a gap list longer than the mask, an increasing column order written out, every initial value listed",
            &["R-CMP-12", "R-HEAD-16"],
            &clip,
            &f,
        );
    }
}

// ---------------------------------------------------------------------------------
// Invalid vectors

/// An invalid compact vector: `c`'s bytes, rejected with `code` at `offset` after
/// `frames` frames.
#[allow(clippy::too_many_arguments)]
fn invalid(b: &mut Builder, name: &str, exercises: &str, cl: &[&str], c: &CFile, code: ErrorCode, offset: u64, frames: u32) {
    let bytes = c.bytes();
    assert!(offset <= bytes.len() as u64, "{name}: the offset lies in the file");
    b.invalid_counted(name, exercises, cl, bytes, code, offset, frames);
}

pub(crate) fn invalid_compact(b: &mut Builder) {
    let plain = Form::plain();
    let dense_clip = clip_dense();
    let d = write_clip(&dense_clip, &plain);
    assert_eq!((d.at("form"), d.at("rate_num"), d.at("dof_mask")), (4, 5, 9), "the layout of the dense file's header");

    // ----- the compact layer: magic, length, CRC ([R-CMP-1], [R-CMP-2], [R-CMP-5])
    {
        let mut c = d.clone();
        c.set("magic", vec![0x8A, b'S', b'I', b'C']);
        assert!(!is_compact(&c.bytes()));
        invalid(
            b,
            "x-sig-compact-magic",
            "v-compact-dense with magic byte 3 'C' (8A 53 49 43, CRC kept right): neither a compact file nor a SIB file, BAD_SIGNATURE at 0",
            &["R-CMP-1", "R-CMP-2", "R-SIG-1"],
            &c,
            ErrorCode::BadSignature,
            0,
            0,
        );
    }
    {
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&crc32fast::hash(&MAGIC).to_le_bytes());
        b.invalid_counted(
            "x-trunc-compact-8-bytes",
            "an 8-byte compact file (the magic and the CRC of the magic, no form): shorter than 9 bytes, TRUNCATED at the length",
            &["R-CMP-5"],
            bytes,
            ErrorCode::Truncated,
            8,
            0,
        );
    }
    b.invalid_counted(
        "x-trunc-compact-magic-only",
        "the 4 bytes of the magic and nothing else: a compact file, but shorter than 9 bytes (TRUNCATED at the length; a 0-3 byte prefix of the magic is TRUNCATED for both readers alike)",
        &["R-CMP-5", "R-CMP-2", "R-CMP-13"],
        MAGIC.to_vec(),
        ErrorCode::Truncated,
        4,
        0,
    );
    {
        let mut c = d.clone();
        c.crc = Some(c.crc_value() ^ 0x0000_0100);
        invalid(
            b,
            "x-crc-compact",
            "v-compact-dense with one bit of its CRC flipped: BAD_CRC at end (length - 4)",
            &["R-CMP-5"],
            &c,
            ErrorCode::BadCrc,
            c.end(),
            0,
        );
    }
    {
        let mut c = d.clone();
        c.crc = Some(d.crc_value());
        c.set("form", vec![0x80]);
        invalid(
            b,
            "x-crc-compact-before-form",
            "form bit 7 set and the CRC of the file before the edit: the CRC is checked before any field (BAD_CRC, not BAD_FIELD at 4)",
            &["R-CMP-5", "R-CMP-6", "R-CMP-13", "R-ORDER-7"],
            &c,
            ErrorCode::BadCrc,
            c.end(),
            0,
        );
    }

    // ----- form, varints, gap lists, header fields at the CRC ([R-CMP-3], [R-CMP-4], [R-CMP-6], [R-CMP-7])
    {
        let mut c = d.clone();
        c.set("form", vec![FORM_RESERVED]);
        invalid(b, "x-field-compact-form-bit-7", "form 0x80: the reserved bit 7 set (CRC right)", &["R-CMP-6"], &c, ErrorCode::BadField, 4, 0);
        let mut c = d.clone();
        c.set("form", vec![3 << FORM_POSE_SHIFT]);
        invalid(b, "x-field-compact-pose-form-3", "form 0x18: pose form 3, which is not defined", &["R-CMP-6"], &c, ErrorCode::BadField, 4, 0);
    }
    {
        let mut c = d.clone();
        c.set("rate_num", vec![0x9E, 0x00]);
        invalid(
            b,
            "x-field-compact-varint-not-shortest",
            "rate_num 30 written 9E 00: a varint longer than its shortest form (a last byte 0 after others)",
            &["R-CMP-3"],
            &c,
            ErrorCode::BadField,
            c.at("rate_num"),
            0,
        );
        let mut c = d.clone();
        c.set("rate_num", vec![0x80, 0x80, 0x80, 0x80, 0x10]);
        invalid(
            b,
            "x-field-compact-varint-2-32",
            "rate_num 80 80 80 80 10 = 2^32: a 5-byte varint above 2^32 - 1",
            &["R-CMP-3"],
            &c,
            ErrorCode::BadField,
            c.at("rate_num"),
            0,
        );
        let mut c = d.clone();
        c.set("frame_count", vec![0x99, 0x80, 0x80, 0x80, 0x80, 0x00]);
        invalid(
            b,
            "x-field-compact-varint-6-bytes",
            "frame_count 25 in 6 bytes (99 80 80 80 80 00): more than 5 bytes, BAD_FIELD at its first byte",
            &["R-CMP-3"],
            &c,
            ErrorCode::BadField,
            c.at("frame_count"),
            0,
        );
        let mut c = d.clone();
        c.set("source_dofs", uv(65536));
        assert_eq!(c.get("source_dofs"), [0x80, 0x80, 0x04]);
        invalid(
            b,
            "x-field-compact-source-dofs-65536",
            "source_dofs 65536 (80 80 04): above the field's bound 65535 (BAD_FIELD at the varint, before any limit)",
            &["R-CMP-3", "R-CMP-13"],
            &c,
            ErrorCode::BadField,
            c.at("source_dofs"),
            0,
        );
    }
    {
        let dl = write_clip(&clip_dof_list(), &Form { dof_list: true, ..Form::plain() });
        assert_eq!((dl.get("dof 1"), dl.get("dof 2")), (&[6u8][..], &[7u8][..]));
        let mut c = dl.clone();
        c.set("dof 2", uv(10));
        invalid(
            b,
            "x-field-compact-dof-list-past-m",
            "DOF_LIST, M = 20: the third gap 10 makes index 9 + 1 + 10 = 20, not below M (BAD_FIELD at that gap)",
            &["R-CMP-4"],
            &c,
            ErrorCode::BadField,
            c.at("dof 2"),
            0,
        );
        let mut c = dl.clone();
        c.set("coded_dofs", uv(21));
        invalid(
            b,
            "x-field-compact-coded-dofs-above-m",
            "DOF_LIST with coded_dofs 21 > M = 20 (BAD_FIELD at the varint)",
            &["R-CMP-3"],
            &c,
            ErrorCode::BadField,
            c.at("coded_dofs"),
            0,
        );
    }
    {
        let c = CFile::from_parts(&[("magic", MAGIC.to_vec()), ("form", vec![0]), ("rate_num", uv(30)), ("frame_count", vec![0x99])]);
        invalid(
            b,
            "x-trunc-compact-varint-at-crc",
            "the header ends inside frame_count (99, more bytes announced) where the CRC begins: TRUNCATED at end",
            &["R-CMP-3", "R-CMP-7"],
            &c,
            ErrorCode::Truncated,
            c.end(),
            0,
        );
        let mut c = d.clone();
        c.cut_after("value 3");
        c.get_mut("value 3").truncate(2);
        invalid(
            b,
            "x-trunc-compact-pose-at-crc",
            "v-compact-dense cut inside its fourth initial value: the pose runs into the CRC, TRUNCATED at end",
            &["R-CMP-7"],
            &c,
            ErrorCode::Truncated,
            c.end(),
            0,
        );
    }

    // ----- segments ([R-CMP-8] to [R-CMP-11])
    {
        let mut c = d.clone();
        c.set("seg0 length", uv(0));
        invalid(b, "x-length-compact-segment-length-0", "the first segment's length 0", &["R-CMP-8"], &c, ErrorCode::BadLength, c.s0(0), c.frames_before(0));
        let mut c = d.clone();
        loop {
            let after = c.at("seg0 mode_flags");
            let v = uv(c.end() - after + 1);
            if v.len() == c.get("seg0 length").len() {
                c.set("seg0 length", v);
                break;
            }
            c.set("seg0 length", v);
        }
        assert_eq!(c.at("seg0 mode_flags") + read_uv(c.get("seg0 length")), c.end() + 1, "one byte past the CRC");
        invalid(
            b,
            "x-length-compact-segment-past-crc",
            "the first segment's length one byte past the CRC",
            &["R-CMP-8"],
            &c,
            ErrorCode::BadLength,
            c.s0(0),
            c.frames_before(0),
        );
        let mut c = d.clone();
        for part in ["seg2 mode_flags", "seg2 table_len", "seg2 body"] {
            c.remove(part);
        }
        invalid(
            b,
            "x-trunc-compact-last-segment-empty",
            "v-compact-dense without its third segment: the second one's length ends at the CRC, so the last segment is empty (TRUNCATED at end, after 17 frames)",
            &["R-CMP-9"],
            &c,
            ErrorCode::Truncated,
            c.end(),
            c.frames_before(2),
        );
        let mut c = d.clone();
        c.cut_after("seg0 body");
        c.push("seg1 length", vec![0x81]);
        invalid(
            b,
            "x-trunc-compact-length-at-crc",
            "the file ends after the first segment and one byte (81) of the second one's length: the varint runs into the CRC, TRUNCATED at end",
            &["R-CMP-3", "R-CMP-8"],
            &c,
            ErrorCode::Truncated,
            c.end(),
            c.frames_before(1),
        );
        let mut c = d.clone();
        c.set("seg0 length", uv(2));
        c.set("seg0 table_len", vec![0x90]);
        invalid(
            b,
            "x-length-compact-table-len-past-segment",
            "the first segment's length 2: mode_flags and one byte (90) of a table_len that runs past the segment (BAD_LENGTH at the segment's first byte)",
            &["R-CMP-10"],
            &c,
            ErrorCode::BadLength,
            c.s0(0),
            c.frames_before(0),
        );
        let mut c = d.clone();
        c.set("seg1 table_len", vec![0x90, 0x00]);
        c.relength(1);
        invalid(
            b,
            "x-field-compact-table-len-not-shortest",
            "the second segment's table_len 16 written 90 00 (not its shortest form)",
            &["R-CMP-3", "R-CMP-10"],
            &c,
            ErrorCode::BadField,
            c.at("seg1 table_len"),
            c.frames_before(1),
        );
    }
    {
        let mut c = write_clip(&clip_one_frame(), &plain);
        c.push("extra", vec![0x00]);
        invalid(
            b,
            "x-trailing-compact-one-frame",
            "n = 1 (no segment) and one byte between the pose and the CRC: TRAILING_DATA at it, after frame 0",
            &["R-CMP-11"],
            &c,
            ErrorCode::TrailingData,
            c.at("extra"),
            1,
        );
    }

    // ----- the expansion's HEAD, at compact offsets ([R-CMP-13] step 5, [R-CMP-14])
    {
        let ix = write_clip(&clip_indexed(), &Form { indexed: true, ..Form::plain() });
        let mut c = ix.clone();
        c.set("index_bits", uv(0));
        invalid(
            b,
            "x-field-compact-index-bits-0",
            "INDEXED with index_bits 0: R-HEAD-3, at the index_bits varint",
            &["R-CMP-14", "R-HEAD-3"],
            &c,
            ErrorCode::BadField,
            c.at("index_bits"),
            0,
        );
        let mut c = ix.clone();
        c.set("fdf", uv(7));
        invalid(
            b,
            "x-field-compact-fdf-above-m",
            "INDEXED with fdf 7 > m = 6: R-HEAD-8, at the fdf varint",
            &["R-CMP-14", "R-HEAD-8"],
            &c,
            ErrorCode::BadField,
            c.at("fdf"),
            0,
        );
    }
    {
        let mut c = d.clone();
        c.set("segment_frames", uv(0));
        invalid(
            b,
            "x-field-compact-segment-frames-0",
            "segment_frames 0 (the segment bytes kept): R-HEAD-9 at the varint, checked when the header is read, before the segments",
            &["R-CMP-13", "R-CMP-14", "R-HEAD-9"],
            &c,
            ErrorCode::BadField,
            c.at("segment_frames"),
            0,
        );
        let mut c = d.clone();
        c.set("dof_mask", vec![0x7F]);
        invalid(
            b,
            "x-mask-compact-dof-mask-padding",
            "dof_mask 7F for M = 6: padding bit 6 set (R-HEAD-10 at the mask, copied into the expansion)",
            &["R-CMP-14", "R-HEAD-10"],
            &c,
            ErrorCode::BadDofMask,
            c.at("dof_mask"),
            0,
        );
    }
    {
        let mut c = write_clip(&clip_one_frame(), &plain);
        c.set("frame_count", uv((1 << 24) + 1));
        invalid(
            b,
            "x-limit-compact-frames",
            "frame_count 2^24 + 1 (no segment written): over max_frames, LIMIT_EXCEEDED at the frame_count varint",
            &["R-CMP-13", "R-CMP-14", "R-LIMIT-1"],
            &c,
            ErrorCode::LimitExceeded,
            c.at("frame_count"),
            0,
        );
        let src = Source { bap: false, bits: 8, num: 30, den: 1, n: 1, src: 1025, fdf: 0, nd: 1, order: vec![], pose: vec![0.0; 1025], segs: vec![] };
        let c = write(&src, &Form { dof_list: true, pose: Pose::List(vec![]), ..Form::plain() });
        invalid(
            b,
            "x-limit-compact-source-dofs",
            "source_dofs 1025 with no coded DOF and no stored value (a 12-byte header): over max_source_dofs, LIMIT_EXCEEDED at the source_dofs varint",
            &["R-CMP-14", "R-LIMIT-1"],
            &c,
            ErrorCode::LimitExceeded,
            c.at("source_dofs"),
            0,
        );
    }
    {
        let mut c = write_clip(&clip_pose_list(), &Form { pose: Pose::List(stored_of(&clip_pose_list().head)), ..Form::plain() });
        c.set("value 10", 0x7FC0_0000u32.to_le_bytes().to_vec());
        invalid(
            b,
            "x-nonfinite-compact-pose-nan",
            "pose form 2: the stored initial value of DOF 10 is a NaN (R-HEAD-12 at the value, copied into the expansion)",
            &["R-CMP-14", "R-HEAD-12", "R-FINITE-1"],
            &c,
            ErrorCode::NonFinite,
            c.at("value 10"),
            0,
        );
        let mut c = write_clip(&clip_pose_mask(), &Form { pose: Pose::Mask(stored_of(&clip_pose_mask().head)), ..Form::plain() });
        c.get_mut("pose_mask")[1] |= 0x80;
        invalid(
            b,
            "x-mask-compact-pose-mask-padding",
            "pose form 1, M = 12: pose_mask padding bit 15 set (R-HEAD-14 at the pose mask's first byte)",
            &["R-CMP-14", "R-HEAD-14"],
            &c,
            ErrorCode::BadDofMask,
            c.at("pose_mask"),
            0,
        );
        let mut c = write_clip(&clip_order_listed(), &Form { order_listed: true, ..Form::plain() });
        assert_eq!(c.get("order 0"), [3]);
        c.set("order 2", uv(3));
        invalid(
            b,
            "x-mask-compact-order-repeated",
            "ORDER_LISTED: column_order 3, 0, 3, ... (entry 2 repeats entry 0; R-HEAD-11 at entry 2's varint)",
            &["R-CMP-14", "R-HEAD-11"],
            &c,
            ErrorCode::BadDofMask,
            c.at("order 2"),
            0,
        );
    }

    // ----- the expansion's SEGM chunks, at compact offsets ([R-CMP-13] step 6, [R-CMP-14])
    {
        let mut c = d.clone();
        c.set("seg0 mode_flags", vec![0x05]);
        invalid(
            b,
            "x-mode-compact-5",
            "mode_flags 05: mode 5 (no table_len is read for modes above 1; R-SEG-3 at mode_flags)",
            &["R-CMP-10", "R-CMP-14", "R-SEG-3"],
            &c,
            ErrorCode::UnknownCodingMode,
            c.at("seg0 mode_flags"),
            c.frames_before(0),
        );
        let mut c = d.clone();
        c.set("seg1 mode_flags", vec![0x20]);
        invalid(
            b,
            "x-field-compact-flags-bit-5",
            "mode_flags 20 in the second segment: SIB flags 2 (R-SEG-4 at mode_flags)",
            &["R-CMP-14", "R-SEG-4"],
            &c,
            ErrorCode::BadField,
            c.at("seg1 mode_flags"),
            c.frames_before(1),
        );
        let mut c = d.clone();
        c.set("seg0 table_len", uv(257));
        c.relength(0);
        invalid(
            b,
            "x-tablelen-compact-257",
            "table_len 257 > 2^8 in the first segment (R-SEG-5 at the table_len varint)",
            &["R-CMP-14", "R-SEG-5"],
            &c,
            ErrorCode::BadTableLen,
            c.at("seg0 table_len"),
            c.frames_before(0),
        );
        let mut c = d.clone();
        c.get_mut("seg0 body").pop();
        c.relength(0);
        invalid(
            b,
            "x-length-compact-dense-short",
            "the first dense segment one byte short (its length too): R-SEG-10 at the payload offset, which is the segment's first byte",
            &["R-CMP-14", "R-SEG-10"],
            &c,
            ErrorCode::BadLength,
            c.s0(0),
            c.frames_before(0),
        );
        // An index >= table_len: the first index of the second segment's first row.
        let seg = &dense_clip.segs[1];
        let at = seg.data_at() - 12;
        let mut c = d.clone();
        c.get_mut("seg1 body")[at] = seg.table.len() as u8;
        invalid(
            b,
            "x-index-compact-dense",
            "the second segment's first index 16 with table_len 16 (R-SEG-9 at the copied byte)",
            &["R-CMP-14", "R-SEG-9"],
            &c,
            ErrorCode::IndexOutOfRange,
            c.at("seg1 body") + at as u64,
            c.frames_before(1),
        );
    }
    {
        // OVERFLOW: F = 1, the second of three segments adds 3e38 twice.
        let head = Head::new(0, 8, 7, 2, vec![0, 1], 1, 2, vec![0.0, 0.5]);
        let row = |v: f32| vec![Cell::F(v), Cell::I(0)];
        let segs = vec![
            Seg::new(1, 0, None, vec![0.25], vec![row(1.0), row(2.0)]),
            Seg::new(3, 0, None, vec![0.25], vec![row(3.0e38), row(3.0e38)]),
            Seg::new(5, 0, None, vec![0.25], vec![row(1.0), row(1.0)]),
        ];
        let clip = Clip { head, skel: None, segs };
        assert_eq!(clip.frames(), Err(1), "the second segment overflows");
        let c = write_clip(&clip, &Form { indexed: true, ..Form::plain() });
        invalid(
            b,
            "x-overflow-compact",
            "F = 1: the second of three segments adds 3e38 twice to a float column (R-DEC-2 at the SEGM chunk offset, which is the segment's first byte)",
            &["R-CMP-14", "R-DEC-2"],
            &c,
            ErrorCode::Overflow,
            c.s0(1),
            c.frames_before(1),
        );
    }
    {
        // Mode 2: initial state 1 of the first segment below 2^16.
        let clip = clip_mode2();
        let m2 = write_clip(&clip, &plain);
        let s = &clip.segs[0];
        let st = s.stream_at() - 12;
        let mut c = m2.clone();
        c.get_mut("seg0 body")[st + 4..st + 8].copy_from_slice(&0xFFFFu32.to_le_bytes());
        assert_eq!(rans::decode(&s.pred().cols, s.rows as usize, &c.get("seg0 body")[st..]), Err(rans::Fail::StateLow(1)));
        invalid(
            b,
            "x-stream-compact-mode2-state",
            "mode 2: the first segment's rANS state 1 is FFFF (< 2^16; R-PRED-6 at the copied state)",
            &["R-CMP-14", "R-PRED-6"],
            &c,
            ErrorCode::BadStream,
            c.at("seg0 body") + st as u64 + 4,
            c.frames_before(0),
        );
        // Mode 2: the last segment's last word missing.
        let s = &clip.segs[1];
        let st = s.stream_at() - 12;
        let mut c = m2.clone();
        let body = c.get_mut("seg1 body");
        body.truncate(body.len() - 2);
        assert!(body.len() - st >= 18, "words left");
        assert_eq!(rans::decode(&s.pred().cols, s.rows as usize, &c.get("seg1 body")[st..]), Err(rans::Fail::Short));
        invalid(
            b,
            "x-stream-compact-mode2-cut",
            "mode 2: the last segment without its last word (R-PRED-7 at the payload end, which is the segment's end: the CRC)",
            &["R-CMP-14", "R-PRED-7"],
            &c,
            ErrorCode::BadStream,
            c.end(),
            c.frames_before(1),
        );
    }
    {
        // Mode 3: the first segment's stream one byte short, and one byte too long.
        let clip = clip_mode3();
        let m3 = write_clip(&clip, &plain);
        let s = &clip.segs[0];
        let st = s.stream_at() - 12;
        let mut c = m3.clone();
        c.get_mut("seg0 body").pop();
        c.relength(0);
        assert!(c.get("seg0 body").len() > st, "a stream is left");
        assert_eq!(prefix::decode(&s.pred().cols, s.rows as usize, &c.get("seg0 body")[st..]), Err(prefix::Fail::Short));
        invalid(
            b,
            "x-stream-compact-mode3-cut",
            "mode 3: the first segment's stream one byte short (its length too): R-PFX-3 at the payload end, which maps to the segment's end (the second segment's first byte)",
            &["R-CMP-14", "R-PFX-3"],
            &c,
            ErrorCode::BadStream,
            c.seg_end(0),
            c.frames_before(0),
        );
        let mut c = m3.clone();
        let old = c.get("seg0 body").len();
        c.get_mut("seg0 body").push(0x00);
        c.relength(0);
        assert_eq!(prefix::decode(&s.pred().cols, s.rows as usize, &c.get("seg0 body")[st..]), Err(prefix::Fail::Trailing(old - st)));
        invalid(
            b,
            "x-stream-compact-mode3-trailing",
            "mode 3: a zero byte after the first segment's stream (its length one more): R-PFX-4 at that byte",
            &["R-CMP-14", "R-PFX-4"],
            &c,
            ErrorCode::BadStream,
            c.at("seg0 body") + old as u64,
            c.frames_before(0),
        );
    }
}
