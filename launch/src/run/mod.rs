//! `launch run`: one world and one agent process per UAV on loopback (or every UAV in this
//! process), progress while it runs, a readable summary at the end.
//!
//! - this file: the arguments, and which engine runs the scenario;
//! - [`bus`]: the bus engine's processes, as its phases: [`spawn`] the world, [`listen`] for
//!   where it listens, spawn the agents, [`supervise`] them to the world's exit, [`collect`]
//!   the summary;
//! - [`progress`]: the progress bar both engines show.

mod bus;
mod collect;
mod listen;
mod progress;
mod spawn;
mod supervise;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use clap::Args;

use swarm_common::params::MotionKind;
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::report::WorldReport;
use swarm_common::run_folder::{self, SCENARIO_FILE};
use swarm_common::scenario::Scenario;
use swarm_common::summary::{Status, Summary};
use swarm_world::record::LiveAddr;

use crate::faults::LoseAgent;
use crate::report;
use progress::Progress;

/// What runs a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Engine {
    /// A world process and one agent process per UAV over zenoh on loopback.
    Bus,
    /// The world's tick and every agent's onboard logic in this one process (lockstep): the
    /// same files, byte for byte, timing fields aside.
    Inproc,
}

impl Engine {
    /// The value of `--engine` that selects it.
    pub fn flag(self) -> &'static str {
        match self {
            Engine::Bus => "bus",
            Engine::Inproc => "inproc",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Args)]
pub struct RunArgs {
    /// Scenario file (TOML; its keys, units and defaults are in docs/files.md §1), e.g. scenarios/paper.toml.
    pub scenario: PathBuf,
    /// Output folder: summary.json, trajectory.csv, run.mcap and logs/.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// `bus`: a world and one agent process per UAV over zenoh; `inproc`: all in this process,
    /// in lockstep, with the same results (docs/running.md, "Engines").
    #[arg(long, value_enum, default_value_t = Engine::Bus)]
    pub engine: Engine,
    /// How the UAVs fly between cells, over the file's `[motion] kind`: `stop` settles in every
    /// cell (the paper's), `continuous` flies through them. When it changes the file's, the run
    /// flies <out>/scenario.toml: the file with that one value changed.
    #[arg(long, value_parser = crate::motion::parser())]
    pub motion: Option<MotionKind>,
    /// Fault injection: the agent flying UAV is lost at TICK, as if killed (it answers
    /// nothing more and its liveliness ends; the world's failsafe takes over). Repeatable.
    #[arg(long, value_name = "UAV@TICK")]
    pub lose_agent: Vec<LoseAgent>,
    /// Tick on the wall clock instead of in lockstep.
    #[arg(long)]
    pub realtime: bool,
    /// Real-time speed factor.
    #[arg(long, default_value_t = 1.0, requires = "realtime")]
    pub speed: f64,
    /// Zenoh endpoint for the world to listen on [default: tcp/127.0.0.1:0, a port the
    /// world's listener gets from the OS and reports; quic/127.0.0.1:0 with --secure, where
    /// tls/HOST:PORT is also accepted but exposed to a defect of zenoh 1.10's TLS link
    /// (eclipse-zenoh/zenoh#2557: a client flooding large messages can abort the world)].
    #[arg(long)]
    pub endpoint: Option<String>,
    /// Zenoh JSON5 configuration file passed to the world and the agents.
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// Secure mode: fresh credentials in <out>/secure/ (a certificate authority for this run,
    /// certificates, logins); the world listens on QUIC, accepts only clients with this run's
    /// certificates and logins, and lets each agent use only its own UAV's keys.
    #[arg(long)]
    pub secure: bool,
    /// Run id [default: unique per run].
    #[arg(long, value_parser = RunId::new)]
    pub run_id: Option<RunId>,
    /// Seconds a tick waits for an agent's command before that agent is marked silent: no
    /// longer waited for, its last command held, and its UAV taken over by the world's
    /// failsafe after [failsafe] loss_timeout of sim time.
    #[arg(long, default_value_t = 2.0)]
    pub tick_timeout: f64,
    /// Zenoh lease in seconds for the world and the agents: how long a peer may send nothing
    /// before it is dropped (and its UAV taken over by the failsafe). Zenoh's default is 10 s;
    /// about 1 s notices a cut-off or hung agent quickly, but drops one that is only busy.
    #[arg(long, value_name = "SECONDS", value_parser = swarm_common::bus::parse_lease)]
    pub lease: Option<Duration>,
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
    /// Do not write <out>/trajectory.csv, for screening: summary.json (with the distance
    /// flown) and events.csv are complete, and running the scenario again writes the same
    /// trajectory. Only with `--engine inproc`.
    #[arg(long)]
    pub no_trajectory: bool,
    /// Threads of the in-process engine, for the agents' decisions and the world's per-UAV
    /// work [default: 1 below 200 UAVs, else every core]. The run's files are the same bytes for any number. Only with
    /// `--engine inproc` (`launch batch` gives each run 1 and runs several at a time).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=1024))]
    pub threads: Option<u16>,
}

