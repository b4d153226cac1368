//! Writing a region's stroke back to its file (the monitor's drawing).

use std::path::{Path, PathBuf};

use sketchface_core::{Camera, Error, Result, Stroke};

/// Writes `stroke` into the file its region reads strokes from, keeping the
/// strokes of the other regions that share that file (`current`: every
/// region's current stroke), atomically. SVG files are written afresh (the
/// strokes as polylines/polygons with the regions' names as ids over the
/// camera's image size; other content of the old file is not kept); `.json`
/// files in the `sketch.json` format.
///
/// # Errors
/// [`Error::Invalid`] when the region has no stroke file or the file is
/// neither SVG nor JSON; [`Error::Io`] when it cannot be written.
pub fn save_region_stroke(files: &[(String, Option<PathBuf>)], current: &[Stroke], camera: &Camera, stroke: Stroke) -> Result<PathBuf> {
    let file = files.iter().find(|(r, _)| *r == stroke.region).and_then(|(_, f)| f.clone()).ok_or_else(|| {
        Error::invalid(
            format!("region `{}`", stroke.region),
            "the job names no stroke file for this region",
            "give the region `strokes: \"file.svg\"` in the job script",
        )
    })?;
    stroke.validate(&format!("region `{}`", stroke.region))?;
    let mut strokes: Vec<Stroke> = files
        .iter()
        .filter(|(r, f)| f.as_ref() == Some(&file) && *r != stroke.region)
        .filter_map(|(r, _)| current.iter().find(|s| &s.region == r).cloned())
        .collect();
    strokes.push(stroke);
    let bytes = match extension(&file).as_str() {
        "svg" => sketchface_pipeline::demo::strokes_svg(camera, &strokes).into_bytes(),
        "json" => json(&strokes)?,
        other => {
            return Err(Error::invalid(
                file.display().to_string(),
                format!("cannot write strokes as `.{other}`"),
                "use an .svg or .json stroke file for regions drawn in the monitor",
            ));
        }
    };
    sketchface_core::atomic::write_bytes_atomic(&file, &bytes)?;
    Ok(file)
}

fn extension(p: &Path) -> String {
    p.extension().map(|e| e.to_string_lossy().to_lowercase()).unwrap_or_default()
}

fn json(strokes: &[Stroke]) -> Result<Vec<u8>> {
    let list: Vec<serde_json::Value> = strokes
        .iter()
        .map(|s| {
            serde_json::json!({
                "region": s.region,
                "points": s.points.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
                "closed": s.closed,
            })
        })
        .collect();
    serde_json::to_vec_pretty(&serde_json::json!({ "strokes": list }))
        .map_err(|e| Error::invalid("writing strokes", e.to_string(), "report this bug"))
}
