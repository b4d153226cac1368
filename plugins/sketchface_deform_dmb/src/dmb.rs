//! Direct-Manipulation Blendshapes (Lewis & Anjyo, IEEE CG&A 30(4), 2010):
//! the weights that bring a rig's landmark vertices near 3D targets while
//! staying close to a starting pose.
//!
//! `min_w ||B_M(w) - P||^2 + alpha s^2 ||w - w0||^2 (+ sparsity s^2 sum_k
//! mu_k w_k`, the animator prior, see [`DmbOptions::sparsity`]), with `B_M(w) = b0 + D w`
//! the blend at the landmarks (3 rows each) and, by default, `0 <= w <= 1`.
//! `s` is the rig's length scale (`Rig::length_scale`, 1 on ICT in
//! centimetres), so `alpha` is a plain number: a rig and its copy in other
//! units get the same weights. Below, `alpha` stands for `alpha s^2`.
//! Unbounded, `(D^T D + alpha I) w = D^T (P - b0) + alpha w0`; bounded, the
//! same quadratic over the box, solved exactly by [`crate::box_qp`].
//! `D^T D + alpha I` and its Cholesky factor are computed once per landmark
//! set; a solve costs one `D^T` product and a back-substitution (plus
//! active-set steps when bounds bind).

use nalgebra::{Cholesky, DMatrix, DVector, Dyn, Matrix3};
use sketchface_core::{Error, ParamDefault, ParamSpec, Params, Result, Rig, Vec3};

use crate::box_qp::{Bound, solve_box_qp};

/// The prior jobs get unless they name one (`plain` or `animator`).
pub const DEFAULT_PRIOR: &str = "animator";
/// The animator prior's `sparsity`.
pub const ANIMATOR_SPARSITY: f64 = 0.2;

/// F1's parameters (`fit.dmb`'s and `deform.dmb`'s).
pub const PARAMS: &[ParamSpec] = &[
    ParamSpec::log_number("alpha", 0.1, 0.0, 1e4, "weight of the weights' size, over the rig's length scale squared (the paper's alpha)"),
    ParamSpec::flag("bounded", true, "keep every weight within its bounds"),
    ParamSpec::number("lower", 0.0, -1e3, 1e3, "every shape's lower bound"),
    ParamSpec::number("upper", 1.0, -1e3, 1e3, "every shape's upper bound"),
    ParamSpec::text("bounds", "", "bounds per shape: `jawOpen=0..0.6, mouthSmile_L=-0.5..1`"),
    ParamSpec::choice(
        "prior",
        DEFAULT_PRIOR,
        &["animator", "plain"],
        "animator: few shapes, each paying for the motion it makes; plain: the paper's alpha alone",
    ),
    ParamSpec {
        name: "sparsity",
        kind: sketchface_core::ParamKind::Number { min: 0.0, max: 1e3, log: false },
        default: ParamDefault::Derived("0.2 with the animator prior, 0 with plain"),
        doc: "the animator prior's cost of motion",
    },
];

/// F1's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct DmbOptions {
    /// Weight of `||w - w0||^2` relative to the rig's length scale squared
    /// (the paper's alpha; default 0.1).
    pub alpha: f64,
    /// Per-shape `(lower, upper)` bounds; `None` solves unbounded.
    pub bounds: Option<(Vec<f64>, Vec<f64>)>,
    /// Weight of the animator prior's cost of motion, `sparsity s^2 sum_k
    /// mu_k |w_k|` with `mu_k` shape k's largest displacement over the
    /// length scale (0: the paper's plain prior). See [`Dmb::new`].
    pub sparsity: f64,
}

impl DmbOptions {
    /// alpha 0.1 and `[0, 1]` bounds for every shape of `rig`.
    pub fn default_for(rig: &Rig) -> Self {
        Self { alpha: 0.1, bounds: Some((vec![0.0; rig.shapes.len()], vec![1.0; rig.shapes.len()])), sparsity: 0.0 }
    }

    /// Reads `alpha`, `bounded` (default true), `lower` and `upper` (default
    /// 0 and 1 for every shape), `bounds` (per shape, text like
    /// `"jawOpen=0..0.6, mouthSmile_L=-0.5..1"`), `prior` (`animator`, default,
    /// or `plain`) and `sparsity` (default: the prior's, 0.2 or 0).
    ///
    /// # Errors
    /// [`Error::Invalid`] for unknown parameters or shapes, negative alpha,
    /// malformed or empty ranges.
    pub fn from_params(rig: &Rig, params: &Params) -> Result<Self> {
        Self::read("deform.dmb", rig, params)
    }

