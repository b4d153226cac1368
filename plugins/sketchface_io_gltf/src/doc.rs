//! A glTF 2.0 document as the reader needs it: the JSON (the parts that
//! place geometry: scenes, nodes, meshes, skins, accessors, buffer views,
//! buffers, and the extensions that carry shapes), the buffers, and the
//! accessors decoded as exporters ship them: `KHR_mesh_quantization`
//! (normalized and integer components of every type), sparse accessors,
//! and `EXT_meshopt_compression` buffer views (decoded with `meshopt`).
//!
//! Materials, textures and images are never read, so a texture extension
//! (`KHR_texture_basisu`, `EXT_texture_webp`) or an image file that is not
//! there cannot fail a rig. The JSON is read with our own small serde
//! structs rather than gltf-json's `Root`: every field is optional here, an
//! unknown value of an enumeration is a clear error only where the method
//! reads it, and validation runs on exactly what is read.

use std::borrow::Cow;
use std::cell::RefCell;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::rc::Rc;

use serde::Deserialize;
use serde_json::{Map, Value};
use sketchface_core::{Error, Result};

/// Extensions this reader decodes.
pub const DECODED: &[&str] = &["KHR_mesh_quantization", "EXT_meshopt_compression", "KHR_meshopt_compression", "VRM", "VRMC_vrm"];

/// Extensions that carry geometry this reader cannot decode: required, they
/// are an error naming the way to a readable file.
pub const UNSUPPORTED_GEOMETRY: &[(&str, &str)] = &[(
    "KHR_draco_mesh_compression",
    "decompress it (`npx @gltf-transform/cli copy in.glb out.glb` writes it without Draco; or re-export it with compression off, or with meshopt: `gltfpack -i in.glb -o out.glb -cc`)",
)];

/// Largest element count of an accessor (2^28: far past any face rig,
/// short of an allocation a malformed count could ask for).
const MAX_ELEMENTS: u64 = 1 << 28;

#[derive(Deserialize, Default, Debug)]
#[serde(default, rename_all = "camelCase")]
pub struct Root {
    pub extensions_used: Vec<String>,
    pub extensions_required: Vec<String>,
    pub scene: Option<usize>,
    pub scenes: Vec<Scene>,
    pub nodes: Vec<Node>,
    pub meshes: Vec<MeshJ>,
    pub accessors: Vec<Accessor>,
    pub buffer_views: Vec<View>,
    pub buffers: Vec<Buffer>,
    pub skins: Vec<Skin>,
    pub extensions: Map<String, Value>,
}

#[derive(Deserialize, Default, Debug)]
#[serde(default)]
pub struct Scene {
    pub nodes: Vec<usize>,
}

#[derive(Deserialize, Default, Debug)]
#[serde(default)]
pub struct Node {
    pub name: Option<String>,
    pub children: Vec<usize>,
    pub mesh: Option<usize>,
    pub skin: Option<usize>,
    pub matrix: Option<[f64; 16]>,
    pub translation: Option<[f64; 3]>,
    pub rotation: Option<[f64; 4]>,
    pub scale: Option<[f64; 3]>,
}

#[derive(Deserialize, Default, Debug)]
#[serde(default)]
pub struct MeshJ {
    pub name: Option<String>,
    pub primitives: Vec<Primitive>,
    pub extras: Option<Value>,
}

#[derive(Deserialize, Default, Debug)]
#[serde(default)]
pub struct Primitive {
    pub attributes: BTreeMap<String, usize>,
    pub indices: Option<usize>,
    pub mode: Option<u32>,
    pub targets: Vec<BTreeMap<String, usize>>,
    pub extras: Option<Value>,
    pub extensions: Map<String, Value>,
}

#[derive(Deserialize, Default, Debug)]
#[serde(default, rename_all = "camelCase")]
pub struct Accessor {
    pub buffer_view: Option<usize>,
    pub byte_offset: u64,
    pub count: u64,
    pub component_type: u32,
    #[serde(rename = "type")]
    pub type_: String,
    pub normalized: bool,
    pub sparse: Option<Sparse>,
    pub name: Option<String>,
}

