//! The conformance suite (`conformance/`): the committed vectors are reproducible,
//! cover every requirement and error code, both reference readers and the validator
//! agree with every expectation, and `sibap conformance run` passes with the
//! reference decoder and fails, naming the vector, with broken ones.
//!
//! Needs the `cli` feature (the `sibap` binary).

use sha2::{Digest, Sha256};
use sibap::conformance::{self as conf, Class, ExpectEntry, Manifest};
use sibap::{decode, decode_into, DecoderOptions, ErrorCode, Event, Limits, SibFile, StreamDecoder};
use sibap_vectors::{self as vectors, Expect, Vector};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn suite() -> PathBuf {
    root().join("conformance")
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

fn committed_manifest() -> Manifest {
    let text = std::fs::read_to_string(suite().join("manifest.json")).expect("conformance/manifest.json");
    serde_json::from_str(&text).expect("manifest parses")
}

fn read(rel: &str) -> Vec<u8> {
    std::fs::read(suite().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

fn sibap() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sibap"))
}

// ---------------------------------------------------------------------------------
// The suite is reproducible and documented

/// The vectors built from the CMU corpus (their manifest `origin` says `corpus...`).
fn is_corpus_vector(origin: &str) -> bool {
    origin.starts_with("corpus")
}

/// `fresh` (a part of the generator's vectors) gives the committed bytes, outputs and
/// manifest entries, and builds every committed vector that `ours` selects.
fn check_regenerated(fresh: Vec<Vector>, ours: &dyn Fn(&str) -> bool) {
    let manifest = committed_manifest();
    let mut fresh = fresh;
    fresh.sort_by(|a, b| a.name.cmp(&b.name));
    assert!(!fresh.is_empty(), "the generator built no vectors");
    let fresh_manifest = vectors::manifest(&fresh, &sha256_hex);
    for (rel, bytes) in vectors::vector_files(&fresh) {
        let committed = std::fs::read(suite().join(&rel)).unwrap_or_else(|_| panic!("{rel} is generated but not committed: run `sibap conformance generate`"));
        assert!(committed == bytes, "{rel} differs from what the generator builds: a vector changed; regenerate and note it in conformance/CHANGES.md");
    }
    for e in &fresh_manifest.vectors {
        assert!(ours(&e.origin), "{}: origin {} is not of this part of the suite", e.name, e.origin);
        let c = manifest.vectors.iter().find(|c| c.name == e.name).unwrap_or_else(|| panic!("{} is missing from manifest.json", e.name));
        assert_eq!(c, e, "manifest entry of {}", e.name);
    }
    for c in manifest.vectors.iter().filter(|c| ours(&c.origin)) {
        assert!(fresh_manifest.vectors.iter().any(|e| e.name == c.name), "{} is in manifest.json but the generator does not build it", c.name);
    }
    assert_eq!((manifest.suite_version, manifest.spec.as_str()), (vectors::SUITE_VERSION, conf::SPEC_VERSION));
}

/// Regenerating every synthetic vector gives the committed bytes, outputs and
/// manifest entries.
#[test]
fn regenerated_synthetic_vectors_equal_the_committed_ones() {
    check_regenerated(vectors::synthetic_vectors(), &|origin| !is_corpus_vector(origin));
}

/// Regenerating the vectors encoded from the CMU corpus gives the committed ones.
#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn regenerated_corpus_vectors_equal_the_committed_ones() {
    let dir = sibap_testkit::corpus();
    check_regenerated(vectors::corpus_vectors(&dir).expect("corpus vectors build"), &is_corpus_vector);
    assert!(committed_manifest().vectors.iter().any(|c| is_corpus_vector(&c.origin)), "the suite has corpus vectors");
}

/// `generate --check` passes: vectors, manifest text, README coverage table and
/// CHANGES.md notes are all up to date. Without the corpus the tool keeps the
/// committed corpus vectors unchecked (and says so on stderr); they are checked by
/// `regenerated_corpus_vectors_equal_the_committed_ones`, which is ignored, visibly,
/// when the corpus is missing.
#[test]
fn generate_check_passes() {
    let out = sibap()
        .args(["conformance", "generate", "--check", "--suite"])
        .arg(suite())
        .arg("--corpus")
        .arg(sibap_testkit::corpus_dir())
        .output()
        .expect("run sibap");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "sibap conformance generate --check failed:\n{text}{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("the suite is up to date"));
}

/// Every vector's current SHA-256 is noted in CHANGES.md (vectors never change
/// silently), and the files on disk match the manifest's hashes.
#[test]
fn changes_md_notes_every_vector_and_hashes_match() {
    let changes = std::fs::read_to_string(suite().join("CHANGES.md")).expect("CHANGES.md");
    let manifest = committed_manifest();
    for e in &manifest.vectors {
        let note = format!("`{}` {}", e.name, &e.sha256[..12]);
        assert!(changes.contains(&note), "CHANGES.md has no note for {note}");
        let bytes = read(&e.file);
        assert_eq!(sha256_hex(&bytes), e.sha256, "{}", e.file);
        assert_eq!(bytes.len() as u64, e.size, "{}", e.file);
        match &e.expect {
            ExpectEntry::Decode { output, output_sha256, frames, dofs, tolerance_ulps } => {
                let out = read(output);
                assert_eq!(&sha256_hex(&out), output_sha256, "{output}");
                assert_eq!(out.len(), 4 * *frames as usize * *dofs as usize, "{output} holds n*M values");
                assert_eq!(*tolerance_ulps, 0, "SIB 1.0 decoding is bit-exact (R-DEC-1)");
            }
            ExpectEntry::Reject { skel_ignored_output: Some(o), skel_ignored_sha256: Some(s), .. } => assert_eq!(&sha256_hex(&read(o)), s, "{o}"),
            ExpectEntry::Reject { skel_ignored_output, skel_ignored_sha256, .. } => assert_eq!(skel_ignored_output.is_some(), skel_ignored_sha256.is_some()),
        }
    }
}

/// Names show the class (`v-` / `x-CODE-`), and `vectors/` holds exactly the
/// manifest's files. The whole suite stays small.
#[test]
fn naming_scheme_and_suite_size() {
    let manifest = committed_manifest();
    let mut expected = BTreeSet::new();
    let mut names = BTreeSet::new();
    for e in &manifest.vectors {
        assert!(names.insert(e.name.clone()), "duplicate vector {}", e.name);
        assert!(e.name.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-'), "{}: lowercase letters, digits and dashes only", e.name);
        expected.insert(e.file.clone());
        match (&e.class, &e.expect) {
            (Class::Valid, ExpectEntry::Decode { output, .. }) => {
                assert!(e.name.starts_with("v-"), "{}: valid vectors are named v-...", e.name);
                expected.insert(output.clone());
            }
            (Class::Invalid, ExpectEntry::Reject { error, skel_ignored_output, .. }) => {
                let code = ErrorCode::from_name(error).unwrap_or_else(|| panic!("{}: unknown error {error}", e.name));
                let token = conf::code_token(code);
                assert!(e.name.starts_with(&format!("x-{token}-")), "{}: invalid vectors are named x-{token}-... for {error}", e.name);
                expected.extend(skel_ignored_output.clone());
            }
            _ => panic!("{}: class and expected result disagree", e.name),
        }
    }
    let on_disk: BTreeSet<String> =
        std::fs::read_dir(suite().join("vectors")).expect("vectors/").flatten().map(|d| format!("vectors/{}", d.file_name().to_string_lossy())).collect();
    assert_eq!(on_disk, expected, "conformance/vectors/ must hold exactly the manifest's files");
    let total: u64 = walk_size(&suite());
    assert!(total < 1 << 20, "conformance/ is {total} bytes; keep it under 1 MiB");
}

fn walk_size(dir: &Path) -> u64 {
    std::fs::read_dir(dir).expect("dir").flatten().map(|e| if e.path().is_dir() { walk_size(&e.path()) } else { e.metadata().map_or(0, |m| m.len()) }).sum()
}

/// Every `[R-...]` label of the spec is a requirement of the suite with at least one
/// vector; the README's coverage table lists each; no vector cites an unknown clause.
#[test]
fn every_requirement_has_a_vector() {
    let spec = std::fs::read_to_string(root().join("spec").join("SIB.md")).expect("spec/SIB.md");
    let labels = vectors::spec_labels(&spec);
    assert!(labels.len() >= 40, "found only {} labels in spec/SIB.md", labels.len());
    let known: BTreeSet<&str> = vectors::REQUIREMENTS.iter().map(|r| r.0).collect();
    for l in &labels {
        assert!(known.contains(l.as_str()), "spec label [{l}] is not in conformance::REQUIREMENTS (add it and vectors for it)");
    }
    for (id, _) in vectors::REQUIREMENTS {
        assert!(id.starts_with("U-") || labels.iter().any(|l| l == id), "requirement {id} is not a label of spec/SIB.md any more");
    }
    let manifest = committed_manifest();
    let readme = std::fs::read_to_string(suite().join("README.md")).expect("README.md");
    for (id, _) in vectors::REQUIREMENTS {
        let vectors: Vec<&str> = manifest.vectors.iter().filter(|e| e.clauses.iter().any(|c| c == id)).map(|e| e.name.as_str()).collect();
        assert!(!vectors.is_empty(), "requirement {id} has no vector");
        assert!(readme.contains(&format!("| {id} |")), "README coverage table lacks {id}");
    }
    assert!(!readme.contains("**none**"), "README coverage table has a requirement without vectors");
    for e in &manifest.vectors {
        assert!(!e.clauses.is_empty(), "{} cites no clause", e.name);
        for c in &e.clauses {
            assert!(known.contains(c.as_str()), "{} cites unknown clause {c}", e.name);
        }
    }
}

/// Every error code of spec section 9 has an invalid vector.
#[test]
fn every_error_code_has_an_invalid_vector() {
    let manifest = committed_manifest();
    for code in ErrorCode::ALL {
        let n = manifest.vectors.iter().filter(|e| matches!(&e.expect, ExpectEntry::Reject { error, .. } if error == code.name())).count();
        assert!(n > 0, "{code} has no invalid vector");
    }
    let valid = manifest.vectors.iter().filter(|e| e.class == Class::Valid).count();
    assert!(valid >= 30 && manifest.vectors.len() - valid >= 100);
}

// ---------------------------------------------------------------------------------
// The reference readers and the validator agree with every vector

fn vectors_from_disk() -> Vec<(conf::Entry, Vec<u8>, Option<Vec<u8>>)> {
    committed_manifest()
        .vectors
        .into_iter()
        .map(|e| {
            let bytes = read(&e.file);
            let out = match &e.expect {
                ExpectEntry::Decode { output, .. } => Some(read(output)),
                ExpectEntry::Reject { .. } => None,
            };
            (e, bytes, out)
        })
        .collect()
}

/// Feed `bytes` to a streaming decoder in pieces of `piece` bytes: the frames output
/// and the result.
fn stream(bytes: &[u8], piece: usize) -> (Vec<f32>, u32, Result<(), sibap::SibError>) {
    let mut dec = StreamDecoder::new(DecoderOptions::default());
    let (mut frames, mut count) = (Vec::new(), 0u32);
    for p in bytes.chunks(piece.max(1)) {
        if let Err(e) = dec.feed(p, &mut |ev| {
            if let Event::Frame { values, .. } = ev {
                frames.extend_from_slice(values);
                count += 1;
            }
        }) {
            return (frames, count, Err(e));
        }
    }
    let r = dec.finish();
    (frames, count, r)
}

#[test]
fn both_reference_readers_agree_with_every_vector() {
    let limits = Limits::default();
    for (e, bytes, out) in vectors_from_disk() {
        let name = &e.name;
        if sibap::compact::is_compact(&bytes) {
            // A compact file (spec 14): its two readers. (Its other entry points are
            // crates/suite-check's and tests/compact.rs's.)
            let d = sibap::compact::decode(&bytes, DecoderOptions::default()).map(|d| conf::f32_bytes(&d.frames)).map_err(|x| (x.code, x.offset));
            let m = SibFile::read_compact(&bytes, &limits).map(|m| conf::f32_bytes(&m.frames())).map_err(|x| (x.code, x.offset));
            let want = match &e.expect {
                ExpectEntry::Decode { .. } => Ok(out.expect("output")),
                ExpectEntry::Reject { error, offset, .. } => Err((ErrorCode::from_name(error).expect("code"), *offset)),
            };
            assert!(d == want && m == want, "{name}: compact::decode {:?}, SibFile::read_compact {:?}", d.map(|_| ()), m.map(|_| ()));
            continue;
        }
        let d = decode(&bytes, DecoderOptions::default());
        let m = SibFile::read(&bytes, &limits);
        match &e.expect {
            ExpectEntry::Decode { frames, dofs, .. } => {
                let want = out.expect("output");
                let d = d.unwrap_or_else(|err| panic!("{name}: decoder rejects a valid vector: {err}"));
                let m = m.unwrap_or_else(|err| panic!("{name}: model rejects a valid vector: {err}"));
                assert!(conf::f32_bytes(&d.frames) == want, "{name}: decoder output differs");
                assert!(conf::f32_bytes(&m.frames()) == want, "{name}: model output differs");
                assert_eq!((d.header.frame_count, d.header.source_dofs), (*frames, *dofs), "{name}");
                let mut buf = vec![0f32; want.len() / 4];
                decode_into(&bytes, &mut buf, DecoderOptions::default()).unwrap_or_else(|err| panic!("{name}: decode_into: {err}"));
                assert!(conf::f32_bytes(&buf) == want, "{name}: decode_into output differs");
                for piece in [1, 7, 64, bytes.len()] {
                    let (f, _, r) = stream(&bytes, piece);
                    assert!(r.is_ok() && conf::f32_bytes(&f) == want, "{name}: streaming in pieces of {piece}: {r:?}");
                }
                // The canonical writer round-trips the model to a file with the same frames.
                let rewritten = m.write().unwrap_or_else(|err| panic!("{name}: canonical write: {err}"));
                let again = decode(&rewritten, DecoderOptions::default()).expect("rewritten file decodes");
                assert!(conf::f32_bytes(&again.frames) == want, "{name}: rewritten file decodes differently");
            }
            ExpectEntry::Reject { error, offset, frames_before_error, .. } => {
                let want = (ErrorCode::from_name(error).expect("code"), *offset);
                let de = d.err().map(|x| (x.code, x.offset));
                let me = m.err().map(|x| (x.code, x.offset));
                assert_eq!(de, Some(want), "{name}: decoder");
                assert_eq!(me, Some(want), "{name}: model");
                for piece in [1, 5, 64, bytes.len()] {
                    let (_, count, r) = stream(&bytes, piece);
                    let r = r.err().map(|x| (x.code, x.offset));
                    assert_eq!(r, Some(want), "{name}: streaming in pieces of {piece}");
                    assert_eq!(count, *frames_before_error, "{name}: frames output before the error (pieces of {piece})");
                }
                let mut buf = vec![0f32; 1];
                assert!(decode_into(&bytes, &mut buf, DecoderOptions::default()).is_err(), "{name}: decode_into accepts an invalid file");
            }
        }
    }
}

/// The generator's vectors are the committed ones in memory too, and each invalid
/// vector's skel-ignored output (if any) is what a decoder skipping `skel` produces.
#[test]
fn skel_faults_decode_when_skel_is_skipped() {
    for v in vectors::synthetic_vectors() {
        let Expect::Reject { skel_ignored: Some(frames), .. } = &v.expect else { continue };
        let stripped = strip_chunk(&v.bytes, b"skel");
        let d = decode(&stripped, DecoderOptions::default()).unwrap_or_else(|e| panic!("{} without skel: {e}", v.name));
        assert!(conf::f32_bytes(&d.frames) == conf::f32_bytes(frames), "{}", v.name);
    }
}

/// `bytes` without its chunks of type `ty`.
fn strip_chunk(bytes: &[u8], ty: &[u8; 4]) -> Vec<u8> {
    let mut out = bytes[..8].to_vec();
    let mut at = 8;
    while at + 12 <= bytes.len() {
        let len = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
        let end = at + 12 + len;
        if &bytes[at + 4..at + 8] != ty {
            out.extend_from_slice(&bytes[at..end]);
        }
        at = end;
    }
    out
}

fn vector(name: &str) -> Vector {
    vectors::synthetic_vectors().into_iter().find(|v| v.name == name).unwrap_or_else(|| panic!("no vector {name}"))
}

#[test]
fn validator_agrees_with_every_vector() {
    for (e, bytes, _) in vectors_from_disk() {
        let r = sibap::validator::validate(&bytes);
        let errors: Vec<_> = r.issues.iter().filter(|i| i.severity == sibap::validator::Severity::Error).collect();
        match &e.expect {
            ExpectEntry::Decode { .. } => {
                assert!(r.valid && errors.is_empty(), "{}: validator reports errors on a valid vector: {errors:?}", e.name);
                assert!(r.summary.is_some());
            }
            ExpectEntry::Reject { error, offset, .. } => {
                assert!(!r.valid, "{}", e.name);
                assert_eq!(errors.len(), 1, "{}: exactly one error (both readers agree): {errors:?}", e.name);
                assert_eq!((errors[0].code.as_str(), errors[0].offset), (error.as_str(), *offset), "{}", e.name);
            }
        }
        // One stable code per issue, all documented.
        for i in &r.issues {
            let documented = sibap::validator::ISSUE_CODES.iter().any(|c| c.0 == i.code && c.1 == i.severity)
                || (i.severity == sibap::validator::Severity::Error && ErrorCode::from_name(&i.code).is_some());
            assert!(documented, "{}: undocumented issue {i:?}", e.name);
        }
    }
}

fn codes(name: &str) -> Vec<String> {
    let r = sibap::validator::validate(&vector(name).bytes);
    r.issues.into_iter().map(|i| i.code).collect()
}

#[test]
fn validator_warnings_and_infos() {
    let has = |name: &str, code: &str| assert!(codes(name).iter().any(|c| c == code), "{name} should report {code}: {:?}", codes(name));
    let lacks = |name: &str, code: &str| assert!(!codes(name).iter().any(|c| c == code), "{name} should not report {code}");
    has("v-table-unused", "W_UNUSED_TABLE_ENTRIES");
    lacks("v-dense-b8-basic", "W_UNUSED_TABLE_ENTRIES");
    has("v-anchor-differs", "W_ANCHOR_MISMATCH");
    lacks("v-anchor-every", "W_ANCHOR_MISMATCH");
    has("v-mode-not-smallest", "I_SEGMENT_MODE_NOT_SMALLEST");
    lacks("v-dense-b8-basic", "I_SEGMENT_MODE_NOT_SMALLEST");
    lacks("v-sparse-basic", "I_SEGMENT_MODE_NOT_SMALLEST");
    has("v-dense-b16", "W_INDEX_WIDER_THAN_NEEDED");
    lacks("v-dense-b12", "W_INDEX_WIDER_THAN_NEEDED");
    has("v-dense-b8-basic", "I_NO_SKELETON");
    lacks("v-skel-acclaim", "I_NO_SKELETON");
    has("v-anc-unknown", "I_UNKNOWN_ANCILLARY_CHUNK");
    has("v-anc-case", "I_UNKNOWN_ANCILLARY_CHUNK");
    lacks("v-skel-bvh", "I_UNKNOWN_ANCILLARY_CHUNK");
    has("v-head-minor-255", "I_MINOR_VERSION");
    lacks("v-pred-basic", "I_MINOR_VERSION");
    lacks("v-head-pose-masked-bap", "I_MINOR_VERSION");
    has("v-head-pose-masked-minor-1", "W_MASKED_POSE_BEFORE_1_2");
    lacks("v-head-pose-masked-bap", "W_MASKED_POSE_BEFORE_1_2");
    lacks("v-head-pose-masked-m11-pred", "W_MASKED_POSE_BEFORE_1_2");
    lacks("v-pred-basic", "W_MASKED_POSE_BEFORE_1_2");
    has("v-pred-minor-0", "W_PREDICTIVE_IN_1_0");
    lacks("v-pred-basic", "W_PREDICTIVE_IN_1_0");
    has("v-values-subnormal", "I_SUBNORMAL_VALUES");
    has("v-table-unused", "I_DUPLICATE_TABLE_ENTRIES");
    has("v-skel-one-frame", "I_DOFS_WITHOUT_CHANNEL");
    lacks("v-skel-acclaim", "I_DOFS_WITHOUT_CHANNEL");
    lacks("v-values-max", "I_SUBNORMAL_VALUES");
    // Every documented warning/info code is exercised by some vector.
    let all: BTreeSet<String> =
        vectors::synthetic_vectors().iter().flat_map(|v| sibap::validator::validate(&v.bytes).issues.into_iter().map(|i| i.code)).collect();
    for (code, _, _) in sibap::validator::ISSUE_CODES {
        if *code != "E_READERS_DISAGREE" {
            assert!(all.contains(*code), "no vector triggers {code}");
        }
    }
}

#[test]
fn validate_cli_text_json_and_exit_status() {
    let file = suite().join("vectors").join("v-table-unused.sib");
    let out = sibap().arg("validate").arg(&file).output().expect("run");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find(|l| l.contains("W_UNUSED_TABLE_ENTRIES")).expect("warning line");
    assert!(line.starts_with("warning ") && line.contains(" @"), "{line}");
    assert!(text.lines().last().expect("summary").ends_with("valid (0 errors, 1 warning, 2 infos)"), "{text}");

    let file = suite().join("vectors").join("x-crc-segm.sib");
    let out = sibap().arg("validate").arg(&file).arg("--json").output().expect("run");
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON report");
    assert_eq!(v["valid"], false);
    assert_eq!(v["issues"][0]["code"], "BAD_CRC");
    assert_eq!(v["issues"][0]["severity"], "error");
    let want = committed_manifest().vectors.into_iter().find(|e| e.name == "x-crc-segm").expect("entry");
    let ExpectEntry::Reject { offset, .. } = want.expect else { panic!() };
    assert_eq!(v["issues"][0]["offset"], offset);
}

/// insta snapshots of the validator's JSON report for every vector.
#[test]
fn validate_json_snapshots() {
    for (e, bytes, _) in vectors_from_disk() {
        let mut v = serde_json::to_value(sibap::validator::validate(&bytes)).expect("serialisable");
        v["validator"] = serde_json::Value::String("sibap".into());
        insta::assert_json_snapshot!(format!("validate-{}", e.name), v);
    }
}

/// insta snapshots of `sibap inspect`'s JSON (the library function) for every vector.
#[test]
fn inspect_json_snapshots() {
    for (e, bytes, _) in vectors_from_disk() {
        let v = serde_json::to_value(sibap::inspect::inspect(&bytes)).expect("serialisable");
        insta::assert_json_snapshot!(format!("inspect-{}", e.name), v);
    }
}

/// No snapshot is left over from a vector that no longer exists.
#[test]
fn no_orphan_snapshots() {
    let names: BTreeSet<String> = committed_manifest().vectors.into_iter().map(|e| e.name).collect();
    // insta keeps them beside this file: crates/cli/tests/snapshots.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join("snapshots");
    let mut seen = 0;
    for ent in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())).flatten() {
        let file = ent.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix("conformance__") else { continue };
        let stem = rest.trim_end_matches(".new").trim_end_matches(".snap");
        let name = stem.strip_prefix("validate-").or_else(|| stem.strip_prefix("inspect-")).unwrap_or(stem);
        assert!(names.contains(name), "crates/cli/tests/snapshots/{file} belongs to no vector: delete it");
        seen += 1;
    }
    assert!(seen >= names.len(), "{seen} conformance snapshots in {} for {} vectors", dir.display(), names.len());
}

