//! The C side of the C API: `examples/sib_decode.c` compiled with the system C
//! compiler against the static library and judged over the whole conformance suite in
//! each of its three modes (whole buffer, streaming, into a caller's buffer); the
//! example of `docs/bindings-c.md` compiled against the shared library and run.
//!
//! The same program goes through `sibap conformance run --decoder` in
//! `crates/capi/ci.sh` (run by `.ci/run`).

use sibap::conformance::{find_error_code, judge, ExpectEntry, Manifest, Outcome};
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("repository root")
}

/// A directory holding this crate's static and shared libraries, built for this
/// test. Always built (incrementally) into a target directory of its own: libraries
/// left in `target/<profile>` by an earlier `cargo build` may be stale, and the
/// running `cargo test` holds the main target directory's lock.
fn lib_dir() -> PathBuf {
    let libs = ["libsibap_capi.a", "libsibap_capi.so"];
    let exe = std::env::current_exe().expect("test executable");
    let dir = exe.parent().and_then(Path::parent).expect("target/<profile>").to_path_buf();
    let own = dir.parent().expect("target").join("capi-test");
    let status = std::process::Command::new(env!("CARGO"))
        .args(["build", "--quiet", "-p", "sibap-capi", "--target-dir"])
        .arg(&own)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."))
        .status()
        .expect("cargo runs");
    assert!(status.success(), "cargo build -p sibap-capi failed");
    let built = own.join("debug");
    for lib in libs {
        assert!(built.join(lib).is_file(), "{} missing after cargo build -p sibap-capi", built.join(lib).display());
    }
    built
}

fn cc() -> String {
    std::env::var("CC").unwrap_or_else(|_| "cc".into())
}

/// A scratch directory of this test binary's own, inside the target directory.
fn scratch(name: &str) -> PathBuf {
    let d = lib_dir().join("capi-tests").join(name);
    std::fs::create_dir_all(&d).expect("scratch dir");
    d
}

