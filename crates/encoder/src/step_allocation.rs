//! Per-column quantizers for motions without a skeleton (angle space: MPEG-4 BAP
//! data), for the predictive encoder (`docs/encoder.md` section 12).
//!
//! In angle space DEF is `sum over columns of sum over frames |x - x'| / n`: each
//! column adds its own error, and a column's bits and error depend on its own
//! quantizer only (columns are coded independently, spec 5.3.2). So the allocation
//! with the fewest bits under a DEF bound is a knapsack over independent columns,
//! and one global step, which gives every column the same step, is only one point of
//! it: a column whose residuals are nearly all zero saves more bits per degree of
//! error at a coarser step than a busy one does. It is solved here the classic way:
//!
//! 1. every column is coded at each candidate [`Quantizer`] (step codes around the
//!    global step's, and a few dead zones) and from each candidate initial value,
//!    giving its bits and error. The initial values are the motion's frame 0, or
//!    +0.0: a masked pose (spec 4, [R-HEAD-15]) stores +0.0 in no bytes, against 4
//!    for any other value, so a column that starts at 0.03 degrees saves 32 bits for
//!    0.03 degrees of error in one frame;
//! 2. a Lagrangian: for a multiplier `λ`, every column takes the candidate with the
//!    least `bits + λ · error`; `λ` is bisected to the smallest value that meets the
//!    bound (the total error falls as `λ` grows);
//! 3. the Lagrangian lands on the lower convex hull and usually leaves some error
//!    budget unspent; a greedy pass spends it on the moves that save the most bits.
//!
//! Under a max-error bound every column takes, on its own, its cheapest candidate
//! whose largest error is within the bound.
//!
//! In position space a DOF's error moves joints that other DOFs move too, so DEF does
//! not split by column; the encoder keeps its weighted global step there.

use super::predictive::{code_column, column_kept, fixed_column_bits, CodedColumn, Quantizer, DEAD_ZONE};
use super::prep::Prepared;
use super::Goal;

/// Step codes tried either side of the global step's (2^(1/8) apart: a factor of
/// 2^(±STEP_SPAN/8) in step).
const STEP_SPAN: i32 = 24;

/// Dead zones tried at every step: plain rounding, the global step's default, and
/// two that round further toward zero (a larger dead zone trades error for zeros,
/// which the static models code in well under a bit).
pub(crate) const DEAD_ZONES: [f64; 4] = [0.0, DEAD_ZONE, 0.3, 0.45];

/// Bits of a stored initial value: an `f32` of a masked pose. (Not exact when the
/// encoder stores the pose unmasked, which it does when most of it is nonzero; the
/// choice is then only less good, and the encoder keeps the global step's coding
/// unless this one is estimated smaller as it will be stored.)
const STORED_START_BITS: f64 = 32.0;

/// What one quantizer and initial value cost one column over the whole clip.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    quantizer: Quantizer,
    /// The decoder's initial value (frame 0).
    start: f32,
    bits: f64,
    /// Sum over the frames of `|x - x'|`, in the column's unit.
    error: f64,
    /// Largest `|x - x'|`.
    max_error: f64,
}

/// The column `col` (all `n` frames) coded at `quantizer` from the initial value
/// `start`, in segments of `nd` rows, as the predictive encoder codes it: its bits
/// (fixed costs included, none when every residual is zero and the encoder leaves the
/// column out; the stored initial value) and errors (frame 0 included).
fn candidate(col: &[f32], nd: usize, quantizer: Quantizer, start: f32) -> Candidate {
    let mut last = start;
    let e0 = (f64::from(col[0]) - f64::from(start)).abs();
    let stored = if start.to_bits() == 0 { 0.0 } else { STORED_START_BITS };
    let (mut bits, mut error, mut max_error, mut segments, mut coded) = (stored, e0, e0, 0, false);
    let mut first = 1;
    while first < col.len() {
        let end = (first + nd).min(col.len());
        let c: CodedColumn = code_column(&col[first..end], last, quantizer);
        for (&x, &r) in col[first..end].iter().zip(&c.recon) {
            let e = (f64::from(x) - f64::from(r)).abs();
            error += e;
            max_error = max_error.max(e);
        }
        bits += c.bits;
        coded |= c.coding.model != 0;
        last = *c.recon.last().expect("a segment has rows");
        segments += 1;
        first = end;
    }
    if column_kept(start, coded) {
        bits += fixed_column_bits(segments);
    }
    Candidate { quantizer, start, bits, error, max_error }
}

