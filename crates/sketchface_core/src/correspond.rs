//! Correspondence: which point of a lifted stroke each landmark goes to
//! (paper section 3.3).

use crate::error::Result;
use crate::params::Params;
use crate::rig::LandmarkSet;
use crate::{Vec2, Vec3};

/// A stroke lifted onto the face: arc-length resampled points, in order.
#[derive(Clone, Debug, PartialEq)]
pub struct LiftedStroke {
    /// Image positions (pixels).
    pub pixels: Vec<Vec2>,
    /// 3D points on the surface (or on the fallback plane).
    pub points: Vec<Vec3>,
    /// Whether each point's ray hit the lifting surface.
    pub hit: Vec<bool>,
    /// Whether the stroke is a closed loop.
    pub closed: bool,
}

/// F1's affine form while no weight bound is active:
/// `w = G P + g0`, fitted landmarks `b0 + D w`, exact when
/// `lower <= w <= upper`.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearFit {
    /// shapes x (3 landmarks).
    pub g: nalgebra::DMatrix<f64>,
    /// shapes.
    pub g0: nalgebra::DVector<f64>,
    /// (3 landmarks) x shapes: the shape deltas at the landmarks.
    pub d: nalgebra::DMatrix<f64>,
    /// Neutral landmark positions, stacked.
    pub b0: nalgebra::DVector<f64>,
    /// F1's Hessian `D^T D + R` (shapes x shapes), `R` the prior's Hessian
    /// (`alpha I` for `fit.dmb`): the bounded fit of targets `P` is the box
    /// QP with `H` and `g = H (G P + g0)`. `R` must be positive
    /// semidefinite (a convex prior): the fast search's lower bounds rest
    /// on `||D x|| <= ||x||_H`.
    pub h: nalgebra::DMatrix<f64>,
    /// Weight bounds (infinite when unbounded).
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl LinearFit {
    /// The fit over only some of its landmarks (`picked`, indices into its
    /// landmarks, in the order wanted): the same prior, the data term of
    /// those landmarks alone, as the quadratic `(H, g)` of the weights for
    /// `targets` (one per picked landmark), so the fit is the box QP
    /// `min ½ wᵀHw − gᵀw` within `lower..upper`. A fit whose form this
    /// is: `H = DᵀD + R` with `R` its prior's Hessian, and
    /// `H w = Dᵀ(P − b0) + c` with `c` the prior's constant part, which
    /// `g0` gives (`c = H g0 + Dᵀ b0`, as `G = H⁻¹Dᵀ`).
    pub fn restricted(&self, picked: &[usize], targets: &[Vec3]) -> (nalgebra::DMatrix<f64>, nalgebra::DVector<f64>) {
        let dt = self.d.transpose();
        let mut h = &self.h - &dt * &self.d;
        let mut g = &self.h * &self.g0 + &dt * &self.b0;
        for (&k, t) in picked.iter().zip(targets) {
            let block = self.d.rows(3 * k, 3);
            h += block.transpose() * block;
            let base = Vec3::new(self.b0[3 * k], self.b0[3 * k + 1], self.b0[3 * k + 2]);
            g += block.transpose() * (t - base);
        }
        (h, g)
    }
}

/// F1 as the correspondence search sees it: targets for the chain's
/// landmarks in, fitted landmark positions out.
pub trait LandmarkFit: Send + Sync {
    /// The affine form of the fit, when there is one (for fast searches).
    fn linear(&self) -> Option<LinearFit> {
        None
    }

    /// A cache of the search's solver state (factorisations of
    /// [`LinearFit::h`]'s free blocks) shared by every search against this
    /// fit (and, in the pipeline, across runs): the exact re-scoring of
    /// out-of-box candidates reuses them. Its type is the solver's
    /// (`sketchface_geometry::box_qp::SharedFactorCache` for the fast
    /// search, which ignores any other): the core names no solver.
    fn factor_cache(&self) -> Option<std::sync::Arc<dyn std::any::Any + Send + Sync>> {
        None
    }

