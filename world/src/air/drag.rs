//! Aerodynamic drag of the airframe (docs/model.md §8.1): a bluff body with its own drag area
//! along each body axis,
//!
//! ```text
//! u = Rᵀ (v − w)          F = −½ ρ ‖u‖ R (C_D·A ⊙ u)
//! ```
//!
//! with v the UAV's velocity, w the air's (wind and downwash), ρ the air density and C_D·A the
//! drag areas along b1, b2, b3. The force acts at the centre of mass: it adds no moment. Rotor
//! drag (the blades' induced drag, linear in u) and changes of the rotors' thrust with the inflow
//! are not modelled.

use nalgebra::{Matrix3, Vector3};

/// The drag of one airframe in air of one density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drag {
    /// ½ ρ C_D·A along b1, b2, b3 [kg/m].
    half_rho_area: Vector3<f64>,
}

impl Drag {
    /// Drag areas `area` [m²] along the body axes in air of `density` [kg/m³].
    pub fn new(area: [f64; 3], density: f64) -> Self {
        Self { half_rho_area: Vector3::from(area) * (0.5 * density) }
    }

    /// The drag force [N] in the world frame on a body of attitude `r` moving at `v` [m/s]
    /// through air moving at `air` [m/s].
    #[inline]
    pub fn force(&self, r: &Matrix3<f64>, v: &Vector3<f64>, air: &Vector3<f64>) -> Vector3<f64> {
        let u = r.transpose() * (v - air);
        -(r * self.half_rho_area.component_mul(&u)) * u.norm()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_common::geometry::so3_exp;

    #[test]
    fn a_level_body_in_a_head_wind_feels_half_rho_cda_v_squared_downwind() {
        let drag = Drag::new([0.06, 0.06, 0.10], 1.225);
        let f = drag.force(&Matrix3::identity(), &Vector3::zeros(), &Vector3::new(4.0, 0.0, 0.0));
        // ½ · 1.225 · 0.06 · 4² = 0.588 N along the wind.
        assert!((f - Vector3::new(0.588, 0.0, 0.0)).norm() < 1e-12, "{f}");
        // Flying at 4 m/s through still air: the same force against the motion.
        let g = drag.force(&Matrix3::identity(), &Vector3::new(-4.0, 0.0, 0.0), &Vector3::zeros());
        assert!((g - f).norm() < 1e-12, "{g}");
        // Falling air from above: ½ · 1.225 · 0.10 · 15² = 13.78 N down.
        let d = drag.force(&Matrix3::identity(), &Vector3::zeros(), &Vector3::new(0.0, 0.0, -15.0));
        assert!((d - Vector3::new(0.0, 0.0, -13.78125)).norm() < 1e-12, "{d}");
    }

    #[test]
    fn the_drag_areas_turn_with_the_body() {
        // Yawed 90°: the wind along world x meets the body's b2 face, pitched 90°: its b3 face.
        let drag = Drag::new([0.02, 0.06, 0.10], 1.0);
        let wind = Vector3::new(2.0, 0.0, 0.0);
        let yawed = so3_exp(&Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        let f = drag.force(&yawed, &Vector3::zeros(), &wind);
        assert!((f - Vector3::new(0.5 * 0.06 * 4.0, 0.0, 0.0)).norm() < 1e-12, "{f}");
        let pitched = so3_exp(&Vector3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0));
        let g = drag.force(&pitched, &Vector3::zeros(), &wind);
        assert!((g - Vector3::new(0.5 * 0.10 * 4.0, 0.0, 0.0)).norm() < 1e-12, "{g}");
        // At 45° between two faces of different area the force is not along the wind.
        let skew = drag.force(&Matrix3::identity(), &Vector3::zeros(), &Vector3::new(1.0, 1.0, 0.0));
        assert!(skew.y > skew.x * 2.9, "{skew}");
    }

    #[test]
    fn no_relative_motion_no_drag() {
        let drag = Drag::new([0.06, 0.06, 0.10], 1.225);
        let v = Vector3::new(1.0, -2.0, 0.5);
        assert_eq!(drag.force(&so3_exp(&Vector3::new(0.3, 0.1, -0.2)), &v, &v), Vector3::zeros());
    }
}
