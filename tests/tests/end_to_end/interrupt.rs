//! Ctrl-C (SIGINT) or SIGTERM to `launch run`: every child stops, and the run's files are
//! still written, with status aborted. SIGKILL to `launch run` or `launch batch`, which leaves
//! launch no chance to stop anything: its children stop by themselves.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use swarm_common::summary::Status;
use swarm_tests::{processes_mentioning, run_id, scenario, summary, trajectory, wait_for_ticks, Guard};

fn interrupt_mid_run(signal: i32) -> Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("out");
    let paper = scenario("paper.toml");
    let run_id = run_id("interrupt");
    let run = Guard::launch(
        "launch run",
        &["run", paper.to_str().unwrap(), "--out", out.to_str().unwrap(), "--run-id", &run_id, "--realtime", "--quiet"],
    )?;
    // Wait until the swarm flies, then interrupt launch alone.
    wait_for_ticks(&out, 5, 30, Duration::from_secs(30))?;
    // SAFETY: kill(2) on the pid of a child this test started.
    unsafe { libc::kill(run.child.id() as libc::pid_t, signal) };
    let output = run.wait(Duration::from_secs(20))?;
    assert_eq!(output.status.code(), Some(1), "aborted is not success: {}", String::from_utf8_lossy(&output.stderr));
    let s = summary(&out)?;
    assert_eq!(s.status, Status::Aborted);
    assert!(s.reason.contains("interrupted"), "{}", s.reason);
    let rows = trajectory(&out)?;
    assert_eq!(
        rows.len() as u64,
        (s.ticks + 1) * s.uavs.len() as u64,
        "the trajectory is complete up to the abort, and ends with the state at the abort"
    );
    // (summary.json is read by serde_json, whose float parser may be an ulp off.)
    let ends = rows.iter().rev().take(s.uavs.len()).all(|r| (r.time - s.sim_time_s).abs() < 1e-9);
    assert!(ends, "the last rows are at sim_time_s = {}: {:?}", s.sim_time_s, rows.last());
    assert!(s.ticks > 0);
    assert!(processes_mentioning(&run_id).is_empty(), "a child outlived launch");
    Ok(())
}

#[test]
fn sigint_to_launch_stops_every_child_and_leaves_complete_files() -> Result<()> {
    interrupt_mid_run(libc::SIGINT)
}

#[test]
fn sigterm_to_launch_stops_every_child_and_leaves_complete_files() -> Result<()> {
    interrupt_mid_run(libc::SIGTERM)
}

/// Waits until no process mentions `needle`; fails naming those left after `timeout`.
fn until_none_mentions(needle: &str, timeout: Duration) -> Result<()> {
    let deadline = Instant::now() + timeout;
    loop {
        let left = processes_mentioning(needle);
        if left.is_empty() {
            return Ok(());
        }
        if Instant::now() >= deadline {
            bail!("processes {left:?} still run {timeout:?} after launch was killed");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// SIGKILL to a child this test started, and reaps it.
fn kill_outright(guard: &mut Guard) -> Result<()> {
    // SAFETY: kill(2) on the pid of a child this test started.
    unsafe { libc::kill(guard.child.id() as libc::pid_t, libc::SIGKILL) };
    guard.child.wait()?;
    Ok(())
}

#[test]
fn sigkill_to_launch_run_stops_the_world_and_every_agent_and_the_world_still_writes_its_files() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("out");
    let paper = scenario("paper.toml");
    let run_id = run_id("killed");
    let mut run = Guard::launch(
        "launch run",
        &["run", paper.to_str().unwrap(), "--out", out.to_str().unwrap(), "--run-id", &run_id, "--realtime", "--quiet"],
    )?;
    wait_for_ticks(&out, 5, 30, Duration::from_secs(30))?;
    let launch = run.child.id();
    let children: Vec<u32> = processes_mentioning(&run_id).into_iter().filter(|&p| p != launch).collect();
    assert_eq!(children.len(), 6, "a world and five agents before the kill: {children:?}");
    kill_outright(&mut run)?;
    // Told by the kernel, not by launch: each child stops as on a Ctrl-C, and the world writes
    // its files rather than dying on the pipe launch read its reports from.
    until_none_mentions(&run_id, Duration::from_secs(15))?;
    let s = summary(&out)?;
    assert_eq!(s.status, Status::Aborted, "{}", s.reason);
    assert!(s.ticks > 0 && s.sim_time_s < 60.0, "stopped early: {} ticks, {} s", s.ticks, s.sim_time_s);
    Ok(())
}

#[test]
fn sigkill_to_launch_batch_stops_the_run_it_was_waiting_for() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("batch");
    let o = out.to_str().unwrap();
    // One run of 120 UAVs under the paper's rules in a dense room: tens of seconds in process.
    let mut batch = Guard::launch(
        "launch batch",
        &[
            "batch",
            "--room",
            "10,10,4",
            "--density",
            "0.15",
            "--uavs",
            "120",
            "--seeds",
            "0",
            "--policy",
            "paper",
            "--engine",
            "inproc",
            "--jobs",
            "1",
            "--quiet",
            "--out",
            o,
        ],
    )?;
    let run_dir = out.join("runs/120u-seed0");
    let running = |dir: &Path| processes_mentioning(dir.to_str().unwrap());
    let deadline = Instant::now() + Duration::from_secs(30);
    while running(&run_dir).is_empty() {
        assert!(Instant::now() < deadline, "the batch started no run within 30 s: {}", batch.stderr_text());
        assert!(batch.child.try_wait()?.is_none(), "the batch ended first: {}", batch.stderr_text());
        std::thread::sleep(Duration::from_millis(20));
    }
    kill_outright(&mut batch)?;
    until_none_mentions(o, Duration::from_secs(15))?;
    Ok(())
}
