//! The scenario contract: defaults, and for every rejected value the key and reason the
//! message gives.

use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use super::*;
use crate::geometry::{orthogonality_error, so3_exp};

/// A valid UAV table to append to snippets that test something else.
const ONE_UAV: &str = "[[uav]]\nstart = [0, 0, 0]\ngoal = [11, 11, 5]\n";

fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml_str(text)
}

/// Parses `snippet` followed by [`ONE_UAV`].
fn with_uav(snippet: &str) -> Result<Scenario, ScenarioError> {
    parse(&format!("{snippet}\n{ONE_UAV}"))
}

/// Asserts that `result` is an `Invalid` error on `key` whose reason contains every fragment,
/// and that its message has the documented form.
#[track_caller]
fn assert_invalid(result: Result<Scenario, ScenarioError>, key: &str, fragments: &[&str]) {
    let error = result.expect_err("the scenario should be rejected");
    let message = error.to_string();
    eprintln!("{message}");
    match &error {
        ScenarioError::Invalid { key: k, reason } => {
            assert_eq!(k, key, "wrong key in: {message}");
            assert_eq!(message, format!("invalid scenario: `{key}`: {reason}"));
            for f in fragments {
                assert!(reason.contains(f), "reason lacks {f:?}: {message}");
            }
        }
        other => panic!("expected an Invalid error on `{key}`, got {other:?}"),
    }
}

/// Asserts a parse error whose message contains every fragment.
#[track_caller]
fn assert_parse_error(result: Result<Scenario, ScenarioError>, fragments: &[&str]) {
    let error = result.expect_err("the file should not parse");
    let message = error.to_string();
    eprintln!("{message}");
    assert!(matches!(error, ScenarioError::Parse(_)), "expected a parse error, got {error:?}");
    for f in fragments {
        assert!(message.contains(f), "message lacks {f:?}: {message}");
    }
}

#[test]
fn a_minimal_file_takes_the_paper_defaults() {
    let s = parse(ONE_UAV).unwrap();
    assert_eq!(s.name, "unnamed");
    assert_eq!(s.seed, 7);
    assert_eq!(s.room, Room { size: [12, 12, 12], cell: 1.0 });
    assert!(s.obstacle_boxes.is_empty());
    assert_eq!(s.obstacles.free_count(), 1728);
    assert_eq!(s.vehicle, VehicleParams::default());
    assert_eq!(
        s.controller,
        ControllerGains {
            integral: Some(false),
            velocity_filter: Some(0.0),
            limit_yaw: Some(false),
            ..ControllerGains::default()
        },
        "no air, exact estimates: no integral, no filter, yaw left to the rotors"
    );
    assert_eq!(s.sim, SimParams::default());
    assert_eq!(s.sensing, SensingParams::default());
    assert_eq!(s.policy, PolicyParams::default());
    assert_eq!(s.uav_count(), 1);
    let u = s.uavs[0];
    assert_eq!((u.id, u.start, u.goal), (0, Cell::new(0, 0, 0), Cell::new(11, 11, 5)));
    assert_eq!(u.initial, RigidBodyState::at_rest(Vector3::new(0.5, 0.5, 0.5)));
}

#[test]
fn the_spec_example_parses_with_every_table() {
    let text = r#"
        name = "paper"
        seed = 11
        [room]
        size = [10, 8, 6]
        cell = 1.5
        [[obstacle]]
        min = [3, 2, 0]
        max = [5, 7, 5]
        [[uav]]
        start = [0, 0, 0]
        goal = [9, 7, 5]
        [[uav]]
        start = [9, 7, 5]
        goal = [0, 0, 0]
        position = [14.0, 11.0, 8.5]
        velocity = [0.1, 0.0, -0.2]
        attitude = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
        angular_velocity = [0.0, 0.5, 0.0]
        [vehicle]
        mass = 2.0
        inertia = [0.02, 0.02, 0.04]
        arm = 0.2
        torque_coeff = 0.001
        radius = 0.4
        max_rotor_thrust = inf
        [controller]
        kx = 10.0
        kv = 8.0
        kR = 5.0
        kOmega = 1.0
        heading = [0.0, 1.0, 0.0]
        [sim]
        dt = 0.002
        control_hz = 50.0
        max_time = 100.0
        deadlock_time = 30.0
        arrive_tol = 0.1
        [sensing]
        range = 4.5
        [policy]
        kind = "paper"
        max_wait = 3
        turn_time = 0.5
        stuck_after = 7
    "#;
    let s = parse(text).unwrap();
    assert_eq!((s.name.as_str(), s.seed), ("paper", 11));
    assert_eq!(s.room, Room { size: [10, 8, 6], cell: 1.5 });
    assert_eq!(s.obstacle_boxes, vec![ObstacleBox { min: [3, 2, 0], max: [5, 7, 5] }]);
    assert_eq!(s.obstacles.free_count(), 480 - 2 * 5 * 5);
    assert!(s.obstacles.is_blocked(Cell::new(4, 6, 4)) && !s.obstacles.is_blocked(Cell::new(5, 6, 4)));
    assert_eq!(s.uavs[1].id, 1);
    let init = s.uavs[1].initial;
    assert_eq!(init.x, Vector3::new(14.0, 11.0, 8.5));
    assert_eq!(init.v, Vector3::new(0.1, 0.0, -0.2));
    assert!((init.r - Matrix3::identity()).norm() < 1e-15);
    assert_eq!(init.omega, Vector3::new(0.0, 0.5, 0.0));
    assert_eq!(s.vehicle.max_rotor_thrust, Some(f64::INFINITY));
    assert_eq!((s.controller.k_r, s.controller.k_omega), (5.0, 1.0));
    assert_eq!(s.sim.steps_per_tick(), 10);
    assert_eq!(s.sensing.range, 4.5);
    assert_eq!((s.policy.max_wait, s.policy.stuck_after), (3, 7));
}

