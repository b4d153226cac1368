//! Deformer plugin `deform.arap`: As-Rigid-As-Possible surface modelling
//! (O. Sorkine, M. Alexa, SGP 2007), swappable for F2.
//!
//! Energy `E = sum_i sum_j w_ij ||(p'_i - p'_j) - R_i (p_i - p_j)||^2` over
//! the edges with a free end, `p` the input (`B_tmp`), weights from the
//! rig's neutral (cotangent by default, kept positive, so every step lowers
//! `E`). Local step: each `R_i` by polar decomposition; global step:
//! `L_ff p'_f = b`, whose matrix depends only on the mesh, the ROI and the
//! constrained set, so it is factored once at prepare time. The solver is
//! `sketchface_geometry::arap` (shared with the pipeline's fold repair).
//!
//! Parameters: `iterations` (10), `laplacian` (`cotangent` | `uniform`).

use std::sync::Arc;

use sketchface_core::{DeformResult, DeformSetup, Deformer, Params, PreparedDeform, Registry, Result, Vec3};
use sketchface_geometry::LaplacianKind;
pub use sketchface_geometry::arap::{Arap, ArapOptions};

/// Registers `deform.arap`.
pub fn plugin(registry: &mut Registry) {
    registry.register_deformer(Arc::new(ArapDeformer));
}

/// `deform.arap`'s parameters.
pub const PARAMS: &[sketchface_core::ParamSpec] = &[
    sketchface_core::ParamSpec::integer(
        "iterations",
        sketchface_core::ParamDefault::Number(10.0),
        0,
        10_000,
        "local/global iterations after the Laplacian start",
    ),
    sketchface_core::ParamSpec::choice("laplacian", "cotangent", &["cotangent", "uniform"], "the Laplacian's edge weights"),
];

/// Reads `iterations` and `laplacian`.
///
/// # Errors
/// [`sketchface_core::Error::Invalid`] for unknown parameters or values.
pub fn options_from_params(params: &Params) -> Result<ArapOptions> {
    const OWNER: &str = "deform.arap";
    params.validate(OWNER, PARAMS)?;
    let it = params.number(OWNER, "iterations", 10.0)?;
    Ok(ArapOptions { iterations: it as usize, laplacian: LaplacianKind::parse(OWNER, params.text(OWNER, "laplacian", "cotangent")?)? })
}

/// The `deform.arap` factory.
#[derive(Clone, Copy, Debug, Default)]
pub struct ArapDeformer;

impl Deformer for ArapDeformer {
    fn id(&self) -> &'static str {
        "deform.arap"
    }

    fn description(&self) -> &'static str {
        "As-Rigid-As-Possible (Sorkine & Alexa 2007), swappable for F2; factored once, iterated per solve"
    }

    fn params(&self) -> &'static [sketchface_core::ParamSpec] {
        PARAMS
    }

    fn prepare(&self, setup: &DeformSetup<'_>) -> Result<Box<dyn PreparedDeform>> {
        let options = options_from_params(setup.params)?;
        let roi = setup.method_roi();
        let arap =
            Arap::new(setup.rig.method_topology(), &setup.rig.neutral.positions, &setup.method_constrained(), roi.as_deref(), options)?;
        Ok(Box::new(PreparedArap(arap, std::sync::Arc::clone(setup.rig))))
    }
}

struct PreparedArap(Arap, std::sync::Arc<sketchface_core::Rig>);

impl PreparedDeform for PreparedArap {
    fn solve(&self, input: &[Vec3], targets: &[Vec3], _start_weights: Option<&[f64]>) -> Result<DeformResult> {
        let mut positions = self.0.solve_with_energies(input, targets)?.0;
        self.1.spread_to_copies(&mut positions);
        Ok(DeformResult { positions, weights: None })
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Rotation3;

    use super::*;

    use sketchface_geometry::testing::bumpy_grid;

    #[test]
    fn energy_decreases_monotonically() {
        let (t, p) = bumpy_grid(15);
        let c: Vec<u32> = vec![0, 14, 210, 224, 112];
        let arap = Arap::new(&t, &p, &c, None, ArapOptions { iterations: 30, ..Default::default() }).unwrap();
        let mut targets: Vec<Vec3> = c.iter().map(|&v| p[v as usize]).collect();
        targets[4] += Vec3::new(0.0, 0.0, 0.4);
        let (out, e) = arap.solve_with_energies(&p, &targets).unwrap();
        for w in e.windows(2) {
            assert!(w[1] <= w[0] * (1.0 + 1e-12) + 1e-15, "energy rose: {} -> {}", w[0], w[1]);
        }
        assert!(e.last().unwrap() < &(0.5 * e[0]), "{e:?}");
        assert!((out[112] - targets[4]).norm() < 1e-12);
    }

    #[test]
    fn rigid_motions_are_exact() {
        let (t, p) = bumpy_grid(11);
        // The whole boundary: with fewer constraints a nearly flat sheet has
        // near-isometric bends of almost zero energy, and rigid is not unique.
        let c: Vec<u32> = (0..121).filter(|k| k % 11 == 0 || k / 11 == 0 || k % 11 == 10 || k / 11 == 10).collect();
        let rot = Rotation3::from_euler_angles(0.3, -0.2, 0.5);
        let shift = Vec3::new(1.0, -2.0, 0.5);
        let arap = Arap::new(&t, &p, &c, None, ArapOptions { iterations: 300, ..Default::default() }).unwrap();
        let targets: Vec<Vec3> = c.iter().map(|&v| rot * p[v as usize] + shift).collect();
        let (out, _) = arap.solve_with_energies(&p, &targets).unwrap();
        let worst = out.iter().zip(&p).map(|(o, q)| (o - (rot * q + shift)).norm()).fold(0.0, f64::max);
        assert!(worst < 1e-6, "{worst}");
        // A translation is exact after the first step.
        let arap = Arap::new(&t, &p, &c, None, ArapOptions { iterations: 0, ..Default::default() }).unwrap();
        let targets: Vec<Vec3> = c.iter().map(|&v| p[v as usize] + shift).collect();
        let (out, _) = arap.solve_with_energies(&p, &targets).unwrap();
        assert!(out.iter().zip(&p).all(|(o, q)| (o - q - shift).norm() < 1e-9));
    }

    #[test]
    fn bad_input_is_explained() {
        let (t, p) = bumpy_grid(5);
        let e = Arap::new(&t, &p, &[], None, ArapOptions::default()).err().unwrap().to_string();
        assert!(e.contains("singular"), "{e}");
        let bad = Params::new().with("iterations", sketchface_core::ParamValue::Number(2.5));
        assert!(options_from_params(&bad).unwrap_err().to_string().contains("0 to 10000 (whole)"));
        let arap = Arap::new(&t, &p, &[0], None, ArapOptions::default()).unwrap();
        assert!(arap.solve_with_energies(&p, &[Vec3::new(f64::NAN, 0.0, 0.0)]).is_err());
    }
}
