//! The held chain and the reference, flown by a follower that tracks perfectly, with a
//! stand-in policy that claims the cells of a fixed path one by one when they are granted.

use super::*;
use swarm_common::intent::Mode;

const ROOM: Room = Room { size: [12, 12, 12], cell: 1.0 };
const TICK: f64 = 0.01;

fn c(i: i32, j: i32, k: i32) -> Cell {
    Cell::new(i, j, k)
}

fn limits() -> Limits {
    Limits {
        max_speed: 2.0,
        max_accel: 4.905,
        lookahead: 3,
        reach: reach(3.0, 1.0, 0.415),
        tick: TICK,
        radius: 0.415,
        arrive_tol: 0.05,
    }
}

/// One UAV on a fixed path; `granted(tick, cell)` says whether the policy may commit to a cell.
struct Flight {
    room: Room,
    motion: Motion,
    path: Vec<Cell>,
    occupied: usize,
    target: Option<usize>,
    x: Vector3<f64>,
    v: Vector3<f64>,
    tick: u64,
    /// Whether a tick begins by releasing the cells left behind (always, but in one test).
    releasing: bool,
    /// (time, reference, chain) of every tick.
    log: Vec<(f64, Setpoint, Vec<Cell>)>,
}

impl Flight {
    fn new(path: &[Cell], limits: Limits) -> Self {
        Self::in_room(ROOM, path, limits)
    }

    fn in_room(room: Room, path: &[Cell], limits: Limits) -> Self {
        Self {
            room,
            motion: Motion::new(room, limits, path[0]),
            path: path.to_vec(),
            occupied: 0,
            target: None,
            x: room.centre(path[0]),
            v: Vector3::zeros(),
            tick: 0,
            releasing: true,
            log: Vec::new(),
        }
    }

    fn intent(&self) -> Intent {
        Intent {
            rank: 0,
            occupied: self.path[self.occupied],
            target: self.target.map(|i| self.path[i]),
            proposal: None,
            mode: if self.target.is_some() { Mode::Moving } else { Mode::Holding },
            push: None,
            trail: Trail::EMPTY,
        }
    }

    fn step(&mut self, granted: &dyn Fn(u64, Cell) -> bool) {
        let time = self.tick as f64 * TICK;
        let before = self.intent();
        if self.releasing {
            self.motion.release(time, &self.x, before.occupied);
        }
        let goal = *self.path.last().unwrap();
        let reached = self.motion.reached(time, before.target, goal, &self.x, &self.v);
        if let Some(t) = self.target.filter(|&t| reached == Some(self.path[t])) {
            self.occupied = t;
            self.target = None;
        }
        let next = self.occupied + 1;
        if self.target.is_none() && next < self.path.len() && granted(self.tick, self.path[next]) {
            self.target = Some(next);
        }
        let mut intent = self.intent();
        intent.trail = self.motion.take(&intent);
        let reference = self.motion.reference(time, Vector3::x());
        let held: Vec<Cell> = intent.held_cells().collect();
        assert_eq!(held, self.motion.chain(), "the intent publishes the whole chain");
        self.log.push((time, reference, held));
        self.x = reference.x;
        self.v = reference.v;
        self.tick += 1;
    }

    fn fly(&mut self, ticks: u64, granted: &dyn Fn(u64, Cell) -> bool) {
        for _ in 0..ticks {
            self.step(granted);
        }
    }

    /// Steps, granting every cell, until `cell` has been released; returns the motion, the time,
    /// the position and the occupied cell as they were at the start of the releasing tick.
    fn step_until_released(&mut self, cell: Cell) -> (Motion, f64, Vector3<f64>, Cell) {
        loop {
            let before = (self.motion.clone(), self.tick as f64 * TICK, self.x, self.intent().occupied);
            self.step(&|_, _| true);
            if self.motion.chain().first() != Some(&cell) {
                return before;
            }
            assert!(self.tick < 1000, "{cell} is never released");
        }
    }

    fn arrived(&self) -> bool {
        self.occupied == self.path.len() - 1 && self.target.is_none()
    }

    /// The largest distance any sphere around the reference pokes outside the chain it held.
    fn worst_excursion(&self) -> f64 {
        self.log.iter().map(|(_, r, held)| excursion(&self.room, &r.x, 0.415, held)).fold(0.0, f64::max)
    }

