//! Typed parameter tables of the scenario file (docs/files.md §1.3). Each default is the paper's
//! (or Lee 2010's) value, stated once here; the doc of each field gives unit and range.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::GRAVITY;

/// `[vehicle]`: the quadrotor's physical parameters (Lee 2010, used by the paper).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// Total mass m [kg], > 0. Default 4.34.
    pub mass: f64,
    /// Principal moments of inertia, J = diag(inertia) [kg·m²], each > 0.
    /// Default [0.0820, 0.0845, 0.1377].
    pub inertia: [f64; 3],
    /// Distance d from the centre of mass to each rotor [m], > 0. Default 0.315.
    pub arm: f64,
    /// Rotor torque-to-thrust coefficient c_τf [m], > 0: τ_i = (−1)^i c_τf f_i. Default 8.004e-4.
    pub torque_coeff: f64,
    /// Radius of one rotor disc [m], finite, ≥ 0. Default 0.1 (an 8-inch propeller). Lee 2010
    /// gives no propeller size; 0.1 m keeps the default collision sphere, arm + rotor_radius =
    /// 0.415 m, clear of its neighbours: two UAVs settled in adjacent 1 m cells are at least
    /// 1 − 2·0.05 = 0.9 m apart (`sim.arrive_tol`), more than twice 0.415 m. Only the default of
    /// `radius` uses it.
    pub rotor_radius: f64,
    /// Radius of the sphere used for collision checks [m], finite, at least `arm` and below
    /// half a cell. Default (`None`, the key left out): `arm + rotor_radius`, the sphere that
    /// encloses the rotor discs (0.415 with the defaults). Read it with
    /// [`VehicleParams::collision_radius`].
    pub radius: Option<f64>,
    /// Largest thrust one rotor produces [N], > 0; `inf` for rotors without an upper limit.
    /// Default: thrust-to-weight 2.5 split over four rotors, 2.5·m·g/4.
    pub max_rotor_thrust: Option<f64>,
    /// Rotors that also push backwards, down to −`max_rotor_thrust` (without a lower limit when
    /// that is `inf`). Default false: each rotor's thrust lies in [0, max_rotor_thrust]. Lee
    /// 2010's recovery from upside down (its case (ii)) needs them: upside down the controller
    /// asks for negative thrust, which rotors clamped at 0 cannot give.
    pub reversible_rotors: bool,
    /// Drag areas C_D·A along the body axes b1, b2, b3 [m²], each finite and ≥ 0: the air
    /// pushes the body with F = −½ ρ ‖u‖ R (C_D·A ⊙ u), u = Rᵀ(v − w) the velocity relative to the
    /// air w in body axes (docs/model.md §8). Default (`None`, the key left out): no drag in still
    /// air; [`VehicleParams::DEFAULT_DRAG_AREA`] once the scenario has air (a `[wind]` table or
    /// `downwash = true`).
    pub drag_area: Option<[f64; 3]>,
    /// Whether each UAV's rotor wake pushes the UAVs below it down (docs/model.md §8). Default false.
    pub downwash: bool,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            mass: 4.34,
            inertia: [0.0820, 0.0845, 0.1377],
            arm: 0.315,
            torque_coeff: 8.004e-4,
            rotor_radius: 0.1,
            radius: None,
            max_rotor_thrust: None,
            reversible_rotors: false,
            drag_area: None,
            downwash: false,
        }
    }
}

impl VehicleParams {
    /// Thrust-to-weight ratio behind the default rotor limit.
    pub const DEFAULT_THRUST_TO_WEIGHT: f64 = 2.5;

    /// The drag areas C_D·A [m²] along b1, b2, b3 when the scenario has air and gives none: a
    /// bluff body (C_D ≈ 1.1) seen from the side over the arms, hub and rotors (about 0.055 m²),
    /// and from above over the four rotor discs and the hub (about 0.09 m²). Estimates from the
    /// default vehicle's geometry, not measurements (docs/model.md §8).
    pub const DEFAULT_DRAG_AREA: [f64; 3] = [0.06, 0.06, 0.10];

