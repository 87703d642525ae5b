//! Measuring the paper's claims: SIB against the MPEG-4-style baseline and zstd, at
//! matched error, with the WNIC energy model of the paper's eq. (11).
//!
//! Everything `sibap compare`, the benchmarks and `docs/results.md` report is computed
//! here, so that the numbers have one definition:
//!
//! * [`wnic_energy_mj`]: eq. (11) with the unit convention that reproduces the paper's
//!   Table I (see below);
//! * [`compare_motion`]: one clip through raw f32, zstd, the SIB encoder in three
//!   configurations ([`SibVariant`]) and the baseline at the DEF of each SIB
//!   configuration ([`baseline_at_def`]), with errors, decode cost and energy;
//! * [`rd_sweep`]: rate-distortion points (bytes against DEF) for every codec;
//! * [`fig5_surface`]: the paper's Fig. 5, file size `T` and DEF over `FDF x n_d`.
//!
//! # The energy model and its units
//!
//! Eq. (11): `E = E_R * S/B + E_S * (T - S/B)` with `E_R = 1425 mJ/s` (receiving),
//! `E_S = 177 mJ/s` (sleeping), `S` the data size, `B` the bandwidth and `T` the
//! clip's duration. The paper's Table I does not say what a kilobyte, a kbit/s or a
//! Mbit/s is; its numbers settle it:
//!
//! * the difference between the MPEG-4 and the sparse-indexed energy of a row does not
//!   depend on `T`: `(E_R - E_S) * (S_M - S_SI) / B`. For the jog row it is 1654 mJ at
//!   128 kbit/s and 206 mJ at 1 Mbit/s, a ratio of 8.03: the paper's 1 Mbit/s is
//!   **1024** kbit/s (a decimal 1000 kbit/s gives 211.7 mJ, outside the rounding of the
//!   table), and 4 Mbit/s is 4096 kbit/s;
//! * at 128 kbit/s, `S/B` for 28 KB must be 1.750 s, which holds when the kilobyte and
//!   the kbit use the same multiplier (1000 and 1000, or 1024 and 1024); a 1024-byte
//!   kilobyte over 1000-bit kbits gives 1.792 s and misses the table by 50 mJ;
//! * `T` is the exact clip duration; Table I prints it rounded to 0.1 s (the jog row's
//!   energies imply `T = 4.119 s`, printed 4.1).
//!
//! We therefore use binary prefixes throughout: `B` = 128 * 1024, 1024 * 1024 and
//! 4096 * 1024 bit/s, and sizes in bytes. (The all-decimal reading with
//! "1 Mbit/s = 1024 kbit/s" fits the table equally well; for our byte counts it would
//! give a 2.4 % larger `S/B` term.) `tests/evaluation.rs` checks the jog row.
//!
//! When `S/B > T` the stream cannot be received in real time (raw f32 at 120 frames
//! per second needs 238 kbit/s); eq. (11) then has a negative sleep term. We report
//! eq. (11) as written and flag those cells ([`realtime`]).
//!
//! # Matched error
//!
//! The paper's Table II compares the codecs at equal *size*; issue 7 asks for equal
//! *error*. For every SIB encoding, [`baseline_at_def`] finds the baseline's global
//! quantization step by [`crate::baseline::search_step`] whose DEF (eqs. 8-9, forward
//! kinematics on the decoded values, the same [`Reference`] for every codec) is at
//! most the SIB file's DEF with the fewest bytes, then scans 24 slightly larger steps
//! (DEF and size are not monotone in the step). The baseline's DEF lands at or just
//! below the target, within [`MATCH_TOLERANCE`] of it on clips of 100 frames or more
//! (the tests check it on the demo motion).
//!
//! The indexed variant (`K = 0`) is not searched with eq. (10) on its own: with every
//! column a float, closed-loop DEF is ~0 and so is `T * DEF`, so the minimum is the
//! degenerate all-float file. Like Table I, whose columns 4 and 5 differ only by
//! sparsing, it reuses the `F` and `n_d` of the sparse-indexed paper encoding.

use std::time::{Duration, Instant};

use crate::baseline;
use sibap::{self as container, DecoderOptions};
use sibap_encoder::{self as codec, EncodeError, EncodeOptions, Goal, LoopMode, SearchMode, Settings};
use sibap_motion::kinematics::SkeletonError;
use sibap_motion::metrics::{ErrorReport, Reference, Space};
use sibap_motion::{FrameRate, Motion};

// ---------------------------------------------------------------------------------
// Energy (eq. 11)
// ---------------------------------------------------------------------------------

/// `E_R`: WNIC power while receiving, mJ per second (paper Table I).
pub const E_RECEIVE_MJ_PER_S: f64 = 1425.0;
/// `E_S`: WNIC power while sleeping, mJ per second (paper Table I).
pub const E_SLEEP_MJ_PER_S: f64 = 177.0;
/// Bytes in the paper's kilobyte (the convention we use to read its tables).
pub const KILOBYTE: f64 = 1024.0;
/// Bits in the paper's kbit.
pub const KILOBIT: f64 = 1024.0;

/// A network bandwidth of the paper's Table I.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Bandwidth {
    /// As the paper writes it.
    pub label: &'static str,
    pub bits_per_second: f64,
}

/// The three bandwidths of Table I: 128 kbit/s, 1 Mbit/s, 4 Mbit/s (binary prefixes,
/// see the module documentation).
pub const PAPER_BANDWIDTHS: [Bandwidth; 3] = [
    Bandwidth { label: "128 kbit/s", bits_per_second: 128.0 * KILOBIT },
    Bandwidth { label: "1 Mbit/s", bits_per_second: 1024.0 * KILOBIT },
    Bandwidth { label: "4 Mbit/s", bits_per_second: 4096.0 * KILOBIT },
];

/// Seconds the WNIC receives to get `bytes` at `bandwidth`: `S/B`.
pub fn receive_seconds(bytes: f64, bandwidth: Bandwidth) -> f64 {
    8.0 * bytes / bandwidth.bits_per_second
}

/// Eq. (11): WNIC energy in mJ to receive `bytes` of a clip lasting `duration_s`
/// seconds at `bandwidth`, `E_R * S/B + E_S * (T - S/B)`, exactly as written (the sleep
/// term is negative when `S/B > T`, see [`realtime`]).
pub fn wnic_energy_mj(bytes: f64, duration_s: f64, bandwidth: Bandwidth) -> f64 {
    let rx = receive_seconds(bytes, bandwidth);
    E_RECEIVE_MJ_PER_S * rx + E_SLEEP_MJ_PER_S * (duration_s - rx)
}

/// Whether `bytes` can be received within the clip's duration (`S/B <= T`).
pub fn realtime(bytes: f64, duration_s: f64, bandwidth: Bandwidth) -> bool {
    receive_seconds(bytes, bandwidth) <= duration_s
}

/// Eq. (11) at each of [`PAPER_BANDWIDTHS`].
pub fn paper_energies_mj(bytes: u64, duration_s: f64) -> [f64; 3] {
    PAPER_BANDWIDTHS.map(|b| wnic_energy_mj(bytes as f64, duration_s, b))
}

