//! Compact files (spec 14, SIB 1.5) in the command line tool: `encode --compact`,
//! `repack`, and `decode`, `validate`, `inspect` of compact files, intact and damaged.
//! Inputs: the built-in demo walk (`sibap demo`'s motion, written as BVH) and a tiny
//! synthetic MPEG-4 BAP gesture.

use sibap::compact;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn sibap() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sibap"))
}

fn run(args: &[&str]) -> Output {
    sibap().args(args).output().unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn ok(args: &[&str]) -> Output {
    let o = run(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    o
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)))
}

/// Fails with exactly one line on stderr, which is returned.
fn fails_one_line(args: &[&str]) -> String {
    let o = run(args);
    assert!(!o.status.success(), "{args:?} succeeded: {}", String::from_utf8_lossy(&o.stdout));
    let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
    assert_eq!(err.lines().count(), 1, "{args:?}: not one line:\n{err}");
    err
}

/// The demo walk encoded once (default encoder): as SIB, and with `--compact`.
struct Walk {
    dir: PathBuf,
    sib: PathBuf,
    compact: PathBuf,
    /// stderr of `encode --compact`.
    compact_stderr: String,
}

fn walk() -> &'static Walk {
    static WALK: OnceLock<Walk> = OnceLock::new();
    WALK.get_or_init(|| {
        let dir = tempfile::Builder::new().prefix("sibap-compact-cli-").tempdir().unwrap().keep();
        let bvh = dir.join("walk.bvh");
        sibap_motion::save(&sibap_motion::demo::walk(), &bvh, None, false).unwrap();
        let (sib, compact) = (dir.join("walk.sib"), dir.join("walk-compact.sib"));
        ok(&["encode", s(&bvh), "-o", s(&sib)]);
        let o = ok(&["encode", s(&bvh), "-o", s(&compact), "--compact"]);
        Walk { compact_stderr: String::from_utf8_lossy(&o.stderr).into_owned(), dir, sib, compact }
    })
}

/// A fresh directory for one test's outputs.
fn out_dir(name: &str) -> PathBuf {
    let d = walk().dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `sibap decode FILE -o OUT.f32`: the raw frames.
fn decoded_f32(file: &Path, out: &Path) -> Vec<u8> {
    ok(&["decode", s(file), "-o", s(out)]);
    std::fs::read(out).unwrap()
}

/// Offset of the varint after the one at `at` (spec 14.3: LEB128).
fn skip_varint(bytes: &[u8], at: usize) -> usize {
    at + bytes[at..].iter().position(|b| b & 0x80 == 0).unwrap() + 1
}

/// `bytes` with its trailing CRC-32 recomputed.
fn with_crc(mut bytes: Vec<u8>) -> Vec<u8> {
    let end = bytes.len() - 4;
    let crc = crc32(&bytes[..end]);
    bytes[end..].copy_from_slice(&crc.to_le_bytes());
    bytes
}

/// CRC-32 (IEEE, reflected, as SIB's chunks use), bit by bit.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { (c >> 1) ^ 0xEDB8_8320 } else { c >> 1 };
        }
    }
    !c
}

#[test]
fn encode_compact_decodes_to_the_frames_of_the_sib_file() {
    let w = walk();
    let (sib, cmp) = (std::fs::read(&w.sib).unwrap(), std::fs::read(&w.compact).unwrap());
    assert!(compact::is_compact(&cmp), "--compact writes a compact file");
    assert!(!compact::is_compact(&sib));
    assert!(cmp.len() < sib.len(), "{} >= {}", cmp.len(), sib.len());
    let dir = out_dir("encode");
    let a = decoded_f32(&w.sib, &dir.join("sib.f32"));
    let b = decoded_f32(&w.compact, &dir.join("compact.f32"));
    assert!(!a.is_empty());
    assert_eq!(a, b, "byte-exact decode output");
    // The walk's SIB file has a skel chunk: one line says it is not kept.
    let file = sibap::SibFile::read(&sib, &Default::default()).unwrap();
    assert!(file.skeleton.is_some());
    let notes: Vec<&str> = w.compact_stderr.lines().filter(|l| l.contains("not kept in a compact file")).collect();
    assert_eq!(notes.len(), 1, "{}", w.compact_stderr);
    assert!(notes[0].contains("skel"), "{}", notes[0]);
}

