//! Sketch sources: plugins that read an artist's 2D strokes.

use std::path::Path;

use crate::Vec2;
use crate::error::Result;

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

    /// The file's new content with each of `strokes` in place of its
    /// region's strokes (a region the file has no stroke for is added) and
    /// everything else in the file kept as it was: other regions, other
    /// elements and keys, the file's own layout. `old` is the file's content
    /// now, `None` for a new file over an image of `image` (width, height)
    /// pixels. Nothing is written: the caller writes the bytes (atomically).
    ///
    /// # Errors
    /// [`crate::Error::Parse`] when `old` cannot be read as this format;
    /// [`crate::Error::Invalid`] when the format cannot hold the strokes (the
    /// default: a source that only reads).
    fn write(&self, path: &Path, old: Option<&[u8]>, strokes: &[Stroke], image: (u32, u32)) -> Result<Vec<u8>> {
        let _ = (old, strokes, image);
        Err(crate::Error::invalid(
            path.display().to_string(),
            format!("the `{}` stroke reader cannot write strokes", self.id()),
            "use an .svg or .json stroke file for regions drawn in the monitor",
        ))
    }
}

impl Stroke {
    /// Checks that the stroke can be used: at least 2 finite points and a
    /// non-zero length.
    ///
    /// # Errors
    /// [`crate::Error::Invalid`] naming the region (and `source`, the file).
    pub fn validate(&self, source: &str) -> Result<()> {
        let ctx = format!("{source}: stroke for region `{}`", self.region);
        if self.points.len() < 2 {
            return Err(crate::Error::invalid(ctx, format!("has {} point(s)", self.points.len()), "draw at least two points"));
        }
        if let Some(k) = self.points.iter().position(|p| !(p.x.is_finite() && p.y.is_finite())) {
            return Err(crate::Error::invalid(ctx, format!("point {k} is not finite"), "use finite pixel coordinates"));
        }
        if polyline_length(&self.points, self.closed) <= 1e-9 {
            return Err(crate::Error::invalid(ctx, "has zero length (all points coincide)", "draw a stroke along the feature"));
        }
        Ok(())
    }
}

/// How far outside the camera's picture a stroke point may lie, in
/// pictures (its larger side): a stroke an artist drew overshoots the
/// picture by a little; a point 400,000 px away is a typo or a broken
/// export, and drawing it would walk 400,000 px.
pub const FAR_OUTSIDE: f64 = 10.0;

impl Stroke {
    /// Checks that every point lies within [`FAR_OUTSIDE`] pictures of the
    /// camera's `width` x `height` picture.
    ///
    /// # Errors
    /// [`crate::Error::Invalid`] naming `source` (the file), the region and
    /// the point.
    pub fn check_on_picture(&self, width: u32, height: u32, source: &str) -> Result<()> {
        let (w, h) = (width as f64, height as f64);
        let far = FAR_OUTSIDE * w.max(h);
        let outside = |p: &Vec2| (-p.x).max(p.x - w).max(-p.y).max(p.y - h).max(0.0);
        if let Some((k, p)) = self.points.iter().enumerate().find(|(_, p)| outside(p) > far) {
            return Err(crate::Error::invalid(
                format!("{source}: stroke for region `{}`", self.region),
                format!("point {k} at ({:.2}, {:.2}) is {:.0} px outside the {width} x {height} picture", p.x, p.y, outside(p)),
                "draw the stroke over the picture (`sketchface render --job`); a point this far off is a typo or a broken export",
            ));
        }
        Ok(())
    }
}

/// Checks the strokes' regions against the job's. A stroke file may hold
/// regions the job does not use (one file shared by several jobs): each
/// such region is a note. A name close to one of the job's (`mout`,
/// `Mouth`, `mouth_upper`) is taken for a typo and is an error naming the
/// region it resembles.
///
/// # Errors
/// [`crate::Error::Invalid`] naming the file, the misspelt region and the
/// job's region it resembles.
pub fn check_regions(source: &str, strokes: &[Stroke], regions: &[&str]) -> Result<Vec<String>> {
    let mut unused: Vec<&str> = Vec::new();
    for s in strokes {
        let name = s.region.as_str();
        if regions.contains(&name) || unused.contains(&name) {
            continue;
        }
        if let Some(near) = regions.iter().filter_map(|r| slip_distance(name, r).map(|d| (d, r))).min_by_key(|x| x.0).map(|x| x.1) {
            return Err(crate::Error::invalid(
                source,
                format!("a stroke names region `{name}`, which the job does not define"),
                format!("did you mean `{near}`? Name the stroke after one of the job's regions: {}", regions.join(", ")),
            ));
        }
        unused.push(name);
    }
    Ok(unused
        .iter()
        .map(|name| format!("{source}: strokes for region `{name}` are not used by this job (its regions: {})", regions.join(", ")))
        .collect())
}

/// How far `name` reads as a slip for `region` (0: the same but for case),
/// or `None` when it does not: one the start of the other, or a few letters
/// apart (a third of the shorter).
fn slip_distance(name: &str, region: &str) -> Option<usize> {
    let (a, b) = (name.to_lowercase(), region.to_lowercase());
    let d = strsim::levenshtein(&a, &b);
    let shorter = a.chars().count().min(b.chars().count());
    (a.starts_with(&b) || b.starts_with(&a) || d <= (shorter / 3).max(1)).then_some(d)
}

