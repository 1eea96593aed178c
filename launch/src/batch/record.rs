//! One row of `batch.csv`: what one run of a batch gave, read from its `summary.json` and
//! `trajectory.csv`.

use std::path::Path;

use anyhow::Result;
use serde::Serialize;
use swarm_common::run_folder::TrajectoryReader;
use swarm_common::summary::{Status, Summary};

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

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunRecord {
    pub uavs: u32,
    pub seed: u64,
    #[serde(serialize_with = "outcome_name")]
    pub status: Outcome,
    /// The run's `reason`, or the end of `launch run`'s output when it failed.
    pub reason: String,
    /// The last arrival [s] of simulated time, when every UAV arrived.
    pub makespan_s: Option<f64>,
    /// Sum over UAVs of the distance flown [m]: the polyline through the positions at every
    /// control tick of `trajectory.csv`.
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
}

fn outcome_name<S: serde::Serializer>(o: &Outcome, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(o.as_str())
}

impl RunRecord {
    /// A run that produced no summary.
    pub fn failed(uavs: u32, seed: u64, status: Outcome, reason: String, wall_time_s: f64, folder: String) -> Self {
        Self {
            uavs,
            seed,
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
            folder,
        }
    }

    /// The row of a run that wrote `summary.json`; `flown` is the path length from
    /// `trajectory.csv`, when it could be read.
    pub fn from_summary(s: &Summary, cell: f64, flown: Option<f64>, wall_time_s: f64, folder: String) -> Self {
        let all_arrived = s.uavs.iter().all(|u| u.reached);
        let makespan_s = (s.status == Status::Success && all_arrived)
            .then(|| s.uavs.iter().filter_map(|u| u.arrival_time_s).fold(0.0, f64::max));
        Self {
            uavs: s.uavs.len() as u32,
            seed: s.seed,
            status: Outcome::Run(s.status),
            reason: s.reason.clone(),
            makespan_s,
            sum_path_length_m: flown,
            sum_grid_path_m: Some(s.uavs.iter().map(|u| u.moves as f64).sum::<f64>() * cell),
            waits: Some(s.uavs.iter().map(|u| u.waits).sum()),
            temporary_goals: Some(s.uavs.iter().map(|u| u.temporary_goals).sum()),
            collisions: Some(s.collisions.len()),
            min_separation_m: s.min_separation_m,
            sim_time_s: Some(s.sim_time_s),
            wall_time_s,
            folder,
        }
    }

    pub fn succeeded(&self) -> bool {
        self.status == Outcome::Run(Status::Success)
    }
}

/// Sum over UAVs of the length of the polyline through their positions in `trajectory.csv`
/// (docs/files.md §4).
pub fn flown_path_length(trajectory: &Path) -> Result<f64> {
    let mut last: Vec<Option<[f64; 3]>> = Vec::new();
    let mut total = 0.0;
    for row in TrajectoryReader::open(trajectory)? {
        let row = row?;
        let (id, x) = (row.id as usize, row.state.x);
        if last.len() <= id {
            last.resize(id + 1, None);
        }
        if let Some(p) = last[id] {
            total += ((x[0] - p[0]).powi(2) + (x[1] - p[1]).powi(2) + (x[2] - p[2]).powi(2)).sqrt();
        }
        last[id] = Some([x[0], x[1], x[2]]);
    }
    Ok(total)
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_common::run_folder::{TRAJECTORY_FILE, TRAJECTORY_HEADER};

    #[test]
    fn flown_length_follows_each_uav_separately() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(TRAJECTORY_FILE);
        let rest = ",0,0,0,1,0,0,0,1,0,0,0,1,0,0,0,0,0,0,0,0,0,0";
        let rows = [
            TRAJECTORY_HEADER.to_owned(),
            format!("0,0,0,0,0{rest}"),
            format!("0,1,5,5,5{rest}"),
            format!("0.01,0,3,4,0{rest}"),
            format!("0.01,1,5,5,6{rest}"),
            format!("0.02,0,3,4,1{rest}"),
        ];
        std::fs::write(&path, rows.join("\n")).unwrap();
        assert_eq!(flown_path_length(&path).unwrap(), 5.0 + 1.0 + 1.0);
        std::fs::write(&path, format!("{TRAJECTORY_HEADER}\n0,0,1\n")).unwrap();
        let err = flown_path_length(&path).unwrap_err().to_string();
        assert!(err.contains("line 2: 3 fields"), "{err}");
    }
}
