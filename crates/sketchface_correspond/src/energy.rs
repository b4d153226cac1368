//! The score, eq. 2: squared distances plus `beta` times the bend
//! differences.

use sketchface_core::Vec3;

/// The local bend `theta_i` at every landmark (0 at an open chain's ends).
pub fn bend(points: &[Vec3], closed: bool) -> Vec<f64> {
    let m = points.len();
    (0..m).map(|i| bend_at(|k| points[k], m, closed, i)).collect()
}

/// [`bend`] at landmark `i` of `m`, the points given by `at`.
pub(crate) fn bend_at(at: impl Fn(usize) -> Vec3, m: usize, closed: bool, i: usize) -> f64 {
    if !closed && (i == 0 || i + 1 == m) {
        return 0.0;
    }
    let (a, b, c) = (at((i + m - 1) % m), at(i), at((i + 1) % m));
    let (u, v) = (a - b, c - b);
    let (nu, nv) = (u.norm(), v.norm());
    if nu == 0.0 || nv == 0.0 { 0.0 } else { u.dot(&v) / (nu * nv) }
}

/// Eq. 2: squared distances of the fitted landmarks to their targets plus
/// `beta` times the bend differences.
pub fn energy(targets: &[Vec3], fitted: &[Vec3], closed: bool, beta: f64) -> f64 {
    energy_with(targets.len(), |k| targets[k], |k| fitted[k], closed, beta)
}

/// [`energy`] of `m` landmarks, the targets and fitted points given by
/// `t` and `f` (the same sums in the same order, so the same value).
pub(crate) fn energy_with(m: usize, t: impl Fn(usize) -> Vec3, f: impl Fn(usize) -> Vec3, closed: bool, beta: f64) -> f64 {
    let pos: f64 = (0..m).map(|k| (t(k) - f(k)).norm_squared()).sum();
    if beta == 0.0 {
        return pos;
    }
    pos + beta * bend_difference(m, &t, &f, closed)
}

/// `sum over i of |bend_t(i) - bend_f(i)|` ([`bend_at`] of both point
/// sets, in the order of `i`), each chain segment's vector and length
/// taken once for the two bends it enters rather than once for each:
/// `a - b` is exactly `-(b - a)` in floating point and a negated vector
/// has the same length, so every bend, and the sum, is [`bend_at`]'s to
/// the bit (test `the_streamed_bends_are_bend_at_to_the_bit`).
pub(crate) fn bend_difference(m: usize, t: &impl Fn(usize) -> Vec3, f: &impl Fn(usize) -> Vec3, closed: bool) -> f64 {
    // An open chain's ends bend 0, adding nothing.
    let (first, last) = if closed { (0, m) } else { (1, m.saturating_sub(1)) };
    if first >= last {
        return 0.0;
    }
    // Segment `k` runs from point `k` to point `k + 1` (wrapping).
    let segment = |at: &dyn Fn(usize) -> Vec3, k: usize| {
        let s = at((k + 1) % m) - at(k);
        (s, s.norm())
    };
    // The bend at a point from the segments before and after it, as
    // [`bend_at`] computes it (`u = a - b`, `v = c - b`).
    let turn = |(before, nu): (Vec3, f64), (v, nv): (Vec3, f64)| {
        let u = -before;
        if nu == 0.0 || nv == 0.0 { 0.0 } else { u.dot(&v) / (nu * nv) }
    };
    let (mut tb, mut fb) = (segment(t, (first + m - 1) % m), segment(f, (first + m - 1) % m));
    let mut sum = 0.0f64;
    for i in first..last {
        let (ta, fa) = (segment(t, i), segment(f, i));
        sum += (turn(tb, ta) - turn(fb, fa)).abs();
        (tb, fb) = (ta, fa);
    }
    sum
}

/// Landmark `k` of a stacked column.
pub(crate) fn point_of(col: &[f64], k: usize) -> Vec3 {
    Vec3::new(col[3 * k], col[3 * k + 1], col[3 * k + 2])
}
