//! BAP-Indexing (paper Sec. III-A): equal-frequency bucketing of a segment's values
//! into at most `2^b` buckets, with the paper's resolution quantization term (RQT).
//!
//! 1. Every value `v` is multiplied by the RQT `M` and rounded to an integer key
//!    (Step 1). `M` is a power of ten; by default ([`auto_rqt`]) the one that keeps
//!    seven significant digits of the largest magnitude in the pool, the precision of
//!    an `f32`, so that only values an `f32` can barely tell apart share a key.
//! 2. The histogram of the keys is cut into vertical strips of (as nearly as the
//!    histogram allows) equal area (Step 2): walking the keys in order, a strip closes
//!    as soon as it holds `remaining values / remaining strips`, or one key earlier when
//!    that is closer to the target. A key is never split, so a heavy key makes a strip
//!    on its own and fewer than `2^b` strips may result; when no more keys remain than
//!    strips, every key gets its own strip. Key 0 (the exact zeros: dropped values and
//!    DOFs at rest) always forms a strip of its own, and so do rare extreme keys
//!    (beyond [`OUTLIER_FACTOR`] times the 99th percentile of the magnitudes, at most
//!    `2^b / 16` of them, farthest first): an Euler angle wrapping from +180° to -180°
//!    is a single 360° difference that a strip of ordinary values would represent
//!    badly, and in closed loop a badly represented jump takes many frames to catch
//!    up.
//! 3. A strip's representative is the mean of its members, the value that minimises
//!    the squared error of replacing them (the strip of key 0 is represented by exactly
//!    0.0, so that a dropped value and a zero difference are the same table entry).
//!    Equal representatives are merged; the table is sorted and strictly increasing.
//!
//! The table always holds 0.0 (added, or put in place of the entry nearest zero when
//! the pool has no zero), so a dropped value always has an index in a dense segment.

/// At most `2^b / OUTLIER_SHARE` strips go to outliers.
pub const OUTLIER_SHARE: usize = 16;
/// A key is an outlier when its magnitude exceeds this many times the 99th percentile
/// of the pool's magnitudes (Euler angles wrapping at ±180°, capture glitches).
pub const OUTLIER_FACTOR: f64 = 4.0;

/// Table entry index meaning "value 0" in a code matrix (the encoder's marker for
/// a dropped or zero value, whatever index 0.0 has in the table).
pub const ZERO_CODE: u16 = u16::MAX;

/// The RQT that keeps 7 significant digits of `max_abs`: `10^(6 - floor(log10(max_abs)))`.
pub fn auto_rqt(max_abs: f64) -> f64 {
    if !(max_abs > 0.0) || !max_abs.is_finite() {
        return 1.0;
    }
    10f64.powi(6 - max_abs.log10().floor() as i32)
}

/// A segment's lookup table.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// Strictly increasing; holds 0.0 at [`Table::zero`].
    pub entries: Vec<f32>,
    /// `entries` as `f64`, then `+inf` up to a power of two of at least `BLOCK`, for
    /// [`Table::nearest`].
    wide: Vec<f64>,
    /// The first entry of each block of `BLOCK` in `wide` (`+inf` past its end): the
    /// coarse level of [`Table::nearest`] for tables of up to `BLOCK²` entries.
    block_starts: [f64; BLOCK],
    pub zero: usize,
    /// The RQT used.
    pub rqt: f64,
    /// Last key of each strip, increasing (for [`Table::entry_of_member`]).
    upper_keys: Vec<i64>,
    /// Entry of each strip.
    strip_entry: Vec<u16>,
}

/// A segment's table as an index lane keeps it: the entries and where 0.0 is, which is
/// all that sizing and writing read. A lane holds one per segment, so at short
/// segments [`Table`]'s lookup structures would weigh as much as the codes.
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentTable {
    /// Strictly increasing; holds 0.0 at `zero`.
    pub entries: Vec<f32>,
    pub zero: usize,
}

