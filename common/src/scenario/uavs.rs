//! The UAVs of a scenario: `[[uav]]` tables checked and turned into [`UavSetup`]s, or the
//! seeded `[random]` draw. Ids are the order, 0, 1, ...

use std::collections::HashMap;

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

use super::file::{AttitudeFile, ScenarioFile, UavFile};
use super::MAX_UAVS;
use super::{random, Note, ObstacleBox, ScenarioError, UavSetup};
use crate::geometry::orthogonality_error;
use crate::grid::{Cell, Occupancy, Room};
use crate::state::RigidBodyState;

/// Largest ‖RᵀR − I‖ accepted for an attitude matrix: a matrix written with four significant
/// digits is about 2e-5 off, and the nearest rotation is then a fraction of a milliradian from
/// it, far below any visible tilt.
const ATTITUDE_TOLERANCE: f64 = 1e-3;

/// A unit quaternion's norm may be this far from 1.
const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// A matrix this close to orthonormal (‖RᵀR − I‖), or a quaternion whose norm is this close
/// to 1, is one written in full: snapping it is rounding, and the loader says nothing.
const WRITTEN_IN_FULL: f64 = 1e-9;

/// The UAVs of `file`; what the loader changed in an initial state (an attitude it snapped onto
/// SO(3)) goes to `notes`.
pub(super) fn setups(
    file: &ScenarioFile,
    obstacles: &Occupancy,
    notes: &mut Vec<Note>,
) -> Result<Vec<UavSetup>, ScenarioError> {
    let room = obstacles.room();
    match (&file.uav, &file.random) {
        (Some(_), Some(_)) => Err(ScenarioError::invalid(
            "random",
            "the file has both [[uav]] tables and a [random] table: give one or the other",
        )),
        (None, None) => Err(no_uavs()),
        (Some(list), None) if list.is_empty() => Err(no_uavs()),
        (Some(list), None) if list.len() > MAX_UAVS as usize => Err(ScenarioError::invalid(
            "uav",
            format!("{} UAVs are more than the limit of {MAX_UAVS} (one process each)", list.len()),
        )),
        (None, Some(r)) if r.uavs > MAX_UAVS => Err(ScenarioError::invalid(
            "random.uavs",
            format!("{} UAVs are more than the limit of {MAX_UAVS} (one process each)", r.uavs),
        )),
        (Some(list), None) => {
            let free = obstacles.free_count();
            if list.len() > free {
                return Err(ScenarioError::invalid(
                    "uav",
                    format!("{} UAVs cannot have distinct starts: the room has only {free} free cells", list.len()),
                ));
            }
            from_tables(list, &file.obstacle, obstacles, notes)
        }
        (None, Some(r)) => {
            if r.uavs == 0 {
                return Err(ScenarioError::invalid("random.uavs", "must be at least 1"));
            }
            let needed = 2 * r.uavs as u64;
            let free = obstacles.free_count() as u64;
            if needed > free {
                return Err(ScenarioError::invalid(
                    "random.uavs",
                    format!(
                        "{} UAVs need {needed} distinct free cells ({} starts and {} goals, all drawn distinct), but \
                         the room has only {free}",
                        r.uavs, r.uavs, r.uavs
                    ),
                ));
            }
            let pairs = random::draw_starts_and_goals(obstacles, r.uavs as usize, file.seed);
            Ok(pairs
                .into_iter()
                .enumerate()
                .map(|(id, (start, goal))| UavSetup {
                    id: id as u32,
                    start,
                    goal,
                    initial: RigidBodyState::at_rest(room.centre(start)),
                })
                .collect())
        }
    }
}

fn no_uavs() -> ScenarioError {
    ScenarioError::invalid("uav", "the scenario has no UAVs: add [[uav]] tables or a [random] table")
}

