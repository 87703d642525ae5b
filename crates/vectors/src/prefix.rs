//! Mode 3 (spec 5.4), stated once more: the weights of 5.4.2, the Huffman code
//! lengths and canonical codes of 5.4.3, a stream writer and a bit-at-a-time reader
//! of 5.4.4, written from the spec's text and not from `sibap::prefix`, so that the
//! prefix-coded vectors are a third statement of the format next to the two readers.
//!
//! The writer takes the *items* of each column (a residual, or a run of 2, 4, 8 or
//! 16 zeros) as given, so a vector can choose any parse of its zeros and can write
//! streams that break [R-PFX-2]; [`items_of`] gives the parse 5.4.2's weights assume
//! (runs longest first). The reader can imitate the mistakes of [`Reader`], so a
//! vector can assert that it tells them apart from a conforming decoder.

use crate::rans;
use std::sync::OnceLock;

/// Symbols of a code: the 71 residual symbols of 5.3.4, then the run symbols 71..=74.
pub const SYMBOLS: usize = 75;
/// The longest code (5.4.3 step 2).
pub const MAX_LEN: usize = 15;
/// The CRC-32 of the 240 models' code lengths that spec 5.4.3 publishes.
pub const LENGTHS_CHECK: u32 = 0x18D4_58FA;

/// The zeros a run symbol stands for (5.4.1): `2^(s - 70)`.
pub fn run_len(s: usize) -> usize {
    assert!((71..=74).contains(&s), "symbol {s} is not a run symbol");
    1 << (s - 70)
}

/// The run symbol of a run of `n` zeros (`n` = 2, 4, 8 or 16).
pub fn run_symbol(n: u32) -> usize {
    match n {
        2 => 71,
        4 => 72,
        8 => 73,
        16 => 74,
        _ => panic!("no run symbol stands for {n} zeros"),
    }
}

/// The weights of model `id` (spec 5.4.2), line by line, in 128-bit integers.
pub fn weights(id: u8) -> [u128; SYMBOLS] {
    let f = &rans::model(id).f;
    let one: u128 = 1 << 40;
    let f0 = f[0] as u128;
    let d = (1u128 << 15) - f0;
    let mut w = [0u128; SYMBOLS];
    for s in 1..=70 {
        w[s] = f[s] as u128 * one / d;
    }
    let mut p = [0u128; 17];
    p[0] = one;
    for k in 0..=15 {
        p[k + 1] = (p[k] * f0) >> 15;
    }
    let q = p[16];
    w[74] = q * one / (one - q);
    // w[0], w[71..=73] start at 0 and collect what is left of a run after its 16s.
    w[0] = 0;
    for (r, &pr) in p.iter().enumerate().take(16) {
        let v = d * pr * (1 << 25) / (one - q);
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
    }
    for ws in &mut w {
        *ws = (*ws).max(1);
    }
    w
}

/// How the Huffman step breaks ties among nodes of equal weight: the spec's rule
/// (every leaf before every new node), or the mistake of taking new nodes first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ties {
    Spec,
    NewNodesFirst,
}

/// The code lengths of weights `w` (spec 5.4.3 steps 1-3), literally: the Huffman
/// tree by repeated selection of the two least nodes, the depth of each leaf, the
/// T.81 K.3 adjustment to 15 bits, and the lengths handed out by decreasing weight.
pub fn lengths_of(w: &[u128; SYMBOLS], ties: Ties) -> [u8; SYMBOLS] {
    // Step 1. A node: weight, whether it is new, and its place in its order (the
    // symbol for a leaf, the creation count for a new node).
    struct Node {
        w: u128,
        new: bool,
        seq: usize,
        parent: Option<usize>,
    }
    let mut nodes: Vec<Node> = (0..SYMBOLS).map(|s| Node { w: w[s], new: false, seq: s, parent: None }).collect();
    let mut live: Vec<usize> = (0..SYMBOLS).collect();
    let key = |n: &Node| (n.w, if ties == Ties::Spec { n.new } else { !n.new }, n.seq);
    let mut made = 0;
    while live.len() > 1 {
        let mut take = || {
            let (at, _) = live.iter().enumerate().min_by_key(|&(_, &i)| key(&nodes[i])).expect("two live nodes");
            live.remove(at)
        };
        let (a, b) = (take(), take());
        let id = nodes.len();
        nodes.push(Node { w: nodes[a].w + nodes[b].w, new: true, seq: made, parent: None });
        made += 1;
        nodes[a].parent = Some(id);
        nodes[b].parent = Some(id);
        live.push(id);
    }
    let depth = |mut i: usize| {
        let mut d = 0;
        while let Some(p) = nodes[i].parent {
            d += 1;
            i = p;
        }
        d
    };
    let mut bits = vec![0i64; SYMBOLS + 1];
    for s in 0..SYMBOLS {
        bits[depth(s)] += 1;
    }
    // Step 2.
    let deepest = (0..bits.len()).rev().find(|&d| bits[d] > 0).expect("a leaf");
    for d in (MAX_LEN + 1..=deepest).rev() {
        while bits[d] > 0 {
            let j = (0..=d - 2).rev().find(|&j| bits[j] > 0).expect("a shallower leaf");
            bits[d] -= 2;
            bits[d - 1] += 1;
            bits[j + 1] += 2;
            bits[j] -= 1;
        }
    }
    assert!(bits[MAX_LEN + 1..].iter().all(|&b| b == 0) && bits[0] == 0);
    // Step 3.
    let mut order: Vec<usize> = (0..SYMBOLS).collect();
    order.sort_by(|&a, &b| w[b].cmp(&w[a]).then(a.cmp(&b)));
    let mut lengths = [0u8; SYMBOLS];
    let mut next = order.iter();
    for (len, &count) in bits.iter().enumerate().take(MAX_LEN + 1).skip(1) {
        for _ in 0..count {
            lengths[*next.next().expect("as many lengths as symbols")] = len as u8;
        }
    }
    assert!(next.next().is_none(), "every symbol has a length");
    lengths
}

