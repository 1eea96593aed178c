//! `launch batch`: many runs of random scenarios (every variant × every UAV count × every
//! seed), several at a time, each its own `launch run`, then the tables of how they went and a
//! plot of the success rate against the UAV count.
//!
//! A variant is a coordination policy (`--policy paper,pibt`) and, for the paper's rules, a
//! reading of its temporary goal (`--temporary-goal goal,position`): `paper`,
//! `paper-position`, `pibt` (see `plan`). Every variant runs the same seeds.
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
//! Exit code: 0 when every run succeeded, 1 when the tables are written but some run did not
//! succeed (or the batch was interrupted), 2 on an error.
//!
//! # Layout
//! - `args`: the flags' parsers.
//! - `plan`: the variants and the jobs, and the runs' names.
//! - `generate`: the scenario text of each run (from a base file or a generated room).
//! - `runner`: the pool of `launch run` processes.
//! - `record`: one run's row, from its summary and trajectory.
//! - `table`: the per-variant-and-count rows, the common-seed makespans, the CSV and Markdown
//!   forms.
//! - `output`: the output folder and atomic writes.
//! - `progress`: the bar or the plain lines on stderr.

mod args;
pub(crate) use args::policy_name;
mod generate;
mod output;
mod plan;
mod progress;
mod record;
mod runner;
mod table;

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use serde::Serialize;
use swarm_common::params::{PolicyKind, TemporaryGoal};
use swarm_common::run_folder::write_atomic;

use crate::run::Engine;
use args::SeedRange;
use generate::{scenario_text, Source};
use output::Keep;
use plan::Job;
use record::{Outcome, RunRecord};
use runner::Runner;
use table::{CommonSeeds, Group};

#[derive(Debug, Args)]
pub struct BatchArgs {
    /// Base scenario file: its room, obstacles and parameters are kept; each run replaces only
    /// `seed` and the UAVs (`[random] uavs`). E.g. scenarios/paper.toml, the paper setting.
    #[arg(long, conflicts_with_all = ["room", "density"])]
    pub base: Option<PathBuf>,
    /// Seeds: `A..B` (B excluded, e.g. 0..100), `A..=B`, or one seed.
    #[arg(long, value_parser = args::parse_seeds)]
    pub seeds: SeedRange,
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
    /// Runs at a time [default: the number of cores].
    #[arg(long, value_parser = parse_jobs)]
    pub jobs: Option<usize>,
    /// What runs each scenario (`launch run --engine`): `bus` starts a world and one agent
    /// process per UAV; `inproc` runs all in one process, with the same results, much faster,
    /// and writes no run.mcap (`launch run <run>/scenario.toml` replays a run with one).
    #[arg(long, value_enum, default_value_t = Engine::Bus)]
    pub engine: Engine,
    /// Output folder: runs/, batch.csv, results.csv, results.md, the success plot.
    #[arg(long)]
    pub out: PathBuf,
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

fn parse_jobs(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(0) => Err("0 jobs: at least 1 run must go at a time".into()),
        Ok(n) => Ok(n),
        Err(_) => Err(format!("`{text}` is not a number of jobs (a whole number ≥ 1)")),
    }
}

/// `batch.json`, and what `--json` prints.
#[derive(Serialize)]
struct BatchJson<'a> {
    command: &'a str,
    source: &'a str,
    seeds: String,
    /// The variants, in the batch's order.
    policies: &'a [plan::Variant],
    jobs: usize,
    wall_time_s: f64,
    /// Runs finished and planned, when the batch was interrupted.
    interrupted: Option<(usize, usize)>,
    groups: &'a [Group],
    /// With several variants: their makespans on the seeds every variant solved.
    common_seeds: &'a [CommonSeeds],
    runs: &'a [RunRecord],
}

