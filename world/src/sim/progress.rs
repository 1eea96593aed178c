//! Whether the swarm is still getting anywhere (docs/coordination.md §8), for every policy:
//! progress is a UAV coming closer to its goal than it has ever been (steps over the true map,
//! so arriving for the first time counts), more UAVs on their goals at once than ever before,
//! or a UAV being sent an obstacle cell it had not been sent before (it is still exploring, and
//! may be right to turn back). All three only grow and are bounded, so a run that never
//! succeeds stops making progress after a while. Between two progresses the tracker remembers each joint
//! configuration (every UAV's occupied cell) it has seen: one that comes back again and again
//! is a livelock, and the UAVs that moved between its sightings are the ones cycling.

use std::collections::HashMap;

use swarm_common::graph::DistanceField;
use swarm_common::grid::{Cell, Occupancy};
use swarm_common::intent::UavId;

/// Sightings of one joint configuration, without progress in between, that make a livelock.
pub const LIVELOCK_SIGHTINGS: u32 = 3;

#[derive(Debug, Clone)]
struct Sighting {
    count: u32,
    /// Each UAV's moves at the first sighting.
    moves: Vec<u64>,
}

#[derive(Debug, Clone)]
pub(super) struct Progress {
    fields: Vec<DistanceField>,
    best: Vec<u32>,
    best_on_goal: usize,
    last_progress_time: f64,
    moves: Vec<u64>,
    seen: HashMap<Vec<Cell>, Sighting>,
    /// The UAVs cycling through the configuration seen most often, and how often.
    most_repeated: Option<(u32, Vec<UavId>)>,
}

impl Progress {
    /// With `parallel`, the distance fields are computed on the threads of the rayon pool the
    /// caller runs in.
    pub(super) fn new(obstacles: &Occupancy, starts_and_goals: &[(Cell, Cell)], parallel: bool) -> Self {
        use rayon::prelude::*;
        let room = *obstacles.room();
        let field = |&(_, g): &(Cell, Cell)| DistanceField::new(room, g, |c| obstacles.is_free(c));
        let fields: Vec<DistanceField> = if parallel {
            starts_and_goals.par_iter().map(field).collect()
        } else {
            starts_and_goals.iter().map(field).collect()
        };
        let best = starts_and_goals.iter().zip(&fields).map(|(&(s, _), f)| f.steps(s)).collect();
        Self {
            fields,
            best,
            best_on_goal: 0,
            last_progress_time: 0.0,
            moves: vec![0; starts_and_goals.len()],
            seen: HashMap::new(),
            most_repeated: None,
        }
    }

    /// Takes the occupied cells after the UAVs in `entered` settled in new cells, with the
    /// number of UAVs on their goals now.
    pub(super) fn observe(&mut self, time: f64, occupied: &[Cell], entered: &[usize], on_goal: usize) {
        let mut progress = on_goal > self.best_on_goal;
        self.best_on_goal = self.best_on_goal.max(on_goal);
        for &i in entered {
            self.moves[i] += 1;
            let d = self.fields[i].steps(occupied[i]);
            if d < self.best[i] {
                self.best[i] = d;
                progress = true;
            }
        }
        if progress {
            self.last_progress_time = time;
            self.seen.clear();
            self.most_repeated = None;
            return;
        }
        if entered.is_empty() {
            return;
        }
        let moves = &self.moves;
        let sighting =
            self.seen.entry(occupied.to_vec()).or_insert_with(|| Sighting { count: 0, moves: moves.clone() });
        sighting.count += 1;
        if sighting.count >= 2 && self.most_repeated.as_ref().is_none_or(|(n, _)| sighting.count > *n) {
            let cycling =
                (0..moves.len()).filter(|&i| moves[i] > sighting.moves[i]).map(|i| i as UavId).collect::<Vec<_>>();
            self.most_repeated = Some((sighting.count, cycling));
        }
    }

