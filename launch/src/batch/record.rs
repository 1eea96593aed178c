//! One row of `batch.csv`: what one run of a batch gave, read from its `summary.json`.

use anyhow::Result;
use serde::{Deserialize, Deserializer, Serialize};
use swarm_common::summary::{Status, Summary};

use super::plan::{describe, Job, Variant};

/// How a run ended: a status of the run itself, or no run at all.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Run(Status),
    /// `launch run` failed (exit 2): no summary.
    Error,
    /// Stopped by an interrupt of the batch; left out of the tables.
    Interrupted,
}

impl Outcome {
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Run(s) => s.as_str(),
            Outcome::Error => "error",
            Outcome::Interrupted => "interrupted",
        }
    }
}

/// Written to `batch.json` and, read back, to `shard.json`, so that a merge tables exactly the
/// rows the shards recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunRecord {
    pub uavs: u32,
    /// The run's variant (`paper`, `paper-position`, `pibt`, `pibt-continuous`, …): its motion
    /// too.
    pub policy: Variant,
    pub seed: u64,
    #[serde(serialize_with = "outcome_name", deserialize_with = "outcome_from_name")]
    pub status: Outcome,
    /// The run's `reason`, or the end of `launch run`'s output when it failed.
    pub reason: String,
    /// The last arrival [s] of simulated time, when every UAV arrived.
    pub makespan_s: Option<f64>,
    /// Sum over UAVs of the distance flown [m]: the polyline through the positions at every
    /// control tick of `trajectory.csv` (`summary.json` `flown_m`).
    pub sum_path_length_m: Option<f64>,
    /// Sum over UAVs of the cells moved through × the cell edge [m] (`moves` in summary.json).
    pub sum_grid_path_m: Option<f64>,
    pub waits: Option<u32>,
    pub temporary_goals: Option<u32>,
    pub collisions: Option<usize>,
    pub min_separation_m: Option<f64>,
    pub sim_time_s: Option<f64>,
    /// Wall time of the `launch run` process, spawn to exit [s].
    pub wall_time_s: f64,
    /// The run's folder, relative to the batch's `--out`.
    pub folder: String,
    /// Whether the policy's liveness guarantee applies to the run's scenario (`summary.json`
    /// `policy.guarantee.applies`); `None` for a policy without one, or without a summary.
    pub guarantee: Option<bool>,
    /// Times a UAV's collision sphere left the cells it held (`summary.json`
    /// `containment.violations`).
    pub containment_violations: Option<u64>,
    /// How far any sphere poked outside its held cells [m] (`containment.max_excursion_m`).
    pub max_excursion_m: Option<f64>,
    /// The largest of the UAVs' tracking error p99s [m] (`uavs[].tracking_error_m.p99`).
    pub tracking_error_p99_m: Option<f64>,
}

fn outcome_name<S: serde::Serializer>(o: &Outcome, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(o.as_str())
}

fn outcome_from_name<'de, D: Deserializer<'de>>(d: D) -> Result<Outcome, D::Error> {
    let name = String::deserialize(d)?;
    match name.as_str() {
        "error" => Ok(Outcome::Error),
        "interrupted" => Ok(Outcome::Interrupted),
        status => status.parse().map(Outcome::Run).map_err(serde::de::Error::custom),
    }
}

impl RunRecord {
    /// A run of `job` that produced no summary.
    pub fn failed(job: &Job, status: Outcome, reason: String, wall_time_s: f64) -> Self {
        Self {
            uavs: job.uavs,
            policy: job.variant,
            seed: job.seed,
            status,
            reason,
            makespan_s: None,
            sum_path_length_m: None,
            sum_grid_path_m: None,
            waits: None,
            temporary_goals: None,
            collisions: None,
            min_separation_m: None,
            sim_time_s: None,
            wall_time_s,
            folder: job.folder(),
            guarantee: None,
            containment_violations: None,
            max_excursion_m: None,
            tracking_error_p99_m: None,
        }
    }

    /// The row of a run of `job` that wrote `summary.json`.
    pub fn from_summary(s: &Summary, job: &Job, cell: f64, wall_time_s: f64) -> Self {
        let all_arrived = s.uavs.iter().all(|u| u.reached);
        // `arrival_time_s` is each UAV's final arrival, the one it stayed for.
        let makespan_s = (s.status == Status::Success && all_arrived)
            .then(|| s.uavs.iter().filter_map(|u| u.arrival_time_s).fold(0.0, f64::max));
        Self {
            uavs: s.uavs.len() as u32,
            policy: job.variant,
            seed: s.seed,
            status: Outcome::Run(s.status),
            reason: s.reason.clone(),
            makespan_s,
            sum_path_length_m: Some(s.flown_m),
            sum_grid_path_m: Some(s.uavs.iter().map(|u| u.moves as f64).sum::<f64>() * cell),
            waits: Some(s.uavs.iter().map(|u| u.waits).sum()),
            temporary_goals: Some(s.uavs.iter().map(|u| u.temporary_goals).sum()),
            collisions: Some(s.collisions.len()),
            min_separation_m: s.min_separation_m,
            sim_time_s: Some(s.sim_time_s),
            wall_time_s,
            folder: job.folder(),
            guarantee: s.policy.guarantee.as_ref().map(|g| g.applies),
            containment_violations: Some(s.containment.violations),
            max_excursion_m: Some(s.containment.max_excursion_m),
            tracking_error_p99_m: s.uavs.iter().filter_map(|u| u.tracking_error_m.map(|t| t.p99)).reduce(f64::max),
        }
    }

    pub fn succeeded(&self) -> bool {
        self.status == Outcome::Run(Status::Success)
    }

    /// How messages name the run: `pibt, 5 UAVs, seed 3`, the variant only when `tagged` (the
    /// batch has several).
    pub fn describe(&self, tagged: bool) -> String {
        describe(self.policy, self.uavs, self.seed, tagged)
    }
}
