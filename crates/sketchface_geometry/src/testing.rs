//! Test meshes shared by the deformers' tests.

use sketchface_core::{Topology, Vec3};

/// A bumpy grid of `n x n` vertices over [0, 1]^2 (quads; detail along z).
pub fn bumpy_grid(n: usize) -> (Topology, Vec<Vec3>) {
    let id = |i: usize, j: usize| (i * n + j) as u32;
    let mut faces = Vec::new();
    for i in 0..n - 1 {
        for j in 0..n - 1 {
            faces.extend([id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let sizes = vec![4; (n - 1) * (n - 1)];
    let t = Topology::from_polygons("grid", n * n, &sizes, faces, None).unwrap_or_else(|e| panic!("test grid: {e}"));
    let h = 1.0 / (n - 1) as f64;
    let p = (0..n * n)
        .map(|k| {
            let (x, y) = ((k / n) as f64 * h, (k % n) as f64 * h);
            Vec3::new(x, y, 0.05 * (12.0 * x).sin() * (10.0 * y).cos())
        })
        .collect();
    (t, p)
}

/// Whether `p` lies on one of `triangles` (within `tol` of its plane, and
/// inside it up to `tol` of its size): a check that a point is on the
/// surface, not merely near it or on a ray through it.
pub fn on_triangles(p: &Vec3, positions: &[Vec3], triangles: &[[u32; 3]], tol: f64) -> bool {
    triangles.iter().any(|t| {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let n = (b - a).cross(&(c - a));
        let area2 = n.norm();
        if area2 <= 0.0 {
            return false;
        }
        let n = n / area2;
        if (p - a).dot(&n).abs() > tol {
            return false;
        }
        // Barycentrics by sub-areas, signed along the normal.
        let wa = (c - b).cross(&(p - b)).dot(&n) / area2;
        let wb = (a - c).cross(&(p - c)).dot(&n) / area2;
        let wc = 1.0 - wa - wb;
        let slack = tol / area2.sqrt().max(1e-300);
        wa >= -slack && wb >= -slack && wc >= -slack
    })
}
