//! Back to motion files: `sibap decode x.sib -o x.bvh|x.amc|x.bap` and `sibap convert`
//! with `.sib` on either side, as a user runs them.
//!
//! Round trips motion -> SIB -> motion for each format: the written file is read
//! again with the project's own reader, its DOF names, counts and frame rate are the
//! original's, and its joint positions (forward kinematics of the file's *own*
//! skeleton) are within the encode's own reported bound (max joint error, DEF) of the
//! original's.

use serde_json::Value;
use sibap_motion::kinematics::{distance, Fk};
use sibap_motion::{self as motion, Motion};
use sibap_testkit::corpus;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sibap() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sibap"))
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sibap-motion-out-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&std::ffi::OsStr]) -> Output {
    sibap().args(args).output().unwrap()
}

fn ok(args: &[&std::ffi::OsStr]) -> String {
    let out = run(args);
    assert!(out.status.success(), "sibap {:?} failed: {}", args, String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn fails(args: &[&std::ffi::OsStr]) -> String {
    let out = run(args);
    assert!(!out.status.success(), "sibap {:?} should have failed", args);
    String::from_utf8_lossy(&out.stderr).into_owned()
}

macro_rules! args {
    ($($a:expr),* $(,)?) => { &[$(AsRef::<std::ffi::OsStr>::as_ref(&$a)),*] };
}

/// `sibap encode IN --predictive -o OUT --json`: the report (DEF, max error, unit).
fn encode(input: &Path, out: &Path) -> Value {
    let json = ok(args!["encode", input, "--predictive", "-o", out, "--json"]);
    serde_json::from_str(&json).unwrap()
}

/// Checks `back` (the written file read again) against `original`, within the
/// bound the encode reported.
fn check_round_trip(original: &Motion, back: &Motion, report: &Value) {
    assert_eq!(back.dof_names, original.dof_names, "DOF names");
    assert_eq!(back.dof_count(), original.dof_count());
    assert_eq!(back.frame_count(), original.frame_count(), "frames");
    assert_eq!(back.frame_rate, original.frame_rate, "frame rate");
    assert_eq!(back.bap_ids, original.bap_ids, "BAP ids");
    let unit = report["unit"].as_str().unwrap();
    let max_bound = report["max_error"].as_f64().unwrap();
    let def_bound = report["def"].as_f64().unwrap();
    let n = original.frame_count();
    let (max, def) = match (&original.skeleton, &back.skeleton) {
        (Some(so), Some(sb)) => {
            let (fo, fb) = (Fk::new(so).unwrap(), Fk::new(sb).unwrap());
            let names = |f: &Fk| f.points().iter().map(|p| p.name.clone()).collect::<Vec<_>>();
            assert_eq!(names(&fo), names(&fb), "the written skeleton has the original's points");
            let (po, pb) = (fo.positions(original).unwrap(), fb.positions(back).unwrap());
            // The encode's scale (a BVH's may be inferred, which the file itself does not say).
            let scale = if unit == "cm" { report["scale"]["cm_per_unit"].as_f64().expect("a cm report has a scale") } else { 1.0 };
            // Errors are measured over the joints with distinct positions.
            let kept = fo.distinct_joint_points();
            let points = fo.point_count();
            let errors: Vec<f64> =
                po.chunks_exact(points).zip(pb.chunks_exact(points)).flat_map(|(a, b)| kept.iter().map(move |&p| distance(&a[p], &b[p]) * scale)).collect();
            (errors.iter().copied().fold(0.0, f64::max), errors.iter().sum::<f64>() / n as f64)
        }
        (None, None) => {
            assert_eq!(unit, "degrees");
            let errors: Vec<f64> = original.values.iter().zip(&back.values).map(|(a, b)| (f64::from(*a) - f64::from(*b)).abs()).collect();
            (errors.iter().copied().fold(0.0, f64::max), errors.iter().sum::<f64>() / n as f64)
        }
        _ => panic!("the written file lost or gained a skeleton"),
    };
    // The text writers are exact (shortest text that reads back to the same f32); an
    // .asf written again moves a bone end by rounding only.
    let slack = 1e-4;
    assert!(max <= max_bound * (1.0 + 1e-6) + slack, "max joint error {max} {unit} over the encode's {max_bound}");
    assert!(def <= def_bound * (1.0 + 1e-6) + slack, "DEF {def} {unit} over the encode's {def_bound}");
}

#[test]
fn demo_round_trips_through_bvh_with_decode_and_convert() {
    let dir = temp_dir("demo");
    let bvh = dir.join("walk.bvh");
    motion::save(&motion::demo::walk(), &bvh, None, false).unwrap();
    let original = motion::load(&bvh, None, None).unwrap();
    let sib = dir.join("walk.sib");
    // (BVH states no unit, so the report is in file units: 1 cm for the demo.)
    let report = encode(&bvh, &sib);

    let back = dir.join("back.bvh");
    ok(args!["decode", &sib, "-o", &back]);
    check_round_trip(&original, &motion::load(&back, None, None).unwrap(), &report);

    // convert SIB -> BVH writes the same file.
    let back2 = dir.join("back2.bvh");
    ok(args!["convert", &sib, &back2]);
    assert_eq!(std::fs::read(&back).unwrap(), std::fs::read(&back2).unwrap());

    // Never overwrite without --force; with it, the same bytes again.
    let e = fails(args!["decode", &sib, "-o", &back]);
    assert!(e.contains("already exists") && e.contains("--force"), "{e}");
    ok(args!["decode", &sib, "-o", &back, "--force"]);
    assert_eq!(std::fs::read(&back).unwrap(), std::fs::read(&back2).unwrap());

    // A BVH skeleton cannot become AMC, nor skeleton data BAP text: say so.
    let e = fails(args!["decode", &sib, "-o", dir.join("x.amc")]);
    assert!(e.contains("write .bvh"), "{e}");
    let e = fails(args!["decode", &sib, "-o", dir.join("x.bap")]);
    assert!(e.contains("BAP"), "{e}");
    assert!(!dir.join("x.amc").exists() && !dir.join("x.asf").exists() && !dir.join("x.bap").exists());
}

#[test]
fn convert_encodes_a_motion_with_the_default_encoder_and_back() {
    let dir = temp_dir("convert");
    let bvh = dir.join("short.bvh");
    motion::save(&motion::demo::walk_frames(24), &bvh, None, false).unwrap();
    let sib = dir.join("short.sib");
    let out = ok(args!["convert", &bvh, &sib]);
    assert!(out.contains("wrote") && out.contains("DEF"), "{out}");
    let d = sibap::decode(&std::fs::read(&sib).unwrap(), sibap::DecoderOptions::default()).unwrap();
    assert_eq!(d.header.frame_count, 24);
    assert!(d.skeleton.is_some());
    let back = dir.join("back.bvh");
    ok(args!["convert", &sib, &back]);
    let back = motion::load(&back, None, None).unwrap();
    let original = motion::load(&bvh, None, None).unwrap();
    assert_eq!(back.dof_names, original.dof_names);
    assert_eq!(back.frame_count(), 24);

    let e = fails(args!["convert", &sib, &sib]);
    assert!(e.contains("same file"), "{e}");
    let e = fails(args!["convert", &sib, dir.join("other.sib")]);
    assert!(e.contains("both SIB"), "{e}");
    let e = fails(args!["convert", &bvh, &sib]);
    assert!(e.contains("already exists"), "{e}");
    let e = fails(args!["convert", &bvh, dir.join("no-such-dir/x.sib")]);
    assert!(e.contains("directory does not exist"), "{e}");
}

#[test]
fn a_file_without_skel_needs_skeleton_and_works_with_it() {
    let dir = temp_dir("noskel");
    let bvh = dir.join("walk.bvh");
    let walk = motion::demo::walk_frames(30);
    motion::save(&walk, &bvh, None, false).unwrap();
    let mut bare = walk.clone();
    bare.skeleton = None;
    let e = sibap_encoder::predictive::encode_predictive(&bare, &Default::default()).unwrap();
    let sib = dir.join("bare.sib");
    std::fs::write(&sib, &e.bytes).unwrap();
    assert!(sibap::decode(&e.bytes, sibap::DecoderOptions::default()).unwrap().skeleton.is_none());

    let out = dir.join("bare.bvh");
    let err = fails(args!["decode", &sib, "-o", &out]);
    assert!(err.contains("--skeleton FILE") && err.contains("no skel chunk"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    let err = fails(args!["convert", &sib, &out]);
    assert!(err.contains("--skeleton FILE"), "{err}");

    ok(args!["decode", &sib, "-o", &out, "--skeleton", &bvh]);
    let back = motion::load(&out, None, None).unwrap();
    assert_eq!(back.dof_names, walk.dof_names);
    let mut want = walk.skeleton.clone().unwrap();
    want.cm_per_unit = None; // BVH states no unit
    assert_eq!(back.skeleton, Some(want));
    assert_eq!(back.values, e.decoded_motion);

    // The skeleton given must drive the file's DOFs.
    let small = dir.join("small.bvh");
    let mut m = motion::demo::walk_frames(2);
    let s = m.skeleton.as_mut().unwrap();
    s.joints.truncate(1);
    m.dof_names.truncate(6);
    m.values = m.values.chunks(66).flat_map(|r| r[..6].to_vec()).collect();
    motion::save(&m, &small, None, false).unwrap();
    let err = fails(args!["decode", &sib, "-o", dir.join("x.bvh"), "--skeleton", &small]);
    assert!(err.contains("right skeleton"), "{err}");

    // The skeleton input is never the output.
    let err = fails(args!["decode", &sib, "-o", &bvh, "--skeleton", &bvh, "--force"]);
    assert!(err.contains("one of the inputs"), "{err}");
    assert_eq!(motion::load(&bvh, None, None).unwrap().values, walk.values);
}

#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn amc_round_trips_and_writes_its_asf() {
    let c = corpus();
    let dir = temp_dir("amc");
    let (amc, asf) = (c.join("amc/35_01.amc"), c.join("amc/35.asf"));
    let original = motion::load(&amc, Some(&asf), None).unwrap();
    let sib = dir.join("35_01.sib");
    let report = encode(&amc, &sib);
    assert_eq!(report["unit"], "cm");
    let out = dir.join("35_01.amc");
    let stdout = ok(args!["decode", &sib, "-o", &out]);
    assert!(stdout.contains("35_01.asf"), "{stdout}");
    assert!(dir.join("35_01.asf").is_file());
    // Read back with the .asf found beside it, as a user would.
    let back = motion::load(&out, None, None).unwrap();
    check_round_trip(&original, &back, &report);
    // The written skeleton states the same scale.
    assert_eq!(back.skeleton.as_ref().unwrap().cm_per_unit, original.skeleton.as_ref().unwrap().cm_per_unit);

    // The same through convert, and as BVH (the Acclaim skeleton re-expressed).
    let out2 = dir.join("again.amc");
    ok(args!["convert", &sib, &out2]);
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&out2).unwrap());
    let bvh = dir.join("35_01.bvh");
    ok(args!["decode", &sib, "-o", &bvh]);
    let b = motion::load(&bvh, None, None).unwrap();
    assert_eq!(b.frame_count(), original.frame_count());
}

#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn bvh_round_trips() {
    let c = corpus();
    let dir = temp_dir("bvh");
    let input = c.join("bvh/Swagger.bvh");
    let original = motion::load(&input, None, None).unwrap();
    let sib = dir.join("Swagger.sib");
    let report = encode(&input, &sib);
    let out = dir.join("Swagger.bvh");
    ok(args!["decode", &sib, "-o", &out]);
    check_round_trip(&original, &motion::load(&out, None, None).unwrap(), &report);
    // The output is never the input (refused before anything is read or written).
    let e = fails(args!["convert", &input, &input, "--force"]);
    assert!(e.contains("same file"), "{e}");
}

