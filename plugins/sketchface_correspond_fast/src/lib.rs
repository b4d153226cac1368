//! Correspondence strategy `correspond.fast`: the paper's search (same
//! candidates, same eq. 2 energy) without a solve per candidate.
//!
//! 1. **F1 is affine in its targets while no weight bound is active**:
//!    `w = G P + g0`, `F = b0 + D w` ([`sketchface_core::LinearFit`]), so a
//!    candidate costs two small matrix-vector products instead of a
//!    bounded solve. A candidate whose `w` leaves the box is *not* trusted:
//! 2. **Active bounds are handled exactly for the candidates that matter.**
//!    For those, `||(I - Q Q^T)(P - b0)||^2` (`Q` an orthonormal basis of
//!    `D`'s columns) bounds the true energy from below (no weights, bounded
//!    or not, fit better than the least-squares projection); those whose
//!    bound is below the best exact energy so far get the real bounded F1,
//!    in order of their affine score.
//! 3. **Coarse to fine**: the anchors first on every `stride`-th sample,
//!    then, level by level, around the `seeds` best at half the stride down
//!    to full resolution, then a descent over neighbouring samples until no
//!    neighbour is better.
//!
//! Step 3 is a search heuristic: the tests check that the choice equals
//! `correspond.exhaustive`'s on every test stroke (built-in and ICT, open
//! and closed regions, both drawing directions). Parameters: `beta`,
//! `spacing` (as exhaustive), `stride` (default: samples / 12, at least 1),
//! `seeds` (8).

use std::collections::HashMap;
use std::sync::Arc;

use nalgebra::{DMatrix, DVector};
use sketchface_core::{Correspondence, CorrespondenceProblem, CorrespondenceStrategy, Error, LinearFit, Registry, Result, Vec3};
use sketchface_correspond::{energy, to_sample_units, Candidate, Layout, Settings};

/// Registers `correspond.fast`.
pub fn plugin(registry: &mut Registry) {
    registry.register_correspondence(Arc::new(Fast));
}

/// The fast search.
#[derive(Clone, Copy, Debug, Default)]
pub struct Fast;

#[derive(Clone, Copy, Debug)]
struct Eval {
    /// Affine-model energy (exact when `in_bounds`).
    e: f64,
    in_bounds: bool,
    /// Lower bound of the exact energy (computed only outside the box).
    lb: f64,
}

struct Model<'a> {
    lin: LinearFit,
    q: DMatrix<f64>,
    layout: &'a Layout,
    beta: f64,
}

impl Model<'_> {
    fn eval(&self, c: Candidate) -> Eval {
        let (p, _) = self.layout.place(c);
        let m = p.len();
        let pv = DVector::from_fn(3 * m, |r, _| p[r / 3][r % 3]);
        let w = &self.lin.g * &pv + &self.lin.g0;
        let in_bounds = (0..w.len()).all(|i| w[i] >= self.lin.lower[i] - 1e-12 && w[i] <= self.lin.upper[i] + 1e-12);
        let f = &self.lin.d * w + &self.lin.b0;
        let fitted: Vec<Vec3> = (0..m).map(|k| Vec3::new(f[3 * k], f[3 * k + 1], f[3 * k + 2])).collect();
        let e = energy(&p, &fitted, self.layout.closed(), self.beta);
        let lb = if in_bounds {
            e
        } else {
            let r = pv - &self.lin.b0;
            let proj = self.q.tr_mul(&r);
            (r.norm_squared() - proj.norm_squared()).max(0.0)
        };
        Eval { e, in_bounds, lb }
    }
}

