//! Rigorous lower and upper bounds on DEF and on the largest joint error of a
//! candidate encoding, computed without forward kinematics on the decoded motion.
//!
//! Let `p(θ)` be a point's world position and `δ` the decoded-minus-original DOF values
//! of one frame. With `ω_k`, `c_k` the world axis and pivot of rotation DOF `k` in the
//! *original* pose (and `u_k` the world direction of a root translation),
//!
//! ```text
//! J δ = Σ_rot δ_k ω_k × (p - c_k) + Σ_trans δ_k u_k = A × p - B
//! ```
//!
//! with `A = Σ δ_k ω_k`, `B = Σ δ_k (ω_k × c_k) - Σ δ_k u_k` summed over the DOFs that
//! move the point. Taylor's theorem with the integral remainder bounds the rest: the
//! second derivative of a point with respect to rotations `k` and `l` (`l` the inner
//! one) is `ω_k × (ω_l × (p - c_l))`, of norm at most `|p - c_l| <= L_l`, the length
//! of the rigid chain from `c_l` to the point; root translations enter linearly. So
//!
//! ```text
//! |p(θ+δ) - p(θ) - J δ| <= ½ Σ_{k,l} |δ_k||δ_l| L_{later(k,l)} <= S·U =: R
//! S = Σ_rot |δ_k| (radians),  U = Σ_rot |δ_k| L_k,  and  |p(θ+δ) - p(θ)| <= U + Σ_trans |δ_k|
//! ```
//!
//! giving `max(0, |Jδ| - R) <= error <= min(|Jδ| + R, U + T)` for every point and frame.
//! `A`, `B`, `S`, `U`, `T` are linear (or sums of absolute values) in the per-DOF
//! errors, so when the search moves coded column `F` from the index lane to the float
//! lane only the points that DOF moves are updated: all `F` of one segment length cost
//! about two forward-kinematics passes instead of `m + 1`.
//!
//! The bounds need the kinematics to be rigid chains with translations at the root
//! only (every CMU skeleton, most BVH); otherwise [`Linearization::new`] returns `None`
//! and the search evaluates candidates exactly. The model below reproduces
//! [`sibap_motion::kinematics::Fk`] operation for operation; `new` checks that its positions
//! equal `Fk`'s and that the Jacobian predicts finite differences within the remainder
//! bound, and gives up (returns `None`) if either check fails.

use sibap_motion::kinematics::{apply, mul, rotate_left, rotate_right, Fk, PointKind, Vec3, IDENTITY};
use sibap_motion::{Convention, Motion};

type Mat3 = [[f64; 3]; 3];

fn cross(a: &Vec3, b: &Vec3) -> Vec3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn norm3(v: &Vec3) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The twist `(ω, ω × c)` per value unit of a rotation about world axis `w` (unit,
/// per radian) through pivot `c`.
fn rotation_twist(w: &Vec3, c: &Vec3, to_rad: f64) -> [f64; 6] {
    let mc = cross(w, c);
    [w[0] * to_rad, w[1] * to_rad, w[2] * to_rad, mc[0] * to_rad, mc[1] * to_rad, mc[2] * to_rad]
}

/// The twist `(0, -u)` of a root translation along world axis `axis`.
fn translation_twist(axis: usize) -> [f64; 6] {
    let mut t = [0.0; 6];
    t[3 + axis] = -1.0;
    t
}

struct JointModel {
    parent: Option<usize>,
    offset: Vec3,
    /// Acclaim `C` and `C^-1`.
    axis: Option<(Mat3, Mat3)>,
    rotations: Vec<(usize, usize)>,
    translations: Vec<(usize, usize)>,
    end_site: Option<Vec3>,
}

/// One DOF column that moves points.
#[derive(Clone, Debug)]
struct DofInfo {
    rotation: bool,
    /// Radians per value unit (rotations).
    to_rad: f64,
    /// Chain length from the root to this DOF's pivot.
    pivot_lambda: f64,
    /// The points this DOF moves: `lo..hi` in depth-first order.
    lo: usize,
    hi: usize,
    /// The joint whose channel this is, and the channel's axis.
    joint: usize,
    axis: usize,
}

/// The original motion's kinematics, ready to be linearised one frame at a time.
/// Points are kept in depth-first order (each BVH End Site right after its joint), so
/// that the points a DOF moves are one contiguous range.
///
/// A sweep needs each frame's positions, twists and pivots ([`FrameLin`]). When they
/// fit the budget given to [`Linearization::new`] they are posed once and kept
/// (`FrameCache`, 24 bytes per point, DOF and joint of every frame); otherwise each
/// sweep poses the frame again from the motion's values when it reaches it, and
/// nothing here grows with the frame count. Both give the same bounds, bit for bit:
/// the cache holds the same intermediate values the pose computes. Posing again costs
/// a forward-kinematics pass per frame and sweep (about 1.5x the search's CPU time on
/// CMU clips, see `FrameCache`).
pub struct Linearization {
    n: usize,
    points: usize,
    /// Whether each point (depth-first order) is measured: the joints with distinct
    /// positions ([`Fk::distinct_joint_points`]), as [`sibap_motion::metrics::Reference`]
    /// measures them. The others are modelled (they carry the chains) but count 0.
    measured: Vec<bool>,
    /// Chain length from the root pivot to each point.
    lambda: Vec<f64>,
    /// Per motion DOF column.
    dofs: Vec<Option<DofInfo>>,
    motion_dofs: usize,
    /// The joints for the second-order refinement, parents first.
    chain: Vec<ChainJoint>,
    /// The joints for the per-frame forward kinematics.
    joints: Vec<JointModel>,
    acclaim: bool,
    to_rad: f64,
    cache: Option<FrameCache>,
}

/// Every frame's pose as a sweep needs it, frame-major: positions (depth-first point
/// order), the world axis of each rotation DOF (zero for the others, before the
/// conversion to radians) and each joint's pivot.
struct FrameCache {
    pos: Vec<Vec3>,
    axes: Vec<Vec3>,
    pivots: Vec<Vec3>,
}

/// One frame of the linearisation, recomputed per frame and sweep.
pub struct FrameLin {
    /// Original positions, depth-first point order.
    px: Vec<f64>,
    py: Vec<f64>,
    pz: Vec<f64>,
    /// Per motion DOF: the twist `(ω, ω × c)` (rotations, per value unit) or `(0, -u)`.
    twist: Vec<[f64; 6]>,
    /// Per joint: its rotation pivot.
    pivots: Vec<Vec3>,
    // Scratch of the forward kinematics.
    rots: Vec<Mat3>,
    jpos: Vec<Vec3>,
    /// Per rotation of the joint being posed: its DOF, axis, world axis and `(sin, cos)`.
    omegas: Vec<(usize, usize, Vec3, (f64, f64))>,
    /// Every rotation DOF posed in this frame and its world axis (for the cache).
    axes: Vec<(usize, Vec3)>,
}

/// A joint as the second-order refinement walks it.
#[derive(Clone, Debug)]
struct ChainJoint {
    parent: Option<usize>,
    /// Rotation DOF columns, outermost (applied last to a vector, so it turns the others) first.
    rots: Vec<usize>,
    trans: Vec<usize>,
    /// Depth-first position of the joint's own point, and whether its own rotations move it.
    own_point: usize,
    own_moved_by_rotation: bool,
    /// Depth-first position of a BVH End Site.
    end_point: Option<usize>,
}

/// Bounds of one candidate (file units, or value units in angle space).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Bounds {
    pub def_lb: f64,
    pub def_ub: f64,
    pub max_lb: f64,
    pub max_ub: f64,
}

