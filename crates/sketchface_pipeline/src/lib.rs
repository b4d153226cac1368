//! The method as a product: a [`Job`] (rig, camera, regions with their
//! strokes, strategies) runs through lift -> correspond -> F1 -> F2, and
//! [`write_outputs`] writes what a studio uses. A [`Session`] keeps what can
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
pub mod testing;

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;
use sketchface_core::{
    Camera, Correspondence, CorrespondenceProblem, DeformSetup, Error, LandmarkSet, LiftedStroke, Params, PreparedDeform, Progress,
    ProgressEvent, Registry, Result, Rig, ScreenPlane, Stroke, Vec2, Vec3,
};
use sketchface_deform_dmb::{Dmb, DmbOptions};
use sketchface_eval::{Distortion, RegionMetrics};
use sketchface_lift::{DepthMode, Surface};

use region_fit::RegionFit;

/// One region of a job: its landmark chain and the artist's stroke.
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
    /// F1 (`deform.dmb`) parameters.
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
    /// With rays: search correspondences on the image plane (default true);
    /// false searches the lifted 3D strokes, as the paper.
    pub search_on_screen: bool,
    /// For partial strokes: the landmarks a stroke does not cover stay
    /// where they are seen (true) or follow F1 (false, default).
    pub rest_stays: bool,
    /// The weights the strokes were drawn from, when known (`truth.json`
    /// beside a job script): the report then measures the face error.
    pub truth: Option<Vec<f64>>,
}

impl Job {
    /// A job with the defaults: `correspond.refine`, `deform.lse`, rays, 240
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
            f1_params: Params::new(),
            deformer: "deform.lse".into(),
            deformer_params: Params::new(),
            depth: DepthMode::Rays,
            samples: 240,
            settle: true,
            search_on_screen: true,
            rest_stays: false,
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
    pub f2_prepare_ms: f64,
    pub f2_solve_ms: f64,
    pub metrics_ms: f64,
    pub total_ms: f64,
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
}

/// Reusable state between runs of the same rig.
pub struct Session {
    registry: Registry,
    /// The rig the caches below belong to (held, so its address, which the
    /// cache keys use, cannot be reused by another rig).
    rig: Option<Arc<Rig>>,
    surface: Option<(usize, Vec<u32>, Surface)>,
    f2: HashMap<String, Box<dyn PreparedDeform>>,
    /// The search's joint F1, its affine form, and the factorisations of its
    /// Hessian's free blocks (for the exact re-scoring), per rig, landmark
    /// set, F1 parameters and image plane.
    #[allow(clippy::type_complexity)]
    search_f1: Option<(String, Arc<Dmb>, Arc<sketchface_core::LinearFit>, Arc<std::sync::Mutex<sketchface_core::box_qp::FactorCache>>)>,
}

/// Free-set factorisations kept per session, per generation (each ~n^2
/// doubles, n shapes: for ICT's 53, 2 x 2048 of them are ~90 MB).
const FACTOR_CACHE_CAPACITY: usize = 2048;

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

impl Session {
    /// A session resolving strategies and deformers in `registry`.
    pub fn new(registry: Registry) -> Self {
        Self { registry, rig: None, surface: None, f2: HashMap::new(), search_f1: None }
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
        if job.samples < 4 {
            return Err(Error::invalid("job", format!("{} samples per stroke", job.samples), "use at least 4 (default 240)"));
        }
        Ok(())
    }

