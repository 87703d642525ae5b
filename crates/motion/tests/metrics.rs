//! Error metrics: DEF is the paper's definition, zero for identical motions, grows
//! with noise, does not depend on the order joints are listed in, and angle space is
//! used (and said) when there is no skeleton.

use sibap_motion::kinematics::Fk;
use sibap_motion::metrics::{def, Reference, Space};
use sibap_motion::{self as motion, Motion, Skeleton};
use std::path::Path;

use sibap_testkit::corpus;

/// The first `frames` frames of a corpus motion.
fn excerpt(c: &Path, file: &str, asf: Option<&str>, frames: usize) -> Motion {
    let asf = asf.map(|a| c.join(a));
    let mut m = motion::load(&c.join(file), asf.as_deref(), None).unwrap();
    m.values.truncate(frames * m.dof_count());
    m
}

/// Deterministic noise in [-1, 1] per value (a fixed pattern, scaled by the caller).
fn noise(n: usize, seed: u64) -> Vec<f32> {
    let mut x = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((x >> 40) as f64 / (1u64 << 24) as f64 * 2.0 - 1.0) as f32
        })
        .collect()
}

fn noisy(m: &Motion, amplitude: f32, seed: u64) -> Vec<f32> {
    m.values.iter().zip(noise(m.values.len(), seed)).map(|(v, e)| v + amplitude * e).collect()
}

#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn def_of_a_motion_against_itself_is_zero() {
    let c = corpus();
    for m in [excerpt(&c, "amc/35_01.amc", Some("amc/35.asf"), 120), excerpt(&c, "bvh/Swagger.bvh", None, 120), excerpt(&c, "bap/bye.bap", None, 171)] {
        let r = Reference::new(&m).unwrap();
        let rep = r.measure(&m.values);
        assert_eq!((rep.def, rep.max_error, rep.rms), (0.0, 0.0, 0.0), "{}", m.name);
        assert!(rep.per_joint_mean.iter().chain(&rep.per_joint_rms).all(|&e| e == 0.0));
        assert_eq!(def(&m, &m).unwrap(), 0.0);
    }
}

#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn def_grows_with_injected_noise() {
    let c = corpus();
    for m in [excerpt(&c, "amc/35_01.amc", Some("amc/35.asf"), 120), excerpt(&c, "bvh/131_01.bvh", None, 120), excerpt(&c, "bap/nak.bap", None, 130)] {
        let r = Reference::new(&m).unwrap();
        let mut last = (0.0, 0.0, 0.0);
        for amplitude in [0.001f32, 0.01, 0.1, 0.5, 1.0, 2.0] {
            let rep = r.measure(&noisy(&m, amplitude, 7));
            assert!(rep.def > last.0 && rep.max_error > last.1 && rep.rms > last.2, "{} at {amplitude}: {rep:?}", m.name);
            last = (rep.def, rep.max_error, rep.rms);
        }
    }
}

#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn def_is_the_papers_definition() {
    let c = corpus();
    let m = excerpt(&c, "amc/35_01.amc", Some("amc/35.asf"), 40);
    let decoded = noisy(&m, 0.5, 3);
    let rep = Reference::new(&m).unwrap().measure(&decoded);
    // Brute force: (1/n) sum_frames sum_joints |p - p'|.
    let fk = Fk::new(m.skeleton.as_ref().unwrap()).unwrap();
    let (mut a, mut b) = (fk.new_pose(), fk.new_pose());
    let (mut sum, mut sq, mut max) = (0.0f64, 0.0f64, 0.0f64);
    let k = m.dof_count();
    for f in 0..m.frame_count() {
        fk.compute(m.frame(f), &mut a);
        fk.compute(&decoded[f * k..(f + 1) * k], &mut b);
        for (p, q) in a.positions().iter().zip(b.positions()) {
            let e = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
            sum += e;
            sq += e * e;
            max = max.max(e);
        }
    }
    let n = m.frame_count() as f64;
    let points = fk.point_count() as f64;
    assert!((rep.def - sum / n).abs() <= 1e-12 * rep.def);
    assert!((rep.rms - (sq / (n * points)).sqrt()).abs() <= 1e-12 * rep.rms);
    assert_eq!(rep.max_error, max);
    assert_eq!(rep.space, Space::Position);
    assert_eq!((rep.frames, rep.items), (40, 31));
    let cm = 2.54 / 0.45;
    assert!((rep.def_cm.unwrap() / rep.def - cm).abs() < 1e-5);
    assert!((rep.max_error_cm.unwrap() / rep.max_error - cm).abs() < 1e-5);
    let per_joint_total: f64 = rep.per_joint_mean.iter().sum();
    assert!((per_joint_total - rep.def).abs() <= 1e-12 * rep.def, "DEF is the sum of the per-joint means");
}