#[derive(Deserialize, Default, Debug)]
#[serde(default, rename_all = "camelCase")]
pub struct Sparse {
    pub count: u64,
    pub indices: SparseIndices,
    pub values: SparseValues,
}

#[derive(Deserialize, Default, Debug)]
#[serde(default, rename_all = "camelCase")]
pub struct SparseIndices {
    pub buffer_view: usize,
    pub byte_offset: u64,
    pub component_type: u32,
}

#[derive(Deserialize, Default, Debug)]
#[serde(default, rename_all = "camelCase")]
pub struct SparseValues {
    pub buffer_view: usize,
    pub byte_offset: u64,
}

#[derive(Deserialize, Default, Debug)]
#[serde(default, rename_all = "camelCase")]
pub struct View {
    pub buffer: usize,
    pub byte_offset: u64,
    pub byte_length: u64,
    pub byte_stride: Option<u64>,
    pub extensions: Map<String, Value>,
}

#[derive(Deserialize, Default, Debug)]
#[serde(default, rename_all = "camelCase")]
pub struct Buffer {
    pub uri: Option<String>,
    pub byte_length: u64,
    pub extensions: Map<String, Value>,
}

#[derive(Deserialize, Default, Debug)]
#[serde(default, rename_all = "camelCase")]
pub struct Skin {
    pub joints: Vec<usize>,
    pub inverse_bind_matrices: Option<usize>,
}

/// `EXT_meshopt_compression` on a buffer view.
#[derive(Deserialize, Debug)]
#[serde(rename_all = "camelCase")]
struct Meshopt {
    buffer: usize,
    #[serde(default)]
    byte_offset: u64,
    byte_length: u64,
    byte_stride: u64,
    count: u64,
    mode: String,
    #[serde(default)]
    filter: Option<String>,
}

/// The loaded document.
pub struct Doc {
    pub path: PathBuf,
    pub root: Root,
    /// The GLB binary chunk, when the file is a GLB.
    blob: Option<Vec<u8>>,
    buffers: RefCell<HashMap<usize, Rc<Vec<u8>>>>,
    views: RefCell<HashMap<usize, Rc<Vec<u8>>>>,
    /// The file's size: an accessor with no data of its own (zeros, or
    /// sparse) may not ask for more elements than a few per byte.
    file_len: usize,
}

/// Column-major 4x4 (glTF's order).
pub type Mat4 = nalgebra::Matrix4<f64>;

