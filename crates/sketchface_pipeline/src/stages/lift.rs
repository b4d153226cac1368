//! Lift: each region's stroke tidied (hooks, overshoots, gaps), resampled
//! and lifted onto the lifting surface (`Caches::surface`, `Caches::lifted`).

use std::sync::Arc;

use sketchface_core::{LiftedStroke, Result, Stroke, Vec3};
use sketchface_lift::Surface;

use super::caches::{Caches, LiftKey, SurfaceKey};
use crate::{Job, RegionJob};

/// The strokes as the method uses them, one per (effective) region.
pub struct Lifted {
    /// Resampled and lifted onto the lifting surface.
    pub strokes: Vec<LiftedStroke>,
    /// As drawn, tidied (hooks, overshoots, gaps), with the notes of what
    /// was done.
    pub drawn: Vec<(Stroke, Vec<String>)>,
}

/// Lifts every region's stroke (tidied first: hooks dropped, for closed
/// chains an overshoot trimmed or a small gap closed, each decision noted).
///
/// # Errors
/// A region whose landmarks are not visible, or whose stroke cannot be
/// lifted.
pub fn lift(caches: &mut Caches, job: &Job, regions: &[RegionJob]) -> Result<Lifted> {
    let (key, surface) = lifting_surface(caches, job)?;
    let mut strokes = Vec::with_capacity(regions.len());
    let mut drawn = Vec::with_capacity(regions.len());
    for r in regions {
        let lift_key = LiftKey {
            surface: key.clone(),
            stroke: r.stroke.clone(),
            notes: r.notes.clone(),
            chain: r.chain.vertices.clone(),
            closed: r.chain.closed,
            samples: job.samples,
            camera: job.camera.clone(),
        };
        if let Some((k, d, l)) = caches.lifted.get(&r.name)
            && *k == lift_key
        {
            drawn.push(d.clone());
            strokes.push(l.clone());
            continue;
        }
        let (tidied, lifted) = lift_region(job, &surface, r)?;
        caches.lifted.insert(r.name.clone(), (lift_key, tidied.clone(), lifted.clone()));
        drawn.push(tidied);
        strokes.push(lifted);
    }
    Ok(Lifted { strokes, drawn })
}

/// The lifting BVH, from the cache when the rig and surface are the same.
fn lifting_surface(caches: &mut Caches, job: &Job) -> Result<(SurfaceKey, Arc<Surface>)> {
    let rig = &job.rig;
    let key = SurfaceKey { rig: caches.rig_key(), subset: job.lifting_surface.clone() };
    if let Some((k, s)) = &caches.surface
        && *k == key
    {
        return Ok((key, s.clone()));
    }
    // On the welded surface, so a surface named by file vertices keeps the
    // triangles that use their split copies.
    let lifting = job.lifting_surface.as_ref().map(|s| rig.representatives(s));
    let s = Arc::new(Surface::new(&rig.neutral.positions, rig.method_topology().triangles(), lifting.as_deref())?);
    caches.surface = Some((key.clone(), s.clone()));
    Ok((key, s))
}

/// One region's stroke tidied (with its notes) and lifted.
fn lift_region(job: &Job, surface: &Surface, r: &RegionJob) -> Result<((Stroke, Vec<String>), LiftedStroke)> {
    let p0 = &job.rig.neutral.positions;
    let current: Vec<Vec3> = r.chain.vertices.iter().map(|&v| p0[v as usize]).collect();
    let (stroke, mut notes) = sketchface_core::tidy::tidy_for_chain(&r.stroke, r.chain.closed);
    notes.splice(0..0, r.notes.iter().cloned());
    let pixels = sketchface_core::sketch::resample(&stroke.points, stroke.closed, job.samples);
    let (lifted, note) = sketchface_lift::lift_region(&r.name, surface, &job.camera, &pixels, stroke.closed, &current)?;
    notes.extend(note);
    Ok(((stroke, notes), lifted))
}
