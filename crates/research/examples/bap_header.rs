//! SIB against the baseline on MPEG-4 BAP files (issue 14 part 4), and what a still
//! more compact `HEAD` would save: an estimate, not a format. Each file is encoded as
//! `sibap encode --predictive` does (DEF <= 2 degrees for BAP), the baseline with
//! lever-weighted steps is matched to its DEF (as `examples/predictive_ratio.rs`
//! does), and two further `HEAD` changes are counted from the file's own header:
//!
//! - **pose mask = DOF mask**: the stored initial values are exactly the coded DOFs,
//!   so a flag could replace `pose_mask` (`ceil(M/8)` bytes);
//! - **integral pose**: every stored initial value is an integer in `i16` range, so
//!   `i16` values could replace the `f32` ones (`2p` bytes).
//!
//! (A third, sorted columns in place of `column_order`, is SIB 1.3's
//! `COLUMNS_SORTED`: the "version" column says whether the file uses it.)
//!
//! ```sh
//! cargo run --release -p sibap-research --example bap_header -- ../shared/corpus/bap/*.bap
//! ```

use sibap::SibFile;
use sibap_encoder::predictive::{encode_predictive, PredictiveOptions};
use sibap_research::evaluation::{compared_bytes, lever_baseline_at_def_of};
use std::path::Path;

fn fail(what: String) -> ! {
    eprintln!("bap_header: {what}");
    std::process::exit(2)
}

fn main() {
    let files: Vec<String> = std::env::args().skip(1).collect();
    if files.is_empty() {
        fail("usage: bap_header FILE.bap...".into());
    }
    println!("| file | M | m | p | SIB bytes | version | baseline-lever bytes | ratio | pose mask = DOF mask | integral pose | saved | ratio after |");
    println!("|---|---:|---:|---:|---:|---|---:|---:|---|---|---:|---:|");
    let (mut wins_before, mut wins_after) = (0, 0);
    for p in &files {
        let mut m = sibap_motion::load(Path::new(p), None, None).unwrap_or_else(|e| fail(format!("{p}: {e}")));
        sibap_motion::units::resolve(&mut m, None);
        let out = encode_predictive(&m, &PredictiveOptions::default()).unwrap_or_else(|e| fail(format!("{p}: {e}")));
        let bytes = compared_bytes(&out) as usize;
        let base = lever_baseline_at_def_of(&m, &out).unwrap_or_else(|e| fail(format!("{p}: {e}"))).encoded.bytes.len();
        let file = SibFile::read(&out.bytes, &Default::default()).unwrap_or_else(|e| fail(format!("{p}: {e}")));
        let h = &file.header;
        let big_m = h.source_dofs as usize;
        let mut mask_order = h.column_order.clone();
        mask_order.sort_unstable();
        // The stored initial values: the nonzero ones when the pose is masked (the
        // encoder stores exactly those), else all M.
        let stored: Vec<usize> = if h.pose_masked { (0..big_m).filter(|&k| h.initial_pose[k].to_bits() != 0).collect() } else { (0..big_m).collect() };
        let same_mask = h.pose_masked && stored.iter().map(|&k| k as u16).eq(mask_order.iter().copied());
        let integral = stored.iter().all(|&k| {
            let v = h.initial_pose[k];
            v.fract() == 0.0 && (i16::MIN as f32..=i16::MAX as f32).contains(&v)
        });
        let saved = if same_mask { big_m.div_ceil(8) } else { 0 } + if integral { 2 * stored.len() } else { 0 };
        let (before, after) = (bytes as f64 / base as f64, (bytes - saved) as f64 / base as f64);
        wins_before += (before < 1.0) as usize;
        wins_after += (after < 1.0) as usize;
        let name = Path::new(p).file_name().map_or(p.clone(), |n| n.to_string_lossy().into_owned());
        let yn = |b: bool| if b { "yes" } else { "no" };
        println!(
            "| {name} | {big_m} | {} | {} | {bytes} | 1.{}{} | {base} | {before:.3} | {} | {} | {saved} | {after:.3} |",
            h.column_order.len(),
            stored.len(),
            h.version_minor,
            if h.columns_sorted { ", sorted" } else { "" },
            yn(same_mask),
            yn(integral)
        );
    }
    println!("\nsmaller than the baseline: {wins_before} of {} files now, {wins_after} with the two changes", files.len());
}
