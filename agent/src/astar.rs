//! A* over the room's grid (docs/coordination.md §3, paper §IV-A): 6-connected (±x, ±y, ±z), unit
//! step cost, Manhattan heuristic.
//!
//! The Manhattan distance is consistent for unit-cost face steps, so the first time a cell
//! is taken off the open list its cost is final and the path returned is a shortest one.
//!
//! # Determinism
//! Among open cells the planner expands the lowest f = g + h; among equal f the lowest h
//! (the one nearer the goal, which keeps the search narrow on the many equal-f ties a
//! Manhattan metric produces); among equal (f, h) the most recently inserted (LIFO, which
//! follows one line of equally good cells instead of fanning out). Neighbours are generated
//! in the order +x, −x, +y, −y, +z, −z and a cell's parent changes only on a strictly
//! shorter route. The same inputs therefore always give the same path.
//!
//! # Speed
//! A [`Planner`] keeps its scratch arrays (cost, parent, visit stamps) sized to the room and
//! reuses them across searches: instead of clearing them it bumps a generation counter, and
//! a slot counts as visited only when its stamp equals the current generation. A search
//! therefore costs what it expands, not what the room holds.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use swarm_common::grid::{Cell, Room};

/// Why no path was returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    #[error("start cell {0} lies outside the room")]
    StartOutsideRoom(Cell),
    #[error("goal cell {0} lies outside the room")]
    GoalOutsideRoom(Cell),
    #[error("goal cell {0} is blocked")]
    GoalBlocked(Cell),
    #[error("no free path from {start} to {goal}")]
    NoPath { start: Cell, goal: Cell },
}

/// Plans once with fresh buffers; see [`Planner::plan`]. Callers that plan repeatedly in
/// the same room should keep a [`Planner`] instead.
pub fn plan(room: &Room, start: Cell, goal: Cell, blocked: impl Fn(Cell) -> bool) -> Result<Vec<Cell>, PlanError> {
    Planner::new(*room).plan(start, goal, blocked)
}

/// An A* search with reusable scratch space for one room.
#[derive(Debug, Clone)]
pub struct Planner {
    room: Room,
    /// Cost from the start, valid where `seen == generation`.
    cost: Vec<u32>,
    /// Index of the predecessor on the best known route, valid where `seen == generation`.
    parent: Vec<u32>,
    /// Generation in which the slot was last reached.
    seen: Vec<u32>,
    /// Generation in which the slot was last expanded (its cost final).
    closed: Vec<u32>,
    generation: u32,
    open: BinaryHeap<Open>,
}

