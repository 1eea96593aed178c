//! The world's simulation, tick by tick, with no bus and no clock: it builds each UAV's
//! observation, takes the agents' commands, integrates the physics sub-steps under
//! zero-order hold, detects collisions and cell entries, and decides when the run ends.
//! The process shell ([`crate::runtime`]) only moves messages in and out of it, so a
//! lockstep run is reproducible bit for bit, and a test or a benchmark can drive it alone.
//!
//! This file is the tick's pipeline: observe ([`WorldSim::observations`]) → take commands
//! ([`WorldSim::set_command`]) → advance ([`WorldSim::advance`]). Beside it:
//! - [`sensing`]: what each UAV observes within its range.
//! - `command`: what a command must be before the plant receives it.
//! - [`failsafe`]: the world's onboard failsafe for a UAV whose agent is gone.
//! - `books`: what the world keeps per UAV (cells, arrival, events, summaries).
//! - `ending`: collisions, diverged states and the end conditions.
//! - [`containment`]: whether each UAV's collision sphere stays inside the cells it holds.
//! - `tracking`: how far each UAV is from its command's set-point (`histogram`: its percentiles).
//! - `progress`: whether the UAVs still get closer to their goals, and livelocks.
//! - `guarantee`: whether the policy's guarantee applies to the scenario.

use nalgebra::Vector3;
use swarm_common::controller::Controller;
use swarm_common::grid::{Cell, Occupancy, Room};
use swarm_common::intent::{Mode, UavId};
use swarm_common::params::{FailsafeParams, MotionKind, SimParams};
use swarm_common::protocol::world_to_agent::StateMsg;
use swarm_common::protocol::{Command, Neighbour, Observation};
use swarm_common::scenario::Scenario;
use swarm_common::state::{RigidBodyState, Wrench};
use swarm_common::summary::{CollisionRecord, Containment, EventKind, EventRecord, PolicyReport, Reject};

use crate::air::Air;
use crate::physics::fleet::{Fleet, InAir};
use crate::sim::estimate::Estimator;
use crate::sim::sensing::{ObstacleColumns, Sensing};

mod books;
mod command;
pub mod containment;
mod ending;
pub mod estimate;
pub mod failsafe;
#[cfg(test)]
mod fixture;
mod guarantee;
mod histogram;
mod progress;
pub mod sensing;
mod tracking;

pub use command::{check_command, check_command_within, command_limits, COMMAND_LIMIT_FACTOR};
pub use ending::Ending;
pub use swarm_common::run_folder::TrajectoryRow;

use books::{cell_text, event, UavBook};
use progress::Progress;

use failsafe::Transition;

/// In continuous motion, how old an agent's last command may grow [control ticks] before the
/// failsafe flies its UAV: one tick of lateness is what real time allows.
const CONTINUOUS_LOSS_TICKS: f64 = 2.0;
pub use guarantee::report as policy_report;

pub struct WorldSim {
    room: Room,
    obstacles: Occupancy,
    /// The obstacles indexed for sensing, built once.
    obstacle_columns: ObstacleColumns,
    sim: SimParams,
    radius: f64,
    hover_thrust: f64,
    fleet: Fleet,
    sensing: Sensing,
    books: Vec<UavBook>,
    tick: u64,
    /// The tick whose trajectory rows were handed out last.
    rows_until: Option<u64>,
    collisions: Vec<CollisionRecord>,
    min_separation: Option<f64>,
    containment: Containment,
    /// Every UAV's position at the start of the last integrated tick: what its agent saw for a
    /// command that comes a tick late (`tracking`).
    previous_positions: Vec<Vector3<f64>>,
    progress: Progress,
    policy: PolicyReport,
    ending: Option<Ending>,
    failsafe: FailsafeParams,
    /// How the UAVs fly between cells: in continuous motion a UAV occupies the cell containing
    /// its centre, without settling there.
    motion: MotionKind,
    /// The failsafe's controller (the scenario's vehicle and gains).
    controller: Controller,
    heading: Vector3<f64>,
    events: Vec<EventRecord>,
    /// Largest thrust [N] and moment [N·m] a command may ask for (see [`COMMAND_LIMIT_FACTOR`]).
    command_limits: (f64, f64),
    /// Share the per-UAV work (physics steps, sensing) out over the rayon pool the caller runs
    /// in ([`WorldSim::new_parallel`]).
    parallel: bool,
    /// Wind, drag and downwash; `None` in still air (the paper's model).
    air: Option<Air>,
    /// The errors of what each agent is told of its own state; `None`: the truth.
    estimator: Option<Estimator>,
    /// The estimates of the last observations, by UAV, when `[estimate] record` asks for them.
    estimates: Option<(u64, Vec<RigidBodyState>)>,
}

