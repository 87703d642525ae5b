//! SIB 1.1 predictive segments (mode 2, spec 5.3): the encoder meets its bounds, the
//! file decodes bit-exactly, through every reader and in any streaming split, to the
//! reconstruction of spec 5.3.2 written out in this file (and so does the encoder's
//! own), sizes follow the layout, and the entropy coder round-trips.

use proptest::prelude::*;
use sibap::format::{self, CodingMode, FileHeader, Profile};
use sibap::predictive::{decode_residuals, encode_residuals, symbol_of, ColumnCoding, Predictor, ResidualCoder, MODEL_COUNT, STREAM_HEAD};
use sibap::FrameRate;
use sibap::{decode, DecoderOptions, ErrorCode, Event, Segment, SegmentBody, SibFile, StreamDecoder};
use sibap_encoder::predictive::{encode_predictive, PredictiveOptions, StepAllocation, StepWeights, DEFAULT_DEF_CM};
use sibap_encoder::{encode, EncodeOptions, Goal};

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn streamed(bytes: &[u8], piece: usize) -> Vec<f32> {
    let mut dec = StreamDecoder::new(DecoderOptions::default());
    let mut frames = Vec::new();
    for chunk in bytes.chunks(piece) {
        dec.feed(chunk, &mut |ev| {
            if let Event::Frame { values, .. } = ev {
                frames.extend_from_slice(values)
            }
        })
        .unwrap();
    }
    dec.finish().unwrap();
    frames
}

/// Spec 5.3.1 on its own: `step(k) = MANT[k & 7] * 2^((k >> 3) - 16)`, the mantissas
/// copied from the spec's table (the power of two is exact in f64 and in f32).
fn spec_step(code: u8) -> f32 {
    const MANT: [u32; 8] = [0x3F80_0000, 0x3F8B_95C2, 0x3F98_37F0, 0x3FA5_FED7, 0x3FB5_04F3, 0x3FC5_672A, 0x3FD7_44FD, 0x3FEA_C0C7];
    f32::from_bits(MANT[(code & 7) as usize]) * 2f64.powi(i32::from(code >> 3) - 16) as f32
}

/// The frames of a file of predictive segments rebuilt from its model by spec 7.1 and
/// 5.3.2 alone, written here without any crate code (the readers and the encoder
/// share `Predictor::predict` and `apply_row`, so they cannot check each other):
/// anchors set the pose; per row, float columns add their difference, and predicted
/// column `j` (source DOF `k`) sets `P[k] := p + q * step` with `p` from `P1 = P[k]`
/// and `P2`, the value before the previous row of the segment (`P2 = P1` at its
/// first row). Every operation is one binary32 operation (Rust never fuses them).
fn spec_reconstruction(file: &SibFile) -> Vec<f32> {
    let h = &file.header;
    let col: Vec<usize> = h.column_order.iter().map(|&k| k as usize).collect();
    let (m, f) = (col.len(), h.fdf as usize);
    let c = m - f;
    let mut pose = h.initial_pose.clone();
    let mut out = pose.clone();
    for s in &file.segments {
        let SegmentBody::Predictive { columns, floats, residuals, .. } = &s.body else { panic!("predictive segments only") };
        let r = s.rows as usize;
        assert_eq!((columns.len(), floats.len(), residuals.len()), (c, r * f, r * c), "segment shapes");
        if let Some(anchor) = &s.anchor {
            for j in 0..m {
                pose[col[j]] = anchor[j];
            }
        }
        let mut p2: Vec<f32> = (f..m).map(|j| pose[col[j]]).collect();
        for row in 0..r {
            for j in 0..f {
                pose[col[j]] += floats[row * f + j];
            }
            for (i, cc) in columns.iter().enumerate() {
                let k = col[f + i];
                let p1 = pose[k];
                let p = match cc.predictor as u8 {
                    0 => p1,
                    1 => p1 + (p1 - p2[i]) * 0.5,
                    2 => p1 + (p1 - p2[i]),
                    other => panic!("predictor {other}"),
                };
                let q = residuals[row * c + i];
                assert!(q.unsigned_abs() < 1 << 24, "residual {q}");
                pose[k] = p + q as f32 * spec_step(cc.step_code);
                p2[i] = p1;
            }
            out.extend_from_slice(&pose);
        }
    }
    out
}

