//! Writing a rig as a binary glTF (`.glb`).

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

use gltf::json;
use json::validation::Checked::Valid;
use json::validation::USize64;
use sketchface_core::{Error, Result, Rig};

/// Layout of the binary chunk while it is being filled.
struct Bin {
    data: Vec<u8>,
    views: Vec<json::buffer::View>,
}

impl Bin {
    /// Appends bytes as a new buffer view (4-byte aligned) and returns its index.
    fn view(&mut self, bytes: &[u8], target: Option<json::buffer::Target>) -> json::Index<json::buffer::View> {
        while !self.data.len().is_multiple_of(4) {
            self.data.push(0);
        }
        let offset = self.data.len();
        self.data.extend_from_slice(bytes);
        self.views.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            extensions: Default::default(),
            extras: Default::default(),
            name: None,
            target: target.map(Valid),
        });
        json::Index::new(self.views.len() as u32 - 1)
    }
}

fn f32_bytes(v: impl IntoIterator<Item = f32>) -> Vec<u8> {
    v.into_iter().flat_map(f32::to_le_bytes).collect()
}

fn u32_bytes(v: impl IntoIterator<Item = u32>) -> Vec<u8> {
    v.into_iter().flat_map(u32::to_le_bytes).collect()
}

fn min_max(points: impl Iterator<Item = [f32; 3]>) -> (json::Value, json::Value) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let to_json = |a: [f32; 3]| json::Value::from(a.iter().map(|&x| x as f64).collect::<Vec<_>>());
    (to_json(lo), to_json(hi))
}

fn accessor(
    view: Option<json::Index<json::buffer::View>>,
    count: usize,
    component: json::accessor::ComponentType,
    type_: json::accessor::Type,
    bounds: Option<(json::Value, json::Value)>,
) -> json::Accessor {
    let (min, max) = bounds.map_or((None, None), |(a, b)| (Some(a), Some(b)));
    json::Accessor {
        buffer_view: view,
        byte_offset: None,
        count: USize64::from(count),
        component_type: Valid(json::accessor::GenericComponentType(component)),
        extensions: Default::default(),
        extras: Default::default(),
        type_: Valid(type_),
        min,
        max,
        name: None,
        normalized: false,
        sparse: None,
    }
}

/// The `.glb` bytes of a rig (see the crate docs for the layout).
///
/// # Errors
/// [`Error::Invalid`] if the rig is too large for glTF's 32-bit sizes.
pub fn glb_bytes(rig: &Rig) -> Result<Vec<u8>> {
    glb_bytes_with(rig, &[])
}

