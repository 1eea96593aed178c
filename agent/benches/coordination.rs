//! One coordination decision with 60 neighbours in sensing range (docs/coordination.md §10):
//! the UAV at the centre of the paper's 12 × 12 × 12 room, settled, with 60 UAVs on distinct
//! cells within 3 m, each with a PIBT claim (some asking for cells, one asking for the
//! deciding UAV's own cell, so it is pushed). Target: ≤ 50 µs for the PIBT decision, also when
//! a newly sensed obstacle makes it rebuild its distance field over the room.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use swarm_agent::coordination::{CoordInput, Coordinator, NeighbourView};
use swarm_agent::local_map::LocalMap;
use swarm_common::grid::{Cell, Room};
use swarm_common::intent::{Intent, Mode, Priority, Push, Trail};
use swarm_common::params::{PolicyKind, PolicyParams};

const ROOM: Room = Room { size: [12, 12, 12], cell: 1.0 };
const ME: Cell = Cell::new(6, 6, 6);

/// 60 neighbours on the cells nearest to `ME` (not `ME` itself), within 3 m.
fn neighbours(pibt: bool) -> Vec<NeighbourView> {
    let mut cells: Vec<Cell> =
        ROOM.cells().filter(|&c| c != ME && (ROOM.centre(c) - ROOM.centre(ME)).norm() <= 3.0).collect();
    cells.sort_by_key(|&c| (c.manhattan(ME), c));
    cells.truncate(60);
    assert_eq!(cells.len(), 60);
    cells
        .iter()
        .enumerate()
        .map(|(k, &cell)| {
            let id = k as u32 + 1;
            let request = match k {
                // The nearest one asks for the deciding UAV's cell, with a higher priority.
                0 => Some(ME),
                k if k % 3 == 0 => Some(cell.step(0, 1)),
                _ => None,
            };
            let priority = Priority { since: if k == 0 { 0 } else { 50 + k as u64 }, origin: id };
            let push = pibt.then_some(Push { request, ..Push::with_priority(priority) });
            let proposal = (k % 5 == 1).then(|| cell.step(1, 1));
            let intent = Intent {
                rank: id,
                occupied: cell,
                target: None,
                proposal,
                mode: Mode::Holding,
                push,
                trail: Trail::EMPTY,
            };
            NeighbourView { id, cell: Some(cell), intent: Some(intent), intent_tick: 99 }
        })
        .collect()
}

fn decision(c: &mut Criterion) {
    let map = LocalMap::new(ROOM);
    let mut sensed = LocalMap::new(ROOM);
    sensed.observe(&[Cell::new(9, 9, 9)]);
    let policy = PolicyParams { kind: PolicyKind::Pibt, ..PolicyParams::default() };
    let views = neighbours(true);
    let input = |tick: u64, map: &'static LocalMap| CoordInput {
        tick,
        time: tick as f64 * 0.01,
        reached: Some(ME),
        map,
        neighbours: &views,
        predicted: &[],
        trail: &[],
    };
    let (map, sensed): (&'static LocalMap, &'static LocalMap) = (Box::leak(Box::new(map)), Box::leak(Box::new(sensed)));
    let mut warm = Coordinator::new(0, 0, ROOM, ME, Cell::new(11, 11, 11), policy);
    // The first step builds what the policy keeps between decisions (its distance field).
    warm.step(&input(99, map));
    c.bench_function("pibt: one decision, 60 neighbours in range", |b| {
        b.iter_batched_ref(|| warm.clone(), |coord| black_box(coord.step(&input(100, map))), BatchSize::SmallInput)
    });
    c.bench_function(
        "pibt: one decision, 60 neighbours in range, a new obstacle sensed (distance field rebuilt)",
        |b| {
            b.iter_batched_ref(
                || warm.clone(),
                |coord| black_box(coord.step(&input(100, sensed))),
                BatchSize::SmallInput,
            )
        },
    );
}

