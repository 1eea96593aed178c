//! Supervising a bus run's processes until the world exits: an interrupt stops the world
//! (it writes its files and tells the agents), an agent that fails before the clock starts
//! stops the run with its log, one that exits mid-run is the world's failsafe's to handle.

use std::process::ExitStatus;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use swarm_common::protocol::report::WorldReport;

use super::spawn::Plan;
use crate::children::{log_tail, Proc};
use crate::faults::LoseAgent;

/// How often the processes are looked at.
const POLL: Duration = Duration::from_millis(20);
/// The exit code of an agent that left at the tick it was told to (`--exit-at-tick`).
const LEFT_AS_TOLD: i32 = 6;

/// What the supervision needs to know of the run.
pub(super) struct Watch<'a> {
    pub(super) plan: &'a Plan,
    pub(super) reports: &'a mpsc::Receiver<WorldReport>,
    pub(super) interrupted: &'a AtomicBool,
    pub(super) lose: &'a [LoseAgent],
    /// Say what happens to the agents on stderr.
    pub(super) chatty: bool,
}

/// Watches the world and the agents (`None`: exited) until the world exits; returns its
/// exit status.
pub(super) fn until_world_exits(world: &mut Proc, agents: &mut [Option<Proc>], w: &Watch<'_>) -> Result<ExitStatus> {
    let mut clock_started = false;
    loop {
        if w.interrupted.load(Ordering::SeqCst) {
            world.terminate();
        }
        if let Some(status) = world.child.try_wait()? {
            return Ok(status);
        }
        while let Ok(report) = w.reports.try_recv() {
            match report {
                WorldReport::ClockStarted { .. } => clock_started = true,
                WorldReport::LiveView { url } => super::progress::live_view(&url),
                WorldReport::Listening { .. } | WorldReport::Progress { .. } => {}
            }
        }
        for (i, slot) in agents.iter_mut().enumerate() {
            let Some(agent) = slot else { continue };
            let Some(status) = agent.child.try_wait()? else { continue };
            *slot = None;
            if w.interrupted.load(Ordering::SeqCst) {
                continue;
            }
            if !clock_started && !status.success() {
                // Before the clock runs (bad endpoint, refused join, a process that cannot
                // start) the world would only wait for it: stop and say which one and why.
                world.terminate();
                let _ = world.wait_timeout(Duration::from_secs(5));
                bail!(
                    "agent {i} exited before the run started ({status}); its log ends:\n{}",
                    log_tail(&w.plan.agent_log(i))
                );
            }
            agent_exited(i, status, w);
        }
        std::thread::sleep(POLL);
    }
}

/// An agent exited after the clock started. Exit 0: the world told it the run ended.
/// Otherwise a lost agent is the world's to handle; the user is told which and why.
fn agent_exited(i: usize, status: ExitStatus, w: &Watch<'_>) {
    if !w.chatty {
        return;
    }
    let told = w.lose.iter().find(|l| l.uav as usize == i).filter(|_| status.code() == Some(LEFT_AS_TOLD));
    if let Some(lose) = told {
        eprintln!(
            "agent {i} left at tick {} as asked (--lose-agent {lose}): the world's failsafe takes over",
            lose.tick
        );
    } else if !status.success() {
        eprintln!(
            "agent {i} exited mid-run ({status}): the world's failsafe takes over UAV {i}; its log ends with: {}",
            log_tail(&w.plan.agent_log(i)).lines().last().unwrap_or("")
        );
    }
}

/// Stops every child: those that exit within `grace` are reaped, the rest are killed
/// (SIGKILL, which also ends a stopped process).
pub(super) fn stop_all(children: &mut [Proc], grace: Duration) {
    let deadline = Instant::now() + grace;
    for child in children.iter_mut() {
        let left = deadline.saturating_duration_since(Instant::now());
        if !matches!(child.wait_timeout(left), Ok(Some(_))) {
            child.kill();
        }
    }
}
