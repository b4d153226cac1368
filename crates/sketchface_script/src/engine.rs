//! The sandboxed Rhai engine of job scripts.
//!
//! Built from `Engine::new_raw()` plus exactly the packages a job needs
//! (core language, arithmetic, strings, logic, arrays, maps, math); every
//! limit set; a progress hook that cancels; `import` resolved only inside
//! the job's folder and the project's `scripts/`. A script touches no file:
//! it returns a map describing the job, and the host reads what it names.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use rhai::module_resolvers::ModuleResolver;
use rhai::packages::{BasicArrayPackage, BasicMapPackage, BasicMathPackage, CorePackage, LogicPackage, Package};
use rhai::{Array, Dynamic, Engine, EvalAltResult, Map, Module, Position, Scope, Shared};

/// Largest number of operations a script may run (a loop that never ends
/// is stopped here).
pub const MAX_OPERATIONS: u64 = 1_000_000;
/// Largest array a script may build.
pub const MAX_ARRAY: usize = 200_000;

/// The shipped rig scripts, built into the binary: an installed
/// `sketchface` imports `rigs/ict`, `rigs/builtin` and `rigs/toon` after the checkout
/// is gone. A file of the same name in the job's folder or the scripts
/// folder wins.
pub const EMBEDDED: &[(&str, &str)] = &[
    ("rigs/builtin.rhai", include_str!("../../../scripts/rigs/builtin.rhai")),
    ("rigs/ict.rhai", include_str!("../../../scripts/rigs/ict.rhai")),
    ("rigs/toon.rhai", include_str!("../../../scripts/rigs/toon.rhai")),
];

/// Imports only from the job's folder and the project's `scripts/`, then
/// the shipped scripts built in.
pub(crate) struct Resolver {
    roots: Vec<PathBuf>,
    /// Every script file imported (for hot reload).
    pub(crate) imported: Arc<Mutex<Vec<PathBuf>>>,
}

impl ModuleResolver for Resolver {
    fn resolve(&self, engine: &Engine, _source: Option<&str>, path: &str, pos: Position) -> Result<Shared<Module>, Box<EvalAltResult>> {
        let file = if path.ends_with(".rhai") { path.to_owned() } else { format!("{path}.rhai") };
        for root in &self.roots {
            let candidate = root.join(&file);
            let Ok(canonical) = candidate.canonicalize() else { continue };
            if !self.roots.iter().any(|r| r.canonicalize().is_ok_and(|r| canonical.starts_with(r))) {
                return Err(Box::new(EvalAltResult::ErrorRuntime(
                    format!("import `{path}`: {} is outside the job's folder and the project's scripts/ folder", canonical.display())
                        .into(),
                    pos,
                )));
            }
            let text = std::fs::read_to_string(&canonical).map_err(|e| {
                Box::new(EvalAltResult::ErrorRuntime(format!("import `{path}`: cannot read {}: {e}", canonical.display()).into(), pos))
            })?;
            let mut ast = engine.compile(&text).map_err(|e| {
                let at = e.1;
                Box::new(EvalAltResult::ErrorRuntime(
                    format!("{}:{}:{}: {}", canonical.display(), at.line().unwrap_or(0), at.position().unwrap_or(0), e.err_type()).into(),
                    pos,
                ))
            })?;
            ast.set_source(canonical.display().to_string());
            let module = Module::eval_ast_as_new(Scope::new(), &ast, engine)
                .map_err(|e| Box::new(EvalAltResult::ErrorInModule(path.into(), e, pos)))?;
            if let Ok(mut list) = self.imported.lock() {
                list.push(canonical);
            }
            return Ok(module.into());
        }
        if let Some((name, text)) = EMBEDDED.iter().find(|(name, _)| *name == file) {
            let mut ast = engine.compile(*text).map_err(|e| {
                Box::new(EvalAltResult::ErrorRuntime(format!("built-in {name}: {} (report this bug)", e.err_type()).into(), pos))
            })?;
            ast.set_source(format!("built-in {name}"));
            let module = Module::eval_ast_as_new(Scope::new(), &ast, engine)
                .map_err(|e| Box::new(EvalAltResult::ErrorInModule(path.into(), e, pos)))?;
            return Ok(module.into());
        }
        Err(Box::new(EvalAltResult::ErrorModuleNotFound(path.into(), pos)))
    }
}

fn map(pairs: &[(&str, Dynamic)]) -> Dynamic {
    let mut m = Map::new();
    for (k, v) in pairs {
        m.insert((*k).into(), v.clone());
    }
    Dynamic::from_map(m)
}

