//! Polygon meshes: positions plus a shared, immutable [`Topology`].
//!
//! Faces are kept as polygons (ICT is mostly quads) in compressed rows, with a
//! fan triangulation computed once. Every mesh derived from a rig (a blend, a
//! deformation result) shares the neutral's topology through an [`Arc`].

use std::sync::Arc;

use crate::Vec3;
use crate::error::{Error, Result};

/// Per-corner texture coordinates (OBJ `vt`), kept so outputs stay textured.
#[derive(Clone, Debug, PartialEq)]
pub struct UvLayout {
    /// The distinct texture coordinates.
    pub coords: Vec<[f32; 2]>,
    /// One index into `coords` per face corner, in the order of
    /// [`Topology::face_indices`].
    pub corner_uv: Vec<u32>,
}

/// Faces and everything derived from them; never changes once built.
#[derive(Clone, Debug, PartialEq)]
pub struct Topology {
    vertex_count: usize,
    /// `face_offsets[f]..face_offsets[f + 1]` indexes `face_indices` for face f.
    face_offsets: Vec<u32>,
    face_indices: Vec<u32>,
    triangles: Vec<[u32; 3]>,
    uv: Option<UvLayout>,
}

impl Topology {
    /// Builds a topology from polygons given as compressed rows.
    ///
    /// `face_sizes[f]` is the corner count of face f; `face_indices` lists the
    /// corners of all faces one after another (#corners list of vertex indices).
    ///
    /// # Errors
    /// [`Error::Invalid`] when a face has fewer than 3 corners, a corner is out
    /// of range, or a face repeats a vertex; `context` names the source.
    pub fn from_polygons(
        context: &str,
        vertex_count: usize,
        face_sizes: &[u32],
        face_indices: Vec<u32>,
        uv: Option<UvLayout>,
    ) -> Result<Self> {
        let mut face_offsets = Vec::with_capacity(face_sizes.len() + 1);
        face_offsets.push(0u32);
        let mut total = 0usize;
        for (f, &n) in face_sizes.iter().enumerate() {
            if n < 3 {
                return Err(Error::invalid(
                    context,
                    format!("face {f} has {n} corners"),
                    "every face needs at least 3 corners; remove points and lines from the mesh",
                ));
            }
            total += n as usize;
            face_offsets
                .push(u32::try_from(total).map_err(|_| Error::invalid(context, "more than 4 billion face corners", "split the mesh"))?);
        }
        if total != face_indices.len() {
            return Err(Error::invalid(
                context,
                format!("face sizes add up to {total} corners but {} corner indices were given", face_indices.len()),
                "this is a reader bug or a truncated file",
            ));
        }
        if let Some(uv) = &uv {
            if uv.corner_uv.len() != total {
                return Err(Error::invalid(
                    context,
                    format!("{} texture corners for {total} face corners", uv.corner_uv.len()),
                    "give every face corner a texture coordinate, or none",
                ));
            }
            if let Some(bad) = uv.corner_uv.iter().find(|&&i| i as usize >= uv.coords.len()) {
                return Err(Error::invalid(
                    context,
                    format!("texture coordinate index {bad} out of range ({} coordinates)", uv.coords.len()),
                    "fix the face's texture indices",
                ));
            }
        }
        let mut triangles = Vec::with_capacity(total.saturating_sub(2 * face_sizes.len()));
        for f in 0..face_sizes.len() {
            let face = &face_indices[face_offsets[f] as usize..face_offsets[f + 1] as usize];
            for (k, &v) in face.iter().enumerate() {
                if v as usize >= vertex_count {
                    return Err(Error::invalid(
                        context,
                        format!("face {f} refers to vertex {v}, but there are only {vertex_count} vertices"),
                        "fix the face's vertex indices",
                    ));
                }
                if face[..k].contains(&v) {
                    return Err(Error::invalid(
                        context,
                        format!("face {f} uses vertex {v} twice"),
                        "remove degenerate faces from the mesh",
                    ));
                }
            }
            for k in 1..face.len() - 1 {
                triangles.push([face[0], face[k], face[k + 1]]);
            }
        }
        Ok(Self { vertex_count, face_offsets, face_indices, triangles, uv })
    }

    /// Builds a topology from triangles.
    ///
    /// # Errors
    /// As [`Topology::from_polygons`].
    pub fn from_triangles(context: &str, vertex_count: usize, triangles: &[[u32; 3]]) -> Result<Self> {
        let sizes = vec![3u32; triangles.len()];
        let indices = triangles.iter().flatten().copied().collect();
        Self::from_polygons(context, vertex_count, &sizes, indices, None)
    }