pub fn run(args: BatchArgs) -> Result<i32> {
    let started = Instant::now();
    let command = command_line();
    let (source, flags) = match &args.base {
        Some(path) => (Source::base(path)?, format!("--base {}", path.display())),
        None => {
            let size = args.room.unwrap_or([12, 12, 12]);
            let density = args.density.unwrap_or(0.1);
            let flags = format!("--room {},{},{} --density {density}", size[0], size[1], size[2]);
            (Source::Room { size, density }, flags)
        }
    };
    let (default_kind, default_reading) = source.default_policy();
    let variants = plan::variants(&args.policy, &args.temporary_goal, default_kind, default_reading)?;
    let several = variants.len() > 1;
    let mut counts = args.uavs.clone();
    counts.sort_unstable();
    if let Some(w) = counts.windows(2).find(|w| w[0] == w[1]) {
        bail!("--uavs lists {} twice: give each UAV count once", w[0]);
    }
    let jobs: Vec<Job> = plan::jobs(&variants, &counts, args.seeds);
    // Every scenario is drawn and validated before anything is written.
    for job in &jobs {
        scenario_text(&source, job).with_context(|| {
            let policy = if several { format!(" (policy {})", job.variant) } else { String::new() };
            format!("{flags} --uavs {}{policy}", job.uavs)
        })?;
    }
    let replace = output::check(&args.out, args.force)?;
    let workers = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let exe = std::env::current_exe().context("locating the launch executable")?;
    output::prepare(&args.out, replace)?;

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
        eprintln!(
            "batch: {} runs ({policies}{} UAV count{} × {} seeds, {}), {workers} at a time, lockstep, {} engine; results \
             in {}",
            jobs.len(),
            counts.len(),
            if counts.len() == 1 { "" } else { "s" },
            args.seeds.len(),
            source.describe(),
            args.engine.flag(),
            args.out.display()
        );
    }
    let mut progress = progress::Progress::new(chatty, &jobs);
    let runner = Runner {
        exe,
        out: &args.out,
        source: &source,
        keep: args.keep,
        engine: args.engine,
        interrupted: &interrupted,
    };
    let mut records = runner.run_all(&jobs, workers, &mut progress);
    // By variant (in the batch's order), UAV count, then seed.
    records.sort_by_key(|r| (variants.iter().position(|&v| v == r.policy), r.uavs, r.seed));
    progress.finish();
    let wall_time_s = started.elapsed().as_secs_f64();

    let counted = records.iter().filter(|r| r.status != Outcome::Interrupted).count();
    let was_interrupted = interrupted.load(Ordering::SeqCst) || counted < jobs.len();
    let groups = table::groups(&records, &variants);
    let common_seeds = if several { table::common_seeds(&records, &variants) } else { Vec::new() };
    let description = source.describe();
    let seeds = format!("{} ({} seed{})", args.seeds, args.seeds.len(), if args.seeds.len() == 1 { "" } else { "s" });
    let cx = table::Context {
        command: &command,
        source: &description,
        variants: &variants,
        seeds: &seeds,
        jobs: workers,
        wall_time_s,
        interrupted: was_interrupted.then_some((counted, jobs.len())),
    };
    let json = BatchJson {
        command: &command,
        source: &description,
        seeds: args.seeds.to_string(),
        policies: &variants,
        jobs: workers,
        wall_time_s,
        interrupted: cx.interrupted,
        groups: &groups,
        common_seeds: &common_seeds,
        runs: &records,
    };
    let json_text = serde_json::to_string_pretty(&json)? + "\n";
    let markdown = table::results_md(&groups, &common_seeds, &records, &cx);
    write_atomic(&args.out.join("batch.csv"), table::batch_csv(&records).as_bytes())?;
    write_atomic(&args.out.join("results.csv"), table::results_csv(&groups).as_bytes())?;
    write_atomic(&args.out.join("results.md"), markdown.as_bytes())?;
    write_atomic(&args.out.join("batch.json"), json_text.as_bytes())?;
    let points: Vec<crate::plot::SuccessPoint> = groups
        .iter()
        .map(|g| crate::plot::SuccessPoint {
            variant: g.policy.to_string(),
            uavs: g.uavs,
            runs: g.runs,
            success_rate: g.rate(Outcome::Run(swarm_common::summary::Status::Success)),
            success_ci95: g.success_ci95,
        })
        .collect();
    let mut written: Vec<&str> = vec!["batch.csv", "results.csv", "results.md", "batch.json"];
    if !points.is_empty() {
        crate::plot::success_vs_uavs(&points, &args.out.join("success_vs_uavs"))
            .context("drawing success_vs_uavs (the tables are written)")?;
        written.extend(["success_vs_uavs.png", "success_vs_uavs.svg"]);
    }

    let succeeded = records.iter().filter(|r| r.succeeded()).count();
    if args.json {
        print!("{json_text}");
    } else if args.quiet {
        println!(
            "batch: {succeeded} of {counted} runs succeeded{}; results in {}",
            if was_interrupted { " (interrupted)" } else { "" },
            args.out.display()
        );
    } else {
        print!("\n{markdown}");
        let paths: Vec<String> = written.iter().map(|f| args.out.join(f).display().to_string()).collect();
        println!("\nwritten: {}", paths.join(", "));
    }
    Ok(if succeeded == jobs.len() { 0 } else { 1 })
}

/// The command as typed, with `launch` for the executable's path, quoting what needs it.
fn command_line() -> String {
    let mut words = vec!["launch".to_owned()];
    for a in std::env::args().skip(1) {
        if a.is_empty() || a.contains(|c: char| c.is_whitespace() || "'\"$`\\".contains(c)) {
            words.push(format!("'{}'", a.replace('\'', "'\\''")));
        } else {
            words.push(a);
        }
    }
    words.join(" ")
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
    }

    #[test]
    fn unknown_words_are_refused_naming_the_flag_and_the_words_it_takes() {
        let e = parse(&["--policy", "paper,greedy"]).unwrap_err();
        assert!(e.contains("--policy") && e.contains("greedy") && e.contains("`paper`") && e.contains("`pibt`"), "{e}");
        let e = parse(&["--temporary-goal", "sideways"]).unwrap_err();
        assert!(e.contains("--temporary-goal") && e.contains("`goal`") && e.contains("`position`"), "{e}");
    }
}