/// The encoder's file: its model is its bytes, its reconstruction (what the bound was
/// measured on) is the spec's, and every reader gives the spec's reconstruction.
fn check_encoded(out: &sibap_encoder::Encoded) {
    assert_eq!(out.file.write().unwrap(), out.bytes, "the model is the file");
    let want = spec_reconstruction(&out.file);
    assert_eq!(want.len(), out.file.header.frame_count as usize * out.file.header.source_dofs as usize);
    assert_eq!(bits(&out.decoded), bits(&want), "the encoder's reconstruction differs from spec 5.3.2's");
    check_decodes(&out.bytes, &want);
}

/// Every reader gives `want`, bit for bit.
fn check_decodes(bytes: &[u8], want: &[f32]) {
    let whole = decode(bytes, DecoderOptions::default()).unwrap();
    assert_eq!(bits(&whole.frames), bits(want), "nom decoder");
    let model = SibFile::read(bytes, &Default::default()).unwrap();
    assert_eq!(bits(&model.frames()), bits(want), "binrw model");
    assert_eq!(model.write().unwrap(), bytes, "the canonical writer reproduces the file");
    for piece in [1, 7, 64, 4096] {
        assert_eq!(bits(&streamed(bytes, piece)), bits(want), "streaming in pieces of {piece}");
    }
}

/// The file size from spec 5.3's layout, with each stream's length `S` read off the
/// canonical stream of the segment's residuals.
fn size_from_layout(file: &SibFile) -> usize {
    let h = &file.header;
    let (m, f) = (h.coded_dofs(), h.fdf as usize);
    let skel = file.skeleton.as_ref().map_or(0, |(s, l)| 12 + sibap::skel::write_skel(s, l).unwrap().len());
    let src = h.source_dofs as usize;
    // Spec 4: 4M bytes of initial pose, or with POSE_MASKED (R-HEAD-15) a pose mask
    // and the values that are not +0.0.
    let pose = if h.pose_masked { src.div_ceil(8) + 4 * h.initial_pose.iter().filter(|v| v.to_bits() != 0).count() } else { 4 * src };
    // Spec 4: `column_order` is 2m bytes, none with COLUMNS_SORTED (R-HEAD-16).
    let order = if h.columns_sorted { 0 } else { 2 * m };
    let mut size = format::FILE_CONSTANT + src.div_ceil(8) + order + pose + skel;
    for s in &file.segments {
        let SegmentBody::Predictive { columns, residuals, .. } = &s.body else { panic!("predictive only") };
        let stream = encode_residuals(columns, s.rows as usize, residuals).unwrap().len();
        assert!(stream == 0 || (stream >= STREAM_HEAD && (stream - STREAM_HEAD) % 2 == 0));
        let a = s.anchor.is_some() as usize;
        size += 12 + 12 + 4 * m * a + 3 * (m - f) + 4 * s.rows as usize * f + stream;
    }
    size
}

#[test]
fn demo_walk_meets_the_default_bound_and_decodes_everywhere() {
    let motion = sibap_motion::demo::walk();
    let out = encode_predictive(&motion, &PredictiveOptions::default()).unwrap();
    // Mode 2 says 1.1, or with a compact layout 1.2 (masked pose) or 1.3 (sorted
    // columns). The demo walk has 40-odd coded DOFs: sorting them saves enough.
    let h = &out.file.header;
    let layout = sibap_encoder::predictive_head_layout(h.source_dofs as usize, &h.initial_pose, h.coded_dofs());
    assert_eq!((h.pose_masked, h.columns_sorted), (layout.pose_masked, layout.columns_sorted), "the layout is the one that saves enough");
    assert!(h.columns_sorted && h.column_order_is_sorted());
    assert_eq!(h.version_minor, 3, "a file with sorted columns says 1.3");
    assert!(out.file.segments.iter().all(|s| s.mode() == CodingMode::Predictive));
    let def = out.report.def_cm.expect("the demo skeleton is in cm");
    assert!(def <= DEFAULT_DEF_CM, "DEF {def} cm over the default bound");
    assert!(def > 0.5 * DEFAULT_DEF_CM, "the step search should use most of the bound, DEF {def}");
    check_encoded(&out);
    assert_eq!(out.bytes.len(), size_from_layout(&out.file));
    // A v1 encoding of the same motion stays a 1.0 file, or 1.2 with a masked pose.
    let v1 = encode(&motion, &EncodeOptions::fixed(0, 120, 0.1)).unwrap();
    // The v1.0 encoder never masks: its files are for every SIB decoder.
    assert_eq!((v1.file.header.version_minor, v1.file.header.pose_masked), (0, false));
}

