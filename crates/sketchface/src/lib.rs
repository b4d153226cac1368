//! sketchface: turn an artist's 2D strokes into facial expressions on a 3D
//! blendshape rig.
//!
//! This crate is the front door: [`App`] carries the plugins every command
//! uses, [`DefaultPlugins`] is the one list that says what ships, and
//! [`load_rig`] / [`save_rig`] resolve a rig argument (a path, or the word
//! `builtin`) through the registry.

use std::path::Path;

use sketchface_core::progress::Progress;
use sketchface_core::{Error, IoMode, Plugin, Registry, Result, Rig, RigReadOptions};

mod app;
pub mod rig_cache;

pub use app::App;

pub use sketchface_core as core;
pub use sketchface_correspond as correspond;
pub use sketchface_eval as eval;
pub use sketchface_geometry as geometry;
pub use sketchface_lift as lift;
pub use sketchface_rig_builtin::{
    BUILTIN, TOON, TOON_LOWPOLY, built_in, built_in_camera, builtin_camera, builtin_rig, is_built_in, toon_camera, toon_rig,
};

/// Every plugin that ships with sketchface, registered explicitly.
///
/// | id | crate |
/// |---|---|
/// | `io.obj` | `sketchface_io_obj` |
/// | `io.gltf` | `sketchface_io_gltf` |
/// | `fit.dmb` | `sketchface_deform_dmb` (F1, the landmark fit) |
/// | `deform.dmb` | `sketchface_deform_dmb` (F1 in F2's place) |
/// | `deform.lse` | `sketchface_deform_lse` (F2) |
/// | `deform.arap` | `sketchface_deform_arap` |
/// | `sketch.svg` | `sketchface_sketch_svg` |
/// | `sketch.json` | `sketchface_sketch_json` |
/// | `correspond.exhaustive` | `sketchface_correspond_exhaustive` |
/// | `correspond.fast` | `sketchface_correspond_fast` |
/// | `correspond.dp` | `sketchface_correspond_dp` |
/// | `correspond.refine` | `sketchface_correspond_refine` |
pub struct DefaultPlugins;

impl Plugin for DefaultPlugins {
    fn build(&self, registry: &mut Registry) {
        registry.add_plugin(sketchface_io_obj::plugin);
        registry.add_plugin(sketchface_io_gltf::plugin);
        registry.add_plugin(sketchface_deform_dmb::plugin);
        registry.add_plugin(sketchface_deform_lse::plugin);
        registry.add_plugin(sketchface_deform_arap::plugin);
        registry.add_plugin(sketchface_sketch_svg::plugin);
        registry.add_plugin(sketchface_sketch_json::plugin);
        registry.add_plugin(sketchface_correspond_exhaustive::plugin);
        registry.add_plugin(sketchface_correspond_fast::plugin);
        registry.add_plugin(sketchface_correspond_dp::plugin);
        registry.add_plugin(sketchface_correspond_refine::plugin);
    }
}

/// Loads a rig: `builtin` (or another rig built in code, `toon`), a folder of OBJ files, an `.obj`, `.gltf` or
/// `.glb` file, through whichever registered mesh IO handles it.
///
/// # Errors
/// [`Error::Io`] when the path does not exist or cannot be read;
/// [`Error::NoIoForPath`] when no plugin handles it; whatever the reader
/// reports for bad content.
pub fn load_rig(registry: &Registry, rig: &str, options: &RigReadOptions, progress: &dyn Progress) -> Result<Rig> {
    if let Some(r) = built_in(rig) {
        return r;
    }
    let path = Path::new(rig);
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, "cannot open the rig", e))?;
    // A folder of OBJ files is slow to parse: read it from the prepared-rig
    // cache while the folder is unchanged (see `rig_cache`).
    let cached = (meta.is_dir() && rig_cache::enabled()).then(|| rig_cache::path_for(path, options)).flatten();
    if let Some(file) = &cached
        && let Some(r) = std::fs::read(file).ok().and_then(|b| rig_cache::decode(&b))
    {
        rig_cache::touch(file);
        return Ok(r);
    }
    let r = registry.mesh_io_for(path, IoMode::Read)?.read_rig(path, options, progress)?;
    if let Some(file) = &cached {
        // Best effort: a cache that cannot be written is no cache.
        if let Some(parent) = file.parent() {
            let _ = std::fs::create_dir_all(parent);
        }
        if sketchface_core::atomic::write_bytes_atomic(file, &rig_cache::encode(&r)).is_ok() {
            rig_cache::prune(file);
        }
    }
    Ok(r)
}

/// Saves a rig to a path (`.glb`, or a folder of OBJ files when the path has
/// no extension) through the registered mesh IO that writes it.
///
/// # Errors
/// [`Error::NoIoForPath`] for an unknown extension; [`Error::Io`] when it
/// cannot be written.
pub fn save_rig(registry: &Registry, rig: &Rig, path: &Path, progress: &dyn Progress) -> Result<()> {
    let io = registry.mesh_io_for(path, IoMode::Write)?;
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, "cannot create the output folder", e))?;
    }
    io.write_rig(rig, path, progress)
}