/// `pibt_make_way` (docs/coordination.md §15): the UAV is settled on its goal `ME`, walled in but
/// for the cell below, where a neighbour wants `ME` next, and the dead end above (two cells one
/// behind the other); 59 more neighbours on the free cells nearest to it. The decision finds
/// the dead end and the way out, gives its goal up and builds its field to the nearest cell off
/// the corridor over the whole room.
fn making_way(c: &mut Criterion) {
    let (below, end) = ([ME.step(2, -1)], [ME.step(2, 1), ME.step(2, 2)]);
    let mut walls: Vec<Cell> = [ME, end[0], end[1]]
        .iter()
        .flat_map(|c| c.neighbours6())
        .filter(|w| *w != ME && !below.contains(w) && !end.contains(w))
        .collect();
    walls.sort_unstable();
    walls.dedup();
    let mut map = LocalMap::new(ROOM);
    map.observe(&walls);
    let mut cells: Vec<Cell> = ROOM
        .cells()
        .filter(|&c| c != ME && !end.contains(&c) && !walls.contains(&c) && !below.contains(&c))
        .filter(|&c| (ROOM.centre(c) - ROOM.centre(ME)).norm() <= 3.0)
        .collect();
    cells.sort_by_key(|&c| (c.manhattan(ME), c));
    cells.truncate(59);
    let view = |id: u32, cell: Cell, wants: Option<Cell>| {
        let push = Push {
            priority: Priority { since: id as u64, origin: id },
            request: None,
            serves: None,
            refuses: false,
            wants,
            making_way: None,
            goal: None,
            group: None,
        };
        let intent = Intent {
            rank: id,
            occupied: cell,
            target: None,
            proposal: None,
            mode: Mode::Holding,
            push: Some(push),
            trail: Trail::EMPTY,
        };
        NeighbourView { id, cell: Some(cell), intent: Some(intent), intent_tick: 99 }
    };
    let others: Vec<NeighbourView> = cells.iter().enumerate().map(|(k, &c)| view(k as u32 + 2, c, None)).collect();
    let waiting: Vec<NeighbourView> = std::iter::once(view(1, below[0], None)).chain(others.iter().copied()).collect();
    let wanting: Vec<NeighbourView> = std::iter::once(view(1, below[0], Some(ME))).chain(others).collect();
    let map: &'static LocalMap = Box::leak(Box::new(map));
    let input = |tick: u64, neighbours: &'static [NeighbourView]| CoordInput {
        tick,
        time: tick as f64 * 0.01,
        reached: Some(ME),
        map,
        neighbours,
        predicted: &[],
        trail: &[],
    };
    let (waiting, wanting): (&'static [NeighbourView], &'static [NeighbourView]) =
        (Box::leak(waiting.into_boxed_slice()), Box::leak(wanting.into_boxed_slice()));
    let policy = PolicyParams { kind: PolicyKind::PibtMakeWay, ..PolicyParams::default() };
    let mut warm = Coordinator::new(0, 0, ROOM, ME, ME, policy);
    warm.step(&input(99, waiting));
    assert_eq!(warm.intent().mode, Mode::Arrived);
    let mut check = warm.clone();
    assert_eq!(check.step(&input(100, wanting)).intent.mode, Mode::Holding, "it makes way");
    c.bench_function(
        "pibt_make_way: the decision to make way, 60 neighbours in range (field to off the corridor)",
        |b| {
            b.iter_batched_ref(
                || warm.clone(),
                |coord| black_box(coord.step(&input(100, wanting))),
                BatchSize::SmallInput,
            )
        },
    );
    c.bench_function("pibt_make_way: a decision on its goal, 60 neighbours in range, none wanting it", |b| {
        b.iter_batched_ref(|| warm.clone(), |coord| black_box(coord.step(&input(100, waiting))), BatchSize::SmallInput)
    });
}

/// The group search of `pibt_group` (docs/coordination.md §16) on a region of a dense room (the
/// 27 free cells round a junction in front of a dead end three cells long, 10 × 10 × 4 room,
/// 100 UAVs, seed 10): six members, the leader's goal at the far end of the dead end and a
/// member parked on the cell before it. Searched as the policy does (the two in the way first):
/// a plan of nine steps. Searched with all six at once: over budget, the most a search costs,
/// on the buffers of the searches before it and, once, on a thread of its own.
fn group_search(c: &mut Criterion) {
    use swarm_agent::coordination::group::{search, search_growing, Bounds, Member, Outcome};
    let room = Room { size: [10, 10, 4], cell: 1.0 };
    let free: Vec<Cell> = [
        [7, 7, 1],
        [8, 7, 1],
        [9, 7, 1],
        [7, 9, 1],
        [9, 9, 1],
        [7, 6, 2],
        [8, 6, 2],
        [9, 6, 2],
        [7, 7, 2],
        [8, 7, 2],
        [9, 7, 2],
        [7, 8, 2],
        [8, 8, 2],
        [9, 8, 2],
        [6, 9, 2],
        [7, 9, 2],
        [7, 6, 3],
        [8, 6, 3],
        [9, 6, 3],
        [6, 7, 3],
        [7, 7, 3],
        [9, 7, 3],
        [6, 8, 3],
        [8, 8, 3],
        [6, 9, 3],
        [8, 9, 3],
        [9, 9, 3],
    ]
    .into_iter()
    .map(Cell)
    .collect();
    let members: Vec<Member> = [
        ([8, 8, 3], [9, 9, 3]),
        ([8, 9, 3], [8, 9, 3]),
        ([7, 7, 3], [7, 7, 3]),
        ([8, 7, 2], [8, 8, 2]),
        ([8, 6, 3], [8, 6, 3]),
        ([8, 6, 2], [8, 6, 2]),
    ]
    .into_iter()
    .enumerate()
    .map(|(id, (start, goal))| Member { id: id as u32, start: Cell(start), goal: Some(Cell(goal)) })
    .collect();
    let region = |c: Cell| free.contains(&c);
    let (grown, planned) = search_growing(room, &region, &members, 2, Bounds::DEFAULT);
    assert!(matches!(grown, Outcome::Plan(ref p) if p.len() == 10) && planned == 2, "{grown:?}");
    assert_eq!(search(room, &region, &members, Bounds::DEFAULT), Outcome::OverBudget);
    c.bench_function("pibt_group: group search, the two in the way of six (a plan of 9 steps)", |b| {
        b.iter(|| black_box(search_growing(room, &region, black_box(&members), 2, Bounds::DEFAULT)))
    });
    c.bench_function("pibt_group: group search, all six at once (over budget: 4,000 expansions)", |b| {
        b.iter(|| black_box(search(room, &region, black_box(&members), Bounds::DEFAULT)))
    });
    // The search keeps its buffers from one search to the next on a thread: a UAV in a process
    // of its own meets this cost in the first search of its run that spends the whole budget.
    c.bench_function(
        "pibt_group: group search, over budget as a thread's first search (its buffers grown from none)",
        |b| {
            b.iter_custom(|iterations| {
                (0..iterations)
                    .map(|_| {
                        std::thread::scope(|s| {
                            s.spawn(|| {
                                let started = std::time::Instant::now();
                                black_box(search(room, &region, black_box(&members), Bounds::DEFAULT));
                                started.elapsed()
                            })
                            .join()
                            .expect("the search")
                        })
                    })
                    .sum()
            })
        },
    );
}

criterion_group!(benches, decision, making_way, group_search);
criterion_main!(benches);
