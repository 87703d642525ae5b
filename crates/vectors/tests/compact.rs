//! The compact vectors (SIB 1.5, `v-compact-*` and `x-CODE-compact-*`): the reference
//! decoder meets every expectation the generator worked out from the rules, and the
//! generator's compact writer and the format crate's (`sibap::compact::write`), two
//! statements of the same container, agree where they make the same choices.

use sibap::compact::{self, Streams};
use sibap::conformance::{judge, reference_outcome, Container, ExpectEntry, Outcome};
use sibap_vectors::generate::sha256_hex;
use sibap_vectors::{self as vectors, Vector};

fn compact_vectors() -> Vec<Vector> {
    // The vectors named as compact ones: `x-sig-compact-magic` is among them, but its
    // damaged magic makes it a (bad) SIB 1.x file.
    vectors::synthetic_vectors().into_iter().filter(|v| v.name.contains("-compact")).collect()
}

/// Every compact vector, run through the runner's view of the reference decoder
/// (whole-file compact decoding cross-checked against push-style decoding and the
/// expansion), passes: the frames bit for bit, or the code, the offset and the frames
/// output before the error.
#[test]
fn the_reference_meets_every_compact_expectation() {
    let vs = compact_vectors();
    let manifest = vectors::manifest(&vs, &sha256_hex);
    let (mut valid, mut invalid) = (0, 0);
    for (v, e) in vs.iter().zip(&manifest.vectors) {
        assert_eq!(v.name, e.name);
        let outcome = reference_outcome(&v.bytes);
        if let Outcome::Rejected { frames_output, .. } = &outcome {
            assert!(frames_output.is_some(), "{}: the frames output are counted", v.name);
        }
        let r = judge(e, v.output_bytes().as_deref(), None, &outcome);
        assert!(r.pass, "{}: expected {}, got {} ({})", v.name, r.expected, r.got, r.detail);
        match e.expect {
            ExpectEntry::Decode { .. } => valid += 1,
            ExpectEntry::Reject { .. } => invalid += 1,
        }
        let magic = v.bytes.starts_with(&compact::MAGIC);
        assert_eq!(e.container == Container::Compact, magic, "{}: the manifest's container", v.name);
        assert_eq!(e.container, Container::of(&v.bytes), "{}", v.name);
    }
    assert!(valid >= 15 && invalid >= 30, "{valid} valid and {invalid} invalid compact vectors");
}

/// Every valid compact vector expands (`sibap::compact::expand`) to a SIB 1.x file
/// whose compact file, as the format crate writes it with the streams kept, decodes to
/// the same frames; and when the vector is written in the smallest forms (as that
/// writer always is), the two writers give the same bytes.
#[test]
fn the_format_crates_writer_agrees_with_the_generators() {
    let mut same = Vec::new();
    for v in compact_vectors().iter().filter(|v| v.is_valid()) {
        let sib = compact::expand(&v.bytes, &Default::default()).unwrap_or_else(|e| panic!("{}: {e}", v.name));
        let file = sibap::SibFile::read(&sib, &Default::default()).unwrap_or_else(|e| panic!("{}: the expansion: {e}", v.name));
        let w = compact::write(&file, Streams::Keep).expect("write");
        let frames = compact::decode(&w.bytes, Default::default()).expect("decode").frames;
        assert_eq!(Some(sibap::conformance::f32_bytes(&frames)), v.output_bytes(), "{}", v.name);
        if w.bytes == v.bytes {
            same.push(v.name.clone());
        }
    }
    // The vectors whose forms are the smallest (each written only where needed).
    for name in [
        "v-compact-dense",
        "v-compact-sparse",
        "v-compact-mode2",
        "v-compact-mode3",
        "v-compact-one-frame",
        "v-compact-form-order-listed",
        "v-compact-form-indexed",
    ] {
        assert!(same.iter().any(|n| n == name), "{name}: the format crate's writer gives other bytes (same: {same:?})");
    }
    // And a vector in the other forms is not what that writer makes.
    assert!(!same.iter().any(|n| n == "v-compact-form-explicit-defaults"));
}
