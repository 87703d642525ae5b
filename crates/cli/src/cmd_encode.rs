//! `sibap encode` (a motion file or a directory of them) and `sibap demo` (the built-in
//! motion: encode, decode with the reference decoder, measure, report).
//!
//! The default encoder is SIB 1.1 predictive with the bound
//! [`DEFAULT_MAX_ERROR_CM`] on the largest joint error; `--v1` (or any option only the
//! v1.0 encoder has: `--fdf`, `--k`, `--bits`, `--max-ratio`, `--paper`,
//! `--open-loop`, `--rqt`, `--exhaustive`) selects the SIB 1.0 encoder of the paper.

use anyhow::{bail, Context};
use indicatif::{ProgressBar, ProgressStyle};
use sibap as container;
use sibap_encoder::predictive::PredictiveOptions;
use sibap_encoder::{self as codec, EncodeOptions, Encoded, Goal, LoopMode, Portability, SearchMode, Settings, Variant};
use sibap_motion::metrics::{Reference, Space};
use sibap_motion::units::{self, Scale};
use sibap_motion::{self as motion, Format, FrameRate, Motion};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// The default bound of `sibap encode`: no joint of any frame more than this far (cm)
/// from where the original puts it. Sized for a human skeleton at 120 fps: about a
/// tenth of the marker-to-joint uncertainty of optical capture, invisible at any
/// viewing distance, and on the CMU corpus smaller than the v1.0 default's
/// worst-case error on every clip.
pub const DEFAULT_MAX_ERROR_CM: f64 = 0.25;

/// Help text shared by the encode options (kept beside the constant it names).
const MODE_HELP: &str = "Default: SIB 1.1 predictive, the smallest file whose largest joint error is at most 0.25 cm \
(--max-error-cm 0.25), sized for a human skeleton at 120 fps. --v1 or any v1.0-only option (--fdf, --k, --bits, \
--max-ratio, --paper, --open-loop, --rqt, --exhaustive) selects the SIB 1.0 encoder of the paper (default goal: eq. 10).

Errors: DEF is, in each frame, the sum over the joints of the distance between original and decoded joint position, \
averaged over frames; max error is the largest single joint distance. Both count the joints with distinct positions \
(no BVH End Site, no joint that sits on its parent such as CMU's LHipJoint) and are in cm when the scale is known: \
ASF :units, --cm-per-unit, or inferred for a BVH with CMU joint names (rest height x 5.644, 1, 2.54 or 100 cm per unit, \
the first that gives a 100-220 cm human; reported as INFERRED). Otherwise file units. See docs/error.md.";

/// The encoder's options (shared by `encode` and `demo`).
///
/// Errors are measured over *the joints with distinct positions* (BVH End Sites and
/// joints that sit on their parent, such as CMU's LHipJoint, are not measured). DEF
/// is the per-frame sum over those joints of the distance between original and
/// decoded position, averaged over frames (paper eqs. 8-9); the max error is the
/// largest single distance. Both are in cm when the scale is known (ASF :units,
/// --cm-per-unit, or inferred for CMU-style BVH), else in file units.
#[derive(clap::Args, Clone, Debug)]
#[command(after_help = MODE_HELP)]
pub struct CodecArgs {
    /// Coded columns stored as f32 (the paper's FDF); searched over 0..=m when
    /// omitted. v1.0 only.
    #[arg(long, value_name = "F")]
    pub fdf: Option<u16>,
    /// Frames per segment (n_d). v1.0: searched over 1..=min(65535, n-1) when
    /// omitted; SIB 1.1: 480 when omitted.
    #[arg(long, value_name = "N")]
    pub nd: Option<u16>,
    /// Index bits b (1..=16; default 8, as in the paper). v1.0 only.
    #[arg(long, value_name = "B")]
    pub bits: Option<u8>,
    /// Sparsing coefficient K (default 0.1). Paper criterion: normalised threshold
    /// K * level (eq. 2). Improved (default): joint-position tolerance in cm. 0
    /// disables sparsing. Unless K is given, error-bounded searches try a ladder of 6
    /// values ending in 0: around X / (points measured) for --max-def-cm X and X / 4
    /// for --max-error-cm X (improved), 0.4 to 0.05 (paper)
    #[arg(long, value_name = "K")]
    pub k: Option<f64>,
    /// Minimise T * DEF (eq. 10) with the size T at most f * 4mn (eq. 7). v1.0 only:
    /// its default goal, with f = 1, when no other goal and not both --fdf and --nd
    /// are given.
    #[arg(long, value_name = "f", conflicts_with_all = ["max_def_cm", "max_error_cm"])]
    pub max_ratio: Option<f64>,
    /// The smallest file with DEF at most X cm: DEF = the per-frame sum, over the
    /// joints with distinct positions, of the distance between original and decoded
    /// joint, averaged over frames (eqs. 8-9). Without a known scale: file units (no
    /// skeleton: degrees, angle space).
    #[arg(long, value_name = "X", conflicts_with = "max_error_cm")]
    pub max_def_cm: Option<f64>,
    /// The smallest file whose largest joint error (any joint with a distinct
    /// position, any frame) is at most X cm (units as for --max-def-cm). The default
    /// goal, X = 0.25.
    #[arg(long, value_name = "X")]
    pub max_error_cm: Option<f64>,
    /// The paper's choices: normalised sparsing criterion K * L_i, tables of bucket
    /// means without refits, only exactly constant DOFs static.
    #[arg(long)]
    pub paper: bool,
    /// Quantize the differences d directly, as the paper does (errors accumulate);
    /// default: closed loop, against the decoder's reconstructed pose.
    #[arg(long)]
    pub open_loop: bool,
    /// Put an anchor (the decoder's pose) on every N-th segment, for seeking and
    /// recovery.
    #[arg(long, value_name = "N")]
    pub anchor_every: Option<u32>,
    /// Resolution quantization term M of the bucketing (default: per segment, 7
    /// significant digits of the largest value).
    #[arg(long, value_name = "M")]
    pub rqt: Option<f64>,
    /// Measure every candidate instead of pruning (slow: minutes on a long clip; the
    /// reference the default search is checked against, within 1 % of eq. 10).
    #[arg(long)]
    pub exhaustive: bool,
    /// SIB 1.1 predictive segments (mode 2: weighted uniform quantization, static
    /// models, rANS), the default: much smaller at the same error, read by 1.1
    /// decoders only. Goal: --max-error-cm (default 0.25) or --max-def-cm; --nd sets
    /// the segment length (default 480).
    #[arg(long, conflicts_with_all = ["max_ratio", "fdf", "k", "paper", "open_loop", "exhaustive", "rqt", "bits", "v1"])]
    pub predictive: bool,
    /// Code the predictive residuals with SIB 1.4's prefix codes (mode 3) instead of
    /// rANS (mode 2): the same residuals and frames, a file about 7 % larger that
    /// decodes with several times fewer instructions; read by 1.4 decoders only.
    #[arg(long, conflicts_with_all = ["max_ratio", "fdf", "k", "paper", "open_loop", "exhaustive", "rqt", "bits", "v1"])]
    pub prefix_codes: bool,
    /// The SIB 1.0 encoder of the paper (index tables and sparsing, read by every SIB
    /// decoder), with its default goal eq. (10) unless a goal is given. Implied by any
    /// v1.0-only option.
    #[arg(long)]
    pub v1: bool,
    /// Write the file even if it goes past the default decoder limits of spec 8
    /// (more than 1024 joints or source DOFs, 2^24 frames, 1 GiB decoded, 16 MiB per
    /// segment). Decoders with the default limits reject such a file; each limit
    /// raised is named in a warning. The format's own bounds (names of at most 255
    /// bytes, 65535 joints) still hold.
    #[arg(long)]
    pub allow_nonportable: bool,
    /// Heap the encoder may use, e.g. 512M, 4G or a byte count (K, M, G, T are powers
    /// of 1024). A motion whose estimated need is larger is refused before any work.
    #[arg(long, value_name = "SIZE", default_value = "2G", value_parser = parse_size)]
    pub memory_budget: u64,
}

/// A byte count with an optional K, M, G or T suffix (powers of 1024; a trailing `B`
/// or `iB` is allowed): `--memory-budget`.
fn parse_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let lower = t.to_ascii_lowercase();
    let body = lower.strip_suffix("ib").or_else(|| lower.strip_suffix('b')).unwrap_or(&lower);
    let (digits, shift) = match body.chars().last() {
        Some('k') => (&body[..body.len() - 1], 10),
        Some('m') => (&body[..body.len() - 1], 20),
        Some('g') => (&body[..body.len() - 1], 30),
        Some('t') => (&body[..body.len() - 1], 40),
        _ => (body, 0),
    };
    let n: u64 = digits.trim().parse().map_err(|_| format!("`{s}` is not a size: give a byte count or a number with K, M, G or T, e.g. 512M or 4G"))?;
    n.checked_mul(1u64 << shift).filter(|&b| b > 0).ok_or_else(|| format!("`{s}`: the size must be at least 1 byte and at most 2^64 - 1"))
}

