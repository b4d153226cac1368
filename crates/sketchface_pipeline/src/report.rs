//! What a run's report says beyond its metrics: each mesh's face error
//! against the expression the strokes were drawn from. (`report.png` is
//! drawn by `sketchface_outputs`.)

use sketchface_core::Vec3;

use crate::{Job, JobResult};

/// Mean 3D distance of the neutral, F1's result and the final mesh to the
/// expression the strokes were drawn from (over the ROI, else every
/// vertex), in the rig's unit; `None` without a truth.
pub fn face_errors(job: &Job, result: &JobResult) -> Option<[f64; 3]> {
    let truth = job.truth.as_ref().filter(|t| t.len() == job.rig.shapes.len())?;
    let expected = job.rig.evaluate(truth);
    let roi = job.roi.as_deref();
    let e = |p: &[Vec3]| sketchface_eval::error_3d(p, &expected, roi).0;
    Some([e(&job.rig.neutral.positions), e(&result.f1_positions), e(&result.positions)])
}
