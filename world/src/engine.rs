//! What every engine does the same way, so that a run gives the same files whichever engine
//! ran it: the bus world ([`crate::runtime`], one agent process per UAV over zenoh) and the
//! in-process engine (`launch run --engine inproc`, every agent's onboard logic in one
//! process). Both hand each command to [`take_command`] (the clock's verdict, then the
//! simulation's), write the run's files through [`RunFiles`] and build `summary.json` with
//! [`finish`]. What differs between them is only how messages travel and how long they take.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use anyhow::Result;
use swarm_common::intent::UavId;
use swarm_common::protocol::{self, AgentToWorld, Command};
use swarm_common::run_folder::{self, FlownPath, TrajectoryWriter};
use swarm_common::scenario::Scenario;
use swarm_common::summary::{Percentiles, Reject, Summary, UavSummary};
use tracing::warn;

use crate::clock::{Clock, ClockMode, Offer};
use crate::record::{LiveAddr, RecordOptions, Recorder};
use crate::sim::{self, TrajectoryRow, WorldSim};

/// Messages dropped, by reason (`summary.json` `rejected_messages`): counted always, logged
/// at a limited rate (the 1st, 2nd, 4th, 8th … of each reason).
#[derive(Debug, Default)]
pub struct Rejects {
    pub counts: BTreeMap<Reject, u64>,
}

impl Rejects {
    /// Adds `other`'s counts to these (logging nothing more).
    pub fn merge(&mut self, other: &Rejects) {
        for (&reason, &n) in &other.counts {
            *self.counts.entry(reason).or_insert(0) += n;
        }
    }

    pub fn count(&mut self, reason: Reject) {
        let count = self.counts.entry(reason).or_insert(0);
        *count += 1;
        if count.is_power_of_two() {
            warn!(%reason, count = *count, "message dropped");
        }
    }
}

/// What a message on a UAV's command key carries, once checked.
#[derive(Debug, Clone, PartialEq)]
pub enum Arrival {
    /// A finite command within the vehicle's limits, from the UAV whose key it came on.
    Command(Command),
    /// Dropped, for this reason (`summary.json` `rejected_messages`).
    Rejected(Reject),
    /// The agent says goodbye.
    Leave { id: UavId, reason: String },
}

/// Decodes and checks the bytes that arrived on the command key of `key_id` (`None`: a key of
/// no UAV of this run): a command must come from the UAV whose key it uses, for one of the
/// `uavs` of the run, finite and within `limits` ([`sim::command_limits`]).
pub fn arrival(bytes: &[u8], key_id: Option<UavId>, uavs: usize, limits: (f64, f64)) -> Arrival {
    match (protocol::decode::<AgentToWorld>(bytes), key_id) {
        (Ok(AgentToWorld::Command(c)), Some(id)) if c.id == id && (id as usize) < uavs => {
            match sim::check_command_within(&c, limits) {
                Ok(()) => Arrival::Command(c),
                Err(reason) => Arrival::Rejected(reason),
            }
        }
        (Ok(AgentToWorld::Command(_)), _) => Arrival::Rejected(Reject::IdMismatch),
        (Ok(AgentToWorld::Leave { id, reason }), _) => Arrival::Leave { id, reason },
        (Err(e), _) => Arrival::Rejected(e.reason()),
    }
}

/// A command that arrived while the world is at `tick`, already checked to be one of this
/// run's UAVs' and finite: offered to the clock and, if it applies, to the simulation.
/// Returns true when it may have changed which UAVs an agent flies (a rejoined agent's first
/// command takes back from the failsafe).
pub fn take_command(c: Command, tick: u64, sim: &mut WorldSim, clock: &mut Clock, rejects: &mut Rejects) -> bool {
    let (i, command_tick) = (c.id as usize, c.tick);
    let awaited = sim.awaits_agent(c.id);
    match clock.offer(tick, i, command_tick, awaited) {
        Offer::Apply => match sim.set_command(c) {
            Ok(()) => clock.answered(tick, i, command_tick),
            Err(reason) => {
                // A UAV the failsafe flies (or a faulted one) is not waited for; after a command
                // beyond the limits the clock waits for a valid one.
                if reason != Reject::BeyondLimits {
                    clock.answered(tick, i, command_tick);
                }
                rejects.count(reason);
            }
        },
        refused => rejects.count(refused.reason().expect("a refused offer has a reason")),
    }
    awaited
}

/// Which UAVs a tick waits for: those whose agent is alive and not replaced by the failsafe,
/// and those whose failsafe waits for a rejoined agent's first command.
pub fn expected(sim: &WorldSim, alive: impl Fn(UavId) -> bool) -> Vec<bool> {
    (0..sim.uav_count() as UavId).map(|id| alive(id) && !sim.in_failsafe(id) || sim.awaits_agent(id)).collect()
}

/// The agents `pending` missed the tick deadline: counted late, marked silent in the clock,
/// and reported to the simulation (their last command is held; the failsafe takes over after
/// `[failsafe] loss_timeout`).
pub fn deadline_missed(pending: &[usize], tick: u64, deadline_s: f64, sim: &mut WorldSim, clock: &mut Clock) -> u64 {
    for &i in pending {
        warn!(uav = i, tick, "no command within the tick deadline; not waiting for it");
        sim.agent_silent(i as UavId, deadline_s);
    }
    clock.deadline_missed(pending);
    pending.len() as u64
}

