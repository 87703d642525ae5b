//! The format crate's `HEAD` layout helpers (`FileHeader::dof_mask`, `profile_byte`,
//! `head_payload_len`, `pose_mask`, `pose_value_offset`, ...) against the bytes its
//! writer lays out and the offsets its decoder reports, in all four layouts of SIB
//! 1.3 (`COLUMNS_SORTED` and `POSE_MASKED` on and off). They are public API that
//! third-party tools use to find a field; the conformance suite reads files and never
//! calls them. Here, in the harness that depends on the format crate alone, so that the
//! mutation run over `src/format.rs` (conformance/README.md) rebuilds in seconds.

use sibap::format::{bit, FrameRate, Profile, FILE_CONSTANT, HEAD_FIXED};
use sibap::{decode, DecoderOptions, ErrorCode, FileHeader, SibFile};

/// Offset of the `HEAD` payload in a file: signature 8, `length` 4, `type` 4.
const HEAD_AT: usize = 16;

/// A deterministic sequence for the headers' shapes.
fn lcg(state: &mut u64) -> u64 {
    *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    *state >> 33
}

/// Every header of the loop: `M` from 1 to 41, each layout, a coded set and a set of
/// nonzero initial values drawn from `seed` (empty, full and in between).
fn headers() -> Vec<FileHeader> {
    let mut out = Vec::new();
    let mut seed = 7u64;
    for big_m in 1..=41u16 {
        for (sorted, masked) in [(false, false), (true, false), (false, true), (true, true)] {
            for density in [0u64, 1, 2, 4] {
                let pick = |s: &mut u64| density == 4 || (density > 0 && lcg(s) % 4 < density);
                let mut order: Vec<u16> = (0..big_m).filter(|_| pick(&mut seed)).collect();
                if !sorted {
                    order.reverse();
                }
                let pose = (0..big_m).map(|k| if pick(&mut seed) { k as f32 + 0.5 } else { 0.0 }).collect();
                out.push(FileHeader {
                    version_minor: 3,
                    profile: if big_m % 2 == 0 { Profile::Mpeg4Bap } else { Profile::Generic },
                    columns_sorted: sorted,
                    pose_masked: masked,
                    index_bits: 8,
                    frame_rate: FrameRate::new(30, 1),
                    frame_count: 1,
                    source_dofs: big_m,
                    fdf: 0,
                    segment_frames: 1,
                    column_order: order,
                    initial_pose: pose,
                });
            }
        }
    }
    out
}

fn file_of(h: &FileHeader) -> Vec<u8> {
    SibFile { header: h.clone(), skeleton: None, segments: vec![], ancillary: vec![] }.write().expect("a valid one-frame file")
}

/// The `HEAD` payload of `bytes` with its CRC recomputed after `edit`.
fn edit_head(bytes: &[u8], edit: impl FnOnce(&mut [u8])) -> Vec<u8> {
    let mut out = bytes.to_vec();
    let len = u32::from_le_bytes(out[8..12].try_into().unwrap()) as usize;
    edit(&mut out[HEAD_AT..HEAD_AT + len]);
    let crc = crc32fast::hash(&out[12..HEAD_AT + len]);
    out[HEAD_AT + len..HEAD_AT + len + 4].copy_from_slice(&crc.to_le_bytes());
    out
}

#[test]
fn the_layout_helpers_match_the_written_bytes() {
    for h in headers() {
        let bytes = file_of(&h);
        let big_m = h.source_dofs as usize;
        let mask_len = big_m.div_ceil(8);
        let what = format!("M {big_m}, m {}, sorted {}, masked {}", h.coded_dofs(), h.columns_sorted, h.pose_masked);
        let head_len = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
        // Spec 10: a one-frame file is the constant part plus the variable HEAD fields.
        assert_eq!(head_len, h.head_payload_len(), "{what}");
        assert_eq!(bytes.len(), FILE_CONSTANT + head_len - HEAD_FIXED, "{what}");
        let p = if h.pose_masked { h.stored_pose_values() } else { big_m };
        let o = if h.columns_sorted { 0 } else { 2 * h.coded_dofs() };
        assert_eq!(h.column_order_len(), o, "{what}");
        let expected = HEAD_FIXED + mask_len + o + if h.pose_masked { mask_len } else { 0 } + 4 * p;
        assert_eq!(head_len, expected, "{what}");
        assert_eq!(sibap::format::head_payload_len_of(big_m, h.coded_dofs(), h.columns_sorted, h.pose_masked.then_some(p)), expected, "{what}");
        if !h.columns_sorted {
            let by_layout = if h.pose_masked {
                sibap::format::masked_head_payload_len(big_m, h.coded_dofs(), p)
            } else {
                sibap::format::head_payload_len(big_m, h.coded_dofs())
            };
            assert_eq!(by_layout, expected, "{what}");
        }
        // The fields where the table of spec 4 puts them.
        let head = &bytes[HEAD_AT..HEAD_AT + head_len];
        assert_eq!(head[2], h.profile_byte(), "{what}");
        assert_eq!(head[2] & 0x3F, h.profile as u8, "{what}");
        assert_eq!(head[2] & 0x40 != 0, h.columns_sorted, "{what}");
        assert_eq!(head[2] & 0x80 != 0, h.pose_masked, "{what}");
        assert_eq!(&head[HEAD_FIXED..HEAD_FIXED + mask_len], &h.dof_mask()[..], "{what}");
        for k in 0..big_m {
            assert_eq!(bit(&h.dof_mask(), k), h.column_order.contains(&(k as u16)), "{what}: dof_mask bit {k}");
        }
        if h.pose_masked {
            let at = HEAD_FIXED + mask_len + o;
            assert_eq!(&head[at..at + mask_len], &h.pose_mask()[..], "{what}");
        }
        assert_eq!(h.column_order_is_sorted(), h.columns_sorted || h.coded_dofs() < 2, "{what}");
        // masking_saves: the masked layout is the smaller one (spec 10's condition).
        let zeros = h.initial_pose.iter().filter(|v| v.to_bits() == 0).count();
        assert_eq!(h.masking_saves(), mask_len < 4 * zeros, "{what}");
        // Every initial value where pose_value_offset says, and only the stored ones.
        let mut stored = 0;
        for k in 0..big_m {
            match h.pose_value_offset(k) {
                Some(at) => {
                    assert_eq!(f32::from_le_bytes(head[at..at + 4].try_into().unwrap()), h.initial_pose[k], "{what}: value {k}");
                    stored += 1;
                }
                None => assert!(h.pose_masked && h.initial_pose[k].to_bits() == 0, "{what}: value {k} not found"),
            }
        }
        assert_eq!(stored, p, "{what}");
        assert_eq!(h.pose_value_offset(big_m), None, "{what}");
    }
}

