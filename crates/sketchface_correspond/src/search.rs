//! The fast search used by `correspond.fast` and `correspond.dp`: affine
//! scores for every candidate of a level as matrix products, exact bounded
//! fits only where no lower bound rules a candidate out.

use std::sync::Arc as Shared;

use rustc_hash::FxHashMap as HashMap;

use nalgebra::{DMatrix, DVector};
use sketchface_core::{CorrespondenceProblem, Error, LinearFit, Result, Vec3};
use sketchface_geometry::box_qp::matvec;

use crate::bounds::{
    Eval, Fitted, Outside, RegionDerived, bounded_fit, gap_lower_bound, neighbour_root_bounds, region_bound, region_bounds_batch,
    region_derived,
};
use crate::energy::{energy, energy_with, point_of};
use crate::layout::{Candidate, Layout};
use crate::settings::Settings;

/// How the fast search re-scores the candidates whose weights leave the
/// box (the levers of its exact fits, for measuring them; the plugin uses
/// the default).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FastOptions {
    /// Bound a candidate from its exactly fitted neighbours
    /// ([`neighbour_root_bounds`]) and skip its exact fit when the bound
    /// cannot win.
    pub neighbour_bounds: bool,
    /// Start an exact fit from its nearest fitted neighbour's weights
    /// (else from the last fit's).
    pub warm_from_nearest: bool,
    /// Bound a candidate through a fitted candidate's bounded weights
    /// taken as a feasible point of *its* fit ([`gap_lower_bound`]) and
    /// skip its exact fit when the bound cannot win. Off by default:
    /// measured (BENCHMARKS.md), once the region's box fit runs it rules
    /// out 2 fits a warm run on ICT and costs more than they did.
    pub gap_bounds: bool,
    /// Bound a candidate's position term by the box's best fit of its
    /// region alone ([`box_residual_lower_bound`]), its dual evaluated
    /// along this many projected-gradient steps from the clamped unbounded
    /// weights (0: not at all), and skip its exact fit when the bound
    /// cannot win.
    pub dual_iterations: usize,
    /// Take those steps with Nesterov's momentum (FISTA).
    pub accelerated: bool,
    /// Bound each candidate outside the box, as it is scored, by what of
    /// its targets lies outside the span of the shapes' deltas.
    pub span_bound: bool,
    /// Best first (off by default: fewer fits, no faster, BENCHMARKS.md):
    /// the region's box-fit bound is taken for every candidate
    /// outside the box as it is scored (all together, matrix products),
    /// and the exact fits go in the order of that bound, stopping where
    /// it reaches the best energy so far (else in the order of the affine
    /// score, the bound taken one candidate at a time, each stopping early).
    pub best_first: bool,
}

impl Default for FastOptions {
    fn default() -> Self {
        Self {
            neighbour_bounds: true,
            warm_from_nearest: true,
            gap_bounds: false,
            dual_iterations: 8,
            accelerated: true,
            span_bound: true,
            best_first: false,
        }
    }
}

/// What a fast search found and what it took.
#[derive(Clone, Copy, Debug)]
pub struct FastSearch {
    pub candidate: Candidate,
    /// Its exact eq. 2 energy.
    pub energy: f64,
    /// Candidates scored by F1's affine form.
    pub evaluated: usize,
    /// Exact bounded fits.
    pub exact_fits: usize,
    /// Candidates outside the box whose exact fit a neighbour's bound
    /// made unnecessary.
    pub pruned_by_neighbours: usize,
    /// Active-set steps of the exact fits together.
    pub qp_steps: usize,
    /// Candidates outside the box whose exact fit a gap bound
    /// ([`gap_lower_bound`]) made unnecessary.
    pub pruned_by_gap: usize,
    /// Candidates outside the box whose exact fit the region's own box
    /// fit ([`FastOptions::dual_iterations`]) made unnecessary.
    pub pruned_by_dual: usize,
}

