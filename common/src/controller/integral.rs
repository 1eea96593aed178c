//! Integral action for the geometric controller (docs/model.md §9), in the spirit of the
//! integral terms of Goodarzi, Lee & Lee, "Geometric adaptive tracking control of a quadrotor
//! unmanned aerial vehicle on SE(3) for agile maneuvers" (ASME J. Dyn. Syst. Meas. Control, 2015):
//!
//! ```text
//! F_d = −k_x e_x − k_v e_v − k_i e_i + m g e3 + m ẍ_d        e_i = ∫ e_x dt
//! M   = (the paper's moment)          − k_I e_I               e_I = ∫ e_R dt
//! ```
//!
//! A steady push F (a wind, a downwash) leaves the paper's controller a steady offset F / k_x;
//! with e_i the offset decays to zero. What is integrated is not e_x itself but the part of it
//! the nominal closed loop does not explain, r = e_x − ε:
//!
//! ```text
//! m ε̈ = −k_x ε − k_v ε̇         ε, ε̇ jump with the set-point:  ε −= Δx_d,  ε̇ −= Δv_d
//! ```
//!
//! where Δx_d and Δv_d are what the set-point moved beyond what its own velocity and
//! acceleration predict over the period (the stop motion's one-cell jump, ≈ 0 for a smooth
//! reference). ε is how the error would die out in still air with exact states: the tail of
//! every approach to a new set-point. Integrated as it stands, that tail, one-signed along each
//! move, would wind a bias up move after move (the stop motion moves a UAV in the same direction
//! cell after cell). r is what is left: the offset of a steady push and the integral's own
//! overshoot. ε starts at the first error seen, so a disturbed start is not integrated either.
//!
//! Anti-windup, besides that:
//! - **conditional integration**: e_i grows only while ‖e_v‖ ≤ [`INTEGRATE_BELOW_SPEED`], when
//!   the UAV holds nearly still relative to its set-point (during a move the rotors may saturate
//!   and the nominal loop would not explain the error);
//! - **clamping**: ‖k_i e_i‖ ≤ `ki_limit` and ‖k_I e_I‖ ≤ `kI_limit`; at the bound the integral
//!   keeps its direction and stops growing.
//!
//! The integrals are advanced after each command by one control period (forward Euler; ε by ten
//! semi-implicit Euler steps), and treated as constant in the feed-forward Ωc, Ω̇c (they change
//! by at most k_i·‖r‖·dt per tick). The feed-forward's predicted acceleration counts −k_i e_i as
//! the push that acts besides the rotors: without it, a steady push makes the prediction wrong
//! by F/m, and the Ωc it implies holds a steady attitude error against k_R. The state lives with the caller: [`Integral`] is plain data,
//! one per UAV.

use nalgebra::Vector3;

use super::Setpoint;
use crate::params::ControllerGains;

/// The position integral grows only while the velocity error is at most this [m/s]: the speed
/// below which a UAV counts as settled in a cell.
pub const INTEGRATE_BELOW_SPEED: f64 = crate::params::SimParams::ARRIVE_SPEED;

/// Sub-steps of the nominal error model per control period.
const MODEL_STEPS: u32 = 10;

/// The integral terms of one UAV's controller: gains and accumulated errors.
#[derive(Debug, Clone, PartialEq)]
pub struct Integral {
    mass: f64,
    kx: f64,
    kv: f64,
    /// The nominal error ε, ε̇ at the last tick and the set-point x_d, v_d, a_d it was for.
    model: Option<Nominal>,
    ki: f64,
    ki_limit: f64,
    k_i_r: f64,
    k_i_r_limit: f64,
    /// e_i = ∫ e_x dt [m·s].
    position: Vector3<f64>,
    /// e_I = ∫ e_R dt [s].
    attitude: Vector3<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Nominal {
    e: Vector3<f64>,
    e_dot: Vector3<f64>,
    x_d: Vector3<f64>,
    v_d: Vector3<f64>,
    a_d: Vector3<f64>,
}

/// What the integral terms add to the controller's force and moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bias {
    /// −k_i e_i [N], world frame.
    pub force: Vector3<f64>,
    /// −k_I e_I [N·m], body frame.
    pub moment: Vector3<f64>,
}

impl Integral {
    /// Zero integrals for a vehicle of mass `mass` [kg] with the gains of `gains` (`kx`, `kv` for
    /// the nominal loop, `ki`, `ki_limit`, `kI`, `kI_limit`).
    pub fn new(mass: f64, gains: &ControllerGains) -> Self {
        Self {
            mass,
            kx: gains.kx,
            kv: gains.kv,
            model: None,
            ki: gains.ki,
            ki_limit: gains.ki_limit,
            k_i_r: gains.k_i_r,
            k_i_r_limit: gains.k_i_r_limit,
            position: Vector3::zeros(),
            attitude: Vector3::zeros(),
        }
    }

