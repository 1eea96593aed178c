//! The two failures of the paper's rules in the paper room (15 UAVs seed 8: a deadlock; 20 UAVs
//! seed 14: a livelock) as `launch run --engine inproc` flies them: the paper policy now
//! reports each for what it is, well before `sim.max_time` (a livelock by the rule that applies to
//! how long it has had), and PIBT solves both.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{ensure, Result};
use swarm_common::params::PolicyKind;
use swarm_common::summary::{Status, Summary};
use swarm_tests::{launch, run_id, scenario, summary};

const TIMEOUT: Duration = Duration::from_secs(300);

/// scenarios/paper.toml with `uavs` random UAVs drawn from `seed`, under `[policy] kind`.
/// `extra` is appended to the file.
fn paper_room(dir: &Path, uavs: u32, seed: u64, policy: &str, extra: &str) -> Result<std::path::PathBuf> {
    let text = std::fs::read_to_string(scenario("paper.toml"))?;
    ensure!(text.contains("seed = 7") && text.contains("uavs = 5"), "scenarios/paper.toml changed");
    let text = text.replace("seed = 7", &format!("seed = {seed}")).replace("uavs = 5", &format!("uavs = {uavs}"));
    let path = dir.join(format!("paper-{uavs}u-seed{seed}-{policy}.toml"));
    std::fs::write(&path, format!("{text}\n[policy]\nkind = \"{policy}\"\n{extra}"))?;
    Ok(path)
}

fn fly(uavs: u32, seed: u64, policy: &str) -> Result<Summary> {
    fly_with(uavs, seed, policy, "")
}

/// [`fly`] with `extra` appended to the scenario file.
fn fly_with(uavs: u32, seed: u64, policy: &str, extra: &str) -> Result<Summary> {
    let dir = tempfile::tempdir()?;
    let file = paper_room(dir.path(), uavs, seed, policy, extra)?;
    let out = dir.path().join("run");
    let run = run_id("coordination");
    let args = [
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--engine",
        "inproc",
        "--run-id",
        &run,
        "--quiet",
        "--no-record",
        "--no-trajectory",
    ];
    let output = launch(&args, TIMEOUT)?;
    ensure!(
        matches!(output.status.code(), Some(0 | 1)),
        "launch run {} failed ({}): {}",
        file.display(),
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    let s = summary(&out)?;
    eprintln!("{uavs} UAVs seed {seed} {policy}: {} at {:.1} s: {}", s.status, s.sim_time_s, s.reason);
    Ok(s)
}

#[test]
fn fifteen_uavs_seed_8_the_paper_policy_reports_a_deadlock_and_pibt_solves_it() -> Result<()> {
    let paper = fly(15, 8, "paper")?;
    ensure!(paper.status == Status::Deadlock, "paper: {} ({})", paper.status, paper.reason);
    ensure!(paper.sim_time_s < 300.0, "the deadlock took {} s to see", paper.sim_time_s);
    let pibt = fly(15, 8, "pibt")?;
    ensure!(pibt.status == Status::Success, "pibt: {} ({})", pibt.status, pibt.reason);
    ensure!(pibt.collisions.is_empty() && pibt.min_separation_m.unwrap() >= 0.9);
    ensure!(pibt.policy.guarantee.as_ref().is_some_and(|g| g.applies), "{:?}", pibt.policy);
    Ok(())
}

#[test]
fn twenty_uavs_seed_14_the_paper_policy_reports_a_livelock_naming_the_cycling_uavs_and_pibt_solves_it() -> Result<()> {
    let paper = fly(20, 14, "paper")?;
    ensure!(paper.status == Status::Livelock, "paper: {} ({})", paper.status, paper.reason);
    ensure!(paper.reason.contains("livelock: UAVs 11, 19"), "{}", paper.reason);
    // Ended by the third sighting of one joint configuration, 19 s after the last progress.
    ensure!(paper.reason.contains("seen 3 times") && paper.reason.contains("for 19.0 s"), "{}", paper.reason);
    ensure!(paper.sim_time_s < 300.0, "the livelock took {} s to see", paper.sim_time_s);
    // With less time allowed without progress than the third sighting takes, the second ends it
    // at `deadlock_time`, still a livelock; with less than the second takes, a deadlock.
    let short = fly_with(20, 14, "paper", "[sim]\ndeadlock_time = 15\n")?;
    ensure!(short.status == Status::Livelock, "deadlock_time 15: {} ({})", short.status, short.reason);
    ensure!(short.reason.contains("livelock: UAVs 11, 19"), "{}", short.reason);
    ensure!(short.reason.contains("seen 2 times") && short.reason.contains("for 15.0 s"), "{}", short.reason);
    ensure!(short.sim_time_s < paper.sim_time_s, "{} s against {} s", short.sim_time_s, paper.sim_time_s);
    let shorter = fly_with(20, 14, "paper", "[sim]\ndeadlock_time = 10\n")?;
    ensure!(shorter.status == Status::Deadlock, "deadlock_time 10: {} ({})", shorter.status, shorter.reason);
    ensure!(shorter.reason.contains("for 10.0 s (sim.deadlock_time)"), "{}", shorter.reason);
    let pibt = fly(20, 14, "pibt")?;
    ensure!(pibt.status == Status::Success, "pibt: {} ({})", pibt.status, pibt.reason);
    ensure!(pibt.collisions.is_empty() && pibt.min_separation_m.unwrap() >= 0.9);
    Ok(())
}

/// scenarios/corridor_swap.toml as a user runs it, over the bus (a world and four agent
/// processes on loopback): PIBT swaps the corridor's ends; the same file under the paper's rules
/// ends as a deadlock.
#[test]
fn the_corridor_swap_succeeds_over_the_bus_with_pibt_and_deadlocks_under_the_paper_rules() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("bus");
    let run = run_id("corridor-swap");
    let file = scenario("corridor_swap.toml");
    let args =
        ["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--run-id", &run, "--quiet", "--no-record"];
    let output = launch(&args, TIMEOUT)?;
    ensure!(output.status.code() == Some(0), "launch run: {}", String::from_utf8_lossy(&output.stderr));
    let s = summary(&out)?;
    ensure!(s.status == Status::Success && s.collisions.is_empty(), "{} ({})", s.status, s.reason);
    ensure!(s.uavs.iter().all(|u| u.reached && u.arrival_time_s.is_some() && u.first_arrival_s.is_some()));
    let text = std::fs::read_to_string(&file)?;
    ensure!(text.contains("kind = \"pibt\""), "corridor_swap.toml flies PIBT");
    let paper = dir.path().join("paper.toml");
    std::fs::write(&paper, text.replace("kind = \"pibt\"", "kind = \"paper\""))?;
    let out = dir.path().join("paper");
    let args = [
        "run",
        paper.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--engine",
        "inproc",
        "--quiet",
        "--no-record",
    ];
    let output = launch(&args, TIMEOUT)?;
    ensure!(output.status.code() == Some(1), "launch run (paper): {}", String::from_utf8_lossy(&output.stderr));
    let s = summary(&out)?;
    ensure!(s.status == Status::Deadlock, "{} ({})", s.status, s.reason);
    Ok(())
}

