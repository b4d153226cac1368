//! Depth of the lifted strokes on ICT-FaceKit: with the true 2D
//! correspondence of a known expression, how close does F1 get to the
//! expression when the targets' depth comes from (a) the truth, (b) lifting
//! onto the neutral face (the paper), (c) re-lifting onto the F1 result, (d)
//! each landmark held to its camera ray (the solver decides depth)?

mod support;

use sketchface::core::progress::NoProgress;
use sketchface::core::{Camera, Rig, RigReadOptions, Vec2, Vec3};
use sketchface::lift::{Surface, fallback_plane, lift};
use sketchface_deform_dmb::{Dmb, DmbOptions};

fn face_error(rig: &Rig, w: &[f64], truth: &[Vec3]) -> f64 {
    let p = rig.evaluate(w);
    (0..9409).map(|v| (p[v] - truth[v]).norm()).sum::<f64>() / 9409.0
}

#[test]
fn lifting_depth_choices_measured_on_known_expressions() {
    let Some(dir) = support::ict_dir() else { return };
    let opts = RigReadOptions { neutral: Some("generic_neutral_mesh.obj".into()), ..Default::default() };
    let rig = sketchface::load_rig(&sketchface::App::default().registry().clone(), dir.to_str().unwrap(), &opts, &NoProgress).unwrap();
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("vertex_indices.json")).unwrap()).unwrap();
    let lm: Vec<u32> = json["idx_to_landmark_verts"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u32).collect();
    // Brows, eyes and lips (not the jaw line or nose).
    let landmarks: Vec<u32> = lm[17..22].iter().chain(&lm[22..27]).chain(&lm[36..68]).copied().collect();
    let cam = Camera::ict_framing();
    let skin: Vec<u32> = (0..9409).collect();
    let tris = rig.neutral.topology.triangles();
    let neutral_surface = Surface::new(&rig.neutral.positions, tris, Some(&skin)).unwrap();
    let expressions: Vec<Vec<(&str, f64)>> = vec![
        vec![("mouthSmile_L", 0.8), ("mouthSmile_R", 0.8), ("cheekSquint_L", 0.3), ("cheekSquint_R", 0.3)],
        vec![("jawOpen", 0.5), ("browInnerUp_L", 0.6), ("browInnerUp_R", 0.6), ("eyeWide_L", 0.4), ("eyeWide_R", 0.4)],
        vec![("mouthPucker", 0.7), ("browDown_L", 0.5), ("browDown_R", 0.5)],
    ];
    let mut rows = Vec::new();
    for expr in &expressions {
        let mut w = vec![0.0; rig.shapes.len()];
        for &(n, x) in expr {
            w[rig.shape_index(n).unwrap()] = x;
        }
        let truth = rig.evaluate(&w);
        let true_targets: Vec<Vec3> = landmarks.iter().map(|&v| truth[v as usize]).collect();
        let pixels: Vec<Vec2> = true_targets.iter().map(|p| cam.project(p).0).collect();
        // Lifting onto the posed face lands on the true surface points.
        let posed_surface = Surface::new(&truth, tris, Some(&skin)).unwrap();
        let on_posed = lift("all", &posed_surface, &cam, &pixels, false, None).unwrap();
        let hits = on_posed.hit.iter().filter(|&&h| h).count();
        assert!(hits as f64 >= 0.9 * pixels.len() as f64, "{hits} of {} hit", pixels.len());
        let skin_tris: Vec<[u32; 3]> = tris.iter().filter(|t| t.iter().all(|&v| v < 9409)).copied().collect();
        let mut folds = 0;
        for (k, (l, t)) in on_posed.points.iter().zip(&true_targets).enumerate() {
            if on_posed.hit[k] && (l - t).norm() >= 1e-4 {
                // Not the landmark: then a nearer fold of the posed skin.
                folds += 1;
                assert!((l - cam.eye).norm() < (t - cam.eye).norm(), "landmark {k}: {l:?} behind {t:?}");
                assert!(sketchface::geometry::testing::on_triangles(l, &truth, &skin_tris, 1e-5), "landmark {k}: {l:?} is not on the skin");
            }
        }
        assert!(folds * 10 <= pixels.len(), "{folds} of {} landmarks landed on a nearer fold", pixels.len());
        let dmb = Dmb::new(&rig, &landmarks, DmbOptions::default_for(&rig)).unwrap();
        let solve = |t: &[Vec3]| dmb.solve(t, None).unwrap().weights;
        // (a) the truth.
        let e_true = face_error(&rig, &solve(&true_targets), &truth);
        // (b) lifting onto the neutral.
        let neutral_lm: Vec<Vec3> = landmarks.iter().map(|&v| rig.neutral.positions[v as usize]).collect();
        let plane = Some(fallback_plane(&cam, &neutral_lm));
        let lifted = lift("all", &neutral_surface, &cam, &pixels, false, plane).unwrap();
        let mut wb = solve(&lifted.points);
        let e_neutral = face_error(&rig, &wb, &truth);
        // (c) re-lift onto the F1 result, three times.
        for _ in 0..3 {
            let posed = rig.evaluate(&wb);
            let surface = Surface::new(&posed, tris, Some(&skin)).unwrap();
            let cur: Vec<Vec3> = landmarks.iter().map(|&v| posed[v as usize]).collect();
            let l = lift("all", &surface, &cam, &pixels, false, Some(fallback_plane(&cam, &cur))).unwrap();
            wb = solve(&l.points);
        }
        let e_relift = face_error(&rig, &wb, &truth);
        // (d) rays.
        let dirs: Vec<Vec3> = pixels.iter().map(|p| cam.ray(p).direction).collect();
        let origins = vec![cam.eye; landmarks.len()];
        let rays = Dmb::with_rays(&rig, &landmarks, &origins, &dirs, DmbOptions::default_for(&rig)).unwrap();
        let wr = rays.solve(&vec![Vec3::zeros(); landmarks.len()], None).unwrap().weights;
        let e_rays = face_error(&rig, &wr, &truth);
        eprintln!(
            "expression {:?}: F1 mean face error (cm): truth {e_true:.4}, lifted on neutral {e_neutral:.4}, re-lifted x3 {e_relift:.4}, rays {e_rays:.4}",
            expr.iter().map(|e| e.0).collect::<Vec<_>>()
        );
        rows.push((e_true, e_neutral, e_relift, e_rays));
    }
    let mean = |f: fn(&(f64, f64, f64, f64)) -> f64| rows.iter().map(f).sum::<f64>() / rows.len() as f64;
    let (t, n, r, y) = (mean(|r| r.0), mean(|r| r.1), mean(|r| r.2), mean(|r| r.3));
    eprintln!("mean over expressions: truth {t:.4}, neutral {n:.4}, re-lift {r:.4}, rays {y:.4}");
    assert!(t < 0.02, "with the true targets F1 recovers the expression: {t}");
    // Measured: rays win by far; re-lifting is not reliably better (it made
    // the pucker worse). Rays are the default depth mode.
    assert!(y < n / 3.0 && y < r, "rays {y} vs neutral {n} and re-lift {r}");
}