#[test]
fn encode_compact_reports_the_size_written_and_a_gesture_drops_nothing() {
    // A tiny MPEG-4 BAP gesture (no skeleton, so no skel chunk): 12 frames of 5 BAPs.
    let dir = out_dir("gesture");
    let ids: Vec<u16> = vec![1, 2, 3, 30, 31];
    let values: Vec<f32> = (0..12).flat_map(|i| ids.iter().map(move |&k| ((i * 37 + k as usize * 11) % 200) as f32 - 100.0)).collect();
    let m = sibap_motion::Motion {
        name: "gesture".into(),
        frame_rate: sibap_motion::FrameRate::new(25, 1),
        dof_names: ids.iter().map(|k| format!("bap{k}")).collect(),
        bap_ids: Some(ids),
        skeleton: None,
        values,
    };
    let bap = dir.join("gesture.bap");
    sibap_motion::save(&m, &bap, None, false).unwrap();
    let (sib, cmp) = (dir.join("g.sib"), dir.join("g-compact.sib"));
    ok(&["encode", s(&bap), "-o", s(&sib)]);
    let o = ok(&["encode", s(&bap), "-o", s(&cmp), "--compact", "--json"]);
    assert!(!String::from_utf8_lossy(&o.stderr).contains("not kept"), "{}", String::from_utf8_lossy(&o.stderr));
    let v = json(&o);
    let (sib_len, cmp_len) = (std::fs::metadata(&sib).unwrap().len(), std::fs::metadata(&cmp).unwrap().len());
    assert_eq!(v["container"], "compact");
    assert_eq!(v["bytes"].as_u64().unwrap(), cmp_len, "the size on disk");
    assert_eq!(v["sib_bytes"].as_u64().unwrap(), sib_len);
    assert!(cmp_len < sib_len);
    assert_eq!(decoded_f32(&sib, &dir.join("a.f32")), decoded_f32(&cmp, &dir.join("b.f32")));
    // Decoding to a motion file works too (BAP profile: no skeleton needed), the same
    // BAP text as from the SIB file (which names the motion after the file: the same
    // name in another directory).
    std::fs::create_dir_all(dir.join("c")).unwrap();
    let cmp_same_name = dir.join("c/g.sib");
    std::fs::copy(&cmp, &cmp_same_name).unwrap();
    let (from_sib, from_compact) = (dir.join("from-sib.bap"), dir.join("from-compact.bap"));
    ok(&["decode", s(&sib), "-o", s(&from_sib)]);
    ok(&["decode", s(&cmp_same_name), "-o", s(&from_compact)]);
    assert_eq!(std::fs::read(&from_sib).unwrap(), std::fs::read(&from_compact).unwrap());
    assert_eq!(sibap_motion::load(&from_compact, None, None).unwrap().frame_count(), 12);
}