/// What to run: the v1 encoder's options, or the predictive encoder's.
pub struct Job {
    pub v1: EncodeOptions,
    pub predictive: Option<PredictiveOptions>,
}

impl Job {
    /// The bound the file must meet, and on what: `Some((X, "DEF" | "max error"))`.
    fn bound(&self) -> Option<(f64, &'static str)> {
        let goal = match &self.predictive {
            Some(p) => p.goal,
            None => self.v1.goal,
        };
        match goal {
            Some(Goal::MaxDefCm(x)) => Some((x, "DEF")),
            Some(Goal::MaxErrorCm(x)) => Some((x, "max error")),
            _ => None,
        }
    }
    fn format_name(&self) -> &'static str {
        if self.predictive.is_some() {
            "SIB 1.1 (predictive segments; needs a SIB 1.1 decoder, 1.2 or 1.3 where the header is compact)"
        } else {
            "SIB 1.0 (the paper's index tables and sparsing; every SIB decoder)"
        }
    }
    /// The format of one encoding: as [`Job::format_name`], but SIB 1.3 when the
    /// encoder sorted the columns (spec 4, R-HEAD-16) and SIB 1.2 when it only masked
    /// the initial pose (R-HEAD-15), which older decoders reject.
    fn format_of(&self, e: &Encoded) -> &'static str {
        // Only the predictive encoder uses them (the v1.0 one keeps SIB 1.0).
        let h = &e.file.header;
        match (h.columns_sorted, h.pose_masked) {
            (true, true) => "SIB 1.3 (predictive segments, sorted columns, masked initial pose; needs a SIB 1.3 decoder)",
            (true, false) => "SIB 1.3 (predictive segments, sorted columns; needs a SIB 1.3 decoder)",
            (false, true) => "SIB 1.2 (predictive segments, masked initial pose; needs a SIB 1.2 decoder)",
            (false, false) => self.format_name(),
        }
    }
}

impl CodecArgs {
    /// Whether the v1.0 encoder was asked for (`--v1` or an option only it has).
    pub fn uses_v1(&self) -> bool {
        self.v1
            || self.paper
            || self.open_loop
            || self.exhaustive
            || self.fdf.is_some()
            || self.k.is_some()
            || self.bits.is_some()
            || self.max_ratio.is_some()
            || self.rqt.is_some()
    }

    fn portability(&self) -> Portability {
        if self.allow_nonportable {
            Portability::AllowNonportable
        } else {
            Portability::DefaultLimits
        }
    }

    /// No goal and not both parameters given: the default goal.
    fn default_goal(&self) -> bool {
        self.max_ratio.is_none() && self.max_def_cm.is_none() && self.max_error_cm.is_none() && !(self.fdf.is_some() && self.nd.is_some())
    }