// ---------------------------------------------------------------------------------
// The runner

fn run_suite(args: &[&str]) -> (Option<i32>, serde_json::Value, String) {
    let out = sibap()
        .args(["conformance", "run", "--json", "--suite"])
        .arg(suite())
        .args(args)
        .env("SIBAP", env!("CARGO_BIN_EXE_sibap"))
        .output()
        .expect("run sibap");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("JSON report: {e}\n{stderr}"));
    (out.status.code(), v, stderr)
}

fn failed(v: &serde_json::Value) -> Vec<(String, String)> {
    v["results"]
        .as_array()
        .expect("results")
        .iter()
        .filter(|r| r["pass"] == false)
        .map(|r| (r["name"].as_str().unwrap().to_string(), r["detail"].as_str().unwrap_or("").to_string()))
        .collect()
}

#[test]
fn run_passes_with_the_reference_decoder() {
    let (code, v, err) = run_suite(&[]);
    assert_eq!(code, Some(0), "{err}\n{:?}", failed(&v));
    assert_eq!(v["total"].as_u64(), Some(committed_manifest().vectors.len() as u64));
    assert_eq!(v["failed"], 0);
    // The text table names every vector and ends with the counts.
    let out = sibap().args(["conformance", "run", "--suite"]).arg(suite()).output().expect("run");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(text.lines().any(|l| l.starts_with("pass ") && l.contains("x-crc-segm ")));
    assert!(text.contains(" vectors: ") && text.contains(" passed, 0 failed"));
}

