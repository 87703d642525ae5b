//! The generators make and exercise SIB 1.4 mode 3 (predictive with prefix codes,
//! spec 5.4) without taking mode 2's share: `synth::arbitrary_file` (the `structured`
//! target, the seeds, `sibap conformance fuzz`), the hostile mode-3 shapes, the
//! stream faults of `gen::stream_fault` (their errors are the spec's, in both
//! readers), the generator's cases and the mode-3 seeds.

use std::collections::BTreeMap;

use arbitrary::Unstructured;
use sibap::format::CodingMode;
use sibap::predictive::ResidualCoder;
use sibap::{DecoderOptions, ErrorCode, Limits, SegmentBody, SibFile};
use sibap_fuzzing::gen::{Expected, Generator, StreamFaultKind};
use sibap_fuzzing::{noise, synth};

// The allocator of the fuzz targets: the checks called below also bound each
// reader's peak heap (per-thread counters, so parallel tests do not disturb them).
#[global_allocator]
static ALLOC: sibap_fuzzing::alloc::Counting = sibap_fuzzing::alloc::Counting;

/// The longest run of zeros of any coded column of a predictive body.
fn longest_zero_run(columns: &[sibap::predictive::ColumnCoding], residuals: &[i32]) -> usize {
    let c = columns.len();
    let mut best = 0;
    for j in (0..c).filter(|&j| columns[j].model != 0) {
        let mut run = 0;
        for q in residuals.iter().skip(j).step_by(c) {
            run = if *q == 0 { run + 1 } else { 0 };
            best = best.max(run);
        }
    }
    best
}

#[test]
fn arbitrary_files_hold_mode_3_and_keep_mode_2s_share() {
    let mut modes: BTreeMap<&str, usize> = BTreeMap::new();
    let (mut runs_16, mut escapes, mut long_escapes, mut model_0, mut both, mut files) = (0, 0, 0, 0, 0, 0);
    for seed in 0..1500u64 {
        let data = noise(0xA11_0000 + seed, 4096);
        let Ok(model) = synth::arbitrary_file(&mut Unstructured::new(&data)) else { continue };
        files += 1;
        for s in &model.segments {
            *modes
                .entry(match s.mode() {
                    CodingMode::Dense => "dense",
                    CodingMode::Sparse => "sparse",
                    CodingMode::Predictive => "mode 2",
                    CodingMode::PredictivePrefix => "mode 3",
                    _ => "other",
                })
                .or_default() += 1;
            if let SegmentBody::Predictive { columns, residuals, coder: ResidualCoder::Prefix, .. } = &s.body {
                runs_16 += (longest_zero_run(columns, residuals) >= 16) as usize;
                escapes += residuals.iter().any(|q| q.unsigned_abs() > 15) as usize;
                long_escapes += residuals.iter().any(|q| q.unsigned_abs() >= 1 << 16) as usize;
                model_0 += columns.iter().any(|c| c.model == 0) as usize;
            }
        }
        let coders: Vec<CodingMode> = model.segments.iter().map(|s| s.mode()).collect();
        both += (coders.contains(&CodingMode::Predictive) && coders.contains(&CodingMode::PredictivePrefix)) as usize;
        // Valid, and both readers agree on it, damaged or not (the targets' checks).
        if seed % 5 == 0 {
            sibap_fuzzing::differential(&model.write().expect("synth models are valid"));
            sibap_fuzzing::structured(&data);
        }
    }
    let total: usize = modes.values().sum();
    let share = |k: &str| modes.get(k).copied().unwrap_or(0) as f64 / total as f64;
    println!("{files} files, segments {modes:?}; mode 3: {runs_16} with a run of 16, {escapes} with escapes, {long_escapes} long, {model_0} with model 0; {both} files with both");
    // A quarter of the segments mode 2, as before mode 3; an eighth mode 3.
    assert!((0.21..0.29).contains(&share("mode 2")), "mode 2: {:.3} of the segments", share("mode 2"));
    assert!((0.09..0.16).contains(&share("mode 3")), "mode 3: {:.3} of the segments", share("mode 3"));
    for (what, n) in [
        ("a run of 16 zeros", runs_16),
        ("an escape", escapes),
        ("an escape over 16 raw bits", long_escapes),
        ("a model-0 column", model_0),
        ("both coders", both),
    ] {
        assert!(n >= 10, "only {n} mode-3 segments (or files) with {what}");
    }
}

