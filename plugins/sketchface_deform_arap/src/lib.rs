//! Deformer plugin `deform.arap`: As-Rigid-As-Possible surface modelling
//! (O. Sorkine, M. Alexa, SGP 2007), swappable for F2.
//!
//! Energy `E = sum_i sum_j w_ij ||(p'_i - p'_j) - R_i (p_i - p_j)||^2` over
//! the edges with a free end, `p` the input (`B_tmp`), weights from the
//! rig's neutral (cotangent by default, kept positive, so every step lowers
//! `E`). Local step: each `R_i` by polar decomposition; global step:
//! `L_ff p'_f = b`, whose matrix depends only on the mesh, the ROI and the
//! constrained set, so it is factored once at prepare time (the machinery
//! of `sketchface_geometry`, shared with `deform.lse`).
//!
//! Parameters: `iterations` (10), `laplacian` (`cotangent` | `uniform`).

use std::sync::Arc;

use nalgebra::Matrix3;
use sketchface_core::{DeformResult, DeformSetup, Deformer, Error, Params, PreparedDeform, Registry, Result, Topology, Vec3};
use sketchface_geometry::partition::{Role, check_manifold};
use sketchface_geometry::{Laplacian, LaplacianKind, Partition, SpdSolver, rotation};

/// Registers `deform.arap`.
pub fn plugin(registry: &mut Registry) {
    registry.register_deformer(Arc::new(ArapDeformer));
}

/// ARAP's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct ArapOptions {
    pub iterations: usize,
    pub laplacian: LaplacianKind,
}

impl Default for ArapOptions {
    fn default() -> Self {
        Self { iterations: 10, laplacian: LaplacianKind::Cotangent }
    }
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

impl ArapOptions {
    /// Reads `iterations` and `laplacian`.
    ///
    /// # Errors
    /// [`Error::Invalid`] for unknown parameters or values.
    pub fn from_params(params: &Params) -> Result<Self> {
        const OWNER: &str = "deform.arap";
        params.validate(OWNER, PARAMS)?;
        let it = params.number(OWNER, "iterations", 10.0)?;
        Ok(Self { iterations: it as usize, laplacian: LaplacianKind::parse(OWNER, params.text(OWNER, "laplacian", "cotangent")?)? })
    }
}

/// ARAP prepared for a mesh, a ROI and a constrained set.
pub struct Arap {
    lap: Laplacian,
    partition: Partition,
    solver: SpdSolver,
    /// Vertices whose rotation enters the energy (free, or next to a free one).
    rotated: Vec<u32>,
    options: ArapOptions,
}

impl Arap {
    /// Builds and factors `L_ff`.
    ///
    /// # Errors
    /// As `deform.lse`: bad indices, an unanchored ROI part, non-manifold
    /// geometry, a singular system.
    pub fn new(topology: &Topology, rest: &[Vec3], constrained: &[u32], roi: Option<&[u32]>, options: ArapOptions) -> Result<Self> {
        const OWNER: &str = "deform.arap";
        let n = topology.vertex_count();
        let lap = Laplacian::new(options.laplacian, topology, rest);
        let partition = Partition::new(OWNER, n, constrained, roi, (&lap.offsets, &lap.neighbors), true)?;
        check_manifold(OWNER, topology, &partition.in_roi)?;
        let nf = partition.free.len();
        let mut col_ptr = vec![0usize];
        let mut row_idx = Vec::new();
        let mut val = Vec::new();
        let mut rotated = vec![false; n];
        for &u in &partition.free {
            let (nb, w) = lap.row(u as usize);
            let mut entries: Vec<(usize, f64)> = Vec::with_capacity(nb.len() + 1);
            let Role::Free(fu) = partition.role[u as usize] else { continue };
            entries.push((fu as usize, w.iter().sum()));
            rotated[u as usize] = true;
            for (&j, &wj) in nb.iter().zip(w) {
                rotated[j as usize] = true;
                if let Role::Free(fj) = partition.role[j as usize] {
                    entries.push((fj as usize, -wj));
                }
            }
            entries.sort_unstable_by_key(|e| e.0);
            for (r, x) in entries {
                row_idx.push(r);
                val.push(x);
            }
            col_ptr.push(row_idx.len());
        }
        let solver = SpdSolver::from_csc(OWNER, nf, col_ptr, row_idx, val, 1)?;
        let rotated = (0..n as u32).filter(|&v| rotated[v as usize]).collect();
        Ok(Self { lap, partition, solver, rotated, options })
    }

    fn in_energy(&self, i: usize, j: usize) -> bool {
        matches!(self.partition.role[i], Role::Free(_)) || matches!(self.partition.role[j], Role::Free(_))
    }

