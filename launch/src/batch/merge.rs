//! `launch batch merge DIR… --out OUT`: the folders of a batch's N shards made into one batch
//! folder, with every run's folder and the tables that the whole batch, run unsharded with the
//! same flags, writes: the same bytes but for the wall times, the parallel jobs and the
//! command's `--out`.
//!
//! Before anything is written, the set is checked: every folder is a finished shard, all are
//! of one batch ([`BatchIdentity`]) split the same way, every shard of 0..N is there once and
//! ran exactly its share of the runs, uninterrupted, and `--out` is not one of them. Then the
//! run folders are hard-linked into `--out/runs/` (copied where `--out` is on another file
//! system), and the shards are left as they were.
//!
//! What the tables say that no shard knows alone:
//! - the command: shard 0's, without `--shard` and with the merge's `--out`: the one command
//!   that runs the same batch unsharded into this folder;
//! - the wall time: from the first shard's start to the last one's end;
//! - the parallel jobs: the most runs that were going at once, the shards' `--jobs` summed over
//!   the shards running at the same time.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;

use super::manifest::{self, BatchIdentity, MergeManifest, MergedShard, ShardManifest};
use super::output;
use super::plan::{self, Job};
use super::record::{Outcome, RunRecord};
use super::shard::{self, ShardSpec};
use super::write;

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shards' folders, each the --out of one `launch batch --shard I/N` of the same batch;
    /// every I of 0..N once, in any order.
    #[arg(required = true, value_name = "DIR")]
    pub shards: Vec<PathBuf>,
    /// Output folder: runs/ (every shard's run folders, hard-linked or copied), batch.csv,
    /// results.csv, results.md, batch.json, the success plot, and merge.json (the shards).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an earlier batch in --out (its runs/ and tables are removed first).
    #[arg(long)]
    pub force: bool,
    /// Print only a one-line result.
    #[arg(long, conflicts_with = "json")]
    pub quiet: bool,
    /// Print the tables as JSON (batch.json) to stdout.
    #[arg(long)]
    pub json: bool,
}

/// One shard as given: its folder and its manifest.
struct Given {
    dir: PathBuf,
    manifest: ShardManifest,
}

impl Given {
    fn name(&self) -> String {
        format!("{} (shard {})", self.dir.display(), self.manifest.shard)
    }
}

pub fn run(args: MergeArgs) -> Result<i32> {
    let given: Vec<Given> = args
        .shards
        .iter()
        .map(|dir| Ok(Given { dir: dir.clone(), manifest: manifest::read_shard(dir)? }))
        .collect::<Result<_>>()?;
    let mut given = check_set(given)?;
    given.sort_by_key(|g| g.manifest.shard.index);
    for g in &given {
        for r in &g.manifest.runs {
            let run = g.dir.join(&r.folder);
            if !run.is_dir() {
                bail!(
                    "{} is missing: {} lists that run, and a shard's runs/ must stay beside its shard.json",
                    run.display(),
                    g.name()
                );
            }
        }
    }
    check_out_apart(&args.out, &given)?;
    let replace = output::check(&args.out, args.force)?;
    let first = &given[0].manifest;
    let batch = first.batch.clone();
    let chatty = !args.quiet && !args.json;
    if chatty {
        eprintln!(
            "merge: {} shards of a batch of {} runs ({}); results in {}",
            given.len(),
            first.batch_runs,
            first.source,
            args.out.display()
        );
    }
    output::prepare(&args.out, replace)?;
    for g in &given {
        for r in &g.manifest.runs {
            link_tree(&g.dir.join(&r.folder), &args.out.join(&r.folder))?;
        }
    }

    let mut records: Vec<RunRecord> = given.iter().flat_map(|g| g.manifest.runs.iter().cloned()).collect();
    records.sort_by_key(|r| (batch.variants.iter().position(|&v| v == r.policy), r.uavs, r.seed));
    let out_text = args.out.to_string_lossy().into_owned();
    let command = write::command_line(&unsharded(&first.command, &out_text));
    let spans: Vec<(f64, f64, usize)> =
        given.iter().map(|g| (g.manifest.started_unix_s, g.manifest.finished_unix_s, g.manifest.workers)).collect();
    let written = write::tables(
        &args.out,
        &write::Tables {
            command: &command,
            source: &first.source,
            seeds: batch.seeds,
            variants: &batch.variants,
            workers: peak_workers(&spans),
            wall_time_s: wall_time(&spans),
            interrupted: None,
            shard: None,
            records: &records,
        },
    )?;
    let merged = MergeManifest {
        format: manifest::FORMAT,
        batch: batch.clone(),
        command: std::env::args().skip(1).collect(),
        shards: given
            .iter()
            .map(|g| MergedShard {
                shard: g.manifest.shard,
                folder: g.dir.to_string_lossy().into_owned(),
                command: g.manifest.command.clone(),
                started_unix_s: g.manifest.started_unix_s,
                finished_unix_s: g.manifest.finished_unix_s,
                workers: g.manifest.workers,
                runs: g.manifest.runs.len(),
            })
            .collect(),
    };
    manifest::write(&args.out, output::MERGE_FILE, &merged)?;

    let succeeded = records.iter().filter(|r| r.succeeded()).count();
    let line = format!("{succeeded} of {} runs succeeded, from {} shards", records.len(), given.len());
    write::print("merge", &args.out, &written, (args.quiet, args.json), &line);
    Ok(if succeeded == records.len() { 0 } else { 1 })
}

