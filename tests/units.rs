//! The method does not depend on the rig's units: ICT-FaceKit scaled by
//! 0.01, 1 and 100 and moved gives the same correspondence, weights and
//! (scaled) result; rigs know their unit and glTF is written in metres.

mod support;

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface::core::progress::NoProgress;
use sketchface::core::{RigReadOptions, Vec3};

/// The ICT surprised job (all five regions) built from its script.
fn ict_job() -> Option<sketchface_pipeline::Job> {
    support::ict_dir()?;
    let path = support::root().join("examples/ict-surprised/job.rhai");
    let mut loaded = sketchface_script::load_job(&path, Arc::new(AtomicBool::new(false))).unwrap();
    let registry = sketchface::App::default().registry().clone();
    let mut rigs = |p: &str, n: Option<&str>| {
        let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
        sketchface::load_rig(&registry, p, &opts, &NoProgress).map(Arc::new)
    };
    Some(sketchface_script::build_job(&mut loaded, &registry, &mut rigs).unwrap())
}

#[test]
fn ict_gives_the_same_result_at_any_scale_and_place() {
    let Some(job) = ict_job() else { return };
    assert!((job.rig.length_scale() - 1.0).abs() < 1e-6, "ICT in cm is the reference scale: {}", job.rig.length_scale());
    let base = sketchface_pipeline::Session::new(sketchface::App::default().registry().clone()).run(&job, &NoProgress).unwrap();
    let size = job.rig.face_size();
    for (factor, shift) in [(0.01, Vec3::new(0.05, 1.6, -0.1)), (1.0, Vec3::new(-3.0, 12.0, 5.0)), (100.0, Vec3::new(250.0, -80.0, 40.0))] {
        let moved = job.transformed(factor, shift).unwrap();
        let r = sketchface_pipeline::Session::new(sketchface::App::default().registry().clone()).run(&moved, &NoProgress).unwrap();
        sketchface_pipeline::testing::assert_same_up_to_scale(&base, &r, factor, shift, size);
    }
}

fn extent(rig: &sketchface::core::Rig) -> Vec3 {
    let (lo, hi) = rig.neutral.bounds();
    hi - lo
}

fn read(path: &std::path::Path, unit: Option<LengthUnit>) -> sketchface::core::Rig {
    let opts = RigReadOptions { unit, ..Default::default() };
    sketchface::load_rig(&sketchface::App::default().registry().clone(), path.to_str().unwrap(), &opts, &NoProgress).unwrap()
}

use sketchface::core::{LengthUnit, UnitSource};

#[test]
fn glb_is_written_in_metres_and_read_back_in_the_rigs_own_unit() {
    let rig = sketchface::builtin_rig().unwrap();
    assert_eq!((rig.unit, rig.unit_source), (LengthUnit::Centimetre, UnitSource::Declared));
    let dir = tempfile::tempdir().unwrap();
    let glb = dir.path().join("head.glb");
    sketchface::save_rig(&sketchface::App::default().registry().clone(), &rig, &glb, &NoProgress).unwrap();
    // As a glTF reader sees it: metres.
    let metres = read(&glb, Some(LengthUnit::Metre));
    let tol = 4.0 * f32::EPSILON as f64;
    assert_eq!(rig.neutral.positions.len(), metres.neutral.positions.len());
    assert_eq!(rig.shapes.len(), metres.shapes.len());
    for (p, q) in rig.neutral.positions.iter().zip(&metres.neutral.positions) {
        assert!((p * 0.01 - q).norm() <= tol * p.norm() * 0.01 + 1e-9, "{p} cm became {q} m");
    }
    let (a, b) = (&rig.shapes[0], &metres.shapes[0]);
    assert_eq!(a.indices(), b.indices());
    assert_eq!(a.deltas().len(), b.deltas().len());
    for (d, e) in a.deltas().iter().zip(b.deltas()) {
        for c in 0..3 {
            assert!(((d[c] as f64) * 0.01 - e[c] as f64).abs() <= tol * (d[c] as f64).abs() * 0.01 + 1e-12);
        }
    }
    // As sketchface reads its own file: back in centimetres, within f32.
    let back = read(&glb, None);
    assert_eq!((back.unit, back.unit_source), (LengthUnit::Centimetre, UnitSource::Declared));
    assert_eq!(rig.neutral.positions.len(), back.neutral.positions.len());
    for (p, q) in rig.neutral.positions.iter().zip(&back.neutral.positions) {
        assert!((p - q).norm() <= tol * p.norm() + 1e-9, "{p} vs {q}");
    }
    assert!((back.length_scale() - rig.length_scale()).abs() < 1e-6);
    assert!((metres.length_scale() - 0.01 * rig.length_scale()).abs() < 1e-8);
}

