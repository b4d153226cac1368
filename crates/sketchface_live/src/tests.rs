use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use sketchface_core::progress::NoProgress;

use super::*;

/// A copy of examples/builtin-surprise in a temporary folder.
fn example(dir: &Path) -> (PathBuf, PathBuf) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/builtin-surprise");
    std::fs::create_dir_all(dir).unwrap();
    for f in ["job.rhai", "strokes.svg"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    (dir.join("job.rhai"), dir.join("strokes.svg"))
}

/// Moves the mouth stroke's points up by `dy` pixels.
fn shift_mouth(svg: &str, dy: f64) -> String {
    let mut out = String::new();
    for line in svg.lines() {
        if line.contains("id=\"mouth\"") {
            let (head, rest) = line.split_once("points=\"").unwrap();
            let (points, tail) = rest.split_once('"').unwrap();
            let moved: Vec<String> = points
                .split_whitespace()
                .map(|p| {
                    let (x, y) = p.split_once(',').unwrap();
                    format!("{x},{:.2}", y.parse::<f64>().unwrap() + dy)
                })
                .collect();
            out += &format!("{head}points=\"{}\"{tail}\n", moved.join(" "));
        } else {
            out += line;
            out += "\n";
        }
    }
    out
}

/// Saves like editors that write a temporary file and rename it over.
fn save_by_rename(path: &Path, text: &str) {
    let tmp = path.with_extension("svg.swp");
    std::fs::write(&tmp, text).unwrap();
    std::fs::rename(&tmp, path).unwrap();
}

#[test]
fn stroke_changes_reuse_the_job_and_broken_edits_keep_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let (script, strokes) = example(dir.path());
    let out = dir.path().join("out");
    let mut job = LiveJob::new(&sketchface::App::default(), &script, out.clone(), true);
    assert!(job.depends_on(&canonical(&script)));

    let first = job.update(&[], &NoProgress).unwrap();
    assert_eq!(first.redo, Redo::Script);
    assert!(!first.result.f2_cached);
    assert!(job.depends_on(&canonical(&strokes)), "{:?}", job.dependencies());
    let report = std::fs::read(out.join("report.json")).unwrap();

    // A stroke edit: strokes only, F2 from the cache, the mouth moves.
    let svg = std::fs::read_to_string(&strokes).unwrap();
    std::fs::write(&strokes, shift_mouth(&svg, -12.0)).unwrap();
    let second = job.update(&[canonical(&strokes)], &NoProgress).unwrap();
    assert_eq!(second.redo, Redo::Strokes);
    assert!(second.result.f2_cached);
    assert!(std::sync::Arc::ptr_eq(&first.job.rig, &second.job.rig));
    let mouth = |o: &Outcome| o.job.regions.iter().position(|r| r.name == "mouth").unwrap();
    let k = mouth(&second);
    let before = first.result.regions[k].targets.iter().map(|p| p.y).sum::<f64>();
    let after = second.result.regions[k].targets.iter().map(|p| p.y).sum::<f64>();
    assert!(after > before, "the mouth targets did not move up: {before} -> {after}");
    let report2 = std::fs::read(out.join("report.json")).unwrap();
    assert_ne!(report, report2);

    // A half-saved SVG: an error naming the file; the outputs stay.
    std::fs::write(&strokes, &svg[..svg.len() / 2]).unwrap();
    let e = job.update(&[canonical(&strokes)], &NoProgress).err().unwrap().to_string();
    assert!(e.contains("strokes.svg"), "{e}");
    assert_eq!(std::fs::read(out.join("report.json")).unwrap(), report2);

    // A syntax error in the script: its line and column.
    let text = std::fs::read_to_string(&script).unwrap();
    std::fs::write(&script, text.replace("regions: [", "regions: (")).unwrap();
    let e = job.update(&[canonical(&script)], &NoProgress).err().unwrap().to_string();
    // Rhai notices the missing `)` at the end of the next line's map.
    let line = text.lines().position(|l| l.contains("regions: [")).unwrap() + 2;
    assert!(e.contains(&format!("job.rhai:{line}:52")), "{e}");
    assert_eq!(std::fs::read(out.join("report.json")).unwrap(), report2);

    // Both fixed: the job runs again, reloading the script.
    std::fs::write(&script, &text).unwrap();
    std::fs::write(&strokes, &svg).unwrap();
    let third = job.update(&[canonical(&script), canonical(&strokes)], &NoProgress).unwrap();
    assert_eq!(third.redo, Redo::Script);
    assert!(third.result.f2_cached, "the session keeps F2 across a script reload with the same rig");
    let k = mouth(&third);
    assert_eq!(third.result.regions[k].targets, first.result.regions[k].targets);
}