// ---------------------------------------------------------------------------------
// Energy of the CPU (decoding), besides eq. (11)'s radio
// ---------------------------------------------------------------------------------

/// Energy per instruction of a mobile-class core, nJ: a Cortex-A53's dynamic energy
/// per cycle, `C * V^2`, with ARM's measured coefficient `C = 140 uW/MHz/V^2` (Linux
/// kernel, `arch/arm64/boot/dts/arm/juno.dts` and `juno-r2.dts`,
/// `dynamic-power-coefficient` of the A53 cores, commit 4daa001a1773 "arm64: dts: juno:
/// Add cpu dynamic-power-coefficient information", D. Eggemann, 2019: fitted to energy-
/// meter readings of a sysbench run at every operating point, `P = Pstat + C V^2 f`), at
/// 1.0 V and one instruction per cycle. `docs/results.md` ("Whole-client energy")
/// gives the other measured cores and shows the totals at 10x this figure too.
pub const NJ_PER_INSTRUCTION: f64 = 0.14;

/// Instructions per decoded value of each codec's decoder, measured with callgrind on
/// CMU 35_01 (358 frames x 62 DOFs, each SIB variant at its eq. (10) optimum, the
/// baseline at each SIB file's DEF): `bash crates/research/benches/callgrind.sh
/// ../shared/corpus/amc/35_01.amc` (Ir per frame / 62). These are the default build's
/// scalar decoders (x86-64 instructions), the path a mobile core without AVX2 runs:
/// the AVX2 kernels behind the `simd` feature would count 7.5 and 12.5 for v1.0
/// indexed and sparse. Raw f32: a copy of the output (the script's memcpy row). The
/// lever-weighted baseline runs the baseline's decoder.
pub fn instructions_per_value(kind: CodecKind) -> Option<f64> {
    use SibVariant as V;
    Some(match kind {
        CodecKind::Raw => 248.0 / 62.0,
        CodecKind::Zstd => 2746.0 / 62.0,
        CodecKind::Sib(V::Indexed) => 1093.0 / 62.0,
        CodecKind::Sib(V::SparsePaper) => 1499.0 / 62.0,
        CodecKind::Sib(V::SparseImproved) => 1396.0 / 62.0,
        CodecKind::Sib(V::Predictive) => 4087.0 / 62.0,
        CodecKind::Baseline(_) | CodecKind::BaselineLever => 10477.0 / 62.0,
    })
}

/// CPU energy to decode `values` values (frames x DOFs), mJ: instructions per value
/// ([`instructions_per_value`]) x values x [`NJ_PER_INSTRUCTION`].
pub fn cpu_energy_mj(kind: CodecKind, values: usize) -> Option<f64> {
    instructions_per_value(kind).map(|ipv| ipv * values as f64 * NJ_PER_INSTRUCTION * 1e-6)
}

/// Per clip and codec: radio energy (eq. 11) at each bandwidth, CPU energy, and their
/// sums, mJ.
pub fn markdown_energy(clips: &[ClipComparison]) -> String {
    let mut out = String::new();
    out.push_str(&format!("| clip | codec | KB | Ir/value | radio 128k mJ | 1M | 4M | CPU mJ ({NJ_PER_INSTRUCTION} nJ/instr.) | total 128k mJ | 1M | 4M |\n"));
    out.push_str("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for c in clips {
        for r in &c.codecs {
            let cpu = r.cpu_mj.unwrap_or(0.0);
            let ipv = instructions_per_value(r.kind).map_or("-".into(), |v| format!("{v:.1}"));
            out.push_str(&format!(
                "| {} | {} | {} | {ipv} | {:.1} | {:.1} | {:.1} | {:.3} | {:.1} | {:.1} | {:.1} |\n",
                c.name,
                r.kind.label(),
                kb(r.bytes),
                r.energy_mj[0],
                r.energy_mj[1],
                r.energy_mj[2],
                cpu,
                r.energy_mj[0] + cpu,
                r.energy_mj[1] + cpu,
                r.energy_mj[2] + cpu
            ));
        }
    }
    out
}

/// Per SIB variant, over the clips measured in the same unit: the median share of the
/// CPU in the client's total energy at 1 Mbit/s, and the median SIB / baseline total
/// (radio + CPU) energy at each bandwidth, the baseline at the SIB file's DEF; each at
/// [`NJ_PER_INSTRUCTION`] and at 10x it (an out-of-order core's order of magnitude).
pub fn markdown_energy_summary(clips: &[ClipComparison]) -> String {
    let scales = [1.0, 10.0];
    // nJ per instruction at each scale, rounded for the header (10 x 0.14 is 1.4000000000000001).
    let nj = scales.map(|x| (x * NJ_PER_INSTRUCTION * 1000.0).round() / 1000.0);
    let mut out = String::new();
    out.push_str(&format!(
        "| SIB variant | clips (DEF unit) | CPU share of SIB total at 1 Mbit/s, median ({} / {} nJ) | SIB / baseline total energy, median, 128 k / 1 M / 4 Mbit/s ({} nJ) | same at {} nJ |\n",
        nj[0], nj[1], nj[0], nj[1]
    ));
    out.push_str("|---|---|---|---|---|\n");
    let mut units: Vec<&str> = Vec::new();
    for c in clips {
        if !units.contains(&c.unit.as_str()) {
            units.push(&c.unit);
        }
    }
    for unit in units {
        for v in SibVariant::ALL {
            // share[scale], ratio[scale][bandwidth]
            let mut share = [Vec::new(), Vec::new()];
            let mut ratio = [[Vec::new(), Vec::new(), Vec::new()], [Vec::new(), Vec::new(), Vec::new()]];
            for c in clips.iter().filter(|c| c.unit == unit) {
                let (Some(s), Some(b)) = (c.get(CodecKind::Sib(v)), c.get(CodecKind::Baseline(v))) else { continue };
                let (Some(s_cpu), Some(b_cpu)) = (s.cpu_mj, b.cpu_mj) else { continue };
                for (i, &x) in scales.iter().enumerate() {
                    share[i].push((x * s_cpu) / (s.energy_mj[1] + x * s_cpu));
                    for (k, r) in ratio[i].iter_mut().enumerate() {
                        r.push((s.energy_mj[k] + x * s_cpu) / (b.energy_mj[k] + x * b_cpu));
                    }
                }
            }
            if share[0].is_empty() {
                continue;
            }
            let n = share[0].len();
            let pct = |v: &mut Vec<f64>| format!("{:.3} %", 100.0 * median(v));
            let totals =
                |r: &mut [Vec<f64>; 3]| format!("{:.1} % / {:.1} % / {:.1} %", 100.0 * median(&mut r[0]), 100.0 * median(&mut r[1]), 100.0 * median(&mut r[2]));
            let (s0, s1) = share.split_at_mut(1);
            let (r0, r1) = ratio.split_at_mut(1);
            out.push_str(&format!(
                "| {} | {n} ({unit}) | {} / {} | {} | {} |\n",
                v.label(),
                pct(&mut s0[0]),
                pct(&mut s1[0]),
                totals(&mut r0[0]),
                totals(&mut r1[0])
            ));
        }
    }
    out
}

