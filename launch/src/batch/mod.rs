//! `launch batch`: many runs of random scenarios (every variant × every UAV count × every
//! seed), several at a time, each its own `launch run`, then the tables of how they went and a
//! plot of the success rate against the UAV count.
//!
//! A variant is a coordination policy (`--policy paper,pibt`), for the paper's rules a reading
//! of its temporary goal (`--temporary-goal goal,position`), and a motion (`--motion
//! stop,continuous`): `paper`, `paper-position`, `pibt`, `pibt-continuous`, … (see `plan`).
//! Every variant runs the same seeds.
//!
//! What `--out` holds afterwards:
//! - `runs/<N>u-seed<S>/` (a batch of one variant) or `runs/<variant>-<N>u-seed<S>/` (several):
//!   each run's folder (`scenario.toml`, `summary.json`, `launch.log`, …).
//!   A run that did not succeed keeps everything (`trajectory.csv`, `run.mcap`, `logs/`) so it
//!   can be replayed (`launch run runs/…/scenario.toml`) and drawn (`launch plot runs/…`); a
//!   successful one drops the bulky `trajectory.csv` and `run.mcap` unless `--keep all` (a
//!   lockstep replay rewrites the trajectory bit for bit).
//! - `batch.csv`: one row per run; `results.csv` and `results.md`: one row per variant and UAV
//!   count (`results.md` ends, with several variants, with their makespans on the seeds every
//!   variant solved); `batch.json`: all three, as `--json` prints them;
//!   `success_vs_uavs.{png,svg}`: one curve per variant.
//!
//! Every input is checked, and every scenario drawn and validated, before anything is written;
//! an `--out` holding an earlier batch is refused unless `--force`.
//!
//! A batch can be split over several processes or machines: `--shard I/N` runs one share of
//! the runs (`shard`) and leaves `shard.json` beside them (`manifest`); `launch batch merge`
//! checks that N folders are the N shards of one batch and writes the tables the whole batch
//! would have written, with every run's folder (`merge`).
//!
//! Exit code: 0 when every run succeeded, 1 when the tables are written but some run did not
//! succeed (or the batch was interrupted), 2 on an error. A shard exits 0 once its share has
//! run, whatever the runs' statuses, so that a scheduler goes on to the merge, whose exit code
//! is the batch's.
//!
//! # Layout
//! - `args`: the flags' parsers.
//! - `plan`: the variants and the jobs, and the runs' names.
//! - `shard`: `--shard I/N` and which runs each shard runs.
//! - `generate`: the scenario text of each run (from a base file or a generated room).
//! - `runner`: the pool of `launch run` processes.
//! - `record`: one run's row, from its summary and trajectory.
//! - `table`: the per-variant-and-count rows, the common-seed makespans, the CSV and Markdown
//!   forms.
//! - `write`: the tables and the plot written into `--out`, and what is printed.
//! - `manifest`: `shard.json` and `merge.json`, and what makes two shards of the same batch.
//! - `merge`: `launch batch merge`.
//! - `output`: the output folder and atomic writes.
//! - `progress`: the bar or the plain lines on stderr.

mod args;
mod generate;
mod manifest;
mod merge;
mod output;
mod plan;
mod progress;
mod record;
mod runner;
mod shard;
mod table;
mod write;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use swarm_common::params::{MotionKind, PolicyKind, TemporaryGoal};