#[test]
fn unknown_keys_are_parse_errors_naming_the_key_and_line() {
    assert_parse_error(parse(&format!("nmae = \"x\"\n{ONE_UAV}")), &["nmae", "line 1"]);
    assert_parse_error(with_uav("[vehicle]\nmass = 4.0\nmas = 4.0"), &["mas`", "line 3"]);
    assert_parse_error(with_uav("[room]\nsizes = [1, 2, 3]"), &["sizes", "line 2"]);
    assert_parse_error(with_uav("[[obstacle]]\nmin = [0, 0, 0]\nmax = [1, 1, 1]\nmaxx = 2"), &["maxx", "line 4"]);
    assert_parse_error(parse("[[uav]]\nstart = [0, 0, 0]\ngoal = [1, 0, 0]\nattitud = 1"), &["attitud", "line 4"]);
    assert_parse_error(parse("[random]\nuavs = 2\ncount = 3"), &["count", "line 3"]);
    assert_parse_error(with_uav("[controller]\nk_r = 3.0"), &["k_r", "line 2"]);
    assert_parse_error(with_uav("[sim]\nhz = 3.0"), &["hz", "line 2"]);
    assert_parse_error(with_uav("[sensing]\nradius = 3.0"), &["radius", "line 2"]);
    assert_parse_error(with_uav("[policy]\nwait = 3"), &["wait", "line 2"]);
    assert_parse_error(with_uav("[vehicles]\nmass = 3.0"), &["vehicles", "line 1"]);
}

#[test]
fn wrong_types_and_missing_keys_are_parse_errors() {
    assert_parse_error(parse("seed = -1\n[random]\nuavs = 2"), &["seed"]);
    assert_parse_error(with_uav("[policy]\nkind = \"greedy\""), &["greedy"]);
    assert_parse_error(parse("[[uav]]\nstart = [0, 0, 0]"), &["goal"]);
    assert_parse_error(with_uav("[[obstacle]]\nmin = [0, 0, 0]"), &["max"]);
    assert_parse_error(with_uav("[room]\nsize = [12, -1, 12]"), &["size", "-1"]);
}

#[test]
fn the_room_must_be_non_empty_and_bounded() {
    assert_invalid(with_uav("[room]\nsize = [12, 0, 12]"), "room.size", &["[12, 0, 12]", "at least 1 cell"]);
    assert_invalid(with_uav("[room]\nsize = [4097, 1, 1]"), "room.size", &["4097 cells along x", "4096"]);
    assert_invalid(with_uav("[room]\nsize = [4096, 4096, 2]"), "room.size", &["33554432 cells", "16777216"]);
    for bad in ["0.0", "-1.0", "nan", "inf"] {
        assert_invalid(with_uav(&format!("[room]\ncell = {bad}")), "room.cell", &["finite number > 0", "got"]);
    }
}

#[test]
fn obstacles_must_be_non_empty_boxes_inside_the_room() {
    let ok = "[[obstacle]]\nmin = [3, 2, 0]\nmax = [5, 10, 9]";
    let box_of = |min: &str, max: &str| format!("{ok}\n[[obstacle]]\nmin = {min}\nmax = {max}");
    assert_invalid(with_uav(&box_of("[1, 1, 1]", "[2, 1, 2]")), "obstacle[1].max", &["empty along y", "exclusive"]);
    assert_invalid(with_uav(&box_of("[1, 1, 4]", "[2, 2, 3]")), "obstacle[1].max", &["empty along z"]);
    assert_invalid(with_uav(&box_of("[-1, 1, 1]", "[2, 2, 2]")), "obstacle[1].min", &["outside the room along x"]);
    assert_invalid(with_uav(&box_of("[1, 1, 1]", "[2, 13, 2]")), "obstacle[1].max", &["outside", "along y", "≤ 12"]);
    assert_invalid(with_uav(&box_of("[20, 20, 20]", "[22, 22, 22]")), "obstacle[1].max", &["outside", "along x"]);
    let s = with_uav(&box_of("[1, 1, 1]", "[2, 3, 4]")).unwrap();
    assert_eq!(s.obstacles.free_count(), 1728 - 2 * 8 * 9 - 6);
    assert!(s.obstacles.is_blocked(Cell::new(1, 2, 3)) && !s.obstacles.is_blocked(Cell::new(1, 3, 3)));
}

