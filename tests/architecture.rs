//! ARCHITECTURE.md's layers as rules, checked on `cargo metadata`: a
//! normal dependency that breaks one fails here, naming it.

use std::collections::{BTreeMap, BTreeSet};

const CORE: &str = "sketchface_core";
const LIBRARIES: [&str; 6] =
    ["sketchface_geometry", "sketchface_lift", "sketchface_correspond", "sketchface_eval", "sketchface_render", "sketchface_rig_builtin"];
const PIPELINE: &str = "sketchface_pipeline";
const FACADE: &str = "sketchface";
const SERVICES: [&str; 3] = ["sketchface_script", "sketchface_rig_init", "sketchface_outputs"];
/// In order: each may use the ones before it.
const APPS: [&str; 5] = ["sketchface_live", "sketchface_monitor", "sketchface_cli", "sketchface_fuzz", "sketchface_tools"];
const GUI: [&str; 5] = ["egui", "eframe", "egui_kittest", "winit", "glow"];

/// Breaches known and planned away: listed so that a new one fails, and so
/// that the fix has to remove it here too. (None today: the pipeline's F1
/// went behind the registry, issue 21.)
const KNOWN: [(&str, &str); 0] = [];

/// Each workspace package: whether it is a plugin, and its normal
/// dependencies.
fn graph() -> BTreeMap<String, (bool, BTreeSet<String>)> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out = std::process::Command::new(env!("CARGO"))
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .current_dir(&root)
        .output()
        .expect("cargo metadata");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let m: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let plugins = root.join("plugins").canonicalize().unwrap();
    m["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let manifest = std::path::PathBuf::from(p["manifest_path"].as_str().unwrap());
            let deps = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["kind"].is_null())
                .map(|d| d["name"].as_str().unwrap().to_owned())
                .collect();
            (p["name"].as_str().unwrap().to_owned(), (manifest.starts_with(&plugins), deps))
        })
        .collect()
}

/// What `name` may depend on among our crates.
fn allowed(name: &str, plugin: bool, plugins: &BTreeSet<String>) -> BTreeSet<String> {
    let mut ok: BTreeSet<String> = BTreeSet::new();
    let libs = || LIBRARIES.iter().map(|s| s.to_string());
    if name == CORE {
    } else if LIBRARIES.contains(&name) || plugin || name == PIPELINE {
        ok.insert(CORE.into());
        ok.extend(libs());
    } else if name == FACADE {
        // The one door (`App`) hands out sessions: the pipeline is below it.
        ok.insert(CORE.into());
        ok.extend(libs());
        ok.insert(PIPELINE.into());
        ok.extend(plugins.iter().cloned());
    } else if SERVICES.contains(&name) {
        ok.insert(CORE.into());
        ok.extend(libs());
        ok.insert(PIPELINE.into());
    } else if let Some(k) = APPS.iter().position(|a| *a == name) {
        ok.extend([CORE, PIPELINE, FACADE].map(String::from));
        ok.extend(libs());
        ok.extend(SERVICES.map(String::from));
        ok.extend(plugins.iter().cloned());
        ok.extend(APPS[..k].iter().map(|s| s.to_string()));
    } else {
        panic!("{name}: a crate ARCHITECTURE.md's layers do not place; add it to a layer there and here");
    }
    ok
}

#[test]
fn every_dependency_keeps_to_the_layers() {
    let g = graph();
    let ours: BTreeSet<String> = g.keys().cloned().collect();
    let plugins: BTreeSet<String> = g.iter().filter(|(_, (p, _))| *p).map(|(n, _)| n.clone()).collect();
    assert!(plugins.len() >= 10 && plugins.contains("sketchface_deform_lse"), "{plugins:?}");
    let mut breaches: BTreeSet<(String, String)> = BTreeSet::new();
    for (name, (plugin, deps)) in &g {
        let ok = allowed(name, *plugin, &plugins);
        for d in deps.iter().filter(|d| ours.contains(*d)) {
            if !ok.contains(d) {
                breaches.insert((name.clone(), d.clone()));
            }
        }
        // The GUI stack only in the monitor.
        for d in deps.iter().filter(|d| GUI.contains(&d.as_str())) {
            if name != "sketchface_monitor" {
                breaches.insert((name.clone(), d.clone()));
            }
        }
        if name != "sketchface_script" && deps.contains("rhai") {
            breaches.insert((name.clone(), "rhai".into()));
        }
    }
    let known: BTreeSet<(String, String)> = KNOWN.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect();
    let new: Vec<_> = breaches.difference(&known).collect();
    assert!(new.is_empty(), "dependencies that break ARCHITECTURE.md's layers: {new:?}");
    let fixed: Vec<_> = known.difference(&breaches).collect();
    assert!(fixed.is_empty(), "breaches fixed: remove them from KNOWN (and ARCHITECTURE.md): {fixed:?}");
}

/// The rules catch what they claim: a plugin on another plugin, a library
/// or the pipeline on a plugin or the pipeline, the facade on an app.
#[test]
fn the_rules_refuse_what_they_should() {
    let plugins: BTreeSet<String> = ["sketchface_deform_lse".to_string(), "sketchface_io_obj".to_string()].into();
    assert!(!allowed("sketchface_deform_lse", true, &plugins).contains("sketchface_io_obj"));
    assert!(!allowed("sketchface_geometry", false, &plugins).contains(PIPELINE));
    assert!(!allowed(PIPELINE, false, &plugins).contains("sketchface_io_obj"));
    assert!(!allowed(FACADE, false, &plugins).contains("sketchface_live"));
    assert!(!allowed(FACADE, false, &plugins).contains("sketchface_script"));
    assert!(!allowed(PIPELINE, false, &plugins).contains(FACADE));
    assert!(!allowed("sketchface_live", false, &plugins).contains("sketchface_monitor"));
    assert!(allowed("sketchface_monitor", false, &plugins).contains("sketchface_live"));
    assert!(allowed(CORE, false, &plugins).is_empty());
}
