//! Metrics of a result (paper section 4.2, and what the paper leaves out).
//!
//! - Per region, in pixels of the job's camera: the paper's measure (sum of
//!   squared distances from each projected landmark to its stroke point),
//!   and the mean and largest distance from the projected chain (as a
//!   polyline) to the stroke and from the stroke to the chain.
//! - Distortion against a reference (`B_tmp`) inside the ROI: mean relative
//!   edge-length change and flipped triangles, since matching a stroke by
//!   breaking the face is no success.
//! - 3D error against a known mesh (mean and largest vertex distance).

use serde::Serialize;
use sketchface_core::{Camera, Topology, Vec2, Vec3};

/// How well one region matches its stroke, in pixels.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RegionMetrics {
    /// Sum over landmarks of the squared pixel distance to its stroke point
    /// (the paper's measure).
    pub landmark_sq_px: f64,
    /// Mean / largest distance from the projected chain to the stroke.
    pub chain_to_stroke_mean_px: f64,
    pub chain_to_stroke_max_px: f64,
    /// Mean / largest distance from the stroke to the projected chain.
    pub stroke_to_chain_mean_px: f64,
    pub stroke_to_chain_max_px: f64,
}

fn point_segment(p: &Vec2, a: &Vec2, b: &Vec2) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 { ((p - a).dot(&ab) / l2).clamp(0.0, 1.0) } else { 0.0 };
    (p - (a + ab * t)).norm()
}

/// Distance from a point to a polyline.
pub fn point_polyline(p: &Vec2, line: &[Vec2], closed: bool) -> f64 {
    match line.len() {
        0 => f64::INFINITY,
        1 => (p - line[0]).norm(),
        n => {
            let segs = if closed { n } else { n - 1 };
            (0..segs).map(|k| point_segment(p, &line[k], &line[(k + 1) % n])).fold(f64::INFINITY, f64::min)
        }
    }
}

/// [`point_polyline`] of every point of `points`, the same values: each
/// point starts from the segment nearest the point before it (consecutive
/// points of a resampled polyline are near each other) and skips the
/// segments whose bounding box is farther than the best so far.
fn points_polyline(points: &[Vec2], line: &[Vec2], closed: bool) -> Vec<f64> {
    let n = line.len();
    if n < 2 {
        return points.iter().map(|p| point_polyline(p, line, closed)).collect();
    }
    let segs = if closed { n } else { n - 1 };
    let boxes: Vec<(Vec2, Vec2)> = (0..segs)
        .map(|k| {
            let (a, b) = (line[k], line[(k + 1) % n]);
            (Vec2::new(a.x.min(b.x), a.y.min(b.y)), Vec2::new(a.x.max(b.x), a.y.max(b.y)))
        })
        .collect();
    let mut last = 0;
    points
        .iter()
        .map(|p| {
            let mut best = point_segment(p, &line[last], &line[(last + 1) % n]);
            let mut arg = last;
            for (k, (lo, hi)) in boxes.iter().enumerate() {
                let dx = (lo.x - p.x).max(p.x - hi.x).max(0.0);
                let dy = (lo.y - p.y).max(p.y - hi.y).max(0.0);
                // A segment is at least as far as its box; the margin keeps
                // rounding from skipping one that ties the best.
                if k == last || dx * dx + dy * dy > best * best * (1.0 + 1e-9) {
                    continue;
                }
                let d = point_segment(p, &line[k], &line[(k + 1) % n]);
                if d < best {
                    (best, arg) = (d, k);
                }
            }
            last = arg;
            best
        })
        .collect()
}

/// Mean and largest distance from `a` (densely resampled) to polyline `b`.
pub fn polyline_distance(a: &[Vec2], a_closed: bool, b: &[Vec2], b_closed: bool) -> (f64, f64) {
    let dense = sketchface_core::sketch::resample(a, a_closed, (4 * a.len()).max(200));
    let d = points_polyline(&dense, b, b_closed);
    let mean = d.iter().sum::<f64>() / d.len().max(1) as f64;
    (mean, d.iter().copied().fold(0.0, f64::max))
}

