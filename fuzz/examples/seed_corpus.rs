//! Writes the seed inputs of every fuzz target into `fuzz/seeds/<target>/`: real encodings
//! (`swarm_common::protocol::encode`) of representative messages, a few refused ones (another
//! protocol version, truncated, a trailing byte), every `scenarios/*.toml` and a few scenario
//! files that must be refused. Each folder is rewritten whole.
//!
//! Run it (stable toolchain, no fuzzer) after a change of the protocol or the scenario format:
//! `cargo run --manifest-path fuzz/Cargo.toml --example seed_corpus`

use std::fmt::Debug;
use std::fs;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::Serialize;

use swarm_common::grid::Cell;
use swarm_common::intent::{Intent, Mode, Priority, Push, StuckReason, Trail};
use swarm_common::params::{ControllerGains, MotionParams, PolicyParams, VehicleParams};
use swarm_common::protocol::world_to_agent::StateMsg;
use swarm_common::protocol::{
    decode, encode, encode_as, AgentConfig, AgentToWorld, Command, Hello, JoinReply, Neighbour, Observation, RunEnd,
    WorldToAgent, PROTOCOL_VERSION,
};
use swarm_common::scenario::Scenario;
use swarm_common::state::RigidBodyState;
use swarm_common::summary::Status;

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("seeds");

    let hellos = [
        ("any", Hello { protocol: PROTOCOL_VERSION, requested: None }),
        ("uav-0", Hello { protocol: PROTOCOL_VERSION, requested: Some(0) }),
        ("uav-max", Hello { protocol: PROTOCOL_VERSION, requested: Some(u32::MAX) }),
        ("old-protocol-field", Hello { protocol: 1, requested: Some(3) }),
    ];
    write_messages(&root.join("decode_hello"), &hellos);

    let config = AgentConfig {
        id: 2,
        rank: 2,
        room_size: [12, 12, 12],
        cell: 1.0,
        start: Cell::new(0, 1, 0),
        goal: Cell::new(11, 10, 5),
        vehicle: VehicleParams::default(),
        controller: ControllerGains::default(),
        policy: PolicyParams::default(),
        arrive_tol: 0.05,
        tick_period: 0.01,
        sensing_range: 3.0,
        motion: MotionParams::default(),
    };
    let unlimited = AgentConfig {
        vehicle: VehicleParams {
            max_rotor_thrust: Some(f64::INFINITY),
            reversible_rotors: true,
            radius: Some(0.4),
            ..VehicleParams::default()
        },
        controller: ControllerGains::lee2010(4.34),
        ..config.clone()
    };
    let replies = [
        ("welcome-paper", JoinReply::Welcome(config)),
        ("welcome-unlimited-rotors", JoinReply::Welcome(unlimited)),
        ("refused", JoinReply::Refused { reason: "uav 7 does not exist: the scenario has 5 UAVs".into() }),
        ("refused-empty", JoinReply::Refused { reason: String::new() }),
    ];
    write_messages(&root.join("decode_join_reply"), &replies);

    let intent = |mode| Intent {
        rank: 4,
        occupied: Cell::new(1, 0, 0),
        target: Some(Cell::new(2, 0, 0)),
        proposal: Some(Cell::new(1, 1, 0)),
        mode,
        push: None,
        trail: Trail::EMPTY,
    };
    let neighbour = |id, mode| Neighbour {
        id,
        position: [1.5, 0.5, 0.5],
        velocity: [0.1, 0.0, -0.2],
        cell: Some(Cell::new(1, 0, 0)),
        intent: Some(intent(mode)),
        intent_tick: 299,
    };
    let observation = Observation {
        id: 1,
        tick: 300,
        time: 3.0,
        state: StateMsg::from(&RigidBodyState::at_rest([0.5, 0.5, 0.5].into())),
        obstacles: vec![Cell::new(3, 2, 0), Cell::new(3, 3, 0), Cell::new(4, 2, 0)],
        neighbours: vec![neighbour(4, Mode::Holding), neighbour(0, Mode::Stuck(StuckReason::NoPath))],
    };
    let lonely = Observation {
        id: 0,
        tick: 0,
        time: 0.0,
        obstacles: vec![],
        neighbours: vec![Neighbour { cell: None, intent: None, ..neighbour(3, Mode::Moving) }],
        ..observation.clone()
    };
    let observations = [
        ("observation", WorldToAgent::Observation(observation)),
        ("observation-empty", WorldToAgent::Observation(lonely)),
        ("end-success", WorldToAgent::End(RunEnd { tick: 8873, status: Status::Success })),
        ("end-aborted", WorldToAgent::End(RunEnd { tick: u64::MAX, status: Status::Aborted })),
    ];
    write_messages(&root.join("decode_world_to_agent"), &observations);

    let command = |mode, plan: Vec<Cell>| Command {
        id: 3,
        tick: 1,
        thrust: 42.5754,
        moment: [0.0, -0.5, 0.0],
        setpoint: [1.5, 0.5, 0.5],
        intent: intent(mode),
        waits: 2,
        temporary_goals: 1,
        goal: Cell::new(3, 0, 0),
        plan,
    };
    let path = vec![Cell::new(1, 0, 0), Cell::new(2, 0, 0), Cell::new(3, 0, 0)];
    let commands = [
        ("command-moving", AgentToWorld::Command(command(Mode::Moving, path.clone()))),
        ("command-holding", AgentToWorld::Command(command(Mode::Holding, path))),
        ("command-arrived", AgentToWorld::Command(command(Mode::Arrived, vec![]))),
        (
            "command-stuck-obstacle",
            AgentToWorld::Command(command(Mode::Stuck(StuckReason::TemporaryGoalInObstacle), vec![])),
        ),
        (
            "command-stuck-out-of-room",
            AgentToWorld::Command(command(Mode::Stuck(StuckReason::TemporaryGoalOutOfRoom), vec![])),
        ),
        ("command-stuck-no-progress", AgentToWorld::Command(command(Mode::Stuck(StuckReason::NoProgress), vec![]))),
        (
            "command-continuous-trail",
            AgentToWorld::Command(Command {
                intent: Intent {
                    trail: Trail::from_cells(&[Cell::new(-1, 0, 0), Cell::new(0, 0, 0)]).expect("two cells"),
                    ..intent(Mode::Moving)
                },
                ..command(Mode::Moving, vec![Cell::new(2, 0, 0), Cell::new(3, 0, 0)])
            }),
        ),
        (
            "command-pibt-swap",
            AgentToWorld::Command(Command {
                intent: Intent {
                    proposal: Some(Cell::new(0, 0, 0)),
                    push: Some(Push {
                        priority: Priority { since: 120, origin: 2 },
                        request: None,
                        serves: Some(2),
                        refuses: false,
                        wants: Some(Cell::new(2, 0, 0)),
                        making_way: None,
                        goal: None,
                        group: None,
                    }),
                    ..intent(Mode::Holding)
                },
                ..command(Mode::Holding, vec![Cell::new(2, 0, 0), Cell::new(3, 0, 0)])
            }),
        ),
        ("leave", AgentToWorld::Leave { id: 1, reason: "the run ended: success".into() }),
    ];
    write_messages(&root.join("decode_agent_to_world"), &commands);

    write_scenarios(&root.join("scenario_toml"));
}

