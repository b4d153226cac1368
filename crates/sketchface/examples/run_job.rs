//! Run a job script as `sketchface run` does, from the library:
//! `cargo run -p sketchface --example run_job -- [JOB.rhai]` (default
//! examples/builtin-surprise/job.rhai).

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface::core::progress::NoProgress;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let default = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/builtin-surprise/job.rhai");
    let path = std::env::args().nth(1).map_or(default, Into::into);
    let app = sketchface::App::default();
    let mut loaded = sketchface_script::load_job(&path, Arc::new(AtomicBool::new(false)))?;
    let job = sketchface_script::build_job(&mut loaded, app.registry(), &mut |rig, neutral| {
        let options = sketchface::core::RigReadOptions { neutral: neutral.map(str::to_owned), ..Default::default() };
        app.load_rig(rig, &options, &NoProgress).map(Arc::new)
    })?;
    let result = sketchface_pipeline::Session::new(app.registry().clone()).run(&job, &NoProgress)?;
    for r in &result.regions {
        println!("{:8} F1 alone {:8.2} px², F1 + F2 {:.5} px²", r.name, r.f1.landmark_sq_px, r.result.landmark_sq_px);
    }
    let weights: Vec<String> =
        job.rig.shapes.iter().zip(&result.weights).filter(|(_, w)| **w > 0.01).map(|(s, w)| format!("{} {w:.2}", s.name)).collect();
    println!("weights: {}", weights.join(", "));
    Ok(())
}
