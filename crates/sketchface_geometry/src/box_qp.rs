//! Box-constrained convex quadratic programs, solved exactly (F1's bounded
//! weights, and the correspondence search's exact re-scoring).
//!
//! `min_w 1/2 w^T H w - g^T w  subject to  lower <= w <= upper`, with `H`
//! symmetric positive definite (n about 50 here). A primal active-set method
//! (Nocedal & Wright, *Numerical Optimization*, section 16.5): each step
//! solves the equality-constrained problem on the free variables; a step
//! that would leave the box stops at the first bound it meets, which joins
//! the active set; at a stationary point the bound whose multiplier has the
//! wrong sign leaves it. It terminates at the KKT point in finitely many
//! steps. Unlike clipping an unconstrained solution, the result is the true
//! constrained minimiser.
//!
//! The primal method moves one bound per step, which is slow when many
//! bounds change between nearby problems (the correspondence search's
//! re-scoring: ~20 steps each). [`solve_box_qp_cached`] therefore first runs
//! the primal-dual active-set method (Hintermüller, Ito & Kunisch 2002, a
//! semismooth Newton method: every bound whose multiplier or value says so
//! changes at once), safeguarded as block principal pivoting (Júdice &
//! Pires 1994): when a full exchange stops lowering the number of
//! wrong-sided variables, one variable moves at a time until it does,
//! which cannot cycle on a positive definite `H` (plain primal-dual steps
//! can: on ICT's five-region job 18 % of the search's fits did not settle in 12 of
//! them). Its end point satisfies the KKT conditions, so it is the same
//! minimiser. The primal method remains behind it, from where it stopped,
//! should a step limit ever be met.

use rustc_hash::FxHashMap as HashMap;

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

/// A free-set factorisation of `H`, shared between the searches that use it.
pub type Factor = std::sync::Arc<Cholesky<f64, Dyn>>;

/// Factorisations of `H` restricted to free sets, kept between solves of
/// box QPs that share `H` (the correspondence search solves hundreds whose
/// active sets mostly repeat). Holds at most `2 capacity` free sets, in two
/// generations: when the newer fills, the older is dropped (the ones in use
/// lately survive, as in a least-recently-used cache).
pub struct FactorCache {
    factors: HashMap<Vec<bool>, Factor>,
    older: HashMap<Vec<bool>, Factor>,
    capacity: usize,
    /// Factorisations computed (cache misses).
    pub factored: usize,
    /// Factorisations reused (cache hits).
    pub reused: usize,
}

impl FactorCache {
    /// An empty cache for one `H`; use a new cache when `H` changes.
    pub fn new(capacity: usize) -> Self {
        Self { factors: HashMap::default(), older: HashMap::default(), capacity: capacity.max(1), factored: 0, reused: 0 }
    }

    fn get(&mut self, key: &[bool]) -> Option<Factor> {
        if !self.factors.contains_key(key) {
            let f = self.older.remove(key)?;
            self.insert(key.to_vec(), f);
        }
        self.factors.get(key).cloned()
    }

    fn insert(&mut self, key: Vec<bool>, f: Factor) {
        if self.factors.len() >= self.capacity {
            self.older = std::mem::take(&mut self.factors);
        }
        self.factors.insert(key, f);
    }
}

/// Where a box QP finds and keeps its free-set factorisations: a cache of
/// its own, or one shared between threads ([`SharedFactors`]), locked
/// only while a factorisation is looked up or put in, so searches on
/// several threads share it without waiting on each other's solves.
pub trait FactorStore {
    /// The factorisation of the free set `key` (true: free), if kept.
    fn fetch(&mut self, key: &[bool]) -> Option<Factor>;
    /// Keeps a new factorisation.
    fn keep(&mut self, key: Vec<bool>, factor: Factor);
}

impl FactorStore for FactorCache {
    fn fetch(&mut self, key: &[bool]) -> Option<Factor> {
        let f = self.get(key);
        if f.is_some() {
            self.reused += 1;
        }
        f
    }

    fn keep(&mut self, key: Vec<bool>, factor: Factor) {
        self.factored += 1;
        self.insert(key, factor);
    }
}

