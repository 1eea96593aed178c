//! The two engines give the same run: `launch run --engine inproc` (the world's tick and every
//! agent in one process) writes the `trajectory.csv`, `events.csv` and `summary.json` (timing
//! fields aside) of `launch run --engine bus` (a world and one agent process per UAV over
//! zenoh), byte for byte: for every scenario file, for random seeds through `launch batch`
//! under both policies, and for an agent lost at a given tick.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{ensure, Context, Result};
use serde_json::Value;
use swarm_common::run_folder::{EVENTS_FILE, SUMMARY_FILE, TRAJECTORY_FILE};
use swarm_tests::{launch, repo, run_id, scenario, Guard};

const TIMEOUT: Duration = Duration::from_secs(300);

/// The keys of `summary.json` that measure the machine rather than the run.
const TIMING: [&str; 6] = ["wall_time_s", "startup_s", "tick_rtt_us", "achieved_speed", "clock_wait_s", "run_id"];
/// Rejections that only a transport produces: the answers to the world's resends of an
/// observation that waited (the agent repeats its command for a repeated tick).
const TRANSPORT_REJECTS: [&str; 2] = ["duplicate", "stale_tick"];

/// Scenario files with more UAVs than this are compared across thread counts, not engines.
const BUS_UAVS: usize = 64;

fn run(scenario: &Path, out: &Path, engine: &str, extra: &[&str]) -> Result<()> {
    let run = run_id(&format!("engines-{engine}"));
    let mut args = vec![
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--engine",
        engine,
        "--run-id",
        &run,
        "--quiet",
        "--no-record",
        // A long tick deadline: on a loaded machine a bus agent must never be marked silent
        // (a lost agent must be seen lost, by its liveliness), or the runs would differ.
        "--tick-timeout",
        "30",
    ];
    args.extend_from_slice(extra);
    let output = launch(&args, TIMEOUT)?;
    // 0 success, 1 another ending: both wrote their files.
    ensure!(
        matches!(output.status.code(), Some(0 | 1)),
        "launch run --engine {engine} {} failed ({}): {}{}",
        scenario.display(),
        output.status,
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    Ok(())
}

/// `summary.json` without its timing fields.
fn comparable_summary(dir: &Path) -> Result<Value> {
    let path = dir.join(SUMMARY_FILE);
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string(&path)?).with_context(|| path.display().to_string())?;
    let object = v.as_object_mut().context("summary.json is an object")?;
    for key in TIMING {
        ensure!(object.remove(key).is_some(), "{} has no {key}", path.display());
    }
    if let Some(Value::Object(rejects)) = object.get_mut("rejected_messages") {
        TRANSPORT_REJECTS.iter().for_each(|k| drop(rejects.remove(*k)));
    }
    Ok(v)
}

/// The three files of `a` and `b` are the same bytes (the summary: its comparable part).
fn assert_same_run(a: &Path, b: &Path) -> Result<()> {
    for file in [TRAJECTORY_FILE, EVENTS_FILE] {
        let (x, y) = (std::fs::read(a.join(file))?, std::fs::read(b.join(file))?);
        ensure!(x == y, "{file} differs: {} ({} bytes) and {} ({} bytes)", a.display(), x.len(), b.display(), y.len());
    }
    let (x, y) = (comparable_summary(a)?, comparable_summary(b)?);
    ensure!(x == y, "summary.json differs beyond timing:\n{x:#}\n{y:#}");
    Ok(())
}

#[test]
fn every_scenario_file_runs_the_same_on_both_engines() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let mut files: Vec<_> =
        std::fs::read_dir(repo().join("scenarios"))?.map(|e| e.map(|e| e.path())).collect::<std::io::Result<_>>()?;
    files.retain(|p| p.extension().is_some_and(|e| e == "toml"));
    files.sort();
    ensure!(files.len() >= 5, "scenarios/ holds {files:?}");
    for scenario in &files {
        if swarm_common::scenario::Scenario::load(scenario)?.uav_count() > BUS_UAVS {
            // A thousand agent processes are not for a test: see the threads test below.
            eprintln!("{}: more than {BUS_UAVS} UAVs, in-process only", scenario.display());
            continue;
        }
        let name = scenario.file_stem().unwrap().to_string_lossy().into_owned();
        let (bus, inproc) = (dir.path().join(format!("{name}-bus")), dir.path().join(format!("{name}-inproc")));
        run(scenario, &bus, "bus", &[])?;
        run(scenario, &inproc, "inproc", &[])?;
        assert_same_run(&bus, &inproc).with_context(|| format!("scenarios/{name}.toml"))?;
        eprintln!("scenarios/{name}.toml: the same on both engines");
    }
    Ok(())
}

