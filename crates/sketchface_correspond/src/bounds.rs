//! The search's exact bounded fits and the lower bounds that let it skip
//! them: a fitted neighbour's ([`neighbour_root_bounds`]), the gap bound
//! ([`gap_lower_bound`]), the span bound ([`box_residual_lower_bound`]) and
//! the region's own box fit (a dual bound along projected-gradient steps).

use std::sync::{Arc as Shared, Mutex};

use nalgebra::{DMatrix, DVector};
use sketchface_core::{Error, LinearFit, Result, Vec3};
use sketchface_geometry::box_qp::matvec;

use crate::energy::bend;

#[derive(Clone, Copy, Debug)]
pub(crate) struct Eval {
    /// Affine-model energy (exact when `in_bounds`).
    pub(crate) e: f64,
    pub(crate) in_bounds: bool,
    /// Lower bound of the exact energy (computed only outside the box).
    pub(crate) lb: f64,
}

/// What scoring computed for a candidate whose weights leave the box,
/// kept for its exact energy and bounds.
pub(crate) struct Outside {
    /// Its targets, stacked.
    pub(crate) pv: DVector<f64>,
    /// Its unbounded weights `u = G P + g0`.
    pub(crate) u: DVector<f64>,
    /// `D^T r` and `||r||^2`, `r = pv - b0`.
    pub(crate) c: DVector<f64>,
    pub(crate) rr: f64,
}

/// An exactly fitted candidate, kept for the bounds and warm starts of its
/// neighbours.
pub(crate) struct Fitted {
    /// Its targets, stacked.
    pub(crate) pv: DVector<f64>,
    /// Its unbounded weights `u = G P + g0`.
    pub(crate) u: DVector<f64>,
    /// Its bounded weights.
    pub(crate) w: DVector<f64>,
    /// `sqrt` of its position term at the bounded weights.
    pub(crate) root: f64,
}

/// The bounded F1 of stacked targets `pv` with unbounded weights `u`: the
/// box QP of F1's Hessian (`g = H u`), started from `start`. Returns the
/// solution and the fitted landmarks, stacked.
///
/// # Errors
/// When the box QP does not converge (never seen).
pub fn bounded_fit(
    lin: &LinearFit,
    u: &DVector<f64>,
    start: &DVector<f64>,
    cache: Option<&mut dyn sketchface_geometry::box_qp::FactorStore>,
) -> Result<(sketchface_geometry::box_qp::BoxQpSolution, DVector<f64>)> {
    let g = matvec(&lin.h, u);
    let s = sketchface_geometry::box_qp::solve_box_qp_cached(&lin.h, &g, &lin.lower, &lin.upper, start, cache)
        .ok_or_else(|| Error::invalid("correspond.fast", "the bounded fit did not converge", "report this bug"))?;
    let f = matvec(&lin.d, &s.w) + &lin.b0;
    Ok((s, f))
}

/// A lower bound of `sqrt(R(c))`, the position term of candidate `c` at
/// its bounded F1 weights, from an exactly fitted candidate `c'`: with
/// `root = sqrt(R(c'))`, `dp = P(c) - P(c')` and `du = u(c) - u(c')` (the
/// unbounded weights, `du = G dp`),
///
/// `sqrt(R(c)) >= root - ||dp|| - ||du||_H`.
///
/// The bounded weights are the `H`-norm projection of the unbounded ones
/// onto the box (F1 is `(w - u)^T H (w - u)` plus a constant), projection
/// onto a convex set is non-expansive, and `||D x|| <= ||x||_H` since
/// `H = D^T D + R` with the prior's `R` positive semidefinite; the
/// residual `P - b0 - D w` then moves by at most `||dp|| + ||du||_H`. The
/// upper bound `root + ||dp|| + ||du||_H` follows the same way.
pub fn neighbour_root_bounds(root: f64, dp_norm: f64, du_h_norm: f64) -> (f64, f64) {
    ((root - dp_norm - du_h_norm).max(0.0), root + dp_norm + du_h_norm)
}

