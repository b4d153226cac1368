//! The solvers on ICT-FaceKit with about 100 constrained vertices: F1 solve
//! (57 shapes), F2 prepare and solve (ROI = face area, 9,409 vertices, and
//! the whole head, 26,719), ARAP per iteration. Also prints, untimed, how far
//! F2 moves the face for mouth moves of up to 3 mm with and without the
//! regulariser (the nostril ballooning of the issue).
//! `cargo bench -p sketchface --bench solvers`.

use sketchface::core::testing::pseudo_random;
use std::path::PathBuf;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use sketchface::core::progress::NoProgress;
use sketchface::core::{DeformSetup, ParamValue, Params, Rig, RigReadOptions, Vec3};

fn ict() -> Option<(Arc<Rig>, Vec<u32>, PathBuf)> {
    let dir = std::env::var_os("SKETCHFACE_ICT_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ict-facekit"));
    let opts = RigReadOptions { neutral: Some("generic_neutral_mesh.obj".into()), ..Default::default() };
    let rig = sketchface::load_rig(&sketchface::App::default().registry().clone(), dir.to_str()?, &opts, &NoProgress).ok()?;
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("vertex_indices.json")).ok()?).ok()?;
    let lm = json["idx_to_landmark_verts"].as_array()?.iter().filter_map(|v| v.as_u64()).map(|v| v as u32).collect();
    Some((Arc::new(rig), lm, dir))
}

/// The 68 landmarks plus neighbours of the mouth and eye landmarks, 100 in all.
fn hundred(rig: &Rig, landmarks: &[u32]) -> Vec<u32> {
    let (off, nb) = rig.neutral.topology.vertex_neighbors();
    let mut set: Vec<u32> = landmarks.to_vec();
    'outer: for &l in landmarks[36..].iter() {
        for &n in &nb[off[l as usize] as usize..off[l as usize + 1] as usize] {
            if set.len() >= 100 {
                break 'outer;
            }
            if n < 9409 && !set.contains(&n) {
                set.push(n);
            }
        }
    }
    set
}

fn bench(c: &mut Criterion) {
    let Some((rig, landmarks, _)) = ict() else {
        eprintln!("ICT-FaceKit not found: set SKETCHFACE_ICT_DIR");
        return;
    };
    let registry = sketchface::App::default().registry().clone();
    let cons = hundred(&rig, &landmarks);
    eprintln!("{} constrained vertices", cons.len());
    let face: Vec<u32> = (0..9409).collect();
    let truth = pseudo_random(rig.shapes.len(), 0.0, 0.8, 1);
    let posed = rig.evaluate(&truth);
    let targets: Vec<Vec3> = cons.iter().map(|&v| posed[v as usize]).collect();

    // Untimed: ballooning with and without the regulariser.
    let mouth: Vec<u32> = landmarks[48..68].to_vec();
    let p = &rig.neutral.positions;
    for reg in [0.0, 1e-6, 1e-5, 1e-4, 1e-3] {
        for refine in [0.0, 1.0] {
            let params = Params::new().with("regularization", ParamValue::Number(reg)).with("refine", ParamValue::Number(refine));
            let Ok(prepared) = registry.deformer("deform.lse").unwrap().prepare(&DeformSetup {
                rig: &rig,
                constrained: &mouth,
                roi: Some(&face),
                params: &params,
            }) else {
                eprintln!("regularization {reg}: prepare failed");
                continue;
            };
            let mut worst_ratio = 0.0f64;
            for seed in 0..5 {
                let off = pseudo_random(3 * mouth.len(), -0.17, 0.17, 10 + seed);
                let t: Vec<Vec3> =
                    mouth.iter().enumerate().map(|(k, &v)| p[v as usize] + Vec3::new(off[3 * k], off[3 * k + 1], off[3 * k + 2])).collect();
                let largest = mouth.iter().zip(&t).map(|(&v, t)| (t - p[v as usize]).norm()).fold(0.0, f64::max);
                let out = prepared.solve(p, &t, None).unwrap().positions;
                let worst = out.iter().zip(p).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
                worst_ratio = worst_ratio.max(worst / largest);
            }
            eprintln!(
                "LSE mouth moves <= 3 mm, regularization {reg:e}, refine {refine}: largest vertex move / largest landmark move = {worst_ratio:.2}"
            );
        }
    }

    let mut g = c.benchmark_group("ict solvers");
    g.sample_size(10);
    let f1 = sketchface_deform_dmb::Dmb::new(&rig, &cons, sketchface_deform_dmb::DmbOptions::default_for(&rig)).unwrap();
    g.bench_function("F1 solve, 57 shapes, 100 landmarks, bounded", |b| b.iter(|| f1.solve(&targets, None).unwrap()));
    let wild: Vec<Vec3> = {
        let w = pseudo_random(rig.shapes.len(), -0.5, 1.5, 2);
        let q = rig.evaluate(&w);
        cons.iter().map(|&v| q[v as usize]).collect()
    };
    let s = f1.solve(&wild, None).unwrap();
    eprintln!("F1 on an exaggerated pose: {} active-set steps", s.steps);
    g.bench_function("F1 solve, 57 shapes, 100 landmarks, bounds active", |b| b.iter(|| f1.solve(&wild, None).unwrap()));
    let unbounded =
        sketchface_deform_dmb::Dmb::new(&rig, &cons, sketchface_deform_dmb::DmbOptions { alpha: 0.1, bounds: None, sparsity: 0.0 })
            .unwrap();
    g.bench_function("F1 solve, unbounded", |b| b.iter(|| unbounded.solve(&targets, None).unwrap()));

    // The job's F2 (refine 1, falloff 0.4, single precision where
    // accurate, cut to 8 falloffs), the same before the cut and the single
    // precision factor ("before": the previous defaults), and each with
    // refine 0 (the published method's linear solve).
    let before = |refine: f64| {
        Params::new()
            .with("precision", ParamValue::Text("f64".into()))
            .with("reach", ParamValue::Number(0.0))
            .with("refine", ParamValue::Number(refine))
    };
    let variants = [
        ("defaults", Params::new()),
        ("before (f64, whole ROI)", before(1.0)),
        ("refine 0", Params::new().with("refine", ParamValue::Number(0.0))),
        ("refine 0, before (f64, whole ROI)", before(0.0)),
    ];
    for (name, roi) in [("face area (9,409)", Some(face.as_slice())), ("whole head (26,719)", None)] {
        for (variant, params) in &variants {
            let setup = DeformSetup { rig: &rig, constrained: &cons, roi, params };
            let lse = registry.deformer("deform.lse").unwrap();
            g.bench_function(format!("F2 prepare, ROI {name}, {variant}"), |b| b.iter(|| lse.prepare(&setup).unwrap()));
            let prepared = lse.prepare(&setup).unwrap();
            g.bench_function(format!("F2 solve, ROI {name}, {variant}"), |b| b.iter(|| prepared.solve(&posed, &targets, None).unwrap()));
        }
    }
    let arap = registry.deformer("deform.arap").unwrap();
    for it in [0.0, 10.0] {
        let params = Params::new().with("iterations", ParamValue::Number(it));
        let setup = DeformSetup { rig: &rig, constrained: &cons, roi: Some(&face), params: &params };
        if it == 0.0 {
            g.bench_function("ARAP prepare, ROI face area", |b| b.iter(|| arap.prepare(&setup).unwrap()));
        }
        let prepared = arap.prepare(&setup).unwrap();
        g.bench_function(format!("ARAP solve, {it} iterations, ROI face area"), |b| {
            b.iter(|| prepared.solve(&posed, &targets, None).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
