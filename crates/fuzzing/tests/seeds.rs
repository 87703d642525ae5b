//! The seed writer of the SIB 1.4 mode-3 seeds of `fuzz/` (run it by name):
//!
//! ```sh
//! cargo test -p sibap-fuzzing --test seeds -- --ignored write_prefix_seeds
//! ```
//!
//! It writes, deterministically, `fuzz/seeds/sib/{prefix-*,hostile-m3-*}.sib`
//! (`sibap_fuzzing::prefix_seed_files`: the golden files with mode-3 segments, one
//! file per mode-3 stream fault, the mode-3 hostile shapes), the same files as split
//! plans in `fuzz/seeds/stream_split/`, and `structured` inputs in
//! `fuzz/seeds/structured/`: `hostile-m3-NN.bin` (first byte `0xD0..=0xD7`, the
//! mode-3 hostile shapes) and `prefix-NN.bin` (noise that builds a model with mode-3
//! segments). It adds files and overwrites only its own: the other seeds (the
//! `synth-*` and mode-2 `hostile-*` files) were written by the seed writer that
//! `tests/fuzz_replay.rs` had before 6acfdfd, and are left as they are.

use std::path::{Path, PathBuf};

use arbitrary::Unstructured;
use sibap::format::CodingMode;
use sibap::Recovery;
use sibap_fuzzing::{noise, SplitPlan};

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz")
}

fn write(dir: &Path, name: &str, bytes: &[u8]) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join(name), bytes).unwrap();
}

/// `structured` inputs (noise) whose `arbitrary_file` model has a mode-3 segment.
fn structured_prefix_inputs(count: usize) -> Vec<Vec<u8>> {
    (0..4000u64)
        .map(|i| noise(3000 + i, 384 + 64 * (i as usize % 12)))
        .filter(|data| {
            // Not a hostile selector byte: these are the ordinary models.
            data[0] < sibap_fuzzing::HOSTILE_PREFIX_STRUCTURED
                && sibap_fuzzing::synth::arbitrary_file(&mut Unstructured::new(data))
                    .is_ok_and(|m| m.segments.iter().any(|s| s.mode() == CodingMode::PredictivePrefix))
        })
        .take(count)
        .collect()
}

#[test]
#[ignore = "tool: writes the mode-3 seeds into fuzz/seeds/ (run it by name)"]
fn write_prefix_seeds() {
    let seeds = fuzz_dir().join("seeds");
    // The piece patterns the earlier writer cycled through for stream_split plans.
    let patterns: [(Recovery, &[u8]); 4] =
        [(Recovery::Strict, &[]), (Recovery::Strict, &[1, 2, 3, 5, 8, 13]), (Recovery::ResumeAtAnchor, &[12, 0, 40]), (Recovery::Strict, &[255])];
    let files = sibap_fuzzing::prefix_seed_files();
    for (i, (name, b)) in files.iter().enumerate() {
        write(&seeds.join("sib"), &format!("{name}.sib"), b);
        let (rec, sizes) = patterns[i % patterns.len()];
        write(&seeds.join("stream_split"), &format!("{name}.split"), &SplitPlan::encode(rec, sizes, b));
    }
    // structured: a first byte 0xD0..=0xD7 builds a mode-3 hostile shape.
    for i in 0..8u64 {
        let data = [&[sibap_fuzzing::HOSTILE_PREFIX_STRUCTURED + i as u8][..], &noise(1700 + i, 512 + 256 * i as usize)].concat();
        write(&seeds.join("structured"), &format!("hostile-m3-{i:02}.bin"), &data);
    }
    let inputs = structured_prefix_inputs(6);
    assert_eq!(inputs.len(), 6, "too few noise inputs build a mode-3 model");
    for (i, data) in inputs.iter().enumerate() {
        write(&seeds.join("structured"), &format!("prefix-{i:02}.bin"), data);
    }
    eprintln!("wrote {} mode-3 file seeds (and as many split plans) and {} structured inputs", files.len(), 8 + inputs.len());
}
