//! What one UAV knows about the room's obstacles (docs/coordination.md §2): only the cells it has
//! sensed. Obstacles once seen are remembered forever (they do not move); every cell never seen as
//! an obstacle is assumed free, so the planner is optimistic about unexplored space and re-plans
//! when sensing proves it wrong.

use swarm_common::grid::{Cell, Occupancy, Room};

/// The obstacle cells a UAV has sensed so far.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalMap {
    known: Occupancy,
    /// Obstacle cells remembered so far: grows with every new one, so a policy can tell
    /// when what it derived from the map has gone stale.
    count: usize,
}

impl LocalMap {
    /// A map of `room` with nothing sensed yet: every cell assumed free.
    pub fn new(room: Room) -> Self {
        Self { known: Occupancy::empty(room), count: 0 }
    }

    pub fn room(&self) -> &Room {
        self.known.room()
    }

    /// Remembers the obstacle cells of one sensing round. Cells outside the room are
    /// ignored (the room's walls are known from its size). Returns how many of them were
    /// new, so the caller can tell when its plan may have gone stale.
    pub fn observe(&mut self, sensed_obstacles: &[Cell]) -> usize {
        let mut new = 0;
        for &c in sensed_obstacles {
            if self.known.room().contains(c) && !self.known.is_blocked(c) {
                self.known.block(c);
                new += 1;
            }
        }
        self.count += new;
        new
    }

    /// True for a cell sensed as an obstacle at some time. Unknown and outside cells are not
    /// obstacles here; the planner handles the room's bounds.
    pub fn is_known_obstacle(&self, c: Cell) -> bool {
        self.known.is_blocked(c)
    }

    /// How many obstacle cells are remembered.
    pub fn known_count(&self) -> usize {
        self.count
    }

    /// The remembered obstacles, in the room's index order.
    pub fn known_obstacles(&self) -> impl Iterator<Item = Cell> + '_ {
        self.known.blocked_cells()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obstacles_are_remembered_after_they_leave_the_sensed_set() {
        let room = Room { size: [6, 6, 3], cell: 1.0 };
        let mut map = LocalMap::new(room);
        let a = Cell::new(1, 2, 0);
        let b = Cell::new(5, 5, 2);
        assert!(!map.is_known_obstacle(a), "unknown cells are free");
        assert_eq!(map.observe(&[a]), 1);
        assert_eq!(map.observe(&[b, a]), 1, "a is not new the second time");
        assert_eq!(map.observe(&[]), 0);
        assert!(map.is_known_obstacle(a) && map.is_known_obstacle(b));
        assert!(!map.is_known_obstacle(Cell::new(1, 2, 1)));
        assert_eq!(map.known_obstacles().collect::<Vec<_>>(), vec![a, b]);
    }

    #[test]
    fn cells_outside_the_room_are_ignored() {
        let room = Room { size: [2, 2, 2], cell: 0.5 };
        let mut map = LocalMap::new(room);
        assert_eq!(map.observe(&[Cell::new(2, 0, 0), Cell::new(0, -1, 0)]), 0);
        assert!(!map.is_known_obstacle(Cell::new(2, 0, 0)));
        assert_eq!(map.known_obstacles().count(), 0);
        assert_eq!(map.room(), &room);
    }
}
