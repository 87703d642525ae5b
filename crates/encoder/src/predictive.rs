//! The encoder of coding mode 2, *predictive* (SIB 1.1, spec 5.3; `docs/encoder.md`
//! section 12).
//!
//! Where modes 0/1 spend one table index per value, this mode quantizes, per coded
//! column, the residual against a prediction from the decoder's own last two values
//! with a uniform step, and entropy-codes the residuals with one of the spec's 240
//! static models per column and segment. Three choices make it small:
//!
//! - **weighted steps**: column `j` gets step `g / w_j`, `w_j` being how far a unit
//!   of the DOF moves the joints the goal measures: under a DEF bound the
//!   root-sum-square over the measured joints ([`StepWeights::Def`]), so every DOF
//!   contributes about the same squared joint-position error (weighting by the
//!   largest lever arm alone, as the first SIB 1.1 encoder did, gave files 1.25x
//!   larger at the same DEF: docs/results.md); under a max-error bound the largest
//!   lever arm ([`StepWeights::LeverArm`]). One global `g` is searched (bisection on
//!   its logarithm) for the goal;
//! - **closed loop**: residuals are taken against the reconstruction, bit for bit the
//!   decoder's binary32 arithmetic, so errors never accumulate;
//! - **per column and segment**, the predictor (previous value, half slope, slope)
//!   with the fewest bits and the model that codes its residuals in the fewest bits.

use super::prep::Prepared;
use super::{portable, skel_for_file, EncodeError, Encoded, Goal, LoopMode, Params, Portability, Settings, Stats, Variant};
use sibap::format::{VERSION_MINOR, VERSION_MINOR_MASKED_POSE, VERSION_MINOR_PREDICTIVE, VERSION_MINOR_PREFIX, VERSION_MINOR_SORTED_COLUMNS};
use sibap::predictive::{frequency, step_of_code, symbol_of, ColumnCoding, Predictor, ResidualCoder, MAX_ABS_RESIDUAL, MODEL_COUNT, PROB_BITS, SYMBOLS};
use sibap::{FileHeader, Segment, SegmentBody, SibFile};
use sibap_motion::metrics::{ErrorReport, Reference, Space};
use sibap_motion::Motion;
use std::time::Instant;

/// Segment length of the predictive encoder: 4 s at 120 fps. Longer segments share
/// model bytes over more values; shorter ones adapt the models faster.
pub const DEFAULT_SEGMENT_FRAMES: u16 = 480;
/// The goal when none is given: DEF at most 2 cm (the v1 encoder's default goal lands
/// at 1.4-3.8 cm on the CMU corpus, `docs/results.md`).
pub const DEFAULT_DEF_CM: f64 = 2.0;

/// Rounding offset of the quantizer: `|q| = floor(|t| + 0.5 - DEAD_ZONE)`. Rounding
/// slightly toward zero puts more residuals in the cheap zero bin; the step search
/// then makes up the error. 0.15 was 0-5 % smaller than plain rounding at the same DEF
/// on CMU 35_01 and 49_18 (0.3 was worse on both).
pub const DEAD_ZONE: f64 = 0.15;

/// What [`encode_predictive`] needs.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PredictiveOptions {
    /// `MaxDefCm` or `MaxErrorCm`; `None`: `MaxDefCm(DEFAULT_DEF_CM)`.
    pub goal: Option<Goal>,
    /// Fixed global step `g` (joint displacement per quantization step, in the motion's
    /// length unit) instead of a goal.
    pub global_step: Option<f64>,
    pub segment_frames: u16,
    /// Anchor every N-th segment (for seeking).
    pub anchor_every: Option<u32>,
    /// Heap the encoder may use, in bytes: a motion whose estimate
    /// ([`estimated_peak_bytes`]) is larger is refused before any work. (Not
    /// serialised: it changes no output.)
    #[serde(skip)]
    pub memory_budget_bytes: u64,
    /// Whether the file may go past the default decoder limits (spec 8, [ENC-2]).
    pub portability: Portability,
    /// How the global step is shared out among the columns.
    pub step_weights: StepWeights,
    /// Whether columns may get their own steps where the error splits by column.
    pub step_allocation: StepAllocation,
    /// How the residuals are coded: mode 2's rANS (the default: the smaller file) or
    /// mode 3's prefix codes (SIB 1.4: about 7 % larger, several times fewer
    /// instructions to decode). The residuals are the same either way.
    pub coder: ResidualCoder,
}