/// A model's canonical code (spec 5.4.3 step 4): per symbol its length and its code
/// (the `len` low bits, written most significant first).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Code {
    pub len: [u8; SYMBOLS],
    pub code: [u16; SYMBOLS],
}

impl Code {
    pub fn from_lengths(len: [u8; SYMBOLS]) -> Code {
        assert!(len.iter().all(|&l| (1..=MAX_LEN as u8).contains(&l)), "lengths 1 to 15");
        let kraft: u64 = len.iter().map(|&l| 1u64 << (MAX_LEN - l as usize)).sum();
        assert_eq!(kraft, 1 << MAX_LEN, "a complete code (spec 5.4.3)");
        let mut count = [0u32; MAX_LEN + 1];
        for &l in &len {
            count[l as usize] += 1;
        }
        let mut code = [0u16; SYMBOLS];
        // `first`: the first code of length l (the spec's `code`).
        let mut first: u32 = 0;
        for l in 1..=MAX_LEN {
            first = (first + count[l - 1]) << 1;
            for (k, s) in (0..SYMBOLS).filter(|&s| len[s] as usize == l).enumerate() {
                code[s] = (first + k as u32) as u16;
            }
        }
        Code { len, code }
    }

    /// The symbol whose code is the `l` bits `v`, if any.
    fn symbol(&self, l: usize, v: u32) -> Option<usize> {
        (0..SYMBOLS).find(|&s| self.len[s] as usize == l && self.code[s] as u32 == v)
    }
}

/// The code lengths of every model, checked against spec 5.4.3's CRC when first built.
fn all_lengths() -> &'static Vec<[u8; SYMBOLS]> {
    static LENGTHS: OnceLock<Vec<[u8; SYMBOLS]>> = OnceLock::new();
    LENGTHS.get_or_init(|| {
        let all: Vec<[u8; SYMBOLS]> = (1..=240u8).map(|id| lengths_of(&weights(id), Ties::Spec)).collect();
        let mut h = crc32fast::Hasher::new();
        for l in &all {
            h.update(l);
        }
        assert_eq!(h.finalize(), LENGTHS_CHECK, "the generator's code lengths differ from spec 5.4.3");
        all
    })
}

/// The code lengths of model `id` (1..=240).
pub fn lengths(id: u8) -> &'static [u8; SYMBOLS] {
    &all_lengths()[id as usize - 1]
}

/// The canonical code of model `id` (1..=240).
pub fn code(id: u8) -> &'static Code {
    static CODES: OnceLock<Vec<Code>> = OnceLock::new();
    &CODES.get_or_init(|| all_lengths().iter().map(|l| Code::from_lengths(*l)).collect())[id as usize - 1]
}

/// The canonical code model `id` would have with the tie mistake of [`Ties`].
pub fn code_with_ties(id: u8, ties: Ties) -> Code {
    match ties {
        Ties::Spec => code(id).clone(),
        Ties::NewNodesFirst => Code::from_lengths(lengths_of(&weights(id), ties)),
    }
}

// ---------------------------------------------------------------------------------
// Writing

/// One item of a column (spec 5.4.4): a residual, or a run of 2, 4, 8 or 16 zeros.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Item {
    Q(i32),
    Run(u32),
}