    /// The drag areas a scenario with air uses: `drag_area` as written, or [`Self::DEFAULT_DRAG_AREA`].
    pub fn drag_area_or_default(&self) -> [f64; 3] {
        self.drag_area.unwrap_or(Self::DEFAULT_DRAG_AREA)
    }

    /// The area swept by the four rotors, 4 π r² [m²].
    pub fn disc_area(&self) -> f64 {
        4.0 * std::f64::consts::PI * self.rotor_radius * self.rotor_radius
    }

    /// The inertia matrix J.
    pub fn inertia_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&Vector3::from(self.inertia))
    }

    /// Per-rotor thrust limit [N] in force (possibly `inf`).
    pub fn rotor_limit(&self) -> f64 {
        self.max_rotor_thrust.unwrap_or(Self::DEFAULT_THRUST_TO_WEIGHT * self.mass * GRAVITY / 4.0)
    }

    /// Radius [m] of the collision sphere: `radius` as written, or `arm + rotor_radius`.
    pub fn collision_radius(&self) -> f64 {
        self.radius.unwrap_or(self.arm + self.rotor_radius)
    }
}

/// `[controller]`: gains of the geometric controller (docs/model.md §6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerGains {
    /// Position gain k_x [N/m], > 0. Default 25 (the paper).
    pub kx: f64,
    /// Velocity gain k_v [N·s/m], > 0. Default 40.
    pub kv: f64,
    /// Attitude gain k_R [N·m], > 0. Default 50.
    #[serde(rename = "kR")]
    pub k_r: f64,
    /// Angular-velocity gain k_Ω [N·m·s], > 0. Default 2.5.
    #[serde(rename = "kOmega")]
    pub k_omega: f64,
    /// Desired heading b1d in the world frame (normalised on use; must not be vertical).
    /// Default e1.
    pub heading: [f64; 3],
    /// Integral action on position and attitude (docs/model.md §9). Default (`None`, the key
    /// left out): on when the scenario has air or noisy estimates (a `[wind]` or `[estimate]`
    /// table, `vehicle.drag_area`, `vehicle.downwash = true`), off otherwise, so that a
    /// scenario in still air with exact states flies the paper's controller. A loaded
    /// [`Scenario`](crate::scenario::Scenario) has it resolved to `Some`.
    pub integral: Option<bool>,
    /// Position integral gain k_i [N/(m·s)], finite and ≥ 0. Default 4.
    pub ki: f64,
    /// Largest force the position integral may add, ‖k_i e_i‖ [N], finite and > 0. Default 16
    /// (0.38 m g for the default vehicle: enough for the downwash one cell below a hovering UAV).
    pub ki_limit: f64,
    /// Attitude integral gain k_I [N·m/s], finite and ≥ 0. Default 1.
    #[serde(rename = "kI")]
    pub k_i_r: f64,
    /// Largest moment the attitude integral may add, ‖k_I e_I‖ [N·m], finite and > 0. Default 0.2.
    #[serde(rename = "kI_limit")]
    pub k_i_r_limit: f64,
    /// Time constant τ [s] of the first-order low-pass each agent runs on its velocity estimate
    /// before the controller and the arrival check use it, finite and ≥ 0 (0: no filter). Default
    /// (`None`, the key left out): [`ControllerGains::NOISY_VELOCITY_FILTER`] when the scenario
    /// has an `[estimate]` table, 0 otherwise; resolved to `Some` in a loaded scenario.
    pub velocity_filter: Option<f64>,
    /// Lower the yaw moment of a command to what the rotors can give beside its thrust, roll and
    /// pitch (docs/model.md §9), rather than leaving the clamping to the rotors. Default (`None`):
    /// on exactly when `integral` is; resolved to `Some` in a loaded scenario.
    pub limit_yaw: Option<bool>,
}

impl Default for ControllerGains {
    fn default() -> Self {
        Self {
            kx: 25.0,
            kv: 40.0,
            k_r: 50.0,
            k_omega: 2.5,
            heading: [1.0, 0.0, 0.0],
            integral: None,
            ki: 4.0,
            ki_limit: 16.0,
            k_i_r: 1.0,
            k_i_r_limit: 0.2,
            velocity_filter: None,
            limit_yaw: None,
        }
    }
}

