//! The geometric tracking controller of Lee, Leok & McClamroch, "Geometric tracking control of
//! a quadrotor UAV on SE(3)" (CDC 2010, arXiv 1003.2005), position-controlled flight mode,
//! written in the z-up world frame (docs/model.md §1, §6):
//!
//! ```text
//! e_x = x − x_d    e_v = v − ẋ_d    F_d = −k_x e_x − k_v e_v + m g e3 + m ẍ_d    f = F_d · R e3
//! b3c = F_d/‖F_d‖  b2c = (b3c × b1d)/‖b3c × b1d‖  b1c = b2c × b3c  Rc = [b1c b2c b3c]
//! e_R = ½ (Rcᵀ R − Rᵀ Rc)^∨    e_Ω = Ω − Rᵀ Rc Ωc
//! M = −k_R e_R − k_Ω e_Ω + Ω × JΩ − J (Ω̂ Rᵀ Rc Ωc − Rᵀ Rc Ω̇c)
//! ```
//!
//! # The feed-forward Ωc, Ω̇c
//! Ωc = (Rcᵀ Ṙc)^∨ and Ω̇c = (Rcᵀ R̈c − Ω̂c²)^∨ are computed in closed form, as Lee 2010 and the
//! FDCL reference implementation (fdcl-uav) do, by differentiating F_d twice along the model:
//!
//! ```text
//! a  = −g e3 + (f/m) R e3                      (predicted acceleration; ė_v = a − ẍ_d)
//! Ḟ_d = −k_x e_v − k_v (a − ẍ_d) + m x_d⁽³⁾
//! ḟ  = Ḟ_d · R e3 + F_d · R Ω̂ e3
//! ȧ  = (ḟ R e3 + f R Ω̂ e3)/m                     (predicted jerk; ë_v = ȧ − x_d⁽³⁾)
//! F̈_d = −k_x (a − ẍ_d) − k_v (ȧ − x_d⁽³⁾) + m x_d⁽⁴⁾
//! ```
//!
//! then b3c, b2c (unit vectors, see [`unit_vector`]) and b1c and their derivatives follow by the
//! product rule, with ḃ1d and b̈1d from the set-point. F̈_d contains the vehicle's jerk but not
//! its snap, so f̈ and Ω̇ never appear: nothing is neglected beyond the prediction itself, which
//! assumes the commanded thrust is what acts (no rotor saturation, no disturbance, the law
//! applied continuously). Under the 100 Hz zero-order hold of the real system the values are
//! those of the continuous law at the tick instant. [`FeedForward::Off`] sets Ωc = Ω̇c = 0, the
//! "drop it" variant, so that tests can show what the feed-forward buys.
//!
//! # Integral action and yaw limiting
//! [`Controller::update_integral`] adds the integral terms of [`Integral`] (docs/model.md §9) to
//! F_d and M, and counts the integral's bias as a known push in the predicted acceleration; the
//! stateless [`Controller::update`] is the law above exactly. [`limit_yaw`] lowers a command's yaw
//! moment to what the rotors can give beside its thrust, roll and pitch.
//!
//! # Degenerate inputs
//! - **Free-fall set-point** (‖F_d‖ < 10⁻⁶ m g, e.g. ẍ_d = −g e3 on the trajectory): the thrust
//!   direction is undefined, so b3c is the current body axis R e3 with zero derivatives: the
//!   controller keeps the attitude and commands f = F_d · R e3 ≈ 0.
//! - **Heading parallel to the thrust axis** (‖b3c × b1d‖ ≤ 10⁻³; b1d is meant to be a unit
//!   vector): the projection is undefined, so the current nose direction R e1 is projected
//!   instead, frozen (zero derivatives), which asks for no yaw motion; should that be parallel to
//!   b3c as well, the world axis least aligned with b3c is used. Near these thresholds Ωc and Ω̇c
//!   grow like 1/‖·‖ and 1/‖·‖², large but finite; the fallback only avoids the division by zero.
//! - **Non-finite state or set-point**: nothing can be computed; the output carries a zero
//!   wrench and NaN in every diagnostic field, so a caller that logs it sees the fault.
//! - **Finite inputs so large that the arithmetic overflows**: the wrench is replaced by zero,
//!   the diagnostic fields are left as computed. The controller never panics.

mod integral;
mod setpoint;
mod unit_vector;
mod yaw_limit;

#[cfg(test)]
mod tests;

pub use integral::{Bias, Integral, INTEGRATE_BELOW_SPEED};
pub use setpoint::Setpoint;
pub use yaw_limit::limit_yaw;

use crate::geometry::{attitude_error, hat, vee};
use crate::params::{ControllerGains, VehicleParams};
use crate::state::{RigidBodyState, Wrench};
use crate::GRAVITY;
use nalgebra::{Matrix3, Vector3};

use unit_vector::UnitVector;

/// Below this fraction of the weight m g, ‖F_d‖ counts as a free-fall set-point.
const FREE_FALL_FRACTION: f64 = 1e-6;

/// Below this ‖b3c × h‖ a heading h counts as parallel to the thrust axis (≈ 0.06°).
const HEADING_EPS: f64 = 1e-3;

