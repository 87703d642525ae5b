//! The reference SIB encoder: BAP-Indexing and BAP-Sparsing (Chattopadhyay,
//! Bhandarkar and Li, IEEE Trans. Multimedia 2007, Secs. III-V) with closed-loop
//! quantization, and the search for its parameters.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use sibap_encoder::{encode, EncodeOptions, Goal};
//! let motion = sibap_motion::demo::walk();
//! let out = encode(&motion, &EncodeOptions::search(Goal::MaxDefCm(1.0)))?;
//! std::fs::write("walk.sib", &out.bytes)?;
//! println!("{} bytes, F = {}, n_d = {}, DEF {:?} cm", out.bytes.len(), out.params.fdf, out.params.segment_frames, out.report.def_cm);
//! # Ok(()) }
//! ```
//!
//! The pipeline (described for users in `docs/encoder.md`):
//!
//! 1. [`prep`]: the header's source DOF space (MPEG-4 BAP profile when the motion has
//!    BAP ids), static DOFs dropped through the DOF mask, coded columns sorted by
//!    hierarchy level (paper Sec. V-A).
//! 2. [`sparsing`]: which differences are dropped (paper criterion or error-driven).
//! 3. [`indexing`]: per-segment lookup tables by equal-frequency bucketing with the
//!    RQT, refitted to the closed-loop residuals.
//! 4. `lanes`: every column coded both as floats and as indices, closed or open loop.
//! 5. `assemble`: exact sizes, dense or sparse per segment, the [`SibFile`].
//! 6. [`search`]: `(K, F, n_d)` by branch and bound on exact sizes and rigorous error
//!    bounds ([`bounds`]); by default over a subset of `n_d` (within 1 % of exhaustive
//!    search), with `SearchMode::Exact` over all of them (equal to it).
//!
//! [`predictive`] is the encoder of SIB 1.1's predictive segments (mode 2, spec 5.3):
//! weighted uniform closed-loop quantization with per-column prediction and
//! static-model rANS, ~2.5x smaller than the v1.0 modes at the same error.

// `!(x > 0.0)` is how this crate rejects NaN along with the out-of-range values: a
// `partial_cmp` spelling would hide that.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod assemble;
pub mod bounds;
pub mod bridge;
mod evaluate;
pub mod indexing;
mod lanes;
pub mod portable;
pub mod predictive;
pub mod prep;
pub mod search;
pub mod sparsing;
mod step_allocation;

use sibap::format::{index_width, MAX_INDEX_BITS, VERSION_MINOR, VERSION_MINOR_MASKED_POSE, VERSION_MINOR_SORTED_COLUMNS};
use sibap::{FileHeader, SibError, SibFile};
use sibap_motion::kinematics;
use sibap_motion::metrics::ErrorReport;
use sibap_motion::Motion;
use std::time::Instant;

pub use portable::Portability;
pub use search::{SearchMode, SearchOutcome, SearchSpace};

/// Which of the encoder's choices to make.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Variant {
    /// Error-driven sparsing, tables refitted to the closed-loop residuals,
    /// near-constant DOFs treated as static.
    Improved,
    /// The paper's choices: normalised sparsing criterion `K * L_i`, tables of bucket
    /// means only, only exactly constant DOFs static.
    Paper,
}

/// What the value coded for a frame is quantized from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum LoopMode {
    /// `X[i] - P[i-1]`, the difference to the decoder's reconstructed pose: errors do
    /// not accumulate.
    Closed,
    /// `d[i] = X[i] - X[i-1]` directly (the paper): quantization errors add up along
    /// the running sum.
    Open,
}

/// Settings that hold for every candidate of a search.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Settings {
    pub variant: Variant,
    pub loop_mode: LoopMode,
    /// Index bits `b` (1..=16).
    pub bits: u8,
    /// Resolution quantization term; `None`: per segment, 7 significant digits.
    pub rqt: Option<f64>,
    /// Closed-loop table refits (Lloyd steps) per segment.
    pub refits: usize,
    /// Anchor every N-th segment.
    pub anchor_every: Option<u32>,
    /// Heap the encoder may use, in bytes ([`DEFAULT_MEMORY_BUDGET`]): a motion whose
    /// estimated peak ([`estimated_peak_bytes`]) is larger is refused before any work,
    /// and the search's optional bound machinery is only built when it fits in what
    /// is left. (Not serialised: it changes no output.)
    #[serde(skip)]
    pub memory_budget_bytes: u64,
    /// Whether the file may go past the default decoder limits (spec 8, [ENC-2]).
    pub portability: Portability,
}

