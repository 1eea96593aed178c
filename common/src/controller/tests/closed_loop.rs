//! Closed-loop flights at 1 kHz physics and a 100 Hz zero-order-hold controller: hover, 1 m
//! steps with the paper's gains, and Lee 2010's two published cases with his gains.

use crate::geometry::so3_exp;
use crate::params::{ControllerGains, SimParams, VehicleParams};
use crate::state::{RigidBodyState, Wrench};
use crate::GRAVITY;
use nalgebra::Vector3;

use super::super::plant::{fly, Plant, Sample};
use super::super::{Controller, FeedForward, Setpoint};
use super::{lee_helix, z_down_to_up};

/// The time from which `bad` never holds again (0 if it never held).
fn quiet_after(samples: &[Sample], bad: impl Fn(&Sample) -> bool) -> f64 {
    match samples.iter().rposition(bad) {
        Some(i) if i + 1 < samples.len() => samples[i + 1].t,
        Some(_) => f64::INFINITY,
        None => 0.0,
    }
}

#[test]
fn hover_commands_the_weight_and_stays_put() {
    let vehicle = VehicleParams::default();
    let controller = Controller::new(&vehicle, &ControllerGains::default());
    let x_d = Vector3::new(2.5, 3.5, 1.5);
    let start = RigidBodyState::at_rest(x_d);
    let sp = Setpoint::hold(x_d, Vector3::x());

    let out = controller.update(&start, &sp);
    assert!((out.wrench.thrust - vehicle.mass * GRAVITY).abs() < 1e-12, "f = {}", out.wrench.thrust);
    assert!(out.wrench.moment.norm() < 1e-12, "M = {}", out.wrench.moment);
    assert!(out.psi.abs() < 1e-12 && out.omega_c.norm() < 1e-12 && out.omega_c_dot.norm() < 1e-12);

    let mut plant = Plant::new(&vehicle, start);
    let samples = fly(&controller, &mut plant, |_| sp, 10.0);
    let drift = samples.iter().map(|s| (s.state.x - x_d).norm()).fold((plant.state.x - x_d).norm(), f64::max);
    eprintln!("hover: drift over 10 s {drift:.3e} m");
    assert!(drift < 1e-9);
}

struct StepResponse {
    /// When ‖x − x_d‖ stays below 0.05 m [s].
    settle: f64,
    /// Largest signed excursion past the target along the step axis [m] (negative: the
    /// vehicle never reached the target's side).
    overshoot: f64,
    /// When ‖Ω‖ stays below 0.01 rad/s [s].
    omega_quiet: f64,
    /// How long some rotor was saturated [s].
    saturated_for: f64,
}

/// A 1 m step along `axis` from rest at a cell centre, paper gains, 10 s.
fn step_response(axis: Vector3<f64>, rotor_limit: Option<f64>) -> StepResponse {
    let vehicle = VehicleParams::default();
    let controller = Controller::new(&vehicle, &ControllerGains::default());
    let start = Vector3::new(5.5, 5.5, 5.5);
    let x_d = start + axis;
    let mut plant = Plant::new(&vehicle, RigidBodyState::at_rest(start));
    if let Some(limit) = rotor_limit {
        plant = plant.with_rotor_limits(limit);
    }
    let samples = fly(&controller, &mut plant, |_| Setpoint::hold(x_d, Vector3::x()), 10.0);
    StepResponse {
        settle: quiet_after(&samples, |s| (s.state.x - x_d).norm() > 0.05),
        overshoot: samples.iter().map(|s| (s.state.x - x_d).dot(&axis)).fold(f64::NEG_INFINITY, f64::max),
        omega_quiet: quiet_after(&samples, |s| s.state.omega.norm() >= 0.01),
        saturated_for: samples.iter().filter(|s| s.saturated).count() as f64 * SimParams::default().dt,
    }
}

