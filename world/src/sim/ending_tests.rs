//! How a run ends, on a simulation set up by hand: faults, contacts, and each end condition
//! with the one that takes precedence over it.

use nalgebra::Vector3;
use swarm_common::grid::Cell;
use swarm_common::intent::{Intent, Mode, StuckReason};
use swarm_common::state::RigidBodyState;
use swarm_common::summary::{CollisionKind, EventKind, Status};

use super::super::failsafe::{Failsafe, Phase};
use super::super::fixture::{holding, scenario};
use super::super::WorldSim;
use crate::physics::collision::{Collision, Wall};

/// Three UAVs in a 6 × 3 × 3 room, each with its goal one cell along x.
fn three() -> WorldSim {
    three_with("")
}

/// [`three`] with `keys` (whole sections of the scenario file) before the room.
fn three_with(keys: &str) -> WorldSim {
    WorldSim::new(&scenario(&format!(
        "{keys}[room]\nsize = [6, 3, 3]\n\
         [[uav]]\nstart = [0, 0, 1]\ngoal = [1, 0, 1]\n\
         [[uav]]\nstart = [0, 1, 1]\ngoal = [1, 1, 1]\n\
         [[uav]]\nstart = [0, 2, 1]\ngoal = [1, 2, 1]\n",
    )))
}

fn at_rest(x: [f64; 3]) -> RigidBodyState {
    RigidBodyState::at_rest(Vector3::from(x))
}

fn faulted(sim: &WorldSim) -> Vec<usize> {
    (0..3).filter(|&i| sim.books[i].faulted.is_some()).collect()
}

#[test]
fn a_uav_whose_state_turns_non_finite_is_frozen_at_the_tick_start_and_the_others_fly_on() {
    let mut sim = three();
    let start: Vec<RigidBodyState> = sim.fleet.states().to_vec();
    let moved = at_rest([0.6, 1.5, 1.5]);
    sim.fleet.set_state(0, RigidBodyState { x: Vector3::new(f64::NAN, 0.5, 1.5), ..start[0] });
    sim.fleet.set_state(1, moved);
    sim.check_faults(2.5, &start);
    assert_eq!(faulted(&sim), vec![0]);
    assert_eq!(*sim.fleet.state(0), start[0], "put back to its state at the start of the tick");
    assert!(!sim.fleet.is_active(0) && sim.fleet.is_active(1) && sim.fleet.is_active(2));
    assert_eq!(*sim.fleet.state(1), moved, "the others keep their new state");
    let why = sim.books[0].faulted.as_deref().unwrap();
    assert!(why.contains("NaN or infinite") && why.contains("t = 2.500 s"), "{why}");
    assert_eq!(sim.events.len(), 1);
    assert_eq!((sim.events[0].uav, sim.events[0].event), (0, EventKind::Faulted));
    // A frozen UAV is not checked again, whatever its state.
    sim.fleet.set_state(0, RigidBodyState { x: Vector3::repeat(f64::INFINITY), ..start[0] });
    sim.check_faults(2.51, &start);
    assert_eq!(sim.events.len(), 1, "faulted once");
}

#[test]
fn a_uav_faster_than_the_bound_or_spinning_faster_is_exploded_and_one_at_the_bound_is_not() {
    let mut sim = three();
    let start: Vec<RigidBodyState> = sim.fleet.states().to_vec();
    let speed = |v: f64, omega: f64| RigidBodyState {
        v: Vector3::new(v, 0.0, 0.0),
        omega: Vector3::new(0.0, 0.0, omega),
        ..start[0]
    };
    for i in 0..3 {
        sim.fleet.set_state(i, speed(super::EXPLODED_SPEED, super::EXPLODED_RATE));
    }
    sim.check_faults(1.0, &start);
    assert!(faulted(&sim).is_empty(), "exactly at both bounds is not exploded");
    sim.fleet.set_state(0, speed(super::EXPLODED_SPEED * 1.001, 0.0));
    sim.fleet.set_state(2, speed(0.0, super::EXPLODED_RATE * 1.001));
    sim.check_faults(1.0, &start);
    assert_eq!(faulted(&sim), vec![0, 2], "too fast alone, or spinning too fast alone");
    let why = sim.books[0].faulted.as_deref().unwrap();
    assert!(why.contains("exploded (|v| = 1.001e3 m/s"), "{why}");
}

