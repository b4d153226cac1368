//! The monitor driven headless with egui_kittest.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use sketchface_live::{LiveOptions, Phase};
use sketchface_monitor::{Monitor, Tool};

fn example(dir: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/builtin-surprise");
    std::fs::create_dir_all(dir).unwrap();
    for f in ["job.rhai", "strokes.svg"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    dir.join("job.rhai")
}

fn harness(monitor: Monitor) -> Harness<'static, Monitor> {
    Harness::builder().with_size([1400.0, 900.0]).build_ui_state(|ui, m: &mut Monitor| m.ui(ui), monitor)
}

/// Steps the UI until `done` holds (the jobs run on their own thread).
fn step_until(h: &mut Harness<'_, Monitor>, what: &str, done: impl Fn(&Monitor) -> bool) {
    let end = Instant::now() + Duration::from_secs(60);
    while !done(h.state()) {
        assert!(Instant::now() < end, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
        h.step();
    }
    h.step();
    h.step();
}

#[test]
fn jobs_states_and_errors_appear() {
    let dir = tempfile::tempdir().unwrap();
    let good = example(&dir.path().join("good"));
    let bad = example(&dir.path().join("bad"));
    let text = std::fs::read_to_string(&bad).unwrap();
    // With the landmarks as settled, unspread (`min_gap: 0`) and the folds
    // left unrepaired (`repair: 0`), F2 folds a triangle at the left eye,
    // in debug and release builds alike.
    std::fs::write(&good, text.replace("depth: \"rays\",", "depth: \"rays\", min_gap: 0, repair: 0,")).unwrap();
    std::fs::write(&bad, text.replace("regions: [", "regions: (")).unwrap();
    let jobs = vec![(good.clone(), dir.path().join("good/out")), (bad.clone(), dir.path().join("bad/out"))];
    let monitor = Monitor::start(&sketchface::App::default(), jobs, LiveOptions::default()).unwrap();
    let mut h = harness(monitor);
    step_until(&mut h, "both jobs", |m| m.status().iter().all(|s| matches!(s.phase, Phase::Ready | Phase::Failed)));

    assert_eq!(h.get_all_by_label("state: ready").count(), 1);
    assert_eq!(h.get_all_by_label("state: FAILED").count(), 1);
    // The error names the script, line and column.
    let line = text.lines().position(|l| l.contains("regions: [")).unwrap() + 2;
    let at = format!("job.rhai:{line}:52");
    assert_eq!(h.get_all_by_label_contains("error: ").count(), 1);
    h.get_by_label_contains(&at);
    // The good job's timings and metrics are shown.
    h.get_by_label_contains("· correspond ");
    h.get_by_label("mouth");
    h.get_by_label_contains("triangles flipped");
    // Its F2 folds at the left eye: the warning says where.
    let folds = h.state().status()[0].last.as_ref().map_or(0, |o| o.result.distortion.flipped_triangles);
    assert!(folds > 0, "builtin-surprise folds a triangle near eye_l");
    h.get_by_label_contains(&format!("F2 folded {folds} triangle"));
    h.get_by_label_contains("near eye_l");

    // Fixing the script clears the error.
    std::fs::write(&bad, &text).unwrap();
    step_until(&mut h, "the fixed job", |m| m.status()[1].phase == Phase::Ready);
    assert_eq!(h.get_all_by_label("state: ready").count(), 2);
    assert!(h.query_by_label_contains("error: ").is_none());
}

#[test]
fn a_drawn_stroke_writes_the_regions_file_and_the_result_updates() {
    let dir = tempfile::tempdir().unwrap();
    let script = example(&dir.path().join("job"));
    let svg = dir.path().join("job/strokes.svg");
    let before_svg = std::fs::read_to_string(&svg).unwrap();
    let monitor = Monitor::start(&sketchface::App::default(), vec![(script, dir.path().join("job/out"))], LiveOptions::default()).unwrap();
    let mut h = harness(monitor);
    step_until(&mut h, "the first run", |m| m.status()[0].phase == Phase::Ready && m.viewport_rect().is_some());
    let first = h.state().status()[0].last.clone().unwrap();
    let mouth = first.job.regions.iter().position(|r| r.name == "mouth").unwrap();

    h.get_by_label("Draw").click();
    h.step();
    assert_eq!(h.state().tool, Tool::Draw);
    // Draw for the mouth: pick it in the region list.
    h.state_mut().region = Some("mouth".into());
    h.step();

    // Trace the mouth's stroke 8 pixels higher with the mouse.
    let rect = h.state().viewport_rect().unwrap();
    let cam = &first.job.camera;
    let s = rect.width() / cam.width as f32;
    let old = &first.job.regions[mouth].stroke;
    let screen: Vec<egui::Pos2> =
        old.points.iter().step_by(2).map(|p| egui::pos2(rect.min.x + p.x as f32 * s, rect.min.y + (p.y as f32 - 8.0) * s)).collect();
    h.hover_at(screen[0]);
    h.step();
    h.drag_at(screen[0]);
    h.step();
    let half = screen.len() / 2;
    for p in &screen[1..half] {
        h.hover_at(*p);
        h.step();
    }
    // Half-way, the pen rests: the face follows it before the stroke is
    // released (a preview run finishes; the test draws far faster than a
    // hand, so without the pause every preview could still be running).
    step_until(&mut h, "a preview while drawing", |m| m.status()[0].last.as_ref().is_some_and(|o| o.trigger == "preview"));
    for p in &screen[half..] {
        h.hover_at(*p);
        h.step();
    }
    h.drop_at(*screen.last().unwrap());
    h.step();
    h.get_by_label_contains("saved `mouth`");

    // The file changed (the other regions kept) and the watch loop re-ran.
    let after_svg = std::fs::read_to_string(&svg).unwrap();
    assert_ne!(after_svg, before_svg);
    for r in ["mouth", "eye_l", "eye_r", "brow_l", "brow_r"] {
        assert!(after_svg.contains(&format!("id=\"{r}\"")), "{r} lost from the file");
    }
    // Runs followed the pen while it moved (previews), then the saved file.
    step_until(&mut h, "the run after drawing", |m| {
        m.status()[0].last.as_ref().is_some_and(|o| o.trigger != "preview" && o.trigger != "start")
    });
    assert!(h.state().status()[0].runs >= 3, "no preview ran while drawing ({} runs)", h.state().status()[0].runs);
    let second = h.state().status()[0].last.clone().unwrap();
    assert_eq!(second.redo, sketchface_live::Redo::Strokes);
    // The face on screen comes to be the newest run's (it renders off the
    // UI thread, the frames going on meanwhile).
    step_until(&mut h, "the newest run's face", |m| m.shown_run() == Some(m.status()[0].runs) && m.face_is_current());
    let new = &second.job.regions[mouth].stroke;
    assert!(new.points.len() >= screen.len() - 1);
    // It starts where the button went down.
    let start = sketchface_core::Vec2::new(((screen[0].x - rect.min.x) / s) as f64, ((screen[0].y - rect.min.y) / s) as f64);
    assert!((new.points[0] - start).norm() < 0.5, "starts at {:?}, pressed at {start:?}", new.points[0]);
    let mean_y = |pts: &[sketchface_core::Vec2]| pts.iter().map(|p| p.y).sum::<f64>() / pts.len() as f64;
    let dy = mean_y(&old.points) - mean_y(&new.points);
    assert!((dy - 8.0).abs() < 0.5, "the drawn stroke is {dy} px higher, not 8");
    // And the result follows it: the mouth's landmarks lie on the drawn
    // stroke (the method's hard constraint) and so moved up on screen.
    let r = &second.result.regions[mouth];
    assert!(r.result.landmark_sq_px < 1e-3, "landmarks off their stroke points: {} px²", r.result.landmark_sq_px);
    assert!(r.result.stroke_to_chain_max_px < 2.0, "the stroke is {} px from the chain", r.result.stroke_to_chain_max_px);
    let y_of = |o: &sketchface_live::Outcome| {
        let r = &o.job.regions[mouth];
        r.chain.vertices.iter().map(|&v| cam.project(&o.result.positions[v as usize]).0.y).sum::<f64>() / r.chain.vertices.len() as f64
    };
    let moved = y_of(&first) - y_of(&second);
    assert!(moved > 0.5 * dy, "landmarks moved {moved} px, the stroke {dy} px");

    // Ctrl+Z puts the old stroke back into the file and the job runs with it.
    let same = |a: &sketchface_core::Stroke, b: &sketchface_core::Stroke| {
        a.points.len() == b.points.len() && a.points.iter().zip(&b.points).all(|(p, q)| (p - q).norm() < 1e-3)
    };
    let runs = h.state().status()[0].runs;
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.step();
    h.get_by_label_contains("undid `mouth`");
    step_until(&mut h, "the run after undo", |m| m.status()[0].runs > runs && m.status()[0].phase == Phase::Ready);
    let undone = h.state().status()[0].last.clone().unwrap();
    assert!(same(&undone.job.regions[mouth].stroke, old), "undo did not restore the stroke");
    assert_eq!(undone.result.weights, first.result.weights);
    // The file is the one before drawing, but for the numbers' spelling.
    let svg_now = std::fs::read_to_string(&svg).unwrap();
    for line in before_svg.lines().filter(|l| !l.contains("id=\"mouth\"")) {
        assert!(svg_now.contains(line), "{line} lost");
    }
    // Ctrl+Shift+Z saves the drawn one again; with nothing left, the button is off.
    let runs = h.state().status()[0].runs;
    h.key_press_modifiers(egui::Modifiers::COMMAND | egui::Modifiers::SHIFT, egui::Key::Z);
    h.step();
    h.get_by_label_contains("redid `mouth`");
    step_until(&mut h, "the run after redo", |m| m.status()[0].runs > runs && m.status()[0].phase == Phase::Ready);
    let redone = h.state().status()[0].last.clone().unwrap();
    assert!(same(&redone.job.regions[mouth].stroke, new));
    assert!(h.get_by_label("Redo stroke").accesskit_node().is_disabled());
    // The history kept every version the monitor replaced.
    assert_eq!(sketchface_live::history(&svg).len(), 3);
    assert_eq!(std::fs::read_to_string(&sketchface_live::history(&svg)[0]).unwrap(), before_svg);
}

#[test]
fn alpha_changed_in_the_panel_reruns_the_job_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let script = example(&dir.path().join("job"));
    let monitor = Monitor::start(&sketchface::App::default(), vec![(script, dir.path().join("job/out"))], LiveOptions::default()).unwrap();
    let mut h = harness(monitor);
    step_until(&mut h, "the first run", |m| m.status()[0].phase == Phase::Ready);
    let first = h.state().status()[0].last.clone().unwrap();
    h.get_by_role_and_label(egui::accesskit::Role::Slider, "alpha").set_value_accesskit(5.0);
    h.step();
    step_until(&mut h, "the run with the new alpha", |m| m.status()[0].runs >= 2 && m.status()[0].phase == Phase::Ready);
    let s = &h.state().status()[0];
    let second = s.last.clone().unwrap();
    assert_eq!(second.redo, sketchface_live::Redo::Run);
    assert_eq!(s.overrides.number(sketchface_live::Step::Fit, "alpha"), Some(5.0));
    assert_eq!(second.job.f1_params.number("", "alpha", 0.0).unwrap(), 5.0);
    let norm = |w: &[f64]| w.iter().map(|x| x * x).sum::<f64>();
    assert!(norm(&second.result.weights) < norm(&first.result.weights), "a stiffer F1 must shrink the weights");
    // The final mesh still meets the strokes.
    assert!(second.result.regions.iter().all(|r| r.result.landmark_sq_px < 1e-3));
    // Back to the script's values.
    h.get_by_label("Back to the script's values").click();
    h.step();
    step_until(&mut h, "the run with the script's alpha", |m| m.status()[0].runs >= 3 && m.status()[0].phase == Phase::Ready);
    let third = h.state().status()[0].last.clone().unwrap();
    assert_eq!(third.result.weights, first.result.weights);
}

