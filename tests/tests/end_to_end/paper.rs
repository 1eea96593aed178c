//! The paper scenario end to end: one world and five agent processes over zenoh on loopback.

use std::time::Duration;

use anyhow::Result;
use sha2::{Digest, Sha256};
use swarm_common::grid::{Cell, Room};
use swarm_common::params::MotionKind;
use swarm_common::run_folder::{FlownPath, SCENARIO_FILE, TRAJECTORY_FILE};
use swarm_common::scenario::Scenario;
use swarm_common::summary::Status;
use swarm_tests::{launch, processes_mentioning, run_id, scenario, summary, trajectory};

const TIMEOUT: Duration = Duration::from_secs(180);

/// The SHA-256 of the paper scenario's `trajectory.csv` in lockstep. Restructuring the code
/// must not change a byte of it; a change of the model or of the file format changes it on
/// purpose, and then this digest with it.
const PAPER_TRAJECTORY_SHA256: &str = "aedf205c7b207f1e1e0edb4464c295463bdd09d7ce4e272082dd624f3a928907";

fn run_paper(out: &std::path::Path, run: &str, extra: &[&str]) -> Result<std::process::Output> {
    let paper = scenario("paper.toml");
    let mut args = vec!["run", paper.to_str().unwrap(), "--out", out.to_str().unwrap(), "--run-id", run, "--quiet"];
    args.extend_from_slice(extra);
    launch(&args, TIMEOUT)
}

#[test]
fn paper_scenario_succeeds_and_its_files_match_the_spec_and_repeat_bit_for_bit() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let (run_a, run_b) = (run_id("paper-a"), run_id("paper-b"));
    let out = run_paper(&a, &run_a, &[])?;
    assert!(
        out.status.success(),
        "launch failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );

    let scen = Scenario::load(&scenario("paper.toml"))?;
    let s = summary(&a)?;
    assert_eq!(s.status, Status::Success, "{}", s.reason);
    assert_eq!(s.scenario, "paper");
    assert_eq!(s.seed, scen.seed);
    assert_eq!(s.uavs.len(), 5);
    assert!(s.collisions.is_empty(), "{:?}", s.collisions);
    assert_eq!(s.late_commands, 0, "a missed lockstep deadline would make the run irreproducible");
    assert!(s.min_separation_m.unwrap() > 2.0 * scen.vehicle.collision_radius());
    assert!(s.tick_rtt_us.p50 > 0.0 && s.tick_rtt_us.p99 >= s.tick_rtt_us.p50);
    assert!((s.sim_time_s - s.ticks as f64 * scen.sim.tick_period()).abs() < 1e-9);

    let rows = trajectory(&a)?;
    assert_eq!(rows.len() as u64, (s.ticks + 1) * 5, "one row per UAV per tick, and one at the end");
    // The distance flown in summary.json is the polyline through the file's positions.
    let mut flown = FlownPath::default();
    flown.add(&rows);
    assert_eq!(s.flown_m.to_bits(), flown.total().to_bits());
    assert!(s.uavs.iter().all(|u| u.flown_m.to_bits() == flown.of(u.id).to_bits() && u.flown_m > 0.9 * u.moves as f64));
    let room: Room = scen.room;
    for (u, setup) in s.uavs.iter().zip(&scen.uavs) {
        assert!(u.reached, "UAV {} did not arrive", u.id);
        assert_eq!((u.start, u.goal), (setup.start, setup.goal));
        assert_eq!(u.path.first(), Some(&u.start));
        assert_eq!(u.path.last(), Some(&u.goal));
        assert_eq!(u.moves as usize, u.path.len() - 1);
        for w in u.path.windows(2) {
            assert_eq!(w[0].manhattan(w[1]), 1, "UAV {} path jumps {} → {}", u.id, w[0], w[1]);
            assert!(!scen.obstacles.is_blocked(w[1]));
        }
        // The flown path follows the cells: every cell the UAV was settled in, in order,
        // is its path, and its centre stayed within the cells it moved between.
        let mine: Vec<_> = rows.iter().filter(|r| r.id == u.id).collect();
        let mut settled: Vec<Cell> = Vec::new();
        for r in &mine {
            let x = r.state.x;
            let cell = room.cell_containing(&x).expect("inside the room");
            let speed = r.state.v.norm();
            if (x - room.centre(cell)).norm() < scen.sim.arrive_tol && speed < 0.1 && settled.last() != Some(&cell) {
                settled.push(cell);
            }
            assert!(u.path.contains(&cell), "UAV {} flew through {cell}, which is not on its path", u.id);
            let xd = r.setpoint;
            assert!(
                u.path.iter().any(|c| (room.centre(*c) - xd).norm() < 1e-12),
                "set-point {xd:?} is not a path cell centre"
            );
        }
        // Rows hold the state at the start of each tick and at the end, so even a cell entered
        // at the very last tick shows in a row.
        assert_eq!(settled, u.path, "UAV {}", u.id);
    }
    swarm_tests::ends_where_the_summary_says(&s, &scen, &rows)?;

    let out = run_paper(&b, &run_b, &[])?;
    assert!(out.status.success());
    assert_eq!(summary(&b)?.late_commands, 0);
    let (ta, tb) = (std::fs::read(a.join(TRAJECTORY_FILE))?, std::fs::read(b.join(TRAJECTORY_FILE))?);
    assert!(ta == tb, "two lockstep runs of the same scenario differ");
    let digest = format!("{:x}", Sha256::digest(&ta));
    assert_eq!(digest, PAPER_TRAJECTORY_SHA256, "the paper run's trajectory.csv is no longer the same bytes");
    assert!(
        processes_mentioning(a.to_str().unwrap()).is_empty() && processes_mentioning(b.to_str().unwrap()).is_empty()
    );
    Ok(())
}

