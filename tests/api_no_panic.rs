//! No public function of the format crate panics, whatever its input (issue 15): one
//! test per panic that was fixed, and properties feeding arbitrary values into each
//! public function of the decoder, the model, the size formulas, `skel` and the
//! conformance runner core.

use proptest::prelude::*;
use sibap::conformance;
use sibap::decoder::list_chunks;
use sibap::format::{self, FileHeader, Profile};
use sibap::predictive::{ColumnCoding, Predictor, ResidualCoder};
use sibap::skel::{dof_names_from_skeleton, parse_skel, write_skel, Convention, Skeleton};
use sibap::{decode, decode_into, read_header, DecoderOptions, ErrorCode, FrameRate, Limits, Progress, Recovery, Segment, SegmentBody, SibFile, StreamDecoder};

fn header(source_dofs: u16, column_order: Vec<u16>, fdf: u16) -> FileHeader {
    FileHeader {
        version_minor: 1,
        profile: Profile::Generic,
        columns_sorted: false,
        pose_masked: false,
        index_bits: 8,
        frame_rate: FrameRate::new(30, 1),
        frame_count: 3,
        source_dofs,
        fdf,
        segment_frames: 2,
        initial_pose: vec![0.0; source_dofs as usize],
        column_order,
    }
}

fn predictive_file(residuals: Vec<i32>) -> SibFile {
    let columns = vec![ColumnCoding { step_code: 0, predictor: Predictor::Previous, model: 1 }; 2];
    let body = SegmentBody::Predictive { columns, floats: vec![], residuals, coder: ResidualCoder::Rans };
    let segment = Segment { first_frame: 1, rows: 2, anchor: None, table: vec![], body };
    SibFile { header: header(2, vec![0, 1], 0), skeleton: None, segments: vec![segment], ancillary: vec![] }
}

// ---------------------------------------------------------------------------------
// One test per fixed panic

/// `to_bytes_unchecked` on a predictive segment whose residuals do not fill its rows
/// (the rANS coder asserts on the count): it writes a segment without a stream.
#[test]
fn to_bytes_unchecked_on_a_predictive_segment_with_too_few_residuals() {
    let file = predictive_file(vec![1, 2, 3]); // 2 rows x 2 columns need 4
    let bytes = file.to_bytes_unchecked();
    assert!(bytes.starts_with(&format::SIGNATURE));
    assert_eq!(file.segments[0].payload_len(&file.header), format::predictive_payload_len(2, 0, 2, false, 0));
    let e = file.write().unwrap_err();
    assert_eq!(e.code, ErrorCode::BadLength);
    // The same model with 4 residuals writes and decodes.
    let good = predictive_file(vec![1, 2, 3, 4]);
    let bytes = good.write().expect("a consistent model");
    assert_eq!(decode(&bytes, DecoderOptions::default()).unwrap().frames, good.frames());
}

/// `frames()` on models whose parts do not fit: total, stopping before the first
/// segment that does not fit; `try_frames` names the problem.
#[test]
fn frames_of_inconsistent_models() {
    // Too few residuals.
    let file = predictive_file(vec![1]);
    assert_eq!(file.frames(), vec![0.0, 0.0], "the initial pose only");
    let e = file.try_frames().unwrap_err();
    assert_eq!((e.code, e.offset), (ErrorCode::BadLength, 0));
    assert!(e.message.contains("segment 0"), "{e}");
    // An index past the table.
    let body = SegmentBody::Dense { floats: vec![], indices: vec![0, 5, 0, 0] };
    let seg = Segment { first_frame: 1, rows: 2, anchor: None, table: vec![1.0], body };
    let file = SibFile { header: header(2, vec![0, 1], 0), skeleton: None, segments: vec![seg], ancillary: vec![] };
    assert_eq!(file.frames().len(), 2);
    assert_eq!(file.try_frames().unwrap_err().code, ErrorCode::IndexOutOfRange);
    // A column order entry past the source DOFs, a short initial pose, fdf > m, a
    // short anchor, a sparse mask with too few values.
    let mut bad = file.clone();
    bad.header.column_order = vec![0, 7];
    assert!(bad.frames().is_empty());
    assert_eq!(bad.try_frames().unwrap_err().code, ErrorCode::BadDofMask);
    let mut bad = file.clone();
    bad.header.initial_pose.pop();
    assert!(bad.frames().is_empty());
    let mut bad = file.clone();
    bad.header.fdf = 3;
    assert_eq!(bad.try_frames().unwrap_err().code, ErrorCode::BadField);
    let mut bad = file.clone();
    bad.segments[0].anchor = Some(vec![1.0]);
    assert_eq!(bad.frames().len(), 2);
    let mut bad = file;
    bad.segments[0].body = SegmentBody::Sparse { masks: vec![0b11, 0b01], floats: vec![], indices: vec![0] };
    assert_eq!(bad.frames().len(), 2);
    assert_eq!(bad.try_frames().unwrap_err().code, ErrorCode::BadLength);
}

