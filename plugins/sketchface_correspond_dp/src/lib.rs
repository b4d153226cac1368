//! Correspondence strategy `correspond.dp`: better than the paper.
//!
//! The paper fixes how landmarks are spaced between the anchors; a stroke
//! whose feature stretched unevenly (an open jaw lengthens the lower lip)
//! then puts every landmark a little off. This strategy starts from the
//! paper's best candidate (found as by `correspond.fast`) and lets each
//! landmark's place on the stroke vary, keeping the chain's order along the
//! stroke (a monotone assignment):
//!
//! 1. fit F1 to the current targets;
//! 2. with that fit held, dynamic programming over the landmarks chooses
//!    each one's position among `2 window + 1` places around its current one
//!    (spaced a quarter sample apart), minimising the eq. 2 energy; the bend
//!    term couples three consecutive landmarks, so the DP state is a pair;
//! 3. the proposal is scored with a fresh F1 fit and the true eq. 2 energy,
//!    and kept only if that is lower; repeat up to `rounds` times.
//!
//! Because only improvements are kept, the energy is never higher than the
//! paper's search (the tests check it against `correspond.exhaustive`).
//! Parameters: `beta`, `spacing`, `stride`, `seeds` (as fast), `window`
//! (8), `rounds` (6).

use std::sync::Arc;

use sketchface_core::{Correspondence, CorrespondenceProblem, CorrespondenceStrategy, Registry, Result, Vec3};
use sketchface_correspond::{Layout, Settings, bend, energy, fast_search, search_params, to_sample_units};

/// Registers `correspond.dp`.
pub fn plugin(registry: &mut Registry) {
    registry.register_correspondence(Arc::new(Dp));
}

/// The dynamic-programming refinement.
#[derive(Clone, Copy, Debug, Default)]
pub struct Dp;

/// One DP pass: new arc-length positions for every landmark, monotone in
/// `dir`, each within `window` steps of `h` around `u`, minimising eq. 2
/// with the fitted landmarks `fitted` held (bend of the wrap-around
/// triples of a closed chain left out of the proposal).
// The DP's tables are indexed by candidate positions on both sides of a
// step (`cost[a][b]`): loops over the indices read as the recurrence does.
#[allow(clippy::needless_range_loop)]
fn dp_pass(layout: &Layout, u: &[f64], fitted: &[Vec3], beta: f64, dir: f64, h: f64, window: usize) -> Option<Vec<f64>> {
    let m = u.len();
    let k = 2 * window + 1;
    let opts: Vec<Vec<f64>> = u.iter().map(|&c| (0..k).map(|j| c + dir * h * (j as f64 - window as f64)).collect()).collect();
    let pts: Vec<Vec<Vec3>> = opts.iter().map(|o| o.iter().map(|&x| layout.point_at(x)).collect()).collect();
    let theta_f = bend(fitted, layout.closed());
    let pos = |i: usize, a: usize| (pts[i][a] - fitted[i]).norm_squared();
    let ordered = |i: usize, a: usize, b: usize| dir * (opts[i + 1][b] - opts[i][a]) > 1e-12;
    let bend_at = |i: usize, a: usize, b: usize, c: usize| {
        let (p, q, r) = (pts[i - 1][a], pts[i][b], pts[i + 1][c]);
        let (x, y) = (p - q, r - q);
        let (nx, ny) = (x.norm(), y.norm());
        let t = if nx == 0.0 || ny == 0.0 { 0.0 } else { x.dot(&y) / (nx * ny) };
        beta * (t - theta_f[i]).abs()
    };
    // cost[a][b]: best cost of landmarks 0..=i with landmark i-1 at a, i at b.
    let inf = f64::INFINITY;
    let mut cost = vec![vec![inf; k]; k];
    let mut back: Vec<Vec<Vec<usize>>> = Vec::with_capacity(m);
    for a in 0..k {
        for b in 0..k {
            if ordered(0, a, b) {
                cost[a][b] = pos(0, a) + pos(1, b);
            }
        }
    }
    back.push(vec![vec![0; k]; k]);
    back.push(vec![vec![0; k]; k]);
    for i in 1..m - 1 {
        let mut next = vec![vec![inf; k]; k];
        let mut arg = vec![vec![usize::MAX; k]; k];
        for b in 0..k {
            for c in 0..k {
                if !ordered(i, b, c) {
                    continue;
                }
                let add = pos(i + 1, c);
                for a in 0..k {
                    let v = cost[a][b];
                    if !v.is_finite() {
                        continue;
                    }
                    let total = v + add + bend_at(i, a, b, c);
                    if total < next[b][c] {
                        next[b][c] = total;
                        arg[b][c] = a;
                    }
                }
            }
        }
        cost = next;
        back.push(arg);
    }
    let (mut a, mut b) = (0, 0);
    let mut best = inf;
    for x in 0..k {
        for y in 0..k {
            if cost[x][y] < best {
                best = cost[x][y];
                a = x;
                b = y;
            }
        }
    }
    if !best.is_finite() {
        return None;
    }
    let mut choice = vec![0usize; m];
    choice[m - 1] = b;
    choice[m - 2] = a;
    for i in (2..m).rev() {
        let prev = back[i][choice[i - 1]][choice[i]];
        if prev == usize::MAX {
            return None;
        }
        choice[i - 2] = prev;
    }
    let out: Vec<f64> = (0..m).map(|i| opts[i][choice[i]]).collect();
    // A closed chain must not wrap past its own start.
    if layout.stroke_closed() && dir * (out[m - 1] - out[0]) >= layout.total_length() {
        return None;
    }
    if !layout.stroke_closed() && out.iter().any(|&x| x < 0.0 || x > layout.total_length()) {
        return None;
    }
    Some(out)
}

