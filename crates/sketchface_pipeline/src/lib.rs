//! The method as a product: a [`Job`] (rig, camera, regions with their
//! strokes, strategies) runs through lift -> correspond -> F1 -> F2 into a
//! [`JobResult`] (`sketchface_outputs` writes it). A [`Session`] keeps what can
//! be reused between runs (the lifting BVH, the prepared F2 factorisation),
//! so a changed stroke re-runs only what depends on it.
//!
//! Several regions are solved jointly (paper section 3.4): one F1 and one F2
//! over the union of all landmarks; each region's correspondence is searched
//! with the other regions' targets held (two passes).

pub mod demo;
pub mod partial;
mod region_fit;
pub mod report;
pub mod stages;
pub mod testing;

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;
use sketchface_core::{
    Camera, CorrespondenceStrategy, Deformer, Error, Fit, LandmarkSet, Params, Progress, ProgressEvent, Registry, Result, Rig, Stroke, Vec3,
};
use sketchface_eval::{Distortion, RegionMetrics};
use sketchface_lift::DepthMode;

/// One region of a job: its landmark chain and the artist's stroke.
/// The most stroke samples a job may ask for (the default is 240; a
/// stroke's pixels are rarely more than a few thousand).
pub const MAX_SAMPLES: usize = 20_000;

#[derive(Clone, Debug)]
pub struct RegionJob {
    pub name: String,
    pub chain: LandmarkSet,
    pub stroke: Stroke,
    /// What was done to the strokes as read (several joined into this one).
    pub notes: Vec<String>,
    /// The stroke covers part of the feature (only the upper lip, the outer
    /// half of a brow): it constrains the part of the chain between the
    /// landmarks nearest its ends, and the rest follows F1 (or stays, with
    /// [`Job::rest_stays`]).
    pub partial: bool,
}

/// [`Job::min_gap`]'s default: a stroke drawn 0.7x the size of the eyes
/// settled every landmark past each eye's corners onto the corner (gaps of
/// a tenth to a third of their share) and F2 folded 99 triangles there; at
/// 0.7 it folds 7, and no example within the shapes' reach changes by more
/// than 1e-4 cm (BENCHMARKS.md, issue 19).
pub const DEFAULT_MIN_GAP: f64 = 0.7;

/// [`Job::repair`]'s default: patches around F2's folds grow 2, 4 and 8
/// rings (BENCHMARKS.md, issue 19).
pub const DEFAULT_REPAIR: usize = 8;

/// Everything one run needs.
#[derive(Clone)]
pub struct Job {
    pub rig: Arc<Rig>,
    pub camera: Camera,
    pub regions: Vec<RegionJob>,
    /// Vertices strokes lift onto (e.g. the face skin); `None`: all.
    pub lifting_surface: Option<Vec<u32>>,
    /// F2's region of interest; `None`: the whole mesh.
    pub roi: Option<Vec<u32>>,
    /// Correspondence strategy id and parameters.
    pub strategy: String,
    pub strategy_params: Params,
    /// F1: the landmark fit's id (`fit.dmb`) and parameters.
    pub fit: String,
    pub f1_params: Params,
    /// F2 deformer id and parameters.
    pub deformer: String,
    pub deformer_params: Params,
    /// How target depth is decided (default: rays).
    pub depth: DepthMode,
    /// Samples each stroke is resampled to.
    pub samples: usize,
    /// With rays: F2 pins each landmark to the stroke point nearest F1's
    /// landmark (within its share of the stroke, order kept), so F2 moves
    /// the least that meets the stroke (default true; false pins the
    /// search's assignment, as the paper).
    pub settle: bool,
    /// With `settle`: no two neighbouring landmarks settle closer along
    /// the stroke than this share of their gap under F1 (scaled by how
    /// much the chain as a whole shrinks onto the stroke); bunched ones
    /// slide apart along it ([`sketchface_correspond::settle_spaced`];
    /// default [`DEFAULT_MIN_GAP`], 0: off).
    pub min_gap: f64,
    /// After F2, each triangle it folds against F1 is repaired locally: a
    /// patch around it, up to this many rings wide, made as rigid as
    /// possible against F1 with its rim and landmarks held, kept where it
    /// folds fewer ([`sketchface_geometry::fold_repair`]; default
    /// [`DEFAULT_REPAIR`], 0: off).
    pub repair: usize,
    /// With rays: search correspondences on the image plane (default true);
    /// false searches the lifted 3D strokes, as the paper.
    pub search_on_screen: bool,
    /// For partial strokes: the landmarks a stroke does not cover stay
    /// where they are seen (true) or follow F1 (false, default).
    pub rest_stays: bool,
    /// Each pass of the correspondence search runs every region against
    /// the previous pass's targets, regions in parallel (Jacobi), instead
    /// of each against the targets the regions before it just chose
    /// (Gauss-Seidel, default false).
    pub regions_jacobi: bool,
    /// A preview of one region being drawn: only the region named here is
    /// searched (once), the others keep what an earlier run's search found
    /// for them. Ignored (the whole search runs) when that search was for
    /// other regions or chains, or the job has partial strokes.
    pub preview_of: Option<(String, Arc<HeldSearch>)>,
    /// The weights the strokes were drawn from, when known (`truth.json`
    /// beside a job script): the report then measures the face error.
    pub truth: Option<Vec<f64>>,
}

