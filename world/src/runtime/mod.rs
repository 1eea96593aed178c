//! The world process: loads a scenario, opens the bus, admits agents and hands the run to
//! the tick driver ([`crate::driver`]), carrying its messages over zenoh.
//!
//! [`run_until`] reads as its phases: open the bus ([`Bus::open`]), admit one agent per UAV
//! ([`admit`]), drive the ticks to an ending ([`driver::drive`], over the bus as its
//! [`Transport`]), close the session.

pub mod registry;

use std::future::Future;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use swarm_common::bus::{self, BusOptions};
use swarm_common::grid::Cell;
use swarm_common::intent::UavId;
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::report::WorldReport;
use swarm_common::protocol::{self, AgentConfig, Command, Hello, JoinReply, Observation, RunEnd, WorldToAgent};
use swarm_common::run_folder;
use swarm_common::scenario::Scenario;
use swarm_common::summary::{Status, Summary};
use tokio::sync::{mpsc, watch};
use tracing::{info, warn};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::SampleKind;

use crate::clock::Clock;
pub use crate::clock::ClockMode;
use crate::driver::{self, Drive, Event, Transport};
use crate::engine::{self, Arrival, Rejects};
use crate::record::RecordOptions;
use crate::runtime::registry::Registry;
use crate::sim::{self, WorldSim};

#[derive(Debug, Clone)]
pub struct WorldOptions {
    pub scenario: PathBuf,
    pub out: PathBuf,
    pub run_id: RunId,
    pub bus: BusOptions,
    pub clock: ClockMode,
    /// How long a tick waits for an agent's command before that agent is marked silent.
    pub tick_timeout: Duration,
    /// How long the world waits for all agents to join before it gives up.
    pub join_timeout: Duration,
    /// Unix time [s] at which the launcher started, for `startup_s`.
    pub launched_at: Option<f64>,
    /// Print [`WorldReport`] lines on stdout (for `launch`).
    pub progress: bool,
    /// `run.mcap` and the live view.
    pub record: RecordOptions,
}

/// An event from the bus, funnelled into the clock loop. Messages refused on arrival are
/// counted where they arrive ([`Bus::arrival_rejects`]) and never wake the clock loop: a
/// flood of garbage costs the loop nothing.
enum BusEvent {
    Command(Command),
    Liveliness { id: UavId, alive: bool },
}

/// How often a tick that still waits publishes its observation again: one published before
/// the agent's subscription had propagated, or dropped on a congested link, is lost.
const RESEND: Duration = Duration::from_millis(100);

/// How long the world waits, after telling the agents the run ended, for them to leave.
const LEAVE_GRACE: Duration = Duration::from_secs(1);
/// How often, within [`LEAVE_GRACE`], the end of the run is said again to agents still there.
const END_REPEAT: Duration = Duration::from_millis(100);

fn unix_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// Runs one world to the end of its scenario, stopping early on SIGINT/SIGTERM.
pub async fn run(opts: WorldOptions) -> Result<Summary> {
    run_until(opts, bus::shutdown_signal()).await
}