impl WorldSim {
    pub fn new(scenario: &Scenario) -> Self {
        Self::build(scenario, false)
    }

    /// [`WorldSim::new`] whose per-UAV work (its set-up's distance fields, then every tick's
    /// physics steps and sensing) is shared out over the threads of the rayon pool it is called
    /// in: build it, and run its ticks, inside the same pool. Worth it from a few hundred UAVs.
    /// Each UAV's share touches only its own state, so the run is the same bits as
    /// [`WorldSim::new`]'s for any number of threads.
    pub fn new_parallel(scenario: &Scenario) -> Self {
        Self::build(scenario, true)
    }

    fn build(scenario: &Scenario, parallel: bool) -> Self {
        let states: Vec<RigidBodyState> = scenario.uavs.iter().map(|u| u.initial).collect();
        let books = scenario.uavs.iter().map(UavBook::new).collect();
        let mut sim = Self {
            room: scenario.room,
            obstacles: scenario.obstacles.clone(),
            obstacle_columns: ObstacleColumns::new(&scenario.obstacles),
            sim: scenario.sim.clone(),
            radius: scenario.vehicle.collision_radius(),
            hover_thrust: scenario.vehicle.mass * swarm_common::GRAVITY,
            fleet: Fleet::new(states, &scenario.vehicle),
            sensing: Sensing::new(scenario.sensing.range),
            books,
            tick: 0,
            rows_until: None,
            collisions: Vec::new(),
            min_separation: None,
            containment: Containment::default(),
            previous_positions: Vec::new(),
            progress: Progress::new(
                &scenario.obstacles,
                &scenario.uavs.iter().map(|u| (u.start, u.goal)).collect::<Vec<_>>(),
                parallel,
            ),
            policy: guarantee::report(scenario),
            ending: None,
            failsafe: scenario.failsafe.clone(),
            motion: scenario.motion.kind,
            controller: Controller::new(&scenario.vehicle, &scenario.controller),
            heading: Vector3::from(scenario.controller.heading).normalize(),
            events: Vec::new(),
            command_limits: command_limits(&scenario.vehicle),
            parallel,
            air: Air::of(scenario),
            estimator: scenario.estimate.clone().map(|e| Estimator::new(e, scenario.seed)),
            estimates: None,
        };
        sim.update_occupancy();
        sim
    }

    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Simulated time at the current tick [s].
    pub fn time(&self) -> f64 {
        self.tick as f64 * self.sim.tick_period()
    }

    pub fn uav_count(&self) -> usize {
        self.books.len()
    }

    pub fn ending(&self) -> Option<&Ending> {
        self.ending.as_ref()
    }

    /// The run's policy and whether its guarantee applies (`summary.json` `policy`).
    pub fn policy_report(&self) -> &PolicyReport {
        &self.policy
    }

    pub fn states(&self) -> &[RigidBodyState] {
        self.fleet.states()
    }

