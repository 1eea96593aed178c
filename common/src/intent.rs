//! What a UAV tells the UAVs around it (relayed by the world only within sensing range):
//! which cell it holds, which it is flying to, which it asks for, and its priority.

use serde::{Deserialize, Serialize};

use crate::grid::Cell;

/// A UAV's identifier: its index in the scenario's `[[uav]]` list.
pub type UavId = u32;

/// A UAV's coordination state, broadcast with every command (docs/coordination.md §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Intent {
    /// Priority rank: 0 is the highest; ties are broken by the lower id.
    pub rank: u32,
    /// The cell the UAV holds: the last cell it settled in.
    pub occupied: Cell,
    /// The cell it has committed to and is flying to; while moving it holds both.
    pub target: Option<Cell>,
    /// The cell it asks for this turn; it commits only if nobody objects.
    pub proposal: Option<Cell>,
    /// What it is doing.
    pub mode: Mode,
    /// PIBT-family policies only (docs/coordination.md §10): the priority it acts with and
    /// the cell it asks a neighbour to vacate. `None` under the paper's rules, which rank by
    /// `rank` alone.
    pub push: Option<Push>,
}

/// A PIBT priority: the tick since which the UAV has been away from its goal (smaller is
/// older, so higher), then the id of the UAV it belongs to. A UAV pushed by a neighbour acts
/// with the pusher's priority: it inherits it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Priority {
    /// The tick the UAV last left its goal (0 when it has not been there yet).
    pub since: u64,
    /// The UAV whose priority this is (the UAV itself unless inherited).
    pub origin: UavId,
}

/// What a PIBT-family UAV asks of its neighbours.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Push {
    /// The priority it acts with: its own, or the one it inherited from `serves`.
    pub priority: Priority,
    /// A cell a neighbour holds that it asks that neighbour to vacate.
    pub request: Option<Cell>,
    /// The neighbour whose request for this UAV's cell it is serving.
    pub serves: Option<UavId>,
    /// It cannot vacate its cell for `serves`: every way out is taken.
    pub refuses: bool,
}

/// The coarse state of a UAV's coordination, for its neighbours and for the world's
/// bookkeeping (arrivals, deadlock detection).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    /// Settled in a cell, deciding or waiting its turn.
    Holding,
    /// Flying from `occupied` to `target`.
    Moving,
    /// Settled in its (real) goal cell.
    Arrived,
    /// It cannot make progress and has said so.
    Stuck(StuckReason),
}

/// Why a UAV reports that it cannot make progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum StuckReason {
    /// The temporary goal goal + e1 lies inside an obstacle (the paper's failure case).
    TemporaryGoalInObstacle,
    /// The temporary goal goal + e1 lies outside the room (the paper's failure case).
    TemporaryGoalOutOfRoom,
    /// It has waited `policy.stuck_after` turns in a row without moving.
    NoProgress,
    /// No path exists to its goal through the cells it knows to be free of obstacles.
    NoPath,
}

impl Intent {
    /// True when `self` beats `other` for a contested cell: lower [`Intent::precedence`].
    pub fn outranks(&self, self_id: UavId, other: &Intent, other_id: UavId) -> bool {
        self.precedence(self_id) < other.precedence(other_id)
    }

    /// The key by which claims are ordered, smaller first: under the paper's rules (rank, id);
    /// under a PIBT-family policy (priority.since, priority.origin, id). The id comes last, so
    /// two UAVs are never equal.
    pub fn precedence(&self, id: UavId) -> (u64, UavId, UavId) {
        match self.push {
            Some(p) => (p.priority.since, p.priority.origin, id),
            None => (u64::from(self.rank), id, id),
        }
    }

    /// The cells this UAV holds right now: its occupied cell and, while moving, its target.
    pub fn held_cells(&self) -> impl Iterator<Item = Cell> {
        std::iter::once(self.occupied).chain(self.target)
    }
}
