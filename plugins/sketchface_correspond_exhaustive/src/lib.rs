//! Correspondence strategy `correspond.exhaustive`: the paper's search
//! exactly (section 3.3). Every placement of the anchors at stroke samples,
//! the other landmarks spread by arc length between them, a full F1 solve
//! per candidate, the eq. 2 energy; the lowest wins. The reference the other
//! strategies are checked against. Parameters: `beta` (0.01), `spacing`
//! (`proportional` | `even`).

use std::sync::Arc;

use sketchface_core::{Correspondence, CorrespondenceProblem, CorrespondenceStrategy, Registry, Result};
use sketchface_correspond::{Layout, Settings, energy, to_sample_units};

/// Registers `correspond.exhaustive`.
pub fn plugin(registry: &mut Registry) {
    registry.register_correspondence(Arc::new(Exhaustive));
}

/// The paper's search.
#[derive(Clone, Copy, Debug, Default)]
pub struct Exhaustive;

/// `correspond.exhaustive`'s parameters.
pub const PARAMS: &[sketchface_core::ParamSpec] = &[sketchface_correspond::BETA, sketchface_correspond::SPACING];

impl CorrespondenceStrategy for Exhaustive {
    fn id(&self) -> &'static str {
        "correspond.exhaustive"
    }

    fn description(&self) -> &'static str {
        "the paper's search: anchors at every pair of stroke samples, a full F1 solve per candidate"
    }

    fn params(&self) -> &'static [sketchface_core::ParamSpec] {
        PARAMS
    }

    fn correspond(&self, problem: &CorrespondenceProblem<'_>) -> Result<Correspondence> {
        let settings = Settings::from_problem(self.id(), problem, PARAMS)?;
        let layout = Layout::new(problem, settings.spacing)?;
        let candidates = layout.candidates(1);
        let mut best: Option<(f64, Vec<sketchface_core::Vec3>, Vec<f64>)> = None;
        for &c in &candidates {
            let (p, u) = layout.place(c);
            let f = problem.fit.fit(&p)?;
            let e = energy(&p, &f, layout.closed(), settings.beta);
            if best.as_ref().is_none_or(|b| e < b.0) {
                best = Some((e, p, u));
            }
        }
        let (energy, targets, u) = best.ok_or_else(|| {
            sketchface_core::Error::invalid(format!("region `{}`", problem.region), "no candidate placement", "draw a longer stroke")
        })?;
        Ok(Correspondence { targets, stroke_positions: to_sample_units(&layout, &u), energy, candidates: candidates.len() })
    }
}
