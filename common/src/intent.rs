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
    /// Continuous motion only (docs/coordination.md §11): the cells the UAV still holds behind
    /// `occupied`, oldest first, which its collision sphere has not left yet. Empty in stop
    /// motion.
    pub trail: Trail,
}

/// Cells held behind [`Intent::occupied`], oldest first: at most [`Trail::CAPACITY`].
/// On the wire a sequence (a length, then the cells).
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Trail {
    len: u8,
    /// Unused entries are always `Cell(0, 0, 0)`, so the derived equality is the list's.
    cells: [Cell; Trail::CAPACITY],
}

impl Trail {
    /// The most cells a trail holds: one more than the largest lookahead
    /// ([`crate::params::MotionParams::MAX_LOOKAHEAD`]), for the cell being left.
    pub const CAPACITY: usize = 5;
    pub const EMPTY: Trail = Trail { len: 0, cells: [Cell::new(0, 0, 0); Trail::CAPACITY] };

    /// The trail of `cells`, oldest first, or `None` when there are more than
    /// [`Trail::CAPACITY`].
    pub fn from_cells(cells: &[Cell]) -> Option<Trail> {
        if cells.len() > Self::CAPACITY {
            return None;
        }
        let mut t = Self::EMPTY;
        t.cells[..cells.len()].copy_from_slice(cells);
        t.len = cells.len() as u8;
        Some(t)
    }

    pub fn as_slice(&self) -> &[Cell] {
        &self.cells[..self.len as usize]
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl Default for Trail {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl std::fmt::Debug for Trail {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.as_slice()).finish()
    }
}

impl Serialize for Trail {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.as_slice())
    }
}

impl<'de> Deserialize<'de> for Trail {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Cells;
        impl<'de> serde::de::Visitor<'de> for Cells {
            type Value = Trail;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(f, "at most {} cells", Trail::CAPACITY)
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Trail, A::Error> {
                let mut t = Trail::EMPTY;
                while let Some(cell) = seq.next_element::<Cell>()? {
                    if t.len as usize == Trail::CAPACITY {
                        return Err(serde::de::Error::invalid_length(Trail::CAPACITY + 1, &self));
                    }
                    t.cells[t.len as usize] = cell;
                    t.len += 1;
                }
                Ok(t)
            }
        }
        deserializer.deserialize_seq(Cells)
    }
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
    /// `pibt_swap` only (docs/coordination.md §13): the cell next to its own that its shortest
    /// path to its goal takes next, whoever holds it; `None` on its goal, while moving, and
    /// under the other policies. A neighbour learns from it that this UAV wants its cell.
    pub wants: Option<Cell>,
    /// `pibt_make_way` only (docs/coordination.md §15): the neighbour it has left its goal for,
    /// to let it into the dead end beyond. That neighbour backs out for it.
    pub making_way: Option<UavId>,
    /// `pibt_group` only (docs/coordination.md §16): its goal, which a neighbour leading a
    /// group search plans for.
    pub goal: Option<Cell>,
    /// `pibt_group` only: the step of a joint plan this UAV searched for its group and hands out
    /// to the members.
    pub group: Option<Directive>,
}

impl Push {
    /// Acting with `priority`, asking nothing of anybody.
    pub const fn with_priority(priority: Priority) -> Push {
        Push {
            priority,
            request: None,
            serves: None,
            refuses: false,
            wants: None,
            making_way: None,
            goal: None,
            group: None,
        }
    }
}

/// One step of a group's joint plan (docs/coordination.md §16): the cell each member is to be
/// in once the step is done. Its leader hands it out in its intent; a member that finds itself
/// listed flies to its cell (or stays in it) instead of deciding by PIBT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Directive {
    /// The step of the plan, from 1 (its first move).
    pub step: u16,
    pub moves: Moves,
}

impl Directive {
    /// The cell handed to `id`, if it is a member.
    pub fn cell_of(&self, id: UavId) -> Option<Cell> {
        self.moves.as_slice().iter().find(|(m, _)| *m == id).map(|&(_, c)| c)
    }
}

/// The members of a [`Directive`] and their cells: at most [`Moves::CAPACITY`].
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Moves {
    len: u8,
    moves: [(UavId, Cell); Moves::CAPACITY],
}

impl Moves {
    /// The most UAVs a group search plans for.
    pub const CAPACITY: usize = 6;

    /// The moves of `moves`, or `None` when there are more than [`Moves::CAPACITY`].
    pub fn from_slice(moves: &[(UavId, Cell)]) -> Option<Moves> {
        if moves.len() > Self::CAPACITY {
            return None;
        }
        let mut m = Moves { len: 0, moves: [(0, Cell::new(0, 0, 0)); Moves::CAPACITY] };
        m.moves[..moves.len()].copy_from_slice(moves);
        m.len = moves.len() as u8;
        Some(m)
    }