// ---------------------------------------------------------------------------------
// Codecs under comparison
// ---------------------------------------------------------------------------------

/// The SIB encoder configurations compared (b = 8 throughout).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum SibVariant {
    /// BAP-Indexing alone: the paper's encoder with `K = 0` (Table I column 4).
    Indexed,
    /// BAP-Sparsing + Indexing with the paper's choices, `K = 0.1` (Table I column 5),
    /// closed loop.
    SparsePaper,
    /// The improved encoder (error-driven sparsing, refitted tables), `K = 0.1`.
    SparseImproved,
    /// SIB 1.1 predictive segments (mode 2, [`codec::predictive`]) at the DEF of the
    /// improved encoding when both are compared (else under the goal's bound).
    Predictive,
}

impl SibVariant {
    pub const ALL: [SibVariant; 4] = [SibVariant::Indexed, SibVariant::SparsePaper, SibVariant::SparseImproved, SibVariant::Predictive];

    /// Short machine name (CSV, command line).
    pub fn key(self) -> &'static str {
        match self {
            SibVariant::Indexed => "sib-indexed",
            SibVariant::SparsePaper => "sib-sparse-paper",
            SibVariant::SparseImproved => "sib-sparse-improved",
            SibVariant::Predictive => "sib-predictive",
        }
    }

    /// Human-readable name.
    pub fn label(self) -> &'static str {
        match self {
            SibVariant::Indexed => "SIB indexed (K=0)",
            SibVariant::SparsePaper => "SIB sparse-indexed, paper",
            SibVariant::SparseImproved => "SIB sparse-indexed, improved",
            SibVariant::Predictive => "SIB 1.1 predictive",
        }
    }

    pub fn settings(self) -> Settings {
        match self {
            SibVariant::Indexed | SibVariant::SparsePaper => Settings::paper(),
            SibVariant::SparseImproved | SibVariant::Predictive => Settings::improved(),
        }
    }

    /// `K` for the minimum-merit search of Table I.
    pub fn k(self) -> f64 {
        match self {
            SibVariant::Indexed | SibVariant::Predictive => 0.0,
            SibVariant::SparsePaper | SibVariant::SparseImproved => codec::DEFAULT_K,
        }
    }

    /// Encoder options pursuing `goal`. `K` is fixed ([`SibVariant::k`]) except for the
    /// improved encoder under an error bound, which searches its `K` ladder.
    pub fn options(self, goal: Goal) -> EncodeOptions {
        let k = match (self, goal) {
            (SibVariant::SparseImproved, Goal::MaxDefCm(_) | Goal::MaxErrorCm(_)) => None,
            _ => Some(self.k()),
        };
        EncodeOptions { settings: self.settings(), goal: Some(goal), fdf: None, segment_frames: None, k, search: SearchMode::Pruned }
    }
}

/// What a row of a comparison is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "of")]
pub enum CodecKind {
    /// Little-endian f32, `4 * n * m` bytes.
    Raw,
    /// zstd of the raw f32 bytes (lossless).
    Zstd,
    Sib(SibVariant),
    /// The MPEG-4-style baseline at the DEF of this SIB encoding.
    Baseline(SibVariant),
    /// The baseline with lever-weighted per-DOF steps (the step allocation of the
    /// predictive encoder, which MPEG-4's per-BAP scales allow) at the DEF of the
    /// predictive encoding: the stronger MPEG-4-style comparison.
    BaselineLever,
}

impl CodecKind {
    pub fn key(self) -> String {
        match self {
            CodecKind::Raw => "raw-f32".into(),
            CodecKind::Zstd => "zstd-19".into(),
            CodecKind::Sib(v) => v.key().into(),
            CodecKind::Baseline(v) => format!("baseline@{}", v.key()),
            CodecKind::BaselineLever => "baseline-lever@sib-predictive".into(),
        }
    }
    pub fn label(self) -> String {
        match self {
            CodecKind::Raw => "raw f32".into(),
            CodecKind::Zstd => "zstd -19 of raw".into(),
            CodecKind::Sib(v) => v.label().into(),
            CodecKind::Baseline(v) => format!("baseline at DEF of {}", v.label()),
            CodecKind::BaselineLever => "baseline, lever-weighted steps, at DEF of SIB 1.1 predictive".into(),
        }
    }
}

/// One codec on one clip.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct CodecResult {
    pub kind: CodecKind,
    pub bytes: u64,
    /// DEF (eqs. 8-9) in the clip's unit ([`ClipComparison::unit`]).
    pub def: f64,
    /// Largest joint-position (or DOF) error, same unit.
    pub max_error: f64,
    /// The parameters chosen (`F`, `n_d`, `K`; the baseline's global step).
    pub params: String,
    /// Seconds to encode (including any parameter search).
    pub encode_seconds: f64,
    /// Nanoseconds per decoded frame from a timing loop, when timed.
    pub decode_ns_per_frame: Option<f64>,
    /// Eq. (11) at [`PAPER_BANDWIDTHS`], mJ: the radio.
    pub energy_mj: [f64; 3],
    /// The CPU's energy to decode the clip, mJ ([`cpu_energy_mj`]).
    pub cpu_mj: Option<f64>,
    /// SIB only: bytes of the optional `skel` chunk, *not* counted in `bytes` (see
    /// [`compared_bytes`]).
    pub skel_bytes: u64,
}

/// The bytes of a SIB file that the comparison counts: the file without its `skel`
/// chunk. The baseline stream, like an MPEG-4 BAP stream, carries no skeleton (the
/// body model is known to the decoder), and a SIB decoder does not need `skel` to
/// reconstruct the frames (spec 6); counting it would charge SIB ~1.4 KB per CMU clip
/// (1377 bytes on every AMC file) that the other side does not pay.
pub fn compared_bytes(e: &codec::Encoded) -> u64 {
    e.bytes.len() as u64 - skel_chunk_bytes(e)
}

/// Bytes of the `skel` chunk of an encoding (framing included), 0 without one.
pub fn skel_chunk_bytes(e: &codec::Encoded) -> u64 {
    e.file.skeleton.as_ref().map_or(0, |(s, l)| 12 + sibap::skel::write_skel(s, l).map_or(0, |p| p.len() as u64))
}

/// Every codec on one clip.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ClipComparison {
    pub name: String,
    pub frames: usize,
    pub dofs: usize,
    pub fps: f64,
    pub duration_s: f64,
    /// Unit of DEF and max error: `"cm"`, `"file units"` or `"degrees"` (no skeleton).
    pub unit: String,
    pub raw_bytes: u64,
    pub codecs: Vec<CodecResult>,
}

impl ClipComparison {
    pub fn get(&self, kind: CodecKind) -> Option<&CodecResult> {
        self.codecs.iter().find(|c| c.kind == kind)
    }
}

