//! `report.png`: neutral, F1 only and the final result side by side, with
//! the strokes (orange) and the landmark chains (cyan) drawn over each.

use image::RgbImage;
use sketchface_core::{Vec2, Vec3};

use crate::{Job, JobResult};

const PANEL: u32 = 512;

/// The last neutral render (it only depends on the rig and the camera, and
/// a watched job writes its report again after every stroke).
struct NeutralCache {
    rig: std::sync::Weak<sketchface_core::Rig>,
    camera: sketchface_core::Camera,
    image: RgbImage,
}

static NEUTRAL: std::sync::Mutex<Option<NeutralCache>> = std::sync::Mutex::new(None);

fn panel(job: &Job, positions: &[Vec3], neutral: bool) -> RgbImage {
    let mut cam = job.camera.clone();
    let scale = PANEL as f64 / cam.height.max(1) as f64;
    cam.width = ((cam.width as f64) * scale).round().max(1.0) as u32;
    cam.height = PANEL;
    let cached = neutral
        .then(|| {
            NEUTRAL.lock().ok().and_then(|c| {
                c.as_ref()
                    .filter(|c| c.camera == cam && c.rig.upgrade().is_some_and(|r| std::sync::Arc::ptr_eq(&r, &job.rig)))
                    .map(|c| c.image.clone())
            })
        })
        .flatten();
    let mut img = match cached {
        Some(img) => img,
        None => {
            let style = sketchface_render::Style::default();
            let colors = sketchface_render::rig_colors(&job.rig, &style);
            let img = sketchface_render::render(&cam, positions, job.rig.neutral.topology.triangles(), colors.as_deref(), &style);
            if neutral && let Ok(mut c) = NEUTRAL.lock() {
                *c = Some(NeutralCache { rig: std::sync::Arc::downgrade(&job.rig), camera: cam.clone(), image: img.clone() });
            }
            img
        }
    };
    for r in &job.regions {
        let stroke: Vec<Vec2> = r.stroke.points.iter().map(|p| p * scale).collect();
        sketchface_render::draw_polyline(&mut img, &stroke, r.stroke.closed, 2.5, [255, 140, 30]);
        let chain: Vec<Vec2> = r.chain.vertices.iter().map(|&v| cam.project(&positions[v as usize]).0).collect();
        sketchface_render::draw_polyline(&mut img, &chain, r.chain.closed, 1.5, [40, 200, 255]);
        for p in &chain {
            sketchface_render::draw_disc(&mut img, *p, 1.8, [40, 200, 255]);
        }
    }
    img
}

/// The three panels side by side.
pub fn render(job: &Job, result: &JobResult) -> RgbImage {
    // The three renders are independent: one thread each.
    let meshes = [&job.rig.neutral.positions, &result.f1_positions, &result.positions];
    let panels: Vec<RgbImage> = std::thread::scope(|s| {
        let handles: Vec<_> = meshes.iter().enumerate().map(|(k, m)| s.spawn(move || panel(job, m, k == 0))).collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))).collect()
    });
    let w = panels[0].width();
    let mut out = RgbImage::new(3 * w + 8, PANEL);
    for (k, p) in panels.iter().enumerate() {
        image::imageops::replace(&mut out, p, (k as u32 * (w + 4)) as i64, 0);
    }
    out
}
