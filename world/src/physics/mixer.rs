//! The rotors: the agent commands a collective thrust and a body moment (f, M); the plant is four
//! rotors that each push along +b3 with a thrust in [0, f_max], or in [−f_max, f_max] when they
//! are reversible (`[vehicle] reversible_rotors`; f_max may be `inf`). The mixer turns (f, M) into
//! rotor thrusts, clamps them, and reports the wrench the clamped rotors really produce, so that
//! saturation is part of the plant and is never hidden from the log (docs/model.md §3).
//!
//! # The allocation matrix
//! Rotor i sits at p_i in the body frame (z up): p₁ = d b1, p₂ = d b2, p₃ = −d b1, p₄ = −d b2. Its
//! thrust f_i b3 gives the moment p_i × f_i b3, and its drag gives the reaction torque
//! τ_i b3 = (−1)^i c_τf f_i b3. With p × e3 = (p_y, −p_x, 0):
//!
//! ```text
//!     f  = f1 + f2 + f3 + f4
//!     M1 = Σ p_iy f_i        =  d f2 − d f4
//!     M2 = −Σ p_ix f_i       = −d f1 + d f3
//!     M3 = Σ (−1)^i c_τf f_i = c_τf (−f1 + f2 − f3 + f4)
//! ```
//!
//! which is the matrix of docs/model.md §3. [`Mixer::new`] builds the matrix from these rotor
//! positions and spin signs rather than from a typed-in table, and the tests check it against the
//! moments of the rotor forces computed independently in the world frame.

use nalgebra::{Matrix4, Vector3, Vector4};
use swarm_common::params::VehicleParams;
use swarm_common::state::Wrench;

/// What the rotors do with one command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuation {
    /// Rotor thrusts f₁..f₄ [N] after clamping to [0, f_max] ([−f_max, f_max] when reversible).
    pub rotors: [f64; 4],
    /// The collective thrust [N] and body moment [N·m] the clamped rotors produce: what the
    /// rigid body receives and what the trajectory log records.
    pub applied: Wrench,
    /// True when at least one rotor was clamped (at 0, −f_max or f_max), i.e. `applied` differs
    /// from the command.
    pub saturated: bool,
    /// True when at least one rotor pushes backwards (negative thrust; reversible rotors only).
    pub reversed: bool,
}

impl Actuation {
    /// Rotors stopped: no thrust, no moment. What an inactive (landed or faulted) UAV produces.
    pub const IDLE: Actuation =
        Actuation { rotors: [0.0; 4], applied: Wrench::ZERO, saturated: false, reversed: false };
}

/// The map between the four rotor thrusts and (f, M) for one vehicle, with its rotor limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Mixer {
    /// Rotor thrusts [f₁..f₄] → [f, M1, M2, M3].
    allocation: Matrix4<f64>,
    /// [f, M1, M2, M3] → rotor thrusts: the inverse of `allocation`.
    inverse: Matrix4<f64>,
    /// Per-rotor thrust limit f_max [N]; `inf` means no upper limit.
    limit: f64,
    /// Lowest rotor thrust [N]: 0, or −f_max for reversible rotors.
    floor: f64,
}

impl Mixer {
    /// The mixer of `vehicle`. Needs `arm > 0` and `torque_coeff > 0` (the allocation matrix is
    /// singular otherwise; the scenario validation guarantees both).
    pub fn new(vehicle: &VehicleParams) -> Self {
        let d = vehicle.arm;
        let c = vehicle.torque_coeff;
        // Rotor positions in the body frame and the sign (−1)^i of their reaction torque.
        let rotors: [(Vector3<f64>, f64); 4] = [
            (Vector3::new(d, 0.0, 0.0), -1.0),
            (Vector3::new(0.0, d, 0.0), 1.0),
            (Vector3::new(-d, 0.0, 0.0), -1.0),
            (Vector3::new(0.0, -d, 0.0), 1.0),
        ];
        let mut allocation = Matrix4::zeros();
        for (i, (p, spin)) in rotors.iter().enumerate() {
            let moment = p.cross(&Vector3::z()) + Vector3::z() * (spin * c);
            allocation.set_column(i, &Vector4::new(1.0, moment.x, moment.y, moment.z));
        }
        let inverse =
            allocation.try_inverse().expect("rotor allocation is invertible for arm > 0 and torque_coeff > 0");
        let limit = vehicle.rotor_limit();
        let floor = if vehicle.reversible_rotors { -limit } else { 0.0 };
        Self { allocation, inverse, limit, floor }
    }

    /// Per-rotor thrust limit f_max [N] (`inf` when saturation is off).
    pub fn rotor_limit(&self) -> f64 {
        self.limit
    }

    /// The rotor thrusts [N] that produce `command` exactly, before any clamping (they may be
    /// negative or above the limit).
    pub fn rotor_thrusts(&self, command: &Wrench) -> [f64; 4] {
        let u = Vector4::new(command.thrust, command.moment.x, command.moment.y, command.moment.z);
        (self.inverse * u).into()
    }