fn compile(source: &Path, exe: &Path, link: &[String]) {
    let include = Path::new(env!("CARGO_MANIFEST_DIR")).join("include");
    let mut cmd = Command::new(cc());
    cmd.args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-O1", "-o"]).arg(exe).arg(source).arg("-I").arg(&include).args(link);
    let out = cmd.output().unwrap_or_else(|e| panic!("cannot run the C compiler {:?}: {e}", cc()));
    assert!(out.status.success(), "{cmd:?} failed:\n{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
}

/// Link against the static library (with the system libraries Rust's std needs).
fn static_link() -> Vec<String> {
    let mut v = vec![lib_dir().join("libsibap_capi.a").display().to_string()];
    v.extend(["-lpthread", "-ldl", "-lm", "-lrt", "-lutil", "-lgcc_s"].map(String::from));
    v
}

/// Link against the shared library, found at run time through the rpath.
fn dynamic_link() -> Vec<String> {
    let d = lib_dir().display().to_string();
    vec![format!("-L{d}"), "-lsibap_capi".into(), format!("-Wl,-rpath,{d}")]
}

/// What the program did with one vector, as the runner sees an external decoder (the
/// streaming mode also reports how many frames it pulled before the error).
fn run_program(exe: &Path, mode: &str, input: &Path, out: &Path) -> Outcome {
    let _ = std::fs::remove_file(out);
    let o = match Command::new(exe).arg(mode).arg(input).arg(out).output() {
        Ok(o) => o,
        Err(e) => return Outcome::Broken(format!("cannot run {}: {e}", exe.display())),
    };
    let text = format!("{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    match o.status.code() {
        Some(0) => match std::fs::read(out) {
            Ok(b) => Outcome::Output(b),
            Err(_) => Outcome::Broken("exited 0 but wrote no output".into()),
        },
        Some(1) => {
            let found = find_error_code(&text);
            let frames_output = text.split("(after ").nth(1).and_then(|t| t.split(' ').next()).and_then(|n| n.parse().ok());
            Outcome::Rejected { code: found.map(|f| f.0), offset: found.and_then(|f| f.1), message: text.trim().to_string(), frames_output }
        }
        Some(c) => Outcome::Broken(format!("exit status {c}: {}", text.trim())),
        None => Outcome::Broken(format!("killed by a signal: {}", text.trim())),
    }
}

fn manifest() -> (PathBuf, Manifest) {
    let suite = repo().join("conformance");
    let text = std::fs::read_to_string(suite.join("manifest.json")).expect("conformance/manifest.json");
    (suite, serde_json::from_str(&text).expect("manifest"))
}

#[test]
fn sib_decode_passes_the_whole_conformance_suite_in_every_mode() {
    let dir = scratch("conformance");
    let exe = dir.join("sib_decode");
    compile(&Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/sib_decode.c"), &exe, &static_link());
    let (suite, manifest) = manifest();
    assert!(manifest.vectors.len() > 100, "suspiciously small suite");
    let mut failures = Vec::new();
    for mode in ["--whole", "--stream", "--into"] {
        let mut passed = 0;
        for e in &manifest.vectors {
            let (expected, skel_ignored) = match &e.expect {
                ExpectEntry::Decode { output, .. } => (Some(std::fs::read(suite.join(output)).expect("expected output")), None),
                ExpectEntry::Reject { skel_ignored_output: Some(o), .. } => (None, Some(std::fs::read(suite.join(o)).expect("skel-ignored output"))),
                ExpectEntry::Reject { .. } => (None, None),
            };
            let outcome = run_program(&exe, mode, &suite.join(&e.file), &dir.join("out.f32"));
            if mode == "--stream" {
                // The streaming mode must report the frames it pulled before failing.
                if let (ExpectEntry::Reject { .. }, Outcome::Rejected { frames_output: None, message, .. }) = (&e.expect, &outcome) {
                    failures.push(format!("{mode} {}: no frame count in {message:?}", e.name));
                }
            }
            let r = judge(e, expected.as_deref(), skel_ignored.as_deref(), &outcome);
            if r.pass {
                passed += 1;
            } else {
                failures.push(format!("{mode} {}: expected {}, got {} ({})", r.name, r.expected, r.got, r.detail));
            }
        }
        println!("sib_decode {mode}: {passed} passed, {} failed of {} vectors", manifest.vectors.len() - passed, manifest.vectors.len());
    }
    assert!(failures.is_empty(), "{} failures:\n{}", failures.len(), failures.join("\n"));
}

/// The ```c block of docs/bindings-c.md that follows the "tested example" marker.
fn doc_example() -> String {
    let md = std::fs::read_to_string(repo().join("docs/bindings-c.md")).expect("docs/bindings-c.md");
    let after = md.split("<!-- tested example: crates/capi/tests/c_program.rs -->").nth(1).expect("the tested-example marker");
    let block = after.split("```c\n").nth(1).expect("a ```c block after the marker");
    block.split("\n```").next().expect("closing fence").to_string()
}

#[test]
fn the_docs_example_compiles_against_the_shared_library_and_runs() {
    let dir = scratch("doc-example");
    let src = dir.join("example.c");
    std::fs::write(&src, doc_example()).expect("write example");
    let exe = dir.join("example");
    compile(&src, &exe, &dynamic_link());
    let (suite, manifest) = manifest();
    // A valid vector: the example prints its frame count and first value.
    let e = manifest.vectors.iter().find(|e| matches!(e.expect, ExpectEntry::Decode { .. })).expect("a valid vector");
    let ExpectEntry::Decode { frames, dofs, .. } = e.expect else { unreachable!() };
    let o = Command::new(&exe).arg(suite.join(&e.file)).output().expect("run the example");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "example failed on {}: {stdout}{}", e.name, String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains(&format!("{frames} frames x {dofs} DOFs")), "unexpected output: {stdout}");
    // An invalid vector: the error's code name and offset.
    let x = manifest.vectors.iter().find(|e| matches!(e.expect, ExpectEntry::Reject { .. })).expect("an invalid vector");
    let ExpectEntry::Reject { error, offset, .. } = &x.expect else { unreachable!() };
    let o = Command::new(&exe).arg(suite.join(&x.file)).output().expect("run the example");
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(!o.status.success(), "example accepted {}", x.name);
    assert!(text.contains(&format!("{error} at byte {offset}")), "unexpected output: {text}");
}
