//! Constants, the parsed file header, and the size formulas of the spec (section 10).

#[allow(unused_imports)]
use crate::prelude::*;

use alloc::vec::Vec;

/// A frame rate as an exact rational `num / den` frames per second (`rate_num`,
/// `rate_den` of `HEAD`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct FrameRate {
    /// Numerator, at least 1.
    pub num: u32,
    /// Denominator, at least 1.
    pub den: u32,
}

impl FrameRate {
    /// `num / den` frames per second.
    pub const fn new(num: u32, den: u32) -> Self {
        FrameRate { num, den }
    }
    /// Frames per second as a float.
    pub fn fps(self) -> f64 {
        self.num as f64 / self.den as f64
    }
}

impl core::fmt::Display for FrameRate {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.den == 1 {
            write!(f, "{}", self.num)
        } else {
            write!(f, "{}/{}", self.num, self.den)
        }
    }
}

/// The 8-byte file signature (spec 3.1).
pub const SIGNATURE: [u8; 8] = [0x8A, b'S', b'I', b'B', 0x0D, 0x0A, 0x1A, 0x0A];

/// Chunk type of the file header (spec 3.2, 4): critical, exactly one, first.
pub const HEAD: [u8; 4] = *b"HEAD";
/// Chunk type of the skeleton metadata (spec 3.2, 6): ancillary, at most one, before the first `SEGM`.
pub const SKEL: [u8; 4] = *b"skel";
/// Chunk type of a segment (spec 3.2, 5): critical, `ceil((n-1)/n_d)` of them in frame order.
pub const SEGM: [u8; 4] = *b"SEGM";
/// Chunk type of the end marker (spec 3.2): critical, empty, last.
pub const DONE: [u8; 4] = *b"DONE";

/// Bytes of chunk framing: length, type, CRC.
pub const CHUNK_OVERHEAD: usize = 12;
/// Fixed part of the `HEAD` payload.
pub const HEAD_FIXED: usize = 24;
/// Fixed part of a `SEGM` payload.
pub const SEGM_FIXED: usize = 12;
/// Signature + `HEAD` framing + `HEAD` fixed fields + `DONE` chunk (spec section 10).
pub const FILE_CONSTANT: usize = 8 + CHUNK_OVERHEAD + HEAD_FIXED + CHUNK_OVERHEAD;

/// The major version this crate reads and writes (R-HEAD-1).
pub const VERSION_MAJOR: u8 = 1;
/// The minor version a file without predictive segments declares: 1.0.
pub const VERSION_MINOR: u8 = 0;
/// The minor version a file with predictive (mode 2) segments declares: 1.1.
pub const VERSION_MINOR_PREDICTIVE: u8 = 1;
/// The minor version a file with a masked initial pose (`POSE_MASKED`) declares: 1.2.
pub const VERSION_MINOR_MASKED_POSE: u8 = 2;
/// The minor version a file with sorted columns (`COLUMNS_SORTED`) declares: 1.3.
pub const VERSION_MINOR_SORTED_COLUMNS: u8 = 3;
/// `version_minor` of a file with a mode-3 segment (SIB 1.4, spec 5.4; covers the
/// earlier additions).
pub const VERSION_MINOR_PREFIX: u8 = 4;
/// Bit 7 of the `HEAD` `profile` byte (SIB 1.2, R-HEAD-15): `initial_pose` is stored as
/// a `pose_mask` and the values of its set bits only.
pub const POSE_MASKED: u8 = 0x80;
/// Bit 6 of the `HEAD` `profile` byte (SIB 1.3, R-HEAD-16): `column_order` is not
/// stored; the coded columns are the `dof_mask`'s set bits in increasing order.
pub const COLUMNS_SORTED: u8 = 0x40;
/// The bits of the `profile` byte that hold the profile itself (R-HEAD-2): bits 0-5.
pub const PROFILE_BITS: u8 = 0x3F;
/// Largest index width in bits.
pub const MAX_INDEX_BITS: u8 = 16;
/// Source DOF limit of the MPEG-4 BAP profile.
pub const MPEG4_MAX_DOFS: u16 = 296;

