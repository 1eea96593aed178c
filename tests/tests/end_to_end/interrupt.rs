//! Ctrl-C (SIGINT) or SIGTERM to `launch run`: every child stops, and the run's files are
//! still written, with status aborted.

use std::time::Duration;

use anyhow::Result;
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
