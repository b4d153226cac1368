//! A plugin of your own: a deformer that keeps F1's blendshape result (no
//! F2), registered on an App and named by the job:
//! `cargo run -p sketchface --example add_plugin`.

use std::sync::Arc;

use sketchface::core::progress::NoProgress;
use sketchface::core::{DeformResult, DeformSetup, Deformer, PreparedDeform, Registry, Result, Vec3};

/// `mine.f1_only`: the mesh as F1 left it.
struct F1Only;

struct Keep;

impl Deformer for F1Only {
    fn id(&self) -> &'static str {
        "mine.f1_only"
    }

    fn description(&self) -> &'static str {
        "keeps F1's blendshape result (an example plugin)"
    }

    fn prepare(&self, _: &DeformSetup<'_>) -> Result<Box<dyn PreparedDeform>> {
        Ok(Box::new(Keep))
    }
}

impl PreparedDeform for Keep {
    fn solve(&self, input: &[Vec3], _targets: &[Vec3], _: Option<&[f64]>) -> Result<DeformResult> {
        Ok(DeformResult { positions: input.to_vec(), weights: None })
    }
}

fn main() -> Result<()> {
    let app = sketchface::App::default().add_plugin(|r: &mut Registry| {
        r.register_deformer(Arc::new(F1Only));
    });
    let rig = Arc::new(sketchface::builtin_rig()?);
    let mut job = sketchface_pipeline::demo::demo_job(rig, sketchface::builtin_camera());
    job.deformer = "mine.f1_only".into();
    let r = sketchface_pipeline::Session::new(app.registry().clone()).run(&job, &NoProgress)?;
    assert_eq!(r.positions, r.f1_positions);
    for g in &r.regions {
        println!("{:8} with F1 only: {:.1} px² from the strokes", g.name, g.result.landmark_sq_px);
    }
    Ok(())
}