/// A fresh scratch directory under cargo's target tmpdir.
#[cfg(unix)]
fn scratch(test: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("conformance-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

#[cfg(unix)]
fn script(dir: &Path, name: &str, body: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, format!("#!/bin/sh\n{body}\n")).expect("write script");
    format!("sh {} {{in}} {{out}}", path.display())
}

#[cfg(unix)]
#[test]
fn run_passes_with_the_reference_adapter_as_an_external_decoder() {
    let dir = scratch("ok");
    let cmd = script(&dir, "ok.sh", r#"exec "$SIBAP" conformance decode "$1" "$2""#);
    let (code, v, err) = run_suite(&["--decoder", &cmd]);
    assert_eq!(code, Some(0), "{err}\n{:?}", failed(&v));
    assert_eq!(v["failed"], 0);
    // The reference adapter reports codes in the reference format, so offsets are
    // checked too and no vector passes with a "no error code" note.
    assert!(v["results"].as_array().unwrap().iter().all(|r| r["detail"].as_str().is_none_or(str::is_empty)), "{v}");
}

#[cfg(unix)]
#[test]
fn run_fails_naming_the_vector_when_an_output_byte_is_flipped() {
    let dir = scratch("flip");
    let cmd = script(
        &dir,
        "flip.sh",
        r#""$SIBAP" conformance decode "$1" "$2" || exit $?
case "$1" in
  */v-values-rounding.sib)
    b=$(od -An -tu1 -j5 -N1 "$2" | tr -d ' ')
    printf "$(printf '\\%03o' $((b ^ 1)))" | dd of="$2" bs=1 seek=5 conv=notrunc 2>/dev/null ;;
esac"#,
    );
    let (code, v, err) = run_suite(&["--decoder", &cmd]);
    assert_eq!(code, Some(1), "{err}");
    let f = failed(&v);
    assert_eq!(f.len(), 1, "{f:?}");
    assert_eq!(f[0].0, "v-values-rounding");
    assert!(f[0].1.contains("value 1 (frame 0, DOF 1)"), "{}", f[0].1);
}

#[cfg(unix)]
#[test]
fn run_fails_naming_the_vector_when_an_invalid_file_is_accepted() {
    let dir = scratch("lax");
    let cmd = script(
        &dir,
        "lax.sh",
        r#"if "$SIBAP" conformance decode "$1" "$2"; then exit 0; fi
case "$1" in
  */x-crc-segm.sib) : > "$2"; exit 0 ;;
esac
exit 1"#,
    );
    let (code, v, err) = run_suite(&["--decoder", &cmd]);
    assert_eq!(code, Some(1), "{err}");
    let f = failed(&v);
    assert_eq!(f.len(), 1, "{f:?}");
    assert_eq!(f[0].0, "x-crc-segm");
    assert!(f[0].1.contains("accepted an invalid file"), "{}", f[0].1);
    // The text table names it too.
    let out =
        sibap().args(["conformance", "run", "--suite"]).arg(suite()).args(["--decoder", &cmd]).env("SIBAP", env!("CARGO_BIN_EXE_sibap")).output().expect("run");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.lines().any(|l| l.starts_with("FAIL ") && l.contains("x-crc-segm")), "{text}");
    assert!(text.contains("FAILED: x-crc-segm"));
}