/// `FileHeader::rows_of_segment` past the last segment (subtraction overflow).
#[test]
fn rows_of_segment_past_the_last_segment() {
    let h = header(2, vec![0, 1], 0);
    assert_eq!(h.rows_of_segment(0), 2);
    assert_eq!(h.rows_of_segment(1), 0);
    assert_eq!(h.rows_of_segment(usize::MAX), 0);
}

/// `FileHeader::dof_mask` with a column order entry past `source_dofs` (index out of
/// bounds): the entry sets no bit.
#[test]
fn dof_mask_with_a_column_past_the_source_dofs() {
    let h = header(3, vec![2, 9, 0xFFFF], 0);
    assert_eq!(h.dof_mask(), vec![0b100]);
    let bytes = SibFile { header: h, skeleton: None, segments: vec![], ancillary: vec![] }.to_bytes_unchecked();
    assert!(read_header(&bytes, &Limits::default()).is_err());
}

/// `FileHeader::default_dof_name(usize::MAX)` in the BAP profile (addition overflow).
#[test]
fn default_dof_name_of_the_largest_index() {
    let mut h = header(1, vec![0], 0);
    h.profile = Profile::Mpeg4Bap;
    assert_eq!(h.default_dof_name(0), "bap1");
    assert_eq!(h.default_dof_name(usize::MAX), format!("bap{}", usize::MAX as u128 + 1));
}

/// The size formulas with `F > m` (subtraction overflow) and huge counts
/// (multiplication overflow): 0 for the negative difference, saturation above.
#[test]
fn size_formulas_never_overflow() {
    assert_eq!(format::dense_payload_len(1, 2, 1, 3, 0, false), 12 + 3 * 8);
    assert_eq!(format::predictive_payload_len(1, 2, 1, false, 0), 12 + 8);
    assert_eq!(format::dense_payload_len(usize::MAX, 0, 2, usize::MAX, usize::MAX, true), usize::MAX);
    assert_eq!(format::sparse_payload_len(usize::MAX, 2, usize::MAX, usize::MAX, true, usize::MAX, usize::MAX), usize::MAX);
    assert_eq!(format::head_payload_len(usize::MAX, usize::MAX), usize::MAX);
    // Exact for the values of a valid header (spec 10's formulas by hand).
    assert_eq!(format::dense_payload_len(5, 2, 1, 4, 3, true), 12 + 20 + 12 + 4 * (8 + 3));
    assert_eq!(format::sparse_payload_len(9, 2, 3, 4, false, 2, 5), 12 + 16 + 3 * 2 + 8 + 10);
    assert_eq!(format::predictive_payload_len(6, 1, 3, true, 18), 12 + 24 + 15 + 12 + 18);
    assert_eq!(format::head_payload_len(10, 3), 24 + 2 + 6 + 40);
}

/// `format::bit` past the end of the mask (index out of bounds).
#[test]
fn bit_past_the_end_of_the_mask() {
    assert!(!format::bit(&[], 0));
    assert!(!format::bit(&[0xFF], 8));
    assert!(!format::bit(&[0xFF], usize::MAX));
    assert!(format::bit(&[0, 0b10], 9));
}

/// `parse_skel` with a `source_dofs` no file can have (capacity overflow).
#[test]
fn parse_skel_with_a_huge_source_dofs() {
    let skel = Skeleton { convention: Convention::Bvh, joints: vec![], cm_per_unit: None, degrees: true };
    assert!(write_skel(&skel, &[]).is_err());
    let e = parse_skel(&[0, 0, 1, 0, 0, 0, 0, 0], 100, usize::MAX, &Limits::default()).unwrap_err();
    assert_eq!(e.code, ErrorCode::BadSkeleton);
    assert!(dof_names_from_skeleton(&skel, 3).iter().all(Option::is_none));
}

/// `SibFile::write` of a predictive model with `fdf > coded_dofs` (subtraction
/// overflow in its residual check).
#[test]
fn write_with_fdf_above_coded_dofs() {
    let mut file = predictive_file(vec![0; 4]);
    file.header.fdf = 5;
    assert!(file.write().is_err());
    assert!(!file.to_bytes_unchecked().is_empty());
}

// ---------------------------------------------------------------------------------
// Arbitrary input into every public function

