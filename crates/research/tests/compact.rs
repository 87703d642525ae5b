//! The candidate compact container (`sibap_research::compact`, issue 14 part 4): it
//! decodes to the SIB file's frames, its layout is the one
//! docs/proposals/compact-container.md tables, it is smaller than the baseline on
//! every corpus BAP file, and no input makes its reader panic.

use proptest::prelude::*;
use sibap::format::{FrameRate, Profile};
use sibap::model::{Segment, SegmentBody};
use sibap::predictive::{ColumnCoding, Predictor};
use sibap::{FileHeader, Limits, SibFile};
use sibap_encoder::predictive::{encode_predictive, PredictiveOptions};
use sibap_encoder::{encode, EncodeOptions};
use sibap_research::compact::{decode, expand, to_compact, CompactError, StreamChoice, MAGIC};
use sibap_research::evaluation::lever_baseline_at_def_of;

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// A file whose CRC-32 is recomputed after `edit`, so that the edit reaches the
/// fields behind the checksum.
fn recrc(mut bytes: Vec<u8>, edit: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
    bytes.truncate(bytes.len() - 4);
    edit(&mut bytes);
    let crc = crc32fast::hash(&bytes);
    bytes.extend_from_slice(&crc.to_le_bytes());
    bytes
}

/// One MPEG-4 BAP file: M = 40 source DOFs, DOF 38 coded, its initial value stored,
/// 5 frames in one predictive segment whose residuals are `q`.
fn tiny_file(q: [i32; 4], model: u8) -> SibFile {
    let header = FileHeader {
        version_minor: 3,
        profile: Profile::Mpeg4Bap,
        columns_sorted: true,
        pose_masked: true,
        index_bits: 8,
        frame_rate: FrameRate::new(25, 1),
        frame_count: 5,
        source_dofs: 40,
        fdf: 0,
        segment_frames: 480,
        column_order: vec![38],
        initial_pose: (0..40).map(|k| if k == 38 { 1.5 } else { 0.0 }).collect(),
    };
    let body = SegmentBody::Predictive {
        columns: vec![ColumnCoding { step_code: 128, predictor: Predictor::Previous, model }],
        floats: vec![],
        residuals: q.to_vec(),
        coder: sibap::predictive::ResidualCoder::Rans,
    };
    let segment = Segment { first_frame: 1, rows: 4, anchor: None, table: vec![], body };
    SibFile { header, skeleton: None, segments: vec![segment], ancillary: vec![] }
}

/// The layout table of the proposal, byte by byte, on a file small enough to write
/// out by hand: the header fields, the gap list of the coded DOF, the pose list, the
/// last segment without a length, then the CRC.
#[test]
fn a_tiny_file_has_the_tabled_layout() {
    let file = tiny_file([0, 0, 0, 0], 5);
    let sib = file.write().expect("a valid file");
    let c = to_compact(&sib, StreamChoice::Prefix).expect("compacts");
    let residuals = sibap_research::prefix_mode::encode_stream(&[ColumnCoding { step_code: 128, predictor: Predictor::Previous, model: 5 }], 4, &[0; 4]);
    let stream = &residuals[..residuals.len() - sibap_research::prefix_mode::STREAM_SLACK];
    assert_eq!(stream.len(), 1, "a run of 4 zeros is one code");
    let mut expected = MAGIC.to_vec();
    expected.extend_from_slice(&[
        0x01 | 0x02 | (2 << 3), // form: BAP, DOF list, pose list; b = 8, F = 0, rate_den = 1 implied
        25,                     // rate_num
        5,                      // frame_count
        40,                     // source_dofs
        1,                      // coded_dofs (DOF list: 2 bytes against a 5-byte mask)
        0xE0,
        0x03, // segment_frames 480, LEB128
        38,   // the coded DOF: gap 38
        1,
        38, // pose list: p = 1, gap 38 (3 bytes against a 5-byte mask)
    ]);
    expected.extend_from_slice(&1.5f32.to_le_bytes());
    expected.extend_from_slice(&[3, 128, 0, 5]); // mode 3 (no anchor), the column's step, predictor, model
    expected.extend_from_slice(stream);
    let crc = crc32fast::hash(&expected);
    expected.extend_from_slice(&crc.to_le_bytes());
    assert_eq!(c.bytes, expected);
    // 4 magic + 10 header + 4 initial value + 4 segment fields + 1 stream + 4 CRC.
    assert_eq!(c.bytes.len(), 27);
    assert_eq!(bits(&decode(&c.bytes).expect("decodes")), bits(&sibap::decode(&sib, Default::default()).unwrap().frames));
    // The SIB 1.x file it stands for is the one it came from.
    assert_eq!(expand(&c.bytes, &Limits::default()).expect("expands"), sib);
}