impl SegmentTable {
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

#[inline]
fn key(v: f64, rqt: f64) -> i64 {
    (v * rqt).round() as i64
}

/// Entries per block of [`Table::nearest`]'s two-level search.
const BLOCK: usize = 16;

/// `entries` as `f64`, padded with `+inf` to a power of two of at least `BLOCK`, and
/// the first entry of each block (see [`Table::nearest`]).
fn widened(entries: &[f32]) -> (Vec<f64>, [f64; BLOCK]) {
    let mut wide: Vec<f64> = entries.iter().map(|&e| e as f64).collect();
    wide.resize(entries.len().next_power_of_two().max(BLOCK), f64::INFINITY);
    let mut block_starts = [f64::INFINITY; BLOCK];
    for (start, &e) in block_starts.iter_mut().zip(wide.iter().step_by(BLOCK)) {
        *start = e;
    }
    (wide, block_starts)
}

impl Table {
    /// Bucket `pool` into at most `2^bits` strips (see the module documentation).
    ///
    /// `pool` is scratch: it is sorted in place. Beyond it the build holds 4 bytes per
    /// distinct key (where each run of equal keys starts) and a few per strip, so a
    /// segment as long as the clip costs at most 1.5 times its pool.
    ///
    /// # Panics
    /// If `pool` holds 2^32 - 1 values or more (a segment holds at most 65,535 rows of
    /// 65,535 columns, fewer).
    pub fn build(pool: &mut [f64], bits: u8, rqt: Option<f64>) -> Table {
        assert!(pool.len() < u32::MAX as usize, "a segment's pool of {} values is over 2^32 - 2", pool.len());
        let max_abs = pool.iter().fold(0f64, |a, v| a.max(v.abs()));
        let rqt = rqt.unwrap_or_else(|| auto_rqt(max_abs));
        // `key` is monotone in the value, so sorting the values sorts the keys and
        // makes each key a run; within a run the values are in increasing order,
        // the order each key's sum adds them in. The exact +0.0 values (dropped differences, DOFs at rest: often most of the
        // pool) are moved to the end and left out of the sort, then put back between
        // -0.0 and the positives, inside key 0's run. They count in that run but add
        // nothing to a sum: key 0's strip is represented by 0.0.
        let total = pool.len();
        let mut nonzero = 0;
        for i in 0..total {
            if pool[i].to_bits() != 0 {
                pool.swap(nonzero, i);
                nonzero += 1;
            }
        }
        let zeros = total - nonzero;
        pool[..nonzero].sort_unstable_by(f64::total_cmp);
        let plus_zero = pool[..nonzero].partition_point(|v| v.total_cmp(&0.0).is_lt());
        pool[plus_zero..].rotate_right(zeros);
        // Distinct keys: run `i` is `pool[starts[i]..starts[i + 1]]` (counted first, so
        // that the list is allocated once at its size).
        let mut runs = 0usize;
        let mut previous = None;
        for &v in pool.iter() {
            let k = key(v, rqt);
            if previous != Some(k) {
                runs += 1;
                previous = Some(k);
            }
        }
        // u32: a segment's pool holds at most 65,535 rows of 65,535 columns, < 2^32.
        let mut starts: Vec<u32> = Vec::with_capacity(runs + 1);
        let mut zero_pos = None;
        let mut previous = None;
        for (i, &v) in pool.iter().enumerate() {
            let k = key(v, rqt);
            if previous != Some(k) {
                if k == 0 {
                    zero_pos = Some(starts.len());
                }
                starts.push(i as u32);
                previous = Some(k);
            }
        }
        let d = starts.len();
        starts.push(total as u32);
        let run_start = |i: usize| starts[i] as usize;
        let key_of = |i: usize| key(pool[run_start(i)], rqt);
        let count_of = |i: usize| run_start(i + 1) - run_start(i);
        let sum_of = |i: usize| pool[run_start(i) + 1..run_start(i + 1)].iter().fold(pool[run_start(i)], |s, &v| s + v);
        let nb = 1usize << bits;
        // Strips of their own (increasing positions): key 0, and rare extreme keys
        // (outliers).
        let mut forced: Vec<usize> = zero_pos.into_iter().collect();
        let budget = if nb >= 32 { nb / OUTLIER_SHARE } else { 0 };
        if budget > 0 && total > 0 {
            // The 99th percentile of all magnitudes; the exact zeros are the smallest.
            let rank = ((total as f64 * 0.99).ceil() as usize).clamp(1, total) - 1;
            let q99 = if rank < zeros { 0.0 } else { nth_smallest_magnitude(&pool[..plus_zero], &pool[plus_zero + zeros..], rank - zeros) };
            let limit = OUTLIER_FACTOR * q99 * rqt;
            if limit > 0.0 && d > 0 {
                // The `budget` keys farthest from zero beyond the limit: the keys
                // increase, so the farthest left is at one end of the runs (ties: the
                // lower key first).
                let (mut lo, mut hi, mut taken) = (0usize, d - 1, 0usize);
                while taken < budget && lo <= hi {
                    let (kl, kh) = (key_of(lo), key_of(hi));
                    let (i, k) = if kl.unsigned_abs() >= kh.unsigned_abs() { (lo, kl) } else { (hi, kh) };
                    if (k as f64).abs() <= limit {
                        break;
                    }
                    forced.push(i);
                    taken += 1;
                    if i == lo {
                        lo += 1;
                    } else if hi == 0 {
                        break;
                    } else {
                        hi -= 1;
                    }
                }
                forced.sort_unstable();
            }
        }
        // Forced keys from position `i` on, and the first forced position >= `i`.
        let forced_from = |i: usize| forced.len() - forced.partition_point(|&f| f < i);
        let next_forced = |i: usize| forced.get(forced.partition_point(|&f| f < i)).copied().unwrap_or(usize::MAX);
        let mut rem_normal = (total - forced.iter().map(|&f| count_of(f)).sum::<usize>()) as f64;
        let mut strips: Vec<(usize, usize)> = Vec::new();
        let mut i = 0;
        let mut rem_b = nb;
        while i < d {
            if d - i <= rem_b {
                strips.extend((i..d).map(|k| (k, k + 1)));
                break;
            }
            if rem_b == 1 || rem_b <= forced_from(i) {
                strips.push((i, d));
                break;
            }
            let start = i;
            let stop = next_forced(i);
            if stop == i {
                i += 1;
            } else {
                let target = rem_normal / (rem_b - forced_from(i)) as f64;
                let mut cnt = 0usize;
                while i < d && i != stop {
                    let c = count_of(i);
                    let with = (cnt + c) as f64;
                    if cnt > 0 && with > target && with - target > target - cnt as f64 {
                        break;
                    }
                    cnt += c;
                    i += 1;
                    if cnt as f64 >= target {
                        break;
                    }
                }
                rem_normal -= cnt as f64;
            }
            strips.push((start, i));
            rem_b -= 1;
        }
        // Representatives.
        let reps: Vec<f32> = strips
            .iter()
            .map(|&(a, b)| {
                let holds_zero = zero_pos.is_some_and(|z| a <= z && z < b);
                if holds_zero {
                    0.0
                } else {
                    let s = (a..b).fold(0f64, |s, r| s + sum_of(r));
                    (s / (run_start(b) - run_start(a)) as f64) as f32
                }
            })
            .collect();
        let upper_keys: Vec<i64> = strips.iter().map(|&(_, b)| key_of(b - 1)).collect();
        Table::from_strips(reps, upper_keys, nb, rqt)
    }

