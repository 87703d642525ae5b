//! Mode 2 (spec 5.3), stated once more: steps, the model family, the residual
//! alphabet and the interleaved rANS coder, written from the spec's text and not
//! from `container::predictive`, so that the predictive vectors are a third
//! statement of the format next to the two readers.

use std::sync::OnceLock;

/// `MANT[i]` of spec 5.3.1, as bit patterns.
const MANT: [u32; 8] = [0x3F80_0000, 0x3F8B_95C2, 0x3F98_37F0, 0x3FA5_FED7, 0x3FB5_04F3, 0x3FC5_672A, 0x3FD7_44FD, 0x3FEA_C0C7];
const DECAY: [u64; 15] = [16, 40, 64, 88, 112, 136, 160, 184, 204, 220, 232, 241, 247, 252, 255];
/// The CRC-32 of the 240 `cum` tables that spec 5.3.3 publishes.
pub const MODELS_CHECK: u32 = 0xB9AB_E1DE;
const SCALE: u64 = 1 << 15;
const LOW: u64 = 1 << 16;

/// `step(k) = MANT[k & 7] * 2^((k >> 3) - 16)` (spec 5.3.1).
pub fn step(code: u8) -> f32 {
    f32::from_bits(MANT[(code & 7) as usize]) * ((code >> 3) as f64 - 16.0).exp2() as f32
}

/// One model: 71 frequencies and their 72 cumulative sums.
pub struct Model {
    pub f: [u64; 71],
    pub cum: [u64; 72],
}

/// Model `1 + 16t + z`, the pseudo-code of spec 5.3.3 line by line.
fn build(t: usize, z: u32) -> Model {
    let (mut dir, mut cls) = ([0u64; 16], [0u64; 24]);
    let (mut g, mut k) = (1u64 << 24, 1u64);
    while g > 0 && k < 1 << 24 {
        if k <= 15 {
            dir[k as usize] = g;
        } else {
            cls[k.ilog2() as usize] += g;
        }
        g = g * DECAY[t] / 256;
        k += 1;
    }
    let mut w = [0u64; 71];
    w[0] = ((1u64 << 24) << z) >> 2;
    for (s, ws) in w.iter_mut().enumerate().skip(1) {
        *ws = if s <= 30 { dir[s.div_ceil(2)] } else { cls[4 + (s - 31) / 2] };
    }
    let total: u64 = w.iter().sum();
    let mut f = [0u64; 71];
    for s in 0..71 {
        f[s] = 1 + w[s] * (SCALE - 71) / total;
    }
    f[0] += SCALE - f.iter().sum::<u64>();
    let mut cum = [0u64; 72];
    for s in 0..71 {
        cum[s + 1] = cum[s] + f[s];
    }
    Model { f, cum }
}

/// Model `id` (1..=240).
pub fn model(id: u8) -> &'static Model {
    static MODELS: OnceLock<Vec<Model>> = OnceLock::new();
    let all = MODELS.get_or_init(|| {
        let all: Vec<Model> = (0..240).map(|i| build(i / 16, (i % 16) as u32)).collect();
        let mut h = crc32fast::Hasher::new();
        for m in &all {
            for c in m.cum {
                h.update(&(c as u16).to_le_bytes());
            }
        }
        assert_eq!(h.finalize(), MODELS_CHECK, "the generator's models differ from spec 5.3.3");
        all
    });
    &all[id as usize - 1]
}

/// Symbol, raw-bit count and raw value of residual `q` (spec 5.3.4).
pub fn symbol(q: i32) -> (usize, u32, u32) {
    let a = q.unsigned_abs();
    assert!(a < 1 << 24, "|q| < 2^24");
    if a <= 15 {
        (if q < 0 { 2 * a as usize - 1 } else { 2 * a as usize }, 0, 0)
    } else {
        let l = a.ilog2();
        (31 + 2 * (l as usize - 4) + (q < 0) as usize, l, a - (1 << l))
    }
}

/// One coding operation on a state: a symbol of a model, or `bits` raw bits.
enum Op {
    Sym { st: usize, model: u8, s: usize },
    Raw { st: usize, bits: u32, v: u32 },
}

/// The state of each predicted column (spec 5.3.5): the columns whose model is
/// not 0, counted `i = 0, 1, ...` in increasing `j`, use state `i mod 4`.
pub fn states(cols: &[[u8; 3]]) -> Vec<usize> {
    let mut i = 0;
    cols.iter()
        .map(|c| {
            let st = i % 4;
            i += (c[2] != 0) as usize;
            st
        })
        .collect()
}