/// `profile` field of `HEAD` (R-HEAD-2). A minor version may give meaning to values
/// 1.0 rejects (spec 11), so the enum is `#[non_exhaustive]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[repr(u8)]
#[non_exhaustive]
pub enum Profile {
    /// Any skeleton: DOFs are whatever the producer says (see `skel`).
    Generic = 0,
    /// Source DOF k is MPEG-4 FBA BAP k + 1.
    Mpeg4Bap = 1,
}

impl Profile {
    /// The profile stored as `code` (R-HEAD-2), if any.
    pub fn from_code(code: u8) -> Option<Profile> {
        match code {
            0 => Some(Profile::Generic),
            1 => Some(Profile::Mpeg4Bap),
            _ => None,
        }
    }
}

/// `mode` field of `SEGM` (R-SEG-3). Later versions may define more modes (1.1 added
/// `Predictive`, 1.4 `PredictivePrefix`), so the enum is `#[non_exhaustive]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[repr(u8)]
#[non_exhaustive]
pub enum CodingMode {
    /// Mode 0: every row holds every coded column (spec 5.1).
    Dense = 0,
    /// Mode 1: each row has a mask of the columns it holds (spec 5.2).
    Sparse = 1,
    /// SIB 1.1: uniform quantization of a per-column prediction residual, static
    /// models, interleaved rANS (spec 5.3).
    Predictive = 2,
    /// SIB 1.4: mode 2's columns and residuals, coded with static prefix codes
    /// instead of rANS (spec 5.4), so a decoder can look up several residuals at once.
    PredictivePrefix = 3,
}

impl CodingMode {
    /// Whether the segment is predictive (mode 2 or 3: columns, floats, a residual
    /// stream; spec 5.3, 5.4).
    pub fn is_predictive(self) -> bool {
        matches!(self, CodingMode::Predictive | CodingMode::PredictivePrefix)
    }

    /// A short lower-case name for reports: `dense`, `sparse`, `predictive`, `prefix`.
    pub fn name(self) -> &'static str {
        match self {
            CodingMode::Dense => "dense",
            CodingMode::Sparse => "sparse",
            CodingMode::Predictive => "predictive",
            CodingMode::PredictivePrefix => "prefix",
        }
    }

    /// The mode stored as `code`, if this version defines it.
    pub fn from_code(code: u8) -> Option<CodingMode> {
        match code {
            0 => Some(CodingMode::Dense),
            1 => Some(CodingMode::Sparse),
            2 => Some(CodingMode::Predictive),
            3 => Some(CodingMode::PredictivePrefix),
            _ => None,
        }
    }
}

/// Everything `HEAD` says, validated.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct FileHeader {
    /// `version_minor`: 0 for SIB 1.0, 1 for a file with predictive segments, 2 for a
    /// masked initial pose, 3 for sorted columns (any value is read, R-VER-1).
    pub version_minor: u8,
    /// `profile` (R-HEAD-2): bits 0-5 of the `profile` byte.
    pub profile: Profile,
    /// Bit 6 of the `profile` byte (SIB 1.3, R-HEAD-16): `HEAD` leaves `column_order`
    /// out, because it is the DOF mask's set bits in increasing order. Only the layout
    /// changes: [`FileHeader::column_order`] always holds the order, and a writer
    /// refuses the flag with an order that is not increasing.
    pub columns_sorted: bool,
    /// Bit 7 of the `profile` byte (SIB 1.2, R-HEAD-15): `HEAD` stores the initial pose
    /// as `pose_mask` + the values of its set bits (a clear bit is `+0.0`). Only the
    /// layout changes: [`FileHeader::initial_pose`] always holds all `M` values.
    pub pose_masked: bool,
    /// `index_bits` `b`, 1..=16 (R-HEAD-3).
    pub index_bits: u8,
    /// `rate_num / rate_den` (R-HEAD-4).
    pub frame_rate: FrameRate,
    /// `frame_count` `n`, at least 1 (R-HEAD-5); frame 0 is the initial pose.
    pub frame_count: u32,
    /// `source_dofs` `M` (R-HEAD-6).
    pub source_dofs: u16,
    /// `fdf` `F`: how many leading coded columns are stored as floats (R-HEAD-8).
    pub fdf: u16,
    /// `segment_frames` `n_d`, at least 1 (R-HEAD-9).
    pub segment_frames: u16,
    /// `column_order[j]` = source DOF of coded column j; its set is the DOF mask.
    pub column_order: Vec<u16>,
    /// `X[0]`, all source DOFs.
    pub initial_pose: Vec<f32>,
}

