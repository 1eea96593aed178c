//! The onboard failsafe of a UAV whose agent is lost, flown by the world (after PX4's
//! offboard-loss failsafe). Plain data and functions: the simulation decides when it takes
//! over and feeds it the UAV's state and what the other UAVs hold or claim.
//!
//! It holds at the last set-point for `[failsafe] hold_time`, then (action `land`) descends
//! straight down cell by cell to the lowest free cell of its column. It moves into a cell only
//! when no other UAV is in it, holds it or claims it (target or proposal): the failsafe yields
//! to everyone. It publishes what it does as an intent, fresh every tick, so the agents see a
//! neighbour that holds its cell, or moves down, and plan around it.

use nalgebra::Vector3;
use swarm_common::controller::{Controller, Setpoint};
use swarm_common::grid::{Cell, Occupancy, Room};
use swarm_common::intent::{Intent, Mode, Trail};
use swarm_common::params::{FailsafeAction, FailsafeParams, SimParams};
use swarm_common::state::{RigidBodyState, Wrench};

/// Where the failsafe is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Phase {
    /// Holding at the set-point of `cell`'s centre since `since` [s].
    Hold { since: f64 },
    /// Flying down into `cell` (the set-point).
    Descend,
    /// Settled in the lowest free cell of its column.
    Landed,
}

impl Phase {
    pub fn name(&self) -> &'static str {
        match self {
            Phase::Hold { .. } => "hold",
            Phase::Descend => "descend",
            Phase::Landed => "landed",
        }
    }
}

/// One UAV's failsafe.
#[derive(Debug, Clone, PartialEq)]
pub struct Failsafe {
    pub phase: Phase,
    /// The cell whose centre it flies to.
    pub cell: Cell,
    /// The cell it is settled in (as the world last saw it).
    pub occupied: Cell,
    /// The rank it keeps in its intent.
    pub rank: u32,
    /// Why it took over, for the summary.
    pub reason: String,
    /// Heading b1d it keeps (the scenario's `[controller] heading`, normalised).
    pub heading: Vector3<f64>,
}

/// What the failsafe did this tick, worth an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    Descending(Cell),
    Landed(Cell),
}

impl Failsafe {
    /// Takes over at `time`, holding at `cell` (the last set-point's cell) while settled in
    /// `occupied`.
    pub fn engage(time: f64, cell: Cell, occupied: Cell, rank: u32, reason: String) -> Self {
        Self { phase: Phase::Hold { since: time }, cell, occupied, rank, reason, heading: Vector3::x() }
    }

    /// The same, keeping heading `b1d` instead of +x.
    pub fn with_heading(self, b1d: Vector3<f64>) -> Self {
        Self { heading: b1d.normalize(), ..self }
    }

    /// The claim it broadcasts: the cell it is in, and the cell it flies to when that differs.
    pub fn intent(&self) -> Intent {
        let target = (self.cell != self.occupied).then_some(self.cell);
        let mode = if target.is_some() { Mode::Moving } else { Mode::Holding };
        Intent {
            rank: self.rank,
            occupied: self.occupied,
            target,
            proposal: None,
            mode,
            push: None,
            trail: Trail::EMPTY,
        }
    }

    /// One control tick: updates the phase from the UAV's settled cell (`settled`, if it is
    /// settled in one) and the cells others hold or claim (`taken`), and returns the wrench.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        time: f64,
        state: &RigidBodyState,
        settled: Option<Cell>,
        params: &FailsafeParams,
        room: &Room,
        obstacles: &Occupancy,
        taken: impl Fn(Cell) -> bool,
        controller: &Controller,
    ) -> (Wrench, Option<Transition>) {
        if let Some(cell) = settled {
            self.occupied = cell;
        }
        let at_setpoint = settled == Some(self.cell);
        let mut transition = None;
        match self.phase {
            Phase::Hold { since } if params.action == FailsafeAction::Land && time >= since + params.hold_time => {
                if at_setpoint {
                    transition = self.try_descend(room, obstacles, &taken);
                }
            }
            Phase::Descend if at_setpoint => transition = self.try_descend(room, obstacles, &taken),
            Phase::Hold { .. } | Phase::Descend | Phase::Landed => {}
        }
        let setpoint = Setpoint::hold(room.centre(self.cell), self.heading);
        (controller.update(state, &setpoint).wrench, transition)
    }

    fn try_descend(&mut self, room: &Room, obstacles: &Occupancy, taken: &impl Fn(Cell) -> bool) -> Option<Transition> {
        let below = self.cell.step(2, -1);
        if !room.contains(below) || obstacles.is_blocked(below) {
            self.phase = Phase::Landed;
            return Some(Transition::Landed(self.cell));
        }
        if taken(below) {
            // Someone is there or wants it: wait where we are.
            self.phase = Phase::Descend;
            return None;
        }
        self.phase = Phase::Descend;
        self.cell = below;
        Some(Transition::Descending(below))
    }
}

