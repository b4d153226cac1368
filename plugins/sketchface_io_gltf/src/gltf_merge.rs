//! The result back into the file the rig came from: the source glTF/VRM
//! with new morph targets (`sketch`) added to every mesh that carries
//! shapes, and everything else kept — nodes, skins, materials, textures,
//! animations, extensions. Each new target's deltas are the result's motion
//! taken back into the mesh's own space (through its node's world matrix,
//! or per vertex through its skin's rest-pose matrix); names go where the
//! file keeps them (mesh and primitive `extras.targetNames`, the accessor's
//! name), mesh and node default `weights` and animated weights grow by a
//! zero, and a VRM gets a blend-shape group (0.x) or expression (1.0) of the
//! same name. The written file is a GLB with one binary chunk: a `.gltf`'s
//! external buffers and images are embedded.

use std::path::Path;

use serde_json::{Value, json};
use sketchface_core::{Error, Result, Rig, RigReadOptions, Shape};

use crate::doc::Doc;
use crate::gltf_read::read_doc;

fn bad(path: &Path, what: impl Into<String>) -> Error {
    Error::parse(path, None, what.into(), "the rig's file changed since it was read: run again")
}

/// The source file of `rig` with `extra` added as morph targets, as GLB
/// bytes; `None` when the rig was not read from a glTF file (or was
/// transformed since).
///
/// # Errors
/// [`Error::Parse`] when the source can no longer be read or no longer
/// matches the rig (another vertex count).
pub fn glb_into_source(rig: &Rig, extra: &[Shape]) -> Result<Option<Vec<u8>>> {
    let Some(path) = rig.source.as_deref() else { return Ok(None) };
    if !crate::GltfIo.handles_read(path) {
        return Ok(None);
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, "cannot read the rig's source again", e))?;
    let doc = Doc::from_bytes(path, &bytes)?;
    let read = read_doc(&doc, &RigReadOptions { unit: Some(rig.unit), ..Default::default() })?;
    if read.rig.vertex_count() != rig.vertex_count() {
        return Err(bad(path, format!("it now has {} vertices, the rig {}", read.rig.vertex_count(), rig.vertex_count())));
    }
    let size = rig.face_size().max(f64::MIN_POSITIVE);
    if let Some(v) = (0..rig.vertex_count()).find(|&v| (read.rig.neutral.positions[v] - rig.neutral.positions[v]).norm() > 1e-5 * size) {
        return Err(bad(path, format!("its vertex {v} is no longer where the rig has it")));
    }
    // The JSON as it is, to keep everything.
    let mut root: Value = if bytes.starts_with(b"glTF") {
        let glb = gltf::binary::Glb::from_slice(&bytes).map_err(|e| bad(path, e.to_string()))?;
        serde_json::from_slice(&glb.json).map_err(|e| bad(path, e.to_string()))?
    } else {
        serde_json::from_slice(&bytes).map_err(|e| bad(path, e.to_string()))?
    };
    let mut bin = embed_buffers(&doc, &mut root, path)?;
    let to_m = rig.unit.metres();

    // Meshes that carry shapes, and the pieces drawing them (first instance).
    let mut meshes: Vec<usize> = Vec::new();
    for p in &read.pieces {
        if !doc.root.meshes[p.mesh].primitives.iter().all(|q| q.targets.is_empty()) && !meshes.contains(&p.mesh) {
            meshes.push(p.mesh);
        }
    }
    let mut new_index: Vec<(usize, usize)> = Vec::new(); // (mesh, index of the first new target)
    for &mi in &meshes {
        let first = doc.root.meshes[mi].primitives.iter().map(|q| q.targets.len()).max().unwrap_or(0);
        new_index.push((mi, first));
        for (pi, prim) in doc.root.meshes[mi].primitives.iter().enumerate() {
            let piece = read.pieces.iter().find(|p| p.mesh == mi && p.prim == pi);
            let count = match piece {
                Some(p) => p.count as usize,
                None => continue,
            };
            let piece = piece.expect("found above");
            // A primitive with fewer targets than its siblings is padded
            // with empty ones (glTF wants the same count in a mesh).
            for _ in prim.targets.len()..first {
                let acc = push_deltas(&mut root, &mut bin, &vec![[0f32; 3]; count], None);
                root["meshes"][mi]["primitives"][pi]["targets"]
                    .as_array_mut()
                    .ok_or_else(|| bad(path, "targets"))?
                    .push(json!({"POSITION": acc}));
            }
            for shape in extra {
                let mut local = vec![[0f32; 3]; count];
                for (v, d) in shape.iter() {
                    let v = v as u32;
                    if v < piece.first || v >= piece.first + piece.count {
                        continue;
                    }
                    let k = (v - piece.first) as usize;
                    let world = d * to_m;
                    let m = piece.linear.at(k);
                    let l = m.try_inverse().map_or(world, |inv| inv * world);
                    local[k] = [l.x as f32, l.y as f32, l.z as f32];
                }
                let acc = push_deltas(&mut root, &mut bin, &local, Some(&shape.name));
                let p = &mut root["meshes"][mi]["primitives"][pi];
                if p.get("targets").is_none() {
                    p["targets"] = json!([]);
                }
                p["targets"].as_array_mut().ok_or_else(|| bad(path, "targets"))?.push(json!({"POSITION": acc}));
                // Names where the file keeps them, per primitive.
                if let Some(names) = p.pointer_mut("/extras/targetNames").and_then(Value::as_array_mut) {
                    names.push(json!(shape.name));
                }
            }
        }
        let mesh = &mut root["meshes"][mi];
        if let Some(names) = mesh.pointer_mut("/extras/targetNames").and_then(Value::as_array_mut) {
            for shape in extra {
                names.push(json!(shape.name));
            }
        } else if !mesh["primitives"].as_array().is_some_and(|ps| ps.iter().any(|p| p.pointer("/extras/targetNames").is_some())) {
            // Names nowhere yet: the mesh's extras hold every target's name,
            // as Blender and three.js write them.
            let mut names: Vec<Value> = read.target_names[mi].iter().map(|n| json!(n)).collect();
            names.extend(extra.iter().map(|s| json!(s.name)));
            if !mesh.get("extras").is_some_and(Value::is_object) {
                mesh["extras"] = json!({});
            }
            mesh["extras"]["targetNames"] = Value::Array(names);
        }
        if let Some(w) = mesh.get_mut("weights").and_then(Value::as_array_mut) {
            w.extend(extra.iter().map(|_| json!(0.0)));
        }
    }
    // Nodes' default weights, and animated weights, grow by zeros.
    let nodes_of: Vec<(usize, usize)> =
        doc.root.nodes.iter().enumerate().filter_map(|(n, node)| node.mesh.filter(|m| meshes.contains(m)).map(|m| (n, m))).collect();
    for &(n, _) in &nodes_of {
        if let Some(w) = root["nodes"][n].get_mut("weights").and_then(Value::as_array_mut) {
            w.extend(extra.iter().map(|_| json!(0.0)));
        }
    }
    grow_animated_weights(&doc, &mut root, &mut bin, &nodes_of, extra.len(), path)?;
    add_vrm(&mut root, &new_index, &nodes_of, extra);
    let generator = format!("sketchface {}", env!("CARGO_PKG_VERSION"));
    root["asset"]["generator"] = json!(match root["asset"].get("generator").and_then(Value::as_str) {
        Some(g) if !g.contains("sketchface") => format!("{g}; {generator}"),
        _ => generator,
    });
    Ok(Some(glb(&root, &bin)))
}