#[test]
fn repack_round_trip_keeps_every_frame() {
    let w = walk();
    let dir = out_dir("repack");
    let sib = std::fs::read(&w.sib).unwrap();
    let (c, back) = (dir.join("c.sib"), dir.join("back.sib"));
    // SIB -> compact (the default for a SIB input).
    let o = ok(&["repack", s(&w.sib), "-o", s(&c)]);
    let line = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(line.trim().lines().count(), 1, "{line}");
    let cb = std::fs::read(&c).unwrap();
    assert!(compact::is_compact(&cb));
    let file = sibap::SibFile::read(&sib, &Default::default()).unwrap();
    let dropped = file.skeleton.is_some() as usize + file.ancillary.len();
    assert!(line.contains(&format!("(SIB, {} bytes)", sib.len())) && line.contains(&format!("(compact, {} bytes", cb.len())), "{line}");
    assert!(line.contains(&format!(": {dropped} chunk{} dropped", if dropped == 1 { "" } else { "s" })), "{line}");
    // The same bytes as `encode --compact` of the same motion writes.
    assert_eq!(cb, std::fs::read(&w.compact).unwrap());
    // compact -> SIB (the default for a compact input): the expansion.
    let o = ok(&["repack", s(&c), "-o", s(&back)]);
    let line = String::from_utf8_lossy(&o.stdout);
    let bb = std::fs::read(&back).unwrap();
    assert!(!compact::is_compact(&bb));
    assert_eq!(bb, compact::expand(&cb, &Default::default()).unwrap());
    assert!(
        line.contains(&format!("(compact, {} bytes)", cb.len())) && line.contains(&format!("(SIB, {} bytes", bb.len())) && line.contains(": 0 chunks dropped"),
        "{line}"
    );
    let want = decoded_f32(&w.sib, &dir.join("sib.f32"));
    assert_eq!(decoded_f32(&back, &dir.join("back.f32")), want, "SIB -> compact -> SIB decodes to the same frames");
    assert_eq!(decoded_f32(&c, &dir.join("c.f32")), want);
    // Explicit --to of the container the input already has is refused, in one line.
    let err = fails_one_line(&["repack", s(&c), "-o", s(&dir.join("x.sib")), "--to", "compact"]);
    assert!(err.contains("already a compact file") && err.contains("--to sib"), "{err}");
    assert!(!dir.join("x.sib").exists());
    ok(&["repack", s(&back), "-o", s(&dir.join("y.sib")), "--to", "compact"]);
    // The expansion has no skel chunk: the compact file of it is the same compact file.
    assert_eq!(std::fs::read(dir.join("y.sib")).unwrap(), cb);
}

#[test]
fn repack_refuses_to_overwrite() {
    let w = walk();
    let dir = out_dir("overwrite");
    let out = dir.join("keep.sib");
    std::fs::write(&out, b"precious").unwrap();
    let err = fails_one_line(&["repack", s(&w.sib), "-o", s(&out)]);
    assert!(err.contains("already exists") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(&out).unwrap(), b"precious");
    ok(&["repack", s(&w.sib), "-o", s(&out), "--force"]);
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&w.compact).unwrap());
    // Never the input, even with --force; a name that promises another format is refused.
    let copy = dir.join("copy.sib");
    std::fs::copy(&w.sib, &copy).unwrap();
    let err = fails_one_line(&["repack", s(&copy), "-o", s(&copy), "--force"]);
    assert!(err.contains("is the input"), "{err}");
    assert_eq!(std::fs::read(&copy).unwrap(), std::fs::read(&w.sib).unwrap());
    let err = fails_one_line(&["repack", s(&w.sib), "-o", s(&dir.join("x.csv"))]);
    assert!(err.contains(".sib"), "{err}");
    let err = fails_one_line(&["repack", "/nonexistent/x.sib", "-o", s(&dir.join("n.sib"))]);
    assert!(err.contains("cannot read"), "{err}");
}

