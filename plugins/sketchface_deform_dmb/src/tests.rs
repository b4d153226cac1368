use sketchface_core::testing::pseudo_random;
use std::sync::Arc;

use sketchface_core::{ParamValue, Params, Rig, Vec3};

use super::box_qp::kkt_violation;
use super::*;

fn rig() -> Rig {
    sketchface_rig_builtin::builtin_rig().unwrap()
}

fn all_landmarks(rig: &Rig) -> Vec<u32> {
    let mut v: Vec<u32> = rig.landmarks.values().flat_map(|l| l.vertices.iter().copied()).collect();
    v.sort_unstable();
    v.dedup();
    v
}

fn targets(rig: &Rig, landmarks: &[u32], w: &[f64]) -> Vec<Vec3> {
    let p = rig.evaluate(w);
    landmarks.iter().map(|&v| p[v as usize]).collect()
}

#[test]
fn known_weights_are_recovered() {
    let rig = rig();
    let lm = all_landmarks(&rig);
    let truth = pseudo_random(rig.shapes.len(), 0.1, 0.9, 7);
    let t = targets(&rig, &lm, &truth);
    for bounds in [None, Some((vec![0.0; truth.len()], vec![1.0; truth.len()]))] {
        let dmb = Dmb::new(&rig, &lm, DmbOptions { alpha: 1e-10, bounds: bounds.clone(), sparsity: 0.0 }).unwrap();
        let s = dmb.solve(&t, None).unwrap();
        let err = s.weights.iter().zip(&truth).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(err < 1e-6, "bounded {}: max weight error {err}", bounds.is_some());
        let fit = dmb.landmark_positions(&s.weights);
        assert!(fit.iter().zip(&t).all(|(a, b)| (a - b).norm() < 1e-6));
    }
}

#[test]
fn bounds_hold_and_the_kkt_conditions_are_met() {
    let rig = rig();
    let lm = all_landmarks(&rig);
    let n = rig.shapes.len();
    // Exaggerated and impossible poses push many weights past their bounds.
    for seed in 0..20 {
        let wild = pseudo_random(n, -1.5, 2.5, seed);
        let t = targets(&rig, &lm, &wild);
        let w0 = pseudo_random(n, 0.0, 1.0, 100 + seed);
        let dmb = Dmb::new(&rig, &lm, DmbOptions::default_for(&rig)).unwrap();
        let s = dmb.solve(&t, Some(&w0)).unwrap();
        assert!(s.weights.iter().all(|&w| (0.0..=1.0).contains(&w)), "{:?}", s.weights);
        let (h, g) = dmb.quadratic(&t, &w0);
        let w = nalgebra::DVector::from_column_slice(&s.weights);
        let v = kkt_violation(&h, &g, &vec![0.0; n], &vec![1.0; n], &w);
        assert!(v < 1e-9 * g.amax().max(1.0), "seed {seed}: KKT violation {v}");
        // A warm start from another problem's solution gives the same minimiser.
        let other = dmb.solve(&targets(&rig, &lm, &pseudo_random(n, -1.0, 2.0, 500 + seed)), None).unwrap();
        let warm = dmb.solve_from(&t, Some(&w0), Some(&other.weights)).unwrap();
        assert!(warm.weights.iter().zip(&s.weights).all(|(a, b)| (a - b).abs() < 1e-9), "warm start changed the answer");
        // Clipping the unbounded answer is worse (not the constrained optimum).
        let free = Dmb::new(&rig, &lm, DmbOptions { alpha: 0.1, bounds: None, sparsity: 0.0 }).unwrap().solve(&t, Some(&w0)).unwrap();
        let clipped = nalgebra::DVector::from_iterator(n, free.weights.iter().map(|w| w.clamp(0.0, 1.0)));
        let f = |w: &nalgebra::DVector<f64>| 0.5 * (w.transpose() * &h * w)[0] - g.dot(w);
        assert!(f(&w) <= f(&clipped) + 1e-12);
    }
}

#[test]
fn larger_alpha_never_moves_further_from_the_start() {
    let rig = rig();
    let lm = all_landmarks(&rig);
    let n = rig.shapes.len();
    let t = targets(&rig, &lm, &pseudo_random(n, -0.5, 1.5, 3));
    let w0 = pseudo_random(n, 0.0, 1.0, 4);
    for bounded in [false, true] {
        let mut last = f64::INFINITY;
        for alpha in [1e-4, 1e-3, 1e-2, 0.1, 0.3, 1.0, 3.0, 10.0, 100.0] {
            let bounds = bounded.then(|| (vec![0.0; n], vec![1.0; n]));
            let s = Dmb::new(&rig, &lm, DmbOptions { alpha, bounds, sparsity: 0.0 }).unwrap().solve(&t, Some(&w0)).unwrap();
            let d = s.weights.iter().zip(&w0).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
            assert!(d <= last + 1e-9, "bounded {bounded}: alpha {alpha} moved {d} > {last}");
            last = d;
        }
    }
}