    /// Runs a job.
    ///
    /// # Errors
    /// Any stage's error, naming the region where one is at fault.
    pub fn run(&mut self, job: &Job, progress: &dyn Progress) -> Result<JobResult> {
        let t_total = Instant::now();
        Self::check(job)?;
        // Partial strokes cut their regions to what they cover.
        let (eff, still) = partial::effective_regions(job)?;
        let rig = &job.rig;
        if !self.rig.as_ref().is_some_and(|r| Arc::ptr_eq(r, rig)) {
            // Another rig: nothing cached applies.
            self.surface = None;
            self.f2.clear();
            self.search_f1 = None;
            self.rig = Some(rig.clone());
        }
        let p0 = &rig.neutral.positions;
        progress.event(ProgressEvent::Start { task: "sketch job".into(), total: 5 });
        let mut timings = Timings::default();

        // Lift.
        progress.event(ProgressEvent::Stage { name: "lift".into() });
        let t = Instant::now();
        let key = Arc::as_ptr(rig) as usize;
        let subset = job.lifting_surface.clone().unwrap_or_default();
        let fresh = !matches!(&self.surface, Some((k, s, _)) if *k == key && *s == subset);
        if fresh {
            // On the welded surface, so a surface named by file vertices
            // keeps the triangles that use their split copies.
            let lifting = job.lifting_surface.as_ref().map(|s| rig.representatives(s));
            let surface = Surface::new(p0, rig.method_topology().triangles(), lifting.as_deref())?;
            self.surface = Some((key, subset, surface));
        }
        let surface = &self.surface.as_ref().ok_or_else(|| Error::invalid("job", "no lifting surface", "report this bug"))?.2;
        let mut lifted = Vec::with_capacity(eff.len());
        // Strokes as hands draw them: hooks dropped; for closed chains an
        // overshoot trimmed or a small gap closed (each decision reported).
        let mut drawn: Vec<(Stroke, Vec<String>)> = Vec::with_capacity(eff.len());
        for r in &eff {
            let current: Vec<Vec3> = r.chain.vertices.iter().map(|&v| p0[v as usize]).collect();
            sketchface_lift::check_visible(&r.name, &job.camera, &current)?;
            let (stroke, mut notes) = sketchface_core::tidy::tidy_for_chain(&r.stroke, r.chain.closed);
            notes.splice(0..0, r.notes.iter().cloned());
            let closed = stroke.closed;
            let pixels = sketchface_core::sketch::resample(&stroke.points, closed, job.samples);
            drawn.push((stroke, notes));
            let plane = sketchface_lift::fallback_plane(&job.camera, &current);
            lifted.push(sketchface_lift::lift(&r.name, surface, &job.camera, &pixels, closed, Some(plane))?);
        }
        timings.lift_ms = ms(t);
        progress.event(ProgressEvent::Advance { by: 1 });
        if progress.cancelled() {
            return Err(Error::Cancelled);
        }

        // Correspond, two passes, the other regions held.
        progress.event(ProgressEvent::Stage { name: "correspond".into() });
        let t = Instant::now();
        let mut all: Vec<u32> = eff.iter().flat_map(|r| r.chain.vertices.iter().copied()).collect();
        // Held where they are seen: their targets never change.
        all.extend(&still);
        let offsets: Vec<usize> = eff
            .iter()
            .scan(0, |acc, r| {
                let o = *acc;
                *acc += r.chain.vertices.len();
                Some(o)
            })
            .collect();
        let options = DmbOptions::from_params(rig, &job.f1_params)?;
        // With F1 deciding depth (rays), the search runs on the image as a
        // plane in length units (`ScreenPlane`): stroke points carry no
        // depth the lifting guessed, and F1 sees each landmark through the
        // camera's projection linearised at the neutral face. The paper's
        // modes search the lifted 3D strokes.
        let screen = (job.depth == DepthMode::Rays && job.search_on_screen).then(|| {
            let depth = all.iter().map(|&v| job.camera.project(&p0[v as usize]).1).sum::<f64>() / all.len().max(1) as f64;
            ScreenPlane::new(&job.camera, depth)
        });
        // The search's F1, its affine form and its free-set factors depend
        // only on the rig, the landmarks, F1's parameters and the plane:
        // kept across runs (a warm edit reuses them).
        let f1_key = format!("{key}|{all:?}|{}|{:?}", serde_json::to_string(&job.f1_params).unwrap_or_default(), screen);
        let (joint, lin, factors) = match &self.search_f1 {
            Some((k, j, l, f)) if *k == f1_key => (j.clone(), l.clone(), f.clone()),
            _ => {
                let joint = Arc::new(match &screen {
                    Some(plane) => {
                        let maps: Vec<_> = all.iter().map(|&v| plane.linearised(&p0[v as usize])).collect();
                        Dmb::with_maps(rig, &all, &maps, options.clone())?
                    }
                    None => Dmb::new(rig, &all, options.clone())?,
                });
                let lin = Arc::new(joint.linear_fit(None));
                let f = Arc::new(std::sync::Mutex::new(sketchface_core::box_qp::FactorCache::new(FACTOR_CACHE_CAPACITY)));
                self.search_f1 = Some((f1_key, joint.clone(), lin.clone(), f.clone()));
                (joint, lin, f)
            }
        };
        let seen = |p: &Vec3| screen.as_ref().map_or(*p, |plane| plane.of_world(p));
        let search_strokes: Vec<LiftedStroke> = match &screen {
            Some(plane) => lifted
                .iter()
                .map(|l| LiftedStroke {
                    pixels: l.pixels.clone(),
                    points: l.pixels.iter().map(|q| plane.point(q)).collect(),
                    hit: l.hit.clone(),
                    closed: l.closed,
                })
                .collect(),
            None => lifted.clone(),
        };
        let strategy = self.registry.correspondence(&job.strategy)?;
        let mut targets: Vec<Vec3> = all.iter().map(|&v| seen(&p0[v as usize])).collect();
        let mut found: Vec<Option<Correspondence>> = vec![None; eff.len()];
        for _pass in 0..2 {
            for (k, r) in eff.iter().enumerate() {
                let n = r.chain.vertices.len();
                let fit = RegionFit::new(&joint, &lin, offsets[k], n, &targets, factors.clone());
                let positions: Vec<Vec3> = r.chain.vertices.iter().map(|&v| seen(&p0[v as usize])).collect();
                let problem = CorrespondenceProblem {
                    region: &r.name,
                    chain: &r.chain,
                    chain_positions: &positions,
                    stroke: &search_strokes[k],
                    fit: &fit,
                    params: &job.strategy_params,
                    length_scale: rig.length_scale(),
                    ends_pinned: r.partial,
                };
                let c = strategy.correspond(&problem)?;
                targets[offsets[k]..offsets[k] + n].copy_from_slice(&c.targets);
                found[k] = Some(c);
            }
            if progress.cancelled() {
                return Err(Error::Cancelled);
            }
        }
        // The pixel each landmark was assigned.
        let mut assigned: Vec<Vec2> =
            targets.iter().map(|p| screen.as_ref().map_or_else(|| job.camera.project(p).0, |plane| plane.pixel(p))).collect();
        timings.correspond_ms = ms(t);
        progress.event(ProgressEvent::Advance { by: 1 });

        // F1, and the targets F2 pins the landmarks to.
        progress.event(ProgressEvent::Stage { name: "F1".into() });
        let t = Instant::now();
        let (weights, f2_targets) = match job.depth {
            DepthMode::Rays => {
                let dirs: Vec<Vec3> = assigned.iter().map(|q| job.camera.ray(q).direction).collect();
                let origins: Vec<Vec3> = assigned.iter().map(|q| job.camera.ray(q).origin).collect();
                let rays = Dmb::with_rays(rig, &all, &origins, &dirs, options)?;
                let w = rays.solve(&vec![Vec3::zeros(); all.len()], None)?.weights;
                let tmp = rig.evaluate(&w);
                if job.settle {
                    for (k, r) in eff.iter().enumerate() {
                        let Some(c) = &found[k] else { continue };
                        let seen: Vec<Vec2> = r.chain.vertices.iter().map(|&v| job.camera.project(&tmp[v as usize]).0).collect();
                        let (_, px) =
                            sketchface_correspond::settle(&lifted[k].pixels, lifted[k].closed, &c.stroke_positions, &seen, r.partial);
                        assigned[offsets[k]..offsets[k] + px.len()].copy_from_slice(&px);
                    }
                }
                let dirs: Vec<Vec3> = assigned.iter().map(|q| job.camera.ray(q).direction).collect();
                let origins: Vec<Vec3> = assigned.iter().map(|q| job.camera.ray(q).origin).collect();
                // Each landmark goes to the point of its ray nearest to B_tmp.
                let pinned =
                    all.iter().enumerate().map(|(k, &v)| origins[k] + dirs[k] * (tmp[v as usize] - origins[k]).dot(&dirs[k])).collect();
                (w, pinned)
            }
            DepthMode::Neutral => (joint.solve(&targets, None)?.weights, targets.clone()),
            DepthMode::Relift => {
                let mut w = joint.solve(&targets, None)?.weights;
                let mut t3 = targets.clone();
                for _ in 0..2 {
                    let tmp = rig.evaluate(&w);
                    let lifting = job.lifting_surface.as_ref().map(|s| rig.representatives(s));
                    let s = Surface::new(&tmp, rig.method_topology().triangles(), lifting.as_deref())?;
                    t3 = t3.iter().map(|p| s.cast(&job.camera.ray(&job.camera.project(p).0)).map_or(*p, |h| h.point)).collect();
                    w = joint.solve(&t3, None)?.weights;
                }
                (w, t3)
            }
        };
        let f1_positions = rig.evaluate(&weights);
        timings.f1_ms = ms(t);
        progress.event(ProgressEvent::Advance { by: 1 });

        // F2, prepared once per constrained set and ROI.
        progress.event(ProgressEvent::Stage { name: "F2".into() });
        let t = Instant::now();
        let f2_key =
            format!("{key}|{}|{:?}|{:?}|{}", job.deformer, all, job.roi, serde_json::to_string(&job.deformer_params).unwrap_or_default());
        let f2_cached = self.f2.contains_key(&f2_key);
        if !f2_cached {
            let deformer = self.registry.deformer(&job.deformer)?;
            let prepared =
                deformer.prepare(&DeformSetup { rig, constrained: &all, roi: job.roi.as_deref(), params: &job.deformer_params })?;
            self.f2.insert(f2_key.clone(), prepared);
        }
        timings.f2_prepare_ms = ms(t);
        let t = Instant::now();
        let positions = self.f2[&f2_key].solve(&f1_positions, &f2_targets, Some(&weights))?.positions;
        timings.f2_solve_ms = ms(t);
        progress.event(ProgressEvent::Advance { by: 1 });

        // Metrics.
        progress.event(ProgressEvent::Stage { name: "metrics".into() });
        let t = Instant::now();
        let mut regions = Vec::with_capacity(eff.len());
        for (k, r) in eff.iter().enumerate() {
            let c = found[k].take().ok_or_else(|| Error::invalid("job", "a region was not solved", "report this bug"))?;
            let span = offsets[k]..offsets[k] + r.chain.vertices.len();
            let assigned = &assigned[span.clone()];
            let at = |pos: &[Vec3]| -> Vec<Vec3> { r.chain.vertices.iter().map(|&v| pos[v as usize]).collect() };
            let metric = |pos: &[Vec3]| {
                let s = &drawn[k].0;
                sketchface_eval::region_metrics(&job.camera, &at(pos), r.chain.closed, assigned, &s.points, s.closed)
            };
            regions.push(RegionResult {
                name: r.name.clone(),
                correspondence_energy: c.energy / rig.length_scale().powi(2),
                candidates: c.candidates,
                f1: metric(&f1_positions),
                result: metric(&positions),
                stroke_notes: drawn[k].1.clone(),
                stroke_hits: lifted[k].hit.iter().filter(|&&h| h).count(),
                stroke_samples: lifted[k].hit.len(),
                // The 3D points F2 pinned the landmarks to.
                targets: f2_targets[span].to_vec(),
            });
        }
        let distortion = sketchface_eval::distortion(&rig.neutral.topology, &f1_positions, &positions, job.roi.as_deref());
        timings.metrics_ms = ms(t);
        timings.total_ms = ms(t_total);
        progress.event(ProgressEvent::Advance { by: 1 });
        progress.event(ProgressEvent::Finish);
        Ok(JobResult { weights, f1_positions, positions, regions, distortion, timings, f2_cached })
    }
}