/// `correspond.dp`'s parameters.
pub const PARAMS: &[sketchface_core::ParamSpec] = &[
    sketchface_correspond::BETA,
    sketchface_correspond::SPACING,
    sketchface_correspond::STRIDE,
    sketchface_correspond::SEEDS,
    sketchface_core::ParamSpec::integer(
        "window",
        sketchface_core::ParamDefault::Number(8.0),
        1,
        64,
        "each round places each landmark among 2 window + 1 samples around its current one",
    ),
    sketchface_core::ParamSpec::integer("rounds", sketchface_core::ParamDefault::Number(6.0), 0, 100, "re-assignment rounds"),
];

impl CorrespondenceStrategy for Dp {
    fn id(&self) -> &'static str {
        "correspond.dp"
    }

    fn description(&self) -> &'static str {
        "better than the paper: eq. 2 over monotone assignments with free spacing (dynamic programming), never worse than exhaustive"
    }

    fn params(&self) -> &'static [sketchface_core::ParamSpec] {
        PARAMS
    }

    fn correspond(&self, problem: &CorrespondenceProblem<'_>) -> Result<Correspondence> {
        let settings = Settings::from_problem(self.id(), problem, PARAMS)?;
        let layout = Layout::new(problem, settings.spacing)?;
        let (stride, seeds) = search_params(self.id(), problem, &layout)?;
        let window = problem.params.number(self.id(), "window", 8.0)? as usize;
        let rounds = problem.params.number(self.id(), "rounds", 6.0)? as usize;
        let (c, mut best_e, mut scored) = fast_search(problem, &layout, &settings, stride, seeds)?;
        let (mut targets, u0) = layout.place(c);
        // Unwrap the positions so they increase along `dir`.
        let dir = if layout.stroke_closed() {
            c.dir as f64
        } else if u0[u0.len() - 1] >= u0[0] {
            1.0
        } else {
            -1.0
        };
        let mut u = u0.clone();
        if layout.stroke_closed() {
            for i in 1..u.len() {
                let step = (dir * (u0[i] - u0[i - 1])).rem_euclid(layout.total_length());
                u[i] = u[i - 1] + dir * step;
            }
        }
        let h = layout.total_length() / (4.0 * layout.samples() as f64);
        for _ in 0..rounds {
            let fitted = problem.fit.fit(&targets)?;
            let Some(proposal) = dp_pass(&layout, &u, &fitted, settings.beta, dir, h, window) else { break };
            let p: Vec<Vec3> = proposal.iter().map(|&x| layout.point_at(x)).collect();
            let e = energy(&p, &problem.fit.fit(&p)?, layout.closed(), settings.beta);
            scored += 1;
            if e < best_e {
                best_e = e;
                targets = p;
                u = proposal;
            } else {
                break;
            }
        }
        let wrapped: Vec<f64> = u.iter().map(|&x| if layout.stroke_closed() { x.rem_euclid(layout.total_length()) } else { x }).collect();
        Ok(Correspondence { targets, stroke_positions: to_sample_units(&layout, &wrapped), energy: best_e, candidates: scored })
    }
}