    /// The collective thrust [N] and body moment [N·m] that rotor thrusts `rotors` [N] produce.
    pub fn wrench(&self, rotors: &[f64; 4]) -> Wrench {
        let u = self.allocation * Vector4::from(*rotors);
        Wrench { thrust: u[0], moment: Vector3::new(u[1], u[2], u[3]) }
    }

    /// Runs `command` through the rotors: each thrust is clamped to [0, f_max] ([−f_max, f_max]
    /// for reversible rotors) and the wrench the clamped rotors produce is returned with them.
    /// With f_max = `inf` there is no upper limit, but rotors that are not reversible still
    /// clamp at 0: an upside-down vehicle then falls with no moment at all, since its controller
    /// asks for negative thrust. Reversible rotors without a limit produce every command
    /// exactly, as in Lee 2010's published runs. A NaN in the command gives NaN rotors and a
    /// NaN wrench rather than a plausible one, so the fault reaches the state where the caller
    /// sees it ([`Wrench::is_finite`], [`crate::physics::fleet::Fleet::non_finite`]).
    pub fn apply(&self, command: &Wrench) -> Actuation {
        let wanted = self.rotor_thrusts(command);
        let rotors = wanted.map(|f| f.clamp(self.floor, self.limit));
        let saturated = rotors.iter().zip(&wanted).any(|(got, want)| got != want);
        let reversed = rotors.iter().any(|&f| f < 0.0);
        let applied = if saturated { self.wrench(&rotors) } else { *command };
        Actuation { rotors, applied, saturated, reversed }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;
    use swarm_common::geometry::so3_exp;

    fn vehicle() -> VehicleParams {
        VehicleParams::default()
    }

    /// (f, M) of rotor thrusts summed from first principles in the world frame: rotor i at
    /// x + R p_i pushing with f_i R e3, drag torque τ_i R e3, moments about x, then taken back
    /// to the body frame. Independent of the allocation matrix.
    fn wrench_from_forces(v: &VehicleParams, r: &Matrix3<f64>, rotors: &[f64; 4]) -> Wrench {
        let d = v.arm;
        let body_positions = [
            Vector3::new(d, 0.0, 0.0),
            Vector3::new(0.0, d, 0.0),
            Vector3::new(-d, 0.0, 0.0),
            Vector3::new(0.0, -d, 0.0),
        ];
        let b3 = r * Vector3::z();
        let mut force = Vector3::zeros();
        let mut moment = Vector3::zeros();
        for (i, (p, f)) in body_positions.iter().zip(rotors).enumerate() {
            let rotor_number = i as i32 + 1;
            let tau = (-1f64).powi(rotor_number) * v.torque_coeff * f;
            force += b3 * *f;
            moment += (r * p).cross(&(b3 * *f)) + b3 * tau;
        }
        Wrench { thrust: force.dot(&b3), moment: r.transpose() * moment }
    }

    fn close(a: &Wrench, b: &Wrench, tol: f64) -> bool {
        (a.thrust - b.thrust).abs() < tol && (a.moment - b.moment).norm() < tol
    }

    #[test]
    fn allocation_matches_the_moments_of_the_rotor_forces() {
        let v = vehicle();
        let mixer = Mixer::new(&v);
        let r = so3_exp(&Vector3::new(0.4, -1.1, 2.3));
        for rotors in [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [3.0, 7.5, 1.2, 9.9],
        ] {
            let expected = wrench_from_forces(&v, &r, &rotors);
            let got = mixer.wrench(&rotors);
            assert!(close(&got, &expected, 1e-13), "rotors {rotors:?}: {got:?} vs {expected:?}");
        }
    }

    #[test]
    fn allocation_is_the_matrix_spec_states() {
        let v = vehicle();
        let (d, c) = (v.arm, v.torque_coeff);
        #[rustfmt::skip]
        let spec = Matrix4::new(
            1.0, 1.0, 1.0, 1.0,
            0.0, d, 0.0, -d,
            -d, 0.0, d, 0.0,
            -c, c, -c, c,
        );
        assert!((Mixer::new(&v).allocation - spec).norm() < 1e-15);
    }

    #[test]
    fn round_trip_when_nothing_saturates() {
        let mixer = Mixer::new(&vehicle());
        let command = Wrench { thrust: 45.0, moment: Vector3::new(0.8, -0.6, 0.01) };
        let rotors = mixer.rotor_thrusts(&command);
        assert!(rotors.iter().all(|&f| f > 0.0 && f < mixer.rotor_limit()), "{rotors:?}");
        assert!(close(&mixer.wrench(&rotors), &command, 1e-12));
        let act = mixer.apply(&command);
        assert!(!act.saturated);
        assert_eq!(act.rotors, rotors);
        assert!(close(&act.applied, &command, 1e-12));
    }

    #[test]
    fn hover_splits_the_weight_evenly() {
        let v = vehicle();
        let weight = v.mass * swarm_common::GRAVITY;
        let rotors = Mixer::new(&v).rotor_thrusts(&Wrench { thrust: weight, moment: Vector3::zeros() });
        for f in rotors {
            assert!((f - weight / 4.0).abs() < 1e-12);
        }
    }

    #[test]
    fn saturation_clamps_and_applied_is_what_the_clamped_rotors_produce() {
        let v = vehicle();
        let mixer = Mixer::new(&v);
        let limit = mixer.rotor_limit();
        assert!((limit - 2.5 * v.mass * swarm_common::GRAVITY / 4.0).abs() < 1e-12);
        // A large roll moment needs f4 < 0 and f2 above the limit.
        let command = Wrench { thrust: 60.0, moment: Vector3::new(20.0, 0.0, 0.0) };
        let wanted = mixer.rotor_thrusts(&command);
        assert!(wanted[1] > limit && wanted[3] < 0.0, "{wanted:?}");
        let act = mixer.apply(&command);
        assert!(act.saturated);
        assert_eq!(act.rotors, [wanted[0], limit, wanted[2], 0.0]);
        let produced = wrench_from_forces(&v, &Matrix3::identity(), &act.rotors);
        assert!(close(&act.applied, &produced, 1e-12), "{:?} vs {produced:?}", act.applied);
        assert!(act.applied.moment.x < command.moment.x);
    }

    /// A roll moment so large for its thrust that rotor 4 must push backwards.
    fn needs_a_reversed_rotor() -> Wrench {
        Wrench { thrust: 10.0, moment: Vector3::new(20.0, 0.0, 0.0) }
    }

    #[test]
    fn without_an_upper_limit_rotors_still_clamp_at_zero_unless_reversible() {
        let v = VehicleParams { max_rotor_thrust: Some(f64::INFINITY), ..vehicle() };
        let mixer = Mixer::new(&v);
        let big = Wrench { thrust: 1e4, moment: Vector3::new(1.0, 2.0, 0.5) };
        let act = mixer.apply(&big);
        assert!(!act.saturated && !act.reversed);
        assert_eq!(act.applied, big);

        let command = needs_a_reversed_rotor();
        let wanted = mixer.rotor_thrusts(&command);
        assert!(wanted[3] < 0.0 && wanted[..3].iter().all(|&f| f >= 0.0), "{wanted:?}");
        let act = mixer.apply(&command);
        assert!(act.saturated, "a negative thrust asked for is a saturation");
        assert!(!act.reversed);
        assert_eq!(act.rotors, [wanted[0], wanted[1], wanted[2], 0.0]);
        assert!(close(&act.applied, &wrench_from_forces(&v, &Matrix3::identity(), &act.rotors), 1e-12));
        assert!(act.applied.moment.x < command.moment.x);

        let upside_down = Wrench { thrust: -v.mass * swarm_common::GRAVITY, moment: Vector3::new(0.1, 0.0, 0.0) };
        let act = mixer.apply(&upside_down);
        assert!(act.saturated && !act.reversed);
        assert_eq!(act.rotors, [0.0; 4]);
        assert_eq!(act.applied, Wrench::ZERO, "all four clamp to zero: no thrust and no moment");
    }

    #[test]
    fn reversible_rotors_without_a_limit_produce_negative_thrust_exactly() {
        let v = VehicleParams { max_rotor_thrust: Some(f64::INFINITY), reversible_rotors: true, ..vehicle() };
        let mixer = Mixer::new(&v);
        let command = needs_a_reversed_rotor();
        let act = mixer.apply(&command);
        assert!(!act.saturated && act.reversed);
        assert_eq!(act.applied, command);
        assert!(act.rotors[3] < 0.0, "{:?}", act.rotors);
        let pushing_down = Wrench { thrust: -1.0, moment: Vector3::new(0.1, 0.0, 0.0) };
        let act = mixer.apply(&pushing_down);
        assert!(!act.saturated && act.reversed);
        assert_eq!(act.applied, pushing_down);
        assert!(close(&mixer.wrench(&act.rotors), &pushing_down, 1e-12));
        let hover = Wrench { thrust: v.mass * swarm_common::GRAVITY, moment: Vector3::zeros() };
        assert!(!mixer.apply(&hover).reversed, "nothing reverses when nothing needs to");
    }

    #[test]
    fn reversible_rotors_with_a_limit_clamp_at_minus_the_limit() {
        let v = VehicleParams { reversible_rotors: true, ..vehicle() };
        let mixer = Mixer::new(&v);
        let limit = mixer.rotor_limit();
        let command = Wrench { thrust: 0.0, moment: Vector3::new(40.0, 0.0, 0.0) };
        let wanted = mixer.rotor_thrusts(&command);
        assert!(wanted[3] < -limit && wanted[1] > limit, "{wanted:?}");
        let act = mixer.apply(&command);
        assert!(act.saturated && act.reversed);
        assert_eq!(act.rotors, [wanted[0], limit, wanted[2], -limit]);
        assert!(close(&act.applied, &wrench_from_forces(&v, &Matrix3::identity(), &act.rotors), 1e-12));
    }

    #[test]
    fn a_nan_command_is_not_turned_into_a_plausible_wrench() {
        let act = Mixer::new(&vehicle()).apply(&Wrench { thrust: 40.0, moment: Vector3::new(f64::NAN, 0.0, 0.0) });
        assert!(!act.applied.is_finite());
    }
}
