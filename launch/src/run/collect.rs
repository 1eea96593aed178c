//! A finished bus run's summary: the one the world wrote, or, if the world died after its
//! clock started, one rebuilt from the complete ticks it wrote.

use std::process::ExitStatus;

use anyhow::{bail, Result};
use swarm_common::protocol::keys::RunId;
use swarm_common::run_folder;
use swarm_common::scenario::Scenario;
use swarm_common::summary::{ClockKind, Summary};

use super::spawn::Plan;
use super::RunArgs;
use crate::children::log_tail;

pub(super) fn summary(
    args: &RunArgs,
    scenario: &Scenario,
    run_id: &RunId,
    plan: &Plan,
    world_status: ExitStatus,
) -> Result<Summary> {
    if let Some(s) = run_folder::read_summary(&args.out).ok().filter(|s| s.run_id == run_id.as_str()) {
        return Ok(s);
    }
    let world_log = log_tail(&plan.world_log());
    if !crate::salvage::partial_trajectory(&args.out).exists() {
        bail!("the world process failed ({world_status}) without a summary; its log ends:\n{world_log}");
    }
    let reason = format!(
        "the world process died mid-run ({world_status}); summary rebuilt by launch from the complete ticks of \
         trajectory.csv; the world's log ends: {}",
        world_log.lines().last().unwrap_or("")
    );
    let clock = if args.realtime { ClockKind::Realtime } else { ClockKind::Lockstep };
    crate::salvage::salvage(&args.out, scenario, run_id, clock, reason)
}
