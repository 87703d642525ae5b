//! `sibap validate FILE [--json]`: check a SIB file from any encoder against every
//! rule of the spec, with warnings and infos (see `sibap::validator`); a compact file
//! (spec 14) through its expansion, its offsets mapped back (the validator does both).

use anyhow::Context as _;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct ValidateArgs {
    /// The SIB or compact file to check.
    pub file: PathBuf,
    /// Print the report as JSON (an object with `valid`, counts and `issues`; for a
    /// compact file also `container: "compact"` and `expansion_bytes`).
    #[arg(long)]
    pub json: bool,
}

/// Exit status 0 when the file has no error-severity issue, 1 otherwise.
pub fn validate(a: ValidateArgs) -> anyhow::Result<ExitCode> {
    let bytes = std::fs::read(&a.file).with_context(|| format!("cannot read {}", a.file.display()))?;
    let report = sibap::validator::validate(&bytes);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.to_text(&a.file.display().to_string()));
    }
    Ok(if report.valid { ExitCode::SUCCESS } else { ExitCode::from(1) })
}