    fn options(&self) -> anyhow::Result<Job> {
        if !self.uses_v1() {
            let goal = match (self.max_def_cm, self.max_error_cm) {
                (Some(x), _) => Goal::MaxDefCm(x),
                (_, Some(x)) => Goal::MaxErrorCm(x),
                _ => Goal::MaxErrorCm(DEFAULT_MAX_ERROR_CM),
            };
            let goal = Some(goal);
            let p = PredictiveOptions {
                goal,
                global_step: None,
                segment_frames: self.nd.unwrap_or(codec::predictive::DEFAULT_SEGMENT_FRAMES),
                anchor_every: self.anchor_every,
                memory_budget_bytes: self.memory_budget,
                portability: self.portability(),
                step_weights: codec::predictive::StepWeights::ForGoal,
                step_allocation: codec::predictive::StepAllocation::PerColumn,
                coder: if self.prefix_codes { sibap::predictive::ResidualCoder::Prefix } else { sibap::predictive::ResidualCoder::Rans },
            };
            return Ok(Job { v1: self.v1_options()?, predictive: Some(p) });
        }
        Ok(Job { v1: self.v1_options()?, predictive: None })
    }

    fn v1_options(&self) -> anyhow::Result<EncodeOptions> {
        let mut settings = if self.paper { Settings::paper() } else { Settings::improved() };
        if self.open_loop {
            settings.loop_mode = LoopMode::Open;
        }
        settings.bits = self.bits.unwrap_or(8);
        settings.anchor_every = self.anchor_every;
        settings.rqt = self.rqt;
        settings.memory_budget_bytes = self.memory_budget;
        settings.portability = self.portability();
        let goal = match (self.max_ratio, self.max_def_cm, self.max_error_cm) {
            (Some(f), _, _) => Some(Goal::MinMerit { max_ratio: f }),
            (_, Some(x), _) => Some(Goal::MaxDefCm(x)),
            (_, _, Some(x)) => Some(Goal::MaxErrorCm(x)),
            _ if self.fdf.is_some() && self.nd.is_some() => None,
            _ => Some(Goal::MinMerit { max_ratio: codec::DEFAULT_MAX_RATIO }),
        };
        if self.exhaustive && goal.is_none() {
            bail!("--exhaustive needs a search (leave out --fdf or --nd, or give a goal)");
        }
        Ok(EncodeOptions {
            settings,
            goal,
            fdf: self.fdf,
            segment_frames: self.nd,
            k: self.k,
            search: if self.exhaustive { SearchMode::Exhaustive } else { SearchMode::Pruned },
        })
    }
}

#[derive(clap::Args)]
pub struct EncodeArgs {
    /// Motion file (.amc, .bvh, .bap), or a directory: every motion file in it.
    pub input: PathBuf,
    /// Skeleton of an .amc input (default: the .asf beside it, see `sibap info`; the
    /// report names the one used).
    #[arg(long, value_name = "SKELETON")]
    pub asf: Option<PathBuf>,
    /// Output .sib file (a directory when the input is one). Its directory must exist;
    /// it may not be one of the inputs.
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    /// Replace outputs that exist.
    #[arg(long)]
    pub force: bool,
    /// Frame rate to use instead of the file's (AMC files carry none: 120 by default).
    #[arg(long, value_name = "RATE")]
    pub fps: Option<FrameRate>,
    /// Centimetres per file length unit (BVH declares none; overrides an ASF's
    /// :units). Without it, a CMU-style BVH's scale is inferred from its joint names
    /// and rest height (5.644 cm for the CMU conversions; the report says INFERRED);
    /// any other BVH's bounds are in file units.
    #[arg(long, value_name = "X", value_parser = units::parse_cm_per_unit)]
    pub cm_per_unit: Option<f32>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write a compact file (spec 14, SIB 1.5) instead of a SIB file: the same frames
    /// without the chunk framing, for clips of a few dozen bytes; each predictive
    /// segment in mode 2 or 3, whichever is smaller. It keeps no skel or ancillary
    /// chunk (a note says so when the file had one). Read by SIB 1.5 readers only.
    #[arg(long)]
    pub compact: bool,
    #[command(flatten)]
    pub codec: CodecArgs,
}

#[derive(clap::Args)]
pub struct DemoArgs {
    /// Also write the demo's SIB file (the encoder chosen by the options) here.
    #[arg(short, long, value_name = "OUT.sib")]
    pub output: Option<PathBuf>,
    /// Replace the output if it exists.
    #[arg(long)]
    pub force: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub codec: CodecArgs,
}

/// What is printed for one encoded motion.
#[derive(serde::Serialize)]
struct Report {
    motion: String,
    /// "SIB 1.1 ...", "SIB 1.0 ..." or, with a masked initial pose, "SIB 1.2 ...";
    /// with --compact, "compact container (SIB 1.5) ...".
    format: String,
    /// "sib", or "compact" (--compact).
    container: &'static str,
    /// With --compact: the size of the SIB file written without it.
    #[serde(skip_serializing_if = "Option::is_none")]
    sib_bytes: Option<u64>,
    /// With --compact: predictive segments written in mode 3 (prefix codes).
    #[serde(skip_serializing_if = "Option::is_none")]
    prefix_segments: Option<usize>,
    /// The goal, in words.
    goal: String,
    /// The bound and what it bounds ("DEF" or "max error"), when the goal is one.
    bound: Option<f64>,
    bound_on: Option<String>,
    bound_met: Option<bool>,
    /// The skeleton file an .amc was read with.
    skeleton_file: Option<String>,
    /// Whether that file was picked automatically (no --asf).
    skeleton_found: bool,
    /// The scale and where it came from.
    scale: Option<Scale>,
    /// How many points DEF sums over (the joints with distinct positions), or DOFs.
    measured_points: usize,
    frames: usize,
    fps: String,
    motion_dofs: usize,
    coded_dofs: usize,
    static_dofs: usize,
    variant: Variant,
    loop_mode: LoopMode,
    fdf: u16,
    segment_frames: u16,
    bits: u8,
    k: f64,
    segments: usize,
    sparse_segments: usize,
    anchors: usize,
    bytes: u64,
    raw_bytes: u64,
    ratio: f64,
    zero_share: f64,
    open_loop_kept: bool,
    /// "cm", "file units" or "degrees".
    unit: String,
    def: f64,
    max_error: f64,
    candidates: Option<usize>,
    measured: Option<usize>,
    refined: Option<usize>,
    search_seconds: Option<f64>,
    encode_seconds: f64,
    output: Option<String>,
}

