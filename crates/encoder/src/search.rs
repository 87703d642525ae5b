//! The parameter search over `(K, F, n_d)` (paper Sec. V-C, extended).
//!
//! Two searches share the machinery below. [`SearchMode::Exact`] is the branch and
//! bound over every candidate described next, equal to exhaustive search; it costs an
//! index lane and a bound sweep per `(K, n_d)`, `O(n² m)` for a clip of `n` frames.
//! The default, [`SearchMode::Pruned`], runs the same exact search on a subset of the
//! segment lengths when there are too many ([`merit_sample`] for the figure of merit;
//! coarse to fine over `n_d` for the error bounds, each `(K, n_d)` solved exactly over
//! `F` by the same bounds), every one when they fit [`MERIT_VALUES`]: within 1 % of the
//! exhaustive optimum of eq. (10) on every corpus clip (docs/results.md), not equal to
//! it, because DEF over `n_d` is noisy and the optimum can sit at a single `n_d`.
//!
//! **Phase 1** (parallel over `n_d`): for every sparsing coefficient `K` of the space,
//! the float lane is computed once; for every segment length `n_d` the index lane is
//! computed once, which gives the *exact* file size of every `F` (prefix sums over
//! per-column counts, `super::assemble::sizes_for_all_f`). For the figure of merit
//! the lane also gives every candidate rigorous first-order bounds on DEF
//! ([`super::bounds`]); for the error bounds, bounds are computed lazily in phase 2.
//! No forward kinematics runs on a decoded motion.
//!
//! **Phase 2** (branch and bound): candidates are measured exactly
//! ([`sibap_motion::metrics::Reference::measure`]) only while their lower bound could still
//! beat (or tie) the best measured candidate; before a candidate is measured its
//! bounds are tightened with the second-order expansion
//! ([`super::bounds::Linearization::second_order`]).
//! - figure of merit (eq. 10, `T * DEF` under `T <= f * 4mn`): in increasing order of
//!   the phase-1 key `T * DEF_lb`, stopping at the first one whose key exceeds the best
//!   measured value (or the smallest refined upper bound `T * DEF_ub`);
//! - error bounds: in increasing order of size; a candidate whose lower bound is over
//!   the limit is infeasible, one whose upper bound is within it is feasible, and only
//!   the others are measured; once the smallest feasible size is known, every candidate
//!   of that size is measured to break the tie.
//!
//! Index lanes needed in phase 2 live in a byte-bounded cache (`LaneCache`). Both
//! orders are total (ties by size, `F`, `n_d`, `K`), so the result is the same as that
//! of [`SearchMode::Exhaustive`], which measures every candidate and takes the minimum
//! of the same key; work runs in parallel but is combined in a fixed order and every
//! decision depends only on values, so the choice does not depend on the thread count.

use super::assemble::sizes_for_all_f;
use super::bounds::Bounds;
use super::evaluate::Evaluator;
use super::lanes::{FloatLane, IndexLane, OpenLoopValues};
use super::prep::Prepared;
use super::sparsing::Sparsing;
use super::{EncodeError, Goal, LoopMode, Settings};
use std::time::Instant;

/// How to search.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum SearchMode {
    /// The default: coarse-to-fine over `n_d` (a geometric ladder, then the
    /// neighbourhoods of the best few), each `(K, n_d)` solved exactly over `F` with the
    /// bounds; within 1 % of the exhaustive optimum on every corpus clip, not equal to
    /// it (see the module documentation). Small spaces (at most [`FULL_ND_LIMIT`]
    /// segment lengths) are searched over every `n_d`, which makes it exact there.
    Pruned,
    /// Bounds and branch and bound over every candidate: equal to [`SearchMode::Exhaustive`],
    /// but every `(K, n_d)` costs an index lane (tens of seconds on a 10-s clip).
    Exact,
    /// Measure every candidate: the reference the other two are checked against.
    Exhaustive,
}

/// The candidates: every combination of these.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SearchSpace {
    pub ks: Vec<f64>,
    pub fdfs: Vec<u16>,
    pub nds: Vec<u16>,
}

/// One candidate after phase 1.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Row {
    pub k: usize,
    pub f: u16,
    pub nd: u16,
    pub size: u64,
    pub bounds: Bounds,
    /// Whether `bounds` were computed (else they are [`Bounds::NONE`]).
    pub bounded: bool,
    /// Whether the second-order refinement was applied to `bounds`.
    pub refined: bool,
    /// (DEF, max error) in goal units, once measured.
    pub exact: Option<(f64, f64)>,
}

/// The winner and what finding it cost.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SearchOutcome {
    pub k: f64,
    pub fdf: u16,
    pub segment_frames: u16,
    pub size: u64,
    /// DEF and max error in goal units (cm when known).
    pub def: f64,
    pub max_error: f64,
    pub candidates: usize,
    /// Candidates measured with forward kinematics.
    pub measured: usize,
    /// Candidates whose bounds were tightened with the second-order expansion (each
    /// costs about what a measurement does: a pass over every frame and joint).
    pub refined: usize,
    /// `(K, n_d)` index lanes computed (every one for the exact searches).
    pub lanes: usize,
    pub seconds: f64,
}

/// Map `f` over `items` in parallel when the `parallel` feature is on; results in order.
pub(crate) fn par_map<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync + Send) -> Vec<R> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        items.par_iter().map(f).collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        items.iter().map(f).collect()
    }
}

/// Threads the search's parallel maps run on (1 without the `parallel` feature).
pub(crate) fn threads() -> usize {
    #[cfg(feature = "parallel")]
    {
        rayon::current_num_threads()
    }
    #[cfg(not(feature = "parallel"))]
    {
        1
    }
}

/// Everything that depends on `K` only.
pub(crate) struct KContext {
    pub sparsing: Sparsing,
    pub open: Option<OpenLoopValues>,
    pub float: FloatLane,
}

impl KContext {
    pub fn new(prep: &Prepared, settings: &Settings, k: f64) -> KContext {
        KContext::build(prep, settings, k, FloatLane::new)
    }

    /// A search's context: its float lane lean ([`FloatLane::new_lean`]).
    pub fn for_search(prep: &Prepared, settings: &Settings, k: f64) -> KContext {
        KContext::build(prep, settings, k, FloatLane::new_lean)
    }

    fn build(prep: &Prepared, settings: &Settings, k: f64, float_lane: fn(&Prepared, &Sparsing, LoopMode, Option<&OpenLoopValues>) -> FloatLane) -> KContext {
        let sparsing = Sparsing::new(prep, settings.variant, k);
        let open = (settings.loop_mode == LoopMode::Open).then(|| OpenLoopValues::new(prep, &sparsing));
        let float = float_lane(prep, &sparsing, settings.loop_mode, open.as_ref());
        KContext { sparsing, open, float }
    }

    pub fn index_lane(&self, prep: &Prepared, settings: &Settings, nd: u16) -> IndexLane {
        IndexLane::new(prep, &self.sparsing, settings, nd as usize, self.open.as_ref())
    }
}

