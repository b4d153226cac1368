//! Monitor frame time with the ICT face shown (examples/ict-surprised),
//! headless (egui_kittest, no GPU painting): frames that re-render the
//! viewport (the view orbits every frame; timed until the new face is on
//! screen, as it renders off the UI thread) and frames that reuse it, with
//! the face rendered in software and as triangles for the GPU (the
//! headless harness tessellates them but draws nothing).
//! `cargo bench -p sketchface_monitor --bench frame`.

use std::time::{Duration, Instant};

use egui_kittest::Harness;
use sketchface_live::{LiveOptions, Phase};
use sketchface_monitor::Monitor;

fn main() {
    let job = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/ict-surprised/job.rhai");
    let dir = tempfile::tempdir().expect("temporary folder");
    let monitor = Monitor::start(
        &sketchface::App::default(),
        vec![(job, dir.path().join("out"))],
        LiveOptions { write_outputs: false, ..Default::default() },
    )
    .expect("start");
    let mut h = Harness::builder().with_size([1400.0, 860.0]).build_ui_state(|ui, m: &mut Monitor| m.ui(ui), monitor);
    let end = Instant::now() + Duration::from_secs(120);
    while h.state().status()[0].phase != Phase::Ready {
        if h.state().status()[0].phase == Phase::Failed || Instant::now() > end {
            eprintln!("the ICT job did not run (ICT-FaceKit missing? set SKETCHFACE_ICT_DIR): {:?}", h.state().status()[0].error);
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
        h.step();
    }
    for _ in 0..5 {
        h.step();
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v[v.len() - 1])
    };
    // A frame, and the frames after it until the face it asked for is on
    // screen (the face renders off the UI thread): the time until the
    // change is seen.
    let step = |h: &mut Harness<'_, Monitor>| {
        let t = Instant::now();
        h.step();
        while !h.state().face_is_current() {
            std::thread::sleep(Duration::from_micros(200));
            h.step();
        }
        t.elapsed().as_secs_f64() * 1e3
    };
    for gpu in [false, true] {
        h.state_mut().gpu = gpu;
        let idle: Vec<f64> = (0..60).map(|_| step(&mut h)).collect();
        // A full-resolution re-render each frame (the view turned by a step
        // each frame without dragging: as after a release, or a scroll zoom).
        let mut full = Vec::new();
        let mut full_render = Vec::new();
        for _ in 0..20 {
            h.state_mut().orbit.yaw += 0.02;
            full.push(step(&mut h));
            full_render.push(h.state().frame_times().1);
        }
        // Dragging the view with the mouse (half-resolution renders).
        let rect = h.state().viewport_rect().expect("the viewport is shown");
        let mut p = rect.center();
        h.hover_at(p);
        h.step();
        h.drag_at(p);
        h.step();
        let mut drag = Vec::new();
        let mut drag_render = Vec::new();
        for _ in 0..30 {
            p.x += 4.0;
            h.hover_at(p);
            drag.push(step(&mut h));
            drag_render.push(h.state().frame_times().1);
        }
        h.drop_at(p);
        h.step();
        let ((idle, idle_max), (full, full_max), (drag, drag_max)) = (median(idle), median(full), median(drag));
        let (full_render, drag_render) = (median(full_render).0, median(drag_render).0);
        println!(
            "ICT face, 1400x860 window, {}: idle frame median {idle:.2} ms (max {idle_max:.2}); \
             frame with a full-resolution re-render median {full:.1} ms (max {full_max:.1}; render {full_render:.1} ms); \
             frame while dragging the view median {drag:.1} ms (max {drag_max:.1}; view render {drag_render:.1} ms)",
            if gpu { "face as GPU triangles (render = building the mesh)" } else { "software-rendered face" }
        );
    }
}
