//! Stylized heads onboard as well as realistic ones (issue 36): the toon
//! heads the project builds in code (`toon`, VRoid-like parts; and
//! `toon-lowpoly`, painted features), as built and as their exports
//! (VRM 0.x facing -Z, VRM 1.0, glb compressed by gltfpack), go end to
//! end: `rig init` → every chain on the line of its feature (against the
//! generator's own lines) → the job of every region it wrote runs → five
//! known expressions drawn along its chains come back within 1.0 mm on a
//! 30 cm head and never worse than the neutral → strokes drawn along the
//! generator's lines, solved with the written chains, within 1.3 times the
//! error of solving with the generator's own chains.

mod support;

use std::path::{Path, PathBuf};

use sketchface::core::{Camera, LandmarkSet, Rig, Vec2};

use support::jobs::{REGIONS, chains, job_rig, mean_distance, recover_against_neutral, recover_drawn, rig_init, write_job};

/// The face shapes' moved vertices (toggles and accessories left out).
fn moved(rig: &Rig) -> Vec<u32> {
    let keep = sketchface::core::units::face_shapes(&rig.neutral, &rig.shapes);
    let face: Vec<_> = rig.shapes.iter().zip(keep).filter(|(_, k)| *k).map(|(s, _)| s.clone()).collect();
    let m = sketchface::core::units::animated_vertices(rig.vertex_count(), &face);
    (0..rig.vertex_count() as u32).filter(|&v| m[v as usize]).collect()
}

/// A job over the generator's own chains (`truth`), on the rig of `found`
/// (same camera and settings), for the item-6 comparison.
fn truth_job(dir: &Path, rig_arg: &str, truth: &[(String, LandmarkSet)], camera: &Camera) -> PathBuf {
    let list = |v: &[u32]| v.iter().map(u32::to_string).collect::<Vec<_>>().join(", ");
    let regions: Vec<String> = truth
        .iter()
        .map(|(name, set)| {
            let chain = if set.corners.is_empty() {
                format!("chain([{}], {})", list(&set.vertices), set.closed)
            } else {
                format!("loop_with_corners([{}], [{}])", list(&set.vertices), list(&set.corners))
            };
            format!("#{{ name: \"{name}\", landmarks: {chain} }}")
        })
        .collect();
    let c = camera;
    let text = format!(
        "import \"rig_found\" as rig;\n#{{ rig: rig::rig(), camera: #{{ eye: [{}, {}, {}], target: [{}, {}, {}], up: [{}, {}, {}], fov: 25.0, width: {}, height: {} }},\n   lifting_surface: rig::skin(), roi: rig::roi(), strokes: \"truth.svg\", regions: [{}] }}\n",
        c.eye.x,
        c.eye.y,
        c.eye.z,
        c.target.x,
        c.target.y,
        c.target.z,
        c.up.x,
        c.up.y,
        c.up.z,
        c.width,
        c.height,
        regions.join(", ")
    );
    let _ = rig_arg;
    let p = dir.join("truth.rhai");
    std::fs::write(&p, text).unwrap();
    p
}

/// What one head gave, for BENCHMARKS.md.
struct Report {
    head: String,
    lines_px: Vec<(String, f64)>,
    errors: Vec<(String, f64, f64)>,
    drawn: Vec<(String, f64, f64)>,
}

