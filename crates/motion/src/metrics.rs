//! Error measures between an original motion and a decoded one.
//!
//! # Position space (motions with a skeleton)
//! With `p_ij` the world position of point `j` in frame `i` of the original and
//! `p'_ij` of the decoded motion, over `n` frames, the points being [`PointSet`]'s
//! (by default *the joints with distinct positions*,
//! [`crate::kinematics::Fk::distinct_joint_points`]: Acclaim root and bone ends, BVH
//! joints; no BVH End Site, no joint that sits on its parent in every pose):
//!
//! * `def` — the paper's eqs. (8)-(9): `DEF = (1/n) sum_i sum_j |p_ij - p'_ij|`, the
//!   per-frame sum over points of the Euclidean error, averaged over frames;
//! * `max_error` — `max_ij |p_ij - p'_ij|`;
//! * `rms` — `sqrt(mean_ij |p_ij - p'_ij|^2)`;
//! * `per_joint_mean[j]`, `per_joint_rms[j]` — the same over frames, per point.
//!
//! Lengths are file units; the `*_cm` fields repeat them in centimetres when the
//! skeleton knows its unit (`cm_per_unit`), else they are `None`.
//!
//! # Angle space (MPEG-4 BAP data, no skeleton)
//! Positions cannot be computed, so the same formulas are applied to DOF values:
//! each DOF column is an item and its error is `|x_id - x'_id|` — degrees for
//! rotation BAPs, the BAP reader's translation units for BAPs 181..=183. So `def` is
//! the per-frame sum over DOFs of the absolute angle error, averaged over frames.
//! The report says which space it is in (`space`, `unit`); the two are not
//! comparable.
//!
//! # Speed
//! The encoder's parameter search measures thousands of candidates against one
//! original: [`Reference`] computes the original's positions once, and
//! [`Reference::measure`] then runs forward kinematics on the decoded values only,
//! reusing one pose buffer (one small allocation per call for the per-point sums).
//! The loop is serial so that results are bit-for-bit reproducible.
//!
//! # Memory
//! Stored positions cost `24 * points` bytes per frame. When that is more than
//! [`MATERIALIZED_BYTES_PER_VALUE`] per input value (`points * 24 > 16 * dofs`: a
//! skeleton with many joints and few channels, such as 100,000 dof-less joints),
//! the reference borrows the original values instead (no copy) and poses the
//! original frame by frame inside [`Reference::measure`]. Both ways compute the
//! same numbers with the same operations, so the reports are bit-for-bit equal.

use crate::kinematics::{distance, Fk, SkeletonError, Vec3};
use crate::Motion;

/// Where errors are measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Space {
    /// World joint positions (a skeleton is known).
    Position,
    /// DOF values directly (BAP data without a skeleton).
    Angle,
}

/// The errors of one decoded motion against its [`Reference`].
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ErrorReport {
    pub space: Space,
    /// `"file units"` (position space) or `"degrees"` (angle space).
    pub unit: &'static str,
    pub frames: usize,
    /// Per-item entries: points (position space) or DOF columns (angle space).
    pub items: usize,
    /// Paper eqs. (8)-(9): per-frame sum of item errors, averaged over frames.
    pub def: f64,
    pub max_error: f64,
    pub rms: f64,
    /// Mean error of each item over frames.
    pub per_joint_mean: Vec<f64>,
    /// RMS error of each item over frames.
    pub per_joint_rms: Vec<f64>,
    pub def_cm: Option<f64>,
    pub max_error_cm: Option<f64>,
    pub rms_cm: Option<f64>,
    pub per_joint_mean_cm: Option<Vec<f64>>,
    pub per_joint_rms_cm: Option<Vec<f64>>,
}

/// Which skeleton points a [`Reference`] measures.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PointSet {
    /// The joints with distinct positions ([`Fk::distinct_joint_points`]): the one
    /// definition every report and bound uses, whatever the format.
    #[default]
    Distinct,
    /// Every point of [`Fk::points`], BVH End Sites and coincident joints included
    /// (the definition before issue 12; kept for comparisons).
    All,
}

/// The most bytes per input value (frame x DOF) a [`Reference`] spends on stored
/// original positions; past it, positions are computed per frame when measuring.
pub const MATERIALIZED_BYTES_PER_VALUE: usize = 16;

