//! `report.png`: neutral, F1 only and the final result side by side, with
//! the strokes (orange) and the landmark chains (cyan) drawn over each,
//! each panel labelled, the F1 and final panels with every region's
//! paper's error (the sum of squared pixel distances of its landmarks to
//! their stroke points), and, when the job knows the expression the
//! strokes were drawn from (`truth.json`), each mesh's face error; the
//! triangles F2 folded against F1 are outlined in red on the final panel.

use sketchface_core::{Vec2, Vec3};
use sketchface_render::RgbImage;

use sketchface_pipeline::report::face_errors;
use sketchface_pipeline::{Job, JobResult};

const PANEL: u32 = 512;

/// The last neutral render (it only depends on the rig and the camera, and
/// a watched job writes its report again after every stroke).
struct NeutralCache {
    rig: std::sync::Weak<sketchface_core::Rig>,
    camera: sketchface_core::Camera,
    image: RgbImage,
}

static NEUTRAL: std::sync::Mutex<Option<NeutralCache>> = std::sync::Mutex::new(None);

/// The job's camera at the panel's size, and the scale from the job's pixels.
fn panel_camera(job: &Job) -> (sketchface_core::Camera, f64) {
    let mut cam = job.camera.clone();
    let scale = PANEL as f64 / cam.height.max(1) as f64;
    cam.width = ((cam.width as f64) * scale).round().max(1.0) as u32;
    cam.height = PANEL;
    (cam, scale)
}

fn panel(job: &Job, positions: &[Vec3], neutral: bool) -> RgbImage {
    let (cam, scale) = panel_camera(job);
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
        out.replace(p, (k as u32 * (w + 4)) as i64, 0);
    }
    // The folds F2 made against F1, in red on the final panel.
    let (fold_cam, _) = panel_camera(job);
    let x0 = 2.0 * f64::from(w + 4);
    let tris = job.rig.neutral.topology.triangles();
    for &t in &result.distortion.folded {
        let Some(tri) = tris.get(t as usize) else { continue };
        let q: Vec<Vec2> = tri.iter().map(|&v| fold_cam.project(&result.positions[v as usize]).0 + Vec2::new(x0, 0.0)).collect();
        sketchface_render::draw_polyline(&mut out, &q, true, 1.5, [255, 30, 30]);
        sketchface_render::draw_disc(&mut out, (q[0] + q[1] + q[2]) / 3.0, 2.5, [255, 30, 30]);
    }
    let errors = face_errors(job, result);
    let unit = job.rig.unit;
    for (k, title) in ["neutral", "F1 only (blendshapes)", "final (F1 + F2)"].into_iter().enumerate() {
        let x = (k as u32 * (w + 4)) as f64 + 6.0;
        let mut text = title.to_owned();
        if let Some(e) = errors {
            text += &format!("\nface error {:.3} {unit}", e[k]);
        }
        sketchface_render::draw_text(&mut out, Vec2::new(x, 6.0), &text, 15.0, [255, 255, 255]);
        if k > 0 {
            let lines: Vec<String> = result
                .regions
                .iter()
                .map(|r| format!("{:7} {:>10.2} px²", r.name, if k == 1 { r.f1.landmark_sq_px } else { r.result.landmark_sq_px }))
                .collect();
            let mut lines = lines;
            if k == 2 && result.distortion.flipped_triangles > 0 {
                lines.push(format!("{} folded (red)", result.distortion.flipped_triangles));
            }
            let h = 16.0 * lines.len() as f64 + 8.0;
            sketchface_render::draw_text(&mut out, Vec2::new(x, PANEL as f64 - h - 4.0), &lines.join("\n"), 13.0, [235, 235, 235]);
        }
    }
    out
}
