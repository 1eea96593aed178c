//! The room as a grid of cubic cells (docs/coordination.md §1): cell (i, j, k) has its centre at
//! ((i+½)·cell, (j+½)·cell, (k+½)·cell), k = 0 on the floor.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Integer cell coordinates. Signed so that a neighbour or a temporary goal outside the
/// room is representable (and then rejected by [`Room::contains`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Cell(pub [i32; 3]);

impl Cell {
    pub const fn new(i: i32, j: i32, k: i32) -> Self {
        Cell([i, j, k])
    }

    /// The cell one step along `axis` (0 = x, 1 = y, 2 = z) in direction `sign` (±1).
    pub fn step(self, axis: usize, sign: i32) -> Cell {
        let mut c = self.0;
        c[axis] += sign;
        Cell(c)
    }

    /// This cell moved by `delta`.
    pub fn offset(self, delta: [i32; 3]) -> Cell {
        Cell([self.0[0] + delta[0], self.0[1] + delta[1], self.0[2] + delta[2]])
    }

    /// `self − other`, component-wise.
    pub fn delta(self, other: Cell) -> [i32; 3] {
        [self.0[0] - other.0[0], self.0[1] - other.0[1], self.0[2] - other.0[2]]
    }

    /// Manhattan (L1) distance in cells.
    pub fn manhattan(self, other: Cell) -> u32 {
        let d = self.delta(other);
        d[0].unsigned_abs() + d[1].unsigned_abs() + d[2].unsigned_abs()
    }

    /// The six face neighbours (±x, ±y, ±z), in or out of the room.
    pub fn neighbours6(self) -> [Cell; 6] {
        [self.step(0, 1), self.step(0, -1), self.step(1, 1), self.step(1, -1), self.step(2, 1), self.step(2, -1)]
    }
}

impl std::fmt::Display for Cell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{}, {}, {}]", self.0[0], self.0[1], self.0[2])
    }
}

/// The room's extent in cells and the cell edge length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Room {
    /// Cells along x, y, z.
    pub size: [u32; 3],
    /// Cell edge [m].
    pub cell: f64,
}

impl Room {
    #[inline]
    pub fn contains(&self, c: Cell) -> bool {
        (0..3).all(|a| c.0[a] >= 0 && (c.0[a] as i64) < self.size[a] as i64)
    }

    pub fn cell_count(&self) -> usize {
        self.size.iter().map(|&s| s as usize).product()
    }

    /// Linear index of a cell inside the room (x fastest).
    #[inline]
    pub fn index(&self, c: Cell) -> Option<usize> {
        self.contains(c).then(|| {
            let [nx, ny, _] = self.size.map(|s| s as usize);
            c.0[0] as usize + nx * (c.0[1] as usize + ny * c.0[2] as usize)
        })
    }

    /// The cell with linear index `i` (inverse of [`Room::index`]).
    pub fn cell_at_index(&self, i: usize) -> Cell {
        let [nx, ny, _] = self.size.map(|s| s as usize);
        Cell::new((i % nx) as i32, ((i / nx) % ny) as i32, (i / (nx * ny)) as i32)
    }

    /// Centre of a cell [m].
    #[inline]
    pub fn centre(&self, c: Cell) -> Vector3<f64> {
        Vector3::new(c.0[0] as f64 + 0.5, c.0[1] as f64 + 0.5, c.0[2] as f64 + 0.5) * self.cell
    }

    /// The cell a UAV at `x` moving at `v` is *settled* in: within `arrive_tol` of its centre
    /// and slower than [`crate::params::SimParams::ARRIVE_SPEED`] (docs/coordination.md §1).
    /// The one rule for occupying a cell, used by the world, the failsafe and the agents.
    pub fn settled_cell(&self, x: &Vector3<f64>, v: &Vector3<f64>, arrive_tol: f64) -> Option<Cell> {
        let cell = self.cell_containing(x)?;
        ((x - self.centre(cell)).norm() < arrive_tol && v.norm() < crate::params::SimParams::ARRIVE_SPEED)
            .then_some(cell)
    }

    /// The cell containing point `p`, or `None` outside the room.
    #[inline]
    pub fn cell_containing(&self, p: &Vector3<f64>) -> Option<Cell> {
        let c = Cell::new(
            (p.x / self.cell).floor() as i32,
            (p.y / self.cell).floor() as i32,
            (p.z / self.cell).floor() as i32,
        );
        (p.iter().all(|v| v.is_finite()) && self.contains(c)).then_some(c)
    }

