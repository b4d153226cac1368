//! What a rig's mesh is made of: connected parts, the part the shapes
//! animate (the skin), what of it a camera in front can see, and the holes
//! in what it sees (open eyes, an open mouth).

use rayon::prelude::*;
use sketchface_core::{Camera, Projection, Rig, Vec3};
use sketchface_lift::Surface;

/// Connected parts: one label per vertex (vertices joined by faces share
/// a label; a vertex in no face has its own).
pub fn components(rig: &Rig) -> Vec<u32> {
    let n = rig.vertex_count();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn find(p: &mut [u32], mut v: u32) -> u32 {
        while p[v as usize] != v {
            p[v as usize] = p[p[v as usize] as usize];
            v = p[v as usize];
        }
        v
    }
    for face in rig.method_topology().faces() {
        for w in face.windows(2) {
            let (a, b) = (find(&mut parent, w[0]), find(&mut parent, w[1]));
            if a != b {
                parent[a.max(b) as usize] = a.min(b);
            }
        }
    }
    (0..n as u32).map(|v| find(&mut parent, v)).collect()
}

/// How much the shapes move each vertex: the sum over shapes of the
/// displacement, each shape divided by its own largest (so a jaw shape
/// does not drown a blink). Toggles ([`sketchface_core::toggles`]) do not count.
pub fn motion(rig: &Rig) -> Vec<f64> {
    let mut m = vec![0.0; rig.vertex_count()];
    let toggles: Vec<usize> = rig.toggles().iter().map(|t| t.shape).collect();
    for (_, s) in rig.shapes.iter().enumerate().filter(|(k, _)| !toggles.contains(k)) {
        let max = s.stats().max_displacement;
        if max > 0.0 {
            for (i, d) in s.iter() {
                m[i] += d.norm() / max;
            }
        }
    }
    m
}

/// The part whose vertices the shapes move most in total: the skin
/// (eyeballs, teeth, tongue and lashes are parts of their own in
/// production rigs, and move less).
pub fn skin_part(labels: &[u32], motion: &[f64]) -> u32 {
    let mut total = std::collections::HashMap::<u32, f64>::new();
    for (l, m) in labels.iter().zip(motion) {
        *total.entry(*l).or_default() += m;
    }
    total.into_iter().max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0))).map_or(0, |(l, _)| l)
}

/// The vertices of `part` that a camera in front of the face sees (with
/// every part of the rig in the way), from
/// straight ahead and from 35 and 70 degrees to each side, 30 degrees above
/// and below: the outer surface, without what the part hides inside itself
/// (a mouth bag behind closed lips, the inside of the nostrils). Small
/// hidden islands (under 0.2 % of the part: a vertex deep in a crease) are
/// counted as seen, so they make no false holes.
pub fn visible(rig: &Rig, part: &[bool], front: &Camera) -> Vec<bool> {
    visible_behind(rig, part, front, true)
}

/// [`visible`], with every part in the way (`all`) or only `part` itself
/// (what hair, a fringe or a hat would hide is then seen).
pub fn visible_behind(rig: &Rig, part: &[bool], front: &Camera, all: bool) -> Vec<bool> {
    const VIEWS: [(f64, f64); 7] = [(0.0, 0.0), (35.0, 0.0), (-35.0, 0.0), (70.0, 0.0), (-70.0, 0.0), (0.0, 15.0), (0.0, -15.0)];
    visible_from(rig, part, front, all, &VIEWS)
}

/// The vertices of `part` the camera straight in front sees (everything
/// in the way): where the viewer sees an opening's edge (the lips' contour
/// where they roll into the mouth, their meeting line where they meet).
pub fn visible_straight_on(rig: &Rig, part: &[bool], front: &Camera) -> Vec<bool> {
    visible_from(rig, part, front, true, &[(0.0, 0.0)])
}

