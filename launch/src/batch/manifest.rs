//! `shard.json`, what a `launch batch --shard I/N` leaves beside its runs and tables so that
//! `launch batch merge` can check the shards belong together and table them as one batch; and
//! `merge.json`, what a merge leaves beside the tables to say where they came from. The writer
//! and the typed reader of both files.
//!
//! Two shards are of the same batch when their [`BatchIdentity`] is equal: the source of the
//! scenarios (the base file's path as given and its content, or the generated room), the seeds,
//! the UAV counts, the variants, the engine and what the run folders keep. Flags that change
//! neither a run nor a table (`--jobs`, `--quiet`, `--json`, `--force`, `--out`) may differ
//! between shards.

use std::fs;
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use clap::ValueEnum;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use swarm_common::run_folder::write_atomic;

use super::args::{parse_seeds, SeedRange};
use super::output::{Keep, MERGE_FILE, SHARD_FILE};
use super::plan::Variant;
use super::record::RunRecord;
use super::shard::ShardSpec;
use crate::run::Engine;

/// The version of both files' layout; a reader refuses another.
pub const FORMAT: u32 = 1;

/// What makes two batches the same batch: every input that changes a run or a table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchIdentity {
    pub source: SourceIdentity,
    #[serde(serialize_with = "display", deserialize_with = "seeds")]
    pub seeds: SeedRange,
    /// The UAV counts, ascending.
    pub uavs: Vec<u32>,
    /// The variants, in the batch's order.
    pub variants: Vec<Variant>,
    #[serde(serialize_with = "value_name", deserialize_with = "value_enum")]
    pub engine: Engine,
    #[serde(serialize_with = "value_name", deserialize_with = "value_enum")]
    pub keep: Keep,
}

/// Where the scenarios come from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum SourceIdentity {
    /// `--base`: the path as given (it is written in `results.md` and every `scenario.toml`) and
    /// the file as parsed, written back as TOML (comments and layout aside, what the runs read).
    Base { path: String, scenario: String },
    /// `--room` and `--density`.
    Room { size: [u32; 3], density: f64 },
}

impl BatchIdentity {
    /// The first input in which `self` and `other` differ, as `name: A against B`.
    pub fn difference(&self, other: &BatchIdentity) -> Option<String> {
        let words = |v: &[Variant]| v.iter().map(Variant::to_string).collect::<Vec<_>>().join(",");
        let counts = |u: &[u32]| u.iter().map(u32::to_string).collect::<Vec<_>>().join(",");
        let source = |s: &SourceIdentity| match s {
            SourceIdentity::Base { path, .. } => format!("--base {path}"),
            SourceIdentity::Room { size, density } => {
                format!("--room {},{},{} --density {density}", size[0], size[1], size[2])
            }
        };
        let pairs = [
            ("the source", source(&self.source), source(&other.source)),
            ("--seeds", self.seeds.to_string(), other.seeds.to_string()),
            ("--uavs", counts(&self.uavs), counts(&other.uavs)),
            ("the variants (--policy, --temporary-goal, --motion)", words(&self.variants), words(&other.variants)),
            ("--engine", self.engine.flag().to_owned(), other.engine.flag().to_owned()),
            ("--keep", value_word(&self.keep), value_word(&other.keep)),
        ];
        if let Some((name, a, b)) = pairs.iter().find(|(_, a, b)| a != b) {
            return Some(format!("{name}: {a} against {b}"));
        }
        match (&self.source, &other.source) {
            (SourceIdentity::Base { path, scenario: a }, SourceIdentity::Base { scenario: b, .. }) if a != b => {
                Some(format!("the content of --base {path}: the file changed between the shards"))
            }
            _ => (self != other).then(|| "their inputs".to_owned()),
        }
    }
}

/// `shard.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardManifest {
    /// [`FORMAT`].
    pub format: u32,
    pub shard: ShardSpec,
    /// The whole batch this shard is part of.
    pub batch: BatchIdentity,
    /// The batch's size, every shard's runs together.
    pub batch_runs: usize,
    /// The arguments after `launch`, as typed.
    pub command: Vec<String>,
    /// How `results.md` names the source (`base scenario scenarios/paper.toml`, …).
    pub source: String,
    /// When the shard started and wrote its tables, in seconds since 1970 (UTC): a merge's wall
    /// time is from the first start to the last end.
    pub started_unix_s: f64,
    pub finished_unix_s: f64,
    /// Runs at a time (`--jobs`).
    pub workers: usize,
    /// Whether the shard was interrupted before running all of its runs.
    pub interrupted: bool,
    /// Its runs' rows, in the batch's table order, each folder under `runs/`.
    pub runs: Vec<RunRecord>,
}

