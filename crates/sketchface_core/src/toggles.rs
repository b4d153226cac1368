//! Toggle and accessory shapes: shapes that hide or shrink a part of the
//! mesh rather than make an expression (a VRM "Hide…" group that shrinks
//! hair ornaments, blush or earrings to a point, an iris or highlight
//! hide, teeth moved into the head).
//!
//! A shape is a toggle when every connected part it moves (split copies at
//! seams joined by position, as [`crate::units::parts`] finds them) is,
//! over all of that part's vertices, moved as one of:
//!
//! * **shrunk toward a point**: the deltas are `a - s p` (least squares
//!   over the part, moved or not) within 22 % (a relative squared residual
//!   of 0.05), with `s` at least 0.5: the part ends at half its size or
//!   less;
//! * **moved away**: one translation within the same tolerance, longer
//!   than the part is across.
//!
//! Expressions never do either: they bend a part of a surface (the rest
//! of it stays), rotate an eyeball, or move a jaw by less than it is
//! large. This holds whether the hidden part is a mesh of its own or a
//! piece of the face's own mesh or primitive, which is why it is measured
//! per connected part and not per mesh. Toggles set neither the face size
//! nor the length scale ([`crate::units`]) and are left out of F1 unless a
//! job names them.

use serde::Serialize;

use crate::{Mesh, Shape, Vec3};

/// The largest relative squared residual of a shrink or a translation.
const TOLERANCE: f64 = 0.05;
/// The least shrink (1 - remaining size) that hides a part.
const LEAST_SHRINK: f64 = 0.5;

/// A shape found to toggle a part, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Toggle {
    /// Its index among the shapes.
    pub shape: usize,
    /// What it does, in words (for `info` and the rig script's comment).
    pub why: String,
}

/// The toggles among `shapes` (see the module docs), in shape order.
pub fn toggles(neutral: &Mesh, shapes: &[Shape]) -> Vec<Toggle> {
    let n = neutral.vertex_count();
    if n == 0 {
        return Vec::new();
    }
    let label = crate::mesh::parts(neutral);
    let count = label.iter().copied().max().map_or(0, |m| m as usize + 1);
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); count];
    for (v, &l) in label.iter().enumerate() {
        members[l as usize].push(v as u32);
    }
    let p = &neutral.positions;
    let mut dense = vec![Vec3::zeros(); n];
    let mut out = Vec::new();
    for (k, s) in shapes.iter().enumerate() {
        let max = s.max_displacement();
        if max <= 0.0 {
            continue;
        }
        for (i, d) in s.iter() {
            dense[i] = d;
        }
        // Parts it moves (by more than 1 % of its largest), with the count.
        let mut touched: Vec<(u32, usize)> = Vec::new();
        for (i, d) in s.iter() {
            if d.norm() > 0.01 * max {
                let l = label[i];
                match touched.iter_mut().find(|(m, _)| *m == l) {
                    Some(t) => t.1 += 1,
                    None => touched.push((l, 1)),
                }
            }
        }
        let mut what: Vec<String> = Vec::new();
        let mut all = !touched.is_empty();
        for &(l, moved) in &touched {
            let part = &members[l as usize];
            // A shrink or a translation moves (nearly) every vertex.
            if part.len() < 3 || 2 * moved < part.len() {
                all = false;
                break;
            }
            match part_motion(p, &dense, part) {
                Some(m) => what.push(m),
                None => {
                    all = false;
                    break;
                }
            }
        }
        for (i, _) in s.iter() {
            dense[i] = Vec3::zeros();
        }
        if all {
            let parts = if what.len() == 1 { "a part of its own".to_owned() } else { format!("{} parts of their own", what.len()) };
            what.sort();
            what.dedup();
            out.push(Toggle { shape: k, why: format!("{} ({parts}): a toggle, not an expression", what.join("; ")) });
        }
    }
    out
}

