//! The solvers on the real rig (ICT-FaceKit): F1 recovers a known
//! expression; F2 on the face area moves the mouth without ballooning.

mod support;

use sketchface::core::testing::pseudo_random;
use std::sync::Arc;

use sketchface::core::progress::NoProgress;
use sketchface::core::{DeformSetup, Params, Rig, RigReadOptions, Vec3};

fn ict() -> Option<(Arc<Rig>, Vec<u32>)> {
    let dir = support::ict_dir()?;
    let opts = RigReadOptions { neutral: Some("generic_neutral_mesh.obj".into()), ..Default::default() };
    let rig = sketchface::load_rig(&sketchface::App::default().registry().clone(), dir.to_str().unwrap(), &opts, &NoProgress).unwrap();
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("vertex_indices.json")).unwrap()).unwrap();
    let landmarks = json["idx_to_landmark_verts"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u32).collect();
    Some((Arc::new(rig), landmarks))
}

#[test]
fn f2_on_the_face_area_moves_the_mouth_without_ballooning() {
    let Some((rig, landmarks)) = ict() else { return };
    let mouth: Vec<u32> = landmarks[48..68].to_vec();
    let roi: Vec<u32> = (0..9409).collect();
    let registry = sketchface::App::default().registry().clone();
    let lse = registry.deformer("deform.lse").unwrap();
    let params = Params::new();
    let t0 = std::time::Instant::now();
    let prepared = lse.prepare(&DeformSetup { rig: &rig, constrained: &mouth, roi: Some(&roi), params: &params }).unwrap();
    eprintln!("ICT LSE prepare (debug build): {:?}", t0.elapsed());
    let p = &rig.neutral.positions;
    for seed in 0..3 {
        let offsets = pseudo_random(3 * mouth.len(), -0.3, 0.3, seed);
        let targets: Vec<Vec3> = mouth
            .iter()
            .enumerate()
            .map(|(k, &v)| p[v as usize] + Vec3::new(offsets[3 * k], offsets[3 * k + 1], offsets[3 * k + 2]))
            .collect();
        let largest = mouth.iter().zip(&targets).map(|(&v, t)| (t - p[v as usize]).norm()).fold(0.0, f64::max);
        let out = prepared.solve(p, &targets, None).unwrap().positions;
        for (k, &v) in mouth.iter().enumerate() {
            assert!((out[v as usize] - targets[k]).norm() < 1e-9, "constraint {v} missed");
        }
        let (worst_v, worst) =
            out.iter().zip(p).map(|(a, b)| (a - b).norm()).enumerate().fold((0, 0.0), |a, (i, d)| if d > a.1 { (i, d) } else { a });
        eprintln!("seed {seed}: largest landmark move {largest:.4} cm, largest vertex move {worst:.4} cm (vertex {worst_v})");
        assert!(worst <= 2.0 * largest, "vertex {worst_v} moved {worst} cm > 2 x {largest}");
        assert!((9409..p.len()).all(|v| out[v] == p[v]), "outside the ROI nothing moves");
    }
}

#[test]
fn f1_recovers_a_known_ict_expression_from_its_landmarks() {
    let Some((rig, landmarks)) = ict() else { return };
    let truth = pseudo_random(rig.shapes.len(), 0.0, 0.6, 5);
    let posed = rig.evaluate(&truth);
    let targets: Vec<Vec3> = landmarks.iter().map(|&v| posed[v as usize]).collect();
    let registry = sketchface::App::default().registry().clone();
    // The paper's prior: a dense expression is not what the animator prior
    // expects (see the sparse test below).
    let params = Params::new()
        .with("alpha", sketchface::core::ParamValue::Number(0.1))
        .with("prior", sketchface::core::ParamValue::Text("plain".into()));
    let prepared = registry
        .deformer("deform.dmb")
        .unwrap()
        .prepare(&DeformSetup { rig: &rig, constrained: &landmarks, roi: None, params: &params })
        .unwrap();
    let out = prepared.solve(&rig.neutral.positions, &targets, None).unwrap();
    let w = out.weights.unwrap();
    assert!(w.iter().all(|&x| (0.0..=1.0).contains(&x)));
    // 68 landmarks cannot pin down 57 shapes exactly, but the landmarks fit.
    let fit = landmarks.iter().zip(&targets).map(|(&v, t)| (out.positions[v as usize] - t).norm()).sum::<f64>() / landmarks.len() as f64;
    eprintln!("ICT F1: mean landmark residual {fit:.4} cm");
    assert!(fit < 0.05, "{fit}");
    // Against the truth: the face (the skin, 0..9409) far nearer the posed
    // face than the neutral is, and the weights nearer the truth than the
    // neutral's zeros (measured: 0.0254 cm against 0.4648; 0.098 against
    // 0.265).
    let face = |p: &[Vec3]| (0..9409).map(|v| (p[v] - posed[v]).norm()).sum::<f64>() / 9409.0;
    let (recovered, neutral) = (face(&out.positions), face(&rig.neutral.positions));
    let werr = |w: &[f64]| w.iter().zip(&truth).map(|(a, b)| (a - b).abs()).sum::<f64>() / truth.len() as f64;
    let (w_recovered, w_neutral) = (werr(&w), werr(&vec![0.0; truth.len()]));
    eprintln!("ICT F1: face error {recovered:.4} cm (neutral {neutral:.4}); weights error {w_recovered:.3} (zeros {w_neutral:.3})");
    assert!(recovered < 0.1 * neutral, "face error {recovered} against the neutral's {neutral}");
    assert!(w_recovered < 0.5 * w_neutral, "weights error {w_recovered} against zeros' {w_neutral}");
}

#[test]
fn an_unanchored_part_is_singular_for_arap_and_stays_put_for_lse() {
    let Some((rig, landmarks)) = ict() else { return };
    let dir = support::ict_dir().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let p = &rig.neutral.positions;
    let targets: std::collections::BTreeMap<String, [f64; 3]> =
        landmarks[48..68].iter().map(|&v| (v.to_string(), [p[v as usize].x, p[v as usize].y - 0.2, p[v as usize].z])).collect();
    let tf = tmp.path().join("mouth.json");
    std::fs::write(&tf, serde_json::json!({ "targets": targets }).to_string()).unwrap();
    let run = |deformer: &str| {
        let out = tmp.path().join(deformer);
        support::sketchface(&[
            "deform",
            dir.to_str().unwrap(),
            "--neutral",
            "generic_neutral_mesh.obj",
            "--targets",
            tf.to_str().unwrap(),
            "--deformer",
            deformer,
            "--out",
            out.to_str().unwrap(),
        ])
    };
    // Whole-head ROI: the eyeballs, teeth and lashes are separate parts with no constraint.
    let arap = run("arap");
    assert!(!arap.status.success());
    let err = String::from_utf8_lossy(&arap.stderr);
    assert!(err.contains("singular") && err.contains("no constrained vertex"), "{err}");
    let lse = run("lse");
    assert!(lse.status.success(), "{}", String::from_utf8_lossy(&lse.stderr));
    let mesh = sketchface_io_obj::read_obj(&tmp.path().join("lse/result.obj")).unwrap().mesh;
    // An eyeball vertex (ICT 21451..23020) stays where the input had it.
    assert!((mesh.positions[22000] - p[22000]).norm() < 1e-4);
}