/// Metrics of one region: `landmarks` (3D, chain order) against the
/// stroke points each landmark was assigned (`assigned`, pixels) and the
/// stroke polyline (pixels).
pub fn region_metrics(
    camera: &Camera,
    landmarks: &[Vec3],
    closed: bool,
    assigned: &[Vec2],
    stroke: &[Vec2],
    stroke_closed: bool,
) -> RegionMetrics {
    let projected: Vec<Vec2> = landmarks.iter().map(|p| camera.project(p).0).collect();
    let landmark_sq_px = projected.iter().zip(assigned).map(|(p, q)| (p - q).norm_squared()).sum();
    let (c2s_mean, c2s_max) = polyline_distance(&projected, closed, stroke, stroke_closed);
    let (s2c_mean, s2c_max) = polyline_distance(stroke, stroke_closed, &projected, closed);
    RegionMetrics {
        landmark_sq_px,
        chain_to_stroke_mean_px: c2s_mean,
        chain_to_stroke_max_px: c2s_max,
        stroke_to_chain_mean_px: s2c_mean,
        stroke_to_chain_max_px: s2c_max,
    }
}

/// Per vertex (`n`), whether it is in `roi` (every vertex when `None`;
/// indices out of range ignored).
fn roi_mask(n: usize, roi: Option<&[u32]>) -> Vec<bool> {
    let Some(r) = roi else { return vec![true; n] };
    let mut k = vec![false; n];
    for &v in r {
        if let Some(s) = k.get_mut(v as usize) {
            *s = true;
        }
    }
    k
}

/// Mesh distortion against a reference.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Distortion {
    /// Mean of |l - l0| / l0 over the edges inside the region.
    pub mean_relative_edge_change: f64,
    /// Largest relative edge-length change.
    pub max_relative_edge_change: f64,
    /// Triangles whose normal turned by more than 90 degrees (the result
    /// folded them: see [`distortion`] for the ones a reference had folded).
    pub flipped_triangles: usize,
    /// Triangles inside the region.
    pub triangles: usize,
    /// The flipped triangles (indices into [`Topology::triangles`]).
    #[serde(skip)]
    pub folded: Vec<u32>,
}

/// Distortion of `result` against `reference` (#V each) over the faces
/// whose vertices all lie in `roi` (all faces when `None`).
///
/// With `rest` (the shape `reference` was deformed from, e.g. the neutral
/// against F1), a triangle the reference had already turned against the
/// rest shape and the result turns back to agree with it is not counted as
/// folded: the result undid the reference's fold rather than made one.
pub fn distortion(topology: &Topology, rest: Option<&[Vec3]>, reference: &[Vec3], result: &[Vec3], roi: Option<&[u32]>) -> Distortion {
    distortion_over(topology, &roi_edges(topology, reference.len(), roi), rest, reference, result, roi)
}

/// The edges (`a < b`, each once, sorted) of the faces of `topology` (#V
/// `n`) whose vertices all lie in `roi` (all faces when `None`): what
/// [`distortion_over`] measures, to be kept while the mesh and the ROI are.
pub fn roi_edges(topology: &Topology, n: usize, roi: Option<&[u32]>) -> Vec<(u32, u32)> {
    let inside = roi_mask(n, roi);
    let mut edges: Vec<(u32, u32)> = Vec::new();
    for f in topology.faces().filter(|f| f.iter().all(|&v| inside.get(v as usize).copied().unwrap_or(false))) {
        for k in 0..f.len() {
            let (a, b) = (f[k], f[(k + 1) % f.len()]);
            edges.push((a.min(b), a.max(b)));
        }
    }
    edges.sort_unstable();
    edges.dedup();
    edges
}

