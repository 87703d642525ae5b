//! Decode throughput: SIB against a memcpy of the same decoded size (in the same run),
//! the MPEG-4-style baseline decoder and zstd decompression of the raw f32 matrix.
//!
//! ```sh
//! cargo bench --bench decode                 # all groups
//! cargo bench --bench decode -- demo-dense   # one group
//! ```
//!
//! Every group decodes one clip and reports throughput twice: in decoded bytes
//! (`4 * n * M`, group `.../bytes`) and in decoded values (`n * M`, group
//! `.../values`). Single core: nothing here runs on more than one thread.
//!
//! Clips:
//! - `demo-dense-b8-1000x66`: the built-in demo walk (1000 frames, 66 DOFs), SIB dense,
//!   `b = 8`, `F = 0`, `n_d = 120`, `K = 0` (every coded value a table index) — the
//!   configuration of the issue's "half of memcpy" target;
//! - `35_01-dense-b8` and `35_01-sparse-b8`: CMU walk 35_01 from `../shared/corpus`
//!   (skipped, with a message, when the corpus is absent), dense as above and sparse
//!   (improved encoder, `K = 0.1`, the same `F` and `n_d`);
//! - `demo-predictive-1000x66` and `35_01-predictive`: SIB 1.1 predictive segments
//!   (mode 2) under the predictive encoder's default goal, DEF <= 2 cm. These groups
//!   also time `sib-mode3`, the same motion encoded with SIB 1.4's mode 3 and read by
//!   the reference decoder, and `prefix-candidate`: the same segments re-coded in the candidate
//!   prefix-code mode (`sibap_research::prefix_mode`, not in the spec; its tables
//!   built before timing, as a client keeps them), which decodes to the same frames.
//!
//! The baseline stream of each group is the baseline at the SIB file's DEF
//! (`sibap_research::evaluation::baseline_at_def`), so both decoders rebuild the same motion at
//! the same error.

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sibap::predictive::ResidualCoder;
use sibap::{decode_into, CodingMode, DecoderOptions};
use sibap_encoder::predictive::PredictiveOptions;
use sibap_encoder::{encode, EncodeOptions, Settings};
use sibap_motion::metrics::Reference;
use sibap_motion::Motion;
use sibap_research::evaluation::baseline_at_def;
use sibap_research::prefix_mode::{PrefixFile, Scratch};
use std::path::Path;
use std::time::Duration;

struct Case {
    name: String,
    sib: Vec<u8>,
    baseline: Vec<u8>,
    zstd: Vec<u8>,
    /// `n * M` values the SIB file decodes to.
    values: usize,
    /// `frames * dofs` of the baseline / raw matrix (the motion's own layout).
    motion_values: usize,
    /// The predictive file re-coded in the candidate prefix mode.
    prefix: Option<PrefixFile>,
    /// The same motion encoded with SIB 1.4's mode 3 (`--prefix-codes`): the same
    /// residuals and frames, read by the reference decoder.
    sib_mode3: Option<Vec<u8>>,
}

fn case(name: &str, motion: &Motion, settings: Settings, k: f64, want: CodingMode) -> Case {
    let sib = encode(motion, &EncodeOptions::fixed(0, 120, k).with_settings(settings)).expect("encodable");
    case_of(name, motion, sib, want)
}

/// SIB 1.1 predictive segments under the predictive encoder's default goal (DEF 2 cm).
fn predictive_case(name: &str, motion: &Motion) -> Case {
    let sib = sibap_encoder::predictive::encode_predictive(motion, &Default::default()).expect("encodable");
    let prefix = PrefixFile::from_sib(&sib.file).expect("every segment predictive");
    let mode3 = PredictiveOptions { coder: ResidualCoder::Prefix, ..Default::default() };
    let sib_mode3 = sibap_encoder::predictive::encode_predictive(motion, &mode3).expect("encodable").bytes;
    Case { prefix: Some(prefix), sib_mode3: Some(sib_mode3), ..case_of(name, motion, sib, CodingMode::Predictive) }
}

fn case_of(name: &str, motion: &Motion, sib: sibap_encoder::Encoded, want: CodingMode) -> Case {
    let modes: Vec<CodingMode> = sib.file.segments.iter().map(|s| s.mode()).collect();
    assert!(modes.iter().all(|&m| m == want), "{name}: expected every segment {want:?}, got {modes:?}");
    let reference = Reference::new(motion).expect("posable");
    let baseline = baseline_at_def(motion, &reference, sib.report.def).encoded.bytes;
    let raw: Vec<u8> = motion.values.iter().flat_map(|v| v.to_le_bytes()).collect();
    let zstd = zstd::bulk::compress(&raw, 19).expect("zstd");
    let h = &sib.file.header;
    eprintln!(
        "{name}: {} frames x {} DOFs (M = {}); SIB {} B, baseline {} B at DEF {:.3}, zstd {} B, raw {} B",
        motion.frame_count(),
        motion.dof_count(),
        h.source_dofs,
        sib.bytes.len(),
        baseline.len(),
        sib.report.def_cm.unwrap_or(sib.report.def),
        zstd.len(),
        raw.len()
    );
    Case {
        name: name.into(),
        values: h.frame_count as usize * h.source_dofs as usize,
        motion_values: motion.values.len(),
        sib: sib.bytes,
        baseline,
        zstd,
        prefix: None,
        sib_mode3: None,
    }
}

