//! Times the software renderer on a rig: `cargo run --release -p
//! sketchface_render --example render_time -- RIG_OBJ [WIDTH] [SUPERSAMPLE]`
//! (the neutral `.obj`; the camera frames it from the front).

use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: render_time NEUTRAL.obj [WIDTH] [SUPERSAMPLE]");
        return;
    };
    let width: u32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(512);
    let ss: u32 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(2);
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{path}: {e}");
            return;
        }
    };
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for line in text.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f64> = it.take(3).filter_map(|x| x.parse().ok()).collect();
                if c.len() == 3 {
                    positions.push(sketchface_core::Vec3::new(c[0], c[1], c[2]));
                }
            }
            Some("f") => {
                let idx: Vec<u32> = it.filter_map(|x| x.split('/').next()?.parse::<u32>().ok()).map(|i| i - 1).collect();
                for k in 1..idx.len().saturating_sub(1) {
                    triangles.push([idx[0], idx[k], idx[k + 1]]);
                }
            }
            _ => {}
        }
    }
    let Some(&first) = positions.first() else {
        eprintln!("{path}: no vertices");
        return;
    };
    let (mut lo, mut hi) = (first, first);
    for p in &positions {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let cam = sketchface_core::Camera::front_framing(lo, hi, width, width);
    let style = sketchface_render::Style { supersample: ss, ..Default::default() };
    let _ = sketchface_render::render(&cam, &positions, &triangles, None, &style);
    let t = Instant::now();
    let n = 10;
    for _ in 0..n {
        let _ = sketchface_render::render(&cam, &positions, &triangles, None, &style);
    }
    println!(
        "{} vertices, {} triangles, {width}x{width} x{ss}: {:.1} ms per render",
        positions.len(),
        triangles.len(),
        t.elapsed().as_secs_f64() * 1e3 / n as f64
    );
}