/// scenarios/dead_end.toml as a user runs it: under `pibt_swap` (the file's) the UAV heading
/// into the dead end backs out for the one leaving it and both arrive, over the bus and in
/// process, in stop and continuous motion; under plain PIBT the same file ends without progress.
#[test]
fn the_dead_end_is_passed_with_pibt_swap_and_not_with_plain_pibt() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let file = scenario("dead_end.toml");
    let text = std::fs::read_to_string(&file)?;
    ensure!(text.contains("kind = \"pibt_swap\""), "dead_end.toml flies pibt_swap");
    let plain = dir.path().join("plain.toml");
    std::fs::write(&plain, text.replace("kind = \"pibt_swap\"", "kind = \"pibt\""))?;
    let runs: [(&Path, &str, &[&str], u8); 4] = [
        (&file, "bus", &[], 0),
        (&file, "continuous", &["--engine", "inproc", "--motion", "continuous"], 0),
        (&plain, "plain", &["--engine", "inproc"], 1),
        (&plain, "plain-continuous", &["--engine", "inproc", "--motion", "continuous"], 1),
    ];
    for (file, name, extra, code) in runs {
        let out = dir.path().join(name);
        let run = run_id("dead-end");
        let mut args = vec!["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--run-id", &run];
        args.extend(["--quiet", "--no-record"]);
        args.extend(extra);
        let output = launch(&args, TIMEOUT)?;
        ensure!(output.status.code() == Some(i32::from(code)), "{name}: {}", String::from_utf8_lossy(&output.stderr));
        let s = summary(&out)?;
        ensure!(s.collisions.is_empty(), "{name}: {:?}", s.collisions);
        if code == 0 {
            ensure!(s.status == Status::Success, "{name}: {} ({})", s.status, s.reason);
            ensure!(s.policy.guarantee.is_none(), "{name}: pibt_swap promises nothing: {:?}", s.policy);
        } else {
            ensure!(matches!(s.status, Status::Deadlock | Status::Livelock), "{name}: {} ({})", s.status, s.reason);
            ensure!(s.uavs.iter().any(|u| !u.reached), "{name}");
        }
    }
    Ok(())
}

