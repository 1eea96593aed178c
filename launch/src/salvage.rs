//! When the world process dies mid-run (killed, crashed), it leaves no summary and an
//! unfinished `trajectory.csv.partial`. `launch` then keeps what it can: the complete ticks of
//! the trajectory, renamed into place, and a `summary.json` with status aborted whose paths
//! are rebuilt from those rows by the world's own occupancy rule.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use anyhow::{Context, Result};
use swarm_common::grid::Cell;
use swarm_common::protocol::keys::RunId;
use swarm_common::run_folder::{self, FlownPath, TrajectoryReader, TRAJECTORY_FILE, TRAJECTORY_PARTIAL_FILE};
use swarm_common::scenario::Scenario;
use swarm_common::summary::{ClockKind, Percentiles, Status, Summary, UavSummary};

/// The partial trajectory the world writes while it runs.
pub fn partial_trajectory(out: &Path) -> std::path::PathBuf {
    out.join(TRAJECTORY_PARTIAL_FILE)
}

/// Keeps the complete ticks of the partial trajectory and writes an aborted summary.
pub fn salvage(out: &Path, scenario: &Scenario, run_id: &RunId, clock: ClockKind, reason: String) -> Result<Summary> {
    let partial = partial_trajectory(out);
    let text = fs::read_to_string(&partial).with_context(|| format!("reading {}", partial.display()))?;
    let n = scenario.uav_count();
    let mut lines: Vec<&str> = text.split_inclusive('\n').filter(|l| l.ends_with('\n')).collect();
    let header = if lines.is_empty() { None } else { Some(lines.remove(0)) };
    let ticks = lines.len() / n;
    lines.truncate(ticks * n);
    let mut kept = String::from(header.unwrap_or(""));
    lines.iter().for_each(|l| kept.push_str(l));
    let tmp = out.join("trajectory.csv.salvaged");
    fs::write(&tmp, &kept).with_context(|| format!("writing {}", tmp.display()))?;
    let target = out.join(TRAJECTORY_FILE);
    fs::rename(&tmp, &target).context("renaming the salvaged trajectory into place")?;
    fs::remove_file(&partial).ok();

    let room = scenario.room;
    let mut uavs: Vec<UavSummary> = scenario
        .uavs
        .iter()
        .map(|u| UavSummary {
            id: u.id,
            start: u.start,
            goal: u.goal,
            reached: false,
            arrival_time_s: None,
            moves: 0,
            flown_m: 0.0,
            waits: 0,
            temporary_goals: 0,
            path: vec![u.start],
            stuck: None,
            saturated_ticks: 0,
            reversed_ticks: 0,
            failsafe: None,
            faulted: None,
            first_arrival_s: None,
            arrivals: 0,
            tracking_error_m: None,
        })
        .collect();
    // The kept rows, read back as `launch plot` and tests read them; a row the world did not
    // finish writing is skipped.
    let rows = if ticks == 0 { None } else { Some(TrajectoryReader::from_reader(&target, kept.as_bytes())?) };
    let mut flown = FlownPath::default();
    for row in rows.into_iter().flatten().filter_map(|row| row.ok()) {
        let Some(u) = uavs.get_mut(row.id as usize) else { continue };
        flown.add(std::slice::from_ref(&row));
        let s = &row.state;
        let Some(cell): Option<Cell> = room.cell_containing(&s.x) else { continue };
        let settled = room.settled_cell(&s.x, &s.v, scenario.sim.arrive_tol) == Some(cell);
        if settled && u.path.last() != Some(&cell) {
            u.path.push(cell);
            u.moves += 1;
        }
        if settled && cell != u.goal && u.reached {
            u.reached = false;
            u.arrival_time_s = None;
        }
        if settled && cell == u.goal && !u.reached && s.r[(2, 2)] > 0.985 {
            u.reached = true;
            u.arrival_time_s = Some(row.time);
            u.first_arrival_s.get_or_insert(row.time);
            u.arrivals += 1;
        }
    }
    for u in &mut uavs {
        u.flown_m = flown.of(u.id);
    }
    let summary = Summary {
        status: Status::Aborted,
        scenario: scenario.name.clone(),
        seed: scenario.seed,
        sim_time_s: ticks as f64 * scenario.sim.tick_period(),
        wall_time_s: 0.0,
        startup_s: 0.0,
        ticks: ticks as u64,
        collisions: Vec::new(),
        min_separation_m: None,
        flown_m: flown.total(),
        tick_rtt_us: Percentiles::default(),
        uavs,
        reason,
        run_id: run_id.to_string(),
        clock,
        late_commands: 0,
        requested_speed: None,
        achieved_speed: 0.0,
        clock_wait_s: 0.0,
        rejected_messages: BTreeMap::new(),
        faults: Vec::new(),
        policy: swarm_world::sim::policy_report(scenario),
        containment: Default::default(),
    };
    run_folder::write_summary(out, &summary)?;
    Ok(summary)
}
