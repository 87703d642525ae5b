//! `sibap decode` and `sibap inspect`, of SIB files and of compact files (spec 14,
//! told apart by their first four bytes: `sibap::compact::is_compact`).

use anyhow::{bail, Context};
use sibap::skel::dof_names_from_skeleton;
use sibap::{inspect::inspect as describe, DecoderOptions, Event, Limits, Recovery};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

/// Exit status of `sibap decode --recover` when frames were lost (and `--allow-loss`
/// was not given): the output is written, but it is not the whole motion.
pub const EXIT_FRAMES_LOST: u8 = 3;

#[derive(clap::Args)]
#[command(after_help = "Lost frames (--recover): every frame that cannot be reconstructed is written as a copy of the \
last frame reconstructed before it (frame 0, the initial pose, at worst), so the output always has the file's n rows. \
The lost ranges are printed to stderr, one line each (`lost frames A..B (C frames)`, B exclusive), and the exit \
status is 3 unless --allow-loss is given. A truncated file, or one whose chunk framing is damaged, yields its intact \
leading segments; the rest of its frames are lost.")]
pub struct DecodeArgs {
    /// The SIB or compact file to decode.
    pub file: PathBuf,
    /// Output: `.csv` (header row of DOF names), `.f32` (raw little-endian frames), or
    /// a motion file: `.bvh`, `.amc` (writing the `.asf` beside it) or `.bap`.
    #[arg(short, long)]
    pub output: PathBuf,
    /// For a motion-file output from a SIB file without a `skel` chunk: the file to
    /// take the skeleton from (.asf, or a .bvh / .amc motion).
    #[arg(long, value_name = "FILE")]
    pub skeleton: Option<PathBuf>,
    /// Replace the output if it exists.
    #[arg(long)]
    pub force: bool,
    /// After a damaged segment, resume at the next anchored segment instead of
    /// failing, and keep the intact leading segments of a truncated file. Lost frames
    /// repeat the last good pose; their ranges go to stderr and the exit status is 3.
    #[arg(long)]
    pub recover: bool,
    /// With --recover: exit 0 even when frames were lost (the ranges are still printed).
    #[arg(long, requires = "recover")]
    pub allow_loss: bool,
}

#[derive(clap::Args)]
pub struct InspectArgs {
    /// The SIB or compact file to describe (a compact file: its expansion, the SIB
    /// file it stands for).
    pub file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

fn read(path: &PathBuf) -> anyhow::Result<Vec<u8>> {
    std::fs::read(path).with_context(|| format!("cannot read {} (check the path)", path.display()))
}

pub fn decode(a: DecodeArgs) -> anyhow::Result<ExitCode> {
    if sibap_motion::Format::from_path(&a.output).is_some() {
        return crate::cmd_motion::decode_to_motion_file(&a.file, &a.output, a.skeleton.as_deref(), a.force, a.recover);
    }
    let ext = a.output.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext != "csv" && ext != "f32" {
        bail!("output {} must end in .csv or .f32, or be a motion file: .bvh, .amc, .bap", a.output.display());
    }
    if a.skeleton.is_some() {
        bail!("--skeleton is for motion-file outputs (.bvh, .amc, .bap)");
    }
    let bytes = read(&a.file)?;
    let recovery = if a.recover { Recovery::Salvage } else { Recovery::Strict };
    let opts = DecoderOptions::default().with_limits(Limits::default()).with_recovery(recovery);
    // Frames go from the streaming decoder to the output as they are reconstructed:
    // memory is the input, the decoder's bound (spec 7.2) and one frame, not the
    // decoded matrix and its text.
    let mut outcome: Option<Streamed> = None;
    let mut failure: Option<sibap::SibError> = None;
    let written = sibap_motion::write_atomic_with(&a.output, a.force, |w| {
        let mut out = FrameWriter::new(w, ext == "csv");
        match stream_frames(&bytes, opts, &mut out) {
            Ok(s) => {
                outcome = Some(s);
                Ok(())
            }
            Err(Abort::Io(e)) => Err(e),
            Err(Abort::File(e)) => {
                failure = Some(e);
                Err(std::io::Error::other("decoding failed"))
            }
        }
    });
    if let Some(e) = failure {
        bail!("{}: {e} (run `sibap validate` for a full report)", a.file.display());
    }
    written.map_err(|e| anyhow::anyhow!("{e} (pass --force to replace it)"))?;
    let d = outcome.expect("a written output has an outcome");
    let m = d.header.source_dofs as usize;
    eprintln!("decoded {} frames x {m} DOFs to {}", d.header.frame_count, a.output.display());
    if let Some(e) = &d.stopped_by {
        eprintln!("sibap: decoding stopped early: {e}");
    }
    for r in &d.lost {
        eprintln!("sibap: lost frames {}..{} ({} frames, written as copies of frame {})", r.start, r.end, r.end - r.start, r.start.saturating_sub(1));
    }
    if d.lost.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        let lost: u64 = d.lost.iter().map(|r| (r.end - r.start) as u64).sum();
        let total = d.header.frame_count;
        if a.allow_loss {
            eprintln!("sibap: {lost} of {total} frames lost (allowed by --allow-loss)");
            Ok(ExitCode::SUCCESS)
        } else {
            eprintln!("sibap: {lost} of {total} frames lost; exit status {EXIT_FRAMES_LOST} (pass --allow-loss to accept the loss)");
            Ok(ExitCode::from(EXIT_FRAMES_LOST))
        }
    }
}