#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn bap_files_round_trip_through_the_mpeg4_profile() {
    let c = corpus();
    let dir = temp_dir("bap");
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(c.join("bap")).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == "bap")).collect();
    files.sort();
    assert!(!files.is_empty());
    for input in &files {
        let stem = input.file_stem().unwrap().to_str().unwrap();
        let original = motion::load(input, None, None).unwrap();
        let sib = dir.join(format!("{stem}.sib"));
        let report = encode(input, &sib);
        let d = sibap::decode(&std::fs::read(&sib).unwrap(), sibap::DecoderOptions::default()).unwrap();
        assert_eq!(d.header.profile, sibap::Profile::Mpeg4Bap, "{stem}");
        let out = dir.join(format!("{stem}.bap"));
        ok(args!["decode", &sib, "-o", &out]);
        let back = motion::load(&out, None, None).unwrap();
        // A BAP that decodes to 0 in every frame is indistinguishable from one never
        // sent: the writer may leave it out (the encoder leaves a DOF uncoded when it
        // moves less than its step, so it decodes to its initial value, often 0); then
        // the original stays within the bound of 0. The rest must be the original's columns.
        let ids = original.bap_ids.clone().unwrap();
        let back_ids = back.bap_ids.clone().unwrap();
        let m = original.dof_count();
        let big_m = d.header.source_dofs as usize;
        let max_bound = report["max_error"].as_f64().unwrap();
        let kept: Vec<usize> = (0..m).filter(|&c| back_ids.contains(&ids[c])).collect();
        for (c, &id) in ids.iter().enumerate() {
            if !kept.contains(&c) {
                let k = id as usize - 1;
                assert!((0..original.frame_count()).all(|i| d.frames[i * big_m + k] == 0.0), "{stem}: BAP {id} left out but not 0");
                assert!((0..original.frame_count()).all(|i| f64::from(original.values[i * m + c]).abs() <= max_bound), "{stem}: BAP {id} lost");
            }
        }
        let original = Motion {
            dof_names: kept.iter().map(|&c| original.dof_names[c].clone()).collect(),
            bap_ids: Some(kept.iter().map(|&c| ids[c]).collect()),
            values: original.values.chunks_exact(m).flat_map(|row| kept.iter().map(|&c| row[c]).collect::<Vec<_>>()).collect(),
            ..original
        };
        check_round_trip(&original, &back, &report);
    }
}
