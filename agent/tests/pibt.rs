//! The PIBT policy (docs/coordination.md §10) in the discrete multi-UAV simulator shared with
//! `coordination.rs`: every tick checks that no two UAVs hold one cell, none swap and none
//! holds an obstacle; the runs check that every UAV ends on its goal at the same time.

use nalgebra::Vector3;
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use swarm_agent::coordination::{CoordEvent, CoordInput, Coordinator, NeighbourView};
use swarm_agent::local_map::LocalMap;
use swarm_agent::motion::{Limits, Motion};
use swarm_agent::prediction::NeighbourTracker;
use swarm_common::graph::{biconnectivity, Biconnectivity};
use swarm_common::grid::{Cell, Occupancy, Room};
use swarm_common::intent::{Intent, Mode};
use swarm_common::params::{PolicyKind, PolicyParams};

include!("support/discrete.rs");

fn pibt() -> PolicyParams {
    PolicyParams { kind: PolicyKind::Pibt, ..PolicyParams::default() }
}

fn pibt_swap() -> PolicyParams {
    PolicyParams { kind: PolicyKind::PibtSwap, ..PolicyParams::default() }
}

/// Runs until every UAV is on its goal at once; panics with the state of each UAV otherwise.
fn solve(name: &str, room: Room, obstacles: &[Cell], specs: &[UavSpec], max_ticks: u64) -> Sim {
    let mut sim = Sim::with_specs(room, obstacles, specs, pibt());
    let done = sim.run_until(max_ticks, Sim::all_arrived);
    if done.is_none() {
        sim.report(name);
        panic!("{name}: not every UAV on its goal after {max_ticks} ticks");
    }
    sim
}

fn specs(pairs: &[(Cell, Cell)], ticks_per_cell: u32) -> Vec<UavSpec> {
    pairs.iter().map(|&(start, goal)| UavSpec { start, goal, rank: 0, ticks_per_cell }).collect()
}

#[test]
fn two_uavs_on_each_others_goals_swap_places_one_stepping_aside() {
    let (a, b) = (c(5, 5, 5), c(6, 5, 5));
    let sim = solve("swap", open_room(), &[], &specs(&[(a, b), (b, a)], 4), 2000);
    for (f, goal) in sim.flyers.iter().zip([b, a]) {
        let path = &f.coord.stats().path;
        assert!(path.windows(2).all(|w| w[0].manhattan(w[1]) == 1), "{path:?}");
        assert_eq!(path.last(), Some(&goal));
    }
    // They cannot pass through each other: one steps aside, off the line between the two
    // cells, and the other comes straight on.
    let moves: Vec<u32> = sim.flyers.iter().map(|f| f.coord.stats().moves).collect();
    let line = |x: &Cell| x.0[1] == 5 && x.0[2] == 5;
    assert!(sim.flyers.iter().any(|f| !f.coord.stats().path.iter().all(line)), "nobody stepped aside");
    assert!(moves.iter().all(|&m| m >= 1) && moves.iter().sum::<u32>() >= 4, "moves {moves:?}");
}

#[test]
fn head_on_in_a_two_cell_wide_corridor() {
    let room = Room { size: [10, 2, 1], cell: 1.0 };
    for (a, b) in [(c(0, 0, 0), c(9, 0, 0)), (c(0, 0, 0), c(9, 1, 0)), (c(0, 1, 0), c(9, 1, 0))] {
        solve("corridor", room, &[], &specs(&[(a, b), (b, a)], 4), 4000);
    }
}

/// A UAV whose goal an arrived UAV sits on pushes it off (priority inheritance), and the
/// pushed UAV comes back: the paper's rules wait there for good when goal + e1 is taken.
#[test]
fn an_arrived_uav_on_the_way_is_pushed_off_its_goal_and_returns() {
    let room = Room { size: [5, 3, 1], cell: 1.0 };
    // UAV 0 sits on its goal [2,1,0] in the middle; UAV 1 must pass through it to [4,1,0]
    // (the rest of the middle column is blocked).
    let obstacles = [c(2, 0, 0), c(2, 2, 0)];
    let pairs = [(c(2, 1, 0), c(2, 1, 0)), (c(0, 1, 0), c(4, 1, 0))];
    let sim = solve("pushed off", room, &obstacles, &specs(&pairs, 4), 4000);
    let first = &sim.flyers[0];
    assert!(first.coord.stats().moves >= 2, "UAV 0 never left its goal: {:?}", first.coord.stats().path);
    assert!(first.events.iter().any(|(_, e)| *e == CoordEvent::ArrivedAtGoal), "UAV 0 came back");
}

