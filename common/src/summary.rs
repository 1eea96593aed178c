//! `summary.json` (docs/files.md §3): what a run leaves behind, read by `launch`, by tests and by
//! people. The keys from `status` to `uavs` (and in each UAV from `id` to `path`) keep their
//! names in every version; the keys after them say how the run went.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::grid::Cell;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Success,
    Deadlock,
    Collision,
    Timeout,
    Aborted,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Success => "success",
            Status::Deadlock => "deadlock",
            Status::Collision => "collision",
            Status::Timeout => "timeout",
            Status::Aborted => "aborted",
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Which clock ran the world (`summary.json` `clock`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockKind {
    Lockstep,
    Realtime,
}

impl ClockKind {
    pub fn as_str(self) -> &'static str {
        match self {
            ClockKind::Lockstep => "lockstep",
            ClockKind::Realtime => "realtime",
        }
    }
}

impl std::fmt::Display for ClockKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What a UAV hit (`summary.json` `collisions[].kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CollisionKind {
    /// Another UAV.
    Uav,
    /// An obstacle cell.
    Obstacle,
    /// A wall, the floor or the ceiling.
    Boundary,
}

impl CollisionKind {
    pub fn as_str(self) -> &'static str {
        match self {
            CollisionKind::Uav => "uav",
            CollisionKind::Obstacle => "obstacle",
            CollisionKind::Boundary => "boundary",
        }
    }
}

impl std::fmt::Display for CollisionKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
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
    pub rejected_messages: BTreeMap<String, u64>,
    /// What went wrong with agents and vehicles, in order: `lost` (liveliness token gone),
    /// `silent` (no command within the lockstep deadline), `failsafe` (the world's failsafe
    /// took over), `descend`, `landed`, `rejoined`, `released` (a rejoined agent flies again),
    /// `faulted` (the state diverged; the UAV is frozen). `events.csv` has these and the
    /// coordination events (waits, temporary goals, arrivals).
    #[serde(default)]
    pub faults: Vec<EventRecord>,
}

/// One thing that happened to one UAV (`summary.json` `faults`, and `events.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventRecord {
    pub time_s: f64,
    pub uav: u32,
    pub event: String,
    pub detail: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UavSummary {
    pub id: u32,
    pub start: Cell,
    pub goal: Cell,
    pub reached: bool,
    pub arrival_time_s: Option<f64>,
    pub moves: u32,
    pub waits: u32,
    pub temporary_goals: u32,
    /// The cells it occupied, in order, start first.
    pub path: Vec<Cell>,
    /// Why it reports it can make no progress, if it does at the end of the run.
    pub stuck: Option<String>,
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
}
