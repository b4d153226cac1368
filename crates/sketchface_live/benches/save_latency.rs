//! Latency from saving a stroke file to updated outputs, warm, for the ICT
//! five-region job (examples/ict-surprised) under `Live` (the watch loop):
//! the time from the rename that saves the file to the `Finished` event,
//! which comes after the outputs are written. Includes the file watcher's
//! delivery and the debounce (25 ms of quiet).
//! `cargo bench -p sketchface_live --bench save_latency`.

use std::path::Path;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use sketchface_live::{Live, LiveEvent, LiveOptions};

fn shift_mouth(svg: &str, dy: f64) -> String {
    svg.lines()
        .map(|line| {
            if !line.contains("id=\"mouth\"") {
                return line.to_owned();
            }
            let (head, rest) = line.split_once("points=\"").unwrap_or((line, ""));
            let Some((points, tail)) = rest.split_once('"') else { return line.to_owned() };
            let moved: Vec<String> = points
                .split_whitespace()
                .filter_map(|p| p.split_once(','))
                .map(|(x, y)| format!("{x},{:.2}", y.parse::<f64>().unwrap_or(0.0) + dy))
                .collect();
            format!("{head}points=\"{}\"{tail}", moved.join(" "))
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn main() {
    if !sketchface_script::ict_dir().join("FaceXModel").exists() && !sketchface_script::ict_dir().exists() {
        eprintln!("ICT-FaceKit not found: set SKETCHFACE_ICT_DIR");
        return;
    }
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/ict-surprised");
    let dir = tempfile::tempdir().expect("temporary folder");
    for f in ["job.rhai", "strokes.svg"] {
        std::fs::copy(src.join(f), dir.path().join(f)).expect("copy the example");
    }
    let strokes = dir.path().join("strokes.svg");
    let svg = std::fs::read_to_string(&strokes).expect("strokes");
    let (tx, rx) = mpsc::channel();
    let t_start = Instant::now();
    let _live = Live::start(
        &sketchface::App::default(),
        vec![(dir.path().join("job.rhai"), dir.path().join("out"))],
        LiveOptions::default(),
        move |e| {
            if let LiveEvent::Finished { .. } | LiveEvent::Failed { .. } = e {
                let _ = tx.send((Instant::now(), e.clone()));
            }
        },
    )
    .expect("start");
    let wait = || rx.recv_timeout(Duration::from_secs(120)).expect("no run finished");
    let (t, e) = wait();
    let LiveEvent::Finished { outcome, .. } = e else { panic!("the first run failed") };
    println!(
        "cold: first run {:.0} ms after start (reload {:.0}, run {:.0}, write {:.0} ms)",
        (t - t_start).as_secs_f64() * 1e3,
        outcome.latency.reload_ms,
        outcome.latency.run_ms,
        outcome.latency.write_ms
    );
    let mut lat = Vec::new();
    let mut parts = Vec::new();
    for k in 0..30 {
        let text = shift_mouth(&svg, if k % 2 == 0 { -1.0 } else { 0.0 });
        let tmp = dir.path().join("strokes.svg.tmp");
        std::fs::write(&tmp, text).expect("write");
        let t0 = Instant::now();
        std::fs::rename(&tmp, &strokes).expect("rename");
        let (t, e) = wait();
        let LiveEvent::Finished { outcome, .. } = e else { panic!("a warm run failed") };
        lat.push((t - t0).as_secs_f64() * 1e3);
        parts.push(outcome.latency.clone());
        std::thread::sleep(Duration::from_millis(50));
    }
    // The four data files are written before report.png.
    let mut core: Vec<f64> = lat.iter().zip(&parts).map(|(l, p)| l - p.png_ms).collect();
    core.sort_by(f64::total_cmp);
    lat.sort_by(f64::total_cmp);
    let mean = |f: &dyn Fn(&sketchface_live::Latency) -> f64| parts.iter().map(f).sum::<f64>() / parts.len() as f64;
    println!(
        "warm save -> result.obj, result.glb, weights.json, report.json: median {:.1} ms (min {:.1}, max {:.1}); -> report.png: median {:.1} ms (min {:.1}, max {:.1}) over {} saves; per run: reload {:.1} ms, pipeline {:.1} ms, the four outputs {:.1} ms, report.png after them {:.1} ms (the rest is the watcher and the 25 ms debounce)",
        core[core.len() / 2],
        core[0],
        core[core.len() - 1],
        lat[lat.len() / 2],
        lat[0],
        lat[lat.len() - 1],
        lat.len(),
        mean(&|l| l.reload_ms),
        mean(&|l| l.run_ms),
        mean(&|l| l.write_ms),
        mean(&|l| l.png_ms)
    );

    // A drag: the mouth stroke sent as a preview 60 times a second for 3 s
    // (the monitor sends one per new pointer position); count the updated
    // results that come back.
    let first = _live.status()[0].last.clone().expect("a result");
    let mouth = first.job.regions.iter().find(|r| r.name == "mouth").expect("a mouth").stroke.clone();
    while rx.try_recv().is_ok() {}
    let t0 = Instant::now();
    let mut k = 0;
    while t0.elapsed() < Duration::from_secs(3) {
        k += 1;
        let mut s = mouth.clone();
        for p in &mut s.points {
            p.y += 0.1 * (k % 40) as f64;
        }
        _live.preview(0, s);
        std::thread::sleep(Duration::from_millis(16));
    }
    let sent = k;
    std::thread::sleep(Duration::from_millis(500));
    let mut updates = 0;
    while let Ok((t, e)) = rx.try_recv() {
        if let LiveEvent::Finished { outcome, .. } = e
            && outcome.trigger == "preview"
            && t - t0 <= Duration::from_secs(3)
        {
            updates += 1;
        }
    }
    println!(
        "drag: {sent} previews sent in 3 s (60 a second), {updates} updated results in those 3 s: {:.1} a second (the rest dropped as newer ones came)",
        updates as f64 / 3.0
    );
}
