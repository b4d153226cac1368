//! Which way a face looks, and which way is up: said by the file (VRM
//! 0.x faces -Z, VRM 1.0 +Z) or found from the geometry, never assumed.
//!
//! Found ([`find`]): the face is where the face's shapes ([`crate::units::face_shapes`])
//! move the mesh, and it looks out of the head the way the surface there
//! faces: the sum of the area normals of the face's part, each triangle
//! weighted by how much the shapes move it (each shape by its own
//! largest, so a jaw does not drown a blink), taken across the up
//! direction. Up is +Y (glTF's and OBJ's convention) unless that sum
//! points mostly along Y (a Z-up file whose face looks along -Y, as
//! Blender models): then +Z. A mesh wound inside out would give the
//! opposite: where what the shapes move sits off the part's centre (a full
//! head), that side wins when the normals disagree with it. Within 3
//! degrees of an axis the direction is that axis.
//!
//! The character's own left is `up x forward` (+X for a face looking
//! toward +Z with Y up, -X for one looking toward -Z).

use serde::Serialize;

use crate::{Mesh, Shape, Vec3};

/// Which way a face looks (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Facing {
    /// Unit vector out of the face, in the rig's coordinates.
    pub forward: Vec3,
    /// Unit vector up the face, across `forward`.
    pub up: Vec3,
    /// Said by the file, or found from the geometry.
    pub source: FacingSource,
    /// How, in words (for `info` and rig scripts).
    pub how: String,
}

/// Where a [`Facing`] came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FacingSource {
    /// The file says it (a VRM's version).
    Declared,
    /// Found from the geometry ([`find`]).
    Found,
}

impl Facing {
    /// A facing the file states.
    pub fn declared(forward: Vec3, up: Vec3, how: impl Into<String>) -> Self {
        Self { forward: forward.normalize(), up: up.normalize(), source: FacingSource::Declared, how: how.into() }
    }

    /// The character's own left: `up x forward`.
    pub fn left(&self) -> Vec3 {
        self.up.cross(&self.forward)
    }

    /// The rotation taking the rig's coordinates to the face's own frame:
    /// left to +X, up to +Y, forward to +Z (rows: left, up, forward).
    pub fn to_face_frame(&self) -> nalgebra::Matrix3<f64> {
        let (l, u, f) = (self.left(), self.up, self.forward);
        nalgebra::Matrix3::new(l.x, l.y, l.z, u.x, u.y, u.z, f.x, f.y, f.z)
    }

    /// Whether the face looks toward +Z with +Y up (no turn needed).
    pub fn is_front(&self) -> bool {
        (self.forward - Vec3::z()).norm() < 1e-9 && (self.up - Vec3::y()).norm() < 1e-9
    }

    /// The direction in words: `+Z`, `-X`, or the vector.
    pub fn describe(v: &Vec3) -> String {
        for (axis, name) in [(Vec3::x(), "X"), (Vec3::y(), "Y"), (Vec3::z(), "Z")] {
            if (v - axis).norm() < 1e-9 {
                return format!("+{name}");
            }
            if (v + axis).norm() < 1e-9 {
                return format!("-{name}");
            }
        }
        format!("({:.3}, {:.3}, {:.3})", v.x, v.y, v.z)
    }
}

/// The nearest axis direction within 3 degrees, else `v` (unit).
fn snap(v: Vec3) -> Vec3 {
    for axis in [Vec3::x(), Vec3::y(), Vec3::z()] {
        for a in [axis, -axis] {
            if v.dot(&a) > 3f64.to_radians().cos() {
                return a;
            }
        }
    }
    v
}