/// An entry of the open list. `BinaryHeap` pops the greatest, so "greater" means "expand
/// first": lower f, then lower h, then later insertion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Open {
    f: u32,
    h: u32,
    seq: u32,
    index: u32,
}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other.f.cmp(&self.f).then(other.h.cmp(&self.h)).then(self.seq.cmp(&other.seq))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Planner {
    /// Scratch space for searches in `room` (four `u32` per cell).
    pub fn new(room: Room) -> Self {
        let n = room.cell_count();
        Self {
            room,
            cost: vec![0; n],
            parent: vec![0; n],
            seen: vec![0; n],
            closed: vec![0; n],
            generation: 0,
            open: BinaryHeap::new(),
        }
    }

    pub fn room(&self) -> &Room {
        &self.room
    }

    /// A shortest path `start..=goal` (both included) through cells of the room for which
    /// `blocked` is false. The start cell is never treated as blocked (a UAV stands in it);
    /// `start == goal` gives `[start]`. `blocked` is only asked about cells inside the room.
    pub fn plan(&mut self, start: Cell, goal: Cell, blocked: impl Fn(Cell) -> bool) -> Result<Vec<Cell>, PlanError> {
        let room = self.room;
        let start_index = room.index(start).ok_or(PlanError::StartOutsideRoom(start))?;
        let goal_index = room.index(goal).ok_or(PlanError::GoalOutsideRoom(goal))?;
        if start == goal {
            return Ok(vec![start]);
        }
        if blocked(goal) {
            return Err(PlanError::GoalBlocked(goal));
        }

        let generation = self.next_generation();
        let [nx, ny, nz] = room.size.map(|s| s as i32);
        let strides = [1_i64, nx as i64, nx as i64 * ny as i64];
        let heuristic = |c: Cell| c.manhattan(goal);

        self.open.clear();
        let mut seq = 0_u32;
        self.seen[start_index] = generation;
        self.cost[start_index] = 0;
        let h0 = heuristic(start);
        self.open.push(Open { f: h0, h: h0, seq, index: start_index as u32 });

        while let Some(Open { index, .. }) = self.open.pop() {
            let index = index as usize;
            if self.closed[index] == generation {
                continue;
            }
            self.closed[index] = generation;
            if index == goal_index {
                return Ok(self.trace(start_index, goal_index));
            }
            let cell = room.cell_at_index(index);
            let g = self.cost[index] + 1;
            for (axis, sign) in [(0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1)] {
                let coordinate = cell.0[axis] + sign;
                if coordinate < 0 || coordinate >= [nx, ny, nz][axis] {
                    continue;
                }
                let next = (index as i64 + sign as i64 * strides[axis]) as usize;
                if self.closed[next] == generation || (self.seen[next] == generation && self.cost[next] <= g) {
                    continue;
                }
                let next_cell = cell.step(axis, sign);
                if blocked(next_cell) {
                    continue;
                }
                self.seen[next] = generation;
                self.cost[next] = g;
                self.parent[next] = index as u32;
                let h = heuristic(next_cell);
                seq += 1;
                self.open.push(Open { f: g + h, h, seq, index: next as u32 });
            }
        }
        Err(PlanError::NoPath { start, goal })
    }

    /// A fresh generation; on wrap-around every stamp is reset so old stamps cannot alias.
    fn next_generation(&mut self) -> u32 {
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.seen.fill(0);
            self.closed.fill(0);
            self.generation = 1;
        }
        self.generation
    }

    fn trace(&self, start_index: usize, goal_index: usize) -> Vec<Cell> {
        let mut path = Vec::with_capacity(self.cost[goal_index] as usize + 1);
        let mut index = goal_index;
        path.push(self.room.cell_at_index(index));
        while index != start_index {
            index = self.parent[index] as usize;
            path.push(self.room.cell_at_index(index));
        }
        path.reverse();
        path
    }
}

#[cfg(test)]
mod tests {
    use std::collections::VecDeque;

    use proptest::prelude::*;
    use proptest::test_runner::RngSeed;

    use super::*;

    /// Breadth-first distance from `start` to `goal`, or `None` when unreachable; the
    /// reference A* must match.
    fn bfs(room: &Room, start: Cell, goal: Cell, blocked: &dyn Fn(Cell) -> bool) -> Option<usize> {
        let mut dist = vec![usize::MAX; room.cell_count()];
        let mut queue = VecDeque::from([start]);
        dist[room.index(start)?] = 0;
        while let Some(c) = queue.pop_front() {
            let d = dist[room.index(c).unwrap()];
            if c == goal {
                return Some(d);
            }
            for n in c.neighbours6() {
                if let Some(i) = room.index(n) {
                    if dist[i] == usize::MAX && !blocked(n) {
                        dist[i] = d + 1;
                        queue.push_back(n);
                    }
                }
            }
        }
        None
    }

    fn assert_valid_path(room: &Room, path: &[Cell], start: Cell, goal: Cell, blocked: &dyn Fn(Cell) -> bool) {
        assert_eq!(path.first(), Some(&start));
        assert_eq!(path.last(), Some(&goal));
        for w in path.windows(2) {
            assert_eq!(w[0].manhattan(w[1]), 1, "{} -> {} is not one axis step", w[0], w[1]);
        }
        for &c in &path[1..] {
            assert!(room.contains(c) && !blocked(c), "{c} on the path is blocked or outside");
        }
    }

    #[test]
    fn open_room_corner_to_corner_is_manhattan_long() {
        let room = Room { size: [12, 12, 12], cell: 1.0 };
        let (start, goal) = (Cell::new(0, 0, 0), Cell::new(11, 11, 11));
        let path = plan(&room, start, goal, |_| false).unwrap();
        assert_eq!(path.len(), 34);
        assert_valid_path(&room, &path, start, goal, &|_| false);
    }

    #[test]
    fn walls_force_a_detour_through_the_only_gap() {
        // A wall at x = 2 across the whole room except the cell (2, 4, 0).
        let room = Room { size: [5, 5, 1], cell: 1.0 };
        let wall = |c: Cell| c.0[0] == 2 && c.0[1] != 4;
        let path = plan(&room, Cell::new(0, 0, 0), Cell::new(4, 0, 0), wall).unwrap();
        assert!(path.contains(&Cell::new(2, 4, 0)));
        assert_eq!(path.len(), 13);
    }

