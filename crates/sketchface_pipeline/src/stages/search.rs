//! What the correspondence search works on: every landmark F1 sees
//! ([`Landmarks`]), F1 as the search sees it ([`SearchFit`],
//! `Caches::search`), the strokes as it sees them ([`SearchStrokes`]), and
//! one region's search ([`Search::region`]).

use std::sync::{Arc, Mutex};

use sketchface_core::{
    Correspondence, CorrespondenceProblem, CorrespondenceStrategy, Fit, FitSetup, FitTargets, LandmarkSet, LiftedStroke, LinearFit, Params,
    PreparedFit, Result, ScreenPlane, Vec2, Vec3,
};
use sketchface_geometry::box_qp::{FactorCache, SharedFactorCache};
use sketchface_lift::DepthMode;

use super::caches::{Caches, SearchKey};
use super::lift::Lifted;
use crate::region_fit::RegionFit;
use crate::{Job, RegionJob};

/// Free-set factorisations kept per session, per generation (each ~n^2
/// doubles, n shapes: for ICT's 53, 2 x 2048 of them are ~90 MB).
const FACTOR_CACHE_CAPACITY: usize = 2048;

/// Every landmark F1 and F2 see: the regions' chains in order, then those
/// held where they are seen (what partial strokes leave, when it stays).
pub struct Landmarks {
    pub all: Vec<u32>,
    /// Where each region's chain starts in `all`.
    pub offsets: Vec<usize>,
}

impl Landmarks {
    /// The landmarks of `regions` and `still`.
    pub fn new(regions: &[RegionJob], still: &[u32]) -> Self {
        let mut all: Vec<u32> = regions.iter().flat_map(|r| r.chain.vertices.iter().copied()).collect();
        all.extend(still);
        let offsets = regions
            .iter()
            .scan(0, |acc, r| {
                let o = *acc;
                *acc += r.chain.vertices.len();
                Some(o)
            })
            .collect();
        Self { all, offsets }
    }

    /// Region `k`'s landmarks in `all`.
    pub fn span(&self, k: usize, r: &RegionJob) -> std::ops::Range<usize> {
        self.offsets[k]..self.offsets[k] + r.chain.vertices.len()
    }
}

/// The search's F1 over every landmark: its affine form (when the fit has
/// one) and the free-set factorisations its exact re-scoring reuses, and
/// the image plane it runs on (with F1 deciding depth).
#[derive(Clone)]
pub struct SearchFit {
    pub plane: Option<ScreenPlane>,
    pub joint: Arc<dyn PreparedFit>,
    pub lin: Option<Arc<LinearFit>>,
    pub factors: Arc<SharedFactorCache>,
    /// The first pass's searches, each with all it depended on beyond this
    /// fit ([`FirstSearch`]): an edit of one stroke leaves the first-pass
    /// problems of the regions before it unchanged, and those are not
    /// searched again.
    pub(crate) first_searches: Arc<Mutex<Vec<(FirstSearch, Correspondence)>>>,
    /// The last run's targets per region (index, name, first answer,
    /// final answer): the second pass's guesses.
    pub(crate) last_targets: Arc<Mutex<Vec<LastTargets>>>,
}

/// Everything a region's first-pass search (from scratch) depends on
/// besides the search's fit: the strategy and its parameters, the region,
/// its searched stroke and every landmark's held target. Equal keys are
/// the same problem, so the same answer (a strategy answers a problem, the
/// premise the second pass's skip rests on too).
#[derive(Clone, PartialEq)]
pub(crate) struct FirstSearch {
    pub(crate) region: usize,
    pub(crate) strategy: String,
    pub(crate) params: Params,
    pub(crate) name: String,
    pub(crate) chain: LandmarkSet,
    pub(crate) partial: bool,
    pub(crate) stroke: LiftedStroke,
    pub(crate) held: Vec<Vec3>,
    pub(crate) length_scale: f64,
}

/// A region's targets in the last run: its index and name, its first
/// answer, its final one.
pub(crate) type LastTargets = (usize, String, Vec<Vec3>, Vec<Vec3>);

impl SearchFit {
    /// Where a world point is for the search: on the image plane, or itself.
    pub fn seen(&self, p: &Vec3) -> Vec3 {
        self.plane.as_ref().map_or(*p, |plane| plane.of_world(p))
    }
}