    /// The room's extent [m].
    pub fn extent(&self) -> Vector3<f64> {
        Vector3::new(self.size[0] as f64, self.size[1] as f64, self.size[2] as f64) * self.cell
    }

    /// Every cell of the room, in index order.
    pub fn cells(&self) -> impl Iterator<Item = Cell> + '_ {
        (0..self.cell_count()).map(|i| self.cell_at_index(i))
    }
}

/// Which cells of a room are obstacles: the ground truth the world holds, or the
/// remembered map an agent builds from what it has sensed.
#[derive(Debug, Clone, PartialEq)]
pub struct Occupancy {
    room: Room,
    blocked: Vec<bool>,
}

impl Occupancy {
    /// A room with no obstacles.
    pub fn empty(room: Room) -> Self {
        Self { room, blocked: vec![false; room.cell_count()] }
    }

    pub fn room(&self) -> &Room {
        &self.room
    }

    /// Marks `c` as an obstacle; cells outside the room are ignored.
    pub fn block(&mut self, c: Cell) {
        if let Some(i) = self.room.index(c) {
            self.blocked[i] = true;
        }
    }

    /// True for an obstacle cell inside the room. Cells outside the room are not
    /// obstacles here; callers check [`Room::contains`] for bounds.
    #[inline]
    pub fn is_blocked(&self, c: Cell) -> bool {
        self.room.index(c).is_some_and(|i| self.blocked[i])
    }

    /// True when `c` is inside the room and not an obstacle.
    #[inline]
    pub fn is_free(&self, c: Cell) -> bool {
        self.room.index(c).is_some_and(|i| !self.blocked[i])
    }

    pub fn blocked_cells(&self) -> impl Iterator<Item = Cell> + '_ {
        self.blocked.iter().enumerate().filter(|(_, &b)| b).map(|(i, _)| self.room.cell_at_index(i))
    }

    pub fn free_count(&self) -> usize {
        self.blocked.iter().filter(|&&b| !b).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROOM: Room = Room { size: [12, 10, 8], cell: 0.5 };

    #[test]
    fn index_round_trips_and_centres_sit_inside_their_cell() {
        for (i, c) in ROOM.cells().enumerate() {
            assert_eq!(ROOM.index(c), Some(i));
            assert_eq!(ROOM.cell_containing(&ROOM.centre(c)), Some(c));
        }
        assert_eq!(ROOM.centre(Cell::new(0, 0, 0)), Vector3::new(0.25, 0.25, 0.25));
    }

    #[test]
    fn a_uav_is_settled_near_a_cell_centre_and_slow_only() {
        let c = Cell::new(3, 2, 1);
        let near = ROOM.centre(c) + Vector3::new(0.04, 0.0, 0.0);
        let still = Vector3::zeros();
        assert_eq!(ROOM.settled_cell(&near, &still, 0.05), Some(c));
        assert_eq!(ROOM.settled_cell(&near, &still, 0.03), None, "too far from the centre");
        assert_eq!(ROOM.settled_cell(&near, &Vector3::new(0.0, 0.2, 0.0), 0.05), None, "too fast");
        assert_eq!(ROOM.settled_cell(&Vector3::new(-1.0, 0.0, 0.0), &still, 0.05), None, "outside the room");
    }

    #[test]
    fn outside_cells_are_neither_contained_nor_blocked() {
        let mut occ = Occupancy::empty(ROOM);
        occ.block(Cell::new(-1, 0, 0));
        assert!(!ROOM.contains(Cell::new(12, 0, 0)));
        assert!(!occ.is_blocked(Cell::new(-1, 0, 0)));
        assert!(!occ.is_free(Cell::new(-1, 0, 0)));
        assert_eq!(ROOM.cell_containing(&Vector3::new(-0.01, 0.1, 0.1)), None);
        occ.block(Cell::new(3, 4, 5));
        assert_eq!(occ.blocked_cells().collect::<Vec<_>>(), vec![Cell::new(3, 4, 5)]);
        assert_eq!(occ.free_count(), ROOM.cell_count() - 1);
    }
}
