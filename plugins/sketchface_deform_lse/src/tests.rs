use std::sync::Arc;

use nalgebra::Rotation3;
use sketchface_core::{Topology, Vec3};

use super::*;

use sketchface_geometry::testing::bumpy_grid;

fn boundary(n: usize) -> Vec<u32> {
    (0..n * n).filter(|&k| k / n == 0 || k / n == n - 1 || k % n == 0 || k % n == n - 1).map(|k| k as u32).collect()
}

#[test]
fn targets_at_the_current_positions_return_the_input() {
    let (t, p) = bumpy_grid(15);
    let c: Vec<u32> = vec![0, 7, 100, 224];
    let lse = Lse::new(&t, &p, &c, None, &LseOptions::default()).unwrap();
    // Start from a different input (a B_tmp): it must come back unchanged.
    let input: Vec<Vec3> = p.iter().map(|q| q + Vec3::new(0.0, 0.0, 0.1 * q.x * q.y)).collect();
    let targets: Vec<Vec3> = c.iter().map(|&v| input[v as usize]).collect();
    let out = lse.solve(&input, &targets).unwrap();
    let worst = out.iter().zip(&input).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
    assert!(worst < 1e-9, "{worst}");
}

#[test]
fn translating_every_constraint_translates_the_mesh_and_constraints_are_exact() {
    let (t, p) = bumpy_grid(15);
    let mut c = boundary(15);
    c.extend([50u32, 111]);
    let shift = Vec3::new(0.3, -0.2, 0.5);
    let lse = Lse::new(&t, &p, &c, None, &LseOptions { regularization: 0.0, ..Default::default() }).unwrap();
    let targets: Vec<Vec3> = c.iter().map(|&v| p[v as usize] + shift).collect();
    let out = lse.solve(&p, &targets).unwrap();
    let worst = out.iter().zip(&p).map(|(a, b)| (a - b - shift).norm()).fold(0.0, f64::max);
    // Exact in exact arithmetic; the unregularised system is ill-conditioned
    // (its near-null modes are what `regularization` removes), so 1e-6.
    assert!(worst < 1e-6, "{worst}");
    // With a moved subset the constraints still land exactly.
    let mut moved = targets.clone();
    moved[1] += Vec3::new(0.0, 0.0, 0.4);
    let out = lse.solve(&p, &moved).unwrap();
    for (k, &v) in c.iter().enumerate() {
        assert!((out[v as usize] - moved[k]).norm() < 1e-9);
    }
}

/// Relative edge-length change and detail error of a deformed grid against
/// the rigidly rotated original.
fn rotation_errors(t: &Topology, p: &[Vec3], out: &[Vec3], rot: &Rotation3<f64>) -> (f64, f64) {
    let mut edge = 0.0;
    let mut count = 0.0;
    for f in t.faces() {
        for k in 0..f.len() {
            let (a, b) = (f[k] as usize, f[(k + 1) % f.len()] as usize);
            let l0 = (p[a] - p[b]).norm();
            edge += ((out[a] - out[b]).norm() - l0).abs() / l0;
            count += 1.0;
        }
    }
    let detail = out.iter().zip(p).map(|(o, q)| (o - rot * q).norm()).sum::<f64>() / p.len() as f64;
    (edge / count, detail)
}

#[test]
fn under_a_45_degree_rotation_lse_keeps_detail_far_better_than_plain_laplacian_editing() {
    let n = 21;
    let (t, p) = bumpy_grid(n);
    let c = boundary(n);
    let rot = Rotation3::from_axis_angle(&Vec3::y_axis(), 45f64.to_radians());
    let targets: Vec<Vec3> = c.iter().map(|&v| rot * p[v as usize]).collect();
    let run = |transforms: bool, refine: usize| {
        let lse = Lse::new(&t, &p, &c, None, &LseOptions { transforms, regularization: 0.0, refine, ..Default::default() }).unwrap();
        let out = lse.solve(&p, &targets).unwrap();
        rotation_errors(&t, &p, &out, &rot)
    };
    let (edge_lin, detail_lin) = run(true, 0);
    let (edge_lse, detail_lse) = run(true, 1);
    let (edge_plain, detail_plain) = run(false, 0);
    eprintln!(
        "45 degrees: edge change / detail error: plain {edge_plain:.4} / {detail_plain:.4}, linearised {edge_lin:.4} / {detail_lin:.4}, refined {edge_lse:.4} / {detail_lse:.4}"
    );
    assert!(detail_lin < detail_plain && edge_lin < edge_plain);
    assert!(detail_lse * 4.0 < detail_plain, "detail: LSE {detail_lse} vs plain {detail_plain}");
    assert!(edge_lse * 2.0 < edge_plain, "edges: LSE {edge_lse} vs plain {edge_plain}");
}

