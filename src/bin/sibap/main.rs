//! `sibap`: the SIB command line tool. One module per group of subcommands.

mod cmd_motion;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "sibap", version, about = "SIB skeletal-animation container: encode, decode, inspect, validate")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Summarise a motion file (joints, DOFs, frames, fps, duration, units).
    Info(cmd_motion::InfoArgs),
    /// Convert a motion between ASF/AMC, BVH and BAP text (chosen by extension).
    Convert(cmd_motion::ConvertArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info(a) => cmd_motion::info(a),
        Command::Convert(a) => cmd_motion::convert(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("sibap: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
