//! `sketchface rig init` on rigs it has never seen: the built-in head as a
//! bare OBJ folder (no landmarks, no groups), the same head in metres as a
//! glb, and ICT-FaceKit without its landmark file. The found chains lie
//! close to the hand-made ones, and a job on the generated script recovers
//! a known expression about as well as on the hand-made script.

mod support;

use sketchface::core::progress::NoProgress;
use sketchface::core::{Camera, LandmarkSet, Rig, RigReadOptions, Vec2, Vec3};

use support::jobs::{REGIONS, chains, mean_distance, recover, rig_init, write_job};

fn point_segment_3d(p: &Vec3, a: &Vec3, b: &Vec3) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-300)).clamp(0.0, 1.0);
    (a + t * ab - p).norm()
}

/// Per region: how far the found chain is from the hand-made one, in
/// pixels of the hand-made job's camera and in millimetres.
fn compare(rig: &Rig, found: &[(String, LandmarkSet)], real: &[(String, LandmarkSet)], camera: &Camera) -> Vec<(String, f64, f64)> {
    let _ = point_segment_3d;
    let p = &rig.neutral.positions;
    let mm = rig.unit.metres() * 1000.0;
    REGIONS
        .iter()
        .map(|name| {
            let f = &found.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("{name} not found")).1;
            let r = &real.iter().find(|(n, _)| n == name).unwrap().1;
            let f3: Vec<Vec3> = f.vertices.iter().map(|&v| p[v as usize]).collect();
            let r3: Vec<Vec3> = r.vertices.iter().map(|&v| p[v as usize]).collect();
            let f2: Vec<Vec2> = f3.iter().map(|q| camera.project(q).0).collect();
            let r2: Vec<Vec2> = r3.iter().map(|q| camera.project(q).0).collect();
            let closed = r.closed && f.closed;
            let (px, d) = (mean_distance(&f2, &r2, closed), mean_distance(&f3, &r3, closed) * mm);
            eprintln!(
                "{name:7} found {:3} vertices, hand-made {:3}: mean {px:6.2} px, {d:6.2} mm apart",
                f.vertices.len(),
                r.vertices.len()
            );
            ((*name).to_owned(), px, d)
        })
        .collect()
}

