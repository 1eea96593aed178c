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
//! with e_i the offset decays to zero. Two anti-windup measures keep a large transient (the
//! stop motion's one-cell step of the set-point) from winding the integral up:
//! - **conditional integration**: e_i grows only while ‖e_v‖ ≤ [`INTEGRATE_BELOW_SPEED`], i.e.
//!   when the UAV holds still relative to its set-point, which is when a steady offset shows;
//! - **clamping**: ‖k_i e_i‖ ≤ `ki_limit` and ‖k_I e_I‖ ≤ `kI_limit`; at the bound the integral
//!   keeps its direction and stops growing.
//!
//! The integrals are advanced after each command by one control period (forward Euler), and
//! treated as constant in the feed-forward Ωc, Ω̇c (they change by at most k_i·0.1 m/s·dt per
//! tick). The state lives with the caller: [`Integral`] is plain data, one per UAV.

use nalgebra::Vector3;

use crate::params::ControllerGains;

/// The position integral grows only while the velocity error is at most this [m/s]: the speed
/// below which a UAV counts as settled in a cell.
pub const INTEGRATE_BELOW_SPEED: f64 = crate::params::SimParams::ARRIVE_SPEED;

/// The integral terms of one UAV's controller: gains and accumulated errors.
#[derive(Debug, Clone, PartialEq)]
pub struct Integral {
    ki: f64,
    ki_limit: f64,
    k_i_r: f64,
    k_i_r_limit: f64,
    /// e_i = ∫ e_x dt [m·s].
    position: Vector3<f64>,
    /// e_I = ∫ e_R dt [s].
    attitude: Vector3<f64>,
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
    /// Zero integrals with the gains of `gains` (`ki`, `ki_limit`, `kI`, `kI_limit`).
    pub fn new(gains: &ControllerGains) -> Self {
        Self {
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

    /// Advances both integrals by `dt` [s] with the errors of the command just computed:
    /// e_x [m], e_v [m/s], e_R [-]. Non-finite errors leave them as they are.
    pub fn integrate(&mut self, e_x: &Vector3<f64>, e_v: &Vector3<f64>, e_r: &Vector3<f64>, dt: f64) {
        let finite = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
        if !(finite(e_x) && finite(e_v) && finite(e_r)) {
            return;
        }
        if e_v.norm() <= INTEGRATE_BELOW_SPEED {
            self.position = clamp(self.position + e_x * dt, self.ki, self.ki_limit);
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

    #[test]
    fn the_integrals_accumulate_the_errors_and_bias_against_them() {
        let mut i = Integral::new(&gains());
        let e_x = Vector3::new(0.01, -0.02, 0.0);
        let e_r = Vector3::new(0.0, 0.001, 0.0);
        for _ in 0..10 {
            i.integrate(&e_x, &Vector3::zeros(), &e_r, 0.01);
        }
        let (p, a) = i.errors();
        assert!((p - e_x * 0.1).norm() < 1e-15, "{p}");
        assert!((a - e_r * 0.1).norm() < 1e-15, "{a}");
        let b = i.bias();
        assert!((b.force + 4.0 * e_x * 0.1).norm() < 1e-15, "{}", b.force);
        assert!((b.moment + 1.0 * e_r * 0.1).norm() < 1e-15, "{}", b.moment);
    }

    #[test]
    fn the_position_integral_waits_while_the_uav_moves() {
        let mut i = Integral::new(&gains());
        let e_x = Vector3::new(0.5, 0.0, 0.0);
        i.integrate(&e_x, &Vector3::new(0.0, INTEGRATE_BELOW_SPEED * 1.01, 0.0), &Vector3::zeros(), 0.01);
        assert_eq!(i.errors().0, Vector3::zeros(), "moving: no integration");
        i.integrate(&e_x, &Vector3::new(0.0, INTEGRATE_BELOW_SPEED, 0.0), &Vector3::zeros(), 0.01);
        assert_eq!(i.errors().0, e_x * 0.01, "at the threshold it integrates");
    }

    #[test]
    fn both_integrals_stop_at_their_limits_and_keep_their_direction() {
        let mut i = Integral::new(&gains());
        let e_x = Vector3::new(3.0, 4.0, 0.0);
        let e_r = Vector3::new(0.0, 0.0, -1.0);
        for _ in 0..1000 {
            i.integrate(&e_x, &Vector3::zeros(), &e_r, 0.01);
        }
        let b = i.bias();
        assert!((b.force.norm() - 2.0).abs() < 1e-12, "{}", b.force.norm());
        assert!((b.force.normalize() + e_x.normalize()).norm() < 1e-12);
        assert!((b.moment.norm() - 0.1).abs() < 1e-12, "{}", b.moment.norm());
        assert!((b.moment.normalize() + e_r).norm() < 1e-12);
        // An error the other way unwinds it at once.
        i.integrate(&-e_x, &Vector3::zeros(), &Vector3::zeros(), 0.01);
        assert!(i.bias().force.norm() < 2.0 - 0.1);
    }

    #[test]
    fn non_finite_errors_leave_the_integrals_alone() {
        let mut i = Integral::new(&gains());
        i.integrate(&Vector3::new(0.1, 0.0, 0.0), &Vector3::zeros(), &Vector3::zeros(), 0.01);
        let before = i.clone();
        let nan = Vector3::new(f64::NAN, 0.0, 0.0);
        i.integrate(&nan, &Vector3::zeros(), &Vector3::zeros(), 0.01);
        i.integrate(&Vector3::zeros(), &nan, &Vector3::zeros(), 0.01);
        i.integrate(&Vector3::zeros(), &Vector3::zeros(), &nan, 0.01);
        assert_eq!(i, before);
    }

    #[test]
    fn a_zero_gain_never_clamps() {
        let mut i = Integral::new(&ControllerGains { ki: 0.0, ..gains() });
        i.integrate(&Vector3::new(1e6, 0.0, 0.0), &Vector3::zeros(), &Vector3::zeros(), 1.0);
        assert_eq!(i.errors().0, Vector3::new(1e6, 0.0, 0.0));
        assert_eq!(i.bias().force, Vector3::new(-0.0, 0.0, 0.0));
    }
}