#[test]
fn one_metre_steps_settle_in_about_five_seconds_without_overshoot() {
    // A lateral step tilts the vehicle and brings it back, which takes a while; a vertical one
    // needs no rotation at all.
    for (name, axis, omega_quiet) in
        [("e1", Vector3::x(), 1.0..=2.0), ("e2", Vector3::y(), 1.0..=2.0), ("e3", Vector3::z(), 0.0..=0.0)]
    {
        let r = step_response(axis, None);
        eprintln!(
            "step along {name}: settles (0.05 m) at {:.3} s, max (x − x_d)·axis {:.2e} m, \
             ‖Ω‖ < 0.01 rad/s from {:.3} s",
            r.settle, r.overshoot, r.omega_quiet
        );
        assert!((3.5..=6.5).contains(&r.settle), "{name}: settles at {} s", r.settle);
        assert!(r.overshoot < 1e-3, "{name}: overshoot {} m", r.overshoot);
        assert!(omega_quiet.contains(&r.omega_quiet), "{name}: Ω quiet from {} s", r.omega_quiet);
        assert!(r.saturated_for == 0.0);
    }
}

/// The default limit (2.5 m g/4 per rotor) clips the first instants of a 1 m step, when the
/// attitude loop asks for a 30° tilt at once; the response barely changes.
#[test]
fn lateral_step_with_rotor_limits() {
    let free = step_response(Vector3::y(), None);
    let limited = step_response(Vector3::y(), Some(VehicleParams::default().rotor_limit()));
    eprintln!(
        "step along e2 with rotor limits: saturated for {:.3} s, settles at {:.3} s (unlimited {:.3} s), \
         max (x − x_d)·axis {:.2e} m, ‖Ω‖ quiet from {:.3} s",
        limited.saturated_for, limited.settle, free.settle, limited.overshoot, limited.omega_quiet
    );
    assert!(limited.saturated_for > 0.0 && limited.saturated_for < 0.5);
    assert!((limited.settle - free.settle).abs() < 0.1);
    assert!(limited.overshoot < 1e-3);
}

/// Max position error over t ∈ [5, 10] s on Lee 2010 case (i) with Lee's gains.
fn helix_error(feed_forward: FeedForward) -> f64 {
    let vehicle = VehicleParams::default();
    let controller = Controller::new(&vehicle, &ControllerGains::lee2010(vehicle.mass)).with_feed_forward(feed_forward);
    // x0 = v0 = Ω0 = 0 and R0 = I in z-down; D·0 = 0 and D I D = I in z-up.
    let mut plant = Plant::new(&vehicle, RigidBodyState::at_rest(Vector3::zeros()));
    let samples = fly(&controller, &mut plant, lee_helix, 10.0);
    assert!(samples.iter().all(|s| s.out.wrench.is_finite()));
    if feed_forward == FeedForward::Off {
        assert!(samples.iter().all(|s| s.out.omega_c == Vector3::zeros() && s.out.omega_c_dot == Vector3::zeros()));
    }
    samples.iter().filter(|s| s.t >= 5.0).map(|s| (s.state.x - lee_helix(s.t).x).norm()).fold(0.0, f64::max)
}

#[test]
fn lee2010_case_i_tracks_the_helix_and_needs_the_feed_forward() {
    let analytic = helix_error(FeedForward::Analytic);
    let off = helix_error(FeedForward::Off);
    eprintln!("Lee 2010 (i): max ‖e_x‖ over [5, 10] s: analytic feed-forward {analytic:.3e} m, off {off:.3e} m");
    assert!(analytic < 0.02);
    // With Lee's gains the attitude loop's slow pole (≈ 4 rad/s) is no faster than the position
    // loop (ω_n = 4 rad/s), and the feed-forward carries the derivatives of the position
    // feedback: without it the cascade loses that phase lead, a 0.1 m step limit-cycles at about
    // 5 cm and the helix diverges. "Clearly worse" is therefore a wide margin.
    assert!(off > 10.0 * analytic, "feed-forward off: {off} vs {analytic}");
}

struct Recovery {
    /// When Ψ stays below 0.01 [s].
    attitude: f64,
    /// When ‖x − x_d‖ stays below 0.05 m [s].
    position: f64,
    samples: Vec<Sample>,
}

