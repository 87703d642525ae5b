//! Coding mode 3, *predictive with prefix codes* (SIB 1.4, spec section 5.4): mode 2's
//! columns, steps, predictors and residuals, with the residuals coded column by
//! column by static canonical prefix codes instead of interleaved rANS.
//!
//! Why this mode exists: one rANS step yields one residual and costs about 20
//! instructions before the value is predicted, so mode 2 cannot decode at the cost of
//! SIB 1.0's table look-ups. A prefix code read through a window of the next bits can
//! yield several residuals per look-up (docs/proposals/prefix-mode.md measured 19
//! instructions per value against mode 2's 66). Each of mode 2's 240 models
//! ([`MODELS`], spec 5.3.3) defines a code over its 71 symbols and four symbols for
//! runs of 2, 4, 8 and 16 zeros; the codes' lengths are computed here at compile time
//! ([`CODE_LENGTHS`]), so no file carries a code and no decoder builds one from data.
//!
//! Everything here is shared by the reference decoder (`decoder.rs`), the validator
//! and the encoder. The owned model (`model.rs`) has its own reader of these streams,
//! written from the spec, so that the two readers check each other.

#[allow(unused_imports)]
use crate::prelude::*;

use crate::error::{err, ErrorCode, SibError};
use crate::predictive::{
    check_encodable, residual_of, symbol_of, ColumnCoding, Unencodable, DIRECT_RESIDUAL, MODELS, MODEL_COUNT, SYMBOLS as RESIDUAL_SYMBOLS,
};

/// Symbols of a mode-3 code: the 71 residual symbols of spec 5.3.4, then
/// [`RUN_SYMBOLS`] run symbols.
pub const SYMBOLS: usize = RESIDUAL_SYMBOLS + RUN_SYMBOLS;
/// Run symbols `71..=74` stand for `2^(s - 70)` (2, 4, 8, 16) residuals 0 of a column.
pub const RUN_SYMBOLS: usize = 4;
/// The longest code of any model (spec 5.4.3 step 2).
pub const MAX_CODE_BITS: u32 = 15;
/// CRC-32 of [`CODE_LENGTHS`] (75 bytes per model, model 1 first), the check value
/// spec 5.4.3 publishes.
pub const CODE_LENGTHS_CRC: u32 = 0x18D4_58FA;

/// Code lengths of models `1..=240` (`CODE_LENGTHS[id - 1][s]`), computed by the
/// algorithm of spec 5.4.2-5.4.3 at compile time.
pub static CODE_LENGTHS: [[u8; SYMBOLS]; MODEL_COUNT - 1] = build_code_lengths();

/// Residuals 0 a symbol stands for, for a run symbol (`s >= 71`); 0 otherwise.
#[inline]
pub fn run_length(s: usize) -> usize {
    if s > RESIDUAL_SYMBOLS - 1 {
        1 << (s - (RESIDUAL_SYMBOLS - 1))
    } else {
        0
    }
}

/// The weights of spec 5.4.2 (integer arithmetic, `ONE = 2^40`).
const fn weights(cum: &[u16; RESIDUAL_SYMBOLS + 1]) -> [u64; SYMBOLS] {
    let one: u128 = 1 << 40;
    let f0 = (cum[1] - cum[0]) as u128;
    let d = (1u128 << 15) - f0;
    let mut w = [0u128; SYMBOLS];
    let mut s = 1;
    while s < RESIDUAL_SYMBOLS {
        w[s] = (cum[s + 1] - cum[s]) as u128 * one / d;
        s += 1;
    }
    let mut p = [0u128; 17];
    p[0] = one;
    let mut k = 0;
    while k < 16 {
        p[k + 1] = (p[k] * f0) >> 15;
        k += 1;
    }
    let q = p[16];
    w[74] = q * one / (one - q);
    // What is left of a run after its runs of 16, coded by its binary digits.
    let mut r = 0;
    while r < 16 {
        let v = d * p[r] * (1 << 25) / (one - q);
        if r & 8 != 0 {
            w[73] += v;
        }
        if r & 4 != 0 {
            w[72] += v;
        }
        if r & 2 != 0 {
            w[71] += v;
        }
        if r & 1 != 0 {
            w[0] += v;
        }
        r += 1;
    }
    let mut out = [0u64; SYMBOLS];
    s = 0;
    while s < SYMBOLS {
        let x = w[s] as u64;
        out[s] = if x == 0 { 1 } else { x };
        s += 1;
    }
    out
}

/// Nodes of the Huffman tree of [`SYMBOLS`] leaves.
const NODES: usize = 2 * SYMBOLS - 1;