/// Why a clip could not be compared.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("{0}")]
    Encode(#[from] EncodeError),
    #[error("{0}")]
    Skeleton(#[from] SkeletonError),
    #[error("decoding our own output failed: {0}")]
    Decode(String),
    #[error("{0}")]
    Input(String),
}

/// How [`compare_motion`] runs.
#[derive(Clone, Debug)]
pub struct CompareOptions {
    /// The SIB configurations to encode; the baseline is matched to each.
    pub variants: Vec<SibVariant>,
    /// What the SIB encoder optimises (Table I: eq. 10 under `f = 1`).
    pub goal: Goal,
    /// Time budget of each decode timing loop; `None`: do not time.
    pub timing: Option<Duration>,
    /// The lossless reference row (the CLI supplies zstd -19); `None`: no such row.
    /// A hook rather than a dependency, so that the command line tool is the only
    /// crate that links a C compressor.
    pub lossless: Option<LosslessCodec>,
}

/// A general-purpose lossless compressor to compare against, supplied by the caller.
#[derive(Clone, Copy, Debug)]
pub struct LosslessCodec {
    /// Its settings as shown in the tables, e.g. `level 19`.
    pub params: &'static str,
    /// Compress `bytes`; `None` on failure.
    pub compress: fn(&[u8]) -> Option<Vec<u8>>,
    /// Decompress into `out` (sized to the original); `false` on failure.
    pub decompress: fn(&[u8], &mut [u8]) -> bool,
}

impl Default for CompareOptions {
    fn default() -> Self {
        CompareOptions {
            variants: SibVariant::ALL.to_vec(),
            goal: Goal::MinMerit { max_ratio: codec::DEFAULT_MAX_RATIO },
            timing: Some(Duration::from_millis(200)),
            lossless: None,
        }
    }
}

/// The unit and scale of a reference's reports: `("cm", cm_per_unit)` when the
/// skeleton knows its scale.
fn unit_of(report: &ErrorReport) -> &'static str {
    match (report.space, report.def_cm) {
        (Space::Position, Some(_)) => "cm",
        (Space::Position, None) => "file units",
        (Space::Angle, _) => "degrees",
    }
}

/// DEF and max error of a report in the unit of `unit_of`.
pub fn def_and_max(report: &ErrorReport) -> (f64, f64) {
    (report.def_cm.unwrap_or(report.def), report.max_error_cm.unwrap_or(report.max_error))
}

/// Raw little-endian f32 bytes of a motion.
pub fn raw_f32_bytes(motion: &Motion) -> Vec<u8> {
    motion.values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The baseline at a target DEF: its step, stream and measured report.
#[derive(Clone, Debug)]
pub struct BaselineMatch {
    pub global_step: f32,
    pub encoded: baseline::Encoded,
    pub report: ErrorReport,
    pub seconds: f64,
}

/// The baseline (uniform per-DOF scales) with the fewest bytes whose DEF is at most
/// `target_def` (in the report's *file* units, [`ErrorReport::def`]), found by
/// [`baseline::search_step`] with the DEF of `reference` as its error function.
pub fn baseline_at_def(motion: &Motion, reference: &Reference, target_def: f64) -> BaselineMatch {
    baseline_at_def_scaled(motion, reference, target_def, baseline::uniform_scales(motion.dof_count()))
}

/// The lever-weighted baseline ([`lever_scales`]) matched to the DEF that `encoded`, a
/// SIB encoding of `motion`, reached: the comparison of issue 14's parts 4 and 5
/// (`examples/predictive_ratio.rs`, `bap_header.rs`, `compact_container.rs`).
pub fn lever_baseline_at_def_of(motion: &Motion, encoded: &codec::Encoded) -> Result<BaselineMatch, SkeletonError> {
    let reference = Reference::new(motion)?;
    Ok(baseline_at_def_scaled(motion, &reference, encoded.report.def, lever_scales(motion)))
}

/// Per-DOF step scales inversely proportional to how far each DOF moves the joints
/// ([`sibap_motion::kinematics::dof_sensitivities`]): the predictive encoder's allocation.
pub fn lever_scales(motion: &Motion) -> Vec<f32> {
    sibap_motion::kinematics::dof_sensitivities(motion).iter().map(|s| (1.0 / s.max(1e-3)) as f32).collect()
}

/// [`baseline_at_def`] with the given per-DOF step scales.
pub fn baseline_at_def_scaled(motion: &Motion, reference: &Reference, target_def: f64, scales: Vec<f32>) -> BaselineMatch {
    let start = Instant::now();
    let (frames, dofs) = (motion.frame_count(), motion.dof_count());
    let measure = |rec: &[f32]| reference.measure(rec).def;
    let (mut global_step, mut encoded) = baseline::search_step(&motion.values, frames, dofs, &scales, target_def, measure);
    let mut report = reference.measure(&encoded.reconstruction);
    // DEF and size are not monotone in the step (about +-5 % noise between nearby
    // steps, see `MATCH_TOLERANCE`); a local scan above the bisection's answer finds
    // the baseline's smallest stream within the target more reliably.
    if report.def <= target_def {
        for i in 1..=REFINE_STEPS {
            let g = global_step * REFINE_RATIO.powi(i);
            let params = baseline::BaselineParams { global_step: g, dof_scale: scales.clone() };
            let candidate = baseline::encode(&motion.values, frames, dofs, &params);
            if candidate.bytes.len() > encoded.bytes.len() {
                continue;
            }
            let r = reference.measure(&candidate.reconstruction);
            if r.def <= target_def && (candidate.bytes.len() < encoded.bytes.len() || r.def > report.def) {
                (global_step, encoded, report) = (g, candidate, r);
            }
        }
    }
    BaselineMatch { global_step, encoded, report, seconds: start.elapsed().as_secs_f64() }
}

/// Steps of the local scan after the bisection: `step * REFINE_RATIO^i`, `i = 1..=REFINE_STEPS`.
const REFINE_STEPS: i32 = 24;
const REFINE_RATIO: f32 = 1.005;

/// Largest relative shortfall of a matched baseline's DEF below its target that we
/// accept as "the same DEF". DEF is not monotone in the step: nearby steps differ by
/// up to ~5 % in DEF (and a few % in size), so the smallest stream within the target
/// can sit a few percent below it. On the corpus the shortfall is at most 2.5 % on
/// every clip of 100 frames or more, and up to 14 % on the shortest clips (59-62
/// frames); the baseline's DEF never exceeds the target.
pub const MATCH_TOLERANCE: f64 = 0.05;

/// Nanoseconds per frame of `run` (which decodes `frames` frames), from a timing
/// loop: one warm-up call, then five batches sized to share `budget`, best batch.
pub fn time_per_frame_ns(frames: usize, budget: Duration, mut run: impl FnMut()) -> f64 {
    let t0 = Instant::now();
    run();
    let once = t0.elapsed().max(Duration::from_nanos(1));
    let per_batch = budget / 5;
    let reps = ((per_batch.as_secs_f64() / once.as_secs_f64()) as u64).clamp(1, 1_000_000);
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        for _ in 0..reps {
            run();
        }
        best = best.min(t.elapsed().as_secs_f64() / reps as f64);
    }
    best * 1e9 / frames.max(1) as f64
}