    /// The table of strips with representatives `reps` (increasing) and last keys
    /// `upper_keys`: 0.0 put in (a strip of its own when `nb` allows, else in place of
    /// the representative nearest zero), equal representatives merged.
    fn from_strips(mut reps: Vec<f32>, mut upper_keys: Vec<i64>, nb: usize, rqt: f64) -> Table {
        if !reps.contains(&0.0) {
            if reps.len() < nb {
                // A strip of no members, so that 0.0 has an entry.
                let pos = reps.partition_point(|&r| r < 0.0);
                reps.insert(pos, 0.0);
                // No member maps to it: it shares its upper key with the strip before it.
                let k = if pos == 0 { i64::MIN } else { upper_keys[pos - 1] };
                upper_keys.insert(pos, k);
            } else {
                let pos = (0..reps.len()).min_by(|&a, &b| reps[a].abs().total_cmp(&reps[b].abs())).expect("nb >= 2 strips");
                reps[pos] = 0.0;
            }
        }
        // Merge equal representatives (and any out-of-order rounding).
        let mut entries: Vec<f32> = Vec::with_capacity(reps.len());
        let mut strip_entry = Vec::with_capacity(reps.len());
        for &r in &reps {
            if entries.last().is_none_or(|&l| r > l) {
                entries.push(r);
            }
            strip_entry.push((entries.len() - 1) as u16);
        }
        let zero = entries.iter().position(|&e| e == 0.0).expect("0.0 was put in the table");
        let (wide, block_starts) = widened(&entries);
        Table { entries, wide, block_starts, zero, rqt, upper_keys, strip_entry }
    }

