//! Checks on the room, the obstacles and the parameter tables: every value the world, the
//! controller or the coordination rules divide by, take a root of, or loop over must be
//! finite and in range, so that a run never starts from a file that cannot work.

use nalgebra::Vector3;

use super::file::RoomFile;
use super::{ObstacleBox, ScenarioError, MAX_AXIS_CELLS, MAX_ROOM_CELLS};
use crate::grid::{Occupancy, Room};
use crate::params::{
    ControllerGains, EstimateParams, FailsafeParams, MotionKind, MotionParams, PolicyParams, SensingParams, SimParams,
    VehicleParams, WindParams,
};
use crate::GRAVITY;

/// Tolerance on 1/(dt·control_hz) being a whole number, relative.
const STEP_RATIO_TOLERANCE: f64 = 1e-9;

/// A heading whose angle θ to e3 has sin θ at or below this is treated as vertical: the
/// controller's b2c = b3c × b1d would be nearly zero at hover and its direction dominated
/// by rounding.
const MIN_HEADING_TILT: f64 = 1e-6;

/// `key` must be finite and > 0.
fn positive(key: &str, value: f64) -> Result<(), ScenarioError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ScenarioError::invalid(key, format!("must be a finite number > 0, got {value}")))
    }
}

pub(super) fn room(file: &RoomFile) -> Result<Room, ScenarioError> {
    let size = file.size;
    if size.contains(&0) {
        return Err(ScenarioError::invalid(
            "room.size",
            format!("{size:?} is empty: every axis needs at least 1 cell"),
        ));
    }
    if let Some(axis) = size.iter().position(|&s| s > MAX_AXIS_CELLS) {
        return Err(ScenarioError::invalid(
            "room.size",
            format!("{size:?} has {} cells along {}, more than the limit of {MAX_AXIS_CELLS}", size[axis], AXES[axis]),
        ));
    }
    let total: u64 = size.iter().map(|&s| s as u64).product();
    if total > MAX_ROOM_CELLS {
        return Err(ScenarioError::invalid(
            "room.size",
            format!("{size:?} has {total} cells, more than the limit of {MAX_ROOM_CELLS}"),
        ));
    }
    positive("room.cell", file.cell)?;
    let longest = size.iter().copied().max().unwrap_or(1) as f64 * file.cell;
    if !longest.is_finite() || longest > MAX_EXTENT_M {
        return Err(ScenarioError::invalid(
            "room.cell",
            format!(
                "{} m cells make the room {longest:e} m long, more than the limit of {MAX_EXTENT_M:e} m",
                file.cell
            ),
        ));
    }
    Ok(Room { size, cell: file.cell })
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// Beyond these the arithmetic of the model loses its meaning (products overflow); no real
/// room or vehicle comes near.
const MAX_EXTENT_M: f64 = 1e6;
const MAX_MASS_KG: f64 = 1e6;

/// `[random] obstacles`: a fraction of the room's cells, in [0, 1).
pub(super) fn obstacle_density(density: f64) -> Result<(), ScenarioError> {
    if !(0.0..1.0).contains(&density) {
        return Err(ScenarioError::invalid(
            "random.obstacles",
            format!("{density} is outside [0, 1): it is the fraction of the room's cells drawn as obstacles"),
        ));
    }
    Ok(())
}

/// Checks every box and returns their union.
pub(super) fn obstacles(room: &Room, boxes: &[ObstacleBox]) -> Result<Occupancy, ScenarioError> {
    let mut occupancy = Occupancy::empty(*room);
    for (i, b) in boxes.iter().enumerate() {
        if let Some(axis) = (0..3).find(|&a| b.min[a] >= b.max[a]) {
            return Err(ScenarioError::invalid(
                format!("obstacle[{i}].max"),
                format!(
                    "the box ({b}) is empty along {}: max must exceed min on every axis (max is exclusive)",
                    AXES[axis]
                ),
            ));
        }
        if let Some(axis) = (0..3).find(|&a| b.min[a] < 0) {
            return Err(ScenarioError::invalid(
                format!("obstacle[{i}].min"),
                format!("the box ({b}) reaches outside the room along {}: min must be ≥ 0", AXES[axis]),
            ));
        }
        if let Some(axis) = (0..3).find(|&a| b.max[a] as i64 > room.size[a] as i64) {
            return Err(ScenarioError::invalid(
                format!("obstacle[{i}].max"),
                format!(
                    "the box ({b}) reaches outside the room of size {:?} along {}: max must be ≤ {}",
                    room.size, AXES[axis], room.size[axis]
                ),
            ));
        }
        b.cells().for_each(|c| occupancy.block(c));
    }
    Ok(occupancy)
}

pub(super) fn vehicle(room: &Room, v: &VehicleParams) -> Result<(), ScenarioError> {
    positive("vehicle.mass", v.mass)?;
    if !(v.mass * GRAVITY).is_finite() || v.mass > MAX_MASS_KG {
        return Err(ScenarioError::invalid(
            "vehicle.mass",
            format!("{} kg is more than the limit of {MAX_MASS_KG:e} kg", v.mass),
        ));
    }
    for (axis, &j) in v.inertia.iter().enumerate() {
        if !(j.is_finite() && j > 0.0) {
            return Err(ScenarioError::invalid(
                "vehicle.inertia",
                format!("J{axis}{axis} must be a finite number > 0, got {j}", axis = axis + 1),
            ));
        }
    }
    positive("vehicle.arm", v.arm)?;
    positive("vehicle.torque_coeff", v.torque_coeff)?;
    if !(v.rotor_radius.is_finite() && v.rotor_radius >= 0.0) {
        return Err(ScenarioError::invalid(
            "vehicle.rotor_radius",
            format!("must be a finite number >= 0, got {}", v.rotor_radius),
        ));
    }
    if let Some(r) = v.radius {
        positive("vehicle.radius", r)?;
    }
    let radius = v.collision_radius();
    let source = match v.radius {
        Some(r) => format!("{r} m"),
        // Rounded to nanometres, so that 0.315 + 0.1 reads 0.415.
        None => format!("the default arm + rotor_radius = {} + {} = {} m", v.arm, v.rotor_radius, nanometres(radius)),
    };
    if radius < v.arm {
        return Err(ScenarioError::invalid(
            "vehicle.radius",
            format!(
                "{source} is smaller than vehicle.arm = {} m: the rotors would lie outside the collision sphere and \
                 their contacts go uncounted; leave radius out for arm + rotor_radius = {} m",
                v.arm,
                nanometres(v.arm + v.rotor_radius)
            ),
        ));
    }
    if radius >= room.cell / 2.0 {
        return Err(ScenarioError::invalid(
            "vehicle.radius",
            format!(
                "{source} does not fit in a cell of {} m: the radius must be below half a cell ({} m)",
                room.cell,
                room.cell / 2.0
            ),
        ));
    }
    if let Some(limit) = v.max_rotor_thrust {
        if limit.is_nan() || limit <= 0.0 {
            return Err(ScenarioError::invalid(
                "vehicle.max_rotor_thrust",
                format!("must be > 0 (or inf for rotors without a limit), got {limit}"),
            ));
        }
    }
    if v.downwash && v.rotor_radius == 0.0 {
        return Err(ScenarioError::invalid(
            "vehicle.downwash",
            "needs rotors of some size: the wake's speed is √(T / 2ρA) over the discs' area A, and \
             vehicle.rotor_radius = 0 makes A = 0",
        ));
    }
    if let Some(area) = v.drag_area {
        if let Some(a) = area.iter().find(|a| !(a.is_finite() && **a >= 0.0)) {
            return Err(ScenarioError::invalid(
                "vehicle.drag_area",
                format!("each C_D·A must be a finite number >= 0 [m²], got {a} in {area:?}"),
            ));
        }
    }
    let weight = v.mass * GRAVITY;
    if 4.0 * v.rotor_limit() < weight {
        return Err(ScenarioError::invalid(
            "vehicle.max_rotor_thrust",
            format!(
                "the UAV cannot hover: 4 rotors × {} N lift less than m·g = {weight} N; each rotor needs at least {} N",
                v.rotor_limit(),
                weight / 4.0
            ),
        ));
    }
    Ok(())
}

/// `key` must be finite and ≥ 0.
fn non_negative(key: &str, value: f64) -> Result<(), ScenarioError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ScenarioError::invalid(key, format!("must be a finite number >= 0, got {value}")))
    }
}

