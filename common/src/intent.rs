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
    /// True when `self` beats `other` for a contested cell: lower rank, then lower id.
    pub fn outranks(&self, self_id: UavId, other: &Intent, other_id: UavId) -> bool {
        (self.rank, self_id) < (other.rank, other_id)
    }

    /// The cells this UAV holds right now: its occupied cell and, while moving, its target.
    pub fn held_cells(&self) -> impl Iterator<Item = Cell> {
        std::iter::once(self.occupied).chain(self.target)
    }
}