/// An original motion prepared for measuring decoded versions of it. It borrows the
/// original's values (where it poses them per frame, or in angle space) rather than
/// copying them: 4 bytes per value.
#[derive(Clone, Debug)]
pub struct Reference<'m> {
    frames: usize,
    dof_count: usize,
    fk: Option<Fk>,
    /// Position space: the measured points (indices into [`Fk::points`]).
    selected: Vec<usize>,
    /// Position space: `frames * selected` original positions, frame-major; empty when
    /// they are computed per frame (`values` then holds the original).
    positions: Vec<Vec3>,
    /// Angle space, and position space without stored positions: the original values
    /// (empty when positions are stored).
    values: &'m [f32],
    item_names: Vec<String>,
}

/// Whether a reference for `frames x dofs` values with `points` points stores the
/// original positions (at most [`MATERIALIZED_BYTES_PER_VALUE`] bytes per value).
pub fn stores_positions(points: usize, dofs: usize) -> bool {
    (points as u128) * 24 <= (MATERIALIZED_BYTES_PER_VALUE as u128) * (dofs as u128)
}

/// The heap [`Reference::new`] takes for `original`'s stored positions at its peak
/// (every point of every frame while the measured ones are picked, and those), or
/// `None` when it would not store them (angle space, a skeleton that cannot be
/// posed, or more points than [`stores_positions`] allows).
pub fn stored_position_bytes(original: &Motion) -> Option<u64> {
    let fk = Fk::new(original.skeleton.as_ref()?).ok()?;
    let selected = fk.distinct_joint_points().len();
    if !stores_positions(selected, original.dof_count()) {
        return None;
    }
    let bytes = 24 * original.frame_count() as u128 * (fk.point_count() + selected) as u128;
    Some(bytes.min(u64::MAX as u128) as u64)
}

/// Running sums for one measurement.
struct Accumulator {
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
    max: f64,
}

impl Accumulator {
    fn new(items: usize) -> Self {
        Accumulator { sum: vec![0.0; items], sum_sq: vec![0.0; items], max: 0.0 }
    }
    #[inline]
    fn add(&mut self, item: usize, e: f64) {
        self.sum[item] += e;
        self.sum_sq[item] += e * e;
        // NaN (a decoded NaN) must not be hidden by `max`: it poisons the report.
        if e > self.max || e.is_nan() {
            self.max = e;
        }
    }
    fn report(self, space: Space, frames: usize, cm: Option<f64>) -> ErrorReport {
        let items = self.sum.len();
        let n = frames.max(1) as f64;
        let total: f64 = self.sum.iter().sum();
        let total_sq: f64 = self.sum_sq.iter().sum();
        let def = if frames == 0 { 0.0 } else { total / n };
        let rms = if frames == 0 || items == 0 { 0.0 } else { (total_sq / (n * items as f64)).sqrt() };
        let per_joint_mean: Vec<f64> = self.sum.iter().map(|s| s / n).collect();
        let per_joint_rms: Vec<f64> = self.sum_sq.iter().map(|s| (s / n).sqrt()).collect();
        let scaled = |v: &[f64]| cm.map(|c| v.iter().map(|x| x * c).collect());
        ErrorReport {
            space,
            unit: if space == Space::Position { "file units" } else { "degrees" },
            frames,
            items,
            def,
            max_error: self.max,
            rms,
            def_cm: cm.map(|c| def * c),
            max_error_cm: cm.map(|c| self.max * c),
            rms_cm: cm.map(|c| rms * c),
            per_joint_mean_cm: scaled(&per_joint_mean),
            per_joint_rms_cm: scaled(&per_joint_rms),
            per_joint_mean,
            per_joint_rms,
        }
    }
}

