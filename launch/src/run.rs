//! `launch run`: one world and one agent process per UAV on loopback, progress while it
//! runs, a readable summary at the end.

use std::io::{BufRead, BufReader, IsTerminal};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use swarm_common::bus;
use swarm_common::params::MotionKind;
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::report::WorldReport;
use swarm_common::run_folder::{self, SCENARIO_FILE};
use swarm_common::scenario::Scenario;
use swarm_common::summary::{ClockKind, Status, Summary};

use swarm_world::record::LiveAddr;

use crate::children::{log_tail, Proc};
use crate::faults::LoseAgent;
use crate::report;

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

#[derive(Debug, Args)]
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

/// Where the world listens unless told otherwise: a port the OS picks, which it reports.
const WORLD_ENDPOINT: &str = "tcp/127.0.0.1:0";
/// The same in secure mode, on QUIC (TLS 1.3 over UDP).
const SECURE_WORLD_ENDPOINT: &str = "quic/127.0.0.1:0";
/// How long the certificates of `launch run --secure` are valid: the run's own, made afresh
/// for every run.
const RUN_CERTIFICATES_VALID: Duration = Duration::from_secs(86_400);
/// How long the world may take to open its session and report where it listens.
const LISTEN_TIMEOUT: Duration = Duration::from_secs(30);
/// How long the agents get to leave once the world has finished.
const AGENT_GRACE: Duration = Duration::from_millis(500);

/// The endpoint agents connect to: the one asked for, or, when its port was 0, the world's
/// reported locator on that protocol and host (any of that protocol when the host was
/// unspecified, such as 0.0.0.0, which the world reports as its interfaces' addresses).
fn agent_endpoint(asked: &str, listening: &[String]) -> Result<String> {
    let Some(prefix) = asked.strip_suffix(":0") else { return Ok(asked.to_owned()) };
    let protocol = prefix.split_once('/').map_or(prefix, |(p, _)| p);
    let same_host = |l: &&String| l.strip_prefix(prefix).is_some_and(|rest| rest.starts_with(':'));
    let same_protocol = |l: &&String| l.strip_prefix(protocol).is_some_and(|rest| rest.starts_with('/'));
    // Of the interfaces of an unspecified host, loopback first: the agents run on this machine,
    // and a secure run's certificate names 127.0.0.1 but not the machine's other addresses.
    let loopback = |l: &&String| same_protocol(l) && l.starts_with(&format!("{protocol}/127.0.0.1:"));
    let found = listening.iter().find(same_host).or_else(|| listening.iter().find(loopback));
    found.or_else(|| listening.iter().find(same_protocol)).cloned().with_context(|| {
        format!("the world was asked to listen on {asked} but reports {listening:?}: give --endpoint with a port")
    })
}

/// Stops every child: those that exit within `grace` are reaped, the rest are killed
/// (SIGKILL, which also ends a stopped process).
fn stop_all(children: &mut [Proc], grace: Duration) {
    let deadline = Instant::now() + grace;
    for child in children.iter_mut() {
        let left = deadline.saturating_duration_since(Instant::now());
        if !matches!(child.wait_timeout(left), Ok(Some(_))) {
            child.kill();
        }
    }
}

impl RunArgs {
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
            if let Some(plain) = self.endpoint.as_deref().filter(|e| self.secure && !bus::is_encrypted(e)) {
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
    {
        let flag = interrupted.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst)).context("installing the Ctrl-C handler")?;
    }
    let summary = match args.engine {
        Engine::Bus => run_bus(&args, (&scenario_path, &scenario), run_id, launched_at, started, &interrupted)?,
        Engine::Inproc => run_inproc(&args, (&scenario_path, &scenario), run_id, started, &interrupted)?,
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
    interrupted: &AtomicBool,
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
        tick_timeout: args.tick_timeout,
        interrupted,
        progress: &|t, arrived, uavs| progress.update(t, arrived, uavs),
        live_view: &|url| eprintln!("live view on {url}: in Foxglove, open a connection → Foxglove WebSocket → {url}"),
        threads,
    };
    let summary = runtime.block_on(crate::inproc::run(scenario, opts));
    progress.finish();
    summary
}