    fn top_speed(&self) -> f64 {
        self.log.iter().map(|(_, r, _)| r.v.norm()).fold(0.0, f64::max)
    }
}

/// How far the sphere at `p` pokes into cells outside `held` [m] (checks the 27 cells around).
fn excursion(room: &Room, p: &Vector3<f64>, r: f64, held: &[Cell]) -> f64 {
    let home = room.cell_containing(p).unwrap();
    let mut worst: f64 = 0.0;
    for d in [-1, 0, 1] {
        for e in [-1, 0, 1] {
            for f in [-1, 0, 1] {
                let cell = home.offset([d, e, f]);
                if !held.contains(&cell) {
                    worst = worst.max(r - distance_to_cell(room, cell, p));
                }
            }
        }
    }
    worst
}

fn straight(n: i32) -> Vec<Cell> {
    (0..n).map(|i| c(i, 5, 5)).collect()
}

#[test]
fn a_free_straight_run_is_flown_without_stopping_and_ends_settled_at_the_goal() {
    let mut f = Flight::new(&straight(10), limits());
    f.fly(1200, &|_, _| true);
    assert!(f.arrived(), "{:?}", f.motion.chain());
    assert!(f.worst_excursion() <= 0.0, "{}", f.worst_excursion());
    // Between the first and the last cell the reference never comes to rest.
    let moving: Vec<f64> = f.log.iter().map(|(_, r, _)| r.v.norm()).collect();
    let start = moving.iter().position(|&v| v > 0.0).unwrap();
    let end = moving.iter().rposition(|&v| v > 0.0).unwrap();
    assert!(moving[start..=end].iter().all(|&v| v > 0.0), "it stopped on the way");
    let top = f.top_speed();
    assert!(top > 1.0 && top <= 2.0, "top speed {top}");
    let flight_time = (end - start) as f64 * TICK;
    assert!(flight_time < 9.0, "9 m took {flight_time} s");
    assert_eq!(f.motion.chain(), [c(9, 5, 5)], "only the goal is held at the end");
}

#[test]
fn the_reference_keeps_to_its_limits() {
    let mut f = Flight::new(&straight(10), limits());
    f.fly(1200, &|_, _| true);
    for (t, r, _) in &f.log {
        assert!(r.v.norm() <= 2.0 + 1e-9, "{t}: speed {}", r.v.norm());
        assert!(r.a.norm() <= 4.905 * (1.0 + 1e-6), "{t}: accel {}", r.a.norm());
        assert!(r.is_finite());
    }
}

#[test]
fn the_chain_never_reaches_further_than_lookahead_or_reach() {
    // With the default sensing range the reach rule binds first; with a long one, lookahead.
    for (lookahead, reach) in (1..=4).flat_map(|l| [(l, limits().reach), (l, reach(12.0, 1.0, 0.415))]) {
        let mut f = Flight::new(&straight(12), Limits { lookahead, reach, ..limits() });
        f.fly(1500, &|_, _| true);
        assert!(f.arrived(), "lookahead {lookahead}, reach {reach}");
        for (_, r, held) in &f.log {
            let here = ROOM.cell_containing(&r.x).unwrap();
            let i = held.iter().position(|&h| h == here).expect("the UAV is in a cell it holds");
            assert!(held.len() - 1 - i <= lookahead, "{held:?} from {here}");
            let last = ROOM.centre(*held.last().unwrap());
            assert!((last - r.x).norm() <= reach + 1e-9, "{held:?} from {:?}", r.x);
        }
    }
}

#[test]
fn refused_at_the_last_moment_it_stops_inside_what_it_holds() {
    // Cells 0..=3 are granted at once; cell 4 never.
    let mut f = Flight::new(&straight(8), limits());
    f.fly(600, &|_, cell| cell.0[0] <= 3);
    let (_, last, held) = f.log.last().unwrap();
    assert_eq!(last.v.norm(), 0.0);
    assert!((last.x - ROOM.centre(c(3, 5, 5))).norm() < 1e-9, "stopped at {:?}", last.x);
    assert_eq!(held, &[c(3, 5, 5)]);
    assert!(f.worst_excursion() <= 0.0);
    // It was going fast when the refusal became final, and braked.
    assert!(f.top_speed() > 1.0, "{}", f.top_speed());
}

