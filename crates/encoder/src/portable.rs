//! Only files the default decoder accepts (spec 12.1 [ENC-1], [ENC-2]; the bounds of
//! 12.2).
//!
//! Two kinds of bound apply to what the encoder writes:
//!
//! - the **format's own**, which no option lifts: a `skel` joint name is 1 to 255
//!   bytes (its length is one byte), at most 65,535 joints and source DOFs (16-bit
//!   counts), at most 2^32 − 1 frames;
//! - the **default decoder limits** of spec 8 (`sibap::Limits::default()`): 1,024
//!   source DOFs, 2^24 frames, `4·n·M <= 2^30` decoded bytes, 1,024 joints, 16 MiB per
//!   chunk. A file past one of them is valid, but every decoder with the default
//!   limits rejects it; the encoder writes one only when asked
//!   ([`Portability::AllowNonportable`]), and then names each limit it raised.
//!
//! Everything that can be known from the motion alone is checked by
//! [`check_motion`], before any work; the segment sizes, known once they are built,
//! by `check_file`.

use crate::EncodeError;
use sibap::{Limits, SibFile};
use sibap_motion::Motion;

/// Whether the encoder may write a file past the default decoder limits.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub enum Portability {
    /// Refuse, with the reason, any motion whose file a default decoder would reject
    /// (the default).
    #[default]
    DefaultLimits,
    /// Write it anyway, up to the format's own bounds; each default limit the file
    /// goes past is listed in [`crate::Encoded::limits_raised`].
    AllowNonportable,
}

/// What the option that lifts the default limits is called, for messages.
pub const ALLOW_OPTION: &str = "--allow-nonportable";

/// The longest `skel` joint name, in bytes (its `name_len` is a `u8`, spec 6.1).
pub const MAX_NAME_BYTES: usize = 255;

/// The limits the file is written and checked against.
pub(crate) fn write_limits(p: Portability) -> Limits {
    match p {
        Portability::DefaultLimits => Limits::default(),
        Portability::AllowNonportable => Limits::unlimited(),
    }
}

/// The largest segment payload a file may have: the default chunk limit, unless
/// non-portable files are allowed (then the format's `u32` length).
pub(crate) fn max_chunk_payload(p: Portability) -> usize {
    match p {
        Portability::DefaultLimits => Limits::default().max_chunk_bytes as usize,
        Portability::AllowNonportable => u32::MAX as usize,
    }
}

/// A joint's name as a message shows it: quoted, and cut after 40 characters.
fn shown(name: &str) -> String {
    let mut s: String = name.chars().take(40).collect();
    if s.len() < name.len() {
        s.push_str("...");
    }
    format!("{s:?}")
}

/// One default limit: `Ok(None)` within it; past it, refused unless allowed, and then
/// `Ok(Some(what was raised))`.
fn default_limit(p: Portability, within: bool, what: String, limit: &str) -> Result<Option<String>, EncodeError> {
    if within {
        return Ok(None);
    }
    match p {
        Portability::DefaultLimits => Err(EncodeError::Input(format!(
            "{what}, past the default decoder limit {limit} (spec 8): every decoder with the default limits would reject the file; split or reduce the motion, or pass {ALLOW_OPTION} to write it anyway"
        ))),
        Portability::AllowNonportable => Ok(Some(format!("{what}, past the default decoder limit {limit}"))),
    }
}