    /// Number of vertices the faces refer to.
    pub fn vertex_count(&self) -> usize {
        self.vertex_count
    }

    /// Number of polygon faces.
    pub fn face_count(&self) -> usize {
        self.face_offsets.len() - 1
    }

    /// The corners of face `f`.
    pub fn face(&self, f: usize) -> &[u32] {
        &self.face_indices[self.face_offsets[f] as usize..self.face_offsets[f + 1] as usize]
    }

    /// Iterator over all faces' corner lists.
    pub fn faces(&self) -> impl ExactSizeIterator<Item = &[u32]> + '_ {
        (0..self.face_count()).map(move |f| self.face(f))
    }

    /// Corner count of every face.
    pub fn face_sizes(&self) -> Vec<u32> {
        self.face_offsets.windows(2).map(|w| w[1] - w[0]).collect()
    }

    /// All corners of all faces, face after face.
    pub fn face_indices(&self) -> &[u32] {
        &self.face_indices
    }

    /// Fan triangulation of the faces (#T by 3 vertex indices).
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Texture coordinates, where the source had them.
    pub fn uv(&self) -> Option<&UvLayout> {
        self.uv.as_ref()
    }

    /// Whether two topologies have the same faces (texture layout ignored).
    pub fn same_faces(&self, other: &Topology) -> bool {
        self.vertex_count == other.vertex_count && self.face_offsets == other.face_offsets && self.face_indices == other.face_indices
    }

    /// The first face that differs from `other`, with a description.
    pub fn first_face_difference(&self, other: &Topology) -> Option<(usize, String)> {
        let n = self.face_count().min(other.face_count());
        for f in 0..n {
            if self.face(f) != other.face(f) {
                return Some((f, format!("vertices {:?} instead of {:?}", other.face(f), self.face(f))));
            }
        }
        if self.face_count() != other.face_count() {
            return Some((n, format!("{} faces instead of {}", other.face_count(), self.face_count())));
        }
        None
    }

    /// Vertex neighbours along polygon edges, as compressed rows
    /// (`offsets` has #V+1 entries; neighbours of v are
    /// `neighbors[offsets[v]..offsets[v+1]]`, sorted ascending).
    pub fn vertex_neighbors(&self) -> (Vec<u32>, Vec<u32>) {
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(self.face_indices.len() * 2);
        for face in self.faces() {
            for k in 0..face.len() {
                let a = face[k];
                let b = face[(k + 1) % face.len()];
                pairs.push((a, b));
                pairs.push((b, a));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut offsets = vec![0u32; self.vertex_count + 1];
        for &(a, _) in &pairs {
            offsets[a as usize + 1] += 1;
        }
        for v in 0..self.vertex_count {
            offsets[v + 1] += offsets[v];
        }
        (offsets, pairs.into_iter().map(|(_, b)| b).collect())
    }

    /// Heap bytes held by this topology.
    pub fn heap_bytes(&self) -> usize {
        self.face_offsets.capacity() * 4
            + self.face_indices.capacity() * 4
            + self.triangles.capacity() * 12
            + self.uv.as_ref().map_or(0, |u| u.coords.capacity() * 8 + u.corner_uv.capacity() * 4)
    }
}

/// A mesh: #V positions and a shared topology.
#[derive(Clone, Debug)]
pub struct Mesh {
    /// #V vertex positions.
    pub positions: Vec<Vec3>,
    /// Faces, shared by every mesh of the same rig.
    pub topology: Arc<Topology>,
}

impl Mesh {
    /// Builds a mesh, checking that positions and topology agree and that
    /// every coordinate is finite.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `context` and the first bad vertex.
    pub fn new(context: &str, positions: Vec<Vec3>, topology: Arc<Topology>) -> Result<Self> {
        if positions.len() != topology.vertex_count() {
            return Err(Error::invalid(
                context,
                format!("{} positions for a topology of {} vertices", positions.len(), topology.vertex_count()),
                "give one position per vertex",
            ));
        }
        if let Some(v) = first_non_finite(&positions) {
            return Err(Error::invalid(
                context,
                format!("vertex {v} has a non-finite coordinate {:?}", positions[v]),
                "every coordinate must be a finite number",
            ));
        }
        Ok(Self { positions, topology })
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Axis-aligned bounding box `(min, max)`; zero for an empty mesh.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        bounds(&self.positions)
    }

    /// Area-weighted vertex normals (unit length; zero for isolated vertices).
    pub fn vertex_normals(&self) -> Vec<Vec3> {
        vertex_normals(&self.positions, self.topology.triangles())
    }
}

/// Connected parts of the neutral's surface, coincident vertices joined
/// (an exporter's split copies): a label per vertex, numbered from 0 in
/// order of first vertex.
pub fn parts(neutral: &Mesh) -> Vec<u32> {
    let n = neutral.vertex_count();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn find(p: &mut [u32], mut v: u32) -> u32 {
        while p[v as usize] != v {
            p[v as usize] = p[p[v as usize] as usize];
            v = p[v as usize];
        }
        v
    }
    let union = |p: &mut Vec<u32>, a: u32, b: u32| {
        let (ra, rb) = (find(p, a), find(p, b));
        if ra != rb {
            let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
            p[hi as usize] = lo;
        }
    };
    for t in neutral.topology.triangles() {
        union(&mut parent, t[0], t[1]);
        union(&mut parent, t[1], t[2]);
    }
    let mut first: std::collections::HashMap<[u64; 3], u32> = std::collections::HashMap::new();
    for (v, p) in neutral.positions.iter().enumerate() {
        let f = *first.entry([p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]).or_insert(v as u32);
        if f != v as u32 {
            union(&mut parent, f, v as u32);
        }
    }
    let mut label = vec![u32::MAX; n];
    let mut next = 0u32;
    let mut out = vec![0u32; n];
    for v in 0..n as u32 {
        let r = find(&mut parent, v) as usize;
        if label[r] == u32::MAX {
            label[r] = next;
            next += 1;
        }
        out[v as usize] = label[r];
    }
    out
}

/// Index of the first position with a NaN or infinite coordinate.
pub fn first_non_finite(positions: &[Vec3]) -> Option<usize> {
    positions.iter().position(|p| !p.iter().all(|c| c.is_finite()))
}

/// Axis-aligned bounding box of points `(min, max)`; zero when empty.
pub fn bounds(points: &[Vec3]) -> (Vec3, Vec3) {
    if points.is_empty() {
        return (Vec3::zeros(), Vec3::zeros());
    }
    let mut lo = points[0];
    let mut hi = points[0];
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo, hi)
}

