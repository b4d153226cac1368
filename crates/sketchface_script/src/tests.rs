use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use super::*;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn load(path: &Path) -> Result<LoadedJob> {
    load_job(path, Arc::new(AtomicBool::new(false)))
}

const STROKES: &str = r#"{"strokes": [{"region": "brow_l", "points": [[560, 380], [600, 370], [640, 380]]}]}"#;

/// A folder with [`STROKES`] as `s.json` and `script` as `job.rhai`.
fn job_folder(script: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "s.json", STROKES);
    let p = write(dir.path(), "job.rhai", script);
    (dir, p)
}

#[test]
fn a_job_script_imports_its_rig_script_and_builds_a_job() {
    let (_dir, p) = job_folder(
        r#"
        import "rigs/builtin" as rig;
        #{ rig: rig::rig(), camera: rig::camera(), lifting_surface: rig::skin(), roi: rig::roi(),
           strokes: "s.json", regions: [ #{ name: "brow_l", landmarks: rig::brow_l() } ],
           strategy: "fast", beta: 0.02, alpha: 0.1, depth: "rays" }
    "#,
    );
    let mut loaded = load(&p).unwrap();
    assert!(loaded.files.iter().any(|f| f.ends_with("scripts/rigs/builtin.rhai")), "{:?}", loaded.files);
    let registry = sketchface::App::default().registry().clone();
    let mut rigs = |path: &str, _: Option<&str>| -> Result<Arc<sketchface_core::Rig>> {
        assert_eq!(path, "builtin");
        Ok(Arc::new(sketchface::builtin_rig()?))
    };
    let job = build_job(&mut loaded, &registry, &mut rigs).unwrap();
    assert_eq!(job.regions.len(), 1);
    assert_eq!(job.strategy, "correspond.fast");
    assert_eq!(job.regions[0].stroke.points.len(), 3);
    assert!(loaded.files.iter().any(|f| f.ends_with("s.json")));
}

#[test]
fn numbers_may_be_written_as_integers() {
    let (dir, p) = job_folder(
        r#"
        import "rigs/builtin" as rig;
        #{ rig: rig::rig(), camera: rig::camera(), strokes: "s.json",
           regions: [ #{ name: "brow_l", landmarks: rig::brow_l() } ],
           alpha: 1, beta: 0, sparsity: 2, falloff: 1, spread: 0, min_gap: 0, repair: 3 }
    "#,
    );
    let mut loaded = load(&p).unwrap();
    let registry = sketchface::App::default().registry().clone();
    let job = build_job(&mut loaded, &registry, &mut |_: &str, _: Option<&str>| Ok(Arc::new(sketchface::builtin_rig()?))).unwrap();
    let number = |params: &sketchface_core::Params, key: &str| params.number("test", key, f64::NAN).unwrap();
    assert_eq!(number(&job.deformer_params, "falloff"), 1.0);
    assert_eq!(number(&job.deformer_params, "spread"), 0.0);
    assert_eq!(number(&job.f1_params, "alpha"), 1.0);
    assert_eq!(number(&job.f1_params, "sparsity"), 2.0);
    assert_eq!(job.min_gap, 0.0);
    assert_eq!(job.repair, 3);
    // A number that is neither is still refused.
    let bad = write(dir.path(), "bad.rhai", &std::fs::read_to_string(&p).unwrap().replace("spread: 0", "spread: \"wide\""));
    assert!(load(&bad).is_err());
}

