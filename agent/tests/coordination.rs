//! The coordination rules (docs/coordination.md §5–§7) exercised by a small discrete multi-UAV
//! simulator: no physics, lockstep ticks, each UAV sees the others' intents of the previous tick
//! (only within sensing range) and flies in a straight line at a fixed number of ticks per cell.
//! Every tick of every run checks the safety invariants: no two UAVs hold the same cell (so no
//! shared target and no swap), no held cell is an obstacle, and no two UAVs come closer than one
//! cell edge.

use nalgebra::Vector3;
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use swarm_agent::coordination::{CoordEvent, CoordInput, Coordinator, NeighbourView};
use swarm_agent::local_map::LocalMap;
use swarm_agent::motion::{Limits, Motion};
use swarm_agent::prediction::NeighbourTracker;
use swarm_common::grid::{Cell, Occupancy, Room};
use swarm_common::intent::{Intent, Mode, StuckReason};
use swarm_common::params::PolicyParams;

include!("support/discrete.rs");

#[test]
fn head_on_in_a_two_cell_corridor_both_arrive() {
    let room = Room { size: [10, 2, 1], cell: 1.0 };
    for (a, b) in [(c(0, 0, 0), c(9, 0, 0)), (c(0, 0, 0), c(9, 1, 0)), (c(0, 1, 0), c(9, 1, 0))] {
        let mut sim = Sim::new(room, &[], &[(a, b), (b, a)], PolicyParams::default());
        let done = sim.run_until(2000, Sim::all_arrived);
        sim.report("corridor");
        assert!(done.is_some(), "corridor {a} <-> {b}: not both arrived after {} ticks", sim.tick);
        for (f, start) in sim.flyers.iter().zip([a, b]) {
            let s = f.coord.stats();
            assert_eq!(s.path.first(), Some(&start));
            assert_eq!(s.path.last(), Some(&f.coord.goal()));
            assert!(s.path.windows(2).all(|w| w[0].manhattan(w[1]) == 1));
            assert_eq!(s.moves as usize, s.path.len() - 1);
        }
    }
}

#[test]
fn stalemate_on_each_others_goals_is_resolved_by_the_temporary_goal() {
    for ranks in [[0, 1], [1, 0]] {
        let (a, b) = (c(5, 5, 5), c(6, 5, 5));
        let specs = [
            UavSpec { start: a, goal: b, rank: ranks[0], ticks_per_cell: 4 },
            UavSpec { start: b, goal: a, rank: ranks[1], ticks_per_cell: 4 },
        ];
        let mut sim = Sim::with_specs(open_room(), &[], &specs, PolicyParams::default());
        let done = sim.run_until(2000, Sim::all_arrived);
        sim.report("stalemate");
        assert!(done.is_some(), "ranks {ranks:?}: not both arrived");
        let temporary: u32 = sim.flyers.iter().map(|f| f.coord.stats().temporary_goals).sum();
        assert!(temporary >= 1);
        // UAV 0 (goal b, temporary goal b + e1 free) is the one that steps aside.
        let events = &sim.flyers[0].events;
        assert!(events.iter().any(|(_, e)| *e == CoordEvent::TemporaryGoal { goal: c(7, 5, 5) }));
        assert_temporary_goal_lasts_one_move(events);
        assert!(sim.flyers.iter().all(|f| f.coord.stats().stuck.is_none()));
    }
}

/// Between each TemporaryGoal and the GoalRestored that follows, the UAV enters exactly one
/// cell (unless the temporary goal was its own cell: then none), and the restore happens in
/// the tick of that entry.
fn assert_temporary_goal_lasts_one_move(events: &[(u64, CoordEvent)]) {
    let mut open: Option<(u64, u32)> = None;
    let mut last_entered = None;
    for &(tick, e) in events {
        match e {
            CoordEvent::TemporaryGoal { .. } => open = Some((tick, 0)),
            CoordEvent::Entered(_) => {
                last_entered = Some(tick);
                if let Some((_, moves)) = open.as_mut() {
                    *moves += 1;
                }
            }
            CoordEvent::GoalRestored => {
                let (_, moves) = open.take().expect("GoalRestored without a temporary goal");
                assert!(moves <= 1, "temporary goal kept for {moves} moves");
                if moves == 1 {
                    assert_eq!(last_entered, Some(tick));
                }
            }
            _ => {}
        }
    }
}

