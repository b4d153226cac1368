//! End to end: the `sketchface` command on the built-in rig and on bad input.

mod support;

use support::{sketchface, validate_gltf};

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn info_json_describes_the_builtin_rig() {
    let out = sketchface(&["info", "builtin", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert!(v["vertices"].as_u64().unwrap() > 3000);
    assert!(v["faces"].as_u64().unwrap() > 3000);
    let shapes = v["shapes"].as_array().unwrap();
    assert!(shapes.len() >= 12);
    let jaw = shapes.iter().find(|s| s["name"] == "jawOpen").unwrap();
    assert!(jaw["moved_vertices"].as_u64().unwrap() > 100 && jaw["max_displacement"].as_f64().unwrap() > 1.0);
    assert_eq!(v["landmarks"]["mouth"]["closed"], true);
    let text = sketchface(&["info", "builtin"]);
    assert!(stdout(&text).contains("jawOpen") && stdout(&text).contains("mouth: "));
}

#[test]
fn convert_writes_a_valid_glb_and_an_obj_folder_that_read_back_the_same() {
    let dir = tempfile::tempdir().unwrap();
    let glb = dir.path().join("builtin.glb");
    let out = sketchface(&["convert", "builtin", glb.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let report = validate_gltf(&glb);
    assert_eq!(report.errors, 0, "glTF validator: {:?}", report.messages);

    let folder = dir.path().join("builtin_obj");
    let out = sketchface(&["convert", glb.to_str().unwrap(), folder.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(folder.join("neutral.obj").is_file() && folder.join("jawOpen.obj").is_file() && folder.join("rig.json").is_file());
    let a = sketchface(&["info", "builtin", "--json"]);
    let b = sketchface(&["info", folder.to_str().unwrap(), "--json"]);
    let (a, b): (serde_json::Value, serde_json::Value) =
        (serde_json::from_slice(&a.stdout).unwrap(), serde_json::from_slice(&b.stdout).unwrap());
    assert_eq!(a["vertices"], b["vertices"]);
    assert_eq!(a["landmarks"], b["landmarks"]);
    let shapes = |v: &serde_json::Value| {
        v["shapes"].as_array().unwrap().iter().map(|s| (s["name"].to_string(), s["moved_vertices"].as_u64().unwrap())).collect::<Vec<_>>()
    };
    let (sa, sb) = (shapes(&a), shapes(&b));
    assert_eq!(sa.iter().map(|s| &s.0).collect::<Vec<_>>(), sb.iter().map(|s| &s.0).collect::<Vec<_>>(), "shape order survives");
    // Deltas at the f32 noise threshold may fall either side after rounding to f32.
    for ((name, x), (_, y)) in sa.iter().zip(&sb) {
        assert!(x.abs_diff(*y) <= 5 + x / 50, "{name}: {x} vs {y} moved vertices");
    }
}

#[test]
fn monitor_without_the_feature_says_how_to_build_it() {
    let out = sketchface(&["monitor", "--help"]);
    assert!(out.status.success(), "{}", stderr(&out));
    if cfg!(feature = "monitor") {
        return;
    }
    let out = sketchface(&["monitor"]);
    assert!(!out.status.success());
    let e = stderr(&out);
    assert!(e.contains("built without the monitor") && e.contains("--features monitor"), "{e}");
}

#[test]
fn render_writes_a_png_of_the_face() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("face.png");
    let weights = dir.path().join("w.json");
    std::fs::write(&weights, r#"{"weights": {"jawOpen": 1.0}}"#).unwrap();
    let out = sketchface(&["render", "builtin", "--out", png.to_str().unwrap(), "--weights", weights.to_str().unwrap(), "--landmarks"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    // A whole RGB picture of the face: the background at the corner, the
    // lit skin (red above blue) at the centre.
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert!(info.width >= 256 && info.height >= 256, "{}x{}", info.width, info.height);
    let at = |x: u32, y: u32| &buf[((y * info.width + x) * 3) as usize..][..3];
    let (corner, centre) = (at(0, 0), at(info.width / 2, info.height / 2));
    assert_ne!(corner, centre);
    assert!(centre[0] > centre[2] + 20, "the centre is not skin: {centre:?}");
    std::fs::write(&weights, r#"{"weights": {"jawOpne": 1.0}}"#).unwrap();
    let out = sketchface(&["render", "builtin", "--out", png.to_str().unwrap(), "--weights", weights.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("no shape `jawOpne`") && stderr(&out).contains("w.json"), "{}", stderr(&out));
}

#[test]
fn bad_input_fails_cleanly_with_the_file_named() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_owned();
    std::fs::write(p("empty.obj"), "").unwrap();
    std::fs::write(p("junk.glb"), [0u8, 159, 146, 150, 1, 2, 3]).unwrap();
    std::fs::create_dir(p("rig")).unwrap();
    std::fs::write(p("rig/a.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["info".into(), p("nowhere")], "nowhere"),
        (vec!["info".into(), p("empty.obj")], "empty.obj: the file is empty"),
        (vec!["info".into(), p("junk.glb")], "junk.glb"),
        (vec!["info".into(), p("rig")], "no neutral mesh `neutral.obj`"),
        (vec!["info".into(), p("face.fbx")], "face.fbx"),
        (vec!["convert".into(), "builtin".into(), p("out.fbx")], "out.fbx: no mesh reader or writer"),
    ];
    for (args, want) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = sketchface(&args);
        assert!(!out.status.success(), "{args:?} should fail");
        let err = stderr(&out);
        assert!(err.contains(want) && err.starts_with("error:"), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
    assert!(!dir.path().join("out.fbx").exists(), "nothing half-written");
}

fn mouth_corner_targets(dir: &std::path::Path) -> (std::path::PathBuf, Vec<(u32, [f64; 3])>) {
    // The built-in rig's mouth corners, pulled up and out (a smile).
    let out = sketchface(&["info", "builtin", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let corners: Vec<u32> = v["landmarks"]["mouth"]["corners"].as_array().unwrap().iter().map(|c| c.as_u64().unwrap() as u32).collect();
    let rig = sketchface::builtin_rig().unwrap();
    let t: Vec<(u32, [f64; 3])> = corners
        .iter()
        .map(|&c| {
            let p = rig.neutral.positions[c as usize];
            (c, [p.x * 1.1, p.y + 0.5, p.z - 0.1])
        })
        .collect();
    let json = serde_json::json!({"targets": t.iter().map(|(c, p)| (c.to_string(), p)).collect::<std::collections::BTreeMap<_, _>>()});
    let path = dir.join("targets.json");
    std::fs::write(&path, json.to_string()).unwrap();
    (path, t)
}

#[test]
fn deform_runs_each_deformer_and_meets_the_constraints() {
    let dir = tempfile::tempdir().unwrap();
    let (targets, t) = mouth_corner_targets(dir.path());
    for deformer in ["deform.lse", "lse", "deform.arap"] {
        let out = dir.path().join(deformer);
        let o = sketchface(&[
            "deform",
            "builtin",
            "--targets",
            targets.to_str().unwrap(),
            "--deformer",
            deformer,
            "--roi",
            "face",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{deformer}: {}", stderr(&o));
        let mesh = sketchface_io_obj::read_obj(&out.join("result.obj")).unwrap().mesh;
        for (v, p) in &t {
            let got = mesh.positions[*v as usize];
            assert!((got - sketchface::core::Vec3::from(*p)).norm() < 1e-5, "{deformer}: vertex {v} at {got:?}, wanted {p:?}");
        }
        assert!(!out.join("weights.json").exists());
    }
    let out = dir.path().join("dmb");
    let o = sketchface(&[
        "deform",
        "builtin",
        "--targets",
        targets.to_str().unwrap(),
        "--deformer",
        "deform.dmb",
        "--param",
        "alpha=0.05",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let w: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("weights.json")).unwrap()).unwrap();
    let smile = w["weights"]["mouthSmile_L"].as_f64().unwrap();
    assert!(smile > 0.2 && smile <= 1.0, "a smile stroke raises mouthSmile_L: {smile}");
    assert!(w["weights"].as_object().unwrap().values().all(|x| (0.0..=1.0).contains(&x.as_f64().unwrap())));
}

#[test]
fn deform_rejects_bad_input_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let (targets, _) = mouth_corner_targets(dir.path());
    let t = targets.to_str().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_owned()
    };
    let far = write("far.json", r#"{"targets": {"99999999": [0, 0, 0]}}"#);
    let inf = write("inf.json", r#"{"targets": {"5": [1e999, 0, 0]}}"#);
    let junk = write("junk.json", "{\"targets\": {\"5\": [0, 0]}}");
    let key = write("key.json", r#"{"targets": {"mouth": [0, 0, 0]}}"#);
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--targets", &far, "--deformer", "lse"], "target vertex 99999999 is out of range"),
        (vec!["--targets", &inf, "--deformer", "lse"], "inf.json"),
        (vec!["--targets", &junk, "--deformer", "lse"], "junk.json:1"),
        (vec!["--targets", &key, "--deformer", "lse"], "`mouth` is not a vertex index"),
        (vec!["--targets", t, "--deformer", "lse", "--roi", "5..5"], "range 5..5 is empty"),
        (vec!["--targets", t, "--deformer", "lse", "--roi", "nose"], "nose"),
        (vec!["--targets", t, "--deformer", "smooth"], "unknown deformer `deform.smooth`"),
        (vec!["--targets", t, "--deformer", "lse", "--param", "laplacian=mean"], "`laplacian` is `mean`"),
        (vec!["--targets", t, "--deformer", "dmb", "--param", "aplha=1"], "unknown parameter `aplha`"),
    ];
    for (extra, want) in cases {
        let mut args = vec!["deform", "builtin"];
        args.extend(extra.iter());
        args.extend(["--out", o]);
        let r = sketchface(&args);
        assert!(!r.status.success(), "{args:?} should fail");
        let err = stderr(&r);
        assert!(err.contains(want) && !err.contains("panicked"), "{args:?}: {err}");
    }
    assert!(!out.join("result.obj").exists(), "nothing written on failure");
}

#[test]
fn demo_writes_every_output_and_the_result_glb_validates() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = sketchface(&["demo", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["result.obj", "result.glb", "weights.json", "report.json", "report.png", "strokes.svg"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    for r in report["regions"].as_array().unwrap() {
        assert!(r["result"]["landmark_sq_px"].as_f64().unwrap() < r["f1"]["landmark_sq_px"].as_f64().unwrap(), "{r}");
    }
    let v = validate_gltf(&out.join("result.glb"));
    assert_eq!(v.errors, 0, "{:?}", v.messages);
    // The glb carries the result as a morph target named `sketch`.
    let info = sketchface(&["info", out.join("result.glb").to_str().unwrap(), "--json"]);
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert!(info["shapes"].as_array().unwrap().iter().any(|s| s["name"] == "sketch"));
    // The strokes it wrote read back as the job's five regions.
    let strokes =
        sketchface::App::default().registry().clone().sketch_source("sketch.svg").unwrap().read(&out.join("strokes.svg")).unwrap();
    assert_eq!(strokes.len(), 5);
}

#[test]
fn run_writes_outputs_and_a_failed_run_keeps_them() {
    let dir = tempfile::tempdir().unwrap();
    let job = dir.path().join("job.rhai");
    std::fs::copy(support::root().join("examples/builtin-surprise/strokes.svg"), dir.path().join("strokes.svg")).unwrap();
    let text = std::fs::read_to_string(support::root().join("examples/builtin-surprise/job.rhai")).unwrap();
    std::fs::write(&job, &text).unwrap();
    let out = dir.path().join("out");
    let o = sketchface(&["run", job.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = std::fs::read(out.join("result.obj")).unwrap();
    // A broken edit: the error names the script, line and column; the outputs stay.
    std::fs::write(&job, text.replace("strategy: \"correspond.fast\",", "strategy: \"correspond.fast\" beta")).unwrap();
    let o = sketchface(&["run", job.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("job.rhai:") && err.contains("syntax error"), "{err}");
    let line = err.split("job.rhai:").nth(1).and_then(|s| s.split(':').next()).and_then(|n| n.parse::<usize>().ok()).unwrap_or(0);
    assert!(line > 5, "the error names the line: {err}");
    // A missing stroke file fails before writing anything.
    std::fs::write(&job, text.replace("strokes.svg", "gone.svg")).unwrap();
    let o = sketchface(&["run", job.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!o.status.success() && stderr(&o).contains("gone.svg"), "{}", stderr(&o));
    assert_eq!(std::fs::read(out.join("result.obj")).unwrap(), before, "earlier outputs are kept");
    // eval prints the paper's comparison.
    std::fs::write(&job, &text).unwrap();
    let o = sketchface(&["eval", job.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v[0]["regions"].as_array().unwrap().len(), 5);
}

#[test]
fn two_runs_into_one_folder_leave_one_whole_set() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(support::root().join("examples/builtin-surprise/strokes.svg"), dir.path().join("strokes.svg")).unwrap();
    let text = std::fs::read_to_string(support::root().join("examples/builtin-surprise/job.rhai")).unwrap();
    assert!(text.contains("alpha: 0.1"), "the example's alpha");
    // Two jobs that differ in every output: another alpha.
    let jobs = [dir.path().join("a.rhai"), dir.path().join("b.rhai")];
    std::fs::write(&jobs[0], &text).unwrap();
    std::fs::write(&jobs[1], text.replace("alpha: 0.1", "alpha: 2.0")).unwrap();
    let files = ["result.obj", "result.glb", "weights.json", "report.png"];
    let set = |out: &std::path::Path| files.iter().map(|f| std::fs::read(out.join(f)).unwrap()).collect::<Vec<_>>();
    let alpha = |out: &std::path::Path| {
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
        v["parameters"]["f1_params"]["alpha"].as_f64().unwrap()
    };
    // Each alone, for what its set is.
    let alone: Vec<Vec<Vec<u8>>> = jobs
        .iter()
        .enumerate()
        .map(|(k, job)| {
            let out = dir.path().join(format!("alone{k}"));
            let o = sketchface(&["run", job.to_str().unwrap(), "--out", out.to_str().unwrap()]);
            assert!(o.status.success(), "{}", stderr(&o));
            set(&out)
        })
        .collect();
    assert!((0..files.len()).all(|f| alone[0][f] != alone[1][f]), "the two jobs' outputs must differ");
    for round in 0..3 {
        let out = dir.path().join(format!("shared{round}"));
        let runs: Vec<std::process::Child> = jobs
            .iter()
            .map(|job| {
                support::cli()
                    .args(["run", job.to_str().unwrap(), "--out", out.to_str().unwrap()])
                    .stdout(std::process::Stdio::null())
                    .stderr(std::process::Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for r in runs {
            let o = r.wait_with_output().unwrap();
            assert!(o.status.success(), "{}", stderr(&o));
        }
        // Every file is the same run's: the one whose weights are there.
        let got = set(&out);
        let which = alone.iter().position(|a| a[2] == got[2]).expect("weights.json is neither run's");
        for (f, name) in files.iter().enumerate() {
            assert!(got[f] == alone[which][f], "round {round}: {name} is from the other run than weights.json");
        }
        assert_eq!(alpha(&out), [0.1, 2.0][which], "round {round}: report.json is from the other run");
    }
}

/// `sketchface watch JOB --out OUT --runs RUNS` with `env`, and its
/// stdout's lines as they come.
fn spawn_watch(
    job: &std::path::Path,
    out: &std::path::Path,
    runs: u32,
    env: &[(&str, &str)],
) -> (std::process::Child, std::sync::mpsc::Receiver<String>) {
    use std::io::BufRead;
    let mut child = support::cli()
        .args(["watch", job.to_str().unwrap(), "--out", out.to_str().unwrap(), "--runs", &runs.to_string()])
        .envs(env.iter().copied())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = std::io::BufReader::new(child.stdout.take().unwrap());
    std::thread::spawn(move || {
        for line in reader.lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    (child, rx)
}

#[test]
fn watch_reruns_on_saves_and_reports_broken_edits() {
    let dir = tempfile::tempdir().unwrap();
    let job = dir.path().join("job.rhai");
    let strokes = dir.path().join("strokes.svg");
    std::fs::copy(support::root().join("examples/builtin-surprise/job.rhai"), &job).unwrap();
    std::fs::copy(support::root().join("examples/builtin-surprise/strokes.svg"), &strokes).unwrap();
    let out = dir.path().join("out");
    let (mut child, lines) = spawn_watch(&job, &out, 3, &[]);
    let next = || lines.recv_timeout(std::time::Duration::from_secs(120)).expect("watch printed nothing");
    let first = next();
    assert!(first.contains("ok: Script"), "{first}");
    let weights = std::fs::read(out.join("weights.json")).unwrap();
    // Save by writing a temporary file and renaming it over (as editors do).
    let svg = std::fs::read_to_string(&strokes).unwrap();
    // The mouth's stroke moved 4 pixels up: a real stroke change.
    let start = svg.find("id=\"mouth\" points=\"").expect("the mouth's polyline") + "id=\"mouth\" points=\"".len();
    let end = start + svg[start..].find('"').unwrap();
    let moved: Vec<String> = svg[start..end]
        .split_whitespace()
        .map(|xy| {
            let (x, y) = xy.split_once(',').unwrap();
            format!("{x},{:.2}", y.parse::<f64>().unwrap() - 4.0)
        })
        .collect();
    let edited = format!("{}{}{}", &svg[..start], moved.join(" "), &svg[end..]);
    assert_ne!(edited, svg);
    std::fs::write(dir.path().join("strokes.svg.tmp"), &edited).unwrap();
    std::fs::rename(dir.path().join("strokes.svg.tmp"), &strokes).unwrap();
    let second = next();
    assert!(second.contains("ok: Strokes"), "{second}");
    // A half-saved file: reported, outputs kept.
    let report2 = std::fs::read(out.join("report.json")).unwrap();
    assert_ne!(std::fs::read(out.join("weights.json")).unwrap(), weights, "the moved stroke changed the weights");
    std::fs::write(&strokes, &svg[..svg.len() / 3]).unwrap();
    let third = next();
    assert!(third.contains("FAILED") && third.contains("strokes.svg"), "{third}");
    assert_eq!(std::fs::read(out.join("report.json")).unwrap(), report2);
    assert!(child.wait().unwrap().success());
}

#[test]
fn a_panic_is_an_error_naming_the_stage_and_input_and_watch_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let job = dir.path().join("job.rhai");
    let strokes = dir.path().join("strokes.svg");
    std::fs::copy(support::root().join("examples/builtin-surprise/job.rhai"), &job).unwrap();
    std::fs::copy(support::root().join("examples/builtin-surprise/strokes.svg"), &strokes).unwrap();
    // `run`: a non-zero exit and one error, no panic message.
    let o = support::cli()
        .args(["run", job.to_str().unwrap(), "--out", dir.path().join("out").to_str().unwrap()])
        .env("SKETCHFACE_FAILPOINT", "correspond")
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(err.contains("internal error") && err.contains("stage `correspond`") && err.contains("job.rhai"), "{err}");
    assert!(err.contains("please report") && !err.contains("panicked at"), "{err}");
    assert!(!dir.path().join("out/result.obj").exists());
    // `watch`: the panicking run is reported and the next save runs again;
    // once the fault is gone (the failpoint file emptied), the next runs clean.
    let failpoint = dir.path().join("failpoint");
    std::fs::write(&failpoint, "F2").unwrap();
    let fp = failpoint.to_str().unwrap();
    let (mut child, lines) = spawn_watch(&job, &dir.path().join("out"), 3, &[("SKETCHFACE_FAILPOINT_FILE", fp)]);
    let next = || lines.recv_timeout(std::time::Duration::from_secs(120)).expect("watch printed nothing");
    let first = next();
    assert!(first.contains("FAILED") && first.contains("internal error") && first.contains("stage `F2`"), "{first}");
    let svg = std::fs::read_to_string(&strokes).unwrap();
    std::fs::write(dir.path().join("strokes.svg.tmp"), svg.replace("id=\"mouth\"", "id=\"mouth\" class=\"again\"")).unwrap();
    std::fs::rename(dir.path().join("strokes.svg.tmp"), &strokes).unwrap();
    // The error's own lines (its fix), then the next run's.
    let second = (0..10).map(|_| next()).find(|l| l.contains("FAILED")).expect("watch went on to a second run");
    assert!(second.contains("stage `F2`"), "{second}");
    std::fs::write(&failpoint, "").unwrap();
    std::fs::write(dir.path().join("strokes.svg.tmp"), svg.replace("id=\"mouth\"", "id=\"mouth\" class=\"clean\"")).unwrap();
    std::fs::rename(dir.path().join("strokes.svg.tmp"), &strokes).unwrap();
    let third = (0..10).map(|_| next()).find(|l| l.contains("ok: ") || l.contains("FAILED")).expect("watch went on to a third run");
    // (A job that panicked is loaded afresh: a script run.)
    assert!(third.contains("ok: Script") && third.contains("within 0.000 px"), "the run after the fault was cleared: {third}");
    assert!(dir.path().join("out/weights.json").is_file(), "the clean run wrote no outputs");
    assert!(child.wait().unwrap().success());
}

/// The plugins' parameter declarations reach every place that shows them:
/// `plugins --json`, `script-defs`, and scripts/README.md's table (which
/// must be what `plugins --markdown` prints: regenerate it with that).
#[test]
fn parameters_are_documented_from_the_plugins_declarations() {
    let o = sketchface(&["plugins", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let all: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let find = |id: &str| all.as_array().unwrap().iter().find(|p| p["id"] == id).cloned().unwrap_or_else(|| panic!("{id} not listed"));
    let lse = find("deform.lse");
    let names: Vec<&str> = lse["params"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    for n in ["laplacian", "regularization", "refine", "falloff", "spread", "reach", "rim", "transforms", "precision"] {
        assert!(names.contains(&n), "deform.lse's `{n}` missing: {names:?}");
    }
    let falloff = lse["params"].as_array().unwrap().iter().find(|p| p["name"] == "falloff").unwrap();
    assert_eq!((falloff["kind"].as_str(), falloff["default"].as_f64(), falloff["min"].as_f64()), (Some("number"), Some(0.4), Some(0.0)));
    assert_eq!(find("fit.dmb")["params"][0]["name"], "alpha");
    assert_eq!(find("correspond.refine")["params"].as_array().unwrap().len(), 5);
    let defs = stdout(&sketchface(&["script-defs"]));
    assert!(defs.contains("deformer `deform.lse`") && defs.contains("//   reach: 0 to 1000"), "{defs}");
    let md = stdout(&sketchface(&["plugins", "--markdown"]));
    let readme = std::fs::read_to_string(support::root().join("scripts/README.md")).unwrap();
    let (begin, end) = ("<!-- parameters: begin (sketchface plugins --markdown) -->\n", "<!-- parameters: end -->");
    let table = readme.split_once(begin).and_then(|(_, rest)| rest.split_once(end)).map(|(t, _)| t).expect("scripts/README.md's markers");
    assert_eq!(table, md, "scripts/README.md's parameter table is stale: replace it with `sketchface plugins --markdown`");
}
