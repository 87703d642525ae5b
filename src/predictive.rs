//! Coding mode 2, *predictive* (SIB 1.1, spec section 5.3): per-column uniform
//! quantization of the prediction residual against the decoder's own previous values,
//! entropy-coded with static models and interleaved rANS.
//!
//! Why this mode exists: the index bytes of modes 0 and 1 come from equal-frequency
//! strips, so they sit at their order-0 entropy and no entropy coder can shrink them
//! (`docs/results.md`, "what would win on size"). A uniform quantizer puts most
//! residuals of a smooth motion in the zero bin, where an entropy coder spends a
//! fraction of a bit. The decoder stays a table walk: every model is one of a fixed
//! family of [`MODEL_COUNT`] static distributions defined by integer arithmetic
//! ([`MODELS`], spec 5.3.3), so a file carries one byte per column and segment to
//! choose a model and no decoder ever builds or adapts a table.
//!
//! Everything here is shared by the reference decoder (`decoder.rs`), the owned model
//! (`model.rs`, which stores residuals and re-encodes them canonically) and the encoder
//! (`codec::predictive`).

#[allow(unused_imports)]
use crate::prelude::*;

use crate::error::{err, ErrorCode, SibError};

/// Bits of model precision: every model's frequencies sum to `2^15`.
pub const PROB_BITS: u32 = 15;
const PROB_SCALE: u32 = 1 << PROB_BITS;
/// Lower bound of a normalised rANS state (`2^16`); states live in `[2^16, 2^32)`.
pub const STATE_LOW: u32 = 1 << 16;
/// Interleaved rANS states: the `i`-th predicted column with a nonzero model (counted
/// from 0 in column order) uses state `i % 4`.
pub const STATES: usize = 4;
/// Bytes of the initial states at the start of a non-empty stream.
pub const STREAM_HEAD: usize = 4 * STATES;
/// Symbols of the residual alphabet: 31 direct values `-15..=15`, then 40 escape
/// classes (bit length 4..=23, two signs).
pub const SYMBOLS: usize = 71;
/// Residuals code `|q| < 2^24`, so every residual is exact as a binary32 value.
pub const MAX_ABS_RESIDUAL: u32 = (1 << 24) - 1;
const DIRECT: u32 = 15;
/// Model ids: 0 = no symbols (every residual is 0), `1 + 16*t + z` for the 15 decay
/// rates `t` and 16 zero weights `z` of [`MODELS`]; 241..=255 are reserved.
pub const MODEL_COUNT: usize = 241;
/// Bytes of one column's parameters: `step_code`, `predictor`, `model`.
pub const COLUMN_PARAMS: usize = 3;

/// Decay rates `256·θ` of the model family (spec 5.3.3).
pub const DECAY: [u64; 15] = [16, 40, 64, 88, 112, 136, 160, 184, 204, 220, 232, 241, 247, 252, 255];

/// How a predictive segment's residuals are entropy-coded, which is what tells mode 2
/// from mode 3: everything else of the two modes is the same (spec 5.4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub enum ResidualCoder {
    /// Mode 2: interleaved rANS (spec 5.3.5).
    #[default]
    Rans,
    /// Mode 3: static prefix codes with runs of zeros, column by column (spec 5.4.4).
    Prefix,
}

impl ResidualCoder {
    /// The segment `mode` of a predictive segment coded this way.
    pub fn mode(self) -> crate::format::CodingMode {
        match self {
            ResidualCoder::Rans => crate::format::CodingMode::Predictive,
            ResidualCoder::Prefix => crate::format::CodingMode::PredictivePrefix,
        }
    }
}

/// How a column predicts its next value from its last two (spec 5.3.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[repr(u8)]
pub enum Predictor {
    /// `p = P1`.
    Previous = 0,
    /// `p = P1 + (P1 - P2) * 0.5`.
    HalfSlope = 1,
    /// `p = P1 + (P1 - P2)`.
    Slope = 2,
}

impl Predictor {
    /// Every predictor, in code order.
    pub const ALL: [Predictor; 3] = [Predictor::Previous, Predictor::HalfSlope, Predictor::Slope];
    /// The predictor of a `predictor` byte, `None` above 2.
    pub fn from_code(code: u8) -> Option<Predictor> {
        Predictor::ALL.get(code as usize).copied()
    }
    /// The prediction, in binary32 operations exactly as spec 5.3.2 writes them.
    #[inline(always)]
    pub fn predict(self, p1: f32, p2: f32) -> f32 {
        match self {
            Predictor::Previous => p1,
            Predictor::HalfSlope => p1 + (p1 - p2) * 0.5,
            Predictor::Slope => p1 + (p1 - p2),
        }
    }
}