/// The default [`Settings::memory_budget_bytes`]: 2 GiB.
pub const DEFAULT_MEMORY_BUDGET: u64 = 2 << 30;

impl Settings {
    /// The improved encoder (the default).
    pub fn improved() -> Settings {
        Settings {
            variant: Variant::Improved,
            loop_mode: LoopMode::Closed,
            bits: 8,
            rqt: None,
            refits: DEFAULT_REFITS,
            anchor_every: None,
            memory_budget_bytes: DEFAULT_MEMORY_BUDGET,
            portability: Portability::DefaultLimits,
        }
    }
    /// The paper's encoder (closed loop unless `loop_mode` is set to open).
    pub fn paper() -> Settings {
        Settings {
            variant: Variant::Paper,
            loop_mode: LoopMode::Closed,
            bits: 8,
            rqt: None,
            refits: 0,
            anchor_every: None,
            memory_budget_bytes: DEFAULT_MEMORY_BUDGET,
            portability: Portability::DefaultLimits,
        }
    }
}

impl Default for Settings {
    fn default() -> Self {
        Settings::improved()
    }
}

/// Closed-loop refits per segment in the improved encoder.
pub const DEFAULT_REFITS: usize = 2;
/// The default sparsing coefficient of both variants: the paper's (Sec. V-A); the
/// improved criterion reads it as a position tolerance of 1 mm per DOF. (A smaller
/// default makes the figure of merit T·DEF prefer nearly lossless all-float files;
/// see `docs/encoder.md`.)
pub const DEFAULT_K: f64 = 0.1;

/// The `K` values an error-bounded search tries when `K` is not given.
///
/// - Paper criterion (`K` a normalised threshold): `4K, 2K, K, K/2, 0` around the
///   default, 0.4, 0.2, 0.1, 0.05, 0.
/// - Error-driven criterion (`K` a per-DOF position tolerance, in the goal's unit): a
///   ladder `4c, 2c, c, c/2, c/4, 0` around the tolerance the goal suggests. DEF
///   (eqs. 8-9) is a per-frame *sum* over the `points` it measures, so for
///   `--max-def-cm X` the centre is `c = X / points`; the largest error is a single
///   point's, reached where the frozen DOFs of a chain add up, so for
///   `--max-error-cm X` it is `c = X / 4`. (A fixed ladder around 0.1 cm misses the
///   useful range: on CMU 49_18, `K = 0.05` already gives DEF > 1 cm, so a bound of
///   1 cm fell through to `K = 0` and a file twice the size.)
pub fn k_ladder(variant: Variant, goal: Goal, points: usize) -> Vec<f64> {
    let centre = match (variant, goal) {
        (Variant::Paper, _) | (_, Goal::MinMerit { .. }) => {
            let k = DEFAULT_K;
            return vec![4.0 * k, 2.0 * k, k, k / 2.0, 0.0];
        }
        (Variant::Improved, Goal::MaxDefCm(x)) => x / points.max(1) as f64,
        (Variant::Improved, Goal::MaxErrorCm(x)) => x / 4.0,
    };
    if !(centre.is_finite() && centre > 0.0) {
        return vec![0.0];
    }
    vec![4.0 * centre, 2.0 * centre, centre, centre / 2.0, centre / 4.0, 0.0]
}
/// The default size budget of eq. (7): no larger than the raw `4mn` bytes. (The
/// paper's Table II uses the MPEG-4 files' ratio, 82-88 %.)
pub const DEFAULT_MAX_RATIO: f64 = 1.0;

/// What the parameter search optimises.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum Goal {
    /// Minimise `T * DEF` (eq. 10) subject to `T <= f * 4mn` (eq. 7); `f = inf`: no
    /// budget.
    MinMerit { max_ratio: f64 },
    /// The smallest file with DEF (eqs. 8-9) at most this many centimetres (file units
    /// when the skeleton's scale is unknown; value units without a skeleton).
    MaxDefCm(f64),
    /// The smallest file whose largest joint-position error is at most this (units as
    /// for [`Goal::MaxDefCm`]).
    MaxErrorCm(f64),
}