/// The lanes a `LaneCache` holds, by `(K index, n_d)`, most recently used last, and
/// their bytes.
type CachedLanes = (Vec<((usize, u16), std::sync::Arc<IndexLane>)>, usize);

/// Index lanes computed in phase 2, kept (least recently used first out) within a
/// byte budget so that refining and then measuring candidates of one `(K, n_d)`
/// computes its lane once.
pub(crate) struct LaneCache {
    inner: std::sync::Mutex<CachedLanes>,
    budget: usize,
}

impl LaneCache {
    pub fn new(budget: usize) -> LaneCache {
        LaneCache { inner: std::sync::Mutex::new((Vec::new(), 0)), budget }
    }

    fn lane_bytes(l: &IndexLane) -> usize {
        l.codes.iter().map(|c| 2 * c.len()).sum::<usize>()
            + l.recon.iter().map(|r| 4 * r.len()).sum::<usize>()
            + l.tables.iter().map(|t| 4 * t.len() + std::mem::size_of::<super::indexing::SegmentTable>()).sum::<usize>()
    }

    pub fn get(&self, s: &Searcher, kcs: &[KContext], k: usize, nd: u16) -> std::sync::Arc<IndexLane> {
        {
            let mut g = self.inner.lock().expect("lane cache lock");
            if let Some(pos) = g.0.iter().position(|e| e.0 == (k, nd)) {
                let e = g.0.remove(pos);
                let lane = e.1.clone();
                g.0.push(e);
                return lane;
            }
        }
        let lane = std::sync::Arc::new(s.index_lane(&kcs[k], nd));
        let bytes = Self::lane_bytes(&lane);
        let mut g = self.inner.lock().expect("lane cache lock");
        if !g.0.iter().any(|e| e.0 == (k, nd)) {
            g.0.push(((k, nd), lane.clone()));
            g.1 += bytes;
            while g.1 > self.budget && g.0.len() > 1 {
                let old = g.0.remove(0);
                g.1 -= Self::lane_bytes(&old.1);
            }
        }
        lane
    }
}

/// Bytes of index lanes phase 2 keeps.
pub(crate) const LANE_CACHE_BYTES: usize = 32 << 20;

pub(crate) struct Searcher<'a> {
    pub prep: &'a Prepared,
    pub settings: &'a Settings,
    pub eval: &'a Evaluator<'a>,
    pub constant: u64,
    pub width: usize,
    /// Goal units per file unit (cm per unit when known, else 1).
    pub scale: f64,
    /// Held while a thread builds a lane of long segments ([`Searcher::index_lane`]).
    pub long_lane_gate: std::sync::Mutex<()>,
}

impl Searcher<'_> {
    /// `kc`'s index lane for segments of `nd` frames, built on the calling thread.
    ///
    /// Building a lane peaks at about 12 bytes per value of its longest segment (the
    /// pool of differences and its sorted runs) on top of the lane's own 6, so two
    /// threads each building a lane whose segment is most of the clip would double the
    /// search's peak. Lanes with a segment of a quarter of the clip or more are built
    /// one at a time; they are few (the top of the `n_d` ladder), so the others still
    /// run in parallel. The lane is the same either way.
    pub fn index_lane(&self, kc: &KContext, nd: u16) -> IndexLane {
        let long = 4 * nd as usize >= self.prep.n.saturating_sub(1);
        // A poisoned gate only means another lane build panicked; the gate guards no data.
        let _gate = long.then(|| self.long_lane_gate.lock().unwrap_or_else(|e| e.into_inner()));
        kc.index_lane(self.prep, self.settings, nd)
    }
}

/// `(DEF, max)` of a candidate in goal units.
fn measure(s: &Searcher, kc: &KContext, il: &IndexLane, f: u16) -> (f64, f64) {
    let values = s.eval.decoded_values(s.prep, &kc.float, il, f as usize);
    let r = s.eval.measure(&values);
    (r.def * s.scale, r.max_error * s.scale)
}

fn scaled(b: Bounds, s: f64) -> Bounds {
    Bounds { def_lb: b.def_lb * s, def_ub: b.def_ub * s, max_lb: b.max_lb * s, max_ub: b.max_ub * s }
}

/// Phase 1 for one `K`.
/// What phase 1 computes per candidate besides its size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase1 {
    /// Bounds (figure of merit: every candidate's bound is needed to order them).
    Bounds { want_max: bool },
    /// Nothing: bounds are computed lazily, per `(K, n_d)`, when the walk needs them.
    SizesOnly,
    /// The exact measures (exhaustive search).
    Measure,
}

fn phase1(s: &Searcher, kc: &KContext, ki: usize, space: &SearchSpace, mode: Phase1) -> Vec<Row> {
    let per_nd = par_map(&space.nds, |&nd| {
        let il = s.index_lane(kc, nd);
        let sizes =
            sizes_for_all_f(s.prep, &kc.float, &il, s.constant, s.width, s.settings.anchor_every, super::portable::max_chunk_payload(s.settings.portability));
        let bounds = match mode {
            Phase1::Bounds { want_max } => Some(s.eval.bounds_for_all_f(s.prep, &kc.float, &il, want_max)),
            Phase1::SizesOnly | Phase1::Measure => None,
        };
        space
            .fdfs
            .iter()
            .map(|&f| {
                let exact = (mode == Phase1::Measure).then(|| measure(s, kc, &il, f));
                let (b, bounded) = match (exact, &bounds) {
                    (Some((d, mx)), _) => (Bounds { def_lb: d, def_ub: d, max_lb: mx, max_ub: mx }, true),
                    (None, Some(b)) => (scaled(b[f as usize], s.scale), true),
                    (None, None) => (Bounds::NONE, false),
                };
                Row { k: ki, f, nd, size: sizes[f as usize].0, bounds: b, bounded, refined: exact.is_some(), exact }
            })
            .collect::<Vec<_>>()
    });
    per_nd.into_iter().flatten().collect()
}

/// The listed rows that `wanted` keeps, grouped by `(K, n_d)` in first-seen order, so
/// each index lane is fetched once per group.
fn by_lane(rows: &[Row], which: &[usize], wanted: impl Fn(&Row) -> bool) -> Vec<(usize, u16, Vec<usize>)> {
    let mut groups: Vec<(usize, u16, Vec<usize>)> = Vec::new();
    for &r in which {
        if !wanted(&rows[r]) {
            continue;
        }
        let (k, nd) = (rows[r].k, rows[r].nd);
        match groups.iter_mut().find(|g| g.0 == k && g.1 == nd) {
            Some(g) => g.2.push(r),
            None => groups.push((k, nd, vec![r])),
        }
    }
    groups
}

