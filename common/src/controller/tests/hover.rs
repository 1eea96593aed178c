//! At the hover set-point the controller commands the weight and nothing else (docs/model.md §6:
//! F_d = m g e3, b3c = R e3 = e3, Rc = R = I). That the real vehicle then stays put is checked on
//! the world's plant, in `world/tests/controller.rs`.

use crate::params::{ControllerGains, VehicleParams};
use crate::state::RigidBodyState;
use crate::GRAVITY;
use nalgebra::Vector3;

use super::super::{Controller, Setpoint};

#[test]
fn hover_commands_the_weight() {
    let vehicle = VehicleParams::default();
    let controller = Controller::new(&vehicle, &ControllerGains::default());
    let x_d = Vector3::new(2.5, 3.5, 1.5);
    let out = controller.update(&RigidBodyState::at_rest(x_d), &Setpoint::hold(x_d, Vector3::x()));
    assert!((out.wrench.thrust - vehicle.mass * GRAVITY).abs() < 1e-12, "f = {}", out.wrench.thrust);
    assert!(out.wrench.moment.norm() < 1e-12, "M = {}", out.wrench.moment);
    assert!(out.psi.abs() < 1e-12 && out.omega_c.norm() < 1e-12 && out.omega_c_dot.norm() < 1e-12);
}