#[test]
fn a_contact_is_timed_at_the_sub_step_it_was_found_in_and_counted_once() {
    let mut sim = three();
    let dt = sim.sim.dt;
    let (a, b) = (Vector3::new(0.5, 0.5, 1.5), Vector3::new(0.5, 1.5, 1.5));
    let close = Vector3::new(0.5, 0.6, 1.5);
    let far = Vector3::new(5.5, 2.5, 2.5);
    // UAV 1 reaches UAV 0 in the second sub-step and stays there in the third.
    let steps = vec![vec![a, b, far], vec![a, close, far], vec![a, close, far]];
    sim.check_collisions(3.0, &[a, b, far], &steps);
    assert_eq!(sim.collisions().len(), 1, "a contact over several sub-steps is one collision");
    let c = &sim.collisions()[0];
    assert_eq!((c.kind, c.uavs.clone()), (CollisionKind::Uav, vec![0, 1]));
    assert_eq!(c.time_s, 3.0 + 2.0 * dt, "the end of the second sub-step");
    assert!((c.distance_m - 0.1).abs() < 1e-12, "{}", c.distance_m);
    assert!((sim.min_separation().unwrap() - 0.1).abs() < 1e-12);
}

#[test]
fn contacts_differing_in_any_of_kind_uavs_cell_or_wall_are_separate_collisions() {
    let mut sim = three();
    let r = sim.radius;
    let obstacle = |cell| Collision::Obstacle { uav: 0, cell, distance: 0.0 };
    let wall = |wall| Collision::Boundary { uav: 0, wall, penetration: 0.25 * r };
    let found = vec![
        Collision::Uavs { a: 0, b: 1, distance: 0.3 },
        Collision::Uavs { a: 0, b: 2, distance: 0.2 },
        obstacle(Cell::new(1, 0, 1)),
        obstacle(Cell::new(2, 0, 1)),
        wall(Wall::XMin),
        wall(Wall::Floor),
    ];
    sim.record_contacts(1.0, found.clone(), Some(0.2));
    sim.record_contacts(1.5, found, Some(0.4));
    let seen: Vec<_> = sim.collisions().iter().map(|c| (c.kind, c.uavs.clone(), c.cell, c.wall.clone())).collect();
    assert_eq!(
        seen,
        vec![
            (CollisionKind::Uav, vec![0, 1], None, None),
            (CollisionKind::Uav, vec![0, 2], None, None),
            (CollisionKind::Obstacle, vec![0], Some(Cell::new(1, 0, 1)), None),
            (CollisionKind::Obstacle, vec![0], Some(Cell::new(2, 0, 1)), None),
            (CollisionKind::Boundary, vec![0], None, Some("XMin".to_owned())),
            (CollisionKind::Boundary, vec![0], None, Some("Floor".to_owned())),
        ],
        "each once, at its first sighting"
    );
    assert!(sim.collisions().iter().all(|c| c.time_s == 1.0));
    assert!((sim.collisions()[4].distance_m - 0.75 * r).abs() < 1e-15, "a wall contact's distance is r − penetration");
    assert_eq!(sim.min_separation(), Some(0.2), "the closest over both");
}

/// `sim` with every UAV but those in `flying` arrived at time 0.
fn arrived_but(mut sim: WorldSim, flying: &[usize]) -> WorldSim {
    for i in (0..sim.books.len()).filter(|i| !flying.contains(i)) {
        sim.books[i].arrival_time = Some(0.0);
    }
    sim
}

fn ended(sim: &mut WorldSim) -> Option<(Status, String)> {
    sim.check_end();
    sim.ending.clone().map(|e| (e.status, e.reason))
}

fn failsafe(phase: Phase) -> Failsafe {
    Failsafe { phase, ..Failsafe::engage(0.0, Cell::new(0, 2, 1), Cell::new(0, 2, 0), 2, "agent lost".into()) }
}

/// UAV 0 back and forth between its start and a cell no closer to its goal, `sightings`
/// times in the other cell, from t = 0.1 s.
fn back_and_forth(sim: &mut WorldSim, sightings: u32) {
    let others = [Cell::new(0, 1, 1), Cell::new(0, 2, 1)];
    let mut t = 0.1;
    for n in 0..sightings {
        if n > 0 {
            sim.progress.observe(t, &[Cell::new(0, 0, 1), others[0], others[1]], &[0], 0);
            t += 0.1;
        }
        sim.progress.observe(t, &[Cell::new(0, 0, 0), others[0], others[1]], &[0], 0);
        t += 0.1;
    }
    assert_eq!(sim.progress.last_progress_time(), 0.0, "never closer");
}