#[test]
fn continuous_motion_runs_the_same_on_both_engines() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let scenario = repo().join("scenarios/paper.toml");
    let (bus, inproc) = (dir.path().join("bus"), dir.path().join("inproc"));
    run(&scenario, &bus, "bus", &["--motion", "continuous"])?;
    run(&scenario, &inproc, "inproc", &["--motion", "continuous"])?;
    assert_same_run(&bus, &inproc)
}

#[test]
fn random_seeds_run_the_same_on_both_engines_through_launch_batch() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let batch = |engine: &str| -> Result<std::path::PathBuf> {
        let out = dir.path().join(engine);
        let args = [
            "batch",
            "--seeds",
            "0..3",
            "--uavs",
            "4,8",
            "--room",
            "8,8,4",
            "--density",
            "0.1",
            "--policy",
            "paper,pibt",
            "--keep",
            "all",
            "--jobs",
            "2",
            "--engine",
            engine,
            "--quiet",
            "--out",
        ];
        let mut args: Vec<&str> = args.to_vec();
        let out_text = out.to_str().unwrap().to_owned();
        args.push(&out_text);
        let output = launch(&args, TIMEOUT)?;
        ensure!(
            matches!(output.status.code(), Some(0 | 1)),
            "launch batch --engine {engine} failed ({}): {}",
            output.status,
            String::from_utf8_lossy(&output.stderr)
        );
        Ok(out)
    };
    let (bus, inproc) = (batch("bus")?, batch("inproc")?);
    let mut runs = 0;
    for entry in std::fs::read_dir(bus.join("runs"))? {
        let name = entry?.file_name();
        assert_same_run(&bus.join("runs").join(&name), &inproc.join("runs").join(&name))
            .with_context(|| format!("batch run {}", name.to_string_lossy()))?;
        runs += 1;
    }
    assert_eq!(runs, 12, "3 seeds × 2 UAV counts × 2 policies");
    Ok(())
}

#[test]
fn an_agent_lost_at_a_given_tick_runs_the_same_on_both_engines() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let scenario = repo().join("scenarios/paper.toml");
    let (bus, inproc) = (dir.path().join("bus"), dir.path().join("inproc"));
    run(&scenario, &bus, "bus", &["--lose-agent", "1@400"])?;
    run(&scenario, &inproc, "inproc", &["--lose-agent", "1@400"])?;
    assert_same_run(&bus, &inproc)?;
    let events = std::fs::read_to_string(inproc.join(EVENTS_FILE))?;
    ensure!(events.contains("\n4,1,lost,"), "UAV 1 is lost at tick 400 (t = 4 s):\n{events}");
    ensure!(events.contains(",1,failsafe,"), "and its failsafe takes over:\n{events}");
    Ok(())
}

/// A scenario file in `dir` of 200 UAVs in a room with obstacles drawn from the seed, 8 s long:
/// large enough for the in-process engine to share out its agents and physics.
fn crowd(dir: &Path) -> Result<PathBuf> {
    let path = dir.join("crowd.toml");
    std::fs::write(
        &path,
        "name = \"crowd\"\nseed = 3\n[room]\nsize = [24, 24, 5]\n[random]\nuavs = 200\nobstacles = 0.1\n\
         [sim]\nmax_time = 8\n",
    )?;
    Ok(path)
}

