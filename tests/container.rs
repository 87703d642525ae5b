//! Properties of the SIB container: both readers agree, streaming equals whole-file
//! decoding, the canonical writer round-trips, sizes match the spec's formulas, and
//! every error code of spec section 9 is produced.

use arbitrary::Unstructured;
use proptest::prelude::*;
use sibap::format::{self, CodingMode, FileHeader, Profile, SIGNATURE};
use sibap::FrameRate;
use sibap::{decode, decode_into, DecodeIntoError, DecoderOptions, ErrorCode, Event, Limits, Recovery, Segment, SegmentBody, SibFile, StreamDecoder};
use sibap_fuzzing::synth::arbitrary_file;

type Outcome = Result<Vec<u32>, (ErrorCode, u64)>;

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The nom decoder's result.
fn via_decoder(bytes: &[u8], limits: Limits) -> Outcome {
    decode(bytes, DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict)).map(|d| bits(&d.frames)).map_err(|e| (e.code, e.offset))
}

/// The binrw model's result.
fn via_model(bytes: &[u8], limits: Limits) -> Outcome {
    SibFile::read(bytes, &limits).map(|f| bits(&f.frames())).map_err(|e| (e.code, e.offset))
}

/// Feed `bytes` in pieces of the given sizes (cycled), collecting frames.
fn via_stream(bytes: &[u8], pieces: &[usize], limits: Limits) -> Outcome {
    let mut dec = StreamDecoder::new(DecoderOptions::default().with_limits(limits).with_recovery(Recovery::Strict));
    let mut frames = Vec::new();
    let mut rest = bytes;
    let mut k = 0;
    while !rest.is_empty() {
        let n = pieces[k % pieces.len()].clamp(1, rest.len());
        k += 1;
        let (piece, tail) = rest.split_at(n);
        rest = tail;
        let r = dec.feed(piece, &mut |ev| {
            if let Event::Frame { values, .. } = ev {
                frames.extend(bits(values));
            }
        });
        if let Err(e) = r {
            return Err((e.code, e.offset));
        }
    }
    dec.finish().map_err(|e| (e.code, e.offset))?;
    Ok(frames)
}

fn one_joint_skeleton() -> sibap::Skeleton {
    use sibap::skel::*;
    Skeleton {
        convention: Convention::Bvh,
        joints: vec![Joint {
            name: "root".into(),
            parent: None,
            offset: [0.0; 3],
            axis: [0.0; 3],
            axis_order: EulerOrder::XYZ,
            channels: vec![Channel { kind: ChannelKind::Xrotation, dof: 0 }],
            end_site: Some([0.0, 1.0, 0.0]),
        }],
        cm_per_unit: None,
        degrees: true,
    }
}

fn model_from(seed: &[u8]) -> Option<SibFile> {
    arbitrary_file(&mut Unstructured::new(seed)).ok()
}

/// A small dense file: M = 5 (DOF 3 uncoded), b = 8, n = 9, n_d = 4, F = 1, anchors on segment 1.
fn sample() -> SibFile {
    let header = FileHeader {
        version_minor: 0,
        profile: Profile::Generic,
        columns_sorted: false,
        pose_masked: false,
        index_bits: 8,
        frame_rate: FrameRate::new(30, 1),
        frame_count: 9,
        source_dofs: 5,
        fdf: 1,
        segment_frames: 4,
        column_order: vec![2, 0, 1, 4],
        initial_pose: vec![1.0, 2.0, 3.0, 4.0, 5.0],
    };
    let seg = |first: u32, rows: u16, anchor: Option<Vec<f32>>| {
        let r = rows as usize;
        let body = SegmentBody::Dense { floats: (0..r).map(|i| i as f32 * 0.25).collect(), indices: (0..r * 3).map(|i| (i % 3) as u16).collect() };
        Segment { first_frame: first, rows, anchor, table: vec![-0.5, 0.125, 2.0], body }
    };
    SibFile { header, skeleton: None, segments: vec![seg(1, 4, None), seg(5, 4, Some(vec![10.0, 20.0, 30.0, 40.0]))], ancillary: vec![] }
}