#[cfg(unix)]
#[test]
fn run_checks_the_reported_error_code_and_tolerates_none() {
    let dir = scratch("codes");
    // Reports BAD_LENGTH for the bad-CRC vectors; says nothing for the others.
    let cmd = script(
        &dir,
        "codes.sh",
        r#"if "$SIBAP" conformance decode "$1" "$2" 2>/dev/null; then exit 0; fi
case "$1" in
  */x-crc-*) echo "error: BAD_LENGTH" >&2 ;;
esac
exit 3"#,
    );
    let (code, v, err) = run_suite(&["--decoder", &cmd, "--filter", "x-c"]);
    assert_eq!(code, Some(1), "{err}");
    let f = failed(&v);
    assert!(!f.is_empty() && f.iter().all(|(n, d)| n.starts_with("x-crc-") && d.contains("rejected with BAD_LENGTH, expected BAD_CRC")), "{f:?}");
    let critical = v["results"].as_array().unwrap().iter().find(|r| r["name"] == "x-critical-unknown").expect("x-critical-unknown ran");
    assert_eq!(critical["pass"], true);
    assert!(critical["detail"].as_str().unwrap().contains("no error code"));
}

#[test]
fn error_codes_are_found_in_decoder_output() {
    assert_eq!(conf::find_error_code("sibap: BAD_CRC at byte 289: chunk CRC"), Some((ErrorCode::BadCrc, Some(289))));
    assert_eq!(conf::find_error_code("error[TRUNCATED]"), Some((ErrorCode::Truncated, None)));
    assert_eq!(conf::find_error_code("XBAD_CRC BAD_CRCX, then OVERFLOW"), Some((ErrorCode::Overflow, None)));
    assert_eq!(conf::find_error_code("nothing here"), None);
}
