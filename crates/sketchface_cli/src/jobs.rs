//! `sketchface run` and `sketchface eval`: Rhai job scripts end to end.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};
use sketchface_core::{Rig, RigReadOptions};
use sketchface_pipeline::{Job, JobResult, Session};

/// Rigs loaded so far, by path and neutral.
#[derive(Default)]
pub struct Rigs(HashMap<(String, Option<String>), Arc<Rig>>);

impl Rigs {
    pub fn get(&mut self, path: &str, neutral: Option<&str>) -> sketchface_core::Result<Arc<Rig>> {
        let key = (path.to_owned(), neutral.map(str::to_owned));
        if let Some(r) = self.0.get(&key) {
            return Ok(Arc::clone(r));
        }
        let opts = RigReadOptions { neutral: neutral.map(str::to_owned), ..Default::default() };
        let bar = crate::progress::Bar::new();
        let rig = sketchface::load_rig(&sketchface::default_registry(), path, &opts, &bar);
        bar.finish();
        let rig = Arc::new(rig?);
        self.0.insert(key, Arc::clone(&rig));
        Ok(rig)
    }
}

/// Loads and runs one job script.
pub fn run_job(path: &Path, rigs: &mut Rigs, session: &mut Session) -> Result<(Job, JobResult)> {
    let mut loaded = sketchface_script::load_job(path, Arc::new(AtomicBool::new(false)))?;
    let registry = sketchface::default_registry();
    let job = sketchface_script::build_job(&mut loaded, &registry, &mut |p, n| rigs.get(p, n))
        .with_context(|| format!("building the job {}", path.display()))?;
    let bar = crate::progress::Bar::new();
    let result = session.run(&job, &bar);
    bar.finish();
    let result = result.with_context(|| format!("running {}", path.display()))?;
    Ok((job, result))
}

fn default_out(job: &Path) -> PathBuf {
    let stem = job.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "job".into());
    job.parent().unwrap_or(Path::new(".")).join(format!("{stem}-out"))
}

/// `sketchface run`.
pub fn run(job: &Path, out: Option<PathBuf>) -> Result<()> {
    let mut rigs = Rigs::default();
    let mut session = Session::new(sketchface::default_registry());
    let (j, r) = run_job(job, &mut rigs, &mut session)?;
    let out = out.unwrap_or_else(|| default_out(job));
    sketchface_pipeline::write_outputs(&j, &r, &out).with_context(|| format!("writing {}", out.display()))?;
    print_table(&[(job.display().to_string(), r.clone())]);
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

/// `sketchface eval`.
pub fn eval(jobs: &[PathBuf], json: bool) -> Result<()> {
    let mut rigs = Rigs::default();
    let mut session = Session::new(sketchface::default_registry());
    let mut rows = Vec::new();
    for j in jobs {
        let (_, r) = run_job(j, &mut rigs, &mut session)?;
        rows.push((j.display().to_string(), r));
    }
    if json {
        let v: Vec<serde_json::Value> = rows
            .iter()
            .map(|(name, r)| serde_json::json!({ "job": name, "regions": r.regions, "distortion": r.distortion, "timings": r.timings }))
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_table(&rows);
    }
    Ok(())
}
