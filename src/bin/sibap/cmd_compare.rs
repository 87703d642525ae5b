//! `sibap` subcommands (being written).
use std::process::ExitCode;
#[derive(clap::Args)] pub struct CompareArgs {}
pub fn compare(_a: CompareArgs) -> anyhow::Result<ExitCode> { anyhow::bail!("not yet implemented") }
