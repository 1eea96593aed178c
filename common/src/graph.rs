//! The free cells of a room as a graph (6-connected, one step per face): distances to a goal,
//! and whether the graph is biconnected, the condition under which PIBT's guarantee holds
//! (docs/coordination.md §10).

use crate::grid::{Cell, Occupancy, Room};

/// Step counts from every cell to one goal over the cells a map calls free.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceField {
    room: Room,
    goal: Cell,
    steps: Vec<u32>,
}

impl DistanceField {
    /// Unreachable, outside the room or not free.
    pub const UNREACHABLE: u32 = u32::MAX;

    /// Breadth-first from `goal` through the cells of `room` that `free` accepts (the goal
    /// itself always counts as free).
    pub fn new(room: Room, goal: Cell, free: impl Fn(Cell) -> bool) -> Self {
        Self::to_nearest(room, &[goal], free)
    }

    /// Breadth-first from every cell of `goals` at once: the steps to the nearest of them
    /// (each counts as free). [`Self::goal`] is the first; outside cells among `goals` are left
    /// out.
    pub fn to_nearest(room: Room, goals: &[Cell], free: impl Fn(Cell) -> bool) -> Self {
        let n = room.cell_count();
        let goal = goals.first().copied().unwrap_or(Cell::new(-1, -1, -1));
        let mut steps = vec![Self::UNREACHABLE; n];
        let sources: Vec<usize> = goals.iter().filter_map(|&g| room.index(g)).collect();
        if sources.is_empty() {
            return Self { room, goal, steps };
        }
        // Linear indices throughout (x fastest): a cell's face neighbours are ±1, ±nx, ±nx·ny
        // away. `free` is asked once per cell; breadth-first distances do not depend on the
        // order neighbours are visited in.
        let [nx, ny, nz] = room.size.map(|s| s as usize);
        let layer = nx * ny;
        let mut open: Vec<bool> = (0..n).map(|i| free(room.cell_at_index(i))).collect();
        let mut queue: Vec<u32> = Vec::with_capacity(n);
        for &g in &sources {
            open[g] = true;
            if steps[g] == Self::UNREACHABLE {
                steps[g] = 0;
                queue.push(g as u32);
            }
        }
        let mut head = 0;
        while let Some(&i) = queue.get(head) {
            head += 1;
            let i = i as usize;
            let d = steps[i] + 1;
            let (x, y, z) = (i % nx, (i / nx) % ny, i / layer);
            let mut visit = |j: usize| {
                if open[j] && steps[j] == Self::UNREACHABLE {
                    steps[j] = d;
                    queue.push(j as u32);
                }
            };
            if x + 1 < nx {
                visit(i + 1);
            }
            if x > 0 {
                visit(i - 1);
            }
            if y + 1 < ny {
                visit(i + nx);
            }
            if y > 0 {
                visit(i - nx);
            }
            if z + 1 < nz {
                visit(i + layer);
            }
            if z > 0 {
                visit(i - layer);
            }
        }
        Self { room, goal, steps }
    }

    pub fn goal(&self) -> Cell {
        self.goal
    }

    /// Steps from `c` to the goal; [`Self::UNREACHABLE`] outside the room or cut off.
    #[inline]
    pub fn steps(&self, c: Cell) -> u32 {
        self.room.index(c).map_or(Self::UNREACHABLE, |i| self.steps[i])
    }

    /// A shortest path from `from` to the goal, `from` first, stepping to the first face
    /// neighbour (in the order of [`Cell::neighbours6`]) one step closer; empty when cut off.
    pub fn descent(&self, from: Cell) -> Vec<Cell> {
        let mut d = self.steps(from);
        if d == Self::UNREACHABLE {
            return Vec::new();
        }
        let mut path = vec![from];
        let mut c = from;
        while d > 0 {
            c = c.neighbours6().into_iter().find(|&n| self.steps(n) == d - 1).expect("a closer neighbour exists");
            d -= 1;
            path.push(c);
        }
        path
    }
}