/// Area-weighted unit vertex normals of a triangle mesh.
pub fn vertex_normals(positions: &[Vec3], triangles: &[[u32; 3]]) -> Vec<Vec3> {
    let mut n = vec![Vec3::zeros(); positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let fn_ = (b - a).cross(&(c - a));
        for &i in t {
            n[i as usize] += fn_;
        }
    }
    for v in &mut n {
        let len = v.norm();
        if len > 0.0 {
            *v /= len;
        }
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad_strip() -> Topology {
        // 0-1-2
        // | | |
        // 3-4-5
        Topology::from_polygons("test", 6, &[4, 4], vec![0, 3, 4, 1, 1, 4, 5, 2], None).unwrap()
    }

    #[test]
    fn quads_are_fan_triangulated() {
        let t = quad_strip();
        assert_eq!(t.face_count(), 2);
        assert_eq!(t.triangles(), &[[0, 3, 4], [0, 4, 1], [1, 4, 5], [1, 5, 2]]);
    }

    #[test]
    fn neighbours_follow_polygon_edges_not_diagonals() {
        let (off, nb) = quad_strip().vertex_neighbors();
        let of = |v: usize| &nb[off[v] as usize..off[v + 1] as usize];
        assert_eq!(of(0), &[1, 3]);
        assert_eq!(of(4), &[1, 3, 5]);
    }

    #[test]
    fn bad_faces_are_rejected_with_the_face_named() {
        let e = Topology::from_polygons("m.obj", 3, &[3], vec![0, 1, 7], None).unwrap_err();
        assert!(e.to_string().contains("face 0 refers to vertex 7"), "{e}");
        let e = Topology::from_polygons("m.obj", 3, &[3], vec![0, 1, 1], None).unwrap_err();
        assert!(e.to_string().contains("twice"), "{e}");
        let e = Topology::from_polygons("m.obj", 3, &[2], vec![0, 1], None).unwrap_err();
        assert!(e.to_string().contains("2 corners"), "{e}");
    }

    #[test]
    fn non_finite_positions_are_rejected() {
        let t = Arc::new(Topology::from_triangles("t", 3, &[[0, 1, 2]]).unwrap());
        let p = vec![Vec3::zeros(), Vec3::new(f64::NAN, 0.0, 0.0), Vec3::x()];
        let e = Mesh::new("t", p, t).unwrap_err();
        assert!(e.to_string().contains("vertex 1"), "{e}");
    }
}