impl ControllerGains {
    /// The velocity filter's default time constant with noisy estimates [s]: it takes white
    /// velocity noise to 0.32 of itself (σ·√(α/(2 − α)), α = 1 − e^(−dt/τ) at 100 Hz), enough for 2 cm/s
    /// of noise not to saturate the default vehicle's rotors through the velocity gain.
    pub const NOISY_VELOCITY_FILTER: f64 = 0.05;

    /// Lee 2010's own gains for its m = 4.34 kg vehicle: k_x = 16 m, k_v = 5.6 m,
    /// k_R = 8.81, k_Ω = 2.54.
    pub fn lee2010(mass: f64) -> Self {
        Self { kx: 16.0 * mass, kv: 5.6 * mass, k_r: 8.81, k_omega: 2.54, ..Self::default() }
    }
}

/// `[sim]`: clocks and end conditions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// Physics step [s], > 0. Default 0.001 (1 kHz).
    pub dt: f64,
    /// Control rate [Hz], > 0, must divide the physics rate 1/dt. Default 100.
    pub control_hz: f64,
    /// The run ends as a timeout after this much simulated time [s]. Default 600.
    pub max_time: f64,
    /// The run ends as a deadlock (or a livelock, when the UAVs kept cycling) when there has
    /// been no progress for this long [s] of simulated time: no UAV closer to its goal than
    /// ever, no more UAVs on their goals at once than ever, no obstacle newly sensed
    /// (docs/coordination.md §8). Default 60.
    pub deadlock_time: f64,
    /// A UAV occupies a cell once its distance to the centre is below this [m] (and its
    /// speed below 0.1 m/s). Default 0.05.
    pub arrive_tol: f64,
}

impl Default for SimParams {
    fn default() -> Self {
        Self { dt: 0.001, control_hz: 100.0, max_time: 600.0, deadlock_time: 60.0, arrive_tol: 0.05 }
    }
}

impl SimParams {
    /// Speed below which a UAV counts as settled in a cell [m/s] (docs/coordination.md §1).
    pub const ARRIVE_SPEED: f64 = 0.1;

    /// Physics steps per control tick (1/(dt·control_hz), validated to be a whole number).
    pub fn steps_per_tick(&self) -> u32 {
        (1.0 / (self.dt * self.control_hz)).round() as u32
    }

    /// Control period [s].
    pub fn tick_period(&self) -> f64 {
        self.dt * self.steps_per_tick() as f64
    }
}

/// `[sensing]`: what a UAV perceives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensingParams {
    /// Sensing radius [m], > 0: obstacle cells whose centre and UAVs whose position lie
    /// within it are observed. Default 3 (the paper's Fig. 3).
    pub range: f64,
}

impl Default for SensingParams {
    fn default() -> Self {
        Self { range: 3.0 }
    }
}

/// The coordination policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyKind {
    /// The paper's turn-based priorities with the goal + e1 stalemate rule.
    Paper,
    /// Priority inheritance with backtracking (PIBT), decided by each UAV on what it senses
    /// (docs/coordination.md §10).
    Pibt,
    /// PIBT with lacam3's swap: a UAV that must pass a neighbour in a corridor retreats first
    /// and lets it through (docs/coordination.md §13).
    PibtSwap,
    /// `pibt_swap`, and a UAV parked on its goal at the mouth of a dead end makes way for a
    /// neighbour whose goal lies deeper: it leaves the corridor until that neighbour has passed
    /// (docs/coordination.md §15).
    PibtMakeWay,
    /// `pibt_make_way`, and UAVs that find themselves cycling search a joint plan for the group
    /// they can see and fly it (docs/coordination.md §16).
    PibtGroup,
}

