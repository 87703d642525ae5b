//! The predictive encoder writes SIB 1.2's masked initial pose (spec 4, R-HEAD-15)
//! and SIB 1.3's sorted columns (R-HEAD-16) when together they save at least
//! `MIN_LAYOUT_SAVING` bytes, with `version_minor` 3 (sorted) or 2 (masked only,
//! [ENC-3]); `-0.0` initial values are stored. The v1.0 encoder never uses them (its
//! files are for every SIB decoder).

use sibap::format::{self, FileHeader, FrameRate, Profile};
use sibap::{decode, DecoderOptions, Limits, SibFile};
use sibap_encoder::predictive::{encode_predictive, PredictiveOptions};
use sibap_encoder::{encode, EncodeOptions, Encoded};
use sibap_testkit::corpus;

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The masked file decodes (both readers) to the encoder's reconstruction, its
/// `HEAD` has the masked length, and the same model unmasked is exactly
/// `4(M - p) - ceil(M/8)` bytes longer.
fn check_masked(name: &str, out: &Encoded) -> (usize, usize) {
    let h = &out.file.header;
    assert!(h.pose_masked, "{name}: a BAP gesture's initial pose is mostly +0.0, so it is masked");
    let sorted = if h.columns_sorted { format::COLUMNS_SORTED } else { 0 };
    let minor = if h.columns_sorted { format::VERSION_MINOR_SORTED_COLUMNS } else { format::VERSION_MINOR_MASKED_POSE };
    assert_eq!(h.version_minor, minor, "{name}: a masked pose says 1.2, sorted columns 1.3");
    assert_eq!(out.bytes[16 + 2], h.profile as u8 | format::POSE_MASKED | sorted, "{name}: profile byte");
    let dec = decode(&out.bytes, DecoderOptions::default()).expect("decodes");
    assert_eq!(bits(&dec.frames), bits(&out.decoded), "{name}: the nom decoder gives the encoder's frames");
    let model = SibFile::read(&out.bytes, &Limits::default()).expect("the model reads it");
    assert_eq!(bits(&model.frames()), bits(&out.decoded), "{name}: the binrw model agrees");
    let (src, p) = (h.source_dofs as usize, h.stored_pose_values());
    let head_len = u32::from_le_bytes(out.bytes[8..12].try_into().unwrap()) as usize;
    let order = if h.columns_sorted { 0 } else { 2 * h.coded_dofs() };
    assert_eq!(head_len, 24 + 2 * src.div_ceil(8) + order + 4 * p, "{name}: masked HEAD length");
    let mut plain = out.file.clone();
    plain.header.pose_masked = false;
    let plain = plain.write().unwrap();
    assert_eq!(plain.len() - out.bytes.len(), 4 * (src - p) - src.div_ceil(8), "{name}: bytes saved");
    assert_eq!(bits(&decode(&plain, DecoderOptions::default()).unwrap().frames), bits(&out.decoded));
    (plain.len(), out.bytes.len())
}

#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn bap_gestures_are_written_with_a_masked_initial_pose() {
    let c = corpus();
    for g in ["bof", "bye", "clap", "hi", "nak"] {
        let m = sibap_motion::load(&c.join(format!("bap/{g}.bap")), None, None).unwrap();
        let v1 = encode(&m, &EncodeOptions::fixed(0, 30, 0.1)).unwrap();
        assert_eq!(v1.file.header.profile, Profile::Mpeg4Bap);
        assert!(!v1.file.header.pose_masked && v1.file.header.version_minor == 0, "{g}: the v1.0 encoder keeps SIB 1.0");
        let pred = encode_predictive(&m, &PredictiveOptions::default()).unwrap();
        let (a, b) = check_masked(&format!("{g} (predictive)"), &pred);
        assert!(a - b >= sibap_encoder::MIN_LAYOUT_SAVING, "{g}: saves {} bytes", a - b);
        // Sorting the gesture's columns saves 2 bytes per coded DOF, and the file
        // decodes to the same frames with the order written out.
        let h = &pred.file.header;
        assert!(h.columns_sorted && h.column_order_is_sorted(), "{g}: a predictive gesture's columns are sorted");
        let mut listed = pred.file.clone();
        listed.header.columns_sorted = false;
        let listed = listed.write().unwrap();
        assert_eq!(listed.len() - pred.bytes.len(), 2 * h.coded_dofs(), "{g}: sorting saves the column order");
        assert_eq!(bits(&decode(&listed, DecoderOptions::default()).unwrap().frames), bits(&pred.decoded));
    }
}