/// Huffman depths, length limiting and the assignment of lengths to symbols (spec
/// 5.4.3 steps 1-3).
const fn lengths_of(w: &[u64; SYMBOLS]) -> [u8; SYMBOLS] {
    // The leaves by increasing (weight, symbol): insertion sort (const fn).
    let mut leaves = [0usize; SYMBOLS];
    let mut i = 0;
    while i < SYMBOLS {
        let mut k = i;
        while k > 0 && (w[leaves[k - 1]] > w[i] || (w[leaves[k - 1]] == w[i] && leaves[k - 1] > i)) {
            leaves[k] = leaves[k - 1];
            k -= 1;
        }
        leaves[k] = i;
        i += 1;
    }
    // Two queues: the sorted leaves, and the new nodes in the order they are made
    // (which is also by weight). A leaf goes first unless a new node is lighter.
    let mut nw = [0u64; NODES];
    i = 0;
    while i < SYMBOLS {
        nw[i] = w[i];
        i += 1;
    }
    let mut parent = [0usize; NODES];
    let (mut next_leaf, mut next_new, mut made) = (0, SYMBOLS, SYMBOLS);
    while made < NODES {
        let mut two = [0usize; 2];
        let mut t = 0;
        while t < 2 {
            let take_leaf = next_leaf < SYMBOLS && (next_new >= made || nw[next_new] >= nw[leaves[next_leaf]]);
            if take_leaf {
                two[t] = leaves[next_leaf];
                next_leaf += 1;
            } else {
                two[t] = next_new;
                next_new += 1;
            }
            t += 1;
        }
        nw[made] = nw[two[0]] + nw[two[1]];
        parent[two[0]] = made;
        parent[two[1]] = made;
        made += 1;
    }
    // A parent is made after its children: depths from the root down.
    let mut depth = [0usize; NODES];
    let mut n = NODES - 1;
    while n > 0 {
        n -= 1;
        depth[n] = depth[parent[n]] + 1;
    }
    let mut bits = [0u32; NODES];
    i = 0;
    while i < SYMBOLS {
        bits[depth[i]] += 1;
        i += 1;
    }
    // ITU-T T.81 Annex K.3: move pairs of the deepest leaves up until none is deeper
    // than 15.
    let mut d = NODES - 1;
    while d > MAX_CODE_BITS as usize {
        while bits[d] > 0 {
            let mut j = d - 2;
            while bits[j] == 0 {
                j -= 1;
            }
            bits[d] -= 2;
            bits[d - 1] += 1;
            bits[j + 1] += 2;
            bits[j] -= 1;
        }
        d -= 1;
    }
    // The symbols by decreasing weight (ties: increasing symbol) take the lengths.
    let mut order = [0usize; SYMBOLS];
    i = 0;
    while i < SYMBOLS {
        let mut k = i;
        while k > 0 && (w[order[k - 1]] < w[i] || (w[order[k - 1]] == w[i] && order[k - 1] > i)) {
            order[k] = order[k - 1];
            k -= 1;
        }
        order[k] = i;
        i += 1;
    }
    let mut lengths = [0u8; SYMBOLS];
    let (mut len, mut next) = (1, 0);
    while len <= MAX_CODE_BITS as usize {
        let mut c = 0;
        while c < bits[len] {
            lengths[order[next]] = len as u8;
            next += 1;
            c += 1;
        }
        len += 1;
    }
    lengths
}

/// The code lengths spec 5.4.3 gives any symbol weights: the Huffman build with the
/// spec's tie rules, limited to 15 bits. [`CODE_LENGTHS`] is this of each model's
/// weights (5.4.2); tools that study other weights call it (`sibap-research`).
pub const fn code_lengths_of(weights: &[u64; SYMBOLS]) -> [u8; SYMBOLS] {
    lengths_of(weights)
}

const fn build_code_lengths() -> [[u8; SYMBOLS]; MODEL_COUNT - 1] {
    let mut out = [[0u8; SYMBOLS]; MODEL_COUNT - 1];
    let mut id = 0;
    while id < MODEL_COUNT - 1 {
        out[id] = lengths_of(&weights(&MODELS[id]));
        id += 1;
    }
    out
}

/// CRC-32 of [`CODE_LENGTHS`]: spec 5.4.3's check value.
pub fn code_lengths_crc() -> u32 {
    let mut h = crc32fast::Hasher::new();
    for lengths in CODE_LENGTHS.iter() {
        h.update(lengths);
    }
    h.finalize()
}

/// Bits of the first-level look-up of [`PrefixCode`]: codes up to this long (every
/// frequent symbol) decode with one look-up, longer ones by the canonical search.
const LOOKUP_BITS: u32 = 8;

/// One model's canonical code (spec 5.4.3 step 4) with its decoding tables, built
/// from [`CODE_LENGTHS`] in about a thousand instructions (a decoder keeps one per
/// model in use; a short clip pays little for them).
#[derive(Clone, Debug)]
pub struct PrefixCode {
    lengths: [u8; SYMBOLS],
    codes: [u16; SYMBOLS],
    /// Per length `1..=15`: the first code, how many codes, where their symbols start
    /// in `sorted`.
    first_code: [u16; MAX_CODE_BITS as usize + 1],
    count: [u16; MAX_CODE_BITS as usize + 1],
    offset: [u8; MAX_CODE_BITS as usize + 1],
    sorted: [u8; SYMBOLS],
    /// `(length << 8) | symbol` for each `LOOKUP_BITS`-bit prefix that holds a whole
    /// code, 0 where the code is longer.
    lookup: [u16; 1 << LOOKUP_BITS],
}

impl PrefixCode {
    /// The code of model `id` (`1..=240`).
    pub fn new(id: u8) -> PrefixCode {
        assert!((1..MODEL_COUNT).contains(&(id as usize)), "mode-3 codes exist for models 1..=240");
        let lengths = CODE_LENGTHS[id as usize - 1];
        const LENS: usize = MAX_CODE_BITS as usize + 1;
        let mut count = [0u16; LENS];
        for &l in &lengths {
            count[l as usize] += 1;
        }
        let (mut first_code, mut offset) = ([0u16; LENS], [0u8; LENS]);
        let (mut code, mut at) = (0u32, 0u32);
        for len in 1..LENS {
            code = (code + count[len - 1] as u32) << 1;
            first_code[len] = code as u16;
            offset[len] = at as u8;
            at += count[len] as u32;
        }
        // Symbols in increasing order take the next code of their length.
        let (mut sorted, mut codes, mut lookup) = ([0u8; SYMBOLS], [0u16; SYMBOLS], [0u16; 1 << LOOKUP_BITS]);
        let mut next = offset;
        for (s, &len) in lengths.iter().enumerate() {
            let len = len as usize;
            let k = next[len];
            next[len] += 1;
            sorted[k as usize] = s as u8;
            let c = first_code[len] + (k - offset[len]) as u16;
            codes[s] = c;
            if len as u32 <= LOOKUP_BITS {
                let spread = LOOKUP_BITS - len as u32;
                let base = (c as usize) << spread;
                lookup[base..base + (1 << spread)].fill(((len as u16) << 8) | s as u16);
            }
        }
        PrefixCode { lengths, codes, first_code, count, offset, sorted, lookup }
    }