#[test]
fn overrides_change_the_run_and_bad_values_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (script, _) = example(dir.path());
    let mut job = LiveJob::new(&sketchface::App::default(), &script, dir.path().join("out"), false);
    let base = job.update(&[], &NoProgress).unwrap();
    assert!(base.out_dir.is_none());
    let mut stiffer = Overrides::default();
    stiffer.set(Step::Fit, "alpha", 10.0);
    job.set_overrides(stiffer);
    let stiff = job.update(&[], &NoProgress).unwrap();
    assert_eq!(stiff.redo, Redo::Run);
    let norm = |w: &[f64]| w.iter().map(|x| x * x).sum::<f64>();
    assert!(norm(&stiff.result.weights) < norm(&base.result.weights), "a larger alpha must shrink the weights");
    job.set_overrides(Overrides { strategy: Some("correspond.nope".into()), ..Default::default() });
    let e = job.update(&[], &NoProgress).err().unwrap().to_string();
    assert!(e.contains("correspond.nope"), "{e}");
    let mut negative = Overrides::default();
    negative.set(Step::Strategy, "beta", -1.0);
    job.set_overrides(negative);
    let e = job.update(&[], &NoProgress).err().unwrap().to_string();
    assert!(e.contains("live parameters") && e.contains("`beta` is -1") && e.contains("0 to 100"), "{e}");
    // Any declared number reaches its plugin: F2's reach.
    let mut reach = Overrides::default();
    reach.set(Step::Deformer, "reach", 2.0);
    job.set_overrides(reach);
    let r = job.update(&[], &NoProgress).unwrap();
    assert_eq!(r.job.deformer_params.number("", "reach", 0.0).unwrap(), 2.0);
}

fn wait_for(rx: &mpsc::Receiver<LiveEvent>, what: &str, mut done: impl FnMut(&LiveEvent) -> bool) -> LiveEvent {
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        let left = end.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(e) if done(&e) => return e,
            Ok(_) => {}
            Err(_) => panic!("timed out waiting for {what}"),
        }
    }
}

