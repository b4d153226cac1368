//! The method does not depend on the rig's units: ICT-FaceKit scaled by
//! 0.01, 1 and 100 and moved gives the same correspondence, weights and
//! (scaled) result; rigs know their unit and glTF is written in metres.

mod support;

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface::core::progress::NoProgress;
use sketchface::core::{RigReadOptions, Vec3};

/// The ICT surprised job (all five regions) built from its script.
fn ict_job() -> Option<sketchface_pipeline::Job> {
    support::ict_dir()?;
    let path = support::root().join("examples/ict-surprised/job.rhai");
    let mut loaded = sketchface_script::load_job(&path, Arc::new(AtomicBool::new(false))).unwrap();
    let registry = sketchface::default_registry();
    let mut rigs = |p: &str, n: Option<&str>| {
        let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
        sketchface::load_rig(&registry, p, &opts, &NoProgress).map(Arc::new)
    };
    Some(sketchface_script::build_job(&mut loaded, &registry, &mut rigs).unwrap())
}

#[test]
fn ict_gives_the_same_result_at_any_scale_and_place() {
    let Some(job) = ict_job() else { return };
    assert!((job.rig.length_scale() - 1.0).abs() < 1e-6, "ICT in cm is the reference scale: {}", job.rig.length_scale());
    let base = sketchface_pipeline::Session::new(sketchface::default_registry()).run(&job, &NoProgress).unwrap();
    let size = job.rig.face_size();
    for (factor, shift) in [(0.01, Vec3::new(0.05, 1.6, -0.1)), (1.0, Vec3::new(-3.0, 12.0, 5.0)), (100.0, Vec3::new(250.0, -80.0, 40.0))] {
        let moved = job.transformed(factor, shift).unwrap();
        let r = sketchface_pipeline::Session::new(sketchface::default_registry()).run(&moved, &NoProgress).unwrap();
        sketchface_pipeline::testing::assert_same_up_to_scale(&base, &r, factor, shift, size);
    }
}