#[test]
fn the_builtin_mouth_moves_locally_and_lands_exactly() {
    let rig = Arc::new(sketchface_rig_builtin::builtin_rig().unwrap());
    let mouth = rig.landmarks["mouth"].vertices.clone();
    let roi = rig.groups["face"].clone();
    let params = sketchface_core::Params::new();
    let prepared =
        LseDeformer.prepare(&sketchface_core::DeformSetup { rig: &rig, constrained: &mouth, roi: Some(&roi), params: &params }).unwrap();
    let p = &rig.neutral.positions;
    let targets: Vec<Vec3> = mouth.iter().map(|&v| p[v as usize] + Vec3::new(0.0, 0.25 * p[v as usize].x.abs(), 0.0)).collect();
    let out = prepared.solve(p, &targets, None).unwrap().positions;
    let largest = mouth.iter().zip(&targets).map(|(&v, t)| (t - p[v as usize]).norm()).fold(0.0, f64::max);
    for (k, &v) in mouth.iter().enumerate() {
        assert!((out[v as usize] - targets[k]).norm() < 1e-9, "constraint {v}");
    }
    let worst = out.iter().zip(p).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
    assert!(worst <= 2.0 * largest, "ballooning: {worst} vs {largest}");
    let eye = rig.landmarks["eye_l"].vertices[0] as usize;
    assert!((out[eye] - p[eye]).norm() < 0.05 * largest, "far vertices barely move");
    // A preview is the linearised solve (no refinement pass): what a job
    // with `refine: 0` gets, its landmarks as exact.
    let preview = prepared.solve_preview(p, &targets, None).unwrap().positions;
    let linear = sketchface_core::Params::new().with("refine", sketchface_core::ParamValue::Number(0.0));
    let linear =
        LseDeformer.prepare(&sketchface_core::DeformSetup { rig: &rig, constrained: &mouth, roi: Some(&roi), params: &linear }).unwrap();
    let linear = linear.solve(p, &targets, None).unwrap().positions;
    let apart = |a: &[Vec3], b: &[Vec3]| a.iter().zip(b).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max);
    assert!(apart(&preview, &linear) < 1e-12, "{}", apart(&preview, &linear));
    for (k, &v) in mouth.iter().enumerate() {
        assert!((preview[v as usize] - targets[k]).norm() < 1e-9, "preview constraint {v}");
    }
    let d = apart(&preview, &out);
    assert!(d > 0.0 && d < 0.25 * largest, "the refinement pass moves {d} against {largest}");
}

