//! SIB 1.3 vectors of sorted columns (spec 4, `COLUMNS_SORTED` = bit 6 of `profile`,
//! [R-HEAD-16]): valid ones in both profiles, with float columns, anchors, a masked
//! pose, every DOF coded, none coded, a predictive file and a file that says 1.2;
//! invalid ones for each place the missing `column_order` moves an offset or a length
//! (steps 12, 12a, 15a and 16 of 4.1) and for the profile bits the flag leaves over.

use crate::builder::{mask_of, set_f32, Builder};
use crate::clips::{dense, gen_pred, gen_segments, pose, pred_cols, pred_head, sparse, Plan, PredPlan};
use crate::writer::{Clip, Head};
use sibap::ErrorCode;

pub(crate) fn valid_sorted_columns(b: &mut Builder) {
    {
        // Profile 0, M = 13 with DOFs 1, 6 and 11 uncoded, F = 3: the float columns are
        // the first three set bits (0, 2, 3), and the second segment is anchored, so
        // the anchor's values follow the mask's order too.
        let order: Vec<u16> = vec![12, 3, 0, 9, 2, 7, 4, 10, 5, 8];
        let head = Head::new(0, 8, 29, 13, order, 3, 9, pose(13, 81)).sorted();
        let segs = gen_segments(&head, 82, |s| if s == 1 { Plan { anchor: true, ..dense(14) } } else { sparse(14) });
        b.valid(
            "v-head-sorted-generic",
            "profile byte 0x40 (generic + COLUMNS_SORTED), M = 13, m = 10 (DOFs 1, 6, 11 uncoded), F = 3: no column_order, the coded columns are the dof_mask's set bits in increasing order (floats 0, 2, 3); sparse and dense segments, the second anchored",
            &["R-HEAD-16", "R-HEAD-13", "R-HEAD-2", "R-HEAD-11"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        // A BAP gesture as the predictive encoder writes it: M = 296, both flags.
        let order: Vec<u16> = (0..24u16).map(|i| (i * 53 + 7) % 296).collect();
        let mut head = pred_head(17, 296, order, 0, 8, 0xB7);
        head.profile = 1;
        let stored: Vec<usize> = head.order.iter().take(9).map(|&k| k as usize).chain([200, 295]).collect();
        let head = head.masked(mask_of(296, &stored)).sorted();
        let segs = gen_pred(&head, 83, &[], |s| Some(PredPlan { anchor: s == 1, cols: pred_cols(24, s) }));
        b.valid(
            "v-head-sorted-masked-bap-pred",
            "profile byte 0xC1 (MPEG-4 BAP + COLUMNS_SORTED + POSE_MASKED), version 1.3, M = 296, m = 24: dof_mask, then directly the 37-byte pose_mask and 11 stored values; two predictive segments, the second anchored",
            &["R-HEAD-16", "R-HEAD-15", "R-HEAD-13", "R-HEAD-2", "R-PRED-5"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        // Every DOF coded (dof_mask FF FF): the order is 0..16.
        let head = Head::new(0, 8, 17, 16, (0..16).rev().collect(), 0, 8, pose(16, 84)).sorted();
        let segs = gen_segments(&head, 85, |_| dense(8));
        b.valid(
            "v-head-sorted-all",
            "COLUMNS_SORTED with every DOF coded (M = m = 16, dof_mask FF FF): the column order is 0..15",
            &["R-HEAD-16", "R-HEAD-13"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        // No DOF coded: the flag changes nothing (O = 2m = 0 either way).
        let head = Head::new(0, 8, 9, 5, vec![], 0, 4, pose(5, 86)).sorted();
        let segs = gen_segments(&head, 87, |_| dense(1));
        b.valid(
            "v-head-sorted-none",
            "COLUMNS_SORTED with m = 0: no column is coded, the layout is the same as without the flag, every frame is the initial pose",
            &["R-HEAD-16", "R-HEAD-13"],
            &Clip { head, skel: None, segs },
        );
    }
    {
        let mut head = Head::new(0, 8, 9, 6, vec![5, 1, 3], 0, 8, pose(6, 88)).sorted();
        head.minor = 2;
        let segs = gen_segments(&head, 89, |_| dense(8));
        b.valid(
            "v-head-sorted-minor-2",
            "COLUMNS_SORTED in a file that says version 1.2: version_minor never changes how a file decodes (the validator warns)",
            &["R-HEAD-16", "R-VER-1"],
            &Clip { head, skel: None, segs },
        );
    }
}

/// The sorted clip the invalid vectors edit: 25 frames, M = 11, m = 8 (DOFs 1, 4, 8
/// uncoded), b = 8, three dense segments. Payload: dof_mask at 24, initial_pose at
/// 26..70 (no column_order).
fn base_sorted() -> Clip {
    let head = Head::new(0, 8, 25, 11, vec![0, 2, 3, 5, 6, 7, 9, 10], 0, 8, pose(11, 90)).sorted();
    let segs = gen_segments(&head, 91, |_| dense(16));
    Clip { head, skel: None, segs }
}

/// [`base_sorted`] with a masked pose: pose_mask at 26 (2 bytes, bits 0, 3, 9), the 3
/// stored values at 28..40.
fn base_sorted_masked() -> Clip {
    let head = Head::new(0, 8, 25, 11, vec![0, 2, 3, 5, 6, 7, 9, 10], 0, 8, pose(11, 92)).masked(mask_of(11, &[0, 3, 9])).sorted();
    let segs = gen_segments(&head, 93, |_| dense(16));
    Clip { head, skel: None, segs }
}

pub(crate) fn invalid_sorted_columns(b: &mut Builder) {
    for (clip, masked) in [(base_sorted(), false), (base_sorted_masked(), true)] {
        let f = clip.file();
        let at = f.payload_at(0);
        let pose_at = clip.head.pose_at();
        let len = f.chunks[0].payload.len();
        assert_eq!((pose_at, len), if masked { (26, 40) } else { (26, 70) }, "the layout the offsets below are worked out from");
        let field = |b: &mut Builder, name: &str, what: &str, cl: &[&str], edit: &dyn Fn(&mut Vec<u8>), code: ErrorCode, off: u64| {
            let mut g = f.clone();
            edit(&mut g.chunks[0].payload);
            b.invalid_file(name, what, cl, &g, code, at + off);
        };
        if !masked {
            field(
                b,
                "x-field-profile-sorted-2",
                "profile byte 0x42: COLUMNS_SORTED with profile bits 0-5 = 2, which no version defines",
                &["R-HEAD-2", "R-HEAD-16"],
                &|p| p[2] = 0x42,
                ErrorCode::BadField,
                2,
            );
            field(
                b,
                "x-field-profile-both-3",
                "profile byte 0xC3: both flags with profile bits 0-5 = 3",
                &["R-HEAD-2", "R-HEAD-16", "R-HEAD-15"],
                &|p| p[2] = 0xC3,
                ErrorCode::BadField,
                2,
            );
            field(
                b,
                "x-length-head-sorted-listed",
                "COLUMNS_SORTED with a payload of the listed layout's length 24 + ceil(M/8) + 2m + 4M (the order written out after all: a reader that ignores the flag accepts the length)",
                &["R-HEAD-13", "R-HEAD-16"],
                &|p| {
                    let order: Vec<u8> = [0u16, 2, 3, 5, 6, 7, 9, 10].iter().flat_map(|v| v.to_le_bytes()).collect();
                    p.splice(26..26, order);
                },
                ErrorCode::BadLength,
                0,
            );
            field(
                b,
                "x-length-head-sorted-short",
                "COLUMNS_SORTED, the payload one byte shorter than 24 + ceil(M/8) + 4M",
                &["R-HEAD-13", "R-HEAD-16"],
                &|p| p.truncate(69),
                ErrorCode::BadLength,
                0,
            );
            field(
                b,
                "x-mask-sorted-popcount",
                "COLUMNS_SORTED, coded_dofs 9 but 8 dof_mask bits set: BAD_DOF_MASK at coded_dofs, as without the flag (the order is the set bits, m still has to match them)",
                &["R-HEAD-7", "R-HEAD-16"],
                &|p| p[18] = 9,
                ErrorCode::BadDofMask,
                18,
            );
            let nan_at = pose_at + 4 * 5;
            field(
                b,
                "x-nonfinite-pose-sorted",
                "COLUMNS_SORTED, initial_pose[5] is a NaN: NON_FINITE at 24 + ceil(M/8) + 4k, with no column_order before it",
                &["R-HEAD-12", "R-HEAD-16", "R-FINITE-1"],
                &|p| set_f32(p, nan_at, f32::NAN),
                ErrorCode::NonFinite,
                nan_at as u64,
            );
        } else {
            field(
                b,
                "x-length-head-sorted-in-pose-mask",
                "COLUMNS_SORTED and POSE_MASKED, the payload ends inside the pose_mask, which starts right after dof_mask: step 12a",
                &["R-HEAD-13", "R-HEAD-16", "R-HEAD-15", "R-ORDER-7"],
                &|p| p.truncate(27),
                ErrorCode::BadLength,
                0,
            );
            field(
                b,
                "x-mask-pose-padding-sorted",
                "COLUMNS_SORTED and POSE_MASKED, a pose_mask padding bit set: BAD_DOF_MASK at the pose_mask's first byte, 24 + ceil(M/8)",
                &["R-HEAD-14", "R-HEAD-16"],
                &|p| p[27] |= 0x10,
                ErrorCode::BadDofMask,
                pose_at as u64,
            );
            let nan_at = clip.head.stored_value_at(9);
            assert_eq!(nan_at, 28 + 8);
            field(
                b,
                "x-nonfinite-pose-sorted-masked",
                "COLUMNS_SORTED and POSE_MASKED, the stored value of DOF 9 (the third stored) is infinite: NON_FINITE at 24 + 2*ceil(M/8) + 4i",
                &["R-HEAD-12", "R-HEAD-16", "R-HEAD-15"],
                &|p| set_f32(p, nan_at, f32::INFINITY),
                ErrorCode::NonFinite,
                nan_at as u64,
            );
        }
    }
}