#[test]
fn the_builtin_head_as_a_bare_obj_folder_and_as_a_glb_in_metres() {
    let dir = tempfile::tempdir().unwrap();
    let builtin = sketchface::builtin_rig().unwrap();
    let mut bare = builtin.clone();
    bare.landmarks.clear();
    bare.groups.clear();
    let folder = dir.path().join("bare");
    sketchface::save_rig(&sketchface::App::default().registry().clone(), &bare, &folder, &NoProgress).unwrap();
    let script = rig_init(dir.path(), "bare", &[]);
    assert!(script.contains("fn rig() { rig(\"bare\") }"), "{script}");
    for f in ["rig", "camera", "skin", "roi", "mouth", "eye_l", "eye_r", "brow_l", "brow_r"] {
        assert!(script.contains(&format!("fn {f}(")), "{f} missing:\n{script}");
    }
    let found_job = write_job(dir.path(), "found", "rig_found");
    let real_job = write_job(dir.path(), "real", "rigs/builtin");
    let (found, _) = chains(&found_job, &builtin);
    let (real, camera) = chains(&real_job, &builtin);
    let gaps = compare(&builtin, &found, &real, &camera);
    // Measured: eyes 1.0 px (0.3 mm: the lid loops), brows 19.2 px (6.6
    // mm: the ridge of the brow shapes' motion lies above the hand-made
    // brow line), the mouth 18.5 px (4.6 mm: found is the lip line where
    // the lips meet; hand-made the outer lip loop).
    for (name, px, _) in &gaps {
        let limit = if name.starts_with("eye") { 3.0 } else { 25.0 };
        assert!(*px < limit, "{name}: {px} px from the hand-made chain");
    }
    let face = &builtin.groups["face"];
    let truth = [("mouthSmile_L", 0.7), ("mouthSmile_R", 0.5), ("jawOpen", 0.3), ("eyeBlink_L", 0.6), ("browUp_R", 0.8)];
    let on_found = recover(&found_job, &truth, face);
    let on_real = recover(&real_job, &truth, face);
    eprintln!("mean 3D error over the face: {on_found:.4} cm on the generated script, {on_real:.4} cm on the hand-made one");
    assert!(on_found <= 1.5 * on_real + 0.01, "generated {on_found} vs hand-made {on_real}");

    // The same head in metres as a glb: the same vertices are found.
    let metres = bare
        .transformed(0.01, Vec3::new(0.0, 1.6, 0.0))
        .unwrap()
        .with_unit(sketchface::core::LengthUnit::Metre, sketchface::core::UnitSource::Declared);
    sketchface::save_rig(&sketchface::App::default().registry().clone(), &metres, &dir.path().join("head.glb"), &NoProgress).unwrap();
    let sub = dir.path().join("glb");
    std::fs::create_dir(&sub).unwrap();
    std::fs::rename(dir.path().join("head.glb"), sub.join("head.glb")).unwrap();
    let glb_script = rig_init(&sub, "head.glb", &[]);
    assert!(glb_script.contains("unit m"), "{glb_script}");
    // glTF carries triangles, so walks may take other diagonals than on the
    // quads: the chains are compared by place, in pixels, not by vertex.
    let glb_job = write_job(&sub, "found", "rig_found");
    let glb_rig = sketchface::load_rig(
        &sketchface::App::default().registry().clone(),
        sub.join("head.glb").to_str().unwrap(),
        &RigReadOptions::default(),
        &NoProgress,
    )
    .unwrap();
    let (glb_found, glb_camera) = chains(&glb_job, &glb_rig);
    let (found_here, found_camera) = chains(&found_job, &builtin);
    let f_cm: Vec<(String, LandmarkSet)> = found_here.clone();
    for name in REGIONS {
        let a: Vec<Vec2> = f_cm
            .iter()
            .find(|(n, _)| n == name)
            .unwrap()
            .1
            .vertices
            .iter()
            .map(|&v| found_camera.project(&builtin.neutral.positions[v as usize]).0)
            .collect();
        let set = &glb_found.iter().find(|(n, _)| n == name).unwrap().1;
        let b: Vec<Vec2> = set.vertices.iter().map(|&v| glb_camera.project(&glb_rig.neutral.positions[v as usize]).0).collect();
        let d = mean_distance(&a, &b, set.closed);
        eprintln!("{name}: the glb in metres finds it {d:.2} px from the OBJ folder in cm");
        // Measured 0.2-1.8 px: the glb's triangles give the walks other
        // diagonals than the quads.
        assert!(d < 2.5, "{name}: {d} px between the cm and m rigs' chains");
    }
    let on_glb = recover(&glb_job, &truth, face);
    eprintln!("on the glb in metres: {on_glb:.6} m (cm run: {on_found:.6} cm)");
    assert!(on_glb < 1.5 * 0.01 * on_real + 1e-4, "metres {on_glb} m vs hand-made {on_real} cm");
}

