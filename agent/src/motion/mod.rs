//! Continuous motion (`[motion] kind = "continuous"`, docs/coordination.md §11 and
//! docs/model.md §7): the chain of cells a UAV holds and the reference it flies through them,
//! as a plain function of its state and its policy's claims.
//!
//! # The held chain
//! The chain lists the cells the UAV holds, oldest first: the cells its sphere has not left yet
//! (its *trail*, published in [`Intent::trail`]), then the cell its policy occupies and, while
//! the policy flies to one, its target. The policy itself is unchanged: it decides one cell at a
//! time. What changes is when it counts a cell as reached ([`Motion::reached`]): not once
//! settled there, but as soon as the UAV may hold one cell more, so it claims the next cell
//! while still on its way. Two limits say when it may:
//! - at most `lookahead` held cells lie ahead of the cell containing the UAV;
//! - the next cell would lie within *reach* of the reference, measured along the chain:
//!   half the sensing range less the tracking margin (cell/2 − radius). Every UAV that may
//!   claim a cell is then within half the range of it, so two that may want the same cell see
//!   each other's claims, as the exclusivity argument needs.
//!
//! The real goal is the exception: it is reached only once settled in it, as in stop motion.
//! A trail cell is released once the collision spheres around both the UAV and its reference
//! are clear of it.
//!
//! # The reference
//! The reference runs along straight runs of the chain, from cell centre to cell centre, with
//! speed pieces from [`profile`]. It stops at the end of what it holds and at every corner
//! (where the chain turns), so the sphere stays on the axis of the cells it crosses. At every
//! control tick it checks that cruising one more tick would still leave room to brake before
//! the stop point, and brakes otherwise; it speeds up only as far as it can still stop in time
//! after the ramp. The stop point only moves forward (a held cell is never taken back), so the
//! UAV can always stop inside what it holds; it never counts on a cell it has not been granted.

pub mod profile;

use nalgebra::Vector3;
use swarm_common::controller::Setpoint;
use swarm_common::grid::{Cell, Room};
use swarm_common::intent::{Intent, Trail};
use swarm_common::params::{MotionParams, VehicleParams};

use profile::{braking_distance, reachable_speed, sustained_speed, Piece};

/// A trail cell is released once both spheres are this far clear of it [m].
const RELEASE_MARGIN: f64 = 0.01;
/// A ramp is started only to gain at least this much speed [m/s].
const MIN_SPEED_STEP: f64 = 0.02;
/// At a stop point when within this distance of it [m] (rounding of the braking ramp).
const AT_STOP: f64 = 1e-9;

/// What continuous motion needs to know, fixed for a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub max_speed: f64,
    pub max_accel: f64,
    /// Cells that may be held ahead of the one containing the UAV.
    pub lookahead: usize,
    /// How far along the chain from the reference a cell may be claimed [m].
    pub reach: f64,
    /// Control period [s].
    pub tick: f64,
    /// Collision radius [m].
    pub radius: f64,
    /// Settling tolerance for the real goal [m].
    pub arrive_tol: f64,
}

impl Limits {
    pub fn new(
        motion: &MotionParams,
        vehicle: &VehicleParams,
        room: &Room,
        sensing_range: f64,
        tick: f64,
        arrive_tol: f64,
    ) -> Self {
        let radius = vehicle.collision_radius();
        Self {
            max_speed: motion.max_speed,
            max_accel: motion.accel_limit(vehicle),
            lookahead: motion.lookahead as usize,
            reach: reach(sensing_range, room.cell, radius),
            tick,
            radius,
            arrive_tol,
        }
    }
}

impl Limits {
    /// The speed the reference cruises at [m/s]: the fastest at which a next cell granted as soon
    /// as it may be claimed arrives before braking for the current stop point must begin, so a
    /// free run is flown without stopping. A cell may be claimed once the stop point is within
    /// reach − cell of the reference (the reach rule) and once the UAV has entered the cell
    /// after the one it holds `lookahead` cells beyond, then (lookahead − ½) cells from the stop
    /// point (the lookahead rule); the claim takes up to [`GRANT_TICKS`] ticks. When that speed
    /// is below [`MIN_CRUISE`] (a short sensing range) the UAV rather hops from cell to cell
    /// at `max_speed`, stopping in each.
    pub fn cruise_speed(&self, cell: f64) -> f64 {
        let room = (self.reach - cell).min((self.lookahead as f64 - 0.5) * cell);
        let sustained = sustained_speed(room, GRANT_TICKS as f64 * self.tick, self.max_accel);
        if sustained >= MIN_CRUISE {
            sustained.min(self.max_speed)
        } else {
            self.max_speed
        }
    }
}

