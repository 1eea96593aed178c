//! Whether each UAV's collision sphere stays inside the cells it holds (`summary.json`
//! `containment`, `events.csv` `excursion`; docs/files.md §3, §5). Checked at every physics
//! step from true state and relayed intents only (the held cells of each UAV's latest intent,
//! its start cell before the first), so that it judges the agents' reasoning rather than
//! repeating it, in every mode of motion.
//!
//! The geometry is exact: a sphere lies inside a union of closed cubes when no cube outside the
//! union comes nearer its centre than its radius. As the radius is below half a cell, the
//! sphere's bounding box meets at most 2×2×2 cells, the only ones to look at.

use nalgebra::Vector3;
use rayon::prelude::*;
use swarm_common::grid::{Cell, Room};
use swarm_common::intent::{Intent, UavId};
use swarm_common::summary::{Containment, EventKind};

use super::books::{cell_text, event, UavBook};
use super::WorldSim;

/// How far a sphere of radius `r` centred at `p` reaches into a cell that is not one of
/// `held` [m], 0 when it lies inside their union. Cells outside `room` are never held.
pub fn excursion(p: &Vector3<f64>, r: f64, held: &[Cell], room: &Room) -> f64 {
    deepest_unheld(p, r, held, room).map_or(0.0, |(_, depth)| depth)
}

/// The cell not in `held` that the sphere reaches deepest into, and how deep: r minus the
/// distance from `p` to that cell's box [m]; `None` when the sphere lies inside `held`.
pub fn deepest_unheld(p: &Vector3<f64>, r: f64, held: &[Cell], room: &Room) -> Option<(Cell, f64)> {
    let first = |x: f64| ((x - r) / room.cell).floor() as i32;
    let last = |x: f64| ((x + r) / room.cell).floor() as i32;
    let mut deepest: Option<(Cell, f64)> = None;
    for i in first(p.x)..=last(p.x) {
        for j in first(p.y)..=last(p.y) {
            for k in first(p.z)..=last(p.z) {
                let c = Cell::new(i, j, k);
                if room.contains(c) && held.contains(&c) {
                    continue;
                }
                let depth = r - distance_to_cell(p, c, room.cell);
                if depth > 0.0 && deepest.is_none_or(|(_, d)| depth > d) {
                    deepest = Some((c, depth));
                }
            }
        }
    }
    deepest
}

/// Distance from `p` to the closed box of cell `c` (edge `edge`), 0 inside it [m].
fn distance_to_cell(p: &Vector3<f64>, c: Cell, edge: f64) -> f64 {
    let outside = |a: usize| {
        let low = f64::from(c.0[a]) * edge;
        (low - p[a]).max(p[a] - (low + edge)).max(0.0)
    };
    Vector3::new(outside(0), outside(1), outside(2)).norm()
}

/// One stretch of time during which a UAV's sphere was outside its held cells.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Episode {
    /// The physics step at which it left them [s].
    pub(super) since: f64,
    /// The furthest it reached beyond them [m], into `into`, while holding `held`.
    pub(super) depth: f64,
    pub(super) into: Cell,
    pub(super) held: Vec<Cell>,
}

impl Episode {
    /// `events.csv`'s detail: when it began and how far it reached, into which cell, holding what.
    fn detail(&self) -> String {
        let held: Vec<String> = self.held.iter().map(|&c| cell_text(c)).collect();
        format!(
            "from {:.4} s, at most {:.3} mm into {} while holding {}",
            self.since,
            self.depth * 1e3,
            cell_text(self.into),
            held.join(" ")
        )
    }
}

/// One UAV's containment: the cells it holds this tick and the episode it is in, if any.
#[derive(Debug, Clone, Default)]
pub(super) struct Tracker {
    held: Vec<Cell>,
    open: Option<Episode>,
}