impl Doc {
    /// Parses a `.gltf`/`.glb`/`.vrm` file's container and JSON.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, "cannot read", e))?;
        Self::from_bytes(path, &bytes)
    }

    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Self> {
        if bytes.is_empty() {
            return Err(Error::parse(path, None, "the file is empty", "export the rig as glTF 2.0 (.glb, .gltf or .vrm)"));
        }
        let (json, blob): (Cow<[u8]>, Option<Vec<u8>>) = if bytes.starts_with(b"glTF") {
            let glb = gltf::binary::Glb::from_slice(bytes).map_err(|e| {
                Error::parse(
                    path,
                    None,
                    format!("not a readable glTF 2.0 file (binary container: {e})"),
                    "the file is truncated or not a .glb: export it again",
                )
            })?;
            (Cow::Owned(glb.json.into_owned()), glb.bin.map(Cow::into_owned))
        } else {
            (Cow::Borrowed(bytes), None)
        };
        let root: Root = serde_json::from_slice(&json).map_err(|e| {
            Error::parse(
                path,
                Some(e.line()),
                format!("not a readable glTF 2.0 file: {e}"),
                "export the rig as glTF 2.0 (.glb or .gltf); the file may be truncated or not glTF at all",
            )
        })?;
        let doc = Self { path: path.to_owned(), root, blob, buffers: RefCell::default(), views: RefCell::default(), file_len: bytes.len() };
        for ext in &doc.root.extensions_required {
            if let Some((_, fix)) = UNSUPPORTED_GEOMETRY.iter().find(|(n, _)| n == ext) {
                return Err(Error::parse(
                    path,
                    None,
                    format!("the file requires `{ext}`, a mesh compression sketchface does not decode"),
                    *fix,
                ));
            }
        }
        Ok(doc)
    }

    fn err(&self, what: impl Into<String>) -> Error {
        Error::parse(
            &self.path,
            None,
            what.into(),
            "the file is corrupt or truncated: export it again (or check it with the Khronos glTF Validator)",
        )
    }

    /// The extensions the file uses that the reader has no need of (a line
    /// each for `info`).
    pub fn ignored_extensions(&self) -> Vec<String> {
        let mut v: Vec<String> = self.root.extensions_used.iter().filter(|e| !DECODED.contains(&e.as_str())).cloned().collect();
        v.sort();
        v.dedup();
        v
    }

    /// Whether the file is a GLB with a binary chunk.
    pub fn has_blob(&self) -> bool {
        self.blob.is_some()
    }

    /// The bytes of buffer `k` (loaded on first use).
    pub fn buffer_bytes(&self, k: usize) -> Result<Rc<Vec<u8>>> {
        self.buffer(k)
    }

    fn buffer(&self, k: usize) -> Result<Rc<Vec<u8>>> {
        if let Some(b) = self.buffers.borrow().get(&k) {
            return Ok(b.clone());
        }
        let b = self.root.buffers.get(k).ok_or_else(|| self.err(format!("buffer {k} is not in the file")))?;
        let data = match &b.uri {
            None => match (&self.blob, k) {
                (Some(blob), 0) => blob.clone(),
                _ if b.extensions.get("EXT_meshopt_compression").or(b.extensions.get("KHR_meshopt_compression")).is_some() => {
                    return Err(
                        self.err(format!("buffer {k} is a meshopt fallback with no data, and a view that is not compressed reads it"))
                    );
                }
                _ => return Err(self.err(format!("buffer {k} has no uri and is not the GLB's binary chunk"))),
            },
            Some(uri) if uri.starts_with("data:") => {
                let Some((_, payload)) = uri.split_once(";base64,") else {
                    return Err(self.err(format!("buffer {k}'s data uri is not base64")));
                };
                use base64::Engine;
                base64::engine::general_purpose::STANDARD
                    .decode(payload)
                    .map_err(|e| self.err(format!("buffer {k}'s data uri does not decode: {e}")))?
            }
            Some(uri) => {
                let decoded = percent_decode(uri);
                let file = self.path.parent().unwrap_or(Path::new("")).join(&decoded);
                std::fs::read(&file).map_err(|e| {
                    Error::parse(
                        &self.path,
                        None,
                        format!("buffer {k} is in `{}`, which cannot be read: {e}", file.display()),
                        "keep the .bin beside the .gltf, or export a .glb",
                    )
                })?
            }
        };
        if (data.len() as u64) < b.byte_length {
            return Err(Error::parse(
                &self.path,
                None,
                format!("buffer {k} holds {} bytes but declares {}", data.len(), b.byte_length),
                "the file or its .bin is truncated: export it again",
            ));
        }
        let rc = Rc::new(data);
        self.buffers.borrow_mut().insert(k, rc.clone());
        Ok(rc)
    }

    /// The bytes of buffer view `k`, decoded when it is meshopt-compressed.
    pub fn view(&self, k: usize) -> Result<(Rc<Vec<u8>>, usize, Option<usize>)> {
        let v = self.root.buffer_views.get(k).ok_or_else(|| self.err(format!("buffer view {k} is not in the file")))?;
        let stride = v.byte_stride.map(|s| s as usize);
        if let Some(d) = self.views.borrow().get(&k) {
            return Ok((d.clone(), 0, stride));
        }
        let ext = v.extensions.get("EXT_meshopt_compression").or(v.extensions.get("KHR_meshopt_compression"));
        match ext {
            None => {
                let b = self.buffer(v.buffer)?;
                let end = v.byte_offset.checked_add(v.byte_length).filter(|&e| e <= b.len() as u64);
                if end.is_none() {
                    return Err(self.err(format!(
                        "buffer view {k} ({} bytes at {}) runs past its buffer's {} bytes",
                        v.byte_length,
                        v.byte_offset,
                        b.len()
                    )));
                }
                // The whole buffer, with the view's offset: no copy.
                Ok((b, v.byte_offset as usize, stride))
            }
            Some(m) => {
                let m: Meshopt = serde_json::from_value(m.clone())
                    .map_err(|e| self.err(format!("buffer view {k}: its EXT_meshopt_compression is malformed: {e}")))?;
                let data = self.decode_meshopt(k, &m)?;
                let rc = Rc::new(data);
                self.views.borrow_mut().insert(k, rc.clone());
                Ok((rc, 0, Some(m.byte_stride as usize)))
            }
        }
    }

    fn decode_meshopt(&self, k: usize, m: &Meshopt) -> Result<Vec<u8>> {
        let src = self.buffer(m.buffer)?;
        let end = m.byte_offset.checked_add(m.byte_length).filter(|&e| e <= src.len() as u64);
        if end.is_none() {
            return Err(self.err(format!("buffer view {k}: its compressed data runs past buffer {}", m.buffer)));
        }
        let src = &src[m.byte_offset as usize..(m.byte_offset + m.byte_length) as usize];
        let size = m.count.checked_mul(m.byte_stride).filter(|&s| s <= MAX_ELEMENTS * 16 && m.count <= MAX_ELEMENTS);
        let Some(size) = size else {
            return Err(self.err(format!("buffer view {k}: {} elements of {} bytes is too large", m.count, m.byte_stride)));
        };
        let (count, stride) = (m.count as usize, m.byte_stride as usize);
        if stride == 0 {
            return Err(self.err(format!("buffer view {k}: meshopt byteStride is 0")));
        }
        // u32 storage: the decoders and filters write 4-byte aligned words.
        let mut out = vec![0u32; (size as usize).div_ceil(4)];
        let dst = out.as_mut_ptr().cast::<std::ffi::c_void>();
        let rc = match m.mode.as_str() {
            "ATTRIBUTES" => {
                if stride % 4 != 0 || stride > 256 {
                    return Err(self.err(format!("buffer view {k}: meshopt ATTRIBUTES stride {stride} is not a multiple of 4 up to 256")));
                }
                // SAFETY: `dst` holds count * stride bytes; `src` is a live slice.
                unsafe { meshopt::ffi::meshopt_decodeVertexBuffer(dst, count, stride, src.as_ptr(), src.len()) }
            }
            "TRIANGLES" | "INDICES" => {
                if stride != 2 && stride != 4 {
                    return Err(self.err(format!("buffer view {k}: meshopt index stride {stride} is not 2 or 4")));
                }
                if m.mode == "TRIANGLES" && count % 3 != 0 {
                    return Err(self.err(format!("buffer view {k}: meshopt TRIANGLES count {count} is not a multiple of 3")));
                }
                // SAFETY: as above.
                unsafe {
                    if m.mode == "TRIANGLES" {
                        meshopt::ffi::meshopt_decodeIndexBuffer(dst, count, stride, src.as_ptr(), src.len())
                    } else {
                        meshopt::ffi::meshopt_decodeIndexSequence(dst, count, stride, src.as_ptr(), src.len())
                    }
                }
            }
            other => return Err(self.err(format!("buffer view {k}: meshopt mode `{other}` is not ATTRIBUTES, TRIANGLES or INDICES"))),
        };
        if rc != 0 {
            return Err(self.err(format!("buffer view {k}: its meshopt data does not decode (code {rc})")));
        }
        match m.filter.as_deref().unwrap_or("NONE") {
            "NONE" => {}
            f @ ("OCTAHEDRAL" | "QUATERNION" | "EXPONENTIAL") => {
                let ok = match f {
                    "OCTAHEDRAL" => stride == 4 || stride == 8,
                    "QUATERNION" => stride == 8,
                    _ => stride % 4 == 0,
                };
                if !ok || m.mode != "ATTRIBUTES" {
                    return Err(self.err(format!("buffer view {k}: meshopt filter {f} with mode {} and stride {stride}", m.mode)));
                }
                // SAFETY: the buffer holds count * stride bytes, stride as the filter needs.
                unsafe {
                    match f {
                        "OCTAHEDRAL" => meshopt::ffi::meshopt_decodeFilterOct(dst, count, stride),
                        "QUATERNION" => meshopt::ffi::meshopt_decodeFilterQuat(dst, count, stride),
                        _ => meshopt::ffi::meshopt_decodeFilterExp(dst, count, stride),
                    }
                }
            }
            other => return Err(self.err(format!("buffer view {k}: meshopt filter `{other}` is unknown"))),
        }
        let mut bytes: Vec<u8> = out.iter().flat_map(|w| w.to_le_bytes()).collect();
        bytes.truncate(size as usize);
        Ok(bytes)
    }

    /// Accessor `k` as floats, `width` components an element (`VEC3`: 3,
    /// `MAT4`: 16), normalized integers mapped as glTF says and plain
    /// integers as their values; sparse entries applied.
    pub fn floats(&self, k: usize, width: usize, what: &str) -> Result<Vec<f32>> {
        let a = self.root.accessors.get(k).ok_or_else(|| self.err(format!("{what}: accessor {k} is not in the file")))?;
        let expect = match width {
            1 => "SCALAR",
            2 => "VEC2",
            3 => "VEC3",
            4 => "VEC4",
            16 => "MAT4",
            _ => unreachable!("widths used by the reader"),
        };
        if a.type_ != expect {
            return Err(self.err(format!("{what}: accessor {k} is {}, not {expect}", a.type_)));
        }
        if a.count > MAX_ELEMENTS {
            return Err(self.err(format!("{what}: accessor {k} declares {} elements", a.count)));
        }
        let n = a.count as usize;
        let size = component_size(a.component_type)
            .ok_or_else(|| self.err(format!("{what}: accessor {k} has component type {}", a.component_type)))?;
        if a.buffer_view.is_none() && n * width > (4 * self.file_len).max(1 << 16) {
            return Err(self.err(format!("{what}: accessor {k} asks for {n} elements with no data of its own")));
        }
        // The data must be there before anything is allocated for it.
        // MAT4 columns are 4, 8 or 16 bytes: never padded (only MAT2 and
        // MAT3 of small components are).
        let elem = width * size;
        let source = match a.buffer_view {
            Some(view) => {
                let (data, base, stride) = self.view(view)?;
                let stride = stride.filter(|&s| s > 0).unwrap_or(elem);
                let start = (base as u64).saturating_add(a.byte_offset);
                let last_end = if n == 0 {
                    start
                } else {
                    start.saturating_add((n as u64 - 1).saturating_mul(stride as u64)).saturating_add(elem as u64)
                };
                let limit = if self.views.borrow().contains_key(&view) {
                    data.len() as u64
                } else {
                    let v = &self.root.buffer_views[view];
                    v.byte_offset.saturating_add(v.byte_length)
                };
                if last_end > limit {
                    return Err(self.err(format!("{what}: accessor {k} ({n} elements) runs past its buffer view {view}")));
                }
                Some((data, start as usize, stride))
            }
            None => None,
        };
        let mut out = vec![0f32; n * width];
        if let Some((data, start, stride)) = source {
            for i in 0..n {
                let e = start + i * stride;
                for c in 0..width {
                    let off = e + c * size;
                    out[i * width + c] = component(&data[off..off + size], a.component_type, a.normalized);
                }
            }
        }
        if let Some(s) = &a.sparse {
            if s.count > a.count || s.count as usize > self.file_len {
                return Err(self.err(format!("{what}: accessor {k}'s sparse count {} exceeds its count {}", s.count, a.count)));
            }
            let idx = self.indices_raw(s.indices.buffer_view, s.indices.byte_offset, s.indices.component_type, s.count as usize, what)?;
            let (data, base, _) = self.view(s.values.buffer_view)?;
            let start64 = (base as u64).saturating_add(s.values.byte_offset);
            let need = start64.saturating_add(s.count.saturating_mul((width * size) as u64));
            if need > data.len() as u64 {
                return Err(self.err(format!("{what}: accessor {k}'s sparse values run past their buffer view")));
            }
            let start = start64 as usize;
            for (j, &i) in idx.iter().enumerate() {
                if i as usize >= n {
                    return Err(self.err(format!("{what}: accessor {k}'s sparse index {i} is out of range ({n} elements)")));
                }
                for c in 0..width {
                    let off = start + (j * width + c) * size;
                    out[i as usize * width + c] = component(&data[off..off + size], a.component_type, a.normalized);
                }
            }
        }
        if let Some(bad) = out.iter().find(|x| !x.is_finite()) {
            return Err(Error::parse(
                &self.path,
                None,
                format!("{what}: accessor {k} holds {bad}"),
                "every coordinate must be a finite number: export again",
            ));
        }
        Ok(out)
    }

    /// Accessor `k` as vertex indices (`SCALAR` of unsigned bytes, shorts or ints).
    pub fn indices(&self, k: usize, what: &str) -> Result<Vec<u32>> {
        let a = self.root.accessors.get(k).ok_or_else(|| self.err(format!("{what}: accessor {k} is not in the file")))?;
        if a.type_ != "SCALAR" || !matches!(a.component_type, 5121 | 5123 | 5125) {
            return Err(Error::parse(
                &self.path,
                None,
                format!("{what}: indices are {} of component type {}, not unsigned integers", a.type_, a.component_type),
                "export the mesh again: glTF indices are unsigned bytes, shorts or ints",
            ));
        }
        if a.sparse.is_some() || a.buffer_view.is_none() {
            // Rare for indices; read through the float path would lose
            // precision past 2^24, so decode each way exactly.
            let f = self.floats(k, 1, what)?;
            return Ok(f.into_iter().map(|x| x as u32).collect());
        }
        self.indices_raw(a.buffer_view.unwrap_or(0), a.byte_offset, a.component_type, a.count as usize, what)
    }

    fn indices_raw(&self, view: usize, offset: u64, ty: u32, count: usize, what: &str) -> Result<Vec<u32>> {
        let size = match ty {
            5121 => 1,
            5123 => 2,
            5125 => 4,
            _ => return Err(self.err(format!("{what}: index component type {ty} is not an unsigned integer"))),
        };
        if count as u64 > MAX_ELEMENTS {
            return Err(self.err(format!("{what}: {count} indices")));
        }
        let (data, base, stride) = self.view(view)?;
        let stride = stride.filter(|&s| s > 0).unwrap_or(size);
        let start = (base as u64).saturating_add(offset);
        let end = if count == 0 {
            start
        } else {
            start.saturating_add((count as u64 - 1).saturating_mul(stride as u64)).saturating_add(size as u64)
        };
        if end > data.len() as u64 {
            return Err(self.err(format!("{what}: {count} indices run past buffer view {view}")));
        }
        Ok((0..count)
            .map(|i| {
                let o = start as usize + i * stride;
                match size {
                    1 => u32::from(data[o]),
                    2 => u32::from(u16::from_le_bytes([data[o], data[o + 1]])),
                    _ => u32::from_le_bytes([data[o], data[o + 1], data[o + 2], data[o + 3]]),
                }
            })
            .collect())
    }

    /// A node's local transform (matrix, or T * R * S).
    pub fn local(&self, node: &Node) -> Mat4 {
        if let Some(m) = node.matrix {
            return Mat4::from_column_slice(&m);
        }
        let t = node.translation.unwrap_or([0.0; 3]);
        let r = node.rotation.unwrap_or([0.0, 0.0, 0.0, 1.0]);
        let s = node.scale.unwrap_or([1.0; 3]);
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r[3], r[0], r[1], r[2]));
        let mut m = q.to_homogeneous();
        for c in 0..3 {
            for row in 0..3 {
                m[(row, c)] *= s[c];
            }
        }
        m[(0, 3)] = t[0];
        m[(1, 3)] = t[1];
        m[(2, 3)] = t[2];
        m
    }

    /// Every node's world matrix (its parents' chain from the scene roots;
    /// nodes outside the scene graph, or in a cycle, keep their local).
    pub fn world_matrices(&self) -> Vec<Mat4> {
        let nodes = &self.root.nodes;
        let mut world: Vec<Option<Mat4>> = vec![None; nodes.len()];
        let mut parent: Vec<Option<usize>> = vec![None; nodes.len()];
        for (i, n) in nodes.iter().enumerate() {
            for &c in &n.children {
                if c < nodes.len() && parent[c].is_none() && c != i {
                    parent[c] = Some(i);
                }
            }
        }
        for i in 0..nodes.len() {
            // Walk up, then down; a cycle is cut at the first repeat.
            let mut chain = vec![i];
            let mut seen = std::collections::HashSet::from([i]);
            while let Some(p) = parent[*chain.last().unwrap_or(&i)] {
                if world[p].is_some() || !seen.insert(p) {
                    if world[p].is_some() {
                        chain.push(p);
                    }
                    break;
                }
                chain.push(p);
            }
            let mut m = match chain.last().and_then(|&top| world[top]) {
                Some(w) => {
                    chain.pop();
                    w
                }
                None => Mat4::identity(),
            };
            for &k in chain.iter().rev() {
                m *= self.local(&nodes[k]);
                world[k] = Some(m);
            }
        }
        world.into_iter().map(|w| w.unwrap_or_else(Mat4::identity)).collect()
    }

    /// The nodes drawn: those reachable from the scene (the default, else
    /// the first; every root when there is none), depth first in document
    /// order, each once.
    pub fn drawn_nodes(&self) -> Vec<usize> {
        let n = self.root.nodes.len();
        let roots: Vec<usize> = match self.root.scene.and_then(|s| self.root.scenes.get(s)).or(self.root.scenes.first()) {
            Some(s) => s.nodes.clone(),
            None => {
                let mut child = vec![false; n];
                for node in &self.root.nodes {
                    for &c in &node.children {
                        if c < n {
                            child[c] = true;
                        }
                    }
                }
                (0..n).filter(|&i| !child[i]).collect()
            }
        };
        let mut out = Vec::new();
        let mut seen = vec![false; n];
        let mut stack: Vec<usize> = roots.into_iter().rev().collect();
        while let Some(i) = stack.pop() {
            if i >= n || seen[i] {
                continue;
            }
            seen[i] = true;
            out.push(i);
            for &c in self.root.nodes[i].children.iter().rev() {
                stack.push(c);
            }
        }
        out
    }
}

