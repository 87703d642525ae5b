//! Replays every committed fuzz input — the seed corpora that `fuzz/seed-dirs.txt`
//! lists for each target (synthesized seeds in `fuzz/seeds/` and the conformance
//! vectors, read in place) and the regression inputs `fuzz/regressions/<target>/` — through the same checks the
//! fuzz targets run (`sibap_fuzzing`), on the stable toolchain, as part of plain
//! `cargo test`. Also runs the conformance vectors through the file checks.
//!
//! A regression input for a bug that is not fixed yet is listed in
//! `fuzz/open-bugs.txt`: the main replay skips it and an `#[ignore]`d test below
//! replays it alone, so CI stays green until the fix lands; the fix removes both
//! (see `fuzz/README.md`).
//!
//! `cargo test --test fuzz_replay -- --ignored write_seeds` regenerates the seed
//! corpora (deterministically) from synthesized models, the conformance vectors when
//! present and small excerpts of the real corpus in `../shared/corpus`.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use sibap_fuzzing::TARGETS;

// The allocator the fuzz targets install: the checks then bound every reader's peak
// heap here too (sibap_fuzzing::alloc; per-thread counters, so parallel tests do not
// disturb each other).
#[global_allocator]
static ALLOC: sibap_fuzzing::alloc::Counting = sibap_fuzzing::alloc::Counting;

/// Regression inputs of bugs not fixed yet, from `fuzz/open-bugs.txt`
/// (`target|file|panic message` per line): `(target, file name)`. Each has an
/// `#[ignore]`d test of its own below.
fn open_bugs() -> Vec<(String, String)> {
    let text = std::fs::read_to_string(root().join("fuzz/open-bugs.txt")).unwrap_or_default();
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| {
            let mut parts = l.splitn(3, '|');
            let (t, f) = (parts.next().unwrap().to_string(), parts.next().expect("target|file|message").to_string());
            assert!(parts.next().is_some_and(|m| !m.is_empty()), "open-bugs.txt: no panic message in {l:?}");
            (t, f)
        })
        .collect()
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn inputs(dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut v: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file() && !is_note(p)).collect();
    v.sort();
    v
}

/// `README.md` / `*.txt` files next to the inputs describe them; they are not inputs.
fn is_note(p: &Path) -> bool {
    matches!(p.extension().and_then(|e| e.to_str()), Some("md" | "txt"))
}

fn check(target: &str, f: fn(&[u8]), path: &Path) -> Result<(), String> {
    let data = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    catch_unwind(AssertUnwindSafe(|| f(&data))).map_err(|p| {
        let msg = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default();
        format!("{target}: {}: {msg}", path.display())
    })
}

/// The seed directories of a target, from `fuzz/seed-dirs.txt` (shared with
/// `fuzz/ci.sh`).
fn seed_dirs(target: &str) -> Vec<PathBuf> {
    let text = std::fs::read_to_string(root().join("fuzz/seed-dirs.txt")).expect("fuzz/seed-dirs.txt");
    let line = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .find(|l| l.split_whitespace().next() == Some(target))
        .unwrap_or_else(|| panic!("fuzz/seed-dirs.txt has no line for target {target}"));
    line.split_whitespace().skip(1).map(|d| root().join("fuzz").join(d)).collect()
}

/// The inputs of one kind (`seeds` or `regressions`) of a target.
fn target_inputs(kind: &str, target: &str) -> Vec<PathBuf> {
    match kind {
        "seeds" => seed_dirs(target).iter().flat_map(|d| inputs(d)).collect(),
        _ => inputs(&root().join("fuzz").join(kind).join(target)),
    }
}

fn replay(kind: &str) -> usize {
    let mut failures = Vec::new();
    let mut count = 0;
    let open = open_bugs();
    // A seed may be the very input of an open bug (a generated seed the fuzzer
    // crashed on at once): it is replayed by that bug's ignored test, not here.
    let open_inputs: Vec<(String, Vec<u8>)> =
        open.iter().filter_map(|(t, n)| std::fs::read(root().join("fuzz/regressions").join(t).join(n)).ok().map(|b| (t.clone(), b))).collect();
    for &(target, f) in TARGETS {
        for path in target_inputs(kind, target) {
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if kind == "regressions" && open.iter().any(|(t, n)| t == target && *n == name) {
                continue;
            }
            if kind == "seeds" && std::fs::read(&path).is_ok_and(|b| open_inputs.iter().any(|(t, o)| t == target && *o == b)) {
                eprintln!("skipped {}: the input of an open bug (fuzz/open-bugs.txt)", path.display());
                continue;
            }
            count += 1;
            if let Err(e) = check(target, f, &path) {
                failures.push(e);
            }
        }
    }
    assert!(failures.is_empty(), "{} of {count} {kind} inputs fail:\n{}", failures.len(), failures.join("\n"));
    count
}

