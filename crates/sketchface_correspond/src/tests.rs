use sketchface_core::Vec2;

use sketchface_core::Vec3;

use crate::bounds::{
    Outside, bounded_fit, box_residual_lower_bound, gap_lower_bound, neighbour_root_bounds, region_bound, region_bounds_batch,
    region_derived,
};
use crate::energy::{bend_at, bend_difference, energy};
use crate::layout::{sample_grid, segment_at, wrap};
use crate::settle::{point_at_index, settle, settle_spaced};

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
        let derived = region_derived(&lin.d).unwrap();
        let closed = trial % 2 == 0;
        let beta = if trial % 4 < 2 { 0.0 } else { 0.5 };
        let points = |pv: &DVector<f64>| -> Vec<Vec3> { (0..m).map(|i| Vec3::new(pv[3 * i], pv[3 * i + 1], pv[3 * i + 2])).collect() };
        let exact = |pv: &DVector<f64>| {
            let u = &lin.g * pv + &lin.g0;
            let (s, f) = bounded_fit(&lin, &u, &u, None).unwrap();
            (energy(&points(pv), &points(&f), closed, beta), (pv - &f).norm_squared(), u, s.w)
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
            let at_answer = gap_lower_bound(&lin, &p, &pv, &u, &w, closed, beta);
            assert!(at_answer <= e + tol && at_answer >= e * (1.0 - 1e-6) - 1e-9, "trial {trial} case {case}: {at_answer} vs {e}");
            // From a neighbour's weights, and from any point of the box.
            let corner = DVector::from_fn(k, |i, _| if rnd() > 0.0 { 1.0 } else { 0.0 * i as f64 });
            let clamped = DVector::from_fn(k, |i, _| u[i].clamp(0.0, 1.0));
            for wt in [previous.as_ref().map(|x| x.1.clone()), Some(corner), Some(clamped.clone())].into_iter().flatten() {
                let b = gap_lower_bound(&lin, &p, &pv, &u, &wt, closed, beta);
                assert!(b <= e + tol, "trial {trial} case {case}: gap bound {b} > {e}");
                gap_useful += usize::from(b > 0.5 * e);
                let r = box_residual_lower_bound(&lin, &pv, &wt);
                assert!(r <= position + tol, "trial {trial} case {case}: residual bound {r} > {position}");
            }
            // The region's own box fit, plain and accelerated, any length.
            let r = &pv - &lin.b0;
            let o = Outside { c: d.tr_mul(&r), rr: r.norm_squared(), pv: pv.clone(), u: u.clone() };
            for (iterations, accelerated) in [(0, false), (4, false), (8, true), (64, true)] {
                let b = region_bound(&derived, &lin.lower, &lin.upper, &o, f64::INFINITY, iterations, accelerated);
                assert!(b <= position + tol, "trial {trial} case {case}: region bound {b} > {position}");
                // The same steps for several candidates at once.
                let c2 = DMatrix::from_columns(&[o.c.clone(), o.c.clone()]);
                let x = DMatrix::from_columns(&[clamped.clone(), clamped.clone()]);
                let both = region_bounds_batch(&derived, &lin.lower, &lin.upper, &c2, &[o.rr, o.rr], x, iterations, accelerated);
                assert!(both.iter().all(|x| (x - b).abs() <= 1e-9 * (1.0 + b)), "trial {trial} case {case}: batch {both:?} against {b}");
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
        let grid = sample_grid(&s, total);
        let mut us: Vec<f64> = (0..50).map(|_| rnd() * total).collect();
        us.extend(s.iter().copied());
        us.extend([0.0, total]);
        for u in us {
            let k = segment_at(&s, &grid, total, u);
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
            let (_, f) = bounded_fit(&lin, &u, &u, None).unwrap();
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
            let (lo, hi) = neighbour_root_bounds(r0, dp, du_h);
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
