//! `sibap info` and `sibap convert`: look at a motion file, and convert between
//! ASF/AMC, BVH, MPEG-4 BAP text and SIB (formats chosen by extension). Also the
//! SIB -> motion file path of `sibap decode -o x.bvh|x.amc|x.bap`
//! ([`decode_to_motion_file`]) and the SIB -> [`Motion`] conversion `sibap view` uses.

use anyhow::{bail, Context};
use sibap::{DecoderOptions, Profile, Recovery};
use sibap_motion::{self as motion, Convention, Format, FrameRate, Motion, Skeleton, WriteError};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct InfoArgs {
    /// Motion file: .amc, .bvh or .bap.
    pub motion: PathBuf,
    /// Skeleton of an .amc (default: the matching .asf beside it).
    #[arg(long, value_name = "SKELETON")]
    pub asf: Option<PathBuf>,
    /// Frame rate to assume, e.g. 120, 30000/1001 or 29.97 (AMC files carry none; default 120).
    #[arg(long, value_name = "F")]
    pub fps: Option<FrameRate>,
    /// Centimetres per file length unit (BVH declares none; see `sibap encode --help`).
    /// Without it a CMU-style BVH's scale is inferred, and said to be.
    #[arg(long, value_name = "X", value_parser = motion::units::parse_cm_per_unit)]
    pub cm_per_unit: Option<f32>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args)]
pub struct ConvertArgs {
    /// Input: a motion (.amc, .bvh, .bap) or a SIB file (.sib).
    pub input: PathBuf,
    /// Output: a motion (.amc, also writing OUTPUT's .asf; .bvh; .bap), or .sib
    /// (encoded as `sibap encode` does by default).
    pub output: PathBuf,
    /// Skeleton of an .amc input (default: the matching .asf beside it).
    #[arg(long, value_name = "SKELETON")]
    pub asf: Option<PathBuf>,
    /// For a .sib input without a `skel` chunk: the file to take the skeleton from
    /// (.asf: channels numbered in skeleton order; .bvh, or .amc with its .asf: the
    /// file's own channel order).
    #[arg(long, value_name = "FILE")]
    pub skeleton: Option<PathBuf>,
    /// Frame rate of the input, e.g. 120 (AMC files carry none; default 120).
    #[arg(long, value_name = "F")]
    pub fps: Option<FrameRate>,
    /// Centimetres per file length unit of a motion input, for the bound of a .sib
    /// output (BVH declares none; a CMU-style BVH's is inferred). Stored in the `skel`
    /// chunk.
    #[arg(long, value_name = "X", value_parser = motion::units::parse_cm_per_unit)]
    pub cm_per_unit: Option<f32>,
    /// Replace existing output files.
    #[arg(long)]
    pub force: bool,
}

#[derive(serde::Serialize)]
struct Info {
    file: String,
    format: &'static str,
    skeleton_file: Option<String>,
    name: String,
    joints: Option<usize>,
    dofs: usize,
    frames: usize,
    fps: f64,
    frame_rate: String,
    duration_seconds: f64,
    length_unit: String,
    cm_per_unit: Option<f32>,
    scale: motion::units::Scale,
    /// Whether the skeleton file was picked automatically (not given with --asf).
    skeleton_found: bool,
    angle_unit: &'static str,
    bap_ids: Option<Vec<u16>>,
}

pub(crate) fn load(path: &Path, asf: Option<&Path>, fps: Option<FrameRate>) -> anyhow::Result<(Motion, Option<PathBuf>)> {
    let format = Format::from_path(path);
    let skeleton_file = match (format, asf) {
        (Some(Format::Amc), Some(a)) => Some(a.to_path_buf()),
        (Some(Format::Amc), None) => Some(motion::find_asf(path)?),
        _ => None,
    };
    let m = motion::load(path, skeleton_file.as_deref(), fps)?;
    Ok((m, skeleton_file))
}

