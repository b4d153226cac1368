//! Shape names as rigs spell them: [`sketchface_core::shape_names`], which
//! F1's animator prior reads too (basic shapes against families made for
//! other uses).

pub use sketchface_core::shape_names::*;