    /// The code length of symbol `s`.
    pub fn length(&self, s: usize) -> u32 {
        self.lengths[s] as u32
    }

    /// The code of symbol `s`: its [`length`](Self::length) low bits.
    pub fn code(&self, s: usize) -> u32 {
        self.codes[s] as u32
    }

    /// The symbol whose code begins `window` (the next 15 bits, first bit highest)
    /// and its length. Every window begins with exactly one code (the code is
    /// complete, spec 5.4.3).
    #[inline(always)]
    pub fn decode(&self, window: u32) -> (usize, u32) {
        let e = self.lookup[(window >> (MAX_CODE_BITS - LOOKUP_BITS)) as usize & ((1 << LOOKUP_BITS) - 1)];
        if e != 0 {
            return ((e & 0xFF) as usize, (e >> 8) as u32);
        }
        self.decode_long(window)
    }

    /// The canonical search for a code longer than the look-up.
    #[cold]
    fn decode_long(&self, window: u32) -> (usize, u32) {
        for len in LOOKUP_BITS as usize + 1..=MAX_CODE_BITS as usize {
            let code = (window & 0x7FFF) >> (MAX_CODE_BITS as usize - len);
            let i = code.wrapping_sub(self.first_code[len] as u32);
            if i < self.count[len] as u32 {
                return (self.sorted[self.offset[len] as usize + i as usize] as usize, len as u32);
            }
        }
        unreachable!("a complete prefix code decodes every 15-bit window")
    }
}

/// Bits of the stream a [`WindowTable`] entry stands for.
const WINDOW_BITS: u32 = 11;
/// Most residuals one window entry yields (a run of 16 zeros is one code).
pub const WINDOW_RESIDUALS: usize = 16;
/// A model's residuals a segment must hold before a decoder builds that model's
/// [`WindowTable`]: half a second of one column at 120 fps. A table is the process's
/// and is built at most once, so a process holds at most 240 of them (8.4 MiB) however
/// many files it decodes; below this, a column is read one item at a time.
pub const WINDOW_MIN_RESIDUALS: usize = 64;
/// Bytes of one [`WindowTable`].
pub const WINDOW_TABLE_BYTES: u64 = (core::mem::size_of::<WindowEntry>() as u64) << WINDOW_BITS;

/// What a [`WINDOW_BITS`]-bit window of a column's stream begins with: the
/// residuals of the items that lie wholly inside it (an escape's code with its raw
/// bits, when its residual fits a byte and is not `ESCAPED`), up to
/// [`WINDOW_RESIDUALS`] of them. `count == 0`: the first item is read alone (a long
/// code, an escape that does not fit).
#[derive(Clone, Copy, Default)]
struct WindowEntry {
    /// The residuals in row order, 0 after the last (and for runs), copied whole.
    residuals: [i8; WINDOW_RESIDUALS],
    /// Bits the items take.
    bits: u8,
    /// Residuals they stand for.
    count: u8,
}

/// A model's multi-residual decoding table: one look-up yields about four residuals
/// of motion capture (docs/proposals/prefix-mode.md), against one per look-up of
/// [`PrefixCode::decode`]. 36 KiB, built from the model's [`PrefixCode`], so a
/// decoder builds one only for a model a segment uses on at least
/// [`WINDOW_MIN_RESIDUALS`] residuals, and (under `std`) keeps it for the process.
pub struct WindowTable {
    entries: Box<[WindowEntry; 1 << WINDOW_BITS]>,
}

impl WindowTable {
    /// The table of `code`'s model.
    pub fn new(code: &PrefixCode) -> WindowTable {
        // The first code of every window (symbol, length; length 0 where it is longer
        // than the window).
        let mut first = vec![(0u8, 0u8); 1 << WINDOW_BITS];
        for s in 0..SYMBOLS {
            let len = code.length(s);
            if len <= WINDOW_BITS {
                let lo = (code.code(s) << (WINDOW_BITS - len)) as usize;
                first[lo..lo + (1 << (WINDOW_BITS - len))].fill((s as u8, len as u8));
            }
        }
        let entries = vec![WindowEntry::default(); 1 << WINDOW_BITS].into_boxed_slice();
        let mut entries: Box<[WindowEntry; 1 << WINDOW_BITS]> = entries.try_into().unwrap_or_else(|_| unreachable!("2^WINDOW_BITS entries"));
        fill_windows(&first, &mut entries[..], 0, 0, WindowEntry::default());
        WindowTable { entries }
    }

    /// Decode whole entries from `bits` while each fits before row `limit`, from row
    /// `t`; with `WRITE`, their residuals go to `lane` (which has [`WINDOW_RESIDUALS`]
    /// entries of slack past `limit`), without it rows are only counted. Returns the
    /// next row: `limit`, or where the next item must be read alone (a long code, an
    /// escape the window does not hold, or an entry that would pass `limit`).
    #[inline(always)]
    fn run<const WRITE: bool>(&self, bits: &mut BitBuffer<'_>, lane: &mut [i8], mut t: usize, limit: usize) -> usize {
        loop {
            if bits.have < WINDOW_BITS {
                bits.refill();
            }
            let e = &self.entries[(bits.acc >> (64 - WINDOW_BITS)) as usize];
            let n = e.count as usize;
            if n == 0 || t + n > limit {
                return t;
            }
            if WRITE {
                // All 16 copied (one move); the next entry overwrites those past `n`.
                lane[t..t + WINDOW_RESIDUALS].copy_from_slice(&e.residuals);
            }
            bits.acc <<= e.bits;
            bits.have -= e.bits as u32;
            t += n;
        }
    }
}