/// The operations of a segment in decoding order (spec 5.3.5).
fn ops(cols: &[[u8; 3]], rows: usize, q: &[i32]) -> Vec<Op> {
    let c = cols.len();
    assert_eq!(q.len(), rows * c);
    let states = states(cols);
    let mut out = Vec::new();
    for r in 0..rows {
        for (j, col) in cols.iter().enumerate() {
            let v = q[r * c + j];
            if col[2] == 0 {
                assert_eq!(v, 0, "a column of model 0 codes no residual");
                continue;
            }
            let st = states[j];
            let (s, l, raw) = symbol(v);
            out.push(Op::Sym { st, model: col[2], s });
            if l > 16 {
                out.push(Op::Raw { st, bits: 16, v: raw & 0xFFFF });
                out.push(Op::Raw { st, bits: l - 16, v: raw >> 16 });
            } else if l > 0 {
                out.push(Op::Raw { st, bits: l, v: raw });
            }
        }
    }
    out
}

/// The stream of a segment, by the encoder of spec 5.3.5 (informative text):
/// empty when every model is 0.
pub fn encode(cols: &[[u8; 3]], rows: usize, q: &[i32]) -> Vec<u8> {
    let ops = ops(cols, rows, q);
    if cols.iter().all(|c| c[2] == 0) {
        return Vec::new();
    }
    let mut x = [LOW; 4];
    let mut words: Vec<u16> = Vec::new();
    for op in ops.iter().rev() {
        let (st, x_max) = match *op {
            Op::Sym { st, model: id, s } => (st, model(id).f[s] << 17),
            Op::Raw { st, bits, .. } => (st, 1u64 << (32 - bits)),
        };
        while x[st] >= x_max {
            words.push(x[st] as u16);
            x[st] >>= 16;
        }
        x[st] = match *op {
            Op::Sym { model: id, s, .. } => {
                let m = model(id);
                (x[st] / m.f[s]) * SCALE + x[st] % m.f[s] + m.cum[s]
            }
            Op::Raw { bits, v, .. } => (x[st] << bits) + v as u64,
        };
        assert!((LOW..1 << 32).contains(&x[st]), "rANS state out of range");
    }
    let mut out: Vec<u8> = x.iter().flat_map(|&v| (v as u32).to_le_bytes()).collect();
    for w in words.iter().rev() {
        out.extend_from_slice(&w.to_le_bytes());
    }
    out
}

/// Why a stream does not decode (offsets are inside the stream).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fail {
    /// [R-PRED-6] initial state `i` below 2^16.
    StateLow(usize),
    /// [R-PRED-7] a word is needed after the last one.
    Short,
    /// [R-PRED-8] words left; the byte offset of the first unread one.
    Left(usize),
    /// [R-PRED-8] state `i` does not end at 2^16.
    Final(usize),
}

/// The residuals of a stream, by the decoder of spec 5.3.5 (the length rules of
/// [R-PRED-4] are the caller's).
pub fn decode(cols: &[[u8; 3]], rows: usize, stream: &[u8]) -> Result<Vec<i32>, Fail> {
    decode_traced(cols, rows, stream, Renorm::Spec).map(|(q, _)| q)
}

/// When a decoder shifts in the next word.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Renorm {
    /// Spec 5.3.5: while `x < 2^16`.
    Spec,
    /// The off-by-one a decoder can make: also at `x = 2^16`.
    AtLow,
}

/// Where a state was exactly `2^16` at a renormalisation check (the spec shifts no
/// word in there): its row, and whether the check followed a raw value (else a symbol).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AtLow {
    pub row: usize,
    pub after_raw: bool,
}

