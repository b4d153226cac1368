//! Laplacian weights: uniform (polygon edges) and cotangent (triangles).

use sketchface_core::{Error, Result, Topology, Vec3};

/// Which Laplacian.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LaplacianKind {
    /// `w_ij = 1` over polygon edges (quads keep their 4 neighbours).
    Uniform,
    /// `w_ij = (cot a + cot b) / 2` over triangle edges (Pinkall & Polthier;
    /// Meyer et al.), made robust: each cotangent is computed as
    /// `cos / max(sin, 1e-8)` and the summed weight is clamped to
    /// `[1e-4, 1e4]` times the mean weight, so degenerate and obtuse
    /// triangles never give zero, negative or infinite weights.
    Cotangent,
}

impl LaplacianKind {
    /// Parses `uniform` or `cotangent`.
    ///
    /// # Errors
    /// [`Error::Invalid`] for any other name.
    pub fn parse(owner: &str, name: &str) -> Result<Self> {
        match name {
            "uniform" => Ok(Self::Uniform),
            "cotangent" | "cot" => Ok(Self::Cotangent),
            other => Err(Error::invalid(owner, format!("unknown Laplacian `{other}`"), "use `uniform` or `cotangent`")),
        }
    }
}

/// Symmetric edge weights in compressed rows: the neighbours of `v` are
/// `neighbors[offsets[v]..offsets[v + 1]]` with `weights` alongside
/// (`w_ij = w_ji > 0`).
#[derive(Clone, Debug)]
pub struct Laplacian {
    pub kind: LaplacianKind,
    pub offsets: Vec<u32>,
    pub neighbors: Vec<u32>,
    pub weights: Vec<f64>,
}

impl Laplacian {
    /// Builds the Laplacian of a mesh (positions #V, used for cotangents).
    pub fn new(kind: LaplacianKind, topology: &Topology, positions: &[Vec3]) -> Self {
        let n = topology.vertex_count();
        let mut pairs: Vec<(u32, u32, f64)> = Vec::new();
        match kind {
            LaplacianKind::Uniform => {
                for face in topology.faces() {
                    for k in 0..face.len() {
                        let (a, b) = (face[k], face[(k + 1) % face.len()]);
                        pairs.push((a, b, 1.0));
                        pairs.push((b, a, 1.0));
                    }
                }
                pairs.sort_unstable_by_key(|p| (p.0, p.1));
                pairs.dedup_by_key(|p| (p.0, p.1));
            }
            LaplacianKind::Cotangent => {
                // Each triangle gives each of its edges, both ways, half the
                // cotangent of the opposite angle; rows gathered by counting
                // (a sort of every pair cost 100 ms at 106k vertices), each
                // row's neighbours sorted and summed.
                let triangles = topology.triangles();
                let mut start = vec![0usize; n + 1];
                for t in triangles {
                    for k in 0..3 {
                        start[t[k] as usize + 1] += 1;
                        start[t[(k + 1) % 3] as usize + 1] += 1;
                    }
                }
                for v in 0..n {
                    start[v + 1] += start[v];
                }
                let mut cursor = start.clone();
                let mut entries = vec![(0u32, 0.0f64); start[n]];
                for t in triangles {
                    for k in 0..3 {
                        let (i, j, o) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                        let (a, b) = (positions[i as usize] - positions[o as usize], positions[j as usize] - positions[o as usize]);
                        let cos = a.dot(&b);
                        let sin = a.cross(&b).norm().max(1e-8 * (a.norm() * b.norm()).max(1e-300));
                        let half_cot = 0.5 * cos / sin;
                        entries[cursor[i as usize]] = (j, half_cot);
                        cursor[i as usize] += 1;
                        entries[cursor[j as usize]] = (i, half_cot);
                        cursor[j as usize] += 1;
                    }
                }
                let mut merged: Vec<(u32, u32, f64)> = Vec::with_capacity(start[n] / 2);
                for v in 0..n {
                    let row = &mut entries[start[v]..start[v + 1]];
                    row.sort_unstable_by_key(|e| e.0);
                    for &(j, w) in row.iter() {
                        match merged.last_mut() {
                            Some(last) if last.0 == v as u32 && last.1 == j => last.2 += w,
                            _ => merged.push((v as u32, j, w)),
                        }
                    }
                }
                let mean = merged.iter().map(|p| p.2.abs()).sum::<f64>() / merged.len().max(1) as f64;
                let (lo, hi) = (1e-4 * mean, 1e4 * mean);
                for p in &mut merged {
                    p.2 = p.2.clamp(lo, hi);
                }
                pairs = merged;
            }
        }
        let mut offsets = vec![0u32; n + 1];
        for p in &pairs {
            offsets[p.0 as usize + 1] += 1;
        }
        for v in 0..n {
            offsets[v + 1] += offsets[v];
        }
        Self { kind, offsets, neighbors: pairs.iter().map(|p| p.1).collect(), weights: pairs.iter().map(|p| p.2).collect() }
    }

    /// Neighbours and weights of `v`.
    pub fn row(&self, v: usize) -> (&[u32], &[f64]) {
        let r = self.offsets[v] as usize..self.offsets[v + 1] as usize;
        (&self.neighbors[r.clone()], &self.weights[r])
    }

    /// `L(x)_v = sum_j w_vj (x_v - x_j) / sum_j w_vj` (the normalised,
    /// "differential coordinate" form).
    pub fn apply_normalized(&self, v: usize, x: &[Vec3]) -> Vec3 {
        let (nb, w) = self.row(v);
        let total: f64 = w.iter().sum();
        if total == 0.0 {
            return Vec3::zeros();
        }
        nb.iter().zip(w).map(|(&j, &wj)| wj * (x[v] - x[j as usize])).sum::<Vec3>() / total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cotangent_weights_of_a_right_isoceles_pair_and_linear_precision() {
        // A unit square split along 0-2: the diagonal's opposite angles are 90
        // degrees (cot 0), the sides' are 45 degrees (cot 1).
        let t = Topology::from_triangles("sq", 4, &[[0, 1, 2], [0, 2, 3]]).unwrap();
        let p = vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.0, 1.0, 0.0)];
        let l = Laplacian::new(LaplacianKind::Cotangent, &t, &p);
        let (nb, w) = l.row(0);
        assert_eq!(nb, &[1, 2, 3]);
        assert!((w[0] - 0.5).abs() < 1e-12 && (w[2] - 0.5).abs() < 1e-12);
        assert!(w[1] > 0.0 && w[1] < 1e-3, "the 90-degree diagonal weight is clamped small, not zero: {}", w[1]);
        // Symmetric.
        let (nb1, w1) = l.row(1);
        assert_eq!(w1[nb1.iter().position(|&j| j == 0).unwrap()], w[0]);
    }

    #[test]
    fn uniform_laplacian_of_a_planar_grid_vanishes_inside() {
        let mut faces = Vec::new();
        let id = |i: u32, j: u32| i * 4 + j;
        for i in 0..3 {
            for j in 0..3 {
                faces.extend([id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let t = Topology::from_polygons("grid", 16, &[4; 9], faces, None).unwrap();
        let p: Vec<Vec3> = (0..16).map(|k| Vec3::new((k / 4) as f64, (k % 4) as f64, 0.0)).collect();
        let l = Laplacian::new(LaplacianKind::Uniform, &t, &p);
        assert_eq!(l.row(id(1, 1) as usize).0.len(), 4, "quads: no diagonals");
        assert!(l.apply_normalized(id(1, 2) as usize, &p).norm() < 1e-12);
        assert!(LaplacianKind::parse("x", "harmonic").is_err());
    }
}