    /// Some UAV was sent an obstacle cell it had not been sent before.
    pub(super) fn learned(&mut self, time: f64) {
        self.last_progress_time = time;
        self.seen.clear();
        self.most_repeated = None;
    }

    pub(super) fn last_progress_time(&self) -> f64 {
        self.last_progress_time
    }

    /// The UAVs cycling through a configuration seen at least `sightings` times since the
    /// last progress.
    pub(super) fn cycling(&self, sightings: u32) -> Option<&[UavId]> {
        self.most_repeated.as_ref().filter(|(n, _)| *n >= sightings).map(|(_, who)| who.as_slice())
    }
}

#[cfg(test)]
mod tests {
    use swarm_common::grid::Room;

    use super::*;

    fn c(i: i32, j: i32, k: i32) -> Cell {
        Cell::new(i, j, k)
    }

    #[test]
    fn moving_closer_is_progress_and_going_back_and_forth_is_a_livelock() {
        let room = Room { size: [6, 3, 1], cell: 1.0 };
        let map = Occupancy::empty(room);
        // UAV 0 heads for [5,0,0]; UAV 1 sits on its goal.
        let mut p = Progress::new(&map, &[(c(0, 0, 0), c(5, 0, 0)), (c(0, 2, 0), c(0, 2, 0))], false);
        p.observe(1.0, &[c(1, 0, 0), c(0, 2, 0)], &[0], 1);
        assert_eq!(p.last_progress_time(), 1.0);
        // Back and forth between [1,0,0] and [1,1,0]: never closer than 4 steps.
        let mut t = 2.0;
        for _ in 0..2 {
            p.observe(t, &[c(1, 1, 0), c(0, 2, 0)], &[0], 1);
            p.observe(t + 1.0, &[c(1, 0, 0), c(0, 2, 0)], &[0], 1);
            t += 2.0;
        }
        assert_eq!(p.last_progress_time(), 1.0);
        assert_eq!(p.cycling(2), Some(&[0][..]));
        assert_eq!(p.cycling(LIVELOCK_SIGHTINGS), None, "each configuration seen twice so far");
        p.observe(t, &[c(1, 1, 0), c(0, 2, 0)], &[0], 1);
        assert_eq!(p.cycling(LIVELOCK_SIGHTINGS), Some(&[0][..]));
        // A step closer than ever clears the memory.
        p.observe(t + 1.0, &[c(2, 0, 0), c(0, 2, 0)], &[0], 1);
        assert_eq!(p.last_progress_time(), t + 1.0);
        assert_eq!(p.cycling(2), None);
    }

    #[test]
    fn more_uavs_on_their_goals_at_once_is_progress_a_return_to_as_many_is_not() {
        let room = Room { size: [4, 1, 1], cell: 1.0 };
        let map = Occupancy::empty(room);
        let mut p = Progress::new(&map, &[(c(0, 0, 0), c(1, 0, 0)), (c(3, 0, 0), c(2, 0, 0))], false);
        p.observe(1.0, &[c(1, 0, 0), c(3, 0, 0)], &[0], 1);
        p.observe(2.0, &[c(1, 0, 0), c(2, 0, 0)], &[1], 2);
        assert_eq!(p.last_progress_time(), 2.0);
        // UAV 0 pushed off and back: as many on their goals as before, nobody closer.
        p.observe(3.0, &[c(0, 0, 0), c(2, 0, 0)], &[0], 1);
        p.observe(4.0, &[c(1, 0, 0), c(2, 0, 0)], &[0], 2);
        assert_eq!(p.last_progress_time(), 2.0);
    }

