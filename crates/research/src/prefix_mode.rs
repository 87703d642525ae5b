//! A candidate segment mode, measured here and not in the spec: SIB 1.1's predictive
//! rows with the rANS stream replaced by static prefix codes (issue 14, part 1).
//!
//! docs/results.md ("Why ≤ 20 Ir/value is out of reach with the spec's 15-bit rANS
//! models") counts why mode 2 cannot decode at 20 instructions per value: one rANS
//! step yields one residual and costs ~20 instructions before the value is predicted.
//! This module measures the proposal made there, so that a spec change (section 11)
//! starts from numbers:
//!
//! - **Kept from mode 2:** the columns' `step_code`, `predictor` and `model` bytes,
//!   the float block, the residual alphabet (spec 5.3.4, escapes with their raw bits)
//!   and the reconstruction (5.3.2) bit for bit, so the frames are mode 2's frames.
//! - **Changed:** each model `1..=240` becomes a canonical prefix code over its 71
//!   symbols and four symbols for runs of 2, 4, 8 and 16 zeros ([`code_lengths`]:
//!   Huffman on [`symbol_weights_integer`], lengths limited to [`MAX_CODE_BITS`]). The stream
//!   is column-major: every row of the first predicted column with a model other than
//!   0, then the next; each residual (or run) is its code, then (escapes) its `E` raw
//!   bits, most significant bit first; the stream ends with zero bits up to a byte.
//! - **Decoding:** a [`WINDOW_BITS`]-bit window indexes a per-model table whose entry
//!   holds up to 16 residuals and the bits they take (~4.4 values per look-up on
//!   35_01). Every column's residuals are decoded first (one byte each, escapes on
//!   the side: `rows × columns` bytes of scratch per segment), then the columns are
//!   rebuilt four at a time, four with the same predictor, in loops specialised to it.
//!
//! Measured in docs/results.md (section "A mode that reaches it, measured"), with
//! `examples/prefix_mode.rs`.
//!
//! `docs/proposals/prefix-mode.md` writes this mode up as a spec section would (mode
//! 3, SIB 1.3) and settles the points below, which this code does not implement: the
//! bit lengths a streaming decoder needs to start every column of a row (counted in
//! [`SizeReport`] as an option, 4 bytes per column), how a decoder reads the last bytes of a stream
//! (here the stream carries [`STREAM_SLACK`] zero bytes in memory, not counted), how
//! the residual scratch fits spec 7.2's memory bound (a cap and a second pass, as
//! mode 2's residual cache does), how cheap the tables must be to build (265,000
//! instructions and 42 KiB per model here), and the rejection of hostile streams (this
//! decoder trusts its encoder: it is not a reader of untrusted bytes).

use sibap::predictive::{residual_of, step_of_code, symbol_of, ColumnCoding, Predictor, MODELS, SYMBOLS as MODE2_SYMBOLS};
use sibap::{FileHeader, SegmentBody, SibFile};
use std::sync::OnceLock;

/// The longest code (15 bits, spec 5.4.3) and the CRC-32 of every model's code
/// lengths, as the format crate states them. 15 bits keep any code within the 32 bits
/// this bit reader holds before a read (an escape's raw bits, up to 23, are read after
/// a refill).
pub use sibap::prefix::{CODE_LENGTHS_CRC, MAX_CODE_BITS};
/// Bits of the multi-symbol look-up window.
pub const WINDOW_BITS: u32 = 11;
/// Zero bytes kept after a stream in memory, so that the bit reader's 4-byte refills,
/// which run up to 8 bytes ahead of what is consumed, stay inside it (not part of the
/// coded size).
pub const STREAM_SLACK: usize = 8;

/// The extra symbols: runs of `ZERO_RUNS[i]` residuals 0 in one column, symbol
/// `ZERO_RUN + i`. Mode 2's models give `q = 0` probabilities up to 0.99, where a
/// prefix code spends a whole bit per value on what rANS codes in a fraction of one.
pub const ZERO_RUNS: [usize; 4] = [2, 4, 8, 16];
/// The first run symbol.
pub const ZERO_RUN: usize = MODE2_SYMBOLS;
/// Symbols of a prefix code: mode 2's 71, then the runs.
pub const SYMBOLS: usize = MODE2_SYMBOLS + ZERO_RUNS.len();

/// Zeros a symbol stands for (0 for a nonzero residual, 1 for the lone zero).
fn zeros_of(s: usize) -> usize {
    match s {
        0 => 1,
        _ if s >= ZERO_RUN => ZERO_RUNS[s - ZERO_RUN],
        _ => 0,
    }
}

/// The symbols a run of `len` zeros is coded with, longest first (greedy: as many runs
/// of 16 as fit, then the binary digits of the rest).
fn run_symbols(mut len: usize, mut emit: impl FnMut(usize)) {
    let longest = ZERO_RUNS.len() - 1;
    while len >= ZERO_RUNS[longest] {
        emit(ZERO_RUN + longest);
        len -= ZERO_RUNS[longest];
    }
    // The shorter runs are powers of two: the binary digits of what is left.
    for i in (0..longest).rev() {
        if len >= ZERO_RUNS[i] {
            emit(ZERO_RUN + i);
            len -= ZERO_RUNS[i];
        }
    }
    if len == 1 {
        emit(0);
    }
}

/// Residuals a window entry can hold (a run of zeros fills them).
const PER_ENTRY: usize = 16;

