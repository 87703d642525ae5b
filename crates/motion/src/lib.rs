//! Motion files and the one in-memory motion every reader produces.
//!
//! A [`Motion`] is an `n x m` matrix of `f32` degree-of-freedom values (row = frame),
//! with the frame rate, a name per DOF column and, when the source format has one,
//! the [`Skeleton`] that gives the columns a meaning in space. The column order is the
//! order of the input file's channels (AMC: the order of a frame's lines, each with its
//! ASF `dof` list; BVH: channel order; BAP: ascending BAP id), and every writer keeps it.
//!
//! Reading: [`load`] picks the reader by extension; each format module also parses
//! from a `&str` ([`bvh::parse`], [`asf::parse`] + [`amc::parse`], [`bap::parse`]),
//! which is what tests and fuzzers use. Every reader error is a [`ParseError`] naming
//! the file, the 1-based line and what was expected; no reader panics or
//! preallocates from a count the file declares.
//!
//! Writing: [`save`] picks the writer by extension and writes through
//! [`write_atomic`]. Writers print every number with the shortest text that parses
//! back to the same `f32`, so read -> write -> read is exact.

pub mod amc;
pub mod asf;
pub mod bap;
pub mod bvh;
pub mod demo;
pub mod kinematics;
pub mod metrics;
mod text;
pub mod units;

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A frame rate as an exact rational `num / den` frames per second.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct FrameRate {
    pub num: u32,
    pub den: u32,
}

impl FrameRate {
    pub const fn new(num: u32, den: u32) -> Self {
        FrameRate { num, den }
    }
    pub fn fps(self) -> f64 {
        self.num as f64 / self.den as f64
    }
    /// The exact rational closest to `1 / frame_time`: an integer rate when the rate,
    /// or the rate of the frame time rounded to a microsecond, is within 1e-4
    /// relative of one; else `1_000_000 / (frame time in µs)`.
    ///
    /// Idempotent: the rate of a result maps back to the same result, so a motion
    /// written with [`FrameRate::fps`] and read again keeps its rate. (Checking only
    /// the unrounded rate was not: 488.8883 fps became 1e6/2045 = 488.9976, which
    /// read back is within 1e-4 of 489; fuzz/regressions/motion_text/
    /// bap-frame-rate-not-idempotent.bap.)
    pub fn from_frame_time(frame_time: f64) -> Option<Self> {
        if !(frame_time.is_finite() && frame_time > 0.0) {
            return None;
        }
        let near_integer = |fps: f64| {
            let rounded = fps.round();
            (rounded >= 1.0 && ((fps - rounded) / rounded).abs() < 1e-4 && rounded <= u32::MAX as f64).then_some(rounded as u32)
        };
        if let Some(n) = near_integer(1.0 / frame_time) {
            return Some(FrameRate::new(n, 1));
        }
        let den = (frame_time * 1e6).round();
        if den < 1.0 || den > u32::MAX as f64 {
            return None;
        }
        if let Some(n) = near_integer(1e6 / den) {
            return Some(FrameRate::new(n, 1));
        }
        Some(FrameRate::new(1_000_000, den as u32))
    }
}

/// Parses `120`, `30000/1001` or `29.97` (a decimal rate becomes the rational
/// [`FrameRate::from_frame_time`] gives for its frame time).
impl std::str::FromStr for FrameRate {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.trim();
        let bad = || format!("`{s}` is not a frame rate (expected e.g. 120, 30000/1001 or 29.97)");
        if let Some((num, den)) = s.split_once('/') {
            let num: u32 = num.trim().parse().map_err(|_| bad())?;
            let den: u32 = den.trim().parse().map_err(|_| bad())?;
            if num == 0 || den == 0 {
                return Err(bad());
            }
            return Ok(FrameRate::new(num, den));
        }
        if let Ok(num) = s.parse::<u32>() {
            return if num == 0 { Err(bad()) } else { Ok(FrameRate::new(num, 1)) };
        }
        let fps: f64 = s.parse().map_err(|_| bad())?;
        if !(fps.is_finite() && fps > 0.0) {
            return Err(bad());
        }
        FrameRate::from_frame_time(1.0 / fps).ok_or_else(bad)
    }
}