impl Bounds {
    /// No information.
    pub const NONE: Bounds = Bounds { def_lb: 0.0, def_ub: f64::INFINITY, max_lb: 0.0, max_ub: f64::INFINITY };
}

/// One frame of a sweep, per point (structure of arrays): `A` (3), `B` (3), `S`
/// (Σ |δ| rad), `Q` (Σ |δ| rad · L_pivot), `T` (Σ |δ| translations), and the point's
/// current lower and upper bound.
struct SweepFrame {
    v: [Vec<f64>; 9],
    lb: Vec<f64>,
    ub: Vec<f64>,
    lb_sum: f64,
    ub_sum: f64,
}

impl SweepFrame {
    fn new(points: usize) -> SweepFrame {
        SweepFrame { v: std::array::from_fn(|_| vec![0f64; points]), lb: vec![0f64; points], ub: vec![0f64; points], lb_sum: 0.0, ub_sum: 0.0 }
    }

    fn clear(&mut self) {
        for a in self.v.iter_mut().chain([&mut self.lb, &mut self.ub]) {
            a.fill(0.0);
        }
        self.lb_sum = 0.0;
        self.ub_sum = 0.0;
    }

    /// The largest lower and upper bound of the frame's points.
    fn max(&self) -> (f64, f64) {
        (self.lb.iter().fold(0f64, |a, &b| a.max(b)), self.ub.iter().fold(0f64, |a, &b| a.max(b)))
    }
}

/// The most point evaluations (DOFs x points) [`Linearization::new`]'s self-check
/// may spend per checked frame; a larger skeleton is not linearised (its candidates
/// are measured exactly), so that building the bounds stays linear in its size.
pub const SELF_CHECK_WORK: u64 = 1 << 24;

/// Bytes per point of one [`FrameLin`] and one [`SweepFrame`]: 3 + 11 `f64`.
const FRAME_BYTES_PER_POINT: u128 = 8 * (3 + 11);
/// Bytes per joint of the model, the chain, a frame's pivot and its scratch (about).
const BYTES_PER_JOINT: u128 = 512;
/// Bytes per DOF of the model and a frame's twist (about).
const BYTES_PER_DOF: u128 = 128;

impl Linearization {
    /// An upper estimate of the bytes [`Linearization::new`] and the sweeps built on it
    /// hold for `motion`: the model (per point, joint and DOF), and per sweep running at
    /// once (one per worker thread) one frame's state and its bounds per coded column.
    /// None of it grows with the frame count.
    pub fn estimated_bytes(motion: &Motion) -> u64 {
        #[cfg(feature = "parallel")]
        let sweeps = rayon::current_num_threads();
        #[cfg(not(feature = "parallel"))]
        let sweeps = 1usize;
        let Some(skel) = motion.skeleton.as_ref() else { return 0 };
        let joints = skel.joints.len() as u128;
        let points = joints + skel.joints.iter().filter(|j| j.end_site.is_some()).count() as u128;
        let md = motion.dof_count() as u128;
        let per_sweep = points * FRAME_BYTES_PER_POINT + joints * BYTES_PER_JOINT + md * (BYTES_PER_DOF + 4 * 8);
        let model = points * (1 + 8 + 8 + 8) + joints * BYTES_PER_JOINT + md * BYTES_PER_DOF;
        let total = model + (sweeps.max(1) as u128 + 1) * per_sweep;
        total.min(u64::MAX as u128) as u64
    }