impl Job {
    /// A job with the defaults: `correspond.refine`, `fit.dmb`, `deform.lse`, rays, 240
    /// samples per stroke, no regions yet.
    pub fn new(rig: Arc<Rig>, camera: Camera) -> Self {
        Self {
            rig,
            camera,
            regions: Vec::new(),
            lifting_surface: None,
            roi: None,
            strategy: "correspond.refine".into(),
            strategy_params: Params::new(),
            fit: "fit.dmb".into(),
            f1_params: Params::new(),
            deformer: "deform.lse".into(),
            deformer_params: Params::new(),
            depth: DepthMode::Rays,
            samples: 240,
            settle: true,
            min_gap: DEFAULT_MIN_GAP,
            repair: DEFAULT_REPAIR,
            search_on_screen: true,
            rest_stays: false,
            regions_jacobi: false,
            preview_of: None,
            truth: None,
        }
    }
}

impl Job {
    /// The same job on the rig scaled by `factor` about the origin and
    /// moved by `translation` ([`Rig::transformed`]), with the camera moved
    /// alike, so every stroke pixel sees the same point of the face. The
    /// method is unit-free: the result is this job's, scaled and moved.
    ///
    /// # Errors
    /// [`Error::Invalid`] for a factor that is not finite and positive.
    pub fn transformed(&self, factor: f64, translation: Vec3) -> Result<Self> {
        let rig = Arc::new(self.rig.transformed(factor, translation)?);
        let mut camera = self.camera.clone();
        camera.eye = camera.eye * factor + translation;
        camera.target = camera.target * factor + translation;
        if let sketchface_core::Projection::Orthographic { height } = &mut camera.projection {
            *height *= factor;
        }
        Ok(Self { rig, camera, ..self.clone() })
    }
}

/// What a region came to.
#[derive(Clone, Debug, Serialize)]
pub struct RegionResult {
    pub name: String,
    /// Eq. 2 energy of the chosen correspondence, over the rig's length
    /// scale squared (unit-free; on ICT in centimetres, cm^2).
    pub correspondence_energy: f64,
    /// Candidates the strategy scored.
    pub candidates: usize,
    /// Metrics of F1 alone and of the final result, in pixels.
    pub f1: RegionMetrics,
    pub result: RegionMetrics,
    /// What was done to the stroke as drawn (strokes joined, a hook
    /// ignored, an overshoot trimmed, a gap closed).
    pub stroke_notes: Vec<String>,
    /// Stroke samples that hit the lifting surface.
    pub stroke_hits: usize,
    pub stroke_samples: usize,
    #[serde(skip)]
    pub targets: Vec<Vec3>,
}

/// Wall time of each stage, in milliseconds.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Timings {
    pub lift_ms: f64,
    pub correspond_ms: f64,
    pub f1_ms: f64,
    /// Settling the landmarks on their strokes after F1.
    pub settle_ms: f64,
    pub f2_prepare_ms: f64,
    pub f2_solve_ms: f64,
    pub metrics_ms: f64,
    pub total_ms: f64,
}

