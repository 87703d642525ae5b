//! Motion files and the one in-memory motion every reader produces.
//!
//! A [`Motion`] is an `n x m` matrix of `f32` degree-of-freedom values (row = frame),
//! with the frame rate, a name per DOF column and, when the source format has one,
//! the [`Skeleton`] that gives the columns a meaning in space. The column order is the
//! order of the input file's channels (AMC: the order of a frame's lines, each with its
//! ASF `dof` list; BVH: channel order; BAP: ascending BAP id), and every writer keeps it.

pub mod amc;
pub mod asf;
pub mod bap;
pub mod bvh;

use std::fmt;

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
    /// The exact rational closest to `1 / frame_time`: integer rates when the frame
    /// time is within 1e-4 relative of one, else microsecond resolution.
    pub fn from_frame_time(frame_time: f64) -> Option<Self> {
        if !(frame_time.is_finite() && frame_time > 0.0) {
            return None;
        }
        let fps = 1.0 / frame_time;
        let rounded = fps.round();
        if rounded >= 1.0 && ((fps - rounded) / rounded).abs() < 1e-4 && rounded <= u32::MAX as f64 {
            return Some(FrameRate::new(rounded as u32, 1));
        }
        let den = (frame_time * 1e6).round();
        if den < 1.0 || den > u32::MAX as f64 {
            return None;
        }
        Some(FrameRate::new(1_000_000, den as u32))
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
    pub const ALL: [ChannelKind; 6] = [
        ChannelKind::Xposition,
        ChannelKind::Yposition,
        ChannelKind::Zposition,
        ChannelKind::Xrotation,
        ChannelKind::Yrotation,
        ChannelKind::Zrotation,
    ];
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
    pub const ALL: [EulerOrder; 6] = [
        EulerOrder::XYZ,
        EulerOrder::XZY,
        EulerOrder::YXZ,
        EulerOrder::YZX,
        EulerOrder::ZXY,
        EulerOrder::ZYX,
    ];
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
#[derive(Debug, thiserror::Error)]
#[error("{file}:{line}: {message}")]
pub struct ParseError {
    pub file: String,
    /// 1-based line number (0 when the error is not tied to a line).
    pub line: usize,
    pub message: String,
}

impl ParseError {
    pub fn new(file: impl Into<String>, line: usize, message: impl Into<String>) -> Self {
        ParseError { file: file.into(), line, message: message.into() }
    }
}