/// Everything [`encode`] needs.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct EncodeOptions {
    pub settings: Settings,
    /// `None`: fixed parameters (`fdf` and `segment_frames` must be given).
    pub goal: Option<Goal>,
    /// Fixed `F` (coded columns stored as floats), else searched over `0..=m`.
    pub fdf: Option<u16>,
    /// Fixed `n_d`, else searched over `1..=min(65535, n-1)`.
    pub segment_frames: Option<u16>,
    /// Fixed `K`; else [`DEFAULT_K`], and for error bounds the
    /// ladder [`k_ladder`] derived from the bound.
    pub k: Option<f64>,
    pub search: SearchMode,
}

impl EncodeOptions {
    /// The improved encoder with fixed parameters.
    pub fn fixed(fdf: u16, segment_frames: u16, k: f64) -> EncodeOptions {
        EncodeOptions {
            settings: Settings::improved(),
            goal: None,
            fdf: Some(fdf),
            segment_frames: Some(segment_frames),
            k: Some(k),
            search: SearchMode::Pruned,
        }
    }
    /// The improved encoder searching for `goal`.
    pub fn search(goal: Goal) -> EncodeOptions {
        EncodeOptions { settings: Settings::improved(), goal: Some(goal), fdf: None, segment_frames: None, k: None, search: SearchMode::Pruned }
    }
    pub fn with_settings(mut self, settings: Settings) -> EncodeOptions {
        self.settings = settings;
        self
    }
}

/// The parameters an encoding used.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Params {
    pub fdf: u16,
    pub segment_frames: u16,
    pub bits: u8,
    pub k: f64,
    /// Predictive mode (SIB 1.1): the global step `g` of the weighted steps
    /// ([`predictive::StepWeights`]).
    pub global_step: Option<f64>,
}

/// Counts describing an encoding.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Stats {
    pub frames: usize,
    /// DOF columns of the motion (`m` of the raw size `4mn`).
    pub motion_dofs: usize,
    pub coded_dofs: usize,
    pub static_dofs: usize,
    pub raw_bytes: u64,
    pub segments: usize,
    pub sparse_segments: usize,
    pub anchors: usize,
    /// Share of the `(n-1) * coded` coded values that are zero (dropped by sparsing or
    /// quantized to the 0.0 entry).
    pub zero_share: f64,
    /// Fixed parameters in closed loop, and the open-loop coding of the same parameters
    /// measured a strictly lower DEF, so it was kept: with fixed parameters the
    /// closed-loop encoder is never worse than open loop. (Never set by a search.)
    pub open_loop_kept: bool,
    /// The search, when one ran.
    pub search: Option<SearchOutcome>,
    /// Seconds spent in [`encode`] altogether.
    pub seconds: f64,
}

/// An encoding.
#[derive(Clone, Debug)]
pub struct Encoded {
    pub file: SibFile,
    /// `file.write()`: the validated canonical bytes.
    pub bytes: Vec<u8>,
    pub params: Params,
    pub settings: Settings,
    /// What a decoder outputs: `n * M` values, source DOF order (bit-exact).
    pub decoded: Vec<f32>,
    /// The decoded frames in the motion's column layout.
    pub decoded_motion: Vec<f32>,
    /// Errors of the decoded motion against the original.
    pub report: ErrorReport,
    pub stats: Stats,
    /// The default decoder limits this file goes past, one line each: empty unless
    /// [`Portability::AllowNonportable`] was given (and then decoders with the default
    /// limits reject the file).
    pub limits_raised: Vec<String>,
}

/// Why a motion could not be encoded.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    /// The motion cannot be coded as it is.
    #[error("{0}")]
    Input(String),
    /// Contradictory or out-of-range options.
    #[error("{0}")]
    Options(String),
    /// No candidate meets the goal.
    #[error("{0}")]
    Infeasible(String),
    /// The encoder built a file the container rejects (a bug).
    #[error("internal error: the encoder built an invalid file ({0})")]
    Container(#[from] SibError),
}

