//! Reading a glTF 2.0 file (`.gltf`, `.glb`, `.vrm`) as a rig.
//!
//! Every mesh the default scene draws, each primitive, becomes part of one
//! vertex array, placed as every viewer draws it: an unskinned mesh by its
//! node's world matrix, a skinned one in the rest pose its skin gives it
//! (each vertex by its joints' world matrices times their inverse bind
//! matrices, blended by its weights; the node's own transform is ignored,
//! as the spec says). Morph targets become shapes, their deltas mapped by
//! the same per-vertex linear map, named from the mesh's
//! `extras.targetNames`, else the primitives', else the target accessors'
//! names, and merged by name across meshes. A VRM file's blend-shape groups
//! (0.x) or expressions (1.0) name the shapes they bind: a group of one
//! full-weight target names that target; a group that blends several is a
//! shape of its own.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Matrix3, Vector4};
use serde_json::Value;
use sketchface_core::{Error, LandmarkSet, LengthUnit, Mesh, Result, Rig, RigPart, RigReadOptions, Shape, Topology, UnitSource, Vec3};

use crate::doc::{Doc, Mat4};

#[derive(serde::Deserialize, Default)]
struct SketchfaceExtras {
    #[serde(default)]
    landmarks: BTreeMap<String, LandmarkSet>,
    #[serde(default)]
    groups: BTreeMap<String, Vec<u32>>,
    /// The unit the rig was in when sketchface wrote it (the file itself
    /// is metres).
    #[serde(default)]
    unit: Option<LengthUnit>,
}

/// How one drawn primitive's local vertices map into the rig.
pub(crate) struct Piece {
    pub mesh: usize,
    pub prim: usize,
    /// Its first vertex in the rig.
    pub first: u32,
    pub count: u32,
    /// Local to world for deltas: one map, or one per vertex (skinned).
    pub linear: Linear,
}

pub(crate) enum Linear {
    Uniform(Matrix3<f64>),
    PerVertex(Vec<Matrix3<f64>>),
}

impl Linear {
    pub fn at(&self, v: usize) -> &Matrix3<f64> {
        match self {
            Linear::Uniform(m) => m,
            Linear::PerVertex(ms) => &ms[v],
        }
    }
}

/// What reading found, beside the rig.
pub(crate) struct Read {
    pub rig: Rig,
    pub pieces: Vec<Piece>,
    /// Per mesh: its target names, in target order (empty for a mesh
    /// without targets or not drawn).
    pub target_names: Vec<Vec<String>>,
}

/// Reads a glTF rig (see the module docs).
///
/// # Errors
/// [`Error::Io`] if unreadable; [`Error::Parse`] for malformed or truncated
/// files, missing buffers, a required mesh compression that is not decoded
/// (Draco), clashing target names; [`Error::NoMorphTargets`] when no mesh
/// has morph targets; [`Error::NonFinite`] for NaN or infinite positions.
pub fn read_gltf(path: &Path, options: &RigReadOptions) -> Result<Rig> {
    let doc = Doc::read(path)?;
    let mut rig = read_doc(&doc, options)?.rig;
    rig.source = Some(path.to_owned());
    Ok(rig)
}

fn upper3(m: &Mat4) -> Matrix3<f64> {
    m.fixed_view::<3, 3>(0, 0).into_owned()
}

fn place(m: &Mat4, p: &[f32]) -> Vec3 {
    let q = m * Vector4::new(p[0] as f64, p[1] as f64, p[2] as f64, 1.0);
    Vec3::new(q.x, q.y, q.z)
}

