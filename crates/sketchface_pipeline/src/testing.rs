//! Checks shared by this crate's tests and the end-to-end tests.

use sketchface_core::Vec3;

use crate::JobResult;

/// Panics unless `b` is `a`'s job scaled by `factor` and moved by
/// `translation`: the same correspondence (targets), weights within 1e-6,
/// positions within 1e-6 of the face's size (`size`, in `a`'s units).
#[allow(clippy::missing_panics_doc)]
pub fn assert_same_up_to_scale(a: &JobResult, b: &JobResult, factor: f64, translation: Vec3, size: f64) {
    let map = |p: &Vec3| p * factor + translation;
    // Lengths first: a result with fewer regions, targets, weights or
    // vertices must not pass by zipping the shorter.
    assert_eq!(a.regions.len(), b.regions.len(), "regions at scale {factor}");
    assert_eq!(a.weights.len(), b.weights.len(), "weights at scale {factor}");
    assert_eq!((a.f1_positions.len(), a.positions.len()), (b.f1_positions.len(), b.positions.len()), "vertices at scale {factor}");
    for (ra, rb) in a.regions.iter().zip(&b.regions) {
        assert_eq!(ra.name, rb.name, "regions in order at scale {factor}");
        assert_eq!(ra.targets.len(), rb.targets.len(), "{}: targets at scale {factor}", ra.name);
        assert_eq!(ra.candidates, rb.candidates, "{}: candidates scored", ra.name);
        for (ta, tb) in ra.targets.iter().zip(&rb.targets) {
            let d = (map(ta) - tb).norm() / (factor * size);
            assert!(d < 1e-6, "{}: target differs by {d} of the face at scale {factor}", ra.name);
        }
        let e = (ra.correspondence_energy - rb.correspondence_energy).abs() / ra.correspondence_energy.abs().max(1e-12);
        assert!(e < 1e-6, "{}: energy {} vs {}", ra.name, ra.correspondence_energy, rb.correspondence_energy);
        let px = (ra.result.landmark_sq_px - rb.result.landmark_sq_px).abs();
        assert!(px < 1e-6 * ra.result.landmark_sq_px.max(1.0), "{}: {:?} vs {:?}", ra.name, ra.result, rb.result);
    }
    let dw = a.weights.iter().zip(&b.weights).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(dw < 1e-6, "weights differ by {dw} at scale {factor}");
    for (which, pa, pb) in [("F1", &a.f1_positions, &b.f1_positions), ("final", &a.positions, &b.positions)] {
        let d = pa.iter().zip(pb).map(|(p, q)| (map(p) - q).norm()).fold(0.0, f64::max) / (factor * size);
        assert!(d < 1e-6, "{which} positions differ by {d} of the face at scale {factor}");
    }
}
