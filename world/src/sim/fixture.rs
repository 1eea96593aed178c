//! Commands and scenarios for the simulation's tests, built in one place.

use nalgebra::Vector3;
use swarm_common::controller::{Controller, Setpoint};
use swarm_common::grid::Cell;
use swarm_common::intent::Intent;
use swarm_common::protocol::Command;
use swarm_common::scenario::Scenario;

use super::failsafe::Failsafe;
use super::WorldSim;

pub(super) fn scenario(text: &str) -> Scenario {
    Scenario::from_toml_str(text).expect("a valid scenario")
}

/// The intent of a UAV that holds `cell` alone.
pub(super) fn holding(cell: Cell) -> Intent {
    Failsafe::engage(0.0, cell, cell, 0, String::new()).intent()
}

/// UAV 0's command for the current tick: `thrust` upright, no moment, set-point `setpoint`.
pub(super) fn command(sim: &WorldSim, thrust: f64, setpoint: Vector3<f64>, intent: Intent) -> Command {
    Command {
        id: 0,
        tick: sim.tick(),
        thrust,
        moment: [0.0; 3],
        setpoint: setpoint.into(),
        intent,
        waits: 0,
        temporary_goals: 0,
        goal: intent.occupied,
        plan: Vec::new(),
    }
}

/// UAV 0's command for the current tick that flies it to `target` with `controller`.
pub(super) fn fly_to(sim: &WorldSim, controller: &Controller, target: Vector3<f64>, intent: Intent) -> Command {
    let out = controller.update(&sim.states()[0], &Setpoint::hold(target, Vector3::x()));
    Command { moment: out.wrench.moment.into(), ..command(sim, out.wrench.thrust, target, intent) }
}
