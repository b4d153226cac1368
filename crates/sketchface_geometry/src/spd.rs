//! Sparse symmetric positive definite systems: assemble from triplets,
//! factor once (faer's supernodal Cholesky with fill-reducing ordering),
//! solve many.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{LltRef, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, Par, Side};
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

/// A factored SPD matrix (supernodal Cholesky, sequential: on this
/// project's 2-core machines faer's parallel kernels were slower for these
/// sizes, see BENCHMARKS.md).
#[derive(Debug)]
pub struct SpdSolver {
    n: usize,
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
}

fn not_spd(owner: &str, e: impl std::fmt::Debug) -> Error {
    Error::invalid(
        owner,
        format!("the system matrix is not positive definite ({e:?}): the deformation is undetermined"),
        "constrain at least one vertex in every part of the region of interest",
    )
}

/// A fill-reducing ordering computed on `block x block` blocks (one per
/// vertex when the unknowns are x, y, z), expanded to the scalar unknowns:
/// the blocks stay together (bigger supernodes) and AMD runs on a graph a
/// ninth the size.
fn block_ordering(owner: &str, matrix: &SparseColMat<usize, f64>, block: usize) -> Result<Vec<usize>> {
    let n = matrix.nrows();
    let nb = n / block;
    let col_ptr = matrix.symbolic().col_ptr();
    let row_idx = matrix.symbolic().row_idx();
    let mut bptr = vec![0usize];
    let mut bidx = Vec::new();
    let mut mark = vec![usize::MAX; nb];
    for bc in 0..nb {
        let start = bidx.len();
        for c in bc * block..(bc + 1) * block {
            for &r in &row_idx[col_ptr[c]..col_ptr[c + 1]] {
                let br = r / block;
                if mark[br] != bc {
                    mark[br] = bc;
                    bidx.push(br);
                }
            }
        }
        bidx[start..].sort_unstable();
        bptr.push(bidx.len());
    }
    let nnz = bidx.len();
    let pattern = faer::sparse::SymbolicSparseColMat::new_checked(nb, nb, bptr, None, bidx);
    let mut perm = vec![0usize; nb];
    let mut perm_inv = vec![0usize; nb];
    let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(nb, nnz)).map_err(|e| not_spd(owner, e))?;
    amd::order(&mut perm, &mut perm_inv, pattern.as_ref(), Default::default(), MemStack::new(&mut mem)).map_err(|e| not_spd(owner, e))?;
    Ok(perm.iter().flat_map(|&b| (0..block).map(move |k| b * block + k)).collect())
}

impl SpdSolver {
    /// Factors a symmetric positive definite matrix (both triangles given).
    /// `block`: size of the blocks the unknowns come in (3 for x, y, z of
    /// one vertex, 1 otherwise), used for the ordering.
    ///
    /// # Errors
    /// [`Error::Invalid`] if it is not positive definite (a singular or
    /// ill-posed deformation).
    pub fn new(owner: &str, matrix: &SparseColMat<usize, f64>, block: usize) -> Result<Self> {
        let n = matrix.nrows();
        let fwd = if block > 1 && n % block == 0 && n > 0 { Some(block_ordering(owner, matrix, block)?) } else { None };
        let perm = fwd.map(|f| {
            let mut inv = vec![0usize; n];
            for (i, &p) in f.iter().enumerate() {
                inv[p] = i;
            }
            faer::perm::Perm::new_checked(f.into_boxed_slice(), inv.into_boxed_slice(), n)
        });
        let ordering = match &perm {
            Some(p) => SymmetricOrdering::Custom(p.as_ref()),
            None => SymmetricOrdering::Amd,
        };
        let symbolic =
            factorize_symbolic_cholesky(matrix.symbolic(), Side::Lower, ordering, Default::default()).map_err(|e| not_spd(owner, e))?;
        let mut values = vec![0.0; symbolic.len_val()];
        let mut mem = MemBuffer::try_new(symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()))
            .map_err(|e| not_spd(owner, e))?;
        symbolic
            .factorize_numeric_llt(
                &mut values,
                matrix.as_ref(),
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| not_spd(owner, e))?;
        Ok(Self { n, symbolic, values })
    }

    /// Factors an SPD matrix given in compressed columns (rows sorted in
    /// each column, both triangles present).
    ///
    /// # Errors
    /// As [`SpdSolver::new`].
    pub fn from_csc(owner: &str, n: usize, col_ptr: Vec<usize>, row_idx: Vec<usize>, val: Vec<f64>, block: usize) -> Result<Self> {
        let symbolic = faer::sparse::SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        Self::new(owner, &SparseColMat::new(symbolic, val), block)
    }

    /// Size of the system.
    pub fn size(&self) -> usize {
        self.n
    }

    /// Non-zeros of the Cholesky factor.
    pub fn factor_nnz(&self) -> usize {
        self.values.len()
    }

    /// Solves `A x = b` for `k` right-hand sides stored column after column
    /// in `rhs` (length `n * k`), in place.
    pub fn solve_columns(&self, rhs: &mut [f64]) {
        let n = self.n;
        let k = rhs.len() / n.max(1);
        if n == 0 || k == 0 {
            return;
        }
        let m = faer::MatMut::from_column_major_slice_mut(&mut rhs[..n * k], n, k);
        let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(k, Par::Seq));
        LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(Conj::No, m, Par::Seq, MemStack::new(&mut mem));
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
        let s = SpdSolver::new("t", &a, 1).unwrap();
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
        assert!(SpdSolver::new("t", &z.build("t").unwrap(), 1).is_err());
    }
}
