//! The in-process engine (`launch run --engine inproc`): the world's tick and every UAV's
//! onboard logic in one process, on the same cores as the bus engine, in lockstep.
//!
//! Nothing is shared that the bus would not carry. Each UAV's agent is configured from the
//! join reply the world would send (encoded and decoded as on the wire); each tick, every
//! expected UAV's observation — already range-limited by the world's sensing, with the
//! claims of the UAVs in range — is encoded, decoded and handed to that UAV's
//! [`Onboard`], and its command is encoded, decoded, checked and offered to the clock
//! through the same functions the bus world uses ([`engine::arrival`],
//! [`engine::take_command`]). So each agent still knows only what it was sent, and the
//! run's `trajectory.csv`, `events.csv` and `summary.json` are the bus run's bytes, timing
//! fields aside (docs/running.md, "Engines").
//!
//! A lost agent (`--lose-agent UAV@TICK`) is what a killed agent process is to the bus world
//! in lockstep: at that tick it answers nothing and its liveliness ends, so the world's
//! failsafe takes its UAV over before the tick is integrated.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use swarm_agent::onboard::Onboard;
use swarm_common::intent::UavId;
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::{self, AgentConfig, AgentToWorld, JoinReply, Observation, WorldToAgent};
use swarm_common::run_folder;
use swarm_common::scenario::Scenario;
use swarm_common::summary::Summary;
use swarm_world::clock::{Clock, ClockMode};
use swarm_world::engine::{self, Arrival, Rejects, RunFiles, RunInfo, TickStats};
use swarm_world::record::RecordOptions;
use swarm_world::sim::{self, WorldSim};

use crate::faults::LoseAgent;

/// What an in-process run needs besides the scenario.
pub struct InprocOptions<'a> {
    pub scenario_path: &'a Path,
    pub out: &'a Path,
    pub run_id: RunId,
    pub record: RecordOptions,
    /// Write `trajectory.csv` (`--no-trajectory`: not).
    pub trajectory: bool,
    pub lose: &'a [LoseAgent],
    /// When the launcher started, for `startup_s`.
    pub launched_at: Instant,
    /// `--tick-timeout` [s]: what the bus world would wait for a command before it marks the
    /// agent silent (named in the event, as over the bus).
    pub tick_timeout: f64,
    /// Raised by Ctrl-C: the run ends as aborted, with its files written.
    pub interrupted: &'a AtomicBool,
    /// Called a few times a second with (sim time, UAVs arrived, UAVs).
    pub progress: &'a dyn Fn(f64, u32, u32),
    /// Called once with the live view's URL when it listens.
    pub live_view: &'a dyn Fn(&str),
    /// Threads for the agents' decisions and the world's per-UAV work (1: this thread only).
    /// The run's files are the same bytes for any number.
    pub threads: usize,
}

/// Below this many UAVs the in-process engine runs on one thread unless told otherwise: for a
/// small swarm the pool's hand-offs, several a tick, cost more than the work they share out
/// (docs/measured.md, "Threads").
pub const PARALLEL_FROM_UAVS: usize = 200;

/// The engine's threads when `--threads` is not given: one below [`PARALLEL_FROM_UAVS`] UAVs,
/// else one a core.
pub fn default_threads(uavs: usize, cores: usize) -> usize {
    if uavs < PARALLEL_FROM_UAVS {
        1
    } else {
        cores.max(1)
    }
}

/// The fewest agents one thread takes at a time: a decision costs microseconds, so smaller
/// shares would cost more to hand out than they save.
const AGENTS_PER_SHARE: usize = 16;

/// `work` in the engine's thread pool when it has one (its parallel parts then use the pool's
/// threads), else on this thread.
fn on<T: Send>(pool: &Option<rayon::ThreadPool>, work: impl FnOnce() -> T + Send) -> T {
    match pool {
        Some(pool) => pool.install(work),
        None => work(),
    }
}

/// The configuration the world's join reply gives agent `id`, through the wire's encoding.
fn joined(scenario: &Scenario, id: UavId) -> Result<AgentConfig> {
    let reply = JoinReply::Welcome(AgentConfig::for_uav(scenario, id, scenario.uavs[id as usize].start));
    match protocol::decode::<JoinReply>(&protocol::encode(&reply)) {
        Ok(JoinReply::Welcome(config)) => Ok(config),
        Ok(JoinReply::Refused { reason }) => bail!("UAV {id}: join refused: {reason}"),
        Err(e) => bail!("UAV {id}: the join reply does not decode: {e}"),
    }
}