/// What one window (the next [`WINDOW_BITS`] bits) decodes to: the residuals whose
/// codes lie wholly inside it, at most [`PER_ENTRY`]. `count == 0`: the first code is
/// an escape, longer than the window, or a run longer than an entry, decoded the slow
/// way.
#[derive(Clone, Copy, Debug, Default)]
struct Entry {
    /// Bits the residuals take.
    bits: u8,
    /// How many residuals (the rest of `residuals` is 0).
    count: u8,
    /// The first code alone: its bits, the residuals it stands for, and its symbol
    /// (for a column's last rows, and for an escape whose code fits the window:
    /// `count == 0` and `first_bits != 0`).
    first_bits: u8,
    first_count: u8,
    first_symbol: u8,
    /// The residuals, copied out whole whatever `count` is.
    residuals: [i8; PER_ENTRY],
}

/// One model's canonical prefix code.
#[derive(Clone, Debug)]
pub struct PrefixCode {
    /// Code length of every symbol, `1..=MAX_CODE_BITS`.
    pub lengths: [u8; SYMBOLS],
    /// The code of every symbol (its `lengths[s]` low bits).
    pub codes: [u32; SYMBOLS],
    /// Canonical decoding: per length, the first code, the codes of that length, and
    /// where its symbols start in `sorted`.
    first_code: [u32; MAX_CODE_BITS as usize + 1],
    count: [u32; MAX_CODE_BITS as usize + 1],
    offset: [u32; MAX_CODE_BITS as usize + 1],
    sorted: [u8; SYMBOLS],
    /// The multi-symbol window table, `2^WINDOW_BITS` entries.
    window: Box<[Entry]>,
}

/// The weight of each symbol under model `id` (1..=240): its expected count per
/// nonzero residual when the model's residuals are independent, so that zero runs are
/// geometric with the model's `p0`, and parsed by `run_symbols`. With `Q = p0^16`: a
/// run of 16 is expected `Q / (1 − Q)` times, and the rest of a run is `r` (`0..16`)
/// with probability `(1 − p0) p0^r / (1 − Q)`, coded by its binary digits. Computed in
/// `f64` and scaled by 2^40; [`symbol_weights_integer`] is the same in integers, as
/// the proposal defines it.
pub fn symbol_weights(id: u8) -> [u64; SYMBOLS] {
    let cum = &MODELS[id as usize - 1];
    let p = |s: usize| (cum[s + 1] - cum[s]) as f64 / 32768.0;
    let p0 = p(0);
    let mut e = [0f64; SYMBOLS];
    for (s, x) in e.iter_mut().enumerate().take(MODE2_SYMBOLS).skip(1) {
        *x = p(s) / (1.0 - p0);
    }
    let longest = *ZERO_RUNS.last().expect("runs");
    let q16 = p0.powi(longest as i32);
    e[ZERO_RUN + ZERO_RUNS.len() - 1] = q16 / (1.0 - q16);
    let mut p_rest = (1.0 - p0) / (1.0 - q16);
    for rest in 0..longest {
        run_symbols(rest, |s| e[s] += p_rest);
        p_rest *= p0;
    }
    e.map(|x| ((x * (1u64 << 40) as f64) as u64).max(1))
}

/// [`symbol_weights`] in integer arithmetic only, as a spec would define it
/// (`docs/proposals/prefix-mode.md`): with `f0` the model's frequency of `q = 0` and
/// `D = 2^15 − f0`, every weight scaled by 2^40 and every division truncating,
///
/// - a nonzero residual's symbol `s`: `f[s] · 2^40 / D`;
/// - `P[0] = 2^40`, `P[k + 1] = P[k] · f0 / 2^15` (so `P[k] ≈ p0^k · 2^40`), `Q = P[16]`;
/// - the run of 16: `Q · 2^40 / (2^40 − Q)`;
/// - each rest `r = 0..16` adds `D · P[r] · 2^25 / (2^40 − Q)` to each symbol of its
///   binary digits (`run_symbols`: 8, 4, 2, and the lone zero);
/// - then every weight is at least 1.
///
/// It gives the same code lengths as the `f64` definition for every model (test
/// `integer_weights_give_the_same_codes`), so the sizes measured with either are equal.
pub fn symbol_weights_integer(id: u8) -> [u64; SYMBOLS] {
    let cum = &MODELS[id as usize - 1];
    let f = |s: usize| (cum[s + 1] - cum[s]) as u128;
    let one = 1u128 << 40;
    let f0 = f(0);
    let d = (1u128 << 15) - f0;
    let mut e = [0u128; SYMBOLS];
    for (s, x) in e.iter_mut().enumerate().take(MODE2_SYMBOLS).skip(1) {
        *x = f(s) * one / d;
    }
    let longest = *ZERO_RUNS.last().expect("runs");
    let mut power = [0u128; 17];
    power[0] = one;
    for k in 0..16 {
        power[k + 1] = (power[k] * f0) >> 15;
    }
    let q = power[longest];
    e[ZERO_RUN + ZERO_RUNS.len() - 1] = q * one / (one - q);
    for (rest, &pr) in power.iter().enumerate().take(longest) {
        let w = d * pr * (1 << 25) / (one - q);
        run_symbols(rest, |s| e[s] += w);
    }
    e.map(|x| (x as u64).max(1))
}

/// Code lengths of model `id` (1..=240): the format crate's (`sibap::prefix`, spec
/// 5.4.3: Huffman on [`symbol_weights_integer`], limited to [`MAX_CODE_BITS`]).
pub fn code_lengths(id: u8) -> [u8; SYMBOLS] {
    sibap::prefix::CODE_LENGTHS[id as usize - 1]
}

