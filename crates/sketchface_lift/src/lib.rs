//! Lifting strokes onto the face (method step 1).
//!
//! A ray from the camera through each stroke pixel is cast against a chosen
//! part of the mesh (on ICT the face skin, not the teeth or lashes) with a
//! bounding volume hierarchy (the `bvh` crate); the nearest hit is the
//! lifted point. Where a ray misses, the point goes on the plane that
//! faces the camera through the region's current landmarks. Each lifted
//! point records whether it hit.
//!
//! Depth is the largest error source of the method. Measured on ICT with
//! the true 2D correspondence of known expressions (`tests/ict_lift.rs`,
//! BENCHMARKS.md): F1 recovers the face to 0.015 cm mean error from the true
//! 3D targets, 0.174 cm from targets lifted onto the neutral (the paper),
//! 0.178 cm after re-lifting three times onto the F1 result, and 0.027 cm
//! when each landmark is held to its camera ray
//! (`sketchface_deform_dmb::Dmb::with_rays`), so the solver decides depth.
//! [`DepthMode::Rays`] is therefore the default; lifting still gives the
//! stroke's 3D shape for the correspondence search.

/// How the depth of a landmark's target is decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DepthMode {
    /// Each landmark is held to its camera ray; F1 decides depth (default).
    #[default]
    Rays,
    /// The lifted point on the neutral face (the paper).
    Neutral,
    /// Lifted again onto the F1 result.
    Relift,
}

impl DepthMode {
    /// Parses `rays`, `neutral` or `relift`.
    ///
    /// # Errors
    /// [`Error::Invalid`] for other names.
    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "rays" => Ok(Self::Rays),
            "neutral" => Ok(Self::Neutral),
            "relift" => Ok(Self::Relift),
            other => Err(Error::invalid("depth", format!("unknown depth mode `{other}`"), "use `rays` (default), `neutral` or `relift`")),
        }
    }
}

use bvh::aabb::{Aabb, Bounded};
use bvh::bounding_hierarchy::BHShape;
use bvh::bvh::Bvh;
use nalgebra::Point3;
use sketchface_core::{Camera, Error, LiftedStroke, Result, Vec2, Vec3};

struct Tri {
    v: [u32; 3],
    aabb: Aabb<f64, 3>,
    node: usize,
}

impl Bounded<f64, 3> for Tri {
    fn aabb(&self) -> Aabb<f64, 3> {
        self.aabb
    }
}

impl BHShape<f64, 3> for Tri {
    fn set_bh_node_index(&mut self, i: usize) {
        self.node = i;
    }
    fn bh_node_index(&self) -> usize {
        self.node
    }
}

/// A ray hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray.
    pub distance: f64,
    pub point: Vec3,
    /// Index into the surface's triangle list.
    pub triangle: usize,
}

/// The surface strokes are lifted onto, with its BVH.
pub struct Surface {
    points: Vec<Point3<f64>>,
    tris: Vec<Tri>,
    bvh: Option<Bvh<f64, 3>>,
}

