//! Free, constrained and fixed vertices of a deformation, with the checks
//! that make its system solvable.

use std::collections::HashMap;

use sketchface_core::{Error, Result, Topology};

/// The role of each vertex in a deformation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// Unknown: index into [`Partition::free`].
    Free(u32),
    /// Goes exactly to its target: index into [`Partition::constrained`].
    Constrained(u32),
    /// Outside the region of interest: stays at the input.
    Fixed,
}

/// Which vertices move, which are pinned to targets, which stay.
#[derive(Clone, Debug)]
pub struct Partition {
    pub role: Vec<Role>,
    /// Free vertices (the ROI minus the constrained ones), ascending.
    pub free: Vec<u32>,
    /// Constrained vertices, in the caller's order.
    pub constrained: Vec<u32>,
    /// Whether each vertex is in the region of interest.
    pub in_roi: Vec<bool>,
}

impl Partition {
    /// Splits the mesh and checks the split.
    ///
    /// `roi`: vertices free to move (`None`: all). `neighbors`: compressed
    /// rows of vertex adjacency (see `Topology::vertex_neighbors`).
    ///
    /// `require_anchors`: reject parts of the ROI that touch no known vertex
    /// (a deformer without a regulariser cannot place them).
    ///
    /// # Errors
    /// [`Error::Invalid`] for out-of-range or repeated indices, an empty ROI,
    /// or (with `require_anchors`) a connected part of the ROI with neither a
    /// constrained vertex nor a fixed neighbour (its position would be
    /// undetermined: singular).
    pub fn new(
        owner: &str,
        vertex_count: usize,
        constrained: &[u32],
        roi: Option<&[u32]>,
        neighbors: (&[u32], &[u32]),
        require_anchors: bool,
    ) -> Result<Self> {
        let mut role = vec![Role::Fixed; vertex_count];
        let mut in_roi = vec![roi.is_none(); vertex_count];
        if let Some(roi) = roi {
            if roi.is_empty() {
                return Err(Error::invalid(
                    owner,
                    "the region of interest is empty",
                    "give the vertices that may move, e.g. --roi 0..9409",
                ));
            }
            for (k, &v) in roi.iter().enumerate() {
                let Some(slot) = in_roi.get_mut(v as usize) else {
                    return Err(Error::invalid(
                        owner,
                        format!("ROI vertex {v} (entry {k}) is out of range: the mesh has {vertex_count} vertices"),
                        "use 0-based vertex indices of this rig",
                    ));
                };
                if *slot {
                    return Err(Error::invalid(owner, format!("ROI vertex {v} is listed twice"), "list each vertex once"));
                }
                *slot = true;
            }
        }
        for (k, &v) in constrained.iter().enumerate() {
            let Some(r) = role.get_mut(v as usize) else {
                return Err(Error::invalid(
                    owner,
                    format!("constrained vertex {v} (entry {k}) is out of range: the mesh has {vertex_count} vertices"),
                    "use 0-based vertex indices of this rig",
                ));
            };
            if *r != Role::Fixed {
                return Err(Error::invalid(owner, format!("vertex {v} is constrained twice"), "give each vertex one target"));
            }
            *r = Role::Constrained(k as u32);
        }
        let mut free = Vec::new();
        for v in 0..vertex_count {
            if in_roi[v] && role[v] == Role::Fixed {
                role[v] = Role::Free(free.len() as u32);
                free.push(v as u32);
            }
        }
        let p = Self { role, free, constrained: constrained.to_vec(), in_roi };
        if require_anchors {
            p.check_components(owner, neighbors)?;
        }
        Ok(p)
    }