#[test]
fn bad_setups_are_explained() {
    let (t, p) = bumpy_grid(6);
    let o = LseOptions::default();
    let exact = LseOptions { regularization: 0.0, ..LseOptions::default() };
    let e = |c: &[u32], roi: Option<&[u32]>| Lse::new(&t, &p, c, roi, &exact).err().unwrap().to_string();
    assert!(e(&[99], None).contains("constrained vertex 99 (entry 0) is out of range"));
    assert!(e(&[1, 1], None).contains("constrained twice"));
    assert!(e(&[1], Some(&[])).contains("region of interest is empty"));
    assert!(e(&[], None).contains("singular"));
    let lse = Lse::new(&t, &p, &[0, 35], None, &o).unwrap();
    let nan = Vec3::new(0.0, f64::INFINITY, 0.0);
    assert!(lse.solve(&p, &[Vec3::zeros(), nan]).unwrap_err().to_string().contains("vertex 35 is not finite"));
    assert!(lse.solve(&p, &[Vec3::zeros()]).unwrap_err().to_string().contains("1 targets for 2"));
    let bad = sketchface_core::Params::new().with("laplacian", sketchface_core::ParamValue::Text("mean".into()));
    assert!(LseOptions::from_params(&bad).unwrap_err().to_string().contains("`laplacian` is `mean`"));
    let solver =
        |v: &str| LseOptions::from_params(&sketchface_core::Params::new().with("solver", sketchface_core::ParamValue::Text(v.into())));
    assert_eq!(solver("iterative").unwrap().solver, SystemSolver::Iterative);
    assert_eq!(solver("direct").unwrap().solver, SystemSolver::Direct);
    assert_eq!(LseOptions::from_params(&sketchface_core::Params::new()).unwrap().solver, SystemSolver::Auto);
    assert!(solver("cg").unwrap_err().to_string().contains("`solver` is `cg`"));
    // Non-manifold: three faces on one edge.
    let nm = Topology::from_triangles("nm", 5, &[[0, 1, 2], [1, 0, 3], [0, 1, 4]]).unwrap();
    let q = vec![Vec3::zeros(), Vec3::x(), Vec3::y(), -Vec3::y(), Vec3::z()];
    let err = Lse::new(&nm, &q, &[0, 1], None, &o).err().unwrap().to_string();
    assert!(err.contains("non-manifold") && err.contains("edge 0-1"), "{err}");
}

#[test]
fn cutting_the_system_to_its_reach_and_single_precision_change_the_answer_by_little() {
    // A 41 x 41 grid of unit spacing: the correction of a falloff of 1
    // fades long before the far side, 40 away.
    let (t, p) = bumpy_grid(41);
    let c: Vec<u32> = vec![20 * 41 + 20, 20 * 41 + 21, 21 * 41 + 20];
    let targets: Vec<Vec3> = c.iter().map(|&v| p[v as usize] + Vec3::new(0.1, -0.2, 0.3)).collect();
    let spacing = (p[1] - p[0]).norm();
    let whole = LseOptions { falloff: 2.0 * spacing, reach: 0.0, refine: 1, ..Default::default() };
    let reference_out = Lse::new(&t, &p, &c, None, &whole).unwrap().solve(&p, &targets).unwrap();
    let largest = reference_out.iter().zip(&p).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
    assert!(largest > 0.3, "{largest}");
    for precision in [Precision::F64, Precision::Auto] {
        let cut = Lse::new(&t, &p, &c, None, &LseOptions { reach: DEFAULT_REACH, precision, ..whole.clone() }).unwrap();
        // Only what lies within 8 falloffs (16 spacings) of a constraint is solved for.
        let free = cut.partition().free.len();
        assert!(free < 33 * 33 && free > 25 * 25, "{free} free");
        let out = cut.solve(&p, &targets).unwrap();
        let diff = out.iter().zip(&reference_out).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        // Cut: 1.2e-5 of the largest move on this coarse grid (falloff two
        // spacings; 2e-6 on ICT); a regulariser scaled on the cut system
        // instead of the whole ROI was off by 5e-4. In single precision,
        // the probe's tolerance.
        let bound = if precision == Precision::F64 { 1e-4 } else { sketchface_geometry::spd::AUTO_TOLERANCE };
        assert_eq!(cut.is_single(), precision == Precision::Auto);
        assert!(diff < bound * largest, "{precision:?}: {diff} against a largest move of {largest}");
        for (k, &v) in c.iter().enumerate() {
            assert!((out[v as usize] - targets[k]).norm() < 1e-12);
        }
    }
}

/// Folded triangles and the largest relative edge change of `out` against `input`.
fn folds_and_stretch(rig: &sketchface_core::Rig, input: &[Vec3], out: &[Vec3], roi: &[u32]) -> (usize, f64) {
    let inside: std::collections::HashSet<u32> = roi.iter().copied().collect();
    let mut folds = 0;
    let mut stretch = 0.0f64;
    for t in rig.neutral.topology.triangles().iter().filter(|t| t.iter().all(|v| inside.contains(v))) {
        let n = |p: &[Vec3]| (p[t[1] as usize] - p[t[0] as usize]).cross(&(p[t[2] as usize] - p[t[0] as usize]));
        folds += usize::from(n(input).dot(&n(out)) < 0.0);
        for k in 0..3 {
            let (a, b) = (t[k] as usize, t[(k + 1) % 3] as usize);
            let l0 = (input[a] - input[b]).norm();
            stretch = stretch.max(((out[a] - out[b]).norm() - l0).abs() / l0);
        }
    }
    (folds, stretch)
}

