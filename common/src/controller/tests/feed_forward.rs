//! The analytic Ωc and Ω̇c against central differences of Rc along a simulated flight.
//!
//! Rc is a function of the state and the set-point, so its time derivative along a flight is
//! what the analytic formulas claim to compute only if the flight obeys the model they assume:
//! the acceleration and jerk they predict from (f, R, Ω) must be the real ones. Under the 100 Hz
//! zero-order hold they are not (the held thrust differs from the law's f(t) between ticks, and
//! Rc is then only piecewise smooth), so this flight applies the law continuously: the plant
//! evaluates the controller at every RK4 stage. The remaining differences are the O(h²)
//! truncation of the central differences and rounding, both far below the tolerance.

use crate::geometry::{hat, vee};
use crate::params::{ControllerGains, VehicleParams};
use crate::state::RigidBodyState;
use nalgebra::Vector3;

use super::super::plant::Plant;
use super::super::Controller;
use super::lee_helix;

#[test]
fn analytic_feed_forward_matches_finite_differences_of_rc_along_the_helix() {
    let vehicle = VehicleParams::default();
    let controller = Controller::new(&vehicle, &ControllerGains::lee2010(vehicle.mass));
    let dt = 1e-4;
    let lag = 10;
    let h = lag as f64 * dt;
    let steps = 31_000;
    let mut plant = Plant::new(&vehicle, RigidBodyState::at_rest(Vector3::zeros()));
    let mut states = Vec::with_capacity(steps + 1);
    for k in 0..steps {
        states.push(plant.state);
        let t = k as f64 * dt;
        // The plant calls the law once per RK4 stage, in order; the stages sit at t, t + dt/2,
        // t + dt/2 and t + dt, and the set-point is taken at each stage's own time.
        let mut stage = 0;
        plant.step(dt, |s| {
            let ts = t + [0.0, 0.5, 0.5, 1.0][stage] * dt;
            stage += 1;
            controller.update(s, &lee_helix(ts)).wrench
        });
    }
    states.push(plant.state);

    let rc_at = |k: usize| controller.update(&states[k], &lee_helix(k as f64 * dt));
    let (mut worst_rate, mut worst_accel) = (0.0f64, 0.0f64);
    for k in (2_000..=30_000).step_by(2_000) {
        let (minus, mid, plus) = (rc_at(k - lag).rc, rc_at(k), rc_at(k + lag).rc);
        let rc = mid.rc;
        let rate = vee(&(rc.transpose() * (plus - minus) / (2.0 * h)));
        let w = hat(&rate);
        let accel = vee(&(rc.transpose() * (plus - 2.0 * rc + minus) / (h * h) - w * w));
        let rate_err = (rate - mid.omega_c).norm() / mid.omega_c.norm();
        let accel_err = (accel - mid.omega_c_dot).norm() / mid.omega_c_dot.norm();
        worst_rate = worst_rate.max(rate_err);
        worst_accel = worst_accel.max(accel_err);
    }
    eprintln!(
        "Ωc vs central differences of Rc (h = {h} s, dt = {dt} s): worst relative error {worst_rate:.2e}; \
         Ω̇c: {worst_accel:.2e}"
    );
    assert!(worst_rate < 1e-4);
    assert!(worst_accel < 1e-4);
}

/// Along a trajectory with Ωc ≠ 0 the feed-forward is not trivially zero, and switching it off
/// zeroes exactly Ωc and Ω̇c while Rc stays the same.
#[test]
fn feed_forward_off_zeroes_only_the_feed_forward() {
    let vehicle = VehicleParams::default();
    let on = Controller::new(&vehicle, &ControllerGains::lee2010(vehicle.mass));
    let off = on.clone().with_feed_forward(super::super::FeedForward::Off);
    let state = RigidBodyState { omega: Vector3::new(0.3, -0.2, 1.0), ..RigidBodyState::at_rest(Vector3::zeros()) };
    let sp = lee_helix(0.3);
    let (a, b) = (on.update(&state, &sp), off.update(&state, &sp));
    assert!(a.omega_c.norm() > 0.5 && a.omega_c_dot.norm() > 0.5);
    assert_eq!((b.omega_c, b.omega_c_dot), (Vector3::zeros(), Vector3::zeros()));
    assert_eq!((a.rc, a.e_r, a.wrench.thrust), (b.rc, b.e_r, b.wrench.thrust));
    assert!((a.wrench.moment - b.wrench.moment).norm() > 0.1);
}
