//! `sibap repack INPUT -o OUTPUT [--to compact|sib]`: a file from one container to
//! the other (SIB 1.x and the compact container of spec 14, SIB 1.5) without decoding
//! to motion, every frame kept bit for bit. Also what the other commands share to read
//! compact files: the dispatch on the magic (spec 14.1), push decoding (`sibap::decode_any` and
//! `sibap::validator::validate` read both containers).

use anyhow::{bail, Context as _};
use sha2::{Digest as _, Sha256};
use sibap::compact::{self, Streams, Written};
use sibap::{DecoderOptions, Event, Limits, SibError, SibFile, StreamDecoder};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The two containers.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Container {
    /// SIB 1.x (chunks, spec 3-8).
    Sib,
    /// The compact container (spec 14, SIB 1.5).
    Compact,
}

impl Container {
    /// The container of `bytes`: compact when they begin with its magic, else SIB 1.x.
    pub fn of(bytes: &[u8]) -> Container {
        if compact::is_compact(bytes) {
            Container::Compact
        } else {
            Container::Sib
        }
    }
    fn name(self) -> &'static str {
        match self {
            Container::Sib => "SIB",
            Container::Compact => "compact",
        }
    }
    /// The value of `--to` that names it.
    fn flag(self) -> &'static str {
        match self {
            Container::Sib => "sib",
            Container::Compact => "compact",
        }
    }
    fn other(self) -> Container {
        match self {
            Container::Sib => Container::Compact,
            Container::Compact => Container::Sib,
        }
    }
}

/// Push the events of a SIB or compact file to `sink` (the offsets in events are the
/// expansion's for a compact file; errors are at the file's offsets).
pub fn decode_events_any(bytes: &[u8], opts: DecoderOptions, sink: &mut dyn FnMut(Event<'_>)) -> Result<(), SibError> {
    match Container::of(bytes) {
        Container::Compact => compact::decode_events(bytes, opts, sink),
        Container::Sib => {
            let mut dec = StreamDecoder::new(opts);
            dec.feed(bytes, sink)?;
            dec.finish()
        }
    }
}

/// The compact file of a SIB file (its `skel` and ancillary chunks dropped, each
/// predictive segment in the smaller of modes 2 and 3: the same frames).
pub fn compact_of(sib: &[u8], limits: &Limits) -> Result<Written, SibError> {
    compact::write(&SibFile::read(sib, limits)?, Streams::Smallest)
}

/// SHA-256 of the frames a file decodes to (their f32 bits, little-endian, frame by
/// frame), without holding them.
pub fn frames_digest(bytes: &[u8], limits: &Limits) -> Result<[u8; 32], SibError> {
    let mut h = Sha256::new();
    let mut scratch = Vec::new();
    decode_events_any(bytes, DecoderOptions::default().with_limits(*limits), &mut |ev| {
        if let Event::Frame { values, .. } = ev {
            scratch.clear();
            scratch.extend(values.iter().flat_map(|v| v.to_bits().to_le_bytes()));
            h.update(&scratch);
        }
    })?;
    Ok(h.finalize().into())
}

#[derive(clap::Args)]
pub struct RepackArgs {
    /// The file to convert: SIB 1.x or compact (told apart by their first four bytes).
    pub input: PathBuf,
    /// The file to write (.sib, or no extension). Its directory must exist.
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// The container to write; default: the other one than the input's.
    #[arg(long, value_enum, value_name = "CONTAINER")]
    pub to: Option<Container>,
    /// Replace the output if it exists.
    #[arg(long)]
    pub force: bool,
}

pub fn repack(a: RepackArgs) -> anyhow::Result<ExitCode> {
    let input = a.input.display();
    let bytes = std::fs::read(&a.input).with_context(|| format!("cannot read {input} (check the path)"))?;
    check_output(&a.input, &a.output, a.force)?;
    let from = Container::of(&bytes);
    let to = a.to.unwrap_or(from.other());
    if to == from {
        bail!("{input}: is already a {} file; repack converts between the containers (--to {}, or leave --to out)", from.name(), from.other().flag());
    }
    let limits = Limits::default();
    let (out, dropped, prefix) = match to {
        Container::Compact => {
            let w = compact_of(&bytes, &limits).map_err(|e| anyhow::anyhow!("{input}: {e} (run `sibap validate {input}` for a full report)"))?;
            // The writer keeps every residual; check it before anything is written.
            match (frames_digest(&bytes, &limits), frames_digest(&w.bytes, &limits)) {
                (Ok(x), Ok(y)) if x == y => {}
                (Err(e), _) => bail!("{input}: {e} (run `sibap validate {input}` for a full report)"),
                (_, Err(e)) => bail!("internal error: the compact file of {input} does not decode ({e}); please report it"),
                _ => bail!("internal error: the compact file of {input} decodes to other frames; please report it"),
            }
            (w.bytes, w.dropped_chunks, w.prefix_segments)
        }
        Container::Sib => {
            let exp = compact::expand(&bytes, &limits).map_err(|e| anyhow::anyhow!("{input}: {e} (run `sibap validate {input}` for a full report)"))?;
            (exp, 0, 0)
        }
    };
    crate::cmd_encode::write_sib(&a.output, &out, a.force)?;
    let chunks = if dropped == 1 { "chunk" } else { "chunks" };
    let why = if to == Container::Compact { " (skel and ancillary chunks: a compact file keeps none; they change no frame)" } else { "" };
    let mode3 = if prefix > 0 { format!(", {prefix} predictive segments in mode 3 (the smaller coding, the same frames)") } else { String::new() };
    println!(
        "{input} ({}, {} bytes) -> {} ({}, {} bytes, {:.3}x): {dropped} {chunks} dropped{why}{mode3}",
        from.name(),
        bytes.len(),
        a.output.display(),
        to.name(),
        out.len(),
        out.len() as f64 / bytes.len().max(1) as f64
    );
    Ok(ExitCode::SUCCESS)
}

/// The output rules of the other commands: a `.sib` name (or none) in a directory that
/// exists, not the input, not replaced unless `force`.
fn check_output(input: &Path, out: &Path, force: bool) -> anyhow::Result<()> {
    if out.is_dir() {
        bail!("{}: is a directory; give the output file name, e.g. -o out.sib", out.display());
    }
    match out.extension().and_then(|e| e.to_str()) {
        Some(e) if !e.eq_ignore_ascii_case("sib") => bail!("{}: repack writes SIB or compact files, not .{e}: name the output .sib", out.display()),
        _ => {}
    }
    crate::cmd_motion::check_output_dir(out)?;
    if crate::cmd_motion::same_file(input, out) {
        bail!("{}: is the input; choose another output name (--force never replaces the input)", out.display());
    }
    if out.exists() && !force {
        bail!("{}: already exists; refusing to overwrite it (pass --force to replace it)", out.display());
    }
    Ok(())
}
