//! Reading a run folder (`launch run --out DIR`): the summary, the trajectory, the scenario copy
//! and, when present, the event log, through [`swarm_common::run_folder`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use swarm_common::run_folder::{
    self, EventRow, TrajectoryReader, EVENTS_FILE, SCENARIO_FILE, SUMMARY_FILE, TRAJECTORY_FILE,
};
use swarm_common::scenario::Scenario;
use swarm_common::summary::Summary;

/// The files `launch plot` draws from.
pub struct RunFolder {
    pub summary: Summary,
    pub scenario: Scenario,
    /// Per UAV id, its samples in time order.
    pub tracks: BTreeMap<u32, Vec<Sample>>,
    /// `None` when the folder has no `events.csv` (runs from before it was written).
    pub events: Option<Vec<EventRow>>,
}

/// One row of `trajectory.csv`, the columns the figures use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t: f64,
    /// Position [m].
    pub x: [f64; 3],
    /// Velocity [m/s].
    pub v: [f64; 3],
    /// Body angular velocity [rad/s].
    pub w: [f64; 3],
    /// Set-point [m].
    pub xd: [f64; 3],
}

impl RunFolder {
    pub fn load(dir: &Path) -> Result<RunFolder> {
        if !dir.exists() {
            bail!("run folder {} does not exist (make one with `launch run <scenario> --out {0}`)", dir.display());
        }
        if !dir.is_dir() {
            bail!("{} is not a folder: give the output folder of `launch run`", dir.display());
        }
        let missing: Vec<&str> =
            [SUMMARY_FILE, TRAJECTORY_FILE].into_iter().filter(|f| !dir.join(f).is_file()).collect();
        if !missing.is_empty() {
            bail!(
                "not a run folder: {} (expected {SUMMARY_FILE} and {TRAJECTORY_FILE} from `launch run`; missing {})",
                dir.display(),
                missing.join(" and ")
            );
        }
        let summary = run_folder::read_summary(dir)?;
        let scenario_path = dir.join(SCENARIO_FILE);
        if !scenario_path.is_file() {
            bail!(
                "{} has no {SCENARIO_FILE} (the scenario copy `launch run` writes): the obstacles cannot be drawn; \
                 run the scenario again with this version",
                dir.display()
            );
        }
        let scenario = Scenario::from_toml_str(&read(&scenario_path)?)
            .with_context(|| format!("reading {}", scenario_path.display()))?;
        let tracks = read_tracks(&dir.join(TRAJECTORY_FILE))?;
        if let Some(u) = summary.uavs.iter().find(|u| !tracks.contains_key(&u.id)) {
            bail!(
                "{TRAJECTORY_FILE} has no rows for UAV {} of {SUMMARY_FILE}: the two files are not from one run",
                u.id
            );
        }
        let events_path = dir.join(EVENTS_FILE);
        let events = if events_path.is_file() { Some(run_folder::read_events(&events_path)?) } else { None };
        Ok(RunFolder { summary, scenario, tracks, events })
    }

    /// The ids of the run, for error messages.
    pub fn ids(&self) -> String {
        let ids: Vec<String> = self.tracks.keys().map(|id| id.to_string()).collect();
        ids.join(", ")
    }
}

fn read(path: &PathBuf) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))
}

/// Reads `trajectory.csv` into each UAV's samples, in time order.
pub fn read_tracks(path: &Path) -> Result<BTreeMap<u32, Vec<Sample>>> {
    let mut tracks: BTreeMap<u32, Vec<Sample>> = BTreeMap::new();
    for row in TrajectoryReader::open(path)? {
        let row = row?;
        let (s, xd) = (&row.state, &row.setpoint);
        tracks.entry(row.id).or_default().push(Sample {
            t: row.time,
            x: [s.x.x, s.x.y, s.x.z],
            v: [s.v.x, s.v.y, s.v.z],
            w: [s.omega.x, s.omega.y, s.omega.z],
            xd: [xd.x, xd.y, xd.z],
        });
    }
    if tracks.is_empty() {
        bail!("{}: no rows after the header", path.display());
    }
    Ok(tracks)
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_common::run_folder::TRAJECTORY_HEADER;

    #[test]
    fn tracks_hold_the_columns_the_figures_use_per_uav() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(TRAJECTORY_FILE);
        let row = |t: &str, id: u32, zd: &str| {
            format!("{t},{id},1,2,3,0.5,0,-2,1,0,0,0,1,0,0,0,1,4,5,6,9.81,0,0,0,7,8,{zd}\n")
        };
        let text = format!("{TRAJECTORY_HEADER}\n{}{}{}", row("0", 1, "9"), row("0", 0, "9"), row("0.01", 1, "9.5"));
        std::fs::write(&path, text).unwrap();
        let t = read_tracks(&path).unwrap();
        assert_eq!((t[&0].len(), t[&1].len()), (1, 2));
        let sample =
            Sample { t: 0.01, x: [1.0, 2.0, 3.0], v: [0.5, 0.0, -2.0], w: [4.0, 5.0, 6.0], xd: [7.0, 8.0, 9.5] };
        assert_eq!(t[&1][1], sample);
        std::fs::write(&path, format!("{TRAJECTORY_HEADER}\n")).unwrap();
        assert!(read_tracks(&path).unwrap_err().to_string().contains("no rows after the header"));
    }
}
