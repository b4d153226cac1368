//! Lengths: the unit a rig is authored in, and the rig's own length scale.
//!
//! Two different things, kept apart on purpose:
//!
//! * the **unit** (`mm`, `cm`, `m`) says what one coordinate means. It is
//!   used only at the edges: `info` prints it, glTF output is written in
//!   metres (the glTF convention), OBJ output stays in the rig's unit. The
//!   method never reads it.
//! * the **length scale** is measured on the rig itself (see
//!   [`length_scale`]: the reach of a typical shape), and every length-bearing parameter of the method
//!   (F1's `alpha`, the correspondence's `beta`) is relative to it, so a rig
//!   and a copy of it scaled by any factor and moved anywhere give the same
//!   weights, the same correspondence and the same result up to that factor.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::{Mesh, Vec3};

/// The unit a rig's coordinates are in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum LengthUnit {
    #[serde(rename = "mm")]
    Millimetre,
    #[serde(rename = "cm")]
    Centimetre,
    #[serde(rename = "m")]
    Metre,
}

impl LengthUnit {
    /// Metres in one unit.
    pub fn metres(self) -> f64 {
        match self {
            Self::Millimetre => 1e-3,
            Self::Centimetre => 1e-2,
            Self::Metre => 1.0,
        }
    }

    /// Units in one metre (exact: 1000, 100, 1).
    pub fn per_metre(self) -> f64 {
        match self {
            Self::Millimetre => 1e3,
            Self::Centimetre => 1e2,
            Self::Metre => 1.0,
        }
    }

    /// `mm`, `cm` or `m`.
    pub fn symbol(self) -> &'static str {
        match self {
            Self::Millimetre => "mm",
            Self::Centimetre => "cm",
            Self::Metre => "m",
        }
    }

    /// Parses `mm`, `cm` or `m` (also `millimetre(s)`, `centimeter(s)`, ...).
    ///
    /// # Errors
    /// [`Error::Invalid`] for anything else.
    pub fn parse(text: &str) -> Result<Self> {
        match text.trim().to_ascii_lowercase().as_str() {
            "mm" | "millimetre" | "millimetres" | "millimeter" | "millimeters" => Ok(Self::Millimetre),
            "cm" | "centimetre" | "centimetres" | "centimeter" | "centimeters" => Ok(Self::Centimetre),
            "m" | "metre" | "metres" | "meter" | "meters" => Ok(Self::Metre),
            other => Err(Error::invalid("unit", format!("unknown length unit `{other}`"), "use mm, cm or m")),
        }
    }

    /// The unit a face of this size (the animated part's bounding-box
    /// diagonal, see [`face_size`]) is most likely authored in: human and
    /// stylised faces are 10 to 60 cm across, so a size below 3 reads as
    /// metres, below 100 as centimetres, above as millimetres.
    pub fn guess(face_size: f64) -> Self {
        if face_size < 3.0 {
            Self::Metre
        } else if face_size < 100.0 {
            Self::Centimetre
        } else {
            Self::Millimetre
        }
    }
}

impl std::fmt::Display for LengthUnit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.symbol())
    }
}

/// Where a rig's unit came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnitSource {
    /// Said by the user (`rig.json`'s `unit`, `--unit`, a script).
    Declared,
    /// Fixed by the file format (glTF is metres).
    Format,
    /// Guessed from the face's size ([`LengthUnit::guess`]); say it in
    /// `rig.json` to be sure.
    Guessed,
}

/// The vertices a rig's shapes move: each shape's vertices that move by
/// more than 1 % of that shape's largest displacement (so exporters'
/// round-off spread over the whole head does not count). Empty without
/// shapes.
pub fn animated_vertices(vertex_count: usize, shapes: &[crate::Shape]) -> Vec<bool> {
    let mut moved = vec![false; vertex_count];
    for s in shapes {
        let max = s.stats().max_displacement;
        for (i, d) in s.iter() {
            if d.norm() > 0.01 * max
                && let Some(m) = moved.get_mut(i)
            {
                *m = true;
            }
        }
    }
    moved
}