    /// The ARAP energy of `current` against `rest` with rotations `rot`.
    fn energy(&self, rest: &[Vec3], current: &[Vec3], rot: &[Matrix3<f64>]) -> f64 {
        let mut e = 0.0;
        for &i in &self.rotated {
            let i = i as usize;
            let (nb, w) = self.lap.row(i);
            for (&j, &wj) in nb.iter().zip(w) {
                let j = j as usize;
                if self.in_energy(i, j) {
                    e += wj * ((current[i] - current[j]) - rot[i] * (rest[i] - rest[j])).norm_squared();
                }
            }
        }
        e
    }

    fn local_step(&self, rest: &[Vec3], current: &[Vec3], rot: &mut [Matrix3<f64>]) {
        for &i in &self.rotated {
            let i = i as usize;
            let (nb, w) = self.lap.row(i);
            let mut cov = Matrix3::zeros();
            for (&j, &wj) in nb.iter().zip(w) {
                let j = j as usize;
                if self.in_energy(i, j) {
                    rotation::accumulate(&mut cov, wj, &(rest[i] - rest[j]), &(current[i] - current[j]));
                }
            }
            rot[i] = rotation::fit_rotation(&cov);
        }
    }

    fn global_step(&self, rest: &[Vec3], current: &mut [Vec3], rot: &[Matrix3<f64>]) {
        let p = &self.partition;
        let nf = p.free.len();
        let mut rhs = vec![0.0; 3 * nf];
        for (fu, &u) in p.free.iter().enumerate() {
            let u = u as usize;
            let (nb, w) = self.lap.row(u);
            let mut b = Vec3::zeros();
            for (&j, &wj) in nb.iter().zip(w) {
                let j = j as usize;
                b += (rot[u] + rot[j]) * (rest[u] - rest[j]) * (0.5 * wj);
                if !matches!(p.role[j], Role::Free(_)) {
                    b += current[j] * wj;
                }
            }
            for d in 0..3 {
                rhs[d * nf + fu] = b[d];
            }
        }
        self.solver.solve_columns(&mut rhs);
        for (fu, &u) in p.free.iter().enumerate() {
            current[u as usize] = Vec3::new(rhs[fu], rhs[nf + fu], rhs[2 * nf + fu]);
        }
    }

    /// Deforms `input` so constrained vertices reach `targets`; also returns
    /// the energy after each iteration (the first entry: after the initial
    /// step with every rotation the identity).
    ///
    /// # Errors
    /// [`Error::Invalid`] for a wrong count or non-finite values.
    pub fn solve_with_energies(&self, input: &[Vec3], targets: &[Vec3]) -> Result<(Vec<Vec3>, Vec<f64>)> {
        let p = &self.partition;
        if input.len() != p.role.len() || targets.len() != p.constrained.len() {
            return Err(Error::invalid(
                "deform.arap",
                format!(
                    "{} positions and {} targets for {} vertices and {} constraints",
                    input.len(),
                    targets.len(),
                    p.role.len(),
                    p.constrained.len()
                ),
                "give the whole mesh and one target per constrained vertex",
            ));
        }
        if let Some(k) = targets.iter().position(|t| !t.iter().all(|c| c.is_finite())) {
            return Err(Error::invalid(
                "deform.arap",
                format!("target of vertex {} is not finite: {:?}", p.constrained[k], targets[k]),
                "give finite coordinates",
            ));
        }
        if let Some(v) = sketchface_core::mesh::first_non_finite(input) {
            return Err(Error::invalid("deform.arap", format!("input vertex {v} is not finite"), "give finite input positions"));
        }
        let mut current = input.to_vec();
        for (&v, t) in p.constrained.iter().zip(targets) {
            current[v as usize] = *t;
        }
        let mut rot = vec![Matrix3::identity(); input.len()];
        self.global_step(input, &mut current, &rot);
        let mut energies = vec![self.energy(input, &current, &rot)];
        for _ in 0..self.options.iterations {
            self.local_step(input, &current, &mut rot);
            self.global_step(input, &mut current, &rot);
            energies.push(self.energy(input, &current, &rot));
        }
        Ok((current, energies))
    }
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
        let options = ArapOptions::from_params(setup.params)?;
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
        assert!(ArapOptions::from_params(&bad).unwrap_err().to_string().contains("0 to 10000 (whole)"));
        let arap = Arap::new(&t, &p, &[0], None, ArapOptions::default()).unwrap();
        assert!(arap.solve_with_energies(&p, &[Vec3::new(f64::NAN, 0.0, 0.0)]).is_err());
    }
}
