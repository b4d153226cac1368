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
pub use spec::{
    JobSpec, build_job, build_job_from_parts, job_camera, job_rig_path, job_surfaces, read_region_strokes, region_chains, stroke_files,
};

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
    load_job_text(path, &text, &job_dir, cancel)
}

/// [`load_job`] of a script's text: `path` names it in errors (and its
/// folder is where `truth.json` is looked for); imports and files resolve
/// in `job_dir`.
///
/// # Errors
/// As [`load_job`].
pub fn load_job_text(path: &Path, text: &str, job_dir: &Path, cancel: Arc<AtomicBool>) -> Result<LoadedJob> {
    let (engine, imported) = engine::engine(job_dir, &scripts_dir(), Some(ict_dir()), cancel);
    let mut ast = engine.compile(text).map_err(|e| {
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
    let spec: JobSpec = rhai::serde::from_dynamic(&value).map_err(|e| spec_error(&path.display().to_string(), &e.to_string()))?;
    let mut files = vec![path.canonicalize().unwrap_or_else(|_| path.to_owned())];
    if let Ok(list) = imported.lock() {
        files.extend(list.iter().cloned());
    }
    Ok(LoadedJob { path: path.to_owned(), spec, files })
}

/// A job given as data (a Python dict, a JSON document) with the keys of
/// a job script's map; `context` names it in errors.
///
/// # Errors
/// [`Error::Invalid`] naming an unknown key (and the known one nearest it)
/// or a value of the wrong kind, as for a script.
pub fn job_from_json(value: serde_json::Value, context: &str) -> Result<JobSpec> {
    serde_json::from_value(value).map_err(|e| spec_error(context, &e.to_string()))
}

/// A camera given as data, as a job's `camera` is written (a look-at with
/// `fov` or `ortho`, or the `builtin` / `ict` presets; `front` frames a
/// rig, so it needs a job).
///
/// # Errors
/// [`Error::Invalid`] naming `context` for a value that is no camera, or a
/// degenerate camera.
pub fn camera_from_json(value: serde_json::Value, context: &str) -> Result<sketchface_core::Camera> {
    let spec: spec::CameraSpec = serde_json::from_value(value).map_err(|e| {
        Error::invalid(
            context,
            format!("not a camera: {e}"),
            "give #{ eye, target, up, fov (or ortho), width, height } or #{ preset: \"builtin\" }",
        )
    })?;
    spec::camera_without_rig(&spec, context)
}

/// Why a value is not a job, in the words a script's author needs.
fn spec_error(context: &str, message: &str) -> Error {
    let text = message.replace('\n', " ");
    if let Some((key, nearest, known)) = unknown_key(&text) {
        return Error::invalid(
            context,
            format!("unknown key `{key}` in the job{}", nearest.as_ref().map_or(String::new(), |n| format!(" (did you mean `{n}`?)"))),
            match nearest {
                Some(n) => format!("write `{n}`; the keys there are {known}"),
                None => format!("use one of the keys there: {known} (see scripts/README.md)"),
            },
        );
    }
    Error::invalid(
        context,
        format!("the script's value is not a job: {text}"),
        "end the script with a map #{ rig: .., camera: .., regions: [..], .. } (see scripts/README.md)",
    )
}

/// What a rig script offers a host that has the rig's mesh already (the
/// Blender extension, a Python pipeline): the job a rig script makes for
/// the regions asked, and the script's region functions.
#[derive(Clone, Debug)]
pub struct RigScript {
    /// A job of the rig script's rig, camera, surfaces and the asked
    /// regions' landmarks (no strokes).
    pub job: LoadedJob,
    /// The script's functions without parameters that can name a region
    /// (all but `rig`, `camera`, `skin` and `roi`), in the script's order.
    pub regions: Vec<String>,
}

/// Reads a rig script (a path, or a shipped one: `rigs/ict`,
/// `rigs/builtin`) and makes the job of its rig, camera, `skin()`,
/// `roi()` and the landmark functions named in `regions` (each region's
/// chain is the function of its name, e.g. `mouth()`).
///
/// # Errors
/// [`Error::Io`] / [`Error::Parse`] for the script; [`Error::Invalid`]
/// for a region the script has no function for (naming those it has).
pub fn rig_script(script: &str, regions: &[String]) -> Result<RigScript> {
    let as_path = Path::new(script);
    let file = if script.ends_with(".rhai") { script.to_owned() } else { format!("{script}.rhai") };
    let (text, dir, stem) = if as_path.is_file() || Path::new(&file).is_file() {
        let p = if as_path.is_file() { as_path.to_owned() } else { PathBuf::from(&file) };
        let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, "cannot read the rig script", e))?;
        let dir = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_owned();
        let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        (text, dir, stem)
    } else if let Some((_, text)) = engine::EMBEDDED.iter().find(|(name, _)| *name == file) {
        (text.to_string(), scripts_dir(), file.trim_end_matches(".rhai").to_owned())
    } else {
        return Err(Error::invalid(
            script,
            "no such rig script",
            format!(
                "give the path of a rig script (.rhai), or a shipped one: {}",
                engine::EMBEDDED.iter().map(|(n, _)| n.trim_end_matches(".rhai")).collect::<Vec<_>>().join(", ")
            ),
        ));
    };
    let (engine, _) = engine::engine(&dir, &scripts_dir(), Some(ict_dir()), Arc::new(AtomicBool::new(false)));
    let ast = engine.compile(&text).map_err(|e| {
        let p = e.1;
        Error::parse(
            format!("{script}:{}:{}", p.line().unwrap_or(0), p.position().unwrap_or(0)),
            None,
            format!("syntax error: {}", e.err_type()),
            "fix the script at that position",
        )
    })?;
    let mut zero_arg: Vec<String> = ast.iter_functions().filter(|f| f.params.is_empty()).map(|f| f.name.to_owned()).collect();
    // In the script's order.
    zero_arg.sort_by_key(|f| text.find(&format!("fn {f}(")).unwrap_or(usize::MAX));
    let has = |name: &str| zero_arg.iter().any(|f| f == name);
    for needed in ["rig", "camera"] {
        if !has(needed) {
            return Err(Error::invalid(
                script,
                format!("the rig script has no `{needed}()`"),
                "a rig script defines rig() and camera() (see scripts/rigs/builtin.rhai)",
            ));
        }
    }
    let offered: Vec<String> = zero_arg.iter().filter(|f| !["rig", "camera", "skin", "roi"].contains(&f.as_str())).cloned().collect();
    let mut job = format!("import \"{stem}\" as rig;\n#{{ rig: rig::rig(), camera: rig::camera(),");
    if has("skin") {
        job.push_str(" lifting_surface: rig::skin(),");
    }
    if has("roi") {
        job.push_str(" roi: rig::roi(),");
    }
    job.push_str(" regions: [");
    for r in regions {
        if !offered.contains(r) || r.chars().any(|c| !(c.is_ascii_alphanumeric() || c == '_')) {
            return Err(Error::invalid(
                script,
                format!("the rig script has no region `{r}` (a function `{r}()`)"),
                format!("name a region the script has: {}", offered.join(", ")),
            ));
        }
        job.push_str(&format!(" #{{ name: \"{r}\", landmarks: rig::{r}() }},"));
    }
    job.push_str(" ] }");
    let loaded = load_job_text(Path::new(script), &job, &dir, Arc::new(AtomicBool::new(false)))?;
    Ok(RigScript { job: loaded, regions: offered })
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