impl Item {
    /// The rows it covers.
    pub fn rows(&self) -> usize {
        match *self {
            Item::Q(_) => 1,
            Item::Run(n) => n as usize,
        }
    }
}

/// `zeros` residuals 0 the way 5.4.2's weights assume (informative text of 5.4.4):
/// runs of 16 first, then the binary digits of the rest, 8, 4, 2, and a residual 0.
pub fn zeros_longest_first(zeros: usize, out: &mut Vec<Item>) {
    out.extend(std::iter::repeat_n(Item::Run(16), zeros / 16));
    for (digit, item) in [(8, Item::Run(8)), (4, Item::Run(4)), (2, Item::Run(2)), (1, Item::Q(0))] {
        if (zeros % 16) & digit != 0 {
            out.push(item);
        }
    }
}

/// The items of one column's residuals, zeros longest first.
pub fn column_items(q: &[i32]) -> Vec<Item> {
    let mut out = Vec::new();
    let mut zeros = 0;
    for &v in q {
        if v == 0 {
            zeros += 1;
        } else {
            zeros_longest_first(zeros, &mut out);
            zeros = 0;
            out.push(Item::Q(v));
        }
    }
    zeros_longest_first(zeros, &mut out);
    out
}

/// The items of each predicted column whose model is not 0, in increasing `j`, for
/// residuals `q` (`rows` rows of `cols.len()`, row by row).
pub fn items_of(cols: &[[u8; 3]], rows: usize, q: &[i32]) -> Vec<Vec<Item>> {
    let c = cols.len();
    assert_eq!(q.len(), rows * c);
    let mut out = Vec::new();
    for (j, col) in cols.iter().enumerate() {
        let column: Vec<i32> = (0..rows).map(|t| q[t * c + j]).collect();
        if col[2] == 0 {
            assert!(column.iter().all(|&v| v == 0), "a column of model 0 codes no residual");
            continue;
        }
        out.push(column_items(&column));
    }
    out
}

/// A written stream: its bytes, its length in bits before the padding, and the bit at
/// which each item (per coded column) starts and where its code ends.
#[derive(Clone, Debug)]
pub struct Written {
    pub bytes: Vec<u8>,
    pub bits: usize,
    /// `(first bit of the item's code, bit after its code, bit after its raw bits)`.
    pub at: Vec<Vec<(usize, usize, usize)>>,
}

impl Written {
    /// Padding bits after the last item.
    pub fn padding(&self) -> usize {
        8 * self.bytes.len() - self.bits
    }
}

/// Write `items` (one list per predicted column whose model is not 0, in increasing
/// `j`) as a stream: each code most significant bit first, an escape's `E` raw bits
/// after it, most significant first, then zero bits to the byte boundary (spec
/// 5.4.4). The items are written as given: nothing checks that they cover the rows.
pub fn write(cols: &[[u8; 3]], items: &[Vec<Item>]) -> Written {
    let coded: Vec<u8> = cols.iter().map(|c| c[2]).filter(|&m| m != 0).collect();
    assert_eq!(coded.len(), items.len(), "one item list per coded column");
    let mut bits: Vec<bool> = Vec::new();
    let put = |bits: &mut Vec<bool>, v: u32, n: u32| {
        for k in (0..n).rev() {
            bits.push((v >> k) & 1 == 1);
        }
    };
    let mut at = Vec::new();
    for (&model, list) in coded.iter().zip(items) {
        let code = code(model);
        let mut col_at = Vec::new();
        for item in list {
            let start = bits.len();
            let (s, e, raw) = match *item {
                Item::Q(q) => rans::symbol(q),
                Item::Run(n) => (run_symbol(n), 0, 0),
            };
            put(&mut bits, code.code[s] as u32, code.len[s] as u32);
            let code_end = bits.len();
            put(&mut bits, raw, e);
            col_at.push((start, code_end, bits.len()));
        }
        at.push(col_at);
    }
    let n = bits.len();
    let mut bytes = vec![0u8; n.div_ceil(8)];
    for (i, &b) in bits.iter().enumerate() {
        if b {
            bytes[i >> 3] |= 0x80 >> (i & 7);
        }
    }
    Written { bytes, bits: n, at }
}

/// The stream of residuals `q`, zeros longest first (empty when every model is 0).
pub fn encode(cols: &[[u8; 3]], rows: usize, q: &[i32]) -> Vec<u8> {
    write(cols, &items_of(cols, rows, q)).bytes
}

// ---------------------------------------------------------------------------------
// Reading