/// What a streamed decode found: as [`sibap::Decoded`] without the frames.
struct Streamed {
    header: sibap::FileHeader,
    lost: Vec<std::ops::Range<u32>>,
    stopped_by: Option<sibap::SibError>,
}

enum Abort {
    File(sibap::SibError),
    Io(std::io::Error),
}

/// Writes frames as `.f32` (little-endian binary32) or `.csv` (a header row of DOF
/// names, then one row per frame, each value the shortest text that reads back to the
/// same f32).
struct FrameWriter<'w> {
    w: &'w mut dyn std::io::Write,
    csv: bool,
    line: String,
}

impl<'w> FrameWriter<'w> {
    fn new(w: &'w mut dyn std::io::Write, csv: bool) -> Self {
        FrameWriter { w, csv, line: String::new() }
    }
    fn names(&mut self, header: &sibap::FileHeader, skeleton: Option<&sibap::Skeleton>) -> std::io::Result<()> {
        if !self.csv {
            return Ok(());
        }
        let m = header.source_dofs as usize;
        let skel_names = skeleton.map(|s| dof_names_from_skeleton(s, m)).unwrap_or_else(|| vec![None; m]);
        let names: Vec<String> = (0..m).map(|k| skel_names[k].clone().unwrap_or_else(|| header.default_dof_name(k))).collect();
        let mut s = names.iter().map(|n| csv_field(n)).collect::<Vec<_>>().join(",");
        s.push('\n');
        self.w.write_all(s.as_bytes())
    }
    fn frame(&mut self, values: &[f32]) -> std::io::Result<()> {
        if !self.csv {
            for v in values {
                self.w.write_all(&v.to_le_bytes())?;
            }
            return Ok(());
        }
        self.line.clear();
        for (k, v) in values.iter().enumerate() {
            if k > 0 {
                self.line.push(',');
            }
            let _ = write!(self.line, "{v}");
        }
        self.line.push('\n');
        self.w.write_all(self.line.as_bytes())
    }
}

/// Decode `bytes` (a SIB or compact file) frame by frame into `out`. Lost frames (recovery) are written as
/// copies of the last frame reconstructed before them; with [`Recovery::Salvage`] an
/// error after `HEAD` ends the decode there and the rest of the frames are lost, as
/// [`sibap::decode`] does.
fn stream_frames(bytes: &[u8], opts: DecoderOptions, out: &mut FrameWriter<'_>) -> Result<Streamed, Abort> {
    let mut header: Option<sibap::FileHeader> = None;
    // The CSV header row needs the skeleton's DOF names, and `skel` comes after
    // frame 0: frame 0 waits until the next event shows whether there is one.
    let mut first: Option<Vec<f32>> = None;
    let mut last: Vec<f32> = Vec::new();
    let mut frames = 0u32;
    let mut lost: Vec<std::ops::Range<u32>> = Vec::new();
    let mut io: Option<std::io::Error> = None;
    let result = crate::cmd_repack::decode_events_any(bytes, opts, &mut |ev| {
        if io.is_some() {
            return;
        }
        let r = (|| -> std::io::Result<()> {
            match ev {
                Event::Header(h) => header = Some(h.clone()),
                Event::Frame { index: 0, values } => first = Some(values.to_vec()),
                Event::Skeleton(s, _) => {
                    out.names(header.as_ref().expect("HEAD comes first"), Some(s))?;
                    flush_first(out, &mut first, &mut last, &mut frames, None)?;
                }
                Event::Frame { values, .. } => {
                    flush_first(out, &mut first, &mut last, &mut frames, header.as_ref())?;
                    out.frame(values)?;
                    last.clear();
                    last.extend_from_slice(values);
                    frames += 1;
                }
                Event::Lost { first_frame, count } => {
                    flush_first(out, &mut first, &mut last, &mut frames, header.as_ref())?;
                    match lost.last_mut() {
                        Some(r) if r.end == first_frame => r.end += count,
                        _ => lost.push(first_frame..first_frame + count),
                    }
                    for _ in 0..count {
                        out.frame(&last)?;
                    }
                    frames += count;
                }
                _ => flush_first(out, &mut first, &mut last, &mut frames, header.as_ref())?,
            }
            Ok(())
        })();
        if let Err(e) = r {
            io = Some(e);
        }
    });
    if let Some(e) = io {
        return Err(Abort::Io(e));
    }
    let header = match (result, header) {
        (Ok(()), Some(h)) => h,
        (Err(e), Some(h)) if opts.recovery == Recovery::Salvage => {
            flush_first(out, &mut first, &mut last, &mut frames, Some(&h)).map_err(Abort::Io)?;
            match lost.last_mut() {
                _ if frames >= h.frame_count => {}
                Some(r) if r.end == frames => r.end = h.frame_count,
                _ => lost.push(frames..h.frame_count),
            }
            for _ in frames..h.frame_count {
                out.frame(&last).map_err(Abort::Io)?;
            }
            return Ok(Streamed { header: h, lost, stopped_by: Some(e) });
        }
        (Err(e), _) => return Err(Abort::File(e)),
        (Ok(()), None) => unreachable!("DONE is read only after HEAD"),
    };
    Ok(Streamed { header, lost, stopped_by: None })
}

