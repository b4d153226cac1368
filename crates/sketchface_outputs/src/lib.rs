//! A run's outputs: `result.obj`, `result.glb` (the rig with the result as
//! a new morph target `sketch`), `weights.json`, `report.json` and
//! `report.png`, written through the registry's mesh IO (`io.obj`,
//! `io.gltf`) and [`report`]'s renders, atomically, one run's set at a time.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use sketchface_core::{Error, Registry, Result};
use sketchface_eval::Distortion;
use sketchface_pipeline::{Job, JobResult, RegionResult, Timings};

pub mod report;

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Report of a run, as `report.json`.
#[derive(Serialize)]
struct Report<'a> {
    regions: &'a [RegionResult],
    distortion: &'a Distortion,
    timings: &'a Timings,
    f2_cached: bool,
    parameters: serde_json::Value,
    /// Mean 3D distance to the expression the strokes were drawn from
    /// (`truth.json`), for the neutral, F1 alone and the result.
    #[serde(skip_serializing_if = "Option::is_none")]
    face_error: Option<serde_json::Value>,
    report_png: &'static str,
}

/// Writes `result.obj`, `result.glb` (the rig with the result as a new morph
/// target `sketch`), `weights.json`, `report.json` and `report.png` into
/// `dir`. The four data files are made in memory, then each is written
/// atomically; report.png (rendered meanwhile) follows them, also
/// atomically. A failure while making the data files leaves all earlier
/// outputs in place, and no file is ever half-written. The folder is locked
/// (`.sketchface.lock`, an advisory lock) while the set is written, so two
/// runs writing it at once leave one run's set whole.
///
/// # Errors
/// [`Error::Io`] when the folder or a file cannot be written.
pub fn write_outputs(registry: &Registry, job: &Job, result: &JobResult, dir: &Path) -> Result<()> {
    write_outputs_timed(registry, job, result, dir).map(|_| ())
}

/// How long [`write_outputs_timed`] took.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct OutputTimes {
    /// Until result.obj, result.glb, weights.json and report.json were
    /// written.
    pub core_ms: f64,
    /// From then until report.png was written.
    pub png_ms: f64,
}

/// [`write_outputs`], the four data files first and report.png after them
/// (its three renders take longest), with the time each part took.
///
/// # Errors
/// As [`write_outputs`].
pub fn write_outputs_timed(registry: &Registry, job: &Job, result: &JobResult, dir: &Path) -> Result<OutputTimes> {
    write_outputs_waiting(registry, job, result, dir, &|_| {})
}

/// [`write_outputs_timed`], calling `waiting` (with the lock file) when
/// another run holds the folder, before waiting for it: `run` says so, and
/// a test knows the writer is blocked.
///
/// # Errors
/// As [`write_outputs`].
pub fn write_outputs_waiting(
    registry: &Registry,
    job: &Job,
    result: &JobResult,
    dir: &Path,
    waiting: &dyn Fn(&Path),
) -> Result<OutputTimes> {
    let t = Instant::now();
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, "cannot create the output folder", e))?;
    // One run writes the set at a time: two runs into the same folder leave
    // one run's five files, never a mix.
    let lock_path = dir.join(".sketchface.lock");
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .map_err(|e| Error::io(&lock_path, "cannot open the output folder's lock", e))?;
    match lock.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            waiting(&lock_path);
            lock.lock().map_err(|e| Error::io(&lock_path, "cannot lock the output folder", e))?;
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(Error::io(&lock_path, "cannot lock the output folder", e)),
    }
    {
        let [obj, glb, weights, report] = encode_outputs(registry, job, result)?;
        // Each file is written to a temporary, synced and renamed; the syncs
        // wait on the disk, so the four go at once.
        let files = [("result.obj", &obj), ("result.glb", &glb), ("weights.json", &weights), ("report.json", &report)];
        std::thread::scope(|w| {
            let writes: Vec<_> = files
                .iter()
                .map(|(file, bytes)| w.spawn(move || sketchface_core::atomic::write_bytes_atomic(&dir.join(file), bytes)))
                .collect();
            writes.into_iter().try_for_each(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
        })?;
        let core_ms = ms(t);
        // Then the report's renders (one thread a panel), with the cores
        // to themselves.
        let t = Instant::now();
        let png = sketchface_render::png_bytes(&report::render(job, result))?;
        sketchface_core::atomic::write_bytes_atomic(&dir.join("report.png"), &png)?;
        Ok(OutputTimes { core_ms, png_ms: ms(t) })
    }
}

