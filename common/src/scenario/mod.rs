//! The TOML scenario file (docs/files.md §1): what room, which obstacles, which UAVs with which
//! starts, goals and initial states, and every parameter table.
//!
//! [`Scenario::from_toml_str`] parses the file with serde (unknown keys are errors naming the
//! key and line), then validates it; a [`Scenario`] that exists is one the world and the agents
//! can run without further checks. Every rejection is a [`ScenarioError::Invalid`] naming the
//! key by its TOML path (`uav[2].goal`, `sim.control_hz`, ...) and saying what is wrong. A value
//! accepted but not used exactly as written (an attitude matrix written with a few digits,
//! snapped onto SO(3)) leaves a [`Note`] in [`Scenario::notes`] for the caller to show.
//!
//! # Layout
//! - `file`: the raw serde tables, exactly as written.
//! - `validate`: checks on the room, the obstacles and the parameter tables.
//! - `uavs`: the `[[uav]]` tables checked and turned into [`UavSetup`]s.
//! - `random`: the seeded draw behind `[random]`.
//!
//! # Limits
//! A room has at most [`MAX_AXIS_CELLS`] cells along each axis and [`MAX_ROOM_CELLS`] in all:
//! the world and every agent hold dense per-cell maps of the room, and these bounds keep one
//! such map within tens of megabytes.
//!
//! # What is allowed on purpose
//! - A UAV whose start is another UAV's goal: that is the paper's stalemate, which the
//!   coordination rules must resolve (or report).
//! - A UAV whose start equals its own goal: it arrives at once and hovers (Lee 2010's
//!   recovery case is such a UAV with an attitude override).
//! - An initial `position` away from the start cell's centre, as long as it lies in the room
//!   and not in an obstacle (a disturbed start; the UAV's cell of departure is still `start`).
//! - `vehicle.max_rotor_thrust = inf`: rotors without an upper limit, and
//!   `vehicle.reversible_rotors = true`: rotors that push backwards too (Lee 2010's runs have
//!   both).
//!
//! # Attitudes
//! `uav[i].attitude` is written in one of three forms:
//! - `[[r11, r12, r13], [r21, r22, r23], [r31, r32, r33]]`, the rotation matrix by rows (body
//!   to world). One within 1e-3 of orthonormal (‖RᵀR − I‖, so four written digits do) is
//!   replaced by the nearest rotation, with a note unless it was orthonormal to 1e-9.
//! - `{ rpy_deg = [roll, pitch, yaw] }` in degrees: R = Rz(yaw)·Ry(pitch)·Rx(roll), i.e. roll
//!   about the world's x axis first, then pitch about y, then yaw about z.
//! - `{ quaternion = [w, x, y, z] }`, scalar first: its norm must be within 1e-3 of 1; it is
//!   divided by its norm (with a note unless the norm was 1 to 1e-9).
//!
//! # The `[random]` draw
//! Part of the file format: the same file gives the same UAVs on every machine.
//! 1. List the free cells (in the room, not in an obstacle) in index order: x fastest, then y,
//!    then z ([`Room::index`]).
//! 2. Seed `rand_chacha::ChaCha8Rng::seed_from_u64(seed)`.
//! 3. Run the first 2N steps of a Fisher–Yates shuffle: for i = 0, 1, ..., 2N − 1 draw
//!    j = `rng.gen_range(i as u64..len as u64)` (rand 0.8's uniform integer range, on u64 so
//!    that 32- and 64-bit targets agree) and swap entries i and j.
//! 4. UAV i starts at entry i and goes to entry N + i, at rest at the cell's centre, level.
//!
//! With `[random] obstacles = d` (a fraction in [0, 1)), obstacles are drawn first, with the
//! same seed on ChaCha stream 1 ([`random::OBSTACLE_STREAM`]): k = round(d × cells) cells are
//! the first k steps of a Fisher–Yates shuffle of all the room's cell indices, blocked on top
//! of the `[[obstacle]]` boxes; then every free cell outside the largest 6-connected free
//! region (ties: the one holding the lowest index) is blocked too, so every goal can be
//! reached from every start. The UAVs are drawn from the free cells that remain.
//!
//! The 2N cells are thus a uniform draw without replacement: all starts and goals are
//! distinct, so a random scenario never contains the start-on-another's-goal stalemate (write
//! `[[uav]]` tables for that, as `scenarios/goal_swap.toml` does).