impl PolicyKind {
    /// The kind's name, as the scenario file writes it.
    pub fn as_str(self) -> &'static str {
        match self {
            PolicyKind::Paper => "paper",
            PolicyKind::Pibt => "pibt",
            PolicyKind::PibtSwap => "pibt_swap",
            PolicyKind::PibtMakeWay => "pibt_make_way",
            PolicyKind::PibtGroup => "pibt_group",
        }
    }
}

/// Where the paper's stalemate rule puts the temporary goal x_d = [x + 1, y, z]: the report
/// leaves x open (docs/coordination.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TemporaryGoal {
    /// x is the goal: the temporary goal is goal + e1.
    Goal,
    /// x is the UAV's own cell: the temporary goal is a sidestep, cell + e1.
    Position,
}

impl TemporaryGoal {
    pub fn as_str(self) -> &'static str {
        match self {
            TemporaryGoal::Goal => "goal",
            TemporaryGoal::Position => "position",
        }
    }
}

/// `[policy]`: the coordination rules (docs/coordination.md §5–§7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PolicyParams {
    pub kind: PolicyKind,
    /// A UAV that has waited more than this many turns takes the temporary goal
    /// goal + e1. Default 2 (the paper).
    pub max_wait: u32,
    /// Length of one turn [s] of simulated time, > 0: a UAV settled in a cell and
    /// blocked waits one turn before it decides again. Default 1.
    pub turn_time: f64,
    /// A UAV reports itself stuck after this many consecutive waits with no move,
    /// temporary goals included. Default 20.
    pub stuck_after: u32,
    /// `"goal"` (default): the stalemate rule's temporary goal is goal + e1; `"position"`: the
    /// UAV's own cell + e1. The paper's rules only.
    pub temporary_goal: TemporaryGoal,
    /// Cells straight above and below a neighbour that a UAV treats as that neighbour's when it
    /// commits a move (docs/coordination.md §14): with `vehicle.downwash`, 1 keeps every UAV out
    /// of the wake one cell below another. Default 0 (only the neighbour's own cells). At most
    /// [`PolicyParams::MAX_DOWNWASH_CLEARANCE`], and its cells within `sensing.range`.
    pub downwash_clearance: u32,
}

impl PolicyParams {
    /// The deepest downwash clearance [cells].
    pub const MAX_DOWNWASH_CLEARANCE: u32 = 8;
}

impl Default for PolicyParams {
    fn default() -> Self {
        Self {
            kind: PolicyKind::Paper,
            max_wait: 2,
            turn_time: 1.0,
            stuck_after: 20,
            temporary_goal: TemporaryGoal::Goal,
            downwash_clearance: 0,
        }
    }
}

/// How a UAV flies from cell to cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionKind {
    /// The paper's: the set-point jumps to the next cell's centre and the UAV settles there
    /// before it decides again.
    Stop,
    /// The UAV holds a chain of cells ahead and flies a smooth reference through them, braking
    /// in time to stop inside what it holds (docs/coordination.md §11, docs/model.md §7).
    Continuous,
}

impl MotionKind {
    pub fn as_str(self) -> &'static str {
        match self {
            MotionKind::Stop => "stop",
            MotionKind::Continuous => "continuous",
        }
    }
}

impl std::str::FromStr for MotionKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "stop" => Ok(MotionKind::Stop),
            "continuous" => Ok(MotionKind::Continuous),
            other => Err(format!("unknown motion {other:?}: expected \"stop\" or \"continuous\"")),
        }
    }
}

/// `[motion]`: how UAVs fly between cells (docs/files.md §1.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionParams {
    /// `"stop"` (default) or `"continuous"`.
    pub kind: MotionKind,
    /// Continuous only: the fastest the reference flies [m/s], > 0. Default 2.
    pub max_speed: f64,
    /// Continuous only: the largest acceleration of the reference [m/s²], > 0 and at most what
    /// the rotors can give in a climb. Default (`None`, the key left out): see
    /// [`MotionParams::accel_limit`].
    pub max_accel: Option<f64>,
    /// Continuous only: how many cells a UAV may hold ahead of the one it is in, 1 to
    /// [`MotionParams::MAX_LOOKAHEAD`]. Default 3.
    pub lookahead: u32,
}