/// Checks that `given` are the shards of one batch, each once, all there, each with exactly
/// its share of the runs, uninterrupted.
fn check_set(given: Vec<Given>) -> Result<Vec<Given>> {
    let Some(first) = given.first() else { bail!("no shard folder given") };
    for g in &given[1..] {
        if g.manifest.shard.count != first.manifest.shard.count {
            bail!(
                "{} and {} split a batch into different numbers of shards: merge the {} shards of one split",
                first.name(),
                g.name(),
                first.manifest.shard.count
            );
        }
        if let Some(difference) = first.manifest.batch.difference(&g.manifest.batch) {
            bail!(
                "{} is of a different batch than {}: {difference}; merge only the shards of one `launch batch` \
                 command",
                g.name(),
                first.name()
            );
        }
    }
    let count = first.manifest.shard.count;
    for (i, g) in given.iter().enumerate() {
        if let Some(twice) = given[..i].iter().find(|h| h.manifest.shard == g.manifest.shard) {
            bail!(
                "shard {} is given twice, as {} and {}: give each shard's folder once",
                g.manifest.shard,
                twice.dir.display(),
                g.dir.display()
            );
        }
    }
    let present: BTreeSet<u32> = given.iter().map(|g| g.manifest.shard.index).collect();
    let missing: Vec<String> =
        (0..count).filter(|i| !present.contains(i)).map(|index| ShardSpec { index, count }.to_string()).collect();
    if !missing.is_empty() {
        let have: Vec<String> = given.iter().map(Given::name).collect();
        bail!(
            "shard{} {} of {count} {} missing: a merge needs every one of {} (given: {})",
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", "),
            if missing.len() == 1 { "is" } else { "are" },
            shard::all_of(count),
            have.join(", ")
        );
    }
    let batch: &BatchIdentity = &first.manifest.batch;
    let jobs: Vec<Job> = plan::jobs(&batch.variants, &batch.uavs, batch.seeds);
    for g in &given {
        let m = &g.manifest;
        let share: Vec<String> = shard::select(&jobs, &batch.variants, m.shard).iter().map(Job::folder).collect();
        let finished = m.runs.iter().filter(|r| r.status != Outcome::Interrupted).count();
        if m.interrupted || finished < share.len() {
            bail!(
                "{} was interrupted: {finished} of its {} runs finished; run it again (with --force) and merge then",
                g.name(),
                share.len()
            );
        }
        let ran: BTreeSet<&str> = m.runs.iter().map(|r| r.folder.as_str()).collect();
        let share_set: BTreeSet<&str> = share.iter().map(String::as_str).collect();
        if m.batch_runs != jobs.len() || ran != share_set || m.runs.len() != share.len() {
            bail!(
                "{}: its shard.json lists runs that are not its share of the batch ({} runs of {}, where the batch \
                 gives it {} of {}): was the file edited? Run the shard again (with --force)",
                g.name(),
                m.runs.len(),
                m.batch_runs,
                share.len(),
                jobs.len()
            );
        }
    }
    Ok(given)
}

/// Refuses an `--out` that is, holds or lies inside one of the shards' folders: preparing it
/// would remove what is being merged.
fn check_out_apart(out: &Path, given: &[Given]) -> Result<()> {
    let out_real = real_path(out);
    for g in given {
        let shard_real = real_path(&g.dir);
        if out_real.starts_with(&shard_real) || shard_real.starts_with(&out_real) {
            bail!(
                "--out {} {} {}: choose a folder apart from the shards",
                out.display(),
                if out_real == shard_real {
                    "is the folder of"
                } else if out_real.starts_with(&shard_real) {
                    "lies inside"
                } else {
                    "holds"
                },
                g.name()
            );
        }
    }
    Ok(())
}

/// `path` with symbolic links and `..` resolved as far as it exists.
fn real_path(path: &Path) -> PathBuf {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut existing = absolute.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(real) = existing.canonicalize() {
            return rest.iter().rev().fold(real, |p, c| p.join(c));
        }
        match (existing.parent(), existing.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_owned());
                existing = parent;
            }
            _ => return absolute,
        }
    }
}

