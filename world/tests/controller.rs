//! The geometric controller of docs/model.md §6 flown on the world's own plant: its mixer and
//! rotor limits (§3), its rigid body (§2) and its RKMK4 integrator (§5), through [`Fleet`], the
//! way `WorldSim::advance` does it. There is one physics; a sign or frame error in the
//! controller or in the plant shows here.
//!
//! - Closed-loop flights at 1 kHz physics and a 100 Hz zero-order-hold controller: hover, 1 m
//!   steps with the report's gains, with and without rotor limits.
//! - Lee 2010's two published cases with his gains: the helix (case (i)), which needs the
//!   feed-forward, and the recovery from almost upside down (case (ii)), which needs rotors that
//!   reverse; with rotors that cannot, the vehicle falls freely.
//! - The analytic feed-forward Ωc, Ω̇c against central differences of Rc along a flight.
//!
//! The controller's tests that need no plant (degenerate inputs, feed-forward switched off,
//! unit vectors) are in `common/src/controller/tests/`.

use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector3};
use swarm_common::controller::{ControlOutput, Controller, FeedForward, Setpoint};
use swarm_common::geometry::{attitude_error, hat, so3_exp, vee};
use swarm_common::params::{ControllerGains, SimParams, VehicleParams};
use swarm_common::state::{RigidBodyState, Wrench};
use swarm_common::GRAVITY;
use swarm_world::physics::fleet::Fleet;
use swarm_world::physics::mixer::Actuation;

// ---------------------------------------------------------------------------------------------
// The plant and the loop

/// The default vehicle with rotors that reverse and have no limit: the mixer then produces every
/// command exactly (docs/model.md §3), as in Lee 2010's published runs.
fn unlimited() -> VehicleParams {
    VehicleParams { max_rotor_thrust: Some(f64::INFINITY), reversible_rotors: true, ..VehicleParams::default() }
}

/// The state at one physics step and the control tick that holds over it.
struct Sample {
    /// Time of the step's start [s].
    t: f64,
    /// State at the step's start.
    state: RigidBodyState,
    /// The controller's output at the tick that holds over this step.
    out: ControlOutput,
    /// What the rotors made of `out.wrench` (docs/model.md §3).
    act: Actuation,
}

/// Flies a vehicle built like `vehicle`, starting at `start`, under `controller` for `duration`
/// seconds the way the world does (docs/model.md §5, `WorldSim::advance`): at each control tick
/// (default 100 Hz) the controller answers the state at the tick's start, its command goes
/// through the rotors, and the wrench they produce is held over the tick's physics sub-steps
/// (default dt = 1 ms), each one `Fleet::advance` of one step. Returns one sample per physics
/// step and the final state.
fn fly(
    vehicle: &VehicleParams,
    controller: &Controller,
    start: RigidBodyState,
    setpoint: impl Fn(f64) -> Setpoint,
    duration: f64,
) -> (Vec<Sample>, RigidBodyState) {
    let sim = SimParams::default();
    let per_tick = sim.steps_per_tick() as usize;
    let ticks = (duration / sim.tick_period()).round() as usize;
    let mut fleet = Fleet::new(vec![start], vehicle);
    let mut samples = Vec::with_capacity(ticks * per_tick);
    for tick in 0..ticks {
        let t0 = (tick * per_tick) as f64 * sim.dt;
        let out = controller.update(fleet.state(0), &setpoint(t0));
        for step in 0..per_tick {
            let t = (tick * per_tick + step) as f64 * sim.dt;
            let state = *fleet.state(0);
            let act = fleet.advance(&[out.wrench], 1, sim.dt)[0];
            samples.push(Sample { t, state, out, act });
        }
    }
    let end = *fleet.state(0);
    (samples, end)
}

/// The time from which `bad` never holds again (0 if it never held, ∞ if it holds at the end).
fn quiet_after(samples: &[Sample], bad: impl Fn(&Sample) -> bool) -> f64 {
    match samples.iter().rposition(bad) {
        Some(i) if i + 1 < samples.len() => samples[i + 1].t,
        Some(_) => f64::INFINITY,
        None => 0.0,
    }
}