/// The unit the report's DEF and max error are in.
fn unit_of(e: &Encoded) -> String {
    match (e.report.space, e.report.def_cm) {
        (Space::Position, Some(_)) => "cm".into(),
        (Space::Position, None) => "file units".into(),
        (Space::Angle, _) => e.report.unit.to_string(),
    }
}

/// Where a report's motion came from (the skeleton file and scale).
#[derive(Clone, Default)]
struct Source {
    skeleton_file: Option<PathBuf>,
    asf_found: bool,
    scale: Option<Scale>,
}

fn report_of(name: &str, motion: &Motion, e: &Encoded, job: &Job, src: &Source, output: Option<&Path>, compact: Option<&Compacted>) -> Report {
    let unit = unit_of(e);
    let (def, max_error) = match (e.report.def_cm, e.report.max_error_cm) {
        (Some(d), Some(m)) => (d, m),
        _ => (e.report.def, e.report.max_error),
    };
    let bound = job.bound();
    let bound_met = bound.map(|(x, on)| if on == "DEF" { def <= x } else { max_error <= x });
    let s = &e.stats;
    let bytes = compact.map_or(e.bytes.len(), |c| c.bytes);
    Report {
        motion: name.to_string(),
        format: match compact {
            Some(_) => format!("compact container (SIB 1.5; needs a SIB 1.5 reader) of {}", job.format_of(e)),
            None => job.format_of(e).to_string(),
        },
        container: if compact.is_some() { "compact" } else { "sib" },
        sib_bytes: compact.map(|_| e.bytes.len() as u64),
        prefix_segments: compact.map(|c| c.prefix_segments),
        goal: goal_text(job),
        bound: bound.map(|b| b.0),
        bound_on: bound.map(|b| b.1.to_string()),
        bound_met,
        skeleton_file: src.skeleton_file.as_ref().map(|p| p.display().to_string()),
        skeleton_found: src.asf_found && src.skeleton_file.is_some(),
        scale: src.scale.clone(),
        measured_points: e.report.items,
        frames: s.frames,
        fps: motion.frame_rate.to_string(),
        motion_dofs: s.motion_dofs,
        coded_dofs: s.coded_dofs,
        static_dofs: s.static_dofs,
        variant: e.settings.variant,
        loop_mode: e.settings.loop_mode,
        fdf: e.params.fdf,
        segment_frames: e.params.segment_frames,
        bits: e.params.bits,
        k: e.params.k,
        segments: s.segments,
        sparse_segments: s.sparse_segments,
        anchors: s.anchors,
        bytes: bytes as u64,
        raw_bytes: s.raw_bytes,
        ratio: bytes as f64 / s.raw_bytes as f64,
        zero_share: s.zero_share,
        open_loop_kept: s.open_loop_kept,
        unit,
        def,
        max_error,
        candidates: s.search.as_ref().map(|x| x.candidates),
        measured: s.search.as_ref().map(|x| x.measured),
        refined: s.search.as_ref().map(|x| x.refined),
        search_seconds: s.search.as_ref().map(|x| x.seconds),
        encode_seconds: s.seconds,
        output: output.map(|p| p.display().to_string()),
    }
}

fn goal_text(job: &Job) -> String {
    let o = &job.v1;
    if let Some(p) = &job.predictive {
        let default = if p.goal == Some(Goal::MaxErrorCm(DEFAULT_MAX_ERROR_CM)) { " (the default)" } else { "" };
        return match p.goal.unwrap_or(Goal::MaxDefCm(codec::predictive::DEFAULT_DEF_CM)) {
            Goal::MaxErrorCm(x) => format!("predictive: largest steps with max joint error <= {x}{default}"),
            Goal::MaxDefCm(x) => format!("predictive: largest steps with DEF <= {x}"),
            Goal::MinMerit { .. } => "predictive".into(),
        };
    }
    match o.goal {
        None => "fixed parameters".into(),
        Some(Goal::MinMerit { max_ratio }) => format!("minimum T*DEF (eq. 10) with T <= {max_ratio} * 4mn (eq. 7)"),
        Some(Goal::MaxDefCm(x)) => format!("smallest file with DEF <= {x}"),
        Some(Goal::MaxErrorCm(x)) => format!("smallest file with max error <= {x}"),
    }
}

