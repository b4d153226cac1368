//! Mesh IO plugin `io.obj`: Wavefront OBJ, parsed with tobj.
//!
//! A **folder** of OBJ files is one rig: the neutral is chosen by file name
//! (`neutral.obj` unless the caller names another, e.g.
//! `generic_neutral_mesh.obj`), every other `*.obj` is a blendshape named
//! after its file stem. Every shape must have the neutral's vertex count and
//! faces. Files are parsed in parallel (rayon). An optional `rig.json` beside
//! them carries landmark sets and vertex groups
//! (`{"landmarks": {name: {vertices, closed, corners}}, "groups": {name: [..]}}`).
//! A single `.obj` file reads as a rig with no shapes.
//!
//! OBJ has no unit. A rig folder's unit is `--unit` (the reader's
//! [`RigReadOptions::unit`]), else `rig.json`'s `"unit": "mm" | "cm" | "m"`,
//! else guessed from the face's size ([`sketchface_core::LengthUnit::guess`]:
//! a face is 10-60 cm across, so the guess is right for any human or
//! stylised head whatever the exporter did) and reported as a guess. The
//! unit only matters for output (glTF is written in metres); the method is
//! unit-free. A folder written by [`ObjIo`] records its unit in `rig.json`.
//!
//! Vertex order is the rig's identity (landmarks are vertex indices), and
//! tobj re-indexes each object's vertices in order of first use. So the file
//! is handed to tobj with one leading element that lists every vertex in
//! file order (and without `o`/`g`/`usemtl`/`mtllib` lines, which would split
//! it into objects): tobj then keeps the file's order exactly. See
//! [`obj_read`].

mod obj_read;
mod obj_write;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sketchface_core::io::extension;
use sketchface_core::progress::Progress;
use sketchface_core::{
    Error, IoMode, LandmarkSet, LengthUnit, Mesh, MeshIo, ProgressEvent, Registry, Result, Rig, RigReadOptions, Shape, UnitSource,
};

pub use obj_read::{ObjMesh, read_obj};
pub use obj_write::{obj_bytes, write_obj};

/// Sidecar file of a rig folder with landmark sets and vertex groups.
pub const SIDECAR: &str = "rig.json";
/// Default neutral file name of a rig folder.
pub const DEFAULT_NEUTRAL: &str = "neutral.obj";

/// Registers `io.obj`.
pub fn plugin(registry: &mut Registry) {
    registry.register_mesh_io(Arc::new(ObjIo));
}

/// The OBJ reader and writer.
#[derive(Clone, Copy, Debug, Default)]
pub struct ObjIo;

#[derive(Default, Serialize, Deserialize)]
struct Sidecar {
    #[serde(default)]
    landmarks: BTreeMap<String, LandmarkSet>,
    #[serde(default)]
    groups: BTreeMap<String, Vec<u32>>,
    /// Shape order (file listings are alphabetical).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    shapes: Vec<String>,
    /// `mm`, `cm` or `m`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    unit: Option<LengthUnit>,
}

impl MeshIo for ObjIo {
    fn id(&self) -> &'static str {
        "io.obj"
    }

    fn description(&self) -> &'static str {
        "Wavefront OBJ: a folder of OBJ files is a rig (neutral + one file per shape); a single .obj is a mesh"
    }

    fn extensions(&self) -> &'static [&'static str] {
        &["obj"]
    }

    fn handles(&self, path: &Path, mode: IoMode) -> bool {
        match (mode, extension(path).as_deref()) {
            (_, Some("obj")) => true,
            (IoMode::Read, _) => path.is_dir(),
            // Writing: a path without an extension is a rig folder.
            (IoMode::Write, None) => true,
            (IoMode::Write, Some(_)) => false,
        }
    }

    fn read_rig(&self, path: &Path, options: &RigReadOptions, progress: &dyn Progress) -> Result<Rig> {
        if path.is_dir() {
            read_folder(path, options, progress)
        } else {
            let obj = read_obj(path)?;
            let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let rig = Rig::new(name, obj.mesh, Vec::new(), BTreeMap::new(), BTreeMap::new())?;
            Ok(match options.unit {
                Some(u) => rig.with_unit(u, UnitSource::Declared),
                None => rig,
            })
        }
    }

    fn write_rig(&self, rig: &Rig, path: &Path, progress: &dyn Progress) -> Result<()> {
        if extension(path).as_deref() == Some("obj") {
            return write_obj(path, &rig.name, &rig.neutral.positions, &rig.neutral.topology);
        }
        std::fs::create_dir_all(path).map_err(|e| Error::io(path, "cannot create the rig folder", e))?;
        progress.event(ProgressEvent::Start {
            task: format!("writing {} OBJ files", rig.shapes.len() + 1),
            total: rig.shapes.len() as u64 + 1,
        });
        write_obj(&path.join(DEFAULT_NEUTRAL), "neutral", &rig.neutral.positions, &rig.neutral.topology)?;
        progress.event(ProgressEvent::Advance { by: 1 });
        rig.shapes.par_iter().enumerate().try_for_each(|(k, s)| {
            let file = path.join(format!("{}.obj", s.name));
            write_obj(&file, &s.name, &rig.shape_positions(k), &rig.neutral.topology)?;
            progress.event(ProgressEvent::Advance { by: 1 });
            Ok::<_, Error>(())
        })?;
        let sidecar = path.join(SIDECAR);
        let sorted = rig.shapes.windows(2).all(|w| w[0].name <= w[1].name);
        let unit = (rig.unit_source != UnitSource::Guessed).then_some(rig.unit);
        if rig.landmarks.is_empty() && rig.groups.is_empty() && sorted && unit.is_none() {
            if sidecar.exists() {
                std::fs::remove_file(&sidecar).map_err(|e| Error::io(&sidecar, "cannot remove the stale sidecar", e))?;
            }
        } else {
            let json = serde_json::to_vec_pretty(&Sidecar {
                landmarks: rig.landmarks.clone(),
                groups: rig.groups.clone(),
                shapes: if sorted { Vec::new() } else { rig.shape_names().into_iter().map(str::to_owned).collect() },
                unit,
            })
            .map_err(|e| Error::invalid(sidecar.display().to_string(), e.to_string(), "report this bug"))?;
            sketchface_core::atomic::write_bytes_atomic(&sidecar, &json)?;
        }
        progress.event(ProgressEvent::Finish);
        Ok(())
    }

    fn write_mesh(&self, name: &str, mesh: &Mesh, path: &Path) -> Result<()> {
        write_obj(path, name, &mesh.positions, &mesh.topology)
    }

    fn mesh_bytes(&self, name: &str, mesh: &Mesh) -> Result<Vec<u8>> {
        obj_bytes(name, &mesh.positions, &mesh.topology)
    }
}