/// The skeleton as the `skel` chunk carries it: channels name source DOFs.
fn skel_for_file(motion: &Motion, prep: &prep::Prepared) -> Option<(sibap::Skeleton, Vec<u8>)> {
    let skel = motion.skeleton.as_ref()?;
    let levels = kinematics::hierarchy_levels(skel);
    let mut skel = bridge::skeleton_to_file(skel);
    for j in &mut skel.joints {
        for c in &mut j.channels {
            c.dof = prep.source_of_motion[c.dof];
        }
    }
    // [ENC-9], R-SKEL-5: joint names in `skel` are unique, but BVH allows repeats.
    // The second and later joints with a used name get the first free `_2`, `_3`, ...
    let renamed = unique_joint_names(&mut skel.joints);
    if !renamed.is_empty() {
        let list: Vec<String> = renamed.iter().map(|(i, old, new)| format!("joint {i} {old:?} -> {new:?}")).collect();
        eprintln!("warning: repeated joint names made unique for the skel chunk: {}", list.join(", "));
    }
    // R-SKEL-3: a `cm_per_unit` that is not a positive normal number is stored as unknown.
    skel.cm_per_unit = skel.cm_per_unit.filter(|c| c.is_normal() && *c > 0.0);
    Some((skel, levels))
}

/// Rename the second and later joints whose name an earlier joint (or an earlier
/// rename) already uses, to `name_2`, `name_3`, ... (the first free suffix). Returns
/// `(index, old, new)` per renamed joint.
fn unique_joint_names(joints: &mut [sibap::skel::Joint]) -> Vec<(usize, String, String)> {
    use std::collections::HashSet;
    let mut used: HashSet<String> = joints.iter().map(|j| j.name.clone()).collect();
    let mut seen: HashSet<String> = HashSet::new();
    let mut renamed = Vec::new();
    for (i, j) in joints.iter_mut().enumerate() {
        if seen.insert(j.name.clone()) {
            continue;
        }
        let new = (2u64..)
            .map(|k| {
                // Keep within 255 bytes: shorten the base (at a char boundary) if needed.
                let suffix = format!("_{k}");
                let mut cut = j.name.len().min(255 - suffix.len());
                while !j.name.is_char_boundary(cut) {
                    cut -= 1;
                }
                format!("{}{suffix}", &j.name[..cut])
            })
            .find(|cand| !used.contains(cand))
            .expect("a free suffix exists");
        used.insert(new.clone());
        seen.insert(new.clone());
        renamed.push((i, std::mem::replace(&mut j.name, new.clone()), new));
    }
    renamed
}

/// The v1.0 encoder's `HEAD`: never a masked pose or sorted columns, so that its files
/// stay readable by every SIB decoder (1.0 and later; the point of `--v1`).
fn header(motion: &Motion, prep: &prep::Prepared, bits: u8, fdf: u16, nd: u16) -> FileHeader {
    FileHeader {
        version_minor: VERSION_MINOR,
        profile: prep.profile,
        columns_sorted: false,
        pose_masked: false,
        index_bits: bits,
        frame_rate: bridge::frame_rate_to_file(motion.frame_rate),
        frame_count: prep.n as u32,
        source_dofs: prep.source_dofs as u16,
        fdf,
        segment_frames: nd,
        column_order: prep.column_order.clone(),
        initial_pose: prep.initial_pose.clone(),
    }
}

/// The least the compact `HEAD` layouts (SIB 1.2's masked initial pose, SIB 1.3's
/// sorted columns) must save together for the predictive encoder to use them: below
/// this, a file that 1.1 readers can still read is worth more than the bytes. (A BAP
/// gesture saves 640-780 bytes; a motion-capture clip of 40-60 coded DOFs 80-120 bytes
/// of `column_order`, and a few more when its pose has zeros; a motion of fewer than
/// 32 coded DOFs and few zeros stays SIB 1.1.)
pub const MIN_LAYOUT_SAVING: usize = 64;

/// Which compact `HEAD` layouts a file uses (spec 4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HeadLayout {
    /// SIB 1.2 `POSE_MASKED` (R-HEAD-15).
    pub pose_masked: bool,
    /// SIB 1.3 `COLUMNS_SORTED` (R-HEAD-16).
    pub columns_sorted: bool,
}

/// The layout the predictive encoder gives a `HEAD` of `source_dofs` source DOFs,
/// initial pose `pose` and `coded_dofs` coded columns (which it can always sort: its
/// files have no float columns). When masking (`4` bytes per `+0.0` value, less the
/// `ceil(M/8)`-byte mask) and sorting (`2m` bytes of `column_order`) save
/// [`MIN_LAYOUT_SAVING`] bytes together, each that saves anything is used; else neither.
pub fn predictive_head_layout(source_dofs: usize, pose: &[f32], coded_dofs: usize) -> HeadLayout {
    let (mask, sort) = (pose_mask_saving(source_dofs, pose), 2 * coded_dofs);
    if mask + sort >= MIN_LAYOUT_SAVING {
        HeadLayout { pose_masked: mask > 0, columns_sorted: sort > 0 }
    } else {
        HeadLayout::default()
    }
}

