//! The valid predictive vectors (mode 2, SIB 1.1, spec 5.3): predictors, models,
//! rANS states, steps, float columns, anchors and mixed-mode files, with checks that
//! they tell a conforming decoder from the [`Decoder`]
//! mistakes.

use crate::builder::Builder;
use crate::clips::{base_pred, dense, gen_pred, gen_segments, pred_cols, pred_head, pred_segment, pred_three_columns, small_q, sparse, PredPlan, MODEL_PICKS};
use crate::rans;
use crate::rng::Rng;
use crate::writer::{Clip, Decoder, Head, Pred, Seg};

/// Value `dof` of frame `frame` of a clip's expected output, as bits.
pub(crate) fn out_bits(clip: &Clip, frame: usize, dof: usize) -> u32 {
    clip.frames().expect("finite")[frame * clip.head.src as usize + dof].to_bits()
}

pub(crate) fn valid_predictive(b: &mut Builder) {
    {
        let clip = base_pred();
        let all: Vec<[u8; 3]> = clip.segs.iter().flat_map(|s| s.pred().cols.clone()).collect();
        assert!((0..3).all(|p| all.iter().any(|c| c[1] == p)), "every predictor");
        assert!(all.iter().any(|c| c[2] == 0) && all.iter().filter(|c| c[2] != 0).map(|c| c[2]).collect::<std::collections::BTreeSet<_>>().len() >= 5);
        assert!(clip.segs.iter().all(|s| s.pred().cols.iter().filter(|c| c[2] != 0).count() >= 4), "every segment uses every state");
        assert!(
            clip.segs[0].pred().cols.iter().enumerate().any(|(j, c)| c[2] != 0 && rans::states(&clip.segs[0].pred().cols)[j] != j % 4),
            "rank is not j mod 4"
        );
        b.valid(
            "v-pred-basic",
            "three predictive segments (version 1.1): 7 predicted columns in shuffled order, one DOF uncoded, all three predictors, models 0, 1, 17, 33, 64, 120, 200 and 240, model-0 columns between coded ones (so a column's rANS state, its rank among the coded columns mod 4, is not j mod 4), all four states, direct residuals and short escapes",
            &["R-SEG-3", "R-PRED-1", "R-PRED-2", "R-PRED-3", "R-PRED-4", "R-PRED-5", "R-PRED-6", "R-PRED-8", "R-DEC-1", "R-STREAM-1"],
            &clip,
        );
        let mut c0 = clip.clone();
        c0.head.minor = 0;
        b.valid(
            "v-pred-minor-0",
            "the predictive segments of v-pred-basic in a file that declares version 1.0 (an encoder SHOULD write 1.1): a 1.1 reader decodes it",
            &["R-VER-1", "R-SEG-3", "R-PRED-5"],
            &c0,
        );
    }
    {
        // Every escape class (L = 4..=23) with both signs, raw values of at most 16
        // bits (one uniform read) and of 17..23 bits (two reads), the largest |q|.
        let mut esc: Vec<i32> = vec![15, -15, 1 << 16, -(1 << 16), (1 << 24) - 1];
        for l in 4..=23u32 {
            esc.push((1 << l) + (0x2D_5A5A & ((1 << l) - 1)));
            esc.push(-((1i32 << (l + 1)) - 1));
        }
        let head = pred_head(19, 6, (0..6).collect(), 0, 6, 0xA1);
        let cols = vec![[0, 0, 1], [40, 1, 16], [90, 2, 100], [128, 0, 161], [200, 1, 240], [255, 2, 225]];
        let mut clip = Clip { head: head.clone(), skel: None, segs: Vec::new() };
        let mut rng = Rng::new(53);
        let mut k = 0usize;
        for s in 0..head.segment_count() {
            let plan = PredPlan { anchor: false, cols: cols.clone() };
            let seg = pred_segment(&clip, s, &mut rng, &plan, &mut |rng, _, _| {
                k += 1;
                if k % 2 == 0 && k / 2 <= esc.len() {
                    esc[k / 2 - 1]
                } else {
                    small_q(rng)
                }
            });
            clip.segs.push(seg);
        }
        let used: Vec<i32> = clip.segs.iter().flat_map(|s| s.pred().q.clone()).collect();
        assert!(esc.iter().all(|q| used.contains(q)), "every escape residual is coded");
        for l in 4..=23u32 {
            for sign in [1i64, -1] {
                assert!(used.iter().any(|&q| q as i64 * sign > 0 && q.unsigned_abs().ilog2() == l), "escape class {l} sign {sign}");
            }
        }
        b.valid(
            "v-pred-escapes",
            "residuals of every escape class (|q| from 16 to 2^24 - 1, both signs): raw values of up to 16 bits (one uniform read) and of 17 to 23 bits (two reads, low 16 bits first), |q| = 2^16, steps of codes 0 to 255",
            &["R-PRED-3", "R-PRED-5", "R-PRED-6", "R-PRED-8", "R-DEC-1"],
            &clip,
        );
    }
    for after_raw in [false, true] {
        // A state exactly 2^16 at a renormalisation check early in the stream, after a
        // symbol or after an escape's raw bits: spec 5.3.5 shifts a word in only while
        // x < 2^16, and a decoder that also does at 2^16 (an easy off-by-one) reads
        // the rest of the stream out of step. Such states are rare (about one residual
        // draw in a thousand holds one), so draws are searched, from a fixed seed, for
        // the first with one in the first half of the rows. For the raw case half the
        // residuals are escapes and half are 0: the state after a raw read is 2^16 only
        // when the encoder met it there, which is after it coded a 0 of the same state.
        // (Model 1 for the symbol case; for the raw case model 30, whose q = 0 takes
        // 32664 of 2^15, where such states come about four times as often.)
        let model = if after_raw { 30 } else { 1 };
        let (rows, cols) = (64usize, vec![[128, 0, model], [120, 1, model], [136, 2, model], [128, 0, model]]);
        let mut rng = Rng::new(0x216 + after_raw as u64);
        let draw = |rng: &mut Rng| match (after_raw, rng.chance(50)) {
            (false, _) => small_q(rng),
            (true, true) => 0,
            (true, false) => (16 + rng.below(4000) as i32) * if rng.chance(50) { -1 } else { 1 },
        };
        let q = (0..100_000)
            .map(|_| (0..rows * cols.len()).map(|_| draw(&mut rng)).collect::<Vec<i32>>())
            .find(|q| {
                let stream = rans::encode(&cols, rows, q);
                let (back, at_low) = rans::decode_traced(&cols, rows, &stream, rans::Renorm::Spec).expect("the generator's stream decodes");
                assert_eq!(&back, q);
                at_low.iter().any(|a| a.row < rows / 2 && a.after_raw == after_raw)
                    && rans::decode_traced(&cols, rows, &stream, rans::Renorm::AtLow).map_or(true, |(b, _)| b != *q)
            })
            .expect("a draw with a state at 2^16 within 100000 tries");
        let mut head = Head::new(0, 8, rows as u32 + 1, 4, vec![0, 1, 2, 3], 0, rows as u16, vec![0.5, -1.0, 2.0, 0.0]);
        head.minor = 1;
        let seg = Seg::predictive(1, rows as u16, None, Pred { cols, floats: vec![], q, stream: None });
        let (name, what) = if after_raw {
            ("v-pred-state-at-2-16-raw", "after an escape's raw bits (residuals 0 and escapes)")
        } else {
            ("v-pred-state-at-2-16", "after a symbol")
        };
        b.valid(
            name,
            &format!("a rANS state exactly 2^16 {what} in the first half of the stream (four columns of model {model}, 64 rows): no word is shifted in there, since renormalisation is while x < 2^16; a decoder that shifts at x <= 2^16 reads the rest of the stream out of step"),
            &["R-PRED-7", "R-PRED-8"],
            &Clip { head, skel: None, segs: vec![seg] },
        );
    }
    {
        let mut head = pred_head(21, 7, vec![6, 1, 4, 0, 2, 5, 3], 2, 10, 0xA2);
        head.bits = 1;
        let segs = gen_pred(&head, 54, &[], |s| Some(PredPlan { anchor: s == 1, cols: pred_cols(5, s + 2) }));
        b.valid(
            "v-pred-fdf",
            "F = 2 float columns in predictive segments (the float block, row by row, then the stream), the second segment anchored; b = 1 (index_bits does not matter in mode 2)",
            &["R-SEG-8", "R-PRED-2", "R-PRED-5", "R-SEG-6", "R-SEG-4"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = pred_head(9, 4, vec![3, 0, 1], 3, 4, 0xA3);
        let segs = gen_pred(&head, 55, &[], |_| Some(PredPlan { anchor: false, cols: vec![] }));
        b.valid(
            "v-pred-fdf-all",
            "F = m = 3: predictive segments with no predicted column (no column block, no stream), only the float block",
            &["R-PRED-2", "R-PRED-4", "R-SEG-8"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = pred_head(6, 3, vec![], 0, 2, 0xA4);
        let segs = gen_pred(&head, 56, &[], |_| Some(PredPlan { anchor: false, cols: vec![] }));
        b.valid(
            "v-pred-mask-none",
            "m = 0: predictive segments of exactly 12 bytes; every frame is the initial pose",
            &["R-PRED-2", "R-PRED-4", "R-HEAD-7"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let clip = pred_three_columns();
        b.valid(
            "v-pred-unused-states",
            "three predicted columns, the third of model 0: two columns code residuals (states 0 and 1), states 2 and 3 belong to no column; both are written as 2^16 and end there",
            &["R-PRED-6", "R-PRED-8"],
            &clip,
        );
    }
    {
        // -0.0 in the pose: a predicted column computes p + q * s even with model 0,
        // and p + (+0.0) is +0.0; a float column adding -0.0 keeps -0.0.
        let head = {
            let mut h = Head::new(0, 8, 7, 6, vec![0, 1, 2, 3, 4], 1, 3, vec![-0.0, -0.0, -0.0, -0.0, 1.5, -0.0]);
            h.minor = 1;
            h
        };
        let zero_floats = |rows: usize| vec![-0.0f32; rows];
        let seg0 = Seg::predictive(
            1,
            3,
            None,
            Pred {
                cols: vec![[0, 0, 0], [255, 1, 0], [128, 2, 0], [7, 0, 5]],
                floats: zero_floats(3),
                q: vec![0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, -1],
                stream: None,
            },
        );
        let seg1 = Seg::predictive(
            4,
            3,
            Some(vec![-0.0; 5]),
            Pred { cols: vec![[0, 2, 0], [1, 1, 0], [254, 0, 0], [128, 2, 0]], floats: zero_floats(3), q: vec![0; 12], stream: None },
        );
        let clip = Clip { head, skel: None, segs: vec![seg0, seg1] };
        assert_eq!(clip.segs[1].stream(), Vec::<u8>::new(), "all models 0: no stream");
        assert_eq!(out_bits(&clip, 1, 0), 0x8000_0000, "a float column adding -0.0 keeps -0.0");
        assert_eq!(out_bits(&clip, 1, 1), 0, "a model-0 column turns -0.0 into +0.0");
        assert_eq!(out_bits(&clip, 4, 3), 0, "after the -0.0 anchor too");
        assert_eq!(out_bits(&clip, 6, 5), 0x8000_0000, "the uncoded DOF keeps -0.0");
        b.valid(
            "v-pred-signed-zero",
            "-0.0 in the pose and an anchor: predicted columns (model 0, every predictor) compute p + 0 * s = +0.0, a float column adding -0.0 keeps -0.0, an uncoded DOF keeps -0.0; the second segment has no stream at all",
            &["R-PRED-4", "R-PRED-5", "R-DEC-1", "R-SEG-6"],
            &clip,
        );
    }
    {
        // Step codes at both ends and around the binades: row 0 adds 1 * s (the step
        // itself), row 1 (2^24 - 1) * s (rounded), row 2 -(2^23 + 1) * s.
        let codes: [u8; 8] = [0, 1, 7, 8, 127, 128, 248, 255];
        assert_eq!(rans::step(0), 2f32.powi(-16));
        assert_eq!(rans::step(128), 1.0);
        assert_eq!(rans::step(255), f32::from_bits(0x3FEA_C0C7) * 32768.0);
        let mut head = Head::new(0, 8, 4, 8, (0..8).collect(), 0, 3, vec![0.0; 8]);
        head.minor = 1;
        let cols: Vec<[u8; 3]> = codes.iter().zip([1u8, 50, 100, 150, 200, 240, 17, 33]).map(|(&c, m)| [c, 0, m]).collect();
        let q: Vec<i32> = [1, (1 << 24) - 1, -((1 << 23) + 1)].iter().flat_map(|&v| [v; 8]).collect();
        let inexact = codes.iter().filter(|&&c| ((((1 << 24) - 1) as f32 * rans::step(c)) as f64) != ((1 << 24) - 1) as f64 * rans::step(c) as f64).count();
        assert!(inexact >= 4, "q * s must round for several steps");
        let clip = Clip { head, skel: None, segs: vec![Seg::predictive(1, 3, None, Pred { cols, floats: vec![], q, stream: None })] };
        for (j, &c) in codes.iter().enumerate() {
            assert_eq!(out_bits(&clip, 1, j), rans::step(c).to_bits(), "frame 1 shows step({c})");
        }
        b.valid(
            "v-pred-step-extremes",
            "step codes 0 (2^-16), 1, 7, 8, 127, 128 (1.0), 248 and 255 (1.917 * 2^15): frame 1 holds the steps themselves, then (2^24 - 1) * s and -(2^23 + 1) * s, products that round in binary32",
            &["R-PRED-3", "R-PRED-5", "R-DEC-1"],
            &clip,
        );
    }
    {
        let mut head = Head::new(0, 8, 11, 4, vec![0, 1, 2, 3], 0, 10, vec![1.0 + 2f32.powi(-20), 1000.1, -3.3, 12345.678]);
        head.minor = 1;
        let cols = vec![[77, 2, 40], [201, 1, 100], [13, 2, 200], [150, 2, 120]];
        // The first seed whose content tells both mistaken decoders apart from a
        // conforming one (most do; the search keeps the vector discriminating).
        let clip = (57..1000u64)
            .map(|seed| {
                let mut clip = Clip { head: head.clone(), skel: None, segs: Vec::new() };
                let mut rng = Rng::new(seed);
                let seg = pred_segment(&clip, 0, &mut rng, &PredPlan { anchor: false, cols: cols.clone() }, &mut |rng, r, j| {
                    if (r + j) % 3 == 0 {
                        (rng.below(1 << 22) as i32) - (1 << 21)
                    } else {
                        small_q(rng)
                    }
                });
                clip.segs.push(seg);
                clip
            })
            .find(|clip| {
                let exact = clip.frames().expect("finite");
                clip.frames_as(Decoder::Fused).expect("finite") != exact && clip.frames_as(Decoder::Reassociates).expect("finite") != exact
            })
            .expect("a seed whose frames show the rounding of every operation");
        b.valid(
            "v-pred-rounding",
            "predictions and p + q * s whose binary32 rounding shows: a decoder using a fused multiply-add, or computing the slope as (P1 + P1) - P2, gives other frames",
            &["R-PRED-5", "R-DEC-1"],
            &clip,
        );
    }
    {
        let head = pred_head(33, 6, vec![2, 0, 1, 5, 3, 4], 1, 8, 0xA5);
        let table = gen_segments(&head, 58, |s| if s == 1 { sparse(8) } else { dense(8) });
        let segs = gen_pred(&head, 59, &table, |s| (s >= 2).then(|| PredPlan { anchor: s == 3, cols: pred_cols(5, s) }));
        b.valid(
            "v-pred-mixed",
            "a dense, a sparse, then two predictive segments (the last anchored): P2 of the first predictive row is the pose the table modes left",
            &["R-SEG-3", "R-PRED-5", "R-SEG-10", "R-SEG-12", "R-SEG-6"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = pred_head(33, 5, vec![4, 3, 2, 1, 0], 0, 8, 0xA6);
        let table = gen_segments(&head, 60, |_| dense(10));
        let slopes = |s: usize| (0..5).map(|j| [(100 + 5 * j + s) as u8, if j % 2 == 0 { 2 } else { 1 }, MODEL_PICKS[(j + s) % 9].max(1)]).collect();
        let segs = gen_pred(&head, 61, &table, |s| (s != 2).then(|| PredPlan { anchor: false, cols: slopes(s) }));
        let clip = Clip { head, skel: None, segs };
        assert_ne!(clip.frames_as(Decoder::CarriesP2).expect("finite"), clip.frames().expect("finite"), "keeping P2 across segments must show");
        b.valid(
            "v-pred-p2-reset",
            "predictive, predictive, dense, predictive segments with slope predictors and no anchors: P2 = P1 at every segment's first row, so a decoder that keeps P2 from the previous segment gives other frames",
            &["R-PRED-5", "R-SEG-3", "R-SEG-10"],
            &clip,
        );
    }
    {
        let head = pred_head(25, 5, vec![0, 1, 2, 3, 4], 0, 6, 0xA7);
        let segs = gen_pred(&head, 62, &[], |s| Some(PredPlan { anchor: s % 2 == 1, cols: if s == 2 { vec![[128, 2, 0]; 5] } else { pred_cols(5, s + 3) } }));
        b.valid(
            "v-pred-anchor",
            "predictive segments 1 and 3 anchored with the pose a decoder holds there (P2 = P1 = the anchor at their first row); segment 2 has only model-0 columns and no stream",
            &["R-SEG-4", "R-SEG-6", "R-PRED-4", "R-PRED-5"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = pred_head(601, 2, vec![1, 0], 0, 600, 0xA8);
        let cols = vec![[96, 2, 9], [104, 2, 130]];
        let mut clip = Clip { head, skel: None, segs: Vec::new() };
        let mut rng = Rng::new(63);
        let seg = pred_segment(&clip, 0, &mut rng, &PredPlan { anchor: false, cols }, &mut |rng, _, _| match rng.below(10) {
            0 => 1,
            1 => -1,
            _ => 0,
        });
        clip.segs.push(seg);
        b.valid(
            "v-pred-long-slope",
            "one predictive segment of 600 rows with slope predictors: values integrate residuals twice (the reference decoder's overflow proof does not reach past 512 rows)",
            &["R-PRED-5", "R-DEC-2", "R-HEAD-9"],
            &clip,
        );
    }
}