/// How far the neighbour bounds and warm starts look, in samples per
/// anchor.
pub(crate) const NEIGHBOUR_RADIUS: usize = 2;

pub(crate) struct Model<'a> {
    pub(crate) lin: LinearFit,
    /// [`FastOptions::span_bound`].
    pub(crate) span_bound: bool,
    /// Steps of the region's box-fit bound taken as candidates are scored
    /// (0: none; [`FastOptions::best_first`]).
    pub(crate) scored_iterations: usize,
    pub(crate) accelerated: bool,
    pub(crate) derived: Shared<RegionDerived>,
    pub(crate) layout: &'a Layout,
    pub(crate) beta: f64,
}

impl Model<'_> {
    /// A lower bound of `o`'s position term at any weights in the box: the
    /// dual bound ([`region_dual_bound`]) of the box's best fit of this
    /// region alone, along `iterations` projected-gradient steps on
    /// `||r - D w||^2` from the clamped unbounded weights (with Nesterov's
    /// momentum when `accelerated`), the largest seen; it stops early once
    /// it reaches `enough`.
    fn region_bound(&self, o: &Outside, enough: f64, iterations: usize, accelerated: bool) -> f64 {
        region_bound(&self.derived, &self.lin.lower, &self.lin.upper, o, enough, iterations, accelerated)
    }

    fn stacked(&self, c: Candidate) -> (Vec<Vec3>, DVector<f64>) {
        let (p, _) = self.layout.place(c);
        let pv = DVector::from_fn(3 * p.len(), |r, _| p[r / 3][r % 3]);
        (p, pv)
    }

    /// The exact eq. 2 energy of a candidate whose weights leave the box:
    /// the bounded F1 as a box QP, started from `start` (else from the
    /// unbounded weights).
    fn exact(
        &self,
        p: &[Vec3],
        pv: DVector<f64>,
        u: DVector<f64>,
        start: Option<&DVector<f64>>,
        cache: &mut dyn sketchface_geometry::box_qp::FactorStore,
    ) -> Result<(f64, Fitted, usize)> {
        let (s, f) = bounded_fit(&self.lin, &u, start.unwrap_or(&u), Some(cache))?;
        let fitted: Vec<Vec3> = (0..p.len()).map(|k| Vec3::new(f[3 * k], f[3 * k + 1], f[3 * k + 2])).collect();
        let root = (&pv - &f).norm();
        let e = energy(p, &fitted, self.layout.closed(), self.beta);
        Ok((e, Fitted { pv, u, w: s.w, root }, s.steps))
    }

    /// Scores candidates by F1's affine form, all at once: their targets
    /// as the columns of one matrix, so the two products with `G` and `D`
    /// are matrix products (measured: about 4x faster per candidate than
    /// one matrix-vector product each, on ICT's 80 mouth landmarks).
    fn eval_batch(&self, cs: &[Candidate]) -> (Vec<Eval>, Vec<(usize, Outside)>) {
        let k = cs.len();
        if k == 0 {
            return (Vec::new(), Vec::new());
        }
        let m3 = self.lin.d.nrows();
        let m = m3 / 3;
        let mut pvs = DMatrix::zeros(m3, k);
        let mut u = vec![0.0; self.layout.m];
        for (&c, col) in cs.iter().zip(pvs.as_mut_slice().chunks_exact_mut(m3)) {
            self.layout.place_stacked(c, &mut u, col);
        }
        let mut w = &self.lin.g * &pvs;
        for mut col in w.column_iter_mut() {
            col += &self.lin.g0;
        }
        let mut f = &self.lin.d * &w;
        for mut col in f.column_iter_mut() {
            col += &self.lin.b0;
        }
        let (lower, upper) = (&self.lin.lower, &self.lin.upper);
        let mut out = Vec::with_capacity(k);
        let mut outside_cols = Vec::new();
        let n = w.nrows();
        for j in 0..k {
            let wj = &w.as_slice()[j * n..(j + 1) * n];
            let in_bounds = wj.iter().zip(lower.iter().zip(upper)).all(|(x, (lo, hi))| *x >= lo - 1e-12 && *x <= hi + 1e-12);
            let (pj, fj) = (&pvs.as_slice()[j * m3..(j + 1) * m3], &f.as_slice()[j * m3..(j + 1) * m3]);
            let e = energy_with(m, |r| point_of(pj, r), |r| point_of(fj, r), self.layout.closed(), self.beta);
            if !in_bounds {
                outside_cols.push(j);
            }
            out.push(Eval { e, in_bounds, lb: e });
        }
        if outside_cols.is_empty() {
            return (out, Vec::new());
        }
        // Two lower bounds of the bounded fit's position term (the bend
        // term is never negative): what lies outside the shapes' span,
        // and, with u the unbounded weights and d = clamp(u) - u, the
        // unbounded residual less sqrt(d^T H d). The bounded minimiser
        // w_b has (w_b - u)^T H (w_b - u) <= d^T H d (F1 is the
        // quadratic (w - u)^T H (w - u) plus a constant, and clamp(u)
        // is feasible), and ||D (w_b - u)||^2 <= (w_b - u)^T H (w_b - u)
        // since H = D^T D + alpha I.
        let ko = outside_cols.len();
        let mut r = pvs.select_columns(&outside_cols);
        for mut col in r.column_iter_mut() {
            col -= &self.lin.b0;
        }
        let mut d = w.select_columns(&outside_cols);
        for mut col in d.column_iter_mut() {
            for (i, x) in col.iter_mut().enumerate() {
                *x = x.clamp(lower[i], upper[i]) - *x;
            }
        }
        // `Q^T r` (only for the span bound) and `D^T r`, each one product.
        let proj = self.span_bound.then(|| &self.derived.qt * &r);
        let c = &self.derived.dt * &r;
        let hd = &self.lin.h * &d;
        let rrs: Vec<f64> = r.column_iter().map(|col| col.norm_squared()).collect();
        let region = (self.scored_iterations > 0).then(|| {
            let x = w.select_columns(&outside_cols) + &d;
            region_bounds_batch(&self.derived, lower, upper, &c, &rrs, x, self.scored_iterations, self.accelerated)
        });
        let mut kept = Vec::with_capacity(ko);
        let mut diff = DVector::zeros(m3);
        for (a, &j) in outside_cols.iter().enumerate() {
            let rr = rrs[a];
            let outside = proj.as_ref().map_or(0.0, |proj| (rr - proj.column(a).norm_squared()).max(0.0));
            let delta = d.column(a).dot(&hd.column(a)).max(0.0);
            // (Into one buffer: the difference `pvs - f` a column takes, its
            // norm as before.)
            for ((x, p), q) in diff.iter_mut().zip(pvs.column(j).iter()).zip(f.column(j).iter()) {
                *x = p - q;
            }
            let residual = diff.norm_squared();
            let near = (residual.sqrt() - delta.sqrt()).max(0.0).powi(2);
            out[j].lb = outside.max(near).max(region.as_ref().map_or(0.0, |b| b[a]));
            kept.push((j, Outside { pv: pvs.column(j).into_owned(), u: w.column(j).into_owned(), c: c.column(a).into_owned(), rr }));
        }
        (out, kept)
    }

    /// Whether a fitted neighbour bounds `c`'s position term from below
    /// at `best` or more ([`neighbour_root_bounds`]; only within
    /// [`NEIGHBOUR_RADIUS`]), and the nearest fitted neighbour's weights.
    fn neighbour_bound<'f>(
        &self,
        c: Candidate,
        pv: &DVector<f64>,
        u: &DVector<f64>,
        fitted: &'f HashMap<Candidate, Fitted>,
        best: f64,
    ) -> (bool, Option<&'f DVector<f64>>) {
        let target = best.sqrt();
        let mut nearest = (usize::MAX, None);
        let mut beaten = false;
        for d in self.layout.neighbourhood(c, NEIGHBOUR_RADIUS) {
            let Some(f) = fitted.get(&d) else { continue };
            let dist = self.layout.distance(c, d);
            if dist < nearest.0 {
                nearest = (dist, Some(&f.w));
            }
            if beaten {
                continue;
            }
            // `||du||_H <= ||dp||` (G^T H G = D H^-1 D^T has eigenvalues
            // at most 1): the cheap bound `root - 2 ||dp||` first, the
            // exact norm only when that falls short but could reach.
            let dp = (pv - &f.pv).norm();
            if f.root - 2.0 * dp >= target {
                beaten = true;
            } else if f.root - dp >= target {
                let du = u - &f.u;
                let du_h = du.dot(&matvec(&self.lin.h, &du)).max(0.0).sqrt();
                beaten = neighbour_root_bounds(f.root, dp, du_h).0 >= target;
            }
        }
        (beaten, nearest.1)
    }
}

