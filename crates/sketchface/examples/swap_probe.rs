use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use sketchface_core::{RigReadOptions, Stroke, Vec2};
use sketchface::core::progress::NoProgress;
fn main() {
    let truth = [("mouthSmile_L", 0.6), ("mouthSmile_R", 0.6), ("jawOpen", 0.25), ("eyeBlink_R", 0.5), ("browInnerUp_L", 0.7), ("browInnerUp_R", 0.7)];
    for job in std::env::args().skip(1) {
        let job = std::path::PathBuf::from(job);
        let mut loaded = sketchface_script::load_job(&job, Arc::new(AtomicBool::new(false))).unwrap();
        let reg = sketchface::default_registry();
        let mut rigs = |p: &str, n: Option<&str>| { let o = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() }; sketchface::load_rig(&reg, p, &o, &NoProgress).map(Arc::new) };
        let path = job.parent().unwrap().join(&loaded.spec.rig.path).display().to_string();
        let rig = rigs(&path, loaded.spec.rig.neutral.as_deref()).unwrap();
        let map: std::collections::BTreeMap<String, f64> = truth.iter().map(|(k, v)| ((*k).to_owned(), *v)).collect();
        let posed = rig.evaluate(&rig.weights_from_map(&map).unwrap());
        let camera = sketchface_script::job_camera(&loaded, &rig).unwrap();
        let strokes: Vec<Stroke> = sketchface_script::region_chains(&loaded, &rig).unwrap().into_iter().map(|(name, set)| {
            let px: Vec<Vec2> = set.vertices.iter().map(|&v| camera.project(&posed[v as usize]).0).collect();
            Stroke { region: name, points: sketchface_core::sketch::resample(&px, set.closed, 64), closed: set.closed } }).collect();
        std::fs::write(job.parent().unwrap().join("strokes.svg"), sketchface_pipeline::demo::strokes_svg(&camera, &strokes)).unwrap();
        let built = sketchface_script::build_job(&mut loaded, &reg, &mut rigs).unwrap();
        let r = sketchface_pipeline::Session::new(sketchface::default_registry()).run(&built, &NoProgress).unwrap();
        let face: Vec<u32> = (0..9409).collect();
        let e = sketchface::eval::error_3d(&r.positions, &posed, Some(&face)).0;
        let e1 = sketchface::eval::error_3d(&r.f1_positions, &posed, Some(&face)).0;
        let w: Vec<String> = rig.shapes.iter().zip(&r.weights).filter(|(_, w)| **w > 0.05).map(|(s, w)| format!("{}={:.2}", s.name, w)).collect();
        println!("{}: final {e:.4} F1 {e1:.4} weights {}", job.display(), w.join(" "));
    }
}