    #[test]
    fn a_uav_back_on_its_goal_beside_one_that_arrived_meanwhile_is_progress_by_the_count_alone() {
        let room = Room { size: [4, 1, 1], cell: 1.0 };
        let map = Occupancy::empty(room);
        let mut p = Progress::new(&map, &[(c(0, 0, 0), c(1, 0, 0)), (c(3, 0, 0), c(2, 0, 0))], false);
        p.observe(1.0, &[c(1, 0, 0), c(3, 0, 0)], &[0], 1);
        // UAV 0 pushed off its goal; UAV 1 arrives: one on its goal, as before, but UAV 1 is
        // closer than ever.
        p.observe(2.0, &[c(0, 0, 0), c(3, 0, 0)], &[0], 0);
        p.observe(3.0, &[c(0, 0, 0), c(2, 0, 0)], &[1], 1);
        assert_eq!(p.last_progress_time(), 3.0);
        for t in [4.0, 6.0] {
            p.observe(t, &[c(0, 0, 0), c(3, 0, 0)], &[1], 0);
            p.observe(t + 1.0, &[c(0, 0, 0), c(2, 0, 0)], &[1], 1);
        }
        assert_eq!((p.last_progress_time(), p.cycling(2)), (3.0, Some(&[1][..])), "UAV 1 off and back");
        // UAV 0 back: nobody closer than ever, but two on their goals at once for the first time.
        p.observe(8.0, &[c(1, 0, 0), c(2, 0, 0)], &[0], 2);
        assert_eq!(p.last_progress_time(), 8.0);
        assert_eq!(p.cycling(2), None, "progress clears the configurations seen");
    }

    #[test]
    fn a_newly_sensed_obstacle_is_progress_and_clears_the_configurations_seen() {
        let room = Room { size: [6, 3, 1], cell: 1.0 };
        let map = Occupancy::empty(room);
        let mut p = Progress::new(&map, &[(c(0, 0, 0), c(5, 0, 0))], false);
        p.observe(1.0, &[c(1, 0, 0)], &[0], 0);
        for t in [2.0, 4.0] {
            p.observe(t, &[c(1, 1, 0)], &[0], 0);
            p.observe(t + 1.0, &[c(1, 0, 0)], &[0], 0);
        }
        assert_eq!((p.last_progress_time(), p.cycling(2)), (1.0, Some(&[0][..])));
        p.learned(6.0);
        assert_eq!((p.last_progress_time(), p.cycling(2)), (6.0, None));
        // Counting starts again: the configuration is new once more.
        p.observe(7.0, &[c(1, 1, 0)], &[0], 0);
        assert_eq!(p.cycling(2), None);
    }

    #[test]
    fn the_first_configuration_to_reach_the_most_sightings_names_who_cycles() {
        let room = Room { size: [6, 3, 1], cell: 1.0 };
        let map = Occupancy::empty(room);
        let mut p = Progress::new(&map, &[(c(0, 0, 0), c(5, 0, 0)), (c(0, 2, 0), c(5, 2, 0))], false);
        p.observe(1.0, &[c(1, 0, 0), c(0, 2, 0)], &[0], 0);
        p.observe(1.5, &[c(1, 0, 0), c(1, 2, 0)], &[1], 0);
        // UAV 0 back and forth: [1,1,0] seen twice.
        p.observe(2.0, &[c(1, 1, 0), c(1, 2, 0)], &[0], 0);
        p.observe(3.0, &[c(1, 0, 0), c(1, 2, 0)], &[0], 0);
        p.observe(4.0, &[c(1, 1, 0), c(1, 2, 0)], &[0], 0);
        assert_eq!(p.cycling(2), Some(&[0][..]));
        // Then UAV 1 alone, [0,2,0] seen once, then twice: no more sightings than UAV 0's.
        p.observe(5.0, &[c(1, 1, 0), c(0, 2, 0)], &[1], 0);
        assert_eq!(p.cycling(2), Some(&[0][..]), "a configuration seen once names nobody");
        p.observe(6.0, &[c(1, 1, 0), c(0, 1, 0)], &[1], 0);
        p.observe(7.0, &[c(1, 1, 0), c(0, 2, 0)], &[1], 0);
        assert_eq!(p.last_progress_time(), 1.5);
        assert_eq!(p.cycling(2), Some(&[0][..]), "as many sightings as the first does not replace it");
        assert_eq!(p.cycling(LIVELOCK_SIGHTINGS), None);
    }
}