/// The bits spec 5.4.4 spends on one column of residuals: each nonzero residual's
/// code and escape bits, each run of zeros as runs of 16 and the binary digits of the
/// rest, with the code lengths of spec 5.4.3.
fn prefix_column_bits(model: u8, residuals: impl Iterator<Item = i32>) -> usize {
    let len = &sibap::prefix::CODE_LENGTHS[model as usize - 1];
    let zeros_bits = |n: usize| {
        let digits: usize = [(8, 73), (4, 72), (2, 71), (1, 0)].iter().filter(|(d, _)| (n % 16) & d != 0).map(|&(_, s)| len[s] as usize).sum();
        n / 16 * len[74] as usize + digits
    };
    let (mut bits, mut zeros) = (0, 0);
    for q in residuals {
        if q == 0 {
            zeros += 1;
            continue;
        }
        bits += zeros_bits(zeros);
        zeros = 0;
        let (s, raw_bits, _) = symbol_of(q);
        bits += len[s] as usize + raw_bits as usize;
    }
    bits + zeros_bits(zeros)
}

/// `--prefix-codes` (mode 3, SIB 1.4) codes the same residuals as mode 2: the same
/// frames bit for bit in every reader, a file that says 1.4, and a size that is spec
/// 5.4's layout with `S = ceil(bits / 8)` counted from the code lengths.
#[test]
fn prefix_codes_give_mode_2s_frames_in_a_file_of_the_spec_size() {
    let motion = sibap_motion::demo::walk();
    for nd in [480, 37] {
        let base = PredictiveOptions { segment_frames: nd, anchor_every: Some(2), ..PredictiveOptions::default() };
        let rans = encode_predictive(&motion, &base).unwrap();
        let prefix = encode_predictive(&motion, &PredictiveOptions { coder: ResidualCoder::Prefix, ..base.clone() }).unwrap();
        assert_eq!(prefix.file.header.version_minor, 4, "a file with mode-3 segments says 1.4");
        assert!(prefix.file.segments.iter().all(|s| s.mode() == CodingMode::PredictivePrefix));
        assert_eq!(rans.file.segments.len(), prefix.file.segments.len());
        for (a, b) in rans.file.segments.iter().zip(&prefix.file.segments) {
            let (SegmentBody::Predictive { columns: ca, residuals: ra, .. }, SegmentBody::Predictive { columns: cb, residuals: rb, .. }) = (&a.body, &b.body)
            else {
                panic!("predictive segments")
            };
            assert!(ca == cb && ra == rb && a.anchor == b.anchor, "the same columns, residuals and anchors");
        }
        assert_eq!(bits(&prefix.decoded), bits(&rans.decoded), "mode 3 decodes to mode 2's frames");
        check_encoded(&prefix);
        // The size: mode 2's layout with each stream replaced by the prefix stream.
        let h = &prefix.file.header;
        let stream_bytes = |file: &SibFile, prefix_coded: bool| -> usize {
            file.segments
                .iter()
                .map(|s| {
                    let SegmentBody::Predictive { columns, residuals, .. } = &s.body else { unreachable!() };
                    if prefix_coded {
                        let c = columns.len();
                        let bits: usize = (0..c)
                            .filter(|&j| columns[j].model != 0)
                            .map(|j| prefix_column_bits(columns[j].model, residuals.iter().skip(j).step_by(c).copied()))
                            .sum();
                        bits.div_ceil(8)
                    } else {
                        encode_residuals(columns, s.rows as usize, residuals).unwrap().len()
                    }
                })
                .sum()
        };
        let want = size_from_layout(&prefix.file) - stream_bytes(&prefix.file, false) + stream_bytes(&prefix.file, true);
        assert_eq!(prefix.bytes.len(), want, "n_d {nd}: the file is spec 5.4's size");
        let report = sibap::validator::validate(&prefix.bytes);
        assert!(report.valid && report.warnings == 0, "{}", report.to_text("prefix"));
        assert!(h.coded_dofs() > 0);
    }
}