/// Fill the block of windows that begin with the codes of `prefix` (which take `used`
/// bits, and start at window `start`): each window gets `prefix` and as many items
/// after it as fit, an escape with its raw bits when its residual fits a byte (and is
/// not `ESCAPED`). Depth first, each window written once, and by spans: the windows
/// that begin with one code are one aligned span, and, the code being canonical
/// (shorter codes first), the codes longer than what is left of the window take the
/// block's last windows, one span.
fn fill_windows(first: &[(u8, u8)], entries: &mut [WindowEntry], start: usize, used: u32, prefix: WindowEntry) {
    let mask = (1usize << WINDOW_BITS) - 1;
    let left = WINDOW_BITS - used;
    let end = start + (1usize << left);
    let mut w = start;
    while w < end {
        let (s, len) = first[(w << used) & mask];
        let (s, len) = (s as usize, len as u32);
        if len == 0 || len > left {
            entries[w..end].fill(prefix);
            return;
        }
        let span = 1usize << (left - len);
        let raw_bits = if (DIRECT_RESIDUAL.len()..RESIDUAL_SYMBOLS).contains(&s) { 4 + (s as u32 - 31) / 2 } else { 0 };
        let count = run_length(s).max(1);
        if len + raw_bits > left || prefix.count as usize + count > WINDOW_RESIDUALS {
            entries[w..w + span].fill(prefix);
            w += span;
            continue;
        }
        if raw_bits == 0 {
            let mut next = prefix;
            if s < RESIDUAL_SYMBOLS {
                next.residuals[next.count as usize] = DIRECT_RESIDUAL[s] as i8;
            }
            next.count += count as u8;
            next.bits += len as u8;
            fill_windows(first, entries, w, used + len, next);
            w += span;
            continue;
        }
        // An escape: one sub-block per value of its raw bits.
        let sub = span >> raw_bits;
        for raw in 0..1u32 << raw_bits {
            let at = w + raw as usize * sub;
            let mut next = prefix;
            if s < RESIDUAL_SYMBOLS {
                match i8::try_from(residual_of(s, raw)) {
                    Ok(q) if q != ESCAPED => next.residuals[next.count as usize] = q,
                    _ => {
                        entries[at..at + sub].fill(prefix);
                        continue;
                    }
                }
            }
            next.count += count as u8;
            next.bits += (len + raw_bits) as u8;
            fill_windows(first, entries, at, used + len + raw_bits, next);
        }
        w += span;
    }
}

/// The process's code of `model` (under `std` a client builds each of the 240 at
/// most once, a few thousand instructions and 0.9 KiB each).
#[cfg(feature = "std")]
fn shared_code(model: u8) -> &'static PrefixCode {
    use std::sync::OnceLock;
    static CODES: [OnceLock<PrefixCode>; MODEL_COUNT - 1] = [const { OnceLock::new() }; MODEL_COUNT - 1];
    CODES[model as usize - 1].get_or_init(|| PrefixCode::new(model))
}

/// The process's window table of `model`, built on first use if `build` (at most 240
/// tables, whatever the process decodes).
#[cfg(feature = "std")]
fn shared_window(model: u8, build: bool) -> Option<&'static WindowTable> {
    use std::sync::OnceLock;
    static TABLES: [OnceLock<WindowTable>; MODEL_COUNT - 1] = [const { OnceLock::new() }; MODEL_COUNT - 1];
    let slot = &TABLES[model as usize - 1];
    if build {
        Some(slot.get_or_init(|| WindowTable::new(shared_code(model))))
    } else {
        slot.get()
    }
}

/// A code a [`CodeSet`] holds: the process's under `std`, else its own.
#[cfg(feature = "std")]
type HeldCode = &'static PrefixCode;
#[cfg(not(feature = "std"))]
type HeldCode = Box<PrefixCode>;

fn hold_code(model: u8) -> HeldCode {
    #[cfg(feature = "std")]
    {
        shared_code(model)
    }
    #[cfg(not(feature = "std"))]
    {
        Box::new(PrefixCode::new(model))
    }
}

/// The codes a reader uses, one per model in use (under `std` the process's, built
/// once per process; else the reader's, built once per reader; model 0 has none), and
/// the [`WindowTable`]s of the models a segment uses
/// enough to be worth one.
#[derive(Default)]
pub struct CodeSet {
    codes: Vec<Option<HeldCode>>,
    /// Per model: its window table for the current segment, if it has one.
    #[cfg(feature = "std")]
    windows: Vec<Option<&'static WindowTable>>,
}

/// Bytes a [`CodeSet`] may take with every model built: what a decoder charges to its
/// allocation limit before it reads a mode-3 segment. (The window tables are the
/// process's, not the decoder's: at most 240 × [`WINDOW_TABLE_BYTES`], 8.4 MiB.)
pub const CODE_SET_BYTES: u64 = (MODEL_COUNT as u64 - 1) * (core::mem::size_of::<PrefixCode>() as u64 + 16) + 24 * MODEL_COUNT as u64;

impl CodeSet {
    /// Build the codes of every model `columns` use (once each), for a segment of
    /// `rows` rows; and pick the window tables of the models it uses on at least
    /// [`WINDOW_MIN_RESIDUALS`] residuals (or whose table the process already has).
    pub fn prepare(&mut self, columns: &[ColumnCoding], rows: usize) {
        self.prepare_windows(columns, rows, WINDOW_MIN_RESIDUALS);
    }

