//! The candidate prefix-code mode (`sibap_research::prefix_mode`, issue 14 part 1) on
//! the CMU corpus: what docs/results.md reports about it holds on every clip.

use sibap::{DecoderOptions, SibFile};
use sibap_encoder::predictive::{encode_predictive, PredictiveOptions};
use sibap_research::prefix_mode::{size_report, PrefixFile, Scratch};

/// Every corpus clip the predictive encoder takes, as `examples/prefix_mode.rs sizes`
/// measures them: the candidate decodes each to the SIB decoder's frames bit for bit,
/// and its file stays within docs/results.md's measured range (at most 1.13x the
/// SIB 1.3 file; 1.123x on bof.bap, the largest since the predictive encoder gives
/// each BAP column its own step, which puts many columns on all-but-zero residuals
/// that rANS codes in a fraction of a bit and a prefix code in one bit).
#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn the_candidate_decodes_every_corpus_clip_to_mode_2_frames() {
    let corpus = sibap_testkit::corpus();
    let mut clips: Vec<_> = ["amc", "bvh"]
        .iter()
        .flat_map(|d| std::fs::read_dir(corpus.join(d)).expect("a corpus directory"))
        .map(|e| e.expect("a directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "amc" || x == "bvh"))
        .collect();
    clips.extend(["bof", "hi", "nak"].map(|g| corpus.join(format!("bap/{g}.bap"))));
    clips.sort();
    assert!(clips.len() >= 14, "the corpus has its clips: {clips:?}");
    let mut scratch = Scratch::default();
    for clip in &clips {
        let mut motion = sibap_motion::load(clip, None, None).expect("a corpus clip loads");
        sibap_motion::units::resolve(&mut motion, None);
        let encoded = encode_predictive(&motion, &PredictiveOptions::default()).expect("the clip encodes");
        let file = SibFile::read(&encoded.bytes, &Default::default()).expect("a valid file");
        let prefix = PrefixFile::from_sib(&file).expect("every segment predictive");
        let expected = sibap::decode(&encoded.bytes, DecoderOptions::default()).expect("decodes").frames;
        let mut out = vec![f32::NAN; prefix.value_count()];
        prefix.decode_into(&mut out, &mut scratch);
        assert_eq!(out.len(), expected.len(), "{}", clip.display());
        let differ = out.iter().zip(&expected).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
        assert_eq!(differ, 0, "{}: values unlike the SIB decoder's", clip.display());
        let r = size_report(&encoded.bytes, &file, &prefix);
        let ratio = r.prefix_bytes() as f64 / r.sib_bytes as f64;
        assert!((0.95..=1.13).contains(&ratio), "{}: candidate / SIB 1.3 = {ratio:.3}", clip.display());
    }
}

/// The prototype measured the format SIB 1.4 adopted: on every corpus clip encoded
/// as `sibap encode --prefix-codes` does, each mode-3 segment's stream in the file
/// is, byte for byte, the prototype's stream of the same residuals (less the zero
/// bytes it keeps in memory after a stream), so the prototype's fast decoder (19
/// instructions per value, docs/results.md) reads the adopted streams.
#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn the_prototype_streams_are_the_adopted_mode_3_streams() {
    use sibap::predictive::ResidualCoder;
    use sibap::SegmentBody;
    let corpus = sibap_testkit::corpus();
    let mut clips: Vec<_> = ["amc", "bvh", "bap"]
        .iter()
        .flat_map(|d| std::fs::read_dir(corpus.join(d)).expect("a corpus directory"))
        .map(|e| e.expect("a directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "amc" || x == "bvh" || x == "bap"))
        .collect();
    clips.sort();
    assert!(clips.len() >= 25, "the corpus has its clips: {clips:?}");
    let mut segments = 0;
    for clip in &clips {
        let mut motion = sibap_motion::load(clip, None, None).expect("a corpus clip loads");
        sibap_motion::units::resolve(&mut motion, None);
        let opts = PredictiveOptions { coder: ResidualCoder::Prefix, ..PredictiveOptions::default() };
        let encoded = encode_predictive(&motion, &opts).expect("the clip encodes");
        let file = SibFile::read(&encoded.bytes, &Default::default()).expect("a valid file");
        let chunks = sibap::decoder::list_chunks(&encoded.bytes, &Default::default()).0;
        let segm = chunks.iter().filter(|c| c.chunk_type == "SEGM");
        for (seg, chunk) in file.segments.iter().zip(segm) {
            let SegmentBody::Predictive { columns, residuals, coder, .. } = &seg.body else { panic!("predictive") };
            assert_eq!(*coder, ResidualCoder::Prefix);
            let payload = &encoded.bytes[chunk.offset as usize + 8..chunk.offset as usize + 8 + chunk.length as usize];
            let mut prototype = sibap_research::prefix_mode::encode_stream(columns, seg.rows as usize, residuals);
            prototype.truncate(prototype.len() - sibap_research::prefix_mode::STREAM_SLACK);
            assert!(payload.ends_with(&prototype), "{}: the file's stream differs from the prototype's", clip.display());
            let head = 12 + 4 * seg.anchor.as_ref().map_or(0, Vec::len) + 3 * columns.len() + 4 * seg.rows as usize * file.header.fdf as usize;
            assert_eq!(payload.len() - head, prototype.len(), "{}: stream length", clip.display());
            segments += 1;
        }
    }
    assert!(segments >= clips.len());
}