impl CorrespondenceStrategy for Fast {
    fn id(&self) -> &'static str {
        "correspond.fast"
    }

    fn description(&self) -> &'static str {
        "the paper's search with F1's affine form, exact bounds where they matter, coarse-to-fine candidates"
    }

    fn correspond(&self, problem: &CorrespondenceProblem<'_>) -> Result<Correspondence> {
        let settings = Settings::from_params(self.id(), problem.params, &["stride", "seeds"])?;
        let layout = Layout::new(problem, settings.spacing)?;
        let n = layout.samples();
        let stride = problem.params.number(self.id(), "stride", (n as f64 / 12.0).floor().max(1.0))?.max(1.0) as usize;
        let seeds = problem.params.number(self.id(), "seeds", 8.0)?.max(1.0) as usize;
        let Some(lin) = problem.fit.linear() else {
            return Err(Error::invalid(self.id(), "the F1 fit has no affine form", "use correspond.exhaustive with this fit"));
        };
        let svd = lin.d.clone().svd(true, false);
        let u = svd.u.as_ref().ok_or_else(|| Error::invalid(self.id(), "SVD failed", "report this bug"))?;
        let tol = 1e-10 * svd.singular_values.max().max(1e-300);
        let cols: Vec<usize> = (0..svd.singular_values.len()).filter(|&i| svd.singular_values[i] > tol).collect();
        let q = DMatrix::from_fn(u.nrows(), cols.len(), |r, c| u[(r, cols[c])]);
        let model = Model { lin, q, layout: &layout, beta: settings.beta };

        let mut seen: HashMap<Candidate, Eval> = HashMap::new();
        let eval = |c: Candidate, seen: &mut HashMap<Candidate, Eval>| -> Eval { *seen.entry(c).or_insert_with(|| model.eval(c)) };
        // 1. A pyramid: every `stride`-th sample, then around the best
        //    `seeds` at half the stride, down to full resolution.
        let mut level: Vec<(f64, Candidate)> = layout.candidates(stride).into_iter().map(|c| (eval(c, &mut seen).e, c)).collect();
        let mut step = stride;
        while step > 1 {
            level.sort_by(|a, b| a.0.total_cmp(&b.0));
            let finer = (step / 2).max(1);
            let mut next = Vec::new();
            for &(_, c) in level.iter().take(seeds) {
                for d in layout.neighbourhood_stepped(c, step, finer) {
                    next.push((eval(d, &mut seen).e, d));
                }
            }
            level = next;
            step = finer;
        }
        // 2. Full resolution around the final seeds.
        level.sort_by(|a, b| a.0.total_cmp(&b.0));
        for &(_, c) in level.iter().take(seeds) {
            for d in layout.neighbourhood(c, 1) {
                eval(d, &mut seen);
            }
        }
        // Exact energies: in-bounds candidates are exact; the rest get the
        // bounded F1 when their lower bound could still win.
        let mut exact: HashMap<Candidate, f64> = HashMap::new();
        let mut best = (f64::INFINITY, None);
        let settle = |seen: &HashMap<Candidate, Eval>, exact: &mut HashMap<Candidate, f64>, best: &mut (f64, Option<Candidate>)| -> Result<()> {
            for (&c, ev) in seen.iter() {
                if ev.in_bounds && ev.e < best.0 {
                    *best = (ev.e, Some(c));
                }
            }
            let mut outside: Vec<(&Candidate, &Eval)> = seen.iter().filter(|(c, ev)| !ev.in_bounds && !exact.contains_key(c)).collect();
            outside.sort_by(|a, b| a.1.e.total_cmp(&b.1.e));
            for (&c, ev) in outside {
                if ev.lb >= best.0 {
                    continue;
                }
                let (p, _) = layout.place(c);
                let f = problem.fit.fit(&p)?;
                let e = energy(&p, &f, layout.closed(), settings.beta);
                exact.insert(c, e);
                if e < best.0 {
                    *best = (e, Some(c));
                }
            }
            Ok(())
        };
        settle(&seen, &mut exact, &mut best)?;
        // 3. Descent over neighbouring samples at full resolution.
        loop {
            let Some(c) = best.1 else { break };
            let before = best.0;
            for d in layout.neighbourhood(c, 1) {
                eval(d, &mut seen);
            }
            settle(&seen, &mut exact, &mut best)?;
            if best.0 >= before {
                break;
            }
        }
        let c = best.1.ok_or_else(|| Error::invalid(format!("region `{}`", problem.region), "no candidate placement", "draw a longer stroke"))?;
        let (targets, u) = layout.place(c);
        Ok(Correspondence { targets, stroke_positions: to_sample_units(&layout, &u), energy: best.0, candidates: seen.len() + exact.len() })
    }
}
