//! `sibap`: the SIB command line tool. One module per group of subcommands; each
//! returns `Ok(ExitCode)` or an error printed as one line.

mod cmd_check;
mod cmd_compare;
mod cmd_conformance;
mod cmd_container;
mod cmd_encode;
mod cmd_fuzz;
mod cmd_motion;
mod cmd_repack;
mod cmd_validate;
mod cmd_view;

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
    /// Encode a built-in motion, decode it and print the report, with SIB 1.0 (the
    /// paper's format) and the default SIB 1.1 side by side: size, DEF, max error,
    /// decode cost (no input needed).
    Demo(cmd_encode::DemoArgs),
    /// Encode a motion file (or every motion in a directory) into SIB. Default: SIB 1.1
    /// predictive, largest joint error at most 0.25 cm; --v1 for the paper's SIB 1.0.
    Encode(cmd_encode::EncodeArgs),
    /// Decode a SIB or compact file to CSV (header row of DOF names), raw little-endian f32, or a
    /// motion file (.bvh, .amc + .asf, .bap) with the file's skeleton.
    Decode(cmd_container::DecodeArgs),
    /// Show a SIB file's header, skeleton and segments (a compact file's: its
    /// expansion's).
    Inspect(cmd_container::InspectArgs),
    /// Check a SIB or compact file against every rule of the spec.
    Validate(cmd_validate::ValidateArgs),
    /// Summarise a motion file (joints, DOFs, frames, fps, duration, units).
    Info(cmd_motion::InfoArgs),
    /// Convert between ASF/AMC, BVH, BAP text and SIB (chosen by extension).
    Convert(cmd_motion::ConvertArgs),
    /// Run the conformance suite against a decoder.
    Conformance(cmd_conformance::ConformanceArgs),
    /// Write a self-contained HTML page that plays an original motion against its SIB
    /// file, decoded in the page (no network needed).
    View(cmd_view::ViewArgs),
    /// Compare SIB with the MPEG-4-style baseline and zstd on motion files.
    Compare(cmd_compare::CompareArgs),
    /// Convert a file between the SIB and compact containers (spec 14), every frame
    /// kept bit for bit, without decoding to motion.
    Repack(cmd_repack::RepackArgs),
    /// Check an encoder's SIB file against the motion it encodes: validity, DEF,
    /// maximum and per-joint error in real units, and an optional bound.
    Check(cmd_check::CheckArgs),
}

/// End quietly, as other Unix tools do, when stdout is a pipe whose reader has gone
/// (`sibap inspect f.sib | head`). Rust starts programs with SIGPIPE ignored, which
/// turns the next `println!` into a panic and a backtrace. Output files are written
/// to a temporary file and renamed into place, so the signal never leaves one half
/// written.
#[cfg(unix)]
fn restore_default_sigpipe() {
    // SAFETY: called first in `main`, before any thread exists; SIG_DFL is a valid
    // disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    #[cfg(unix)]
    restore_default_sigpipe();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo(a) => cmd_encode::demo(a),
        Command::Encode(a) => cmd_encode::encode(a),
        Command::Decode(a) => cmd_container::decode(a),
        Command::Inspect(a) => cmd_container::inspect(a),
        Command::Validate(a) => cmd_validate::validate(a),
        Command::Info(a) => cmd_motion::info(a),
        Command::Convert(a) => cmd_motion::convert(a),
        Command::Conformance(a) => cmd_conformance::run(a),
        Command::Compare(a) => cmd_compare::compare(a),
        Command::View(a) => cmd_view::view(a),
        Command::Check(a) => cmd_check::check(a),
        Command::Repack(a) => cmd_repack::repack(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("sibap: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
