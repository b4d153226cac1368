//! Files as exporters ship them, built byte by byte so each feature is
//! checked against values known exactly: quantized and meshopt-compressed
//! attributes, sparse targets, names at every level, skins, VRM groups,
//! Draco refused by name.

use serde_json::{Value, json};
use sketchface_core::RigReadOptions;

use crate::read_gltf;

/// A glTF under construction: one buffer, views appended.
#[derive(Default)]
struct Builder {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Builder {
    fn view(&mut self, bytes: &[u8], stride: Option<usize>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let mut v = json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len()});
        if let Some(s) = stride {
            v["byteStride"] = json!(s);
        }
        self.bin.extend_from_slice(bytes);
        self.views.push(v);
        self.views.len() - 1
    }

    fn accessor(&mut self, a: Value) -> usize {
        self.accessors.push(a);
        self.accessors.len() - 1
    }

    /// Writes a .gltf with the buffer inline and returns its path.
    fn write(&self, dir: &std::path::Path, name: &str, mut root: Value) -> std::path::PathBuf {
        use base64::Engine;
        root["asset"] = json!({"version": "2.0"});
        root["buffers"] = json!([{
            "byteLength": self.bin.len(),
            "uri": format!("data:application/octet-stream;base64,{}", base64::engine::general_purpose::STANDARD.encode(&self.bin))
        }]);
        root["bufferViews"] = json!(self.views);
        root["accessors"] = json!(self.accessors);
        let path = dir.join(name);
        std::fs::write(&path, serde_json::to_vec(&root).unwrap()).unwrap();
        path
    }
}

/// A quad (two triangles) in the xy plane, 1 unit wide.
const QUAD: [[f32; 3]; 4] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
const QUAD_INDICES: [u16; 6] = [0, 1, 2, 0, 2, 3];

fn le16(v: &[u16]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn f32s(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Positions as normalized i16 (padded to 8 bytes a vertex, as gltfpack
/// writes them) that the node scales back: q = round(p * 32767 / 2).
fn quantized_positions() -> Vec<u8> {
    let mut out = Vec::new();
    for p in QUAD {
        for c in p {
            out.extend(((c / 2.0 * 32767.0).round() as i16).to_le_bytes());
        }
        out.extend(0i16.to_le_bytes());
    }
    out
}

#[test]
fn quantized_positions_sparse_and_byte_deltas_read_as_the_spec_says() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = Builder::default();
    let pv = b.view(&quantized_positions(), Some(8));
    let pos = b.accessor(json!({"bufferView": pv, "componentType": 5122, "normalized": true, "count": 4, "type": "VEC3", "min": [0,0,0], "max": [16384,16384,0]}));
    let iv = b.view(&le16(&QUAD_INDICES), None);
    let idx = b.accessor(json!({"bufferView": iv, "componentType": 5123, "count": 6, "type": "SCALAR"}));
    // Target 0: sparse, no bufferView, vertex 2 moves by (0, 0, 0.5).
    let si = b.view(&le16(&[2]), None);
    let sv = b.view(&f32s(&[0.0, 0.0, 0.5]), None);
    let t0 = b.accessor(json!({"componentType": 5126, "count": 4, "type": "VEC3",
        "sparse": {"count": 1, "indices": {"bufferView": si, "componentType": 5123}, "values": {"bufferView": sv}}}));
    // Target 1: normalized i8 deltas (4-byte padded), vertex 1 by -127/127 in x.
    let dv = b.view(&[0, 0, 0, 0, 0x81, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0], Some(4));
    let t1 = b.accessor(json!({"bufferView": dv, "componentType": 5120, "normalized": true, "count": 4, "type": "VEC3"}));
    let path = b.write(
        dir.path(),
        "q.gltf",
        json!({
            "extensionsUsed": ["KHR_mesh_quantization", "KHR_texture_basisu"],
            "extensionsRequired": ["KHR_mesh_quantization", "KHR_texture_basisu"],
            "scenes": [{"nodes": [0]}],
            "nodes": [{"mesh": 0, "scale": [2.0, 2.0, 2.0]}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": pos}, "indices": idx, "targets": [{"POSITION": t0}, {"POSITION": t1}],
                "extras": {"targetNames": ["lift", "pull"]}}]}],
            "images": [{"uri": "missing.ktx2"}]
        }),
    );
    let rig = read_gltf(&path, &RigReadOptions::default()).unwrap();
    assert_eq!(rig.vertex_count(), 4);
    for (v, p) in QUAD.iter().enumerate() {
        let got = rig.neutral.positions[v];
        for c in 0..3 {
            // One step of 16-bit quantization over 2 units.
            assert!((got[c] - p[c] as f64).abs() <= 2.0 / 32767.0, "vertex {v}: {got:?} against {p:?}");
        }
    }
    assert_eq!(rig.shape_names(), ["lift", "pull"]);
    // Deltas are mapped by the node's scale (2).
    assert_eq!(rig.shapes[0].indices(), &[2]);
    assert!((rig.shapes[0].delta(2).z - 1.0).abs() < 1e-6);
    assert_eq!(rig.shapes[1].indices(), &[1]);
    assert!((rig.shapes[1].delta(1).x + 2.0).abs() < 1e-6, "{:?}", rig.shapes[1].delta(1));
    // The texture extension and its missing image are a note, not an error.
    assert!(rig.notes.iter().any(|n| n.contains("KHR_texture_basisu")), "{:?}", rig.notes);
}

