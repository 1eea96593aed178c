//! The seeded draws behind `[random]`: `uavs = N`, a partial Fisher–Yates shuffle of the free
//! cells, and `obstacles = d`, a partial shuffle of all cells, as the procedures in the
//! [module docs](super) state them (they are part of the file format).

use std::collections::VecDeque;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::grid::{Cell, Occupancy, Room};

/// The ChaCha stream of the obstacle draw; the UAVs' draw uses stream 0 of the same seed, so
/// the two are independent.
pub const OBSTACLE_STREAM: u64 = 1;

/// `occupancy` with round(density × cells) cells of its room drawn as obstacles from `seed`
/// (the first k steps of a Fisher–Yates shuffle of the cell indices, on [`OBSTACLE_STREAM`]),
/// and every free cell outside the largest 6-connected free region blocked too.
pub fn add_random_obstacles(occupancy: &mut Occupancy, density: f64, seed: u64) {
    let room = *occupancy.room();
    let n = room.cell_count();
    let k = ((density * n as f64).round() as usize).min(n);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(OBSTACLE_STREAM);
    let mut cells: Vec<u32> = (0..n as u32).collect();
    for i in 0..k {
        let j = rng.gen_range(i as u64..n as u64) as usize;
        cells.swap(i, j);
    }
    cells[..k].iter().for_each(|&i| occupancy.block(room.cell_at_index(i as usize)));
    keep_largest_free_region(occupancy);
}

/// A room of `size` 1 m cells with obstacles drawn as [`add_random_obstacles`] draws them.
pub fn random_obstacles(size: [u32; 3], density: f64, seed: u64) -> Occupancy {
    let mut occupancy = Occupancy::empty(Room { size, cell: 1.0 });
    add_random_obstacles(&mut occupancy, density, seed);
    occupancy
}

/// Blocks every free cell outside the largest 6-connected free region (ties: the one holding
/// the lowest cell index).
pub fn keep_largest_free_region(occupancy: &mut Occupancy) {
    let room = *occupancy.room();
    const NONE: u32 = u32::MAX;
    let mut region = vec![NONE; room.cell_count()];
    let mut sizes: Vec<usize> = Vec::new();
    let mut queue = VecDeque::new();
    for first in 0..room.cell_count() {
        if region[first] != NONE || occupancy.is_blocked(room.cell_at_index(first)) {
            continue;
        }
        let label = sizes.len() as u32;
        region[first] = label;
        queue.push_back(first);
        let mut size = 0;
        while let Some(i) = queue.pop_front() {
            size += 1;
            for c in room.cell_at_index(i).neighbours6() {
                if let Some(j) = room.index(c) {
                    if region[j] == NONE && occupancy.is_free(c) {
                        region[j] = label;
                        queue.push_back(j);
                    }
                }
            }
        }
        sizes.push(size);
    }
    // The first region of the largest size: `max_by_key` would pick the last.
    let Some(largest) = sizes.iter().copied().max() else { return };
    let keep = sizes.iter().position(|&s| s == largest).expect("the maximum is in the list") as u32;
    for (i, &r) in region.iter().enumerate() {
        if r != NONE && r != keep {
            occupancy.block(room.cell_at_index(i));
        }
    }
}

/// `count` (start, goal) pairs; the caller has checked that 2·count ≤ the number of free cells.
pub(super) fn draw_starts_and_goals(obstacles: &Occupancy, count: usize, seed: u64) -> Vec<(Cell, Cell)> {
    let room = obstacles.room();
    // Linear indices, 4 bytes a cell: the largest room allowed (2²⁴ cells) fits in u32.
    let mut free: Vec<u32> =
        (0..room.cell_count()).filter(|&i| obstacles.is_free(room.cell_at_index(i))).map(|i| i as u32).collect();
    assert!(2 * count <= free.len(), "{count} UAVs need {} free cells, only {} exist", 2 * count, free.len());
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for i in 0..2 * count {
        let j = rng.gen_range(i as u64..free.len() as u64) as usize;
        free.swap(i, j);
    }
    let cell = |k: usize| room.cell_at_index(free[k] as usize);
    (0..count).map(|i| (cell(i), cell(count + i))).collect()
}

#[cfg(test)]
mod tests {
    use std::collections::HashSet;

    use proptest::prelude::*;

    use super::*;
    use crate::grid::Room;

    fn occupancy(size: [u32; 3], blocked: &[Cell]) -> Occupancy {
        let mut o = Occupancy::empty(Room { size, cell: 1.0 });
        blocked.iter().for_each(|&c| o.block(c));
        o
    }

    proptest! {
        #[test]
        fn all_cells_are_free_and_distinct(
            seed in any::<u64>(),
            n in 1usize..6,
            blocked in prop::collection::vec((0i32..4, 0i32..3, 0i32..2), 0..12),
        ) {
            let blocked: Vec<Cell> = blocked.into_iter().map(|(i, j, k)| Cell::new(i, j, k)).collect();
            let o = occupancy([4, 3, 2], &blocked);
            prop_assume!(2 * n <= o.free_count());
            let pairs = draw_starts_and_goals(&o, n, seed);
            prop_assert_eq!(pairs.len(), n);
            let cells: HashSet<Cell> = pairs.iter().flat_map(|&(s, g)| [s, g]).collect();
            prop_assert_eq!(cells.len(), 2 * n);
            prop_assert!(cells.iter().all(|&c| o.is_free(c)));
        }
    }

    #[test]
    fn every_free_cell_is_equally_likely() {
        // 10 free cells (one of 11 blocked); over 20 000 seeds each cell should be UAV 0's start
        // and UAV 1's goal about 2 000 times.
        let o = occupancy([11, 1, 1], &[Cell::new(4, 0, 0)]);
        let seeds = 20_000u64;
        let mut starts = [0u32; 11];
        let mut goals = [0u32; 11];
        for seed in 0..seeds {
            let pairs = draw_starts_and_goals(&o, 2, seed);
            starts[pairs[0].0 .0[0] as usize] += 1;
            goals[pairs[1].1 .0[0] as usize] += 1;
        }
        assert_eq!((starts[4], goals[4]), (0, 0), "the obstacle is never drawn");
        let expected = seeds as f64 / 10.0;
        let chi2 = |counts: &[u32; 11]| {
            counts
                .iter()
                .enumerate()
                .filter(|&(i, _)| i != 4)
                .map(|(_, &c)| (c as f64 - expected).powi(2) / expected)
                .sum::<f64>()
        };
        let (chi_start, chi_goal) = (chi2(&starts), chi2(&goals));
        eprintln!("starts {starts:?} χ² = {chi_start:.2}; goals {goals:?} χ² = {chi_goal:.2} (9 dof, 0.1% point 27.9)");
        assert!(chi_start < 27.9 && chi_goal < 27.9);
    }

    #[test]
    fn the_draw_is_pinned_for_a_given_seed() {
        // Guards the file format: a change here changes every `[random]` scenario.
        let o = occupancy([12, 12, 12], &[]);
        let pairs = draw_starts_and_goals(&o, 2, 7);
        eprintln!("{pairs:?}");
        assert_eq!(pairs, vec![(Cell::new(8, 10, 1), Cell::new(5, 5, 8)), (Cell::new(3, 0, 2), Cell::new(8, 8, 8))]);
    }
}