fn header(pose: Vec<f32>) -> FileHeader {
    FileHeader {
        version_minor: 0,
        profile: Profile::Generic,
        columns_sorted: false,
        pose_masked: false,
        index_bits: 8,
        frame_rate: FrameRate::new(30, 1),
        frame_count: 1,
        source_dofs: pose.len() as u16,
        fdf: 0,
        segment_frames: 1,
        column_order: vec![],
        initial_pose: pose,
    }
}

#[test]
fn the_predictive_encoder_uses_the_compact_layouts_only_when_they_save_enough() {
    use sibap_encoder::{predictive_head_layout as layout, HeadLayout};
    let (masked, sorted, both) = (
        HeadLayout { pose_masked: true, columns_sorted: false },
        HeadLayout { pose_masked: false, columns_sorted: true },
        HeadLayout { pose_masked: true, columns_sorted: true },
    );
    // M = 64, an 8-byte mask: 18 +0.0 save 64 bytes (masked), 17 save 60 (not).
    let mut pose = vec![1.0f32; 64];
    pose[..17].fill(0.0);
    assert!(header(pose.clone()).masking_saves());
    assert_eq!(layout(64, &pose, 0), HeadLayout::default());
    // ... unless sorting 2 coded columns saves the 4 bytes missing: then both.
    assert_eq!(layout(64, &pose, 1), HeadLayout::default());
    assert_eq!(layout(64, &pose, 2), both);
    pose[17] = 0.0;
    assert_eq!(layout(64, &pose, 0), masked);
    // No +0.0 to mask: sorting alone must save 64 bytes, 32 coded columns.
    let pose = vec![1.0f32; 64];
    assert_eq!(layout(64, &pose, 31), HeadLayout::default());
    assert_eq!(layout(64, &pose, 32), sorted);
}

#[test]
fn masking_pays_only_when_enough_values_are_plus_zero() {
    // M = 16: the mask costs 2 bytes, each +0.0 saves 4: one +0.0 is enough.
    let mut pose = vec![1.0f32; 16];
    assert!(!header(pose.clone()).masking_saves());
    pose[3] = 0.0;
    assert!(header(pose.clone()).masking_saves());
    // -0.0 is not +0.0: it must be stored, so it saves nothing.
    pose[3] = -0.0;
    assert!(!header(pose.clone()).masking_saves());
    // M = 64: an 8-byte mask; two +0.0 save exactly 8, which is not smaller.
    let mut pose = vec![1.0f32; 64];
    pose[0] = 0.0;
    pose[1] = 0.0;
    assert!(!header(pose.clone()).masking_saves());
    pose[2] = 0.0;
    assert!(header(pose).masking_saves());
}

#[test]
fn a_negative_zero_initial_value_survives_the_masked_encoding() {
    // The demo walk with two initial values forced to -0.0 and to +0.0 in a DOF the
    // encoder keeps: the decoded frame 0 keeps the sign.
    let mut m = sibap_motion::demo::walk();
    let d = m.dof_count();
    for (k, v) in m.values[..d].iter_mut().enumerate() {
        if k % 3 == 0 {
            *v = -0.0;
        } else if k % 3 == 1 {
            *v = 0.0;
        }
    }
    assert!(!encode(&m, &EncodeOptions::fixed(0, 30, 0.1)).unwrap().file.header.pose_masked, "v1.0 never masks");
    {
        let out = encode_predictive(&m, &PredictiveOptions::default()).unwrap();
        let h = &out.file.header;
        assert!(h.pose_masked);
        let dec = decode(&out.bytes, DecoderOptions::default()).unwrap();
        assert_eq!(bits(&dec.frames[..h.source_dofs as usize]), bits(&h.initial_pose), "frame 0 is the header's pose, -0.0 included");
        assert_eq!(bits(&dec.frames), bits(&out.decoded));
        assert!(h.initial_pose.iter().any(|v| v.to_bits() == (-0.0f32).to_bits()), "some -0.0 reaches the header");
    }
}