/// What `report.json` holds, as a value: per region the paper's error and
/// chain/stroke distances for F1 alone and for the result, distortion,
/// timings, parameters, and the face error when the truth is known.
///
/// # Errors
/// Only if a value cannot be serialised (a bug).
pub fn report_value(job: &Job, result: &JobResult) -> Result<serde_json::Value> {
    let rig = &job.rig;
    let parameters = serde_json::json!({
        "strategy": job.strategy, "strategy_params": job.strategy_params,
        "f1_params": job.f1_params, "deformer": job.deformer, "deformer_params": job.deformer_params,
        "depth": format!("{:?}", job.depth).to_lowercase(), "samples": job.samples,
        "camera": job.camera,
        "unit": rig.unit, "length_scale": rig.length_scale(),
    });
    let face_error = sketchface_pipeline::report::face_errors(job, result)
        .map(|[n, f, r]| serde_json::json!({ "neutral": n, "f1": f, "result": r, "unit": rig.unit, "over": if job.roi.is_some() { "roi" } else { "all vertices" } }));
    let report = Report {
        regions: &result.regions,
        distortion: &result.distortion,
        timings: &result.timings,
        f2_cached: result.f2_cached,
        parameters,
        face_error,
        report_png: "neutral | F1 only | final, strokes in orange, landmark chains in cyan; labelled, with each region's paper's error and the face error against truth.json",
    };
    serde_json::to_value(&report).map_err(|e| Error::invalid("writing outputs", e.to_string(), "report this bug"))
}

fn encode_outputs(registry: &Registry, job: &Job, result: &JobResult) -> Result<[Vec<u8>; 4]> {
    let rig = &job.rig;
    // result.obj beside the rest (result.glb is the other large one): the
    // two cores each take one.
    std::thread::scope(|s| {
        let obj_io = registry.mesh_io("io.obj")?;
        let glb_io = registry.mesh_io("io.gltf")?;
        let obj = s.spawn(move || {
            let mesh = sketchface_core::Mesh::new("result", result.positions.clone(), std::sync::Arc::clone(&rig.neutral.topology))?;
            obj_io.mesh_bytes("result", &mesh)
        });
        let mut name = "sketch".to_owned();
        while rig.shape_index(&name).is_some() {
            name.push('_');
        }
        let sketch = sketchface_core::Shape::from_target(
            name,
            &rig.neutral.positions,
            &result.positions,
            sketchface_core::rig::default_delta_epsilon(&rig.neutral),
        );
        // A glTF rig's own file with the result as one more target on each
        // mesh with shapes (nodes, skins, materials kept); else the rig with
        // the result as one more shape, without copying the rig.
        let glb = glb_io.rig_bytes_with(rig, std::slice::from_ref(&sketch))?;
        let weights: std::collections::BTreeMap<&str, f64> =
            rig.shapes.iter().zip(&result.weights).map(|(s, &w)| (s.name.as_str(), w)).collect();
        let json = |v: &serde_json::Value| {
            serde_json::to_vec_pretty(v).map_err(|e| Error::invalid("writing outputs", e.to_string(), "report this bug"))
        };
        let weights = json(&serde_json::json!({ "weights": weights }))?;
        let value = report_value(job, result)?;
        let report = json(&value)?;
        let obj = obj.join().unwrap_or_else(|p| std::panic::resume_unwind(p))?;
        Ok([obj, glb, weights, report])
    })
}

#[cfg(test)]
mod tests;
