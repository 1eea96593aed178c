//! The world process: loads a scenario, opens the bus, admits agents, runs the clock and
//! writes the run's files. The simulation itself is [`crate::sim::WorldSim`]; this file
//! only moves its inputs and outputs over zenoh.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use swarm_common::bus::{self, BusOptions};
use swarm_common::grid::Cell;
use swarm_common::intent::UavId;
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::{self, AgentConfig, AgentToWorld, Command, Hello, JoinReply, RunEnd, WorldToAgent};
use swarm_common::scenario::Scenario;
use swarm_common::summary::{Percentiles, Status, Summary};
use tokio::sync::mpsc;
use tracing::{info, warn};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;

use crate::output::{self, TrajectoryWriter};
use crate::record::{RecordOptions, Recorder};
use crate::registry::Registry;
use crate::sim::{self, WorldSim};

/// How the world's clock runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClockMode {
    /// Each tick waits for every live agent's command (with a deadline): reproducible.
    Lockstep,
    /// Ticks follow the wall clock, `speed` times real time; the latest command is applied.
    Realtime { speed: f64 },
}

#[derive(Debug, Clone)]
pub struct WorldOptions {
    pub scenario: PathBuf,
    pub out: PathBuf,
    pub run_id: RunId,
    pub bus: BusOptions,
    pub clock: ClockMode,
    /// Lockstep: how long one tick waits for every command before the run is aborted.
    pub tick_timeout: Duration,
    /// How long the world waits for all agents to join before it gives up.
    pub join_timeout: Duration,
    /// Unix time [s] at which the launcher started, for `startup_s`.
    pub launched_at: Option<f64>,
    /// Print progress as JSON lines on stdout (for `launch`).
    pub progress: bool,
    /// `run.mcap` and the live view.
    pub record: RecordOptions,
}

/// An event from the bus, funnelled into the clock loop.
enum BusEvent {
    Command(Command),
    Rejected(&'static str),
    Liveliness { id: UavId, alive: bool },
}

fn unix_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// Runs one world to the end of its scenario and returns the summary it wrote.
pub async fn run(opts: WorldOptions) -> Result<Summary> {
    let process_start = unix_now();
    let scenario = Scenario::load(&opts.scenario)?;
    // Credentials for another run are refused before anything is written.
    if let Some(bus::Secure::World(dir)) = &opts.bus.secure {
        swarm_common::secure::load_manifest(dir)?.check(dir, &opts.run_id, scenario.uav_count())?;
    }
    output::prepare_dir(&opts.out)?;
    let text = std::fs::read_to_string(&opts.scenario)
        .with_context(|| format!("reading scenario {}", opts.scenario.display()))?;
    output::write_scenario(&opts.out, &text)?;
    let n = scenario.uav_count();
    let run = opts.run_id.clone();

    let session = bus::open(bus::world_config(&opts.bus)?, "world").await?;
    let _alive = session.liveliness().declare_token(run.world_alive()).await.map_err(anyhow::Error::from_boxed)?;

    let registry = Arc::new(Mutex::new(Registry::new(n)));
    let (events_tx, mut events) = mpsc::unbounded_channel::<BusEvent>();

    // Joins, on the plain key or a UAV's own: answered from the registry, with the agent's
    // configuration.
    let queryable = session.declare_queryable(run.join_any()).await.map_err(anyhow::Error::from_boxed)?;
    let join_run = run.clone();
    let join_registry = registry.clone();
    let join_scenario = scenario.clone();
    let join_events = events_tx.clone();
    // Where each UAV is to be taken over from (its start cell until the clock runs, then the
    // cell its failsafe holds it at), updated by the clock loop.
    let resume_cells = Arc::new(Mutex::new(scenario.uavs.iter().map(|u| u.start).collect::<Vec<Cell>>()));
    let join_resume = resume_cells.clone();
    tokio::spawn(async move {
        while let Ok(query) = queryable.recv_async().await {
            let bytes = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
            let reply = match protocol::decode::<Hello>(&bytes) {
                Ok(hello) => match crate::registry::check_join_key(&join_run, query.key_expr().as_str(), &hello)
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
                },
                Err(e) => {
                    let _ = join_events.send(BusEvent::Rejected(e.reason()));
                    JoinReply::Refused { reason: format!("join request refused: {e}") }
                }
            };
            if let Err(e) = query.reply(query.key_expr().clone(), protocol::encode(&reply)).await {
                warn!("could not answer a join: {e}");
            }
        }
    });