#[test]
fn the_watcher_reruns_each_job_once_per_save_and_survives_broken_edits() {
    let dir = tempfile::tempdir().unwrap();
    let (script_a, strokes_a) = example(&dir.path().join("a"));
    let (script_b, _) = example(&dir.path().join("b"));
    let (tx, rx) = mpsc::channel();
    let live = Live::start(
        &sketchface::App::default(),
        vec![(script_a.clone(), dir.path().join("a/out")), (script_b.clone(), dir.path().join("b/out"))],
        LiveOptions::default(),
        move |e| {
            let _ = tx.send(e.clone());
        },
    )
    .unwrap();
    for _ in 0..2 {
        wait_for(&rx, "the first runs", |e| matches!(e, LiveEvent::Finished { .. }));
    }
    let status = live.status();
    assert!(status.iter().all(|s| s.phase == Phase::Ready && s.runs == 1), "{:?}", status.iter().map(|s| &s.error).collect::<Vec<_>>());

    // A save by write + rename (several events): one strokes-only run of
    // job a; job b does not run.
    let svg = std::fs::read_to_string(&strokes_a).unwrap();
    save_by_rename(&strokes_a, &shift_mouth(&svg, -10.0));
    let e = wait_for(&rx, "the stroke run", |e| matches!(e, LiveEvent::Finished { .. } | LiveEvent::Failed { .. }));
    let LiveEvent::Finished { job, outcome } = e else { panic!("the run failed") };
    assert_eq!(job, 0);
    assert_eq!(outcome.redo, Redo::Strokes);
    assert!(outcome.trigger.contains("strokes.svg"), "{}", outcome.trigger);
    std::thread::sleep(Duration::from_millis(300));
    let status = live.status();
    assert_eq!((status[0].runs, status[1].runs), (2, 1));
    assert!(rx.try_iter().all(|e| !matches!(e, LiveEvent::Started { .. })), "a second run started for one save");

    // A broken script: reported with its position; the outputs stay.
    let report = std::fs::read(dir.path().join("a/out/report.json")).unwrap();
    let text = std::fs::read_to_string(&script_a).unwrap();
    std::fs::write(&script_a, text.replace("regions: [", "regions: (")).unwrap();
    let e = wait_for(&rx, "the failure", |e| matches!(e, LiveEvent::Failed { .. }));
    let LiveEvent::Failed { error, .. } = e else { unreachable!() };
    let line = text.lines().position(|l| l.contains("regions: [")).unwrap() + 2;
    assert!(error.contains(&format!("job.rhai:{line}:52")), "{error}");
    assert_eq!(live.status()[0].phase, Phase::Failed);
    assert_eq!(std::fs::read(dir.path().join("a/out/report.json")).unwrap(), report);

    // Fixed: it runs again.
    std::fs::write(&script_a, &text).unwrap();
    wait_for(&rx, "the fixed run", |e| matches!(e, LiveEvent::Finished { job: 0, .. }));
    assert_eq!(live.status()[0].error, None);

    // A stroke drawn in the monitor goes to the region's file and runs.
    let mut stroke = live.status()[0].last.as_ref().unwrap().job.regions[0].stroke.clone();
    for p in &mut stroke.points {
        p.y -= 5.0;
    }
    let region = stroke.region.clone();
    let before = std::fs::read_to_string(&strokes_a).unwrap();
    let old_stroke = live.status()[0].last.as_ref().unwrap().job.regions[0].stroke.clone();
    let (file, was) = live.save_stroke(0, stroke.clone()).unwrap();
    assert_eq!(canonical(&file), canonical(&strokes_a));
    assert_eq!(was.as_ref().map(|s| s.points.len()), Some(old_stroke.points.len()));
    assert!(was.unwrap().points.iter().zip(&old_stroke.points).all(|(a, b)| (a - b).norm() < 1e-9));
    // Edited in place: every other line is the same bytes; the file as it
    // was is in the history.
    let after = std::fs::read_to_string(&strokes_a).unwrap();
    let changed: Vec<&str> = before.lines().filter(|l| !after.lines().any(|m| m == *l)).collect();
    assert_eq!(changed.len(), 1, "{changed:?}");
    assert!(changed[0].contains(&format!("id=\"{region}\"")), "{changed:?}");
    let kept = crate::history(&strokes_a);
    assert_eq!(kept.len(), 1);
    assert_eq!(std::fs::read_to_string(&kept[0]).unwrap(), before);
    assert!(kept[0].starts_with(strokes_a.parent().unwrap().join(".sketchface-history").join("strokes.svg")));
    let e = wait_for(&rx, "the drawn stroke's run", |e| matches!(e, LiveEvent::Finished { job: 0, .. }));
    let LiveEvent::Finished { outcome, .. } = e else { unreachable!() };
    let got = &outcome.job.regions.iter().find(|r| r.name == region).unwrap().stroke;
    assert_eq!(got.points.len(), stroke.points.len());
    assert!(got.points.iter().zip(&stroke.points).all(|(a, b)| (a - b).norm() < 0.01));
    // The other regions' strokes were kept in the file.
    assert_eq!(outcome.job.regions.len(), 5);
}

#[test]
fn imports_are_watched_and_a_deleted_stroke_file_is_reported_until_it_returns() {
    let dir = tempfile::tempdir().unwrap();
    let (script, strokes) = example(dir.path());
    // The job imports a module of its own folder for its beta.
    let local = dir.path().join("local.rhai");
    std::fs::write(&local, "fn beta() { 0.01 }\n").unwrap();
    let text = std::fs::read_to_string(&script).unwrap();
    let text = format!("import \"local\" as local;\n{}", text.replace("beta: 0.01", "beta: local::beta()"));
    std::fs::write(&script, &text).unwrap();
    let (tx, rx) = mpsc::channel();
    let live = Live::start(&sketchface::App::default(), vec![(script.clone(), dir.path().join("out"))], LiveOptions::default(), move |e| {
        let _ = tx.send(e.clone());
    })
    .unwrap();
    let done = |e: &LiveEvent| matches!(e, LiveEvent::Finished { .. } | LiveEvent::Failed { .. });
    let LiveEvent::Finished { outcome, .. } = wait_for(&rx, "the first run", done) else { panic!("the first run failed") };
    assert_eq!(outcome.job.strategy_params.number("", "beta", 0.0).unwrap(), 0.01);

    // Editing the imported module re-evaluates the script.
    std::fs::write(&local, "fn beta() { 0.02 }\n").unwrap();
    let LiveEvent::Finished { outcome, .. } = wait_for(&rx, "the import's run", done) else { panic!("the run failed") };
    assert_eq!(outcome.redo, Redo::Script);
    assert!(outcome.trigger.contains("local.rhai"), "{}", outcome.trigger);
    assert_eq!(outcome.job.strategy_params.number("", "beta", 0.0).unwrap(), 0.02);

    // The stroke file goes away: the failure names it.
    let svg = std::fs::read_to_string(&strokes).unwrap();
    std::fs::remove_file(&strokes).unwrap();
    let LiveEvent::Failed { error, .. } = wait_for(&rx, "the missing file's failure", done) else { panic!("ran without strokes") };
    assert!(error.contains("strokes.svg"), "{error}");
    // It comes back: the job runs again.
    std::fs::write(&strokes, &svg).unwrap();
    let e = wait_for(&rx, "the run after the file returned", done);
    assert!(matches!(e, LiveEvent::Finished { .. }), "still failing: {:?}", live.status()[0].error);
}