/// Runs `launch run <scenario> --engine inproc <extra>` and returns the most threads of the
/// engine's pool (named `inproc-N`) seen at once in the running process, looked for until it
/// exits.
fn pool_threads_seen(scenario: &Path, out: &Path, extra: &[&str]) -> Result<usize> {
    let mut args = vec!["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(&["--engine", "inproc", "--quiet", "--no-record"]);
    args.extend_from_slice(extra);
    let mut run = Guard::launch(&format!("launch {}", args.join(" ")), &args)?;
    let tasks = PathBuf::from(format!("/proc/{}/task", run.child.id()));
    let deadline = Instant::now() + TIMEOUT;
    let mut most = 0;
    let status = loop {
        let pool = std::fs::read_dir(&tasks)
            .map(|entries| {
                entries
                    .flatten()
                    .filter(|t| std::fs::read_to_string(t.path().join("comm")).is_ok_and(|c| c.starts_with("inproc-")))
                    .count()
            })
            .unwrap_or(0);
        most = most.max(pool);
        if let Some(status) = run.child.try_wait()? {
            break status;
        }
        ensure!(Instant::now() < deadline, "{} did not finish within {TIMEOUT:?}", run.name);
        std::thread::sleep(Duration::from_millis(2));
    };
    ensure!(matches!(status.code(), Some(0 | 1)), "{} failed ({status}): {}", run.name, run.stderr_text());
    Ok(most)
}

/// `--threads N` gives the engine a pool of N threads, and without it a small swarm runs on the
/// calling thread alone (a pool costs a few scheduler hand-offs a tick, more than 5 UAVs' work)
/// while a swarm of 200 gets one thread a core.
#[test]
fn the_inproc_engine_runs_on_the_threads_asked_for_and_on_one_for_a_small_swarm() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (crowd, paper) = (crowd(dir.path())?, scenario("paper.toml"));
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let pool_for_cores = if cores > 1 { cores } else { 0 };
    let seen = |scenario: &Path, name: &str, extra: &[&str]| pool_threads_seen(scenario, &dir.path().join(name), extra);
    assert_eq!(seen(&crowd, "crowd-3", &["--threads", "3"])?, 3, "200 UAVs, --threads 3");
    assert_eq!(seen(&paper, "paper-2", &["--threads", "2"])?, 2, "5 UAVs, --threads 2");
    assert_eq!(seen(&paper, "paper-1", &["--threads", "1"])?, 0, "5 UAVs, --threads 1: no pool");
    assert_eq!(seen(&paper, "paper-default", &[])?, 0, "5 UAVs, by default: no pool");
    assert_eq!(seen(&crowd, "crowd-default", &[])?, pool_for_cores, "200 UAVs, by default: one a core ({cores})");
    Ok(())
}

/// The in-process engine's threads change nothing: the files of a run are the same bytes with
/// 1, 2 and 3 threads, for a swarm large enough that the agents and the physics are shared out
/// (hundreds of UAVs, a room with obstacles drawn from the seed), and for the first seconds of
/// `scenarios/swarm_1000.toml` itself.
#[test]
fn the_inproc_engine_gives_the_same_bytes_for_any_number_of_threads() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let crowd = crowd(dir.path())?;
    let thousand = dir.path().join("swarm_1000.toml");
    let text = std::fs::read_to_string(repo().join("scenarios/swarm_1000.toml"))?;
    ensure!(text.contains("\nmax_time = 1500\n"), "scenarios/swarm_1000.toml sets [sim] max_time = 1500");
    std::fs::write(&thousand, text.replace("\nmax_time = 1500\n", "\nmax_time = 1\n"))?;
    for (scenario, threads) in [(&crowd, &["1", "2", "3"][..]), (&thousand, &["1", "2"][..])] {
        let name = scenario.file_stem().unwrap().to_string_lossy().into_owned();
        let out = |t: &str| dir.path().join(format!("{name}-{t}"));
        for t in threads {
            run(scenario, &out(t), "inproc", &["--threads", t])?;
        }
        let rows = std::fs::read_to_string(out("1").join(TRAJECTORY_FILE))?.lines().count();
        let events = std::fs::read_to_string(out("1").join(EVENTS_FILE))?.lines().count();
        ensure!(rows > 1000, "{name}: {rows} trajectory rows");
        for t in &threads[1..] {
            assert_same_run(&out("1"), &out(t)).with_context(|| format!("{name}: 1 thread against {t}"))?;
        }
        eprintln!("{name}: {rows} trajectory rows and {events} events, the same bytes on {threads:?} threads");
    }
    Ok(())
}
