//! Every scenario shipped in `scenarios/` parses, validates and has the shape its comments
//! describe.

use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;

use nalgebra::Matrix3;
use swarm_common::geometry::orthogonality_error;
use swarm_common::grid::{Cell, Occupancy};
use swarm_common::params::{ControllerGains, PolicyParams, SensingParams, SimParams, VehicleParams};
use swarm_common::scenario::Scenario;

fn scenarios_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

fn load_all() -> BTreeMap<String, Scenario> {
    let mut all = BTreeMap::new();
    for entry in std::fs::read_dir(scenarios_dir()).expect("the scenarios directory exists") {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            eprintln!(
                "{stem}: name {:?}, room {:?} × {} m, {} obstacle boxes ({} cells), {} UAVs",
                s.name,
                s.room.size,
                s.room.cell,
                s.obstacle_boxes.len(),
                s.room.cell_count() - s.obstacles.free_count(),
                s.uav_count()
            );
            assert_eq!(s.name, stem, "a scenario is named after its file");
            all.insert(stem, s);
        }
    }
    all
}

fn scenario(name: &str) -> Scenario {
    Scenario::load(&scenarios_dir().join(format!("{name}.toml"))).unwrap()
}

/// Free cells reachable from `from` through face neighbours.
fn reachable(obstacles: &Occupancy, from: Cell) -> usize {
    let mut seen = vec![false; obstacles.room().cell_count()];
    let mut queue = VecDeque::from([from]);
    seen[obstacles.room().index(from).unwrap()] = true;
    let mut count = 0;
    while let Some(c) = queue.pop_front() {
        count += 1;
        for n in c.neighbours6() {
            if obstacles.is_free(n) && !std::mem::replace(&mut seen[obstacles.room().index(n).unwrap()], true) {
                queue.push_back(n);
            }
        }
    }
    count
}

#[test]
fn every_shipped_scenario_loads() {
    let all = load_all();
    for name in ["paper", "crossing", "narrow_gap", "goal_swap", "lee_recovery", "corridor_swap", "swarm_1000"] {
        assert!(all.contains_key(name), "scenarios/{name}.toml is missing");
    }
    for s in all.values() {
        assert_eq!(reachable(&s.obstacles, s.uavs[0].start), s.obstacles.free_count(), "{}: connected", s.name);
        assert!(s.notes.is_empty(), "{}: a shipped scenario loads as written: {:?}", s.name, s.notes);
    }
}

#[test]
fn swarm_1000_is_a_thousand_uavs_in_a_100_by_100_by_20_room_a_tenth_obstacles() {
    let s = scenario("swarm_1000");
    assert_eq!((s.room.size, s.room.cell, s.uav_count(), s.obstacle_density), ([100, 100, 20], 1.0, 1000, Some(0.1)));
    let blocked = s.room.cell_count() - s.obstacles.free_count();
    eprintln!("swarm_1000: {blocked} of {} cells blocked", s.room.cell_count());
    // 20 000 drawn, plus the pockets they cut off.
    assert!((20_000..21_000).contains(&blocked), "{blocked} cells blocked");
    assert_eq!((s.sim.dt, s.sim.control_hz), (0.001, 100.0), "1 kHz physics, 100 Hz control");
}

#[test]
fn paper_is_five_random_uavs_in_the_paper_room_with_paper_defaults() {
    let s = scenario("paper");
    assert_eq!((s.seed, s.room.size, s.room.cell, s.obstacle_boxes.len(), s.uav_count()), (7, [12; 3], 1.0, 2, 5));
    assert_eq!(
        (s.vehicle, s.controller, s.sim, s.sensing, s.policy),
        (
            VehicleParams::default(),
            // Still air, exact states: the paper's controller, no integral, no filter.
            ControllerGains {
                integral: Some(false),
                velocity_filter: Some(0.0),
                limit_yaw: Some(false),
                ..ControllerGains::default()
            },
            SimParams::default(),
            SensingParams::default(),
            PolicyParams::default()
        )
    );
    eprintln!("paper draw: {:?}", s.uavs.iter().map(|u| (u.start, u.goal)).collect::<Vec<_>>());
}

