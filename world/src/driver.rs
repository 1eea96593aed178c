//! The tick driver: the one loop that runs a world, whichever engine carries its messages.
//!
//! Each tick it publishes the observations, takes commands until the clock has what it waits
//! for or the tick deadline passes, integrates, writes the tick's rows and reports progress;
//! at the end it tells the agents and writes the run's files. How messages travel is a
//! [`Transport`]: the bus world's zenoh session ([`crate::runtime`]) or the in-process agents
//! of `launch run --engine inproc`. The clock's rules are [`crate::clock`]; what a command or a
//! missed deadline does is [`crate::engine`].

use std::future::Future;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::Result;
use swarm_common::intent::UavId;
use swarm_common::protocol::report::WorldReport;
use swarm_common::protocol::{Command, Observation};
use swarm_common::scenario::Scenario;
use swarm_common::summary::{Reject, Status, Summary};
use tokio::sync::watch;
use tracing::{info, warn};

use crate::clock::{Clock, ClockMode};
use crate::engine::{self, Rejects, RunFiles, RunInfo, TickStats};
use crate::record::RecordOptions;
use crate::sim::WorldSim;

/// What reaches the world from the agents' side during a tick.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A command, checked on arrival ([`engine::arrival`]).
    Command(Command),
    /// A message refused on arrival, counted in `summary.json` `rejected_messages`.
    Rejected(Reject),
    /// The agent of this UAV is gone (its liveliness ended).
    Lost(UavId),
    /// An agent is alive again for this UAV (a rejoin, if the failsafe flies it).
    Alive(UavId),
}

/// How a tick's messages travel between the world and the agents.
pub trait Transport {
    /// Whether UAV `id` has a live agent.
    fn is_alive(&self, id: UavId) -> bool;

    /// Sends the observations of `tick` to every UAV whose entry in `to` is true.
    fn publish(
        &mut self,
        tick: u64,
        observations: Vec<Observation>,
        to: &[bool],
    ) -> impl Future<Output = Result<()>> + Send;

    /// An event that has already arrived, without waiting.
    fn ready(&mut self) -> Option<Event>;

    /// Waits for the next event, sending this tick's observation again now and then to the
    /// UAVs in `pending` (a lost one is never answered). `None`: nothing more will arrive in
    /// this tick, so the agents still pending have missed its deadline.
    fn next(&mut self, pending: &[usize]) -> impl Future<Output = Result<Option<Event>>> + Send;

    /// The tick was integrated.
    fn integrated(&mut self, _sim: &WorldSim) {}

    /// Tells the agents the run ended with `status`; returns the messages refused on arrival
    /// that the transport counted itself.
    fn end(&mut self, sim: &WorldSim, status: Status, clock: &Clock) -> impl Future<Output = Rejects> + Send;
}

/// Everything a run needs besides its transport and its simulation.
pub struct Drive<'a> {
    pub scenario: &'a Scenario,
    /// The run folder.
    pub out: &'a Path,
    pub record: &'a RecordOptions,
    /// Write `trajectory.csv`.
    pub trajectory: bool,
    pub clock: ClockMode,
    /// How long a tick waits for an agent's command before that agent is marked silent.
    pub tick_timeout: Duration,
    pub run_id: String,
    /// When the run was launched, for `startup_s`.
    pub launched: Instant,
    /// Raised to end the run as aborted, with its files written.
    pub stop: watch::Receiver<bool>,
    /// Where the live view's address and the progress lines go.
    pub report: &'a (dyn Fn(WorldReport) + Sync),
    /// Threads for the world's per-UAV work (observations, integration); `None`: this one.
    pub pool: Option<&'a rayon::ThreadPool>,
}

/// Why a run stopped early on a raised stop.
const INTERRUPTED: &str = "the run was interrupted (SIGINT/SIGTERM)";

/// How often the progress line goes out.
const PROGRESS_EVERY: Duration = Duration::from_millis(200);

