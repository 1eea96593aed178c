//! `launch bench`: the performance figures in one command. For each fleet size it
//! runs the project's lockstep tick on the real processes, then a bare zenoh loop of the
//! same shape in the same invocation (so both see the same machine in the same state),
//! then the paper scenario through `launch run`; it prints a Markdown table and writes it,
//! with every number as JSON, to `<out>/bench.md` and `<out>/bench.json`.
//!
//! # Layout
//! - `project`: the real world and agent processes on a generated scenario.
//! - `bare`: the bare publish-and-reply loop, its world played by this process.
//! - `echo`: `launch bench-echo`, the bare loop's stand-in for an agent.
//! - `wire`: the keys, frames and QoS both sides of the bare loop share.
//! - `memory`: peak resident memory and CPU time of the child processes.
//! - `report`: the table, the JSON and the verdicts on the targets.

mod bare;
mod echo;
mod memory;
mod project;
mod report;
mod wire;

use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{bail, ensure, Context, Result};
use clap::Args;
use swarm_common::summary::Summary;
use swarm_common::{bus, run_folder};

pub use echo::{echo, EchoArgs};

use crate::children::{log_tail, Proc};

/// The largest fleet measured: one world and 128 agent processes start within a second on
/// two cores, hold about 160 file descriptors in the world (a socket per agent) and 16 in
/// each agent, and fit the generated 16 × 16 × 4 room with room to move.
pub const MAX_AGENTS: u32 = 128;

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Fleet sizes to measure, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1,5,16",
          value_parser = clap::value_parser!(u32).range(1..=MAX_AGENTS as i64))]
    pub agents: Vec<u32>,
    /// Ticks per measurement; a project run ends sooner when every UAV has arrived, and
    /// its bare loop then runs as many ticks as it did.
    #[arg(long, default_value_t = 3000, value_parser = clap::value_parser!(u64).range(10..=1_000_000))]
    pub ticks: u64,
    /// Output folder: bench.md, bench.json, and each run's files and logs.
    #[arg(long, default_value = "out/bench")]
    pub out: PathBuf,
    /// The paper scenario, run once with `launch run`.
    #[arg(long, default_value = "scenarios/paper.toml")]
    pub paper: PathBuf,
}

/// Runs every measurement; the exit code is 0 whether or not the targets are met (they are
/// reported), and an error means a measurement could not be made.
pub fn run(args: BenchArgs) -> Result<i32> {
    swarm_common::bus::init_tracing();
    ensure!(
        args.paper.is_file(),
        "paper scenario {} not found: run from the workspace root or pass --paper <scenario.toml>",
        args.paper.display()
    );
    run_folder::prepare_dir(&args.out)?;
    let exe = std::env::current_exe().context("locating the launch executable")?;
    let mut fleets = Vec::with_capacity(args.agents.len());
    for &n in &args.agents {
        let n = n as usize;
        let fleet = fleet_name(n);
        eprintln!("bench: {fleet}, project: up to {} ticks on the real processes", args.ticks);
        let project = project::run(&exe, n, args.ticks, &args.out.join(format!("project-{n}")))?;
        let s = &project.summary;
        eprintln!(
            "bench: {fleet}, project: {} after {} ticks, tick p50 {:.0} µs / p99 {:.0} µs, startup {:.2} s",
            s.status, s.ticks, s.tick_rtt_us.p50, s.tick_rtt_us.p99, s.startup_s
        );
        let ticks = s.ticks.max(1);
        eprintln!("bench: {fleet}, bare loop: {ticks} ticks");
        let bare = bare::run(&exe, n, ticks, &args.out.join(format!("bare-{n}")))?;
        eprintln!(
            "bench: {fleet}, bare loop: tick p50 {:.0} µs / p99 {:.0} µs, {} resends, startup {:.2} s",
            bare.tick_rtt_us.p50, bare.tick_rtt_us.p99, bare.resends, bare.startup_s
        );
        fleets.push(report::Fleet { agents: n, project, bare });
    }
    eprintln!("bench: paper scenario {} with `launch run`", args.paper.display());
    let paper = run_paper(&exe, &args.paper, &args.out)?;
    let report = report::Report {
        ticks_requested: args.ticks,
        observation_bytes: wire::observation_len(),
        command_bytes: wire::command_len(),
        fleets,
        paper,
        zenoh_runtime: zenoh_runtime_in_words(),
    };
    let markdown = report.markdown();
    print!("{markdown}");
    let md_path = args.out.join("bench.md");
    std::fs::write(&md_path, &markdown).with_context(|| format!("writing {}", md_path.display()))?;
    let json_path = args.out.join("bench.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&report.json())? + "\n")
        .with_context(|| format!("writing {}", json_path.display()))?;
    eprintln!("bench: wrote {} and {}", md_path.display(), json_path.display());
    Ok(0)
}

/// `launch run <paper> --quiet --out <out>/paper` as a child, exactly as a user runs it.
fn run_paper(exe: &Path, scenario: &Path, out: &Path) -> Result<Summary> {
    let dir = out.join("paper");
    let args: Vec<String> =
        vec!["run".into(), scenario.display().to_string(), "--quiet".into(), "--out".into(), dir.display().to_string()];
    let _ = std::fs::remove_file(dir.join(run_folder::SUMMARY_FILE));
    let log = out.join("paper.log");
    let mut child = Proc::spawn("paper run", exe, &args, &log, false)?;
    let status = match child.wait_timeout(Duration::from_secs(120))? {
        Some(status) => status,
        None => bail!("the paper run did not finish within 120 s; its log ends:\n{}", log_tail(&log)),
    };
    match run_folder::read_summary(&dir).ok() {
        Some(summary) if status.code() != Some(2) => Ok(summary),
        _ => bail!("the paper run failed ({status}) without a summary; its log ends:\n{}", log_tail(&log)),
    }
}

/// The zenoh runtime threads the bench's processes ran with. Zenoh reads them from the
/// environment, which the children inherit; without it, agents and echo processes put
/// zenoh on one thread (`bus::use_single_thread_zenoh_runtime`) and the worlds keep zenoh's
/// defaults.
fn zenoh_runtime_in_words() -> String {
    match std::env::var(bus::ZENOH_RUNTIME_ENV) {
        Ok(ron) => format!("`{}={ron}` in every process", bus::ZENOH_RUNTIME_ENV),
        Err(_) => format!(
            "agent and echo processes `{}`, the world and the bare loop's world zenoh's defaults",
            bus::SINGLE_THREAD_ZENOH_RUNTIME
        ),
    }
}

/// "1 agent", "5 agents": how messages name a fleet.
fn fleet_name(n: usize) -> String {
    format!("{n} agent{}", if n == 1 { "" } else { "s" })
}

fn unix_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}