/// One coded column's parameters in a predictive segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct ColumnCoding {
    /// Quantization step `step(step_code)`, see [`step_of_code`].
    pub step_code: u8,
    /// How the column predicts its next value.
    pub predictor: Predictor,
    /// 0: no residuals are coded (all 0); else an index into [`MODELS`] plus 1.
    pub model: u8,
}

/// `2^(i/8)` for `i = 0..8`, as the nearest binary32 values (bit patterns fixed by the spec).
pub const STEP_MANTISSA_BITS: [u32; 8] = [0x3F80_0000, 0x3F8B_95C2, 0x3F98_37F0, 0x3FA5_FED7, 0x3FB5_04F3, 0x3FC5_672A, 0x3FD7_44FD, 0x3FEA_C0C7];

/// Quantization step of a `step_code`: `2^(i/8) · 2^(e - 16)` with `i = code & 7` and
/// `e = code >> 3` — every step from `2^-16` to about `2^15.9`, in ratios of `2^(1/8)`.
#[inline]
pub fn step_of_code(code: u8) -> f32 {
    let mant = f32::from_bits(STEP_MANTISSA_BITS[(code & 7) as usize]);
    // 2^(e - 16) is a normal binary32 power of two, so the product is exact.
    let pow = f32::from_bits(((127 + (code >> 3) as i32 - 16) as u32) << 23);
    mant * pow
}

/// Cumulative frequencies of every model: `MODELS[id - 1][s]` is the sum of the
/// frequencies of symbols below `s`; `[SYMBOLS]` is `2^15`.
pub static MODELS: [[u16; SYMBOLS + 1]; MODEL_COUNT - 1] = build_models();

/// The model family of spec 5.3.3, in integer arithmetic only.
const fn build_models() -> [[u16; SYMBOLS + 1]; MODEL_COUNT - 1] {
    let mut out = [[0u16; SYMBOLS + 1]; MODEL_COUNT - 1];
    let mut t = 0;
    while t < DECAY.len() {
        // Per-magnitude weights g[k] = floor(g[k-1] * decay / 256), g[1] = 2^24; summed
        // into the 15 direct magnitudes and the 20 escape classes [2^L, 2^(L+1)).
        let mut direct = [0u64; 16];
        let mut class = [0u64; 20];
        let mut g: u64 = 1 << 24;
        let mut k: u64 = 1;
        while g > 0 && k <= MAX_ABS_RESIDUAL as u64 {
            if k <= DIRECT as u64 {
                direct[k as usize] = g;
            } else {
                let l = 63 - k.leading_zeros() as usize;
                class[l - 4] += g;
            }
            g = g * DECAY[t] / 256;
            k += 1;
        }
        let mut z = 0;
        while z < 16 {
            let mut w = [0u64; SYMBOLS];
            w[0] = (1u64 << 24) << z >> 2;
            let mut s = 1;
            while s < SYMBOLS {
                w[s] = if s <= 30 { direct[s.div_ceil(2)] } else { class[(s - 31) / 2] };
                s += 1;
            }
            let mut total = 0u64;
            s = 0;
            while s < SYMBOLS {
                total += w[s];
                s += 1;
            }
            let spread = (PROB_SCALE as u64) - SYMBOLS as u64;
            let mut f = [0u64; SYMBOLS];
            let mut sum = 0u64;
            s = 0;
            while s < SYMBOLS {
                f[s] = 1 + w[s] * spread / total;
                sum += f[s];
                s += 1;
            }
            f[0] += PROB_SCALE as u64 - sum;
            let id = 16 * t + z;
            let mut c = 0u64;
            s = 0;
            while s < SYMBOLS {
                out[id][s] = c as u16;
                c += f[s];
                s += 1;
            }
            out[id][SYMBOLS] = c as u16;
            z += 1;
        }
        t += 1;
    }
    out
}

/// CRC-32 of the model tables (each `cum` as 72 little-endian `u16`, model 1 first):
/// the check value spec 5.3.3 publishes, so another implementation can test its tables.
pub fn models_crc() -> u32 {
    let mut h = crc32fast::Hasher::new();
    for cum in MODELS.iter() {
        for v in cum {
            h.update(&v.to_le_bytes());
        }
    }
    h.finalize()
}

/// Frequency of symbol `s` under model `id` (1-based).
pub fn frequency(id: u8, s: usize) -> u32 {
    let cum = &MODELS[id as usize - 1];
    (cum[s + 1] - cum[s]) as u32
}

/// The symbol and raw bits of a residual (spec 5.3.4). `|q|` must be at most
/// [`MAX_ABS_RESIDUAL`].
#[inline]
pub fn symbol_of(q: i32) -> (usize, u32, u32) {
    let a = q.unsigned_abs();
    if a <= DIRECT {
        let s = if q < 0 { 2 * a - 1 } else { 2 * a };
        (s as usize, 0, 0)
    } else {
        let l = 31 - a.leading_zeros();
        (31 + 2 * (l as usize - 4) + (q < 0) as usize, l, a - (1 << l))
    }
}