/// Where the columns' steps come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub enum StepAllocation {
    /// One global step `g`, column `j` quantized at `g / w_j` ([`StepWeights`]) with
    /// the default dead zone, from the motion's own frame 0.
    Global,
    /// In angle space (no skeleton: DEF and max error are sums and maxima over
    /// columns), each column's step, dead zone and initial value chosen for the
    /// fewest bits under the bound (a Lagrangian over the columns, `docs/encoder.md`
    /// section 12), kept when it is estimated smaller than [`StepAllocation::Global`];
    /// with a skeleton, [`StepAllocation::Global`]. A fixed `global_step` always
    /// means [`StepAllocation::Global`].
    #[default]
    PerColumn,
}

impl Default for PredictiveOptions {
    fn default() -> Self {
        PredictiveOptions {
            goal: None,
            global_step: None,
            segment_frames: DEFAULT_SEGMENT_FRAMES,
            anchor_every: None,
            memory_budget_bytes: super::DEFAULT_MEMORY_BUDGET,
            portability: Portability::DefaultLimits,
            step_weights: StepWeights::ForGoal,
            step_allocation: StepAllocation::PerColumn,
            coder: ResidualCoder::Rans,
        }
    }
}

/// An upper estimate, in bytes, of the heap [`encode_predictive`] needs for `motion`
/// beyond the motion itself. Per input value (frame x DOF): the coded columns (4),
/// one coding's residuals, reconstruction and decoded motion (4 + 4 + 4), the file's
/// residuals (4) and bytes (at most 4), the decoded frames (4 per source value), and
/// the error reference's stored positions (at most
/// [`sibap_motion::metrics::MATERIALIZED_BYTES_PER_VALUE`]; a reference that poses the
/// original per frame borrows its values). Per joint: the skeleton copies and pose
/// buffers (~512).
pub fn estimated_peak_bytes(motion: &Motion) -> u64 {
    let n = motion.frame_count() as u128;
    let md = motion.dof_count() as u128;
    let values = n * md;
    let source_dofs = motion.bap_ids.as_ref().and_then(|ids| ids.iter().max()).map_or(md, |&m| m as u128);
    let points = super::measured_points(motion);
    let stored = motion.skeleton.is_some() && sibap_motion::metrics::stores_positions(points as usize, md as usize);
    let reference = if stored { sibap_motion::metrics::MATERIALIZED_BYTES_PER_VALUE as u128 * values } else { 0 };
    let total = values * (4 + 12 + 4 + 4) + 4 * source_dofs * n + reference + 512 * points + 64 * md + (1 << 20);
    total.min(u64::MAX as u128) as u64
}

/// How one coded column is quantized: the step (its `step_code`) and the rounding
/// offset of the quantizer (`|q| = floor(|t| + 0.5 - dead_zone)`). The dead zone is
/// the encoder's choice alone: the decoder sees only the residuals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Quantizer {
    pub step_code: u8,
    pub dead_zone: f64,
}

/// One column of one segment, coded.
pub(crate) struct CodedColumn {
    pub coding: ColumnCoding,
    pub residuals: Vec<i32>,
    /// Reconstructed values of the segment's rows.
    pub recon: Vec<f32>,
    /// Bits of the residuals under the chosen model (symbols and raw escape bits),
    /// as the encoder estimates them (0 for model 0).
    pub bits: f64,
}

/// Closed-loop quantization of `x` (the segment's rows of one column) from the
/// decoder's value `start` before the first row.
fn quantize(x: &[f32], start: f32, step: f32, predictor: Predictor, dead_zone: f64) -> (Vec<i32>, Vec<f32>) {
    let (mut p1, mut p2) = (start, start);
    let mut q_out = Vec::with_capacity(x.len());
    let mut recon = Vec::with_capacity(x.len());
    for &v in x {
        let p = predictor.predict(p1, p2);
        let t = (v as f64 - p as f64) / step as f64;
        let q = t.signum() * (t.abs() + 0.5 - dead_zone).floor().max(0.0);
        let q = if q.is_finite() { q.clamp(-(MAX_ABS_RESIDUAL as f64), MAX_ABS_RESIDUAL as f64) as i32 } else { 0 };
        let r = p + q as f32 * step; // exactly the decoder's binary32 operations
        q_out.push(q);
        recon.push(r);
        p2 = p1;
        p1 = r;
    }
    (q_out, recon)
}

