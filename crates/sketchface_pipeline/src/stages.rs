//! The stages of a run, each a function with its inputs and outputs named,
//! and the caches a warm edit reuses, each under a typed key of what it
//! depends on.
//!
//! ```text
//! lift        strokes ──► resampled, tidied, lifted strokes      (Caches::surface)
//! correspond  + Landmarks, SearchFit ──► Assignment              (Caches::search)
//! f1          Assignment ──► weights, B_tmp, F2's targets
//! f2          F1 ──► positions                                   (Caches::f2)
//! metrics     everything ──► per-region results, distortion
//! ```

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use sketchface_geometry::box_qp::FactorCache;
use sketchface_core::{
    Camera, Correspondence, CorrespondenceProblem, CorrespondenceStrategy, DeformSetup, Error, Fit, FitSetup, FitTargets, LandmarkSet,
    LiftedStroke, LinearFit, Params, PreparedDeform, PreparedFit, Progress, Registry, Result, Rig, ScreenPlane, Stroke, Vec2, Vec3,
};
use sketchface_eval::Distortion;
use sketchface_lift::{DepthMode, Surface};

use crate::region_fit::RegionFit;
use crate::{Job, RegionJob, RegionResult};

/// Free-set factorisations kept per session, per generation (each ~n^2
/// doubles, n shapes: for ICT's 53, 2 x 2048 of them are ~90 MB).
const FACTOR_CACHE_CAPACITY: usize = 2048;

/// What the lifting BVH depends on: the rig and the lifting surface.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SurfaceKey {
    rig: usize,
    subset: Option<Vec<u32>>,
}

/// What the search's F1 depends on: the rig, the landmarks, the fit and
/// its parameters, and the image plane the search runs on.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchKey {
    rig: usize,
    landmarks: Vec<u32>,
    fit: String,
    f1_params: String,
    plane: Option<ScreenPlane>,
}

/// What F2's factorisation depends on: the rig, the deformer and its
/// parameters, the constrained vertices and the ROI.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct F2Key {
    rig: usize,
    deformer: String,
    constrained: Vec<u32>,
    roi: Option<Vec<u32>>,
    params: String,
}

/// Everything a session keeps between runs of the same rig.
#[derive(Default)]
pub struct Caches {
    /// The rig the caches belong to (held, so its address, which the keys
    /// use, cannot be reused by another rig).
    rig: Option<Arc<Rig>>,
    surface: Option<(SurfaceKey, Arc<Surface>)>,
    search: Option<(SearchKey, SearchFit)>,
    f2: HashMap<F2Key, Box<dyn PreparedDeform>>,
    /// The ROI's edges the distortion measures, per ROI.
    edges: Option<(Option<Vec<u32>>, Arc<Edges>)>,
    /// Per region name, its last lifted stroke and what it was lifted
    /// from (an edit redraws one stroke; the others lift as before).
    lifted: HashMap<String, LiftedRegion>,
}

/// A mesh's edges, each once (`a < b`).
type Edges = Vec<(u32, u32)>;

/// A region's lifted stroke with what it was lifted from, and the stroke
/// as tidied with its notes.
type LiftedRegion = (LiftKey, (Stroke, Vec<String>), LiftedStroke);

/// Everything a region's lifted stroke depends on.
#[derive(Clone, Debug, PartialEq)]
pub struct LiftKey {
    surface: SurfaceKey,
    stroke: Stroke,
    notes: Vec<String>,
    chain: Vec<u32>,
    closed: bool,
    samples: usize,
    camera: Camera,
}

impl Caches {
    /// Drops everything when `rig` is another rig than the cached one.
    pub fn use_rig(&mut self, rig: &Arc<Rig>) {
        if !self.rig.as_ref().is_some_and(|r| Arc::ptr_eq(r, rig)) {
            *self = Self { rig: Some(rig.clone()), ..Self::default() };
        }
    }

    fn rig_key(&self) -> usize {
        self.rig.as_ref().map_or(0, |r| Arc::as_ptr(r) as usize)
    }
}

/// The strokes as the method uses them, one per (effective) region.
pub struct Lifted {
    /// Resampled and lifted onto the lifting surface.
    pub strokes: Vec<LiftedStroke>,
    /// As drawn, tidied (hooks, overshoots, gaps), with the notes of what
    /// was done.
    pub drawn: Vec<(Stroke, Vec<String>)>,
}