#[test]
fn tighter_bounds_give_larger_files_and_are_met() {
    let motion = sibap_motion::demo::walk_frames(300);
    let mut last = 0;
    for bound in [4.0, 1.0, 0.25] {
        let out = encode_predictive(&motion, &PredictiveOptions { goal: Some(Goal::MaxErrorCm(bound)), ..Default::default() }).unwrap();
        let max = out.report.max_error_cm.unwrap();
        assert!(max <= bound, "max error {max} over {bound}");
        assert!(out.bytes.len() > last, "bound {bound}: {} bytes, not more than {last}", out.bytes.len());
        last = out.bytes.len();
        check_encoded(&out);
    }
}

/// DEF-weighted steps (the default) against the largest-lever-arm steps of the first
/// SIB 1.1 encoder: both meet the same DEF bound and decode everywhere; on the demo
/// walk the DEF-weighted file is at least 10 % smaller, and each column's step follows
/// its weight (`step_j * w_j` equal to within the 2^(1/8) step-code grid).
#[test]
fn def_weighted_steps_are_smaller_at_the_same_bound() {
    let motion = sibap_motion::demo::walk_frames(400);
    let goal = Some(Goal::MaxDefCm(DEFAULT_DEF_CM));
    let def = encode_predictive(&motion, &PredictiveOptions { goal, ..Default::default() }).unwrap();
    let lever = encode_predictive(&motion, &PredictiveOptions { goal, step_weights: StepWeights::LeverArm, ..Default::default() }).unwrap();
    for out in [&def, &lever] {
        assert!(out.report.def_cm.unwrap() <= DEFAULT_DEF_CM);
        check_encoded(out);
    }
    let ratio = def.bytes.len() as f64 / lever.bytes.len() as f64;
    assert!(ratio < 0.90, "DEF-weighted {} bytes, lever-weighted {} bytes: ratio {ratio:.3}", def.bytes.len(), lever.bytes.len());

    // The steps of the first segment: step_j = step(code_j) within 2^(1/16) of g / w_j.
    // Generic profile: source DOF k is motion column k.
    let order: Vec<usize> = def.file.header.column_order.iter().map(|&k| k as usize).collect();
    let SegmentBody::Predictive { columns, .. } = &def.file.segments[0].body else { panic!("predictive") };
    let g = def.params.global_step.unwrap();
    let frames: Vec<usize> = (0..32).map(|i| i * 399 / 31).collect();
    let w = sibap_motion::kinematics::dof_def_weights(&motion, &order, &frames).expect("the demo walk has a skeleton to weigh");
    for (j, col) in columns.iter().enumerate() {
        if w[j] < 1e-3 {
            continue;
        }
        let ratio = sibap::predictive::step_of_code(col.step_code) as f64 * w[j] / g;
        assert!((ratio.log2()).abs() <= 1.0 / 16.0 + 1e-9, "column {j}: step x weight / g = {ratio}");
    }
}

/// Under a max-error bound the default weights are the lever arms (the worst joint
/// is what the bound measures): the same bytes as asking for them.
#[test]
fn max_error_goals_weigh_steps_by_lever_arm() {
    let motion = sibap_motion::demo::walk_frames(200);
    let goal = Some(Goal::MaxErrorCm(0.5));
    let auto = encode_predictive(&motion, &PredictiveOptions { goal, ..Default::default() }).unwrap();
    let lever = encode_predictive(&motion, &PredictiveOptions { goal, step_weights: StepWeights::LeverArm, ..Default::default() }).unwrap();
    let def = encode_predictive(&motion, &PredictiveOptions { goal, step_weights: StepWeights::Def, ..Default::default() }).unwrap();
    assert_eq!(auto.bytes, lever.bytes);
    assert_ne!(auto.bytes, def.bytes, "the two weightings give different files");
    assert!(def.report.max_error_cm.unwrap() <= 0.5);
}

