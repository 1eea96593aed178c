//! The group search of `pibt_group` (docs/coordination.md §16): a joint plan for the few UAVs
//! one UAV can see, inside the cells it can see, found by A* over joint configurations with
//! operator decomposition (Standley 2010: one member moves per expansion, so a node has at most
//! seven children however large the group). Bounded twice: by the region and by a budget of
//! expansions, so it always returns, with a plan or with the reason there is none.
//!
//! A plan only moves a member into a cell that no member held at the start of the step, so
//! every step can be flown at once under the commit check: nobody follows anybody, nobody
//! swaps, and no two members meet in a cell.

use std::hash::{BuildHasher, Hash, Hasher};

use foldhash::fast::FixedState;
use hashbrown::hash_table::{Entry, HashTable};

use swarm_common::graph::DistanceField;
use swarm_common::grid::{Cell, Room};
use swarm_common::intent::{Moves, UavId};

/// One UAV of the group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Member {
    pub id: UavId,
    pub start: Cell,
    /// Where the plan must leave it: its goal when the goal lies in the region; `None` when
    /// any cell of the region will do.
    pub goal: Option<Cell>,
}

/// What a search found.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// The configurations from the start (first) to the one with every member with a goal on
    /// it (last), each one step after the one before, in the members' order.
    Plan(Vec<Vec<Cell>>),
    /// Every configuration the region allows was tried (or a member's goal cannot be reached
    /// inside it): there is no plan in this region.
    NoPlan,
    /// The budget of expansions ran out first.
    OverBudget,
}

/// The bounds of one search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Node expansions before it gives up.
    pub expansions: usize,
    /// The longest plan, in steps.
    pub steps: u32,
}

impl Bounds {
    /// What `pibt_group` searches with: tens of microseconds for a search that finds a plan
    /// with the few in the way, below 1 ms for one that spends the whole budget
    /// (agent/benches/coordination.rs).
    pub const DEFAULT: Bounds = Bounds { expansions: 4000, steps: 32 };
}

/// The most members a search plans for.
pub const MAX_MEMBERS: usize = Moves::CAPACITY;

/// The members' cells, as indices into the search's own list of cells (unused slots `NONE`):
/// two bytes a cell keep the states small, and the search fast.
type Config = [u16; MAX_MEMBERS];
const NONE: u16 = u16::MAX;
/// The most cells of the region a search uses: the first a flood from the members' starts finds
/// (far more than the region of `pibt_group`, about 80 cells, ever holds).
pub const MAX_CELLS: usize = NONE as usize;

/// A state of the search as the set of states seen tells states apart: the members' cells, the
/// member that moves next, and the cells held at the start of the step (all `NONE` when a step
/// begins). Hashed as whole words, not as a slice of bytes: the set is the search's main cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Seen {
    cells: Config,
    next: u8,
    base: Config,
}

impl Hash for Seen {
    #[inline]
    fn hash<H: Hasher>(&self, state: &mut H) {
        // Two bytes a cell, the whole state in two words.
        const _: () = assert!(MAX_MEMBERS <= 7, "a state's cells fit in 112 bits");
        let pack = |c: &Config| c.iter().enumerate().fold(0u128, |word, (i, &x)| word | u128::from(x) << (16 * i));
        state.write_u128(pack(&self.cells));
        state.write_u128(pack(&self.base) | u128::from(self.next) << 112);
    }
}

#[derive(Debug, Clone, Copy)]
struct Node {
    cells: Config,
    /// The member that moves next (0: a new step begins).
    next: u8,
    /// The node at which the current step began.
    base: u32,
    parent: u32,
    cost: u32,
    steps: u32,
}

/// Searches a plan for `members` through the cells `region` admits (which must already leave
/// out obstacles and the UAVs that are not members).
pub fn search(room: Room, region: &dyn Fn(Cell) -> bool, members: &[Member], bounds: Bounds) -> Outcome {
    search_counted(room, region, members, bounds).0
}