#[test]
fn the_documented_example_message_is_produced_exactly() {
    let text = "[[obstacle]]\nmin = [3, 2, 0]\nmax = [5, 10, 9]\n\
                [[uav]]\nstart = [0, 0, 0]\ngoal = [1, 0, 0]\n\
                [[uav]]\nstart = [0, 1, 0]\ngoal = [1, 1, 0]\n\
                [[uav]]\nstart = [0, 2, 0]\ngoal = [3, 4, 5]\n";
    let message = parse(text).unwrap_err().to_string();
    assert_eq!(
        message,
        "invalid scenario: `uav[2].goal`: [3, 4, 5] is inside obstacle[0] (min [3, 2, 0], max [5, 10, 9])"
    );
}

fn uavs(pairs: &[([i32; 3], [i32; 3])]) -> String {
    pairs.iter().map(|(s, g)| format!("[[uav]]\nstart = {s:?}\ngoal = {g:?}\n")).collect()
}

#[test]
fn starts_and_goals_must_be_free_cells_of_the_room() {
    let wall = "[[obstacle]]\nmin = [3, 2, 0]\nmax = [5, 10, 9]\n";
    assert_invalid(
        parse(&uavs(&[([0, 0, 0], [1, 1, 1]), ([12, 0, 0], [2, 2, 2])])),
        "uav[1].start",
        &["[12, 0, 0]", "outside"],
    );
    assert_invalid(parse(&uavs(&[([0, 0, 0], [0, -1, 0])])), "uav[0].goal", &["[0, -1, 0] is outside the room"]);
    let inside = format!("{wall}{}", uavs(&[([4, 5, 8], [0, 0, 0])]));
    assert_invalid(parse(&inside), "uav[0].start", &["[4, 5, 8] is inside obstacle[0]"]);
}

#[test]
fn two_uavs_cannot_share_a_start_or_a_goal() {
    let shared_start = uavs(&[([0, 0, 0], [5, 5, 5]), ([1, 0, 0], [6, 5, 5]), ([0, 0, 0], [7, 5, 5])]);
    assert_invalid(parse(&shared_start), "uav[2].start", &["[0, 0, 0] is also the start of uav[0]"]);
    let shared_goal = uavs(&[([0, 0, 0], [5, 5, 5]), ([1, 0, 0], [5, 5, 5])]);
    assert_invalid(parse(&shared_goal), "uav[1].goal", &["[5, 5, 5] is also the goal of uav[0]"]);
}

#[test]
fn a_swap_of_starts_and_goals_and_a_hovering_uav_are_allowed() {
    let s = parse(&uavs(&[([1, 2, 1], [2, 2, 1]), ([2, 2, 1], [1, 2, 1]), ([5, 5, 5], [5, 5, 5])])).unwrap();
    assert_eq!(s.uavs[0].start, s.uavs[1].goal);
    assert_eq!(s.uavs[2].start, s.uavs[2].goal);
    assert_eq!(s.uavs.iter().map(|u| u.id).collect::<Vec<_>>(), vec![0, 1, 2]);
}

#[test]
fn exactly_one_source_of_uavs_must_be_given() {
    assert_invalid(parse(&format!("[random]\nuavs = 2\n{ONE_UAV}")), "random", &["both", "one or the other"]);
    assert_invalid(parse("uav = []\n[random]\nuavs = 2"), "random", &["both"]);
    assert_invalid(parse("name = \"empty\""), "uav", &["no UAVs"]);
    assert_invalid(parse("uav = []"), "uav", &["no UAVs"]);
    assert_invalid(parse("[random]\nuavs = 0"), "random.uavs", &["at least 1"]);
}

