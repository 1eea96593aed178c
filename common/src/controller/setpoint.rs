//! What the controller tracks: a desired position with four derivatives and a desired
//! heading with two (docs/model.md §6).

use nalgebra::Vector3;

/// A point of the desired trajectory x_d(t), b1d(t) in the world frame (z up).
///
/// The controller needs x_d up to the fourth derivative because Ω̇c, the feed-forward of the
/// attitude loop, is the second derivative of an expression that already contains ẍ_d.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// Desired position x_d [m].
    pub x: Vector3<f64>,
    /// ẋ_d [m/s].
    pub v: Vector3<f64>,
    /// ẍ_d [m/s²].
    pub a: Vector3<f64>,
    /// x_d⁽³⁾ [m/s³].
    pub jerk: Vector3<f64>,
    /// x_d⁽⁴⁾ [m/s⁴].
    pub snap: Vector3<f64>,
    /// Desired heading b1d, a unit vector that should not be parallel to the thrust axis;
    /// only its projection on the plane normal to b3c matters.
    pub b1d: Vector3<f64>,
    /// ḃ1d [1/s].
    pub b1d_dot: Vector3<f64>,
    /// b̈1d [1/s²].
    pub b1d_ddot: Vector3<f64>,
}

impl Setpoint {
    /// Hover at `x` with heading `b1d`: every derivative zero. This is what a grid move
    /// commands: the next cell's centre, held until the UAV has arrived.
    pub fn hold(x: Vector3<f64>, b1d: Vector3<f64>) -> Self {
        Self {
            x,
            v: Vector3::zeros(),
            a: Vector3::zeros(),
            jerk: Vector3::zeros(),
            snap: Vector3::zeros(),
            b1d,
            b1d_dot: Vector3::zeros(),
            b1d_ddot: Vector3::zeros(),
        }
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        [self.x, self.v, self.a, self.jerk, self.snap, self.b1d, self.b1d_dot, self.b1d_ddot]
            .iter()
            .all(|w| w.iter().all(|c| c.is_finite()))
    }
}