    /// The linearisation of `motion`, with its frames posed once and kept when that
    /// takes at most `cache_budget` bytes ([`Linearization::cache_bytes`]); `None` when
    /// the kinematics are not rigid chains or the self-check fails.
    pub fn new(motion: &Motion, cache_budget: u64) -> Option<Linearization> {
        let skel = motion.skeleton.as_ref()?;
        let fk = Fk::new(skel).ok()?;
        let moving_dofs = skel.joints.iter().map(|j| j.channels.len() as u64).sum::<u64>();
        if moving_dofs.saturating_mul(fk.point_count() as u64) > SELF_CHECK_WORK {
            return None;
        }
        let acclaim = skel.convention == Convention::Acclaim;
        let md = motion.dof_count();
        let n = motion.frame_count();
        if md < fk.dof_count() || n == 0 {
            return None;
        }
        let to_rad = if skel.degrees { std::f64::consts::PI / 180.0 } else { 1.0 };
        let mut joints = Vec::with_capacity(skel.joints.len());
        for (i, j) in skel.joints.iter().enumerate() {
            let mut rotations = Vec::new();
            let mut translations = Vec::new();
            for c in &j.channels {
                if c.kind.is_rotation() {
                    rotations.push((c.kind.axis(), c.dof));
                } else {
                    translations.push((c.kind.axis(), c.dof));
                }
            }
            if i > 0 && !translations.is_empty() {
                return None; // Non-root translations: chains are not rigid.
            }
            let axis = if acclaim {
                let c = sibap_motion::kinematics::acclaim_axis_matrix(j.axis, j.axis_order);
                (sibap_motion::kinematics::max_abs_diff(&c, &IDENTITY) > 0.0).then(|| (c, sibap_motion::kinematics::transpose(&c)))
            } else {
                None
            };
            let end_site = if acclaim { None } else { j.end_site.map(|e| e.map(f64::from)) };
            joints.push(JointModel { parent: j.parent, offset: j.offset.map(f64::from), axis, rotations, translations, end_site });
        }
        let points = fk.point_count();
        let nj = joints.len();
        // Fk's point of each end site.
        let mut end_point = vec![None; nj];
        for (pi, p) in fk.points().iter().enumerate() {
            if p.kind == PointKind::EndSite {
                end_point[p.joint] = Some(pi);
            }
        }
        // The model places an End Site exactly where Fk has one.
        if joints.iter().zip(&end_point).any(|(j, e)| j.end_site.is_some() != e.is_some()) {
            return None;
        }
        // Depth-first order: dfs[k] = Fk point at position k; range of each joint's subtree.
        let mut children = vec![Vec::new(); nj];
        for (i, j) in joints.iter().enumerate() {
            if let Some(p) = j.parent {
                children[p].push(i);
            }
        }
        let mut dfs = Vec::with_capacity(points);
        let mut joint_pos = vec![0usize; nj];
        let mut subtree_end = vec![0usize; nj];
        // Pre-order with an explicit stack (no recursion on file-controlled depth): a
        // joint, its End Site, then its children's subtrees in order. A subtree ends
        // where the next pre-order entry outside it starts, so `subtree_end` is set
        // afterwards from the parents, children (later in joint order) first.
        let mut stack = vec![0usize];
        while let Some(j) = stack.pop() {
            joint_pos[j] = dfs.len();
            dfs.push(j);
            if let Some(e) = end_point[j] {
                dfs.push(e);
            }
            stack.extend(children[j].iter().rev());
        }
        if dfs.len() != points {
            return None;
        }
        for j in (0..nj).rev() {
            subtree_end[j] = subtree_end[j].max(joint_pos[j] + 1 + usize::from(end_point[j].is_some()));
            if let Some(p) = joints[j].parent {
                subtree_end[p] = subtree_end[p].max(subtree_end[j]);
            }
        }
        let mut lambda_fk = vec![0f64; points];
        for (i, j) in joints.iter().enumerate() {
            if let Some(p) = j.parent {
                lambda_fk[i] = lambda_fk[p] + norm3(&j.offset);
            }
            if let (Some(e), Some(pi)) = (j.end_site, end_point[i]) {
                lambda_fk[pi] = lambda_fk[i] + norm3(&e);
            }
        }
        let lambda: Vec<f64> = dfs.iter().map(|&p| lambda_fk[p]).collect();
        let mut dofs: Vec<Option<DofInfo>> = vec![None; md];
        for (ji, j) in joints.iter().enumerate() {
            // Acclaim: a bone's rotation moves its own end (not the root's position);
            // BVH: a joint's rotation moves what hangs below the joint.
            let lo = if acclaim && ji != 0 { joint_pos[ji] } else { joint_pos[ji] + 1 };
            let hi = subtree_end[ji];
            let pivot_lambda = if acclaim { j.parent.map_or(0.0, |p| lambda_fk[p]) } else { lambda_fk[ji] };
            for &(axis, dof) in &j.rotations {
                dofs[dof] = Some(DofInfo { rotation: true, to_rad, pivot_lambda, lo, hi, joint: ji, axis });
            }
            for &(axis, dof) in &j.translations {
                dofs[dof] = Some(DofInfo { rotation: false, to_rad: 1.0, pivot_lambda: 0.0, lo: 0, hi: points, joint: ji, axis });
            }
        }
        let mut dfs_of_fk = vec![0usize; points];
        for (k, &p) in dfs.iter().enumerate() {
            dfs_of_fk[p] = k;
        }
        let chain = joints
            .iter()
            .enumerate()
            .map(|(i, j)| {
                let mut rots: Vec<usize> = j.rotations.iter().map(|&(_, d)| d).collect();
                if acclaim {
                    rots.reverse(); // R = R_n .. R_1: the last listed is outermost.
                }
                ChainJoint {
                    parent: j.parent,
                    rots,
                    trans: j.translations.iter().map(|&(_, d)| d).collect(),
                    own_point: joint_pos[i],
                    own_moved_by_rotation: acclaim && i != 0,
                    end_point: end_point[i].map(|e| dfs_of_fk[e]),
                }
            })
            .collect();
        let mut kept = vec![false; points];
        for p in fk.distinct_joint_points() {
            kept[p] = true;
        }
        let measured: Vec<bool> = dfs.iter().map(|&p| kept[p]).collect();
        let mut lin = Linearization { n, points, measured, lambda, dofs, motion_dofs: md, chain, joints, acclaim, to_rad, cache: None };
        if !lin.self_check(motion, &fk, &dfs) {
            return None;
        }
        if Linearization::cache_bytes(motion) <= cache_budget {
            lin.cache = Some(lin.pose_every_frame(&motion.values));
        }
        Some(lin)
    }

