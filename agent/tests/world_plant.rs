//! The controller flown on the world's own plant (its mixer, dynamics and Lie-group
//! integrator, through `Fleet`), so that a sign or frame error in either crate shows here and
//! not only in the controller's private test plant.

use nalgebra::Vector3;
use swarm_agent::controller::{Controller, Setpoint};
use swarm_common::geometry::{attitude_error, so3_exp};
use swarm_common::params::{ControllerGains, VehicleParams};
use swarm_common::state::RigidBodyState;
use swarm_world::fleet::Fleet;

/// Flies `seconds` at 100 Hz control, 1 ms physics, zero-order hold; returns the states at
/// every tick.
fn fly(
    vehicle: &VehicleParams,
    gains: &ControllerGains,
    start: RigidBodyState,
    x_d: Vector3<f64>,
    seconds: f64,
) -> Vec<RigidBodyState> {
    let controller = Controller::new(vehicle, gains);
    let mut fleet = Fleet::new(vec![start], vehicle);
    let mut states = vec![start];
    for _ in 0..(seconds * 100.0) as usize {
        let out = controller.update(&fleet.states()[0], &Setpoint::hold(x_d, Vector3::x()));
        fleet.advance(&[out.wrench], 10, 0.001);
        states.push(fleet.states()[0]);
    }
    states
}

#[test]
fn a_one_metre_step_settles_in_about_five_seconds_on_the_world_plant() {
    let vehicle = VehicleParams::default();
    let start = Vector3::new(5.5, 5.5, 5.5);
    let x_d = start + Vector3::y();
    let states = fly(&vehicle, &ControllerGains::default(), RigidBodyState::at_rest(start), x_d, 8.0);
    let settle = states.iter().position(|s| (s.x - x_d).norm() < 0.05).expect("settles") as f64 * 0.01;
    let overshoot = states.iter().map(|s| s.x.y - x_d.y).fold(f64::MIN, f64::max);
    eprintln!("world plant: 1 m step settles at {settle:.2} s, overshoot {overshoot:.4} m");
    assert!((3.5..6.5).contains(&settle), "settled at {settle} s");
    assert!(overshoot < 1e-3, "overshoot {overshoot} m");
}

#[test]
fn lee_2010_case_ii_recovers_on_the_world_plant_with_reversible_unlimited_rotors() {
    let vehicle =
        VehicleParams { max_rotor_thrust: Some(f64::INFINITY), reversible_rotors: true, ..VehicleParams::default() };
    let gains = ControllerGains::lee2010(vehicle.mass);
    let r0 = so3_exp(&(Vector3::x() * 0.0314f64.atan2(-0.9995)));
    let start = RigidBodyState { r: r0, ..RigidBodyState::at_rest(Vector3::zeros()) };
    let states = fly(&vehicle, &gains, start, Vector3::zeros(), 10.0);
    let psi_ok =
        states.iter().position(|s| attitude_error(&nalgebra::Matrix3::identity(), &s.r) < 0.01).expect("Ψ falls")
            as f64
            * 0.01;
    let back = states.iter().rposition(|s| s.x.norm() >= 0.05).map_or(0.0, |i| (i + 1) as f64 * 0.01);
    eprintln!("world plant: Lee (ii) Ψ < 0.01 at {psi_ok:.2} s, within 5 cm for good from {back:.2} s");
    assert!(psi_ok < 5.0);
    assert!(back < 10.0);
}
