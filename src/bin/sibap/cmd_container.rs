//! `sibap` subcommands (being written).
use std::process::ExitCode;
#[derive(clap::Args)] pub struct DecodeArgs {}
pub fn decode(_a: DecodeArgs) -> anyhow::Result<ExitCode> { anyhow::bail!("not yet implemented") }
#[derive(clap::Args)] pub struct InspectArgs {}
pub fn inspect(_a: InspectArgs) -> anyhow::Result<ExitCode> { anyhow::bail!("not yet implemented") }