/// Ticks from the moment a UAV may claim a cell to the moment it holds it, with slack: it
/// proposes in the tick it may, commits in the next, and its reference decides in that tick.
pub const GRANT_TICKS: u32 = 3;
/// Ticks for which a released cell stays barred to the UAV that released it.
pub const BARRED_TICKS: u32 = 2;
/// Below this cruising speed [m/s] hopping from cell to cell is faster.
pub const MIN_CRUISE: f64 = 0.5;

/// Half the sensing range less the tracking margin cell/2 − radius [m].
pub fn reach(sensing_range: f64, cell: f64, radius: f64) -> f64 {
    sensing_range / 2.0 - (cell / 2.0 - radius)
}

/// One UAV's held chain and reference.
#[derive(Debug, Clone)]
pub struct Motion {
    room: Room,
    limits: Limits,
    /// Held cells, oldest first; never empty.
    chain: Vec<Cell>,
    /// Start of the current straight run (a cell centre).
    origin: Vector3<f64>,
    /// Its direction (a unit axis), or zero before the first run.
    dir: Vector3<f64>,
    /// The cell whose centre the run stops at.
    run_end: Cell,
    piece: Piece,
    /// Cells released lately, with the time of release.
    released: Vec<(Cell, f64)>,
}

impl Motion {
    /// At rest at the centre of `start`, holding it.
    pub fn new(room: Room, limits: Limits, start: Cell) -> Self {
        Self {
            room,
            limits,
            chain: vec![start],
            origin: room.centre(start),
            dir: Vector3::zeros(),
            run_end: start,
            piece: Piece::rest(0.0, 0.0),
            released: Vec::new(),
        }
    }

    /// The held cells, oldest first.
    pub fn chain(&self) -> &[Cell] {
        &self.chain
    }

    /// The cells the UAV may not fly back into at `time`
    /// ([`crate::coordination::CoordInput::trail`]): the held cells behind the chain's last one
    /// (its trail once the policy has entered the last), and the cells it released less than
    /// [`BARRED_TICKS`] ticks ago. The second part gives the neighbours that saw such a cell held
    /// the first chance to claim it: without it, a UAV pushed out of a cell by a neighbour would
    /// claim it back the moment it released it, before the neighbour had heard of the release.
    pub fn barred(&self, time: f64) -> Vec<Cell> {
        let recent = self.released.iter().filter(|(_, t)| time - t < (BARRED_TICKS as f64 - 0.5) * self.limits.tick);
        self.chain[..self.chain.len() - 1].iter().copied().chain(recent.map(|&(c, _)| c)).collect()
    }

    /// Releases the trail cells (those before `occupied`) that the spheres around `x` and
    /// around the reference at `time` have left, oldest first.
    pub fn release(&mut self, time: f64, x: &Vector3<f64>, occupied: Cell) {
        let reference = self.position_at(self.piece.at(time).s);
        let clear = self.limits.radius + RELEASE_MARGIN;
        while self.chain.len() > 1 && self.chain[0] != occupied {
            let cell = self.chain[0];
            if distance_to_cell(&self.room, cell, x) > clear && distance_to_cell(&self.room, cell, &reference) > clear {
                self.chain.remove(0);
                self.released.retain(|(_, t)| time - t < BARRED_TICKS as f64 * self.limits.tick);
                self.released.push((cell, time));
            } else {
                break;
            }
        }
    }

    /// The cell the policy counts as reached at `time` ([`crate::coordination::CoordInput::reached`]),
    /// given the cell it flies to (`target`), its real goal, and the UAV's position and velocity.
    pub fn reached(
        &self,
        time: f64,
        target: Option<Cell>,
        goal: Cell,
        x: &Vector3<f64>,
        v: &Vector3<f64>,
    ) -> Option<Cell> {
        let settled = self.room.settled_cell(x, v, self.limits.arrive_tol);
        let Some(to) = target else { return settled };
        if to == goal || self.chain.last() != Some(&to) {
            return settled;
        }
        let ahead = match self.room.cell_containing(x).and_then(|c| self.chain.iter().position(|&h| h == c)) {
            Some(i) => self.chain.len() - 1 - i,
            None => self.chain.len(),
        };
        let along = self.along_chain(self.piece.at(time).s, self.chain.len() - 1);
        (ahead < self.limits.lookahead && along + self.room.cell <= self.limits.reach).then_some(to)
    }