#[test]
fn meshopt_compressed_views_decode_with_an_empty_fallback_buffer() {
    let dir = tempfile::tempdir().unwrap();
    // Positions as f32 VEC3 (12 bytes, padded to 16 for meshopt's 4-byte rule: use 12).
    let raw: Vec<u8> = QUAD.iter().flat_map(|p| f32s(p)).collect();
    #[derive(Clone, Copy, Default)]
    #[repr(C)]
    struct V([f32; 3]);
    let verts: Vec<V> = QUAD.iter().map(|p| V(*p)).collect();
    let enc = meshopt::encode_vertex_buffer(&verts).unwrap();
    let idx32: Vec<u32> = QUAD_INDICES.iter().map(|&i| u32::from(i)).collect();
    let ienc = meshopt::encode_index_buffer(&idx32, 4).unwrap();
    // Buffer 0 holds the compressed streams; buffer 1 is the fallback, no data.
    let mut bin = enc.clone();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let ioff = bin.len();
    bin.extend(&ienc);
    use base64::Engine;
    let uri = format!("data:application/octet-stream;base64,{}", base64::engine::general_purpose::STANDARD.encode(&bin));
    let root = json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": ["EXT_meshopt_compression"],
        "extensionsRequired": ["EXT_meshopt_compression"],
        "buffers": [{"byteLength": bin.len(), "uri": uri}, {"byteLength": raw.len() + 24, "extensions": {"EXT_meshopt_compression": {"fallback": true}}}],
        "bufferViews": [
            {"buffer": 1, "byteOffset": 0, "byteLength": raw.len(), "byteStride": 12,
             "extensions": {"EXT_meshopt_compression": {"buffer": 0, "byteOffset": 0, "byteLength": enc.len(), "byteStride": 12, "count": 4, "mode": "ATTRIBUTES"}}},
            {"buffer": 1, "byteOffset": raw.len(), "byteLength": 24,
             "extensions": {"EXT_meshopt_compression": {"buffer": 0, "byteOffset": ioff, "byteLength": ienc.len(), "byteStride": 4, "count": 6, "mode": "TRIANGLES"}}}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 1, "componentType": 5125, "count": 6, "type": "SCALAR"},
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "name": "up"}
        ],
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "targets": [{"POSITION": 2}]}]}]
    });
    let path = dir.path().join("m.gltf");
    std::fs::write(&path, serde_json::to_vec(&root).unwrap()).unwrap();
    let rig = read_gltf(&path, &RigReadOptions::default()).unwrap();
    assert_eq!(rig.neutral.positions[2], sketchface_core::Vec3::new(1.0, 1.0, 0.0));
    assert_eq!(rig.neutral.topology.triangles(), &[[0, 1, 2], [0, 2, 3]]);
    // The target's name came from its accessor; its deltas are the quad itself.
    assert_eq!(rig.shape_names(), ["up"]);
    assert_eq!(rig.shapes[0].delta(3), sketchface_core::Vec3::new(0.0, 1.0, 0.0));
}