/// Clears `dir` and writes each message's encoding, plus three refused variants of the first.
fn write_messages<T: Serialize + DeserializeOwned + PartialEq + Debug>(dir: &Path, messages: &[(&str, T)]) {
    reset(dir);
    for (name, m) in messages {
        let bytes = encode(m);
        assert_eq!(decode::<T>(&bytes).as_ref(), Ok(m), "seed {name} round-trips");
        write(dir, name, &bytes);
    }
    let (_, first) = &messages[0];
    let bytes = encode(first);
    let refused = [
        ("refused-other-version", encode_as(PROTOCOL_VERSION + 1, first)),
        ("refused-truncated", bytes[..bytes.len() - 1].to_vec()),
        ("refused-trailing-byte", [bytes.as_slice(), &[0]].concat()),
    ];
    for (name, bytes) in refused {
        let e = decode::<T>(&bytes).err().unwrap_or_else(|| panic!("seed {name} decodes"));
        println!("{name}: {e}");
        write(dir, name, &bytes);
    }
}

/// Scenario files that parse and validate, beyond those in `scenarios/`.
const VALID: &[(&str, &str)] = &[
    ("one-cell", "[room]\nsize = [1, 1, 1]\n[[uav]]\nstart = [0, 0, 0]\ngoal = [0, 0, 0]\n"),
    (
        "random",
        concat!(
            "name = \"r\"\n",
            "seed = 42\n",
            "[room]\n",
            "size = [6, 5, 4]\n",
            "cell = 0.8\n",
            "[[obstacle]]\n",
            "min = [2, 0, 0]\n",
            "max = [3, 4, 4]\n",
            "[random]\n",
            "uavs = 4\n",
            "[vehicle]\n",
            "rotor_radius = 0.05\n",
            "[sensing]\n",
            "range = 2.5\n",
        ),
    ),
    (
        "failsafe-hold",
        concat!(
            "[[uav]]\n",
            "start = [0, 0, 0]\n",
            "goal = [3, 0, 0]\n",
            "[failsafe]\n",
            "loss_timeout = 0.5\n",
            "hold_time = inf\n",
            "action = \"hold\"\n",
        ),
    ),
    (
        "initial-state",
        concat!(
            "[[uav]]\n",
            "start = [1, 1, 1]\n",
            "goal = [4, 4, 4]\n",
            "position = [1.2, 1.9, 1.5]\n",
            "velocity = [0.1, 0, 0]\n",
            "attitude = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]\n",
            "angular_velocity = [0, 0, 0.5]\n",
        ),
    ),
    (
        "attitudes",
        concat!(
            "[[uav]]\n",
            "start = [0, 0, 0]\n",
            "goal = [1, 0, 0]\n",
            "attitude = [[1, 0, 0], [0, -0.9995, -0.0314], [0, 0.0314, -0.9995]]\n",
            "[[uav]]\n",
            "start = [0, 1, 0]\n",
            "goal = [1, 1, 0]\n",
            "attitude = { rpy_deg = [180, -12.5, 90] }\n",
            "[[uav]]\n",
            "start = [0, 2, 0]\n",
            "goal = [1, 2, 0]\n",
            "attitude = { quaternion = [0.7071, 0, 0, 0.7071] }\n",
        ),
    ),
    (
        "every-table",
        concat!(
            "name = \"all\"\n",
            "seed = 1\n",
            "[room]\n",
            "size = [8, 8, 4]\n",
            "cell = 2.0\n",
            "[[uav]]\n",
            "start = [0, 0, 0]\n",
            "goal = [7, 7, 3]\n",
            "[vehicle]\n",
            "mass = 2.0\n",
            "inertia = [0.02, 0.02, 0.04]\n",
            "arm = 0.2\n",
            "torque_coeff = 0.001\n",
            "rotor_radius = 0.15\n",
            "radius = 0.5\n",
            "max_rotor_thrust = 10.0\n",
            "reversible_rotors = true\n",
            "[controller]\n",
            "kx = 10\n",
            "kv = 5\n",
            "kR = 3\n",
            "kOmega = 0.5\n",
            "heading = [1, 1, 0]\n",
            "[sim]\n",
            "dt = 0.002\n",
            "control_hz = 50\n",
            "max_time = 100\n",
            "deadlock_time = 10\n",
            "arrive_tol = 0.1\n",
            "[sensing]\n",
            "range = 5\n",
            "[policy]\n",
            "kind = \"paper\"\n",
            "max_wait = 3\n",
            "turn_time = 0.5\n",
            "stuck_after = 5\n",
        ),
    ),
];

