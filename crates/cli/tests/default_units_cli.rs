//! Issue 12, parts 2, 3, 4 and 6: the default encoder (SIB 1.1 predictive, max joint
//! error <= 0.25 cm), real units (ASF :units, `--cm-per-unit`, the inferred scale of
//! CMU-style BVH), the measured point set, AMC/ASF mismatches, and output checks.

use sibap_motion::metrics::{PointSet, Reference};
use sibap_testkit::corpus;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sibap() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sibap"))
}

fn run(args: &[&str]) -> Output {
    sibap().args(args).output().unwrap()
}

fn ok_json(args: &[&str]) -> serde_json::Value {
    let o = run(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{args:?}: {e}: {}", String::from_utf8_lossy(&o.stdout)))
}

/// Fails with exactly one line on stderr, which is returned.
fn fails_one_line(args: &[&str]) -> String {
    let o = run(args);
    assert!(!o.status.success(), "{args:?} succeeded: {}", String::from_utf8_lossy(&o.stdout));
    let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
    assert_eq!(err.lines().count(), 1, "{args:?}: not one line:\n{err}");
    err
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A BVH chain with no CMU names: Root, A (10 up), B (on A: zero offset), C (10 up
/// from B), End Site. 240 frames of smooth rotations at 120 fps.
fn chain_bvh() -> String {
    let mut t = String::from(
        "HIERARCHY\nROOT Root\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n \
         JOINT A\n {\n  OFFSET 0 10 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  \
         JOINT B\n  {\n   OFFSET 0 0 0\n   CHANNELS 3 Zrotation Xrotation Yrotation\n   \
         JOINT C\n   {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    \
         End Site\n    {\n     OFFSET 0 5 0\n    }\n   }\n  }\n }\n}\nMOTION\nFrames: 240\nFrame Time: 0.0083333\n",
    );
    for i in 0..240 {
        let x = i as f64 / 120.0;
        let v = [
            x * 20.0,
            0.0,
            0.0,
            5.0 * (x * 3.0).sin(),
            2.0,
            1.0,
            30.0 * (x * 2.0).sin(),
            10.0 * (x * 5.0).cos(),
            3.0,
            20.0 * (x * 4.0).sin(),
            -15.0 * (x * 1.5).cos(),
            7.0,
            25.0 * (x * 2.5).sin(),
            5.0,
            -4.0 * x,
        ];
        t += &v.iter().map(|a| format!("{a:.5}")).collect::<Vec<_>>().join(" ");
        t.push('\n');
    }
    t
}

fn temp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

/// Decodes `sib` and measures it against `motion` (file units, the default point set).
fn measured_max_error(motion: &sibap_motion::Motion, sib: &Path) -> f64 {
    let d = sibap::decode(&std::fs::read(sib).unwrap(), Default::default()).unwrap();
    assert_eq!(d.header.source_dofs as usize, motion.dof_count());
    Reference::new(motion).unwrap().measure(&d.frames).max_error
}

/// The format the default encoder reports: SIB 1.1 predictive, SIB 1.2 when it
/// masked the initial pose, SIB 1.3 when it sorted the columns.
fn predictive_format(f: &serde_json::Value) -> bool {
    let f = f.as_str().unwrap_or("");
    f.contains("predictive") && ["SIB 1.1", "SIB 1.2", "SIB 1.3"].iter().any(|v| f.starts_with(v))
}

#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn the_default_encode_is_predictive_and_meets_its_bound() {
    // The demo needs no corpus: its report says what was written.
    let v = ok_json(&["demo", "--json"]);
    let r = &v["report"];
    assert!(predictive_format(&r["format"]), "{r}");
    assert_eq!(r["bound_on"], "max error");
    assert_eq!(r["bound"], 0.25);
    assert_eq!(r["bound_met"], true);
    assert!(r["max_error"].as_f64().unwrap() <= 0.25);
    let side = v["side_by_side"].as_array().unwrap();
    assert_eq!(side.len(), 2);
    assert!(side[0]["format"].as_str().unwrap().contains("paper") && predictive_format(&side[1]["format"]), "{side:?}");
    // The table names the version the file says (the demo walk's columns are sorted: SIB 1.3).
    assert_eq!(&side[1]["format"].as_str().unwrap()[..7], &r["format"].as_str().unwrap()[..7], "{side:?} {r}");
    assert!(side.iter().all(|c| c["decode_ns_per_frame"].as_f64().unwrap() > 0.0));

    // A corpus clip: the file really is SIB 1.1 predictive and the bound holds when
    // the decoded file is measured independently.
    let dir = temp();
    let out = dir.path().join("x.sib");
    let chain = dir.path().join("chain.bvh");
    std::fs::write(&chain, chain_bvh()).unwrap();
    let v = ok_json(&["encode", s(&chain), "--cm-per-unit", "1", "-o", s(&out), "--json"]);
    assert!(predictive_format(&v["format"]), "{v}");
    let d = sibap::decode(&std::fs::read(&out).unwrap(), Default::default()).unwrap();
    // SIB 1.1, or 1.2 when the encoder masked the initial pose (spec 4, R-HEAD-15).
    assert_eq!(d.header.version_minor, if d.header.pose_masked { 2 } else { 1 }, "SIB 1.1 (1.2 masked)");
    let m = sibap_motion::load(&chain, None, None).unwrap();
    let max = measured_max_error(&m, &out);
    assert!(max <= 0.25, "max joint error {max} cm > the default 0.25");
    assert!((max - v["max_error"].as_f64().unwrap()).abs() < 1e-9);

    let c = corpus();
    let amc = c.join("amc/35_01.amc");
    let v = ok_json(&["encode", s(&amc), "-o", s(&dir.path().join("walk.sib")), "--json"]);
    assert!(predictive_format(&v["format"]), "{v}");
    assert_eq!(v["unit"], "cm");
    assert_eq!(v["bound_met"], true);
    assert!(v["max_error"].as_f64().unwrap() <= 0.25);
    // The .asf picked automatically is named, and the scale is the ASF's.
    assert!(v["skeleton_file"].as_str().unwrap().ends_with("35.asf"), "{v}");
    assert_eq!(v["scale"]["source"], "declared");
}

#[test]
fn the_v1_encoder_stays_reachable() {
    let v = ok_json(&["demo", "--v1", "--fdf", "0", "--nd", "359", "--json"]);
    let f = v["report"]["format"].as_str().unwrap();
    assert!(f.contains("the paper's index tables") && (f.starts_with("SIB 1.0") || f.starts_with("SIB 1.2")), "{v}");
    let dir = temp();
    let out = dir.path().join("v1.sib");
    let o = run(&["demo", "--paper", "--fdf", "4", "--nd", "100", "-o", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let d = sibap::decode(&std::fs::read(&out).unwrap(), Default::default()).unwrap();
    // SIB 1.0, or 1.2 when the encoder masked the initial pose (spec 4, R-HEAD-15).
    assert_eq!(d.header.version_minor, if d.header.pose_masked { 2 } else { 0 }, "SIB 1.0 (1.2 masked)");
    // --predictive with a v1.0-only option is a contradiction.
    assert!(!run(&["demo", "--predictive", "--v1"]).status.success());
}

#[test]
fn cm_per_unit_changes_what_a_bvh_bound_means() {
    let dir = temp();
    let chain = dir.path().join("chain.bvh");
    std::fs::write(&chain, chain_bvh()).unwrap();
    let m = sibap_motion::load(&chain, None, None).unwrap();
    let enc = |scale: Option<&str>, name: &str| {
        let out = dir.path().join(name);
        let mut args = vec!["encode", s(&chain), "--max-error-cm", "0.5", "-o", s(&out), "--json"];
        if let Some(x) = scale {
            args.extend(["--cm-per-unit", x]);
        }
        let v = ok_json(&args);
        (v, measured_max_error(&m, &out), std::fs::metadata(&out).unwrap().len())
    };
    // No CMU names: no scale, the bound is in file units and the report says so.
    let (v, max_units, _) = enc(None, "plain.sib");
    assert_eq!(v["unit"], "file units");
    assert_eq!(v["scale"]["source"], "unknown");
    assert!(max_units <= 0.5);
    // 1 unit = 1 cm: the same bound, now in cm.
    let (v1, max1, size1) = enc(Some("1"), "cm1.sib");
    assert_eq!(v1["unit"], "cm");
    assert_eq!(v1["scale"]["source"], "given");
    assert!(max1 <= 0.5);
    // 1 unit = 10 cm: 0.5 cm is 0.05 units, a tighter coding and a bigger file.
    let (v10, max10, size10) = enc(Some("10"), "cm10.sib");
    assert_eq!(v10["unit"], "cm");
    assert!(max10 <= 0.05 + 1e-12, "max error {max10} units > 0.5 cm at 10 cm per unit");
    assert!((v10["max_error"].as_f64().unwrap() - 10.0 * max10).abs() < 1e-6, "the report is in cm");
    assert!(size10 > size1, "{size10} <= {size1}");
    // A bad scale is refused (by the argument parser, with its usage hint).
    let o = run(&["encode", s(&chain), "--cm-per-unit", "0", "-o", s(&dir.path().join("bad.sib"))]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).lines().next().unwrap().contains("a number above 0"), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn the_point_set_is_the_joints_with_distinct_positions() {
    let dir = temp();
    let chain = dir.path().join("chain.bvh");
    std::fs::write(&chain, chain_bvh()).unwrap();
    let m = sibap_motion::load(&chain, None, None).unwrap();
    // Root, A and C: not B (on A) and not the End Site.
    let r = Reference::new(&m).unwrap();
    assert_eq!(r.item_names(), ["Root", "A", "C"]);
    assert_eq!(Reference::with_points(&m, PointSet::All).unwrap().item_names().len(), 5);
    let v = ok_json(&["encode", s(&chain), "-o", s(&dir.path().join("c.sib")), "--json"]);
    assert_eq!(v["measured_points"], 3);
    let o = run(&["info", s(&chain)]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("3 joints with distinct positions (of 5 points"), "{}", String::from_utf8_lossy(&o.stdout));
    let help = String::from_utf8_lossy(&run(&["encode", "--help"]).stdout).into_owned();
    for phrase in ["joints with distinct positions", "per-frame sum", "0.25", "--cm-per-unit", "CMU-style", "--v1"] {
        assert!(help.contains(phrase), "`{phrase}` missing from encode --help:\n{help}");
    }
}

#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn a_cmu_style_bvh_scale_is_inferred_and_flagged() {
    let c = corpus();
    let dir = temp();
    for (clip, cm) in [("bvh/131_01.bvh", 2.54 / 0.45), ("bvh/Swagger.bvh", 1.0)] {
        let v = ok_json(&["encode", s(&c.join(clip)), "-o", s(&dir.path().join("x.sib")), "--force", "--json"]);
        assert_eq!(v["scale"]["source"], "inferred", "{clip}: {v}");
        assert!(v["scale"]["rule"].as_str().unwrap().contains("CMU-style"), "{v}");
        assert!((v["scale"]["cm_per_unit"].as_f64().unwrap() - cm).abs() < 1e-4, "{clip}: {v}");
        assert_eq!(v["unit"], "cm");
        let text = String::from_utf8_lossy(&run(&["info", s(&c.join(clip))]).stdout).into_owned();
        assert!(text.contains("INFERRED"), "{text}");
        // Stating the scale replaces the inference.
        let v = ok_json(&["encode", s(&c.join(clip)), "--cm-per-unit", "2.54", "-o", s(&dir.path().join("x.sib")), "--force", "--json"]);
        assert_eq!(v["scale"]["source"], "given");
    }
    let o = run(&["encode", s(&c.join("bvh/131_01.bvh")), "-o", s(&dir.path().join("x.sib")), "--force"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("INFERRED"));
}

fn acclaim_pair(dir: &Path, amc: &str) -> (PathBuf, PathBuf) {
    let asf = "# t\n:version 1.10\n:name t\n:units\n  mass 1.0\n  length 0.45\n  angle deg\n\
     :root\n  order TX TY TZ RX RY RZ\n  axis XYZ\n  position 0 0 0\n  orientation 0 0 0\n:bonedata\n\
       begin\n id 1\n name hip\n direction 0 -1 0\n length 2\n axis 0 0 20 XYZ\n dof rx ry rz\n end\n\
       begin\n id 2\n name knee\n direction 0 -1 0\n length 3\n axis 0 0 20 XYZ\n dof rx\n end\n\
     :hierarchy\n  begin\n    root hip\n    hip knee\n  end\n";
    let (a, m) = (dir.join("t.asf"), dir.join("t.amc"));
    std::fs::write(&a, asf).unwrap();
    std::fs::write(&m, amc).unwrap();
    (a, m)
}

#[test]
fn an_amc_that_disagrees_with_its_asf_is_refused() {
    let frames = |f1: &str| format!(":FULLY-SPECIFIED\n:DEGREES\n1\n{f1}2\nroot 1 2 3 0 0 0\nhip 1 2 3\nknee 40\n");
    for (amc, what) in [
        (frames("root 0 0 0 0 0 0\nhip 1 2 3\nknee 45\nankle 3\n"), "unknown bone `ankle`"),
        (frames("root 0 0 0 0 0 0\nhip 1 2\nknee 45\n"), "bone `hip` has 3 DOFs in the skeleton but the line has 2 values"),
        (frames("root 0 0 0 0 0 0\nhip 1 2 3\nknee 45 3\n"), "bone `knee` has 1 DOFs in the skeleton but the line has more values"),
        (frames("root 0 0 0 0 0 0\nhip 1 2 3\n"), "the skeleton's bone `knee` (1 DOFs) has no line in the first frame"),
    ] {
        let dir = temp();
        let (asf, m) = acclaim_pair(dir.path(), &amc);
        let e = fails_one_line(&["encode", s(&m), "-o", s(&dir.path().join("t.sib"))]);
        assert!(e.contains("skeleton mismatch") && e.contains(what), "{e}");
        assert!(e.contains(s(&asf)), "the message names the skeleton file: {e}");
        assert!(!dir.path().join("t.sib").exists());
    }
    // The matching pair encodes.
    let dir = temp();
    let (_, m) = acclaim_pair(dir.path(), &frames("root 0 0 0 0 0 0\nhip 1 2 3\nknee 45\n"));
    ok_json(&["encode", s(&m), "-o", s(&dir.path().join("t.sib")), "--json"]);
}

#[test]
fn outputs_are_checked_before_anything_is_written() {
    let dir = temp();
    let chain = dir.path().join("chain.bvh");
    std::fs::write(&chain, chain_bvh()).unwrap();
    let before = std::fs::read(&chain).unwrap();
    // The input as the output, even with --force: refused, input intact.
    let e = fails_one_line(&["encode", s(&chain), "-o", s(&chain), "--force"]);
    assert!(e.contains("one of the inputs") || e.contains("encode writes SIB"), "{e}");
    assert_eq!(std::fs::read(&chain).unwrap(), before);
    let same = dir.path().join("chain.sib");
    std::fs::copy(&chain, &same).unwrap();
    let e = fails_one_line(&["encode", s(&same), "-o", s(&same), "--force"]);
    assert!(e.contains("one of the inputs"), "{e}");
    // An extension that promises something else.
    for ext in ["f32", "csv", "bvh"] {
        let out = dir.path().join(format!("x.{ext}"));
        let e = fails_one_line(&["encode", s(&chain), "-o", s(&out)]);
        assert!(e.contains("name the output .sib"), "{e}");
        assert!(!out.exists());
        let e = fails_one_line(&["demo", "-o", s(&out)]);
        assert!(e.contains("name the output .sib"), "{e}");
    }
    // A directory that does not exist says so (and does not suggest --force).
    let missing = dir.path().join("no/such/dir/x.sib");
    for args in [vec!["encode", s(&chain), "-o", s(&missing)], vec!["demo", "-o", s(&missing)], vec!["convert", s(&chain), s(&missing)]] {
        let e = fails_one_line(&args);
        assert!(e.contains("directory does not exist") && !e.contains("--force"), "{e}");
    }
    // convert MOTION X.f32 is not SIB either.
    let e = fails_one_line(&["convert", s(&chain), s(&dir.path().join("x.f32"))]);
    assert!(e.contains("extension"), "{e}");
}

/// `sibap check` settles the scale as `encode` does: a SIB file without `skel` (a
/// third-party encoder's) checked against a CMU-style BVH is measured in cm, with the
/// scale flagged as inferred.
#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn check_infers_a_cmu_style_bvh_scale() {
    let c = corpus();
    let dir = temp();
    let sib = dir.path().join("x.sib");
    let clip = c.join("bvh/131_01.bvh");
    assert!(run(&["encode", s(&clip), "-o", s(&sib), "--force"]).status.success());
    // Without its skel chunk (chunks are CRC'd one by one, so the rest stays valid).
    let bytes = std::fs::read(&sib).unwrap();
    let mut bare = bytes[..8].to_vec();
    let mut at = 8;
    while at + 12 <= bytes.len() {
        let len = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
        if &bytes[at + 4..at + 8] != b"skel" {
            bare.extend_from_slice(&bytes[at..at + 12 + len]);
        }
        at += 12 + len;
    }
    let bare_path = dir.path().join("bare.sib");
    std::fs::write(&bare_path, &bare).unwrap();
    let v = ok_json(&["check", s(&clip), s(&bare_path), "--json"]);
    let text = v.to_string();
    assert!(text.contains("INFERRED") && text.contains("\"cm\""), "{v}");
}
