//! The plugin registry: every implementation of a core trait, under a
//! stable string id.
//!
//! Registration is explicit, as in bevy: a [`Plugin`] adds its
//! implementations in [`Plugin::build`], and one list (`sketchface::DefaultPlugins`)
//! says what ships. Any `Fn(&mut Registry)` is a plugin too, so a studio adds
//! its own strategy in one line without touching the core. Registering an id
//! again replaces the earlier entry (a studio can override a default).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use crate::correspond::CorrespondenceStrategy;
use crate::deform::Deformer;
use crate::error::{Error, Result};
use crate::fit::Fit;
use crate::io::{IoMode, MeshIo};
use crate::params::ParamSpec;
use crate::sketch::SketchSource;

/// Adds implementations to a registry.
pub trait Plugin {
    /// Registers this plugin's implementations.
    fn build(&self, registry: &mut Registry);
}

impl<F: Fn(&mut Registry)> Plugin for F {
    fn build(&self, registry: &mut Registry) {
        self(registry)
    }
}

/// One registered implementation, as `sketchface plugins` lists it.
#[derive(Clone, Debug)]
pub struct Listed {
    pub kind: &'static str,
    pub id: String,
    pub description: String,
    pub params: Vec<ParamSpec>,
}

impl Listed {
    /// As JSON: kind, id, description and each parameter's declaration.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "kind": self.kind, "id": self.id, "description": self.description,
            "params": self.params.iter().map(ParamSpec::to_json).collect::<Vec<_>>(),
        })
    }
}

/// The parameters of every listed plugin that takes some, as a Markdown
/// table (scripts/README.md's, `sketchface plugins --markdown`).
pub fn parameters_markdown(listed: &[Listed]) -> String {
    let mut out = String::from("| plugin | parameter | takes | default | what it does |\n|---|---|---|---|---|\n");
    for l in listed {
        for p in &l.params {
            out.push_str(&format!(
                "| `{}` | `{}` | {} | {} | {} |\n",
                l.id,
                p.name,
                p.range_text().replace('|', "\\|"),
                p.default,
                p.doc.replace('|', "\\|")
            ));
        }
    }
    out
}

/// All registered implementations, by id.
#[derive(Clone, Default)]
pub struct Registry {
    mesh_io: BTreeMap<String, Arc<dyn MeshIo>>,
    sketch: BTreeMap<String, Arc<dyn SketchSource>>,
    correspond: BTreeMap<String, Arc<dyn CorrespondenceStrategy>>,
    deform: BTreeMap<String, Arc<dyn Deformer>>,
    fit: BTreeMap<String, Arc<dyn Fit>>,
}