/// `merge.json`: the shards a merged batch's tables were made from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MergeManifest {
    /// [`FORMAT`].
    pub format: u32,
    pub batch: BatchIdentity,
    /// The arguments after `launch` of the merge, as typed.
    pub command: Vec<String>,
    /// The shards, by index.
    pub shards: Vec<MergedShard>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MergedShard {
    pub shard: ShardSpec,
    /// The shard's folder, as the merge was given it.
    pub folder: String,
    pub command: Vec<String>,
    pub started_unix_s: f64,
    pub finished_unix_s: f64,
    pub workers: usize,
    pub runs: usize,
}

/// Seconds since 1970 (UTC), for a shard's start and end.
pub fn unix_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// Writes `value` as pretty JSON to `dir/name`, atomically.
pub fn write<T: Serialize>(dir: &Path, name: &str, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)? + "\n";
    write_atomic(&dir.join(name), text.as_bytes()).with_context(|| format!("writing {}", dir.join(name).display()))
}

/// Reads the manifest of the shard folder `dir`, saying what the folder is when it is not a
/// shard's.
pub fn read_shard(dir: &Path) -> Result<ShardManifest> {
    if !dir.is_dir() {
        bail!("{}: no such folder (each argument is the --out of one `launch batch --shard I/N`)", dir.display());
    }
    let path = dir.join(SHARD_FILE);
    if !path.exists() {
        let what = if dir.join(MERGE_FILE).exists() {
            "it holds a merged batch (merge.json), not a shard".to_owned()
        } else if dir.join("batch.csv").exists() {
            "it holds a whole batch, run without --shard".to_owned()
        } else if dir.join(super::output::RUNS_DIR).exists() {
            format!("it has runs/ but no {SHARD_FILE}: a shard writes that file last, so this one did not finish (run it again with --force)")
        } else {
            format!("it has no {SHARD_FILE}")
        };
        bail!("{} is not a shard of a batch: {what}", dir.display());
    }
    let text = fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let format: FormatOnly = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a shard manifest of launch batch", path.display()))?;
    if format.format != FORMAT {
        bail!(
            "{}: format {} is not this launch's ({FORMAT}): merge it with the launch that ran the shard",
            path.display(),
            format.format
        );
    }
    serde_json::from_str(&text).with_context(|| format!("{}: not a shard manifest of launch batch", path.display()))
}

/// Just the `format` key, read first so that a file of another version is named as such.
#[derive(Deserialize)]
struct FormatOnly {
    format: u32,
}

fn display<T: std::fmt::Display, S: Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(v)
}

fn seeds<'de, D: Deserializer<'de>>(d: D) -> Result<SeedRange, D::Error> {
    parse_seeds(&String::deserialize(d)?).map_err(serde::de::Error::custom)
}

/// A flag's value as `--help` lists it (`inproc`, `failed`).
fn value_word<T: ValueEnum>(v: &T) -> String {
    v.to_possible_value().map_or_else(String::new, |p| p.get_name().to_owned())
}

fn value_name<T: ValueEnum, S: Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&value_word(v))
}

fn value_enum<'de, T: ValueEnum, D: Deserializer<'de>>(d: D) -> Result<T, D::Error> {
    let word = String::deserialize(d)?;
    T::from_str(&word, false).map_err(serde::de::Error::custom)
}

#[cfg(test)]
mod tests {
    use swarm_common::params::{MotionKind, PolicyKind, TemporaryGoal};

    use super::*;

    pub fn identity() -> BatchIdentity {
        BatchIdentity {
            source: SourceIdentity::Room { size: [5, 5, 2], density: 0.1 },
            seeds: SeedRange { start: 0, end: 3 },
            uavs: vec![1, 2],
            variants: vec![
                Variant::new(PolicyKind::Paper, TemporaryGoal::Position),
                Variant::new(PolicyKind::Pibt, TemporaryGoal::Goal),
                Variant::new(PolicyKind::Pibt, TemporaryGoal::Goal).with_motion(MotionKind::Continuous),
            ],
            engine: Engine::Inproc,
            keep: Keep::Failed,
        }
    }