#[test]
fn each_step_takes_its_plugin_and_parameters_as_a_map() {
    let (dir, p) = job_folder(
        r#"
        import "rigs/builtin" as rig;
        #{ rig: rig::rig(), camera: rig::camera(), strokes: "s.json",
           regions: [ #{ name: "brow_l", landmarks: rig::brow_l() } ],
           falloff: 0.2, beta: 0.05,
           strategy: #{ id: "correspond.refine", rounds: 12, seeds: 4 },
           fit: #{ alpha: 0.3, prior: "plain" },
           deformer: #{ id: "lse", falloff: 0.7, reach: 4, rim: 2, precision: "f64", transforms: true } }
    "#,
    );
    let registry = sketchface::App::default().registry().clone();
    let mut rigs = |_: &str, _: Option<&str>| -> Result<Arc<sketchface_core::Rig>> { Ok(Arc::new(sketchface::builtin_rig()?)) };
    let job = build_job(&mut load(&p).unwrap(), &registry, &mut rigs).unwrap();
    let number = |params: &sketchface_core::Params, key: &str| params.number("test", key, f64::NAN).unwrap();
    assert_eq!((job.strategy.as_str(), job.fit.as_str(), job.deformer.as_str()), ("correspond.refine", "fit.dmb", "deform.lse"));
    assert_eq!((number(&job.strategy_params, "rounds"), number(&job.strategy_params, "seeds")), (12.0, 4.0));
    // The flat key is an alias; the map's own value wins.
    assert_eq!(number(&job.strategy_params, "beta"), 0.05);
    assert_eq!(number(&job.deformer_params, "falloff"), 0.7);
    assert_eq!((number(&job.deformer_params, "reach"), number(&job.deformer_params, "rim")), (4.0, 2.0));
    assert_eq!(job.deformer_params.text("test", "precision", "").unwrap(), "f64");
    assert_eq!(number(&job.f1_params, "alpha"), 0.3);
    assert_eq!(job.f1_params.text("test", "prior", "").unwrap(), "plain");
    // A misspelt parameter names the nearest the plugin declares; a value
    // out of its range names the range; an unknown id lists the known.
    let text = std::fs::read_to_string(&p).unwrap();
    for (from, to, want) in [
        ("reach: 4", "raech: 4", "unknown parameter `raech`"),
        ("reach: 4", "raech: 4", "did you mean `reach`?"),
        ("rounds: 12", "rounds: 1.5", "0 to 100 (whole)"),
        ("prior: \"plain\"", "prior: \"sparse\"", "animator | plain"),
        ("id: \"lse\"", "id: \"deform.nope\"", "unknown deformer `deform.nope`"),
        ("reach: 4", "reach: [4]", "must be a number, true/false or text"),
    ] {
        let bad = write(dir.path(), "bad.rhai", &text.replace(from, to));
        let e = load(&bad).and_then(|mut l| build_job(&mut l, &registry, &mut rigs)).err().unwrap().to_string();
        assert!(e.contains(want) && e.contains("bad.rhai"), "{to}: {e}");
    }
    // A flat alias the chosen plugin does not take is refused too.
    let bad = write(
        dir.path(),
        "bad.rhai",
        &text.replace("id: \"lse\"", "id: \"arap\"").replace("reach: 4, rim: 2, precision: \"f64\", transforms: true", "iterations: 3"),
    );
    let e = load(&bad).and_then(|mut l| build_job(&mut l, &registry, &mut rigs)).err().unwrap().to_string();
    assert!(e.contains("deform.arap") && e.contains("unknown parameter `falloff`"), "{e}");
}

#[test]
fn broken_scripts_give_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("syntax.rhai", "let x = ;\n", "syntax.rhai:1:"),
        ("runtime.rhai", "let a = 1;\nlet b = a + \"x\" * 2;\n", "runtime.rhai:2:"),
        ("forever.rhai", "let i = 0;\nloop { i += 1; }\n", "operations"),
        ("huge.rhai", "let a = [];\na.pad(1000000, 0);\na\n", "too large"),
        ("missing.rhai", "import \"rigs/nope\" as r;\n#{}\n", "scripts/"),
        ("notajob.rhai", "42\n", "not a job"),
    ];
    for (name, text, want) in cases {
        let p = write(dir.path(), name, text);
        let e = load(&p).unwrap_err().to_string();
        assert!(e.contains(want), "{name}: {e}");
    }
    // An import that escapes the job's folder to a script that exists is
    // refused by the folder guard, not for being missing.
    write(dir.path(), "outside.rhai", "fn f() { 1 }\n");
    std::fs::create_dir_all(dir.path().join("job")).unwrap();
    let p = write(&dir.path().join("job"), "escape.rhai", "import \"../outside\" as r;\n#{}\n");
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("escape.rhai") && e.contains("is outside the job's folder and the project's scripts/ folder"), "{e}");
}