/// [`decode`] with every [`AtLow`] it met, and with the renormalisation rule `rule`.
pub fn decode_traced(cols: &[[u8; 3]], rows: usize, stream: &[u8], rule: Renorm) -> Result<(Vec<i32>, Vec<AtLow>), Fail> {
    let c = cols.len();
    if cols.iter().all(|c| c[2] == 0) {
        return Ok((vec![0; rows * c], Vec::new()));
    }
    let at_low = std::cell::RefCell::new(Vec::new());
    let row_now = std::cell::Cell::new(0usize);
    let mut x = [0u64; 4];
    for (i, xi) in x.iter_mut().enumerate() {
        *xi = u32::from_le_bytes(stream[4 * i..4 * i + 4].try_into().expect("4 bytes")) as u64;
        if *xi < LOW {
            return Err(Fail::StateLow(i));
        }
    }
    let mut pos = 16usize;
    let renorm = |x: &mut u64, pos: &mut usize, after_raw: bool| -> Result<(), Fail> {
        if *x == LOW {
            at_low.borrow_mut().push(AtLow { row: row_now.get(), after_raw });
        }
        if *x < LOW || (rule == Renorm::AtLow && *x == LOW) {
            let w = stream.get(*pos..*pos + 2).ok_or(Fail::Short)?;
            *x = (*x << 16) | u16::from_le_bytes([w[0], w[1]]) as u64;
            *pos += 2;
        }
        Ok(())
    };
    let uniform = |x: &mut u64, pos: &mut usize, k: u32| -> Result<u32, Fail> {
        let v = (*x & ((1 << k) - 1)) as u32;
        *x >>= k;
        renorm(x, pos, true)?;
        Ok(v)
    };
    let states = states(cols);
    let mut out = Vec::with_capacity(rows * c);
    for r in 0..rows {
        row_now.set(r);
        for (j, col) in cols.iter().enumerate() {
            if col[2] == 0 {
                out.push(0);
                continue;
            }
            let (m, st) = (model(col[2]), states[j]);
            let slot = x[st] & (SCALE - 1);
            let s = (0..71).rev().find(|&s| m.cum[s] <= slot).expect("cum[0] = 0");
            x[st] = m.f[s] * (x[st] >> 15) + slot - m.cum[s];
            renorm(&mut x[st], &mut pos, false)?;
            let q = if s <= 30 {
                let a = s.div_ceil(2) as i32;
                if s % 2 == 1 {
                    -a
                } else {
                    a
                }
            } else {
                let l = 4 + (s as u32 - 31) / 2;
                let r = if l <= 16 {
                    uniform(&mut x[st], &mut pos, l)?
                } else {
                    let lo = uniform(&mut x[st], &mut pos, 16)?;
                    lo | uniform(&mut x[st], &mut pos, l - 16)? << 16
                };
                let a = ((1u32 << l) + r) as i32;
                if (s - 31) % 2 == 1 {
                    -a
                } else {
                    a
                }
            };
            out.push(q);
        }
    }
    if pos != stream.len() {
        return Err(Fail::Left(pos));
    }
    match x.iter().position(|&v| v != LOW) {
        Some(i) => Err(Fail::Final(i)),
        None => Ok((out, at_low.into_inner())),
    }
}

#[cfg(test)]
mod tests {
    use crate::clips::small_q;
    use crate::rans;
    use crate::rng::Rng;
    use sibap::predictive::{decode_residuals, encode_residuals, step_of_code, ColumnCoding, Predictor};

    /// The generator's statement of spec 5.3 and the library's agree: steps, and
    /// streams byte for byte in both directions (the models are checked against the
    /// spec's CRC-32 when first built).
    #[test]
    fn the_generators_mode_2_agrees_with_the_library() {
        for code in 0..=255u8 {
            assert_eq!(rans::step(code).to_bits(), step_of_code(code).to_bits(), "step({code})");
        }
        let mut rng = Rng::new(7);
        for case in 0..200 {
            let c = rng.below(9);
            let rows = 1 + rng.below(40);
            let cols: Vec<[u8; 3]> =
                (0..c).map(|_| [rng.below(256) as u8, rng.below(3) as u8, if rng.chance(20) { 0 } else { 1 + rng.below(240) as u8 }]).collect();
            let q: Vec<i32> = (0..rows * c)
                .map(|i| {
                    if cols[i % c.max(1)][2] == 0 {
                        0
                    } else if rng.chance(5) {
                        let l = 4 + rng.below(20) as u32;
                        ((1i32 << l) + rng.below(1 << l) as i32).min((1 << 24) - 1) * if rng.chance(50) { -1 } else { 1 }
                    } else {
                        small_q(&mut rng)
                    }
                })
                .collect();
            let lib_cols: Vec<ColumnCoding> =
                cols.iter().map(|c| ColumnCoding { step_code: c[0], predictor: Predictor::from_code(c[1]).expect("0..=2"), model: c[2] }).collect();
            let ours = rans::encode(&cols, rows, &q);
            assert_eq!(encode_residuals(&lib_cols, rows, &q).expect("encodable"), ours, "case {case}: streams differ");
            assert_eq!(rans::decode(&cols, rows, &ours), Ok(q.clone()), "case {case}");
            let mut back = Vec::new();
            decode_residuals(&lib_cols, rows, &ours, 0, &mut back).expect("the library decodes the generator's stream");
            assert_eq!(back, q, "case {case}");
        }
    }
}
