//! The rigid-body model of docs/model.md §2 (the paper's eq. 1, written z up):
//!
//! ```text
//!     ẋ = v
//!     v̇ = −g e3 + (f/m) R e3
//!     Ṙ = R Ω̂
//!     Ω̇ = J⁻¹ (M − Ω × JΩ)
//! ```
//!
//! Only the two accelerations need code; ẋ = v and Ṙ = R Ω̂ are used by the integrator as they
//! stand (Ω is the body velocity on SO(3)). The functions take the thrust axis b3 = R e3 rather
//! than R, because the integrator's intermediate stages only ever know that column.

use nalgebra::{Matrix3, Vector3};
use swarm_common::params::VehicleParams;
use swarm_common::state::{RigidBodyState, Wrench};
use swarm_common::GRAVITY;

/// Mass and inertia of one vehicle. The body axes b1, b2, b3 are principal axes (the vehicle
/// parameters give J as three principal moments), so J and J⁻¹ are diagonal and stored as their
/// diagonals: Euler's equations then cost a few products, and nothing is inverted in the hot loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyParams {
    /// Mass m [kg], > 0.
    pub mass: f64,
    /// Principal moments of inertia, J = diag(inertia) [kg·m²], each > 0.
    pub inertia: Vector3<f64>,
    /// Diagonal of J⁻¹ [1/(kg·m²)].
    pub inertia_inv: Vector3<f64>,
}

impl BodyParams {
    /// The body of `vehicle`. Needs `mass > 0` and each principal inertia > 0 (the scenario
    /// validation guarantees both).
    pub fn new(vehicle: &VehicleParams) -> Self {
        let inertia = Vector3::from(vehicle.inertia);
        Self { mass: vehicle.mass, inertia, inertia_inv: inertia.map(|j| 1.0 / j) }
    }

    /// The inertia matrix J [kg·m²].
    pub fn inertia_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&self.inertia)
    }

    /// Rotational kinetic energy ½ Ωᵀ J Ω [J] of `state`: conserved when the moment is zero.
    pub fn rotational_energy(&self, state: &RigidBodyState) -> f64 {
        0.5 * state.omega.dot(&self.inertia.component_mul(&state.omega))
    }

    /// Angular momentum R J Ω [kg·m²/s] in the world frame: conserved when the moment is zero.
    pub fn angular_momentum(&self, state: &RigidBodyState) -> Vector3<f64> {
        state.r * self.inertia.component_mul(&state.omega)
    }
}

/// v̇ = −g e3 + (f/m) b3 [m/s²]: gravity plus the collective thrust `thrust` [N] along the body's
/// thrust axis `b3` = R e3 (a unit vector in the world frame).
#[inline]
pub fn linear_acceleration(b3: &Vector3<f64>, thrust: f64, body: &BodyParams) -> Vector3<f64> {
    let mut a = b3 * (thrust / body.mass);
    a.z -= GRAVITY;
    a
}

/// Ω̇ = J⁻¹ (M − Ω × JΩ) [rad/s²]: Euler's equations for body rate `omega` [rad/s] under body
/// moment `moment` [N·m].
#[inline]
pub fn angular_acceleration(omega: &Vector3<f64>, moment: &Vector3<f64>, body: &BodyParams) -> Vector3<f64> {
    (moment - omega.cross(&body.inertia.component_mul(omega))).component_mul(&body.inertia_inv)
}

/// Both accelerations of `state` under `wrench`: (v̇ [m/s²], Ω̇ [rad/s²]).
pub fn accelerations(state: &RigidBodyState, wrench: &Wrench, body: &BodyParams) -> (Vector3<f64>, Vector3<f64>) {
    let b3 = state.r.column(2).into_owned();
    (linear_acceleration(&b3, wrench.thrust, body), angular_acceleration(&state.omega, &wrench.moment, body))
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_common::geometry::so3_exp;

    fn body() -> BodyParams {
        BodyParams::new(&VehicleParams::default())
    }

    #[test]
    fn inertia_is_the_vehicles_and_its_inverse_is_the_inverse() {
        let b = body();
        assert_eq!(b.inertia_matrix(), VehicleParams::default().inertia_matrix());
        assert!((b.inertia_matrix() * Matrix3::from_diagonal(&b.inertia_inv) - Matrix3::identity()).norm() < 1e-15);
    }

    #[test]
    fn level_hover_thrust_balances_gravity() {
        let b = body();
        let state = RigidBodyState::at_rest(Vector3::new(1.0, 2.0, 3.0));
        let (a, alpha) = accelerations(&state, &Wrench { thrust: b.mass * GRAVITY, moment: Vector3::zeros() }, &b);
        assert!(a.norm() < 1e-14, "{a}");
        assert_eq!(alpha, Vector3::zeros());
    }

    #[test]
    fn thrust_acts_along_the_tilted_body_axis() {
        let b = body();
        // Rolled +30° about b1: b3 tilts towards −e2, so the thrust pushes the body along −y.
        let r = so3_exp(&Vector3::new(std::f64::consts::FRAC_PI_6, 0.0, 0.0));
        let state = RigidBodyState { r, ..RigidBodyState::at_rest(Vector3::zeros()) };
        let f = 2.0 * b.mass * GRAVITY;
        let (a, _) = accelerations(&state, &Wrench { thrust: f, moment: Vector3::zeros() }, &b);
        assert!((a.y + 2.0 * GRAVITY * 0.5).abs() < 1e-12, "{a}");
        assert!((a.z - (2.0 * GRAVITY * 3f64.sqrt() / 2.0 - GRAVITY)).abs() < 1e-12, "{a}");
    }

    #[test]
    fn torque_free_rates_keep_energy_and_momentum_magnitude() {
        // With M = 0, d/dt(½ΩᵀJΩ) = Ωᵀ J Ω̇ and d/dt(½‖JΩ‖²) = (JΩ)ᵀ J Ω̇ both vanish.
        let b = body();
        let omega = Vector3::new(1.3, -0.4, 2.2);
        let alpha = angular_acceleration(&omega, &Vector3::zeros(), &b);
        assert!(alpha.norm() > 1e-2, "the asymmetric body does precess: {alpha}");
        let j = b.inertia_matrix();
        assert!(omega.dot(&(j * alpha)).abs() < 1e-15);
        assert!((j * omega).dot(&(j * alpha)).abs() < 1e-15);
    }

    #[test]
    fn a_moment_about_a_principal_axis_spins_it_up_at_m_over_j() {
        let b = body();
        let alpha = angular_acceleration(&Vector3::zeros(), &Vector3::new(0.0, 0.0, 0.5), &b);
        assert!((alpha - Vector3::new(0.0, 0.0, 0.5 / 0.1377)).norm() < 1e-12);
    }
}