pub fn info(a: InfoArgs) -> anyhow::Result<ExitCode> {
    let (mut m, skeleton_file) = load(&a.motion, a.asf.as_deref(), a.fps)?;
    let scale = motion::units::resolve(&mut m, a.cm_per_unit);
    let format = Format::from_path(&a.motion).map_or("?", Format::name);
    let skel = m.skeleton.as_ref();
    let cm = skel.and_then(|s| s.cm_per_unit);
    let length_unit = match (skel, cm) {
        (None, _) => "none (no skeleton)".to_string(),
        (Some(_), Some(_)) => format!("file units, {}", scale.describe()),
        (Some(s), None) if s.convention == Convention::Bvh => "file units (BVH does not declare them)".to_string(),
        (Some(_), None) => "file units (not declared)".to_string(),
    };
    let angle_unit = match skel {
        Some(s) if !s.degrees => "radians",
        _ => "degrees",
    };
    let info = Info {
        file: a.motion.display().to_string(),
        format,
        skeleton_file: skeleton_file.as_ref().map(|p| p.display().to_string()),
        name: m.name.clone(),
        joints: skel.map(|s| s.joints.len()),
        dofs: m.dof_count(),
        frames: m.frame_count(),
        fps: m.frame_rate.fps(),
        frame_rate: m.frame_rate.to_string(),
        duration_seconds: m.duration_seconds(),
        length_unit,
        cm_per_unit: cm,
        skeleton_found: a.asf.is_none() && skeleton_file.is_some(),
        scale,
        angle_unit,
        bap_ids: m.bap_ids.clone(),
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&info)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("file:      {}", info.file);
    println!("format:    {}", info.format);
    if let Some(s) = &info.skeleton_file {
        let how = if info.skeleton_found { " (picked automatically from the motion's folder; --asf chooses another)" } else { "" };
        println!("skeleton:  {s}{how}");
    }
    println!("name:      {}", info.name);
    match info.joints {
        Some(j) => println!("joints:    {j}"),
        None => println!("joints:    none (BAP data: MPEG-4 body parameters, no skeleton)"),
    }
    println!("DOFs:      {}", info.dofs);
    if let Some(ids) = &info.bap_ids {
        let list: Vec<String> = ids.iter().map(u16::to_string).collect();
        println!("BAP ids:   {}", list.join(" "));
    }
    println!("frames:    {}", info.frames);
    let rate_note = if a.fps.is_none() && Format::from_path(&a.motion) == Some(Format::Amc) { " (AMC default; set with --fps)" } else { "" };
    println!("fps:       {}{rate_note}", info.frame_rate);
    println!("duration:  {:.3} s", info.duration_seconds);
    println!("lengths:   {}", info.length_unit);
    if info.joints.is_some() {
        println!("measured:  {}", measured_points(&m));
    }
    println!("angles:    {}", info.angle_unit);
    Ok(ExitCode::SUCCESS)
}

/// `N joints with distinct positions (of P points)`: what errors are measured over.
fn measured_points(m: &Motion) -> String {
    match m.skeleton.as_ref().map(motion::kinematics::Fk::new) {
        Some(Ok(fk)) => {
            let kept = fk.distinct_joint_points().len();
            format!("{kept} joints with distinct positions (of {} points; End Sites and joints on their parent are not measured)", fk.point_count())
        }
        _ => "-".into(),
    }
}

pub fn convert(a: ConvertArgs) -> anyhow::Result<ExitCode> {
    let (in_sib, out_sib) = (is_sib(&a.input), is_sib(&a.output));
    if same_file(&a.input, &a.output) {
        bail!("{}: input and output are the same file; choose another output name", a.output.display());
    }
    if in_sib && out_sib {
        bail!("{} and {} are both SIB files: convert turns SIB into a motion file or a motion file into SIB", a.input.display(), a.output.display());
    }
    if out_sib {
        return convert_to_sib(&a);
    }
    let Some(out_format) = Format::from_path(&a.output) else {
        bail!("{}: unknown output extension; use .amc, .bvh, .bap or .sib", a.output.display());
    };
    if a.cm_per_unit.is_some() && !out_sib {
        bail!("--cm-per-unit sets the scale of a .sib output's bound; a motion file does not store it");
    }
    if a.skeleton.is_some() && !in_sib {
        bail!("--skeleton is for a .sib input without a skel chunk; for an .amc input give its skeleton with --asf");
    }
    let m = if in_sib {
        if a.fps.is_some() {
            bail!("--fps: a SIB file states its frame rate; it is kept");
        }
        motion_from_sib_file(&a.input, a.skeleton.as_deref(), Recovery::Strict)?
    } else {
        load(&a.input, a.asf.as_deref(), a.fps)?.0
    };
    let inputs: Vec<&Path> = [Some(a.input.as_path()), a.asf.as_deref(), a.skeleton.as_deref()].into_iter().flatten().collect();
    check_motion_output(&m, &a.output, &inputs)?;
    let (m, note) = for_format(m, out_format)?;
    let written = save_motion(&m, &a.output, a.force)?;
    note_amc_rate(&m, &a.output);
    for p in &written {
        println!("wrote {}", p.display());
    }
    println!("{} frames, {} DOFs{note}", m.frame_count(), m.dof_count());
    Ok(ExitCode::SUCCESS)
}