impl fmt::Display for FrameRate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.den == 1 {
            write!(f, "{}", self.num)
        } else {
            write!(f, "{}/{}", self.num, self.den)
        }
    }
}

/// What one DOF channel of a joint drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[repr(u8)]
pub enum ChannelKind {
    Xposition = 0,
    Yposition = 1,
    Zposition = 2,
    Xrotation = 3,
    Yrotation = 4,
    Zrotation = 5,
}

impl ChannelKind {
    pub const ALL: [ChannelKind; 6] =
        [ChannelKind::Xposition, ChannelKind::Yposition, ChannelKind::Zposition, ChannelKind::Xrotation, ChannelKind::Yrotation, ChannelKind::Zrotation];
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(code as usize).copied()
    }
    pub fn code(self) -> u8 {
        self as u8
    }
    pub fn is_rotation(self) -> bool {
        (self as u8) >= 3
    }
    /// 0 for X, 1 for Y, 2 for Z.
    pub fn axis(self) -> usize {
        (self as usize) % 3
    }
    /// BVH spelling, e.g. `Xrotation`.
    pub fn bvh_name(self) -> &'static str {
        ["Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"][self as usize]
    }
    /// Acclaim spelling, e.g. `rx`, `tx`.
    pub fn acclaim_name(self) -> &'static str {
        ["tx", "ty", "tz", "rx", "ry", "rz"][self as usize]
    }
}

/// An Euler order: the axes in the order they are written (`XYZ` means the file
/// says "X Y Z"). How an order composes into a matrix is the convention's business
/// (see [`crate::kinematics`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[repr(u8)]
pub enum EulerOrder {
    XYZ = 0,
    XZY = 1,
    YXZ = 2,
    YZX = 3,
    ZXY = 4,
    ZYX = 5,
}

impl EulerOrder {
    pub const ALL: [EulerOrder; 6] = [EulerOrder::XYZ, EulerOrder::XZY, EulerOrder::YXZ, EulerOrder::YZX, EulerOrder::ZXY, EulerOrder::ZYX];
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(code as usize).copied()
    }
    pub fn code(self) -> u8 {
        self as u8
    }
    /// Axis indices (0 = X, 1 = Y, 2 = Z) in written order.
    pub fn axes(self) -> [usize; 3] {
        match self {
            EulerOrder::XYZ => [0, 1, 2],
            EulerOrder::XZY => [0, 2, 1],
            EulerOrder::YXZ => [1, 0, 2],
            EulerOrder::YZX => [1, 2, 0],
            EulerOrder::ZXY => [2, 0, 1],
            EulerOrder::ZYX => [2, 1, 0],
        }
    }
    pub fn from_axes(axes: [usize; 3]) -> Option<Self> {
        Self::ALL.iter().copied().find(|o| o.axes() == axes)
    }
}

/// Whose rules turn channels into joint transforms.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[repr(u8)]
pub enum Convention {
    /// Biovision BVH: a joint's offset is from its parent joint; its rotation channels
    /// compose in the order they are listed.
    Bvh = 0,
    /// Acclaim ASF/AMC: a bone's `offset` is `direction * length` (world frame at rest),
    /// local rotation `C * R(dof) * C^-1` with `C` from the bone's `axis`.
    Acclaim = 1,
}

impl Convention {
    pub fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Convention::Bvh),
            1 => Some(Convention::Acclaim),
            _ => None,
        }
    }
}

/// One DOF channel of a joint and the motion column that carries it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Channel {
    pub kind: ChannelKind,
    /// Column index into [`Motion::values`] rows.
    pub dof: usize,
}

/// A joint (BVH) or bone (Acclaim).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Joint {
    pub name: String,
    /// Index of the parent joint in [`Skeleton::joints`]; parents come before children.
    pub parent: Option<usize>,
    /// BVH: OFFSET from the parent joint. Acclaim: `direction * length` of the bone
    /// (for the root: the root `position`). File length units.
    pub offset: [f32; 3],
    /// Acclaim `axis` angles in degrees (root: the root `orientation`); zero for BVH.
    pub axis: [f32; 3],
    /// Acclaim: the order of the `axis` angles; BVH: XYZ (unused).
    pub axis_order: EulerOrder,
    /// The joint's channels in file order.
    pub channels: Vec<Channel>,
    /// BVH: the End Site offset of a leaf joint, when the file has one.
    pub end_site: Option<[f32; 3]>,
}

