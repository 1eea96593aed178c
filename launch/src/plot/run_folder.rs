//! Reading a run folder (`launch run --out DIR`): the summary, the trajectory, the scenario copy
//! and, when present, the event log.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use swarm_common::scenario::Scenario;
use swarm_common::summary::Summary;

/// The files `launch plot` draws from.
pub struct RunFolder {
    pub summary: Summary,
    pub scenario: Scenario,
    /// Per UAV id, its samples in time order.
    pub tracks: BTreeMap<u32, Vec<Sample>>,
    /// `None` when the folder has no `events.csv` (runs from before it was written).
    pub events: Option<Vec<Event>>,
}

/// One row of `trajectory.csv`, the columns the figures use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t: f64,
    /// Position [m].
    pub x: [f64; 3],
    /// Body angular velocity [rad/s].
    pub w: [f64; 3],
    /// Set-point [m].
    pub xd: [f64; 3],
}

/// One row of `events.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub t: f64,
    pub id: u32,
    pub event: String,
    pub detail: String,
}

const SUMMARY: &str = "summary.json";
const TRAJECTORY: &str = "trajectory.csv";
const SCENARIO: &str = "scenario.toml";
pub const EVENTS: &str = "events.csv";

impl RunFolder {
    pub fn load(dir: &Path) -> Result<RunFolder> {
        if !dir.exists() {
            bail!("run folder {} does not exist (make one with `launch run <scenario> --out {0}`)", dir.display());
        }
        if !dir.is_dir() {
            bail!("{} is not a folder: give the output folder of `launch run`", dir.display());
        }
        let missing: Vec<&str> = [SUMMARY, TRAJECTORY].into_iter().filter(|f| !dir.join(f).is_file()).collect();
        if !missing.is_empty() {
            bail!(
                "not a run folder: {} (expected summary.json and trajectory.csv from `launch run`; missing {})",
                dir.display(),
                missing.join(" and ")
            );
        }
        let summary_path = dir.join(SUMMARY);
        let text = read(&summary_path)?;
        let summary: Summary = serde_json::from_str(&text)
            .with_context(|| format!("{} is not a summary written by `launch run`", summary_path.display()))?;
        let scenario_path = dir.join(SCENARIO);
        if !scenario_path.is_file() {
            bail!(
                "{} has no {SCENARIO} (the scenario copy `launch run` writes): the obstacles cannot be drawn; \
                 run the scenario again with this version",
                dir.display()
            );
        }
        let scenario = Scenario::from_toml_str(&read(&scenario_path)?)
            .with_context(|| format!("reading {}", scenario_path.display()))?;
        let tracks = parse_trajectory(&read(&dir.join(TRAJECTORY))?)
            .with_context(|| format!("reading {}", dir.join(TRAJECTORY).display()))?;
        if let Some(u) = summary.uavs.iter().find(|u| !tracks.contains_key(&u.id)) {
            bail!("{} has no rows for UAV {} of summary.json: the two files are not from one run", TRAJECTORY, u.id);
        }
        let events_path = dir.join(EVENTS);
        let events = if events_path.is_file() {
            Some(parse_events(&read(&events_path)?).with_context(|| format!("reading {}", events_path.display()))?)
        } else {
            None
        };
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

/// Parses `trajectory.csv` by column name, so added columns do not break it.
pub fn parse_trajectory(text: &str) -> Result<BTreeMap<u32, Vec<Sample>>> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().context("empty file")?.split(',').collect();
    let col = |name: &str| {
        header.iter().position(|h| *h == name).with_context(|| format!("no `{name}` column in the header"))
    };
    let [t, id] = [col("t")?, col("id")?];
    let x = [col("x")?, col("y")?, col("z")?];
    let w = [col("wx")?, col("wy")?, col("wz")?];
    let xd = [col("xd")?, col("yd")?, col("zd")?];
    let mut tracks: BTreeMap<u32, Vec<Sample>> = BTreeMap::new();
    for (n, line) in lines.enumerate() {
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        let row = n + 2;
        if fields.len() != header.len() {
            bail!("line {row} has {} fields, the header {}", fields.len(), header.len());
        }
        let num = |i: usize| -> Result<f64> {
            fields[i]
                .parse()
                .with_context(|| format!("line {row}, column `{}`: `{}` is not a number", header[i], fields[i]))
        };
        let three = |c: [usize; 3]| -> Result<[f64; 3]> { Ok([num(c[0])?, num(c[1])?, num(c[2])?]) };
        let uav: u32 = fields[id].parse().with_context(|| format!("line {row}: `{}` is not a UAV id", fields[id]))?;
        tracks.entry(uav).or_default().push(Sample { t: num(t)?, x: three(x)?, w: three(w)?, xd: three(xd)? });
    }
    if tracks.is_empty() {
        bail!("no rows after the header");
    }
    Ok(tracks)
}

/// Parses `events.csv` (`t,id,event,detail`; `detail` is free text and may be quoted).
pub fn parse_events(text: &str) -> Result<Vec<Event>> {
    let mut lines = text.lines();
    let header = lines.next().context("empty file")?;
    if split_csv(header) != ["t", "id", "event", "detail"] {
        bail!("header is `{header}`, expected `t,id,event,detail`");
    }
    let mut events = Vec::new();
    for (n, line) in lines.enumerate() {
        if line.is_empty() {
            continue;
        }
        let row = n + 2;
        let mut f = split_csv(line);
        if f.len() < 3 {
            bail!("line {row} has {} fields, expected 4", f.len());
        }
        // An unquoted detail with commas ("[3,4,5]") is split too: join it back.
        let detail = f.split_off(3).join(",");
        let t = f[0].parse().with_context(|| format!("line {row}: `{}` is not a time", f[0]))?;
        let id = f[1].parse().with_context(|| format!("line {row}: `{}` is not a UAV id", f[1]))?;
        events.push(Event { t, id, event: f[2].clone(), detail });
    }
    Ok(events)
}

/// Splits one CSV line (RFC 4180 quoting).
fn split_csv(line: &str) -> Vec<String> {
    let mut fields = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        let field = fields.last_mut().expect("never empty");
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => fields.push(String::new()),
            (c, _) => field.push(c),
        }
    }
    fields
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_keep_details_with_commas_quoted_or_not() {
        let text = "t,id,event,detail\n1.5,2,wait,\"[3,4,5]\"\n2,0,temporary_goal,[1,2,3]\n3,1,arrived,\n";
        let e = parse_events(text).unwrap();
        assert_eq!(e.len(), 3);
        assert_eq!((e[0].t, e[0].id, e[0].event.as_str(), e[0].detail.as_str()), (1.5, 2, "wait", "[3,4,5]"));
        assert_eq!(e[1].detail, "[1,2,3]");
        assert_eq!(e[2].detail, "");
        assert!(parse_events("a,b\n").is_err());
    }

    #[test]
    fn trajectory_is_read_by_column_name() {
        let text = "t,id,x,y,z,wx,wy,wz,xd,yd,zd,extra\n0,1,1,2,3,4,5,6,7,8,9,x\n0.01,1,1,2,3,4,5,6,7,8,9.5,y\n";
        let t = parse_trajectory(text).unwrap();
        assert_eq!(t[&1].len(), 2);
        assert_eq!(t[&1][1].xd, [7.0, 8.0, 9.5]);
        assert_eq!(t[&1][0].w, [4.0, 5.0, 6.0]);
        let err = parse_trajectory("t,id,x\n").unwrap_err();
        assert!(err.to_string().contains("`y`"), "{err}");
    }
}
