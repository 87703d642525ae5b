//! `sibap decode` and `sibap inspect` as a user runs them.

use arbitrary::Unstructured;
use sibap::{decode, DecoderOptions};
use sibap_fuzzing::synth::arbitrary_file;
use std::path::PathBuf;
use std::process::Command;

fn sibap() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sibap"))
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sibap-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sample_file(dir: &std::path::Path) -> (PathBuf, Vec<u8>) {
    let seed: Vec<u8> = (0..2048u32).map(|i| (i.wrapping_mul(2654435761) >> 11) as u8).collect();
    let model = (0..64).find_map(|k| arbitrary_file(&mut Unstructured::new(&seed[k..])).ok().filter(|m| m.header.frame_count > 3)).unwrap();
    let bytes = model.write().unwrap();
    let path = dir.join("clip.sib");
    std::fs::write(&path, &bytes).unwrap();
    (path, bytes)
}

#[test]
fn decode_to_f32_is_the_raw_frames_and_csv_has_a_header_row() {
    let dir = temp_dir("decode");
    let (sib, bytes) = sample_file(&dir);
    let want = decode(&bytes, DecoderOptions::default()).unwrap();
    let f32_out = dir.join("out.f32");
    let st = sibap().arg("decode").arg(&sib).arg("-o").arg(&f32_out).status().unwrap();
    assert!(st.success());
    let raw = std::fs::read(&f32_out).unwrap();
    let got: Vec<u32> = raw.chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect();
    assert_eq!(got, want.frames.iter().map(|v| v.to_bits()).collect::<Vec<_>>());

    let csv_out = dir.join("out.csv");
    assert!(sibap().arg("decode").arg(&sib).arg("-o").arg(&csv_out).status().unwrap().success());
    let text = std::fs::read_to_string(&csv_out).unwrap();
    let mut lines = text.lines();
    let m = want.header.source_dofs as usize;
    assert_eq!(lines.next().unwrap().split(',').count(), m);
    let values: Vec<f32> = lines.flat_map(|l| l.split(',').map(|v| v.parse::<f32>().unwrap()).collect::<Vec<_>>()).collect();
    // Shortest round-trip formatting: the CSV reads back to the same values.
    assert_eq!(values.len(), want.frames.len());
    for (a, b) in values.iter().zip(&want.frames) {
        assert!(a == b, "{a} != {b}");
    }
}

#[test]
fn decode_never_overwrites_without_force() {
    let dir = temp_dir("force");
    let (sib, _) = sample_file(&dir);
    let out = dir.join("keep.f32");
    std::fs::write(&out, b"precious").unwrap();
    let o = sibap().arg("decode").arg(&sib).arg("-o").arg(&out).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--force"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one-line error: {err}");
    assert_eq!(std::fs::read(&out).unwrap(), b"precious");
    assert!(sibap().arg("decode").arg(&sib).arg("-o").arg(&out).arg("--force").status().unwrap().success());
    assert_ne!(std::fs::read(&out).unwrap(), b"precious");
}

#[test]
fn bad_inputs_give_one_line_errors_and_nonzero_exit() {
    let dir = temp_dir("bad");
    let missing = sibap().args(["decode", "/nonexistent/x.sib", "-o"]).arg(dir.join("o.f32")).output().unwrap();
    assert!(!missing.status.success());
    assert_eq!(String::from_utf8_lossy(&missing.stderr).trim().lines().count(), 1);
    let (sib, mut bytes) = sample_file(&dir);
    let wrong_ext = sibap().arg("decode").arg(&sib).arg("-o").arg(dir.join("o.txt")).output().unwrap();
    assert!(!wrong_ext.status.success());
    assert!(String::from_utf8_lossy(&wrong_ext.stderr).contains(".csv or .f32"));
    let n = bytes.len();
    bytes[n - 5] ^= 1; // inside the DONE chunk's CRC
    std::fs::write(&sib, &bytes).unwrap();
    let corrupt = sibap().arg("decode").arg(&sib).arg("-o").arg(dir.join("c.f32")).output().unwrap();
    assert!(!corrupt.status.success());
    let err = String::from_utf8_lossy(&corrupt.stderr);
    assert!(err.contains("BAD_CRC") && err.contains(&format!("byte {}", n - 4)), "{err}");
    assert!(!dir.join("c.f32").exists(), "no partial output on failure");
}

#[test]
fn inspect_json_describes_every_segment() {
    let dir = temp_dir("inspect");
    let (sib, bytes) = sample_file(&dir);
    let o = sibap().arg("inspect").arg(&sib).arg("--json").output().unwrap();
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let h = decode(&bytes, DecoderOptions::default()).unwrap().header;
    assert_eq!(v["header"]["frame_count"], h.frame_count);
    assert_eq!(v["segments"].as_array().unwrap().len(), h.segment_count());
    assert_eq!(v["file_bytes"], bytes.len());
    let text = sibap().arg("inspect").arg(&sib).output().unwrap();
    assert!(String::from_utf8_lossy(&text.stdout).contains("segments"));
}

/// A reader that goes away (`sibap inspect f.sib | head`) ends `sibap` quietly, not
/// with a panic and a backtrace on stderr. The child's stdout is a socket whose other
/// end is closed before the child starts, so its first line meets a closed reader
/// every time (with a pipe closed after `spawn`, a fast child could write first).
#[cfg(unix)]
#[test]
fn a_closed_stdout_pipe_ends_without_a_panic() {
    use std::os::fd::OwnedFd;
    use std::os::unix::net::UnixStream;
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    let dir = temp_dir("sigpipe");
    let (sib, _) = sample_file(&dir);
    for args in [vec!["inspect".into(), sib.clone().into_os_string()], vec!["demo".into()]] {
        let (reader, writer) = UnixStream::pair().unwrap();
        drop(reader);
        let child = sibap().args(&args).stdout(Stdio::from(OwnedFd::from(writer))).stderr(Stdio::piped()).spawn().unwrap();
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert_eq!(out.status.signal(), Some(SIGPIPE), "{args:?}: {:?}, {stderr}", out.status);
    }
}

/// SIGPIPE's number on Linux and the BSDs.
#[cfg(unix)]
const SIGPIPE: i32 = 13;
