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
//!    bound is below the best exact energy so far get the exact bounded F1
//!    (the box QP of F1's Hessian, warm-started from the nearest fitted
//!    candidate), in order of their affine score, unless the region's own
//!    box fit (a dual bound along a few projected-gradient steps) or a
//!    fitted neighbour already bounds them at the best so far.
//! 3. **Coarse to fine**: the anchors first on every `stride`-th sample,
//!    then, level by level, around the `seeds` best at half the stride down
//!    to full resolution, then a descent over neighbouring samples until no
//!    neighbour is better.
//!
//! Step 3 is a search heuristic: the tests check that the choice equals
//! `correspond.exhaustive`'s on every test stroke (built-in and ICT, open
//! and closed regions, both drawing directions). Parameters: `beta`,
//! `spacing` (as exhaustive), `stride` (default: samples / 12, at least 1),
//! `seeds` (4).

use std::sync::Arc;

use sketchface_core::{Correspondence, CorrespondenceProblem, CorrespondenceStrategy, Registry, Result};
use sketchface_correspond::{Layout, Settings, fast_search_from, search_params, to_sample_units};

/// Registers `correspond.fast`.
pub fn plugin(registry: &mut Registry) {
    registry.register_correspondence(Arc::new(Fast));
}

/// The fast search.
#[derive(Clone, Copy, Debug, Default)]
pub struct Fast;

/// `correspond.fast`'s parameters.
pub const PARAMS: &[sketchface_core::ParamSpec] =
    &[sketchface_correspond::BETA, sketchface_correspond::SPACING, sketchface_correspond::STRIDE, sketchface_correspond::SEEDS];

impl CorrespondenceStrategy for Fast {
    fn id(&self) -> &'static str {
        "correspond.fast"
    }

    fn description(&self) -> &'static str {
        "the paper's search with F1's affine form, exact bounds where they matter, coarse-to-fine candidates"
    }

    fn params(&self) -> &'static [sketchface_core::ParamSpec] {
        PARAMS
    }

    fn correspond(&self, problem: &CorrespondenceProblem<'_>) -> Result<Correspondence> {
        self.solve(problem, None)
    }

    fn correspond_again(&self, problem: &CorrespondenceProblem<'_>, previous: &Correspondence) -> Result<Correspondence> {
        self.solve(problem, Some(previous))
    }
}

impl Fast {
    /// The search, from scratch or (`previous`) from an earlier answer on
    /// the same stroke (`fast_search_from`).
    fn solve(&self, problem: &CorrespondenceProblem<'_>, previous: Option<&Correspondence>) -> Result<Correspondence> {
        let settings = Settings::from_problem(self.id(), problem, PARAMS)?;
        let layout = Layout::new(problem, settings.spacing)?;
        let (stride, seeds) = search_params(self.id(), problem, &layout)?;
        let (c, energy, scored) = {
            let starts = previous.map(|p| layout.anchors_near(&p.stroke_positions)).unwrap_or_default();
            fast_search_from(problem, &layout, &settings, stride, seeds, &starts)?
        };
        let (targets, u) = layout.place(c);
        Ok(Correspondence { targets, stroke_positions: to_sample_units(&layout, &u), energy, candidates: scored })
    }
}