fn corpus_bap_files() -> Vec<std::path::PathBuf> {
    let dir = sibap_testkit::corpus().join("bap");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("the BAP directory")
        .map(|e| e.expect("an entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "bap"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 14, "the corpus has its 14 BAP files: {files:?}");
    files
}

/// Every corpus BAP file, encoded as `sibap encode --predictive` does: the compact
/// file decodes to the SIB file's frames with either stream choice, writing it again
/// from its expansion gives the same bytes, and it is smaller than the baseline at
/// the same DEF on every file (what `examples/compact_container.rs` tables).
#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn compact_files_beat_the_baseline_on_every_corpus_bap_file() {
    for path in corpus_bap_files() {
        let name = path.display();
        let mut m = sibap_motion::load(&path, None, None).expect("loads");
        sibap_motion::units::resolve(&mut m, None);
        let out = encode_predictive(&m, &PredictiveOptions::default()).expect("encodes");
        let frames = sibap::decode(&out.bytes, Default::default()).expect("decodes").frames;
        let mut sizes = vec![];
        for choice in [StreamChoice::Rans, StreamChoice::Prefix, StreamChoice::Smaller] {
            let c = to_compact(&out.bytes, choice).expect("compacts");
            assert_eq!(bits(&decode(&c.bytes).expect("decodes")), bits(&frames), "{name} {choice:?}");
            let expanded = expand(&c.bytes, &Limits::default()).expect("expands");
            assert_eq!(to_compact(&expanded, choice).expect("compacts again").bytes, c.bytes, "{name} {choice:?}: not canonical");
            sizes.push(c.bytes.len());
        }
        assert!(sizes[2] <= sizes[0].min(sizes[1]), "{name}: the smaller stream per segment is no larger: {sizes:?}");
        let base = lever_baseline_at_def_of(&m, &out).expect("a reference").encoded.bytes.len();
        assert!(sizes[2] < base, "{name}: compact {} bytes, baseline {base}", sizes[2]);
    }
}

/// A SIB 1.0 file (dense and sparse rows, a `skel` chunk) compacts too: the skeleton is
/// left out and the frames are the same.
#[test]
fn a_v1_0_file_with_a_skeleton_compacts() {
    let motion = sibap_motion::demo::walk();
    let enc = encode(&motion, &EncodeOptions::fixed(2, 30, 0.1)).expect("encodes");
    assert!(enc.file.skeleton.is_some());
    let c = to_compact(&enc.bytes, StreamChoice::Smaller).expect("compacts");
    assert_eq!(c.dropped_ancillary, 1);
    assert_eq!(c.prefix_segments, 0, "no predictive segment to re-code");
    assert_eq!(bits(&decode(&c.bytes).expect("decodes")), bits(&enc.decoded));
    assert!(c.bytes.len() < enc.bytes.len());
}

#[test]
fn rejections_name_their_byte() {
    let sib = tiny_file([1, 0, 0, -1], 5).write().unwrap();
    let good = to_compact(&sib, StreamChoice::Prefix).unwrap().bytes;
    let limits = Limits::default();
    assert_eq!(expand(b"\x8aSIB\r\n\x1a\n", &limits), Err(CompactError::BadMagic));
    assert_eq!(expand(&good[..3], &limits), Err(CompactError::Truncated(3)));
    let mut flipped = good.clone();
    flipped[6] ^= 1;
    assert_eq!(expand(&flipped, &limits), Err(CompactError::BadCrc(good.len() - 4)));
    // Unknown form bit 7.
    assert_eq!(expand(&recrc(good.clone(), |b| b[4] |= 0x80), &limits), Err(CompactError::BadField { at: 4, what: "unknown form bits" }));
    // A byte after the stream (P-4): the last segment runs to the CRC.
    let long = recrc(good.clone(), |b| b.push(0));
    assert_eq!(expand(&long, &limits), Err(CompactError::BadStream(long.len() - 5)));
    // A set padding bit after the last code (P-4). The stream is the codes of 1, a
    // run of 2 zeros and -1 (symbols 2, 71, 1), which do not fill their last byte.
    let lengths = sibap_research::prefix_mode::code(5).lengths;
    let stream_bits: u32 = [2, 71, 1].iter().map(|&s| lengths[s] as u32).sum();
    assert_ne!(stream_bits % 8, 0, "the stream ends inside its byte");
    let stream_at = good.len() - 5;
    let padded = recrc(good.clone(), |b| b[stream_at] |= 1);
    assert_eq!(expand(&padded, &limits), Err(CompactError::BadStream(stream_at)));
    // A non-minimal varint (rate_num 25 as 0x99 0x00).
    let bloated = recrc(good.clone(), |b| {
        b.splice(5..6, [0x99, 0x00]);
    });
    assert_eq!(expand(&bloated, &limits), Err(CompactError::BadField { at: 5, what: "a varint longer than its shortest form" }));
    // Frames over the limit are refused before anything is allocated for them.
    let mut tight = Limits::default();
    tight.max_frames = 4;
    assert_eq!(expand(&good, &tight), Err(CompactError::BadField { at: 6, what: "frame_count above the limit" }));
}

/// A one-frame file has no segment, so nothing may stand between its header and the
/// CRC.
#[test]
fn a_file_without_segments_ends_at_its_crc() {
    let mut file = tiny_file([0; 4], 5);
    file.header.frame_count = 1;
    file.segments.clear();
    let sib = file.write().unwrap();
    let good = to_compact(&sib, StreamChoice::Smaller).unwrap().bytes;
    assert_eq!(expand(&good, &Limits::default()).unwrap(), sib);
    let at = good.len() - 4;
    let bad = recrc(good, |b| b.push(7));
    assert_eq!(expand(&bad, &Limits::default()), Err(CompactError::TrailingData(at)));
}

/// A run of zeros longer than the rows left is refused (P-2): a 4-row column whose
/// stream is one run of 8.
#[test]
fn a_run_past_the_last_row_is_refused() {
    let col = ColumnCoding { step_code: 128, predictor: Predictor::Previous, model: 5 };
    let run8 = sibap_research::prefix_mode::encode_stream(&[col], 8, &[0; 8]);
    let run8 = &run8[..run8.len() - sibap_research::prefix_mode::STREAM_SLACK];
    let good = to_compact(&tiny_file([0; 4], 5).write().unwrap(), StreamChoice::Prefix).unwrap().bytes;
    let at = good.len() - 5;
    let bad = recrc(good, |b| {
        b.truncate(at);
        b.extend_from_slice(run8);
    });
    assert_eq!(expand(&bad, &Limits::default()), Err(CompactError::BadStream(at)));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// Any bytes after the magic, with a correct CRC: the reader returns, and what it
    /// expands decodes or is refused by the reference decoder, without a panic.
    #[test]
    fn any_input_is_read_without_panic(body in proptest::collection::vec(any::<u8>(), 0..64)) {
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&body);
        let crc = crc32fast::hash(&bytes);
        bytes.extend_from_slice(&crc.to_le_bytes());
        let _ = decode(&bytes);
        let _ = decode(&bytes[..bytes.len() - 4]);
    }

    /// Mutations of valid files (every residual class, a byte changed and the CRC made
    /// right): never a panic, and a file that still expands decodes like its expansion.
    #[test]
    fn mutated_files_never_panic(q in proptest::array::uniform4(-70000i32..70000), model in 1u8..=240, at in any::<prop::sample::Index>(), v in any::<u8>()) {
        let sib = tiny_file(q, model).write().unwrap();
        let good = to_compact(&sib, StreamChoice::Prefix).unwrap().bytes;
        prop_assert_eq!(bits(&decode(&good).unwrap()), bits(&sibap::decode(&sib, Default::default()).unwrap().frames));
        let i = MAGIC.len() + at.index(good.len() - MAGIC.len() - 4);
        let bad = recrc(good, |b| b[i] = v);
        if let Ok(expanded) = expand(&bad, &Limits::default()) {
            let direct = sibap::decode(&expanded, Default::default()).map(|d| bits(&d.frames));
            prop_assert_eq!(decode(&bad).map(|f| bits(&f)).ok(), direct.ok());
        }
    }
}
