//! Local repair of the triangles a deformation folds: around each fold, a
//! patch a few rings wide is made as rigid as possible against a reference
//! shape ([`crate::arap`]), its outer ring and its constrained vertices
//! held where they are; a patch is kept only where it folds fewer
//! triangles than before.
//!
//! A triangle is folded when its normal turned by more than 90 degrees
//! against the reference, unless the reference had itself turned it
//! against the rest shape and the result turns it back ([`folded`]).

use std::collections::HashMap;

use sketchface_core::{Result, Topology, Vec3};

use crate::arap::{Arap, ArapOptions};

/// Whether `result` folds triangle `t` against `reference`: its normal
/// turned by more than 90 degrees, and not back to the orientation `rest`
/// had (a fold of the reference's that the result undoes is no fold).
pub fn folded(rest: &[Vec3], reference: &[Vec3], result: &[Vec3], t: &[u32; 3]) -> bool {
    let normal = |p: &[Vec3]| (p[t[1] as usize] - p[t[0] as usize]).cross(&(p[t[2] as usize] - p[t[0] as usize]));
    let (n1, n2) = (normal(reference), normal(result));
    if n1.dot(&n2) >= 0.0 {
        return false;
    }
    let n0 = normal(rest);
    !(n0.dot(&n1) < 0.0 && n0.dot(&n2) > 0.0)
}

/// What [`repair_folds`] did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FoldRepair {
    /// Folded triangles with a movable corner, before and after.
    pub before: usize,
    pub after: usize,
    /// Patches solved, and those kept (they folded fewer).
    pub patches: usize,
    pub kept: usize,
    /// Patches ARAP could not solve (left as they were).
    pub skipped: usize,
}

/// The ring widths tried, growing: 2, 4, 8, .. up to `rings` (`rings`
/// itself last).
fn schedule(rings: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let mut r = 2;
    while r < rings {
        out.push(r);
        r *= 2;
    }
    if rings > 0 {
        out.push(rings);
    }
    out
}