/// Runs one world to the end of its scenario, or until `shutdown` completes (the run then
/// ends as aborted, with its files written), and returns the summary it wrote.
pub async fn run_until(opts: WorldOptions, shutdown: impl Future<Output = ()> + Send + 'static) -> Result<Summary> {
    let process_start = unix_now();
    let scenario = Scenario::load(&opts.scenario)?;
    scenario.notes.iter().for_each(|note| warn!("{}: {note}", opts.scenario.display()));
    // Credentials for another run are refused before anything is written.
    if let Some(bus::Secure::World(dir)) = &opts.bus.secure {
        swarm_common::secure::load_manifest(dir)?.check(dir, &opts.run_id, scenario.uav_count())?;
    }
    run_folder::prepare_dir(&opts.out)?;
    let text = std::fs::read_to_string(&opts.scenario)
        .with_context(|| format!("reading scenario {}", opts.scenario.display()))?;
    run_folder::write_scenario(&opts.out, &text)?;

    let mut bus = Bus::open(&opts, &scenario).await?;
    let endpoints = bus.listening().await;
    info!(endpoints = ?endpoints, "listening");
    report(&opts, WorldReport::Listening { endpoints });
    admit(&mut bus, &opts).await?;
    report(&opts, WorldReport::ClockStarted { uavs: scenario.uav_count() as u32 });

    let (stop_tx, stop) = watch::channel(false);
    tokio::spawn(async move {
        shutdown.await;
        let _ = stop_tx.send(true);
    });
    // The launcher's start, on this process's clock (the process's own start without one).
    let since_launch = Duration::from_secs_f64((unix_now() - opts.launched_at.unwrap_or(process_start)).max(0.0));
    let launched = Instant::now().checked_sub(since_launch).unwrap_or_else(Instant::now);
    let drive = Drive {
        scenario: &scenario,
        out: &opts.out,
        record: &opts.record,
        trajectory: true,
        clock: opts.clock,
        tick_timeout: opts.tick_timeout,
        run_id: opts.run_id.to_string(),
        launched,
        stop,
        report: &|line| report(&opts, line),
        pool: None,
    };
    let summary = driver::drive(&mut bus, WorldSim::new(&scenario), drive).await?;
    info!(status = %summary.status, reason = %summary.reason, "run ended");
    // The run is over and its files are written: a session that cannot close cleanly (an
    // agent cut off from the network, or stopped, still holds a transport) is worth a warning,
    // not a failure, and not a wait: the world exits after at most SESSION_CLOSE_WAIT.
    match tokio::time::timeout(SESSION_CLOSE_WAIT, bus.session.close()).await {
        Ok(Ok(())) => {}
        Ok(Err(e)) => warn!("closing the zenoh session: {e}"),
        Err(_) => warn!("the zenoh session did not close within {SESSION_CLOSE_WAIT:?}; exiting anyway"),
    }
    Ok(summary)
}

/// How long the world waits for its zenoh session to close once the run's files are written.
const SESSION_CLOSE_WAIT: std::time::Duration = std::time::Duration::from_secs(1);

fn report(opts: &WorldOptions, line: WorldReport) {
    if opts.progress {
        println!("{}", line.line());
    }
}

/// Everything the world holds open on the bus. The join, liveliness and command tasks feed
/// [`Bus::events`]; observations go out through one publisher per UAV.
struct Bus {
    session: zenoh::Session,
    run: RunId,
    registry: Arc<Mutex<Registry>>,
    events: mpsc::UnboundedReceiver<BusEvent>,
    publishers: Vec<Publisher<'static>>,
    /// The tick's observations, published again while its tick waits ([`RESEND`]).
    sent: Vec<Observation>,
    resend: tokio::time::Interval,
    /// Where each UAV is taken over from by a (re)joining agent: its start cell until the
    /// clock runs, then where its failsafe holds it. Read by the join task.
    resume_cells: Arc<Mutex<Vec<Cell>>>,
    /// Messages refused as they arrived (undecodable joins and commands, a command from the
    /// wrong UAV, non-finite or beyond the vehicle's limits), counted by the delivery callbacks.
    arrival_rejects: Arc<Mutex<Rejects>>,
    _alive: LivelinessToken,
    _commands: Subscriber<()>,
}