/// What one UAV's steps of one tick showed.
#[derive(Debug, Default)]
struct TickOutcome {
    /// Episodes that began.
    began: u64,
    /// The deepest excursion of the tick [m].
    deepest: f64,
    /// Episodes that ended (the sphere back inside), in order.
    ended: Vec<Episode>,
}

impl Tracker {
    /// The cells of `intent`, or `start` before the UAV's first intent.
    fn hold(&mut self, intent: Option<&Intent>, start: Cell) {
        self.held.clear();
        match intent {
            Some(intent) => self.held.extend(intent.held_cells()),
            None => self.held.push(start),
        }
    }

    /// The sphere at `p` at time `t`: opens, deepens or closes the episode.
    fn observe(&mut self, t: f64, p: &Vector3<f64>, r: f64, room: &Room, out: &mut TickOutcome) {
        match (deepest_unheld(p, r, &self.held, room), &mut self.open) {
            (Some((into, depth)), Some(open)) => {
                if depth > open.depth {
                    *open = Episode { depth, into, held: self.held.clone(), ..*open };
                }
                out.deepest = out.deepest.max(depth);
            }
            (Some((into, depth)), None) => {
                self.open = Some(Episode { since: t, depth, into, held: self.held.clone() });
                out.began += 1;
                out.deepest = out.deepest.max(depth);
            }
            (None, Some(_)) => out.ended.extend(self.open.take()),
            (None, None) => {}
        }
    }
}

impl WorldSim {
    /// The containment of every UAV over the tick that started at `time` (`steps[s]`: every
    /// UAV's position after physics sub-step s), against the cells it held over that tick.
    /// An episode that ended is noted at the current tick. Called once the tick is integrated,
    /// before the failsafes' intents are renewed.
    pub(super) fn check_containment(&mut self, time: f64, steps: &[Vec<Vector3<f64>>]) {
        let (room, r, dt) = (self.room, self.radius, self.sim.dt);
        let track = |(i, book): (usize, &mut UavBook)| {
            let mut out = TickOutcome::default();
            book.containment.hold(book.intent.as_ref().map(|(intent, _)| intent), book.start);
            for (s, positions) in steps.iter().enumerate() {
                book.containment.observe(time + (s + 1) as f64 * dt, &positions[i], r, &room, &mut out);
            }
            out
        };
        let outcomes: Vec<TickOutcome> = if self.parallel {
            self.books.par_iter_mut().enumerate().map(track).collect()
        } else {
            self.books.iter_mut().enumerate().map(track).collect()
        };
        let noted = self.time();
        for (i, out) in outcomes.into_iter().enumerate() {
            self.containment.violations += out.began;
            self.containment.max_excursion_m = self.containment.max_excursion_m.max(out.deepest);
            for episode in out.ended {
                self.events.push(event(noted, i as UavId, EventKind::Excursion, episode.detail()));
            }
        }
    }

    /// The run has ended: the episodes still open are noted now.
    pub(super) fn close_excursions(&mut self) {
        let time = self.time();
        for (i, book) in self.books.iter_mut().enumerate() {
            if let Some(episode) = book.containment.open.take() {
                let detail = format!("{}; still outside at the end", episode.detail());
                self.events.push(event(time, i as UavId, EventKind::Excursion, detail));
            }
        }
    }

