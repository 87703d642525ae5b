//! The owned model's own reader of mode-3 streams (SIB 1.4), written from spec
//! section 5.4 alone so that the model reader and the reference decoder
//! (`crate::prefix`) are two implementations that check each other, as
//! `model_rans.rs` is for mode 2.
//!
//! Simple on purpose, and built differently from the reference: a model's code
//! lengths are computed when a segment first uses the model (5.4.2 weights in `u128`,
//! 5.4.3's Huffman by repeatedly picking the two least nodes, the T.81 K.3 limit),
//! and a code is read one bit at a time with the canonical counts per length (no
//! look-up table, no window of bits). Only mode 2's frequency tables (5.3.3) and
//! residual alphabet (5.3.4) are shared.

#[allow(unused_imports)]
use crate::prelude::*;

use crate::error::{err, ErrorCode, SibError};
use crate::predictive::{residual_of, ColumnCoding, MODELS, MODEL_COUNT};

/// The 71 residual symbols of 5.3.4; symbols 71..=74 are the run symbols (5.4.1).
const RESIDUAL_SYMBOLS: usize = 71;
const SYMBOLS: usize = 75;
/// Longest code (5.4.3 step 2).
const MAX_LEN: usize = 15;
/// Huffman nodes: 75 leaves and 74 new nodes.
const NODES: usize = 2 * SYMBOLS - 1;

/// The weights of 5.4.2 for model `id` (`1..=240`), written as the spec writes them.
fn weights(id: u8) -> [u128; SYMBOLS] {
    let cum = &MODELS[id as usize - 1];
    let f = |s: usize| u128::from(cum[s + 1] - cum[s]);
    let one: u128 = 1 << 40;
    let d = (1 << 15) - f(0);
    let mut w = [0u128; SYMBOLS];
    for (s, ws) in w.iter_mut().enumerate().take(RESIDUAL_SYMBOLS).skip(1) {
        *ws = f(s) * one / d;
    }
    let mut p = [0u128; 17];
    p[0] = one;
    for k in 0..16 {
        p[k + 1] = (p[k] * f(0)) >> 15;
    }
    let q = p[16];
    w[74] = q * one / (one - q);
    for (r, &pr) in p.iter().enumerate().take(16) {
        let v = d * pr * (1 << 25) / (one - q);
        for (digit, s) in [(8, 73), (4, 72), (2, 71), (1, 0)] {
            if r & digit != 0 {
                w[s] += v;
            }
        }
    }
    w.map(|x| x.max(1))
}

/// The code lengths of 5.4.3 steps 1-3 for the weights `w`.
fn lengths_of(w: &[u128; SYMBOLS]) -> [u8; SYMBOLS] {
    // Step 1. Nodes are numbered leaves first (by symbol), then new nodes in the
    // order they are made, so the spec's order among equal weights is the number's.
    let mut weight = [0u128; NODES];
    weight[..SYMBOLS].copy_from_slice(w);
    let mut parent = [0usize; NODES];
    let mut live: Vec<usize> = (0..SYMBOLS).collect();
    for made in SYMBOLS..NODES {
        let mut take = || {
            let i = (0..live.len()).min_by_key(|&i| (weight[live[i]], live[i])).unwrap_or(0);
            live.swap_remove(i)
        };
        let (a, b) = (take(), take());
        weight[made] = weight[a] + weight[b];
        parent[a] = made;
        parent[b] = made;
        live.push(made);
    }
    // A node is made after its children, so depths follow from the root down;
    // bits[d] counts the leaves with d ancestors (at most 74).
    let mut depth = [0usize; NODES];
    let mut bits = [0u32; NODES];
    for n in (0..NODES - 1).rev() {
        depth[n] = depth[parent[n]] + 1;
    }
    for &d in &depth[..SYMBOLS] {
        bits[d] += 1;
    }
    // Step 2, ITU-T T.81 K.3: lift pairs of the deepest leaves until none is deeper
    // than 15.
    for d in (MAX_LEN + 1..NODES).rev() {
        while bits[d] > 0 {
            let Some(j) = (0..=d - 2).rev().find(|&j| bits[j] > 0) else { break };
            bits[d] -= 2;
            bits[d - 1] += 1;
            bits[j + 1] += 2;
            bits[j] -= 1;
        }
    }
    // Step 3: by decreasing weight (ties: increasing symbol), the shortest lengths first.
    let mut order: [usize; SYMBOLS] = core::array::from_fn(|s| s);
    order.sort_by_key(|&s| (core::cmp::Reverse(w[s]), s));
    let mut lengths = [0u8; SYMBOLS];
    let mut next = order.iter();
    for (len, &count) in bits.iter().enumerate().take(MAX_LEN + 1).skip(1) {
        for &s in next.by_ref().take(count as usize) {
            lengths[s] = len as u8;
        }
    }
    lengths
}