    #[test]
    fn errors_name_the_offending_cell() {
        let room = Room { size: [4, 4, 4], cell: 1.0 };
        let inside = Cell::new(1, 1, 1);
        let outside = Cell::new(4, 0, 0);
        assert_eq!(plan(&room, outside, inside, |_| false), Err(PlanError::StartOutsideRoom(outside)));
        assert_eq!(plan(&room, inside, outside, |_| false), Err(PlanError::GoalOutsideRoom(outside)));
        assert_eq!(
            plan(&room, inside, Cell::new(2, 2, 2), |c| c == Cell::new(2, 2, 2)),
            Err(PlanError::GoalBlocked(Cell::new(2, 2, 2)))
        );
        // The start is never blocked, even when the predicate says so.
        assert_eq!(plan(&room, inside, inside, |_| true), Ok(vec![inside]));
        assert_eq!(plan(&room, inside, Cell::new(1, 1, 2), |c| c == inside), Ok(vec![inside, Cell::new(1, 1, 2)]));
        // Goal boxed in on all six sides.
        let goal = Cell::new(2, 2, 2);
        let boxed = move |c: Cell| c.manhattan(goal) == 1;
        assert_eq!(plan(&room, inside, goal, boxed), Err(PlanError::NoPath { start: inside, goal }));
    }

    #[test]
    fn reused_planner_gives_the_same_answers_as_fresh_ones() {
        let room = Room { size: [6, 5, 4], cell: 1.0 };
        let mut planner = Planner::new(room);
        let blocked = |c: Cell| (c.0[0] * 7 + c.0[1] * 3 + c.0[2] * 5) % 4 == 0;
        let n = room.cell_count();
        let pairs = (0..n).map(|i| (room.cell_at_index(i), room.cell_at_index(n - 1 - i)));
        for (s, g) in pairs.filter(|(s, g)| !blocked(*s) && !blocked(*g)) {
            assert_eq!(planner.plan(s, g, blocked), plan(&room, s, g, blocked));
        }
    }

    #[test]
    fn generation_wrap_around_resets_the_stamps() {
        let room = Room { size: [3, 3, 1], cell: 1.0 };
        let mut planner = Planner::new(room);
        let (s, g) = (Cell::new(0, 0, 0), Cell::new(2, 2, 0));
        let before = planner.plan(s, g, |_| false).unwrap();
        planner.generation = u32::MAX;
        planner.seen.fill(1);
        planner.closed.fill(1);
        assert_eq!(planner.plan(s, g, |_| false).unwrap(), before);
        assert_eq!(planner.generation, 1);
    }

    fn grid_strategy() -> impl Strategy<Value = (Room, Vec<bool>, usize, usize)> {
        (1_u32..=7, 1_u32..=7, 1_u32..=5).prop_flat_map(|(x, y, z)| {
            let room = Room { size: [x, y, z], cell: 1.0 };
            let n = room.cell_count();
            (Just(room), proptest::collection::vec(proptest::bool::weighted(0.3), n), 0..n, 0..n)
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 512, rng_seed: RngSeed::Fixed(0xa57a2), failure_persistence: None, ..ProptestConfig::default()
        })]
        #[test]
        fn path_is_as_short_as_breadth_first_search((room, obstacles, s, g) in grid_strategy()) {
            let blocked = |c: Cell| obstacles[room.index(c).unwrap()];
            let (start, goal) = (room.cell_at_index(s), room.cell_at_index(g));
            let result = plan(&room, start, goal, blocked);
            if start != goal && blocked(goal) {
                prop_assert_eq!(result, Err(PlanError::GoalBlocked(goal)));
                return Ok(());
            }
            match (bfs(&room, start, goal, &blocked), result) {
                (Some(d), Ok(path)) => {
                    prop_assert_eq!(path.len(), d + 1);
                    assert_valid_path(&room, &path, start, goal, &blocked);
                }
                (None, Err(e)) => prop_assert_eq!(e, PlanError::NoPath { start, goal }),
                (bfs, astar) => prop_assert!(false, "BFS {:?} but A* {:?}", bfs, astar),
            }
        }
    }
}
