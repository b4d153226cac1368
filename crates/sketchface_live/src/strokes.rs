//! Writing a region's stroke back to its file (the monitor's drawing), in
//! place, keeping the previous versions.

use std::path::{Path, PathBuf};

use sketchface_core::{Camera, Error, Registry, Result, Stroke};

/// How many earlier versions of a stroke file are kept.
pub const HISTORY: usize = 20;

/// The folder, beside a stroke file, that keeps its earlier versions
/// (`.sketchface-history/strokes.svg/` for `strokes.svg`).
pub fn history_dir(file: &Path) -> PathBuf {
    let dir = file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    dir.join(".sketchface-history").join(file.file_name().unwrap_or_default())
}

/// The earlier versions of `file`, oldest first.
pub fn history(file: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(history_dir(file))
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect())
        .unwrap_or_default();
    v.sort();
    v
}

/// Writes `stroke` into the file its region reads strokes from, in place:
/// the file's own sketch source ([`sketchface_core::SketchSource::write`])
/// replaces that region's stroke and keeps everything else (other regions,
/// layers, images, text, an editor's attributes). The file as it was is
/// first copied into [`history_dir`] (the newest [`HISTORY`] are kept); the
/// new file is written atomically.
///
/// Returns the file written and the region's stroke it held before (its
/// strokes joined as a job joins them; `None` when it had none): what an
/// undo puts back.
///
/// # Errors
/// [`Error::Invalid`] when the region has no stroke file or its format
/// cannot be written; [`Error::Parse`] when the file is not readable as its
/// format now (it is left as it is); [`Error::Io`] when it cannot be written.
pub fn save_region_stroke(
    registry: &Registry,
    files: &[(String, Option<PathBuf>)],
    camera: &Camera,
    stroke: Stroke,
) -> Result<(PathBuf, Option<Stroke>)> {
    let file = files.iter().find(|(r, _)| *r == stroke.region).and_then(|(_, f)| f.clone()).ok_or_else(|| {
        Error::invalid(
            format!("region `{}`", stroke.region),
            "the job names no stroke file for this region",
            "give the region `strokes: \"file.svg\"` in the job script",
        )
    })?;
    stroke.validate(&format!("region `{}`", stroke.region))?;
    let source = registry.sketch_source_for(&file)?;
    let old = match std::fs::read(&file) {
        Ok(bytes) => Some(bytes),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(Error::io(&file, "cannot read", e)),
    };
    let bytes = source.write(&file, old.as_deref(), std::slice::from_ref(&stroke), (camera.width, camera.height))?;
    // The writer read the old file: so can the reader.
    let before = match &old {
        Some(_) => {
            let mine: Vec<Stroke> = source.read(&file).unwrap_or_default().into_iter().filter(|s| s.region == stroke.region).collect();
            sketchface_core::tidy::join_strokes(mine).0
        }
        None => None,
    };
    if let Some(old) = &old {
        keep(&file, old)?;
    }
    sketchface_core::atomic::write_bytes_atomic(&file, &bytes)?;
    Ok((file, before))
}

/// Copies `bytes` (the file as it was) into its history, dropping the
/// oldest beyond [`HISTORY`].
fn keep(file: &Path, bytes: &[u8]) -> Result<()> {
    let dir = history_dir(file);
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, "cannot create the stroke history folder", e))?;
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis());
    let ext = file.extension().map(|e| format!(".{}", e.to_string_lossy())).unwrap_or_default();
    // Names sort by time; two saves in one millisecond get a suffix.
    let name = |k: usize| dir.join(format!("{now:015}-{k:02}{ext}"));
    let target = (0..100).map(name).find(|p| !p.exists()).unwrap_or_else(|| name(99));
    sketchface_core::atomic::write_bytes_atomic(&target, bytes)?;
    let all = history(file);
    for old in &all[..all.len().saturating_sub(HISTORY)] {
        let _ = std::fs::remove_file(old);
    }
    Ok(())
}