/// Lifts every region's stroke (tidied first: hooks dropped, for closed
/// chains an overshoot trimmed or a small gap closed, each decision noted).
///
/// # Errors
/// A region whose landmarks are not visible, or whose stroke cannot be
/// lifted.
pub fn lift(caches: &mut Caches, job: &Job, regions: &[RegionJob]) -> Result<Lifted> {
    let rig = &job.rig;
    let p0 = &rig.neutral.positions;
    let key = SurfaceKey { rig: caches.rig_key(), subset: job.lifting_surface.clone() };
    let surface = match &caches.surface {
        Some((k, s)) if *k == key => s.clone(),
        _ => {
            // On the welded surface, so a surface named by file vertices
            // keeps the triangles that use their split copies.
            let lifting = job.lifting_surface.as_ref().map(|s| rig.representatives(s));
            let s = Arc::new(Surface::new(p0, rig.method_topology().triangles(), lifting.as_deref())?);
            caches.surface = Some((key.clone(), s.clone()));
            s
        }
    };
    let mut strokes = Vec::with_capacity(regions.len());
    let mut drawn = Vec::with_capacity(regions.len());
    for r in regions {
        let lift_key = LiftKey {
            surface: key.clone(),
            stroke: r.stroke.clone(),
            notes: r.notes.clone(),
            chain: r.chain.vertices.clone(),
            closed: r.chain.closed,
            samples: job.samples,
            camera: job.camera.clone(),
        };
        if let Some((k, d, l)) = caches.lifted.get(&r.name)
            && *k == lift_key
        {
            drawn.push(d.clone());
            strokes.push(l.clone());
            continue;
        }
        let current: Vec<Vec3> = r.chain.vertices.iter().map(|&v| p0[v as usize]).collect();
        sketchface_lift::check_visible(&r.name, &job.camera, &current)?;
        let (stroke, mut notes) = sketchface_core::tidy::tidy_for_chain(&r.stroke, r.chain.closed);
        notes.splice(0..0, r.notes.iter().cloned());
        let closed = stroke.closed;
        let pixels = sketchface_core::sketch::resample(&stroke.points, closed, job.samples);
        let plane = sketchface_lift::fallback_plane(&job.camera, &current);
        let lifted = sketchface_lift::lift(&r.name, &surface, &job.camera, &pixels, closed, Some(plane))?;
        let misses = lifted.hit.iter().filter(|&&h| !h).count();
        if misses == lifted.hit.len() {
            // Off the surface but near the region (raised brows above a
            // fringe, a jaw dropped below the chin) lands on the plane; far
            // from it (a stroke in the image's corner) it is a mistake.
            let seen: Vec<sketchface_core::Vec2> = current.iter().map(|q| job.camera.project(q).0).collect();
            let (lo, hi) = seen.iter().fold((seen[0], seen[0]), |(lo, hi), q| (lo.inf(q), hi.sup(q)));
            let reach = 2.0 * (hi - lo).norm().max(1.0);
            let gap = pixels.iter().map(|q| (q - q.sup(&lo).inf(&hi)).norm()).fold(f64::INFINITY, f64::min);
            if gap > reach {
                return Err(Error::invalid(
                    format!("stroke for region `{}`", r.name),
                    format!(
                        "none of its {} points lies over the face, and it is {gap:.0} px from the region's landmarks on screen",
                        pixels.len()
                    ),
                    "draw the stroke over the face in the reference render (the job's camera and image size)",
                ));
            }
            notes.push(format!(
                "no point of the stroke lies over the lifting surface: its {misses} points are lifted onto the plane through the region's landmarks (facing the camera), and matched on the image"
            ));
        } else if 2 * misses > lifted.hit.len() {
            notes.push(format!(
                "{misses} of {} stroke points miss the lifting surface: they are lifted onto the plane through the region's landmarks",
                lifted.hit.len()
            ));
        }
        caches.lifted.insert(r.name.clone(), (lift_key, (stroke.clone(), notes.clone()), lifted.clone()));
        drawn.push((stroke, notes));
        strokes.push(lifted);
    }
    Ok(Lifted { strokes, drawn })
}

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

    fn span(&self, k: usize, r: &RegionJob) -> std::ops::Range<usize> {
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
    pub factors: Arc<Mutex<FactorCache>>,
    /// The first pass's searches, each with all it depended on beyond this
    /// fit ([`FirstSearch`]): an edit of one stroke leaves the first-pass
    /// problems of the regions before it unchanged, and those are not
    /// searched again.
    first_searches: Arc<Mutex<Vec<(FirstSearch, Correspondence)>>>,
    /// The last run's targets per region (index, name, first answer,
    /// final answer): the second pass's guesses.
    last_targets: Arc<Mutex<Vec<LastTargets>>>,
}