/// [`glb_bytes`] with `extra` shapes after the rig's own (as if pushed
/// onto a copy of it, without copying the rig).
///
/// # Errors
/// As [`glb_bytes`].
pub fn glb_bytes_with(rig: &Rig, extra: &[sketchface_core::Shape]) -> Result<Vec<u8>> {
    use json::accessor::{ComponentType as C, Type as T};
    let ctx = || format!("writing rig `{}` as glb", rig.name);
    let mut root = json::Root::default();
    root.asset.generator = Some(format!("sketchface {}", env!("CARGO_PKG_VERSION")));
    let mut bin = Bin { data: Vec::new(), views: Vec::new() };

    // glTF is metres: positions and deltas are converted from the rig's
    // unit (in f64, then rounded once to f32); the unit goes in the extras
    // so sketchface reads the rig back in its own unit.
    let to_m = rig.unit.metres();
    let m = |c: f64| (c * to_m) as f32;
    let positions: Vec<[f32; 3]> = rig.neutral.positions.iter().map(|p| [m(p.x), m(p.y), m(p.z)]).collect();
    let view = bin.view(&f32_bytes(positions.iter().flatten().copied()), Some(json::buffer::Target::ArrayBuffer));
    let pos_acc = root.push(accessor(Some(view), positions.len(), C::F32, T::Vec3, Some(min_max(positions.iter().copied()))));

    let tris = rig.neutral.topology.triangles();
    let view = bin.view(&u32_bytes(tris.iter().flatten().copied()), Some(json::buffer::Target::ElementArrayBuffer));
    let idx_acc = root.push(accessor(Some(view), tris.len() * 3, C::U32, T::Scalar, None));

    let n = positions.len();
    let mut targets = Vec::with_capacity(rig.shapes.len() + extra.len());
    for shape in rig.shapes.iter().chain(extra) {
        let k = shape.indices().len();
        let deltas: Vec<[f32; 3]> = shape.deltas().iter().map(|d| d.map(|c| if to_m == 1.0 { c } else { m(c as f64) })).collect();
        let mut acc = accessor(None, n, C::F32, T::Vec3, None);
        // Entries not listed in a sparse accessor are zero; min/max cover them.
        let bounds = min_max(deltas.iter().copied().chain((k < n).then_some([0.0; 3])));
        acc.min = Some(bounds.0);
        acc.max = Some(bounds.1);
        if k == 0 {
            // A shape that moves nothing: a dense view of zeros (an accessor
            // without any view is valid glTF, but gltf-rs and so this
            // project's own reader refuse it; found by fuzzing).
            acc.buffer_view = Some(bin.view(&vec![0u8; 12 * n], None));
        } else {
            let iv = bin.view(&u32_bytes(shape.indices().iter().copied()), None);
            let vv = bin.view(&f32_bytes(deltas.iter().flatten().copied()), None);
            acc.sparse = Some(json::accessor::sparse::Sparse {
                count: USize64::from(k),
                indices: json::accessor::sparse::Indices {
                    buffer_view: iv,
                    byte_offset: USize64(0),
                    component_type: Valid(json::accessor::IndexComponentType(C::U32)),
                    extensions: Default::default(),
                    extras: Default::default(),
                },
                values: json::accessor::sparse::Values {
                    buffer_view: vv,
                    byte_offset: USize64(0),
                    extensions: Default::default(),
                    extras: Default::default(),
                },
                extensions: Default::default(),
                extras: Default::default(),
            });
        }
        let a = root.push(acc);
        let mut t = json::mesh::MorphTarget { positions: None, normals: None, tangents: None };
        t.positions = Some(a);
        targets.push(t);
    }

    let extras = serde_json::json!({
        "targetNames": rig.shapes.iter().chain(extra).map(|s| s.name.as_str()).collect::<Vec<_>>(),
        "sketchface": { "landmarks": &rig.landmarks, "groups": &rig.groups, "unit": rig.unit },
    });
    let extras = serde_json::value::to_raw_value(&extras).map_err(|e| Error::invalid(ctx(), e.to_string(), "report this bug"))?;
    let mut attributes = BTreeMap::new();
    attributes.insert(Valid(json::mesh::Semantic::Positions), pos_acc);
    let primitive = json::mesh::Primitive {
        attributes,
        extensions: Default::default(),
        extras: Default::default(),
        indices: Some(idx_acc),
        material: None,
        mode: Valid(json::mesh::Mode::Triangles),
        targets: (!targets.is_empty()).then_some(targets),
    };
    let mesh = root.push(json::Mesh {
        extensions: Default::default(),
        extras: Some(extras),
        name: Some(rig.name.clone()),
        primitives: vec![primitive],
        weights: (rig.shapes.len() + extra.len() > 0).then(|| vec![0.0; rig.shapes.len() + extra.len()]),
    });
    let node = root.push(json::Node { mesh: Some(mesh), name: Some(rig.name.clone()), ..Default::default() });
    let scene = root.push(json::Scene { extensions: Default::default(), extras: Default::default(), name: None, nodes: vec![node] });
    root.scene = Some(scene);
    while !bin.data.len().is_multiple_of(4) {
        bin.data.push(0);
    }
    if bin.data.len() > u32::MAX as usize / 2 {
        return Err(Error::invalid(ctx(), "the binary data exceeds glTF's 2 GB limit", "write an OBJ folder instead"));
    }
    root.buffers.push(json::Buffer {
        byte_length: USize64::from(bin.data.len()),
        extensions: Default::default(),
        extras: Default::default(),
        name: None,
        uri: None,
    });
    root.buffer_views = bin.views;
    let json = json::serialize::to_vec(&root).map_err(|e| Error::invalid(ctx(), e.to_string(), "report this bug"))?;
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0, // computed by to_vec
        },
        json: Cow::Owned(json),
        bin: Some(Cow::Owned(bin.data)),
    };
    glb.to_vec().map_err(|e| Error::invalid(ctx(), e.to_string(), "report this bug"))
}

/// Writes a rig as `.glb`, atomically.
///
/// # Errors
/// [`Error::Io`] if the file cannot be written.
pub fn write_glb(rig: &Rig, path: &Path) -> Result<()> {
    let bytes = glb_bytes(rig)?;
    sketchface_core::atomic::write_bytes_atomic(path, &bytes)
}