    /// Every UAV's observation at the current tick: its state, and what lies within its
    /// sensing range, with the intents of the UAVs in range (the only way claims travel).
    /// An obstacle cell a UAV is sent for the first time is progress (`progress`): that UAV
    /// is still exploring.
    pub fn observations(&mut self) -> Vec<Observation> {
        let positions: Vec<Vector3<f64>> = self.fleet.states().iter().map(|s| s.x).collect();
        let perceptions = if self.parallel {
            self.sensing.perceive_parallel(&positions, &self.obstacle_columns)
        } else {
            self.sensing.perceive(&positions, &self.obstacle_columns)
        };
        let time = self.time();
        let room = self.room;
        let mut learned = false;
        for (p, book) in perceptions.iter().zip(&mut self.books) {
            for i in p.obstacles.iter().filter_map(|&c| room.index(c)) {
                learned |= book.send_obstacle(i);
            }
        }
        if learned {
            self.progress.learned(time);
        }
        let states = self.fleet.states();
        let estimates: Option<Vec<RigidBodyState>> = self
            .estimator
            .as_ref()
            .map(|e| states.iter().enumerate().map(|(i, s)| e.estimate(i, self.tick, s)).collect());
        let own = |i: usize| match &estimates {
            None => StateMsg::from(&states[i]),
            Some(e) => StateMsg::from(&e[i]),
        };
        let observations = perceptions
            .into_iter()
            .enumerate()
            .map(|(i, p)| Observation {
                id: i as UavId,
                tick: self.tick,
                time,
                state: own(i),
                obstacles: p.obstacles,
                neighbours: p
                    .neighbours
                    .iter()
                    .map(|&j| {
                        let s = &states[j];
                        let (intent, intent_tick) = match self.books[j].intent {
                            Some((intent, t)) => (Some(intent), t),
                            None => (None, 0),
                        };
                        Neighbour {
                            id: j as UavId,
                            position: s.x.into(),
                            velocity: s.v.into(),
                            cell: self.room.cell_containing(&s.x),
                            intent,
                            intent_tick,
                        }
                    })
                    .collect(),
            })
            .collect();
        if self.estimator.as_ref().is_some_and(Estimator::records) {
            self.estimates = estimates.map(|e| (self.tick, e));
        }
        observations
    }

    /// `rows` (those of the tick [`WorldSim::advance`] just integrated) with each state replaced
    /// by the estimate its agent was told at that tick, for `estimates.csv`; without estimates of
    /// that tick, the rows as they are.
    pub fn estimate_rows(&self, rows: &[TrajectoryRow]) -> Vec<TrajectoryRow> {
        match &self.estimates {
            Some((tick, e)) if tick + 1 == self.tick => {
                rows.iter().map(|r| TrajectoryRow { state: e[r.id as usize], ..*r }).collect()
            }
            _ => rows.to_vec(),
        }
    }

    /// Takes an agent's command; it holds until a newer one arrives (zero-order hold).
    /// The caller has checked that `command.id` is one of this run's UAVs and that it is
    /// finite ([`check_command`]). Refused, with the reason to count: a command beyond the
    /// vehicle's limits, one for a faulted UAV, and one for a UAV the failsafe flies unless a
    /// new agent has joined for it (its first command takes back).
    pub fn set_command(&mut self, command: Command) -> Result<(), Reject> {
        if command.thrust.abs() > self.command_limits.0
            || command.moment.iter().any(|m| m.abs() > self.command_limits.1)
        {
            return Err(Reject::BeyondLimits);
        }
        let time = self.time();
        let period = self.sim.tick_period();
        let book = &mut self.books[command.id as usize];
        if book.faulted.is_some() {
            return Err(Reject::Faulted);
        }
        if book.failsafe.is_some() {
            if !book.rejoined {
                return Err(Reject::FailsafeActive);
            }
            book.failsafe = None;
            book.rejoined = false;
            self.events.push(event(
                time,
                command.id,
                EventKind::Released,
                "a rejoined agent flies the UAV again".into(),
            ));
        }
        self.sample_tracking(&command);
        let book = &mut self.books[command.id as usize];
        let (waits, temps) = book.command.as_ref().map_or((0, 0), |c| (c.waits, c.temporary_goals));
        let restarted = command.waits < waits || command.temporary_goals < temps;
        if restarted {
            book.waits_before += waits;
            book.temporary_goals_before += temps;
        }
        let (waits, temps) = if restarted { (0, 0) } else { (waits, temps) };
        let previous_goal = book.command.as_ref().map_or(book.goal, |c| c.goal);
        let mut new_events = Vec::new();
        if command.waits > waits {
            new_events.push((EventKind::Wait, format!("{} in all", book.waits_before + command.waits)));
        }
        if command.temporary_goals > temps {
            new_events.push((EventKind::TemporaryGoal, cell_text(command.goal)));
        } else if command.goal == book.goal && previous_goal != book.goal {
            new_events.push((EventKind::GoalRestored, cell_text(command.goal)));
        }
        if let Mode::Stuck(reason) = command.intent.mode {
            if book.stuck.is_none() {
                new_events.push((EventKind::Stuck, format!("{reason:?}")));
            }
        }
        book.stuck = match command.intent.mode {
            Mode::Stuck(reason) => Some(reason),
            Mode::Holding | Mode::Moving | Mode::Arrived => None,
        };
        book.intent = Some((command.intent, command.tick));
        book.last_command_time = command.tick as f64 * period;
        let id = command.id;
        book.command = Some(command);
        for (kind, detail) in new_events {
            self.events.push(event(time, id, kind, detail));
        }
        Ok(())
    }

