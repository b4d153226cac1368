//! After the search: each landmark settled where it meets its stroke
//! ([`settle`], [`settle_spaced`]), bunched ones spread apart.

use sketchface_core::{LiftedStroke, Vec3};

use crate::layout::Layout;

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
pub(crate) fn point_at_index(stroke: &[sketchface_core::Vec2], closed: bool, t: f64) -> sketchface_core::Vec2 {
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
pub(crate) fn spread_apart(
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
