//! The demo job of `sketchface demo`: the built-in rig, all five regions,
//! strokes drawn from a surprised expression and then exaggerated past what
//! the blendshapes can reach (a taller mouth, higher brows), so F1 alone
//! cannot match them and F2 has work to do.

use std::sync::Arc;

use sketchface_core::{Camera, Rig, Stroke, Vec2};

use crate::{Job, RegionJob};

/// The strokes of the demo, in pixels of `camera`.
pub fn demo_strokes(rig: &Rig, camera: &Camera) -> Vec<Stroke> {
    let mut w = vec![0.0; rig.shapes.len()];
    for (name, x) in
        [("jawOpen", 0.45), ("browUp_L", 0.9), ("browUp_R", 0.9), ("eyeWide_L", 0.8), ("eyeWide_R", 0.8), ("mouthPucker", 0.25)]
    {
        if let Some(k) = rig.shape_index(name) {
            w[k] = x;
        }
    }
    let posed = rig.evaluate(&w);
    rig.landmarks
        .iter()
        .map(|(name, set)| {
            let px: Vec<Vec2> = set.vertices.iter().map(|&v| camera.project(&posed[v as usize]).0).collect();
            let c = px.iter().sum::<Vec2>() / px.len() as f64;
            let (sx, sy, dy) = match name.as_str() {
                "mouth" => (1.05, 1.3, 0.0),
                n if n.starts_with("brow") => (1.0, 1.0, -12.0),
                _ => (1.0, 1.0, 0.0),
            };
            let points: Vec<Vec2> = px.iter().map(|p| Vec2::new(c.x + sx * (p.x - c.x), c.y + sy * (p.y - c.y) + dy)).collect();
            Stroke { region: name.clone(), points: sketchface_core::sketch::resample(&points, set.closed, 64), closed: set.closed }
        })
        .collect()
}

/// The demo job (built-in rig and camera, ROI = `face`, lifting onto `skin`).
pub fn demo_job(rig: Arc<Rig>, camera: Camera) -> Job {
    let strokes = demo_strokes(&rig, &camera);
    let mut job = Job::new(Arc::clone(&rig), camera);
    job.lifting_surface = rig.groups.get("skin").cloned();
    job.roi = rig.groups.get("face").cloned();
    for s in strokes {
        if let Some(chain) = rig.landmarks.get(&s.region) {
            job.regions.push(RegionJob { name: s.region.clone(), chain: chain.clone(), stroke: s, notes: Vec::new(), partial: false });
        }
    }
    job
}

/// The strokes as an SVG over the camera's image (ids = region names), for
/// the artist to look at or edit.
pub fn strokes_svg(camera: &Camera, strokes: &[Stroke]) -> String {
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n",
        w = camera.width,
        h = camera.height
    );
    for st in strokes {
        let pts: Vec<String> = st.points.iter().map(|p| format!("{:.2},{:.2}", p.x, p.y)).collect();
        let tag = if st.closed { "polygon" } else { "polyline" };
        s += &format!("  <{tag} id=\"{}\" points=\"{}\" fill=\"none\" stroke=\"#ff8c1e\" stroke-width=\"2\"/>\n", st.region, pts.join(" "));
    }
    s + "</svg>\n"
}