/// The residual of a symbol (direct, `s < 31`) or of an escape class and its raw bits.
#[inline]
pub fn residual_of(s: usize, raw: u32) -> i32 {
    if s <= 30 {
        let a = s.div_ceil(2) as i32;
        if s % 2 == 1 {
            -a
        } else {
            a
        }
    } else {
        let e = s - 31;
        let a = ((1u32 << (4 + e / 2)) + raw) as i32;
        if e % 2 == 1 {
            -a
        } else {
            a
        }
    }
}

/// Raw-bit count of escape symbol `s` (`s >= 31`).
#[inline]
fn escape_bits(s: usize) -> u32 {
    4 + (s as u32 - 31) / 2
}

/// Slots per bucket of [`SEARCH_START`] (as a shift): `2^15 >> START_SHIFT` buckets.
const START_SHIFT: u32 = 6;
/// Buckets per model of [`SEARCH_START`].
const START_BUCKETS: usize = (PROB_SCALE >> START_SHIFT) as usize;

/// For every model, the symbol holding slot `k << START_SHIFT` (`k = 0..512`): where
/// the search for a slot's symbol starts, so it takes no step but in the few buckets
/// that hold a symbol boundary (a static table, 120 KiB: nothing is built per file or
/// segment, so a short clip pays nothing for it).
static SEARCH_START: [[u8; START_BUCKETS]; MODEL_COUNT - 1] = build_search_start();

const fn build_search_start() -> [[u8; START_BUCKETS]; MODEL_COUNT - 1] {
    let mut out = [[0u8; START_BUCKETS]; MODEL_COUNT - 1];
    let mut id = 0;
    while id < MODEL_COUNT - 1 {
        let mut k = 0;
        let mut s = 0;
        while k < START_BUCKETS {
            while MODELS[id][s + 1] as usize <= k << START_SHIFT {
                s += 1;
            }
            out[id][k] = s as u8;
            k += 1;
        }
        id += 1;
    }
    out
}

/// The residual of each direct symbol `0..=30` (spec 5.3.4): 0, -1, 1, -2, 2, ...
pub(crate) const DIRECT_RESIDUAL: [i32; 31] = {
    let mut t = [0i32; 31];
    let mut s: usize = 1;
    while s < 31 {
        let a = s.div_ceil(2) as i32;
        t[s] = if s % 2 == 1 { -a } else { a };
        s += 1;
    }
    t
};

/// A predicted column with a nonzero model, as the stream decoder walks it.
#[derive(Clone, Copy)]
struct Coded {
    j: usize,
    cum: &'static [u16; SYMBOLS + 1],
    start: &'static [u8; START_BUCKETS],
}

/// Reads a predictive segment's stream: four states, then 16-bit words, read in
/// place from the payload (no copy: a decoder holds one chunk, spec 7.2).
struct StreamReader<'a> {
    /// The bytes after the four initial states.
    words: &'a [u8],
    /// Words read so far.
    pos: usize,
    /// Set when a word was needed after the last one (spec R-PRED-7); decoding goes on
    /// with zeros so the hot loop has no early exit, and the caller reports it.
    short: bool,
}

impl StreamReader<'_> {
    /// `x < 2^16`: shift in the next word. Branch-free on the common path; the
    /// stream's end is a predictable branch.
    #[inline(always)]
    fn renorm(&mut self, x: u32) -> u32 {
        let need = x < STATE_LOW;
        let i = 2 * self.pos;
        let w = match self.words.get(i..i + 2) {
            Some(b) => u16::from_le_bytes([b[0], b[1]]) as u32,
            None => {
                self.short |= need;
                0
            }
        };
        self.pos += need as usize;
        if need {
            (x << 16) | w
        } else {
            x
        }
    }
    #[inline(always)]
    fn symbol(&mut self, x: &mut u32, cum: &[u16; SYMBOLS + 1], start: &[u8; START_BUCKETS]) -> usize {
        let slot = *x & (PROB_SCALE - 1);
        let mut s = start[(slot >> START_SHIFT) as usize] as usize;
        // cum[SYMBOLS] = 2^15 > slot ends the scan before the table does.
        while cum[s + 1] as u32 <= slot {
            s += 1;
        }
        let (lo, f) = (cum[s] as u32, (cum[s + 1] - cum[s]) as u32);
        *x = self.renorm(f * (*x >> PROB_BITS) + slot - lo);
        s
    }
    #[inline(always)]
    fn uniform(&mut self, x: &mut u32, bits: u32) -> u32 {
        let v = *x & ((1 << bits) - 1);
        *x = self.renorm(*x >> bits);
        v
    }
    /// One residual of a column: its symbol, and the raw bits of an escape.
    #[inline(always)]
    fn residual(&mut self, x: &mut u32, col: &Coded) -> i32 {
        let s = self.symbol(x, col.cum, col.start);
        if s <= 30 {
            DIRECT_RESIDUAL[s]
        } else {
            let raw = self.raw(x, escape_bits(s));
            residual_of(s, raw)
        }
    }
    #[inline(never)]
    fn raw(&mut self, x: &mut u32, bits: u32) -> u32 {
        if bits <= 16 {
            self.uniform(x, bits)
        } else {
            let low = self.uniform(x, 16);
            low | self.uniform(x, bits - 16) << 16
        }
    }
}