#[test]
fn params_set_alpha_and_per_shape_bounds() {
    let rig = rig();
    let p =
        Params::new().with("alpha", ParamValue::Number(0.5)).with("bounds", ParamValue::Text("jawOpen=0..0.25, mouthSmile_L=-1..2".into()));
    let o = DmbOptions::from_params(&rig, &p).unwrap();
    let (lo, hi) = o.bounds.clone().unwrap();
    let k = rig.shape_index("jawOpen").unwrap();
    assert_eq!((lo[k], hi[k]), (0.0, 0.25));
    let s = rig.shape_index("mouthSmile_L").unwrap();
    assert_eq!((lo[s], hi[s]), (-1.0, 2.0));
    // A wide-open jaw stroke stops at the jaw's bound.
    let lm = all_landmarks(&rig);
    let mut w = vec![0.0; rig.shapes.len()];
    w[k] = 1.0;
    let sol = Dmb::new(&rig, &lm, o).unwrap().solve(&targets(&rig, &lm, &w), None).unwrap();
    assert!((sol.weights[k] - 0.25).abs() < 1e-12);

    let bad = |p: Params| DmbOptions::from_params(&rig, &p).unwrap_err().to_string();
    assert!(bad(Params::new().with("aplha", ParamValue::Number(1.0))).contains("unknown parameter `aplha`"));
    assert!(bad(Params::new().with("alpha", ParamValue::Number(-1.0))).contains("`alpha` is -1"));
    assert!(bad(Params::new().with("bounds", ParamValue::Text("jawOpen=1".into()))).contains("not `shape=lower..upper`"));
    assert!(bad(Params::new().with("bounds", ParamValue::Text("jaw=0..1".into()))).contains("unknown shape `jaw`"));
    assert!(bad(Params::new().with("bounds", ParamValue::Text("jawOpen=1..0".into()))).contains("lower <= upper"));
}

#[test]
fn bad_input_is_rejected() {
    let rig = rig();
    let o = DmbOptions::default_for(&rig);
    let e = |r: sketchface_core::Result<Dmb>| r.unwrap_err().to_string();
    assert!(e(Dmb::new(&rig, &[], o.clone())).contains("no landmark"));
    assert!(e(Dmb::new(&rig, &[1, 99_999], o.clone())).contains("landmark vertex 99999 (entry 1) is out of range"));
    assert!(e(Dmb::new(&rig, &[4, 4], o.clone())).contains("constrained twice"));
    assert!(e(Dmb::new(&rig, &[4], DmbOptions { alpha: 0.0, bounds: None, sparsity: 0.0 })).contains("undetermined"));
    let dmb = Dmb::new(&rig, &[4, 5], o).unwrap();
    let nan = Vec3::new(f64::NAN, 0.0, 0.0);
    assert!(dmb.solve(&[Vec3::zeros(), nan], None).unwrap_err().to_string().contains("vertex 5 is not finite"));
    assert!(dmb.solve(&[Vec3::zeros()], None).unwrap_err().to_string().contains("1 targets for 2 landmarks"));
}

#[test]
fn the_deformer_returns_the_blended_mesh_and_its_weights() {
    let rig = Arc::new(rig());
    let lm = all_landmarks(&rig);
    let truth = pseudo_random(rig.shapes.len(), 0.2, 0.8, 11);
    let t = targets(&rig, &lm, &truth);
    // The paper's prior: exact recovery of a dense pose.
    let params = Params::new().with("alpha", ParamValue::Number(1e-10)).with("prior", ParamValue::Text("plain".into()));
    let prepared = DmbDeformer.prepare(&DeformSetup { rig: &rig, constrained: &lm, roi: None, params: &params }).unwrap();
    let out = prepared.solve(&rig.neutral.positions, &t, None).unwrap();
    let w = out.weights.unwrap();
    let expect = rig.evaluate(&truth);
    let worst = out.positions.iter().zip(&expect).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
    assert!(worst < 1e-6, "{worst}");
    assert_eq!(w.len(), rig.shapes.len());
}

/// A shape that is a blend of two others (`both` = `left` + `right`): with
/// the animator prior, a stroke both explain is fitted with the basic two.
#[test]
fn the_prior_prefers_basic_shapes_to_their_blend() {
    use sketchface_core::{Mesh, Shape, Topology};
    let t = Arc::new(Topology::from_triangles("t", 4, &[[0, 1, 2], [0, 2, 3]]).unwrap());
    let p = vec![Vec3::zeros(), Vec3::x(), Vec3::new(1.0, 1.0, 0.0), Vec3::y()];
    let m = Mesh::new("t", p, t).unwrap();
    let left = Shape::from_sparse("left", vec![0], vec![[0.0, 0.0, 1.0]]).unwrap();
    let right = Shape::from_sparse("right", vec![1], vec![[0.0, 0.0, 1.0]]).unwrap();
    let both = Shape::from_sparse("both", vec![0, 1], vec![[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]).unwrap();
    let rig = Rig::new("t", m, vec![left, right, both], Default::default(), Default::default()).unwrap();
    assert_eq!(rig.exact_blends().iter().map(|b| b.shape).collect::<Vec<_>>(), [2]);
    let lm = [0, 1, 2, 3];
    let t = targets(&rig, &lm, &[1.0, 1.0, 0.0]);
    let o = DmbOptions { alpha: 0.01, bounds: Some((vec![0.0; 3], vec![1.0; 3])), sparsity: 0.2 };
    let w = Dmb::new(&rig, &lm, o).unwrap().solve(&t, None).unwrap().weights;
    // The basic two carry it (shrunk alike by the prior's cost of motion).
    assert!(w[2] < 1e-9 && w[0] > 0.5 && (w[0] - w[1]).abs() < 1e-9, "{w:?}");
}
