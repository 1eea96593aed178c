//! The controller's tests that need no plant: the hover command, the feed-forward switched off,
//! and degenerate inputs. Everything flown in closed loop (step responses, Lee 2010's two cases,
//! rotor saturation, the analytic feed-forward against finite differences along a flight) runs on
//! the world's plant, in `world/tests/controller.rs`.

mod degenerate;
mod feed_forward;
mod hover;

use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector3};

use super::Setpoint;

/// The frame change between Lee 2010's z-down world and the z-up one of docs/model.md §1: a
/// rotation by π about e1, D = diag(1, −1, −1). Vectors map as D v, attitudes as D R D (body
/// frames flip the same way: b1 forward stays, b2 right becomes left, b3 down becomes up).
fn z_down_to_up() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
}

/// A z-down set-point mapped to z-up: every vector (position, its four derivatives, the heading
/// and its two derivatives) is multiplied by D.
fn to_z_up(sp: &Setpoint) -> Setpoint {
    let d = z_down_to_up();
    Setpoint {
        x: d * sp.x,
        v: d * sp.v,
        a: d * sp.a,
        jerk: d * sp.jerk,
        snap: d * sp.snap,
        b1d: d * sp.b1d,
        b1d_dot: d * sp.b1d_dot,
        b1d_ddot: d * sp.b1d_ddot,
    }
}

/// Lee 2010 case (i), as published (z down): x_d = [0.4 t, 0.4 sin πt, 0.6 cos πt],
/// b1d = [cos πt, sin πt, 0], with the exact derivatives.
fn lee_helix_z_down(t: f64) -> Setpoint {
    let w = PI;
    let (s, c) = (w * t).sin_cos();
    let (w2, w3, w4) = (w * w, w * w * w, w * w * w * w);
    Setpoint {
        x: Vector3::new(0.4 * t, 0.4 * s, 0.6 * c),
        v: Vector3::new(0.4, 0.4 * w * c, -0.6 * w * s),
        a: Vector3::new(0.0, -0.4 * w2 * s, -0.6 * w2 * c),
        jerk: Vector3::new(0.0, -0.4 * w3 * c, 0.6 * w3 * s),
        snap: Vector3::new(0.0, 0.4 * w4 * s, 0.6 * w4 * c),
        b1d: Vector3::new(c, s, 0.0),
        b1d_dot: Vector3::new(-w * s, w * c, 0.0),
        b1d_ddot: Vector3::new(-w2 * c, -w2 * s, 0.0),
    }
}

/// Lee 2010 case (i) in the z-up world.
fn lee_helix(t: f64) -> Setpoint {
    to_z_up(&lee_helix_z_down(t))
}