impl PrefixCode {
    /// The code of model `id` (1..=240), with its decoding tables.
    pub fn new(id: u8) -> PrefixCode {
        let lengths = code_lengths(id);
        let max = MAX_CODE_BITS as usize;
        let mut count = [0u32; MAX_CODE_BITS as usize + 1];
        for &l in &lengths {
            count[l as usize] += 1;
        }
        let (mut first_code, mut offset) = ([0u32; MAX_CODE_BITS as usize + 1], [0u32; MAX_CODE_BITS as usize + 1]);
        let (mut code, mut at) = (0u32, 0u32);
        for len in 1..=max {
            code = (code + count[len - 1]) << 1;
            first_code[len] = code;
            offset[len] = at;
            at += count[len];
        }
        let mut sorted = [0u8; SYMBOLS];
        let mut codes = [0u32; SYMBOLS];
        let mut next = offset;
        for len in 1..=max {
            for s in 0..SYMBOLS {
                if lengths[s] as usize == len {
                    let k = next[len];
                    sorted[k as usize] = s as u8;
                    codes[s] = first_code[len] + (k - offset[len]);
                    next[len] += 1;
                }
            }
        }
        let mut pc = PrefixCode { lengths, codes, first_code, count, offset, sorted, window: Box::new([]) };
        pc.window = pc.build_window();
        pc
    }

    /// The symbol whose code is the `len`-bit value `code`, if one is (canonical
    /// decoding a bit at a time, as a checking reader does it).
    pub fn symbol_of_code(&self, code: u32, len: usize) -> Option<usize> {
        let i = code.wrapping_sub(self.first_code[len]);
        (i < self.count[len]).then(|| self.sorted[(self.offset[len] + i) as usize] as usize)
    }

    /// The symbol whose code starts `peek` (the next `MAX_CODE_BITS` bits, first bit
    /// highest) and its length.
    #[inline]
    #[cfg(test)]
    fn symbol(&self, peek: u32) -> (usize, u32) {
        self.symbol_from(peek, 1)
    }

    /// [`PrefixCode::symbol`] knowing that the code is at least `shortest` bits long.
    #[inline]
    fn symbol_from(&self, peek: u32, shortest: u32) -> (usize, u32) {
        for len in shortest..=MAX_CODE_BITS {
            let code = peek >> (MAX_CODE_BITS - len);
            let k = code.wrapping_sub(self.first_code[len as usize]);
            if k < self.count[len as usize] {
                return (self.sorted[(self.offset[len as usize] + k) as usize] as usize, len);
            }
        }
        unreachable!("a complete code decodes every bit pattern")
    }

    /// The symbol and length of each window's first code (length 0: longer than the
    /// window).
    fn first_codes(&self) -> Vec<(usize, u32)> {
        let size = 1usize << WINDOW_BITS;
        let mut single = vec![(0usize, 0u32); size];
        for s in 0..SYMBOLS {
            let len = self.lengths[s] as u32;
            if len <= WINDOW_BITS {
                let lo = (self.codes[s] << (WINDOW_BITS - len)) as usize;
                single[lo..lo + (1 << (WINDOW_BITS - len))].fill((s, len));
            }
        }
        single
    }

    /// The window table. Depth first over the code sequences that fit in a window:
    /// the windows that start with one sequence are one aligned block, so every
    /// window is written once (a few tens of thousands of instructions, against
    /// ~330,000 for decoding each window's codes one by one).
    fn build_window(&self) -> Box<[Entry]> {
        let single = self.first_codes();
        let mut window = vec![Entry::default(); single.len()];
        fill_windows(&single, &mut window, 0, 0, Entry::default());
        window.into_boxed_slice()
    }
}

/// Fill the block of windows that start at `start` with the codes of `prefix` (which
/// take `used` bits): each window gets `prefix` and as many of the codes after it as
/// fit (a code past the window, an escape, or more residuals than an entry holds ends
/// the entry).
fn fill_windows(single: &[(usize, u32)], window: &mut [Entry], start: usize, used: u32, prefix: Entry) {
    let mask = single.len() - 1;
    let end = start + (1usize << (WINDOW_BITS - used));
    let mut w = start;
    while w < end {
        let (s, len) = single[(w << used) & mask];
        let count = if s >= ZERO_RUN || s == 0 { zeros_of(s) } else { 1 };
        let fits = len != 0 && used + len <= WINDOW_BITS && !(31..ZERO_RUN).contains(&s) && prefix.count as usize + count <= PER_ENTRY;
        if !fits {
            window[w] = prefix;
            if prefix.count == 0 && len != 0 {
                // An escape whose code fits: the slow path starts from its symbol.
                (window[w].first_bits, window[w].first_count, window[w].first_symbol) = (len as u8, 1, s as u8);
            }
            w += 1;
            continue;
        }
        let mut next = prefix;
        if s < ZERO_RUN {
            // A run's residuals are 0 already.
            next.residuals[next.count as usize] = residual_of(s, 0) as i8;
        }
        next.count += count as u8;
        next.bits += len as u8;
        if prefix.count == 0 {
            (next.first_bits, next.first_count, next.first_symbol) = (len as u8, count as u8, s as u8);
        }
        fill_windows(single, window, w, used + len, next);
        w += 1 << (WINDOW_BITS - used - len);
    }
}

/// The codes of every model, built on first use and kept for the process (42 KiB of
/// window table per model: a client builds each once, whatever it decodes).
pub fn code(id: u8) -> &'static PrefixCode {
    static CODES: OnceLock<Vec<OnceLock<PrefixCode>>> = OnceLock::new();
    let all = CODES.get_or_init(|| (0..240).map(|_| OnceLock::new()).collect());
    all[id as usize - 1].get_or_init(|| PrefixCode::new(id))
}

/// Writes bits most significant first.
struct BitWriter {
    bytes: Vec<u8>,
    acc: u64,
    len: u32,
}

impl BitWriter {
    fn put(&mut self, value: u32, bits: u32) {
        debug_assert!(bits <= 32);
        self.acc = self.acc << bits | value as u64 & ((1u64 << bits) - 1);
        self.len += bits;
        while self.len >= 8 {
            self.len -= 8;
            self.bytes.push((self.acc >> self.len) as u8);
        }
    }
    fn finish(mut self) -> Vec<u8> {
        if self.len > 0 {
            self.bytes.push((self.acc << (8 - self.len)) as u8);
        }
        self.bytes
    }
}