#[test]
fn bad_jobs_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "s.json", STROKES);
    let registry = sketchface::App::default().registry().clone();
    let mut rigs = |_: &str, _: Option<&str>| -> Result<Arc<sketchface_core::Rig>> { Ok(Arc::new(sketchface::builtin_rig()?)) };
    // A slip: `brow_L` for `brow_l` beside a good brow_r.
    write(
        dir.path(),
        "t.json",
        r#"{"strokes": [{"region": "brow_r", "points": [[400, 380], [440, 370], [480, 380]]}, {"region": "brow_L", "points": [[560, 380], [600, 370], [640, 380]]}]}"#,
    );
    let cases = [
        (
            r#"#{ rig: builtin_rig(), camera: camera_preset("builtin"), regions: [ #{ name: "brow_l", landmarks: landmarks("brow_left") } ], strokes: "s.json" }"#,
            "landmark set `brow_left`",
        ),
        (
            r#"#{ rig: builtin_rig(), camera: camera_preset("builtin"), regions: [ #{ name: "brow_l", landmarks: landmarks("brow_l") } ], strokes: "nope.svg" }"#,
            "nope.svg",
        ),
        (
            r#"#{ rig: builtin_rig(), camera: camera_preset("builtin"), regions: [ #{ name: "brow_l", landmarks: landmarks("brow_l") } ], strokes: "../../etc/hosts" }"#,
            "outside the job's folder",
        ),
        (
            r#"#{ rig: builtin_rig(), camera: camera_preset("builtin"), regions: [ #{ name: "mouth", landmarks: landmarks("mouth") } ], strokes: "s.json" }"#,
            // brow_l's stroke is not this job's (a note); mouth has none.
            "region `mouth` has no stroke",
        ),
        (
            r#"#{ rig: builtin_rig(), camera: camera_preset("builtin"), regions: [ #{ name: "brow_r", landmarks: landmarks("brow_r") }, #{ name: "brow_l", landmarks: landmarks("brow_l") } ], strokes: "t.json" }"#,
            "did you mean `brow_l`",
        ),
        (r#"#{ rig: builtin_rig(), camera: camera_preset("sideways"), regions: [], strokes: "s.json" }"#, "unknown camera preset"),
        (r#"#{ rig: builtin_rig(), camera: camera_preset("builtin"), regions: [], strategy: "magic" }"#, "correspond.magic"),
        (
            r#"#{ rig: builtin_rig(), camera: camera_preset("builtin"), regions: [ #{ name: "brow_l", landmarks: landmarks("brow_l") } ], strokes: "s.json", min_gap: 1.5 }"#,
            "min_gap: 1.5 is outside 0..1",
        ),
        (
            r#"#{ rig: builtin_rig(), camera: camera_preset("builtin"), regions: [ #{ name: "brow_l", landmarks: landmarks("brow_l") } ], strokes: "s.json", repair: 2.5 }"#,
            "repair: 2.5 is not a whole number of rings",
        ),
    ];
    for (k, (text, want)) in cases.iter().enumerate() {
        let p = write(dir.path(), &format!("job{k}.rhai"), text);
        let mut loaded = load(&p).unwrap();
        let e = build_job(&mut loaded, &registry, &mut rigs).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains(want), "case {k}: {e}");
    }
}

#[test]
fn definitions_list_the_api() {
    let d = definitions();
    for f in ["builtin_rig", "ict_rig", "landmarks", "chain", "loop_with_corners", "range", "group", "camera_preset"] {
        assert!(d.contains(&format!("fn {f}(")), "{f} missing from:\n{d}");
    }
}