/// A shard's arguments as the unsharded batch's: without `--shard`, with `--out` set to `out`.
fn unsharded(args: &[String], out: &str) -> Vec<String> {
    let mut result = Vec::with_capacity(args.len());
    let mut words = args.iter();
    while let Some(a) = words.next() {
        match a.as_str() {
            "--shard" => {
                words.next();
            }
            "--out" => {
                words.next();
                result.extend(["--out".to_owned(), out.to_owned()]);
            }
            _ if a.starts_with("--shard=") => {}
            _ if a.starts_with("--out=") => result.push(format!("--out={out}")),
            _ => result.push(a.clone()),
        }
    }
    result
}

/// From the first shard's start to the last one's end [s].
fn wall_time(spans: &[(f64, f64, usize)]) -> f64 {
    let start = spans.iter().map(|s| s.0).fold(f64::INFINITY, f64::min);
    let end = spans.iter().map(|s| s.1).fold(f64::NEG_INFINITY, f64::max);
    (end - start).max(0.0)
}

/// The most runs at a time over the merged batch: the shards' workers summed over the shards
/// that ran at the same time (one that ended as another started did not overlap it).
fn peak_workers(spans: &[(f64, f64, usize)]) -> usize {
    let mut events: Vec<(f64, i64)> =
        spans.iter().flat_map(|&(start, end, workers)| [(start, workers as i64), (end, -(workers as i64))]).collect();
    events.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let (mut running, mut peak) = (0i64, 0i64);
    for (_, delta) in events {
        running += delta;
        peak = peak.max(running);
    }
    peak.max(1) as usize
}

