//! Deformers: move a mesh so that constrained vertices reach targets.
//!
//! Prepare once, solve many (libigl's `*_precomputation` / `*_solve`): the
//! expensive part (factoring a system) depends on the rig, the region of
//! interest and *which* vertices are constrained, not on where they go.

use std::sync::Arc;

use crate::Vec3;
use crate::error::Result;
use crate::params::Params;
use crate::rig::Rig;

/// What a deformer is prepared for.
pub struct DeformSetup<'a> {
    /// The rig (neutral, shapes, groups); shared, so a prepared deformer can
    /// keep it.
    pub rig: &'a Arc<Rig>,
    /// Constrained vertex indices (distinct, in range).
    pub constrained: &'a [u32],
    /// Region of interest: vertices free to move. `None` means the whole
    /// mesh; vertices outside stay at the input.
    pub roi: Option<&'a [u32]>,
    /// Deformer parameters (`alpha`, `laplacian`, ...).
    pub params: &'a Params,
}

impl DeformSetup<'_> {
    /// The region of interest on the surface the method works on
    /// ([`Rig::method_topology`]): where the rig has split copies, their
    /// representatives only (all of them when no ROI is given), so the
    /// copies follow their representative instead of floating free.
    pub fn method_roi(&self) -> Option<Vec<u32>> {
        match (self.rig.weld(), self.roi) {
            (None, roi) => roi.map(<[u32]>::to_vec),
            (Some(_), Some(roi)) => Some(self.rig.representatives(roi)),
            (Some(w), None) => Some((0..w.rep.len() as u32).filter(|&v| w.rep[v as usize] == v).collect()),
        }
    }

    /// The constrained vertices as representatives of their copies.
    pub fn method_constrained(&self) -> Vec<u32> {
        self.constrained.iter().map(|&v| self.rig.representative(v)).collect()
    }
}

/// A deformer's output.
#[derive(Clone, Debug, PartialEq)]
pub struct DeformResult {
    /// #V positions.
    pub positions: Vec<Vec3>,
    /// Blendshape weights, for deformers that solve for them (F1).
    pub weights: Option<Vec<f64>>,
}

/// A deformer: a factory of prepared solvers.
pub trait Deformer: Send + Sync {
    /// Stable id, e.g. `deform.lse`.
    fn id(&self) -> &'static str;
    /// One line for `--help`.
    fn description(&self) -> &'static str;
    /// The parameters it takes ([`crate::ParamSpec`]): jobs' values are
    /// checked against them before it runs, and the CLI, the job-script
    /// docs and the monitor show them. None declared: it takes none.
    fn params(&self) -> &[crate::ParamSpec] {
        &[]
    }
    /// Prepares (factors) for a constrained set.
    ///
    /// # Errors
    /// [`crate::Error::Invalid`] for bad indices, an empty ROI, a singular
    /// system, unknown parameters.
    fn prepare(&self, setup: &DeformSetup<'_>) -> Result<Box<dyn PreparedDeform>>;
}

/// A prepared deformer: each call is cheap.
pub trait PreparedDeform: Send + Sync {
    /// Deforms `input` (#V positions: the starting mesh, e.g. `B_tmp`) so the
    /// constrained vertices reach `targets` (one per constrained vertex, in
    /// the order given to [`Deformer::prepare`]). `start_weights` is the pose
    /// `input` was blended from, where known.
    ///
    /// # Errors
    /// [`crate::Error::Invalid`] for non-finite targets or a wrong count.
    fn solve(&self, input: &[Vec3], targets: &[Vec3], start_weights: Option<&[f64]>) -> Result<DeformResult>;

    /// [`PreparedDeform::solve`] for a preview while a stroke is being
    /// drawn: a deformer may answer faster and less exactly, its
    /// constrained vertices still on their targets; the job's released
    /// result is always a full [`PreparedDeform::solve`]. By default the
    /// same solve.
    ///
    /// # Errors
    /// As [`PreparedDeform::solve`].
    fn solve_preview(&self, input: &[Vec3], targets: &[Vec3], start_weights: Option<&[f64]>) -> Result<DeformResult> {
        self.solve(input, targets, start_weights)
    }
}