/// Runs `sim` to its ending over `transport`, writes the run's files and returns the summary.
pub async fn drive<T: Transport + Send>(transport: &mut T, mut sim: WorldSim, d: Drive<'_>) -> Result<Summary> {
    let mut files = RunFiles::start(d.scenario, d.out, d.record, d.trajectory).await?;
    if let Some(addr) = files.live_addr() {
        (d.report)(WorldReport::LiveView { url: format!("ws://{addr}") });
    }
    let startup_s = d.launched.elapsed().as_secs_f64();
    let first_tick = Instant::now();
    let mut tick =
        Tick { sim: &mut sim, clock: Clock::new(d.clock, d.scenario.uav_count()), rejects: Rejects::default() };
    let stats = tick.run(transport, &mut files, &d).await?;
    let wall_time_s = first_tick.elapsed().as_secs_f64();

    let Tick { clock, mut rejects, .. } = tick;
    let status = sim.ending().map(|e| e.status).expect("the loop ends with an ending");
    rejects.merge(&transport.end(&sim, status, &clock).await);
    let info = RunInfo { run_id: d.run_id, clock: d.clock, startup_s, wall_time_s };
    engine::finish(files, &mut sim, d.scenario, d.out, &stats, rejects, info).await
}

/// `work` on the pool's threads when there is a pool, else on this thread.
fn on<T: Send>(pool: Option<&rayon::ThreadPool>, work: impl FnOnce() -> T + Send) -> T {
    match pool {
        Some(pool) => pool.install(work),
        None => work(),
    }
}

/// Real time: the ticker of the tick's period. The first tick is one period away: tick 0
/// integrates the commands that answer its observations, not the default hover.
fn realtime_ticker(d: &Drive<'_>) -> Option<tokio::time::Interval> {
    let ClockMode::Realtime { speed } = d.clock else { return None };
    let period = Duration::from_secs_f64(d.scenario.sim.tick_period() / speed);
    let mut ticker = tokio::time::interval_at(tokio::time::Instant::now() + period, period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    Some(ticker)
}

/// What the loop changes as it goes.
struct Tick<'s> {
    sim: &'s mut WorldSim,
    clock: Clock,
    rejects: Rejects,
}

