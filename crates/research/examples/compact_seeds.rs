//! Writes the seed corpus of the `compact` fuzz target (`fuzz/seeds/compact/`): small
//! compact files (`sibap::compact::write`) of the doc example file, of hand-built
//! MPEG-4 BAP files and of synthetic motion (`sibap_motion::demo`), chosen so that the
//! seeds together use every `form` bit (BAP, DOF list, listed column order, the three
//! pose forms, `index_bits`/`fdf`, `rate_den`), modes 0-3, anchors, several segments
//! (segment lengths) and a file without segments. Deterministic; each file is
//! checked to decode to its SIB file's frames before it is written.
//!
//! ```sh
//! cargo run --release -p sibap-research --example compact_seeds -- fuzz/seeds/compact
//! ```

use sibap::compact::{self, Streams, FORM_POSE_SHIFT};
use sibap::format::{FrameRate, Profile};
use sibap::model::{Segment, SegmentBody};
use sibap::predictive::{ColumnCoding, Predictor, ResidualCoder};
use sibap::{FileHeader, Limits, SibFile};
use sibap_encoder::predictive::{encode_predictive, PredictiveOptions};
use sibap_encoder::{encode, EncodeOptions};
use std::path::PathBuf;

fn fail(what: String) -> ! {
    eprintln!("compact_seeds: {what}");
    std::process::exit(2)
}

/// A BAP file: M = 40, DOF 38 coded with its initial value stored, 5 frames in one
/// predictive segment with residuals `q`.
fn tiny_bap(q: [i32; 4]) -> SibFile {
    let header = FileHeader {
        version_minor: 4,
        profile: Profile::Mpeg4Bap,
        columns_sorted: true,
        pose_masked: true,
        index_bits: 8,
        frame_rate: FrameRate::new(25, 1),
        frame_count: 5,
        source_dofs: 40,
        fdf: 0,
        segment_frames: 480,
        column_order: vec![38],
        initial_pose: (0..40).map(|k| if k == 38 { 1.5 } else { 0.0 }).collect(),
    };
    let body = SegmentBody::Predictive {
        columns: vec![ColumnCoding { step_code: 128, predictor: Predictor::Previous, model: 5 }],
        floats: vec![],
        residuals: q.to_vec(),
        coder: ResidualCoder::Rans,
    };
    let segment = Segment { first_frame: 1, rows: 4, anchor: None, table: vec![], body };
    SibFile { header, skeleton: None, segments: vec![segment], ancillary: vec![] }
}

fn read(sib: &[u8]) -> SibFile {
    SibFile::read(sib, &Limits::default()).unwrap_or_else(|e| fail(format!("a SIB file: {e}")))
}

fn main() {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| fail("usage: compact_seeds DIR".into())));
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| fail(format!("{}: {e}", dir.display())));

    let mut files: Vec<(&str, SibFile, Streams)> = Vec::new();
    // The doc example: generic, dense (mode 0), one float column (index_bits/fdf written).
    let doc = read(&sibap::doc_example_file());
    files.push(("doc-example", doc.clone(), Streams::Keep));
    // The same with its columns swapped and an NTSC rate: a listed column order, rate_den.
    let mut swapped = doc.clone();
    swapped.header.column_order = vec![1, 0];
    swapped.header.columns_sorted = false;
    swapped.header.frame_rate = FrameRate::new(30000, 1001);
    files.push(("doc-example-order-rate", swapped, Streams::Keep));
    // Every initial value nonzero: the whole pose (pose form 0).
    let mut posed = doc;
    posed.header.initial_pose = vec![5.0, 10.0];
    files.push(("doc-example-pose-all", posed, Streams::Keep));
    // Hand-built BAP: a DOF list, a pose list, one mode-2 or mode-3 segment.
    files.push(("bap-tiny-mode2", tiny_bap([1, 0, 0, -1]), Streams::Keep));
    files.push(("bap-tiny-mode3", tiny_bap([1, 0, 0, -1]), Streams::Smallest));
    files.push(("bap-tiny-escapes-mode3", tiny_bap([70000, -70000, 0, 3]), Streams::Smallest));
    let mut one = tiny_bap([0; 4]);
    one.header.frame_count = 1;
    one.segments.clear();
    files.push(("bap-one-frame", one, Streams::Smallest));
    // Synthetic motion, SIB 1.0 (dense and sparse rows; the skel chunk is dropped).
    let short = sibap_motion::demo::walk_frames(6);
    let v1 = encode(&short, &EncodeOptions::fixed(2, 30, 0.1)).unwrap_or_else(|e| fail(format!("walk: {e}")));
    files.push(("walk6-v1", v1.file, Streams::Keep));
    // Predictive, several anchored segments of 2 rows (segment lengths, anchors).
    let opts = PredictiveOptions { segment_frames: 2, anchor_every: Some(1), ..PredictiveOptions::default() };
    let p = encode_predictive(&short, &opts).unwrap_or_else(|e| fail(format!("walk: {e}")));
    files.push(("walk6-predictive-anchored-mode2", p.file.clone(), Streams::Keep));
    files.push(("walk6-predictive-anchored-smallest", p.file, Streams::Smallest));
    let p = encode_predictive(&sibap_motion::demo::walk_frames(12), &PredictiveOptions::default()).unwrap_or_else(|e| fail(format!("walk: {e}")));
    files.push(("walk12-predictive-smallest", p.file, Streams::Smallest));

    for (name, file, streams) in files {
        let w = compact::write(&file, streams).unwrap_or_else(|e| fail(format!("{name}: {e}")));
        let want =
            sibap::decode(&file.write().unwrap_or_else(|e| fail(format!("{name}: {e}"))), Default::default()).unwrap_or_else(|e| fail(format!("{name}: {e}")));
        let got = compact::decode(&w.bytes, Default::default()).unwrap_or_else(|e| fail(format!("{name}: compact: {e}")));
        if got.frames.iter().map(|v| v.to_bits()).ne(want.frames.iter().map(|v| v.to_bits())) {
            fail(format!("{name}: other frames"));
        }
        let form = w.bytes[4];
        let path = dir.join(format!("{name}.sibc"));
        std::fs::write(&path, &w.bytes).unwrap_or_else(|e| fail(format!("{}: {e}", path.display())));
        println!(
            "{}: {} bytes, form {form:#04x} (pose form {}), {} segments, {} in mode 3",
            path.display(),
            w.bytes.len(),
            (form >> FORM_POSE_SHIFT) & 3,
            file.segments.len(),
            w.prefix_segments
        );
    }
}