#[test]
fn picked_vertices_are_saved_into_the_rig_script_and_the_chain_follows() {
    let dir = tempfile::tempdir().unwrap();
    let job_dir = dir.path().join("job");
    let script = example(&job_dir);
    // The job imports a rig script of its own (not the shipped one).
    let text = std::fs::read_to_string(&script).unwrap();
    std::fs::write(&script, text.replace("import \"rigs/builtin\" as rig;", "import \"rig\" as rig;")).unwrap();
    let rig_script = job_dir.join("rig.rhai");
    let shipped = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts/rigs/builtin.rhai")).unwrap();
    std::fs::write(&rig_script, format!("{shipped}\nfn on_skin(c) {{ c.within = group(\"skin\"); c }}\n")).unwrap();
    let monitor = Monitor::start(&sketchface::App::default(), vec![(script, job_dir.join("out"))], LiveOptions::default()).unwrap();
    let mut h = harness(monitor);
    step_until(&mut h, "the first run", |m| m.status()[0].phase == Phase::Ready && m.viewport_rect().is_some());
    let first = h.state().status()[0].last.clone().unwrap();
    let brow = first.job.regions.iter().position(|r| r.name == "brow_l").unwrap();
    let chain = first.job.regions[brow].chain.vertices.clone();
    let wanted = [chain[0], chain[chain.len() / 2], chain[chain.len() - 1]];

    h.get_by_label("Pick").click();
    h.step();
    assert_eq!(h.state().tool, Tool::Pick);
    h.state_mut().region = Some("brow_l".into());
    h.step();
    let rect = h.state().viewport_rect().unwrap();
    let cam = &first.job.camera;
    let s = rect.width() / cam.width as f32;
    for &v in &wanted {
        let px = cam.project(&first.result.positions[v as usize]).0;
        let at = egui::pos2(rect.min.x + px.x as f32 * s, rect.min.y + px.y as f32 * s);
        h.hover_at(at);
        h.step();
        assert_eq!(h.state().hovered, Some(v), "hovering vertex {v}");
        h.step();
        h.get_by_label_contains(&format!("hover: vertex {v}"));
        h.drag_at(at);
        h.step();
        h.drop_at(at);
        h.step();
    }
    assert_eq!(h.state().picks["brow_l"], wanted.to_vec());
    h.get_by_label("Save picks into the rig script").click();
    h.step();
    h.get_by_label_contains("saved `brow_l`'s picks");
    let saved = std::fs::read_to_string(&rig_script).unwrap();
    let line = format!("fn brow_l() {{ on_skin(chain([{}, {}, {}], false)) }}", wanted[0], wanted[1], wanted[2]);
    assert!(saved.contains(&line), "{saved}");
    assert!(saved.contains("fn brow_r() { landmarks(\"brow_r\") }"), "the other regions are kept");
    // The watcher re-evaluates the script: the chain now runs through the picks.
    step_until(&mut h, "the run after saving", |m| m.status()[0].runs >= 2);
    let second = h.state().status()[0].last.clone().unwrap();
    assert_eq!(second.redo, sketchface_live::Redo::Script);
    let new = &second.job.regions[brow].chain.vertices;
    assert_eq!((new[0], *new.last().unwrap()), (wanted[0], wanted[2]));
    assert!(new.contains(&wanted[1]));
}