/// Scenario files that must be refused, one reason each.
const INVALID: &[(&str, &str)] = &[
    ("unknown-key", "[room]\nsize = [4, 4, 4]\nsizes = 3\n[random]\nuavs = 1\n"),
    ("empty-room", "[room]\nsize = [0, 4, 4]\n[random]\nuavs = 1\n"),
    ("huge-room", "[room]\nsize = [4096, 4096, 4096]\n[random]\nuavs = 1\n"),
    ("nan-cell", "[room]\ncell = nan\n[random]\nuavs = 1\n"),
    (
        "goal-in-obstacle",
        "[[obstacle]]\nmin = [3, 2, 0]\nmax = [5, 10, 9]\n[[uav]]\nstart = [0, 0, 0]\ngoal = [3, 4, 5]\n",
    ),
    ("start-outside", "[[uav]]\nstart = [-1, 0, 0]\ngoal = [1, 1, 1]\n"),
    ("shared-start", "[[uav]]\nstart = [0, 0, 0]\ngoal = [1, 1, 1]\n[[uav]]\nstart = [0, 0, 0]\ngoal = [2, 2, 2]\n"),
    ("uav-and-random", "[[uav]]\nstart = [0, 0, 0]\ngoal = [1, 1, 1]\n[random]\nuavs = 2\n"),
    ("no-uavs", "name = \"nobody\"\n"),
    ("too-many-random", "[room]\nsize = [2, 2, 1]\n[random]\nuavs = 3\n"),
    ("reflection", "[[uav]]\nstart = [0, 0, 0]\ngoal = [1, 1, 1]\nattitude = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]\n"),
    (
        "attitude-off-so3",
        "[[uav]]\nstart = [0, 0, 0]\ngoal = [1, 1, 1]\nattitude = [[1, 0, 0], [0, 0.99, 0], [0, 0, 1]]\n",
    ),
    ("quaternion-norm", "[[uav]]\nstart = [0, 0, 0]\ngoal = [1, 1, 1]\nattitude = { quaternion = [1, 0, 0, 0.1] }\n"),
    (
        "attitude-two-forms",
        "[[uav]]\nstart = [0, 0, 0]\ngoal = [1, 1, 1]\nattitude = { rpy_deg = [0, 0, 0], quaternion = [1, 0, 0, 0] }\n",
    ),
    ("radius-below-arm", "[vehicle]\nradius = 0.3\n[random]\nuavs = 1\n"),
    ("inf-velocity", "[[uav]]\nstart = [0, 0, 0]\ngoal = [1, 1, 1]\nvelocity = [inf, 0, 0]\n"),
    ("control-rate", "[sim]\ncontrol_hz = 300\n[random]\nuavs = 1\n"),
    ("vertical-heading", "[controller]\nheading = [0, 0, 1]\n[random]\nuavs = 1\n"),
    ("cannot-hover", "[vehicle]\nmax_rotor_thrust = 1.0\n[random]\nuavs = 1\n"),
    ("short-sensing", "[sensing]\nrange = 1.0\n[random]\nuavs = 1\n"),
    ("failsafe-negative-hold", "[failsafe]\nhold_time = -1\n[random]\nuavs = 1\n"),
    ("stuck-after-zero", "[policy]\nstuck_after = 0\n[random]\nuavs = 1\n"),
    ("not-toml", "[room\nsize = \n"),
];

