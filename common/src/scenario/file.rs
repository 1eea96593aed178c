//! The scenario file as written (docs/files.md §1): raw serde tables that mirror the TOML one to
//! one. Every table denies unknown keys, so a typo is an error naming the key and its line instead
//! of a silently ignored setting. Nothing here is checked beyond its type; see [`super::validate`]
//! and [`super::uavs`] for the checks that turn this into a [`super::Scenario`].

use std::fmt;

use serde::de::value::{MapAccessDeserializer, SeqAccessDeserializer};
use serde::de::{Deserializer, Error, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;

use super::ObstacleBox;
use crate::params::{
    ControllerGains, EstimateParams, FailsafeParams, MotionParams, PolicyParams, SensingParams, SimParams,
    VehicleParams, WindParams,
};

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
    #[serde(default)]
    pub motion: MotionParams,
    pub wind: Option<WindParams>,
    pub estimate: Option<EstimateParams>,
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
    /// Initial attitude R.
    #[serde(default)]
    pub attitude: Option<AttitudeFile>,
    /// Initial body angular velocity Ω (rad/s).
    #[serde(default, deserialize_with = "crate::exact::option_array")]
    pub angular_velocity: Option<[f64; 3]>,
}

/// `[random]`: UAVs with seeded starts and goals instead of `[[uav]]` tables.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RandomFile {
    pub uavs: u32,
    /// The fraction of the room's cells drawn as obstacles from the seed, in [0, 1), added to
    /// the `[[obstacle]]` boxes; isolated pockets are filled (`random::obstacles`).
    #[serde(default)]
    pub obstacles: Option<f64>,
}

/// `attitude` as written, in one of three forms. What each must satisfy is checked in
/// [`super::uavs`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum AttitudeFile {
    /// `[[r11, r12, r13], [r21, r22, r23], [r31, r32, r33]]`: the rotation matrix by rows.
    Rows([[f64; 3]; 3]),
    /// `{ rpy_deg = [roll, pitch, yaw] }` in degrees: R = Rz(yaw)·Ry(pitch)·Rx(roll).
    RpyDeg([f64; 3]),
    /// `{ quaternion = [w, x, y, z] }`: a unit quaternion, scalar first.
    Quaternion([f64; 4]),
}

/// The two table forms of `attitude`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AttitudeTable {
    #[serde(default, deserialize_with = "crate::exact::option_array")]
    rpy_deg: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "crate::exact::option_array")]
    quaternion: Option<[f64; 4]>,
}

/// An array is a matrix, a table one of the other two forms: the form is told by its shape
/// rather than by trying each in turn (serde's untagged enums), so an error names what is wrong
/// within the form written.
impl<'de> Deserialize<'de> for AttitudeFile {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Forms;
        impl<'de> Visitor<'de> for Forms {
            type Value = AttitudeFile;

            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "a rotation matrix as three rows of three numbers, { rpy_deg = [roll, pitch, yaw] } (degrees) \
                     or { quaternion = [w, x, y, z] }",
                )
            }

            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<AttitudeFile, A::Error> {
                crate::exact::matrix3(SeqAccessDeserializer::new(seq)).map(AttitudeFile::Rows)
            }

            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<AttitudeFile, A::Error> {
                let table = AttitudeTable::deserialize(MapAccessDeserializer::new(map))?;
                match (table.rpy_deg, table.quaternion) {
                    (Some(angles), None) => Ok(AttitudeFile::RpyDeg(angles)),
                    (None, Some(q)) => Ok(AttitudeFile::Quaternion(q)),
                    (Some(_), Some(_)) => Err(A::Error::custom("give either rpy_deg or quaternion, not both")),
                    (None, None) => Err(A::Error::custom(
                        "an attitude table needs rpy_deg = [roll, pitch, yaw] (degrees) or quaternion = [w, x, y, z]",
                    )),
                }
            }
        }
        d.deserialize_any(Forms)
    }
}