/// The paper's failure: the stalemate rule cannot apply. Both UAVs must report it with the
/// right reason soon after max_wait turns, and nothing may move.
fn assert_reported_stuck(name: &str, obstacles: &[Cell], a: Cell, b: Cell, reason: StuckReason) {
    let policy = PolicyParams::default();
    let mut sim = Sim::new(open_room(), obstacles, &[(a, b), (b, a)], policy.clone());
    let report_tick = sim.run_until(1000, |s| s.flyers.iter().all(|f| f.intent.mode == Mode::Stuck(reason)));
    sim.report(name);
    let report_tick = report_tick.unwrap_or_else(|| panic!("{name}: no {reason:?} report within 1000 ticks"));
    let turn_ticks = (policy.turn_time / DT) as u64;
    let bound = (policy.max_wait as u64 + 1) * turn_ticks;
    eprintln!("{name}: reported {reason:?} at tick {report_tick} (bound {bound})");
    assert!(report_tick <= bound, "{name}: report after {report_tick} ticks");
    // They keep trying each turn and keep saying why they are stuck, without hanging.
    sim.run_until(report_tick + 40 * turn_ticks, |_| false);
    for f in &sim.flyers {
        let s = f.coord.stats();
        assert_eq!(s.stuck, Some(reason));
        assert_eq!((s.moves, s.temporary_goals), (0, 0));
        assert!(s.waits > policy.stuck_after, "waits {} are still counted", s.waits);
        let reports: Vec<_> = f.events.iter().filter(|(_, e)| matches!(e, CoordEvent::Stuck(_))).collect();
        assert_eq!(reports.len(), 1, "one report per change of reason: {reports:?}");
        assert_eq!(f.intent.mode, Mode::Stuck(reason));
    }
}

#[test]
fn stalemate_against_the_far_x_wall_is_reported_out_of_room() {
    assert_reported_stuck("wall", &[], c(11, 5, 5), c(11, 6, 5), StuckReason::TemporaryGoalOutOfRoom);
}

#[test]
fn stalemate_with_obstacles_at_goal_plus_e1_is_reported_in_obstacle() {
    let obstacles = [c(6, 5, 5), c(6, 6, 5)];
    assert_reported_stuck("obstacle", &obstacles, c(5, 5, 5), c(5, 6, 5), StuckReason::TemporaryGoalInObstacle);
}

#[test]
fn a_goal_walled_off_by_obstacles_is_reported_as_no_path() {
    let goal = c(8, 8, 8);
    let walls: Vec<Cell> = goal.neighbours6().into_iter().collect();
    let mut sim = Sim::new(open_room(), &walls, &[(c(6, 8, 8), goal)], PolicyParams::default());
    let tick = sim.run_until(400, |s| s.flyers[0].coord.stats().stuck == Some(StuckReason::NoPath));
    sim.report("no path");
    assert!(tick.is_some());
    assert_eq!(sim.flyers[0].coord.stats().moves, 0);
}

/// A UAV whose goal another UAV holds for good waits once per turn, not once per tick.
#[test]
fn waits_count_turns_not_ticks() {
    let policy = PolicyParams { max_wait: 1000, stuck_after: 1000, turn_time: 1.0, ..PolicyParams::default() };
    let room = Room { size: [4, 4, 1], cell: 1.0 };
    let (start, goal) = (c(0, 0, 0), c(1, 0, 0));
    let mut sim = Sim::new(room, &[], &[(goal, goal), (start, goal)], policy.clone());
    let seconds = 10.0;
    sim.run_until((seconds / DT) as u64, |_| false);
    let waiter = &sim.flyers[1];
    let wait_ticks: Vec<u64> =
        waiter.events.iter().filter(|(_, e)| matches!(e, CoordEvent::Waited { .. })).map(|&(t, _)| t).collect();
    eprintln!("waits at ticks {wait_ticks:?}");
    // Decisions at t = DT, DT + 1, ..., up to 10 s: ten of them.
    assert_eq!(wait_ticks.len(), 10);
    assert_eq!(waiter.coord.stats().waits, 10);
    assert!(wait_ticks.windows(2).all(|w| (w[1] - w[0]) as f64 * DT == policy.turn_time));
    let turns: Vec<u32> = waiter
        .events
        .iter()
        .filter_map(|(_, e)| if let CoordEvent::Waited { turns } = e { Some(*turns) } else { None })
        .collect();
    assert_eq!(turns, (1..=10).collect::<Vec<_>>());
    assert_eq!(sim.flyers[0].coord.stats().arrival_time, Some(0.0));
}

