//! Every UAV's rigid body, stepped together: one command per UAV per control tick goes through
//! that UAV's rotors once, and the wrench the rotors really produce is held over the tick's
//! physics sub-steps (zero-order hold, docs/model.md §5).

use nalgebra::Vector3;
use swarm_common::params::VehicleParams;
use swarm_common::state::{RigidBodyState, Wrench};

use crate::air::drag::Drag;
use crate::physics::dynamics::BodyParams;
use crate::physics::integrator::{step, step_in_air};
use crate::physics::mixer::{Actuation, Mixer};

/// The fewest UAVs one thread steps at a time in [`Fleet::step_held_parallel`]: one step
/// takes about a microsecond, so smaller shares would cost more to hand out than they save.
pub const PARALLEL_CHUNK: usize = 64;

/// One vehicle's fixed parts: its rotors and its mass properties.
#[derive(Debug, Clone, PartialEq)]
struct Vehicle {
    mixer: Mixer,
    body: BodyParams,
}

/// N UAVs indexed 0..N (the scenario's ids), each with its own vehicle parameters.
///
/// A UAV can be set inactive (landed or faulted): it keeps its state, is not integrated and its
/// rotors are idle.
#[derive(Debug, Clone, PartialEq)]
pub struct Fleet {
    states: Vec<RigidBodyState>,
    vehicles: Vec<Vehicle>,
    active: Vec<bool>,
}

impl Fleet {
    /// UAVs starting at `states`, all built like `vehicle`, all active.
    pub fn new(states: Vec<RigidBodyState>, vehicle: &VehicleParams) -> Self {
        Self::with_vehicles(states.into_iter().zip(std::iter::repeat(vehicle)))
    }