mod file;
pub mod random;
mod uavs;
mod validate;

use std::io;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::grid::{Cell, Occupancy, Room};
use crate::params::{
    ControllerGains, EstimateParams, FailsafeParams, MotionParams, PolicyParams, SensingParams, SimParams,
    VehicleParams, WindParams,
};
use crate::state::RigidBodyState;

/// Most cells a room may have along one axis.
pub const MAX_AXIS_CELLS: u32 = 4096;
/// Most cells a room may have in all (2²⁴; a dense map of bytes is then 16 MiB).
pub const MAX_ROOM_CELLS: u64 = 1 << 24;

/// The most UAVs a scenario may have: each is a process of its own.
pub const MAX_UAVS: u32 = 1024;

/// A validated scenario: everything a run needs, with every default filled in.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    /// Seed of the `[random]` draw and of anything else random in a run.
    pub seed: u64,
    pub room: Room,
    /// The `[[obstacle]]` boxes as written, in file order (error messages and viewers name
    /// them by index).
    pub obstacle_boxes: Vec<ObstacleBox>,
    /// `[random] obstacles`: the fraction of cells drawn as obstacles besides the boxes.
    pub obstacle_density: Option<f64>,
    /// The union of the boxes and the drawn cells: the ground truth the world senses from.
    pub obstacles: Occupancy,
    /// One per UAV; `uavs[i].id == i`.
    pub uavs: Vec<UavSetup>,
    pub vehicle: VehicleParams,
    pub controller: ControllerGains,
    pub sim: SimParams,
    pub sensing: SensingParams,
    pub policy: PolicyParams,
    pub failsafe: FailsafeParams,
    pub motion: MotionParams,
    /// `[wind]` as written; `None` when the file has no such table.
    pub wind: Option<WindParams>,
    /// `[estimate]` as written; `None` when the file has no such table: every agent is told its
    /// true state.
    pub estimate: Option<EstimateParams>,
    /// What the loader changed in what the file says, in file order; the world logs them.
    pub notes: Vec<Note>,
}

/// A value the loader accepted but does not use exactly as written, and what it uses instead.
#[derive(Debug, Clone, PartialEq)]
pub struct Note {
    /// The TOML path of the value, like [`ScenarioError::Invalid`]'s.
    pub key: String,
    pub text: String,
}

impl std::fmt::Display for Note {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "`{}`: {}", self.key, self.text)
    }
}

/// An `[[obstacle]]` table: the box of cells `min ≤ (i, j, k) < max` (min inclusive, max
/// exclusive), which must be non-empty and lie inside the room.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleBox {
    #[serde(deserialize_with = "crate::exact::array")]
    pub min: [i32; 3],
    #[serde(deserialize_with = "crate::exact::array")]
    pub max: [i32; 3],
}

impl ObstacleBox {
    pub fn contains(&self, c: Cell) -> bool {
        (0..3).all(|a| self.min[a] <= c.0[a] && c.0[a] < self.max[a])
    }

    /// Every cell of the box, x fastest.
    pub fn cells(&self) -> impl Iterator<Item = Cell> + '_ {
        let [x0, y0, z0] = self.min;
        let [x1, y1, z1] = self.max;
        (z0..z1).flat_map(move |k| (y0..y1).flat_map(move |j| (x0..x1).map(move |i| Cell::new(i, j, k))))
    }
}

impl std::fmt::Display for ObstacleBox {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "min {}, max {}", Cell(self.min), Cell(self.max))
    }
}

/// One UAV: its id (its index in the file or the draw), where it starts, where it must go,
/// and its initial rigid-body state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavSetup {
    pub id: u32,
    pub start: Cell,
    pub goal: Cell,
    /// At rest at the start cell's centre with R = I unless the file overrides it. An
    /// attitude from the file is exactly on SO(3), so that the integrator starts there: the
    /// nearest rotation to a matrix written (within 1e-3 of it), or the rotation of the
    /// angles or the normalised quaternion written (module docs, "Attitudes").
    pub initial: RigidBodyState,
}

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read scenario file {}: {source}", path.display())]
    Io { path: PathBuf, source: io::Error },
    /// toml's own message: it names the key, the line and the column.
    #[error("cannot parse scenario: {0}")]
    Parse(String),
    /// A value that parses but cannot be run; `key` is its TOML path.
    #[error("invalid scenario: `{key}`: {reason}")]
    Invalid { key: String, reason: String },
}