#[test]
fn random_obstacles_are_drawn_from_the_seed_on_top_of_the_boxes_and_leave_one_free_region() {
    let file = |seed: u64, density: &str| {
        format!(
            "seed = {seed}\n[room]\nsize = [9, 8, 3]\n[[obstacle]]\nmin = [0, 0, 0]\nmax = [2, 2, 3]\n\
             [random]\nuavs = 4\nobstacles = {density}\n"
        )
    };
    let s = parse(&file(3, "0.2")).unwrap();
    assert_eq!(s.obstacle_density, Some(0.2));
    let room = s.room;
    let blocked = room.cells().filter(|&c| s.obstacles.is_blocked(c)).count();
    // 43 drawn (round(0.2 × 216)), on top of the 12-cell box, some of them in it, plus pockets.
    assert!((43..=216).contains(&blocked), "{blocked} blocked");
    assert!(s.obstacle_boxes[0].cells().all(|c| s.obstacles.is_blocked(c)), "the box stays");
    // The same text gives the same room; another seed another one.
    assert_eq!(parse(&file(3, "0.2")).unwrap().obstacles, s.obstacles);
    assert_ne!(parse(&file(4, "0.2")).unwrap().obstacles, s.obstacles);
    // One 6-connected free region: filling pockets again changes nothing.
    let mut filled = s.obstacles.clone();
    random::keep_largest_free_region(&mut filled);
    assert_eq!(filled, s.obstacles);
    for u in &s.uavs {
        assert!(s.obstacles.is_free(u.start) && s.obstacles.is_free(u.goal));
    }
    // Without boxes it is the draw `random_obstacles` makes (which `launch batch` writes out).
    let plain = parse("seed = 5\n[room]\nsize = [9, 8, 3]\n[random]\nuavs = 2\nobstacles = 0.3\n").unwrap();
    assert_eq!(plain.obstacles, random::random_obstacles([9, 8, 3], 0.3, 5));
    assert_eq!(parse(&file(3, "0")).unwrap().obstacles, parse(&file(3, "0.0")).unwrap().obstacles);
    for bad in ["1.0", "-0.1", "nan", "1.5"] {
        assert_invalid(parse(&file(3, bad)), "random.obstacles", &["outside [0, 1)", "fraction"]);
    }
}

#[test]
fn there_must_be_enough_free_cells() {
    let small = "[room]\nsize = [1, 1, 3]\ncell = 1.0\n[[obstacle]]\nmin = [0, 0, 2]\nmax = [1, 1, 3]\n";
    let three = uavs(&[([0, 0, 0], [0, 0, 1]), ([0, 0, 1], [0, 0, 0]), ([0, 0, 0], [0, 0, 0])]);
    assert_invalid(parse(&format!("{small}{three}")), "uav", &["3 UAVs", "only 2 free cells"]);
    assert!(parse(&format!("{small}[random]\nuavs = 1")).is_ok());
    assert_invalid(
        parse(&format!("{small}[random]\nuavs = 2")),
        "random.uavs",
        &["need 4 distinct free cells", "only 2"],
    );
}

#[test]
fn vehicle_parameters_must_be_positive_and_finite() {
    for (table, key) in [("vehicle.mass", "mass"), ("vehicle.arm", "arm"), ("vehicle.torque_coeff", "torque_coeff")]
        .into_iter()
        .chain([("vehicle.radius", "radius")])
    {
        for bad in ["0.0", "-1.0", "nan", "inf"] {
            assert_invalid(with_uav(&format!("[vehicle]\n{key} = {bad}")), table, &["finite number > 0", "got"]);
        }
    }
    assert_invalid(with_uav("[vehicle]\ninertia = [0.08, -0.01, 0.13]"), "vehicle.inertia", &["J22", "got -0.01"]);
    assert_invalid(with_uav("[vehicle]\ninertia = [0.08, 0.08, nan]"), "vehicle.inertia", &["J33", "got NaN"]);
    assert_invalid(with_uav("[vehicle]\nradius = 0.5"), "vehicle.radius", &["does not fit in a cell", "0.5 m"]);
    for bad in ["-0.1", "nan", "inf"] {
        assert_invalid(with_uav(&format!("[vehicle]\nrotor_radius = {bad}")), "vehicle.rotor_radius", &[">= 0"]);
    }
}

#[test]
fn the_collision_radius_defaults_to_arm_plus_rotor_radius_and_encloses_the_arm() {
    let s = parse(ONE_UAV).unwrap();
    assert_eq!(s.vehicle.radius, None);
    assert!((s.vehicle.collision_radius() - 0.415).abs() < 1e-12);
    let s = with_uav("[vehicle]\narm = 0.2\nrotor_radius = 0.05").unwrap();
    assert!((s.vehicle.collision_radius() - 0.25).abs() < 1e-15, "the default follows the arm written");
    let s = with_uav("[vehicle]\nradius = 0.32").unwrap();
    assert_eq!((s.vehicle.radius, s.vehicle.collision_radius()), (Some(0.32), 0.32));
    assert_invalid(
        with_uav("[vehicle]\nradius = 0.3"),
        "vehicle.radius",
        &["0.3 m is smaller than vehicle.arm = 0.315 m", "rotors would lie outside", "leave radius out", "0.415 m"],
    );
    assert_invalid(
        with_uav("[room]\ncell = 0.8"),
        "vehicle.radius",
        &["the default arm + rotor_radius = 0.315 + 0.1 = 0.415 m does not fit in a cell of 0.8 m", "(0.4 m)"],
    );
    assert_invalid(with_uav("[room]\ncell = 0.5"), "vehicle.radius", &["below half a cell (0.25 m)"]);
    assert!(with_uav("[room]\ncell = 0.8\n[vehicle]\nrotor_radius = 0.08").is_ok());
}

