//! Partial strokes: a stroke over part of a feature (only the upper lip,
//! only the outer half of a brow) constrains the part of the chain it
//! covers; the rest follows F1, or stays where it is seen.

use sketchface_core::{Error, Fit, FitSetup, FitTargets, LandmarkSet, Result, ScreenPlane, Vec2, Vec3};
use sketchface_geometry::box_qp::solve_box_qp;

use crate::stages::Caches;
use crate::{Job, RegionJob};

/// The part of `region`'s chain its (partial) stroke covers, as seen on the
/// neutral face: the chain between the landmarks whose place along the
/// feature (on a loop, the angle about its centre; on an open chain, the
/// place along its end-to-end direction) is nearest the stroke's ends, on a
/// loop the way round that passes the stroke's middle. Places, not
/// positions: a mouth drawn open still has its corners at the sides. Returns that
/// part as an open chain (in the stroke's direction, from the landmark
/// nearest its start), the landmarks left out, and a note for the report.
///
/// # Errors
/// [`Error::Invalid`] naming the region when the stroke has fewer than two
/// points or both its ends are nearest the same landmark.
pub fn covered(caches: &mut Caches, job: &Job, fit: &dyn Fit, region: &RegionJob) -> Result<(LandmarkSet, Vec<u32>, String)> {
    let (camera, neutral) = (&job.camera, &job.rig.neutral.positions);
    let ctx = || format!("region `{}`", region.name);
    let chain = &region.chain;
    let m = chain.vertices.len();
    let stroke = &region.stroke.points;
    if stroke.len() < 2 || m < 2 {
        return Err(Error::invalid(ctx(), "a partial stroke needs at least two points", "draw along the part of the feature you mean"));
    }
    let px: Vec<Vec2> = chain.vertices.iter().map(|&v| camera.project(&neutral[v as usize]).0).collect();
    // Where along the feature a point of the stroke is, robust to the
    // feature moving and opening: on a loop, its angle about the loop's
    // centre; on an open chain, its place along the chain's end-to-end
    // direction.
    let centre = px.iter().fold(Vec2::zeros(), |a, p| a + p) / m as f64;
    let axis = (px[m - 1] - px[0]).try_normalize(0.0).unwrap_or_else(Vec2::x);
    let place = |q: &Vec2| if chain.closed { (q.y - centre.y).atan2(q.x - centre.x) } else { (q - px[0]).dot(&axis) };
    let apart = |x: f64, y: f64| {
        if chain.closed {
            let d = (x - y).rem_euclid(std::f64::consts::TAU);
            d.min(std::f64::consts::TAU - d)
        } else {
            (x - y).abs()
        }
    };
    let places: Vec<f64> = px.iter().map(place).collect();
    let nearest = |q: &Vec2| {
        let t = place(q);
        (0..m).min_by(|&i, &j| apart(places[i], t).total_cmp(&apart(places[j], t))).unwrap_or(0)
    };
    let (a, b) = (nearest(&stroke[0]), nearest(&stroke[stroke.len() - 1]));
    if a == b {
        return Err(Error::invalid(
            ctx(),
            format!("both ends of the partial stroke are nearest landmark {a} (vertex {})", chain.vertices[a]),
            "draw over a longer stretch of the feature, or drop `partial` if the stroke is the whole feature",
        ));
    }
    let way_round = |step: isize| walk(a, b, step, m);
    // On a loop, the way round that passes the stroke's middle.
    let middle = {
        let dense = sketchface_core::sketch::resample(stroke, false, 3);
        nearest(&dense[1])
    };
    let step: isize = if !chain.closed {
        if b > a { 1 } else { -1 }
    } else if way_round(1).contains(&middle) {
        1
    } else {
        -1
    };
    // The guess is by place on the neutral face; a feature drawn open or
    // moved shifts it by a few landmarks. Settle the ends where F1 fits
    // the stroke best.
    let (a, b) = best_extent(caches, job, fit, region, (a, b), step)?;
    let way = walk(a, b, step, m);
    let vertices: Vec<u32> = way.iter().map(|&i| chain.vertices[i]).collect();
    let rest: Vec<u32> = chain.vertices.iter().copied().filter(|v| !vertices.contains(v)).collect();
    let note = format!(
        "partial stroke: it covers {} of the chain's {m} landmarks (entries {a} to {b}, vertices {} to {})",
        vertices.len(),
        chain.vertices[a],
        chain.vertices[b]
    );
    Ok((LandmarkSet { vertices, closed: false, corners: Vec::new() }, rest, note))
}

/// Chain entries from `a` to `b`, stepping `step` (1 or -1) round a chain
/// of `m` entries.
fn walk(a: usize, b: usize, step: isize, m: usize) -> Vec<usize> {
    let mut out = vec![a];
    let mut i = a as isize;
    while out[out.len() - 1] != b {
        i = (i + step).rem_euclid(m as isize);
        out.push(i as usize);
    }
    out
}

