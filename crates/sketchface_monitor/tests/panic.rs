//! A panic inside a job's run shows in the monitor as that job's error,
//! naming the stage and the job, and the monitor goes on: once the fault is
//! gone the next save runs clean. (Its own test binary: the failpoint is
//! process-wide.)

use std::path::Path;
use std::time::{Duration, Instant};

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use sketchface_live::{LiveOptions, Phase};
use sketchface_monitor::Monitor;

#[test]
fn a_panicking_run_is_the_jobs_error_and_the_monitor_goes_on() {
    sketchface_core::panic_report::set_failpoint(Some("F1"));
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/builtin-surprise");
    for f in ["job.rhai", "strokes.svg"] {
        std::fs::copy(src.join(f), dir.path().join(f)).unwrap();
    }
    let monitor =
        Monitor::start(&sketchface::App::default(), vec![(dir.path().join("job.rhai"), dir.path().join("out"))], LiveOptions::default())
            .unwrap();
    let mut h = Harness::builder().with_size([1400.0, 900.0]).build_ui_state(|ui, m: &mut Monitor| m.ui(ui), monitor);
    let end = Instant::now() + Duration::from_secs(60);
    while h.state().status()[0].phase != Phase::Failed {
        assert!(Instant::now() < end, "the run did not fail");
        std::thread::sleep(Duration::from_millis(20));
        h.step();
    }
    h.step();
    let error = h.state().status()[0].error.clone().unwrap_or_default();
    assert!(error.contains("internal error") && error.contains("stage `F1`") && error.contains("job.rhai"), "{error}");
    assert!(error.contains("please report"), "{error}");
    h.get_by_label_contains("internal error");
    // The monitor still runs the job when its file changes: with the
    // failpoint still there it fails again...
    let failures = h.state().status()[0].failures;
    let strokes = dir.path().join("strokes.svg");
    let svg = std::fs::read_to_string(&strokes).unwrap();
    std::fs::write(&strokes, svg.replace("id=\"mouth\"", "id=\"mouth\" class=\"again\"")).unwrap();
    let end = Instant::now() + Duration::from_secs(60);
    while h.state().status()[0].failures == failures {
        assert!(Instant::now() < end, "no run after the panic (failures {failures})");
        std::thread::sleep(Duration::from_millis(20));
        h.step();
    }
    // ...and with it cleared, the next save runs clean: the job is ready,
    // its error gone, its outputs written, the landmarks on the strokes.
    sketchface_core::panic_report::set_failpoint(None);
    std::fs::write(&strokes, svg.replace("id=\"mouth\"", "id=\"mouth\" class=\"clean\"")).unwrap();
    let end = Instant::now() + Duration::from_secs(60);
    while h.state().status()[0].phase != Phase::Ready {
        assert!(Instant::now() < end, "no clean run after the failpoint was cleared: {:?}", h.state().status()[0].error);
        std::thread::sleep(Duration::from_millis(20));
        h.step();
    }
    h.step();
    let s = &h.state().status()[0];
    assert_eq!(s.error, None);
    assert_eq!(s.failures, failures + 1);
    let o = s.last.as_ref().unwrap();
    assert!(o.result.regions.iter().all(|r| r.result.landmark_sq_px < 1e-3));
    assert!(dir.path().join("out/weights.json").is_file());
    assert!(h.query_by_label_contains("internal error").is_none());
}