/// Onboards the head `rig_arg` (a file in `dir`, or a built-in name) and
/// checks it against the generator's lines `truth` (vertex ids of the rig
/// as read).
fn onboard(dir: &Path, rig_arg: &str, truth: &[(String, LandmarkSet)], expressions: &[(&str, &[(&str, f64)])]) -> Report {
    let script = rig_init(dir, rig_arg, &[]);
    for r in REGIONS {
        assert!(script.contains(&format!("fn {r}() {{ ")), "{rig_arg}: `{r}` was not found:\n{script}");
    }
    let found = write_job(dir, "found", "rig_found");
    let rig = job_rig(&found);
    let (chains_found, camera) = chains(&found, &rig);
    // Never two chains on one vertex.
    for (i, (a, sa)) in chains_found.iter().enumerate() {
        for (b, sb) in &chains_found[i + 1..] {
            assert!(!sa.vertices.iter().any(|v| sb.vertices.contains(v)), "{rig_arg}: `{a}` and `{b}` share vertices");
        }
    }
    // Each chain on its feature's line, as the camera sees it.
    let px =
        |set: &LandmarkSet| -> Vec<Vec2> { set.vertices.iter().map(|&v| camera.project(&rig.neutral.positions[v as usize]).0).collect() };
    let mut lines_px = Vec::new();
    for (name, t) in truth {
        let f = &chains_found.iter().find(|(n, _)| n == name).unwrap().1;
        let d = mean_distance(&px(f), &px(t), f.closed && t.closed);
        eprintln!(
            "{rig_arg}: {name} found {} vertices, {d:.2} px from the generator's line ({} vertices)",
            f.vertices.len(),
            t.vertices.len()
        );
        lines_px.push((name.clone(), d));
    }
    // The mouth corners where the generator put them.
    let (f, t) = (&chains_found.iter().find(|(n, _)| n == "mouth").unwrap().1, &truth.iter().find(|(n, _)| n == "mouth").unwrap().1);
    let at = |v: u32| camera.project(&rig.neutral.positions[v as usize]).0;
    for &c in &t.corners {
        let d = f.corners.iter().map(|&k| (at(k) - at(c)).norm()).fold(f64::INFINITY, f64::min);
        assert!(d < 3.0, "{rig_arg}: no mouth corner found within 3 px of the generator's {c} ({d} px; found {:?})", f.corners);
    }
    let measure = moved(&rig);
    let mm = rig.unit.metres() * 1000.0;
    // Errors on a 30 cm head: the region the shapes move scaled to 15 cm across.
    let norm = 150.0 / (rig.face_size() * mm);
    let mut errors = Vec::new();
    let mut drawn = Vec::new();
    let truth_job = truth_job(dir, rig_arg, truth, &camera);
    for (name, weights) in expressions {
        let (err, neutral) = recover_against_neutral(&found, weights, &measure);
        let (e, n) = (err * mm * norm, neutral * mm * norm);
        eprintln!("{rig_arg}: {name}: {e:.3} mm on a 30 cm head (neutral {n:.3} mm)");
        assert!(e <= 1.0 && err < neutral, "{rig_arg}: {name} comes back {e} mm from the truth (neutral {n} mm)");
        errors.push(((*name).to_owned(), e, n));
        // Strokes on the generator's lines: the written chains against the
        // generator's own.
        let (with_found, _) = recover_drawn(&found, truth, &camera, weights, &measure);
        let (with_truth, _) = recover_drawn(&truth_job, truth, &camera, weights, &measure);
        let (a, b) = (with_found * mm * norm, with_truth * mm * norm);
        eprintln!("{rig_arg}: {name} drawn on the generator's lines: {a:.3} mm with the written chains, {b:.3} mm with the generator's");
        assert!(with_found <= 1.3 * with_truth + 0.02 / (mm * norm), "{rig_arg}: {name}: {a} mm with the written chains against {b} mm");
        drawn.push(((*name).to_owned(), a, b));
    }
    Report { head: rig_arg.to_owned(), lines_px, errors, drawn }
}

const TOON_EXPRESSIONS: [(&str, &[(&str, f64)]); 5] = [
    ("smile", &[("mouthSmileLeft", 0.8), ("mouthSmileRight", 0.8), ("jawOpen", 0.2)]),
    (
        "surprise",
        &[
            ("browInnerUp", 0.8),
            ("browOuterUpLeft", 0.8),
            ("browOuterUpRight", 0.8),
            ("eyeWideLeft", 0.7),
            ("eyeWideRight", 0.7),
            ("jawOpen", 0.4),
        ],
    ),
    ("wink", &[("eyeBlinkLeft", 1.0), ("mouthSmileLeft", 0.5)]),
    ("angry", &[("browDownLeft", 0.9), ("browDownRight", 0.9), ("mouthFrownLeft", 0.6), ("mouthFrownRight", 0.6)]),
    ("pucker", &[("mouthPucker", 0.8), ("eyeBlinkRight", 0.5)]),
];

const LOWPOLY_EXPRESSIONS: [(&str, &[(&str, f64)]); 5] = [
    ("a + blink", &[("a", 0.8), ("blink_l", 0.6), ("blink_r", 0.6)]),
    ("joy", &[("joy", 0.9)]),
    ("angry o", &[("angry", 0.8), ("o", 0.4)]),
    ("sorrow i", &[("sorrow", 0.7), ("i", 0.5)]),
    ("fun wink", &[("fun", 0.8), ("blink_r", 1.0)]),
];