fn write_scenarios(dir: &Path) {
    reset(dir);
    let shipped = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut entries: Vec<PathBuf> = fs::read_dir(&shipped)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", shipped.display()))
        .map(|e| e.expect("a directory entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    entries.sort();
    for path in entries {
        let name = format!("scenarios-{}", path.file_name().unwrap().to_string_lossy());
        write(dir, &name, &fs::read(&path).expect("a readable scenario"));
    }
    for (name, text) in VALID {
        Scenario::from_toml_str(text).unwrap_or_else(|e| panic!("seed valid-{name} is refused: {e}"));
        write(dir, &format!("valid-{name}.toml"), text.as_bytes());
    }
    for (name, text) in INVALID {
        let e = Scenario::from_toml_str(text).err().unwrap_or_else(|| panic!("seed refused-{name} is accepted"));
        println!("refused-{name}: {e}");
        write(dir, &format!("refused-{name}.toml"), text.as_bytes());
    }
}

fn reset(dir: &Path) {
    if dir.exists() {
        fs::remove_dir_all(dir).unwrap_or_else(|e| panic!("cannot clear {}: {e}", dir.display()));
    }
    fs::create_dir_all(dir).unwrap_or_else(|e| panic!("cannot create {}: {e}", dir.display()));
}

fn write(dir: &Path, name: &str, bytes: &[u8]) {
    let path = dir.join(name);
    fs::write(&path, bytes).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
    println!("{} ({} bytes)", path.display(), bytes.len());
}