/// Decode timing of a SIB file with [`container::decode_into`] (ns per frame).
pub fn time_sib_decode(bytes: &[u8], budget: Duration) -> Result<f64, EvalError> {
    let header = container::read_header(bytes, &Default::default()).map_err(|e| EvalError::Decode(e.to_string()))?;
    let n = header.frame_count as usize;
    let mut out = vec![0f32; n * header.source_dofs as usize];
    container::decode_into(bytes, &mut out, DecoderOptions::default()).map_err(|e| EvalError::Decode(e.to_string()))?;
    Ok(time_per_frame_ns(n, budget, || {
        container::decode_into(std::hint::black_box(bytes), &mut out, DecoderOptions::default()).expect("decoded once already");
        std::hint::black_box(&out);
    }))
}

/// Decode timing of a baseline stream with [`baseline::decode_into`] (ns per frame).
pub fn time_baseline_decode(bytes: &[u8], budget: Duration) -> Result<f64, EvalError> {
    let (frames, dofs) = baseline::peek_dims(bytes).map_err(|e| EvalError::Decode(e.to_string()))?;
    let mut out = vec![0f32; frames * dofs];
    baseline::decode_into(bytes, &mut out).map_err(|e| EvalError::Decode(e.to_string()))?;
    Ok(time_per_frame_ns(frames, budget, || {
        baseline::decode_into(std::hint::black_box(bytes), &mut out).expect("decoded once already");
        std::hint::black_box(&out);
    }))
}

/// Decode timing of a lossless reference (ns per frame).
fn time_lossless_decode(codec: &LosslessCodec, packed: &[u8], raw_len: usize, frames: usize, budget: Duration) -> Option<f64> {
    let mut out = vec![0u8; raw_len];
    if !(codec.decompress)(packed, &mut out) {
        return None;
    }
    Some(time_per_frame_ns(frames, budget, || {
        let ok = (codec.decompress)(std::hint::black_box(packed), &mut out);
        std::hint::black_box((ok, &out));
    }))
}

fn sib_params(e: &codec::Encoded) -> String {
    match e.params.global_step {
        Some(g) => format!("n_d={} g={g:.4}", e.params.segment_frames),
        None => format!("F={} n_d={} K={}", e.params.fdf, e.params.segment_frames, e.params.k),
    }
}

/// A short "walk.amc"-style name for a motion.
fn clip_name(motion: &Motion) -> String {
    motion.name.clone()
}

/// Encode `motion` with each SIB variant pursuing `goal`, in the order given.
///
/// [`SibVariant::Indexed`] (`K = 0`) alone would make eq. (10) degenerate: with every
/// column a float the closed-loop DEF is ~0, so `T * DEF` is smallest there. Like
/// Table I, whose columns 4 and 5 differ only by sparsing, it reuses the `F` and `n_d`
/// of the [`SibVariant::SparsePaper`] encoding under the same goal.
pub fn encode_variants(motion: &Motion, variants: &[SibVariant], goal: Goal) -> Result<Vec<(SibVariant, codec::Encoded)>, EvalError> {
    let mut order = variants.to_vec();
    // The paper's encoding first (the indexed one reuses its F and n_d), the predictive
    // one last (it matches the improved encoding's DEF).
    order.sort_by_key(|v| match v {
        SibVariant::SparsePaper => 0,
        SibVariant::Predictive => 2,
        _ => 1,
    });
    let mut paper_params = None;
    let mut out: Vec<(SibVariant, codec::Encoded)> = Vec::new();
    for variant in order {
        if variant == SibVariant::Predictive {
            let improved = out.iter().find(|(v, _)| *v == SibVariant::SparseImproved).map(|(_, e)| def_and_max(&e.report).0);
            let goal = match (improved, goal) {
                (Some(def), _) => Goal::MaxDefCm(def),
                (None, g @ (Goal::MaxDefCm(_) | Goal::MaxErrorCm(_))) => g,
                (None, Goal::MinMerit { .. }) => Goal::MaxDefCm(codec::predictive::DEFAULT_DEF_CM),
            };
            let sib = codec::predictive::encode_predictive(motion, &codec::predictive::PredictiveOptions { goal: Some(goal), ..Default::default() })?;
            out.push((variant, sib));
            continue;
        }
        let options = match (variant, paper_params) {
            (SibVariant::Indexed, Some((f, nd))) => EncodeOptions::fixed(f, nd, 0.0).with_settings(variant.settings()),
            (SibVariant::Indexed, None) => {
                let sp = codec::encode(motion, &SibVariant::SparsePaper.options(goal))?;
                EncodeOptions::fixed(sp.params.fdf, sp.params.segment_frames, 0.0).with_settings(variant.settings())
            }
            _ => variant.options(goal),
        };
        let sib = codec::encode(motion, &options)?;
        if variant == SibVariant::SparsePaper {
            paper_params = Some((sib.params.fdf, sib.params.segment_frames));
        }
        out.push((variant, sib));
    }
    out.sort_by_key(|(v, _)| variants.iter().position(|w| w == v));
    Ok(out)
}

/// Every codec on `motion`: raw f32, zstd, each SIB variant of `opts`, the baseline at
/// each SIB variant's DEF; sizes, errors, decode cost and energy.
pub fn compare_motion(motion: &Motion, opts: &CompareOptions) -> Result<ClipComparison, EvalError> {
    let (frames, dofs) = (motion.frame_count(), motion.dof_count());
    if frames == 0 || dofs == 0 {
        return Err(EvalError::Input(format!("{}: the motion has no frames", motion.name)));
    }
    let reference = Reference::new(motion)?;
    let duration = motion.duration_seconds();
    let raw = raw_f32_bytes(motion);
    let raw_bytes = raw.len() as u64;
    let exact = reference.measure(&motion.values);
    let unit = unit_of(&exact).to_string();
    let mut codecs = Vec::new();

    codecs.push(CodecResult {
        kind: CodecKind::Raw,
        bytes: raw_bytes,
        def: 0.0,
        max_error: 0.0,
        params: String::new(),
        encode_seconds: 0.0,
        decode_ns_per_frame: None,
        energy_mj: paper_energies_mj(raw_bytes, duration),
        cpu_mj: None,
        skel_bytes: 0,
    });
    let t = Instant::now();
    if let Some((lossless, packed)) = opts.lossless.and_then(|l| Some((l, (l.compress)(&raw)?))) {
        let secs = t.elapsed().as_secs_f64();
        let ns = opts.timing.and_then(|b| time_lossless_decode(&lossless, &packed, raw.len(), frames, b));
        let z = packed.len() as u64;
        codecs.push(CodecResult {
            kind: CodecKind::Zstd,
            bytes: z,
            def: 0.0,
            max_error: 0.0,
            params: lossless.params.to_string(),
            encode_seconds: secs,
            decode_ns_per_frame: ns,
            energy_mj: paper_energies_mj(z, duration),
            cpu_mj: None,
            skel_bytes: 0,
        });
    }

    for (variant, sib) in encode_variants(motion, &opts.variants, opts.goal)? {
        let (def, max_error) = def_and_max(&sib.report);
        let ns = match opts.timing {
            Some(b) => Some(time_sib_decode(&sib.bytes, b)?),
            None => None,
        };
        codecs.push(CodecResult {
            kind: CodecKind::Sib(variant),
            bytes: compared_bytes(&sib),
            def,
            max_error,
            params: sib_params(&sib),
            encode_seconds: sib.stats.seconds,
            decode_ns_per_frame: ns,
            energy_mj: paper_energies_mj(compared_bytes(&sib), duration),
            cpu_mj: None,
            skel_bytes: skel_chunk_bytes(&sib),
        });
        let base = baseline_at_def(motion, &reference, sib.report.def);
        codecs.push(baseline_row(CodecKind::Baseline(variant), &base, "", opts, duration)?);
        if variant == SibVariant::Predictive {
            let lever = baseline_at_def_scaled(motion, &reference, sib.report.def, lever_scales(motion));
            codecs.push(baseline_row(CodecKind::BaselineLever, &lever, " lever", opts, duration)?);
        }
    }
    for c in &mut codecs {
        c.cpu_mj = cpu_energy_mj(c.kind, frames * dofs);
    }
    Ok(ClipComparison { name: clip_name(motion), frames, dofs, fps: motion.frame_rate.fps(), duration_s: duration, unit, raw_bytes, codecs })
}

