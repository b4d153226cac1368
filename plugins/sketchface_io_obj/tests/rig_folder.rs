//! Rig folders: shapes by file name, bad folders rejected with the file named.

use std::path::Path;

use sketchface_core::progress::NoProgress;
use sketchface_core::{IoMode, MeshIo, RigReadOptions, Vec3};
use sketchface_io_obj::ObjIo;

const QUAD: &str = "f 1 2 3 4\nf 4 3 5\n";

fn obj(verts: &[[f32; 3]], faces: &str) -> String {
    let mut s = String::new();
    for v in verts {
        s += &format!("v {} {} {}\n", v[0], v[1], v[2]);
    }
    s + faces
}

const N: [[f32; 3]; 5] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.5, 2.0, 0.0]];

fn folder(files: &[(&str, String)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in files {
        std::fs::write(dir.path().join(name), text).unwrap();
    }
    dir
}

fn read(dir: &Path, neutral: Option<&str>) -> sketchface_core::Result<sketchface_core::Rig> {
    let opts = RigReadOptions { neutral: neutral.map(str::to_owned), ..Default::default() };
    ObjIo.read_rig(dir, &opts, &NoProgress)
}

#[test]
fn every_other_obj_is_a_shape_named_after_its_file() {
    let mut up = N;
    up[4][2] = 0.5;
    let mut wide = N;
    wide[1][0] = 1.25;
    wide[2][0] = 1.25;
    let dir = folder(&[("base.obj", obj(&N, QUAD)), ("up.obj", obj(&up, QUAD)), ("wide.obj", obj(&wide, QUAD)), ("notes.txt", "x".into())]);
    let rig = read(dir.path(), Some("base.obj")).unwrap();
    assert_eq!(rig.shape_names(), vec!["up", "wide"]);
    assert_eq!(rig.shapes[0].indices(), &[4]);
    assert_eq!(rig.shapes[0].delta(4), Vec3::new(0.0, 0.0, 0.5));
    assert_eq!(rig.shapes[1].indices(), &[1, 2]);
    assert_eq!(rig.neutral.topology.face_count(), 2);
    assert_eq!(rig.evaluate(&[1.0, 0.0])[4], Vec3::new(0.5, 2.0, 0.5));
}

#[test]
fn a_missing_neutral_lists_the_files_there() {
    let dir = folder(&[("a.obj", obj(&N, QUAD))]);
    let e = read(dir.path(), None).unwrap_err().to_string();
    assert!(e.contains("no neutral mesh `neutral.obj`") && e.contains("a.obj") && e.contains("--neutral"), "{e}");
}

#[test]
fn a_shape_with_another_vertex_count_names_the_file_and_both_counts() {
    let dir = folder(&[("neutral.obj", obj(&N, QUAD)), ("bad.obj", obj(&N[..4], "f 1 2 3 4\n"))]);
    let e = read(dir.path(), None).unwrap_err().to_string();
    assert!(e.contains("bad.obj: has 4 vertices but the neutral") && e.contains("has 5"), "{e}");
}

#[test]
fn a_shape_with_other_faces_names_the_file_and_face() {
    let dir = folder(&[("neutral.obj", obj(&N, QUAD)), ("bad.obj", obj(&N, "f 1 2 3 4\nf 3 4 5\n"))]);
    let e = read(dir.path(), None).unwrap_err().to_string();
    assert!(e.contains("bad.obj: face 1 differs"), "{e}");
}

#[test]
fn a_broken_shape_file_is_named_with_its_line() {
    let text = obj(&N, QUAD).replacen("v 1 1 0", "v 1 1", 1);
    let dir = folder(&[("neutral.obj", obj(&N, QUAD)), ("broken.obj", text)]);
    let e = read(dir.path(), None).unwrap_err().to_string();
    assert!(e.contains("broken.obj:3:"), "{e}");
    let e = read(&dir.path().join("nowhere"), None).unwrap_err().to_string();
    assert!(e.contains("nowhere"), "{e}");
}

#[test]
fn a_sidecar_carries_landmarks_and_a_bad_one_is_located() {
    let good = r#"{"landmarks": {"m": {"vertices": [0, 1, 2], "closed": true, "corners": [0, 2]}}, "groups": {"g": [4]}}"#;
    let dir = folder(&[("neutral.obj", obj(&N, QUAD)), ("rig.json", good.into())]);
    let rig = read(dir.path(), None).unwrap();
    assert_eq!(rig.landmarks["m"].corners, vec![0, 2]);
    assert_eq!(rig.groups["g"], vec![4]);
    std::fs::write(dir.path().join("rig.json"), "{\n\"landmarks\": {\"m\": {\"vertices\": [0, 9]}}}").unwrap();
    let e = read(dir.path(), None).unwrap_err().to_string();
    assert!(e.contains("rig.json") && e.contains("vertex 9"), "{e}");
    std::fs::write(dir.path().join("rig.json"), "{\n\"landmarks\": [}").unwrap();
    let e = read(dir.path(), None).unwrap_err().to_string();
    assert!(e.contains("rig.json:2"), "{e}");
}

#[test]
fn written_folders_read_back_and_handles_judges_by_name() {
    let mut up = N;
    up[4][2] = 0.5;
    let dir = folder(&[("neutral.obj", obj(&N, QUAD)), ("up.obj", obj(&up, QUAD))]);
    let rig = read(dir.path(), None).unwrap();
    let out = tempfile::tempdir().unwrap();
    let target = out.path().join("copy");
    assert!(ObjIo.handles(&target, IoMode::Write));
    assert!(!ObjIo.handles(&out.path().join("x.glb"), IoMode::Write));
    ObjIo.write_rig(&rig, &target, &NoProgress).unwrap();
    let back = read(&target, None).unwrap();
    assert_eq!(back.neutral.positions, rig.neutral.positions);
    assert_eq!(back.shapes, rig.shapes);
    assert!(back.neutral.topology.same_faces(&rig.neutral.topology));
}