#[test]
fn stream_faults_get_the_errors_the_spec_prescribes_in_both_readers() {
    let mut seen: BTreeMap<(String, StreamFaultKind), usize> = BTreeMap::new();
    let mut prescribed = 0;
    for seed in 0..1200u64 {
        let coder = if seed % 3 == 0 { ResidualCoder::Rans } else { ResidualCoder::Prefix };
        let data = noise(0xFA17_0000 + seed, 4096);
        let mut u = Unstructured::new(&data);
        let Ok(model) = synth::arbitrary_predictive_file(&mut u, coder) else { continue };
        let bytes = model.write().expect("synth models are valid");
        let Some(fault) = sibap_fuzzing::gen::stream_fault(&mut u, &model, &bytes).unwrap_or(None) else { continue };
        let SegmentBody::Predictive { coder: damaged, .. } = model.segments[fault.segment].body else { panic!("{}: not a predictive segment", fault.what) };
        *seen.entry((format!("{damaged:?}"), fault.kind)).or_default() += 1;
        if let Some((code, offset)) = fault.expected {
            prescribed += 1;
            match Expected::of(&fault.bytes) {
                Expected::Reject { code: c, offset: o, .. } => assert_eq!((c, o), (code, offset), "{}", fault.what),
                other => panic!("{}: the reference says {}, the spec {code} at {offset}", fault.what, other.summary()),
            }
        }
        // The decoder, the model reader and the streaming decoder agree (with the
        // memory bounds), as the file targets check.
        sibap_fuzzing::differential(&fault.bytes);
        sibap_fuzzing::stream_split(&fault.bytes);
    }
    println!("{prescribed} faults with a prescribed error; by coder and kind: {seen:?}");
    use StreamFaultKind as K;
    for kind in [K::Truncated, K::RawBitsCut, K::PaddingBit, K::TrailingBytes, K::RunPastLastRow, K::WrongLength, K::BitFlip] {
        let n = seen.get(&("Prefix".to_string(), kind)).copied().unwrap_or(0);
        assert!(n >= 10, "only {n} mode-3 faults {kind:?}");
    }
    for kind in [K::Truncated, K::TrailingBytes, K::WrongLength, K::BitFlip] {
        let n = seen.get(&("Rans".to_string(), kind)).copied().unwrap_or(0);
        assert!(n >= 5, "only {n} mode-2 faults {kind:?}");
    }
}

#[test]
fn hostile_prefix_shapes_are_valid_mode_3_and_every_reader_keeps_its_bound() {
    let mut kinds = 0;
    let (mut runs, mut mixed) = (0, 0);
    for i in 0..48u64 {
        // As the structured target builds them: a first byte 0xD0..=0xD7, then the shape.
        let data = [&[sibap_fuzzing::HOSTILE_PREFIX_STRUCTURED + (i % 8) as u8][..], &noise(0x4057_0000 + i, 256 + 64 * i as usize)].concat();
        let model = synth::arbitrary_hostile_prefix_file(&mut Unstructured::new(&data[1..])).expect("enough bytes");
        let modes: Vec<CodingMode> = model.segments.iter().map(|s| s.mode()).collect();
        assert!(modes.contains(&CodingMode::PredictivePrefix) || modes.is_empty(), "input {i}: no mode-3 segment");
        assert!(modes.iter().all(|m| m.is_predictive()), "input {i}: {modes:?}");
        assert_eq!(model.header.version_minor, 4, "[ENC-3]: 1.4 for mode 3");
        mixed += modes.contains(&CodingMode::Predictive) as usize;
        let longest = model
            .segments
            .iter()
            .filter_map(|s| match &s.body {
                SegmentBody::Predictive { columns, residuals, .. } => Some(longest_zero_run(columns, residuals)),
                _ => None,
            })
            .max()
            .unwrap_or(0);
        runs += (longest >= 16) as usize;
        kinds += 1;
        // The target's whole check: round trip, both readers, streaming, memory bounds,
        // mutations and stream faults.
        sibap_fuzzing::structured(&data);
    }
    assert_eq!(kinds, 48);
    assert!(runs >= 10 && mixed >= 3, "{runs} shapes with runs of 16 zeros, {mixed} mixing in mode 2");
    // The mode-2 shapes are still all mode 2 (their inputs build what they built).
    for i in 0..16u64 {
        let data = noise(0x4057_1000 + i, 512);
        let model = synth::arbitrary_hostile_file(&mut Unstructured::new(&data)).expect("enough bytes");
        assert!(model.segments.iter().all(|s| s.mode() == CodingMode::Predictive), "input {i}");
    }
}