/// The comparison row of a matched baseline stream (timed when `opts` says so).
fn baseline_row(kind: CodecKind, m: &BaselineMatch, note: &str, opts: &CompareOptions, duration: f64) -> Result<CodecResult, EvalError> {
    let (def, max_error) = def_and_max(&m.report);
    let decode_ns_per_frame = match opts.timing {
        Some(b) => Some(time_baseline_decode(&m.encoded.bytes, b)?),
        None => None,
    };
    let bytes = m.encoded.bytes.len() as u64;
    Ok(CodecResult {
        kind,
        bytes,
        def,
        max_error,
        params: format!("step={}{note}", m.global_step),
        encode_seconds: m.seconds,
        decode_ns_per_frame,
        energy_mj: paper_energies_mj(bytes, duration),
        cpu_mj: None,
        skel_bytes: 0,
    })
}

/// Every `factor`-th frame of `motion` (frame rate divided accordingly), e.g. 4 to
/// turn 120 fps CMU captures into the paper's ~30 fps.
pub fn downsample(motion: &Motion, factor: usize) -> Motion {
    if factor <= 1 {
        return motion.clone();
    }
    let m = motion.dof_count();
    let values = motion.values.chunks_exact(m.max(1)).step_by(factor).flatten().copied().collect();
    let rate = motion.frame_rate;
    let frame_rate = if rate.num % factor as u32 == 0 {
        FrameRate::new(rate.num / factor as u32, rate.den)
    } else {
        FrameRate::new(rate.num, rate.den.saturating_mul(factor as u32))
    };
    Motion { values, frame_rate, ..motion.clone() }
}

// ---------------------------------------------------------------------------------
// Rate-distortion
// ---------------------------------------------------------------------------------

/// One point of a rate-distortion curve.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RdPoint {
    /// [`CodecKind::key`] of the codec (`baseline` for the baseline).
    pub codec: String,
    pub bytes: u64,
    /// DEF in the clip's unit.
    pub def: f64,
    pub max_error: f64,
    /// The DEF bound asked for (SIB) or matched (baseline).
    pub target: f64,
    pub params: String,
}

/// Rate-distortion points of one clip: every SIB variant under each DEF bound of
/// `def_targets` (the clip's unit, cm for CMU; [`Goal::MaxDefCm`]), and the baseline
/// at the same DEF targets. Targets a variant cannot meet (sparsing with a fixed `K`
/// has an error floor) give no point.
pub fn rd_sweep(motion: &Motion, variants: &[SibVariant], def_targets: &[f64]) -> Result<Vec<RdPoint>, EvalError> {
    let reference = Reference::new(motion)?;
    let exact = reference.measure(&motion.values);
    // Bound in file units for the baseline: the targets are in the report's unit.
    let scale = match exact.def_cm {
        Some(_) => motion.skeleton.as_ref().and_then(|s| s.cm_per_unit).map_or(1.0, f64::from),
        None => 1.0,
    };
    let mut points = Vec::new();
    for &variant in variants {
        for &target in def_targets {
            let encoded = if variant == SibVariant::Predictive {
                codec::predictive::encode_predictive(motion, &codec::predictive::PredictiveOptions { goal: Some(Goal::MaxDefCm(target)), ..Default::default() })
            } else {
                codec::encode(motion, &variant.options(Goal::MaxDefCm(target)))
            };
            match encoded {
                Ok(sib) => {
                    let (def, max_error) = def_and_max(&sib.report);
                    // Looser bounds often land on the same file: keep it once.
                    if points.iter().any(|p: &RdPoint| p.codec == variant.key() && p.bytes == compared_bytes(&sib) && p.def == def) {
                        continue;
                    }
                    points.push(RdPoint { codec: variant.key().into(), bytes: compared_bytes(&sib), def, max_error, target, params: sib_params(&sib) });
                }
                Err(EncodeError::Infeasible(_)) => {}
                Err(e) => return Err(e.into()),
            }
        }
    }
    let lever = variants.contains(&SibVariant::Predictive).then(|| lever_scales(motion));
    let point = |codec: &str, m: &BaselineMatch, note: &str, target: f64| {
        let (def, max_error) = def_and_max(&m.report);
        RdPoint { codec: codec.into(), bytes: m.encoded.bytes.len() as u64, def, max_error, target, params: format!("step={}{note}", m.global_step) }
    };
    for &target in def_targets {
        points.push(point("baseline", &baseline_at_def(motion, &reference, target / scale), "", target));
        if let Some(scales) = &lever {
            points.push(point("baseline-lever", &baseline_at_def_scaled(motion, &reference, target / scale, scales.clone()), " lever", target));
        }
    }
    Ok(points)
}

/// DEF bounds for rate-distortion curves of CMU-scale motions, in cm.
pub const DEFAULT_RD_TARGETS_CM: [f64; 8] = [0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0];

// ---------------------------------------------------------------------------------
// Fig. 5
// ---------------------------------------------------------------------------------

/// The paper's Fig. 5 for one clip: file size `T` and DEF over `FDF x n_d`, with `b`
/// and `K` fixed.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Surface {
    pub clip: String,
    pub settings: Settings,
    pub k: f64,
    /// Columns of the grids.
    pub fdfs: Vec<u16>,
    /// Rows of the grids.
    pub nds: Vec<u16>,
    /// `bytes[row][col]`: file size in bytes at `n_d = nds[row]`, `F = fdfs[col]`.
    pub bytes: Vec<Vec<u64>>,
    /// `def[row][col]`, in `unit`.
    pub def: Vec<Vec<f64>>,
    pub unit: String,
    /// Raw f32 size `4nm`, for ratios.
    pub raw_bytes: u64,
}

impl Surface {
    /// The grid point minimising `T * DEF` (eq. 10) under `T <= max_ratio * 4nm`.
    pub fn min_merit(&self, max_ratio: f64) -> Option<(u16, u16, u64, f64)> {
        let mut best: Option<(f64, u16, u16, u64, f64)> = None;
        for (r, &nd) in self.nds.iter().enumerate() {
            for (c, &f) in self.fdfs.iter().enumerate() {
                let (t, d) = (self.bytes[r][c], self.def[r][c]);
                if t as f64 > max_ratio * self.raw_bytes as f64 {
                    continue;
                }
                let merit = t as f64 * d;
                if best.is_none_or(|b| merit < b.0) {
                    best = Some((merit, f, nd, t, d));
                }
            }
        }
        best.map(|(_, f, nd, t, d)| (f, nd, t, d))
    }
}