/// Three UAVs in a ring of four cells each want the cell ahead: one free cell lets them turn.
#[test]
fn a_rotation_through_the_one_free_cell_of_a_ring() {
    let room = Room { size: [2, 2, 1], cell: 1.0 };
    let ring = [c(0, 0, 0), c(1, 0, 0), c(1, 1, 0), c(0, 1, 0)];
    let pairs: Vec<(Cell, Cell)> = (0..3).map(|i| (ring[i], ring[(i + 2) % 4])).collect();
    solve("ring", room, &[], &specs(&pairs, 4), 8000);
}

/// A random room whose free cells are biconnected, with `n` UAVs on distinct starts and goals.
fn biconnected_scenario(
    size: [u32; 3],
    share: f64,
    density: f64,
    equal_speeds: bool,
    seed: u64,
) -> Option<(Room, Vec<Cell>, Vec<UavSpec>)> {
    scenario(size, share, density, equal_speeds, seed, |b| b == Biconnectivity::Biconnected)
}

/// A random room whose free cells are connected, with cut cells or without.
fn connected_scenario(size: [u32; 3], share: f64, density: f64, seed: u64) -> Option<(Room, Vec<Cell>, Vec<UavSpec>)> {
    scenario(size, share, density, true, seed, |b| {
        matches!(b, Biconnectivity::Biconnected | Biconnectivity::CutCells { .. })
    })
}

fn scenario(
    size: [u32; 3],
    share: f64,
    density: f64,
    equal_speeds: bool,
    seed: u64,
    accept: impl Fn(Biconnectivity) -> bool,
) -> Option<(Room, Vec<Cell>, Vec<UavSpec>)> {
    let room = Room { size, cell: 1.0 };
    let mut rng = SplitMix(seed);
    let mut cells: Vec<Cell> = room.cells().collect();
    shuffle(&mut cells, &mut rng);
    let obstacle_count = (room.cell_count() as f64 * density) as usize;
    let (obstacles, free) = cells.split_at(obstacle_count);
    let mut map = Occupancy::empty(room);
    obstacles.iter().for_each(|&o| map.block(o));
    if !accept(biconnectivity(&map)) {
        return None;
    }
    let n = ((free.len() as f64 * share) as usize).max(1);
    let mut goals = free.to_vec();
    shuffle(&mut goals, &mut rng);
    let specs = (0..n)
        .map(|i| UavSpec {
            start: free[i],
            goal: goals[i],
            rank: 0,
            ticks_per_cell: if equal_speeds { 4 } else { 2 + (rng.next() % 5) as u32 },
        })
        .collect();
    Some((room, obstacles.to_vec(), specs))
}

/// Runs one random scenario until every UAV is on its goal at once or `bound` ticks pass:
/// whether they were all on their goals at once, and whether each reached its goal at least
/// once (PIBT's guarantee).
fn run_random(room: Room, obstacles: &[Cell], specs: &[UavSpec]) -> (bool, bool, Sim) {
    run_random_in(Sim::with_specs(room, obstacles, specs, pibt()), specs)
}

fn run_random_in(sim: Sim, specs: &[UavSpec]) -> (bool, bool, Sim) {
    run_random_for(sim, 400 * specs.len() as u64 + 2000)
}

