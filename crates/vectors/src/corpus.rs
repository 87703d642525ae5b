//! The vectors made from real motions of the corpus (`../shared/corpus`) through
//! the reference encoders, with fixed parameters.

use crate::builder::clauses;
use crate::{Expect, Vector};
use std::path::Path;

/// The corpus excerpts: (name, motion file, ASF skeleton, frames, F, n_d, anchor
/// every, what it exercises, clauses).
pub(crate) type CorpusSpec = (&'static str, &'static str, Option<&'static str>, usize, u16, u16, Option<u32>, &'static str, &'static [&'static str]);

pub(crate) const CORPUS: &[CorpusSpec] = &[
    (
        "v-corpus-amc-walk",
        "amc/35_01.amc",
        Some("amc/35.asf"),
        40,
        6,
        16,
        None,
        "40 frames of CMU 35_01 (walk, ASF/AMC, 62 DOFs) through the reference encoder: Acclaim skel, F = 6, n_d = 16",
        &["R-DEC-1", "R-ORDER-3", "R-SKEL-1", "R-SEG-10", "R-SEG-12"],
    ),
    (
        "v-corpus-bvh-swagger",
        "bvh/Swagger.bvh",
        None,
        30,
        0,
        8,
        Some(2),
        "30 frames of Swagger.bvh (BVH) through the reference encoder, every second segment anchored",
        &["R-DEC-1", "R-SEG-6", "R-SKEL-1"],
    ),
    (
        "v-corpus-bap-bye",
        "bap/bye.bap",
        None,
        40,
        0,
        20,
        None,
        "40 frames of bye.bap (MPEG-4 BAP text) through the reference encoder: profile 1",
        &["R-DEC-1", "R-HEAD-2", "R-HEAD-6"],
    ),
];

/// Corpus vectors also written as the reference encoder writes them since SIB 1.2,
/// with a masked initial pose (`NAME-masked`); the vector `NAME` itself keeps the 1.1
/// layout it had in suite 3 (see [`unmasked`]).
pub(crate) const CORPUS_MASKED: &[(&str, &str)] = &[(
    "v-corpus-bap-bye",
    "40 frames of bye.bap (MPEG-4 BAP text, M = 296), the reference encoder's file with its initial pose masked: profile byte 0x81 (POSE_MASKED), version 1.2, the initial values that are not +0.0 stored after a 37-byte pose_mask",
)];

/// `enc` with the initial pose stored unmasked and the column order written out (the
/// layout of SIB 1.1, `version_minor` `minor`), so the corpus vectors of suite 3 keep
/// their layout whatever a writer does with the pose and the order. The frames are
/// the same (spec 4.2, [R-HEAD-16]).
pub(crate) fn unmasked(mut enc: sibap_encoder::Encoded, minor: u8) -> Result<sibap_encoder::Encoded, String> {
    if enc.file.header.pose_masked || enc.file.header.columns_sorted {
        enc.file.header.pose_masked = false;
        enc.file.header.columns_sorted = false;
        enc.file.header.version_minor = minor;
        enc.bytes = enc.file.write().map_err(|e| format!("rewriting unmasked: {e}"))?;
    }
    Ok(enc)
}

/// ", anchor every N" for a vector's origin, or nothing.
pub(crate) fn anchor_note(anchor_every: Option<u32>) -> String {
    anchor_every.map_or(String::new(), |a| format!(", anchor every {a}"))
}

/// A valid vector made by encoding the first `frames` frames of a corpus clip.
pub(crate) fn corpus_vector(name: &str, exercises: &str, cl: &[&str], enc: sibap_encoder::Encoded, file: &str, frames: usize, origin: &str) -> Vector {
    Vector {
        name: name.into(),
        exercises: exercises.into(),
        clauses: clauses(cl),
        expect: Expect::Decode { frames: enc.decoded.clone(), frame_count: enc.file.header.frame_count, source_dofs: enc.file.header.source_dofs },
        bytes: enc.bytes,
        origin: format!("corpus: {file}, frames 0..{frames}, {origin}"),
    }
}

