//! `sibap conformance`: run a decoder over the conformance suite, rebuild the suite,
//! and the reference decoder adapter (see `conformance/README.md`).

use anyhow::{bail, Context as _};
use clap::{Args, Subcommand};
use sha2::{Digest, Sha256};
use sibap::conformance::{self as conf, CaseResult, Entry, ExpectEntry, Manifest, Outcome, RunReport};
use sibap_vectors as vectors;
use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

#[derive(Args)]
pub struct ConformanceArgs {
    #[command(subcommand)]
    pub command: ConformanceCommand,
}

#[derive(Subcommand)]
pub enum ConformanceCommand {
    /// Run a decoder over every vector; exit non-zero if any vector fails.
    Run(RunArgs),
    /// Rebuild every vector, the manifest and the README coverage table.
    Generate(GenerateArgs),
    /// Decode one file as the suite expects of a decoder: write raw little-endian f32
    /// to OUTPUT and exit 0, or print the error and exit 1 (the reference adapter).
    Decode(DecodeArgs),
    /// Differentially fuzz a decoder against the reference: generated and mutated
    /// files, compared on verdict, error code, offset and output; a disagreement is
    /// shrunk and written to --out, and the exit status is 1.
    Fuzz(crate::cmd_fuzz::FuzzArgs),
}

#[derive(Args)]
pub struct RunArgs {
    /// The decoder to test, as a command line with `{in}` (vector path) and `{out}`
    /// (output path) placeholders, e.g. 'mydec --raw {in} {out}'. Default: the
    /// reference decoder, in process.
    #[arg(long, value_name = "CMD")]
    pub decoder: Option<String>,
    /// The suite directory (holding manifest.json). Default: ./conformance, else the
    /// one in the source tree this binary was built from.
    #[arg(long, value_name = "DIR")]
    pub suite: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Seconds an external decoder may take per vector.
    #[arg(long, default_value_t = 30)]
    pub timeout: u64,
    /// Only run vectors whose name contains this text.
    #[arg(long)]
    pub filter: Option<String>,
    /// Skip the compact vectors (SIB 1.5 compact files, `"container": "compact"` in the
    /// manifest), for a decoder that reads SIB 1.x files only.
    #[arg(long)]
    pub skip_compact: bool,
}

#[derive(Args)]
pub struct GenerateArgs {
    /// Compare instead of writing: exit non-zero if any file would change.
    #[arg(long)]
    pub check: bool,
    /// The suite directory to write. Default: ./conformance, else the one in the
    /// source tree this binary was built from.
    #[arg(long, value_name = "DIR")]
    pub suite: Option<PathBuf>,
    /// The motion corpus for the corpus vectors. Default: ../shared/corpus from the
    /// repository root.
    #[arg(long, value_name = "DIR")]
    pub corpus: Option<PathBuf>,
}

#[derive(Args)]
pub struct DecodeArgs {
    pub input: PathBuf,
    pub output: PathBuf,
    /// Test only: behave like a decoder with this bug (the fuzzer's tests).
    #[arg(long, hide = true, value_enum)]
    pub simulate_bug: Option<crate::cmd_fuzz::SimulatedBug>,
}

pub fn run(a: ConformanceArgs) -> anyhow::Result<ExitCode> {
    match a.command {
        ConformanceCommand::Run(r) => run_suite(r),
        ConformanceCommand::Generate(g) => generate(g),
        ConformanceCommand::Decode(DecodeArgs { input, output, simulate_bug: Some(bug) }) => crate::cmd_fuzz::decode_with_bug(bug, &input, &output),
        ConformanceCommand::Decode(d) => decode_one(d),
        ConformanceCommand::Fuzz(f) => crate::cmd_fuzz::fuzz(f),
    }
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

pub(crate) fn default_suite() -> PathBuf {
    let here = PathBuf::from("conformance");
    if here.join("manifest.json").is_file() {
        return here;
    }
    // Outside the repository: the suite of the workspace this binary was built from.
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../conformance")
}

pub(crate) fn load_manifest(suite: &Path) -> anyhow::Result<Manifest> {
    let path = suite.join("manifest.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not a valid manifest", path.display()))
}

// ---------------------------------------------------------------------------------
// run