fn sparse_sample() -> SibFile {
    let mut f = sample();
    let m = 4;
    let rows = 4usize;
    let masks: Vec<u8> = vec![0b1011, 0b0110, 0b0000, 0b1111];
    let (mut floats, mut indices) = (vec![], vec![]);
    for &mk in &masks {
        for j in 0..m {
            if mk >> j & 1 == 1 {
                if j < 1 {
                    floats.push(0.75);
                } else {
                    indices.push((j % 3) as u16);
                }
            }
        }
    }
    f.segments[1].body = SegmentBody::Sparse { masks, floats, indices };
    assert_eq!(f.segments[1].rows as usize, rows);
    f
}

#[test]
fn sample_files_are_valid_and_decode_by_hand() {
    let bytes = sample().write().expect("valid");
    let frames = decode(&bytes, DecoderOptions::default()).unwrap().frames;
    // Frame 1: P[2] += 0.0 (float), P[0] += t[0], P[1] += t[1], P[4] += t[2].
    assert_eq!(&frames[5..10], &[1.0 - 0.5, 2.0 + 0.125, 3.0, 4.0, 5.0 + 2.0]);
    // Frame 5 starts from the anchor: P[2]=10, P[0]=20, P[1]=30, P[4]=40; DOF 3 stays 4.0.
    let f5 = &frames[25..30];
    assert_eq!(f5, &[20.0 - 0.5, 30.0 + 0.125, 10.0, 4.0, 40.0 + 2.0]);
    let sparse = sparse_sample().write().expect("valid sparse");
    assert_eq!(via_decoder(&sparse, Limits::default()), via_model(&sparse, Limits::default()));
    // The sparse segment by hand (columns 0..4 are DOFs 2, 0, 1, 4; the float is 0.75;
    // the index columns 1, 2, 3 use table entries 0.125, 2.0, -0.5), from the anchor
    // P[2]=10, P[0]=20, P[1]=30, P[4]=40, with row masks 0b1011, 0b0110, 0, 0b1111.
    let frames = decode(&sparse, DecoderOptions::default()).unwrap().frames;
    assert_eq!(bits(&frames[..25]), bits(&decode(&bytes, DecoderOptions::default()).unwrap().frames[..25]), "segment 0 is the dense sample's");
    #[rustfmt::skip]
    let want = [
        20.125, 30.0, 10.75, 4.0, 39.5, // columns 0, 1, 3
        20.25, 32.0, 10.75, 4.0, 39.5,  // columns 1, 2
        20.25, 32.0, 10.75, 4.0, 39.5,  // nothing: dropped values change nothing
        20.375, 34.0, 11.5, 4.0, 39.0,  // every column
    ];
    assert_eq!(bits(&frames[25..]), bits(&want));
}

#[test]
fn dense_size_matches_the_spec_formula_and_the_papers_eq5() {
    // Full tables (L = 2^b), no anchors, no skel: the paper's eq. (5) up to the stated constants.
    for (n, nd, f, b) in [(61u32, 20u16, 2u16, 8u8), (50, 7, 0, 8), (12, 1, 4, 8), (30, 29, 1, 9), (2, 5, 3, 8)] {
        let m = 4usize;
        let w = (b as usize).div_ceil(8);
        let mut file = sample();
        file.header.frame_count = n;
        file.header.segment_frames = nd;
        file.header.fdf = f;
        file.header.index_bits = b;
        file.segments.clear();
        let segs = format::segment_count(n, nd);
        for s in 0..segs {
            let rows = file.header.rows_of_segment(s);
            let table = vec![0.0f32; 1 << b];
            let body = SegmentBody::Dense { floats: vec![0.0; rows * f as usize], indices: vec![0; rows * (m - f as usize)] };
            file.segments.push(Segment { first_frame: 1 + (s * nd as usize) as u32, rows: rows as u16, anchor: None, table, body });
        }
        let bytes = file.write().unwrap();
        let (mm, ms) = (m, 5usize);
        let seg_head = 4 * (1usize << b) + 24;
        let seg_mot = |r: usize| r * (4 * f as usize + w * (mm - f as usize));
        let full = (n as usize - 1) / nd as usize;
        let last_rows = (n as usize - 1) - full * nd as usize;
        let mut expect = 56 + ms.div_ceil(8) + 2 * mm + 4 * ms + full * (seg_head + seg_mot(nd as usize));
        if last_rows > 0 {
            expect += seg_head + seg_mot(last_rows);
        }
        assert_eq!(bytes.len(), expect, "n={n} nd={nd} F={f} b={b}");
    }
}