#[test]
fn a_cell_granted_while_braking_is_flown_on_to_after_the_stop() {
    let mut f = Flight::new(&straight(6), limits());
    // Cell 3 is granted only after tick 150: by then the UAV is braking for cell 2.
    f.fly(1000, &|tick, cell| cell.0[0] <= 2 || tick > 150);
    assert!(f.arrived());
    assert!(f.worst_excursion() <= 0.0);
}

#[test]
fn a_corner_is_taken_at_rest_inside_the_l_of_three_cells() {
    let path = [c(0, 0, 5), c(1, 0, 5), c(1, 1, 5)];
    let mut f = Flight::new(&path, limits());
    f.fly(800, &|_, _| true);
    assert!(f.arrived());
    assert!(f.worst_excursion() <= 0.0, "{}", f.worst_excursion());
    // The reference passes through the corner cell's centre at rest.
    let corner = ROOM.centre(c(1, 0, 5));
    assert!(f.log.iter().any(|(_, r, _)| (r.x - corner).norm() < 1e-9 && r.v.norm() == 0.0));
    // Every reference point lies on one of the two axes.
    for (_, r, _) in &f.log {
        let on_first = (r.x.y - 0.5).abs() < 1e-12 && (r.x.z - 5.5).abs() < 1e-12;
        let on_second = (r.x.x - 1.5).abs() < 1e-12 && (r.x.z - 5.5).abs() < 1e-12;
        assert!(on_first || on_second, "{:?}", r.x);
    }
}

#[test]
fn trail_cells_are_released_once_the_sphere_has_left_them() {
    let mut f = Flight::new(&straight(10), limits());
    f.fly(1200, &|_, _| true);
    let goal = c(9, 5, 5);
    // While it flies to its goal its policy holds the cell it comes from until it has settled.
    for (t, r, held) in f.log.iter().filter(|(_, _, held)| held.last() != Some(&goal)) {
        // Every held cell behind the one containing the UAV still touches its sphere.
        let here = ROOM.cell_containing(&r.x).unwrap();
        let i = held.iter().position(|&h| h == here).unwrap();
        for &cell in &held[..i] {
            let d = distance_to_cell(&ROOM, cell, &r.x);
            assert!(d <= 0.415 + RELEASE_MARGIN + 0.03, "{t}: {cell} held {d} m behind");
        }
        assert!(i <= 1, "{t}: more than one cell held behind");
    }
}

#[test]
fn a_released_cell_stays_barred_for_two_ticks_as_do_the_cells_behind_the_last() {
    let mut f = Flight::new(&straight(10), limits());
    let first = c(0, 5, 5);
    let (_, released_at, ..) = f.step_until_released(first);
    let chain = f.motion.chain().to_vec();
    let behind = chain[..chain.len() - 1].to_vec();
    assert!(!behind.is_empty(), "{chain:?}");
    let barred = |ticks: u32| f.motion.barred(released_at + f64::from(ticks) * TICK);
    let with_first: Vec<Cell> = behind.iter().copied().chain([first]).collect();
    assert_eq!(barred(0), with_first, "at the release");
    assert_eq!(barred(1), with_first, "a tick later");
    assert_eq!(barred(2), behind, "free again {BARRED_TICKS} ticks later; the chain's last cell never barred");
}

#[test]
fn cells_released_together_are_all_barred() {
    // Releases held back until the UAV is well inside its third cell, then made in one tick:
    // both cells behind it go, and both stay barred as one released alone would.
    let mut f = Flight::new(&straight(10), limits());
    let (first, second) = (c(0, 5, 5), c(1, 5, 5));
    f.releasing = false;
    while !(f.occupied >= 2 && distance_to_cell(&ROOM, second, &f.x) > 0.6) {
        f.step(&|_, _| true);
        assert!(f.tick < 1000, "never well inside the third cell");
    }
    assert_eq!(&f.motion.chain()[..2], [first, second]);
    f.releasing = true;
    let time = f.tick as f64 * TICK;
    f.step(&|_, _| true);
    assert!(!f.motion.chain().contains(&first) && !f.motion.chain().contains(&second), "{:?}", f.motion.chain());
    for ticks in [0.0, 1.0] {
        let barred = f.motion.barred(time + ticks * TICK);
        assert!(barred.contains(&first) && barred.contains(&second), "{ticks} ticks later: {barred:?}");
    }
    let later = f.motion.barred(time + 2.0 * TICK);
    assert!(!later.contains(&first) && !later.contains(&second), "{later:?}");
}