    // Liveliness of the agents.
    let liveliness = session
        .liveliness()
        .declare_subscriber(run.uav_alive_all())
        .history(true)
        .await
        .map_err(anyhow::Error::from_boxed)?;
    let live_run = run.clone();
    let live_events = events_tx.clone();
    tokio::spawn(async move {
        while let Ok(sample) = liveliness.recv_async().await {
            if let Some(id) = live_run.uav_of_key(sample.key_expr().as_str()) {
                let alive = sample.kind() == SampleKind::Put;
                let _ = live_events.send(BusEvent::Liveliness { id, alive });
            }
        }
    });

    // Commands from every agent, checked in zenoh's delivery callback before they reach the
    // clock loop (one hop, no extra task).
    let cmd_run = run.clone();
    let limits = sim::command_limits(&scenario.vehicle);
    let cmd_events = events_tx.clone();
    let _commands = session
        .declare_subscriber(run.cmd_all())
        .callback(move |sample| {
            let key_id = cmd_run.uav_of_key(sample.key_expr().as_str());
            let event = match (protocol::decode::<AgentToWorld>(&sample.payload().to_bytes()), key_id) {
                (Ok(AgentToWorld::Command(c)), Some(id)) if c.id == id && (id as usize) < n => {
                    match crate::sim::check_command_within(&c, limits) {
                        Ok(()) => BusEvent::Command(c),
                        Err(reason) => BusEvent::Rejected(reason),
                    }
                }
                (Ok(AgentToWorld::Command(_)), _) => BusEvent::Rejected("id_mismatch"),
                (Ok(AgentToWorld::Leave { id, reason }), _) => {
                    info!(uav = id, %reason, "agent left");
                    return;
                }
                (Err(e), _) => BusEvent::Rejected(e.reason()),
            };
            let _ = cmd_events.send(event);
        })
        .await
        .map_err(anyhow::Error::from_boxed)?;

    let mut publishers = Vec::with_capacity(n);
    for id in 0..n as UavId {
        publishers.push(
            session
                .declare_publisher(run.obs(id))
                .congestion_control(CongestionControl::Block)
                .priority(Priority::RealTime)
                .express(true)
                .await
                .map_err(anyhow::Error::from_boxed)?,
        );
    }

    let mut rejected: BTreeMap<String, u64> = BTreeMap::new();
    // Counted always, logged at a limited rate: the 1st, 2nd, 4th, 8th … of each reason.
    let mut reject = |reason: &str| {
        let count = rejected.entry(reason.to_owned()).or_insert(0);
        *count += 1;
        if count.is_power_of_two() {
            warn!(reason, count = *count, "message dropped");
        }
    };

    // Readiness: every UAV has a live agent (its subscriber is declared before its token).
    let deadline = tokio::time::Instant::now() + opts.join_timeout;
    info!(run = %run, uavs = n, "waiting for agents");
    while registry.lock().expect("registry lock").alive_count() < n {
        match tokio::time::timeout_at(deadline, events.recv()).await {
            Ok(Some(BusEvent::Liveliness { id, alive })) => {
                registry.lock().expect("registry lock").liveliness(id, alive)
            }
            Ok(Some(BusEvent::Rejected(reason))) => reject(reason),
            Ok(Some(BusEvent::Command(_))) => {}
            Ok(None) => bail!("the bus tasks stopped before the agents joined"),
            Err(_) => {
                let alive = registry.lock().expect("registry lock").alive_count();
                bail!(
                    "only {alive} of {n} agents joined run {run} within {:.1} s: start one agent per UAV \
                     (`agent --run {run} --endpoint <endpoint>`), or check that they reach the world's endpoint",
                    opts.join_timeout.as_secs_f64()
                );
            }
        }
    }
    info!("all {n} agents alive; starting the clock");
    registry.lock().expect("registry lock").close();