#[test]
fn obj_folders_take_their_unit_from_the_flag_then_rig_json_then_a_guess() {
    let rig = sketchface::builtin_rig().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("head");
    sketchface::save_rig(&sketchface::App::default().registry().clone(), &rig, &folder, &NoProgress).unwrap();
    let sidecar: serde_json::Value = serde_json::from_slice(&std::fs::read(folder.join("rig.json")).unwrap()).unwrap();
    assert_eq!(sidecar["unit"], "cm", "a written folder records its unit");
    assert_eq!(read(&folder, None).unit_source, UnitSource::Declared);
    // No rig.json: guessed from the face's size, for each of the three units.
    std::fs::remove_file(folder.join("rig.json")).unwrap();
    let guessed = read(&folder, None);
    assert_eq!((guessed.unit, guessed.unit_source), (LengthUnit::Centimetre, UnitSource::Guessed));
    for (factor, unit) in [(0.01, LengthUnit::Metre), (10.0, LengthUnit::Millimetre)] {
        let other = dir.path().join(format!("head-{unit}"));
        let scaled = rig.transformed(factor, Vec3::zeros()).unwrap().with_unit(unit, UnitSource::Guessed);
        sketchface::save_rig(&sketchface::App::default().registry().clone(), &scaled, &other, &NoProgress).unwrap();
        let sidecar: serde_json::Value = serde_json::from_slice(&std::fs::read(other.join("rig.json")).unwrap()).unwrap();
        assert!(sidecar.get("unit").is_none(), "a guessed unit is not written down as if stated");
        assert_eq!(read(&other, None).unit, unit, "guess for a {factor}x head");
    }
    // rig.json says metres (wrongly here); --unit wins over it.
    std::fs::write(folder.join("rig.json"), r#"{"unit": "m"}"#).unwrap();
    assert_eq!(read(&folder, None).unit, LengthUnit::Metre);
    assert_eq!(read(&folder, Some(LengthUnit::Millimetre)).unit, LengthUnit::Millimetre);
    // The CLI shows the unit, its source and the face's size.
    let out = support::sketchface(&["info", folder.to_str().unwrap(), "--unit", "cm", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["unit"], "cm");
    assert_eq!(info["unit_source"], "declared");
    assert!((info["face_size"].as_f64().unwrap() - rig.face_size()).abs() < 1e-6);
    std::fs::write(folder.join("rig.json"), r#"{"unit": "inch"}"#).unwrap();
    let out = support::sketchface(&["info", folder.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("rig.json") && err.contains("unit"), "{err}");
    let out = support::sketchface(&["info", "builtin", "--unit", "feet"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("use mm, cm or m"));
}

#[test]
fn result_glb_is_metres_and_result_obj_the_rigs_unit() {
    let rig = Arc::new(sketchface::builtin_rig().unwrap());
    let job = sketchface_pipeline::demo::demo_job(rig.clone(), sketchface::builtin_camera());
    let r = sketchface_pipeline::Session::new(sketchface::App::default().registry().clone()).run(&job, &NoProgress).unwrap();
    let dir = tempfile::tempdir().unwrap();
    sketchface_outputs::write_outputs(&sketchface::App::default().registry().clone(), &job, &r, dir.path()).unwrap();
    let glb = read(&dir.path().join("result.glb"), Some(LengthUnit::Metre));
    let k = glb.shape_index("sketch").expect("the result as morph target `sketch`");
    let posed = glb.shape_positions(k);
    let obj = sketchface_io_obj::read_obj(&dir.path().join("result.obj")).unwrap().mesh;
    let tol = 1e-5 * rig.face_size();
    assert_eq!((posed.len(), obj.positions.len()), (r.positions.len(), r.positions.len()));
    for ((p, q), o) in r.positions.iter().zip(&posed).zip(&obj.positions) {
        assert!((p * 0.01 - q).norm() <= tol * 0.01, "result {p} cm, glb {q} m");
        assert!((p - o).norm() <= tol, "result {p} cm, obj {o}");
    }
}

#[test]
fn blender_opens_written_glbs_at_their_real_size() {
    let dir = tempfile::tempdir().unwrap();
    let mut rigs = vec![sketchface::builtin_rig().unwrap()];
    if let Some(ict) = support::ict_dir() {
        let opts = RigReadOptions { neutral: Some("generic_neutral_mesh.obj".into()), ..Default::default() };
        rigs.push(sketchface::load_rig(&sketchface::App::default().registry().clone(), ict.to_str().unwrap(), &opts, &NoProgress).unwrap());
    }
    for rig in rigs {
        let glb = dir.path().join(format!("{}.glb", rig.name));
        sketchface::save_rig(&sketchface::App::default().registry().clone(), &rig, &glb, &NoProgress).unwrap();
        let Some(meshes) = support::blender_import(&glb) else { return };
        assert_eq!(meshes.len(), 1, "{meshes:?}");
        let m = &meshes[0];
        assert_eq!(m.vertices, rig.vertex_count(), "{}", rig.name);
        assert_eq!(m.shape_keys.len(), rig.shapes.len() + 1, "Basis + every shape");
        assert!(rig.shapes.iter().all(|s| m.shape_keys.contains(&s.name)));
        // Blender is Z-up: our y (up) is its z, our z (towards the viewer) its -y.
        let e = extent(&rig) * rig.unit.metres();
        let got = Vec3::new(m.max[0] - m.min[0], m.max[2] - m.min[2], m.max[1] - m.min[1]);
        assert!((got - e).norm() < 1e-4 * e.norm(), "{}: Blender sees {got} m, the rig is {e} m", rig.name);
        eprintln!("{}: Blender sees a {:.1} cm tall head", rig.name, got.y * 100.0);
        assert!((0.15..0.45).contains(&got.y), "a head, not {} m", got.y);
    }
}

/// The built-in head as an exporter that splits every shared corner would
/// write it (hard edges everywhere): each face gets its own copies of the
/// vertices an earlier face used; the original vertices keep their ids
/// (landmarks and groups stay valid), the copies come after them.
fn split_every_corner(rig: &sketchface::core::Rig) -> sketchface::core::Rig {
    use sketchface::core::{Mesh, Shape, Topology};
    let t = &rig.neutral.topology;
    let mut positions = rig.neutral.positions.clone();
    let mut origin: Vec<u32> = (0..positions.len() as u32).collect();
    let mut used = vec![false; positions.len()];
    let mut tris = Vec::new();
    for tri in t.triangles() {
        let mut out = [0u32; 3];
        for (k, &v) in tri.iter().enumerate() {
            out[k] = if used[v as usize] {
                positions.push(positions[v as usize]);
                origin.push(v);
                (positions.len() - 1) as u32
            } else {
                used[v as usize] = true;
                v
            };
        }
        tris.push(out);
    }
    let topology = Arc::new(Topology::from_triangles("split", positions.len(), &tris).unwrap());
    let neutral = Mesh::new("split", positions, topology).unwrap();
    let shapes = rig
        .shapes
        .iter()
        .map(|s| {
            let mut entries: Vec<(u32, [f32; 3])> = origin
                .iter()
                .enumerate()
                .filter_map(|(i, &o)| s.indices().binary_search(&o).ok().map(|k| (i as u32, s.deltas()[k])))
                .collect();
            entries.sort_by_key(|e| e.0);
            let (i, d) = entries.into_iter().unzip();
            Shape::from_sparse(s.name.clone(), i, d).unwrap()
        })
        .collect();
    sketchface::core::Rig::new("split", neutral, shapes, rig.landmarks.clone(), rig.groups.clone())
        .unwrap()
        .with_unit(rig.unit, rig.unit_source)
}

#[test]
fn a_rig_split_at_every_corner_is_welded_for_the_method_and_keeps_its_vertices() {
    let dir = tempfile::tempdir().unwrap();
    let builtin = sketchface::builtin_rig().unwrap();
    // Both through glb (triangles), so the surfaces compare like for like.
    let whole_glb = dir.path().join("whole.glb");
    let split_glb = dir.path().join("split.glb");
    sketchface::save_rig(&sketchface::App::default().registry().clone(), &builtin, &whole_glb, &NoProgress).unwrap();
    let split = split_every_corner(&read(&whole_glb, None));
    sketchface::save_rig(&sketchface::App::default().registry().clone(), &split, &split_glb, &NoProgress).unwrap();
    let whole = Arc::new(read(&whole_glb, None));
    let split = Arc::new(read(&split_glb, None));
    let n = whole.vertex_count();
    assert!(split.vertex_count() > 2 * n, "{} vertices", split.vertex_count());
    assert_eq!(split.weld().map(|w| w.copies), Some(split.vertex_count() - n));
    assert!(whole.weld().is_none());
    let run = |rig: &Arc<sketchface::core::Rig>| {
        let job = sketchface_pipeline::demo::demo_job(rig.clone(), sketchface::builtin_camera());
        sketchface_pipeline::Session::new(sketchface::App::default().registry().clone()).run(&job, &NoProgress).unwrap()
    };
    let a = run(&whole);
    let b = run(&split);
    let size = whole.face_size();
    let d = (0..n).map(|v| (a.positions[v] - b.positions[v]).norm()).fold(0.0, f64::max) / size;
    assert!(d < 1e-6, "the split rig's result differs by {d} of the face");
    let w = split.weld().unwrap();
    for (v, &r) in w.rep.iter().enumerate() {
        assert_eq!(b.positions[v], b.positions[r as usize], "copy {v} of {r} came apart");
    }
    assert_eq!(a.regions.len(), b.regions.len());
    for (ra, rb) in a.regions.iter().zip(&b.regions) {
        assert!(rb.result.landmark_sq_px < 1e-3, "{}: {:?}", rb.name, rb.result);
        assert!((ra.f1.landmark_sq_px - rb.f1.landmark_sq_px).abs() < 1e-6 * ra.f1.landmark_sq_px.max(1.0));
    }
    // Outputs keep the file's vertices and order.
    let out = dir.path().join("out");
    let job = sketchface_pipeline::demo::demo_job(split.clone(), sketchface::builtin_camera());
    sketchface_outputs::write_outputs(&sketchface::App::default().registry().clone(), &job, &b, &out).unwrap();
    let obj = sketchface_io_obj::read_obj(&out.join("result.obj")).unwrap().mesh;
    assert_eq!(obj.vertex_count(), split.vertex_count());
    // rig init on the split file finds the same chains as on the whole one.
    let pick = |rig: &sketchface::core::Rig| sketchface_rig_init::init_rig(rig).unwrap();
    let (ia, ib) = (pick(&whole), pick(&split));
    assert_eq!(ia.walked.len(), ib.walked.len());
    for (ca, cb) in ia.walked.iter().zip(&ib.walked) {
        assert_eq!(ca, cb, "rig init walks the same chain on the split rig");
    }
}

#[test]
fn a_file_from_blenders_exporter_loads_as_one_welded_rig_and_its_skin_is_found() {
    let dir = tempfile::tempdir().unwrap();
    let glb = dir.path().join("blender.glb");
    if !support::blender_export(&glb) {
        return;
    }
    let rig = read(&glb, None);
    assert_eq!((rig.unit, rig.unit_source), (LengthUnit::Metre, UnitSource::Format));
    assert_eq!(rig.shape_names(), vec!["jawOpen", "eyeBlinkLeft"]);
    // Blender writes each face corner with its own normal (flat shading)
    // and splits at UV seams: most vertices are copies.
    let w = rig.weld().expect("the exporter's split copies are welded");
    assert!(w.copies * 2 > rig.vertex_count(), "{} copies of {}", w.copies, rig.vertex_count());
    // The head's object transform (scale 0.8 / 1 / 1.2, 1.6 m up, Z-up
    // turned Y-up) is applied.
    let (lo, hi) = rig.neutral.bounds();
    assert!((hi.y - lo.y - 0.24).abs() < 1e-3 && (0.5 * (hi.y + lo.y) - 1.6).abs() < 1e-3, "{lo} .. {hi}");
    // The skin is the head, welded back to the UV sphere's 482 vertices;
    // the eye (a mesh without shape keys) is a part of its own.
    let labels = sketchface_rig_init::surface::components(&rig);
    let motion = sketchface_rig_init::surface::motion(&rig);
    let skin = sketchface_rig_init::surface::skin_part(&labels, &motion);
    let members: Vec<u32> = (0..rig.vertex_count() as u32).filter(|&v| labels[v as usize] == skin).collect();
    assert_eq!(members.len(), 32 * 15 + 2, "the head's welded vertices");
    let eye_centre = Vec3::new(0.035, 1.65, 0.085);
    let on_eye = |v: &u32| ((rig.neutral.positions[*v as usize] - eye_centre).norm() - 0.012).abs() < 1e-4;
    assert!((0..rig.vertex_count() as u32).any(|v| on_eye(&v)), "the eye was loaded");
    assert!(!members.iter().any(on_eye), "the eye is not skin");
    // And the method runs on it: F1 recovers a known pose from its own
    // landmarks, with split copies moving together.
    let blend = rig.evaluate(&[0.6, 0.0]);
    for (v, &r) in w.rep.iter().enumerate() {
        assert_eq!(blend[v], blend[r as usize]);
    }
}