    /// [`prepare`](Self::prepare) with the threshold for window tables (0: every
    /// model in use gets one; `usize::MAX`: none does, not even a built one).
    fn prepare_windows(&mut self, columns: &[ColumnCoding], rows: usize, min_residuals: usize) {
        if self.codes.is_empty() {
            self.codes.resize_with(MODEL_COUNT, || None);
        }
        for col in columns.iter().filter(|c| c.model != 0) {
            let slot = &mut self.codes[col.model as usize];
            if slot.is_none() {
                *slot = Some(hold_code(col.model));
            }
        }
        #[cfg(feature = "std")]
        {
            self.windows.clear();
            self.windows.resize(MODEL_COUNT, None);
            let mut uses = [0usize; MODEL_COUNT];
            for col in columns.iter().filter(|c| c.model != 0) {
                uses[col.model as usize] += rows;
            }
            for (model, &n) in uses.iter().enumerate().filter(|(_, &n)| n > 0 && min_residuals != usize::MAX) {
                self.windows[model] = shared_window(model as u8, n >= min_residuals);
            }
        }
        #[cfg(not(feature = "std"))]
        let _ = (rows, min_residuals);
    }

    /// The code of `model`, built by [`prepare`](Self::prepare).
    #[inline]
    pub fn get(&self, model: u8) -> &PrefixCode {
        #[cfg_attr(feature = "std", allow(clippy::needless_option_as_deref))]
        let code = self.codes[model as usize].as_deref();
        code.expect("CodeSet::prepare built every model in use")
    }

    /// The window table `prepare` picked for `model`, if any.
    #[inline]
    fn window(&self, model: u8) -> Option<&WindowTable> {
        #[cfg(feature = "std")]
        {
            self.windows.get(model as usize).copied().flatten()
        }
        #[cfg(not(feature = "std"))]
        {
            let _ = model;
            None
        }
    }
}

/// A position in a mode-3 stream: the bit where a column's next item starts, and how
/// many residuals 0 of a run read before it are still to come.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Cursor {
    bit: usize,
    pending_zeros: u32,
}

/// One decoded item: a residual (`zeros == 0`) or a run of `zeros` residuals 0.
#[derive(Clone, Copy)]
struct Item {
    q: i32,
    zeros: u32,
}

/// The most bits one item takes: a 15-bit code and 23 raw bits.
const MAX_ITEM_BITS: u32 = MAX_CODE_BITS + 23;

/// A reader of the stream's bits in order, most significant first, holding up to 64
/// of them: the checking pass reads the columns one after the other, so one reader
/// walks the whole stream. Past the end it reads zeros; [`pos`](Self::pos) tells how
/// far it went.
struct BitBuffer<'a> {
    bytes: &'a [u8],
    /// The next byte not yet in `acc`.
    next: usize,
    /// The next bits, first bit highest; `have` of them are valid.
    acc: u64,
    have: u32,
}

impl<'a> BitBuffer<'a> {
    /// A reader at bit `bit` of `bytes`.
    fn at(bytes: &'a [u8], bit: usize) -> Self {
        let mut b = BitBuffer { bytes, next: bit / 8, acc: 0, have: 0 };
        b.refill();
        b.take((bit % 8) as u32);
        b
    }

    /// Bits consumed from the start of the stream.
    #[inline]
    fn pos(&self) -> usize {
        8 * self.next - self.have as usize
    }

    /// At least 56 valid bits in `acc` (zeros past the end).
    #[inline]
    fn refill(&mut self) {
        if let Some(b) = self.bytes.get(self.next..self.next + 8) {
            // Whole bytes only: the bits after the last whole byte taken are read
            // again by the next refill, and OR-ing the same bits changes nothing.
            let word = u64::from_be_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]);
            self.acc |= word >> self.have;
            let take = (63 - self.have) >> 3;
            self.next += take as usize;
            self.have += 8 * take;
        } else {
            while self.have <= 56 {
                let byte = self.bytes.get(self.next).copied().unwrap_or(0);
                self.acc |= (byte as u64) << (56 - self.have);
                self.next += 1;
                self.have += 8;
            }
        }
    }

    /// Consume `1 <= n <= MAX_ITEM_BITS` bits (after a refill) and return them.
    #[inline]
    fn take(&mut self, n: u32) -> u32 {
        if n == 0 {
            return 0;
        }
        let v = (self.acc >> (64 - n)) as u32;
        self.acc <<= n;
        self.have -= n;
        v
    }

    /// One item of a column with `code`: its symbol's code, then any raw bits.
    #[inline(always)]
    fn item(&mut self, code: &PrefixCode) -> Item {
        if self.have < MAX_ITEM_BITS {
            self.refill();
        }
        let (s, len) = code.decode((self.acc >> (64 - MAX_CODE_BITS)) as u32);
        self.acc <<= len;
        self.have -= len;
        if s < 31 {
            Item { q: DIRECT_RESIDUAL[s], zeros: 0 }
        } else if s < RESIDUAL_SYMBOLS {
            let raw = self.take(4 + (s as u32 - 31) / 2);
            Item { q: residual_of(s, raw), zeros: 0 }
        } else {
            Item { q: 0, zeros: run_length(s) as u32 }
        }
    }
}

/// One item of a column read at bit `bit` (the row-by-row pass), and the bit after
/// it. `None`: a bit needed past the stream's end.
#[inline]
fn read_item_at(code: &PrefixCode, stream: &[u8], bit: usize) -> Option<(Item, usize)> {
    let mut bits = BitBuffer::at(stream, bit);
    let item = bits.item(code);
    (bits.pos() <= 8 * stream.len()).then_some((item, bits.pos()))
}

/// In a [`PrefixCache`] lane: the residual is the column's next escape.
const ESCAPED: i8 = i8::MIN;

