//! Settle: with rays and `Job::settle`, each landmark pinned where it
//! meets its stroke with the least motion from F1's result (bunched ones
//! spread to `Job::min_gap` of their share), at the point of its ray
//! nearest `B_tmp`: the pins F2 moves the landmarks to.

use sketchface_core::{Vec2, Vec3};

use super::fit::{Fitted, rays};
use super::lift::Lifted;
use super::schedule::Assignment;
use super::search::Landmarks;
use crate::{Job, RegionJob};

/// Where F2 pins each landmark.
pub struct Settled {
    /// Per landmark, its pixel on its stroke.
    pub pixels: Vec<Vec2>,
    /// Per landmark, the 3D point F2 pins it to.
    pub pins: Vec<Vec3>,
}

/// The landmarks settled on their strokes. The paper's modes pin each to
/// the point F1 fitted it to.
pub fn settle(
    job: &Job,
    regions: &[RegionJob],
    landmarks: &Landmarks,
    lifted: &Lifted,
    assignment: &Assignment,
    fitted: &Fitted,
) -> Settled {
    let mut pixels = fitted.pixels.clone();
    if let Some(points) = &fitted.points {
        return Settled { pixels, pins: points.clone() };
    }
    let tmp = &fitted.positions;
    if job.settle {
        for (k, r) in regions.iter().enumerate() {
            let c = &assignment.found[k];
            let seen: Vec<Vec2> = r.chain.vertices.iter().map(|&v| job.camera.project(&tmp[v as usize]).0).collect();
            let l = &lifted.strokes[k];
            let (_, px) = sketchface_correspond::settle_spaced(&l.pixels, l.closed, &c.stroke_positions, &seen, r.partial, job.min_gap);
            pixels[landmarks.offsets[k]..landmarks.offsets[k] + px.len()].copy_from_slice(&px);
        }
    }
    let (origins, dirs) = rays(job, &pixels);
    // Each landmark goes to the point of its ray nearest to B_tmp.
    let pins =
        landmarks.all.iter().enumerate().map(|(k, &v)| origins[k] + dirs[k] * (tmp[v as usize] - origins[k]).dot(&dirs[k])).collect();
    Settled { pixels, pins }
}
