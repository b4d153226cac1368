//! What a warm edit reuses, each under a typed key of what it depends on:
//! the lifting BVH and the lifted strokes, every prepared F1 (the search's,
//! the rays', a partial stroke's), the search's fit and its first answers,
//! F2's factorisation, the ROI's edges.

use std::collections::HashMap;
use std::sync::Arc;

use sketchface_core::nalgebra::Matrix3;
use sketchface_core::{
    Camera, Fit, FitSetup, FitTargets, LiftedStroke, PreparedDeform, PreparedFit, Result, Rig, ScreenPlane, Stroke, Vec3,
};
use sketchface_lift::Surface;

use super::search::SearchFit;

/// What the lifting BVH depends on: the rig and the lifting surface.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SurfaceKey {
    pub(crate) rig: usize,
    pub(crate) subset: Option<Vec<u32>>,
}

/// What the search's F1 depends on: the rig, the landmarks, the fit and
/// its parameters, and the image plane the search runs on.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchKey {
    pub(crate) rig: usize,
    pub(crate) landmarks: Vec<u32>,
    pub(crate) fit: String,
    pub(crate) f1_params: String,
    pub(crate) plane: Option<ScreenPlane>,
}

/// What a prepared F1 depends on: the rig, the landmarks, the fit and its
/// parameters, and what the landmarks are held to.
#[derive(Clone, Debug, PartialEq)]
struct FitKey {
    rig: usize,
    landmarks: Vec<u32>,
    fit: String,
    params: String,
    targets: TargetsKey,
}

/// [`FitTargets`], owned.
#[derive(Clone, Debug, PartialEq)]
enum TargetsKey {
    Points,
    Rays(Vec<Vec3>, Vec<Vec3>),
    Maps(Vec<(Matrix3<f64>, Vec3)>),
}

impl TargetsKey {
    fn of(t: &FitTargets<'_>) -> Self {
        match t {
            FitTargets::Points => Self::Points,
            FitTargets::Rays { origins, directions } => Self::Rays(origins.to_vec(), directions.to_vec()),
            FitTargets::Maps(maps) => Self::Maps(maps.to_vec()),
        }
    }
}

/// Prepared F1s kept: a run's search and rays, partial strokes' regions,
/// and the run before's.
const FITS_KEPT: usize = 8;

/// What F2's factorisation depends on: the rig, the deformer and its
/// parameters, the constrained vertices and the ROI.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct F2Key {
    pub(crate) rig: usize,
    pub(crate) deformer: String,
    pub(crate) constrained: Vec<u32>,
    pub(crate) roi: Option<Vec<u32>>,
    pub(crate) params: String,
}

/// Everything a region's lifted stroke depends on.
#[derive(Clone, Debug, PartialEq)]
pub struct LiftKey {
    pub(crate) surface: SurfaceKey,
    pub(crate) stroke: Stroke,
    pub(crate) notes: Vec<String>,
    pub(crate) chain: Vec<u32>,
    pub(crate) closed: bool,
    pub(crate) samples: usize,
    pub(crate) camera: Camera,
}

/// A mesh's edges, each once (`a < b`).
pub(crate) type Edges = Vec<(u32, u32)>;

/// A region's lifted stroke with what it was lifted from, and the stroke
/// as tidied with its notes.
pub(crate) type LiftedRegion = (LiftKey, (Stroke, Vec<String>), LiftedStroke);

/// Everything a session keeps between runs of the same rig.
#[derive(Default)]
pub struct Caches {
    /// The rig the caches belong to (held, so its address, which the keys
    /// use, cannot be reused by another rig).
    rig: Option<Arc<Rig>>,
    pub(crate) surface: Option<(SurfaceKey, Arc<Surface>)>,
    pub(crate) search: Option<(SearchKey, SearchFit)>,
    fits: Vec<(FitKey, Arc<dyn PreparedFit>)>,
    pub(crate) f2: HashMap<F2Key, Box<dyn PreparedDeform>>,
    /// The ROI's edges the distortion measures, per ROI.
    pub(crate) edges: Option<(Option<Vec<u32>>, Arc<Edges>)>,
    /// Per region name, its last lifted stroke and what it was lifted
    /// from (an edit redraws one stroke; the others lift as before).
    pub(crate) lifted: HashMap<String, LiftedRegion>,
}

impl Caches {
    /// Drops everything when `rig` is another rig than the cached one.
    pub fn use_rig(&mut self, rig: &Arc<Rig>) {
        if !self.rig.as_ref().is_some_and(|r| Arc::ptr_eq(r, rig)) {
            *self = Self { rig: Some(rig.clone()), ..Self::default() };
        }
    }

    pub(crate) fn rig_key(&self) -> usize {
        self.rig.as_ref().map_or(0, |r| Arc::as_ptr(r) as usize)
    }

    /// `fit` prepared for `setup`, kept: every F1 of a run (the search's on
    /// the image plane, the rays', a partial stroke's region) is prepared
    /// here, once per rig, landmarks, parameters and targets.
    ///
    /// # Errors
    /// When the fit cannot be prepared.
    pub fn fit(&mut self, fit: &dyn Fit, setup: &FitSetup<'_>) -> Result<Arc<dyn PreparedFit>> {
        let key = FitKey {
            rig: self.rig_key(),
            landmarks: setup.landmarks.to_vec(),
            fit: fit.id().to_owned(),
            params: serde_json::to_string(setup.params).unwrap_or_default(),
            targets: TargetsKey::of(&setup.targets),
        };
        if let Some((_, prepared)) = self.fits.iter().find(|(k, _)| *k == key) {
            return Ok(Arc::clone(prepared));
        }
        let prepared: Arc<dyn PreparedFit> = Arc::from(fit.prepare(setup)?);
        if self.fits.len() >= FITS_KEPT {
            self.fits.remove(0);
        }
        self.fits.push((key, Arc::clone(&prepared)));
        Ok(prepared)
    }
}
