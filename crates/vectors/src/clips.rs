//! Seeded clips: the segment generators ([`gen_segments`] for modes 0 and 1,
//! [`pred_segment`] and [`gen_pred`] for mode 2, [`in_mode_3`] for mode 3), their
//! plans, and the base clips most vectors are made from ([`base`], [`base_sparse`],
//! [`base_pred`], [`base_pfx`], ...).

use crate::rng::Rng;
use crate::writer::{Cell, Clip, Head, Pred, Seg};

/// How [`gen_segments`] fills a segment.
#[derive(Clone, Copy)]
pub(crate) struct Plan {
    pub(crate) sparse: bool,
    pub(crate) anchor: bool,
    pub(crate) table_len: usize,
    /// Percent of cells dropped in a sparse row.
    pub(crate) drop: u64,
}

/// Random (seeded) segments for `head`. Tables hold distinct nonzero multiples of
/// 1/256 and every entry is used; anchors equal the continuously decoded pose.
pub(crate) fn gen_segments(head: &Head, seed: u64, plan: impl Fn(usize) -> Plan) -> Vec<Seg> {
    let mut rng = Rng::new(seed);
    let (m, f) = (head.m(), head.fdf as usize);
    let mut clip = Clip { head: head.clone(), skel: None, segs: Vec::new() };
    for s in 0..head.segment_count() {
        let p = plan(s);
        let first = 1 + s as u32 * head.nd as u32;
        let rows = (head.nd as u32).min(head.n - first) as usize;
        let mut table: Vec<f32> = Vec::with_capacity(p.table_len);
        while table.len() < p.table_len {
            let v = rng.step(4);
            if !table.contains(&v) {
                table.push(v);
            }
        }
        let mut next_index = 0usize;
        let mut cells = Vec::with_capacity(rows);
        for _ in 0..rows {
            let mut row = Vec::with_capacity(m);
            for j in 0..m {
                if p.sparse && rng.chance(p.drop) {
                    row.push(Cell::Drop);
                } else if j < f {
                    row.push(Cell::F(rng.step(2)));
                } else {
                    let i = if next_index < p.table_len { next_index } else { rng.below(p.table_len) };
                    next_index += 1;
                    row.push(Cell::I(i as u16));
                }
            }
            cells.push(row);
        }
        // Make sure every table entry is used even when few cells were present.
        if p.sparse {
            let mut used = vec![false; p.table_len];
            for c in cells.iter().flatten() {
                if let Cell::I(i) = c {
                    used[*i as usize] = true;
                }
            }
            let mut spots = cells.iter_mut().flat_map(|r| r.iter_mut().skip(f)).filter(|c| **c == Cell::Drop);
            for (i, _) in used.iter().enumerate().filter(|(_, u)| !**u) {
                if let Some(c) = spots.next() {
                    *c = Cell::I(i as u16);
                }
            }
        }
        let anchor = if p.anchor { Some(clip.pose_before(s)) } else { None };
        clip.segs.push(Seg::new(first, p.sparse as u8, anchor, table, cells));
    }
    clip.segs
}

/// How [`pred_segment`] fills a predictive segment.
#[derive(Clone)]
pub(crate) struct PredPlan {
    pub(crate) anchor: bool,
    /// `[step_code, predictor, model]` per predicted column.
    pub(crate) cols: Vec<[u8; 3]>,
}

/// Residuals of a predictive segment: `(rng, row, predicted column) -> q`.
pub(crate) type QOf<'a> = &'a mut dyn FnMut(&mut Rng, usize, usize) -> i32;

/// Predictive segment `s` of `clip` (whose segments before `s` are final): random
/// float differences, residuals from `q_of` (0 in columns of model 0) and, when
/// planned, an anchor equal to the pose a decoder holds there.
pub(crate) fn pred_segment(clip: &Clip, s: usize, rng: &mut Rng, plan: &PredPlan, q_of: QOf<'_>) -> Seg {
    let h = &clip.head;
    let first = 1 + s as u32 * h.nd as u32;
    let rows = (h.nd as u32).min(h.n - first) as usize;
    let f = h.fdf as usize;
    assert_eq!(plan.cols.len(), h.m() - f, "one column coding per predicted column");
    let floats = (0..rows * f).map(|_| rng.step(2)).collect();
    let mut q = Vec::with_capacity(rows * plan.cols.len());
    for r in 0..rows {
        for (j, col) in plan.cols.iter().enumerate() {
            let v = q_of(rng, r, j);
            q.push(if col[2] == 0 { 0 } else { v });
        }
    }
    let anchor = plan.anchor.then(|| clip.pose_before(s));
    Seg::predictive(first, rows as u16, anchor, Pred { cols: plan.cols.clone(), floats, q, stream: None })
}

/// A residual as a smooth motion's quantizer gives them: mostly 0 and +-1, some
/// direct values up to 15, a few short escapes.
pub(crate) fn small_q(rng: &mut Rng) -> i32 {
    let mag = match rng.below(100) {
        0..=44 => 0,
        45..=79 => 1 + rng.below(3),
        80..=94 => 4 + rng.below(12),
        _ => 16 + rng.below(300),
    } as i32;
    if rng.chance(50) {
        -mag
    } else {
        mag
    }
}

/// Models the generated predictive segments cycle through (0: no residuals).
pub(crate) const MODEL_PICKS: [u8; 9] = [1, 0, 17, 120, 240, 64, 0, 200, 33];