#[test]
fn a_cell_is_released_only_once_both_the_uav_and_its_reference_have_left_it() {
    let mut f = Flight::new(&straight(10), limits());
    let first = c(0, 5, 5);
    let (before, time, x, occupied) = f.step_until_released(first);
    // Released in the first tick its sphere was clear of it by the margin, not before.
    assert!(distance_to_cell(&ROOM, first, &x) > 0.415 + RELEASE_MARGIN);
    // The tick that released it, replayed with the UAV lagging in the first cell, then with the
    // UAV gone but its reference (a motion that has not flown) still there.
    let mut lagging = before.clone();
    lagging.release(time, &ROOM.centre(first), occupied);
    assert_eq!(lagging.chain().first(), Some(&first), "the UAV is still in it");
    let mut still = Motion::new(ROOM, limits(), first);
    let mut intent = f.intent();
    (intent.occupied, intent.target) = (first, Some(c(1, 5, 5)));
    still.take(&intent);
    still.release(time, &x, c(1, 5, 5));
    assert_eq!(still.chain().first(), Some(&first), "the reference is still in it");
    let mut replayed = before;
    replayed.release(time, &x, occupied);
    assert_ne!(replayed.chain().first(), Some(&first), "both have left it");
}

#[test]
fn reach_is_half_the_range_less_the_tracking_margin() {
    assert!((reach(3.0, 1.0, 0.415) - 1.415).abs() < 1e-12);
    assert!((reach(5.0, 1.0, 0.4) - 2.4).abs() < 1e-12);
}

#[test]
fn the_goal_is_reached_only_when_settled_there() {
    let path = straight(3);
    let m = Motion::new(ROOM, limits(), path[0]);
    let near = ROOM.centre(path[1]) + Vector3::new(0.01, 0.0, 0.0);
    // A target not yet taken into the chain is reached only by settling in it.
    let moving = Vector3::new(0.5, 0.0, 0.0);
    assert_eq!(m.reached(0.0, Some(path[1]), path[2], &near, &moving), None);
    assert_eq!(m.reached(0.0, Some(path[1]), path[2], &near, &Vector3::zeros()), Some(path[1]));
    let mut m = Motion::new(ROOM, limits(), path[0]);
    let mut intent = Flight::new(&path, limits()).intent();
    intent.target = Some(path[1]);
    m.take(&intent);
    let at_centre = ROOM.centre(path[1]);
    assert_eq!(m.reached(0.0, Some(path[1]), path[1], &at_centre, &Vector3::new(0.2, 0.0, 0.0)), None, "too fast");
    assert_eq!(m.reached(0.0, Some(path[1]), path[1], &at_centre, &Vector3::zeros()), Some(path[1]));
}

#[test]
fn cell_distance_is_zero_inside_and_euclidean_outside() {
    let cell = c(2, 2, 2);
    assert_eq!(distance_to_cell(&ROOM, cell, &Vector3::new(2.5, 2.5, 2.5)), 0.0);
    assert!((distance_to_cell(&ROOM, cell, &Vector3::new(3.5, 2.5, 2.5)) - 0.5).abs() < 1e-12);
    let corner = distance_to_cell(&ROOM, cell, &Vector3::new(3.3, 3.4, 2.5));
    assert!((corner - (0.3f64.hypot(0.4))).abs() < 1e-12);
}