fn component_size(ty: u32) -> Option<usize> {
    match ty {
        5120 | 5121 => Some(1),
        5122 | 5123 => Some(2),
        5125 | 5126 => Some(4),
        _ => None,
    }
}

/// One component as glTF reads it (normalized: KHR_mesh_quantization's
/// and the core spec's mapping).
fn component(b: &[u8], ty: u32, normalized: bool) -> f32 {
    match ty {
        5120 => {
            let v = b[0] as i8 as f32;
            if normalized { (v / 127.0).max(-1.0) } else { v }
        }
        5121 => {
            let v = f32::from(b[0]);
            if normalized { v / 255.0 } else { v }
        }
        5122 => {
            let v = f32::from(i16::from_le_bytes([b[0], b[1]]));
            if normalized { (v / 32767.0).max(-1.0) } else { v }
        }
        5123 => {
            let v = f32::from(u16::from_le_bytes([b[0], b[1]]));
            if normalized { v / 65535.0 } else { v }
        }
        5125 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32,
        _ => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
    }
}

pub(crate) fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && i + 2 < b.len()
            && let Some(v) = std::str::from_utf8(&b[i + 1..i + 3]).ok().and_then(|h| u8::from_str_radix(h, 16).ok())
        {
            out.push(v);
            i += 3;
            continue;
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}