/// [`distortion`] with the ROI's edges given ([`roi_edges`] of the same
/// topology and ROI).
pub fn distortion_over(
    topology: &Topology,
    edges: &[(u32, u32)],
    rest: Option<&[Vec3]>,
    reference: &[Vec3],
    result: &[Vec3],
    roi: Option<&[u32]>,
) -> Distortion {
    let inside = roi_mask(reference.len(), roi);
    let mut sum = 0.0;
    let mut max = 0.0f64;
    let mut count = 0usize;
    for &(a, b) in edges {
        let l0 = (reference[a as usize] - reference[b as usize]).norm();
        if l0 <= 0.0 {
            continue;
        }
        let c = ((result[a as usize] - result[b as usize]).norm() - l0).abs() / l0;
        sum += c;
        max = max.max(c);
        count += 1;
    }
    let normal = |p: &[Vec3], t: &[u32; 3]| (p[t[1] as usize] - p[t[0] as usize]).cross(&(p[t[2] as usize] - p[t[0] as usize]));
    let mut triangles = 0usize;
    let mut folded = Vec::new();
    for (k, t) in topology.triangles().iter().enumerate() {
        if !t.iter().all(|&v| inside[v as usize]) {
            continue;
        }
        triangles += 1;
        let fold = match rest {
            Some(p0) => sketchface_geometry::fold_repair::folded(p0, reference, result, t),
            None => normal(reference, t).dot(&normal(result, t)) < 0.0,
        };
        if fold {
            folded.push(k as u32);
        }
    }
    Distortion {
        mean_relative_edge_change: if count > 0 { sum / count as f64 } else { 0.0 },
        max_relative_edge_change: max,
        flipped_triangles: folded.len(),
        triangles,
        folded,
    }
}

/// Discrete mean curvature per vertex (Meyer et al. 2003): the cotangent
/// Laplacian's component along the area-weighted normal over twice the
/// vertex's barycentric area, in inverse length units. Vertices on the
/// mesh's boundary, or without area, get `NaN`.
pub fn mean_curvature(topology: &Topology, positions: &[Vec3]) -> Vec<f64> {
    let n = positions.len();
    let mut lap = vec![Vec3::zeros(); n];
    let mut normal = vec![Vec3::zeros(); n];
    let mut area = vec![0.0f64; n];
    let mut edge_faces: std::collections::HashMap<(u32, u32), u32> = std::collections::HashMap::new();
    for t in topology.triangles() {
        if t.iter().any(|&v| v as usize >= n) {
            continue;
        }
        let p = t.map(|v| positions[v as usize]);
        let nrm = (p[1] - p[0]).cross(&(p[2] - p[0]));
        let a = 0.5 * nrm.norm();
        for k in 0..3 {
            let (i, j, o) = (k, (k + 1) % 3, (k + 2) % 3);
            // The angle at `o` faces the edge (i, j).
            let (u, w) = (p[i] - p[o], p[j] - p[o]);
            let cot = u.dot(&w) / u.cross(&w).norm().max(1e-300);
            let d = (p[i] - p[j]) * (0.5 * cot);
            lap[t[i] as usize] += d;
            lap[t[j] as usize] -= d;
            normal[t[k] as usize] += nrm;
            area[t[k] as usize] += a / 3.0;
            let e = (t[i].min(t[j]), t[i].max(t[j]));
            *edge_faces.entry(e).or_insert(0) += 1;
        }
    }
    let mut boundary = vec![false; n];
    for (&(a, b), &count) in &edge_faces {
        if count != 2 {
            boundary[a as usize] = true;
            boundary[b as usize] = true;
        }
    }
    (0..n)
        .map(|v| {
            let nv = normal[v].norm();
            if boundary[v] || area[v] <= 0.0 || nv <= 0.0 {
                return f64::NAN;
            }
            lap[v].dot(&(normal[v] / nv)) / (2.0 * area[v])
        })
        .collect()
}

/// How much a mesh's mean curvature changed against a reference: the 95th
/// percentile and the largest `|H(result) - H(reference)|` over the vertices
/// of `roi` (all when `None`) whose every triangle lies in `roi`, in inverse
/// length units. The smoothness measure of a deformation: a correction
/// squeezed into a narrow band, or folded, shows as large changes.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct CurvatureChange {
    pub p95: f64,
    pub max: f64,
}

