//! `sketchface run` and `sketchface eval`: Rhai job scripts end to end.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};
use sketchface::App;
use sketchface_pipeline::{Job, JobResult, Session};

/// Loads and runs one job script.
pub fn run_job(app: &App, path: &Path, session: &mut Session) -> Result<(Job, JobResult)> {
    let mut loaded = sketchface_script::load_job(path, Arc::new(AtomicBool::new(false)))?;
    let bar = crate::progress::Bar::new();
    let job = sketchface_script::build_job(&mut loaded, app.registry(), &mut |p, n| app.rig(p, n, &bar))
        .with_context(|| format!("building the job {}", path.display()));
    bar.finish();
    let job = job?;
    let bar = crate::progress::Bar::new();
    let result = session.run(&job, &bar);
    bar.finish();
    let result = result.with_context(|| format!("running {}", path.display()))?;
    Ok((job, result))
}

use sketchface_live::default_out_dir as default_out;

/// `sketchface run`.
pub fn run(app: &App, job: &Path, out: Option<PathBuf>) -> Result<()> {
    let mut session = app.session();
    let (j, r) = run_job(app, job, &mut session)?;
    let out = out.unwrap_or_else(|| default_out(job));
    let waiting = |lock: &Path| eprintln!("waiting for another run to finish writing {} ({})", out.display(), lock.display());
    sketchface_outputs::write_outputs_waiting(app.registry(), &j, &r, &out, &waiting)
        .with_context(|| format!("writing {}", out.display()))?;
    print_table(&[(job.display().to_string(), r.clone())]);
    if let Some(w) = r.fold_warning(&j) {
        eprintln!("{w}");
    }
    println!("wrote {} in {:.0} ms", out.display(), r.timings.total_ms);
    Ok(())
}

fn print_table(rows: &[(String, JobResult)]) {
    println!("{:<32} {:<8} {:>16} {:>16} {:>10}", "job", "region", "F1 only (px²)", "F1+F2 (px²)", "mean px");
    for (name, r) in rows {
        for g in &r.regions {
            println!(
                "{:<32} {:<8} {:>16.1} {:>16.4} {:>10.3}",
                name, g.name, g.f1.landmark_sq_px, g.result.landmark_sq_px, g.result.chain_to_stroke_mean_px
            );
        }
    }
}

/// `sketchface eval`: the paper's comparison per region, then per job the
/// face error (mean 3D distance over the ROI to the expression of a
/// `truth.json` beside the job) of the neutral, F1 alone and the result, and
/// the triangles F2 folds relative to F1.
pub fn eval(app: &App, jobs: &[PathBuf], json: bool) -> Result<()> {
    let mut session = app.session();
    let mut rows = Vec::new();
    let mut faces = Vec::new();
    for j in jobs {
        let (job, r) = run_job(app, j, &mut session)?;
        faces.push((sketchface_pipeline::report::face_errors(&job, &r), job.rig.unit));
        rows.push((j.display().to_string(), r));
    }
    if json {
        let v: Vec<serde_json::Value> = rows
            .iter()
            .zip(&faces)
            .map(|((name, r), (f, unit))| {
                let face = f.map(|[n, f1, res]| serde_json::json!({ "neutral": n, "f1": f1, "result": res, "unit": unit }));
                serde_json::json!({ "job": name, "regions": r.regions, "distortion": r.distortion, "timings": r.timings, "face_error": face })
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_table(&rows);
        println!();
        println!("{:<40} {:>10} {:>10} {:>10} {:>5} {:>14}", "job", "neutral", "F1", "result", "unit", "folds F2 vs F1");
        for ((name, r), (f, unit)) in rows.iter().zip(&faces) {
            let cell = |k: usize| f.map_or("-".to_owned(), |e| format!("{:.4}", e[k]));
            println!("{:<40} {:>10} {:>10} {:>10} {:>5} {:>14}", name, cell(0), cell(1), cell(2), unit, r.distortion.flipped_triangles);
        }
    }
    Ok(())
}

/// Output folder of each job: `--out DIR` holds one folder per job (named
/// after the script's folder and name) when there are several.
pub fn out_dirs(jobs: &[PathBuf], out: Option<PathBuf>) -> Vec<(PathBuf, PathBuf)> {
    jobs.iter()
        .map(|j| {
            let dir = match &out {
                None => default_out(j),
                Some(o) if jobs.len() == 1 => o.clone(),
                Some(o) => {
                    let folder = j.parent().and_then(|p| p.file_name()).map(|n| n.to_string_lossy().into_owned());
                    let stem = j.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "job".into());
                    o.join(folder.map_or(stem.clone(), |f| format!("{f}-{stem}")))
                }
            };
            (j.clone(), dir)
        })
        .collect()
}

/// `sketchface watch`: runs the jobs, then again whenever their files
/// change, until interrupted (or, with `runs`, after that many finished or
/// failed runs in all: for tests and benchmarks).
pub fn watch(app: &App, jobs: &[PathBuf], out: Option<PathBuf>, runs: Option<u64>) -> Result<()> {
    for j in jobs {
        if !j.is_file() {
            anyhow::bail!("{}: no such job script\nfix: name an existing JOB.rhai", j.display());
        }
    }
    let dirs = out_dirs(jobs, out);
    let names: Vec<String> = jobs.iter().map(|j| j.display().to_string()).collect();
    let (tx, rx) = std::sync::mpsc::channel::<()>();
    let count = std::sync::atomic::AtomicU64::new(0);
    let _live = sketchface_live::Live::start(app, dirs.clone(), sketchface_live::LiveOptions::default(), move |e| {
        use sketchface_live::LiveEvent;
        let ended = match e {
            LiveEvent::Started { job, trigger } => {
                eprintln!("[{}] running ({trigger})", names[*job]);
                false
            }
            LiveEvent::Stage { .. } => false,
            LiveEvent::Finished { job, outcome } => {
                let l = &outcome.latency;
                // The square root of a region's summed squared error bounds
                // each of its landmarks' distances.
                let landmarks = outcome.result.regions.iter().map(|r| r.result.landmark_sq_px.sqrt()).fold(0.0, f64::max);
                let chains = outcome.result.regions.iter().map(|r| r.result.chain_to_stroke_max_px).fold(0.0, f64::max);
                println!(
                    "[{}] ok: {:?} in {:.0} ms (reload {:.0}, run {:.0}, write {:.0}, report.png {:.0} ms after the other outputs); landmarks within {:.3} px of their stroke points, chain polylines within {:.2} px of the strokes; outputs in {}{}",
                    names[*job],
                    outcome.redo,
                    l.total_ms,
                    l.reload_ms,
                    l.run_ms,
                    l.write_ms,
                    l.png_ms,
                    landmarks,
                    chains,
                    outcome.out_dir.as_ref().map_or_else(|| "-".into(), |d| d.display().to_string()),
                    outcome.result.fold_warning(&outcome.job).map_or_else(String::new, |w| format!("; {w}"))
                );
                true
            }
            LiveEvent::Failed { job, error } => {
                println!("[{}] FAILED (last good outputs kept): {error}", names[*job]);
                true
            }
            LiveEvent::WatchError { message } => {
                eprintln!("watch: {message}");
                false
            }
        };
        use std::io::Write;
        let _ = std::io::stdout().flush();
        if ended {
            let n = count.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
            if runs.is_some_and(|r| n >= r) {
                let _ = tx.send(());
            }
        }
    })?;
    eprintln!("watching {} job(s); Ctrl-C stops", jobs.len());
    // Ends when the run count is reached; otherwise waits for Ctrl-C.
    let _ = rx.recv();
    Ok(())
}
