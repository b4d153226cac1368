//! Every example job in examples/ runs, its landmarks land on its strokes,
//! and where the strokes were drawn from a known expression (truth.json) the
//! result reproduces it in 3D.

mod support;

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface::core::RigReadOptions;
use sketchface::core::progress::NoProgress;

#[test]
fn every_example_runs_and_meets_its_strokes() {
    let root = support::root().join("examples");
    let mut jobs: Vec<PathBuf> =
        std::fs::read_dir(&root).unwrap().filter_map(|e| e.ok()).map(|e| e.path().join("job.rhai")).filter(|p| p.is_file()).collect();
    jobs.sort();
    assert!(jobs.len() >= 4, "{jobs:?}");
    let ict_present = support::ict_dir().is_some();
    let registry = sketchface::default_registry();
    let mut session = sketchface_pipeline::Session::new(sketchface::default_registry());
    for path in jobs {
        if path.parent().is_some_and(|d| d.ends_with("own-rig")) {
            // Its rig is made by the commands in its README: tests/rig_init.rs runs them.
            continue;
        }
        let mut loaded = sketchface_script::load_job(&path, Arc::new(AtomicBool::new(false))).unwrap();
        if loaded.spec.rig.data && !ict_present {
            continue;
        }
        let mut rigs = |p: &str, n: Option<&str>| {
            let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
            sketchface::load_rig(&registry, p, &opts, &NoProgress).map(Arc::new)
        };
        let job = sketchface_script::build_job(&mut loaded, &registry, &mut rigs).unwrap();
        let r = session.run(&job, &NoProgress).unwrap();
        for (g, reg) in r.regions.iter().zip(&job.regions) {
            let n = reg.chain.vertices.len() as f64;
            assert!(g.result.landmark_sq_px / n < 0.25, "{}: {} {:?}", path.display(), g.name, g.result);
            assert!(
                g.result.landmark_sq_px * 50.0 < g.f1.landmark_sq_px.max(1e-9),
                "{}: {} F1+F2 far below F1 alone",
                path.display(),
                g.name
            );
        }
        let tmp = tempfile::tempdir().unwrap();
        sketchface_pipeline::write_outputs(&job, &r, tmp.path()).unwrap();
        let truth = path.parent().unwrap().join("truth.json");
        if truth.is_file() {
            let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&truth).unwrap()).unwrap();
            let map: std::collections::BTreeMap<String, f64> = serde_json::from_value(v["weights"].clone()).unwrap();
            let expected = job.rig.evaluate(&job.rig.weights_from_map(&map).unwrap());
            let roi = job.roi.clone().unwrap();
            let (mean, max) = sketchface::eval::error_3d(&r.positions, &expected, Some(&roi));
            let (f1_mean, _) = sketchface::eval::error_3d(&r.f1_positions, &expected, Some(&roi));
            let (neutral_mean, _) = sketchface::eval::error_3d(&job.rig.neutral.positions, &expected, Some(&roi));
            eprintln!(
                "{}: mean 3D error over the ROI {mean:.4} cm (max {max:.3}); F1 alone {f1_mean:.4} cm; neutral {neutral_mean:.4} cm",
                path.display()
            );
            if map.values().any(|&w| w > 1.0) {
                // Drawn beyond what the shapes span (weights 1.3-1.8): the
                // face cannot follow in 3D. Measured 0.18-0.40 cm against the
                // neutral's 0.23-0.70; truth-13 ends 9 % farther than its
                // neutral (BENCHMARKS.md). It must not run away.
                assert!(mean < 1.2 * neutral_mean, "{}: {mean} against the neutral's {neutral_mean}", path.display());
            } else {
                // Measured 0.03-0.27 cm (BENCHMARKS.md, issue 11's aim of
                // 0.05 is not met yet); F2 adds at most 15 % to F1's error
                // on these (issue 11 aims at 10 %).
                assert!(mean < 0.3 && mean <= 1.2 * f1_mean + 0.005, "{}: mean 3D error {mean} (F1 alone {f1_mean})", path.display());
            }
        }
    }
}
