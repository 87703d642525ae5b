//! `sibap validate` (being written).
use std::process::ExitCode;
#[derive(clap::Args)] pub struct ValidateArgs {}
pub fn validate(_a: ValidateArgs) -> anyhow::Result<ExitCode> { anyhow::bail!("not yet implemented") }
