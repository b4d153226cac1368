//! The strategies' shared parameters (`beta`, `spacing`, the fast search's
//! `stride` and `seeds`), declared once, and [`Settings`] read from them.

use sketchface_core::{CorrespondenceProblem, Error, ParamDefault, ParamSpec, Params, Result};

use crate::layout::Layout;

/// How landmarks between anchors are spaced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Spacing {
    /// Evenly by arc length (the paper).
    Even,
    /// In proportion to the chain's own arc length between the anchors.
    Proportional,
}

/// Search settings from the strategy parameters.
/// Eq. 2's bend weight, shared by every search.
pub const BETA: ParamSpec =
    ParamSpec::number("beta", 0.01, 0.0, 100.0, "eq. 2's bend weight, over the rig's length scale squared (0: position alone)");
/// How landmarks between anchors spread along the stroke.
pub const SPACING: ParamSpec =
    ParamSpec::choice("spacing", "proportional", &["proportional", "even"], "landmarks between anchors: spaced as on the face, or evenly");
/// The fast search's first-level stride.
pub const STRIDE: ParamSpec = ParamSpec::integer(
    "stride",
    ParamDefault::Derived("samples / 12"),
    1,
    100_000,
    "the fast search's coarse level scores every stride-th stroke sample",
);
/// The fast search's seeds (default [`SEEDS_DEFAULT`]).
pub const SEEDS: ParamSpec = ParamSpec::integer(
    "seeds",
    ParamDefault::Number(SEEDS_DEFAULT as f64),
    1,
    10_000,
    "the fast search's best coarse candidates refined by descent",
);

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    pub beta: f64,
    pub spacing: Spacing,
}

impl Settings {
    /// Checks the parameters against the strategy's declarations (`specs`)
    /// and reads `beta` (0.01, relative to the rig's length scale) and
    /// `spacing` (`proportional` | `even`, default proportional: measured to
    /// halve the correspondence error, see BENCHMARKS.md). The `beta` kept is
    /// `beta * length_scale^2`, in the rig's squared units, as [`energy`]
    /// uses it.
    ///
    /// # Errors
    /// [`Error::Invalid`] for unknown parameters or values.
    pub fn from_problem(owner: &str, problem: &CorrespondenceProblem<'_>, specs: &[ParamSpec]) -> Result<Self> {
        let s = problem.length_scale;
        if !(s.is_finite() && s > 0.0) {
            return Err(Error::invalid(owner, format!("length scale {s}"), "the rig's length scale must be finite and positive"));
        }
        let mut settings = Self::from_params(owner, problem.params, specs)?;
        settings.beta *= s * s;
        Ok(settings)
    }

    /// As [`Settings::from_problem`] with `beta` as given (length scale 1).
    ///
    /// # Errors
    /// [`Error::Invalid`] for unknown parameters or values.
    pub fn from_params(owner: &str, params: &Params, specs: &[ParamSpec]) -> Result<Self> {
        params.validate(owner, specs)?;
        let beta = params.number(owner, "beta", 0.01)?;
        let spacing = if params.text(owner, "spacing", "proportional")? == "even" { Spacing::Even } else { Spacing::Proportional };
        Ok(Self { beta, spacing })
    }
}

/// The fast search's default number of seeds: 4. Measured (BENCHMARKS.md,
/// issue 23): 8 and 4 seeds give the same answer on every example (their
/// `eval --json` identical but for timings) and on 1,000 random strokes
/// (none above the exhaustive search's energy, against 7 with one seed),
/// and 4 fits 14 % fewer candidates exactly on ICT's five regions.
pub const SEEDS_DEFAULT: usize = 4;

/// The fast search's `stride` (default: samples / 12) and `seeds`
/// ([`SEEDS_DEFAULT`]).
///
/// # Errors
/// [`Error::Invalid`] for non-numbers.
pub fn search_params(owner: &str, problem: &CorrespondenceProblem<'_>, layout: &Layout) -> Result<(usize, usize)> {
    let n = layout.samples();
    let stride = problem.params.number(owner, "stride", (n as f64 / 12.0).floor().max(1.0))? as usize;
    let seeds = problem.params.number(owner, "seeds", SEEDS_DEFAULT as f64)? as usize;
    Ok((stride, seeds))
}