/// A stroke being dragged: previews run without the debounce, the newest
/// wins (those queued behind a run are dropped), nothing is written, and
/// the last preview's face meets the last stroke sent.
#[test]
fn previews_follow_the_pen_drop_what_they_cannot_keep_up_with_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let (script, _) = example(dir.path());
    let out = dir.path().join("out");
    let (tx, rx) = mpsc::channel();
    let live = Live::start(&sketchface::App::default(), vec![(script.clone(), out.clone())], LiveOptions::default(), move |e| {
        let _ = tx.send(e.clone());
    })
    .unwrap();
    wait_for(&rx, "the first run", |e| matches!(e, LiveEvent::Finished { .. }));
    let report = std::fs::read(out.join("report.json")).unwrap();
    let first = live.status()[0].last.clone().unwrap();
    let mouth = first.job.regions.iter().find(|r| r.name == "mouth").unwrap().stroke.clone();
    // 30 strokes, as a drag sends them, the mouth a little lower each time.
    let sent = 30;
    let mut last = mouth.clone();
    for k in 1..=sent {
        last = mouth.clone();
        for p in &mut last.points {
            p.y += 0.2 * k as f64;
        }
        live.preview(0, last.clone());
    }
    // Runs until one has the last stroke.
    let mut runs = 0;
    let t = Instant::now();
    let done = loop {
        assert!(t.elapsed() < Duration::from_secs(60), "the last preview never ran");
        let Ok(e) = rx.recv_timeout(Duration::from_secs(60)) else { panic!("no event") };
        if let LiveEvent::Finished { outcome, .. } = e {
            assert_eq!(outcome.trigger, "preview");
            assert!(outcome.out_dir.is_none());
            runs += 1;
            let m = outcome.job.regions.iter().find(|r| r.name == "mouth").unwrap();
            if m.stroke.points == last.points {
                break outcome;
            }
        }
    };
    assert!(runs < sent, "{runs} runs for {sent} previews: none was dropped");
    // The face meets the last stroke exactly.
    let r = done.result.regions.iter().find(|r| r.name == "mouth").unwrap();
    assert!(r.result.landmark_sq_px < 1e-6, "{}", r.result.landmark_sq_px);
    assert_eq!(live.status()[0].last.as_ref().unwrap().trigger, "preview");
    // Nothing written.
    assert_eq!(std::fs::read(out.join("report.json")).unwrap(), report);
    // A preview for a region the job does not have is an error, not a crash.
    let mut stray = mouth.clone();
    stray.region = "mouht".into();
    live.preview(0, stray);
    let e = wait_for(&rx, "the stray preview's failure", |e| matches!(e, LiveEvent::Failed { .. }));
    let LiveEvent::Failed { error, .. } = e else { unreachable!() };
    assert!(error.contains("no region `mouht`"), "{error}");
}