/// A lower bound of a candidate's exact eq. 2 energy from any weights `wt`
/// inside the box (a fitted neighbour's bounded weights, say): with `p`
/// the candidate's targets (`pv` stacked) and `u = G pv + g0` its
/// unbounded weights.
///
/// F1 is `F(w) = (w - u)^T H (w - u)` plus a constant, and the bounded
/// weights `w*` minimise it over the box. Two facts bound how far `wt` is
/// from `w*` without knowing `w*`:
/// - `w*` is optimal over a convex set, so `F(wt) - F(w*) >= ||wt - w*||_H^2`;
/// - `F` is convex, so `F(w*) >= F(wt) + min over the box of
///   grad F(wt)^T (w - wt)`, a sum of one-variable minima; and
///   `F(w*) >= F(u) = 0`.
///
/// So `delta^2 = F(wt) - max(0, that minimum)` bounds `||wt - w*||_H^2`,
/// hence `||D (wt - w*)||^2` (`H = D^T D + R`, `R` positive semidefinite):
/// every fitted landmark lies within `delta` of `D wt + b0`. The position
/// term is then at least `(||pv - b0 - D wt|| - delta)^2`, and each bend
/// difference at least `|bend_target - bend(D wt + b0)|` less how far
/// `delta` can turn the bend (a cosine of two unit vectors: each moves by
/// at most `2 ||dx|| / |x|` when its vector `x` moves by `dx`, and `dx`
/// is at most `2 delta`). At `wt = w*` the bound is the exact energy (the
/// minimum is 0 at a KKT point), so a near neighbour's weights make it
/// tight.
pub fn gap_lower_bound(
    lin: &LinearFit,
    p: &[Vec3],
    pv: &DVector<f64>,
    u: &DVector<f64>,
    wt: &DVector<f64>,
    closed: bool,
    beta: f64,
) -> f64 {
    let d = wt - u;
    let hd = matvec(&lin.h, &d);
    let f_wt = d.dot(&hd).max(0.0);
    let mut descent = 0.0;
    for i in 0..d.len() {
        let g = 2.0 * hd[i];
        if g > 0.0 {
            descent += g * (lin.lower[i] - wt[i]);
        } else if g < 0.0 {
            descent += g * (lin.upper[i] - wt[i]);
        }
    }
    let floor = (f_wt + descent).max(0.0);
    let gap = (f_wt - floor).max(0.0);
    if !gap.is_finite() {
        return 0.0;
    }
    let delta = gap.sqrt();
    let f = matvec(&lin.d, wt) + &lin.b0;
    let rho = (pv - &f).norm();
    let position = (rho - delta).max(0.0).powi(2);
    if beta == 0.0 {
        return position;
    }
    let m = p.len();
    let fitted: Vec<Vec3> = (0..m).map(|k| Vec3::new(f[3 * k], f[3 * k + 1], f[3 * k + 2])).collect();
    let (tp, tf) = (bend(p, closed), bend(&fitted, closed));
    let mut bend_lb = 0.0;
    for i in 0..m {
        if !closed && (i == 0 || i + 1 == m) {
            continue;
        }
        let (a, b, c) = (fitted[(i + m - 1) % m], fitted[i], fitted[(i + 1) % m]);
        let (nu, nv) = ((a - b).norm(), (c - b).norm());
        let turn = if nu > 0.0 && nv > 0.0 { (4.0 * delta * (1.0 / nu + 1.0 / nv)).min(2.0) } else { 2.0 };
        bend_lb += ((tp[i] - tf[i]).abs() - turn).max(0.0);
    }
    position + beta * bend_lb
}

