//! The search space and score of the correspondence (paper section 3.3),
//! shared by the strategies.
//!
//! A *candidate* puts the chain's anchors at stroke samples: an open chain's
//! two ends, a closed chain's two corners (the mouth corners), or, for a
//! closed chain without corners, its first landmark (a cyclic shift). The
//! landmarks between two anchors are spread along the stroke by arc length
//! (of the lifted 3D stroke), `even`ly (the paper) or in `proportion` to the
//! chain's own arc length. Closed strokes are tried in both directions; an
//! open chain's ends may land either way round. The score is eq. 2:
//!
//! `E = sum_i ||P_i - F_i||^2 + beta |theta_P,i - theta_F,i|`,
//! `theta_k,i = unit(k_{i-1} - k_i) . unit(k_{i+1} - k_i)`,
//!
//! with `P` the candidate's targets and `F = F1(P)` the fitted landmarks.
//! `beta` is relative to the rig's length scale `s`
//! (`CorrespondenceProblem::length_scale`, 1 on ICT in centimetres): the
//! bend term is weighed by `beta s^2`, so a rig in metres makes the same
//! choice as its copy in centimetres. The default, 0.01, weighs a bend
//! difference of 0.1 like a 0.03 s position error per landmark. Measured on strokes made from known
//! expressions (BENCHMARKS.md), larger values only moved the corners away
//! from the truth on clean strokes; the bend term is kept for rough,
//! hand-drawn ones, where the paper found it places the corners.

//! The files, by what they do: `settings` (the shared parameters),
//! `layout` (the search space), `energy` (the score), `search` (the fast
//! search), `bounds` (its exact fits and the lower bounds that skip them),
//! `settle` (landmarks settled on the stroke after the search).

mod bounds;
mod energy;
mod layout;
mod search;
mod settings;
mod settle;
#[cfg(test)]
mod tests;

pub use bounds::{bounded_fit, box_residual_lower_bound, gap_lower_bound, neighbour_root_bounds};
pub use energy::{bend, energy};
pub use layout::{Candidate, Layout};
pub use search::{FastOptions, FastSearch, fast_search, fast_search_from, fast_search_with};
pub use settings::{BETA, SEEDS, SEEDS_DEFAULT, SPACING, STRIDE, Settings, Spacing, search_params};
pub use settle::{settle, settle_spaced, synthetic_stroke, to_sample_units};