/// Report of a run, as `report.json`.
#[derive(Serialize)]
struct Report<'a> {
    regions: &'a [RegionResult],
    distortion: &'a Distortion,
    timings: &'a Timings,
    f2_cached: bool,
    parameters: serde_json::Value,
    /// Mean 3D distance to the expression the strokes were drawn from
    /// (`truth.json`), for the neutral, F1 alone and the result.
    #[serde(skip_serializing_if = "Option::is_none")]
    face_error: Option<serde_json::Value>,
    report_png: &'static str,
}

/// Writes `result.obj`, `result.glb` (the rig with the result as a new morph
/// target `sketch`), `weights.json`, `report.json` and `report.png` into
/// `dir`. Every output is first made in memory, then each is written
/// atomically: a failure while making them leaves all earlier outputs in
/// place, and no file is ever half-written.
///
/// # Errors
/// [`Error::Io`] when the folder or a file cannot be written.
pub fn write_outputs(job: &Job, result: &JobResult, dir: &Path) -> Result<()> {
    // The report's renders take longest: they run beside the encoding of
    // the other outputs.
    let (png, rest) = std::thread::scope(|s| {
        let png = s.spawn(|| sketchface_render::png_bytes(&report::render(job, result)));
        let rest = encode_outputs(job, result);
        (png.join().unwrap_or_else(|p| std::panic::resume_unwind(p)), rest)
    });
    let (png, [obj, glb, weights, report]) = (png?, rest?);
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, "cannot create the output folder", e))?;
    // Each file is written to a temporary, synced and renamed; the syncs
    // wait on the disk, so the five go at once.
    let files = [("result.obj", &obj), ("result.glb", &glb), ("weights.json", &weights), ("report.json", &report), ("report.png", &png)];
    std::thread::scope(|s| {
        let writes: Vec<_> = files
            .iter()
            .map(|(file, bytes)| s.spawn(move || sketchface_core::atomic::write_bytes_atomic(&dir.join(file), bytes)))
            .collect();
        writes.into_iter().try_for_each(|w| w.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
    })
}

