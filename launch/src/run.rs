//! `launch run`: one world and one agent process per UAV on loopback, progress while it
//! runs, a readable summary at the end.

use std::io::{BufRead, BufReader, IsTerminal};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use swarm_common::protocol::keys::RunId;
use swarm_common::scenario::Scenario;
use swarm_common::summary::{Status, Summary};

use swarm_world::record::LiveAddr;

use crate::children::{free_loopback_endpoint, log_tail, Proc};
use crate::report;

#[derive(Debug, Args)]
pub struct RunArgs {
    /// Scenario file (TOML, SPEC §5), e.g. scenarios/paper.toml.
    pub scenario: PathBuf,
    /// Output folder: summary.json, trajectory.csv, run.mcap and logs/.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Tick on the wall clock instead of in lockstep.
    #[arg(long)]
    pub realtime: bool,
    /// Real-time speed factor.
    #[arg(long, default_value_t = 1.0, requires = "realtime")]
    pub speed: f64,
    /// Zenoh endpoint for the world to listen on [default: a free port on 127.0.0.1].
    #[arg(long)]
    pub endpoint: Option<String>,
    /// Zenoh JSON5 configuration file passed to the world and the agents.
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// Secure mode: fresh credentials in <out>/secure/; the world accepts only their logins and
    /// lets each agent use only its own UAV's keys.
    #[arg(long)]
    pub secure: bool,
    /// Run id [default: unique per run].
    #[arg(long, value_parser = RunId::new)]
    pub run_id: Option<RunId>,
    /// Lockstep: seconds one tick waits for every command before the run is aborted.
    #[arg(long, default_value_t = 2.0)]
    pub tick_timeout: f64,
    /// Print only the final status line.
    #[arg(long, conflicts_with = "json")]
    pub quiet: bool,
    /// Print summary.json to stdout instead of the readable summary.
    #[arg(long)]
    pub json: bool,
    /// Also serve the run live to Foxglove (its WebSocket protocol) on HOST:PORT; best with
    /// --realtime. Put it after the scenario: `launch run scenarios/paper.toml --live`.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = "127.0.0.1:8765",
          value_parser = LiveAddr::parse)]
    pub live: Option<LiveAddr>,
    /// Do not write <out>/run.mcap (the Foxglove recording).
    #[arg(long)]
    pub no_record: bool,
}