fn run_random_for(mut sim: Sim, bound: u64) -> (bool, bool, Sim) {
    let together = sim.run_until(bound, Sim::all_arrived).is_some();
    // A UAV that starts on its goal has reached it only if it is still there, never having
    // left, or came back to it.
    let each = sim.flyers.iter().all(|f| {
        let never_left = f.coord.stats().moves == 0 && f.intent.occupied == f.coord.goal();
        never_left || f.events.iter().any(|(_, e)| *e == CoordEvent::ArrivedAtGoal)
    });
    (together, each, sim)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 2000, rng_seed: RngSeed::Fixed(0x9b17), failure_persistence: None,
        max_global_rejects: 100_000, ..ProptestConfig::default()
    })]
    /// Random biconnected rooms, up to 30 % of the free cells with a UAV, equal or random
    /// speeds: every UAV reaches its goal, and no tick breaks the invariants (checked by the
    /// simulator every tick).
    #[test]
    fn every_uav_reaches_its_goal_in_random_biconnected_rooms(
        size in (2_u32..=6, 2_u32..=6, 1_u32..=3),
        share in 0.05..0.3_f64,
        density in 0.0..0.25_f64,
        equal_speeds in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let scenario = biconnected_scenario([size.0, size.1, size.2], share, density, equal_speeds, seed);
        prop_assume!(scenario.is_some());
        let (room, obstacles, specs) = scenario.unwrap();
        let (_, each, sim) = run_random(room, &obstacles, &specs);
        if !each {
            sim.report("random");
        }
        prop_assert!(each, "{} UAVs in {:?} with {} obstacles: some UAV never reached its goal in {} ticks",
            specs.len(), room.size, obstacles.len(), sim.tick);
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 300, rng_seed: RngSeed::Fixed(0xc0a7), failure_persistence: None,
        max_global_rejects: 100_000, ..ProptestConfig::default()
    })]
    /// The same rooms in continuous motion: every UAV reaches its goal, held chains stay
    /// disjoint and every sphere stays inside its held cells on every tick.
    #[test]
    fn every_uav_reaches_its_goal_in_continuous_motion(
        size in (2_u32..=6, 2_u32..=6, 1_u32..=3),
        share in 0.05..0.3_f64,
        density in 0.0..0.25_f64,
        seed in any::<u64>(),
    ) {
        let scenario = biconnected_scenario([size.0, size.1, size.2], share, density, true, seed);
        prop_assume!(scenario.is_some());
        let (room, obstacles, specs) = scenario.unwrap();
        let (_, each, sim) = run_random_in(Sim::with_specs(room, &obstacles, &specs, pibt()).continuous(), &specs);
        if !each {
            sim.report("random continuous");
        }
        prop_assert!(each, "{} UAVs in {:?} with {} obstacles: some UAV never reached its goal in {} ticks",
            specs.len(), room.size, obstacles.len(), sim.tick);
    }
}

/// The same kind of rooms, 2000 seeded draws: how often every UAV is on its goal at the same
/// time, which PIBT does not guarantee (a UAV on its goal can be pushed off it again).
#[test]
fn all_uavs_on_their_goals_at_once_in_most_random_biconnected_rooms() {
    let mut rng = SplitMix(0x5ca1e);
    let (mut runs, mut together, mut each) = (0, 0, 0);
    let mut failures = Vec::new();
    while runs < 2000 {
        let size = [2 + rng.below(5) as u32, 2 + rng.below(5) as u32, 1 + rng.below(3) as u32];
        let share = 0.05 + 0.25 * (rng.below(1000) as f64 / 1000.0);
        let density = 0.25 * (rng.below(1000) as f64 / 1000.0);
        let seed = rng.next();
        let Some((room, obstacles, specs)) = biconnected_scenario(size, share, density, seed % 2 == 0, seed) else {
            continue;
        };
        runs += 1;
        let (t, e, _) = run_random(room, &obstacles, &specs);
        together += t as u32;
        each += e as u32;
        if !t {
            failures.push((size, specs.len(), obstacles.len()));
        }
    }
    eprintln!("{runs} runs: all on their goals at once in {together}, each reached its goal in {each}; not at once: {failures:?}");
    assert_eq!(each, runs);
    assert!(together as f64 >= 0.99 * runs as f64, "only {together} of {runs}");
}

/// Late intents: one neighbour view in three carries the intent of two ticks before, as a late
/// command leaves it. Such a view cannot tell what the neighbour has proposed since, so the
/// commit check waits for a fresh one: in 300 random rooms no tick breaks the invariants (no
/// two UAVs hold one cell, none swap; checked by the simulator every tick), and every UAV
/// still reaches its goal.
#[test]
fn late_intents_hold_a_commit_back_and_never_let_two_uavs_claim_one_cell() {
    let mut rng = SplitMix(0x1a7e);
    let (mut runs, mut each, mut stale_views) = (0, 0, 0);
    while runs < 300 {
        let size = [2 + rng.below(5) as u32, 2 + rng.below(5) as u32, 1 + rng.below(3) as u32];
        let share = 0.1 + 0.2 * (rng.below(1000) as f64 / 1000.0);
        let density = 0.25 * (rng.below(1000) as f64 / 1000.0);
        let seed = rng.next();
        let Some((room, obstacles, specs)) = biconnected_scenario(size, share, density, true, seed) else {
            continue;
        };
        runs += 1;
        let sim = Sim::with_specs(room, &obstacles, &specs, pibt()).with_stale_views(3);
        // A commit waits for a tick on which every neighbour's view is fresh: more time.
        let (_, e, sim) = run_random_for(sim, 4 * (400 * specs.len() as u64 + 2000));
        if !e {
            sim.report("late intents");
        }
        each += e as u32;
        stale_views += sim.stale_views;
    }
    eprintln!("{runs} runs, {stale_views} late neighbour views; each reached its goal in {each}");
    assert!(stale_views > 1000, "only {stale_views} late views");
    assert_eq!(each, runs);
}