/// A canonical code (5.4.3 step 4) in the form a bit-at-a-time reader needs: how many
/// codes each length has, and the symbols in canonical order (by length, then symbol).
#[derive(Clone)]
struct Code {
    count: [u16; MAX_LEN + 1],
    symbols: [u8; SYMBOLS],
}

impl Code {
    /// The code of model `id`. Under `std` each is built once per process: the build
    /// (weights, Huffman) costs this reader more than reading a short segment, and the
    /// fuzz targets run it on every input.
    fn of(id: u8) -> Code {
        #[cfg(feature = "std")]
        {
            use std::sync::OnceLock;
            static CODES: [OnceLock<Code>; MODEL_COUNT - 1] = [const { OnceLock::new() }; MODEL_COUNT - 1];
            CODES[id as usize - 1].get_or_init(|| Code::build(id)).clone()
        }
        #[cfg(not(feature = "std"))]
        Code::build(id)
    }

    fn build(id: u8) -> Code {
        let lengths = lengths_of(&weights(id));
        let mut count = [0u16; MAX_LEN + 1];
        for &l in &lengths {
            count[l as usize] += 1;
        }
        let mut symbols = [0u8; SYMBOLS];
        let mut canonical = (0..SYMBOLS as u8).collect::<Vec<_>>();
        canonical.sort_by_key(|&s| (lengths[s as usize], s));
        symbols.copy_from_slice(&canonical);
        Code { count, symbols }
    }

    /// The symbol whose code the next bits are, `None` if the stream ends first.
    /// The codes of length `len` are the numbers `first .. first + count[len]`, and
    /// `first` for `len + 1` is `(first + count[len]) << 1` (step 4).
    fn read(&self, bits: &mut Bits<'_>) -> Option<usize> {
        let (mut code, mut first, mut index) = (0u32, 0u32, 0usize);
        for &count in &self.count[1..] {
            code |= bits.bit()?;
            let count = u32::from(count);
            if code - first < count {
                return Some(self.symbols[index + (code - first) as usize] as usize);
            }
            index += count as usize;
            first = (first + count) << 1;
            code <<= 1;
        }
        // Unreachable: every code is complete (5.4.3), so 15 bits always end a code.
        None
    }
}

/// The codes of the models a segment's columns use, each built once.
struct Codes {
    /// Per model id, 1 + its index in `built`; 0: not in use. (On the heap: the
    /// row reader that holds it lives in an enum next to mode 2's.)
    slot: Vec<u8>,
    built: Vec<Code>,
}

impl Codes {
    fn new(columns: &[ColumnCoding]) -> Codes {
        let mut codes = Codes { slot: vec![0; MODEL_COUNT], built: Vec::new() };
        for c in columns {
            let id = c.model as usize;
            // (A model above 240 gets no code: the caller has rejected it, [R-PRED-3].)
            if id != 0 && id < MODEL_COUNT && codes.slot[id] == 0 {
                codes.built.push(Code::of(c.model));
                codes.slot[id] = codes.built.len() as u8;
            }
        }
        codes
    }

    fn get(&self, model: u8) -> Option<&Code> {
        let slot = *self.slot.get(model as usize)?;
        self.built.get((slot as usize).checked_sub(1)?)
    }
}

/// The stream's bits, most significant bit of each byte first (5.4.4).
struct Bits<'a> {
    bytes: &'a [u8],
    /// The next bit's index (`u64`: eight times a byte count).
    pos: u64,
}

impl Bits<'_> {
    fn bit(&mut self) -> Option<u32> {
        let byte = *self.bytes.get(usize::try_from(self.pos >> 3).ok()?)?;
        let b = (byte >> (7 - (self.pos & 7))) & 1;
        self.pos += 1;
        Some(u32::from(b))
    }

    /// `n` raw bits, most significant first.
    fn raw(&mut self, n: u32) -> Option<u32> {
        (0..n).try_fold(0, |v, _| Some((v << 1) | self.bit()?))
    }
}