#[test]
fn ict_without_its_landmark_file() {
    let Some(ict) = support::ict_dir() else { return };
    // The ICT folder is read-only here: link its OBJ files into a folder of
    // our own (without vertex_indices.json, which rig init never reads).
    let dir = tempfile::tempdir().unwrap();
    let rigdir = dir.path().join("ict");
    std::fs::create_dir(&rigdir).unwrap();
    for e in std::fs::read_dir(&ict).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "obj") {
            std::os::unix::fs::symlink(&p, rigdir.join(p.file_name().unwrap())).unwrap();
        }
    }
    let t = std::time::Instant::now();
    let script = rig_init(dir.path(), "ict", &["--neutral", "generic_neutral_mesh.obj"]);
    eprintln!("rig init on ICT, end to end: {:.2} s", t.elapsed().as_secs_f64());
    assert!(script.contains("fn rig() { rig(\"ict\", \"generic_neutral_mesh.obj\") }"));
    let opts = RigReadOptions { neutral: Some("generic_neutral_mesh.obj".into()), ..Default::default() };
    let rig = sketchface::load_rig(&sketchface::App::default().registry().clone(), rigdir.to_str().unwrap(), &opts, &NoProgress).unwrap();
    let found_job = write_job(dir.path(), "found", "rig_found");
    let real_job = write_job(dir.path(), "real", "rigs/ict");
    let (found, _) = chains(&found_job, &rig);
    let (real, camera) = chains(&real_job, &rig);
    let gaps = compare(&rig, &found, &real, &camera);
    // Measured: eyes 0.66 px (0.25 mm), brows 12.8 px (4.1 mm: the ridge of
    // the brow shapes' motion), the mouth 21.4 px (6.6 mm: the lip line as
    // the front camera sees it, against the hand-made outer lip loop).
    for (name, px, _) in &gaps {
        let limit = if name.starts_with("eye") { 3.0 } else { 40.0 };
        assert!(*px < limit, "{name}: {px} px from the hand-made chain");
    }
    let face: Vec<u32> = (0..9409).collect();
    let truth = [
        ("mouthSmile_L", 0.6),
        ("mouthSmile_R", 0.6),
        ("jawOpen", 0.25),
        ("eyeBlink_R", 0.5),
        ("browInnerUp_L", 0.7),
        ("browInnerUp_R", 0.7),
    ];
    let on_found = recover(&found_job, &truth, &face);
    let on_real = recover(&real_job, &truth, &face);
    eprintln!("mean 3D error over the face area: {on_found:.4} cm on the generated script, {on_real:.4} cm on the hand-made one");
    // Measured 0.048 cm against 0.051 cm on the hand-made chains (issue 36:
    // the chains on the lines artists draw; it was 0.288 against 0.150 with
    // the first ring out from the mouth's hole). See BENCHMARKS.md.
    assert!(on_found < 0.35 && on_found < 2.5 * on_real, "generated {on_found} vs hand-made {on_real}");

    // Issue 36, item 6: strokes drawn along the lines an artist draws,
    // found independently of rig init (the Multi-PIE landmarks: the inner
    // lip contour 60..67 where the lips meet, the lid margins, the brows),
    // solved with the chains rig init wrote. All five regions: within 0.7
    // mm on a 30 cm head (measured 0.32, 0.16 with chains on those lines:
    // the written brows, the ridge of the brow shapes' motion, lie 4 mm
    // above ICT's brow landmarks). The mouth and eyes: within 1.3 times the
    // error of chains on those lines, plus 0.1 mm.
    let script = |name: &str, import: &str, regions: &[(&str, &str)]| {
        let path = dir.path().join(format!("{name}.rhai"));
        let list: Vec<String> = regions.iter().map(|(r, c)| format!("#{{ name: \"{r}\", landmarks: {c} }}")).collect();
        std::fs::write(
            &path,
            format!(
                "import \"{import}\" as rig;\nfn lip_line() {{ let l = rig::lm(); rig::on_face(loop_with_corners(rig::picks(60, 8), [l[60], l[64]])) }}\n#{{ rig: rig::rig(), camera: rig::camera(), lifting_surface: rig::skin(), roi: rig::roi(), strokes: \"{name}.svg\", regions: [{}] }}\n",
                list.join(", ")
            ),
        )
        .unwrap();
        path
    };
    let five = [
        ("mouth", "lip_line()"),
        ("eye_l", "rig::eye_l()"),
        ("eye_r", "rig::eye_r()"),
        ("brow_l", "rig::brow_l()"),
        ("brow_r", "rig::brow_r()"),
    ];
    let lines_job = script("lines", "rigs/ict", &five);
    let lines3_job = script("lines3", "rigs/ict", &five[..3]);
    let found3_job = {
        let path = dir.path().join("found3.rhai");
        let text = std::fs::read_to_string(&found_job)
            .unwrap()
            .replace(", #{ name: \"brow_l\", landmarks: rig::brow_l() }, #{ name: \"brow_r\", landmarks: rig::brow_r() }", "")
            .replace("found.svg", "found3.svg");
        std::fs::write(&path, text).unwrap();
        path
    };
    let (lines, lines_camera) = chains(&lines_job, &rig);
    let _ = compare(&rig, &found, &lines, &lines_camera);
    let norm = 15.0 / rig.face_size();
    for (name, weights) in [
        ("the expression above", &truth[..]),
        ("a dropped jaw", &[("jawOpen", 0.45)][..]),
        (
            "a frown and a wink",
            &[("browDown_L", 0.6), ("browDown_R", 0.6), ("eyeBlink_L", 0.8), ("mouthFrown_L", 0.5), ("mouthFrown_R", 0.5)][..],
        ),
    ] {
        let (with_found, neutral) = support::jobs::recover_drawn(&found_job, &lines, &lines_camera, weights, &face);
        let (with_lines, _) = support::jobs::recover_drawn(&lines_job, &lines, &lines_camera, weights, &face);
        let (a, b) = (with_found * 10.0 * norm, with_lines * 10.0 * norm);
        let (f3, _) = support::jobs::recover_drawn(&found3_job, &lines, &lines_camera, weights, &face);
        let (l3, _) = support::jobs::recover_drawn(&lines3_job, &lines, &lines_camera, weights, &face);
        eprintln!(
            "ICT, {name} drawn on the lines artists draw: {a:.3} mm on a 30 cm head with the written chains, {b:.3} mm with chains on those lines (neutral {:.3}); mouth and eyes alone {:.3} against {:.3} mm",
            neutral * 10.0 * norm,
            f3 * 10.0 * norm,
            l3 * 10.0 * norm,
        );
        assert!(a <= 0.7, "{name}: {a} mm with the written chains (chains on the lines {b} mm)");
        // (Plus 0.1 mm: against 0.01 mm, 1.3 times is rounding.)
        let (f3, l3) = (f3 * 10.0 * norm, l3 * 10.0 * norm);
        assert!(f3 <= 1.3 * l3 + 0.1, "{name}: mouth and eyes {f3} mm with the written chains against {l3} mm");
    }
}