/// Random rooms whose free cells are connected but need not be biconnected (the rooms PIBT
/// promises nothing for), a quarter to half of them with a UAV, stop and continuous motion:
/// under `pibt_swap`, `pibt_make_way` and `pibt_group` no tick breaks the invariants (no two UAVs hold one
/// cell, none swap, none holds an obstacle, every sphere inside its held cells; checked by the
/// simulator every tick), and on the same rooms each gets every UAV onto its goal at once at
/// least as often as the policy it extends.
#[test]
fn pibt_swap_make_way_and_group_keep_the_invariants_in_crowded_rooms_with_cut_cells_and_finish_no_fewer_than_pibt() {
    let mut rng = SplitMix(0x5a4b);
    let (mut runs, mut plain, mut swapping, mut making_way, mut grouping) = (0_u32, 0_u32, 0_u32, 0_u32, 0_u32);
    while runs < 200 {
        let size = [2 + rng.below(4) as u32, 2 + rng.below(4) as u32, 1 + rng.below(2) as u32];
        let share = 0.25 + 0.25 * (rng.below(1000) as f64 / 1000.0);
        let density = 0.3 * (rng.below(1000) as f64 / 1000.0);
        let seed = rng.next();
        let Some((room, obstacles, specs)) = connected_scenario(size, share, density, seed) else {
            continue;
        };
        runs += 1;
        let bound = 200 * specs.len() as u64 + 1000;
        let sim = |policy: PolicyParams| {
            let sim = Sim::with_specs(room, &obstacles, &specs, policy);
            if runs % 2 == 0 {
                sim.continuous()
            } else {
                sim
            }
        };
        plain += run_random_for(sim(pibt()), bound).0 as u32;
        swapping += run_random_for(sim(pibt_swap()), bound).0 as u32;
        making_way += run_random_for(sim(pibt_make_way()), bound).0 as u32;
        grouping += run_random_for(sim(pibt_group()), bound).0 as u32;
    }
    eprintln!(
        "{runs} crowded rooms with cut cells: all on their goals at once under pibt in {plain}, under pibt_swap in \
         {swapping}, under pibt_make_way in {making_way}, under pibt_group in {grouping}"
    );
    assert!(swapping >= plain, "pibt_swap {swapping} against pibt {plain}");
    assert!(making_way >= swapping, "pibt_make_way {making_way} against pibt_swap {swapping}");
    assert!(grouping >= making_way, "pibt_group {grouping} against pibt_make_way {making_way}");
    // Measured: pibt 191, pibt_swap 195, pibt_make_way 198, pibt_group 199 of 200.
    assert!(f64::from(swapping) >= 0.93 * f64::from(runs), "pibt_swap finished only {swapping} of {runs}");
    assert!(f64::from(making_way) >= 0.97 * f64::from(runs), "pibt_make_way finished only {making_way} of {runs}");
}

fn pibt_make_way() -> PolicyParams {
    PolicyParams { kind: PolicyKind::PibtMakeWay, ..PolicyParams::default() }
}

fn pibt_group() -> PolicyParams {
    PolicyParams { kind: PolicyKind::PibtGroup, ..PolicyParams::default() }
}

/// The room of `scenarios/dead_end.toml`: a dead-end corridor along y = 1 from x = 0 to 3,
/// opening into the 2 × 3 cells at x = 4, 5.
fn dead_end_room() -> (Room, Vec<Cell>) {
    let room = Room { size: [6, 3, 1], cell: 1.0 };
    (room, (0..4).flat_map(|x| [c(x, 0, 0), c(x, 2, 0)]).collect())
}