/// Length of a polyline (closing segment included when `closed`).
pub fn polyline_length<const D: usize>(points: &[nalgebra::SVector<f64, D>], closed: bool) -> f64 {
    let n = points.len();
    let mut len: f64 = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    if closed && n > 1 {
        len += (points[0] - points[n - 1]).norm();
    }
    len
}

/// Cumulative arc length at each point (first 0); for a closed polyline the
/// total including the closing segment is returned as well.
pub fn arc_lengths<const D: usize>(points: &[nalgebra::SVector<f64, D>], closed: bool) -> (Vec<f64>, f64) {
    let mut s = Vec::with_capacity(points.len());
    let mut acc = 0.0;
    for (k, p) in points.iter().enumerate() {
        if k > 0 {
            acc += (p - points[k - 1]).norm();
        }
        s.push(acc);
    }
    if closed && points.len() > 1 {
        acc += (points[0] - points[points.len() - 1]).norm();
    }
    (s, acc)
}

/// Resamples a polyline to `count` points evenly spaced by arc length. An
/// open polyline keeps both ends; a closed one starts at its first point
/// and does not repeat it.
pub fn resample<const D: usize>(points: &[nalgebra::SVector<f64, D>], closed: bool, count: usize) -> Vec<nalgebra::SVector<f64, D>> {
    if points.is_empty() || count == 0 {
        return Vec::new();
    }
    let mut path = points.to_vec();
    if closed {
        path.push(points[0]);
    }
    let (s, total) = arc_lengths(&path, false);
    if total <= 0.0 {
        return vec![points[0]; count];
    }
    let step = if closed { total / count as f64 } else { total / (count.max(2) - 1) as f64 };
    let mut out = Vec::with_capacity(count);
    let mut seg = 0usize;
    for k in 0..count {
        let target = (k as f64 * step).min(total);
        while seg + 2 < path.len() && s[seg + 1] < target {
            seg += 1;
        }
        let (s0, s1) = (s[seg], s[seg + 1]);
        let t = if s1 > s0 { ((target - s0) / (s1 - s0)).clamp(0.0, 1.0) } else { 0.0 };
        out.push(path[seg] + (path[seg + 1] - path[seg]) * t);
    }
    out
}

/// Light smoothing: `iterations` passes of `p_i <- (p_{i-1} + 2 p_i + p_{i+1}) / 4`
/// (ends of an open polyline stay).
pub fn smooth<const D: usize>(points: &[nalgebra::SVector<f64, D>], closed: bool, iterations: usize) -> Vec<nalgebra::SVector<f64, D>> {
    let n = points.len();
    let mut p = points.to_vec();
    if n < 3 {
        return p;
    }
    for _ in 0..iterations {
        let q = p.clone();
        for i in 0..n {
            if !closed && (i == 0 || i == n - 1) {
                continue;
            }
            let (a, b) = (q[(i + n - 1) % n], q[(i + 1) % n]);
            p[i] = (a + q[i] * 2.0 + b) * 0.25;
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resampling_spaces_points_evenly_and_keeps_open_ends() {
        let l = [Vec2::new(0.0, 0.0), Vec2::new(3.0, 0.0), Vec2::new(3.0, 1.0)];
        let r = resample(&l, false, 5);
        assert_eq!(r.len(), 5);
        assert!((r[0] - l[0]).norm() < 1e-12 && (r[4] - l[2]).norm() < 1e-12);
        assert!((r[1] - Vec2::new(1.0, 0.0)).norm() < 1e-12 && (r[3] - Vec2::new(3.0, 0.0)).norm() < 1e-12);
        let sq = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)];
        let r = resample(&sq, true, 8);
        assert_eq!(r.len(), 8);
        assert!((r[7] - Vec2::new(0.0, 0.5)).norm() < 1e-12, "{:?}", r[7]);
        let (_, total) = arc_lengths(&r, true);
        assert!((total - 4.0).abs() < 1e-12);
    }

    #[test]
    fn bad_strokes_name_their_region() {
        let s = Stroke { region: "mouth".into(), points: vec![Vec2::new(1.0, 1.0)], closed: false };
        assert!(s.validate("a.svg").unwrap_err().to_string().contains("a.svg: stroke for region `mouth`: has 1 point"));
        let s = Stroke { region: "eye_l".into(), points: vec![Vec2::new(1.0, 1.0); 3], closed: false };
        assert!(s.validate("a.svg").unwrap_err().to_string().contains("zero length"));
        // A region the job does not use is a note; a slip for one it uses
        // is an error that names it.
        let notes = check_regions("a.svg", std::slice::from_ref(&s), &["mouth", "brow_l"]).unwrap();
        assert_eq!(notes.len(), 1);
        assert!(notes[0].contains("region `eye_l`") && notes[0].contains("not used") && notes[0].contains("mouth, brow_l"), "{notes:?}");
        for slip in ["mout", "Mouth", "mouth_upper", "brow-l"] {
            let s = Stroke { region: slip.into(), ..s.clone() };
            let e = check_regions("a.svg", &[s], &["mouth", "brow_l"]).unwrap_err().to_string();
            assert!(e.contains(&format!("region `{slip}`")) && e.contains("did you mean"), "{slip}: {e}");
        }
        let other = Stroke { region: "Layer 1".into(), ..s.clone() };
        assert!(check_regions("a.svg", &[other], &["mouth", "brow_l"]).is_ok());
        let smoothed = smooth(&[Vec2::new(0.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(2.0, 0.0)], false, 1);
        assert_eq!(smoothed[1], Vec2::new(1.0, 0.5));
    }
}
