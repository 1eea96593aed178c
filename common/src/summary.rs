//! `summary.json` (docs/files.md §3): what a run leaves behind, read by `launch`, by tests and by
//! people. The keys from `status` to `uavs` (and in each UAV from `id` to `path`) keep their
//! names in every version; the keys after them say how the run went.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::grid::Cell;
use crate::intent::StuckReason;
use crate::params::{PolicyKind, TemporaryGoal};

/// An enum whose values are written as fixed words in the run's files: serialised as those
/// words, displayed as them, parsed from them ([`std::str::FromStr`], naming the accepted
/// words on a mismatch), and listed in [`Self::ALL`] in declaration order (which is also
/// their `Ord`).
macro_rules! words {
    ($(#[$meta:meta])* pub enum $name:ident { $($(#[$vmeta:meta])* $variant:ident = $word:literal,)+ }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        pub enum $name {
            $($(#[$vmeta])* #[serde(rename = $word)] $variant,)+
        }

        impl $name {
            /// Every value, in declaration order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The word the files use.
            pub fn as_str(self) -> &'static str {
                match self {
                    $($name::$variant => $word,)+
                }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl std::str::FromStr for $name {
            type Err = String;

            fn from_str(s: &str) -> Result<Self, String> {
                match s {
                    $($word => Ok($name::$variant),)+
                    _ => Err(format!(
                        "`{s}` is none of {}",
                        Self::ALL.iter().map(|v| v.as_str()).collect::<Vec<_>>().join(", ")
                    )),
                }
            }
        }
    };
}

words! {
    /// How a run ended (`summary.json` `status`).
    pub enum Status {
        Success = "success",
        Deadlock = "deadlock",
        Collision = "collision",
        Timeout = "timeout",
        Aborted = "aborted",
        /// The UAVs kept moving, but a joint configuration of their cells kept coming back
        /// without any UAV getting closer to its goal (docs/coordination.md §8).
        Livelock = "livelock",
    }
}

words! {
    /// Which clock ran the world (`summary.json` `clock`).
    pub enum ClockKind {
        Lockstep = "lockstep",
        Realtime = "realtime",
    }
}

words! {
    /// What a UAV hit (`summary.json` `collisions[].kind`).
    pub enum CollisionKind {
        /// Another UAV.
        Uav = "uav",
        /// An obstacle cell.
        Obstacle = "obstacle",
        /// A wall, the floor or the ceiling.
        Boundary = "boundary",
    }
}

words! {
    /// What happened to a UAV (`events.csv` `event`, `summary.json` `faults[].event`).
    pub enum EventKind {
        /// Its agent reported one more wait (the detail is the total).
        Wait = "wait",
        /// Its agent chose a temporary goal (docs/coordination.md).
        TemporaryGoal = "temporary_goal",
        /// Its agent went back to its own goal.
        GoalRestored = "goal_restored",
        /// Its agent reports it can make no progress.
        Stuck = "stuck",
        /// It settled on its goal, upright and hovering.
        Arrived = "arrived",
        /// Its agent's liveliness token vanished.
        Lost = "lost",
        /// Its agent missed the tick deadline.
        Silent = "silent",
        /// The world's failsafe took over.
        Failsafe = "failsafe",
        /// The failsafe moved it one cell down.
        Descend = "descend",
        /// The failsafe put it on the lowest free cell of its column.
        Landed = "landed",
        /// A new agent joined for it.
        Rejoined = "rejoined",
        /// The rejoined agent flies it again.
        Released = "released",
        /// Its state diverged: frozen.
        Faulted = "faulted",
        /// It settled in a cell other than its goal after arriving (pushed off its goal).
        LeftGoal = "left_goal",
        /// Its collision sphere left the cells its intent holds: noted when it is back inside
        /// them, or when the run ends (docs/files.md §5).
        Excursion = "excursion",
    }
}

impl EventKind {
    /// The events that say something went wrong with an agent or a vehicle
    /// (`summary.json` `faults`); the others are coordination.
    pub fn is_fault(self) -> bool {
        !matches!(
            self,
            EventKind::Wait
                | EventKind::TemporaryGoal
                | EventKind::GoalRestored
                | EventKind::Stuck
                | EventKind::Arrived
                | EventKind::LeftGoal
                | EventKind::Excursion
        )
    }
}

words! {
    /// Why a message was dropped (`summary.json` `rejected_messages`, keyed by these words in
    /// alphabetical order, which is the declaration order).
    pub enum Reject {
        /// Thrust or moment more than 10× what the rotors can produce.
        BeyondLimits = "beyond_limits",
        /// A command for a tick its agent already answered.
        Duplicate = "duplicate",
        /// A command for a UAV the failsafe flies, from an agent that did not rejoin.
        FailsafeActive = "failsafe_active",
        /// A command for a UAV whose state diverged.
        Faulted = "faulted",
        /// A command for a tick the world has not published.
        FutureTick = "future_tick",
        /// The payload's UAV differs from its key's, or no such UAV.
        IdMismatch = "id_mismatch",
        /// Not a message of the protocol.
        Malformed = "malformed",
        /// NaN or infinite thrust, moment or set-point.
        NonFinite = "non_finite",
        /// Larger than the protocol's limit.
        Oversized = "oversized",
        /// For a tick older than the one being integrated.
        StaleTick = "stale_tick",
        /// Bytes after the message.
        Trailing = "trailing",
        /// Cut short.
        Truncated = "truncated",
        /// Another protocol version.
        Version = "version",
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub status: Status,
    pub scenario: String,
    pub seed: u64,
    pub sim_time_s: f64,
    /// Wall time from the first tick to the end of the run [s].
    pub wall_time_s: f64,
    /// Wall time from launch (or the world's start) to the first tick [s].
    pub startup_s: f64,
    pub ticks: u64,
    pub collisions: Vec<CollisionRecord>,
    /// Smallest distance between two UAV centres over the run [m]; null with one UAV.
    pub min_separation_m: Option<f64>,
    /// Distance flown by all UAVs [m]: the polyline through each UAV's positions in
    /// `trajectory.csv`, the segments added in the file's row order.
    #[serde(default)]
    pub flown_m: f64,
    /// World publishes every observation → every command back, per tick [µs].
    pub tick_rtt_us: Percentiles,
    pub uavs: Vec<UavSummary>,
    /// A sentence on why the run ended.
    pub reason: String,
    pub run_id: String,
    pub clock: ClockKind,
    /// Commands missing when their tick was integrated: in real time, answers that had not
    /// come by their tick (the previous command, one tick old, was flown); in both clocks,
    /// agents that missed the tick deadline and were marked silent.
    pub late_commands: u64,
    /// The real-time speed factor asked for (`--speed`); null in lockstep.
    #[serde(default)]
    pub requested_speed: Option<f64>,
    /// Sim time over wall time from the first tick to the end: the speed the run achieved.
    #[serde(default)]
    pub achieved_speed: f64,
    /// Real time: wall time the clock spent waiting for agents more than one tick behind,
    /// in all [s] (the reason `achieved_speed` is below `requested_speed`). 0 in lockstep.
    #[serde(default)]
    pub clock_wait_s: f64,
    /// Messages dropped, by reason.
    pub rejected_messages: BTreeMap<Reject, u64>,
    /// What went wrong with agents and vehicles, in order: `lost` (liveliness token gone),
    /// `silent` (no command within the lockstep deadline), `failsafe` (the world's failsafe
    /// took over), `descend`, `landed`, `rejoined`, `released` (a rejoined agent flies again),
    /// `faulted` (the state diverged; the UAV is frozen). `events.csv` has these and the
    /// coordination events (waits, temporary goals, arrivals).
    #[serde(default)]
    pub faults: Vec<EventRecord>,
    /// The coordination policy of the run and whether its guarantee applies.
    #[serde(default)]
    pub policy: PolicyReport,
    /// Whether every UAV's collision sphere stayed inside the cells it held.
    #[serde(default)]
    pub containment: Containment,
}

/// `summary.json` `containment`: the world's check, at every physics step, that each UAV's
/// collision sphere lies inside the cells of its latest intent (its start cell before the
/// first). From true state and relayed intents only, whatever the agents believe.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Containment {
    /// Episodes of a UAV going from inside its held cells to outside them (each one an
    /// `excursion` event).
    pub violations: u64,
    /// The furthest any sphere reached into a cell its UAV did not hold, over all physics
    /// steps [m]; at most the collision radius. 0 when none did.
    pub max_excursion_m: f64,
}

/// `summary.json` `policy`: which rules the agents flew by, and whether the policy's liveness
/// guarantee applies to this scenario (docs/coordination.md §10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyReport {
    pub kind: PolicyKind,
    /// The paper's rules: where the stalemate rule puts the temporary goal.
    pub temporary_goal: Option<TemporaryGoal>,
    /// `None` for a policy without a guarantee (the paper's).
    pub guarantee: Option<Guarantee>,
}

impl Default for PolicyReport {
    fn default() -> Self {
        Self { kind: PolicyKind::Paper, temporary_goal: Some(TemporaryGoal::Goal), guarantee: None }
    }
}

/// Whether a policy's guarantee holds for the run's scenario, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Guarantee {
    /// What it promises when its conditions hold.
    pub promise: String,
    pub applies: bool,
    /// The conditions, each said as met or not.
    pub conditions: String,
}

/// One thing that happened to one UAV (`summary.json` `faults`, and `events.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventRecord {
    pub time_s: f64,
    pub uav: u32,
    pub event: EventKind,
    pub detail: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UavSummary {
    pub id: u32,
    pub start: Cell,
    pub goal: Cell,
    /// On its goal at the end of the run.
    pub reached: bool,
    /// When it last arrived on its goal and stayed there to the end [s]; null when it is not
    /// on its goal at the end.
    pub arrival_time_s: Option<f64>,
    pub moves: u32,
    /// Distance flown [m]: the polyline through its positions in `trajectory.csv`.
    #[serde(default)]
    pub flown_m: f64,
    pub waits: u32,
    pub temporary_goals: u32,
    /// The cells it occupied, in order, start first.
    pub path: Vec<Cell>,
    /// Why it reports it can make no progress, if it does at the end of the run.
    pub stuck: Option<StuckReason>,
    /// Control ticks in which at least one rotor saturated (clamped at 0 or at its limit).
    pub saturated_ticks: u64,
    /// Control ticks in which at least one rotor pushed backwards (negative thrust): only
    /// with `[vehicle] reversible_rotors`.
    #[serde(default)]
    pub reversed_ticks: u64,
    /// Where the world's failsafe is for this UAV at the end (`hold`, `descend`, `landed`),
    /// if it took over and no rejoined agent took back.
    #[serde(default)]
    pub failsafe: Option<String>,
    /// Why the UAV was frozen (its state diverged), if it was.
    #[serde(default)]
    pub faulted: Option<String>,
    /// When it first arrived on its goal [s] (under a policy that can push a UAV off its goal,
    /// it may have left it again).
    #[serde(default)]
    pub first_arrival_s: Option<f64>,
    /// How many times it arrived on its goal.
    #[serde(default)]
    pub arrivals: u32,
    /// Distance from its position to its command's set-point [m], once per command, against
    /// the state its agent saw; null when no command was applied.
    #[serde(default)]
    pub tracking_error_m: Option<TrackingError>,
}

/// `summary.json` `uavs[].tracking_error_m`: nearest-rank percentiles and the largest sample
/// [m]. The percentiles are read from a log-binned histogram: at most 0.8 % above the sample
/// they stand for; `max` is exact.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TrackingError {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CollisionRecord {
    pub time_s: f64,
    pub kind: CollisionKind,
    pub uavs: Vec<u32>,
    pub cell: Option<Cell>,
    /// The wall, floor or ceiling touched ("boundary").
    pub wall: Option<String>,
    /// Centre distance (uav), or distance from the centre to the box or wall [m].
    pub distance_m: f64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    pub p50: f64,
    pub p99: f64,
}

