//! One physics step of a rigid body: the Runge–Kutta–Munthe-Kaas method of order 4 (RKMK4) on
//! SO(3) × ℝ⁹, with the wrench held constant over the step (zero-order hold).
//!
//! # Why this method
//! The attitude must stay on SO(3) by construction (docs/model.md §5). RKMK writes each stage's
//! attitude as R₀ exp(û) and integrates u in the Lie algebra, where the equation is a plain ODE:
//! `u̇ = dexp⁻¹_{−u}(Ω) = Ω + ½ u × Ω + 1/12 u × (u × Ω) + O(‖u‖⁴)`
//! (from R = R₀ exp(û) and Ṙ = R Ω̂). Over one step u = O(dt), so the dropped terms are O(dt⁴) in
//! u̇ and O(dt⁵) in u: keeping the ½ and 1/12 terms (the Bernoulli numbers up to B₂; B₃ = 0) is
//! what order 4 needs. The new attitude R₀ exp(û) is a product of rotations, so no
//! re-orthonormalisation is ever done. On ℝ⁹ (x, v, Ω) the method is the classical RK4.
//!
//! # Why it is cheap
//! Ω̇ does not depend on R, and v̇ depends on R only through b3 = R e3, so the three intermediate
//! stages need only R₀ exp(û) e3, a vector (Rodrigues on one vector, no matrix product). The one
//! full [`so3_exp`] and 3×3 product happen once per step, for the result.

use nalgebra::Vector3;
use swarm_common::geometry::so3_exp;
use swarm_common::state::{RigidBodyState, Wrench};

use crate::air::drag::Drag;
use crate::physics::dynamics::{angular_acceleration, linear_acceleration, BodyParams};

/// Advances `state` by `dt` [s] under `wrench` (thrust [N], body moment [N·m]) held constant
/// over the step. Fourth-order accurate; R stays on SO(3) to rounding. Allocation-free.
pub fn step(state: &RigidBodyState, wrench: &Wrench, body: &BodyParams, dt: f64) -> RigidBodyState {
    let f = wrench.thrust;
    stepped(state, wrench, body, dt, |b3, _| linear_acceleration(b3, f, body))
}

/// [`step`] through air moving at `air` [m/s] (held over the step): the drag of each stage's
/// velocity relative to the air is added to v̇, with the body axes of the step's start (they
/// turn by well under a degree in one step).
pub fn step_in_air(
    state: &RigidBodyState,
    wrench: &Wrench,
    body: &BodyParams,
    dt: f64,
    drag: &Drag,
    air: &Vector3<f64>,
) -> RigidBodyState {
    let f = wrench.thrust;
    let r = state.r;
    let per_mass = 1.0 / body.mass;
    stepped(state, wrench, body, dt, |b3, v| linear_acceleration(b3, f, body) + drag.force(&r, v, air) * per_mass)
}

/// One RKMK4 step with v̇ = `accel(b3, v)` at each stage.
#[inline]
fn stepped(
    state: &RigidBodyState,
    wrench: &Wrench,
    body: &BodyParams,
    dt: f64,
    accel: impl Fn(&Vector3<f64>, &Vector3<f64>) -> Vector3<f64>,
) -> RigidBodyState {
    let RigidBodyState { x, v, r, omega } = *state;
    let m = &wrench.moment;
    let half = 0.5 * dt;
    let e3 = Vector3::z();
    let b3_at = |u: &Vector3<f64>| r * exp_times(u, &e3);

    // Stage 1 (u = 0).
    let kx1 = v;
    let kv1 = accel(&r.column(2).into_owned(), &v);
    let kw1 = angular_acceleration(&omega, m, body);
    let ku1 = omega;

    // Stage 2.
    let u2 = ku1 * half;
    let w2 = omega + kw1 * half;
    let kx2 = v + kv1 * half;
    let kv2 = accel(&b3_at(&u2), &kx2);
    let kw2 = angular_acceleration(&w2, m, body);
    let ku2 = dexp_inv(&u2, &w2);

    // Stage 3.
    let u3 = ku2 * half;
    let w3 = omega + kw2 * half;
    let kx3 = v + kv2 * half;
    let kv3 = accel(&b3_at(&u3), &kx3);
    let kw3 = angular_acceleration(&w3, m, body);
    let ku3 = dexp_inv(&u3, &w3);

    // Stage 4.
    let u4 = ku3 * dt;
    let w4 = omega + kw3 * dt;
    let kx4 = v + kv3 * dt;
    let kv4 = accel(&b3_at(&u4), &kx4);
    let kw4 = angular_acceleration(&w4, m, body);
    let ku4 = dexp_inv(&u4, &w4);

    let sixth = dt / 6.0;
    let combine =
        |k1: Vector3<f64>, k2: Vector3<f64>, k3: Vector3<f64>, k4: Vector3<f64>| (k1 + (k2 + k3) * 2.0 + k4) * sixth;
    RigidBodyState {
        x: x + combine(kx1, kx2, kx3, kx4),
        v: v + combine(kv1, kv2, kv3, kv4),
        r: r * so3_exp(&combine(ku1, ku2, ku3, ku4)),
        omega: omega + combine(kw1, kw2, kw3, kw4),
    }
}