fn one_quad(b: &mut Builder) -> (usize, usize, usize) {
    let pv = b.view(&f32s(&QUAD.concat()), None);
    let pos = b.accessor(json!({"bufferView": pv, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]}));
    let iv = b.view(&le16(&QUAD_INDICES), None);
    let idx = b.accessor(json!({"bufferView": iv, "componentType": 5123, "count": 6, "type": "SCALAR"}));
    let dv = b.view(&f32s(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), None);
    let t = b.accessor(json!({"bufferView": dv, "componentType": 5126, "count": 4, "type": "VEC3", "name": "accessorName"}));
    (pos, idx, t)
}

#[test]
fn names_come_from_the_mesh_then_the_primitives_then_the_accessors_and_clashes_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = Builder::default();
    let (pos, idx, t) = one_quad(&mut b);
    let prim = |names: Option<Value>| {
        let mut p = json!({"attributes": {"POSITION": pos}, "indices": idx, "targets": [{"POSITION": t}]});
        if let Some(n) = names {
            p["extras"] = json!({"targetNames": n});
        }
        p
    };
    let file =
        |name: &str, mesh: Value| b.write(dir.path(), name, json!({"scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}], "meshes": [mesh]}));
    let read = |p: std::path::PathBuf| {
        read_gltf(&p, &RigReadOptions::default()).map(|r| r.shape_names().iter().map(|s| s.to_string()).collect::<Vec<String>>())
    };
    let mesh_level = file("a.gltf", json!({"extras": {"targetNames": ["fromMesh"]}, "primitives": [prim(Some(json!(["fromPrim"])))]}));
    assert_eq!(read(mesh_level).unwrap(), ["fromMesh"]);
    let prim_level = file("b.gltf", json!({"primitives": [prim(Some(json!(["fromPrim"]))), prim(None), prim(Some(json!(["fromPrim"])))]}));
    assert_eq!(read(prim_level).unwrap(), ["fromPrim"]);
    let accessor_level = file("c.gltf", json!({"name": "Face", "primitives": [prim(None)]}));
    assert_eq!(read(accessor_level).unwrap(), ["accessorName"]);
    let clash = file("d.gltf", json!({"name": "Face", "primitives": [prim(Some(json!(["smile"]))), prim(Some(json!(["frown"])))]}));
    let e = read(clash).unwrap_err().to_string();
    assert!(e.contains("primitives 0 and 1") && e.contains("`smile`") && e.contains("`frown`") && e.contains("d.gltf"), "{e}");
}

#[test]
fn draco_is_refused_by_name_with_the_way_to_a_readable_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("draco.gltf");
    let root = json!({"asset": {"version": "2.0"}, "extensionsUsed": ["KHR_draco_mesh_compression"], "extensionsRequired": ["KHR_draco_mesh_compression"],
        "meshes": [{"primitives": [{"attributes": {}, "extensions": {"KHR_draco_mesh_compression": {"bufferView": 0, "attributes": {"POSITION": 0}}}}]}]});
    std::fs::write(&path, serde_json::to_vec(&root).unwrap()).unwrap();
    let e = read_gltf(&path, &RigReadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("KHR_draco_mesh_compression") && e.contains("gltf-transform") && e.contains("draco.gltf"), "{e}");
}

#[test]
fn a_skinned_mesh_is_read_in_its_skins_rest_pose() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = Builder::default();
    let (pos, idx, t) = one_quad(&mut b);
    // Mesh in centimetres (x100), one joint under a root scaled 0.01 and
    // moved 1.5 up; inverse bind identity. The mesh node's own transform
    // (a huge scale) must be ignored, as the spec says.
    let cm: Vec<f32> = QUAD.concat().iter().map(|c| c * 100.0).collect();
    let pv = b.view(&f32s(&cm), None);
    let pos_cm =
        b.accessor(json!({"bufferView": pv, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0,0,0], "max": [100,100,0]}));
    let _ = pos;
    let jv = b.view(&[0u8, 0, 0, 0].repeat(4), None);
    let joints = b.accessor(json!({"bufferView": jv, "componentType": 5121, "count": 4, "type": "VEC4"}));
    let wv = b.view(&f32s(&[1.0, 0.0, 0.0, 0.0].repeat(4)), None);
    let weights = b.accessor(json!({"bufferView": wv, "componentType": 5126, "count": 4, "type": "VEC4"}));
    let path = b.write(
        dir.path(),
        "skinned.gltf",
        json!({
            "scenes": [{"nodes": [0, 2]}],
            "nodes": [{"children": [1], "scale": [0.01, 0.01, 0.01], "translation": [0.0, 1.5, 0.0]}, {"name": "Head"},
                      {"mesh": 0, "skin": 0, "scale": [50.0, 50.0, 50.0]}],
            "skins": [{"joints": [1]}],
            "meshes": [{"name": "Face", "extras": {"targetNames": ["t"]}, "primitives": [{"attributes": {"POSITION": pos_cm, "JOINTS_0": joints, "WEIGHTS_0": weights}, "indices": idx, "targets": [{"POSITION": t}]}]}]
        }),
    );
    let rig = read_gltf(&path, &RigReadOptions::default()).unwrap();
    let p = rig.neutral.positions[2];
    assert!((p - sketchface_core::Vec3::new(1.0, 2.5, 0.0)).norm() < 1e-6, "{p:?}");
    // The delta (1 cm in the mesh's space) is scaled by the skin too.
    assert!((rig.shapes[0].delta(2).z - 0.01).abs() < 1e-7, "{:?}", rig.shapes[0].delta(2));
    assert!(rig.parts.len() == 1 && rig.parts[0].skinned && rig.parts[0].name == "Face", "{:?}", rig.parts);
}

