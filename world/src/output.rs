//! The files a run leaves in its output folder (docs/files.md §2): `trajectory.csv`, streamed as
//! the run goes, and `summary.json`, written at the end. Both are written to a temporary
//! name and renamed into place, so a reader never sees a half-written file and an earlier
//! run's files stay intact until the new ones are complete.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use swarm_common::summary::{EventRecord, Summary};

use crate::sim::TrajectoryRow;

/// The header of `trajectory.csv`; its columns are part of the file format (docs/files.md §4).
pub const TRAJECTORY_HEADER: &str =
    "t,id,x,y,z,vx,vy,vz,r11,r12,r13,r21,r22,r23,r31,r32,r33,wx,wy,wz,f,m1,m2,m3,xd,yd,zd";

pub struct TrajectoryWriter {
    out: BufWriter<File>,
    partial: PathBuf,
    target: PathBuf,
}

impl TrajectoryWriter {
    /// Creates `<dir>/trajectory.csv.partial`; [`TrajectoryWriter::finish`] renames it.
    pub fn create(dir: &Path) -> Result<Self> {
        let target = dir.join("trajectory.csv");
        let partial = dir.join("trajectory.csv.partial");
        let file = File::create(&partial).with_context(|| format!("creating {}", partial.display()))?;
        // A small buffer reaches the disk often: if the world dies, `launch` keeps every complete
        // tick that made it there.
        let mut out = BufWriter::with_capacity(64 << 10, file);
        writeln!(out, "{TRAJECTORY_HEADER}")?;
        Ok(Self { out, partial, target })
    }

    /// Appends rows; numbers use Rust's shortest round-trip form, so the file can be
    /// checked against the model independently.
    pub fn write(&mut self, rows: &[TrajectoryRow]) -> Result<()> {
        for row in rows {
            let s = &row.state;
            let r = &s.r;
            let m = &row.applied.moment;
            writeln!(
                self.out,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                row.time,
                row.id,
                s.x.x,
                s.x.y,
                s.x.z,
                s.v.x,
                s.v.y,
                s.v.z,
                r[(0, 0)],
                r[(0, 1)],
                r[(0, 2)],
                r[(1, 0)],
                r[(1, 1)],
                r[(1, 2)],
                r[(2, 0)],
                r[(2, 1)],
                r[(2, 2)],
                s.omega.x,
                s.omega.y,
                s.omega.z,
                row.applied.thrust,
                m.x,
                m.y,
                m.z,
                row.setpoint.x,
                row.setpoint.y,
                row.setpoint.z
            )
            .with_context(|| format!("writing {}", self.partial.display()))?;
        }
        Ok(())
    }

    pub fn finish(mut self) -> Result<()> {
        self.out.flush().with_context(|| format!("writing {}", self.partial.display()))?;
        fs::rename(&self.partial, &self.target).with_context(|| format!("renaming into {}", self.target.display()))?;
        Ok(())
    }
}

/// Writes `<dir>/summary.json` atomically.
pub fn write_summary(dir: &Path, summary: &Summary) -> Result<()> {
    let text = serde_json::to_string_pretty(summary)? + "\n";
    write_atomic(&dir.join("summary.json"), text.as_bytes())
}

/// Copies the scenario's text to `<dir>/scenario.toml`, so the folder holds what is needed to
/// replay the run (`launch run <dir>/scenario.toml`) and to draw it (`launch plot <dir>`).
pub fn write_scenario(dir: &Path, text: &str) -> Result<()> {
    write_atomic(&dir.join(SCENARIO_FILE), text.as_bytes())
}

/// Writes `<dir>/events.csv` atomically: `t,id,event,detail`, one row per event in order
/// (detail is quoted when it holds a comma or a quote).
pub fn write_events(dir: &Path, events: &[EventRecord]) -> Result<()> {
    let mut text = String::from(EVENTS_HEADER);
    text.push('\n');
    for e in events {
        let detail = if e.detail.contains([',', '"', '\n']) {
            format!("\"{}\"", e.detail.replace('"', "\"\"").replace('\n', " "))
        } else {
            e.detail.clone()
        };
        text.push_str(&format!("{},{},{},{}\n", e.time_s, e.uav, e.event, detail));
    }
    write_atomic(&dir.join("events.csv"), text.as_bytes())
}

/// The header of `events.csv`.
pub const EVENTS_HEADER: &str = "t,id,event,detail";

/// The name of the scenario copy in an output folder.
pub const SCENARIO_FILE: &str = "scenario.toml";

/// Writes `target` through `<target>.partial` and a rename, so a reader never sees half a file
/// and an earlier version stays whole until the new one is complete.
pub fn write_atomic(target: &Path, bytes: &[u8]) -> Result<()> {
    let mut partial = target.as_os_str().to_owned();
    partial.push(".partial");
    let partial = PathBuf::from(partial);
    fs::write(&partial, bytes).with_context(|| format!("writing {}", partial.display()))?;
    fs::rename(&partial, target).with_context(|| format!("renaming into {}", target.display()))?;
    Ok(())
}

/// Makes sure `dir` exists and is writable before a run starts, so a bad `--out` fails
/// before any process is spawned.
pub fn prepare_dir(dir: &Path) -> Result<()> {
    fs::create_dir_all(dir).with_context(|| format!("creating output folder {}", dir.display()))?;
    let probe = dir.join(".write-test");
    fs::write(&probe, b"").with_context(|| format!("output folder {} is not writable", dir.display()))?;
    fs::remove_file(&probe).ok();
    Ok(())
}