#[test]
fn validate_and_inspect_a_compact_file() {
    let w = walk();
    let cb = std::fs::read(&w.compact).unwrap();
    let expansion = compact::expand(&cb, &Default::default()).unwrap();
    let d = compact::decode(&cb, Default::default()).unwrap();

    let o = ok(&["validate", s(&w.compact), "--json"]);
    let v = json(&o);
    assert_eq!(v["container"], "compact");
    assert_eq!(v["valid"], true);
    assert_eq!(v["file_size"].as_u64().unwrap(), cb.len() as u64);
    assert_eq!(v["expansion_bytes"].as_u64().unwrap(), expansion.len() as u64);
    assert_eq!(v["summary"]["frames"].as_u64().unwrap(), d.header.frame_count as u64);
    assert_eq!(v["summary"]["skeleton"], false);
    // Every issue is the expansion's, at the compact offset its offset maps to.
    let of_expansion = sibap::validator::validate(&expansion);
    let issues = v["issues"].as_array().unwrap();
    assert_eq!(issues.len(), of_expansion.issues.len());
    let at: Vec<u64> = of_expansion.issues.iter().map(|i| i.offset).collect();
    let mut want: Vec<(String, u64)> = of_expansion.issues.iter().map(|i| i.code.clone()).zip(compact::compact_offsets(&cb, &at)).collect();
    let mut got: Vec<(String, u64)> = issues.iter().map(|i| (i["code"].as_str().unwrap().to_string(), i["offset"].as_u64().unwrap())).collect();
    want.sort();
    got.sort();
    assert_eq!(got, want);
    assert!(got.iter().any(|(c, off)| c == "I_NO_SKELETON" && *off < cb.len() as u64), "{got:?}");
    let text = String::from_utf8_lossy(&ok(&["validate", s(&w.compact)]).stdout).into_owned();
    let first = text.lines().next().unwrap();
    assert!(
        first.starts_with("container: compact") && first.contains(&format!("{} bytes", cb.len())) && first.contains(&format!("{} bytes", expansion.len())),
        "{text}"
    );
    assert!(text.trim_end().lines().last().unwrap().starts_with(&format!("{}: valid (0 errors,", s(&w.compact))), "{text}");

    let o = ok(&["inspect", s(&w.compact), "--json"]);
    let v = json(&o);
    let of_expansion = sibap::inspect::inspect(&expansion);
    assert_eq!(v["container"], "compact");
    assert_eq!(v["offsets"], "expansion");
    assert_eq!(v["file_bytes"].as_u64().unwrap(), cb.len() as u64);
    assert_eq!(v["expansion_bytes"].as_u64().unwrap(), expansion.len() as u64);
    assert!(v["error"].is_null());
    assert_eq!(v["header"]["frame_count"].as_u64().unwrap(), d.header.frame_count as u64);
    let segs = v["segments"].as_array().unwrap();
    assert_eq!(segs.len(), d.header.segment_count());
    // Chunk and segment offsets are the expansion's.
    let seg_at: Vec<u64> = segs.iter().map(|s| s["offset"].as_u64().unwrap()).collect();
    assert_eq!(seg_at, of_expansion.segments.iter().map(|s| s.offset).collect::<Vec<_>>());
    let chunk_at: Vec<u64> = v["chunks"].as_array().unwrap().iter().map(|c| c["offset"].as_u64().unwrap()).collect();
    assert_eq!(chunk_at, of_expansion.chunks.iter().map(|c| c.offset).collect::<Vec<_>>());
    let text = String::from_utf8_lossy(&ok(&["inspect", s(&w.compact)]).stdout).into_owned();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), format!("{}: {} bytes", s(&w.compact), cb.len()));
    let second = lines.next().unwrap();
    assert!(
        second.starts_with("container: compact") && second.contains(&format!("{} bytes", expansion.len())) && second.contains("offsets are the expansion's"),
        "{text}"
    );
    assert!(text.contains("segments:"), "{text}");
}