/// Searches with the first `smallest` of `members` (the others stay where they are, in the
/// way), then with one more at a time until there is a plan, all of them have been tried, or
/// the budget, shared by the searches, is spent. Small groups are searched in microseconds; the
/// UAVs that must move are usually few. Returns the outcome and how many members it planned for.
pub fn search_growing(
    room: Room,
    region: &dyn Fn(Cell) -> bool,
    members: &[Member],
    smallest: usize,
    bounds: Bounds,
) -> (Outcome, usize) {
    let mut left = bounds.expansions;
    let mut over = false;
    for k in smallest.clamp(1, members.len().max(1))..=members.len() {
        let (group, rest) = members.split_at(k);
        let region_k = |c: Cell| region(c) && !rest.iter().any(|m| m.start == c);
        let (outcome, used) = search_counted(room, &region_k, group, Bounds { expansions: left, ..bounds });
        left -= used;
        match outcome {
            Outcome::Plan(_) => return (outcome, k),
            Outcome::OverBudget => over = true,
            Outcome::NoPlan => {}
        }
        if left == 0 {
            break;
        }
    }
    (if over { Outcome::OverBudget } else { Outcome::NoPlan }, members.len())
}

/// The cells the members can reach through the region (their starts among them), numbered in
/// the order a flood from the starts finds them, each with its region neighbours in
/// `neighbours6` order.
#[derive(Default)]
struct Local {
    cells: Vec<Cell>,
    /// Each room cell's number among `cells` (`NONE`: not among them), for `room`.
    number: Vec<u16>,
    room: Option<Room>,
    adjacent: Vec<Vec<u16>>,
}

impl Local {
    /// Floods anew (the last flood's cells forgotten, its buffers kept); the members' starts
    /// among the cells, or `None` when a start lies outside the room.
    fn flood(&mut self, room: Room, region: &dyn Fn(Cell) -> bool, members: &[Member]) -> Option<Config> {
        match self.room {
            Some(last) if last == room => {
                for &c in &self.cells {
                    self.number[last.index(c).expect("a flooded cell is in its room")] = NONE;
                }
            }
            _ => {
                self.number.clear();
                self.number.resize(room.cell_count(), NONE);
                self.room = Some(room);
            }
        }
        self.cells.clear();
        let Local { cells, number, adjacent, .. } = self;
        let mut intern = |c: Cell, cells: &mut Vec<Cell>| -> Option<u16> {
            let i = room.index(c)?;
            if number[i] == NONE {
                if cells.len() == MAX_CELLS {
                    return None;
                }
                number[i] = cells.len() as u16;
                cells.push(c);
            }
            Some(number[i])
        };
        let mut start = [NONE; MAX_MEMBERS];
        for (k, m) in members.iter().enumerate() {
            start[k] = intern(m.start, cells)?;
        }
        let mut at = 0;
        while at < cells.len() {
            if adjacent.len() == at {
                adjacent.push(Vec::new());
            }
            adjacent[at].clear();
            for c in cells[at].neighbours6() {
                if room.contains(c) && region(c) {
                    if let Some(i) = intern(c, cells) {
                        adjacent[at].push(i);
                    }
                }
            }
            at += 1;
        }
        adjacent.truncate(cells.len());
        Some(start)
    }
}

/// The buffers of a search, kept from one search to the next on the same thread: a search that
/// spends its whole budget on new buffers takes about half as long again, growing them
/// (agent/benches/coordination.rs). Each search clears them (keeping their capacity) before it
/// starts; nothing in them carries over.
#[derive(Default)]
struct Scratch {
    local: Local,
    nodes: Vec<Node>,
    open: Open,
    /// The states seen, each as the index of its node: four bytes an entry keep small the
    /// memory that a search spending its whole budget touches all over.
    seen: HashTable<u32>,
}

thread_local! {
    static SCRATCH: std::cell::Cell<Scratch> = std::cell::Cell::new(Scratch::default());
}

/// [`search`], and how many expansions it made.
fn search_counted(room: Room, region: &dyn Fn(Cell) -> bool, members: &[Member], bounds: Bounds) -> (Outcome, usize) {
    // Taken, not borrowed: a search inside `region` (there is none) would start with empty buffers.
    let mut scratch = SCRATCH.take();
    let found = search_in(&mut scratch, room, region, members, bounds);
    SCRATCH.set(scratch);
    found
}