/// The bus engine: a world process, then one agent process per UAV once the world listens;
/// returns the summary the world wrote (or one rebuilt from its files if it died mid-run).
fn run_bus(
    args: &RunArgs,
    (scenario_path, scenario): (&Path, &Scenario),
    run_id: RunId,
    launched_at: f64,
    started: Instant,
    interrupted: &AtomicBool,
) -> Result<Summary> {
    let n = scenario.uav_count();
    let logs = args.out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    // The world listens on the port it is given; with port 0 it binds a free one itself and
    // reports it, and the agents are started once it has (no port to race for).
    let endpoint = match &args.endpoint {
        Some(e) => Some(e.clone()),
        None if args.zenoh_config.is_some() => None,
        None if args.secure => Some(SECURE_WORLD_ENDPOINT.to_owned()),
        None => Some(WORLD_ENDPOINT.to_owned()),
    };
    let secure_dir = args.secure.then(|| args.out.join("secure"));
    if let Some(dir) = &secure_dir {
        use swarm_common::secure::{self, Existing, Options};
        secure::generate(dir, &run_id, n, Existing::Replace, &Options::local(RUN_CERTIFICATES_VALID))?;
    }
    let exe = std::env::current_exe().context("locating the launch executable")?;
    let mut common: Vec<String> = vec!["--run".into(), run_id.to_string()];
    if let Some(cfg) = &args.zenoh_config {
        common.extend(["--zenoh-config".into(), cfg.display().to_string()]);
    }
    if let Some(lease) = args.lease {
        common.extend(["--lease".into(), lease.as_secs_f64().to_string()]);
    }

    let mut world_args: Vec<String> = vec![
        "world".into(),
        scenario_path.display().to_string(),
        "--out".into(),
        args.out.display().to_string(),
        "--launched-at".into(),
        launched_at.to_string(),
        "--progress".into(),
        "--tick-timeout".into(),
        args.tick_timeout.to_string(),
    ];
    world_args.extend(common.iter().cloned());
    if let Some(e) = &endpoint {
        world_args.extend(["--endpoint".into(), e.clone()]);
    }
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
    }
    if args.no_record {
        world_args.push("--no-record".into());
    }
    let chatty = !args.quiet && !args.json;
    let mut world = Proc::spawn("world", &exe, &world_args, &logs.join("world.log"), true)?;
    let stdout = world.child.stdout.take().expect("world stdout is piped");
    let (reports_tx, reports) = mpsc::channel::<WorldReport>();
    let progress = Progress::new(chatty, scenario.sim.max_time);
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            match WorldReport::parse(&line) {
                Some(WorldReport::Progress { sim_time_s, arrived, uavs, .. }) => {
                    progress.update(sim_time_s, arrived, uavs)
                }
                Some(report) => {
                    let _ = reports_tx.send(report);
                }
                None => {}
            }
        }
        progress.finish();
    });

    // The agents connect where the world reports it listens.
    let world_log = logs.join("world.log");
    let listening = loop {
        if let Ok(WorldReport::Listening { endpoints }) = reports.recv_timeout(Duration::from_millis(20)) {
            break endpoints;
        }
        if let Some(status) = world.child.try_wait()? {
            bail!("the world process failed to start ({status}); its log ends:\n{}", log_tail(&world_log));
        }
        if interrupted.load(Ordering::SeqCst) {
            bail!("interrupted before the run started");
        }
        if started.elapsed() > LISTEN_TIMEOUT {
            bail!(
                "the world did not open its zenoh session within {} s; its log ends:\n{}",
                LISTEN_TIMEOUT.as_secs(),
                log_tail(&world_log)
            );
        }
    };
    let agent_endpoint = match &endpoint {
        Some(asked) => Some(agent_endpoint(asked, &listening)?),
        None => None,
    };
    let mut agents = Vec::with_capacity(n);
    for i in 0..n {
        // Agent process i flies UAV i: what launch reports of a process is about that UAV.
        let mut a: Vec<String> = vec!["agent".into(), "--id".into(), i.to_string()];
        a.extend(common.iter().cloned());
        if let Some(e) = &agent_endpoint {
            a.extend(["--endpoint".into(), e.clone()]);
        }
        if let Some(dir) = &secure_dir {
            a.extend(["--secure".into(), dir.display().to_string()]);
        }
        if let Some(lose) = args.lose_agent.iter().filter(|l| l.uav as usize == i).min_by_key(|l| l.tick) {
            a.extend(["--exit-at-tick".into(), lose.tick.to_string()]);
        }
        let agent = Proc::spawn(&format!("agent {i}"), &exe, &a, &logs.join(format!("agent-{i}.log")), false)?;
        agents.push(Some(agent));
    }
    if chatty {
        eprintln!(
            "running {} ({} UAVs, policy {}, {} motion, {}) as run {run_id}; world listening on {}; logs in {}",
            args.scenario.display(),
            n,
            scenario.policy.kind.as_str(),
            scenario.motion.kind.as_str(),
            if args.realtime { "real time" } else { "lockstep" },
            listening.join(", "),
            logs.display()
        );
    }

    let mut clock_started = false;
    let world_status = loop {
        if interrupted.load(Ordering::SeqCst) {
            world.terminate();
        }
        if let Some(status) = world.child.try_wait()? {
            break status;
        }
        while let Ok(report) = reports.try_recv() {
            match report {
                WorldReport::ClockStarted { .. } => clock_started = true,
                WorldReport::LiveView { url } => {
                    eprintln!("live view on {url}: in Foxglove, open a connection → Foxglove WebSocket → {url}")
                }
                WorldReport::Listening { .. } | WorldReport::Progress { .. } => {}
            }
        }
        for (i, slot) in agents.iter_mut().enumerate() {
            let Some(agent) = slot else { continue };
            let Some(status) = agent.child.try_wait()? else { continue };
            *slot = None;
            let log = logs.join(format!("agent-{i}.log"));
            if interrupted.load(Ordering::SeqCst) {
                continue;
            }
            if !clock_started && !status.success() {
                // Before the clock runs (bad endpoint, refused join, a process that cannot
                // start) the world would only wait for it: stop and say which one and why.
                world.terminate();
                let _ = world.wait_timeout(Duration::from_secs(5));
                bail!("agent {i} exited before the run started ({status}); its log ends:\n{}", log_tail(&log));
            }
            // Exit 0: the world told it the run ended. Otherwise, after the clock started, a
            // lost agent is the world's to handle.
            let told = args.lose_agent.iter().find(|l| l.uav as usize == i).filter(|_| status.code() == Some(6));
            if let (true, Some(lose)) = (chatty, told) {
                eprintln!(
                    "agent {i} left at tick {} as asked (--lose-agent {lose}): the world's failsafe takes over",
                    lose.tick
                );
            } else if chatty && !status.success() {
                eprintln!(
                    "agent {i} exited mid-run ({status}): the world's failsafe takes over UAV {i}; its log ends with: {}",
                    log_tail(&log).lines().last().unwrap_or("")
                );
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let _ = reader.join();
    // The world has finished and told the agents: one still running after a moment is hung
    // or stopped, and is not waited for.
    let mut agents: Vec<Proc> = agents.into_iter().flatten().collect();
    stop_all(&mut agents, AGENT_GRACE);

    let summary = match run_folder::read_summary(&args.out).ok().filter(|s| s.run_id == run_id.as_str()) {
        Some(s) => s,
        // The world died after its clock started: keep what it wrote.
        None if crate::salvage::partial_trajectory(&args.out).exists() => {
            let reason = format!(
                "the world process died mid-run ({world_status}); summary rebuilt by launch from the complete ticks of \
                 trajectory.csv; the world's log ends: {}",
                log_tail(&logs.join("world.log")).lines().last().unwrap_or("")
            );
            let clock = if args.realtime { ClockKind::Realtime } else { ClockKind::Lockstep };
            crate::salvage::salvage(&args.out, &scenario, &run_id, clock, reason)?
        }
        None => bail!(
            "the world process failed ({world_status}) without a summary; its log ends:\n{}",
            log_tail(&logs.join("world.log"))
        ),
    };
    Ok(summary)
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

    fn update(&self, t: f64, arrived: u32, uavs: u32) {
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

#[cfg(test)]
mod tests {
    use super::{agent_endpoint, MotionKind, RunArgs};
    use clap::Parser;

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

    #[test]
    fn agents_connect_where_the_world_reports_it_listens_when_it_was_given_port_0() {
        let listening = vec!["tcp/10.0.0.5:41000".to_owned(), "tcp/127.0.0.1:40123".to_owned()];
        assert_eq!(agent_endpoint("tcp/127.0.0.1:0", &listening).unwrap(), "tcp/127.0.0.1:40123");
        assert_eq!(agent_endpoint("tcp/0.0.0.0:0", &listening).unwrap(), "tcp/127.0.0.1:40123", "loopback first");
        assert_eq!(agent_endpoint("tcp/0.0.0.0:0", &listening[..1]).unwrap(), "tcp/10.0.0.5:41000");
        assert_eq!(agent_endpoint("tcp/127.0.0.1:7447", &listening).unwrap(), "tcp/127.0.0.1:7447");
        let err = agent_endpoint("udp/127.0.0.1:0", &listening).unwrap_err().to_string();
        assert!(err.contains("give --endpoint with a port"), "{err}");
    }
}