#[test]
fn every_uav_on_its_goal_is_success_unless_there_was_a_collision_and_the_first_ending_stays() {
    let mut sim = arrived_but(three(), &[]);
    assert_eq!(ended(&mut sim), Some((Status::Success, "all 3 UAVs reached their goals".into())));
    sim.record_contacts(1.0, vec![Collision::Uavs { a: 0, b: 1, distance: 0.1 }], None);
    assert_eq!(ended(&mut sim).unwrap().0, Status::Success, "a run ends once");

    let mut sim = arrived_but(three(), &[]);
    sim.record_contacts(1.25, vec![Collision::Uavs { a: 0, b: 1, distance: 0.1 }], None);
    let (status, reason) = ended(&mut sim).unwrap();
    assert_eq!(status, Status::Collision);
    assert!(reason.contains("collision at t = 1.25 s involving UAV [0, 1]"), "{reason}");
}

#[test]
fn uavs_put_down_by_the_failsafe_or_faulted_end_the_run_as_aborted_naming_each() {
    let mut sim = arrived_but(three(), &[1, 2]);
    sim.books[1].faulted = Some("its state became NaN".into());
    sim.books[2].failsafe = Some(failsafe(Phase::Landed));
    let (status, reason) = ended(&mut sim).unwrap();
    assert_eq!(status, Status::Aborted);
    assert_eq!(
        reason,
        "1 of 3 UAVs reached their goals; UAV 1 faulted (its state became NaN); UAV 2 landed by the failsafe (agent lost)"
    );
}

#[test]
fn a_failsafe_that_is_still_flying_or_has_an_agent_back_keeps_the_run_going() {
    // Holding, with the landing action: it will still descend.
    let mut sim = arrived_but(three(), &[2]);
    sim.books[2].failsafe = Some(failsafe(Phase::Hold { since: 0.0 }));
    assert_eq!(ended(&mut sim), None);
    // Landed, but an agent joined again: it may still fly to its goal.
    let mut sim = arrived_but(three(), &[2]);
    sim.books[2].failsafe = Some(failsafe(Phase::Landed));
    sim.books[2].rejoined = true;
    assert_eq!(ended(&mut sim), None);
}

#[test]
fn with_the_hold_action_a_uav_settled_at_its_hold_cell_is_out_of_the_run_and_one_on_its_way_is_not() {
    let mut sim = three();
    sim.failsafe.action = swarm_common::params::FailsafeAction::Hold;
    let mut sim = arrived_but(sim, &[2]);
    let on_its_way = failsafe(Phase::Hold { since: 0.0 });
    assert_ne!(on_its_way.occupied, on_its_way.cell);
    sim.books[2].failsafe = Some(on_its_way.clone());
    assert_eq!(ended(&mut sim), None);
    sim.books[2].failsafe = Some(Failsafe { occupied: on_its_way.cell, ..on_its_way });
    assert_eq!(ended(&mut sim).unwrap().0, Status::Aborted);
}

#[test]
fn every_flying_uav_reporting_it_is_stuck_is_a_deadlock_and_one_that_is_not_keeps_the_run_going() {
    let stuck = |cell| (Intent { mode: Mode::Stuck(StuckReason::NoPath), ..holding(cell) }, 0);
    let mut sim = arrived_but(three(), &[1, 2]);
    sim.books[1].intent = Some(stuck(Cell::new(0, 1, 1)));
    sim.books[1].stuck = Some(StuckReason::NoPath);
    sim.books[2].intent = Some((holding(Cell::new(0, 2, 1)), 0));
    assert_eq!(ended(&mut sim), None, "UAV 2 is not stuck");
    sim.books[2].intent = Some(stuck(Cell::new(0, 2, 1)));
    assert_eq!(
        ended(&mut sim),
        Some((Status::Deadlock, "every UAV still flying reports it is stuck: UAV 1 (NoPath), UAV 2 (stuck)".into()))
    );
}