#[test]
fn rotor_thrust_must_be_positive_and_able_to_hover() {
    for bad in ["0.0", "-3.0", "nan", "-inf"] {
        assert_invalid(with_uav(&format!("[vehicle]\nmax_rotor_thrust = {bad}")), "vehicle.max_rotor_thrust", &["> 0"]);
    }
    let unlimited = with_uav("[vehicle]\nmax_rotor_thrust = inf").unwrap();
    assert!(!unlimited.vehicle.reversible_rotors, "no upper limit does not make the rotors reversible");
    let reversible = with_uav("[vehicle]\nmax_rotor_thrust = inf\nreversible_rotors = true").unwrap();
    assert!(reversible.vehicle.reversible_rotors);
    assert_parse_error(with_uav("[vehicle]\nreversible_rotors = 1"), &["reversible_rotors", "bool"]);
    // m·g = 4.34 · 9.81 = 42.5754 N: four rotors of 10 N cannot lift it, of 10.65 N can.
    assert_invalid(
        with_uav("[vehicle]\nmax_rotor_thrust = 10.0"),
        "vehicle.max_rotor_thrust",
        &["cannot hover", "m·g = 42.5754", "at least 10.64385"],
    );
    assert!(with_uav("[vehicle]\nmax_rotor_thrust = 10.65").is_ok());
}

#[test]
fn gains_must_be_positive_and_the_heading_horizontal_enough() {
    for (key, name) in
        [("controller.kx", "kx"), ("controller.kv", "kv"), ("controller.kR", "kR"), ("controller.kOmega", "kOmega")]
    {
        for bad in ["0.0", "-2.0", "nan", "inf"] {
            assert_invalid(with_uav(&format!("[controller]\n{name} = {bad}")), key, &["finite number > 0"]);
        }
    }
    assert_invalid(with_uav("[controller]\nheading = [0.0, 0.0, 0.0]"), "controller.heading", &["non-zero"]);
    assert_invalid(with_uav("[controller]\nheading = [1.0, nan, 0.0]"), "controller.heading", &["finite"]);
    assert_invalid(with_uav("[controller]\nheading = [0.0, 0.0, -2.0]"), "controller.heading", &["vertical", "e3"]);
    assert_invalid(with_uav("[controller]\nheading = [1e-9, 0.0, 1.0]"), "controller.heading", &["vertical"]);
    assert!(with_uav("[controller]\nheading = [1e-3, 0.0, 1.0]").is_ok());
}

#[test]
fn sim_times_must_be_positive() {
    for name in ["dt", "control_hz", "max_time", "deadlock_time", "arrive_tol"] {
        for bad in ["0.0", "-1.0", "nan", "inf"] {
            assert_invalid(with_uav(&format!("[sim]\n{name} = {bad}")), &format!("sim.{name}"), &["finite number > 0"]);
        }
    }
    assert_invalid(with_uav("[sim]\narrive_tol = 0.5"), "sim.arrive_tol", &["two cells", "half a cell (0.5 m)"]);
}

#[test]
fn the_control_rate_must_divide_the_physics_rate() {
    assert_invalid(
        with_uav("[sim]\ncontrol_hz = 300.0"),
        "sim.control_hz",
        &["300 Hz does not divide", "1000 Hz", "333.333", "(3 steps per tick)", "250 Hz (4 steps per tick)"],
    );
    assert_invalid(
        with_uav("[sim]\ncontrol_hz = 2000.0"),
        "sim.control_hz",
        &["faster than the physics rate", "fastest valid control rate is 1000 Hz"],
    );
    assert_invalid(with_uav("[sim]\ndt = 0.003"), "sim.control_hz", &["does not divide", "(3 steps per tick)"]);
    assert_invalid(
        with_uav("[sim]\ndt = 1e-4\ncontrol_hz = 30.0"),
        "sim.control_hz",
        &["30.03003003003003 Hz (333 steps per tick)", "29.940119760479043 Hz (334 steps per tick)"],
    );
    for (dt, hz, steps) in [(0.001, 1000.0, 1), (0.002, 100.0, 5), (0.001, 100.0, 10), (1e-4, 40.0, 250)] {
        let text = format!("[sim]\ndt = {dt:e}\ncontrol_hz = {hz:?}");
        assert_eq!(with_uav(&text).unwrap().sim.steps_per_tick(), steps, "{text}");
    }
}

#[test]
fn sensing_and_policy_values_must_make_sense() {
    for bad in ["0.0", "-3.0", "nan", "inf"] {
        assert_invalid(with_uav(&format!("[sensing]\nrange = {bad}")), "sensing.range", &["finite number > 0"]);
        assert_invalid(with_uav(&format!("[policy]\nturn_time = {bad}")), "policy.turn_time", &["finite number > 0"]);
    }
    assert_invalid(with_uav("[policy]\nstuck_after = 0"), "policy.stuck_after", &["at least 1"]);
    assert_invalid(with_uav("[sensing]\nrange = 2.05"), "sensing.range", &["too short", "2.1 m"]);
    assert_eq!(with_uav("[sensing]\nrange = 2.1").unwrap().sensing.range, 2.1);
    assert_eq!(with_uav("[policy]\nmax_wait = 0").unwrap().policy.max_wait, 0);
    let pibt = with_uav("[policy]\nkind = \"pibt\"").unwrap().policy;
    assert_eq!(pibt.kind, crate::params::PolicyKind::Pibt);
    let sidestep = with_uav("[policy]\ntemporary_goal = \"position\"").unwrap().policy;
    assert_eq!(sidestep.temporary_goal, crate::params::TemporaryGoal::Position);
    assert_eq!(PolicyParams::default().temporary_goal, crate::params::TemporaryGoal::Goal);
    assert_parse_error(with_uav("[policy]\ntemporary_goal = \"goal+e2\""), &["goal+e2", "position"]);
}

