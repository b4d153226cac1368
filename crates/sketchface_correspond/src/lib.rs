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

use std::sync::{Arc as Shared, Mutex};

use rustc_hash::FxHashMap as HashMap;

use nalgebra::{DMatrix, DVector};
use sketchface_core::box_qp::matvec;
use sketchface_core::{CorrespondenceProblem, Error, LandmarkSet, LiftedStroke, LinearFit, ParamDefault, ParamSpec, Params, Result, Vec3};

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

/// One placement of the anchors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Candidate {
    /// Stroke sample of the first anchor.
    pub a: usize,
    /// Stroke sample of the second anchor (unused for a cyclic shift).
    pub b: usize,
    /// Direction along a closed stroke: +1 or -1.
    pub dir: i8,
}

/// Arcs between anchors: chain indices in order and their fractions.
#[derive(Clone, Debug)]
struct Arc {
    from: usize,
    members: Vec<usize>,
    fractions: Vec<f64>,
}

/// Everything fixed for one region: the arcs and the stroke's arc lengths.
#[derive(Clone, Debug)]
pub struct Layout {
    m: usize,
    closed: bool,
    kind: Kind,
    arcs: Vec<Arc>,
    stroke: Vec<Vec3>,
    s: Vec<f64>,
    /// Per cell of [`GRID_CELLS_PER_SAMPLE`] cells a sample along
    /// `0..total`, the last sample at or before the cell's start: where
    /// [`Layout::point_at`] starts its scan (in place of a binary search,
    /// a third of a candidate's scoring on ICT's mouth).
    grid: Vec<u32>,
    total: f64,
    /// Whether the stroke is used as closed.
    stroke_closed: bool,
    /// An open chain's ends go to the stroke's ends (a partial stroke).
    ends_pinned: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Open,
    Corners(usize, usize),
    Shift,
}

fn chain_fractions(chain: &[Vec3], idx: &[usize], spacing: Spacing) -> Vec<f64> {
    // idx: [anchor, members..., anchor]; fractions of the members.
    let k = idx.len() - 2;
    match spacing {
        Spacing::Even => (1..=k).map(|j| j as f64 / (k + 1) as f64).collect(),
        Spacing::Proportional => {
            let mut cum = vec![0.0];
            for w in idx.windows(2) {
                cum.push(cum.last().copied().unwrap_or(0.0) + (chain[w[1]] - chain[w[0]]).norm());
            }
            let total = cum[cum.len() - 1];
            if total <= 0.0 {
                return (1..=k).map(|j| j as f64 / (k + 1) as f64).collect();
            }
            cum[1..=k].iter().map(|c| c / total).collect()
        }
    }
}

impl Layout {
    /// Lays out a region: which anchors, which arcs, the stroke's arc length.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the region when the stroke is too short, an
    /// open chain meets a closed stroke, or a closed chain an open stroke
    /// whose ends are far apart.
    pub fn new(problem: &CorrespondenceProblem<'_>, spacing: Spacing) -> Result<Self> {
        let chain: &LandmarkSet = problem.chain;
        let m = chain.vertices.len();
        let ctx = format!("region `{}`", problem.region);
        let stroke = &problem.stroke.points;
        if stroke.len() < 2 {
            return Err(Error::invalid(ctx, "the lifted stroke has fewer than 2 points", "draw a longer stroke"));
        }
        if problem.chain_positions.len() != m || m < 2 {
            return Err(Error::invalid(ctx, "chain positions do not match the chain", "report this bug"));
        }
        let (s, open_len) = sketchface_core::sketch::arc_lengths(stroke, false);
        let closing = (stroke[0] - stroke[stroke.len() - 1]).norm();
        let stroke_closed = if chain.closed {
            if !problem.stroke.closed && closing > 0.1 * open_len {
                return Err(Error::invalid(
                    ctx,
                    "the landmark chain is a closed loop but the stroke is open",
                    "draw the outline as a closed path (end it where it started, or close it with z), or mark the region `partial: true` if the stroke covers part of the feature",
                ));
            }
            true
        } else {
            if problem.stroke.closed {
                return Err(Error::invalid(
                    ctx,
                    "the landmark chain is open but the stroke is closed",
                    "draw an open stroke for this region",
                ));
            }
            false
        };
        let total = if stroke_closed { open_len + closing } else { open_len };
        if total <= 0.0 {
            return Err(Error::invalid(ctx, "the lifted stroke has zero length", "draw a stroke along the feature"));
        }
        let pos = problem.chain_positions;
        let index_of = |v: u32| chain.vertices.iter().position(|&x| x == v);
        let kind = if !chain.closed {
            Kind::Open
        } else if chain.corners.len() >= 2 {
            let (mut c0, mut c1) = (index_of(chain.corners[0]).unwrap_or(0), index_of(chain.corners[1]).unwrap_or(m / 2));
            if c0 > c1 {
                std::mem::swap(&mut c0, &mut c1);
            }
            if c0 == c1 { Kind::Shift } else { Kind::Corners(c0, c1) }
        } else {
            Kind::Shift
        };
        let arcs = match kind {
            Kind::Open => {
                let idx: Vec<usize> = (0..m).collect();
                vec![Arc { from: 0, members: idx[1..m - 1].to_vec(), fractions: chain_fractions(pos, &idx, spacing) }]
            }
            Kind::Corners(c0, c1) => {
                let a1: Vec<usize> = (c0..=c1).collect();
                let a2: Vec<usize> = (c1..m).chain(0..=c0).collect();
                vec![
                    Arc { from: c0, members: a1[1..a1.len() - 1].to_vec(), fractions: chain_fractions(pos, &a1, spacing) },
                    Arc { from: c1, members: a2[1..a2.len() - 1].to_vec(), fractions: chain_fractions(pos, &a2, spacing) },
                ]
            }
            Kind::Shift => {
                let idx: Vec<usize> = (0..m).chain(std::iter::once(0)).collect();
                vec![Arc { from: 0, members: idx[1..m].to_vec(), fractions: chain_fractions(pos, &idx, spacing) }]
            }
        };
        let ends_pinned = problem.ends_pinned && kind == Kind::Open;
        let grid = sample_grid(&s, total);
        Ok(Self { m, closed: chain.closed, kind, arcs, stroke: stroke.clone(), s, grid, total, stroke_closed, ends_pinned })
    }

    /// Whether the chain's ends go to the stroke's ends (a partial stroke).
    pub fn ends_pinned(&self) -> bool {
        self.ends_pinned
    }

    /// Number of stroke samples.
    pub fn samples(&self) -> usize {
        self.stroke.len()
    }

    /// Every candidate the paper's search considers, at sample stride `step`.
    pub fn candidates(&self, step: usize) -> Vec<Candidate> {
        let n = self.samples();
        let step = step.max(1);
        let mut out = Vec::new();
        if self.ends_pinned {
            return vec![Candidate { a: 0, b: n - 1, dir: 1 }];
        }
        match self.kind {
            Kind::Open => {
                for a in (0..n).step_by(step) {
                    for b in (0..n).step_by(step) {
                        if a != b {
                            out.push(Candidate { a, b, dir: 1 });
                        }
                    }
                }
            }
            Kind::Corners(..) => {
                for dir in [1i8, -1] {
                    for a in (0..n).step_by(step) {
                        for b in (0..n).step_by(step) {
                            if a != b {
                                out.push(Candidate { a, b, dir });
                            }
                        }
                    }
                }
            }
            Kind::Shift => {
                for dir in [1i8, -1] {
                    for a in (0..n).step_by(step) {
                        out.push(Candidate { a, b: a, dir });
                    }
                }
            }
        }
        out
    }

    /// The candidates around `c` within `radius` samples (full resolution).
    pub fn neighbourhood(&self, c: Candidate, radius: usize) -> Vec<Candidate> {
        self.neighbourhood_stepped(c, radius, 1)
    }

    /// The candidates around `c` within `radius` samples, every `step`-th.
    pub fn neighbourhood_stepped(&self, c: Candidate, radius: usize, step: usize) -> Vec<Candidate> {
        if self.ends_pinned {
            return vec![c];
        }
        let step = step.max(1) as isize;
        let n = self.samples() as isize;
        let r = radius as isize;
        let wrap = |x: isize| -> Option<usize> {
            if self.stroke_closed { Some(x.rem_euclid(n) as usize) } else { (0..n).contains(&x).then_some(x as usize) }
        };
        let mut out = Vec::new();
        let offsets: Vec<isize> = (-r..=r).filter(|d| d % step == 0).collect();
        for &da in &offsets {
            let Some(a) = wrap(c.a as isize + da) else { continue };
            if self.kind == Kind::Shift {
                out.push(Candidate { a, b: a, dir: c.dir });
                continue;
            }
            for &db in &offsets {
                let Some(b) = wrap(c.b as isize + db) else { continue };
                if a != b {
                    out.push(Candidate { a, b, dir: c.dir });
                }
            }
        }
        out
    }