/// Everything a region's first-pass search (from scratch) depends on
/// besides the search's fit: the strategy and its parameters, the region,
/// its searched stroke and every landmark's held target. Equal keys are
/// the same problem, so the same answer (a strategy answers a problem, the
/// premise the second pass's skip rests on too).
#[derive(Clone, PartialEq)]
struct FirstSearch {
    region: usize,
    strategy: String,
    params: Params,
    name: String,
    chain: LandmarkSet,
    partial: bool,
    stroke: LiftedStroke,
    held: Vec<Vec3>,
    length_scale: f64,
}

/// A region's targets in the last run: its index and name, its first
/// answer, its final one.
type LastTargets = (usize, String, Vec<Vec3>, Vec<Vec3>);

/// First-pass searches kept: two jobs' worth of ICT's five regions.
const FIRST_SEARCHES_KEPT: usize = 10;

impl SearchFit {
    /// Where a world point is for the search: on the image plane, or itself.
    fn seen(&self, p: &Vec3) -> Vec3 {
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
    let joint: Arc<dyn PreparedFit> = Arc::from(fit.prepare(&FitSetup { rig, landmarks: all, targets, params: &job.f1_params })?);
    let lin = joint.linear().map(Arc::new);
    let factors = Arc::new(Mutex::new(FactorCache::new(FACTOR_CACHE_CAPACITY)));
    let found = SearchFit {
        plane,
        joint,
        lin,
        factors,
        first_searches: Arc::new(Mutex::new(Vec::new())),
        last_targets: Arc::new(Mutex::new(Vec::new())),
    };
    caches.search = Some((key, found.clone()));
    Ok(found)
}

/// Which stroke point each landmark goes to.
pub struct Assignment {
    /// Per landmark (all of them), where the search put it: on the image
    /// plane, or in 3D for the paper's modes.
    pub targets: Vec<Vec3>,
    /// Per landmark, that place's pixel.
    pub pixels: Vec<Vec2>,
    /// Each region's correspondence.
    pub found: Vec<Correspondence>,
    /// What the speculative passes did.
    pub speculation: crate::Speculation,
}

/// A lifted stroke as the search sees it: on the image plane when the
/// search runs there, else as lifted.
fn searched_stroke(fit: &SearchFit, l: &LiftedStroke) -> LiftedStroke {
    match &fit.plane {
        Some(plane) => LiftedStroke {
            pixels: l.pixels.clone(),
            points: l.pixels.iter().map(|q| plane.point(q)).collect(),
            hit: l.hit.clone(),
            closed: l.closed,
        },
        None => l.clone(),
    }
}

/// Each target's pixel: on the search's image plane, else through the
/// camera.
fn searched_pixels(job: &Job, fit: &SearchFit, targets: &[Vec3]) -> Vec<Vec2> {
    targets.iter().map(|p| fit.plane.as_ref().map_or_else(|| job.camera.project(p).0, |plane| plane.pixel(p))).collect()
}

/// Region `k`'s search, every other landmark held at `held`.
#[allow(clippy::too_many_arguments)]
fn search_region(
    strategy: &dyn CorrespondenceStrategy,
    job: &Job,
    regions: &[RegionJob],
    landmarks: &Landmarks,
    fit: &SearchFit,
    stroke: &LiftedStroke,
    k: usize,
    held: &[Vec3],
    start: Start<'_>,
) -> Result<Correspondence> {
    let p0 = &job.rig.neutral.positions;
    let r = &regions[k];
    let region_fit =
        RegionFit::new(fit.joint.as_ref(), fit.lin.as_deref(), landmarks.offsets[k], r.chain.vertices.len(), held, fit.factors.clone());
    let positions: Vec<Vec3> = r.chain.vertices.iter().map(|&v| fit.seen(&p0[v as usize])).collect();
    let problem = CorrespondenceProblem {
        region: &r.name,
        chain: &r.chain,
        chain_positions: &positions,
        stroke,
        fit: &region_fit,
        params: &job.strategy_params,
        length_scale: job.rig.length_scale(),
        ends_pinned: r.partial,
    };
    match start {
        Start::Scratch => strategy.correspond(&problem),
        Start::Again(p) => strategy.correspond_again(&problem, p),
        Start::Near(p) => strategy.correspond_near(&problem, p),
    }
}

/// Whether a region (its landmarks `span`) holds every other landmark
/// where it held them before (`seen`): its search again would find the
/// same answer.
fn holds_as_before(span: std::ops::Range<usize>, seen: &[Vec3], held: &[Vec3]) -> bool {
    (0..held.len()).all(|i| span.contains(&i) || seen[i] == held[i])
}

/// What a region's turn in a pass came to.
enum Step {
    /// Its second search would hold what its first held: not searched.
    Skipped,
    /// The same first-pass problem as a kept search: its answer.
    Kept(Correspondence),
    /// Searched; in the first pass, with the problem to keep it under.
    Searched(Correspondence, Option<Box<FirstSearch>>),
}

/// Where a region's search starts.
#[derive(Clone, Copy)]
enum Start<'a> {
    Scratch,
    /// The same stroke's earlier answer (the second pass).
    Again(&'a Correspondence),
    /// The answer on the stroke a moment ago (a preview).
    Near(&'a Correspondence),
}

/// The correspondence search, two passes over the regions, each with the
/// others held at their current targets. A region's second search is
/// skipped when the targets it holds are those of its first (one region,
/// or nothing else moved): it would find the same answer. With
/// `speculative`, regions run speculatively in parallel
/// ([`crate::Session::set_speculative`]), with the same answers.
///
/// # Errors
/// A strategy's error, or [`Error::Cancelled`].
#[allow(clippy::too_many_arguments)]
pub fn correspond(
    strategy: &dyn CorrespondenceStrategy,
    job: &Job,
    regions: &[RegionJob],
    landmarks: &Landmarks,
    fit: &SearchFit,
    lifted: &Lifted,
    progress: &dyn Progress,
    speculative: bool,
) -> Result<Assignment> {
    let p0 = &job.rig.neutral.positions;
    let strokes: Vec<LiftedStroke> = lifted.strokes.iter().map(|l| searched_stroke(fit, l)).collect();
    let mut targets: Vec<Vec3> = landmarks.all.iter().map(|&v| fit.seen(&p0[v as usize])).collect();
    let mut found: Vec<Option<Correspondence>> = vec![None; regions.len()];
    let mut seen_at: Vec<Vec<Vec3>> = vec![Vec::new(); regions.len()];
    let mut speculation = crate::Speculation::default();
    let mut first_answers: Vec<Vec<Vec3>> = Vec::new();
    // One region's search, the others held at `held`.
    // The second pass starts each region from its first pass's answer
    // (`CorrespondenceStrategy::correspond_again`).
    let search = |k: usize, held: &[Vec3], previous: Option<&Correspondence>| {
        search_region(strategy, job, regions, landmarks, fit, &strokes[k], k, held, previous.map_or(Start::Scratch, Start::Again))
    };
    for pass in 0..2 {
        if job.regions_jacobi {
            // Every region against the previous pass's targets, on the
            // rayon pool.
            use rayon::prelude::*;
            let held = targets.clone();
            let todo: Vec<usize> = (0..regions.len())
                .filter(|&k| {
                    let span = landmarks.span(k, &regions[k]);
                    pass == 0 || !holds_as_before(span, &seen_at[k], &held)
                })
                .collect();
            let earlier = found.clone();
            let results: Vec<(usize, Result<Correspondence>)> =
                todo.par_iter().map(|&k| (k, search(k, &held, earlier[k].as_ref()))).collect();
            for (k, c) in results {
                let c = c?;
                targets[landmarks.span(k, &regions[k])].copy_from_slice(&c.targets);
                seen_at[k] = held.clone();
                found[k] = Some(c);
            }
        } else {
            // In turn (Gauss-Seidel), each region against the targets the
            // regions before it just chose, but run speculatively: the
            // regions after one whose answer is known search at once, on
            // the rayon pool, against a guess of what the regions between
            // will choose (in the first pass, what they chose in the last
            // run, kept with their searches; in the second, their first
            // answers, which the second pass mostly keeps). A guessed
            // search is taken only when the targets it held are, exactly,
            // those the regions before it then chose, so every answer is
            // the sequential one's; where a guess was wrong, the regions
            // from there search again.
            let n = regions.len();
            // (Guesses only when speculating.)
            let guesses: Vec<Option<Vec<Vec3>>> = (0..if speculative { n } else { 0 })
                .map(|k| {
                    if pass == 0 {
                        let m = fit.first_searches.lock().ok()?;
                        m.iter().find(|(x, _)| x.region == k && x.name == regions[k].name).map(|(_, c)| c.targets.clone())
                    } else {
                        // What the last run's second pass chose for it
                        // when its first answer is the last run's (an
                        // edit of another stroke mostly leaves it), else
                        // its first answer.
                        let span = landmarks.span(k, &regions[k]);
                        let first = &targets[span.clone()];
                        let last = fit.last_targets.lock().ok().and_then(|m| {
                            m.iter()
                                .find(|(i, name, f, _)| *i == k && *name == regions[k].name && f.as_slice() == first)
                                .map(|(_, _, _, t)| t.clone())
                        });
                        Some(last.unwrap_or_else(|| targets[span].to_vec()))
                    }
                })
                .collect();
            // Region `k` against `held`: skipped (its second search would
            // hold what its first held), kept (the same first-pass problem
            // as a kept search), or searched.
            let attempt = |k: usize, held: &[Vec3], seen_at: &[Vec<Vec3>], found: &[Option<Correspondence>]| -> Result<Step> {
                let span = landmarks.span(k, &regions[k]);
                if pass == 1 {
                    if holds_as_before(span, &seen_at[k], held) {
                        return Ok(Step::Skipped);
                    }
                    return Ok(Step::Searched(search(k, held, found[k].as_ref())?, None));
                }
                let r = &regions[k];
                let key = FirstSearch {
                    region: k,
                    strategy: job.strategy.clone(),
                    params: job.strategy_params.clone(),
                    name: r.name.clone(),
                    chain: r.chain.clone(),
                    partial: r.partial,
                    stroke: strokes[k].clone(),
                    held: held.to_vec(),
                    length_scale: job.rig.length_scale(),
                };
                let kept = fit.first_searches.lock().ok().and_then(|m| m.iter().find(|(x, _)| *x == key).map(|(_, c)| c.clone()));
                Ok(match kept {
                    Some(c) => Step::Kept(c),
                    None => Step::Searched(search(k, held, None)?, Some(Box::new(key))),
                })
            };
            // The first pass's region `k` may be the edited one, whose new
            // answer the regions after it build on: it goes alone, then
            // the regions after it together; the second pass's regions go
            // together from the start.
            let mut speculate = speculative && pass == 1;
            let mut k = 0;
            while k < n {
                let mut batch: Vec<(usize, Vec<Vec3>)> = vec![(k, targets.clone())];
                let mut kept_alone = false;
                if speculate {
                    let mut guessed = targets.clone();
                    for j in k + 1..n {
                        let Some(g) = &guesses[j - 1] else { break };
                        guessed[landmarks.span(j - 1, &regions[j - 1])].copy_from_slice(g);
                        batch.push((j, guessed.clone()));
                    }
                }
                let steps: Vec<Result<Step>> = if batch.len() == 1 {
                    let step = attempt(k, &batch[0].1, &seen_at, &found);
                    // Alone, the first pass goes on in turn while a kept
                    // search answers (the regions before an edited one):
                    // the first region searched is the one the regions
                    // after it must see.
                    kept_alone = pass == 0 && matches!(step, Ok(Step::Kept(_)));
                    vec![step]
                } else {
                    use rayon::prelude::*;
                    batch.par_iter().map(|(j, held)| attempt(*j, held, &seen_at, &found)).collect()
                };
                let guessed = batch.len() - 1;
                for (at, ((j, held), step)) in batch.into_iter().zip(steps).enumerate() {
                    if at > 0 && held != targets {
                        // A guess was wrong: region `j` goes on from the
                        // targets the regions before it chose.
                        speculation.wasted += guessed + 1 - at;
                        break;
                    }
                    if at > 0 {
                        speculation.taken += 1;
                    }
                    k = j + 1;
                    let c = match step? {
                        Step::Skipped => continue,
                        Step::Kept(c) => c,
                        Step::Searched(c, key) => {
                            if let (Some(key), Ok(mut m)) = (key, fit.first_searches.lock()) {
                                m.retain(|(x, _)| x.region != j || x.name != key.name);
                                if m.len() >= FIRST_SEARCHES_KEPT {
                                    m.remove(0);
                                }
                                m.push((*key, c.clone()));
                            }
                            c
                        }
                    };
                    targets[landmarks.span(j, &regions[j])].copy_from_slice(&c.targets);
                    seen_at[j] = held;
                    found[j] = Some(c);
                }
                speculate = speculative && (pass == 1 || !speculate);
                if pass == 0 && kept_alone {
                    speculate = false;
                }
            }
        }
        if speculative && pass == 0 {
            first_answers = regions.iter().enumerate().map(|(k, r)| targets[landmarks.span(k, r)].to_vec()).collect();
        }
        if progress.cancelled() {
            return Err(Error::Cancelled);
        }
    }
    if speculative && let Ok(mut m) = fit.last_targets.lock() {
        *m = regions
            .iter()
            .enumerate()
            .filter_map(|(k, r)| Some((k, r.name.clone(), first_answers.get(k)?.clone(), targets[landmarks.span(k, r)].to_vec())))
            .collect();
    }
    let pixels = searched_pixels(job, fit, &targets);
    let found =
        found.into_iter().collect::<Option<Vec<_>>>().ok_or_else(|| Error::invalid("job", "a region was not solved", "report this bug"))?;
    Ok(Assignment { targets, pixels, found, speculation })
}

/// A preview's search: region `k` searched once, started from what `held`
/// (an earlier run's search) found for it, every other region held at
/// what `held` found for it.
///
/// # Errors
/// The strategy's error.
#[allow(clippy::too_many_arguments)]
pub fn correspond_one(
    strategy: &dyn CorrespondenceStrategy,
    job: &Job,
    regions: &[RegionJob],
    landmarks: &Landmarks,
    fit: &SearchFit,
    lifted: &Lifted,
    k: usize,
    held: &crate::HeldSearch,
) -> Result<Assignment> {
    let mut targets = held.targets.clone();
    // The drawn stroke moves a little between previews: the search starts
    // again from what the held search found for this region (a strategy
    // without `correspond_again` searches from scratch). The full job on
    // release searches as `run` does.
    let stroke = searched_stroke(fit, &lifted.strokes[k]);
    let start = held.found.get(k).map_or(Start::Scratch, Start::Near);
    let c = search_region(strategy, job, regions, landmarks, fit, &stroke, k, &targets, start)?;
    targets[landmarks.span(k, &regions[k])].copy_from_slice(&c.targets);
    let mut found = held.found.clone();
    found[k] = c;
    let pixels = searched_pixels(job, fit, &targets);
    Ok(Assignment { targets, pixels, found, speculation: crate::Speculation::default() })
}

/// F1's answer and the targets F2 pins the landmarks to.
pub struct F1 {
    pub weights: Vec<f64>,
    /// `B_tmp`.
    pub positions: Vec<Vec3>,
    /// Per landmark, the 3D point F2 pins it to.
    pub f2_targets: Vec<Vec3>,
    /// Per landmark, that point's pixel on its stroke.
    pub pixels: Vec<Vec2>,
}

/// F1 for the assignment. With rays (default) each landmark is held to the
/// camera ray through its pixel and F1 decides depth; with `settle`, each
/// landmark is then pinned where it meets its stroke with the least motion
/// (bunched ones spread to `min_gap` of their share),
/// at the point of its ray nearest `B_tmp`. The paper's modes fit the 3D
/// targets (lifted onto the neutral, or lifted again onto F1's result).
///
/// # Errors
/// When F1 fails (non-finite targets) or a surface cannot be built.
#[allow(clippy::too_many_arguments)]
pub fn f1(
    job: &Job,
    f: &dyn Fit,
    regions: &[RegionJob],
    landmarks: &Landmarks,
    fit: &SearchFit,
    lifted: &Lifted,
    assignment: &Assignment,
) -> Result<F1> {
    let rig = &job.rig;
    let all = &landmarks.all;
    let targets = &assignment.targets;
    let mut pixels = assignment.pixels.clone();
    // Rays evaluate B_tmp on the way (the other modes below).
    let mut evaluated: Option<Vec<Vec3>> = None;
    let (weights, f2_targets) = match job.depth {
        DepthMode::Rays => {
            let rays_of =
                |px: &[Vec2]| -> (Vec<Vec3>, Vec<Vec3>) { px.iter().map(|q| job.camera.ray(q)).map(|r| (r.origin, r.direction)).unzip() };
            let (origins, dirs) = rays_of(&pixels);
            let targets = FitTargets::Rays { origins: &origins, directions: &dirs };
            let rays = f.prepare(&FitSetup { rig, landmarks: all, targets, params: &job.f1_params })?;
            let w = rays.solve(&vec![Vec3::zeros(); all.len()], None)?;
            let tmp = rig.evaluate(&w);
            if job.settle {
                for (k, r) in regions.iter().enumerate() {
                    let c = &assignment.found[k];
                    let seen: Vec<Vec2> = r.chain.vertices.iter().map(|&v| job.camera.project(&tmp[v as usize]).0).collect();
                    let l = &lifted.strokes[k];
                    let (_, px) =
                        sketchface_correspond::settle_spaced(&l.pixels, l.closed, &c.stroke_positions, &seen, r.partial, job.min_gap);
                    pixels[landmarks.offsets[k]..landmarks.offsets[k] + px.len()].copy_from_slice(&px);
                }
            }
            let (origins, dirs) = rays_of(&pixels);
            // Each landmark goes to the point of its ray nearest to B_tmp.
            let pinned =
                all.iter().enumerate().map(|(k, &v)| origins[k] + dirs[k] * (tmp[v as usize] - origins[k]).dot(&dirs[k])).collect();
            evaluated = Some(tmp);
            (w, pinned)
        }
        DepthMode::Neutral => (fit.joint.solve(targets, None)?, targets.clone()),
        DepthMode::Relift => {
            let mut w = fit.joint.solve(targets, None)?;
            let mut t3 = targets.clone();
            for _ in 0..2 {
                let tmp = rig.evaluate(&w);
                let lifting = job.lifting_surface.as_ref().map(|s| rig.representatives(s));
                let s = Surface::new(&tmp, rig.method_topology().triangles(), lifting.as_deref())?;
                t3 = t3.iter().map(|p| s.cast(&job.camera.ray(&job.camera.project(p).0)).map_or(*p, |h| h.point)).collect();
                w = fit.joint.solve(&t3, None)?;
            }
            (w, t3)
        }
    };
    let positions = evaluated.unwrap_or_else(|| rig.evaluate(&weights));
    Ok(F1 { weights, positions, f2_targets, pixels })
}

/// F2's answer.
pub struct F2 {
    pub positions: Vec<Vec3>,
    /// Whether the factorisation came from the cache.
    pub cached: bool,
    pub prepare_ms: f64,
    pub solve_ms: f64,
}

/// F2 from `B_tmp`, prepared once per rig, deformer, parameters,
/// constrained set and ROI.
///
/// # Errors
/// An unknown deformer, or one that cannot prepare or solve.
pub fn f2(caches: &mut Caches, registry: &Registry, job: &Job, landmarks: &Landmarks, f1: &F1) -> Result<F2> {
    let t = Instant::now();
    let key = F2Key {
        rig: caches.rig_key(),
        deformer: job.deformer.clone(),
        constrained: landmarks.all.clone(),
        roi: job.roi.clone(),
        params: serde_json::to_string(&job.deformer_params).unwrap_or_default(),
    };
    let cached = caches.f2.contains_key(&key);
    if !cached {
        let deformer = registry.deformer(&job.deformer)?;
        let setup = DeformSetup { rig: &job.rig, constrained: &landmarks.all, roi: job.roi.as_deref(), params: &job.deformer_params };
        caches.f2.insert(key.clone(), deformer.prepare(&setup)?);
    }
    let prepare_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let prepared = caches.f2.get(&key).ok_or_else(|| Error::invalid("job", "F2 was not prepared", "report this bug"))?;
    let mut positions = if job.preview_of.is_some() {
        prepared.solve_preview(&f1.positions, &f1.f2_targets, Some(&f1.weights))?.positions
    } else {
        prepared.solve(&f1.positions, &f1.f2_targets, Some(&f1.weights))?.positions
    };
    if job.repair > 0 {
        repair_folds(job, landmarks, f1, &mut positions)?;
    }
    Ok(F2 { positions, cached, prepare_ms, solve_ms: t.elapsed().as_secs_f64() * 1e3 })
}

/// [`Job::repair`]: F2's folds against F1 repaired on the method's
/// (welded) mesh, inside the ROI, landmarks held; copies follow. A
/// preview tries the narrowest patch only (2 rings: what mends most
/// folds, BENCHMARKS.md) with 3 ARAP steps rather than 10 (the same folds
/// on the truth set), so a fold nothing mends does not slow the drag.
fn repair_folds(job: &Job, landmarks: &Landmarks, f1: &F1, positions: &mut [Vec3]) -> Result<()> {
    let rig = &job.rig;
    let roi = job.roi.as_ref().map(|r| rig.representatives(r));
    let mut movable = sketchface_geometry::vertex_mask(positions.len(), roi.as_deref());
    for &v in &landmarks.all {
        if let Some(m) = movable.get_mut(rig.representative(v) as usize) {
            *m = false;
        }
    }
    sketchface_geometry::fold_repair::repair_folds(
        "F2's fold repair",
        rig.method_topology(),
        &rig.neutral.positions,
        &f1.positions,
        positions,
        &movable,
        if job.preview_of.is_some() { job.repair.min(2) } else { job.repair },
        if job.preview_of.is_some() { 3 } else { 10 },
    )?;
    rig.spread_to_copies(positions);
    Ok(())
}

/// Per region, the paper's measure and the chain/stroke distances for F1
/// alone and for the result; the mesh's distortion against `B_tmp`.
///
/// # Errors
/// None in practice (kept for stages that may fail).
#[allow(clippy::too_many_arguments)]
pub fn metrics(
    caches: &mut Caches,
    job: &Job,
    regions: &[RegionJob],
    landmarks: &Landmarks,
    lifted: Lifted,
    assignment: Assignment,
    f1: &F1,
    positions: &[Vec3],
) -> Result<(Vec<RegionResult>, Distortion)> {
    let rig = &job.rig;
    let mut out = Vec::with_capacity(regions.len());
    let Lifted { strokes, drawn } = lifted;
    for (k, ((r, c), (stroke, notes))) in regions.iter().zip(assignment.found).zip(drawn).enumerate() {
        let span = landmarks.span(k, r);
        let pixels = &f1.pixels[span.clone()];
        let at = |pos: &[Vec3]| -> Vec<Vec3> { r.chain.vertices.iter().map(|&v| pos[v as usize]).collect() };
        let metric =
            |pos: &[Vec3]| sketchface_eval::region_metrics(&job.camera, &at(pos), r.chain.closed, pixels, &stroke.points, stroke.closed);
        out.push(RegionResult {
            name: r.name.clone(),
            correspondence_energy: c.energy / rig.length_scale().powi(2),
            candidates: c.candidates,
            f1: metric(&f1.positions),
            result: metric(positions),
            stroke_notes: notes,
            stroke_hits: strokes[k].hit.iter().filter(|&&h| h).count(),
            stroke_samples: strokes[k].hit.len(),
            // The 3D points F2 pinned the landmarks to.
            targets: f1.f2_targets[span].to_vec(),
        });
    }
    let edges = match &caches.edges {
        Some((roi, edges)) if *roi == job.roi => Arc::clone(edges),
        _ => {
            let edges = Arc::new(sketchface_eval::roi_edges(&rig.neutral.topology, positions.len(), job.roi.as_deref()));
            caches.edges = Some((job.roi.clone(), Arc::clone(&edges)));
            edges
        }
    };
    let distortion = sketchface_eval::distortion_over(
        &rig.neutral.topology,
        &edges,
        Some(&rig.neutral.positions),
        &f1.positions,
        positions,
        job.roi.as_deref(),
    );
    Ok((out, distortion))
}
