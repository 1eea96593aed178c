//! Where a neighbour goes next, guessed from what it did last (docs/coordination.md §4, paper
//! §IV-A): the same displacement again. The coordinator avoids predicted cells like obstacles when
//! it plans its next step, so a UAV does not step in front of one flying toward it.
//!
//! # Rule
//! Each observation round gives, per visible neighbour, the cell containing its position.
//! For each neighbour the tracker keeps the last cell and, when that cell changed by one
//! face step, the displacement d of that change. Then:
//! - the prediction is `last cell + d`;
//! - it is replaced at the neighbour's next change of cell: entering the predicted cell
//!   (the prediction realised) gives the next one along d, any other unit step gives a new
//!   direction, and a jump of more than one face step (a gap in observation, or a corner
//!   crossed between two rounds) gives none, since its direction is unknown;
//! - it expires when the neighbour has stayed in its cell for longer than `hold_time` since
//!   the change: a UAV that stays put is waiting or has arrived, and its old direction says
//!   nothing about its next step;
//! - it is offered only for neighbours seen in the latest round;
//! - a neighbour not seen for longer than `forget_time` is forgotten altogether, so one
//!   that comes back into range starts without a direction.
//!
//! Time is the simulated time of the observation round; nothing here reads a clock.

use std::collections::BTreeMap;

use swarm_common::grid::Cell;
use swarm_common::intent::UavId;

/// Per-neighbour memory of cells and displacements, ordered by id.
#[derive(Debug, Clone, PartialEq)]
pub struct NeighbourTracker {
    hold_time: f64,
    forget_time: f64,
    latest_round: Option<f64>,
    tracks: BTreeMap<UavId, Track>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Track {
    cell: Cell,
    /// Time of the observation at which `cell` was first seen.
    since: f64,
    last_seen: f64,
    /// The face step that led into `cell`, while it still counts as a prediction.
    displacement: Option<[i32; 3]>,
}

impl NeighbourTracker {
    /// `hold_time` [s]: how long after a neighbour's change of cell its prediction stands
    /// (a little over the time one move takes, so that a UAV flying a straight line keeps
    /// a prediction ahead of it). `forget_time` [s]: how long a neighbour out of sight is
    /// remembered.
    pub fn new(hold_time: f64, forget_time: f64) -> Self {
        Self { hold_time, forget_time, latest_round: None, tracks: BTreeMap::new() }
    }

    /// Feeds one observation round at simulated time `time`: every neighbour seen, with the
    /// cell containing its position.
    pub fn observe(&mut self, time: f64, seen: &[(UavId, Cell)]) {
        for &(id, cell) in seen {
            let fresh = Track { cell, since: time, last_seen: time, displacement: None };
            let track = self.tracks.entry(id).or_insert(fresh);
            if track.cell != cell {
                let d = cell.delta(track.cell);
                let unit_step = d.iter().map(|v| v.unsigned_abs()).sum::<u32>() == 1;
                *track = Track { displacement: unit_step.then_some(d), ..fresh };
            } else if time - track.since > self.hold_time {
                track.displacement = None;
            }
            track.last_seen = time;
        }
        let forget_time = self.forget_time;
        self.tracks.retain(|_, t| time - t.last_seen <= forget_time);
        self.latest_round = Some(time);
    }

    /// The predicted next cell of neighbour `id`, if it was seen in the latest round and its
    /// last observed change of cell was a recent face step.
    pub fn predicted_next(&self, id: UavId) -> Option<Cell> {
        let t = self.tracks.get(&id)?;
        (Some(t.last_seen) == self.latest_round).then_some(())?;
        t.displacement.map(|d| t.cell.offset(d))
    }

    /// Every current prediction, by increasing id.
    pub fn predictions(&self) -> impl Iterator<Item = (UavId, Cell)> + '_ {
        self.tracks.keys().filter_map(|&id| self.predicted_next(id).map(|c| (id, c)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HOLD: f64 = 2.0;
    const FORGET: f64 = 5.0;

    fn c(i: i32, j: i32, k: i32) -> Cell {
        Cell::new(i, j, k)
    }

    #[test]
    fn a_move_predicts_the_same_displacement_again() {
        let mut t = NeighbourTracker::new(HOLD, FORGET);
        t.observe(0.0, &[(3, c(5, 5, 5))]);
        assert_eq!(t.predicted_next(3), None, "first sighting: no direction yet");
        t.observe(0.5, &[(3, c(4, 5, 5))]);
        assert_eq!(t.predicted_next(3), Some(c(3, 5, 5)));
        // Realised: the prediction moves on along the same line.
        t.observe(1.0, &[(3, c(3, 5, 5))]);
        assert_eq!(t.predicted_next(3), Some(c(2, 5, 5)));
        // A turn gives the new direction.
        t.observe(1.5, &[(3, c(3, 5, 6))]);
        assert_eq!(t.predicted_next(3), Some(c(3, 5, 7)));
        assert_eq!(t.predictions().collect::<Vec<_>>(), vec![(3, c(3, 5, 7))]);
    }

    #[test]
    fn staying_put_longer_than_hold_time_drops_the_prediction() {
        let mut t = NeighbourTracker::new(HOLD, FORGET);
        t.observe(0.0, &[(1, c(0, 0, 0))]);
        t.observe(1.0, &[(1, c(1, 0, 0))]);
        t.observe(3.0, &[(1, c(1, 0, 0))]);
        assert_eq!(t.predicted_next(1), Some(c(2, 0, 0)), "exactly hold_time: still standing");
        t.observe(3.1, &[(1, c(1, 0, 0))]);
        assert_eq!(t.predicted_next(1), None);
        // It does not come back by itself while the neighbour still stays.
        t.observe(3.2, &[(1, c(1, 0, 0))]);
        assert_eq!(t.predicted_next(1), None);
    }

    #[test]
    fn jumps_of_more_than_one_step_give_no_direction() {
        let mut t = NeighbourTracker::new(HOLD, FORGET);
        t.observe(0.0, &[(2, c(0, 0, 0))]);
        t.observe(0.1, &[(2, c(1, 1, 0))]);
        assert_eq!(t.predicted_next(2), None);
        t.observe(0.2, &[(2, c(1, 2, 0))]);
        assert_eq!(t.predicted_next(2), Some(c(1, 3, 0)));
    }

    #[test]
    fn neighbours_out_of_sight_give_no_prediction_and_are_forgotten() {
        let mut t = NeighbourTracker::new(HOLD, FORGET);
        t.observe(0.0, &[(1, c(0, 0, 0)), (2, c(5, 0, 0))]);
        t.observe(0.5, &[(1, c(1, 0, 0)), (2, c(4, 0, 0))]);
        t.observe(1.0, &[(2, c(4, 0, 0))]);
        assert_eq!(t.predicted_next(1), None, "1 was not seen this round");
        assert_eq!(t.predicted_next(2), Some(c(3, 0, 0)));
        // Back within forget_time: remembered, and its next step gives a direction again.
        t.observe(4.0, &[(1, c(2, 0, 0)), (2, c(4, 0, 0))]);
        assert_eq!(t.predicted_next(1), Some(c(3, 0, 0)));
        // Out of sight for longer than forget_time: it starts over.
        t.observe(9.5, &[(2, c(4, 0, 0))]);
        t.observe(9.6, &[(1, c(3, 0, 0)), (2, c(4, 0, 0))]);
        assert_eq!(t.predicted_next(1), None);
        assert_eq!(t.predictions().count(), 0);
    }
}