    /// As [`DmbOptions::from_params`], errors naming `owner` (the plugin
    /// the parameters were given to).
    ///
    /// # Errors
    /// As [`DmbOptions::from_params`].
    pub fn read(owner: &str, rig: &Rig, params: &Params) -> Result<Self> {
        params.validate(owner, PARAMS)?;
        let alpha = params.number(owner, "alpha", 0.1)?;
        let prior_sparsity = if params.text(owner, "prior", DEFAULT_PRIOR)? == "plain" { 0.0 } else { ANIMATOR_SPARSITY };
        let sparsity = params.number(owner, "sparsity", prior_sparsity)?;
        if !params.flag(owner, "bounded", true)? {
            return Ok(Self { alpha, bounds: None, sparsity });
        }
        let n = rig.shapes.len();
        let mut lower = vec![params.number(owner, "lower", 0.0)?; n];
        let mut upper = vec![params.number(owner, "upper", 1.0)?; n];
        for item in params.text(owner, "bounds", "")?.split([',', ';']).map(str::trim).filter(|s| !s.is_empty()) {
            let bad = || {
                Error::invalid(
                    owner,
                    format!("bound `{item}` is not `shape=lower..upper`"),
                    "write bounds like `jawOpen=0..0.6, mouthSmile_L=-0.5..1`",
                )
            };
            let (name, range) = item.split_once('=').ok_or_else(bad)?;
            let (lo, hi) = range.split_once("..").ok_or_else(bad)?;
            let (lo, hi): (f64, f64) = (lo.trim().parse().map_err(|_| bad())?, hi.trim().parse().map_err(|_| bad())?);
            let k = rig.shape_index(name.trim()).ok_or_else(|| {
                Error::invalid(
                    owner,
                    format!("bound for unknown shape `{}`", name.trim()),
                    format!("shapes: {}", rig.shape_names().join(", ")),
                )
            })?;
            lower[k] = lo;
            upper[k] = hi;
        }
        for k in 0..n {
            if lower[k].partial_cmp(&upper[k]).is_none_or(|o| o == std::cmp::Ordering::Greater)
                || !lower[k].is_finite()
                || !upper[k].is_finite()
            {
                return Err(Error::invalid(
                    owner,
                    format!("shape `{}` has bounds {}..{}", rig.shapes[k].name, lower[k], upper[k]),
                    "each bound needs finite lower <= upper",
                ));
            }
        }
        Ok(Self { alpha, bounds: Some((lower, upper)), sparsity })
    }
}

/// F1 prepared for one landmark set.
#[derive(Clone, Debug)]
pub struct Dmb {
    landmarks: Vec<u32>,
    /// `D^T`: shapes x (3 x landmarks).
    dt: DMatrix<f64>,
    /// Neutral landmark positions, stacked (3 x landmarks).
    b0: DVector<f64>,
    /// `D^T D + alpha I`.
    h: DMatrix<f64>,
    chol: Cholesky<f64, Dyn>,
    options: DmbOptions,
    /// `alpha * scale^2`, the rig's length scale squared making alpha a
    /// plain number (see `sketchface_core::units`).
    alpha_len: f64,
    /// The animator prior's linear cost of each shape's weight
    /// (`sparsity s^2 mu_k`; zero for the plain prior and for shapes
    /// allowed below zero).
    cost: DVector<f64>,
}

/// F1's answer.
#[derive(Clone, Debug, PartialEq)]
pub struct DmbSolution {
    /// One weight per shape.
    pub weights: Vec<f64>,
    /// Which bounds are active at the solution.
    pub active: Vec<Bound>,
    /// Active-set steps taken (0 when no bound binds).
    pub steps: usize,
}

impl Dmb {
    /// Prepares F1 for `landmarks` (vertex indices, distinct).
    ///
    /// # Errors
    /// [`Error::Invalid`] for an empty, out-of-range or repeated landmark, a
    /// rig without shapes, or `alpha = 0` with too few landmarks to
    /// determine every weight.
    pub fn new(rig: &Rig, landmarks: &[u32], options: DmbOptions) -> Result<Self> {
        Self::build(rig, landmarks, options, true)
    }