pub(crate) fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// An Acclaim skeleton written as BVH is re-expressed first, so that we can say what
/// changed; every other motion goes to its writer as it is.
fn for_format(m: Motion, out_format: Format) -> anyhow::Result<(Motion, String)> {
    if out_format == Format::Bvh && m.skeleton.as_ref().is_some_and(|s| s.convention == Convention::Acclaim) {
        let input_dofs = m.dof_count();
        let b = motion::bvh::from_acclaim(&m)?;
        let note = format!(" (Acclaim skeleton expressed as BVH: {input_dofs} -> {} DOFs)", b.dof_count());
        return Ok((b, note));
    }
    Ok((m, String::new()))
}

/// `motion::save`, with the `--force` hint on an existing output.
fn save_motion(m: &Motion, out: &Path, force: bool) -> anyhow::Result<Vec<PathBuf>> {
    motion::save(m, out, None, force).map_err(|e| match e {
        WriteError::Exists(p) => anyhow::anyhow!("{}: already exists; pass --force to overwrite it", p.display()),
        other => anyhow::Error::new(other),
    })
}

pub(crate) fn is_sib(p: &Path) -> bool {
    p.extension().is_some_and(|e| e.eq_ignore_ascii_case("sib"))
}

/// The directory an output goes to must exist (we do not create it).
pub(crate) fn check_output_dir(out: &Path) -> anyhow::Result<()> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            bail!("{}: directory does not exist (create it first)", dir.display());
        }
    }
    Ok(())
}

/// Refuses a motion output (and, for `.amc`, the `.asf` written beside it) that is
/// one of the inputs, or whose directory does not exist.
fn check_motion_output(m: &Motion, out: &Path, inputs: &[&Path]) -> anyhow::Result<()> {
    check_output_dir(out)?;
    let mut outputs = vec![out.to_path_buf()];
    if Format::from_path(out) == Some(Format::Amc) && m.skeleton.as_ref().is_some_and(|s| s.convention == Convention::Acclaim) {
        outputs.push(out.with_extension("asf"));
    }
    for o in &outputs {
        if let Some(i) = inputs.iter().find(|i| same_file(i, o)) {
            bail!("{}: is one of the inputs ({}); choose another output name", o.display(), i.display());
        }
    }
    Ok(())
}

/// `sibap decode FILE.sib -o OUT.bvh|OUT.amc|OUT.bap`: the decoded frames as a motion
/// file, with the skeleton of the `skel` chunk (or of `--skeleton FILE`).
pub fn decode_to_motion_file(file: &Path, output: &Path, skeleton: Option<&Path>, force: bool, recover: bool) -> anyhow::Result<ExitCode> {
    let out_format = Format::from_path(output).ok_or_else(|| anyhow::anyhow!("{}: not a motion file extension (.amc, .bvh, .bap)", output.display()))?;
    let recovery = if recover { Recovery::ResumeAtAnchor } else { Recovery::Strict };
    let m = motion_from_sib_file(file, skeleton, recovery)?;
    let inputs: Vec<&Path> = [Some(file), skeleton].into_iter().flatten().collect();
    check_motion_output(&m, output, &inputs)?;
    let (n, dofs) = (m.frame_count(), m.dof_count());
    let (m, note) = for_format(m, out_format)?;
    let written = save_motion(&m, output, force)?;
    note_amc_rate(&m, output);
    for p in &written {
        println!("wrote {}", p.display());
    }
    eprintln!("decoded {n} frames x {dofs} DOFs to {} ({}){note}", output.display(), out_format.name());
    Ok(ExitCode::SUCCESS)
}