/// The hierarchy a motion's columns animate.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Skeleton {
    pub convention: Convention,
    /// Joints in an order where every parent precedes its children (index 0 is the root).
    pub joints: Vec<Joint>,
    /// Centimetres per file length unit, when known (CMU ASF: 2.54 / 0.45 = 5.644).
    pub cm_per_unit: Option<f32>,
    /// Rotation channels are in degrees (true) or radians (false).
    pub degrees: bool,
}

/// An in-memory motion: `frames x dofs` values, row-major.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Motion {
    pub name: String,
    pub frame_rate: FrameRate,
    /// One name per DOF column, e.g. `lfemur.rx` or `Hips.Xrotation` or `bap12`.
    pub dof_names: Vec<String>,
    /// MPEG-4 BAP id (1-based, 1..=296) of each column, when the motion is BAP data.
    pub bap_ids: Option<Vec<u16>>,
    pub skeleton: Option<Skeleton>,
    /// Row-major values, `frames * dof_names.len()` long.
    pub values: Vec<f32>,
}

impl Motion {
    pub fn dof_count(&self) -> usize {
        self.dof_names.len()
    }
    pub fn frame_count(&self) -> usize {
        if self.dof_names.is_empty() {
            0
        } else {
            self.values.len() / self.dof_names.len()
        }
    }
    pub fn frame(&self, i: usize) -> &[f32] {
        let m = self.dof_count();
        &self.values[i * m..(i + 1) * m]
    }
    pub fn duration_seconds(&self) -> f64 {
        self.frame_count() as f64 / self.frame_rate.fps()
    }
}

/// A motion-file parse error: which file, which line, what was expected.
///
/// Displays as `file:line: message`, or `file: message` when no line applies.
#[derive(Debug, thiserror::Error)]
#[error("{file}{}: {message}", line_suffix(*.line))]
pub struct ParseError {
    pub file: String,
    /// 1-based line number (0 when the error is not tied to a line).
    pub line: usize,
    pub message: String,
}

fn line_suffix(line: usize) -> String {
    if line == 0 {
        String::new()
    } else {
        format!(":{line}")
    }
}

impl ParseError {
    pub fn new(file: impl Into<String>, line: usize, message: impl Into<String>) -> Self {
        ParseError { file: file.into(), line, message: message.into() }
    }
}

/// Why a motion could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The output exists and overwriting was not asked for.
    #[error("{}: already exists; refusing to overwrite it", .0.display())]
    Exists(PathBuf),
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    /// The target format cannot carry this motion (e.g. AMC without an Acclaim
    /// skeleton, BAP text without BAP ids, a NaN value).
    #[error("{0}")]
    Unsupported(String),
}

/// The motion file formats, chosen by file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Format {
    /// Acclaim `.amc` motion (with its `.asf` skeleton).
    Amc,
    Bvh,
    /// MPEG-4 BAP text (`.bap`).
    Bap,
}

impl Format {
    /// The format an extension names (case-insensitive), if any.
    pub fn from_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "amc" => Some(Format::Amc),
            "bvh" => Some(Format::Bvh),
            "bap" => Some(Format::Bap),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Format::Amc => "ASF/AMC",
            Format::Bvh => "BVH",
            Format::Bap => "MPEG-4 BAP text",
        }
    }
}