/// The ends `(a, b)` of the covered part, within a few landmarks of the
/// guess `(a0, b0)` (walking `step` from `a` to `b`): the part whose F1 fit,
/// with its ends at the stroke's ends and the landmarks between spread by
/// the chain's own spacing, leaves the lowest eq. 2 energy per landmark.
/// F1 is the job's (its fit, prior, bounds) over this region alone, seen
/// on the image plane; a part that takes in landmarks of another stretch of
/// the feature (the lower lip's for an upper-lip stroke) cannot be fitted
/// and scores worse. A fit without an affine form keeps the guess.
fn best_extent(
    caches: &mut Caches,
    job: &Job,
    fit: &dyn Fit,
    region: &RegionJob,
    (a0, b0): (usize, usize),
    step: isize,
) -> Result<(usize, usize)> {
    let rig = &job.rig;
    let chain = &region.chain;
    let m = chain.vertices.len();
    let p0 = &rig.neutral.positions;
    let depth = chain.vertices.iter().map(|&v| job.camera.project(&p0[v as usize]).1).sum::<f64>() / m as f64;
    let plane = ScreenPlane::new(&job.camera, depth);
    let maps: Vec<_> = chain.vertices.iter().map(|&v| plane.linearised(&p0[v as usize])).collect();
    let setup = FitSetup { rig, landmarks: &chain.vertices, targets: FitTargets::Maps(&maps), params: &job.f1_params };
    let Some(lin) = caches.fit(fit, &setup)?.linear() else { return Ok((a0, b0)) };
    let beta = job.strategy_params.get_number(&job.strategy, &sketchface_correspond::BETA)? * rig.length_scale().powi(2);
    let base: Vec<Vec3> = (0..m).map(|k| Vec3::new(lin.b0[3 * k], lin.b0[3 * k + 1], lin.b0[3 * k + 2])).collect();
    let stroke: Vec<Vec3> = region.stroke.points.iter().map(|q| plane.point(q)).collect();
    let (arc, total) = sketchface_core::sketch::arc_lengths(&stroke, false);
    let at = |u: f64| -> Vec3 {
        let k = arc.partition_point(|&x| x <= u).clamp(1, stroke.len() - 1);
        let (s0, s1) = (arc[k - 1], arc[k]);
        let t = if s1 > s0 { ((u - s0) / (s1 - s0)).clamp(0.0, 1.0) } else { 0.0 };
        stroke[k - 1] + (stroke[k] - stroke[k - 1]) * t
    };
    let radius = (m / 8).max(3) as isize;
    let wrap = |i: isize| -> Option<usize> {
        if chain.closed { Some(i.rem_euclid(m as isize) as usize) } else { (0..m as isize).contains(&i).then_some(i as usize) }
    };
    // A stroke that ends near one of the chain's corners (the mouth's)
    // ends at it: a lip is drawn from corner to corner, and next to a
    // corner the other lip's landmarks are as close as its own.
    let corners: Vec<usize> = chain.corners.iter().filter_map(|c| chain.vertices.iter().position(|v| v == c)).collect();
    let apart = |i: usize, j: usize| {
        let d = (i as isize - j as isize).unsigned_abs();
        if chain.closed { d.min(m - d) } else { d }
    };
    let choices = |guess: usize| -> Vec<usize> {
        if let Some(&c) = corners.iter().filter(|&&c| apart(c, guess) as isize <= radius).min_by_key(|&&c| apart(c, guess)) {
            return vec![c];
        }
        (-radius..=radius).filter_map(|d| wrap(guess as isize + d)).collect()
    };
    let (from_a, from_b) = (choices(a0), choices(b0));
    let mut best = (f64::INFINITY, a0, b0);
    for &a in &from_a {
        for &b in &from_b {
            // The walk from a to b.
            let len = ((b as isize - a as isize) * step).rem_euclid(m as isize) as usize + 1;
            if a == b || len < 2 || (!chain.closed && (b as isize - a as isize).signum() != step.signum()) {
                continue;
            }
            let way = walk(a, b, step, m);
            // Targets: ends at the stroke's ends, the rest by the chain's spacing.
            let mut cum = vec![0.0];
            for w in way.windows(2) {
                cum.push(cum[cum.len() - 1] + (base[w[1]] - base[w[0]]).norm());
            }
            let span = cum[cum.len() - 1].max(1e-300);
            let targets: Vec<Vec3> = cum.iter().map(|c| at(c / span * total)).collect();
            let (h, g) = lin.restricted(&way, &targets);
            let Some(chol) = h.clone().cholesky() else { continue };
            let mut w = chol.solve(&g);
            if (0..w.len()).any(|i| w[i] < lin.lower[i] || w[i] > lin.upper[i]) {
                match solve_box_qp(&h, &g, &lin.lower, &lin.upper, &w) {
                    Some(s) => w = s.w,
                    None => continue,
                }
            }
            let fitted: Vec<Vec3> = way.iter().map(|&k| base[k] + lin.d.rows(3 * k, 3) * &w).collect();
            let e = sketchface_correspond::energy(&targets, &fitted, false, beta) / len as f64;
            if e < best.0 {
                best = (e, a, b);
            }
        }
    }
    Ok((best.1, best.2))
}

/// The regions as the method sees them (partial ones cut to what their
/// strokes cover) and the landmarks held where they are seen (what partial
/// strokes leave, when the rest stays).
pub fn effective_regions(caches: &mut Caches, job: &Job, fit: &dyn Fit) -> Result<(Vec<RegionJob>, Vec<u32>)> {
    let mut regions = Vec::with_capacity(job.regions.len());
    let mut still = Vec::new();
    for r in &job.regions {
        if !r.partial {
            regions.push(r.clone());
            continue;
        }
        let (chain, rest, note) = covered(caches, job, fit, r)?;
        let mut e = r.clone();
        e.chain = chain;
        e.stroke.closed = false;
        let what = if job.rest_stays { "stay where they are seen" } else { "follow F1" };
        e.notes.push(format!("{note}; the other {} {what}", rest.len()));
        if job.rest_stays {
            still.extend(rest);
        }
        regions.push(e);
    }
    Ok((regions, still))
}