fn search_in(
    scratch: &mut Scratch,
    room: Room,
    region: &dyn Fn(Cell) -> bool,
    members: &[Member],
    bounds: Bounds,
) -> (Outcome, usize) {
    let n = members.len();
    assert!((1..=MAX_MEMBERS).contains(&n), "a group search plans for 1 to {MAX_MEMBERS} members, not {n}");
    let Scratch { local, nodes, open, seen } = scratch;
    let Some(start) = local.flood(room, region, members) else { return (Outcome::NoPlan, 0) };
    let Local { cells, number, adjacent, .. } = &*local;
    // A goal the flood did not reach (`NONE`) is never entered: the search then ends without a plan.
    let goal: Vec<Option<u16>> =
        members.iter().map(|m| m.goal.map(|g| room.index(g).map_or(NONE, |i| number[i]))).collect();
    let distance: Vec<Vec<u32>> = members
        .iter()
        .zip(&goal)
        .map(|(m, &goal)| match (m.goal, goal) {
            // A goal among the cells: a flood over them alone. Any other (outside the region,
            // or a cell of it the members cannot reach): the room's field through the region.
            (Some(_), Some(source)) if source != NONE => steps_from(adjacent, source),
            (Some(g), _) => {
                let field = DistanceField::new(room, g, |c| region(c));
                cells.iter().map(|&c| field.steps(c)).collect()
            }
            (None, _) => vec![0; cells.len()],
        })
        .collect();
    if (0..n).any(|k| distance[k][start[k] as usize] == DistanceField::UNREACHABLE) {
        return (Outcome::NoPlan, 0);
    }
    let heuristic = |c: &Config| (0..n).map(|k| distance[k][c[k] as usize]).sum::<u32>();
    let done = |c: &Config| (0..n).all(|k| goal[k].is_none_or(|g| g == c[k]));

    // Room for the children of the first expansions: most searches end within them.
    let room_for = bounds.expansions.min(512) * 4;
    nodes.clear();
    nodes.reserve(room_for);
    nodes.push(Node { cells: start, next: 0, base: 0, parent: 0, cost: 0, steps: 0 });
    // (f, h, insertion order) smallest first: deterministic on every platform.
    open.clear();
    open.reserve(room_for);
    open.push(heuristic(&start), heuristic(&start), 0);
    // Only inserted into, never iterated: the hasher (and the capacity left by the last
    // search) cannot change the search.
    let hasher = FixedState::default();
    let state_of = |nodes: &[Node], i: u32| {
        let node = &nodes[i as usize];
        let base = if node.next == 0 { [NONE; MAX_MEMBERS] } else { nodes[node.base as usize].cells };
        Seen { cells: node.cells, next: node.next, base }
    };
    seen.clear();
    seen.reserve(room_for, |&i| hasher.hash_one(state_of(nodes, i)));
    seen.insert_unique(hasher.hash_one(state_of(nodes, 0)), 0, |&i| hasher.hash_one(state_of(nodes, i)));
    let mut expansions = 0;
    while let Some((at, h_node)) = open.pop() {
        let at = at as usize;
        let node = nodes[at];
        if node.next == 0 && done(&node.cells) {
            return (Outcome::Plan(unwind(nodes, at, n, cells)), expansions);
        }
        if expansions == bounds.expansions {
            return (Outcome::OverBudget, expansions);
        }
        expansions += 1;
        if node.next == 0 && node.steps == bounds.steps {
            continue;
        }
        let k = usize::from(node.next);
        let base = if k == 0 { at as u32 } else { node.base };
        let held = nodes[base as usize].cells;
        let here = node.cells[k];
        let stays_free = goal[k].is_none_or(|g| g == here);
        let options = std::iter::once(here).chain(
            // Whole arrays: the slots past the members hold `NONE`, never a cell's number, and a
            // fixed length compares faster than `..n`.
            adjacent[here as usize].iter().copied().filter(|c| !held.contains(c) && !node.cells.contains(c)),
        );
        for to in options {
            let mut cells = node.cells;
            cells[k] = to;
            let next = ((k + 1) % n) as u8;
            let cost = node.cost + u32::from(to != here || !stays_free);
            let steps = node.steps + u32::from(next == 0);
            let base_cells = if next == 0 { [NONE; MAX_MEMBERS] } else { held };
            let state = Seen { cells, next, base: base_cells };
            let index = nodes.len() as u32;
            let nodes_now: &[Node] = nodes;
            match seen.entry(
                hasher.hash_one(state),
                |&i| state_of(nodes_now, i) == state,
                |&i| hasher.hash_one(state_of(nodes_now, i)),
            ) {
                Entry::Occupied(_) => continue,
                Entry::Vacant(slot) => {
                    slot.insert(index);
                }
            }
            // Only member k moved: its distance changes, the others' stay.
            let h = h_node - distance[k][usize::from(here)] + distance[k][usize::from(to)];
            nodes.push(Node { cells, next, base, parent: at as u32, cost, steps });
            open.push(cost + 2 * h, h, index);
        }
    }
    (Outcome::NoPlan, expansions)
}

