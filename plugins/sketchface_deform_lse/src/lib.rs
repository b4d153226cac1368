//! Deformer plugin `deform.lse`: the method's F2, Laplacian Surface Editing
//! with implicit similarity transforms (Sorkine et al. 2004). See [`lse`].
//!
//! Parameters: `laplacian` (`cotangent` | `uniform`, default cotangent),
//! `regularization` (1e-4), `refine` (rotation-refinement passes, 1),
//! `falloff` (0.4 length scales: how far F2's correction reaches), `rim`
//! (1: the weight of the rows at and next to the landmarks),
//! `transforms` (true; false is plain Laplacian editing, for comparison only),
//! `precision` (`auto` | `f64` | `f32`, default auto: the factor in single
//! precision where it solves the system to 1e-3, else double), `reach` (8
//! falloffs: how far from the landmarks F2 solves; 0: the whole ROI),
//! `spread` (2: F2's reach follows the correction; each group of landmarks
//! gets a falloff of at least `spread` times the largest correction it
//! carries, see [`Adaptive`]; 0: `falloff` everywhere), `solver` (`auto` |
//! `direct` | `iterative`, default auto: conjugate gradients from
//! [`ITERATIVE_FROM`] free vertices, else the factor; see [`SystemSolver`]),
//! `area_weights` (false: each vertex's rows weighted by the inverse of its
//! area, a density-independent energy; see [`LseOptions::area_weights`]),
//! `tie` (0.3: free vertices nearer a landmark than that share of its mean
//! edge length move with it, see [`DEFAULT_TIE`]).

pub mod lse;

use std::sync::Arc;

use sketchface_core::{DeformResult, DeformSetup, Deformer, ParamDefault, ParamSpec, Params, PreparedDeform, Registry, Result, Vec3};
use sketchface_geometry::{LaplacianKind, Precision};

pub use lse::{DEFAULT_REACH, ITERATIVE_FROM, Lse, LseOptions, SystemSolver};

/// Registers `deform.lse`.
pub fn plugin(registry: &mut Registry) {
    registry.register_deformer(Arc::new(LseDeformer));
}

/// `falloff`'s default, in multiples of the rig's length scale (1 on ICT
/// in centimetres): see [`LseOptions::falloff`] and BENCHMARKS.md.
pub const DEFAULT_FALLOFF: f64 = 0.4;

/// `refine`'s default for jobs: one rotation-refinement pass. On the truth
/// set it halves the triangles F2 folds (in span 0.7 -> 0.4 per job) for
/// about 6 ms of solve and 25 ms of prepare on ICT (BENCHMARKS.md).
/// [`LseOptions::default`] keeps 0, the method as published.
pub const DEFAULT_REFINE: f64 = 1.0;

/// `deform.lse`'s parameters.
pub const PARAMS: &[ParamSpec] = &[
    ParamSpec::choice("laplacian", "cotangent", &["cotangent", "uniform"], "the Laplacian's edge weights"),
    ParamSpec::log_number("regularization", 1e-4, 0.0, 1.0, "weight pulling free vertices to the input (keeps the system definite)"),
    ParamSpec::integer("refine", ParamDefault::Number(DEFAULT_REFINE), 0, 20, "rotation-refinement passes after the implicit transforms"),
    ParamSpec::number("falloff", DEFAULT_FALLOFF, 0.0, 1e3, "how far the correction reaches, x the rig's length scale (0: no limit)"),
    ParamSpec::number(
        "spread",
        DEFAULT_SPREAD,
        0.0,
        1e3,
        "each group of landmarks gets a falloff of at least spread x its largest correction (0: falloff everywhere)",
    ),
    ParamSpec::number("reach", DEFAULT_REACH, 0.0, 1e3, "how far from the landmarks F2 solves, x the falloff (0: the whole ROI)"),
    ParamSpec::number("rim", 1.0, 1e-3, 1e3, "weight of the rows at and next to the landmarks"),
    ParamSpec::number(
        "tie",
        DEFAULT_TIE,
        0.0,
        1.0,
        "free vertices nearer a landmark than tie x its mean edge length move with it (0: none)",
    ),
    ParamSpec::flag("transforms", true, "implicit rotation/scale transforms (false: plain Laplacian editing, for comparison)"),
    ParamSpec::choice("precision", "auto", &["auto", "f64", "f32"], "the factor's precision (auto: f32 where it solves to 1e-3)"),
    ParamSpec::flag("area_weights", false, "weight each vertex's rows by the inverse of its area (a density-independent energy)"),
    ParamSpec::choice(
        "solver",
        "auto",
        &["auto", "direct", "iterative"],
        "the system's solve (auto: conjugate gradients from 15,000 free vertices, else a factor)",
    ),
];