pub(super) fn wind(w: &WindParams) -> Result<(), ScenarioError> {
    if !w.mean.iter().all(|c| c.is_finite()) {
        return Err(ScenarioError::invalid(
            "wind.mean",
            format!("must be three finite numbers [m/s], got {:?}", w.mean),
        ));
    }
    non_negative("wind.gust", w.gust)?;
    positive("wind.gust_length", w.gust_length)?;
    positive("wind.density", w.density)?;
    non_negative("wind.rise", w.rise)
}

pub(super) fn estimate(e: &EstimateParams) -> Result<(), ScenarioError> {
    non_negative("estimate.position", e.position)?;
    non_negative("estimate.velocity", e.velocity)?;
    non_negative("estimate.attitude", e.attitude)?;
    non_negative("estimate.rate", e.rate)
}

/// `metres` rounded to whole nanometres, for messages.
fn nanometres(metres: f64) -> f64 {
    (metres * 1e9).round() / 1e9
}

pub(super) fn controller(c: &ControllerGains) -> Result<(), ScenarioError> {
    positive("controller.kx", c.kx)?;
    positive("controller.kv", c.kv)?;
    positive("controller.kR", c.k_r)?;
    positive("controller.kOmega", c.k_omega)?;
    non_negative("controller.ki", c.ki)?;
    positive("controller.ki_limit", c.ki_limit)?;
    non_negative("controller.kI", c.k_i_r)?;
    positive("controller.kI_limit", c.k_i_r_limit)?;
    if let Some(tau) = c.velocity_filter {
        non_negative("controller.velocity_filter", tau)?;
    }
    let heading = Vector3::from(c.heading);
    if !heading.iter().all(|h| h.is_finite()) || heading.norm() == 0.0 {
        return Err(ScenarioError::invalid(
            "controller.heading",
            format!("must be a finite, non-zero direction, got {:?}", c.heading),
        ));
    }
    if heading.xy().norm() <= MIN_HEADING_TILT * heading.norm() {
        return Err(ScenarioError::invalid(
            "controller.heading",
            format!(
                "{:?} is vertical (parallel to e3): the desired heading b1d needs a horizontal part, since \
                 b2c = b3c × b1d vanishes at hover otherwise",
                c.heading
            ),
        ));
    }
    Ok(())
}