/// A reader [`decode_as`] imitates: the conforming one, or one that makes a mistake a
/// mode-3 vector is built to catch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reader {
    Spec,
    /// Takes run symbol `s` for `2^(s - 71)` zeros (1, 2, 4, 8): the exponent off by one.
    RunsOffByOne,
    /// Reads an escape's raw bits least significant first.
    RawLsbFirst,
    /// Does not look at the padding bits after the last item.
    IgnoresPadding,
    /// Does not look at the bytes after the stream.
    IgnoresTrailing,
    /// Reads bits past the stream's end as zeros (no [R-PFX-3]).
    ZeroFills,
    /// Cuts a run that passes the column's last row at that row (no [R-PFX-2]).
    ClampsRuns,
    /// Reads the items row by row across the columns (row-major), not column by column.
    RowMajor,
    /// Builds its codes with new nodes before leaves on ties (5.4.3 step 1).
    TiesNewFirst,
}

/// Why a stream does not decode (byte offsets inside the stream).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fail {
    /// [R-PFX-2] a run passes the column's last row; the byte of its code's first bit.
    RunPastEnd(usize),
    /// [R-PFX-3] a bit is needed after the stream's last byte.
    Short,
    /// [R-PFX-4] a padding bit is set; the byte holding it.
    Padding(usize),
    /// [R-PFX-4] bytes follow the stream; the first of them.
    Trailing(usize),
}

/// One item as read: its column (`j` among the predicted columns), first row, symbol,
/// the bit its code starts at, and its raw-bit count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Read {
    pub j: usize,
    pub row: usize,
    pub s: usize,
    pub bit: usize,
    pub raw_bits: u32,
}

struct Bits<'a> {
    stream: &'a [u8],
    pos: usize,
    zero_fill: bool,
}

impl Bits<'_> {
    fn bit(&mut self) -> Result<u32, Fail> {
        let Some(&byte) = self.stream.get(self.pos >> 3) else {
            if self.zero_fill {
                self.pos += 1;
                return Ok(0);
            }
            return Err(Fail::Short);
        };
        let b = (byte >> (7 - (self.pos & 7))) & 1;
        self.pos += 1;
        Ok(b as u32)
    }
    /// A code read a bit at a time: after each bit, is it some symbol's code?
    fn symbol(&mut self, code: &Code) -> Result<usize, Fail> {
        let mut v = 0;
        for l in 1..=MAX_LEN {
            v = (v << 1) | self.bit()?;
            if let Some(s) = code.symbol(l, v) {
                return Ok(s);
            }
        }
        unreachable!("a complete code holds every 15-bit sequence's prefix")
    }
    fn raw(&mut self, e: u32, lsb_first: bool) -> Result<u32, Fail> {
        let mut v = 0;
        for k in 0..e {
            let b = self.bit()?;
            v = if lsb_first { v | b << k } else { (v << 1) | b };
        }
        Ok(v)
    }
}

/// Residual of symbol `s <= 70` with raw value `r` (spec 5.3.4).
fn residual(s: usize, r: u32) -> i32 {
    if s <= 30 {
        let a = s.div_ceil(2) as i32;
        if s % 2 == 1 {
            -a
        } else {
            a
        }
    } else {
        let e = 4 + (s as u32 - 31) / 2;
        let a = ((1u32 << e) + r) as i32;
        if (s - 31) % 2 == 1 {
            -a
        } else {
            a
        }
    }
}

/// The residuals of a stream by the reader of spec 5.4.4 (the length rule [R-PFX-1]
/// is the caller's).
pub fn decode(cols: &[[u8; 3]], rows: usize, stream: &[u8]) -> Result<Vec<i32>, Fail> {
    decode_as(cols, rows, stream, Reader::Spec).map(|(q, _)| q)
}