#[test]
fn real_time_mode_completes_the_paper_scenario() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let run = run_id("realtime");
    let out = run_paper(dir.path(), &run, &["--realtime", "--speed", "4"])?;
    let s = summary(dir.path())?;
    assert!(out.status.success(), "{}: {}", s.status, s.reason);
    assert_eq!(s.clock, swarm_common::summary::ClockKind::Realtime);
    assert_eq!(s.status, Status::Success);
    // `--speed 4` is honoured: asked for, reported, and never exceeded (the clock only waits).
    assert_eq!(s.requested_speed, Some(4.0));
    assert!((s.achieved_speed - s.sim_time_s / s.wall_time_s).abs() < 1e-9);
    assert!(s.achieved_speed > 0.5 && s.achieved_speed <= 4.0 * 1.05, "achieved {}×", s.achieved_speed);
    assert!(s.uavs.iter().all(|u| u.reached));
    assert!(s.collisions.is_empty());
    assert!(processes_mentioning(&run).is_empty());
    eprintln!(
        "real time ×4: {} ticks, {} late commands, wall {:.2} s, achieved {:.2}×, clock waited {:.2} s",
        s.ticks, s.late_commands, s.wall_time_s, s.achieved_speed, s.clock_wait_s
    );
    Ok(())
}

/// `launch run --motion continuous` flies the paper scenario with continuous motion and its run
/// folder says so: its scenario.toml is the paper file with `[motion] kind` added and a first
/// line saying why, which replays the same run without the flag; `--motion stop` on that copy
/// flies the paper's stop-motion run again; and the world process over the bus flies it too.
#[test]
fn motion_continuous_is_flown_and_recorded_in_the_run_folder() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let paper = scenario("paper.toml");
    let folder = |name: &str| dir.path().join(name);
    let run = |scenario: &std::path::Path, out: &std::path::Path, extra: &[&str]| -> Result<()> {
        let mut args = vec!["run", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"];
        args.extend_from_slice(extra);
        let o = launch(&args, TIMEOUT)?;
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "launch run {extra:?}: {stdout}{}", String::from_utf8_lossy(&o.stderr));
        assert!(stdout.starts_with("success:"), "{stdout}");
        Ok(())
    };
    let flown = |out: &std::path::Path| -> Result<Scenario> { Ok(Scenario::load(&out.join(SCENARIO_FILE))?) };

    let continuous = folder("continuous");
    run(&paper, &continuous, &["--motion", "continuous", "--engine", "inproc"])?;
    assert_eq!(summary(&continuous)?.status, Status::Success);
    assert_eq!(flown(&continuous)?.motion.kind, MotionKind::Continuous);
    let copy = std::fs::read_to_string(continuous.join(SCENARIO_FILE))?;
    let (first, rest) = copy.split_once('\n').expect("a first line");
    assert_eq!(
        first,
        format!(
            "# launch run --motion continuous: [motion] kind is \"continuous\" here, \"stop\" in {}",
            paper.display()
        )
    );
    let file = std::fs::read_to_string(&paper)?;
    assert_eq!(rest, format!("{file}\n[motion]\nkind = \"continuous\"\n"), "the paper file, [motion] added");
    assert_eq!(Scenario::load(&paper)?.motion.kind, MotionKind::Stop, "the file given is left as it was");

    let replay = folder("replay");
    run(&continuous.join(SCENARIO_FILE), &replay, &["--engine", "inproc"])?;
    let trajectory = |out: &std::path::Path| std::fs::read(out.join(TRAJECTORY_FILE));
    assert!(trajectory(&replay)? == trajectory(&continuous)?, "the run folder replays the continuous run");

    let (stop, plain) = (folder("stop"), folder("plain"));
    run(&continuous.join(SCENARIO_FILE), &stop, &["--motion", "stop", "--engine", "inproc"])?;
    run(&paper, &plain, &["--engine", "inproc", "--motion", "stop"])?;
    assert_eq!(flown(&stop)?.motion.kind, MotionKind::Stop);
    assert!(trajectory(&stop)? == trajectory(&plain)?, "--motion stop flies the paper's run");
    assert!(trajectory(&stop)? != trajectory(&continuous)?, "and not the continuous one");
    assert_eq!(std::fs::read(plain.join(SCENARIO_FILE))?, file.as_bytes(), "the file's own motion: copied as it is");

    // Over the bus the world process reads the same copy: the same bytes as in-process.
    let bus = folder("bus");
    run(&paper, &bus, &["--motion", "continuous", "--run-id", &run_id("motion-bus")])?;
    assert_eq!(std::fs::read(bus.join(SCENARIO_FILE))?, copy.as_bytes());
    assert!(trajectory(&bus)? == trajectory(&continuous)?, "the bus run flew the continuous run");
    assert!(processes_mentioning(bus.to_str().unwrap()).is_empty());
    Ok(())
}
