//! The rigid-body state of one UAV and the command an agent sends for it.

use nalgebra::{Matrix3, Vector3};

/// State of one rigid body in the world frame (z up, docs/model.md §1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBodyState {
    /// Position of the centre of mass x [m].
    pub x: Vector3<f64>,
    /// Velocity v [m/s].
    pub v: Vector3<f64>,
    /// Attitude R ∈ SO(3), body to world.
    pub r: Matrix3<f64>,
    /// Body angular velocity Ω [rad/s].
    pub omega: Vector3<f64>,
}

impl RigidBodyState {
    /// At rest at `x`, level (R = I).
    pub fn at_rest(x: Vector3<f64>) -> Self {
        Self { x, v: Vector3::zeros(), r: Matrix3::identity(), omega: Vector3::zeros() }
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        // Four plain loops: a chain of the four iterators does not vectorise and showed in profiles.
        let finite = |c: &[f64]| c.iter().all(|c| c.is_finite());
        finite(self.x.as_slice())
            && finite(self.v.as_slice())
            && finite(self.r.as_slice())
            && finite(self.omega.as_slice())
    }
}

/// Collective thrust f [N] along +b3 and body moment M [N·m]: what an agent commands and,
/// after the rotors' saturation, what the plant receives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wrench {
    pub thrust: f64,
    pub moment: Vector3<f64>,
}

impl Wrench {
    pub const ZERO: Wrench = Wrench { thrust: 0.0, moment: Vector3::new(0.0, 0.0, 0.0) };

    pub fn is_finite(&self) -> bool {
        self.thrust.is_finite() && self.moment.iter().all(|c| c.is_finite())
    }
}
