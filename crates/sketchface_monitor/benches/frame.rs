//! Monitor frame time with the ICT face shown (examples/ict-surprised),
//! headless (egui_kittest, no GPU painting): frames that re-render the
//! viewport (the view orbits every frame) and frames that reuse it.
//! `cargo bench -p sketchface_monitor --bench frame`.

use std::time::{Duration, Instant};

use egui_kittest::Harness;
use sketchface_live::{LiveOptions, Phase};
use sketchface_monitor::Monitor;

fn main() {
    let job = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/ict-surprised/job.rhai");
    let dir = tempfile::tempdir().expect("temporary folder");
    let monitor =
        Monitor::start(vec![(job, dir.path().join("out"))], LiveOptions { write_outputs: false, ..Default::default() }).expect("start");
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
    let time = |h: &mut Harness<'_, Monitor>, n: usize, orbit: bool| {
        let mut v = Vec::new();
        for _ in 0..n {
            if orbit {
                h.state_mut().orbit.yaw += 0.02;
            }
            let t = Instant::now();
            h.step();
            v.push(t.elapsed().as_secs_f64() * 1e3);
        }
        v.sort_by(f64::total_cmp);
        (v[v.len() / 2], v[v.len() - 1])
    };
    let (idle, idle_max) = time(&mut h, 60, false);
    let (orbit, orbit_max) = time(&mut h, 30, true);
    let (_, render) = h.state().frame_times();
    println!(
        "ICT face, 1400x860 window: idle frame median {idle:.2} ms (max {idle_max:.2}); orbiting frame (viewport re-rendered) median {orbit:.1} ms (max {orbit_max:.1}), of which the software render {render:.1} ms"
    );
}