fn one_uav_with(extra: &str) -> Result<Scenario, ScenarioError> {
    parse(&format!("[[obstacle]]\nmin = [3, 2, 0]\nmax = [5, 10, 9]\n{ONE_UAV}{extra}"))
}

#[test]
fn initial_states_must_be_finite_and_in_free_space() {
    assert_invalid(one_uav_with("position = [1.0, nan, 1.0]"), "uav[0].position", &["finite"]);
    assert_invalid(one_uav_with("position = [1.0, 12.0, 1.0]"), "uav[0].position", &["outside the room", "[0, 12)"]);
    assert_invalid(one_uav_with("position = [-0.1, 1.0, 1.0]"), "uav[0].position", &["outside the room"]);
    assert_invalid(one_uav_with("position = [3.5, 2.5, 0.5]"), "uav[0].position", &["cell [3, 2, 0]", "obstacle[0]"]);
    assert_invalid(one_uav_with("velocity = [inf, 0.0, 0.0]"), "uav[0].velocity", &["finite"]);
    assert_invalid(one_uav_with("angular_velocity = [0.0, 0.0, nan]"), "uav[0].angular_velocity", &["finite"]);
    assert_invalid(one_uav_with("attitude = [[1, 0, 0], [0, 1, 0], [0, 0, nan]]"), "uav[0].attitude", &["finite"]);
}

/// The attitude of `uav[0]` written as `attitude`, and the notes the loader left.
fn attitude(attitude: &str) -> (Matrix3<f64>, Vec<Note>) {
    let s = one_uav_with(&format!("attitude = {attitude}")).unwrap();
    let r = s.uavs[0].initial.r;
    assert!(orthogonality_error(&r) < 1e-15 && (r.determinant() - 1.0).abs() < 1e-15, "{attitude}: {r}");
    (r, s.notes)
}

/// R = Rz(yaw)·Ry(pitch)·Rx(roll) [degrees], from the exponential map.
fn rz_ry_rx(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let about = |axis: Vector3<f64>, deg: f64| so3_exp(&(axis * deg.to_radians()));
    about(Vector3::z(), yaw) * about(Vector3::y(), pitch) * about(Vector3::x(), roll)
}

#[test]
fn an_attitude_matrix_must_be_a_rotation_and_is_snapped_onto_so3() {
    assert_invalid(
        one_uav_with("attitude = [[1, 0, 0], [0, 1, 0], [0, 0, 1.001]]"),
        "uav[0].attitude",
        &["not a rotation", "‖RᵀR − I‖ = 2.0e-3 exceeds 1e-3", "rpy_deg"],
    );
    assert_invalid(
        one_uav_with("attitude = [[1, 0, 0], [0, -0.99, -0.03], [0, 0.03, -0.99]]"),
        "uav[0].attitude",
        &["[[1.0, 0.0, 0.0], [0.0, -0.99, -0.03], [0.0, 0.03, -0.99]] is not a rotation", "‖RᵀR − I‖ = 2.7e-2"],
    );
    assert_invalid(one_uav_with("attitude = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]"), "uav[0].attitude", &["reflection"]);
    let exact = so3_exp(&Vector3::new(0.3, -1.1, 2.0));
    let rounded = exact.map(|c| (c * 1e7).round() / 1e7);
    assert!(orthogonality_error(&rounded) < 1e-6 && orthogonality_error(&rounded) > 1e-9);
    let rows: Vec<String> =
        (0..3).map(|r| format!("[{}, {}, {}]", rounded[(r, 0)], rounded[(r, 1)], rounded[(r, 2)])).collect();
    let (r, notes) = attitude(&format!("[{}]", rows.join(", ")));
    eprintln!("written ‖RᵀR − I‖ = {:e}, stored {:e}", orthogonality_error(&rounded), orthogonality_error(&r));
    assert!((r - exact).norm() < 1e-7, "the snap moves the matrix by rounding size only");
    assert_eq!(notes.len(), 1, "{notes:?}");
    let (identity, notes) = attitude("[[1, 0, 0], [0, 1, 0], [0, 0, 1]]");
    assert_eq!((identity, notes), (Matrix3::identity(), vec![]), "a matrix written in full leaves no note");
}