#[test]
fn crossing_paths_are_straight_and_meet_in_the_middle() {
    let s = scenario("crossing");
    assert_eq!(s.uav_count(), 4);
    let axis_of = |u: &swarm_common::scenario::UavSetup| {
        let d = u.goal.delta(u.start);
        let moving: Vec<usize> = (0..3).filter(|&a| d[a] != 0).collect();
        assert_eq!(moving.len(), 1, "uav {} flies a straight line", u.id);
        moving[0]
    };
    let on_segment = |u: &swarm_common::scenario::UavSetup, c: Cell| {
        (0..3).all(|a| c.0[a] >= u.start.0[a].min(u.goal.0[a]) && c.0[a] <= u.start.0[a].max(u.goal.0[a]))
    };
    let mut crossings = 0;
    for a in &s.uavs {
        for b in &s.uavs {
            if axis_of(a) == 0 && axis_of(b) == 1 {
                let meet = Cell::new(b.start.0[0], a.start.0[1], a.start.0[2]);
                assert!(on_segment(a, meet) && on_segment(b, meet), "uav {} and {} cross", a.id, b.id);
                assert!([4, 5].contains(&meet.0[0]) && [4, 5].contains(&meet.0[1]), "in the middle: {meet}");
                crossings += 1;
            }
        }
    }
    assert_eq!(crossings, 4);
}

#[test]
fn narrow_gap_has_one_opening_that_both_uavs_must_pass() {
    let s = scenario("narrow_gap");
    let wall_x = 4;
    let openings: Vec<Cell> = s.room.cells().filter(|c| c.0[0] == wall_x && s.obstacles.is_free(*c)).collect();
    assert_eq!(openings, vec![Cell::new(4, 3, 1)]);
    assert_eq!(s.uav_count(), 2);
    for u in &s.uavs {
        assert!(u.start.0[0] < wall_x && u.goal.0[0] > wall_x, "uav {} crosses the wall", u.id);
        assert_eq!(u.start.manhattan(openings[0]), 4, "both reach the gap together");
    }
}

#[test]
fn goal_swap_is_two_adjacent_uavs_on_each_others_goals() {
    let s = scenario("goal_swap");
    let [a, b] = [s.uavs[0], s.uavs[1]];
    assert_eq!(s.uav_count(), 2);
    assert_eq!((a.start, b.start), (b.goal, a.goal));
    assert_eq!(a.start.manhattan(b.start), 1);
    for u in [a, b] {
        assert!(s.obstacles.is_free(u.goal.step(0, 1)), "the temporary goal goal + e1 is usable");
    }
}

#[test]
fn lee_recovery_is_lee_2010_case_ii_in_z_up_form() {
    let s = scenario("lee_recovery");
    assert_eq!(s.uav_count(), 1);
    let u = s.uavs[0];
    assert_eq!(u.start, u.goal);
    let lee = ControllerGains::lee2010(s.vehicle.mass);
    for (got, want) in [(s.controller.kx, lee.kx), (s.controller.kv, lee.kv), (s.controller.k_r, lee.k_r)]
        .into_iter()
        .chain([(s.controller.k_omega, lee.k_omega)])
    {
        assert!((got - want).abs() < 1e-12, "gain {got} ≠ Lee's {want}");
    }
    assert_eq!(s.controller.heading, [1.0, 0.0, 0.0]);
    assert_eq!(s.vehicle.max_rotor_thrust, Some(f64::INFINITY));
    assert!(s.vehicle.reversible_rotors, "upside down, only reversed rotors give a moment");
    assert!(s.notes.is_empty(), "the attitude is written in full: {:?}", s.notes);
    let r0_z_down = Matrix3::new(1.0, 0.0, 0.0, 0.0, -0.9995, -0.0314, 0.0, 0.0314, -0.9995);
    let d = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, -1.0, -1.0));
    let published = d * r0_z_down * d;
    let r = u.initial.r;
    let off = (r - published).abs().max();
    eprintln!("lee R0: max |R − D R0 D| = {off:e}, ‖RᵀR − I‖ = {:e}", orthogonality_error(&r));
    assert!(off < 1e-5 && orthogonality_error(&r) < 1e-15);
    assert!(r[(2, 2)] < -0.999, "b3 points down: upside down");
    let x = u.initial.x;
    let extent = s.room.extent();
    let (below, above) = (x.z, extent.z - x.z);
    let side = [x.x, extent.x - x.x, x.y, extent.y - x.y].into_iter().fold(f64::INFINITY, f64::min);
    eprintln!("lee room margins: {below} m below, {above} m above, {side} m to the nearest side wall");
    assert!(below >= 20.0 && above >= 20.0 && side >= 12.0);
}