/// Whether the attitude loop gets the analytic Ωc, Ω̇c or none at all.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FeedForward {
    /// Ωc and Ω̇c from the derivatives of F_d and b1d (Lee 2010). The default.
    #[default]
    Analytic,
    /// Ωc = Ω̇c = 0: the attitude loop regulates to a Rc it treats as constant.
    Off,
}

/// The command and everything a log or a test wants to see about how it was obtained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Collective thrust f [N] and body moment M [N·m] to command.
    pub wrench: Wrench,
    /// Position error e_x = x − x_d [m].
    pub e_x: Vector3<f64>,
    /// Velocity error e_v = v − ẋ_d [m/s].
    pub e_v: Vector3<f64>,
    /// Attitude error e_R = ½ (Rcᵀ R − Rᵀ Rc)^∨ [-].
    pub e_r: Vector3<f64>,
    /// Angular-velocity error e_Ω = Ω − Rᵀ Rc Ωc [rad/s].
    pub e_omega: Vector3<f64>,
    /// Attitude error function Ψ = ½ tr(I − Rcᵀ R) ∈ [0, 2].
    pub psi: f64,
    /// Commanded attitude Rc = [b1c b2c b3c].
    pub rc: Matrix3<f64>,
    /// Commanded angular velocity Ωc [rad/s] (zero with [`FeedForward::Off`]).
    pub omega_c: Vector3<f64>,
    /// Commanded angular acceleration Ω̇c [rad/s²] (zero with [`FeedForward::Off`]).
    pub omega_c_dot: Vector3<f64>,
}

impl ControlOutput {
    /// Zero wrench, NaN diagnostics: the answer to an input nothing can be computed from.
    fn undefined() -> Self {
        let nan = Vector3::repeat(f64::NAN);
        Self {
            wrench: Wrench::ZERO,
            e_x: nan,
            e_v: nan,
            e_r: nan,
            e_omega: nan,
            psi: f64::NAN,
            rc: Matrix3::repeat(f64::NAN),
            omega_c: nan,
            omega_c_dot: nan,
        }
    }
}

/// The geometric controller of one vehicle: its mass, inertia and gains, fixed at construction.
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    mass: f64,
    inertia: Matrix3<f64>,
    kx: f64,
    kv: f64,
    k_r: f64,
    k_omega: f64,
    feed_forward: FeedForward,
}

/// Rc with its first two time derivatives.
struct CommandedAttitude {
    rc: Matrix3<f64>,
    rc_dot: Matrix3<f64>,
    rc_ddot: Matrix3<f64>,
}

impl Controller {
    /// A controller for `vehicle` with `gains`, analytic feed-forward on. The gains' `heading`
    /// is not used here: the desired heading travels in each [`Setpoint`].
    pub fn new(vehicle: &VehicleParams, gains: &ControllerGains) -> Self {
        Self {
            mass: vehicle.mass,
            inertia: vehicle.inertia_matrix(),
            kx: gains.kx,
            kv: gains.kv,
            k_r: gains.k_r,
            k_omega: gains.k_omega,
            feed_forward: FeedForward::Analytic,
        }
    }

    /// The same controller with the attitude feed-forward switched as given.
    pub fn with_feed_forward(self, feed_forward: FeedForward) -> Self {
        Self { feed_forward, ..self }
    }

    /// The command for `state` tracking `sp` (see the module doc for degenerate inputs).
    pub fn update(&self, state: &RigidBodyState, sp: &Setpoint) -> ControlOutput {
        self.checked(state, sp, None)
    }

    /// [`Controller::update`] with integral action: the command with `integral`'s bias added,
    /// after which `integral` is advanced by one control period `dt` [s] (integral.rs).
    pub fn update_integral(
        &self,
        state: &RigidBodyState,
        sp: &Setpoint,
        integral: &mut Integral,
        dt: f64,
    ) -> ControlOutput {
        let out = self.checked(state, sp, Some(&integral.bias()));
        integral.integrate(&out.e_x, &out.e_v, &out.e_r, sp, dt);
        out
    }

    fn checked(&self, state: &RigidBodyState, sp: &Setpoint, bias: Option<&Bias>) -> ControlOutput {
        if !state.is_finite() || !sp.is_finite() {
            return ControlOutput::undefined();
        }
        let out = self.track(state, sp, bias);
        if out.wrench.is_finite() {
            out
        } else {
            ControlOutput { wrench: Wrench::ZERO, ..out }
        }
    }

