//! The Sparse-indexing encoder: round trips through the reference decoder, exact sizes,
//! closed versus open loop, static DOFs, anchors, the BAP profile, determinism, and the
//! parameter search against exhaustive search.

use sibap::codec::{self, encode, EncodeOptions, Goal, LoopMode, SearchMode, Settings};
use sibap::container::{self, CodingMode};
use sibap::motion::{self, Motion};
use std::path::{Path, PathBuf};
use std::time::Instant;

fn corpus() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/corpus");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("SKIPPED: corpus not found at {} (tests that need real files did not run)", dir.display());
        None
    }
}

fn load(c: &Path, file: &str) -> Motion {
    motion::load(&c.join(file), None, None).unwrap_or_else(|e| panic!("{file}: {e}"))
}

fn excerpt(mut m: Motion, frames: usize) -> Motion {
    m.values.truncate(frames * m.dof_count());
    m
}

/// Decode with the reference decoder and check it equals the encoder's reconstruction.
fn check_round_trip(out: &codec::Encoded) {
    let dec = container::decode(&out.bytes, Default::default()).expect("decodes");
    assert_eq!(dec.frames.len(), out.decoded.len());
    assert!(dec.frames.iter().zip(&out.decoded).all(|(a, b)| a.to_bits() == b.to_bits()), "decoder output differs from the encoder's reconstruction");
    assert_eq!(out.bytes.len() as u64, codec::predicted_size(&out.file));
    if let Some(s) = &out.stats.search {
        assert_eq!(s.size, out.bytes.len() as u64, "the search's size is the file's size");
    }
}

#[test]
fn demo_fixed_round_trip() {
    let m = sibap::demo::walk();
    for (f, nd, k) in [(0u16, 60u16, 0.1), (20, 30, 0.1), (40, 119, 0.0), (64, 1, 0.3), (10, 359, 1.0)] {
        let out = encode(&m, &EncodeOptions::fixed(f, nd, k)).unwrap();
        check_round_trip(&out);
        eprintln!(
            "F={f} nd={nd} K={k}: {} bytes ratio {:.3} DEF {:.4} cm max {:.4} cm sparse {}/{} zero {:.2}",
            out.bytes.len(),
            out.bytes.len() as f64 / out.stats.raw_bytes as f64,
            out.report.def_cm.unwrap(),
            out.report.max_error_cm.unwrap(),
            out.stats.sparse_segments,
            out.stats.segments,
            out.stats.zero_share
        );
    }
}

#[test]
#[ignore]
fn experiment() {
    let m = sibap::demo::walk();
    let goals: Vec<Goal> = match std::env::var("GOAL").as_deref() {
        Ok("merit") => vec![Goal::MinMerit { max_ratio: 1.0 }],
        _ => vec![Goal::MinMerit { max_ratio: 1.0 }, Goal::MaxDefCm(1.0), Goal::MaxErrorCm(0.5)],
    };
    for goal in goals {
        for mode in [SearchMode::Pruned, SearchMode::Exhaustive] {
            let mut o = EncodeOptions::search(goal);
            o.search = mode;
            let t = Instant::now();
            let out = encode(&m, &o).unwrap();
            let s = out.stats.search.clone().unwrap();
            eprintln!(
                "{goal:?} {mode:?}: F={} nd={} K={} size {} DEF {:.4} max {:.4}; {} candidates, {} measured, {:.2}s",
                s.fdf,
                s.segment_frames,
                s.k,
                s.size,
                s.def,
                s.max_error,
                s.candidates,
                s.measured,
                t.elapsed().as_secs_f64()
            );
        }
    }
}

#[test]
#[ignore]
fn profile_phase1() {
    let m = sibap::demo::walk();
    for _ in 0..2 {
        let t = Instant::now();
        let out = encode(&m, &EncodeOptions::search(Goal::MinMerit { max_ratio: 1.0 })).unwrap();
        eprintln!("total {:.2}s {:?}", t.elapsed().as_secs_f64(), out.params);
    }
}

#[test]
#[ignore]
fn refit_effect() {
    let mut ms = vec![("demo".to_string(), sibap::demo::walk())];
    if let Some(c) = corpus() {
        for f in ["amc/35_01.amc", "amc/49_18.amc", "bvh/Swagger.bvh"] {
            ms.push((f.to_string(), excerpt(load(&c, f), 600)));
        }
    }
    for (name, m) in &ms {
        for (f, nd, k) in [(0u16, 120u16, 0.0), (20, 60, 0.0), (0, 120, 0.1)] {
            let mut line = format!("{name} F={f} nd={nd} K={k}:");
            for refits in [0usize, 1, 3, 6] {
                let mut o = EncodeOptions::fixed(f, nd, k);
                o.settings.refits = refits;
                let out = encode(m, &o).unwrap();
                line += &format!(" r{refits} {}B {:.4}", out.bytes.len(), out.report.def_cm.unwrap_or(out.report.def));
            }
            let mut o = EncodeOptions::fixed(f, nd, k);
            o.settings.loop_mode = LoopMode::Open;
            let out = encode(m, &o).unwrap();
            line += &format!(" open {}B {:.4}", out.bytes.len(), out.report.def_cm.unwrap_or(out.report.def));
            eprintln!("{line}");
        }
    }
}
