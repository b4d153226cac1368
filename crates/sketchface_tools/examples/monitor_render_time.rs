//! The software renderer's time on a job's face (default:
//! examples/ict-surprised, its neutral mesh with the rig's colours) at the
//! monitor's sizes: the viewport's width and half of it, one sample a
//! pixel, 40 renders each taking turns; prints the median and fastest.
//!
//! `cargo run --release -p sketchface_tools --example monitor_render_time [JOB.rhai] [WIDTH]`
//! (WIDTH: the full size, default 800).
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use sketchface::core::RigReadOptions;
use sketchface::core::progress::NoProgress;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let path = args.first().map(PathBuf::from).unwrap_or_else(|| root.join("examples/ict-surprised/job.rhai"));
    let full: u32 = args.get(1).map(|w| w.parse()).transpose()?.unwrap_or(800);
    let base = sketchface::App::default().registry().clone();
    let mut loaded = sketchface_script::load_job(&path, Arc::new(AtomicBool::new(false)))?;
    let mut rigs = |p: &str, n: Option<&str>| {
        let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
        sketchface::load_rig(&base, p, &opts, &NoProgress).map(Arc::new)
    };
    let job = sketchface_script::build_job(&mut loaded, &base, &mut rigs)?;
    let style = sketchface_render::Style { supersample: 1, ..Default::default() };
    let colors = sketchface_render::rig_colors(&job.rig, &style);
    let triangles = job.rig.neutral.topology.triangles();
    let positions = &job.rig.neutral.positions;
    let aspect = job.camera.width as f64 / job.camera.height.max(1) as f64;
    let sizes = [full, full / 2];
    let mut times = vec![Vec::new(); sizes.len()];
    for _ in 0..40 {
        for (k, &w) in sizes.iter().enumerate() {
            let mut cam = job.camera.clone();
            cam.width = w;
            cam.height = ((w as f64 / aspect).round() as u32).max(1);
            let t = Instant::now();
            let img = sketchface_render::render(&cam, positions, triangles, colors.as_deref(), &style);
            times[k].push(t.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(img);
        }
    }
    println!("{}: {} vertices, {} triangles", path.display(), positions.len(), triangles.len());
    for (k, &w) in sizes.iter().enumerate() {
        let t = &mut times[k];
        t.sort_by(f64::total_cmp);
        let h = ((w as f64 / aspect).round() as u32).max(1);
        println!("render {w} x {h}: median {:.1} ms, fastest {:.1} ms", t[t.len() / 2], t[0]);
    }
    Ok(())
}
