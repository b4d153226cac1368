//! VRM avatars (`.vrm`, a glb): the blend-shape groups of VRM 0.x
//! (`extensions.VRM.blendShapeMaster.blendShapeGroups`, binds of mesh and
//! target with weights 0-100) and the expressions of VRM 1.0
//! (`extensions.VRMC_vrm.expressions.preset|custom`, binds of node and
//! target with weights 0-1) as named shapes. A group whose only bind is one
//! target at full weight names that target (VRM 0.x by its preset, `a`,
//! `blink_l`, ..., unless `unknown`, else its name; VRM 1.0 by its key,
//! `aa`, `blinkLeft`, ...); a group that blends several targets, or one at
//! part weight, is a new shape, that blend. Groups that bind no target
//! (material-only) are left out.

use std::collections::HashMap;

use serde_json::Value;
use sketchface_core::Result;

use crate::doc::Doc;

/// Which way a VRM avatar looks, as its version says: VRM 0.x
/// (`extensions.VRM`) faces -Z, VRM 1.0 (`extensions.VRMC_vrm`) +Z, both
/// with +Y up. `None` for other glTF files (found from the geometry).
pub fn facing(doc: &Doc) -> Option<sketchface_core::facing::Facing> {
    use sketchface_core::{Vec3, facing::Facing};
    let ext = &doc.root.extensions;
    if ext.contains_key("VRMC_vrm") {
        Some(Facing::declared(Vec3::z(), Vec3::y(), "the file is VRM 1.0 (VRMC_vrm), which faces +Z"))
    } else if let Some(v) = ext.get("VRM") {
        let version = v.get("specVersion").and_then(Value::as_str).unwrap_or("0.0");
        Some(Facing::declared(-Vec3::z(), Vec3::y(), format!("the file is VRM {version} (extensions.VRM), which faces -Z")))
    } else {
        None
    }
}

/// A group: its name and its binds as (mesh, target, weight in 0..1).
struct Group {
    name: String,
    binds: Vec<(usize, usize, f64)>,
}

fn groups(doc: &Doc) -> Vec<Group> {
    let ext = &doc.root.extensions;
    let mut out = Vec::new();
    if let Some(gs) = ext.get("VRM").and_then(|v| v.pointer("/blendShapeMaster/blendShapeGroups")).and_then(Value::as_array) {
        for g in gs {
            let preset = g.get("presetName").and_then(Value::as_str).unwrap_or("");
            let name = g.get("name").and_then(Value::as_str).unwrap_or("");
            let name = if !preset.is_empty() && preset != "unknown" { preset } else { name };
            if name.is_empty() {
                continue;
            }
            let binds = g
                .get("binds")
                .and_then(Value::as_array)
                .map(|bs| {
                    bs.iter()
                        .filter_map(|b| {
                            let mesh = b.get("mesh")?.as_u64()? as usize;
                            let index = b.get("index")?.as_u64()? as usize;
                            let w = b.get("weight").and_then(Value::as_f64).unwrap_or(100.0) / 100.0;
                            Some((mesh, index, w))
                        })
                        .collect()
                })
                .unwrap_or_default();
            out.push(Group { name: name.to_owned(), binds });
        }
    }
    if let Some(ex) = ext.get("VRMC_vrm").and_then(|v| v.get("expressions")) {
        for kind in ["preset", "custom"] {
            let Some(map) = ex.get(kind).and_then(Value::as_object) else { continue };
            for (name, e) in map {
                let binds = e
                    .get("morphTargetBinds")
                    .and_then(Value::as_array)
                    .map(|bs| {
                        bs.iter()
                            .filter_map(|b| {
                                let node = b.get("node")?.as_u64()? as usize;
                                let mesh = doc.root.nodes.get(node)?.mesh?;
                                let index = b.get("index")?.as_u64()? as usize;
                                let w = b.get("weight").and_then(Value::as_f64).unwrap_or(1.0);
                                Some((mesh, index, w))
                            })
                            .collect()
                    })
                    .unwrap_or_default();
                out.push(Group { name: name.clone(), binds });
            }
        }
    }
    out
}

/// Names and adds the groups' shapes (see the module docs). `names_of`
/// gives each mesh's target names; `shapes` are (name, sparse deltas).
pub(crate) fn apply(
    doc: &Doc,
    names_of: &[Vec<String>],
    shapes: &mut Vec<(String, Vec<(u32, [f32; 3])>)>,
    notes: &mut Vec<String>,
) -> Result<()> {
    let groups = groups(doc);
    if groups.is_empty() {
        return Ok(());
    }
    let original: HashMap<String, usize> = shapes.iter().enumerate().map(|(k, (n, _))| (n.clone(), k)).collect();
    let mut renamed = vec![false; shapes.len()];
    let (mut named, mut blends) = (0usize, 0usize);
    for g in groups {
        // Binds as shape indices, each once (the largest weight).
        let mut binds: Vec<(usize, f64)> = Vec::new();
        for &(mesh, index, w) in &g.binds {
            let Some(k) = names_of.get(mesh).and_then(|n| n.get(index)).and_then(|n| original.get(n)) else {
                notes.push(format!(
                    "VRM group `{}`: binds target {index} of mesh {mesh}, which is not drawn or does not exist; left out",
                    g.name
                ));
                continue;
            };
            if !w.is_finite() || w == 0.0 {
                continue;
            }
            match binds.iter_mut().find(|(j, _)| j == k) {
                Some(b) => b.1 = b.1.max(w),
                None => binds.push((*k, w)),
            }
        }
        if binds.is_empty() {
            continue;
        }
        let taken = |shapes: &[(String, Vec<(u32, [f32; 3])>)], name: &str| shapes.iter().any(|(n, _)| n == name);
        if let [(k, w)] = binds[..]
            && (w - 1.0).abs() < 1e-6
        {
            if shapes[k].0 == g.name {
                continue;
            }
            if !renamed[k] && !taken(shapes, &g.name) {
                shapes[k].0 = g.name.clone();
                renamed[k] = true;
                named += 1;
                continue;
            }
        }
        if taken(shapes, &g.name) {
            notes.push(format!("VRM group `{}`: a shape of that name exists; the group is left out", g.name));
            continue;
        }
        let mut sum: HashMap<u32, [f32; 3]> = HashMap::new();
        for &(k, w) in &binds {
            for &(v, d) in &shapes[k].1 {
                let e = sum.entry(v).or_insert([0.0; 3]);
                for c in 0..3 {
                    e[c] += (w * d[c] as f64) as f32;
                }
            }
        }
        let mut entries: Vec<(u32, [f32; 3])> = sum.into_iter().collect();
        entries.sort_by_key(|e| e.0);
        shapes.push((g.name, entries));
        renamed.push(true);
        blends += 1;
    }
    if named + blends > 0 {
        notes.push(format!("VRM: {named} shapes named by their blend-shape groups, {blends} groups added as blends of targets"));
    }
    Ok(())
}