/// Encode `motion` at every `(F, n_d)` of the grid with fixed `settings` and `k`
/// (the paper: `b = 8`, `K = 0.1`, `1 <= F <= 62`, `30 <= n_d <= 120`). `F` values over
/// the number of coded DOFs are clamped by the encoder. Grid points run in parallel
/// with the `parallel` feature; the result does not depend on it.
pub fn fig5_surface(motion: &Motion, settings: &Settings, k: f64, fdfs: &[u16], nds: &[u16]) -> Result<Surface, EvalError> {
    let reference = Reference::new(motion)?;
    let unit = unit_of(&reference.measure(&motion.values)).to_string();
    let cells: Vec<(u16, u16)> = nds.iter().flat_map(|&nd| fdfs.iter().map(move |&f| (nd, f))).collect();
    let run = |&(nd, f): &(u16, u16)| -> Result<(u64, f64), EncodeError> {
        let opts = EncodeOptions::fixed(f, nd, k).with_settings(settings.clone());
        let e = codec::encode(motion, &opts)?;
        Ok((e.bytes.len() as u64, def_and_max(&e.report).0))
    };
    let results: Vec<Result<(u64, f64), EncodeError>> = {
        use rayon::prelude::*;
        cells.par_iter().map(run).collect()
    };
    let mut bytes = vec![vec![0u64; fdfs.len()]; nds.len()];
    let mut def = vec![vec![0f64; fdfs.len()]; nds.len()];
    for (i, r) in results.into_iter().enumerate() {
        let (t, d) = r?;
        bytes[i / fdfs.len()][i % fdfs.len()] = t;
        def[i / fdfs.len()][i % fdfs.len()] = d;
    }
    Ok(Surface {
        clip: clip_name(motion),
        settings: settings.clone(),
        k,
        fdfs: fdfs.to_vec(),
        nds: nds.to_vec(),
        bytes,
        def,
        unit,
        raw_bytes: 4 * (motion.frame_count() * motion.dof_count()) as u64,
    })
}

/// Open-loop paper settings (the paper's own scheme), for reproducing its Fig. 5.
pub fn paper_open_loop() -> Settings {
    Settings { loop_mode: LoopMode::Open, ..Settings::paper() }
}

// ---------------------------------------------------------------------------------
// Reports
// ---------------------------------------------------------------------------------

/// CSV header of [`csv_rows`].
pub const CSV_HEADER: &str =
    "clip,frames,dofs,fps,duration_s,codec,bytes,ratio_to_raw,def,max_error,unit,params,encode_s,decode_ns_per_frame,energy_128k_mj,energy_1m_mj,energy_4m_mj,skel_bytes_not_counted,cpu_mj";

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// One CSV line per codec per clip (without header).
pub fn csv_rows(clips: &[ClipComparison]) -> String {
    let mut out = String::new();
    for c in clips {
        for r in &c.codecs {
            out.push_str(&format!(
                "{},{},{},{},{:.4},{},{},{:.5},{:.6},{:.6},{},{},{:.4},{},{:.1},{:.1},{:.1},{},{}\n",
                csv_field(&c.name),
                c.frames,
                c.dofs,
                c.fps,
                c.duration_s,
                r.kind.key(),
                r.bytes,
                r.bytes as f64 / c.raw_bytes as f64,
                r.def,
                r.max_error,
                csv_field(&c.unit),
                csv_field(&r.params),
                r.encode_seconds,
                r.decode_ns_per_frame.map_or(String::new(), |v| format!("{v:.1}")),
                r.energy_mj[0],
                r.energy_mj[1],
                r.energy_mj[2],
                r.skel_bytes,
                r.cpu_mj.map_or(String::new(), |v| format!("{v:.4}")),
            ));
        }
    }
    out
}

fn kb(bytes: u64) -> String {
    format!("{:.1}", bytes as f64 / KILOBYTE)
}

/// Table I/II-style Markdown: per clip, sizes (KB = 1024 bytes), DEF and max error,
/// decode cost, and the energy of every codec.
pub fn markdown_table(clips: &[ClipComparison]) -> String {
    let mut out = String::new();
    out.push_str("| clip | s | codec | KB | / raw | DEF | max err | params | decode ns/frame | E 128k mJ | E 1M mJ | E 4M mJ |\n");
    out.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for c in clips {
        for r in &c.codecs {
            let mark = |i: usize| if realtime(r.bytes as f64, c.duration_s, PAPER_BANDWIDTHS[i]) { "" } else { " !" };
            out.push_str(&format!(
                "| {} | {:.1} | {} | {} | {:.3} | {} | {} | {} | {} | {:.0}{} | {:.0}{} | {:.0}{} |\n",
                c.name,
                c.duration_s,
                r.kind.label(),
                kb(r.bytes),
                r.bytes as f64 / c.raw_bytes as f64,
                if matches!(r.kind, CodecKind::Raw | CodecKind::Zstd) { "0".into() } else { format!("{:.3} {}", r.def, c.unit) },
                if matches!(r.kind, CodecKind::Raw | CodecKind::Zstd) { "0".into() } else { format!("{:.2}", r.max_error) },
                r.params,
                r.decode_ns_per_frame.map_or("-".into(), |v| format!("{v:.0}")),
                r.energy_mj[0],
                mark(0),
                r.energy_mj[1],
                mark(1),
                r.energy_mj[2],
                mark(2),
            ));
        }
    }
    out
}

/// Per-clip summary of the claims: size and decode-cost ratios of each SIB variant
/// against the baseline at its DEF, and the energy ratio (Table I column 8 style).
pub fn markdown_summary(clips: &[ClipComparison]) -> String {
    let mut out = String::new();
    out.push_str("| clip | SIB variant | DEF | SIB KB | baseline KB (same DEF) | baseline DEF | SIB / baseline size | SIB / baseline decode time | SIB / baseline energy 128k | 1M | 4M |\n");
    out.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for c in clips {
        for v in SibVariant::ALL {
            let (Some(s), Some(b)) = (c.get(CodecKind::Sib(v)), c.get(CodecKind::Baseline(v))) else { continue };
            let t = match (s.decode_ns_per_frame, b.decode_ns_per_frame) {
                (Some(x), Some(y)) if y > 0.0 => format!("{:.3}", x / y),
                _ => "-".into(),
            };
            out.push_str(&format!(
                "| {} | {} | {:.3} {} | {} | {} | {:.3} | {:.2} | {} | {:.1}% | {:.1}% | {:.1}% |\n",
                c.name,
                v.label(),
                s.def,
                c.unit,
                kb(s.bytes),
                kb(b.bytes),
                b.def,
                s.bytes as f64 / b.bytes as f64,
                t,
                100.0 * s.energy_mj[0] / b.energy_mj[0],
                100.0 * s.energy_mj[1] / b.energy_mj[1],
                100.0 * s.energy_mj[2] / b.energy_mj[2],
            ));
        }
    }
    out
}

