//! Sparse symmetric positive definite systems: assemble from triplets,
//! factor once (faer's supernodal Cholesky with fill-reducing ordering),
//! solve many.

use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};
use sketchface_core::{Error, Result};

/// Collects `(row, col, value)` entries; repeated entries are summed.
#[derive(Clone, Debug, Default)]
pub struct SparseBuilder {
    rows: usize,
    cols: usize,
    entries: Vec<Triplet<usize, usize, f64>>,
}

impl SparseBuilder {
    /// An empty `rows x cols` matrix.
    pub fn new(rows: usize, cols: usize) -> Self {
        Self { rows, cols, entries: Vec::new() }
    }

    /// Adds `value` at `(row, col)`.
    pub fn add(&mut self, row: usize, col: usize, value: f64) {
        if value != 0.0 {
            self.entries.push(Triplet::new(row, col, value));
        }
    }

    /// Number of entries added so far.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether nothing was added.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The compressed-column matrix.
    ///
    /// # Errors
    /// [`Error::Invalid`] if an index is out of range.
    pub fn build(&self, owner: &str) -> Result<SparseColMat<usize, f64>> {
        SparseColMat::try_new_from_triplets(self.rows, self.cols, &self.entries)
            .map_err(|e| Error::invalid(owner, format!("cannot assemble the sparse system: {e:?}"), "report this bug"))
    }
}

/// A factored SPD matrix.
#[derive(Debug)]
pub struct SpdSolver {
    n: usize,
    llt: faer::sparse::linalg::solvers::Llt<usize, f64>,
}

impl SpdSolver {
    /// Factors a symmetric positive definite matrix (both triangles given).
    ///
    /// # Errors
    /// [`Error::Invalid`] if it is not positive definite (a singular or
    /// ill-posed deformation).
    pub fn new(owner: &str, matrix: &SparseColMat<usize, f64>) -> Result<Self> {
        let n = matrix.nrows();
        let llt = matrix.sp_cholesky(Side::Lower).map_err(|e| {
            Error::invalid(
                owner,
                format!("the system matrix is not positive definite ({e:?}): the deformation is undetermined"),
                "constrain at least one vertex in every part of the region of interest",
            )
        })?;
        Ok(Self { n, llt })
    }

    /// Factors an SPD matrix given in compressed columns (rows sorted in
    /// each column, both triangles present).
    ///
    /// # Errors
    /// As [`SpdSolver::new`].
    pub fn from_csc(owner: &str, n: usize, col_ptr: Vec<usize>, row_idx: Vec<usize>, val: Vec<f64>) -> Result<Self> {
        let symbolic = faer::sparse::SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        Self::new(owner, &SparseColMat::new(symbolic, val))
    }

    /// Size of the system.
    pub fn size(&self) -> usize {
        self.n
    }

    /// Solves `A x = b` for `k` right-hand sides stored column after column
    /// in `rhs` (length `n * k`), in place.
    pub fn solve_columns(&self, rhs: &mut [f64]) {
        let k = rhs.len() / self.n.max(1);
        let mut m = Mat::<f64>::from_fn(self.n, k, |i, j| rhs[j * self.n + i]);
        self.llt.solve_in_place(m.as_mut());
        for j in 0..k {
            for i in 0..self.n {
                rhs[j * self.n + i] = m[(i, j)];
            }
        }
    }
}

/// `y += A x` for a compressed-column matrix.
pub fn mul_add(a: &SparseColMat<usize, f64>, x: &[f64], y: &mut [f64]) {
    let col_ptr = a.symbolic().col_ptr();
    let row_idx = a.symbolic().row_idx();
    let val = a.val();
    for (j, &xj) in x.iter().enumerate() {
        if xj == 0.0 {
            continue;
        }
        for k in col_ptr[j]..col_ptr[j + 1] {
            y[row_idx[k]] += val[k] * xj;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_small_spd_system_and_rejects_a_singular_one() {
        let mut b = SparseBuilder::new(3, 3);
        for (i, j, v) in [(0, 0, 4.0), (1, 1, 3.0), (2, 2, 2.0), (0, 1, 1.0), (1, 0, 1.0), (2, 2, 1.0)] {
            b.add(i, j, v);
        }
        let a = b.build("t").unwrap();
        let s = SpdSolver::new("t", &a).unwrap();
        let mut x = vec![1.0, 2.0, 3.0, 0.0, 0.0, 3.0];
        s.solve_columns(&mut x);
        // [[4,1,0],[1,3,0],[0,0,3]] x = (1,2,3) -> x = (1/11, 7/11, 1)
        assert!((x[0] - 1.0 / 11.0).abs() < 1e-12 && (x[1] - 7.0 / 11.0).abs() < 1e-12 && (x[2] - 1.0).abs() < 1e-12);
        assert!((x[5] - 1.0).abs() < 1e-12);
        let mut y = vec![0.0; 3];
        mul_add(&a, &[1.0, 0.0, 0.0], &mut y);
        assert_eq!(y, vec![4.0, 1.0, 0.0]);
        let mut z = SparseBuilder::new(2, 2);
        z.add(0, 0, 1.0);
        z.add(0, 1, 1.0);
        z.add(1, 0, 1.0);
        z.add(1, 1, 1.0);
        assert!(SpdSolver::new("t", &z.build("t").unwrap()).is_err());
    }
}