/// One step of a state in [`fast_row`]: the symbol of `x`'s slot, the state
/// advanced past it and renormalised (branch-free: the next word is read whether or
/// not it is shifted in; `words` holds the row's worst case, so it is there).
#[inline(always)]
fn fast_symbol(x: u32, col: &Coded, words: &[u8], p: usize) -> (u32, usize, usize) {
    let slot = x & (PROB_SCALE - 1);
    let cum = col.cum;
    let mut s = col.start[(slot >> START_SHIFT) as usize] as usize;
    // cum[SYMBOLS] = 2^15 > slot ends the scan before the table does.
    while cum[s + 1] as u32 <= slot {
        s += 1;
    }
    let (lo, hi) = (cum[s] as u32, cum[s + 1] as u32);
    let y = (hi - lo) * (x >> PROB_BITS) + slot - lo;
    let w = u16::from_le_bytes([words[p], words[p + 1]]) as u32;
    let need = y < STATE_LOW;
    (if need { (y << 16) | w } else { y }, s, p + 2 * need as usize)
}

/// `bits` raw bits of an escape in [`fast_row`] (as [`StreamReader::raw`]).
#[inline(never)]
#[cold]
fn fast_raw(x: &mut u32, bits: u32, words: &[u8], p: &mut usize) -> u32 {
    let mut uniform = |x: &mut u32, bits: u32| {
        let v = *x & ((1 << bits) - 1);
        let y = *x >> bits;
        let w = u16::from_le_bytes([words[*p], words[*p + 1]]) as u32;
        let need = y < STATE_LOW;
        *p += 2 * need as usize;
        *x = if need { (y << 16) | w } else { y };
        v
    };
    if bits <= 16 {
        uniform(x, bits)
    } else {
        let low = uniform(x, 16);
        low | uniform(x, bits - 16) << 16
    }
}

#[inline(always)]
fn fast_residual(x: &mut u32, col: &Coded, words: &[u8], p: &mut usize) -> i32 {
    let (y, s, q) = fast_symbol(*x, col, words, *p);
    *x = y;
    *p = q;
    if s <= 30 {
        DIRECT_RESIDUAL[s]
    } else {
        let raw = fast_raw(x, escape_bits(s), words, p);
        residual_of(s, raw)
    }
}

/// One row of residuals from `words`, which holds at least the row's worst case
/// (three words per residual). Returns the bytes of `words` read.
#[inline(always)]
fn fast_row(plan: &[Coded], x: &mut [u32; STATES], words: &[u8], row: &mut [i32]) -> usize {
    let mut p = 0usize;
    let [mut x0, mut x1, mut x2, mut x3] = *x;
    let mut groups = plan.chunks_exact(STATES);
    for g in &mut groups {
        let (a, b, c, d) = (&g[0], &g[1], &g[2], &g[3]);
        let (ja, jb, jc, jd) = (a.j, b.j, c.j, d.j);
        let qa = fast_residual(&mut x0, a, words, &mut p);
        let qb = fast_residual(&mut x1, b, words, &mut p);
        let qc = fast_residual(&mut x2, c, words, &mut p);
        let qd = fast_residual(&mut x3, d, words, &mut p);
        row[ja] = qa;
        row[jb] = qb;
        row[jc] = qc;
        row[jd] = qd;
    }
    for (col, xs) in groups.remainder().iter().zip([&mut x0, &mut x1, &mut x2]) {
        row[col.j] = fast_residual(xs, col, words, &mut p);
    }
    *x = [x0, x1, x2, x3];
    p
}

/// Whether a segment with these columns has a stream at all (some model is not 0).
pub fn has_stream(columns: &[ColumnCoding]) -> bool {
    columns.iter().any(|c| c.model != 0)
}

/// Where a [`RowDecoder`] stands between two rows: its four states and the words it
/// has read. Saved after some row, it lets a second pass resume decoding there
/// ([`RowDecoder::resume`]) without decoding the rows before it again.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RowPosition {
    /// The four rANS states.
    pub states: [u32; STATES],
    /// 16-bit words read so far.
    pub words_read: usize,
}