impl LseOptions {
    /// Reads the parameters [`PARAMS`] declares.
    ///
    /// # Errors
    /// [`sketchface_core::Error::Invalid`] for unknown parameters or values.
    pub fn from_params(params: &Params) -> Result<Self> {
        const OWNER: &str = "deform.lse";
        params.validate(OWNER, PARAMS)?;
        let d = Self::default();
        let precision = match params.text(OWNER, "precision", "auto")? {
            "f64" => Precision::F64,
            "f32" => Precision::F32,
            _ => Precision::Auto,
        };
        let solver = match params.text(OWNER, "solver", "auto")? {
            "direct" => SystemSolver::Direct,
            "iterative" => SystemSolver::Iterative,
            _ => SystemSolver::Auto,
        };
        Ok(Self {
            solver,
            area_weights: params.flag(OWNER, "area_weights", false)?,
            falloff_field: None,
            reach: params.number(OWNER, "reach", DEFAULT_REACH)?,
            precision,
            rim: params.number(OWNER, "rim", 1.0)?,
            falloff: params.number(OWNER, "falloff", DEFAULT_FALLOFF)?,
            laplacian: LaplacianKind::parse(OWNER, params.text(OWNER, "laplacian", "cotangent")?)?,
            transforms: params.flag(OWNER, "transforms", true)?,
            regularization: params.number(OWNER, "regularization", d.regularization)?,
            refine: params.number(OWNER, "refine", DEFAULT_REFINE)? as usize,
        })
    }
}

/// The `deform.lse` factory.
#[derive(Clone, Copy, Debug, Default)]
pub struct LseDeformer;

impl Deformer for LseDeformer {
    fn id(&self) -> &'static str {
        "deform.lse"
    }

    fn description(&self) -> &'static str {
        "F2: Laplacian Surface Editing with implicit rotation/scale transforms (Sorkine et al. 2004); constraints exact"
    }

    fn params(&self) -> &'static [ParamSpec] {
        PARAMS
    }

    fn prepare(&self, setup: &DeformSetup<'_>) -> Result<Box<dyn PreparedDeform>> {
        let mut options = LseOptions::from_params(setup.params)?;
        let spread = spread_param(setup.params)?;
        // The parameter is unit-free: multiples of the rig's length scale.
        options.falloff *= setup.rig.length_scale();
        // On the welded surface: split copies follow their representative.
        let roi = setup.method_roi();
        let mut constrained = setup.method_constrained();
        let landmarks = constrained.clone();
        let tie = params_tie(setup.params)?;
        let satellites = satellites(setup.rig.method_topology(), &setup.rig.neutral.positions, &constrained, roi.as_deref(), tie);
        constrained.extend(satellites.iter().map(|s| s.0));
        let lse = Lse::new(setup.rig.method_topology(), &setup.rig.neutral.positions, &constrained, roi.as_deref(), &options)?;
        let adaptive =
            (spread > 0.0 && options.falloff > 0.0).then(|| Arc::new(Adaptive::new(setup.rig, constrained, roi, options, spread)));
        Ok(Box::new(PreparedLse { base: Arc::new(lse), adaptive, rig: Arc::clone(setup.rig), landmarks, satellites }))
    }
}

/// `spread`'s default: each group of landmarks gets a falloff of at least
/// twice the largest correction it carries (BENCHMARKS.md, issue 19).
pub const DEFAULT_SPREAD: f64 = 2.0;

fn spread_param(params: &Params) -> Result<f64> {
    params.number("deform.lse", "spread", DEFAULT_SPREAD)
}

/// F2's reach following the correction it carries.
///
/// A correction `c` screened over a falloff `f` bends the surface by about
/// `c / f`: squeezed into a narrow band, a large correction (a stroke past
/// what the shapes reach) folds triangles and ripples the forehead, while a
/// wide band would blur small in-span corrections that should stay local.
/// So the landmarks are grouped (those within two falloffs of each other:
/// a chain, or a region's chains), and each group `g` carrying a largest
/// correction `c_g` (target minus F1 position) gets the falloff
/// `f_g = falloff * 2^k`, the smallest such at least `spread * c_g` (`k`
/// at most [`MAX_LEVEL`]). A free vertex takes the largest `f_g` among the
/// groups within [`INFLUENCE`] of their falloffs, else the base falloff,
/// and such a system solves within [`WIDE_REACH`] local falloffs. Levels are powers of two
/// so a dragged stroke meets few distinct systems: each is prepared once,
/// when first needed, and kept ([`CACHED`] of them).
pub struct Adaptive {
    rig: Arc<sketchface_core::Rig>,
    constrained: Vec<u32>,
    roi: Option<Vec<u32>>,
    options: LseOptions,
    spread: f64,
    /// Per group, indices into `constrained`.
    groups: Vec<Vec<usize>>,
    cache: std::sync::Mutex<Vec<(Vec<u8>, Arc<Lse>)>>,
    /// Whether a system is being prepared for previews on a thread of its
    /// own (one at a time).
    preparing: std::sync::atomic::AtomicBool,
}