    /// Takes the policy's claims into the chain (a new target is appended) and returns the trail
    /// to publish with `intent`.
    pub fn take(&mut self, intent: &Intent) -> Trail {
        if let Some(target) = intent.target {
            if self.chain.last() != Some(&target) {
                debug_assert_eq!(self.chain.last().map(|c| c.manhattan(target)), Some(1), "a target next to the chain");
                self.chain.push(target);
            }
        }
        let occupied = self.chain.iter().rposition(|&c| c == intent.occupied).unwrap_or(0);
        Trail::from_cells(&self.chain[..occupied]).expect("a chain holds at most lookahead + 2 cells")
    }

    /// The reference at `time`, after deciding how to go on from there.
    pub fn reference(&mut self, time: f64, heading: Vector3<f64>) -> Setpoint {
        self.extend_run();
        if !self.piece.ramping_at(time) {
            let mut here = self.piece.at(time);
            let mut stop = self.stop_distance(here.s);
            if here.v == 0.0 && stop <= AT_STOP {
                if let Some(next) = self.after(self.run_end) {
                    self.origin = self.room.centre(self.run_end);
                    self.dir = self.room.centre(next) - self.origin;
                    self.dir /= self.dir.norm();
                    self.run_end = next;
                    self.extend_run();
                    self.piece = Piece::rest(time, 0.0);
                    here = self.piece.at(time);
                    stop = self.stop_distance(0.0);
                }
            }
            let (v, accel, tick) = (here.v, self.limits.max_accel, self.limits.tick);
            if v > 0.0 && stop - v * tick < braking_distance(v, accel) {
                self.piece = Piece::stop_within(time, here.s, v, stop);
            } else {
                let v1 = reachable_speed(v, stop, tick, accel, self.limits.cruise_speed(self.room.cell));
                if v1 - v >= MIN_SPEED_STEP {
                    self.piece = Piece::ramp(time, here.s, v, v1, accel);
                }
            }
        }
        let sample = self.piece.at(time);
        Setpoint {
            x: self.position_at(sample.s),
            v: self.dir * sample.v,
            a: self.dir * sample.a,
            jerk: self.dir * sample.jerk,
            snap: self.dir * sample.snap,
            ..Setpoint::hold(Vector3::zeros(), heading)
        }
    }

    /// Where the reference is at `time`, and its velocity, as decided so far (no new decision).
    pub fn peek(&self, time: f64) -> (Vector3<f64>, Vector3<f64>) {
        let sample = self.piece.at(time);
        (self.position_at(sample.s), self.dir * sample.v)
    }

    fn position_at(&self, s: f64) -> Vector3<f64> {
        self.origin + self.dir * s
    }

    /// The chain cell after `cell`.
    fn after(&self, cell: Cell) -> Option<Cell> {
        let i = self.chain.iter().rposition(|&c| c == cell)?;
        self.chain.get(i + 1).copied()
    }

    /// Moves the run's end on while the chain goes straight on from it.
    fn extend_run(&mut self) {
        if self.dir == Vector3::zeros() {
            return;
        }
        while let Some(next) = self.after(self.run_end) {
            let step = self.room.centre(next) - self.room.centre(self.run_end);
            if (step / step.norm() - self.dir).norm() > 1e-9 {
                break;
            }
            self.run_end = next;
        }
    }

    /// Distance from run position `s` to the run's stop point [m].
    fn stop_distance(&self, s: f64) -> f64 {
        ((self.room.centre(self.run_end) - self.origin).dot(&self.dir) - s).max(0.0)
    }

    /// Distance along the chain from run position `s` to the centre of chain cell `index` (at or
    /// after the run's end) [m].
    fn along_chain(&self, s: f64, index: usize) -> f64 {
        let end = self.chain.iter().rposition(|&c| c == self.run_end).unwrap_or(0);
        self.stop_distance(s) + index.saturating_sub(end) as f64 * self.room.cell
    }
}

/// The distance from `p` to the box of `cell` (0 inside) [m].
pub fn distance_to_cell(room: &Room, cell: Cell, p: &Vector3<f64>) -> f64 {
    let c = room.centre(cell);
    let half = room.cell / 2.0;
    let outside = (p - c).map(|d| (d.abs() - half).max(0.0));
    outside.norm()
}

#[cfg(test)]
mod tests;
