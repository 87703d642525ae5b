//! `sibap check ORIGINAL THEIR.sib`: check an encoder's output against the motion
//! it encodes (spec 12.4). Validates the file, decodes it with the reference
//! decoder, and measures the decoded frames against the source motion: DEF (the
//! paper's eqs. (8)-(9)), the maximum error and the per-joint errors, in centimetres
//! when the skeleton's scale is known. Exit status: 0 when the file is valid and the
//! bound (if any) holds, 1 when the bound fails, 3 when the file is invalid; 2 for
//! unusable inputs (unreadable files, a frame or DOF count that differs from the
//! source's).

use anyhow::{bail, Context as _};
use clap::Args;
use serde_json::json;
use sibap_motion::kinematics::{distance, Fk};
use sibap_motion::metrics::{Reference, Space};
use std::path::PathBuf;
use std::process::ExitCode;

/// Exit status of a file that fails validation or decoding.
pub const EXIT_INVALID: u8 = 3;
/// Exit status of a valid file that exceeds the bound.
pub const EXIT_BOUND: u8 = 1;

#[derive(Args)]
pub struct CheckArgs {
    /// The source motion that was encoded (.amc, .bvh or .bap).
    pub original: PathBuf,
    /// The SIB or compact file to check.
    pub file: PathBuf,
    /// Skeleton of an .amc source (default: the .asf beside it, as for `sibap info`).
    #[arg(long, value_name = "FILE")]
    pub asf: Option<PathBuf>,
    /// Fail (exit 1) when DEF exceeds this many centimetres.
    #[arg(long, value_name = "X", group = "bound")]
    pub max_def_cm: Option<f64>,
    /// Fail (exit 1) when the largest single point error exceeds this many centimetres.
    #[arg(long, value_name = "X", group = "bound")]
    pub max_error_cm: Option<f64>,
    /// Fail when DEF exceeds X in the report's unit (for sources without a known
    /// scale: file units, or degrees for BAP data without a skeleton).
    #[arg(long, value_name = "X", group = "bound")]
    pub max_def: Option<f64>,
    /// Fail when the largest error exceeds X in the report's unit.
    #[arg(long, value_name = "X", group = "bound")]
    pub max_error: Option<f64>,
    /// Centimetres per length unit of the source, overriding what the source (ASF
    /// `:units`) or THEIR.sib's `skel` chunk says.
    #[arg(long, value_name = "F")]
    pub cm_per_unit: Option<f32>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn check(a: CheckArgs) -> anyhow::Result<ExitCode> {
    let bytes = std::fs::read(&a.file).with_context(|| format!("cannot read {}", a.file.display()))?;
    let mut motion = sibap_motion::load(&a.original, a.asf.as_deref(), None).map_err(|e| anyhow::anyhow!("{e}"))?;
    let file_name = a.file.display().to_string();
    let original_name = a.original.display().to_string();

    // 1. Validity.
    // A compact file (spec 14): its expansion validated, offsets mapped back.
    let report = &sibap::validator::validate(&bytes);
    let decoded = sibap::decode_any(&bytes, sibap::DecoderOptions::default());
    let mut validation = json!({ "valid": report.valid, "errors": report.errors, "warnings": report.warnings, "infos": report.infos });
    if let Some(compact) = &report.compact {
        validation["container"] = compact.container.into();
        validation["expansion_bytes"] = compact.expansion_bytes.into();
    }
    let container = if report.compact.is_some() { " (a compact file)" } else { "" };
    let decoded = match (report.valid, decoded) {
        (true, Ok(d)) => d,
        (_, result) => {
            let first = report.issues.iter().find(|i| i.severity == sibap::validator::Severity::Error);
            let why = match (&result, first) {
                (Err(e), _) => e.to_string(),
                (Ok(_), Some(i)) => format!("{} at byte {}: {}", i.code, i.offset, i.message),
                (Ok(_), None) => "the validator reports the file invalid".into(),
            };
            if a.json {
                let out = json!({ "original": original_name, "file": file_name, "validation": validation, "error": why, "pass": false });
                println!("{}", serde_json::to_string_pretty(&out)?);
            } else {
                println!("{file_name}{container}: INVALID: {why}");
                println!("(run `sibap validate {file_name}` for every issue)");
            }
            return Ok(ExitCode::from(EXIT_INVALID));
        }
    };

    // 2. Shape against the source.
    let (n, big_m) = (decoded.header.frame_count as usize, decoded.header.source_dofs as usize);
    let (src_n, src_m) = (motion.frame_count(), motion.dof_count());
    // Source DOF of each motion column: the same index, or for MPEG-4 BAP data in a
    // profile-1 file the BAP id minus one (spec 4.2).
    let columns: Vec<usize> = match (&motion.bap_ids, decoded.header.profile) {
        (Some(ids), sibap::Profile::Mpeg4Bap) => ids.iter().map(|&id| id as usize - 1).collect(),
        _ => (0..src_m).collect(),
    };
    let needed = columns.iter().max().map_or(0, |c| c + 1);
    let shape_ok = if motion.bap_ids.is_some() && decoded.header.profile == sibap::Profile::Mpeg4Bap { big_m >= needed } else { big_m == src_m };
    if !shape_ok {
        let want = if motion.bap_ids.is_some() && decoded.header.profile == sibap::Profile::Mpeg4Bap {
            format!("needs at least {needed} (its largest BAP id)")
        } else {
            format!("has {src_m} DOF columns")
        };
        bail!("{file_name} has {big_m} source DOFs but {original_name} {want}: it does not encode this motion");
    }
    if n != src_n {
        bail!("{file_name} has {n} frames but {original_name} has {src_n}: it does not encode this motion (or not all of it)");
    }
    let mut values = vec![0f32; n * src_m];
    for i in 0..n {
        for (c, &k) in columns.iter().enumerate() {
            values[i * src_m + c] = decoded.frames[i * big_m + k];
        }
    }
    let mut notes = Vec::new();
    if (decoded.header.frame_rate.num as u64) * (motion.frame_rate.den as u64) != (motion.frame_rate.num as u64) * (decoded.header.frame_rate.den as u64) {
        notes.push(format!("frame rate {}/{} differs from the source's {}", decoded.header.frame_rate.num, decoded.header.frame_rate.den, motion.frame_rate));
    }

    // 3. The unit: --cm-per-unit, else the source's, else THEIR.sib's skel chunk,
    // else (CMU-style BVH) the scale inferred as `encode` infers it.
    let sib_scale = decoded.skeleton.as_ref().and_then(|(s, _)| s.cm_per_unit).filter(|c| c.is_finite() && *c > 0.0);
    let mut scale_source = "unknown";
    if let Some(skel) = motion.skeleton.as_mut() {
        let from_source = skel.cm_per_unit.filter(|c| c.is_finite() && *c > 0.0);
        let (scale, source) = match (a.cm_per_unit, from_source, sib_scale) {
            (Some(c), _, _) => (Some(c), "--cm-per-unit"),
            (None, Some(c), _) => (Some(c), "the source skeleton"),
            (None, None, Some(c)) => (Some(c), "the skel chunk of the SIB file"),
            _ => match sibap_motion::units::infer_bvh_cm_per_unit(skel) {
                Some((c, _)) => (Some(c), "INFERRED (CMU-style BVH joint names and rest height; --cm-per-unit overrides)"),
                None => (None, "unknown"),
            },
        };
        if let Some(c) = a.cm_per_unit {
            if !(c.is_finite() && c > 0.0) {
                bail!("--cm-per-unit must be a positive number");
            }
        }
        skel.cm_per_unit = scale;
        scale_source = source;
    }
    let reference = Reference::new(&motion).map_err(|e| anyhow::anyhow!("{original_name}: {e}"))?;
    let r = reference.measure(&values);
    let cm = r.def_cm.is_some();
    let unit = match (r.space, cm) {
        (Space::Angle, _) => "degrees (angle space: no skeleton, errors are per DOF)",
        (Space::Position, true) => "cm",
        (Space::Position, false) => "file units (the skeleton's scale is unknown: pass --cm-per-unit)",
    };
    let short_unit = match (r.space, cm) {
        (Space::Angle, _) => "deg",
        (Space::Position, true) => "cm",
        _ => "units",
    };
    let scale = motion.skeleton.as_ref().and_then(|s| s.cm_per_unit).map_or(1.0, f64::from);
    let to_unit = |x: f64| if cm { x * scale } else { x };

    // 4. Per item maximum and where the largest error is.
    let (per_max, worst) = per_item_max(&motion, &values);
    let names = reference.item_names().to_vec();
    let def = to_unit(r.def);
    let max_error = to_unit(r.max_error);
    let rms = to_unit(r.rms);

    // 5. The bound.
    let bound = match (a.max_def_cm, a.max_error_cm, a.max_def, a.max_error) {
        (Some(x), ..) => Some(("DEF", x, true, def)),
        (_, Some(x), ..) => Some(("max error", x, true, max_error)),
        (_, _, Some(x), _) => Some(("DEF", x, false, def)),
        (_, _, _, Some(x)) => Some(("max error", x, false, max_error)),
        _ => None,
    };
    if let Some((what, _, true, _)) = bound {
        if !cm {
            bail!(
                "cannot check a {what} bound in cm: {}; use --cm-per-unit F, or --max-def / --max-error in the report's unit",
                if r.space == Space::Angle { "the source has no skeleton (errors are in degrees)" } else { "the skeleton's scale is unknown" }
            );
        }
    }
    let pass = bound.is_none_or(|(_, x, _, v)| v <= x);

    if a.json {
        let per: Vec<_> = names
            .iter()
            .enumerate()
            .map(|(j, name)| json!({ "name": name, "mean": to_unit(r.per_joint_mean[j]), "rms": to_unit(r.per_joint_rms[j]), "max": to_unit(per_max[j]) }))
            .collect();
        let out = json!({
            "original": original_name,
            "file": file_name,
            "validation": validation,
            "frames": n,
            "dofs": big_m,
            "space": r.space,
            "unit": short_unit,
            "scale_source": scale_source,
            "def": def,
            "max_error": max_error,
            "max_error_at": worst.map(|(frame, item)| json!({ "frame": frame, "item": names.get(item) })),
            "rms": rms,
            "per_item": per,
            "bound": bound.map(|(what, x, _, v)| json!({ "metric": what, "limit": x, "value": v, "unit": short_unit, "pass": v <= x })),
            "notes": notes,
            "pass": pass,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "file       {file_name}{container}: valid ({} errors, {} warnings, {} infos; `sibap validate` lists them)",
            report.errors, report.warnings, report.infos
        );
        println!("source     {original_name}: {n} frames x {big_m} DOFs, matching the file");
        for note in &notes {
            println!("note       {note}");
        }
        let items = if r.space == Space::Position { format!("{} points (joint positions)", r.items) } else { format!("{} DOF columns", r.items) };
        println!("measured   {items}; unit {unit}{}", if cm { format!(" (scale from {scale_source})") } else { String::new() });
        let sum = if r.space == Space::Position { "sum over points" } else { "sum over DOFs" };
        println!("DEF        {def:.4} {short_unit} (paper eqs. 8-9: {sum} per frame, mean over frames)");
        let at = worst.map_or(String::new(), |(f, j)| format!(" ({} in frame {f})", names.get(j).map_or("?", String::as_str)));
        println!("max error  {max_error:.4} {short_unit}{at}");
        println!("rms        {rms:.4} {short_unit}");
        println!("per {:<6}  {:>10} {:>10} {:>10}  ({short_unit})", if r.space == Space::Position { "point" } else { "DOF" }, "mean", "rms", "max");
        let w = names.iter().map(String::len).max().unwrap_or(4).max(10);
        for (j, name) in names.iter().enumerate() {
            println!("  {name:<w$} {:>10.4} {:>10.4} {:>10.4}", to_unit(r.per_joint_mean[j]), to_unit(r.per_joint_rms[j]), to_unit(per_max[j]));
        }
        match bound {
            Some((what, x, _, v)) => {
                println!("bound      {what} {v:.4} {short_unit} {} {x} {short_unit}: {}", if v <= x { "<=" } else { ">" }, if v <= x { "PASS" } else { "FAIL" })
            }
            None => println!("bound      none given (--max-def-cm X or --max-error-cm X); the file is valid"),
        }
    }
    Ok(if pass { ExitCode::SUCCESS } else { ExitCode::from(EXIT_BOUND) })
}

/// Per item (point or DOF) the largest error over frames, in file units or
/// degrees, and (frame, item) of the overall largest.
fn per_item_max(original: &sibap_motion::Motion, decoded: &[f32]) -> (Vec<f64>, Option<(usize, usize)>) {
    let m = original.dof_count();
    let mut worst: Option<(usize, usize)> = None;
    let mut best = -1.0f64;
    let mut note = |e: f64, f: usize, j: usize, best: &mut f64| {
        if e > *best || e.is_nan() {
            *best = e;
            worst = Some((f, j));
        }
    };
    if m == 0 {
        return (Vec::new(), None);
    }
    match original.skeleton.as_ref().and_then(|s| Fk::new(s).ok()) {
        Some(fk) => {
            let mut out = vec![0f64; fk.point_count()];
            let (mut a, mut b) = (fk.new_pose(), fk.new_pose());
            for (f, (x, y)) in original.values.chunks_exact(m).zip(decoded.chunks_exact(m)).enumerate() {
                fk.compute(x, &mut a);
                fk.compute(y, &mut b);
                for (j, (p, q)) in a.positions().iter().zip(b.positions()).enumerate() {
                    let e = distance(p, q);
                    out[j] = out[j].max(e);
                    note(e, f, j, &mut best);
                }
            }
            (out, worst)
        }
        None => {
            let mut out = vec![0f64; m];
            for (f, (x, y)) in original.values.chunks_exact(m).zip(decoded.chunks_exact(m)).enumerate() {
                for (j, (p, q)) in x.iter().zip(y).enumerate() {
                    let e = (f64::from(*p) - f64::from(*q)).abs();
                    out[j] = out[j].max(e);
                    note(e, f, j, &mut best);
                }
            }
            (out, worst)
        }
    }
}
