//! Geometry on SO(3): the hat map `x̂ y = x × y`, its inverse `vee`, and the
//! exponential map used by the Lie-group integrator.

use nalgebra::{Matrix3, Vector3};

/// The hat map: `hat(x) * y == x.cross(&y)` for all `y`.
pub fn hat(x: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -x.z, x.y, x.z, 0.0, -x.x, -x.y, x.x, 0.0)
}

/// The vee map, inverse of [`hat`] on skew-symmetric matrices. For a matrix that is not
/// exactly skew it returns the vee of its skew part's off-diagonal entries as Lee 2010 uses it.
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(m[(2, 1)], m[(0, 2)], m[(1, 0)])
}

/// The exponential map so(3) → SO(3) (Rodrigues' formula), accurate for small angles too.
pub fn so3_exp(w: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = w.norm_squared();
    let theta = theta2.sqrt();
    // sin(θ)/θ and (1 − cos θ)/θ², with Taylor series near zero so that no cancellation
    // spoils the rounding-level orthogonality the integrator relies on.
    let (a, b) = if theta < 1e-4 {
        (1.0 - theta2 / 6.0 + theta2 * theta2 / 120.0, 0.5 - theta2 / 24.0 + theta2 * theta2 / 720.0)
    } else {
        (theta.sin() / theta, (1.0 - theta.cos()) / theta2)
    };
    let k = hat(w);
    Matrix3::identity() + k * a + k * k * b
}

/// ‖RᵀR − I‖ (Frobenius): how far `r` is from being a rotation.
pub fn orthogonality_error(r: &Matrix3<f64>) -> f64 {
    (r.transpose() * r - Matrix3::identity()).norm()
}

/// The attitude error function Ψ = ½ tr(I − Rcᵀ R) of Lee 2010 (0 when aligned, 2 at 180°).
pub fn attitude_error(rc: &Matrix3<f64>, r: &Matrix3<f64>) -> f64 {
    0.5 * (Matrix3::identity() - rc.transpose() * r).trace()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hat_is_cross_product_and_vee_inverts_it() {
        let x = Vector3::new(0.3, -1.2, 2.5);
        let y = Vector3::new(-0.7, 0.1, 0.4);
        assert!((hat(&x) * y - x.cross(&y)).norm() < 1e-15);
        assert_eq!(vee(&hat(&x)), x);
    }

    #[test]
    fn exp_is_a_rotation_about_its_axis() {
        for w in [Vector3::new(0.0, 0.0, 1e-9), Vector3::new(0.2, -0.4, 1.1), Vector3::new(3.0, 0.0, 0.0)] {
            let r = so3_exp(&w);
            assert!(orthogonality_error(&r) < 1e-14);
            assert!((r.determinant() - 1.0).abs() < 1e-14);
            assert!((r * w - w).norm() < 1e-14, "the axis is fixed");
        }
        let r = so3_exp(&Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        assert!((r * Vector3::x() - Vector3::y()).norm() < 1e-15);
    }

    #[test]
    fn attitude_error_is_zero_when_aligned_and_two_when_opposite() {
        let r = so3_exp(&Vector3::new(0.1, 0.2, 0.3));
        assert!(attitude_error(&r, &r).abs() < 1e-15);
        let flip = so3_exp(&Vector3::new(std::f64::consts::PI, 0.0, 0.0));
        assert!((attitude_error(&Matrix3::identity(), &flip) - 2.0).abs() < 1e-12);
    }
}