    /// The entry of the strip `v` was bucketed into (`v` must be a member of the pool
    /// the table was built from; open-loop quantization).
    #[inline]
    pub fn entry_of_member(&self, v: f64) -> u16 {
        let k = key(v, self.rqt);
        let s = self.upper_keys.partition_point(|&u| u < k).min(self.upper_keys.len() - 1);
        self.strip_entry[s]
    }

    /// The entry nearest to `r` (ties: the lower entry).
    ///
    /// The closed-loop passes call this once per kept value, each call waiting on the
    /// previous one's result, so what counts is the latency, and a binary search's
    /// compare-and-branch steps are mispredicted half the time (LLVM turns a
    /// branch-free step back into a branch). Tables of up to `BLOCK²` entries (every
    /// table of 8-bit indices) are searched instead by counting: the block starts
    /// below `r`, then the entries below `r` in that block, `BLOCK` compares each,
    /// without a branch. Larger tables take the binary search.
    #[inline]
    pub fn nearest(&self, r: f64) -> u16 {
        let e = &self.wide;
        let len = self.entries.len();
        // Lower bound: the last entry < r, or 0.
        let base = if e.len() <= BLOCK * BLOCK {
            let blocks_below = self.block_starts.iter().filter(|&&x| x < r).count();
            let start = BLOCK * blocks_below.saturating_sub(1);
            let block: &[f64; BLOCK] = e[start..start + BLOCK].try_into().expect("wide is a whole number of blocks");
            (start + block.iter().filter(|&&x| x < r).count()).saturating_sub(1)
        } else {
            let mut base = 0usize;
            let mut half = e.len() / 2;
            while half > 0 {
                if e[base + half] < r {
                    base += half;
                }
                half /= 2;
            }
            base
        };
        // e[base] < r <= e[base + 1], or r <= e[0].
        if e[base] >= r || base + 1 == len {
            return base as u16;
        }
        if e[base + 1] - r < r - e[base] {
            (base + 1) as u16
        } else {
            base as u16
        }
    }

    /// Replace every entry (except 0.0) that was assigned a value by the mean of the
    /// values assigned to it (`sums[e] / counts[e]`); a Lloyd step. The table is
    /// sorted and merged again; strip membership no longer applies afterwards.
    pub fn refit(&mut self, sums: &[f64], counts: &[u32]) {
        let mut reps: Vec<f32> =
            self.entries.iter().enumerate().map(|(e, &v)| if e == self.zero || counts[e] == 0 { v } else { (sums[e] / counts[e] as f64) as f32 }).collect();
        reps.sort_by(f32::total_cmp);
        reps.dedup();
        self.zero = reps.iter().position(|&e| e == 0.0).expect("0.0 stays in the table");
        (self.wide, self.block_starts) = widened(&reps);
        self.entries = reps;
        self.upper_keys.clear();
        self.strip_entry.clear();
    }

