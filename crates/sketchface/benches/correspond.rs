//! Correspondence and lifting on ICT-FaceKit: the outer-lip chain (walked
//! along mesh edges through landmarks 48..59), a stroke of 200 samples from a
//! known expression; `correspond.exhaustive` (timed once: it takes seconds)
//! against `correspond.fast` and `correspond.dp`; lifting 1,000 stroke points
//! onto the face skin. `cargo bench -p sketchface --bench correspond`.

use std::path::PathBuf;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use sketchface::core::progress::NoProgress;
use sketchface::core::{Camera, CorrespondenceProblem, LandmarkSet, Params, RigReadOptions, Vec2, Vec3};
use sketchface_deform_dmb::{Dmb, DmbOptions};

fn bench(c: &mut Criterion) {
    let dir = std::env::var_os("SKETCHFACE_ICT_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ict-facekit"));
    let opts = RigReadOptions { neutral: Some("generic_neutral_mesh.obj".into()), ..Default::default() };
    let Ok(rig) = sketchface::load_rig(&sketchface::App::default().registry().clone(), dir.to_str().unwrap_or(""), &opts, &NoProgress)
    else {
        eprintln!("ICT-FaceKit not found: set SKETCHFACE_ICT_DIR");
        return;
    };
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("vertex_indices.json")).unwrap()).unwrap();
    let lm: Vec<u32> = json["idx_to_landmark_verts"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u32).collect();
    let skin: Vec<u32> = (0..9409).collect();
    let chain =
        sketchface::geometry::chain::walk_chain(&rig.neutral.topology, &rig.neutral.positions, &lm[48..60], true, Some(&skin)).unwrap();
    let set = LandmarkSet { vertices: chain, closed: true, corners: vec![lm[48], lm[54]] };
    let mut w = vec![0.0; rig.shapes.len()];
    for (name, x) in [("mouthSmile_L", 0.7), ("mouthSmile_R", 0.5), ("jawOpen", 0.2)] {
        w[rig.shape_index(name).unwrap()] = x;
    }
    let posed = rig.evaluate(&w);
    let truth: Vec<Vec3> = set.vertices.iter().map(|&v| posed[v as usize]).collect();
    let mut samples = sketchface::core::sketch::resample(&truth, true, 200);
    samples.rotate_left(37);
    let stroke = sketchface::correspond::synthetic_stroke(samples, true);
    let fit = Dmb::new(&rig, &set.vertices, DmbOptions::default_for(&rig)).unwrap();
    let cp: Vec<Vec3> = set.vertices.iter().map(|&v| rig.neutral.positions[v as usize]).collect();
    let params = Params::new();
    let problem = CorrespondenceProblem {
        region: "mouth",
        chain: &set,
        chain_positions: &cp,
        stroke: &stroke,
        fit: &fit,
        params: &params,
        length_scale: rig.length_scale(),
        ends_pinned: false,
    };
    let registry = sketchface::App::default().registry().clone();
    eprintln!("ICT outer lip: {} chain vertices, {} stroke samples", set.vertices.len(), stroke.points.len());

    let t = Instant::now();
    let ex = registry.correspondence("correspond.exhaustive").unwrap().correspond(&problem).unwrap();
    let t_ex = t.elapsed();
    let fast = registry.correspondence("correspond.fast").unwrap().correspond(&problem).unwrap();
    let dp = registry.correspondence("correspond.dp").unwrap().correspond(&problem).unwrap();
    eprintln!(
        "exhaustive: {t_ex:?} for {} candidates, energy {:.5}; fast: same choice {}, {} scored; dp energy {:.5}",
        ex.candidates,
        ex.energy,
        fast.targets == ex.targets,
        fast.candidates,
        dp.energy
    );

    let mut g = c.benchmark_group("ict correspondence");
    g.sample_size(20);
    for id in ["correspond.fast", "correspond.dp"] {
        let s = registry.correspondence(id).unwrap();
        g.bench_function(format!("{id}, outer lip, 200 samples"), |b| b.iter(|| s.correspond(&problem).unwrap()));
    }
    let cam = Camera::ict_framing();
    g.bench_function("lifting surface (face skin) BVH build", |b| {
        b.iter(|| sketchface::lift::Surface::new(&rig.neutral.positions, rig.neutral.topology.triangles(), Some(&skin)).unwrap())
    });
    let surface = sketchface::lift::Surface::new(&rig.neutral.positions, rig.neutral.topology.triangles(), Some(&skin)).unwrap();
    let lip_px: Vec<Vec2> = truth.iter().map(|p| cam.project(p).0).collect();
    let pixels = sketchface::core::sketch::resample(&lip_px, true, 1000);
    let plane = Some(sketchface::lift::fallback_plane(&cam, &cp));
    g.bench_function("lift 1000 stroke points", |b| {
        b.iter(|| sketchface::lift::lift("mouth", &surface, &cam, &pixels, true, plane).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