    /// Integrates one control tick: the held commands go through each UAV's rotors, the
    /// physics runs `steps_per_tick` sub-steps with collision checks after each, then
    /// cell entries and the end conditions are evaluated. Returns the trajectory rows of
    /// the tick just integrated (state at its start).
    pub fn advance(&mut self) -> Vec<TrajectoryRow> {
        let time = self.time();
        self.order_events();
        // A live agent whose last command is older than the loss timeout (hung, cut off):
        // the failsafe takes over. (A tick's worth of slack: in real time the command of the
        // current tick may still be on its way.)
        // In continuous motion a held wrench would fly the UAV out of its cells within a
        // fraction of a second: the failsafe takes over once a command is more than a tick
        // late.
        let timeout = match self.motion {
            MotionKind::Stop => self.failsafe.loss_timeout,
            MotionKind::Continuous => self.failsafe.loss_timeout.min(CONTINUOUS_LOSS_TICKS * self.sim.tick_period()),
        };
        for i in 0..self.books.len() {
            let b = &self.books[i];
            let silent_for = time - b.last_command_time;
            if b.failsafe.is_none() && b.faulted.is_none() && silent_for >= timeout - 1e-9 {
                let why = match self.motion {
                    MotionKind::Stop => format!("[failsafe] loss_timeout = {timeout} s"),
                    MotionKind::Continuous => format!("continuous motion: {CONTINUOUS_LOSS_TICKS} control ticks"),
                };
                self.engage_failsafe(i, format!("no command for {silent_for:.2} s ({why})"));
            }
        }
        let commands = self.wrenches(time);
        let start_states: Vec<RigidBodyState> = self.fleet.states().to_vec();
        let steps = self.sim.steps_per_tick();
        // The rotors' answer to each command, held over the tick's steps; a UAV that faults
        // at a step is not integrated after it.
        let actuations = self.fleet.actuate(&commands);
        // Every sub-step's positions, for the contacts of the whole tick at once: they change
        // nothing the next sub-step integrates, only what is reported.
        let mut positions = Vec::with_capacity(steps as usize);
        // The air at each UAV, from the tick's start, held over its steps.
        let air_velocities = self.air.as_ref().map(|air| {
            let thrusts: Vec<f64> = actuations.iter().map(|a| a.applied.thrust).collect();
            (*air.drag(), air.velocities(&start_states, &thrusts, time))
        });
        let in_air = air_velocities.as_ref().map(|(drag, velocities)| InAir { drag, velocities });
        for step in 0..steps {
            self.fleet.step_held_through(&actuations, in_air.as_ref(), self.sim.dt, self.parallel);
            let t = time + (step + 1) as f64 * self.sim.dt;
            self.check_faults(t, &start_states);
            positions.push(self.fleet.states().iter().map(|s| s.x).collect::<Vec<_>>());
        }
        let start: Vec<Vector3<f64>> = start_states.iter().map(|s| s.x).collect();
        self.check_collisions(time, &start, &positions);
        self.previous_positions = start;
        for (book, a) in self.books.iter_mut().zip(&actuations) {
            book.saturated_ticks += a.saturated as u64;
            book.reversed_ticks += a.reversed as u64;
            book.applied = a.applied;
        }
        let rows = start_states.iter().enumerate().map(|(i, s)| self.row(time, i, *s)).collect();
        self.rows_until = Some(self.tick);
        self.tick += 1;
        self.update_occupancy();
        self.check_containment(time, &positions);
        // The failsafes' claims, fresh every tick, so the agents can commit around them.
        for book in &mut self.books {
            if let Some(fs) = &book.failsafe {
                book.intent = Some((fs.intent(), self.tick));
            }
        }
        self.check_end();
        if self.ending.is_some() {
            self.close_excursions();
        }
        rows
    }