/// SIB 1.1 predictive segments against SIB v1.0 (the improved encoder) and both
/// baselines, all at the improved encoding's DEF: the "does SIB win on size" table.
pub fn markdown_predictive(clips: &[ClipComparison]) -> String {
    let mut out = String::new();
    out.push_str("| clip | DEF | SIB v1.0 improved KB | SIB 1.1 predictive KB (DEF) | baseline KB | baseline/lever KB | predictive / v1.0 | predictive / baseline | predictive / baseline-lever | decode ns/frame: predictive, v1.0, baseline, baseline-lever |\n");
    out.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    let ns = |r: &CodecResult| r.decode_ns_per_frame.map_or("-".into(), |v| format!("{v:.0}"));
    let (mut t_imp, mut t_pred, mut t_base, mut t_lever) = (0u64, 0u64, 0u64, 0u64);
    for c in clips {
        let (Some(imp), Some(pred), Some(base), Some(lever)) = (
            c.get(CodecKind::Sib(SibVariant::SparseImproved)),
            c.get(CodecKind::Sib(SibVariant::Predictive)),
            c.get(CodecKind::Baseline(SibVariant::SparseImproved)),
            c.get(CodecKind::BaselineLever),
        ) else {
            continue;
        };
        (t_imp, t_pred, t_base, t_lever) = (t_imp + imp.bytes, t_pred + pred.bytes, t_base + base.bytes, t_lever + lever.bytes);
        out.push_str(&format!(
            "| {} | {:.3} {} | {} | {} ({:.3}) | {} | {} | {:.2} | {:.2} | {:.2} | {}, {}, {}, {} |\n",
            c.name,
            imp.def,
            c.unit,
            kb(imp.bytes),
            kb(pred.bytes),
            pred.def,
            kb(base.bytes),
            kb(lever.bytes),
            pred.bytes as f64 / imp.bytes as f64,
            pred.bytes as f64 / base.bytes as f64,
            pred.bytes as f64 / lever.bytes as f64,
            ns(pred),
            ns(imp),
            ns(base),
            ns(lever),
        ));
    }
    if t_pred > 0 {
        out.push_str(&format!(
            "| **total** | | {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | |\n",
            kb(t_imp),
            kb(t_pred),
            kb(t_base),
            kb(t_lever),
            t_pred as f64 / t_imp as f64,
            t_pred as f64 / t_base as f64,
            t_pred as f64 / t_lever as f64
        ));
    }
    out
}

/// The paper's Table I for our clips, one row per clip: duration, sizes (KB = 1024
/// bytes) of raw f32, zstd, each SIB variant with its DEF, the baseline at the DEF of
/// each SIB variant, and eq. (11) for the improved encoder against the baseline at its
/// DEF (Table I columns 6-14 as ratios).
pub fn markdown_table1(clips: &[ClipComparison]) -> String {
    let mut out = String::new();
    out.push_str("| clip | s | raw KB | zstd KB | indexed KB (DEF) | baseline KB | sparse paper KB (DEF) | baseline KB | sparse improved KB (DEF) | baseline KB | E improved / baseline 128k | 1M | 4M |\n");
    out.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for c in clips {
        let cell = |v: SibVariant| match (c.get(CodecKind::Sib(v)), c.get(CodecKind::Baseline(v))) {
            (Some(s), Some(b)) => (format!("{} ({:.2} {})", kb(s.bytes), s.def, c.unit), kb(b.bytes)),
            _ => ("-".into(), "-".into()),
        };
        let (i, ib) = cell(SibVariant::Indexed);
        let (p, pb) = cell(SibVariant::SparsePaper);
        let (m, mb) = cell(SibVariant::SparseImproved);
        let e = match (c.get(CodecKind::Sib(SibVariant::SparseImproved)), c.get(CodecKind::Baseline(SibVariant::SparseImproved))) {
            (Some(s), Some(b)) => (0..3).map(|k| format!("{:.1}%", 100.0 * s.energy_mj[k] / b.energy_mj[k])).collect::<Vec<_>>(),
            _ => vec!["-".into(); 3],
        };
        out.push_str(&format!(
            "| {} | {:.1} | {} | {} | {i} | {ib} | {p} | {pb} | {m} | {mb} | {} | {} | {} |\n",
            c.name,
            c.duration_s,
            kb(c.raw_bytes),
            c.get(CodecKind::Zstd).map_or("-".into(), |z| kb(z.bytes)),
            e[0],
            e[1],
            e[2],
        ));
    }
    out
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// Per SIB variant, over the clips measured in the same unit (so AMC, BVH and BAP
/// clips are not mixed): median and range of SIB / baseline size at the same DEF, how
/// often SIB is smaller, median and range of baseline / SIB decode time, and the
/// median SIB / baseline energy at each bandwidth.
pub fn markdown_variant_summary(clips: &[ClipComparison]) -> String {
    let mut out = String::new();
    out.push_str("| SIB variant | clips (DEF unit) | SIB / baseline size, median (range) | SIB smaller on | baseline / SIB decode time, median (range) | SIB / baseline energy, median, 128 k / 1 M / 4 Mbit/s |\n");
    out.push_str("|---|---|---|---|---|---|\n");
    let mut units: Vec<&str> = Vec::new();
    for c in clips {
        if !units.contains(&c.unit.as_str()) {
            units.push(&c.unit);
        }
    }
    for unit in units {
        for v in SibVariant::ALL {
            let (mut size, mut time, mut e) = (Vec::new(), Vec::new(), [Vec::new(), Vec::new(), Vec::new()]);
            for c in clips.iter().filter(|c| c.unit == unit) {
                let (Some(s), Some(b)) = (c.get(CodecKind::Sib(v)), c.get(CodecKind::Baseline(v))) else { continue };
                size.push(s.bytes as f64 / b.bytes as f64);
                if let (Some(x), Some(y)) = (s.decode_ns_per_frame, b.decode_ns_per_frame) {
                    time.push(y / x);
                }
                for (k, ek) in e.iter_mut().enumerate() {
                    ek.push(s.energy_mj[k] / b.energy_mj[k]);
                }
            }
            if size.is_empty() {
                continue;
            }
            let n = size.len();
            let smaller = size.iter().filter(|&&r| r < 1.0).count();
            let range = |v: &[f64]| (v.iter().copied().fold(f64::INFINITY, f64::min), v.iter().copied().fold(0.0, f64::max));
            let (slo, shi) = range(&size);
            let t = if time.is_empty() {
                "-".to_string()
            } else {
                let (lo, hi) = range(&time);
                format!("{:.1}x ({lo:.1}-{hi:.1})", median(&mut time))
            };
            out.push_str(&format!(
                "| {} | {n} ({unit}) | {:.2} ({slo:.2}-{shi:.2}) | {smaller} of {n} | {t} | {:.0} % / {:.0} % / {:.0} % |\n",
                v.label(),
                median(&mut size),
                100.0 * median(&mut e[0]),
                100.0 * median(&mut e[1]),
                100.0 * median(&mut e[2]),
            ));
        }
    }
    out
}
