//! The stages of a run, each a function from one typed value to the next,
//! each in its own file, and the caches a warm edit reuses, each under a
//! typed key of what it depends on:
//!
//! ```text
//! lift.rs      the job's strokes ──► Lifted (tidied, resampled, lifted)       Caches::lifted
//! search.rs    Lifted ──► SearchStrokes; Landmarks ──► SearchFit (F1 seen     Caches::search
//!              by the search)
//! schedule.rs  SearchStrokes ──► Assignment (every region's search; in
//!              turn, Jacobi, speculative or a preview: Schedule)
//! fit.rs       Assignment ──► Fitted (F1: weights, B_tmp)                     Caches::fit
//! settle.rs    Fitted ──► Settled (each landmark on its stroke: F2's pins)
//! deform.rs    Settled ──► Deformed (F2 from B_tmp, folds repaired)           Caches::f2
//! metrics.rs   the stages' values ──► Measured (per region, distortion)      Caches::edges
//! caches.rs    Caches and its keys
//! ```

mod caches;
mod deform;
mod fit;
mod lift;
mod metrics;
mod schedule;
mod search;
mod settle;

pub use caches::{Caches, F2Key, LiftKey, SearchKey, SurfaceKey};
pub use deform::{Deformed, deform};
pub use fit::{Fitted, fit, rays};
pub use lift::{Lifted, lift};
pub use metrics::{Measured, Stages, metrics};
pub use schedule::{Assignment, Schedule, assign};
pub use search::{Landmarks, Search, SearchFit, SearchStrokes, Start, search_fit};
pub use settle::{Settled, settle};