impl Percentiles {
    /// Nearest-rank percentiles of `samples` (sorted in place); zeros when empty.
    pub fn of(samples: &mut [f64]) -> Self {
        if samples.is_empty() {
            return Self::default();
        }
        samples.sort_by(f64::total_cmp);
        let rank = |p: f64| samples[((p * samples.len() as f64).ceil() as usize).clamp(1, samples.len()) - 1];
        Self { p50: rank(0.50), p99: rank(0.99) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let mut v: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        assert_eq!(Percentiles::of(&mut v), Percentiles { p50: 50.0, p99: 99.0 });
        assert_eq!(Percentiles::of(&mut [7.0]), Percentiles { p50: 7.0, p99: 7.0 });
        assert_eq!(Percentiles::of(&mut []), Percentiles::default());
    }

    #[test]
    fn status_serialises_as_the_spec_words() {
        assert_eq!(serde_json::to_string(&Status::Deadlock).unwrap(), "\"deadlock\"");
    }

    /// Every word enum: serialised, displayed and parsed as its word, and back.
    fn round_trips<T>(all: &[T])
    where
        T: Copy + PartialEq + std::fmt::Debug + std::fmt::Display + std::str::FromStr<Err = String>,
        T: Serialize + serde::de::DeserializeOwned,
    {
        for &v in all {
            let word = v.to_string();
            assert_eq!(serde_json::to_string(&v).unwrap(), format!("\"{word}\""));
            assert_eq!(serde_json::from_str::<T>(&format!("\"{word}\"")).unwrap(), v);
            assert_eq!(word.parse::<T>(), Ok(v));
        }
    }

    #[test]
    fn outcomes_are_written_as_their_words() {
        round_trips(Status::ALL);
        round_trips(ClockKind::ALL);
        round_trips(CollisionKind::ALL);
        round_trips(EventKind::ALL);
        round_trips(Reject::ALL);
        let err = "landing".parse::<EventKind>().unwrap_err();
        assert!(err.starts_with("`landing` is none of wait, ") && err.contains("descend, landed"), "{err}");
        let faults: Vec<&str> = EventKind::ALL.iter().filter(|e| e.is_fault()).map(|e| e.as_str()).collect();
        assert_eq!(faults, ["lost", "silent", "failsafe", "descend", "landed", "rejoined", "released", "faulted"]);
    }

    #[test]
    fn rejected_messages_keep_their_alphabetical_keys() {
        let words: Vec<&str> = Reject::ALL.iter().map(|r| r.as_str()).collect();
        let mut sorted = words.clone();
        sorted.sort_unstable();
        assert_eq!(words, sorted, "declaration order is the order summary.json lists them in");
        let counts: BTreeMap<Reject, u64> = [(Reject::StaleTick, 2), (Reject::Duplicate, 3)].into();
        let text = serde_json::to_string(&counts).unwrap();
        assert_eq!(text, r#"{"duplicate":3,"stale_tick":2}"#);
        assert_eq!(serde_json::from_str::<BTreeMap<Reject, u64>>(&text).unwrap(), counts);
    }

    #[test]
    fn containment_and_tracking_error_keep_their_keys() {
        let c = Containment { violations: 2, max_excursion_m: 0.0125 };
        assert_eq!(serde_json::to_string(&c).unwrap(), r#"{"violations":2,"max_excursion_m":0.0125}"#);
        let t = TrackingError { p50: 0.5, p99: 1.0, max: 1.25 };
        assert_eq!(serde_json::to_string(&t).unwrap(), r#"{"p50":0.5,"p99":1.0,"max":1.25}"#);
    }

    #[test]
    fn a_stuck_reason_is_written_as_before() {
        assert_eq!(serde_json::to_string(&StuckReason::NoPath).unwrap(), "\"NoPath\"");
    }
}