fn run_suite(a: RunArgs) -> anyhow::Result<ExitCode> {
    let suite = a.suite.clone().unwrap_or_else(default_suite);
    let manifest = load_manifest(&suite)?;
    let template = a.decoder.as_deref().map(split_command).transpose()?;
    if let Some(t) = &template {
        if !t.iter().any(|s| s.contains("{in}")) || !t.iter().any(|s| s.contains("{out}")) {
            bail!("--decoder must contain both {{in}} and {{out}}");
        }
    }
    let scratch = tempfile::tempdir().context("cannot create a scratch directory")?;
    let mut results = Vec::new();
    let mut skipped = 0;
    for e in manifest.vectors.iter().filter(|e| a.filter.as_deref().is_none_or(|f| e.name.contains(f))) {
        if a.skip_compact && e.is_compact() {
            skipped += 1;
            continue;
        }
        results.push(run_one(&suite, e, template.as_deref(), scratch.path(), Duration::from_secs(a.timeout)));
    }
    let decoder = a.decoder.clone().unwrap_or_else(|| format!("reference (sibap {}, in process)", env!("CARGO_PKG_VERSION")));
    let report = RunReport::new(decoder, manifest.suite_version, results).with_skipped(skipped);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_table(&report);
    }
    Ok(if report.failed == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// Read a suite file and check it against its manifest hash.
fn read_checked(suite: &Path, rel: &str, sha: &str) -> Result<Vec<u8>, String> {
    let path = suite.join(rel);
    let bytes = std::fs::read(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    if sha256_hex(&bytes) != sha {
        return Err(format!("{rel} does not match the SHA-256 in the manifest (the suite is damaged or was edited)"));
    }
    Ok(bytes)
}

fn run_one(suite: &Path, e: &Entry, template: Option<&[String]>, scratch: &Path, timeout: Duration) -> CaseResult {
    let broken = |detail: String| CaseResult { name: e.name.clone(), class: e.class, expected: e.expected_summary(), got: "-".into(), pass: false, detail };
    let bytes = match read_checked(suite, &e.file, &e.sha256) {
        Ok(b) => b,
        Err(m) => return broken(m),
    };
    let (expected, skel_ignored) = match &e.expect {
        ExpectEntry::Decode { output, output_sha256, .. } => match read_checked(suite, output, output_sha256) {
            Ok(b) => (Some(b), None),
            Err(m) => return broken(m),
        },
        ExpectEntry::Reject { skel_ignored_output: Some(o), skel_ignored_sha256: Some(s), .. } => match read_checked(suite, o, s) {
            Ok(b) => (None, Some(b)),
            Err(m) => return broken(m),
        },
        ExpectEntry::Reject { .. } => (None, None),
    };
    let outcome = match template {
        None => conf::reference_outcome(&bytes),
        Some(t) => run_external(t, &suite.join(&e.file), scratch, timeout),
    };
    conf::judge(e, expected.as_deref(), skel_ignored.as_deref(), &outcome)
}

/// Split a command line into words: whitespace separates, '...' and "..." quote,
/// backslash escapes the next character (outside single quotes).
pub(crate) fn split_command(s: &str) -> anyhow::Result<Vec<String>> {
    let (mut words, mut cur, mut in_word) = (Vec::new(), String::new(), false);
    let mut chars = s.chars();
    while let Some(c) = chars.next() {
        match c {
            '\'' => {
                in_word = true;
                loop {
                    match chars.next() {
                        Some('\'') => break,
                        Some(c) => cur.push(c),
                        None => bail!("unterminated ' in --decoder"),
                    }
                }
            }
            '"' => {
                in_word = true;
                loop {
                    match chars.next() {
                        Some('"') => break,
                        Some('\\') => cur.push(chars.next().unwrap_or('\\')),
                        Some(c) => cur.push(c),
                        None => bail!("unterminated \" in --decoder"),
                    }
                }
            }
            '\\' => {
                in_word = true;
                cur.push(chars.next().unwrap_or('\\'));
            }
            c if c.is_whitespace() => {
                if in_word {
                    words.push(std::mem::take(&mut cur));
                    in_word = false;
                }
            }
            c => {
                in_word = true;
                cur.push(c);
            }
        }
    }
    if in_word {
        words.push(cur);
    }
    if words.is_empty() {
        bail!("--decoder is empty");
    }
    Ok(words)
}

pub(crate) fn run_external(template: &[String], input: &Path, scratch: &Path, timeout: Duration) -> Outcome {
    let out = scratch.join("out.f32");
    let _ = std::fs::remove_file(&out);
    let subst = |s: &String| s.replace("{in}", &input.to_string_lossy()).replace("{out}", &out.to_string_lossy());
    let argv: Vec<String> = template.iter().map(subst).collect();
    let mut child = match Command::new(&argv[0]).args(&argv[1..]).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn() {
        Ok(c) => c,
        Err(e) => return Outcome::Broken(format!("cannot start {:?}: {e}", argv[0])),
    };
    let reader = |mut pipe: Box<dyn std::io::Read + Send>| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            let _ = pipe.read_to_end(&mut buf);
            buf
        })
    };
    let so = reader(Box::new(child.stdout.take().expect("piped")));
    let se = reader(Box::new(child.stderr.take().expect("piped")));
    let start = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break s,
            Ok(None) if start.elapsed() > timeout => {
                let _ = child.kill();
                let _ = child.wait();
                return Outcome::Broken(format!("timed out after {} s", timeout.as_secs()));
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(2)),
            Err(e) => return Outcome::Broken(format!("cannot wait for the decoder: {e}")),
        }
    };
    let text = format!("{}\n{}", String::from_utf8_lossy(&so.join().unwrap_or_default()), String::from_utf8_lossy(&se.join().unwrap_or_default()));
    match status.code() {
        Some(0) => match std::fs::read(&out) {
            Ok(b) => Outcome::Output(b),
            Err(_) => Outcome::Broken("exited 0 but wrote no {out} file".into()),
        },
        Some(code) => {
            let found = conf::find_error_code(&text);
            let first_line = text.lines().map(str::trim).find(|l| !l.is_empty()).unwrap_or("").to_string();
            Outcome::Rejected {
                code: found.map(|f| f.0),
                offset: found.and_then(|f| f.1),
                message: format!("exit status {code}: {first_line}"),
                frames_output: None,
            }
        }
        None => Outcome::Broken(format!("killed by a signal ({status})")),
    }
}

