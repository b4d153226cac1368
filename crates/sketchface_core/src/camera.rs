//! Cameras: look-at views with perspective or orthographic projection.
//!
//! Pixel convention: the origin is the top-left corner of the image, x grows
//! to the right, y grows **down**; pixel `(i, j)` covers `[i, i+1) x [j, j+1)`,
//! so its centre is `(i + 0.5, j + 0.5)`. This is the convention of SVG and of
//! every paint program, so strokes drawn over a render line up.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::{Vec2, Vec3};

/// How the view volume maps to the image.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Projection {
    /// Pinhole camera with a vertical field of view in degrees.
    Perspective { fov_y_degrees: f64 },
    /// Parallel projection; `height` is the world-space height the image covers.
    Orthographic { height: f64 },
}

/// A ray `origin + t * direction`, `direction` of unit length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    pub direction: Vec3,
}

impl Ray {
    /// The point at parameter `t`.
    pub fn at(&self, t: f64) -> Vec3 {
        self.origin + t * self.direction
    }
}

/// A look-at camera and its image size in pixels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    pub eye: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    pub projection: Projection,
    pub width: u32,
    pub height: u32,
}

/// Orthonormal view frame: right, true up, forward (towards the target).
#[derive(Clone, Copy, Debug)]
struct Frame {
    right: Vec3,
    up: Vec3,
    forward: Vec3,
}

/// A camera's projection with its frame and focal length worked out:
/// [`Camera::projector`].
#[derive(Clone, Copy, Debug)]
pub struct Projector {
    frame: Frame,
    eye: Vec3,
    focal: f64,
    centre: (f64, f64),
    perspective: bool,
}

impl Projector {
    /// As [`Camera::to_view`].
    #[inline]
    pub fn to_view(&self, p: &Vec3) -> Vec3 {
        let fr = &self.frame;
        let d = p - self.eye;
        Vec3::new(d.dot(&fr.right), d.dot(&fr.up), d.dot(&fr.forward))
    }

    /// As [`Camera::project`].
    #[inline]
    pub fn project(&self, p: &Vec3) -> (Vec2, f64) {
        let v = self.to_view(p);
        let f = self.focal;
        let (cx, cy) = self.centre;
        if self.perspective {
            (Vec2::new(cx + f * v.x / v.z, cy - f * v.y / v.z), v.z)
        } else {
            (Vec2::new(cx + f * v.x, cy - f * v.y), v.z)
        }
    }
}

impl Camera {
    /// A validated look-at camera.
    ///
    /// # Errors
    /// [`Error::Invalid`] when the image is empty, `eye == target`, `up` is
    /// parallel to the view direction, a value is not finite, or the
    /// projection's parameter is out of range.
    pub fn look_at(eye: Vec3, target: Vec3, up: Vec3, projection: Projection, width: u32, height: u32) -> Result<Self> {
        let cam = Self { eye, target, up, projection, width, height };
        cam.validate()?;
        Ok(cam)
    }

    /// The camera of `../shared/docs/data.md` that frames the ICT face:
    /// perspective, eye (0, -2, 70), target (0, -2, 0), up +y, 25 degrees,
    /// 1024 x 1024 pixels.
    pub fn ict_framing() -> Self {
        Self {
            eye: Vec3::new(0.0, -2.0, 70.0),
            target: Vec3::new(0.0, -2.0, 0.0),
            up: Vec3::y(),
            projection: Projection::Perspective { fov_y_degrees: 25.0 },
            width: 1024,
            height: 1024,
        }
    }

    /// A front view (looking toward -z, y up) that frames an axis-aligned box
    /// with a 25 degree perspective camera and a 10 % margin.
    pub fn front_framing(min: Vec3, max: Vec3, width: u32, height: u32) -> Self {
        let centre = 0.5 * (min + max);
        let half = 0.5 * (max - min);
        let aspect = width.max(1) as f64 / height.max(1) as f64;
        let fov = 25.0f64;
        let tan = (0.5 * fov).to_radians().tan();
        let extent = half.y.max(half.x / aspect).max(1e-6) * 1.1;
        let distance = extent / tan + half.z.max(0.0);
        Self {
            eye: centre + Vec3::z() * distance,
            target: centre,
            up: Vec3::y(),
            projection: Projection::Perspective { fov_y_degrees: fov },
            width,
            height,
        }
    }

