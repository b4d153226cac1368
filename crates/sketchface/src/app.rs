//! [`App`]: the plugins and the services every command shares, built once.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use sketchface_core::progress::Progress;
use sketchface_core::{Plugin, Registry, Result, Rig, RigReadOptions};
use sketchface_pipeline::Session;

use crate::DefaultPlugins;

/// The one door: what every command, [`sketchface_live`]'s jobs, the
/// monitor, the tools, the fuzz targets, Python and `rig init` work with:
/// the registry of plugins (mesh IO, sketch sources, correspondence
/// strategies, fits, deformers), sessions on it ([`App::session`]) and the
/// one rig cache ([`App::rig`], over the prepared-rig cache on disk). Built
/// once and handed down, so a plugin a studio adds reaches every command;
/// nothing builds an app of its own behind its caller's back:
///
/// ```
/// let app = sketchface::App::default(); // DefaultPlugins
/// assert!(app.registry().deformer("deform.lse").is_ok());
/// let studio = sketchface::App::default().add_plugin(|r: &mut sketchface::core::Registry| {
///     // r.register_deformer(...), r.register_correspondence(...)
///     let _ = r;
/// });
/// assert_eq!(studio.registry().deformer_ids(), app.registry().deformer_ids());
/// ```
///
/// [`sketchface_live`]: https://docs.rs/sketchface_live
#[derive(Clone)]
pub struct App {
    registry: Registry,
    /// The rigs loaded so far, shared by every clone of the app (its jobs,
    /// sessions, the monitor, Python's sessions).
    rigs: Arc<Mutex<Rigs>>,
}

/// Rigs loaded so far, by path and neutral, with what their files were
/// when read: a rig whose file (or any file of its folder) changed since
/// is read again.
type Rigs = HashMap<(String, Option<String>), (Arc<Rig>, Stamp)>;

/// What a rig's files were when it was read: each file's name, size and
/// modification time.
type Stamp = Vec<(PathBuf, u64, Option<std::time::SystemTime>)>;

fn stamp(path: &Path) -> Stamp {
    let one = |p: PathBuf| {
        let meta = std::fs::metadata(&p).ok();
        let len = meta.as_ref().map_or(u64::MAX, |m| m.len());
        (p, len, meta.and_then(|m| m.modified().ok()))
    };
    if path.is_dir() {
        let mut v: Stamp = std::fs::read_dir(path).map(|d| d.flatten().map(|e| one(e.path())).collect()).unwrap_or_default();
        v.sort();
        v
    } else {
        vec![one(path.to_owned())]
    }
}

impl Default for App {
    /// [`DefaultPlugins`].
    fn default() -> Self {
        Self::empty().add_plugin(DefaultPlugins)
    }
}

impl App {
    /// An app with no plugin at all.
    pub fn empty() -> Self {
        Self { registry: Registry::new(), rigs: Arc::default() }
    }

    /// A session on this app's plugins: a job runner that keeps what a
    /// warm edit reuses.
    pub fn session(&self) -> Session {
        Session::new(self.registry.clone())
    }

    /// The rig at `path` (or a rig built in code, `builtin`), loaded
    /// through this app's plugins on first use and again when its files
    /// changed: the one rig cache every command, job and session shares.
    ///
    /// # Errors
    /// The rig readers' errors.
    pub fn rig(&self, path: &str, neutral: Option<&str>, progress: &dyn Progress) -> Result<Arc<Rig>> {
        let key = (path.to_owned(), neutral.map(str::to_owned));
        let now = if crate::is_built_in(path) { Stamp::new() } else { stamp(Path::new(path)) };
        if let Ok(rigs) = self.rigs.lock()
            && let Some((r, was)) = rigs.get(&key)
            && *was == now
        {
            return Ok(Arc::clone(r));
        }
        let opts = RigReadOptions { neutral: neutral.map(str::to_owned), ..Default::default() };
        let rig = Arc::new(self.load_rig(path, &opts, progress)?);
        if let Ok(mut rigs) = self.rigs.lock() {
            rigs.insert(key, (Arc::clone(&rig), now));
        }
        Ok(rig)
    }

    /// Adds a plugin (a [`Plugin`], or a `fn(&mut Registry)`); one that
    /// registers an id already taken replaces that implementation.
    pub fn add_plugin(mut self, plugin: impl Plugin) -> Self {
        self.registry.add_plugin(plugin);
        self
    }

    /// The plugins.
    pub fn registry(&self) -> &Registry {
        &self.registry
    }

    /// [`crate::load_rig`] through this app's plugins.
    ///
    /// # Errors
    /// As [`crate::load_rig`].
    pub fn load_rig(&self, rig: &str, options: &RigReadOptions, progress: &dyn Progress) -> Result<Rig> {
        crate::load_rig(&self.registry, rig, options, progress)
    }

    /// [`crate::save_rig`] through this app's plugins.
    ///
    /// # Errors
    /// As [`crate::save_rig`].
    pub fn save_rig(&self, rig: &Rig, path: &Path, progress: &dyn Progress) -> Result<()> {
        crate::save_rig(&self.registry, rig, path, progress)
    }
}
