//! What the fuzz targets assert on every input, beyond "does not panic".
//!
//! This file is shared: the fuzz crate exposes it as `swarm_fuzz::checks`, and the stable test
//! `common/tests/fuzz_corpus.rs` includes it by path to replay the corpus, so it may depend only
//! on crates that `swarm-common` itself depends on (serde, postcard, toml).
//!
//! Each assertion is a promise stated in `swarm_common`'s docs (the place is named next to it).
//! Two read the broad one of `scenario/validate.rs` ("every value the world, the controller or
//! the coordination rules divide by ... must be finite and in range, so that a run never starts
//! from a file that cannot work"): the room's extent and the weight m·g must be finite. A failed
//! assertion is a bug in `swarm_common` (or a promise to reword), not in the fuzzer.

use std::collections::HashSet;
use std::fmt::Debug;

use serde::de::DeserializeOwned;
use serde::Serialize;
use swarm_common::geometry::orthogonality_error;
use swarm_common::grid::Cell;
use swarm_common::protocol::{decode, encode, encode_as, DecodeError, MAX_MESSAGE_BYTES, PROTOCOL_VERSION};
use swarm_common::scenario::{Scenario, ScenarioError, MAX_AXIS_CELLS, MAX_ROOM_CELLS};
use swarm_common::state::RigidBodyState;
use swarm_common::GRAVITY;

/// Inputs with at most this many bytes have every strict prefix checked for refusal; longer
/// ones have [`PREFIX_SAMPLES`] prefixes spread over their length.
const ALL_PREFIXES_UP_TO: usize = 64;
const PREFIX_SAMPLES: usize = 64;

/// `decode::<T>` on `data` (protocol/mod.rs `decode`): refuses oversized, foreign-version,
/// truncated, malformed and over-long input with the matching [`DecodeError`], and whatever it accepts
/// re-encodes to a canonical form that decodes to the same message. Returns the message.
pub fn message<T: Serialize + DeserializeOwned + Debug>(data: &[u8]) -> Option<T> {
    let decoded = decode::<T>(data);
    if data.len() > MAX_MESSAGE_BYTES {
        assert_eq!(
            decoded.as_ref().err(),
            Some(&DecodeError::Oversized { len: data.len(), max: MAX_MESSAGE_BYTES }),
            "input of {} bytes is over the limit",
            data.len()
        );
        return None;
    }
    // The envelope's first field is the version, a postcard varint u16.
    match postcard::take_from_bytes::<u16>(data) {
        Err(postcard::Error::DeserializeUnexpectedEnd) => {
            assert_eq!(decoded.as_ref().err(), Some(&DecodeError::Truncated), "the version varint is cut short")
        }
        Err(_) => assert!(matches!(decoded, Err(DecodeError::Malformed(_))), "no version varint: {decoded:?}"),
        Ok((got, _)) if got != PROTOCOL_VERSION => {
            assert_eq!(decoded.as_ref().err(), Some(&DecodeError::Version { got, expected: PROTOCOL_VERSION }))
        }
        Ok(_) => assert!(!matches!(decoded, Err(DecodeError::Version { .. } | DecodeError::Oversized { .. }))),
    }
    if let Err(e) = &decoded {
        assert!(!e.to_string().is_empty() && !e.reason().as_str().is_empty());
    }
    let value = decoded.ok()?;

    // Re-encoding: canonical (varints minimal, so never longer), stable, and decodes again to a
    // message that encodes to the same bytes (bytes, not PartialEq: f64 fields may be NaN).
    let canonical = encode(&value);
    assert!(canonical.len() <= data.len(), "re-encoding grew from {} to {} bytes", data.len(), canonical.len());
    let again = decode::<T>(&canonical).unwrap_or_else(|e| panic!("re-encoded {value:?} does not decode: {e}"));
    assert_eq!(encode(&again), canonical, "decode ∘ encode is not the identity on {value:?}");

    // Truncated: every strict prefix is refused as truncated (postcard reads left to right and
    // a message is self-delimiting: the first thing that goes wrong on a prefix is its end).
    let prefixes: Vec<usize> = if data.len() <= ALL_PREFIXES_UP_TO {
        (0..data.len()).collect()
    } else {
        (0..PREFIX_SAMPLES).map(|i| i * data.len() / PREFIX_SAMPLES).chain([data.len() - 1]).collect()
    };
    for n in prefixes {
        let r = decode::<T>(&data[..n]);
        assert_eq!(r.err(), Some(DecodeError::Truncated), "prefix of {n} of {} bytes", data.len());
    }
    // Over-long: a trailing byte is refused, and so is the message padded to the limit (the
    // limit itself is allowed: that one is refused as trailing, not as oversized).
    if data.len() < MAX_MESSAGE_BYTES {
        let mut longer = data.to_vec();
        longer.push(0);
        assert_eq!(decode::<T>(&longer).err(), Some(DecodeError::Trailing(1)));
        longer.resize(MAX_MESSAGE_BYTES, 0);
        assert_eq!(decode::<T>(&longer).err(), Some(DecodeError::Trailing(MAX_MESSAGE_BYTES - data.len())));
    }
    let mut oversized = canonical.clone();
    oversized.resize(MAX_MESSAGE_BYTES + 1, 0);
    assert_eq!(
        decode::<T>(&oversized).err(),
        Some(DecodeError::Oversized { len: MAX_MESSAGE_BYTES + 1, max: MAX_MESSAGE_BYTES })
    );
    // The same message from a peer of another release is refused by version.
    for other in [0, PROTOCOL_VERSION.wrapping_sub(1), PROTOCOL_VERSION.wrapping_add(1), u16::MAX] {
        if other != PROTOCOL_VERSION {
            assert_eq!(
                decode::<T>(&encode_as(other, &value)).err(),
                Some(DecodeError::Version { got: other, expected: PROTOCOL_VERSION })
            );
        }
    }
    Some(value)
}

