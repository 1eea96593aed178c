//! The swap operation of lacam3's PIBT (Okumura, "Engineering LaCAM*: towards real-time,
//! large-scale, and near-optimal multi-agent pathfinding", AAMAS 2024), judged by one UAV on
//! its own map (`[policy] kind = "pibt_swap"`, docs/coordination.md §13).
//!
//! Two UAVs that each want the other's cell cannot pass in a corridor: pushing the one ahead
//! only drives it deeper. The swap has the UAV that pushes retreat instead, the other following
//! it, until they reach a cell with a side branch where one can step aside. Whether that is
//! needed and whether it can work is read off the corridor by two walks over the free cells the
//! UAV knows: [`Corridor::required`] walks ahead, [`Corridor::possible`] walks back. A UAV
//! parked on its goal at a dead end counts as a wall, as in lacam3.

use swarm_common::graph::DistanceField;
use swarm_common::grid::{Cell, Room};

use crate::local_map::LocalMap;

/// The free cells one UAV knows, and which of them hold a neighbour parked on its goal.
pub struct Corridor<'a> {
    pub room: Room,
    pub map: &'a LocalMap,
    /// Whether a neighbour sits in the cell on its own goal.
    pub parked: &'a dyn Fn(Cell) -> bool,
}

impl Corridor<'_> {
    fn free(&self, c: Cell) -> bool {
        self.room.contains(c) && !self.map.is_known_obstacle(c)
    }

    /// The ways on from `at` for a walk that came from `from`: how many free neighbours other
    /// than `from` and parked dead ends there are, and the last of them.
    fn ways_on(&self, at: Cell, from: Cell) -> (usize, Option<Cell>) {
        let mut count = 0;
        let mut last = None;
        for u in at.neighbours6() {
            if !self.free(u) || u == from || self.parked_dead_end(u) {
                continue;
            }
            count += 1;
            last = Some(u);
        }
        (count, last)
    }

    fn parked_dead_end(&self, u: Cell) -> bool {
        (self.parked)(u) && u.neighbours6().into_iter().filter(|&w| self.free(w)).count() == 1
    }

    /// Walks are bounded by the room: a corridor is never longer than its cell count.
    fn bound(&self) -> usize {
        self.room.cell_count()
    }

    /// Whether the UAV in `pusher`, heading for its goal by `field`, cannot get past the one in
    /// `puller` (which wants `pusher`) by pushing it: walking ahead from `puller` while the cells
    /// come closer to the goal, the corridor never widens to two ways on, and either it ends or
    /// the goal lies in it.
    pub fn required(&self, field: &DistanceField, pusher: Cell, puller: Cell) -> bool {
        let (mut behind, mut ahead) = (pusher, puller);
        for _ in 0..self.bound() {
            if field.steps(ahead) >= field.steps(behind) {
                return field.steps(behind) == 0;
            }
            match self.ways_on(ahead, behind) {
                (0, _) => return true,
                (1, Some(next)) => (behind, ahead) = (ahead, next),
                _ => return false,
            }
        }
        false
    }

    /// Whether the UAV in `puller` can retreat away from the one in `pusher` until one of them
    /// can step aside: walking back from `puller`, the corridor widens to two ways on before it
    /// ends (or comes back round to `pusher`).
    pub fn possible(&self, pusher: Cell, puller: Cell) -> bool {
        let (mut behind, mut at) = (pusher, puller);
        for _ in 0..self.bound() {
            if at == pusher {
                return false;
            }
            match self.ways_on(at, behind) {
                (0, _) => return false,
                (1, Some(next)) => (behind, at) = (at, next),
                _ => return true,
            }
        }
        false
    }

    /// `pibt_make_way`: the cells beyond `goal` as seen from the neighbour in `from`, when they
    /// form a dead end one cell wide (the walk away from `from` never has two ways on and ends),
    /// goal excluded, nearest first; `None` when the corridor widens or there is nothing beyond.
    pub fn dead_end_beyond(&self, from: Cell, goal: Cell) -> Option<Vec<Cell>> {
        let (mut behind, mut at) = (from, goal);
        let mut cells = Vec::new();
        for _ in 0..self.bound() {
            match self.ways_on(at, behind) {
                (0, _) => return (!cells.is_empty()).then_some(cells),
                (1, Some(next)) => {
                    cells.push(next);
                    (behind, at) = (at, next);
                }
                _ => return None,
            }
        }
        None
    }

    /// `pibt_make_way`: the corridor from `from` away from `goal` up to and including the first
    /// cell with two ways on, where a UAV can step aside; `None` when it ends first.
    pub fn lane_out(&self, goal: Cell, from: Cell) -> Option<Vec<Cell>> {
        let (mut behind, mut at) = (goal, from);
        let mut cells = Vec::new();
        for _ in 0..self.bound() {
            cells.push(at);
            match self.ways_on(at, behind) {
                (0, _) => return None,
                (1, Some(next)) => (behind, at) = (at, next),
                _ => return Some(cells),
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(i: i32, j: i32, k: i32) -> Cell {
        Cell::new(i, j, k)
    }

    /// A room 6×3×1 whose cells x = 0…3 at y = 0 and y = 2 are walls, but for `open`: a
    /// dead-end corridor along y = 1 from x = 0 to 3, opening into the 2×3 space at x = 4, 5.
    fn dead_end_with(open: &[Cell]) -> (Room, LocalMap) {
        let room = Room { size: [6, 3, 1], cell: 1.0 };
        let mut map = LocalMap::new(room);
        let walls: Vec<Cell> = (0..4).flat_map(|x| [c(x, 0, 0), c(x, 2, 0)]).filter(|w| !open.contains(w)).collect();
        map.observe(&walls);
        (room, map)
    }

    fn dead_end() -> (Room, LocalMap) {
        dead_end_with(&[])
    }

    #[test]
    fn a_dead_end_corridor_needs_a_swap_and_its_mouth_makes_one_possible() {
        let (room, map) = dead_end();
        let nobody = |_: Cell| false;
        let corridor = Corridor { room, map: &map, parked: &nobody };
        let into_the_end = DistanceField::new(room, c(0, 1, 0), |x| !map.is_known_obstacle(x));
        // UAV in (1,1,0) heading for the end (0,1,0), where the other one is.
        assert!(corridor.required(&into_the_end, c(1, 1, 0), c(0, 1, 0)));
        assert!(corridor.possible(c(0, 1, 0), c(1, 1, 0)), "the walk back reaches the mouth at x = 4");
        // Further out, the one ahead has the rest of the corridor behind it: still required.
        assert!(corridor.required(&into_the_end, c(3, 1, 0), c(2, 1, 0)));
        // In the open space a push works: one can step aside.
        assert!(!corridor.required(&into_the_end, c(5, 1, 0), c(4, 1, 0)));
        // Walking back into the dead end finds no way out.
        let out = DistanceField::new(room, c(5, 0, 0), |x| !map.is_known_obstacle(x));
        assert!(!corridor.required(&out, c(1, 1, 0), c(2, 1, 0)), "ahead of it the corridor opens");
        assert!(!corridor.possible(c(2, 1, 0), c(1, 1, 0)), "behind it the corridor ends");
    }

    #[test]
    fn a_goal_inside_the_corridor_ends_the_walk_ahead() {
        let (room, map) = dead_end();
        let nobody = |_: Cell| false;
        let corridor = Corridor { room, map: &map, parked: &nobody };
        // Its goal (2,1,0) is the cell the other one is in: the walk stops there, the goal reached.
        let to_two = DistanceField::new(room, c(2, 1, 0), |x| !map.is_known_obstacle(x));
        assert!(corridor.required(&to_two, c(3, 1, 0), c(2, 1, 0)), "behind the goal the corridor ends");
        // Its goal is the cell it is in: nothing ahead is closer.
        let to_three = DistanceField::new(room, c(3, 1, 0), |x| !map.is_known_obstacle(x));
        assert!(corridor.required(&to_three, c(3, 1, 0), c(2, 1, 0)));
        // Its goal beyond the open end: the walk ahead turns away from it at once.
        let to_four = DistanceField::new(room, c(4, 1, 0), |x| !map.is_known_obstacle(x));
        assert!(!corridor.required(&to_four, c(3, 1, 0), c(2, 1, 0)));
    }

    #[test]
    fn a_uav_parked_on_its_goal_at_a_dead_end_is_a_wall() {
        // A side pocket at (2,2,0): from (1,1,0) the corridor cell (2,1,0) has two ways on…
        let (room, map) = dead_end_with(&[c(2, 2, 0)]);
        let nobody = |_: Cell| false;
        let open = Corridor { room, map: &map, parked: &nobody };
        assert_eq!(open.ways_on(c(2, 1, 0), c(1, 1, 0)).0, 2);
        // …unless a UAV sits in the pocket on its own goal: then one, on to (3,1,0).
        let parked = |x: Cell| x == c(2, 2, 0);
        let walled = Corridor { room, map: &map, parked: &parked };
        assert_eq!(walled.ways_on(c(2, 1, 0), c(1, 1, 0)), (1, Some(c(3, 1, 0))));
        let into_the_end = DistanceField::new(room, c(0, 1, 0), |x| !map.is_known_obstacle(x));
        assert!(!open.required(&into_the_end, c(3, 1, 0), c(2, 1, 0)), "the pocket makes room");
        assert!(walled.required(&into_the_end, c(3, 1, 0), c(2, 1, 0)), "a parked pocket does not");
        // A parked UAV that is not at a dead end is not a wall.
        let parked_in_the_open = |x: Cell| x == c(3, 1, 0);
        let crowded = Corridor { room, map: &map, parked: &parked_in_the_open };
        assert_eq!(crowded.ways_on(c(2, 1, 0), c(1, 1, 0)).0, 2);
    }

    #[test]
    fn the_dead_end_beyond_a_goal_and_the_lane_out_to_the_first_branch() {
        let (room, map) = dead_end();
        let nobody = |_: Cell| false;
        let corridor = Corridor { room, map: &map, parked: &nobody };
        // Seen from (3,1,0), beyond (2,1,0) lie (1,1,0) and the end (0,1,0).
        assert_eq!(corridor.dead_end_beyond(c(3, 1, 0), c(2, 1, 0)), Some(vec![c(1, 1, 0), c(0, 1, 0)]));
        assert_eq!(corridor.dead_end_beyond(c(1, 1, 0), c(0, 1, 0)), None, "nothing beyond the end");
        assert_eq!(corridor.dead_end_beyond(c(1, 1, 0), c(2, 1, 0)), None, "that way the corridor opens");
        // Out from (2,1,0) through (3,1,0): the lane ends at the mouth (4,1,0), with three ways on.
        assert_eq!(corridor.lane_out(c(2, 1, 0), c(3, 1, 0)), Some(vec![c(3, 1, 0), c(4, 1, 0)]));
        assert_eq!(corridor.lane_out(c(2, 1, 0), c(1, 1, 0)), None, "that way it ends");
        // A UAV parked on its goal in a side pocket is a wall for both walks.
        let (room, map) = dead_end_with(&[c(1, 2, 0)]);
        let open = Corridor { room, map: &map, parked: &nobody };
        assert_eq!(open.dead_end_beyond(c(3, 1, 0), c(2, 1, 0)), None, "the pocket widens it");
        let parked = |x: Cell| x == c(1, 2, 0);
        let walled = Corridor { room, map: &map, parked: &parked };
        assert_eq!(walled.dead_end_beyond(c(3, 1, 0), c(2, 1, 0)), Some(vec![c(1, 1, 0), c(0, 1, 0)]));
        assert_eq!(walled.lane_out(c(0, 1, 0), c(1, 1, 0)), Some(vec![c(1, 1, 0), c(2, 1, 0), c(3, 1, 0), c(4, 1, 0)]));
        assert_eq!(open.lane_out(c(0, 1, 0), c(1, 1, 0)), Some(vec![c(1, 1, 0)]));
    }
}
