//! `sibap conformance fuzz --decoder 'CMD {in} {out}'`: differential fuzzing of any
//! decoder against the reference, with the runner's external-decoder convention
//! (`conformance/README.md`). Cases come from `sibap_fuzzing::gen` (seeded, so a run
//! is reproducible); a disagreement is shrunk to a small reproducer and written with
//! a report.
//!
//! Also the deliberately broken decoders of the tests (`sibap conformance decode
//! --simulate-bug KIND`, hidden): the fuzzer must find each of them.

use crate::cmd_conformance::{default_suite, load_manifest, run_external, split_command};
use anyhow::{bail, Context as _};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::json;
use sibap::conformance::{f32_bytes, Outcome};
use sibap::{DecoderOptions, ErrorCode, Limits};
use sibap_fuzzing::gen::{compare, shrink, Case, Disagreement, Expected, Generator, Kind};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Args)]
pub struct FuzzArgs {
    /// The decoder to test, as for `conformance run`: a command line with `{in}` and
    /// `{out}` placeholders, e.g. './sib_decode {in} {out}'.
    #[arg(long, value_name = "CMD")]
    pub decoder: String,
    /// Run this many cases (default 1000 unless --time is given).
    #[arg(long, value_name = "N", conflicts_with = "time")]
    pub count: Option<u64>,
    /// Run for this many seconds instead of a fixed count.
    #[arg(long, value_name = "S")]
    pub time: Option<u64>,
    /// The seed: the same seed gives the same cases, in the same order.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print a JSON summary instead of text (and no progress bar).
    #[arg(long)]
    pub json: bool,
    /// Where reproducers and reports are written.
    #[arg(long, value_name = "DIR", default_value = "sib-fuzz-out")]
    pub out: PathBuf,
    /// The conformance suite whose vectors are used as seed files (default as for
    /// `conformance run`; skipped silently when absent).
    #[arg(long, value_name = "DIR")]
    pub suite: Option<PathBuf>,
    /// Leave the compact vectors (spec 14, SIB 1.5) out of the seed files: for a
    /// decoder of SIB 1.x files only, as `conformance run --skip-compact`.
    #[arg(long)]
    pub skip_compact: bool,
    /// Seconds the decoder may take per case.
    #[arg(long, default_value_t = 10)]
    pub timeout: u64,
    /// Decoder runs the shrinker may spend on one disagreement.
    #[arg(long, default_value_t = 600)]
    pub shrink_budget: usize,
    /// Keep going after a disagreement (up to 10 are reported), instead of stopping.
    #[arg(long)]
    pub keep_going: bool,
}

/// What the decoder under test said, in one line.
fn said(o: &Outcome) -> String {
    match o {
        Outcome::Output(b) => format!("decoded: exit 0, {} bytes of output ({} values)", b.len(), b.len() / 4),
        Outcome::Rejected { code, offset, message, .. } => {
            let what = match (code, offset) {
                (Some(c), Some(at)) => format!("{c} at byte {at}"),
                (Some(c), None) => format!("{c} (no offset)"),
                _ => "no error code".into(),
            };
            format!("rejected: {what} [{message}]")
        }
        Outcome::Broken(m) => format!("broken: {m}"),
    }
}

/// What the reference said, in one line.
fn reference_said(e: &Expected) -> String {
    match e {
        Expected::Decode { output, frames, dofs } => format!("decoded: {frames} frames x {dofs} DOFs ({} bytes of output)", output.len()),
        Expected::Reject { message, skel_ignored, .. } => {
            format!("rejected: {message}{}", if skel_ignored.is_some() { " (a decoder that skips skel may decode it instead)" } else { "" })
        }
        Expected::Inconsistent(m) => format!("inconsistent: {m}"),
    }
}

