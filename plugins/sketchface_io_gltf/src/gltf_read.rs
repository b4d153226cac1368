//! Reading a glTF 2.0 file (`.gltf` or `.glb`) as a rig.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use sketchface_core::{Error, LandmarkSet, LengthUnit, Mesh, Result, Rig, RigReadOptions, Shape, Topology, UnitSource, Vec3};

type Mat4 = [[f32; 4]; 4];

fn mul(a: &Mat4, b: &Mat4) -> Mat4 {
    // Column-major: (a * b)[c][r] = sum_k a[k][r] * b[c][k].
    let mut m = [[0.0f32; 4]; 4];
    for c in 0..4 {
        for r in 0..4 {
            m[c][r] = (0..4).map(|k| a[k][r] * b[c][k]).sum();
        }
    }
    m
}

fn apply_point(m: &Mat4, p: [f32; 3]) -> Vec3 {
    let v = |r: usize| (m[0][r] * p[0] + m[1][r] * p[1] + m[2][r] * p[2] + m[3][r]) as f64;
    Vec3::new(v(0), v(1), v(2))
}

fn apply_vector(m: &Mat4, d: [f32; 3]) -> [f32; 3] {
    let v = |r: usize| m[0][r] * d[0] + m[1][r] * d[1] + m[2][r] * d[2];
    [v(0), v(1), v(2)]
}

const IDENTITY: Mat4 = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];

#[derive(serde::Deserialize, Default)]
struct MeshExtras {
    #[serde(default, rename = "targetNames")]
    target_names: Vec<String>,
    #[serde(default)]
    sketchface: Option<SketchfaceExtras>,
}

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

fn gltf_error(path: &Path, e: gltf::Error) -> Error {
    let line = match &e {
        gltf::Error::Deserialize(j) => Some(j.line()),
        _ => None,
    };
    Error::parse(
        path,
        line,
        format!("not a readable glTF 2.0 file: {e}"),
        "export the rig as glTF 2.0 (.glb or .gltf); the file may be truncated or not glTF at all",
    )
}