    /// [`Camera::front_framing`] of `points` for a face that looks the way
    /// `facing` says: the camera in front of it, its up the face's up.
    pub fn facing_framing(points: &[Vec3], facing: &crate::facing::Facing, width: u32, height: u32) -> Self {
        let r = facing.to_face_frame();
        let turned: Vec<Vec3> = points.iter().map(|p| r * p).collect();
        let (lo, hi) = crate::mesh::bounds(&turned);
        let mut cam = Self::front_framing(lo, hi, width, height);
        let back = r.transpose();
        (cam.eye, cam.target, cam.up) = (back * cam.eye, back * cam.target, back * cam.up);
        cam
    }

    /// Checks the camera (see [`Camera::look_at`]).
    ///
    /// # Errors
    /// As [`Camera::look_at`].
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String, fix: &str| Err(Error::invalid("camera", m, fix));
        if self.width == 0 || self.height == 0 {
            return bad(format!("image size {} x {} is empty", self.width, self.height), "give a positive width and height in pixels");
        }
        if !(self.eye.iter().chain(self.target.iter()).chain(self.up.iter()).all(|c| c.is_finite())) {
            return bad("eye, target or up is not finite".into(), "use finite coordinates");
        }
        let f = self.target - self.eye;
        if f.norm() == 0.0 {
            return bad("eye and target are the same point".into(), "put the eye away from the target");
        }
        if f.normalize().cross(&self.up).norm() < 1e-9 {
            return bad("up is parallel to the view direction".into(), "choose an up vector across the view, e.g. (0, 1, 0)");
        }
        match self.projection {
            Projection::Perspective { fov_y_degrees } if !(fov_y_degrees > 0.0 && fov_y_degrees < 180.0) => {
                bad(format!("field of view {fov_y_degrees} degrees"), "use a vertical field of view between 0 and 180 degrees")
            }
            Projection::Orthographic { height } if !(height > 0.0 && height.is_finite()) => {
                bad(format!("orthographic height {height}"), "use a positive world-space height")
            }
            _ => Ok(()),
        }
    }

    fn frame(&self) -> Frame {
        let forward = (self.target - self.eye).normalize();
        let right = forward.cross(&self.up).normalize();
        let up = right.cross(&forward);
        Frame { right, up, forward }
    }

    /// Pixels per unit of the image plane at unit distance (perspective) or
    /// per world unit (orthographic).
    fn focal(&self) -> f64 {
        let h = self.height as f64;
        match self.projection {
            Projection::Perspective { fov_y_degrees } => 0.5 * h / (0.5 * fov_y_degrees.to_radians()).tan(),
            Projection::Orthographic { height } => h / height,
        }
    }

    /// View-space coordinates `(x right, y up, depth along the view)`.
    pub fn to_view(&self, p: &Vec3) -> Vec3 {
        self.projector().to_view(p)
    }

    /// Projects a world point to pixels; also returns its depth along the
    /// view direction (negative behind a perspective camera, where the pixel
    /// is meaningless).
    pub fn project(&self, p: &Vec3) -> (Vec2, f64) {
        self.projector().project(p)
    }

    /// [`Camera::project`] for many points: the camera's frame and focal
    /// length are worked out once, not per point (the same results, bit
    /// for bit).
    pub fn projector(&self) -> Projector {
        Projector {
            frame: self.frame(),
            eye: self.eye,
            focal: self.focal(),
            centre: (0.5 * self.width as f64, 0.5 * self.height as f64),
            perspective: matches!(self.projection, Projection::Perspective { .. }),
        }
    }

    /// The world point at `pixel` and view `depth` (inverse of
    /// [`Camera::project`]).
    pub fn unproject(&self, pixel: &Vec2, depth: f64) -> Vec3 {
        let fr = self.frame();
        let f = self.focal();
        let (cx, cy) = (0.5 * self.width as f64, 0.5 * self.height as f64);
        let (sx, sy) = ((pixel.x - cx) / f, (cy - pixel.y) / f);
        match self.projection {
            Projection::Perspective { .. } => self.eye + depth * (fr.forward + sx * fr.right + sy * fr.up),
            Projection::Orthographic { .. } => self.eye + sx * fr.right + sy * fr.up + depth * fr.forward,
        }
    }

    /// The ray through a pixel position, from the eye (perspective) or the
    /// image plane through the eye (orthographic).
    pub fn ray(&self, pixel: &Vec2) -> Ray {
        let fr = self.frame();
        match self.projection {
            Projection::Perspective { .. } => {
                let p = self.unproject(pixel, 1.0);
                Ray { origin: self.eye, direction: (p - self.eye).normalize() }
            }
            Projection::Orthographic { .. } => Ray { origin: self.unproject(pixel, 0.0), direction: fr.forward },
        }
    }

    /// The view direction (unit).
    pub fn forward(&self) -> Vec3 {
        self.frame().forward
    }
}

