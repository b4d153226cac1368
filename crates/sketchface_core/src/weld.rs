//! Welding: exporters split a vertex into coincident copies where a UV seam
//! or a hard edge runs (Blender's glTF exporter turned a 1,220-vertex face
//! into 8,896 vertices at 1,702 places). The copies are one point of the
//! surface: the method walks chains, lifts strokes and solves F2 on the
//! welded surface, and every output keeps the file's vertices and order.
//!
//! Two vertices are copies when their neutral positions are bit-identical
//! and every shape moves them identically (so the upper and lower lip of a
//! closed mouth, which coincide but move apart, stay two vertices). A rig
//! is welded only when copies are at least a tenth of its vertices: an
//! exporter's split touches every seam, while a few shared places are
//! authored (parts attached to each other) and are kept as they are.

use std::collections::HashMap;
use std::sync::Arc;

use crate::{Mesh, Shape, Topology, Vec3};

/// The copies of a rig's vertices and the welded surface.
#[derive(Clone, Debug)]
pub struct Weld {
    /// Per vertex, its representative (the lowest-numbered of its copies).
    pub rep: Vec<u32>,
    /// The faces with every vertex replaced by its representative (faces
    /// that collapse are dropped): the surface the method works on.
    pub topology: Arc<Topology>,
    /// Vertices that are a copy of a lower-numbered one.
    pub copies: usize,
}

impl Weld {
    /// Finds the copies; `None` when there are none.
    pub fn find(neutral: &Mesh, shapes: &[Shape]) -> Option<Self> {
        let n = neutral.vertex_count();
        let key = |p: &Vec3| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        let mut first: HashMap<[u64; 3], u32> = HashMap::with_capacity(n);
        let mut candidate = vec![u32::MAX; n];
        let mut any = false;
        for (v, p) in neutral.positions.iter().enumerate() {
            let f = *first.entry(key(p)).or_insert(v as u32);
            if f != v as u32 {
                candidate[v] = f;
                any = true;
            }
        }
        if !any {
            return None;
        }
        // What the shapes do to each vertex that has a coincident partner.
        let involved: Vec<bool> = {
            let mut b = vec![false; n];
            for (v, &c) in candidate.iter().enumerate() {
                if c != u32::MAX {
                    b[v] = true;
                    b[c as usize] = true;
                }
            }
            b
        };
        let mut motion: HashMap<u32, Vec<(u32, [u32; 3])>> = HashMap::new();
        for (k, s) in shapes.iter().enumerate() {
            for (&i, d) in s.indices().iter().zip(s.deltas()) {
                if involved[i as usize] {
                    motion.entry(i).or_default().push((k as u32, d.map(f32::to_bits)));
                }
            }
        }
        let empty = Vec::new();
        let mut rep: Vec<u32> = (0..n as u32).collect();
        let mut copies = 0;
        // Copies of the same place may move differently in pairs: group by
        // place, then by motion, each group's first vertex representing it.
        let mut groups: HashMap<(u32, usize), u32> = HashMap::new();
        let mut signatures: HashMap<Vec<(u32, [u32; 3])>, usize> = HashMap::new();
        for v in 0..n {
            if !involved[v] {
                continue;
            }
            let place = if candidate[v] == u32::MAX { v as u32 } else { candidate[v] };
            let m = motion.get(&(v as u32)).unwrap_or(&empty);
            let next = signatures.len();
            let sig = *signatures.entry(m.clone()).or_insert(next);
            let r = *groups.entry((place, sig)).or_insert(v as u32);
            if r != v as u32 {
                rep[v] = r;
                copies += 1;
            }
        }
        // A rig with a few coincident vertices was authored so (ICT's lashes
        // and lacrimal shells touch the lids at 345 of 26,719 vertices, as
        // parts of their own); an exporter's split makes copies of a large
        // share (Blender: 7,194 of 8,896). Only the latter is welded.
        if copies == 0 || copies * 10 < n {
            return None;
        }
        let t = &neutral.topology;
        let mut sizes = Vec::with_capacity(t.face_count());
        let mut indices = Vec::with_capacity(t.face_indices().len());
        for face in t.faces() {
            let mapped: Vec<u32> = face.iter().map(|&v| rep[v as usize]).collect();
            let distinct = mapped.iter().enumerate().all(|(k, v)| !mapped[..k].contains(v));
            if distinct {
                sizes.push(mapped.len() as u32);
                indices.extend(mapped);
            }
        }
        let topology = Topology::from_polygons("welded surface", n, &sizes, indices, None).ok()?;
        Some(Self { rep, topology: Arc::new(topology), copies })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two triangles sharing an edge, written with the edge's two vertices
    /// split (4 + 2 vertices), plus `extra` unshared vertices.
    fn split_quad(lip: bool) -> (Mesh, Vec<Shape>) {
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0), // copy of 1
            Vec3::new(0.0, 1.0, 0.0), // copy of 2
        ];
        let t = Arc::new(Topology::from_triangles("q", 6, &[[0, 1, 2], [4, 3, 5]]).unwrap());
        let mesh = Mesh::new("q", p, t).unwrap();
        // A shape moving 1 and its copy 4 alike, or (a "lip") 4 alone.
        let s = if lip {
            Shape::from_sparse("open", vec![4], vec![[0.0, -1.0, 0.0]]).unwrap()
        } else {
            Shape::from_sparse("lift", vec![1, 4], vec![[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]).unwrap()
        };
        (mesh, vec![s])
    }

    #[test]
    fn copies_that_move_alike_are_welded_and_those_that_part_are_not() {
        let (mesh, shapes) = split_quad(false);
        let w = Weld::find(&mesh, &shapes).expect("welded");
        assert_eq!(w.rep, vec![0, 1, 2, 3, 1, 2]);
        assert_eq!(w.copies, 2);
        assert_eq!(w.topology.triangles(), &[[0, 1, 2], [1, 3, 2]]);
        // Coincident but moving apart (a closed mouth's lips): only the
        // copy that moves alike (2 and 5) is welded.
        let (mesh, shapes) = split_quad(true);
        let w = Weld::find(&mesh, &shapes).expect("welded");
        assert_eq!(w.rep, vec![0, 1, 2, 3, 4, 2]);
    }

    #[test]
    fn a_few_shared_places_are_left_as_authored() {
        // 2 copies among 30 vertices: under a tenth, so not welded.
        let (mut mesh, shapes) = split_quad(false);
        let mut p = mesh.positions.clone();
        p.extend((0..24).map(|k| Vec3::new(5.0 + k as f64, 0.0, 0.0)));
        let mut tris = vec![[0, 1, 2], [4, 3, 5]];
        tris.extend((0..8).map(|k| [6 + 3 * k, 7 + 3 * k, 8 + 3 * k]));
        mesh = Mesh::new("q", p, Arc::new(Topology::from_triangles("q", 30, &tris).unwrap())).unwrap();
        assert!(Weld::find(&mesh, &shapes).is_none());
    }
}
