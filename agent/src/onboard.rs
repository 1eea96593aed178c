//! One UAV's onboard loop as a plain function of its observations: local map, neighbour
//! prediction, coordination and controller, observation in, command out. The process
//! shell ([`crate::runtime`]) only carries observations and commands over the bus.

use nalgebra::Vector3;
use swarm_common::grid::{Cell, Room};
use swarm_common::protocol::{AgentConfig, Command, Observation};
use swarm_common::state::RigidBodyState;
use tracing::{debug, info, info_span};

use crate::controller::{limit_yaw, Controller, Integral, Setpoint};
use crate::coordination::{CoordEvent, CoordInput, Coordinator, GroupSearched, NeighbourView};
use crate::local_map::LocalMap;
use crate::motion::{Limits, Motion};
use crate::prediction::NeighbourTracker;
use crate::velocity_filter::VelocityFilter;
use swarm_common::params::MotionKind;

/// How long a neighbour's last step still predicts its next one [s]: a little over the
/// ≈ 5 s one step takes with the paper's gains in stop motion, so a UAV flying a straight
/// line keeps a prediction ahead of it.
const PREDICTION_HOLD_S: f64 = 6.0;
/// The same in continuous motion, where a cell takes about a second or less.
const PREDICTION_HOLD_CONTINUOUS_S: f64 = 1.5;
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
    /// The controller's integral terms, when `[controller] integral` is on.
    integral: Option<Integral>,
    /// The low-pass on the velocity estimate, when `[controller] velocity_filter` > 0.
    velocity_filter: Option<VelocityFilter>,
    /// Continuous motion's held chain and reference; `None` in stop motion.
    motion: Option<Motion>,
    last: Option<Command>,
    searches: GroupSearches,
}

/// How many group searches (`pibt_group`, docs/coordination.md §16) a UAV has made, by what
/// they found: for measuring what a decision that searches costs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GroupSearches {
    /// Searches that found a plan (of no steps, too: everybody already on their goals).
    pub plans: u64,
    /// Searches that found none inside the region.
    pub no_plans: u64,
    /// Searches that spent their whole budget of expansions.
    pub over_budget: u64,
}

impl GroupSearches {
    fn count(&mut self, outcome: GroupSearched) {
        match outcome {
            GroupSearched::Plan { .. } => self.plans += 1,
            GroupSearched::NoPlan => self.no_plans += 1,
            GroupSearched::OverBudget => self.over_budget += 1,
        }
    }
}

impl Onboard {
    pub fn new(config: AgentConfig) -> Self {
        let room = config.room();
        let heading = Vector3::from(config.controller.heading).normalize();
        let coordinator =
            Coordinator::new(config.id, config.rank, room, config.start, config.goal, config.policy.clone());
        let (motion, hold) = match config.motion.kind {
            MotionKind::Stop => (None, PREDICTION_HOLD_S),
            MotionKind::Continuous => {
                let limits = Limits::new(
                    &config.motion,
                    &config.vehicle,
                    &room,
                    config.sensing_range,
                    config.tick_period,
                    config.arrive_tol,
                );
                (Some(Motion::new(room, limits, config.start)), PREDICTION_HOLD_CONTINUOUS_S)
            }
        };
        Self {
            room,
            heading,
            map: LocalMap::new(room),
            tracker: NeighbourTracker::new(hold, PREDICTION_FORGET_S),
            motion,
            controller: Controller::new(&config.vehicle, &config.controller),
            integral: (config.controller.integral == Some(true))
                .then(|| Integral::new(config.vehicle.mass, &config.controller)),
            velocity_filter: config
                .controller
                .velocity_filter
                .filter(|&tau| tau > 0.0)
                .map(|tau| VelocityFilter::new(tau, config.tick_period)),
            coordinator,
            config,
            last: None,
            searches: GroupSearches::default(),
        }
    }

    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// The group searches this UAV has made so far.
    pub fn group_searches(&self) -> GroupSearches {
        self.searches
    }

    /// The command answering `obs`. A repeated observation (the world re-sends one whose
    /// answer it has not seen) gets the same command again, so lockstep stays reproducible.
    pub fn on_observation(&mut self, obs: &Observation) -> Command {
        if let Some(last) = self.last.as_ref().filter(|c| c.tick == obs.tick) {
            return last.clone();
        }
        // What this UAV logs while it answers is about this UAV at this tick.
        let _span = info_span!("uav", id = obs.id, tick = obs.tick).entered();
        let mut state = RigidBodyState::from(&obs.state);
        if let Some(filter) = self.velocity_filter.as_mut() {
            state.v = filter.filter(state.v);
        }
        self.map.observe(&obs.obstacles);
        let seen: Vec<(u32, Cell)> = obs.neighbours.iter().filter_map(|n| n.cell.map(|c| (n.id, c))).collect();
        self.tracker.observe(obs.time, &seen);
        let predicted: Vec<Cell> = self.tracker.predictions().map(|(_, c)| c).collect();
        let views: Vec<NeighbourView> = obs
            .neighbours
            .iter()
            .map(|n| NeighbourView { id: n.id, cell: n.cell, intent: n.intent, intent_tick: n.intent_tick })
            .collect();
        let before = self.coordinator.intent();
        let reached = match self.motion.as_mut() {
            None => self.room.settled_cell(&state.x, &state.v, self.config.arrive_tol),
            Some(motion) => {
                motion.release(obs.time, &state.x, before.occupied);
                motion.reached(obs.time, before.target, self.coordinator.goal(), &state.x, &state.v)
            }
        };
        let barred: Vec<Cell> = self.motion.as_ref().map_or(Vec::new(), |m| m.barred(obs.time));
        let mut out = self.coordinator.step(&CoordInput {
            tick: obs.tick,
            time: obs.time,
            reached,
            map: &self.map,
            neighbours: &views,
            predicted: &predicted,
            trail: &barred,
        });
        for event in &out.events {
            if let CoordEvent::GroupSearch { outcome, .. } = event {
                self.searches.count(*outcome);
            }
            match event {
                CoordEvent::Entered(_) | CoordEvent::Committed(_) | CoordEvent::Waited { .. } => debug!(?event),
                CoordEvent::ArrivedAtGoal
                | CoordEvent::TemporaryGoal { .. }
                | CoordEvent::GoalRestored
                | CoordEvent::Stuck(_)
                | CoordEvent::GroupSearch { .. }
                | CoordEvent::GroupPlanEnded { .. } => info!(?event),
            }
        }
        let reference = match self.motion.as_mut() {
            None => Setpoint::hold(self.room.centre(out.setpoint), self.heading),
            Some(motion) => {
                out.intent.trail = motion.take(&out.intent);
                motion.reference(obs.time, self.heading)
            }
        };
        let setpoint = reference.x;
        let mut control = match self.integral.as_mut() {
            None => self.controller.update(&state, &reference),
            Some(integral) => self.controller.update_integral(&state, &reference, integral, self.config.tick_period),
        };
        if self.config.controller.limit_yaw == Some(true) {
            control.wrench = limit_yaw(&control.wrench, &self.config.vehicle);
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_outcome_of_a_group_search_is_counted_under_its_own_name() {
        let mut searches = GroupSearches::default();
        for outcome in [GroupSearched::OverBudget, GroupSearched::NoPlan, GroupSearched::OverBudget] {
            searches.count(outcome);
        }
        searches.count(GroupSearched::Plan { steps: 0 });
        assert_eq!(searches, GroupSearches { plans: 1, no_plans: 1, over_budget: 2 });
    }
}