/// Two goals one behind the other at the end of a dead end, the UAV of the outer one there
/// first: the other must get past it. Under `pibt_swap` the two take turns for ever (the one
/// coming in pushes the first deeper, onto its own goal, then the swap backs them out again);
/// under `pibt_make_way` the first leaves the corridor until the other has passed, then comes
/// back.
#[test]
fn stacked_goals_in_a_dead_end_are_filled_from_the_far_end_under_pibt_make_way() {
    let (room, obstacles) = dead_end_room();
    let pairs = [(c(2, 1, 0), c(1, 1, 0)), (c(5, 0, 0), c(0, 1, 0))];
    for ticks_per_cell in [4, 7] {
        let specs = specs(&pairs, ticks_per_cell);
        let mut swap = Sim::with_specs(room, &obstacles, &specs, pibt_swap());
        assert!(swap.run_until(4000, Sim::all_arrived).is_none(), "pibt_swap solved the stacked dead end");
        let mut sim = Sim::with_specs(room, &obstacles, &specs, pibt_make_way());
        if sim.run_until(4000, Sim::all_arrived).is_none() {
            sim.report("stacked dead end");
            panic!("pibt_make_way: not every UAV on its goal");
        }
        let first = &sim.flyers[0].coord.stats().path;
        assert!(first.iter().any(|x| x.0[0] >= 4), "UAV 0 left the corridor: {first:?}");
    }
}

/// Three goals one behind the other in the dead end, the two outer ones' UAVs there first (the
/// outermost on its goal, the next on its own): each in turn makes way for the one whose goal
/// lies deeper, and the end fills from the far cell.
#[test]
fn three_stacked_goals_in_a_dead_end_fill_from_the_far_end_under_pibt_make_way() {
    let (room, obstacles) = dead_end_room();
    let pairs = [(c(2, 1, 0), c(2, 1, 0)), (c(1, 1, 0), c(1, 1, 0)), (c(5, 0, 0), c(0, 1, 0))];
    for ticks_per_cell in [4, 7] {
        let specs = specs(&pairs, ticks_per_cell);
        let mut swap = Sim::with_specs(room, &obstacles, &specs, pibt_swap());
        assert!(swap.run_until(6000, Sim::all_arrived).is_none(), "pibt_swap solved three stacked goals");
        let mut sim = Sim::with_specs(room, &obstacles, &specs, pibt_make_way());
        if sim.run_until(6000, Sim::all_arrived).is_none() {
            sim.report("three stacked");
            panic!("pibt_make_way: not every UAV on its goal");
        }
    }
}

/// Two UAVs whose goals are neighbouring cells, the pattern plain PIBT loses in dense rooms
/// (each pushing the other off its goal). In the open every PIBT policy gets both on their goals;
/// in a dead end (the outer goal's UAV there first) only `pibt_make_way` does. In a corridor one
/// cell wide between two side pockets, the UAV coming in from the far end must get past the other,
/// parked on its goal, to the goal beyond it: none does (docs/coordination.md §15 says so); the
/// simulator checks the invariants on every tick all the same.
#[test]
fn two_uavs_with_neighbouring_goals_in_the_open_in_a_dead_end_and_in_a_corridor() {
    let open = Room { size: [5, 5, 3], cell: 1.0 };
    let corridor = Room { size: [7, 2, 1], cell: 1.0 };
    let pockets: Vec<Cell> = [0, 2, 3, 4, 6].into_iter().map(|x| c(x, 1, 0)).collect();
    let (dead_end, walls) = dead_end_room();
    let all = [pibt(), pibt_swap(), pibt_make_way(), pibt_group()];
    let cases: [(&str, Room, &[Cell], [(Cell, Cell); 2], [bool; 4]); 4] = [
        ("open", open, &[], [(c(0, 2, 1), c(2, 2, 1)), (c(4, 2, 1), c(3, 2, 1))], [true; 4]),
        ("open, crossing", open, &[], [(c(1, 2, 1), c(3, 2, 1)), (c(4, 2, 1), c(2, 2, 1))], [true; 4]),
        (
            "dead end",
            dead_end,
            &walls,
            [(c(2, 1, 0), c(1, 1, 0)), (c(5, 0, 0), c(0, 1, 0))],
            [false, false, true, true],
        ),
        (
            "corridor",
            corridor,
            &pockets,
            [(c(6, 0, 0), c(3, 0, 0)), (c(0, 0, 0), c(4, 0, 0))],
            [false, false, false, true],
        ),
    ];
    for (name, room, obstacles, pairs, expected) in cases {
        for ticks_per_cell in [4, 7] {
            let specs = specs(&pairs, ticks_per_cell);
            let solved = all.clone().map(|policy| {
                let mut sim = Sim::with_specs(room, obstacles, &specs, policy);
                sim.run_until(4000, Sim::all_arrived).is_some()
            });
            assert_eq!(
                solved, expected,
                "{name}, {ticks_per_cell} ticks a cell: pibt, pibt_swap, pibt_make_way, pibt_group"
            );
        }
    }
}