/// One predictive segment in the candidate mode.
#[derive(Clone, Debug)]
pub struct PrefixSegment {
    /// First frame, rows and anchor, as in the SIB segment.
    pub first_frame: u32,
    pub rows: u16,
    pub anchor: Option<Vec<f32>>,
    /// Per predicted column: step, predictor, model (mode 2's bytes).
    pub columns: Vec<ColumnCoding>,
    /// `rows × F` float differences, row by row (mode 2's float block).
    pub floats: Vec<f32>,
    /// The prefix-coded stream, followed by [`STREAM_SLACK`] zero bytes.
    pub stream: Vec<u8>,
}

impl PrefixSegment {
    /// Coded bytes of the stream (without the in-memory slack).
    pub fn stream_len(&self) -> usize {
        self.stream.len() - STREAM_SLACK
    }
}

/// A SIB 1.1 file whose predictive segments are in the candidate mode.
#[derive(Clone, Debug)]
pub struct PrefixFile {
    pub header: FileHeader,
    pub segments: Vec<PrefixSegment>,
}

/// Why a file cannot be converted.
#[derive(Debug, thiserror::Error)]
pub enum ConvertError {
    #[error("segment {0} is not predictive (the candidate mode replaces mode 2 only)")]
    NotPredictive(usize),
}

/// The stream of one segment's residuals (`rows × columns.len()`, row by row).
pub fn encode_stream(columns: &[ColumnCoding], rows: usize, residuals: &[i32]) -> Vec<u8> {
    let c = columns.len();
    let mut w = BitWriter { bytes: Vec::new(), acc: 0, len: 0 };
    for (j, col) in columns.iter().enumerate().filter(|(_, col)| col.model != 0) {
        let pc = code(col.model);
        let mut t = 0;
        while t < rows {
            let q = residuals[t * c + j];
            if q == 0 {
                let run = (t..rows).take_while(|&u| residuals[u * c + j] == 0).count();
                run_symbols(run, |s| w.put(pc.codes[s], pc.lengths[s] as u32));
                t += run;
                continue;
            }
            let (s, bits, raw) = symbol_of(q);
            w.put(pc.codes[s], pc.lengths[s] as u32);
            if bits > 0 {
                w.put(raw, bits);
            }
            t += 1;
        }
    }
    let mut out = w.finish();
    out.resize(out.len() + STREAM_SLACK, 0);
    out
}

impl PrefixFile {
    /// The same file with every predictive segment's stream re-coded.
    pub fn from_sib(file: &SibFile) -> Result<PrefixFile, ConvertError> {
        let mut segments = Vec::with_capacity(file.segments.len());
        for (i, seg) in file.segments.iter().enumerate() {
            let SegmentBody::Predictive { columns, floats, residuals, .. } = &seg.body else {
                return Err(ConvertError::NotPredictive(i));
            };
            segments.push(PrefixSegment {
                first_frame: seg.first_frame,
                rows: seg.rows,
                anchor: seg.anchor.clone(),
                columns: columns.clone(),
                floats: floats.clone(),
                stream: encode_stream(columns, seg.rows as usize, residuals),
            });
        }
        Ok(PrefixFile { header: file.header.clone(), segments })
    }

    /// Decoded values: `n × M`, frame by frame.
    pub fn value_count(&self) -> usize {
        self.header.frame_count as usize * self.header.source_dofs as usize
    }

    /// Decode every frame into `out` (`n × M` values). `scratch` holds one column's
    /// residuals (grown to the longest segment, reused across calls).
    pub fn decode_into(&self, out: &mut [f32], scratch: &mut Scratch) {
        let h = &self.header;
        let big_m = h.source_dofs as usize;
        let f = h.fdf as usize;
        let cols = &h.column_order;
        assert_eq!(out.len(), self.value_count());
        let mut pose = h.initial_pose.clone();
        out[..big_m].copy_from_slice(&pose);
        let uncoded: Vec<usize> = {
            let mut coded = vec![false; big_m];
            cols.iter().for_each(|&c| coded[c as usize] = true);
            (0..big_m).filter(|&k| !coded[k]).collect()
        };
        for seg in &self.segments {
            let rows = seg.rows as usize;
            let first = seg.first_frame as usize;
            let block = &mut out[first * big_m..(first + rows) * big_m];
            if let Some(a) = &seg.anchor {
                for (j, &c) in cols.iter().enumerate() {
                    pose[c as usize] = a[j];
                }
            }
            // DOFs outside the mask keep their initial value in every row.
            for &k in &uncoded {
                let v = pose[k];
                block.iter_mut().skip(k).step_by(big_m).for_each(|x| *x = v);
            }
            for (j, &c) in cols[..f].iter().enumerate() {
                let k = c as usize;
                let mut v = pose[k];
                for t in 0..rows {
                    v += seg.floats[t * f + j];
                    block[t * big_m + k] = v;
                }
                pose[k] = v;
            }
            // The chunk's CRC-32, which a SIB decoder checks before the segment's rows.
            let mut crc = crc32fast::Hasher::new();
            crc.update(&seg.stream[..seg.stream_len()]);
            seg.floats.iter().for_each(|v| crc.update(&v.to_le_bytes()));
            std::hint::black_box(crc.finalize());
            // Every column's residuals first (the stream is column-major)...
            let c = seg.columns.len();
            let lane = rows + PER_ENTRY;
            scratch.residuals.resize(c * lane, 0);
            scratch.escapes.resize_with(c, Vec::new);
            let mut bits = BitReader::new(&seg.stream);
            for (j, col) in seg.columns.iter().enumerate() {
                let q = &mut scratch.residuals[j * lane..(j + 1) * lane];
                scratch.escapes[j].clear();
                if col.model == 0 {
                    q.fill(0);
                } else {
                    let whole = decode_column(code(col.model), &mut bits, rows, q, &mut scratch.escapes[j]);
                    debug_assert!(whole, "an encoder's stream");
                }
            }
            // ...then the columns four at a time, each four with one predictor: four
            // independent chains of additions per row instead of one.
            scratch.order.clear();
            scratch.order.extend(0..c);
            scratch.order.sort_by_key(|&j| seg.columns[j].predictor as u8);
            let mut groups = scratch.order.chunk_by(|&a, &b| seg.columns[a].predictor == seg.columns[b].predictor);
            for group in &mut groups {
                let predictor = seg.columns[group[0]].predictor;
                let mut fours = group.chunks_exact(4);
                for four in &mut fours {
                    let js: [usize; 4] = four.try_into().expect("four columns");
                    rebuild(predictor, js, &seg.columns, &cols[f..], &mut pose, scratch, rows, block, big_m);
                }
                for &j in fours.remainder() {
                    rebuild(predictor, [j], &seg.columns, &cols[f..], &mut pose, scratch, rows, block, big_m);
                }
            }
        }
    }
}