// ---------------------------------------------------------------------------------------------
// Lee 2010's frames and case (i)

/// The frame change between Lee 2010's z-down world and the z-up one of docs/model.md §1: a
/// rotation by π about e1, D = diag(1, −1, −1). Vectors map as D v, attitudes as D R D.
fn z_down_to_up() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
}

/// Lee 2010 case (i), as published (z down): x_d = [0.4 t, 0.4 sin πt, 0.6 cos πt],
/// b1d = [cos πt, sin πt, 0], with the exact derivatives, mapped to z-up (every vector times D).
fn lee_helix(t: f64) -> Setpoint {
    let w = PI;
    let (s, c) = (w * t).sin_cos();
    let (w2, w3, w4) = (w * w, w * w * w, w * w * w * w);
    let d = z_down_to_up();
    Setpoint {
        x: d * Vector3::new(0.4 * t, 0.4 * s, 0.6 * c),
        v: d * Vector3::new(0.4, 0.4 * w * c, -0.6 * w * s),
        a: d * Vector3::new(0.0, -0.4 * w2 * s, -0.6 * w2 * c),
        jerk: d * Vector3::new(0.0, -0.4 * w3 * c, 0.6 * w3 * s),
        snap: d * Vector3::new(0.0, 0.4 * w4 * s, 0.6 * w4 * c),
        b1d: d * Vector3::new(c, s, 0.0),
        b1d_dot: d * Vector3::new(-w * s, w * c, 0.0),
        b1d_ddot: d * Vector3::new(-w2 * c, -w2 * s, 0.0),
    }
}

// ---------------------------------------------------------------------------------------------
// Hover and 1 m steps, the report's gains

