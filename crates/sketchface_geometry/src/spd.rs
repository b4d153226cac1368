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
    values: Values,
}

/// The precision a factor is computed and kept in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Precision {
    /// Double.
    #[default]
    F64,
    /// Single: half the memory, about half the solve time; accurate to
    /// about `1e-7` times the matrix's condition number.
    F32,
    /// Single where it solves the matrix to [`AUTO_TOLERANCE`] (measured
    /// once, on a fixed right-hand side), else double.
    Auto,
}

/// The largest relative solve error [`Precision::Auto`] accepts from a
/// single-precision factor: a thousandth of the answer (for F2, of its
/// correction: 10 µm on a 1 cm correction, a twentieth of a pixel where a
/// face spans 1000 pixels). The probe's pseudo-random right-hand side
/// excites the weakest modes most, so it overstates the error of smooth
/// right-hand sides: on ICT's face area the probe reads 1.2e-4 where F2's
/// answers are off by 3e-5 (BENCHMARKS.md).
pub const AUTO_TOLERANCE: f64 = 1e-3;

/// The factor's values, in the precision it was computed in.
#[derive(Debug)]
enum Values {
    F64(Vec<f64>),
    F32(Vec<f32>),
}

impl Values {
    fn len(&self) -> usize {
        match self {
            Self::F64(v) => v.len(),
            Self::F32(v) => v.len(),
        }
    }
}

/// Flushes subnormal floats to zero on this thread while it lives (x86-64;
/// elsewhere it does nothing). A Cholesky factor's entries far from the
/// diagonal decay geometrically; in single precision they reach the
/// subnormal range (below 1.2e-38), where each operation costs about a
/// hundred times more: on ICT the factorisation took 227 ms instead of 63.
/// Values that small are below the factor's precision anyway.
struct FlushSubnormals {
    #[cfg(target_arch = "x86_64")]
    saved: u32,
}

impl FlushSubnormals {
    #[allow(deprecated)]
    fn new() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: reading and writing MXCSR only changes how this
            // thread rounds subnormal results and inputs (FTZ, bit 15; DAZ,
            // bit 6); the previous value is restored on drop.
            let saved = unsafe { std::arch::x86_64::_mm_getcsr() };
            unsafe { std::arch::x86_64::_mm_setcsr(saved | 0x8040) };
            Self { saved }
        }
        #[cfg(not(target_arch = "x86_64"))]
        Self {}
    }
}

impl Drop for FlushSubnormals {
    #[allow(deprecated)]
    fn drop(&mut self) {
        // SAFETY: restores the value read in `new`.
        #[cfg(target_arch = "x86_64")]
        unsafe {
            std::arch::x86_64::_mm_setcsr(self.saved)
        };
    }
}

