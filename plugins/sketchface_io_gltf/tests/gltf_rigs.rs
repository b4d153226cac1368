//! glTF rigs: several meshes and primitives, node transforms, sparse morph
//! targets and names; round trips; bad files.

use base64::Engine as _;
use sketchface_core::progress::NoProgress;
use sketchface_core::{MeshIo, RigReadOptions, Vec3};
use sketchface_io_gltf::GltfIo;

fn read(path: &std::path::Path) -> sketchface_core::Result<sketchface_core::Rig> {
    GltfIo.read_rig(path, &RigReadOptions::default(), &NoProgress)
}

fn le_f32(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Two nodes: a translated, scaled mesh with two triangle primitives (one
/// with a sparse morph target), and a plain mesh with a dense target.
fn two_mesh_gltf() -> String {
    let mut bin = Vec::new();
    let tri = le_f32(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]); // 36 bytes at 0
    bin.extend(&tri);
    let sparse_idx: Vec<u8> = 2u32.to_le_bytes().to_vec(); // 4 bytes at 36
    bin.extend(&sparse_idx);
    bin.extend(le_f32(&[0.0, 0.0, 1.0])); // 12 bytes at 40
    bin.extend(le_f32(&[0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])); // dense target, 36 bytes at 52
    let uri = format!("data:application/octet-stream;base64,{}", base64::engine::general_purpose::STANDARD.encode(&bin));
    serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [
            {"mesh": 0, "translation": [10.0, 0.0, 0.0], "scale": [2.0, 2.0, 2.0]},
            {"mesh": 1}
        ],
        "meshes": [
            {"name": "face", "extras": {"targetNames": ["lift"]}, "primitives": [
                {"attributes": {"POSITION": 0}, "targets": [{"POSITION": 1}]},
                {"attributes": {"POSITION": 0}, "targets": [{"POSITION": 1}]}
            ]},
            {"name": "jaw", "extras": {"targetNames": ["lift"]}, "primitives": [
                {"attributes": {"POSITION": 0}, "targets": [{"POSITION": 2}]}
            ]}
        ],
        "buffers": [{"byteLength": bin.len(), "uri": uri}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 4},
            {"buffer": 0, "byteOffset": 40, "byteLength": 12},
            {"buffer": 0, "byteOffset": 52, "byteLength": 36}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [0, 0, 1],
             "sparse": {"count": 1, "indices": {"bufferView": 1, "componentType": 5125}, "values": {"bufferView": 2}}},
            {"bufferView": 3, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [0.5, 0, 0]}
        ]
    })
    .to_string()
}

#[test]
fn meshes_primitives_transforms_and_sparse_targets_make_one_rig() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two.gltf");
    std::fs::write(&path, two_mesh_gltf()).unwrap();
    let rig = read(&path).unwrap();
    assert_eq!(rig.vertex_count(), 9);
    assert_eq!(rig.neutral.topology.face_count(), 3);
    assert_eq!(rig.shape_names(), vec!["lift"], "targets merge by name across meshes");
    let p = &rig.neutral.positions;
    // Node 0 scales by 2 and translates by +10 x.
    assert_eq!(p[1], Vec3::new(12.0, 0.0, 0.0));
    assert_eq!(p[4], Vec3::new(12.0, 0.0, 0.0));
    assert_eq!(p[7], Vec3::new(1.0, 0.0, 0.0));
    let s = &rig.shapes[0];
    // The sparse delta (0,0,1) at vertex 2 of each primitive, scaled by the node.
    assert_eq!(s.delta(2), Vec3::new(0.0, 0.0, 2.0));
    assert_eq!(s.delta(5), Vec3::new(0.0, 0.0, 2.0));
    assert_eq!(s.delta(6), Vec3::new(0.5, 0.0, 0.0));
    assert_eq!(s.indices(), &[2, 5, 6]);
}

#[test]
fn the_builtin_rig_round_trips_through_glb_within_one_f32_step() {
    // The file is in metres, the rig in centimetres: each value is rounded
    // to f32 once in metres and once more on the way back.
    let rig = sketchface_rig_builtin::builtin_rig().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("builtin.glb");
    GltfIo.write_rig(&rig, &path, &NoProgress).unwrap();
    let back = read(&path).unwrap();
    assert_eq!(back.vertex_count(), rig.vertex_count());
    assert_eq!(back.unit, rig.unit);
    let step = |c: f64| f32::EPSILON as f64 * c.abs().max(1e-30);
    let (mut exact, mut total) = (0, 0);
    for (a, b) in back.neutral.positions.iter().zip(&rig.neutral.positions) {
        for c in 0..3 {
            let want = b[c] as f32 as f64;
            assert!((a[c] - want).abs() <= step(want), "{a} vs {b}");
            exact += usize::from(a[c] == want);
            total += 1;
        }
    }
    assert!(exact * 2 > total, "most coordinates come back exactly (75 % measured): {exact} of {total}");
    assert_eq!(back.neutral.topology.triangles(), rig.neutral.topology.triangles());
    assert_eq!(back.shape_names(), rig.shape_names());
    for (s, t) in back.shapes.iter().zip(&rig.shapes) {
        assert_eq!(s.indices(), t.indices(), "{}", s.name);
        for (d, e) in s.deltas().iter().zip(t.deltas()) {
            for c in 0..3 {
                assert!((d[c] - e[c]).abs() as f64 <= 2.0 * step(e[c] as f64), "{}: {d:?} vs {e:?}", s.name);
            }
        }
    }
    assert_eq!(back.landmarks, rig.landmarks);
    assert_eq!(back.groups, rig.groups);
}

#[test]
fn bad_files_are_named_and_explained() {
    let dir = tempfile::tempdir().unwrap();
    let rig = sketchface_rig_builtin::builtin_rig().unwrap();
    let good = dir.path().join("good.glb");
    GltfIo.write_rig(&rig, &good, &NoProgress).unwrap();
    let bytes = std::fs::read(&good).unwrap();

    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty.glb", vec![], "empty"),
        ("garbled.glb", b"this is not a glb file at all, just text".to_vec(), "not a readable glTF"),
        ("truncated.glb", bytes[..bytes.len() / 2].to_vec(), "not a readable glTF"),
        ("junk.gltf", b"{\"asset\": {\"version\": \"2.0\"},\n \"meshes\": [}".to_vec(), "junk.gltf:2"),
    ];
    for (name, data, want) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, data).unwrap();
        let e = read(&p).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains(want) && e.contains("fix:"), "{name}: {e}");
    }
    // A mesh without morph targets is not a rig.
    let plain = dir.path().join("plain.glb");
    GltfIo.write_mesh("plain", &rig.neutral, &plain).unwrap();
    let e = read(&plain).unwrap_err().to_string();
    assert!(e.contains("plain.glb: the file has no morph targets"), "{e}");
    let e = read(&dir.path().join("missing.glb")).unwrap_err().to_string();
    assert!(e.contains("missing.glb: cannot read"), "{e}");
}