/// [`visible_behind`] from the views `(yaw, pitch)` (degrees) around `front`.
fn visible_from(rig: &Rig, part: &[bool], front: &Camera, all: bool, views: &[(f64, f64)]) -> Vec<bool> {
    let p = &rig.neutral.positions;
    let n = p.len();
    let verts: Vec<u32> = (0..n as u32).filter(|&v| part[v as usize]).collect();
    // Everything occludes (an eyeball hides the eye socket behind it), but
    // only the part's own vertices are asked about.
    let surface = if all {
        Surface::new(p, rig.neutral.topology.triangles(), None)
    } else {
        Surface::new(p, rig.neutral.topology.triangles(), Some(&verts))
    };
    let Ok(surface) = surface else {
        return vec![false; n];
    };
    let (lo, hi) = sketchface_core::mesh::bounds(&verts.iter().map(|&v| p[v as usize]).collect::<Vec<_>>());
    // Points within 0.2 % of the part's size behind a hit count as seen: the
    // two edges of closed lips or lids lie on each other.
    let tol = 2e-3 * (hi - lo).norm();
    let target = front.target;
    let arm = front.eye - target;
    let mut eyes = Vec::new();
    for &(yaw, pitch) in views {
        let r = nalgebra::Rotation3::from_euler_angles(f64::to_radians(pitch), f64::to_radians(yaw), 0.0);
        eyes.push(target + r * arm);
    }
    // A vertex facing away from a view is not seen from it (no ray cast).
    let normals = rig.neutral.vertex_normals();
    // (Clearly away: a silhouette vertex still counts. A mesh wound inside
    // out is checked again without this shortcut.)
    let seen_from = |v: u32, use_normals: bool| -> bool {
        let q = p[v as usize];
        eyes.iter().any(|eye| {
            let d = q - eye;
            let dist = d.norm();
            if dist == 0.0 || (use_normals && normals[v as usize].dot(&d) > 0.3 * dist) {
                return false;
            }
            let ray = sketchface_core::Ray { origin: *eye, direction: d / dist };
            surface.cast(&ray).is_none_or(|h| h.distance >= dist - tol)
        })
    };
    let mut flags: Vec<bool> = verts.par_iter().map(|&v| seen_from(v, true)).collect();
    if 10 * flags.iter().filter(|&&f| f).count() < verts.len() {
        flags = verts.par_iter().map(|&v| seen_from(v, false)).collect();
    }
    let mut seen = vec![false; n];
    for (&v, f) in verts.iter().zip(flags) {
        seen[v as usize] = f;
    }
    // Hidden islands too small to be a mouth bag are counted as seen.
    let (off, nb) = rig.method_topology().vertex_neighbors();
    let mut done = vec![false; n];
    let small = (verts.len() / 500).max(3);
    for &v in &verts {
        if seen[v as usize] || done[v as usize] {
            continue;
        }
        let mut island = vec![v];
        done[v as usize] = true;
        let mut k = 0;
        while k < island.len() {
            let u = island[k];
            k += 1;
            for &w in &nb[off[u as usize] as usize..off[u as usize + 1] as usize] {
                if part[w as usize] && !seen[w as usize] && !done[w as usize] {
                    done[w as usize] = true;
                    island.push(w);
                }
            }
        }
        if island.len() <= small {
            for u in island {
                seen[u as usize] = true;
            }
        }
    }
    // Open, then close, ragged edges: a seen vertex most of whose
    // neighbours are unseen (a mouth-bag vertex glimpsed through parted
    // lips) counts as unseen; an unseen vertex most of whose neighbours are
    // seen (a lip-line vertex under the overhang of the upper lip) counts
    // as seen, so a hole's boundary runs smoothly.
    for _ in 0..2 {
        let before = seen.clone();
        for &v in &verts {
            let ring = &nb[off[v as usize] as usize..off[v as usize + 1] as usize];
            if before[v as usize] && 2 * ring.iter().filter(|&&u| before[u as usize]).count() < ring.len() {
                seen[v as usize] = false;
            }
        }
    }
    for _ in 0..2 {
        let before = seen.clone();
        for &v in &verts {
            if before[v as usize] {
                continue;
            }
            let ring = &nb[off[v as usize] as usize..off[v as usize + 1] as usize];
            let s = ring.iter().filter(|&&u| before[u as usize]).count();
            if 3 * s > 2 * ring.len() {
                seen[v as usize] = true;
            }
        }
    }
    seen
}