    /// [`Dmb::new`]; without `factor` the normal matrix and its factor are
    /// left as the identity, for a caller that maps `D` first and factors
    /// then ([`Dmb::with_maps`]).
    fn build(rig: &Rig, landmarks: &[u32], options: DmbOptions, factor: bool) -> Result<Self> {
        const OWNER: &str = "deform.dmb";
        let n = rig.shapes.len();
        if n == 0 {
            return Err(Error::invalid(
                OWNER,
                format!("rig `{}` has no blendshapes", rig.name),
                "F1 solves for blendshape weights: use a rig with shapes",
            ));
        }
        if landmarks.is_empty() {
            return Err(Error::invalid(OWNER, "no landmark vertices", "constrain at least one vertex"));
        }
        let mut seen = std::collections::HashSet::new();
        for (k, &v) in landmarks.iter().enumerate() {
            if v as usize >= rig.vertex_count() {
                return Err(Error::invalid(
                    OWNER,
                    format!("landmark vertex {v} (entry {k}) is out of range: the rig has {} vertices", rig.vertex_count()),
                    "use 0-based vertex indices of this rig",
                ));
            }
            if !seen.insert(v) {
                return Err(Error::invalid(OWNER, format!("vertex {v} is constrained twice"), "give each vertex one target"));
            }
        }
        if let Some((lo, hi)) = &options.bounds
            && (lo.len() != n || hi.len() != n)
        {
            return Err(Error::invalid(OWNER, "bounds do not have one entry per shape", "give one lower and upper bound per shape"));
        }
        let m = landmarks.len();
        let dt = (*rig.landmark_deltas(landmarks)).clone();
        let b0 = DVector::from_fn(3 * m, |r, _| rig.neutral.positions[landmarks[r / 3] as usize][r % 3]);
        let scale = rig.length_scale();
        let alpha_len = options.alpha * scale.powi(2);
        let cost = motion_cost(rig, &options);
        let h = if factor { &dt * dt.transpose() + DMatrix::identity(n, n) * alpha_len } else { DMatrix::identity(n, n) };
        let chol = Cholesky::new(h.clone()).ok_or_else(|| {
            Error::invalid(
                OWNER,
                format!("the weights are undetermined: alpha = {} and {m} landmarks do not pin down {n} shapes", options.alpha),
                "use alpha > 0 (the paper uses 0.1), or more landmarks",
            )
        })?;
        Ok(Self { landmarks: landmarks.to_vec(), dt, b0, h, chol, options, alpha_len, cost })
    }

    /// F1 with each landmark held to a camera ray instead of a point: the
    /// residual of landmark `k` is its distance to the ray through
    /// `origins[k]` along the unit `directions[k]`, so the solver, not the
    /// lifting, decides depth. Solve with zero targets
    /// (`solve(&vec![Vec3::zeros(); m], w0)`); read positions from the rig.
    ///
    /// # Errors
    /// As [`Dmb::new`], and for a count mismatch.
    pub fn with_rays(rig: &Rig, landmarks: &[u32], origins: &[Vec3], directions: &[Vec3], options: DmbOptions) -> Result<Self> {
        if origins.len() != landmarks.len() || directions.len() != landmarks.len() {
            return Err(Error::invalid("deform.dmb", "one ray per landmark is needed", "give one origin and direction per landmark"));
        }
        let maps: Vec<(Matrix3<f64>, Vec3)> = origins
            .iter()
            .zip(directions)
            .map(|(o, dir)| {
                let u = dir.normalize();
                let proj = Matrix3::identity() - u * u.transpose();
                (proj, -(proj * o))
            })
            .collect();
        Self::with_maps(rig, landmarks, &maps, options)
            .map_err(|_| Error::invalid("deform.dmb", "the ray-constrained weights are undetermined", "use alpha > 0"))
    }