    /// Every connected set of free vertices must touch a vertex whose
    /// position is known.
    fn check_components(&self, owner: &str, (offsets, nb): (&[u32], &[u32])) -> Result<()> {
        let mut seen = vec![false; self.role.len()];
        let mut stack = Vec::new();
        for &start in &self.free {
            if seen[start as usize] {
                continue;
            }
            seen[start as usize] = true;
            stack.push(start);
            let (mut size, mut anchored) = (0usize, false);
            while let Some(v) = stack.pop() {
                size += 1;
                for &u in &nb[offsets[v as usize] as usize..offsets[v as usize + 1] as usize] {
                    match self.role[u as usize] {
                        Role::Free(_) => {
                            if !seen[u as usize] {
                                seen[u as usize] = true;
                                stack.push(u);
                            }
                        }
                        _ => anchored = true,
                    }
                }
            }
            if !anchored {
                return Err(Error::invalid(
                    owner,
                    format!(
                        "the part of the region of interest containing vertex {start} ({size} vertices) has no constrained vertex and no fixed neighbour, so its position is undetermined (singular system)"
                    ),
                    "constrain a vertex in that part, or leave it out of the region of interest",
                ));
            }
        }
        Ok(())
    }

    /// Number of free vertices.
    pub fn free_count(&self) -> usize {
        self.free.len()
    }
}

/// Rejects non-manifold edges (more than two faces) among the faces that
/// touch the region of interest.
///
/// # Errors
/// [`Error::Invalid`] naming the edge and its face count.
pub fn check_manifold(owner: &str, topology: &Topology, in_roi: &[bool]) -> Result<()> {
    let mut count: HashMap<(u32, u32), u32> = HashMap::new();
    for face in topology.faces() {
        if !face.iter().any(|&v| in_roi[v as usize]) {
            continue;
        }
        for k in 0..face.len() {
            let (a, b) = (face[k], face[(k + 1) % face.len()]);
            *count.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    if let Some(((a, b), n)) = count.into_iter().filter(|(_, n)| *n > 2).min() {
        return Err(Error::invalid(
            owner,
            format!("non-manifold geometry: edge {a}-{b} is shared by {n} faces"),
            "repair the mesh (every edge in the region of interest must border at most two faces), or leave that part out of the region of interest",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(n: u32) -> (Vec<u32>, Vec<u32>) {
        // 0 - 1 - 2 - ... - n-1
        let mut offsets = vec![0u32];
        let mut nb = Vec::new();
        for v in 0..n {
            if v > 0 {
                nb.push(v - 1);
            }
            if v + 1 < n {
                nb.push(v + 1);
            }
            offsets.push(nb.len() as u32);
        }
        (offsets, nb)
    }

    #[test]
    fn roles_and_errors() {
        let (o, nb) = path(6);
        let p = Partition::new("t", 6, &[5, 0], Some(&[0, 1, 2, 3, 5]), (&o, &nb), true).unwrap();
        assert_eq!(p.free, vec![1, 2, 3]);
        assert_eq!(p.role[4], Role::Fixed);
        assert_eq!(p.role[0], Role::Constrained(1));
        let e = |r: Result<Partition>| r.unwrap_err().to_string();
        assert!(e(Partition::new("t", 6, &[9], None, (&o, &nb), true)).contains("constrained vertex 9 (entry 0) is out of range"));
        assert!(e(Partition::new("t", 6, &[1, 1], None, (&o, &nb), true)).contains("constrained twice"));
        assert!(e(Partition::new("t", 6, &[1], Some(&[]), (&o, &nb), true)).contains("empty"));
        assert!(e(Partition::new("t", 6, &[], None, (&o, &nb), true)).contains("singular"));
        // Without the requirement an unanchored ROI is accepted (a regulariser places it).
        assert!(Partition::new("t", 6, &[], None, (&o, &nb), false).is_ok());
        // ROI {1, 2} touches fixed 0 and 3: fine even without constraints.
        assert!(Partition::new("t", 6, &[], Some(&[1, 2]), (&o, &nb), true).is_ok());
    }

    #[test]
    fn non_manifold_edges_are_named() {
        let t = Topology::from_triangles("fan", 5, &[[0, 1, 2], [1, 0, 3], [0, 1, 4]]).unwrap();
        let e = check_manifold("t", &t, &[true; 5]).unwrap_err().to_string();
        assert!(e.contains("edge 0-1 is shared by 3 faces"), "{e}");
    }
}