/// One item of a column (5.4.4).
enum Item {
    Residual(i32),
    /// A run symbol: this many residuals 0.
    Zeros(usize),
}

/// The next item, `None` if the stream ends inside it ([R-PFX-3]).
fn read_item(code: &Code, bits: &mut Bits<'_>) -> Option<Item> {
    let s = code.read(bits)?;
    Some(if s >= RESIDUAL_SYMBOLS {
        Item::Zeros(1 << (s - 70))
    } else if s >= 31 {
        let e = 4 + (s as u32 - 31) / 2;
        Item::Residual(residual_of(s, bits.raw(e)?))
    } else {
        Item::Residual(residual_of(s, 0))
    })
}

/// Read the whole stream in the order of 5.4.5 steps 4-5: the columns with a model
/// in increasing `j`, each row's items in turn, then the padding and what follows.
/// `start(j, bit)` hears where column `j` begins, `put(t, j, q)` every residual read
/// (runs of zeros are not reported). `stream` is at absolute offset `at`.
fn read_stream(
    columns: &[ColumnCoding],
    rows: usize,
    stream: &[u8],
    at: u64,
    codes: &Codes,
    mut start: impl FnMut(usize, u64),
    mut put: impl FnMut(usize, usize, i32),
) -> Result<(), SibError> {
    let end = at + stream.len() as u64;
    let mut bits = Bits { bytes: stream, pos: 0 };
    for (j, col) in columns.iter().enumerate().filter(|(_, c)| c.model != 0) {
        let Some(code) = codes.get(col.model) else {
            return err(ErrorCode::BadField, at, format!("predicted column {j} has model {} (above 240)", col.model));
        };
        start(j, bits.pos);
        let mut t = 0;
        while t < rows {
            let item_at = at + bits.pos / 8;
            match read_item(code, &mut bits) {
                None => return err(ErrorCode::BadStream, end, format!("the prefix-coded stream ends inside row {t} of predicted column {j}")),
                Some(Item::Residual(q)) => {
                    put(t, j, q);
                    t += 1;
                }
                Some(Item::Zeros(n)) if n > rows - t => {
                    return err(
                        ErrorCode::BadStream,
                        item_at,
                        format!("a run of {n} zeros at row {t} of predicted column {j} passes the last row ({rows} rows)"),
                    );
                }
                Some(Item::Zeros(n)) => t += n,
            }
        }
    }
    // [R-PFX-4]: the rest of the last byte is zero, and no byte follows.
    let used = bits.pos.div_ceil(8);
    if bits.pos % 8 != 0 {
        let last = stream.get((bits.pos / 8) as usize).copied().unwrap_or(0);
        if last & (0xFF >> (bits.pos % 8)) != 0 {
            return err(ErrorCode::BadStream, at + bits.pos / 8, "padding bits after the prefix-coded stream are not 0");
        }
    }
    if used < stream.len() as u64 {
        return err(ErrorCode::BadStream, at + used, format!("{} bytes follow the prefix-coded stream", stream.len() as u64 - used));
    }
    Ok(())
}

/// Decode every residual (`rows x columns.len()`, row by row, 0 at model-0 columns)
/// into `out`, checking the whole stream. The caller has charged `out`'s size to its
/// allocation budget and checked the stream length ([R-PFX-1]).
pub(crate) fn decode_residuals(columns: &[ColumnCoding], rows: usize, stream: &[u8], at: u64, out: &mut Vec<i32>) -> Result<(), SibError> {
    let c = columns.len();
    out.clear();
    out.resize(rows.saturating_mul(c), 0);
    let put = |t: usize, j: usize, q: i32| {
        if let Some(v) = out.get_mut(t * c + j) {
            *v = q;
        }
    };
    read_stream(columns, rows, stream, at, &Codes::new(columns), |_, _| {}, put)
}

/// Check the whole stream without keeping its residuals (memory: the codes in use).
pub(crate) fn check_stream(columns: &[ColumnCoding], rows: usize, stream: &[u8], at: u64) -> Result<(), SibError> {
    read_stream(columns, rows, stream, at, &Codes::new(columns), |_, _| {}, |_, _, _| {})
}

/// Where a column's next item starts, and how many zeros of a run read before it
/// are still to come.
#[derive(Clone, Copy, Default)]
struct Cursor {
    pos: u64,
    zeros: usize,
}

