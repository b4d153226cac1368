//! Rigs as studios' tools write them (issue 18): the built-in head as a
//! glb, compressed by gltfpack and gltf-transform (npm) the way web avatar
//! pipelines ship it, reads back as the uncompressed file within the
//! quantization step, and the same job gives the same result within it.

mod support;

use std::ffi::OsStr;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface::core::progress::NoProgress;
use sketchface::core::{LengthUnit, Rig, RigReadOptions, Vec3};

fn read(path: &Path, unit: Option<LengthUnit>) -> Rig {
    let opts = RigReadOptions { unit, ..Default::default() };
    sketchface::load_rig(&sketchface::App::default().registry().clone(), path.to_str().unwrap(), &opts, &NoProgress)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// For each vertex of `from`, the vertex of `to` at the nearest neutral
/// position, and that distance (the largest coordinate difference: a
/// quantization step bounds each coordinate; x-sorted sweep).
fn nearest(from: &[Vec3], to: &[Vec3]) -> Vec<(usize, f64)> {
    let mut order: Vec<usize> = (0..to.len()).collect();
    order.sort_by(|&a, &b| to[a].x.total_cmp(&to[b].x));
    let xs: Vec<f64> = order.iter().map(|&i| to[i].x).collect();
    from.iter()
        .map(|p| {
            let start = xs.partition_point(|&x| x < p.x);
            let mut best = (usize::MAX, f64::INFINITY);
            for dir in [1isize, -1] {
                let mut k = if dir == 1 { start as isize } else { start as isize - 1 };
                while k >= 0 && (k as usize) < xs.len() {
                    if (xs[k as usize] - p.x).abs() > best.1 {
                        break;
                    }
                    let i = order[k as usize];
                    let d = (to[i] - p).amax();
                    if d < best.1 {
                        best = (i, d);
                    }
                    k += dir;
                }
            }
            best
        })
        .collect()
}

/// The built-in surprise job, in centimetres.
fn builtin_job() -> sketchface_pipeline::Job {
    let path = support::root().join("examples/builtin-surprise/job.rhai");
    let mut loaded = sketchface_script::load_job(&path, Arc::new(AtomicBool::new(false))).unwrap();
    let registry = sketchface::App::default().registry().clone();
    let mut rigs = |p: &str, n: Option<&str>| {
        let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
        sketchface::load_rig(&registry, p, &opts, &NoProgress).map(Arc::new)
    };
    sketchface_script::build_job(&mut loaded, &registry, &mut rigs).unwrap()
}

/// `job` on another copy of its rig: every vertex list mapped through
/// `map` (the other rig's vertex nearest each of this rig's).
fn moved_to(job: &sketchface_pipeline::Job, rig: Arc<Rig>, map: &[(usize, f64)]) -> sketchface_pipeline::Job {
    let m = |v: &u32| map[*v as usize].0 as u32;
    let mut out = job.clone();
    out.rig = rig;
    for r in &mut out.regions {
        r.chain.vertices = r.chain.vertices.iter().map(m).collect();
        r.chain.corners = r.chain.corners.iter().map(m).collect();
    }
    out.lifting_surface = job.lifting_surface.as_ref().map(|s| s.iter().map(m).collect());
    out.roi = job.roi.as_ref().map(|s| s.iter().map(m).collect());
    out
}

#[test]
fn compressed_glb_reads_as_its_source_and_runs_the_same_job() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("head.glb");
    let builtin = sketchface::builtin_rig().unwrap();
    sketchface::save_rig(&sketchface::App::default().registry().clone(), &builtin, &src, &NoProgress).unwrap();
    let job = builtin_job();
    let base = sketchface_pipeline::Session::new(sketchface::App::default().registry().clone()).run(&job, &NoProgress).unwrap();
    let (lo, hi) = builtin.neutral.bounds();
    let extent = (hi - lo).iter().copied().fold(0.0, f64::max);
    // (file, tool, arguments, position bits: gltfpack's and gltf-transform's default 14)
    let variants: Vec<(&str, &str, Vec<&str>)> = vec![
        ("gltfpack.glb", "gltfpack", vec!["-i", "IN", "-o", "OUT"]),
        ("gltfpack-cc.glb", "gltfpack", vec!["-i", "IN", "-o", "OUT", "-cc"]),
        // Floating-point positions, meshopt's EXPONENTIAL filter.
        ("gltfpack-vpf.glb", "gltfpack", vec!["-i", "IN", "-o", "OUT", "-cc", "-vpf"]),
        ("gt-quantize.glb", "gltf-transform", vec!["quantize", "IN", "OUT"]),
        ("gt-meshopt.glb", "gltf-transform", vec!["meshopt", "IN", "OUT"]),
        ("gt-sparse.glb", "gltf-transform", vec!["sparse", "IN", "OUT"]),
    ];
    let step = extent / f64::from((1u32 << 14) - 1);
    let mut report = Vec::new();
    for (name, tool, args) in variants {
        let out = dir.path().join(name);
        let args: Vec<&OsStr> = args
            .iter()
            .map(|a| match *a {
                "IN" => src.as_os_str(),
                "OUT" => out.as_os_str(),
                a => OsStr::new(a),
            })
            .collect();
        support::run_tool(tool, &args);
        let rig = Arc::new(read(&out, Some(LengthUnit::Centimetre)));
        assert_eq!(rig.vertex_count(), builtin.vertex_count(), "{name}");
        let mut names = rig.shape_names();
        names.sort();
        let mut want = builtin.shape_names();
        want.sort();
        assert_eq!(names, want, "{name}: shape names");
        // Every vertex has its source within the step (tools reorder).
        let map = nearest(&builtin.neutral.positions, &rig.neutral.positions);
        let worst = map.iter().map(|m| m.1).fold(0.0, f64::max);
        assert!(worst <= step, "{name}: a vertex coordinate {worst} cm from its source (step {step})");
        let mut seen = vec![false; rig.vertex_count()];
        for m in &map {
            assert!(!std::mem::replace(&mut seen[m.0], true), "{name}: two source vertices map to {}", m.0);
        }
        // Every shape's deltas within the step too.
        let mut worst_delta = 0.0f64;
        for s in &builtin.shapes {
            let t = &rig.shapes[rig.shape_index(&s.name).unwrap()];
            for (v, m) in map.iter().enumerate().take(builtin.vertex_count()) {
                worst_delta = worst_delta.max((s.delta(v) - t.delta(m.0)).amax());
            }
        }
        assert!(worst_delta <= 2.0 * step, "{name}: a delta {worst_delta} cm off (step {step})");
        // The same job, its chains mapped: the same weights and face.
        let moved = moved_to(&job, rig.clone(), &map);
        let r = sketchface_pipeline::Session::new(sketchface::App::default().registry().clone()).run(&moved, &NoProgress).unwrap();
        let mut dw = 0.0f64;
        for (k, s) in builtin.shapes.iter().enumerate() {
            dw = dw.max((base.weights[k] - r.weights[rig.shape_index(&s.name).unwrap()]).abs());
        }
        let dp = (0..builtin.vertex_count()).map(|v| (base.positions[v] - r.positions[map[v].0]).norm()).fold(0.0, f64::max);
        let mean = (0..builtin.vertex_count()).map(|v| (base.positions[v] - r.positions[map[v].0]).norm()).sum::<f64>()
            / builtin.vertex_count() as f64;
        report.push(format!("{name}: vertex {worst:.2e} delta {worst_delta:.2e} weights {dw:.2e} result max {dp:.2e} mean {mean:.2e} cm"));
        assert!(dw <= 0.01, "{name}: weights {dw} apart");
        assert!(mean <= step, "{name}: the result is {mean} cm from the source's on average (step {step})");
    }
    eprintln!("step {step:.2e} cm\n{}", report.join("\n"));
}