    /// The force and moment the integrals add now.
    pub fn bias(&self) -> Bias {
        Bias { force: -self.ki * self.position, moment: -self.k_i_r * self.attitude }
    }

    /// e_i [m·s] and e_I [s] as accumulated.
    pub fn errors(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.position, self.attitude)
    }

    /// The nominal error ε [m] the position integral is measured from, as of the last tick.
    pub fn nominal_error(&self) -> Option<Vector3<f64>> {
        self.model.map(|m| m.e)
    }

    /// Advances both integrals by `dt` [s] with the errors of the command just computed for the
    /// set-point `sp`: e_x [m], e_v [m/s], e_R [-]. Non-finite errors leave them as they are.
    pub fn integrate(&mut self, e_x: &Vector3<f64>, e_v: &Vector3<f64>, e_r: &Vector3<f64>, sp: &Setpoint, dt: f64) {
        let finite = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
        if !(finite(e_x) && finite(e_v) && finite(e_r)) {
            return;
        }
        let nominal = match self.model {
            None => Nominal { e: *e_x, e_dot: *e_v, x_d: sp.x, v_d: sp.v, a_d: sp.a },
            Some(m) => {
                let (mut e, mut e_dot) = (m.e, m.e_dot);
                let h = dt / MODEL_STEPS as f64;
                for _ in 0..MODEL_STEPS {
                    e_dot -= (e * self.kx + e_dot * self.kv) * (h / self.mass);
                    e += e_dot * h;
                }
                // What the set-point moved beyond its own prediction over the period.
                e -= sp.x - (m.x_d + (m.v_d + sp.v) * (0.5 * dt));
                e_dot -= sp.v - (m.v_d + (m.a_d + sp.a) * (0.5 * dt));
                Nominal { e, e_dot, x_d: sp.x, v_d: sp.v, a_d: sp.a }
            }
        };
        self.model = Some(nominal);
        if e_v.norm() <= INTEGRATE_BELOW_SPEED {
            self.position = clamp(self.position + (e_x - nominal.e) * dt, self.ki, self.ki_limit);
        }
        self.attitude = clamp(self.attitude + e_r * dt, self.k_i_r, self.k_i_r_limit);
    }
}