/// Most work [`allocate`] does, in quantizer steps and model-cost terms (see
/// [`work_per_candidate`]): about a second. Past it the step codes are tried at a
/// stride of up to [`MAX_CODE_STRIDE`], and past that the allocation is not tried
/// (the global step's coding stands), so it never makes encoding superlinear.
const WORK: u64 = 1 << 28;
const MAX_CODE_STRIDE: u64 = 4;

/// Work of one candidate of one column: three predictors, each a pass over the `n`
/// values and, per segment, a code length under every model for the symbols in use
/// (counted as 2048 terms).
fn work_per_candidate(n: usize, nd: usize) -> u64 {
    let segments = (n.saturating_sub(1)).div_ceil(nd.max(1)) as u64;
    3 * (n as u64 + 2048 * segments)
}

/// Every candidate of column `col` around step code `around`, every `stride`-th code.
fn candidates(col: &[f32], nd: usize, around: u8, stride: usize) -> Vec<Candidate> {
    let lo = (i32::from(around) - STEP_SPAN).max(0);
    let hi = (i32::from(around) + STEP_SPAN).min(255);
    let starts: &[f32] = if col[0].to_bits() == 0 { &[0.0] } else { &[col[0], 0.0] };
    let mut out = Vec::with_capacity(starts.len() * DEAD_ZONES.len() * (hi - lo + 1) as usize);
    for &start in starts {
        // The global step's own code is always among them.
        for code in (lo..=hi).filter(|c| (c - i32::from(around)).rem_euclid(stride as i32) == 0) {
            for &dead_zone in &DEAD_ZONES {
                out.push(candidate(col, nd, Quantizer { step_code: code as u8, dead_zone }, start));
            }
        }
    }
    out
}

/// The candidate of `list` with the least `bits + lambda * error`.
fn cheapest(list: &[Candidate], lambda: f64) -> usize {
    let mut best = 0;
    for (i, c) in list.iter().enumerate() {
        let (a, b) = (c.bits + lambda * c.error, list[best].bits + lambda * list[best].error);
        if a < b || (a == b && c.error < list[best].error) {
            best = i;
        }
    }
    best
}

/// Per-column quantizers and initial values for an angle-space motion under `goal`
/// (bound `bound` on DEF or max error, in degrees), searched around `global` (the
/// global step's quantizers). `static_error` is the summed error of the static
/// columns, which the encoder does not code. `None` when no allocation meets the
/// bound, or when the motion is too large to try one within [`WORK`].
pub(crate) fn allocate(prep: &Prepared, nd: usize, goal: Goal, bound: f64, static_error: f64, global: &[Quantizer]) -> Option<(Vec<Quantizer>, Vec<f32>)> {
    let per_column = 2 * (2 * STEP_SPAN as u64 + 1) * DEAD_ZONES.len() as u64 * work_per_candidate(prep.n, nd);
    let stride = (prep.m() as u64).saturating_mul(per_column).div_ceil(WORK).max(1);
    if stride > MAX_CODE_STRIDE {
        return None;
    }
    let lists: Vec<Vec<Candidate>> = prep.cols.iter().zip(global).map(|(col, q)| candidates(col, nd, q.step_code, stride as usize)).collect();
    let chosen: Vec<usize> = match goal {
        Goal::MaxDefCm(_) => {
            // Half a part in 10^9 of headroom, so that the measurement (which adds the
            // same errors in another order) does not land a rounding above the bound.
            let budget = (bound * prep.n as f64 - static_error) * (1.0 - 5e-10);
            let total = |lambda: f64| lists.iter().map(|l| l[cheapest(l, lambda)].error).sum::<f64>();
            // λ in bits per unit of summed error, bisected on its logarithm.
            let (mut lo, mut hi) = (-40.0f64, 60.0f64);
            if budget < 0.0 || total(hi.exp2()) > budget {
                return None;
            }
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if total(mid.exp2()) <= budget {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let mut chosen: Vec<usize> = lists.iter().map(|l| cheapest(l, hi.exp2())).collect();
            spend_slack(&lists, &mut chosen, budget);
            chosen
        }
        Goal::MaxErrorCm(_) => {
            let mut chosen = Vec::with_capacity(lists.len());
            for l in &lists {
                let best = l
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| c.max_error <= bound)
                    .min_by(|a, b| a.1.bits.total_cmp(&b.1.bits).then(a.1.error.total_cmp(&b.1.error)))?;
                chosen.push(best.0);
            }
            chosen
        }
        Goal::MinMerit { .. } => return None,
    };
    Some(chosen.iter().zip(&lists).map(|(&i, l)| (l[i].quantizer, l[i].start)).unzip())
}