/// Reads a motion file, choosing the reader by extension (`.amc`, `.bvh`, `.bap`).
///
/// An `.amc` needs its skeleton: `asf` when given, else the one [`find_asf`] picks
/// beside it. `fps_override` replaces the frame rate the file gives (BVH, BAP) or the
/// AMC default of [`amc::DEFAULT_FRAME_RATE`] (AMC files carry no rate).
pub fn load(path: &Path, asf: Option<&Path>, fps_override: Option<FrameRate>) -> Result<Motion, ParseError> {
    let file = path.display().to_string();
    let format = Format::from_path(path).ok_or_else(|| {
        let hint = if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("asf")) {
            "an .asf file is a skeleton only: pass the .amc motion and give the skeleton with --asf SKELETON"
        } else {
            "unknown motion file extension: expected .amc, .bvh or .bap"
        };
        ParseError::new(&file, 0, hint)
    })?;
    let mut motion = match format {
        Format::Bvh => bvh::parse(&read_text(path)?, &file)?,
        Format::Bap => bap::parse(&read_text(path)?, &file)?,
        Format::Amc => {
            let asf_path = match asf {
                Some(p) => p.to_path_buf(),
                None => find_asf(path)?,
            };
            let asf_file = asf_path.display().to_string();
            let skeleton = asf::parse(&read_text(&asf_path)?, &asf_file)?;
            amc::parse(&read_text(path)?, &file, &skeleton, amc::DEFAULT_FRAME_RATE).map_err(|mut e| {
                if e.message.starts_with("skeleton mismatch") {
                    e.message = format!("{} (skeleton {asf_file}: this motion does not fit it; pass --asf with its own skeleton)", e.message);
                }
                e
            })?
        }
    };
    if let Some(rate) = fps_override {
        motion.frame_rate = rate;
    }
    Ok(motion)
}

/// The skeleton for an `.amc` given without one: in the AMC's folder, `NAME.asf` for
/// `NAME.amc`; else the CMU subject file (`35.asf` for `35_01.amc`, `charleston.asf`
/// for `charleston1.amc`) when exactly one such file exists; else the only `.asf` in
/// the folder. Anything else is an error telling the user to pass `--asf SKELETON`.
pub fn find_asf(amc_path: &Path) -> Result<PathBuf, ParseError> {
    let file = amc_path.display().to_string();
    let dir = match amc_path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let entries = std::fs::read_dir(&dir)
        .map_err(|e| ParseError::new(&file, 0, format!("cannot list {} to find the skeleton ({e}); pass --asf SKELETON", dir.display())))?;
    let mut candidates: Vec<PathBuf> =
        entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file() && p.extension().is_some_and(|e| e.eq_ignore_ascii_case("asf"))).collect();
    candidates.sort();
    let stem = amc_path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
    let stem_of = |p: &PathBuf| p.file_stem().and_then(|s| s.to_str()).unwrap_or("").to_string();
    if let Some(same) = candidates.iter().find(|p| stem_of(p).eq_ignore_ascii_case(stem)) {
        return Ok(same.clone());
    }
    // CMU naming: trial `SUBJECT_TRIAL.amc` (or `NAMEdigits.amc`) with skeleton `SUBJECT.asf`.
    let subject = match stem.split_once('_') {
        Some((s, _)) => s,
        None => stem.trim_end_matches(|c: char| c.is_ascii_digit()),
    };
    if !subject.is_empty() {
        let by_subject: Vec<&PathBuf> = candidates.iter().filter(|p| stem_of(p).eq_ignore_ascii_case(subject)).collect();
        if let [one] = by_subject[..] {
            return Ok(one.clone());
        }
    }
    match &candidates[..] {
        [one] => Ok(one.clone()),
        [] => Err(ParseError::new(&file, 0, format!("no .asf skeleton in {}; pass --asf SKELETON", dir.display()))),
        many => Err(ParseError::new(
            &file,
            0,
            format!("{} .asf skeletons in {} and none is named after this motion; pass --asf SKELETON", many.len(), dir.display()),
        )),
    }
}

/// The text of a motion file. Bytes that are not UTF-8 (Windows-1252 paths in
/// comments, say) become U+FFFD: they only ever occur in names and comments.
fn read_text(path: &Path) -> Result<String, ParseError> {
    let bytes = std::fs::read(path).map_err(|e| ParseError::new(path.display().to_string(), 0, format!("cannot read file: {e}")))?;
    Ok(match String::from_utf8(bytes) {
        Ok(s) => s,
        Err(e) => String::from_utf8_lossy(e.as_bytes()).into_owned(),
    })
}

