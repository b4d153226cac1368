//! The viewport: the face from an orbiting camera, as triangles egui's
//! painter draws on the GPU (back to front, lit per vertex), or rendered
//! in software (the same rasteriser as report.png) into an egui texture.

use sketchface_core::{Camera, Projection, Vec2, Vec3};

/// Which mesh the viewport shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Shown {
    Neutral,
    F1,
    Final,
}

impl Shown {
    pub const ALL: [Shown; 3] = [Shown::Neutral, Shown::F1, Shown::Final];

    /// The vertex positions of this mesh in a run's outcome.
    pub fn positions(self, o: &sketchface_live::Outcome) -> &[Vec3] {
        match self {
            Shown::Neutral => &o.job.rig.neutral.positions,
            Shown::F1 => &o.result.f1_positions,
            Shown::Final => &o.result.positions,
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Shown::Neutral => "Neutral",
            Shown::F1 => "F1 only",
            Shown::Final => "Final",
        }
    }
}

/// An orbit around the job camera's target: yaw and pitch in radians,
/// zoom as a factor (> 1 comes closer). All zero/one: the job's camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orbit {
    pub yaw: f64,
    pub pitch: f64,
    pub zoom: f64,
}

impl Default for Orbit {
    fn default() -> Self {
        Self { yaw: 0.0, pitch: 0.0, zoom: 1.0 }
    }
}

impl Orbit {
    /// Whether this is the job's own camera (strokes are drawn in it).
    pub fn is_home(&self) -> bool {
        *self == Self::default()
    }

    /// Turns by a mouse drag of `dx, dy` points.
    pub fn drag(&mut self, dx: f64, dy: f64) {
        self.yaw -= dx * 0.01;
        self.pitch = (self.pitch + dy * 0.01).clamp(-1.4, 1.4);
    }

    /// Zooms by a scroll of `dy` points.
    pub fn scroll(&mut self, dy: f64) {
        self.zoom = (self.zoom * (dy * 0.002).exp()).clamp(0.25, 8.0);
    }

    /// The job camera moved along this orbit, with the image `width` x
    /// `height` (same aspect: pixels scale by `width / camera.width`).
    pub fn camera(&self, job: &Camera, width: u32, height: u32) -> Camera {
        let offset = job.eye - job.target;
        let up = job.up.normalize();
        let right = offset.cross(&up).normalize();
        let yaw = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(up), self.yaw);
        let pitch = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(right), self.pitch);
        let turned = yaw * pitch * offset;
        let (eye, projection) = match job.projection {
            Projection::Perspective { .. } => (job.target + turned / self.zoom, job.projection),
            Projection::Orthographic { height } => (job.target + turned, Projection::Orthographic { height: height / self.zoom }),
        };
        let up = (pitch * up).normalize();
        Camera { eye, target: job.target, up, projection, width, height }
    }
}

/// A rendered frame: RGBA pixels and the camera that made them.
pub struct Frame {
    pub image: egui::ColorImage,
    pub camera: Camera,
}

/// Renders `positions` (with `triangles`, `colors`) seen along `orbit`
/// at `width` x `height` pixels.
pub fn render(
    job: &Camera,
    orbit: &Orbit,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    colors: Option<&[[f32; 3]]>,
    width: u32,
    height: u32,
) -> Frame {
    let camera = orbit.camera(job, width, height);
    let style = sketchface_render::Style { supersample: 1, ..Default::default() };
    let img = sketchface_render::render(&camera, positions, triangles, colors, &style);
    let pixels = img.pixels().iter().map(|&sketchface_render::Rgb([r, g, b])| egui::Color32::from_rgb(r, g, b)).collect();
    Frame { image: egui::ColorImage::new([img.width() as usize, img.height() as usize], pixels), camera }
}

/// The face as an egui mesh in `camera`'s pixels (to be scaled and placed
/// in the viewport): its triangles back to front, lit per vertex as the
/// software renderer lights each pixel, so the GPU draws it.
pub fn face_mesh(
    camera: &Camera,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    colors: Option<&[[f32; 3]]>,
    style: &sketchface_render::Style,
) -> egui::Mesh {
    let (vertices, order) = sketchface_render::painter_triangles(camera, positions, triangles, colors, style);
    egui::Mesh {
        vertices: vertices
            .into_iter()
            .map(|(p, c)| egui::epaint::Vertex {
                pos: egui::pos2(p.x as f32, p.y as f32),
                uv: egui::epaint::WHITE_UV,
                color: egui::Color32::from_rgb(c[0], c[1], c[2]),
            })
            .collect(),
        indices: order.into_iter().flatten().collect(),
        ..Default::default()
    }
}