/// A lower bound of a candidate's position term at *any* weights inside
/// the box, so at its bounded F1 weights: `min over the box of
/// ||r - D w||^2` (`r = pv - b0`, this region's rows), bounded through
/// its dual. For every `y` and `t >= 0`, `||z||^2 >= 2 t y^T z - t^2
/// ||y||^2`; with `z = r - D w` and the box's worst `w` for the linear
/// term, `min ||r - D w||^2 >= 2 t a - t^2 ||y||^2` with `a = y^T r -
/// max over the box of (D^T y)^T w`, best at `t = a / ||y||^2`: the
/// bound `a^2 / ||y||^2` when `a > 0`. `y` is the residual at the
/// weights `wt` (any; the bound is tight when `wt` is the box's best fit
/// of this region alone). The bend term, never negative, is left out.
pub fn box_residual_lower_bound(lin: &LinearFit, pv: &DVector<f64>, wt: &DVector<f64>) -> f64 {
    let r = pv - &lin.b0;
    let y = &r - &lin.d * wt;
    let yy = y.norm_squared();
    if yy <= 0.0 {
        return 0.0;
    }
    let z = lin.d.tr_mul(&y);
    let mut worst = 0.0;
    for i in 0..z.len() {
        let zi = z[i];
        if zi > 0.0 {
            worst += zi * lin.upper[i];
        } else if zi < 0.0 {
            worst += zi * lin.lower[i];
        }
    }
    let a = y.dot(&r) - worst;
    if a > 0.0 && a.is_finite() { a * a / yy } else { 0.0 }
}

/// What the search derives from a region's landmark deltas `D` alone.
/// The region's position term as a quadratic of the weights is
/// `||r - D w||^2 = w^T H_r w - 2 c^T w + ||r||^2` with `H_r = D^T D`,
/// `c = D^T r`.
pub(crate) struct RegionDerived {
    /// The `D` it was derived from (the cache's key, compared exactly).
    pub(crate) d: DMatrix<f64>,
    /// An orthonormal basis of `D`'s columns, transposed.
    pub(crate) qt: DMatrix<f64>,
    /// `D^T` (products with it as matrix products: nalgebra's `tr_mul`
    /// takes dot products one by one, several times slower).
    pub(crate) dt: DMatrix<f64>,
    pub(crate) hr: DMatrix<f64>,
    /// The largest eigenvalue of `H_r` (a projected gradient's step).
    pub(crate) lmax: f64,
}

/// [`RegionDerived`] of `d`, from a small process-wide cache: a region's
/// `D` is the same in every search of a job (both passes, every edit),
/// and its SVD took about a tenth of a warm five-region search on ICT.
/// The key is `D` itself, compared exactly, so a hit is the same result.
/// `None` when the SVD fails.
pub(crate) fn region_derived(d: &DMatrix<f64>) -> Option<Shared<RegionDerived>> {
    static CACHE: Mutex<Vec<Shared<RegionDerived>>> = Mutex::new(Vec::new());
    const CAPACITY: usize = 32;
    if let Ok(cache) = CACHE.lock()
        && let Some(hit) = cache.iter().find(|x| x.d.shape() == d.shape() && x.d.as_slice() == d.as_slice())
    {
        return Some(hit.clone());
    }
    let svd = d.clone().svd(true, false);
    let u = svd.u.as_ref()?;
    let tol = 1e-10 * svd.singular_values.max().max(1e-300);
    let cols: Vec<usize> = (0..svd.singular_values.len()).filter(|&i| svd.singular_values[i] > tol).collect();
    let q = DMatrix::from_fn(u.nrows(), cols.len(), |r, c| u[(r, cols[c])]);
    let lmax = svd.singular_values.max().powi(2).max(1e-300);
    let derived = Shared::new(RegionDerived { d: d.clone(), qt: q.transpose(), dt: d.transpose(), hr: d.tr_mul(d), lmax });
    if let Ok(mut cache) = CACHE.lock() {
        if cache.len() >= CAPACITY {
            cache.remove(0);
        }
        cache.push(derived.clone());
    }
    Some(derived)
}

/// [`box_residual_lower_bound`] in the quadratic's terms (`n^2` work, not
/// `3 m n`), at weights `w`: with `y = r - D w`, `||y||^2 = R(w)`,
/// `y^T r = ||r||^2 - c^T w`, `D^T y = c - H_r w`. Returns the bound and
/// `H_r w`.
pub(crate) fn region_dual_bound(
    q: &RegionDerived,
    c: &DVector<f64>,
    rr: f64,
    lower: &[f64],
    upper: &[f64],
    w: &DVector<f64>,
) -> (f64, DVector<f64>) {
    let hw = matvec(&q.hr, w);
    (dual_bound_at(c.as_slice(), hw.as_slice(), w.as_slice(), rr, lower, upper), hw)
}