/// The vectors made from real corpus motions through the reference encoder
/// ([`sibap_encoder::encode`] with fixed parameters). They need the corpus
/// (`../shared/corpus` from the repository root) to be rebuilt, but not to be
/// checked. The expected output is the encoder's own reconstruction.
pub fn corpus_vectors(corpus: &Path) -> Result<Vec<Vector>, String> {
    use sibap_encoder::{encode, EncodeOptions, DEFAULT_K};
    if !corpus.is_dir() {
        return Err(format!("corpus directory {} not found", corpus.display()));
    }
    let mut out = Vec::new();
    for &(name, file, asf, frames, fdf, nd, anchor_every, exercises, cl) in CORPUS {
        let asf_path = asf.map(|a| corpus.join(a));
        let mut motion = sibap_motion::load(&corpus.join(file), asf_path.as_deref(), None).map_err(|e| format!("{name}: {e}"))?;
        let m = motion.dof_count();
        motion.values.truncate(frames * m);
        let mut opts = EncodeOptions::fixed(fdf, nd, DEFAULT_K);
        opts.settings.anchor_every = anchor_every;
        let enc = encode(&motion, &opts).map_err(|e| format!("{name}: encoding {file}: {e}"))?;
        let origin = format!("reference encoder (improved, b = 8, K = {DEFAULT_K}, F = {fdf}, n_d = {nd}{})", anchor_note(anchor_every));
        if let Some((_, what)) = CORPUS_MASKED.iter().find(|(n, _)| *n == name) {
            // The v1.0 encoder keeps SIB 1.0 (an unmasked pose); the masked variant is
            // its file with the pose masked as SIB 1.2 writers do (the same frames).
            let mut masked = enc.clone();
            masked.file.header.pose_masked = true;
            masked.file.header.version_minor = sibap::format::VERSION_MINOR_MASKED_POSE;
            masked.bytes = masked.file.write().map_err(|e| format!("{name}: writing masked: {e}"))?;
            let cl_masked = ["R-HEAD-15", "R-HEAD-13", "R-HEAD-2", "R-DEC-1"];
            out.push(corpus_vector(&format!("{name}-masked"), what, &cl_masked, masked, file, frames, &origin));
        }
        let enc = unmasked(enc, sibap::format::VERSION_MINOR)?;
        out.push(corpus_vector(name, exercises, cl, enc, file, frames, &origin));
    }
    for &(name, file, asf, frames, nd, anchor_every, exercises, cl) in CORPUS_PREDICTIVE {
        use sibap_encoder::predictive::{encode_predictive, PredictiveOptions};
        let asf_path = asf.map(|a| corpus.join(a));
        let mut motion = sibap_motion::load(&corpus.join(file), asf_path.as_deref(), None).map_err(|e| format!("{name}: {e}"))?;
        let m = motion.dof_count();
        motion.values.truncate(frames * m);
        let opts = PredictiveOptions { segment_frames: nd, anchor_every, ..PredictiveOptions::default() };
        let enc = encode_predictive(&motion, &opts).map_err(|e| format!("{name}: encoding {file}: {e}"))?;
        let modes: Vec<_> = enc.file.segments.iter().map(|s| s.mode()).collect();
        if !modes.iter().all(|&m| m == sibap::format::CodingMode::Predictive) {
            return Err(format!("{name}: the predictive encoder wrote segments of modes {modes:?}"));
        }
        let origin = format!("predictive encoder (default goal, n_d = {nd}{})", anchor_note(anchor_every));
        let as_written = CORPUS_PREDICTIVE_AS_WRITTEN.contains(&name);
        let enc = if as_written { enc } else { unmasked(enc, sibap::format::VERSION_MINOR_PREDICTIVE)? };
        out.push(corpus_vector(name, exercises, cl, enc, file, frames, &origin));
    }
    out.extend(crate::compact::corpus_compact(corpus)?);
    Ok(out)
}

/// Corpus excerpts through the predictive encoder ([`sibap_encoder::predictive::encode_predictive`]):
/// (name, motion file, ASF skeleton, frames, n_d, anchor every, what it exercises, clauses).
pub(crate) type CorpusPredictiveSpec = (&'static str, &'static str, Option<&'static str>, usize, u16, Option<u32>, &'static str, &'static [&'static str]);

pub(crate) const CORPUS_PREDICTIVE: &[CorpusPredictiveSpec] = &[
    (
        "v-corpus-amc-walk-pred",
        "amc/35_01.amc",
        Some("amc/35.asf"),
        40,
        16,
        Some(2),
        "40 frames of CMU 35_01 (walk, ASF/AMC, 62 DOFs) through the predictive encoder: three mode-2 segments of n_d = 16 (16, 16 and 7 rows), the third anchored, Acclaim skel",
        &["R-PRED-5", "R-PRED-6", "R-PRED-8", "R-SEG-6", "R-DEC-1"],
    ),
    (
        "v-corpus-bap-hi-pred",
        "bap/hi.bap",
        None,
        49,
        480,
        None,
        "all 49 frames of hi.bap (MPEG-4 BAP text) as the predictive encoder writes them: SIB 1.3, profile byte 0xC1 (sorted columns and a masked pose), per-column steps, one predictive segment",
        &["R-HEAD-16", "R-HEAD-15", "R-PRED-5", "R-DEC-1"],
    ),
];

/// The vectors of [`CORPUS_PREDICTIVE`] kept as the encoder writes them (its compact
/// layouts included); the others are written back in the 1.1 layout ([`unmasked`]).
pub(crate) const CORPUS_PREDICTIVE_AS_WRITTEN: &[&str] = &["v-corpus-bap-hi-pred"];
