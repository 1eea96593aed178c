//! The world's simulation, tick by tick, with no bus and no clock: it builds each UAV's
//! observation, takes the agents' commands, integrates the physics sub-steps under
//! zero-order hold, detects collisions and cell entries, and decides when the run ends.
//! The process shell ([`crate::runtime`]) only moves messages in and out of it, so a
//! lockstep run is reproducible bit for bit, and a test or a benchmark can drive it alone.

use nalgebra::Vector3;
use swarm_common::controller::Controller;
use swarm_common::grid::{Cell, Occupancy, Room};
use swarm_common::intent::{Intent, Mode, StuckReason, UavId};
use swarm_common::params::{FailsafeParams, SimParams};
use swarm_common::protocol::world_to_agent::StateMsg;
use swarm_common::protocol::{Command, Neighbour, Observation};
use swarm_common::scenario::Scenario;
use swarm_common::state::{RigidBodyState, Wrench};
use swarm_common::summary::{CollisionKind, CollisionRecord, EventKind, EventRecord, Reject, Status, UavSummary};

use crate::collision::{self, Collision};
use crate::failsafe::{self, Failsafe, Phase, Transition};
use crate::fleet::Fleet;
use crate::mixer::Actuation;
use crate::sensing::{ObstacleColumns, Sensing};

/// At arrival, the body's b3 axis must be within about 10° of vertical (cos 10° ≈ 0.985).
const ARRIVAL_MIN_UPRIGHT: f64 = 0.985;
/// At arrival, the body must turn slower than this [rad/s].
const ARRIVAL_MAX_RATE: f64 = 0.1;

pub use swarm_common::run_folder::TrajectoryRow;

/// Checks what the plant must never receive: a command whose thrust, moment or set-point is
/// NaN or infinite is refused (the rotors' saturation stays the only physical limit).
pub fn check_command(command: &Command) -> Result<(), Reject> {
    let finite = command.wrench().is_finite() && command.setpoint.iter().all(|v| v.is_finite());
    if finite {
        Ok(())
    } else {
        Err(Reject::NonFinite)
    }
}

/// [`check_command`], and the vehicle's limits ([`command_limits`]).
pub fn check_command_within(command: &Command, (max_thrust, max_moment): (f64, f64)) -> Result<(), Reject> {
    check_command(command)?;
    if command.thrust.abs() > max_thrust || command.moment.iter().any(|m| m.abs() > max_moment) {
        return Err(Reject::BeyondLimits);
    }
    Ok(())
}

/// The largest thrust [N] and moment [N·m] a command may ask for: [`COMMAND_LIMIT_FACTOR`]
/// times what the vehicle's rotors can produce (no limit when they are unlimited).
pub fn command_limits(v: &swarm_common::params::VehicleParams) -> (f64, f64) {
    let max_thrust = 4.0 * v.rotor_limit();
    let max_moment = max_thrust * v.arm.max(v.torque_coeff);
    (COMMAND_LIMIT_FACTOR * max_thrust, COMMAND_LIMIT_FACTOR * max_moment)
}

/// A command further than this factor beyond what the vehicle can produce is garbage, not a
/// controller asking for more than the rotors give (which saturation handles).
pub const COMMAND_LIMIT_FACTOR: f64 = 10.0;

/// A state this fast [m/s] or spinning this fast [rad/s] has diverged: the UAV is faulted.
const EXPLODED_SPEED: f64 = 1e3;
const EXPLODED_RATE: f64 = 1e4;

/// Why a run ended, as decided by the simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct Ending {
    pub status: Status,
    pub reason: String,
}

/// Per-UAV bookkeeping kept by the world from ground truth and from the agent's reports.
#[derive(Debug, Clone)]
struct UavBook {
    start: Cell,
    goal: Cell,
    occupied: Cell,
    path: Vec<Cell>,
    arrival_time: Option<f64>,
    command: Option<Command>,
    intent: Option<(Intent, u64)>,
    stuck: Option<StuckReason>,
    saturated_ticks: u64,
    reversed_ticks: u64,
    /// What the rotors produced over the last integrated tick (zero before the first).
    applied: Wrench,
    /// Sim time of the tick the last accepted command answered.
    last_command_time: f64,
    failsafe: Option<Failsafe>,
    /// A new agent joined for this UAV while the failsafe flies it: its first command takes back.
    rejoined: bool,
    faulted: Option<String>,
    /// Waits and temporary goals reported by agents before the current one (a rejoined agent
    /// counts from zero).
    waits_before: u32,
    temporary_goals_before: u32,
}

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
    last_progress_time: f64,
    ending: Option<Ending>,
    failsafe: FailsafeParams,
    /// The failsafe's controller (the scenario's vehicle and gains).
    controller: Controller,
    heading: Vector3<f64>,
    events: Vec<EventRecord>,
    /// Largest thrust [N] and moment [N·m] a command may ask for (see [`COMMAND_LIMIT_FACTOR`]).
    command_limits: (f64, f64),
}

