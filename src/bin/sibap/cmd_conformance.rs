//! `sibap` subcommands (being written).
use std::process::ExitCode;
#[derive(clap::Args)] pub struct ConformanceArgs {}
pub fn run(_a: ConformanceArgs) -> anyhow::Result<ExitCode> { anyhow::bail!("not yet implemented") }