#[test]
fn sparse_size_matches_its_formula() {
    // Spec section 10: size = 56 + ceil(M/8) + 2m + 4M + sum over segments of (12 + payload),
    // with section 5.1's dense payload 12 + 4m*a + 4L + r*(4F + w*(m - F)) and section
    // 5.2's sparse payload 12 + 4m*a + 4L + r*ceil(m/8) + 4*P_f + w*P_i, written out
    // here with the sample's numbers (not the crate's formulas): M = 5, m = 4, F = 1,
    // b = 8 so w = 1, L = 3, r = 4 rows in both segments, the second one anchored.
    let (big_m, m, f, w, l, r) = (5usize, 4usize, 1usize, 1usize, 3usize, 4usize);
    let dense = 12 + 4 * l + r * (4 * f + w * (m - f));
    // The sparse rows' masks are 0b1011, 0b0110, 0b0000, 0b1111: bit 0 (the float
    // column) is set twice, bits 1..3 (index columns) 2 + 2 + 0 + 3 times.
    let (p_f, p_i) = (2usize, 7usize);
    let sparse = 12 + 4 * m + 4 * l + r * m.div_ceil(8) + 4 * p_f + w * p_i;
    let expect = 56 + big_m.div_ceil(8) + 2 * m + 4 * big_m + (12 + dense) + (12 + sparse);
    assert_eq!((dense, sparse, expect), (52, 59, 220), "the hand computation");
    let file = sparse_sample();
    let SegmentBody::Sparse { masks, floats, indices } = &file.segments[1].body else { panic!("segment 1 is sparse") };
    assert_eq!((masks.as_slice(), floats.len(), indices.len()), (&[0b1011u8, 0b0110, 0b0000, 0b1111][..], p_f, p_i));
    assert_eq!(file.write().unwrap().len(), expect);
}

#[test]
fn decode_into_equals_decode_and_checks_the_buffer() {
    let bytes = sparse_sample().write().unwrap();
    let whole = decode(&bytes, DecoderOptions::default()).unwrap();
    let mut out = vec![0f32; whole.frames.len()];
    decode_into(&bytes, &mut out, DecoderOptions::default()).unwrap();
    assert_eq!(bits(&out), bits(&whole.frames));
    let mut short = vec![0f32; 3];
    assert!(matches!(decode_into(&bytes, &mut short, DecoderOptions::default()), Err(DecodeIntoError::OutputSize { .. })));
}

#[test]
fn streaming_one_byte_at_a_time_equals_whole_file() {
    for file in [sample(), sparse_sample()] {
        let bytes = file.write().unwrap();
        assert_eq!(via_stream(&bytes, &[1], Limits::default()), via_decoder(&bytes, Limits::default()));
    }
}

#[test]
fn streaming_emits_frames_before_the_file_ends() {
    let bytes = sample().write().unwrap();
    let mut dec = StreamDecoder::new(DecoderOptions::default());
    let mut frames = 0;
    // Everything except the DONE chunk (12 bytes): all 9 frames must already be out.
    dec.feed(&bytes[..bytes.len() - 12], &mut |ev| {
        if let Event::Frame { .. } = ev {
            frames += 1
        }
    })
    .unwrap();
    assert_eq!(frames, 9);
    assert!(!dec.is_done());
}

#[test]
fn a_failed_decoder_stays_failed() {
    let mut bytes = sample().write().unwrap();
    bytes[40] ^= 1;
    let mut dec = StreamDecoder::new(DecoderOptions::default());
    let first = dec.feed(&bytes, &mut |_| {}).unwrap_err();
    let again = dec.feed(&bytes, &mut |_| {}).unwrap_err();
    assert_eq!(first, again);
    assert_eq!(dec.finish().unwrap_err(), first);
}

#[test]
fn truncation_at_every_offset_is_an_error_from_both_readers() {
    let bytes = sparse_sample().write().unwrap();
    for cut in 0..bytes.len() {
        let a = via_decoder(&bytes[..cut], Limits::default());
        let b = via_model(&bytes[..cut], Limits::default());
        assert_eq!(a, b, "cut at {cut}");
        assert_eq!(a.unwrap_err(), (ErrorCode::Truncated, cut as u64), "cut at {cut}");
    }
}

