//! Mesh operators shared by the deformer plugins (`deform.lse`,
//! `deform.arap`): Laplacian weights, the split of a mesh into free,
//! constrained and fixed vertices with its checks, and a sparse symmetric
//! positive definite solver (faer's supernodal Cholesky).
//!
//! Plugins never depend on each other; what two deformers share lives here.

pub mod chain;
pub mod laplacian;
pub mod partition;
pub mod rotation;
pub mod spd;
pub mod testing;

pub use laplacian::{Laplacian, LaplacianKind};
pub use partition::Partition;
pub use spd::{Precision, SparseBuilder, SpdSolver};