/// Decodes a predictive segment's stream (spec 5.3.5) one row of residuals at a time,
/// so that a reader never holds more than one row of them (spec 7.2).
///
/// The stream's rules are checked where they apply: the initial states by
/// [`RowDecoder::new`] (R-PRED-6), a stream that runs out by [`RowDecoder::next_row`]
/// (R-PRED-7), words left over and the final states by [`RowDecoder::finish`]
/// (R-PRED-8). Errors carry the spec's codes and offsets, the same as
/// [`decode_residuals`]. Memory: O(columns), whatever the row count.
pub struct RowDecoder<'a> {
    /// The predicted columns with a nonzero model, in column order.
    plan: Vec<Coded>,
    rd: StreamReader<'a>,
    x: [u32; STATES],
    /// Absolute offset of the stream (its first state).
    at: u64,
}

impl<'a> RowDecoder<'a> {
    /// A decoder at the first row of `stream` (the payload after the float block, at
    /// absolute offset `at`), for the predicted columns `columns`. The caller has
    /// checked the stream's length (R-PRED-4): empty when no column has a model,
    /// else 16 bytes plus an even count. Fails with `BAD_STREAM` on an initial state
    /// below `2^16` (R-PRED-6).
    pub fn new(columns: &[ColumnCoding], stream: &'a [u8], at: u64) -> Result<Self, SibError> {
        RowDecoder::new_to(columns, stream, at, None)
    }

    /// [`RowDecoder::new`], writing the residual of column `j` into `row[slots[j]]`
    /// instead of `row[j]` (`slots` a permutation of the columns), so that a caller
    /// can lay a row out in the order it consumes it.
    pub fn new_to(columns: &[ColumnCoding], stream: &'a [u8], at: u64, slots: Option<&[usize]>) -> Result<Self, SibError> {
        let mut dec = RowDecoder::resume_to(columns, stream, at, RowPosition { states: [STATE_LOW; STATES], words_read: 0 }, slots);
        if dec.plan.is_empty() {
            return Ok(dec);
        }
        if stream.len() < STREAM_HEAD {
            return err(ErrorCode::BadLength, at, format!("predictive stream is {} bytes, at least {STREAM_HEAD} needed", stream.len()));
        }
        for i in 0..STATES {
            let s = u32::from_le_bytes([stream[4 * i], stream[4 * i + 1], stream[4 * i + 2], stream[4 * i + 3]]);
            if s < STATE_LOW {
                return err(ErrorCode::BadStream, at + 4 * i as u64, format!("rANS state {i} starts at {s}, below 2^16"));
            }
            dec.x[i] = s;
        }
        Ok(dec)
    }

    /// A decoder that continues at `pos`, a [`RowDecoder::position`] taken on the same
    /// stream (whose checks up to there have passed).
    pub fn resume(columns: &[ColumnCoding], stream: &'a [u8], at: u64, pos: RowPosition) -> Self {
        RowDecoder::resume_to(columns, stream, at, pos, None)
    }

    /// [`RowDecoder::resume`] with the row layout of [`RowDecoder::new_to`].
    pub fn resume_to(columns: &[ColumnCoding], stream: &'a [u8], at: u64, pos: RowPosition, slots: Option<&[usize]>) -> Self {
        // Only the columns that code something (the others stay 0); the i-th of them
        // uses state i % 4, so groups of four run four independent chains.
        let plan: Vec<Coded> = columns
            .iter()
            .enumerate()
            .filter(|(_, col)| col.model != 0 && (col.model as usize) < MODEL_COUNT)
            .map(|(j, col)| Coded { j: slots.map_or(j, |s| s[j]), cum: &MODELS[col.model as usize - 1], start: &SEARCH_START[col.model as usize - 1] })
            .collect();
        let words = if plan.is_empty() { &stream[..0] } else { stream.get(STREAM_HEAD..).unwrap_or(&[]) };
        RowDecoder { plan, rd: StreamReader { words, pos: pos.words_read, short: false }, x: pos.states, at }
    }

    /// Where the decoder stands (between two rows).
    pub fn position(&self) -> RowPosition {
        RowPosition { states: self.x, words_read: self.rd.pos }
    }

    /// Whether the stream codes anything (some column's model is not 0).
    pub fn has_stream(&self) -> bool {
        !self.plan.is_empty()
    }