#[test]
fn the_own_rig_example_runs_in_its_three_commands() {
    let dir = tempfile::tempdir().unwrap();
    let example = support::root().join("examples/own-rig");
    for f in ["job.rhai", "strokes.svg", "truth.json"] {
        std::fs::copy(example.join(f), dir.path().join(f)).unwrap();
    }
    let run = |args: &[&str]| {
        let out = support::cli().args(args).current_dir(dir.path()).output().unwrap();
        assert!(out.status.success(), "{args:?}:\n{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    run(&["convert", "builtin", "face.glb", "--to-unit", "m"]);
    run(&["rig", "init", "face.glb", "--out", "face.rhai", "--preview", "chains.png"]);
    run(&["render", "--job", "job.rhai", "--out", "render.png"]);
    run(&["run", "job.rhai", "--out", "out"]);
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.path().join("out/report.json")).unwrap()).unwrap();
    assert_eq!(report["parameters"]["unit"], "m");
    for r in report["regions"].as_array().unwrap() {
        let sq = r["result"]["landmark_sq_px"].as_f64().unwrap();
        assert!(sq < 5.0, "{}: landmarks {sq} px² from their stroke points", r["name"]);
    }
    // The result against the expression the strokes were drawn from.
    let rig = sketchface::load_rig(
        &sketchface::App::default().registry().clone(),
        dir.path().join("face.glb").to_str().unwrap(),
        &RigReadOptions::default(),
        &NoProgress,
    )
    .unwrap();
    let truth: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.path().join("truth.json")).unwrap()).unwrap();
    let map: std::collections::BTreeMap<String, f64> = serde_json::from_value(truth["weights"].clone()).unwrap();
    let posed = rig.evaluate(&rig.weights_from_map(&map).unwrap());
    let result = sketchface_io_obj::read_obj(&dir.path().join("out/result.obj")).unwrap().mesh;
    let (mean, _) = sketchface::eval::error_3d(&result.positions, &posed, None);
    let (neutral, _) = sketchface::eval::error_3d(&rig.neutral.positions, &posed, None);
    eprintln!("own-rig example: mean error {:.3} mm (neutral {:.3} mm)", mean * 1e3, neutral * 1e3);
    assert!(mean < 0.3 * neutral, "the result ({mean} m) is not much closer to the truth than the neutral ({neutral} m)");
}

