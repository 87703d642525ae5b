//! `sibap` subcommands (being written).
use std::process::ExitCode;
#[derive(clap::Args)] pub struct DemoArgs {}
pub fn demo(_a: DemoArgs) -> anyhow::Result<ExitCode> { anyhow::bail!("not yet implemented") }
#[derive(clap::Args)] pub struct EncodeArgs {}
pub fn encode(_a: EncodeArgs) -> anyhow::Result<ExitCode> { anyhow::bail!("not yet implemented") }