/// Lee 2010 case (ii) with Lee's gains for 10 s: x_d = 0, b1d = e1, nearly upside down.
fn lee2010_case_ii(rotor_limit: Option<f64>) -> Recovery {
    let vehicle = VehicleParams::default();
    let controller = Controller::new(&vehicle, &ControllerGains::lee2010(vehicle.mass));
    // The published R0 = [[1,0,0],[0,−0.9995,−0.0314],[0,0.0314,−0.9995]] is a rotation about e1
    // rounded to four digits (its columns have norm 0.99999). We use the exact rotation about e1
    // by θ = atan2(0.0314, −0.9995) ≈ 178.2°, 7e-6 away from it entrywise. D R0 D = R0 because
    // D is itself a rotation about e1; the map is applied anyway to state what was done.
    let r_down = so3_exp(&(Vector3::x() * 0.0314f64.atan2(-0.9995)));
    let d = z_down_to_up();
    let start = RigidBodyState { r: d * r_down * d, ..RigidBodyState::at_rest(Vector3::zeros()) };
    let mut plant = Plant::new(&vehicle, start);
    if let Some(limit) = rotor_limit {
        plant = plant.with_rotor_limits(limit);
    }
    let sp = Setpoint::hold(Vector3::zeros(), d * Vector3::x());
    let samples = fly(&controller, &mut plant, |_| sp, 10.0);
    Recovery {
        attitude: quiet_after(&samples, |s| s.out.psi >= 0.01),
        position: quiet_after(&samples, |s| s.state.x.norm() > 0.05),
        samples,
    }
}

#[test]
fn lee2010_case_ii_recovers_from_upside_down_without_rotor_limits() {
    let r = lee2010_case_ii(None);
    let psi0 = r.samples[0].out.psi;
    let dip = r.samples.iter().map(|s| s.state.x.norm()).fold(0.0, f64::max);
    eprintln!(
        "Lee 2010 (ii), no rotor limits: Ψ(0) = {psi0:.4}, Ψ < 0.01 from {:.3} s, ‖e_x‖ < 0.05 m from {:.3} s, \
         largest ‖e_x‖ {dip:.3} m",
        r.attitude, r.position
    );
    assert!(psi0 > 1.99);
    assert!(r.attitude < 5.0);
    assert!(r.position < 10.0);
    assert!(r.samples.iter().all(|s| !s.saturated));
}

/// Upside down, f = F_d · R e3 is negative: the law asks for thrust along −b3, i.e. upwards.
/// Rotors that cannot push backwards clamp all four commands to zero (the collective −m g/4
/// per rotor dwarfs the moment terms), so no moment is produced, Ω stays zero, nothing changes
/// and the vehicle falls freely. That holds for the default limit and for an unlimited maximum
/// alike: Lee 2010's recovery needs reversible thrust.
#[test]
fn lee2010_case_ii_with_rotor_limits_free_falls() {
    for limit in [VehicleParams::default().rotor_limit(), f64::INFINITY] {
        let r = lee2010_case_ii(Some(limit));
        let first = &r.samples[0];
        let last = r.samples.last().expect("10 s of samples");
        let fall = -0.5 * GRAVITY * last.t * last.t;
        eprintln!(
            "Lee 2010 (ii), rotors clamped to [0, {limit:.2}] N: commanded f(0) = {:.2} N, \
             saturated at {} of {} steps, Ψ at {:.3} s = {:.4}, z = {:.3} m (free fall {fall:.3} m)",
            first.out.wrench.thrust,
            r.samples.iter().filter(|s| s.saturated).count(),
            r.samples.len(),
            last.t,
            last.out.psi,
            last.state.x.z
        );
        assert!(first.out.wrench.thrust < -0.99 * VehicleParams::default().mass * GRAVITY);
        assert!(r.samples.iter().all(|s| s.saturated && s.applied == Wrench::ZERO));
        assert!(r
            .samples
            .iter()
            .all(|s| (s.out.psi - first.out.psi).abs() < 1e-12 && s.state.omega == Vector3::zeros()));
        assert!((last.state.x.z - fall).abs() < 1e-9 * fall.abs());
        assert!(r.attitude.is_infinite() && r.position.is_infinite());
    }
}
