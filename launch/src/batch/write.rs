//! The files at the top of a batch's `--out` (batch.csv, results.csv, results.md, batch.json,
//! the success plot) and what the command prints: the same for a whole batch, a shard of one,
//! and a merge of its shards, so that the merge writes what the whole batch would.

use std::path::Path;

use anyhow::{Context as _, Result};
use serde::Serialize;
use swarm_common::run_folder::write_atomic;
use swarm_common::summary::Status;

use super::args::SeedRange;
use super::plan::Variant;
use super::record::{Outcome, RunRecord};
use super::shard::ShardSpec;
use super::table::{self, CommonSeeds, Group};

/// What the tables are of.
pub struct Tables<'a> {
    /// The command as typed (`launch batch …`), quoted for a shell.
    pub command: &'a str,
    /// How the source is named (`base scenario scenarios/paper.toml`, …).
    pub source: &'a str,
    pub seeds: SeedRange,
    /// The variants, in the batch's order.
    pub variants: &'a [Variant],
    /// Runs at a time.
    pub workers: usize,
    pub wall_time_s: f64,
    /// Runs finished and planned, when the batch was interrupted.
    pub interrupted: Option<(usize, usize)>,
    /// For a shard: which, and how many runs the whole batch has.
    pub shard: Option<(ShardSpec, usize)>,
    /// The rows, in the batch's order: by variant, UAV count, then seed.
    pub records: &'a [RunRecord],
}

/// `batch.json`, and what `--json` prints.
#[derive(Serialize)]
struct BatchJson<'a> {
    command: &'a str,
    source: &'a str,
    seeds: String,
    /// The variants, in the batch's order.
    policies: &'a [Variant],
    jobs: usize,
    wall_time_s: f64,
    /// Runs finished and planned, when the batch was interrupted.
    interrupted: Option<(usize, usize)>,
    /// Only in a shard's: which shard, and the whole batch's number of runs.
    #[serde(skip_serializing_if = "Option::is_none")]
    shard: Option<ShardJson>,
    groups: &'a [Group],
    /// With several variants: their makespans on the seeds every variant solved.
    common_seeds: &'a [CommonSeeds],
    runs: &'a [RunRecord],
}

#[derive(Serialize)]
struct ShardJson {
    shard: ShardSpec,
    batch_runs: usize,
}

/// The tables as written, for the command to print.
pub struct Written {
    pub markdown: String,
    pub json: String,
    /// The files written, by name.
    pub files: Vec<&'static str>,
}

/// Writes the tables and the plot of `t` into `out`.
pub fn tables(out: &Path, t: &Tables) -> Result<Written> {
    let several = t.variants.len() > 1;
    let groups = table::groups(t.records, t.variants);
    let common_seeds = if several { table::common_seeds(t.records, t.variants) } else { Vec::new() };
    let seeds = format!("{} ({} seed{})", t.seeds, t.seeds.len(), if t.seeds.len() == 1 { "" } else { "s" });
    let cx = table::Context {
        command: t.command,
        source: t.source,
        variants: t.variants,
        seeds: &seeds,
        jobs: t.workers,
        wall_time_s: t.wall_time_s,
        interrupted: t.interrupted,
        shard: t.shard,
    };
    let json = BatchJson {
        command: t.command,
        source: t.source,
        seeds: t.seeds.to_string(),
        policies: t.variants,
        jobs: t.workers,
        wall_time_s: t.wall_time_s,
        interrupted: t.interrupted,
        shard: t.shard.map(|(shard, batch_runs)| ShardJson { shard, batch_runs }),
        groups: &groups,
        common_seeds: &common_seeds,
        runs: t.records,
    };
    let json = serde_json::to_string_pretty(&json)? + "\n";
    let markdown = table::results_md(&groups, &common_seeds, t.records, &cx);
    write_atomic(&out.join("batch.csv"), table::batch_csv(t.records).as_bytes())?;
    write_atomic(&out.join("results.csv"), table::results_csv(&groups).as_bytes())?;
    write_atomic(&out.join("results.md"), markdown.as_bytes())?;
    write_atomic(&out.join("batch.json"), json.as_bytes())?;
    let points: Vec<crate::plot::SuccessPoint> = groups
        .iter()
        .map(|g| crate::plot::SuccessPoint {
            variant: g.policy.to_string(),
            uavs: g.uavs,
            runs: g.runs,
            success_rate: g.rate(Outcome::Run(Status::Success)),
            success_ci95: g.success_ci95,
        })
        .collect();
    let mut files = vec!["batch.csv", "results.csv", "results.md", "batch.json"];
    if !points.is_empty() {
        crate::plot::success_vs_uavs(&points, &out.join("success_vs_uavs"))
            .context("drawing success_vs_uavs (the tables are written)")?;
        files.extend(["success_vs_uavs.png", "success_vs_uavs.svg"]);
    }
    Ok(Written { markdown, json, files })
}

/// How the command ends its output: `batch.json` with `--json`, one line with `--quiet`, else
/// the Markdown table and the files written. `what` names it in the one line (`batch`, `merge`).
pub fn print(what: &str, out: &Path, written: &Written, mode: (bool, bool), line: &str) {
    let (quiet, json) = mode;
    if json {
        print!("{}", written.json);
    } else if quiet {
        println!("{what}: {line}; results in {}", out.display());
    } else {
        print!("\n{}", written.markdown);
        let paths: Vec<String> = written.files.iter().map(|f| out.join(f).display().to_string()).collect();
        println!("\nwritten: {}", paths.join(", "));
    }
}

/// The command as typed, with `launch` for the executable and each argument quoted for a
/// shell where it needs it.
pub fn command_line(args: &[String]) -> String {
    let mut words = vec!["launch".to_owned()];
    for a in args {
        if a.is_empty() || a.contains(|c: char| c.is_whitespace() || "'\"$`\\".contains(c)) {
            words.push(format!("'{}'", a.replace('\'', "'\\''")));
        } else {
            words.push(a.clone());
        }
    }
    words.join(" ")
}