/// Reads a rig folder (see the crate docs).
fn read_folder(dir: &Path, options: &RigReadOptions, progress: &dyn Progress) -> Result<Rig> {
    let neutral_name = options.neutral.clone().unwrap_or_else(|| DEFAULT_NEUTRAL.to_owned());
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, "cannot list the rig folder", e))?;
    let mut files: Vec<PathBuf> = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, "cannot list the rig folder", e))?;
        let p = entry.path();
        if extension(&p).as_deref() == Some("obj") && p.is_file() {
            files.push(p);
        }
    }
    files.sort();
    let neutral_path = dir.join(&neutral_name);
    let Some(pos) = files.iter().position(|p| p.file_name() == neutral_path.file_name()) else {
        return Err(Error::MissingNeutral {
            dir: dir.to_owned(),
            name: neutral_name,
            candidates: files.iter().filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned())).collect(),
        });
    };
    let neutral_path = files.remove(pos);

    progress.event(ProgressEvent::Start { task: format!("loading {} OBJ files", files.len() + 1), total: files.len() as u64 + 1 });
    let neutral = read_obj(&neutral_path)?;
    progress.event(ProgressEvent::Advance { by: 1 });
    let epsilon = options.delta_epsilon.unwrap_or_else(|| sketchface_core::rig::default_delta_epsilon(&neutral.mesh));

    let mut shapes: Vec<Shape> = files
        .par_iter()
        .map(|file| {
            if progress.cancelled() {
                return Err(Error::Cancelled);
            }
            let obj = read_obj(file)?;
            if obj.mesh.vertex_count() != neutral.mesh.vertex_count() {
                return Err(Error::VertexCountMismatch {
                    path: file.clone(),
                    neutral: neutral_path.clone(),
                    expected: neutral.mesh.vertex_count(),
                    found: obj.mesh.vertex_count(),
                });
            }
            if let Some((face, detail)) = neutral.mesh.topology.first_face_difference(&obj.mesh.topology) {
                return Err(Error::TopologyMismatch { path: file.clone(), neutral: neutral_path.clone(), face, detail });
            }
            let name = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let shape = Shape::from_target(name, &neutral.mesh.positions, &obj.mesh.positions, epsilon);
            progress.event(ProgressEvent::Advance { by: 1 });
            Ok(shape)
        })
        .collect::<Result<_>>()?;
    progress.event(ProgressEvent::Finish);

    let sidecar_path = dir.join(SIDECAR);
    let sidecar = if sidecar_path.is_file() {
        let bytes = std::fs::read(&sidecar_path).map_err(|e| Error::io(&sidecar_path, "cannot read", e))?;
        serde_json::from_slice::<Sidecar>(&bytes).map_err(|e| {
            Error::parse(
                &sidecar_path,
                Some(e.line()),
                e.to_string(),
                "the sidecar is {\"unit\": \"mm\" | \"cm\" | \"m\", \"landmarks\": {name: {\"vertices\": [..], \"closed\": bool, \"corners\": [..]}}, \"groups\": {name: [..]}}",
            )
        })?
    } else {
        Sidecar::default()
    };
    if !sidecar.shapes.is_empty() {
        let rank = |n: &str| sidecar.shapes.iter().position(|s| s == n).unwrap_or(usize::MAX);
        shapes.sort_by_key(|s| rank(&s.name));
    }
    let name = dir
        .canonicalize()
        .ok()
        .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| dir.display().to_string());
    let rig = Rig::new(name, neutral.mesh, shapes, sidecar.landmarks, sidecar.groups).map_err(|e| match e {
        Error::Invalid { context, message, fix } => {
            Error::Invalid { context: format!("{}: {context}", sidecar_path.display()), message, fix }
        }
        other => other,
    })?;
    Ok(match options.unit.or(sidecar.unit) {
        Some(u) => rig.with_unit(u, UnitSource::Declared),
        None => rig,
    })
}
