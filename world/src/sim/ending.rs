//! How a run ends: collisions, diverged states, and the end conditions (success, deadlock,
//! timeout, aborted) checked after every tick (docs/coordination.md §8).

use nalgebra::Vector3;
use swarm_common::intent::{Intent, Mode, UavId};
use swarm_common::state::RigidBodyState;
use swarm_common::summary::{CollisionKind, CollisionRecord, EventKind, Status};

use super::books::{event, UavBook};
use super::failsafe::Phase;
use super::progress::LIVELOCK_SIGHTINGS;
use super::WorldSim;
use crate::physics::collision::{self, Collision};

/// A state this fast [m/s] or spinning this fast [rad/s] has diverged: the UAV is faulted.
const EXPLODED_SPEED: f64 = 1e3;

const EXPLODED_RATE: f64 = 1e4;

/// Why a run ended, as decided by the simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct Ending {
    pub status: Status,
    pub reason: String,
}

impl WorldSim {
    /// A UAV whose state turned non-finite or exploded is faulted: put back to its state at
    /// the start of the tick and frozen there (rotors idle); the others fly on.
    pub(super) fn check_faults(&mut self, time: f64, start_states: &[RigidBodyState]) {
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

    /// The contacts and the closest approach after each physics sub-step of the tick that
    /// started at `time` from `start` (`steps[s]`: every UAV's position after sub-step s).
    pub(super) fn check_collisions(&mut self, time: f64, start: &[Vector3<f64>], steps: &[Vec<Vector3<f64>>]) {
        let swept = collision::sweep_tick(start, steps, self.radius, &self.obstacles);
        for (s, (found, nearest)) in swept.into_iter().enumerate() {
            self.record_contacts(time + (s + 1) as f64 * self.sim.dt, found, nearest);
        }
    }

    fn record_contacts(&mut self, time: f64, found: Vec<collision::Collision>, nearest: Option<f64>) {
        if let Some(d) = nearest {
            self.min_separation = Some(self.min_separation.map_or(d, |m: f64| m.min(d)));
        }
        for c in found {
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

    pub(super) fn check_end(&mut self) {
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
        } else if let Some(who) = self.progress.cycling(LIVELOCK_SIGHTINGS) {
            Some((
                Status::Livelock,
                livelock_reason(who, LIVELOCK_SIGHTINGS, time - self.progress.last_progress_time()),
            ))
        } else if time - self.progress.last_progress_time() >= self.sim.deadlock_time {
            let since = time - self.progress.last_progress_time();
            Some(match self.progress.cycling(2) {
                Some(who) => (Status::Livelock, livelock_reason(who, 2, since)),
                None => (
                    Status::Deadlock,
                    format!(
                        "no UAV came closer to its goal for {:.1} s (sim.deadlock_time); UAVs {:?} are not on their goals",
                        self.sim.deadlock_time, unfinished
                    ),
                ),
            })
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
            self.close_excursions();
        }
    }

    pub fn collisions(&self) -> &[CollisionRecord] {
        &self.collisions
    }

    pub fn min_separation(&self) -> Option<f64> {
        self.min_separation
    }
}

/// "livelock: UAVs 11, 19 …": who cycles, and for how long nobody came closer.
fn livelock_reason(who: &[UavId], sightings: u32, since: f64) -> String {
    let names: Vec<String> = who.iter().map(|u| u.to_string()).collect();
    format!(
        "livelock: UAVs {} keep moving through the same cells (one joint configuration seen {sightings} times) \
         while no UAV has come closer to its goal for {since:.1} s",
        names.join(", ")
    )
}

#[cfg(test)]
#[path = "ending_tests.rs"]
mod tests;