    /// The bytes of the frame cache [`Linearization::new`] keeps when they fit its
    /// budget: 24 per point, DOF and joint of every frame.
    pub fn cache_bytes(motion: &Motion) -> u64 {
        let Some(skel) = motion.skeleton.as_ref() else { return 0 };
        let joints = skel.joints.len() as u128;
        let points = joints + skel.joints.iter().filter(|j| j.end_site.is_some()).count() as u128;
        let total = 24 * motion.frame_count() as u128 * (points + motion.dof_count() as u128 + joints);
        total.min(u64::MAX as u128) as u64
    }

    /// Whether the frames are posed once and kept (else every sweep poses them again).
    pub fn caches_frames(&self) -> bool {
        self.cache.is_some()
    }

    fn pose_every_frame(&self, values: &[f32]) -> FrameCache {
        let (n, np, md, nj) = (self.n, self.points, self.motion_dofs, self.joints.len());
        let mut cache = FrameCache { pos: Vec::with_capacity(n * np), axes: vec![[0.0; 3]; n * md], pivots: Vec::with_capacity(n * nj) };
        let mut fr = self.new_frame();
        for f in 0..n {
            self.frame(self.row(values, f), &mut fr);
            cache.pos.extend((0..np).map(|k| [fr.px[k], fr.py[k], fr.pz[k]]));
            cache.pivots.extend_from_slice(&fr.pivots);
            for &(dof, w) in &fr.axes {
                cache.axes[f * md + dof] = w;
            }
        }
        cache
    }

    /// Frame `f` into `fr`: from the cache, or posed from `values`.
    fn load_frame(&self, values: &[f32], f: usize, fr: &mut FrameLin) {
        let Some(cache) = &self.cache else {
            self.frame(self.row(values, f), fr);
            return;
        };
        let (np, md, nj) = (self.points, self.motion_dofs, self.joints.len());
        for (k, p) in cache.pos[f * np..(f + 1) * np].iter().enumerate() {
            (fr.px[k], fr.py[k], fr.pz[k]) = (p[0], p[1], p[2]);
        }
        fr.pivots.copy_from_slice(&cache.pivots[f * nj..(f + 1) * nj]);
        for (dof, info) in self.dofs.iter().enumerate() {
            match info {
                Some(info) if info.rotation => fr.twist[dof] = rotation_twist(&cache.axes[f * md + dof], &fr.pivots[info.joint], self.to_rad),
                Some(info) => fr.twist[dof] = translation_twist(info.axis),
                None => {}
            }
        }
    }

    /// A frame buffer for [`Linearization::frame`].
    fn new_frame(&self) -> FrameLin {
        let (np, nj) = (self.points, self.joints.len());
        FrameLin {
            px: vec![0.0; np],
            py: vec![0.0; np],
            pz: vec![0.0; np],
            twist: vec![[0.0; 6]; self.motion_dofs],
            pivots: vec![[0.0; 3]; nj],
            rots: vec![IDENTITY; nj],
            jpos: vec![[0.0; 3]; nj],
            omegas: Vec::new(),
            axes: Vec::new(),
        }
    }