impl Bus {
    async fn open(opts: &WorldOptions, scenario: &Scenario) -> Result<Self> {
        let n = scenario.uav_count();
        let run = opts.run_id.clone();
        let mut config = bus::world_config(&opts.bus)?;
        let door = bus::Door::for_room(run.clone(), scenario.room.size);
        door.apply(&mut config)?;
        info!(
            commands = door.command_bytes,
            joins = door.join_bytes,
            "zenoh drops larger messages on a command or join key, and any on an observation key, from every link"
        );
        let session = bus::open(config, "world").await?;
        let alive = session.liveliness().declare_token(run.world_alive()).await.map_err(anyhow::Error::from_boxed)?;
        let registry = Arc::new(Mutex::new(Registry::new(n)));
        let (events_tx, events) = mpsc::unbounded_channel::<BusEvent>();
        let resume_cells = Arc::new(Mutex::new(scenario.uavs.iter().map(|u| u.start).collect::<Vec<Cell>>()));
        let arrival_rejects = Arc::new(Mutex::new(Rejects::default()));

        serve_joins(&session, &run, &registry, scenario, &arrival_rejects, &resume_cells).await?;
        watch_liveliness(&session, &run, events_tx.clone()).await?;
        let commands = take_commands(&session, &run, scenario, events_tx, &arrival_rejects).await?;

        // Dropped rather than blocked on a congested link ([`bus::tick_publisher`]): a lost
        // observation is published again while its tick waits ([`RESEND`]).
        let mut publishers = Vec::with_capacity(n);
        for id in 0..n as UavId {
            publishers.push(bus::tick_publisher(&session, run.obs(id)).await?);
        }
        Ok(Self {
            session,
            run,
            registry,
            events,
            publishers,
            sent: Vec::new(),
            resend: tokio::time::interval(RESEND),
            resume_cells,
            arrival_rejects,
            _alive: alive,
            _commands: commands,
        })
    }

    /// The locators the session listens on, with the real port where port 0 was asked for.
    async fn listening(&self) -> Vec<String> {
        self.session.info().locators().await.iter().map(|l| l.to_string()).collect()
    }

    async fn send_to(&self, id: usize, message: &WorldToAgent) -> Result<()> {
        self.publishers[id].put(protocol::encode(message)).await.map_err(anyhow::Error::from_boxed)
    }

    /// Tells every agent the run ended, then gives the agents still answering a moment to
    /// leave, so that their goodbyes find a subscriber. Silent agents are not waited for.
    async fn tell_run_ended(&mut self, sim: &WorldSim, status: Status, clock: &Clock) {
        let end = WorldToAgent::End(RunEnd { tick: sim.tick(), status });
        for id in 0..self.publishers.len() {
            if let Err(e) = self.send_to(id, &end).await {
                warn!(uav = id, "could not tell the agent the run ended: {e}");
            }
        }
        let deadline = tokio::time::Instant::now() + LEAVE_GRACE;
        // The end goes out like an observation (express, dropped rather than queued on a
        // congested link), so it is said again to every agent still there until it leaves.
        let mut again = tokio::time::Instant::now() + END_REPEAT;
        loop {
            let answering: Vec<usize> =
                (0..self.publishers.len()).filter(|&i| self.is_alive(i as UavId) && !clock.is_silent(i)).collect();
            if answering.is_empty() {
                break;
            }
            if tokio::time::Instant::now() >= again {
                again += END_REPEAT;
                for &id in &answering {
                    let _ = self.send_to(id, &end).await;
                }
            }
            match tokio::time::timeout_at(deadline.min(again), self.events.recv()).await {
                Ok(Some(BusEvent::Liveliness { id, alive })) => {
                    self.registry.lock().expect("registry lock").liveliness(id, alive)
                }
                Ok(Some(_)) => {}
                Ok(None) => break,
                Err(_) if tokio::time::Instant::now() >= deadline => break,
                Err(_) => {}
            }
        }
    }
}

impl Bus {
    /// A bus event as the driver sees it: liveliness only when it changed.
    fn event(&mut self, event: BusEvent) -> Option<Event> {
        match event {
            BusEvent::Command(c) => Some(Event::Command(c)),
            BusEvent::Liveliness { id, alive } => {
                let mut registry = self.registry.lock().expect("registry lock");
                let was_alive = registry.is_alive(id);
                registry.liveliness(id, alive);
                match (was_alive, alive) {
                    (true, false) => Some(Event::Lost(id)),
                    (false, true) => Some(Event::Alive(id)),
                    _ => None,
                }
            }
        }
    }
}