    /// F1 with each landmark seen through an affine map `A_k x + a_k`: the
    /// residual of landmark `k` is `A_k B_k(w) + a_k - P_k`. Rays are the
    /// map onto the plane across the ray; the correspondence search uses
    /// the camera's projection linearised at the neutral landmark
    /// (`ScreenPlane::linearised`), targets being stroke points on that
    /// plane.
    ///
    /// # Errors
    /// As [`Dmb::new`], for a count mismatch, and when the mapped problem
    /// leaves the weights undetermined.
    pub fn with_maps(rig: &Rig, landmarks: &[u32], maps: &[(Matrix3<f64>, Vec3)], options: DmbOptions) -> Result<Self> {
        if maps.len() != landmarks.len() {
            return Err(Error::invalid("deform.dmb", "one map per landmark is needed", "give one map per landmark"));
        }
        let mut d = Self::build(rig, landmarks, options, false)?;
        let n = d.dt.nrows();
        for (k, (a, off)) in maps.iter().enumerate() {
            for s in 0..n {
                let v = a * Vec3::new(d.dt[(s, 3 * k)], d.dt[(s, 3 * k + 1)], d.dt[(s, 3 * k + 2)]);
                for c in 0..3 {
                    d.dt[(s, 3 * k + c)] = v[c];
                }
            }
            let b = a * Vec3::new(d.b0[3 * k], d.b0[3 * k + 1], d.b0[3 * k + 2]) + off;
            for c in 0..3 {
                d.b0[3 * k + c] = b[c];
            }
        }
        d.h = &d.dt * d.dt.transpose() + DMatrix::identity(n, n) * d.alpha_len;
        d.chol = Cholesky::new(d.h.clone())
            .ok_or_else(|| Error::invalid("deform.dmb", "the mapped weights are undetermined", "use alpha > 0"))?;
        Ok(d)
    }

    /// The landmark vertices, in order.
    pub fn landmarks(&self) -> &[u32] {
        &self.landmarks
    }

    /// The options this was prepared with.
    pub fn options(&self) -> &DmbOptions {
        &self.options
    }

    /// The problem's parts, for callers that assemble F1 over parts of the
    /// landmarks (partial strokes): `D^T` (shapes x 3 landmarks, as mapped),
    /// the stacked `b0`, `alpha s^2`, and the prior's linear cost (so that
    /// `H = D^T D + alpha s^2 I` and `g = D^T (P - b0) + alpha s^2 w0 - cost`).
    pub fn parts(&self) -> (&DMatrix<f64>, &DVector<f64>, f64, &DVector<f64>) {
        (&self.dt, &self.b0, self.alpha_len, &self.cost)
    }

    fn check_targets(&self, targets: &[Vec3]) -> Result<()> {
        if targets.len() != self.landmarks.len() {
            return Err(Error::invalid(
                "deform.dmb",
                format!("{} targets for {} landmarks", targets.len(), self.landmarks.len()),
                "give one target per landmark",
            ));
        }
        if let Some(k) = targets.iter().position(|t| !t.iter().all(|c| c.is_finite())) {
            return Err(Error::invalid(
                "deform.dmb",
                format!("target of vertex {} is not finite: {:?}", self.landmarks[k], targets[k]),
                "give finite coordinates",
            ));
        }
        Ok(())
    }

    /// Solves for the weights. `w0`: the starting pose (default zero).
    ///
    /// # Errors
    /// [`Error::Invalid`] for a wrong number of targets or non-finite values.
    pub fn solve(&self, targets: &[Vec3], w0: Option<&[f64]>) -> Result<DmbSolution> {
        self.solve_from(targets, w0, None)
    }

    /// As [`Dmb::solve`], with the bounded search started from `start`
    /// (e.g. the previous solution of a nearby problem, whose active bounds
    /// are then usually right at once). The answer is the same exact
    /// minimiser; only the number of active-set steps changes.
    ///
    /// # Errors
    /// As [`Dmb::solve`].
    pub fn solve_from(&self, targets: &[Vec3], w0: Option<&[f64]>, start: Option<&[f64]>) -> Result<DmbSolution> {
        self.check_targets(targets)?;
        let n = self.dt.nrows();
        let w0 = match w0 {
            Some(w) if w.len() == n => DVector::from_column_slice(w),
            Some(w) => {
                return Err(Error::invalid("deform.dmb", format!("{} start weights for {n} shapes", w.len()), "give one weight per shape"));
            }
            None => DVector::zeros(n),
        };
        let p = DVector::from_fn(3 * targets.len(), |r, _| targets[r / 3][r % 3]);
        let g = &self.dt * (p - &self.b0) + &w0 * self.alpha_len - &self.cost;
        let free = self.chol.solve(&g);
        let Some((lower, upper)) = &self.options.bounds else {
            return Ok(DmbSolution { weights: free.as_slice().to_vec(), active: vec![Bound::Free; n], steps: 0 });
        };
        if (0..n).all(|i| free[i] >= lower[i] && free[i] <= upper[i]) {
            return Ok(DmbSolution { weights: free.as_slice().to_vec(), active: vec![Bound::Free; n], steps: 0 });
        }
        let from = match start {
            Some(st) if st.len() == n => DVector::from_column_slice(st),
            _ => free,
        };
        let s = solve_box_qp(&self.h, &g, lower, upper, &from)
            .ok_or_else(|| Error::invalid("deform.dmb", "the bounded solve did not converge", "report this bug with the targets"))?;
        Ok(DmbSolution { weights: s.w.as_slice().to_vec(), active: s.state, steps: s.steps })
    }