/// Issue 37: a stroke drawn in the monitor is saved in place whether it is
/// closed or open. Each region of the built-in job is drawn with the
/// mouse, the closed ones (mouth, eyes) as a loop that ends where it
/// began, as an artist draws a mouth; the file reads back with each
/// stroke as drawn, closed or open, and the other regions kept.
#[test]
fn closed_and_open_strokes_drawn_in_the_monitor_are_saved_in_place() {
    draw_every_region("builtin-surprise");
    let ict = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ict-facekit/generic_neutral_mesh.obj");
    if ict.is_file() || std::env::var("SKETCHFACE_ICT_DIR").is_ok() {
        draw_every_region("ict-surprised");
    } else {
        assert!(std::env::var("CI").map_or(true, |v| v != "true"), "ICT-FaceKit is missing in CI");
        eprintln!("SKIPPED (not in CI): ICT-FaceKit is missing; the ICT job was not drawn");
    }
}

fn draw_every_region(example_name: &str) {
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples").join(example_name);
    std::fs::create_dir_all(dir.path().join("job")).unwrap();
    for f in ["job.rhai", "strokes.svg"] {
        std::fs::copy(src.join(f), dir.path().join("job").join(f)).unwrap();
    }
    let script = dir.path().join("job/job.rhai");
    let svg = dir.path().join("job/strokes.svg");
    let monitor = Monitor::start(&sketchface::App::default(), vec![(script, dir.path().join("job/out"))], LiveOptions::default()).unwrap();
    let mut h = harness(monitor);
    step_until(&mut h, "the first run", |m| m.status()[0].phase == Phase::Ready && m.viewport_rect().is_some());
    let first = h.state().status()[0].last.clone().unwrap();
    h.get_by_label("Draw").click();
    h.step();
    let rect = h.state().viewport_rect().unwrap();
    let cam = first.job.camera.clone();
    let s = rect.width() / cam.width as f32;
    let registry = sketchface::App::default().registry().clone();
    let names: Vec<String> = first.job.regions.iter().map(|r| r.name.clone()).collect();
    for region in names.iter().map(String::as_str) {
        let old = first.job.regions.iter().find(|r| r.name == region).unwrap().stroke.clone();
        h.state_mut().region = Some(region.into());
        h.step();
        // The old stroke, 6 px higher; a closed one drawn back to its start.
        let mut pts: Vec<egui::Pos2> =
            old.points.iter().step_by(3).map(|p| egui::pos2(rect.min.x + p.x as f32 * s, rect.min.y + (p.y as f32 - 6.0) * s)).collect();
        if old.closed {
            pts.push(pts[0]);
        }
        h.hover_at(pts[0]);
        h.step();
        h.drag_at(pts[0]);
        h.step();
        for p in &pts[1..] {
            h.hover_at(*p);
            h.step();
        }
        h.drop_at(*pts.last().unwrap());
        h.step();
        h.get_by_label_contains(&format!("saved `{region}`"));
        let back = registry.sketch_source_for(&svg).unwrap().read(&svg).unwrap();
        let mine: Vec<_> = back.iter().filter(|b| b.region == region).collect();
        assert_eq!(mine.len(), 1, "{region}: {} strokes read back", mine.len());
        assert_eq!(mine[0].closed, old.closed, "{region}: closed {} read back", mine[0].closed);
        let mean_y = |v: &[sketchface_core::Vec2]| v.iter().map(|p| p.y).sum::<f64>() / v.len() as f64;
        let dy = mean_y(&old.points) - mean_y(&mine[0].points);
        assert!((dy - 6.0).abs() < 1.0, "{region}: saved {dy} px higher, not 6");
        for other in &names {
            assert!(back.iter().any(|b| &b.region == other), "{other} lost saving {region}");
        }
    }
}