/// Projects a point to a screen position inside `rect`, which shows the
/// image of `camera`.
pub fn to_screen(camera: &Camera, rect: egui::Rect, p: &Vec3) -> egui::Pos2 {
    pixel_to_screen(camera, rect, &camera.project(p).0)
}

/// A pixel of `camera`'s image to the screen.
pub fn pixel_to_screen(camera: &Camera, rect: egui::Rect, px: &Vec2) -> egui::Pos2 {
    let s = rect.width() as f64 / camera.width as f64;
    egui::pos2(rect.min.x + (px.x * s) as f32, rect.min.y + (px.y * s) as f32)
}

/// A screen position inside `rect` to a pixel of `camera`'s image.
pub fn screen_to_pixel(camera: &Camera, rect: egui::Rect, pos: egui::Pos2) -> Vec2 {
    let s = camera.width as f64 / rect.width() as f64;
    Vec2::new((pos.x - rect.min.x) as f64 * s, (pos.y - rect.min.y) as f64 * s)
}

/// The vertex under the screen position `at`: among the vertices (of
/// `subset`, or all) projected within `radius` points of it, those nearest
/// the camera (within 2 % of the face's depth range of the front-most), and
/// of these the nearest to `at`. `None` when no vertex is that close.
pub fn vertex_at(
    camera: &Camera,
    rect: egui::Rect,
    positions: &[Vec3],
    subset: Option<&[u32]>,
    at: egui::Pos2,
    radius: f32,
) -> Option<u32> {
    let forward = camera.forward();
    let mut near: Vec<(u32, f32, f64)> = Vec::new();
    let mut consider = |v: u32| {
        let p = &positions[v as usize];
        let s = to_screen(camera, rect, p);
        let d = s.distance(at);
        if d <= radius {
            near.push((v, d, (p - camera.eye).dot(&forward)));
        }
    };
    match subset {
        Some(vs) => vs.iter().copied().filter(|&v| (v as usize) < positions.len()).for_each(&mut consider),
        None => (0..positions.len() as u32).for_each(&mut consider),
    }
    let front = near.iter().map(|n| n.2).fold(f64::INFINITY, f64::min);
    let (lo, hi) = sketchface_core::mesh::bounds(positions);
    let slack = 0.02 * (hi - lo).norm();
    near.into_iter().filter(|n| n.2 <= front + slack).min_by(|a, b| a.1.total_cmp(&b.1)).map(|n| n.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_home_orbit_is_the_job_camera_and_pixels_round_trip() {
        let job = Camera::look_at(
            Vec3::new(0.0, 0.0, 50.0),
            Vec3::zeros(),
            Vec3::y(),
            Projection::Perspective { fov_y_degrees: 30.0 },
            1000,
            800,
        )
        .unwrap();
        let home = Orbit::default().camera(&job, 500, 400);
        let p = Vec3::new(3.0, -2.0, 1.0);
        let (a, b) = (job.project(&p).0, home.project(&p).0);
        assert!((a * 0.5 - b).norm() < 1e-9, "{a} vs {b}");
        let rect = egui::Rect::from_min_size(egui::pos2(10.0, 20.0), egui::vec2(250.0, 200.0));
        let back = screen_to_pixel(&job, rect, pixel_to_screen(&job, rect, &a));
        assert!((back - a).norm() < 1e-3);
        // A quarter turn of yaw looks from the side; distance is kept.
        let mut o = Orbit { yaw: std::f64::consts::FRAC_PI_2, ..Default::default() };
        let side = o.camera(&job, 500, 400);
        assert!(((side.eye - side.target).norm() - 50.0).abs() < 1e-9);
        assert!(side.eye.z.abs() < 1e-9 && side.eye.x.abs() > 49.0);
        o.zoom = 2.0;
        assert!(((o.camera(&job, 500, 400).eye - job.target).norm() - 25.0).abs() < 1e-9);
    }
}