/// With the default max_wait the same UAV sidesteps to goal + e1 for exactly one move,
/// then goes back to waiting for its real goal.
#[test]
fn the_temporary_goal_is_restored_after_one_move() {
    let room = Room { size: [4, 4, 1], cell: 1.0 };
    let (start, goal) = (c(0, 0, 0), c(1, 0, 0));
    let policy = PolicyParams::default();
    let mut sim = Sim::new(room, &[], &[(goal, goal), (start, goal)], policy.clone());
    sim.run_until((12.0 / DT) as u64, |_| false);
    let events = &sim.flyers[1].events;
    eprintln!("events {events:?}");
    let first_temporary = events.iter().position(|(_, e)| matches!(e, CoordEvent::TemporaryGoal { .. })).unwrap();
    let waits_before = events[..first_temporary].iter().filter(|(_, e)| matches!(e, CoordEvent::Waited { .. })).count();
    assert_eq!(waits_before as u32, policy.max_wait + 1, "more than max_wait waits, then the temporary goal");
    assert_eq!(events[first_temporary].1, CoordEvent::TemporaryGoal { goal: c(2, 0, 0) });
    assert_temporary_goal_lasts_one_move(events);
    let restores = events.iter().filter(|(_, e)| *e == CoordEvent::GoalRestored).count();
    assert!(restores >= 1);
    assert!(sim.flyers[1].coord.stats().moves >= 1);
}

/// A UAV crossing the line of a neighbour flying toward it never proposes the cell that
/// neighbour is predicted to enter, and in some of these runs that is the step it would
/// otherwise have taken.
#[test]
fn a_predicted_cell_is_avoided() {
    let room = Room { size: [10, 5, 1], cell: 1.0 };
    let mut avoided = 0;
    for x in 5..=9 {
        let specs = [
            UavSpec { start: c(x, 2, 0), goal: c(0, 2, 0), rank: 0, ticks_per_cell: 4 },
            UavSpec { start: c(3, 0, 0), goal: c(3, 4, 0), rank: 1, ticks_per_cell: 4 },
        ];
        let mut sim = Sim::with_specs(room, &[], &specs, PolicyParams::default());
        sim.counterfactual = true;
        while sim.tick < 400 && !sim.all_arrived() {
            let records = sim.step();
            let crossing = &records[1];
            if let Some(p) = crossing.intent.proposal {
                assert!(!crossing.predicted.contains(&p), "tick {}: proposed predicted cell {p}", sim.tick);
            }
            if let Some(p) = crossing.without_prediction {
                if crossing.predicted.contains(&p) && crossing.intent.proposal != Some(p) {
                    eprintln!(
                        "start x = {x}, tick {}: avoided predicted {p}, proposed {:?}",
                        sim.tick, crossing.intent.proposal
                    );
                    avoided += 1;
                }
            }
        }
        assert!(sim.all_arrived(), "start x = {x}");
    }
    assert!(avoided >= 1, "no run put a predicted cell on the crossing UAV's way");
}

/// A random scenario: `n` UAVs with distinct free starts and distinct free goals (a start
/// may be another UAV's goal: the paper's stalemate), random ranks with ties, and speeds of
/// 2 to 6 ticks per cell so that UAVs do not decide in step.
fn random_scenario(size: [u32; 3], n: usize, density: f64, seed: u64) -> (Room, Vec<Cell>, Vec<UavSpec>) {
    let room = Room { size, cell: 1.0 };
    let mut rng = SplitMix(seed);
    let mut cells: Vec<Cell> = room.cells().collect();
    shuffle(&mut cells, &mut rng);
    let obstacle_count = ((room.cell_count() as f64 * density) as usize).min(room.cell_count().saturating_sub(2 * n));
    let (obstacles, free) = cells.split_at(obstacle_count);
    let mut goals = free.to_vec();
    shuffle(&mut goals, &mut rng);
    let specs = (0..n.min(free.len()))
        .map(|i| UavSpec {
            start: free[i],
            goal: goals[i],
            rank: (rng.next() % 3) as u32,
            ticks_per_cell: 2 + (rng.next() % 5) as u32,
        })
        .collect();
    (room, obstacles.to_vec(), specs)
}