/// `cache` lent for one call (a trait object's lifetime cannot shrink
/// through `Option::as_deref_mut`).
fn reborrow<'b>(cache: &'b mut Option<&mut dyn FactorStore>) -> Option<&'b mut dyn FactorStore> {
    match cache {
        Some(c) => Some(&mut **c),
        None => None,
    }
}

/// A [`FactorCache`] shared between threads (and passed through
/// `LandmarkFit::factor_cache`).
pub type SharedFactorCache = std::sync::Mutex<FactorCache>;

/// A [`FactorCache`] behind a mutex, as a [`FactorStore`]. A poisoned lock
/// (a panic elsewhere while it was held) only costs the cache: the solve
/// factors for itself.
pub struct SharedFactors<'a>(pub &'a SharedFactorCache);

impl FactorStore for SharedFactors<'_> {
    fn fetch(&mut self, key: &[bool]) -> Option<Factor> {
        self.0.lock().ok()?.fetch(key)
    }

    fn keep(&mut self, key: Vec<bool>, factor: Factor) {
        if let Ok(mut c) = self.0.lock() {
            c.keep(key, factor);
        }
    }
}

/// `out = a x` for a column-major `a` (`out` as long as `a` has rows, `x`
/// as it has columns): four columns at a time over plain slices, about
/// 1.5x nalgebra's matrix-vector product at the sizes here (57 x 57,
/// 240 x 57), where the search's bounds and fits spend their time.
///
/// On x86-64 CPUs with AVX2 the same loop runs compiled for it, four
/// doubles to an instruction rather than two: each entry is the same
/// products added in the same order (no fused multiply-add), so the same
/// bits (test `matvec_is_the_same_with_and_without_avx2`).
pub fn matvec_into(a: &DMatrix<f64>, x: &[f64], out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        unsafe { matvec_into_avx2(a, x, out) };
        return;
    }
    matvec_into_plain(a, x, out);
}

/// [`matvec_into`] compiled for AVX2.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn matvec_into_avx2(a: &DMatrix<f64>, x: &[f64], out: &mut [f64]) {
    matvec_into_plain(a, x, out);
}

/// [`matvec_into`]'s loop.
#[inline(always)]
fn matvec_into_plain(a: &DMatrix<f64>, x: &[f64], out: &mut [f64]) {
    let (r, c) = a.shape();
    debug_assert!(x.len() == c && out.len() == r);
    let s = a.as_slice();
    out.iter_mut().for_each(|o| *o = 0.0);
    let mut j = 0;
    while j + 4 <= c {
        let (x0, x1, x2, x3) = (x[j], x[j + 1], x[j + 2], x[j + 3]);
        let cols = &s[j * r..(j + 4) * r];
        let (c0, rest) = cols.split_at(r);
        let (c1, rest) = rest.split_at(r);
        let (c2, c3) = rest.split_at(r);
        for i in 0..r {
            out[i] += x0 * c0[i] + x1 * c1[i] + x2 * c2[i] + x3 * c3[i];
        }
        j += 4;
    }
    while j < c {
        let (xj, cj) = (x[j], &s[j * r..(j + 1) * r]);
        for i in 0..r {
            out[i] += xj * cj[i];
        }
        j += 1;
    }
}

/// `a x` ([`matvec_into`]).
pub fn matvec(a: &DMatrix<f64>, x: &DVector<f64>) -> DVector<f64> {
    let mut out = DVector::zeros(a.nrows());
    matvec_into(a, x.as_slice(), out.as_mut_slice());
    out
}

/// The QP's gradient `h w - g`.
fn gradient(h: &DMatrix<f64>, w: &DVector<f64>, g: &DVector<f64>) -> DVector<f64> {
    let mut grad = matvec(h, w);
    grad -= g;
    grad
}

/// Where a variable is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bound {
    Free,
    Lower,
    Upper,
}

/// A solution and how many active-set steps it took.
#[derive(Clone, Debug)]
pub struct BoxQpSolution {
    pub w: DVector<f64>,
    pub state: Vec<Bound>,
    pub steps: usize,
}