/// [`CurvatureChange`] of `result` against `reference`, leaving out the
/// vertices of `skip` (the landmarks, whose place the strokes decide).
pub fn curvature_change(topology: &Topology, reference: &[Vec3], result: &[Vec3], roi: Option<&[u32]>, skip: &[u32]) -> CurvatureChange {
    let n = reference.len();
    let mut inside = roi_mask(n, roi);
    // A vertex with a triangle outside the ROI sits on its rim.
    let mut rim = vec![false; n];
    for t in topology.triangles() {
        if !t.iter().all(|&v| inside.get(v as usize).copied().unwrap_or(false)) {
            for &v in t {
                if let Some(r) = rim.get_mut(v as usize) {
                    *r = true;
                }
            }
        }
    }
    for (i, r) in inside.iter_mut().zip(&rim) {
        *i &= !r;
    }
    for &v in skip {
        if let Some(i) = inside.get_mut(v as usize) {
            *i = false;
        }
    }
    let (h0, h1) = (mean_curvature(topology, reference), mean_curvature(topology, result));
    let mut d: Vec<f64> = (0..n).filter(|&v| inside[v]).map(|v| (h1[v] - h0[v]).abs()).filter(|x| x.is_finite()).collect();
    if d.is_empty() {
        return CurvatureChange::default();
    }
    d.sort_unstable_by(f64::total_cmp);
    let k = ((0.95 * d.len() as f64).ceil() as usize).clamp(1, d.len()) - 1;
    CurvatureChange { p95: d[k], max: d[d.len() - 1] }
}