/// `h` in `layout`, with the `version_minor` it then needs ([ENC-3]): 3 with sorted
/// columns, 2 with a masked pose only, else as it was; a reader too old for the
/// layout then fails with `BAD_FIELD` at `profile`, and the version explains why.
/// `h.column_order` must already be increasing when `layout` sorts.
pub(crate) fn with_head_layout(mut h: FileHeader, layout: HeadLayout) -> FileHeader {
    h.pose_masked = layout.pose_masked;
    h.columns_sorted = layout.columns_sorted;
    if layout.columns_sorted {
        h.version_minor = VERSION_MINOR_SORTED_COLUMNS;
    } else if layout.pose_masked {
        h.version_minor = VERSION_MINOR_MASKED_POSE;
    }
    h
}

/// Bytes a masked layout of `pose` (the first `source_dofs` values) saves: 4 per
/// `+0.0` value, less the `ceil(M/8)` bytes of the mask (0 when it saves nothing).
fn pose_mask_saving(source_dofs: usize, pose: &[f32]) -> usize {
    let src = source_dofs.min(pose.len());
    let plus_zeros = pose[..src].iter().filter(|v| v.to_bits() == 0).count();
    (4 * plus_zeros).saturating_sub(source_dofs.div_ceil(8))
}

/// Bytes the predictive encoder's `HEAD` spends on `column_order` and the initial
/// pose, in the layout it would choose for them.
pub(crate) fn predictive_head_variable_bytes(source_dofs: usize, pose: &[f32], coded_dofs: usize) -> usize {
    let layout = predictive_head_layout(source_dofs, pose, coded_dofs);
    let order = if layout.columns_sorted { 0 } else { 2 * coded_dofs };
    let pose_bytes = 4 * source_dofs - if layout.pose_masked { pose_mask_saving(source_dofs, pose) } else { 0 };
    order + pose_bytes
}

/// The exact size of a file from its parts (spec section 10, plus the `skel` chunk):
/// `56 + ceil(M/8) + 2m + 4M + skel + Σ (12 + payload_s)`, with a masked initial pose
/// `56 + 2·ceil(M/8) + 2m + 4p + skel + Σ (12 + payload_s)`.
pub fn predicted_size(file: &SibFile) -> u64 {
    use sibap::format::{CHUNK_OVERHEAD, FILE_CONSTANT, HEAD_FIXED};
    let h = &file.header;
    let skel = file.skeleton.as_ref().map_or(0, |(s, l)| CHUNK_OVERHEAD + sibap::skel::write_skel(s, l).map_or(0, |p| p.len()));
    let segs: usize = file.segments.iter().map(|s| CHUNK_OVERHEAD + s.payload_len(h)).sum();
    // FILE_CONSTANT counts HEAD's fixed fields; head_payload_len counts them too.
    (FILE_CONSTANT - HEAD_FIXED + h.head_payload_len() + skel + segs) as u64
}

/// Decoded frames (`n * M`, source DOF order) in the motion's column layout.
fn motion_layout(prep: &prep::Prepared, motion_dofs: usize, decoded: &[f32]) -> Vec<f32> {
    let big_m = prep.source_dofs;
    let mut out = vec![0f32; prep.n * motion_dofs];
    for i in 0..prep.n {
        for (c, &s) in prep.source_of_motion.iter().enumerate() {
            out[i * motion_dofs + c] = decoded[i * big_m + s];
        }
    }
    out
}

/// The options both encoders share: `--nd` and `--anchor-every` are at least 1.
fn check_segment_options(segment_frames: Option<u16>, anchor_every: Option<u32>) -> Result<(), EncodeError> {
    if segment_frames == Some(0) {
        return Err(EncodeError::Options("--nd must be at least 1".into()));
    }
    if anchor_every == Some(0) {
        return Err(EncodeError::Options("--anchor-every must be at least 1".into()));
    }
    Ok(())
}

/// An error bound (`--max-def-cm`, `--max-error-cm`) is a finite number >= 0.
fn check_bound(x: f64) -> Result<(), EncodeError> {
    if x >= 0.0 && x.is_finite() {
        Ok(())
    } else {
        Err(EncodeError::Options(format!("the error bound {x} must be a number >= 0")))
    }
}

