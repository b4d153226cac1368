//! F2: from `B_tmp`, the landmarks moved exactly onto their pins by the
//! job's deformer (prepared once per rig, deformer, parameters,
//! constrained set and ROI: `Caches::f2`), then F2's folds against F1
//! repaired locally (`Job::repair`).

use std::time::Instant;

use sketchface_core::{DeformSetup, Deformer, Error, Result, Vec3};

use super::caches::{Caches, F2Key};
use super::fit::Fitted;
use super::search::Landmarks;
use super::settle::Settled;
use crate::Job;

/// F2's answer.
pub struct Deformed {
    pub positions: Vec<Vec3>,
    /// Whether the factorisation came from the cache.
    pub cached: bool,
    pub prepare_ms: f64,
    pub solve_ms: f64,
}

/// F2 with `deformer` (the job's, resolved by the run).
///
/// # Errors
/// A deformer that cannot prepare or solve.
pub fn deform(
    caches: &mut Caches,
    deformer: &dyn Deformer,
    job: &Job,
    landmarks: &Landmarks,
    fitted: &Fitted,
    settled: &Settled,
) -> Result<Deformed> {
    let t = Instant::now();
    let key = F2Key {
        rig: caches.rig_key(),
        deformer: deformer.id().to_owned(),
        constrained: landmarks.all.clone(),
        roi: job.roi.clone(),
        params: serde_json::to_string(&job.deformer_params).unwrap_or_default(),
    };
    let cached = caches.f2.contains_key(&key);
    if !cached {
        let setup = DeformSetup { rig: &job.rig, constrained: &landmarks.all, roi: job.roi.as_deref(), params: &job.deformer_params };
        caches.f2.insert(key.clone(), deformer.prepare(&setup)?);
    }
    let prepare_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let prepared = caches.f2.get(&key).ok_or_else(|| Error::invalid("job", "F2 was not prepared", "report this bug"))?;
    let mut positions = if job.preview_of.is_some() {
        prepared.solve_preview(&fitted.positions, &settled.pins, Some(&fitted.weights))?.positions
    } else {
        prepared.solve(&fitted.positions, &settled.pins, Some(&fitted.weights))?.positions
    };
    if job.repair > 0 {
        repair_folds(job, landmarks, &fitted.positions, &mut positions)?;
    }
    Ok(Deformed { positions, cached, prepare_ms, solve_ms: t.elapsed().as_secs_f64() * 1e3 })
}

/// [`Job::repair`]: F2's folds against F1 (`b_tmp`) repaired on the
/// method's (welded) mesh, inside the ROI, landmarks held; copies follow.
/// A preview tries the narrowest patch only (2 rings: what mends most
/// folds, BENCHMARKS.md) with 3 ARAP steps rather than 10 (the same folds
/// on the truth set), so a fold nothing mends does not slow the drag.
fn repair_folds(job: &Job, landmarks: &Landmarks, b_tmp: &[Vec3], positions: &mut [Vec3]) -> Result<()> {
    let rig = &job.rig;
    let roi = job.roi.as_ref().map(|r| rig.representatives(r));
    let mut movable = sketchface_geometry::vertex_mask(positions.len(), roi.as_deref());
    for &v in &landmarks.all {
        if let Some(m) = movable.get_mut(rig.representative(v) as usize) {
            *m = false;
        }
    }
    let preview = job.preview_of.is_some();
    sketchface_geometry::fold_repair::repair_folds(
        "F2's fold repair",
        rig.method_topology(),
        &rig.neutral.positions,
        b_tmp,
        positions,
        &movable,
        if preview { job.repair.min(2) } else { job.repair },
        if preview { 3 } else { 10 },
    )?;
    rig.spread_to_copies(positions);
    Ok(())
}
