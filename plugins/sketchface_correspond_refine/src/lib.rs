//! Correspondence strategy `correspond.refine`: the fast search's answer,
//! refined against the fit.
//!
//! The paper's search only chooses where the anchors (corners, ends) go and
//! spreads the other landmarks by a fixed rule. Starting from that answer
//! (`correspond.fast`), this alternates:
//!
//! 1. fit F1 to the current targets (the landmarks' fitted positions);
//! 2. re-assign every landmark, corners and ends included, to the stroke
//!    point nearest its fitted position, keeping the chain's order along
//!    the stroke (a monotone assignment by dynamic programming over stroke
//!    positions a quarter sample apart; spacing free);
//! 3. keep the new assignment only if its eq. 2 energy, with a fresh fit,
//!    is lower; stop when it is not, or the assignment stops changing.
//!
//! Step 3 makes the energy a strictly decreasing sequence from the fast
//! search's, so it never rises and the loop ends (the tests check both).
//! Parameters: `beta`, `spacing`, `stride`, `seeds` (as fast), `rounds` (8).

use std::sync::Arc;

use sketchface_core::{Correspondence, CorrespondenceProblem, CorrespondenceStrategy, Registry, Result, Vec3};
use sketchface_correspond::{Layout, Settings, energy, fast_search_from, search_params, to_sample_units};

const HALVINGS: usize = 4;
const ROUNDS: f64 = 30.0;

/// Registers `correspond.refine`.
pub fn plugin(registry: &mut Registry) {
    registry.register_correspondence(Arc::new(Refine));
}

/// The refinement against the fit.
#[derive(Clone, Copy, Debug, Default)]
pub struct Refine;

/// The monotone assignment of `fitted` landmarks to stroke positions
/// `start + dir * t`, `t` on a grid of `grid` steps over `span`, strictly
/// increasing along the chain, minimising the summed squared 3D distance.
fn assign(layout: &Layout, fitted: &[Vec3], start: f64, dir: f64, span: f64, grid: usize) -> Option<Vec<f64>> {
    let m = fitted.len();
    if grid < m || grid < 2 {
        return None;
    }
    // With the ends pinned (a partial stroke) the grid's ends are the
    // stroke's, and the first and last landmarks stay on them.
    let pinned = layout.ends_pinned();
    let h = if pinned { span / (grid - 1) as f64 } else { span / grid as f64 };
    let points: Vec<Vec3> = (0..grid).map(|g| layout.point_at(start + dir * (g as f64 * h))).collect();
    // best[g]: cheapest placement of landmarks 0..=i with landmark i at g.
    let mut best: Vec<f64> =
        points.iter().enumerate().map(|(g, p)| if pinned && g > 0 { f64::INFINITY } else { (p - fitted[0]).norm_squared() }).collect();
    let mut from: Vec<Vec<u32>> = Vec::with_capacity(m);
    from.push(vec![u32::MAX; grid]);
    for f in &fitted[1..] {
        let mut next = vec![f64::INFINITY; grid];
        let mut back = vec![u32::MAX; grid];
        // Prefix minimum over g' < g.
        let (mut run, mut arg) = (f64::INFINITY, u32::MAX);
        for g in 0..grid {
            if g > 0 && best[g - 1] < run {
                run = best[g - 1];
                arg = (g - 1) as u32;
            }
            if run.is_finite() {
                next[g] = run + (points[g] - f).norm_squared();
                back[g] = arg;
            }
        }
        best = next;
        from.push(back);
    }
    let mut g = if pinned { grid - 1 } else { (0..grid).min_by(|&a, &b| best[a].total_cmp(&best[b]))? };
    if !best[g].is_finite() {
        return None;
    }
    let mut t = vec![0.0; m];
    for i in (0..m).rev() {
        t[i] = g as f64 * h;
        if i > 0 {
            g = from[i][g] as usize;
        }
    }
    Some(t.iter().map(|t| start + dir * t).collect())
}

/// `correspond.refine`'s parameters.
pub const PARAMS: &[sketchface_core::ParamSpec] = &[
    sketchface_correspond::BETA,
    sketchface_correspond::SPACING,
    sketchface_correspond::STRIDE,
    sketchface_correspond::SEEDS,
    sketchface_core::ParamSpec::integer(
        "rounds",
        sketchface_core::ParamDefault::Number(ROUNDS),
        0,
        100,
        "rounds of monotone re-assignment after the fast search",
    ),
];