/// The residuals of a mode-3 segment's first rows, as [`check_prefix_stream`] leaves
/// them: column by column, one byte each (the direct residuals, spec 5.4's common
/// case), with each escape's residual apart.
#[derive(Default)]
pub struct PrefixCache {
    /// Per predicted column, in column order, its cached rows: the residual, or
    /// `ESCAPED`.
    lanes: Vec<i8>,
    /// The `ESCAPED` entries' rows and residuals, column by column, in row order.
    escapes: Vec<(u32, i32)>,
    /// Where each column's escapes start in `escapes`, and their end.
    escapes_from: Vec<usize>,
    rows: usize,
}

/// Column `j` of a [`PrefixCache`]: its rows' residuals.
#[derive(Clone, Copy)]
pub struct CachedColumn<'a> {
    /// Per row its residual, or `ESCAPED`.
    pub lane: &'a [i8],
    /// The rows of the escapes and their residuals, in row order.
    pub escapes: &'a [(u32, i32)],
}

impl PrefixCache {
    /// Bytes one cached residual may take: its byte, and 8 if it is an escape's.
    pub const BYTES_PER_RESIDUAL: usize = 9;

    /// Rows cached per column.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// [`CachedColumn::residual`] of predicted column `j`, for a reader that takes
    /// one row of every column at a time.
    #[inline(always)]
    pub fn residual(&self, j: usize, t: usize, next_escape: &mut usize) -> i32 {
        let q = self.lanes[j * self.rows + t];
        if q != ESCAPED {
            q as i32
        } else {
            *next_escape += 1;
            self.escapes[self.escapes_from[j] + *next_escape - 1].1
        }
    }

    /// Predicted column `j`'s cached rows.
    #[inline]
    pub fn column(&self, j: usize) -> CachedColumn<'_> {
        CachedColumn { lane: &self.lanes[j * self.rows..(j + 1) * self.rows], escapes: &self.escapes[self.escapes_from[j]..self.escapes_from[j + 1]] }
    }
}

impl CachedColumn<'_> {
    /// The residual of row `t`; `next_escape` is how many of the column's escapes the
    /// rows before `t` hold (the caller reads the rows in order, from 0).
    #[inline(always)]
    pub fn residual(&self, t: usize, next_escape: &mut usize) -> i32 {
        let q = self.lane[t];
        if q != ESCAPED {
            q as i32
        } else {
            *next_escape += 1;
            self.escapes[*next_escape - 1].1
        }
    }
}

/// Check a mode-3 stream whole (spec 5.4.4: [R-PFX-2] to [R-PFX-4]), reading each
/// coded column in turn. `stream` runs to the payload's end and starts at absolute
/// offset `at`. The first `cache_rows` rows' residuals are left in `cache` (0 in
/// model-0 columns); `resume` gets each coded column's position at row `cache_rows`,
/// where [`PrefixRows`] goes on. Memory: the cache (at most
/// [`PrefixCache::BYTES_PER_RESIDUAL`] bytes per cached residual) and `O(columns)`.
#[allow(clippy::too_many_arguments)]
pub fn check_prefix_stream(
    columns: &[ColumnCoding],
    codes: &CodeSet,
    rows: usize,
    stream: &[u8],
    at: u64,
    cache: &mut PrefixCache,
    cache_rows: usize,
    resume: &mut Vec<Cursor>,
) -> Result<(), SibError> {
    let cache_rows = cache_rows.min(rows);
    let PrefixCache { lanes, escapes, escapes_from, rows: cached } = cache;
    *cached = cache_rows;
    // The window copies reach 16 bytes past a column's rows. Not cleared: every
    // cached row of every column is written below (a model-0 column's too) before
    // anything reads it, so only a buffer that grows is zeroed, and only where it
    // grows (a whole-buffer zeroing cost 0.9 instructions per value on lambada).
    // After a fault the cache holds a part of the segment and is not read.
    lanes.resize(columns.len() * cache_rows + WINDOW_RESIDUALS, 0);
    escapes.clear();
    escapes_from.clear();
    resume.clear();
    let total = 8 * stream.len();
    let mut bits = BitBuffer::at(stream, 0);
    // The faults of spec 5.4.4, at the item that starts at bit `start`.
    let past_end = |t: usize, j: usize| {
        SibError::new(ErrorCode::BadStream, at + stream.len() as u64, format!("the prefix-coded stream ends inside row {t} of predicted column {j}"))
    };
    let past_rows = |t: usize, n: usize, j: usize, start: usize| {
        SibError::new(
            ErrorCode::BadStream,
            at + (start / 8) as u64,
            format!("a run of {n} zeros at row {t} of predicted column {j} passes the segment's last row ({rows} rows)"),
        )
    };
    // Where the current column starts.
    let mut column_start = 0;
    for (j, col) in columns.iter().enumerate() {
        escapes_from.push(escapes.len());
        // The column's rows, and the next columns' (written after it) as slack.
        let lane = &mut lanes[j * cache_rows..];
        if col.model == 0 {
            // (The column before may have written its slack here.)
            lane[..cache_rows].fill(0);
            continue;
        }
        let code = codes.get(col.model);
        let window = codes.window(col.model);
        // Past the stream's end the reader reads zeros, so running out ([R-PFX-3]) is
        // checked once per column, and before a run past the last row is reported
        // (it may come from those zeros). Whole window entries never pass the cache's
        // end or the last row, so the items read one at a time are where every fault
        // is found.
        let mut fault = None;
        let mut t = 0;
        while t < cache_rows {
            if let Some(w) = window {
                t = w.run::<true>(&mut bits, lane, t, cache_rows);
                if t == cache_rows {
                    break;
                }
            }
            let start = bits.pos();
            let item = bits.item(code);
            if item.zeros == 0 {
                lane[t] = match i8::try_from(item.q) {
                    Ok(q) if q != ESCAPED => q,
                    _ => {
                        escapes.push((t as u32, item.q));
                        ESCAPED
                    }
                };
                t += 1;
            } else {
                let n = item.zeros as usize;
                if t + n > rows {
                    fault = Some((t, n, start));
                    break;
                }
                lane[t..(t + n).min(cache_rows)].fill(0);
                t += n;
            }
        }
        // Where the row-by-row pass takes over: inside a run that crossed the
        // cache's end, or at the next item.
        resume.push(Cursor { bit: bits.pos(), pending_zeros: t.saturating_sub(cache_rows) as u32 });
        while t < rows && fault.is_none() {
            if let Some(w) = window {
                t = w.run::<false>(&mut bits, &mut [], t, rows);
                if t == rows {
                    break;
                }
            }
            let start = bits.pos();
            let n = (bits.item(code).zeros as usize).max(1);
            if t + n > rows {
                fault = Some((t, n, start));
            }
            t += n;
        }
        if bits.pos() > total {
            // The first item that needed a bit past the end: found again, rarely.
            let mut again = BitBuffer::at(stream, column_start);
            let mut t = 0;
            while again.pos() <= total {
                let item = again.item(code);
                if again.pos() > total {
                    break;
                }
                t += (item.zeros as usize).max(1);
            }
            return Err(past_end(t, j));
        }
        if let Some((t, n, start)) = fault {
            return Err(past_rows(t, n, j, start));
        }
        column_start = bits.pos();
    }
    escapes_from.push(escapes.len());
    // [R-PFX-4]: zero padding to the byte boundary, then nothing.
    let pad = (8 - bits.pos() % 8) % 8;
    bits.refill();
    if bits.take(pad as u32) != 0 {
        return err(ErrorCode::BadStream, at + ((bits.pos() - 1) / 8) as u64, "padding bits after the prefix-coded stream are not 0");
    }
    let used = bits.pos() / 8;
    if used < stream.len() {
        return err(ErrorCode::BadStream, at + used as u64, format!("{} bytes follow the prefix-coded stream", stream.len() - used));
    }
    Ok(())
}

