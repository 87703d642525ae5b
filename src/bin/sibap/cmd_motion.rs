//! `sibap info` and `sibap convert` (being written).
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct InfoArgs {
    pub motion: std::path::PathBuf,
}
#[derive(clap::Args)]
pub struct ConvertArgs {
    pub input: std::path::PathBuf,
    pub output: std::path::PathBuf,
}
pub fn info(_a: InfoArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not yet implemented")
}
pub fn convert(_a: ConvertArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not yet implemented")
}
