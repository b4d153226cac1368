//! Mesh IO plugin `io.gltf`: glTF 2.0 blendshape rigs.
//!
//! Reading (`.gltf`, `.glb`, `.vrm`): every mesh of the default scene, each
//! primitive, placed as viewers draw it (its node's world transform, or its
//! skin's rest pose), becomes part of one vertex array; morph targets
//! become shapes, named where exporters put the names and merged by name
//! across meshes; VRM blend-shape groups and expressions name them
//! ([`gltf_read`], [`vrm`]). Files as shipped read: quantized
//! (`KHR_mesh_quantization`), meshopt-compressed (`EXT_meshopt_compression`),
//! sparse ([`doc`]). Writing (`.glb`): one mesh, one triangle primitive in
//! the rig's vertex order, one sparse morph target per shape with its name,
//! and the rig's landmark sets and vertex groups in `extras.sketchface`, so
//! a rig round-trips. Every file written passes the Khronos glTF Validator.

pub mod doc;
mod gltf_merge;
pub mod gltf_read;
mod gltf_write;
pub mod vrm;

use std::path::Path;
use std::sync::Arc;

use sketchface_core::io::extension;
use sketchface_core::progress::Progress;
use sketchface_core::{IoMode, Mesh, MeshIo, Registry, Result, Rig, RigReadOptions};

pub use gltf_merge::glb_into_source;
pub use gltf_read::read_gltf;
pub use gltf_write::{glb_bytes, glb_bytes_with, write_glb};

/// Registers `io.gltf`.
pub fn plugin(registry: &mut Registry) {
    registry.register_mesh_io(Arc::new(GltfIo));
}

/// The glTF reader and `.glb` writer.
#[derive(Clone, Copy, Debug, Default)]
pub struct GltfIo;

impl GltfIo {
    /// Whether this plugin reads `path` (by its extension).
    pub fn handles_read(&self, path: &Path) -> bool {
        self.handles(path, IoMode::Read)
    }
}

impl MeshIo for GltfIo {
    fn id(&self) -> &'static str {
        "io.gltf"
    }

    fn description(&self) -> &'static str {
        "glTF 2.0: reads .gltf/.glb/.vrm meshes with morph targets as a rig (quantized, meshopt, skinned, VRM), writes .glb with named morph targets"
    }

    fn extensions(&self) -> &'static [&'static str] {
        &["glb", "gltf", "vrm"]
    }

    fn handles(&self, path: &Path, mode: IoMode) -> bool {
        matches!((mode, extension(path).as_deref()), (IoMode::Read, Some("glb" | "gltf" | "vrm")) | (IoMode::Write, Some("glb")))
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

    fn mesh_bytes(&self, name: &str, mesh: &Mesh) -> Result<Vec<u8>> {
        let rig = Rig::new(name, mesh.clone(), Vec::new(), Default::default(), Default::default())?;
        glb_bytes(&rig)
    }

    fn rig_bytes_with(&self, rig: &Rig, extra: &[sketchface_core::Shape]) -> Result<Vec<u8>> {
        match glb_into_source(rig, extra)? {
            Some(glb) => Ok(glb),
            None => glb_bytes_with(rig, extra),
        }
    }
}

#[cfg(test)]
mod fuzz_findings {
    /// Found by fuzzing (`sketchface_fuzz`, target gltf): a POSITION that
    /// names an accessor the file does not have panicked inside gltf-json's
    /// validation; it is a malformed file, reported with its name.
    #[test]
    fn a_position_naming_a_missing_accessor_is_an_error_not_a_panic() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.gltf");
        std::fs::write(
            &path,
            r#"{"asset":{"version":"2.0"},"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}]}"#,
        )
        .unwrap();
        let e = crate::read_gltf(&path, &sketchface_core::RigReadOptions::default()).unwrap_err().to_string();
        assert!(e.contains("bad.gltf") && e.contains("accessor 0 is not in the file"), "{e}");
    }

    /// Found by fuzzing: indices stored as signed bytes reached an
    /// `unreachable!` in gltf's index reader.
    #[test]
    fn signed_indices_are_an_error_not_a_panic() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("signed.gltf");
        // Three positions (36 bytes) then three signed-byte indices, inline.
        let mut bin: Vec<u8> = [0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0].iter().flat_map(|x| x.to_le_bytes()).collect();
        bin.extend([0u8, 1, 2, 0]);
        let b64 = |bytes: &[u8]| {
            const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
            let mut out = String::new();
            for c in bytes.chunks(3) {
                let n = (u32::from(c[0]) << 16) | (u32::from(*c.get(1).unwrap_or(&0)) << 8) | u32::from(*c.get(2).unwrap_or(&0));
                for k in 0..4 {
                    out.push(if k <= c.len() { A[((n >> (18 - 6 * k)) & 63) as usize] as char } else { '=' });
                }
            }
            out
        };
        let json = format!(
            r#"{{"asset":{{"version":"2.0"}},"buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{}"}}],"bufferViews":[{{"buffer":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":3}}],"accessors":[{{"bufferView":0,"count":3,"componentType":5126,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},{{"bufferView":1,"count":3,"componentType":5120,"type":"SCALAR"}}],"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],"nodes":[{{"mesh":0}}],"scenes":[{{"nodes":[0]}}]}}"#,
            bin.len(),
            b64(&bin)
        );
        std::fs::write(&path, json).unwrap();
        let e = crate::read_gltf(&path, &sketchface_core::RigReadOptions::default()).unwrap_err().to_string();
        assert!(e.contains("signed.gltf") && e.contains("not unsigned integers"), "{e}");
    }
}

#[cfg(test)]
mod zero_shape {
    /// Found by fuzzing: a shape that moves no vertex was written as an
    /// accessor without data, which this project's own reader refused.
    #[test]
    fn a_shape_that_moves_nothing_round_trips() {
        use sketchface_core::{Mesh, Rig, Shape, Topology, Vec3};
        use std::sync::Arc;
        let t = Arc::new(Topology::from_polygons("t", 3, &[3], vec![0, 1, 2], None).unwrap());
        let p = vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0)];
        let shapes =
            vec![Shape::from_sparse("still", vec![], vec![]).unwrap(), Shape::from_sparse("up", vec![2], vec![[0.0, 0.0, 1.0]]).unwrap()];
        let rig = Rig::new("t", Mesh::new("t", p, t).unwrap(), shapes, Default::default(), Default::default()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.glb");
        std::fs::write(&path, crate::glb_bytes(&rig).unwrap()).unwrap();
        let back = crate::read_gltf(&path, &sketchface_core::RigReadOptions::default()).unwrap();
        assert_eq!(back.shapes.len(), 2);
        assert!(
            back.shapes.iter().any(|s| s.name == "still" && s.indices().is_empty()),
            "{:?}",
            back.shapes.iter().map(|s| &s.name).collect::<Vec<_>>()
        );
    }
}
#[cfg(test)]
mod tests_shipped;