use crate::run::Engine;
use args::SeedRange;
use generate::{scenario_text, Source};
use manifest::{BatchIdentity, ShardManifest, SourceIdentity};
use output::Keep;
use plan::Job;
use record::Outcome;
use runner::Runner;
use shard::ShardSpec;

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct BatchArgs {
    #[command(subcommand)]
    pub command: Option<BatchCommand>,
    /// Base scenario file: its room, obstacles and parameters are kept; each run replaces only
    /// `seed` and the UAVs (`[random] uavs`). E.g. scenarios/paper.toml, the paper setting.
    #[arg(long, conflicts_with_all = ["room", "density"])]
    pub base: Option<PathBuf>,
    /// Seeds: `A..B` (B excluded, e.g. 0..100), `A..=B`, or one seed.
    #[arg(long, required = true, value_parser = args::parse_seeds)]
    pub seeds: Option<SeedRange>,
    /// UAV counts, comma-separated (e.g. 5,8,10): every count is run with every seed.
    #[arg(long, required = true, value_delimiter = ',', value_parser = args::parse_uav_count)]
    pub uavs: Vec<u32>,
    /// Without --base: the generated room, cells of 1 m along x,y,z [default: 12,12,12].
    #[arg(long, value_parser = args::parse_room)]
    pub room: Option<[u32; 3]>,
    /// Without --base: the fraction of the room's cells drawn as obstacles, in [0, 1)
    /// [default: 0.1].
    #[arg(long, value_parser = args::parse_density)]
    pub density: Option<f64>,
    /// Coordination policies, `[policy] kind`, comma-separated (e.g. paper,pibt): each runs
    /// every UAV count on the same seeds [default: the base file's, or paper].
    #[arg(long, value_delimiter = ',', value_parser = args::parse_policy)]
    pub policy: Vec<PolicyKind>,
    /// The paper policy's readings of its temporary goal, `[policy] temporary_goal`,
    /// comma-separated (goal: goal + e1; position: the UAV's own cell + e1): each is a variant
    /// of the paper policy; other policies run once [default: the base file's, or goal].
    #[arg(long, value_delimiter = ',', value_parser = args::parse_temporary_goal)]
    pub temporary_goal: Vec<TemporaryGoal>,
    /// How the UAVs fly between cells, `[motion] kind`, comma-separated (stop: settle in every
    /// cell; continuous: fly through them): every policy variant runs once per motion, on the same
    /// seeds [default: the base file's, or stop].
    #[arg(long, value_delimiter = ',', value_parser = crate::motion::parser())]
    pub motion: Vec<MotionKind>,
    /// Runs at a time [default: the number of cores].
    #[arg(long, value_parser = parse_jobs)]
    pub jobs: Option<usize>,
    /// What runs each scenario (`launch run --engine`): `bus` starts a world and one agent
    /// process per UAV; `inproc` runs all in one process, with the same results, much faster,
    /// and writes no run.mcap (`launch run <run>/scenario.toml` replays a run with one).
    #[arg(long, value_enum, default_value_t = Engine::Bus)]
    pub engine: Engine,
    /// Run only shard I of N of the batch, counted from 0 (0/N … N-1/N), e.g. one task of a
    /// cluster job: SLURM `--array=0-(N-1)` with `--shard $SLURM_ARRAY_TASK_ID/N`, or a
    /// Kubernetes Indexed Job with `--shard $(JOB_COMPLETION_INDEX)/N`. --out then holds this
    /// shard's runs, tables of them alone and shard.json; `launch batch merge` makes the
    /// batch's tables from the N shards' folders (docs/cluster.md). A shard exits 0 once its
    /// share has run, whatever the runs' statuses (the merge's exit code tells), 1 when
    /// interrupted, 2 on an error.
    #[arg(long, value_name = "I/N", value_parser = shard::parse_shard)]
    pub shard: Option<ShardSpec>,
    /// Output folder: runs/, batch.csv, results.csv, results.md, the success plot.
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
    /// Which run folders keep their bulky trajectory.csv and run.mcap.
    #[arg(long, value_enum, default_value_t = Keep::Failed)]
    pub keep: Keep,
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

#[derive(Debug, Subcommand)]
pub enum BatchCommand {
    /// Combine the folders of a batch's shards (`launch batch --shard I/N`, every I of 0..N once)
    /// into one --out with every run and the tables the whole batch, run unsharded, writes.
    Merge(merge::MergeArgs),
}

fn parse_jobs(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(0) => Err("0 jobs: at least 1 run must go at a time".into()),
        Ok(n) => Ok(n),
        Err(_) => Err(format!("`{text}` is not a number of jobs (a whole number ≥ 1)")),
    }
}