/// A column whose residuals would all be 0 (a DOF moving far less than its step) is
/// left out of `column_order`: it decodes as an uncoded DOF, at its initial value,
/// which is what the all-zero column decoded to. Frames are the encoder's; the file
/// is smaller by the column's `column_order` entry and parameters.
#[test]
fn all_zero_columns_are_left_uncoded() {
    let mut motion = sibap_motion::demo::walk_frames(120);
    let md = motion.dof_count();
    // Column 5 wobbles by 1e-4 (above the static threshold, far below any step).
    let x0 = motion.values[5];
    for i in 0..motion.frame_count() {
        motion.values[i * md + 5] = x0 + if i % 2 == 1 { 1e-4 } else { 0.0 };
    }
    // Column 6 does the same from -0.0: coded, its all-zero residuals give +0.0 after
    // the first frame (`-0.0 + 0.0`), which an uncoded DOF (-0.0 throughout) would not.
    for i in 0..motion.frame_count() {
        motion.values[i * md + 6] = if i == 0 {
            -0.0
        } else if i % 2 == 1 {
            1e-4
        } else {
            0.0
        };
    }
    let out = encode_predictive(&motion, &PredictiveOptions { goal: Some(Goal::MaxDefCm(2.0)), ..Default::default() }).unwrap();
    check_encoded(&out);
    assert_eq!(out.bytes.len(), size_from_layout(&out.file));
    let h = &out.file.header;
    assert!(!h.column_order.contains(&5), "the wobbling column is not coded: {:?}", h.column_order);
    assert!(h.column_order.contains(&6), "the column from -0.0 stays coded");
    // Its decoded value is its initial value in every frame.
    let big_m = h.source_dofs as usize;
    assert!((0..out.file.header.frame_count as usize).all(|i| out.decoded[i * big_m + 5] == x0));
    // Every coded column but the one from -0.0 has a nonzero model in some segment.
    for j in (0..h.coded_dofs()).filter(|&j| h.column_order[j] != 6) {
        assert!(
            out.file.segments.iter().any(|s| matches!(&s.body, SegmentBody::Predictive { columns, .. } if columns[j].model != 0)),
            "column {j} is all zeros"
        );
    }
}

/// Without a skeleton (angle space, BAP) every DOF weighs the same under both rules,
/// so the files are the same bytes.
#[test]
fn step_weights_do_not_change_angle_space_files() {
    let mut motion = sibap_motion::demo::walk_frames(120);
    motion.skeleton = None;
    let goal = Some(Goal::MaxDefCm(1.0));
    let def = encode_predictive(&motion, &PredictiveOptions { goal, ..Default::default() }).unwrap();
    let lever = encode_predictive(&motion, &PredictiveOptions { goal, step_weights: StepWeights::LeverArm, ..Default::default() }).unwrap();
    assert_eq!(def.bytes, lever.bytes);
}

/// The demo walk without its skeleton (angle space), made uneven as BAP data is: a
/// few columns still to within hundredths of a degree, one of them starting 0.02
/// degrees from zero, and the busiest columns doubled.
fn uneven_angle_motion(frames: usize) -> sibap_motion::Motion {
    let mut motion = sibap_motion::demo::walk_frames(frames);
    motion.skeleton = None;
    let md = motion.dof_count();
    for i in 0..frames {
        let row = &mut motion.values[i * md..(i + 1) * md];
        for (c, v) in row.iter_mut().enumerate() {
            match c % 5 {
                0 => *v *= 0.01,
                1 => *v *= 2.0,
                _ => {}
            }
        }
        row[3] = 0.02 + 0.01 * (i as f32 * 0.3).sin();
    }
    motion
}

/// The error of a report in the goal's terms.
fn goal_error(goal: Goal, r: &sibap_motion::metrics::ErrorReport) -> f64 {
    match goal {
        Goal::MaxDefCm(_) => r.def,
        _ => r.max_error,
    }
}

/// In angle space each column's error is its own, and the per-column allocation
/// (`step_allocation`) gives files smaller than one global step at the same bound,
/// under DEF and max-error bounds, tight and loose; they meet the bound, decode
/// everywhere to the encoder's reconstruction, and have the layout's size.
#[test]
fn per_column_steps_are_smaller_in_angle_space_and_meet_the_bound() {
    let motion = uneven_angle_motion(240);
    for goal in [Goal::MaxDefCm(1.0), Goal::MaxDefCm(8.0), Goal::MaxErrorCm(0.25), Goal::MaxErrorCm(2.0)] {
        let bound = match goal {
            Goal::MaxDefCm(x) | Goal::MaxErrorCm(x) => x,
            _ => unreachable!(),
        };
        let per = encode_predictive(&motion, &PredictiveOptions { goal: Some(goal), ..Default::default() }).unwrap();
        let global =
            encode_predictive(&motion, &PredictiveOptions { goal: Some(goal), step_allocation: StepAllocation::Global, ..Default::default() }).unwrap();
        for out in [&per, &global] {
            assert!(goal_error(goal, &out.report) <= bound, "{goal:?}: error {} over the bound", goal_error(goal, &out.report));
            check_encoded(out);
            assert_eq!(out.bytes.len(), size_from_layout(&out.file));
        }
        // Measured on a decode of the file, not only the encoder's own report.
        let reference = sibap_motion::metrics::Reference::new(&motion).unwrap();
        assert!(goal_error(goal, &reference.measure(&per.decoded_motion)) <= bound);
        assert!(
            (per.bytes.len() as f64) < 0.97 * global.bytes.len() as f64,
            "{goal:?}: per-column {} bytes, global step {} bytes",
            per.bytes.len(),
            global.bytes.len()
        );
    }
}