impl Transport for Bus {
    fn is_alive(&self, id: UavId) -> bool {
        self.registry.lock().expect("registry lock").is_alive(id)
    }

    async fn publish(&mut self, _tick: u64, observations: Vec<Observation>, to: &[bool]) -> Result<()> {
        self.sent = observations;
        for (id, _) in to.iter().enumerate().filter(|(_, &flies)| flies) {
            self.send_to(id, &WorldToAgent::Observation(self.sent[id].clone())).await?;
        }
        self.resend = tokio::time::interval_at(tokio::time::Instant::now() + RESEND, RESEND);
        Ok(())
    }

    fn ready(&mut self) -> Option<Event> {
        while let Ok(event) = self.events.try_recv() {
            if let Some(event) = self.event(event) {
                return Some(event);
            }
        }
        None
    }

    async fn next(&mut self, pending: &[usize]) -> Result<Option<Event>> {
        loop {
            tokio::select! {
                event = self.events.recv() => match event {
                    Some(event) => if let Some(event) = self.event(event) {
                        return Ok(Some(event));
                    },
                    None => bail!("the bus tasks stopped"),
                },
                _ = self.resend.tick(), if !pending.is_empty() => {
                    for &i in pending {
                        self.send_to(i, &WorldToAgent::Observation(self.sent[i].clone())).await?;
                    }
                }
            }
        }
    }

    fn integrated(&mut self, sim: &WorldSim) {
        let mut resume = self.resume_cells.lock().expect("resume lock");
        for (id, cell) in resume.iter_mut().enumerate() {
            *cell = sim.resume_cell(id as UavId);
        }
    }

    async fn end(&mut self, sim: &WorldSim, status: Status, clock: &Clock) -> Rejects {
        self.tell_run_ended(sim, status, clock).await;
        std::mem::take(&mut *self.arrival_rejects.lock().expect("rejects lock"))
    }
}

/// Answers joins, on the plain key or a UAV's own, from the registry, with the agent's
/// configuration.
async fn serve_joins(
    session: &zenoh::Session,
    run: &RunId,
    registry: &Arc<Mutex<Registry>>,
    scenario: &Scenario,
    rejects: &Arc<Mutex<Rejects>>,
    resume_cells: &Arc<Mutex<Vec<Cell>>>,
) -> Result<()> {
    let queryable = session.declare_queryable(run.join_any()).await.map_err(anyhow::Error::from_boxed)?;
    let (join_run, join_registry, join_scenario) = (run.clone(), registry.clone(), scenario.clone());
    let (join_rejects, join_resume) = (rejects.clone(), resume_cells.clone());
    tokio::spawn(async move {
        while let Ok(query) = queryable.recv_async().await {
            let bytes = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
            let reply = match protocol::decode::<Hello>(&bytes) {
                Ok(hello) => {
                    match crate::runtime::registry::check_join_key(&join_run, query.key_expr().as_str(), &hello)
                        .and_then(|()| join_registry.lock().expect("registry lock").join(&hello, Instant::now()))
                    {
                        Ok(id) => {
                            info!(uav = id, "agent joined");
                            let start = join_resume.lock().expect("resume lock")[id as usize];
                            JoinReply::Welcome(AgentConfig::for_uav(&join_scenario, id, start))
                        }
                        Err(reason) => {
                            warn!(%reason, "join refused");
                            JoinReply::Refused { reason }
                        }
                    }
                }
                Err(e) => {
                    join_rejects.lock().expect("rejects lock").count(e.reason());
                    JoinReply::Refused { reason: format!("join request refused: {e}") }
                }
            };
            if let Err(e) = query.reply(query.key_expr().clone(), protocol::encode(&reply)).await {
                warn!("could not answer a join: {e}");
            }
        }
    });
    Ok(())
}