#[test]
fn bad_picks_name_the_region_and_the_pick() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "s.json", STROKES);
    let registry = sketchface::App::default().registry().clone();
    let builtin = Arc::new(sketchface::builtin_rig().unwrap());
    let brow = &builtin.landmarks["brow_l"].vertices;
    let (a, b, c, far) = (brow[0], brow[1], brow[3], builtin.landmarks["mouth"].vertices[0]);
    let mut rigs = |_: &str, _: Option<&str>| -> Result<Arc<sketchface_core::Rig>> { Ok(builtin.clone()) };
    let job = |landmarks: &str| {
        format!(
            r#"let c = {landmarks}; #{{ rig: builtin_rig(), camera: camera_preset("builtin"), regions: [ #{{ name: "brow_l", landmarks: c }} ], strokes: "s.json" }}"#
        )
    };
    let cases = [
        (job(&format!("chain([{a}, {b}, {b}, {c}], false)")), format!("picks entry 2 repeats vertex {b} (entry 1)")),
        (job(&format!("chain([{a}, -4], false)")), "picks entry 1 is vertex -4, outside the rig's 0..".to_owned()),
        (job(&format!("chain([{a}, 2.5], false)")), "picks entry 1 is 2.5, not a vertex index".to_owned()),
        (job(&format!("chain([{a}, \"x\"], false)")), "picks entry 1 is \"x\", not a vertex index".to_owned()),
        (job(&format!("chain([{a}, 99999999], false)")), "picks entry 1 is vertex 99999999, outside".to_owned()),
        (job(&format!("chain([{a}, {b}], true)")), "a closed chain needs at least 3".to_owned()),
        (
            format!(
                r#"let c = chain([{a}, {far}], false); c.within = #{{ vertices: [{a}, {far}] }}; #{{ rig: builtin_rig(), camera: camera_preset("builtin"), regions: [ #{{ name: "brow_l", landmarks: c }} ], strokes: "s.json" }}"#
            ),
            format!("no path along mesh edges from vertex {a} to {far}"),
        ),
        (job(&format!("#{{ vertices: [{a}, {b}, {a}], closed: false }}")), format!("vertices entry 2 repeats vertex {a} (entry 0)")),
        (job(&format!("#{{ vertices: [{a}, {b}, {c}], closed: false, corners: [-1] }}")), "corners entry 0 is vertex -1".to_owned()),
    ];
    for (k, (text, want)) in cases.iter().enumerate() {
        let p = write(dir.path(), &format!("pick{k}.rhai"), text);
        let e = match load(&p).and_then(|mut l| build_job(&mut l, &registry, &mut rigs).map(|_| ())) {
            Ok(()) => panic!("case {k} was accepted: {text}"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(want), "case {k}: {e}");
        assert!(e.contains("region `brow_l`"), "case {k} does not name the region: {e}");
    }
}

#[test]
fn a_stroke_file_shared_with_other_jobs_is_a_note_not_an_error() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "shared.json",
        r#"{"strokes": [{"region": "brow_l", "points": [[560, 380], [600, 370], [640, 380]]}, {"region": "mouth", "points": [[450, 600], [512, 620], [570, 600]]}]}"#,
    );
    let p = write(
        dir.path(),
        "job.rhai",
        r#"#{ rig: builtin_rig(), camera: camera_preset("builtin"), regions: [ #{ name: "brow_l", landmarks: landmarks("brow_l") } ], strokes: "shared.json" }"#,
    );
    let registry = sketchface::App::default().registry().clone();
    let mut rigs = |_: &str, _: Option<&str>| -> Result<Arc<sketchface_core::Rig>> { Ok(Arc::new(sketchface::builtin_rig()?)) };
    let mut loaded = load(&p).unwrap();
    let job = build_job(&mut loaded, &registry, &mut rigs).unwrap();
    assert_eq!(job.regions.len(), 1);
    let notes = &job.regions[0].notes;
    assert!(notes.iter().any(|n| n.contains("region `mouth`") && n.contains("not used")), "{notes:?}");
}

#[test]
fn a_misspelt_key_names_the_nearest() {
    let job = |extra: &str| {
        format!(
            r#"#{{ rig: builtin_rig(), camera: camera_preset("builtin"), strokes: "s.json",
               regions: [ #{{ name: "brow_l", landmarks: landmarks("brow_l"){extra} }} ], alpha: 0.1 }}"#
        )
    };
    let (_dir, p) = job_folder(&job("").replace("alpha: 0.1", "falof: 0.2"));
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("unknown key `falof`") && e.contains("did you mean `falloff`?") && e.contains("job.rhai"), "{e}");
    // Inside a region, too; a key far from every known one gets the list.
    let (_dir, p) = job_folder(&job(", partail: true"));
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("unknown key `partail`") && e.contains("`partial`"), "{e}");
    let (_dir, p) = job_folder(&job("").replace("alpha: 0.1", "zzzzzzzz: 1"));
    let e = load(&p).unwrap_err().to_string();
    assert!(e.contains("unknown key `zzzzzzzz`") && !e.contains("did you mean") && e.contains("`falloff`"), "{e}");
}