/// Writes `motion` to `path` in the format its extension names and returns the files
/// written.
///
/// `.amc` also needs the skeleton as an `.asf`: it goes to `asf_for_amc`, or beside
/// the AMC with the same stem. When that skeleton file already exists and describes
/// the same skeleton it is reused, not rewritten; when it differs it is only replaced
/// if `overwrite` is set. An Acclaim motion saved as `.bvh` is converted with
/// [`bvh::from_acclaim`]. No existing file is replaced unless `overwrite` is set.
pub fn save(motion: &Motion, path: &Path, asf_for_amc: Option<&Path>, overwrite: bool) -> Result<Vec<PathBuf>, WriteError> {
    let format =
        Format::from_path(path).ok_or_else(|| WriteError::Unsupported(format!("{}: unknown output extension: expected .amc, .bvh or .bap", path.display())))?;
    if !overwrite && path.exists() {
        return Err(WriteError::Exists(path.to_path_buf()));
    }
    let mut written = Vec::new();
    match format {
        Format::Bvh => write_atomic(path, bvh::write(motion)?.as_bytes(), overwrite)?,
        Format::Bap => write_atomic(path, bap::write(motion)?.as_bytes(), overwrite)?,
        Format::Amc => {
            let skeleton = motion.skeleton.as_ref().ok_or_else(|| amc::no_acclaim_skeleton(motion))?;
            let amc_text = amc::write(motion)?;
            let asf_path = asf_for_amc.map(Path::to_path_buf).unwrap_or_else(|| path.with_extension("asf"));
            let asf_text = asf::write(skeleton, &motion.name)?;
            if !asf_path.exists() || overwrite || !asf::file_describes(&asf_path, skeleton) {
                write_atomic(&asf_path, asf_text.as_bytes(), overwrite)?;
                written.push(asf_path);
            }
            write_atomic(path, amc_text.as_bytes(), overwrite)?;
        }
    }
    written.push(path.to_path_buf());
    Ok(written)
}

/// Writes `bytes` to `path` atomically: into a temporary file in the same directory,
/// flushed to disk, then moved into place, so readers never see a half-written file
/// and a crash leaves the old file intact. Refuses to replace an existing file unless
/// `overwrite` is true ([`WriteError::Exists`]); without `overwrite` the move is a
/// hard link, which fails atomically when the target exists.
pub fn write_atomic(path: &Path, bytes: &[u8], overwrite: bool) -> Result<(), WriteError> {
    write_atomic_with(path, overwrite, |w| w.write_all(bytes))
}

/// [`write_atomic`] with the content produced by `fill`, which writes into the
/// temporary file (buffered) as it goes, so an output need not be held in memory
/// first. If `fill` fails, nothing is written at `path` and its error is returned as
/// [`WriteError::Io`] (wrap another error with `std::io::Error::other` to carry it).
pub fn write_atomic_with(path: &Path, overwrite: bool, fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<(), WriteError> {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let io_err = |source| WriteError::Io { path: path.to_path_buf(), source };
    if !overwrite && path.exists() {
        return Err(WriteError::Exists(path.to_path_buf()));
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let base = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = dir.join(format!(".{base}.{}.{n}.tmp", std::process::id()));
    let result = (|| {
        let f = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp).map_err(io_err)?;
        let mut w = std::io::BufWriter::with_capacity(1 << 16, f);
        fill(&mut w).map_err(io_err)?;
        let f = w.into_inner().map_err(|e| io_err(e.into_error()))?;
        f.sync_all().map_err(io_err)?;
        drop(f);
        if overwrite {
            return std::fs::rename(&tmp, path).map_err(io_err);
        }
        match std::fs::hard_link(&tmp, path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(WriteError::Exists(path.to_path_buf())),
            // File systems without hard links: check, then move (a small race, but
            // the best such a file system allows).
            Err(_) if path.exists() => Err(WriteError::Exists(path.to_path_buf())),
            Err(_) => std::fs::rename(&tmp, path).map_err(io_err),
        }
    })();
    // After a hard link or a failure the temporary name is still there; after a
    // rename it is gone and this is a harmless no-op.
    let _ = std::fs::remove_file(&tmp);
    result
}