/// Top-level keys of a scenario file (docs/files.md §1); every `ScenarioError::Invalid` key starts
/// with one.
const TOP_LEVEL_KEYS: [&str; 12] = [
    "name",
    "seed",
    "room",
    "obstacle",
    "uav",
    "random",
    "vehicle",
    "controller",
    "sim",
    "sensing",
    "policy",
    "failsafe",
];

/// Up to this many room cells, the obstacle occupancy is compared cell by cell with the boxes.
const FULL_OCCUPANCY_CHECK_CELLS: usize = 1 << 16;

/// How far from SO(3) a validated attitude may be: the SVD's polar factor, a few ulps.
const ROTATION_EXACT: f64 = 1e-12;

/// `Scenario::from_toml_str` on `data` (scenario/mod.rs): refusals name a key, and a scenario
/// that exists is one the world and the agents can run without further checks. Returns the
/// scenario when the text is UTF-8 and valid.
pub fn scenario(data: &[u8]) -> Option<Scenario> {
    // The file is read with `read_to_string` (Scenario::load), so only UTF-8 reaches the parser.
    let text = std::str::from_utf8(data).ok()?;
    match Scenario::from_toml_str(text) {
        Ok(s) => {
            check_scenario(text, &s);
            let again = Scenario::from_toml_str(text).expect("the same text parses twice");
            assert_eq!(again, s, "parsing is deterministic (the [random] draw included)");
            Some(s)
        }
        Err(ScenarioError::Parse(msg)) => {
            assert!(!msg.is_empty(), "a parse error says what is wrong");
            None
        }
        Err(ScenarioError::Invalid { key, reason }) => {
            // "Every rejection is a ScenarioError::Invalid naming the key by its TOML path".
            let head = key.split(['.', '[']).next().unwrap_or_default();
            assert!(TOP_LEVEL_KEYS.contains(&head), "refusal names no scenario key: `{key}`: {reason}");
            assert!(!reason.is_empty(), "refusal of `{key}` gives no reason");
            None
        }
        Err(e @ ScenarioError::Io { .. }) => panic!("from_toml_str does no I/O, yet: {e}"),
    }
}