/// The fast search (see the `correspond.fast` plugin): the best candidate,
/// its exact eq. 2 energy, and how many candidates were scored.
///
/// # Errors
/// When the fit has no affine form, or a bounded fit fails.
pub fn fast_search(
    problem: &CorrespondenceProblem<'_>,
    layout: &Layout,
    settings: &Settings,
    stride: usize,
    seeds: usize,
) -> Result<(Candidate, f64, usize)> {
    fast_search_from(problem, layout, settings, stride, seeds, &[])
}

/// [`fast_search`] started again from `starts` (a search of the same
/// stroke, [`Layout::anchors_near`]): the pyramid is skipped and the
/// descent starts there. Measured on every example (BENCHMARKS.md, issue
/// 23): the pipeline's second pass chooses what a search from scratch
/// chooses, in half the time. With no starts it is [`fast_search`].
///
/// # Errors
/// As [`fast_search`].
pub fn fast_search_from(
    problem: &CorrespondenceProblem<'_>,
    layout: &Layout,
    settings: &Settings,
    stride: usize,
    seeds: usize,
    starts: &[Candidate],
) -> Result<(Candidate, f64, usize)> {
    let s = fast_search_with(problem, layout, settings, stride, seeds, FastOptions::default(), starts)?;
    Ok((s.candidate, s.energy, s.evaluated + s.exact_fits))
}