/// How a run ended, per UAV.
#[derive(Debug, Default)]
struct Outcome {
    uavs: usize,
    arrived: usize,
    stuck: [usize; 4],
    /// Neither arrived nor stuck: still committing to moves when the run ended.
    moving_on: usize,
}

/// Runs a scenario for at most `max_ticks` (the invariants are checked by every tick) and
/// checks that no UAV hangs silently: one that has not committed to a move for
/// `stuck_after` turns says it is stuck.
fn run_and_check(room: Room, obstacles: &[Cell], specs: &[UavSpec], max_ticks: u64) -> Outcome {
    run_and_check_in(room, obstacles, specs, max_ticks, false)
}

/// [`run_and_check`], in continuous motion when `continuous`.
fn run_and_check_in(room: Room, obstacles: &[Cell], specs: &[UavSpec], max_ticks: u64, continuous: bool) -> Outcome {
    let policy = PolicyParams::default();
    let mut sim = Sim::with_specs(room, obstacles, specs, policy.clone());
    if continuous {
        sim = sim.continuous();
    }
    sim.run_until(max_ticks, Sim::all_arrived);
    let turn_ticks = (policy.turn_time / DT) as u64;
    let silent_bound = (policy.stuck_after as u64 + 1) * (turn_ticks + 1) + 8;
    let mut outcome = Outcome { uavs: specs.len(), ..Outcome::default() };
    for (f, spec) in sim.flyers.iter().zip(specs) {
        let s = f.coord.stats();
        assert_eq!(s.path[0], spec.start);
        assert!(s.path.windows(2).all(|w| w[0].manhattan(w[1]) == 1));
        assert_eq!(s.moves as usize, s.path.len() - 1);
        let last_commit = f.events.iter().rev().find(|(_, e)| matches!(e, CoordEvent::Committed(_))).map_or(0, |e| e.0);
        match (f.intent.mode, s.stuck) {
            (Mode::Arrived, _) => {
                assert_eq!(s.path.last(), Some(&spec.goal));
                assert!(s.arrival_time.is_some());
                outcome.arrived += 1;
            }
            (_, Some(reason)) => outcome.stuck[reason as usize] += 1,
            (_, None) => {
                assert!(
                    sim.tick - last_commit <= silent_bound,
                    "no commit since tick {last_commit} of {}, not stuck",
                    sim.tick
                );
                outcome.moving_on += 1;
            }
        }
    }
    outcome
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 96, rng_seed: RngSeed::Fixed(0x5eed), failure_persistence: None, ..ProptestConfig::default()
    })]
    /// Random rooms, obstacles, starts, goals, ranks and speeds, 2–6 UAVs.
    #[test]
    fn random_scenarios_never_break_the_invariants(
        size in (3_u32..=6, 3_u32..=6, 1_u32..=3), n in 2_usize..=6, density in 0.0..0.2_f64, seed in any::<u64>()
    ) {
        let (room, obstacles, specs) = random_scenario([size.0, size.1, size.2], n, density, seed);
        run_and_check(room, &obstacles, &specs, 600);
    }

    /// The same in continuous motion: held chains stay disjoint on every tick, every sphere
    /// stays inside its UAV's held cells, and no UAV hangs silently.
    #[test]
    fn random_scenarios_in_continuous_motion_never_break_the_invariants(
        size in (3_u32..=6, 3_u32..=6, 1_u32..=3), n in 2_usize..=6, density in 0.0..0.2_f64, seed in any::<u64>()
    ) {
        let (room, obstacles, specs) = random_scenario([size.0, size.1, size.2], n, density, seed);
        run_and_check_in(room, &obstacles, &specs, 600, true);
    }
}