impl Default for MotionParams {
    fn default() -> Self {
        Self { kind: MotionKind::Stop, max_speed: 2.0, max_accel: None, lookahead: 3 }
    }
}

impl MotionParams {
    /// Most cells a UAV may hold ahead of the one it is in.
    pub const MAX_LOOKAHEAD: u32 = 4;
    /// Share of the rotors' total thrust the default acceleration may use in a straight climb;
    /// the rest is left to the attitude loop and to tracking.
    pub const THRUST_SHARE: f64 = 0.6;

    /// The acceleration limit [m/s²]: `max_accel` as written, or the climb a share
    /// [`Self::THRUST_SHARE`] of the rotors' total thrust gives, 0.6·4·f_max/m − g (0.5 g =
    /// 4.905 m/s² for the default vehicle, thrust-to-weight 2.5). With rotors without an upper
    /// limit, the default vehicle's 0.5 g.
    pub fn accel_limit(&self, vehicle: &VehicleParams) -> f64 {
        self.max_accel.unwrap_or_else(|| Self::climb_accel(vehicle))
    }

    /// 0.6·4·f_max/m − g, or 0.5 g for unlimited rotors (may be ≤ 0 for a weak vehicle).
    pub fn climb_accel(vehicle: &VehicleParams) -> f64 {
        let limit = vehicle.rotor_limit();
        if limit.is_finite() {
            Self::THRUST_SHARE * 4.0 * limit / vehicle.mass - GRAVITY
        } else {
            (Self::THRUST_SHARE * VehicleParams::DEFAULT_THRUST_TO_WEIGHT - 1.0) * GRAVITY
        }
    }
}

/// `[wind]`: the air the UAVs fly in (docs/model.md §8). A scenario without the table flies in
/// still air, without drag unless `vehicle.drag_area` is written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindParams {
    /// Mean wind in the world frame [m/s], each component finite. Default [0, 0, 0].
    pub mean: [f64; 3],
    /// Gust intensity σ [m/s], finite and ≥ 0: the standard deviation of each component of the
    /// gusts. Default 0 (a steady wind).
    pub gust: f64,
    /// Gust correlation length L [m], finite and > 0: two points r apart feel gusts whose
    /// correlation is exp(−r/L). Default 2.
    pub gust_length: f64,
    /// Air density ρ [kg/m³], finite and > 0. Default 1.225 (the ISA at sea level).
    pub density: f64,
    /// Time [s] over which the wind (mean and gusts) rises linearly from still air at t = 0 to
    /// its full strength, finite and ≥ 0. Default 0: at full strength from the start.
    pub rise: f64,
}

impl Default for WindParams {
    fn default() -> Self {
        Self { mean: [0.0; 3], gust: 0.0, gust_length: 2.0, density: 1.225, rise: 0.0 }
    }
}

/// `[estimate]`: how far each agent's knowledge of its own state is from the truth (docs/model.md
/// §10). Each standard deviation is finite and ≥ 0; the noise is white, Gaussian and seeded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimateParams {
    /// σ of each position component [m]. Default 0.
    pub position: f64,
    /// σ of each velocity component [m/s]. Default 0.
    pub velocity: f64,
    /// σ of each component of the attitude error, a rotation vector in body axes [rad]. Default 0.
    pub attitude: f64,
    /// σ of each body-rate component [rad/s]. Default 0.
    pub rate: f64,
    /// Also write every estimate the agents were given to `estimates.csv` (docs/files.md §4).
    /// Default false.
    pub record: bool,
}

impl Default for EstimateParams {
    fn default() -> Self {
        Self { position: 0.0, velocity: 0.0, attitude: 0.0, rate: 0.0, record: false }
    }
}

/// What the failsafe does once it has held for `[failsafe] hold_time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailsafeAction {
    /// Keep holding at the last set-point until the run ends (or the agent rejoins).
    Hold,
    /// Descend cell by cell, into cells no other UAV holds or claims, to the lowest free
    /// cell of the column (the floor cell, or the cell on top of an obstacle), and hover
    /// there. The model has no ground contact: touching the floor is a boundary collision,
    /// so "landed" means settled in that lowest cell.
    Land,
}