/// What a run's correspondence search found, for a preview that searches
/// one region again with the others held ([`Job::preview_of`]).
#[derive(Clone, Debug)]
pub struct HeldSearch {
    /// The regions' names and chain lengths it was found for.
    pub regions: Vec<(String, usize)>,
    /// Per landmark, in the search's space.
    pub targets: Vec<Vec3>,
    /// Each region's correspondence.
    pub found: Vec<sketchface_core::Correspondence>,
}

/// The result of a run.
#[derive(Clone, Debug)]
pub struct JobResult {
    pub weights: Vec<f64>,
    /// `B_tmp = B(w)`.
    pub f1_positions: Vec<Vec3>,
    /// The final mesh.
    pub positions: Vec<Vec3>,
    pub regions: Vec<RegionResult>,
    /// Final mesh against `B_tmp` inside the ROI.
    pub distortion: Distortion,
    pub timings: Timings,
    /// Whether F2's factorisation came from the session cache.
    pub f2_cached: bool,
    /// What the search found (for previews of one region).
    pub search: Option<Arc<HeldSearch>>,
}

impl JobResult {
    /// Per region, the triangles F2 folded against F1 nearest to it (by
    /// the distance from the triangle's centre to the region's chain, on
    /// F1's mesh); regions without folds left out.
    pub fn folds_by_region(&self, job: &Job) -> Vec<(String, usize)> {
        let tris = job.rig.neutral.topology.triangles();
        let p = &self.f1_positions;
        let mut counts = vec![0usize; job.regions.len()];
        for &t in &self.distortion.folded {
            let Some(tri) = tris.get(t as usize) else { continue };
            let centre = tri.iter().map(|&v| p[v as usize]).sum::<Vec3>() / 3.0;
            let nearest = job
                .regions
                .iter()
                .map(|r| r.chain.vertices.iter().map(|&v| (p[v as usize] - centre).norm_squared()).fold(f64::INFINITY, f64::min))
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(k, _)| k);
            if let Some(k) = nearest {
                counts[k] += 1;
            }
        }
        job.regions.iter().zip(counts).filter(|(_, c)| *c > 0).map(|(r, c)| (r.name.clone(), c)).collect()
    }

    /// A warning when F2 folded triangles against F1, naming the regions
    /// nearest the folds; `None` when it folded none.
    pub fn fold_warning(&self, job: &Job) -> Option<String> {
        let by = self.folds_by_region(job);
        if by.is_empty() {
            return None;
        }
        let total: usize = by.iter().map(|(_, c)| c).sum();
        let list: Vec<String> = by.iter().map(|(n, c)| format!("{c} near {n}")).collect();
        Some(format!(
            "warning: F2 folded {total} triangle{} against F1 ({}); report.png marks them in red. Redraw the stroke nearer what the face can do, or try `deformer: \"deform.arap\"`",
            if total == 1 { "" } else { "s" },
            list.join(", ")
        ))
    }
}

/// Reusable state between runs of the same rig.
pub struct Session {
    registry: Registry,
    /// Everything a warm edit reuses, keyed by what it depends on.
    caches: stages::Caches,
    /// Whether the search's passes run regions speculatively in parallel
    /// ([`Session::set_speculative`]).
    speculative: bool,
    speculation: Speculation,
}

/// What the search's speculative passes did over a session's runs: region
/// searches run against guessed targets whose guess held (their answers
/// taken) and whose guess did not (searched again).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Speculation {
    pub taken: usize,
    pub wasted: usize,
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

impl Session {
    /// A session resolving strategies and deformers in `registry`.
    pub fn new(registry: Registry) -> Self {
        Self { registry, caches: stages::Caches::default(), speculative: false, speculation: Speculation::default() }
    }

