//! ARCHITECTURE.md's layers as rules: its layer table and its crates table
//! are read here, and `cargo metadata` of the workspace and of the hosts
//! with their own workspaces is checked against them. A crate the table
//! does not place, a crate labelled with another layer than its own, or a
//! normal dependency the table does not allow fails here, naming it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const GUI: [&str; 5] = ["egui", "eframe", "egui_kittest", "winit", "glow"];

/// Breaches known and planned away: listed so that a new one fails, and so
/// that the fix has to remove it here too. (None today.)
const KNOWN: [(&str, &str); 0] = [];

/// The workspaces checked: sketchface's and the hosts with their own.
const WORKSPACES: [&str; 3] = ["Cargo.toml", "crates/sketchface_py/Cargo.toml", "examples/studio-plugin/Cargo.toml"];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// One layer of ARCHITECTURE.md's table.
#[derive(Debug)]
struct Layer {
    name: String,
    /// The crates it names (`plugins/*` is the word `plugins/`).
    crates: Vec<String>,
    /// The layers it may use; `earlier_of_own`: the ones listed before it
    /// in its own row ("apps listed before it"); `all_above`: every layer
    /// above ("every layer above").
    uses: Vec<String>,
    earlier_of_own: bool,
    all_above: bool,
}

fn cells(line: &str) -> Vec<String> {
    line.trim().trim_matches('|').split('|').map(|c| c.trim().to_owned()).collect()
}

fn ticked(cell: &str) -> Vec<String> {
    cell.split('`').skip(1).step_by(2).map(str::to_owned).collect()
}

/// The table under "## Layers", as written.
fn layers(doc: &str) -> Vec<Layer> {
    let head = doc.find("| layer | crates | may depend on (of ours) |").expect("ARCHITECTURE.md: the layer table's header");
    let mut out = Vec::new();
    for line in doc[head..].lines().skip(2) {
        if !line.starts_with('|') {
            break;
        }
        let c = cells(line);
        assert_eq!(c.len(), 3, "ARCHITECTURE.md layer row `{line}`: three cells");
        let mut layer = Layer { name: c[0].clone(), crates: ticked(&c[1]), uses: Vec::new(), earlier_of_own: false, all_above: false };
        for u in c[2].split(',').map(str::trim) {
            match u {
                "nothing" => {}
                "every layer above" => layer.all_above = true,
                s if s.ends_with("listed before it") => layer.earlier_of_own = true,
                s => layer.uses.push(s.to_owned()),
            }
        }
        out.push(layer);
    }
    let names: BTreeSet<&str> = out.iter().map(|l| l.name.as_str()).collect();
    for l in &out {
        for u in &l.uses {
            assert!(names.contains(u.as_str()), "ARCHITECTURE.md: layer `{}` may use `{u}`, which is no layer", l.name);
        }
    }
    out
}

/// The crates table's label of each crate (its "kind" cell's first word,
/// `plugin:` and `host (...)` included), by package name.
fn labels(doc: &str) -> BTreeMap<String, String> {
    let head = doc.find("| crate | kind | owns |").expect("ARCHITECTURE.md: the crates table's header");
    let mut out = BTreeMap::new();
    for line in doc[head..].lines().skip(2) {
        if !line.starts_with('|') {
            break;
        }
        let c = cells(line);
        let path = ticked(&c[0]).into_iter().next().unwrap_or_default();
        let name = path.trim_end_matches('/').rsplit('/').next().unwrap_or_default().to_owned();
        let word: String = c[1].chars().take_while(|ch| ch.is_alphanumeric() || *ch == '_').collect();
        out.insert(name, word);
    }
    out
}

/// Every package of the checked workspaces: its manifest and its normal
/// dependencies.
fn graph() -> BTreeMap<String, (PathBuf, BTreeSet<String>)> {
    let mut out = BTreeMap::new();
    for ws in WORKSPACES {
        let o = std::process::Command::new(env!("CARGO"))
            .args(["metadata", "--format-version", "1", "--no-deps", "--offline", "--manifest-path", ws])
            .current_dir(root())
            .output()
            .expect("cargo metadata");
        assert!(o.status.success(), "{ws}: {}", String::from_utf8_lossy(&o.stderr));
        let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        for p in m["packages"].as_array().unwrap() {
            let deps = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["kind"].is_null())
                .map(|d| d["name"].as_str().unwrap().to_owned())
                .collect();
            out.insert(p["name"].as_str().unwrap().to_owned(), (PathBuf::from(p["manifest_path"].as_str().unwrap()), deps));
        }
    }
    out
}

