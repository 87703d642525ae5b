//! SIB 1.2 masked initial pose (spec 4, R-HEAD-14, R-HEAD-15): the canonical writer's
//! layout, round trips through both readers (the nom decoder, streaming too, and the
//! binrw model), the order of the checks 12a, 12b, 15a and 16 with their offsets, and
//! files without the flag unchanged.

use arbitrary::Unstructured;
use sibap::format::{self, FileHeader, Profile, POSE_MASKED};
use sibap::FrameRate;
use sibap::{decode, read_header, DecoderOptions, ErrorCode, Event, Limits, Recovery, Segment, SegmentBody, SibFile, StreamDecoder};
use sibap_fuzzing::synth::arbitrary_file;

type Outcome = Result<Vec<u32>, (ErrorCode, u64)>;

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn via_decoder(bytes: &[u8]) -> Outcome {
    decode(bytes, DecoderOptions::default().with_recovery(Recovery::Strict)).map(|d| bits(&d.frames)).map_err(|e| (e.code, e.offset))
}

fn via_model(bytes: &[u8]) -> Outcome {
    SibFile::read(bytes, &Limits::default()).map(|f| bits(&f.frames())).map_err(|e| (e.code, e.offset))
}

fn via_stream(bytes: &[u8], piece: usize) -> Outcome {
    let mut dec = StreamDecoder::new(DecoderOptions::default().with_recovery(Recovery::Strict));
    let mut frames = Vec::new();
    for chunk in bytes.chunks(piece) {
        dec.feed(chunk, &mut |ev| {
            if let Event::Frame { values, .. } = ev {
                frames.extend(bits(values));
            }
        })
        .map_err(|e| (e.code, e.offset))?;
    }
    dec.finish().map_err(|e| (e.code, e.offset))?;
    Ok(frames)
}

/// Both readers (and the streaming decoder) give the same outcome; returns it.
fn agreed(bytes: &[u8]) -> Outcome {
    let d = via_decoder(bytes);
    assert_eq!(d, via_model(bytes), "the nom decoder and the binrw model disagree");
    for piece in [1, 5, 64] {
        assert_eq!(d, via_stream(bytes, piece), "streaming in pieces of {piece}");
    }
    d
}

/// A BAP-shaped file: M = 20 (3 mask bytes, 4 padding bits), DOFs 3, 7, 12 and 19
/// coded, initial values nonzero at 0, 7 and 19 and -0.0 at 12; one dense segment.
fn bap_file(masked: bool) -> SibFile {
    let mut pose = vec![0.0f32; 20];
    pose[0] = 1.5;
    pose[7] = -2.25;
    pose[12] = -0.0;
    pose[19] = 90.0;
    let header = FileHeader {
        version_minor: if masked { format::VERSION_MINOR_MASKED_POSE } else { 0 },
        profile: Profile::Mpeg4Bap,
        columns_sorted: false,
        pose_masked: masked,
        index_bits: 8,
        frame_rate: FrameRate::new(30, 1),
        frame_count: 4,
        source_dofs: 20,
        fdf: 1,
        segment_frames: 3,
        column_order: vec![12, 3, 19, 7],
        initial_pose: pose,
    };
    let body = SegmentBody::Dense { floats: vec![0.5, -0.0, 0.25], indices: vec![0, 1, 2, 2, 1, 0, 1, 1, 1] };
    let seg = Segment { first_frame: 1, rows: 3, anchor: None, table: vec![-0.0, 1.0, -3.5], body };
    SibFile { header, skeleton: None, segments: vec![seg], ancillary: vec![] }
}

// Payload layout of `bap_file(true)`: dof_mask 24..27, column_order 27..35,
// pose_mask 35..38 (bits 0, 7, 12, 19), values 38..54.
const POSE_MASK_AT: usize = 35;
const VALUES_AT: usize = 38;
const HEAD_AT: u64 = 16;

