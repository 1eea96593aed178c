//! The rotor wake of a UAV above another (docs/model.md §8.3).
//!
//! Momentum theory gives a hovering rotor system of thrust T and disc area A an induced velocity
//! v_i = √(T / 2ρA) at the discs and 2 v_i in the far wake, whose momentum flux is T. Below the
//! UAV the wake is taken as a round turbulent jet of Gaussian profile that carries that flux
//! and spreads linearly with depth:
//!
//! ```text
//! w(Δz, s) = w_c(Δz) exp(−s² / b²)      b = b₀ + α Δz      w_c = √(2T / (ρ π b²))
//! ```
//!
//! with Δz > 0 the depth below the upper UAV's centre, s the horizontal distance from its axis,
//! b₀ = √(A/π) (so that w_c = 2 v_i at Δz = 0) and α = 0.113, the 1/e-width spreading rate of a
//! round jet (half-velocity width growing at 0.094 per unit depth: Hussein, Capp & George 1994,
//! as quoted in Pope, Turbulent Flows, 2000, §5.1). The wake is vertical (not bent by the wind or
//! the upper UAV's tilt) and is cut off beyond s = 2b, where it is below 2 % of w_c. The lower
//! UAV feels it as air moving down at w, through its drag (drag.rs).

use nalgebra::Vector3;

/// Spreading rate α of the jet's 1/e radius b per metre of depth.
pub const SPREAD: f64 = 0.113;

/// Beyond this many widths b from the wake's axis the wake is taken as still air.
pub const CUTOFF_WIDTHS: f64 = 2.0;

/// The wake model of one kind of rotor system in air of one density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Downwash {
    /// b₀ = √(A/π) [m].
    b0: f64,
    density: f64,
}

impl Downwash {
    /// Rotors sweeping `disc_area` [m²] in all (> 0), in air of `density` [kg/m³].
    pub fn new(disc_area: f64, density: f64) -> Self {
        Self { b0: (disc_area / std::f64::consts::PI).sqrt(), density }
    }

    /// v_i = √(T / 2ρA) [m/s] of a thrust `thrust` [N].
    pub fn induced_velocity(&self, thrust: f64) -> f64 {
        let area = std::f64::consts::PI * self.b0 * self.b0;
        (thrust.max(0.0) / (2.0 * self.density * area)).sqrt()
    }

    /// The downward air speed [m/s] at `below` in the wake of a UAV at `above` producing
    /// `thrust` [N]; 0 outside the wake (not below, or more than 2b off its axis).
    pub fn speed(&self, above: &Vector3<f64>, thrust: f64, below: &Vector3<f64>) -> f64 {
        let depth = above.z - below.z;
        if !(depth > 0.0) || thrust <= 0.0 {
            return 0.0;
        }
        let b = self.b0 + SPREAD * depth;
        let s2 = (above.xy() - below.xy()).norm_squared();
        if s2 > (CUTOFF_WIDTHS * b).powi(2) {
            return 0.0;
        }
        let centre = (2.0 * thrust / (self.density * std::f64::consts::PI * b * b)).sqrt();
        centre * (-s2 / (b * b)).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default vehicle's hover: T = m g = 4.34 · 9.81 N, four rotors of 0.1 m radius.
    fn default_hover() -> (Downwash, f64) {
        (Downwash::new(4.0 * std::f64::consts::PI * 0.01, 1.225), 4.34 * swarm_common::GRAVITY)
    }

    #[test]
    fn at_the_discs_the_wake_is_twice_the_induced_velocity_of_momentum_theory() {
        let (wake, t) = default_hover();
        // v_i = √(42.575 / (2 · 1.225 · 0.12566)) = 11.76 m/s.
        let vi = wake.induced_velocity(t);
        assert!((vi - 11.759).abs() < 1e-3, "{vi}");
        let at = Vector3::new(5.0, 5.0, 5.0);
        let w = wake.speed(&at, t, &(at - Vector3::new(0.0, 0.0, 1e-12)));
        assert!((w - 2.0 * vi).abs() < 1e-6, "{w}");
    }

    #[test]
    fn one_cell_below_the_wake_matches_the_hand_calculation() {
        let (wake, t) = default_hover();
        let above = Vector3::new(5.5, 5.5, 5.5);
        // b = 0.2 + 0.113 = 0.313 m; w_c = √(2 · 42.575 / (1.225 π 0.313²)) = 15.028 m/s.
        let w = wake.speed(&above, t, &Vector3::new(5.5, 5.5, 4.5));
        assert!((w - 15.028).abs() < 1e-3, "{w}");
        // 0.2 m off the axis: exp(−0.04 / 0.097969) of it.
        let off = wake.speed(&above, t, &Vector3::new(5.7, 5.5, 4.5));
        assert!((off - w * (-0.04f64 / 0.313f64.powi(2)).exp()).abs() < 1e-9, "{off}");
        // Momentum flux ρ ∫ w² dA = ρ w_c² π b² / 2 = T at every depth.
        for depth in [0.5, 1.0, 3.0] {
            let b = 0.2 + SPREAD * depth;
            let wc = wake.speed(&above, t, &(above - Vector3::new(0.0, 0.0, depth)));
            assert!((1.225 * wc * wc * std::f64::consts::PI * b * b / 2.0 - t).abs() < 1e-9);
        }
    }

    #[test]
    fn nothing_outside_the_wake() {
        let (wake, t) = default_hover();
        let above = Vector3::new(5.5, 5.5, 5.5);
        assert_eq!(wake.speed(&above, t, &Vector3::new(5.5, 5.5, 6.5)), 0.0, "above the UAV");
        assert_eq!(wake.speed(&above, t, &Vector3::new(5.5, 5.5, 5.5)), 0.0, "level with it");
        assert_eq!(wake.speed(&above, t, &Vector3::new(6.5, 5.5, 4.5)), 0.0, "a cell aside: 1 m > 2b = 0.63 m");
        assert!(wake.speed(&above, t, &Vector3::new(6.1, 5.5, 4.5)) > 0.0, "0.6 m aside: inside 2b");
        assert_eq!(wake.speed(&above, 0.0, &Vector3::new(5.5, 5.5, 4.5)), 0.0, "no thrust, no wake");
    }
}