impl Surface {
    /// Builds the BVH over the triangles (#T by 3) of `positions` (#V) whose
    /// three vertices are all in `subset` (all triangles when `None`).
    ///
    /// # Errors
    /// [`Error::Invalid`] when no triangle is left.
    pub fn new(positions: &[Vec3], triangles: &[[u32; 3]], subset: Option<&[u32]>) -> Result<Self> {
        let keep: Option<Vec<bool>> = subset.map(|s| {
            let mut k = vec![false; positions.len()];
            for &v in s {
                if let Some(slot) = k.get_mut(v as usize) {
                    *slot = true;
                }
            }
            k
        });
        let points: Vec<Point3<f64>> = positions.iter().map(|p| Point3::from(*p)).collect();
        let mut tris: Vec<Tri> = triangles
            .iter()
            .filter(|t| keep.as_ref().is_none_or(|k| t.iter().all(|&v| k[v as usize])))
            .map(|t| {
                let [a, b, c] = t.map(|i| points[i as usize]);
                Tri { v: *t, aabb: Aabb::empty().grow(&a).grow(&b).grow(&c), node: 0 }
            })
            .collect();
        if tris.is_empty() {
            return Err(Error::invalid(
                "lifting surface",
                "no triangle lies inside the lifting surface",
                "choose a vertex group that covers whole triangles of the face",
            ));
        }
        let bvh = Some(Bvh::build(&mut tris));
        Ok(Self { points, tris, bvh })
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    /// The nearest front-facing hit of a ray, if any.
    pub fn cast(&self, ray: &sketchface_core::Ray) -> Option<Hit> {
        // The BVH's slab test divides by the direction: a zero component
        // (a ray in a coordinate plane, e.g. through x = 0) gives 0 * inf =
        // NaN and loses boxes. Nudge it for the traversal only; the
        // triangle test below uses the exact ray.
        let dir = ray.direction.map(|c| if c.abs() < 1e-12 { 1e-12 } else { c });
        let r = bvh::ray::Ray::new(Point3::from(ray.origin), dir);
        let bvh = self.bvh.as_ref()?;
        let mut best: Option<Hit> = None;
        for t in bvh.traverse(&r, &self.tris) {
            let [a, b, c] = t.v.map(|i| self.points[i as usize].coords);
            if let Some(d) = ray_triangle(ray, &a, &b, &c)
                && best.is_none_or(|h| d < h.distance)
            {
                let index = (t as *const Tri as usize - self.tris.as_ptr() as usize) / std::mem::size_of::<Tri>();
                best = Some(Hit { distance: d, point: ray.at(d), triangle: index });
            }
        }
        best
    }
}

/// Möller-Trumbore, both orientations, with a small tolerance on the
/// barycentric bounds so a ray through a shared vertex or edge is never lost
/// between its triangles.
fn ray_triangle(ray: &sketchface_core::Ray, a: &Vec3, b: &Vec3, c: &Vec3) -> Option<f64> {
    const EPS: f64 = 1e-9;
    let (e1, e2) = (b - a, c - a);
    let p = ray.direction.cross(&e2);
    let det = e1.dot(&p);
    if det.abs() < 1e-14 * e1.norm() * e2.norm() {
        return None;
    }
    let inv = 1.0 / det;
    let s = ray.origin - a;
    let u = s.dot(&p) * inv;
    if !(-EPS..=1.0 + EPS).contains(&u) {
        return None;
    }
    let q = s.cross(&e1);
    let v = ray.direction.dot(&q) * inv;
    if v < -EPS || u + v > 1.0 + EPS {
        return None;
    }
    let t = e2.dot(&q) * inv;
    (t > 0.0).then_some(t)
}

/// The fallback plane of a region: facing the camera, through the centroid
/// of `anchor` points (the region's current landmarks).
pub fn fallback_plane(camera: &Camera, anchor: &[Vec3]) -> (Vec3, Vec3) {
    let c = anchor.iter().sum::<Vec3>() / anchor.len().max(1) as f64;
    (c, camera.forward())
}

fn intersect_plane(ray: &sketchface_core::Ray, (origin, normal): (Vec3, Vec3)) -> Option<Vec3> {
    let d = ray.direction.dot(&normal);
    if d.abs() < 1e-12 {
        return None;
    }
    let t = (origin - ray.origin).dot(&normal) / d;
    (t > 0.0).then(|| ray.at(t))
}

/// Lifts pixels onto the surface; misses go onto `plane` (a stroke drawn
/// past the lifting surface, where a shape can move a feature: brows
/// raised above a fringe of hair, a jaw dropped below the chin, lands on
/// the plane; the caller notes it).
///
/// # Errors
/// [`Error::Invalid`] naming `region` when a ray misses the surface and
/// there is no plane, or misses the plane too (it is behind the camera).
pub fn lift(
    region: &str,
    surface: &Surface,
    camera: &Camera,
    pixels: &[Vec2],
    closed: bool,
    plane: Option<(Vec3, Vec3)>,
) -> Result<LiftedStroke> {
    let mut points = Vec::with_capacity(pixels.len());
    let mut hit = Vec::with_capacity(pixels.len());
    for (k, px) in pixels.iter().enumerate() {
        let ray = camera.ray(px);
        match surface.cast(&ray) {
            Some(h) => {
                points.push(h.point);
                hit.push(true);
            }
            None => {
                let p = plane.and_then(|pl| intersect_plane(&ray, pl)).ok_or_else(|| {
                    Error::invalid(
                        format!("stroke for region `{region}`"),
                        format!(
                            "point {k} at pixel ({:.1}, {:.1}) misses the face and has no fallback plane in front of the camera",
                            px.x, px.y
                        ),
                        "draw the stroke over the face in the reference render, with the job's camera",
                    )
                })?;
                points.push(p);
                hit.push(false);
            }
        }
    }
    Ok(LiftedStroke { pixels: pixels.to_vec(), points, hit, closed })
}

/// A region's stroke lifted as the method lifts it: the region must be in
/// view ([`check_visible`]); misses go onto the plane through its
/// `landmarks` facing the camera ([`fallback_plane`]); a stroke none of
/// whose points lies over the surface must be near the region on screen
/// (within twice the landmarks' extent: raised brows above a fringe, a jaw
/// dropped below the chin), else it is a mistake (a stroke in the image's
/// corner). Returns the lifted stroke and a note when most or all of its
/// points missed the surface.
///
/// # Errors
/// [`Error::Invalid`] naming `region` when the camera does not see it, a
/// point misses the plane too, or a stroke off the surface is far from it.
pub fn lift_region(
    region: &str,
    surface: &Surface,
    camera: &Camera,
    pixels: &[Vec2],
    closed: bool,
    landmarks: &[Vec3],
) -> Result<(LiftedStroke, Option<String>)> {
    check_visible(region, camera, landmarks)?;
    let lifted = lift(region, surface, camera, pixels, closed, Some(fallback_plane(camera, landmarks)))?;
    let misses = lifted.hit.iter().filter(|&&h| !h).count();
    if misses == lifted.hit.len() {
        let seen: Vec<Vec2> = landmarks.iter().map(|q| camera.project(q).0).collect();
        let (lo, hi) = seen.iter().fold((seen[0], seen[0]), |(lo, hi), q| (lo.inf(q), hi.sup(q)));
        let reach = 2.0 * (hi - lo).norm().max(1.0);
        let gap = pixels.iter().map(|q| (q - q.sup(&lo).inf(&hi)).norm()).fold(f64::INFINITY, f64::min);
        if gap > reach {
            return Err(Error::invalid(
                format!("stroke for region `{region}`"),
                format!(
                    "none of its {} points lies over the face, and it is {gap:.0} px from the region's landmarks on screen",
                    pixels.len()
                ),
                "draw the stroke over the face in the reference render (the job's camera and image size)",
            ));
        }
        let note = format!(
            "no point of the stroke lies over the lifting surface: its {misses} points are lifted onto the plane through the region's landmarks (facing the camera), and matched on the image"
        );
        return Ok((lifted, Some(note)));
    }
    let note = (2 * misses > lifted.hit.len()).then(|| {
        format!(
            "{misses} of {} stroke points miss the lifting surface: they are lifted onto the plane through the region's landmarks",
            lifted.hit.len()
        )
    });
    Ok((lifted, note))
}

/// Checks that the camera sees a region: its points are in front of the
/// camera and project inside the image.
///
/// # Errors
/// [`Error::Invalid`] naming the region when every point is behind the
/// camera or outside the image.
pub fn check_visible(region: &str, camera: &Camera, points: &[Vec3]) -> Result<()> {
    let (w, h) = (camera.width as f64, camera.height as f64);
    let visible = points.iter().any(|p| {
        let (px, depth) = camera.project(p);
        depth > 0.0 && (0.0..=w).contains(&px.x) && (0.0..=h).contains(&px.y)
    });
    if visible {
        Ok(())
    } else {
        Err(Error::invalid(
            format!("region `{region}`"),
            "the camera does not see it (its landmarks are behind the camera or outside the image)",
            "use the camera the reference render was made with, looking at the face",
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lifted_points_lie_on_the_surface_where_the_landmarks_project() {
        let rig = sketchface_rig_builtin::builtin_rig().unwrap();
        let cam = sketchface_rig_builtin::builtin_camera();
        let p = &rig.neutral.positions;
        let surface = Surface::new(p, rig.neutral.topology.triangles(), Some(&rig.groups["skin"])).unwrap();
        for (name, set) in &rig.landmarks {
            let truth: Vec<Vec3> = set.vertices.iter().map(|&v| p[v as usize]).collect();
            let pixels: Vec<Vec2> = truth.iter().map(|q| cam.project(q).0).collect();
            let lifted = lift(name, &surface, &cam, &pixels, set.closed, Some(fallback_plane(&cam, &truth))).unwrap();
            let hits = lifted.hit.iter().filter(|&&h| h).count();
            assert!(hits as f64 >= 0.9 * pixels.len() as f64, "{name}: {hits} of {} hit", pixels.len());
            let skin: Vec<[u32; 3]> = {
                let keep: std::collections::HashSet<u32> = rig.groups["skin"].iter().copied().collect();
                rig.neutral.topology.triangles().iter().filter(|t| t.iter().all(|v| keep.contains(v))).copied().collect()
            };
            let mut folds = 0;
            for (k, (l, t)) in lifted.points.iter().zip(&truth).enumerate() {
                if lifted.hit[k] {
                    // A vertex is on the surface, so its ray hits it, or a
                    // nearer fold of the surface: then a point on a triangle.
                    if (l - t).norm() >= 1e-6 {
                        folds += 1;
                        assert!((l - cam.eye).norm() < (t - cam.eye).norm(), "{name} {k}: {l:?} behind {t:?}");
                        assert!(sketchface_geometry::testing::on_triangles(l, p, &skin, 1e-6), "{name} {k}: {l:?} is not on the skin");
                    }
                }
                assert!((cam.project(l).0 - pixels[k]).norm() < 1e-6, "lifted points stay on their rays");
            }
            assert!(folds * 10 <= pixels.len(), "{name}: {folds} of {} landed on a nearer fold", pixels.len());
        }
    }

    #[test]
    fn misses_use_the_plane_and_fail_without_one() {
        let rig = sketchface_rig_builtin::builtin_rig().unwrap();
        let cam = sketchface_rig_builtin::builtin_camera();
        let surface = Surface::new(&rig.neutral.positions, rig.neutral.topology.triangles(), None).unwrap();
        let centre = cam.project(&rig.neutral.positions[rig.landmarks["mouth"].vertices[0] as usize]).0;
        let partly = [centre, Vec2::new(5.0, 5.0)];
        let plane = (Vec3::new(0.0, 0.0, 8.0), cam.forward());
        let l = lift("brow_l", &surface, &cam, &partly, false, Some(plane)).unwrap();
        assert!(l.hit[0] && !l.hit[1] && (l.points[1].z - 8.0).abs() < 1e-9, "a miss goes onto the plane");
        let e = lift("brow_l", &surface, &cam, &partly, false, None).unwrap_err().to_string();
        assert!(e.contains("region `brow_l`") && e.contains("misses the face"), "{e}");
        let off = [Vec2::new(5.0, 5.0), Vec2::new(20.0, 5.0)];
        // A stroke wholly off the surface lands on the plane, never refused.
        let l = lift("brow_l", &surface, &cam, &off, false, Some(plane)).unwrap();
        assert!(l.hit.iter().all(|h| !h) && l.points.iter().all(|p| (p.z - 8.0).abs() < 1e-9));
        let lm: Vec<Vec3> = rig.landmarks["eye_l"].vertices.iter().map(|&v| rig.neutral.positions[v as usize]).collect();
        assert!(check_visible("eye_l", &cam, &lm).is_ok());
        let mut behind = cam.clone();
        behind.eye = Vec3::new(0.0, 0.0, -60.0);
        behind.target = Vec3::new(0.0, 0.0, -120.0);
        assert!(check_visible("eye_l", &behind, &lm).unwrap_err().to_string().contains("does not see it"));
        assert!(Surface::new(&rig.neutral.positions, rig.neutral.topology.triangles(), Some(&[0, 1])).is_err());
    }
}