/// u̇ for R = R₀ exp(û) moving with body rate `omega`: dexp⁻¹_{−u}(Ω) truncated after the
/// 1/12 term; the first term left out is O(‖u‖⁴ ‖Ω‖), beyond what order 4 needs (see the module doc).
#[inline]
fn dexp_inv(u: &Vector3<f64>, omega: &Vector3<f64>) -> Vector3<f64> {
    let u_cross_omega = u.cross(omega);
    omega + u_cross_omega * 0.5 + u.cross(&u_cross_omega) * (1.0 / 12.0)
}

/// exp(û) w by Rodrigues' formula, without forming the matrix.
#[inline]
fn exp_times(u: &Vector3<f64>, w: &Vector3<f64>) -> Vector3<f64> {
    let theta2 = u.norm_squared();
    // sin θ/θ and (1 − cos θ)/θ². A physics step turns the body by well under 0.1 rad, where the
    // series to θ⁸ is exact to 3e-18 and avoids two transcendental calls.
    let (a, b) = if theta2 < 0.01 {
        let t2 = theta2;
        (
            1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0))),
            0.5 * (1.0 - t2 / 12.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0 * (1.0 - t2 / 90.0)))),
        )
    } else {
        let theta = theta2.sqrt();
        (theta.sin() / theta, (1.0 - theta.cos()) / theta2)
    };
    let uw = u.cross(w);
    w + uw * a + u.cross(&uw) * b
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;
    use swarm_common::geometry::orthogonality_error;
    use swarm_common::params::VehicleParams;
    use swarm_common::GRAVITY;

    fn body() -> BodyParams {
        BodyParams::new(&VehicleParams::default())
    }

    fn run(
        state: RigidBodyState,
        body: &BodyParams,
        dt: f64,
        steps: usize,
        wrench: impl Fn(f64) -> Wrench,
    ) -> RigidBodyState {
        (0..steps).fold(state, |s, i| step(&s, &wrench(i as f64 * dt), body, dt))
    }

    /// The largest difference between two states over all components (m, m/s, –, rad/s).
    fn distance(a: &RigidBodyState, b: &RigidBodyState) -> f64 {
        [(a.x - b.x).amax(), (a.v - b.v).amax(), (a.r - b.r).amax(), (a.omega - b.omega).amax()]
            .into_iter()
            .fold(0.0, f64::max)
    }

    fn tumbling() -> RigidBodyState {
        RigidBodyState {
            x: Vector3::new(1.0, 2.0, 3.0),
            v: Vector3::new(0.5, -0.2, 0.1),
            r: so3_exp(&Vector3::new(0.3, -0.2, 0.9)),
            omega: Vector3::new(1.5, -2.0, 3.0),
        }
    }

    #[test]
    fn exp_times_agrees_with_the_matrix_exponential_on_both_branches() {
        let w = Vector3::new(0.3, -0.7, 0.2);
        for u in [
            Vector3::new(1e-9, 0.0, 0.0),
            Vector3::new(0.05, -0.06, 0.04),
            Vector3::new(0.06, 0.07, 0.04),
            Vector3::new(1.0, 2.0, -0.5),
        ] {
            let diff = (exp_times(&u, &w) - so3_exp(&u) * w).norm();
            assert!(diff < 1e-15, "u = {u}: {diff:e}");
        }
    }

    #[test]
    fn free_fall_is_exact() {
        // Quartic-exact RK4 integrates the parabola to rounding.
        let b = body();
        let start =
            RigidBodyState { v: Vector3::new(1.0, 0.0, 2.0), ..RigidBodyState::at_rest(Vector3::new(0.0, 0.0, 10.0)) };
        let t = 1.0;
        let end = run(start, &b, 1e-3, 1000, |_| Wrench::ZERO);
        let expected = start.x + start.v * t - Vector3::z() * (0.5 * GRAVITY * t * t);
        assert!((end.x - expected).norm() < 1e-12, "{:e}", (end.x - expected).norm());
        assert_eq!(end.r, Matrix3::identity());
    }

    #[test]
    fn steady_spin_about_a_principal_axis_is_the_exact_rotation() {
        let b = body();
        let rate = 2.0;
        let start = RigidBodyState { omega: Vector3::new(0.0, 0.0, rate), ..RigidBodyState::at_rest(Vector3::zeros()) };
        let end = run(start, &b, 1e-3, 1000, |_| Wrench::ZERO);
        let expected = so3_exp(&Vector3::new(0.0, 0.0, rate));
        assert!((end.r - expected).norm() < 1e-12, "{:e}", (end.r - expected).norm());
    }

    #[test]
    fn torque_free_tumbling_conserves_energy_and_angular_momentum() {
        let b = body();
        let start = tumbling();
        let end = run(start, &b, 1e-3, 10_000, |_| Wrench::ZERO);
        let energy_drift = (b.rotational_energy(&end) - b.rotational_energy(&start)).abs();
        let momentum_drift = (b.angular_momentum(&end) - b.angular_momentum(&start)).norm();
        eprintln!(
            "10 s torque-free tumble at dt = 1 ms: energy drift {energy_drift:e} J, momentum drift {momentum_drift:e}"
        );
        assert!(energy_drift < 1e-12);
        assert!(momentum_drift < 1e-12);
    }

    #[test]
    fn attitude_stays_on_so3_over_a_million_steps() {
        let b = body();
        let moment = |t: f64| Vector3::new(0.02 * (0.5 * t).sin(), 0.015 * (0.3 * t).cos(), 0.01 * (0.2 * t).sin());
        let end = run(tumbling(), &b, 1e-3, 1_000_000, |t| Wrench { thrust: 30.0, moment: moment(t) });
        let err = orthogonality_error(&end.r);
        eprintln!("after 10^6 steps: ‖RᵀR − I‖ = {err:e}, ‖Ω‖ = {:.3} rad/s", end.omega.norm());
        assert!(end.omega.norm() > 1.0, "the body is still tumbling");
        assert!(err < 1e-12);
        assert!((end.r.determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn observed_order_is_four() {
        let b = body();
        let wrench = Wrench { thrust: 50.0, moment: Vector3::new(0.02, -0.01, 0.005) };
        let t = 2.0;
        let solve = |dt: f64| run(tumbling(), &b, dt, (t / dt).round() as usize, |_| wrench);
        let reference = solve(0.02 / 64.0);
        let coarse = distance(&solve(0.02), &reference);
        let fine = distance(&solve(0.01), &reference);
        let order = (coarse / fine).log2();
        eprintln!("error at dt = 20 ms: {coarse:e}, at 10 ms: {fine:e}, observed order {order:.3}");
        assert!((3.5..4.5).contains(&order), "order {order}");
    }

    #[test]
    fn ten_second_manoeuvre_is_within_a_nanometre_at_one_millisecond() {
        // Thrust and moments vary smoothly and are sampled once per 1 ms control sample; the
        // reference holds the very same samples over 16 sub-steps, so only integrator error
        // differs between the two runs.
        let b = body();
        let hold = 1e-3;
        let samples = 10_000;
        let input = |k: usize| {
            let t = k as f64 * hold;
            Wrench {
                thrust: b.mass * GRAVITY * (1.0 + 0.3 * (1.3 * t).sin()),
                moment: Vector3::new(0.03 * (2.0 * t).sin(), -0.025 * (1.7 * t).cos(), 0.01 * (0.9 * t + 0.3).sin()),
            }
        };
        let integrate = |substeps: usize| {
            let dt = hold / substeps as f64;
            (0..samples).fold(tumbling(), |s, k| {
                let w = input(k);
                (0..substeps).fold(s, |s, _| step(&s, &w, &b, dt))
            })
        };
        let coarse = integrate(1);
        let reference = integrate(16);
        let half = integrate(2);
        let err = (coarse.x - reference.x).norm();
        let err_half = (half.x - reference.x).norm();
        eprintln!(
            "10 s manoeuvre, travelled {:.2} m, ‖Ω‖ ends at {:.2} rad/s: position error {err:e} m at dt = 1 ms, \
             {err_half:e} m at 0.5 ms (ratio {:.1})",
            (reference.x - tumbling().x).norm(),
            reference.omega.norm(),
            err / err_half
        );
        assert!((reference.x - tumbling().x).norm() > 1.0, "the manoeuvre moves the body");
        assert!(err <= 1e-9);
    }
}