fn ints(a: &Array) -> Dynamic {
    Dynamic::from_array(a.clone())
}

/// Registers the job-script API: small builders of the maps a job is made of.
fn register_api(engine: &mut Engine, data_dir: Option<PathBuf>) {
    engine
        .register_fn("builtin_rig", || map(&[("path", "builtin".into())]))
        .register_fn("rig", |path: &str| map(&[("path", path.into())]))
        .register_fn("rig", |path: &str, neutral: &str| map(&[("path", path.into()), ("neutral", neutral.into())]))
        .register_fn("ict_rig", move || {
            let dir = data_dir.clone().unwrap_or_default();
            map(&[("path", dir.display().to_string().into()), ("neutral", "generic_neutral_mesh.obj".into()), ("data", true.into())])
        })
        .register_fn("camera_preset", |name: &str| map(&[("preset", name.into())]))
        .register_fn("group", |name: &str| map(&[("group", name.into())]))
        .register_fn("range", |a: i64, b: i64| map(&[("range", Dynamic::from_array(vec![a.into(), b.into()]))]))
        .register_fn("vertices", |v: Array| map(&[("vertices", ints(&v))]))
        .register_fn("spans", |v: Array| map(&[("spans", ints(&v))]))
        .register_fn("landmarks", |name: &str| map(&[("set", name.into())]))
        .register_fn("chain", |picks: Array, closed: bool| map(&[("picks", ints(&picks)), ("closed", closed.into())]))
        .register_fn("loop_with_corners", |picks: Array, corners: Array| {
            map(&[("picks", ints(&picks)), ("closed", true.into()), ("corners", ints(&corners))])
        })
        .register_fn("strokes", |path: &str| map(&[("strokes", path.into())]));
}

/// A configured engine and the list it records imports into.
pub(crate) fn engine(
    job_dir: &Path,
    scripts_dir: &Path,
    data_dir: Option<PathBuf>,
    cancel: Arc<AtomicBool>,
) -> (Engine, Arc<Mutex<Vec<PathBuf>>>) {
    let mut e = Engine::new_raw();
    e.register_global_module(CorePackage::new().as_shared_module());
    e.register_global_module(LogicPackage::new().as_shared_module());
    e.register_global_module(BasicArrayPackage::new().as_shared_module());
    e.register_global_module(BasicMapPackage::new().as_shared_module());
    e.register_global_module(BasicMathPackage::new().as_shared_module());
    e.set_max_operations(MAX_OPERATIONS)
        .set_max_call_levels(32)
        .set_max_expr_depths(64, 32)
        .set_max_string_size(1 << 20)
        .set_max_array_size(MAX_ARRAY)
        .set_max_map_size(10_000)
        .set_max_modules(32)
        .set_max_variables(10_000)
        .set_max_functions(1_000);
    e.on_progress(move |_| if cancel.load(Ordering::Relaxed) { Some("cancelled".into()) } else { None });
    let imported = Arc::new(Mutex::new(Vec::new()));
    e.set_module_resolver(Resolver { roots: vec![job_dir.to_owned(), scripts_dir.to_owned()], imported: Arc::clone(&imported) });
    register_api(&mut e, data_dir);
    (e, imported)
}

/// Rhai definition stubs (`.d.rhai`) of the job-script API, for editors.
pub fn definitions() -> String {
    let (e, _) = engine(Path::new("."), Path::new("."), None, Arc::new(AtomicBool::new(false)));
    e.definitions().include_standard_packages(false).single_file()
}

/// [`definitions`], then, as comments, the parameters each plugin of
/// `registry` takes in a job's `strategy`, `fit` and `deformer` maps.
pub fn definitions_with(registry: &sketchface_core::Registry) -> String {
    let mut out = definitions();
    out.push_str("\n// Plugins a job names, and their parameters:\n//   strategy: #{ id: \"correspond.refine\", rounds: 30 }\n//   fit: #{ alpha: 0.1, prior: \"animator\" }\n//   deformer: #{ id: \"deform.lse\", falloff: 0.4, reach: 8 }\n");
    for l in registry.listing().iter().filter(|l| matches!(l.kind, "correspondence" | "fit" | "deformer")) {
        out.push_str(&format!("//\n// {} `{}`: {}\n", l.kind, l.id, l.description));
        for p in &l.params {
            out.push_str(&format!("//   {}: {}; default {}. {}\n", p.name, p.range_text(), p.default, p.doc));
        }
    }
    out
}