/// A decoder's working memory, reused across segments and files: one segment's
/// residuals, column by column (escapes apart).
#[derive(Default)]
pub struct Scratch {
    /// Per predicted column, `rows + PER_ENTRY` residuals up to 127 in magnitude; 0 at
    /// an escape.
    residuals: Vec<i8>,
    /// Per predicted column, `(row, residual)` of every escape, in row order.
    escapes: Vec<Vec<(usize, i32)>>,
    /// The predicted columns sorted by predictor.
    order: Vec<usize>,
}

/// Rebuild the `N` predicted columns `js` (one predictor) of a segment.
#[allow(clippy::too_many_arguments)]
#[inline]
fn rebuild<const N: usize>(
    predictor: Predictor,
    js: [usize; N],
    columns: &[ColumnCoding],
    cols: &[u16],
    pose: &mut [f32],
    scratch: &Scratch,
    rows: usize,
    block: &mut [f32],
    stride: usize,
) {
    let lane = rows + PER_ENTRY;
    let ks = js.map(|j| cols[j] as usize);
    let steps = js.map(|j| step_of_code(columns[j].step_code));
    let q = js.map(|j| &scratch.residuals[j * lane..j * lane + rows]);
    let escapes = js.map(|j| &scratch.escapes[j][..]);
    let last = match predictor {
        Predictor::Previous => rebuild_lanes(|p1, _| p1, steps, ks.map(|k| pose[k]), q, escapes, block, ks, stride),
        Predictor::HalfSlope => rebuild_lanes(|p1, p2| p1 + (p1 - p2) * 0.5, steps, ks.map(|k| pose[k]), q, escapes, block, ks, stride),
        Predictor::Slope => rebuild_lanes(|p1, p2| p1 + (p1 - p2), steps, ks.map(|k| pose[k]), q, escapes, block, ks, stride),
    };
    for (k, v) in ks.into_iter().zip(last) {
        pose[k] = v;
    }
}

/// Reads bits most significant first: `buf` holds the next `avail` bits from its top,
/// and is refilled 32 bits at a time so that at least 32 are there before every
/// look-up (an escape takes at most 15 + 23 bits, read in two steps).
struct BitReader<'a> {
    bytes: &'a [u8],
    next: usize,
    buf: u64,
    avail: u32,
}

impl<'a> BitReader<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        let mut r = BitReader { bytes, next: 0, buf: 0, avail: 0 };
        r.refill();
        r
    }
    /// Keeps `avail >= 32`. It reads at most 8 bytes past what was consumed, and
    /// nothing is consumed past the stream, so [`STREAM_SLACK`] bytes are enough.
    #[inline(always)]
    fn refill(&mut self) {
        if self.avail < 32 {
            let w: [u8; 4] = self.bytes[self.next..self.next + 4].try_into().expect("4 bytes");
            self.buf |= (u32::from_be_bytes(w) as u64) << (32 - self.avail);
            self.avail += 32;
            self.next += 4;
        }
    }
    #[inline(always)]
    fn consume(&mut self, bits: u32) {
        self.buf <<= bits;
        self.avail -= bits;
        self.refill();
    }
    /// The next `bits` bits (at most 32), consumed.
    #[inline(always)]
    fn take(&mut self, bits: u32) -> u32 {
        let v = (self.buf >> (64 - bits)) as u32;
        self.consume(bits);
        v
    }
    /// Bits consumed so far.
    #[cfg(test)]
    fn position(&self) -> usize {
        self.next * 8 - self.avail as usize
    }
}

/// [`slow_residual`] into row `t` of `q` or, past an `i8`, into `escapes`. Returns the
/// rows it fills.
#[inline(always)]
fn slow_into(pc: &PrefixCode, e: &Entry, bits: &mut BitReader, t: usize, q: &mut [i8], escapes: &mut Vec<(usize, i32)>) -> usize {
    let (r, n) = slow_residual(pc, e, bits);
    if let Ok(small) = i8::try_from(r) {
        q[t..t + PER_ENTRY].fill(0);
        q[t] = small;
    } else {
        q[t] = 0;
        escapes.push((t, r));
    }
    n
}