    /// The candidates whose anchors lie at the samples nearest an earlier
    /// answer's landmarks (`stroke_positions`, fractional sample indices in
    /// chain order, as a strategy returns them), in both directions on a
    /// closed stroke: where a search of the same stroke can start again.
    /// Empty when the positions do not match this layout.
    pub fn anchors_near(&self, stroke_positions: &[f64]) -> Vec<Candidate> {
        let n = self.samples();
        if stroke_positions.len() != self.m || n < 2 || stroke_positions.iter().any(|x| !x.is_finite()) {
            return Vec::new();
        }
        if self.ends_pinned {
            return vec![Candidate { a: 0, b: n - 1, dir: 1 }];
        }
        let at = |k: usize| -> usize {
            let x = stroke_positions[k].round();
            if self.stroke_closed { (x as i64).rem_euclid(n as i64) as usize } else { x.clamp(0.0, (n - 1) as f64) as usize }
        };
        match self.kind {
            Kind::Open => {
                let (a, b) = (at(0), at(self.m - 1));
                if a == b { Vec::new() } else { vec![Candidate { a, b, dir: 1 }] }
            }
            Kind::Corners(c0, c1) => {
                let (a, b) = (at(c0), at(c1));
                if a == b { Vec::new() } else { vec![Candidate { a, b, dir: 1 }, Candidate { a, b, dir: -1 }] }
            }
            Kind::Shift => {
                let a = at(0);
                vec![Candidate { a, b: a, dir: 1 }, Candidate { a, b: a, dir: -1 }]
            }
        }
    }

    /// How far apart two candidates are, in samples (wrapped on a closed
    /// stroke; `usize::MAX` between directions).
    pub fn distance(&self, c: Candidate, d: Candidate) -> usize {
        if c.dir != d.dir {
            return usize::MAX;
        }
        let n = self.samples();
        let gap = |x: usize, y: usize| {
            let g = x.abs_diff(y);
            if self.stroke_closed { g.min(n - g) } else { g }
        };
        gap(c.a, d.a) + gap(c.b, d.b)
    }

    /// The stroke point at arc length `u` (wrapped on a closed stroke).
    pub fn point_at(&self, u: f64) -> Vec3 {
        let n = self.stroke.len();
        let u = if self.stroke_closed { wrap(u, self.total) } else { u.clamp(0.0, self.total) };
        let k = segment_at(&self.s, &self.grid, self.total, u);
        if k + 1 < n {
            let (s0, s1) = (self.s[k], self.s[k + 1]);
            let t = if s1 > s0 { (u - s0) / (s1 - s0) } else { 0.0 };
            self.stroke[k] + (self.stroke[k + 1] - self.stroke[k]) * t
        } else if self.stroke_closed {
            let (s0, s1) = (self.s[n - 1], self.total);
            let t = if s1 > s0 { (u - s0) / (s1 - s0) } else { 0.0 };
            self.stroke[n - 1] + (self.stroke[0] - self.stroke[n - 1]) * t
        } else {
            self.stroke[n - 1]
        }
    }

    /// The targets of a candidate (one per landmark, chain order) and where
    /// each lies on the stroke (arc length).
    pub fn place(&self, c: Candidate) -> (Vec<Vec3>, Vec<f64>) {
        let mut u = vec![0.0; self.m];
        self.arc_lengths(c, &mut u);
        let p = u.iter().map(|&x| self.point_at(x)).collect();
        (p, u)
    }

    /// [`Layout::place`]'s targets written into `out`, stacked (`x, y, z`
    /// per landmark), `u` a buffer of one entry per landmark.
    fn place_stacked(&self, c: Candidate, u: &mut [f64], out: &mut [f64]) {
        self.arc_lengths(c, u);
        for (x, o) in u.iter().zip(out.chunks_exact_mut(3)) {
            let p = self.point_at(*x);
            o.copy_from_slice(&[p.x, p.y, p.z]);
        }
    }

    /// Where each landmark of candidate `c` lies on the stroke (arc
    /// length), into `u` (one per landmark).
    fn arc_lengths(&self, c: Candidate, u: &mut [f64]) {
        let ua = self.s[c.a];
        let ub = self.s[c.b];
        let dir = c.dir as f64;
        let span = |from: f64, to: f64| -> f64 { if self.stroke_closed { (dir * (to - from)).rem_euclid(self.total) } else { to - from } };
        match self.kind {
            Kind::Open => {
                u[0] = ua;
                u[self.m - 1] = ub;
                let arc = &self.arcs[0];
                for (&k, &f) in arc.members.iter().zip(&arc.fractions) {
                    u[k] = ua + f * (ub - ua);
                }
            }
            Kind::Corners(c0, c1) => {
                u[c0] = ua;
                u[c1] = ub;
                let l1 = span(ua, ub);
                let l2 = self.total - l1;
                for (arc, (start, len)) in self.arcs.iter().zip([(ua, l1), (ub, l2)]) {
                    debug_assert!(arc.from == c0 || arc.from == c1);
                    for (&k, &f) in arc.members.iter().zip(&arc.fractions) {
                        u[k] = start + dir * f * len;
                    }
                }
            }
            Kind::Shift => {
                u[0] = ua;
                let arc = &self.arcs[0];
                for (&k, &f) in arc.members.iter().zip(&arc.fractions) {
                    u[k] = ua + dir * f * self.total;
                }
            }
        }
    }

    /// Whether the chain is closed (for the bend term).
    pub fn closed(&self) -> bool {
        self.closed
    }

    /// Total arc length of the stroke (with the closing segment when closed).
    pub fn total_length(&self) -> f64 {
        self.total
    }

    /// Whether the stroke is used as a closed loop.
    pub fn stroke_closed(&self) -> bool {
        self.stroke_closed
    }
}

/// `u.rem_euclid(total)` (`total > 0`) to the bit, without its `fmod`
/// for the arc lengths a candidate's landmarks take, which lie within one
/// loop of the range: in `[0, total)` it is `u`; in `[total, 2 total)`,
/// `u - total`, exact (Sterbenz), as `fmod`'s result is; in `(-total, 0)`,
/// `fmod` gives `u` and `rem_euclid` adds `total` (at `-total` it gives
/// `-0.0`, left to `rem_euclid`).
fn wrap(u: f64, total: f64) -> f64 {
    if (0.0..total).contains(&u) {
        u
    } else if (total..2.0 * total).contains(&u) {
        u - total
    } else if u > -total && u < 0.0 {
        u + total
    } else {
        u.rem_euclid(total)
    }
}

/// Cells of [`Layout`]'s lookup grid per stroke sample.
const GRID_CELLS_PER_SAMPLE: usize = 4;

/// [`Layout`]'s lookup grid of arc lengths `s` (increasing from 0) over
/// `0..=total`: cell `c` starts at `c * total / (cells - 1)` and holds the
/// last sample at or before that (0 before the first).
fn sample_grid(s: &[f64], total: f64) -> Vec<u32> {
    let cells = GRID_CELLS_PER_SAMPLE * s.len().max(1) + 1;
    let mut grid = Vec::with_capacity(cells);
    let mut k = 0usize;
    for c in 0..cells {
        let at = (c as f64 / (cells - 1) as f64) * total;
        while k + 1 < s.len() && s[k + 1] <= at {
            k += 1;
        }
        grid.push(k as u32);
    }
    grid
}

/// The last sample of arc lengths `s` at or before `u` (`0..=total`),
/// scanning from `grid`'s cell ([`sample_grid`]).
fn segment_at(s: &[f64], grid: &[u32], total: f64, u: f64) -> usize {
    let cell = if total > 0.0 { ((u / total) * (grid.len() - 1) as f64) as usize } else { 0 };
    let mut k = grid[cell.min(grid.len() - 1)] as usize;
    while k > 0 && s[k] > u {
        k -= 1;
    }
    while k + 1 < s.len() && s[k + 1] <= u {
        k += 1;
    }
    k
}

/// The local bend `theta_i` at every landmark (0 at an open chain's ends).
pub fn bend(points: &[Vec3], closed: bool) -> Vec<f64> {
    let m = points.len();
    (0..m).map(|i| bend_at(|k| points[k], m, closed, i)).collect()
}

