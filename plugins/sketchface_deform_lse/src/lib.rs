//! Deformer plugin `deform.lse`: the method's F2, Laplacian Surface Editing
//! with implicit similarity transforms (Sorkine et al. 2004). See [`lse`].
//!
//! Parameters: `laplacian` (`cotangent` | `uniform`, default cotangent),
//! `regularization` (1e-4), `refine` (rotation-refinement passes, 1),
//! `falloff` (0.4 length scales: how far F2's correction reaches), `rim`
//! (1: the weight of the rows at and next to the landmarks),
//! `transforms` (true; false is plain Laplacian editing, for comparison only),
//! `precision` (`auto` | `f64` | `f32`, default auto: the factor in single
//! precision where it solves the system to 1e-3, else double), `reach` (8
//! falloffs: how far from the landmarks F2 solves; 0: the whole ROI).

pub mod lse;

use std::sync::Arc;

use sketchface_core::{DeformResult, DeformSetup, Deformer, Params, PreparedDeform, Registry, Result, Vec3};
use sketchface_geometry::{LaplacianKind, Precision};

pub use lse::{DEFAULT_REACH, Lse, LseOptions};

/// Registers `deform.lse`.
pub fn plugin(registry: &mut Registry) {
    registry.register_deformer(Arc::new(LseDeformer));
}

/// `falloff`'s default, in multiples of the rig's length scale (1 on ICT
/// in centimetres): see [`LseOptions::falloff`] and BENCHMARKS.md.
pub const DEFAULT_FALLOFF: f64 = 0.4;

/// `refine`'s default for jobs: one rotation-refinement pass. On the truth
/// set it halves the triangles F2 folds (in span 0.7 -> 0.4 per job) for
/// about 6 ms of solve and 25 ms of prepare on ICT (BENCHMARKS.md).
/// [`LseOptions::default`] keeps 0, the method as published.
pub const DEFAULT_REFINE: f64 = 1.0;

impl LseOptions {
    /// Reads `laplacian`, `transforms` and `regularization`.
    ///
    /// # Errors
    /// [`sketchface_core::Error::Invalid`] for unknown parameters or values.
    pub fn from_params(params: &Params) -> Result<Self> {
        const OWNER: &str = "deform.lse";
        params.check_known(OWNER, &["laplacian", "transforms", "regularization", "refine", "falloff", "rim", "precision", "reach"])?;
        let d = Self::default();
        let regularization = params.number(OWNER, "regularization", d.regularization)?;
        if regularization < 0.0 {
            return Err(sketchface_core::Error::invalid(
                OWNER,
                format!("regularization is {regularization}"),
                "use zero or a small positive number (default 1e-4)",
            ));
        }
        let falloff = params.number(OWNER, "falloff", DEFAULT_FALLOFF)?;
        if falloff.is_nan() || falloff < 0.0 || !falloff.is_finite() {
            return Err(sketchface_core::Error::invalid(
                OWNER,
                format!("falloff is {falloff}"),
                format!("use zero (no limit) or a positive multiple of the rig's length scale (default {DEFAULT_FALLOFF})"),
            ));
        }
        let rim = params.number(OWNER, "rim", 1.0)?;
        if rim.is_nan() || rim <= 0.0 || !rim.is_finite() {
            return Err(sketchface_core::Error::invalid(
                OWNER,
                format!("rim is {rim}"),
                "use a positive weight (1: the rows around the landmarks weigh as the rest)",
            ));
        }
        let precision = match params.text(OWNER, "precision", "auto")? {
            "auto" => Precision::Auto,
            "f64" => Precision::F64,
            "f32" => Precision::F32,
            other => {
                return Err(sketchface_core::Error::invalid(
                    OWNER,
                    format!("precision is \"{other}\""),
                    "use \"auto\" (default), \"f64\" or \"f32\"",
                ));
            }
        };
        let reach = params.number(OWNER, "reach", DEFAULT_REACH)?;
        if reach.is_nan() || reach < 0.0 || !reach.is_finite() {
            return Err(sketchface_core::Error::invalid(
                OWNER,
                format!("reach is {reach}"),
                format!("use zero (the whole ROI) or a positive multiple of falloff (default {})", DEFAULT_REACH),
            ));
        }
        Ok(Self {
            reach,
            precision,
            rim,
            falloff,
            laplacian: LaplacianKind::parse(OWNER, params.text(OWNER, "laplacian", "cotangent")?)?,
            transforms: params.flag(OWNER, "transforms", true)?,
            regularization,
            refine: {
                let r = params.number(OWNER, "refine", DEFAULT_REFINE)?;
                if !(0.0..=20.0).contains(&r) || r.fract() != 0.0 {
                    return Err(sketchface_core::Error::invalid(
                        OWNER,
                        format!("refine is {r}"),
                        "use a whole number of passes from 0 to 20 (default 1)",
                    ));
                }
                r as usize
            },
        })
    }
}

/// The `deform.lse` factory.
#[derive(Clone, Copy, Debug, Default)]
pub struct LseDeformer;

impl Deformer for LseDeformer {
    fn id(&self) -> &'static str {
        "deform.lse"
    }

    fn description(&self) -> &'static str {
        "F2: Laplacian Surface Editing with implicit rotation/scale transforms (Sorkine et al. 2004); constraints exact"
    }

    fn prepare(&self, setup: &DeformSetup<'_>) -> Result<Box<dyn PreparedDeform>> {
        let mut options = LseOptions::from_params(setup.params)?;
        // The parameter is unit-free: multiples of the rig's length scale.
        options.falloff *= setup.rig.length_scale();
        // On the welded surface: split copies follow their representative.
        let roi = setup.method_roi();
        let lse =
            Lse::new(setup.rig.method_topology(), &setup.rig.neutral.positions, &setup.method_constrained(), roi.as_deref(), &options)?;
        Ok(Box::new(PreparedLse(lse, std::sync::Arc::clone(setup.rig))))
    }
}

struct PreparedLse(Lse, std::sync::Arc<sketchface_core::Rig>);

impl PreparedDeform for PreparedLse {
    fn solve(&self, input: &[Vec3], targets: &[Vec3], _start_weights: Option<&[f64]>) -> Result<DeformResult> {
        let mut positions = self.0.solve(input, targets)?;
        self.1.spread_to_copies(&mut positions);
        Ok(DeformResult { positions, weights: None })
    }
}

#[cfg(test)]
mod tests;