/// [`fast_search`] with its exact fits' levers chosen, from `starts` when
/// there are any ([`fast_search_from`]), and what it took.
///
/// # Errors
/// As [`fast_search`].
pub fn fast_search_with(
    problem: &CorrespondenceProblem<'_>,
    layout: &Layout,
    settings: &Settings,
    stride: usize,
    seeds: usize,
    options: FastOptions,
    starts: &[Candidate],
) -> Result<FastSearch> {
    let owner = "correspond.fast";
    let Some(lin) = problem.fit.linear() else {
        return Err(Error::invalid(
            owner,
            "the job's landmark fit gives no affine form (`PreparedFit::linear`), which this search bounds candidates with",
            "use `strategy: \"correspond.exhaustive\"` or `\"correspond.dp\"` with this fit: they fit every candidate exactly",
        ));
    };
    let derived = region_derived(&lin.d).ok_or_else(|| Error::invalid(owner, "SVD failed", "report this bug"))?;
    let model = Model {
        lin,
        span_bound: options.span_bound,
        scored_iterations: if options.best_first { options.dual_iterations } else { 0 },
        accelerated: options.accelerated,
        derived,
        layout,
        beta: settings.beta,
    };
    // The fit's shared cache, locked only per lookup: the regions'
    // searches may run on several threads (the pipeline's speculative
    // passes) and share it.
    let shared = problem.fit.factor_cache().and_then(|c| c.downcast::<sketchface_geometry::box_qp::SharedFactorCache>().ok());
    let mut own = sketchface_geometry::box_qp::FactorCache::new(512);
    let mut locked = shared.as_deref().map(sketchface_geometry::box_qp::SharedFactors);
    let factors: &mut dyn sketchface_geometry::box_qp::FactorStore = match locked.as_mut() {
        Some(f) => f,
        None => &mut own,
    };

    let mut seen: HashMap<Candidate, Eval> = HashMap::default();
    // Scores a list of candidates, in its order, each once. (Scoring a
    // level's new candidates on the rayon pool was measured: no gain on 2
    // cores, where scores are about a quarter of the search.)
    let mut data: HashMap<Candidate, Outside> = HashMap::default();
    let eval_many =
        |cs: &[Candidate], seen: &mut HashMap<Candidate, Eval>, data: &mut HashMap<Candidate, Outside>| -> Vec<(f64, Candidate)> {
            let mut new: Vec<Candidate> = Vec::new();
            let mut queued = rustc_hash::FxHashSet::default();
            for &c in cs {
                if !seen.contains_key(&c) && queued.insert(c) {
                    new.push(c);
                }
            }
            let (evals, outside) = model.eval_batch(&new);
            for (c, ev) in new.iter().zip(evals) {
                seen.insert(*c, ev);
            }
            for (j, o) in outside {
                data.insert(new[j], o);
            }
            cs.iter().map(|c| (seen[c].e, *c)).collect()
        };
    // 1. A pyramid: every `stride`-th sample, then around the best
    //    `seeds` at half the stride, down to full resolution.
    let (first, mut step) = if starts.is_empty() { (layout.candidates(stride), stride) } else { (starts.to_vec(), 1) };
    let mut level = eval_many(&first, &mut seen, &mut data);
    while step > 1 {
        level.sort_by(|a, b| a.0.total_cmp(&b.0));
        let finer = (step / 2).max(1);
        let around: Vec<Candidate> = level.iter().take(seeds).flat_map(|&(_, c)| layout.neighbourhood_stepped(c, step, finer)).collect();
        level = eval_many(&around, &mut seen, &mut data);
        step = finer;
    }
    // 2. Full resolution around the final seeds.
    level.sort_by(|a, b| a.0.total_cmp(&b.0));
    let around: Vec<Candidate> = level.iter().take(seeds).flat_map(|&(_, c)| layout.neighbourhood(c, 1)).collect();
    eval_many(&around, &mut seen, &mut data);
    // Exact energies: in-bounds candidates are exact; the rest get the
    // bounded F1 when no lower bound (their own, or a fitted neighbour's)
    // rules them out.
    struct Exact {
        fitted: HashMap<Candidate, Fitted>,
        last: Option<Candidate>,
        best: (f64, Option<Candidate>),
        pruned: usize,
        pruned_gap: usize,
        pruned_dual: usize,
        /// Ruled out by a bound: the best energy only falls, so they stay
        /// ruled out.
        ruled_out: rustc_hash::FxHashSet<Candidate>,
        steps: usize,
    }
    let mut ex = Exact {
        fitted: HashMap::default(),
        last: None,
        best: (f64::INFINITY, None),
        pruned: 0,
        pruned_gap: 0,
        pruned_dual: 0,
        ruled_out: Default::default(),
        steps: 0,
    };
    let mut settle = |seen: &HashMap<Candidate, Eval>, data: &mut HashMap<Candidate, Outside>, ex: &mut Exact| -> Result<()> {
        for (&c, ev) in seen.iter() {
            if ev.in_bounds && ev.e < ex.best.0 {
                ex.best = (ev.e, Some(c));
            }
        }
        let mut outside: Vec<(Candidate, Eval)> = seen
            .iter()
            .filter(|(c, ev)| !ev.in_bounds && !ex.fitted.contains_key(c) && !ex.ruled_out.contains(c))
            .map(|(&c, &ev)| (c, ev))
            .collect();
        if options.best_first {
            outside.sort_by(|a, b| a.1.lb.total_cmp(&b.1.lb).then(a.1.e.total_cmp(&b.1.e)).then(a.0.cmp(&b.0)));
        } else {
            outside.sort_by(|a, b| a.1.e.total_cmp(&b.1.e).then(a.0.cmp(&b.0)));
        }
        for (at, &(c, ev)) in outside.iter().enumerate() {
            if ev.lb >= ex.best.0 {
                if options.best_first {
                    // In the order of the bound: none after this can win.
                    ex.ruled_out.extend(outside[at..].iter().map(|x| x.0));
                    break;
                }
                ex.ruled_out.insert(c);
                continue;
            }
            // Each candidate here is fitted or ruled out for good.
            let o = match data.remove(&c) {
                Some(o) => o,
                None => {
                    let (_, pv) = model.stacked(c);
                    let u = &model.lin.g * &pv + &model.lin.g0;
                    let r = &pv - &model.lin.b0;
                    Outside { c: model.lin.d.tr_mul(&r), rr: r.norm_squared(), pv, u }
                }
            };
            if !options.best_first
                && options.dual_iterations > 0
                && model.region_bound(&o, ex.best.0, options.dual_iterations, options.accelerated) >= ex.best.0
            {
                ex.pruned_dual += 1;
                ex.ruled_out.insert(c);
                continue;
            }
            let (pv, u) = (&o.pv, &o.u);
            let p: Vec<Vec3> = (0..pv.len() / 3).map(|k| Vec3::new(pv[3 * k], pv[3 * k + 1], pv[3 * k + 2])).collect();
            let (beaten, nearest) = if options.neighbour_bounds || options.warm_from_nearest {
                model.neighbour_bound(c, pv, u, &ex.fitted, ex.best.0)
            } else {
                (false, None)
            };
            if options.neighbour_bounds && beaten {
                ex.pruned += 1;
                ex.ruled_out.insert(c);
                continue;
            }
            let last = ex.last.and_then(|l| ex.fitted.get(&l)).map(|f| &f.w);
            if options.gap_bounds {
                let mut tried: Vec<&DVector<f64>> = Vec::with_capacity(2);
                let mut beaten = false;
                for wt in [nearest, last].into_iter().flatten() {
                    if tried.iter().any(|t| std::ptr::eq(*t, wt)) {
                        continue;
                    }
                    tried.push(wt);
                    if gap_lower_bound(&model.lin, &p, pv, u, wt, layout.closed(), model.beta) >= ex.best.0 {
                        beaten = true;
                        break;
                    }
                }
                if beaten {
                    ex.pruned_gap += 1;
                    ex.ruled_out.insert(c);
                    continue;
                }
            }
            let start = if options.warm_from_nearest { nearest.or(last) } else { last };
            let (e, record, steps) = model.exact(&p, o.pv, o.u, start, factors)?;
            ex.steps += steps;
            ex.fitted.insert(c, record);
            ex.last = Some(c);
            if e < ex.best.0 {
                ex.best = (e, Some(c));
            }
        }
        Ok(())
    };
    settle(&seen, &mut data, &mut ex)?;
    // 3. Descent over neighbouring samples at full resolution.
    while let Some(c) = ex.best.1 {
        let before = ex.best.0;
        eval_many(&layout.neighbourhood(c, 1), &mut seen, &mut data);
        settle(&seen, &mut data, &mut ex)?;
        if ex.best.0 >= before {
            break;
        }
    }
    let c = ex
        .best
        .1
        .ok_or_else(|| Error::invalid(format!("region `{}`", problem.region), "no candidate placement", "draw a longer stroke"))?;
    Ok(FastSearch {
        candidate: c,
        energy: ex.best.0,
        evaluated: seen.len(),
        exact_fits: ex.fitted.len(),
        pruned_by_neighbours: ex.pruned,
        qp_steps: ex.steps,
        pruned_by_gap: ex.pruned_gap,
        pruned_by_dual: ex.pruned_dual,
    })
}
