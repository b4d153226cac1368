//! [`App`]: the plugins and the services every command shares, built once.

use std::path::Path;

use sketchface_core::progress::Progress;
use sketchface_core::{Plugin, Registry, Result, Rig, RigReadOptions};

use crate::DefaultPlugins;

/// What every command, [`sketchface_live`]'s jobs, the monitor and `rig
/// init` work with: the registry of plugins (mesh IO, sketch sources,
/// correspondence strategies, deformers) and rig loading through it (with
/// the prepared-rig cache). Built once and handed down, so a plugin a
/// studio adds reaches every command:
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
        Self { registry: Registry::new() }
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