/// [`bend`] at landmark `i` of `m`, the points given by `at`.
fn bend_at(at: impl Fn(usize) -> Vec3, m: usize, closed: bool, i: usize) -> f64 {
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
fn energy_with(m: usize, t: impl Fn(usize) -> Vec3, f: impl Fn(usize) -> Vec3, closed: bool, beta: f64) -> f64 {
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
fn bend_difference(m: usize, t: &impl Fn(usize) -> Vec3, f: &impl Fn(usize) -> Vec3, closed: bool) -> f64 {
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
fn point_of(col: &[f64], k: usize) -> Vec3 {
    Vec3::new(col[3 * k], col[3 * k + 1], col[3 * k + 2])
}

/// Where each landmark meets the stroke with the least motion: the point
/// of `stroke` (pixels, the searched samples) nearest the landmark's
/// projection `seen[i]`, within half-way to its neighbours' assigned
/// positions `u` (fractional sample indices, chain order, as a strategy
/// returns them). The windows do not overlap, so the chain keeps the order
/// and the side of the stroke the search chose; an open chain's end
/// landmarks may slide to the stroke's ends. Returns the settled stroke
/// positions and their pixels.
///
/// With `ends_pinned` (an open chain cut to what a partial stroke covers),
/// the first and last landmarks stay at the stroke's ends.
pub fn settle(
    stroke: &[sketchface_core::Vec2],
    stroke_closed: bool,
    u: &[f64],
    seen: &[sketchface_core::Vec2],
    ends_pinned: bool,
) -> (Vec<f64>, Vec<sketchface_core::Vec2>) {
    settle_spaced(stroke, stroke_closed, u, seen, ends_pinned, 0.0)
}

/// [`settle`], then no gap between neighbouring landmarks along the stroke
/// shorter than `min_spacing` times its share: the gap the two had under
/// F1 (`seen`), scaled by how much the whole chain shrinks or grows onto
/// the stroke. Where settling bunches landmarks (a stroke drawn smaller
/// than the feature: every landmark past the stroke's corner settles on
/// the corner) the bunched ones slide apart along the stroke, as little as
/// the bound allows (a least-squares projection onto the bound, exact by
/// pool-adjacent-violators), so they still land on the stroke in order.
/// `min_spacing` 0 is [`settle`].
pub fn settle_spaced(
    stroke: &[sketchface_core::Vec2],
    stroke_closed: bool,
    u: &[f64],
    seen: &[sketchface_core::Vec2],
    ends_pinned: bool,
    min_spacing: f64,
) -> (Vec<f64>, Vec<sketchface_core::Vec2>) {
    use sketchface_core::Vec2;
    let n = stroke.len();
    let m = u.len().min(seen.len());
    if n < 2 || m == 0 {
        return (u.to_vec(), (0..m).map(|i| seen[i]).collect());
    }
    let period = n as f64;
    // Unwrap a loop's positions into one monotone run.
    let mut run = u[..m].to_vec();
    if stroke_closed {
        for i in 1..m {
            while run[i] - run[i - 1] > 0.5 * period {
                run[i] -= period;
            }
            while run[i] - run[i - 1] < -0.5 * period {
                run[i] += period;
            }
        }
    }
    let rising = m < 2 || run[m - 1] >= run[0];
    let last = if stroke_closed { period } else { period - 1.0 };
    let point = |j: isize| -> Vec2 { stroke[j.rem_euclid(n as isize) as usize] };
    let mut out_u = Vec::with_capacity(m);
    let mut out_p = Vec::with_capacity(m);
    for i in 0..m {
        // The window, in the chain's direction.
        let before = if i > 0 {
            0.5 * (run[i - 1] + run[i])
        } else if stroke_closed && m > 1 {
            // Half-way to the last landmark, one period back.
            let prev = run[m - 1] - if rising { period } else { -period };
            0.5 * (prev + run[0])
        } else if rising {
            0.0
        } else {
            last
        };
        let after = if i + 1 < m {
            0.5 * (run[i] + run[i + 1])
        } else if stroke_closed && m > 1 {
            let next = run[0] + if rising { period } else { -period };
            0.5 * (run[i] + next)
        } else if rising {
            last
        } else {
            0.0
        };
        let (a, b) = if before <= after { (before, after) } else { (after, before) };
        let (a, b) = if stroke_closed { (a, b) } else { (a.clamp(0.0, last), b.clamp(0.0, last)) };
        let q = seen[i];
        if ends_pinned && !stroke_closed && (i == 0 || i + 1 == m) {
            let end = if (i == 0) == rising { 0 } else { n - 1 };
            out_u.push(end as f64);
            out_p.push(stroke[end]);
            continue;
        }
        let (mut best, mut best_t, mut best_p) = (f64::INFINITY, run[i], q);
        let (j0, j1) = (a.floor() as isize, ((b.ceil() as isize) - 1).max(a.floor() as isize));
        for j in j0..=j1 {
            // An open stroke's segments are 0..n-1.
            let j = if stroke_closed { j } else { j.clamp(0, n as isize - 2) };
            let (p0, p1) = (point(j), point(j + 1));
            let (lo, hi) = ((a - j as f64).clamp(0.0, 1.0), (b - j as f64).clamp(0.0, 1.0));
            let d = p1 - p0;
            let l2 = d.norm_squared();
            let t = if l2 > 0.0 { ((q - p0).dot(&d) / l2).clamp(lo, hi) } else { lo };
            let p = p0 + d * t;
            let e = (p - q).norm_squared();
            if e < best {
                (best, best_t, best_p) = (e, j as f64 + t, p);
            }
        }
        out_u.push(best_t);
        out_p.push(best_p);
    }
    if min_spacing > 0.0
        && m >= 2
        && let Some(spaced) = spread_apart(stroke, stroke_closed, &out_u, seen, ends_pinned, min_spacing)
    {
        out_p = spaced.iter().map(|&t| point_at_index(stroke, stroke_closed, t)).collect();
        out_u = spaced;
    }
    if stroke_closed {
        out_u.iter_mut().for_each(|t| *t = t.rem_euclid(period));
    }
    (out_u, out_p)
}

/// The point at fractional sample index `t` of a pixel polyline (a loop's
/// index unwrapped).
fn point_at_index(stroke: &[sketchface_core::Vec2], closed: bool, t: f64) -> sketchface_core::Vec2 {
    let n = stroke.len() as isize;
    let (j, f) = if closed {
        (t.floor() as isize, t - t.floor())
    } else {
        let j = (t.floor() as isize).clamp(0, n - 2);
        (j, (t - j as f64).clamp(0.0, 1.0))
    };
    let (p0, p1) = (stroke[j.rem_euclid(n) as usize], stroke[(j + 1).rem_euclid(n) as usize]);
    p0 + (p1 - p0) * f
}

/// [`settle_spaced`]'s bound on settled positions `t` (fractional sample
/// indices, a loop's unwrapped, monotone along the chain): the positions
/// nearest `t` (least squares in arc length) whose gaps are at least
/// `min_spacing` times their shares. `None` when nothing needs to move or
/// the bound cannot be met.
fn spread_apart(
    stroke: &[sketchface_core::Vec2],
    closed: bool,
    t: &[f64],
    seen: &[sketchface_core::Vec2],
    ends_pinned: bool,
    min_spacing: f64,
) -> Option<Vec<f64>> {
    let n = stroke.len();
    let m = t.len();
    // Arc length at each sample, and the stroke's length (a loop's closed).
    let mut cum = Vec::with_capacity(n + 1);
    cum.push(0.0);
    for j in 0..n - 1 {
        cum.push(cum[j] + (stroke[j + 1] - stroke[j]).norm());
    }
    let length = if closed { cum[n - 1] + (stroke[0] - stroke[n - 1]).norm() } else { cum[n - 1] };
    if length.is_nan() || length <= 0.0 {
        return None;
    }
    if closed {
        cum.push(length);
    }
    let segments = if closed { n } else { n - 1 };
    let to_arc = |t: f64| -> f64 {
        let laps = if closed { (t / n as f64).floor() } else { 0.0 };
        let local = t - laps * n as f64;
        let j = (local.floor().max(0.0) as usize).min(segments - 1);
        let f = (local - j as f64).clamp(0.0, 1.0);
        laps * length + cum[j] + f * (cum[j + 1] - cum[j])
    };
    let from_arc = |a: f64| -> f64 {
        let laps = if closed { (a / length).floor() } else { 0.0 };
        let local = (a - laps * length).clamp(0.0, if closed { length } else { cum[n - 1] });
        let j = cum[..=segments].partition_point(|&c| c <= local).saturating_sub(1).min(segments - 1);
        let seg = cum[j + 1] - cum[j];
        let f = if seg > 0.0 { (local - cum[j]) / seg } else { 0.0 };
        laps * n as f64 + j as f64 + f
    };
    // Along the chain's direction: flip a chain that runs against the stroke.
    let sign = if t[m - 1] >= t[0] { 1.0 } else { -1.0 };
    let x: Vec<f64> = t.iter().map(|&v| sign * to_arc(v)).collect();
    // Each gap's share: the chain's F1 gap, scaled to the stroke.
    let gaps = if closed { m } else { m - 1 };
    let d: Vec<f64> = (0..gaps).map(|i| (seen[(i + 1) % m] - seen[i]).norm()).collect();
    let span = if closed { length } else { x[m - 1] - x[0] };
    let total: f64 = d.iter().sum();
    if total.is_nan() || total <= 0.0 || span.is_nan() || span <= 0.0 {
        return None;
    }
    let g: Vec<f64> = d.iter().map(|di| min_spacing * span * di / total).collect();
    // Nothing bunched: keep the settled positions.
    let bunched = (0..m - 1).any(|i| x[i + 1] - x[i] < g[i] * (1.0 - 1e-9));
    if !bunched {
        return None;
    }
    // y_i = x_i - sum_{k<i} g_k must not decrease: isotonic regression of
    // the shifted positions (pool adjacent violators).
    let mut offset = vec![0.0; m];
    for i in 1..m {
        offset[i] = offset[i - 1] + g[i - 1];
    }
    let mut blocks: Vec<(f64, usize)> = Vec::with_capacity(m);
    for i in 0..m {
        blocks.push((x[i] - offset[i], 1));
        while blocks.len() >= 2 {
            let (b, nb) = blocks[blocks.len() - 1];
            let (a, na) = blocks[blocks.len() - 2];
            if a <= b {
                break;
            }
            blocks.pop();
            let len = blocks.len();
            blocks[len - 1] = ((a * na as f64 + b * nb as f64) / (na + nb) as f64, na + nb);
        }
    }
    let mut y: Vec<f64> = blocks.iter().flat_map(|&(v, c)| std::iter::repeat_n(v, c)).collect();
    // An open stroke's ends bound the run (pinned ends stay where they are).
    if !closed {
        let (lo, hi) = if sign > 0.0 { (0.0, cum[n - 1]) } else { (-cum[n - 1], 0.0) };
        let (lo, hi) = if ends_pinned { (x[0], x[m - 1]) } else { (lo, hi) };
        let (ylo, yhi) = (lo, hi - offset[m - 1]);
        if ylo > yhi {
            return None;
        }
        y.iter_mut().for_each(|v| *v = v.clamp(ylo, yhi));
        if ends_pinned {
            y[0] = ylo;
            y[m - 1] = yhi;
        }
    }
    // A loop's closing gap keeps its share too: `y` within a window of
    // width `length - sum g`. For a fixed window the bounded isotonic
    // answer is the unbounded one clamped to it; the cost is convex in the
    // window's start, found by ternary search.
    if closed {
        let width = length - offset[m - 1] - g[m - 1];
        if width < 0.0 {
            return None;
        }
        let z: Vec<f64> = x.iter().zip(&offset).map(|(a, o)| a - o).collect();
        let cost = |a: f64| -> f64 { y.iter().zip(&z).map(|(v, zi)| (v.clamp(a, a + width) - zi).powi(2)).sum() };
        let (mut lo, mut hi) = (y[0] - width, y[m - 1]);
        for _ in 0..100 {
            let (p, q) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
            if cost(p) <= cost(q) {
                hi = q;
            } else {
                lo = p;
            }
        }
        let a = 0.5 * (lo + hi);
        y.iter_mut().for_each(|v| *v = v.clamp(a, a + width));
    }
    let out: Vec<f64> = y.iter().zip(&offset).map(|(v, o)| v + o).collect();
    Some(out.iter().map(|&a| from_arc(sign * a)).collect())
}

/// The stroke positions in "sample" units, for reports.
pub fn to_sample_units(layout: &Layout, u: &[f64]) -> Vec<f64> {
    u.iter()
        .map(|&x| {
            let k = layout.s.partition_point(|&s| s <= x).saturating_sub(1);
            let (s0, s1) = (layout.s[k], layout.s.get(k + 1).copied().unwrap_or(layout.total));
            k as f64 + if s1 > s0 { (x - s0) / (s1 - s0) } else { 0.0 }
        })
        .collect()
}

/// A lifted stroke made from exact 3D points (tests and synthetic strokes).
pub fn synthetic_stroke(points: Vec<Vec3>, closed: bool) -> LiftedStroke {
    let n = points.len();
    LiftedStroke { pixels: vec![sketchface_core::Vec2::zeros(); n], points, hit: vec![true; n], closed }
}

// ----- the fast search (used by `correspond.fast` and `correspond.dp`) -----

#[derive(Clone, Copy, Debug)]
struct Eval {
    /// Affine-model energy (exact when `in_bounds`).
    e: f64,
    in_bounds: bool,
    /// Lower bound of the exact energy (computed only outside the box).
    lb: f64,
}

/// What scoring computed for a candidate whose weights leave the box,
/// kept for its exact energy and bounds.
struct Outside {
    /// Its targets, stacked.
    pv: DVector<f64>,
    /// Its unbounded weights `u = G P + g0`.
    u: DVector<f64>,
    /// `D^T r` and `||r||^2`, `r = pv - b0`.
    c: DVector<f64>,
    rr: f64,
}

/// An exactly fitted candidate, kept for the bounds and warm starts of its
/// neighbours.
struct Fitted {
    /// Its targets, stacked.
    pv: DVector<f64>,
    /// Its unbounded weights `u = G P + g0`.
    u: DVector<f64>,
    /// Its bounded weights.
    w: DVector<f64>,
    /// `sqrt` of its position term at the bounded weights.
    root: f64,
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
    cache: Option<&mut dyn sketchface_core::box_qp::FactorStore>,
) -> Result<(sketchface_core::box_qp::BoxQpSolution, DVector<f64>)> {
    let g = matvec(&lin.h, u);
    let s = sketchface_core::box_qp::solve_box_qp_cached(&lin.h, &g, &lin.lower, &lin.upper, start, cache)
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
struct RegionDerived {
    /// The `D` it was derived from (the cache's key, compared exactly).
    d: DMatrix<f64>,
    /// An orthonormal basis of `D`'s columns, transposed.
    qt: DMatrix<f64>,
    /// `D^T` (products with it as matrix products: nalgebra's `tr_mul`
    /// takes dot products one by one, several times slower).
    dt: DMatrix<f64>,
    hr: DMatrix<f64>,
    /// The largest eigenvalue of `H_r` (a projected gradient's step).
    lmax: f64,
}

/// [`RegionDerived`] of `d`, from a small process-wide cache: a region's
/// `D` is the same in every search of a job (both passes, every edit),
/// and its SVD took about a tenth of a warm five-region search on ICT.
/// The key is `D` itself, compared exactly, so a hit is the same result.
/// `None` when the SVD fails.
fn region_derived(d: &DMatrix<f64>) -> Option<Shared<RegionDerived>> {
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
fn region_dual_bound(q: &RegionDerived, c: &DVector<f64>, rr: f64, lower: &[f64], upper: &[f64], w: &DVector<f64>) -> (f64, DVector<f64>) {
    let hw = matvec(&q.hr, w);
    (dual_bound_at(c.as_slice(), hw.as_slice(), w.as_slice(), rr, lower, upper), hw)
}

/// [`region_dual_bound`] given `H_r w` (`hw`).
fn dual_bound_at(c: &[f64], hw: &[f64], w: &[f64], rr: f64, lower: &[f64], upper: &[f64]) -> f64 {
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
fn region_bounds_batch(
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
fn region_bound(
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

/// How the fast search re-scores the candidates whose weights leave the
/// box (the levers of its exact fits, for measuring them; the plugin uses
/// the default).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FastOptions {
    /// Bound a candidate from its exactly fitted neighbours
    /// ([`neighbour_root_bounds`]) and skip its exact fit when the bound
    /// cannot win.
    pub neighbour_bounds: bool,
    /// Start an exact fit from its nearest fitted neighbour's weights
    /// (else from the last fit's).
    pub warm_from_nearest: bool,
    /// Bound a candidate through a fitted candidate's bounded weights
    /// taken as a feasible point of *its* fit ([`gap_lower_bound`]) and
    /// skip its exact fit when the bound cannot win. Off by default:
    /// measured (BENCHMARKS.md), once the region's box fit runs it rules
    /// out 2 fits a warm run on ICT and costs more than they did.
    pub gap_bounds: bool,
    /// Bound a candidate's position term by the box's best fit of its
    /// region alone ([`box_residual_lower_bound`]), its dual evaluated
    /// along this many projected-gradient steps from the clamped unbounded
    /// weights (0: not at all), and skip its exact fit when the bound
    /// cannot win.
    pub dual_iterations: usize,
    /// Take those steps with Nesterov's momentum (FISTA).
    pub accelerated: bool,
    /// Bound each candidate outside the box, as it is scored, by what of
    /// its targets lies outside the span of the shapes' deltas.
    pub span_bound: bool,
    /// Best first (off by default: fewer fits, no faster, BENCHMARKS.md):
    /// the region's box-fit bound is taken for every candidate
    /// outside the box as it is scored (all together, matrix products),
    /// and the exact fits go in the order of that bound, stopping where
    /// it reaches the best energy so far (else in the order of the affine
    /// score, the bound taken one candidate at a time, each stopping early).
    pub best_first: bool,
}

impl Default for FastOptions {
    fn default() -> Self {
        Self {
            neighbour_bounds: true,
            warm_from_nearest: true,
            gap_bounds: false,
            dual_iterations: 8,
            accelerated: true,
            span_bound: true,
            best_first: false,
        }
    }
}

/// What a fast search found and what it took.
#[derive(Clone, Copy, Debug)]
pub struct FastSearch {
    pub candidate: Candidate,
    /// Its exact eq. 2 energy.
    pub energy: f64,
    /// Candidates scored by F1's affine form.
    pub evaluated: usize,
    /// Exact bounded fits.
    pub exact_fits: usize,
    /// Candidates outside the box whose exact fit a neighbour's bound
    /// made unnecessary.
    pub pruned_by_neighbours: usize,
    /// Active-set steps of the exact fits together.
    pub qp_steps: usize,
    /// Candidates outside the box whose exact fit a gap bound
    /// ([`gap_lower_bound`]) made unnecessary.
    pub pruned_by_gap: usize,
    /// Candidates outside the box whose exact fit the region's own box
    /// fit ([`FastOptions::dual_iterations`]) made unnecessary.
    pub pruned_by_dual: usize,
}

/// How far the neighbour bounds and warm starts look, in samples per
/// anchor.
const NEIGHBOUR_RADIUS: usize = 2;

struct Model<'a> {
    lin: LinearFit,
    /// [`FastOptions::span_bound`].
    span_bound: bool,
    /// Steps of the region's box-fit bound taken as candidates are scored
    /// (0: none; [`FastOptions::best_first`]).
    scored_iterations: usize,
    accelerated: bool,
    derived: Shared<RegionDerived>,
    layout: &'a Layout,
    beta: f64,
}

impl Model<'_> {
    /// A lower bound of `o`'s position term at any weights in the box: the
    /// dual bound ([`region_dual_bound`]) of the box's best fit of this
    /// region alone, along `iterations` projected-gradient steps on
    /// `||r - D w||^2` from the clamped unbounded weights (with Nesterov's
    /// momentum when `accelerated`), the largest seen; it stops early once
    /// it reaches `enough`.
    fn region_bound(&self, o: &Outside, enough: f64, iterations: usize, accelerated: bool) -> f64 {
        region_bound(&self.derived, &self.lin.lower, &self.lin.upper, o, enough, iterations, accelerated)
    }

    fn stacked(&self, c: Candidate) -> (Vec<Vec3>, DVector<f64>) {
        let (p, _) = self.layout.place(c);
        let pv = DVector::from_fn(3 * p.len(), |r, _| p[r / 3][r % 3]);
        (p, pv)
    }

    /// The exact eq. 2 energy of a candidate whose weights leave the box:
    /// the bounded F1 as a box QP, started from `start` (else from the
    /// unbounded weights).
    fn exact(
        &self,
        p: &[Vec3],
        pv: DVector<f64>,
        u: DVector<f64>,
        start: Option<&DVector<f64>>,
        cache: &mut dyn sketchface_core::box_qp::FactorStore,
    ) -> Result<(f64, Fitted, usize)> {
        let (s, f) = bounded_fit(&self.lin, &u, start.unwrap_or(&u), Some(cache))?;
        let fitted: Vec<Vec3> = (0..p.len()).map(|k| Vec3::new(f[3 * k], f[3 * k + 1], f[3 * k + 2])).collect();
        let root = (&pv - &f).norm();
        let e = energy(p, &fitted, self.layout.closed(), self.beta);
        Ok((e, Fitted { pv, u, w: s.w, root }, s.steps))
    }

    /// Scores candidates by F1's affine form, all at once: their targets
    /// as the columns of one matrix, so the two products with `G` and `D`
    /// are matrix products (measured: about 4x faster per candidate than
    /// one matrix-vector product each, on ICT's 80 mouth landmarks).
    fn eval_batch(&self, cs: &[Candidate]) -> (Vec<Eval>, Vec<(usize, Outside)>) {
        let k = cs.len();
        if k == 0 {
            return (Vec::new(), Vec::new());
        }
        let m3 = self.lin.d.nrows();
        let m = m3 / 3;
        let mut pvs = DMatrix::zeros(m3, k);
        let mut u = vec![0.0; self.layout.m];
        for (&c, col) in cs.iter().zip(pvs.as_mut_slice().chunks_exact_mut(m3)) {
            self.layout.place_stacked(c, &mut u, col);
        }
        let mut w = &self.lin.g * &pvs;
        for mut col in w.column_iter_mut() {
            col += &self.lin.g0;
        }
        let mut f = &self.lin.d * &w;
        for mut col in f.column_iter_mut() {
            col += &self.lin.b0;
        }
        let (lower, upper) = (&self.lin.lower, &self.lin.upper);
        let mut out = Vec::with_capacity(k);
        let mut outside_cols = Vec::new();
        let n = w.nrows();
        for j in 0..k {
            let wj = &w.as_slice()[j * n..(j + 1) * n];
            let in_bounds = wj.iter().zip(lower.iter().zip(upper)).all(|(x, (lo, hi))| *x >= lo - 1e-12 && *x <= hi + 1e-12);
            let (pj, fj) = (&pvs.as_slice()[j * m3..(j + 1) * m3], &f.as_slice()[j * m3..(j + 1) * m3]);
            let e = energy_with(m, |r| point_of(pj, r), |r| point_of(fj, r), self.layout.closed(), self.beta);
            if !in_bounds {
                outside_cols.push(j);
            }
            out.push(Eval { e, in_bounds, lb: e });
        }
        if outside_cols.is_empty() {
            return (out, Vec::new());
        }
        // Two lower bounds of the bounded fit's position term (the bend
        // term is never negative): what lies outside the shapes' span,
        // and, with u the unbounded weights and d = clamp(u) - u, the
        // unbounded residual less sqrt(d^T H d). The bounded minimiser
        // w_b has (w_b - u)^T H (w_b - u) <= d^T H d (F1 is the
        // quadratic (w - u)^T H (w - u) plus a constant, and clamp(u)
        // is feasible), and ||D (w_b - u)||^2 <= (w_b - u)^T H (w_b - u)
        // since H = D^T D + alpha I.
        let ko = outside_cols.len();
        let mut r = pvs.select_columns(&outside_cols);
        for mut col in r.column_iter_mut() {
            col -= &self.lin.b0;
        }
        let mut d = w.select_columns(&outside_cols);
        for mut col in d.column_iter_mut() {
            for (i, x) in col.iter_mut().enumerate() {
                *x = x.clamp(lower[i], upper[i]) - *x;
            }
        }
        // `Q^T r` (only for the span bound) and `D^T r`, each one product.
        let proj = self.span_bound.then(|| &self.derived.qt * &r);
        let c = &self.derived.dt * &r;
        let hd = &self.lin.h * &d;
        let rrs: Vec<f64> = r.column_iter().map(|col| col.norm_squared()).collect();
        let region = (self.scored_iterations > 0).then(|| {
            let x = w.select_columns(&outside_cols) + &d;
            region_bounds_batch(&self.derived, lower, upper, &c, &rrs, x, self.scored_iterations, self.accelerated)
        });
        let mut kept = Vec::with_capacity(ko);
        let mut diff = DVector::zeros(m3);
        for (a, &j) in outside_cols.iter().enumerate() {
            let rr = rrs[a];
            let outside = proj.as_ref().map_or(0.0, |proj| (rr - proj.column(a).norm_squared()).max(0.0));
            let delta = d.column(a).dot(&hd.column(a)).max(0.0);
            // (Into one buffer: the difference `pvs - f` a column takes, its
            // norm as before.)
            for ((x, p), q) in diff.iter_mut().zip(pvs.column(j).iter()).zip(f.column(j).iter()) {
                *x = p - q;
            }
            let residual = diff.norm_squared();
            let near = (residual.sqrt() - delta.sqrt()).max(0.0).powi(2);
            out[j].lb = outside.max(near).max(region.as_ref().map_or(0.0, |b| b[a]));
            kept.push((j, Outside { pv: pvs.column(j).into_owned(), u: w.column(j).into_owned(), c: c.column(a).into_owned(), rr }));
        }
        (out, kept)
    }

    /// Whether a fitted neighbour bounds `c`'s position term from below
    /// at `best` or more ([`neighbour_root_bounds`]; only within
    /// [`NEIGHBOUR_RADIUS`]), and the nearest fitted neighbour's weights.
    fn neighbour_bound<'f>(
        &self,
        c: Candidate,
        pv: &DVector<f64>,
        u: &DVector<f64>,
        fitted: &'f HashMap<Candidate, Fitted>,
        best: f64,
    ) -> (bool, Option<&'f DVector<f64>>) {
        let target = best.sqrt();
        let mut nearest = (usize::MAX, None);
        let mut beaten = false;
        for d in self.layout.neighbourhood(c, NEIGHBOUR_RADIUS) {
            let Some(f) = fitted.get(&d) else { continue };
            let dist = self.layout.distance(c, d);
            if dist < nearest.0 {
                nearest = (dist, Some(&f.w));
            }
            if beaten {
                continue;
            }
            // `||du||_H <= ||dp||` (G^T H G = D H^-1 D^T has eigenvalues
            // at most 1): the cheap bound `root - 2 ||dp||` first, the
            // exact norm only when that falls short but could reach.
            let dp = (pv - &f.pv).norm();
            if f.root - 2.0 * dp >= target {
                beaten = true;
            } else if f.root - dp >= target {
                let du = u - &f.u;
                let du_h = du.dot(&matvec(&self.lin.h, &du)).max(0.0).sqrt();
                beaten = neighbour_root_bounds(f.root, dp, du_h).0 >= target;
            }
        }
        (beaten, nearest.1)
    }
}

/// The fast search (see the `correspond.fast` plugin): the best candidate,
/// its exact eq. 2 energy, and how many candidates were scored.
///
/// # Errors
/// When the fit has no affine form, or a bounded fit fails.
pub fn fast_search(
    problem: &CorrespondenceProblem<'_>,
    layout: &Layout,
    settings: &Settings,
    stride: usize,
    seeds: usize,
) -> Result<(Candidate, f64, usize)> {
    fast_search_from(problem, layout, settings, stride, seeds, &[])
}

/// [`fast_search`] started again from `starts` (a search of the same
/// stroke, [`Layout::anchors_near`]): the pyramid is skipped and the
/// descent starts there. Measured on every example (BENCHMARKS.md, issue
/// 23): the pipeline's second pass chooses what a search from scratch
/// chooses, in half the time. With no starts it is [`fast_search`].
///
/// # Errors
/// As [`fast_search`].
pub fn fast_search_from(
    problem: &CorrespondenceProblem<'_>,
    layout: &Layout,
    settings: &Settings,
    stride: usize,
    seeds: usize,
    starts: &[Candidate],
) -> Result<(Candidate, f64, usize)> {
    let s = fast_search_with(problem, layout, settings, stride, seeds, FastOptions::default(), starts)?;
    Ok((s.candidate, s.energy, s.evaluated + s.exact_fits))
}

/// [`fast_search`] with its exact fits' levers chosen, from `starts` when
/// there are any ([`fast_search_from`]), and what it took.
///
/// # Errors
/// As [`fast_search`].
pub fn fast_search_with(
    problem: &CorrespondenceProblem<'_>,
    layout: &Layout,
    settings: &Settings,
    stride: usize,
    seeds: usize,
    options: FastOptions,
    starts: &[Candidate],
) -> Result<FastSearch> {
    let owner = "correspond.fast";
    let Some(lin) = problem.fit.linear() else {
        return Err(Error::invalid(
            owner,
            "the job's landmark fit gives no affine form (`PreparedFit::linear`), which this search bounds candidates with",
            "use `strategy: \"correspond.exhaustive\"` or `\"correspond.dp\"` with this fit: they fit every candidate exactly",
        ));
    };
    let derived = region_derived(&lin.d).ok_or_else(|| Error::invalid(owner, "SVD failed", "report this bug"))?;
    let model = Model {
        lin,
        span_bound: options.span_bound,
        scored_iterations: if options.best_first { options.dual_iterations } else { 0 },
        accelerated: options.accelerated,
        derived,
        layout,
        beta: settings.beta,
    };
    // The fit's shared cache, locked only per lookup: the regions'
    // searches may run on several threads (the pipeline's speculative
    // passes) and share it.
    let shared = problem.fit.factor_cache();
    let mut own = sketchface_core::box_qp::FactorCache::new(512);
    let mut locked = shared.as_deref().map(sketchface_core::box_qp::SharedFactors);
    let factors: &mut dyn sketchface_core::box_qp::FactorStore = match locked.as_mut() {
        Some(f) => f,
        None => &mut own,
    };

    let mut seen: HashMap<Candidate, Eval> = HashMap::default();
    // Scores a list of candidates, in its order, each once. (Scoring a
    // level's new candidates on the rayon pool was measured: no gain on 2
    // cores, where scores are about a quarter of the search.)
    let mut data: HashMap<Candidate, Outside> = HashMap::default();
    let eval_many =
        |cs: &[Candidate], seen: &mut HashMap<Candidate, Eval>, data: &mut HashMap<Candidate, Outside>| -> Vec<(f64, Candidate)> {
            let mut new: Vec<Candidate> = Vec::new();
            let mut queued = rustc_hash::FxHashSet::default();
            for &c in cs {
                if !seen.contains_key(&c) && queued.insert(c) {
                    new.push(c);
                }
            }
            let (evals, outside) = model.eval_batch(&new);
            for (c, ev) in new.iter().zip(evals) {
                seen.insert(*c, ev);
            }
            for (j, o) in outside {
                data.insert(new[j], o);
            }
            cs.iter().map(|c| (seen[c].e, *c)).collect()
        };
    // 1. A pyramid: every `stride`-th sample, then around the best
    //    `seeds` at half the stride, down to full resolution.
    let (first, mut step) = if starts.is_empty() { (layout.candidates(stride), stride) } else { (starts.to_vec(), 1) };
    let mut level = eval_many(&first, &mut seen, &mut data);
    while step > 1 {
        level.sort_by(|a, b| a.0.total_cmp(&b.0));
        let finer = (step / 2).max(1);
        let around: Vec<Candidate> = level.iter().take(seeds).flat_map(|&(_, c)| layout.neighbourhood_stepped(c, step, finer)).collect();
        level = eval_many(&around, &mut seen, &mut data);
        step = finer;
    }
    // 2. Full resolution around the final seeds.
    level.sort_by(|a, b| a.0.total_cmp(&b.0));
    let around: Vec<Candidate> = level.iter().take(seeds).flat_map(|&(_, c)| layout.neighbourhood(c, 1)).collect();
    eval_many(&around, &mut seen, &mut data);
    // Exact energies: in-bounds candidates are exact; the rest get the
    // bounded F1 when no lower bound (their own, or a fitted neighbour's)
    // rules them out.
    struct Exact {
        fitted: HashMap<Candidate, Fitted>,
        last: Option<Candidate>,
        best: (f64, Option<Candidate>),
        pruned: usize,
        pruned_gap: usize,
        pruned_dual: usize,
        /// Ruled out by a bound: the best energy only falls, so they stay
        /// ruled out.
        ruled_out: rustc_hash::FxHashSet<Candidate>,
        steps: usize,
    }
    let mut ex = Exact {
        fitted: HashMap::default(),
        last: None,
        best: (f64::INFINITY, None),
        pruned: 0,
        pruned_gap: 0,
        pruned_dual: 0,
        ruled_out: Default::default(),
        steps: 0,
    };
    let mut settle = |seen: &HashMap<Candidate, Eval>, data: &mut HashMap<Candidate, Outside>, ex: &mut Exact| -> Result<()> {
        for (&c, ev) in seen.iter() {
            if ev.in_bounds && ev.e < ex.best.0 {
                ex.best = (ev.e, Some(c));
            }
        }
        let mut outside: Vec<(Candidate, Eval)> = seen
            .iter()
            .filter(|(c, ev)| !ev.in_bounds && !ex.fitted.contains_key(c) && !ex.ruled_out.contains(c))
            .map(|(&c, &ev)| (c, ev))
            .collect();
        if options.best_first {
            outside.sort_by(|a, b| a.1.lb.total_cmp(&b.1.lb).then(a.1.e.total_cmp(&b.1.e)).then(a.0.cmp(&b.0)));
        } else {
            outside.sort_by(|a, b| a.1.e.total_cmp(&b.1.e).then(a.0.cmp(&b.0)));
        }
        for (at, &(c, ev)) in outside.iter().enumerate() {
            if ev.lb >= ex.best.0 {
                if options.best_first {
                    // In the order of the bound: none after this can win.
                    ex.ruled_out.extend(outside[at..].iter().map(|x| x.0));
                    break;
                }
                ex.ruled_out.insert(c);
                continue;
            }
            // Each candidate here is fitted or ruled out for good.
            let o = match data.remove(&c) {
                Some(o) => o,
                None => {
                    let (_, pv) = model.stacked(c);
                    let u = &model.lin.g * &pv + &model.lin.g0;
                    let r = &pv - &model.lin.b0;
                    Outside { c: model.lin.d.tr_mul(&r), rr: r.norm_squared(), pv, u }
                }
            };
            if !options.best_first
                && options.dual_iterations > 0
                && model.region_bound(&o, ex.best.0, options.dual_iterations, options.accelerated) >= ex.best.0
            {
                ex.pruned_dual += 1;
                ex.ruled_out.insert(c);
                continue;
            }
            let (pv, u) = (&o.pv, &o.u);
            let p: Vec<Vec3> = (0..pv.len() / 3).map(|k| Vec3::new(pv[3 * k], pv[3 * k + 1], pv[3 * k + 2])).collect();
            let (beaten, nearest) = if options.neighbour_bounds || options.warm_from_nearest {
                model.neighbour_bound(c, pv, u, &ex.fitted, ex.best.0)
            } else {
                (false, None)
            };
            if options.neighbour_bounds && beaten {
                ex.pruned += 1;
                ex.ruled_out.insert(c);
                continue;
            }
            let last = ex.last.and_then(|l| ex.fitted.get(&l)).map(|f| &f.w);
            if options.gap_bounds {
                let mut tried: Vec<&DVector<f64>> = Vec::with_capacity(2);
                let mut beaten = false;
                for wt in [nearest, last].into_iter().flatten() {
                    if tried.iter().any(|t| std::ptr::eq(*t, wt)) {
                        continue;
                    }
                    tried.push(wt);
                    if gap_lower_bound(&model.lin, &p, pv, u, wt, layout.closed(), model.beta) >= ex.best.0 {
                        beaten = true;
                        break;
                    }
                }
                if beaten {
                    ex.pruned_gap += 1;
                    ex.ruled_out.insert(c);
                    continue;
                }
            }
            let start = if options.warm_from_nearest { nearest.or(last) } else { last };
            let (e, record, steps) = model.exact(&p, o.pv, o.u, start, factors)?;
            ex.steps += steps;
            ex.fitted.insert(c, record);
            ex.last = Some(c);
            if e < ex.best.0 {
                ex.best = (e, Some(c));
            }
        }
        Ok(())
    };
    settle(&seen, &mut data, &mut ex)?;
    // 3. Descent over neighbouring samples at full resolution.
    while let Some(c) = ex.best.1 {
        let before = ex.best.0;
        eval_many(&layout.neighbourhood(c, 1), &mut seen, &mut data);
        settle(&seen, &mut data, &mut ex)?;
        if ex.best.0 >= before {
            break;
        }
    }
    let c = ex
        .best
        .1
        .ok_or_else(|| Error::invalid(format!("region `{}`", problem.region), "no candidate placement", "draw a longer stroke"))?;
    Ok(FastSearch {
        candidate: c,
        energy: ex.best.0,
        evaluated: seen.len(),
        exact_fits: ex.fitted.len(),
        pruned_by_neighbours: ex.pruned,
        qp_steps: ex.steps,
        pruned_by_gap: ex.pruned_gap,
        pruned_by_dual: ex.pruned_dual,
    })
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

#[cfg(test)]
mod tests {
    use sketchface_core::Vec2;

    use super::{Vec3, bend_at, bend_difference, point_at_index, settle, settle_spaced, wrap};

    #[test]
    fn the_gap_and_region_bounds_stay_under_the_exact_energy_and_meet_it_at_the_answer() {
        // Random fits the shape of a region's view of F1 (the region's rows
        // of the deltas, the Hessian of all regions' rows plus a prior,
        // weights in [0, 1]), random targets on open and closed chains,
        // with and without the bend term. Every bound stays under the
        // exact eq. 2 energy at the bounded weights; the gap bound at the
        // answer's own weights is that energy; and the bounds are not
        // vacuous.
        use nalgebra::{DMatrix, DVector};
        use sketchface_core::Vec3;
        let mut values = sketchface_core::testing::PseudoRandom::new(-1.0, 1.0, 7);
        let mut rnd = || values.next();
        let (m, k, held) = (10, 20, 15);
        let m3 = 3 * m;
        let (mut gap_useful, mut region_useful, mut cases) = (0, 0, 0);
        for trial in 0..24 {
            let alpha = 1e-3 * (1.0 + trial as f64);
            let lin = random_fit(&mut rnd, m3, held, k, alpha);
            let d = lin.d.clone();
            let derived = super::region_derived(&lin.d).unwrap();
            let closed = trial % 2 == 0;
            let beta = if trial % 4 < 2 { 0.0 } else { 0.5 };
            let points = |pv: &DVector<f64>| -> Vec<Vec3> { (0..m).map(|i| Vec3::new(pv[3 * i], pv[3 * i + 1], pv[3 * i + 2])).collect() };
            let exact = |pv: &DVector<f64>| {
                let u = &lin.g * pv + &lin.g0;
                let (s, f) = super::bounded_fit(&lin, &u, &u, None).unwrap();
                (super::energy(&points(pv), &points(&f), closed, beta), (pv - &f).norm_squared(), u, s.w)
            };
            let mut previous: Option<(DVector<f64>, DVector<f64>)> = None;
            for case in 0..25 {
                let scale = [0.2, 1.0, 3.0, 8.0][case % 4];
                let pv = match (&previous, case % 3) {
                    // A near neighbour of the last case.
                    (Some((p0, _)), 0) => p0 + DVector::from_fn(m3, |_, _| 0.05 * rnd()),
                    _ => DVector::from_fn(m3, |_, _| scale * rnd()),
                };
                let (e, position, u, w) = exact(&pv);
                let tol = 1e-9 * (1.0 + e);
                let p = points(&pv);
                // At the answer's own weights the gap bound is the energy.
                let at_answer = super::gap_lower_bound(&lin, &p, &pv, &u, &w, closed, beta);
                assert!(at_answer <= e + tol && at_answer >= e * (1.0 - 1e-6) - 1e-9, "trial {trial} case {case}: {at_answer} vs {e}");
                // From a neighbour's weights, and from any point of the box.
                let corner = DVector::from_fn(k, |i, _| if rnd() > 0.0 { 1.0 } else { 0.0 * i as f64 });
                let clamped = DVector::from_fn(k, |i, _| u[i].clamp(0.0, 1.0));
                for wt in [previous.as_ref().map(|x| x.1.clone()), Some(corner), Some(clamped.clone())].into_iter().flatten() {
                    let b = super::gap_lower_bound(&lin, &p, &pv, &u, &wt, closed, beta);
                    assert!(b <= e + tol, "trial {trial} case {case}: gap bound {b} > {e}");
                    gap_useful += usize::from(b > 0.5 * e);
                    let r = super::box_residual_lower_bound(&lin, &pv, &wt);
                    assert!(r <= position + tol, "trial {trial} case {case}: residual bound {r} > {position}");
                }
                // The region's own box fit, plain and accelerated, any length.
                let r = &pv - &lin.b0;
                let o = super::Outside { c: d.tr_mul(&r), rr: r.norm_squared(), pv: pv.clone(), u: u.clone() };
                for (iterations, accelerated) in [(0, false), (4, false), (8, true), (64, true)] {
                    let b = super::region_bound(&derived, &lin.lower, &lin.upper, &o, f64::INFINITY, iterations, accelerated);
                    assert!(b <= position + tol, "trial {trial} case {case}: region bound {b} > {position}");
                    // The same steps for several candidates at once.
                    let c2 = DMatrix::from_columns(&[o.c.clone(), o.c.clone()]);
                    let x = DMatrix::from_columns(&[clamped.clone(), clamped.clone()]);
                    let both = super::region_bounds_batch(&derived, &lin.lower, &lin.upper, &c2, &[o.rr, o.rr], x, iterations, accelerated);
                    assert!(
                        both.iter().all(|x| (x - b).abs() <= 1e-9 * (1.0 + b)),
                        "trial {trial} case {case}: batch {both:?} against {b}"
                    );
                    region_useful += usize::from(iterations == 64 && b > 0.5 * position);
                }
                cases += 1;
                previous = Some((pv, w));
            }
        }
        assert!(gap_useful > cases / 4, "gap bound useful on {gap_useful} of {} tries", 3 * cases);
        assert!(region_useful > cases / 4, "region bound useful on {region_useful} of {cases}");
    }

    /// A random fit of the shape of a region's view of F1: `m3` rows of
    /// the region's shape deltas (correlated, as real shapes are), `held`
    /// more rows of other regions in the Hessian, `k` shapes, the prior
    /// `alpha I` and an L1-like linear term, weights in [0, 1].
    fn random_fit(rnd: &mut impl FnMut() -> f64, m3: usize, held: usize, k: usize, alpha: f64) -> sketchface_core::LinearFit {
        use nalgebra::{DMatrix, DVector};
        let base = DMatrix::from_fn(m3 + held, 5, |_, _| rnd());
        let all = DMatrix::from_fn(m3 + held, k, |r, c| base[(r, c % 5)] + 0.2 * rnd());
        let d = all.rows(0, m3).into_owned();
        let h = all.transpose() * &all + DMatrix::identity(k, k) * alpha;
        let hinv = h.clone().try_inverse().unwrap();
        let prior = DVector::from_fn(k, |_, _| -0.1 * rnd().abs());
        sketchface_core::LinearFit {
            g: &hinv * d.transpose(),
            g0: &hinv * &prior,
            d: d.clone(),
            b0: DVector::from_fn(m3, |_, _| rnd()),
            h,
            lower: vec![0.0; k],
            upper: vec![1.0; k],
        }
    }

    #[test]
    fn wrapping_an_arc_length_is_rem_euclid_to_the_bit() {
        let mut seed = 11u64;
        let mut rnd = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..20_000 {
            let total = 0.001 + 100.0 * rnd();
            let u = (rnd() * 8.0 - 4.0) * total;
            for u in [u, total, 2.0 * total, -total, 0.0, -0.0, f64::from_bits(total.to_bits() - 1), -f64::MIN_POSITIVE] {
                assert_eq!(wrap(u, total).to_bits(), u.rem_euclid(total).to_bits(), "u {u}, total {total}");
            }
        }
    }

    #[test]
    fn the_streamed_bends_are_bend_at_to_the_bit() {
        let mut seed = 7u64;
        let mut rnd = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for m in 0..40 {
            for closed in [false, true] {
                let mut t: Vec<Vec3> = (0..m).map(|_| Vec3::new(rnd(), rnd(), rnd()) * 10.0).collect();
                let f: Vec<Vec3> = t.iter().map(|p| p + Vec3::new(rnd(), rnd(), rnd()) * 0.01).collect();
                if m > 3 {
                    // A repeated point: a zero-length segment.
                    t[2] = t[1];
                }
                let by_point: f64 = (0..m).map(|i| (bend_at(|k| t[k], m, closed, i) - bend_at(|k| f[k], m, closed, i)).abs()).sum();
                let streamed = bend_difference(m, &|k| t[k], &|k| f[k], closed);
                // (`+ 0.0`: an empty `sum` may be -0.0, which adds to a
                // position term as 0.0 does.)
                assert_eq!((by_point + 0.0).to_bits(), (streamed + 0.0).to_bits(), "m {m}, closed {closed}");
            }
        }
    }

    #[test]
    fn the_grid_finds_the_segment_a_binary_search_finds() {
        // Random increasing arc lengths, some segments of zero length; `u`
        // anywhere along them, at samples exactly, and at both ends.
        let mut values = sketchface_core::testing::PseudoRandom::new(0.0, 1.0, 3);
        let mut rnd = || values.next();
        for trial in 0..200 {
            let n = 2 + (rnd() * 300.0) as usize;
            let mut s = vec![0.0];
            for _ in 1..n {
                let step = if rnd() < 0.1 { 0.0 } else { rnd() * (1.0 + trial as f64) };
                s.push(s[s.len() - 1] + step);
            }
            let total = s[n - 1] + if trial % 2 == 0 { rnd() } else { 0.0 };
            let grid = super::sample_grid(&s, total);
            let mut us: Vec<f64> = (0..50).map(|_| rnd() * total).collect();
            us.extend(s.iter().copied());
            us.extend([0.0, total]);
            for u in us {
                let k = super::segment_at(&s, &grid, total, u);
                // The last sample at or before u.
                assert!(s[k] <= u && (k + 1 == n || s[k + 1] > u), "trial {trial}: u {u} gave {k}");
            }
        }
    }

    #[test]
    fn a_fitted_neighbour_bounds_the_exact_position_term_both_ways() {
        // Random fits the shape of F1's (shapes at correlated deltas, an
        // L1-like linear prior term, weights in [0, 1]) and random pairs of
        // targets, near and far: the exact bounded position terms obey
        // `neighbour_root_bounds`, and `||du||_H <= ||dp||` (the cheap
        // bound the search tries first).
        use nalgebra::DVector;
        let mut values = sketchface_core::testing::PseudoRandom::new(-1.0, 1.0, 99);
        let mut rnd = || values.next();
        let (m3, k) = (30, 20);
        let mut checked = 0;
        for trial in 0..20 {
            let alpha = 1e-3 * (1.0 + trial as f64);
            let lin = random_fit(&mut rnd, m3, 0, k, alpha);
            let h = lin.h.clone();
            let exact = |pv: &DVector<f64>| {
                let u = &lin.g * pv + &lin.g0;
                let (_, f) = super::bounded_fit(&lin, &u, &u, None).unwrap();
                ((pv - f).norm(), u)
            };
            for pair in 0..30 {
                let p0 = DVector::from_fn(m3, |_, _| 3.0 * rnd());
                let size = [0.01, 0.1, 1.0, 5.0][pair % 4];
                let p1 = &p0 + DVector::from_fn(m3, |_, _| size * rnd());
                let ((r0, u0), (r1, u1)) = (exact(&p0), exact(&p1));
                let dp = (&p1 - &p0).norm();
                let du = &u1 - &u0;
                let du_h = du.dot(&(&h * &du)).sqrt();
                assert!(du_h <= dp * (1.0 + 1e-9), "||du||_H {du_h} > ||dp|| {dp}");
                let (lo, hi) = super::neighbour_root_bounds(r0, dp, du_h);
                assert!(r1 >= lo - 1e-9 && r1 <= hi + 1e-9, "trial {trial} pair {pair}: {r1} outside [{lo}, {hi}]");
                checked += usize::from(lo > 0.0);
            }
        }
        // The bound is not vacuous: it is above zero on many pairs.
        assert!(checked > 100, "{checked}");
    }

    #[test]
    fn settling_takes_the_nearest_stroke_point_within_each_landmarks_share() {
        // An open stroke along x, samples one pixel apart.
        let stroke: Vec<Vec2> = (0..11).map(|k| Vec2::new(k as f64, 0.0)).collect();
        let u = [1.0, 5.0, 9.0];
        let seen = [Vec2::new(2.3, 1.0), Vec2::new(5.5, -1.0), Vec2::new(9.9, 2.0)];
        let (at, px) = settle(&stroke, false, &u, &seen, false);
        for (p, x) in px.iter().zip([2.3, 5.5, 9.9]) {
            assert!((p - Vec2::new(x, 0.0)).norm() < 1e-12, "{p:?} for {x}");
        }
        assert!((at[0] - 2.3).abs() < 1e-12 && (at[2] - 9.9).abs() < 1e-12);
        // A landmark seen past its share stops half-way to its neighbour,
        // so the order stays.
        let (at, _) = settle(&stroke, false, &u, &[Vec2::new(7.0, 0.5), Vec2::new(5.0, 0.0), Vec2::new(9.0, 0.0)], false);
        assert!((at[0] - 3.0).abs() < 1e-12, "{at:?}");
        // The end landmarks may slide to the stroke's ends, never past.
        let (at, _) = settle(&stroke, false, &u, &[Vec2::new(-4.0, 0.0), Vec2::new(5.0, 0.0), Vec2::new(14.0, 0.0)], false);
        assert_eq!((at[0], at[2]), (0.0, 10.0));
        // A chain running against the stroke's direction.
        let (at, _) = settle(&stroke, false, &[9.0, 5.0, 1.0], &[Vec2::new(7.5, 1.0), Vec2::new(5.0, 0.0), Vec2::new(0.2, 0.0)], false);
        assert_eq!(at[0], 7.5);
        assert!((at[2] - 0.2).abs() < 1e-12);
    }

    #[test]
    fn bunched_landmarks_slide_apart_to_their_least_gap() {
        // A straight stroke 0..10 px (11 samples); F1 sees the last two
        // landmarks past its end, so settling bunches them at the end.
        let stroke: Vec<Vec2> = (0..=10).map(|x| Vec2::new(f64::from(x), 0.0)).collect();
        let u = [0.0, 5.0, 8.0, 9.0, 10.0];
        let seen = [0.0, 5.0, 9.5, 11.0, 12.0].map(|x| Vec2::new(x, 0.0));
        let (plain, _) = settle(&stroke, false, &u, &seen, false);
        assert_eq!(plain, vec![0.0, 5.0, 8.5, 9.5, 10.0]);
        // Shares: F1's gaps 5, 4.5, 1.5, 1 scaled to the 10 px covered,
        // times 0.7: the last gap must be at least 0.7 * 10 / 12, so the
        // fourth landmark slides back from 9.5 to 10 - 7/12, alone (the
        // least-squares projection moves nothing else).
        let (at, px) = settle_spaced(&stroke, false, &u, &seen, false, 0.7);
        let want = [0.0, 5.0, 8.5, 10.0 - 7.0 / 12.0, 10.0];
        for (a, w) in at.iter().zip(want) {
            assert!((a - w).abs() < 1e-9, "{at:?}");
        }
        for (p, a) in px.iter().zip(&at) {
            assert!((p - Vec2::new(*a, 0.0)).norm() < 1e-9);
        }
        // Nothing bunched at a smaller share: settle's answer, unchanged.
        assert_eq!(settle_spaced(&stroke, false, &u, &seen, false, 0.3).0, plain);
        // Pinned ends stay at the stroke's ends.
        let (at, _) = settle_spaced(&stroke, false, &u, &seen, true, 0.7);
        assert_eq!((at[0], at[4]), (0.0, 10.0));
    }

    #[test]
    fn a_loop_drawn_smaller_than_its_chain_keeps_every_gap_and_the_order() {
        // A circle of 64 samples, radius 10 px; the chain (12 landmarks)
        // is seen on a circle twice as large, six of them bunched by the
        // search into a tenth of the loop.
        let circle = |count: usize, radius: f64| -> Vec<Vec2> {
            (0..count)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / count as f64;
                    Vec2::new(radius * a.cos(), radius * a.sin())
                })
                .collect()
        };
        let (n, m) = (64, 12);
        let (stroke, seen) = (circle(n, 10.0), circle(m, 20.0));
        let u: Vec<f64> =
            (0..m).map(|k| if k < 6 { 58.0 + k as f64 } else { 64.0 * k as f64 / m as f64 }).map(|x: f64| x.rem_euclid(64.0)).collect();
        let min_gap = 0.7;
        let (at, px) = settle_spaced(&stroke, true, &u, &seen, false, min_gap);
        // Each gap along the loop, in the chain's direction (rising here).
        let length: f64 = (0..n).map(|k| (stroke[(k + 1) % n] - stroke[k]).norm()).sum();
        let step = length / n as f64;
        let share = min_gap * length / m as f64;
        let mut total = 0.0;
        for k in 0..m {
            let gap = (at[(k + 1) % m] - at[k]).rem_euclid(n as f64) * step;
            assert!(gap >= share * (1.0 - 1e-6), "gap {k}: {gap} < {share}: {at:?}");
            total += gap;
        }
        // The gaps go once round the loop: the order is kept.
        assert!((total - length).abs() < 1e-6, "{total} against {length}");
        for (p, a) in px.iter().zip(&at) {
            assert!((p - point_at_index(&stroke, true, *a)).norm() < 1e-9);
            assert!((p.norm() - 10.0).abs() < 0.1, "off the stroke: {p:?}");
        }
        // Without the bound the same landmarks stay bunched.
        let (plain, _) = settle(&stroke, true, &u, &seen, false);
        let bunched = (0..5).map(|k| (plain[k + 1] - plain[k]).rem_euclid(n as f64) * step).fold(f64::INFINITY, f64::min);
        assert!(bunched < share, "{plain:?}");
    }

    #[test]
    fn settling_on_a_loop_wraps_across_its_start() {
        // A square loop of 8 samples; landmarks at 7, 2 and 4 (the first
        // landmark's share, 5.5..8.5, crosses sample 0).
        let stroke = [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (2.0, 1.0), (2.0, 2.0), (1.0, 2.0), (0.0, 2.0), (0.0, 1.0)]
            .map(|(x, y)| Vec2::new(x, y))
            .to_vec();
        let u = [7.0, 2.0, 4.0];
        // The first landmark is seen just past the loop's start.
        let (at, px) = settle(&stroke, true, &u, &[Vec2::new(0.3, -0.2), Vec2::new(1.0, 0.0), Vec2::new(2.0, 2.0)], false);
        assert!((px[0] - Vec2::new(0.3, 0.0)).norm() < 1e-12, "{px:?}");
        assert!((at[0] - 0.3).abs() < 1e-12, "{at:?}");
        assert!(at.iter().all(|&a| (0.0..8.0).contains(&a)));
        assert_eq!((at[1], at[2]), (1.0, 4.0));
        // Seen past the share's end, it stops there (half-way to 2).
        let (at, _) = settle(&stroke, true, &u, &[Vec2::new(1.5, -0.2), Vec2::new(2.0, 0.0), Vec2::new(2.0, 2.0)], false);
        assert!((at[0] - 0.5).abs() < 1e-12, "{at:?}");
    }
}
