//! The studio's plugins through every way in: the library, its own
//! binary's `plugins`, `run` and `watch`, and the monitor (egui_kittest).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::time::{Duration, Instant};

use egui_kittest::Harness;
use sketchface::core::progress::NoProgress;
use sketchface_live::{LiveOptions, Phase};
use sketchface_monitor::Monitor;

fn job(dir: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("job");
    for f in ["job.rhai", "strokes.svg"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    dir.join("job.rhai")
}

fn studio(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_studio-sketchface")).args(args).output().unwrap()
}

/// How unevenly a displacement field bends: the summed squared difference
/// of each free vertex's displacement from its neighbours' mean.
fn roughness(rig: &sketchface::core::Rig, from: &[sketchface::core::Vec3], to: &[sketchface::core::Vec3], skip: &[u32]) -> f64 {
    let n = rig.vertex_count();
    let mut nb = vec![Vec::new(); n];
    for t in rig.neutral.topology.triangles() {
        for k in 0..3 {
            nb[t[k] as usize].push(t[(k + 1) % 3]);
            nb[t[(k + 1) % 3] as usize].push(t[k]);
        }
    }
    let d: Vec<_> = to.iter().zip(from).map(|(a, b)| a - b).collect();
    (0..n)
        .filter(|v| !skip.contains(&(*v as u32)) && !nb[*v].is_empty())
        .map(|v| {
            let mean = nb[v].iter().map(|&u| d[u as usize]).sum::<sketchface::core::Vec3>() / nb[v].len() as f64;
            (d[v] - mean).norm_squared()
        })
        .sum()
}

#[test]
fn the_smoothing_deformer_keeps_the_landmarks_and_bends_the_correction_less() {
    let app = studio_plugin::app();
    let rig = Arc::new(sketchface::builtin_rig().unwrap());
    let job = sketchface_pipeline::demo::demo_job(Arc::clone(&rig), sketchface::builtin_camera());
    let run = |deformer: &str| {
        let mut j = job.clone();
        j.deformer = deformer.into();
        sketchface_pipeline::Session::new(app.registry().clone()).run(&j, &NoProgress).unwrap()
    };
    let (lse, smooth) = (run("deform.lse"), run("studio.smooth"));
    for r in &smooth.regions {
        assert!(r.result.landmark_sq_px < 1e-6, "{}: landmarks off their strokes ({} px²)", r.name, r.result.landmark_sq_px);
    }
    assert_eq!(smooth.weights, lse.weights, "F1 is the same");
    let landmarks: Vec<u32> = job.regions.iter().flat_map(|r| r.chain.vertices.iter().copied()).collect();
    let (a, b) = (
        roughness(&rig, &lse.f1_positions, &lse.positions, &landmarks),
        roughness(&rig, &smooth.f1_positions, &smooth.positions, &landmarks),
    );
    assert!(b < 0.8 * a, "smoothing did not smooth: {b} against F2's {a}");
}

/// The `deform.lse` of a registry, counted each time it is prepared.
struct CountedLse(Arc<dyn sketchface::core::Deformer>, Arc<std::sync::atomic::AtomicUsize>);

impl sketchface::core::Deformer for CountedLse {
    fn id(&self) -> &'static str {
        "deform.lse"
    }
    fn description(&self) -> &'static str {
        "deform.lse, counted (test)"
    }
    fn params(&self) -> &[sketchface::core::ParamSpec] {
        self.0.params()
    }
    fn prepare(&self, setup: &sketchface::core::DeformSetup<'_>) -> sketchface::core::Result<Box<dyn sketchface::core::PreparedDeform>> {
        self.1.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        self.0.prepare(setup)
    }
}

/// `studio.smooth` runs the `deform.lse` of the registry it was registered
/// in (a studio's replacement, when there is one), and a registry without
/// one gets an error saying so, not a default App's.
#[test]
fn the_smoothing_deformer_delegates_to_its_own_registrys_lse() {
    let count = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let counted = Arc::clone(&count);
    let app = sketchface::App::default()
        .add_plugin(move |r: &mut sketchface::core::Registry| {
            let lse = r.deformer("deform.lse").unwrap();
            r.register_deformer(Arc::new(CountedLse(lse, Arc::clone(&counted))));
        })
        .add_plugin(studio_plugin::plugin);
    let rig = Arc::new(sketchface::builtin_rig().unwrap());
    let mut job = sketchface_pipeline::demo::demo_job(Arc::clone(&rig), sketchface::builtin_camera());
    job.deformer = "studio.smooth".into();
    app.session().run(&job, &NoProgress).unwrap();
    assert!(count.load(std::sync::atomic::Ordering::SeqCst) > 0, "studio.smooth did not run its registry's deform.lse");
    // A registry with the studio's plugins only.
    let mut bare = sketchface::core::Registry::new();
    studio_plugin::plugin(&mut bare);
    let smooth = bare.deformer("studio.smooth").unwrap();
    let params = sketchface::core::Params::new();
    let constrained = [0u32];
    let setup = sketchface::core::DeformSetup { rig: &rig, constrained: &constrained, roi: None, params: &params };
    let Err(e) = smooth.prepare(&setup) else { panic!("prepared without a deform.lse") };
    let e = e.to_string();
    assert!(e.contains("no `deform.lse`") && e.contains("shipped plugins"), "{e}");
}

/// A fit that puts every landmark on its target (the strategy's own
/// arithmetic is what is checked).
struct Exact(usize);

impl sketchface::core::LandmarkFit for Exact {
    fn landmark_count(&self) -> usize {
        self.0
    }

    fn fit(&self, targets: &[sketchface::core::Vec3]) -> sketchface::core::Result<Vec<sketchface::core::Vec3>> {
        Ok(targets.to_vec())
    }
}