impl WorldSim {
    pub fn new(scenario: &Scenario) -> Self {
        let states: Vec<RigidBodyState> = scenario.uavs.iter().map(|u| u.initial).collect();
        let books = scenario
            .uavs
            .iter()
            .map(|u| UavBook {
                start: u.start,
                goal: u.goal,
                occupied: u.start,
                path: vec![u.start],
                arrival_time: None,
                command: None,
                intent: None,
                stuck: None,
                saturated_ticks: 0,
                reversed_ticks: 0,
                applied: Wrench::ZERO,
                last_command_time: 0.0,
                failsafe: None,
                rejoined: false,
                faulted: None,
                waits_before: 0,
                temporary_goals_before: 0,
            })
            .collect();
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
            last_progress_time: 0.0,
            ending: None,
            failsafe: scenario.failsafe.clone(),
            controller: Controller::new(&scenario.vehicle, &scenario.controller),
            heading: Vector3::from(scenario.controller.heading).normalize(),
            events: Vec::new(),
            command_limits: command_limits(&scenario.vehicle),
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

    pub fn states(&self) -> &[RigidBodyState] {
        self.fleet.states()
    }

    /// Every UAV's observation at the current tick: its state, and what lies within its
    /// sensing range, with the intents of the UAVs in range (the only way claims travel).
    pub fn observations(&self) -> Vec<Observation> {
        let states = self.fleet.states();
        let positions: Vec<Vector3<f64>> = states.iter().map(|s| s.x).collect();
        let perceptions = self.sensing.perceive(&positions, &self.obstacle_columns);
        let time = self.time();
        perceptions
            .into_iter()
            .enumerate()
            .map(|(i, p)| Observation {
                id: i as UavId,
                tick: self.tick,
                time,
                state: StateMsg::from(&states[i]),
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
            .collect()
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

    /// The agent flying `id` is gone (its liveliness token vanished): the failsafe takes over
    /// at once.
    pub fn agent_lost(&mut self, id: UavId) {
        let time = self.time();
        self.events.push(event(time, id, EventKind::Lost, "liveliness token vanished".into()));
        self.books[id as usize].rejoined = false;
        self.engage_failsafe(id as usize, "agent lost (liveliness)".into());
    }

    /// The agent flying `id` missed the tick deadline: the world stops waiting for it,
    /// holds its last command, and the failsafe takes over after `[failsafe] loss_timeout`.
    pub fn agent_silent(&mut self, id: UavId, deadline_s: f64) {
        let time = self.time();
        self.events.push(event(
            time,
            id,
            EventKind::Silent,
            format!("no command within the {deadline_s:.1} s tick deadline"),
        ));
    }

    /// A new agent joined for `id` (after a loss); its first command takes over from the
    /// failsafe.
    pub fn agent_rejoined(&mut self, id: UavId) {
        let time = self.time();
        let book = &mut self.books[id as usize];
        book.rejoined = true;
        self.events.push(event(
            time,
            id,
            EventKind::Rejoined,
            format!("starts from {}", cell_text(self.resume_cell(id))),
        ));
    }

    /// The cell a (re)joining agent starts from: where the failsafe flies to, or the start
    /// cell before the clock runs.
    pub fn resume_cell(&self, id: UavId) -> Cell {
        let book = &self.books[id as usize];
        book.failsafe.as_ref().map_or(book.occupied, |f| f.cell)
    }

    /// True when a rejoined agent's first command is awaited for `id` (the failsafe flies it
    /// until then).
    pub fn awaits_agent(&self, id: UavId) -> bool {
        self.books.get(id as usize).is_some_and(|b| b.failsafe.is_some() && b.rejoined)
    }

    /// True when the failsafe flies `id` (nobody waits for its commands).
    pub fn in_failsafe(&self, id: UavId) -> bool {
        self.books.get(id as usize).is_some_and(|b| b.failsafe.is_some() || b.faulted.is_some())
    }

    /// Everything that happened to the UAVs, in order (`events.csv`).
    pub fn events(&self) -> &[EventRecord] {
        &self.events
    }

    /// Puts the events of the current time in UAV order (each UAV's own in the order they
    /// happened). Within a tick, the agents' commands, losses and rejoins reach the world in
    /// whatever order the bus delivers them; ordered, `events.csv` is the same bytes from run
    /// to run and from one engine to the other. Called as a tick is integrated and at the end.
    fn order_events(&mut self) {
        let time = self.time();
        let from = self.events.partition_point(|e| e.time_s < time);
        self.events[from..].sort_by_key(|e| e.uav);
    }

    /// The fault events (`summary.json` `faults`).
    pub fn faults(&self) -> Vec<EventRecord> {
        self.events.iter().filter(|e| e.event.is_fault()).cloned().collect()
    }

    fn engage_failsafe(&mut self, i: usize, reason: String) {
        let time = self.time();
        let book = &mut self.books[i];
        if book.failsafe.is_some() || book.faulted.is_some() {
            return;
        }
        let cell = book
            .command
            .as_ref()
            .and_then(|c| self.room.cell_containing(&Vector3::from(c.setpoint)))
            .unwrap_or(book.occupied);
        let rank = book.intent.map_or(i as u32, |(intent, _)| intent.rank);
        let fs = Failsafe::engage(time, cell, book.occupied, rank, reason.clone()).with_heading(self.heading);
        book.intent = Some((fs.intent(), self.tick));
        book.failsafe = Some(fs);
        self.events.push(event(
            time,
            i as UavId,
            EventKind::Failsafe,
            format!("{reason}; holds at {}", cell_text(cell)),
        ));
    }

    /// The last command held for a UAV.
    pub fn command(&self, id: UavId) -> Option<&Command> {
        self.books.get(id as usize)?.command.as_ref()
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
        let timeout = self.failsafe.loss_timeout;
        for i in 0..self.books.len() {
            let b = &self.books[i];
            let silent_for = time - b.last_command_time;
            if b.failsafe.is_none() && b.faulted.is_none() && silent_for >= timeout - 1e-9 {
                self.engage_failsafe(
                    i,
                    format!("no command for {silent_for:.2} s ([failsafe] loss_timeout = {timeout} s)"),
                );
            }
        }
        let commands = self.wrenches(time);
        let start_states: Vec<RigidBodyState> = self.fleet.states().to_vec();
        let steps = self.sim.steps_per_tick();
        let mut actuations: Vec<Actuation> = Vec::new();
        for step in 0..steps {
            let a = self.fleet.advance(&commands, 1, self.sim.dt);
            if step == 0 {
                actuations = a;
            }
            let t = time + (step + 1) as f64 * self.sim.dt;
            self.check_faults(t, &start_states);
            self.check_collisions(t);
        }
        for (book, a) in self.books.iter_mut().zip(&actuations) {
            book.saturated_ticks += a.saturated as u64;
            book.reversed_ticks += a.reversed as u64;
            book.applied = a.applied;
        }
        let rows = start_states.iter().enumerate().map(|(i, s)| self.row(time, i, *s)).collect();
        self.rows_until = Some(self.tick);
        self.tick += 1;
        self.update_occupancy();
        // The failsafes' claims, fresh every tick, so the agents can commit around them.
        for book in &mut self.books {
            if let Some(fs) = &book.failsafe {
                book.intent = Some((fs.intent(), self.tick));
            }
        }
        self.check_end();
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

    /// A UAV whose state turned non-finite or exploded is faulted: put back to its state at
    /// the start of the tick and frozen there (rotors idle); the others fly on.
    fn check_faults(&mut self, time: f64, start_states: &[RigidBodyState]) {
        for i in 0..self.books.len() {
            if !self.fleet.is_active(i) {
                continue;
            }
            let s = self.fleet.state(i);
            let why = if !s.is_finite() {
                Some("its state became NaN or infinite".to_string())
            } else if s.v.norm() > EXPLODED_SPEED || s.omega.norm() > EXPLODED_RATE {
                Some(format!("its state exploded (|v| = {:.3e} m/s, |Ω| = {:.3e} rad/s)", s.v.norm(), s.omega.norm()))
            } else {
                None
            };
            if let Some(why) = why {
                self.fleet.set_state(i, start_states[i]);
                self.fleet.set_active(i, false);
                let book = &mut self.books[i];
                book.failsafe = None;
                book.faulted = Some(format!("{why} at t = {time:.3} s; frozen at its last finite state"));
                self.events.push(event(time, i as UavId, EventKind::Faulted, why));
            }
        }
    }

    fn check_collisions(&mut self, time: f64) {
        let positions: Vec<Vector3<f64>> = self.fleet.states().iter().map(|s| s.x).collect();
        if let Some(d) = collision::min_separation(&positions) {
            self.min_separation = Some(self.min_separation.map_or(d, |m: f64| m.min(d)));
        }
        for c in collision::detect(&positions, self.radius, &self.obstacles) {
            let record = match c {
                Collision::Uavs { a, b, distance } => CollisionRecord {
                    time_s: time,
                    kind: CollisionKind::Uav,
                    uavs: vec![a as u32, b as u32],
                    cell: None,
                    wall: None,
                    distance_m: distance,
                },
                Collision::Obstacle { uav, cell, distance } => CollisionRecord {
                    time_s: time,
                    kind: CollisionKind::Obstacle,
                    uavs: vec![uav as u32],
                    cell: Some(cell),
                    wall: None,
                    distance_m: distance,
                },
                Collision::Boundary { uav, wall, penetration } => CollisionRecord {
                    time_s: time,
                    kind: CollisionKind::Boundary,
                    uavs: vec![uav as u32],
                    cell: None,
                    wall: Some(format!("{wall:?}")),
                    distance_m: self.radius - penetration,
                },
            };
            // A contact that persists over several sub-steps is one collision.
            let known = self.collisions.iter().any(|k| {
                k.kind == record.kind && k.uavs == record.uavs && k.cell == record.cell && k.wall == record.wall
            });
            if !known {
                self.collisions.push(record);
            }
        }
    }

    /// A UAV occupies a cell once it is within `arrive_tol` of its centre and slower than
    /// 0.1 m/s (docs/coordination.md §1); entering a new cell is progress.
    fn update_occupancy(&mut self) {
        let time = self.time();
        let mut arrivals = Vec::new();
        for (i, (book, s)) in self.books.iter_mut().zip(self.fleet.states()).enumerate() {
            let Some(cell) = self.room.cell_containing(&s.x) else { continue };
            let settled = self.room.settled_cell(&s.x, &s.v, self.sim.arrive_tol) == Some(cell);
            if settled && cell != book.occupied {
                book.occupied = cell;
                book.path.push(cell);
                self.last_progress_time = time;
            }
            // Arrival also asks for a hover: upright and not turning, so that a UAV that starts
            // on its goal upside down (Lee 2010's recovery case) has not arrived until it has
            // recovered.
            let hovering = s.r[(2, 2)] > ARRIVAL_MIN_UPRIGHT && s.omega.norm() < ARRIVAL_MAX_RATE;
            if settled && hovering && cell == book.goal && book.arrival_time.is_none() {
                book.arrival_time = Some(time);
                arrivals.push((i, cell));
            }
        }
        for (i, cell) in arrivals {
            self.events.push(event(time, i as UavId, EventKind::Arrived, cell_text(cell)));
        }
    }

    fn check_end(&mut self) {
        if self.ending.is_some() {
            return;
        }
        let time = self.time();
        // UAVs the failsafe has put down (or holds for good) and faulted ones are out of the
        // run: nothing more will happen to them unless an agent joins again.
        let out_of_run = |b: &UavBook| {
            b.faulted.is_some()
                || b.failsafe.as_ref().is_some_and(|f| {
                    !b.rejoined
                        && (f.phase == Phase::Landed
                            || (self.failsafe.action == swarm_common::params::FailsafeAction::Hold
                                && f.occupied == f.cell))
                })
        };
        let unfinished: Vec<usize> = (0..self.books.len())
            .filter(|&i| self.books[i].arrival_time.is_none() && !out_of_run(&self.books[i]))
            .collect();
        let lost: Vec<usize> = (0..self.books.len())
            .filter(|&i| self.books[i].arrival_time.is_none() && out_of_run(&self.books[i]))
            .collect();
        let ending = if let Some(c) = self.collisions.first() {
            Some((
                Status::Collision,
                format!("{} collision at t = {:.2} s involving UAV {:?}", c.kind, c.time_s, c.uavs),
            ))
        } else if unfinished.is_empty() && lost.is_empty() {
            Some((Status::Success, format!("all {} UAVs reached their goals", self.books.len())))
        } else if unfinished.is_empty() {
            let who: Vec<String> = lost
                .iter()
                .map(|&i| {
                    let b = &self.books[i];
                    match (&b.faulted, &b.failsafe) {
                        (Some(why), _) => format!("UAV {i} faulted ({why})"),
                        (None, Some(f)) => format!("UAV {i} {} by the failsafe ({})", f.phase.name(), f.reason),
                        (None, None) => format!("UAV {i}"),
                    }
                })
                .collect();
            Some((
                Status::Aborted,
                format!(
                    "{} of {} UAVs reached their goals; {}",
                    self.books.len() - lost.len(),
                    self.books.len(),
                    who.join("; ")
                ),
            ))
        } else if unfinished
            .iter()
            .all(|&i| matches!(self.books[i].intent, Some((Intent { mode: Mode::Stuck(_), .. }, _))))
        {
            let who: Vec<String> = unfinished
                .iter()
                .map(|&i| format!("UAV {i} ({})", self.books[i].stuck.map_or("stuck".to_owned(), |r| format!("{r:?}"))))
                .collect();
            Some((Status::Deadlock, format!("every UAV still flying reports it is stuck: {}", who.join(", "))))
        } else if time - self.last_progress_time >= self.sim.deadlock_time {
            Some((
                Status::Deadlock,
                format!(
                    "no UAV entered a new cell for {:.1} s (sim.deadlock_time); UAVs {:?} have not arrived",
                    self.sim.deadlock_time, unfinished
                ),
            ))
        } else if time >= self.sim.max_time {
            Some((
                Status::Timeout,
                format!("sim.max_time = {} s reached; UAVs {:?} have not arrived", self.sim.max_time, unfinished),
            ))
        } else {
            None
        };
        self.ending = ending.map(|(status, reason)| Ending { status, reason });
    }

    /// Ends the run from outside (a signal, a lost world clock): status aborted.
    pub fn abort(&mut self, reason: String) {
        if self.ending.is_none() {
            self.ending = Some(Ending { status: Status::Aborted, reason });
        }
    }

    pub fn collisions(&self) -> &[CollisionRecord] {
        &self.collisions
    }

    pub fn min_separation(&self) -> Option<f64> {
        self.min_separation
    }

    /// The per-UAV part of `summary.json`.
    pub fn uav_summaries(&self) -> Vec<UavSummary> {
        self.books
            .iter()
            .enumerate()
            .map(|(i, b)| UavSummary {
                id: i as u32,
                start: b.start,
                goal: b.goal,
                reached: b.arrival_time.is_some(),
                arrival_time_s: b.arrival_time,
                moves: (b.path.len() - 1) as u32,
                waits: b.waits_before + b.command.as_ref().map_or(0, |c| c.waits),
                temporary_goals: b.temporary_goals_before + b.command.as_ref().map_or(0, |c| c.temporary_goals),
                path: b.path.clone(),
                stuck: b.stuck,
                saturated_ticks: b.saturated_ticks,
                reversed_ticks: b.reversed_ticks,
                failsafe: b.failsafe.as_ref().map(|f| f.phase.name().to_owned()),
                faulted: b.faulted.clone(),
            })
            .collect()
    }
}

fn event(time_s: f64, uav: UavId, kind: EventKind, detail: String) -> EventRecord {
    EventRecord { time_s, uav, event: kind, detail }
}

/// A cell as `[i,j,k]`.
fn cell_text(c: Cell) -> String {
    format!("[{},{},{}]", c.0[0], c.0[1], c.0[2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_common::controller::Setpoint;
    use swarm_common::intent::Mode;

    fn command(thrust: f64, setpoint: [f64; 3]) -> Command {
        Command {
            id: 0,
            tick: 0,
            thrust,
            moment: [0.0; 3],
            setpoint,
            intent: Intent { rank: 0, occupied: Cell::new(0, 0, 0), target: None, proposal: None, mode: Mode::Holding },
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