/// `[failsafe]`: the onboard failsafe the world flies for a UAV whose agent is lost (after
/// PX4's offboard-loss failsafe: a set-point stream that stops triggers a hold).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FailsafeParams {
    /// Simulated seconds without a fresh command from a live agent (hung, cut off, or late
    /// past the lockstep deadline) before the failsafe takes over; until then the last
    /// command is held (zero-order hold). An agent whose liveliness token vanishes (killed)
    /// is taken over at once. Default 1.
    pub loss_timeout: f64,
    /// Simulated seconds the failsafe holds at the last set-point before `action`. Default 5.
    pub hold_time: f64,
    /// `"land"` (default) or `"hold"`.
    pub action: FailsafeAction,
}

impl Default for FailsafeParams {
    fn default() -> Self {
        Self { loss_timeout: 1.0, hold_time: 5.0, action: FailsafeAction::Land }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_policy_kind_is_named_as_the_scenario_file_writes_it() {
        for kind in
            [PolicyKind::Paper, PolicyKind::Pibt, PolicyKind::PibtSwap, PolicyKind::PibtMakeWay, PolicyKind::PibtGroup]
        {
            assert_eq!(toml::Value::try_from(kind), Ok(toml::Value::String(kind.as_str().to_owned())));
        }
    }

    #[test]
    fn a_policy_kind_travels_as_its_variant_index() {
        let kinds =
            [PolicyKind::Paper, PolicyKind::Pibt, PolicyKind::PibtSwap, PolicyKind::PibtMakeWay, PolicyKind::PibtGroup];
        for (index, kind) in kinds.into_iter().enumerate() {
            assert_eq!(postcard::to_stdvec(&kind).unwrap(), vec![index as u8], "{kind:?}");
        }
    }

    #[test]
    fn the_default_collision_sphere_encloses_the_rotors_and_fits_beside_a_settled_neighbour() {
        let v = VehicleParams::default();
        assert_eq!(v.radius, None);
        assert_eq!(v.collision_radius(), v.arm + v.rotor_radius);
        assert!((v.collision_radius() - 0.415).abs() < 1e-12, "{}", v.collision_radius());
        let sim = SimParams::default();
        let settled_neighbours = 1.0 - 2.0 * sim.arrive_tol;
        assert!(2.0 * v.collision_radius() < settled_neighbours, "two spheres in adjacent 1 m cells touch");
    }

    #[test]
    fn an_explicit_radius_replaces_the_derived_one_and_the_derived_one_follows_the_arm() {
        let written = VehicleParams { radius: Some(0.35), ..VehicleParams::default() };
        assert_eq!(written.collision_radius(), 0.35);
        let small = VehicleParams { arm: 0.2, rotor_radius: 0.05, ..VehicleParams::default() };
        assert!((small.collision_radius() - 0.25).abs() < 1e-15);
    }

    #[test]
    fn the_default_acceleration_is_half_a_g_for_the_default_vehicle() {
        let m = MotionParams::default();
        assert_eq!(m.kind, MotionKind::Stop);
        let a = m.accel_limit(&VehicleParams::default());
        assert!((a - 0.5 * GRAVITY).abs() < 1e-9, "{a}");
        let unlimited = VehicleParams { max_rotor_thrust: Some(f64::INFINITY), ..VehicleParams::default() };
        assert!((m.accel_limit(&unlimited) - 0.5 * GRAVITY).abs() < 1e-9);
        let written = MotionParams { max_accel: Some(3.0), ..m };
        assert_eq!(written.accel_limit(&VehicleParams::default()), 3.0);
        assert_eq!("continuous".parse::<MotionKind>(), Ok(MotionKind::Continuous));
        assert!("smooth".parse::<MotionKind>().unwrap_err().contains("\"stop\" or \"continuous\""));
    }

    #[test]
    fn rotors_do_not_reverse_by_default() {
        assert!(!VehicleParams::default().reversible_rotors);
    }
}