/// How far a group's falloff holds, in its falloffs: beyond, the base
/// falloff (the correction has decayed to about a tenth at 1.5; 4 cost 1.7
/// times the solve time on truth-17 for no fold less, docs/decisions.md).
pub const INFLUENCE: f64 = 1.5;

/// How far a system with groups above level 0 solves, in local falloffs
/// (where the base system solves [`LseOptions::reach`], 8): its wide
/// falloffs make 8 of them span the face; at 4 the correction is about
/// 1e-3 of its largest.
pub const WIDE_REACH: f64 = 4.0;

/// The largest level: a falloff of `falloff * 2^5` (12.8 length scales at
/// the default, the size of a face).
pub const MAX_LEVEL: u8 = 5;
/// Prepared systems kept per constrained set.
pub const CACHED: usize = 6;

impl Adaptive {
    fn new(rig: &Arc<sketchface_core::Rig>, constrained: Vec<u32>, roi: Option<Vec<u32>>, options: LseOptions, spread: f64) -> Self {
        let groups = group_landmarks(&rig.neutral.positions, &constrained, 2.0 * options.falloff);
        Self {
            rig: Arc::clone(rig),
            constrained,
            roi,
            options,
            spread,
            groups,
            cache: std::sync::Mutex::new(Vec::new()),
            preparing: std::sync::atomic::AtomicBool::new(false),
        }
    }

    /// The level of each group for these targets (all 0: the base system).
    pub fn levels(&self, input: &[Vec3], targets: &[Vec3]) -> Vec<u8> {
        self.groups
            .iter()
            .map(|g| {
                let c = g.iter().map(|&k| (targets[k] - input[self.constrained[k] as usize]).norm()).fold(0.0f64, f64::max);
                let want = self.spread * c / self.options.falloff;
                let mut level = 0u8;
                while level < MAX_LEVEL && f64::from(1u32 << level) < want {
                    level += 1;
                }
                level
            })
            .collect()
    }

    /// The per-vertex falloff of `levels` (#V, length units).
    pub fn field(&self, levels: &[u8]) -> Vec<f64> {
        let rest = &self.rig.neutral.positions;
        let base = self.options.falloff;
        let mut field = vec![base; rest.len()];
        for (g, &level) in self.groups.iter().zip(levels) {
            if level == 0 {
                continue;
            }
            let f = base * f64::from(1u32 << level);
            let members: Vec<Vec3> = g.iter().map(|&k| rest[self.constrained[k] as usize]).collect();
            let reach2 = (INFLUENCE * f).powi(2);
            for (p, out) in rest.iter().zip(field.iter_mut()) {
                if *out < f && members.iter().any(|m| (m - p).norm_squared() <= reach2) {
                    *out = f;
                }
            }
        }
        field
    }

    /// Whether these targets want a wide system: their levels, `None` for
    /// the base system (all levels 0, or a non-finite point, which is the
    /// base system's error, found before any wide system is prepared).
    fn wanted(&self, input: &[Vec3], targets: &[Vec3]) -> Option<Vec<u8>> {
        if targets.iter().chain(self.constrained.iter().map(|&v| &input[v as usize])).any(|p| !p.iter().all(|c| c.is_finite())) {
            return None;
        }
        let levels = self.levels(input, targets);
        levels.iter().any(|&l| l > 0).then_some(levels)
    }

    /// The system of `levels` if prepared (it becomes the most recent).
    fn cached(&self, levels: &[u8]) -> Option<Arc<Lse>> {
        let mut cache = self.cache.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let k = cache.iter().position(|(key, _)| key == levels)?;
        let hit = cache.remove(k);
        let lse = Arc::clone(&hit.1);
        cache.push(hit);
        Some(lse)
    }