fn print_table(r: &RunReport) {
    let w = r.results.iter().map(|c| c.name.len()).max().unwrap_or(6).max(6);
    println!("{:<6}  {:<w$}  {:<7}  {:<26}  GOT", "RESULT", "VECTOR", "CLASS", "EXPECTED");
    for c in &r.results {
        let class = match c.class {
            conf::Class::Valid => "valid",
            conf::Class::Invalid => "invalid",
        };
        println!("{:<6}  {:<w$}  {:<7}  {:<26}  {}", if c.pass { "pass" } else { "FAIL" }, c.name, class, c.expected, c.got);
        if !c.detail.is_empty() && !c.pass {
            println!("{:<6}  {:<w$}  -> {}", "", "", c.detail);
        }
    }
    println!();
    println!("decoder: {}", r.decoder);
    println!("{} vectors: {} passed, {} failed", r.total, r.passed, r.failed);
    if r.skipped > 0 {
        println!("{} compact vectors skipped (--skip-compact)", r.skipped);
    }
    let notes = r.results.iter().filter(|c| c.pass && !c.detail.is_empty()).count();
    if notes > 0 {
        println!("{notes} passed with a note (see --json)");
    }
    if r.failed > 0 {
        let names: Vec<&str> = r.results.iter().filter(|c| !c.pass).map(|c| c.name.as_str()).collect();
        println!("FAILED: {}", names.join(", "));
    }
}

// ---------------------------------------------------------------------------------
// decode (the reference adapter)

fn decode_one(a: DecodeArgs) -> anyhow::Result<ExitCode> {
    let bytes = std::fs::read(&a.input).with_context(|| format!("cannot read {}", a.input.display()))?;
    // A reader of both containers: a file that begins with the compact magic is a
    // compact file (SIB 1.5), anything else SIB 1.x.
    let decoded =
        if sibap::compact::is_compact(&bytes) { sibap::compact::decode(&bytes, Default::default()) } else { sibap::decode(&bytes, Default::default()) };
    match decoded {
        Ok(d) => {
            std::fs::write(&a.output, conf::f32_bytes(&d.frames)).with_context(|| format!("cannot write {}", a.output.display()))?;
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            eprintln!("{e}");
            Ok(ExitCode::from(1))
        }
    }
}

// ---------------------------------------------------------------------------------
// generate (the generator crate's `generate`, shared with the `sibap-vectors` binary)

fn generate(a: GenerateArgs) -> anyhow::Result<ExitCode> {
    let suite = a.suite.clone().unwrap_or_else(vectors::generate::default_suite);
    let corpus = a.corpus.clone().unwrap_or_else(|| vectors::generate::default_corpus(&suite));
    let ok = vectors::generate::run(&vectors::generate::Options { suite, corpus, check: a.check }).map_err(anyhow::Error::msg)?;
    Ok(if ok { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