impl Tick<'_> {
    /// Ticks until the simulation reaches an ending (or the stop is raised: aborted).
    async fn run<T: Transport + Send>(
        &mut self,
        transport: &mut T,
        files: &mut RunFiles,
        d: &Drive<'_>,
    ) -> Result<TickStats> {
        let mut stop = d.stop.clone();
        let mut stats = TickStats::default();
        let mut last_progress = Instant::now();
        let mut ticker = realtime_ticker(d);
        while self.sim.ending().is_none() {
            if *stop.borrow() {
                self.sim.abort(INTERRUPTED.into());
                break;
            }
            let tick = self.sim.tick();
            let observations = on(d.pool, || self.sim.observations());
            let published = Instant::now();
            let mut expected = self.expected(transport);
            transport.publish(tick, observations, &expected).await?;
            while let Some(event) = transport.ready() {
                if self.on_event(event, tick) {
                    expected = self.expected(transport);
                }
            }
            // Real time: take what arrives until the wall clock reaches the tick's end.
            let answered_at = match ticker.as_mut() {
                Some(ticker) => {
                    self.until_tick_end(transport, tick, &mut expected, ticker, &mut stop, published).await?
                }
                None => None,
            };
            // Both clocks: wait for the agents the clock still waits for, up to the deadline.
            let waiting_since = Instant::now();
            let waited = self.wait(transport, tick, &mut expected, &mut stop, d.tick_timeout, &mut stats).await?;
            if self.sim.ending().is_some() {
                break;
            }
            match ticker.as_mut() {
                None => stats.rtts_us.push(published.elapsed().as_secs_f64() * 1e6),
                Some(ticker) => {
                    if waited {
                        // The run fell behind the wall clock: the next tick is a period from now,
                        // so the achieved speed drops instead of ticks bunching up.
                        stats.clock_wait += waiting_since.elapsed();
                        ticker.reset();
                    }
                    let answered =
                        answered_at.or_else(|| self.clock.all_answered(tick, &expected).then(|| published.elapsed()));
                    stats.rtts_us.extend(answered.map(|rtt| rtt.as_secs_f64() * 1e6));
                }
            }
            stats.late_commands += self.clock.late_at(tick, &expected);
            let rows = on(d.pool, || self.sim.advance());
            files.tick(rows, self.sim)?;
            transport.integrated(self.sim);
            if last_progress.elapsed() > PROGRESS_EVERY {
                last_progress = Instant::now();
                (d.report)(self.progress(d.scenario));
            }
        }
        Ok(stats)
    }

    /// Real time: takes events until `ticker` says the tick's period is over (or the stop is
    /// raised). Returns how long after `published` every expected agent had answered, if all had.
    async fn until_tick_end<T: Transport + Send>(
        &mut self,
        transport: &mut T,
        tick: u64,
        expected: &mut Vec<bool>,
        ticker: &mut tokio::time::Interval,
        stop: &mut watch::Receiver<bool>,
        published: Instant,
    ) -> Result<Option<Duration>> {
        let mut answered_at = None;
        loop {
            if answered_at.is_none() && self.clock.all_answered(tick, expected) {
                answered_at = Some(published.elapsed());
            }
            tokio::select! {
                event = transport.next(&[]) => match event? {
                    Some(event) => if self.on_event(event, tick) {
                        *expected = self.expected(transport);
                    },
                    None => {
                        ticker.tick().await;
                        return Ok(answered_at);
                    }
                },
                _ = ticker.tick() => return Ok(answered_at),
                _ = stop.changed() => return Ok(answered_at),
            }
        }
    }

    /// Takes events until the clock waits for no expected agent or the deadline passes (the
    /// agents still pending are then marked silent). Returns whether it waited at all.
    async fn wait<T: Transport + Send>(
        &mut self,
        transport: &mut T,
        tick: u64,
        expected: &mut Vec<bool>,
        stop: &mut watch::Receiver<bool>,
        timeout: Duration,
        stats: &mut TickStats,
    ) -> Result<bool> {
        let deadline = tokio::time::Instant::now() + timeout;
        let mut waited = false;
        loop {
            if *stop.borrow() {
                self.sim.abort(INTERRUPTED.into());
                return Ok(waited);
            }
            let pending = self.clock.pending(tick, expected);
            if pending.is_empty() {
                return Ok(waited);
            }
            waited = true;
            tokio::select! {
                event = transport.next(&pending) => match event? {
                    Some(event) => if self.on_event(event, tick) {
                        *expected = self.expected(transport);
                    },
                    None => {
                        stats.late_commands += self.deadline_missed(&pending, tick, timeout);
                        return Ok(waited);
                    }
                },
                _ = tokio::time::sleep_until(deadline) => {
                    // Alive but silent (hung, stopped, or far too slow): not waited for until
                    // it answers in time again; its last command is held and its failsafe
                    // takes over after [failsafe] loss_timeout of sim time.
                    stats.late_commands += self.deadline_missed(&pending, tick, timeout);
                    return Ok(waited);
                }
                _ = stop.changed() => {}
            }
        }
    }

    fn deadline_missed(&mut self, pending: &[usize], tick: u64, timeout: Duration) -> u64 {
        engine::deadline_missed(pending, tick, timeout.as_secs_f64(), self.sim, &mut self.clock)
    }

    /// Which UAVs have an agent whose commands fly them: worked out once a tick, and again only
    /// after an event that can change it.
    fn expected<T: Transport>(&self, transport: &T) -> Vec<bool> {
        engine::expected(self.sim, |id| transport.is_alive(id))
    }

    /// One event during a tick: a command offered to the clock (and, if it applies, to the
    /// simulation), a rejection counted, or an agent lost or back. Returns true when the event
    /// may have changed which UAVs an agent flies (a loss, a rejoin, a rejoined agent's first
    /// command taking back from the failsafe).
    fn on_event(&mut self, event: Event, tick: u64) -> bool {
        match event {
            Event::Command(c) => engine::take_command(c, tick, self.sim, &mut self.clock, &mut self.rejects),
            Event::Rejected(reason) => {
                self.rejects.count(reason);
                false
            }
            Event::Lost(id) if (id as usize) < self.sim.uav_count() => {
                warn!(uav = id, "agent lost; the failsafe takes over");
                self.sim.agent_lost(id);
                true
            }
            Event::Alive(id) if (id as usize) < self.sim.uav_count() => {
                if self.sim.in_failsafe(id) {
                    info!(uav = id, "agent rejoined");
                    self.sim.agent_rejoined(id);
                }
                true
            }
            Event::Lost(_) | Event::Alive(_) => false,
        }
    }

    fn progress(&self, scenario: &Scenario) -> WorldReport {
        let n = self.sim.uav_count() as u32;
        let arrived = self.sim.uav_summaries().iter().filter(|u| u.reached).count() as u32;
        WorldReport::Progress { sim_time_s: self.sim.time(), max_time_s: scenario.sim.max_time, arrived, uavs: n }
    }
}