#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn shifting_the_root_moves_every_point_by_the_shift() {
    let c = corpus();
    let m = excerpt(&c, "amc/35_01.amc", Some("amc/35.asf"), 30);
    let tx = m.dof_names.iter().position(|n| n == "root.tx").unwrap();
    let mut shifted = m.values.clone();
    for row in shifted.chunks_exact_mut(m.dof_count()) {
        row[tx] += 0.25;
    }
    let rep = Reference::new(&m).unwrap().measure(&shifted);
    assert!((rep.max_error - 0.25).abs() < 1e-5);
    assert!((rep.def - 0.25 * 31.0).abs() < 1e-4);
}

/// The same skeleton with its joints listed in another (valid) order and the DOF
/// columns permuted to match.
fn relisted(m: &Motion) -> Motion {
    let skel = m.skeleton.as_ref().unwrap();
    let n = skel.joints.len();
    // Breadth-first order, children visited last-first: a different parents-first order.
    let mut order = vec![0usize];
    let mut k = 0;
    while k < order.len() {
        let j = order[k];
        order.extend((0..n).rev().filter(|&c| skel.joints[c].parent == Some(j)));
        k += 1;
    }
    assert_eq!(order.len(), n);
    let mut new_index = vec![0; n];
    for (new, &old) in order.iter().enumerate() {
        new_index[old] = new;
    }
    // Columns: reversed.
    let cols = m.dof_count();
    let col = |c: usize| cols - 1 - c;
    let joints = order
        .iter()
        .map(|&old| {
            let mut j = skel.joints[old].clone();
            j.parent = j.parent.map(|p| new_index[p]);
            for ch in &mut j.channels {
                ch.dof = col(ch.dof);
            }
            j
        })
        .collect();
    let mut values = vec![0.0; m.values.len()];
    for (src, dst) in m.values.chunks_exact(cols).zip(values.chunks_exact_mut(cols)) {
        for c in 0..cols {
            dst[col(c)] = src[c];
        }
    }
    let mut dof_names = m.dof_names.clone();
    dof_names.reverse();
    Motion { skeleton: Some(Skeleton { joints, ..skel.clone() }), values, dof_names, ..m.clone() }
}

#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn def_does_not_depend_on_the_order_joints_are_listed_in() {
    let c = corpus();
    for m in [excerpt(&c, "amc/35_01.amc", Some("amc/35.asf"), 60), excerpt(&c, "bvh/Swagger.bvh", None, 60)] {
        let decoded = Motion { values: noisy(&m, 1.0, 11), ..m.clone() };
        let (m2, d2) = (relisted(&m), relisted(&decoded));
        assert_ne!(m2.skeleton, m.skeleton);
        let a = Reference::new(&m).unwrap().measure(&decoded.values);
        let b = Reference::new(&m2).unwrap().measure(&d2.values);
        assert!((a.def - b.def).abs() <= 1e-9 * a.def, "{}: {} vs {}", m.name, a.def, b.def);
        assert!((a.max_error - b.max_error).abs() <= 1e-9 * a.max_error);
        assert!((a.rms - b.rms).abs() <= 1e-9 * a.rms);
    }
}

#[test]
#[cfg_attr(corpus_missing, ignore = "needs the CMU corpus at ../shared/corpus")]
fn bap_data_is_measured_in_angle_space() {
    let c = corpus();
    let m = excerpt(&c, "bap/bye.bap", None, 171);
    let r = Reference::new(&m).unwrap();
    assert_eq!(r.space(), Space::Angle);
    assert_eq!(r.item_names(), m.dof_names.as_slice());
    let mut decoded = m.values.clone();
    decoded[3] += 2.0; // one DOF of frame 0 off by 2 degrees
    let rep = r.measure(&decoded);
    assert_eq!(rep.space, Space::Angle);
    assert_eq!(rep.unit, "degrees");
    assert!((rep.def - 2.0 / 171.0).abs() < 1e-5 && (rep.max_error - 2.0).abs() < 1e-5);
    assert_eq!(rep.def_cm, None);
    // Angle space is linear in a uniform error.
    let one = r.measure(&noisy(&m, 1.0, 5)).def;
    let three = r.measure(&noisy(&m, 3.0, 5)).def;
    assert!((three / one - 3.0).abs() < 1e-3);
    let json = serde_json::to_value(&rep).unwrap();
    assert_eq!(json["space"], "angle");
    let swagger = excerpt(&c, "bvh/Swagger.bvh", None, 5);
    let pos = Reference::new(&swagger).unwrap();
    assert_eq!(serde_json::to_value(pos.measure(&excerpt(&c, "bvh/Swagger.bvh", None, 5).values)).unwrap()["space"], "position");
}
