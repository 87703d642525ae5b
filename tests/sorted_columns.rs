//! SIB 1.3 sorted columns (spec 4, R-HEAD-16): the canonical writer leaves
//! `column_order` out, both readers (the nom decoder, streaming too, and the binrw
//! model) rebuild it from the `dof_mask`, a file decodes as its listed rewrite, the
//! writer refuses an order the flag cannot express, and the validator and inspector
//! report the flag.

use arbitrary::Unstructured;
use sibap::format::{self, FileHeader, Profile, COLUMNS_SORTED, POSE_MASKED};
use sibap::FrameRate;
use sibap::{decode, DecoderOptions, ErrorCode, Event, Limits, Recovery, Segment, SegmentBody, SibFile, StreamDecoder};
use sibap_fuzzing::synth::arbitrary_file;

type Outcome = Result<Vec<u32>, (ErrorCode, u64)>;

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The outcome of the nom decoder, which the binrw model and the streaming decoder
/// (in pieces of 1, 5 and 64 bytes) must equal.
fn agreed(bytes: &[u8]) -> Outcome {
    let strict = || DecoderOptions::default().with_recovery(Recovery::Strict);
    let d = decode(bytes, strict()).map(|d| bits(&d.frames)).map_err(|e| (e.code, e.offset));
    let m = SibFile::read(bytes, &Limits::default()).map(|f| bits(&f.frames())).map_err(|e| (e.code, e.offset));
    assert_eq!(d, m, "the nom decoder and the binrw model disagree");
    for piece in [1, 5, 64] {
        let mut dec = StreamDecoder::new(strict());
        let mut frames = Vec::new();
        let mut out = Ok(());
        for chunk in bytes.chunks(piece) {
            out = dec.feed(chunk, &mut |ev| {
                if let Event::Frame { values, .. } = ev {
                    frames.extend(bits(values));
                }
            });
            if out.is_err() {
                break;
            }
        }
        let s = out.and_then(|_| dec.finish()).map(|_| frames).map_err(|e| (e.code, e.offset));
        assert_eq!(d, s, "streaming in pieces of {piece}");
    }
    d
}

/// M = 12 (2 mask bytes), DOFs 1, 4, 5, 10 coded (F = 1: DOF 1 is the float column),
/// one dense segment of 3 rows.
fn small_file(sorted: bool) -> SibFile {
    let header = FileHeader {
        version_minor: if sorted { format::VERSION_MINOR_SORTED_COLUMNS } else { 0 },
        profile: Profile::Generic,
        columns_sorted: sorted,
        pose_masked: false,
        index_bits: 8,
        frame_rate: FrameRate::new(30, 1),
        frame_count: 4,
        source_dofs: 12,
        fdf: 1,
        segment_frames: 3,
        column_order: vec![1, 4, 5, 10],
        initial_pose: (0..12).map(|k| k as f32 * 1.5 - 4.0).collect(),
    };
    let body = SegmentBody::Dense { floats: vec![0.5, -0.25, 1.0], indices: vec![0, 1, 2, 2, 1, 0, 1, 1, 1] };
    let segment = Segment { first_frame: 1, rows: 3, anchor: None, table: vec![-1.0, 0.5, 2.0], body };
    SibFile { header, skeleton: None, segments: vec![segment], ancillary: vec![] }
}

#[test]
fn a_sorted_file_leaves_out_the_column_order_and_decodes_as_its_listed_rewrite() {
    let (sorted, listed) = (small_file(true).write().unwrap(), small_file(false).write().unwrap());
    assert_eq!(listed.len() - sorted.len(), 2 * 4, "the 2m bytes of column_order");
    // HEAD: profile byte 0x40, payload 24 + ceil(M/8) + 4M, the pose right after the mask.
    assert_eq!(sorted[16 + 2], COLUMNS_SORTED);
    let len = u32::from_le_bytes(sorted[8..12].try_into().unwrap()) as usize;
    assert_eq!(len, 24 + 2 + 4 * 12);
    assert_eq!(len, format::head_payload_len_of(12, 4, true, None));
    assert_eq!(&sorted[16 + 24..16 + 26], &[0b0011_0010, 0b0000_0100], "dof_mask of DOFs 1, 4, 5, 10");
    assert_eq!(&sorted[16 + 26..16 + 30], &(-4.0f32).to_le_bytes(), "initial_pose[0] follows the mask");
    let frames = agreed(&sorted).expect("valid");
    assert_eq!(frames, agreed(&listed).expect("valid"));
    let read = SibFile::read(&sorted, &Limits::default()).unwrap();
    assert!(read.header.columns_sorted && read.header.column_order == vec![1, 4, 5, 10]);
    assert_eq!(read.write().unwrap(), sorted, "the model writes the file back byte for byte");
    // DOF 1 (the float column, the first set bit) moves by the floats: 0.5 in frame 1.
    assert_eq!(f32::from_bits(frames[12 + 1]), -2.5 + 0.5);
}

