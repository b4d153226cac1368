//! ICT's five-region job (examples/ict-surprised) on ICT subdivided by
//! midpoints, as a production-size rig: every quad into four, shapes
//! interpolated, the face area's vertices numbered first. Generated in
//! memory, never written. Prints, per level, each stage's time of a cold
//! run and the run's peak memory, then the growth exponents between levels.
//!
//! `cargo run --release -p sketchface_tools --example production_rigs -- 0 1 2 [solver=direct ...]`
//! (the levels, then any `deform.lse` parameters as `name=value`; ICT must be at
//! ../shared/data/ict-facekit or SKETCHFACE_ICT_DIR). After the cold run,
//! six warm edits move the mouth's stroke by half a pixel up and down.
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use sketchface::core::progress::NoProgress;
use sketchface::core::{Rig, RigReadOptions};

/// This process's peak resident memory since the last reset, in MB.
fn peak_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok()).unwrap_or(0.0) / 1024.0
}

fn rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status.lines().find(|l| l.starts_with("VmRSS:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok()).unwrap_or(0.0) / 1024.0
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (params, levels): (Vec<&String>, Vec<&String>) = args.iter().partition(|a| a.contains('='));
    let levels: Vec<usize> = levels.iter().map(|a| a.parse()).collect::<Result<_, _>>()?;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let registry = sketchface::App::default().registry().clone();
    let dir = std::env::var("SKETCHFACE_ICT_DIR").unwrap_or_else(|_| root.join("../shared/data/ict-facekit").display().to_string());
    let opts = RigReadOptions { neutral: Some("generic_neutral_mesh.obj".into()), ..Default::default() };
    let ict = sketchface::load_rig(&registry, &dir, &opts, &NoProgress)?;
    let mut rows = Vec::new();
    for &level in &levels {
        let t = Instant::now();
        let (mut rig, mut area) = (ict.clone(), 9409usize);
        for _ in 0..level {
            let (r, a) = sketchface_tools::subdivide::midpoints(&rig, area)?;
            (rig, area) = (r, a);
        }
        let generate = t.elapsed();
        let rig = Arc::new(rig);
        // The job and the rig script, with the face area's range as it is
        // numbered now.
        let tmp = std::env::temp_dir().join(format!("sketchface-production-{}-{level}", std::process::id()));
        std::fs::create_dir_all(tmp.join("rigs"))?;
        for f in ["job.rhai", "strokes.svg"] {
            std::fs::copy(root.join("examples/ict-surprised").join(f), tmp.join(f))?;
        }
        let script = std::fs::read_to_string(root.join("scripts/rigs/ict.rhai"))?.replace("range(0, 9409)", &format!("range(0, {area})"));
        std::fs::write(tmp.join("rigs/ict.rhai"), script)?;
        let t = Instant::now();
        let mut loaded = sketchface_script::load_job(&tmp.join("job.rhai"), Arc::new(AtomicBool::new(false)))?;
        let mut rigs = |_: &str, _: Option<&str>| -> sketchface::core::Result<Arc<Rig>> { Ok(rig.clone()) };
        let mut job = sketchface_script::build_job(&mut loaded, &registry, &mut rigs)?;
        for (k, v) in params.iter().filter_map(|kv| kv.split_once('=')) {
            let value = match v.parse() {
                Ok(x) => sketchface::core::ParamValue::Number(x),
                Err(_) => sketchface::core::ParamValue::Text(v.into()),
            };
            job.deformer_params = job.deformer_params.clone().with(k, value);
        }
        let build = t.elapsed();
        std::fs::remove_dir_all(&tmp)?;
        let before = rss_mb();
        // Reset the peak to what is resident now (Linux: clear_refs 5).
        let _ = std::fs::write("/proc/self/clear_refs", "5");
        let mut session = sketchface_pipeline::Session::new(sketchface::App::default().registry().clone());
        let t = Instant::now();
        let run = session.run(&job, &NoProgress)?;
        let total = t.elapsed();
        let peak = peak_mb();
        // Warm edits: the mouth's stroke moved by half a pixel, up and down.
        let mut warm = job.clone();
        let mut edits: Vec<(f64, f64)> = (0..6)
            .map(|k| {
                for p in &mut warm.regions[0].stroke.points {
                    p.y += if k % 2 == 0 { 0.5 } else { -0.5 };
                }
                let t = Instant::now();
                let r = session.run(&warm, &NoProgress)?;
                Ok((t.elapsed().as_secs_f64() * 1e3, r.timings.f2_solve_ms))
            })
            .collect::<Result<_, Box<dyn std::error::Error>>>()?;
        edits.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (warm_run, warm_f2) = edits[edits.len() / 2];
        let tm = &run.timings;
        println!(
            "level {level}: {} vertices ({area} in the face area); generated in {generate:.1?}; job built (chain walks) in {build:.1?}",
            rig.neutral.vertex_count()
        );
        println!(
            "  cold run {total:.1?}: lift {:.1} ms, correspond {:.1}, F1 {:.1}, F2 prepare {:.1}, F2 solve {:.1}, metrics {:.1}; memory {before:.0} MB before the run, peak {peak:.0} MB",
            tm.lift_ms, tm.correspond_ms, tm.f1_ms, tm.f2_prepare_ms, tm.f2_solve_ms, tm.metrics_ms
        );
        println!(
            "  warm edit (median of 6, the mouth's stroke moved 0.5 px): run {warm_run:.1} ms, F2 solve {warm_f2:.1} ms; peak since the cold run began {:.0} MB",
            peak_mb()
        );
        let f2_mean_px: f64 = run.regions.iter().map(|r| r.result.chain_to_stroke_mean_px).sum::<f64>() / run.regions.len().max(1) as f64;
        println!("  result: mean chain-to-stroke distance {f2_mean_px:.3} px");
        rows.push((
            rig.neutral.vertex_count() as f64,
            [
                build.as_secs_f64() * 1e3,
                tm.lift_ms,
                tm.correspond_ms,
                tm.f1_ms,
                tm.f2_prepare_ms,
                tm.f2_solve_ms,
                tm.metrics_ms,
                total.as_secs_f64() * 1e3,
                peak - before,
                warm_run,
                warm_f2,
            ],
        ));
    }
    let names =
        ["job build", "lift", "correspond", "F1", "F2 prepare", "F2 solve", "metrics", "run", "run's memory", "warm run", "warm F2 solve"];
    for w in rows.windows(2) {
        let (n0, a) = &w[0];
        let (n1, b) = &w[1];
        let exps: Vec<String> =
            names.iter().zip(a.iter().zip(b)).map(|(name, (x, y))| format!("{name} n^{:.2}", (y / x).ln() / (n1 / n0).ln())).collect();
        println!("growth {n0} -> {n1} vertices: {}", exps.join(", "));
    }
    Ok(())
}
