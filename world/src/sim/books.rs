//! What the world keeps per UAV, from ground truth and from its agent's reports: the cells it
//! occupied, its arrival, its agent's waits and temporary goals, the failsafe, and the events
//! (`events.csv`) and per-UAV summaries (`summary.json`) made from them.

use nalgebra::Vector3;
use swarm_common::grid::Cell;
use swarm_common::intent::{Intent, StuckReason, UavId};
use swarm_common::params::MotionKind;
use swarm_common::protocol::Command;
use swarm_common::scenario::UavSetup;
use swarm_common::state::Wrench;
use swarm_common::summary::{EventKind, EventRecord, UavSummary};

use super::containment::Tracker;
use super::failsafe::{self, Failsafe};
use super::histogram::LogHistogram;
use super::WorldSim;

/// At arrival, the body's b3 axis must be within about 10° of vertical (cos 10° ≈ 0.985).
const ARRIVAL_MIN_UPRIGHT: f64 = 0.985;

/// At arrival, the body must turn slower than this [rad/s].
const ARRIVAL_MAX_RATE: f64 = 0.1;

/// Per-UAV bookkeeping kept by the world from ground truth and from the agent's reports.
#[derive(Debug, Clone)]
pub(super) struct UavBook {
    pub(super) start: Cell,
    pub(super) goal: Cell,
    pub(super) occupied: Cell,
    pub(super) path: Vec<Cell>,
    /// When it arrived on its goal, while it stays there.
    pub(super) arrival_time: Option<f64>,
    pub(super) first_arrival: Option<f64>,
    pub(super) arrivals: u32,
    /// The obstacle cells its observations have carried so far: one bit per room cell.
    pub(super) sent_obstacles: Vec<u64>,
    pub(super) command: Option<Command>,
    pub(super) intent: Option<(Intent, u64)>,
    pub(super) stuck: Option<StuckReason>,
    pub(super) saturated_ticks: u64,
    pub(super) reversed_ticks: u64,
    /// What the rotors produced over the last integrated tick (zero before the first).
    pub(super) applied: Wrench,
    /// Sim time of the tick the last accepted command answered.
    pub(super) last_command_time: f64,
    pub(super) failsafe: Option<Failsafe>,
    /// A new agent joined for this UAV while the failsafe flies it: its first command takes back.
    pub(super) rejoined: bool,
    pub(super) faulted: Option<String>,
    /// Waits and temporary goals reported by agents before the current one (a rejoined agent
    /// counts from zero).
    pub(super) waits_before: u32,
    pub(super) temporary_goals_before: u32,
    /// Whether its sphere stays inside the cells it holds (`containment`).
    pub(super) containment: Tracker,
    /// Its tracking errors [m] (`tracking`).
    pub(super) tracking: LogHistogram,
}

impl UavBook {
    /// Marks the obstacle cell of room index `i` as sent; true when it was not before.
    pub(super) fn send_obstacle(&mut self, i: usize) -> bool {
        let (word, bit) = (i / 64, 1u64 << (i % 64));
        if word >= self.sent_obstacles.len() {
            self.sent_obstacles.resize(word + 1, 0);
        }
        let new = self.sent_obstacles[word] & bit == 0;
        self.sent_obstacles[word] |= bit;
        new
    }

    pub(super) fn new(u: &UavSetup) -> Self {
        UavBook {
            start: u.start,
            goal: u.goal,
            occupied: u.start,
            path: vec![u.start],
            arrival_time: None,
            first_arrival: None,
            arrivals: 0,
            sent_obstacles: Vec::new(),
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
            containment: Tracker::default(),
            tracking: LogHistogram::default(),
        }
    }
}

impl WorldSim {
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
    pub(super) fn order_events(&mut self) {
        let time = self.time();
        let from = self.events.partition_point(|e| e.time_s < time);
        self.events[from..].sort_by_key(|e| e.uav);
    }

    /// The fault events (`summary.json` `faults`).
    pub fn faults(&self) -> Vec<EventRecord> {
        self.events.iter().filter(|e| e.event.is_fault()).cloned().collect()
    }

