//! Landmark chains from a few picked vertices, by walking mesh edges.
//!
//! ICT's 68 landmarks are sparse (12 on the outer lip); the correspondence
//! search wants a dense chain. Consecutive picks are joined by the shortest
//! path along mesh edges (Dijkstra, Euclidean edge lengths), optionally
//! through an allowed set of vertices (the face skin).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use sketchface_core::{Error, Result, Topology, Vec3};

/// A distance ordered by `total_cmp` (equality and order agree, NaN included).
struct Dist(f64);
impl PartialEq for Dist {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o).is_eq()
    }
}
impl Eq for Dist {}
impl PartialOrd for Dist {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Dist {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0)
    }
}

/// The vertex path from `picks[0]` through each pick to the last (and back
/// to the first when `closed`), without repeating a vertex.
///
/// # Errors
/// [`Error::Invalid`] for fewer than 2 picks, an out-of-range or repeated
/// pick, picks that cannot be joined inside `allowed`, or a walk that
/// crosses itself.
pub fn walk_chain(topology: &Topology, positions: &[Vec3], picks: &[u32], closed: bool, allowed: Option<&[u32]>) -> Result<Vec<u32>> {
    let n = topology.vertex_count();
    let ctx = "landmark chain";
    if picks.len() < 2 {
        return Err(Error::invalid(ctx, format!("{} picked vertices", picks.len()), "pick at least two vertices"));
    }
    if let Some(&v) = picks.iter().find(|&&v| v as usize >= n) {
        return Err(Error::invalid(
            ctx,
            format!("picked vertex {v} is out of range: the mesh has {n} vertices"),
            "use 0-based vertex indices of this rig",
        ));
    }
    for (k, &v) in picks.iter().enumerate() {
        if let Some(first) = picks[..k].iter().position(|&u| u == v) {
            return Err(Error::invalid(
                ctx,
                format!("pick {k} repeats vertex {v} (pick {first})"),
                format!("pick each vertex once; remove pick {k}"),
            ));
        }
    }
    let ok = crate::vertex_mask(n, allowed);
    let (off, nb) = topology.vertex_neighbors();
    let mut chain: Vec<u32> = vec![picks[0]];
    let mut used = vec![false; n];
    used[picks[0] as usize] = true;
    let legs = if closed { picks.len() } else { picks.len() - 1 };
    let mut dist = vec![f64::INFINITY; n];
    let mut prev = vec![u32::MAX; n];
    for leg in 0..legs {
        let (a, b) = (picks[leg], picks[(leg + 1) % picks.len()]);
        dist.iter_mut().for_each(|d| *d = f64::INFINITY);
        prev.iter_mut().for_each(|p| *p = u32::MAX);
        let mut heap = BinaryHeap::new();
        dist[a as usize] = 0.0;
        heap.push(Reverse((Dist(0.0), a)));
        while let Some(Reverse((Dist(d), v))) = heap.pop() {
            if v == b {
                break;
            }
            if d > dist[v as usize] {
                continue;
            }
            for &u in &nb[off[v as usize] as usize..off[v as usize + 1] as usize] {
                let free = u == b || (!used[u as usize] && ok[u as usize]);
                if !free {
                    continue;
                }
                let nd = d + (positions[u as usize] - positions[v as usize]).norm();
                if nd < dist[u as usize] {
                    dist[u as usize] = nd;
                    prev[u as usize] = v;
                    heap.push(Reverse((Dist(nd), u)));
                }
            }
        }
        if !dist[b as usize].is_finite() {
            return Err(Error::invalid(
                ctx,
                format!("no path along mesh edges from vertex {a} to {b} (inside the allowed vertices, without crossing the chain so far)"),
                "check the picked vertices and their order",
            ));
        }
        let mut leg_path = vec![b];
        let mut v = b;
        while prev[v as usize] != a {
            v = prev[v as usize];
            leg_path.push(v);
        }
        leg_path.reverse();
        let last_leg = closed && leg + 1 == legs;
        for &v in &leg_path {
            if last_leg && v == picks[0] {
                break;
            }
            if used[v as usize] {
                return Err(Error::invalid(
                    ctx,
                    format!("the walk passes vertex {v} twice"),
                    "pick the vertices in order along the feature",
                ));
            }
            used[v as usize] = true;
            chain.push(v);
        }
    }
    Ok(chain)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walks_a_grid_between_picks() {
        let n = 5usize;
        let id = |i: usize, j: usize| (i * n + j) as u32;
        let mut faces = Vec::new();
        for i in 0..n - 1 {
            for j in 0..n - 1 {
                faces.extend([id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let t = Topology::from_polygons("g", n * n, &[4; 16], faces, None).unwrap();
        let p: Vec<Vec3> = (0..n * n).map(|k| Vec3::new((k / n) as f64, (k % n) as f64, 0.0)).collect();
        let c = walk_chain(&t, &p, &[id(0, 0), id(0, 4)], false, None).unwrap();
        assert_eq!(c, vec![0, 1, 2, 3, 4]);
        let loop_ = walk_chain(&t, &p, &[id(1, 1), id(1, 3), id(3, 3), id(3, 1)], true, None).unwrap();
        assert_eq!(loop_.len(), 8, "{loop_:?}");
        assert!(walk_chain(&t, &p, &[0, 99], false, None).is_err());
        let e = walk_chain(&t, &p, &[id(0, 0), id(0, 4)], false, Some(&[0, 1, 4])).unwrap_err().to_string();
        assert!(e.contains("no path"), "{e}");
        let e = walk_chain(&t, &p, &[id(0, 0), id(0, 2), id(0, 2), id(0, 4)], false, None).unwrap_err().to_string();
        assert!(e.contains("pick 2 repeats vertex 2"), "{e}");
    }
}