    /// Decode the next row: writes the residual of every predicted column with a
    /// nonzero model into `row[j]` (`row` has one entry per predicted column; entries
    /// of model-0 columns are left as they are, so a row zeroed once stays right).
    /// Fails with `BAD_STREAM` at the end of the payload when the stream runs out
    /// (R-PRED-7).
    #[inline]
    pub fn next_row(&mut self, row: &mut [i32]) -> Result<(), SibError> {
        if self.plan.is_empty() {
            return Ok(());
        }
        // A residual reads at most three words (its symbol's, and two for 17 to 23
        // raw bits): when the row's worst case is left, the row runs the loop that
        // never looks for the stream's end (the common case: all rows but the last
        // few). Both loops read the same words in the same order.
        let worst = 3 * self.plan.len();
        let from = 2 * self.rd.pos;
        if let Some(words) = self.rd.words.get(from..from + 2 * worst) {
            let used = fast_row(&self.plan, &mut self.x, words, row);
            self.rd.pos += used / 2;
            return Ok(());
        }
        let rd = &mut self.rd;
        let [mut x0, mut x1, mut x2, mut x3] = self.x;
        let mut groups = self.plan.chunks_exact(STATES);
        for g in &mut groups {
            row[g[0].j] = rd.residual(&mut x0, &g[0]);
            row[g[1].j] = rd.residual(&mut x1, &g[1]);
            row[g[2].j] = rd.residual(&mut x2, &g[2]);
            row[g[3].j] = rd.residual(&mut x3, &g[3]);
        }
        for (col, xs) in groups.remainder().iter().zip([&mut x0, &mut x1, &mut x2]) {
            row[col.j] = rd.residual(xs, col);
        }
        self.x = [x0, x1, x2, x3];
        if rd.short {
            return err(ErrorCode::BadStream, self.at + (STREAM_HEAD + rd.words.len()) as u64, "rANS stream ends before the last residual");
        }
        Ok(())
    }

    /// After the last row: every word read and every state back at `2^16`
    /// (R-PRED-8), else `BAD_STREAM` at the first unread word or at the state's field.
    pub fn finish(&self) -> Result<(), SibError> {
        if self.plan.is_empty() {
            return Ok(());
        }
        let words = self.rd.words;
        if 2 * self.rd.pos != words.len() {
            return err(
                ErrorCode::BadStream,
                self.at + (STREAM_HEAD + 2 * self.rd.pos) as u64,
                format!("{} bytes of rANS stream left after the last residual", words.len() - 2 * self.rd.pos),
            );
        }
        for (i, &s) in self.x.iter().enumerate() {
            if s != STATE_LOW {
                return err(
                    ErrorCode::BadStream,
                    self.at + 4 * i as u64,
                    format!("rANS state {i} ends at {s}, not 2^16: the stream does not decode to these residuals"),
                );
            }
        }
        Ok(())
    }
}

/// Bytes of residuals a decoder keeps from its checking pass over a predictive
/// segment's stream (rows from the first on), so that a segment whose residuals fit
/// is decoded once; a larger segment is decoded a second time from where the cache
/// ends ([`RowPosition`]). A constant: the decoder's memory stays one chunk + O(m) +
/// this, whatever the segment declares.
pub const RESIDUAL_CACHE_BYTES: usize = 1 << 20;

/// Check a predictive segment's whole stream (spec 5.3.5, every rule from R-PRED-6 to
/// R-PRED-8) without keeping its residuals: one row at a time through `row` (one
/// entry per predicted column). The first `cache.len() / columns.len()` rows are
/// kept in `cache` (row by row). Returns the position after the cached rows, where
/// a second pass resumes. Memory: O(columns), whatever the row count.
pub fn check_stream(columns: &[ColumnCoding], rows: usize, stream: &[u8], at: u64, cache: &mut [i32], row: &mut [i32]) -> Result<RowPosition, SibError> {
    let c = columns.len();
    let mut dec = RowDecoder::new(columns, stream, at)?;
    let cached = cache.len().checked_div(c).map_or(0, |q| q.min(rows));
    for r in 0..cached {
        dec.next_row(&mut cache[r * c..(r + 1) * c])?;
    }
    let resume = dec.position();
    for _ in cached..rows {
        dec.next_row(row)?;
    }
    dec.finish()?;
    Ok(resume)
}

/// [`check_stream`] for a reader that keeps the first `cache_rows` rows: they are
/// appended to `cache` (cleared first; row by row, column `j` at `slots[j]`, model-0
/// columns 0), with no zeroing pass over the cache. `row` has one entry per predicted
/// column, zero at every model-0 column's slot.
#[allow(clippy::too_many_arguments)]
pub fn check_stream_into(
    columns: &[ColumnCoding],
    rows: usize,
    stream: &[u8],
    at: u64,
    slots: &[usize],
    cache: &mut Vec<i32>,
    cache_rows: usize,
    row: &mut [i32],
) -> Result<RowPosition, SibError> {
    let mut dec = RowDecoder::new_to(columns, stream, at, Some(slots))?;
    let cached = cache_rows.min(rows);
    cache.clear();
    cache.reserve_exact(cached * row.len());
    for _ in 0..cached {
        dec.next_row(row)?;
        cache.extend_from_slice(row);
    }
    let resume = dec.position();
    for _ in cached..rows {
        dec.next_row(row)?;
    }
    dec.finish()?;
    Ok(resume)
}