    /// The last trajectory rows, for the end of the run: every UAV's state at [`WorldSim::time`],
    /// with the wrench and set-point of the last tick, as held. [`WorldSim::advance`] returns
    /// the rows of a tick's start, so without these the file would stop one tick short of
    /// `sim_time_s` (and of an arrival on the last tick). Empty when the rows of this time
    /// were handed out already.
    pub fn final_rows(&mut self) -> Vec<TrajectoryRow> {
        self.order_events();
        if self.rows_until == Some(self.tick) {
            return Vec::new();
        }
        self.rows_until = Some(self.tick);
        let time = self.time();
        self.fleet.states().iter().enumerate().map(|(i, s)| self.row(time, i, *s)).collect()
    }

    /// UAV `i`'s row at `time` in `state`: the wrench its rotors produced over the last
    /// integrated tick and the set-point it flies to (the failsafe's cell while that flies it).
    fn row(&self, time: f64, i: usize, state: RigidBodyState) -> TrajectoryRow {
        let book = &self.books[i];
        let setpoint = match &book.failsafe {
            Some(fs) => self.room.centre(fs.cell),
            None => book.command.as_ref().map_or(self.room.centre(book.start), |c| Vector3::from(c.setpoint)),
        };
        TrajectoryRow { time, id: i as UavId, state, applied: book.applied, setpoint }
    }

