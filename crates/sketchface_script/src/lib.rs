//! Rhai job scripts: a studio describes its rig and a sketch job in a small
//! script, and gets a [`sketchface_pipeline::Job`].
//!
//! A job script returns a map; a rig script (imported, e.g.
//! `import "rigs/ict" as rig;`) supplies the rig, camera, lifting surface,
//! region of interest and landmark chains:
//!
//! ```rhai
//! import "rigs/builtin" as rig;
//! #{
//!     rig: rig::rig(), camera: rig::camera(),
//!     lifting_surface: rig::skin(), roi: rig::roi(),
//!     strokes: "strokes.svg",               // every region's stroke, by id
//!     regions: [
//!         #{ name: "mouth", landmarks: rig::mouth() },
//!         #{ name: "brow_l", landmarks: rig::brow_l(), strokes: "brow.svg" },
//!     ],
//!     strategy: "correspond.fast", beta: 0.01, alpha: 0.1,
//!     deformer: "deform.lse", depth: "rays",
//! }
//! ```
//!
//! The script touches no file; the host reads what it names, only inside the
//! job's folder (and the rig data folder the host gives `ict_rig()`).
//! Errors carry the script file, line and column.

mod engine;
mod spec;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface_core::{Error, Result};

pub use engine::{MAX_ARRAY, MAX_OPERATIONS, definitions, definitions_with};
pub use spec::{JobSpec, build_job, job_camera, job_rig_path, read_region_strokes, region_chains, stroke_files};

/// A job script after evaluation.
#[derive(Clone, Debug)]
pub struct LoadedJob {
    /// The script.
    pub path: PathBuf,
    /// What it describes.
    pub spec: JobSpec,
    /// Every file the job depends on: the script, its imports, and (after
    /// [`build_job`]) its stroke files.
    pub files: Vec<PathBuf>,
}

/// Where the project's `scripts/` folder is: `SKETCHFACE_SCRIPTS`, else
/// `scripts/` of the workspace this binary was built from.
pub fn scripts_dir() -> PathBuf {
    std::env::var_os("SKETCHFACE_SCRIPTS").map(PathBuf::from).unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scripts"))
}

/// Where ICT-FaceKit is: `SKETCHFACE_ICT_DIR`, else
/// `../shared/data/ict-facekit` beside the workspace.
pub fn ict_dir() -> PathBuf {
    std::env::var_os("SKETCHFACE_ICT_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ict-facekit"))
}

fn script_error(path: &Path, e: &rhai::EvalAltResult) -> Error {
    let pos = e.position();
    let at = match (pos.line(), pos.position()) {
        (Some(l), Some(c)) => format!(":{l}:{c}"),
        (Some(l), None) => format!(":{l}"),
        _ => String::new(),
    };
    let fix = match e {
        rhai::EvalAltResult::ErrorTooManyOperations(..) => {
            format!("the script ran more than {MAX_OPERATIONS} operations: remove endless loops")
        }
        rhai::EvalAltResult::ErrorDataTooLarge(..) => {
            format!("the script built too large a value (arrays are limited to {MAX_ARRAY} items)")
        }
        rhai::EvalAltResult::ErrorModuleNotFound(..) => {
            "imports resolve in the job's folder and the project's scripts/ (e.g. import \"rigs/ict\" as rig;)".into()
        }
        _ => "fix the script at that position".into(),
    };
    Error::parse(format!("{}{at}", path.display()), None, e.to_string().replace('\n', " "), fix)
}

/// Evaluates a job script. `cancel` stops a running script.
///
/// # Errors
/// [`Error::Io`] if unreadable; [`Error::Parse`] with file, line and column
/// for syntax and runtime errors (endless loops and huge arrays included);
/// [`Error::Invalid`] when the returned map is not a job.
pub fn load_job(path: &Path, cancel: Arc<AtomicBool>) -> Result<LoadedJob> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, "cannot read the job script", e))?;
    let job_dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_owned();
    let (engine, imported) = engine::engine(&job_dir, &scripts_dir(), Some(ict_dir()), cancel);
    let mut ast = engine.compile(&text).map_err(|e| {
        let p = e.1;
        Error::parse(
            format!("{}:{}:{}", path.display(), p.line().unwrap_or(0), p.position().unwrap_or(0)),
            None,
            format!("syntax error: {}", e.err_type()),
            "fix the script at that position",
        )
    })?;
    ast.set_source(path.display().to_string());
    let value: rhai::Dynamic = engine.eval_ast(&ast).map_err(|e| script_error(path, &e))?;
    let spec: JobSpec = rhai::serde::from_dynamic(&value).map_err(|e| {
        let text = e.to_string().replace('\n', " ");
        if let Some((key, nearest, known)) = unknown_key(&text) {
            return Error::invalid(
                path.display().to_string(),
                format!("unknown key `{key}` in the job{}", nearest.as_ref().map_or(String::new(), |n| format!(" (did you mean `{n}`?)"))),
                match nearest {
                    Some(n) => format!("write `{n}`; the keys there are {known}"),
                    None => format!("use one of the keys there: {known} (see scripts/README.md)"),
                },
            );
        }
        Error::invalid(
            path.display().to_string(),
            format!("the script's value is not a job: {text}"),
            "end the script with a map #{ rig: .., camera: .., regions: [..], .. } (see scripts/README.md)",
        )
    })?;
    let mut files = vec![path.canonicalize().unwrap_or_else(|_| path.to_owned())];
    if let Ok(list) = imported.lock() {
        files.extend(list.iter().cloned());
    }
    Ok(LoadedJob { path: path.to_owned(), spec, files })
}

/// From serde's "unknown field `x`, expected one of `a`, `b`": the key, the
/// known key nearest it (a misspelling: at most two letters or a third
/// of them off), and the known keys as written.
fn unknown_key(message: &str) -> Option<(String, Option<String>, String)> {
    let rest = &message[message.find("unknown field `")? + "unknown field `".len()..];
    let key = &rest[..rest.find('`')?];
    let known_text = rest.split_once("expected one of ").or_else(|| rest.split_once("expected "))?.1.trim();
    let known: Vec<&str> = known_text.split(',').map(|k| k.trim().trim_matches('`')).filter(|k| !k.is_empty()).collect();
    let nearest = sketchface_core::params::nearest(key, known.iter().copied()).map(str::to_owned);
    Some((key.to_owned(), nearest, known_text.to_owned()))
}

#[cfg(test)]
mod tests;