impl CorrespondenceStrategy for Refine {
    fn id(&self) -> &'static str {
        "correspond.refine"
    }

    fn description(&self) -> &'static str {
        "the fast search's answer refined against the F1 fit: monotone re-assignment of every landmark, spacing free, energy never rising"
    }

    fn params(&self) -> &'static [sketchface_core::ParamSpec] {
        PARAMS
    }

    fn correspond(&self, problem: &CorrespondenceProblem<'_>) -> Result<Correspondence> {
        self.solve(problem, None)
    }

    /// A preview's answer: the fast search descends from `previous`'s
    /// anchors (no pyramid), then the same rounds. Not used for the
    /// pipeline's second pass (`correspond_again` searches from scratch:
    /// started again there, two truth examples came back different).
    fn correspond_near(&self, problem: &CorrespondenceProblem<'_>, previous: &Correspondence) -> Result<Correspondence> {
        self.solve(problem, Some(previous))
    }
}

impl Refine {
    /// The search from scratch, or (`near`) descending from an earlier
    /// answer's anchors, then the monotone re-assignment rounds.
    fn solve(&self, problem: &CorrespondenceProblem<'_>, near: Option<&Correspondence>) -> Result<Correspondence> {
        let owner = self.id();
        let settings = Settings::from_problem(owner, problem, PARAMS)?;
        let layout = Layout::new(problem, settings.spacing)?;
        let (stride, seeds) = search_params(owner, problem, &layout)?;
        let rounds = problem.params.number(owner, "rounds", ROUNDS)? as usize;
        let starts = near.map(|p| layout.anchors_near(&p.stroke_positions)).unwrap_or_default();
        let (c, mut best_e, mut scored) = fast_search_from(problem, &layout, &settings, stride, seeds, &starts)?;
        let (mut targets, mut u) = layout.place(c);
        let total = layout.total_length();
        let grid = 4 * layout.samples();
        for _ in 0..rounds {
            let fitted = problem.fit.fit(&targets)?;
            // The chain's direction along the stroke, and where it starts.
            let (start, dir, span) = if layout.stroke_closed() {
                let dir = c.dir as f64;
                // Start half a landmark gap before the first landmark, so it
                // can move both ways; the chain spans less than the loop.
                let gap = total / fitted.len() as f64;
                (u[0] - dir * 0.5 * gap, dir, total * (1.0 - 1e-9))
            } else {
                let dir = if u[u.len() - 1] >= u[0] { 1.0 } else { -1.0 };
                let start = if dir > 0.0 { 0.0 } else { total };
                (start, dir, total)
            };
            let Some(proposal) = assign(&layout, &fitted, start, dir, span, grid) else { break };
            let wrapped: Vec<f64> = proposal.iter().map(|&x| if layout.stroke_closed() { x.rem_euclid(total) } else { x }).collect();
            if wrapped.iter().zip(&u).all(|(a, b)| (a - b).abs() < 1e-12 * total.max(1.0)) {
                break;
            }
            // The whole step, else halves of it towards the proposal (a
            // line search: still kept only when the energy falls).
            let mut moved = false;
            for k in 0..HALVINGS {
                let t = 0.5f64.powi(k as i32);
                let trial: Vec<f64> = u
                    .iter()
                    .zip(&proposal)
                    .map(|(&a, &b)| {
                        // Along the stroke from the current position; on a
                        // loop, the proposal's unwrapped offset.
                        let delta = if layout.stroke_closed() {
                            let d = (b - a).rem_euclid(total);
                            if d > 0.5 * total { d - total } else { d }
                        } else {
                            b - a
                        };
                        let x = a + t * delta;
                        if layout.stroke_closed() { x.rem_euclid(total) } else { x }
                    })
                    .collect();
                let p: Vec<Vec3> = trial.iter().map(|&x| layout.point_at(x)).collect();
                let e = energy(&p, &problem.fit.fit(&p)?, layout.closed(), settings.beta);
                scored += 1;
                if e < best_e {
                    best_e = e;
                    targets = p;
                    u = trial;
                    moved = true;
                    break;
                }
            }
            if !moved {
                break;
            }
        }
        let wrapped: Vec<f64> = u.iter().map(|&x| if layout.stroke_closed() { x.rem_euclid(total) } else { x }).collect();
        Ok(Correspondence { targets, stroke_positions: to_sample_units(&layout, &wrapped), energy: best_e, candidates: scored })
    }
}