/// Row-by-row residuals of a stream [`check_stream`] accepted, with one [`Cursor`]
/// per column (spec 7.2's bound: `O(columns)`, not `O(rows x columns)`).
pub(crate) struct RowReader<'a> {
    columns: &'a [ColumnCoding],
    stream: &'a [u8],
    codes: Codes,
    cursors: Vec<Cursor>,
}

impl<'a> RowReader<'a> {
    pub(crate) fn new(columns: &'a [ColumnCoding], stream: &'a [u8], rows: usize) -> Self {
        let codes = Codes::new(columns);
        let mut cursors = vec![Cursor::default(); columns.len()];
        // Column-major: a column starts where the previous one ends, so one pass
        // finds every start. (The stream was checked; the outcome is known.)
        let _ = read_stream(columns, rows, stream, 0, &codes, |j, pos| cursors[j].pos = pos, |_, _, _| {});
        RowReader { columns, stream, codes, cursors }
    }

    /// The next row's residuals into `row` (0 at model-0 columns).
    pub(crate) fn next_row(&mut self, row: &mut [i32]) {
        for ((col, cur), q) in self.columns.iter().zip(&mut self.cursors).zip(row.iter_mut()) {
            *q = 0;
            if cur.zeros > 0 {
                cur.zeros -= 1;
                continue;
            }
            let Some(code) = self.codes.get(col.model) else { continue };
            let mut bits = Bits { bytes: self.stream, pos: cur.pos };
            // (`None`, the stream ending, is not possible in a checked stream; a row
            // past the last one then reads 0.)
            match read_item(code, &mut bits) {
                Some(Item::Residual(v)) => *q = v,
                Some(Item::Zeros(n)) => cur.zeros = n - 1,
                None => {}
            }
            cur.pos = bits.pos;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predictive::{symbol_of, Predictor};
    use crate::prefix::{check_prefix_stream, encode_prefix_stream, CodeSet, PrefixCache};
    use proptest::prelude::*;

    const AT: u64 = 1000;

    /// The canonical codes of 5.4.3 step 4, as the spec words it: `(code, length)`.
    fn canonical(lengths: &[u8; SYMBOLS]) -> [(u32, u32); SYMBOLS] {
        let mut count = [0u32; MAX_LEN + 1];
        for &l in lengths {
            count[l as usize] += 1;
        }
        let mut out = [(0, 0); SYMBOLS];
        let mut code = 0;
        for len in 1..=MAX_LEN {
            code = (code + count[len - 1]) << 1;
            for (c, s) in (code..).zip((0..SYMBOLS).filter(|&s| lengths[s] as usize == len)) {
                out[s] = (c, len as u32);
            }
        }
        out
    }

    fn lengths(id: u8) -> [u8; SYMBOLS] {
        lengths_of(&weights(id))
    }

    #[test]
    fn code_lengths_match_the_spec_check_value() {
        let mut h = crc32fast::Hasher::new();
        for id in 1..=240u8 {
            h.update(&lengths(id));
        }
        assert_eq!(h.finalize(), 0x18D4_58FA);
    }

    /// Every code is complete within 15 bits, and the bit-at-a-time reader reads back
    /// every symbol's canonical code (followed by anything) as that symbol, consuming
    /// exactly its length.
    #[test]
    fn every_code_is_complete_and_reads_back() {
        for id in 1..=240u8 {
            let l = lengths(id);
            assert!(l.iter().all(|&l| (1..=15).contains(&l)), "model {id}: {l:?}");
            assert_eq!(l.iter().map(|&l| 1u32 << (15 - l)).sum::<u32>(), 1 << 15, "model {id}: Kraft sum");
            let code = Code::of(id);
            for (s, (c, len)) in canonical(&l).into_iter().enumerate() {
                for tail in [0u32, u32::MAX] {
                    let window = (c << (32 - len)) | (tail >> len);
                    let bytes = window.to_be_bytes();
                    let mut bits = Bits { bytes: &bytes, pos: 0 };
                    assert_eq!(code.read(&mut bits), Some(s), "model {id} symbol {s}");
                    assert_eq!(bits.pos, len as u64);
                }
            }
        }
    }

    /// A small deterministic generator (xorshift).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n.max(1)
        }
    }

