//! `sibap view ORIGINAL DECODED.sib -o view.html`: a self-contained page that plays
//! the original motion and the decoded one, overlaid or side by side, with per-joint
//! error colours (viewer/README.md, "Page contract").
//!
//! The original is posed here with the motion crate's forward kinematics (world
//! positions in centimetres when the skeleton states its scale); the page decodes the
//! SIB bytes itself with `viewer/sib-decoder.js` and poses them the same way, so what
//! it shows is what a JavaScript decoder makes of the file. A compact file (spec 14)
//! is handed to the page as its expansion, the SIB file it stands for.

use anyhow::{bail, Context};
use base64::Engine as _;
use sibap_motion::kinematics::Fk;
use sibap_motion::{FrameRate, Motion};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

const TEMPLATE: &str = include_str!("../../../viewer/viewer.html");
const DECODER_JS: &str = include_str!("../../../viewer/sib-decoder.js");
const VIEWER_JS: &str = include_str!("../../../viewer/viewer.js");

/// The template's markers, in the order they stand in it.
const MARKERS: [&str; 4] = ["/*__ORIGINAL_JSON__*/", "/*__SIB_BASE64__*/", "/*__SIB_DECODER_JS__*/", "/*__SIB_VIEWER_JS__*/"];

/// The schema of the original-motion JSON the page reads.
pub const SCHEMA: &str = "sibap-view-original/1";

#[derive(clap::Args)]
pub struct ViewArgs {
    /// ORIGINAL DECODED.sib: the motion file that was encoded (.amc, .bvh) and the
    /// SIB file. With --demo, only DECODED.sib.
    #[arg(value_name = "FILES", num_args = 1..=2, required = true)]
    pub files: Vec<PathBuf>,
    /// The page to write (.html): one file, no network needed, opens from file://.
    #[arg(short, long, value_name = "OUT.html")]
    pub output: PathBuf,
    /// The original is the built-in demo walk (what `sibap demo -o FILE.sib` encodes).
    #[arg(long)]
    pub demo: bool,
    /// Skeleton of an .amc original (default: the matching .asf beside it).
    #[arg(long, value_name = "SKELETON")]
    pub asf: Option<PathBuf>,
    /// Frame rate of the original (AMC files carry none; default 120).
    #[arg(long, value_name = "F")]
    pub fps: Option<FrameRate>,
    /// Replace the output if it exists.
    #[arg(long)]
    pub force: bool,
}

pub fn view(a: ViewArgs) -> anyhow::Result<ExitCode> {
    let usage = "usage: sibap view ORIGINAL DECODED.sib -o view.html (or sibap view --demo DECODED.sib -o view.html)";
    let (original_path, sib_path) = match (a.demo, &a.files[..]) {
        (true, [sib]) => (None, sib.clone()),
        (true, _) => bail!("--demo takes the place of ORIGINAL: give only DECODED.sib; {usage}"),
        (false, [o, sib]) => (Some(o.clone()), sib.clone()),
        (false, [one]) => bail!(
            "{}: the page plays the original motion against the decoded one, so it needs both: the motion file that was encoded, then the .sib; {usage}",
            one.display()
        ),
        _ => bail!("{usage}"),
    };
    if !crate::cmd_motion::is_sib(&sib_path) {
        bail!("{}: DECODED must be a .sib file; {usage}", sib_path.display());
    }
    if original_path.as_deref().is_some_and(crate::cmd_motion::is_sib) {
        bail!("ORIGINAL must be the motion file that was encoded (.amc, .bvh), not a .sib; {usage}");
    }
    let ext = a.output.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext != "html" && ext != "htm" {
        bail!("{}: the page is HTML; name the output .html", a.output.display());
    }
    crate::cmd_motion::check_output_dir(&a.output)?;
    let inputs: Vec<&Path> = [original_path.as_deref(), Some(sib_path.as_path()), a.asf.as_deref()].into_iter().flatten().collect();
    if let Some(i) = inputs.iter().find(|i| crate::cmd_motion::same_file(i, &a.output)) {
        bail!("{}: is one of the inputs ({}); choose another output name", a.output.display(), i.display());
    }
    if a.output.exists() && !a.force {
        bail!("{}: already exists; pass --force to overwrite it", a.output.display());
    }

    let (motion, name) = match &original_path {
        None => (sibap_motion::demo::walk(), "built-in demo walk".to_string()),
        Some(p) => {
            let (mut m, _) = crate::cmd_motion::load(p, a.asf.as_deref(), a.fps)?;
            // The scale as `encode` settles it (inferred for CMU-style BVH).
            sibap_motion::units::resolve(&mut m, None);
            (m, file_name(p))
        }
    };
    let sib = std::fs::read(&sib_path).with_context(|| format!("cannot read {} (check the path)", sib_path.display()))?;
    let sib_name = file_name(&sib_path);
    let page = build_page(&motion, &name, &sib, &sib_name)?;
    sibap_motion::write_atomic(&a.output, page.html.as_bytes(), a.force).map_err(|e| anyhow::anyhow!("{e} (pass --force to replace it)"))?;
    println!("wrote {} ({} bytes)", a.output.display(), page.html.len());
    println!("original  {name}: {} frames, {} points, {}", motion.frame_count(), page.points, page.unit);
    println!("decoded   {sib_name}: {}", page.decoded);
    Ok(ExitCode::SUCCESS)
}

fn file_name(p: &Path) -> String {
    p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| p.display().to_string())
}

/// A built page and what to say about it.
pub struct Page {
    pub html: String,
    pub points: usize,
    /// e.g. `centimetres (1 unit = 5.6444 cm)` or `file units (scale unknown)`.
    pub unit: String,
    /// What the reference decoder makes of the SIB file (the page decodes it itself).
    pub decoded: String,
}