/// Decodes the rows of a checked mode-3 stream in row order, from the positions
/// [`check_prefix_stream`] left (one [`Cursor`] per column with a model).
pub struct PrefixRows<'a> {
    columns: &'a [ColumnCoding],
    codes: &'a CodeSet,
    stream: &'a [u8],
    slots: &'a [usize],
}

impl<'a> PrefixRows<'a> {
    /// A row reader over a stream that [`check_prefix_stream`] accepted.
    pub fn new(columns: &'a [ColumnCoding], codes: &'a CodeSet, stream: &'a [u8], slots: &'a [usize]) -> Self {
        PrefixRows { columns, codes, stream, slots }
    }

    /// The next row's residuals into `row` (predicted column `j` at `slots[j]`; model-0
    /// columns untouched), moving `cursors` on by one row.
    pub fn next_row(&self, cursors: &mut [Cursor], row: &mut [i32]) {
        let coded = self.columns.iter().enumerate().filter(|(_, c)| c.model != 0);
        for ((j, col), cur) in coded.zip(cursors.iter_mut()) {
            if cur.pending_zeros > 0 {
                cur.pending_zeros -= 1;
                row[self.slots[j]] = 0;
                continue;
            }
            // The checking pass read these same bits without error.
            let (item, next) = read_item_at(self.codes.get(col.model), self.stream, cur.bit).unwrap_or((Item { q: 0, zeros: 0 }, cur.bit));
            row[self.slots[j]] = item.q;
            cur.bit = next;
            cur.pending_zeros = item.zeros.saturating_sub(1);
        }
    }
}

/// Most significant bit first.
struct BitWriter {
    out: Vec<u8>,
    acc: u64,
    filled: u32,
}

impl BitWriter {
    fn put(&mut self, value: u32, bits: u32) {
        self.acc = (self.acc << bits) | value as u64;
        self.filled += bits;
        while self.filled >= 8 {
            self.filled -= 8;
            self.out.push((self.acc >> self.filled) as u8);
        }
    }

    fn finish(mut self) -> Vec<u8> {
        if self.filled > 0 {
            self.out.push((self.acc << (8 - self.filled)) as u8);
        }
        self.out
    }
}

/// A run of `zeros` residuals 0, longest first: runs of 16, then the binary digits of
/// the rest (the parse spec 5.4.2's weights assume).
fn put_zeros(w: &mut BitWriter, code: &PrefixCode, zeros: usize) {
    let mut put = |s: usize| w.put(code.code(s), code.length(s));
    for _ in 0..zeros / 16 {
        put(74);
    }
    for (digit, s) in [(8, 73), (4, 72), (2, 71), (1, 0)] {
        if (zeros % 16) & digit != 0 {
            put(s);
        }
    }
}

