//! Times the parts of F2 on ICT (development aid):
//! `cargo run --release -p sketchface --example profile_lse`.
use std::time::Instant;

use sketchface::core::progress::NoProgress;
use sketchface::core::{RigReadOptions, Vec3};
use sketchface_deform_lse::{Lse, LseOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::var("SKETCHFACE_ICT_DIR")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data/ict-facekit").into());
    let opts = RigReadOptions { neutral: Some("generic_neutral_mesh.obj".into()), ..Default::default() };
    let rig = sketchface::load_rig(&sketchface::default_registry(), &dir, &opts, &NoProgress)?;
    let cons: Vec<u32> = (0..100).map(|k| 5000 + 17 * k).collect();
    let face: Vec<u32> = (0..9409).collect();
    let p = &rig.neutral.positions;
    let targets: Vec<Vec3> = cons.iter().map(|&v| p[v as usize] + Vec3::new(0.0, 0.1, 0.0)).collect();
    for refine in [0, 1] {
        let t = Instant::now();
        let lse = Lse::new(&rig.neutral.topology, p, &cons, Some(&face), &LseOptions { refine, ..Default::default() })?;
        let prep = t.elapsed();
        let t = Instant::now();
        for _ in 0..10 {
            lse.solve(p, &targets)?;
        }
        println!("refine {refine}: prepare {prep:?}, solve {:?}", t.elapsed() / 10);
    }
    Ok(())
}