fn print_report(r: &Report, job: &Job, e: &Encoded) {
    let o = job;
    let variant = match (r.variant, r.loop_mode) {
        _ if job.predictive.is_some() => "predictive (SIB 1.1 mode 2), closed loop",
        (Variant::Improved, LoopMode::Closed) => "improved, closed loop",
        (Variant::Improved, LoopMode::Open) => "improved, open loop",
        (Variant::Paper, LoopMode::Closed) => "paper criterion, closed loop",
        (Variant::Paper, LoopMode::Open) => "paper (open loop, as published)",
    };
    println!("motion    {}: {} frames at {} fps, {} DOFs ({} coded, {} static)", r.motion, r.frames, r.fps, r.motion_dofs, r.coded_dofs, r.static_dofs);
    if let Some(s) = &r.skeleton_file {
        let how = if r.skeleton_found { " (picked automatically from the motion's folder; --asf chooses another)" } else { " (--asf)" };
        println!("skeleton  {s}{how}");
    }
    if let Some(s) = &r.scale {
        println!("scale     {}", s.describe());
    }
    println!("format    {}", r.format);
    let kept = if e.stats.open_loop_kept { " (the open-loop coding of these parameters measured better and was kept)" } else { "" };
    match e.params.global_step {
        Some(g) => println!("encoder   {variant}, global step g = {g:.5} (joint displacement per step, file units)"),
        None => println!("encoder   {variant}, b = {}, K = {}{kept}", r.bits, r.k),
    }
    match &e.stats.search {
        Some(s) => println!("search    {}: {} candidates, {} measured, {:.2} s", goal_text(o), s.candidates, s.measured, s.seconds),
        None if job.predictive.is_some() => println!("search    {}", goal_text(o)),
        None => println!("search    none ({})", goal_text(o)),
    }
    let plural = |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
    let predictive = e.file.segments.iter().filter(|s| s.mode() == container::CodingMode::Predictive).count();
    let prefix = e.file.segments.iter().filter(|s| s.mode() == container::CodingMode::PredictivePrefix).count();
    let modes = if prefix > 0 {
        format!("{prefix} predictive, prefix-coded")
    } else if predictive > 0 {
        format!("{predictive} predictive")
    } else {
        format!("{} sparse, {} dense", r.sparse_segments, r.segments - r.sparse_segments)
    };
    println!(
        "params    F = {} (FDF), n_d = {}: {} ({modes}), {}",
        r.fdf,
        r.segment_frames,
        plural(r.segments, "segment", "segments"),
        plural(r.anchors, "anchor", "anchors")
    );
    println!("size      {} bytes; raw f32 4mn = {} bytes; ratio {:.4} ({:.1} %)", r.bytes, r.raw_bytes, r.ratio, 100.0 * r.ratio);
    if let (Some(sib), Some(prefix)) = (r.sib_bytes, r.prefix_segments) {
        println!("compact   {} bytes against {sib} as a SIB file; {prefix} predictive segments in mode 3 (the smaller coding, the same frames)", r.bytes);
    }
    println!("zeros     {:.1} % of the coded differences (dropped or quantized to 0)", 100.0 * r.zero_share);
    let what = if e.report.space == Space::Angle {
        format!("sum over {} DOFs", r.measured_points)
    } else {
        format!("sum over the {} joints with distinct positions", r.measured_points)
    };
    println!("error     DEF {:.4} {} ({what}, per frame), max error {:.4} {} (largest single joint error)", r.def, r.unit, r.max_error, r.unit);
    if let (Some(x), Some(on), Some(met)) = (r.bound, &r.bound_on, r.bound_met) {
        println!("bound     {on} <= {x} {}: {}", r.unit, if met { "met" } else { "NOT met" });
    }
    if let Some(p) = &r.output {
        println!("written   {p}");
    }
    println!("time      {:.2} s", r.encode_seconds);
}

/// Runs `work` on a helper thread; if it takes more than a second, shows a spinner
/// with `stage` on stderr (hidden when stderr is not a terminal) until it is done.
fn with_spinner<T: Send>(stage: &str, work: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|scope| {
        let (tx, rx) = std::sync::mpsc::channel();
        let handle = scope.spawn(move || {
            let out = work();
            let _ = tx.send(());
            out
        });
        if rx.recv_timeout(Duration::from_secs(1)).is_err() {
            let bar = ProgressBar::new_spinner();
            bar.set_style(ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}").expect("valid template"));
            bar.set_message(stage.to_string());
            bar.enable_steady_tick(Duration::from_millis(120));
            let _ = rx.recv();
            bar.finish_and_clear();
        }
        handle.join().unwrap_or_else(|p| std::panic::resume_unwind(p))
    })
}

/// Load a motion, settle its scale, and say which skeleton file was used.
fn load(path: &Path, asf: Option<&Path>, fps: Option<FrameRate>, cm_per_unit: Option<f32>) -> anyhow::Result<(Motion, Source)> {
    let (mut m, skeleton_file) = crate::cmd_motion::load(path, asf, fps)?;
    let scale = units::resolve(&mut m, cm_per_unit);
    Ok((m, Source { skeleton_file, asf_found: asf.is_none(), scale: Some(scale) }))
}

/// Encode; the default goal (eq. 7 with f = 1) falls back to no size budget for clips
/// so short that the header alone outweighs their raw size.
fn encode_motion(m: &Motion, job: &Job, default_goal: bool) -> anyhow::Result<Encoded> {
    let e = encode_motion_quiet(m, job, default_goal)?;
    // [ENC-2]: a file past the default limits was asked for; say what it costs.
    for raised in &e.limits_raised {
        eprintln!("sibap: warning: {}: {raised} (--allow-nonportable): decoders with the default limits reject this file", m.name);
    }
    Ok(e)
}

fn encode_motion_quiet(m: &Motion, job: &Job, default_goal: bool) -> anyhow::Result<Encoded> {
    if let Some(p) = &job.predictive {
        return codec::predictive::encode_predictive(m, p).map_err(|e| anyhow::anyhow!("{e}"));
    }
    let opts = &job.v1;
    match codec::encode(m, opts) {
        Err(codec::EncodeError::Infeasible(why)) if default_goal && matches!(opts.goal, Some(Goal::MinMerit { .. })) => {
            eprintln!("sibap: {}: {why}; searching without a size budget instead", m.name);
            let mut o = opts.clone();
            o.goal = Some(Goal::MinMerit { max_ratio: f64::INFINITY });
            codec::encode(m, &o).map_err(|e| anyhow::anyhow!("{e}"))
        }
        r => r.map_err(|e| anyhow::anyhow!("{e}")),
    }
}