/// Makes `to` a copy of the folder `from`: every file hard-linked, or copied where a link
/// cannot be made (another file system).
fn link_tree(from: &Path, to: &Path) -> Result<()> {
    fs::create_dir_all(to).with_context(|| format!("creating {}", to.display()))?;
    for entry in fs::read_dir(from).with_context(|| format!("listing {}", from.display()))? {
        let entry = entry.with_context(|| format!("listing {}", from.display()))?;
        let (source, target) = (entry.path(), to.join(entry.file_name()));
        if source.is_dir() {
            link_tree(&source, &target)?;
        } else if fs::hard_link(&source, &target).is_err() {
            fs::copy(&source, &target)
                .with_context(|| format!("copying {} to {}", source.display(), target.display()))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use swarm_common::params::{PolicyKind, TemporaryGoal};
    use swarm_common::summary::Status;

    use super::super::args::SeedRange;
    use super::super::manifest::SourceIdentity;
    use super::super::output::Keep;
    use super::super::plan::Variant;
    use super::*;
    use crate::run::Engine;

    fn identity(seeds: u64) -> BatchIdentity {
        BatchIdentity {
            source: SourceIdentity::Room { size: [5, 5, 2], density: 0.1 },
            seeds: SeedRange { start: 0, end: seeds },
            uavs: vec![1, 2],
            variants: vec![Variant::new(PolicyKind::Paper, TemporaryGoal::Goal)],
            engine: Engine::Inproc,
            keep: Keep::Failed,
        }
    }

    /// Shard `index` of `count` of `batch`, as it would have recorded its runs.
    fn shard(batch: &BatchIdentity, index: u32, count: u32) -> Given {
        let jobs = plan::jobs(&batch.variants, &batch.uavs, batch.seeds);
        let spec = ShardSpec { index, count };
        let runs = shard::select(&jobs, &batch.variants, spec)
            .iter()
            .map(|j| RunRecord::failed(j, Outcome::Run(Status::Success), String::new(), 1.0))
            .collect();
        Given {
            dir: PathBuf::from(format!("s{index}")),
            manifest: ShardManifest {
                format: manifest::FORMAT,
                shard: spec,
                batch: batch.clone(),
                batch_runs: jobs.len(),
                command: vec!["batch".into()],
                source: "s".into(),
                started_unix_s: 0.0,
                finished_unix_s: 1.0,
                workers: 1,
                interrupted: false,
                runs,
            },
        }
    }

    fn refused(given: Vec<Given>) -> String {
        match check_set(given) {
            Ok(_) => panic!("accepted"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn a_complete_set_in_any_order_is_accepted() {
        let b = identity(4);
        assert_eq!(check_set(vec![shard(&b, 2, 3), shard(&b, 0, 3), shard(&b, 1, 3)]).unwrap().len(), 3);
        assert_eq!(check_set(vec![shard(&b, 0, 1)]).unwrap().len(), 1);
    }

    #[test]
    fn incomplete_repeated_and_foreign_shards_are_refused_by_name() {
        let b = identity(4);
        let e = refused(vec![shard(&b, 0, 3), shard(&b, 2, 3)]);
        assert!(e.contains("shard 1/3 of 3 is missing: a merge needs every one of 0/3, 1/3, 2/3"), "{e}");
        assert!(e.contains("given: s0 (shard 0/3), s2 (shard 2/3)"), "{e}");
        let e = refused(vec![shard(&b, 1, 4)]);
        assert!(e.contains("shards 0/4, 2/4, 3/4 of 4 are missing"), "{e}");
        let e = refused(vec![shard(&b, 0, 2), shard(&b, 0, 2), shard(&b, 1, 2)]);
        assert!(e.contains("shard 0/2 is given twice, as s0 and s0"), "{e}");
        let e = refused(vec![shard(&b, 0, 2), shard(&b, 1, 3)]);
        assert!(e.contains("s0 (shard 0/2) and s1 (shard 1/3) split a batch into different numbers"), "{e}");
        let e = refused(vec![shard(&b, 0, 2), shard(&identity(5), 1, 2)]);
        assert!(
            e.contains("s1 (shard 1/2) is of a different batch than s0 (shard 0/2): --seeds: 0..4 against 0..5"),
            "{e}"
        );
    }

    #[test]
    fn interrupted_and_edited_shards_are_refused() {
        let b = identity(4);
        let mut cut = shard(&b, 1, 2);
        cut.manifest.runs.pop();
        cut.manifest.interrupted = true;
        let e = refused(vec![shard(&b, 0, 2), cut]);
        assert!(e.contains("s1 (shard 1/2) was interrupted: 3 of its 4 runs finished"), "{e}");
        let mut stopped = shard(&b, 1, 2);
        stopped.manifest.runs[0].status = Outcome::Interrupted;
        assert!(refused(vec![shard(&b, 0, 2), stopped]).contains("was interrupted: 3 of its 4"));
        let mut edited = shard(&b, 1, 2);
        edited.manifest.runs[0] = shard(&b, 0, 2).manifest.runs[0].clone();
        assert!(refused(vec![shard(&b, 0, 2), edited]).contains("not its share"));
    }

    #[test]
    fn the_command_is_the_unsharded_one_into_the_merges_folder() {
        let args: Vec<String> =
            ["batch", "--uavs", "2", "--shard", "1/3", "--out", "s1", "--seeds=0..3", "--shard=1/3", "--out=s1"]
                .map(String::from)
                .to_vec();
        assert_eq!(unsharded(&args, "all"), ["batch", "--uavs", "2", "--out", "all", "--seeds=0..3", "--out=all"]);
        assert_eq!(write::command_line(&unsharded(&args[..3], "a b")), "launch batch --uavs 2");
    }

    #[test]
    fn wall_time_and_parallel_jobs_span_the_shards() {
        // Two shards at once, then a third after both.
        let spans = [(10.0, 20.0, 2), (11.0, 19.0, 2), (20.0, 25.0, 4)];
        assert_eq!(wall_time(&spans), 15.0);
        assert_eq!(peak_workers(&spans), 4);
        assert_eq!(peak_workers(&[(0.0, 1.0, 2), (1.0, 2.0, 2)]), 2, "one after the other");
        assert_eq!(peak_workers(&[(0.0, 3.0, 2), (1.0, 2.0, 3)]), 5);
    }

    #[test]
    fn run_folders_are_linked_file_by_file() {
        let dir = tempfile::tempdir().unwrap();
        let from = dir.path().join("shard/runs/1u-seed0");
        fs::create_dir_all(from.join("logs")).unwrap();
        fs::write(from.join("summary.json"), "{}").unwrap();
        fs::write(from.join("logs/world.log"), "w").unwrap();
        let to = dir.path().join("out/runs/1u-seed0");
        link_tree(&from, &to).unwrap();
        assert_eq!(fs::read_to_string(to.join("logs/world.log")).unwrap(), "w");
        assert_eq!(fs::read_to_string(to.join("summary.json")).unwrap(), "{}");
    }

    #[test]
    fn an_out_among_the_shards_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let b = identity(4);
        let mut s = shard(&b, 0, 1);
        s.dir = dir.path().join("s0");
        fs::create_dir(&s.dir).unwrap();
        let given = [s];
        assert!(check_out_apart(&dir.path().join("out"), &given).is_ok());
        let e = check_out_apart(&dir.path().join("s0/../s0"), &given).unwrap_err().to_string();
        assert!(e.contains("is the folder of") && e.contains("(shard 0/1)"), "{e}");
        assert!(check_out_apart(&dir.path().join("s0/merged"), &given)
            .unwrap_err()
            .to_string()
            .contains("lies inside"));
        assert!(check_out_apart(dir.path(), &given).unwrap_err().to_string().contains("holds"));
    }
}
