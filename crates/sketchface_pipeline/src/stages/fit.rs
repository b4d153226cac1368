//! F1: the blendshape weights whose landmarks reach the assignment. With
//! rays (default) each landmark is held to the camera ray through its
//! pixel and F1 decides depth (the fit prepared once per rays, in
//! `Caches::fit`); the paper's modes fit the 3D targets (lifted onto the
//! neutral, or lifted again onto F1's result).

use sketchface_core::{Fit, FitSetup, FitTargets, Result, Vec2, Vec3};
use sketchface_lift::{DepthMode, Surface};

use super::caches::Caches;
use super::schedule::Assignment;
use super::search::{Landmarks, SearchFit};
use crate::Job;

/// F1's answer.
pub struct Fitted {
    pub weights: Vec<f64>,
    /// `B_tmp = B(weights)`.
    pub positions: Vec<Vec3>,
    /// Per landmark, the pixel it was fitted to (the assignment's).
    pub pixels: Vec<Vec2>,
    /// The paper's modes: per landmark, the 3D point it was fitted to
    /// (F2 pins it there). `None` with rays, where settling decides.
    pub points: Option<Vec<Vec3>>,
}

/// The camera rays through `pixels`: origins and unit directions.
pub fn rays(job: &Job, pixels: &[Vec2]) -> (Vec<Vec3>, Vec<Vec3>) {
    pixels.iter().map(|q| job.camera.ray(q)).map(|r| (r.origin, r.direction)).unzip()
}

/// F1 for the assignment.
///
/// # Errors
/// When F1 fails (non-finite targets) or a surface cannot be built.
pub fn fit(
    caches: &mut Caches,
    f: &dyn Fit,
    job: &Job,
    landmarks: &Landmarks,
    search: &SearchFit,
    assignment: &Assignment,
) -> Result<Fitted> {
    let rig = &job.rig;
    let all = &landmarks.all;
    let targets = &assignment.targets;
    let pixels = assignment.pixels.clone();
    let (weights, points) = match job.depth {
        DepthMode::Rays => {
            let (origins, directions) = rays(job, &pixels);
            let targets = FitTargets::Rays { origins: &origins, directions: &directions };
            let prepared = caches.fit(f, &FitSetup { rig, landmarks: all, targets, params: &job.f1_params })?;
            (prepared.solve(&vec![Vec3::zeros(); all.len()], None)?, None)
        }
        DepthMode::Neutral => (search.joint.solve(targets, None)?, Some(targets.clone())),
        DepthMode::Relift => {
            let mut w = search.joint.solve(targets, None)?;
            let mut t3 = targets.clone();
            for _ in 0..2 {
                let tmp = rig.evaluate(&w);
                let lifting = job.lifting_surface.as_ref().map(|s| rig.representatives(s));
                let s = Surface::new(&tmp, rig.method_topology().triangles(), lifting.as_deref())?;
                t3 = t3.iter().map(|p| s.cast(&job.camera.ray(&job.camera.project(p).0)).map_or(*p, |h| h.point)).collect();
                w = search.joint.solve(&t3, None)?;
            }
            (w, Some(t3))
        }
    };
    let positions = rig.evaluate(&weights);
    Ok(Fitted { weights, positions, pixels, points })
}
