//! The world killed (SIGKILL) mid-run: every agent notices, stops and exits with its own exit
//! code within 2 s, and `launch` reports the run as aborted and still leaves complete files.

use std::time::{Duration, Instant};

use anyhow::Result;
use swarm_common::run_folder::TRAJECTORY_PARTIAL_FILE;
use swarm_common::summary::Status;
use swarm_tests::{processes_mentioning, run_id, scenario, summary, trajectory, wait_for_ticks, Guard};

#[test]
fn a_killed_world_stops_every_agent_and_launch_still_leaves_the_files() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("out");
    let run = run_id("world-killed");
    let paper = scenario("paper.toml");
    let launch = Guard::launch(
        "launch run",
        &["run", paper.to_str().unwrap(), "--out", out.to_str().unwrap(), "--run-id", &run, "--realtime", "--quiet"],
    )?;
    // 1.5 s into the flight (the run is in real time, at 100 ticks per second).
    wait_for_ticks(&out, 5, 150, Duration::from_secs(30))?;
    let world_pid = processes_mentioning(&run)
        .into_iter()
        .find(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|c| c.split(|b| *b == 0).nth(1) == Some(b"world"))
        })
        .expect("the world process");
    let killed_at = Instant::now();
    // SAFETY: kill(2) on a process this test's launcher started.
    unsafe { libc::kill(world_pid as libc::pid_t, libc::SIGKILL) };
    let agents_gone = loop {
        if processes_mentioning(&run).iter().all(|&pid| pid == launch.child.id()) {
            break killed_at.elapsed();
        }
        assert!(killed_at.elapsed() < Duration::from_secs(10), "agents still running 10 s after the world died");
        std::thread::sleep(Duration::from_millis(10));
    };
    let output = launch.wait(Duration::from_secs(20))?;
    assert_eq!(output.status.code(), Some(1), "{}", String::from_utf8_lossy(&output.stderr));
    assert!(agents_gone < Duration::from_secs(2), "agents took {agents_gone:?} to stop");
    for i in 0..5 {
        let log = std::fs::read_to_string(out.join(format!("logs/agent-{i}.log")))?;
        assert!(log.contains("the world disappeared"), "agent {i}: {log}");
    }
    let s = summary(&out)?;
    assert_eq!(s.status, Status::Aborted);
    assert!(s.reason.contains("world process died"), "{}", s.reason);
    let rows = trajectory(&out)?;
    assert!(s.ticks > 0);
    assert_eq!(rows.len() as u64, s.ticks * 5, "only complete ticks are kept");
    assert!(!out.join(TRAJECTORY_PARTIAL_FILE).exists());
    eprintln!("agents stopped {agents_gone:?} after the world was killed; {} complete ticks kept", s.ticks);
    Ok(())
}