#[test]
fn every_single_bit_flip_is_rejected_by_both_readers() {
    // The CRC covers every byte after the signature except the length fields; a flip
    // in a length makes the chunk framing fail (CRC, truncation or limits).
    let bytes = sparse_sample().write().unwrap();
    for i in 0..bytes.len() * 8 {
        let mut b = bytes.clone();
        b[i / 8] ^= 1 << (i % 8);
        let a = via_decoder(&b, Limits::default());
        assert_eq!(a, via_model(&b, Limits::default()), "bit {i}");
        assert!(a.is_err(), "bit {i} flip accepted");
    }
}

/// Rewrite the CRC of every chunk so that a deliberate field change is seen by the
/// field checks rather than by the checksum.
fn fix_crcs(bytes: &mut [u8]) {
    let mut at = 8;
    while at + 12 <= bytes.len() {
        let len = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
        if at + 12 + len > bytes.len() {
            break;
        }
        let crc = crc32fast::hash(&bytes[at + 4..at + 8 + len]);
        bytes[at + 8 + len..at + 12 + len].copy_from_slice(&crc.to_le_bytes());
        at += 12 + len;
    }
}

fn chunk(ty: &[u8; 4], payload: &[u8]) -> Vec<u8> {
    let mut v = (payload.len() as u32).to_le_bytes().to_vec();
    v.extend_from_slice(ty);
    v.extend_from_slice(payload);
    let mut h = crc32fast::Hasher::new();
    h.update(ty);
    h.update(payload);
    v.extend_from_slice(&h.finalize().to_le_bytes());
    v
}

/// Offset of the first byte of HEAD's payload, of the first SEGM chunk, of its payload.
const HEAD_PAYLOAD: usize = 16;

fn first_segm(bytes: &[u8]) -> usize {
    let head_len = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
    8 + 12 + head_len
}

fn expect_code(bytes: &[u8], code: ErrorCode) {
    expect_code_with(bytes, code, Limits::default());
}

fn expect_code_with(bytes: &[u8], code: ErrorCode, limits: Limits) {
    let a = via_decoder(bytes, limits);
    assert_eq!(a, via_model(bytes, limits), "readers disagree");
    assert_eq!(a.as_ref().unwrap_err().0, code, "got {a:?}");
}