fn hexdump(bytes: &[u8]) -> String {
    let mut s = String::new();
    for (i, row) in bytes.chunks(16).enumerate() {
        let hex: Vec<String> = row.iter().map(|b| format!("{b:02x}")).collect();
        let text: String = row.iter().map(|&b| if (0x20..0x7f).contains(&b) { b as char } else { '.' }).collect();
        s += &format!("{:08x}  {:<48} {text}\n", i * 16, hex.join(" "));
    }
    s
}

struct Finding {
    index: u64,
    case: Case,
    first: Disagreement,
    decoder_said: String,
    repro: Vec<u8>,
    repro_expected: Expected,
    repro_said: String,
    repro_detail: String,
    shrink_runs: usize,
    files: Vec<PathBuf>,
}

pub fn fuzz(a: FuzzArgs) -> anyhow::Result<ExitCode> {
    let template = split_command(&a.decoder)?;
    if !template.iter().any(|s| s.contains("{in}")) || !template.iter().any(|s| s.contains("{out}")) {
        bail!("--decoder must contain both {{in}} and {{out}}");
    }
    let suite = a.suite.clone().unwrap_or_else(default_suite);
    let mut vectors = Vec::new();
    if let Ok(m) = load_manifest(&suite) {
        for e in m.vectors.iter().filter(|e| !(a.skip_compact && e.is_compact())) {
            if let Ok(b) = std::fs::read(suite.join(&e.file)) {
                vectors.push(b);
            }
        }
    }
    let vector_count = vectors.len();
    let gen = Generator::new(a.seed).with_seeds(vectors);
    let scratch = tempfile::tempdir().context("cannot create a scratch directory")?;
    let input = scratch.path().join("case.sib");
    let timeout = Duration::from_secs(a.timeout);
    let run = |bytes: &[u8]| -> Outcome {
        if let Err(e) = std::fs::write(&input, bytes) {
            return Outcome::Broken(format!("cannot write the case: {e}"));
        }
        run_external(&template, &input, scratch.path(), timeout)
    };

    let count = a.count.unwrap_or(if a.time.is_some() { u64::MAX } else { 1000 });
    let deadline = a.time.map(|s| Instant::now() + Duration::from_secs(s));
    let bar = if a.json {
        ProgressBar::with_draw_target(Some(count), ProgressDrawTarget::hidden())
    } else if a.time.is_some() {
        ProgressBar::new_spinner()
    } else {
        ProgressBar::new(count)
    };
    let template_str =
        if a.time.is_some() { "{spinner} [{elapsed_precise}] {pos} cases {msg}" } else { "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} {msg}" };
    bar.set_style(ProgressStyle::with_template(template_str).expect("valid template"));

    let start = Instant::now();
    let (mut done, mut valid) = (0u64, 0u64);
    let mut codes: BTreeMap<&'static str, u64> = BTreeMap::new();
    let mut findings: Vec<Finding> = Vec::new();
    let mut index = 0u64;
    while index < count && deadline.is_none_or(|d| Instant::now() < d) {
        let case = gen.case(index);
        match &case.expected {
            Expected::Decode { .. } => valid += 1,
            Expected::Reject { code, .. } => *codes.entry(code.name()).or_default() += 1,
            Expected::Inconsistent(_) => {}
        }
        let got = run(&case.bytes);
        done += 1;
        if let Outcome::Broken(m) = &got {
            if m.starts_with("cannot start") {
                bar.finish_and_clear();
                bail!("{m}");
            }
        }
        if let Some(first) = compare(&case.expected, &got) {
            bar.set_message(format!("{}: shrinking case {index}", first.kind.name()));
            let kind = first.kind;
            let mut runs = 0usize;
            let repro = if kind == Kind::ReferenceInconsistent {
                shrink(&case.bytes, a.shrink_budget, &mut |b| matches!(Expected::of(b), Expected::Inconsistent(_)))
            } else {
                shrink(&case.bytes, a.shrink_budget, &mut |b| {
                    runs += 1;
                    compare(&Expected::of(b), &run(b)).is_some_and(|d| d.kind == kind)
                })
            };
            let repro_expected = Expected::of(&repro);
            let repro_got = run(&repro);
            let repro_detail = compare(&repro_expected, &repro_got).map_or_else(|| "(no longer disagrees when rerun: flaky decoder?)".into(), |d| d.detail);
            let mut f = Finding {
                index,
                decoder_said: said(&got),
                case,
                first,
                repro_said: said(&repro_got),
                repro,
                repro_expected,
                repro_detail,
                shrink_runs: runs,
                files: Vec::new(),
            };
            write_finding(&a, &mut f)?;
            if !a.json {
                bar.suspend(|| print_finding(&f));
            }
            findings.push(f);
            if !a.keep_going || findings.len() >= 10 {
                break;
            }
        }
        bar.inc(1);
        bar.set_message(format!("{valid} valid, {} disagreement(s)", findings.len()));
        index += 1;
    }
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    if a.json {
        let list: Vec<_> = findings
            .iter()
            .map(|f| {
                json!({
                    "case": f.index,
                    "origin": f.case.origin,
                    "kind": f.first.kind.name(),
                    "detail": f.first.detail,
                    "reference": reference_said(&f.case.expected),
                    "decoder": f.decoder_said,
                    "input_size": f.case.bytes.len(),
                    "reproducer_size": f.repro.len(),
                    "reproducer_reference": reference_said(&f.repro_expected),
                    "reproducer_decoder": f.repro_said,
                    "reproducer_detail": f.repro_detail,
                    "shrink_runs": f.shrink_runs,
                    "files": f.files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
                })
            })
            .collect();
        let summary = json!({
            "decoder": a.decoder,
            "seed": a.seed,
            "cases": done,
            "seconds": seconds,
            "seed_files": gen.seed_count(),
            "conformance_vectors": vector_count,
            "valid_cases": valid,
            "invalid_cases": done - valid,
            "reference_codes": codes,
            "disagreements": list,
            "pass": findings.is_empty(),
        });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!("decoder:  {}", a.decoder);
        println!(
            "seed {}: {done} cases in {seconds:.1} s ({valid} valid, {} invalid; {} seed files, {vector_count} of them conformance vectors)",
            a.seed,
            done - valid,
            gen.seed_count()
        );
        let top: Vec<String> = codes.iter().map(|(c, n)| format!("{c} {n}")).collect();
        println!("reference verdicts on the invalid cases: {}", top.join(", "));
        if findings.is_empty() {
            println!("no disagreement with the reference");
        } else {
            println!("{} disagreement(s); reproducers and reports in {}", findings.len(), a.out.display());
        }
    }
    Ok(if findings.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

fn report_text(a: &FuzzArgs, f: &Finding, stem: &str) -> String {
    let mut s = String::new();
    s += "sibap conformance fuzz: disagreement with the reference decoder\n\n";
    s += &format!("decoder     {}\n", a.decoder);
    s += &format!("seed        {} (case {}; rerun with --seed {} --count {})\n", a.seed, f.index, a.seed, f.index + 1);
    s += &format!("kind        {}\n", f.first.kind.name());
    s += &format!("built as    {}\n\n", f.case.origin);
    s += &format!("original input ({stem}.sib, {} bytes)\n", f.case.bytes.len());
    s += &format!("  reference said: {}\n", reference_said(&f.case.expected));
    s += &format!("  decoder said:   {}\n", f.decoder_said);
    s += &format!("  disagreement:   {}\n\n", f.first.detail);
    s += &format!("shrunk reproducer ({stem}.min.sib, {} bytes, {} decoder runs spent shrinking)\n", f.repro.len(), f.shrink_runs);
    s += &format!("  reference said: {}\n", reference_said(&f.repro_expected));
    s += &format!("  decoder said:   {}\n", f.repro_said);
    s += &format!("  disagreement:   {}\n\n", f.repro_detail);
    if f.repro.len() <= 1024 {
        s += &hexdump(&f.repro);
        s += "\n";
    }
    s += &format!(
        "reproduce:\n  sibap conformance decode {stem}.min.sib ref.f32\n  {}\n",
        a.decoder.replace("{in}", &format!("{stem}.min.sib")).replace("{out}", "their.f32")
    );
    s
}

fn write_finding(a: &FuzzArgs, f: &mut Finding) -> anyhow::Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let stem = format!("seed{}-case{}-{}", a.seed, f.index, f.first.kind.name());
    let files = [
        (a.out.join(format!("{stem}.sib")), f.case.bytes.clone()),
        (a.out.join(format!("{stem}.min.sib")), f.repro.clone()),
        (a.out.join(format!("{stem}.txt")), report_text(a, f, &stem).into_bytes()),
    ];
    for (p, b) in &files {
        std::fs::write(p, b).with_context(|| format!("cannot write {}", p.display()))?;
    }
    f.files = files.into_iter().map(|(p, _)| p).collect();
    Ok(())
}

fn print_finding(f: &Finding) {
    println!("DISAGREEMENT ({}) on case {}: {}", f.first.kind.name(), f.case.origin, f.first.detail);
    println!("  reference: {}", reference_said(&f.case.expected));
    println!("  decoder:   {}", f.decoder_said);
    println!("  shrunk from {} to {} bytes: {}", f.case.bytes.len(), f.repro.len(), f.repro_detail);
    for p in &f.files {
        println!("  wrote {}", p.display());
    }
}

// ---------------------------------------------------------------------------------
// Deliberately broken decoders, for the tests of the fuzzer.

/// A bug to simulate in the reference adapter (`conformance decode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SimulatedBug {
    /// Every error offset is one too large.
    OffsetPlusOne,
    /// `BAD_LENGTH` is reported as `BAD_FIELD`.
    WrongCode,
    /// Every limit of spec 8 is one lower (a value equal to a limit is rejected).
    LimitOffByOne,
    /// CRCs are not checked.
    IgnoreCrc,
    /// The last output value of a file of two or more frames has its lowest bit flipped.
    WrongValue,
}