/// Write the held frame 0 (after the CSV header row, when `names_of` says that row
/// is still to be written: no `skel` chunk came).
fn flush_first(
    out: &mut FrameWriter<'_>,
    first: &mut Option<Vec<f32>>,
    last: &mut Vec<f32>,
    frames: &mut u32,
    names_of: Option<&sibap::FileHeader>,
) -> std::io::Result<()> {
    if let Some(f) = first.take() {
        if let Some(h) = names_of {
            out.names(h, None)?;
        }
        out.frame(&f)?;
        *last = f;
        *frames = 1;
    }
    Ok(())
}

/// One CSV field per RFC 4180: a field holding a comma, a double quote, CR or LF is
/// enclosed in double quotes, with every inner double quote doubled; others as they are.
fn csv_field(field: &str) -> std::borrow::Cow<'_, str> {
    if field.contains([',', '"', '\r', '\n']) {
        std::borrow::Cow::Owned(format!("\"{}\"", field.replace('"', "\"\"")))
    } else {
        std::borrow::Cow::Borrowed(field)
    }
}

pub fn inspect(a: InspectArgs) -> anyhow::Result<ExitCode> {
    let bytes = read(&a.file)?;
    // A compact file is described through its expansion, or by the error that stops
    // it expanding, at its compact offset (`Inspection::compact`).
    let r = describe(&bytes);
    let compact = r.compact.as_ref().map(|c| c.expansion_bytes);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!("{}: {} bytes", a.file.display(), bytes.len());
        match compact {
            Some(Some(n)) => println!(
                "container: compact (SIB 1.5), {} bytes; its expansion, a SIB file of {n} bytes, is described below (chunk and segment offsets are the expansion's)",
                bytes.len()
            ),
            Some(None) => println!("container: compact (SIB 1.5), {} bytes; it does not expand (the error's offset is the compact file's)", bytes.len()),
            None => {}
        }
        if let Some(h) = &r.header {
            println!(
                "SIB {} profile {:?}, {} frames at {} fps ({:.3} s), {} source DOFs, {} coded, FDF {}, b = {} ({} byte indices), n_d = {}, {} segments",
                h.version,
                h.profile,
                h.frame_count,
                h.frame_rate,
                h.duration_seconds,
                h.source_dofs,
                h.coded_dofs,
                h.fdf,
                h.index_bits,
                h.index_bytes,
                h.segment_frames,
                h.segment_count
            );
            if !h.uncoded_dofs.is_empty() {
                println!("uncoded DOFs (constant): {:?}", h.uncoded_dofs);
            }
            if let Some(p) = h.initial_values_stored {
                println!("masked initial pose (SIB 1.2): {p} of {} initial values stored, the others +0.0", h.source_dofs);
            }
            if h.columns_sorted {
                println!("sorted columns (SIB 1.3): no column_order stored, the coded DOFs in increasing order");
            }
        }
        if let Some(s) = &r.skeleton {
            println!("skeleton: {:?}, {} joints, cm per unit {:?}, {}", s.convention, s.joints, s.cm_per_unit, if s.degrees { "degrees" } else { "radians" });
            for j in &s.joint_list {
                println!("  {j}");
            }
        }
        // (A compact file that does not expand has no chunks to list.)
        if compact != Some(None) {
            println!("chunks:");
        }
        for c in &r.chunks {
            println!("  {:>8}  {}  {:>8} bytes{}", c.offset, c.chunk_type, c.length, if c.crc_ok { "" } else { "  CRC MISMATCH" });
        }
        if !r.segments.is_empty() {
            println!(
                "segments:\n  {:>4} {:>8} {:>7} {:>5} {:>6} {:>6} {:>6} {:>9} {:>9}",
                "#", "offset", "first", "rows", "mode", "anchor", "table", "payload", "dropped"
            );
            for s in &r.segments {
                println!(
                    "  {:>4} {:>8} {:>7} {:>5} {:>6} {:>6} {:>6} {:>9} {:>9}",
                    s.index,
                    s.offset,
                    s.first_frame,
                    s.rows,
                    s.mode.name(),
                    if s.anchored { "yes" } else { "-" },
                    s.table_len,
                    s.payload_bytes,
                    s.values_dropped
                );
            }
        }
        if let Some(e) = &r.error {
            println!("error: {e}");
        }
    }
    Ok(if r.error.is_some() { ExitCode::from(1) } else { ExitCode::SUCCESS })
}