/// The image as a plane in the rig's length units: a pixel maps to
/// `((x - cx) c, (cy - y) c, 0)` with `c` the length one pixel spans at a
/// reference depth (the face's). The correspondence search runs here when
/// F1 decides depth (`DepthMode::Rays`): distances and bends are the
/// drawing's, and no target carries a depth the lifting guessed.
#[derive(Clone, Debug, PartialEq)]
pub struct ScreenPlane {
    camera: Camera,
    /// Length per pixel at the reference depth.
    c: f64,
    depth: f64,
}

impl ScreenPlane {
    /// The plane of `camera` at view depth `depth` (perspective; any
    /// positive value for orthographic cameras, where it does not matter).
    pub fn new(camera: &Camera, depth: f64) -> Self {
        let f = camera.focal();
        let c = match camera.projection {
            Projection::Perspective { .. } => depth / f,
            Projection::Orthographic { .. } => 1.0 / f,
        };
        Self { camera: camera.clone(), c, depth }
    }

    /// Length per pixel at the reference depth.
    pub fn length_per_pixel(&self) -> f64 {
        self.c
    }

    /// A pixel as a point of the plane.
    pub fn point(&self, pixel: &Vec2) -> Vec3 {
        let (cx, cy) = (0.5 * self.camera.width as f64, 0.5 * self.camera.height as f64);
        Vec3::new((pixel.x - cx) * self.c, (cy - pixel.y) * self.c, 0.0)
    }

    /// The pixel of a point of the plane (inverse of [`ScreenPlane::point`]).
    pub fn pixel(&self, p: &Vec3) -> Vec2 {
        let (cx, cy) = (0.5 * self.camera.width as f64, 0.5 * self.camera.height as f64);
        Vec2::new(cx + p.x / self.c, cy - p.y / self.c)
    }

    /// Where a world point appears on the plane.
    pub fn of_world(&self, p: &Vec3) -> Vec3 {
        self.point(&self.camera.project(p).0)
    }

    /// The projection linearised at world point `at`: `(A, a)` with
    /// `A x + a` the plane point of `x` to first order (third row zero).
    pub fn linearised(&self, at: &Vec3) -> (nalgebra::Matrix3<f64>, Vec3) {
        let fr = self.camera.frame();
        let rot = nalgebra::Matrix3::from_rows(&[fr.right.transpose(), fr.up.transpose(), fr.forward.transpose()]);
        let v = self.camera.to_view(at);
        let f = self.camera.focal();
        // d(plane)/d(view): perspective `c f (x/z, y/z)`, orthographic `c f (x, y)`.
        let k = self.c * f;
        let dv = match self.camera.projection {
            Projection::Perspective { .. } => {
                nalgebra::Matrix3::new(k / v.z, 0.0, -k * v.x / (v.z * v.z), 0.0, k / v.z, -k * v.y / (v.z * v.z), 0.0, 0.0, 0.0)
            }
            Projection::Orthographic { .. } => nalgebra::Matrix3::new(k, 0.0, 0.0, 0.0, k, 0.0, 0.0, 0.0, 0.0),
        };
        let a = dv * rot;
        (a, self.of_world(at) - a * at)
    }