fn own_lines(rig: &Rig) -> Vec<(String, LandmarkSet)> {
    REGIONS.iter().map(|r| ((*r).to_owned(), rig.landmarks[*r].clone())).collect()
}

#[test]
fn the_toon_head_as_built() {
    let dir = tempfile::tempdir().unwrap();
    let rig = sketchface::toon_rig().unwrap();
    let r = onboard(dir.path(), "toon", &own_lines(&rig), &TOON_EXPRESSIONS);
    assert!(r.lines_px.iter().all(|(_, d)| *d < 6.0), "{:?}", r.lines_px);
    // A stroke drawn over the fringe lifts onto the brow (or the skin
    // below it), never onto the hair: the written lifting surface holds the
    // brow strips whole and no hair, and a ray through each brow vertex
    // that a fringe strand hides meets the brow.
    let found = dir.path().join("found.rhai");
    let loaded = support::jobs::load(&found);
    let skin: Vec<u32> = sketchface_script::job_surfaces(&loaded, &rig).unwrap().0.unwrap();
    let part = |name: &str| rig.parts.iter().find(|p| p.name == name).map(|p| p.first..p.first + p.count).unwrap();
    assert!(part("FaceBrow").all(|v| skin.contains(&v)), "a brow vertex is not on the lifting surface");
    assert!(!skin.iter().any(|v| part("Hair").contains(v)), "hair on the lifting surface");
    let camera = sketchface_script::job_camera(&loaded, &rig).unwrap();
    let everything = sketchface::lift::Surface::new(&rig.neutral.positions, rig.neutral.topology.triangles(), None).unwrap();
    let lifting = sketchface::lift::Surface::new(&rig.neutral.positions, rig.neutral.topology.triangles(), Some(&skin)).unwrap();
    let mut hidden = 0;
    for v in part("FaceBrow") {
        let p = rig.neutral.positions[v as usize];
        let ray = camera.ray(&camera.project(&p).0);
        let first = everything.cast(&ray).unwrap();
        if first.distance < (p - ray.origin).norm() - 0.05 {
            hidden += 1;
            let hit = lifting.cast(&ray).unwrap();
            let at = ray.origin + ray.direction * hit.distance;
            assert!((at - p).norm() < 0.1, "brow vertex {v}: lifted {} cm away from it", (at - p).norm());
        }
    }
    eprintln!("toon: {hidden} of 96 brow vertices hidden by the fringe lift onto the brow");
    assert!(hidden >= 10, "the fringe hides only {hidden} brow vertices: the check checks nothing");
}

#[test]
fn the_low_poly_toon_head_as_built() {
    let dir = tempfile::tempdir().unwrap();
    let rig = sketchface::built_in("toon-lowpoly").unwrap().unwrap();
    let r = onboard(dir.path(), "toon-lowpoly", &own_lines(&rig), &LOWPOLY_EXPRESSIONS);
    assert!(r.lines_px.iter().all(|(_, d)| *d < 10.0), "{:?}", r.lines_px);
    let _ = (r.head, r.errors, r.drawn);
}