    /// Whether each search pass runs the regions after one whose answer
    /// is known at once, on the rayon pool, against guessed targets (off
    /// by default). The answers are the same either way: a guessed search
    /// is taken only when its guess was exact. Measured on this project's
    /// 2-core machine (BENCHMARKS.md, issue 23) it is no faster: the
    /// searches slow each other by about 1.45x when two run at once, and
    /// the region edited is searched alone; it is here for machines with
    /// more cores, and for measuring.
    pub fn set_speculative(&mut self, on: bool) {
        self.speculative = on;
    }

    /// What the speculative passes did so far.
    pub fn speculation(&self) -> Speculation {
        self.speculation
    }

    fn check(job: &Job) -> Result<()> {
        if job.regions.is_empty() {
            return Err(Error::invalid("job", "no regions", "define at least one region with a stroke"));
        }
        let mut seen: HashMap<u32, &str> = HashMap::new();
        let mut names = std::collections::HashSet::new();
        for r in &job.regions {
            if !names.insert(r.name.as_str()) {
                return Err(Error::invalid("job", format!("two regions are named `{}`", r.name), "give each region its own name"));
            }
            r.chain.validate(&r.name, job.rig.vertex_count())?;
            r.stroke.validate(&format!("region `{}`", r.name))?;
            for &v in &r.chain.vertices {
                if let Some(other) = seen.insert(v, &r.name) {
                    return Err(Error::invalid(
                        "job",
                        format!("vertex {v} is in the chains of both `{other}` and `{}`", r.name),
                        "regions' landmark chains must not share vertices",
                    ));
                }
            }
        }
        job.camera.validate()?;
        for r in &job.regions {
            r.stroke.check_on_picture(job.camera.width, job.camera.height, &format!("region `{}`", r.name))?;
        }
        // (A stroke of billions of samples is a typo, and would exhaust
        // memory before anything could say so: found by fuzzing.)
        if !(4..=MAX_SAMPLES).contains(&job.samples) {
            return Err(Error::invalid(
                "job",
                format!("{} samples per stroke", job.samples),
                format!("use 4 to {MAX_SAMPLES} (default 240)"),
            ));
        }
        Ok(())
    }

    /// The job's three plugins, resolved once, and their parameters
    /// checked against what each declares, before any work.
    fn steps(&self, job: &Job) -> Result<Steps> {
        let steps = Steps {
            fit: self.registry.fit(&job.fit)?,
            strategy: self.registry.correspondence(&job.strategy)?,
            deformer: self.registry.deformer(&job.deformer)?,
        };
        job.f1_params.validate(steps.fit.id(), steps.fit.params())?;
        job.strategy_params.validate(steps.strategy.id(), steps.strategy.params())?;
        job.deformer_params.validate(steps.deformer.id(), steps.deformer.params())?;
        Ok(steps)
    }