/// result.obj, result.glb, weights.json and report.json, in memory.
fn encode_outputs(job: &Job, result: &JobResult) -> Result<[Vec<u8>; 4]> {
    let rig = &job.rig;
    let obj = sketchface_io_obj::obj_bytes("result", &result.positions, &rig.neutral.topology)?;
    let mut with_result = (**rig).clone();
    let mut name = "sketch".to_owned();
    while with_result.shape_index(&name).is_some() {
        name.push('_');
    }
    with_result.shapes.push(sketchface_core::Shape::from_target(
        name,
        &rig.neutral.positions,
        &result.positions,
        sketchface_core::rig::default_delta_epsilon(&rig.neutral),
    ));
    let glb = sketchface_io_gltf::glb_bytes(&with_result)?;
    let weights: std::collections::BTreeMap<&str, f64> =
        rig.shapes.iter().zip(&result.weights).map(|(s, &w)| (s.name.as_str(), w)).collect();
    let json = |v: &serde_json::Value| {
        serde_json::to_vec_pretty(v).map_err(|e| Error::invalid("writing outputs", e.to_string(), "report this bug"))
    };
    let weights = json(&serde_json::json!({ "weights": weights }))?;
    let parameters = serde_json::json!({
        "strategy": job.strategy, "strategy_params": job.strategy_params,
        "f1_params": job.f1_params, "deformer": job.deformer, "deformer_params": job.deformer_params,
        "depth": format!("{:?}", job.depth).to_lowercase(), "samples": job.samples,
        "camera": job.camera,
        "unit": rig.unit, "length_scale": rig.length_scale(),
    });
    let face_error = report::face_errors(job, result)
        .map(|[n, f, r]| serde_json::json!({ "neutral": n, "f1": f, "result": r, "unit": rig.unit, "over": if job.roi.is_some() { "roi" } else { "all vertices" } }));
    let report = Report {
        regions: &result.regions,
        distortion: &result.distortion,
        timings: &result.timings,
        f2_cached: result.f2_cached,
        parameters,
        face_error,
        report_png: "neutral | F1 only | final, strokes in orange, landmark chains in cyan; labelled, with each region's paper's error and the face error against truth.json",
    };
    let value = serde_json::to_value(&report).map_err(|e| Error::invalid("writing outputs", e.to_string(), "report this bug"))?;
    let report = json(&value)?;
    Ok([obj, glb, weights, report])
}

#[cfg(test)]
mod tests;