/// Points a skeleton's error measure counts: every joint, and every BVH End Site.
fn measured_points(motion: &Motion) -> u128 {
    motion.skeleton.as_ref().map_or(0, |s| {
        let end_sites = if s.convention == sibap_motion::Convention::Bvh { s.joints.iter().filter(|j| j.end_site.is_some()).count() } else { 0 };
        (s.joints.len() + end_sites) as u128
    })
}

/// An upper estimate, in bytes, of the heap [`encode`] needs for `motion` beyond the
/// motion itself, without the search's optional speed-ups (the original's stored
/// positions, the bounds and their frame cache: each is built only when it fits in
/// the rest of [`Settings::memory_budget_bytes`]). Per input value
/// (frame x DOF): the coded columns (4), the float lane's values and reconstruction
/// (8), an index lane being built with its scratch (24: the lane's codes and
/// reconstruction, 6, or the segment's pool of differences and its sorted runs, 12,
/// with room to spare), the decoded frames in both layouts and the file (4 + 4 + 4); in a search,
/// the float lane of every `K` tried (8 each, 16 in open loop), the index-lane cache
/// (6 per value and lane, at most its cap), and one more index lane with its scratch
/// per search thread beyond the first.
/// Per joint: the skeleton copies and pose buffers (~512). The error reference
/// borrows the motion's values.
pub fn estimated_peak_bytes(motion: &Motion, opts: &EncodeOptions) -> u64 {
    let n = motion.frame_count() as u128;
    let md = motion.dof_count() as u128;
    let values = n * md;
    let source_dofs = motion.bap_ids.as_ref().and_then(|ids| ids.iter().max()).map_or(md, |&m| m as u128);
    let points = measured_points(motion);
    let mut total = values * (4 + 8 + 24 + 4 + 4) + 4 * source_dofs * n;
    if opts.goal.is_some() {
        // The K ladder of an error bound has 6 values; the coarse-to-fine search holds
        // at most 2 contexts at once, the exact search (short clips) all of them and
        // the bisection's 2 more.
        let ks = match opts.k {
            Some(_) => 1,
            None => 6 + 2,
        };
        // The lane cache holds index lanes (6 bytes per value each) up to its cap.
        let nds = if opts.segment_frames.is_some() { 1 } else { n.max(1) };
        // Per K: the float lane's values and reconstruction (8; a search keeps the
        // reconstruction and a bit per value), and in open loop the emitted
        // differences (8).
        let per_k = if opts.settings.loop_mode == LoopMode::Open { 8 + 8 } else { 8 };
        let threads = search::threads() as u128;
        total += values * per_k * ks + (6 * values * ks * nds).min(search::LANE_CACHE_BYTES as u128) + 24 * values * (threads - 1);
    }
    total += 512 * points + 64 * md + (1 << 20);
    total.min(u64::MAX as u128) as u64
}

/// The most the search's optional speed-ups take on top of [`estimated_peak_bytes`]
/// (each is built only when it fits in what the budget leaves, so the budget holds
/// either way): the original's stored positions, the error bounds' model and their
/// frame cache. 0 without a search goal.
pub fn search_speedup_bytes(motion: &Motion, opts: &EncodeOptions) -> u64 {
    if opts.goal.is_none() {
        return 0;
    }
    let stored = sibap_motion::metrics::stored_position_bytes(motion).unwrap_or(0);
    stored.saturating_add(bounds::Linearization::estimated_bytes(motion)).saturating_add(bounds::Linearization::cache_bytes(motion))
}

/// The up-front memory check of both encoders: `estimate` (bytes) within `budget`.
fn check_memory(motion: &Motion, estimate: u64, budget: u64) -> Result<(), EncodeError> {
    if estimate <= budget {
        return Ok(());
    }
    Err(EncodeError::Input(format!(
        "encoding this motion ({} frames x {} DOFs, {} measured points) needs an estimated {estimate} bytes of memory, over the memory budget of {budget} bytes; raise the budget (--memory-budget, Settings::memory_budget_bytes) or encode a shorter motion",
        motion.frame_count(),
        motion.dof_count(),
        measured_points(motion),
    )))
}