/// The files written tick by tick: `trajectory.csv` and the recording (`run.mcap`, live view),
/// and the distance flown along the rows written.
pub struct RunFiles {
    /// None when the run writes no `trajectory.csv` (an in-process batch's screening).
    trajectory: Option<TrajectoryWriter>,
    /// `estimates.csv`, when `[estimate] record` asks for it.
    estimates: Option<TrajectoryWriter>,
    recorder: Recorder,
    flown: FlownPath,
}

impl RunFiles {
    /// Starts the recording, and `trajectory.csv` if `trajectory`.
    pub async fn start(scenario: &Scenario, out: &Path, record: &RecordOptions, trajectory: bool) -> Result<Self> {
        Ok(Self {
            trajectory: if trajectory { Some(TrajectoryWriter::create(out)?) } else { None },
            estimates: match &scenario.estimate {
                Some(e) if e.record => Some(TrajectoryWriter::create_estimates(out)?),
                _ => None,
            },
            recorder: Recorder::start(scenario, out, record).await?,
            flown: FlownPath::default(),
        })
    }

    /// Where the live view listens, with its real port.
    pub fn live_addr(&self) -> Option<&LiveAddr> {
        self.recorder.live_addr()
    }

    /// The rows of a tick just integrated: recorded, then handed to the trajectory writer's
    /// thread as they are (not copied).
    pub fn tick(&mut self, rows: Vec<TrajectoryRow>, sim: &WorldSim) -> Result<()> {
        self.recorder.tick(&rows, sim)?;
        self.flown.add(&rows);
        if let Some(writer) = &mut self.estimates {
            writer.write(sim.estimate_rows(&rows))?;
        }
        match &mut self.trajectory {
            Some(writer) => Ok(writer.write(rows)?),
            None => Ok(()),
        }
    }
}

/// What the tick loop measured, for the summary.
#[derive(Debug, Default)]
pub struct TickStats {
    /// Per tick, from the observations going out to the last awaited command taken [µs].
    pub rtts_us: Vec<f64>,
    pub late_commands: u64,
    /// Real time: how long ticks waited for agents beyond their period.
    pub clock_wait: Duration,
}

/// How the run was run, for the summary.
#[derive(Debug, Clone)]
pub struct RunInfo {
    pub run_id: String,
    pub clock: ClockMode,
    /// From the launcher's start (or the process's) to the first tick [s].
    pub startup_s: f64,
    /// From the first tick to the ending [s].
    pub wall_time_s: f64,
}

/// Ends a run whose simulation has an ending: writes the final trajectory rows, closes
/// `trajectory.csv` and the recording, writes `events.csv` and `summary.json`, and returns
/// the summary.
pub async fn finish(
    mut files: RunFiles,
    sim: &mut WorldSim,
    scenario: &Scenario,
    out: &Path,
    stats: &TickStats,
    rejects: Rejects,
    info: RunInfo,
) -> Result<Summary> {
    let ending = sim.ending().cloned().expect("a finished run has an ending");
    let last = sim.final_rows();
    files.flown.add(&last);
    if let Some(mut writer) = files.trajectory {
        writer.write(last)?;
        writer.finish()?;
    }
    if let Some(writer) = files.estimates {
        writer.finish()?;
    }
    files.recorder.finish().await?;
    run_folder::write_events(out, sim.events())?;
    let wall_time_s = info.wall_time_s;
    let summary = Summary {
        status: ending.status,
        scenario: scenario.name.clone(),
        seed: scenario.seed,
        sim_time_s: sim.time(),
        wall_time_s,
        startup_s: info.startup_s,
        ticks: sim.tick(),
        collisions: sim.collisions().to_vec(),
        min_separation_m: sim.min_separation(),
        tick_rtt_us: Percentiles::of(&mut stats.rtts_us.clone()),
        flown_m: files.flown.total(),
        uavs: sim.uav_summaries().into_iter().map(|u| UavSummary { flown_m: files.flown.of(u.id), ..u }).collect(),
        reason: ending.reason.clone(),
        run_id: info.run_id,
        clock: info.clock.kind(),
        late_commands: stats.late_commands,
        requested_speed: match info.clock {
            ClockMode::Lockstep => None,
            ClockMode::Realtime { speed } => Some(speed),
        },
        achieved_speed: if wall_time_s > 0.0 { sim.time() / wall_time_s } else { 0.0 },
        clock_wait_s: stats.clock_wait.as_secs_f64(),
        rejected_messages: rejects.counts,
        faults: sim.faults(),
        policy: sim.policy_report().clone(),
        containment: sim.containment(),
    };
    run_folder::write_summary(out, &summary)?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merged_rejects_add_up_per_reason() {
        let mut loop_counts = Rejects::default();
        loop_counts.count(Reject::StaleTick);
        loop_counts.count(Reject::Malformed);
        let mut arrivals = Rejects::default();
        for _ in 0..3 {
            arrivals.count(Reject::Malformed);
        }
        arrivals.count(Reject::Version);
        loop_counts.merge(&arrivals);
        let expected = BTreeMap::from([(Reject::Malformed, 4), (Reject::StaleTick, 1), (Reject::Version, 1)]);
        assert_eq!(loop_counts.counts, expected);
    }
}