/// The closed boundary loops of the surface made of the triangles whose
/// vertices are all in `inside`: vertex loops in the triangles' winding.
pub fn boundary_loops(rig: &Rig, inside: &[bool]) -> Vec<Vec<u32>> {
    use std::collections::{HashMap, HashSet};
    let tris: Vec<&[u32; 3]> = rig.method_topology().triangles().iter().filter(|t| t.iter().all(|&v| inside[v as usize])).collect();
    let mut directed: HashSet<(u32, u32)> = HashSet::new();
    for t in &tris {
        for k in 0..3 {
            directed.insert((t[k], t[(k + 1) % 3]));
        }
    }
    // A boundary edge has no twin; follow them head to tail.
    let mut next: HashMap<u32, Vec<u32>> = HashMap::new();
    let mut edges: Vec<(u32, u32)> = directed.iter().filter(|(a, b)| !directed.contains(&(*b, *a))).copied().collect();
    edges.sort_unstable();
    for &(a, b) in &edges {
        next.entry(a).or_default().push(b);
    }
    let mut used: HashSet<(u32, u32)> = HashSet::new();
    let mut loops = Vec::new();
    for &(a0, b0) in &edges {
        if used.contains(&(a0, b0)) {
            continue;
        }
        let mut lp = vec![a0];
        used.insert((a0, b0));
        let mut cur = b0;
        let mut ok = false;
        for _ in 0..edges.len() {
            if cur == a0 {
                ok = true;
                break;
            }
            lp.push(cur);
            let Some(nx) = next.get(&cur).and_then(|c| c.iter().copied().find(|&x| !used.contains(&(cur, x)))) else { break };
            used.insert((cur, nx));
            cur = nx;
        }
        // A pinched boundary can visit a vertex twice: keep simple loops only.
        let distinct: HashSet<u32> = lp.iter().copied().collect();
        if ok && lp.len() >= 3 && distinct.len() == lp.len() {
            loops.push(lp);
        }
    }
    loops
}

/// The vertices of `part` within `margin` (along mesh edges) of a vertex
/// in `seeds`.
pub fn grow(rig: &Rig, part: &[bool], seeds: &[bool], margin: f64) -> Vec<bool> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let p = &rig.neutral.positions;
    let n = p.len();
    let (off, nb) = rig.method_topology().vertex_neighbors();
    let mut dist = vec![f64::INFINITY; n];
    let mut heap = BinaryHeap::new();
    for v in 0..n {
        if seeds[v] && part[v] {
            dist[v] = 0.0;
            heap.push(Reverse((0u64, v as u32)));
        }
    }
    while let Some(Reverse((d, v))) = heap.pop() {
        let d = f64::from_bits(d);
        if d > dist[v as usize] {
            continue;
        }
        for &w in &nb[off[v as usize] as usize..off[v as usize + 1] as usize] {
            let nd = d + (p[w as usize] - p[v as usize]).norm();
            if part[w as usize] && nd <= margin && nd < dist[w as usize] {
                dist[w as usize] = nd;
                // Non-negative floats order as their bits.
                heap.push(Reverse((nd.to_bits(), w)));
            }
        }
    }
    dist.iter().map(|d| d.is_finite()).collect()
}

/// A front view (looking toward -z, y up) of the points, 25 degree
/// perspective, 1024 x 1024, with `margin` of their size around them.
pub fn front_camera(points: &[Vec3], margin: f64) -> Camera {
    let (lo, hi) = sketchface_core::mesh::bounds(points);
    let c = 0.5 * (lo + hi);
    let half = 0.5 * (hi - lo);
    let grow = Vec3::new(half.x.max(half.y) * (1.0 + margin), half.x.max(half.y) * (1.0 + margin), half.z);
    let mut cam = Camera::front_framing(c - grow, c + grow, 1024, 1024);
    cam.projection = Projection::Perspective { fov_y_degrees: 25.0 };
    cam
}