/// Solves the box QP from a starting point (clamped into the box first).
/// Returns `None` only if the step limit is reached (never seen; the limit
/// guards against cycling from rounding).
pub fn solve_box_qp(h: &DMatrix<f64>, g: &DVector<f64>, lower: &[f64], upper: &[f64], start: &DVector<f64>) -> Option<BoxQpSolution> {
    solve_box_qp_cached(h, g, lower, upper, start, None)
}

/// [`solve_box_qp`], reusing (and filling) `cache`'s factorisations of the
/// free blocks of `h`. The cache must only ever see this same `h`.
pub fn solve_box_qp_cached(
    h: &DMatrix<f64>,
    g: &DVector<f64>,
    lower: &[f64],
    upper: &[f64],
    start: &DVector<f64>,
    cache: Option<&mut dyn FactorStore>,
) -> Option<BoxQpSolution> {
    solve_inner(h, g, lower, upper, start, cache, 10 * g.len() + 50)
}

fn solve_inner(
    h: &DMatrix<f64>,
    g: &DVector<f64>,
    lower: &[f64],
    upper: &[f64],
    start: &DVector<f64>,
    mut cache: Option<&mut dyn FactorStore>,
    primal_dual_iterations: usize,
) -> Option<BoxQpSolution> {
    let n = g.len();
    let (pd, pd_steps) = match primal_dual(h, g, lower, upper, start, reborrow(&mut cache), primal_dual_iterations) {
        Ok(s) => return Some(s),
        Err(last) => last,
    };
    let mut w = DVector::from_fn(n, |i, _| pd[i].clamp(lower[i], upper[i]));
    let mut state = at_bounds(&w, lower, upper);
    let scale = g.amax().max(h.amax()).max(1e-300);
    let tol = 1e-12 * scale * (1.0 + w.amax());
    let mut stationary = false;
    for steps in 0..(20 * n + 100) {
        let grad = gradient(h, &w, g);
        if !stationary {
            let free: Vec<usize> = (0..n).filter(|&i| state[i] == Bound::Free).collect();
            if free.is_empty() {
                stationary = true;
                continue;
            }
            let rhs = DVector::from_fn(free.len(), |a, _| -grad[free[a]]);
            let p = free_solve(h, &state, &free, &rhs, reborrow(&mut cache))?;
            let mut alpha = 1.0;
            let mut blocking = None;
            for (a, &i) in free.iter().enumerate() {
                if p[a] < 0.0 {
                    let t = (lower[i] - w[i]) / p[a];
                    if t < alpha {
                        alpha = t;
                        blocking = Some((i, Bound::Lower));
                    }
                } else if p[a] > 0.0 {
                    let t = (upper[i] - w[i]) / p[a];
                    if t < alpha {
                        alpha = t;
                        blocking = Some((i, Bound::Upper));
                    }
                }
            }
            let alpha = alpha.max(0.0);
            for (a, &i) in free.iter().enumerate() {
                w[i] += alpha * p[a];
            }
            match blocking {
                Some((i, side)) => {
                    w[i] = if side == Bound::Lower { lower[i] } else { upper[i] };
                    state[i] = side;
                }
                None => stationary = true,
            }
            continue;
        }
        // Stationary on the free set: check the multipliers of the bounds.
        let mut worst = (-tol, None);
        for i in 0..n {
            let lambda = match state[i] {
                Bound::Free => continue,
                Bound::Lower => grad[i],
                Bound::Upper => -grad[i],
            };
            // A variable with lower == upper is fixed: never released.
            if lower[i] < upper[i] && lambda < worst.0 {
                worst = (lambda, Some(i));
            }
        }
        match worst.1 {
            None => return Some(BoxQpSolution { w, state, steps: pd_steps + steps }),
            Some(i) => {
                state[i] = Bound::Free;
                stationary = false;
            }
        }
    }
    None
}

