//! The search space: [`Layout`] (a region's anchors, the arcs between
//! them, the stroke's arc lengths) and the [`Candidate`] placements.

use sketchface_core::{CorrespondenceProblem, Error, LandmarkSet, Result, Vec3};

use crate::settings::Spacing;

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
pub(crate) struct Arc {
    pub(crate) from: usize,
    pub(crate) members: Vec<usize>,
    pub(crate) fractions: Vec<f64>,
}

/// Everything fixed for one region: the arcs and the stroke's arc lengths.
#[derive(Clone, Debug)]
pub struct Layout {
    pub(crate) m: usize,
    pub(crate) closed: bool,
    pub(crate) kind: Kind,
    pub(crate) arcs: Vec<Arc>,
    pub(crate) stroke: Vec<Vec3>,
    pub(crate) s: Vec<f64>,
    /// Per cell of [`GRID_CELLS_PER_SAMPLE`] cells a sample along
    /// `0..total`, the last sample at or before the cell's start: where
    /// [`Layout::point_at`] starts its scan (in place of a binary search,
    /// a third of a candidate's scoring on ICT's mouth).
    pub(crate) grid: Vec<u32>,
    pub(crate) total: f64,
    /// Whether the stroke is used as closed.
    pub(crate) stroke_closed: bool,
    /// An open chain's ends go to the stroke's ends (a partial stroke).
    pub(crate) ends_pinned: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    Open,
    Corners(usize, usize),
    Shift,
}

pub(crate) fn chain_fractions(chain: &[Vec3], idx: &[usize], spacing: Spacing) -> Vec<f64> {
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
    pub(crate) fn place_stacked(&self, c: Candidate, u: &mut [f64], out: &mut [f64]) {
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
pub(crate) fn wrap(u: f64, total: f64) -> f64 {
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
pub(crate) const GRID_CELLS_PER_SAMPLE: usize = 4;

/// [`Layout`]'s lookup grid of arc lengths `s` (increasing from 0) over
/// `0..=total`: cell `c` starts at `c * total / (cells - 1)` and holds the
/// last sample at or before that (0 before the first).
pub(crate) fn sample_grid(s: &[f64], total: f64) -> Vec<u32> {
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
pub(crate) fn segment_at(s: &[f64], grid: &[u32], total: f64, u: f64) -> usize {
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
