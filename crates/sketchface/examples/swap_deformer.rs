//! The same job with another F2: `deform.lse` (the paper's Laplacian
//! editing) against `deform.arap` (as-rigid-as-possible), by id:
//! `cargo run --release -p sketchface --example swap_deformer`.

use std::sync::Arc;

use sketchface::core::progress::NoProgress;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let app = sketchface::App::default();
    let rig = Arc::new(sketchface::builtin_rig()?);
    let job = sketchface_pipeline::demo::demo_job(Arc::clone(&rig), sketchface::builtin_camera());
    for deformer in ["deform.lse", "deform.arap"] {
        let mut j = job.clone();
        j.deformer = deformer.to_owned();
        let r = sketchface_pipeline::Session::new(app.registry().clone()).run(&j, &NoProgress)?;
        let worst = r.regions.iter().map(|g| g.result.landmark_sq_px).fold(0.0, f64::max);
        println!(
            "{deformer}: {} folded triangles, largest edge change {:.0} %, worst region {worst:.5} px², F2 {:.0} ms",
            r.distortion.flipped_triangles,
            100.0 * r.distortion.max_relative_edge_change,
            r.timings.f2_prepare_ms + r.timings.f2_solve_ms
        );
    }
    Ok(())
}