/// Where each variable of `w` (inside the box) is: at its lower bound (a
/// fixed variable, `lower == upper`, counts as there), at its upper, or
/// free.
fn at_bounds(w: &DVector<f64>, lower: &[f64], upper: &[f64]) -> Vec<Bound> {
    (0..w.len())
        .map(|i| {
            if w[i] <= lower[i] {
                Bound::Lower
            } else if w[i] >= upper[i] {
                Bound::Upper
            } else {
                Bound::Free
            }
        })
        .collect()
}

/// Solves `H_FF p = rhs` on the free set, through the cache when given.
fn free_solve(
    h: &DMatrix<f64>,
    state: &[Bound],
    free: &[usize],
    rhs: &DVector<f64>,
    cache: Option<&mut dyn FactorStore>,
) -> Option<DVector<f64>> {
    let key: Vec<bool> = state.iter().map(|&b| b == Bound::Free).collect();
    let mut cache = cache;
    if let Some(c) = reborrow(&mut cache)
        && let Some(f) = c.fetch(&key)
    {
        return Some(f.solve(rhs));
    }
    let hff = DMatrix::from_fn(free.len(), free.len(), |a, b| h[(free[a], free[b])]);
    match hff.clone().cholesky() {
        Some(f) => {
            let p = f.solve(rhs);
            if let Some(c) = cache {
                c.keep(key, std::sync::Arc::new(f));
            }
            Some(p)
        }
        None => hff.lu().solve(rhs),
    }
}

/// The primal-dual active-set iteration, safeguarded as block principal
/// pivoting (Júdice & Pires 1994; Portugal, Júdice & Vicente 1994): each
/// step solves on the free set with the bound ones at their bounds and
/// moves every variable that is on the wrong side (a free one outside the
/// box to its bound, a bound one with a multiplier of the wrong sign to
/// the free set). While that lowers the number of such variables, all of
/// them move at once; after [`FULL_EXCHANGE_TRIES`] steps without a new
/// lowest count, only the last of them moves (Murty's rule), which ends in
/// finitely many steps when `H` is positive definite, then all again once
/// the count falls. `Ok` at the KKT point (the exact minimiser);
/// `Err((last iterate, iterations))` only at the step limit.
fn primal_dual(
    h: &DMatrix<f64>,
    g: &DVector<f64>,
    lower: &[f64],
    upper: &[f64],
    start: &DVector<f64>,
    mut cache: Option<&mut dyn FactorStore>,
    max_iterations: usize,
) -> std::result::Result<BoxQpSolution, (DVector<f64>, usize)> {
    let n = g.len();
    let mut w = DVector::from_fn(n, |i, _| start[i].clamp(lower[i], upper[i]));
    // The first guess: the variables the start holds at a bound (a warm
    // start's own active set). Measured on the correspondence search, this
    // takes fewer steps than a semismooth Newton guess from the start's
    // gradient (ICT's mouth: 7,159 steps a run against 8,568).
    let mut state = at_bounds(&w, lower, upper);
    let scale = g.amax().max(h.amax()).max(1e-300);
    let mut fewest = usize::MAX;
    let mut tries = FULL_EXCHANGE_TRIES;
    for it in 0..max_iterations {
        for i in 0..n {
            match state[i] {
                Bound::Lower => w[i] = lower[i],
                Bound::Upper => w[i] = upper[i],
                Bound::Free => {}
            }
        }
        let free: Vec<usize> = (0..n).filter(|&i| state[i] == Bound::Free).collect();
        if !free.is_empty() {
            let grad = gradient(h, &w, g);
            let rhs = DVector::from_fn(free.len(), |a, _| -grad[free[a]]);
            let Some(p) = free_solve(h, &state, &free, &rhs, reborrow(&mut cache)) else {
                return Err((w, it));
            };
            for (a, &i) in free.iter().enumerate() {
                w[i] += p[a];
            }
        }
        let grad = gradient(h, &w, g);
        let tol = 1e-12 * scale * (1.0 + w.amax());
        let wrong: Vec<(usize, Bound)> = (0..n)
            .filter_map(|i| match state[i] {
                Bound::Free if w[i] < lower[i] => Some((i, Bound::Lower)),
                Bound::Free if w[i] > upper[i] => Some((i, Bound::Upper)),
                Bound::Lower if lower[i] < upper[i] && grad[i] < -tol => Some((i, Bound::Free)),
                Bound::Upper if grad[i] > tol => Some((i, Bound::Free)),
                _ => None,
            })
            .collect();
        if wrong.is_empty() {
            return Ok(BoxQpSolution { w, state, steps: it + 1 });
        }
        let all = if wrong.len() < fewest {
            fewest = wrong.len();
            tries = FULL_EXCHANGE_TRIES;
            true
        } else if tries > 0 {
            tries -= 1;
            true
        } else {
            false
        };
        if all {
            for &(i, to) in &wrong {
                state[i] = to;
            }
        } else if let Some(&(i, to)) = wrong.last() {
            state[i] = to;
        }
    }
    Err((w, max_iterations))
}