/// Appends a float VEC3 accessor of deltas (with the min/max glTF asks of
/// morph targets) and returns its index.
fn push_deltas(root: &mut Value, bin: &mut Vec<u8>, deltas: &[[f32; 3]], name: Option<&str>) -> usize {
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let offset = bin.len();
    let mut lo = [0f32; 3];
    let mut hi = [0f32; 3];
    for d in deltas {
        for c in 0..3 {
            lo[c] = lo[c].min(d[c]);
            hi[c] = hi[c].max(d[c]);
            bin.extend(d[c].to_le_bytes());
        }
    }
    let views = array(root, "bufferViews");
    views.push(json!({"buffer": 0, "byteOffset": offset, "byteLength": deltas.len() * 12}));
    let view = views.len() - 1;
    let mut acc = json!({"bufferView": view, "componentType": 5126, "count": deltas.len(), "type": "VEC3", "min": lo, "max": hi});
    if let Some(n) = name {
        acc["name"] = json!(n);
    }
    let accessors = array(root, "accessors");
    accessors.push(acc);
    accessors.len() - 1
}

fn array<'a>(root: &'a mut Value, key: &str) -> &'a mut Vec<Value> {
    if !root.get(key).is_some_and(Value::is_array) {
        root[key] = json!([]);
    }
    root[key].as_array_mut().expect("just made an array")
}

