//! Faults over real processes on loopback (issue #5): an agent killed, hung or restarted, and
//! garbage on the bus. Each test is bounded, checks that the fault handling caused no collision,
//! that the surviving UAVs reach their goals, and that the files afterwards are complete.

use std::path::Path;
use std::time::Duration;

use anyhow::Result;
use swarm_common::protocol::{self, AgentToWorld, Command, WorldToAgent};
use swarm_common::run_folder::{self, TrajectoryRow, EVENTS_FILE, TRAJECTORY_FILE};
use swarm_common::summary::{EventKind, Reject, Status, Summary};
use swarm_tests::{
    agent_process, run_id, scenario, summary, trajectory, wait_for_clock, wait_for_ticks, world_process, Guard,
};
use zenoh::Wait;

fn agent(run: &str, endpoint: &str, id: u32) -> Result<Guard> {
    agent_process(run, endpoint, &["--id", &id.to_string()])
}

fn agents(run: &str, endpoint: &str, n: u32) -> Result<Vec<Guard>> {
    (0..n).map(|i| agent(run, endpoint, i)).collect()
}

fn fault_events<'a>(s: &'a Summary, uav: u32) -> Vec<&'a str> {
    s.faults.iter().filter(|e| e.uav == uav).map(|e| e.event.as_str()).collect()
}

/// The files a run leaves are complete and parseable: one trajectory row per UAV per tick and
/// one more with the state at the end, every number finite, and an events file with its header.
fn files_are_complete(out: &Path, s: &Summary) -> Result<()> {
    let rows = trajectory(out)?;
    let uavs = s.uavs.len();
    assert_eq!(rows.len() as u64, (s.ticks + 1) * uavs as u64, "one row per UAV per tick, and one at the end");
    assert!(
        rows[rows.len() - uavs..].iter().all(|r| (r.time - s.sim_time_s).abs() < 1e-9),
        "the last rows are the state at the end"
    );
    let finite = |r: &TrajectoryRow| {
        r.time.is_finite() && r.state.is_finite() && r.applied.is_finite() && r.setpoint.iter().all(|v| v.is_finite())
    };
    assert!(rows.iter().all(finite), "finite rows");
    run_folder::read_events(&out.join(EVENTS_FILE))?;
    Ok(())
}

/// The UAVs other than `victim` all reached their goals, with no collision.
fn others_arrived(s: &Summary, victim: u32) {
    assert!(s.collisions.is_empty(), "{:?}", s.collisions);
    for u in s.uavs.iter().filter(|u| u.id != victim) {
        assert!(u.reached, "UAV {} did not reach its goal: {}", u.id, s.reason);
    }
}

#[test]
fn a_killed_agent_is_taken_over_by_the_failsafe_and_the_others_fly_on() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let run = run_id("agent-killed");
    let (w, endpoint) = world_process(&run, &scenario("paper.toml"), dir.path(), &[])?;
    let mut agents = agents(&run, &endpoint, 5)?;
    wait_for_ticks(dir.path(), 5, 30, Duration::from_secs(30))?;
    // UAV 1 is the last to arrive in the paper scenario (88.7 s of sim time).
    agents[1].child.kill()?;
    let out = w.wait(Duration::from_secs(90))?;
    let s = summary(dir.path())?;
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(s.status, Status::Aborted, "{}", s.reason);
    assert!(s.reason.contains("4 of 5 UAVs reached their goals"), "{}", s.reason);
    others_arrived(&s, 1);
    assert!(!s.uavs[1].reached);
    let events = fault_events(&s, 1);
    assert_eq!(&events[..2], ["lost", "failsafe"], "{:?}", s.faults);
    assert_eq!(events.last(), Some(&"landed"), "{:?}", s.faults);
    assert_eq!(s.uavs[1].failsafe.as_deref(), Some("landed"));
    let lost = &s.faults[0];
    let taken_over = &s.faults[1];
    assert_eq!(lost.time_s, taken_over.time_s, "the failsafe takes over in the tick the loss is seen");
    files_are_complete(dir.path(), &s)
}