/// `e` scaled down so that ‖gain · e‖ ≤ `limit` (unchanged when it already is, or when the gain is 0).
fn clamp(e: Vector3<f64>, gain: f64, limit: f64) -> Vector3<f64> {
    let size = gain * e.norm();
    if size > limit {
        e * (limit / size)
    } else {
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains() -> ControllerGains {
        ControllerGains { ki: 4.0, ki_limit: 2.0, k_i_r: 1.0, k_i_r_limit: 0.1, ..ControllerGains::default() }
    }

    fn hold(x: Vector3<f64>) -> Setpoint {
        Setpoint::hold(x, Vector3::x())
    }

    const MASS: f64 = 4.34;

    #[test]
    fn a_steady_error_is_integrated_and_biased_against() {
        let mut i = Integral::new(MASS, &gains());
        let sp = hold(Vector3::zeros());
        // The first error seen is the nominal loop's start: nothing to integrate yet.
        i.integrate(&Vector3::zeros(), &Vector3::zeros(), &Vector3::zeros(), &sp, 0.01);
        let e_x = Vector3::new(0.01, -0.02, 0.0);
        let e_r = Vector3::new(0.0, 0.001, 0.0);
        for _ in 0..10 {
            i.integrate(&e_x, &Vector3::zeros(), &e_r, &sp, 0.01);
        }
        let (p, a) = i.errors();
        assert!((p - e_x * 0.1).norm() < 1e-15, "{p}");
        assert!((a - e_r * 0.1).norm() < 1e-15, "{a}");
        let b = i.bias();
        assert!((b.force + 4.0 * e_x * 0.1).norm() < 1e-15, "{}", b.force);
        assert!((b.moment + 1.0 * e_r * 0.1).norm() < 1e-15, "{}", b.moment);
    }

    /// The nominal loop m ë = −k_x e − k_v ė from `e0` at rest, sampled every 10 ms.
    fn nominal_tail(e0: Vector3<f64>, ticks: usize) -> Vec<(Vector3<f64>, Vector3<f64>)> {
        let g = ControllerGains::default();
        let (mut e, mut v) = (e0, Vector3::zeros());
        let mut out = vec![(e, v)];
        for _ in 0..ticks {
            for _ in 0..1000 {
                let a = -(e * g.kx + v * g.kv) / MASS;
                v += a * 1e-5;
                e += v * 1e-5;
            }
            out.push((e, v));
        }
        out
    }

    #[test]
    fn the_approach_to_a_new_set_point_is_not_integrated() {
        let mut i = Integral::new(MASS, &gains());
        let start = Vector3::new(0.5, 0.5, 0.5);
        i.integrate(&Vector3::zeros(), &Vector3::zeros(), &Vector3::zeros(), &hold(start), 0.01);
        // The set-point jumps a cell along x; the UAV closes the error as the nominal loop does.
        let goal = start + Vector3::x();
        let tail = nominal_tail(start - goal, 800);
        for (e, v) in &tail {
            i.integrate(e, v, &Vector3::zeros(), &hold(goal), 0.01);
        }
        let (p, _) = i.errors();
        eprintln!("after a one-cell step: e_i = {p:.2e} m·s, ε = {:.2e} m", i.nominal_error().unwrap().norm());
        // Integrated as it stands the tail below 0.1 m/s would give ≈ −0.13 m·s.
        assert!(p.norm() < 2e-4, "{p}");
        let last = tail.last().unwrap().0;
        assert!((i.nominal_error().unwrap() - last).norm() < 1e-4, "the model follows the same tail");
        assert!(last.norm() < 0.01, "which has died out by then: {last}");
    }

    #[test]
    fn an_offset_left_after_the_approach_is_integrated() {
        let mut i = Integral::new(MASS, &gains());
        let goal = Vector3::new(1.5, 0.5, 0.5);
        i.integrate(&Vector3::new(-1.0, 0.0, 0.0), &Vector3::zeros(), &Vector3::zeros(), &hold(goal), 0.01);
        // The nominal tail plus a steady 2 cm offset along y.
        let offset = Vector3::new(0.0, 0.02, 0.0);
        for (e, v) in nominal_tail(Vector3::new(-1.0, 0.0, 0.0), 800).into_iter().skip(1) {
            i.integrate(&(e + offset), &v, &Vector3::zeros(), &hold(goal), 0.01);
        }
        let (p, _) = i.errors();
        let moving = nominal_tail(Vector3::new(-1.0, 0.0, 0.0), 800)
            .iter()
            .filter(|(_, v)| v.norm() > INTEGRATE_BELOW_SPEED)
            .count();
        let expected = 0.02 * (800 - moving) as f64 * 0.01;
        assert!((p.y - expected).abs() < 1e-9, "{p} vs {expected}");
        assert!(p.x.abs() < 2e-4, "{p}");
    }

    #[test]
    fn a_smooth_reference_moves_the_model_not() {
        let mut i = Integral::new(MASS, &gains());
        // A reference at constant speed: x_d advances by v dt each tick, as its velocity says.
        let v = Vector3::new(1.0, 0.0, 0.0);
        for k in 0..500 {
            let sp = Setpoint { v, ..hold(v * (k as f64 * 0.01)) };
            i.integrate(&Vector3::zeros(), &Vector3::zeros(), &Vector3::zeros(), &sp, 0.01);
        }
        assert!(i.nominal_error().unwrap().norm() < 1e-12);
    }

    #[test]
    fn a_reference_that_accelerates_as_its_derivatives_say_moves_the_model_not() {
        let mut i = Integral::new(MASS, &gains());
        let a = Vector3::new(0.5, -0.25, 0.1);
        for k in 0..500 {
            let t = k as f64 * 0.01;
            let sp = Setpoint { v: a * t, a, ..hold(a * (0.5 * t * t)) };
            i.integrate(&Vector3::zeros(), &Vector3::zeros(), &Vector3::zeros(), &sp, 0.01);
        }
        assert!(i.nominal_error().unwrap().norm() < 1e-12, "{}", i.nominal_error().unwrap());
    }

    #[test]
    fn a_jump_of_the_reference_velocity_starts_the_model_moving() {
        let mut i = Integral::new(MASS, &gains());
        let x = Vector3::new(1.0, 2.0, 3.0);
        i.integrate(&Vector3::zeros(), &Vector3::zeros(), &Vector3::zeros(), &hold(x), 0.01);
        // v_d jumps to 0.3 m/s along y and stays, x_d follows it: the error's rate jumps by −0.3.
        let v = Vector3::new(0.0, 0.3, 0.0);
        let mut errors = Vec::new();
        for k in 1..=100 {
            let sp = Setpoint { v, ..hold(x + v * ((k as f64 - 0.5) * 0.01)) };
            i.integrate(&Vector3::zeros(), &Vector3::zeros(), &Vector3::zeros(), &sp, 0.01);
            errors.push(i.nominal_error().unwrap());
        }
        // The nominal loop from ε = 0, ε̇ = −0.3 m/s (x_d moves as the trapezoid of v_d says).
        let g = ControllerGains::default();
        let (mut e, mut e_dot) = (Vector3::<f64>::zeros(), -v);
        for (k, got) in errors.iter().enumerate() {
            if k > 0 {
                for _ in 0..MODEL_STEPS {
                    let h = 0.01 / MODEL_STEPS as f64;
                    e_dot -= (e * g.kx + e_dot * g.kv) * (h / MASS);
                    e += e_dot * h;
                }
            }
            if k == 0 {
                // The first tick: the model moved from rest, then jumped.
                assert!(got.norm() < 1e-12, "{got}");
                continue;
            }
            assert!((got - e).norm() < 1e-12, "tick {k}: {got} vs {e}");
        }
        // The free loop from ε̇ = −0.3 m/s: about 2 cm after a second, on its way back to 0.
        assert!(errors[99].y < -0.015, "it has moved: {}", errors[99].y);
    }

    #[test]
    fn the_position_integral_waits_while_the_uav_moves() {
        let mut i = Integral::new(MASS, &gains());
        let sp = hold(Vector3::zeros());
        i.integrate(&Vector3::zeros(), &Vector3::zeros(), &Vector3::zeros(), &sp, 0.01);
        let e_x = Vector3::new(0.5, 0.0, 0.0);
        i.integrate(&e_x, &Vector3::new(0.0, INTEGRATE_BELOW_SPEED * 1.01, 0.0), &Vector3::zeros(), &sp, 0.01);
        assert_eq!(i.errors().0, Vector3::zeros(), "moving: no integration");
        let mut j = Integral::new(MASS, &gains());
        j.integrate(&Vector3::zeros(), &Vector3::zeros(), &Vector3::zeros(), &sp, 0.01);
        j.integrate(&e_x, &Vector3::new(0.0, INTEGRATE_BELOW_SPEED, 0.0), &Vector3::zeros(), &sp, 0.01);
        assert!(j.errors().0.x > 0.0049, "at the threshold it integrates: {}", j.errors().0);
    }

    #[test]
    fn both_integrals_stop_at_their_limits_and_keep_their_direction() {
        let mut i = Integral::new(MASS, &gains());
        let sp = hold(Vector3::zeros());
        i.integrate(&Vector3::zeros(), &Vector3::zeros(), &Vector3::zeros(), &sp, 0.01);
        let e_x = Vector3::new(3.0, 4.0, 0.0);
        let e_r = Vector3::new(0.0, 0.0, -1.0);
        for _ in 0..1000 {
            i.integrate(&e_x, &Vector3::zeros(), &e_r, &sp, 0.01);
        }
        let b = i.bias();
        assert!((b.force.norm() - 2.0).abs() < 1e-12, "{}", b.force.norm());
        assert!((b.force.normalize() + e_x.normalize()).norm() < 1e-6, "{}", b.force);
        assert!((b.moment.norm() - 0.1).abs() < 1e-12, "{}", b.moment.norm());
        assert!((b.moment.normalize() + e_r).norm() < 1e-12);
        // An error the other way unwinds it at once.
        i.integrate(&-e_x, &Vector3::zeros(), &Vector3::zeros(), &sp, 0.01);
        assert!(i.bias().force.norm() < 2.0 - 0.1);
    }

    #[test]
    fn non_finite_errors_leave_the_integrals_alone() {
        let mut i = Integral::new(MASS, &gains());
        let sp = hold(Vector3::zeros());
        i.integrate(&Vector3::zeros(), &Vector3::zeros(), &Vector3::zeros(), &sp, 0.01);
        i.integrate(&Vector3::new(0.1, 0.0, 0.0), &Vector3::zeros(), &Vector3::zeros(), &sp, 0.01);
        let before = i.clone();
        let nan = Vector3::new(f64::NAN, 0.0, 0.0);
        i.integrate(&nan, &Vector3::zeros(), &Vector3::zeros(), &sp, 0.01);
        i.integrate(&Vector3::zeros(), &nan, &Vector3::zeros(), &sp, 0.01);
        i.integrate(&Vector3::zeros(), &Vector3::zeros(), &nan, &sp, 0.01);
        assert_eq!(i, before);
    }

    #[test]
    fn a_zero_gain_never_clamps() {
        let mut i = Integral::new(MASS, &ControllerGains { ki: 0.0, ..gains() });
        let sp = hold(Vector3::zeros());
        i.integrate(&Vector3::zeros(), &Vector3::zeros(), &Vector3::zeros(), &sp, 1.0);
        i.integrate(&Vector3::new(1e6, 0.0, 0.0), &Vector3::zeros(), &Vector3::zeros(), &sp, 1.0);
        assert!(i.errors().0.x > 1e5);
        assert_eq!(i.bias().force.norm(), 0.0);
    }
}