/// True when `state` is settled in `cell` (within `arrive_tol` of its centre, slower than the
/// arrival speed; docs/coordination.md §1).
pub fn settled_in(room: &Room, sim: &SimParams, state: &RigidBodyState) -> Option<Cell> {
    room.settled_cell(&state.x, &state.v, sim.arrive_tol)
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_common::params::{ControllerGains, VehicleParams};

    fn hover_at(room: &Room, cell: Cell) -> RigidBodyState {
        RigidBodyState::at_rest(room.centre(cell))
    }

    fn setup() -> (Room, Occupancy, Controller, FailsafeParams) {
        let room = Room { size: [4, 4, 4], cell: 1.0 };
        let vehicle = VehicleParams::default();
        let controller = Controller::new(&vehicle, &ControllerGains::default());
        (room, Occupancy::empty(room), controller, FailsafeParams::default())
    }

    #[test]
    fn holds_then_descends_into_free_cells_only_and_lands_on_the_floor() {
        let (room, obstacles, controller, params) = setup();
        let start = Cell::new(1, 1, 2);
        let mut fs = Failsafe::engage(0.0, start, start, 3, "test".into());
        let state = hover_at(&room, start);
        // Holding: no move before hold_time.
        let (_, t) = fs.step(4.9, &state, Some(start), &params, &room, &obstacles, |_| false, &controller);
        assert_eq!((t, fs.cell, fs.intent().mode), (None, start, Mode::Holding));
        // A claimed cell below: it waits.
        let below = start.step(2, -1);
        let (_, t) = fs.step(5.0, &state, Some(start), &params, &room, &obstacles, |c| c == below, &controller);
        assert_eq!((t, fs.cell), (None, start));
        // Free: it goes, and says so in its intent.
        let (_, t) = fs.step(5.01, &state, Some(start), &params, &room, &obstacles, |_| false, &controller);
        assert_eq!(t, Some(Transition::Descending(below)));
        assert_eq!(
            fs.intent(),
            Intent {
                rank: 3,
                occupied: start,
                target: Some(below),
                proposal: None,
                mode: Mode::Moving,
                push: None,
                trail: Trail::EMPTY
            }
        );
        // Not settled yet: no further move.
        let (_, t) = fs.step(6.0, &state, None, &params, &room, &obstacles, |_| false, &controller);
        assert_eq!(t, None);
        let floor = below.step(2, -1);
        let (_, t) =
            fs.step(9.0, &hover_at(&room, below), Some(below), &params, &room, &obstacles, |_| false, &controller);
        assert_eq!(t, Some(Transition::Descending(floor)));
        let (_, t) =
            fs.step(12.0, &hover_at(&room, floor), Some(floor), &params, &room, &obstacles, |_| false, &controller);
        assert_eq!((t, fs.phase), (Some(Transition::Landed(floor)), Phase::Landed));
        assert_eq!(fs.intent().mode, Mode::Holding);
    }

    #[test]
    fn lands_on_top_of_an_obstacle_and_hold_action_never_descends() {
        let (room, mut obstacles, controller, mut params) = setup();
        let start = Cell::new(1, 1, 2);
        obstacles.block(start.step(2, -1));
        let mut fs = Failsafe::engage(0.0, start, start, 0, "test".into());
        let state = hover_at(&room, start);
        let (_, t) = fs.step(5.0, &state, Some(start), &params, &room, &obstacles, |_| false, &controller);
        assert_eq!(t, Some(Transition::Landed(start)));

        params.action = FailsafeAction::Hold;
        let mut fs = Failsafe::engage(0.0, start, start, 0, "test".into());
        let (_, t) =
            fs.step(100.0, &state, Some(start), &params, &room, &Occupancy::empty(room), |_| false, &controller);
        assert_eq!((t, fs.phase), (None, Phase::Hold { since: 0.0 }));
    }

    #[test]
    fn the_wrench_holds_a_hovering_uav() {
        let (room, obstacles, controller, params) = setup();
        let cell = Cell::new(2, 2, 2);
        let mut fs = Failsafe::engage(0.0, cell, cell, 0, "test".into());
        let (w, _) =
            fs.step(0.0, &hover_at(&room, cell), Some(cell), &params, &room, &obstacles, |_| false, &controller);
        let weight = VehicleParams::default().mass * swarm_common::GRAVITY;
        assert!((w.thrust - weight).abs() < 1e-9 && w.moment.norm() < 1e-9, "{w:?}");
    }
}