fn f32_any() -> impl Strategy<Value = f32> {
    prop_oneof![any::<f32>(), -4.0f32..4.0, Just(f32::MAX), Just(f32::NAN)]
}

fn body() -> impl Strategy<Value = SegmentBody> {
    let floats = || prop::collection::vec(f32_any(), 0..10);
    let indices = || prop::collection::vec(prop_oneof![0u16..4, any::<u16>()], 0..10);
    let column = (any::<u8>(), 0usize..3, prop_oneof![0u8..3, any::<u8>()]).prop_map(|(step_code, p, model)| ColumnCoding {
        step_code,
        predictor: Predictor::ALL[p],
        model,
    });
    prop_oneof![
        (floats(), indices()).prop_map(|(floats, indices)| SegmentBody::Dense { floats, indices }),
        (prop::collection::vec(any::<u8>(), 0..6), floats(), indices()).prop_map(|(masks, floats, indices)| SegmentBody::Sparse { masks, floats, indices }),
        (prop::collection::vec(column, 0..5), floats(), prop::collection::vec(prop_oneof![-3i32..3, any::<i32>()], 0..12), any::<bool>()).prop_map(
            |(columns, floats, residuals, prefix)| SegmentBody::Predictive {
                columns,
                floats,
                residuals,
                coder: if prefix { ResidualCoder::Prefix } else { ResidualCoder::Rans }
            }
        ),
    ]
}

fn segment() -> impl Strategy<Value = Segment> {
    (
        prop_oneof![1u32..4, any::<u32>()],
        prop_oneof![0u16..4, any::<u16>()],
        prop::option::of(prop::collection::vec(f32_any(), 0..6)),
        prop::collection::vec(f32_any(), 0..5),
        body(),
    )
        .prop_map(|(first_frame, rows, anchor, table, body)| Segment { first_frame, rows, anchor, table, body })
}

fn model() -> impl Strategy<Value = SibFile> {
    (
        (0u8..3, 0u8..20, prop_oneof![1u32..6, any::<u32>()], 0u16..6, 0u16..5, prop_oneof![1u16..4, any::<u16>()]),
        prop::collection::vec(prop_oneof![0u16..6, any::<u16>()], 0..6),
        prop::collection::vec(f32_any(), 0..7),
        prop::collection::vec(segment(), 0..4),
        prop::collection::vec((0usize..4, any::<[u8; 4]>(), prop::collection::vec(any::<u8>(), 0..8)), 0..2),
    )
        .prop_map(|((profile, index_bits, frame_count, source_dofs, fdf, segment_frames), column_order, initial_pose, segments, anc)| {
            let header = FileHeader {
                version_minor: 1,
                profile: Profile::from_code(profile).unwrap_or(Profile::Generic),
                // Profile code 2 (no profile) stands for a masked pose of either length.
                columns_sorted: false,
                pose_masked: profile == 2,
                index_bits,
                frame_rate: FrameRate::new(30, 1),
                frame_count,
                source_dofs,
                fdf,
                segment_frames,
                column_order,
                initial_pose,
            };
            let ancillary = anc.into_iter().map(|(after_segments, chunk_type, data)| sibap::AncillaryChunk { after_segments, chunk_type, data }).collect();
            SibFile { header, skeleton: None, segments, ancillary }
        })
}

