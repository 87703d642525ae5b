//! `sibap decode --recover` on damaged files: the loss is reported (stderr, exit
//! status 3 unless `--allow-loss`), lost frames repeat the last good frame, and a
//! truncated file yields its intact leading segments (issue 16).

use sibap::decoder::list_chunks;
use sibap::{decode, DecoderOptions, FileHeader, FrameRate, Limits, Profile, Recovery, Segment, SegmentBody, SibFile};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sibap() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sibap"))
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sibap-recover-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Two DOFs, 21 frames, five dense segments of 4 rows, every segment anchored:
/// frame `k` is `[k, 10 + k]`.
fn anchored_file() -> Vec<u8> {
    let (nd, segments) = (4u16, 5u32);
    let header = FileHeader {
        version_minor: 0,
        profile: Profile::Generic,
        columns_sorted: false,
        pose_masked: false,
        index_bits: 8,
        frame_rate: FrameRate::new(30, 1),
        frame_count: 1 + segments * nd as u32,
        source_dofs: 2,
        fdf: 2,
        segment_frames: nd,
        column_order: vec![0, 1],
        initial_pose: vec![0.0, 10.0],
    };
    let segments = (0..segments)
        .map(|s| {
            let first = 1 + s * nd as u32;
            let before = (first - 1) as f32;
            Segment {
                first_frame: first,
                rows: nd,
                anchor: Some(vec![before, 10.0 + before]),
                table: vec![],
                body: SegmentBody::Dense { floats: vec![1.0; 2 * nd as usize], indices: vec![] },
            }
        })
        .collect();
    SibFile { header, skeleton: None, segments, ancillary: vec![] }.write().unwrap()
}

/// Offset of the length field of the `k`-th chunk (0 = `HEAD`) and its payload length.
fn chunk(bytes: &[u8], k: usize) -> (usize, usize) {
    let (list, e) = list_chunks(bytes, &Limits::default());
    assert!(e.is_none());
    (list[k].offset as usize, list[k].length as usize)
}