fn from_tables(
    list: &[UavFile],
    boxes: &[ObstacleBox],
    obstacles: &Occupancy,
    notes: &mut Vec<Note>,
) -> Result<Vec<UavSetup>, ScenarioError> {
    let room = obstacles.room();
    let mut starts: HashMap<Cell, usize> = HashMap::new();
    let mut goals: HashMap<Cell, usize> = HashMap::new();
    let mut setups = Vec::with_capacity(list.len());
    for (i, u) in list.iter().enumerate() {
        let start = Cell(u.start);
        let goal = Cell(u.goal);
        free_cell(&format!("uav[{i}].start"), start, room, boxes)?;
        free_cell(&format!("uav[{i}].goal"), goal, room, boxes)?;
        if let Some(other) = starts.insert(start, i) {
            return Err(ScenarioError::invalid(
                format!("uav[{i}].start"),
                format!("{start} is also the start of uav[{other}]: two UAVs cannot start in one cell"),
            ));
        }
        if let Some(other) = goals.insert(goal, i) {
            return Err(ScenarioError::invalid(
                format!("uav[{i}].goal"),
                format!("{goal} is also the goal of uav[{other}]: two UAVs cannot both settle in one cell"),
            ));
        }
        setups.push(UavSetup { id: i as u32, start, goal, initial: initial_state(i, u, room, boxes, notes)? });
    }
    Ok(setups)
}

/// `c` must be in the room and in no obstacle box.
fn free_cell(key: &str, c: Cell, room: &Room, boxes: &[ObstacleBox]) -> Result<(), ScenarioError> {
    if !room.contains(c) {
        return Err(ScenarioError::invalid(key, format!("{c} is outside the room of size {:?}", room.size)));
    }
    match boxes.iter().position(|b| b.contains(c)) {
        Some(k) => Err(ScenarioError::invalid(key, format!("{c} is inside obstacle[{k}] ({})", boxes[k]))),
        None => Ok(()),
    }
}

fn initial_state(
    i: usize,
    u: &UavFile,
    room: &Room,
    boxes: &[ObstacleBox],
    notes: &mut Vec<Note>,
) -> Result<RigidBodyState, ScenarioError> {
    let finite = |name: &str, v: [f64; 3]| -> Result<Vector3<f64>, ScenarioError> {
        if v.iter().all(|c| c.is_finite()) {
            Ok(Vector3::from(v))
        } else {
            Err(ScenarioError::invalid(format!("uav[{i}].{name}"), format!("must be finite, got {v:?}")))
        }
    };
    let x = match u.position {
        Some(p) => {
            let x = finite("position", p)?;
            let key = format!("uav[{i}].position");
            let Some(cell) = room.cell_containing(&x) else {
                let e = room.extent();
                return Err(ScenarioError::invalid(
                    key,
                    format!("{p:?} m is outside the room, which spans [0, {}) × [0, {}) × [0, {}) m", e.x, e.y, e.z),
                ));
            };
            if let Some(k) = boxes.iter().position(|b| b.contains(cell)) {
                return Err(ScenarioError::invalid(
                    key,
                    format!("{p:?} m lies in cell {cell}, inside obstacle[{k}] ({})", boxes[k]),
                ));
            }
            x
        }
        None => room.centre(Cell(u.start)),
    };
    let v = u.velocity.map(|v| finite("velocity", v)).transpose()?.unwrap_or_else(Vector3::zeros);
    let omega = u.angular_velocity.map(|w| finite("angular_velocity", w)).transpose()?.unwrap_or_else(Vector3::zeros);
    let r = match u.attitude {
        Some(attitude) => {
            let key = format!("uav[{i}].attitude");
            let (r, note) = rotation(&key, attitude)?;
            notes.extend(note.map(|text| Note { key, text }));
            r
        }
        None => Matrix3::identity(),
    };
    Ok(RigidBodyState { x, v, r, omega })
}