    /// The reference depth.
    pub fn depth(&self) -> f64 {
        self.depth
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_projects_to_the_image_centre_and_up_is_y_down() {
        let cam = Camera::ict_framing();
        let (px, depth) = cam.project(&cam.target);
        assert!((px - Vec2::new(512.0, 512.0)).norm() < 1e-9);
        assert!((depth - 70.0).abs() < 1e-12);
        let (above, _) = cam.project(&(cam.target + Vec3::y()));
        assert!(above.y < 512.0, "world up must be image up (smaller y)");
        let (right, _) = cam.project(&(cam.target + Vec3::x()));
        assert!(right.x > 512.0);
        // Half the field of view reaches the top edge.
        let top = cam.target + Vec3::y() * 70.0 * (12.5f64).to_radians().tan();
        assert!((cam.project(&top).0.y).abs() < 1e-9);
    }

    #[test]
    fn unproject_and_ray_invert_project() {
        for proj in [Projection::Perspective { fov_y_degrees: 40.0 }, Projection::Orthographic { height: 30.0 }] {
            let cam = Camera::look_at(Vec3::new(3.0, 4.0, 50.0), Vec3::new(0.0, 1.0, 0.0), Vec3::y(), proj, 800, 600).unwrap();
            let p = Vec3::new(2.5, -3.0, 4.0);
            let (px, d) = cam.project(&p);
            assert!((cam.unproject(&px, d) - p).norm() < 1e-9);
            let ray = cam.ray(&px);
            let t = (p - ray.origin).dot(&ray.direction);
            assert!((ray.at(t) - p).norm() < 1e-9, "{proj:?}");
        }
    }

    #[test]
    fn the_screen_plane_is_the_image_scaled_and_its_linearisation_is_exact_to_first_order() {
        for proj in [Projection::Perspective { fov_y_degrees: 25.0 }, Projection::Orthographic { height: 30.0 }] {
            let cam = Camera::look_at(Vec3::new(3.0, 4.0, 50.0), Vec3::new(0.0, 1.0, 0.0), Vec3::y(), proj, 800, 600).unwrap();
            let plane = ScreenPlane::new(&cam, 48.0);
            let px = Vec2::new(123.5, 456.25);
            assert!((plane.pixel(&plane.point(&px)) - px).norm() < 1e-9);
            // One pixel spans `c` on the plane.
            assert!(((plane.point(&(px + Vec2::x())) - plane.point(&px)).norm() - plane.length_per_pixel()).abs() < 1e-12);
            let at = Vec3::new(2.5, -3.0, 4.0);
            let (a, b) = plane.linearised(&at);
            assert!((a * at + b - plane.of_world(&at)).norm() < 1e-9);
            let step = Vec3::new(1e-4, -2e-4, 3e-4);
            let exact = plane.of_world(&(at + step));
            assert!((a * (at + step) + b - exact).norm() < 1e-7, "{proj:?}");
            assert_eq!(a.row(2).norm(), 0.0);
        }
    }

    #[test]
    fn degenerate_cameras_are_rejected() {
        let p = Projection::Perspective { fov_y_degrees: 25.0 };
        assert!(Camera::look_at(Vec3::zeros(), Vec3::zeros(), Vec3::y(), p, 10, 10).is_err());
        assert!(Camera::look_at(Vec3::zeros(), Vec3::y(), Vec3::y(), p, 10, 10).is_err());
        assert!(Camera::look_at(Vec3::z(), Vec3::zeros(), Vec3::y(), p, 0, 10).is_err());
        let bad = Projection::Perspective { fov_y_degrees: 180.0 };
        assert!(Camera::look_at(Vec3::z(), Vec3::zeros(), Vec3::y(), bad, 10, 10).is_err());
    }
}