    let mut sim = WorldSim::new(&scenario);
    let mut trajectory = TrajectoryWriter::create(&opts.out)?;
    let mut recorder = Recorder::start(&scenario, &opts.out, &opts.record).await?;
    let first_tick = Instant::now();
    let startup_s = unix_now() - opts.launched_at.unwrap_or(process_start);
    let mut rtts: Vec<f64> = Vec::new();
    let mut late_commands = 0u64;
    let mut last_progress = Instant::now();
    let tick_period = scenario.sim.tick_period();
    let mut realtime_ticker = match opts.clock {
        ClockMode::Realtime { speed } => {
            // The first tick is one period away: tick 0 integrates the commands that answer
            // its observations, not the default hover.
            let period = Duration::from_secs_f64(tick_period / speed);
            let mut t = tokio::time::interval_at(tokio::time::Instant::now() + period, period);
            t.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
            Some(t)
        }
        ClockMode::Lockstep => None,
    };
    let (stop_tx, mut stop) = tokio::sync::watch::channel(false);
    tokio::spawn(async move {
        shutdown_signal().await;
        let _ = stop_tx.send(true);
    });
    let interrupted = "the world was interrupted (SIGINT/SIGTERM)";
    // Lockstep: agents that missed a deadline, not waited for until they answer in time again.
    let mut silent = vec![false; n];