/// The controller's hover command (f = m g, M = 0; checked without a plant in common) keeps the
/// real vehicle where it is: the mixer splits the weight evenly and nothing saturates.
#[test]
fn hover_stays_put() {
    let vehicle = VehicleParams::default();
    let controller = Controller::new(&vehicle, &ControllerGains::default());
    let x_d = Vector3::new(2.5, 3.5, 1.5);
    let sp = Setpoint::hold(x_d, Vector3::x());
    let (samples, end) = fly(&vehicle, &controller, RigidBodyState::at_rest(x_d), |_| sp, 10.0);
    let drift = samples.iter().map(|s| (s.state.x - x_d).norm()).fold((end.x - x_d).norm(), f64::max);
    eprintln!("hover: drift over 10 s {drift:.3e} m");
    assert!(drift < 1e-9);
    assert!(samples.iter().all(|s| !s.act.saturated && !s.act.reversed));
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

/// A 1 m step along `axis` from rest at a cell centre, report gains, 10 s, on `vehicle`.
fn step_response(vehicle: &VehicleParams, axis: Vector3<f64>) -> StepResponse {
    let controller = Controller::new(vehicle, &ControllerGains::default());
    let start = Vector3::new(5.5, 5.5, 5.5);
    let x_d = start + axis;
    let (samples, _) =
        fly(vehicle, &controller, RigidBodyState::at_rest(start), |_| Setpoint::hold(x_d, Vector3::x()), 10.0);
    StepResponse {
        settle: quiet_after(&samples, |s| (s.state.x - x_d).norm() > 0.05),
        overshoot: samples.iter().map(|s| (s.state.x - x_d).dot(&axis)).fold(f64::NEG_INFINITY, f64::max),
        omega_quiet: quiet_after(&samples, |s| s.state.omega.norm() >= 0.01),
        saturated_for: samples.iter().filter(|s| s.act.saturated).count() as f64 * SimParams::default().dt,
    }
}

/// docs/model.md §6: with the default gains a 1 m step settles in about 5 s (3.5–6.5 s) with
/// less than 1 mm of overshoot.
#[test]
fn one_metre_steps_settle_in_about_five_seconds_without_overshoot() {
    // A lateral step tilts the vehicle and brings it back, which takes a while; a vertical one
    // needs no rotation at all.
    for (name, axis, omega_quiet) in
        [("e1", Vector3::x(), 1.0..=2.0), ("e2", Vector3::y(), 1.0..=2.0), ("e3", Vector3::z(), 0.0..=0.0)]
    {
        let r = step_response(&unlimited(), axis);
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

/// The default vehicle's limit (2.5 m g/4 per rotor, no reversal) clips the first instants of a
/// 1 m step, when the attitude loop asks for a 30° tilt at once; the response barely changes and
/// still meets docs/model.md §6.
#[test]
fn lateral_step_with_rotor_limits() {
    let free = step_response(&unlimited(), Vector3::y());
    let limited = step_response(&VehicleParams::default(), Vector3::y());
    eprintln!(
        "step along e2 with rotor limits: saturated for {:.3} s, settles at {:.3} s (unlimited {:.3} s), \
         max (x − x_d)·axis {:.2e} m, ‖Ω‖ quiet from {:.3} s",
        limited.saturated_for, limited.settle, free.settle, limited.overshoot, limited.omega_quiet
    );
    assert!(limited.saturated_for > 0.0 && limited.saturated_for < 0.5);
    assert!((limited.settle - free.settle).abs() < 0.1);
    assert!((3.5..=6.5).contains(&limited.settle), "settles at {} s", limited.settle);
    assert!(limited.overshoot < 1e-3);
}

// ---------------------------------------------------------------------------------------------
// Lee 2010 case (i): the helix

/// Max position error over t ∈ [5, 10] s on Lee 2010 case (i) with Lee's gains.
fn helix_error(feed_forward: FeedForward) -> f64 {
    let vehicle = unlimited();
    let controller = Controller::new(&vehicle, &ControllerGains::lee2010(vehicle.mass)).with_feed_forward(feed_forward);
    // x0 = v0 = Ω0 = 0 and R0 = I in z-down; D·0 = 0 and D I D = I in z-up.
    let (samples, _) = fly(&vehicle, &controller, RigidBodyState::at_rest(Vector3::zeros()), lee_helix, 10.0);
    assert!(samples.iter().all(|s| s.out.wrench.is_finite() && !s.act.saturated));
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

// ---------------------------------------------------------------------------------------------
// Lee 2010 case (ii): recovery from almost upside down

struct Recovery {
    /// When Ψ (against Rc) stays below 0.01 [s].
    attitude: f64,
    /// When Ψ against the hover attitude I stays below 0.01 [s].
    level: f64,
    /// When ‖x − x_d‖ stays below 0.05 m [s].
    position: f64,
    samples: Vec<Sample>,
}

/// Lee 2010 case (ii): x_d = 0, b1d = e1, from rest at the origin almost upside down, Lee's
/// gains, 10 s, on `vehicle`.
fn lee2010_case_ii(vehicle: &VehicleParams) -> Recovery {
    let controller = Controller::new(vehicle, &ControllerGains::lee2010(vehicle.mass));
    // The published R0 = [[1,0,0],[0,−0.9995,−0.0314],[0,0.0314,−0.9995]] is a rotation about e1
    // rounded to four digits (its columns have norm 0.99999). We use the exact rotation about e1
    // by θ = atan2(0.0314, −0.9995) ≈ 178.2°, 7e-6 away from it entrywise. D R0 D = R0 because
    // D is itself a rotation about e1; the map is applied anyway to state what was done.
    let r_down = so3_exp(&(Vector3::x() * 0.0314f64.atan2(-0.9995)));
    let d = z_down_to_up();
    let start = RigidBodyState { r: d * r_down * d, ..RigidBodyState::at_rest(Vector3::zeros()) };
    let sp = Setpoint::hold(Vector3::zeros(), d * Vector3::x());
    let (samples, _) = fly(vehicle, &controller, start, |_| sp, 10.0);
    Recovery {
        attitude: quiet_after(&samples, |s| s.out.psi >= 0.01),
        level: quiet_after(&samples, |s| attitude_error(&Matrix3::identity(), &s.state.r) >= 0.01),
        position: quiet_after(&samples, |s| s.state.x.norm() > 0.05),
        samples,
    }
}

/// With rotors that reverse without a limit (what `scenarios/lee_recovery.toml` sets), the
/// vehicle turns over and comes back to the origin: its rotors push backwards at first, and
/// nothing saturates.
#[test]
fn lee2010_case_ii_recovers_from_upside_down_with_reversible_unlimited_rotors() {
    let r = lee2010_case_ii(&unlimited());
    let psi0 = r.samples[0].out.psi;
    let dip = r.samples.iter().map(|s| s.state.x.norm()).fold(0.0, f64::max);
    eprintln!(
        "Lee 2010 (ii), reversible unlimited rotors: Ψ(0) = {psi0:.4}, Ψ < 0.01 from {:.3} s \
         (against I from {:.3} s), ‖e_x‖ < 0.05 m from {:.3} s, largest ‖e_x‖ {dip:.3} m",
        r.attitude, r.level, r.position
    );
    assert!(psi0 > 1.99);
    assert!(r.samples[0].act.reversed, "upside down the rotors push backwards");
    assert!(r.attitude < 5.0);
    assert!(r.level < 5.0);
    assert!(r.position < 10.0);
    assert!(r.samples.iter().all(|s| !s.act.saturated));
}

/// Upside down, f = F_d · R e3 is negative: the law asks for thrust along −b3, i.e. upwards.
/// Rotors that cannot push backwards clamp all four commands to zero (the collective −m g/4
/// per rotor dwarfs the moment terms), so no moment is produced, Ω stays zero, nothing changes
/// and the vehicle falls freely (docs/model.md §3). That holds for the default limit and for an
/// unlimited maximum alike: Lee 2010's recovery needs reversible thrust.
#[test]
fn lee2010_case_ii_with_rotors_that_cannot_reverse_free_falls() {
    for limit in [VehicleParams::default().rotor_limit(), f64::INFINITY] {
        let vehicle = VehicleParams { max_rotor_thrust: Some(limit), ..VehicleParams::default() };
        let r = lee2010_case_ii(&vehicle);
        let first = &r.samples[0];
        let last = r.samples.last().expect("10 s of samples");
        let fall = -0.5 * GRAVITY * last.t * last.t;
        eprintln!(
            "Lee 2010 (ii), rotors clamped to [0, {limit:.2}] N: commanded f(0) = {:.2} N, \
             saturated at {} of {} steps, Ψ at {:.3} s = {:.4}, z = {:.3} m (free fall {fall:.3} m)",
            first.out.wrench.thrust,
            r.samples.iter().filter(|s| s.act.saturated).count(),
            r.samples.len(),
            last.t,
            last.out.psi,
            last.state.x.z
        );
        assert!(first.out.wrench.thrust < -0.99 * vehicle.mass * GRAVITY);
        assert!(r.samples.iter().all(|s| s.act.saturated && !s.act.reversed && s.act.applied == Wrench::ZERO));
        assert!(r
            .samples
            .iter()
            .all(|s| (s.out.psi - first.out.psi).abs() < 1e-12 && s.state.omega == Vector3::zeros()));
        assert!((last.state.x.z - fall).abs() < 1e-9 * fall.abs());
        assert!(r.attitude.is_infinite() && r.level.is_infinite() && r.position.is_infinite());
    }
}

// ---------------------------------------------------------------------------------------------
// The analytic feed-forward against finite differences

/// Flies Lee 2010 case (i) for 3.1 s on the world's plant with the law updated at every physics
/// step of `dt` (a control tick of one step), and compares Ωc and Ω̇c with central differences
/// of Rc over ±`h` every 0.2 s from 0.2 s to 3.0 s. Returns the worst relative errors of Ωc and
/// of Ω̇c.
fn feed_forward_errors(dt: f64, h: f64) -> (f64, f64) {
    let vehicle = unlimited();
    let controller = Controller::new(&vehicle, &ControllerGains::lee2010(vehicle.mass));
    let lag = (h / dt).round() as usize;
    let h = lag as f64 * dt;
    let centres: Vec<usize> = (1..=15).map(|i| (0.2 * i as f64 / dt).round() as usize).collect();
    let steps = centres[centres.len() - 1] + lag;
    // Only the states the differences need are kept (the finest run has millions of steps).
    let mut wanted: Vec<usize> = centres.iter().flat_map(|&k| [k - lag, k, k + lag]).collect();
    wanted.sort_unstable();
    wanted.dedup();
    let mut kept = Vec::with_capacity(wanted.len());
    let mut fleet = Fleet::new(vec![RigidBodyState::at_rest(Vector3::zeros())], &vehicle);
    let mut next = wanted.iter().peekable();
    for k in 0..=steps {
        if next.peek() == Some(&&k) {
            kept.push((k, *fleet.state(0)));
            next.next();
        }
        let out = controller.update(fleet.state(0), &lee_helix(k as f64 * dt));
        fleet.advance(&[out.wrench], 1, dt);
    }
    let rc_at = |k: usize| {
        let i = kept.binary_search_by_key(&k, |(j, _)| *j).expect("kept");
        controller.update(&kept[i].1, &lee_helix(k as f64 * dt))
    };
    let (mut worst_rate, mut worst_accel) = (0.0f64, 0.0f64);
    for &k in &centres {
        let (minus, mid, plus) = (rc_at(k - lag).rc, rc_at(k), rc_at(k + lag).rc);
        let rc = mid.rc;
        let rate = vee(&(rc.transpose() * (plus - minus) / (2.0 * h)));
        let w = hat(&rate);
        let accel = vee(&(rc.transpose() * (plus - 2.0 * rc + minus) / (h * h) - w * w));
        worst_rate = worst_rate.max((rate - mid.omega_c).norm() / mid.omega_c.norm());
        worst_accel = worst_accel.max((accel - mid.omega_c_dot).norm() / mid.omega_c_dot.norm());
    }
    (worst_rate, worst_accel)
}

/// Rc is a function of the state and the set-point, so its time derivative along a flight is
/// what the closed forms of docs/model.md §6 claim to compute only if the flight obeys the model
/// they assume: the acceleration and jerk they predict from (f, R, Ω) must be the real ones. The
/// world holds each command over a whole control tick (docs/model.md §5), so the thrust acting is
/// that of the tick's start, not the law's f(t): the real acceleration lags the predicted one by
/// about half a tick, and the derivatives of Rc along the flight differ from the closed forms by
/// O(tick). At 100 Hz that lag is 5 ms, so this flight runs the world's plant with a tick of one
/// physics step and a small step. The central differences add their O(h²) truncation, which is
/// what is left as the step goes to zero. Samples are taken at step instants, where the held
/// thrust and the law's coincide.
///
/// The bound is 1e-4 relative, as when this check flew a private test plant that evaluated the
/// law continuously (at every Runge–Kutta stage). At dt = 5 µs what is left is the truncation:
/// Ω̇c is off by about 3.1e-5, as with the continuous law (3.3e-5), and Ωc by 1.6e-5, which
/// scales as h². That the hold's part is the hold and not a wrong closed form shows in its
/// order: where it dominates (dt = 100 µs and 50 µs), halving dt halves Ω̇c's error.
#[test]
fn analytic_feed_forward_matches_finite_differences_of_rc_along_the_helix() {
    let h = 1e-3;
    let (rate, accel) = feed_forward_errors(5e-6, h);
    let (_, accel_coarse) = feed_forward_errors(1e-4, h);
    let (_, accel_half) = feed_forward_errors(5e-5, h);
    let order = (accel_coarse / accel_half).log2();
    eprintln!(
        "Ωc vs central differences of Rc (h = {h} s, law every dt = 5 µs): worst relative error {rate:.2e}; \
         Ω̇c: {accel:.2e} (at dt = 100 µs {accel_coarse:.2e}, at 50 µs {accel_half:.2e}: order {order:.2})"
    );
    assert!(rate < 1e-4);
    assert!(accel < 1e-4);
    assert!((0.7..1.3).contains(&order), "the hold's error is first order in dt: {order}");
}