/// Finds which way the face looks from the geometry (see the module docs).
pub fn find(neutral: &Mesh, shapes: &[Shape]) -> Facing {
    let n = neutral.vertex_count();
    let keep = crate::units::face_shapes(neutral, shapes);
    let mut w = vec![0.0; n];
    for (s, k) in shapes.iter().zip(&keep) {
        let max = s.max_displacement();
        if *k && max > 0.0 {
            for (i, d) in s.iter() {
                w[i] += d.norm() / max;
            }
        }
    }
    let fallback = |how: &str| Facing { forward: Vec3::z(), up: Vec3::y(), source: FacingSource::Found, how: how.to_owned() };
    if !w.iter().any(|&x| x > 0.0) {
        return fallback("no shape moves the face: taken as looking toward +Z with +Y up");
    }
    let label = crate::mesh::parts(neutral);
    let mut by_part: std::collections::HashMap<u32, f64> = std::collections::HashMap::new();
    for (l, x) in label.iter().zip(&w) {
        *by_part.entry(*l).or_default() += x;
    }
    let face = by_part.into_iter().max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0))).map_or(0, |(l, _)| l);
    let p = &neutral.positions;
    let mut sum = Vec3::zeros();
    for t in neutral.topology.triangles() {
        if label[t[0] as usize] != face {
            continue;
        }
        let weight = t.iter().map(|&v| w[v as usize]).sum::<f64>() / 3.0;
        if weight > 0.0 {
            let [a, b, c] = t.map(|i| p[i as usize]);
            sum += weight * (b - a).cross(&(c - a));
        }
    }
    // Where the moved vertices sit against the part's middle.
    let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
    let (mut centre, mut total) = (Vec3::zeros(), 0.0);
    for v in 0..n {
        if label[v] == face {
            lo = lo.inf(&p[v]);
            hi = hi.sup(&p[v]);
            centre += w[v] * p[v];
            total += w[v];
        }
    }
    let offset = centre / total.max(f64::MIN_POSITIVE) - 0.5 * (lo + hi);
    let size = (hi - lo).norm();
    let unit = if sum.norm() > 0.0 { sum.normalize() } else { Vec3::zeros() };
    let up = if unit.y.abs() > 0.8 { Vec3::z() } else { Vec3::y() };
    let across = |v: Vec3| v - v.dot(&up) * up;
    let (normals, off) = (across(sum), across(offset));
    let mut how = "found from the geometry: the side the surface the shapes move faces".to_owned();
    let forward = if normals.norm() <= 1e-12 * (1.0 + sum.norm()) {
        if off.norm() <= 1e-9 * size.max(1e-300) {
            return fallback("the shapes' surface faces no side: taken as looking toward +Z with +Y up");
        }
        how = "found from the geometry: the side of the head the shapes move".to_owned();
        off.normalize()
    } else if off.norm() > 0.1 * size && off.dot(&normals) < -0.5 * off.norm() * normals.norm() {
        how = "found from the geometry: the side of the head the shapes move (the surface is wound inside out)".to_owned();
        off.normalize()
    } else {
        normals.normalize()
    };
    let forward = snap(forward);
    Facing { forward, up, source: FacingSource::Found, how }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Topology;
    use std::sync::Arc;

    /// A bump facing `dir` on a flat sheet, and a shape moving the bump.
    fn sheet(turn: nalgebra::Rotation3<f64>) -> (Mesh, Vec<Shape>) {
        let k = 8;
        let mut p = Vec::new();
        for j in 0..=k {
            for i in 0..=k {
                let (x, y) = (i as f64 / k as f64 - 0.5, j as f64 / k as f64 - 0.5);
                p.push(turn * Vec3::new(x, y, 0.2 * (-(x * x + y * y) * 8.0).exp()));
            }
        }
        let mut tris = Vec::new();
        for j in 0..k {
            for i in 0..k {
                let a = (j * (k + 1) + i) as u32;
                let (b, c, d) = (a + 1, a + k as u32 + 2, a + k as u32 + 1);
                tris.extend([[a, b, c], [a, c, d]]);
            }
        }
        let t = Arc::new(Topology::from_triangles("s", p.len(), &tris).unwrap());
        let mesh = Mesh::new("s", p.clone(), t).unwrap();
        let target: Vec<Vec3> = p.iter().map(|q| q + turn * Vec3::new(0.0, 0.05, 0.0) * (1.0 - (turn.inverse() * q).norm())).collect();
        (mesh, vec![Shape::from_target("smile", &p, &target, 1e-9)])
    }

    #[test]
    fn a_face_turned_in_its_file_is_found_facing_where_it_was_turned() {
        for (yaw, want) in [(0.0, Vec3::z()), (180.0, -Vec3::z()), (90.0, Vec3::x()), (-90.0, -Vec3::x())] {
            let turn = nalgebra::Rotation3::from_axis_angle(&Vec3::y_axis(), f64::to_radians(yaw));
            let (mesh, shapes) = sheet(turn);
            let f = find(&mesh, &shapes);
            assert!((f.forward - want).norm() < 1e-9, "turned {yaw}: found {:?}", f.forward);
            assert_eq!(f.up, Vec3::y());
            // The character's left stays its left: +X turned with the face.
            assert!((f.left() - turn * Vec3::x()).norm() < 1e-9, "turned {yaw}: left {:?}", f.left());
            let r = f.to_face_frame();
            assert!((r * f.forward - Vec3::z()).norm() < 1e-12 && (r * f.left() - Vec3::x()).norm() < 1e-12);
        }
        // A Z-up file whose face looks along -Y (Blender's front).
        let turn = nalgebra::Rotation3::from_axis_angle(&Vec3::x_axis(), f64::to_radians(90.0));
        let (mesh, shapes) = sheet(turn);
        let f = find(&mesh, &shapes);
        assert!((f.forward + Vec3::y()).norm() < 1e-9 && f.up == Vec3::z(), "{f:?}");
        assert!((f.left() - Vec3::x()).norm() < 1e-9);
    }
}