    /// Forward kinematics of one frame (`row`: its motion values) with twists. The
    /// positions are [`Fk::compute`]'s, operation for operation (the same axis
    /// rotations in the same order); each angle's sine and cosine is computed once.
    fn frame(&self, row: &[f32], fr: &mut FrameLin) {
        let to_rad = self.to_rad;
        let FrameLin { px, py, pz, twist, pivots, rots, jpos, omegas, axes } = fr;
        axes.clear();
        let column = |m: &Mat3, axis: usize| [m[0][axis], m[1][axis], m[2][axis]];
        for (i, j) in self.joints.iter().enumerate() {
            let parent_rot = j.parent.map_or(IDENTITY, |p| rots[p]);
            let mut local = IDENTITY;
            omegas.clear();
            if self.acclaim {
                // M = Mp C R_n..R_1 C^-1; ω_i = Mp C R_n..R_{i+1} e_i.
                let pre = match (&j.axis, j.rotations.is_empty()) {
                    (Some((c, _)), false) => mul(&parent_rot, c),
                    _ => parent_rot,
                };
                let mut suffix = IDENTITY;
                for &(axis, dof) in j.rotations.iter().rev() {
                    let sc = (f64::from(row[dof]) * to_rad).sin_cos();
                    omegas.push((dof, axis, apply(&pre, &column(&suffix, axis)), sc));
                    rotate_right(&mut suffix, axis, sc);
                }
                // First listed applied first: local = R_n..R_1.
                for &(_, axis, _, sc) in omegas.iter().rev() {
                    rotate_left(&mut local, axis, sc);
                }
                if let (Some((c, c_inv)), false) = (&j.axis, j.rotations.is_empty()) {
                    local = mul(&mul(c, &local), c_inv);
                }
            } else {
                // L = R_1..R_n; ω_i = Wp R_1..R_{i-1} e_i.
                let mut prefix = parent_rot;
                for &(axis, dof) in &j.rotations {
                    let sc = (f64::from(row[dof]) * to_rad).sin_cos();
                    omegas.push((dof, axis, column(&prefix, axis), sc));
                    rotate_right(&mut prefix, axis, sc);
                    rotate_right(&mut local, axis, sc);
                }
            }
            let mut offset = j.offset;
            for &(axis, dof) in &j.translations {
                offset[axis] += f64::from(row[dof]);
            }
            match j.parent {
                None => {
                    rots[i] = local;
                    jpos[i] = offset;
                }
                Some(p) => {
                    let world = mul(&parent_rot, &local);
                    let moved = if self.acclaim { apply(&world, &offset) } else { apply(&parent_rot, &offset) };
                    jpos[i] = [jpos[p][0] + moved[0], jpos[p][1] + moved[1], jpos[p][2] + moved[2]];
                    rots[i] = world;
                }
            }
            let pivot = if self.acclaim { j.parent.map_or(jpos[i], |p| jpos[p]) } else { jpos[i] };
            pivots[i] = pivot;
            for &(dof, _, w, _) in omegas.iter() {
                twist[dof] = rotation_twist(&w, &pivot, to_rad);
                axes.push((dof, w));
            }
            for &(axis, dof) in &j.translations {
                twist[dof] = translation_twist(axis);
            }
            let cj = &self.chain[i];
            let k = cj.own_point;
            (px[k], py[k], pz[k]) = (jpos[i][0], jpos[i][1], jpos[i][2]);
            if let (Some(e), Some(k)) = (j.end_site, cj.end_point) {
                let d = apply(&rots[i], &e);
                (px[k], py[k], pz[k]) = (jpos[i][0] + d[0], jpos[i][1] + d[1], jpos[i][2] + d[2]);
            }
        }
    }