pub(super) fn sim(room: &Room, s: &SimParams) -> Result<(), ScenarioError> {
    positive("sim.dt", s.dt)?;
    positive("sim.control_hz", s.control_hz)?;
    positive("sim.max_time", s.max_time)?;
    positive("sim.deadlock_time", s.deadlock_time)?;
    positive("sim.arrive_tol", s.arrive_tol)?;
    if s.arrive_tol >= room.cell / 2.0 {
        return Err(ScenarioError::invalid(
            "sim.arrive_tol",
            format!(
                "{} m would let a UAV occupy two cells at once: it must be below half a cell ({} m)",
                s.arrive_tol,
                room.cell / 2.0
            ),
        ));
    }
    control_rate(s)
}

/// The control period must be a whole number of physics steps (docs/model.md §5: commands are held
/// for exactly that many steps).
fn control_rate(s: &SimParams) -> Result<(), ScenarioError> {
    let physics_hz = 1.0 / s.dt;
    let ratio = 1.0 / (s.dt * s.control_hz);
    let steps = ratio.round();
    let rate_for = |n: f64| physics_hz / n;
    if ratio < 1.0 - STEP_RATIO_TOLERANCE {
        return Err(ScenarioError::invalid(
            "sim.control_hz",
            format!(
                "{} Hz is faster than the physics rate 1/dt = {physics_hz} Hz; the fastest valid control rate is \
                 {physics_hz} Hz (1 physics step per tick)",
                s.control_hz
            ),
        ));
    }
    if steps > u32::MAX as f64 {
        return Err(ScenarioError::invalid(
            "sim.control_hz",
            format!("{} Hz means {ratio} physics steps per control tick, more than {}", s.control_hz, u32::MAX),
        ));
    }
    if (ratio - steps).abs() > STEP_RATIO_TOLERANCE * ratio {
        let (below, above) = (ratio.floor(), ratio.ceil());
        return Err(ScenarioError::invalid(
            "sim.control_hz",
            format!(
                "{} Hz does not divide the physics rate 1/dt = {physics_hz} Hz (1/(dt·control_hz) = {ratio} is not a \
                 whole number); the nearest valid control rates are {} Hz ({below} steps per tick) and {} Hz \
                 ({above} steps per tick)",
                s.control_hz,
                rate_for(below),
                rate_for(above)
            ),
        ));
    }
    Ok(())
}

pub(super) fn sensing(room: &Room, sim: &SimParams, s: &SensingParams) -> Result<(), ScenarioError> {
    positive("sensing.range", s.range)?;
    // Two UAVs that may contest a cell are up to two cells apart (plus their settling
    // tolerance); the priority rules are only safe if each sees the other.
    let needed = 2.0 * room.cell + 2.0 * sim.arrive_tol;
    if s.range < needed {
        return Err(ScenarioError::invalid(
            "sensing.range",
            format!(
                "{} m is too short: UAVs that may want the same cell are up to two cells apart, so the range must be \
                 at least 2·room.cell + 2·sim.arrive_tol = {needed} m",
                s.range
            ),
        ));
    }
    Ok(())
}

