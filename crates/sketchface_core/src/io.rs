//! Mesh IO: plugins that read rigs and write rigs or meshes.

use std::path::Path;

use crate::error::Result;
use crate::mesh::Mesh;
use crate::progress::Progress;
use crate::rig::Rig;

/// Whether a path is to be read or written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IoMode {
    Read,
    Write,
}

/// Options for reading a rig.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RigReadOptions {
    /// File name of the neutral inside a rig folder (default `neutral.obj`).
    pub neutral: Option<String>,
    /// Deltas shorter than this are dropped when shapes are stored sparsely.
    /// Default: the `f32` precision of the neutral's largest coordinate
    /// (`f32::EPSILON * max |coordinate|`), so a stored shape reproduces its
    /// file within `f32` precision while exporters' rounding noise (ICT has
    /// deltas of 1e-13) is not stored.
    pub delta_epsilon: Option<f64>,
    /// The unit the rig is in, when the user says so (`--unit`). For OBJ,
    /// which has no unit, it wins over `rig.json`'s `unit` and the guess;
    /// a glTF file (metres) is converted to it.
    pub unit: Option<crate::LengthUnit>,
}

/// Reads and writes rigs (and single meshes) in one file format.
///
/// Implementations answer [`MeshIo::handles`] at once from the path alone
/// (extension, folder), so the registry can try the next plugin: the fast
/// reject of rerun's importers.
pub trait MeshIo: Send + Sync {
    /// Stable id, e.g. `io.obj`.
    fn id(&self) -> &'static str;

    /// One line for `--help` and the registry listing.
    fn description(&self) -> &'static str;

    /// Lower-case file extensions (without the dot) this plugin reads.
    fn extensions(&self) -> &'static [&'static str];

    /// Whether this plugin reads (or writes) `path`, judged by its name
    /// alone.
    fn handles(&self, path: &Path, mode: IoMode) -> bool;

    /// Reads a rig.
    ///
    /// # Errors
    /// Any [`crate::Error`] naming the file and, where known, line or vertex.
    fn read_rig(&self, path: &Path, options: &RigReadOptions, progress: &dyn Progress) -> Result<Rig>;

    /// Writes a rig, atomically: on error nothing is left at `path`.
    ///
    /// # Errors
    /// Any [`crate::Error`] naming the file.
    fn write_rig(&self, rig: &Rig, path: &Path, progress: &dyn Progress) -> Result<()>;

    /// Writes one mesh, atomically.
    ///
    /// # Errors
    /// Any [`crate::Error`] naming the file.
    fn write_mesh(&self, name: &str, mesh: &Mesh, path: &Path) -> Result<()>;

    /// The bytes [`MeshIo::write_mesh`] would write (outputs are made in
    /// memory, then written atomically together).
    ///
    /// # Errors
    /// [`crate::Error::Invalid`] by default: a plugin that only writes files.
    fn mesh_bytes(&self, name: &str, mesh: &Mesh) -> Result<Vec<u8>> {
        let _ = mesh;
        Err(crate::Error::invalid(
            format!("writing `{name}`"),
            format!("the `{}` mesh writer cannot make a mesh in memory", self.id()),
            "write the mesh with `write_mesh`",
        ))
    }

    /// The rig as this format's file with `extra` shapes added: for a rig
    /// read from a file of this format, that file with them added (its
    /// scene, skins and materials kept), else the rig written afresh.
    ///
    /// # Errors
    /// [`crate::Error::Invalid`] by default: a format that cannot add
    /// shapes; a changed or unreadable source file.
    fn rig_bytes_with(&self, rig: &Rig, extra: &[crate::Shape]) -> Result<Vec<u8>> {
        let _ = extra;
        Err(crate::Error::invalid(
            format!("writing rig `{}`", rig.name),
            format!("the `{}` writer cannot add shapes to a rig in memory", self.id()),
            "use a format that can (io.gltf)",
        ))
    }
}

/// The lower-cased extension of a path, if any.
pub fn extension(path: &Path) -> Option<String> {
    path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase)
}