#[test]
fn a_hung_agent_is_held_for_the_loss_timeout_then_the_failsafe_takes_over() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let run = run_id("agent-hung");
    let (w, endpoint) = world_process(&run, &scenario("paper.toml"), dir.path(), &["--tick-timeout", "0.5"])?;
    let agents = agents(&run, &endpoint, 5)?;
    wait_for_ticks(dir.path(), 5, 30, Duration::from_secs(30))?;
    // SAFETY: kill(2) on a process this test started (the guard kills it at the end).
    unsafe { libc::kill(agents[1].child.id() as libc::pid_t, libc::SIGSTOP) };
    let out = w.wait(Duration::from_secs(90))?;
    let s = summary(dir.path())?;
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    others_arrived(&s, 1);
    let events = fault_events(&s, 1);
    assert_eq!(&events[..2], ["silent", "failsafe"], "{:?}", s.faults);
    let silent = s.faults.iter().find(|e| e.uav == 1 && e.event == EventKind::Silent).unwrap();
    let failsafe = s.faults.iter().find(|e| e.uav == 1 && e.event == EventKind::Failsafe).unwrap();
    // The last command held for the loss timeout (1 s of sim time by default) first.
    let held = failsafe.time_s - silent.time_s;
    assert!((0.98..=1.0 + 1e-9).contains(&held), "held the last command {held} s: {:?}", s.faults);
    assert!(failsafe.detail.contains("no command for"), "{failsafe:?}");
    assert!(s.late_commands >= 1);
    files_are_complete(dir.path(), &s)
}

#[test]
fn a_restarted_agent_rejoins_takes_back_from_the_failsafe_and_reaches_its_goal() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let run = run_id("agent-restarted");
    let (w, endpoint) = world_process(&run, &scenario("paper.toml"), dir.path(), &[])?;
    let mut agents = agents(&run, &endpoint, 5)?;
    wait_for_ticks(dir.path(), 5, 30, Duration::from_secs(30))?;
    agents[1].child.kill()?;
    agents[1].child.wait()?;
    let _again = agent(&run, &endpoint, 1)?;
    let out = w.wait(Duration::from_secs(90))?;
    let s = summary(dir.path())?;
    assert_eq!(out.status.code(), Some(0), "{}: {}", s.reason, String::from_utf8_lossy(&out.stderr));
    assert_eq!(s.status, Status::Success, "{}", s.reason);
    others_arrived(&s, 1);
    assert!(s.uavs[1].reached);
    assert_eq!(fault_events(&s, 1), ["lost", "failsafe", "rejoined", "released"], "{:?}", s.faults);
    assert_eq!(s.uavs[1].failsafe, None);
    files_are_complete(dir.path(), &s)
}