fn run(dir: &Path, name: &str, bytes: &[u8], extra: &[&str]) -> (Output, Vec<f32>) {
    let input = dir.join(format!("{name}.sib"));
    std::fs::write(&input, bytes).unwrap();
    let out = dir.join(format!("{name}.f32"));
    let o = sibap().arg("decode").arg(&input).arg("-o").arg(&out).arg("--force").args(extra).output().unwrap();
    let frames = std::fs::read(&out).map(|raw| raw.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect()).unwrap_or_default();
    (o, frames)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_flipped_byte_loses_frames_and_says_so() {
    let dir = temp_dir("flip");
    let clean = anchored_file();
    let want = decode(&clean, DecoderOptions::default()).unwrap().frames;
    // A byte of segment 1's rows (frames 5..=8): its CRC fails.
    let (at, len) = chunk(&clean, 2);
    let mut bad = clean.clone();
    bad[at + 8 + len - 3] ^= 0x40;

    // Strict: an error (status 2), no output.
    let (o, _) = run(&dir, "strict", &bad, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));

    // --recover: the output is written, the loss reported, status 3.
    let (o, frames) = run(&dir, "recover", &bad, &["--recover"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("lost frames 5..9 (4 frames"), "{err}");
    assert!(err.contains("4 of 21 frames lost"), "{err}");
    assert_eq!(frames.len(), want.len(), "n rows are kept");
    let m = 2;
    for f in 0..21 {
        let row = &frames[f * m..(f + 1) * m];
        // Lost frames repeat frame 4, the last reconstructed before them.
        let src = if (5..9).contains(&f) { 4 } else { f };
        assert_eq!(row, &want[src * m..(src + 1) * m], "frame {f}");
    }

    // --allow-loss: the same output and report, status 0.
    let (o, again) = run(&dir, "allow", &bad, &["--recover", "--allow-loss"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("lost frames 5..9"));
    assert_eq!(again, frames);

    // The library says the same.
    let d = decode(&bad, DecoderOptions::default().with_recovery(Recovery::ResumeAtAnchor)).unwrap();
    assert_eq!(d.lost, vec![5..9]);
    assert!(d.stopped_by.is_none());

    // An intact file under --recover: status 0, nothing lost.
    let (o, frames) = run(&dir, "intact", &clean, &["--recover"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(!stderr(&o).contains("lost"));
    assert_eq!(frames, want);
}

#[test]
fn a_truncated_file_yields_its_intact_leading_segments() {
    let dir = temp_dir("trunc");
    let clean = anchored_file();
    let want = decode(&clean, DecoderOptions::default()).unwrap().frames;
    // Cut inside segment 3 (frames 13..=16): segments 0..=2 (frames 0..=12) are intact.
    let (at, _) = chunk(&clean, 4);
    let cut = &clean[..at + 20];

    let (o, _) = run(&dir, "strict", cut, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));

    let (o, frames) = run(&dir, "recover", cut, &["--recover"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("lost frames 13..21 (8 frames"), "{err}");
    assert!(err.contains("stopped early") && err.contains("TRUNCATED"), "{err}");
    let m = 2;
    assert_eq!(frames.len(), want.len());
    assert_eq!(&frames[..13 * m], &want[..13 * m], "the leading segments are exact");
    for f in 13..21 {
        assert_eq!(&frames[f * m..(f + 1) * m], &want[12 * m..13 * m], "lost frame {f} repeats frame 12");
    }

    // Damage, then truncation: the two losses are one range.
    let (at2, len2) = chunk(&clean, 2);
    let mut both = cut.to_vec();
    both[at2 + 8 + len2 - 3] ^= 0x40;
    let d = decode(&both, DecoderOptions::default().with_recovery(Recovery::Salvage)).unwrap();
    assert_eq!(d.lost, vec![5..9, 13..21]);
    assert_eq!(d.stopped_by.as_ref().map(|e| e.code), Some(sibap::ErrorCode::Truncated));
    assert_eq!(d.frames.len(), want.len());
}

/// The CLI streams frames to the output as they are decoded; what it writes, in
/// both formats, is exactly the whole-buffer `decode` (Salvage) of the same file,
/// and its exit status says whether frames were lost, for every damage a flipped
/// byte or a cut does to the anchored file (a sample of positions, every chunk).
#[test]
fn the_streamed_output_is_the_whole_buffer_decode() {
    let dir = temp_dir("streamed");
    let clean = anchored_file();
    let mut cases: Vec<(String, Vec<u8>)> = Vec::new();
    for at in (8..clean.len()).step_by(3) {
        let mut b = clean.clone();
        b[at] ^= 0x10;
        cases.push((format!("flip{at}"), b));
    }
    for len in (8..clean.len()).step_by(7) {
        cases.push((format!("cut{len}"), clean[..len].to_vec()));
    }
    cases.push(("clean".into(), clean.clone()));
    let (mut lossy, mut refused) = (0, 0);
    for (name, bytes) in &cases {
        let (o, frames) = run(&dir, name, bytes, &["--recover"]);
        match decode(bytes, DecoderOptions::default().with_recovery(Recovery::Salvage)) {
            Ok(d) => {
                let code = o.status.code();
                assert_eq!(code, Some(if d.lost.is_empty() { 0 } else { 3 }), "{name}: {}", stderr(&o));
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert!(bits(&frames) == bits(&d.frames), "{name}: .f32 output differs from decode");
                for r in &d.lost {
                    assert!(stderr(&o).contains(&format!("lost frames {}..{}", r.start, r.end)), "{name}: {}", stderr(&o));
                }
                lossy += !d.lost.is_empty() as usize;
                // The CSV: a header row, then the same values as text.
                let input = dir.join(format!("{name}.sib"));
                let csv = dir.join(format!("{name}.csv"));
                let o = sibap().arg("decode").arg(&input).arg("-o").arg(&csv).args(["--force", "--recover", "--allow-loss"]).output().unwrap();
                assert!(o.status.success(), "{name}: {}", stderr(&o));
                let text = std::fs::read_to_string(&csv).unwrap();
                let rows: Vec<Vec<f32>> = text.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
                assert_eq!(rows.len(), d.header.frame_count as usize, "{name}");
                assert!(bits(&rows.concat()) == bits(&d.frames), "{name}: .csv values differ from decode");
            }
            Err(_) => {
                assert!(!o.status.success(), "{name}: the CLI accepts what decode refuses");
                refused += 1;
            }
        }
    }
    assert!(lossy > 5 && refused > 0, "{lossy} lossy, {refused} refused");
}
