//! The endings other than success, as a user meets them: `launch run` on a small scenario
//! written here ends in a collision or a deadlock, says so in `summary.json` (status and
//! reason) and exits with 1.

use std::path::Path;
use std::time::Duration;

use anyhow::Result;
use swarm_common::intent::StuckReason;
use swarm_common::summary::{Status, Summary};
use swarm_tests::{launch, summary};

/// Writes `toml` as `<dir>/<name>.toml`, runs it with `launch run` and returns launch's exit
/// code, its stdout and the run's summary.
fn run(dir: &Path, name: &str, toml: &str) -> Result<(Option<i32>, String, Summary)> {
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, toml)?;
    let out = dir.join(name);
    let args = ["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
    let o = launch(&args, Duration::from_secs(60))?;
    let s = summary(&out)?;
    Ok((o.status.code(), String::from_utf8_lossy(&o.stdout).into_owned(), s))
}

/// Two UAVs thrown at each other at 8 m/s, 2 m apart: their spheres (0.83 m across together)
/// meet within a tenth of a second, long before the controller can brake.
#[test]
fn two_uavs_thrown_at_each_other_end_the_run_as_a_collision() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (code, stdout, s) = run(
        dir.path(),
        "head_on",
        "name = \"head_on\"\n[room]\nsize = [5, 3, 3]\ncell = 1.0\n\
         [[uav]]\nstart = [1, 1, 1]\ngoal = [0, 1, 1]\nvelocity = [8.0, 0.0, 0.0]\n\
         [[uav]]\nstart = [3, 1, 1]\ngoal = [4, 1, 1]\nvelocity = [-8.0, 0.0, 0.0]\n",
    )?;
    assert_eq!(code, Some(1), "a collision is not success: {stdout}");
    assert_eq!(s.status, Status::Collision, "{}", s.reason);
    assert!(s.reason.starts_with("uav collision at t = "), "{}", s.reason);
    assert!(s.reason.contains("involving UAV [0, 1]"), "{}", s.reason);
    let first = s.collisions.first().expect("the collision is recorded");
    assert_eq!((first.kind.as_str(), first.uavs.as_slice()), ("uav", [0, 1].as_slice()), "{:?}", s.collisions);
    assert!(first.time_s < 0.2, "the UAVs meet at once: {first:?}");
    let after = s.sim_time_s - first.time_s;
    assert!((0.0..0.05).contains(&after), "the run went on {after} s after the collision");
    assert!(s.uavs.iter().all(|u| !u.reached));
    assert!(stdout.starts_with("collision: "), "launch's status line: {stdout}");
    Ok(())
}

/// The paper's stalemate where its rule cannot help: two UAVs side by side against the +x
/// wall, each starting on the other's goal. Neither finds a path (its goal is the other's
/// cell), so both wait; after more than `max_wait` turns the temporary goal goal + e1 lies
/// outside the room, each reports itself stuck, and with every UAV still flying stuck the
/// world ends the run as a deadlock.
#[test]
fn a_stalemate_against_the_wall_ends_the_run_as_a_deadlock() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (code, stdout, s) = run(
        dir.path(),
        "wall_swap",
        "name = \"wall_swap\"\n[room]\nsize = [4, 4, 3]\ncell = 1.0\n\
         [[uav]]\nstart = [3, 1, 1]\ngoal = [3, 2, 1]\n\
         [[uav]]\nstart = [3, 2, 1]\ngoal = [3, 1, 1]\n",
    )?;
    assert_eq!(code, Some(1), "a deadlock is not success: {stdout}");
    assert_eq!(s.status, Status::Deadlock, "{}", s.reason);
    assert_eq!(
        s.reason,
        "every UAV still flying reports it is stuck: UAV 0 (TemporaryGoalOutOfRoom), UAV 1 (TemporaryGoalOutOfRoom)"
    );
    assert!(s.collisions.is_empty(), "{:?}", s.collisions);
    for u in &s.uavs {
        assert!(!u.reached, "UAV {} reached its goal", u.id);
        assert_eq!(u.stuck, Some(StuckReason::TemporaryGoalOutOfRoom), "UAV {}", u.id);
        assert!(u.waits > 2, "UAV {} waited {} turns, not more than max_wait", u.id, u.waits);
        assert_eq!(u.temporary_goals, 0, "UAV {}: goal + e1 is outside the room", u.id);
    }
    // Well before sim.deadlock_time (60 s without progress), the other way to a deadlock.
    assert!(s.sim_time_s < 10.0, "{} s", s.sim_time_s);
    assert!(stdout.starts_with("deadlock: "), "launch's status line: {stdout}");
    Ok(())
}