/// A rogue zenoh client on the run's keys: it sends every kind of bad command the issue
/// lists, and replays agent 0's real commands (duplicates). None of it changes the run.
#[test]
fn garbage_on_the_bus_is_dropped_and_counted_and_the_run_is_unchanged() -> Result<()> {
    let paper = scenario("paper.toml");
    // The reference: the same scenario with nobody else on the bus.
    let clean = tempfile::tempdir()?;
    {
        let run = run_id("garbage-clean");
        let (w, endpoint) = world_process(&run, &paper, clean.path(), &[])?;
        let _agents = agents(&run, &endpoint, 5)?;
        assert_eq!(w.wait(Duration::from_secs(60))?.status.code(), Some(0));
    }

    let dir = tempfile::tempdir()?;
    let run = run_id("garbage");
    let (w, endpoint) = world_process(&run, &paper, dir.path(), &[])?;
    let key = |id: u32, what: &str| format!("swarm/{run}/uav/{id}/{what}");
    let (cmd0, obs0) = (key(0, "cmd"), key(0, "obs"));
    let bus = swarm_common::bus::BusOptions { endpoint: Some(endpoint.clone()), ..Default::default() };
    let config = swarm_common::bus::agent_config(&bus, Duration::from_secs(10))?;
    let rogue = zenoh::open(config).wait().map_err(|e| anyhow::anyhow!("rogue session: {e}"))?;
    // Replays of agent 0's commands, and the latest tick it was sent, from the bus.
    // Ring buffers keep the newest samples: the test reads them at its own pace.
    let ring = || zenoh::handlers::RingChannel::new(256);
    let replay = rogue
        .declare_subscriber(cmd0.clone())
        .allowed_origin(zenoh::sample::Locality::Remote)
        .with(ring())
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let observed = rogue.declare_subscriber(obs0.clone()).with(ring()).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    let _agents = agents(&run, &endpoint, 5)?;
    wait_for_clock(dir.path(), Duration::from_secs(30));

    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    let real: Command = loop {
        anyhow::ensure!(std::time::Instant::now() < deadline, "no command from agent 0 past tick 5 within 20 s");
        let sample = replay.recv_timeout(Duration::from_secs(10)).map_err(|e| anyhow::anyhow!("{e}"))?;
        let sample = sample.ok_or_else(|| anyhow::anyhow!("no command from agent 0 within 10 s"))?;
        if let Ok(AgentToWorld::Command(c)) = protocol::decode(&sample.payload().to_bytes()) {
            if c.tick > 5 {
                break c;
            }
        }
    };
    let current_tick = || -> u64 {
        let mut tick = 0;
        while let Ok(Some(s)) = observed.try_recv() {
            if let Ok(WorldToAgent::Observation(o)) = protocol::decode(&s.payload().to_bytes()) {
                tick = tick.max(o.tick);
            }
        }
        tick
    };
    let cmd = |c: &Command| protocol::encode(&AgentToWorld::Command(c.clone()));
    let valid = cmd(&real);
    let with = |f: &dyn Fn(&mut Command)| {
        let mut c = real.clone();
        f(&mut c);
        cmd(&c)
    };
    let garbage: Vec<(String, Vec<u8>)> = vec![
        (cmd0.clone(), vec![0xff, 0xff, 0xff, 0xff]), // no version varint: malformed
        (cmd0.clone(), valid[..valid.len() / 2].to_vec()), // truncated
        (cmd0.clone(), vec![protocol::PROTOCOL_VERSION as u8; 300 * 1024]), // oversized: dropped at the door
        (cmd0.clone(), protocol::encode_as(1, &AgentToWorld::Command(real.clone()))), // version
        (cmd0.clone(), with(&|c| c.id = 3)),          // id in payload ≠ key
        (cmd0.clone(), with(&|c| c.tick = 1)),        // stale
        (cmd0.clone(), with(&|c| c.tick = u64::MAX / 2)), // future
        (cmd0.clone(), with(&|c| c.thrust = f64::NAN)), // non-finite
        (key(9, "cmd"), with(&|c| c.id = 9)),         // a UAV that does not exist
    ];
    let mut sent = 0;
    let mut replays = 0u64;
    for round in 0..5 {
        for (k, bytes) in &garbage {
            rogue.put(k, bytes.clone()).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
            sent += 1;
        }
        // Beyond the vehicle's limits, for the tick in flight: refused, the world waits on.
        let tick = current_tick();
        if tick > 0 {
            let huge = with(&|c| {
                c.tick = tick;
                c.thrust = 1e9;
            });
            rogue.put(&cmd0, huge).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        // Duplicates: agent 0's own commands, replayed.
        // (Bounded: the rogue's own puts come back to its subscriber too.)
        let mut copies = Vec::new();
        while let (true, Ok(Some(s))) = (copies.len() < 20, replay.try_recv()) {
            copies.push(s.payload().to_bytes().into_owned());
        }
        replays += copies.len() as u64;
        for bytes in copies {
            rogue.put(&cmd0, bytes).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        std::thread::sleep(Duration::from_millis(20 + round * 10));
    }
    let out = w.wait(Duration::from_secs(60))?;
    rogue.close().wait().ok();
    let s = summary(dir.path())?;
    assert_eq!(out.status.code(), Some(0), "{}: {}", s.reason, String::from_utf8_lossy(&out.stderr));
    assert_eq!(s.status, Status::Success);
    let r = &s.rejected_messages;
    let count = |k: Reject| r.get(&k).copied().unwrap_or(0);
    use Reject::*;
    for reason in [Malformed, Truncated, Version, IdMismatch, StaleTick, FutureTick, NonFinite] {
        assert!(count(reason) >= 5, "{reason} not counted 5 times: {r:?} ({sent} sent)");
    }
    // Larger than any command: zenoh drops it before the world decodes it (docs/faults.md "Floods").
    assert_eq!(count(Oversized), 0, "an oversized command reached the world: {r:?}");
    assert!(count(BeyondLimits) >= 1, "{r:?}");
    // A replay that arrives before its tick is integrated is a duplicate, after it a stale tick.
    // (Replays sent after the run ended are not counted, so this asks only for some.)
    assert!(replays > 0 && count(Duplicate) + count(StaleTick) > 5, "{replays} replays: {r:?}");
    assert_eq!(s.late_commands, 0);
    assert_eq!(
        std::fs::read(dir.path().join(TRAJECTORY_FILE))?,
        std::fs::read(clean.path().join(TRAJECTORY_FILE))?,
        "garbage on the bus changed the run"
    );
    Ok(())
}

/// A UAV whose state explodes (here it starts spinning at 2·10⁴ rad/s) is faulted and frozen;
/// its agent's wild commands never reach the plant; the other UAV flies on to its goal.
#[test]
fn an_exploding_state_faults_that_uav_and_the_rest_of_the_run_goes_on() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let file = dir.path().join("explode.toml");
    std::fs::write(
        &file,
        "name = \"explode\"\n[room]\nsize = [10, 10, 3]\ncell = 1.0\n\
         [[uav]]\nstart = [0, 4, 1]\ngoal = [3, 4, 1]\nangular_velocity = [20000.0, 0.0, 0.0]\n\
         [[uav]]\nstart = [9, 5, 1]\ngoal = [6, 5, 1]\n",
    )?;
    let out = dir.path().join("out");
    let run = run_id("explode");
    let (w, endpoint) = world_process(&run, &file, &out, &["--tick-timeout", "0.5"])?;
    let _agents = agents(&run, &endpoint, 2)?;
    let status = w.wait(Duration::from_secs(60))?.status;
    let s = summary(&out)?;
    assert_eq!(status.code(), Some(1), "{}", s.reason);
    assert_eq!(s.status, Status::Aborted, "{}", s.reason);
    assert!(s.reason.contains("1 of 2 UAVs reached") && s.reason.contains("UAV 0 faulted"), "{}", s.reason);
    assert!(s.uavs[0].faulted.as_deref().is_some_and(|f| f.contains("exploded")), "{:?}", s.uavs[0]);
    assert!(s.uavs[1].reached && s.collisions.is_empty(), "{}", s.reason);
    assert!(fault_events(&s, 0).contains(&"faulted"), "{:?}", s.faults);
    assert!(s.rejected_messages.get(&Reject::BeyondLimits).copied().unwrap_or(0) >= 1, "{:?}", s.rejected_messages);
    // Frozen: every row of UAV 0 after the fault is the same state.
    let rows: Vec<_> = trajectory(&out)?.into_iter().filter(|r| r.id == 0).skip(1).collect();
    assert!(rows.windows(2).all(|w| w[0].state == w[1].state), "UAV 0 is not frozen");
    files_are_complete(&out, &s)
}
