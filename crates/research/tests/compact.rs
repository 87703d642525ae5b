//! The compact container as the research tables use it (`sibap::compact`, SIB 1.5;
//! `examples/compact_container.rs`): a compact file decodes to the SIB file's frames,
//! it is smaller than the baseline on every corpus BAP file, its rejections are at
//! the bytes the spec names, and no input makes its reader panic. (The byte layout is
//! the format crate's own test.)

use proptest::prelude::*;
use sibap::compact::{self, Streams, MAGIC};
use sibap::format::{FrameRate, Profile};
use sibap::model::{Segment, SegmentBody};
use sibap::predictive::{ColumnCoding, Predictor, ResidualCoder};
use sibap::prefix::{encode_prefix_stream, PrefixCode};
use sibap::{ErrorCode, FileHeader, Limits, SibError, SibFile};
use sibap_encoder::predictive::{encode_predictive, PredictiveOptions};
use sibap_encoder::{encode, EncodeOptions};
use sibap_research::evaluation::lever_baseline_at_def_of;

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The frames of a compact file, as bit patterns.
fn frames(c: &[u8]) -> Result<Vec<u32>, SibError> {
    compact::decode(c, Default::default()).map(|d| bits(&d.frames))
}

fn code_at(r: Result<impl std::fmt::Debug, SibError>) -> (ErrorCode, u64) {
    let e = r.expect_err("a rejection");
    (e.code, e.offset)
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

const TINY_COLUMN: fn(u8) -> ColumnCoding = |model| ColumnCoding { step_code: 128, predictor: Predictor::Previous, model };

/// One SIB 1.4 MPEG-4 BAP file: M = 40 source DOFs, DOF 38 coded, its initial value
/// stored, 5 frames in one predictive segment (residuals `q`, rANS).
fn tiny_file(q: [i32; 4], model: u8) -> SibFile {
    let header = FileHeader {
        version_minor: 4,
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
    let body = SegmentBody::Predictive { columns: vec![TINY_COLUMN(model)], floats: vec![], residuals: q.to_vec(), coder: ResidualCoder::Rans };
    let segment = Segment { first_frame: 1, rows: 4, anchor: None, table: vec![], body };
    SibFile { header, skeleton: None, segments: vec![segment], ancillary: vec![] }
}

/// The compact file of `file` with its segment in mode 3.
fn tiny_compact(file: &SibFile) -> Vec<u8> {
    let w = compact::write(file, Streams::Smallest).expect("compacts");
    assert_eq!(w.prefix_segments, 1, "4 rows of one column: mode 3 is smaller than 16 bytes of rANS state");
    w.bytes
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

/// Every corpus BAP file, encoded as `sibap encode --predictive` does (mode 2): the
/// compact file of either stream choice decodes to the SIB file's frames (whole and
/// push-style), its expansion decodes to them too, writing it again from its
/// expansion gives the same bytes, mode 3 where smaller is no larger than mode 2
/// kept, and it is smaller than the baseline at the same DEF on every file (what
/// `examples/compact_container.rs` tables).
#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn compact_files_beat_the_baseline_on_every_corpus_bap_file() {
    for path in corpus_bap_files() {
        let name = path.display();
        let mut m = sibap_motion::load(&path, None, None).expect("loads");
        sibap_motion::units::resolve(&mut m, None);
        let out = encode_predictive(&m, &PredictiveOptions::default()).expect("encodes");
        let want = bits(&sibap::decode(&out.bytes, Default::default()).expect("decodes").frames);
        let file = SibFile::read(&out.bytes, &Limits::default()).expect("reads");
        let mut sizes = vec![];
        for streams in [Streams::Keep, Streams::Smallest] {
            let c = compact::write(&file, streams).expect("compacts");
            assert_eq!(c.dropped_chunks, 0, "{name}: a BAP file has no skeleton");
            assert!(compact::is_compact(&c.bytes));
            assert_eq!(frames(&c.bytes).expect("decodes"), want, "{name} {streams:?}");
            let mut pushed = vec![];
            compact::decode_events(&c.bytes, Default::default(), &mut |e| {
                if let sibap::Event::Frame { values, .. } = e {
                    pushed.extend(bits(values));
                }
            })
            .expect("decodes push-style");
            assert_eq!(pushed, want, "{name} {streams:?}: decode_events");
            let expanded = compact::expand(&c.bytes, &Limits::default()).expect("expands");
            assert!(expanded.len() <= compact::expansion_bound(c.bytes.len()), "{name} {streams:?}");
            assert_eq!(bits(&sibap::decode(&expanded, Default::default()).expect("the expansion decodes").frames), want, "{name} {streams:?}");
            let again = compact::write(&SibFile::read(&expanded, &Limits::default()).expect("reads"), streams).expect("compacts again");
            assert_eq!(again.bytes, c.bytes, "{name} {streams:?}: not canonical");
            if streams == Streams::Keep {
                assert_eq!(c.prefix_segments, 0, "{name}: the encoder writes mode 2");
            }
            sizes.push(c.bytes.len());
        }
        assert!(sizes[1] <= sizes[0], "{name}: the smaller stream per segment is no larger: {sizes:?}");
        let base = lever_baseline_at_def_of(&m, &out).expect("a reference").encoded.bytes.len();
        assert!(sizes[1] < base, "{name}: compact {} bytes, baseline {base}", sizes[1]);
    }
}

/// A SIB 1.0 file (dense and sparse rows, a `skel` chunk) compacts too: the skeleton is
/// left out and the frames are the same.
#[test]
fn a_v1_0_file_with_a_skeleton_compacts() {
    let motion = sibap_motion::demo::walk();
    let enc = encode(&motion, &EncodeOptions::fixed(2, 30, 0.1)).expect("encodes");
    assert!(enc.file.skeleton.is_some());
    let c = compact::write(&enc.file, Streams::Smallest).expect("compacts");
    assert_eq!(c.dropped_chunks, 1, "the skel chunk");
    assert_eq!(c.prefix_segments, 0, "no predictive segment to re-code");
    assert_eq!(frames(&c.bytes).expect("decodes"), bits(&enc.decoded));
    assert!(c.bytes.len() < enc.bytes.len());
}

/// The tiny file's expansion is the SIB 1.4 file it was written from, byte for byte
/// (its segment in mode 3, as written).
#[test]
fn a_tiny_file_expands_to_its_sib_file() {
    let mut file = tiny_file([1, 0, 0, -1], 5);
    let c = compact::write(&file, Streams::Smallest).expect("compacts");
    let SegmentBody::Predictive { coder, .. } = &mut file.segments[0].body else { unreachable!() };
    *coder = ResidualCoder::Prefix;
    let sib = file.write().expect("a valid file");
    assert_eq!(compact::expand(&c.bytes, &Limits::default()).expect("expands"), sib);
    assert_eq!(frames(&c.bytes).unwrap(), bits(&sibap::decode(&sib, Default::default()).unwrap().frames));
}

/// Rejections at the compact byte the rules name (spec 14 for the compact layer; spec
/// 5.4.4 and 8 for what the expansion's decoder finds in copied and made bytes).
#[test]
fn rejections_name_their_byte() {
    let file = tiny_file([1, 0, 0, -1], 5);
    let good = tiny_compact(&file);
    let end = good.len() as u64 - 4;
    // A SIB 1.x signature, and a proper prefix of the magic.
    assert_eq!(code_at(frames(b"\x8aSIB\r\n\x1a\n")), (ErrorCode::BadSignature, 0));
    assert_eq!(code_at(frames(&good[..3])), (ErrorCode::Truncated, 3));
    assert_eq!(code_at(frames(&good[..8])), (ErrorCode::Truncated, 8), "shorter than 9 bytes");
    // Any byte changed under the CRC: at the CRC, before any field is read.
    let mut flipped = good.clone();
    flipped[6] ^= 1;
    assert_eq!(code_at(frames(&flipped)), (ErrorCode::BadCrc, end));
    // Reserved form bit 7.
    assert_eq!(code_at(frames(&recrc(good.clone(), |b| b[4] |= 0x80))), (ErrorCode::BadField, 4));
    // A byte after the stream: the last segment runs to the CRC, so it is the mode-3
    // stream's (R-PFX-4), at that byte.
    let long = recrc(good.clone(), |b| b.push(0));
    assert_eq!(code_at(frames(&long)), (ErrorCode::BadStream, end));
    // A set padding bit after the last code (R-PFX-4). The stream is the codes of 1, a
    // run of 2 zeros and -1 (symbols 2, 71, 1), which do not fill their last byte; the
    // stream is the last byte before the CRC.
    let code = PrefixCode::new(5);
    let stream_bits: u32 = [2, 71, 1].iter().map(|&s| code.length(s)).sum();
    assert!(stream_bits < 8, "one byte of stream: {stream_bits} bits");
    let stream_at = good.len() - 5;
    let padded = recrc(good.clone(), |b| b[stream_at] |= 1);
    assert_eq!(code_at(frames(&padded)), (ErrorCode::BadStream, stream_at as u64));
    // A varint off its shortest form (rate_num 25 as 0x99 0x00, byte 5).
    assert_eq!(good[5], 25, "rate_num follows form");
    let bloated = recrc(good.clone(), |b| {
        b.splice(5..6, [0x99, 0x00]);
    });
    assert_eq!(code_at(frames(&bloated)), (ErrorCode::BadField, 5));
    // Frames over the limit: LIMIT_EXCEEDED at frame_count's varint (byte 6).
    assert_eq!(good[6], 5, "frame_count follows rate_num");
    let mut tight = Limits::default();
    tight.max_frames = 4;
    assert_eq!(code_at(compact::decode(&good, sibap::DecoderOptions::default().with_limits(tight))), (ErrorCode::LimitExceeded, 6));
    assert_eq!(code_at(compact::expand(&good, &tight)), (ErrorCode::LimitExceeded, 6));
}

/// A one-frame file has no segment, so nothing may stand between its header and the
/// CRC.
#[test]
fn a_file_without_segments_ends_at_its_crc() {
    let mut file = tiny_file([0; 4], 5);
    file.header.frame_count = 1;
    file.segments.clear();
    let sib = file.write().unwrap();
    let good = compact::write(&file, Streams::Smallest).unwrap().bytes;
    assert_eq!(compact::expand(&good, &Limits::default()).unwrap(), sib);
    let at = good.len() as u64 - 4;
    let bad = recrc(good, |b| b.push(7));
    assert_eq!(code_at(frames(&bad)), (ErrorCode::TrailingData, at));
}

/// A run of zeros longer than the rows left is refused (R-PFX-2), at the byte of its
/// code's first bit: a 4-row column whose stream is one run of 8.
#[test]
fn a_run_past_the_last_row_is_refused() {
    let run8 = encode_prefix_stream(&[TINY_COLUMN(5)], 8, &[0; 8]).expect("encodable");
    assert_eq!(run8.len(), 1, "one code, symbol 73");
    let good = tiny_compact(&tiny_file([0; 4], 5));
    let at = good.len() - 5;
    let bad = recrc(good, |b| {
        b.truncate(at);
        b.extend_from_slice(&run8);
    });
    assert_eq!(code_at(frames(&bad)), (ErrorCode::BadStream, at as u64));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// Any bytes after the magic, with a correct CRC and without: the reader returns,
    /// at an offset inside the input, without a panic.
    #[test]
    fn any_input_is_read_without_panic(body in proptest::collection::vec(any::<u8>(), 0..64)) {
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&body);
        let crc = crc32fast::hash(&bytes);
        bytes.extend_from_slice(&crc.to_le_bytes());
        for input in [&bytes[..], &bytes[..bytes.len() - 4]] {
            if let Err(e) = frames(input) {
                prop_assert!(e.offset <= input.len() as u64, "{e:?} past {} bytes", input.len());
            }
        }
    }

    /// Mutations of valid files (every residual class, a byte changed and the CRC made
    /// right): never a panic; a file that expands decodes like its expansion, and one
    /// that does not is refused by decode with the same code at the same byte.
    #[test]
    fn mutated_files_never_panic(q in proptest::array::uniform4(-70000i32..70000), model in 1u8..=240, at in any::<prop::sample::Index>(), v in any::<u8>()) {
        let file = tiny_file(q, model);
        let good = compact::write(&file, Streams::Smallest).unwrap().bytes;
        prop_assert_eq!(frames(&good).unwrap(), bits(&sibap::decode(&file.write().unwrap(), Default::default()).unwrap().frames));
        let i = MAGIC.len() + at.index(good.len() - MAGIC.len() - 4);
        let bad = recrc(good, |b| b[i] = v);
        match compact::expand(&bad, &Limits::default()) {
            Ok(expanded) => {
                let direct = sibap::decode(&expanded, Default::default()).map(|d| bits(&d.frames));
                prop_assert_eq!(frames(&bad).ok(), direct.ok());
            }
            Err(e) => {
                let d = frames(&bad).expect_err("decode refuses what expand refuses");
                prop_assert_eq!((d.code, d.offset), (e.code, e.offset));
            }
        }
    }
}
