//! Mesh operators shared by the deformer plugins (`deform.lse`,
//! `deform.arap`): Laplacian weights, the split of a mesh into free,
//! constrained and fixed vertices with its checks, and a sparse symmetric
//! positive definite solver (faer's supernodal Cholesky).
//!
//! Plugins never depend on each other; what two deformers share lives here.

pub mod arap;
pub mod box_qp;
pub mod chain;
pub mod fold_repair;
pub mod laplacian;
pub mod partition;
pub mod rotation;
pub mod spd;
pub mod testing;

pub use laplacian::{Laplacian, LaplacianKind};
pub use partition::Partition;
pub use spd::{Precision, SparseBuilder, SpdSolver};

/// Per vertex of `n`, whether it is in `set` (`None`: every vertex);
/// indices past `n` are ignored (their owner reports them).
pub fn vertex_mask(n: usize, set: Option<&[u32]>) -> Vec<bool> {
    match set {
        Some(set) => {
            let mut mask = vec![false; n];
            for &v in set {
                if let Some(m) = mask.get_mut(v as usize) {
                    *m = true;
                }
            }
            mask
        }
        None => vec![true; n],
    }
}