    fn row<'v>(&self, values: &'v [f32], f: usize) -> &'v [f32] {
        &values[f * self.motion_dofs..(f + 1) * self.motion_dofs]
    }

    /// Positions equal Fk's in every frame; the Jacobian predicts small finite
    /// differences within the remainder bound, and a DOF moves no point outside its
    /// range (frame 0 and the middle frame, every DOF).
    fn self_check(&self, motion: &Motion, fk: &Fk, dfs: &[usize]) -> bool {
        let values = &motion.values;
        let mut fr = self.new_frame();
        let mut pose = fk.new_pose();
        // One pass: the largest difference from Fk against the largest coordinate norm
        // of all frames (the tolerance's scale).
        let (mut scale, mut worst) = (1f64, 0f64);
        for f in 0..self.n {
            self.frame(self.row(values, f), &mut fr);
            fk.compute(self.row(values, f), &mut pose);
            for (k, &p) in dfs.iter().enumerate() {
                let (a, b) = (pose.positions()[p], [fr.px[k], fr.py[k], fr.pz[k]]);
                scale = scale.max(norm3(&b));
                worst = (0..3).fold(worst, |w, c| w.max((a[c] - b[c]).abs()));
            }
        }
        if !(worst <= 1e-9 * scale) {
            return false;
        }
        for f in [0, self.n / 2] {
            let row = self.row(values, f);
            self.frame(row, &mut fr);
            for (dof, info) in self.dofs.iter().enumerate() {
                let Some(info) = info else { continue };
                let mut r = row.to_vec();
                let step = if info.rotation { 0.01 / info.to_rad } else { 0.01 };
                r[dof] = (f64::from(r[dof]) + step) as f32;
                let delta = f64::from(r[dof]) - f64::from(row[dof]);
                fk.compute(&r, &mut pose);
                let tw = &fr.twist[dof];
                for (k, &p) in dfs.iter().enumerate() {
                    let orig = [fr.px[k], fr.py[k], fr.pz[k]];
                    let got = pose.positions()[p];
                    let moved = (info.lo..info.hi).contains(&k);
                    let pred = if moved {
                        let w = [tw[0] * delta, tw[1] * delta, tw[2] * delta];
                        let lin = cross(&w, &orig);
                        [lin[0] - tw[3] * delta, lin[1] - tw[4] * delta, lin[2] - tw[5] * delta]
                    } else {
                        [0.0; 3]
                    };
                    let err = norm3(&[got[0] - orig[0] - pred[0], got[1] - orig[1] - pred[1], got[2] - orig[2] - pred[2]]);
                    let rad = if info.rotation && moved { delta.abs() * info.to_rad } else { 0.0 };
                    let allowed = rad * rad * (self.lambda[k] - info.pivot_lambda).max(0.0) + 1e-9 * scale;
                    if err > allowed {
                        return false;
                    }
                }
            }
            // Every DOF at once (a deterministic pattern of a few degrees): the
            // second-order bounds must hold the exact error of this frame.
            let pattern = |c: usize| {
                if self.dofs[c].as_ref().is_some_and(|d| d.rotation) {
                    0.03 * (c as f64 * 1.7).sin() / self.dofs[c].as_ref().map_or(1.0, |d| d.to_rad)
                } else {
                    0.3 * (c as f64 * 2.3).cos()
                }
            };
            let r: Vec<f32> = row.iter().enumerate().map(|(c, &v)| if self.dofs[c].is_some() { (f64::from(v) + pattern(c)) as f32 } else { v }).collect();
            fk.compute(&r, &mut pose);
            // Over the measured points, as the bounds count them.
            let exact: f64 = dfs
                .iter()
                .enumerate()
                .filter(|(k, _)| self.measured[*k])
                .map(|(k, &p)| sibap_motion::kinematics::distance(&pose.positions()[p], &[fr.px[k], fr.py[k], fr.pz[k]]))
                .sum::<f64>()
                / self.n as f64;
            let err = |c: usize, g: usize| if g == f && self.dofs[c].is_some() { f64::from(r[c]) - f64::from(row[c]) } else { 0.0 };
            let b = self.second_order_frames(values, &err, false, f..f + 1);
            if !(b.def_lb <= exact + 1e-9 * scale && exact <= b.def_ub + 1e-9 * scale) {
                return false;
            }
        }
        true
    }

    /// Bounds from the second-order Taylor expansion, for one candidate whose error in
    /// motion column `c`, frame `f` is `err(c, f)` (0 for columns nothing moves);
    /// `values` are the original motion's (motion layout).
    ///
    /// Along the chain of a point, with `w_l = δ_l ω_l` and `P_l` the sum of `w_k` over
    /// the rotations outside `l` (those that also turn `l`'s axis), the second-order
    /// term is `Σ_l (P_l + w_l/2) × (w_l × (p - c_l))`; expanded with
    /// `a × (b × u) = b (a·u) - u (a·b)` it is `M p - g - h p + k` with `M = Σ w_l a_lᵀ`,
    /// `g = Σ w_l (a_l·c_l)`, `h = Σ a_l·w_l`, `k = Σ c_l (a_l·w_l)`, prefix sums down
    /// the tree. Third derivatives `ω_k × (ω_l × (ω_m × (p - c_m)))` are bounded by the
    /// chain length of the innermost, so the remainder is at most `S² U / 6`. The result
    /// also keeps the first-order bounds where those are tighter.
    pub fn second_order(&self, values: &[f32], err: &dyn Fn(usize, usize) -> f64, want_max: bool) -> Bounds {
        self.second_order_frames(values, err, want_max, 0..self.n)
    }

    /// [`Linearization::second_order`] over the frames `frames` only: the others are
    /// taken to have no error (they contribute 0, exactly), as in the self-check.
    fn second_order_frames(&self, values: &[f32], err: &dyn Fn(usize, usize) -> f64, want_max: bool, frames: std::ops::Range<usize>) -> Bounds {
        #[derive(Clone, Copy, Default)]
        struct Acc2 {
            p: Vec3,
            a: Vec3,
            b: Vec3,
            m: [[f64; 3]; 3],
            g: Vec3,
            h: f64,
            k: Vec3,
            s: f64,
            q: f64,
            t: f64,
        }
        let (np, nj) = (self.points, self.chain.len());
        let mut acc = vec![Acc2::default(); nj];
        let mut fr = self.new_frame();
        let (mut lb_sum, mut ub_sum, mut max_lb, mut max_ub) = (0f64, 0f64, 0f64, 0f64);
        let eval = |fr: &FrameLin, x: &Acc2, k: usize, lb_sum: &mut f64, ub_sum: &mut f64, max_lb: &mut f64, max_ub: &mut f64| {
            if !self.measured[k] {
                return;
            }
            let (px, py, pz) = (fr.px[k], fr.py[k], fr.pz[k]);
            let e1 = [x.a[1] * pz - x.a[2] * py - x.b[0], x.a[2] * px - x.a[0] * pz - x.b[1], x.a[0] * py - x.a[1] * px - x.b[2]];
            let mp = [
                x.m[0][0] * px + x.m[0][1] * py + x.m[0][2] * pz,
                x.m[1][0] * px + x.m[1][1] * py + x.m[1][2] * pz,
                x.m[2][0] * px + x.m[2][1] * py + x.m[2][2] * pz,
            ];
            let e2 = [mp[0] - x.g[0] - x.h * px + x.k[0], mp[1] - x.g[1] - x.h * py + x.k[1], mp[2] - x.g[2] - x.h * pz + x.k[2]];
            let lin1 = norm3(&e1);
            let lin2 = norm3(&[e1[0] + e2[0], e1[1] + e2[1], e1[2] + e2[2]]);
            let u = (self.lambda[k] * x.s - x.q).max(0.0);
            let (r2, r3) = (x.s * u, x.s * x.s * u / 6.0);
            let l = (lin1 - r2).max(lin2 - r3).max(0.0);
            let up = (lin1 + r2).min(lin2 + r3).min(u + x.t);
            *lb_sum += l;
            *ub_sum += up;
            if want_max {
                *max_lb = max_lb.max(l);
                *max_ub = max_ub.max(up);
            }
        };
        for f in frames {
            self.load_frame(values, f, &mut fr);
            let tw = &fr.twist;
            for (i, j) in self.chain.iter().enumerate() {
                let mut x = j.parent.map_or(Acc2::default(), |p| acc[p]);
                for &c in &j.trans {
                    let d = err(c, f);
                    x.b[0] += d * tw[c][3];
                    x.b[1] += d * tw[c][4];
                    x.b[2] += d * tw[c][5];
                    x.t += d.abs();
                }
                if !j.own_moved_by_rotation {
                    eval(&fr, &x, j.own_point, &mut lb_sum, &mut ub_sum, &mut max_lb, &mut max_ub);
                }
                let c_l = fr.pivots[i];
                for &c in &j.rots {
                    let d = err(c, f);
                    if d == 0.0 {
                        continue;
                    }
                    let t = &tw[c];
                    let w = [d * t[0], d * t[1], d * t[2]];
                    let a = [x.p[0] + 0.5 * w[0], x.p[1] + 0.5 * w[1], x.p[2] + 0.5 * w[2]];
                    let ac = a[0] * c_l[0] + a[1] * c_l[1] + a[2] * c_l[2];
                    let aw = a[0] * w[0] + a[1] * w[1] + a[2] * w[2];
                    // Indices: the 3x3 outer product and the vectors are read by row and column.
                    #[allow(clippy::needless_range_loop)]
                    for r in 0..3 {
                        for col in 0..3 {
                            x.m[r][col] += w[r] * a[col];
                        }
                        x.g[r] += w[r] * ac;
                        x.k[r] += c_l[r] * aw;
                        x.p[r] += w[r];
                        x.a[r] += w[r];
                        x.b[r] += d * t[3 + r];
                    }
                    x.h += aw;
                    let (to_rad, pivot_lambda) = self.dofs[c].as_ref().map_or((1.0, 0.0), |info| (info.to_rad, info.pivot_lambda));
                    let rad = d.abs() * to_rad;
                    x.s += rad;
                    x.q += rad * pivot_lambda;
                }
                if j.own_moved_by_rotation {
                    eval(&fr, &x, j.own_point, &mut lb_sum, &mut ub_sum, &mut max_lb, &mut max_ub);
                }
                if let Some(e) = j.end_point {
                    eval(&fr, &x, e, &mut lb_sum, &mut ub_sum, &mut max_lb, &mut max_ub);
                }
                acc[i] = x;
            }
        }
        let nf = self.n as f64;
        let abs = 1e-10 * np as f64;
        let (max_lb, max_ub) = if want_max { ((max_lb * (1.0 - 1e-9) - 1e-10).max(0.0), max_ub * (1.0 + 1e-9) + 1e-10) } else { (0.0, f64::INFINITY) };
        Bounds { def_lb: ((lb_sum / nf) * (1.0 - 1e-9) - abs).max(0.0), def_ub: (ub_sum / nf) * (1.0 + 1e-9) + abs, max_lb, max_ub }
    }

    pub fn points(&self) -> usize {
        self.points
    }

    /// Add one DOF's error `d` (signed; `ad` to the absolute sums) in the frame.
    #[inline]
    fn add(&self, fr: &FrameLin, st: &mut SweepFrame, info: &DofInfo, c: usize, d: f64, ad: f64) {
        let tw = &fr.twist[c];
        let (lo, hi) = (info.lo, info.hi);
        let (ds, dq, dt) = if info.rotation { (ad * info.to_rad, ad * info.to_rad * info.pivot_lambda, 0.0) } else { (0.0, 0.0, ad) };
        let deltas = [d * tw[0], d * tw[1], d * tw[2], d * tw[3], d * tw[4], d * tw[5], ds, dq, dt];
        for (arr, &dv) in st.v.iter_mut().zip(&deltas) {
            if dv != 0.0 {
                for x in &mut arr[lo..hi] {
                    *x += dv;
                }
            }
        }
    }

    /// Recompute the bounds of points `lo..hi` of the frame.
    #[inline]
    fn refresh(&self, fr: &FrameLin, st: &mut SweepFrame, lo: usize, hi: usize) {
        let (a, b) = (lo, hi);
        let [ax, ay, az, bx, by, bz, s, q, t] = &st.v;
        let (ax, ay, az, bx, by, bz, s, q, t) = (&ax[a..b], &ay[a..b], &az[a..b], &bx[a..b], &by[a..b], &bz[a..b], &s[a..b], &q[a..b], &t[a..b]);
        let (px, py, pz) = (&fr.px[a..b], &fr.py[a..b], &fr.pz[a..b]);
        let lambda = &self.lambda[lo..hi];
        let measured = &self.measured[lo..hi];
        let lbs = &mut st.lb[a..b];
        let ubs = &mut st.ub[a..b];
        let (mut dl, mut du) = (0f64, 0f64);
        for k in 0..b - a {
            // A × p - B
            let x = ay[k] * pz[k] - az[k] * py[k] - bx[k];
            let y = az[k] * px[k] - ax[k] * pz[k] - by[k];
            let z = ax[k] * py[k] - ay[k] * px[k] - bz[k];
            let lin = (x * x + y * y + z * z).sqrt();
            let u0 = lambda[k] * s[k] - q[k];
            let u = if u0 > 0.0 { u0 } else { 0.0 };
            let r = s[k] * u;
            let l0 = lin - r;
            let l = if l0 > 0.0 { l0 } else { 0.0 };
            let (up1, up2) = (lin + r, u + t[k]);
            let up = if up1 < up2 { up1 } else { up2 };
            // A point that is not measured contributes nothing, exactly.
            let (l, up) = if measured[k] { (l, up) } else { (0.0, 0.0) };
            dl += l - lbs[k];
            du += up - ubs[k];
            lbs[k] = l;
            ubs[k] = up;
        }
        st.lb_sum += dl;
        st.ub_sum += du;
    }

    /// Bounds for every `F = 0..=m` (index `F` of the result). `values`: the original
    /// motion (motion layout). Coded column `j` (motion column `coded[j]`) has the error
    /// `float_err(j, i)` in the float lane and `index_err(j, i)` in the index lane; the
    /// motion columns `fixed` have the errors `fixed_err(c, i)` in every candidate.
    ///
    /// Frame by frame: the state of `F = m` (every coded column in the float lane), then
    /// coded columns `m-1, m-2, ..., 0` move in turn to the index lane, and only the
    /// points each moves are recomputed. DEF sums over frames and the largest error is
    /// a maximum over frames, so each frame's contribution to every `F` is added as the
    /// sweep passes it, and no state outlives its frame.
    /// `want_max`: also bound the largest error (else `max_lb = 0`, `max_ub = inf`).
    #[allow(clippy::too_many_arguments)]
    pub fn bounds_for_all_f(
        &self,
        values: &[f32],
        coded: &[usize],
        fixed: &[usize],
        fixed_err: &dyn Fn(usize, usize) -> f64,
        float_err: &dyn Fn(usize, usize) -> f64,
        index_err: &dyn Fn(usize, usize) -> f64,
        want_max: bool,
    ) -> Vec<Bounds> {
        let m = coded.len();
        let np = self.points;
        let nf = self.n as f64;
        let mut fr = self.new_frame();
        let mut st = SweepFrame::new(np);
        // Per F: the sums of the point bounds over frames, and their maxima.
        let mut sums = vec![(0f64, 0f64); m + 1];
        let mut maxima = vec![(0f64, 0f64); m + 1];
        for f in 0..self.n {
            self.load_frame(values, f, &mut fr);
            st.clear();
            for &c in fixed {
                if let Some(info) = &self.dofs[c] {
                    let e = fixed_err(c, f);
                    if e != 0.0 {
                        self.add(&fr, &mut st, info, c, e, e.abs());
                    }
                }
            }
            for (j, &c) in coded.iter().enumerate() {
                if let Some(info) = &self.dofs[c] {
                    let e = float_err(j, f);
                    if e != 0.0 {
                        self.add(&fr, &mut st, info, c, e, e.abs());
                    }
                }
            }
            self.refresh(&fr, &mut st, 0, np);
            let mut frame_max = if want_max { st.max() } else { (0.0, 0.0) };
            let mut record = |j: usize, st: &SweepFrame, frame_max: (f64, f64)| {
                sums[j].0 += st.lb_sum;
                sums[j].1 += st.ub_sum;
                maxima[j].0 = maxima[j].0.max(frame_max.0);
                maxima[j].1 = maxima[j].1.max(frame_max.1);
            };
            record(m, &st, frame_max);
            for j in (0..m).rev() {
                let c = coded[j];
                if let Some(info) = &self.dofs[c] {
                    let (eq, ef) = (index_err(j, f), float_err(j, f));
                    if eq != ef {
                        self.add(&fr, &mut st, info, c, eq - ef, eq.abs() - ef.abs());
                        self.refresh(&fr, &mut st, info.lo, info.hi);
                        if want_max {
                            frame_max = st.max();
                        }
                    }
                }
                record(j, &st, frame_max);
            }
        }
        // Margins for rounding in these sums and in the exact measurement.
        let abs = 1e-10 * np as f64;
        sums.iter()
            .zip(&maxima)
            .map(|(&(lb_sum, ub_sum), &(max_lb, max_ub))| {
                let (max_lb, max_ub) = if want_max { ((max_lb * (1.0 - 1e-9) - 1e-10).max(0.0), max_ub * (1.0 + 1e-9) + 1e-10) } else { (0.0, f64::INFINITY) };
                Bounds { def_lb: ((lb_sum / nf) * (1.0 - 1e-9) - abs).max(0.0), def_ub: (ub_sum / nf) * (1.0 + 1e-9) + abs, max_lb, max_ub }
            })
            .collect()
    }
}