/// Measure the listed rows (grouped by `(K, n_d)` so each index lane is computed once).
fn measure_rows(s: &Searcher, kcs: &[KContext], cache: &LaneCache, rows: &mut [Row], which: &[usize]) -> usize {
    let groups = by_lane(rows, which, |row| row.exact.is_none());
    let results = par_map(&groups, |(k, nd, members)| {
        let kc = &kcs[*k];
        let il = cache.get(s, kcs, *k, *nd);
        members.iter().map(|&r| (r, measure(s, kc, &il, rows[r].f))).collect::<Vec<_>>()
    });
    let mut count = 0;
    for (r, v) in results.into_iter().flatten() {
        rows[r].exact = Some(v);
        count += 1;
    }
    count
}

/// Tighten the bounds of the listed rows with the second-order expansion.
/// Returns how many rows it refined.
fn refine_rows(s: &Searcher, kcs: &[KContext], cache: &LaneCache, rows: &mut [Row], which: &[usize], want_max: bool) -> usize {
    let groups = by_lane(rows, which, |row| !row.refined && row.exact.is_none());
    let count = groups.iter().map(|g| g.2.len()).sum();
    let results = par_map(&groups, |(k, nd, members)| {
        let kc = &kcs[*k];
        let il = cache.get(s, kcs, *k, *nd);
        members.iter().map(|&r| (r, s.eval.refine(s.prep, &kc.float, &il, rows[r].f as usize, want_max))).collect::<Vec<_>>()
    });
    for (r, b) in results.into_iter().flatten() {
        let row = &mut rows[r];
        row.refined = true;
        if let Some(b) = b {
            let b = scaled(b, s.scale);
            let old = row.bounds;
            row.bounds = Bounds {
                def_lb: old.def_lb.max(b.def_lb),
                def_ub: old.def_ub.min(b.def_ub),
                max_lb: old.max_lb.max(b.max_lb),
                max_ub: old.max_ub.min(b.max_ub),
            };
        }
    }
    count
}

/// The ordering key of a candidate for ties: size, F, n_d, K index.
fn tie(r: &Row) -> (u64, u16, u16, usize) {
    (r.size, r.f, r.nd, r.k)
}

fn metric_of(goal: &Goal, v: (f64, f64)) -> f64 {
    match goal {
        Goal::MaxErrorCm(_) => v.1,
        _ => v.0,
    }
}

fn lb_of(goal: &Goal, b: &Bounds) -> f64 {
    match goal {
        Goal::MaxErrorCm(_) => b.max_lb,
        _ => b.def_lb,
    }
}

fn ub_of(goal: &Goal, b: &Bounds) -> f64 {
    match goal {
        Goal::MaxErrorCm(_) => b.max_ub,
        _ => b.def_ub,
    }
}

const BATCH: usize = 8;
/// Groups bounded together when the size-ordered walk meets an unbounded row.
const LOOKAHEAD_GROUPS: usize = 4;

/// Run the search.
pub(crate) fn run(s: &Searcher, space: &SearchSpace, goal: &Goal, mode: SearchMode) -> Result<SearchOutcome, EncodeError> {
    let start = Instant::now();
    let full_candidates = space.ks.len() * space.fdfs.len() * space.nds.len();
    let mut full_nds = space.nds.clone();
    full_nds.sort_unstable();
    full_nds.dedup();
    let sampled;
    let is_sampled = mode == SearchMode::Pruned && space.nds.len() > FULL_ND_LIMIT && matches!(goal, Goal::MinMerit { .. });
    let space = if mode == SearchMode::Pruned && space.nds.len() > FULL_ND_LIMIT {
        if !matches!(goal, Goal::MinMerit { .. }) {
            // Error bounds: every n_d (exact) while that fits the same budget, else
            // coarse to fine.
            let values = space.ks.len() * space.nds.len() * s.prep.n * s.prep.m().max(1);
            if values > MERIT_VALUES {
                return coarse_to_fine(s, space, goal, start);
            }
            return run(s, space, goal, SearchMode::Exact).map(|o| SearchOutcome { seconds: start.elapsed().as_secs_f64(), ..o });
        }
        sampled = SearchSpace { nds: merit_sample(&space.nds, s.prep.n, s.prep.m(), space.ks.len()), ..space.clone() };
        &sampled
    } else {
        space
    };
    let mode = if mode == SearchMode::Pruned { SearchMode::Exact } else { mode };
    // Built here, after the branches above, which build their own.
    let kcs: Vec<KContext> = par_map(&space.ks, |&k| KContext::for_search(s.prep, s.settings, k));
    let p1 = match (mode, goal) {
        (SearchMode::Exhaustive, _) => Phase1::Measure,
        (_, Goal::MinMerit { .. }) => Phase1::Bounds { want_max: false },
        (_, _) => Phase1::SizesOnly,
    };
    let mut rows: Vec<Row> = Vec::new();
    for (ki, kc) in kcs.iter().enumerate() {
        rows.extend(phase1(s, kc, ki, space, p1));
    }
    let candidates = rows.len();
    let mut measured = if mode == SearchMode::Exhaustive { candidates } else { 0 };
    let raw = s.prep.raw_bytes() as f64;
    let want_max = matches!(goal, Goal::MaxErrorCm(_));
    let cache = LaneCache::new(LANE_CACHE_BYTES);
    let mut refined = 0usize;
    let choose = |rows: &mut Vec<Row>, space: &SearchSpace, measured: &mut usize, refined: &mut usize| -> Result<usize, EncodeError> {
        if mode == SearchMode::Exhaustive {
            return exhaustive_choice(rows, goal, raw);
        }
        pruned_choice(s, &kcs, &cache, rows, goal, raw, measured, refined, &mut |rows: &mut [Row], wanted: &[usize]| {
            bound_rows(s, &kcs, &cache, space, rows, wanted, want_max)
        })
    };
    let mut chosen = choose(&mut rows, space, &mut measured, &mut refined)?;
    let mut lanes = space.ks.len() * space.nds.len();
    if is_sampled {
        // The sample's best segment length is often one frame from a better one (DEF
        // jumps between neighbouring n_d when a segment boundary moves past a motion
        // event): its neighbours are searched too, and again around a neighbour that
        // wins, a few rounds at most.
        let mut searched: Vec<u16> = space.nds.clone();
        for _ in 0..NEIGHBOUR_ROUNDS {
            let at = full_nds.partition_point(|&x| x < rows[chosen].nd);
            let lo = at.saturating_sub(REFINE_PER_SIDE);
            let hi = (at + REFINE_PER_SIDE + 1).min(full_nds.len());
            let extra: Vec<u16> = full_nds[lo..hi].iter().copied().filter(|nd| !searched.contains(nd)).collect();
            if extra.is_empty() {
                break;
            }
            let extra_space = SearchSpace { nds: extra.clone(), ..space.clone() };
            for (ki, kc) in kcs.iter().enumerate() {
                rows.extend(phase1(s, kc, ki, &extra_space, p1));
            }
            lanes += space.ks.len() * extra.len();
            searched.extend(extra);
            searched.sort_unstable();
            let merged = SearchSpace { nds: searched.clone(), ..space.clone() };
            chosen = choose(&mut rows, &merged, &mut measured, &mut refined)?;
        }
    }
    let r = rows[chosen];
    let (def, max_error) = r.exact.expect("the chosen candidate was measured");
    Ok(SearchOutcome {
        k: space.ks[r.k],
        fdf: r.f,
        segment_frames: r.nd,
        size: r.size,
        def,
        max_error,
        candidates: full_candidates,
        measured,
        refined,
        lanes,
        seconds: start.elapsed().as_secs_f64(),
    })
}