    /// UAVs each with its own vehicle parameters, all active.
    pub fn with_vehicles<'a>(uavs: impl IntoIterator<Item = (RigidBodyState, &'a VehicleParams)>) -> Self {
        let (states, vehicles): (Vec<_>, Vec<_>) =
            uavs.into_iter().map(|(s, v)| (s, Vehicle { mixer: Mixer::new(v), body: BodyParams::new(v) })).unzip();
        let active = vec![true; states.len()];
        Self { states, vehicles, active }
    }

    /// Number of UAVs.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// Every UAV's state, by id.
    pub fn states(&self) -> &[RigidBodyState] {
        &self.states
    }

    /// UAV `i`'s state. Panics if `i >= len()`.
    pub fn state(&self, i: usize) -> &RigidBodyState {
        &self.states[i]
    }

    /// Overwrites UAV `i`'s state (a reset, or a scenario's initial condition).
    pub fn set_state(&mut self, i: usize, state: RigidBodyState) {
        self.states[i] = state;
    }

    /// UAV `i`'s rotors.
    pub fn mixer(&self, i: usize) -> &Mixer {
        &self.vehicles[i].mixer
    }

    /// UAV `i`'s mass properties.
    pub fn body(&self, i: usize) -> &BodyParams {
        &self.vehicles[i].body
    }

    pub fn is_active(&self, i: usize) -> bool {
        self.active[i]
    }

    /// Marks UAV `i` active (integrated) or inactive (frozen where it is, rotors idle).
    pub fn set_active(&mut self, i: usize, active: bool) {
        self.active[i] = active;
    }

    /// True when every component of UAV `i`'s state is finite.
    pub fn is_state_finite(&self, i: usize) -> bool {
        self.states[i].is_finite()
    }

    /// Ids of the active UAVs whose state has a NaN or infinite component: a diverged
    /// simulation or a non-finite command, which the caller reports as a fault.
    pub fn non_finite(&self) -> Vec<usize> {
        (0..self.len()).filter(|&i| self.active[i] && !self.states[i].is_finite()).collect()
    }

    /// One control tick: `commands[i]` goes through UAV `i`'s rotors once, and the wrench they
    /// produce is held for `steps` physics steps of `dt` [s]. Returns what each UAV's rotors did
    /// ([`Actuation::IDLE`] for an inactive UAV). Panics if `commands.len() != len()`.
    pub fn advance(&mut self, commands: &[Wrench], steps: u32, dt: f64) -> Vec<Actuation> {
        let actuations = self.actuate(commands);
        for _ in 0..steps {
            self.step_held(&actuations, dt);
        }
        actuations
    }

    /// What each UAV's rotors produce for `commands[i]` ([`Actuation::IDLE`] for an inactive
    /// UAV), to hold over a tick's steps with [`Fleet::step_held`]. Panics if
    /// `commands.len() != len()`.
    pub fn actuate(&self, commands: &[Wrench]) -> Vec<Actuation> {
        assert_eq!(commands.len(), self.len(), "one command per UAV");
        self.vehicles
            .iter()
            .zip(&self.active)
            .zip(commands)
            .map(|((vehicle, &active), command)| if active { vehicle.mixer.apply(command) } else { Actuation::IDLE })
            .collect()
    }

    /// One physics step of `dt` [s] of every active UAV under the wrench its rotors produce
    /// (`actuations[i].applied`, from [`Fleet::actuate`]). A UAV set inactive since is not
    /// integrated. Panics if `actuations.len() != len()`.
    pub fn step_held(&mut self, actuations: &[Actuation], dt: f64) {
        self.step_held_through(actuations, None, dt, false);
    }

    /// [`Fleet::step_held`] through air: UAV `i` flies through air moving at
    /// `air.velocities[i]` [m/s] and feels `air.drag` (integrator.rs, [`step_in_air`]).
    /// Panics if `air.velocities.len() != len()`.
    pub fn step_held_in_air(&mut self, actuations: &[Actuation], air: &InAir, dt: f64) {
        self.step_held_through(actuations, Some(air), dt, false);
    }

    /// [`Fleet::step_held`] with the UAVs shared out over the threads of the rayon pool it is
    /// called from, [`PARALLEL_CHUNK`] UAVs or more at a time. Each UAV's step reads and writes
    /// only its own state, so the states are the same bits as [`Fleet::step_held`]'s for any
    /// number of threads.
    pub fn step_held_parallel(&mut self, actuations: &[Actuation], dt: f64) {
        self.step_held_through(actuations, None, dt, true);
    }

    /// One physics step of every active UAV, in still air (`air` = `None`, [`Fleet::step_held`])
    /// or through `air` ([`Fleet::step_held_in_air`]), on the calling thread or shared out over
    /// the rayon pool when `parallel` ([`Fleet::step_held_parallel`]): the same bits either way.
    pub fn step_held_through(&mut self, actuations: &[Actuation], air: Option<&InAir>, dt: f64, parallel: bool) {
        use rayon::prelude::*;
        assert_eq!(actuations.len(), self.len(), "one actuation per UAV");
        if let Some(air) = air {
            assert_eq!(air.velocities.len(), self.len(), "one air velocity per UAV");
        }
        let one = |i: usize, state: &mut RigidBodyState| {
            if self.active[i] {
                let (body, wrench) = (&self.vehicles[i].body, &actuations[i].applied);
                *state = match air {
                    None => step(state, wrench, body, dt),
                    Some(air) => step_in_air(state, wrench, body, dt, air.drag, &air.velocities[i]),
                };
            }
        };
        if parallel {
            self.states.par_iter_mut().enumerate().with_min_len(PARALLEL_CHUNK).for_each(|(i, s)| one(i, s));
        } else {
            self.states.iter_mut().enumerate().for_each(|(i, s)| one(i, s));
        }
    }
}

