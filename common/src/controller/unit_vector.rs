//! A unit vector u = q/‖q‖ and its first two time derivatives, given those of q.
//!
//! The commanded axes b3c = F_d/‖F_d‖ and b2c = A₂/‖A₂‖ are both of this form; their
//! derivatives are what turns Ṙc and R̈c (hence Ωc and Ω̇c) into closed-form expressions.

use nalgebra::Vector3;

/// u, u̇, ü for u = q/‖q‖.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct UnitVector {
    pub u: Vector3<f64>,
    pub u_dot: Vector3<f64>,
    pub u_ddot: Vector3<f64>,
}

impl UnitVector {
    /// Differentiates q/‖q‖ twice. The caller guarantees ‖q‖ > 0; the terms scale as
    /// 1/‖q‖ and 1/‖q‖², which is why callers switch to a fallback before ‖q‖ gets tiny.
    ///
    /// With n = ‖q‖: u̇ = q̇/n − q (q·q̇)/n³ and
    /// ü = q̈/n − 2 q̇ (q·q̇)/n³ − q (q̇·q̇ + q·q̈)/n³ + 3 q (q·q̇)²/n⁵.
    pub fn of(q: &Vector3<f64>, q_dot: &Vector3<f64>, q_ddot: &Vector3<f64>) -> Self {
        let n = q.norm();
        let inv_n = 1.0 / n;
        let u = q * inv_n;
        // Rates of change relative to n, which keeps every term O(1) in q's scale.
        let s = u.dot(q_dot) * inv_n;
        let u_dot = q_dot * inv_n - u * s;
        let c = (q_dot.norm_squared() + q.dot(q_ddot)) * inv_n * inv_n;
        let u_ddot = q_ddot * inv_n - q_dot * (2.0 * s * inv_n) - u * c + u * (3.0 * s * s);
        Self { u, u_dot, u_ddot }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// q(t) = (1 + t, 2 sin t, t² − 3): a curve that stays away from the origin.
    fn q_at(t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        (
            Vector3::new(1.0 + t, 2.0 * t.sin(), t * t - 3.0),
            Vector3::new(1.0, 2.0 * t.cos(), 2.0 * t),
            Vector3::new(0.0, -2.0 * t.sin(), 2.0),
        )
    }

    #[test]
    fn derivatives_match_central_differences() {
        let h = 1e-4;
        for t in [-1.3, 0.0, 0.4, 2.1] {
            let (q, qd, qdd) = q_at(t);
            let w = UnitVector::of(&q, &qd, &qdd);
            let plus = UnitVector::of(&q_at(t + h).0, &q_at(t + h).1, &q_at(t + h).2);
            let minus = UnitVector::of(&q_at(t - h).0, &q_at(t - h).1, &q_at(t - h).2);
            assert!((w.u.norm() - 1.0).abs() < 1e-15);
            let fd_dot = (plus.u - minus.u) / (2.0 * h);
            let fd_ddot = (plus.u - 2.0 * w.u + minus.u) / (h * h);
            assert!((fd_dot - w.u_dot).norm() < 1e-7 * w.u_dot.norm().max(1.0), "u̇ at t = {t}");
            assert!((fd_ddot - w.u_ddot).norm() < 1e-5 * w.u_ddot.norm().max(1.0), "ü at t = {t}");
        }
    }

    #[test]
    fn derivatives_are_scale_invariant() {
        let (q, qd, qdd) = q_at(0.7);
        let a = UnitVector::of(&q, &qd, &qdd);
        let b = UnitVector::of(&(q * 1e3), &(qd * 1e3), &(qdd * 1e3));
        assert!((a.u - b.u).norm() < 1e-15);
        assert!((a.u_dot - b.u_dot).norm() < 1e-14);
        assert!((a.u_ddot - b.u_ddot).norm() < 1e-13);
    }
}