fn check_scenario(text: &str, s: &Scenario) {
    let table: toml::Table = text.parse().expect("text that from_toml_str accepts is a TOML table");
    fixed_lengths(&table);
    let room = s.room;

    // Room (scenario/mod.rs "Limits"; validate::room).
    assert!(room.size.iter().all(|&n| (1..=MAX_AXIS_CELLS).contains(&n)), "room.size {:?}", room.size);
    assert!(room.size.iter().map(|&n| n as u64).product::<u64>() <= MAX_ROOM_CELLS);
    assert!(room.cell.is_finite() && room.cell > 0.0, "room.cell {}", room.cell);
    let extent = room.extent();
    assert!(
        extent.iter().all(|e| e.is_finite()),
        "the room's extent {extent:?} m overflows (room.cell {:e})",
        room.cell
    );

    // Obstacles: non-empty boxes inside the room (ObstacleBox docs), their union is `obstacles`.
    assert_eq!(s.obstacles.room(), &room);
    for (i, b) in s.obstacle_boxes.iter().enumerate() {
        for a in 0..3 {
            assert!(
                0 <= b.min[a] && b.min[a] < b.max[a] && b.max[a] as i64 <= room.size[a] as i64,
                "obstacle[{i}]: {b}"
            );
        }
        assert!(s.obstacles.is_blocked(Cell(b.min)) && s.obstacles.is_blocked(Cell(b.max.map(|m| m - 1))));
    }
    if room.cell_count() <= FULL_OCCUPANCY_CHECK_CELLS {
        for c in room.cells() {
            let boxed = s.obstacle_boxes.iter().any(|b| b.contains(c));
            match s.obstacle_density {
                None => assert_eq!(s.obstacles.is_blocked(c), boxed, "cell {c}"),
                // Drawn cells and filled pockets come on top of the boxes.
                Some(_) => assert!(!boxed || s.obstacles.is_blocked(c), "cell {c} of a box is free"),
            }
        }
    }

    // UAVs (UavSetup docs; uavs::setups).
    let random = table.contains_key("random");
    let uav_tables = table.get("uav").and_then(|u| u.as_array());
    assert!(!s.uavs.is_empty(), "a scenario has at least one UAV");
    if let Some(tables) = uav_tables {
        assert!(!random, "[[uav]] and [random] together are refused");
        assert_eq!(tables.len(), s.uavs.len());
    }
    let (mut starts, mut goals) = (HashSet::new(), HashSet::new());
    for (i, u) in s.uavs.iter().enumerate() {
        assert_eq!(u.id as usize, i, "uavs[i].id == i");
        for (what, c) in [("start", u.start), ("goal", u.goal)] {
            assert!(room.contains(c), "uav[{i}].{what} {c} is outside the room {:?}", room.size);
            assert!(s.obstacles.is_free(c), "uav[{i}].{what} {c} is in an obstacle");
            assert!(!s.obstacle_boxes.iter().any(|b| b.contains(c)));
        }
        assert!(starts.insert(u.start), "uav[{i}].start {} is shared", u.start);
        assert!(goals.insert(u.goal), "uav[{i}].goal {} is shared", u.goal);

        let x = &u.initial;
        assert!(x.is_finite(), "uav[{i}] initial state is not finite: {x:?}");
        let cell = room.cell_containing(&x.x);
        assert!(cell.is_some_and(|c| s.obstacles.is_free(c)), "uav[{i}] starts at {:?} m, cell {cell:?}", x.x);
        assert!(orthogonality_error(&x.r) <= ROTATION_EXACT, "uav[{i}] attitude is off SO(3): {:?}", x.r);
        assert!(x.r.determinant() > 0.0, "uav[{i}] attitude is a reflection");

        let given = |key: &str| uav_tables.and_then(|t| t.get(i)).and_then(|t| t.get(key));
        if given("position").is_none() {
            // "At rest at the start cell's centre ... unless the file overrides it".
            assert_eq!(x.x, room.centre(u.start), "uav[{i}] starts at its start cell's centre");
            assert_eq!(cell, Some(u.start), "uav[{i}]: the centre of {} lies in cell {cell:?}", u.start);
        }
        if given("velocity").is_none() {
            assert!(x.v.iter().all(|&v| v == 0.0));
        }
        if given("angular_velocity").is_none() {
            assert!(x.omega.iter().all(|&w| w == 0.0));
        }
        match given("attitude") {
            None => assert_eq!(x.r, RigidBodyState::at_rest(x.x).r, "uav[{i}] starts level"),
            Some(attitude) => {
                written_attitude(i, attitude, &std::array::from_fn(|a| std::array::from_fn(|b| x.r[(a, b)])))
            }
        }
    }
    if random {
        // "all starts and goals are distinct" (scenario/mod.rs, the [random] draw).
        assert!(starts.is_disjoint(&goals), "a [random] draw gives 2N distinct cells");
        let n = table["random"].get("uavs").and_then(|n| n.as_integer()).expect("random.uavs");
        assert_eq!(n as usize, s.uavs.len());
    }

    // Parameters (validate.rs: finite and in range).
    let v = &s.vehicle;
    let positive = |name: &str, x: f64| assert!(x.is_finite() && x > 0.0, "{name} = {x:e}");
    positive("vehicle.mass", v.mass);
    v.inertia.iter().for_each(|&j| positive("vehicle.inertia", j));
    positive("vehicle.arm", v.arm);
    positive("vehicle.torque_coeff", v.torque_coeff);
    assert!(v.rotor_radius.is_finite() && v.rotor_radius >= 0.0, "vehicle.rotor_radius = {:e}", v.rotor_radius);
    let radius = v.collision_radius();
    positive("vehicle.radius", radius);
    // "at least `arm` and below half a cell"; "Default: arm + rotor_radius".
    assert!(v.arm <= radius && radius < room.cell / 2.0, "vehicle.radius {radius:e}, arm {:e}", v.arm);
    if v.radius.is_none() {
        assert_eq!(radius, v.arm + v.rotor_radius);
    }
    let weight = v.mass * GRAVITY;
    assert!(weight.is_finite(), "the weight m·g of vehicle.mass = {:e} kg overflows", v.mass);
    assert!(v.max_rotor_thrust.map_or(true, |t| t > 0.0), "vehicle.max_rotor_thrust {:?}", v.max_rotor_thrust);
    assert!(4.0 * v.rotor_limit() >= weight, "the UAV can hover");
    let c = &s.controller;
    for (key, gain) in [("kx", c.kx), ("kv", c.kv), ("kR", c.k_r), ("kOmega", c.k_omega)] {
        positive(key, gain);
    }
    assert!(c.heading.iter().all(|h| h.is_finite()) && (c.heading[0] != 0.0 || c.heading[1] != 0.0));
    let sim = &s.sim;
    for (key, x) in [
        ("sim.dt", sim.dt),
        ("sim.control_hz", sim.control_hz),
        ("sim.max_time", sim.max_time),
        ("sim.deadlock_time", sim.deadlock_time),
        ("sim.arrive_tol", sim.arrive_tol),
    ] {
        positive(key, x);
    }
    assert!(sim.arrive_tol < room.cell / 2.0);
    assert!(sim.steps_per_tick() >= 1, "sim: {} physics steps per tick", sim.steps_per_tick());
    let period = sim.tick_period();
    assert!(period.is_finite() && period > 0.0, "sim: tick period {period} s");
    positive("sensing.range", s.sensing.range);
    assert!(s.sensing.range >= 2.0 * room.cell + 2.0 * sim.arrive_tol);
    positive("policy.turn_time", s.policy.turn_time);
    assert!(s.policy.stuck_after >= 1);
}

