//! A test plant for the controller: the rigid body of docs/model.md §2 integrated by RKMK4 on
//! SO(3), optional per-rotor clamping, and the 100 Hz zero-order-hold loop of the real system.
//!
//! The world crate owns the real integrator; the agent crate must not depend on it, so this
//! compact copy exists only for the controller's closed-loop tests.

use crate::geometry::so3_exp;
use crate::params::{SimParams, VehicleParams};
use crate::state::{RigidBodyState, Wrench};
use crate::GRAVITY;
use nalgebra::{Matrix4, Vector3, Vector4};

use super::{ControlOutput, Controller, Setpoint};

/// The rigid body and its rotors.
pub(super) struct Plant {
    pub state: RigidBodyState,
    mass: f64,
    inertia: Vector3<f64>,
    /// Maps rotor thrusts [f1..f4] to [f, M1, M2, M3] (docs/model.md §3).
    allocation: Matrix4<f64>,
    allocation_inv: Matrix4<f64>,
    rotor_limit: Option<f64>,
}

/// The allocation matrix, derived rather than copied: rotor i sits at p_i (1 on +b1, 2 on +b2,
/// 3 on −b1, 4 on −b2, at distance `arm`), pushes f_i along +b3, and its drag torque is
/// (−1)^i c_τf f_i about b3. Column i is then (1, p_i × e3, (−1)^i c_τf).
pub(super) fn allocation(arm: f64, torque_coeff: f64) -> Matrix4<f64> {
    let positions = [Vector3::x() * arm, Vector3::y() * arm, -Vector3::x() * arm, -Vector3::y() * arm];
    let mut a = Matrix4::zeros();
    for (i, p) in positions.iter().enumerate() {
        let moment = p.cross(&Vector3::z());
        let sign = if (i + 1) % 2 == 0 { 1.0 } else { -1.0 };
        a.set_column(i, &Vector4::new(1.0, moment.x, moment.y, sign * torque_coeff));
    }
    a
}

impl Plant {
    /// The vehicle at `state`, rotors unlimited (Lee 2010's published runs).
    pub fn new(vehicle: &VehicleParams, state: RigidBodyState) -> Self {
        let allocation = allocation(vehicle.arm, vehicle.torque_coeff);
        Self {
            state,
            mass: vehicle.mass,
            inertia: Vector3::from(vehicle.inertia),
            allocation,
            allocation_inv: allocation.try_inverse().expect("the allocation matrix is invertible"),
            rotor_limit: None,
        }
    }

    /// The same plant with each rotor thrust clamped to [0, `max`] N (`max` may be ∞: rotors
    /// that cannot push backwards but have no upper limit).
    pub fn with_rotor_limits(self, max: f64) -> Self {
        Self { rotor_limit: Some(max), ..self }
    }

    /// What the rotors produce for `command`, and whether any of them saturated.
    pub fn produce(&self, command: &Wrench) -> (Wrench, bool) {
        let Some(limit) = self.rotor_limit else { return (*command, false) };
        let demand =
            self.allocation_inv * Vector4::new(command.thrust, command.moment.x, command.moment.y, command.moment.z);
        let rotors = demand.map(|f| f.clamp(0.0, limit));
        let out = self.allocation * rotors;
        (Wrench { thrust: out[0], moment: Vector3::new(out[1], out[2], out[3]) }, rotors != demand)
    }

    /// One RKMK4 step of `dt`: R = R₀ exp(u), u̇ = dexp⁻¹₋ᵤ(Ω) ≈ Ω + ½ u×Ω + u×(u×Ω)/12 (the
    /// truncation is O(u⁴) = O(dt⁴), enough for order four). `wrench` is called once per stage,
    /// in order, at the stage states of times t, t + dt/2, t + dt/2, t + dt: a constant closure
    /// is a zero-order hold, a feedback closure the continuous law.
    pub fn step(&mut self, dt: f64, mut wrench: impl FnMut(&RigidBodyState) -> Wrench) {
        let s0 = self.state;
        let j = self.inertia;
        let (m, e3) = (self.mass, Vector3::z());
        let mut rate = |u: &Vector3<f64>, s: &RigidBodyState| {
            let w = wrench(s);
            let o = s.omega;
            let omega_dot = (w.moment - o.cross(&j.component_mul(&o))).component_div(&j);
            let u_dot = o + 0.5 * u.cross(&o) + u.cross(&u.cross(&o)) / 12.0;
            [s.v, -GRAVITY * e3 + s.r * e3 * (w.thrust / m), omega_dot, u_dot]
        };
        let advance = |k: &[Vector3<f64>; 4], h: f64| {
            let u = k[3] * h;
            let s = RigidBodyState {
                x: s0.x + k[0] * h,
                v: s0.v + k[1] * h,
                r: s0.r * so3_exp(&u),
                omega: s0.omega + k[2] * h,
            };
            (u, s)
        };
        let k1 = rate(&Vector3::zeros(), &s0);
        let (u, s) = advance(&k1, 0.5 * dt);
        let k2 = rate(&u, &s);
        let (u, s) = advance(&k2, 0.5 * dt);
        let k3 = rate(&u, &s);
        let (u, s) = advance(&k3, dt);
        let k4 = rate(&u, &s);
        let k: [Vector3<f64>; 4] = std::array::from_fn(|i| (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]) / 6.0);
        self.state = advance(&k, dt).1;
    }
}