impl RunArgs {
    /// `launch run <scenario>` with every other option at its default.
    pub fn new(scenario: PathBuf) -> Self {
        #[derive(clap::Parser)]
        struct Only {
            #[command(flatten)]
            run: RunArgs,
        }
        let argv = [std::ffi::OsString::from("run"), scenario.into_os_string()];
        <Only as clap::Parser>::try_parse_from(argv).expect("a scenario alone is a whole `launch run`").run
    }

    /// The arguments after `launch run` that give exactly these (what `launch batch` passes to
    /// each run it starts).
    pub fn to_args(&self) -> Vec<String> {
        let mut a = vec![self.scenario.display().to_string()];
        let mut opt = |flag: &str, value: String| a.extend([flag.to_owned(), value]);
        opt("--out", self.out.display().to_string());
        opt("--engine", self.engine.flag().to_owned());
        self.motion.iter().for_each(|m| opt("--motion", m.as_str().to_owned()));
        self.lose_agent.iter().for_each(|l| opt("--lose-agent", l.to_string()));
        if self.realtime {
            opt("--speed", self.speed.to_string());
        }
        self.endpoint.iter().for_each(|e| opt("--endpoint", e.clone()));
        self.zenoh_config.iter().for_each(|f| opt("--zenoh-config", f.display().to_string()));
        self.run_id.iter().for_each(|r| opt("--run-id", r.to_string()));
        opt("--tick-timeout", self.tick_timeout.to_string());
        self.lease.iter().for_each(|l| opt("--lease", l.as_secs_f64().to_string()));
        self.live.iter().for_each(|l| opt("--live", l.to_string()));
        self.threads.iter().for_each(|t| opt("--threads", t.to_string()));
        let flags = [
            ("--realtime", self.realtime),
            ("--secure", self.secure),
            ("--quiet", self.quiet),
            ("--json", self.json),
            ("--no-record", self.no_record),
            ("--no-trajectory", self.no_trajectory),
        ];
        a.extend(flags.iter().filter(|(_, on)| *on).map(|(flag, _)| (*flag).to_owned()));
        a
    }

    /// Refuses the options the in-process engine has no use for, naming them.
    fn check_engine(&self) -> Result<()> {
        if self.engine == Engine::Bus {
            if self.no_trajectory {
                bail!(
                    "--no-trajectory only applies to `--engine inproc`: over the bus the world writes trajectory.csv \
                     as the run goes (drop --no-trajectory, or add --engine inproc)"
                );
            }
            if self.threads.is_some() {
                bail!(
                    "--threads only applies to `--engine inproc`: over the bus every UAV's agent is a process of \
                     its own (drop --threads, or add --engine inproc)"
                );
            }
            if let Some(plain) = self.endpoint.as_deref().filter(|e| self.secure && !swarm_common::bus::is_encrypted(e))
            {
                bail!(
                    "--secure runs over QUIC or TLS only, and {plain} is neither: give --endpoint quic/HOST:PORT, \
                     or drop --endpoint"
                );
            }
            return Ok(());
        }
        let bus_only = [
            ("--realtime", self.realtime),
            ("--secure", self.secure),
            ("--endpoint", self.endpoint.is_some()),
            ("--zenoh-config", self.zenoh_config.is_some()),
            ("--lease", self.lease.is_some()),
        ];
        let given: Vec<&str> = bus_only.iter().filter(|(_, on)| *on).map(|(name, _)| *name).collect();
        if !given.is_empty() {
            bail!(
                "{} only apply to the bus engine: `--engine inproc` runs in lockstep in this process, with no zenoh \
                 session; drop {} or use `--engine bus`",
                given.join(", "),
                if given.len() == 1 { "it" } else { "them" }
            );
        }
        Ok(())
    }
}