    /// How the regions' searches go: a preview's one region when the job
    /// previews one and the held search was for these regions and chains,
    /// else all at once (Jacobi) or in turn.
    fn schedule<'j>(&self, job: &'j Job, regions: &[RegionJob]) -> stages::Schedule<'j> {
        let held = job.preview_of.as_ref().and_then(|(region, held)| {
            let same = regions.len() == job.regions.len()
                && regions.iter().map(|r| (r.name.clone(), r.chain.vertices.len())).eq(held.regions.iter().cloned());
            let k = regions.iter().position(|r| r.name == *region)?;
            same.then_some((k, held.as_ref()))
        });
        match held {
            Some((region, held)) => stages::Schedule::Preview { region, held },
            None if job.regions_jacobi => stages::Schedule::Jacobi,
            None => stages::Schedule::InTurn { speculative: self.speculative },
        }
    }

    /// Runs a job, a chain of typed stages (`stages`, a file each):
    /// `Lifted` → `SearchStrokes` → `Assignment` → `Fitted` (F1) →
    /// `Settled` → `Deformed` (F2) → `Measured`, and the result. What a warm
    /// edit reuses (the lifting BVH, every prepared F1, the search's fit
    /// and its factors, F2's factorisation) lives in [`stages::Caches`]
    /// under typed keys.
    ///
    /// # Errors
    /// Any stage's error, naming the region where one is at fault.
    pub fn run(&mut self, job: &Job, progress: &dyn Progress) -> Result<JobResult> {
        let t_total = Instant::now();
        Self::check(job)?;
        let Steps { fit, strategy, deformer } = self.steps(job)?;
        self.caches.use_rig(&job.rig);
        // Partial strokes cut their regions to what they cover.
        let (eff, still) = partial::effective_regions(&mut self.caches, job, fit.as_ref())?;
        let landmarks = stages::Landmarks::new(&eff, &still);
        let schedule = self.schedule(job, &eff);
        let caches = &mut self.caches;
        let mut run = Run { progress, timings: Timings::default(), last_ms: 0.0 };
        progress.event(ProgressEvent::Start { task: "sketch job".into(), total: 6 });

        let lifted = run.stage("lift", || stages::lift(caches, job, &eff))?;
        run.timings.lift_ms = run.last_ms;
        if progress.cancelled() {
            return Err(Error::Cancelled);
        }
        let (search, assignment) = run.stage("correspond", || {
            let search = stages::search_fit(caches, fit.as_ref(), job, &landmarks)?;
            let strokes = stages::SearchStrokes::of(&search, &lifted);
            let on =
                stages::Search { strategy: strategy.as_ref(), job, regions: &eff, landmarks: &landmarks, fit: &search, strokes: &strokes };
            let assignment = stages::assign(&on, schedule, progress)?;
            Ok((search, assignment))
        })?;
        run.timings.correspond_ms = run.last_ms;
        let fitted = run.stage("F1", || stages::fit(caches, fit.as_ref(), job, &landmarks, &search, &assignment))?;
        run.timings.f1_ms = run.last_ms;
        let settled = run.stage("settle", || Ok(stages::settle(job, &eff, &landmarks, &lifted, &assignment, &fitted)))?;
        run.timings.settle_ms = run.last_ms;
        let deformed = run.stage("F2", || stages::deform(caches, deformer.as_ref(), job, &landmarks, &fitted, &settled))?;
        (run.timings.f2_prepare_ms, run.timings.f2_solve_ms) = (deformed.prepare_ms, deformed.solve_ms);

        self.speculation.taken += assignment.speculation.taken;
        self.speculation.wasted += assignment.speculation.wasted;
        let held = Arc::new(HeldSearch {
            regions: eff.iter().map(|r| (r.name.clone(), r.chain.vertices.len())).collect(),
            targets: assignment.targets.clone(),
            found: assignment.found.clone(),
        });
        let values = stages::Stages { lifted, assignment, fitted: &fitted, settled: &settled, positions: &deformed.positions };
        let measured = run.stage("metrics", || Ok(stages::metrics(caches, job, &eff, &landmarks, values)))?;
        run.timings.metrics_ms = run.last_ms;
        run.timings.total_ms = ms(t_total);
        progress.event(ProgressEvent::Finish);
        sketchface_core::panic_report::leave();
        Ok(JobResult {
            weights: fitted.weights,
            f1_positions: fitted.positions,
            positions: deformed.positions,
            regions: measured.regions,
            distortion: measured.distortion,
            timings: run.timings,
            f2_cached: deformed.cached,
            search: Some(held),
        })
    }
}

/// The job's three plugins, as the run resolved them.
struct Steps {
    fit: Arc<dyn Fit>,
    strategy: Arc<dyn CorrespondenceStrategy>,
    deformer: Arc<dyn Deformer>,
}

/// A run's stages as they go: told to `progress`, named in a panic's
/// report, timed.
struct Run<'p> {
    progress: &'p dyn Progress,
    timings: Timings,
    /// The last stage's wall time, in milliseconds.
    last_ms: f64,
}

impl Run<'_> {
    #[track_caller]
    fn stage<T>(&mut self, name: &str, f: impl FnOnce() -> Result<T>) -> Result<T> {
        self.progress.event(ProgressEvent::Stage { name: name.into() });
        sketchface_core::panic_report::enter(name);
        let t = Instant::now();
        let out = f()?;
        self.last_ms = ms(t);
        self.progress.event(ProgressEvent::Advance { by: 1 });
        Ok(out)
    }
}

#[cfg(test)]
mod tests;