#[test]
fn every_seed_input_passes_its_target() {
    let n = replay("seeds");
    eprintln!("replayed {n} seed inputs");
}

#[test]
fn every_regression_input_passes_its_target() {
    let n = replay("regressions");
    eprintln!("replayed {n} regression inputs");
}

#[test]
fn every_target_has_a_seed_corpus_and_a_fuzz_target() {
    for &(target, _) in TARGETS {
        for dir in seed_dirs(target) {
            assert!(!inputs(&dir).is_empty(), "seed directory {} of {target} is empty or missing", dir.display());
        }
        assert!(root().join("fuzz/fuzz_targets").join(format!("{target}.rs")).is_file(), "no fuzz/fuzz_targets/{target}.rs");
    }
    for (target, name) in open_bugs() {
        assert!(root().join("fuzz/regressions").join(&target).join(&name).is_file(), "open-bugs.txt lists a missing input {target}/{name}");
    }
}

/// The conformance vectors (when the suite has been generated) through the checks of
/// the file targets, so a vector added later is covered without a seed update.
#[test]
fn conformance_vectors_pass_the_file_checks() {
    let dir = root().join("conformance/vectors");
    let files: Vec<PathBuf> = inputs(&dir).into_iter().filter(|p| p.extension().is_some_and(|e| e == "sib")).collect();
    if files.is_empty() {
        eprintln!("SKIPPED: no conformance vectors in {} yet", dir.display());
        return;
    }
    let mut failures = Vec::new();
    for path in &files {
        let data = std::fs::read(path).unwrap();
        let split_inputs = [
            sibap_fuzzing::SplitPlan::encode(sibap::Recovery::Strict, &[], &data),
            sibap_fuzzing::SplitPlan::encode(sibap::Recovery::Strict, &[7, 0, 13], &data),
            sibap_fuzzing::SplitPlan::encode(sibap::Recovery::ResumeAtAnchor, &[5, 64], &data),
            data.clone(), // a bare file: its own plan
        ];
        let mut run = |name: &str, f: &dyn Fn()| {
            if let Err(p) = catch_unwind(AssertUnwindSafe(f)) {
                let msg = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default();
                failures.push(format!("{name}: {}: {msg}", path.display()));
            }
        };
        run("decode", &|| sibap_fuzzing::decode(&data));
        run("differential", &|| sibap_fuzzing::differential(&data));
        for s in &split_inputs {
            run("stream_split", &|| sibap_fuzzing::stream_split(s));
        }
    }
    assert!(failures.is_empty(), "{} failures:\n{}", failures.len(), failures.join("\n"));
}

/// The motion seeds that are whole (synthetic, or excerpts cut at a frame boundary)
/// must be accepted by their reader, so the fuzzer starts from inputs that reach the
/// round-trip checks; the `-head` excerpts are cut mid-file on purpose.
#[test]
fn whole_motion_seeds_are_accepted_by_their_readers() {
    use sibap_motion::{amc, asf, bap, bvh};
    let dir = root().join("fuzz/seeds/motion_text");
    let mut whole = 0;
    for p in inputs(&dir) {
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if name.contains("-head") {
            continue;
        }
        let data = std::fs::read(&p).unwrap();
        let text = String::from_utf8_lossy(&data[1..]).into_owned();
        let ok = match data[0] % 5 {
            0 => asf::parse(&text, &name).map(|_| ()).map_err(|e| e.to_string()),
            1 => amc::parse(&text, &name, &asf::parse(sibap_fuzzing::BUILTIN_ASF, "b.asf").unwrap(), amc::DEFAULT_FRAME_RATE)
                .map(|_| ())
                .map_err(|e| e.to_string()),
            2 => {
                let (a, m) = text.split_once('\0').unwrap();
                amc::parse(m, &name, &asf::parse(a, "a.asf").unwrap(), amc::DEFAULT_FRAME_RATE).map(|_| ()).map_err(|e| e.to_string())
            }
            3 => bvh::parse(&text, &name).map(|_| ()).map_err(|e| e.to_string()),
            _ => bap::parse(&text, &name).map(|_| ()).map_err(|e| e.to_string()),
        };
        assert!(ok.is_ok(), "{name}: {ok:?}");
        whole += 1;
    }
    assert!(whole >= 5, "only {whole} whole motion seeds");
}

// ---------------------------------------------------------------------------------
// Open regressions: one ignored test each, here, replaying the input alone (see
// fuzz/README.md, "When a target finds something"). None is open now.