#[test]
fn the_masked_layout_is_mask_then_the_values_of_its_set_bits() {
    let f = bap_file(true);
    let bytes = f.write().expect("valid");
    let p = &bytes[16..16 + f.header.head_payload_len()];
    assert_eq!(p.len(), 24 + 3 + 8 + 3 + 16, "24 + ceil(M/8) + 2m + ceil(M/8) + 4p");
    assert_eq!(p[2], POSE_MASKED | 1, "profile byte: MPEG-4 BAP with bit 7");
    assert_eq!(p[1], 2, "version 1.2");
    assert_eq!(&p[POSE_MASK_AT..VALUES_AT], &[0b1000_0001, 0b0001_0000, 0b0000_1000], "bits 0, 7, 12 (-0.0 is stored), 19");
    let values: Vec<u32> = p[VALUES_AT..].chunks(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect();
    assert_eq!(values, bits(&[1.5, -2.25, -0.0, 90.0]));
    assert_eq!(f.header.pose_value_offset(12), Some(VALUES_AT + 8));
    assert_eq!(f.header.pose_value_offset(1), None, "+0.0 is not stored");
    let total = bytes.len();
    let unmasked = bap_file(false).write().expect("valid");
    assert_eq!(unmasked.len() - total, 4 * 20 - (3 + 16), "the mask costs ceil(M/8) and saves 4 per +0.0");
}

#[test]
fn masked_and_unmasked_files_decode_to_the_same_frames_in_every_reader() {
    let masked = bap_file(true).write().expect("valid");
    let plain = bap_file(false).write().expect("valid");
    let a = agreed(&masked).expect("masked decodes");
    let b = agreed(&plain).expect("unmasked decodes");
    assert_eq!(a, b, "the flag changes the layout only");
    assert_eq!(a[..20], bits(&bap_file(false).header.initial_pose)[..], "frame 0 is the full pose, -0.0 kept");
    let h = read_header(&masked, &Limits::default()).unwrap();
    assert!(h.pose_masked && h.profile == Profile::Mpeg4Bap);
    assert_eq!(h, bap_file(true).header, "read_header gives the model's header back");
    let m = SibFile::read(&masked, &Limits::default()).unwrap();
    assert_eq!(m.header, bap_file(true).header);
    assert_eq!(m.write().unwrap(), masked, "the canonical writer reproduces the masked file");
}

#[test]
fn files_without_the_flag_are_unchanged() {
    let plain = bap_file(false).write().expect("valid");
    let p = &plain[16..];
    assert_eq!(p[2], 1, "profile byte without bit 7");
    assert_eq!(u32::from_le_bytes(plain[8..12].try_into().unwrap()) as usize, format::head_payload_len(20, 4));
    assert_eq!(format::head_payload_len(20, 4), 24 + 3 + 8 + 80);
}

#[test]
fn a_stored_zero_and_every_bit_set_are_valid() {
    // A writer may set a bit whose value is +0.0 (spec 4): the readers must count
    // bits, not nonzero values. Build it by hand from the canonical masked file.
    let mut bytes = bap_file(true).write().unwrap();
    let mut p = bytes[16..16 + 54].to_vec();
    p[POSE_MASK_AT] |= 0b10; // DOF 1: +0.0, now stored
    p.splice(VALUES_AT + 4..VALUES_AT + 4, 0.0f32.to_le_bytes());
    bytes = rebuild_head(&bytes, &p);
    assert_eq!(agreed(&bytes), agreed(&bap_file(false).write().unwrap()));
}

/// `file` with its HEAD payload replaced by `payload` (length and CRC recomputed).
fn rebuild_head(file: &[u8], payload: &[u8]) -> Vec<u8> {
    let old = u32::from_le_bytes(file[8..12].try_into().unwrap()) as usize;
    let mut out = file[..8].to_vec();
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(b"HEAD");
    out.extend_from_slice(payload);
    let mut crc = crc32fast::Hasher::new();
    crc.update(b"HEAD");
    crc.update(payload);
    out.extend_from_slice(&crc.finalize().to_le_bytes());
    out.extend_from_slice(&file[8 + 12 + old..]);
    out
}

/// The masked file's HEAD payload after `edit`, checked to fail in every reader with
/// `code` at payload offset `at`.
fn fails(edit: impl Fn(&mut Vec<u8>), code: ErrorCode, at: usize) {
    let bytes = bap_file(true).write().unwrap();
    let mut p = bytes[16..16 + 54].to_vec();
    edit(&mut p);
    let bytes = rebuild_head(&bytes, &p);
    assert_eq!(agreed(&bytes), Err((code, HEAD_AT + at as u64)));
    assert_eq!(read_header(&bytes, &Limits::default()).map_err(|e| (e.code, e.offset)).map(|_| ()), Err((code, HEAD_AT + at as u64)));
}

#[test]
fn the_profile_bits_below_the_flag_are_checked_as_before() {
    fails(|p| p[2] = 0x82, ErrorCode::BadField, 2);
    fails(|p| p[2] = 0xFF, ErrorCode::BadField, 2);
    fails(|p| p[2] = 0x02, ErrorCode::BadField, 2);
    // Profile 1's range of M is read from bits 0-6.
    fails(|p| p[16..18].copy_from_slice(&297u16.to_le_bytes()), ErrorCode::BadField, 16);
    // Generic + flag is fine.
    let bytes = bap_file(true).write().unwrap();
    let mut p = bytes[16..16 + 54].to_vec();
    p[2] = 0x80;
    assert!(agreed(&rebuild_head(&bytes, &p)).is_ok());
}

#[test]
fn masked_lengths_12a_then_12b() {
    // 12a: the payload ends inside the pose mask (or before it).
    fails(|p| p.truncate(POSE_MASK_AT + 2), ErrorCode::BadLength, 0);
    fails(|p| p.truncate(POSE_MASK_AT), ErrorCode::BadLength, 0);
    // 12a comes after the fixed fields: fdf > m is still BAD_FIELD.
    fails(
        |p| {
            p.truncate(POSE_MASK_AT + 1);
            p[20..22].copy_from_slice(&9u16.to_le_bytes());
        },
        ErrorCode::BadField,
        20,
    );
    // 12b: one short, one long, the unmasked length.
    fails(|p| p.truncate(53), ErrorCode::BadLength, 0);
    fails(|p| p.push(0), ErrorCode::BadLength, 0);
    fails(|p| p.resize(24 + 3 + 8 + 80, 0), ErrorCode::BadLength, 0);
    // p counts only the first M bits: a padding bit with a value for it is a length error.
    fails(
        |p| {
            p[POSE_MASK_AT + 2] |= 0x10;
            p.extend_from_slice(&1.0f32.to_le_bytes());
        },
        ErrorCode::BadLength,
        0,
    );
    // The length is checked before the dof_mask (step 12 before 13).
    fails(
        |p| {
            p[26] |= 0x80;
            p.pop();
        },
        ErrorCode::BadLength,
        0,
    );
}

#[test]
fn masked_order_13_14_15_15a_16() {
    // 13: dof_mask padding, before the pose mask's padding.
    fails(
        |p| {
            p[26] |= 0x80;
            p[POSE_MASK_AT + 2] |= 0x80;
        },
        ErrorCode::BadDofMask,
        24,
    );
    // 15 before 15a: a repeated column_order entry.
    fails(
        |p| {
            p[29..31].copy_from_slice(&12u16.to_le_bytes());
            p[POSE_MASK_AT + 2] |= 0x80;
        },
        ErrorCode::BadDofMask,
        29,
    );
    // 15a: pose_mask padding (bit 23 is in the mask's last byte), at its first byte.
    fails(|p| p[POSE_MASK_AT + 2] |= 0x80, ErrorCode::BadDofMask, POSE_MASK_AT);
    // 15a before 16.
    fails(
        |p| {
            p[POSE_MASK_AT + 2] |= 0x10;
            p[VALUES_AT..VALUES_AT + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        },
        ErrorCode::BadDofMask,
        POSE_MASK_AT,
    );
    // 16: each stored value at its own offset (the third stored is DOF 12).
    fails(|p| p[VALUES_AT + 8..VALUES_AT + 12].copy_from_slice(&f32::INFINITY.to_le_bytes()), ErrorCode::NonFinite, VALUES_AT + 8);
    fails(|p| p[VALUES_AT + 12..VALUES_AT + 16].copy_from_slice(&0xFF80_0001u32.to_le_bytes()), ErrorCode::NonFinite, VALUES_AT + 12);
}

#[test]
fn p_zero_stores_no_value() {
    let mut f = bap_file(true);
    f.header.initial_pose = vec![0.0; 20];
    let bytes = f.write().unwrap();
    assert_eq!(f.header.head_payload_len(), 24 + 3 + 8 + 3);
    let frames = agreed(&bytes).unwrap();
    assert!(frames[..20].iter().all(|&b| b == 0));
}

#[test]
fn a_masked_pose_of_the_wrong_length_is_refused_by_the_writer() {
    let mut f = bap_file(true);
    f.header.initial_pose.pop();
    assert_eq!(f.write().map_err(|e| e.code), Err(ErrorCode::BadLength));
}

#[test]
fn arbitrary_models_masked_decode_as_unmasked() {
    // Every valid model of the fuzzing generator, with some initial values zeroed
    // (+0.0 and -0.0), written both ways: same frames in every reader.
    let mut checked = 0;
    for seed in 0..300u64 {
        let noise: Vec<u8> = (0..4096u64).map(|i| (i.wrapping_mul(0x9E37_79B9).wrapping_add(seed * 0x1F3D_5B79) >> 7) as u8).collect();
        let Ok(mut model) = arbitrary_file(&mut Unstructured::new(&noise)) else { continue };
        for (k, v) in model.header.initial_pose.iter_mut().enumerate() {
            match (k as u64 + seed) % 3 {
                0 => *v = 0.0,
                1 if k % 2 == 0 => *v = -0.0,
                _ => {}
            }
        }
        model.header.pose_masked = false;
        let Ok(plain) = model.write() else { continue };
        model.header.pose_masked = true;
        let masked = model.write().expect("masking a valid model keeps it valid");
        let want = agreed(&plain);
        assert_eq!(agreed(&masked), want, "seed {seed}");
        let h = &model.header;
        let expect_len = format::head_payload_len_of(h.source_dofs as usize, h.coded_dofs(), h.columns_sorted, Some(h.stored_pose_values()));
        assert_eq!(u32::from_le_bytes(masked[8..12].try_into().unwrap()) as usize, expect_len);
        checked += 1;
    }
    assert!(checked > 100, "{checked} models checked");
}

#[test]
fn the_validator_finds_a_masked_subnormal_where_it_is_stored_and_warns_about_the_version() {
    // A +0.0 stored for DOF 1 (the file's own mask counts, not the values) and a
    // subnormal for DOF 7: the subnormal is the third stored value.
    let mut f = bap_file(true);
    f.header.initial_pose[7] = f32::from_bits(1);
    let bytes = f.write().unwrap();
    let mut p = bytes[16..16 + 54].to_vec();
    p[POSE_MASK_AT] |= 0b10;
    p.splice(VALUES_AT + 4..VALUES_AT + 4, 0.0f32.to_le_bytes());
    let bytes = rebuild_head(&bytes, &p);
    let r = sibap::validator::validate(&bytes);
    assert!(r.valid, "{:?}", r.issues);
    let sub = r.issues.iter().find(|i| i.code == "I_SUBNORMAL_VALUES").expect("subnormal reported");
    assert_eq!(sub.offset, HEAD_AT + (VALUES_AT + 8) as u64);
    assert!(!r.issues.iter().any(|i| i.code == "W_MASKED_POSE_BEFORE_1_2" || i.code == "I_MINOR_VERSION"), "{:?}", r.issues);
    // The same file saying 1.1: the warning, at version_minor.
    let mut p2 = p.clone();
    p2[1] = 1;
    let r = sibap::validator::validate(&rebuild_head(&bytes, &p2));
    let w = r.issues.iter().find(|i| i.code == "W_MASKED_POSE_BEFORE_1_2").expect("warning");
    assert_eq!(w.offset, HEAD_AT + 1);
    assert!(sibap::validator::ISSUE_CODES.iter().any(|(c, _, _)| *c == "W_MASKED_POSE_BEFORE_1_2"));
}
