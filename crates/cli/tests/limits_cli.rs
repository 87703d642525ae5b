//! `sibap encode` and the default decoder limits (spec 8, 12.2 [ENC-2]) and the
//! encoder's memory budget: a motion whose file a default decoder would reject is
//! refused before any work, with one line naming the joint or count and the way
//! out; `--allow-nonportable` writes it and names the limit raised; `--memory-budget`
//! is parsed, checked and applied.

use std::fmt::Write as _;
use std::process::{Command, Output};

fn sibap() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sibap"))
}

/// A BVH chain of `joints` joints (the root moves, the rest have no channels),
/// `name` for joint 1, three frames.
fn chain_bvh(joints: usize, name: &str) -> String {
    let mut s = String::from("HIERARCHY\n");
    for k in 0..joints {
        let (kw, n) = if k == 0 {
            ("ROOT", "root".to_string())
        } else if k == 1 {
            ("JOINT", name.to_string())
        } else {
            ("JOINT", format!("j{k}"))
        };
        let channels = if k == 0 { "3 Xposition Yposition Zrotation" } else { "0" };
        let _ = write!(s, "{kw} {n}\n{{\nOFFSET {} 0 0\nCHANNELS {channels}\n", if k == 0 { 0 } else { 1 });
    }
    s.push_str("End Site\n{\nOFFSET 1 0 0\n}\n");
    s.push_str(&"}\n".repeat(joints));
    s.push_str("MOTION\nFrames: 3\nFrame Time: 0.0333333\n0 0 0\n1 0 5\n2 1 10\n");
    s
}

fn encode(dir: &std::path::Path, bvh: &str, extra: &[&str]) -> (Output, std::path::PathBuf) {
    let input = dir.join("in.bvh");
    std::fs::write(&input, bvh).unwrap();
    let out = dir.join("out.sib");
    let mut args = vec!["encode".to_string(), input.to_string_lossy().into_owned(), "-o".into(), out.to_string_lossy().into_owned(), "--force".into()];
    args.extend(extra.iter().map(|s| s.to_string()));
    (sibap().args(&args).output().unwrap(), out)
}

fn one_line_error(o: &Output) -> String {
    assert!(!o.status.success(), "expected a failure: {}", String::from_utf8_lossy(&o.stdout));
    let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
    assert_eq!(err.lines().count(), 1, "{err}");
    err
}

#[test]
fn too_many_joints_are_refused_unless_allowed() {
    let dir = tempfile::tempdir().unwrap();
    let bvh = chain_bvh(1025, "j1");
    for v1 in [false, true] {
        let extra: &[&str] = if v1 { &["--v1"] } else { &[] };
        let (o, out) = encode(dir.path(), &bvh, extra);
        let err = one_line_error(&o);
        assert!(err.contains("1025 joints") && err.contains("joint 1024 \"j1024\"") && err.contains("--allow-nonportable"), "{err}");
        assert!(!out.exists(), "no output on refusal");
        let allowed: Vec<&str> = extra.iter().copied().chain(["--allow-nonportable"]).collect();
        let (o, out) = encode(dir.path(), &bvh, &allowed);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("warning") && err.contains("J <= 1024") && err.contains("decoders with the default limits reject this file"), "{err}");
        // What the warning says: the default validator refuses the file.
        let v = sibap().args(["validate", out.to_str().unwrap()]).output().unwrap();
        assert!(!v.status.success() && String::from_utf8_lossy(&v.stdout).contains("LIMIT_EXCEEDED"), "{}", String::from_utf8_lossy(&v.stdout));
        std::fs::remove_file(&out).unwrap();
    }
    let (o, _) = encode(dir.path(), &chain_bvh(1024, "j1"), &[]);
    assert!(o.status.success() && !String::from_utf8_lossy(&o.stderr).contains("warning"), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn a_name_past_255_bytes_is_refused_naming_the_joint() {
    let dir = tempfile::tempdir().unwrap();
    let long = "n".repeat(256);
    for extra in [&[][..], &["--allow-nonportable"], &["--v1"]] {
        let (o, out) = encode(dir.path(), &chain_bvh(3, &long), extra);
        let err = one_line_error(&o);
        assert!(err.contains("joint 1 \"nnnn") && err.contains("256 bytes") && err.contains("1 to 255"), "{err}");
        assert!(!out.exists());
    }
    let (o, _) = encode(dir.path(), &chain_bvh(3, &"n".repeat(255)), &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn memory_budget_is_parsed_and_applied() {
    let dir = tempfile::tempdir().unwrap();
    let bvh = chain_bvh(3, "j1");
    let (o, out) = encode(dir.path(), &bvh, &["--memory-budget", "1K"]);
    let err = one_line_error(&o);
    assert!(err.contains("over the memory budget of 1024 bytes") && err.contains("--memory-budget"), "{err}");
    assert!(!out.exists());
    for bad in ["lots", "0", "5X", "99999999999T"] {
        let (o, _) = encode(dir.path(), &bvh, &["--memory-budget", bad]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains("--memory-budget") && err.contains("size"), "{bad}: {err}");
    }
    for ok in ["64M", "1GiB", "4g", "100000000"] {
        let (o, _) = encode(dir.path(), &bvh, &["--memory-budget", ok]);
        assert!(o.status.success(), "{ok}: {}", String::from_utf8_lossy(&o.stderr));
    }
}
