//! Metrics: per region, the paper's measure and the chain/stroke distances
//! for F1 alone and for the result; the mesh's distortion against `B_tmp`
//! (the ROI's edges kept in `Caches::edges`).

use std::sync::Arc;

use sketchface_core::Vec3;
use sketchface_eval::Distortion;

use super::caches::Caches;
use super::fit::Fitted;
use super::lift::Lifted;
use super::schedule::Assignment;
use super::search::Landmarks;
use super::settle::Settled;
use crate::{Job, RegionJob, RegionResult};

/// What a run measured: each region's result and the distortion.
pub struct Measured {
    pub regions: Vec<RegionResult>,
    pub distortion: Distortion,
}

/// The stages' values a run measures.
pub struct Stages<'a> {
    pub lifted: Lifted,
    pub assignment: Assignment,
    pub fitted: &'a Fitted,
    pub settled: &'a Settled,
    /// The final mesh.
    pub positions: &'a [Vec3],
}

/// The run's measures.
pub fn metrics(caches: &mut Caches, job: &Job, regions: &[RegionJob], landmarks: &Landmarks, stages: Stages<'_>) -> Measured {
    let rig = &job.rig;
    let Stages { lifted, assignment, fitted, settled, positions } = stages;
    let mut out = Vec::with_capacity(regions.len());
    let Lifted { strokes, drawn } = lifted;
    for (k, ((r, c), (stroke, notes))) in regions.iter().zip(assignment.found).zip(drawn).enumerate() {
        let span = landmarks.span(k, r);
        let pixels = &settled.pixels[span.clone()];
        let at = |pos: &[Vec3]| -> Vec<Vec3> { r.chain.vertices.iter().map(|&v| pos[v as usize]).collect() };
        let metric =
            |pos: &[Vec3]| sketchface_eval::region_metrics(&job.camera, &at(pos), r.chain.closed, pixels, &stroke.points, stroke.closed);
        out.push(RegionResult {
            name: r.name.clone(),
            correspondence_energy: c.energy / rig.length_scale().powi(2),
            candidates: c.candidates,
            f1: metric(&fitted.positions),
            result: metric(positions),
            stroke_notes: notes,
            stroke_hits: strokes[k].hit.iter().filter(|&&h| h).count(),
            stroke_samples: strokes[k].hit.len(),
            // The 3D points F2 pinned the landmarks to.
            targets: settled.pins[span].to_vec(),
        });
    }
    let edges = match &caches.edges {
        Some((roi, edges)) if *roi == job.roi => Arc::clone(edges),
        _ => {
            let edges = Arc::new(sketchface_eval::roi_edges(&rig.neutral.topology, positions.len(), job.roi.as_deref()));
            caches.edges = Some((job.roi.clone(), Arc::clone(&edges)));
            edges
        }
    };
    let distortion = sketchface_eval::distortion_over(
        &rig.neutral.topology,
        &edges,
        Some(&rig.neutral.positions),
        &fitted.positions,
        positions,
        job.roi.as_deref(),
    );
    Measured { regions: out, distortion }
}