    /// Prepares the system of `levels` and keeps it.
    fn prepare(&self, levels: &[u8]) -> Result<Arc<Lse>> {
        let mut options = self.options.clone();
        options.falloff_field = Some(self.field(levels).into());
        if options.reach > 0.0 {
            options.reach = options.reach.min(WIDE_REACH);
        }
        let lse =
            Arc::new(Lse::new(self.rig.method_topology(), &self.rig.neutral.positions, &self.constrained, self.roi.as_deref(), &options)?);
        let mut cache = self.cache.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if !cache.iter().any(|(key, _)| key == levels) {
            if cache.len() >= CACHED {
                cache.remove(0);
            }
            cache.push((levels.to_vec(), Arc::clone(&lse)));
        }
        Ok(lse)
    }

    /// The system for these targets: prepared on first use, then kept.
    fn system(&self, input: &[Vec3], targets: &[Vec3]) -> Result<Option<Arc<Lse>>> {
        let Some(levels) = self.wanted(input, targets) else { return Ok(None) };
        match self.cached(&levels) {
            Some(lse) => Ok(Some(lse)),
            None => self.prepare(&levels).map(Some),
        }
    }

    /// The system for a preview, which never waits for one to be prepared:
    /// the wanted one if kept; else it is prepared on a thread of its own
    /// (for the previews after this one; unless another is being prepared)
    /// and this preview takes the kept system nearest in levels, or the
    /// base system (`None`). Any of them
    /// puts the landmarks exactly on their targets; they differ in how
    /// widely the correction spreads.
    fn preview_system(self: &Arc<Self>, input: &[Vec3], targets: &[Vec3]) -> Option<Arc<Lse>> {
        let levels = self.wanted(input, targets)?;
        if let Some(lse) = self.cached(&levels) {
            return Some(lse);
        }
        // One at a time: a drag that passes through many levels prepares
        // the one wanted when the last is done, not all of them at once on
        // the cores the previews need.
        use std::sync::atomic::Ordering;
        if self.preparing.compare_exchange(false, true, Ordering::AcqRel, Ordering::Acquire).is_ok() {
            let (me, wanted) = (Arc::clone(self), levels.clone());
            let started = std::thread::Builder::new().name("sketchface-lse-prepare".into()).spawn(move || {
                // A system that cannot be prepared is the full run's error
                // to report, when it asks for it.
                let _ = me.prepare(&wanted);
                me.preparing.store(false, Ordering::Release);
            });
            if started.is_err() {
                self.preparing.store(false, Ordering::Release);
            }
        }
        let cache = self.cache.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let distance = |key: &[u8]| key.iter().zip(&levels).map(|(a, b)| a.abs_diff(*b) as u32).sum::<u32>();
        // The nearest; of equals, the most recently used (last).
        cache.iter().rev().min_by_key(|(key, _)| distance(key)).map(|(_, lse)| Arc::clone(lse))
    }
}