/// Encode and write atomically (refusing to replace unless `force`): the SIB file,
/// or with `compact` its compact file, checked to decode to the encoder's frames.
fn encode_one(m: &Motion, job: &Job, default_goal: bool, out: &Path, force: bool, compact: bool) -> anyhow::Result<(Encoded, Option<Compacted>)> {
    let e = encode_motion(m, job, default_goal)?;
    if !compact {
        write_sib(out, &e.bytes, force)?;
        return Ok((e, None));
    }
    // Our own bytes: no decoder limit applies (--allow-nonportable may pass them).
    let unlimited = container::Limits::unlimited();
    let w = crate::cmd_repack::compact_of(&e.bytes, &unlimited).map_err(|err| anyhow::anyhow!("{}: cannot be written as a compact file: {err}", m.name))?;
    let d = container::compact::decode(&w.bytes, container::DecoderOptions::default().with_limits(unlimited));
    if !d.is_ok_and(|d| d.frames.len() == e.decoded.len() && d.frames.iter().zip(&e.decoded).all(|(x, y)| x.to_bits() == y.to_bits())) {
        bail!("internal error: the compact file of {} does not decode to the encoder's frames; please report it", m.name);
    }
    write_sib(out, &w.bytes, force)?;
    let (skel, ancillary) = (e.file.skeleton.is_some(), e.file.ancillary.len());
    let note = (w.dropped_chunks > 0).then(|| {
        let what = match (skel, ancillary) {
            (true, 0) => "its skel chunk (the skeleton) is".to_string(),
            (true, n) => format!("its skel chunk (the skeleton) and {n} ancillary chunks are"),
            (false, n) => format!("its {n} ancillary chunks are"),
        };
        format!("{}: {what} not kept in a compact file (the frames are the same)", out.display())
    });
    Ok((e, Some(Compacted { bytes: w.bytes.len(), prefix_segments: w.prefix_segments, note })))
}

/// What `--compact` wrote.
struct Compacted {
    bytes: usize,
    prefix_segments: usize,
    /// The one-line note on the chunks a compact file does not keep, if any were.
    note: Option<String>,
}

pub(crate) fn write_sib(out: &Path, bytes: &[u8], force: bool) -> anyhow::Result<()> {
    motion::write_atomic(out, bytes, force).map_err(|e| match e {
        motion::WriteError::Exists(p) => anyhow::anyhow!("{}: already exists; refusing to overwrite it (pass --force to replace it)", p.display()),
        other => anyhow::anyhow!("{other}"),
    })
}

fn is_motion_file(p: &Path) -> bool {
    p.is_file() && Format::from_path(p).is_some()
}

/// A SIB output must be named `.sib` (or have no extension): `-o x.f32` or `-o
/// x.bvh` would put SIB bytes under a name that promises something else.
pub(crate) fn check_sib_extension(out: &Path) -> anyhow::Result<()> {
    match out.extension().and_then(|e| e.to_str()) {
        None => Ok(()),
        Some(e) if e.eq_ignore_ascii_case("sib") => Ok(()),
        Some(e) => {
            let hint = match e.to_ascii_lowercase().as_str() {
                "csv" | "f32" => "; for decoded values, encode to .sib and run `sibap decode FILE.sib -o OUT.".to_string() + e + "`",
                "bvh" | "amc" | "bap" => format!("; to write a motion file use `sibap convert` or `sibap decode FILE.sib -o OUT.{e}`"),
                _ => String::new(),
            };
            bail!("{}: encode writes SIB, not .{e}: name the output .sib{hint}", out.display())
        }
    }
}

pub fn encode(a: EncodeArgs) -> anyhow::Result<ExitCode> {
    let opts = a.codec.options()?;
    if a.input.is_dir() {
        return encode_dir(&a, &opts);
    }
    if !a.input.exists() {
        bail!("{}: no such file or directory (give a .amc, .bvh or .bap file or a directory of them)", a.input.display());
    }
    if a.output.is_dir() {
        bail!(
            "{}: is a directory; give the output file name, e.g. -o {}.sib",
            a.output.display(),
            a.input.file_stem().and_then(|s| s.to_str()).unwrap_or("out")
        );
    }
    check_sib_extension(&a.output)?;
    crate::cmd_motion::check_output_dir(&a.output)?;
    for i in [Some(a.input.as_path()), a.asf.as_deref()].into_iter().flatten() {
        if crate::cmd_motion::same_file(i, &a.output) {
            bail!("{}: is one of the inputs; choose another output name (--force never replaces an input)", a.output.display());
        }
    }
    if a.output.exists() && !a.force {
        bail!("{}: already exists; refusing to overwrite it (pass --force to replace it)", a.output.display());
    }
    let name = a.input.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let (m, src) = with_spinner(&format!("reading {name}"), || load(&a.input, a.asf.as_deref(), a.fps, a.cm_per_unit))?;
    if let Some(s) = src.skeleton_file.as_ref().filter(|s| crate::cmd_motion::same_file(s, &a.output)) {
        bail!("{}: is one of the inputs (the skeleton {}); choose another output name", a.output.display(), s.display());
    }
    let stage = format!("encoding {name}: {}", goal_text(&opts));
    let (e, compact) = with_spinner(&stage, || encode_one(&m, &opts, a.codec.default_goal(), &a.output, a.force, a.compact))?;
    if let Some(note) = compact.as_ref().and_then(|c| c.note.as_ref()) {
        eprintln!("sibap: note: {note}");
    }
    let r = report_of(&name, &m, &e, &opts, &src, Some(&a.output), compact.as_ref());
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print_report(&r, &opts, &e);
    }
    Ok(ExitCode::SUCCESS)
}