/// `watch` through what editors and file systems do to a job's files: a
/// stroke file replaced by rename, deleted and made again; the job's folder
/// renamed away and back, deleted and made again; the rig's file replaced
/// while a run is going, half-written, then whole. None loses the last good
/// outputs or stops the watcher.
#[test]
fn watch_survives_renames_deletions_and_a_rig_replaced_mid_run() {
    let dir = tempfile::tempdir().unwrap();
    let job_dir = dir.path().join("job");
    let (script, strokes) = example(&job_dir);
    // The job's own rig file: the built-in head as a glb beside the script.
    let head = sketchface::builtin_rig().unwrap();
    let registry = sketchface::App::default().registry().clone();
    let glb = job_dir.join("head.glb");
    sketchface::save_rig(&registry, &head, &glb, &NoProgress).unwrap();
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(text.contains("rig: rig::rig()"));
    std::fs::write(&script, text.replace("rig: rig::rig()", "rig: rig(\"head.glb\")")).unwrap();
    // The same head moved 0.05 cm along x: another rig to replace it with.
    let mut moved = head.clone();
    for p in &mut moved.neutral.positions {
        p.x += 0.05;
    }
    let moved_glb = dir.path().join("moved.glb");
    sketchface::save_rig(&registry, &moved, &moved_glb, &NoProgress).unwrap();
    let moved_bytes = std::fs::read(&moved_glb).unwrap();

    let out = dir.path().join("out");
    let (tx, rx) = mpsc::channel();
    let live = Live::start(&sketchface::App::default(), vec![(script.clone(), out.clone())], LiveOptions::default(), move |e| {
        let _ = tx.send(e.clone());
    })
    .unwrap();
    let done = |e: &LiveEvent| matches!(e, LiveEvent::Finished { .. } | LiveEvent::Failed { .. });
    let finished = |what: &str| match wait_for(&rx, what, done) {
        LiveEvent::Finished { outcome, .. } => outcome,
        LiveEvent::Failed { error, .. } => panic!("{what} failed: {error}"),
        _ => unreachable!(),
    };
    let failed = |what: &str| match wait_for(&rx, what, done) {
        LiveEvent::Failed { error, .. } => error,
        _ => panic!("{what} ran"),
    };
    let first = finished("the first run");
    let x0 = first.job.rig.neutral.positions[0].x;
    let outputs = || ["result.obj", "weights.json", "report.json"].map(|f| std::fs::read(out.join(f)).unwrap());
    let svg = std::fs::read_to_string(&strokes).unwrap();

    // A stroke file replaced by rename (as editors save).
    save_by_rename(&strokes, &shift_mouth(&svg, 2.0));
    assert_eq!(finished("the renamed-over stroke file").redo, Redo::Strokes);
    let good = outputs();

    // Deleted: the failure names it, the outputs stay; made again: it runs.
    std::fs::remove_file(&strokes).unwrap();
    assert!(failed("the deleted stroke file").contains("strokes.svg"));
    assert!(outputs() == good, "the outputs changed");
    std::fs::write(&strokes, shift_mouth(&svg, 2.0)).unwrap();
    finished("the stroke file made again");
    let good = outputs();

    // The job's folder renamed away: the job fails naming its script, the
    // outputs stay; renamed back: it runs, and saves are seen again.
    let away = dir.path().join("job-renamed");
    std::fs::rename(&job_dir, &away).unwrap();
    assert!(failed("the renamed folder").contains("job.rhai"));
    assert!(outputs() == good, "the outputs changed");
    std::fs::rename(&away, &job_dir).unwrap();
    finished("the folder renamed back");
    save_by_rename(&strokes, &shift_mouth(&svg, 3.0));
    assert_eq!(finished("a save in the folder renamed back").redo, Redo::Strokes);

    // Deleted and made again (another folder at the same path, as a
    // checkout or a sync does): it runs, and its files are watched.
    let copy = dir.path().join("job-copy");
    std::fs::create_dir(&copy).unwrap();
    for f in ["job.rhai", "strokes.svg", "head.glb"] {
        std::fs::copy(job_dir.join(f), copy.join(f)).unwrap();
    }
    let good = outputs();
    std::fs::remove_dir_all(&job_dir).unwrap();
    failed("the deleted folder");
    assert!(outputs() == good, "the outputs changed");
    std::fs::rename(&copy, &job_dir).unwrap();
    finished("the folder made again");
    save_by_rename(&strokes, &shift_mouth(&svg, 4.0));
    assert_eq!(finished("a save in the folder made again").redo, Redo::Strokes);

    // The rig's file replaced while a run is going: the job runs again on
    // the new rig (read afresh, not from the loaded rigs).
    save_by_rename(&strokes, &shift_mouth(&svg, 5.0));
    wait_for(&rx, "the run to start", |e| matches!(e, LiveEvent::Started { .. }));
    let tmp = job_dir.join("head.glb.part");
    std::fs::write(&tmp, &moved_bytes).unwrap();
    std::fs::rename(&tmp, &glb).unwrap();
    let t = Instant::now();
    let on_new = loop {
        assert!(t.elapsed() < Duration::from_secs(60), "no run on the replaced rig");
        match wait_for(&rx, "a run after the rig was replaced", done) {
            LiveEvent::Finished { outcome, .. } if outcome.redo == Redo::Script => break outcome,
            LiveEvent::Finished { .. } => {}
            // The run going when the file was replaced may find, writing
            // result.glb into the rig's own file, that it changed: an error
            // that says so, the outputs kept; the next run has the new rig.
            LiveEvent::Failed { error, .. } => assert!(error.contains("changed since it was read"), "{error}"),
            _ => unreachable!(),
        }
    };
    let x1 = on_new.job.rig.neutral.positions[0].x;
    assert!((x1 - x0 - 0.05).abs() < 1e-4, "the rig was not read again: x {x0} -> {x1}");
    let good = outputs();
    // Half-written: a failure naming the file, the outputs kept; whole: it runs.
    std::fs::write(&glb, &moved_bytes[..moved_bytes.len() / 2]).unwrap();
    assert!(failed("the half-written rig").contains("head.glb"));
    assert!(outputs() == good, "the outputs changed");
    std::fs::write(&glb, &moved_bytes).unwrap();
    finished("the rig written whole");
    assert_eq!(live.status()[0].error, None);
}

