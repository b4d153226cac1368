//! Sketch source plugin `sketch.json`: strokes as JSON, for tools and tests.
//!
//! ```json
//! {"strokes": [{"region": "mouth", "closed": true, "points": [[412.5, 700.0], [430.0, 690.2]]}]}
//! ```
//! Points are image pixels (origin top-left, y down). Other keys, of the
//! file or of a stroke, are a tool's own: read past and kept when a
//! region's stroke is written back.

use std::path::Path;
use std::sync::Arc;

use serde::Deserialize;
use sketchface_core::{Error, Registry, Result, SketchSource, Stroke, Vec2};

/// Registers `sketch.json`.
pub fn plugin(registry: &mut Registry) {
    registry.register_sketch_source(Arc::new(JsonStrokes));
}

#[derive(Deserialize)]
struct File {
    strokes: Vec<JsonStroke>,
}

#[derive(Deserialize)]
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
        let file: File = serde_json::from_slice(&bytes).map_err(|e| Error::parse(path, Some(e.line()), e.to_string(), FORMAT))?;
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

    /// Each region's first entry gets the new `points` and `closed` (its
    /// other keys kept), its other entries go; a region without one is
    /// appended. Other regions and keys stay, in their order.
    fn write(&self, path: &Path, old: Option<&[u8]>, strokes: &[Stroke], _image: (u32, u32)) -> Result<Vec<u8>> {
        use serde_json::{Value, json};
        let mut doc: Value = match old {
            None => json!({ "strokes": [] }),
            Some(bytes) => serde_json::from_slice(bytes).map_err(|e| Error::parse(path, Some(e.line()), e.to_string(), FORMAT))?,
        };
        let list =
            doc.get_mut("strokes").and_then(Value::as_array_mut).ok_or_else(|| Error::parse(path, None, "no `strokes` list", FORMAT))?;
        let ctx = path.display().to_string();
        for s in strokes {
            s.validate(&ctx)?;
            let points: Vec<Value> = s.points.iter().map(|p| json!([p.x, p.y])).collect();
            let mine: Vec<usize> = (0..list.len()).filter(|&k| list[k].get("region").and_then(Value::as_str) == Some(&s.region)).collect();
            match mine.split_first() {
                Some((&first, rest)) => {
                    if let Some(entry) = list[first].as_object_mut() {
                        entry.insert("points".into(), Value::Array(points));
                        entry.insert("closed".into(), Value::Bool(s.closed));
                    }
                    for &k in rest.iter().rev() {
                        list.remove(k);
                    }
                }
                None => list.push(json!({ "region": s.region, "points": points, "closed": s.closed })),
            }
        }
        let mut bytes =
            serde_json::to_vec_pretty(&doc).map_err(|e| Error::invalid(ctx, format!("cannot write strokes: {e}"), "report this bug"))?;
        bytes.push(b'\n');
        Ok(bytes)
    }
}

const FORMAT: &str = r#"a stroke file is {"strokes": [{"region": "mouth", "points": [[x, y], ...], "closed": true}]}"#;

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

    #[test]
    fn writing_keeps_other_regions_and_unknown_keys() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.json");
        let old = r#"{"tool": "penlab 2", "strokes": [
            {"region": "mouth", "points": [[1, 2], [3, 4]], "pressure": [0.5, 0.7], "closed": false},
            {"region": "brow_l", "points": [[9, 9], [10, 8]]},
            {"region": "mouth", "points": [[5, 5], [6, 6]]}], "zoom": 2}"#;
        std::fs::write(&p, old).unwrap();
        assert_eq!(JsonStrokes.read(&p).unwrap().len(), 3);
        let mouth = Stroke {
            region: "mouth".into(),
            points: vec![Vec2::new(10.5, 20.0), Vec2::new(30.0, 40.0), Vec2::new(50.0, 20.0)],
            closed: true,
        };
        let eye = Stroke { region: "eye_l".into(), points: vec![Vec2::new(1.0, 1.0), Vec2::new(2.0, 1.5)], closed: false };
        let new = JsonStrokes.write(&p, Some(old.as_bytes()), &[mouth.clone(), eye.clone()], (100, 100)).unwrap();
        std::fs::write(&p, &new).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&new).unwrap();
        // Unknown keys kept, in their order; the mouth's second entry gone.
        let keys: Vec<&String> = v.as_object().unwrap().keys().collect();
        assert_eq!(keys, ["tool", "strokes", "zoom"]);
        assert_eq!(v["tool"], "penlab 2");
        assert_eq!(v["strokes"][0]["pressure"], serde_json::json!([0.5, 0.7]));
        assert_eq!(
            JsonStrokes.read(&p).unwrap(),
            vec![
                mouth,
                Stroke { region: "brow_l".into(), points: vec![Vec2::new(9.0, 9.0), Vec2::new(10.0, 8.0)], closed: false },
                eye.clone()
            ]
        );
        // A new file; a file that is not one is refused, naming it.
        let fresh = JsonStrokes.write(&p, None, std::slice::from_ref(&eye), (100, 100)).unwrap();
        std::fs::write(&p, fresh).unwrap();
        assert_eq!(JsonStrokes.read(&p).unwrap(), vec![eye.clone()]);
        let e = JsonStrokes.write(&p, Some(b"{\"strokes\": 3}"), &[eye], (1, 1)).unwrap_err().to_string();
        assert!(e.contains("s.json") && e.contains("no `strokes` list"), "{e}");
    }
}
