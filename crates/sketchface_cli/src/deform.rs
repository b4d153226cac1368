//! `sketchface deform`: one deformer alone, from files.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result};
use serde::Deserialize;
use sketchface_core::{DeformSetup, Error, ParamValue, Params, Rig, Vec3};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetsFile {
    targets: BTreeMap<String, [f64; 3]>,
}

/// Reads `{"targets": {"<vertex>": [x, y, z], ...}}`, sorted by vertex.
pub fn read_targets(path: &Path, vertex_count: usize) -> Result<(Vec<u32>, Vec<Vec3>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, "cannot read", e))?;
    let file: TargetsFile = serde_json::from_slice(&bytes).map_err(|e| {
        Error::parse(path, Some(e.line()), e.to_string(), r#"a targets file is {"targets": {"<vertex index>": [x, y, z], ...}}"#)
    })?;
    let mut out: Vec<(u32, Vec3)> = Vec::with_capacity(file.targets.len());
    for (key, xyz) in &file.targets {
        let v: u32 = key.trim().parse().map_err(|_| {
            Error::parse(
                path,
                None,
                format!("target key `{key}` is not a vertex index"),
                "keys are 0-based vertex indices as strings, e.g. \"5708\"",
            )
        })?;
        if v as usize >= vertex_count {
            return Err(Error::parse(
                path,
                None,
                format!("target vertex {v} is out of range: the rig has {vertex_count} vertices"),
                "use 0-based vertex indices of this rig",
            )
            .into());
        }
        if !xyz.iter().all(|c| c.is_finite()) {
            return Err(Error::parse(path, None, format!("target of vertex {v} is not finite"), "give finite coordinates").into());
        }
        out.push((v, Vec3::new(xyz[0], xyz[1], xyz[2])));
    }
    if out.is_empty() {
        return Err(Error::parse(path, None, "no targets", "give at least one vertex and its target").into());
    }
    out.sort_by_key(|t| t.0);
    Ok(out.into_iter().unzip())
}

/// A region of interest: `A..B` (end exclusive), a vertex group of the rig,
/// or a JSON file with a list of vertex indices.
pub fn read_roi(spec: &str, rig: &Rig) -> Result<Vec<u32>> {
    if let Some((a, b)) = spec.split_once("..")
        && let (Ok(a), Ok(b)) = (a.trim().parse::<u32>(), b.trim().parse::<u32>())
    {
        if a >= b || b as usize > rig.vertex_count() {
            anyhow::bail!(Error::invalid(
                "--roi",
                format!("range {a}..{b} is empty or beyond the rig's {} vertices", rig.vertex_count()),
                "give A..B with A < B <= the vertex count (end exclusive)"
            ));
        }
        return Ok((a..b).collect());
    }
    if let Some(g) = rig.groups.get(spec) {
        return Ok(g.clone());
    }
    let path = PathBuf::from(spec);
    let bytes = std::fs::read(&path)
        .map_err(|e| Error::io(&path, "is not a range A..B nor a vertex group of the rig, and cannot be read as a JSON file", e))?;
    let list: Vec<u32> = serde_json::from_slice(&bytes)
        .map_err(|e| Error::parse(&path, Some(e.line()), e.to_string(), "a ROI file is a JSON list of vertex indices, e.g. [0, 1, 2]"))?;
    Ok(list)
}

/// `key=value` → a parameter (number, true/false, or text).
pub fn parse_param(s: &str) -> Result<(String, ParamValue)> {
    let (k, v) = s.split_once('=').with_context(|| format!("--param `{s}` is not key=value"))?;
    let v = v.trim();
    let value = match v {
        "true" => ParamValue::Bool(true),
        "false" => ParamValue::Bool(false),
        _ => match v.parse::<f64>() {
            Ok(x) => ParamValue::Number(x),
            Err(_) => ParamValue::Text(v.to_owned()),
        },
    };
    Ok((k.trim().to_owned(), value))
}

/// Runs one deformer and writes `DIR/result.obj` (+ `DIR/weights.json`).
#[allow(clippy::too_many_arguments)]
pub fn run(
    app: &sketchface::App,
    rig: Rig,
    targets: &Path,
    deformer: &str,
    roi: Option<&str>,
    weights: Option<&Path>,
    params: &[String],
    out: &Path,
) -> Result<()> {
    let registry = app.registry();
    let id = if deformer.starts_with("deform.") { deformer.to_owned() } else { format!("deform.{deformer}") };
    let deformer = registry.deformer(&id)?;
    let rig = Arc::new(rig);
    let (constrained, target_positions) = read_targets(targets, rig.vertex_count())?;
    let roi = roi.map(|r| read_roi(r, &rig)).transpose()?;
    let start = match weights {
        Some(p) => crate::weights::read(p, &rig)?,
        None => vec![0.0; rig.shapes.len()],
    };
    let mut p = Params::new();
    for s in params {
        let (k, v) = parse_param(s)?;
        p = p.with(&k, v);
    }
    let t0 = std::time::Instant::now();
    let prepared = deformer
        .prepare(&DeformSetup { rig: &rig, constrained: &constrained, roi: roi.as_deref(), params: &p })
        .with_context(|| format!("preparing {id}"))?;
    let t1 = std::time::Instant::now();
    let input = rig.evaluate(&start);
    let result = prepared.solve(&input, &target_positions, Some(&start)).with_context(|| format!("solving {id}"))?;
    let t2 = std::time::Instant::now();
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, "cannot create the output folder", e))?;
    let obj = registry.mesh_io("io.obj")?;
    let mesh = sketchface_core::Mesh::new("result", result.positions, Arc::clone(&rig.neutral.topology))?;
    obj.write_mesh("result", &mesh, &out.join("result.obj"))?;
    if let Some(w) = &result.weights {
        let map: BTreeMap<&str, f64> = rig.shapes.iter().zip(w).map(|(s, &x)| (s.name.as_str(), x)).collect();
        let json = serde_json::to_vec_pretty(&serde_json::json!({ "weights": map }))?;
        sketchface_core::atomic::write_bytes_atomic(&out.join("weights.json"), &json)?;
    }
    let worst = constrained.iter().zip(&target_positions).map(|(&v, t)| (mesh.positions[v as usize] - t).norm()).fold(0.0, f64::max);
    eprintln!(
        "{id}: {} constrained vertices, prepare {:.1} ms, solve {:.1} ms, largest constraint error {worst:.2e}; wrote {}",
        constrained.len(),
        (t1 - t0).as_secs_f64() * 1e3,
        (t2 - t1).as_secs_f64() * 1e3,
        out.display()
    );
    Ok(())
}