fn histogram(q: &[i32]) -> ([u32; SYMBOLS], f64) {
    let mut counts = [0u32; SYMBOLS];
    let mut raw = 0f64;
    for &v in q {
        let (s, bits, _) = symbol_of(v);
        counts[s] += 1;
        raw += bits as f64;
    }
    (counts, raw)
}

/// Code length in bits of every symbol under every model, `-log2(f / 2^15)`.
fn code_lengths() -> &'static [[f32; SYMBOLS]] {
    static TABLE: std::sync::OnceLock<Vec<[f32; SYMBOLS]>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| (1..MODEL_COUNT as u8).map(|id| std::array::from_fn(|s| code_length_bits(id, s) as f32)).collect())
}

/// The model (1-based id) that codes `counts` in the fewest bits, and those bits.
/// (The same choice in the step search and in the file, so the file's error is the
/// error the search measured.)
fn best_model(counts: &[u32; SYMBOLS]) -> (u8, f64) {
    let used: Vec<(usize, f32)> = counts.iter().enumerate().filter(|(_, &c)| c > 0).map(|(s, &c)| (s, c as f32)).collect();
    let mut best = (1u8, f64::INFINITY);
    for (i, lengths) in code_lengths().iter().enumerate() {
        let bits: f32 = used.iter().map(|&(s, c)| c * lengths[s]).sum();
        if (bits as f64) < best.1 {
            best = (i as u8 + 1, bits as f64);
        }
    }
    best
}

/// Code one column of one segment: every predictor, the cheapest kept.
pub(crate) fn code_column(x: &[f32], start: f32, quantizer: Quantizer) -> CodedColumn {
    let step_code = quantizer.step_code;
    let step = step_of_code(step_code);
    let mut best: Option<(f64, CodedColumn)> = None;
    for predictor in Predictor::ALL {
        let (residuals, recon) = quantize(x, start, step, predictor, quantizer.dead_zone);
        let (counts, raw) = histogram(&residuals);
        let (model, bits) = if residuals.iter().all(|&q| q == 0) {
            (0, 0.0)
        } else {
            let (id, bits) = best_model(&counts);
            (id, bits + raw)
        };
        if best.as_ref().is_none_or(|b| bits < b.0) {
            best = Some((bits, CodedColumn { coding: ColumnCoding { step_code, predictor, model }, residuals, recon, bits }));
        }
    }
    best.expect("three predictors").1
}

/// A whole coding at one global step: every segment's columns, and the reconstruction
/// in the motion's layout.
struct Coding {
    /// The decoder's initial value of every coded column (frame 0): the motion's,
    /// or +0.0 where the step allocation gave it up (`step_allocation`).
    starts: Vec<f32>,
    /// Per segment: its row count and its columns.
    segments: Vec<(usize, Vec<CodedColumn>)>,
    decoded_motion: Vec<f32>,
}

/// The motion's own frame 0 as every coded column's initial value.
fn exact_starts(prep: &Prepared) -> Vec<f32> {
    prep.cols.iter().map(|c| c[0]).collect()
}

fn code_all(prep: &Prepared, motion: &Motion, quantizers: &[Quantizer], starts: &[f32], nd: usize) -> Coding {
    let (n, m) = (prep.n, prep.m());
    let md = motion.dof_count();
    // Static columns keep frame 0's value, as the decoder's initial pose does.
    let mut decoded_motion = vec![0f32; n * md];
    for &c in &prep.static_columns {
        for i in 0..n {
            decoded_motion[i * md + c] = motion.values[c];
        }
    }
    let mut segments = Vec::new();
    let mut last = starts.to_vec();
    for (j, &c) in prep.coded.iter().enumerate() {
        decoded_motion[c] = starts[j];
    }
    let mut first = 1;
    while first < n {
        let end = (first + nd).min(n);
        let cols: Vec<CodedColumn> = (0..m).map(|j| code_column(&prep.cols[j][first..end], last[j], quantizers[j])).collect();
        for (j, col) in cols.iter().enumerate() {
            last[j] = *col.recon.last().expect("a segment has rows");
            let c = prep.coded[j];
            for (r, &v) in col.recon.iter().enumerate() {
                decoded_motion[(first + r) * md + c] = v;
            }
        }
        segments.push((end - first, cols));
        first = end;
    }
    Coding { starts: starts.to_vec(), segments, decoded_motion }
}