/// The toon heads as files: the glb `sketchface convert` writes, and
/// VRoid-style exports of it (tests/support/toon_exports.py).
fn exports(dir: &Path, head: &str) -> (PathBuf, PathBuf, PathBuf) {
    let glb = dir.join(format!("{head}.glb"));
    let out = support::sketchface(&["convert", head, glb.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let parts = support::sketchface(&["info", head, "--json"]);
    let parts_path = dir.join("parts.json");
    std::fs::write(&parts_path, &parts.stdout).unwrap();
    let run = std::process::Command::new("python3")
        .arg(support::root().join("tests/support/toon_exports.py"))
        .args([glb.as_os_str(), parts_path.as_os_str(), dir.as_os_str()])
        .output()
        .unwrap();
    assert!(run.status.success(), "toon_exports.py: {}", String::from_utf8_lossy(&run.stderr));
    (glb, dir.join("toon_vrm0.vrm"), dir.join("toon_vrm1.vrm"))
}

/// `truth` (vertex ids of `from`) as the vertices of `to` nearest them.
fn mapped(truth: &[(String, LandmarkSet)], from: &Rig, to: &Rig) -> Vec<(String, LandmarkSet)> {
    let near = |v: u32| -> u32 {
        let p = from.neutral.positions[v as usize] * from.unit.metres() / to.unit.metres();
        (0..to.vertex_count() as u32)
            .min_by(|&a, &b| (to.neutral.positions[a as usize] - p).norm().total_cmp(&(to.neutral.positions[b as usize] - p).norm()))
            .unwrap()
    };
    truth
        .iter()
        .map(|(n, s)| {
            let vs: Vec<u32> = s.vertices.iter().map(|&v| near(v)).collect();
            (n.clone(), LandmarkSet { vertices: vs, closed: s.closed, corners: s.corners.iter().map(|&v| near(v)).collect() })
        })
        .collect()
}

fn in_dir(dir: &Path, file: &Path) -> (PathBuf, String) {
    let sub = dir.join(file.file_stem().unwrap());
    std::fs::create_dir_all(&sub).unwrap();
    let to = sub.join(file.file_name().unwrap());
    std::fs::copy(file, &to).unwrap();
    (sub, file.file_name().unwrap().to_string_lossy().into_owned())
}

#[test]
fn the_toon_head_as_vrm_0_and_1_and_as_a_meshopt_glb() {
    let dir = tempfile::tempdir().unwrap();
    let (glb, vrm0, vrm1) = exports(dir.path(), "toon");
    let packed = dir.path().join("packed.glb");
    support::run_tool(
        "gltfpack",
        &[std::ffi::OsStr::new("-i"), glb.as_os_str(), std::ffi::OsStr::new("-o"), packed.as_os_str(), std::ffi::OsStr::new("-cc")],
    );
    let toon = sketchface::toon_rig().unwrap();
    let truth = own_lines(&toon);
    for (file, facing) in [(&vrm0, "-Z"), (&vrm1, "+Z"), (&packed, "+Z")] {
        let info = support::sketchface(&["info", file.to_str().unwrap()]);
        let text = String::from_utf8_lossy(&info.stdout);
        assert!(text.contains(&format!("facing     toward {facing}, up +Y")), "{}:\n{text}", file.display());
        for t in ["Fcl_EYE_Iris_Hide", "Fcl_EYE_Highlight_Hide", "HideHairBalls", "HideBlush", "HdieEarRings"] {
            assert!(text.contains(&format!("toggle     {t}:")), "{}: {t} not listed as a toggle:\n{text}", file.display());
        }
        let (sub, name) = in_dir(dir.path(), file);
        let rig = sketchface::load_rig(
            &sketchface::App::default().registry().clone(),
            sub.join(&name).to_str().unwrap(),
            &Default::default(),
            &sketchface::core::progress::NoProgress,
        )
        .unwrap();
        let lines = if file == &packed { mapped(&truth, &toon, &rig) } else { truth.clone() };
        let r = onboard(&sub, &name, &lines, &TOON_EXPRESSIONS);
        assert!(r.lines_px.iter().all(|(_, d)| *d < 6.0), "{name}: {:?}", r.lines_px);
    }
}

#[test]
fn the_low_poly_toon_head_as_vrm_0() {
    let dir = tempfile::tempdir().unwrap();
    let (_, vrm0, _) = exports(dir.path(), "toon-lowpoly");
    let rig = sketchface::built_in("toon-lowpoly").unwrap().unwrap();
    let info = support::sketchface(&["info", vrm0.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(text.contains("facing     toward -Z, up +Y, its left -X"), "{text}");
    // The toggles shrink parts of the face's own mesh: the face is the
    // head's size, not 90 cm.
    let cm: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("face size").and_then(|r| r.split('(').nth(1)).and_then(|r| r.split(" cm").next()))
        .and_then(|x| x.trim().parse().ok())
        .unwrap_or_else(|| panic!("no face size in:\n{text}"));
    assert!((15.0..25.0).contains(&cm), "face size {cm} cm:\n{text}");
    let (sub, name) = in_dir(dir.path(), &vrm0);
    let r = onboard(&sub, &name, &own_lines(&rig), &LOWPOLY_EXPRESSIONS);
    assert!(r.lines_px.iter().all(|(_, d)| *d < 10.0), "{:?}", r.lines_px);
}
