//! Draws a job's strokes from a known expression: poses the job's rig with
//! the given weights, projects each region's chain with the job's camera and
//! writes `strokes.svg` and `truth.json` (the weights) beside the job.
//! `cargo run --release -p sketchface_tools --example make_strokes -- examples/ict-smile/job.rhai mouthSmile_L=0.8 ...`
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface_core::{RigReadOptions, Stroke, Vec2};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let job = std::path::PathBuf::from(args.next().ok_or("usage: make_strokes JOB.rhai shape=weight...")?);
    let loaded = sketchface_script::load_job(&job, Arc::new(AtomicBool::new(false)))?;
    let opts = RigReadOptions { neutral: loaded.spec.rig.neutral.clone(), ..Default::default() };
    let rig = sketchface::load_rig(
        &sketchface::App::default().registry().clone(),
        &loaded.spec.rig.path,
        &opts,
        &sketchface_core::progress::NoProgress,
    )?;
    let mut weights = std::collections::BTreeMap::new();
    for a in args {
        let (k, v) = a.split_once('=').ok_or("weights are shape=value")?;
        weights.insert(k.to_owned(), v.parse::<f64>()?);
    }
    let posed = rig.evaluate(&rig.weights_from_map(&weights)?);
    let camera = sketchface_script::job_camera(&loaded, &rig)?;
    let strokes: Vec<Stroke> = sketchface_script::region_chains(&loaded, &rig)?
        .into_iter()
        .map(|(name, set)| {
            let px: Vec<Vec2> = set.vertices.iter().map(|&v| camera.project(&posed[v as usize]).0).collect();
            Stroke { region: name, points: sketchface_core::sketch::resample(&px, set.closed, 64), closed: set.closed }
        })
        .collect();
    let dir = job.parent().unwrap_or(std::path::Path::new("."));
    std::fs::write(dir.join("strokes.svg"), sketchface_pipeline::demo::strokes_svg(&camera, &strokes))?;
    std::fs::write(dir.join("truth.json"), serde_json::to_string_pretty(&serde_json::json!({ "weights": weights }))?)?;
    println!("wrote {} strokes to {}", strokes.len(), dir.display());
    Ok(())
}
