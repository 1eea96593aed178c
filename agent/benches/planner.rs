//! A* timings (docs/coordination.md §3): the paper's 12 × 12 × 12 room corner to corner, and a
//! large 128 × 128 × 32 room with 20 % random obstacles (seeded) between random connected free
//! pairs. Targets: ≤ 50 µs and ≤ 2 ms median.

use std::collections::VecDeque;
use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use swarm_agent::astar::Planner;
use swarm_common::grid::{Cell, Occupancy, Room};

/// A tiny seeded generator (the agent crate has no `rand` dependency).
struct SplitMix(u64);

impl SplitMix {
    fn below(&mut self, n: u64) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        (z ^ (z >> 31)) % n
    }
}

fn small_room(c: &mut Criterion) {
    let room = Room { size: [12, 12, 12], cell: 1.0 };
    let (start, goal) = (Cell::new(0, 0, 0), Cell::new(11, 11, 11));
    let mut planner = Planner::new(room);
    c.bench_function("astar 12^3 empty, corner to corner", |b| {
        b.iter(|| planner.plan(black_box(start), black_box(goal), |_| false).unwrap())
    });
    // The first obstacle of scenarios/paper.toml: a wall of cells [3, 5) × [2, 10) × [0, 9).
    let mut wall = Occupancy::empty(room);
    room.cells()
        .filter(|c| (3..5).contains(&c.0[0]) && (2..10).contains(&c.0[1]) && c.0[2] < 9)
        .for_each(|c| wall.block(c));
    c.bench_function("astar 12^3 with the example wall, corner to corner", |b| {
        b.iter(|| planner.plan(black_box(start), black_box(goal), |c| wall.is_blocked(c)).unwrap())
    });
}

/// Free cells reachable from `from` (so that every drawn pair has a path).
fn component(occ: &Occupancy, from: Cell) -> Vec<Cell> {
    let room = *occ.room();
    let mut seen = vec![false; room.cell_count()];
    seen[room.index(from).unwrap()] = true;
    let mut queue = VecDeque::from([from]);
    let mut cells = Vec::new();
    while let Some(c) = queue.pop_front() {
        cells.push(c);
        for n in c.neighbours6() {
            if occ.is_free(n) && !std::mem::replace(&mut seen[room.index(n).unwrap()], true) {
                queue.push_back(n);
            }
        }
    }
    cells
}

fn large_room(c: &mut Criterion) {
    let room = Room { size: [128, 128, 32], cell: 1.0 };
    let mut rng = SplitMix(7);
    let mut occ = Occupancy::empty(room);
    for cell in room.cells() {
        if rng.below(5) == 0 {
            occ.block(cell);
        }
    }
    let free: Vec<Cell> = room.cells().filter(|&c| occ.is_free(c)).collect();
    let reachable = component(&occ, free[rng.below(free.len() as u64) as usize]);
    eprintln!(
        "128x128x32: {} obstacles, {} of {} free cells in the drawn component",
        room.cell_count() - free.len(),
        reachable.len(),
        free.len()
    );
    let pairs: Vec<(Cell, Cell)> = (0..64)
        .map(|_| {
            let mut draw = || reachable[rng.below(reachable.len() as u64) as usize];
            (draw(), draw())
        })
        .collect();
    let mut planner = Planner::new(room);
    let blocked = |c: Cell| occ.is_blocked(c);

    // Per-query times, for the median over pairs (criterion's samples average over pairs).
    let mut times: Vec<(f64, usize, u32)> = pairs
        .iter()
        .map(|&(s, g)| {
            let t = Instant::now();
            let path = planner.plan(s, g, blocked).unwrap();
            (t.elapsed().as_secs_f64() * 1e6, path.len() - 1, s.manhattan(g))
        })
        .collect();
    times.sort_by(|a, b| a.0.total_cmp(&b.0));
    let q = |f: f64| times[((times.len() - 1) as f64 * f).round() as usize];
    eprintln!(
        "128x128x32 per query [µs, path length, manhattan]: min {:?} median {:?} p90 {:?} max {:?}",
        q(0.0),
        q(0.5),
        q(0.9),
        q(1.0)
    );

    let mut next = 0;
    c.bench_function("astar 128x128x32 20% obstacles, random connected pairs", |b| {
        b.iter(|| {
            let (s, g) = pairs[next % pairs.len()];
            next += 1;
            planner.plan(black_box(s), black_box(g), blocked).unwrap()
        })
    });
}

criterion_group!(benches, small_room, large_room);
criterion_main!(benches);