/// Under a loose DEF bound, a column that starts 0.02 degrees from zero is started at
/// +0.0, which a masked pose stores in no bytes: frame 0 then decodes to 0 for it,
/// and its 0.02 degrees count in the DEF, which still meets the bound.
#[test]
fn a_start_near_zero_is_given_up_for_its_pose_bytes() {
    let motion = uneven_angle_motion(240);
    let goal = Goal::MaxDefCm(8.0);
    let out = encode_predictive(&motion, &PredictiveOptions { goal: Some(goal), ..Default::default() }).unwrap();
    let h = &out.file.header;
    assert!(h.pose_masked);
    assert_eq!(h.initial_pose[3].to_bits(), 0, "initial value of column 3: {}", h.initial_pose[3]);
    assert_eq!(out.decoded[3].to_bits(), 0);
    assert!(out.report.def <= 8.0);
    // The global step keeps every start exact.
    let global = encode_predictive(&motion, &PredictiveOptions { goal: Some(goal), step_allocation: StepAllocation::Global, ..Default::default() }).unwrap();
    assert_eq!(global.file.header.initial_pose[3], motion.values[3]);
}

/// With a skeleton a DOF's error moves joints other DOFs move too, so the allocation
/// is not used: the files are the global step's, byte for byte.
#[test]
fn per_column_steps_leave_position_space_files_alone() {
    let motion = sibap_motion::demo::walk_frames(120);
    for goal in [Goal::MaxDefCm(2.0), Goal::MaxErrorCm(0.5)] {
        let per = encode_predictive(&motion, &PredictiveOptions { goal: Some(goal), ..Default::default() }).unwrap();
        let global =
            encode_predictive(&motion, &PredictiveOptions { goal: Some(goal), step_allocation: StepAllocation::Global, ..Default::default() }).unwrap();
        assert_eq!(per.bytes, global.bytes, "{goal:?}");
    }
}

#[test]
fn anchors_and_short_segments_decode_identically() {
    let motion = sibap_motion::demo::walk_frames(200);
    let plain = encode_predictive(&motion, &PredictiveOptions { segment_frames: 37, ..Default::default() }).unwrap();
    let anchored = encode_predictive(&motion, &PredictiveOptions { segment_frames: 37, anchor_every: Some(2), ..Default::default() }).unwrap();
    // Anchors carry the decoder's pose, so the frames do not change; each costs 4m bytes.
    assert_eq!(bits(&spec_reconstruction(&plain.file)), bits(&spec_reconstruction(&anchored.file)));
    let m = plain.file.header.coded_dofs();
    let anchored_at: Vec<usize> = anchored.file.segments.iter().enumerate().filter(|(_, s)| s.anchor.is_some()).map(|(i, _)| i).collect();
    let segments = plain.file.segments.len();
    assert_eq!(anchored_at, (2..segments).step_by(2).collect::<Vec<_>>(), "an anchor on every 2nd segment after the first");
    let anchors = anchored_at.len();
    assert_eq!(anchored.bytes.len(), plain.bytes.len() + 4 * m * anchors);
    check_encoded(&plain);
    check_encoded(&anchored);
}

#[test]
fn options_out_of_range_are_rejected() {
    let motion = sibap_motion::demo::walk_frames(20);
    for opts in [
        PredictiveOptions { goal: Some(Goal::MinMerit { max_ratio: 1.0 }), ..Default::default() },
        PredictiveOptions { goal: Some(Goal::MaxDefCm(-1.0)), ..Default::default() },
        PredictiveOptions { segment_frames: 0, ..Default::default() },
        PredictiveOptions { global_step: Some(0.0), ..Default::default() },
        PredictiveOptions { anchor_every: Some(0), ..Default::default() },
    ] {
        assert!(matches!(encode_predictive(&motion, &opts), Err(sibap_encoder::EncodeError::Options(_))), "{opts:?}");
    }
}

