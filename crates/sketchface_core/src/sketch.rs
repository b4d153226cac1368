//! Sketch sources: plugins that read an artist's 2D strokes.

use std::path::Path;

use crate::error::Result;
use crate::Vec2;

/// One stroke: a polyline in image pixels (origin top-left, y down; see
/// [`crate::camera`]) for one named region.
#[derive(Clone, Debug, PartialEq)]
pub struct Stroke {
    /// Region the stroke is for (`mouth`, `eye_l`, ...).
    pub region: String,
    /// Points in drawing order.
    pub points: Vec<Vec2>,
    /// Whether the artist drew a closed outline.
    pub closed: bool,
}

/// Reads strokes from a file format (SVG, JSON, ...).
pub trait SketchSource: Send + Sync {
    /// Stable id, e.g. `sketch.svg`.
    fn id(&self) -> &'static str;
    /// One line for `--help`.
    fn description(&self) -> &'static str;
    /// Lower-case extensions handled.
    fn extensions(&self) -> &'static [&'static str];
    /// All strokes of the file, each naming its region.
    ///
    /// # Errors
    /// Any [`crate::Error`] naming the file and element.
    fn read(&self, path: &Path) -> Result<Vec<Stroke>>;
}