/// Feeds every agent's liveliness token, appearing or gone, into `events`.
async fn watch_liveliness(
    session: &zenoh::Session,
    run: &RunId,
    events: mpsc::UnboundedSender<BusEvent>,
) -> Result<()> {
    let liveliness = session
        .liveliness()
        .declare_subscriber(run.uav_alive_all())
        .history(true)
        .await
        .map_err(anyhow::Error::from_boxed)?;
    let live_run = run.clone();
    tokio::spawn(async move {
        while let Ok(sample) = liveliness.recv_async().await {
            if let Some(id) = live_run.uav_of_key(sample.key_expr().as_str()) {
                let alive = sample.kind() == SampleKind::Put;
                let _ = events.send(BusEvent::Liveliness { id, alive });
            }
        }
    });
    Ok(())
}

/// Commands from every agent, checked in zenoh's delivery callback before they reach the
/// clock loop (one hop, no extra task); those refused are counted in `rejects`.
async fn take_commands(
    session: &zenoh::Session,
    run: &RunId,
    scenario: &Scenario,
    events: mpsc::UnboundedSender<BusEvent>,
    rejects: &Arc<Mutex<Rejects>>,
) -> Result<Subscriber<()>> {
    let (cmd_run, cmd_rejects, n) = (run.clone(), rejects.clone(), scenario.uav_count());
    let limits = sim::command_limits(&scenario.vehicle);
    session
        .declare_subscriber(run.cmd_all())
        .callback(move |sample| {
            let key_id = cmd_run.uav_of_key(sample.key_expr().as_str());
            let event = match engine::arrival(&sample.payload().to_bytes(), key_id, n, limits) {
                Arrival::Command(c) => BusEvent::Command(c),
                Arrival::Rejected(reason) => {
                    cmd_rejects.lock().expect("rejects lock").count(reason);
                    return;
                }
                Arrival::Leave { id, reason } => {
                    info!(uav = id, %reason, "agent left");
                    return;
                }
            };
            let _ = events.send(event);
        })
        .await
        .map_err(anyhow::Error::from_boxed)
}

/// Waits until every UAV has a live agent (its subscriber is declared before its token),
/// then admits no new agents, only rejoins.
async fn admit(bus: &mut Bus, opts: &WorldOptions) -> Result<()> {
    let n = bus.publishers.len();
    let run = &bus.run;
    let deadline = tokio::time::Instant::now() + opts.join_timeout;
    info!(run = %run, uavs = n, "waiting for agents");
    while bus.registry.lock().expect("registry lock").alive_count() < n {
        match tokio::time::timeout_at(deadline, bus.events.recv()).await {
            Ok(Some(BusEvent::Liveliness { id, alive })) => {
                bus.registry.lock().expect("registry lock").liveliness(id, alive)
            }
            Ok(Some(BusEvent::Command(_))) => {}
            Ok(None) => bail!("the bus tasks stopped before the agents joined"),
            Err(_) => {
                let alive = bus.registry.lock().expect("registry lock").alive_count();
                bail!(
                    "only {alive} of {n} agents joined run {run} within {:.1} s: start one agent per UAV \
                     (`agent --run {run} --endpoint <endpoint>`), or check that they reach the world's endpoint",
                    opts.join_timeout.as_secs_f64()
                );
            }
        }
    }
    info!("all {n} agents alive; starting the clock");
    bus.registry.lock().expect("registry lock").close();
    Ok(())
}

/// Exit code of the world process for a finished run: 0 on success, 1 otherwise.
pub fn exit_code(status: Status) -> i32 {
    match status {
        Status::Success => 0,
        Status::Deadlock | Status::Collision | Status::Timeout | Status::Aborted | Status::Livelock => 1,
    }
}
