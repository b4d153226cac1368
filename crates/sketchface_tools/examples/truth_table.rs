//! The truth set as one table, one column group per variant (strategy,
//! prior, deformer settings): per example, the face error (cm, mean 3D
//! distance over the ROI to the expression the strokes were drawn from) of
//! the neutral, F1 alone and the result, the weights' error (Euclidean
//! distance to the true weight vector), how far the landmarks' final
//! targets lie from where the truth puts them on screen (px), the chains'
//! mean distance to their strokes (px), the triangles F2 folds relative to
//! F1 (in brackets those whose corners are all landmarks), the largest
//! relative edge-length change against F1, the smoothness (95th percentile /
//! largest change of the discrete mean curvature, 1/cm: F1's own against
//! the neutral, and F2's against F1; F2 should bend the face no more than
//! F1 did), the correspondence time (ms) and F2's time (ms:
//! prepare + solve of a cold run; the solve of a second, warm run). An `oracle` column fits F1 to the true 2D
//! positions of the chain vertices (what a perfect correspondence would
//! give). With `FOLDS=1` in the environment, each all-landmark fold is
//! printed with its screen area and normal under F1 and in the result.
//!
//! `cargo run --release -p sketchface_tools --example truth_table -- [VARIANT ..] -- examples/truth-*/job.rhai`
//!
//! A variant is `name:key=value,key=value`; keys `strategy` (a
//! correspondence strategy), `beta`, `rounds`, `stride`, `seeds` (the
//! strategy's), `prior`, `sparsity`, `alpha` (F1), `deform.lse` keys
//! prefixed `f2.` (`f2.refine`, `f2.falloff`, `f2.rim`, ...), `settle`
//! (true/false), `min_gap`, `repair`, `search` (screen/lifted), `samples` and `deformer`. Without variants:
//! `default` (the job as written).
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface::core::progress::NoProgress;
use sketchface::core::{ParamValue, RigReadOptions, Vec3};
use sketchface_deform_dmb::{Dmb, DmbOptions};
use sketchface_pipeline::{Job, Session};

struct Variant {
    name: String,
    settings: Vec<(String, String)>,
}

fn value(v: &str) -> ParamValue {
    if let Ok(b) = v.parse::<bool>() {
        return ParamValue::Bool(b);
    }
    v.parse::<f64>().map_or_else(|_| ParamValue::Text(v.to_owned()), ParamValue::Number)
}

fn apply(job: &Job, v: &Variant) -> Job {
    let mut job = job.clone();
    for (k, val) in &v.settings {
        match k.as_str() {
            "strategy" => job.strategy = val.clone(),
            "deformer" => job.deformer = val.clone(),
            "settle" => job.settle = val == "true",
            "min_gap" => job.min_gap = val.parse().unwrap_or(job.min_gap),
            "repair" => job.repair = val.parse().unwrap_or(job.repair),
            "search" => job.search_on_screen = val == "screen",
            "samples" => job.samples = val.parse().unwrap_or(job.samples),
            "beta" | "rounds" | "stride" | "seeds" => job.strategy_params = job.strategy_params.clone().with(k, value(val)),
            "prior" | "sparsity" | "alpha" => job.f1_params = job.f1_params.clone().with(k, value(val)),
            other => {
                let key = other.strip_prefix("f2.").unwrap_or(other);
                job.deformer_params = job.deformer_params.clone().with(key, value(val));
            }
        }
    }
    job
}

fn weights_error(w: &[f64], truth: &[f64]) -> f64 {
    w.iter().zip(truth).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt()
}