/// Continuous motion flies the same rules: in a 12-cell cube with 5 UAVs every UAV arrives in
/// about as many runs as in stop motion.
#[test]
fn continuous_motion_arrives_as_often_as_stop_motion() {
    let mut rng = SplitMix(77);
    let (mut stop, mut continuous) = (0, 0);
    for _ in 0..20 {
        let (room, obstacles, specs) = random_scenario([12, 12, 12], 5, 0.05, rng.next());
        let policy = PolicyParams::default();
        let mut a = Sim::with_specs(room, &obstacles, &specs, policy.clone());
        let mut b = Sim::with_specs(room, &obstacles, &specs, policy).continuous();
        stop += a.run_until(4000, Sim::all_arrived).is_some() as u32;
        continuous += b.run_until(4000, Sim::all_arrived).is_some() as u32;
    }
    eprintln!("all arrived in {stop} of 20 runs in stop motion, {continuous} in continuous motion");
    assert!(continuous + 1 >= stop && continuous >= 15, "{continuous} against {stop}");
}

/// A seeded sweep that reports how the paper's rules fare: how many UAVs arrive, how many
/// report which failure, in small rooms and in a 12-cell cube (the paper's room size) with
/// 5 UAVs and random obstacles.
#[test]
fn random_scenarios_outcomes() {
    let mut rng = SplitMix(2024);
    for (name, runs, sizes, uavs, max_ticks) in
        [("small", 300, (3, 8, 1, 4), (2, 6), 1200), ("12^3 room, 5 UAVs", 40, (12, 12, 12, 12), (5, 5), 4000)]
    {
        let mut total = Outcome::default();
        let mut all_arrived = 0;
        for _ in 0..runs {
            let mut draw = |lo: u64, hi: u64| lo + rng.below(hi - lo + 1);
            let size = [draw(sizes.0, sizes.1), draw(sizes.0, sizes.1), draw(sizes.2, sizes.3)].map(|s| s as u32);
            let n = draw(uavs.0, uavs.1) as usize;
            let density = draw(0, 15) as f64 / 100.0;
            let (room, obstacles, specs) = random_scenario(size, n, density, rng.next());
            let o = run_and_check(room, &obstacles, &specs, max_ticks);
            all_arrived += usize::from(o.arrived == o.uavs);
            total.uavs += o.uavs;
            total.arrived += o.arrived;
            total.moving_on += o.moving_on;
            (0..4).for_each(|r| total.stuck[r] += o.stuck[r]);
        }
        eprintln!(
            "{name}: {runs} runs, all arrived in {all_arrived}; UAVs {} arrived {} ({:.1} %), \
             stuck [obstacle, out of room, no progress, no path] {:?}, still moving {}",
            total.uavs,
            total.arrived,
            100.0 * total.arrived as f64 / total.uavs as f64,
            total.stuck,
            total.moving_on
        );
        assert!(total.arrived * 2 > total.uavs, "{name}: fewer than half the UAVs arrive");
    }
}

/// The report's x_d = [x + 1, y, z] in its two readings: with x the goal (the default) the
/// stalemate rule picks goal + e1; with x the UAV's own position (`temporary_goal =
/// "position"`) it picks a sidestep, the waiting UAV's cell + e1.
#[test]
fn the_two_readings_of_the_temporary_goal() {
    use swarm_common::params::TemporaryGoal;
    let room = Room { size: [4, 4, 1], cell: 1.0 };
    // UAV 1 waits at [0,1,0] for its goal [0,2,0], which UAV 0 holds for good.
    let (start, goal) = (c(0, 1, 0), c(0, 2, 0));
    for (reading, expected) in [(TemporaryGoal::Goal, c(1, 2, 0)), (TemporaryGoal::Position, c(1, 1, 0))] {
        let policy = PolicyParams { temporary_goal: reading, ..PolicyParams::default() };
        let mut sim = Sim::new(room, &[], &[(goal, goal), (start, goal)], policy);
        sim.run_until((12.0 / DT) as u64, |_| false);
        let first = sim.flyers[1].events.iter().find_map(|(_, e)| match e {
            CoordEvent::TemporaryGoal { goal } => Some(*goal),
            _ => None,
        });
        assert_eq!(first, Some(expected), "{reading:?}");
        assert_temporary_goal_lasts_one_move(&sim.flyers[1].events);
    }
}