impl<'m> Reference<'m> {
    /// Prepares `original`: position space when it has a skeleton, else angle space.
    /// The points are [`PointSet::Distinct`].
    pub fn new(original: &'m Motion) -> Result<Reference<'m>, SkeletonError> {
        Self::build(original, true, PointSet::Distinct)
    }

    /// [`Reference::new`] measuring the given point set.
    pub fn with_points(original: &'m Motion, points: PointSet) -> Result<Reference<'m>, SkeletonError> {
        Self::build(original, true, points)
    }

    /// [`Reference::new`] that never stores the original's positions (it borrows the
    /// values instead of up to [`MATERIALIZED_BYTES_PER_VALUE`] per value): for a few
    /// measurements, where posing the original again costs little. Same reports.
    pub fn new_unstored(original: &'m Motion) -> Result<Reference<'m>, SkeletonError> {
        Self::build(original, false, PointSet::Distinct)
    }

    fn build(original: &'m Motion, may_store: bool, set: PointSet) -> Result<Reference<'m>, SkeletonError> {
        let frames = original.frame_count();
        let dof_count = original.dof_count();
        if original.values.len() != frames * dof_count {
            return Err(SkeletonError(format!("{} values do not fill whole frames of {dof_count} DOFs", original.values.len())));
        }
        match &original.skeleton {
            Some(skel) => {
                let fk = Fk::new(skel)?;
                if dof_count < fk.dof_count() {
                    return Err(SkeletonError(format!("the motion has {dof_count} DOF columns, the skeleton uses {}", fk.dof_count())));
                }
                let selected: Vec<usize> = match set {
                    PointSet::Distinct => fk.distinct_joint_points(),
                    PointSet::All => (0..fk.point_count()).collect(),
                };
                let (positions, values) = if may_store && stores_positions(selected.len(), dof_count) {
                    let all = fk.positions(original)?;
                    let n = fk.point_count();
                    let mut kept = Vec::with_capacity(frames * selected.len());
                    if n > 0 {
                        for frame in all.chunks_exact(n) {
                            kept.extend(selected.iter().map(|&p| frame[p]));
                        }
                    }
                    (kept, &[][..])
                } else {
                    (Vec::new(), &original.values[..])
                };
                let item_names = selected.iter().map(|&p| fk.points()[p].name.clone()).collect();
                Ok(Reference { frames, dof_count, fk: Some(fk), selected, positions, values, item_names })
            }
            None => Ok(Reference {
                frames,
                dof_count,
                fk: None,
                selected: Vec::new(),
                positions: Vec::new(),
                values: &original.values,
                item_names: original.dof_names.clone(),
            }),
        }
    }

    /// Position space: the measured points, as indices into the skeleton's
    /// [`Fk::points`] (empty in angle space).
    pub fn points(&self) -> &[usize] {
        &self.selected
    }

    pub fn space(&self) -> Space {
        if self.fk.is_some() {
            Space::Position
        } else {
            Space::Angle
        }
    }
    /// Names of the report's per-item entries (points or DOF columns).
    pub fn item_names(&self) -> &[String] {
        &self.item_names
    }
    pub fn frame_count(&self) -> usize {
        self.frames
    }
    pub fn dof_count(&self) -> usize {
        self.dof_count
    }

    /// Measures decoded values (same layout as the original's `values`).
    ///
    /// # Panics
    /// If `decoded_values` does not have the original's length.
    pub fn measure(&self, decoded_values: &[f32]) -> ErrorReport {
        assert_eq!(decoded_values.len(), self.frames * self.dof_count, "decoded motion has a different size than the original");
        match &self.fk {
            Some(fk) => {
                let points = self.selected.len();
                let mut acc = Accumulator::new(points);
                let mut pose = fk.new_pose();
                // Without stored positions: the original posed frame by frame.
                let mut original_pose = self.positions.is_empty().then(|| fk.new_pose());
                if self.dof_count > 0 {
                    for (i, row) in decoded_values.chunks_exact(self.dof_count).enumerate() {
                        fk.compute(row, &mut pose);
                        let decoded = pose.positions();
                        match original_pose.as_mut() {
                            Some(op) => {
                                fk.compute(&self.values[i * self.dof_count..(i + 1) * self.dof_count], op);
                                let original = op.positions();
                                for (j, &p) in self.selected.iter().enumerate() {
                                    acc.add(j, distance(&decoded[p], &original[p]));
                                }
                            }
                            None => {
                                let original = &self.positions[i * points..(i + 1) * points];
                                for (j, (&p, b)) in self.selected.iter().zip(original).enumerate() {
                                    acc.add(j, distance(&decoded[p], b));
                                }
                            }
                        }
                    }
                }
                acc.report(Space::Position, self.frames, fk.cm_per_unit())
            }
            None => {
                let mut acc = Accumulator::new(self.dof_count);
                if self.dof_count > 0 {
                    for (row, original) in decoded_values.chunks_exact(self.dof_count).zip(self.values.chunks_exact(self.dof_count)) {
                        for (d, (a, b)) in row.iter().zip(original).enumerate() {
                            acc.add(d, (f64::from(*a) - f64::from(*b)).abs());
                        }
                    }
                }
                acc.report(Space::Angle, self.frames, None)
            }
        }
    }

    /// [`Reference::measure`] for a whole decoded motion.
    pub fn measure_motion(&self, decoded: &Motion) -> ErrorReport {
        self.measure(&decoded.values)
    }
}

/// DEF of `decoded` against `original` (a one-off; use [`Reference`] for many).
pub fn def(original: &Motion, decoded: &Motion) -> Result<f64, SkeletonError> {
    let r = Reference::new(original)?;
    if decoded.values.len() != original.values.len() {
        return Err(SkeletonError("the decoded motion has a different size than the original".into()));
    }
    Ok(r.measure(&decoded.values).def)
}