/// The rotation an `attitude` stands for, exactly on SO(3) so that the integrator starts there,
/// and a note when it is not exactly what was written.
fn rotation(key: &str, attitude: AttitudeFile) -> Result<(Matrix3<f64>, Option<String>), ScenarioError> {
    match attitude {
        AttitudeFile::Rows(rows) => from_rows(key, rows),
        AttitudeFile::RpyDeg(angles) => Ok((from_rpy_deg(key, angles)?, None)),
        AttitudeFile::Quaternion(q) => from_quaternion(key, q),
    }
}

/// A matrix within [`ATTITUDE_TOLERANCE`] of orthonormal, replaced by the nearest rotation (the
/// orthogonal polar factor U Vᵀ of its SVD), so that a matrix written with a few digits still
/// starts the integrator exactly on SO(3).
fn from_rows(key: &str, rows: [[f64; 3]; 3]) -> Result<(Matrix3<f64>, Option<String>), ScenarioError> {
    if !rows.iter().flatten().all(|c| c.is_finite()) {
        return Err(ScenarioError::invalid(key, format!("must be finite, got {rows:?}")));
    }
    let m = Matrix3::from_fn(|r, c| rows[r][c]);
    let error = orthogonality_error(&m);
    if error > ATTITUDE_TOLERANCE {
        return Err(ScenarioError::invalid(
            key,
            format!(
                "{rows:?} is not a rotation: ‖RᵀR − I‖ = {error:.1e} exceeds {ATTITUDE_TOLERANCE:e} (rows must be \
                 orthonormal; {{ rpy_deg = [roll, pitch, yaw] }} or {{ quaternion = [w, x, y, z] }} are easier to \
                 write)"
            ),
        ));
    }
    if m.determinant() < 0.0 {
        return Err(ScenarioError::invalid(
            key,
            format!("{rows:?} is a reflection (det = {}), not a rotation", m.determinant()),
        ));
    }
    let svd = m.svd(true, true);
    let r = svd.u.expect("U was requested") * svd.v_t.expect("Vᵀ was requested");
    let note = (error > WRITTEN_IN_FULL).then(|| {
        format!(
            "{rows:?} is {error:.1e} off orthonormal (‖RᵀR − I‖); flying the nearest rotation, which differs from it \
             by at most {:.1e} in any entry",
            (r - m).abs().max()
        )
    });
    Ok((r, note))
}

/// R = Rz(yaw)·Ry(pitch)·Rx(roll) of angles in degrees: roll about the world's x axis first,
/// then pitch about y, then yaw about z.
fn from_rpy_deg(key: &str, angles: [f64; 3]) -> Result<Matrix3<f64>, ScenarioError> {
    if !angles.iter().all(|a| a.is_finite()) {
        return Err(ScenarioError::invalid(key, format!("rpy_deg must be finite, got {angles:?}")));
    }
    let [roll, pitch, yaw] = angles.map(f64::to_radians);
    let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), roll);
    let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), pitch);
    let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
    Ok((rz * ry * rx).into_inner())
}

/// A quaternion [w, x, y, z] whose norm is within [`QUATERNION_NORM_TOLERANCE`] of 1,
/// normalised.
fn from_quaternion(key: &str, q: [f64; 4]) -> Result<(Matrix3<f64>, Option<String>), ScenarioError> {
    if !q.iter().all(|c| c.is_finite()) {
        return Err(ScenarioError::invalid(key, format!("quaternion must be finite, got {q:?}")));
    }
    let [w, x, y, z] = q;
    let quaternion = Quaternion::new(w, x, y, z);
    let norm = quaternion.norm();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(ScenarioError::invalid(
            key,
            format!(
                "quaternion {q:?} has norm {norm}, not 1: a unit quaternion [w, x, y, z] (scalar first) is needed, \
                 its norm within {QUATERNION_NORM_TOLERANCE:e} of 1"
            ),
        ));
    }
    let note = ((norm - 1.0).abs() > WRITTEN_IN_FULL)
        .then(|| format!("quaternion {q:?} has norm {norm}; flying it divided by its norm"));
    Ok((UnitQuaternion::from_quaternion(quaternion).to_rotation_matrix().into_inner(), note))
}
