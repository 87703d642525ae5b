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