/// How many full exchanges block principal pivoting tries without a new
/// lowest count of wrong-sided variables before it moves one at a time.
const FULL_EXCHANGE_TRIES: usize = 3;

/// Largest violation of the KKT conditions at `w` (zero at the solution):
/// free gradients, wrong-signed multipliers, and bound violations.
pub fn kkt_violation(h: &DMatrix<f64>, g: &DVector<f64>, lower: &[f64], upper: &[f64], w: &DVector<f64>) -> f64 {
    let grad = h * w - g;
    let mut worst = 0.0f64;
    for i in 0..g.len() {
        worst = worst.max(lower[i] - w[i]).max(w[i] - upper[i]);
        let at_lower = (w[i] - lower[i]).abs() <= 1e-12 * (1.0 + lower[i].abs());
        let at_upper = (w[i] - upper[i]).abs() <= 1e-12 * (1.0 + upper[i].abs());
        let v = if at_lower && at_upper {
            0.0
        } else if at_lower {
            (-grad[i]).max(0.0)
        } else if at_upper {
            grad[i].max(0.0)
        } else {
            grad[i].abs()
        };
        worst = worst.max(v);
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matvec_equals_nalgebras_product() {
        let mut it = sketchface_core::testing::PseudoRandom::new(-1.0, 1.0, 5);
        for (r, c) in [(1, 1), (3, 5), (57, 57), (240, 57), (57, 240), (7, 9)] {
            let a = DMatrix::from_fn(r, c, |_, _| it.next());
            let x = DVector::from_fn(c, |_, _| it.next());
            let (mine, theirs) = (super::matvec(&a, &x), &a * &x);
            let worst = (mine - theirs).amax();
            assert!(worst <= 1e-12 * c as f64, "{r}x{c}: {worst}");
        }
    }

    #[test]
    fn matvec_is_the_same_with_and_without_avx2() {
        // `matvec_into` takes the AVX2 build where the CPU has it; the
        // plain loop, inlined here, is built for the baseline target.
        let mut it = sketchface_core::testing::PseudoRandom::new(-1.0, 1.0, 9);
        for (r, c) in [(1, 1), (3, 5), (57, 57), (240, 57), (57, 240), (7, 9), (61, 13)] {
            let a = DMatrix::from_fn(r, c, |_, _| it.next() * 1e3);
            let x: Vec<f64> = (0..c).map(|_| it.next()).collect();
            let (mut fast, mut plain) = (vec![0.0; r], vec![0.0; r]);
            matvec_into(&a, &x, &mut fast);
            matvec_into_plain(&a, &x, &mut plain);
            assert!(fast.iter().zip(&plain).all(|(p, q)| p.to_bits() == q.to_bits()), "{r}x{c}");
        }
    }

    #[test]
    fn matches_brute_force_on_small_problems() {
        // Deterministic pseudo-random SPD problems of size 3; the exact answer
        // is the best of all 27 active-set patterns that satisfy the KKT
        // conditions.
        let mut values = sketchface_core::testing::PseudoRandom::new(-1.0, 1.0, 12345);
        let mut rnd = || values.next();
        for _ in 0..200 {
            let a = DMatrix::from_fn(5, 3, |_, _| rnd());
            let h = a.transpose() * &a + DMatrix::identity(3, 3) * 0.05;
            let g = DVector::from_fn(3, |_, _| 2.0 * rnd());
            let (lo, hi) = ([0.0; 3], [1.0; 3]);
            let s = solve_box_qp(&h, &g, &lo, &hi, &DVector::zeros(3)).unwrap();
            assert!(kkt_violation(&h, &g, &lo, &hi, &s.w) < 1e-10);
            // The primal method alone (no primal-dual start) agrees.
            let primal = solve_inner(&h, &g, &lo, &hi, &DVector::zeros(3), None, 0).unwrap();
            assert!((&primal.w - &s.w).amax() < 1e-10);
            let f = |w: &DVector<f64>| 0.5 * (w.transpose() * &h * w)[0] - g.dot(w);
            // Compare with a fine grid search.
            let mut best = f64::INFINITY;
            let k = 40;
            for i in 0..=k {
                for j in 0..=k {
                    for l in 0..=k {
                        let w = DVector::from_vec(vec![i as f64 / k as f64, j as f64 / k as f64, l as f64 / k as f64]);
                        best = best.min(f(&w));
                    }
                }
            }
            assert!(f(&s.w) <= best + 1e-12, "{} > {}", f(&s.w), best);
        }
    }

    #[test]
    fn block_pivoting_settles_where_plain_primal_dual_steps_cycle() {
        // Ill-conditioned problems the size of F1's (57 shapes of strongly
        // correlated deltas), from cold and warm starts: the safeguarded
        // iteration always reaches the KKT point by itself (never the
        // primal fallback) and agrees with the primal method.
        let mut values = sketchface_core::testing::PseudoRandom::new(-1.0, 1.0, 4242);
        let mut rnd = || values.next();
        let n = 57;
        let base = DMatrix::from_fn(90, 6, |_, _| rnd());
        let a = DMatrix::from_fn(90, n, |r, c| base[(r, c % 6)] + 0.05 * rnd());
        let h = a.transpose() * &a + DMatrix::identity(n, n) * 1e-3;
        let (lo, hi) = (vec![0.0; n], vec![1.0; n]);
        let mut cache = FactorCache::new(64);
        let mut last = DVector::zeros(n);
        for k in 0..60 {
            let g = DVector::from_fn(n, |_, _| 20.0 * rnd());
            let start = if k % 2 == 0 { DVector::zeros(n) } else { last.clone() };
            let pd = primal_dual(&h, &g, &lo, &hi, &start, Some(&mut cache as &mut dyn FactorStore), 10 * n + 50);
            let Ok(pd) = pd else { panic!("problem {k}: block pivoting did not settle") };
            assert!(kkt_violation(&h, &g, &lo, &hi, &pd.w) < 1e-8, "problem {k}");
            let primal = solve_inner(&h, &g, &lo, &hi, &DVector::zeros(n), None, 0).unwrap();
            assert!((&primal.w - &pd.w).amax() < 1e-7, "problem {k}");
            last = pd.w;
        }
    }

    #[test]
    fn cached_factors_give_the_same_solutions() {
        let mut values = sketchface_core::testing::PseudoRandom::new(-1.0, 1.0, 777);
        let mut rnd = || values.next();
        let n = 12;
        let a = DMatrix::from_fn(20, n, |_, _| rnd());
        let h = a.transpose() * &a + DMatrix::identity(n, n) * 0.01;
        let (lo, hi) = (vec![0.0; n], vec![1.0; n]);
        let mut cache = FactorCache::new(64);
        let mut last = DVector::zeros(n);
        for _ in 0..100 {
            let g = DVector::from_fn(n, |_, _| 3.0 * rnd());
            let plain = solve_box_qp(&h, &g, &lo, &hi, &DVector::zeros(n)).unwrap();
            let cached = solve_box_qp_cached(&h, &g, &lo, &hi, &last, Some(&mut cache as &mut dyn FactorStore)).unwrap();
            assert!((&plain.w - &cached.w).amax() < 1e-9);
            assert!(kkt_violation(&h, &g, &lo, &hi, &cached.w) < 1e-9);
            last = cached.w;
        }
        assert!(cache.reused > 0, "nothing reused: {} factored", cache.factored);
    }
}
