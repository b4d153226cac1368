//! The landmark fit, the method's F1: blendshape weights whose landmarks
//! reach targets.
//!
//! Prepared once per rig, landmark set, kind of target and parameters, then
//! solved many times (the correspondence search solves it for every
//! candidate it scores exactly). The pipeline holds landmarks to three kinds
//! of target ([`FitTargets`]): 3D points (the paper's modes), camera rays
//! (the default: the fit decides depth), and points on the image plane seen
//! through the camera's projection linearised at the neutral face (the
//! search on screen).

use std::sync::Arc;

use crate::correspond::LinearFit;
use crate::error::Result;
use crate::params::Params;
use crate::rig::Rig;
use crate::{Vec3, nalgebra};

/// What each landmark is held to.
#[derive(Clone, Copy, Debug)]
pub enum FitTargets<'a> {
    /// A 3D point per landmark.
    Points,
    /// The camera ray through `origins[k]` along the unit `directions[k]`:
    /// landmark `k`'s residual is its offset across the ray, so the fit
    /// decides depth. Solve with zero targets.
    Rays { origins: &'a [Vec3], directions: &'a [Vec3] },
    /// Each landmark seen through an affine map `x -> A x + a`: its
    /// residual is `A B_k(w) + a - P_k` (the image plane's linearised
    /// projection, [`crate::ScreenPlane::linearised`]).
    Maps(&'a [(nalgebra::Matrix3<f64>, Vec3)]),
}

/// What a fit is prepared for.
#[derive(Clone, Copy)]
pub struct FitSetup<'a> {
    /// The rig; shared, so a prepared fit can keep it.
    pub rig: &'a Arc<Rig>,
    /// The landmark vertices, in order (distinct, in range).
    pub landmarks: &'a [u32],
    /// What they are held to.
    pub targets: FitTargets<'a>,
    /// The fit's parameters (for `fit.dmb`: `alpha`, `prior`, `bounds`, ...).
    pub params: &'a Params,
}

/// A landmark fit: a factory of prepared fits.
pub trait Fit: Send + Sync {
    /// Stable id, e.g. `fit.dmb`.
    fn id(&self) -> &'static str;
    /// One line for `plugins`.
    fn description(&self) -> &'static str;
    /// The parameters it takes ([`crate::ParamSpec`]): jobs' values are
    /// checked against them before it runs, and the CLI, the job-script
    /// docs and the monitor show them. None declared: it takes none.
    fn params(&self) -> &[crate::ParamSpec] {
        &[]
    }
    /// Prepares (factors) the fit for a landmark set and kind of target.
    ///
    /// # Errors
    /// [`crate::Error::Invalid`] for bad landmarks, a rig without shapes,
    /// weights the landmarks leave undetermined, or bad parameters.
    fn prepare(&self, setup: &FitSetup<'_>) -> Result<Box<dyn PreparedFit>>;
}

/// A prepared fit: each solve is cheap.
pub trait PreparedFit: Send + Sync {
    /// Number of landmarks.
    fn landmark_count(&self) -> usize;

    /// Blendshape weights (one per shape) whose landmarks best reach
    /// `targets` (one per landmark, in the map's space for
    /// [`FitTargets::Maps`], zeros for [`FitTargets::Rays`]). `start`, when
    /// given, is a nearby problem's answer a bounded solve may start from;
    /// the answer does not depend on it.
    ///
    /// # Errors
    /// [`crate::Error::Invalid`] for a wrong number of targets or
    /// non-finite values.
    fn solve(&self, targets: &[Vec3], start: Option<&[f64]>) -> Result<Vec<f64>>;

    /// The landmarks of `B(weights)` as the targets see them (through the
    /// maps, for [`FitTargets::Maps`]).
    fn landmark_positions(&self, weights: &[f64]) -> Vec<Vec3>;

    /// The fit's affine form, when it is a quadratic in the weights with
    /// box bounds (for fast searches, and for the partial strokes' fits
    /// over parts of the landmarks). `None`: the search solves each
    /// candidate exactly.
    fn linear(&self) -> Option<LinearFit> {
        None
    }
}
