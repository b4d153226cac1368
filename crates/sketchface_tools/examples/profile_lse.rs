//! Times the parts of F2 on ICT (development aid):
//! `cargo run --release -p sketchface_tools --example profile_lse`.
use std::time::Instant;

use sketchface::core::progress::NoProgress;
use sketchface::core::{RigReadOptions, Vec3};
use sketchface_deform_lse::{Lse, LseOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::var("SKETCHFACE_ICT_DIR")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data/ict-facekit").into());
    let opts = RigReadOptions { neutral: Some("generic_neutral_mesh.obj".into()), ..Default::default() };
    let rig = sketchface::load_rig(&sketchface::App::default().registry().clone(), &dir, &opts, &NoProgress)?;
    let cons: Vec<u32> = (0..100).map(|k| 5000 + 17 * k).collect();
    let face: Vec<u32> = (0..9409).collect();
    let p = &rig.neutral.positions;
    let targets: Vec<Vec3> = cons.iter().map(|&v| p[v as usize] + Vec3::new(0.0, 0.1, 0.0)).collect();
    for refine in [0, 1] {
        let t = Instant::now();
        let lse = Lse::new(&rig.neutral.topology, p, &cons, Some(&face), &LseOptions { refine, ..Default::default() })?;
        let prep = t.elapsed();
        let t = Instant::now();
        let mut out = Vec::new();
        for _ in 0..10 {
            out = lse.solve(p, &targets)?;
        }
        println!("refine {refine}: prepare {prep:?}, solve {:?}", t.elapsed() / 10);
        if let Ok(path) = std::env::var("PROFILE_LSE_DUMP") {
            let path = format!("{path}.{refine}");
            let flat: Vec<f64> = out.iter().flat_map(|v| [v.x, v.y, v.z]).collect();
            if let Ok(bytes) = std::fs::read(&path) {
                let other: Vec<f64> = bytes.chunks(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
                let diff = flat.iter().zip(&other).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                let moved = out.iter().zip(p).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
                println!("  max coordinate difference from {path}: {diff:.3e} (largest move {moved:.3e})");
            } else {
                std::fs::write(&path, flat.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>())?;
            }
        }
    }
    let registry = sketchface::App::default().registry().clone();
    let rig = std::sync::Arc::new(rig);
    let params = sketchface::core::Params::new().with("refine", sketchface::core::ParamValue::Number(0.0));
    let setup = sketchface::core::DeformSetup { rig: &rig, constrained: &cons, roi: Some(&face), params: &params };
    for _ in 0..3 {
        let t = Instant::now();
        let prepared = registry.deformer("deform.lse")?.prepare(&setup)?;
        let prep = t.elapsed();
        drop(prepared);
        println!("deformer prepare {prep:?}, with drop {:?}", t.elapsed());
    }
    Ok(())
}
