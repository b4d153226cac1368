//! Rig loading: the ICT OBJ folder (58 files, 148 MB), the `.glb` that
//! `convert` writes from it, and the built-in rig. Prints the loaded ICT
//! rig's memory. `cargo bench -p sketchface --bench rig_io`.

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use sketchface::core::RigReadOptions;
use sketchface::core::progress::NoProgress;

fn ict_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("SKETCHFACE_ICT_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ict-facekit"));
    dir.join("generic_neutral_mesh.obj").is_file().then_some(dir)
}

fn bench(c: &mut Criterion) {
    let registry = sketchface::App::default().registry().clone();
    c.bench_function("builtin rig, generate", |b| b.iter(|| sketchface::builtin_rig().unwrap()));
    let Some(dir) = ict_dir() else {
        eprintln!("ICT-FaceKit not found: set SKETCHFACE_ICT_DIR; only the built-in rig was measured");
        return;
    };
    let opts = RigReadOptions { neutral: Some("generic_neutral_mesh.obj".into()), ..Default::default() };
    let dir_s = dir.to_str().unwrap().to_owned();
    let rig = sketchface::load_rig(&registry, &dir_s, &opts, &NoProgress).unwrap();
    eprintln!("ICT rig in memory: {:.1} MB (heap)", rig.heap_bytes() as f64 / 1e6);
    let tmp = tempfile::tempdir().unwrap();
    let glb = tmp.path().join("ict.glb");
    sketchface::save_rig(&registry, &rig, &glb, &NoProgress).unwrap();
    eprintln!("ICT glb: {:.1} MB", std::fs::metadata(&glb).unwrap().len() as f64 / 1e6);
    let glb_s = glb.to_str().unwrap().to_owned();

    let mut g = c.benchmark_group("ict");
    g.sample_size(10);
    g.bench_function("load OBJ folder (58 files)", |b| b.iter(|| sketchface::load_rig(&registry, &dir_s, &opts, &NoProgress).unwrap()));
    g.bench_function("load glb", |b| b.iter(|| sketchface::load_rig(&registry, &glb_s, &RigReadOptions::default(), &NoProgress).unwrap()));
    g.bench_function("write glb", |b| b.iter(|| sketchface::save_rig(&registry, &rig, &glb, &NoProgress).unwrap()));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