/// Mean and largest distance between two meshes' vertices (over `subset`,
/// or all).
pub fn error_3d(a: &[Vec3], b: &[Vec3], subset: Option<&[u32]>) -> (f64, f64) {
    let d: Vec<f64> = match subset {
        Some(s) => s.iter().map(|&v| (a[v as usize] - b[v as usize]).norm()).collect(),
        None => a.iter().zip(b).map(|(x, y)| (x - y).norm()).collect(),
    };
    (d.iter().sum::<f64>() / d.len().max(1) as f64, d.iter().copied().fold(0.0, f64::max))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pruned_nearest_distances_equal_the_scan_of_every_segment() {
        // Wiggly open and closed polylines, points along another one and
        // scattered: the pruned scan must give the very same distances.
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut rnd = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for trial in 0..40 {
            let n = 2 + trial * 3;
            let line: Vec<Vec2> = (0..n)
                .map(|k| {
                    let t = k as f64 / n as f64 * 6.0;
                    Vec2::new(100.0 * t.cos() + 10.0 * rnd(), 60.0 * (1.7 * t).sin() + 10.0 * rnd())
                })
                .collect();
            let points: Vec<Vec2> = (0..300)
                .map(|k| {
                    if k % 3 == 0 { Vec2::new(300.0 * rnd() - 150.0, 200.0 * rnd() - 100.0) } else { line[k % n] + Vec2::new(rnd(), rnd()) }
                })
                .collect();
            for closed in [false, true] {
                let fast = points_polyline(&points, &line, closed);
                for (p, d) in points.iter().zip(&fast) {
                    assert_eq!(*d, point_polyline(p, &line, closed), "trial {trial}, closed {closed}");
                }
            }
        }
    }

    #[test]
    fn mean_curvature_of_a_sphere_is_its_inverse_radius() {
        // An icosphere-like UV sphere of radius 2: H = 1/2 away from the poles.
        let (rings, segs, r) = (40usize, 80usize, 2.0);
        let mut pos = vec![Vec3::new(0.0, 0.0, r)];
        for i in 1..rings {
            let th = std::f64::consts::PI * i as f64 / rings as f64;
            for j in 0..segs {
                let ph = 2.0 * std::f64::consts::PI * j as f64 / segs as f64;
                pos.push(Vec3::new(r * th.sin() * ph.cos(), r * th.sin() * ph.sin(), r * th.cos()));
            }
        }
        pos.push(Vec3::new(0.0, 0.0, -r));
        let id = |i: usize, j: usize| (1 + (i - 1) * segs + j % segs) as u32;
        let south = (pos.len() - 1) as u32;
        let mut faces = Vec::new();
        for j in 0..segs {
            faces.push([0, id(1, j), id(1, j + 1)]);
            faces.push([south, id(rings - 1, j + 1), id(rings - 1, j)]);
        }
        for i in 1..rings - 1 {
            for j in 0..segs {
                faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let topo = Topology::from_triangles("sphere", pos.len(), &faces).unwrap();
        let h = mean_curvature(&topo, &pos);
        let mid = id(rings / 2, 0) as usize;
        assert!((h[mid].abs() - 0.5).abs() < 0.01, "H at the equator {}", h[mid]);
        // Doubling the radius halves it; the change is then 0.25 everywhere.
        let big: Vec<Vec3> = pos.iter().map(|p| p * 2.0).collect();
        let c = curvature_change(&topo, &pos, &big, None, &[]);
        assert!((c.p95 - 0.25).abs() < 0.02 && c.max < 0.3, "{c:?}");
        assert_eq!(curvature_change(&topo, &pos, &pos, None, &[]), CurvatureChange { p95: 0.0, max: 0.0 });
    }

    #[test]
    fn metrics_are_zero_on_the_truth_and_grow_when_perturbed() {
        let rig = sketchface_rig_builtin::builtin_rig().unwrap();
        let cam = sketchface_rig_builtin::builtin_camera();
        let p = &rig.neutral.positions;
        let set = &rig.landmarks["mouth"];
        let chain: Vec<Vec3> = set.vertices.iter().map(|&v| p[v as usize]).collect();
        let stroke: Vec<Vec2> = chain.iter().map(|q| cam.project(q).0).collect();
        let m = region_metrics(&cam, &chain, true, &stroke, &stroke, true);
        assert!(m.landmark_sq_px < 1e-18 && m.chain_to_stroke_max_px < 1e-9 && m.stroke_to_chain_max_px < 1e-9, "{m:?}");
        let moved: Vec<Vec3> = chain.iter().map(|q| q + Vec3::new(0.0, 0.3, 0.0)).collect();
        let m2 = region_metrics(&cam, &moved, true, &stroke, &stroke, true);
        // 0.3 cm at 60 cm with a 25 degree, 1024 px camera is about 11.5 px.
        let px = 0.3 * 512.0 / (60.0 - 9.5) / (12.5f64).to_radians().tan();
        assert!((m2.landmark_sq_px / chain.len() as f64).sqrt() > 0.8 * px, "{m2:?} vs {px}");
        assert!(m2.chain_to_stroke_max_px > 0.5 * px && m2.stroke_to_chain_mean_px > 0.0);

        let d0 = distortion(&rig.neutral.topology, None, p, p, Some(&rig.groups["face"]));
        assert_eq!((d0.mean_relative_edge_change, d0.flipped_triangles), (0.0, 0));
        let mut bent = p.clone();
        for q in bent.iter_mut().filter(|q| q.z > 8.0) {
            q.z = 16.0 - q.z;
        }
        let d1 = distortion(&rig.neutral.topology, None, p, &bent, Some(&rig.groups["face"]));
        assert!(d1.mean_relative_edge_change > 0.0 && d1.flipped_triangles > 0, "{d1:?}");
        // A result that turns the reference's folds back to the rest shape
        // folds nothing; one that folds the rest shape's triangles does.
        let face = Some(&rig.groups["face"][..]);
        assert_eq!(distortion(&rig.neutral.topology, None, &bent, p, face).flipped_triangles, d1.flipped_triangles);
        assert_eq!(distortion(&rig.neutral.topology, Some(p), &bent, p, face).flipped_triangles, 0);
        assert_eq!(distortion(&rig.neutral.topology, Some(p), p, &bent, face).folded, d1.folded);
        assert_eq!(error_3d(p, p, None), (0.0, 0.0));
        let (mean, max) = error_3d(p, &bent, None);
        assert!(mean > 0.0 && max > mean);
    }
}