/// One symbol the slow way: the code of a window entry `e` with no residuals (an
/// escape whose code it holds, else the canonical decoding of a code longer than the
/// window), then an escape's raw bits. Returns the residual and how many rows it
/// stands for (a run: its length).
#[inline(never)]
fn slow_residual(pc: &PrefixCode, e: &Entry, bits: &mut BitReader) -> (i32, usize) {
    let (s, len) = if e.count == 0 && e.first_bits != 0 {
        (e.first_symbol as usize, e.first_bits as u32)
    } else {
        pc.symbol_from((bits.buf >> (64 - MAX_CODE_BITS)) as u32, if e.count == 0 { WINDOW_BITS + 1 } else { 1 })
    };
    bits.consume(len);
    if s >= ZERO_RUN {
        return (0, zeros_of(s));
    }
    let raw = if s > 30 { bits.take(4 + (s as u32 - 31) / 2) } else { 0 };
    (residual_of(s, raw), 1)
}

/// Decode `rows` residuals of one column into `q` (which has [`PER_ENTRY`] entries of
/// slack) and `escapes`. False if a run of zeros goes past the column's last row (a
/// stream no encoder writes; a decoder would report `BAD_STREAM`).
#[inline]
fn decode_column(pc: &PrefixCode, bits: &mut BitReader, rows: usize, q: &mut [i8], escapes: &mut Vec<(usize, i32)>) -> bool {
    let window = &pc.window[..1 << WINDOW_BITS];
    let mut t = 0;
    while t < rows {
        let e = &window[(bits.buf >> (64 - WINDOW_BITS)) as usize];
        let n = e.count as usize;
        if n == 0 || t + n > rows {
            // An escape or a long code; or an entry that runs past the column's last
            // row (the rows after it belong to the next column): its first code only.
            if n != 0 && t + e.first_count as usize <= rows {
                q[t..t + PER_ENTRY].copy_from_slice(&e.residuals);
                t += e.first_count as usize;
                bits.consume(e.first_bits as u32);
            } else {
                t += slow_into(pc, e, bits, t, q, escapes);
            }
            continue;
        }
        q[t..t + PER_ENTRY].copy_from_slice(&e.residuals);
        t += n;
        bits.consume(e.bits as u32);
    }
    t == rows
}

/// Rebuild `N` predicted columns with one predictor (spec 5.3.2, the same binary32
/// operations: `predict(P1, P2) + q × step`) into `block[t·stride + ks[i]]`, from `p1`
/// (their values before the segment; `P2 = P1` at the first row). Escapes replace the
/// residuals of their rows. Returns the last values.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn rebuild_lanes<const N: usize>(
    predict: impl Fn(f32, f32) -> f32 + Copy,
    steps: [f32; N],
    p1: [f32; N],
    q: [&[i8]; N],
    escapes: [&[(usize, i32)]; N],
    block: &mut [f32],
    ks: [usize; N],
    stride: usize,
) -> [f32; N] {
    let rows = q[0].len();
    assert!(ks.iter().all(|&k| k < stride) && q.iter().all(|x| x.len() == rows) && block.len() == rows * stride);
    let mut state = (p1, p1);
    let mut next_escape = [0usize; N];
    let mut from = 0;
    loop {
        // Rows up to the next escape of any lane go through the tight loop.
        let until = (0..N).map(|i| escapes[i].get(next_escape[i]).map_or(rows, |e| e.0)).min().unwrap_or(rows);
        rebuild_run(predict, steps, &mut state, q.map(|x| &x[from..until]), &mut block[from * stride..until * stride], ks, stride);
        if until == rows {
            return state.0;
        }
        let (p1, p2) = &mut state;
        for i in 0..N {
            let r = match escapes[i].get(next_escape[i]) {
                Some(&(row, r)) if row == until => {
                    next_escape[i] += 1;
                    r
                }
                _ => q[i][until] as i32,
            };
            let v = predict(p1[i], p2[i]) + r as f32 * steps[i];
            (p2[i], p1[i]) = (p1[i], v);
            block[until * stride + ks[i]] = v;
        }
        from = until + 1;
    }
}

/// [`rebuild_lanes`] between escapes. `state` is `(P1, P2)` per lane.
#[inline(always)]
fn rebuild_run<const N: usize>(
    predict: impl Fn(f32, f32) -> f32,
    steps: [f32; N],
    state: &mut ([f32; N], [f32; N]),
    q: [&[i8]; N],
    block: &mut [f32],
    ks: [usize; N],
    stride: usize,
) {
    let (mut p1, mut p2) = *state;
    let rows = block.len() / stride;
    // Stated up front so that the loop carries one bounds check per row, not per value.
    assert!(q.iter().all(|x| x.len() >= rows) && ks.iter().all(|&k| k < stride));
    for t in 0..rows {
        let row = &mut block[t * stride..(t + 1) * stride];
        for i in 0..N {
            let v = predict(p1[i], p2[i]) + q[i][t] as f32 * steps[i];
            (p2[i], p1[i]) = (p1[i], v);
            row[ks[i]] = v;
        }
    }
    *state = (p1, p2);
}

/// Sizes of one file in mode 2 and in the candidate mode.
#[derive(Clone, Copy, Debug, Default)]
pub struct SizeReport {
    /// The SIB 1.1 file.
    pub sib_bytes: usize,
    /// Its rANS streams.
    pub rans_stream_bytes: usize,
    /// The candidate mode's streams.
    pub prefix_stream_bytes: usize,
    /// Predicted columns with a model other than 0, over all segments (each would
    /// need a 4-byte bit length for a decoder that streams row by row).
    pub coded_columns: usize,
}

impl SizeReport {
    /// The file in the candidate mode: mode 2's bytes with its streams swapped.
    pub fn prefix_bytes(&self) -> usize {
        self.sib_bytes - self.rans_stream_bytes + self.prefix_stream_bytes
    }
    /// The same with a 4-byte bit length per coded column.
    pub fn prefix_bytes_with_lengths(&self) -> usize {
        self.prefix_bytes() + 4 * self.coded_columns
    }
}