/// Issue 36: which way the face looks is found, never assumed. The
/// built-in head turned 180 and 90 degrees about +Y in its file: `info`
/// says where it looks, `rig init` finds the same chains on the same
/// vertices with `l` and `r` the character's own sides, its camera in
/// front of the face, and a known expression comes back as well as on the
/// head as built.
#[test]
fn the_builtin_head_turned_in_its_file_is_found_facing_where_it_looks() {
    let dir = tempfile::tempdir().unwrap();
    let mut bare = sketchface::builtin_rig().unwrap();
    bare.landmarks.clear();
    bare.groups.clear();
    let face = sketchface::builtin_rig().unwrap().groups["face"].clone();
    let truth = [("mouthSmile_L", 0.7), ("jawOpen", 0.3), ("eyeBlink_L", 0.6), ("browUp_R", 0.8)];
    let mut upright: Option<(Vec<(String, LandmarkSet)>, f64)> = None;
    for (yaw, forward, left) in [(0.0, "+Z", "+X"), (180.0, "-Z", "-X"), (90.0, "+X", "-Z")] {
        let sub = dir.path().join(format!("turned{yaw}"));
        let r = sketchface::core::nalgebra::Rotation3::from_axis_angle(&Vec3::y_axis(), f64::to_radians(yaw)).into_inner();
        let turned = bare.rotated(&r).unwrap();
        sketchface::save_rig(&sketchface::App::default().registry().clone(), &turned, &sub.join("head"), &NoProgress).unwrap();
        let info = support::sketchface(&["info", sub.join("head").to_str().unwrap()]);
        let text = String::from_utf8_lossy(&info.stdout);
        assert!(text.contains(&format!("facing     toward {forward}, up +Y, its left {left}")), "turned {yaw}:\n{text}");
        let script = rig_init(&sub, "head", &[]);
        assert!(script.contains(&format!("The face looks toward {forward}, up +Y")), "{script}");
        let job = write_job(&sub, "found", "rig_found");
        let rig = sketchface::load_rig(
            &sketchface::App::default().registry().clone(),
            sub.join("head").to_str().unwrap(),
            &RigReadOptions::default(),
            &NoProgress,
        )
        .unwrap();
        let (found, camera) = chains(&job, &rig);
        // The camera looks at the face from in front of it.
        let fwd = r * Vec3::z();
        assert!((camera.eye - camera.target).normalize().dot(&fwd) > 0.99, "turned {yaw}: camera at {:?}", camera.eye);
        // `eye_l` is on the character's left.
        let side = |name: &str| {
            let set = &found.iter().find(|(n, _)| n == name).unwrap().1;
            set.vertices.iter().map(|&v| rig.neutral.positions[v as usize].dot(&(r * Vec3::x()))).sum::<f64>() / set.vertices.len() as f64
        };
        assert!(side("eye_l") > 0.0 && side("brow_l") > 0.0 && side("eye_r") < 0.0 && side("brow_r") < 0.0, "turned {yaw}");
        let err = recover(&job, &truth, &face);
        match &upright {
            None => upright = Some((found, err)),
            Some((first, first_err)) => {
                for ((name, a), (_, b)) in first.iter().zip(&found) {
                    assert_eq!(a.vertices, b.vertices, "turned {yaw}: {name} is not the chain found upright");
                }
                eprintln!("turned {yaw}: error {err:.4} cm (upright {first_err:.4} cm)");
                assert!((err - first_err).abs() < 0.05 * first_err + 1e-4, "turned {yaw}: {err} against {first_err} upright");
            }
        }
    }
}
