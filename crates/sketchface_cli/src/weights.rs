//! Weight files: `{"weights": {"<shape>": value, ...}}`.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use serde::Deserialize;
use sketchface_core::{Error, Rig};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WeightsFile {
    weights: BTreeMap<String, f64>,
}

/// Reads a weights file for a rig (one weight per shape, zero where absent).
pub fn read(path: &Path, rig: &Rig) -> Result<Vec<f64>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, "cannot read", e))?;
    let file: WeightsFile = serde_json::from_slice(&bytes)
        .map_err(|e| Error::parse(path, Some(e.line()), e.to_string(), r#"a weights file is {"weights": {"<shape>": value, ...}}"#))?;
    rig.weights_from_map(&file.weights).with_context(|| format!("in {}", path.display()))
}