pub fn run(args: BatchArgs) -> Result<i32> {
    if let Some(BatchCommand::Merge(merge)) = args.command {
        return merge::run(merge);
    }
    let started = Instant::now();
    let started_unix_s = manifest::unix_now();
    let (Some(seeds), Some(out)) = (args.seeds, args.out.clone()) else {
        bail!("--seeds and --out are required: `launch batch --help` lists the flags");
    };
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let command = write::command_line(&argv);
    let (source, flags) = match &args.base {
        Some(path) => (Source::base(path)?, format!("--base {}", path.display())),
        None => {
            let size = args.room.unwrap_or([12, 12, 12]);
            let density = args.density.unwrap_or(0.1);
            let flags = format!("--room {},{},{} --density {density}", size[0], size[1], size[2]);
            (Source::Room { size, density }, flags)
        }
    };
    let variants = plan::variants(&args.policy, &args.temporary_goal, &args.motion, source.defaults())?;
    let several = variants.len() > 1;
    let mut counts = args.uavs.clone();
    counts.sort_unstable();
    if let Some(w) = counts.windows(2).find(|w| w[0] == w[1]) {
        bail!("--uavs lists {} twice: give each UAV count once", w[0]);
    }
    let all_jobs: Vec<Job> = plan::jobs(&variants, &counts, seeds);
    // Every scenario is drawn and validated before anything is written, a shard's too: every
    // shard of a bad batch refuses it.
    for job in &all_jobs {
        scenario_text(&source, job).with_context(|| {
            let policy = if several { format!(" (policy {})", job.variant) } else { String::new() };
            format!("{flags} --uavs {}{policy}", job.uavs)
        })?;
    }
    let jobs = match args.shard {
        Some(shard) if shard.count as usize > all_jobs.len() => bail!(
            "--shard {shard}: this batch has {} run{}, so some of {} shards would run none: split it into at most {} \
             shards",
            all_jobs.len(),
            if all_jobs.len() == 1 { "" } else { "s" },
            shard.count,
            all_jobs.len()
        ),
        Some(shard) => shard::select(&all_jobs, &variants, shard),
        None => all_jobs.clone(),
    };
    let identity = BatchIdentity {
        source: match &source {
            Source::Base { path, table, .. } => SourceIdentity::Base {
                path: path.display().to_string(),
                scenario: toml::to_string(table).context("writing the base scenario as TOML")?,
            },
            Source::Room { size, density } => SourceIdentity::Room { size: *size, density: *density },
        },
        seeds,
        uavs: counts.clone(),
        variants: variants.clone(),
        engine: args.engine,
        keep: args.keep,
    };
    let replace = output::check(&out, args.force)?;
    let workers = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let exe = std::env::current_exe().context("locating the launch executable")?;
    output::prepare(&out, replace)?;

    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst)).context("installing the Ctrl-C handler")?;
    }
    let chatty = !args.quiet && !args.json;
    if chatty {
        let policies = if several {
            format!("{} variants ({}) × ", variants.len(), plan::names(&variants))
        } else {
            format!("policy {}, ", variants[0])
        };
        let runs = match args.shard {
            Some(shard) => format!("shard {shard}, {} of the batch's {} runs", jobs.len(), all_jobs.len()),
            None => format!("{} runs", jobs.len()),
        };
        eprintln!(
            "batch: {runs} ({policies}{} UAV count{} × {} seeds, {}), {workers} at a time, lockstep, {} engine; results \
             in {}",
            counts.len(),
            if counts.len() == 1 { "" } else { "s" },
            seeds.len(),
            source.describe(),
            args.engine.flag(),
            out.display()
        );
    }
    let mut progress = progress::Progress::new(chatty, &jobs);
    let runner =
        Runner { exe, out: &out, source: &source, keep: args.keep, engine: args.engine, interrupted: &interrupted };
    let mut records = runner.run_all(&jobs, workers, &mut progress);
    // By variant (in the batch's order), UAV count, then seed.
    records.sort_by_key(|r| (variants.iter().position(|&v| v == r.policy), r.uavs, r.seed));
    progress.finish();
    let wall_time_s = started.elapsed().as_secs_f64();

    let counted = records.iter().filter(|r| r.status != Outcome::Interrupted).count();
    let was_interrupted = interrupted.load(Ordering::SeqCst) || counted < jobs.len();
    let description = source.describe();
    let written = write::tables(
        &out,
        &write::Tables {
            command: &command,
            source: &description,
            seeds,
            variants: &variants,
            workers,
            wall_time_s,
            interrupted: was_interrupted.then_some((counted, jobs.len())),
            shard: args.shard.map(|s| (s, all_jobs.len())),
            records: &records,
        },
    )?;
    if let Some(shard) = args.shard {
        // Written last: a folder with shard.json is a shard that finished writing.
        let manifest = ShardManifest {
            format: manifest::FORMAT,
            shard,
            batch: identity,
            batch_runs: all_jobs.len(),
            command: argv,
            source: description,
            started_unix_s,
            finished_unix_s: manifest::unix_now(),
            workers,
            interrupted: was_interrupted,
            runs: records.clone(),
        };
        manifest::write(&out, output::SHARD_FILE, &manifest)?;
    }

    let succeeded = records.iter().filter(|r| r.succeeded()).count();
    let line =
        format!("{succeeded} of {counted} runs succeeded{}", if was_interrupted { " (interrupted)" } else { "" });
    write::print("batch", &out, &written, (args.quiet, args.json), &line);
    // A shard's exit code says whether it is ready to merge, so that a cluster's scheduler
    // starts the merge (SLURM `afterok`) and retries no shard whose runs merely failed; the
    // merge's exit code then says whether every run of the batch succeeded.
    Ok(match args.shard {
        Some(_) => i32::from(was_interrupted),
        None => i32::from(succeeded != jobs.len()),
    })
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        batch: BatchArgs,
    }

    fn parse(flags: &[&str]) -> Result<BatchArgs, String> {
        let args = ["launch", "--uavs", "2", "--seeds", "0..2", "--out", "o"].iter().chain(flags);
        Cli::try_parse_from(args).map(|c| c.batch).map_err(|e| e.to_string())
    }

    #[test]
    fn policies_and_temporary_goals_are_comma_separated_lists() {
        let a = parse(&["--policy", "paper,pibt", "--temporary-goal", "goal,position"]).unwrap();
        assert_eq!(a.policy, [PolicyKind::Paper, PolicyKind::Pibt]);
        assert_eq!(a.temporary_goal, [TemporaryGoal::Goal, TemporaryGoal::Position]);
        let a = parse(&["--policy", "pibt"]).unwrap();
        assert_eq!((a.policy, a.temporary_goal), (vec![PolicyKind::Pibt], vec![]));
        let a = parse(&[]).unwrap();
        assert!(a.policy.is_empty() && a.temporary_goal.is_empty(), "not given: the base file's");
        assert!(a.motion.is_empty(), "not given: the base file's");
        let a = parse(&["--motion", "stop,continuous", "--policy", "pibt"]).unwrap();
        assert_eq!(a.motion, [MotionKind::Stop, MotionKind::Continuous]);
        assert_eq!(parse(&["--motion", "continuous"]).unwrap().motion, [MotionKind::Continuous]);
    }

    #[test]
    fn a_shard_is_a_flag_and_a_merge_a_subcommand() {
        let a = parse(&["--shard", "1/3"]).unwrap();
        assert_eq!(a.shard, Some(ShardSpec { index: 1, count: 3 }));
        assert_eq!(parse(&[]).unwrap().shard, None);
        let e = parse(&["--shard", "3/3"]).unwrap_err();
        assert!(e.contains("--shard <I/N>") && e.contains("out of range"), "{e}");
        let m = Cli::try_parse_from(["launch", "merge", "a", "b", "--out", "o"]).unwrap().batch;
        match m.command {
            Some(BatchCommand::Merge(m)) => assert_eq!(m.shards, [PathBuf::from("a"), PathBuf::from("b")]),
            None => panic!("no merge"),
        }
        assert!(Cli::try_parse_from(["launch", "merge", "--out", "o"]).is_err(), "at least one folder");
        assert!(Cli::try_parse_from(["launch", "merge", "a"]).is_err(), "--out is required");
        let e = Cli::try_parse_from(["launch", "--seeds", "0..2", "merge", "a", "--out", "o"]).err().unwrap();
        assert!(e.to_string().contains("--seeds"), "a batch's flags and a merge do not mix: {e}");
    }

    #[test]
    fn unknown_words_are_refused_naming_the_flag_and_the_words_it_takes() {
        let e = parse(&["--policy", "paper,greedy"]).unwrap_err();
        assert!(e.contains("--policy") && e.contains("greedy") && e.contains("`paper`") && e.contains("`pibt`"), "{e}");
        let e = parse(&["--temporary-goal", "sideways"]).unwrap_err();
        assert!(e.contains("--temporary-goal") && e.contains("`goal`") && e.contains("`position`"), "{e}");
        let e = parse(&["--motion", "stop,smooth"]).unwrap_err();
        assert!(
            e.contains("invalid value 'smooth' for '--motion <MOTION>'")
                && e.contains("[possible values: stop, continuous]"),
            "{e}"
        );
    }
}