/// A studio's strategy, counting its searches: the `correspond.fast` of
/// the registry it was registered in, counted.
struct Studio(Arc<std::sync::atomic::AtomicUsize>, Arc<dyn sketchface_core::CorrespondenceStrategy>);

impl sketchface_core::CorrespondenceStrategy for Studio {
    fn id(&self) -> &'static str {
        "correspond.studio"
    }

    fn description(&self) -> &'static str {
        "a studio's own strategy (test): correspond.fast, counted"
    }

    /// It takes what `correspond.fast`, which it runs, takes.
    fn params(&self) -> &[sketchface_core::ParamSpec] {
        self.1.params()
    }

    fn correspond(&self, problem: &sketchface_core::CorrespondenceProblem<'_>) -> Result<sketchface_core::Correspondence> {
        self.0.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        self.1.correspond(problem)
    }
}

/// A plugin added to the App reaches the live jobs: a job naming the
/// studio's strategy runs with it, and without the plugin it fails naming
/// the strategies there are.
#[test]
fn a_plugin_added_to_the_app_reaches_the_live_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let (script, _) = example(dir.path());
    let text = std::fs::read_to_string(&script).unwrap();
    std::fs::write(&script, text.replace("strategy: \"correspond.fast\"", "strategy: \"correspond.studio\"")).unwrap();
    let count = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let counted = Arc::clone(&count);
    let app = sketchface::App::default().add_plugin(move |r: &mut sketchface_core::Registry| {
        let fast = r.correspondence("correspond.fast").unwrap();
        r.register_correspondence(Arc::new(Studio(Arc::clone(&counted), fast)));
    });
    let done = |e: &LiveEvent| matches!(e, LiveEvent::Finished { .. } | LiveEvent::Failed { .. });
    let (tx, rx) = mpsc::channel();
    let live = Live::start(&app, vec![(script.clone(), dir.path().join("out"))], LiveOptions::default(), move |e| {
        let _ = tx.send(e.clone());
    })
    .unwrap();
    let LiveEvent::Finished { outcome, .. } = wait_for(&rx, "the run with the studio's strategy", done) else {
        panic!("failed: {:?}", live.status()[0].error)
    };
    assert_eq!(outcome.job.strategy, "correspond.studio");
    assert!(count.load(std::sync::atomic::Ordering::SeqCst) >= outcome.job.regions.len(), "the studio's strategy never ran");
    drop(live);
    // The shipped plugins alone do not have it.
    let (tx, rx) = mpsc::channel();
    let _live = Live::start(&sketchface::App::default(), vec![(script, dir.path().join("out2"))], LiveOptions::default(), move |e| {
        let _ = tx.send(e.clone());
    })
    .unwrap();
    let LiveEvent::Failed { error, .. } = wait_for(&rx, "the run without the plugin", done) else { panic!("ran without the plugin") };
    assert!(error.contains("correspond.studio") && error.contains("correspond.fast"), "{error}");
}