/// A NaN written where `pose_value_offset(k)` says is reported by the decoder at that
/// very byte (spec [R-HEAD-12]): the helper and the decoder agree on every layout.
#[test]
fn the_decoder_reports_a_bad_initial_value_at_pose_value_offset() {
    let mut checked = 0;
    for h in headers().into_iter().step_by(3) {
        let bytes = file_of(&h);
        for k in 0..h.source_dofs as usize {
            let Some(at) = h.pose_value_offset(k) else { continue };
            let bad = edit_head(&bytes, |head| head[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes()));
            let e = decode(&bad, DecoderOptions::default()).expect_err("a NaN initial value");
            assert_eq!((e.code, e.offset), (ErrorCode::NonFinite, (HEAD_AT + at) as u64), "M {} k {k}", h.source_dofs);
            checked += 1;
        }
    }
    assert!(checked > 1000, "{checked} values checked");
}

#[test]
fn segment_counts_and_rows_follow_spec_5() {
    for n in 1..=40u32 {
        for nd in 1..=12u16 {
            let h = FileHeader { frame_count: n, segment_frames: nd, ..headers().swap_remove(0) };
            let count = h.segment_count();
            assert_eq!(count, ((n - 1) as usize).div_ceil(nd as usize), "n {n} n_d {nd}");
            assert_eq!(sibap::format::segment_count(n, nd), count);
            let rows: Vec<usize> = (0..count + 2).map(|s| h.rows_of_segment(s)).collect();
            assert_eq!(rows[..count].iter().sum::<usize>(), (n - 1) as usize, "n {n} n_d {nd}: every frame but the first once");
            assert!(rows[..count].iter().all(|&r| (1..=nd as usize).contains(&r)), "n {n} n_d {nd}: {rows:?}");
            assert!(rows[..count.saturating_sub(1)].iter().all(|&r| r == nd as usize), "n {n} n_d {nd}: only the last is short");
            assert_eq!(&rows[count..], &[0, 0], "n {n} n_d {nd}: none past the last");
        }
    }
}

#[test]
fn frame_rates_and_default_names() {
    assert_eq!(FrameRate::new(30000, 1001).fps(), 30000.0 / 1001.0);
    assert_eq!(FrameRate::new(120, 1).to_string(), "120");
    assert_eq!(FrameRate::new(30000, 1001).to_string(), "30000/1001");
    let mut h = headers().swap_remove(0);
    h.profile = Profile::Mpeg4Bap;
    assert_eq!((h.default_dof_name(0), h.default_dof_name(295)), ("bap1".to_string(), "bap296".to_string()));
    h.profile = Profile::Generic;
    assert_eq!((h.default_dof_name(0), h.default_dof_name(7)), ("dof0".to_string(), "dof7".to_string()));
}

/// The edges the loop above does not reach: `masking_saves` where both layouts are the
/// same size (spec 10: the masked one must be *smaller*), a repeated column (not
/// increasing), and column entries past `M`, which no valid header holds and which
/// set no bit.
#[test]
fn layout_helpers_at_their_edges() {
    let mut h = headers().into_iter().find(|h| h.source_dofs == 32).expect("an M = 32 header");
    // ceil(32/8) = 4 bytes of pose_mask against 4 bytes per +0.0 value.
    h.initial_pose = (0..32).map(|k| if k == 5 { 0.0 } else { 1.0 }).collect();
    assert!(!h.masking_saves(), "one +0.0 value: 4 bytes saved for a 4-byte mask");
    h.initial_pose[6] = 0.0;
    assert!(h.masking_saves(), "two +0.0 values: 8 bytes saved for a 4-byte mask");
    h.column_order = vec![1, 3, 3];
    assert!(!h.column_order_is_sorted(), "a repeated entry is not increasing");
    h.column_order = vec![1, 3];
    assert!(h.column_order_is_sorted());
    h.source_dofs = 13;
    h.column_order = vec![13, 14, 2];
    assert_eq!(h.dof_mask(), vec![0b100, 0], "entries >= M set no bit, not even a padding bit");
}