/// The residuals of a stream (`rows` rows of `cols.len()`, row by row) and every item
/// read, by the reader `how`.
pub fn decode_as(cols: &[[u8; 3]], rows: usize, stream: &[u8], how: Reader) -> Result<(Vec<i32>, Vec<Read>), Fail> {
    let c = cols.len();
    let mut q = vec![0i32; rows * c];
    let mut reads = Vec::new();
    let mut bits = Bits { stream, pos: 0, zero_fill: how == Reader::ZeroFills };
    let codes: Vec<Option<Code>> = cols
        .iter()
        .map(|col| (col[2] != 0).then(|| if how == Reader::TiesNewFirst { code_with_ties(col[2], Ties::NewNodesFirst) } else { code(col[2]).clone() }))
        .collect();
    // One item of column j at row t: the rows it covers (a residual is stored in q).
    let mut item = |bits: &mut Bits<'_>, q: &mut Vec<i32>, j: usize, t: usize| -> Result<usize, Fail> {
        let code = codes[j].as_ref().expect("a coded column");
        let start = bits.pos;
        let s = bits.symbol(code)?;
        if s <= 70 {
            let e = if s >= 31 { 4 + (s as u32 - 31) / 2 } else { 0 };
            let r = bits.raw(e, how == Reader::RawLsbFirst)?;
            q[t * c + j] = residual(s, r);
            reads.push(Read { j, row: t, s, bit: start, raw_bits: e });
            return Ok(1);
        }
        reads.push(Read { j, row: t, s, bit: start, raw_bits: 0 });
        let n = if how == Reader::RunsOffByOne { 1 << (s - 71) } else { run_len(s) };
        if t + n > rows {
            if how == Reader::ClampsRuns {
                return Ok(rows - t);
            }
            return Err(Fail::RunPastEnd(start / 8));
        }
        Ok(n)
    };
    let coded: Vec<usize> = (0..c).filter(|&j| cols[j][2] != 0).collect();
    if how == Reader::RowMajor {
        let mut pending = vec![0usize; c];
        for t in 0..rows {
            for &j in &coded {
                if pending[j] > 0 {
                    pending[j] -= 1;
                } else {
                    pending[j] = item(&mut bits, &mut q, j, t)? - 1;
                }
            }
        }
    } else {
        for &j in &coded {
            let mut t = 0;
            while t < rows {
                t += item(&mut bits, &mut q, j, t)?;
            }
        }
    }
    let end = bits.pos;
    // (A zero-filling reader can end past the last byte: it has no padding to check.)
    let last = stream.get(end / 8).copied().unwrap_or(0);
    if end % 8 != 0 && how != Reader::IgnoresPadding && (last << (end % 8)) != 0 {
        return Err(Fail::Padding(end / 8));
    }
    if end.div_ceil(8) < stream.len() && how != Reader::IgnoresTrailing {
        return Err(Fail::Trailing(end.div_ceil(8)));
    }
    Ok((q, reads))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clips::small_q;
    use crate::rng::Rng;

    /// The generator's code lengths are the library's (both are also checked against
    /// the spec's CRC-32), and its CRC is the library's.
    #[test]
    fn the_generators_code_lengths_agree_with_the_library() {
        for id in 1..=240u8 {
            assert_eq!(lengths(id), &sibap::prefix::CODE_LENGTHS[id as usize - 1], "model {id}");
        }
        assert_eq!(sibap::prefix::code_lengths_crc(), LENGTHS_CHECK);
    }

    /// Step 3's remark: a symbol's length is not always its Huffman depth, and the tie
    /// mistake builds other codes for some models (so the vectors can catch it).
    #[test]
    fn the_tie_rule_matters_for_some_models() {
        let differ = (1..=240u8).filter(|&id| lengths_of(&weights(id), Ties::NewNodesFirst) != *lengths(id)).count();
        assert!(differ > 0, "no model's code depends on the tie rule");
    }

    /// Random streams read back, and the canonical codes are prefix-free.
    #[test]
    fn streams_round_trip() {
        for id in 1..=240u8 {
            let c = code(id);
            for a in 0..SYMBOLS {
                for b in 0..SYMBOLS {
                    if a != b && c.len[a] <= c.len[b] {
                        assert_ne!(c.code[b] >> (c.len[b] - c.len[a]), c.code[a], "model {id}: code of {a} is a prefix of {b}'s");
                    }
                }
            }
        }
        let mut rng = Rng::new(11);
        for case in 0..300 {
            let ncols = rng.below(7);
            let rows = 1 + rng.below(50);
            let cols: Vec<[u8; 3]> = (0..ncols).map(|_| [0, 0, if rng.chance(20) { 0 } else { 1 + rng.below(240) as u8 }]).collect();
            let q: Vec<i32> = (0..rows * ncols)
                .map(|i| {
                    if cols[i % ncols][2] == 0 || rng.chance(40) {
                        0
                    } else if rng.chance(5) {
                        ((1i32 << 23) + rng.below(1 << 23) as i32) * if rng.chance(50) { -1 } else { 1 }
                    } else {
                        small_q(&mut rng)
                    }
                })
                .collect();
            let s = encode(&cols, rows, &q);
            assert_eq!(decode(&cols, rows, &s), Ok(q.clone()), "case {case}");
            let (row_major, _) = decode_as(&cols, rows, &s, Reader::RowMajor).unwrap_or_default();
            if cols.iter().filter(|c| c[2] != 0).count() <= 1 {
                assert_eq!(row_major, q, "one coded column: row-major is column-major");
            }
        }
    }
}