#[test]
fn one_frame_motion_has_no_segments() {
    let motion = sibap_motion::demo::walk_frames(1);
    for coder in [ResidualCoder::Rans, ResidualCoder::Prefix] {
        let out = encode_predictive(&motion, &PredictiveOptions { coder, ..PredictiveOptions::default() }).unwrap();
        assert!(out.file.segments.is_empty());
        // No segment, so no mode to declare ([ENC-3]): only the head layout's version.
        let h = &out.file.header;
        let want = if h.columns_sorted {
            3
        } else if h.pose_masked {
            2
        } else {
            0
        };
        assert_eq!(h.version_minor, want, "{coder:?}");
        check_encoded(&out);
    }
}

#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn corpus_clips_meet_their_bound_and_decode_bit_exactly() {
    let dir = sibap_testkit::corpus();
    for (clip, bound) in [("amc/35_01.amc", 1.0), ("bvh/Swagger.bvh", 2.0), ("bap/bye.bap", 2.0)] {
        let path = dir.join(clip);
        let motion = sibap_motion::load(&path, None, None).unwrap();
        let out = encode_predictive(&motion, &PredictiveOptions { goal: Some(Goal::MaxDefCm(bound)), ..Default::default() }).unwrap();
        let def = out.report.def_cm.unwrap_or(out.report.def);
        assert!(def <= bound, "{clip}: DEF {def} over {bound}");
        check_encoded(&out);
        assert_eq!(out.bytes.len(), size_from_layout(&out.file), "{clip}");
    }
}

/// A hand-built file: two coded DOFs, one float column, every predictor.
fn small_file(columns: Vec<ColumnCoding>, floats: Vec<f32>, residuals: Vec<i32>, rows: u16) -> SibFile {
    let header = FileHeader {
        version_minor: 1,
        profile: Profile::Generic,
        columns_sorted: false,
        pose_masked: false,
        index_bits: 8,
        frame_rate: FrameRate::new(30, 1),
        frame_count: 1 + rows as u32,
        source_dofs: 3,
        fdf: 1,
        segment_frames: rows,
        column_order: vec![2, 0, 1],
        initial_pose: vec![1.0, -2.0, 0.5],
    };
    let seg =
        Segment { first_frame: 1, rows, anchor: None, table: vec![], body: SegmentBody::Predictive { columns, floats, residuals, coder: ResidualCoder::Rans } };
    SibFile { header, skeleton: None, segments: vec![seg], ancillary: vec![] }
}

#[test]
fn hand_computed_reconstruction() {
    // Columns 1 (DOF 0, previous, step 1) and 2 (DOF 1, slope, step 0.5); the float
    // column (DOF 2) adds its differences.
    let cols = vec![
        ColumnCoding { step_code: 128, predictor: Predictor::Previous, model: 1 },
        ColumnCoding { step_code: 120, predictor: Predictor::Slope, model: 100 },
    ];
    let file = small_file(cols, vec![0.25, -0.5, 1.0], vec![3, 1, -1, 0, 20, -70000], 3);
    let bytes = file.write().unwrap();
    let frames = decode(&bytes, DecoderOptions::default()).unwrap().frames;
    // DOF 0: 1 +3 = 4, -1 -> 3, +20 -> 23.
    // DOF 1: P2 = P1 = -2: p = -2, +0.5 -> -1.5; p = -1.5 + 0.5 = -1.0, +0 -> -1.0;
    //        p = -1.0 + 0.5 = -0.5, -70000 * 0.5 -> -35000.5.
    // DOF 2: 0.5 + 0.25, -0.5, +1.0.
    let want = [1.0, -2.0, 0.5, 4.0, -1.5, 0.75, 3.0, -1.0, 0.25, 23.0, -35000.5, 1.25];
    assert_eq!(bits(&frames), bits(&want));
    assert_eq!(bits(&file.frames()), bits(&want));
    // The test's own reconstruction agrees with the hand computation.
    assert_eq!(bits(&spec_reconstruction(&file)), bits(&want));
    assert_eq!((spec_step(0), spec_step(120), spec_step(128), spec_step(255)), (1.0 / 65536.0, 0.5, 1.0, f32::from_bits(0x3FEA_C0C7) * 32768.0));
}