/// The page for `motion` (the original) and the SIB file `sib`.
pub fn build_page(motion: &Motion, name: &str, sib: &[u8], sib_name: &str) -> anyhow::Result<Page> {
    let skeleton = motion
        .skeleton
        .as_ref()
        .ok_or_else(|| anyhow::anyhow!("{name}: has no skeleton (MPEG-4 BAP data): the page draws skeletons, so it needs a motion with one (.amc, .bvh)"))?;
    let fk = Fk::new(skeleton).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    let positions = fk.positions(motion).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    let scale = fk.cm_per_unit();

    // A compact file goes to the page as its expansion (the page's decoder reads SIB
    // 1.x); one that does not expand goes as it is, and the page reports its rejection.
    let (sib, container) = match sibap::compact::is_compact(sib).then(|| sibap::compact::expand(sib, &sibap::Limits::default())) {
        Some(Ok(expansion)) => {
            let note = format!("compact file of {} bytes, given to the page as its expansion ({} bytes): ", sib.len(), expansion.len());
            (std::borrow::Cow::Owned(expansion), note)
        }
        _ => (std::borrow::Cow::Borrowed(sib), String::new()),
    };
    let sib: &[u8] = &sib;
    // The reference decoder's view of the file: whether it has a skeleton of its own,
    // and a line for the report. A file it rejects still makes a page: the page
    // reports the error and plays the original.
    let (has_skel, decoded) = match sibap::decode_any(sib, sibap::DecoderOptions::default()) {
        Ok(d) => {
            let h = &d.header;
            let mut s = format!("{container}SIB 1.{}, {} frames at {} fps, {} DOFs", h.version_minor, h.frame_count, h.frame_rate, h.source_dofs);
            if h.frame_count as usize != motion.frame_count() {
                s += &format!(" (the original has {} frames)", motion.frame_count());
            }
            if d.skeleton.is_none() {
                s += "; no skel chunk: the page poses it with the original's skeleton";
            }
            (d.skeleton.is_some(), s)
        }
        Err(e) => {
            eprintln!("sibap: warning: {sib_name}: {e}; the page will say so and show the original only");
            (false, format!("rejected by the reference decoder: {e}"))
        }
    };

    let round = |v: f64| (v * scale.unwrap_or(1.0) * 1e4).round() / 1e4;
    let mut original = serde_json::json!({
        "schema": SCHEMA,
        "name": name,
        "sib_name": sib_name,
        "frame_rate": motion.frame_rate.fps(),
        "unit": if scale.is_some() { "cm" } else { "file" },
        "cm_per_unit": scale,
        "units_inferred": false,
        "frame_count": motion.frame_count(),
        "points": fk.points().iter().map(|p| serde_json::json!({
            "name": p.name,
            "parent": p.segment_from.map_or(-1, |i| i as i64),
        })).collect::<Vec<_>>(),
        "positions": positions.iter().flat_map(|v| v.map(round)).collect::<Vec<f64>>(),
    });
    if !has_skel {
        original["skeleton"] = serde_json::to_value(skeleton)?;
    }
    let json = serde_json::to_string(&original)?.replace('<', "\\u003c").replace('\u{2028}', "\\u2028").replace('\u{2029}', "\\u2029");
    let b64 = base64::engine::general_purpose::STANDARD.encode(sib);
    let html = fill_template(TEMPLATE, [json.as_str(), b64.as_str(), DECODER_JS, VIEWER_JS])?;
    let unit = match scale {
        Some(c) => format!("centimetres (1 unit = {c:.4} cm)"),
        None => "file units (the scale is unknown)".to_string(),
    };
    Ok(Page { html, points: fk.point_count(), unit, decoded })
}

/// Replaces the four markers in one pass (text put in is never scanned again); each
/// must stand in the template exactly once, in the order of [`MARKERS`].
fn fill_template(template: &str, values: [&str; 4]) -> anyhow::Result<String> {
    for m in MARKERS {
        let count = template.matches(m).count();
        if count != 1 {
            bail!("internal error: viewer/viewer.html holds {m} {count} times, not once");
        }
    }
    let mut page = String::with_capacity(template.len() + values.iter().map(|v| v.len()).sum::<usize>());
    let mut rest = template;
    for (marker, value) in MARKERS.iter().zip(values) {
        let i = rest.find(marker).with_context(|| format!("internal error: viewer/viewer.html has {marker} out of order"))?;
        page.push_str(&rest[..i]);
        page.push_str(value);
        rest = &rest[i + marker.len()..];
    }
    page.push_str(rest);
    Ok(page)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markers_are_replaced_in_one_pass() {
        let t = "a/*__ORIGINAL_JSON__*/b/*__SIB_BASE64__*/c/*__SIB_DECODER_JS__*/d/*__SIB_VIEWER_JS__*/e";
        // A value holding a marker is not scanned again.
        let p = fill_template(t, ["/*__SIB_BASE64__*/", "2", "3", "4"]).unwrap();
        assert_eq!(p, "a/*__SIB_BASE64__*/b2c3d4e");
        assert!(fill_template("a/*__ORIGINAL_JSON__*/", ["1", "2", "3", "4"]).is_err());
        let twice = format!("{t}/*__SIB_BASE64__*/");
        assert!(fill_template(&twice, ["1", "2", "3", "4"]).is_err());
    }

    #[test]
    fn the_template_holds_every_marker_once() {
        for m in MARKERS {
            assert_eq!(TEMPLATE.matches(m).count(), 1, "{m}");
            assert!(!DECODER_JS.contains(m) && !VIEWER_JS.contains(m));
        }
    }
}