    /// Random columns (some of model 0) and residuals with runs of 1..40 zeros, small
    /// values and escapes up to `|q| = 2^24 - 1`, with the reference's stream.
    fn case(seed: u64) -> (Vec<ColumnCoding>, usize, Vec<i32>, Vec<u8>) {
        let mut rng = Rng(seed | 1);
        let c = 1 + rng.below(6) as usize;
        let most = if rng.below(3) == 0 { 200 } else { 24 };
        let rows = 1 + rng.below(most) as usize;
        let columns: Vec<ColumnCoding> = (0..c)
            .map(|_| ColumnCoding {
                step_code: rng.below(256) as u8,
                predictor: Predictor::ALL[rng.below(3) as usize],
                model: if rng.below(4) == 0 { 0 } else { 1 + rng.below(240) as u8 },
            })
            .collect();
        let mut residuals = vec![0i32; rows * c];
        for (j, _) in columns.iter().enumerate().filter(|(_, c)| c.model != 0) {
            let mut t = 0;
            while t < rows {
                let sign = if rng.below(2) == 0 { 1 } else { -1 };
                match rng.below(8) {
                    0 | 1 => t += 1 + rng.below(40) as usize, // a run of zeros
                    2 => {
                        let e = 4 + rng.below(20) as u32;
                        let q = ((1u32 << e) + rng.below(1 << e) as u32).min((1 << 24) - 1);
                        residuals[t * c + j] = sign * q as i32;
                        t += 1;
                    }
                    3 => {
                        residuals[t * c + j] = sign * [15, 16, 31, 32, (1 << 24) - 1][rng.below(5) as usize];
                        t += 1;
                    }
                    _ => {
                        residuals[t * c + j] = rng.below(31) as i32 - 15;
                        t += 1;
                    }
                }
            }
        }
        let stream = encode_prefix_stream(&columns, rows, &residuals).unwrap();
        (columns, rows, residuals, stream)
    }

    type Outcome = Result<Vec<i32>, (ErrorCode, u64)>;

    fn key(e: SibError) -> (ErrorCode, u64) {
        (e.code, e.offset)
    }

    fn reference(columns: &[ColumnCoding], rows: usize, stream: &[u8]) -> Outcome {
        let mut codes = CodeSet::default();
        codes.prepare(columns, rows);
        let (mut cache, mut resume) = (PrefixCache::default(), Vec::new());
        check_prefix_stream(columns, &codes, rows, stream, AT, &mut cache, rows, &mut resume).map_err(key)?;
        // Row by row, as `decode_residuals` gives them.
        let mut read = vec![0; columns.len()];
        let mut out = Vec::with_capacity(rows * columns.len());
        for t in 0..rows {
            for (j, read) in read.iter_mut().enumerate() {
                out.push(cache.column(j).residual(t, read));
            }
        }
        Ok(out)
    }

    fn decoded(columns: &[ColumnCoding], rows: usize, stream: &[u8]) -> Outcome {
        let mut out = Vec::new();
        decode_residuals(columns, rows, stream, AT, &mut out).map(|()| out).map_err(key)
    }

    fn checked(columns: &[ColumnCoding], rows: usize, stream: &[u8]) -> Result<(), (ErrorCode, u64)> {
        check_stream(columns, rows, stream, AT).map_err(key)
    }

    fn by_rows(columns: &[ColumnCoding], rows: usize, stream: &[u8]) -> Vec<i32> {
        let mut reader = RowReader::new(columns, stream, rows);
        let mut out = Vec::new();
        for _ in 0..rows {
            // (Filled with garbage first: next_row sets every entry.)
            let mut row = vec![7; columns.len()];
            reader.next_row(&mut row);
            out.extend(row);
        }
        out
    }

    /// All three entry points against the reference on one stream.
    fn agree(columns: &[ColumnCoding], rows: usize, stream: &[u8]) -> Outcome {
        let want = reference(columns, rows, stream);
        assert_eq!(decoded(columns, rows, stream), want, "decode_residuals, {columns:?}, {rows} rows, {stream:02X?}");
        assert_eq!(checked(columns, rows, stream), want.as_ref().map(|_| ()).map_err(|e| *e), "check_stream");
        if let Ok(r) = &want {
            assert_eq!(&by_rows(columns, rows, stream), r, "RowReader");
        }
        want
    }

