//! Renders the built-in head (neutral and every shape) to PNGs in a folder:
//! `cargo run -p sketchface_rig_builtin --example look -- OUT_DIR`.
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "look".into()));
    std::fs::create_dir_all(&out)?;
    let rig = sketchface_rig_builtin::builtin_rig()?;
    let mut cam = sketchface_rig_builtin::builtin_camera();
    cam.width = 512;
    cam.height = 512;
    let tris = rig.neutral.topology.triangles();
    let style = sketchface_render::Style::default();
    let mut shots = vec![("neutral".to_string(), rig.neutral.positions.clone())];
    for k in 0..rig.shapes.len() {
        shots.push((rig.shapes[k].name.clone(), rig.shape_positions(k)));
    }
    let colors = sketchface_render::rig_colors(&rig, &style).unwrap_or_else(|| vec![style.color; rig.vertex_count()]);
    let mut tiles = Vec::new();
    for (name, p) in shots {
        let mut img = sketchface_render::render(&cam, &p, tris, Some(&colors), &style);
        for set in rig.landmarks.values() {
            let pts: Vec<_> = set.vertices.iter().map(|&v| cam.project(&p[v as usize]).0).collect();
            sketchface_render::draw_polyline(&mut img, &pts, set.closed, 1.5, [40, 200, 255]);
        }
        sketchface_render::save_png(&img, &out.join(format!("{name}.png")))?;
        tiles.push(img.crop(128, 96, 256, 320));
        // A side view too.
        let mut side = cam.clone();
        side.eye = sketchface_core::Vec3::new(60.0, 0.0, 0.0);
        if name == "neutral" || name == "jawOpen" {
            let img = sketchface_render::render(&side, &p, tris, None, &style);
            sketchface_render::save_png(&img, &out.join(format!("{name}_side.png")))?;
        }
    }
    let cols = 4;
    let rows = tiles.len().div_ceil(cols);
    let mut sheet = sketchface_render::RgbImage::new(256 * cols as u32, 320 * rows as u32);
    for (k, t) in tiles.iter().enumerate() {
        sheet.replace(t, (k % cols) as i64 * 256, (k / cols) as i64 * 320);
    }
    sketchface_render::save_png(&sheet, &out.join("sheet.png"))?;
    Ok(())
}