    /// Number of landmarks (the chain's length).
    fn landmark_count(&self) -> usize;
    /// The landmarks' positions in `B(w)` after fitting `w` to `targets`
    /// (one per landmark, chain order).
    ///
    /// # Errors
    /// When the fit fails (non-finite targets).
    fn fit(&self, targets: &[Vec3]) -> Result<Vec<Vec3>>;
}

/// Everything a strategy needs for one region.
pub struct CorrespondenceProblem<'a> {
    /// Region name, for messages.
    pub region: &'a str,
    /// The landmark chain (order, closedness, corners).
    pub chain: &'a LandmarkSet,
    /// Current 3D positions of the chain's landmarks.
    pub chain_positions: &'a [Vec3],
    /// The lifted stroke.
    pub stroke: &'a LiftedStroke,
    /// F1 restricted to this chain (the other regions held).
    pub fit: &'a dyn LandmarkFit,
    /// Strategy parameters (`beta`, `spacing`, ...).
    pub params: &'a Params,
    /// The rig's length scale ([`crate::Rig::length_scale`]): eq. 2 weighs
    /// the bend term by `beta * length_scale^2`, so `beta` is a plain
    /// number and the choice does not depend on the rig's units.
    pub length_scale: f64,
    /// The chain's first and last landmarks go to the stroke's first and
    /// last points (an open chain cut to what a partial stroke covers).
    pub ends_pinned: bool,
}

/// A strategy's answer.
#[derive(Clone, Debug, PartialEq)]
pub struct Correspondence {
    /// One target per landmark, chain order.
    pub targets: Vec<Vec3>,
    /// Where on the stroke each target lies, as a fractional sample index.
    pub stroke_positions: Vec<f64>,
    /// The eq. 2 energy of the choice, in the rig's squared length units
    /// (divide by `length_scale^2` for a unit-free number).
    pub energy: f64,
    /// How many candidates were scored (for reports and benchmarks).
    pub candidates: usize,
}

/// Decides the correspondence of a landmark chain to a lifted stroke.
pub trait CorrespondenceStrategy: Send + Sync {
    /// Stable id, e.g. `correspond.exhaustive`.
    fn id(&self) -> &'static str;
    /// One line for `--help`.
    fn description(&self) -> &'static str;
    /// The parameters it takes ([`crate::ParamSpec`]): jobs' values are
    /// checked against them before it runs, and the CLI, the job-script
    /// docs and the monitor show them. None declared: it takes none.
    fn params(&self) -> &[crate::ParamSpec] {
        &[]
    }
    /// Solves one region.
    ///
    /// # Errors
    /// [`crate::Error::Invalid`] for strokes it cannot use (too short, ...).
    fn correspond(&self, problem: &CorrespondenceProblem<'_>) -> Result<Correspondence>;
    /// Solves one region again, knowing what an earlier search of the same
    /// stroke found (the pipeline's second pass, after the other regions
    /// moved a little). A strategy may start from `previous` instead of
    /// searching from scratch; the default searches from scratch.
    ///
    /// # Errors
    /// As [`Self::correspond`].
    fn correspond_again(&self, problem: &CorrespondenceProblem<'_>, previous: &Correspondence) -> Result<Correspondence> {
        let _ = previous;
        self.correspond(problem)
    }
    /// A quick answer for a preview while a stroke is dragged: `previous`
    /// is what a search found for this region on the stroke as it was a
    /// moment ago. Previews may trade exactness for speed (the full job
    /// runs when the stroke is released), so a strategy may search only
    /// near `previous`; the default is [`Self::correspond_again`].
    ///
    /// # Errors
    /// As [`Self::correspond`].
    fn correspond_near(&self, problem: &CorrespondenceProblem<'_>, previous: &Correspondence) -> Result<Correspondence> {
        self.correspond_again(problem, previous)
    }
}
