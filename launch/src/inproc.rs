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
//!
//! The ticks are the world's own driver ([`driver::drive`]); this file is the agents' side of
//! it ([`Agents`], its [`Transport`]) and the set-up.

use std::collections::VecDeque;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use swarm_agent::onboard::Onboard;
use swarm_common::intent::UavId;
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::report::WorldReport;
use swarm_common::protocol::{self, AgentConfig, AgentToWorld, JoinReply, Observation, WorldToAgent};
use swarm_common::run_folder;
use swarm_common::scenario::Scenario;
use swarm_common::summary::{Status, Summary};
use swarm_world::clock::{Clock, ClockMode};
use swarm_world::driver::{self, Drive, Event, Transport};
use swarm_world::engine::{self, Arrival, Rejects};
use swarm_world::record::RecordOptions;
use swarm_world::sim::{self, WorldSim};
use tokio::sync::watch;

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
    /// `--tick-timeout`: what the bus world would wait for a command before it marks the
    /// agent silent (named in the event, as over the bus).
    pub tick_timeout: Duration,
    /// Raised by Ctrl-C: the run ends as aborted, with its files written.
    pub stop: watch::Receiver<bool>,
    /// Where the live view's address and the progress lines go.
    pub report: &'a (dyn Fn(WorldReport) + Sync),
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

    // One thread: everything on this one. More: a pool of that many, for the agents'
    // decisions and the world's per-UAV work.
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
    let agents: Vec<Option<Onboard>> = match &pool {
        Some(pool) => pool.install(|| (0..n as UavId).into_par_iter().map(agent).collect::<Result<_>>())?,
        None => (0..n as UavId).map(agent).collect::<Result<_>>()?,
    };
    let sim = match &pool {
        Some(pool) => pool.install(|| WorldSim::new_parallel(scenario)),
        None => WorldSim::new(scenario),
    };
    let mut agents = Agents {
        agents,
        lose: opts.lose,
        pool: pool.as_ref(),
        limits: sim::command_limits(&scenario.vehicle),
        arrived: VecDeque::new(),
    };
    let drive = Drive {
        scenario,
        out: opts.out,
        record: &opts.record,
        trajectory: opts.trajectory,
        clock: ClockMode::Lockstep,
        tick_timeout: opts.tick_timeout,
        run_id: opts.run_id.to_string(),
        launched: opts.launched_at,
        stop: opts.stop,
        report: opts.report,
        pool: pool.as_ref(),
    };
    driver::drive(&mut agents, sim, drive).await
}

/// Every UAV's onboard logic, answering the observations handed to it.
struct Agents<'a> {
    /// `None` once the agent is lost.
    agents: Vec<Option<Onboard>>,
    lose: &'a [LoseAgent],
    pool: Option<&'a rayon::ThreadPool>,
    limits: (f64, f64),
    /// The tick's answers, in id order, then the losses.
    arrived: VecDeque<Event>,
}

impl Transport for Agents<'_> {
    fn is_alive(&self, id: UavId) -> bool {
        self.agents[id as usize].is_some()
    }

    async fn publish(&mut self, tick: u64, observations: Vec<Observation>, to: &[bool]) -> Result<()> {
        let n = self.agents.len();
        // Agents lost at this tick answer nothing; then their liveliness ends.
        let lost: Vec<UavId> = self
            .lose
            .iter()
            .filter(|l| l.tick == tick && self.agents[l.uav as usize].is_some())
            .map(|l| l.uav)
            .collect();
        for &id in &lost {
            self.agents[id as usize] = None;
        }
        let limits = self.limits;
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
        let arrivals: Vec<Option<Result<Arrival, String>>> = match self.pool {
            Some(pool) => pool.install(|| {
                self.agents
                    .par_iter_mut()
                    .zip(observations)
                    .zip(to)
                    .enumerate()
                    .with_min_len(AGENTS_PER_SHARE)
                    .map_init(Vec::new, |message, (id, ((agent, obs), &flies))| answer(message, id, agent, obs, flies))
                    .collect()
            }),
            None => {
                let mut message = Vec::new();
                self.agents
                    .iter_mut()
                    .zip(observations)
                    .zip(to)
                    .enumerate()
                    .map(|(id, ((agent, obs), &flies))| answer(&mut message, id, agent, obs, flies))
                    .collect()
            }
        };
        // The world takes them in id order, as the bus world takes them in arrival order.
        for arrival in arrivals.into_iter().flatten() {
            match arrival.map_err(anyhow::Error::msg)? {
                Arrival::Command(c) => self.arrived.push_back(Event::Command(c)),
                Arrival::Rejected(reason) => self.arrived.push_back(Event::Rejected(reason)),
                Arrival::Leave { .. } => {}
            }
        }
        self.arrived.extend(lost.into_iter().map(Event::Lost));
        Ok(())
    }

    fn ready(&mut self) -> Option<Event> {
        self.arrived.pop_front()
    }

    /// Every answer is in once published: an agent still pending has answered with a command
    /// the world refused and will not answer this tick again (over the bus, its deadline passes).
    async fn next(&mut self, _pending: &[usize]) -> Result<Option<Event>> {
        Ok(self.arrived.pop_front())
    }

    async fn end(&mut self, _sim: &WorldSim, _status: Status, _clock: &Clock) -> Rejects {
        Rejects::default()
    }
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
