//! Jobs written and run by the end-to-end tests: a job over a rig script's
//! five chains, strokes drawn from a known expression, the error of the
//! result.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface::core::progress::NoProgress;
use sketchface::core::{Camera, LandmarkSet, Rig, RigReadOptions, Stroke, Vec2};

/// Runs `rig init RIG --out rig_found.rhai --preview preview.png` in `dir`.
pub fn rig_init(dir: &Path, rig: &str, extra: &[&str]) -> String {
    let mut args = vec!["rig", "init", rig, "--out", "rig_found.rhai", "--preview", "preview.png"];
    args.extend_from_slice(extra);
    let out = super::cli().args(&args).current_dir(dir).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "rig init failed:\n{err}");
    assert!(dir.join("preview.png").is_file());
    eprintln!("{err}");
    std::fs::read_to_string(dir.join("rig_found.rhai")).unwrap()
}

pub const REGIONS: [&str; 5] = ["mouth", "eye_l", "eye_r", "brow_l", "brow_r"];

/// A job importing rig script `rig_script` (in `dir`) with all five regions.
pub fn write_job(dir: &Path, name: &str, import: &str) -> PathBuf {
    let regions: Vec<String> = REGIONS.iter().map(|r| format!("#{{ name: \"{r}\", landmarks: rig::{r}() }}")).collect();
    let text = format!(
        "import \"{import}\" as rig;\n#{{ rig: rig::rig(), camera: rig::camera(), lifting_surface: rig::skin(), roi: rig::roi(),\n   strokes: \"{name}.svg\", regions: [{}] }}\n",
        regions.join(", ")
    );
    let p = dir.join(format!("{name}.rhai"));
    std::fs::write(&p, text).unwrap();
    p
}

pub fn load(path: &Path) -> sketchface_script::LoadedJob {
    sketchface_script::load_job(path, Arc::new(AtomicBool::new(false))).unwrap()
}

pub fn rigs() -> impl FnMut(&str, Option<&str>) -> sketchface::core::Result<Arc<Rig>> {
    let registry = sketchface::App::default().registry().clone();
    move |p: &str, n: Option<&str>| {
        let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
        sketchface::load_rig(&registry, p, &opts, &NoProgress).map(Arc::new)
    }
}

/// The chains and camera a job script defines.
pub fn chains(job: &Path, rig: &Rig) -> (Vec<(String, LandmarkSet)>, Camera) {
    let loaded = load(job);
    (sketchface_script::region_chains(&loaded, rig).unwrap(), sketchface_script::job_camera(&loaded, rig).unwrap())
}

/// Draws `job`'s strokes from `weights` (its own chains, its own camera) and
/// runs it: the mean 3D error over `measure` against the posed rig.
pub fn recover(job: &Path, weights: &[(&str, f64)], measure: &[u32]) -> f64 {
    let mut loaded = load(job);
    let mut r = rigs();
    let path = &loaded.spec.rig.path;
    let path = if sketchface::is_built_in(path) || loaded.spec.rig.data {
        path.clone()
    } else {
        job.parent().unwrap().join(path).display().to_string()
    };
    let rig = r(&path, loaded.spec.rig.neutral.as_deref()).unwrap();
    let map: std::collections::BTreeMap<String, f64> = weights.iter().map(|(k, v)| ((*k).to_owned(), *v)).collect();
    let posed = rig.evaluate(&rig.weights_from_map(&map).unwrap());
    let camera = sketchface_script::job_camera(&loaded, &rig).unwrap();
    let strokes: Vec<Stroke> = sketchface_script::region_chains(&loaded, &rig)
        .unwrap()
        .into_iter()
        .map(|(name, set)| {
            let px: Vec<Vec2> = set.vertices.iter().map(|&v| camera.project(&posed[v as usize]).0).collect();
            Stroke { region: name, points: sketchface::core::sketch::resample(&px, set.closed, 64), closed: set.closed }
        })
        .collect();
    let svg = job.with_extension("svg");
    std::fs::write(&svg, sketchface_pipeline::demo::strokes_svg(&camera, &strokes)).unwrap();
    let built = sketchface_script::build_job(&mut loaded, &sketchface::App::default().registry().clone(), &mut r).unwrap();
    let result = sketchface_pipeline::Session::new(sketchface::App::default().registry().clone()).run(&built, &NoProgress).unwrap();
    for reg in &result.regions {
        let n = built.regions.iter().find(|j| j.name == reg.name).unwrap().chain.vertices.len() as f64;
        assert!(reg.result.landmark_sq_px / n < 0.25, "{}: {} misses its stroke: {:?}", job.display(), reg.name, reg.result);
    }
    sketchface::eval::error_3d(&result.positions, &posed, Some(measure)).0
}