/// Column codings for segment `s`: every predictor, several models (0 among them),
/// steps from about 0.04 to 2.4.
pub(crate) fn pred_cols(c: usize, s: usize) -> Vec<[u8; 3]> {
    (0..c).map(|j| [(90 + 7 * j + 3 * s) as u8, ((j + s) % 3) as u8, MODEL_PICKS[(j + 2 * s) % MODEL_PICKS.len()]]).collect()
}

/// Segments for `head`: predictive (residuals [`small_q`]) where `plan(s)` is
/// `Some`, else `table[s]` (from [`gen_segments`], unanchored).
pub(crate) fn gen_pred(head: &Head, seed: u64, table: &[Seg], plan: impl Fn(usize) -> Option<PredPlan>) -> Vec<Seg> {
    let mut rng = Rng::new(seed);
    let mut clip = Clip { head: head.clone(), skel: None, segs: Vec::new() };
    #[allow(clippy::needless_range_loop)] // segment s: planned, or entry s of the table
    for s in 0..head.segment_count() {
        let seg = match plan(s) {
            Some(p) => pred_segment(&clip, s, &mut rng, &p, &mut |rng, _, _| small_q(rng)),
            None => table[s].clone(),
        };
        clip.segs.push(seg);
    }
    clip.segs
}

/// A header for predictive files: version 1.1 (spec 11 SHOULD), b = 8.
pub(crate) fn pred_head(n: u32, src: u16, order: Vec<u16>, fdf: u16, nd: u16, seed: u64) -> Head {
    let mut h = Head::new(0, 8, n, src, order, fdf, nd, pose(src as usize, seed));
    h.minor = 1;
    h
}

/// The base predictive clip: 25 frames, M = 8 with DOF 4 uncoded, m = 7 in a
/// shuffled column order, F = 0, n_d = 8: three predictive segments of 8 rows whose
/// 7 columns use all three predictors, models 0, 1, 17, 64, 120, 200, 240, 33 and all
/// four rANS states.
pub(crate) fn base_pred() -> Clip {
    let head = pred_head(25, 8, vec![3, 0, 5, 1, 7, 2, 6], 0, 8, 0x9E);
    let segs = gen_pred(&head, 50, &[], |s| Some(PredPlan { anchor: false, cols: pred_cols(7, s) }));
    Clip { head, skel: None, segs }
}

/// A predictive clip with float columns: 17 frames, M = m = 7, F = 2, n_d = 8, the
/// second segment anchored.
pub(crate) fn base_pred_fdf() -> Clip {
    let head = pred_head(17, 7, vec![6, 1, 4, 0, 2, 5, 3], 2, 8, 0x9F);
    let segs = gen_pred(&head, 51, &[], |s| Some(PredPlan { anchor: s == 1, cols: pred_cols(5, s + 1) }));
    Clip { head, skel: None, segs }
}

/// `clip` with every predictive segment in mode 3 (the same columns, floats and
/// residuals, so the same frames: spec 5.4) and version 1.4 (spec 11 SHOULD).
pub(crate) fn in_mode_3(mut clip: Clip) -> Clip {
    clip.head.minor = 4;
    clip.segs = clip.segs.into_iter().map(|s| if s.mode == 2 { s.into_prefix() } else { s }).collect();
    clip
}

/// The base prefix-coded clip: [`base_pred`] in mode 3 (25 frames, M = 8 with DOF 4
/// uncoded, m = 7 shuffled, three segments of 8 rows, every predictor, models 0
/// between coded ones).
pub(crate) fn base_pfx() -> Clip {
    in_mode_3(base_pred())
}

/// Three predicted columns, the third of model 0: only two columns code residuals,
/// so rANS states 2 and 3 belong to no column. 9 frames, one segment of 8 rows.
pub(crate) fn pred_three_columns() -> Clip {
    let head = pred_head(9, 3, vec![0, 1, 2], 0, 8, 0xA0);
    let cols = vec![[100, 2, 17], [110, 1, 100], [120, 0, 0]];
    let segs = gen_pred(&head, 52, &[], |_| Some(PredPlan { anchor: false, cols: cols.clone() }));
    Clip { head, skel: None, segs }
}

pub(crate) fn dense(table_len: usize) -> Plan {
    Plan { sparse: false, anchor: false, table_len, drop: 0 }
}

pub(crate) fn sparse(table_len: usize) -> Plan {
    Plan { sparse: true, anchor: false, table_len, drop: 50 }
}

/// A deterministic initial pose of `src` values.
pub(crate) fn pose(src: usize, seed: u64) -> Vec<f32> {
    let mut rng = Rng::new(seed ^ 0x5EED);
    (0..src).map(|_| rng.step(90)).collect()
}

pub(crate) fn head_basic(n: u32, src: u16, fdf: u16, nd: u16, bits: u8) -> Head {
    Head::new(0, bits, n, src, (0..src).collect(), fdf, nd, pose(src as usize, n as u64 * 31 + src as u64))
}

/// The base clip most invalid vectors are made from: 25 frames, 6 DOFs, b = 8,
/// n_d = 8, three dense segments with 16-entry tables.
pub(crate) fn base() -> Clip {
    let head = head_basic(25, 6, 0, 8, 8);
    let segs = gen_segments(&head, 1, |_| dense(16));
    Clip { head, skel: None, segs }
}

/// Like [`base`] but sparse with F = 2 (float columns), for sparse faults.
pub(crate) fn base_sparse() -> Clip {
    let head = head_basic(25, 6, 2, 8, 8);
    let segs = gen_segments(&head, 2, |_| sparse(8));
    Clip { head, skel: None, segs }
}