fn encode_dir(a: &EncodeArgs, opts: &Job) -> anyhow::Result<ExitCode> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(&a.input)
        .with_context(|| format!("cannot list {}", a.input.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| is_motion_file(p))
        .collect();
    files.sort();
    if files.is_empty() {
        bail!("{}: no .amc, .bvh or .bap files in this directory", a.input.display());
    }
    if a.output.exists() && !a.output.is_dir() {
        bail!("{}: is a file; with a directory input, -o names the output directory", a.output.display());
    }
    std::fs::create_dir_all(&a.output).with_context(|| format!("cannot create the output directory {}", a.output.display()))?;
    let outs: Vec<PathBuf> = files.iter().map(|f| a.output.join(format!("{}.sib", f.file_stem().and_then(|s| s.to_str()).unwrap_or("out")))).collect();
    if !a.force {
        if let Some(p) = outs.iter().find(|p| p.exists()) {
            bail!("{}: already exists; refusing to overwrite it (pass --force to replace outputs)", p.display());
        }
    }
    let bar = ProgressBar::new(files.len() as u64);
    bar.set_style(ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} {msg}").expect("valid template"));
    bar.enable_steady_tick(Duration::from_millis(120));
    let mut reports = Vec::new();
    let mut failed = 0usize;
    for (f, out) in files.iter().zip(&outs) {
        let name = f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        bar.set_message(name.clone());
        let result = load(f, a.asf.as_deref(), a.fps, a.cm_per_unit)
            .and_then(|(m, src)| encode_one(&m, opts, a.codec.default_goal(), out, a.force, a.compact).map(|e| (m, src, e)));
        match result {
            Ok((m, src, (e, compact))) => {
                if let Some(note) = compact.as_ref().and_then(|c| c.note.as_ref()) {
                    bar.suspend(|| eprintln!("sibap: note: {note}"));
                }
                let r = report_of(&name, &m, &e, opts, &src, Some(out), compact.as_ref());
                let scale_note = match &src.scale {
                    Some(s) if s.is_inferred() => format!(", scale inferred: {}", s.describe()),
                    _ => String::new(),
                };
                let skel_note = src.skeleton_file.as_ref().map(|p| format!(", skeleton {}", p.display())).unwrap_or_default();
                bar.suspend(|| {
                    eprintln!(
                        "{name}: {} bytes, ratio {:.3}, DEF {:.4} {}, max {:.4}, F = {}, n_d = {}{skel_note}{scale_note}",
                        r.bytes, r.ratio, r.def, r.unit, r.max_error, r.fdf, r.segment_frames
                    )
                });
                reports.push(r);
            }
            Err(e) => {
                bar.suspend(|| eprintln!("sibap: {name}: skipped: {e:#}"));
                failed += 1;
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    if a.json {
        println!("{}", serde_json::to_string_pretty(&reports)?);
    } else {
        println!("{}", summary_table(&reports));
        let container = if a.compact { "compact containers (SIB 1.5) of " } else { "" };
        println!("{container}{}; {}", opts.format_name(), goal_text(opts));
    }
    if failed > 0 {
        eprintln!("sibap: {failed} of {} motions failed", files.len());
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// A Markdown table, one row per motion.
fn summary_table(reports: &[Report]) -> String {
    let mut s = String::from(
        "| motion | frames | DOFs coded | raw bytes | SIB bytes | ratio | DEF | max error | unit | F | n_d | zeros | search s | encode s |\n|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|\n",
    );
    for r in reports {
        let unit = match &r.scale {
            Some(sc) if sc.is_inferred() => format!("{} (inferred)", r.unit),
            _ => r.unit.clone(),
        };
        s += &format!(
            "| {} | {} | {}/{} | {} | {} | {:.3} | {:.4} | {:.4} | {} | {} | {} | {:.1} % | {} | {:.2} |\n",
            r.motion,
            r.frames,
            r.coded_dofs,
            r.motion_dofs,
            r.raw_bytes,
            r.bytes,
            r.ratio,
            r.def,
            r.max_error,
            unit,
            r.fdf,
            r.segment_frames,
            100.0 * r.zero_share,
            r.search_seconds.map_or("-".into(), |t| format!("{t:.2}")),
            r.encode_seconds
        );
    }
    let (raw, sib): (u64, u64) = reports.iter().fold((0, 0), |(a, b), r| (a + r.raw_bytes, b + r.bytes));
    s += &format!("| **total** | | | {raw} | {sib} | {:.3} | | | | | | | | |\n", sib as f64 / raw.max(1) as f64);
    s
}

/// The parameters the v1.0 default search (eq. 10, f = 1) picks for the demo walk;
/// `sibap demo` uses them for its SIB 1.0 column unless the options ask for the
/// v1.0 encoder (then they choose), so that the demo stays quick.
const DEMO_V1_FDF: u16 = DEMO_V1_PARAMS.0;
const DEMO_V1_ND: u16 = DEMO_V1_PARAMS.1;
const DEMO_V1_PARAMS: (u16, u16) = (0, 359);

/// The demo table's name of a file's format: the version its header says and the
/// compact layouts it uses.
fn demo_format(predictive: bool, h: &sibap::FileHeader) -> String {
    let layouts: Vec<&str> = [(h.columns_sorted, "sorted columns"), (h.pose_masked, "masked initial pose")].into_iter().filter(|l| l.0).map(|l| l.1).collect();
    let version = h.version_minor;
    match (predictive, layouts.is_empty()) {
        (true, true) => format!("SIB 1.{version} predictive"),
        (true, false) => format!("SIB 1.{version} predictive ({})", layouts.join(", ")),
        (false, true) => format!("SIB 1.{version} (paper)"),
        (false, false) => format!("SIB 1.{version} (paper, {})", layouts.join(", ")),
    }
}

/// Decode `bytes` with the reference decoder until at least 50 ms have passed;
/// nanoseconds per frame.
fn decode_ns_per_frame(bytes: &[u8], frames: usize) -> f64 {
    let start = Instant::now();
    let mut runs = 0u32;
    while runs < 3 || start.elapsed() < Duration::from_millis(50) {
        let d = container::decode(bytes, Default::default()).expect("the demo file decodes");
        std::hint::black_box(&d);
        runs += 1;
    }
    start.elapsed().as_secs_f64() * 1e9 / (f64::from(runs) * frames.max(1) as f64)
}

/// One column of the demo's side-by-side table.
#[derive(serde::Serialize)]
struct DemoColumn {
    format: String,
    goal: String,
    bytes: usize,
    def_cm: f64,
    max_error_cm: f64,
    decode_ns_per_frame: f64,
    /// Instructions per decoded frame of this demo, release build, measured with
    /// callgrind (docs/results.md, "Decode cost").
    documented_instructions_per_frame: u32,
}

pub fn demo(a: DemoArgs) -> anyhow::Result<ExitCode> {
    let opts = a.codec.options()?;
    if let Some(out) = &a.output {
        check_sib_extension(out)?;
        crate::cmd_motion::check_output_dir(out)?;
        if out.exists() && !a.force {
            bail!("{}: already exists; refusing to overwrite it (pass --force to replace it)", out.display());
        }
    }
    let start = Instant::now();
    let m = sibap_motion::demo::walk();
    let e = with_spinner(&format!("encoding the demo walk: {}", goal_text(&opts)), || encode_motion(&m, &opts, a.codec.default_goal()))?;
    // Decode the bytes with the reference decoder and measure what it outputs.
    let d = container::decode(&e.bytes, Default::default()).map_err(|err| anyhow::anyhow!("the demo file does not decode: {err}"))?;
    if d.frames.len() != e.decoded.len() || d.frames.iter().zip(&e.decoded).any(|(x, y)| x.to_bits() != y.to_bits()) {
        bail!("internal error: the decoder's output differs from the encoder's reconstruction");
    }
    let big_m = d.header.source_dofs as usize;
    let md = m.dof_count();
    let n = d.header.frame_count as usize;
    let order: Vec<usize> = (0..md).collect();
    let mut values = vec![0f32; n * md];
    for i in 0..n {
        for &c in &order {
            values[i * md + c] = d.frames[i * big_m + c];
        }
    }
    let reference = Reference::new(&m).map_err(|err| anyhow::anyhow!("{err}"))?;
    let measured = reference.measure(&values);
    if measured != e.report {
        bail!("internal error: the decoded demo measures differently from the encoder's report");
    }
    if let Some(out) = &a.output {
        write_sib(out, &e.bytes, a.force)?;
    }
    // The other format, for the side-by-side table: the default predictive encoder
    // when the options chose v1.0, else the v1.0 encoder (the old default's goal, at
    // the parameters it picks for this motion).
    let other_job = if opts.predictive.is_some() {
        let mut v1 = opts.v1.clone();
        v1.goal = None;
        v1.fdf = Some(DEMO_V1_FDF);
        v1.segment_frames = Some(DEMO_V1_ND);
        Job { v1, predictive: None }
    } else {
        let p = PredictiveOptions {
            goal: Some(Goal::MaxErrorCm(DEFAULT_MAX_ERROR_CM)),
            global_step: None,
            segment_frames: codec::predictive::DEFAULT_SEGMENT_FRAMES,
            anchor_every: None,
            ..PredictiveOptions::default()
        };
        Job { v1: opts.v1.clone(), predictive: Some(p) }
    };
    let other = with_spinner("encoding the demo walk in the other format", || encode_motion(&m, &other_job, false))?;
    let column = |job: &Job, e: &Encoded, goal: String| DemoColumn {
        format: demo_format(job.predictive.is_some(), &e.file.header),
        goal,
        bytes: e.bytes.len(),
        def_cm: e.report.def_cm.unwrap_or(e.report.def),
        max_error_cm: e.report.max_error_cm.unwrap_or(e.report.max_error),
        decode_ns_per_frame: decode_ns_per_frame(&e.bytes, n),
        documented_instructions_per_frame: if job.predictive.is_some() { 3756 } else { 738 },
    };
    let other_goal = if other_job.predictive.is_none() {
        format!("the parameters the v1.0 default (eq. 10) picks: F = {DEMO_V1_FDF}, n_d = {DEMO_V1_ND}, K = 0.1")
    } else {
        goal_text(&other_job)
    };
    let mut columns = vec![column(&opts, &e, goal_text(&opts)), column(&other_job, &other, other_goal)];
    if opts.predictive.is_some() {
        columns.reverse();
    }
    let mut r = report_of("built-in demo walk (21 joints, BVH convention, 1 unit = 1 cm)", &m, &e, &opts, &Source::default(), a.output.as_deref(), None);
    r.encode_seconds = start.elapsed().as_secs_f64();
    if a.json {
        let v = serde_json::json!({ "report": r, "side_by_side": columns });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_report(&r, &opts, &e);
        println!("decoded   {} frames x {} DOFs with the reference decoder, bit-identical to the encoder's reconstruction", n, big_m);
        println!();
        println!("| format | goal | bytes | DEF cm | max error cm | decode ns/frame (this build) | instructions/frame (release, documented) |");
        println!("|---|---|---:|---:|---:|---:|---:|");
        for c in &columns {
            println!(
                "| {} | {} | {} | {:.4} | {:.4} | {:.0} | {} |",
                c.format, c.goal, c.bytes, c.def_cm, c.max_error_cm, c.decode_ns_per_frame, c.documented_instructions_per_frame
            );
        }
        let build = if cfg!(debug_assertions) { "a debug build: run `cargo run --release -- demo` for real decode times; " } else { "" };
        println!(
            "({build}instructions per frame: callgrind on this demo, docs/results.md \"Decode cost\"; DEF: per-frame sum over the {} joints with distinct positions)",
            e.report.items
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// What `sibap encode` does with no option given (for `sibap convert MOTION OUT.sib`).
pub(crate) fn encode_default(m: &Motion) -> anyhow::Result<Encoded> {
    #[derive(clap::Parser)]
    struct Defaults {
        #[command(flatten)]
        codec: CodecArgs,
    }
    let codec = <Defaults as clap::Parser>::try_parse_from(["sibap"]).map_err(|e| anyhow::anyhow!("internal error: the encoder's defaults: {e}"))?.codec;
    encode_motion(m, &codec.options()?, codec.default_goal())
}