pub(super) fn policy(p: &PolicyParams) -> Result<(), ScenarioError> {
    positive("policy.turn_time", p.turn_time)?;
    if p.stuck_after == 0 {
        return Err(ScenarioError::invalid(
            "policy.stuck_after",
            "must be at least 1: a UAV would report itself stuck before its first wait",
        ));
    }
    if p.downwash_clearance > PolicyParams::MAX_DOWNWASH_CLEARANCE {
        return Err(ScenarioError::invalid(
            "policy.downwash_clearance",
            format!(
                "{} cells is more than the limit of {}",
                p.downwash_clearance,
                PolicyParams::MAX_DOWNWASH_CLEARANCE
            ),
        ));
    }
    Ok(())
}

/// The clearance's cells must be seen: a UAV k cells above or below is k·cell away.
pub(super) fn downwash_clearance(room: &Room, sensing: &SensingParams, p: &PolicyParams) -> Result<(), ScenarioError> {
    let reach = p.downwash_clearance as f64 * room.cell;
    if reach > sensing.range {
        return Err(ScenarioError::invalid(
            "policy.downwash_clearance",
            format!(
                "{} cells of {} m reach {reach} m, beyond sensing.range = {} m: a UAV could not see the neighbours it \
                 must keep clear of; lower it to {} or widen the range",
                p.downwash_clearance,
                room.cell,
                sensing.range,
                (sensing.range / room.cell).floor()
            ),
        ));
    }
    Ok(())
}

pub(super) fn failsafe(f: &FailsafeParams) -> Result<(), ScenarioError> {
    positive("failsafe.loss_timeout", f.loss_timeout)?;
    if f.hold_time.is_nan() || f.hold_time < 0.0 {
        return Err(ScenarioError::invalid(
            "failsafe.hold_time",
            format!("must be a number >= 0 (inf holds forever), got {}", f.hold_time),
        ));
    }
    Ok(())
}

pub(super) fn motion(
    room: &Room,
    vehicle: &VehicleParams,
    sensing: &SensingParams,
    m: &MotionParams,
) -> Result<(), ScenarioError> {
    positive("motion.max_speed", m.max_speed)?;
    if !(1..=MotionParams::MAX_LOOKAHEAD).contains(&m.lookahead) {
        return Err(ScenarioError::invalid(
            "motion.lookahead",
            format!(
                "{} is out of range: a UAV holds from 1 to {} cells ahead of the one it is in",
                m.lookahead,
                MotionParams::MAX_LOOKAHEAD
            ),
        ));
    }
    let full_climb = 4.0 * vehicle.rotor_limit() / vehicle.mass - crate::GRAVITY;
    if let Some(a) = m.max_accel {
        positive("motion.max_accel", a)?;
        if a > full_climb {
            return Err(ScenarioError::invalid(
                "motion.max_accel",
                format!(
                    "{a} m/s² is more than the rotors can give in a climb at full thrust, 4·max_rotor_thrust/mass − g = \
                     {full_climb:.3} m/s²; leave the key out for the default ({:.3} m/s²)",
                    MotionParams::climb_accel(vehicle)
                ),
            ));
        }
    }
    if m.kind == MotionKind::Continuous {
        let a = m.accel_limit(vehicle);
        if a <= 0.0 {
            return Err(ScenarioError::invalid(
                "motion.max_accel",
                format!(
                    "the default, {:.0} % of the rotors' thrust minus gravity, is {a:.3} m/s²: this vehicle cannot climb \
                     with that margin; write motion.max_accel (at most {full_climb:.3} m/s²)",
                    MotionParams::THRUST_SHARE * 100.0
                ),
            ));
        }
        let needed = 2.0 * room.cell + 2.0 * (room.cell / 2.0 - vehicle.collision_radius());
        if sensing.range < needed {
            return Err(ScenarioError::invalid(
                "sensing.range",
                format!(
                    "{} m is too short for continuous motion: a UAV may claim a cell only within half the range \
                     (less its tracking margin room.cell/2 − radius), and must reach at least the next cell, so the \
                     range must be at least 3·room.cell − 2·radius = {needed:.3} m",
                    sensing.range
                ),
            ));
        }
    }
    Ok(())
}
