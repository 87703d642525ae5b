//! The valid prefix-coded vectors (mode 3, SIB 1.4, spec 5.4): every model and every
//! symbol, runs of every length and parse, escapes, model-0 columns, float columns,
//! anchors, a one-row segment, mixed modes, the padding at both ends of its range,
//! `version_minor` 1 and an empty stream, with checks that they tell a conforming
//! decoder from the [`Reader`] mistakes.

use crate::builder::Builder;
use crate::clips::{base_pfx, base_pred, dense, gen_pred, gen_segments, in_mode_3, pose, pred_cols, pred_head, pred_segment, small_q, sparse, PredPlan};
use crate::predictive_valid::out_bits;
use crate::prefix::{self, Item, Read, Reader};
use crate::rng::Rng;
use crate::writer::{Clip, Decoder, Head, Pred, Seg};

/// A header for prefix-coded files: version 1.4 (spec 11 SHOULD), b = 8.
pub(crate) fn pfx_head(n: u32, src: u16, order: Vec<u16>, fdf: u16, nd: u16, seed: u64) -> Head {
    let mut h = pred_head(n, src, order, fdf, nd, seed);
    h.minor = 4;
    h
}

/// A residual whose symbol is `s <= 70` (spec 5.3.4); `r` is an escape's raw value
/// (taken modulo `2^E`).
pub(crate) fn q_of_symbol(s: usize, r: u32) -> i32 {
    assert!(s <= 70);
    if s <= 30 {
        let a = s.div_ceil(2) as i32;
        return if s % 2 == 1 { -a } else { a };
    }
    let e = 4 + (s as u32 - 31) / 2;
    let a = ((1u32 << e) + (r & ((1 << e) - 1))) as i32;
    if (s - 31) % 2 == 1 {
        -a
    } else {
        a
    }
}

/// The residuals (row by row) that `items` (one list per coded column) stand for.
pub(crate) fn q_of_items(cols: &[[u8; 3]], rows: usize, items: &[Vec<Item>]) -> Vec<i32> {
    let c = cols.len();
    let coded: Vec<usize> = (0..c).filter(|&j| cols[j][2] != 0).collect();
    assert_eq!(coded.len(), items.len());
    let mut q = vec![0; rows * c];
    for (&j, list) in coded.iter().zip(items) {
        let mut t = 0;
        for item in list {
            if let Item::Q(v) = *item {
                q[t * c + j] = v;
            }
            t += item.rows();
        }
        assert_eq!(t, rows, "column {j}: the items cover the rows exactly");
    }
    q
}

/// A mode-3 segment whose stream is written from `items` as given (any parse).
pub(crate) fn seg_of_items(first: u32, rows: usize, anchor: Option<Vec<f32>>, cols: Vec<[u8; 3]>, floats: Vec<f32>, items: &[Vec<Item>]) -> Seg {
    let q = q_of_items(&cols, rows, items);
    let stream = prefix::write(&cols, items).bytes;
    Seg::prefix(first, rows as u16, anchor, Pred { cols, floats, q, stream: Some(stream) })
}

/// Every item the conforming reader reads in `seg`'s stream.
pub(crate) fn reads(seg: &Seg) -> Vec<Read> {
    prefix::decode_as(&seg.pred().cols, seg.rows as usize, &seg.stream(), Reader::Spec).expect("a valid stream").1
}

/// Whether a decoder with mistake `how` gets another result than the conforming one
/// (other frames, or a rejection).
pub(crate) fn misread(clip: &Clip, how: Reader) -> bool {
    clip.frames_as(Decoder::Prefix(how)) != clip.frames()
}

