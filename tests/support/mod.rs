//! Helpers shared by the end-to-end tests: the CLI binary, the ICT data and
//! the Khronos glTF Validator.
#![allow(dead_code)]

pub mod jobs;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("workspace root")
}

/// The suite's own prepared-rig cache folder (never the user's), for this
/// process and every `sketchface` it runs.
pub fn test_cache() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("rig-cache");
    sketchface::rig_cache::use_dir(dir.clone());
    dir
}

/// The `sketchface` binary, with the suite's rig cache.
pub fn cli() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sketchface"));
    c.env("SKETCHFACE_CACHE_DIR", test_cache());
    c
}

/// Runs the `sketchface` binary.
pub fn sketchface(args: &[&str]) -> Output {
    cli().args(args).output().expect("run sketchface")
}

/// Where the ICT-FaceKit rig is: `SKETCHFACE_ICT_DIR`, else
/// `../shared/data/ict-facekit` beside the checkout. `None` (with a loud
/// message) outside CI when it is missing; in CI a missing rig fails.
pub fn ict_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("SKETCHFACE_ICT_DIR").map(PathBuf::from).unwrap_or_else(|| root().join("../shared/data/ict-facekit"));
    if dir.join("generic_neutral_mesh.obj").is_file() {
        test_cache();
        return Some(dir);
    }
    let msg = format!(
        "the ICT-FaceKit rig is not at {} (looked for generic_neutral_mesh.obj); set SKETCHFACE_ICT_DIR to ICT-FaceKit's FaceXModel folder",
        dir.display()
    );
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{msg}");
    }
    eprintln!("SKIPPED (not in CI): {msg}");
    None
}