/// Reads and decodes a SIB file into a [`Motion`] (see [`motion_from_sib`]).
pub(crate) fn motion_from_sib_file(path: &Path, skeleton: Option<&Path>, recovery: Recovery) -> anyhow::Result<Motion> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {} (check the path)", path.display()))?;
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "sib".into());
    motion_from_sib(&bytes, &name, &path.display().to_string(), skeleton, recovery)
}

/// A decoded SIB or compact file as a [`Motion`], in the columns of the motion it was encoded
/// from:
/// - with a skeleton (the `skel` chunk, or `skeleton_file`): every source DOF is the
///   motion column of the channel that names it, DOF names `joint.channel` as the
///   readers spell them (`lfemur.rx`, `Hips.Xrotation`);
/// - MPEG-4 BAP profile without `skel`: BAP data, source DOF `k` is BAP `k + 1`; the
///   columns are the BAPs the file codes or whose initial value is not 0 (a BAP that
///   was 0 throughout is indistinguishable from one never sent).
pub(crate) fn motion_from_sib(bytes: &[u8], name: &str, file: &str, skeleton_file: Option<&Path>, recovery: Recovery) -> anyhow::Result<Motion> {
    let mut opts = DecoderOptions::default();
    if recovery != Recovery::Strict {
        opts = opts.with_recovery(recovery);
    }
    let d = sibap::decode_any(bytes, opts).map_err(|e| anyhow::anyhow!("{file}: {e} (run `sibap validate` for a full report)"))?;
    let h = &d.header;
    let big_m = h.source_dofs as usize;
    let frame_rate = sibap_encoder::bridge::frame_rate_from_file(h.frame_rate);
    if h.profile == Profile::Mpeg4Bap && d.skeleton.is_none() {
        if skeleton_file.is_some() {
            bail!("{file}: MPEG-4 BAP profile (body parameters, no skeleton): --skeleton has no meaning here; write .bap");
        }
        let mut used = vec![false; big_m];
        for &c in &h.column_order {
            used[c as usize] = true;
        }
        for (k, v) in h.initial_pose.iter().enumerate() {
            if *v != 0.0 {
                used[k] = true;
            }
        }
        if !used.iter().any(|u| *u) {
            used.iter_mut().for_each(|u| *u = true);
        }
        let cols: Vec<usize> = (0..big_m).filter(|&k| used[k]).collect();
        let values = d.frames.chunks_exact(big_m.max(1)).flat_map(|row| cols.iter().map(|&k| row[k])).collect();
        return Ok(Motion {
            name: name.to_string(),
            frame_rate,
            dof_names: cols.iter().map(|k| format!("bap{}", k + 1)).collect(),
            bap_ids: Some(cols.iter().map(|&k| k as u16 + 1).collect()),
            skeleton: None,
            values,
        });
    }
    let skeleton = match (&d.skeleton, skeleton_file) {
        (_, Some(p)) => {
            if d.skeleton.is_some() {
                eprintln!("sibap: note: {file} has a skel chunk; using the skeleton of {} as asked", p.display());
            }
            skeleton_from_path(p)?
        }
        (Some((s, _)), None) => sibap_encoder::bridge::skeleton_from_file(s),
        (None, None) => {
            let why = if sibap::compact::is_compact(bytes) { " (a compact file keeps none)" } else { "" };
            bail!("{file}: has no skel chunk{why}, so its DOFs have no skeleton: pass --skeleton FILE (a .asf or .bvh with the hierarchy)")
        }
    };
    let from = skeleton_file.map_or_else(|| "the skel chunk".to_string(), |p| p.display().to_string());
    let mut dof_names: Vec<Option<String>> = vec![None; big_m];
    for j in &skeleton.joints {
        for c in &j.channels {
            let suffix = match skeleton.convention {
                Convention::Acclaim => c.kind.acclaim_name(),
                Convention::Bvh => c.kind.bvh_name(),
            };
            match dof_names.get_mut(c.dof) {
                Some(slot @ None) => *slot = Some(format!("{}.{suffix}", j.name)),
                Some(Some(_)) => bail!("{file}: the skeleton of {from} drives DOF {} twice", c.dof),
                None => bail!("{file}: the skeleton of {from} drives DOF {} but the file has {big_m} DOFs; is it the right skeleton?", c.dof),
            }
        }
    }
    let driven = dof_names.iter().filter(|n| n.is_some()).count();
    if driven != big_m {
        bail!("{file}: the skeleton of {from} drives {driven} DOFs but the file has {big_m}; is it the right skeleton?");
    }
    Ok(Motion {
        name: name.to_string(),
        frame_rate,
        dof_names: dof_names.into_iter().map(|n| n.expect("every DOF is driven")).collect(),
        bap_ids: None,
        skeleton: Some(skeleton),
        values: d.frames,
    })
}

