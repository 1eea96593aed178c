//! The feed-forward switch. That the analytic Ωc and Ω̇c are the derivatives of Rc along a
//! flight is checked against central differences on the world's plant, in
//! `world/tests/controller.rs`.

use crate::params::{ControllerGains, VehicleParams};
use crate::state::RigidBodyState;
use nalgebra::Vector3;

use super::super::{Controller, FeedForward};
use super::lee_helix;

/// Along a trajectory with Ωc ≠ 0 the feed-forward is not trivially zero, and switching it off
/// zeroes exactly Ωc and Ω̇c while Rc stays the same.
#[test]
fn feed_forward_off_zeroes_only_the_feed_forward() {
    let vehicle = VehicleParams::default();
    let on = Controller::new(&vehicle, &ControllerGains::lee2010(vehicle.mass));
    let off = on.clone().with_feed_forward(FeedForward::Off);
    let state = RigidBodyState { omega: Vector3::new(0.3, -0.2, 1.0), ..RigidBodyState::at_rest(Vector3::zeros()) };
    let sp = lee_helix(0.3);
    let (a, b) = (on.update(&state, &sp), off.update(&state, &sp));
    assert!(a.omega_c.norm() > 0.5 && a.omega_c_dot.norm() > 0.5);
    assert_eq!((b.omega_c, b.omega_c_dot), (Vector3::zeros(), Vector3::zeros()));
    assert_eq!((a.rc, a.e_r, a.wrench.thrust), (b.rc, b.e_r, b.wrench.thrust));
    assert!((a.wrench.moment - b.wrench.moment).norm() > 0.1);
}