impl FileHeader {
    /// `coded_dofs` `m`: the length of the column order.
    pub fn coded_dofs(&self) -> usize {
        self.column_order.len()
    }
    /// Bytes per index: `ceil(b / 8)`.
    pub fn index_width(&self) -> usize {
        index_width(self.index_bits)
    }
    /// Number of `SEGM` chunks the file must have: `ceil((n - 1) / n_d)`.
    pub fn segment_count(&self) -> usize {
        segment_count(self.frame_count, self.segment_frames)
    }
    /// `row_count` segment `s` must have (R-SEG-2): `min(n_d, n - first_frame)`, 0 for
    /// an `s` past the last segment.
    pub fn rows_of_segment(&self, s: usize) -> usize {
        let first = s.saturating_mul(self.segment_frames as usize).saturating_add(1);
        (self.segment_frames as usize).min((self.frame_count as usize).saturating_sub(first))
    }
    /// The DOF mask bytes (`ceil(M/8)`), derived from the column order. (Entries `>= M`,
    /// which no valid header holds, set no bit.)
    pub fn dof_mask(&self) -> Vec<u8> {
        let mut mask = vec![0u8; (self.source_dofs as usize).div_ceil(8)];
        for &k in self.column_order.iter().filter(|&&k| k < self.source_dofs) {
            mask[k as usize >> 3] |= 1 << (k & 7);
        }
        mask
    }
    /// The `profile` byte as stored: the profile code, plus [`COLUMNS_SORTED`] and
    /// [`POSE_MASKED`] when set.
    pub fn profile_byte(&self) -> u8 {
        self.profile as u8 | if self.columns_sorted { COLUMNS_SORTED } else { 0 } | if self.pose_masked { POSE_MASKED } else { 0 }
    }
    /// `O`, the bytes `column_order` takes in `HEAD`: `2m`, or 0 with
    /// [`FileHeader::columns_sorted`].
    pub fn column_order_len(&self) -> usize {
        column_order_len(self.coded_dofs(), self.columns_sorted)
    }
    /// Whether [`FileHeader::column_order`] is strictly increasing, the order
    /// [`FileHeader::columns_sorted`] stands for (R-HEAD-16).
    pub fn column_order_is_sorted(&self) -> bool {
        self.column_order.windows(2).all(|w| w[0] < w[1])
    }
    /// The `pose_mask` bytes (`ceil(M/8)`) of a masked header: bit `k` set iff
    /// `initial_pose[k]` is not `+0.0` (bit for bit; `-0.0` is stored). Values past
    /// `M`, which no valid header holds, set no bit.
    pub fn pose_mask(&self) -> Vec<u8> {
        let src = self.source_dofs as usize;
        let mut mask = vec![0u8; src.div_ceil(8)];
        for (k, v) in self.initial_pose.iter().enumerate().take(src) {
            if v.to_bits() != 0 {
                mask[k >> 3] |= 1 << (k & 7);
            }
        }
        mask
    }
    /// `p`: how many initial values a masked header stores (those that are not `+0.0`).
    pub fn stored_pose_values(&self) -> usize {
        self.initial_pose.iter().take(self.source_dofs as usize).filter(|v| v.to_bits() != 0).count()
    }
    /// Payload length of `HEAD`: `24 + ceil(M/8) + O + 4M`, or with `POSE_MASKED`
    /// `24 + 2·ceil(M/8) + O + 4p` (`O` = [`FileHeader::column_order_len`]).
    pub fn head_payload_len(&self) -> usize {
        head_payload_len_of(self.source_dofs as usize, self.coded_dofs(), self.columns_sorted, self.pose_masked.then(|| self.stored_pose_values()))
    }
    /// Whether the masked layout makes `HEAD` smaller for this initial pose:
    /// `ceil(M/8) < 4 × (number of +0.0 values)` (what an encoder SHOULD check before it
    /// sets [`FileHeader::pose_masked`]).
    pub fn masking_saves(&self) -> bool {
        let src = (self.source_dofs as usize).min(self.initial_pose.len());
        let zeros = src - self.initial_pose.iter().take(src).filter(|v| v.to_bits() != 0).count();
        (self.source_dofs as usize).div_ceil(8) < zeros.saturating_mul(4)
    }
    /// Payload offset of the stored `f32` of initial value `k` (the value itself, or
    /// in a masked header its place among the stored ones); `None` for a masked value
    /// that is not stored (`+0.0`) or a `k >= M`.
    pub fn pose_value_offset(&self, k: usize) -> Option<usize> {
        let src = self.source_dofs as usize;
        if k >= src {
            return None;
        }
        let mask_len = src.div_ceil(8);
        let at = HEAD_FIXED + mask_len + self.column_order_len();
        if !self.pose_masked {
            return Some(at + 4 * k);
        }
        let mask = self.pose_mask();
        if !bit(&mask, k) {
            return None;
        }
        let before = (0..k).filter(|&i| bit(&mask, i)).count();
        Some(at + mask_len + 4 * before)
    }
    /// Display name of source DOF k when there is no skeleton.
    pub fn default_dof_name(&self, k: usize) -> String {
        match self.profile {
            Profile::Mpeg4Bap => format!("bap{}", k as u128 + 1),
            Profile::Generic => format!("dof{k}"),
        }
    }
}