#[test]
fn a_configuration_seen_three_times_is_a_livelock_at_once() {
    let mut sim = three();
    back_and_forth(&mut sim, super::LIVELOCK_SIGHTINGS - 1);
    sim.tick = 100;
    assert_eq!(ended(&mut sim), None, "seen twice, long before sim.deadlock_time");
    back_and_forth(&mut sim, 1);
    let (status, reason) = ended(&mut sim).unwrap();
    assert_eq!(status, Status::Livelock);
    assert!(reason.starts_with("livelock: UAVs 0 keep moving") && reason.contains("seen 3 times"), "{reason}");
    assert!(reason.ends_with("for 1.0 s"), "{reason}");
}

/// `sim.deadlock_time = 1` after progress at t = 0.5, at tick `tick` (10 ms each).
fn idle_since_half_a_second(tick: u64, sightings: u32) -> Option<(Status, String)> {
    let mut sim = three_with("[sim]\ndeadlock_time = 1.0\n");
    sim.progress.learned(0.5);
    back_and_forth_after(&mut sim, sightings);
    sim.tick = tick;
    ended(&mut sim)
}

/// [`back_and_forth`] once progress was made: the sightings start again.
fn back_and_forth_after(sim: &mut WorldSim, sightings: u32) {
    let before = sim.progress.last_progress_time();
    for n in 0..sightings {
        let t = 0.6 + 0.1 * n as f64;
        sim.progress.observe(t, &[Cell::new(0, 0, 0), Cell::new(0, 1, 1), Cell::new(0, 2, 1)], &[0], 0);
        sim.progress.observe(t + 0.05, &[Cell::new(0, 0, 1), Cell::new(0, 1, 1), Cell::new(0, 2, 1)], &[0], 0);
    }
    assert_eq!(sim.progress.last_progress_time(), before);
}

#[test]
fn no_uav_closer_for_the_deadlock_time_is_a_deadlock_or_with_a_configuration_seen_twice_a_livelock() {
    assert_eq!(idle_since_half_a_second(149, 0), None, "0.99 s without progress");
    let (status, reason) = idle_since_half_a_second(150, 0).unwrap();
    assert_eq!(status, Status::Deadlock);
    assert_eq!(
        reason,
        "no UAV came closer to its goal for 1.0 s (sim.deadlock_time); UAVs [0, 1, 2] are not on their goals"
    );
    assert_eq!(idle_since_half_a_second(149, 2), None);
    let (status, reason) = idle_since_half_a_second(150, 2).unwrap();
    assert_eq!(status, Status::Livelock);
    assert!(reason.contains("seen 2 times") && reason.ends_with("for 1.0 s"), "{reason}");
}

#[test]
fn the_run_times_out_at_max_time() {
    let mut sim = WorldSim::new(&scenario(
        "[sim]\nmax_time = 2.0\n[room]\nsize = [3, 1, 1]\n[[uav]]\nstart = [0, 0, 0]\ngoal = [2, 0, 0]\n",
    ));
    sim.tick = 199;
    assert_eq!(ended(&mut sim), None);
    sim.tick = 200;
    assert_eq!(sim.time(), 2.0);
    assert_eq!(
        ended(&mut sim),
        Some((Status::Timeout, "sim.max_time = 2 s reached; UAVs [0] have not arrived".into()))
    );
}

#[test]
fn a_uav_on_its_goal_when_the_failsafe_took_over_there_has_arrived() {
    let mut sim = three();
    sim.failsafe.action = swarm_common::params::FailsafeAction::Hold;
    let mut sim = arrived_but(sim, &[]);
    let held = failsafe(Phase::Hold { since: 0.0 });
    sim.books[2].failsafe = Some(Failsafe { occupied: held.cell, ..held });
    assert_eq!(ended(&mut sim), Some((Status::Success, "all 3 UAVs reached their goals".into())));
}

#[test]
fn a_livelock_says_how_long_no_uav_has_come_closer() {
    let mut sim = three();
    sim.progress.learned(0.4);
    back_and_forth_after(&mut sim, super::LIVELOCK_SIGHTINGS);
    sim.tick = 100;
    let (status, reason) = ended(&mut sim).unwrap();
    assert_eq!(status, Status::Livelock);
    assert!(reason.contains("seen 3 times") && reason.ends_with("for 0.6 s"), "{reason}");
}