/// Decode the residuals of a predictive segment (spec 5.3.5): `rows x columns.len()`
/// values, row by row, into `out` (cleared first). `stream` is the payload after the
/// float block, starting at absolute offset `at`. Checks every rule of the stream:
/// initial states, words running out, words left over, final states.
///
/// This materializes `rows × columns` values (up to 268 MB for one segment of a
/// 3 kB payload whose columns are on model 0): readers with a memory bound use
/// [`RowDecoder`] or [`check_stream`] instead.
pub fn decode_residuals(columns: &[ColumnCoding], rows: usize, stream: &[u8], at: u64, out: &mut Vec<i32>) -> Result<(), SibError> {
    out.clear();
    let c = columns.len();
    let mut dec = RowDecoder::new(columns, stream, at)?;
    for r in 0..rows {
        // Grown a row at a time: allocation keeps step with the rows decoded.
        out.resize((r + 1) * c, 0);
        dec.next_row(&mut out[r * c..])?;
    }
    dec.finish()
}

/// Why residuals cannot be coded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unencodable {
    /// A column of model 0 has a nonzero residual.
    NonzeroInZeroModel {
        /// Row of the residual.
        row: usize,
        /// Predicted column of the residual.
        column: usize,
    },
    /// `|q| > MAX_ABS_RESIDUAL`.
    TooLarge {
        /// Row of the residual.
        row: usize,
        /// Predicted column of the residual.
        column: usize,
    },
    /// A model id over 240.
    BadModel {
        /// The predicted column.
        column: usize,
    },
}

/// Whether every model is defined and every residual codable: `|q|` within
/// [`MAX_ABS_RESIDUAL`] and 0 in every model-0 column (both stream writers, modes 2
/// and 3, code the same residuals).
pub(crate) fn check_encodable(columns: &[ColumnCoding], residuals: &[i32]) -> Result<(), Unencodable> {
    let c = columns.len();
    for (j, col) in columns.iter().enumerate() {
        if col.model as usize >= MODEL_COUNT {
            return Err(Unencodable::BadModel { column: j });
        }
    }
    for (i, &q) in residuals.iter().enumerate() {
        let (row, column) = (i / c.max(1), i % c.max(1));
        if q.unsigned_abs() > MAX_ABS_RESIDUAL {
            return Err(Unencodable::TooLarge { row, column });
        }
        if q != 0 && columns[column].model == 0 {
            return Err(Unencodable::NonzeroInZeroModel { row, column });
        }
    }
    Ok(())
}

/// Encode residuals (`rows x columns.len()`, row by row) into a stream that
/// [`decode_residuals`] reads back exactly. Empty when no column has a model.
pub fn encode_residuals(columns: &[ColumnCoding], rows: usize, residuals: &[i32]) -> Result<Vec<u8>, Unencodable> {
    let c = columns.len();
    assert_eq!(residuals.len(), rows * c, "encode_residuals: residual count");
    check_encodable(columns, residuals)?;
    if !has_stream(columns) {
        return Ok(Vec::new());
    }
    // rANS encodes in reverse decoding order; words come out reversed.
    let mut x = [STATE_LOW; STATES];
    let mut words: Vec<u16> = Vec::new();
    let put = |x: &mut u32, words: &mut Vec<u16>, x_max: u64| {
        if *x as u64 >= x_max {
            words.push(*x as u16);
            *x >>= 16;
        }
    };
    let put_uniform = |x: &mut u32, words: &mut Vec<u16>, bits: u32, v: u32| {
        put(x, words, 1u64 << (32 - bits));
        *x = (*x << bits) | v;
    };
    // State of each column: its rank among the columns with a model, mod 4.
    let mut state_of = vec![0usize; c];
    for (rank, j) in (0..c).filter(|&j| columns[j].model != 0).enumerate() {
        state_of[j] = rank % STATES;
    }
    for i in (0..rows * c).rev() {
        let j = i % c;
        let col = columns[j];
        if col.model == 0 {
            continue;
        }
        let st = &mut x[state_of[j]];
        let (s, bits, raw) = symbol_of(residuals[i]);
        // Raw bits were decoded after the symbol, so they are encoded before it; the
        // high part of a long raw value was decoded last, so it is encoded first.
        if bits > 16 {
            put_uniform(st, &mut words, bits - 16, raw >> 16);
            put_uniform(st, &mut words, 16, raw & 0xFFFF);
        } else if bits > 0 {
            put_uniform(st, &mut words, bits, raw);
        }
        let cum = &MODELS[col.model as usize - 1];
        let (start, f) = (cum[s] as u32, (cum[s + 1] - cum[s]) as u32);
        put(st, &mut words, (f as u64) << 17);
        *st = ((*st / f) << PROB_BITS) + (*st % f) + start;
    }
    let mut out = Vec::with_capacity(STREAM_HEAD + 2 * words.len());
    for s in x {
        out.extend_from_slice(&s.to_le_bytes());
    }
    for w in words.iter().rev() {
        out.extend_from_slice(&w.to_le_bytes());
    }
    Ok(out)
}

