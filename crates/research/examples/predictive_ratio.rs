//! Issue 14, part 5: the size of SIB 1.1 predictive files against the lever-weighted
//! baseline at the same DEF, per clip, with the median and the largest ratio.
//!
//! ```sh
//! cargo run --release -p sibap-research --example predictive_ratio -- ../shared/corpus/amc/*.amc ../shared/corpus/bvh/*.bvh
//! cargo run --release -p sibap-research --example predictive_ratio -- --def 1.4 ../shared/corpus/bap/hi.bap
//! cargo run --release -p sibap-research --example predictive_ratio -- --weights lever ../shared/corpus/amc/*.amc   # the first encoder's steps
//! cargo run --release -p sibap-research --example predictive_ratio -- --max-error 0.25 --weights def ../shared/corpus/amc/*.amc
//! ```
//!
//! Each clip is encoded by the predictive encoder (DEF <= `--def`, 2 cm unless given,
//! or max error <= `--max-error`; degrees for BAP files; step weights `--weights`,
//! the encoder's default `for-goal` unless given), then the baseline with lever-weighted steps is
//! matched to the DEF the predictive file reached (`evaluation::lever_baseline_at_def_of`,
//! as `sibap compare` does). Sizes exclude the optional `skel` chunk, as in `compare`.

use sibap_encoder::predictive::{encode_predictive, PredictiveOptions, StepWeights};
use sibap_encoder::Goal;
use sibap_research::evaluation::lever_baseline_at_def_of;

/// The value after `flag` in `args`, removed with it.
fn take(args: &mut Vec<String>, flag: &str) -> Option<String> {
    let i = args.iter().position(|a| a == flag)?;
    let v = args.get(i + 1).cloned().unwrap_or_else(|| usage(&format!("{flag} needs a value")));
    args.drain(i..i + 2);
    Some(v)
}

fn usage(what: &str) -> ! {
    eprintln!("predictive_ratio: {what}\nusage: predictive_ratio [--def X | --max-error X] [--weights for-goal|def|lever] MOTION...");
    std::process::exit(2)
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let number = |v: String, flag: &str| {
        v.parse::<f64>().ok().filter(|x| *x > 0.0).unwrap_or_else(|| usage(&format!("{flag} needs a positive number (cm, or degrees for BAP)")))
    };
    let goal = match (take(&mut args, "--def"), take(&mut args, "--max-error")) {
        (Some(_), Some(_)) => usage("give --def or --max-error, not both"),
        (_, Some(x)) => Goal::MaxErrorCm(number(x, "--max-error")),
        (Some(x), _) => Goal::MaxDefCm(number(x, "--def")),
        (None, None) => Goal::MaxDefCm(2.0),
    };
    let step_weights = match take(&mut args, "--weights").as_deref() {
        None | Some("for-goal") => StepWeights::ForGoal,
        Some("def") => StepWeights::Def,
        // The first SIB 1.1 encoder's allocation (largest lever arm per DOF), for the "before" figures.
        Some("lever") => StepWeights::LeverArm,
        Some(w) => usage(&format!("unknown --weights {w:?}")),
    };
    if args.is_empty() {
        usage("no motion files given");
    }
    println!("| clip | frames | DEF | predictive bytes | baseline-lever bytes | ratio | encode s |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    let mut ratios = Vec::new();
    let (mut total_pred, mut total_base) = (0usize, 0usize);
    for p in &args {
        let path = std::path::Path::new(p);
        let mut m = sibap_motion::load(path, None, None).unwrap_or_else(|e| {
            eprintln!("predictive_ratio: {p}: {e}");
            std::process::exit(2)
        });
        sibap_motion::units::resolve(&mut m, None);
        let opts = PredictiveOptions { goal: Some(goal), step_weights, ..Default::default() };
        let out = encode_predictive(&m, &opts).unwrap_or_else(|e| {
            eprintln!("predictive_ratio: {p}: {e}");
            std::process::exit(1)
        });
        let pred = sibap_research::evaluation::compared_bytes(&out) as usize;
        let base = lever_baseline_at_def_of(&m, &out).expect("the motion poses");
        let ratio = pred as f64 / base.encoded.bytes.len() as f64;
        ratios.push(ratio);
        total_pred += pred;
        total_base += base.encoded.bytes.len();
        let name = path.file_name().map_or(p.clone(), |n| n.to_string_lossy().into_owned());
        let def_shown = out.report.def_cm.unwrap_or(out.report.def);
        println!("| {name} | {} | {def_shown:.3} | {pred} | {} | {ratio:.3} | {:.2} |", m.frame_count(), base.encoded.bytes.len(), out.stats.seconds);
    }
    ratios.sort_by(f64::total_cmp);
    let median = if ratios.len() % 2 == 1 { ratios[ratios.len() / 2] } else { 0.5 * (ratios[ratios.len() / 2 - 1] + ratios[ratios.len() / 2]) };
    println!();
    println!(
        "{} clips: median ratio {median:.3}, largest {:.3}, smallest {:.3}; total {total_pred} / {total_base} = {:.3}",
        ratios.len(),
        ratios[ratios.len() - 1],
        ratios[0],
        total_pred as f64 / total_base as f64
    );
}