    /// `summary.json` `containment`.
    pub fn containment(&self) -> Containment {
        self.containment
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::fixture::{fly_to, holding, scenario};
    use swarm_common::controller::Controller;

    const ROOM: Room = Room { size: [4, 4, 4], cell: 1.0 };
    /// A radius and offsets that are exact in binary, so that touching is exactly touching.
    const R: f64 = 0.375;

    #[test]
    fn a_sphere_at_a_cell_centre_is_inside_that_cell() {
        let c = Cell::new(1, 2, 1);
        assert_eq!(excursion(&ROOM.centre(c), R, &[c], &ROOM), 0.0);
        assert_eq!(deepest_unheld(&ROOM.centre(c), R, &[c], &ROOM), None);
        // Not holding the cell it is in: it is a whole radius into it.
        assert_eq!(deepest_unheld(&ROOM.centre(c), R, &[Cell::new(0, 0, 0)], &ROOM), Some((c, R)));
    }

    #[test]
    fn across_a_face_into_an_unheld_cell_by_a_known_amount() {
        let c = Cell::new(1, 1, 1);
        // Centre 0.4375 m from the cell's centre along +x: 0.0625 m from the face, the sphere
        // 0.375 − 0.0625 = 0.3125 m into the cell beyond.
        let p = ROOM.centre(c) + Vector3::new(0.4375, 0.0, 0.0);
        let (into, depth) = deepest_unheld(&p, R, &[c], &ROOM).unwrap();
        assert_eq!(into, Cell::new(2, 1, 1));
        assert_eq!(depth, 0.3125);
        // Just touching the face is inside.
        let touching = ROOM.centre(c) + Vector3::new(0.5 - R, 0.0, 0.0);
        assert_eq!(excursion(&touching, R, &[c], &ROOM), 0.0);
        // Across the face into a held neighbour: inside.
        assert_eq!(excursion(&p, R, &[c, Cell::new(2, 1, 1)], &ROOM), 0.0);
    }

    #[test]
    fn an_l_of_three_cells_leaves_its_inner_corner_open() {
        // (1,1,1), (2,1,1), (1,2,1) held; (2,2,1) is the missing fourth of the square.
        let held = [Cell::new(1, 1, 1), Cell::new(2, 1, 1), Cell::new(1, 2, 1)];
        // 0.2 m from the inner corner's edge along x and y: 0.2·√2 ≈ 0.283 m from the missing
        // cell's box, so the sphere reaches 0.375 − 0.283 ≈ 0.092 m into it.
        let p = Vector3::new(1.8, 1.8, 1.5);
        let (into, depth) = deepest_unheld(&p, R, &held, &ROOM).unwrap();
        assert_eq!(into, Cell::new(2, 2, 1));
        assert!((depth - (R - 0.2 * 2f64.sqrt())).abs() < 1e-12, "{depth}");
        // With the fourth cell held, the square contains it.
        assert_eq!(excursion(&p, R, &[held[0], held[1], held[2], Cell::new(2, 2, 1)], &ROOM), 0.0);
        // Far enough from the corner along the diagonal: inside the L.
        assert_eq!(excursion(&Vector3::new(1.6, 1.6, 1.5), R, &held, &ROOM), 0.0);
    }

    #[test]
    fn cells_outside_the_room_are_never_held() {
        let corner = Cell::new(0, 0, 0);
        let outside = Cell::new(-1, 0, 0);
        let p = ROOM.centre(corner) - Vector3::new(0.3, 0.0, 0.0);
        let (into, depth) = deepest_unheld(&p, R, &[corner, outside], &ROOM).unwrap();
        assert_eq!(into, outside);
        assert!((depth - (R - 0.2)).abs() < 1e-12, "{depth}");
    }

    #[test]
    fn an_episode_opens_deepens_and_closes() {
        let c = Cell::new(1, 1, 1);
        let mut tracker = Tracker::default();
        tracker.hold(None, c);
        let mut out = TickOutcome::default();
        let at = |dx: f64| ROOM.centre(c) + Vector3::new(dx, 0.0, 0.0);
        for (t, dx) in [(0.1, 0.0), (0.2, 0.15), (0.3, 0.3), (0.4, 0.2), (0.5, 0.0), (0.6, 0.2)] {
            tracker.observe(t, &at(dx), R, &ROOM, &mut out);
        }
        assert_eq!(out.began, 2, "out at 0.2 s and again at 0.6 s");
        assert!((out.deepest - 0.175).abs() < 1e-12);
        assert_eq!(out.ended.len(), 1);
        let e = &out.ended[0];
        assert_eq!((e.since, e.into, e.held.as_slice()), (0.2, Cell::new(2, 1, 1), &[c][..]));
        assert!((e.depth - 0.175).abs() < 1e-12, "the episode's deepest, not its last");
        assert_eq!(e.detail(), "from 0.2000 s, at most 175.000 mm into [2,1,1] while holding [1,1,1]");
        assert!(tracker.open.is_some(), "the second episode is still open");
    }

    /// Flies UAV 0 of `sim` to the centre of `to` for `ticks` ticks, its intent holding `held`.
    fn fly(sim: &mut WorldSim, controller: &Controller, to: Cell, held: Cell, ticks: u32) {
        for _ in 0..ticks {
            let centre = sim.room.centre(to);
            sim.set_command(fly_to(sim, controller, centre, holding(held))).unwrap();
            sim.advance();
        }
    }

    fn excursions(sim: &WorldSim) -> Vec<&swarm_common::summary::EventRecord> {
        sim.events().iter().filter(|e| e.event == EventKind::Excursion).collect()
    }

    #[test]
    fn a_uav_flown_out_of_the_cell_it_holds_is_one_violation_and_one_event() {
        let s = scenario("[room]\nsize = [3, 3, 3]\n[[uav]]\nstart = [1, 1, 1]\ngoal = [1, 1, 2]\n");
        let (start, beside) = (s.uavs[0].start, s.uavs[0].start.step(0, 1));
        let controller = Controller::new(&s.vehicle, &s.controller);
        let mut sim = WorldSim::new(&s);
        fly(&mut sim, &controller, start, start, 100);
        assert_eq!(sim.containment(), Containment::default(), "hovering in the cell it holds");
        // Into the cell beside while its intent holds only its own, then back.
        fly(&mut sim, &controller, beside, start, 300);
        assert_eq!(sim.containment().violations, 1);
        assert!(excursions(&sim).is_empty(), "noted once it is back inside");
        fly(&mut sim, &controller, start, start, 500);
        let c = sim.containment();
        assert_eq!(c.violations, 1);
        assert_eq!(c.max_excursion_m, sim.radius, "its centre was in the cell beside");
        let noted = excursions(&sim);
        assert_eq!(noted.len(), 1);
        let e = noted[0];
        assert_eq!(e.uav, 0);
        let since: f64 = e.detail.strip_prefix("from ").and_then(|d| d.split(' ').next()).unwrap().parse().unwrap();
        assert!(1.0 < since && since < e.time_s && e.time_s < sim.time(), "{e:?}");
        let deepest = format!("at most {:.3} mm into [2,1,1] while holding [1,1,1]", sim.radius * 1e3);
        assert!(e.detail.ends_with(&deepest), "{}", e.detail);

        // Out again when the run ends: noted then.
        fly(&mut sim, &controller, beside, start, 300);
        sim.abort("test".into());
        assert_eq!(sim.containment().violations, 2);
        let noted = excursions(&sim);
        assert_eq!(noted.len(), 2);
        assert!(noted[1].detail.ends_with("; still outside at the end"), "{}", noted[1].detail);
        assert_eq!(noted[1].time_s, sim.time());
    }

    #[test]
    fn a_uav_that_holds_both_cells_flies_between_them_inside() {
        let s = scenario("[room]\nsize = [3, 3, 3]\n[[uav]]\nstart = [1, 1, 1]\ngoal = [1, 1, 2]\n");
        let (start, beside) = (s.uavs[0].start, s.uavs[0].start.step(0, 1));
        let controller = Controller::new(&s.vehicle, &s.controller);
        let mut sim = WorldSim::new(&s);
        let moving = Intent { target: Some(beside), ..holding(start) };
        for _ in 0..600 {
            let centre = sim.room.centre(beside);
            sim.set_command(fly_to(&sim, &controller, centre, moving)).unwrap();
            sim.advance();
        }
        assert!((sim.states()[0].x - s.room.centre(beside)).norm() < 0.05, "it got there");
        assert_eq!(sim.containment(), Containment::default());
        assert!(excursions(&sim).is_empty());
    }
}