fn no_fit(rows: &[Row], max_ratio: f64, raw: f64) -> EncodeError {
    let smallest = rows.iter().map(|r| r.size).min().unwrap_or(0);
    EncodeError::Infeasible(format!(
        "no parameters give a file within --max-ratio {max_ratio} of the raw {raw} bytes (the smallest is {smallest} bytes, ratio {:.3}); raise --max-ratio",
        smallest as f64 / raw
    ))
}

fn no_bound(rows: &[Row], goal: &Goal, x: f64) -> EncodeError {
    let best = rows.iter().map(|r| r.exact.map_or(lb_of(goal, &r.bounds), |v| metric_of(goal, v))).fold(f64::INFINITY, f64::min);
    let what = if matches!(goal, Goal::MaxErrorCm(_)) { "max error" } else { "DEF" };
    EncodeError::Infeasible(format!("no parameters meet the {what} bound {x} (the best candidate reaches {best:.6}); loosen the bound or lower --k"))
}

/// The minimum of the goal's key over every (measured) candidate.
fn exhaustive_choice(rows: &[Row], goal: &Goal, raw: f64) -> Result<usize, EncodeError> {
    let ex = |r: &Row| r.exact.expect("exhaustive search measures every candidate");
    match goal {
        Goal::MinMerit { max_ratio } => {
            let value = |r: &Row| r.size as f64 * ex(r).0;
            (0..rows.len())
                .filter(|&r| rows[r].size as f64 <= max_ratio * raw)
                .min_by(|&a, &b| value(&rows[a]).total_cmp(&value(&rows[b])).then(tie(&rows[a]).cmp(&tie(&rows[b]))))
                .ok_or_else(|| no_fit(rows, *max_ratio, raw))
        }
        Goal::MaxDefCm(x) | Goal::MaxErrorCm(x) => (0..rows.len())
            .filter(|&r| metric_of(goal, ex(&rows[r])) <= *x)
            .min_by(|&a, &b| {
                let (ra, rb) = (&rows[a], &rows[b]);
                ra.size.cmp(&rb.size).then(metric_of(goal, ex(ra)).total_cmp(&metric_of(goal, ex(rb)))).then(tie(ra).cmp(&tie(rb)))
            })
            .ok_or_else(|| no_bound(rows, goal, *x)),
    }
}