/// The open list of the search: node indices by `(f, h)`, smallest first, and within one
/// `(f, h)` first in, first out, which is the order a binary heap of `(f, h, insertion number)`
/// pops in, without its logarithmic pushes and pops (f and h are small integers). The nodes of
/// one `(f, h)` are chained through `after`, so a push allocates nothing most of the time.
#[derive(Default)]
struct Open {
    /// `by_f[f].by_h[h]`: the nodes queued with that f and h.
    by_f: Vec<Level>,
    /// No node is queued below this f.
    lowest_f: usize,
    len: usize,
    /// `after[node]`: the node queued after it with the same f and h.
    after: Vec<u32>,
}

#[derive(Default)]
struct Level {
    by_h: Vec<Fifo>,
    /// No node of this f is queued below this h.
    lowest_h: usize,
    len: usize,
}

/// The first and last node of a chain; `first` is `NOBODY` when it is empty.
#[derive(Clone, Copy)]
struct Fifo {
    first: u32,
    last: u32,
}

const NOBODY: u32 = u32::MAX;
const EMPTY: Fifo = Fifo { first: NOBODY, last: NOBODY };

impl Open {
    /// Empties it, keeping its buffers.
    fn clear(&mut self) {
        for level in &mut self.by_f {
            level.by_h.fill(EMPTY);
            level.lowest_h = 0;
            level.len = 0;
        }
        self.lowest_f = 0;
        self.len = 0;
        self.after.clear();
    }

    fn reserve(&mut self, nodes: usize) {
        self.after.reserve(nodes);
    }

    fn push(&mut self, f: u32, h: u32, node: u32) {
        let (f, h, at) = (f as usize, h as usize, node as usize);
        if self.after.len() <= at {
            self.after.resize(at + 1, NOBODY);
        }
        self.after[at] = NOBODY;
        if self.by_f.len() <= f {
            self.by_f.resize_with(f + 1, Level::default);
        }
        let level = &mut self.by_f[f];
        if level.by_h.len() <= h {
            level.by_h.resize(h + 1, EMPTY);
        }
        let fifo = &mut level.by_h[h];
        if fifo.first == NOBODY {
            fifo.first = node;
        } else {
            self.after[fifo.last as usize] = node;
        }
        fifo.last = node;
        level.len += 1;
        self.len += 1;
        if level.len == 1 || h < level.lowest_h {
            level.lowest_h = h;
        }
        if self.len == 1 || f < self.lowest_f {
            self.lowest_f = f;
        }
    }

    /// The first node of the lowest `(f, h)`, and its h.
    fn pop(&mut self) -> Option<(u32, u32)> {
        if self.len == 0 {
            return None;
        }
        while self.by_f[self.lowest_f].len == 0 {
            self.lowest_f += 1;
        }
        let level = &mut self.by_f[self.lowest_f];
        while level.by_h[level.lowest_h].first == NOBODY {
            level.lowest_h += 1;
        }
        let h = level.lowest_h;
        let fifo = &mut level.by_h[h];
        let node = fifo.first;
        fifo.first = self.after[node as usize];
        level.len -= 1;
        self.len -= 1;
        Some((node, h as u32))
    }
}

/// The steps from every cell of the search to `source` through the cells, moving only into
/// cells of the region (those `adjacent` lists): the distances [`DistanceField`] gives to a goal
/// among them, without a pass over the whole room.
fn steps_from(adjacent: &[Vec<u16>], source: u16) -> Vec<u32> {
    let mut steps = vec![DistanceField::UNREACHABLE; adjacent.len()];
    steps[usize::from(source)] = 0;
    let mut queue = std::collections::VecDeque::from([source]);
    while let Some(here) = queue.pop_front() {
        let d = steps[usize::from(here)] + 1;
        for &next in &adjacent[usize::from(here)] {
            if steps[usize::from(next)] == DistanceField::UNREACHABLE {
                steps[usize::from(next)] = d;
                queue.push_back(next);
            }
        }
    }
    steps
}

