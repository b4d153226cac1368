//! Sketch source plugin `sketch.json`: strokes as JSON, for tools and tests.
//!
//! ```json
//! {"strokes": [{"region": "mouth", "closed": true, "points": [[412.5, 700.0], [430.0, 690.2]]}]}
//! ```
//! Points are image pixels (origin top-left, y down).

use std::path::Path;
use std::sync::Arc;

use serde::Deserialize;
use sketchface_core::{Error, Registry, Result, SketchSource, Stroke, Vec2};

/// Registers `sketch.json`.
pub fn plugin(registry: &mut Registry) {
    registry.register_sketch_source(Arc::new(JsonStrokes));
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    strokes: Vec<JsonStroke>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonStroke {
    region: String,
    points: Vec<[f64; 2]>,
    #[serde(default)]
    closed: bool,
}

/// The JSON stroke reader.
#[derive(Clone, Copy, Debug, Default)]
pub struct JsonStrokes;

impl SketchSource for JsonStrokes {
    fn id(&self) -> &'static str {
        "sketch.json"
    }

    fn description(&self) -> &'static str {
        "strokes as JSON: {\"strokes\": [{\"region\", \"points\": [[x, y], ...], \"closed\"}]}"
    }

    fn extensions(&self) -> &'static [&'static str] {
        &["json"]
    }

    fn read(&self, path: &Path) -> Result<Vec<Stroke>> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, "cannot read", e))?;
        let file: File = serde_json::from_slice(&bytes).map_err(|e| {
            Error::parse(
                path,
                Some(e.line()),
                e.to_string(),
                r#"a stroke file is {"strokes": [{"region": "mouth", "points": [[x, y], ...], "closed": true}]}"#,
            )
        })?;
        if file.strokes.is_empty() {
            return Err(Error::parse(path, None, "no strokes", "add at least one stroke"));
        }
        let ctx = path.display().to_string();
        file.strokes
            .into_iter()
            .map(|s| {
                let stroke =
                    Stroke { region: s.region, points: s.points.iter().map(|p| Vec2::new(p[0], p[1])).collect(), closed: s.closed };
                stroke.validate(&ctx)?;
                Ok(stroke)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_strokes_and_rejects_bad_ones() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.json");
        std::fs::write(&p, r#"{"strokes": [{"region": "mouth", "closed": true, "points": [[1, 2], [3, 4], [5, 2]]}]}"#).unwrap();
        let s = JsonStrokes.read(&p).unwrap();
        assert_eq!(s[0].region, "mouth");
        assert!(s[0].closed && s[0].points[1] == Vec2::new(3.0, 4.0));
        for (text, want) in [
            (r#"{"strokes": [{"region": "brow_l", "points": [[1, 2]]}]}"#, "region `brow_l`: has 1 point"),
            (r#"{"strokes": []}"#, "no strokes"),
            ("{\"strokes\": [\n{\"region\": 3}]}", "s.json:2"),
            (r#"{"strokes": [{"region": "m", "points": [[1, 2], [1, 2]]}]}"#, "zero length"),
        ] {
            std::fs::write(&p, text).unwrap();
            let e = JsonStrokes.read(&p).unwrap_err().to_string();
            assert!(e.contains(want), "{text}: {e}");
        }
    }
}