/// The names of a mesh's targets (see the module docs); `None` where no
/// level names them.
fn target_names(doc: &Doc, mesh: usize, label: &str) -> Result<Vec<String>> {
    let m = &doc.root.meshes[mesh];
    let count = m.primitives.iter().map(|p| p.targets.len()).max().unwrap_or(0);
    let from_extras = |e: &Option<Value>| -> Option<Vec<String>> {
        let names = e.as_ref()?.get("targetNames")?.as_array()?;
        Some(names.iter().map(|n| n.as_str().map(str::to_owned).unwrap_or_default()).collect())
    };
    let clash = |what: &str, a: &[String], b: &[String], pa: usize, pb: usize| -> Error {
        let k = (0..a.len().max(b.len())).find(|&k| a.get(k) != b.get(k)).unwrap_or(0);
        Error::parse(
            &doc.path,
            None,
            format!(
                "mesh `{label}`: primitives {pa} and {pb} name target {k} differently in their {what} (`{}` and `{}`)",
                a.get(k).map_or("", String::as_str),
                b.get(k).map_or("", String::as_str)
            ),
            "give every primitive of a mesh the same target names (or put them once in the mesh's extras.targetNames)",
        )
    };
    let mut names: Option<Vec<String>> = from_extras(&m.extras);
    if names.is_none() {
        let mut first: Option<(usize, Vec<String>)> = None;
        for (pi, p) in m.primitives.iter().enumerate() {
            if let Some(n) = from_extras(&p.extras) {
                match &first {
                    Some((f, a)) if *a != n => return Err(clash("extras.targetNames", a, &n, *f, pi)),
                    Some(_) => {}
                    None => first = Some((pi, n)),
                }
            }
        }
        names = first.map(|(_, n)| n);
    }
    if names.is_none() {
        let mut first: Option<(usize, Vec<String>)> = None;
        for (pi, p) in m.primitives.iter().enumerate() {
            let n: Vec<String> = p
                .targets
                .iter()
                .map(|t| t.get("POSITION").and_then(|&a| doc.root.accessors.get(a)).and_then(|a| a.name.clone()).unwrap_or_default())
                .collect();
            if n.iter().all(String::is_empty) {
                continue;
            }
            match &first {
                Some((f, a)) if *a != n => return Err(clash("accessor names", a, &n, *f, pi)),
                Some(_) => {}
                None => first = Some((pi, n)),
            }
        }
        names = first.map(|(_, n)| n);
    }
    let names = names.unwrap_or_default();
    let out: Vec<String> = (0..count)
        .map(|k| names.get(k).filter(|n| !n.trim().is_empty()).cloned().unwrap_or_else(|| format!("{label}_target{k}")))
        .collect();
    for (k, n) in out.iter().enumerate() {
        if let Some(j) = out[..k].iter().position(|o| o == n) {
            return Err(Error::parse(
                &doc.path,
                None,
                format!("mesh `{label}`: targets {j} and {k} are both named `{n}`"),
                "give every morph target of a mesh its own name",
            ));
        }
    }
    Ok(out)
}

/// Per vertex, its skin's blended matrix at rest.
fn skin_matrices(
    doc: &Doc,
    node: usize,
    prim: &crate::doc::Primitive,
    world: &[Mat4],
    count: usize,
    where_: &str,
) -> Result<Option<Vec<Mat4>>> {
    let Some(s) = doc.root.nodes[node].skin else { return Ok(None) };
    let skin = doc
        .root
        .skins
        .get(s)
        .ok_or_else(|| Error::parse(&doc.path, None, format!("{where_}: skin {s} is not in the file"), "export the avatar again"))?;
    let ibm = match skin.inverse_bind_matrices {
        Some(a) => doc.floats(a, 16, &format!("skin {s} inverse bind matrices"))?,
        None => Mat4::identity().as_slice().iter().map(|&x| x as f32).cycle().take(16 * skin.joints.len()).collect(),
    };
    if ibm.len() < 16 * skin.joints.len() {
        return Err(Error::parse(&doc.path, None, format!("skin {s}: fewer inverse bind matrices than joints"), "export the avatar again"));
    }
    let joint: Vec<Mat4> = skin
        .joints
        .iter()
        .enumerate()
        .map(|(j, &n)| {
            let w = world.get(n).copied().unwrap_or_else(Mat4::identity);
            let b = Mat4::from_iterator(ibm[16 * j..16 * j + 16].iter().map(|&x| x as f64));
            w * b
        })
        .collect();
    let mut m = vec![Mat4::zeros(); count];
    let mut total = vec![0.0f64; count];
    for set in 0.. {
        let (Some(&ja), Some(&wa)) = (prim.attributes.get(&format!("JOINTS_{set}")), prim.attributes.get(&format!("WEIGHTS_{set}"))) else {
            break;
        };
        let js = doc.floats(ja, 4, &format!("{where_} JOINTS_{set}"))?;
        let ws = doc.floats(wa, 4, &format!("{where_} WEIGHTS_{set}"))?;
        if js.len() < 4 * count || ws.len() < 4 * count {
            return Err(Error::parse(
                &doc.path,
                None,
                format!("{where_}: JOINTS_{set}/WEIGHTS_{set} have fewer entries than vertices"),
                "export the avatar again",
            ));
        }
        for v in 0..count {
            for c in 0..4 {
                let w = ws[4 * v + c] as f64;
                if w == 0.0 {
                    continue;
                }
                let j = js[4 * v + c] as usize;
                let jm = joint.get(j).ok_or_else(|| {
                    Error::parse(
                        &doc.path,
                        None,
                        format!("{where_}: vertex {v} names joint {j}; the skin has {}", joint.len()),
                        "export the avatar again",
                    )
                })?;
                m[v] += jm * w;
                total[v] += w;
            }
        }
    }
    let fallback = world[node];
    for v in 0..count {
        if total[v] > 1e-12 {
            m[v] /= total[v];
        } else {
            m[v] = fallback;
        }
    }
    Ok(Some(m))
}