/// The state at one physics step and the control tick that holds over it.
pub(super) struct Sample {
    pub t: f64,
    pub state: RigidBodyState,
    pub out: ControlOutput,
    /// What the rotors produced from `out.wrench`.
    pub applied: Wrench,
    pub saturated: bool,
}

/// Flies `plant` under `controller` for `duration` seconds the way the real system does:
/// physics at the default dt (1 ms), the controller at the default control rate (100 Hz), its
/// command held in between. Returns one sample per physics step.
pub(super) fn fly(
    controller: &Controller,
    plant: &mut Plant,
    setpoint: impl Fn(f64) -> Setpoint,
    duration: f64,
) -> Vec<Sample> {
    let sim = SimParams::default();
    let per_tick = sim.steps_per_tick() as usize;
    let steps = (duration / sim.dt).round() as usize;
    let mut samples = Vec::with_capacity(steps);
    let mut held = None;
    for k in 0..steps {
        let t = k as f64 * sim.dt;
        if k % per_tick == 0 {
            let out = controller.update(&plant.state, &setpoint(t));
            let (applied, saturated) = plant.produce(&out.wrench);
            held = Some((out, applied, saturated));
        }
        let (out, applied, saturated) = held.expect("the first step is a tick");
        samples.push(Sample { t, state: plant.state, out, applied, saturated });
        plant.step(sim.dt, |_| applied);
    }
    samples
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::orthogonality_error;
    use nalgebra::Matrix3;

    #[test]
    fn allocation_is_the_matrix_of_spec_section_2() {
        let (d, c) = (0.315, 8.004e-4);
        #[rustfmt::skip]
        let spec = Matrix4::new(
            1.0, 1.0, 1.0, 1.0,
            0.0, d, 0.0, -d,
            -d, 0.0, d, 0.0,
            -c, c, -c, c,
        );
        assert_eq!(allocation(d, c), spec);
    }

    #[test]
    fn clamping_limits_each_rotor_and_reports_it() {
        let vehicle = VehicleParams::default();
        let plant =
            Plant::new(&vehicle, RigidBodyState::at_rest(Vector3::zeros())).with_rotor_limits(vehicle.rotor_limit());
        let hover = Wrench { thrust: vehicle.mass * GRAVITY, moment: Vector3::zeros() };
        let (out, saturated) = plant.produce(&hover);
        assert!(!saturated && (out.thrust - hover.thrust).abs() < 1e-12 && out.moment.norm() < 1e-12);
        // A roll moment of 20 N·m needs f2 − f4 = 63 N: rotor 4 would go negative.
        let (out, saturated) = plant.produce(&Wrench { moment: Vector3::new(20.0, 0.0, 0.0), ..hover });
        assert!(saturated);
        let rotors = plant.allocation_inv * Vector4::new(out.thrust, out.moment.x, out.moment.y, out.moment.z);
        assert!(rotors.iter().all(|&f| (-1e-9..=vehicle.rotor_limit() + 1e-9).contains(&f)), "{rotors}");
    }

    /// A torque-free tumbling body: the world-frame angular momentum R J Ω is conserved, R stays
    /// on SO(3), and halving dt shrinks the error about 16-fold (fourth order).
    #[test]
    fn torque_free_motion_conserves_momentum_at_fourth_order() {
        let vehicle = VehicleParams::default();
        let start = RigidBodyState { omega: Vector3::new(3.0, -1.0, 2.0), ..RigidBodyState::at_rest(Vector3::zeros()) };
        let free = |_: &RigidBodyState| Wrench { thrust: vehicle.mass * GRAVITY, moment: Vector3::zeros() };
        let j = Matrix3::from_diagonal(&Vector3::from(vehicle.inertia));
        let momentum = |s: &RigidBodyState| s.r * j * s.omega;
        let run = |dt: f64| {
            let mut plant = Plant::new(&vehicle, start);
            for _ in 0..(2.0 / dt).round() as usize {
                plant.step(dt, free);
            }
            plant.state
        };
        let reference = run(1e-4);
        let coarse = run(2e-2);
        let fine = run(1e-2);
        let err = |s: &RigidBodyState| (s.r - reference.r).norm() + (s.omega - reference.omega).norm();
        let ratio = err(&coarse) / err(&fine);
        eprintln!("RKMK4 error ratio for dt halved: {ratio:.1}");
        assert!((12.0..20.0).contains(&ratio), "ratio {ratio}");
        assert!((momentum(&reference) - momentum(&start)).norm() < 1e-12);
        assert!(orthogonality_error(&reference.r) < 1e-13);
    }
}