/// scenarios/stacked_dead_end.toml as a user runs it: under `pibt_make_way` (the file's) the UAV
/// parked on the outer of two goals in a dead end leaves it for the one heading for the inner goal
/// and both arrive, over the bus and in process, in stop and continuous motion; under
/// `pibt_swap` the same file ends as a livelock.
#[test]
fn stacked_goals_in_a_dead_end_are_filled_with_pibt_make_way_and_not_with_pibt_swap() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let file = scenario("stacked_dead_end.toml");
    let text = std::fs::read_to_string(&file)?;
    ensure!(text.contains("kind = \"pibt_make_way\""), "stacked_dead_end.toml flies pibt_make_way");
    let swap = dir.path().join("swap.toml");
    std::fs::write(&swap, text.replace("kind = \"pibt_make_way\"", "kind = \"pibt_swap\""))?;
    let runs: [(&Path, &str, &[&str], u8); 4] = [
        (&file, "bus", &[], 0),
        (&file, "continuous", &["--engine", "inproc", "--motion", "continuous"], 0),
        (&swap, "swap", &["--engine", "inproc"], 1),
        (&swap, "swap-continuous", &["--engine", "inproc", "--motion", "continuous"], 1),
    ];
    for (file, name, extra, code) in runs {
        let out = dir.path().join(name);
        let run = run_id("stacked");
        let mut args = vec!["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--run-id", &run];
        args.extend(["--quiet", "--no-record"]);
        args.extend(extra);
        let output = launch(&args, TIMEOUT)?;
        ensure!(output.status.code() == Some(i32::from(code)), "{name}: {}", String::from_utf8_lossy(&output.stderr));
        let s = summary(&out)?;
        ensure!(s.collisions.is_empty(), "{name}: {:?}", s.collisions);
        if code == 0 {
            ensure!(s.status == Status::Success, "{name}: {} ({})", s.status, s.reason);
            // UAV 0 left its goal and the corridor (x ≥ 4) for UAV 1, and came back.
            let first = &s.uavs[0];
            ensure!(first.path.iter().any(|c| c.0[0] >= 4), "{name}: UAV 0 stayed in the corridor: {:?}", first.path);
            ensure!(first.arrivals >= 2, "{name}: UAV 0 arrived {} times", first.arrivals);
            ensure!(s.policy.kind == PolicyKind::PibtMakeWay, "{name}: {:?}", s.policy);
            ensure!(s.policy.guarantee.is_none(), "{name}: pibt_make_way promises nothing: {:?}", s.policy);
        } else {
            ensure!(s.status == Status::Livelock, "{name}: {} ({})", s.status, s.reason);
        }
    }
    Ok(())
}

/// scenarios/side_pockets.toml as a user runs it: two UAVs that must pass each other in a
/// corridor one cell wide with two side pockets. Under `pibt_group` (the file's) one of them
/// leads a joint plan for both and both arrive, over the bus and in process with the same
/// trajectory, in stop and continuous motion; under every other PIBT policy the same file ends
/// as a livelock.
#[test]
fn two_uavs_pass_each_other_through_a_side_pocket_with_pibt_group_and_with_no_other_policy() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let file = scenario("side_pockets.toml");
    let text = std::fs::read_to_string(&file)?;
    ensure!(text.contains("kind = \"pibt_group\""), "side_pockets.toml flies pibt_group");
    let mut runs: Vec<(PathBuf, String, Vec<&str>, u8)> = vec![
        (file.clone(), "bus".into(), vec![], 0),
        (file.clone(), "inproc".into(), vec!["--engine", "inproc"], 0),
        (file.clone(), "continuous".into(), vec!["--engine", "inproc", "--motion", "continuous"], 0),
    ];
    for other in ["pibt", "pibt_swap", "pibt_make_way"] {
        let path = dir.path().join(format!("{other}.toml"));
        std::fs::write(&path, text.replace("kind = \"pibt_group\"", &format!("kind = \"{other}\"")))?;
        runs.push((path, other.into(), vec!["--engine", "inproc"], 1));
    }
    for (file, name, extra, code) in &runs {
        let out = dir.path().join(name);
        let run = run_id("pockets");
        let mut args = vec!["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--run-id", &run];
        args.extend(["--quiet", "--no-record"]);
        args.extend(extra);
        let output = launch(&args, TIMEOUT)?;
        ensure!(output.status.code() == Some(i32::from(*code)), "{name}: {}", String::from_utf8_lossy(&output.stderr));
        let s = summary(&out)?;
        ensure!(s.collisions.is_empty(), "{name}: {:?}", s.collisions);
        ensure!(s.containment.violations == 0, "{name}: {:?}", s.containment);
        if *code == 0 {
            ensure!(s.status == Status::Success, "{name}: {} ({})", s.status, s.reason);
            // One of them waited in a pocket (y = 1) while the other went by.
            ensure!(
                s.uavs.iter().any(|u| u.path.iter().any(|c| c.0[1] == 1)),
                "{name}: nobody used a pocket: {:?}",
                s.uavs.iter().map(|u| &u.path).collect::<Vec<_>>()
            );
            ensure!(s.policy.kind == PolicyKind::PibtGroup, "{name}: {:?}", s.policy);
            ensure!(s.policy.guarantee.is_none(), "{name}: pibt_group promises nothing: {:?}", s.policy);
        } else {
            ensure!(s.status == Status::Livelock, "{name}: {} ({})", s.status, s.reason);
        }
    }
    let bus = std::fs::read(dir.path().join("bus").join("trajectory.csv"))?;
    ensure!(
        bus == std::fs::read(dir.path().join("inproc").join("trajectory.csv"))?,
        "bus and in-process trajectories differ"
    );
    Ok(())
}