/// An accepted attitude is the rotation its form stands for (scenario/mod.rs, "Attitudes").
/// (fixed_lengths has checked the shapes.)
fn written_attitude(i: usize, attitude: &toml::Value, r: &[[f64; 3]; 3]) {
    let number = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|n| n as f64)).expect("a number");
    let numbers = |v: &toml::Value| -> Vec<f64> { v.as_array().expect("a list").iter().map(number).collect() };
    let expected: [[f64; 3]; 3] = if let Some(rows) = attitude.as_array() {
        // "replaced by the nearest rotation": for ‖MᵀM − I‖ ≤ 1e-3, within 1e-3 of it.
        let m: Vec<Vec<f64>> = rows.iter().map(numbers).collect();
        let mut diff = 0.0;
        for (row, values) in m.iter().enumerate() {
            for (col, v) in values.iter().enumerate() {
                diff += (r[row][col] - v).powi(2);
            }
        }
        assert!(diff.sqrt() <= 1e-3, "uav[{i}] attitude moved {} from the matrix written", diff.sqrt());
        return;
    } else if let Some(angles) = attitude.get("rpy_deg") {
        // "R = Rz(yaw)·Ry(pitch)·Rx(roll)".
        let a = numbers(angles);
        let [(sr, cr), (sp, cp), (sy, cy)] = [0, 1, 2].map(|k| a[k].to_radians().sin_cos());
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    } else {
        // "{ quaternion = [w, x, y, z] }, scalar first ... divided by its norm".
        let q = numbers(attitude.get("quaternion").expect("an attitude table holds rpy_deg or quaternion"));
        let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() <= 1e-3, "uav[{i}] quaternion of norm {norm} accepted");
        let [w, x, y, z] = [0, 1, 2, 3].map(|k| q[k] / norm);
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    };
    for (row, values) in expected.iter().enumerate() {
        for (col, v) in values.iter().enumerate() {
            assert!(
                (r[row][col] - v).abs() <= 1e-12,
                "uav[{i}] attitude {r:?} is not the rotation {expected:?} written"
            );
        }
    }
}