/// The skeleton of `--skeleton FILE`: an `.asf` (channels numbered in skeleton
/// order, root first), or the skeleton of a `.bvh` or `.amc` motion (numbered in that
/// file's channel order, the order the encoder kept).
fn skeleton_from_path(p: &Path) -> anyhow::Result<Skeleton> {
    let is_asf = p.extension().is_some_and(|e| e.eq_ignore_ascii_case("asf"));
    if is_asf {
        let bytes = std::fs::read(p).with_context(|| format!("--skeleton {}: cannot read it", p.display()))?;
        let text = String::from_utf8_lossy(&bytes);
        return Ok(motion::asf::parse(&text, &p.display().to_string())?.skeleton);
    }
    match Format::from_path(p) {
        Some(Format::Bvh | Format::Amc) => {
            let m = motion::load(p, None, None)?;
            m.skeleton.ok_or_else(|| anyhow::anyhow!("--skeleton {}: has no skeleton", p.display()))
        }
        _ => bail!("--skeleton {}: expected a .asf or .bvh file (or an .amc beside its .asf)", p.display()),
    }
}

/// `sibap convert MOTION OUT.sib`: the encoder of `sibap encode` with its defaults.
fn convert_to_sib(a: &ConvertArgs) -> anyhow::Result<ExitCode> {
    if a.skeleton.is_some() {
        bail!("--skeleton is for a .sib input; the motion file gives its own skeleton (an .amc's with --asf)");
    }
    check_output_dir(&a.output)?;
    if a.output.exists() && !a.force {
        bail!("{}: already exists; pass --force to overwrite it", a.output.display());
    }
    crate::cmd_encode::check_sib_extension(&a.output)?;
    let (mut m, skeleton_file) = load(&a.input, a.asf.as_deref(), a.fps)?;
    let scale = motion::units::resolve(&mut m, a.cm_per_unit);
    if skeleton_file.as_deref().is_some_and(|s| same_file(s, &a.output)) {
        bail!("{}: is one of the inputs; choose another output name", a.output.display());
    }
    let e = crate::cmd_encode::encode_default(&m)?;
    motion::write_atomic(&a.output, &e.bytes, a.force).map_err(|e| anyhow::anyhow!("{e} (pass --force to replace it)"))?;
    let r = &e.report;
    let (def, max, unit) = match (r.def_cm, r.max_error_cm) {
        (Some(d), Some(x)) => (d, x, "cm"),
        _ => (r.def, r.max_error, r.unit),
    };
    println!("wrote {}", a.output.display());
    if let Some(s) = &skeleton_file {
        println!("skeleton {}", s.display());
    }
    println!("scale    {}", scale.describe());
    println!(
        "{} frames, {} DOFs: {} bytes, DEF {def:.4} {unit}, max error {max:.4} {unit} (the default encoder of `sibap encode`: SIB 1.1 predictive, max joint error <= 0.25)",
        m.frame_count(),
        m.dof_count(),
        e.bytes.len()
    );
    Ok(ExitCode::SUCCESS)
}

/// AMC files carry no frame rate (readers assume 120): say so when the motion has another.
fn note_amc_rate(m: &Motion, out: &Path) {
    if Format::from_path(out) == Some(Format::Amc) && m.frame_rate != motion::amc::DEFAULT_FRAME_RATE {
        eprintln!("sibap: note: AMC files carry no frame rate; read {} back with --fps {}", out.display(), m.frame_rate);
    }
}