/// Every buffer with data moved into one binary chunk (buffer 0): the GLB's
/// own, data URIs and external files, their views re-pointed; a meshopt
/// fallback buffer without data stays a buffer of its own. External images
/// become buffer views too.
fn embed_buffers(doc: &Doc, root: &mut Value, path: &Path) -> Result<Vec<u8>> {
    let buffers = root.get("buffers").and_then(Value::as_array).cloned().unwrap_or_default();
    let mut bin: Vec<u8> = Vec::new();
    // Old buffer index -> (new index, offset added).
    let mut remap: Vec<(usize, u64)> = Vec::with_capacity(buffers.len());
    let mut kept: Vec<Value> = vec![json!({"byteLength": 0})];
    for (k, b) in buffers.iter().enumerate() {
        let fallback = b.get("uri").is_none() && !(k == 0 && doc.has_blob());
        if fallback {
            kept.push(b.clone());
            remap.push((kept.len() - 1, 0));
            continue;
        }
        let data = doc.buffer_bytes(k)?;
        while !bin.len().is_multiple_of(8) {
            bin.push(0);
        }
        remap.push((0, bin.len() as u64));
        bin.extend_from_slice(&data);
    }
    let fix = |v: &mut Value| {
        if let Some(b) = v.get("buffer").and_then(Value::as_u64)
            && let Some(&(nb, off)) = remap.get(b as usize)
        {
            v["buffer"] = json!(nb);
            let o = v.get("byteOffset").and_then(Value::as_u64).unwrap_or(0);
            v["byteOffset"] = json!(o + off);
        }
    };
    if let Some(views) = root.get_mut("bufferViews").and_then(Value::as_array_mut) {
        for v in views {
            fix(v);
            for ext in ["EXT_meshopt_compression", "KHR_meshopt_compression"] {
                if let Some(e) = v.pointer_mut(&format!("/extensions/{ext}")) {
                    fix(e);
                }
            }
        }
    }
    // External images, embedded (a data URI stays as it is).
    let base = path.parent().unwrap_or(Path::new(""));
    let images = root.get("images").and_then(Value::as_array).cloned().unwrap_or_default();
    for (i, img) in images.iter().enumerate() {
        let Some(uri) = img.get("uri").and_then(Value::as_str) else { continue };
        if uri.starts_with("data:") {
            continue;
        }
        let file = base.join(crate::doc::percent_decode(uri));
        let Ok(data) = std::fs::read(&file) else { continue };
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let offset = bin.len();
        bin.extend_from_slice(&data);
        let views = array(root, "bufferViews");
        views.push(json!({"buffer": 0, "byteOffset": offset, "byteLength": data.len()}));
        let view = views.len() - 1;
        let mime = if uri.to_lowercase().ends_with(".png") {
            "image/png"
        } else if uri.to_lowercase().ends_with(".webp") {
            "image/webp"
        } else if uri.to_lowercase().ends_with(".ktx2") {
            "image/ktx2"
        } else {
            "image/jpeg"
        };
        let im = &mut root["images"][i];
        im.as_object_mut().map(|o| o.remove("uri"));
        im["bufferView"] = json!(view);
        im["mimeType"] = json!(mime);
    }
    root["buffers"] = Value::Array(kept);
    Ok(bin)
}