/// Every fixed-length array in an accepted file has exactly its length: a longer one would be a
/// value the parser drops without a word (docs/files.md §1: an invalid value is refused, naming its
/// key).
fn fixed_lengths(table: &toml::Table) {
    let three = |key: String, value: Option<&toml::Value>| {
        if let Some(a) = value.and_then(|v| v.as_array()) {
            assert_eq!(a.len(), 3, "`{key}` = {} has {} elements, yet the file is accepted", value.unwrap(), a.len());
        }
    };
    let get = |t: &str, k: &str| table.get(t).and_then(|t| t.get(k));
    three("room.size".into(), get("room", "size"));
    three("vehicle.inertia".into(), get("vehicle", "inertia"));
    three("controller.heading".into(), get("controller", "heading"));
    let list = |t: &str| table.get(t).and_then(|v| v.as_array()).cloned().unwrap_or_default();
    for (i, b) in list("obstacle").iter().enumerate() {
        for k in ["min", "max"] {
            three(format!("obstacle[{i}].{k}"), b.get(k));
        }
    }
    for (i, u) in list("uav").iter().enumerate() {
        for k in ["start", "goal", "position", "velocity", "angular_velocity", "attitude"] {
            three(format!("uav[{i}].{k}"), u.get(k));
        }
        if let Some(rows) = u.get("attitude").and_then(|a| a.as_array()) {
            for (r, row) in rows.iter().enumerate() {
                three(format!("uav[{i}].attitude[{r}]"), Some(row));
            }
        }
        let attitude = |k: &str| u.get("attitude").and_then(|a| a.get(k)).and_then(|v| v.as_array());
        if let Some(angles) = attitude("rpy_deg") {
            assert_eq!(
                angles.len(),
                3,
                "`uav[{i}].attitude.rpy_deg` has {} elements, yet the file is accepted",
                angles.len()
            );
        }
        if let Some(q) = attitude("quaternion") {
            assert_eq!(q.len(), 4, "`uav[{i}].attitude.quaternion` has {} elements, yet the file is accepted", q.len());
        }
    }
}