#[test]
fn the_reference_feeds_forward_the_derivatives_of_its_own_position() {
    // A flight with ramps, a cruise, a brake for a late grant and a corner at rest.
    let path = [c(0, 0, 5), c(1, 0, 5), c(2, 0, 5), c(3, 0, 5), c(4, 0, 5), c(4, 1, 5), c(4, 2, 5)];
    let mut f = Flight::new(&path, limits());
    f.fly(1200, &|tick, cell| cell.0[0] <= 3 || tick > 120);
    assert!(f.arrived());
    // Tick by tick, each quantity changes by the trapezoid integral of the next derivative.
    let worst = |of: fn(&Setpoint) -> Vector3<f64>, rate: fn(&Setpoint) -> Vector3<f64>| {
        f.log
            .windows(2)
            .map(|w| ((of(&w[1].1) - of(&w[0].1)) - (rate(&w[0].1) + rate(&w[1].1)) * TICK / 2.0).norm())
            .fold(0.0, f64::max)
    };
    let scale = |of: fn(&Setpoint) -> Vector3<f64>| f.log.iter().map(|(_, r, _)| of(r).norm()).fold(0.0, f64::max);
    let pairs: [(&str, fn(&Setpoint) -> Vector3<f64>, fn(&Setpoint) -> Vector3<f64>); 4] = [
        ("x, v", |r| r.x, |r| r.v),
        ("v, a", |r| r.v, |r| r.a),
        ("a, jerk", |r| r.a, |r| r.jerk),
        ("jerk, snap", |r| r.jerk, |r| r.snap),
    ];
    for (name, of, rate) in pairs {
        let (err, top) = (worst(of, rate), scale(rate));
        assert!(top > 0.0, "{name}: the derivative is never nonzero");
        assert!(err <= 0.02 * top * TICK, "{name}: off by {err} in a tick, against {top} at most");
    }
}

#[test]
fn the_cruise_speed_is_set_by_the_tighter_of_the_reach_and_the_lookahead_rules() {
    let sustained = |room: f64| sustained_speed(room, GRANT_TICKS as f64 * TICK, 4.905);
    // The defaults: 0.415 m between the stop point and the furthest claimable cell.
    assert_eq!(limits().cruise_speed(1.0), sustained(reach(3.0, 1.0, 0.415) - 1.0));
    // A long sensing range leaves the lookahead rule: (lookahead − ½) cells of 2 m.
    let far = Limits { reach: reach(12.0, 2.0, 0.415), max_speed: 100.0, ..limits() };
    for lookahead in 1..=2 {
        let room = (lookahead as f64 - 0.5) * 2.0;
        assert_eq!(Limits { lookahead, ..far }.cruise_speed(2.0), sustained(room), "lookahead {lookahead}");
    }
    // Too short a room to cruise: it hops at max_speed.
    let short = Limits { reach: reach(2.2, 1.0, 0.415), ..limits() };
    assert!(sustained(short.reach - 1.0) < MIN_CRUISE);
    assert_eq!(short.cruise_speed(1.0), 2.0);
}

#[test]
fn in_a_room_of_two_metre_cells_the_reference_keeps_to_its_limits_and_its_cells() {
    let room = Room { size: [12, 12, 12], cell: 2.0 };
    // An 8 m sensing range: a cell can be claimed 1.415 m before the stop point.
    let limits = Limits { reach: reach(8.0, 2.0, 0.415), ..limits() };
    let path = [c(0, 0, 5), c(1, 0, 5), c(2, 0, 5), c(3, 0, 5), c(3, 1, 5), c(3, 2, 5)];
    let mut f = Flight::in_room(room, &path, limits);
    f.fly(1500, &|_, _| true);
    assert!(f.arrived(), "{:?}", f.motion.chain());
    assert!(f.worst_excursion() <= 0.0, "{}", f.worst_excursion());
    let top = f.top_speed();
    assert!(top > 1.0 && top <= 2.0 + 1e-9, "top speed {top}");
    let corner = room.centre(c(3, 0, 5));
    let moving: Vec<bool> = f.log.iter().map(|(_, r, _)| r.v.norm() > 0.0).collect();
    let (start, end) = (moving.iter().position(|&m| m).unwrap(), moving.iter().rposition(|&m| m).unwrap());
    for (i, (t, r, held)) in f.log.iter().enumerate() {
        assert!(r.a.norm() <= 4.905 * (1.0 + 1e-6), "{t}: accel {}", r.a.norm());
        // It comes to rest on the way only at the corner, and claims only within reach.
        if (start..end).contains(&i) && !moving[i] {
            assert!((r.x - corner).norm() < 1e-9, "{t}: at rest at {:?}", r.x);
        }
        let last = room.centre(*held.last().unwrap());
        // Along the chain: round the corner when the reference is before it and the cell after.
        let round = (r.x.y - corner.y).abs() < 1e-9 && last.y > corner.y + 1e-9;
        let along = if round { (last - corner).norm() + (corner - r.x).norm() } else { (last - r.x).norm() };
        assert!(along <= limits.reach + 1e-9, "{t}: {held:?} claimed from {:?}", r.x);
    }
}
