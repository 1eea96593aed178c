//! One UAV's onboard loop as a plain function of its observations: local map, neighbour
//! prediction, coordination and controller, observation in, command out. The process
//! shell ([`crate::runtime`]) only carries observations and commands over the bus.

use nalgebra::Vector3;
use swarm_common::grid::{Cell, Room};
use swarm_common::protocol::{AgentConfig, Command, Observation};
use swarm_common::state::RigidBodyState;
use tracing::{debug, info, info_span};

use crate::controller::{Controller, Setpoint};
use crate::coordination::{CoordEvent, CoordInput, Coordinator, NeighbourView};
use crate::local_map::LocalMap;
use crate::prediction::NeighbourTracker;

/// How long a neighbour's last step still predicts its next one [s]: a little over the
/// ≈ 5 s one step takes with the paper's gains, so a UAV flying a straight line keeps a
/// prediction ahead of it.
const PREDICTION_HOLD_S: f64 = 6.0;
/// How long a neighbour out of sight is remembered by the tracker [s].
const PREDICTION_FORGET_S: f64 = 10.0;

pub struct Onboard {
    config: AgentConfig,
    room: Room,
    heading: Vector3<f64>,
    map: LocalMap,
    tracker: NeighbourTracker,
    coordinator: Coordinator,
    controller: Controller,
    last: Option<Command>,
}

impl Onboard {
    pub fn new(config: AgentConfig) -> Self {
        let room = config.room();
        let heading = Vector3::from(config.controller.heading).normalize();
        let coordinator = Coordinator::new(
            config.id,
            config.rank,
            room,
            config.start,
            config.goal,
            config.policy.clone(),
            config.arrive_tol,
        );
        Self {
            room,
            heading,
            map: LocalMap::new(room),
            tracker: NeighbourTracker::new(PREDICTION_HOLD_S, PREDICTION_FORGET_S),
            controller: Controller::new(&config.vehicle, &config.controller),
            coordinator,
            config,
            last: None,
        }
    }

    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// The command answering `obs`. A repeated observation (the world re-sends one whose
    /// answer it has not seen) gets the same command again, so lockstep stays reproducible.
    pub fn on_observation(&mut self, obs: &Observation) -> Command {
        if let Some(last) = self.last.as_ref().filter(|c| c.tick == obs.tick) {
            return last.clone();
        }
        // What this UAV logs while it answers is about this UAV at this tick.
        let _span = info_span!("uav", id = obs.id, tick = obs.tick).entered();
        let state = RigidBodyState::from(&obs.state);
        self.map.observe(&obs.obstacles);
        let seen: Vec<(u32, Cell)> = obs.neighbours.iter().filter_map(|n| n.cell.map(|c| (n.id, c))).collect();
        self.tracker.observe(obs.time, &seen);
        let predicted: Vec<Cell> = self.tracker.predictions().map(|(_, c)| c).collect();
        let views: Vec<NeighbourView> = obs
            .neighbours
            .iter()
            .map(|n| NeighbourView { id: n.id, cell: n.cell, intent: n.intent, intent_tick: n.intent_tick })
            .collect();
        let out = self.coordinator.step(&CoordInput {
            tick: obs.tick,
            time: obs.time,
            position: state.x,
            velocity: state.v,
            map: &self.map,
            neighbours: &views,
            predicted: &predicted,
        });
        for event in &out.events {
            match event {
                CoordEvent::Entered(_) | CoordEvent::Committed(_) | CoordEvent::Waited { .. } => debug!(?event),
                CoordEvent::ArrivedAtGoal
                | CoordEvent::TemporaryGoal { .. }
                | CoordEvent::GoalRestored
                | CoordEvent::Stuck(_) => info!(?event),
            }
        }
        let setpoint = self.room.centre(out.setpoint);
        let control = self.controller.update(&state, &Setpoint::hold(setpoint, self.heading));
        let stats = self.coordinator.stats();
        let command = Command {
            id: self.config.id,
            tick: obs.tick,
            thrust: control.wrench.thrust,
            moment: control.wrench.moment.into(),
            setpoint: setpoint.into(),
            intent: out.intent,
            waits: stats.waits,
            temporary_goals: stats.temporary_goals,
            goal: self.coordinator.current_goal(),
            plan: self.coordinator.plan().to_vec(),
        };
        self.last = Some(command.clone());
        command
    }
}