/// Spends the error budget the Lagrangian left: while some column has a candidate
/// with fewer bits whose extra error fits in what is left, the move that saves the
/// most bits is made. (At most 8 moves per column and 64 more: each move scans every
/// candidate, and a hostile motion must not make this quadratic.)
fn spend_slack(lists: &[Vec<Candidate>], chosen: &mut [usize], budget: f64) {
    let mut spent: f64 = chosen.iter().zip(lists).map(|(&i, l)| l[i].error).sum();
    for _ in 0..8 * lists.len() + 64 {
        let mut best: Option<(usize, usize, f64)> = None;
        for (j, l) in lists.iter().enumerate() {
            let now = l[chosen[j]];
            for (i, c) in l.iter().enumerate() {
                let saved = now.bits - c.bits;
                if saved > 0.0 && spent - now.error + c.error <= budget && best.is_none_or(|b| saved > b.2) {
                    best = Some((j, i, saved));
                }
            }
        }
        let Some((j, i, _)) = best else { return };
        spent += lists[j][i].error - lists[j][chosen[j]].error;
        chosen[j] = i;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A motion without a skeleton: `m` columns of a slow ramp over `n` frames.
    fn ramp(m: usize, n: usize) -> sibap_motion::Motion {
        let mut motion = sibap_motion::demo::walk_frames(2);
        motion.skeleton = None;
        motion.dof_names = (0..m).map(|c| format!("d{c}")).collect();
        motion.values = (0..n * m).map(|i| ((i / m) as f32 * 0.01) * (1 + i % m) as f32).collect();
        motion
    }

    #[test]
    fn the_candidates_keep_the_global_code_at_any_stride() {
        let col: Vec<f32> = (0..40).map(|i| (i as f32 * 0.3).cos() * 10.0).collect();
        for stride in 1..=4usize {
            let list = candidates(&col, 16, 100, stride);
            assert!(list.iter().all(|c| (i32::from(c.quantizer.step_code) - 100).rem_euclid(stride as i32) == 0));
            for &dz in &DEAD_ZONES {
                assert!(list.iter().any(|c| c.quantizer == Quantizer { step_code: 100, dead_zone: dz } && c.start == col[0]));
            }
            // Both starts: the column's own frame 0 and +0.0.
            assert_eq!(list.len(), 2 * DEAD_ZONES.len() * (2 * STEP_SPAN as usize / stride + 1));
        }
    }

    #[test]
    fn a_motion_past_the_work_bound_keeps_the_global_step() {
        // 60 columns x 20,000 frames: 28x the work bound at stride 1, so not tried
        // (and refused before any column is coded).
        let motion = ramp(60, 20_000);
        let prep = Prepared::new(&motion, crate::Variant::Improved).unwrap();
        let global = vec![Quantizer { step_code: 128, dead_zone: DEAD_ZONE }; prep.m()];
        assert!(allocate(&prep, 480, Goal::MaxDefCm(2.0), 2.0, 0.0, &global).is_none());
        // A small one is tried and meets its budget.
        let motion = ramp(4, 50);
        let prep = Prepared::new(&motion, crate::Variant::Improved).unwrap();
        let global = vec![Quantizer { step_code: 128, dead_zone: DEAD_ZONE }; prep.m()];
        let (q, starts) = allocate(&prep, 480, Goal::MaxDefCm(2.0), 2.0, 0.0, &global).expect("tried");
        assert_eq!((q.len(), starts.len()), (4, 4));
    }
}
