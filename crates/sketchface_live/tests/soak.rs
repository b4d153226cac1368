//! `watch` (Live) through many saves, alternating broken and fixed stroke
//! files and scripts, on the built-in rig: every fixed save updates the
//! outputs, no broken one changes them, and memory stays flat.
//!
//! CI runs 50 saves; the documented run is 1,000:
//! `SKETCHFACE_SOAK_SAVES=1000 cargo test --release -p sketchface_live --test soak -- --nocapture`.

use std::path::Path;
use std::sync::mpsc;
use std::time::{Duration, Instant, SystemTime};

use sketchface_live::{Live, LiveEvent, LiveOptions};

/// The process's resident memory, MB. Without `/proc` (not Linux) there is
/// nothing to measure: the test says so, and fails in CI rather than pass
/// having measured zeros.
fn rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let kb = status.lines().find(|l| l.starts_with("VmRSS:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok());
    match kb {
        Some(kb) => kb / 1024.0,
        None => panic!("no VmRSS in /proc/self/status: the soak test measures memory on Linux only"),
    }
}

/// The SVG with the mouth's points moved by `dy` pixels.
fn shift_mouth(svg: &str, dy: f64) -> String {
    let key = "id=\"mouth\" points=\"";
    let start = svg.find(key).expect("the mouth's points") + key.len();
    let end = start + svg[start..].find('"').expect("closing quote");
    let moved: Vec<String> = svg[start..end]
        .split_whitespace()
        .filter_map(|p| p.split_once(','))
        .map(|(x, y)| format!("{x},{:.2}", y.parse::<f64>().unwrap_or(0.0) + dy))
        .collect();
    format!("{}{}{}", &svg[..start], moved.join(" "), &svg[end..])
}

fn what(e: &LiveEvent) -> String {
    match e {
        LiveEvent::Failed { error, .. } => format!("failed: {error}"),
        LiveEvent::Finished { .. } => "finished".into(),
        _ => "another event".into(),
    }
}

/// Saves as editors do: a temporary file renamed over.
fn save(path: &Path, text: &str) {
    let tmp = path.with_extension("tmp-save");
    std::fs::write(&tmp, text).unwrap();
    std::fs::rename(&tmp, path).unwrap();
}

#[test]
fn watch_survives_many_broken_and_fixed_saves_with_flat_memory() {
    let saves: usize = std::env::var("SKETCHFACE_SOAK_SAVES").ok().and_then(|s| s.parse().ok()).unwrap_or(50);
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/builtin-surprise");
    let dir = tempfile::tempdir().unwrap();
    for f in ["job.rhai", "strokes.svg"] {
        std::fs::copy(src.join(f), dir.path().join(f)).unwrap();
    }
    let (script, strokes, out) = (dir.path().join("job.rhai"), dir.path().join("strokes.svg"), dir.path().join("out"));
    let (good_script, good_svg) = (std::fs::read_to_string(&script).unwrap(), std::fs::read_to_string(&strokes).unwrap());
    let (tx, rx) = mpsc::channel();
    let options = LiveOptions { debounce: Duration::from_millis(15), ..Default::default() };
    let _live = Live::start(&sketchface::App::default(), vec![(script.clone(), out.clone())], options, move |e| {
        if let LiveEvent::Finished { .. } | LiveEvent::Failed { .. } = e {
            let _ = tx.send(e.clone());
        }
    })
    .unwrap();
    let wait = || rx.recv_timeout(Duration::from_secs(120)).expect("no run finished");
    assert!(matches!(wait(), LiveEvent::Finished { .. }), "the first run failed");
    let outputs = ["result.obj", "result.glb", "weights.json", "report.json", "report.png"];
    let read_all = || outputs.iter().map(|f| std::fs::read(out.join(f)).unwrap()).collect::<Vec<_>>();
    let modified = || std::fs::metadata(out.join("weights.json")).and_then(|m| m.modified()).unwrap_or(SystemTime::UNIX_EPOCH);
    assert!(saves >= 50, "the soak needs at least 50 saves to bound growth per save");
    // Memory after each save, from the tenth on (the first ones warm the
    // caches and the allocator).
    const WARM: usize = 10;
    let mut samples: Vec<(f64, f64)> = Vec::new();
    let t0 = Instant::now();
    let (mut warm_rss, mut peak_rss) = (0.0f64, 0.0f64);
    let mut offset = 0.0;
    let (mut fixed, mut broken) = (0, 0);
    for k in 0..saves {
        let before = read_all();
        let stamp = modified();
        // Five kinds in turn: a moved stroke, a half-saved stroke file, the
        // stroke moved back, a script with a syntax error, the script fixed.
        match k % 5 {
            0 | 2 => {
                offset = if offset == 0.0 { -1.0 } else { 0.0 };
                save(&strokes, &shift_mouth(&good_svg, offset));
                let e = wait();
                assert!(matches!(e, LiveEvent::Finished { .. }), "save {k}: a fixed stroke file failed: {}", what(&e));
                assert_ne!(read_all()[2], before[2], "save {k}: the moved stroke left weights.json as it was");
                fixed += 1;
            }
            1 => {
                let text = shift_mouth(&good_svg, offset + 3.0);
                save(&strokes, &text[..text.len() / 2]);
                let e = wait();
                assert!(matches!(e, LiveEvent::Failed { .. }), "save {k}: a half-saved stroke file ran: {}", what(&e));
                assert_eq!(read_all(), before, "save {k}: a broken stroke file changed the outputs");
                broken += 1;
            }
            3 => {
                save(&script, &good_script.replace("regions: [", "regions: ("));
                let e = wait();
                assert!(matches!(e, LiveEvent::Failed { .. }), "save {k}: a broken script ran: {}", what(&e));
                assert_eq!(read_all(), before, "save {k}: a broken script changed the outputs");
                broken += 1;
            }
            _ => {
                // The file system's clock may be coarse: let it tick.
                std::thread::sleep(Duration::from_millis(5));
                save(&script, &good_script);
                let e = wait();
                assert!(matches!(e, LiveEvent::Finished { .. }), "save {k}: the fixed script failed: {}", what(&e));
                assert!(modified() > stamp, "save {k}: the fixed script did not write the outputs");
                fixed += 1;
            }
        }
        let rss = rss_mb();
        if k + 1 == WARM {
            warm_rss = rss;
        }
        if k + 1 >= WARM {
            samples.push((k as f64, rss));
        }
        peak_rss = peak_rss.max(rss);
    }
    let end_rss = rss_mb();
    // Growth per save: the least-squares slope of memory against the save.
    let n = samples.len() as f64;
    let (mx, my) = (samples.iter().map(|s| s.0).sum::<f64>() / n, samples.iter().map(|s| s.1).sum::<f64>() / n);
    let slope = samples.iter().map(|s| (s.0 - mx) * (s.1 - my)).sum::<f64>() / samples.iter().map(|s| (s.0 - mx).powi(2)).sum::<f64>();
    println!(
        "soak: {saves} saves ({fixed} fixed, {broken} broken) in {:.1} s; memory after {WARM} saves {warm_rss:.1} MB, at the end {end_rss:.1} MB, peak {peak_rss:.1} MB; growth {:.1} kB per save",
        t0.elapsed().as_secs_f64(),
        slope * 1024.0
    );
    // Flat: measured -14 to +21 kB per save over four runs (2026-12-24), so
    // a leak of 40 kB per save fails (1.6 MB over the 40 measured saves),
    // and so does any that adds up to 3 MB.
    assert!(
        slope < 40.0 / 1024.0,
        "memory grows {:.0} kB per save ({warm_rss:.1} MB -> {end_rss:.1} MB over {saves} saves)",
        slope * 1024.0
    );
    assert!(end_rss < warm_rss + 3.0, "memory grew from {warm_rss:.1} MB to {end_rss:.1} MB over {saves} saves");
}