/// A one-segment clip (3 columns, 12 rows) whose stream needs `padding` zero bits
/// after its last item, a code (not raw bits) that spans a byte boundary: the first
/// seed that gives one.
pub(crate) fn padded(padding: usize) -> Clip {
    (0..1000u64)
        .map(|seed| {
            let head = pfx_head(13, 3, vec![2, 0, 1], 0, 12, 0xD2 + padding as u64);
            let mut clip = Clip { head, skel: None, segs: Vec::new() };
            let mut rng = Rng::new(0xD3 + 1000 * padding as u64 + seed);
            let seg =
                pred_segment(&clip, 0, &mut rng, &PredPlan { anchor: false, cols: vec![[128, 2, 17], [110, 1, 200], [120, 0, 100]] }, &mut |rng, _, _| {
                    small_q(rng)
                });
            clip.segs.push(seg.into_prefix());
            clip
        })
        .find(|clip| {
            let pr = clip.segs[0].pred();
            let w = prefix::write(&pr.cols, &prefix::items_of(&pr.cols, 12, &pr.q));
            let (start, code_end, end) = *w.at.last().and_then(|c| c.last()).expect("items");
            w.padding() == padding && code_end == end && start / 8 != (end - 1) / 8
        })
        .expect("a seed with that padding")
}