/// Runs the scenario to its ending in this process and returns the summary it wrote.
pub async fn run(scenario: &Scenario, opts: InprocOptions<'_>) -> Result<Summary> {
    let n = scenario.uav_count();
    for lose in opts.lose {
        lose.check(n)?;
    }
    let text = std::fs::read_to_string(opts.scenario_path)
        .with_context(|| format!("reading scenario {}", opts.scenario_path.display()))?;
    run_folder::write_scenario(opts.out, &text)?;

    // One thread: everything on this one, as before threads existed. More: a pool of that many,
    // for the agents' decisions and the world's per-UAV work.
    let pool = match opts.threads {
        0 => bail!("--threads 0: give at least 1"),
        1 => None,
        t => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .thread_name(|i| format!("inproc-{i}"))
                .build()
                .context("starting the in-process engine's threads")?,
        ),
    };
    let agent = |id: UavId| joined(scenario, id).map(|c| Some(Onboard::new(c)));
    let mut agents: Vec<Option<Onboard>> = match &pool {
        Some(pool) => pool.install(|| (0..n as UavId).into_par_iter().map(agent).collect::<Result<_>>())?,
        None => (0..n as UavId).map(agent).collect::<Result<_>>()?,
    };
    let mut sim = match &pool {
        Some(pool) => pool.install(|| WorldSim::new_parallel(scenario)),
        None => WorldSim::new(scenario),
    };
    let mut clock = Clock::new(ClockMode::Lockstep, n);
    let mut files = RunFiles::start(scenario, opts.out, &opts.record, opts.trajectory).await?;
    if let Some(addr) = files.live_addr() {
        (opts.live_view)(&format!("ws://{addr}"));
    }
    let mut rejects = Rejects::default();
    let mut stats = TickStats::default();
    let limits = sim::command_limits(&scenario.vehicle);
    let startup_s = opts.launched_at.elapsed().as_secs_f64();
    let first_tick = Instant::now();
    let mut last_progress = Instant::now();

    while sim.ending().is_none() {
        if opts.interrupted.load(Ordering::SeqCst) {
            sim.abort("the run was interrupted (SIGINT/SIGTERM)".into());
            break;
        }
        let tick = sim.tick();
        let observations = on(&pool, || sim.observations());
        let started = Instant::now();
        let alive = |id: UavId, agents: &[Option<Onboard>]| agents[id as usize].is_some();
        let mut expected = engine::expected(&sim, |id| alive(id, &agents));
        // Agents lost at this tick answer nothing; then their liveliness ends.
        let lost: Vec<UavId> =
            opts.lose.iter().filter(|l| l.tick == tick && agents[l.uav as usize].is_some()).map(|l| l.uav).collect();
        for &id in &lost {
            agents[id as usize] = None;
        }
        // Every flying agent's answer, as the world would find it on the UAV's command key:
        // each agent reads only its own observation and changes only itself, and checking the
        // bytes that come back changes nothing, so they may run on any thread in any order.
        // Each thread encodes into one buffer of its own.
        let answer = |message: &mut Vec<u8>, id: usize, agent: &mut Option<Onboard>, obs: Observation, flies: bool| {
            let agent = agent.as_mut().filter(|_| flies)?;
            protocol::encode_into(&WorldToAgent::Observation(obs), message);
            let command = match protocol::decode::<WorldToAgent>(message) {
                Ok(WorldToAgent::Observation(obs)) if obs.id == id as UavId => agent.on_observation(&obs),
                other => return Some(Err(format!("UAV {id}: the observation does not come back as sent: {other:?}"))),
            };
            protocol::encode_into(&AgentToWorld::Command(command), message);
            Some(Ok(engine::arrival(message, Some(id as UavId), n, limits)))
        };
        let arrivals: Vec<Option<Result<Arrival, String>>> = match &pool {
            Some(pool) => pool.install(|| {
                agents
                    .par_iter_mut()
                    .zip(observations)
                    .zip(&expected)
                    .enumerate()
                    .with_min_len(AGENTS_PER_SHARE)
                    .map_init(Vec::new, |message, (id, ((agent, obs), &flies))| answer(message, id, agent, obs, flies))
                    .collect()
            }),
            None => {
                let mut message = Vec::new();
                agents
                    .iter_mut()
                    .zip(observations)
                    .zip(&expected)
                    .enumerate()
                    .map(|(id, ((agent, obs), &flies))| answer(&mut message, id, agent, obs, flies))
                    .collect()
            }
        };
        // The world takes them in id order, as the bus world takes them in arrival order.
        for arrival in arrivals.into_iter().flatten() {
            match arrival.map_err(anyhow::Error::msg)? {
                Arrival::Command(c) => {
                    engine::take_command(c, tick, &mut sim, &mut clock, &mut rejects);
                }
                Arrival::Rejected(reason) => rejects.count(reason),
                Arrival::Leave { .. } => {}
            }
        }
        for &id in &lost {
            sim.agent_lost(id);
        }
        if !lost.is_empty() {
            expected = engine::expected(&sim, |id| alive(id, &agents));
        }
        // An agent still pending has answered with a command the world refused and will not
        // answer this tick again: over the bus, its deadline passes.
        let pending = clock.pending(tick, &expected);
        if !pending.is_empty() {
            stats.late_commands += engine::deadline_missed(&pending, tick, opts.tick_timeout, &mut sim, &mut clock);
        }
        stats.rtts_us.push(started.elapsed().as_secs_f64() * 1e6);
        stats.late_commands += clock.late_at(tick, &expected);
        let rows = on(&pool, || sim.advance());
        files.tick(rows, &sim)?;
        if last_progress.elapsed() > Duration::from_millis(200) {
            last_progress = Instant::now();
            let arrived = sim.uav_summaries().iter().filter(|u| u.reached).count() as u32;
            (opts.progress)(sim.time(), arrived, n as u32);
        }
    }
    let wall_time_s = first_tick.elapsed().as_secs_f64();
    let info = RunInfo { run_id: opts.run_id.to_string(), clock: ClockMode::Lockstep, startup_s, wall_time_s };
    engine::finish(files, &mut sim, scenario, opts.out, &stats, rejects, info).await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_thread_below_the_threshold_and_every_core_from_it() {
        assert_eq!(default_threads(5, 2), 1);
        assert_eq!(default_threads(PARALLEL_FROM_UAVS - 1, 8), 1);
        assert_eq!(default_threads(PARALLEL_FROM_UAVS, 2), 2);
        assert_eq!(default_threads(1000, 3), 3);
        assert_eq!(default_threads(1000, 0), 1, "a machine that reports no cores still gets one thread");
    }
}