/// The avatar Blender's exporter writes (tests/support/blender_avatar.py)
/// from the built-in head; `None` (said) without bpy outside CI.
fn blender_avatar(dir: &Path) -> Option<std::path::PathBuf> {
    let objs = dir.join("head-obj");
    sketchface::save_rig(&sketchface::App::default().registry().clone(), &sketchface::builtin_rig().unwrap(), &objs, &NoProgress).unwrap();
    let out = dir.join("avatar.glb");
    support::blender_script("blender_avatar.py", &[objs.as_os_str(), out.as_os_str()]).then_some(out)
}

const REGIONS_FOUND: [&str; 5] = ["mouth", "eye_l", "eye_r", "brow_l", "brow_r"];

/// Known expressions under the avatar's ARKit names.
const EXPRESSIONS: [(&str, &[(&str, f64)]); 5] = [
    ("smile", &[("mouthSmileLeft", 0.8), ("mouthSmileRight", 0.8), ("jawOpen", 0.2)]),
    ("surprise", &[("browOuterUpLeft", 0.9), ("browOuterUpRight", 0.9), ("eyeWideLeft", 0.7), ("eyeWideRight", 0.7), ("jawOpen", 0.5)]),
    ("smirk", &[("mouthSmileLeft", 0.7), ("browDownRight", 0.5)]),
    ("pucker", &[("mouthPucker", 0.8)]),
    ("blink", &[("eyeBlinkLeft", 0.9), ("eyeBlinkRight", 0.9)]),
];

