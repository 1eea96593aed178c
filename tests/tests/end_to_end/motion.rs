//! Continuous motion through the command a user types: `launch run … --motion continuous` on the
//! paper scenario flies it in a fraction of stop motion's time with no sphere ever outside the
//! cells its UAV holds, the same bytes on both engines; and the world's containment check,
//! which relies on nothing an agent computes, catches a run built to break it. An agent lost
//! mid-flight leaves its UAV to the world's failsafe, which stops it inside what it held.

use std::path::Path;
use std::time::Duration;

use anyhow::{ensure, Context, Result};
use swarm_common::run_folder::{EVENTS_FILE, TRAJECTORY_FILE};
use swarm_common::summary::{EventKind, Status};
use swarm_tests::{launch, repo, run_id, summary};

const TIMEOUT: Duration = Duration::from_secs(300);
/// The paper scenario's makespan in stop motion [s of simulated time] (docs/measured.md).
const STOP_MAKESPAN_S: f64 = 88.73;

fn run(scenario: &Path, out: &Path, extra: &[&str]) -> Result<std::process::Output> {
    let id = run_id("motion");
    let mut args = vec![
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--run-id",
        &id,
        "--quiet",
        "--no-record",
    ];
    args.extend_from_slice(extra);
    launch(&args, TIMEOUT)
}

#[test]
fn the_paper_scenario_in_continuous_motion_takes_under_a_third_of_stop_motions_time_inside_its_cells() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("continuous");
    let output = run(&repo().join("scenarios/paper.toml"), &out, &["--motion", "continuous", "--engine", "inproc"])?;
    ensure!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let s = summary(&out)?;
    ensure!(s.status == Status::Success, "{:?}", s.status);
    ensure!(s.sim_time_s <= 0.3 * STOP_MAKESPAN_S, "makespan {} s", s.sim_time_s);
    ensure!(s.collisions.is_empty(), "{:?}", s.collisions);
    ensure!(s.containment.violations == 0, "{:?}", s.containment);
    for u in &s.uavs {
        let t = u.tracking_error_m.as_ref().expect("every UAV was commanded");
        ensure!(t.max < 0.085, "UAV {} strays {} m from its reference", u.id, t.max);
    }
    Ok(())
}

#[test]
fn a_reference_faster_than_the_rotors_can_follow_leaves_its_cells_and_the_world_says_so() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let text = std::fs::read_to_string(repo().join("scenarios/paper.toml"))?;
    ensure!(!text.contains("[motion]") && !text.contains("[sensing]"), "scenarios/paper.toml keeps the defaults");
    // An acceleration limit just under the full-thrust climb (14.7 m/s²) leaves the attitude
    // loop no thrust to spare, and a long sensing range lets the UAVs fly fast: the rotors
    // saturate and the UAVs fall behind or overshoot their references.
    let fast = format!("{text}\n[motion]\nkind = \"continuous\"\nmax_accel = 14.5\n[sensing]\nrange = 8\n");
    let scenario = dir.path().join("fast.toml");
    std::fs::write(&scenario, fast)?;
    let out = dir.path().join("fast");
    run(&scenario, &out, &["--engine", "inproc"])?;
    let s = summary(&out)?;
    ensure!(s.containment.violations > 0 && s.containment.max_excursion_m > 0.0, "{:?}", s.containment);
    let events = std::fs::read_to_string(out.join(EVENTS_FILE))?;
    let excursions = events.lines().filter(|l| l.contains(",excursion,")).count();
    ensure!(excursions as u64 == s.containment.violations, "{excursions} excursion events, {:?}", s.containment);
    Ok(())
}

#[test]
fn an_agent_lost_mid_flight_leaves_its_uav_stopped_inside_the_cells_it_held_on_both_engines() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let paper = repo().join("scenarios/paper.toml");
    // At tick 500 (5 s) UAV 1 cruises at 1.3 m/s along −y in [2,6,4] towards [2,5,4], which it
    // holds; the failsafe that takes over flies it on to the end of the run it holds.
    let fault = ["--motion", "continuous", "--lose-agent", "1@500"];
    let mut bytes = Vec::new();
    for engine in ["inproc", "bus"] {
        let out = dir.path().join(engine);
        let mut args = fault.to_vec();
        args.extend(["--engine", engine]);
        let id = run_id("motion-lost");
        let mut full = vec!["run", paper.to_str().unwrap(), "--out", out.to_str().unwrap(), "--run-id", &id, "--quiet"];
        full.extend(args);
        launch(&full, TIMEOUT)?;
        let s = summary(&out)?;
        ensure!(s.status == Status::Aborted, "{engine}: {:?} {}", s.status, s.reason);
        ensure!(s.collisions.is_empty() && s.containment.violations == 0, "{engine}: {:?}", s.containment);
        ensure!(s.uavs[1].failsafe.as_deref() == Some("landed"), "{engine}: {:?}", s.faults);
        let engaged =
            s.faults.iter().find(|f| f.uav == 1 && f.event == EventKind::Failsafe).expect("the failsafe flew UAV 1");
        ensure!(engaged.detail.ends_with("holds at [2,5,4]"), "{engine}: {}", engaged.detail);
        let trajectory = std::fs::read_to_string(out.join(TRAJECTORY_FILE))?;
        let speed_at_loss = trajectory
            .lines()
            .filter(|l| l.starts_with("5,1,") || l.starts_with("5.0,1,"))
            .map(|l| l.split(',').collect::<Vec<_>>())
            .map(|f| (5..8).map(|k| f[k].parse::<f64>().unwrap().powi(2)).sum::<f64>().sqrt())
            .next();
        ensure!(speed_at_loss.is_some_and(|v| v > 0.5), "{engine}: UAV 1 was flying at the loss: {speed_at_loss:?}");
        bytes.push(trajectory);
    }
    ensure!(bytes[0] == bytes[1], "the two engines flew the fault differently");
    Ok(())
}

#[test]
fn in_real_time_the_paper_scenario_in_continuous_motion_keeps_every_sphere_inside_its_cells() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("realtime");
    // Over the bus, a world and five agent processes on the wall clock: some commands arrive a
    // tick late and are flown late, and no UAV leaves its cells for it. Twice real time, not
    // four times: on two cores starved by other work, four times lets agents fall far enough
    // behind to leave their cells (docs/measured.md), and the tests run beside each other.
    let output =
        run(&repo().join("scenarios/paper.toml"), &out, &["--motion", "continuous", "--realtime", "--speed", "2"])?;
    let stderr = String::from_utf8_lossy(&output.stderr);
    let s = summary(&out).with_context(|| format!("launch run: {}: {stderr}", output.status))?;
    let late = s.late_commands;
    ensure!(s.containment.violations == 0, "{late} late commands: {:?} ({:?}: {})", s.containment, s.status, s.reason);
    ensure!(
        s.status == Status::Success && s.collisions.is_empty(),
        "{:?}: {} ({late} late commands)",
        s.status,
        s.reason
    );
    ensure!(output.status.success(), "launch run: {}: {stderr}", output.status);
    ensure!(s.sim_time_s <= 0.3 * STOP_MAKESPAN_S, "makespan {} s", s.sim_time_s);
    eprintln!("continuous, real time ×2: {} ticks, {} late commands", s.ticks, s.late_commands);
    Ok(())
}