    #[test]
    fn round_trips() {
        let (mut escapes, mut runs) = (0, 0);
        for seed in 0..600u64 {
            let (columns, rows, residuals, stream) = case(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15));
            assert_eq!(decoded(&columns, rows, &stream), Ok(residuals.clone()));
            assert_eq!(checked(&columns, rows, &stream), Ok(()));
            assert_eq!(by_rows(&columns, rows, &stream), residuals);
            escapes += residuals.iter().filter(|q| q.unsigned_abs() > 15).count();
            // Runs of at least 2 zeros in coded columns (what the run symbols code).
            let c = columns.len();
            for j in (0..c).filter(|&j| columns[j].model != 0) {
                runs +=
                    (1..rows).filter(|&t| residuals[t * c + j] == 0 && residuals[(t - 1) * c + j] == 0 && (t < 2 || residuals[(t - 2) * c + j] != 0)).count();
            }
        }
        assert!(escapes > 1000 && runs > 1000, "{escapes} escapes, {runs} runs of zeros");
    }

    /// Segments whose every model is 0: no stream, all residuals 0; a byte present is
    /// a byte that follows the (empty) stream.
    #[test]
    fn no_coded_column() {
        let columns = [ColumnCoding { step_code: 3, predictor: Predictor::Slope, model: 0 }; 3];
        assert_eq!(agree(&columns, 5, &[]), Ok(vec![0; 15]));
        assert_eq!(agree(&columns, 5, &[0]), Err((ErrorCode::BadStream, AT)));
    }

    /// Most significant bit first, for hand-made streams.
    #[derive(Default)]
    struct Writer {
        bits: Vec<bool>,
    }
    impl Writer {
        fn put(&mut self, v: u32, n: u32) {
            self.bits.extend((0..n).rev().map(|i| (v >> i) & 1 == 1));
        }
        fn symbol(&mut self, id: u8, s: usize) {
            let (c, len) = canonical(&lengths(id))[s];
            self.put(c, len);
        }
        fn residual(&mut self, id: u8, q: i32) {
            let (s, e, raw) = symbol_of(q);
            self.symbol(id, s);
            self.put(raw, e);
        }
        fn bytes(&self) -> Vec<u8> {
            self.bits.chunks(8).map(|b| b.iter().enumerate().fold(0u8, |v, (i, &x)| v | ((x as u8) << (7 - i)))).collect()
        }
    }

    fn column(model: u8) -> ColumnCoding {
        ColumnCoding { step_code: 100, predictor: Predictor::Previous, model }
    }

    #[test]
    fn a_run_past_the_last_row() {
        // Column 1: residuals, then at its last row a run of 2 whose code starts in one
        // byte and ends in the next (the offset is the byte of its first bit).
        let columns = [column(0), column(37), column(200)];
        let run_len = canonical(&lengths(37))[71].1 as usize;
        assert!(run_len >= 2);
        let mut w = Writer::default();
        let mut rows = 1;
        while w.bits.len() < 8 || w.bits.len() % 8 + run_len <= 8 {
            w.residual(37, [5, -300, 1][rows % 3]);
            rows += 1;
        }
        let first_bit = w.bits.len() as u64;
        w.symbol(37, 71);
        // (Column 2 would follow; the run fails first, and so before the padding.)
        w.put(0x1F, 5);
        let s = w.bytes();
        assert_eq!(agree(&columns, rows, &s), Err((ErrorCode::BadStream, AT + first_bit / 8)));
        // The same run at row 1 fits exactly (rows 1, 2), and then column 2 is read.
        let mut w = Writer::default();
        w.residual(37, 5);
        w.symbol(37, 71);
        for q in [0, 1, 0] {
            w.residual(200, q);
        }
        let s = w.bytes();
        assert_eq!(agree(&columns, 3, &s), Ok(vec![0, 5, 0, 0, 0, 1, 0, 0, 0]));
        // A run of 16 over 15 rows, at a code starting in a later byte.
        let columns = [column(240)];
        let mut w = Writer::default();
        w.residual(240, 1 << 20);
        let first_bit = w.bits.len() as u64;
        w.symbol(240, 74);
        assert!(first_bit >= 8);
        assert_eq!(agree(&columns, 15, &w.bytes()), Err((ErrorCode::BadStream, AT + first_bit / 8)));
    }

    #[test]
    fn a_stream_short_inside_raw_bits_or_a_code() {
        let columns = [column(0), column(120)];
        let mut w = Writer::default();
        w.residual(120, -((1 << 23) + 12345)); // E = 23
        let code_len = canonical(&lengths(120))[70].1 as usize;
        let full = w.bytes();
        // Cut in the raw bits: after the code's last byte, before the raw bits end.
        let cut = code_len.div_ceil(8);
        assert!(8 * cut < code_len + 23);
        assert_eq!(agree(&columns, 1, &full), Ok(vec![0, -((1 << 23) + 12345)]));
        assert_eq!(agree(&columns, 1, &full[..cut]), Err((ErrorCode::BadStream, AT + cut as u64)));
        assert_eq!(agree(&columns, 1, &full[..full.len() - 1]), Err((ErrorCode::BadStream, AT + full.len() as u64 - 1)));
        // Nothing at all: the first code is missing.
        assert_eq!(agree(&columns, 1, &[]), Err((ErrorCode::BadStream, AT)));
        // A code cut short: the longest code of model 1 wants more bits than one byte.
        let l = lengths(1);
        let s = (0..SYMBOLS).max_by_key(|&s| l[s]).unwrap();
        assert!(l[s] > 8);
        let mut w = Writer::default();
        w.symbol(1, s);
        assert_eq!(agree(&[column(1)], 20, &w.bytes()[..1]), Err((ErrorCode::BadStream, AT + 1)));
    }

    #[test]
    fn padding_and_trailing_bytes() {
        let columns = [column(9), column(0), column(64)];
        // Two rows per column, the last value an escape whose raw bits end with a 0 bit
        // and leave the last byte part-used.
        let (mut w, mut q) = (Writer::default(), 16);
        loop {
            w.bits.clear();
            for (id, v) in [(9, 3), (9, -1), (64, 0), (64, -q)] {
                w.residual(id, v);
            }
            if w.bits.len() % 8 != 0 {
                break;
            }
            q += 2;
        }
        let s = w.bytes();
        assert_eq!(agree(&columns, 2, &s), Ok(vec![3, 0, 0, -1, 0, -q]));
        // Each padding bit in turn.
        for b in 0..8 - w.bits.len() % 8 {
            let mut bad = s.clone();
            *bad.last_mut().unwrap() |= 1 << b;
            assert_eq!(agree(&columns, 2, &bad), Err((ErrorCode::BadStream, AT + s.len() as u64 - 1)));
        }
        let mut longer = s.clone();
        longer.push(0);
        assert_eq!(agree(&columns, 2, &longer), Err((ErrorCode::BadStream, AT + s.len() as u64)));
        // Both: the padding is checked before the bytes that follow.
        let mut both = longer.clone();
        both[s.len() - 1] |= 1;
        assert_eq!(agree(&columns, 2, &both), Err((ErrorCode::BadStream, AT + s.len() as u64 - 1)));
        // A stream ending on a byte boundary has no padding; a byte after it fails.
        let mut w = Writer::default();
        while w.bits.is_empty() || w.bits.len() % 8 != 0 {
            w.residual(9, 1);
        }
        let rows = w.bits.len() / canonical(&lengths(9))[2].1 as usize;
        let one = [column(9)];
        let s = w.bytes();
        assert_eq!(agree(&one, rows, &s), Ok(vec![1; rows]));
        assert_eq!(agree(&one, rows, &[&s[..], &[0x80]].concat()), Err((ErrorCode::BadStream, AT + s.len() as u64)));
    }

    /// The edits of the mutation property: flip a bit, set a byte, cut, insert, append.
    fn mutate(s: &mut Vec<u8>, edits: &[(u8, prop::sample::Index, u8)]) {
        for &(kind, at, v) in edits {
            let i = if s.is_empty() { 0 } else { at.index(s.len()) };
            match kind {
                0 if !s.is_empty() => s[i] ^= 1 << (v % 8),
                1 if !s.is_empty() => s[i] = v,
                2 => s.truncate(i),
                3 => s.insert(i, v),
                _ => s.push(v),
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

        /// Mutated streams, read with the segment's row count or one near it: the
        /// three entry points and the reference agree on the outcome, the error code
        /// and the offset.
        #[test]
        fn mutated_streams_agree_with_the_reference(
            seed in any::<u64>(),
            edits in prop::collection::vec((0u8..5, any::<prop::sample::Index>(), any::<u8>()), 0..4),
            rows_delta in prop::sample::select(vec![0i64, 0, 0, -2, -1, 1, 2, 17]),
        ) {
            let (columns, rows, _, mut s) = case(seed);
            mutate(&mut s, &edits);
            let rows = (rows as i64 + rows_delta).max(0) as usize;
            let _outcome = agree(&columns, rows, &s);
        }
    }
}