/// The folder whose `node_modules` holds `gltf-validator`:
/// `SKETCHFACE_GLTF_VALIDATOR_DIR`, else `~/.cache/sketchface-node`,
/// installed there with npm on first use.
fn validator_dir() -> PathBuf {
    let dir = std::env::var_os("SKETCHFACE_GLTF_VALIDATOR_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(std::env::var_os("HOME").unwrap_or_else(|| "/tmp".into())).join(".cache/sketchface-node"));
    if !dir.join("node_modules/gltf-validator/package.json").is_file() {
        std::fs::create_dir_all(&dir).expect("create the validator folder");
        let out = Command::new("npm")
            .args(["install", "--no-audit", "--no-fund", "--prefix"])
            .arg(&dir)
            .arg("gltf-validator@2.0.0-dev.3.10")
            .output()
            .unwrap_or_else(|e| panic!("cannot run npm to install gltf-validator ({e}); install Node.js and npm"));
        assert!(out.status.success(), "npm install gltf-validator failed:\n{}", String::from_utf8_lossy(&out.stderr));
    }
    dir
}

/// A command-line tool from npm (`gltfpack`, `gltf-transform`), installed
/// at a pinned version beside the validator on first use.
pub fn npm_tool(bin: &str) -> PathBuf {
    let dir = validator_dir();
    let (package, version) = match bin {
        "gltfpack" => ("gltfpack", "1.3.0"),
        "gltf-transform" => ("@gltf-transform/cli", "4.5.1"),
        other => panic!("no npm package for `{other}`"),
    };
    let path = dir.join("node_modules/.bin").join(bin);
    if !path.is_file() {
        let out = Command::new("npm")
            .args(["install", "--no-audit", "--no-fund", "--prefix"])
            .arg(&dir)
            .arg(format!("{package}@{version}"))
            .output()
            .unwrap_or_else(|e| panic!("cannot run npm to install {package} ({e}); install Node.js and npm"));
        assert!(out.status.success(), "npm install {package} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    }
    path
}

/// Runs an npm tool, panicking with its output when it fails.
pub fn run_tool(bin: &str, args: &[&std::ffi::OsStr]) {
    let out = Command::new(npm_tool(bin)).args(args).output().unwrap_or_else(|e| panic!("cannot run {bin}: {e}"));
    assert!(
        out.status.success(),
        "{bin} {args:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Validation summary of one file.
#[derive(Debug)]
pub struct Validation {
    pub errors: u64,
    pub warnings: u64,
    pub messages: Vec<String>,
}

/// Runs the Khronos glTF Validator on a file.
pub fn validate_gltf(path: &Path) -> Validation {
    let dir = validator_dir();
    let out = Command::new("node")
        .arg(root().join("tests/support/validate_gltf.cjs"))
        .arg(path)
        .env("NODE_PATH", dir.join("node_modules"))
        .output()
        .unwrap_or_else(|e| panic!("cannot run node ({e}); install Node.js"));
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().next().unwrap_or_else(|| panic!("validator printed nothing: {}", String::from_utf8_lossy(&out.stderr)));
    let v: serde_json::Value = serde_json::from_str(line).expect("validator JSON");
    Validation {
        errors: v["errors"].as_u64().unwrap_or(u64::MAX),
        warnings: v["warnings"].as_u64().unwrap_or(0),
        messages: v["messages"].as_array().map(|m| m.iter().map(|s| s.to_string()).collect()).unwrap_or_default(),
    }
}

/// Whether Blender's Python module (bpy) can be imported here; without it
/// a test that needs it fails in CI (`CI=true`, `.ci/run` installs bpy) and
/// elsewhere skips, saying `what` was not checked.
fn bpy_installed(what: &str) -> bool {
    needs_bpy("python3", what, std::env::var("CI").is_ok_and(|v| v == "true"))
}

/// [`bpy_installed`] with the interpreter and CI given.
pub fn needs_bpy(python: &str, what: &str, ci: bool) -> bool {
    if Command::new(python).args(["-c", "import bpy"]).output().is_ok_and(|o| o.status.success()) {
        return true;
    }
    let msg = format!("Blender (bpy) is not installed (`pip install bpy` for Python 3.11): {what}");
    assert!(!ci, "{msg}");
    eprintln!("SKIPPED (not in CI): {msg}");
    false
}

/// One mesh object as Blender's glTF importer made it.
#[derive(Debug, serde::Deserialize)]
pub struct BlenderMesh {
    pub name: String,
    pub vertices: usize,
    pub shape_keys: Vec<String>,
    /// World-space bounds in Blender's frame (Z up), in metres.
    pub min: [f64; 3],
    pub max: [f64; 3],
    /// Whether an armature deforms it.
    #[serde(default)]
    pub armature: bool,
    #[serde(default)]
    pub materials: usize,
    /// Per shape key, the largest world-space motion at weight 1 (through
    /// the armature).
    #[serde(default)]
    pub motion: std::collections::BTreeMap<String, f64>,
}

/// Imports `path` with Blender's own glTF importer (the `bpy` module, `pip
/// install bpy`). `None`, said loudly, where bpy is not installed.
pub fn blender_import(path: &Path) -> Option<Vec<BlenderMesh>> {
    if !bpy_installed(&format!("{} was not checked in Blender's glTF importer", path.display())) {
        return None;
    }
    let script = root().join("tests/support/blender_dims.py");
    let out = Command::new("python3").arg(&script).arg(path).output().expect("run python3");
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find_map(|l| l.strip_prefix("SKETCHFACE_JSON "))
        .unwrap_or_else(|| panic!("Blender did not import {}:\n{text}\n{}", path.display(), String::from_utf8_lossy(&out.stderr)));
    Some(serde_json::from_str(line).expect("Blender's summary"))
}

/// Runs a bpy script of `tests/support` with arguments. `false`, said
/// loudly, where bpy is not installed outside CI; in CI a missing bpy fails.
pub fn blender_script(script: &str, args: &[&std::ffi::OsStr]) -> bool {
    if !bpy_installed(&format!("{script} was not run")) {
        return false;
    }
    let run = Command::new("python3").arg(root().join("tests/support").join(script)).args(args).output().expect("run python3");
    assert!(run.status.success(), "{script} failed:\n{}\n{}", String::from_utf8_lossy(&run.stdout), String::from_utf8_lossy(&run.stderr));
    true
}

/// Writes `out` with Blender's own glTF exporter from
/// `tests/support/blender_export.py` (a head with shape keys and an eye
/// without). `false`, said loudly, where bpy is not installed outside CI;
/// in CI a missing bpy fails.
pub fn blender_export(out: &Path) -> bool {
    if !bpy_installed("no file from Blender's exporter was checked") {
        return false;
    }
    let script = root().join("tests/support/blender_export.py");
    let run = Command::new("python3").arg(&script).arg(out).output().expect("run python3");
    assert!(run.status.success() && out.is_file(), "Blender's export failed:\n{}", String::from_utf8_lossy(&run.stderr));
    true
}