/// Encode `motion` (see the module documentation and `docs/encoder.md`).
pub fn encode(motion: &Motion, opts: &EncodeOptions) -> Result<Encoded, EncodeError> {
    let start = Instant::now();
    let settings = opts.settings.clone();
    if settings.bits == 0 || settings.bits > MAX_INDEX_BITS {
        return Err(EncodeError::Options(format!("--bits {} is outside 1..=16", settings.bits)));
    }
    if let Some(k) = opts.k {
        if !(k >= 0.0 && k.is_finite()) {
            return Err(EncodeError::Options(format!("--k {k} must be a finite number >= 0")));
        }
    }
    check_segment_options(opts.segment_frames, settings.anchor_every)?;
    if let Some(r) = settings.rqt {
        if !(r > 0.0 && r.is_finite()) {
            return Err(EncodeError::Options(format!("--rqt {r} must be a positive number")));
        }
    }
    match opts.goal {
        Some(Goal::MinMerit { max_ratio }) if !(max_ratio > 0.0) => {
            return Err(EncodeError::Options(format!("--max-ratio {max_ratio} must be a positive number")))
        }
        Some(Goal::MaxDefCm(x)) | Some(Goal::MaxErrorCm(x)) => check_bound(x)?,
        None if opts.fdf.is_none() || opts.segment_frames.is_none() => {
            return Err(EncodeError::Options("fixed parameters need both --fdf and --nd (or give a search goal)".into()))
        }
        _ => {}
    }
    // Only files the default decoder accepts, unless asked; refused before any work.
    let mut limits_raised = portable::check_motion(motion, settings.portability)?;
    // Memory: refused up front when the estimate is over the budget.
    let estimate = estimated_peak_bytes(motion, opts);
    check_memory(motion, estimate, settings.memory_budget_bytes)?;
    let bounds_budget = settings.memory_budget_bytes - estimate;
    let prep = prep::Prepared::new(motion, settings.variant)?;
    let m = prep.m();
    let width = index_width(settings.bits);
    let skeleton = skel_for_file(motion, &prep);

    // F, n_d and K: fixed or searched.
    let fdf_fixed = opts.fdf.map(|f| f.min(m as u16));
    let nd_max = prep.max_segment_frames();
    // The search's evaluator holds the reference motion the final file is measured
    // against too; without a search it is built below.
    let mut evaluator = None;
    let search_outcome = match opts.goal {
        Some(goal) => {
            let eval = &*evaluator.insert(evaluate::Evaluator::new(motion, opts.search != SearchMode::Exhaustive, bounds_budget)?);
            let scale = match (goal, eval.cm_per_unit) {
                (Goal::MinMerit { .. }, _) => 1.0,
                (_, Some(cm)) => cm,
                (_, None) => 1.0,
            };
            let empty = SibFile { header: header(motion, &prep, settings.bits, 0, 1), skeleton: skeleton.clone(), segments: Vec::new(), ancillary: Vec::new() };
            let constant = empty.to_bytes_unchecked().len() as u64;
            let ks = match (opts.k, goal) {
                (None, Goal::MaxDefCm(_) | Goal::MaxErrorCm(_)) => k_ladder(settings.variant, goal, eval.reference.item_names().len()),
                (k, _) => vec![k.unwrap_or(DEFAULT_K)],
            };
            let space = SearchSpace {
                ks,
                fdfs: match fdf_fixed {
                    Some(f) => vec![f],
                    None => (0..=m as u16).collect(),
                },
                nds: match opts.segment_frames {
                    Some(nd) => vec![nd],
                    None => (1..=nd_max).collect(),
                },
            };
            let searcher = search::Searcher { prep: &prep, settings: &settings, eval, constant, width, scale, long_lane_gate: Default::default() };
            Some(search::run(&searcher, &space, &goal, opts.search)?)
        }
        _ => None,
    };
    let (fdf, nd, k) = match &search_outcome {
        Some(o) => (o.fdf, o.segment_frames, o.k),
        None => (fdf_fixed.unwrap_or(0), opts.segment_frames.unwrap_or(1), opts.k.unwrap_or(DEFAULT_K)),
    };

    // The file, and in closed loop the open-loop coding at the same parameters.
    let owned_reference;
    let reference = match &evaluator {
        Some(e) => &e.reference,
        None => {
            // Two measurements at most: the original is posed again for each rather
            // than stored (same reports, 4 bytes per value).
            owned_reference = sibap_motion::metrics::Reference::new_unstored(motion)
                .map_err(|e| EncodeError::Input(format!("{e}; the motion's skeleton cannot be posed")))?;
            &owned_reference
        }
    };
    let built = build(motion, &prep, &settings, reference, skeleton.clone(), k, fdf, nd)?;
    let mut open_loop_kept = false;
    // Fixed parameters in closed loop: never worse than open loop at the same parameters.
    // (A search's file is always its chosen candidate, so the guard does not apply.)
    let built = if settings.loop_mode == LoopMode::Closed && opts.goal.is_none() {
        // The closed-loop frames are set aside while the alternative is built (memory:
        // one decoded copy at a time) and decoded again if they are kept.
        let mut built = built;
        built.decoded = Vec::new();
        built.decoded_motion = Vec::new();
        let open_settings = Settings { loop_mode: LoopMode::Open, ..settings.clone() };
        let alt = build(motion, &prep, &open_settings, reference, skeleton, k, fdf, nd)?;
        if alt.report.def < built.report.def {
            open_loop_kept = true;
            alt
        } else {
            drop(alt);
            built.decoded = built.file.frames();
            built.decoded_motion = motion_layout(&prep, motion.dof_count(), &built.decoded);
            built
        }
    } else {
        built
    };
    let Built { file, bytes, decoded, decoded_motion, report, zero_share, chunks_raised } = built;
    limits_raised.extend(chunks_raised);
    let stats = Stats {
        frames: prep.n,
        motion_dofs: motion.dof_count(),
        coded_dofs: m,
        static_dofs: prep.static_columns.len(),
        raw_bytes: prep.raw_bytes(),
        segments: file.segments.len(),
        sparse_segments: file.segments.iter().filter(|s| s.mode() == sibap::CodingMode::Sparse).count(),
        anchors: file.segments.iter().filter(|s| s.anchor.is_some()).count(),
        zero_share,
        open_loop_kept,
        search: search_outcome,
        seconds: start.elapsed().as_secs_f64(),
    };
    Ok(Encoded {
        file,
        bytes,
        params: Params { fdf, segment_frames: nd, bits: settings.bits, k, global_step: None },
        settings,
        decoded,
        decoded_motion,
        report,
        stats,
        limits_raised,
    })
}