/// Reads a glTF rig (see the crate docs).
///
/// # Errors
/// [`Error::Io`] if unreadable; [`Error::Parse`] for malformed or truncated
/// files and missing buffers; [`Error::NoMorphTargets`] when no mesh has
/// morph targets; [`Error::NonFinite`] for NaN or infinite positions.
pub fn read_gltf(path: &Path, options: &RigReadOptions) -> Result<Rig> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, "cannot read", e))?;
    if bytes.is_empty() {
        return Err(Error::parse(path, None, "the file is empty", "export the rig as glTF 2.0"));
    }
    // gltf-json 1.4's validation indexes some arrays without a bounds check
    // (a mesh primitive's morph targets against an empty accessor list, found
    // by fuzzing): a panic there is a malformed file, reported as one.
    let parsed = std::panic::catch_unwind(|| gltf::Gltf::from_slice(&bytes)).map_err(|_| {
        Error::parse(
            path,
            None,
            "not a valid glTF: its JSON refers to accessors, buffer views or targets that are not there",
            "export the file again (Blender: File > Export > glTF 2.0), or check it with the Khronos glTF Validator",
        )
    })?;
    let gltf::Gltf { document, blob } = parsed.map_err(|e| gltf_error(path, e))?;
    let base = path.parent().filter(|p| !p.as_os_str().is_empty());
    let buffers = gltf::import_buffers(&document, base, blob).map_err(|e| gltf_error(path, e))?;
    for (k, b) in document.buffers().enumerate() {
        if buffers[k].len() < b.length() {
            return Err(Error::parse(
                path,
                None,
                format!("buffer {k} holds {} bytes but declares {}", buffers[k].len(), b.length()),
                "the file or its .bin is truncated: export it again",
            ));
        }
    }

    let mut positions: Vec<Vec3> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    // Shape name -> dense deltas over the vertices read so far.
    let mut shapes: Vec<(String, Vec<(u32, [f32; 3])>)> = Vec::new();
    let mut sidecar = SketchfaceExtras::default();
    let mut mesh_count = 0usize;
    let mut any_target = false;

    let roots: Vec<(gltf::Node, Mat4)> = match document.default_scene().or_else(|| document.scenes().next()) {
        Some(scene) => scene.nodes().map(|n| (n, IDENTITY)).collect(),
        None => document.nodes().map(|n| (n, IDENTITY)).collect(),
    };
    // Depth first, in document order: vertices keep the scene's order.
    let mut stack: Vec<(gltf::Node, Mat4)> = roots.into_iter().rev().collect();
    while let Some((node, parent)) = stack.pop() {
        let world = mul(&parent, &node.transform().matrix());
        let children: Vec<_> = node.children().collect();
        for child in children.into_iter().rev() {
            stack.push((child, world));
        }
        let Some(mesh) = node.mesh() else { continue };
        mesh_count += 1;
        let extras: MeshExtras = match mesh.extras() {
            Some(raw) => serde_json::from_str(raw.get()).unwrap_or_default(),
            None => MeshExtras::default(),
        };
        let mesh_label = mesh.name().map(str::to_owned).unwrap_or_else(|| format!("mesh{}", mesh.index()));
        for (pi, prim) in mesh.primitives().enumerate() {
            let where_ = format!("mesh `{mesh_label}` primitive {pi}");
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
            let Some(pos) = reader.read_positions() else {
                return Err(Error::parse(path, None, format!("{where_} has no POSITION attribute"), "every primitive needs positions"));
            };
            let base = positions.len() as u32;
            let local: Vec<[f32; 3]> = pos.collect();
            for p in &local {
                positions.push(apply_point(&world, *p));
            }
            let count = local.len() as u32;
            // gltf 1.4 hits `unreachable!` on indices that are not unsigned
            // bytes, shorts or ints (found by fuzzing): refuse them first.
            if let Some(acc) = prim.indices() {
                use gltf::accessor::{DataType, Dimensions};
                if !matches!(acc.data_type(), DataType::U8 | DataType::U16 | DataType::U32) || acc.dimensions() != Dimensions::Scalar {
                    return Err(Error::parse(
                        path,
                        None,
                        format!("{where_}: indices are {:?} {:?}, not unsigned integers", acc.dimensions(), acc.data_type()),
                        "export the mesh again: glTF indices are unsigned bytes, shorts or ints",
                    ));
                }
            }
            let idx: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..count).collect(),
            };
            if let Some(bad) = idx.iter().find(|&&i| i >= count) {
                return Err(Error::parse(
                    path,
                    None,
                    format!("{where_}: index {bad} out of range ({count} vertices)"),
                    "the file is corrupt: export it again",
                ));
            }
            use gltf::mesh::Mode;
            match prim.mode() {
                Mode::Triangles => triangles.extend(idx.chunks_exact(3).map(|t| [base + t[0], base + t[1], base + t[2]])),
                Mode::TriangleStrip => {
                    for k in 2..idx.len() {
                        let t = if k % 2 == 0 { [idx[k - 2], idx[k - 1], idx[k]] } else { [idx[k - 1], idx[k - 2], idx[k]] };
                        triangles.push(t.map(|i| base + i));
                    }
                }
                Mode::TriangleFan => {
                    for k in 2..idx.len() {
                        triangles.push([idx[0], idx[k - 1], idx[k]].map(|i| base + i));
                    }
                }
                other => {
                    return Err(Error::parse(
                        path,
                        None,
                        format!("{where_} draws {other:?}, not triangles"),
                        "a face rig must be a triangle (or quad) surface; remove point and line primitives",
                    ));
                }
            }
            for (ti, (tp, _, _)) in reader.read_morph_targets().enumerate() {
                any_target = true;
                let name = extras.target_names.get(ti).cloned().unwrap_or_else(|| format!("{mesh_label}_target{ti}"));
                let k = match shapes.iter().position(|(n, _)| *n == name) {
                    Some(k) => k,
                    None => {
                        shapes.push((name, Vec::new()));
                        shapes.len() - 1
                    }
                };
                if let Some(tp) = tp {
                    for (v, d) in tp.enumerate() {
                        if d != [0.0; 3] {
                            shapes[k].1.push((base + v as u32, apply_vector(&world, d)));
                        }
                    }
                }
            }
        }
        if let Some(s) = extras.sketchface {
            sidecar = s;
        }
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
    let ctx = path.display().to_string();
    let topology = Arc::new(Topology::from_triangles(&ctx, positions.len(), &triangles)?);
    let mesh = Mesh::new(&ctx, positions, topology)?;
    let shapes = shapes
        .into_iter()
        .map(|(name, mut entries)| {
            entries.sort_by_key(|e| e.0);
            let (idx, d): (Vec<u32>, Vec<[f32; 3]>) = entries.into_iter().unzip();
            Shape::from_sparse(name, idx, d).map_err(|e| Error::parse(path, None, e.to_string(), "the morph target data is corrupt"))
        })
        .collect::<Result<Vec<_>>>()?;
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    Rig::new(name, mesh, shapes, sidecar.landmarks, sidecar.groups)
        .map_err(|e| Error::parse(path, None, e.to_string(), "the sketchface extras do not match this mesh"))
        .map(|r| r.with_unit(unit, source))
}