/// Whether the free cells form one biconnected graph: connected, and no single free cell
/// whose removal cuts the others apart (an articulation point). Fewer than three free cells
/// never qualify (PIBT needs a cycle through every pair of adjacent cells).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Biconnectivity {
    Biconnected,
    /// Some free cells cannot reach the others.
    Disconnected,
    /// Removing one of these cells (all of them, up to a few) cuts the free cells apart.
    CutCells {
        cells: Vec<Cell>,
        count: usize,
    },
    TooSmall,
}

/// The articulation points of the free-cell graph, by Tarjan's lowpoint search (iterative, so
/// large rooms do not overflow the stack).
pub fn biconnectivity(map: &Occupancy) -> Biconnectivity {
    let room = *map.room();
    let free: Vec<usize> = (0..room.cell_count()).filter(|&i| map.is_free(room.cell_at_index(i))).collect();
    if free.len() < 3 {
        return Biconnectivity::TooSmall;
    }
    const UNSEEN: u32 = u32::MAX;
    let n = room.cell_count();
    let mut order = vec![UNSEEN; n];
    let mut low = vec![0u32; n];
    let mut cut = vec![false; n];
    let neighbours = |i: usize| {
        room.cell_at_index(i).neighbours6().into_iter().filter_map(move |c| room.index(c).filter(|_| map.is_free(c)))
    };
    let root = free[0];
    let mut counter = 0u32;
    order[root] = counter;
    low[root] = counter;
    let mut root_children = 0;
    // (cell, parent, next neighbour slot to look at)
    let mut stack: Vec<(usize, usize, usize)> = vec![(root, usize::MAX, 0)];
    while let Some(&mut (v, parent, ref mut slot)) = stack.last_mut() {
        let next = neighbours(v).nth(*slot);
        *slot += 1;
        match next {
            Some(w) if order[w] == UNSEEN => {
                counter += 1;
                order[w] = counter;
                low[w] = counter;
                if v == root {
                    root_children += 1;
                }
                stack.push((w, v, 0));
            }
            Some(w) => {
                if w != parent {
                    low[v] = low[v].min(order[w]);
                }
            }
            None => {
                stack.pop();
                if let Some(&(p, _, _)) = stack.last() {
                    low[p] = low[p].min(low[v]);
                    if p != root && low[v] >= order[p] {
                        cut[p] = true;
                    }
                }
            }
        }
    }
    if free.iter().any(|&i| order[i] == UNSEEN) {
        return Biconnectivity::Disconnected;
    }
    cut[root] = root_children > 1;
    let cells: Vec<Cell> = (0..n).filter(|&i| cut[i]).map(|i| room.cell_at_index(i)).collect();
    if cells.is_empty() {
        Biconnectivity::Biconnected
    } else {
        let count = cells.len();
        Biconnectivity::CutCells { cells: cells.into_iter().take(5).collect(), count }
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn map(size: [u32; 3], blocked: &[Cell]) -> Occupancy {
        let mut o = Occupancy::empty(Room { size, cell: 1.0 });
        blocked.iter().for_each(|&c| o.block(c));
        o
    }

    /// Connected after removing `skip` (brute force).
    fn connected_without(o: &Occupancy, skip: Option<Cell>) -> bool {
        let room = *o.room();
        let free: Vec<Cell> = room.cells().filter(|&c| o.is_free(c) && Some(c) != skip).collect();
        let Some(&first) = free.first() else { return true };
        let field = DistanceField::new(room, first, |c| o.is_free(c) && Some(c) != skip);
        free.iter().all(|&c| field.steps(c) != DistanceField::UNREACHABLE)
    }

    #[test]
    fn distances_count_steps_around_obstacles() {
        // A wall across x = 1 with a gap at y = 2.
        let o = map([3, 3, 1], &[Cell::new(1, 0, 0), Cell::new(1, 1, 0)]);
        let f = DistanceField::new(*o.room(), Cell::new(0, 0, 0), |c| o.is_free(c));
        assert_eq!(f.steps(Cell::new(0, 0, 0)), 0);
        assert_eq!(f.steps(Cell::new(2, 0, 0)), 6);
        assert_eq!(f.steps(Cell::new(1, 0, 0)), DistanceField::UNREACHABLE);
        assert_eq!(f.steps(Cell::new(5, 0, 0)), DistanceField::UNREACHABLE);
        let path = f.descent(Cell::new(2, 0, 0));
        assert_eq!(path.len(), 7);
        assert!(path.windows(2).all(|w| w[0].manhattan(w[1]) == 1 && o.is_free(w[1])));
        assert_eq!(path.last(), Some(&Cell::new(0, 0, 0)));
    }

    #[test]
    fn a_corridor_is_cut_a_ring_is_not() {
        let corridor = map([4, 1, 1], &[]);
        assert!(matches!(biconnectivity(&corridor), Biconnectivity::CutCells { count: 2, .. }));
        let ring = map([3, 3, 1], &[Cell::new(1, 1, 0)]);
        assert_eq!(biconnectivity(&ring), Biconnectivity::Biconnected);
        let split = map([4, 1, 1], &[Cell::new(1, 0, 0)]);
        assert_eq!(biconnectivity(&split), Biconnectivity::Disconnected);
        assert_eq!(biconnectivity(&map([2, 1, 1], &[])), Biconnectivity::TooSmall);
    }

    use std::collections::VecDeque;

    proptest! {
        /// The distances are those of a breadth-first search over `Cell::neighbours6`, written
        /// the plain way, from any goal (blocked or not) of any map.
        #[test]
        fn distances_are_those_of_a_plain_breadth_first_search(
            size in (1_u32..=6, 1_u32..=6, 1_u32..=4),
            blocked in prop::collection::vec((0i32..6, 0i32..6, 0i32..4), 0..40),
            goal in (0i32..6, 0i32..6, 0i32..4),
        ) {
            let o = map([size.0, size.1, size.2], &blocked.into_iter().map(|(i, j, k)| Cell::new(i, j, k)).collect::<Vec<_>>());
            let room = *o.room();
            let goal = Cell::new(goal.0, goal.1, goal.2);
            let mut expected = vec![DistanceField::UNREACHABLE; room.cell_count()];
            if let Some(g) = room.index(goal) {
                expected[g] = 0;
                let mut queue = VecDeque::from([goal]);
                while let Some(c) = queue.pop_front() {
                    let d = expected[room.index(c).unwrap()];
                    for n in c.neighbours6() {
                        if let Some(i) = room.index(n) {
                            if expected[i] == DistanceField::UNREACHABLE && o.is_free(n) {
                                expected[i] = d + 1;
                                queue.push_back(n);
                            }
                        }
                    }
                }
            }
            let field = DistanceField::new(room, goal, |c| o.is_free(c));
            for c in room.cells() {
                prop_assert_eq!(field.steps(c), expected[room.index(c).unwrap()], "cell {}", c);
            }
        }

        #[test]
        fn cut_cells_are_exactly_the_cells_whose_removal_disconnects(
            size in (1_u32..=5, 1_u32..=5, 1_u32..=3),
            blocked in prop::collection::vec((0i32..5, 0i32..5, 0i32..3), 0..20),
        ) {
            let size = [size.0, size.1, size.2];
            let blocked: Vec<Cell> = blocked.into_iter().map(|(i, j, k)| Cell::new(i, j, k)).collect();
            let o = map(size, &blocked);
            let room = *o.room();
            let free: Vec<Cell> = room.cells().filter(|&c| o.is_free(c)).collect();
            let expected = if free.len() < 3 {
                Biconnectivity::TooSmall
            } else if !connected_without(&o, None) {
                Biconnectivity::Disconnected
            } else {
                let cut: Vec<Cell> = free.iter().copied().filter(|&c| !connected_without(&o, Some(c))).collect();
                if cut.is_empty() {
                    Biconnectivity::Biconnected
                } else {
                    let count = cut.len();
                    Biconnectivity::CutCells { cells: cut.into_iter().take(5).collect(), count }
                }
            };
            prop_assert_eq!(biconnectivity(&o), expected);
        }
    }
}