fn cases() -> Vec<Case> {
    let demo = sibap_motion::demo::walk_frames(1000);
    let mut out = vec![case("demo-dense-b8-1000x66", &demo, Settings::paper(), 0.0, CodingMode::Dense), predictive_case("demo-predictive-1000x66", &demo)];
    let clip = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/corpus/amc/35_01.amc");
    match sibap_motion::load(&clip, None, None) {
        Ok(m) => {
            out.push(case("35_01-dense-b8", &m, Settings::paper(), 0.0, CodingMode::Dense));
            out.push(case("35_01-sparse-b8", &m, Settings::improved(), 0.1, CodingMode::Sparse));
            out.push(predictive_case("35_01-predictive", &m));
        }
        Err(e) => eprintln!("SKIPPING the corpus groups: cannot read {} ({e}); the corpus lives in ../shared/corpus (beside the workspace)", clip.display()),
    }
    out
}

fn bench_decode(c: &mut Criterion) {
    for case in cases() {
        // The same decoded size for every contestant where the layouts agree; the SIB
        // output has M source DOFs, the others the motion's columns (equal for these clips).
        let mut sib_out = vec![0f32; case.values];
        let mut base_out = vec![0f32; case.motion_values];
        let mut raw_out = vec![0u8; 4 * case.motion_values];
        let src = vec![1.5f32; case.values];
        let mut dst = vec![0f32; case.values];
        let mut zd = zstd::bulk::Decompressor::new().expect("zstd context");
        decode_into(&case.sib, &mut sib_out, DecoderOptions::default()).expect("SIB decodes");
        sibap_research::baseline::decode_into(&case.baseline, &mut base_out).expect("baseline decodes");
        assert_eq!(zd.decompress_to_buffer(&case.zstd[..], &mut raw_out[..]).expect("zstd decodes"), raw_out.len());
        let mut prefix_out = vec![0f32; case.values];
        let mut scratch = Scratch::default();
        if let Some(p) = &case.prefix {
            p.decode_into(&mut prefix_out, &mut scratch);
            assert!(prefix_out.iter().zip(&sib_out).all(|(a, b)| a.to_bits() == b.to_bits()), "{}: the candidate decodes to other frames", case.name);
        }
        let mut mode3_out = vec![0f32; case.values];
        if let Some(m3) = &case.sib_mode3 {
            decode_into(m3, &mut mode3_out, DecoderOptions::default()).expect("mode 3 decodes");
            assert!(mode3_out.iter().zip(&sib_out).all(|(a, b)| a.to_bits() == b.to_bits()), "{}: mode 3 decodes to other frames", case.name);
        }

        for (unit, throughput) in [("bytes", Throughput::Bytes(4 * case.values as u64)), ("values", Throughput::Elements(case.values as u64))] {
            let mut g = c.benchmark_group(format!("{}/{unit}", case.name));
            g.throughput(throughput);
            g.warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2)).sample_size(30);
            g.bench_function(BenchmarkId::from_parameter("memcpy"), |b| {
                b.iter(|| {
                    dst.copy_from_slice(black_box(&src));
                    black_box(&dst);
                })
            });
            g.bench_function(BenchmarkId::from_parameter("sib"), |b| {
                b.iter(|| {
                    decode_into(black_box(&case.sib), &mut sib_out, DecoderOptions::default()).unwrap();
                    black_box(&sib_out);
                })
            });
            if let Some(m3) = &case.sib_mode3 {
                g.bench_function(BenchmarkId::from_parameter("sib-mode3"), |b| {
                    b.iter(|| {
                        decode_into(black_box(m3), &mut mode3_out, DecoderOptions::default()).unwrap();
                        black_box(&mode3_out);
                    })
                });
            }
            if let Some(p) = &case.prefix {
                g.bench_function(BenchmarkId::from_parameter("prefix-candidate"), |b| {
                    b.iter(|| {
                        black_box(p).decode_into(&mut prefix_out, &mut scratch);
                        black_box(&prefix_out);
                    })
                });
            }
            g.bench_function(BenchmarkId::from_parameter("baseline"), |b| {
                b.iter(|| {
                    sibap_research::baseline::decode_into(black_box(&case.baseline), &mut base_out).unwrap();
                    black_box(&base_out);
                })
            });
            g.bench_function(BenchmarkId::from_parameter("zstd"), |b| {
                b.iter(|| {
                    zd.decompress_to_buffer(black_box(&case.zstd[..]), &mut raw_out[..]).unwrap();
                    black_box(&raw_out);
                })
            });
            g.finish();
        }
    }
}

criterion_group!(benches, bench_decode);
criterion_main!(benches);