/// Animation channels that drive the weights of a node whose mesh grew:
/// each keyframe's output gets `added` zeros (a new float accessor).
fn grow_animated_weights(
    doc: &Doc,
    root: &mut Value,
    bin: &mut Vec<u8>,
    nodes: &[(usize, usize)],
    added: usize,
    path: &Path,
) -> Result<()> {
    let Some(anims) = root.get("animations").and_then(Value::as_array).cloned() else { return Ok(()) };
    for (a, anim) in anims.iter().enumerate() {
        let channels = anim.get("channels").and_then(Value::as_array).cloned().unwrap_or_default();
        for ch in channels {
            let (Some(node), Some("weights")) =
                (ch.pointer("/target/node").and_then(Value::as_u64), ch.pointer("/target/path").and_then(Value::as_str))
            else {
                continue;
            };
            let Some(&(_, mesh)) = nodes.iter().find(|(n, _)| *n == node as usize) else { continue };
            let Some(s) = ch.get("sampler").and_then(Value::as_u64) else { continue };
            let Some(out) = anim.pointer(&format!("/samplers/{s}/output")).and_then(Value::as_u64) else { continue };
            let Some(input) = anim.pointer(&format!("/samplers/{s}/input")).and_then(Value::as_u64) else { continue };
            let old = doc.root.meshes[mesh].primitives.iter().map(|p| p.targets.len()).max().unwrap_or(0);
            let keys = doc.root.accessors.get(input as usize).map_or(0, |a| a.count as usize);
            let values = doc.floats(out as usize, 1, "animated weights")?;
            if keys == 0 || old == 0 || values.len() % keys != 0 {
                return Err(bad(path, format!("animation {a}: weights output {out} does not divide into {keys} keyframes")));
            }
            // Cubic spline samplers hold three values per keyframe.
            let per = values.len() / keys / old.max(1);
            let mut grown = Vec::with_capacity(values.len() + keys * per * added);
            for chunk in values.chunks(old) {
                grown.extend_from_slice(chunk);
                grown.extend(std::iter::repeat_n(0.0f32, added));
            }
            while !bin.len().is_multiple_of(4) {
                bin.push(0);
            }
            let offset = bin.len();
            for x in &grown {
                bin.extend(x.to_le_bytes());
            }
            let views = array(root, "bufferViews");
            views.push(json!({"buffer": 0, "byteOffset": offset, "byteLength": grown.len() * 4}));
            let view = views.len() - 1;
            let accessors = array(root, "accessors");
            accessors.push(json!({"bufferView": view, "componentType": 5126, "count": grown.len(), "type": "SCALAR"}));
            let acc = accessors.len() - 1;
            root["animations"][a]["samplers"][s as usize]["output"] = json!(acc);
        }
    }
    Ok(())
}

/// A VRM's blend-shape group (0.x) or custom expression (1.0) per new target.
fn add_vrm(root: &mut Value, new_index: &[(usize, usize)], nodes: &[(usize, usize)], extra: &[Shape]) {
    for (k, shape) in extra.iter().enumerate() {
        if let Some(groups) = root.pointer_mut("/extensions/VRM/blendShapeMaster/blendShapeGroups").and_then(Value::as_array_mut) {
            let binds: Vec<Value> = new_index.iter().map(|&(m, first)| json!({"mesh": m, "index": first + k, "weight": 100})).collect();
            groups.push(json!({"name": shape.name, "presetName": "unknown", "binds": binds, "materialValues": [], "isBinary": false}));
        }
        if let Some(ex) = root.pointer_mut("/extensions/VRMC_vrm/expressions") {
            let binds: Vec<Value> = nodes
                .iter()
                .filter_map(|&(n, m)| {
                    new_index.iter().find(|(mm, _)| *mm == m).map(|&(_, first)| json!({"node": n, "index": first + k, "weight": 1.0}))
                })
                .collect();
            if !ex.get("custom").is_some_and(Value::is_object) {
                ex["custom"] = json!({});
            }
            ex["custom"][&shape.name] = json!({"morphTargetBinds": binds, "isBinary": false});
        }
    }
}

/// GLB bytes: header, JSON chunk (space-padded), BIN chunk (zero-padded).
fn glb(root: &Value, bin: &[u8]) -> Vec<u8> {
    let mut root = root.clone();
    if let Some(b) = root.pointer_mut("/buffers/0") {
        b["byteLength"] = json!(bin.len());
    }
    let mut json = serde_json::to_vec(&root).expect("a JSON value serialises");
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut data = bin.to_vec();
    while !data.len().is_multiple_of(4) {
        data.push(0);
    }
    let total = 12 + 8 + json.len() + if data.is_empty() { 0 } else { 8 + data.len() };
    let mut out = Vec::with_capacity(total);
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((json.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(&json);
    if !data.is_empty() {
        out.extend((data.len() as u32).to_le_bytes());
        out.extend(b"BIN\0");
        out.extend(&data);
    }
    out
}