#[test]
fn every_error_code_is_produced() {
    let good = sample().write().unwrap();
    let mut seen = std::collections::BTreeSet::new();
    let mut check = |bytes: &[u8], code: ErrorCode| {
        expect_code(bytes, code);
        seen.insert(code);
    };
    let patched = |f: &dyn Fn(&mut Vec<u8>)| {
        let mut b = good.clone();
        f(&mut b);
        fix_crcs(&mut b);
        b
    };
    let s = first_segm(&good);
    check(b"GIF89a\0\0\0\0", ErrorCode::BadSignature);
    check(&good[..good.len() - 1], ErrorCode::Truncated);
    check(&patched(&|b| b[12] = b'1'), ErrorCode::BadChunkType);
    let mut crc = good.clone();
    crc[HEAD_PAYLOAD] ^= 0x40;
    check(&crc, ErrorCode::BadCrc);
    // A SEGM where HEAD should be.
    let mut missing = SIGNATURE.to_vec();
    missing.extend_from_slice(&good[s..]);
    check(&missing, ErrorCode::MissingHeader);
    let head = good[8..s].to_vec();
    let dup = [&good[..s], &head[..], &good[s..]].concat();
    check(&dup, ErrorCode::DuplicateHeader);
    // skel after a SEGM.
    let mut with_skel = sample();
    with_skel.skeleton = Some((one_joint_skeleton(), vec![1]));
    let skel_bytes = with_skel.write().unwrap();
    let skel_at = first_segm(&skel_bytes);
    let skel_len = u32::from_le_bytes(skel_bytes[skel_at..skel_at + 4].try_into().unwrap()) as usize;
    let skel_chunk = skel_bytes[skel_at..skel_at + 12 + skel_len].to_vec();
    let late = [
        &good[..s + 12 + u32::from_le_bytes(good[s..s + 4].try_into().unwrap()) as usize],
        &skel_chunk[..],
        &good[s + 12 + u32::from_le_bytes(good[s..s + 4].try_into().unwrap()) as usize..],
    ]
    .concat();
    check(&late, ErrorCode::ChunkOrder);
    let unknown = [&good[..s], &chunk(b"ZZZZ", b"x")[..], &good[s..]].concat();
    check(&unknown, ErrorCode::UnknownCriticalChunk);
    check(&[&good[..], b"x"].concat(), ErrorCode::TrailingData);
    // DONE right after HEAD.
    check(&[&good[..s], &chunk(b"DONE", b"")[..]].concat(), ErrorCode::FrameCount);
    check(&patched(&|b| b[HEAD_PAYLOAD] = 2), ErrorCode::UnsupportedVersion);
    check(&patched(&|b| b[HEAD_PAYLOAD + 2] = 9), ErrorCode::BadField);
    check(&patched(&|b| b[s + 8 + 7] = 0x80), ErrorCode::BadField);
    // HEAD claims one more source DOF than its payload holds.
    check(&patched(&|b| b[HEAD_PAYLOAD + 16] = 6), ErrorCode::BadLength);
    check(&patched(&|b| b[HEAD_PAYLOAD + 24] |= 0x80), ErrorCode::BadDofMask);
    // column_order[1] := column_order[0].
    check(&patched(&|b| b[HEAD_PAYLOAD + 24 + 1 + 2] = b[HEAD_PAYLOAD + 24 + 1]), ErrorCode::BadDofMask);
    check(&patched(&|b| b[HEAD_PAYLOAD + 24 + 1 + 8 + 3] = 0x7F), ErrorCode::NonFinite);
    check(&patched(&|b| b[s + 8] = 2), ErrorCode::SegmentOrder);
    check(&patched(&|b| b[s + 8 + 4] = 3), ErrorCode::BadRowCount);
    check(&patched(&|b| b[s + 8 + 6] = 7), ErrorCode::UnknownCodingMode);
    check(&patched(&|b| b[s + 8 + 9] = 2), ErrorCode::BadTableLen);
    // First index of the first row := 3 (table has 3 entries).
    check(&patched(&|b| b[s + 8 + 12 + 12 + 4] = 3), ErrorCode::IndexOutOfRange);
    // A table entry near f32::MAX added 4 times overflows.
    let mut big = sample();
    big.segments[0].table[2] = f32::MAX;
    check(&big.to_bytes_unchecked(), ErrorCode::Overflow);
    let mut bad_skel = with_skel.to_bytes_unchecked();
    bad_skel[skel_at + 8] = 9; // convention
    fix_crcs(&mut bad_skel);
    check(&bad_skel, ErrorCode::BadSkeleton);
    // SIB 1.1: a predictive segment whose first rANS state is below 2^16.
    let mut pred = sample();
    let columns = vec![sibap::predictive::ColumnCoding { step_code: 128, predictor: sibap::predictive::Predictor::Slope, model: 7 }; 3];
    for seg in &mut pred.segments {
        seg.table.clear();
        seg.body = SegmentBody::Predictive {
            columns: columns.clone(),
            floats: vec![0.5; 4],
            residuals: (0..12).map(|i| i % 5 - 2).collect(),
            coder: Default::default(),
        };
    }
    let pred_bytes = pred.write().unwrap();
    let ps = first_segm(&pred_bytes);
    // SEGM payload: 12 fixed, 3 x 3 column bytes, 4 x 4 floats, then the stream's states.
    let state0 = ps + 8 + 12 + 9 + 16;
    let mut bad_state = pred_bytes.clone();
    bad_state[state0 + 2..state0 + 4].copy_from_slice(&[0, 0]);
    fix_crcs(&mut bad_state);
    check(&bad_state, ErrorCode::BadStream);
    expect_code_with(&good, ErrorCode::LimitExceeded, Limits::default().with_max_frames(8));
    seen.insert(ErrorCode::LimitExceeded);
    let missing_codes: Vec<_> = ErrorCode::ALL.iter().filter(|c| !seen.contains(c)).collect();
    assert!(missing_codes.is_empty(), "no test produces {missing_codes:?}");
}

#[test]
fn hostile_counts_fail_fast_without_big_allocations() {
    // HEAD claims 16M frames x 1024 DOFs; the file is tiny. The limit rejects it
    // before any allocation, and a chunk length of 4 GiB is refused before buffering.
    let mut b = sample().write().unwrap();
    b[HEAD_PAYLOAD + 12..HEAD_PAYLOAD + 16].copy_from_slice(&((1u32 << 24) + 1).to_le_bytes());
    fix_crcs(&mut b);
    expect_code(&b, ErrorCode::LimitExceeded);
    let mut huge = SIGNATURE.to_vec();
    huge.extend_from_slice(&u32::MAX.to_le_bytes());
    huge.extend_from_slice(b"HEAD");
    let mut dec = StreamDecoder::new(DecoderOptions::default());
    assert_eq!(dec.feed(&huge, &mut |_| {}).unwrap_err().code, ErrorCode::LimitExceeded);
}