/// The placed crates: package name to (layer index, index in its row).
fn placement(layers: &[Layer], g: &BTreeMap<String, (PathBuf, BTreeSet<String>)>) -> BTreeMap<String, (usize, usize)> {
    let plugins = root().join("plugins").canonicalize().unwrap();
    let mut out = BTreeMap::new();
    for (name, (manifest, _)) in g {
        let mut found = Vec::new();
        for (i, l) in layers.iter().enumerate() {
            if let Some(k) = l.crates.iter().position(|c| c == name) {
                found.push((i, k));
            }
            if l.crates.iter().any(|c| c == "plugins/") && manifest.starts_with(&plugins) {
                found.push((i, 0));
            }
        }
        assert_eq!(found.len(), 1, "{name}: placed in {} layers of ARCHITECTURE.md's table (it must be in one)", found.len());
        out.insert(name.clone(), found[0]);
    }
    out
}

/// Whether a crate at `from` may depend on one at `to`.
fn allowed(layers: &[Layer], from: (usize, usize), to: (usize, usize)) -> bool {
    let l = &layers[from.0];
    (l.all_above && to.0 < from.0) || l.uses.contains(&layers[to.0].name) || (l.earlier_of_own && to.0 == from.0 && to.1 < from.1)
}

#[test]
fn every_dependency_keeps_to_the_layers() {
    let doc = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let layers = layers(&doc);
    let g = graph();
    let at = placement(&layers, &g);
    let plugin_layer = layers.iter().position(|l| l.name == "plugin").unwrap();
    assert!(at.values().filter(|p| p.0 == plugin_layer).count() >= 10, "the plugins were not found under plugins/");
    let mut breaches: BTreeSet<(String, String)> = BTreeSet::new();
    for (name, (_, deps)) in &g {
        for d in deps.iter().filter(|d| at.contains_key(*d)) {
            if !allowed(&layers, at[name], at[d]) {
                breaches.insert((name.clone(), d.clone()));
            }
        }
        // The GUI stack only in the monitor, Rhai only in the scripts.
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

/// The crates table labels every crate with its own layer.
#[test]
fn the_crates_table_labels_each_crate_with_its_layer() {
    let doc = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let layers = layers(&doc);
    let labels = labels(&doc);
    let g = graph();
    let at = placement(&layers, &g);
    for (name, (i, _)) in &at {
        let label = labels.get(name).unwrap_or_else(|| panic!("{name}: no row in ARCHITECTURE.md's crates table"));
        assert_eq!(
            label, &layers[*i].name,
            "{name}: labelled `{label}` in the crates table, in layer `{}` in the layer table",
            layers[*i].name
        );
    }
}

/// The rules catch what they claim: a plugin on another plugin, a library
/// on another library, a library or the pipeline on a plugin or the
/// pipeline, the facade on an app or a service, anything on a host.
#[test]
fn the_rules_refuse_what_they_should() {
    let doc = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let layers = layers(&doc);
    let at = placement(&layers, &graph());
    let may = |a: &str, b: &str| allowed(&layers, at[a], at[b]);
    assert!(!may("sketchface_deform_lse", "sketchface_io_obj"));
    assert!(!may("sketchface_correspond", "sketchface_lift"));
    assert!(!may("sketchface_lift", "sketchface_correspond"));
    assert!(may("sketchface_correspond", "sketchface_geometry"));
    assert!(!may("sketchface_geometry", "sketchface_correspond"));
    assert!(!may("sketchface_geometry", "sketchface_pipeline"));
    assert!(!may("sketchface_pipeline", "sketchface_io_obj"));
    assert!(!may("sketchface", "sketchface_live"));
    assert!(!may("sketchface", "sketchface_script"));
    assert!(!may("sketchface_pipeline", "sketchface"));
    assert!(!may("sketchface_live", "sketchface_monitor"));
    assert!(may("sketchface_monitor", "sketchface_live"));
    assert!(!may("sketchface_core", "sketchface_geometry"));
    assert!(!may("sketchface_cli", "studio-plugin"));
    assert!(!may("sketchface_py", "studio-plugin") && !may("studio-plugin", "sketchface_py"));
    assert!(may("studio-plugin", "sketchface_cli"));
}