/// Bytes per index for `bits` index bits: `w = ceil(b / 8)`.
pub fn index_width(bits: u8) -> usize {
    (bits as usize).div_ceil(8)
}

/// Number of `SEGM` chunks a file of `frame_count` frames in segments of
/// `segment_frames` has: `ceil((n - 1) / n_d)` (an `n_d` of 0 counts as 1).
pub fn segment_count(frame_count: u32, segment_frames: u16) -> usize {
    (frame_count as usize).saturating_sub(1).div_ceil(segment_frames.max(1) as usize)
}

// The size formulas below take any arguments: a difference that would be negative
// (`F > m`) counts as 0 and a result past `usize::MAX` saturates, so they never
// panic; for the values of a valid header they are exact.

/// Payload length of `HEAD` (R-HEAD-13) in the layout of SIB 1.1 (neither flag):
/// `24 + ceil(M/8) + 2m + 4M`.
pub fn head_payload_len(source_dofs: usize, coded_dofs: usize) -> usize {
    head_payload_len_of(source_dofs, coded_dofs, false, None)
}

/// Payload length of a masked `HEAD` (R-HEAD-13, `POSE_MASKED` set, `COLUMNS_SORTED`
/// clear): `24 + ceil(M/8) + 2m + ceil(M/8) + 4p`, `p` the number of stored initial values.
pub fn masked_head_payload_len(source_dofs: usize, coded_dofs: usize, stored: usize) -> usize {
    head_payload_len_of(source_dofs, coded_dofs, false, Some(stored))
}