/// A damaged compact file: what `compact::decode` says, and what the commands say.
fn check_damaged(name: &str, bytes: &[u8], code: &str, offset: u64) {
    let e = compact::decode(bytes, Default::default()).unwrap_err();
    assert_eq!((e.code.name(), e.offset), (code, offset), "{name}: {e}");
    let dir = out_dir(name);
    let f = dir.join(format!("{name}.sib"));
    std::fs::write(&f, bytes).unwrap();

    let o = run(&["validate", s(&f), "--json"]);
    assert_eq!(o.status.code(), Some(1), "{name}");
    let v = json(&o);
    assert_eq!(v["container"], "compact");
    assert!(v["expansion_bytes"].is_null());
    assert_eq!((v["valid"].as_bool(), v["errors"].as_u64()), (Some(false), Some(1)));
    let issues = v["issues"].as_array().unwrap();
    assert_eq!(issues.len(), 1, "{name}: {issues:?}");
    assert_eq!((issues[0]["code"].as_str().unwrap(), issues[0]["offset"].as_u64().unwrap()), (code, offset));
    assert_eq!(issues[0]["message"], e.message);
    let text = String::from_utf8_lossy(&run(&["validate", s(&f)]).stdout).into_owned();
    assert!(text.starts_with("container: compact") && text.contains("does not expand"), "{text}");
    assert!(text.contains(&format!("{code:<28} @{offset:<8} {}", e.message)), "{text}");

    let o = run(&["inspect", s(&f), "--json"]);
    assert_eq!(o.status.code(), Some(1), "{name}");
    let v = json(&o);
    assert_eq!((v["container"].as_str(), v["offsets"].as_str()), (Some("compact"), Some("compact")));
    assert_eq!(v["file_bytes"].as_u64().unwrap(), bytes.len() as u64);
    assert_eq!((v["error"]["code"].as_str().unwrap(), v["error"]["offset"].as_u64().unwrap()), (code, offset));
    let text = String::from_utf8_lossy(&run(&["inspect", s(&f)]).stdout).into_owned();
    assert!(text.contains("does not expand") && text.contains(&format!("error: {e}")), "{text}");

    let out = dir.join("out.f32");
    let err = fails_one_line(&["decode", s(&f), "-o", s(&out)]);
    assert!(err.contains(&format!("{code} at byte {offset}")), "{err}");
    assert!(!out.exists(), "no partial output");
}

#[test]
fn a_damaged_compact_file_is_reported_at_its_compact_offset() {
    let cb = std::fs::read(&walk().compact).unwrap();
    // rate_num (spec 14.3: after `form`, and `index_bits` when INDEXED) set to 0, the
    // CRC recomputed: the expansion's HEAD breaks R-HEAD-4 (BAD_FIELD), reported at
    // the compact byte rate_num came from.
    let form = cb[4];
    let rate_at = if form & compact::FORM_INDEXED != 0 { skip_varint(&cb, 5) } else { 5 };
    assert_eq!(skip_varint(&cb, rate_at), rate_at + 1, "the walk's rate (120) is one varint byte");
    let mut zero_rate = cb.clone();
    zero_rate[rate_at] = 0;
    check_damaged("zero-rate", &with_crc(zero_rate), "BAD_FIELD", rate_at as u64);

    // The same field made a longer varint than its shortest form: the compact layer's
    // BAD_FIELD at its first byte.
    let mut long = cb[..rate_at].to_vec();
    long.extend_from_slice(&[cb[rate_at] | 0x80, 0x00]);
    long.extend_from_slice(&cb[rate_at + 1..]);
    check_damaged("long-varint", &with_crc(long), "BAD_FIELD", rate_at as u64);

    // A byte flipped inside a segment, the CRC left as it was: BAD_CRC at length - 4.
    let mut flipped = cb.clone();
    let mid = cb.len() / 2;
    flipped[mid] ^= 0x10;
    check_damaged("bad-crc", &flipped, "BAD_CRC", (cb.len() - 4) as u64);
}

#[test]
fn a_truncated_compact_file_fails_to_decode_in_one_line() {
    let cb = std::fs::read(&walk().compact).unwrap();
    let dir = out_dir("truncated");
    // Cut inside the last segment: its CRC is then read from other bytes.
    let cut = &cb[..cb.len() - 3];
    check_damaged("cut", cut, "BAD_CRC", (cut.len() - 4) as u64);
    // Shorter than the 9 bytes of the smallest compact file.
    let f = dir.join("six.sib");
    std::fs::write(&f, &cb[..6]).unwrap();
    let err = fails_one_line(&["decode", s(&f), "-o", s(&dir.join("six.csv"))]);
    assert!(err.contains("TRUNCATED at byte 6"), "{err}");
    assert!(!dir.join("six.csv").exists());
    // A motion-file output fails the same way.
    let f = dir.join("cut.sib");
    std::fs::write(&f, cut).unwrap();
    let err = fails_one_line(&["decode", s(&f), "-o", s(&dir.join("cut.bvh")), "--skeleton", s(&walk().dir.join("walk.bvh"))]);
    assert!(err.contains(&format!("BAD_CRC at byte {}", cut.len() - 4)), "{err}");
}
