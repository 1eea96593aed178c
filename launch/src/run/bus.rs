//! The bus engine: a world process, then one agent process per UAV once the world listens.

use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use anyhow::Result;
use swarm_common::protocol::keys::RunId;
use swarm_common::scenario::Scenario;
use swarm_common::summary::Summary;

use super::progress::Progress;
use super::spawn::Plan;
use super::supervise::{self, Watch};
use super::{collect, listen, RunArgs};

/// How long the agents get to leave once the world has finished.
const AGENT_GRACE: Duration = Duration::from_millis(500);

/// Runs the scenario over the bus; returns the summary the world wrote (or one rebuilt from
/// its files if it died mid-run).
pub(super) fn run(
    args: &RunArgs,
    (scenario_path, scenario): (&Path, &Scenario),
    run_id: RunId,
    (launched_at, started): (f64, Instant),
    interrupted: &AtomicBool,
) -> Result<Summary> {
    let n = scenario.uav_count();
    let chatty = !args.quiet && !args.json;
    let plan = Plan::new(args, scenario_path, &run_id, launched_at, n)?;
    let mut world = plan.world()?;
    let (reports, reader) = listen::read_reports(&mut world, Progress::new(chatty, scenario.sim.max_time));
    // The agents connect where the world reports it listens.
    let listening = listen::wait(&mut world, &reports, &plan.world_log(), interrupted, started)?;
    let endpoint = plan.world.endpoint.as_deref().map(|asked| listen::agent_endpoint(asked, &listening)).transpose()?;
    let mut agents = Vec::with_capacity(n);
    for i in 0..n {
        let exit_at_tick = args.lose_agent.iter().filter(|l| l.uav as usize == i).map(|l| l.tick).min();
        agents.push(Some(plan.agent(i as _, endpoint.clone(), exit_at_tick)?));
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
            plan.logs.display()
        );
    }
    let watch = Watch { plan: &plan, reports: &reports, interrupted, lose: &args.lose_agent, chatty };
    let world_status = supervise::until_world_exits(&mut world, &mut agents, &watch)?;
    let _ = reader.join();
    // The world has finished and told the agents: one still running after a moment is hung
    // or stopped, and is not waited for.
    let mut agents: Vec<_> = agents.into_iter().flatten().collect();
    supervise::stop_all(&mut agents, AGENT_GRACE);
    collect::summary(args, scenario, &run_id, &plan, world_status)
}
