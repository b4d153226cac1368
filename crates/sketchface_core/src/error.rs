//! The one error type of the core and of the plugins built on it.
//!
//! Every variant says what was wrong, where (file, line, vertex) and how to
//! fix it: the `Display` text ends with a `fix:` line meant for the user.

use std::path::PathBuf;

/// Result with the core [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong while reading rigs, strokes and solving.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file or folder could not be read or written.
    #[error("{}: {action}: {source}\n  fix: check that the path exists and is readable (or writable)", path.display())]
    Io {
        path: PathBuf,
        action: &'static str,
        #[source]
        source: std::io::Error,
    },

    /// A file's content could not be parsed.
    #[error("{}{}: {message}\n  fix: {fix}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    Parse {
        path: PathBuf,
        /// 1-based line, where the format has lines and it is known.
        line: Option<usize>,
        message: String,
        fix: String,
    },

    /// A blendshape does not have the neutral's vertex count.
    #[error("{}: has {found} vertices but the neutral {} has {expected}\n  fix: every shape of a rig must be exported from the same mesh as the neutral, with the same vertex order", path.display(), neutral.display())]
    VertexCountMismatch { path: PathBuf, neutral: PathBuf, expected: usize, found: usize },

    /// A blendshape does not have the neutral's faces.
    #[error("{}: face {face} differs from the neutral {}: {detail}\n  fix: every shape of a rig must keep the neutral's topology (same faces, same vertex order)", path.display(), neutral.display())]
    TopologyMismatch { path: PathBuf, neutral: PathBuf, face: usize, detail: String },

    /// A coordinate is NaN or infinite.
    #[error("{}{}: vertex {vertex} has a non-finite coordinate {value}\n  fix: re-export the mesh; every coordinate must be a finite number", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    NonFinite { path: PathBuf, line: Option<usize>, vertex: usize, value: String },

    /// The neutral mesh of a rig folder was not found.
    #[error("{}: no neutral mesh `{name}` in this folder (OBJ files here: {})\n  fix: pass the neutral's file name, e.g. `--neutral generic_neutral_mesh.obj`", dir.display(), list_or_none(candidates))]
    MissingNeutral { dir: PathBuf, name: String, candidates: Vec<String> },

    /// A glTF file has meshes but no morph targets.
    #[error("{}: the file has no morph targets, so it is not a blendshape rig\n  fix: export the rig with its shape keys / blendshapes as glTF morph targets", path.display())]
    NoMorphTargets { path: PathBuf },

    /// No plugin is registered under that id.
    #[error(
        "unknown {kind} `{name}` (known: {})\n  fix: use one of the known ids, or register a plugin that provides `{name}`",
        list_or_none(available)
    )]
    UnknownPlugin { kind: &'static str, name: String, available: Vec<String> },

    /// No mesh IO plugin handles that path.
    #[error("{}: no mesh reader or writer handles this path (known: {})\n  fix: use a folder of OBJ files, an .obj, .gltf or .glb file, or the word `builtin`", path.display(), list_or_none(known))]
    NoIoForPath { path: PathBuf, known: Vec<String> },

    /// An argument or a piece of data is invalid.
    #[error("{context}: {message}\n  fix: {fix}")]
    Invalid { context: String, message: String, fix: String },

    /// The operation was cancelled (by the user or a progress hook).
    #[error("cancelled")]
    Cancelled,
}

impl Error {
    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(context: impl Into<String>, message: impl Into<String>, fix: impl Into<String>) -> Self {
        Error::Invalid { context: context.into(), message: message.into(), fix: fix.into() }
    }

    /// Shorthand for [`Error::Parse`].
    pub fn parse(path: impl Into<PathBuf>, line: Option<usize>, message: impl Into<String>, fix: impl Into<String>) -> Self {
        Error::Parse { path: path.into(), line, message: message.into(), fix: fix.into() }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(path: impl Into<PathBuf>, action: &'static str, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), action, source }
    }
}

fn list_or_none(items: &[String]) -> String {
    if items.is_empty() { "none".to_owned() } else { items.join(", ") }
}