/// Rebuild one row of a predictive segment: for each coded column `j >= F`,
/// `P[col] := predict(P1, P2) + q * step` (spec 5.3.2). `prev` holds `P2` per column and
/// is updated to the old `P1`.
#[inline]
pub fn apply_row(pose: &mut [f32], cols: &[u16], columns: &[ColumnCoding], steps: &[f32], prev: &mut [f32], residuals: &[i32]) {
    for ((((&c, col), &step), p2), &q) in cols.iter().zip(columns).zip(steps).zip(prev.iter_mut()).zip(residuals) {
        let p1 = pose[c as usize];
        let v = col.predictor.predict(p1, *p2) + q as f32 * step;
        *p2 = p1;
        pose[c as usize] = v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn models_are_normalised_and_cover_every_symbol() {
        for cum in MODELS.iter() {
            assert_eq!(cum[0], 0);
            assert_eq!(cum[SYMBOLS] as u32, PROB_SCALE);
            assert!(cum.windows(2).all(|w| w[1] > w[0]), "every symbol has frequency >= 1");
        }
    }

    #[test]
    fn models_match_the_spec_check_value() {
        let spec = include_str!("../spec/SIB.md");
        let want = format!("is `0x{:08X}`", models_crc());
        assert!(spec.contains(&want), "spec/SIB.md 5.3.3 must publish the models' CRC-32: {want}");
    }

    #[test]
    fn step_mantissas_are_the_nearest_binary32_values() {
        for (i, &bits) in STEP_MANTISSA_BITS.iter().enumerate() {
            let want = (i as f64 / 8.0).exp2();
            let got = f32::from_bits(bits) as f64;
            let ulp = f32::EPSILON as f64;
            assert!((got - want).abs() <= 0.5 * ulp * want.max(1.0), "2^({i}/8): {got} vs {want}");
        }
        assert_eq!(step_of_code(128), 1.0);
        assert_eq!(step_of_code(0), 2f32.powi(-16));
    }

    #[test]
    fn direct_residual_table_matches_the_alphabet() {
        for (s, &q) in DIRECT_RESIDUAL.iter().enumerate() {
            assert_eq!(q, residual_of(s, 0));
            assert_eq!(symbol_of(q), (s, 0, 0));
        }
    }

    #[test]
    fn symbols_round_trip_every_residual_class() {
        for q in (-70000..=70000).chain([MAX_ABS_RESIDUAL as i32, -(MAX_ABS_RESIDUAL as i32), 1 << 23, -(1 << 23)]) {
            let (s, bits, raw) = symbol_of(q);
            assert!(s < SYMBOLS);
            assert!(raw < (1u32 << bits) || bits == 0);
            assert_eq!(residual_of(s, raw), q, "q = {q}");
        }
    }

    #[test]
    fn residuals_round_trip_through_the_stream() {
        let columns: Vec<ColumnCoding> =
            (0..7u8).map(|j| ColumnCoding { step_code: 100, predictor: Predictor::Previous, model: if j == 3 { 0 } else { 1 + j * 34 } }).collect();
        let rows = 300;
        let mut seed = 12345u64;
        let residuals: Vec<i32> = (0..rows * 7)
            .map(|i| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                if i % 7 == 3 {
                    0
                } else {
                    let r = (seed >> 33) as i32;
                    match r % 10 {
                        0 => r % 5_000_000,
                        1..=3 => r % 40,
                        _ => r % 3,
                    }
                }
            })
            .collect();
        let stream = encode_residuals(&columns, rows, &residuals).unwrap();
        let mut back = Vec::new();
        decode_residuals(&columns, rows, &stream, 0, &mut back).unwrap();
        assert_eq!(back, residuals);
        // One word fewer: the stream runs out (or decodes wrongly); one more: words left.
        let mut short = stream.clone();
        short.truncate(stream.len() - 2);
        assert_eq!(decode_residuals(&columns, rows, &short, 0, &mut back).unwrap_err().code, ErrorCode::BadStream);
        let mut long = stream.clone();
        long.extend_from_slice(&[0, 0]);
        assert_eq!(decode_residuals(&columns, rows, &long, 0, &mut back).unwrap_err().code, ErrorCode::BadStream);
    }
}