/// `O`, the bytes of `column_order` (R-HEAD-16): `2m`, or 0 with `COLUMNS_SORTED`.
pub fn column_order_len(coded_dofs: usize, columns_sorted: bool) -> usize {
    if columns_sorted {
        0
    } else {
        coded_dofs.saturating_mul(2)
    }
}

/// Payload length of `HEAD` in any layout (R-HEAD-13): `24 + ceil(M/8) + O + 4M`, or
/// with a masked pose of `p = stored_pose` values `24 + ceil(M/8) + O + ceil(M/8) + 4p`.
pub fn head_payload_len_of(source_dofs: usize, coded_dofs: usize, columns_sorted: bool, stored_pose: Option<usize>) -> usize {
    let mask = source_dofs.div_ceil(8);
    let order = column_order_len(coded_dofs, columns_sorted);
    match stored_pose {
        None => sum(&[HEAD_FIXED, mask, order, source_dofs.saturating_mul(4)]),
        Some(p) => sum(&[HEAD_FIXED, mask, order, mask, p.saturating_mul(4)]),
    }
}

/// Saturating sum.
fn sum(terms: &[usize]) -> usize {
    terms.iter().fold(0usize, |a, &t| a.saturating_add(t))
}

/// `4m` if anchored, else 0.
fn anchor_len(coded: usize, anchored: bool) -> usize {
    if anchored {
        coded.saturating_mul(4)
    } else {
        0
    }
}

/// Payload bytes of a dense segment (spec 5.1, R-SEG-10):
/// `12 + 4m·a + 4L + r·(4F + w·(m−F))`.
pub fn dense_payload_len(coded: usize, fdf: usize, width: usize, rows: usize, table_len: usize, anchored: bool) -> usize {
    let row = fdf.saturating_mul(4).saturating_add(width.saturating_mul(coded.saturating_sub(fdf)));
    sum(&[SEGM_FIXED, anchor_len(coded, anchored), table_len.saturating_mul(4), rows.saturating_mul(row)])
}

/// Payload bytes of a sparse segment (spec 5.2, R-SEG-12):
/// `12 + 4m·a + 4L + r·ceil(m/8) + 4·P_f + w·P_i`.
#[allow(clippy::too_many_arguments)]
pub fn sparse_payload_len(coded: usize, width: usize, rows: usize, table_len: usize, anchored: bool, present_floats: usize, present_indices: usize) -> usize {
    sum(&[
        SEGM_FIXED,
        anchor_len(coded, anchored),
        table_len.saturating_mul(4),
        rows.saturating_mul(coded.div_ceil(8)),
        present_floats.saturating_mul(4),
        width.saturating_mul(present_indices),
    ])
}

/// Payload bytes of a predictive segment (spec 5.3, R-PRED-2): `12 + 4m·a + 3(m−F) + 4rF + S`,
/// with `S` the stream's bytes.
pub fn predictive_payload_len(coded: usize, fdf: usize, rows: usize, anchored: bool, stream: usize) -> usize {
    sum(&[SEGM_FIXED, anchor_len(coded, anchored), coded.saturating_sub(fdf).saturating_mul(3), rows.saturating_mul(fdf).saturating_mul(4), stream])
}

/// Whether bit `k` of an LSB-first bit mask is set (`false` past the mask's end).
#[inline]
pub fn bit(mask: &[u8], k: usize) -> bool {
    mask.get(k >> 3).is_some_and(|b| (b >> (k & 7)) & 1 == 1)
}

/// Whether the padding bits after `bits` bits of `mask` (its last byte's bits from
/// `bits % 8` on) are zero.
pub fn padding_is_zero(mask: &[u8], bits: usize) -> bool {
    if bits % 8 == 0 {
        return true;
    }
    match mask.last() {
        Some(&last) => last >> (bits % 8) == 0,
        None => true,
    }
}