#[test]
fn golden_files_cover_mode_3_as_well_as_mode_2() {
    let files = sibap_fuzzing::golden_files();
    let mut covered: Vec<&str> = Vec::new();
    for b in &files {
        covered.extend(sibap_fuzzing::features(&SibFile::read(b, &Limits::default()).unwrap()));
    }
    for f in [
        "predictive",
        "predictive-anchor",
        "predictive-long-escape",
        "predictive-model-0",
        "prefix",
        "prefix-anchor",
        "prefix-escape",
        "prefix-long-escape",
        "prefix-model-0",
        "prefix-run-16",
    ] {
        assert!(covered.contains(&f), "no golden file has {f}");
    }
}

#[test]
fn generator_cases_include_mode_3_files_and_stream_faults() {
    let g = Generator::new(0);
    let (mut valid_mode3, mut faults, mut prescribed_stream_errors) = (0, 0, 0);
    for i in 0..400 {
        let case = g.case(i);
        assert!(!matches!(case.expected, Expected::Inconsistent(_)), "{}: {}", case.origin, case.expected.summary());
        if case.origin.contains("Prefix stream:") {
            faults += 1;
            if matches!(case.expected, Expected::Reject { code: ErrorCode::BadStream, .. }) {
                prescribed_stream_errors += 1;
            }
        }
        if case.expected.is_valid() {
            let f = SibFile::read(&case.bytes, &Limits::default()).expect("both readers accept what the reference decodes");
            valid_mode3 += f.segments.iter().any(|s| s.mode() == CodingMode::PredictivePrefix) as usize;
        }
    }
    println!("{valid_mode3} valid files with mode 3, {faults} mode-3 stream faults ({prescribed_stream_errors} BAD_STREAM)");
    assert!(valid_mode3 >= 20 && faults >= 15 && prescribed_stream_errors >= 8, "{valid_mode3} valid mode-3 files, {faults} mode-3 stream faults");
}

#[test]
fn prefix_seeds_are_valid_or_rejected_as_named() {
    let seeds = sibap_fuzzing::prefix_seed_files();
    let mut names = Vec::new();
    for (name, bytes) in &seeds {
        assert!(bytes.len() <= 65536, "{name}: {} bytes", bytes.len());
        let d = sibap::decode(bytes, DecoderOptions::default());
        if let Some(kind) = name.strip_prefix("prefix-fault-") {
            let e = d.err().unwrap_or_else(|| panic!("{name} decodes"));
            let want = if kind == "no-stream" { ErrorCode::BadLength } else { ErrorCode::BadStream };
            if kind != "bit-flip" {
                assert_eq!(e.code, want, "{name}: {e}");
            }
        } else {
            let f = SibFile::read(bytes, &sibap_fuzzing::compare_limits()).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(d.is_ok(), "{name}: {:?}", d.err());
            assert!(f.segments.iter().any(|s| s.mode() == CodingMode::PredictivePrefix), "{name} has no mode-3 segment");
        }
        // What the file targets check on a seed.
        sibap_fuzzing::decode(bytes);
        sibap_fuzzing::differential(bytes);
        names.push(name.as_str());
    }
    assert!(names.iter().filter(|n| n.starts_with("prefix-synth-")).count() >= 3, "{names:?}");
    assert_eq!(names.iter().filter(|n| n.starts_with("prefix-fault-")).count(), 7, "{names:?}");
    assert!(names.iter().filter(|n| n.starts_with("hostile-m3-")).count() >= 5, "{names:?}");
    // Two hostile seeds hold more residuals than the decoders cache, their runs
    // straddling the cache's end.
    let past_cache = seeds
        .iter()
        .filter(|(name, b)| {
            let Some(f) = name.starts_with("hostile-m3-").then(|| SibFile::read(b, &sibap_fuzzing::compare_limits()).unwrap()) else { return false };
            f.segments.iter().any(|s| match &s.body {
                SegmentBody::Predictive { columns, coder: ResidualCoder::Prefix, .. } => {
                    let cached = sibap::predictive::RESIDUAL_CACHE_BYTES / (4 * columns.len().max(1));
                    columns.iter().any(|c| c.model != 0) && (s.rows as usize) > cached && cached % 16 != 0
                }
                _ => false,
            })
        })
        .count();
    assert!(past_cache >= 2, "{past_cache} mode-3 seeds past the residual cache");
}
