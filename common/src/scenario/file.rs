//! The scenario file as written (SPEC §5): raw serde tables that mirror the TOML one to one.
//! Every table denies unknown keys, so a typo is an error naming the key and its line instead
//! of a silently ignored setting. Nothing here is checked beyond its type; see
//! [`super::validate`] and [`super::uavs`] for the checks that turn this into a
//! [`super::Scenario`].

use serde::Deserialize;

use super::ObstacleBox;
use crate::params::{ControllerGains, FailsafeParams, PolicyParams, SensingParams, SimParams, VehicleParams};

/// The whole file. Missing tables and keys take the paper's values.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ScenarioFile {
    /// Default "unnamed".
    #[serde(default = "default_name")]
    pub name: String,
    /// Default 7. TOML integers are signed 64-bit, so seeds above 2⁶³ − 1 cannot be written.
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default)]
    pub room: RoomFile,
    #[serde(default)]
    pub obstacle: Vec<ObstacleBox>,
    /// `None` when the file has no `uav` key at all, which the check for "both `[[uav]]` and
    /// `[random]`" must tell apart from an explicit empty list.
    pub uav: Option<Vec<UavFile>>,
    pub random: Option<RandomFile>,
    #[serde(default)]
    pub vehicle: VehicleParams,
    #[serde(default)]
    pub controller: ControllerGains,
    #[serde(default)]
    pub sim: SimParams,
    #[serde(default)]
    pub sensing: SensingParams,
    #[serde(default)]
    pub policy: PolicyParams,
    #[serde(default)]
    pub failsafe: FailsafeParams,
}

fn default_name() -> String {
    "unnamed".to_owned()
}

fn default_seed() -> u64 {
    7
}

/// `[room]`. Default: the paper's 12 × 12 × 12 cells of 1 m.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct RoomFile {
    /// Cells along x, y, z.
    #[serde(deserialize_with = "crate::exact::array")]
    pub size: [u32; 3],
    /// Cell edge (m).
    pub cell: f64,
}

impl Default for RoomFile {
    fn default() -> Self {
        Self { size: [12, 12, 12], cell: 1.0 }
    }
}

/// One `[[uav]]` table. Start and goal are required; the initial state defaults to rest at
/// the start cell's centre, level.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct UavFile {
    #[serde(deserialize_with = "crate::exact::array")]
    pub start: [i32; 3],
    #[serde(deserialize_with = "crate::exact::array")]
    pub goal: [i32; 3],
    /// Initial position (m).
    #[serde(default, deserialize_with = "crate::exact::option_array")]
    pub position: Option<[f64; 3]>,
    /// Initial velocity (m/s).
    #[serde(default, deserialize_with = "crate::exact::option_array")]
    pub velocity: Option<[f64; 3]>,
    /// Initial attitude R as its three rows.
    #[serde(default, deserialize_with = "crate::exact::option_matrix3")]
    pub attitude: Option<[[f64; 3]; 3]>,
    /// Initial body angular velocity Ω (rad/s).
    #[serde(default, deserialize_with = "crate::exact::option_array")]
    pub angular_velocity: Option<[f64; 3]>,
}

/// `[random]`: UAVs with seeded starts and goals instead of `[[uav]]` tables.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RandomFile {
    pub uavs: u32,
}