#[test]
fn recovery_resumes_at_the_next_anchor_and_reports_lost_frames() {
    let file = sample();
    let clean = file.write().unwrap();
    let want = decode(&clean, DecoderOptions::default()).unwrap().frames;
    let mut broken = clean.clone();
    let s = first_segm(&broken);
    broken[s + 8 + 14] ^= 0xFF; // inside segment 0's table: CRC mismatch
    let strict = decode(&broken, DecoderOptions::default()).unwrap_err();
    assert_eq!(strict.code, ErrorCode::BadCrc);
    let mut lost = vec![];
    let mut got = vec![];
    let mut dec = StreamDecoder::new(DecoderOptions::default().with_limits(Limits::default()).with_recovery(Recovery::ResumeAtAnchor));
    dec.feed(&broken, &mut |ev| match ev {
        Event::Lost { first_frame, count } => lost.push((first_frame, count)),
        Event::Frame { index, values } => got.push((index, bits(values))),
        _ => {}
    })
    .unwrap();
    dec.finish().unwrap();
    assert_eq!(lost, vec![(1, 4)]);
    let m = 5;
    let indices: Vec<u32> = got.iter().map(|g| g.0).collect();
    assert_eq!(indices, vec![0, 5, 6, 7, 8]);
    for (i, f) in &got {
        assert_eq!(f, &bits(&want[*i as usize * m..(*i as usize + 1) * m]), "frame {i}");
    }
}