    fn track(&self, s: &RigidBodyState, sp: &Setpoint, bias: Option<&Bias>) -> ControlOutput {
        let m = self.mass;
        let e3 = Vector3::z();
        let b3 = s.r * e3;
        let b3_dot = s.r * s.omega.cross(&e3);

        let e_x = s.x - sp.x;
        let e_v = s.v - sp.v;
        let mut force = -self.kx * e_x - self.kv * e_v + m * (GRAVITY * e3 + sp.a);
        if let Some(b) = bias {
            force += b.force;
        }
        let thrust = force.dot(&b3);

        // The predicted acceleration. With integral action its bias is the controller's estimate
        // of the push that acts besides the rotors (−bias), and the prediction counts it.
        let mut e_a = -GRAVITY * e3 + b3 * (thrust / m) - sp.a;
        if let Some(b) = bias {
            e_a -= b.force / m;
        }
        let force_dot = -self.kx * e_v - self.kv * e_a + m * sp.jerk;
        let thrust_dot = force_dot.dot(&b3) + force.dot(&b3_dot);
        let e_j = (b3 * thrust_dot + b3_dot * thrust) / m - sp.jerk;
        let force_ddot = -self.kx * e_a - self.kv * e_j + m * sp.snap;

        let b3c = if force.norm() >= FREE_FALL_FRACTION * m * GRAVITY {
            UnitVector::of(&force, &force_dot, &force_ddot)
        } else {
            frozen(b3.try_normalize(f64::MIN_POSITIVE).unwrap_or(e3))
        };
        let cmd = commanded_attitude(&b3c, &heading(&b3c.u, sp, &s.r));
        let rc = cmd.rc;

        let (omega_c, omega_c_dot) = match self.feed_forward {
            FeedForward::Analytic => {
                let omega_c = vee(&(rc.transpose() * cmd.rc_dot));
                let w = hat(&omega_c);
                (omega_c, vee(&(rc.transpose() * cmd.rc_ddot - w * w)))
            }
            FeedForward::Off => (Vector3::zeros(), Vector3::zeros()),
        };

        let rt_rc = s.r.transpose() * rc;
        let e_r = 0.5 * vee(&(rc.transpose() * s.r - rt_rc));
        let omega_c_body = rt_rc * omega_c;
        let e_omega = s.omega - omega_c_body;
        let j = &self.inertia;
        let mut moment = -self.k_r * e_r - self.k_omega * e_omega + s.omega.cross(&(j * s.omega))
            - j * (s.omega.cross(&omega_c_body) - rt_rc * omega_c_dot);
        if let Some(b) = bias {
            moment += b.moment;
        }

        ControlOutput {
            wrench: Wrench { thrust, moment },
            e_x,
            e_v,
            e_r,
            e_omega,
            psi: attitude_error(&rc, &s.r),
            rc,
            omega_c,
            omega_c_dot,
        }
    }
}

/// A unit vector held still: the derivatives of a fallback direction.
fn frozen(u: Vector3<f64>) -> UnitVector {
    UnitVector { u, u_dot: Vector3::zeros(), u_ddot: Vector3::zeros() }
}

/// A heading vector h (not necessarily unit) with its first two derivatives.
struct Heading {
    h: Vector3<f64>,
    h_dot: Vector3<f64>,
    h_ddot: Vector3<f64>,
}

/// The heading projected onto the plane normal to `b3c`: the set-point's b1d with its
/// derivatives when it is not parallel to `b3c`, else a frozen fallback (module doc).
fn heading(b3c: &Vector3<f64>, sp: &Setpoint, r: &Matrix3<f64>) -> Heading {
    let projectable = |h: &Vector3<f64>| b3c.cross(h).norm() > HEADING_EPS;
    if projectable(&sp.b1d) {
        return Heading { h: sp.b1d, h_dot: sp.b1d_dot, h_ddot: sp.b1d_ddot };
    }
    let nose = r * Vector3::x();
    let h = if projectable(&nose) {
        nose
    } else {
        let k = b3c.abs().imin();
        Vector3::ith(k, 1.0)
    };
    Heading { h, h_dot: Vector3::zeros(), h_ddot: Vector3::zeros() }
}

/// Rc = [b2c × b3c, b2c, b3c] with b2c = (b3c × h)/‖b3c × h‖, and its derivatives.
fn commanded_attitude(b3c: &UnitVector, h: &Heading) -> CommandedAttitude {
    let (b3, b3_dot, b3_ddot) = (&b3c.u, &b3c.u_dot, &b3c.u_ddot);
    let a2 = b3.cross(&h.h);
    let a2_dot = b3_dot.cross(&h.h) + b3.cross(&h.h_dot);
    let a2_ddot = b3_ddot.cross(&h.h) + 2.0 * b3_dot.cross(&h.h_dot) + b3.cross(&h.h_ddot);
    let b2c = UnitVector::of(&a2, &a2_dot, &a2_ddot);
    let (b2, b2_dot, b2_ddot) = (&b2c.u, &b2c.u_dot, &b2c.u_ddot);
    let b1 = b2.cross(b3);
    let b1_dot = b2_dot.cross(b3) + b2.cross(b3_dot);
    let b1_ddot = b2_ddot.cross(b3) + 2.0 * b2_dot.cross(b3_dot) + b2.cross(b3_ddot);
    CommandedAttitude {
        rc: Matrix3::from_columns(&[b1, *b2, *b3]),
        rc_dot: Matrix3::from_columns(&[b1_dot, *b2_dot, *b3_dot]),
        rc_ddot: Matrix3::from_columns(&[b1_ddot, *b2_ddot, *b3_ddot]),
    }
}