/// The search's F1, from the cache when the rig, landmarks, parameters and
/// plane are the same. With F1 deciding depth (rays), the search runs on
/// the image as a plane in length units (`ScreenPlane`): stroke points
/// carry no depth the lifting guessed, and F1 sees each landmark through
/// the camera's projection linearised at the neutral face. The paper's
/// modes search the lifted 3D strokes.
///
/// # Errors
/// When F1 cannot be prepared for these landmarks.
pub fn search_fit(caches: &mut Caches, fit: &dyn Fit, job: &Job, landmarks: &Landmarks) -> Result<SearchFit> {
    let rig = &job.rig;
    let p0 = &rig.neutral.positions;
    let all = &landmarks.all;
    let plane = (job.depth == DepthMode::Rays && job.search_on_screen).then(|| {
        let depth = all.iter().map(|&v| job.camera.project(&p0[v as usize]).1).sum::<f64>() / all.len().max(1) as f64;
        ScreenPlane::new(&job.camera, depth)
    });
    let key = SearchKey {
        rig: caches.rig_key(),
        landmarks: all.clone(),
        fit: fit.id().to_owned(),
        f1_params: serde_json::to_string(&job.f1_params).unwrap_or_default(),
        plane: plane.clone(),
    };
    if let Some((k, found)) = &caches.search
        && *k == key
    {
        return Ok(found.clone());
    }
    let maps: Vec<_> = plane.as_ref().map(|p| all.iter().map(|&v| p.linearised(&p0[v as usize])).collect()).unwrap_or_default();
    let targets = if plane.is_some() { FitTargets::Maps(&maps) } else { FitTargets::Points };
    let joint = caches.fit(fit, &FitSetup { rig, landmarks: all, targets, params: &job.f1_params })?;
    let lin = joint.linear().map(Arc::new);
    let found = SearchFit {
        plane,
        joint,
        lin,
        factors: Arc::new(Mutex::new(FactorCache::new(FACTOR_CACHE_CAPACITY))),
        first_searches: Arc::new(Mutex::new(Vec::new())),
        last_targets: Arc::new(Mutex::new(Vec::new())),
    };
    caches.search = Some((key, found.clone()));
    Ok(found)
}

/// The lifted strokes as the search sees them: on the image plane when the
/// search runs there (the stroke's pixels placed on it), else as lifted.
pub struct SearchStrokes(pub Vec<LiftedStroke>);

impl SearchStrokes {
    /// `lifted`'s strokes, seen by `fit`'s search.
    pub fn of(fit: &SearchFit, lifted: &Lifted) -> Self {
        Self(
            lifted
                .strokes
                .iter()
                .map(|l| match &fit.plane {
                    Some(plane) => LiftedStroke {
                        pixels: l.pixels.clone(),
                        points: l.pixels.iter().map(|q| plane.point(q)).collect(),
                        hit: l.hit.clone(),
                        closed: l.closed,
                    },
                    None => l.clone(),
                })
                .collect(),
        )
    }
}

/// Where a region's search starts.
#[derive(Clone, Copy)]
pub enum Start<'a> {
    Scratch,
    /// The same stroke's earlier answer (the second pass).
    Again(&'a Correspondence),
    /// The answer on the stroke a moment ago (a preview).
    Near(&'a Correspondence),
}

/// What every region's search in a run shares.
pub struct Search<'a> {
    pub strategy: &'a dyn CorrespondenceStrategy,
    pub job: &'a Job,
    /// The effective regions (partial strokes cut to what they cover).
    pub regions: &'a [RegionJob],
    pub landmarks: &'a Landmarks,
    pub fit: &'a SearchFit,
    pub strokes: &'a SearchStrokes,
}

impl Search<'_> {
    /// Region `k`'s landmarks in every landmark.
    pub fn span(&self, k: usize) -> std::ops::Range<usize> {
        self.landmarks.span(k, &self.regions[k])
    }

    /// Every landmark where the search sees it on the neutral face.
    pub fn neutral_targets(&self) -> Vec<Vec3> {
        let p0 = &self.job.rig.neutral.positions;
        self.landmarks.all.iter().map(|&v| self.fit.seen(&p0[v as usize])).collect()
    }

    /// Each target's pixel: on the search's image plane, else through the
    /// camera.
    pub fn pixels(&self, targets: &[Vec3]) -> Vec<Vec2> {
        targets.iter().map(|p| self.fit.plane.as_ref().map_or_else(|| self.job.camera.project(p).0, |plane| plane.pixel(p))).collect()
    }

    /// Region `k`'s search, every other landmark held at `held`.
    ///
    /// # Errors
    /// The strategy's error.
    pub fn region(&self, k: usize, held: &[Vec3], start: Start<'_>) -> Result<Correspondence> {
        let (job, fit) = (self.job, self.fit);
        let p0 = &job.rig.neutral.positions;
        let r = &self.regions[k];
        let factors = Arc::clone(&fit.factors);
        let region_fit =
            RegionFit::new(fit.joint.as_ref(), fit.lin.as_deref(), self.landmarks.offsets[k], r.chain.vertices.len(), held, factors);
        let positions: Vec<Vec3> = r.chain.vertices.iter().map(|&v| fit.seen(&p0[v as usize])).collect();
        let problem = CorrespondenceProblem {
            region: &r.name,
            chain: &r.chain,
            chain_positions: &positions,
            stroke: &self.strokes.0[k],
            fit: &region_fit,
            params: &job.strategy_params,
            length_scale: job.rig.length_scale(),
            ends_pinned: r.partial,
        };
        match start {
            Start::Scratch => self.strategy.correspond(&problem),
            Start::Again(p) => self.strategy.correspond_again(&problem, p),
            Start::Near(p) => self.strategy.correspond_near(&problem, p),
        }
    }
}
