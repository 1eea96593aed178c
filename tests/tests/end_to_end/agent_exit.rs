//! An agent's exit code tells whoever started it how its run went for it (agent/src/runtime.rs
//! `AgentExit`): 0 the run ended, 3 the world refused the join, 4 the world vanished, 5 it was
//! interrupted. Each is checked here on real processes over loopback, with the message the
//! agent prints beside it.

use std::time::Duration;

use anyhow::Result;
use swarm_common::protocol::report::WorldReport;
use swarm_common::summary::Status;
use swarm_tests::{agent_process, run_id, scenario, summary, wait_for_ticks, world_process, Guard};

/// Bounds joining, the clock's start and every agent's exit after what should end it.
const TIMEOUT: Duration = Duration::from_secs(30);

fn clock_started(line: &str) -> bool {
    matches!(WorldReport::parse(line), Some(WorldReport::ClockStarted { .. }))
}

/// Starts an agent with `extra`, which the world must refuse: it exits with 3 and names `why`.
fn refused(run: &str, endpoint: &str, extra: &[&str], why: &str) -> Result<()> {
    let o = agent_process(run, endpoint, extra)?.wait(TIMEOUT)?;
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "agent {extra:?}: {err}");
    assert!(err.contains("the world refused this agent") && err.contains(why), "agent {extra:?}: {err}");
    Ok(())
}

fn signal(guard: &Guard, signal: i32) {
    // SAFETY: kill(2) on a process this test started and has not reaped (its guard owns it).
    assert_eq!(unsafe { libc::kill(guard.child.id() as libc::pid_t, signal) }, 0, "kill {}", guard.name);
}

/// Refused before the clock starts (a UAV the scenario lacks, a UAV another agent flies) and
/// after (no UAV is lost, so there is none to take over); the agents that did join fly on and
/// exit with 0 when the run ends.
#[test]
fn an_agent_the_world_refuses_exits_with_3_and_says_why() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let run = run_id("refused");
    // In real time, so that the run still goes on when the late agent asks to join.
    let (mut world, endpoint) = world_process(&run, &scenario("goal_swap.toml"), dir.path(), &["--realtime"])?;
    refused(&run, &endpoint, &["--id", "7"], "UAV 7 does not exist: this scenario has UAVs 0..=1")?;
    let mut first = agent_process(&run, &endpoint, &["--id", "0"])?;
    first.wait_for_stderr_line(|l| l.contains("joined run"), TIMEOUT)?;
    refused(&run, &endpoint, &["--id", "0"], "UAV 0 is already flown by another agent")?;
    let second = agent_process(&run, &endpoint, &["--id", "1"])?;
    world.wait_for_stdout_line(clock_started, TIMEOUT)?;
    refused(&run, &endpoint, &[], "the run has started: only a UAV whose agent was lost can be joined again")?;

    signal(&world, libc::SIGTERM);
    let o = world.wait(TIMEOUT)?;
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(dir.path())?;
    assert_eq!(s.status, Status::Aborted, "{}", s.reason);
    assert!(s.faults.is_empty(), "the refused agents disturbed the run: {:?}", s.faults);
    for agent in [first, second] {
        let name = agent.name.clone();
        let o = agent.wait(TIMEOUT)?;
        assert_eq!(o.status.code(), Some(0), "{name}: the run ended: {}", String::from_utf8_lossy(&o.stderr));
    }
    Ok(())
}

#[test]
fn agents_whose_world_is_killed_exit_with_4() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let run = run_id("world-gone");
    let (world, endpoint) = world_process(&run, &scenario("crossing.toml"), dir.path(), &["--realtime"])?;
    let agents: Vec<Guard> =
        (0..4).map(|i| agent_process(&run, &endpoint, &["--id", &i.to_string()])).collect::<Result<_>>()?;
    wait_for_ticks(dir.path(), 4, 50, TIMEOUT)?;
    signal(&world, libc::SIGKILL);
    for agent in agents {
        let name = agent.name.clone();
        // Its session sees the world's link close and the world's liveliness token vanish at
        // once; the bound only keeps a broken agent from hanging the test.
        let o = agent.wait(Duration::from_secs(5))?;
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(4), "{name}: {err}");
        assert!(err.contains("the world disappeared"), "{name}: {err}");
    }
    drop(world);
    Ok(())
}

/// SIGTERM and SIGINT each stop an agent with 5; it tells the world it leaves, and the world
/// hands its UAV to the failsafe.
#[test]
fn an_interrupted_agent_exits_with_5_and_the_world_takes_over_its_uav() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let run = run_id("agent-interrupted");
    let (mut world, endpoint) = world_process(&run, &scenario("goal_swap.toml"), dir.path(), &["--realtime"])?;
    let agents: Vec<Guard> =
        (0..2).map(|i| agent_process(&run, &endpoint, &["--id", &i.to_string()])).collect::<Result<_>>()?;
    wait_for_ticks(dir.path(), 2, 50, TIMEOUT)?;
    for (id, (agent, sig)) in agents.into_iter().zip([libc::SIGTERM, libc::SIGINT]).enumerate() {
        signal(&agent, sig);
        let name = agent.name.clone();
        let o = agent.wait(TIMEOUT)?;
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(5), "{name} after signal {sig}: {err}");
        assert!(err.lines().last().is_some_and(|l| l.contains("interrupted")), "{name}: {err}");
        let uav = format!("uav={id}");
        world.wait_for_stderr_line(|l| l.contains("agent left") && l.contains(&uav), TIMEOUT)?;
        world.wait_for_stderr_line(|l| l.contains("agent lost") && l.contains(&uav), TIMEOUT)?;
    }
    signal(&world, libc::SIGTERM);
    world.wait(TIMEOUT)?;
    let s = summary(dir.path())?;
    for id in 0..2 {
        let events: Vec<&str> = s.faults.iter().filter(|e| e.uav == id).map(|e| e.event.as_str()).collect();
        assert_eq!(events.get(..2), Some(["lost", "failsafe"].as_slice()), "UAV {id}: {:?}", s.faults);
    }
    Ok(())
}