#[test]
fn unencodable_residuals_are_refused_by_the_writer() {
    let zero_model = vec![ColumnCoding { step_code: 128, predictor: Predictor::Previous, model: 0 }; 2];
    let err = small_file(zero_model, vec![0.0; 2], vec![0, 1, 0, 0], 2).write().unwrap_err();
    assert_eq!(err.code, ErrorCode::BadField);
    let one = vec![ColumnCoding { step_code: 128, predictor: Predictor::Previous, model: 5 }; 2];
    let err = small_file(one, vec![0.0; 2], vec![0, 1 << 24, 0, 0], 2).write().unwrap_err();
    assert_eq!(err.code, ErrorCode::BadField);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Any angle-space motion (random walks of random speeds, some columns still,
    /// some starting near zero) under any bound: the per-column file meets the bound
    /// as measured on its decode, and decodes everywhere to the encoder's reconstruction.
    #[test]
    fn per_column_allocation_meets_any_bound(
        frames in 2usize..80,
        speeds in proptest::collection::vec(0.0f32..5.0, 1..8),
        seed in any::<u64>(),
        def_goal in any::<bool>(),
        bound in 0.05f64..20.0,
    ) {
        let md = speeds.len();
        let mut x = seed | 1;
        let mut values = vec![0f32; frames * md];
        for c in 0..md {
            x ^= x << 13; x ^= x >> 7; x ^= x << 17;
            let mut v = if x % 3 == 0 { (x % 100) as f32 * 1e-3 } else { (x % 9000) as f32 * 0.01 - 45.0 };
            for i in 0..frames {
                x ^= x << 13; x ^= x >> 7; x ^= x << 17;
                v += speeds[c] * ((x % 2001) as f32 / 1000.0 - 1.0);
                values[i * md + c] = v;
            }
        }
        let mut motion = sibap_motion::demo::walk_frames(2);
        motion.skeleton = None;
        motion.dof_names = (0..md).map(|c| format!("d{c}")).collect();
        motion.values = values;
        let goal = if def_goal { Goal::MaxDefCm(bound) } else { Goal::MaxErrorCm(bound) };
        let out = encode_predictive(&motion, &PredictiveOptions { goal: Some(goal), ..Default::default() }).unwrap();
        let reference = sibap_motion::metrics::Reference::new(&motion).unwrap();
        prop_assert!(goal_error(goal, &reference.measure(&out.decoded_motion)) <= bound);
        check_encoded(&out);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Any residuals a model can code come back exactly; the stream ends in the
    /// initial states and a flipped bit is noticed or decodes to other residuals.
    #[test]
    fn rans_round_trips(
        models in proptest::collection::vec(0u8..MODEL_COUNT as u8, 1..9),
        rows in 1usize..60,
        seed in any::<u64>(),
        flip in any::<(usize, u8)>(),
    ) {
        let columns: Vec<ColumnCoding> = models.iter().map(|&m| ColumnCoding { step_code: 128, predictor: Predictor::Previous, model: m }).collect();
        let mut x = seed | 1;
        let residuals: Vec<i32> = (0..rows * columns.len()).map(|i| {
            x ^= x << 13; x ^= x >> 7; x ^= x << 17;
            if columns[i % columns.len()].model == 0 { return 0 }
            match x % 16 {
                0 => (x >> 8) as i32 % (1 << 24),
                1..=4 => (x >> 8) as i32 % 100,
                _ => (x >> 8) as i32 % 3,
            }
        }).collect();
        let stream = encode_residuals(&columns, rows, &residuals).unwrap();
        let mut back = Vec::new();
        decode_residuals(&columns, rows, &stream, 0, &mut back).unwrap();
        prop_assert_eq!(&back, &residuals);
        if stream.len() > STREAM_HEAD {
            let mut bad = stream.clone();
            let at = flip.0 % bad.len();
            bad[at] ^= 1 << (flip.1 % 8);
            match decode_residuals(&columns, rows, &bad, 0, &mut back) {
                Err(e) => prop_assert_eq!(e.code, ErrorCode::BadStream),
                Ok(()) => prop_assert_ne!(&back, &residuals, "a changed stream decoded to the same residuals"),
            }
        }
    }
}