    while sim.ending().is_none() {
        if *stop.borrow() {
            sim.abort(interrupted.into());
            break;
        }
        let tick = sim.tick();
        let observations = sim.observations();
        let published = Instant::now();
        for (id, obs) in observations.iter().enumerate() {
            if registry.lock().expect("registry lock").is_alive(id as UavId) && !sim.in_failsafe(id as UavId)
                || sim.awaits_agent(id as UavId)
            {
                publishers[id]
                    .put(protocol::encode(&WorldToAgent::Observation(obs.clone())))
                    .await
                    .map_err(anyhow::Error::from_boxed)?;
            }
        }
        match realtime_ticker.as_mut() {
            None => {
                // Lockstep: wait for this tick's command from every live agent.
                let mut answered = vec![false; n];
                let tick_deadline = tokio::time::Instant::now() + opts.tick_timeout;
                let mut resend = tokio::time::interval_at(
                    tokio::time::Instant::now() + Duration::from_millis(100),
                    Duration::from_millis(100),
                );
                loop {
                    let pending: Vec<usize> = {
                        let reg = registry.lock().expect("registry lock");
                        (0..n)
                            .filter(|&i| {
                                let id = i as UavId;
                                !answered[i]
                                    && !silent[i]
                                    && reg.is_alive(id)
                                    && (!sim.in_failsafe(id) || sim.awaits_agent(id))
                            })
                            .collect()
                    };
                    if pending.is_empty() {
                        break;
                    }
                    tokio::select! {
                        event = events.recv() => match event {
                            Some(BusEvent::Command(c)) if c.tick == tick => {
                                let i = c.id as usize;
                                if answered[i] {
                                    reject(sim::reject::DUPLICATE);
                                } else {
                                    match sim.set_command(c) {
                                        Ok(()) => {
                                            answered[i] = true;
                                            silent[i] = false;
                                        }
                                        Err(reason) => {
                                            // A UAV the failsafe flies (or a faulted one) is not
                                            // waited for; after a command beyond the limits the
                                            // world keeps waiting for a valid one.
                                            answered[i] = reason != sim::reject::BEYOND_LIMITS;
                                            reject(reason);
                                        }
                                    }
                                }
                            }
                            Some(BusEvent::Command(c)) if c.tick < tick => reject("stale_tick"),
                            Some(BusEvent::Command(_)) => reject("future_tick"),
                            Some(BusEvent::Rejected(reason)) => reject(reason),
                            Some(BusEvent::Liveliness { id, alive }) => liveliness_changed(&registry, &mut sim, id, alive),
                            None => bail!("the bus tasks stopped"),
                        },
                        _ = resend.tick() => {
                            // An observation published before the agent's subscription had
                            // propagated is lost; publishing it again is harmless because an
                            // agent answers a repeated tick with the same command.
                            for &i in &pending {
                                publishers[i].put(protocol::encode(&WorldToAgent::Observation(observations[i].clone())))
                                    .await.map_err(anyhow::Error::from_boxed)?;
                            }
                        }
                        _ = tokio::time::sleep_until(tick_deadline) => {
                            // An agent that is alive but silent (hung, stopped): the world stops
                            // waiting for it, holds its last command, and its failsafe takes
                            // over after [failsafe] loss_timeout of sim time. It is waited for
                            // again once it answers a tick in time.
                            late_commands += pending.len() as u64;
                            for &i in &pending {
                                warn!(uav = i, tick, "no command within the lockstep deadline; not waiting for it");
                                silent[i] = true;
                                sim.agent_silent(i as UavId, opts.tick_timeout.as_secs_f64());
                            }
                            break;
                        }
                        _ = stop.changed() => {
                            sim.abort(interrupted.into());
                            break;
                        }
                    }
                }
                rtts.push(published.elapsed().as_secs_f64() * 1e6);
            }
            Some(ticker) => {
                // Real time: apply whatever arrives until the next wall-clock tick.
                let mut answered_at = None;
                loop {
                    tokio::select! {
                        event = events.recv() => match event {
                            Some(BusEvent::Command(c)) => {
                                let held = sim.command(c.id).map(|held| held.tick);
                                if c.tick > tick {
                                    reject("future_tick")
                                } else if held == Some(c.tick) && !sim.awaits_agent(c.id) {
                                    reject(sim::reject::DUPLICATE)
                                } else if held.is_none_or(|h| c.tick > h) || sim.awaits_agent(c.id) {
                                    if let Err(reason) = sim.set_command(c) {
                                        reject(reason)
                                    }
                                } else {
                                    reject("stale_tick")
                                }
                                if answered_at.is_none() && all_answered(&sim, &registry, tick) {
                                    answered_at = Some(published.elapsed());
                                }
                            }
                            Some(BusEvent::Rejected(reason)) => reject(reason),
                            Some(BusEvent::Liveliness { id, alive }) => liveliness_changed(&registry, &mut sim, id, alive),
                            None => bail!("the bus tasks stopped"),
                        },
                        _ = ticker.tick() => break,
                        _ = stop.changed() => {
                            sim.abort(interrupted.into());
                            break;
                        }
                    }
                }
                let reg = registry.lock().expect("registry lock");
                late_commands += (0..n as UavId)
                    .filter(|&i| reg.is_alive(i) && !sim.in_failsafe(i) && sim.command(i).is_none_or(|c| c.tick < tick))
                    .count() as u64;
                if let Some(rtt) = answered_at {
                    rtts.push(rtt.as_secs_f64() * 1e6);
                }
            }
        }
        if sim.ending().is_some() {
            break;
        }
        let rows = sim.advance();
        trajectory.write(&rows)?;
        recorder.tick(&rows, &sim)?;
        {
            let mut resume = resume_cells.lock().expect("resume lock");
            for (id, cell) in resume.iter_mut().enumerate() {
                *cell = sim.resume_cell(id as UavId);
            }
        }
        if opts.progress && last_progress.elapsed() > Duration::from_millis(200) {
            last_progress = Instant::now();
            let arrived = sim.uav_summaries().iter().filter(|u| u.reached).count();
            println!(
                "{{\"progress\":{{\"sim_time_s\":{},\"max_time_s\":{},\"arrived\":{arrived},\"uavs\":{n}}}}}",
                sim.time(),
                scenario.sim.max_time
            );
        }
    }