#[test]
fn the_writer_refuses_the_flag_with_an_order_it_cannot_express() {
    let mut f = small_file(true);
    f.header.column_order = vec![4, 1, 5, 10];
    let e = f.write().expect_err("an order that is not increasing");
    assert_eq!(e.code, ErrorCode::BadDofMask);
    f.header.columns_sorted = false;
    assert!(f.write().is_ok(), "the same order listed is fine");
}

#[test]
fn arbitrary_sorted_models_decode_as_listed_in_every_reader() {
    // Every valid model of the fuzzing generator, its order sorted, written with and
    // without the flag (and masked or not): same frames in every reader.
    let mut checked = 0;
    for seed in 0..300u64 {
        let noise: Vec<u8> = (0..4096u64).map(|i| (i.wrapping_mul(0x9E37_79B9).wrapping_add(seed * 0x2F3D_5B71) >> 5) as u8).collect();
        let Ok(mut model) = arbitrary_file(&mut Unstructured::new(&noise)) else { continue };
        model.header.column_order.sort_unstable();
        model.header.pose_masked = seed % 2 == 0;
        model.header.columns_sorted = false;
        // (Sorting changes which columns are floats and what the anchors hold, but
        // both files below carry the same model, so they must decode alike.)
        let Ok(listed) = model.write() else { continue };
        model.header.columns_sorted = true;
        let sorted = model.write().expect("sorting a valid model's columns keeps it valid");
        assert_eq!(listed.len() - sorted.len(), 2 * model.header.coded_dofs(), "seed {seed}");
        assert_eq!(agreed(&sorted), agreed(&listed), "seed {seed}");
        let h = &model.header;
        let stored = h.pose_masked.then(|| h.stored_pose_values());
        assert_eq!(
            u32::from_le_bytes(sorted[8..12].try_into().unwrap()) as usize,
            format::head_payload_len_of(h.source_dofs as usize, h.coded_dofs(), true, stored)
        );
        assert_eq!(sorted[16 + 2] & (COLUMNS_SORTED | POSE_MASKED), COLUMNS_SORTED | if h.pose_masked { POSE_MASKED } else { 0 });
        checked += 1;
    }
    assert!(checked > 100, "{checked} models checked");
}

#[test]
fn the_validator_warns_about_the_version_and_inspect_reports_the_flag() {
    let ok = small_file(true).write().unwrap();
    let r = sibap::validator::validate(&ok);
    assert!(r.valid, "{:?}", r.issues);
    assert!(!r.issues.iter().any(|i| i.code == "W_SORTED_COLUMNS_BEFORE_1_3" || i.code == "I_MINOR_VERSION"), "{:?}", r.issues);
    let mut old = small_file(true);
    old.header.version_minor = 2;
    let r = sibap::validator::validate(&old.write().unwrap());
    assert!(r.valid);
    let w = r.issues.iter().find(|i| i.code == "W_SORTED_COLUMNS_BEFORE_1_3").expect("warning");
    assert_eq!(w.offset, 16 + 1, "at version_minor");
    assert!(sibap::validator::ISSUE_CODES.iter().any(|(c, _, _)| *c == "W_SORTED_COLUMNS_BEFORE_1_3"));
    let listed = sibap::validator::validate(&small_file(false).write().unwrap());
    assert!(!listed.issues.iter().any(|i| i.code == "W_SORTED_COLUMNS_BEFORE_1_3"));
    let i = sibap::inspect::inspect(&ok);
    let h = i.header.expect("a header");
    assert!(h.columns_sorted);
    assert_eq!(h.column_order, vec![1, 4, 5, 10]);
    assert!(!sibap::inspect::inspect(&small_file(false).write().unwrap()).header.unwrap().columns_sorted);
}