impl ScenarioError {
    fn invalid(key: impl Into<String>, reason: impl Into<String>) -> Self {
        ScenarioError::Invalid { key: key.into(), reason: reason.into() }
    }
}

impl Scenario {
    /// Parses and validates a scenario file's text.
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        let file: file::ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        // These parameter tables also travel on the wire (postcard, fixed-size arrays), so
        // their length check is here rather than in their Deserialize.
        let value: toml::Table = text.parse().map_err(|e: toml::de::Error| ScenarioError::Parse(e.to_string()))?;
        for (table, key) in [("vehicle", "inertia"), ("controller", "heading")] {
            if let Some(list) = value.get(table).and_then(|t| t.get(key)).and_then(toml::Value::as_array) {
                if list.len() != 3 {
                    return Err(ScenarioError::invalid(
                        &format!("{table}.{key}"),
                        format!("expected a list of 3 numbers, found {}", list.len()),
                    ));
                }
            }
        }
        let room = validate::room(&file.room)?;
        let mut obstacles = validate::obstacles(&room, &file.obstacle)?;
        let obstacle_density = file.random.as_ref().and_then(|r| r.obstacles);
        if let Some(density) = obstacle_density {
            validate::obstacle_density(density)?;
            random::add_random_obstacles(&mut obstacles, density, file.seed);
        }
        validate::vehicle(&room, &file.vehicle)?;
        validate::controller(&file.controller)?;
        validate::sim(&room, &file.sim)?;
        validate::sensing(&room, &file.sim, &file.sensing)?;
        validate::policy(&file.policy)?;
        validate::downwash_clearance(&room, &file.sensing, &file.policy)?;
        validate::failsafe(&file.failsafe)?;
        validate::motion(&room, &file.vehicle, &file.sensing, &file.motion)?;
        if let Some(wind) = &file.wind {
            validate::wind(wind)?;
        }
        if let Some(estimate) = &file.estimate {
            validate::estimate(estimate)?;
        }
        let mut controller = file.controller.clone();
        let disturbed = has_air(file.wind.as_ref(), &file.vehicle) || file.estimate.is_some();
        controller.integral = Some(controller.integral.unwrap_or(disturbed));
        let filter = if file.estimate.is_some() { ControllerGains::NOISY_VELOCITY_FILTER } else { 0.0 };
        controller.velocity_filter = Some(controller.velocity_filter.unwrap_or(filter));
        controller.limit_yaw = Some(controller.limit_yaw.unwrap_or(disturbed));
        let mut notes = Vec::new();
        let uavs = uavs::setups(&file, &obstacles, &mut notes)?;
        Ok(Scenario {
            name: file.name,
            seed: file.seed,
            room,
            obstacle_boxes: file.obstacle,
            obstacle_density,
            obstacles,
            uavs,
            vehicle: file.vehicle,
            controller,
            sim: file.sim,
            sensing: file.sensing,
            policy: file.policy,
            failsafe: file.failsafe,
            motion: file.motion,
            wind: file.wind,
            estimate: file.estimate,
            notes,
        })
    }

    /// Reads, parses and validates the scenario file at `path`.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| ScenarioError::Io { path: path.to_path_buf(), source })?;
        Self::from_toml_str(&text)
    }

    pub fn uav_count(&self) -> usize {
        self.uavs.len()
    }

    /// Whether the UAVs fly in air that pushes them: a `[wind]` table, `vehicle.drag_area` or
    /// `vehicle.downwash = true`. Without air the world integrates the paper's model as it stands.
    pub fn has_air(&self) -> bool {
        has_air(self.wind.as_ref(), &self.vehicle)
    }

    /// The wind the UAVs fly in: `[wind]`, or still air of the default density.
    pub fn wind_or_still(&self) -> WindParams {
        self.wind.clone().unwrap_or_default()
    }
}

fn has_air(wind: Option<&WindParams>, vehicle: &VehicleParams) -> bool {
    wind.is_some() || vehicle.drag_area.is_some() || vehicle.downwash
}

#[cfg(test)]
mod tests;