/// The built-in rig with every region's landmarks constrained (brow_l's
/// last), its face group the ROI, and F2 prepared with `spread`.
struct Spread {
    rig: Arc<sketchface_core::Rig>,
    constrained: Vec<u32>,
    brow: Vec<u32>,
    roi: Vec<u32>,
}

impl Spread {
    fn new() -> Self {
        let rig = Arc::new(sketchface_rig_builtin::builtin_rig().unwrap());
        let mut constrained = Vec::new();
        for name in ["mouth", "eye_l", "eye_r", "brow_r"] {
            constrained.extend(&rig.landmarks[name].vertices);
        }
        let brow = rig.landmarks["brow_l"].vertices.clone();
        constrained.extend(&brow);
        let roi = rig.groups["face"].clone();
        Self { rig, constrained, brow, roi }
    }

    fn prepare(&self, spread: f64) -> Box<dyn sketchface_core::PreparedDeform> {
        let params = sketchface_core::Params::new().with("spread", sketchface_core::ParamValue::Number(spread));
        let setup = sketchface_core::DeformSetup { rig: &self.rig, constrained: &self.constrained, roi: Some(&self.roi), params: &params };
        LseDeformer.prepare(&setup).unwrap()
    }

    /// brow_l raised by one and a half length scales past F1, the rest by
    /// a hundredth.
    fn brow_raised(&self) -> Vec<Vec3> {
        let (p, l) = (&self.rig.neutral.positions, self.rig.length_scale());
        self.constrained
            .iter()
            .map(|&v| p[v as usize] + Vec3::new(0.0, if self.brow.contains(&v) { 1.5 * l } else { 0.01 * l }, 0.0))
            .collect()
    }
}

#[test]
fn reach_follows_the_correction_small_ones_stay_local_large_ones_spread() {
    let setup = Spread::new();
    let Spread { rig, constrained, roi, .. } = &setup;
    let p = &rig.neutral.positions;
    let (adaptive, fixed) = (setup.prepare(DEFAULT_SPREAD), setup.prepare(0.0));
    let l = rig.length_scale();
    // A small correction (a tenth of the falloff) is the base system's: the same answer.
    let small: Vec<Vec3> = constrained.iter().map(|&v| p[v as usize] + Vec3::new(0.0, 0.01 * l, 0.0)).collect();
    let (a, f) = (adaptive.solve(p, &small, None).unwrap().positions, fixed.solve(p, &small, None).unwrap().positions);
    assert!(a.iter().zip(&f).all(|(x, y)| x == y), "a small correction must not change the system");
    // One brow raised by one and a half length scales past F1 (the eyes,
    // the mouth and the other brow held): the brow's correction spreads
    // (no fold where a fixed falloff folds 33, a fifth of the stretch), and
    // every constraint lands exactly.
    let big = setup.brow_raised();
    let (a, f) = (adaptive.solve(p, &big, None).unwrap().positions, fixed.solve(p, &big, None).unwrap().positions);
    for (k, &v) in constrained.iter().enumerate() {
        assert!((a[v as usize] - big[k]).norm() < 1e-9 * l, "constraint {v}");
    }
    let ((fa, sa), (ff, sf)) = (folds_and_stretch(rig, p, &a, roi), folds_and_stretch(rig, p, &f, roi));
    eprintln!(
        "brow raised 1.5 length scales: spread {DEFAULT_SPREAD}: {fa} folds, stretch {sa:.2}; fixed falloff: {ff} folds, stretch {sf:.2}"
    );
    assert!(fa == 0 && ff > 10 && sa * 3.0 < sf, "spread: {fa} folds, stretch {sa}; fixed: {ff} folds, stretch {sf}");
    let eye = rig.landmarks["eye_r"].vertices[0] as usize;
    assert!((a[eye] - p[eye]).norm() < 0.05 * 3.0 * l, "the other side's eye barely moves");
    // Solving again reuses the system it prepared.
    let again = adaptive.solve(p, &big, None).unwrap().positions;
    assert!(again.iter().zip(&a).all(|(x, y)| x == y));
    // A non-finite target is refused as without `spread`.
    let mut bad = big.clone();
    bad[3] = Vec3::new(f64::INFINITY, 0.0, 0.0);
    let e = adaptive.solve(p, &bad, None).unwrap_err().to_string();
    assert!(e.contains("is not finite"), "{e}");
}

