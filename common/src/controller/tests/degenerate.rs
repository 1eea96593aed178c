//! Inputs where a formula of docs/model.md §6 divides by zero, non-finite inputs, and random
//! inputs: the controller stays finite and never panics.

use crate::geometry::{orthogonality_error, so3_exp};
use crate::params::{ControllerGains, VehicleParams};
use crate::state::{RigidBodyState, Wrench};
use crate::GRAVITY;
use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;

use super::super::{ControlOutput, Controller, Setpoint};

fn controller() -> Controller {
    Controller::new(&VehicleParams::default(), &ControllerGains::default())
}

fn all_finite(out: &ControlOutput) -> bool {
    let vectors = [out.e_x, out.e_v, out.e_r, out.e_omega, out.omega_c, out.omega_c_dot];
    out.wrench.is_finite()
        && out.psi.is_finite()
        && out.rc.iter().all(|c| c.is_finite())
        && vectors.iter().all(|v| v.iter().all(|c| c.is_finite()))
}

fn is_rotation(m: &Matrix3<f64>) -> bool {
    orthogonality_error(m) < 1e-12 && (m.determinant() - 1.0).abs() < 1e-12
}

#[test]
fn free_fall_set_point_keeps_the_attitude_and_cuts_the_thrust() {
    let tilted = so3_exp(&Vector3::new(0.3, -0.2, 0.5));
    let state =
        RigidBodyState { r: tilted, omega: Vector3::new(0.1, 0.2, -0.3), ..RigidBodyState::at_rest(Vector3::zeros()) };
    let sp = Setpoint { a: -GRAVITY * Vector3::z(), ..Setpoint::hold(Vector3::zeros(), Vector3::x()) };
    let out = controller().update(&state, &sp);
    assert!(all_finite(&out));
    assert!(out.wrench.thrust.abs() < 1e-12);
    assert!((out.rc.column(2) - tilted.column(2)).norm() < 1e-15, "b3c is the body axis");
    assert!(is_rotation(&out.rc));
}

#[test]
fn heading_along_the_thrust_axis_falls_back_to_the_nose() {
    let sp = Setpoint::hold(Vector3::zeros(), Vector3::z());
    let out = controller().update(&RigidBodyState::at_rest(Vector3::zeros()), &sp);
    assert!(all_finite(&out));
    assert!((out.rc - Matrix3::identity()).norm() < 1e-15, "Rc = I: no yaw is asked for");
    assert!(out.wrench.moment.norm() < 1e-12);
}

#[test]
fn heading_and_nose_along_the_thrust_axis_fall_back_to_a_world_axis() {
    // F_d = m g e1: thrust axis e1, heading e1, level body whose nose is e1.
    let sp = Setpoint { a: Vector3::new(GRAVITY, 0.0, -GRAVITY), ..Setpoint::hold(Vector3::zeros(), Vector3::x()) };
    let out = controller().update(&RigidBodyState::at_rest(Vector3::zeros()), &sp);
    assert!(all_finite(&out));
    assert!(is_rotation(&out.rc));
    assert!((out.rc.column(2) - Vector3::x()).norm() < 1e-15);
}

#[test]
fn non_finite_input_gives_zero_wrench_and_nan_diagnostics() {
    let sp = Setpoint::hold(Vector3::zeros(), Vector3::x());
    let mut state = RigidBodyState::at_rest(Vector3::zeros());
    state.omega.y = f64::NAN;
    let out = controller().update(&state, &sp);
    assert_eq!(out.wrench, Wrench::ZERO);
    assert!(out.psi.is_nan() && out.e_x.x.is_nan());
    let bad_sp = Setpoint { snap: Vector3::new(0.0, f64::INFINITY, 0.0), ..sp };
    assert_eq!(controller().update(&RigidBodyState::at_rest(Vector3::zeros()), &bad_sp).wrench, Wrench::ZERO);
}

#[test]
fn overflowing_finite_input_gives_zero_wrench() {
    let state = RigidBodyState { v: Vector3::new(1e300, -1e300, 1e300), ..RigidBodyState::at_rest(Vector3::zeros()) };
    let out = controller().update(&state, &Setpoint::hold(Vector3::zeros(), Vector3::x()));
    assert_eq!(out.wrench, Wrench::ZERO);
}

fn vector(scale: f64) -> impl Strategy<Value = Vector3<f64>> {
    prop::array::uniform3(-scale..scale).prop_map(Vector3::from)
}

/// Mostly small components, so that the near-degenerate corners (F_d ≈ 0, b1d ∥ b3c, b1d ≈ 0)
/// are hit as well as ordinary flight.
fn vector_with_zeros(scale: f64) -> impl Strategy<Value = Vector3<f64>> {
    prop_oneof![vector(scale), vector(1e-9), Just(Vector3::zeros()), Just(Vector3::z()), Just(-Vector3::z())]
}

fn state() -> impl Strategy<Value = RigidBodyState> {
    (vector(100.0), vector(20.0), vector(4.0), vector_with_zeros(20.0))
        .prop_map(|(x, v, rotation, omega)| RigidBodyState { x, v, r: so3_exp(&rotation), omega })
}

fn setpoint() -> impl Strategy<Value = Setpoint> {
    let gravity = Just(-GRAVITY * Vector3::z());
    (
        (vector(100.0), vector(20.0), prop_oneof![vector(50.0), gravity]),
        (vector_with_zeros(100.0), vector_with_zeros(500.0)),
        (vector_with_zeros(1.0), vector_with_zeros(10.0), vector_with_zeros(100.0)),
    )
        .prop_map(|((x, v, a), (jerk, snap), (b1d, b1d_dot, b1d_ddot))| Setpoint {
            x,
            v,
            a,
            jerk,
            snap,
            b1d,
            b1d_dot,
            b1d_ddot,
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn output_is_finite_and_rc_a_rotation(state in state(), sp in setpoint()) {
        let out = controller().update(&state, &sp);
        prop_assert!(all_finite(&out), "{out:?}");
        prop_assert!(is_rotation(&out.rc));
    }

    #[test]
    fn set_point_on_the_state_is_exact_free_fall(state in state(), b1d in vector_with_zeros(1.0)) {
        let sp = Setpoint { a: -GRAVITY * Vector3::z(), v: state.v, ..Setpoint::hold(state.x, b1d) };
        let out = controller().update(&state, &sp);
        prop_assert!(all_finite(&out));
        prop_assert!(out.wrench.thrust.abs() < 1e-9);
    }

    #[test]
    fn any_finite_input_gives_a_finite_wrench(
        rows in prop::array::uniform3(vector(1e3)),
        (x, v, omega) in (vector(1e150), vector(1e150), vector(1e150)),
        sp in setpoint(),
    ) {
        let r = Matrix3::from_rows(&rows.map(|row| row.transpose()));
        let out = controller().update(&RigidBodyState { x, v, r, omega }, &sp);
        prop_assert!(out.wrench.is_finite());
    }
}
