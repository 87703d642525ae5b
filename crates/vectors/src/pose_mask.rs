//! SIB 1.2 vectors of the masked initial pose (spec 4, `POSE_MASKED` = bit 7 of
//! `profile`, [R-HEAD-15]): valid ones in both profiles, with no value and with every
//! value stored, `M` not a multiple of 8, a predictive file and a file that says 1.1;
//! invalid ones for each step of 4.1 the flag adds (12a, 12b, 15a [R-HEAD-14], 16).

use crate::builder::{mask_of, set_f32, set_u16, Builder};
use crate::clips::{dense, gen_pred, gen_segments, pose, pred_cols, pred_head, sparse, PredPlan};
use crate::writer::{Clip, Head};
use sibap::ErrorCode;

pub(crate) fn valid_pose_mask(b: &mut Builder) {
    {
        // A BAP gesture's shape: M = 296, 24 coded DOFs, a few nonzero initial values
        // (coded and uncoded ones), one of them -0.0 (stored: a clear bit is +0.0).
        let order: Vec<u16> = (0..24u16).map(|i| (i * 53 + 7) % 296).collect();
        let mut p = pose(296, 40);
        p[41] = -0.0;
        let stored = [0, 3, 12, 41, 60, 113, 150, 219, 295];
        let head = Head::new(1, 8, 13, 296, order, 0, 6, p).masked(mask_of(296, &stored));
        let segs = gen_segments(&head, 70, |s| if s == 0 { dense(12) } else { sparse(12) });
        b.valid(
            "v-head-pose-masked-bap",
            "profile byte 0x81 (MPEG-4 BAP + POSE_MASKED), M = 296, m = 24: a 37-byte pose_mask and 9 stored values (one of them -0.0, uncoded DOFs among them); every other initial value is +0.0",
            &["R-HEAD-15", "R-HEAD-13", "R-HEAD-2"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        // Profile 0, M = 16: a two-byte pose mask without padding bits.
        let order: Vec<u16> = vec![15, 2, 9, 0, 4, 11, 7, 13, 1, 6];
        let head = Head::new(0, 8, 17, 16, order, 2, 8, pose(16, 41)).masked(mask_of(16, &[1, 2, 8, 9, 14, 15]));
        let segs = gen_segments(&head, 71, |_| sparse(10));
        b.valid(
            "v-head-pose-masked-generic",
            "profile byte 0x80 (generic + POSE_MASKED), M = 16 (no padding bits), F = 2, sparse segments: 6 of 16 initial values stored, in increasing DOF order",
            &["R-HEAD-15", "R-HEAD-13", "R-HEAD-2"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let head = Head::new(0, 8, 17, 6, vec![0, 1, 2, 3, 4, 5], 0, 8, pose(6, 42)).masked(mask_of(6, &[]));
        let segs = gen_segments(&head, 72, |_| dense(8));
        b.valid(
            "v-head-pose-masked-none",
            "POSE_MASKED with p = 0: the pose_mask is 00 and no value follows it; frame 0 is six +0.0 values",
            &["R-HEAD-15", "R-HEAD-13"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        // Every bit set, one stored value +0.0 (a writer may store it) and one -0.0.
        let mut p = pose(9, 43);
        p[4] = 0.0;
        p[7] = -0.0;
        let head = Head::new(0, 8, 17, 9, vec![8, 0, 4, 2, 6], 0, 8, p).masked(mask_of(9, &(0..9).collect::<Vec<_>>()));
        let segs = gen_segments(&head, 73, |_| dense(8));
        b.valid(
            "v-head-pose-masked-all",
            "POSE_MASKED with every bit set (pose_mask FF 01, M = 9): all 9 values stored, one of them +0.0 and one -0.0; the payload is 2 bytes longer than unmasked",
            &["R-HEAD-15", "R-HEAD-13", "R-HEAD-14"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        // M = 11 (5 padding bits in the mask's second byte), mode 2: version 1.2
        // covers predictive segments too.
        let head = pred_head(17, 11, vec![10, 3, 5, 0, 9, 1, 7], 0, 8, 0xA4).masked(mask_of(11, &[1, 2, 5, 9, 10]));
        let segs = gen_pred(&head, 74, &[], |s| Some(PredPlan { anchor: s == 1, cols: pred_cols(7, s) }));
        b.valid(
            "v-head-pose-masked-m11-pred",
            "POSE_MASKED with M = 11 (pose_mask 26 06, padding bits 11-15 clear), version 1.2, two predictive segments, the second anchored",
            &["R-HEAD-15", "R-HEAD-14", "R-HEAD-13", "R-PRED-5"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let mut head = Head::new(0, 8, 9, 6, vec![0, 1, 2, 3, 4, 5], 0, 8, pose(6, 44)).masked(mask_of(6, &[0, 5]));
        head.minor = 1;
        let segs = gen_segments(&head, 75, |_| dense(8));
        b.valid(
            "v-head-pose-masked-minor-1",
            "POSE_MASKED in a file that says version 1.1: version_minor never changes how a file decodes (the validator warns)",
            &["R-HEAD-15", "R-VER-1"],
            &Clip { head, skel: None, segs },
        );
    }
}

/// The masked clip the invalid vectors edit: 25 frames, M = m = 11, b = 8, three dense
/// segments. Payload: dof_mask at 24, column_order at 26, pose_mask at 48 (2 bytes,
/// bits 0, 2, 3, 7, 9), the 5 stored values at 50..70.
fn base_masked() -> Clip {
    let head = Head::new(0, 8, 25, 11, (0..11).collect(), 0, 8, pose(11, 45)).masked(mask_of(11, &[0, 2, 3, 7, 9]));
    let segs = gen_segments(&head, 76, |_| dense(16));
    Clip { head, skel: None, segs }
}

pub(crate) fn invalid_pose_mask(b: &mut Builder) {
    let clip = base_masked();
    let f = clip.file();
    let at = f.payload_at(0);
    let pm = clip.head.pose_at();
    assert_eq!((pm, f.chunks[0].payload.len()), (48, 70), "the layout the offsets below are worked out from");
    let field = |b: &mut Builder, name: &str, what: &str, cl: &[&str], edit: &dyn Fn(&mut Vec<u8>), code: ErrorCode, off: u64| {
        let mut g = f.clone();
        edit(&mut g.chunks[0].payload);
        b.invalid_file(name, what, cl, &g, code, at + off);
    };
    field(
        b,
        "x-field-profile-masked-2",
        "profile byte 0x82: POSE_MASKED with profile bits 0-6 = 2, which no version defines",
        &["R-HEAD-2", "R-HEAD-15"],
        &|p| p[2] = 0x82,
        ErrorCode::BadField,
        2,
    );
    field(
        b,
        "x-length-head-pose-short",
        "POSE_MASKED, the payload one byte shorter than 24 + 2*ceil(M/8) + 2m + 4p",
        &["R-HEAD-13", "R-HEAD-15"],
        &|p| p.truncate(69),
        ErrorCode::BadLength,
        0,
    );
    field(
        b,
        "x-length-head-pose-long",
        "POSE_MASKED, the payload one byte longer than 24 + 2*ceil(M/8) + 2m + 4p",
        &["R-HEAD-13", "R-HEAD-15"],
        &|p| p.push(0),
        ErrorCode::BadLength,
        0,
    );
    field(
        b,
        "x-length-head-pose-in-mask",
        "POSE_MASKED, the payload ends inside the pose_mask (after its first byte): step 12a",
        &["R-HEAD-13", "R-HEAD-15", "R-ORDER-7"],
        &|p| p.truncate(49),
        ErrorCode::BadLength,
        0,
    );
    field(
        b,
        "x-length-head-pose-unmasked",
        "POSE_MASKED with a payload of the unmasked layout's length 24 + ceil(M/8) + 2m + 4M (a reader that ignores the flag accepts the length)",
        &["R-HEAD-13", "R-HEAD-15"],
        &|p| p.resize(24 + 2 + 22 + 44, 0),
        ErrorCode::BadLength,
        0,
    );
    field(
        b,
        "x-length-head-pose-padding-counted",
        "POSE_MASKED, pose_mask padding bit 11 set and a value stored for it: p counts only the first M bits, so the length is checked (and fails) before the padding",
        &["R-HEAD-13", "R-HEAD-14", "R-ORDER-7"],
        &|p| {
            p[49] |= 0x08;
            p.extend_from_slice(&1.0f32.to_le_bytes());
        },
        ErrorCode::BadLength,
        0,
    );
    field(
        b,
        "x-mask-pose-padding",
        "POSE_MASKED, pose_mask padding bit 11 set (in its second byte), length right for the first M bits: BAD_DOF_MASK at the pose_mask's first byte",
        &["R-HEAD-14"],
        &|p| p[49] |= 0x08,
        ErrorCode::BadDofMask,
        pm as u64,
    );
    field(
        b,
        "x-mask-order-before-pose-padding",
        "column_order[4] repeats column_order[1] and a pose_mask padding bit is set: the column order is checked first (step 15 before 15a)",
        &["R-HEAD-11", "R-HEAD-14", "R-ORDER-7"],
        &|p| {
            set_u16(p, 26 + 8, 1);
            p[49] |= 0x80;
        },
        ErrorCode::BadDofMask,
        26 + 8,
    );
    let nan_at = clip.head.stored_value_at(7);
    assert_eq!(nan_at, 50 + 12);
    field(
        b,
        "x-nonfinite-pose-masked-nan",
        "POSE_MASKED, the stored value of source DOF 7 (the fourth stored) is a NaN: NON_FINITE at that value",
        &["R-HEAD-12", "R-HEAD-15", "R-FINITE-1"],
        &|p| set_f32(p, nan_at, f32::NAN),
        ErrorCode::NonFinite,
        nan_at as u64,
    );
    field(
        b,
        "x-mask-pose-padding-before-nan",
        "a pose_mask padding bit set and a stored value infinite: the padding is checked first (step 15a before 16)",
        &["R-HEAD-14", "R-HEAD-12", "R-ORDER-7"],
        &|p| {
            p[49] |= 0x10;
            set_f32(p, 50, f32::INFINITY);
        },
        ErrorCode::BadDofMask,
        pm as u64,
    );
}
