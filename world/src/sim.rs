//! The world's simulation, tick by tick, with no bus and no clock: it builds each UAV's
//! observation, takes the agents' commands, integrates the physics sub-steps under
//! zero-order hold, detects collisions and cell entries, and decides when the run ends.
//! The process shell ([`crate::runtime`]) only moves messages in and out of it, so a
//! lockstep run is reproducible bit for bit, and a test or a benchmark can drive it alone.

use nalgebra::Vector3;
use swarm_common::grid::{Cell, Occupancy, Room};
use swarm_common::intent::{Intent, Mode, UavId};
use swarm_common::params::SimParams;
use swarm_common::protocol::world_to_agent::StateMsg;
use swarm_common::protocol::{Command, Neighbour, Observation};
use swarm_common::scenario::Scenario;
use swarm_common::state::{RigidBodyState, Wrench};
use swarm_common::summary::{CollisionRecord, Status, UavSummary};

use crate::collision::{self, Collision};
use crate::fleet::Fleet;
use crate::mixer::Actuation;
use crate::sensing::{ObstacleColumns, Sensing};

/// At arrival, the body's b3 axis must be within about 10° of vertical (cos 10° ≈ 0.985).
const ARRIVAL_MIN_UPRIGHT: f64 = 0.985;
/// At arrival, the body must turn slower than this [rad/s].
const ARRIVAL_MAX_RATE: f64 = 0.1;

/// One row of `trajectory.csv`: a UAV's state at a tick, what its rotors produced over the
/// following interval, and its set-point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryRow {
    pub time: f64,
    pub id: UavId,
    pub state: RigidBodyState,
    pub applied: Wrench,
    pub setpoint: Vector3<f64>,
}

/// Checks what the plant must never receive: a command whose thrust, moment or set-point is
/// NaN or infinite is refused (the rotors' saturation stays the only physical limit).
pub fn check_command(command: &Command) -> Result<(), &'static str> {
    let finite = command.wrench().is_finite() && command.setpoint.iter().all(|v| v.is_finite());
    if finite {
        Ok(())
    } else {
        Err("non_finite")
    }
}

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
    stuck: Option<String>,
    saturated_ticks: u64,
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
    collisions: Vec<CollisionRecord>,
    min_separation: Option<f64>,
    last_progress_time: f64,
    ending: Option<Ending>,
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
            })
            .collect();
        let mut sim = Self {
            room: scenario.room,
            obstacles: scenario.obstacles.clone(),
            obstacle_columns: ObstacleColumns::new(&scenario.obstacles),
            sim: scenario.sim.clone(),
            radius: scenario.vehicle.radius,
            hover_thrust: scenario.vehicle.mass * swarm_common::GRAVITY,
            fleet: Fleet::new(states, &scenario.vehicle),
            sensing: Sensing::new(scenario.sensing.range),
            books,
            tick: 0,
            collisions: Vec::new(),
            min_separation: None,
            last_progress_time: 0.0,
            ending: None,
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
    /// The caller has checked that `command.id` is one of this run's UAVs.
    pub fn set_command(&mut self, command: Command) {
        let book = &mut self.books[command.id as usize];
        book.stuck = match command.intent.mode {
            Mode::Stuck(reason) => Some(format!("{reason:?}")),
            Mode::Holding | Mode::Moving | Mode::Arrived => None,
        };
        book.intent = Some((command.intent, command.tick));
        book.command = Some(command);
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
        let commands: Vec<Wrench> = self
            .books
            .iter()
            .map(|b| {
                b.command
                    .as_ref()
                    .map_or(Wrench { thrust: self.hover_thrust, moment: Vector3::zeros() }, Command::wrench)
            })
            .collect();
        let start_states: Vec<RigidBodyState> = self.fleet.states().to_vec();
        let steps = self.sim.steps_per_tick();
        let mut actuations: Vec<Actuation> = Vec::new();
        for step in 0..steps {
            let a = self.fleet.advance(&commands, 1, self.sim.dt);
            if step == 0 {
                actuations = a;
            }
            self.check_collisions(time + (step + 1) as f64 * self.sim.dt);
        }
        let rows = start_states
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let book = &mut self.books[i];
                if actuations[i].saturated {
                    book.saturated_ticks += 1;
                }
                TrajectoryRow {
                    time,
                    id: i as UavId,
                    state: *s,
                    applied: actuations[i].applied,
                    setpoint: book.command.as_ref().map_or(self.room.centre(book.start), |c| Vector3::from(c.setpoint)),
                }
            })
            .collect();
        self.tick += 1;
        self.update_occupancy();
        self.check_end();
        rows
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
                    kind: "uav".into(),
                    uavs: vec![a as u32, b as u32],
                    cell: None,
                    wall: None,
                    distance_m: distance,
                },
                Collision::Obstacle { uav, cell, distance } => CollisionRecord {
                    time_s: time,
                    kind: "obstacle".into(),
                    uavs: vec![uav as u32],
                    cell: Some(cell),
                    wall: None,
                    distance_m: distance,
                },
                Collision::Boundary { uav, wall, penetration } => CollisionRecord {
                    time_s: time,
                    kind: "boundary".into(),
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
    /// 0.1 m/s (SPEC §4); entering a new cell is progress.
    fn update_occupancy(&mut self) {
        let time = self.time();
        for (book, s) in self.books.iter_mut().zip(self.fleet.states()) {
            let Some(cell) = self.room.cell_containing(&s.x) else { continue };
            let settled =
                (s.x - self.room.centre(cell)).norm() < self.sim.arrive_tol && s.v.norm() < SimParams::ARRIVE_SPEED;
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
            }
        }
    }

    fn check_end(&mut self) {
        if self.ending.is_some() {
            return;
        }
        let time = self.time();
        let unfinished: Vec<usize> = (0..self.books.len()).filter(|&i| self.books[i].arrival_time.is_none()).collect();
        let ending = if let Some(c) = self.collisions.first() {
            Some((
                Status::Collision,
                format!("{} collision at t = {:.2} s involving UAV {:?}", c.kind, c.time_s, c.uavs),
            ))
        } else if unfinished.is_empty() {
            Some((Status::Success, format!("all {} UAVs reached their goals", self.books.len())))
        } else if unfinished
            .iter()
            .all(|&i| matches!(self.books[i].intent, Some((Intent { mode: Mode::Stuck(_), .. }, _))))
        {
            let who: Vec<String> = unfinished
                .iter()
                .map(|&i| format!("UAV {i} ({})", self.books[i].stuck.as_deref().unwrap_or("stuck")))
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
                waits: b.command.as_ref().map_or(0, |c| c.waits),
                temporary_goals: b.command.as_ref().map_or(0, |c| c.temporary_goals),
                path: b.path.clone(),
                stuck: b.stuck.clone(),
                saturated_ticks: b.saturated_ticks,
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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
        }
    }

    #[test]
    fn non_finite_commands_are_refused() {
        assert_eq!(check_command(&command(42.0, [0.5; 3])), Ok(()));
        assert_eq!(check_command(&command(f64::NAN, [0.5; 3])), Err("non_finite"));
        assert_eq!(check_command(&command(f64::INFINITY, [0.5; 3])), Err("non_finite"));
        assert_eq!(check_command(&command(42.0, [0.5, f64::NAN, 0.5])), Err("non_finite"));
    }
}