/// Runs the scenario; the exit code is 0 only when the run's status is success.
pub fn run(args: RunArgs) -> Result<i32> {
    let launched_at = SystemTime::now().duration_since(UNIX_EPOCH)?.as_secs_f64();
    let started = Instant::now();
    // Every invalid value is refused here, before any process starts.
    let scenario = Scenario::load(&args.scenario)?;
    let n = scenario.uav_count();
    swarm_world::output::prepare_dir(&args.out)?;
    let logs = args.out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let endpoint = match &args.endpoint {
        Some(e) => e.clone(),
        None if args.zenoh_config.is_some() => String::new(),
        None => free_loopback_endpoint()?,
    };
    let run_id = match &args.run_id {
        Some(r) => r.clone(),
        None => {
            RunId::new(&format!("run-{}-{}", std::process::id(), (launched_at * 1e3) as u64)).expect("valid run id")
        }
    };
    let secure_dir = args.secure.then(|| args.out.join("secure"));
    if let Some(dir) = &secure_dir {
        swarm_common::secure::generate(dir, &run_id, n, swarm_common::secure::Existing::Replace)?;
    }
    let exe = std::env::current_exe().context("locating the launch executable")?;
    let mut common: Vec<String> = vec!["--run".into(), run_id.to_string()];
    if !endpoint.is_empty() {
        common.extend(["--endpoint".into(), endpoint.clone()]);
    }
    if let Some(cfg) = &args.zenoh_config {
        common.extend(["--zenoh-config".into(), cfg.display().to_string()]);
    }

    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst)).context("installing the Ctrl-C handler")?;
    }

    let mut world_args: Vec<String> = vec![
        "world".into(),
        args.scenario.display().to_string(),
        "--out".into(),
        args.out.display().to_string(),
        "--launched-at".into(),
        launched_at.to_string(),
        "--progress".into(),
        "--tick-timeout".into(),
        args.tick_timeout.to_string(),
    ];
    world_args.extend(common.iter().cloned());
    if let Some(dir) = &secure_dir {
        world_args.extend(["--secure".into(), dir.display().to_string()]);
    }
    if args.realtime {
        world_args.extend(["--realtime".into(), "--speed".into(), args.speed.to_string()]);
    }
    if let Some(addr) = &args.live {
        // A port already taken fails here, before any process starts, rather than in the world.
        if addr.port != 0 {
            std::net::TcpListener::bind((addr.host.as_str(), addr.port)).with_context(|| {
                format!("cannot serve the live view on {addr}: choose another with --live HOST:PORT")
            })?;
        }
        world_args.extend(["--live".into(), addr.to_string()]);
        eprintln!("live view on ws://{addr}: in Foxglove, open a connection → Foxglove WebSocket → ws://{addr}");
    }
    if args.no_record {
        world_args.push("--no-record".into());
    }
    let mut world = Proc::spawn("world", &exe, &world_args, &logs.join("world.log"), true)?;
    let mut agents = Vec::with_capacity(n);
    for i in 0..n {
        let mut a: Vec<String> = vec!["agent".into()];
        a.extend(common.iter().cloned());
        if let Some(dir) = &secure_dir {
            // A secure agent logs in as its UAV, so it asks for that UAV.
            a.extend(["--secure".into(), dir.display().to_string(), "--id".into(), i.to_string()]);
        }
        agents.push(Proc::spawn(&format!("agent {i}"), &exe, &a, &logs.join(format!("agent-{i}.log")), false)?);
    }
    if !args.quiet && !args.json {
        eprintln!(
            "running {} ({} UAVs, {}) on {} as run {run_id}; logs in {}",
            args.scenario.display(),
            n,
            if args.realtime { "real time" } else { "lockstep" },
            if endpoint.is_empty() { "the configured endpoints" } else { &endpoint },
            logs.display()
        );
    }

    let progress = Progress::new(!args.quiet && !args.json, scenario.sim.max_time);
    let stdout = world.child.stdout.take().expect("world stdout is piped");
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) {
                if let Some(p) = v.get("progress") {
                    progress.update(p);
                }
            }
        }
        progress.finish();
    });

    let world_status = loop {
        if interrupted.load(Ordering::SeqCst) {
            world.terminate();
        }
        if let Some(status) = world.child.try_wait()? {
            break status;
        }
        // An agent that fails before the run ends (bad endpoint, refused join) would leave
        // the world waiting for it: stop and say which one and why.
        for (i, agent) in agents.iter_mut().enumerate() {
            if let Some(status) = agent.child.try_wait()? {
                if !status.success() && !interrupted.load(Ordering::SeqCst) {
                    world.terminate();
                    let _ = world.wait_timeout(Duration::from_secs(5));
                    bail!(
                        "agent {i} exited early ({status}); its log ends:\n{}",
                        log_tail(&logs.join(format!("agent-{i}.log")))
                    );
                }
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let _ = reader.join();
    for agent in agents.iter_mut() {
        if agent.wait_timeout(Duration::from_secs(3))?.is_none() {
            agent.terminate();
        }
    }
    drop(agents);

    let summary_path = args.out.join("summary.json");
    let summary: Option<Summary> =
        std::fs::read_to_string(&summary_path).ok().and_then(|text| serde_json::from_str(&text).ok());
    let summary = match summary.filter(|s| s.run_id == run_id.as_str()) {
        Some(s) => s,
        // The world died after its clock started: keep what it wrote.
        None if crate::salvage::partial_trajectory(&args.out).exists() => {
            let reason = format!(
                "the world process died mid-run ({world_status}); summary rebuilt by launch from the complete ticks of \
                 trajectory.csv; the world's log ends: {}",
                log_tail(&logs.join("world.log")).lines().last().unwrap_or("")
            );
            let clock = if args.realtime { "realtime" } else { "lockstep" };
            crate::salvage::salvage(&args.out, &scenario, &run_id, clock, reason)?
        }
        None => bail!(
            "the world process failed ({world_status}) without a summary; its log ends:\n{}",
            log_tail(&logs.join("world.log"))
        ),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else if args.quiet {
        println!("{}: {}", summary.status, summary.reason);
    } else {
        print!("{}", report::render(&summary, started.elapsed().as_secs_f64()));
    }
    Ok(if summary.status == Status::Success { 0 } else { 1 })
}

/// A progress bar on an interactive terminal, a plain line every few seconds otherwise.
struct Progress {
    bar: Option<ProgressBar>,
    plain: bool,
    last_line: std::sync::Mutex<Instant>,
}

impl Progress {
    fn new(enabled: bool, max_time: f64) -> Self {
        let interactive = enabled && std::io::stderr().is_terminal();
        let bar = interactive.then(|| {
            let bar = ProgressBar::new((max_time * 10.0) as u64);
            bar.set_style(
                ProgressStyle::with_template("{spinner} sim {msg} [{elapsed_precise}]")
                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
            );
            bar
        });
        Self { bar, plain: enabled && !interactive, last_line: std::sync::Mutex::new(Instant::now()) }
    }

    fn update(&self, p: &serde_json::Value) {
        let t = p.get("sim_time_s").and_then(|v| v.as_f64()).unwrap_or(0.0);
        let arrived = p.get("arrived").and_then(|v| v.as_u64()).unwrap_or(0);
        let uavs = p.get("uavs").and_then(|v| v.as_u64()).unwrap_or(0);
        let msg = format!("{t:.1} s, {arrived}/{uavs} UAVs arrived");
        if let Some(bar) = &self.bar {
            bar.set_position((t * 10.0) as u64);
            bar.set_message(msg);
            bar.tick();
        } else if self.plain {
            let mut last = self.last_line.lock().expect("progress lock");
            if last.elapsed() > Duration::from_secs(5) {
                *last = Instant::now();
                eprintln!("progress: {msg}");
            }
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