    /// The entries and where 0.0 is, without the lookup structures.
    pub fn segment_table(&self) -> SegmentTable {
        SegmentTable { entries: self.entries.clone(), zero: self.zero }
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

/// The `r`-th smallest (from 0) magnitude of the values in `negative` (increasing
/// values below +0.0, -0.0 included) and `positive` (increasing values above +0.0):
/// a merge from zero outwards, without a copy.
fn nth_smallest_magnitude(negative: &[f64], positive: &[f64], r: usize) -> f64 {
    let (mut i, mut j) = (negative.len(), 0usize);
    let mut last = 0.0;
    for _ in 0..=r {
        let take_negative = match (i > 0, j < positive.len()) {
            (true, true) => -negative[i - 1] <= positive[j],
            (true, false) => true,
            (false, true) => false,
            (false, false) => break,
        };
        if take_negative {
            i -= 1;
            last = -negative[i];
        } else {
            last = positive[j];
            j += 1;
        }
    }
    last
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_frequency_and_zero_strip() {
        let pool: Vec<f64> = (0..1000).map(|i| (i as f64 - 500.0) / 100.0).collect();
        let t = Table::build(&mut pool.clone(), 4, None);
        assert!(t.entries.len() <= 16);
        assert_eq!(t.entries[t.zero], 0.0);
        assert!(t.entries.windows(2).all(|w| w[0] < w[1]));
        // Every member maps to an entry near it.
        for &v in &pool {
            let e = t.entries[t.entry_of_member(v) as usize] as f64;
            assert!((e - v).abs() < 1.0, "{v} -> {e}");
        }
    }

    #[test]
    fn few_distinct_values_get_exact_entries() {
        let pool = [0.5, 0.5, -0.25, 0.0, 2.0];
        let t = Table::build(&mut pool.clone(), 8, None);
        assert_eq!(t.entries, vec![-0.25, 0.0, 0.5, 2.0]);
        assert_eq!(t.nearest(0.4), 2);
        assert_eq!(t.nearest(-9.0), 0);
        assert_eq!(t.nearest(9.0), 3);
        assert_eq!(t.nearest(1.25), 2); // tie: the lower entry
        assert_eq!(t.nearest(1.26), 3);
        for i in -300..300 {
            let r = i as f64 / 100.0;
            let best = (0..t.entries.len()).min_by(|&a, &b| (t.entries[a] as f64 - r).abs().total_cmp(&(t.entries[b] as f64 - r).abs())).unwrap();
            assert_eq!((t.entries[t.nearest(r) as usize] as f64 - r).abs(), (t.entries[best] as f64 - r).abs(), "{r}");
        }
        assert_eq!(t.entries[t.entry_of_member(-0.25) as usize], -0.25);
    }

    #[test]
    fn zero_is_forced_in() {
        let pool = [1.0, 2.0, 3.0];
        let t = Table::build(&mut pool.clone(), 1, None);
        assert_eq!(t.entries.len(), 2);
        assert!(t.entries.contains(&0.0));
        let t = Table::build(&mut pool.clone(), 8, None);
        assert_eq!(t.entries, vec![0.0, 1.0, 2.0, 3.0]);
    }

    /// The straightforward build this crate used before [`Table::build`] learnt to
    /// work in place: (key, value) pairs sorted by key, and a list of distinct keys.
    /// The in-place build must give the same table, bit for bit. (Both end in
    /// [`Table::from_strips`], which the change did not touch.)
    fn reference_build(pool: &[f64], bits: u8, rqt: Option<f64>) -> Table {
        let max_abs = pool.iter().fold(0f64, |a, v| a.max(v.abs()));
        let rqt = rqt.unwrap_or_else(|| auto_rqt(max_abs));
        // Exact +0.0 values (dropped differences, DOFs at rest: often most of the pool)
        // are only counted: they sort into key 0 and add nothing to its sum (whose
        // strip is represented by 0.0 anyway), so the table is the same as sorting them.
        let mut pairs: Vec<(i64, f64)> = pool.iter().filter(|v| v.to_bits() != 0).map(|&v| (key(v, rqt), v)).collect();
        let zeros = pool.len() - pairs.len();
        pairs.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
        // Distinct keys: (key, count, sum).
        let mut distinct: Vec<(i64, usize, f64)> = Vec::new();
        for &(k, v) in &pairs {
            match distinct.last_mut() {
                Some(last) if last.0 == k => {
                    last.1 += 1;
                    last.2 += v;
                }
                _ => distinct.push((k, 1, v)),
            }
        }
        if zeros > 0 {
            match distinct.binary_search_by_key(&0, |x| x.0) {
                Ok(z) => distinct[z].1 += zeros,
                Err(z) => distinct.insert(z, (0, zeros, 0.0)),
            }
        }
        let nb = 1usize << bits;
        let d = distinct.len();
        // Strips of their own: key 0, and rare extreme keys (outliers).
        let mut forced = vec![false; d];
        let zero_pos = distinct.binary_search_by_key(&0, |x| x.0).ok();
        if let Some(z) = zero_pos {
            forced[z] = true;
        }
        let budget = if nb >= 32 { nb / OUTLIER_SHARE } else { 0 };
        if budget > 0 && !pool.is_empty() {
            // The 99th percentile of all magnitudes; the exact zeros are the smallest.
            let total = pool.len();
            let rank = ((total as f64 * 0.99).ceil() as usize).clamp(1, total) - 1;
            let q99 = if rank < zeros {
                0.0
            } else {
                let mut mags: Vec<f64> = pairs.iter().map(|p| p.1.abs()).collect();
                *mags.select_nth_unstable_by(rank - zeros, f64::total_cmp).1
            };
            let limit = OUTLIER_FACTOR * q99 * rqt;
            if limit > 0.0 {
                // The `budget` keys farthest from zero beyond the limit.
                let mut far: Vec<usize> = (0..d).filter(|&i| (distinct[i].0 as f64).abs() > limit).collect();
                far.sort_by(|&a, &b| distinct[b].0.unsigned_abs().cmp(&distinct[a].0.unsigned_abs()).then(a.cmp(&b)));
                for &i in far.iter().take(budget) {
                    forced[i] = true;
                }
            }
        }
        // Forced keys from each position on.
        let mut forced_suffix = vec![0usize; d + 1];
        for i in (0..d).rev() {
            forced_suffix[i] = forced_suffix[i + 1] + forced[i] as usize;
        }
        let mut rem_normal = distinct.iter().zip(&forced).filter(|(_, &f)| !f).map(|(x, _)| x.1).sum::<usize>() as f64;
        let mut strips: Vec<(usize, usize)> = Vec::new();
        let mut i = 0;
        let mut rem_b = nb;
        while i < d {
            if d - i <= rem_b {
                strips.extend((i..d).map(|k| (k, k + 1)));
                break;
            }
            if rem_b == 1 || rem_b <= forced_suffix[i] {
                strips.push((i, d));
                break;
            }
            let start = i;
            if forced[i] {
                i += 1;
            } else {
                let target = rem_normal / (rem_b - forced_suffix[i]) as f64;
                let mut cnt = 0usize;
                while i < d && !forced[i] {
                    let c = distinct[i].1;
                    let with = (cnt + c) as f64;
                    if cnt > 0 && with > target && with - target > target - cnt as f64 {
                        break;
                    }
                    cnt += c;
                    i += 1;
                    if cnt as f64 >= target {
                        break;
                    }
                }
                rem_normal -= cnt as f64;
            }
            strips.push((start, i));
            rem_b -= 1;
        }
        // Representatives.
        let reps: Vec<f32> = strips
            .iter()
            .map(|&(a, b)| {
                let holds_zero = zero_pos.is_some_and(|z| a <= z && z < b);
                if holds_zero {
                    0.0
                } else {
                    let (c, s) = distinct[a..b].iter().fold((0usize, 0f64), |(c, s), x| (c + x.1, s + x.2));
                    (s / c as f64) as f32
                }
            })
            .collect();
        let upper_keys: Vec<i64> = strips.iter().map(|&(_, b)| distinct[b - 1].0).collect();
        Table::from_strips(reps, upper_keys, nb, rqt)
    }

    fn pool_strategy() -> impl proptest::strategy::Strategy<Value = Vec<f64>> {
        use proptest::prelude::*;
        // Zeros of both signs, repeated values and ordinary differences, in pools of
        // 0 to 600 values, then up to 6 far outliers (an Euler angle wrapping, of
        // either sign, so that the two ends of the keys can tie).
        let value = prop_oneof![
            4 => Just(0.0),
            1 => Just(-0.0),
            3 => (-20i32..20).prop_map(|k| k as f64 * 0.125),
            6 => -2.0f64..2.0,
            1 => -1e-7f64..1e-7,
        ];
        let outlier = prop_oneof![Just(360.0), Just(-360.0), Just(-359.5), 100.0f64..400.0, -400.0f64..-100.0];
        (proptest::collection::vec(value, 0..600), proptest::collection::vec(outlier, 0..6)).prop_map(|(mut pool, far)| {
            pool.extend(far);
            pool
        })
    }

    /// Outliers of equal magnitude at both ends with room for only one of them: the
    /// lower key is taken (the random pools rarely reach this case).
    #[test]
    fn outlier_ties_take_the_lower_key() {
        let mut pool: Vec<f64> = (0..400).map(|i| ((i * 37) % 101) as f64 / 50.0 - 1.0).collect();
        pool.extend([380.0, 360.0, -360.0]);
        // 2^5 strips: 2 of them for outliers, so 380 and one of +-360.
        let expected = reference_build(&pool, 5, None);
        assert!(expected.entries.iter().any(|&e| e == -360.0) && !expected.entries.contains(&360.0), "{:?}", expected.entries);
        assert_eq!(Table::build(&mut pool.clone(), 5, None), expected);
    }

    /// The search [`Table::nearest`] replaced (over the unpadded entries), kept to
    /// check that the padded one returns the same entry, ties and edges included.
    fn reference_nearest(entries: &[f32], r: f64) -> u16 {
        let e: Vec<f64> = entries.iter().map(|&x| x as f64).collect();
        let mut base = 0usize;
        let mut len = e.len();
        while len > 1 {
            let half = len / 2;
            base += ((e[base + half] < r) as usize) * half;
            len -= half;
        }
        if e[base] >= r || base + 1 == e.len() {
            return base as u16;
        }
        if e[base + 1] - r < r - e[base] {
            (base + 1) as u16
        } else {
            base as u16
        }
    }

    proptest::proptest! {
        #[test]
        fn nearest_equals_the_unpadded_search(pool in pool_strategy(), bits in 1u8..=12, probes in proptest::collection::vec(-500.0f64..500.0, 0..64)) {
            let t = Table::build(&mut pool.clone(), bits, None);
            // The entries, the midpoints between neighbours (ties), points just off
            // them, the probes, and the edges.
            let mut rs: Vec<f64> = probes;
            for w in t.entries.windows(2) {
                let (a, b) = (w[0] as f64, w[1] as f64);
                let off = 1e-9 * (1.0 + a.abs());
                rs.extend([a, (a + b) / 2.0, a + off, a - off, b]);
            }
            rs.extend([f64::INFINITY, f64::NEG_INFINITY, f64::NAN, 0.0, -0.0, f64::MAX, f64::MIN]);
            for r in rs {
                proptest::prop_assert_eq!(t.nearest(r), reference_nearest(&t.entries, r), "r = {}, entries {:?}", r, &t.entries);
            }
            let mut refitted = t.clone();
            let sums: Vec<f64> = t.entries.iter().map(|&e| e as f64 * 0.75).collect();
            refitted.refit(&sums, &vec![1; t.len()]);
            for w in refitted.entries.windows(2) {
                let r = (w[0] as f64 + w[1] as f64) / 2.0;
                proptest::prop_assert_eq!(refitted.nearest(r), reference_nearest(&refitted.entries, r));
            }
        }

        #[test]
        fn in_place_build_equals_the_reference(pool in pool_strategy(), bits in 1u8..=12, rqt in proptest::option::of(proptest::prelude::prop_oneof![proptest::prelude::Just(1.0), proptest::prelude::Just(100.0), proptest::prelude::Just(1e6)])) {
            let expected = reference_build(&pool, bits, rqt);
            let mut scratch = pool.clone();
            proptest::prop_assert_eq!(Table::build(&mut scratch, bits, rqt), expected);
        }
    }
}