    /// The wrench each UAV's rotors are asked for this tick: the held command, the failsafe's,
    /// or a hover before the first command.
    fn wrenches(&mut self, time: f64) -> Vec<Wrench> {
        let hover = Wrench { thrust: self.hover_thrust, moment: Vector3::zeros() };
        if self.books.iter().all(|b| b.failsafe.is_none()) {
            // The usual tick: every UAV flies its held command (or hovers before the first).
            return self.books.iter().map(|b| b.command.as_ref().map_or(hover, Command::wrench)).collect();
        }
        let states = self.fleet.states().to_vec();
        // What every UAV holds or claims, for the failsafes to keep out of.
        let claims: Vec<(usize, Vec<Cell>)> = self
            .books
            .iter()
            .enumerate()
            .map(|(j, b)| {
                let mut cells: Vec<Cell> = self.room.cell_containing(&states[j].x).into_iter().collect();
                if let Some((intent, _)) = b.intent {
                    cells.extend(intent.held_cells());
                    cells.extend(intent.proposal);
                }
                (j, cells)
            })
            .collect();
        let mut transitions = Vec::new();
        let mut out = Vec::with_capacity(self.books.len());
        for i in 0..self.books.len() {
            let book = &mut self.books[i];
            let wrench = match book.failsafe.as_mut() {
                Some(fs) => {
                    let settled = failsafe::settled_in(&self.room, &self.sim, &states[i]);
                    let taken = |c: Cell| claims.iter().any(|(j, cells)| *j != i && cells.contains(&c));
                    let (w, t) = fs.step(
                        time,
                        &states[i],
                        settled,
                        &self.failsafe,
                        &self.room,
                        &self.obstacles,
                        taken,
                        &self.controller,
                    );
                    if let Some(t) = t {
                        transitions.push((i, t));
                    }
                    w
                }
                None => book.command.as_ref().map_or(hover, Command::wrench),
            };
            out.push(wrench);
        }
        for (i, t) in transitions {
            let (kind, cell) = match t {
                Transition::Descending(c) => (EventKind::Descend, c),
                Transition::Landed(c) => (EventKind::Landed, c),
            };
            self.events.push(event(time, i as UavId, kind, cell_text(cell)));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_common::controller::Setpoint;
    use swarm_common::intent::{Intent, Mode, Trail};
    use swarm_common::summary::Status;

    fn command(thrust: f64, setpoint: [f64; 3]) -> Command {
        Command {
            id: 0,
            tick: 0,
            thrust,
            moment: [0.0; 3],
            setpoint,
            intent: Intent {
                rank: 0,
                occupied: Cell::new(0, 0, 0),
                target: None,
                proposal: None,
                mode: Mode::Holding,
                push: None,
                trail: Trail::EMPTY,
            },
            waits: 0,
            temporary_goals: 0,
            goal: Cell::new(0, 0, 0),
            plan: Vec::new(),
        }
    }

    fn scenario(text: &str) -> Scenario {
        Scenario::from_toml_str(text).expect("a valid scenario")
    }

    #[test]
    fn the_final_rows_are_the_state_the_run_ended_in() {
        let s = scenario("[room]\nsize = [3, 1, 1]\n[[uav]]\nstart = [0, 0, 0]\ngoal = [1, 0, 0]\n");
        let goal = s.room.centre(s.uavs[0].goal);
        let controller = Controller::new(&s.vehicle, &s.controller);
        let mut sim = WorldSim::new(&s);
        let mut rows = Vec::new();
        while sim.ending().is_none() {
            assert!(sim.time() < 20.0, "a one-cell step takes about 5 s");
            let out = controller.update(&sim.states()[0], &Setpoint::hold(goal, Vector3::x()));
            let command = Command {
                tick: sim.tick(),
                moment: out.wrench.moment.into(),
                goal: s.uavs[0].goal,
                ..command(out.wrench.thrust, goal.into())
            };
            sim.set_command(command).unwrap();
            rows.extend(sim.advance());
        }
        assert_eq!(sim.ending().unwrap().status, Status::Success, "{:?}", sim.ending());
        let last_tick = *rows.last().unwrap();
        let end = sim.final_rows();
        assert_eq!(end.len(), 1);
        let end = end[0];
        assert_eq!(end.time, sim.time());
        assert_eq!(sim.uav_summaries()[0].arrival_time_s, Some(end.time), "the run ends on the arrival");
        assert_eq!(end.state, sim.states()[0]);
        let off = (end.state.x - goal).norm();
        eprintln!("last tick row {:.3e} m from the goal, final row {off:.3e} m", (last_tick.state.x - goal).norm());
        assert!(off < s.sim.arrive_tol);
        assert!((end.time - last_tick.time - s.sim.tick_period()).abs() < 1e-12);
        assert_eq!((end.applied, end.setpoint), (last_tick.applied, last_tick.setpoint), "held from the last tick");
        assert!(sim.final_rows().is_empty(), "one final row per UAV, not two");
    }

    #[test]
    fn a_run_ended_before_its_first_tick_has_final_rows_at_time_zero() {
        let s =
            scenario("[[uav]]\nstart = [0, 0, 0]\ngoal = [1, 0, 0]\n[[uav]]\nstart = [5, 5, 5]\ngoal = [6, 5, 5]\n");
        let mut sim = WorldSim::new(&s);
        sim.abort("interrupted".into());
        let end = sim.final_rows();
        assert_eq!(end.iter().map(|r| (r.id, r.time)).collect::<Vec<_>>(), vec![(0, 0.0), (1, 0.0)]);
        assert_eq!(end[1].state, s.uavs[1].initial);
        assert_eq!(end[1].applied, Wrench::ZERO, "nothing was applied yet");
        assert_eq!(end[1].setpoint, s.room.centre(s.uavs[1].start));
    }

    /// Reversed and saturated ticks of one UAV of `vehicle` asked for a negative thrust for 3 ticks.
    fn ticks_pushing_down(vehicle: &str) -> (u64, u64) {
        let s = scenario(&format!("[vehicle]\n{vehicle}\n[[uav]]\nstart = [5, 5, 5]\ngoal = [6, 5, 5]\n"));
        let mut sim = WorldSim::new(&s);
        for _ in 0..3 {
            sim.set_command(Command { tick: sim.tick(), ..command(-10.0, [5.5; 3]) }).unwrap();
            sim.advance();
        }
        let u = &sim.uav_summaries()[0];
        (u.reversed_ticks, u.saturated_ticks)
    }

    #[test]
    fn ticks_with_a_reversed_rotor_are_counted_apart_from_saturation() {
        assert_eq!(ticks_pushing_down("max_rotor_thrust = inf\nreversible_rotors = true"), (3, 0));
        assert_eq!(ticks_pushing_down("max_rotor_thrust = inf"), (0, 3), "clamped at 0: saturated, not reversed");
        assert_eq!(ticks_pushing_down("reversible_rotors = true"), (3, 0));
    }

    #[test]
    fn non_finite_commands_are_refused() {
        assert_eq!(check_command(&command(42.0, [0.5; 3])), Ok(()));
        assert_eq!(check_command(&command(f64::NAN, [0.5; 3])), Err(Reject::NonFinite));
        assert_eq!(check_command(&command(f64::INFINITY, [0.5; 3])), Err(Reject::NonFinite));
        assert_eq!(check_command(&command(42.0, [0.5, f64::NAN, 0.5])), Err(Reject::NonFinite));
    }
}