#[test]
fn model_round_trip_and_decoders_agree_on_many_seeds() {
    // Deterministic sweep in addition to the proptest below.
    for seed in 0..300u32 {
        let data: Vec<u8> = (0..512u32).map(|i| (i.wrapping_mul(2654435761).wrapping_add(seed.wrapping_mul(40503)) >> 13) as u8).collect();
        let Some(model) = model_from(&data) else { continue };
        let bytes = model.write().unwrap_or_else(|e| panic!("seed {seed}: synth model invalid: {e}"));
        let back = SibFile::read(&bytes, &Limits::default()).unwrap();
        assert_eq!(back.to_bytes_unchecked(), bytes, "seed {seed}");
        assert_eq!(via_decoder(&bytes, Limits::default()), Ok(bits(&model.frames())), "seed {seed}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn valid_models_round_trip_to_identical_bytes_and_frames(seed in proptest::collection::vec(any::<u8>(), 64..1024)) {
        if let Some(model) = model_from(&seed) {
            let bytes = model.write().expect("synth models are valid");
            let back = SibFile::read(&bytes, &Limits::default()).unwrap();
            prop_assert_eq!(&back, &model);
            prop_assert_eq!(back.write().unwrap(), bytes.clone());
            prop_assert_eq!(via_decoder(&bytes, Limits::default()), Ok(bits(&model.frames())));
        }
    }

    #[test]
    fn streaming_in_random_pieces_equals_whole_buffer(seed in proptest::collection::vec(any::<u8>(), 64..1024),
                                                       pieces in proptest::collection::vec(1usize..64, 1..8)) {
        if let Some(model) = model_from(&seed) {
            let bytes = model.write().unwrap();
            prop_assert_eq!(via_stream(&bytes, &pieces, Limits::default()), via_decoder(&bytes, Limits::default()));
        }
    }

    #[test]
    fn both_readers_agree_on_mutated_files(seed in proptest::collection::vec(any::<u8>(), 64..512),
                                            edits in proptest::collection::vec((any::<u16>(), any::<u8>()), 1..4),
                                            fix in any::<bool>(), cut in any::<u16>()) {
        if let Some(model) = model_from(&seed) {
            let mut bytes = model.write().unwrap();
            for (at, v) in edits {
                let i = at as usize % bytes.len();
                bytes[i] = v;
            }
            if fix {
                fix_crcs(&mut bytes);
            }
            if cut % 4 == 0 {
                bytes.truncate(cut as usize % (bytes.len() + 1));
            }
            let small = Limits::small();
            let a = via_decoder(&bytes, small);
            prop_assert_eq!(&a, &via_model(&bytes, small));
            prop_assert_eq!(&a, &via_stream(&bytes, &[3, 1, 7], small));
        }
    }
}

#[test]
fn mode_names_are_stable() {
    assert_eq!(CodingMode::from_code(0), Some(CodingMode::Dense));
    assert_eq!(CodingMode::from_code(1), Some(CodingMode::Sparse));
    assert_eq!(CodingMode::from_code(2), Some(CodingMode::Predictive));
    assert_eq!(CodingMode::from_code(3), Some(CodingMode::PredictivePrefix));
    assert_eq!(CodingMode::from_code(4), None);
    for code in 0..=3 {
        let mode = CodingMode::from_code(code).unwrap();
        assert_eq!(mode as u8, code);
        assert_eq!(mode.is_predictive(), code >= 2);
    }
    let names: Vec<&str> = (0..=3).map(|c| CodingMode::from_code(c).unwrap().name()).collect();
    assert_eq!(names, ["dense", "sparse", "predictive", "prefix"]);
    assert_eq!(ErrorCode::from_name("BAD_CRC"), Some(ErrorCode::BadCrc));
    for c in ErrorCode::ALL {
        assert_eq!(ErrorCode::from_name(c.name()), Some(c));
    }
}

// ---------------------------------------------------------------------------------
// Issue 17: the writer stays within the default limits ([ENC-2], C7/C8), values equal
// to a limit are accepted (R-LIMIT-1, 16 MiB chunks built at test time), and the skel
// writer refuses what the reader rejects (C4).

/// Limits above every default: what `write_with` takes for a non-portable file.
fn generous() -> Limits {
    Limits::unlimited()
}

fn header_of(n: u32, src: u16, coded: u16, fdf: u16, nd: u16, bits: u8) -> FileHeader {
    FileHeader {
        version_minor: 0,
        profile: Profile::Generic,
        columns_sorted: false,
        pose_masked: false,
        index_bits: bits,
        frame_rate: FrameRate::new(30, 1),
        frame_count: n,
        source_dofs: src,
        fdf,
        segment_frames: nd,
        column_order: (0..coded).collect(),
        initial_pose: vec![0.0; src as usize],
    }
}

/// Dense segments for `h` whose values are all zero (floats and index 0), table `table_len` zeros.
fn zero_segments(h: &FileHeader, table_len: usize, anchored: bool) -> Vec<Segment> {
    let (n, nd, m, f) = (h.frame_count as usize, h.segment_frames as usize, h.coded_dofs(), h.fdf as usize);
    (0..(n - 1).div_ceil(nd))
        .map(|s| {
            let first = 1 + s * nd;
            let rows = nd.min(n - first);
            Segment {
                first_frame: first as u32,
                rows: rows as u16,
                anchor: anchored.then(|| vec![0.0; m]),
                table: vec![0.0; table_len],
                body: SegmentBody::Dense { floats: vec![0.0; rows * f], indices: vec![0; rows * (m - f)] },
            }
        })
        .collect()
}

#[test]
fn write_refuses_files_over_the_default_limits() {
    // n = 2^24 + 1 frames (M = 1, m = 0): over max_frames.
    let h = header_of((1 << 24) + 1, 1, 0, 0, 65535, 8);
    let segments = zero_segments(&h, 0, false);
    let big_n = SibFile { header: h, skeleton: None, segments, ancillary: vec![] };
    let e = big_n.write().unwrap_err();
    assert_eq!(e.code, ErrorCode::LimitExceeded, "{e}");
    let bytes = big_n.write_with(&generous()).expect("a non-portable file is written on request");
    assert_eq!(via_decoder(&bytes, Limits::default()).unwrap_err().0, ErrorCode::LimitExceeded);
    // One dense segment payload of 2^24 + 12 bytes (M = m = F = 1024, 4096 rows): over max_chunk_bytes.
    let h = header_of(4097, 1024, 1024, 1024, 4096, 8);
    let segments = zero_segments(&h, 0, false);
    assert_eq!(segments[0].payload_len(&h), (1 << 24) + 12);
    let big_segment = SibFile { header: h, skeleton: None, segments, ancillary: vec![] };
    let e = big_segment.write().unwrap_err();
    assert_eq!(e.code, ErrorCode::LimitExceeded, "{e}");
    assert!(big_segment.write_with(&generous()).is_ok());
}

#[test]
fn chunks_of_exactly_16_mib_are_accepted() {
    let mib = 1usize << 20;
    // (a) an ancillary chunk of exactly 2^24 bytes after HEAD is skipped.
    let good = sample().write().unwrap();
    let want = via_decoder(&good, Limits::default()).unwrap();
    let at = first_segm(&good);
    let with_anc = |len: usize| {
        let mut b = good[..at].to_vec();
        b.extend_from_slice(&chunk(b"zzzz", &vec![0u8; len]));
        b.extend_from_slice(&good[at..]);
        b
    };
    let big = with_anc(16 * mib);
    assert_eq!(via_decoder(&big, Limits::default()).as_ref(), Ok(&want));
    assert_eq!(via_model(&big, Limits::default()).as_ref(), Ok(&want));
    assert_eq!(via_stream(&big, &[mib], Limits::default()).as_ref(), Ok(&want));
    // (b) one byte more: LIMIT_EXCEEDED at the chunk, before its payload is awaited.
    let over = with_anc(16 * mib + 1);
    let framing = &over[..at + 8];
    assert_eq!(via_decoder(framing, Limits::default()), Err((ErrorCode::LimitExceeded, at as u64)));
    assert_eq!(via_model(framing, Limits::default()), Err((ErrorCode::LimitExceeded, at as u64)));
    let mut dec = StreamDecoder::new(DecoderOptions::default().with_recovery(Recovery::Strict));
    let r = dec.feed(framing, &mut |_| {});
    assert_eq!(r.map_err(|e| (e.code, e.offset)), Err((ErrorCode::LimitExceeded, at as u64)), "reported on the framing bytes alone");
    // (c) a dense SEGM payload of exactly 2^24 bytes: M = m = F = 1024, b = 16,
    // n = 4032, n_d = 4031, anchored, L = 65533.
    let h = header_of(4032, 1024, 1024, 1024, 4031, 16);
    let segments = zero_segments(&h, 65533, true);
    assert_eq!(segments.len(), 1);
    assert_eq!(segments[0].payload_len(&h), 16 * mib);
    let file = SibFile { header: h, skeleton: None, segments, ancillary: vec![] };
    let bytes = file.write().expect("a 16 MiB segment is within the default limits");
    let frames = via_decoder(&bytes, Limits::default()).unwrap();
    assert_eq!(frames.len(), 4032 * 1024);
    assert!(frames.iter().all(|&b| b == 0));
    assert_eq!(via_model(&bytes, Limits::default()).as_ref(), Ok(&frames));
    assert_eq!(via_stream(&bytes, &[mib], Limits::default()).as_ref(), Ok(&frames));
}

#[test]
fn skel_writer_refuses_what_the_reader_rejects() {
    use sibap::skel::{write_skel, ChannelKind};
    let ok = one_joint_skeleton();
    assert!(write_skel(&ok, &[1]).is_ok());
    for cm in [f32::from_bits(1), f32::from_bits(0x007F_FFFF), -1.0, f32::NAN, f32::INFINITY] {
        let s = sibap::Skeleton { cm_per_unit: Some(cm), ..ok.clone() };
        assert!(write_skel(&s, &[1]).is_err(), "cm_per_unit {cm:e}");
    }
    for cm in [0.0, -0.0, f32::MIN_POSITIVE, 2.54] {
        let s = sibap::Skeleton { cm_per_unit: Some(cm), ..ok.clone() };
        assert!(write_skel(&s, &[1]).is_ok(), "cm_per_unit {cm:e}");
    }
    let mut twice = ok.clone();
    twice.joints[0].channels.push(sibap::skel::Channel { kind: ChannelKind::Xrotation, dof: 1 });
    assert!(write_skel(&twice, &[1]).is_err(), "a kind twice in a joint");
    let mut names = ok.clone();
    let mut child = names.joints[0].clone();
    child.parent = Some(0);
    child.channels.clear();
    names.joints.push(child.clone());
    assert!(write_skel(&names, &[1, 2]).is_err(), "a repeated name");
    names.joints[1].name = "ROOT".into();
    assert!(write_skel(&names, &[1, 2]).is_ok(), "names differing in case are distinct");
    // The validating writer cannot produce a file its own reader rejects.
    let mut f = sample();
    f.skeleton = Some((twice, vec![1]));
    assert_eq!(f.write().unwrap_err().code, ErrorCode::BadSkeleton);
}