#[test]
fn a_skinned_avatar_onboards_and_sketches_as_exported_and_as_compressed() {
    let dir = tempfile::tempdir().unwrap();
    let Some(avatar) = blender_avatar(dir.path()) else { return };
    let packed = dir.path().join("packed").join("avatar.glb");
    std::fs::create_dir(packed.parent().unwrap()).unwrap();
    support::run_tool("gltfpack", &[OsStr::new("-i"), avatar.as_os_str(), OsStr::new("-o"), packed.as_os_str(), OsStr::new("-cc")]);
    // As VRoid/UniVRM write a VRM 0.x: Fcl_ names in the primitives'
    // extras, presets binding them.
    let vrm = dir.path().join("vrm").join("avatar.vrm");
    std::fs::create_dir(vrm.parent().unwrap()).unwrap();
    let out = std::process::Command::new("python3")
        .arg(support::root().join("tests/support/make_vrm.py"))
        .args([avatar.as_os_str(), vrm.as_os_str()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let fcl: std::collections::BTreeMap<String, String> = serde_json::from_str(
        String::from_utf8_lossy(&out.stdout).lines().find_map(|l| l.strip_prefix("SKETCHFACE_NAMES ")).expect("the name map"),
    )
    .unwrap();
    for file in [&avatar, &packed, &vrm] {
        let is_vrm = file == &vrm;
        let name_of = |n: &str| -> String { if is_vrm { fcl.get(n).cloned().unwrap_or_else(|| n.to_owned()) } else { n.to_owned() } };
        let here = file.parent().unwrap();
        let rig = read(file, None);
        // The face is found without the body, hair or eyes: a 26 cm head.
        let size = rig.face_size() * 100.0;
        assert!((size - 26.2).abs() < 0.5, "{}: face size {size} cm", file.display());
        let script = support::jobs::rig_init(here, file.file_name().unwrap().to_str().unwrap(), &[]);
        if !is_vrm {
            // The hair cap's hide shape is a toggle (it shrinks a part of its
            // own); the visemes, blends of the ARKit shapes, are left out as a
            // family.
            assert!(script.contains("exclude: [\"hide_hair\", \"viseme_*\"]"), "{script}");
            assert!(script.contains("//   viseme_aa [viseme_*]: 0.70 jawOpen + 0.20 mouthStretch (residual"), "{script}");
        }
        assert!(
            REGIONS_FOUND.iter().all(|r| script.contains(&format!("fn {r}() {{ "))),
            "{}: a chain is missing:\n{script}",
            file.display()
        );
        let job = support::jobs::write_job(here, "found", "rig_found");
        let moved: Vec<u32> = {
            let keep = sketchface::core::units::face_shapes(&rig.neutral, &rig.shapes);
            let face: Vec<_> = rig.shapes.iter().zip(keep).filter(|(_, k)| *k).map(|(s, _)| s.clone()).collect();
            let m = sketchface::core::units::animated_vertices(rig.vertex_count(), &face);
            (0..rig.vertex_count() as u32).filter(|&v| m[v as usize]).collect()
        };
        for (name, weights) in EXPRESSIONS {
            let named: Vec<(String, f64)> = weights.iter().map(|(n, w)| (name_of(n), *w)).collect();
            let weights: Vec<(&str, f64)> = named.iter().map(|(n, w)| (n.as_str(), *w)).collect();
            let (err, neutral) = support::jobs::recover_against_neutral(&job, &weights, &moved);
            eprintln!("{}: {name}: {:.3} mm (neutral {:.3} mm)", file.display(), err * 1000.0, neutral * 1000.0);
            // Measured 0.007-0.18 mm, 5-15 % of the neutral's error: a fit
            // that recovers less than 70 % of the motion fails.
            assert!(
                err * 1000.0 <= 0.4 && err < 0.3 * neutral,
                "{}: {name} comes back {err} m from the truth (neutral {neutral})",
                file.display()
            );
        }
        // The result back into the file: the avatar with a `sketch` target
        // on the head, its armature, skins and materials kept.
        let run = support::sketchface(&["run", job.to_str().unwrap()]);
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
        let out_dir = here.join("found-out");
        let glb = out_dir.join("result.glb");
        let v = support::validate_gltf(&glb);
        assert_eq!(v.errors, 0, "{}: {:?}", glb.display(), v.messages);
        let back = read(&glb, None);
        assert_eq!(back.vertex_count(), rig.vertex_count());
        assert_eq!(back.parts.len(), rig.parts.len(), "every mesh kept");
        assert!(back.parts.iter().all(|p| p.skinned), "skins kept: {:?}", back.parts);
        let sketch = &back.shapes[back.shape_index("sketch").expect("a sketch target")];
        let result_positions = sketchface_io_obj::read_obj(&out_dir.join("result.obj")).unwrap().mesh.positions;
        let worst =
            (0..rig.vertex_count()).map(|v| (rig.neutral.positions[v] + sketch.delta(v) - result_positions[v]).norm()).fold(0.0, f64::max);
        assert!(worst < 1e-6, "{}: the sketch target is {worst} m from result.obj", glb.display());
        if is_vrm {
            // The VRM keeps its extension and gains a `sketch` group.
            let bytes = std::fs::read(&glb).unwrap();
            let text =
                String::from_utf8_lossy(&bytes[20..20 + u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize]).into_owned();
            let json: serde_json::Value = serde_json::from_str(&text).unwrap();
            let groups =
                json.pointer("/extensions/VRM/blendShapeMaster/blendShapeGroups").and_then(|g| g.as_array()).expect("VRM groups kept");
            assert!(groups.iter().any(|g| g["name"] == "sketch") && groups.iter().any(|g| g["presetName"] == "blink_l"), "{groups:?}");
        }
        // Blender's importer does not decode meshopt (it refuses the
        // compressed source as well): the uncompressed avatar is imported.
        let blender = if file == &avatar { support::blender_import(&glb) } else { None };
        if let Some(meshes) = blender {
            // Every mesh with shapes has the key; the head's moves.
            assert_eq!(meshes.iter().filter(|m| m.shape_keys.iter().any(|k| k == "sketch")).count(), 2, "head and hair");
            let head = meshes
                .iter()
                .max_by(|a, b| a.motion.get("sketch").unwrap_or(&0.0).total_cmp(b.motion.get("sketch").unwrap_or(&0.0)))
                .unwrap();
            assert!(head.armature, "Blender imports the armature");
            let want = (0..rig.vertex_count()).map(|v| sketch.delta(v).norm()).fold(0.0, f64::max);
            let got = head.motion["sketch"];
            assert!((got - want).abs() <= 1e-3 * want + 1e-7, "Blender moves the sketch key by {got} m, the result by {want} m");
        }
        // Strokes past the shapes' reach are never refused.
        for (name, weights) in
            [("brows raised 2x", &[("browOuterUpLeft", 2.0), ("browOuterUpRight", 2.0)][..]), ("jaw dropped 1.5x", &[("jawOpen", 1.5)][..])]
        {
            let named: Vec<(String, f64)> = weights.iter().map(|(n, w)| (name_of(n), *w)).collect();
            let weights: Vec<(&str, f64)> = named.iter().map(|(n, w)| (n.as_str(), *w)).collect();
            let (err, neutral) = support::jobs::recover_against_neutral(&job, &weights, &moved);
            eprintln!("{}: {name}: {:.3} mm (neutral {:.3} mm)", file.display(), err * 1000.0, neutral * 1000.0);
            // Measured 34-35 % of the neutral's error (the face cannot follow
            // past the shapes' reach in 3D, only come nearer).
            assert!(err < 0.5 * neutral, "{}: {name} comes back {err} m from the truth (neutral {neutral})", file.display());
        }
    }
}

#[test]
fn lips_that_meet_onboard_and_open() {
    // The built-in head with its mouth bag removed and the lips touching
    // along one line of coincident vertices (no opening to see).
    let dir = tempfile::tempdir().unwrap();
    let objs = dir.path().join("head-obj");
    sketchface::save_rig(&sketchface::App::default().registry().clone(), &sketchface::builtin_rig().unwrap(), &objs, &NoProgress).unwrap();
    let closed = dir.path().join("closed");
    let out = std::process::Command::new("python3")
        .arg(support::root().join("tests/support/close_lips.py"))
        .args([objs.as_os_str(), closed.as_os_str()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let script = support::jobs::rig_init(dir.path(), "closed", &[]);
    assert!(REGIONS_FOUND.iter().all(|r| script.contains(&format!("fn {r}() {{ "))), "a chain is missing:\n{script}");
    assert!(
        script.lines().all(|l| l.trim().is_empty() || l.starts_with("//") || l.starts_with("fn ")),
        "a line that is not a comment or a function:\n{script}"
    );
    let job = support::jobs::write_job(dir.path(), "found", "rig_found");
    let rig = read(&closed, None);
    let moved: Vec<u32> = {
        let m = sketchface::core::units::animated_vertices(rig.vertex_count(), &rig.shapes);
        (0..rig.vertex_count() as u32).filter(|&v| m[v as usize]).collect()
    };
    for (name, weights) in [
        ("smile", &[("mouthSmile_L", 0.8), ("mouthSmile_R", 0.8), ("jawOpen", 0.2)][..]),
        ("open", &[("jawOpen", 0.7)][..]),
        ("pucker", &[("mouthPucker", 0.8)][..]),
    ] {
        let (err, neutral) = support::jobs::recover_against_neutral(&job, weights, &moved);
        eprintln!("lips that meet: {name}: {err:.4} cm (neutral {neutral:.4} cm)");
        // 1.0 mm on a 30 cm head: 0.087 cm on this 26 cm one; measured
        // 5-11 % of the neutral's error.
        assert!(err <= 0.087 && err < 0.3 * neutral, "{name}: {err} cm from the truth (neutral {neutral})");
    }
}

/// Without bpy a Blender check skips outside CI and fails in CI, so CI
/// never passes having checked nothing.
#[test]
fn a_missing_blender_fails_in_ci() {
    assert!(!support::needs_bpy("/nonexistent/python3", "nothing", false));
    let ci = std::panic::catch_unwind(|| support::needs_bpy("/nonexistent/python3", "the avatar was not checked", true));
    let msg = ci.expect_err("a missing bpy passed in CI");
    let msg = msg.downcast_ref::<String>().cloned().unwrap_or_default();
    assert!(msg.contains("pip install bpy") && msg.contains("the avatar was not checked"), "{msg}");
}

/// Issue 36, item 8: a smile is fitted as a smile on a rig whose visemes
/// are sculpted from its ARKit shapes (near blends, not exact ones, as a
/// web avatar's are). `rig init` proposes the family's exclusion with the
/// residuals stated, and without it the prior prefers the basic shapes.
#[test]
fn a_smile_on_a_rig_with_sculpted_visemes_is_fitted_as_a_smile() {
    let dir = tempfile::tempdir().unwrap();
    let objs = dir.path().join("head-obj");
    sketchface::save_rig(&sketchface::App::default().registry().clone(), &sketchface::builtin_rig().unwrap(), &objs, &NoProgress).unwrap();
    let avatar = dir.path().join("avatar.glb");
    if !support::blender_script("blender_avatar.py", &[objs.as_os_str(), avatar.as_os_str(), OsStr::new("--sculpted")]) {
        return;
    }
    let rig = read(&avatar, None);
    let near: Vec<&str> = rig.near_blends().iter().map(|b| rig.shapes[b.shape].name.as_str()).collect();
    assert!(near.contains(&"viseme_CH") && near.len() == 6, "near blends: {near:?}");
    let script = support::jobs::rig_init(dir.path(), "avatar.glb", &[]);
    assert!(script.contains("\"viseme_*\"") && script.contains("viseme_CH [viseme_*]"), "{script}");
    let moved: Vec<u32> = {
        let keep = sketchface::core::units::face_shapes(&rig.neutral, &rig.shapes);
        let face: Vec<_> = rig.shapes.iter().zip(keep).filter(|(_, k)| *k).map(|(s, _)| s.clone()).collect();
        let m = sketchface::core::units::animated_vertices(rig.vertex_count(), &face);
        (0..rig.vertex_count() as u32).filter(|&v| m[v as usize]).collect()
    };
    let smile = [("mouthSmileLeft", 0.8), ("mouthSmileRight", 0.8), ("jawOpen", 0.2)];
    // On a 30 cm head: the region the shapes move scaled to 15 cm across.
    let norm = 0.15 / rig.face_size();
    let job = support::jobs::write_job(dir.path(), "found", "rig_found");
    let (err, neutral) = support::jobs::recover_against_neutral(&job, &smile, &moved);
    eprintln!("sculpted visemes, excluded: smile {:.3} mm on a 30 cm head (neutral {:.3})", err * 1e3 * norm, neutral * 1e3 * norm);
    assert!(err * 1e3 * norm <= 0.6, "smile {} mm", err * 1e3 * norm);
    // Without the exclusion: the prior alone.
    let plain = std::fs::read_to_string(dir.path().join("rig_found.rhai")).unwrap();
    let plain: String = plain
        .lines()
        .map(|l| if l.starts_with("fn rig()") { "fn rig() { rig(\"avatar.glb\") }".to_owned() } else { l.to_owned() })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(dir.path().join("rig_plain.rhai"), plain).unwrap();
    let job = support::jobs::write_job(dir.path(), "plain", "rig_plain");
    let (err, _) = support::jobs::recover_against_neutral(&job, &smile, &moved);
    eprintln!("sculpted visemes, left in: smile {:.3} mm on a 30 cm head", err * 1e3 * norm);
    assert!(err * 1e3 * norm <= 0.6, "smile {} mm with the visemes left in", err * 1e3 * norm);
}