pub(crate) fn valid_prefix(b: &mut Builder) {
    {
        let clip = base_pfx();
        let all: Vec<[u8; 3]> = clip.segs.iter().flat_map(|s| s.pred().cols.clone()).collect();
        assert!((0..3).all(|p| all.iter().any(|c| c[1] == p)), "every predictor");
        assert!(clip.segs.iter().all(|s| s.mode == 3));
        let cols0 = &clip.segs[0].pred().cols;
        let coded: Vec<usize> = (0..cols0.len()).filter(|&j| cols0[j][2] != 0).collect();
        assert!((coded[0]..*coded.last().expect("coded")).any(|j| cols0[j][2] == 0), "a model-0 column between coded ones");
        let r: Vec<Read> = clip.segs.iter().flat_map(reads).collect();
        assert!(r.iter().any(|x| x.s >= 71) && r.iter().any(|x| x.s >= 31 && x.s <= 70), "runs and escapes");
        assert_eq!(clip.frames(), base_pred().frames(), "mode 3 decodes to the frames of mode 2 with the same residuals (spec 5.4)");
        assert!(misread(&clip, Reader::RowMajor), "reading the items row by row must show");
        b.valid(
            "v-pfx-basic",
            "three prefix-coded segments (mode 3, version 1.4), the residuals of v-pred-basic: 7 predicted columns in shuffled order, one DOF uncoded, all three predictors, models 0, 1, 17, 33, 64, 120, 200 and 240, model-0 columns between coded ones, direct residuals, escapes and runs; the same frames as v-pred-basic, and a decoder reading the items row by row (not column by column) gives others",
            &["R-SEG-3", "R-PRED-1", "R-PRED-2", "R-PRED-3", "R-PRED-5", "R-PFX-1", "R-PFX-2", "R-PFX-4", "R-DEC-1", "R-STREAM-1"],
            &clip,
        );
        let mut c1 = clip.clone();
        c1.head.minor = 1;
        b.valid(
            "v-pfx-minor-1",
            "the prefix-coded segments of v-pfx-basic in a file that declares version 1.1 (an encoder SHOULD write 1.4): a 1.4 reader decodes it (the validator warns)",
            &["R-VER-1", "R-SEG-3", "R-PFX-1"],
            &c1,
        );
    }
    {
        // Every model, one column each (models 1 + 16t + z: all 15 decay classes t and
        // all 16 zero weights z). Each column codes its model's longest residual code,
        // and where the tie rule of 5.4.3 matters for the model, a residual whose code
        // length depends on it; the rest are ordinary residuals.
        let (rows, m) = (16usize, 240u16);
        let mut head = pfx_head(rows as u32 + 1, m, (0..m).collect(), 0, rows as u16, 0xC1).sorted();
        head.minor = 4;
        let cols: Vec<[u8; 3]> = (0..240usize).map(|j| [(96 + (j * 37) % 48) as u8, (j % 3) as u8, j as u8 + 1]).collect();
        let mut rng = Rng::new(0xC2);
        let mut per_col: Vec<Vec<i32>> = Vec::new();
        let mut tie_symbols = 0;
        for col in &cols {
            let id = col[2];
            let len = prefix::lengths(id);
            let longest = (0..=70).max_by_key(|&s| (len[s], usize::MAX - s)).expect("symbols");
            let ties = prefix::lengths_of(&prefix::weights(id), prefix::Ties::NewNodesFirst);
            let mut column = vec![q_of_symbol(longest, rng.next() as u32), 0, 0];
            if let Some(s) = (1..=70).find(|&s| ties[s] != len[s]) {
                column.push(q_of_symbol(s, rng.next() as u32));
                tie_symbols += 1;
            }
            while column.len() < rows {
                column.push(small_q(&mut rng));
            }
            per_col.push(column);
        }
        assert!(tie_symbols > 20);
        let q: Vec<i32> = (0..rows).flat_map(|t| per_col.iter().map(move |c| c[t])).collect();
        let clip = Clip { head, skel: None, segs: vec![Seg::prefix(1, rows as u16, None, Pred { cols, floats: vec![], q, stream: None })] };
        let r = reads(&clip.segs[0]);
        let long = r.iter().filter(|x| prefix::lengths(x.j as u8 + 1)[x.s] == 15).count();
        assert!(long >= 60, "many 15-bit codes ({long})");
        assert!(misread(&clip, Reader::TiesNewFirst), "codes built with the wrong tie rule must show");
        b.valid(
            "v-pfx-every-model",
            &format!("240 predicted columns (M = 240, sorted columns), column j of model j + 1: every decay class and every zero weight; each column codes its model's longest residual code ({long} codes of 15 bits in all) and, for the {tie_symbols} models whose code depends on 5.4.3's tie rule (leaves before new nodes), a residual whose length depends on it (a decoder that builds its codes with new nodes first gives other frames)"),
            &["R-PRED-3", "R-PFX-1", "R-PFX-2", "R-PFX-4", "R-HEAD-16"],
            &clip,
        );
    }
    {
        // Every symbol of five models (the extremes of both parameters and one with
        // many 15-bit codes), each exactly once, in a shuffled order: the 71 residual
        // symbols (escapes with varied raw values; the largest |q| in one column) and
        // the four runs, 101 rows.
        let models = [1u8, 16, 100, 225, 240];
        let cols: Vec<[u8; 3]> = models.iter().enumerate().map(|(j, &id)| [(64 + 11 * j) as u8, (j % 3) as u8, id]).collect();
        let mut rng = Rng::new(0xC3);
        let items: Vec<Vec<Item>> = (0..models.len())
            .map(|j| {
                let mut symbols: Vec<usize> = (0..75).collect();
                for i in (1..symbols.len()).rev() {
                    symbols.swap(i, rng.below(i + 1));
                }
                symbols
                    .iter()
                    .map(|&s| match s {
                        71..=74 => Item::Run(prefix::run_len(s) as u32),
                        69 | 70 if j == 0 => Item::Q(q_of_symbol(s, u32::MAX)),
                        _ => Item::Q(q_of_symbol(s, rng.next() as u32)),
                    })
                    .collect()
            })
            .collect();
        let rows = 71 + 2 + 4 + 8 + 16;
        let mut head = Head::new(0, 8, rows as u32 + 1, 6, vec![5, 0, 3, 1, 4], 0, rows as u16, pose(6, 0xC4));
        head.minor = 4;
        let seg = seg_of_items(1, rows, None, cols, vec![], &items);
        assert!(seg.pred().q.contains(&((1 << 24) - 1)) && seg.pred().q.contains(&(1 - (1 << 24))), "the largest |q|, both signs");
        let r = reads(&seg);
        for j in 0..models.len() {
            assert!((0..75).all(|s| r.iter().any(|x| x.j == j && x.s == s)), "column {j} reads every symbol");
        }
        let clip = Clip { head, skel: None, segs: vec![seg] };
        b.valid(
            "v-pfx-every-symbol",
            "every one of the 75 symbols, once each in a shuffled order, in each of five columns of models 1, 16, 100, 225 and 240 (the steepest and flattest decay with the least and most weight on 0, and a model with many 15-bit codes): every direct residual, every escape class of both signs (|q| = 2^24 - 1 both ways in the first column) and the four runs; a symbol 0 next to a run is a residual 0, not part of it",
            &["R-PRED-3", "R-PRED-5", "R-PFX-1", "R-PFX-2", "R-PFX-4", "R-DEC-1"],
            &clip,
        );
    }
    {
        // Escapes of every raw-bit count E = 4..=23, both signs, in two columns: raw
        // value 1 (a decoder reading raw bits least significant first takes 2^(E-1))
        // and a raw value with the low bits zero; then |q| = 16, 2^23 (raw value 0) and
        // 2^24 - 1 (all 23 raw bits set), both signs.
        let mut esc_a = Vec::new();
        let mut esc_b = Vec::new();
        for e in 4..=23u32 {
            for sign in [1, -1] {
                esc_a.push(sign * ((1i32 << e) + 1));
                let mask = (1u32 << e) - 1;
                esc_b.push(sign * ((1i32 << e) + (((0x5A_5A5A | 1 << (e - 1)) & mask & !3) as i32)));
            }
        }
        let extremes = [16, -16, 1 << 23, -(1 << 23), (1 << 24) - 1, 1 - (1 << 24)];
        let rows = esc_a.len() + extremes.len();
        let mut rng = Rng::new(0xC5);
        let cols = vec![[0, 0, 1], [40, 1, 225], [7, 2, 150], [200, 0, 0]];
        let mut q = Vec::new();
        for t in 0..rows {
            let (a, b2) = if t < esc_a.len() { (esc_a[t], esc_b[t]) } else { (extremes[t - esc_a.len()], extremes[extremes.len() - 1 - (t - esc_a.len())]) };
            q.extend_from_slice(&[a, b2, small_q(&mut rng), 0]);
        }
        let mut head = Head::new(0, 8, rows as u32 + 1, 4, vec![0, 1, 2, 3], 0, rows as u16, vec![0.25, -3.0, 100.5, 7.0]);
        head.minor = 4;
        let clip = Clip { head, skel: None, segs: vec![Seg::prefix(1, rows as u16, None, Pred { cols, floats: vec![], q, stream: None })] };
        let r = reads(&clip.segs[0]);
        for e in 4..=23 {
            assert!(r.iter().filter(|x| x.raw_bits == e).count() >= 4, "escapes of {e} raw bits, both signs, two columns");
        }
        assert!(misread(&clip, Reader::RawLsbFirst), "raw bits read least significant first must show");
        b.valid(
            "v-pfx-escapes",
            "escapes of every raw-bit count E = 4 to 23, positive and negative, in two columns (raw values 1 and mixed bits: a decoder reading the raw bits least significant first gives other frames), then |q| = 16, 2^23 (raw value 0) and 2^24 - 1 (every raw bit set) with both signs; escapes and raw bits across byte boundaries",
            &["R-PRED-3", "R-PRED-5", "R-PFX-3", "R-DEC-1"],
            &clip,
        );
    }
    {
        // Runs of exactly 2, 4, 8, 16, 17, 3, 32 and 15 zeros between residuals, a
        // column of zeros only (coded with runs only), zeros 30 = 16 + 8 + 4 + 2 (every
        // run symbol in one run), runs that end exactly at the last row, and a model-0
        // column among them. 52 rows.
        let rows = 52;
        let z = |n: usize| vec![0; n];
        let columns: Vec<Vec<i32>> = vec![
            [vec![1], z(2), vec![-1], z(4), vec![2], z(8), vec![-2], z(16), vec![3], z(17)].concat(),
            z(rows),
            z(rows),
            [vec![7], z(30), vec![5], z(20)].concat(),
            [z(3), vec![9], z(32), vec![1], z(15)].concat(),
        ];
        let cols = vec![[128, 0, 1], [100, 2, 0], [120, 1, 16], [136, 2, 240], [110, 0, 100]];
        let q: Vec<i32> = (0..rows).flat_map(|t| columns.iter().map(move |c| c[t])).collect();
        let mut head = Head::new(0, 8, rows as u32 + 1, 5, vec![4, 2, 0, 1, 3], 0, rows as u16, pose(5, 0xC6));
        head.minor = 4;
        let clip = Clip { head, skel: None, segs: vec![Seg::prefix(1, rows as u16, None, Pred { cols: cols.clone(), floats: vec![], q, stream: None })] };
        let r = reads(&clip.segs[0]);
        let runs_of = |j: usize| r.iter().filter(|x| x.j == j && x.s >= 71).map(|x| x.s).collect::<Vec<_>>();
        assert_eq!(runs_of(2), vec![74, 74, 74, 72], "the zero column: runs only");
        assert_eq!(runs_of(3), vec![74, 73, 72, 71, 74, 72], "every run symbol; the last run ends at the last row");
        for j in [2, 3] {
            let last = r.iter().rfind(|x| x.j == j).expect("items");
            assert!(last.s >= 71 && last.row + prefix::run_len(last.s) == rows, "column {j} ends with a run at the last row");
        }
        assert!(misread(&clip, Reader::RunsOffByOne), "runs of 2^(s-71) must show");
        b.valid(
            "v-pfx-runs",
            "runs of exactly 2, 4, 8, 16 and 17 zeros between residuals (17 = a run of 16 and a residual 0), 3, 15 and 32 zeros, a column of model 240 whose zeros are 30 (runs of 16, 8, 4 and 2) and 20 ending at the last row, a column of model 16 with zeros only (runs only: 16, 16, 16, 4), and a model-0 column between them; a decoder taking run symbol s for 2^(s-71) zeros gives another result",
            &["R-PFX-2", "R-PFX-4", "R-PRED-5"],
            &clip,
        );
    }
    {
        // Zeros coded other than longest first: the spec's decoder accepts any items.
        let run = |n: u32| Item::Run(n);
        let q = |v: i32| Item::Q(v);
        let items = vec![
            // 18 zeros as 2 + 16 (shortest first), two zeros as two residuals 0, 8 as
            // 4 + 4, 16 as 8 + 8, a run of 2 right after a residual 0.
            vec![run(2), run(16), q(3), q(0), q(0), q(-1), run(4), run(4), q(2), run(8), run(8), q(0), run(2), q(-4), q(1), q(1)],
            // 16 zeros as eight runs of 2, runs of 16 back to back across the rest.
            vec![run(2), run(2), run(2), run(2), run(2), run(2), run(2), run(2), q(1), q(-6), run(16), run(16), q(0), q(2), q(0)],
            // Residuals 0 only, no run at all.
            vec![q(0); 53],
        ];
        let cols = vec![[128, 1, 1], [96, 2, 240], [140, 0, 16]];
        let rows = 53;
        let seg = seg_of_items(1, rows, None, cols.clone(), vec![], &items);
        assert_ne!(seg.stream(), prefix::encode(&cols, rows, &seg.pred().q), "not the longest-first parse");
        let mut head = Head::new(0, 8, rows as u32 + 1, 3, vec![1, 2, 0], 0, rows as u16, vec![1.5, -2.25, 0.0]);
        head.minor = 4;
        b.valid(
            "v-pfx-runs-any-parse",
            "zeros coded other than longest first (spec 5.4.4: a decoder accepts any sequence of items): 18 zeros as runs of 2 then 16, zeros as residuals 0 next to runs, 8 as 4 + 4, 16 as 8 + 8 and as eight runs of 2, runs of 16 back to back, and a column of model 16 coding 53 zeros as 53 residuals 0",
            &["R-PFX-2", "R-PFX-4"],
            &Clip { head, skel: None, segs: vec![seg] },
        );
    }
    {
        // Model 0 first, last and twice in a row between coded columns: such columns
        // have nothing in the stream and q = 0.
        let head = pfx_head(17, 7, vec![6, 0, 5, 1, 4, 2], 0, 8, 0xC7);
        let cols = |s: usize| vec![[120, 2, 0], [100 + s as u8, 1, 33], [90, 2, 0], [128, 0, 0], [110, 2, 120], [100, 1, 0]];
        let segs = gen_pred(&head, 0xC8, &[], |s| Some(PredPlan { anchor: false, cols: cols(s) }));
        let clip = in_mode_3(Clip { head, skel: None, segs });
        b.valid(
            "v-pfx-model-0-columns",
            "columns of model 0 first, last and twice in a row between the two coded columns (slope and half-slope predictors): they have no items in the stream and residual 0 in every row",
            &["R-PRED-3", "R-PRED-5", "R-PFX-1"],
            &clip,
        );
    }
    {
        let mut head = pfx_head(21, 7, vec![6, 1, 4, 0, 2, 5, 3], 2, 10, 0xC9);
        head.bits = 1;
        let segs = gen_pred(&head, 0xCA, &[], |s| Some(PredPlan { anchor: s == 1, cols: pred_cols(5, s + 2) }));
        b.valid(
            "v-pfx-fdf",
            "F = 2 float columns in prefix-coded segments (the float block, row by row, then the stream), the second segment anchored; b = 1 (index_bits does not matter in mode 3)",
            &["R-SEG-8", "R-PRED-2", "R-PRED-5", "R-SEG-6", "R-SEG-4", "R-PFX-1"],
            &in_mode_3(Clip { head, skel: None, segs }),
        );
    }
    {
        let head = pfx_head(25, 5, vec![0, 1, 2, 3, 4], 0, 6, 0xCB);
        let segs = gen_pred(&head, 0xCC, &[], |s| Some(PredPlan { anchor: s % 2 == 1, cols: pred_cols(5, s + 3) }));
        b.valid(
            "v-pfx-anchor",
            "prefix-coded segments 1 and 3 anchored with the pose a decoder holds there (P2 = P1 = the anchor at their first row)",
            &["R-SEG-4", "R-SEG-6", "R-PRED-5"],
            &in_mode_3(Clip { head, skel: None, segs }),
        );
    }
    {
        // n = 10, n_d = 4: segments of 4, 4 and 1 rows. In the one-row segment every
        // column has one item, a residual (a run of 2 would pass its last row).
        let head = pfx_head(10, 5, vec![3, 1, 4, 0, 2], 0, 4, 0xCD);
        let cols = vec![[128, 2, 1], [100, 1, 0], [140, 0, 120], [90, 2, 240], [110, 1, 64]];
        let mut clip = Clip { head: head.clone(), skel: None, segs: Vec::new() };
        let mut rng = Rng::new(0xCE);
        for s in 0..head.segment_count() {
            let seg = pred_segment(&clip, s, &mut rng, &PredPlan { anchor: false, cols: cols.clone() }, &mut |rng, _, j| {
                if j == 2 {
                    -(1 << 20) - 77
                } else {
                    small_q(rng)
                }
            });
            clip.segs.push(seg.into_prefix());
        }
        assert_eq!(clip.segs[2].rows, 1);
        assert!(reads(&clip.segs[2]).iter().all(|x| x.s <= 70 && x.row == 0));
        b.valid(
            "v-pfx-one-row",
            "prefix-coded segments of 4, 4 and 1 rows (n = 10, n_d = 4): in the one-row segment each coded column is one residual (an escape of 20 raw bits in one)",
            &["R-SEG-2", "R-PRED-5", "R-PFX-2", "R-PFX-4"],
            &clip,
        );
    }
    {
        // Dense, mode 3, sparse, mode 2, mode 3 anchored: P2 of a predictive segment's
        // first row is the pose the segment before left, whatever its mode.
        let head = pfx_head(41, 6, vec![2, 0, 1, 5, 3, 4], 1, 8, 0xCF);
        let table = gen_segments(&head, 0xD0, |s| if s == 2 { sparse(8) } else { dense(8) });
        let segs = gen_pred(&head, 0xD1, &table, |s| [1, 3, 4].contains(&s).then(|| PredPlan { anchor: s == 4, cols: pred_cols(5, s) }));
        let mode2 = Clip { head, skel: None, segs };
        let mut clip = mode2.clone();
        for s in [1, 4] {
            clip.segs[s] = clip.segs[s].clone().into_prefix();
        }
        assert_eq!(clip.segs.iter().map(|s| s.mode).collect::<Vec<_>>(), vec![0, 3, 1, 2, 3]);
        assert_eq!(clip.frames(), mode2.frames(), "the same frames as with mode 2 for the mode-3 segments");
        b.valid(
            "v-pfx-mixed",
            "a dense, a prefix-coded (mode 3), a sparse, a rANS-coded (mode 2) and an anchored prefix-coded segment, F = 1: every mode in one file; P2 of a predictive segment's first row is the pose the segment before left",
            &["R-SEG-3", "R-PRED-5", "R-SEG-10", "R-SEG-12", "R-SEG-6", "R-PFX-1", "R-PFX-4"],
            &clip,
        );
    }
    for padding in [0usize, 7] {
        let (name, what) = if padding == 0 {
            ("v-pfx-no-padding", "whose last code ends exactly on a byte boundary: no padding bit, the stream ends there")
        } else {
            ("v-pfx-padding-7", "whose last code ends one bit into its last byte: 7 padding bits, all 0")
        };
        b.valid(name, &format!("a prefix-coded segment (3 columns, 12 rows) {what}"), &["R-PFX-4", "R-PFX-3"], &padded(padding));
    }
    {
        // -0.0 in the pose and an anchor, and a segment whose every model is 0 (no
        // stream at all): p + 0 * s is +0.0 in a predicted column.
        let mut head = Head::new(0, 8, 7, 6, vec![0, 1, 2, 3, 4], 1, 3, vec![-0.0, -0.0, -0.0, -0.0, 1.5, -0.0]);
        head.minor = 4;
        let seg0 = Seg::prefix(
            1,
            3,
            None,
            Pred {
                cols: vec![[0, 0, 0], [255, 1, 0], [128, 2, 0], [7, 0, 5]],
                floats: vec![-0.0; 3],
                q: vec![0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, -1],
                stream: None,
            },
        );
        let seg1 = Seg::prefix(
            4,
            3,
            Some(vec![-0.0; 5]),
            Pred { cols: vec![[0, 2, 0], [1, 1, 0], [254, 0, 0], [128, 2, 0]], floats: vec![-0.0; 3], q: vec![0; 12], stream: None },
        );
        let clip = Clip { head, skel: None, segs: vec![seg0, seg1] };
        assert_eq!(clip.segs[1].stream(), Vec::<u8>::new(), "every model 0: no stream");
        assert_eq!(out_bits(&clip, 1, 1), 0, "a model-0 column turns -0.0 into +0.0");
        assert_eq!(out_bits(&clip, 4, 3), 0, "after the -0.0 anchor too");
        assert_eq!(out_bits(&clip, 6, 0), 0x8000_0000, "a float column adding -0.0 keeps -0.0");
        b.valid(
            "v-pfx-models-0",
            "a prefix-coded segment whose every model is 0 (S = 0: the payload ends after the float block), anchored with -0.0, after one with a single coded column: predicted columns compute p + 0 * s = +0.0, a float column adding -0.0 keeps -0.0",
            &["R-PFX-1", "R-PRED-5", "R-DEC-1", "R-SEG-6"],
            &clip,
        );
    }
    {
        // 600 rows of mostly zeros: long runs of 16, a decoder that goes through the
        // rows a second time (spec 7.2) holds a pending run per column for a long time.
        let head = pfx_head(601, 2, vec![1, 0], 0, 600, 0xD4);
        let cols = vec![[96, 2, 9], [104, 2, 140]];
        let mut clip = Clip { head, skel: None, segs: Vec::new() };
        let mut rng = Rng::new(0xD5);
        let seg = pred_segment(&clip, 0, &mut rng, &PredPlan { anchor: false, cols }, &mut |rng, _, _| match rng.below(40) {
            0 => 1,
            1 => -1,
            _ => 0,
        });
        clip.segs.push(seg.into_prefix());
        assert!(reads(&clip.segs[0]).iter().filter(|x| x.s == 74).count() > 20);
        b.valid(
            "v-pfx-long",
            "one prefix-coded segment of 600 rows with slope predictors and residuals mostly 0: long runs (many runs of 16) in both columns, values that integrate the residuals twice",
            &["R-PRED-5", "R-PFX-2", "R-DEC-2", "R-HEAD-9"],
            &clip,
        );
    }
}