/// [`recover`], and the neutral's error over the same vertices.
pub fn recover_against_neutral(job: &Path, weights: &[(&str, f64)], measure: &[u32]) -> (f64, f64) {
    let err = recover(job, weights, measure);
    let rig = job_rig(job);
    let map: std::collections::BTreeMap<String, f64> = weights.iter().map(|(k, v)| ((*k).to_owned(), *v)).collect();
    let posed = rig.evaluate(&rig.weights_from_map(&map).unwrap());
    (err, sketchface::eval::error_3d(&rig.neutral.positions, &posed, Some(measure)).0)
}

/// The rig a job script names, read as the job reads it.
pub fn job_rig(job: &Path) -> Arc<Rig> {
    let loaded = load(job);
    let path = &loaded.spec.rig.path;
    let path = if sketchface::is_built_in(path) || loaded.spec.rig.data {
        path.clone()
    } else {
        job.parent().unwrap().join(path).display().to_string()
    };
    rigs()(&path, loaded.spec.rig.neutral.as_deref()).unwrap()
}

/// Strokes drawn from `weights` along `drawn`'s chains (as `drawn`'s camera
/// sees the posed rig), solved with `solved`'s chains, camera and
/// settings: the mean 3D error over `measure` against the posed rig, and
/// the neutral's. The two jobs are on the same rig.
pub fn recover_drawn(
    solved: &Path,
    drawn: &[(String, LandmarkSet)],
    camera: &Camera,
    weights: &[(&str, f64)],
    measure: &[u32],
) -> (f64, f64) {
    let rig = job_rig(solved);
    let map: std::collections::BTreeMap<String, f64> = weights.iter().map(|(k, v)| ((*k).to_owned(), *v)).collect();
    let posed = rig.evaluate(&rig.weights_from_map(&map).unwrap());
    let mut loaded = load(solved);
    let regions: Vec<String> = sketchface_script::region_chains(&loaded, &rig).unwrap().into_iter().map(|(n, _)| n).collect();
    let strokes: Vec<Stroke> = drawn
        .iter()
        .filter(|(name, _)| regions.contains(name))
        .map(|(name, set)| {
            let px: Vec<Vec2> = set.vertices.iter().map(|&v| camera.project(&posed[v as usize]).0).collect();
            Stroke { region: name.clone(), points: sketchface::core::sketch::resample(&px, set.closed, 64), closed: set.closed }
        })
        .collect();
    // The strokes in the solving job's camera: drawn on the same pixels
    // only when both cameras are one; else re-projected through the posed
    // points.
    let solve_camera = sketchface_script::job_camera(&loaded, &rig).unwrap();
    let strokes: Vec<Stroke> = if &solve_camera == camera {
        strokes
    } else {
        drawn
            .iter()
            .filter(|(name, _)| regions.contains(name))
            .map(|(name, set)| {
                let px: Vec<Vec2> = set.vertices.iter().map(|&v| solve_camera.project(&posed[v as usize]).0).collect();
                Stroke { region: name.clone(), points: sketchface::core::sketch::resample(&px, set.closed, 64), closed: set.closed }
            })
            .collect()
    };
    std::fs::write(solved.with_extension("svg"), sketchface_pipeline::demo::strokes_svg(&solve_camera, &strokes)).unwrap();
    let mut r = rigs();
    let built = sketchface_script::build_job(&mut loaded, &sketchface::App::default().registry().clone(), &mut r).unwrap();
    let result = sketchface_pipeline::Session::new(sketchface::App::default().registry().clone()).run(&built, &NoProgress).unwrap();
    let err = sketchface::eval::error_3d(&result.positions, &posed, Some(measure)).0;
    (err, sketchface::eval::error_3d(&rig.neutral.positions, &posed, Some(measure)).0)
}

/// Mean distance from the points of `a` to the polyline `b`, both ways
/// averaged, in the units of the points.
pub fn mean_distance<const D: usize>(
    a: &[sketchface::core::nalgebra::SVector<f64, D>],
    b: &[sketchface::core::nalgebra::SVector<f64, D>],
    closed: bool,
) -> f64 {
    let one = |a: &[sketchface::core::nalgebra::SVector<f64, D>], b: &[sketchface::core::nalgebra::SVector<f64, D>]| {
        let n = b.len();
        let segs = if closed { n } else { n - 1 };
        a.iter()
            .map(|p| {
                (0..segs)
                    .map(|k| {
                        let (x, y) = (b[k], b[(k + 1) % n]);
                        let ab = y - x;
                        let t = ((p - x).dot(&ab) / ab.norm_squared().max(1e-300)).clamp(0.0, 1.0);
                        (x + ab * t - p).norm()
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .sum::<f64>()
            / a.len() as f64
    };
    0.5 * (one(a, b) + one(b, a))
}
