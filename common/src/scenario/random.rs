//! The seeded draw behind `[random] uavs = N`: a partial Fisher–Yates shuffle of the free
//! cells, as the procedure in the [module docs](super) states it (it is part of the file format).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::grid::{Cell, Occupancy};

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