    /// Landmark positions of `B(w)`: `b0 + D w`.
    pub fn landmark_positions(&self, weights: &[f64]) -> Vec<Vec3> {
        let w = DVector::from_column_slice(weights);
        let p = self.dt.tr_mul(&w) + &self.b0;
        (0..self.landmarks.len()).map(|k| Vec3::new(p[3 * k], p[3 * k + 1], p[3 * k + 2])).collect()
    }

    /// The affine form `w = G P + g0` (exact while no bound is active), for
    /// starting weights `w0` (default zero).
    pub fn linear_fit(&self, w0: Option<&[f64]>) -> sketchface_core::LinearFit {
        let n = self.dt.nrows();
        let w0 = w0.map_or_else(|| DVector::zeros(n), DVector::from_column_slice);
        let g = self.chol.solve(&self.dt);
        let g0 = self.chol.solve(&(w0 * self.alpha_len - &self.dt * &self.b0 - &self.cost));
        let (lower, upper) = match &self.options.bounds {
            Some((lo, hi)) => (lo.clone(), hi.clone()),
            None => (vec![f64::NEG_INFINITY; n], vec![f64::INFINITY; n]),
        };
        sketchface_core::LinearFit { g, g0, d: self.dt.transpose(), b0: self.b0.clone(), h: self.h.clone(), lower, upper }
    }

    /// The quadratic `(H, g)` of the problem for `targets` and `w0`, for
    /// optimality checks.
    pub fn quadratic(&self, targets: &[Vec3], w0: &[f64]) -> (DMatrix<f64>, DVector<f64>) {
        let p = DVector::from_fn(3 * targets.len(), |r, _| targets[r / 3][r % 3]);
        let g = &self.dt * (p - &self.b0) + DVector::from_column_slice(w0) * self.alpha_len - &self.cost;
        (self.h.clone(), g)
    }
}

/// The animator prior's cost per unit of each shape's weight: `sparsity
/// s^2 mu_k`, `mu_k` the shape's largest displacement over the rig's length
/// scale `s`. A shape pays for the motion it makes, so a pose made of few
/// shapes costs less than the same pose spread over many, two shapes that
/// cancel each other (jaw left with jaw right, look up with look down) pay
/// twice for motion nobody sees, and a shape whose motion the view cannot
/// see pays without lowering the data term. Only shapes bounded below at
/// zero or above pay (for them `|w_k| = w_k`); a shape allowed below zero
/// keeps the plain prior, which a linear cost cannot express.
///
/// A shape that is an exact blend of others ([`Rig::exact_blends`]: a
/// viseme made of ARKit shapes, a VRM `blink` of `blink_l` and `blink_r`)
/// or a near blend of the basic shapes ([`Rig::near_blends`]: a viseme or
/// preset sculpted from them, explained within 60 %) pays a quarter more
/// than its basic shapes together would for the same motion, so where
/// both explain a stroke the basic shapes win.
fn motion_cost(rig: &Rig, options: &DmbOptions) -> DVector<f64> {
    let n = rig.shapes.len();
    let scale = rig.length_scale();
    let mut cost = DVector::from_fn(n, |k, _| {
        let bounded_below = options.bounds.as_ref().is_some_and(|(lo, _)| lo[k] >= 0.0);
        if options.sparsity == 0.0 || !bounded_below {
            return 0.0;
        }
        options.sparsity * scale * rig.shapes[k].max_displacement()
    });
    if options.sparsity > 0.0 {
        for b in rig.exact_blends().iter().chain(rig.near_blends()) {
            if cost[b.shape] > 0.0 {
                let basic: f64 = b.of.iter().map(|&(j, c)| c.abs() * options.sparsity * scale * rig.shapes[j].max_displacement()).sum();
                cost[b.shape] = cost[b.shape].max(1.25 * basic);
            }
        }
    }
    cost
}