    #[test]
    fn the_identity_round_trips_and_names_what_differs() {
        let a = identity();
        let text = serde_json::to_string(&a).unwrap();
        assert!(text.contains("\"seeds\":\"0..3\"") && text.contains("\"engine\":\"inproc\""), "{text}");
        assert!(text.contains("\"variants\":[\"paper-position\",\"pibt\",\"pibt-continuous\"]"), "{text}");
        assert_eq!(serde_json::from_str::<BatchIdentity>(&text).unwrap(), a);
        assert_eq!(a.difference(&a), None);
        let b = BatchIdentity { seeds: SeedRange { start: 0, end: 4 }, ..a.clone() };
        assert_eq!(a.difference(&b).unwrap(), "--seeds: 0..3 against 0..4");
        let b = BatchIdentity { uavs: vec![1], ..a.clone() };
        assert_eq!(a.difference(&b).unwrap(), "--uavs: 1,2 against 1");
        let b = BatchIdentity { engine: Engine::Bus, ..a.clone() };
        assert_eq!(a.difference(&b).unwrap(), "--engine: inproc against bus");
        let b = BatchIdentity { keep: Keep::All, ..a.clone() };
        assert_eq!(a.difference(&b).unwrap(), "--keep: failed against all");
        let b = BatchIdentity { variants: vec![a.variants[1]], ..a.clone() };
        assert!(a
            .difference(&b)
            .unwrap()
            .starts_with("the variants (--policy, --temporary-goal, --motion): paper-position,pibt,pibt-continuous"));
        let stopping = BatchIdentity { variants: vec![a.variants[0], a.variants[1], a.variants[1]], ..a.clone() };
        assert!(a.difference(&stopping).unwrap().ends_with("against paper-position,pibt,pibt"), "--motion differs");
        let base = |scenario: &str| BatchIdentity {
            source: SourceIdentity::Base { path: "b.toml".into(), scenario: scenario.into() },
            ..a.clone()
        };
        assert_eq!(a.difference(&base("x")).unwrap(), "the source: --room 5,5,2 --density 0.1 against --base b.toml");
        assert!(base("x").difference(&base("y")).unwrap().contains("the file changed"));
        assert!(serde_json::from_str::<BatchIdentity>(&text.replace("inproc", "steam")).is_err());
        assert!(serde_json::from_str::<BatchIdentity>(&text.replace("\"keep\"", "\"kept\"")).is_err());
    }

    #[test]
    fn folders_that_are_not_shards_are_named_for_what_they_are() {
        let dir = tempfile::tempdir().unwrap();
        let e = read_shard(&dir.path().join("missing")).unwrap_err().to_string();
        assert!(e.contains("no such folder"), "{e}");
        let e = read_shard(dir.path()).unwrap_err().to_string();
        assert!(e.contains("is not a shard of a batch: it has no shard.json"), "{e}");
        fs::create_dir(dir.path().join("runs")).unwrap();
        let e = read_shard(dir.path()).unwrap_err().to_string();
        assert!(e.contains("did not finish"), "{e}");
        fs::write(dir.path().join("batch.csv"), "").unwrap();
        assert!(read_shard(dir.path()).unwrap_err().to_string().contains("run without --shard"));
        fs::write(dir.path().join(SHARD_FILE), "{\"format\": 9}").unwrap();
        assert!(read_shard(dir.path()).unwrap_err().to_string().contains("format 9"));
        fs::write(dir.path().join(SHARD_FILE), "{\"format\": 1}").unwrap();
        let e = format!("{:#}", read_shard(dir.path()).unwrap_err());
        assert!(e.contains("not a shard manifest"), "{e}");
        // Every float read back to the same bits: the merge tables them as the shard had them.
        let job = super::super::plan::Job { variant: identity().variants[0], uavs: 2, seed: 7, tagged: true };
        let mut record = RunRecord::failed(&job, super::super::record::Outcome::Error, "a, \"b\"".into(), 0.1 + 0.2);
        record.makespan_s = Some(14.040000000000001);
        record.min_separation_m = Some(1.0000000069319996);
        record.guarantee = Some(false);
        let manifest = ShardManifest {
            format: FORMAT,
            shard: ShardSpec { index: 1, count: 2 },
            batch: identity(),
            batch_runs: 12,
            command: vec!["batch".into(), "--shard".into(), "1/2".into()],
            source: "s".into(),
            started_unix_s: 1.5,
            finished_unix_s: 2.5,
            workers: 2,
            interrupted: false,
            runs: vec![record],
        };
        write(dir.path(), SHARD_FILE, &manifest).unwrap();
        assert_eq!(read_shard(dir.path()).unwrap(), manifest);
    }
}