/// Summed error (over frames and columns) of the static columns, which keep frame 0's value.
fn static_error(prep: &Prepared, motion: &Motion) -> f64 {
    let md = motion.dof_count();
    prep.static_columns.iter().map(|&c| (0..prep.n).map(|i| (f64::from(motion.values[i * md + c]) - f64::from(motion.values[c])).abs()).sum::<f64>()).sum()
}

/// Which coded columns go into the file. A column whose residuals are all 0 in every
/// segment never leaves its initial value (each segment starts with P2 = P1, so every
/// predictor then predicts P1, and `P1 + 0 * step` is P1): it decodes exactly as an
/// uncoded DOF, which costs no `column_order` entry and no column parameters, so it
/// is left out; the frames are the same bit for bit. Except from -0.0: `-0.0 + 0.0`
/// is +0.0, so the coded column outputs +0.0 where an uncoded one keeps -0.0.
fn kept_columns(coding: &Coding) -> Vec<bool> {
    (0..coding.starts.len()).map(|j| column_kept(coding.starts[j], coding.segments.iter().any(|(_, cols)| cols[j].coding.model != 0))).collect()
}

/// Whether a column that starts at `start` goes into the file: when some segment codes
/// residuals for it (`any_model`), or when it starts at -0.0 ([`kept_columns`]).
pub(crate) fn column_kept(start: f32, any_model: bool) -> bool {
    any_model || start.to_bits() == (-0.0f32).to_bits()
}

/// The header's initial pose `X[0]` (source DOF order) of a coding.
fn initial_pose(prep: &Prepared, starts: &[f32]) -> Vec<f32> {
    let mut pose = prep.initial_pose.clone();
    for (&src, &v) in prep.column_order.iter().zip(starts) {
        pose[src as usize] = v;
    }
    pose
}

/// Estimated bits of a coding where codings differ: every kept column's residual bits
/// and parameters (3 bytes per segment), and `column_order` and the initial pose as
/// the header will store them.
fn coding_bits(prep: &Prepared, coding: &Coding) -> f64 {
    let segments = coding.segments.len();
    let kept = kept_columns(coding);
    let columns: f64 = (0..prep.m())
        .map(|j| {
            let residual: f64 = coding.segments.iter().map(|(_, cols)| cols[j].bits).sum();
            residual + if kept[j] { fixed_column_bits(segments) } else { 0.0 }
        })
        .sum();
    let head = super::predictive_head_variable_bytes(prep.source_dofs, &initial_pose(prep, &coding.starts), kept.iter().filter(|&&k| k).count());
    columns + 8.0 * head as f64
}

/// Bits a kept column costs whatever its residuals: its 3-byte parameters in each of
/// `segments` segments (spec 5.3). (Its `column_order` entry, 2 bytes unless the
/// columns are sorted, is counted with the header.)
pub(crate) fn fixed_column_bits(segments: usize) -> f64 {
    (24 * segments) as f64
}

/// The quantizers of global step `g`: column `j` gets step `g / w_j` and the default dead zone.
fn steps_for(weights: &[f64], g: f64) -> Vec<Quantizer> {
    weights.iter().map(|&s| Quantizer { step_code: code_of_step(g / s.max(1e-3)), dead_zone: DEAD_ZONE }).collect()
}

/// Most frames [`step_weights`] poses per DOF (evenly spaced over the clip): the
/// weights are averages over poses, and 32 poses of a clip pin them to a few percent.
const WEIGHT_FRAMES: usize = 32;
/// Most poses (coded DOFs x sampled frames, each one forward-kinematics pass over
/// the skeleton) [`step_weights`] spends on DEF weights, scaled by the skeleton's
/// points; past it the lever-arm sensitivities are used, so that preparing a huge
/// skeleton stays linear in its size.
const WEIGHT_WORK: u64 = 1 << 26;