/// Measure a SIB 1.1 file whose segments are all predictive.
pub fn size_report(sib: &[u8], file: &SibFile, prefix: &PrefixFile) -> SizeReport {
    let mut r = SizeReport { sib_bytes: sib.len(), ..Default::default() };
    for (seg, p) in file.segments.iter().zip(&prefix.segments) {
        if let SegmentBody::Predictive { columns, residuals, .. } = &seg.body {
            r.rans_stream_bytes += sibap::predictive::encode_residuals(columns, seg.rows as usize, residuals).map_or(0, |s| s.len());
            r.coded_columns += columns.iter().filter(|c| c.model != 0).count();
        }
        r.prefix_stream_bytes += p.stream_len();
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_weights_give_the_same_codes() {
        let mut differ = Vec::new();
        for id in 1..=240u8 {
            let (a, b) = (symbol_weights(id), symbol_weights_integer(id));
            // Within rounding of each other (truncated powers of p0 against f64 sums).
            for s in 0..SYMBOLS {
                let (x, y) = (a[s] as f64, b[s] as f64);
                assert!((x - y).abs() <= 1e-6 * x.max(y) + 16.0, "model {id} symbol {s}: {x} vs {y}");
            }
            if sibap::prefix::code_lengths_of(&a) != sibap::prefix::code_lengths_of(&b) {
                differ.push(id);
            }
        }
        assert!(differ.is_empty(), "models whose code lengths differ: {differ:?}");
    }

    /// The code lengths of the 240 models, 75 bytes each, model 1 first, pinned by
    /// their CRC-32 as spec 5.3.3 pins the rANS tables (the value the proposal in
    /// docs/proposals/prefix-mode.md gives).
    #[test]
    fn code_lengths_crc_is_pinned() {
        let mut h = crc32fast::Hasher::new();
        for id in 1..=240u8 {
            h.update(&code_lengths(id));
        }
        let crc = h.finalize();
        assert_eq!(crc, CODE_LENGTHS_CRC, "got {crc:#010X}");
    }

    #[test]
    fn every_model_has_a_complete_code_within_the_limit() {
        for id in 1..=240u8 {
            let l = code_lengths(id);
            assert!(l.iter().all(|&x| (1..=MAX_CODE_BITS as u8).contains(&x)), "model {id}: {l:?}");
            // Kraft equality: every bit pattern starts a code (no invalid stream).
            let kraft: u64 = l.iter().map(|&x| 1u64 << (MAX_CODE_BITS - x as u32)).sum();
            assert_eq!(kraft, 1 << MAX_CODE_BITS, "model {id}");
            // Heavier symbols never get longer codes.
            let w = symbol_weights_integer(id);
            for a in 0..SYMBOLS {
                for b in 0..SYMBOLS {
                    if w[a] > w[b] {
                        assert!(l[a] <= l[b], "model {id}: symbols {a} and {b}");
                    }
                }
            }
        }
    }

    /// The window table the straightforward way: each window's codes decoded one by one.
    fn reference_window(pc: &PrefixCode) -> Vec<Entry> {
        let single = pc.first_codes();
        let size = single.len();
        let mut window = vec![Entry::default(); size];
        for (w, e) in window.iter_mut().enumerate() {
            let mut used = 0u32;
            while (e.count as usize) < PER_ENTRY {
                let (s, len) = single[(w << used) & (size - 1)];
                if len == 0 || used + len > WINDOW_BITS || (31..ZERO_RUN).contains(&s) {
                    if e.count == 0 && len != 0 {
                        (e.first_bits, e.first_count, e.first_symbol) = (len as u8, 1, s as u8);
                    }
                    break;
                }
                let n = if s >= ZERO_RUN || s == 0 { zeros_of(s) } else { 1 };
                if e.count as usize + n > PER_ENTRY {
                    break;
                }
                if s < ZERO_RUN {
                    e.residuals[e.count as usize] = residual_of(s, 0) as i8;
                }
                if e.count == 0 {
                    (e.first_bits, e.first_count, e.first_symbol) = (len as u8, n as u8, s as u8);
                }
                e.count += n as u8;
                used += len;
            }
            e.bits = used as u8;
        }
        window
    }

    #[test]
    fn window_tables_equal_the_reference() {
        for id in 1..=240u8 {
            let pc = code(id);
            let reference = reference_window(pc);
            for (w, (a, b)) in pc.window.iter().zip(&reference).enumerate() {
                let key = |e: &Entry| (e.bits, e.count, e.first_bits, e.first_count, e.first_symbol, e.residuals);
                assert_eq!(key(a), key(b), "model {id} window {w:#x}");
            }
        }
    }

    #[test]
    fn window_entries_agree_with_the_canonical_decoder() {
        for id in [1u8, 17, 100, 200, 240] {
            let pc = code(id);
            for w in 0..1u32 << WINDOW_BITS {
                let e = pc.window[w as usize];
                let n = e.count as usize;
                let mut peek = (w as u64) << (64 - WINDOW_BITS);
                let (mut used, mut i) = (0, 0);
                while i < n {
                    let (s, len) = pc.symbol((peek >> (64 - MAX_CODE_BITS)) as u32);
                    if s >= ZERO_RUN {
                        let n = zeros_of(s);
                        assert!(e.residuals[i..i + n].iter().all(|&r| r == 0), "model {id} window {w:#x}");
                        i += n;
                    } else {
                        assert!(s <= 30);
                        assert_eq!(residual_of(s, 0), e.residuals[i] as i32, "model {id} window {w:#x}");
                        i += 1;
                    }
                    peek <<= len;
                    used += len;
                }
                assert_eq!(i, n);
                assert!(e.residuals[n..].iter().all(|&r| r == 0));
                assert_eq!(used, e.bits as u32, "model {id} window {w:#x}");
                if n < PER_ENTRY {
                    // The next code does not fit, or is an escape.
                    let (s, len) = pc.symbol((peek >> (64 - MAX_CODE_BITS)) as u32);
                    let run_without_room = s >= ZERO_RUN && n + zeros_of(s) > PER_ENTRY;
                    assert!((31..ZERO_RUN).contains(&s) || used + len > WINDOW_BITS || run_without_room, "model {id} window {w:#x}");
                }
            }
        }
    }

    proptest::proptest! {
        #[test]
        fn streams_round_trip(models in proptest::collection::vec(0u8..=240, 1..6), rows in 1usize..40, seed in 0u64..u64::MAX) {
            let columns: Vec<ColumnCoding> = models.iter().map(|&model| ColumnCoding { step_code: 100, predictor: Predictor::Slope, model }).collect();
            let c = columns.len();
            let mut x = seed | 1;
            let residuals: Vec<i32> = (0..rows * c).map(|i| {
                x ^= x << 13; x ^= x >> 7; x ^= x << 17;
                if columns[i % c].model == 0 { return 0 }
                match x % 8 { 0 => (x >> 8) as i32 % (1 << 24), 1 => (x >> 8) as i32 % 300, 2 | 3 => (x >> 8) as i32 % 4, _ => 0 }
            }).collect();
            let stream = encode_stream(&columns, rows, &residuals);
            let mut bits = BitReader::new(&stream);
            let mut q = vec![0; rows + PER_ENTRY];
            let mut escapes = Vec::new();
            for (j, col) in columns.iter().enumerate().filter(|(_, col)| col.model != 0) {
                escapes.clear();
                proptest::prop_assert!(decode_column(code(col.model), &mut bits, rows, &mut q, &mut escapes));
                for &(t, r) in &escapes {
                    proptest::prop_assert!(r.unsigned_abs() > 127);
                    proptest::prop_assert_eq!(q[t], 0);
                    q[t] = 0;
                }
                for t in 0..rows {
                    let got = escapes.iter().find(|e| e.0 == t).map_or(q[t] as i32, |e| e.1);
                    proptest::prop_assert_eq!(got, residuals[t * c + j]);
                }
            }
            proptest::prop_assert_eq!(bits.position().div_ceil(8), stream.len() - STREAM_SLACK);
        }
    }

    proptest::proptest! {
        /// Four lanes with escapes anywhere give each column's straightforward
        /// reconstruction, bit for bit.
        #[test]
        fn lanes_with_escapes_equal_the_scalar_reconstruction(
            predictor in 0u8..3,
            rows in 1usize..30,
            qs in proptest::collection::vec(-127i8..=127, 4 * 30),
            escape_rows in proptest::collection::vec((0usize..4, 0usize..30, -5_000_000i32..5_000_000), 0..8),
            p1 in proptest::array::uniform4(-100f32..100.0),
        ) {
            let predictor = Predictor::from_code(predictor).expect("0..3");
            let steps = [0.01f32, 0.37, 1.0, 3.5];
            let stride = 6;
            let ks = [4usize, 0, 5, 2];
            let q: Vec<&[i8]> = (0..4).map(|i| &qs[i * 30..i * 30 + rows]).collect();
            let mut escapes: Vec<Vec<(usize, i32)>> = vec![Vec::new(); 4];
            for &(i, t, r) in &escape_rows {
                if t < rows && !escapes[i].iter().any(|e| e.0 == t) {
                    escapes[i].push((t, r));
                }
            }
            escapes.iter_mut().for_each(|e| e.sort());
            let mut block = vec![f32::NAN; rows * stride];
            let predict = move |a: f32, b: f32| predictor.predict(a, b);
            let q4: [&[i8]; 4] = [q[0], q[1], q[2], q[3]];
            let e4: [&[(usize, i32)]; 4] = [&escapes[0], &escapes[1], &escapes[2], &escapes[3]];
            let last = rebuild_lanes(predict, steps, p1, q4, e4, &mut block, ks, stride);
            for i in 0..4 {
                let (mut a, mut b) = (p1[i], p1[i]);
                for t in 0..rows {
                    let r = escapes[i].iter().find(|e| e.0 == t).map_or(q[i][t] as i32, |e| e.1);
                    let v = predictor.predict(a, b) + r as f32 * steps[i];
                    (b, a) = (a, v);
                    proptest::prop_assert_eq!(block[t * stride + ks[i]].to_bits(), v.to_bits(), "lane {} row {}", i, t);
                }
                proptest::prop_assert_eq!(last[i].to_bits(), a.to_bits());
            }
        }
    }

    #[test]
    fn decodes_the_demo_walk_to_mode_2_frames_bit_for_bit() {
        let motion = sibap_motion::demo::walk();
        let opts = sibap_encoder::predictive::PredictiveOptions::default();
        let encoded = sibap_encoder::predictive::encode_predictive(&motion, &opts).expect("the demo encodes");
        let file = SibFile::read(&encoded.bytes, &Default::default()).expect("a valid file");
        let prefix = PrefixFile::from_sib(&file).expect("all predictive");
        let expected = sibap::decode(&encoded.bytes, Default::default()).expect("decodes").frames;
        let mut out = vec![f32::NAN; prefix.value_count()];
        prefix.decode_into(&mut out, &mut Scratch::default());
        assert_eq!(out.len(), expected.len());
        let differ = out.iter().zip(&expected).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
        assert_eq!(differ, 0, "values that differ from the SIB decoder's");
        let r = size_report(&encoded.bytes, &file, &prefix);
        assert!(r.prefix_stream_bytes > 0 && r.rans_stream_bytes > 0);
    }
}
