//! Production-size rigs from smaller ones, for benchmarks: every polygon
//! cut into quads at its edges' midpoints and its centroid, shapes
//! interpolated the same way, so a rig's expressions carry over at four
//! times the vertex count per level.

use std::collections::HashMap;
use std::sync::Arc;

use sketchface_core::{Mesh, Result, Rig, Shape, Topology, Vec3};

/// A rig subdivided once by midpoints, with the vertices that come from
/// the first `first` vertices (a face area listed first, like ICT's
/// 0..9409) numbered first; returns the rig and how many they are.
///
/// Vertex `v < first` keeps its number, so landmarks and chains inside
/// that area keep theirs; the other old vertices move up by the new
/// vertices of the area. Groups and landmark sets on vertices at or past
/// `first` are renumbered to match. UV layouts are dropped.
///
/// # Errors
/// When the subdivided rig cannot be built (it always can from a valid rig).
pub fn midpoints(rig: &Rig, first: usize) -> Result<(Rig, usize)> {
    let topo = &rig.neutral.topology;
    let n = topo.vertex_count();
    let first = first.min(n);
    // Each new vertex: its parents (2 for an edge midpoint, the corners for
    // a centroid).
    let mut parents: Vec<Vec<u32>> = Vec::new();
    let mut edge_vertex: HashMap<(u32, u32), u32> = HashMap::new();
    let mut faces: Vec<[u32; 4]> = Vec::new();
    let new_index = |parents: &mut Vec<Vec<u32>>, p: Vec<u32>| -> u32 {
        parents.push(p);
        (n + parents.len() - 1) as u32
    };
    for face in topo.faces() {
        let m = face.len();
        let centre = new_index(&mut parents, face.to_vec());
        let mid: Vec<u32> = (0..m)
            .map(|k| {
                let (a, b) = (face[k], face[(k + 1) % m]);
                let key = (a.min(b), a.max(b));
                *edge_vertex.entry(key).or_insert_with(|| new_index(&mut parents, vec![key.0, key.1]))
            })
            .collect();
        for k in 0..m {
            faces.push([face[k], mid[k], centre, mid[(k + m - 1) % m]]);
        }
    }
    // Renumber: the area's old vertices, the area's new ones, the rest.
    let total = n + parents.len();
    let in_area = |v: usize| if v < n { v < first } else { parents[v - n].iter().all(|&p| (p as usize) < first) };
    let mut order: Vec<usize> = (0..first).collect();
    order.extend((n..total).filter(|&v| in_area(v)));
    let area = order.len();
    order.extend(first..n);
    order.extend((n..total).filter(|&v| !in_area(v)));
    let mut number = vec![0u32; total];
    for (k, &v) in order.iter().enumerate() {
        number[v] = k as u32;
    }
    let spread = |values: &dyn Fn(usize) -> Vec3| -> Vec<Vec3> {
        order
            .iter()
            .map(|&v| {
                if v < n {
                    values(v)
                } else {
                    let p = &parents[v - n];
                    p.iter().map(|&q| values(q as usize)).sum::<Vec3>() / p.len() as f64
                }
            })
            .collect()
    };
    let positions = spread(&|v| rig.neutral.positions[v]);
    let face_indices: Vec<u32> = faces.iter().flat_map(|f| f.iter().map(|&v| number[v as usize])).collect();
    let topology = Arc::new(Topology::from_polygons(&rig.name, total, &vec![4; faces.len()], face_indices, None)?);
    let mut shapes = Vec::with_capacity(rig.shapes.len());
    for s in &rig.shapes {
        let mut dense = vec![Vec3::zeros(); n];
        for (v, d) in s.iter() {
            dense[v] = d;
        }
        let moved = spread(&|v| dense[v]);
        let (indices, deltas): (Vec<u32>, Vec<[f32; 3]>) = moved
            .iter()
            .enumerate()
            .filter(|(_, d)| d.x != 0.0 || d.y != 0.0 || d.z != 0.0)
            .map(|(k, d)| (k as u32, [d.x as f32, d.y as f32, d.z as f32]))
            .unzip();
        shapes.push(Shape::from_sparse(s.name.clone(), indices, deltas)?);
    }
    let renumber = |vs: &[u32]| vs.iter().map(|&v| number[v as usize]).collect::<Vec<u32>>();
    let landmarks = rig
        .landmarks
        .iter()
        .map(|(k, set)| {
            let mut set = set.clone();
            set.vertices = renumber(&set.vertices);
            (k.clone(), set)
        })
        .collect();
    let groups = rig.groups.iter().map(|(k, g)| (k.clone(), renumber(g))).collect();
    let neutral = Mesh::new(&rig.name, positions, topology)?;
    let out = Rig::new(format!("{} subdivided", rig.name), neutral, shapes, landmarks, groups)?.with_unit(rig.unit, rig.unit_source);
    Ok((out, area))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quad_becomes_four_and_shapes_follow_the_midpoints() {
        // Two quads side by side: 6 vertices, 7 edges, 2 faces.
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(2.0, 1.0, 0.0),
        ];
        let t = Arc::new(Topology::from_polygons("t", 6, &[4, 4], vec![0, 1, 2, 3, 1, 4, 5, 2], None).unwrap());
        let shape = Shape::from_sparse("lift", vec![2], vec![[0.0, 0.0, 1.0]]).unwrap();
        let rig = Rig::new("t", Mesh::new("t", p, t).unwrap(), vec![shape], Default::default(), Default::default()).unwrap();
        let (sub, area) = midpoints(&rig, 4).unwrap();
        assert_eq!(sub.neutral.vertex_count(), 6 + 7 + 2);
        assert_eq!(sub.neutral.topology.face_count(), 8);
        // The first quad's 4 corners, its 4 edge midpoints and centroid.
        assert_eq!(area, 9);
        // Old vertices of the area keep their numbers; the rest move up.
        assert_eq!(sub.neutral.positions[2], Vec3::new(1.0, 1.0, 0.0));
        assert_eq!(sub.neutral.positions[area], Vec3::new(2.0, 0.0, 0.0));
        // The shape moves vertex 2 by 1: midpoints of its edges by 1/2,
        // the centroids of its faces by 1/4.
        let moved: Vec<f64> = sub.shapes[0].iter().map(|(_, d)| d.z).collect();
        let mut sorted = moved.clone();
        sorted.sort_by(f64::total_cmp);
        assert_eq!(sorted, vec![0.25, 0.25, 0.5, 0.5, 0.5, 1.0]);
        // Every new vertex of the area lies inside the first quad.
        for v in 4..area {
            let q = sub.neutral.positions[v];
            assert!((0.0..=1.0).contains(&q.x) && (0.0..=1.0).contains(&q.y), "{v}: {q:?}");
        }
    }
}