#[test]
fn a_preview_never_waits_for_a_wide_system_and_takes_it_once_prepared() {
    let setup = Spread::new();
    let Spread { rig, constrained, roi, .. } = &setup;
    let p = &rig.neutral.positions;
    let (adaptive, fixed) = (setup.prepare(DEFAULT_SPREAD), setup.prepare(0.0));
    let l = rig.length_scale();
    let big = setup.brow_raised();
    let exact = |out: &[Vec3]| constrained.iter().enumerate().all(|(k, &v)| (out[v as usize] - big[k]).norm() < 1e-9 * l);
    // Nothing wide is prepared yet: the first preview is the base system's
    // (bit for bit), the landmarks exact all the same.
    let base = fixed.solve_preview(p, &big, None).unwrap().positions;
    let first = adaptive.solve_preview(p, &big, None).unwrap().positions;
    assert!(first == base && exact(&first));
    // The wide system is prepared meanwhile; a later preview takes it.
    let end = std::time::Instant::now() + std::time::Duration::from_secs(300);
    let wide = loop {
        let now = adaptive.solve_preview(p, &big, None).unwrap().positions;
        if now != base {
            break now;
        }
        assert!(std::time::Instant::now() < end, "the wide system was never prepared");
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    assert!(exact(&wide));
    let ((fw, sw), (fb, sb)) = (folds_and_stretch(rig, p, &wide, roi), folds_and_stretch(rig, p, &base, roi));
    assert!(fw < fb && sw < sb, "wide: {fw} folds, stretch {sw}; base: {fb} folds, stretch {sb}");
    // And the full solve, which waits for it, finds it kept: its answer is
    // the same as a fresh deformer's.
    let full = adaptive.solve(p, &big, None).unwrap().positions;
    assert_eq!(full, setup.prepare(DEFAULT_SPREAD).solve(p, &big, None).unwrap().positions);
}

#[test]
fn the_iterative_solve_agrees_with_the_factor_and_starts_from_its_last_answer() {
    // A 41 x 41 bumpy grid, corrections near its middle: each setting of
    // the method (transforms or not, refinement passes, falloff) solved by
    // the factor and by conjugate gradients.
    let (t, p) = bumpy_grid(41);
    let c: Vec<u32> = vec![20 * 41 + 20, 20 * 41 + 21, 21 * 41 + 20, 10 * 41 + 30, 30 * 41 + 8];
    let spacing = (p[1] - p[0]).norm();
    let input: Vec<Vec3> = p.iter().map(|q| q + Vec3::new(0.0, 0.0, 0.05 * (q.x * 0.3).sin())).collect();
    let moves = [
        Vec3::new(0.4, -0.3, 0.6),
        Vec3::new(-0.2, 0.5, 0.1),
        Vec3::new(0.0, 0.2, -0.5),
        Vec3::new(0.3, 0.0, 0.2),
        Vec3::new(0.1, 0.1, 0.1),
    ];
    let targets: Vec<Vec3> = c.iter().zip(&moves).map(|(&v, m)| input[v as usize] + m * spacing).collect();
    for (transforms, refine, falloff) in [(true, 1, 3.0), (true, 0, 0.0), (false, 0, 3.0)] {
        let options = LseOptions { transforms, refine, falloff: falloff * spacing, precision: Precision::F64, ..Default::default() };
        let direct = Lse::new(&t, &p, &c, None, &LseOptions { solver: SystemSolver::Direct, ..options.clone() }).unwrap();
        let iterative = Lse::new(&t, &p, &c, None, &LseOptions { solver: SystemSolver::Iterative, ..options.clone() }).unwrap();
        assert!(!direct.is_iterative() && iterative.is_iterative());
        // The grid is far below the automatic switch.
        assert!(!Lse::new(&t, &p, &c, None, &options).unwrap().is_iterative());
        let want = direct.solve(&input, &targets).unwrap();
        let got = iterative.solve(&input, &targets).unwrap();
        let largest = want.iter().zip(&input).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        let diff = want.iter().zip(&got).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        assert!(largest > 0.2 * spacing, "{largest}");
        // The residual 1e-6 of the right-hand side's: the answer within
        // 1e-5 of the largest move with a falloff; without one (only the
        // 1e-4 regulariser: the worst-conditioned system) 2.3e-5.
        let bound = if falloff > 0.0 { 1e-5 } else { 1e-4 };
        assert!(diff < bound * largest, "transforms {transforms}, refine {refine}: {diff} against {largest}");
        for (k, &v) in c.iter().enumerate() {
            assert_eq!(got[v as usize], targets[k]);
        }
        // Started again from its own answer it keeps it; from a moved target
        // it still agrees with the factor.
        let again = iterative.solve(&input, &targets).unwrap();
        assert!(again.iter().zip(&got).all(|(a, b)| (a - b).norm() < 1e-6 * largest));
        let mut moved = targets.clone();
        moved[0] += Vec3::new(0.0, 0.3, 0.0) * spacing;
        let want = direct.solve(&input, &moved).unwrap();
        let got = iterative.solve(&input, &moved).unwrap();
        let diff = want.iter().zip(&got).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        assert!(diff < bound * largest, "moved: {diff} against {largest}");
        // The second solve started the factor on another thread: once it is
        // there, solves use it (the direct answer, to rounding).
        let start = std::time::Instant::now();
        while !iterative.is_factored() {
            assert!(start.elapsed().as_secs() < 60, "the factor never came");
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        let factored = iterative.solve(&input, &moved).unwrap();
        assert!(factored.iter().zip(&want).all(|(a, b)| (a - b).norm() < 1e-9 * largest));
    }
}

/// A flat strip: columns at `xs`, `rows + 1` rows over y in [0, 1], each
/// quad split in two.
fn strip(xs: &[f64], rows: usize) -> (Topology, Vec<Vec3>) {
    let r = rows + 1;
    let p: Vec<Vec3> = xs.iter().flat_map(|&x| (0..r).map(move |j| Vec3::new(x, j as f64 / rows as f64, 0.0))).collect();
    let mut tris = Vec::new();
    for i in 0..xs.len() - 1 {
        for j in 0..rows {
            let (a, b, c, d) = (i * r + j, (i + 1) * r + j, (i + 1) * r + j + 1, i * r + j + 1);
            tris.push([a as u32, b as u32, c as u32]);
            tris.push([a as u32, c as u32, d as u32]);
        }
    }
    (Topology::from_triangles("strip", p.len(), &tris).unwrap(), p)
}

#[test]
fn area_weights_make_the_answer_independent_of_the_mesh_density() {
    // The same strip, x in [0, 4], meshed evenly (spacing 0.25) and with
    // its left half at twice the density; its left end held, its right end
    // lifted by 1. The lift along the middle row at x = 1, 2, 3 should not
    // depend on how the strip is meshed.
    let rows = 4;
    let even: Vec<f64> = (0..=16).map(|k| f64::from(k) * 0.25).collect();
    let dense: Vec<f64> = (0..=16).map(|k| f64::from(k) * 0.125).chain((9..=16).map(|k| f64::from(k) * 0.25)).collect();
    let profile = |xs: &[f64], area_weights: bool| -> Vec<f64> {
        let (t, p) = strip(xs, rows);
        let r = rows + 1;
        let last = xs.len() - 1;
        let c: Vec<u32> = (0..r).map(|j| j as u32).chain((0..r).map(|j| (last * r + j) as u32)).collect();
        let targets: Vec<Vec3> =
            c.iter().map(|&v| p[v as usize] + if v as usize >= last * r { Vec3::z() } else { Vec3::zeros() }).collect();
        let options = LseOptions { area_weights, regularization: 1e-6, precision: Precision::F64, ..Default::default() };
        let out = Lse::new(&t, &p, &c, None, &options).unwrap().solve(&p, &targets).unwrap();
        for (k, &v) in c.iter().enumerate() {
            assert!((out[v as usize] - targets[k]).norm() < 1e-9, "constraint {v} missed");
        }
        [1.0, 2.0, 3.0]
            .iter()
            .map(|&x| {
                let i = xs.iter().position(|&c| (c - x).abs() < 1e-12).unwrap();
                out[i * r + rows / 2].z
            })
            .collect()
    };
    let reference = profile(&even, false);
    let gap = |a: &[f64]| a.iter().zip(&reference).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let (plain, weighted) = (gap(&profile(&dense, false)), gap(&profile(&dense, true)));
    println!("against the even mesh: unweighted {plain:.4}, area weights {weighted:.4} (reference {reference:?})");
    // Measured: 0.0296 unweighted, 0.0195 with the weights (what is left
    // comes from the strip's ends, whose vertices have a half or a quarter
    // of the inner ones' area on either mesh).
    assert!(weighted < 0.75 * plain, "unweighted {plain}, area weights {weighted}");
}

#[test]
fn tied_vertices_move_with_their_landmarks() {
    // The built-in mouth, its landmarks raised; with `tie` at 0.9 every
    // neighbour nearer a landmark than 0.9 of the landmark's mean edge is
    // tied to its nearest landmark and moves by exactly that landmark's
    // correction; at 0 none is tied and they lag.
    let rig = Arc::new(sketchface_rig_builtin::builtin_rig().unwrap());
    let mouth = rig.landmarks["mouth"].vertices.clone();
    let roi = rig.groups["face"].clone();
    let p = &rig.neutral.positions;
    let tied = satellites(rig.method_topology(), p, &mouth, Some(&roi), 0.9);
    assert!(tied.len() >= 4, "{} tied", tied.len());
    assert!(satellites(rig.method_topology(), p, &mouth, Some(&roi), 0.0).is_empty());
    let targets: Vec<Vec3> = mouth.iter().map(|&v| p[v as usize] + Vec3::new(0.0, 0.3 * (1.0 + p[v as usize].x), 0.0)).collect();
    let solve = |tie: f64| {
        let params = sketchface_core::Params::new().with("tie", sketchface_core::ParamValue::Number(tie));
        let prepared = LseDeformer
            .prepare(&sketchface_core::DeformSetup { rig: &rig, constrained: &mouth, roi: Some(&roi), params: &params })
            .unwrap();
        prepared.solve(p, &targets, None).unwrap().positions
    };
    let (with, without) = (solve(0.9), solve(0.0));
    let mut lag = 0.0f64;
    for &(s, k) in &tied {
        let want = p[s as usize] + (targets[k] - p[mouth[k] as usize]);
        assert!((with[s as usize] - want).norm() < 1e-9, "tied vertex {s}");
        lag = lag.max((without[s as usize] - want).norm());
    }
    assert!(lag > 1e-3, "untied, they should lag their landmarks: {lag}");
    for (k, &v) in mouth.iter().enumerate() {
        assert!((with[v as usize] - targets[k]).norm() < 1e-9 && (without[v as usize] - targets[k]).norm() < 1e-9);
    }
    // Out-of-range indices are reported by the system, not a panic of the tie.
    let params = sketchface_core::Params::new().with("tie", sketchface_core::ParamValue::Number(0.9));
    for (c, r) in [(vec![mouth[0], 1_000_000], Some(roi.clone())), (mouth.clone(), Some(vec![1_000_000]))] {
        let e = LseDeformer.prepare(&sketchface_core::DeformSetup { rig: &rig, constrained: &c, roi: r.as_deref(), params: &params });
        assert!(e.is_err(), "{c:?} / {r:?}");
    }
    // A wrong count names the landmarks, not the tied vertices.
    let prepared =
        LseDeformer.prepare(&sketchface_core::DeformSetup { rig: &rig, constrained: &mouth, roi: Some(&roi), params: &params }).unwrap();
    let e = prepared.solve(p, &targets[1..], None).unwrap_err().to_string();
    assert!(e.contains(&format!("{} targets for {} constrained", mouth.len() - 1, mouth.len())), "{e}");
}
