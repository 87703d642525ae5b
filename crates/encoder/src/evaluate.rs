//! Measuring candidate encodings with [`sibap_motion::metrics::Reference`], and the cheap
//! bounds of [`super::bounds`] (or exact per-column sums in angle space).

use super::assemble::column_recon;
use super::bounds::{Bounds, Linearization};
use super::lanes::{FloatLane, IndexLane};
use super::prep::Prepared;
use super::EncodeError;
use sibap_motion::metrics::{ErrorReport, Reference, Space};
use sibap_motion::Motion;

/// The original motion, ready to measure candidates against.
pub struct Evaluator<'m> {
    pub reference: Reference<'m>,
    /// `None` in angle space, or when the kinematics cannot be linearised.
    lin: Option<Linearization>,
    /// Original values, motion layout (the motion's own: a copy would cost 4 bytes
    /// per value).
    original: &'m [f32],
    motion_dofs: usize,
    /// Centimetres per unit of the measures (position space with a known scale).
    pub cm_per_unit: Option<f64>,
}

impl<'m> Evaluator<'m> {
    /// `spare_bytes`: what the budget leaves for the optional speed-ups, taken in this
    /// order while they fit: the original's stored positions (measurements pose only
    /// the decoded motion; else [`Reference::new_unstored`], same reports), the bounds
    /// ([`Linearization::estimated_bytes`]; else candidates are measured exactly), and
    /// the bounds' frame cache ([`Linearization::cache_bytes`]; else every sweep poses
    /// the frames again, same bounds).
    pub fn new(motion: &'m Motion, want_bounds: bool, spare_bytes: u64) -> Result<Evaluator<'m>, EncodeError> {
        let cannot_pose = |e| EncodeError::Input(format!("{e}; the motion's skeleton cannot be posed"));
        let stored_bytes = sibap_motion::metrics::stored_position_bytes(motion);
        let (reference, mut spare) = match stored_bytes {
            Some(b) if b <= spare_bytes => (Reference::new(motion).map_err(cannot_pose)?, spare_bytes - b),
            _ => (Reference::new_unstored(motion).map_err(cannot_pose)?, spare_bytes),
        };
        let model_bytes = Linearization::estimated_bytes(motion);
        let lin = if want_bounds && reference.space() == Space::Position && model_bytes <= spare {
            spare -= model_bytes;
            Linearization::new(motion, spare)
        } else {
            None
        };
        let cm_per_unit = match reference.space() {
            Space::Position => motion.skeleton.as_ref().and_then(|s| s.cm_per_unit).filter(|c| c.is_finite() && *c > 0.0).map(f64::from),
            Space::Angle => None,
        };
        Ok(Evaluator { reference, lin, original: &motion.values, motion_dofs: motion.dof_count(), cm_per_unit })
    }

    /// The decoded motion (motion layout) of `F = f` with these lanes.
    pub fn decoded_values(&self, prep: &Prepared, fl: &FloatLane, il: &IndexLane, f: usize) -> Vec<f32> {
        let md = self.motion_dofs;
        let mut out = vec![0f32; prep.n * md];
        for &c in &prep.static_columns {
            let v = self.original[c];
            for i in 0..prep.n {
                out[i * md + c] = v;
            }
        }
        for (j, &c) in prep.coded.iter().enumerate() {
            let col = column_recon(fl, il, f, j);
            for (i, &v) in col.iter().enumerate() {
                out[i * md + c] = v;
            }
        }
        out
    }

    pub fn measure(&self, values: &[f32]) -> ErrorReport {
        self.reference.measure(values)
    }

    /// Bounds on (DEF, max error) for every `F = 0..=m` with these lanes.
    pub fn bounds_for_all_f(&self, prep: &Prepared, fl: &FloatLane, il: &IndexLane, want_max: bool) -> Vec<Bounds> {
        let m = prep.m();
        let md = self.motion_dofs;
        let n = prep.n;
        let err = |recon: &[f32], j: usize, i: usize| recon[i] as f64 - prep.cols[j][i] as f64;
        if self.reference.space() == Space::Angle {
            // DEF and max are sums and maxima of per-column absolute errors: exact.
            let col_stats = |recon: &[f32], j: usize| {
                let (mut s, mut mx) = (0f64, 0f64);
                for i in 0..n {
                    let e = err(recon, j, i).abs();
                    s += e;
                    mx = mx.max(e);
                }
                (s, mx)
            };
            let fs: Vec<(f64, f64)> = (0..m).map(|j| col_stats(&fl.recon[j], j)).collect();
            let is: Vec<(f64, f64)> = (0..m).map(|j| col_stats(&il.recon[j], j)).collect();
            let (mut st_sum, mut st_max) = (0f64, 0f64);
            for &c in &prep.static_columns {
                for i in 0..n {
                    let e = (self.original[c] as f64 - self.original[i * md + c] as f64).abs();
                    st_sum += e;
                    st_max = st_max.max(e);
                }
            }
            return (0..=m)
                .map(|f| {
                    let sum = st_sum + fs[..f].iter().map(|x| x.0).sum::<f64>() + is[f..].iter().map(|x| x.0).sum::<f64>();
                    let mx = fs[..f].iter().chain(&is[f..]).fold(st_max, |a, x| a.max(x.1));
                    let def = sum / n as f64;
                    Bounds { def_lb: def * (1.0 - 1e-9), def_ub: def * (1.0 + 1e-9) + 1e-300, max_lb: mx * (1.0 - 1e-12), max_ub: mx * (1.0 + 1e-12) + 1e-300 }
                })
                .collect();
        }
        let Some(lin) = &self.lin else { return vec![Bounds::NONE; m + 1] };
        // A static column is coded as its first value.
        let original = self.original;
        let fixed_err = |c: usize, i: usize| original[c] as f64 - original[i * md + c] as f64;
        lin.bounds_for_all_f(
            original,
            &prep.coded,
            &prep.static_columns,
            &fixed_err,
            &|j, i| err(&fl.recon[j], j, i),
            &|j, i| err(&il.recon[j], j, i),
            want_max,
        )
    }

    /// Second-order bounds of one candidate (`None` when there is no linearisation,
    /// e.g. in angle space, where the first bounds are exact already).
    pub fn refine(&self, prep: &Prepared, fl: &FloatLane, il: &IndexLane, f: usize, want_max: bool) -> Option<Bounds> {
        let lin = self.lin.as_ref()?;
        let md = self.motion_dofs;
        // Motion column -> (coded column) or static.
        let mut coded_of = vec![usize::MAX; md];
        for (j, &c) in prep.coded.iter().enumerate() {
            coded_of[c] = j;
        }
        let err = |c: usize, i: usize| -> f64 {
            match coded_of.get(c) {
                Some(&j) if j != usize::MAX => column_recon(fl, il, f, j)[i] as f64 - prep.cols[j][i] as f64,
                Some(_) => self.original[c] as f64 - self.original[i * md + c] as f64,
                None => 0.0,
            }
        };
        Some(lin.second_order(self.original, &err, want_max))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::KContext;
    use crate::Settings;

    /// The bounds of every `F` bracket the exact DEF and largest error, before and
    /// after the second-order refinement, on the demo walk (Acclaim) and a BVH chain
    /// with End Sites; and the bounds are the same, bit for bit, whether the frames
    /// are cached or posed again by every sweep.
    fn check_bounds_bracket(motion: &Motion, k: f64, nd: u16) {
        let settings = Settings::improved();
        let prep = Prepared::new(motion, settings.variant).unwrap();
        let eval = Evaluator::new(motion, true, u64::MAX).unwrap();
        assert!(eval.lin.as_ref().expect("the motion linearises").caches_frames());
        // A budget for the stored reference and the model alone: no frame cache.
        let spare = sibap_motion::metrics::stored_position_bytes(motion).unwrap_or(0) + Linearization::estimated_bytes(motion);
        let posing = Evaluator::new(motion, true, spare).unwrap();
        assert!(!posing.lin.as_ref().expect("the motion linearises").caches_frames());
        let kc = KContext::new(&prep, &settings, k);
        let il = kc.index_lane(&prep, &settings, nd);
        for want_max in [false, true] {
            let bounds = eval.bounds_for_all_f(&prep, &kc.float, &il, want_max);
            assert_eq!(bounds, posing.bounds_for_all_f(&prep, &kc.float, &il, want_max));
            assert_eq!(bounds.len(), prep.m() + 1);
            let mut strict = 0;
            for (f, b) in bounds.iter().enumerate() {
                let r = eval.measure(&eval.decoded_values(&prep, &kc.float, &il, f));
                assert!(b.def_lb <= r.def && r.def <= b.def_ub, "F={f}: DEF {} outside [{}, {}]", r.def, b.def_lb, b.def_ub);
                if want_max {
                    assert!(b.max_lb <= r.max_error && r.max_error <= b.max_ub, "F={f}: max {} outside [{}, {}]", r.max_error, b.max_lb, b.max_ub);
                } else {
                    assert!(b.max_lb == 0.0 && b.max_ub == f64::INFINITY);
                }
                let refined = eval.refine(&prep, &kc.float, &il, f, want_max).unwrap();
                assert_eq!(Some(refined), posing.refine(&prep, &kc.float, &il, f, want_max));
                assert!(
                    refined.def_lb <= r.def && r.def <= refined.def_ub,
                    "F={f}: DEF {} outside the refined [{}, {}]",
                    r.def,
                    refined.def_lb,
                    refined.def_ub
                );
                // Bounds that tell something: a gap well under the value itself.
                if r.def > 0.0 && b.def_ub - b.def_lb < 0.5 * r.def {
                    strict += 1;
                }
            }
            assert!(strict * 2 > bounds.len(), "the bounds are loose on most F: {strict} of {}", bounds.len());
        }
    }

    #[test]
    fn bounds_bracket_the_exact_errors_of_every_f() {
        check_bounds_bracket(&sibap_motion::demo::walk_frames(90), 0.1, 16);
        // A BVH chain (degrees, End Sites, a root translation) bent a little per frame.
        let mut text = String::from("HIERARCHY\nROOT hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n");
        for d in 0..5 {
            text += &format!("JOINT j{d}\n{{\n OFFSET 0 {} 1\n CHANNELS 3 Zrotation Xrotation Yrotation\n", 4 + d);
        }
        text += "End Site\n{\n OFFSET 0 3 0\n}\n";
        for _ in 0..5 {
            text += "}\n";
        }
        text += "}\nMOTION\nFrames: 60\nFrame Time: 0.0333\n";
        for f in 0..60 {
            let t = f as f32 * 0.1;
            let row: Vec<String> = (0..21).map(|c| format!("{:.4}", (t * (1.0 + c as f32 * 0.37)).sin() * (5.0 + c as f32))).collect();
            text += &row.join(" ");
            text += "\n";
        }
        let m = sibap_motion::bvh::parse(&text, "chain.bvh").unwrap();
        check_bounds_bracket(&m, 0.5, 8);
    }
}