/// F1 fitted to the true screen positions of every chain vertex.
fn oracle(job: &Job, truth: &[f64]) -> Result<(f64, f64), Box<dyn std::error::Error>> {
    let rig = &job.rig;
    let posed = rig.evaluate(truth);
    let all: Vec<u32> = job.regions.iter().flat_map(|r| r.chain.vertices.iter().copied()).collect();
    let rays: Vec<_> = all.iter().map(|&v| job.camera.ray(&job.camera.project(&posed[v as usize]).0)).collect();
    let origins: Vec<Vec3> = rays.iter().map(|r| r.origin).collect();
    let dirs: Vec<Vec3> = rays.iter().map(|r| r.direction).collect();
    let options = DmbOptions::from_params(rig, &job.f1_params)?;
    let w = Dmb::with_rays(rig, &all, &origins, &dirs, options)?.solve(&vec![Vec3::zeros(); all.len()], None)?.weights;
    let face = sketchface::eval::error_3d(&rig.evaluate(&w), &posed, job.roi.as_deref()).0;
    Ok((face, weights_error(&w, truth)))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let split = args.iter().position(|a| a == "--").unwrap_or(0);
    let mut variants: Vec<Variant> = args[..split]
        .iter()
        .map(|a| {
            let (name, rest) = a.split_once(':').unwrap_or((a, ""));
            let settings = rest
                .split(',')
                .filter(|s| !s.is_empty())
                .map(|s| {
                    let (k, v) = s.split_once('=').unwrap_or((s, ""));
                    (k.to_owned(), v.to_owned())
                })
                .collect();
            Variant { name: name.to_owned(), settings }
        })
        .collect();
    if variants.is_empty() {
        variants.push(Variant { name: "default".into(), settings: Vec::new() });
    }
    let jobs = &args[(split + 1).min(args.len())..];
    let registry = sketchface::App::default().registry().clone();
    let mut rig_cache: std::collections::HashMap<String, Arc<sketchface::core::Rig>> = Default::default();
    print!("| example | neutral |");
    for v in &variants {
        print!(
            " {0} oracle F1 | {0} F1 | {0} result | {0} weights err | {0} target px off | {0} chain px | {0} folds (at landmarks) | {0} max edge | {0} curv F1 vs neutral | {0} curv F2 vs F1 | {0} corr ms | {0} F2 cold / warm ms |",
            v.name
        );
    }
    println!();
    let mut sums = vec![[0.0f64; 7]; variants.len()];
    let mut worst = vec![0.0f64; variants.len()];
    let mut in_span = 0usize;
    for path in jobs {
        let mut loaded = sketchface_script::load_job(std::path::Path::new(path), Arc::new(AtomicBool::new(false)))?;
        let mut rigs = |p: &str, n: Option<&str>| {
            let key = format!("{p}|{n:?}");
            if let Some(r) = rig_cache.get(&key) {
                return Ok(r.clone());
            }
            let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
            let r = Arc::new(sketchface::load_rig(&registry, p, &opts, &NoProgress)?);
            rig_cache.insert(key, r.clone());
            Ok(r)
        };
        let job = sketchface_script::build_job(&mut loaded, &registry, &mut rigs)?;
        let truth = job.truth.clone().ok_or(format!("{path}: no truth.json"))?;
        // Past the rig's reach: weights beyond 1, or strokes scaled.
        let truth_file = std::path::Path::new(path).parent().unwrap_or(std::path::Path::new(".")).join("truth.json");
        let scaled = std::fs::read(&truth_file)
            .ok()
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
            .and_then(|v| v["stroke_scale"].as_f64())
            .is_some_and(|s| s != 1.0);
        let exaggerated = scaled || truth.iter().any(|&w| w > 1.0);
        if !exaggerated {
            in_span += 1;
        }
        let name = std::path::Path::new(path).parent().and_then(|p| p.file_name()).map_or(path.clone(), |n| n.to_string_lossy().into());
        let mut row = format!("| {name} |");
        for (k, v) in variants.iter().enumerate() {
            let job = apply(&job, v);
            let mut session = Session::new(sketchface::App::default().registry().clone());
            let r = session.run(&job, &NoProgress)?;
            let cold = r.timings.f2_prepare_ms + r.timings.f2_solve_ms;
            let warm = session.run(&job, &NoProgress)?.timings.f2_solve_ms;
            let topo = &job.rig.neutral.topology;
            let roi = job.roi.as_deref();
            let chains: Vec<u32> = job.regions.iter().flat_map(|g| g.chain.vertices.iter().copied()).collect();
            let curv_f1 = sketchface::eval::curvature_change(topo, &job.rig.neutral.positions, &r.f1_positions, roi, &chains);
            let curv = sketchface::eval::curvature_change(topo, &r.f1_positions, &r.positions, roi, &chains);
            let by_region: Vec<String> = r.folds_by_region(&job).iter().map(|(n, c)| format!("{n} {c}")).collect();
            let [n, f1, res] = sketchface_pipeline::report::face_errors(&job, &r).ok_or("no face error")?;
            if k == 0 {
                row += &format!(" {n:.4} |");
            }
            let (of, _) = oracle(&job, &truth)?;
            let we = weights_error(&r.weights, &truth);
            let px = r.regions.iter().map(|g| g.result.chain_to_stroke_mean_px).sum::<f64>() / r.regions.len() as f64;
            let folds = r.distortion.flipped_triangles;
            let posed = job.rig.evaluate(&truth);
            // How far each landmark's final target lies from where the truth
            // puts that landmark on screen (the correspondence's error).
            let (mut off, mut count) = (0.0, 0usize);
            for (g, reg) in r.regions.iter().zip(&job.regions) {
                for (t, &v) in g.targets.iter().zip(&reg.chain.vertices) {
                    off += (job.camera.project(t).0 - job.camera.project(&posed[v as usize]).0).norm();
                    count += 1;
                }
            }
            let off = off / count.max(1) as f64;
            // Folds whose three corners are all landmarks: their place is
            // decided by the targets on the strokes, not by F2.
            let all: std::collections::HashSet<u32> = job.regions.iter().flat_map(|g| g.chain.vertices.iter().copied()).collect();
            let inside: Option<std::collections::HashSet<u32>> = job.roi.as_ref().map(|r| r.iter().copied().collect());
            let mut pinned = 0usize;
            for f in job.rig.neutral.topology.triangles() {
                if inside.as_ref().is_some_and(|i| !f.iter().all(|v| i.contains(v))) || !f.iter().all(|v| all.contains(v)) {
                    continue;
                }
                let nrm = |p: &[Vec3]| (p[f[1] as usize] - p[f[0] as usize]).cross(&(p[f[2] as usize] - p[f[0] as usize]));
                if nrm(&r.f1_positions).dot(&nrm(&r.positions)) < 0.0 {
                    pinned += 1;
                    if std::env::var_os("FOLDS").is_some() {
                        let area = |p: &[Vec3]| {
                            let q: Vec<_> = f.iter().map(|&v| job.camera.project(&p[v as usize]).0).collect();
                            (q[1] - q[0]).perp(&(q[2] - q[0]))
                        };
                        let fwd = job.camera.forward();
                        eprintln!(
                            "{name}: fold {f:?} screen area F1 {:.2} result {:.2}; normal . view F1 {:.3} result {:.3}",
                            area(&r.f1_positions),
                            area(&r.positions),
                            nrm(&r.f1_positions).normalize().dot(&fwd),
                            nrm(&r.positions).normalize().dot(&fwd)
                        );
                    }
                }
            }
            row += &format!(
                " {of:.4} | {f1:.4} | {res:.4} | {we:.3} | {off:.2} | {px:.3} | {folds} ({pinned}) {} | {:.2} | {:.3} / {:.2} | {:.3} / {:.2} | {:.0} | {cold:.0} / {warm:.1} |",
                by_region.join(", "),
                r.distortion.max_relative_edge_change,
                curv_f1.p95,
                curv_f1.max,
                curv.p95,
                curv.max,
                r.timings.correspond_ms
            );
            if !exaggerated {
                for (s, x) in sums[k].iter_mut().zip([of, f1, res, we, px, folds as f64, r.timings.correspond_ms]) {
                    *s += x;
                }
                worst[k] = worst[k].max(res);
            }
        }
        println!("{row}");
    }
    let n = in_span.max(1) as f64;
    for (k, v) in variants.iter().enumerate() {
        let s = sums[k];
        println!(
            "{}: in span ({in_span}): mean oracle {:.4}, F1 {:.4}, result {:.4} (worst {:.4}), weights err {:.3}, chain px {:.3}, folds {:.1}, corr {:.0} ms",
            v.name,
            s[0] / n,
            s[1] / n,
            s[2] / n,
            worst[k],
            s[3] / n,
            s[4] / n,
            s[5] / n,
            s[6] / n
        );
    }
    Ok(())
}