    let ending = sim.ending().cloned().expect("the loop ends with an ending");
    for (id, publisher) in publishers.iter().enumerate() {
        let end = WorldToAgent::End(RunEnd { tick: sim.tick(), status: ending.status.as_str().into() });
        if let Err(e) = publisher.put(protocol::encode(&end)).await {
            warn!(uav = id, "could not tell the agent the run ended: {e}");
        }
    }
    // Let the agents leave before the session closes, so their goodbyes find a subscriber.
    let leave_deadline = tokio::time::Instant::now() + Duration::from_secs(2);
    while registry.lock().expect("registry lock").alive_count() > 0 {
        match tokio::time::timeout_at(leave_deadline, events.recv()).await {
            Ok(Some(BusEvent::Liveliness { id, alive })) => {
                registry.lock().expect("registry lock").liveliness(id, alive)
            }
            Ok(Some(_)) => {}
            Ok(None) | Err(_) => break,
        }
    }
    trajectory.finish()?;
    recorder.finish().await?;
    output::write_events(&opts.out, sim.events())?;
    let summary = Summary {
        status: ending.status,
        scenario: scenario.name.clone(),
        seed: scenario.seed,
        sim_time_s: sim.time(),
        wall_time_s: first_tick.elapsed().as_secs_f64(),
        startup_s,
        ticks: sim.tick(),
        collisions: sim.collisions().to_vec(),
        min_separation_m: sim.min_separation(),
        tick_rtt_us: Percentiles::of(&mut rtts),
        uavs: sim.uav_summaries(),
        reason: ending.reason.clone(),
        run_id: run.to_string(),
        clock: match opts.clock {
            ClockMode::Lockstep => "lockstep".into(),
            ClockMode::Realtime { .. } => "realtime".into(),
        },
        late_commands,
        rejected_messages: rejected,
        faults: sim.faults(),
    };
    output::write_summary(&opts.out, &summary)?;
    info!(status = %summary.status, reason = %summary.reason, "run ended");
    // The run is over and its files are written: a session that cannot close cleanly (an
    // agent cut off from the network still holds a transport) is worth a warning, not a failure.
    if let Err(e) = session.close().await {
        warn!("closing the zenoh session: {e}");
    }
    Ok(summary)
}

/// Records a liveliness change during the run: a lost agent's UAV is taken over by the
/// failsafe; a token that appears for a UAV the failsafe flies is a rejoined agent.
fn liveliness_changed(registry: &Mutex<Registry>, sim: &mut WorldSim, id: UavId, alive: bool) {
    let was_alive = registry.lock().expect("registry lock").is_alive(id);
    registry.lock().expect("registry lock").liveliness(id, alive);
    if (id as usize) >= sim.uav_count() {
        return;
    }
    match (was_alive, alive) {
        (true, false) => {
            warn!(uav = id, "agent lost; the failsafe takes over");
            sim.agent_lost(id);
        }
        (false, true) if sim.in_failsafe(id) => {
            info!(uav = id, "agent rejoined");
            sim.agent_rejoined(id);
        }
        _ => {}
    }
}

/// True when every live agent's command for `tick` has arrived.
fn all_answered(sim: &WorldSim, registry: &Mutex<Registry>, tick: u64) -> bool {
    let reg = registry.lock().expect("registry lock");
    (0..sim.uav_count() as UavId).all(|i| !reg.is_alive(i) || sim.command(i).is_some_and(|c| c.tick == tick))
}

async fn shutdown_signal() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        let mut term =
            tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).expect("SIGTERM handler");
        tokio::select! {
            _ = ctrl_c => {}
            _ = term.recv() => {}
        }
    }
    #[cfg(not(unix))]
    let _ = ctrl_c.await;
}

/// Exit code of the world process for a finished run: 0 on success, 1 otherwise.
pub fn exit_code(status: Status) -> i32 {
    match status {
        Status::Success => 0,
        Status::Deadlock | Status::Collision | Status::Timeout | Status::Aborted => 1,
    }
}
