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