fn lookup<T: ?Sized>(map: &BTreeMap<String, Arc<T>>, kind: &'static str, id: &str) -> Result<Arc<T>> {
    map.get(id).cloned().ok_or_else(|| Error::UnknownPlugin { kind, name: id.to_owned(), available: map.keys().cloned().collect() })
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Runs a plugin's registration.
    pub fn add_plugin(&mut self, plugin: impl Plugin) -> &mut Self {
        plugin.build(self);
        self
    }

    /// Registers a mesh IO under its id.
    pub fn register_mesh_io(&mut self, io: Arc<dyn MeshIo>) -> &mut Self {
        self.mesh_io.insert(io.id().to_owned(), io);
        self
    }

    /// Registers a sketch source under its id.
    pub fn register_sketch_source(&mut self, s: Arc<dyn SketchSource>) -> &mut Self {
        self.sketch.insert(s.id().to_owned(), s);
        self
    }

    /// Registers a correspondence strategy under its id.
    pub fn register_correspondence(&mut self, s: Arc<dyn CorrespondenceStrategy>) -> &mut Self {
        self.correspond.insert(s.id().to_owned(), s);
        self
    }

    /// Registers a deformer under its id.
    pub fn register_deformer(&mut self, d: Arc<dyn Deformer>) -> &mut Self {
        self.deform.insert(d.id().to_owned(), d);
        self
    }

    /// Registers a landmark fit (F1) under its id.
    pub fn register_fit(&mut self, f: Arc<dyn Fit>) -> &mut Self {
        self.fit.insert(f.id().to_owned(), f);
        self
    }

    /// The mesh IO with this id.
    ///
    /// # Errors
    /// [`Error::UnknownPlugin`] listing the known ids.
    pub fn mesh_io(&self, id: &str) -> Result<Arc<dyn MeshIo>> {
        lookup(&self.mesh_io, "mesh io", id)
    }

    /// The first mesh IO (in id order) that handles `path`.
    ///
    /// # Errors
    /// [`Error::NoIoForPath`] listing the known extensions.
    pub fn mesh_io_for(&self, path: &Path, mode: IoMode) -> Result<Arc<dyn MeshIo>> {
        self.mesh_io.values().find(|io| io.handles(path, mode)).cloned().ok_or_else(|| Error::NoIoForPath {
            path: path.to_owned(),
            known: self.mesh_io.values().flat_map(|io| io.extensions().iter().map(|e| format!(".{e}"))).collect(),
        })
    }

    /// The sketch source with this id.
    ///
    /// # Errors
    /// [`Error::UnknownPlugin`].
    pub fn sketch_source(&self, id: &str) -> Result<Arc<dyn SketchSource>> {
        lookup(&self.sketch, "sketch source", id)
    }

    /// The sketch source that reads files with this path's extension.
    ///
    /// # Errors
    /// [`Error::UnknownPlugin`] when no source reads that extension.
    pub fn sketch_source_for(&self, path: &Path) -> Result<Arc<dyn SketchSource>> {
        let ext = crate::io::extension(path).unwrap_or_default();
        self.sketch.values().find(|s| s.extensions().contains(&ext.as_str())).cloned().ok_or_else(|| Error::UnknownPlugin {
            kind: "stroke file type",
            name: format!(".{ext} ({})", path.display()),
            available: self.sketch.values().flat_map(|s| s.extensions().iter().map(|e| format!(".{e}"))).collect(),
        })
    }

    /// The correspondence strategy with this id.
    ///
    /// # Errors
    /// [`Error::UnknownPlugin`].
    pub fn correspondence(&self, id: &str) -> Result<Arc<dyn CorrespondenceStrategy>> {
        lookup(&self.correspond, "correspondence strategy", id)
    }

    /// The deformer with this id.
    ///
    /// # Errors
    /// [`Error::UnknownPlugin`].
    pub fn deformer(&self, id: &str) -> Result<Arc<dyn Deformer>> {
        lookup(&self.deform, "deformer", id)
    }

    /// The landmark fit (F1) with this id.
    ///
    /// # Errors
    /// [`Error::UnknownPlugin`].
    pub fn fit(&self, id: &str) -> Result<Arc<dyn Fit>> {
        lookup(&self.fit, "landmark fit", id)
    }

    /// Every registered implementation, by kind, with the parameters each
    /// declares.
    pub fn listing(&self) -> Vec<Listed> {
        let mut out = Vec::new();
        let mut add = |kind: &'static str, id: &str, description: &str, params: &[ParamSpec]| {
            out.push(Listed { kind, id: id.to_owned(), description: description.to_owned(), params: params.to_vec() });
        };
        for io in self.mesh_io.values() {
            add("mesh io", io.id(), io.description(), &[]);
        }
        for s in self.sketch.values() {
            add("sketch source", s.id(), s.description(), &[]);
        }
        for s in self.correspond.values() {
            add("correspondence", s.id(), s.description(), s.params());
        }
        for f in self.fit.values() {
            add("fit", f.id(), f.description(), f.params());
        }
        for d in self.deform.values() {
            add("deformer", d.id(), d.description(), d.params());
        }
        out
    }

    /// Ids of the registered deformers.
    pub fn deformer_ids(&self) -> Vec<String> {
        self.deform.keys().cloned().collect()
    }

    /// Ids of the registered landmark fits.
    pub fn fit_ids(&self) -> Vec<String> {
        self.fit.keys().cloned().collect()
    }

    /// Ids of the registered correspondence strategies.
    pub fn correspondence_ids(&self) -> Vec<String> {
        self.correspond.keys().cloned().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deform::{DeformSetup, PreparedDeform};

    struct Nop;
    impl Deformer for Nop {
        fn id(&self) -> &'static str {
            "deform.nop"
        }
        fn description(&self) -> &'static str {
            "does nothing"
        }
        fn prepare(&self, _: &DeformSetup<'_>) -> Result<Box<dyn PreparedDeform>> {
            Err(Error::Cancelled)
        }
    }

    #[test]
    fn closures_are_plugins_and_unknown_ids_list_the_known_ones() {
        let mut r = Registry::new();
        r.add_plugin(|r: &mut Registry| {
            r.register_deformer(Arc::new(Nop));
        });
        assert_eq!(r.deformer("deform.nop").unwrap().id(), "deform.nop");
        let e = r.deformer("deform.lse").err().unwrap().to_string();
        assert!(e.contains("unknown deformer `deform.lse`") && e.contains("deform.nop"), "{e}");
        let e = r.mesh_io_for(Path::new("x.fbx"), IoMode::Read).err().unwrap().to_string();
        assert!(e.contains("x.fbx"), "{e}");
    }
}