/// The configurations at the step boundaries from the root to `at`.
fn unwind(nodes: &[Node], mut at: usize, n: usize, cells: &[Cell]) -> Vec<Vec<Cell>> {
    let config = |node: &Node| node.cells[..n].iter().map(|&i| cells[i as usize]).collect::<Vec<Cell>>();
    let mut plan = vec![config(&nodes[at])];
    while at != 0 {
        at = nodes[at].parent as usize;
        if nodes[at].next == 0 {
            plan.push(config(&nodes[at]));
        }
    }
    plan.reverse();
    plan
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A corridor of `length` cells along x, with side pockets at y = 1 over the x in `pockets`.
    fn corridor(length: i32, pockets: &[i32]) -> (Room, impl Fn(Cell) -> bool + '_) {
        let room = Room { size: [length as u32, 2, 1], cell: 1.0 };
        let free = move |c: Cell| c.0[1] == 0 || pockets.contains(&c.0[0]);
        (room, free)
    }

    fn member(id: UavId, start: Cell, goal: Option<Cell>) -> Member {
        Member { id, start, goal }
    }

    /// Every step moves each member at most one face, into a cell no member held before the step.
    fn check(plan: &[Vec<Cell>], members: &[Member], region: &dyn Fn(Cell) -> bool) {
        assert_eq!(plan[0], members.iter().map(|m| m.start).collect::<Vec<_>>());
        for m in 0..members.len() {
            if let Some(g) = members[m].goal {
                assert_eq!(plan.last().unwrap()[m], g, "member {m} ends on its goal");
            }
        }
        for w in plan.windows(2) {
            for (k, (&a, &b)) in w[0].iter().zip(&w[1]).enumerate() {
                assert!(a == b || a.neighbours6().contains(&b), "member {k} jumps {a:?} → {b:?}");
                assert!(region(b), "member {k} leaves the region at {b:?}");
                assert!(a == b || !w[0].contains(&b), "member {k} follows into {b:?}");
            }
            let mut after = w[1].clone();
            after.sort();
            after.dedup();
            assert_eq!(after.len(), w[1].len(), "two members in one cell: {:?}", w[1]);
        }
    }

    #[test]
    fn a_state_of_the_search_hashes_every_member_cell_and_whose_turn_it_is() {
        // The set of states seen stays fast only if states that differ anywhere hash apart.
        use std::hash::BuildHasher;
        let hash = |s: &Seen| FixedState::default().hash_one(s);
        let state = Seen { cells: [1, 2, 3, 4, 5, 6], next: 2, base: [7, 8, 9, 10, 11, 12] };
        let mut hashes = vec![hash(&state)];
        for k in 0..MAX_MEMBERS {
            let mut cells = state.cells;
            cells[k] += 100;
            hashes.push(hash(&Seen { cells, ..state }));
            let mut base = state.base;
            base[k] += 100;
            hashes.push(hash(&Seen { base, ..state }));
        }
        hashes.push(hash(&Seen { next: 3, ..state }));
        let mut distinct = hashes.clone();
        distinct.sort_unstable();
        distinct.dedup();
        assert_eq!(distinct.len(), hashes.len(), "{hashes:x?}");
    }

    proptest::proptest! {
        #[test]
        fn the_distances_over_the_searched_cells_are_those_of_the_room_field(
            free in proptest::collection::vec(proptest::bool::weighted(0.7), 5 * 4 * 3),
            starts in proptest::collection::vec(0..60usize, 1..=MAX_MEMBERS),
        ) {
            let room = Room { size: [5, 4, 3], cell: 1.0 };
            let region = |c: Cell| room.index(c).is_some_and(|i| free[i]);
            let members: Vec<Member> =
                starts.iter().map(|&i| member(0, room.cell_at_index(i), None)).collect();
            let mut local = Local::default();
            local.flood(room, &region, &members).expect("every start is in the room");
            for (g, &goal) in local.cells.iter().enumerate() {
                let field = DistanceField::new(room, goal, region);
                let steps = steps_from(&local.adjacent, g as u16);
                for (c, &cell) in local.cells.iter().enumerate() {
                    proptest::prop_assert_eq!(steps[c], field.steps(cell), "from {:?} to {:?}", cell, goal);
                }
            }
        }
    }

    proptest::proptest! {
        #[test]
        fn a_search_after_others_on_the_same_thread_finds_what_a_first_search_finds(
            size in proptest::sample::select(vec![[5u32, 4, 3], [4, 4, 2], [7, 2, 1]]),
            free in proptest::collection::vec(proptest::bool::weighted(0.75), 60),
            picked in proptest::sample::subsequence((0..60usize).collect::<Vec<_>>(), 2..=12),
            expansions in 0..400usize,
        ) {
            // The cases run one after the other on this thread, each on the buffers the last
            // one left; a thread of its own starts a search with none.
            let room = Room { size, cell: 1.0 };
            let cells = room.cell_count();
            let region = |c: Cell| room.index(c).is_some_and(|i| free[i]);
            let picked: Vec<usize> = picked.into_iter().filter(|&i| i < cells).collect();
            let n = (picked.len() / 2).clamp(1, MAX_MEMBERS);
            let members: Vec<Member> = (0..n)
                .map(|k| {
                    let goal = picked.get(n + k).map(|&g| room.cell_at_index(g));
                    member(k as UavId, room.cell_at_index(picked.get(k).copied().unwrap_or(0)), goal)
                })
                .collect();
            let bounds = Bounds { expansions, steps: 12 };
            let here = search_counted(room, &region, &members, bounds);
            let fresh = std::thread::spawn(move || {
                let region = |c: Cell| room.index(c).is_some_and(|i| free[i]);
                search_counted(room, &region, &members, bounds)
            })
            .join()
            .expect("the search on a thread of its own");
            proptest::prop_assert_eq!(here, fresh);
        }
    }

    proptest::proptest! {
        #[test]
        fn the_open_list_pops_in_the_order_of_a_heap_of_f_h_and_insertion_number(
            steps in proptest::collection::vec((proptest::bool::weighted(0.6), 0..40u32, 0..20u32), 1..300),
        ) {
            use std::cmp::Reverse;
            let mut open = Open::default();
            let mut heap = std::collections::BinaryHeap::new();
            for (index, &(push, f, h)) in steps.iter().enumerate() {
                if push {
                    open.push(f, h, index as u32);
                    heap.push(Reverse((f, h, index as u32)));
                } else {
                    let want = heap.pop().map(|Reverse((_, h, index))| (index, h));
                    proptest::prop_assert_eq!(open.pop(), want);
                }
            }
            while let Some(Reverse((_, h, index))) = heap.pop() {
                proptest::prop_assert_eq!(open.pop(), Some((index, h)));
            }
            proptest::prop_assert_eq!(open.pop(), None);
        }
    }

    #[test]
    fn two_uavs_pass_each_other_through_a_side_pocket() {
        // The corridor case no PIBT rule solves (agent/tests/pibt.rs): A from x = 6 to 3, B from
        // 0 to 4, pockets off x = 1 and 5.
        let (room, region) = corridor(7, &[1, 5]);
        let members = [
            member(0, Cell::new(4, 0, 0), Some(Cell::new(3, 0, 0))),
            member(1, Cell::new(3, 0, 0), Some(Cell::new(4, 0, 0))),
        ];
        let Outcome::Plan(plan) = search(room, &region, &members, Bounds::DEFAULT) else { panic!("no plan") };
        check(&plan, &members, &region);
        assert!(plan.len() <= 12, "{} steps", plan.len() - 1);
    }

    #[test]
    fn a_member_without_a_goal_in_the_region_only_has_to_make_room() {
        let (room, region) = corridor(5, &[1]);
        let members = [member(0, Cell::new(0, 0, 0), Some(Cell::new(4, 0, 0))), member(1, Cell::new(2, 0, 0), None)];
        let Outcome::Plan(plan) = search(room, &region, &members, Bounds::DEFAULT) else { panic!("no plan") };
        check(&plan, &members, &region);
        assert_eq!(plan.last().unwrap()[1], Cell::new(1, 1, 0), "the other waits in the pocket");
    }

    #[test]
    fn already_there_is_a_plan_of_no_steps() {
        let (room, region) = corridor(3, &[]);
        let members = [member(0, Cell::new(1, 0, 0), Some(Cell::new(1, 0, 0)))];
        assert_eq!(search(room, &region, &members, Bounds::DEFAULT), Outcome::Plan(vec![vec![Cell::new(1, 0, 0)]]));
    }

    #[test]
    fn a_region_too_small_to_pass_in_says_there_is_no_plan() {
        // No pocket: the two can never pass each other in a corridor one cell wide.
        let (room, region) = corridor(6, &[]);
        let members = [
            member(0, Cell::new(4, 0, 0), Some(Cell::new(1, 0, 0))),
            member(1, Cell::new(1, 0, 0), Some(Cell::new(4, 0, 0))),
        ];
        assert_eq!(search(room, &region, &members, Bounds::DEFAULT), Outcome::NoPlan);
        // A goal outside the cells the region admits: no plan, at once.
        let members = [member(0, Cell::new(0, 0, 0), Some(Cell::new(2, 1, 0)))];
        assert_eq!(search(room, &region, &members, Bounds::DEFAULT), Outcome::NoPlan);
    }

    #[test]
    fn a_search_that_needs_more_than_its_budget_gives_up() {
        let (room, region) = corridor(7, &[1, 5]);
        let members = [
            member(0, Cell::new(6, 0, 0), Some(Cell::new(3, 0, 0))),
            member(1, Cell::new(0, 0, 0), Some(Cell::new(4, 0, 0))),
        ];
        let tight = Bounds { expansions: 5, ..Bounds::DEFAULT };
        assert_eq!(search(room, &region, &members, tight), Outcome::OverBudget);
        let short = Bounds { steps: 3, ..Bounds::DEFAULT };
        assert_eq!(search(room, &region, &members, short), Outcome::NoPlan, "no plan of three steps");
        let Outcome::Plan(plan) = search(room, &region, &members, Bounds::DEFAULT) else { panic!("no plan") };
        check(&plan, &members, &region);
    }

    #[test]
    fn a_search_expands_as_many_states_as_the_one_the_batches_were_measured_with() {
        // What the search merges and the order it expands in decide which plan it finds and
        // how much of its budget it spends; a change to either shows here, and the batches of
        // docs/batch.md need running again.
        let expansions = |room, region: &dyn Fn(Cell) -> bool, members: &[Member]| {
            search_counted(room, region, members, Bounds::DEFAULT).1
        };
        let (room, region) = corridor(7, &[1, 5]);
        let pass = [
            member(0, Cell::new(6, 0, 0), Some(Cell::new(3, 0, 0))),
            member(1, Cell::new(0, 0, 0), Some(Cell::new(4, 0, 0))),
        ];
        assert_eq!(expansions(room, &region, &pass), 122);
        let (room, region) = corridor(7, &[4, 5]);
        let stacked = [
            member(0, Cell::new(2, 0, 0), Some(Cell::new(2, 0, 0))),
            member(1, Cell::new(3, 0, 0), Some(Cell::new(0, 0, 0))),
            member(2, Cell::new(4, 0, 0), Some(Cell::new(1, 0, 0))),
        ];
        assert_eq!(expansions(room, &region, &stacked), 1752);
        let (room, region) = corridor(6, &[]);
        let stuck = [
            member(0, Cell::new(4, 0, 0), Some(Cell::new(1, 0, 0))),
            member(1, Cell::new(1, 0, 0), Some(Cell::new(4, 0, 0))),
        ];
        assert_eq!(expansions(room, &region, &stuck), 50, "every state of the region, then no plan");
        // A goal beside the region but not in it (a cell another UAV holds): the members are
        // led towards it until every state of the region has been tried.
        let (room, region) = corridor(5, &[]);
        let beside = [member(0, Cell::new(0, 0, 0), Some(Cell::new(2, 1, 0)))];
        assert_eq!(search(room, &region, &beside, Bounds::DEFAULT), Outcome::NoPlan);
        assert_eq!(expansions(room, &region, &beside), 5);
    }

    #[test]
    fn three_stacked_goals_in_a_dead_end_are_filled_deepest_first() {
        // Dead end x = 0..=2 of a corridor; the UAV for the mouth sits on its goal.
        let (room, region) = corridor(7, &[4, 5]);
        let members = [
            member(0, Cell::new(2, 0, 0), Some(Cell::new(2, 0, 0))),
            member(1, Cell::new(3, 0, 0), Some(Cell::new(0, 0, 0))),
            member(2, Cell::new(4, 0, 0), Some(Cell::new(1, 0, 0))),
        ];
        let Outcome::Plan(plan) = search(room, &region, &members, Bounds::DEFAULT) else { panic!("no plan") };
        check(&plan, &members, &region);
    }
}