    pub fn as_slice(&self) -> &[(UavId, Cell)] {
        &self.moves[..self.len as usize]
    }
}

impl std::fmt::Debug for Moves {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.as_slice()).finish()
    }
}

impl Serialize for Moves {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.as_slice())
    }
}

impl<'de> Deserialize<'de> for Moves {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Pairs;
        impl<'de> serde::de::Visitor<'de> for Pairs {
            type Value = Moves;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(f, "at most {} moves", Moves::CAPACITY)
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Moves, A::Error> {
                let mut m = Moves::from_slice(&[]).expect("empty");
                while let Some(pair) = seq.next_element::<(UavId, Cell)>()? {
                    if m.len as usize == Moves::CAPACITY {
                        return Err(serde::de::Error::invalid_length(Moves::CAPACITY + 1, &self));
                    }
                    m.moves[m.len as usize] = pair;
                    m.len += 1;
                }
                Ok(m)
            }
        }
        deserializer.deserialize_seq(Pairs)
    }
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

    /// The cells this UAV holds right now: its trail (continuous motion), its occupied cell
    /// and, while moving, its target.
    pub fn held_cells(&self) -> impl Iterator<Item = Cell> + '_ {
        self.trail.as_slice().iter().copied().chain(std::iter::once(self.occupied)).chain(self.target)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn intent(trail: &[Cell]) -> Intent {
        Intent {
            rank: 0,
            occupied: Cell::new(2, 0, 0),
            target: Some(Cell::new(3, 0, 0)),
            proposal: None,
            mode: Mode::Moving,
            push: None,
            trail: Trail::from_cells(trail).unwrap(),
        }
    }

    #[test]
    fn held_cells_are_the_trail_then_occupied_then_target() {
        let held: Vec<Cell> = intent(&[Cell::new(0, 0, 0), Cell::new(1, 0, 0)]).held_cells().collect();
        assert_eq!(held, [Cell::new(0, 0, 0), Cell::new(1, 0, 0), Cell::new(2, 0, 0), Cell::new(3, 0, 0)]);
        assert_eq!(intent(&[]).held_cells().count(), 2);
    }

    #[test]
    fn a_trail_holds_at_most_its_capacity_and_round_trips_on_the_wire() {
        let cells: Vec<Cell> = (0..6).map(|i| Cell::new(i, 0, 0)).collect();
        assert!(Trail::from_cells(&cells).is_none());
        let full = Trail::from_cells(&cells[..Trail::CAPACITY]).unwrap();
        assert_eq!(full.as_slice(), &cells[..Trail::CAPACITY]);
        let bytes = postcard::to_stdvec(&full).unwrap();
        assert_eq!(postcard::from_bytes::<Trail>(&bytes).unwrap(), full);
        // Six cells on the wire are refused, not truncated.
        let too_long = postcard::to_stdvec(&cells).unwrap();
        assert!(postcard::from_bytes::<Trail>(&too_long).is_err());
        assert_eq!(postcard::to_stdvec(&Trail::EMPTY).unwrap(), [0]);
        assert_eq!(format!("{:?}", Trail::from_cells(&cells[..1]).unwrap()), "[Cell([0, 0, 0])]");
    }

    #[test]
    fn moves_hold_at_most_their_capacity_and_round_trip_on_the_wire() {
        let moves: Vec<(UavId, Cell)> = (0..7).map(|i| (i, Cell::new(i as i32, 1, 0))).collect();
        assert!(Moves::from_slice(&moves).is_none());
        let full = Moves::from_slice(&moves[..Moves::CAPACITY]).unwrap();
        assert_eq!(full.as_slice(), &moves[..Moves::CAPACITY]);
        let bytes = postcard::to_stdvec(&full).unwrap();
        assert_eq!(postcard::from_bytes::<Moves>(&bytes).unwrap(), full);
        // Seven moves on the wire are refused, not truncated.
        let too_long = postcard::to_stdvec(&moves).unwrap();
        assert!(postcard::from_bytes::<Moves>(&too_long).is_err());
        let d = Directive { step: 3, moves: Moves::from_slice(&moves[2..4]).unwrap() };
        assert_eq!(d.cell_of(3), Some(Cell::new(3, 1, 0)));
        assert_eq!(d.cell_of(4), None, "not a member");
        assert_eq!(d.cell_of(1), None, "not a member");
    }
}