/// How each coded column's step is scaled: the step of column `j` is `g / w_j`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub enum StepWeights {
    /// The weights that suit the goal: [`StepWeights::Def`] for a DEF bound (DEF sums
    /// the error of every joint), [`StepWeights::LeverArm`] for a max-error bound (it
    /// bounds the worst joint, and the lever arm bounds how far a DOF can move it).
    /// With the default max-error bound of `sibap encode` (0.25 cm), DEF weights made
    /// the AMC corpus 5 % larger; with DEF bounds they make it 1.25x smaller.
    #[default]
    ForGoal,
    /// `w_j` = the DOF's first-order DEF weight
    /// ([`sibap_motion::kinematics::dof_def_weights`]): the root-sum-square over the
    /// measured joints of how far a unit of the DOF moves each. Lever-arm weights
    /// when the skeleton is too large to weigh (or in angle space, where every
    /// weight is 1).
    Def,
    /// `w_j` = the DOF's largest lever arm ([`Prepared::sensitivity`]), the
    /// allocation of SIB 1.1's first encoder for every goal: it ignores how many
    /// joints a DOF moves, so under a DEF bound it gives a wrist the precision of a
    /// hip (`examples/predictive_ratio.rs --weights lever` measures the difference).
    LeverArm,
}

/// The per-column weights `w_j` of `which` (one per coded column, finite, > 0 where
/// the DOF moves a measured point).
fn step_weights(motion: &Motion, prep: &Prepared, which: StepWeights, goal: Goal) -> Vec<f64> {
    let lever = || prep.sensitivity.clone();
    let which = match (which, goal) {
        (StepWeights::ForGoal, Goal::MaxDefCm(_)) => StepWeights::Def,
        (StepWeights::ForGoal, _) => StepWeights::LeverArm,
        (w, _) => w,
    };
    if which == StepWeights::LeverArm {
        return lever();
    }
    let points = super::measured_points(motion) as u64;
    let n = prep.n;
    let frames: Vec<usize> = if n <= WEIGHT_FRAMES { (0..n).collect() } else { (0..WEIGHT_FRAMES).map(|i| i * (n - 1) / (WEIGHT_FRAMES - 1)).collect() };
    let work = (prep.m() as u64).saturating_mul(frames.len() as u64).saturating_mul(points.max(1));
    if work > WEIGHT_WORK {
        return lever();
    }
    match sibap_motion::kinematics::dof_def_weights(motion, &prep.coded, &frames) {
        Some(w) if w.iter().all(|v| v.is_finite()) => w,
        _ => lever(),
    }
}

/// The goal's value in the report's units: DEF or max error, in cm when the scale is known.
fn goal_value(goal: Goal, r: &ErrorReport) -> f64 {
    match goal {
        Goal::MaxDefCm(_) => r.def_cm.unwrap_or(r.def),
        _ => r.max_error_cm.unwrap_or(r.max_error),
    }
}