pub(crate) fn read_doc(doc: &Doc, options: &RigReadOptions) -> Result<Read> {
    let path = doc.path.as_path();
    let world = doc.world_matrices();
    let mut positions: Vec<Vec3> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    // Shape name -> sparse deltas over the vertices read so far.
    let mut shapes: Vec<(String, Vec<(u32, [f32; 3])>)> = Vec::new();
    let mut sidecar = SketchfaceExtras::default();
    let mut mesh_count = 0usize;
    let mut any_target = false;
    let mut pieces = Vec::new();
    let mut parts: Vec<RigPart> = Vec::new();
    let mut names_of: Vec<Vec<String>> = vec![Vec::new(); doc.root.meshes.len()];

    for node in doc.drawn_nodes() {
        let Some(mi) = doc.root.nodes[node].mesh else { continue };
        let Some(mesh) = doc.root.meshes.get(mi) else {
            return Err(Error::parse(
                path,
                None,
                format!("node {node} draws mesh {mi}, which is not in the file"),
                "export the file again",
            ));
        };
        mesh_count += 1;
        let label = mesh.name.clone().or_else(|| doc.root.nodes[node].name.clone()).unwrap_or_else(|| format!("mesh{mi}"));
        let names = target_names(doc, mi, &label)?;
        let part_first = positions.len() as u32;
        let mut skinned = false;
        for (pi, prim) in mesh.primitives.iter().enumerate() {
            let where_ = format!("mesh `{label}` primitive {pi}");
            let Some(&pa) = prim.attributes.get("POSITION") else {
                return Err(Error::parse(path, None, format!("{where_} has no POSITION attribute"), "every primitive needs positions"));
            };
            let local = doc.floats(pa, 3, &format!("{where_} POSITION"))?;
            let count = local.len() / 3;
            let base = positions.len() as u32;
            let skin = skin_matrices(doc, node, prim, &world, count, &where_)?;
            skinned |= skin.is_some();
            let linear = match &skin {
                Some(ms) => {
                    for v in 0..count {
                        positions.push(place(&ms[v], &local[3 * v..3 * v + 3]));
                    }
                    Linear::PerVertex(ms.iter().map(upper3).collect())
                }
                None => {
                    for v in 0..count {
                        positions.push(place(&world[node], &local[3 * v..3 * v + 3]));
                    }
                    Linear::Uniform(upper3(&world[node]))
                }
            };
            let idx: Vec<u32> = match prim.indices {
                Some(a) => doc.indices(a, &format!("{where_} indices"))?,
                None => (0..count as u32).collect(),
            };
            if let Some(bad) = idx.iter().find(|&&i| i as usize >= count) {
                return Err(Error::parse(
                    path,
                    None,
                    format!("{where_}: index {bad} out of range ({count} vertices)"),
                    "the file is corrupt: export it again",
                ));
            }
            match prim.mode.unwrap_or(4) {
                4 => triangles.extend(idx.chunks_exact(3).map(|t| [base + t[0], base + t[1], base + t[2]])),
                5 => {
                    for k in 2..idx.len() {
                        let t = if k % 2 == 0 { [idx[k - 2], idx[k - 1], idx[k]] } else { [idx[k - 1], idx[k - 2], idx[k]] };
                        triangles.push(t.map(|i| base + i));
                    }
                }
                6 => {
                    for k in 2..idx.len() {
                        triangles.push([idx[0], idx[k - 1], idx[k]].map(|i| base + i));
                    }
                }
                other => {
                    let what = match other {
                        0 => "points",
                        1..=3 => "lines",
                        _ => "an unknown primitive mode",
                    };
                    return Err(Error::parse(
                        path,
                        None,
                        format!("{where_} draws {what} (mode {other}), not triangles"),
                        "a face rig must be a triangle (or quad) surface; remove point and line primitives",
                    ));
                }
            }
            for (ti, target) in prim.targets.iter().enumerate() {
                any_target = true;
                let name = names[ti].clone();
                let k = match shapes.iter().position(|(n, _)| *n == name) {
                    Some(k) => k,
                    None => {
                        shapes.push((name, Vec::new()));
                        shapes.len() - 1
                    }
                };
                if let Some(&ta) = target.get("POSITION") {
                    let d = doc.floats(ta, 3, &format!("{where_} target {ti} POSITION"))?;
                    if d.len() != 3 * count {
                        return Err(Error::parse(
                            path,
                            None,
                            format!("{where_}: target {ti} has {} deltas for {count} vertices", d.len() / 3),
                            "the morph target data is corrupt: export it again",
                        ));
                    }
                    for v in 0..count {
                        let dv = &d[3 * v..3 * v + 3];
                        if dv != [0.0; 3] {
                            let w = linear.at(v) * nalgebra::Vector3::new(dv[0] as f64, dv[1] as f64, dv[2] as f64);
                            shapes[k].1.push((base + v as u32, [w.x as f32, w.y as f32, w.z as f32]));
                        }
                    }
                }
            }
            pieces.push(Piece { mesh: mi, prim: pi, first: base, count: count as u32, linear });
        }
        if let Some(s) = mesh.extras.as_ref().and_then(|e| e.get("sketchface"))
            && let Ok(s) = serde_json::from_value::<SketchfaceExtras>(s.clone())
        {
            sidecar = s;
        }
        names_of[mi] = names.clone();
        parts.push(RigPart { name: label, first: part_first, count: positions.len() as u32 - part_first, skinned, shapes: names.len() });
    }
    if mesh_count == 0 {
        return Err(Error::parse(path, None, "the file has no mesh", "export the face mesh with its morph targets"));
    }
    if !any_target {
        return Err(Error::NoMorphTargets { path: path.to_owned() });
    }
    if let Some(v) = sketchface_core::mesh::first_non_finite(&positions) {
        return Err(Error::NonFinite {
            path: path.to_owned(),
            line: None,
            vertex: v,
            value: format!("{:?}", [positions[v].x, positions[v].y, positions[v].z]),
        });
    }
    let mut notes = Vec::new();
    crate::vrm::apply(doc, &names_of, &mut shapes, &mut notes)?;

    // glTF is metres; the rig is read in the unit asked for, else the one
    // sketchface recorded when it wrote the file, else metres.
    let (unit, source) = match (options.unit, sidecar.unit) {
        (Some(u), _) => (u, UnitSource::Declared),
        (None, Some(u)) => (u, UnitSource::Declared),
        (None, None) => (LengthUnit::Metre, UnitSource::Format),
    };
    let from_m = unit.per_metre();
    if unit != LengthUnit::Metre {
        // Rounded to f32, the file's precision: a rig written from f32
        // centimetres comes back within one f32 step of what it was.
        for p in &mut positions {
            *p = (*p * from_m).map(|c| c as f32 as f64);
        }
        for (_, entries) in &mut shapes {
            for (_, d) in entries.iter_mut() {
                *d = d.map(|c| (c as f64 * from_m) as f32);
            }
        }
    }
    for e in doc.ignored_extensions() {
        notes.push(format!("extension {e}: not needed by the method (materials, textures and the like are not read)"));
    }
    let ctx = path.display().to_string();
    let topology = std::sync::Arc::new(Topology::from_triangles(&ctx, positions.len(), &triangles)?);
    let mesh = Mesh::new(&ctx, positions, topology)?;
    let shapes = shapes
        .into_iter()
        .map(|(name, mut entries)| {
            entries.sort_by_key(|e| e.0);
            // An instanced mesh drawn twice adds each vertex once per copy,
            // at its own index: no repeats arise; merge defensively.
            entries.dedup_by(|b, a| {
                if a.0 == b.0 {
                    for c in 0..3 {
                        a.1[c] += b.1[c];
                    }
                    true
                } else {
                    false
                }
            });
            let (idx, d): (Vec<u32>, Vec<[f32; 3]>) = entries.into_iter().unzip();
            Shape::from_sparse(name, idx, d).map_err(|e| Error::parse(path, None, e.to_string(), "the morph target data is corrupt"))
        })
        .collect::<Result<Vec<_>>>()?;
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let rig = Rig::new(name, mesh, shapes, sidecar.landmarks, sidecar.groups)
        .map_err(|e| Error::parse(path, None, e.to_string(), "the sketchface extras do not match this mesh"))?
        .with_unit(unit, source)
        .with_parts(parts, notes);
    let rig = match crate::vrm::facing(doc) {
        Some(f) => rig.with_facing(f),
        None => rig,
    };
    Ok(Read { rig, pieces, target_names: names_of })
}