/// The numeric Cholesky factor of `matrix` with `symbolic`'s structure.
fn factor_numeric<T: faer::traits::ComplexField<Real = T> + faer::traits::RealField + Copy>(
    owner: &str,
    symbolic: &SymbolicCholesky<usize>,
    matrix: &SparseColMat<usize, T>,
) -> Result<Vec<T>> {
    let _flush = FlushSubnormals::new();
    let mut values = vec![T::zero_impl(); symbolic.len_val()];
    let mut mem =
        MemBuffer::try_new(symbolic.factorize_numeric_llt_scratch::<T>(Par::Seq, Default::default())).map_err(|e| not_spd(owner, e))?;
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
    Ok(values)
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
        Self::with_precision(owner, matrix, block, Precision::F64)
    }

    /// As [`SpdSolver::new`], with the factor kept in `precision`.
    ///
    /// # Errors
    /// As [`SpdSolver::new`].
    pub fn with_precision(owner: &str, matrix: &SparseColMat<usize, f64>, block: usize, precision: Precision) -> Result<Self> {
        let n = matrix.nrows();
        let fwd = if block > 1 && n.is_multiple_of(block) && n > 0 { Some(block_ordering(owner, matrix, block)?) } else { None };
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
        let single = |symbolic: &SymbolicCholesky<usize>| -> Result<Values> {
            let m32 = SparseColMat::new(
                matrix.symbolic().to_owned().map_err(|e| not_spd(owner, e))?,
                matrix.val().iter().map(|&x| x as f32).collect(),
            );
            Ok(Values::F32(factor_numeric(owner, symbolic, &m32)?))
        };
        let values = match precision {
            Precision::F64 => Values::F64(factor_numeric(owner, &symbolic, matrix)?),
            Precision::F32 => single(&symbolic)?,
            Precision::Auto => {
                // A single-precision factor where it solves this matrix to
                // AUTO_TOLERANCE, else double.
                let values = single(&symbolic)?;
                let mut solver = Self { n, symbolic, values };
                if solver.probe_error(matrix) > AUTO_TOLERANCE {
                    solver.values = Values::F64(factor_numeric(owner, &solver.symbolic, matrix)?);
                }
                return Ok(solver);
            }
        };
        Ok(Self { n, symbolic, values })
    }

    /// The relative error of one solve of a fixed pseudo-random right-hand
    /// side, estimated by one step of iterative refinement in double
    /// precision: `|A^-1 r| / |x|` with `r = b - A x`.
    fn probe_error(&self, matrix: &SparseColMat<usize, f64>) -> f64 {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let b: Vec<f64> = (0..self.n)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let mut x = b.clone();
        self.solve_columns(&mut x);
        let mut r: Vec<f64> = b.iter().map(|v| -v).collect();
        mul_add(matrix, &x, &mut r);
        self.solve_columns(&mut r);
        let norm = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
        let e = norm(&r) / norm(&x);
        if e.is_finite() { e } else { f64::INFINITY }
    }

    /// Factors an SPD matrix given in compressed columns (rows sorted in
    /// each column, both triangles present).
    ///
    /// # Errors
    /// As [`SpdSolver::new`].
    pub fn from_csc(owner: &str, n: usize, col_ptr: Vec<usize>, row_idx: Vec<usize>, val: Vec<f64>, block: usize) -> Result<Self> {
        Self::from_csc_with(owner, n, col_ptr, row_idx, val, block, Precision::F64)
    }

    /// As [`SpdSolver::from_csc`], with the factor kept in `precision`.
    ///
    /// # Errors
    /// As [`SpdSolver::new`].
    pub fn from_csc_with(
        owner: &str,
        n: usize,
        col_ptr: Vec<usize>,
        row_idx: Vec<usize>,
        val: Vec<f64>,
        block: usize,
        precision: Precision,
    ) -> Result<Self> {
        let symbolic = faer::sparse::SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        Self::with_precision(owner, &SparseColMat::new(symbolic, val), block, precision)
    }

    /// Whether the factor is kept in single precision.
    pub fn is_single(&self) -> bool {
        matches!(self.values, Values::F32(_))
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
        match &self.values {
            Values::F64(values) => {
                let m = faer::MatMut::from_column_major_slice_mut(&mut rhs[..n * k], n, k);
                let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(k, Par::Seq));
                LltRef::new(&self.symbolic, values).solve_in_place_with_conj(Conj::No, m, Par::Seq, MemStack::new(&mut mem));
            }
            Values::F32(values) => {
                let _flush = FlushSubnormals::new();
                let mut r32: Vec<f32> = rhs[..n * k].iter().map(|&x| x as f32).collect();
                let m = faer::MatMut::from_column_major_slice_mut(&mut r32, n, k);
                let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f32>(k, Par::Seq));
                LltRef::new(&self.symbolic, values).solve_in_place_with_conj(Conj::No, m, Par::Seq, MemStack::new(&mut mem));
                for (x, y) in rhs.iter_mut().zip(r32) {
                    *x = f64::from(y);
                }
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

    /// The tridiagonal `[-1, d, -1]` of size `n`.
    fn tridiagonal(n: usize, d: f64) -> SparseColMat<usize, f64> {
        let mut b = SparseBuilder::new(n, n);
        for i in 0..n {
            b.add(i, i, d);
            if i + 1 < n {
                b.add(i, i + 1, -1.0);
                b.add(i + 1, i, -1.0);
            }
        }
        b.build("t").unwrap()
    }

    #[test]
    fn auto_precision_keeps_single_where_it_is_accurate_and_double_where_not() {
        // Well conditioned (eigenvalues in [2, 6]): single, and accurate.
        let well = tridiagonal(500, 4.0);
        let s = SpdSolver::with_precision("t", &well, 1, Precision::Auto).unwrap();
        assert!(s.is_single());
        let mut x = vec![1.0; 500];
        s.solve_columns(&mut x);
        let mut r = vec![-1.0; 500];
        mul_add(&well, &x, &mut r);
        assert!(r.iter().all(|v| v.abs() < 1e-5), "{:?}", r.iter().fold(0.0f64, |a, v| a.max(v.abs())));
        // A 1D Laplacian with a tiny shift (condition number about 1e8):
        // single precision would be off by more than the tolerance.
        let ill = tridiagonal(3000, 2.0 + 1e-9);
        let s = SpdSolver::with_precision("t", &ill, 1, Precision::Auto).unwrap();
        assert!(!s.is_single());
        assert!(SpdSolver::with_precision("t", &ill, 1, Precision::F32).unwrap().is_single());
    }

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