/// [`region_dual_bound`] given `H_r w` (`hw`).
pub(crate) fn dual_bound_at(c: &[f64], hw: &[f64], w: &[f64], rr: f64, lower: &[f64], upper: &[f64]) -> f64 {
    let cw: f64 = c.iter().zip(w).map(|(a, b)| a * b).sum();
    let whw: f64 = w.iter().zip(hw).map(|(a, b)| a * b).sum();
    let yy = (whw - 2.0 * cw + rr).max(0.0);
    let mut worst = 0.0;
    for i in 0..w.len() {
        let zi = c[i] - hw[i];
        if zi > 0.0 {
            worst += zi * upper[i];
        } else if zi < 0.0 {
            worst += zi * lower[i];
        }
    }
    let a = rr - cw - worst;
    if yy > 0.0 && a > 0.0 && a.is_finite() { a * a / yy } else { 0.0 }
}

/// [`region_bound`] for many candidates at once (no early stop): the
/// columns of `c` (`D^T r`), `rr` (`||r||^2`) and `x` (the clamped
/// unbounded weights, where the steps start), the products with `H_r`
/// as one matrix product a step.
#[allow(clippy::too_many_arguments)]
pub(crate) fn region_bounds_batch(
    derived: &RegionDerived,
    lower: &[f64],
    upper: &[f64],
    c: &DMatrix<f64>,
    rr: &[f64],
    mut x: DMatrix<f64>,
    iterations: usize,
    accelerated: bool,
) -> Vec<f64> {
    let (n, k) = x.shape();
    let mut z = x.clone();
    let mut t = 1.0f64;
    let step = 1.0 / derived.lmax;
    let mut best = vec![0.0f64; k];
    let mut hz = DMatrix::zeros(n, k);
    let mut next = DMatrix::zeros(n, k);
    for it in 0..=iterations {
        hz.gemm(1.0, &derived.hr, &z, 0.0);
        let (cs, zs, hs) = (c.as_slice(), z.as_slice(), hz.as_slice());
        for j in 0..k {
            let col = j * n..(j + 1) * n;
            let b = dual_bound_at(&cs[col.clone()], &hs[col.clone()], &zs[col], rr[j], lower, upper);
            best[j] = best[j].max(b);
        }
        if it == iterations {
            break;
        }
        for j in 0..k {
            for i in 0..n {
                let at = j * n + i;
                next.as_mut_slice()[at] = (zs[at] - step * (hs[at] - cs[at])).clamp(lower[i], upper[i]);
            }
        }
        if accelerated {
            let t_next = 0.5 * (1.0 + (1.0 + 4.0 * t * t).sqrt());
            let m = (t - 1.0) / t_next;
            for ((zv, nv), xv) in z.as_mut_slice().iter_mut().zip(next.as_slice()).zip(x.as_slice()) {
                *zv = nv + (nv - xv) * m;
            }
            t = t_next;
        } else {
            z.copy_from(&next);
        }
        std::mem::swap(&mut x, &mut next);
    }
    best
}

/// [`Model::region_bound`] for a region's derived matrices and box.
pub(crate) fn region_bound(
    derived: &RegionDerived,
    lower: &[f64],
    upper: &[f64],
    o: &Outside,
    enough: f64,
    iterations: usize,
    accelerated: bool,
) -> f64 {
    let (u, c, rr) = (&o.u, &o.c, o.rr);
    let mut x = DVector::from_fn(u.len(), |i, _| u[i].clamp(lower[i], upper[i]));
    let mut z = x.clone();
    let mut t = 1.0f64;
    let step = 1.0 / derived.lmax;
    let mut best = 0.0f64;
    for k in 0..=iterations {
        let (b, hz) = region_dual_bound(derived, c, rr, lower, upper, &z);
        best = best.max(b);
        if best >= enough || k == iterations {
            break;
        }
        let next = DVector::from_fn(x.len(), |i, _| (z[i] - step * (hz[i] - c[i])).clamp(lower[i], upper[i]));
        if accelerated {
            let t_next = 0.5 * (1.0 + (1.0 + 4.0 * t * t).sqrt());
            z = &next + (&next - &x) * ((t - 1.0) / t_next);
            t = t_next;
        } else {
            z = next.clone();
        }
        x = next;
    }
    best
}
