//! The `eval` rows of job scripts with their rig scaled by 0.01, 1 and 100
//! and moved: the method is unit-free, so the rows are the same.
//! `cargo run --release -p sketchface_tools --example scale_eval -- examples/*/job.rhai`
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface::core::progress::NoProgress;
use sketchface::core::{RigReadOptions, Vec3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let registry = sketchface::App::default().registry().clone();
    println!("{:34} {:7} {:>7} {:>14} {:>12} {:>9}", "job", "region", "scale", "F1 only (px²)", "F1+F2 (px²)", "mean px");
    for path in std::env::args().skip(1) {
        let mut loaded = sketchface_script::load_job(std::path::Path::new(&path), Arc::new(AtomicBool::new(false)))?;
        let mut rigs = |p: &str, n: Option<&str>| {
            let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
            sketchface::load_rig(&registry, p, &opts, &NoProgress).map(Arc::new)
        };
        let job = sketchface_script::build_job(&mut loaded, &registry, &mut rigs)?;
        for (factor, shift) in [(0.01, Vec3::new(0.1, 1.6, -0.2)), (1.0, Vec3::zeros()), (100.0, Vec3::new(30.0, -500.0, 12.0))] {
            let moved = job.transformed(factor, shift)?;
            let r = sketchface_pipeline::Session::new(sketchface::App::default().registry().clone()).run(&moved, &NoProgress)?;
            for reg in &r.regions {
                println!(
                    "{:34} {:7} {:>7} {:>14.4} {:>12.6} {:>9.4}",
                    path, reg.name, factor, reg.f1.landmark_sq_px, reg.result.landmark_sq_px, reg.result.chain_to_stroke_mean_px
                );
            }
        }
    }
    Ok(())
}
