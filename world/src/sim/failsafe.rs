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
    /// In continuous motion, the agent's last claim: every cell of it stays held until the
    /// UAV has settled in `cell`, since its sphere may still lie across any of them.
    pub keep: Option<Intent>,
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
        Self { phase: Phase::Hold { since: time }, cell, occupied, rank, reason, heading: Vector3::x(), keep: None }
    }

    /// The same, holding every cell of `intent` (the agent's last claim) until settled in
    /// `cell`: a UAV flying through a chain of held cells (continuous motion).
    pub fn keeping(self, intent: Intent) -> Self {
        Self { keep: Some(intent), ..self }
    }

    /// The same, keeping heading `b1d` instead of +x.
    pub fn with_heading(self, b1d: Vector3<f64>) -> Self {
        Self { heading: b1d.normalize(), ..self }
    }

    /// The claim it broadcasts: the cell it is in, and the cell it flies to when that differs;
    /// while it keeps the agent's last claim, that claim (without its proposal or push).
    pub fn intent(&self) -> Intent {
        if let Some(kept) = self.keep {
            return Intent { rank: self.rank, proposal: None, push: None, ..kept };
        }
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
        if at_setpoint {
            // Settled: the sphere lies inside `cell` alone.
            self.keep = None;
        }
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

/// Below this speed [m/s] a UAV taken over in continuous motion holds the cell it is in.
const MOVING: f64 = 0.05;

/// Where a UAV taken over in continuous motion stops: from `here` (the cell its centre is in),
/// along the axis it flies on, the last cell of the straight run of `held` cells ahead. The
/// agent's reference could always stop inside what it held, at the end of such a run (or at
/// a corner, where it is at rest), so the failsafe flies on to that cell's centre instead of
/// turning back against the UAV's speed.
pub fn stop_cell(here: Cell, v: &Vector3<f64>, held: &[Cell]) -> Cell {
    if v.norm() < MOVING {
        return here;
    }
    let axis = v.iamax();
    // Not zero: the fastest axis of a speed of at least MOVING.
    let sign = v[axis].signum() as i32;
    let mut cell = here;
    while held.contains(&cell.step(axis, sign)) {
        cell = cell.step(axis, sign);
    }
    cell
}

/// True when `state` is settled in `cell` (within `arrive_tol` of its centre, slower than the
/// arrival speed; docs/coordination.md §1).
pub fn settled_in(room: &Room, sim: &SimParams, state: &RigidBodyState) -> Option<Cell> {
    room.settled_cell(&state.x, &state.v, sim.arrive_tol)
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_common::intent::{Priority, Push};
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
    fn a_uav_taken_over_between_cells_stops_at_the_end_of_the_run_it_holds() {
        let run = [Cell::new(2, 2, 1), Cell::new(2, 3, 1), Cell::new(2, 4, 1), Cell::new(3, 4, 1)];
        let here = run[1];
        // Flying +y: on to the last held cell of the straight run, not round the corner.
        assert_eq!(stop_cell(here, &Vector3::new(0.01, 1.3, 0.0), &run), run[2]);
        // Flying −y: back along the run to its first cell; slow: where it is.
        assert_eq!(stop_cell(here, &Vector3::new(0.0, -0.4, 0.0), &run), run[0]);
        assert_eq!(stop_cell(here, &Vector3::new(0.0, 0.04, 0.0), &run), here);
        assert_eq!(stop_cell(here, &Vector3::new(0.0, MOVING, 0.0), &run), run[2], "at 0.05 m/s it is moving");
        // Nothing held ahead (+z): where it is.
        assert_eq!(stop_cell(here, &Vector3::new(0.0, 0.0, 0.8), &run), here);
    }

    #[test]
    fn settled_is_near_a_cell_centre_and_slow() {
        let (room, _, _, _) = setup();
        let sim = SimParams::default();
        let cell = Cell::new(1, 2, 3);
        assert_eq!(settled_in(&room, &sim, &hover_at(&room, cell)), Some(cell));
        let moving = RigidBodyState { v: Vector3::new(0.5, 0.0, 0.0), ..hover_at(&room, cell) };
        assert_eq!(settled_in(&room, &sim, &moving), None);
        let off = RigidBodyState::at_rest(room.centre(cell) + Vector3::new(0.3, 0.0, 0.0));
        assert_eq!(settled_in(&room, &sim, &off), None);
    }

    #[test]
    fn a_kept_claim_is_broadcast_until_settled_in_the_stop_cell() {
        let (room, obstacles, controller, params) = setup();
        let (behind, from, to) = (Cell::new(1, 0, 2), Cell::new(1, 1, 2), Cell::new(1, 2, 2));
        let last = Intent {
            rank: 9,
            occupied: from,
            target: Some(to),
            proposal: Some(Cell::new(1, 3, 2)),
            mode: Mode::Moving,
            push: Some(Push {
                request: Some(Cell::new(1, 3, 2)),
                ..Push::with_priority(Priority { since: 3, origin: 9 })
            }),
            trail: Trail::from_cells(&[behind]).unwrap(),
        };
        let mut fs = Failsafe::engage(0.0, to, from, 4, "test".into()).keeping(last);
        let kept = Intent { rank: 4, proposal: None, push: None, ..last };
        assert_eq!(fs.intent(), kept, "its own rank, no proposal and no push: it asks nothing of anyone");
        assert!(fs.intent().held_cells().any(|c| c == behind), "the cell its sphere may still be in");
        let between = RigidBodyState { v: Vector3::new(0.0, 1.0, 0.0), ..hover_at(&room, from) };
        fs.step(0.5, &between, None, &params, &room, &obstacles, |_| false, &controller);
        fs.step(1.0, &hover_at(&room, from), Some(from), &params, &room, &obstacles, |_| false, &controller);
        assert_eq!(fs.intent(), kept, "settled elsewhere than the stop cell: still kept");
        fs.step(2.0, &hover_at(&room, to), Some(to), &params, &room, &obstacles, |_| false, &controller);
        assert_eq!((fs.intent().occupied, fs.intent().target, fs.keep), (to, None, None));
    }

    #[test]
    fn it_keeps_the_scenario_heading_normalised_and_turns_to_it() {
        let (room, obstacles, controller, params) = setup();
        let cell = Cell::new(2, 2, 2);
        let mut fs = Failsafe::engage(0.0, cell, cell, 0, "test".into()).with_heading(Vector3::new(0.0, 2.0, 0.0));
        assert_eq!(fs.heading, Vector3::y());
        let (w, _) =
            fs.step(0.0, &hover_at(&room, cell), Some(cell), &params, &room, &obstacles, |_| false, &controller);
        assert!(w.moment.z.abs() > 1e-3, "a UAV facing +x yaws toward +y: {w:?}");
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