/// Branch and bound (see the module documentation).
/// Compute the bounds of every `F` of the `(K, n_d)` groups of the listed rows
/// (phase 1 puts the rows of one group next to each other, `F` ascending).
fn bound_rows(s: &Searcher, kcs: &[KContext], cache: &LaneCache, space: &SearchSpace, rows: &mut [Row], wanted: &[usize], want_max: bool) {
    let nf = space.fdfs.len();
    let mut starts: Vec<usize> = wanted.iter().filter(|&&r| !rows[r].bounded).map(|&r| r - r % nf).collect();
    starts.sort_unstable();
    starts.dedup();
    let results = par_map(&starts, |&start| {
        let (k, nd) = (rows[start].k, rows[start].nd);
        let kc = &kcs[k];
        let il = cache.get(s, kcs, k, nd);
        s.eval.bounds_for_all_f(s.prep, &kc.float, &il, want_max)
    });
    for (start, b) in starts.into_iter().zip(results) {
        for r in &mut rows[start..start + nf] {
            r.bounds = scaled(b[r.f as usize], s.scale);
            r.bounded = true;
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn pruned_choice(
    s: &Searcher,
    kcs: &[KContext],
    cache: &LaneCache,
    rows: &mut [Row],
    goal: &Goal,
    raw: f64,
    measured: &mut usize,
    refined: &mut usize,
    bound: &mut dyn FnMut(&mut [Row], &[usize]),
) -> Result<usize, EncodeError> {
    let chosen: usize = match goal {
        Goal::MinMerit { max_ratio } => {
            let budget = max_ratio * raw;
            let mut order: Vec<usize> = (0..rows.len()).filter(|&r| rows[r].size as f64 <= budget).collect();
            if order.is_empty() {
                return Err(no_fit(rows, *max_ratio, raw));
            }
            let key_lb = |r: &Row| r.size as f64 * r.bounds.def_lb;
            order.sort_by(|&a, &b| key_lb(&rows[a]).total_cmp(&key_lb(&rows[b])).then(tie(&rows[a]).cmp(&tie(&rows[b]))));
            let value = |r: &Row| r.size as f64 * r.exact.expect("measured").0;
            let better = |a: &Row, b: &Row| value(a).total_cmp(&value(b)).then(tie(a).cmp(&tie(b))).is_lt();
            // Candidates are pruned when their lower bound exceeds the best measured value
            // or the smallest upper bound seen (both at least the optimum).
            // The order and the stopping rule use the phase-1 keys (sorted); refined
            // bounds only prune individual candidates.
            let key1: Vec<f64> = rows.iter().map(key_lb).collect();
            let mut best: Option<usize> = None;
            let mut ub_bound = f64::INFINITY;
            let mut pos = 0;
            while pos < order.len() {
                let limit = best.map_or(ub_bound, |b| value(&rows[b]).min(ub_bound));
                if key1[order[pos]] > limit {
                    break;
                }
                let mut batch = Vec::new();
                while pos < order.len() && batch.len() < BATCH && key1[order[pos]] <= limit {
                    batch.push(order[pos]);
                    pos += 1;
                }
                // Only the batch is refined. A refinement costs about what a measurement
                // does (a pass over every frame and joint), and the first measurement
                // makes the limit tight enough to stop the walk: refining the other
                // candidates of each batch row's (K, n_d) as well (as this once did)
                // spent 1136 refinements on 131_01.bvh for 2 measurements, 65 % of the
                // search. The choice does not depend on which rows are refined: a
                // refined bound prunes a candidate only when it exceeds the optimum.
                *refined += refine_rows(s, kcs, cache, rows, &batch, false);
                for &r in &batch {
                    ub_bound = ub_bound.min(rows[r].size as f64 * rows[r].bounds.def_ub);
                }
                let limit = best.map_or(ub_bound, |b| value(&rows[b]).min(ub_bound));
                let survivors: Vec<usize> = batch.into_iter().filter(|&r| key_lb(&rows[r]) <= limit).collect();
                *measured += measure_rows(s, kcs, cache, rows, &survivors);
                for &r in &survivors {
                    if best.is_none_or(|b| better(&rows[r], &rows[b])) {
                        best = Some(r);
                    }
                }
            }
            best.expect("at least one candidate was measured")
        }
        Goal::MaxDefCm(x) | Goal::MaxErrorCm(x) => {
            let x = *x;
            let want_max = matches!(goal, Goal::MaxErrorCm(_));
            let mut order: Vec<usize> = (0..rows.len()).collect();
            order.sort_by_key(|&r| tie(&rows[r]));
            let feasible = |r: &Row| match r.exact {
                Some(v) => Some(metric_of(goal, v) <= x),
                None if ub_of(goal, &r.bounds) <= x => Some(true),
                None => None,
            };
            // Find the smallest feasible size.
            let mut found: Option<u64> = None;
            let mut pos = 0;
            'outer: while pos < order.len() {
                let mut pending = Vec::new();
                while pos < order.len() {
                    let r = order[pos];
                    if !rows[r].bounded {
                        // Bound this row's group and the next few unbounded groups in order.
                        let mut wanted = vec![r];
                        let mut seen = vec![(rows[r].k, rows[r].nd)];
                        for &q in &order[pos + 1..] {
                            if seen.len() >= LOOKAHEAD_GROUPS {
                                break;
                            }
                            if !rows[q].bounded && !seen.contains(&(rows[q].k, rows[q].nd)) {
                                seen.push((rows[q].k, rows[q].nd));
                                wanted.push(q);
                            }
                        }
                        bound(rows, &wanted);
                    }
                    if lb_of(goal, &rows[r].bounds) > x {
                        pos += 1;
                        continue;
                    }
                    match feasible(&rows[r]) {
                        Some(true) => break,
                        Some(false) => pos += 1,
                        None => {
                            pending.push(r);
                            pos += 1;
                            if pending.len() == BATCH {
                                break;
                            }
                        }
                    }
                }
                if !pending.is_empty() {
                    *refined += refine_rows(s, kcs, cache, rows, &pending, want_max);
                    let undecided: Vec<usize> =
                        pending.iter().copied().filter(|&r| lb_of(goal, &rows[r].bounds) <= x && feasible(&rows[r]).is_none()).collect();
                    *measured += measure_rows(s, kcs, cache, rows, &undecided);
                    if let Some(&r) = pending.iter().find(|&&r| lb_of(goal, &rows[r].bounds) <= x && feasible(&rows[r]) == Some(true)) {
                        found = Some(rows[r].size);
                        break 'outer;
                    }
                    continue;
                }
                if pos < order.len() {
                    found = Some(rows[order[pos]].size);
                }
                break;
            }
            let Some(size) = found else {
                return Err(no_bound(rows, goal, x));
            };
            let same: Vec<usize> = order.iter().copied().filter(|&r| rows[r].size == size).collect();
            bound(rows, &same);
            *refined += refine_rows(s, kcs, cache, rows, &same, want_max);
            let same: Vec<usize> = same.into_iter().filter(|&r| lb_of(goal, &rows[r].bounds) <= x).collect();
            *measured += measure_rows(s, kcs, cache, rows, &same);
            same.into_iter()
                .filter(|&r| feasible(&rows[r]) == Some(true))
                .min_by(|&a, &b| {
                    let (ma, mb) = (metric_of(goal, rows[a].exact.expect("measured")), metric_of(goal, rows[b].exact.expect("measured")));
                    ma.total_cmp(&mb).then(tie(&rows[a]).cmp(&tie(&rows[b])))
                })
                .expect("a feasible candidate of this size exists")
        }
    };
    Ok(chosen)
}

// ---------------------------------------------------------------------------------
// The default search: coarse to fine over n_d.

/// Spaces with at most this many segment lengths are searched over every one of them
/// (then [`SearchMode::Pruned`] is exact).
pub const FULL_ND_LIMIT: usize = 48;
/// Ratio of consecutive segment lengths in the coarse ladder.
pub const COARSE_RATIO: f64 = 1.25;
/// `(K, n_d)` of the coarse stage whose neighbourhoods are refined.
pub const REFINE_SEEDS: usize = 3;
/// Error bounds with several `K`: how many `K` the ladder of ratio [`K_RATIO`] keeps.
pub const K_SEEDS: usize = 2;
/// Ratio of the ladder that picks the `K` values.
pub const K_RATIO: f64 = 2.0;
/// Error bounds with several `K`: bisection rounds on `log K` between the best
/// feasible ladder value and the next one up (3 rounds: to within `2^(1/8)`).
pub const K_REFINE_ROUNDS: usize = 3;
/// New segment lengths per side of a seed in each refinement round.
const REFINE_PER_SIDE: usize = 2;
/// Figure of merit, sampled: rounds of searching the neighbours of the best `n_d`.
const NEIGHBOUR_ROUNDS: usize = 4;
/// Figure of merit: coded values (`n * m` per lane, summed over the lanes) the search
/// may spend; the segment lengths searched are every one when that allows, else
/// [`merit_sample`].
pub const MERIT_VALUES: usize = 8_000_000;

/// The segment lengths the figure-of-merit search tries when there are too many for
/// [`MERIT_VALUES`]: the coarse ladder, the longest lengths (one segment, or a second
/// segment of a few frames: where the optimum of most long clips lies), and an even
/// sample of the rest. DEF over `n_d` is noisy (a segment boundary that happens to
/// suit the motion's events gives a lower DEF than both neighbours), so the sample is
/// searched exactly and then only the neighbours of its best length are added
/// (`NEIGHBOUR_ROUNDS`); no other local refinement is done.
pub fn merit_sample(nds: &[u16], frames: usize, coded: usize, ks: usize) -> Vec<u16> {
    let mut nds = nds.to_vec();
    nds.sort_unstable();
    nds.dedup();
    let len = nds.len();
    let cap = (MERIT_VALUES / (frames.max(1) * coded.max(1) * ks.max(1))).max(FULL_ND_LIMIT);
    if len <= cap {
        return nds;
    }
    let window = (cap / 4).max(16).min(len);
    let mut pos = coarse_positions(&nds, frames.saturating_sub(1).max(1), COARSE_RATIO);
    pos.extend(len - window..len);
    let rest = cap.saturating_sub(pos.len()).max(2);
    pos.extend((0..rest).map(|i| i * (len - 1) / (rest - 1)));
    pos.sort_unstable();
    pos.dedup();
    pos.into_iter().map(|p| nds[p]).collect()
}

/// The best of one `(K, n_d)` over `F`.
struct GroupBest {
    /// Figure of merit: the exact `T * DEF` of the best `F` within the budget;
    /// error bounds: the smallest feasible size. Infinite: no candidate qualifies.
    value: f64,
    /// The best row (measured for the figure of merit; feasible for an error bound),
    /// then, for an error bound, the other rows of the same size that may be feasible.
    rows: Vec<Row>,
    /// The smallest size of the group and the smallest lower bound of the goal's
    /// metric (for the messages when nothing qualifies).
    min_size: u64,
    min_lb: f64,
    measured: usize,
    refined: usize,
}

/// Every `F` of one `(K, n_d)`, solved exactly with the bounds: the same per-group
/// branch and bound as [`SearchMode::Exact`] (figure of merit: increasing `T * DEF_lb`,
/// second-order refinement before measuring, stop when the key passes the best value;
/// error bounds: increasing size, the first candidate proven or measured feasible).
fn best_of_group(s: &Searcher, kc: &KContext, ki: usize, nd: u16, fdfs: &[u16], goal: &Goal, raw: f64) -> GroupBest {
    let il = s.index_lane(kc, nd);
    let sizes =
        sizes_for_all_f(s.prep, &kc.float, &il, s.constant, s.width, s.settings.anchor_every, super::portable::max_chunk_payload(s.settings.portability));
    let want_max = matches!(goal, Goal::MaxErrorCm(_));
    let first = s.eval.bounds_for_all_f(s.prep, &kc.float, &il, want_max);
    let mut rows: Vec<Row> = fdfs
        .iter()
        .map(|&f| Row { k: ki, f, nd, size: sizes[f as usize].0, bounds: scaled(first[f as usize], s.scale), bounded: true, refined: false, exact: None })
        .collect();
    let min_size = rows.iter().map(|r| r.size).min().unwrap_or(u64::MAX);
    let min_lb = rows.iter().map(|r| lb_of(goal, &r.bounds)).fold(f64::INFINITY, f64::min);
    let mut measured = 0;
    let mut refined = 0;
    let mut refine = |row: &mut Row| {
        if row.refined || row.exact.is_some() {
            return;
        }
        row.refined = true;
        refined += 1;
        if let Some(b) = s.eval.refine(s.prep, &kc.float, &il, row.f as usize, want_max) {
            let b = scaled(b, s.scale);
            let old = row.bounds;
            row.bounds = Bounds {
                def_lb: old.def_lb.max(b.def_lb),
                def_ub: old.def_ub.min(b.def_ub),
                max_lb: old.max_lb.max(b.max_lb),
                max_ub: old.max_ub.min(b.max_ub),
            };
        }
    };
    match goal {
        Goal::MinMerit { max_ratio } => {
            let budget = max_ratio * raw;
            let key_lb = |r: &Row| r.size as f64 * r.bounds.def_lb;
            let mut order: Vec<usize> = (0..rows.len()).filter(|&r| rows[r].size as f64 <= budget).collect();
            order.sort_by(|&a, &b| key_lb(&rows[a]).total_cmp(&key_lb(&rows[b])).then(tie(&rows[a]).cmp(&tie(&rows[b]))));
            let value = |r: &Row| r.size as f64 * r.exact.expect("measured").0;
            let mut best: Option<usize> = None;
            let mut ub_bound = f64::INFINITY;
            for &r in &order {
                let limit = best.map_or(ub_bound, |b| value(&rows[b]).min(ub_bound));
                if key_lb(&rows[r]) > limit {
                    break;
                }
                refine(&mut rows[r]);
                ub_bound = ub_bound.min(rows[r].size as f64 * rows[r].bounds.def_ub);
                let limit = best.map_or(ub_bound, |b| value(&rows[b]).min(ub_bound));
                if key_lb(&rows[r]) > limit {
                    continue;
                }
                rows[r].exact = Some(measure(s, kc, &il, rows[r].f));
                measured += 1;
                let better = best.is_none_or(|b| value(&rows[r]).total_cmp(&value(&rows[b])).then(tie(&rows[r]).cmp(&tie(&rows[b]))).is_lt());
                if better {
                    best = Some(r);
                }
            }
            match best {
                Some(b) => GroupBest { value: value(&rows[b]), rows: vec![rows[b]], min_size, min_lb, measured, refined },
                None => GroupBest { value: f64::INFINITY, rows: Vec::new(), min_size, min_lb, measured, refined },
            }
        }
        Goal::MaxDefCm(x) | Goal::MaxErrorCm(x) => {
            let x = *x;
            let mut order: Vec<usize> = (0..rows.len()).collect();
            order.sort_by_key(|&r| tie(&rows[r]));
            let mut winner: Option<usize> = None;
            for &r in &order {
                if lb_of(goal, &rows[r].bounds) > x {
                    continue;
                }
                if ub_of(goal, &rows[r].bounds) > x {
                    refine(&mut rows[r]);
                    if lb_of(goal, &rows[r].bounds) > x {
                        continue;
                    }
                    if ub_of(goal, &rows[r].bounds) > x {
                        let v = measure(s, kc, &il, rows[r].f);
                        rows[r].exact = Some(v);
                        measured += 1;
                        if metric_of(goal, v) > x {
                            continue;
                        }
                    }
                }
                winner = Some(r);
                break;
            }
            let Some(w) = winner else {
                return GroupBest { value: f64::INFINITY, rows: Vec::new(), min_size, min_lb, measured, refined };
            };
            // The winner, then the other rows of its size that may be feasible (the
            // final choice measures them to break the tie by the metric).
            let size = rows[w].size;
            let mut out = vec![rows[w]];
            out.extend(order.iter().filter(|&&r| r != w && rows[r].size == size && lb_of(goal, &rows[r].bounds) <= x).map(|&r| rows[r]));
            GroupBest { value: size as f64, rows: out, min_size, min_lb, measured, refined }
        }
    }
}

/// The groups evaluated so far, by (K index, position in the segment lengths): only
/// the evaluated ones are held (a slot for every `K` and `n_d` would grow with the
/// frame count). In key order, which is the order the search combines them in.
type Groups = std::collections::BTreeMap<(usize, usize), GroupBest>;

/// Positions (into the sorted segment lengths `nds`) of the coarse stage: a geometric
/// ladder of ratio [`COARSE_RATIO`] from the shortest to the longest, and the lengths
/// that cut the clip into 1 to 4 equal segments.
fn coarse_positions(nds: &[u16], rows_total: usize, ratio: f64) -> Vec<usize> {
    let pos_of = |v: f64| -> usize { nds.partition_point(|&x| (x as f64) < v).min(nds.len() - 1) };
    let (lo, hi) = (nds[0] as f64, *nds.last().expect("nds") as f64);
    let mut out = Vec::new();
    let mut v = lo;
    while v < hi {
        out.push(pos_of(v));
        v = (v * ratio).max(v + 1.0).round();
    }
    out.push(nds.len() - 1);
    for segs in 1..=4usize {
        out.push(pos_of(rows_total.div_ceil(segs) as f64));
    }
    out.sort_unstable();
    out.dedup();
    out
}

/// The default search (see [`SearchMode::Pruned`] and the module documentation).
fn coarse_to_fine(s: &Searcher, space: &SearchSpace, goal: &Goal, start: Instant) -> Result<SearchOutcome, EncodeError> {
    let raw = s.prep.raw_bytes() as f64;
    let mut nds = space.nds.clone();
    nds.sort_unstable();
    nds.dedup();
    let nk = space.ks.len();
    let len = nds.len();
    // The K contexts (a lean float lane each, 4 bytes and a bit per value): built when a group
    // needs them, and those of the K that the first stage drops are freed. A freed
    // one is built again, identically, if a later stage needs it after all.
    let mut kcs: Vec<Option<KContext>> = (0..nk).map(|_| None).collect();
    let ensure = |kcs: &mut Vec<Option<KContext>>, ks: &[usize]| {
        let missing: Vec<usize> = ks.iter().copied().filter(|&k| kcs[k].is_none()).collect();
        for (k, kc) in missing.iter().zip(par_map(&missing, |&k| KContext::for_search(s.prep, s.settings, space.ks[k]))) {
            kcs[*k] = Some(kc);
        }
    };
    let mut groups = Groups::default();
    let mut lanes = 0usize;
    let mut evaluate = |groups: &mut Groups, kcs: &mut Vec<Option<KContext>>, want: Vec<(usize, usize)>| {
        let want: Vec<(usize, usize)> = want.into_iter().filter(|&(k, p)| !groups.contains_key(&(k, p))).collect();
        let mut ks: Vec<usize> = want.iter().map(|w| w.0).collect();
        ks.sort_unstable();
        ks.dedup();
        ensure(kcs, &ks);
        let kcs = &*kcs;
        let results = par_map(&want, |&(k, p)| best_of_group(s, kcs[k].as_ref().expect("ensured"), k, nds[p], &space.fdfs, goal, raw));
        lanes += want.len();
        for ((k, p), g) in want.into_iter().zip(results) {
            groups.insert((k, p), g);
        }
    };
    let rows_total = s.prep.n.saturating_sub(1).max(1);
    let coarse = coarse_positions(&nds, rows_total, COARSE_RATIO);
    // With several K (the ladder of the error bounds), a coarser ladder first picks
    // the K_SEEDS values of K with the smallest feasible files; only they get the
    // coarse ladder and the refinement.
    let mut ks: Vec<usize> = (0..nk).collect();
    if nk > K_SEEDS {
        // One K at a time, each context freed once its groups are evaluated (the
        // seeds' are built again below: a float lane costs a small part of a group).
        let first = coarse_positions(&nds, rows_total, K_RATIO);
        let mut by: Vec<(f64, usize)> = Vec::new();
        for k in 0..nk {
            evaluate(&mut groups, &mut kcs, first.iter().map(|&p| (k, p)).collect());
            kcs[k] = None;
            let best_of_k = groups.range((k, 0)..(k + 1, 0)).map(|(_, g)| g.value).fold(f64::INFINITY, f64::min);
            by.push((best_of_k, k));
        }
        by.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        ks = by.into_iter().filter(|x| x.0.is_finite()).take(K_SEEDS).map(|x| x.1).collect();
        ks.sort_unstable();
    }
    evaluate(&mut groups, &mut kcs, ks.iter().flat_map(|&k| coarse.iter().map(move |&p| (k, p))).collect());
    let best_tie = |g: &GroupBest| g.rows.first().map(tie);
    let any_finite = |groups: &Groups| groups.values().any(|g| g.value.is_finite());
    if !any_finite(&groups) {
        // Nothing evaluated qualifies: make sure by evaluating every group.
        evaluate(&mut groups, &mut kcs, (0..nk).flat_map(|k| (0..len).map(move |p| (k, p))).collect());
    } else {
        // The best few evaluated groups, then rounds that evaluate new lengths on both
        // sides of each seed's current best, between it and its nearest evaluated
        // neighbours, until both neighbours are adjacent.
        let mut ranked: Vec<(usize, usize)> = groups.iter().filter(|(_, g)| g.value.is_finite()).map(|(&kp, _)| kp).collect();
        let key = |groups: &Groups, k: usize, p: usize| {
            let g = groups.get(&(k, p)).expect("evaluated");
            (g.value, best_tie(g))
        };
        ranked.sort_by(|a, b| {
            let (ka, kb) = (key(&groups, a.0, a.1), key(&groups, b.0, b.1));
            ka.0.total_cmp(&kb.0).then(ka.1.cmp(&kb.1))
        });
        let mut seeds: Vec<(usize, usize)> = ranked.into_iter().take(REFINE_SEEDS).collect();
        loop {
            let mut want = Vec::new();
            for &(k, c) in &seeds {
                let lo = groups.range((k, 0)..(k, c)).next_back().map(|(kp, _)| kp.1);
                let hi = groups.range((k, c + 1)..(k + 1, 0)).next().map(|(kp, _)| kp.1);
                // Unevaluated positions strictly between: (a, b) exclusive.
                for (a, b) in [(lo.map_or(-1, |p| p as i64), c as i64), (c as i64, hi.map_or(len as i64, |p| p as i64))] {
                    let w = b - a - 1;
                    if w <= 0 {
                        continue;
                    }
                    let q = (w as usize).min(REFINE_PER_SIDE) as i64;
                    for i in 1..=q {
                        let p = a + ((b - a) * i + (q + 1) / 2) / (q + 1);
                        let p = p.clamp(a + 1, b - 1) as usize;
                        want.push((k, p));
                    }
                }
            }
            want.sort_unstable();
            want.dedup();
            want.retain(|&(k, p)| !groups.contains_key(&(k, p)));
            if want.is_empty() {
                break;
            }
            evaluate(&mut groups, &mut kcs, want);
            // Each seed moves to the best evaluated length between its neighbours.
            for seed in &mut seeds {
                let (k, c) = *seed;
                let lo = groups.range((k, 0)..(k, c)).next_back().map_or(c, |(kp, _)| kp.1);
                let hi = groups.range((k, c + 1)..(k + 1, 0)).next().map_or(c, |(kp, _)| kp.1);
                let mut best = c;
                for p in lo..=hi {
                    if !groups.contains_key(&(k, p)) {
                        continue;
                    }
                    let (kp, kb) = (key(&groups, k, p), key(&groups, k, best));
                    if kp.0.total_cmp(&kb.0).then(kp.1.cmp(&kb.1)).is_lt() {
                        best = p;
                    }
                }
                *seed = (k, best);
            }
            seeds.sort_unstable();
            seeds.dedup();
        }
    }
    // Error bounds: K between the ladder's values. The ladder has ratio 2, and a
    // larger K sparses more (a smaller file, a larger error), so the best file is
    // usually at a K between the best feasible ladder value and the next one up,
    // where the error reaches the bound (CMU 49_18 at DEF <= 5 cm: the ladder's best
    // is K = 0.081, DEF 2.55 cm; K = 0.161 meets the bound only at n_d = 1081, which
    // no ladder tries). Bisection on log K between the two, each midpoint searched
    // at the segment lengths of the best groups found so far.
    // Memory: the ladder's contexts are freed first (the final choice builds again
    // the one it needs), and only the best midpoint's context is kept (with its
    // groups), so the search holds at most two contexts.
    let mut refined: Option<(f64, KContext, Vec<GroupBest>)> = None;
    let mut refine_measured = 0usize;
    let mut refine_refined = 0usize;
    if nk > 1 && !matches!(goal, Goal::MinMerit { .. }) {
        kcs.iter_mut().for_each(|kc| *kc = None);
        let mut feasible: Vec<(f64, usize, usize)> = groups.iter().filter(|(_, g)| g.value.is_finite()).map(|(&(k, p), g)| (g.value, k, p)).collect();
        feasible.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        if let Some(&(best_value, kb, _)) = feasible.first() {
            let mut positions: Vec<usize> = feasible.iter().take(REFINE_SEEDS).map(|x| x.2).collect();
            positions.sort_unstable();
            positions.dedup();
            let (mut lo, mut best_value) = (space.ks[kb], best_value);
            let mut hi = space.ks.iter().copied().filter(|&k| k > lo).fold(f64::INFINITY, f64::min);
            for _ in 0..if hi.is_finite() { K_REFINE_ROUNDS } else { 0 } {
                let km = if lo > 0.0 { (lo * hi).sqrt() } else { 0.5 * hi };
                let kc = KContext::for_search(s.prep, s.settings, km);
                // Rows of the kept midpoint refer to it as K index `nk`.
                let found = par_map(&positions, |&p| best_of_group(s, &kc, nk, nds[p], &space.fdfs, goal, raw));
                lanes += positions.len();
                refine_measured += found.iter().map(|g| g.measured).sum::<usize>();
                refine_refined += found.iter().map(|g| g.refined).sum::<usize>();
                let here = found.iter().map(|g| g.value).fold(f64::INFINITY, f64::min);
                if here < best_value {
                    (best_value, lo) = (here, km);
                    refined = Some((km, kc, found));
                } else {
                    hi = km;
                }
            }
        }
    }
    /// The context of K index `k`: a ladder value's, or the kept midpoint's (`nk`).
    fn kc_of<'c>(kcs: &'c [Option<KContext>], refined: &'c Option<(f64, KContext, Vec<GroupBest>)>, k: usize) -> &'c KContext {
        match kcs.get(k) {
            Some(kc) => kc.as_ref().expect("ensured"),
            None => &refined.as_ref().expect("a refined K").1,
        }
    }
    let k_of = |k: usize| if k < nk { space.ks[k] } else { refined.as_ref().expect("a refined K").0 };
    let extra_groups: &[GroupBest] = refined.as_ref().map_or(&[], |r| &r.2);
    let measured_groups: usize = groups.values().map(|g| g.measured).sum::<usize>() + refine_measured;
    let refinements: usize = groups.values().map(|g| g.refined).sum::<usize>() + refine_refined;
    let mut measured = measured_groups;
    let all: Vec<&GroupBest> = groups.values().chain(extra_groups).collect();
    let fail = |all: &[&GroupBest]| -> EncodeError {
        match goal {
            Goal::MinMerit { max_ratio } => {
                let smallest = all.iter().map(|g| g.min_size).min().unwrap_or(0);
                EncodeError::Infeasible(format!(
                    "no parameters give a file within --max-ratio {max_ratio} of the raw {raw} bytes (the smallest is {smallest} bytes, ratio {:.3}); raise --max-ratio",
                    smallest as f64 / raw
                ))
            }
            Goal::MaxDefCm(x) | Goal::MaxErrorCm(x) => {
                let best = all.iter().map(|g| g.min_lb).fold(f64::INFINITY, f64::min);
                let what = if matches!(goal, Goal::MaxErrorCm(_)) { "max error" } else { "DEF" };
                EncodeError::Infeasible(format!(
                    "no parameters meet the {what} bound {x} (the best candidate reaches {best:.6}); loosen the bound or lower --k"
                ))
            }
        }
    };
    let best_value = all.iter().map(|g| g.value).fold(f64::INFINITY, f64::min);
    if !best_value.is_finite() {
        return Err(fail(&all));
    }
    let chosen: Row = match goal {
        Goal::MinMerit { .. } => {
            let value = |r: &Row| r.size as f64 * r.exact.expect("measured").0;
            *all.iter()
                .filter_map(|g| g.rows.first())
                .min_by(|a, b| value(a).total_cmp(&value(b)).then(tie(a).cmp(&tie(b))))
                .expect("a finite value has its row")
        }
        Goal::MaxDefCm(x) | Goal::MaxErrorCm(x) => {
            // Every row of the smallest feasible size, measured; the smallest metric wins.
            let mut cands: Vec<Row> = all.iter().filter(|g| g.value == best_value).flat_map(|g| g.rows.iter().copied()).collect();
            let mut lanes_needed: Vec<(usize, u16)> = cands.iter().filter(|r| r.exact.is_none()).map(|r| (r.k, r.nd)).collect();
            lanes_needed.sort_unstable();
            lanes_needed.dedup();
            // One K at a time (memory: its context, and the kept midpoint's); results
            // combined in the order of `lanes_needed`, whatever the thread count.
            let mut results = Vec::new();
            let mut ks_needed: Vec<usize> = lanes_needed.iter().map(|l| l.0).collect();
            ks_needed.dedup();
            for k in ks_needed {
                let lanes_of_k: Vec<(usize, u16)> = lanes_needed.iter().copied().filter(|l| l.0 == k).collect();
                if k < nk {
                    ensure(&mut kcs, &[k]);
                }
                let here = par_map(&lanes_of_k, |&(k, nd)| {
                    let kc = kc_of(&kcs, &refined, k);
                    let il = s.index_lane(kc, nd);
                    cands.iter().filter(|r| r.k == k && r.nd == nd && r.exact.is_none()).map(|r| (r.k, r.nd, r.f, measure(s, kc, &il, r.f))).collect::<Vec<_>>()
                });
                results.extend(here);
                if k < nk && nk > 1 {
                    kcs[k] = None;
                }
            }
            lanes += lanes_needed.len();
            for (k, nd, f, v) in results.into_iter().flatten() {
                if let Some(r) = cands.iter_mut().find(|r| r.k == k && r.nd == nd && r.f == f) {
                    r.exact = Some(v);
                    measured += 1;
                }
            }
            cands
                .into_iter()
                .filter(|r| metric_of(goal, r.exact.expect("measured")) <= *x)
                .min_by(|a, b| metric_of(goal, a.exact.expect("measured")).total_cmp(&metric_of(goal, b.exact.expect("measured"))).then(tie(a).cmp(&tie(b))))
                .expect("the winner of its group is feasible")
        }
    };
    let (def, max_error) = chosen.exact.expect("the chosen candidate was measured");
    Ok(SearchOutcome {
        k: k_of(chosen.k),
        fdf: chosen.f,
        segment_frames: chosen.nd,
        size: chosen.size,
        def,
        max_error,
        candidates: space.ks.len() * space.fdfs.len() * space.nds.len(),
        measured,
        refined: refinements,
        lanes,
        seconds: start.elapsed().as_secs_f64(),
    })
}