#[test]
fn lee_2010s_four_digit_matrix_is_the_rotation_about_e1_it_rounds() {
    let (r, notes) = attitude("[[1, 0, 0], [0, -0.9995, -0.0314], [0, 0.0314, -0.9995]]");
    let about_e1 = so3_exp(&(Vector3::x() * 0.0314f64.atan2(-0.9995)));
    assert!((r - about_e1).norm() < 1e-15, "the nearest rotation to a scaled rotation is that rotation: {r}");
    assert_eq!(notes.len(), 1);
    let note = notes[0].to_string();
    eprintln!("{note}");
    assert_eq!(notes[0].key, "uav[0].attitude");
    for fragment in ["`uav[0].attitude`: ", "is 2.0e-5 off orthonormal (‖RᵀR − I‖)", "nearest rotation", "6.9e-6"]
    {
        assert!(note.contains(fragment), "note lacks {fragment:?}: {note}");
    }
}

#[test]
fn an_attitude_in_roll_pitch_yaw_degrees_is_rz_ry_rx() {
    let (upside_down, notes) = attitude("{ rpy_deg = [180, 0, 0] }");
    assert!((upside_down - Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))).norm() < 1e-15);
    assert!(notes.is_empty());
    let (yawed, _) = attitude("{ rpy_deg = [0, 0, 90] }");
    assert!((yawed * Vector3::x() - Vector3::y()).norm() < 1e-15, "yaw turns b1 towards e2");
    // Roll first, then pitch, about the world's axes: Ry(90)·Rx(90) takes b2 to e1 and b3 to
    // −e2 (the other order, Rx(90)·Ry(90), would take b2 to e3).
    let (both, _) = attitude("{ rpy_deg = [90, 90, 0] }");
    assert!((both * Vector3::y() - Vector3::x()).norm() < 1e-15, "{both}");
    assert!((both * Vector3::z() + Vector3::y()).norm() < 1e-15, "{both}");
    let (r, _) = attitude("{ rpy_deg = [30.5, -20, 110] }");
    assert!((r - rz_ry_rx(30.5, -20.0, 110.0)).norm() < 1e-15);
    assert!((r - rz_ry_rx(110.0, -20.0, 30.5)).norm() > 0.1, "the order matters");
    assert_invalid(one_uav_with("attitude = { rpy_deg = [0, nan, 0] }"), "uav[0].attitude", &["rpy_deg", "finite"]);
}

#[test]
fn an_attitude_quaternion_is_scalar_first_and_must_have_unit_norm() {
    let (flip, notes) = attitude("{ quaternion = [0, 1, 0, 0] }");
    assert!((flip - Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))).norm() < 1e-15);
    assert!(notes.is_empty());
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let (yawed, _) = attitude(&format!("{{ quaternion = [{h}, 0, 0, {h}] }}"));
    assert!((yawed - rz_ry_rx(0.0, 0.0, 90.0)).norm() < 1e-15);
    let (identity, _) = attitude("{ quaternion = [1, 0, 0, 0] }");
    assert_eq!(identity, Matrix3::identity());
    let (nearly, notes) = attitude("{ quaternion = [0.7071, 0, 0, 0.7071] }");
    assert!((nearly - yawed).norm() < 1e-15, "normalised");
    assert_eq!(notes.len(), 1);
    assert!(notes[0].to_string().contains("has norm 0.99999"), "{}", notes[0]);
    assert_invalid(
        one_uav_with("attitude = { quaternion = [0, 2, 0, 0] }"),
        "uav[0].attitude",
        &["[0.0, 2.0, 0.0, 0.0] has norm 2, not 1", "[w, x, y, z]", "within 1e-3"],
    );
    assert_invalid(one_uav_with("attitude = { quaternion = [0, 0, 0, 0] }"), "uav[0].attitude", &["norm 0"]);
    assert_invalid(one_uav_with("attitude = { quaternion = [1, 0, 0, 0.05] }"), "uav[0].attitude", &["norm 1.00124"]);
    assert_invalid(one_uav_with("attitude = { quaternion = [1, 0, inf, 0] }"), "uav[0].attitude", &["finite"]);
}

#[test]
fn an_attitude_of_another_shape_is_a_parse_error_naming_the_forms() {
    let forms = "a rotation matrix as three rows of three numbers, { rpy_deg = [roll, pitch, yaw] } (degrees) or { \
                 quaternion = [w, x, y, z] }";
    assert_parse_error(one_uav_with("attitude = 3"), &["attitude", "line 7", forms]);
    assert_parse_error(one_uav_with("attitude = [[1, 0, 0], [0, 1, 0]]"), &["expected 3 rows of 3 numbers, found 2"]);
    assert_parse_error(one_uav_with("attitude = [[1, 0, 0], [0, 1], [0, 0, 1]]"), &["expected a list of 3 numbers"]);
    assert_parse_error(one_uav_with("attitude = { rpy_deg = [1, 2] }"), &["expected a list of 3 numbers, found 2"]);
    assert_parse_error(one_uav_with("attitude = { quaternion = [1, 0, 0] }"), &["expected a list of 4 numbers"]);
    assert_parse_error(one_uav_with("attitude = { rpy = [0, 0, 0] }"), &["unknown field `rpy`", "rpy_deg"]);
    assert_parse_error(
        one_uav_with("attitude = { rpy_deg = [0, 0, 0], quaternion = [1, 0, 0, 0] }"),
        &["either rpy_deg or quaternion, not both"],
    );
    assert_parse_error(one_uav_with("attitude = {}"), &["needs rpy_deg = [roll, pitch, yaw] (degrees) or quaternion"]);
}