/// Which shapes move the face: those that move a vertex of the face's
/// part (the connected part of the surface, split copies at seams joined
/// by position, that the most shapes move; ties: the most moved entries),
/// and those that move only vertices inside the face's box (the bounding
/// box of what the first kind animates: eyeballs, teeth, a pupil). A shape
/// that moves other parts out there (a "hide hair" or "hide earrings"
/// shape, an accessory's own motion), a toggle ([`crate::toggles`]: a part
/// shrunk to a point or moved away, wherever it lives) or a shape that
/// moves nothing is not the face's, and sets neither [`face_size`] nor
/// [`length_scale`]. All `true` when at most one part moves and no shape
/// toggles.
pub fn face_shapes(neutral: &Mesh, shapes: &[crate::Shape]) -> Vec<bool> {
    let n = neutral.vertex_count();
    let mut toggle = vec![false; shapes.len()];
    for t in crate::toggles::toggles(neutral, shapes) {
        toggle[t.shape] = true;
    }
    let label = parts(neutral);
    let parts_count = label.iter().copied().max().map_or(0, |m| m as usize + 1);
    // Per part: how many shapes move it, and how many entries.
    let mut by_shapes = vec![0usize; parts_count];
    let mut entries = vec![0usize; parts_count];
    let mut seen = vec![usize::MAX; parts_count];
    for (k, s) in shapes.iter().enumerate().filter(|(k, _)| !toggle[*k]) {
        for &v in s.indices() {
            let Some(&l) = label.get(v as usize) else { continue };
            let l = l as usize;
            entries[l] += 1;
            if seen[l] != k {
                seen[l] = k;
                by_shapes[l] += 1;
            }
        }
    }
    let moving = by_shapes.iter().filter(|&&c| c > 0).count();
    if n == 0 || (moving <= 1 && !toggle.contains(&true)) {
        return vec![true; shapes.len()];
    }
    let face = (0..parts_count).max_by_key(|&l| (by_shapes[l], entries[l])).unwrap_or(0) as u32;
    let mut keep: Vec<bool> =
        shapes.iter().zip(&toggle).map(|(s, t)| !t && s.indices().iter().any(|&v| label.get(v as usize) == Some(&face))).collect();
    let touching: Vec<crate::Shape> = shapes.iter().zip(&keep).filter(|(_, k)| **k).map(|(s, _)| s.clone()).collect();
    let moved = animated_vertices(n, &touching);
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    for (p, &m) in neutral.positions.iter().zip(&moved) {
        if m {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
    }
    let slack = 1e-9 * (hi - lo).norm();
    let inside = |p: &Vec3| (0..3).all(|c| p[c] >= lo[c] - slack && p[c] <= hi[c] + slack);
    for (k, s) in shapes.iter().enumerate() {
        if !keep[k] && !toggle[k] {
            let max = s.stats().max_displacement;
            let mut any = false;
            keep[k] = s.iter().filter(|(_, d)| d.norm() > 0.01 * max).all(|(v, _)| {
                any = true;
                neutral.positions.get(v).is_some_and(inside)
            }) && any;
        }
    }
    keep
}

pub use crate::mesh::parts;

/// The shapes that [`face_shapes`] keeps.
fn the_face_shapes(neutral: &Mesh, shapes: &[crate::Shape]) -> Vec<crate::Shape> {
    let keep = face_shapes(neutral, shapes);
    if keep.iter().all(|&k| k) {
        return shapes.to_vec();
    }
    shapes.iter().zip(&keep).filter(|(_, k)| **k).map(|(s, _)| s.clone()).collect()
}

/// The face's size: the bounding-box diagonal of the vertices the face's
/// shapes ([`face_shapes`]) animate ([`animated_vertices`]), or of the
/// whole neutral when no shape moves anything. In the rig's own units; 0
/// for an empty mesh.
pub fn face_size(neutral: &Mesh, shapes: &[crate::Shape]) -> f64 {
    let shapes = &the_face_shapes(neutral, shapes);
    let moved = animated_vertices(neutral.vertex_count(), shapes);
    let any = moved.iter().any(|&m| m);
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    for (p, &m) in neutral.positions.iter().zip(&moved) {
        if m || !any {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
    }
    if lo.x > hi.x { 0.0 } else { (hi - lo).norm() }
}

/// ICT-FaceKit's shape reach ([`shape_reach`]) in centimetres, which
/// [`length_scale`] divides by: the method's length-bearing parameters
/// (the paper's `alpha = 0.1`, `beta = 0.01`) were tuned on ICT in
/// centimetres, and this keeps their meaning there (scale 1 within 1e-9).
pub const REFERENCE_SHAPE_REACH: f64 = 0.773510354;

/// The reach of a typical shape: the median, over the shapes that move
/// anything, of each shape's largest vertex displacement (the mean of the
/// two middle ones for an even count). It does not depend on the mesh's
/// resolution, on where the rig sits, or on a few extreme shapes (a head
/// turn, a pupil dilation); it is what F1 balances its weights against.
/// `None` when no shape moves anything.
pub fn shape_reach(shapes: &[crate::Shape]) -> Option<f64> {
    let mut m: Vec<f64> = shapes.iter().map(|s| s.stats().max_displacement).filter(|&d| d > 0.0 && d.is_finite()).collect();
    if m.is_empty() {
        return None;
    }
    m.sort_by(f64::total_cmp);
    let k = m.len() / 2;
    Some(if m.len() % 2 == 1 { m[k] } else { 0.5 * (m[k - 1] + m[k]) })
}

/// ICT-FaceKit's neutral bounding-box diagonal in centimetres: the
/// fallback reference for a rig whose shapes move nothing.
const REFERENCE_DIAGONAL: f64 = 47.520;

/// The rig's length scale: [`shape_reach`] of the face's shapes ([`face_shapes`]) / [`REFERENCE_SHAPE_REACH`]:
/// 1 on ICT-FaceKit in centimetres, 0.01 on the same face in metres,
/// 0.916 on the built-in head. Every length-bearing parameter is relative
/// to it: F1 weighs `alpha * scale^2 * ||w - w0||^2` against the squared
/// landmark distances, and eq. 2 adds `beta * scale^2` times the bend
/// differences, so `alpha` and `beta` are plain numbers. A rig whose shapes
/// move nothing is measured by its neutral's bounding-box diagonal in
/// ICT's proportion; an empty one has scale 1.
pub fn length_scale(neutral: &Mesh, shapes: &[crate::Shape]) -> f64 {
    let s = match shape_reach(&the_face_shapes(neutral, shapes)) {
        Some(r) => r / REFERENCE_SHAPE_REACH,
        None => {
            let (lo, hi) = neutral.bounds();
            (hi - lo).norm() / REFERENCE_DIAGONAL
        }
    };
    if s.is_finite() && s > 0.0 { s } else { 1.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Shape, Topology};
    use std::sync::Arc;

    #[test]
    fn units_parse_and_guess() {
        assert_eq!(LengthUnit::parse("CM").unwrap(), LengthUnit::Centimetre);
        assert_eq!(LengthUnit::parse(" metres ").unwrap(), LengthUnit::Metre);
        assert_eq!(LengthUnit::parse("millimeter").unwrap(), LengthUnit::Millimetre);
        assert!(LengthUnit::parse("inch").unwrap_err().to_string().contains("use mm, cm or m"));
        // A 25 cm face in each unit.
        assert_eq!(LengthUnit::guess(0.25), LengthUnit::Metre);
        assert_eq!(LengthUnit::guess(25.0), LengthUnit::Centimetre);
        assert_eq!(LengthUnit::guess(250.0), LengthUnit::Millimetre);
        assert_eq!(LengthUnit::Centimetre.metres() * LengthUnit::Centimetre.per_metre(), 1.0);
    }

    #[test]
    fn the_scale_is_the_median_reach_and_scales_with_the_rig() {
        let t = Arc::new(Topology::from_triangles("t", 3, &[[0, 1, 2]]).unwrap());
        let mesh = Mesh::new("t", vec![Vec3::zeros(), Vec3::x() * 10.0, Vec3::y() * 10.0], t).unwrap();
        let shape = |name: &str, d: f32| Shape::from_sparse(name, vec![1], vec![[0.0, d, 0.0]]).unwrap();
        // Odd count: the middle one; a huge outlier does not matter.
        let shapes = vec![shape("a", 0.5), shape("b", 2.0), shape("c", 1000.0)];
        assert_eq!(shape_reach(&shapes), Some(2.0));
        assert!((length_scale(&mesh, &shapes) - 2.0 / REFERENCE_SHAPE_REACH).abs() < 1e-12);
        // Even count: the mean of the two middle ones.
        assert_eq!(shape_reach(&shapes[..2]), Some(1.25));
        // No motion: the bounding box in ICT's proportion.
        let d = (200.0f64).sqrt();
        assert!((length_scale(&mesh, &[]) - d / REFERENCE_DIAGONAL).abs() < 1e-12);
        assert_eq!(shape_reach(&[]), None);
        // Face size: what the shapes move (vertex 1 only here: a point).
        assert_eq!(face_size(&mesh, &shapes), 0.0);
        assert!((face_size(&mesh, &[]) - d).abs() < 1e-12);
    }
}