/// Groups of landmarks (indices into `constrained`): single linkage at
/// `gap` (straight-line distance on `rest`).
fn group_landmarks(rest: &[Vec3], constrained: &[u32], gap: f64) -> Vec<Vec<usize>> {
    let m = constrained.len();
    let mut parent: Vec<usize> = (0..m).collect();
    fn root(parent: &mut [usize], mut a: usize) -> usize {
        while parent[a] != a {
            parent[a] = parent[parent[a]];
            a = parent[a];
        }
        a
    }
    let gap2 = gap * gap;
    for a in 0..m {
        for b in a + 1..m {
            if (rest[constrained[a] as usize] - rest[constrained[b] as usize]).norm_squared() <= gap2 {
                let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
                parent[ra] = rb;
            }
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for k in 0..m {
        let r = root(&mut parent, k);
        groups.entry(r).or_default().push(k);
    }
    groups.into_values().collect()
}

struct PreparedLse {
    base: Arc<Lse>,
    adaptive: Option<Arc<Adaptive>>,
    rig: Arc<sketchface_core::Rig>,
    /// The landmarks given (the first of the constrained vertices).
    landmarks: Vec<u32>,
    /// Free vertices tied to a landmark (constrained after the landmarks):
    /// (vertex, index of the landmark).
    satellites: Vec<(u32, usize)>,
}

/// `tie`'s default: free vertices nearer a landmark than 0.3 of its mean
/// edge length move with it. ICT's outer eye corners have 0.3 mm edges
/// beside landmarks that a 0.7x eye stroke moves 3.5 mm; F2 let those
/// slivers lag by more than their length and folded them (truth-22 7 -> 4
/// folds; nothing else on the truth set changes by 1e-4 cm, BENCHMARKS.md,
/// issue 19).
pub const DEFAULT_TIE: f64 = 0.3;

fn params_tie(params: &Params) -> Result<f64> {
    params.number("deform.lse", "tie", DEFAULT_TIE)
}

/// Free ROI vertices closer to a landmark than `tie` times the landmark's
/// mean edge length at rest (its one-ring's), each tied to its nearest such
/// landmark (index into `constrained`): F2 moves a tied vertex by its
/// landmark's correction, so a sliver between them cannot turn over. Far
/// from such slivers nothing is tied (a regular mesh's nearest neighbour
/// lies at about its mean edge length).
fn satellites(
    topology: &sketchface_core::Topology,
    rest: &[Vec3],
    constrained: &[u32],
    roi: Option<&[u32]>,
    tie: f64,
) -> Vec<(u32, usize)> {
    if tie.is_nan() || tie <= 0.0 {
        return Vec::new();
    }
    // Bad indices are left to `Lse::new` to report.
    let n = rest.len().min(topology.vertex_count());
    let (offsets, adjacent) = topology.vertex_neighbors();
    let mut role = vec![usize::MAX; n];
    for (k, &c) in constrained.iter().enumerate() {
        if let Some(r) = role.get_mut(c as usize) {
            *r = k;
        }
    }
    let in_roi = sketchface_geometry::vertex_mask(n, roi);
    let mut best: std::collections::BTreeMap<u32, (f64, usize)> = Default::default();
    for (k, &c) in constrained.iter().enumerate() {
        if c as usize >= n {
            continue;
        }
        let ring = &adjacent[offsets[c as usize] as usize..offsets[c as usize + 1] as usize];
        if ring.is_empty() {
            continue;
        }
        let mean = ring.iter().map(|&u| (rest[u as usize] - rest[c as usize]).norm()).sum::<f64>() / ring.len() as f64;
        for &u in ring {
            if role[u as usize] != usize::MAX || !in_roi[u as usize] {
                continue;
            }
            let d = (rest[u as usize] - rest[c as usize]).norm();
            if d < tie * mean && best.get(&u).is_none_or(|b| d < b.0) {
                best.insert(u, (d, k));
            }
        }
    }
    best.into_iter().map(|(u, (_, k))| (u, k)).collect()
}

impl PreparedDeform for PreparedLse {
    fn solve(&self, input: &[Vec3], targets: &[Vec3], _start_weights: Option<&[f64]>) -> Result<DeformResult> {
        self.solve_passes(input, targets, false)
    }

    /// A preview skips the rotation-refinement passes: the linearised
    /// solve, landmarks still exact.
    /// Nor does it wait for a wide system to be prepared (see
    /// `Adaptive::preview_system`).
    fn solve_preview(&self, input: &[Vec3], targets: &[Vec3], _start_weights: Option<&[f64]>) -> Result<DeformResult> {
        self.solve_passes(input, targets, true)
    }
}

impl PreparedLse {
    /// The solve; a `preview` skips the refinement passes and takes a wide
    /// system only if one is ready.
    fn solve_passes(&self, input: &[Vec3], targets: &[Vec3], preview: bool) -> Result<DeformResult> {
        if targets.len() != self.landmarks.len() {
            return Err(sketchface_core::Error::invalid(
                "deform.lse",
                format!("{} targets for {} constrained vertices", targets.len(), self.landmarks.len()),
                "give one target per constrained vertex",
            ));
        }
        // Tied vertices follow their landmarks' corrections (a wrong input
        // length is the base system's error).
        let extended: Vec<Vec3>;
        let targets = if self.satellites.is_empty() || input.len() != self.rig.vertex_count() {
            targets
        } else {
            extended = targets
                .iter()
                .copied()
                .chain(self.satellites.iter().map(|&(s, k)| input[s as usize] + (targets[k] - input[self.landmarks[k] as usize])))
                .collect();
            &extended
        };
        // A wrong count or a non-finite value is the base system's error.
        let system = match &self.adaptive {
            Some(a) if targets.len() == a.constrained.len() && input.len() == self.rig.vertex_count() => {
                if preview {
                    a.preview_system(input, targets)
                } else {
                    a.system(input, targets)?
                }
            }
            _ => None,
        };
        let lse = system.as_ref().unwrap_or(&self.base);
        let mut positions = if preview { lse.solve_with_passes(input, targets, 0)? } else { lse.solve(input, targets)? };
        self.rig.spread_to_copies(&mut positions);
        Ok(DeformResult { positions, weights: None })
    }
}

#[cfg(test)]
mod tests;