#[test]
fn load_names_the_path_it_cannot_read() {
    let path = Path::new("/nonexistent/dir/scenario.toml");
    let error = Scenario::load(path).unwrap_err();
    assert!(matches!(&error, ScenarioError::Io { path: p, .. } if p == path));
    assert!(error.to_string().contains("/nonexistent/dir/scenario.toml"), "{error}");
}

#[test]
fn random_uavs_are_drawn_from_the_seed() {
    let text =
        |seed: u64| format!("seed = {seed}\n[[obstacle]]\nmin = [3, 2, 0]\nmax = [5, 10, 9]\n[random]\nuavs = 5");
    let a = parse(&text(7)).unwrap();
    assert_eq!(a, parse(&text(7)).unwrap(), "same seed, same scenario");
    let b = parse(&text(8)).unwrap();
    assert_ne!(a.uavs, b.uavs, "another seed, another draw");
    for u in &a.uavs {
        assert!(a.obstacles.is_free(u.start) && a.obstacles.is_free(u.goal));
        assert_eq!(u.initial, RigidBodyState::at_rest(a.room.centre(u.start)));
    }
    eprintln!("seed 7: {:?}", a.uavs.iter().map(|u| (u.start, u.goal)).collect::<Vec<_>>());
}

#[test]
fn bad_air_estimate_and_integral_values_are_refused_by_key() {
    for (snippet, key, fragment) in [
        ("[wind]\nmean = [1.0, nan, 0.0]", "wind.mean", "three finite numbers"),
        ("[wind]\ngust = -1.0", "wind.gust", ">= 0"),
        ("[wind]\ngust_length = 0.0", "wind.gust_length", "> 0"),
        ("[wind]\ndensity = inf", "wind.density", "> 0"),
        ("[wind]\nrise = -2.0", "wind.rise", ">= 0"),
        ("[estimate]\nposition = -0.01", "estimate.position", ">= 0"),
        ("[estimate]\nvelocity = nan", "estimate.velocity", ">= 0"),
        ("[estimate]\nattitude = -1.0", "estimate.attitude", ">= 0"),
        ("[estimate]\nrate = inf", "estimate.rate", ">= 0"),
        ("[vehicle]\ndrag_area = [0.1, -0.1, 0.1]", "vehicle.drag_area", "-0.1"),
        ("[vehicle]\ndownwash = true\nrotor_radius = 0.0", "vehicle.downwash", "rotor_radius = 0"),
        ("[controller]\nki = -1.0", "controller.ki", ">= 0"),
        ("[controller]\nki_limit = 0.0", "controller.ki_limit", "> 0"),
        ("[controller]\nkI = nan", "controller.kI", ">= 0"),
        ("[controller]\nkI_limit = -1.0", "controller.kI_limit", "> 0"),
        ("[controller]\nvelocity_filter = -0.05", "controller.velocity_filter", ">= 0"),
        ("[policy]\ndownwash_clearance = 9", "policy.downwash_clearance", "limit of 8"),
        ("[policy]\ndownwash_clearance = 4", "policy.downwash_clearance", "beyond sensing.range = 3 m"),
    ] {
        assert_invalid(with_uav(snippet), key, &[fragment]);
    }
}

#[test]
fn air_or_noise_turns_integral_action_yaw_limiting_and_the_filter_on_unless_written() {
    let c = |snippet: &str| with_uav(snippet).unwrap().controller;
    let on = c("[wind]");
    assert_eq!((on.integral, on.limit_yaw, on.velocity_filter), (Some(true), Some(true), Some(0.0)));
    let noisy = c("[estimate]\nposition = 0.01");
    assert_eq!((noisy.integral, noisy.limit_yaw), (Some(true), Some(true)));
    assert_eq!(noisy.velocity_filter, Some(ControllerGains::NOISY_VELOCITY_FILTER));
    let wake = c("[vehicle]\ndownwash = true");
    assert_eq!(wake.integral, Some(true));
    let drag = c("[vehicle]\ndrag_area = [0.1, 0.1, 0.1]");
    assert_eq!(drag.integral, Some(true));
    let off = c("[wind]\n[controller]\nintegral = false\nlimit_yaw = false");
    assert_eq!((off.integral, off.limit_yaw), (Some(false), Some(false)));
    let still = c("[controller]\nintegral = true\nvelocity_filter = 0.1");
    assert_eq!((still.integral, still.limit_yaw, still.velocity_filter), (Some(true), Some(false), Some(0.1)));
}
