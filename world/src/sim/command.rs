//! What a command must be before the plant receives it: finite, and within a generous bound
//! of what the vehicle can produce. Refusals are counted by reason in `summary.json`.

use swarm_common::protocol::Command;
use swarm_common::summary::Reject;

/// Checks what the plant must never receive: a command whose thrust, moment or set-point is
/// NaN or infinite is refused (the rotors' saturation stays the only physical limit).
pub fn check_command(command: &Command) -> Result<(), Reject> {
    let finite = command.wrench().is_finite() && command.setpoint.iter().all(|v| v.is_finite());
    if finite {
        Ok(())
    } else {
        Err(Reject::NonFinite)
    }
}

/// [`check_command`], and the vehicle's limits ([`command_limits`]).
pub fn check_command_within(command: &Command, (max_thrust, max_moment): (f64, f64)) -> Result<(), Reject> {
    check_command(command)?;
    if command.thrust.abs() > max_thrust || command.moment.iter().any(|m| m.abs() > max_moment) {
        return Err(Reject::BeyondLimits);
    }
    Ok(())
}

/// The largest thrust [N] and moment [N·m] a command may ask for: [`COMMAND_LIMIT_FACTOR`]
/// times what the vehicle's rotors can produce (no limit when they are unlimited).
pub fn command_limits(v: &swarm_common::params::VehicleParams) -> (f64, f64) {
    let max_thrust = 4.0 * v.rotor_limit();
    let max_moment = max_thrust * v.arm.max(v.torque_coeff);
    (COMMAND_LIMIT_FACTOR * max_thrust, COMMAND_LIMIT_FACTOR * max_moment)
}

/// A command further than this factor beyond what the vehicle can produce is garbage, not a
/// controller asking for more than the rotors give (which saturation handles).
pub const COMMAND_LIMIT_FACTOR: f64 = 10.0;