#[test]
fn vrm_groups_name_their_targets_and_blends_become_shapes() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = Builder::default();
    let (pos, idx, t) = one_quad(&mut b);
    let dv = b.view(&f32s(&[0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), None);
    let t2 = b.accessor(json!({"bufferView": dv, "componentType": 5126, "count": 4, "type": "VEC3"}));
    let mesh = json!([{"primitives": [{"attributes": {"POSITION": pos}, "indices": idx, "targets": [{"POSITION": t}, {"POSITION": t2}],
        "extras": {"targetNames": ["Fcl_EYE_Close_L", "Fcl_MTH_A"]}}]}]);
    let vrm0 = json!({"blendShapeMaster": {"blendShapeGroups": [
        {"name": "Blink_L", "presetName": "blink_l", "binds": [{"mesh": 0, "index": 0, "weight": 100}]},
        {"name": "Surprised", "presetName": "unknown", "binds": [{"mesh": 0, "index": 0, "weight": 50}, {"mesh": 0, "index": 1, "weight": 100}]},
        {"name": "Neutral", "presetName": "neutral", "binds": []}
    ]}});
    let path = b.write(
        dir.path(),
        "avatar.gltf",
        json!({"extensionsUsed": ["VRM"], "extensions": {"VRM": vrm0}, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}], "meshes": mesh}),
    );
    // A .vrm is a glb: read as one (here the JSON form, renamed).
    let vrm = dir.path().join("avatar.vrm");
    std::fs::copy(&path, &vrm).unwrap();
    let rig = read_gltf(&vrm, &RigReadOptions::default()).unwrap();
    assert_eq!(rig.shape_names(), ["blink_l", "Fcl_MTH_A", "Surprised"]);
    let s = &rig.shapes[2];
    assert!((s.delta(2).z - 0.5).abs() < 1e-6 && (s.delta(1).y - 2.0).abs() < 1e-6, "{:?} {:?}", s.delta(2), s.delta(1));
    // VRM 1.0: expressions bind nodes.
    let vrm1 = json!({"expressions": {"preset": {"blinkLeft": {"morphTargetBinds": [{"node": 0, "index": 0, "weight": 1.0}]}},
        "custom": {"mouthWideOpen": {"morphTargetBinds": [{"node": 0, "index": 1, "weight": 0.5}]}}}});
    let path1 = b.write(dir.path(), "avatar1.gltf", json!({"extensionsUsed": ["VRMC_vrm"], "extensions": {"VRMC_vrm": vrm1}, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}], "meshes": mesh}));
    let rig1 = read_gltf(&path1, &RigReadOptions::default()).unwrap();
    assert_eq!(rig1.shape_names(), ["blinkLeft", "Fcl_MTH_A", "mouthWideOpen"]);
    assert!((rig1.shapes[2].delta(1).y - 1.0).abs() < 1e-6);
}