/// Checks, before any work, what the motion alone decides: the format's own bounds
/// (never lifted) and the default decoder limits (lifted by
/// [`Portability::AllowNonportable`]). Returns the default limits the file will go
/// past (empty unless allowed). The error names the first joint or count at fault.
pub fn check_motion(motion: &Motion, p: Portability) -> Result<Vec<String>, EncodeError> {
    let d = Limits::default();
    let n = motion.frame_count() as u64;
    // M as the header will state it: the largest BAP id in the MPEG-4 profile, else
    // the motion's DOF count.
    let big_m = motion.bap_ids.as_ref().and_then(|ids| ids.iter().max()).map_or(motion.dof_count() as u64, |&m| m as u64);
    if n > u32::MAX as u64 {
        return Err(EncodeError::Input(format!("{n} frames: SIB counts frames in 32 bits; split the motion")));
    }
    if big_m > u16::MAX as u64 {
        return Err(EncodeError::Input(format!("{big_m} DOFs: SIB counts source DOFs in 16 bits (at most 65535)")));
    }
    let mut raised = Vec::new();
    raised.extend(default_limit(p, big_m <= d.max_source_dofs as u64, format!("{big_m} source DOFs"), &format!("M <= {}", d.max_source_dofs))?);
    raised.extend(default_limit(p, n <= d.max_frames as u64, format!("{n} frames"), &format!("n <= {}", d.max_frames))?);
    let decoded = 4 * n * big_m;
    raised.extend(default_limit(
        p,
        decoded <= d.max_decoded_bytes,
        format!("{n} frames x {big_m} DOFs decode to {decoded} bytes"),
        &format!("4nM <= {} bytes", d.max_decoded_bytes),
    )?);
    if let Some(skel) = &motion.skeleton {
        let joints = skel.joints.len();
        if joints > u16::MAX as usize {
            return Err(EncodeError::Input(format!(
                "{joints} joints: the skel chunk counts joints in 16 bits (at most 65535); joint {} {} is the first past it",
                u16::MAX,
                shown(&skel.joints[u16::MAX as usize].name)
            )));
        }
        for (i, j) in skel.joints.iter().enumerate() {
            if j.name.is_empty() || j.name.len() > MAX_NAME_BYTES {
                return Err(EncodeError::Input(format!(
                    "joint {i} {}: its name is {} bytes, and a skel joint name is 1 to {MAX_NAME_BYTES} bytes of UTF-8 (spec 6.1); rename the joint in the source file",
                    shown(&j.name),
                    j.name.len()
                )));
            }
        }
        let first_past =
            skel.joints.get(d.max_joints as usize).map_or(String::new(), |j| format!(" (joint {} {} is the first past it)", d.max_joints, shown(&j.name)));
        raised.extend(default_limit(p, joints <= d.max_joints as usize, format!("{joints} joints{first_past}"), &format!("J <= {}", d.max_joints))?);
    }
    Ok(raised)
}

/// Checks the built file's chunk sizes against the default chunk limit (or notes
/// them in `raised` when allowed). Run before the validating write, so the caller
/// gets the reason and the fix rather than a container error.
pub(crate) fn check_file(file: &SibFile, p: Portability, raised: &mut Vec<String>) -> Result<(), EncodeError> {
    let d = Limits::default();
    let h = &file.header;
    for (k, seg) in file.segments.iter().enumerate() {
        let len = seg.payload_len(h);
        if len > d.max_chunk_bytes as usize {
            match p {
                Portability::DefaultLimits => {
                    return Err(EncodeError::Options(format!(
                        "segment {k} would be {len} bytes, past the default decoder limit of {} bytes per chunk (spec 8); use a smaller --nd (now {}), or pass {ALLOW_OPTION}",
                        d.max_chunk_bytes, h.segment_frames
                    )))
                }
                Portability::AllowNonportable => {
                    raised.push(format!("segment {k} is {len} bytes, past the default decoder limit of {} bytes per chunk", d.max_chunk_bytes))
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain(joints: usize, name_len: usize) -> Motion {
        let mut m = sibap_motion::demo::walk_frames(3);
        let skel = m.skeleton.as_mut().unwrap();
        let template = skel.joints[1].clone();
        while skel.joints.len() < joints {
            let mut j = template.clone();
            j.channels.clear();
            j.parent = Some(skel.joints.len() - 1);
            j.name = format!("extra{}", skel.joints.len());
            skel.joints.push(j);
        }
        skel.joints[1].name = "n".repeat(name_len);
        m
    }

    #[test]
    fn names_past_255_bytes_are_refused_naming_the_joint_even_when_allowed() {
        for p in [Portability::DefaultLimits, Portability::AllowNonportable] {
            assert!(check_motion(&chain(3, 255), p).is_ok());
            let e = check_motion(&chain(3, 256), p).unwrap_err().to_string();
            assert!(e.starts_with("joint 1 \"nnnn") && e.contains("256 bytes") && e.contains("1 to 255"), "{e}");
        }
    }

    #[test]
    fn joints_past_1024_need_the_option_and_are_then_reported() {
        assert_eq!(check_motion(&chain(1024, 4), Portability::DefaultLimits).unwrap(), Vec::<String>::new());
        let e = check_motion(&chain(1025, 4), Portability::DefaultLimits).unwrap_err().to_string();
        assert!(e.contains("1025 joints") && e.contains("joint 1024 \"extra1024\"") && e.contains("J <= 1024") && e.contains(ALLOW_OPTION), "{e}");
        let raised = check_motion(&chain(1025, 4), Portability::AllowNonportable).unwrap();
        assert_eq!(raised.len(), 1);
        assert!(raised[0].contains("J <= 1024"), "{raised:?}");
    }
}
