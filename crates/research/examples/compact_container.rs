//! The compact container (`sibap::compact`, SIB 1.5) against SIB 1.x and the
//! baseline: each file is encoded as `sibap encode --predictive` does (DEF <= 2
//! degrees for BAP, 2 cm with a skeleton), written as a compact file by the format
//! crate's writer with its segments kept in mode 2 (`Streams::Keep`: the encoder
//! writes rANS) and with each predictive segment in mode 3 where that is smaller
//! (`Streams::Smallest`), and decoded back with `sibap::compact::decode` (the frames
//! must be the SIB file's, bit for bit). The baseline is matched to the SIB file's DEF
//! with lever-weighted steps, as `examples/bap_header.rs` and
//! `examples/predictive_ratio.rs` do. Sizes leave the `skel` chunk out on both sides
//! (a compact file carries none).
//!
//! ```sh
//! cargo run --release -p sibap-research --example compact_container -- ../shared/corpus/bap/*.bap
//! cargo run --release -p sibap-research --example compact_container -- ../shared/corpus/amc/*.amc ../shared/corpus/bvh/*.bvh
//! ```

use sibap::compact::{self, Streams};
use sibap::SibFile;
use sibap_encoder::predictive::{encode_predictive, PredictiveOptions};
use sibap_research::evaluation::{compared_bytes, lever_baseline_at_def_of};
use std::path::Path;

fn fail(what: String) -> ! {
    eprintln!("compact_container: {what}");
    std::process::exit(2)
}

fn main() {
    let files: Vec<String> = std::env::args().skip(1).collect();
    if files.is_empty() {
        fail("usage: compact_container FILE...".into());
    }
    println!("| file | frames | M | m | SIB bytes | compact, rANS | compact, mode 3 where smaller | baseline bytes | SIB / baseline | compact / baseline |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let (mut wins_sib, mut wins_compact) = (0, 0);
    let (mut total_sib, mut total_compact) = (0usize, 0usize);
    for p in &files {
        let mut m = sibap_motion::load(Path::new(p), None, None).unwrap_or_else(|e| fail(format!("{p}: {e}")));
        sibap_motion::units::resolve(&mut m, None);
        let out = encode_predictive(&m, &PredictiveOptions::default()).unwrap_or_else(|e| fail(format!("{p}: {e}")));
        let sib = compared_bytes(&out) as usize;
        let base = lever_baseline_at_def_of(&m, &out).unwrap_or_else(|e| fail(format!("{p}: {e}"))).encoded.bytes.len();
        let frames = sibap::decode(&out.bytes, Default::default()).unwrap_or_else(|e| fail(format!("{p}: {e}"))).frames;
        let file = SibFile::read(&out.bytes, &Default::default()).unwrap_or_else(|e| fail(format!("{p}: {e}")));
        let mut sizes = [0usize; 2];
        for (i, streams) in [Streams::Keep, Streams::Smallest].into_iter().enumerate() {
            let c = compact::write(&file, streams).unwrap_or_else(|e| fail(format!("{p}: {e}")));
            let decoded = compact::decode(&c.bytes, Default::default()).unwrap_or_else(|e| fail(format!("{p}: compact file: {e}"))).frames;
            if decoded.iter().map(|v| v.to_bits()).ne(frames.iter().map(|v| v.to_bits())) {
                fail(format!("{p}: the compact file decodes to other frames than the SIB file"));
            }
            sizes[i] = c.bytes.len();
        }
        let (r_sib, r_compact) = (sib as f64 / base as f64, sizes[1] as f64 / base as f64);
        wins_sib += (r_sib < 1.0) as usize;
        wins_compact += (r_compact < 1.0) as usize;
        total_sib += sib;
        total_compact += sizes[1];
        let name = Path::new(p).file_name().map_or(p.clone(), |n| n.to_string_lossy().into_owned());
        let h = &file.header;
        println!(
            "| {name} | {} | {} | {} | {sib} | {} | {} | {base} | {r_sib:.3} | {r_compact:.3} |",
            h.frame_count,
            h.source_dofs,
            h.coded_dofs(),
            sizes[0],
            sizes[1]
        );
    }
    println!(
        "\nsmaller than the baseline: SIB {wins_sib} of {n} files, compact {wins_compact} of {n}; compact / SIB in total {total_compact} / {total_sib} = {:.3}",
        total_compact as f64 / total_sib as f64,
        n = files.len()
    );
}