/// Every entry point of the decoder on `bytes`, strict and recovering, whole and in
/// pieces, push and pull.
fn decode_everything(bytes: &[u8]) {
    for opts in [DecoderOptions::default(), DecoderOptions::default().with_recovery(Recovery::ResumeAtAnchor).with_limits(Limits::small())] {
        let whole = decode(bytes, opts);
        if let Ok(h) = read_header(bytes, &opts.limits) {
            let mut out = vec![0f32; (h.frame_count as usize * h.source_dofs as usize).min(1 << 20)];
            let _ = decode_into(bytes, &mut out, opts);
        }
        let _ = list_chunks(bytes, &opts.limits);
        let mut dec = StreamDecoder::new(opts);
        let mut frames = Vec::new();
        let mut input = bytes;
        let pulled = loop {
            match dec.update(input) {
                Err(e) => break Err(e),
                Ok((used, Progress::NeedMore)) => {
                    assert_eq!(used, input.len());
                    break dec.finish();
                }
                Ok((used, Progress::Event(e))) => {
                    input = &input[used..];
                    if let sibap::Event::Frame { values, .. } = e {
                        frames.extend_from_slice(values);
                    }
                }
            }
        };
        if opts.recovery == Recovery::Strict {
            match (&whole, &pulled) {
                (Ok(d), Ok(())) => assert_eq!(d.frames.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), frames.iter().map(|v| v.to_bits()).collect::<Vec<_>>()),
                (Err(a), Err(b)) => assert_eq!(a, b),
                (a, b) => panic!("decode {a:?} but update {b:?}"),
            }
        }
        let mut dec = StreamDecoder::new(opts);
        for piece in bytes.chunks(3) {
            if dec.feed(piece, &mut |_| {}).is_err() {
                break;
            }
        }
        let _ = dec.finish();
    }
    let _ = SibFile::read(bytes, &Limits::default());
    let _ = conformance::reference_outcome(bytes);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    /// The model's functions on arbitrary (mostly inconsistent) models, and the
    /// readers on the bytes they give.
    #[test]
    fn model_functions_are_total(file in model(), s in any::<usize>(), k in any::<usize>()) {
        let bytes = file.to_bytes_unchecked();
        prop_assert!(bytes.starts_with(&format::SIGNATURE));
        let frames = file.frames();
        match file.try_frames() {
            Ok(all) => prop_assert_eq!(all.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), frames.iter().map(|v| v.to_bits()).collect::<Vec<_>>()),
            Err(e) => prop_assert_eq!(e.offset, 0),
        }
        if file.header.source_dofs > 0 {
            prop_assert_eq!(frames.len() % file.header.source_dofs as usize, 0);
        }
        for seg in &file.segments {
            let _ = seg.payload_len(&file.header);
            let _ = seg.mode();
        }
        if let Ok(written) = file.write() {
            // What `write` accepts decodes to the model's frames.
            let d = decode(&written, DecoderOptions::default().with_limits(Limits::unlimited())).expect("write validated it");
            prop_assert_eq!(d.frames.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), frames.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
        }
        let h = &file.header;
        let _ = (h.coded_dofs(), h.index_width(), h.segment_count(), h.rows_of_segment(s), h.dof_mask(), h.head_payload_len(), h.default_dof_name(k));
        let _ = (h.pose_mask(), h.stored_pose_values(), h.masking_saves(), h.pose_value_offset(k), h.profile_byte());
        decode_everything(&bytes);
    }

    /// The decoder's entry points on arbitrary bytes behind a valid signature.
    #[test]
    fn decoders_are_total_on_arbitrary_bytes(tail in prop::collection::vec(any::<u8>(), 0..300), signature in any::<bool>()) {
        let mut bytes = if signature { format::SIGNATURE.to_vec() } else { vec![] };
        bytes.extend_from_slice(&tail);
        decode_everything(&bytes);
    }

    /// The size formulas and mask helpers on any arguments.
    #[test]
    fn format_functions_are_total(a in any::<usize>(), b in any::<usize>(), c in any::<usize>(), d in any::<usize>(), e in any::<usize>(), w in any::<usize>(),
                                  anchored in any::<bool>(), bits in any::<u8>(), n in any::<u32>(), nd in any::<u16>(),
                                  mask in prop::collection::vec(any::<u8>(), 0..4)) {
        let _ = format::dense_payload_len(a, b, w, c, d, anchored);
        let _ = format::sparse_payload_len(a, w, b, c, anchored, d, e);
        let _ = format::predictive_payload_len(a, b, c, anchored, d);
        let _ = format::head_payload_len(a, b);
        let _ = format::index_width(bits);
        let _ = format::segment_count(n, nd);
        let _ = format::bit(&mask, a);
        let _ = format::padding_is_zero(&mask, a);
        let _ = FrameRate::new(n, n).fps();
    }

    /// `skel` parsing and writing, error codes and the runner core on any input.
    #[test]
    fn skel_errors_and_runner_are_total(payload in prop::collection::vec(any::<u8>(), 0..120), dofs in any::<usize>(), text in ".{0,40}", number in any::<u8>()) {
        if let Ok((skel, levels)) = parse_skel(&payload, 0, dofs, &Limits::default()) {
            let again = write_skel(&skel, &levels).expect("a parsed skeleton writes");
            prop_assert_eq!(again, payload);
            let _ = dof_names_from_skeleton(&skel, dofs.min(1 << 16));
        }
        let _ = ErrorCode::from_name(&text);
        if let Some(code) = ErrorCode::from_number(number) {
            prop_assert_eq!(code.number(), number);
            prop_assert_eq!(ErrorCode::from_name(code.name()), Some(code));
            let _ = conformance::code_token(code);
        }
        let _ = conformance::find_error_code(&text);
        let _ = conformance::find_error_code(&format!("{text} BAD_CRC at byte {number}{text}"));
    }
}
