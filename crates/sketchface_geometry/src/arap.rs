//! As-Rigid-As-Possible surface modelling (O. Sorkine, M. Alexa, SGP
//! 2007): `deform.arap`'s solver, and the local repair of folds after any
//! F2 ([`crate::fold_repair`]).
//!
//! Energy `E = sum_i sum_j w_ij ||(p'_i - p'_j) - R_i (p_i - p_j)||^2` over
//! the edges with a free end, `p` the rest shape, weights from it
//! (cotangent by default, kept positive, so every step lowers `E`). Local
//! step: each `R_i` by polar decomposition; global step: `L_ff p'_f = b`,
//! whose matrix depends only on the mesh, the ROI and the constrained set,
//! so it is factored once.

use nalgebra::Matrix3;
use sketchface_core::{Error, Result, Topology, Vec3};

use crate::partition::{Role, check_manifold};
use crate::{Laplacian, LaplacianKind, Partition, SpdSolver, rotation};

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

/// ARAP prepared for a mesh, a ROI and a constrained set.
pub struct Arap {
    lap: Laplacian,
    partition: Partition,
    solver: SpdSolver,
    /// Vertices whose rotation enters the energy (free, or next to a free one).
    rotated: Vec<u32>,
    options: ArapOptions,
    /// Who reports errors (`deform.arap`).
    owner: &'static str,
}

impl Arap {
    /// Builds and factors `L_ff`.
    ///
    /// # Errors
    /// As `deform.lse`: bad indices, an unanchored ROI part, non-manifold
    /// geometry, a singular system.
    pub fn new(topology: &Topology, rest: &[Vec3], constrained: &[u32], roi: Option<&[u32]>, options: ArapOptions) -> Result<Self> {
        Self::for_owner("deform.arap", topology, rest, constrained, roi, options)
    }

    /// [`Arap::new`], its errors naming `owner`.
    ///
    /// # Errors
    /// As [`Arap::new`].
    pub fn for_owner(
        owner: &'static str,
        topology: &Topology,
        rest: &[Vec3],
        constrained: &[u32],
        roi: Option<&[u32]>,
        options: ArapOptions,
    ) -> Result<Self> {
        let n = topology.vertex_count();
        let lap = Laplacian::new(options.laplacian, topology, rest);
        let partition = Partition::new(owner, n, constrained, roi, (&lap.offsets, &lap.neighbors), true)?;
        check_manifold(owner, topology, &partition.in_roi)?;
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
        let solver = SpdSolver::from_csc(owner, nf, col_ptr, row_idx, val, 1)?;
        let rotated = (0..n as u32).filter(|&v| rotated[v as usize]).collect();
        Ok(Self { lap, partition, solver, rotated, options, owner })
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

    /// A whole mesh of finite input and one finite target per constraint.
    fn solve_with_energies_checks(&self, input: &[Vec3], targets: &[Vec3]) -> Result<()> {
        let p = &self.partition;
        if input.len() != p.role.len() || targets.len() != p.constrained.len() {
            return Err(Error::invalid(
                self.owner,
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
                self.owner,
                format!("target of vertex {} is not finite: {:?}", p.constrained[k], targets[k]),
                "give finite coordinates",
            ));
        }
        if let Some(v) = sketchface_core::mesh::first_non_finite(input) {
            return Err(Error::invalid(self.owner, format!("input vertex {v} is not finite"), "give finite input positions"));
        }
        Ok(())
    }

    /// Deforms `input` so constrained vertices reach `targets`; also returns
    /// the energy after each iteration (the first entry: after the initial
    /// step with every rotation the identity).
    ///
    /// # Errors
    /// [`Error::Invalid`] for a wrong count or non-finite values.
    pub fn solve_with_energies(&self, input: &[Vec3], targets: &[Vec3]) -> Result<(Vec<Vec3>, Vec<f64>)> {
        self.solve_with_energies_checks(input, targets)?;
        let p = &self.partition;
        let mut current = input.to_vec();
        for (&v, t) in p.constrained.iter().zip(targets) {
            current[v as usize] = *t;
        }
        let mut rot = vec![Matrix3::identity(); input.len()];
        self.global_step(input, &mut current, &rot);
        let mut energies = vec![self.energy(input, &current, &rot)];
        self.iterate(input, &mut current, &mut rot, Some(&mut energies));
        Ok((current, energies))
    }

    /// As [`Arap::solve_with_energies`] (`rest` the input shape), but the
    /// iterations start from `start` (its constrained vertices moved to
    /// `targets`) instead of the Laplacian step: a shape to be made more
    /// rigid, e.g. another deformer's result.
    ///
    /// # Errors
    /// As [`Arap::solve_with_energies`], and for a `start` of the wrong length.
    pub fn solve_from(&self, rest: &[Vec3], start: &[Vec3], targets: &[Vec3]) -> Result<Vec<Vec3>> {
        if start.len() != rest.len() {
            return Err(Error::invalid(
                self.owner,
                format!("{} start positions for {} vertices", start.len(), rest.len()),
                "give the whole mesh",
            ));
        }
        // The checks of the input and the targets.
        self.solve_with_energies_checks(rest, targets)?;
        let mut current = start.to_vec();
        for (&v, t) in self.partition.constrained.iter().zip(targets) {
            current[v as usize] = *t;
        }
        let mut rot = vec![Matrix3::identity(); rest.len()];
        self.iterate(rest, &mut current, &mut rot, None);
        Ok(current)
    }

    /// The local/global iterations; each one's energy into `energies`
    /// when given.
    fn iterate(&self, input: &[Vec3], current: &mut [Vec3], rot: &mut [Matrix3<f64>], mut energies: Option<&mut Vec<f64>>) {
        for _ in 0..self.options.iterations {
            self.local_step(input, current, rot);
            self.global_step(input, current, rot);
            if let Some(e) = energies.as_deref_mut() {
                e.push(self.energy(input, current, rot));
            }
        }
    }
}
