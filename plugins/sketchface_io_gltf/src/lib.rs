//! Mesh IO plugin `io.gltf`: glTF 2.0 blendshape rigs (gltf crate).
//!
//! Reading (`.gltf`, `.glb`): every mesh of the default scene, each
//! primitive, placed by its node's world transform, becomes part of one
//! vertex array; morph targets (POSITION deltas, sparse accessors included)
//! become shapes, named from the mesh's `extras.targetNames` and merged by
//! name across meshes. Writing (`.glb`): one mesh, one triangle primitive in
//! the rig's vertex order, one sparse morph target per shape with its name,
//! and the rig's landmark sets and vertex groups in `extras.sketchface`, so
//! a rig round-trips. Every file written passes the Khronos glTF Validator.

mod gltf_read;
mod gltf_write;

use std::path::Path;
use std::sync::Arc;

use sketchface_core::io::extension;
use sketchface_core::progress::Progress;
use sketchface_core::{IoMode, Mesh, MeshIo, Registry, Result, Rig, RigReadOptions};

pub use gltf_read::read_gltf;
pub use gltf_write::{glb_bytes, glb_bytes_with, write_glb};

/// Registers `io.gltf`.
pub fn plugin(registry: &mut Registry) {
    registry.register_mesh_io(Arc::new(GltfIo));
}

/// The glTF reader and `.glb` writer.
#[derive(Clone, Copy, Debug, Default)]
pub struct GltfIo;

impl MeshIo for GltfIo {
    fn id(&self) -> &'static str {
        "io.gltf"
    }

    fn description(&self) -> &'static str {
        "glTF 2.0: reads .gltf/.glb meshes with morph targets as a rig, writes .glb with named morph targets"
    }

    fn extensions(&self) -> &'static [&'static str] {
        &["glb", "gltf"]
    }

    fn handles(&self, path: &Path, mode: IoMode) -> bool {
        match (mode, extension(path).as_deref()) {
            (IoMode::Read, Some("glb" | "gltf")) => true,
            (IoMode::Write, Some("glb")) => true,
            _ => false,
        }
    }

    fn read_rig(&self, path: &Path, options: &RigReadOptions, _progress: &dyn Progress) -> Result<Rig> {
        read_gltf(path, options)
    }

    fn write_rig(&self, rig: &Rig, path: &Path, _progress: &dyn Progress) -> Result<()> {
        write_glb(rig, path)
    }

    fn write_mesh(&self, name: &str, mesh: &Mesh, path: &Path) -> Result<()> {
        let rig = Rig::new(name, mesh.clone(), Vec::new(), Default::default(), Default::default())?;
        write_glb(&rig, path)
    }
}