/// How a part moves as a whole, if it is shrunk toward a point or moved
/// away (see the module docs); `None` otherwise.
fn part_motion(p: &[Vec3], d: &[Vec3], part: &[u32]) -> Option<String> {
    let m = part.len() as f64;
    let pc = part.iter().map(|&v| p[v as usize]).sum::<Vec3>() / m;
    let dc = part.iter().map(|&v| d[v as usize]).sum::<Vec3>() / m;
    let (mut cov, mut var, mut total, mut spread) = (0.0, 0.0, 0.0, 0.0);
    let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
    for &v in part {
        let (q, e) = (p[v as usize] - pc, d[v as usize] - dc);
        cov += q.dot(&e);
        var += q.norm_squared();
        total += d[v as usize].norm_squared();
        spread += e.norm_squared();
        lo = lo.inf(&p[v as usize]);
        hi = hi.sup(&p[v as usize]);
    }
    if total <= 0.0 || var <= 0.0 {
        return None;
    }
    let s = -cov / var;
    // Residual of d = a - s p, a = dc + s pc (the least-squares pair).
    let residual = part.iter().map(|&v| ((d[v as usize] - dc) + s * (p[v as usize] - pc)).norm_squared()).sum::<f64>() / total;
    let size = (hi - lo).norm();
    if s >= LEAST_SHRINK && residual <= TOLERANCE {
        return Some(format!("shrinks {} vertices to {:.0} % of their size", part.len(), 100.0 * (1.0 - s).max(0.0)));
    }
    if spread / total <= TOLERANCE && dc.norm() > size {
        return Some(format!("moves {} vertices away by {:.3} (more than they span)", part.len(), dc.norm()));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Topology;
    use std::sync::Arc;

    /// Two squares side by side, not joined: the face (0..4) and an
    /// ornament (4..8).
    fn mesh() -> Mesh {
        let mut p = Vec::new();
        for x0 in [0.0, 3.0] {
            p.extend([Vec3::new(x0, 0.0, 0.0), Vec3::new(x0 + 1.0, 0.0, 0.0), Vec3::new(x0 + 1.0, 1.0, 0.0), Vec3::new(x0, 1.0, 0.0)]);
        }
        let t = Arc::new(Topology::from_triangles("t", 8, &[[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]).unwrap());
        Mesh::new("t", p, t).unwrap()
    }

    fn shape(name: &str, m: &Mesh, f: impl Fn(usize, Vec3) -> Vec3) -> Shape {
        let target: Vec<Vec3> = m.positions.iter().enumerate().map(|(i, p)| p + f(i, *p)).collect();
        Shape::from_target(name, &m.positions, &target, 1e-9)
    }

    #[test]
    fn shrinks_and_moves_away_are_toggles_and_expressions_are_not() {
        let m = mesh();
        let c = Vec3::new(3.5, 0.5, 0.0);
        let shapes = vec![
            // The ornament shrunk to a point: a toggle.
            shape("HideOrnament", &m, |i, p| if i >= 4 { c - p } else { Vec3::zeros() }),
            // The ornament moved 5 units into the head: a toggle.
            shape("HdieAway", &m, |i, _| if i >= 4 { Vec3::new(0.0, 0.0, -5.0) } else { Vec3::zeros() }),
            // A corner of the face raised: an expression.
            shape("smile", &m, |i, _| if i == 2 { Vec3::y() * 0.2 } else { Vec3::zeros() }),
            // The ornament moved by less than it spans (an eyeball's turn).
            shape("look", &m, |i, _| if i >= 4 { Vec3::x() * 0.3 } else { Vec3::zeros() }),
            // Shrinks the ornament by a tenth only.
            shape("small", &m, |i, p| if i >= 4 { 0.1 * (c - p) } else { Vec3::zeros() }),
            // Shrinks the ornament and bends the face: not a toggle.
            shape("mixed", &m, |i, p| {
                if i >= 4 {
                    c - p
                } else if i == 2 {
                    Vec3::y()
                } else {
                    Vec3::zeros()
                }
            }),
        ];
        let found = toggles(&m, &shapes);
        assert_eq!(found.iter().map(|t| t.shape).collect::<Vec<_>>(), [0, 1], "{found:?}");
        assert!(found[0].why.contains("shrinks 4 vertices to 0 %"), "{}", found[0].why);
        assert!(found[1].why.contains("moves 4 vertices away by 5.000"), "{}", found[1].why);
    }
}
