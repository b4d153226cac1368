//! Best-fitting rotations (Kabsch / polar decomposition), for ARAP's local
//! step and LSE's rotation refinement.

use nalgebra::Matrix3;
use sketchface_core::Vec3;

/// The rotation `R` minimising `sum_k w_k || d_k - R r_k ||^2` for rest
/// edge vectors `r_k` and deformed ones `d_k`, from the covariance
/// `S = sum_k w_k r_k d_k^T` (a proper rotation: the reflection case is
/// fixed by flipping the smallest singular direction).
pub fn fit_rotation(covariance: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = covariance.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else { return Matrix3::identity() };
    let mut r = v_t.transpose() * u.transpose();
    if r.determinant() < 0.0 {
        // Flip the column of V belonging to the smallest singular value.
        let mut smallest = 0;
        for k in 1..3 {
            if svd.singular_values[k] < svd.singular_values[smallest] {
                smallest = k;
            }
        }
        let mut v = v_t.transpose();
        for row in 0..3 {
            v[(row, smallest)] = -v[(row, smallest)];
        }
        r = v * u.transpose();
    }
    r
}

/// Accumulates `w r d^T` into a covariance.
pub fn accumulate(cov: &mut Matrix3<f64>, w: f64, rest: &Vec3, deformed: &Vec3) {
    *cov += rest * deformed.transpose() * w;
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn recovers_a_rotation_and_never_returns_a_reflection() {
        let r = Rotation3::from_euler_angles(0.3, -1.1, 2.0).into_inner();
        let rest = [Vec3::x(), Vec3::y(), Vec3::new(0.3, 0.2, 1.0), Vec3::new(-1.0, 0.5, 0.1)];
        let mut cov = Matrix3::zeros();
        for e in &rest {
            accumulate(&mut cov, 1.0, e, &(r * e));
        }
        assert!((fit_rotation(&cov) - r).amax() < 1e-12);
        // A mirrored configuration still gives a proper rotation.
        let mut cov = Matrix3::zeros();
        for e in &rest {
            accumulate(&mut cov, 1.0, e, &Vec3::new(-e.x, e.y, e.z));
        }
        assert!((fit_rotation(&cov).determinant() - 1.0).abs() < 1e-12);
    }
}