#[test]
fn even_spacing_puts_the_landmarks_at_equal_arc_lengths() {
    use sketchface::core::{CorrespondenceProblem, CorrespondenceStrategy, LandmarkSet, LiftedStroke, Params, Vec2, Vec3};
    // A half circle sampled unevenly (denser at one end).
    let points: Vec<Vec3> =
        (0..40).map(|k| (k as f64 / 39.0).powi(2) * std::f64::consts::PI).map(|a| Vec3::new(a.cos(), a.sin(), 0.0)).collect();
    let stroke =
        LiftedStroke { pixels: vec![Vec2::zeros(); points.len()], points: points.clone(), hit: vec![true; points.len()], closed: false };
    let chain = LandmarkSet { vertices: (0..7).collect(), closed: false, corners: Vec::new() };
    let chain_positions = vec![Vec3::zeros(); 7];
    let problem = CorrespondenceProblem {
        region: "brow_l",
        chain: &chain,
        chain_positions: &chain_positions,
        stroke: &stroke,
        fit: &Exact(7),
        params: &Params::default(),
        length_scale: 1.0,
        ends_pinned: false,
    };
    let c = studio_plugin::Even.correspond(&problem).unwrap();
    assert_eq!(c.targets.len(), 7);
    // Every target on the circle, at angle k * pi / 6 (the polyline's arc
    // length is the circle's up to the chords' sagitta).
    let total: f64 = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    for (k, t) in c.targets.iter().enumerate() {
        // (On a chord: inside the circle by at most the sagitta, 0.003.)
        assert!((t.norm() - 1.0).abs() < 4e-3, "target {k} off the stroke: {t}");
        let angle = t.y.atan2(t.x);
        let want = k as f64 * std::f64::consts::PI / 6.0;
        assert!((angle - want).abs() < 0.02, "target {k} at {angle}, not {want}");
        assert!((c.stroke_positions[k] - k as f64 / 6.0).abs() < 1e-12);
    }
    assert!(total > 3.1 && c.energy.abs() < 1e-20, "an exact fit has no position error");
}

#[test]
fn the_studio_binary_has_both_plugins_in_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let script = job(dir.path());
    let listed = studio(&["plugins"]);
    let text = String::from_utf8_lossy(&listed.stdout);
    assert!(text.contains("studio.smooth") && text.contains("studio.even") && text.contains("deform.lse"), "{text}");
    // run
    let out = dir.path().join("out");
    let o = studio(&["run", script.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["parameters"]["strategy"], "studio.even");
    assert_eq!(report["parameters"]["deformer"], "studio.smooth");
    for r in report["regions"].as_array().unwrap() {
        assert!(r["result"]["landmark_sq_px"].as_f64().unwrap() < 1e-3, "{r}");
    }
    // watch, one run
    let o = studio(&["watch", script.to_str().unwrap(), "--out", dir.path().join("watched").to_str().unwrap(), "--runs", "1"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && text.contains("ok: Script"), "{text}\n{}", String::from_utf8_lossy(&o.stderr));
    // eval, with the studio's plugins too.
    let o = studio(&["eval", script.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn the_studio_deformer_declares_its_parameters_and_a_job_sets_them() {
    let o = studio(&["plugins", "--json"]);
    let all: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let smooth = all.as_array().unwrap().iter().find(|p| p["id"] == "studio.smooth").unwrap();
    let names: Vec<&str> = smooth["params"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert!(names.starts_with(&["passes", "strength"]) && names.contains(&"falloff"), "{names:?}");
    let dir = tempfile::tempdir().unwrap();
    let script = job(dir.path());
    let text = std::fs::read_to_string(&script).unwrap();
    let set = |deformer: &str| {
        std::fs::write(&script, text.replace("deformer: \"studio.smooth\"", deformer)).unwrap();
        studio(&["run", script.to_str().unwrap(), "--out", dir.path().join("out").to_str().unwrap()])
    };
    let o = set("deformer: #{ id: \"studio.smooth\", passes: 4, falloff: 0.6 }");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.path().join("out/report.json")).unwrap()).unwrap();
    assert_eq!(report["parameters"]["deformer_params"]["passes"], 4.0);
    assert_eq!(report["parameters"]["deformer_params"]["falloff"], 0.6);
    let o = set("deformer: #{ id: \"studio.smooth\", pases: 4 }");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("unknown parameter `pases`") && e.contains("did you mean `passes`?"), "{e}");
    let o = set("deformer: #{ id: \"studio.smooth\", strength: 2 }");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("`strength` is 2") && e.contains("0.001 to 1"), "{e}");
}

#[test]
fn the_monitor_runs_the_studio_job() {
    let dir = tempfile::tempdir().unwrap();
    let script = job(dir.path());
    let monitor = Monitor::start(&studio_plugin::app(), vec![(script, dir.path().join("out"))], LiveOptions::default()).unwrap();
    let mut h = Harness::builder().with_size([1400.0, 900.0]).build_ui_state(|ui, m: &mut Monitor| m.ui(ui), monitor);
    let end = Instant::now() + Duration::from_secs(120);
    while !matches!(h.state().status()[0].phase, Phase::Ready | Phase::Failed) {
        assert!(Instant::now() < end, "the job did not run");
        std::thread::sleep(Duration::from_millis(20));
        h.step();
    }
    let s = &h.state().status()[0];
    assert_eq!(s.phase, Phase::Ready, "{:?}", s.error);
    let o = s.last.as_ref().unwrap();
    assert_eq!((o.job.strategy.as_str(), o.job.deformer.as_str()), ("studio.even", "studio.smooth"));
    assert!(o.result.regions.iter().all(|r| r.result.landmark_sq_px < 1e-3));
}