    pub(super) fn engage_failsafe(&mut self, i: usize, reason: String) {
        let time = self.time();
        let book = &mut self.books[i];
        if book.failsafe.is_some() || book.faulted.is_some() {
            return;
        }
        let rank = book.intent.map_or(i as u32, |(intent, _)| intent.rank);
        let fs = match (self.motion, book.intent) {
            // Between cells, moving: it flies on to the end of the straight run it holds,
            // still holding every cell of the agent's last claim until settled there.
            (MotionKind::Continuous, Some((intent, _))) => {
                let state = &self.fleet.states()[i];
                let here = self.room.cell_containing(&state.x).unwrap_or(book.occupied);
                let held: Vec<Cell> = intent.held_cells().collect();
                let cell = failsafe::stop_cell(here, &state.v, &held);
                Failsafe::engage(time, cell, book.occupied, rank, reason.clone()).keeping(intent)
            }
            _ => {
                let cell = book
                    .command
                    .as_ref()
                    .and_then(|c| self.room.cell_containing(&Vector3::from(c.setpoint)))
                    .unwrap_or(book.occupied);
                Failsafe::engage(time, cell, book.occupied, rank, reason.clone())
            }
        }
        .with_heading(self.heading);
        let cell = fs.cell;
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

    /// A UAV occupies a cell once it is within `arrive_tol` of its centre and slower than
    /// 0.1 m/s (docs/coordination.md §1); in continuous motion once its centre is in it. It has
    /// arrived while it occupies its goal, once it was also upright and not turning there;
    /// settling in another cell ends the arrival.
    /// Progress and livelocks are judged from the cells entered (`progress`).
    pub(super) fn update_occupancy(&mut self) {
        let time = self.time();
        let mut arrivals = Vec::new();
        let mut departures = Vec::new();
        let mut entered = Vec::new();
        for (i, (book, s)) in self.books.iter_mut().zip(self.fleet.states()).enumerate() {
            let Some(cell) = self.room.cell_containing(&s.x) else { continue };
            let settled = self.room.settled_cell(&s.x, &s.v, self.sim.arrive_tol) == Some(cell);
            // In continuous motion a UAV flies through cells without settling in them.
            let passing = settled || self.motion == MotionKind::Continuous;
            if passing && cell != book.occupied {
                book.occupied = cell;
                book.path.push(cell);
                entered.push(i);
                if book.arrival_time.take().is_some() {
                    departures.push((i, cell));
                }
            }
            // Arrival also asks for a hover: upright and not turning, so that a UAV that starts
            // on its goal upside down (Lee 2010's recovery case) has not arrived until it has
            // recovered.
            let hovering = s.r[(2, 2)] > ARRIVAL_MIN_UPRIGHT && s.omega.norm() < ARRIVAL_MAX_RATE;
            if settled && hovering && cell == book.goal && book.arrival_time.is_none() {
                book.arrival_time = Some(time);
                book.first_arrival.get_or_insert(time);
                book.arrivals += 1;
                arrivals.push((i, cell));
            }
        }
        for (i, cell) in departures {
            self.events.push(event(time, i as UavId, EventKind::LeftGoal, cell_text(cell)));
        }
        for &(i, cell) in &arrivals {
            self.events.push(event(time, i as UavId, EventKind::Arrived, cell_text(cell)));
        }
        if !entered.is_empty() || !arrivals.is_empty() {
            let occupied: Vec<Cell> = self.books.iter().map(|b| b.occupied).collect();
            let on_goal = self.books.iter().filter(|b| b.arrival_time.is_some()).count();
            self.progress.observe(time, &occupied, &entered, on_goal);
        }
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
                // Measured on the rows written (engine::RunFiles).
                flown_m: 0.0,
                waits: b.waits_before + b.command.as_ref().map_or(0, |c| c.waits),
                temporary_goals: b.temporary_goals_before + b.command.as_ref().map_or(0, |c| c.temporary_goals),
                path: b.path.clone(),
                stuck: b.stuck,
                saturated_ticks: b.saturated_ticks,
                reversed_ticks: b.reversed_ticks,
                failsafe: b.failsafe.as_ref().map(|f| f.phase.name().to_owned()),
                faulted: b.faulted.clone(),
                first_arrival_s: b.first_arrival,
                arrivals: b.arrivals,
                tracking_error_m: super::tracking::summary(&b.tracking),
            })
            .collect()
    }
}

pub(super) fn event(time_s: f64, uav: UavId, kind: EventKind, detail: String) -> EventRecord {
    EventRecord { time_s, uav, event: kind, detail }
}

/// A cell as `[i,j,k]`.
pub(super) fn cell_text(c: Cell) -> String {
    format!("[{},{},{}]", c.0[0], c.0[1], c.0[2])
}
