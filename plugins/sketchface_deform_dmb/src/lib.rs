//! The method's F1, Direct-Manipulation Blendshapes (Lewis & Anjyo 2010),
//! with weights kept in their bounds by an exact box-constrained
//! least-squares solve: the landmark fit `fit.dmb` (what the pipeline's F1
//! is), and the deformer `deform.dmb` (F1 in F2's place: the blendshape
//! pose alone, for comparison).
//!
//! Parameters: `alpha` (0.1), `bounded` (true), `lower`/`upper` (0/1),
//! `bounds` (per shape, `"jawOpen=0..0.6, ..."`), `prior` (`animator`, the
//! default: each shape pays for the motion it makes; `plain`: the paper's
//! alpha alone) and `sparsity` (the animator prior's weight, 0.2). The region of interest
//! does not apply: F1 moves the whole mesh through the blendshapes.

/// The exact box-constrained solver (shared with the correspondence search).
pub use sketchface_geometry::box_qp;
pub mod dmb;

use std::sync::Arc;

use sketchface_core::correspond::LandmarkFit;
use sketchface_core::{
    DeformResult, DeformSetup, Deformer, Fit, FitSetup, FitTargets, PreparedDeform, PreparedFit, Registry, Result, Rig, Vec3,
};

pub use dmb::{Dmb, DmbOptions, DmbSolution};

/// Registers `fit.dmb` and `deform.dmb`.
pub fn plugin(registry: &mut Registry) {
    registry.register_fit(Arc::new(DmbFit));
    registry.register_deformer(Arc::new(DmbDeformer));
}

/// The `fit.dmb` factory: F1 for points, rays or the image plane.
#[derive(Clone, Copy, Debug, Default)]
pub struct DmbFit;

impl Fit for DmbFit {
    fn id(&self) -> &'static str {
        "fit.dmb"
    }

    fn description(&self) -> &'static str {
        "F1: Direct-Manipulation Blendshapes (Lewis & Anjyo 2010) with the animator prior, weights in their bounds solved exactly"
    }

    fn params(&self) -> &'static [sketchface_core::ParamSpec] {
        dmb::PARAMS
    }

    fn prepare(&self, setup: &FitSetup<'_>) -> Result<Box<dyn PreparedFit>> {
        let options = DmbOptions::read(self.id(), setup.rig, setup.params)?;
        let (rig, landmarks) = (setup.rig.as_ref(), setup.landmarks);
        Ok(Box::new(match setup.targets {
            FitTargets::Points => Dmb::new(rig, landmarks, options)?,
            FitTargets::Rays { origins, directions } => Dmb::with_rays(rig, landmarks, origins, directions, options)?,
            FitTargets::Maps(maps) => Dmb::with_maps(rig, landmarks, maps, options)?,
        }))
    }
}

impl PreparedFit for Dmb {
    fn landmark_count(&self) -> usize {
        self.landmarks().len()
    }

    fn solve(&self, targets: &[Vec3], start: Option<&[f64]>) -> Result<Vec<f64>> {
        Ok(self.solve_from(targets, None, start)?.weights)
    }

    fn landmark_positions(&self, weights: &[f64]) -> Vec<Vec3> {
        Dmb::landmark_positions(self, weights)
    }

    fn linear(&self) -> Option<sketchface_core::LinearFit> {
        Some(self.linear_fit(None))
    }
}

/// The `deform.dmb` factory.
#[derive(Clone, Copy, Debug, Default)]
pub struct DmbDeformer;

impl Deformer for DmbDeformer {
    fn id(&self) -> &'static str {
        "deform.dmb"
    }

    fn description(&self) -> &'static str {
        "F1: Direct-Manipulation Blendshapes (Lewis & Anjyo 2010), weights in [0, 1] solved exactly"
    }

    fn params(&self) -> &'static [sketchface_core::ParamSpec] {
        dmb::PARAMS
    }

    fn prepare(&self, setup: &DeformSetup<'_>) -> Result<Box<dyn PreparedDeform>> {
        let options = DmbOptions::from_params(setup.rig, setup.params)?;
        let dmb = Dmb::new(setup.rig, setup.constrained, options)?;
        Ok(Box::new(PreparedDmb { rig: Arc::clone(setup.rig), dmb }))
    }
}

/// F1 prepared for a rig and a landmark set.
pub struct PreparedDmb {
    rig: Arc<Rig>,
    dmb: Dmb,
}

impl PreparedDeform for PreparedDmb {
    fn solve(&self, _input: &[Vec3], targets: &[Vec3], start_weights: Option<&[f64]>) -> Result<DeformResult> {
        let s = self.dmb.solve(targets, start_weights)?;
        Ok(DeformResult { positions: self.rig.evaluate(&s.weights), weights: Some(s.weights) })
    }
}

impl LandmarkFit for Dmb {
    fn linear(&self) -> Option<sketchface_core::LinearFit> {
        Some(self.linear_fit(None))
    }

    fn landmark_count(&self) -> usize {
        self.landmarks().len()
    }

    fn fit(&self, targets: &[Vec3]) -> Result<Vec<Vec3>> {
        let s = self.solve(targets, None)?;
        Ok(self.landmark_positions(&s.weights))
    }
}

#[cfg(test)]
mod tests;