/// The air a tick's physics steps fly through: the airframe's drag and the air's velocity at
/// each UAV, held over the tick.
#[derive(Debug, Clone, Copy)]
pub struct InAir<'a> {
    pub drag: &'a Drag,
    pub velocities: &'a [Vector3<f64>],
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_common::GRAVITY;

    fn hover(v: &VehicleParams) -> Wrench {
        Wrench { thrust: v.mass * GRAVITY, moment: Vector3::zeros() }
    }

    #[test]
    fn advance_integrates_each_uav_with_its_applied_wrench() {
        let v = VehicleParams::default();
        let starts = vec![
            RigidBodyState::at_rest(Vector3::new(1.0, 1.0, 1.0)),
            RigidBodyState::at_rest(Vector3::new(3.0, 1.0, 1.0)),
        ];
        let mut fleet = Fleet::new(starts.clone(), &v);
        let climb = Wrench { thrust: 1.2 * v.mass * GRAVITY, moment: Vector3::zeros() };
        let acts = fleet.advance(&[hover(&v), climb], 10, 1e-3);
        assert!(acts.iter().all(|a| !a.saturated));
        assert!((fleet.state(0).x - starts[0].x).norm() < 1e-12, "hover stays put");
        // Constant upward acceleration 0.2 g over 10 ms.
        let expected_rise = 0.5 * 0.2 * GRAVITY * 0.01f64.powi(2);
        assert!((fleet.state(1).x.z - 1.0 - expected_rise).abs() < 1e-12);
        assert!(fleet.non_finite().is_empty());
    }

    #[test]
    fn a_saturated_command_integrates_what_the_rotors_produce() {
        let v = VehicleParams::default();
        let start = RigidBodyState::at_rest(Vector3::new(5.0, 5.0, 5.0));
        let mut fleet = Fleet::new(vec![start], &v);
        let too_much = Wrench { thrust: 10.0 * v.mass * GRAVITY, moment: Vector3::zeros() };
        let act = fleet.advance(&[too_much], 5, 1e-3)[0];
        assert!(act.saturated);
        assert!((act.applied.thrust - 4.0 * fleet.mixer(0).rotor_limit()).abs() < 1e-9);
        let mut direct = start;
        for _ in 0..5 {
            direct = step(&direct, &act.applied, fleet.body(0), 1e-3);
        }
        assert_eq!(*fleet.state(0), direct);
    }

    #[test]
    fn an_inactive_uav_is_frozen_and_its_rotors_idle() {
        let v = VehicleParams::default();
        let start = RigidBodyState::at_rest(Vector3::new(2.0, 2.0, 2.0));
        let mut fleet = Fleet::new(vec![start, start], &v);
        fleet.set_active(1, false);
        let acts = fleet.advance(&[Wrench::ZERO, hover(&v)], 10, 1e-3);
        assert!(fleet.state(0).x.z < 2.0, "the active one falls");
        assert_eq!(*fleet.state(1), start);
        assert_eq!(acts[1], Actuation::IDLE);
        fleet.set_active(1, true);
        fleet.advance(&[Wrench::ZERO, Wrench::ZERO], 10, 1e-3);
        assert!(fleet.state(1).x.z < 2.0, "reactivated, it falls too");
    }

    #[test]
    fn a_non_finite_command_shows_up_as_a_non_finite_state() {
        let v = VehicleParams::default();
        let mut fleet = Fleet::new(vec![RigidBodyState::at_rest(Vector3::zeros()); 3], &v);
        let bad = Wrench { thrust: f64::NAN, moment: Vector3::zeros() };
        fleet.advance(&[hover(&v), bad, hover(&v)], 1, 1e-3);
        assert_eq!(fleet.non_finite(), vec![1]);
        assert!(!fleet.is_state_finite(1) && fleet.is_state_finite(0));
        fleet.set_active(1, false);
        assert!(fleet.non_finite().is_empty(), "only active UAVs are reported");
    }

    #[test]
    fn stepping_in_parallel_gives_the_same_bits_for_any_thread_count() {
        let v = VehicleParams::default();
        let n = 3 * PARALLEL_CHUNK + 5;
        let starts: Vec<RigidBodyState> = (0..n)
            .map(|i| {
                let mut s = RigidBodyState::at_rest(Vector3::new(i as f64, 0.5 * i as f64, 1.0));
                s.omega = Vector3::new(0.01 * i as f64, -0.02, 0.03);
                s
            })
            .collect();
        let commands: Vec<Wrench> = (0..n)
            .map(|i| Wrench {
                thrust: (0.9 + 0.001 * i as f64) * v.mass * GRAVITY,
                moment: Vector3::new(0.01, 0.0, -0.01),
            })
            .collect();
        let mut serial = Fleet::new(starts.clone(), &v);
        serial.set_active(7, false);
        let acts = serial.actuate(&commands);
        for _ in 0..10 {
            serial.step_held(&acts, 1e-3);
        }
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut fleet = Fleet::new(starts.clone(), &v);
            fleet.set_active(7, false);
            pool.install(|| {
                for _ in 0..10 {
                    fleet.step_held_parallel(&acts, 1e-3);
                }
            });
            assert_eq!(fleet, serial, "{threads} threads");
        }
        assert_eq!(*serial.state(7), starts[7], "the inactive UAV stays frozen");
    }

    #[test]
    fn each_uav_uses_its_own_vehicle() {
        let light = VehicleParams { mass: 2.0, ..VehicleParams::default() };
        let heavy = VehicleParams::default();
        let start = RigidBodyState::at_rest(Vector3::new(1.0, 1.0, 1.0));
        let mut fleet = Fleet::with_vehicles([(start, &light), (start, &heavy)]);
        let thrust = Wrench { thrust: 2.0 * GRAVITY, moment: Vector3::zeros() };
        fleet.advance(&[thrust, thrust], 10, 1e-3);
        assert!((fleet.state(0).x.z - 1.0).abs() < 1e-12, "hover thrust for the light one");
        assert!(fleet.state(1).x.z < 1.0, "not enough for the heavy one");
    }
}