/// Runs the scenario; the exit code is 0 only when the run's status is success.
pub fn run(args: RunArgs) -> Result<i32> {
    let launched_at = SystemTime::now().duration_since(UNIX_EPOCH)?.as_secs_f64();
    let started = Instant::now();
    // Every invalid value is refused here, before any process starts.
    let file = Scenario::load(&args.scenario)?;
    let (scenario, flown_text) = match crate::motion::overridden(&args.scenario, &file, args.motion)? {
        Some(flown) => (flown.scenario, Some(flown.text)),
        None => (file, None),
    };
    args.check_engine()?;
    for lose in &args.lose_agent {
        lose.check(scenario.uav_count())?;
    }
    if !args.quiet && !args.json {
        scenario.notes.iter().for_each(|note| eprintln!("note: {}: {note}", args.scenario.display()));
    }
    run_folder::prepare_dir(&args.out)?;
    // What the world or the in-process engine reads: the file, or with --motion changing it, the
    // run folder's copy, which the folder keeps for replay.
    let scenario_path = match &flown_text {
        Some(text) => {
            run_folder::write_scenario(&args.out, text)?;
            args.out.join(SCENARIO_FILE)
        }
        None => args.scenario.clone(),
    };
    let run_id = match &args.run_id {
        Some(r) => r.clone(),
        None => {
            RunId::new(&format!("run-{}-{}", std::process::id(), (launched_at * 1e3) as u64)).expect("valid run id")
        }
    };
    let interrupted = Arc::new(AtomicBool::new(false));
    let (stop_tx, stop) = tokio::sync::watch::channel(false);
    {
        let flag = interrupted.clone();
        ctrlc::set_handler(move || {
            flag.store(true, Ordering::SeqCst);
            let _ = stop_tx.send(true);
        })
        .context("installing the Ctrl-C handler")?;
    }
    let summary = match args.engine {
        Engine::Bus => bus::run(&args, (&scenario_path, &scenario), run_id, (launched_at, started), &interrupted)?,
        Engine::Inproc => run_inproc(&args, (&scenario_path, &scenario), run_id, started, stop)?,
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

/// The in-process engine, with the progress bar of a bus run.
fn run_inproc(
    args: &RunArgs,
    (scenario_path, scenario): (&Path, &Scenario),
    run_id: RunId,
    started: Instant,
    stop: tokio::sync::watch::Receiver<bool>,
) -> Result<Summary> {
    let chatty = !args.quiet && !args.json;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = args.threads.map_or_else(|| crate::inproc::default_threads(scenario.uav_count(), cores), usize::from);
    if chatty {
        eprintln!(
            "running {} ({} UAVs, policy {}, {} motion, lockstep) in this process on {threads} thread{} as run {run_id}",
            args.scenario.display(),
            scenario.uav_count(),
            scenario.policy.kind.as_str(),
            scenario.motion.kind.as_str(),
            if threads == 1 { "" } else { "s" },
        );
    }
    let progress = Progress::new(chatty, scenario.sim.max_time);
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let opts = crate::inproc::InprocOptions {
        scenario_path,
        out: &args.out,
        run_id,
        record: swarm_world::record::RecordOptions { file: !args.no_record, live: args.live.clone() },
        trajectory: !args.no_trajectory,
        lose: &args.lose_agent,
        launched_at: started,
        tick_timeout: Duration::from_secs_f64(args.tick_timeout),
        stop,
        report: &|line| match line {
            WorldReport::Progress { sim_time_s, arrived, uavs, .. } => progress.update(sim_time_s, arrived, uavs),
            WorldReport::LiveView { url } => progress::live_view(&url),
            WorldReport::Listening { .. } | WorldReport::ClockStarted { .. } => {}
        },
        threads,
    };
    let summary = runtime.block_on(crate::inproc::run(scenario, opts));
    progress.finish();
    summary
}

#[cfg(test)]
mod tests {
    use super::{Engine, MotionKind, RunArgs};
    use clap::Parser;
    use std::time::Duration;
    use swarm_common::protocol::keys::RunId;
    use swarm_world::record::LiveAddr;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        run: RunArgs,
    }

    /// The engine check's verdict on `launch run <args>`.
    fn check(args: &[&str]) -> Result<(), String> {
        let cli = Cli::try_parse_from(std::iter::once("run").chain(args.iter().copied())).map_err(|e| e.to_string())?;
        cli.run.check_engine().map_err(|e| e.to_string())
    }

    fn parsed(args: &[String]) -> RunArgs {
        Cli::try_parse_from(std::iter::once("run".to_owned()).chain(args.iter().cloned())).unwrap().run
    }

    #[test]
    fn the_arguments_a_batch_passes_parse_back_to_the_same() {
        let defaults = RunArgs::new("s.toml".into());
        assert_eq!(defaults, parsed(&["s.toml".to_owned()]));
        assert_eq!(parsed(&defaults.to_args()), defaults);
        let every = RunArgs {
            scenario: "a b/s.toml".into(),
            out: "o".into(),
            engine: Engine::Inproc,
            motion: Some(MotionKind::Continuous),
            lose_agent: vec!["1@500".parse().unwrap(), "3@20".parse().unwrap()],
            realtime: true,
            speed: 2.5,
            endpoint: Some("quic/127.0.0.1:0".into()),
            zenoh_config: Some("z.json5".into()),
            secure: true,
            run_id: Some(RunId::new("r-1").unwrap()),
            tick_timeout: 0.75,
            lease: Some(Duration::from_millis(1500)),
            quiet: true,
            json: false,
            live: Some(LiveAddr::parse("127.0.0.1:8765").unwrap()),
            no_record: true,
            no_trajectory: true,
            threads: Some(3),
        };
        let args = every.to_args();
        assert_eq!(parsed(&args), every, "{args:?}");
        assert_eq!(args[0], "a b/s.toml", "the scenario first, as one word");
        let json = RunArgs { quiet: false, json: true, ..every };
        assert_eq!(parsed(&json.to_args()), json);
    }

    #[test]
    fn threads_are_for_the_inproc_engine_and_at_least_one() {
        assert_eq!(check(&["s.toml", "--engine", "inproc", "--threads", "3"]), Ok(()));
        assert_eq!(check(&["s.toml", "--engine", "inproc"]), Ok(()));
        let bus = check(&["s.toml", "--threads", "2"]).unwrap_err();
        assert!(bus.contains("--threads only applies to `--engine inproc`"), "{bus}");
        let zero = check(&["s.toml", "--engine", "inproc", "--threads", "0"]).unwrap_err();
        assert!(zero.contains("'--threads <THREADS>'") && zero.contains("not in 1..=1024"), "{zero}");
    }

    #[test]
    fn motion_is_one_of_the_two_words_for_either_engine() {
        let parse = |args: &[&str]| {
            Cli::try_parse_from(std::iter::once("run").chain(args.iter().copied())).map(|c| c.run.motion)
        };
        assert_eq!(parse(&["s.toml"]).unwrap(), None, "not given: the file's");
        assert_eq!(parse(&["s.toml", "--motion", "continuous"]).unwrap(), Some(MotionKind::Continuous));
        assert_eq!(parse(&["s.toml", "--motion", "stop", "--engine", "inproc"]).unwrap(), Some(MotionKind::Stop));
        assert_eq!(parse(&["s.toml", "--realtime", "--motion", "continuous"]).unwrap(), Some(MotionKind::Continuous));
        let bad = parse(&["s.toml", "--motion", "smooth"]).unwrap_err().to_string();
        assert!(
            bad.contains("invalid value 'smooth' for '--motion <MOTION>'")
                && bad.contains("[possible values: stop, continuous]"),
            "{bad}"
        );
        assert_eq!(check(&["s.toml", "--engine", "inproc", "--motion", "continuous"]), Ok(()));
    }

    #[test]
    fn a_secure_run_refuses_a_plain_endpoint() {
        let plain = check(&["s.toml", "--secure", "--endpoint", "tcp/127.0.0.1:7447"]).unwrap_err();
        assert!(plain.contains("tcp/127.0.0.1:7447 is neither") && plain.contains("quic/HOST:PORT"), "{plain}");
        assert_eq!(check(&["s.toml", "--secure", "--endpoint", "quic/127.0.0.1:7447"]), Ok(()));
        assert_eq!(check(&["s.toml", "--secure", "--endpoint", "tls/127.0.0.1:7447"]), Ok(()), "on request");
        assert_eq!(check(&["s.toml", "--endpoint", "tcp/127.0.0.1:7447"]), Ok(()));
    }
}