/// `sibap conformance decode --simulate-bug BUG IN OUT`.
pub fn decode_with_bug(bug: SimulatedBug, input: &Path, output: &Path) -> anyhow::Result<ExitCode> {
    let mut bytes = std::fs::read(input).with_context(|| format!("cannot read {}", input.display()))?;
    let mut opts = DecoderOptions::default();
    match bug {
        SimulatedBug::LimitOffByOne => {
            let d = Limits::default();
            opts = opts.with_limits(
                Limits::default()
                    .with_max_source_dofs(d.max_source_dofs - 1)
                    .with_max_frames(d.max_frames - 1)
                    .with_max_decoded_bytes(d.max_decoded_bytes - 1)
                    .with_max_chunk_bytes(d.max_chunk_bytes - 1)
                    .with_max_joints(d.max_joints - 1),
            );
        }
        SimulatedBug::IgnoreCrc => sibap_fuzzing::fix_crcs(&mut bytes),
        _ => {}
    }
    match sibap::decode(&bytes, opts) {
        Ok(d) => {
            let mut frames = d.frames;
            if bug == SimulatedBug::WrongValue && d.header.frame_count >= 2 {
                if let Some(v) = frames.last_mut() {
                    *v = f32::from_bits(v.to_bits() ^ 1);
                }
            }
            std::fs::write(output, f32_bytes(&frames)).with_context(|| format!("cannot write {}", output.display()))?;
            Ok(ExitCode::SUCCESS)
        }
        Err(mut e) => {
            match bug {
                SimulatedBug::OffsetPlusOne => e.offset += 1,
                SimulatedBug::WrongCode if e.code == ErrorCode::BadLength => e.code = ErrorCode::BadField,
                _ => {}
            }
            eprintln!("{e}");
            Ok(ExitCode::from(1))
        }
    }
}