/// One finished encoding.
struct Built {
    file: SibFile,
    bytes: Vec<u8>,
    decoded: Vec<f32>,
    decoded_motion: Vec<f32>,
    report: ErrorReport,
    zero_share: f64,
    /// Chunk sizes past the default limit ([`portable::check_file`]).
    chunks_raised: Vec<String>,
}

#[allow(clippy::too_many_arguments)]
fn build(
    motion: &Motion,
    prep: &prep::Prepared,
    settings: &Settings,
    reference: &sibap_motion::metrics::Reference,
    skeleton: Option<(sibap::Skeleton, Vec<u8>)>,
    k: f64,
    fdf: u16,
    nd: u16,
) -> Result<Built, EncodeError> {
    let m = prep.m();
    let mut kc = search::KContext::new(prep, settings, k);
    // Memory: the file reads the float lane of columns `0..F` only, and the open-loop
    // values only while the index lane is built.
    kc.float.keep_columns(fdf as usize);
    let il = kc.index_lane(prep, settings, nd);
    kc.open = None;
    let head = header(motion, prep, settings.bits, fdf, nd);
    let segments = assemble::build_segments(prep, &kc.float, &il, &head, settings.anchor_every);
    let f = fdf as usize;
    let zeros: usize =
        (0..m)
            .map(|j| {
                if j < f {
                    kc.float.values[j].iter().filter(|&&v| v == 0.0).count()
                } else {
                    il.codes[j].iter().filter(|&&c| c == indexing::ZERO_CODE).count()
                }
            })
            .sum();
    // The lanes are done with: freed before the file is decoded (memory).
    drop((kc, il));
    let file = SibFile { header: head, skeleton, segments, ancillary: Vec::new() };
    let mut chunks_raised = Vec::new();
    portable::check_file(&file, settings.portability, &mut chunks_raised)?;
    let bytes = file.write_with(&portable::write_limits(settings.portability))?;
    let decoded = file.frames();
    let decoded_motion = motion_layout(prep, motion.dof_count(), &decoded);
    let report = reference.measure(&decoded_motion);
    let total_values = prep.n.saturating_sub(1) * m;
    let zero_share = if total_values == 0 { 0.0 } else { zeros as f64 / total_values as f64 };
    Ok(Built { file, bytes, decoded, decoded_motion, report, zero_share, chunks_raised })
}