/// Repairs the triangles `result` folds against `reference` (see
/// [`folded`]; `rest` the shape the reference was deformed from) in place.
/// Only vertices marked `movable` move (inside the region of interest and
/// not constrained). Each fold grows a patch through movable vertices,
/// 2 rings wide, then 4, 8, .. up to `rings` while folds remain; patches
/// that touch merge. A patch's movable vertices within the width are
/// solved by ARAP against `reference` (`iterations` local/global steps
/// from `result`), every other vertex of it held. The solve is kept where
/// the patch's triangles fold fewer than before. `rings` 0 does nothing.
///
/// # Errors
/// None today: a patch whose system cannot be built or solved (a
/// non-manifold patch, non-finite positions) is skipped and counted in
/// [`FoldRepair::skipped`]; `owner` names the repair in its systems.
#[allow(clippy::too_many_arguments)]
pub fn repair_folds(
    owner: &'static str,
    topology: &Topology,
    rest: &[Vec3],
    reference: &[Vec3],
    result: &mut [Vec3],
    movable: &[bool],
    rings: usize,
    iterations: usize,
) -> Result<FoldRepair> {
    let n = topology.vertex_count().min(rest.len()).min(reference.len()).min(result.len()).min(movable.len());
    let triangles = topology.triangles();
    let candidates: Vec<u32> = (0..triangles.len() as u32)
        .filter(|&t| {
            let f = &triangles[t as usize];
            f.iter().all(|&v| (v as usize) < n) && f.iter().any(|&v| movable[v as usize])
        })
        .collect();
    let count = |pos: &[Vec3], tris: &[u32]| tris.iter().filter(|&&t| folded(rest, reference, pos, &triangles[t as usize])).count();
    let mut report = FoldRepair { before: count(result, &candidates), ..Default::default() };
    report.after = report.before;
    if report.before == 0 || rings == 0 {
        return Ok(report);
    }
    // The candidate triangles around each vertex (compressed rows).
    let mut start = vec![0u32; n + 1];
    for &t in &candidates {
        for &v in &triangles[t as usize] {
            start[v as usize + 1] += 1;
        }
    }
    for v in 0..n {
        start[v + 1] += start[v];
    }
    let mut fill = start.clone();
    let mut rows = vec![0u32; start[n] as usize];
    for &t in &candidates {
        for &v in &triangles[t as usize] {
            rows[fill[v as usize] as usize] = t;
            fill[v as usize] += 1;
        }
    }
    let around = |v: u32| &rows[start[v as usize] as usize..start[v as usize + 1] as usize];
    // Folds can change only inside the patches solved: after the first
    // scan, only those triangles are looked at again.
    let mut watch: Vec<u32> = candidates.iter().copied().filter(|&t| folded(rest, reference, result, &triangles[t as usize])).collect();
    let options = ArapOptions { iterations, ..Default::default() };
    for width in schedule(rings) {
        watch.sort_unstable();
        watch.dedup();
        let folds: Vec<u32> = watch.iter().copied().filter(|&t| folded(rest, reference, result, &triangles[t as usize])).collect();
        if folds.is_empty() {
            break;
        }
        // Each fold's patch: vertex -> depth (movable vertices within
        // `width` are solved; the rest of the patch is held).
        let mut patches: Vec<HashMap<u32, usize>> = Vec::new();
        let mut owner_of: HashMap<u32, usize> = HashMap::new();
        for &t in &folds {
            let mut depth: HashMap<u32, usize> = triangles[t as usize].iter().map(|&v| (v, 0)).collect();
            let mut front: Vec<u32> = depth.keys().copied().filter(|&v| movable[v as usize]).collect();
            for d in 1..=width + 1 {
                let mut next = Vec::new();
                for &v in &front {
                    // Through the triangles (a polygon's diagonals too).
                    for &u in around(v).iter().flat_map(|&t| &triangles[t as usize]) {
                        if let std::collections::hash_map::Entry::Vacant(e) = depth.entry(u) {
                            e.insert(d);
                            if movable[u as usize] && d <= width {
                                next.push(u);
                            }
                        }
                    }
                }
                front = next;
            }
            // Merge with the patches it touches (keeping the least depth).
            let mut touching: Vec<usize> = depth.keys().filter_map(|v| owner_of.get(v).copied()).collect();
            touching.sort_unstable();
            touching.dedup();
            for &k in &touching {
                for (v, d) in std::mem::take(&mut patches[k]) {
                    let e = depth.entry(v).or_insert(d);
                    *e = (*e).min(d);
                }
            }
            let id = patches.len();
            for &v in depth.keys() {
                owner_of.insert(v, id);
            }
            patches.push(depth);
        }
        for patch in patches.into_iter().filter(|p| !p.is_empty()) {
            let free = |v: u32| movable[v as usize] && patch[&v] <= width;
            // The triangles around the solved vertices: all their corners
            // are in the patch.
            let mut tris: Vec<u32> = patch.keys().filter(|&&v| free(v)).flat_map(|&v| around(v).iter().copied()).collect();
            tris.sort_unstable();
            tris.dedup();
            if tris.is_empty() {
                continue;
            }
            let mut local: Vec<u32> = tris.iter().flat_map(|&t| triangles[t as usize]).collect();
            local.sort_unstable();
            local.dedup();
            let index: HashMap<u32, u32> = local.iter().enumerate().map(|(i, &v)| (v, i as u32)).collect();
            let sub_tris: Vec<[u32; 3]> = tris.iter().map(|&t| triangles[t as usize].map(|v| index[&v])).collect();
            let held: Vec<u32> = local.iter().filter(|&&v| !free(v)).map(|v| index[v]).collect();
            if held.len() == local.len() {
                continue;
            }
            watch.extend_from_slice(&tris);
            let sub_reference: Vec<Vec3> = local.iter().map(|&v| reference[v as usize]).collect();
            let sub_start: Vec<Vec3> = local.iter().map(|&v| result[v as usize]).collect();
            let targets: Vec<Vec3> = held.iter().map(|&i| sub_start[i as usize]).collect();
            // A patch ARAP cannot solve (not manifold, non-finite) is left
            // as the deformer made it: the repair only ever improves.
            let solved = Topology::from_triangles(owner, local.len(), &sub_tris)
                .and_then(|sub| Arap::for_owner(owner, &sub, &sub_reference, &held, None, options.clone()))
                .and_then(|arap| arap.solve_from(&sub_reference, &sub_start, &targets));
            let Ok(solved) = solved else {
                report.skipped += 1;
                continue;
            };
            if solved.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
                report.skipped += 1;
                continue;
            }
            report.patches += 1;
            let before = count(result, &tris);
            let saved: Vec<Vec3> = local.iter().map(|&v| result[v as usize]).collect();
            for (i, &v) in local.iter().enumerate() {
                result[v as usize] = solved[i];
            }
            if count(result, &tris) < before {
                report.kept += 1;
            } else {
                for (i, &v) in local.iter().enumerate() {
                    result[v as usize] = saved[i];
                }
            }
        }
    }
    report.after = count(result, &candidates);
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::bumpy_grid;

    #[test]
    fn the_schedule_doubles_up_to_the_width() {
        assert_eq!(schedule(0), Vec::<usize>::new());
        assert_eq!(schedule(1), vec![1]);
        assert_eq!(schedule(8), vec![2, 4, 8]);
        assert_eq!(schedule(6), vec![2, 4, 6]);
    }

    #[test]
    fn a_vertex_pushed_through_its_neighbours_is_put_back() {
        let (t, p) = bumpy_grid(15);
        // A vertex in the middle pushed across two of its neighbours folds
        // the triangles around it; every other vertex is where the
        // reference has it, so the most rigid patch is the reference.
        let mid = 7 * 15 + 7;
        let mut result = p.clone();
        result[mid] = p[mid] + (p[mid + 2] - p[mid]) * 1.6;
        let tris = t.triangles();
        let folds = tris.iter().filter(|f| folded(&p, &p, &result, f)).count();
        assert!(folds >= 2, "{folds}");
        let mut movable = vec![true; p.len()];
        // The grid's rim is fixed, and one landmark beside the fold.
        for (v, m) in movable.iter_mut().enumerate() {
            *m = !(v % 15 == 0 || v / 15 == 0 || v % 15 == 14 || v / 15 == 14 || v == mid - 15);
        }
        let r = repair_folds("test", &t, &p, &p, &mut result, &movable, 4, 30).unwrap();
        assert_eq!((r.before, r.after), (folds, 0), "{r:?}");
        assert!(r.kept >= 1 && r.patches >= r.kept, "{r:?}");
        let worst = result.iter().zip(&p).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
        assert!(worst < 1e-3, "{worst}");
        // Nothing folded: nothing moves.
        let mut same = p.clone();
        assert_eq!(repair_folds("test", &t, &p, &p, &mut same, &movable, 4, 30).unwrap(), FoldRepair::default());
        assert_eq!(same, p);
    }

    #[test]
    fn a_patch_arap_cannot_solve_is_left_as_it_was() {
        let (t, mut p) = bumpy_grid(9);
        let mid = 4 * 9 + 4;
        // A fin on the edge beside the fold: three triangles on one edge.
        let mut tris = t.triangles().to_vec();
        let fin = p.len() as u32;
        p.push(p[mid] + Vec3::new(0.0, 0.0, 1.0));
        tris.push([mid as u32, mid as u32 + 1, fin]);
        let t = Topology::from_triangles("test", p.len(), &tris).unwrap();
        let mut bent = p.clone();
        bent[mid] = p[mid] + (p[mid + 2] - p[mid]) * 1.6;
        let movable: Vec<bool> = (0..p.len()).map(|v| v != fin as usize).collect();
        let mut result = bent.clone();
        let r = repair_folds("test", &t, &p, &p, &mut result, &movable, 4, 10).unwrap();
        assert!(r.before > 0 && r.skipped > 0 && r.kept == 0, "{r:?}");
        assert_eq!(result, bent);
    }

    #[test]
    fn held_vertices_stay_and_an_undone_fold_is_no_fold() {
        let (t, p) = bumpy_grid(9);
        let mid = 4 * 9 + 4;
        let mut bent = p.clone();
        bent[mid] = p[mid] + (p[mid + 2] - p[mid]) * 1.6;
        let tris = t.triangles();
        // The reference folded it; a result back at the rest shape has
        // undone the fold.
        assert!(tris.iter().all(|f| !folded(&p, &bent, &p, f)));
        assert!(tris.iter().any(|f| folded(&p, &p, &bent, f)));
        // With the folded vertex held (a landmark), nothing can move it.
        let mut movable = vec![true; p.len()];
        movable[mid] = false;
        let mut result = bent.clone();
        let r = repair_folds("test", &t, &p, &p, &mut result, &movable, 2, 10).unwrap();
        assert_eq!(result[mid], bent[mid]);
        assert!(r.after <= r.before, "{r:?}");
    }
}