/// Encode `motion` with predictive segments only (SIB 1.1).
pub fn encode_predictive(motion: &Motion, opts: &PredictiveOptions) -> Result<Encoded, EncodeError> {
    let start = Instant::now();
    let goal = opts.goal.unwrap_or(Goal::MaxDefCm(DEFAULT_DEF_CM));
    let bound = match goal {
        Goal::MaxDefCm(x) | Goal::MaxErrorCm(x) => x,
        Goal::MinMerit { .. } => return Err(EncodeError::Options("--predictive takes --max-def-cm or --max-error-cm, not --max-ratio".into())),
    };
    super::check_bound(bound)?;
    super::check_segment_options(Some(opts.segment_frames), opts.anchor_every)?;
    if let Some(g) = opts.global_step {
        if !(g > 0.0 && g.is_finite()) {
            return Err(EncodeError::Options(format!("the global step {g} must be a positive number")));
        }
    }
    // Only files the default decoder accepts, unless asked; then memory. Both before any work.
    let mut limits_raised = portable::check_motion(motion, opts.portability)?;
    super::check_memory(motion, estimated_peak_bytes(motion), opts.memory_budget_bytes)?;
    let prep = Prepared::new(motion, Variant::Improved)?;
    let reference = Reference::new(motion).map_err(|e| EncodeError::Input(format!("{e}; the motion's skeleton cannot be posed")))?;
    let nd = (opts.segment_frames as usize).min(prep.n.saturating_sub(1).max(1));
    let weights = step_weights(motion, &prep, opts.step_weights, goal);

    // The largest global step that meets the goal: bisection on log2(g). Steps are
    // quantized in ratios of 2^(1/8), but each column's code changes at its own g, so
    // the bracket is narrowed to 1/128 (every eighth column or so moves per step).
    let g = match opts.global_step {
        Some(g) => g,
        None => {
            let meets = |lg: f64| {
                let c = code_all(&prep, motion, &steps_for(&weights, lg.exp2()), &exact_starts(&prep), nd);
                goal_value(goal, &reference.measure(&c.decoded_motion)) <= bound
            };
            // Coarse scan down from the largest step, then bisection. (Not bisection
            // from the finest step: when steps are so fine that residuals hit the 2^24
            // limit, the error grows again, e.g. for BAP integer units.)
            let mut hi = 12.0f64;
            let mut lo = hi - 2.0;
            while !meets(lo) {
                hi = lo;
                lo -= 2.0;
                if lo < -24.0 {
                    return Err(EncodeError::Infeasible(format!("no predictive coding meets the bound {bound} (tried global steps down to 2^-24)")));
                }
            }
            while hi - lo > 1.0 / 128.0 {
                let mid = 0.5 * (lo + hi);
                if meets(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo.exp2()
        }
    };
    let steps = steps_for(&weights, g);
    let mut coding = code_all(&prep, motion, &steps, &exact_starts(&prep), nd);
    let mut report = reference.measure(&coding.decoded_motion);
    // Without a skeleton, DEF and max error split by column, and per-column steps
    // beat the global one (`step_allocation`). Kept only when it meets the goal as
    // measured and is estimated smaller.
    if reference.space() == Space::Angle && opts.global_step.is_none() && opts.step_allocation == StepAllocation::PerColumn {
        let static_error = static_error(&prep, motion);
        if let Some((quantizers, starts)) = super::step_allocation::allocate(&prep, nd, goal, bound, static_error, &steps) {
            let candidate = code_all(&prep, motion, &quantizers, &starts, nd);
            let r = reference.measure(&candidate.decoded_motion);
            if goal_value(goal, &r) <= bound && coding_bits(&prep, &candidate) < coding_bits(&prep, &coding) {
                (coding, report) = (candidate, r);
            }
        }
    }
    // Memory: the reference (up to 16 bytes per value) is done with.
    drop(reference);

    let kept = kept_columns(&coding);
    let pose = initial_pose(&prep, &coding.starts);
    // The compact layouts (SIB 1.2 masked pose, SIB 1.3 sorted columns) when they
    // save enough; their version then covers mode 2. The file's columns are the kept
    // ones, sorted by source DOF when the layout says so: with no float columns each
    // column decodes on its own, so their order changes no frame.
    let mut file_columns: Vec<usize> = (0..prep.m()).filter(|&j| kept[j]).collect();
    let layout = super::predictive_head_layout(prep.source_dofs, &pose, file_columns.len());
    if layout.columns_sorted {
        file_columns.sort_by_key(|&j| prep.column_order[j]);
    }
    let column_order: Vec<u16> = file_columns.iter().map(|&j| prep.column_order[j]).collect();
    let mut header = super::with_head_layout(
        FileHeader {
            version_minor: VERSION_MINOR_PREDICTIVE,
            profile: prep.profile,
            columns_sorted: false,
            pose_masked: false,
            index_bits: 8,
            frame_rate: super::bridge::frame_rate_to_file(motion.frame_rate),
            frame_count: prep.n as u32,
            source_dofs: prep.source_dofs as u16,
            fdf: 0,
            segment_frames: nd as u16,
            column_order,
            initial_pose: pose,
        },
        layout,
    );
    if opts.coder == ResidualCoder::Prefix {
        // [ENC-3]: a 1.3 reader rejects mode 3 with UNKNOWN_CODING_MODE; 4 says why.
        header.version_minor = VERSION_MINOR_PREFIX;
    }
    // Memory: each segment's columns are consumed as its file segment is built, so
    // the residuals exist once (file layout) and the reconstructions not at all.
    let Coding { starts: mut last, segments: coded_segments, decoded_motion } = coding;
    let mut segments = Vec::with_capacity(coded_segments.len());
    let mut zeros = 0usize;
    for (s, (rows, all_cols)) in coded_segments.into_iter().enumerate() {
        // The anchor is the pose before this segment's first row.
        let anchor = super::assemble::anchored(opts.anchor_every, s).then(|| file_columns.iter().map(|&j| last[j]).collect());
        for (j, col) in all_cols.iter().enumerate() {
            zeros += col.residuals.iter().filter(|&&q| q == 0).count();
            last[j] = *col.recon.last().expect("rows");
        }
        let mut slots: Vec<Option<CodedColumn>> = all_cols.into_iter().map(Some).collect();
        let cols: Vec<CodedColumn> = file_columns.iter().map(|&j| slots[j].take().expect("each column once")).collect();
        let mut residuals = vec![0i32; rows * cols.len()];
        for (j, col) in cols.iter().enumerate() {
            for (r, &q) in col.residuals.iter().enumerate() {
                residuals[r * cols.len() + j] = q;
            }
        }
        segments.push(Segment {
            first_frame: (1 + s * nd) as u32,
            rows: rows as u16,
            anchor,
            table: Vec::new(),
            body: SegmentBody::Predictive { columns: cols.iter().map(|c| c.coding).collect(), floats: Vec::new(), residuals, coder: opts.coder },
        });
    }
    if segments.is_empty() {
        // A one-frame motion has no segment, so no mode to declare ([ENC-3]): the
        // version the head layout alone needs (3 sorted, 2 masked, else 0).
        header.version_minor = match (header.columns_sorted, header.pose_masked) {
            (true, _) => VERSION_MINOR_SORTED_COLUMNS,
            (false, true) => VERSION_MINOR_MASKED_POSE,
            (false, false) => VERSION_MINOR,
        };
    }
    let file = SibFile { header, skeleton: skel_for_file(motion, &prep), segments, ancillary: Vec::new() };
    portable::check_file(&file, opts.portability, &mut limits_raised)?;
    let bytes = file.write_with(&portable::write_limits(opts.portability))?;
    let decoded = file.frames();
    let md = motion.dof_count();
    // [ENC-4]: the file is what a decoder outputs; compared without a second copy.
    let (big_m, n) = (prep.source_dofs, prep.n);
    let differs =
        (0..n).any(|i| prep.source_of_motion.iter().enumerate().any(|(c, &src)| decoded[i * big_m + src].to_bits() != decoded_motion[i * md + c].to_bits()));
    if differs {
        return Err(EncodeError::Input("internal error: the predictive encoder's reconstruction differs from the decoder's".into()));
    }
    let total_values = prep.n.saturating_sub(1) * prep.m();
    let stats = Stats {
        frames: prep.n,
        motion_dofs: md,
        coded_dofs: prep.m(),
        static_dofs: prep.static_columns.len(),
        raw_bytes: prep.raw_bytes(),
        segments: file.segments.len(),
        sparse_segments: 0,
        anchors: file.segments.iter().filter(|s| s.anchor.is_some()).count(),
        zero_share: if total_values == 0 { 0.0 } else { zeros as f64 / total_values as f64 },
        open_loop_kept: false,
        search: None,
        seconds: start.elapsed().as_secs_f64(),
    };
    let settings = Settings {
        variant: Variant::Improved,
        loop_mode: LoopMode::Closed,
        bits: 8,
        rqt: None,
        refits: 0,
        anchor_every: opts.anchor_every,
        memory_budget_bytes: opts.memory_budget_bytes,
        portability: opts.portability,
    };
    Ok(Encoded {
        file,
        bytes,
        params: Params { fdf: 0, segment_frames: nd as u16, bits: 8, k: 0.0, global_step: Some(g) },
        settings,
        decoded,
        decoded_motion,
        report,
        stats,
        limits_raised,
    })
}

/// The `step_code` whose step is nearest to `step` on a log scale (clamped to the range).
pub fn code_of_step(step: f64) -> u8 {
    if step.is_nan() || step <= 0.0 {
        return 0;
    }
    let c = ((step.log2() + 16.0) * 8.0).round();
    c.clamp(0.0, 255.0) as u8
}

/// Code length in bits of symbol `s` under model `id` (1-based): `15 - log2 f`, what
/// the rANS stream spends on it (to within a fraction of a bit over a segment). The
/// encoder chooses models by it.
pub fn code_length_bits(id: u8, s: usize) -> f64 {
    PROB_BITS as f64 - (frequency(id, s) as f64).log2()
}