/// Encode residuals (`rows x columns.len()`, row by row) as a mode-3 stream (spec
/// 5.4.4): each column with a model in turn, runs of zeros coded longest first.
/// Empty when no column has a model.
pub fn encode_prefix_stream(columns: &[ColumnCoding], rows: usize, residuals: &[i32]) -> Result<Vec<u8>, Unencodable> {
    let c = columns.len();
    assert_eq!(residuals.len(), rows * c, "encode_prefix_stream: residual count");
    check_encodable(columns, residuals)?;
    let mut w = BitWriter { out: Vec::new(), acc: 0, filled: 0 };
    for (j, col) in columns.iter().enumerate().filter(|(_, c)| c.model != 0) {
        let code = PrefixCode::new(col.model);
        let mut zeros = 0usize;
        for t in 0..rows {
            let q = residuals[t * c + j];
            if q == 0 {
                zeros += 1;
                continue;
            }
            put_zeros(&mut w, &code, zeros);
            zeros = 0;
            let (s, bits, raw) = symbol_of(q);
            w.put(code.code(s), code.length(s));
            if bits > 0 {
                w.put(raw, bits);
            }
        }
        put_zeros(&mut w, &code, zeros);
    }
    Ok(w.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn code_lengths_match_the_spec_check_value() {
        assert_eq!(code_lengths_crc(), CODE_LENGTHS_CRC);
    }

    /// The window tables are a faster way to read the same items: with them and
    /// without, `check_prefix_stream` leaves the same cache and positions, or fails
    /// with the same error, on streams an encoder wrote and on the same streams
    /// damaged (bit flips, cut short, lengthened), for caches that hold every row,
    /// some rows, or one.
    #[cfg(feature = "std")]
    #[test]
    fn window_tables_read_exactly_what_single_items_read() {
        let mut seed = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let (c, rows) = (7usize, 300usize);
        let mut compared = 0;
        for round in 0..40 {
            let columns: Vec<ColumnCoding> = (0..c)
                .map(|j| ColumnCoding {
                    step_code: 100,
                    predictor: crate::predictive::Predictor::ALL[j % 3],
                    model: if (j + round) % 5 == 4 { 0 } else { 1 + (next() % 240) as u8 },
                })
                .collect();
            let mut q = vec![0i32; rows * c];
            for (j, col) in columns.iter().enumerate().filter(|(_, col)| col.model != 0) {
                let density = 1 + next() % 8;
                for t in 0..rows {
                    let r = next();
                    if r % density == 0 {
                        // Large escapes, escapes a byte holds (16..=200 either way), direct.
                        q[t * c + j] = match r % 23 {
                            0 => ((r >> 8) % (1 << 22)) as i32 - (1 << 21),
                            1..=4 => ((r >> 8) % 185) as i32 + 16,
                            5..=8 => -(((r >> 8) % 185) as i32 + 16),
                            _ => (r >> 8) as i32 % 31 - 15,
                        };
                    }
                }
                let _ = col;
            }
            let good = encode_prefix_stream(&columns, rows, &q).expect("encodable");
            let mut streams = vec![good.clone(), good[..good.len() - 1].to_vec(), [&good[..], &[0]].concat()];
            for _ in 0..12 {
                let mut bad = good.clone();
                let bit = (next() % (8 * bad.len() as u64)) as usize;
                bad[bit / 8] ^= 0x80 >> (bit % 8);
                streams.push(bad);
            }
            for stream in streams.iter().filter(|s| !s.is_empty()) {
                for cache_rows in [rows, 97, 1] {
                    let read = |min_residuals: usize| {
                        let mut codes = CodeSet::default();
                        codes.prepare_windows(&columns, rows, min_residuals);
                        let (mut cache, mut resume) = (PrefixCache::default(), Vec::new());
                        let r = check_prefix_stream(&columns, &codes, rows, stream, 1000, &mut cache, cache_rows, &mut resume);
                        let mut got = Vec::new();
                        if r.is_ok() {
                            for j in 0..c {
                                let mut read = 0;
                                got.extend((0..cache.rows()).map(|t| cache.column(j).residual(t, &mut read)));
                            }
                        }
                        (r.map_err(|e| (e.code, e.offset)), got, resume)
                    };
                    let (with, without) = (read(0), read(usize::MAX));
                    assert!(with == without, "round {round}, cache of {cache_rows} rows: {:?} against {:?}", with.0, without.0);
                    compared += 1;
                }
            }
        }
        assert_eq!(compared, 40 * 15 * 3);
    }

    /// Every entry of every model's window table is what reading the window's items
    /// one by one gives: codes in order while each (with an escape's raw bits) lies
    /// inside the 11 bits, its residual fits a byte and is not `ESCAPED`, and the
    /// entry holds at most 16 residuals.
    #[test]
    fn window_tables_are_the_items_each_window_begins_with() {
        for model in 1..MODEL_COUNT as u8 {
            let code = PrefixCode::new(model);
            let table = WindowTable::new(&code);
            for w in 0..1u32 << WINDOW_BITS {
                let mut want = WindowEntry::default();
                let mut used = 0;
                loop {
                    // The window's bits after `used`, first bit highest, zeros after.
                    let rest = (w << used) & ((1 << WINDOW_BITS) - 1);
                    let (s, len) = code.decode(rest << (MAX_CODE_BITS - WINDOW_BITS));
                    let raw_bits = if (31..RESIDUAL_SYMBOLS).contains(&s) { 4 + (s as u32 - 31) / 2 } else { 0 };
                    let n = run_length(s).max(1);
                    if used + len + raw_bits > WINDOW_BITS || want.count as usize + n > WINDOW_RESIDUALS {
                        break;
                    }
                    if s < RESIDUAL_SYMBOLS {
                        let raw = (rest >> (WINDOW_BITS - len - raw_bits)) & ((1 << raw_bits) - 1);
                        match i8::try_from(residual_of(s, raw)) {
                            Ok(q) if q != ESCAPED => want.residuals[want.count as usize] = q,
                            _ => break,
                        }
                    }
                    want.count += n as u8;
                    used += len + raw_bits;
                }
                want.bits = used as u8;
                let got = &table.entries[w as usize];
                assert_eq!((got.count, got.bits, got.residuals), (want.count, want.bits, want.residuals), "model {model}, window {w:011b}");
            }
        }
    }

    #[test]
    fn every_code_is_complete_and_within_15_bits() {
        for lengths in CODE_LENGTHS.iter() {
            assert!(lengths.iter().all(|&l| (1..=15).contains(&l)));
            let kraft: u64 = lengths.iter().map(|&l| 1u64 << (15 - l)).sum();
            assert_eq!(kraft, 1 << 15);
        }
    }
}
