//! Secure mode: logins and access control at the world's router. A rogue client holding
//! agent 2's credentials tries to command UAV 3, to read other UAVs' observations, to pose
//! as UAV 3 and as the world's join service; every attempt is denied and the run's outcome
//! is byte for byte the one without a rogue. The same probes with credentials that allow
//! them do get through, so the checks can fail.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use swarm_common::bus::{self, BusOptions, Secure};
use swarm_common::grid::Cell;
use swarm_common::intent::{Intent, Mode, UavId};
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::{self, AgentToWorld, Command, Hello, JoinReply, PROTOCOL_VERSION};
use swarm_common::run_folder::{SUMMARY_FILE, TRAJECTORY_FILE};
use swarm_common::summary::{Reject, Status};
use swarm_tests::{launch, processes_mentioning, run_id, scenario, summary, world_process, Guard};
use zenoh::Wait;

const TIMEOUT: Duration = Duration::from_secs(120);
/// Ticks a rogue guesses commands for: more than a crossing run lasts.
const GUESSED_TICKS: u64 = 3000;

/// `launch run <scenario>` without secure mode: the outcome every secure run must match.
fn reference(scenario_file: &Path, out: &Path) -> Result<Vec<u8>> {
    let o = launch(&["run", scenario_file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], TIMEOUT)?;
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    Ok(std::fs::read(out.join(TRAJECTORY_FILE))?)
}

fn credentials(scenario_file: &Path, run: &str, dir: &Path) -> Result<()> {
    let args = ["credentials", scenario_file.to_str().unwrap(), "--run", run, "--out", dir.to_str().unwrap()];
    let o = launch(&args, TIMEOUT)?;
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    Ok(())
}

/// A secure world, once it listens, and the endpoint it listens on.
fn secure_world(run: &str, scenario_file: &Path, out: &Path, creds: &Path) -> Result<(Guard, String)> {
    world_process(run, scenario_file, out, &["--secure", creds.to_str().unwrap()])
}

fn secure_agents(run: &str, endpoint: &str, creds: &Path, n: usize) -> Result<Vec<Guard>> {
    (0..n)
        .map(|i| {
            let id = i.to_string();
            let args =
                ["agent", "--run", run, "--endpoint", endpoint, "--secure", creds.to_str().unwrap(), "--id", &id];
            Guard::launch(&format!("secure agent {i}"), &args)
        })
        .collect()
}

/// A zenoh client session logged in with agent `id`'s credentials, built as an agent builds
/// its own.
fn session_as(endpoint: &str, creds: &Path, id: UavId) -> Result<zenoh::Session> {
    let opts = BusOptions {
        endpoint: Some(endpoint.to_owned()),
        secure: Some(Secure::Agent { dir: creds.to_owned(), id }),
        ..BusOptions::default()
    };
    zenoh::open(bus::agent_config(&opts, Duration::from_secs(20))?).wait().map_err(|e| anyhow::anyhow!("{e}"))
}

/// A command UAV 3's own agent could send for `tick`, but with no thrust: the UAV would fall.
fn forged_command(tick: u64) -> Vec<u8> {
    let cell = Cell::new(0, 0, 0);
    let intent = Intent { rank: 3, occupied: cell, target: None, proposal: None, mode: Mode::Holding, push: None };
    let command = Command {
        id: 3,
        tick,
        thrust: 0.0,
        moment: [0.0; 3],
        setpoint: [0.0; 3],
        intent,
        waits: 0,
        temporary_goals: 0,
        goal: cell,
        plan: Vec::new(),
    };
    protocol::encode(&AgentToWorld::Command(command))
}

/// What a [`Flood`] publishes.
#[derive(Clone, Copy, PartialEq)]
enum Payload {
    /// Forged commands for every tick up to [`GUESSED_TICKS`], each followed by garbage, as
    /// fast as the session takes them.
    ForgedAndGarbage,
    /// Garbage every 2 ms: enough to be counted, little enough that the world's logs of
    /// it stay short.
    Garbage,
}

/// Publishes on `key` until stopped; counts the puts.
struct Flood {
    stop: Arc<AtomicBool>,
    puts: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Flood {
    fn start(session: &zenoh::Session, key: String, payload: Payload) -> Result<Self> {
        let publisher = session.declare_publisher(key).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
        let (stop, puts) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicU64::new(0)));
        let (stop_flag, counter) = (stop.clone(), puts.clone());
        let thread = std::thread::spawn(move || {
            while !stop_flag.load(Ordering::Relaxed) {
                if payload == Payload::Garbage {
                    let _ = publisher.put(b"\xff\xff\xff\xff not a command".to_vec()).wait();
                    counter.fetch_add(1, Ordering::Relaxed);
                    std::thread::sleep(Duration::from_millis(2));
                    continue;
                }
                for tick in 0..GUESSED_TICKS {
                    let _ = publisher.put(forged_command(tick)).wait();
                    let _ = publisher.put(b"\xff\xff\xff\xff not a command".to_vec()).wait();
                    counter.fetch_add(2, Ordering::Relaxed);
                    if tick % 100 == 99 {
                        std::thread::sleep(Duration::from_millis(2));
                    }
                }
            }
        });
        Ok(Self { stop, puts, thread: Some(thread) })
    }

    fn stop(mut self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        let _ = self.thread.take().map(|t| t.join());
        self.puts.load(Ordering::Relaxed)
    }
}

/// Counts the samples a subscriber on `key` receives.
fn count_samples(session: &zenoh::Session, key: String) -> Result<(zenoh::pubsub::Subscriber<()>, Arc<AtomicU64>)> {
    let count = Arc::new(AtomicU64::new(0));
    let c = count.clone();
    let subscriber = session
        .declare_subscriber(key)
        .callback(move |_| {
            c.fetch_add(1, Ordering::Relaxed);
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok((subscriber, count))
}

/// Joins on `key` asking for `requested`; `None` when nothing answered within a second.
fn try_join(session: &zenoh::Session, key: &str, requested: UavId) -> Result<Option<JoinReply>> {
    let hello = protocol::encode(&Hello { protocol: PROTOCOL_VERSION, requested: Some(requested) });
    let replies =
        session.get(key).payload(hello).timeout(Duration::from_secs(1)).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    match replies.recv() {
        Ok(reply) => {
            let sample = reply.result().map_err(|e| anyhow::anyhow!("join error reply: {e:?}"))?;
            Ok(Some(protocol::decode::<JoinReply>(&sample.payload().to_bytes())?))
        }
        Err(_) => Ok(None),
    }
}

#[test]
fn a_rogue_with_agent_2s_credentials_can_neither_command_nor_watch_other_uavs_and_the_run_is_unchanged() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let crossing = scenario("crossing.toml");
    let expected = reference(&crossing, &dir.path().join("reference"))?;

    let run = run_id("rogue");
    let keys = RunId::new(&run).unwrap();
    let (creds, out) = (dir.path().join("creds"), dir.path().join("out"));
    credentials(&crossing, &run, &creds)?;
    let (world, endpoint) = secure_world(&run, &crossing, &out, &creds)?;

    // The rogue is in place before any agent starts, so it is there for the whole run. It
    // listens on one session and forges on another (a session hears its own publications).
    let rogue = session_as(&endpoint, &creds, 2)?;
    let forger = session_as(&endpoint, &creds, 2)?;
    let (_obs_sub, obs_seen) = count_samples(&rogue, keys.obs(1))?;
    let (_all_sub, all_seen) = count_samples(&rogue, format!("swarm/{run}/**"))?;
    let _fake_token =
        forger.liveliness().declare_token(keys.uav_alive(3)).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    let _fake_join = forger
        .declare_queryable(keys.join_any())
        .callback(|query| {
            let refused = JoinReply::Refused { reason: "rogue join service".into() };
            let _ = query.reply(query.key_expr().clone(), protocol::encode(&refused)).wait();
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    // Its own join key, asking for another UAV: the world refuses (the key binds the id).
    match try_join(&rogue, &keys.join_uav(2), 3)? {
        Some(JoinReply::Refused { reason }) => assert!(reason.contains("must ask for UAV 2"), "{reason}"),
        other => panic!("a join on UAV 2's key asking for UAV 3 must be refused, got {other:?}"),
    }
    // UAV 3's join key: the access control drops the query, nobody answers.
    assert_eq!(try_join(&rogue, &keys.join_uav(3), 3)?, None, "agent 2's login may not query UAV 3's join key");
    let flood = Flood::start(&forger, keys.cmd(3), Payload::ForgedAndGarbage)?;

    let agents = secure_agents(&run, &endpoint, &creds, 4)?;
    let o = world.wait(TIMEOUT)?;
    let puts = flood.stop();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    for a in agents {
        let o = a.wait(Duration::from_secs(10))?;
        assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    }

    let s = summary(&out)?;
    assert_eq!(s.status, Status::Success, "{}", s.reason);
    // On a loaded machine an agent's answer to a re-sent observation arrives late and is
    // counted as stale_tick or duplicate; the rogue's forged ticks ahead of the clock and its
    // garbage would be counted as future_tick and malformed.
    let foreign: Vec<&Reject> =
        s.rejected_messages.keys().filter(|r| ![Reject::StaleTick, Reject::Duplicate].contains(r)).collect();
    assert!(foreign.is_empty(), "the rogue's messages reached the world: {:?}", s.rejected_messages);
    assert!(std::fs::read(out.join(TRAJECTORY_FILE))? == expected, "the rogue changed the trajectory");
    assert!(puts > GUESSED_TICKS, "the rogue flooded UAV 3's command key ({puts} puts)");
    assert_eq!(obs_seen.load(Ordering::Relaxed), 0, "agent 2's login received UAV 1's observations");
    assert_eq!(all_seen.load(Ordering::Relaxed), 0, "agent 2's login received something on swarm/{run}/**");
    drop((rogue, forger));
    assert!(processes_mentioning(&run).is_empty());
    Ok(())
}

#[test]
fn the_same_probes_get_through_where_the_credentials_allow_them() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let crossing = scenario("crossing.toml");
    let run = run_id("allowed");
    let keys = RunId::new(&run).unwrap();
    let (creds, out) = (dir.path().join("creds"), dir.path().join("out"));
    credentials(&crossing, &run, &creds)?;
    let (world, endpoint) = secure_world(&run, &crossing, &out, &creds)?;

    // Agent 1's own login may watch UAV 1's observations; agent 3's may publish on UAV 3's
    // command key (its forged commands and garbage reach the world, which counts them).
    let watcher = session_as(&endpoint, &creds, 1)?;
    let (_obs_sub, obs_seen) = count_samples(&watcher, keys.obs(1))?;
    let commander = session_as(&endpoint, &creds, 3)?;
    let flood = Flood::start(&commander, keys.cmd(3), Payload::Garbage)?;

    let agents = secure_agents(&run, &endpoint, &creds, 4)?;
    let o = world.wait(TIMEOUT)?;
    flood.stop();
    drop(agents);
    assert!(o.status.code().is_some(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out)?;
    assert!(obs_seen.load(Ordering::Relaxed) > 0, "agent 1's login saw none of UAV 1's observations");
    let garbage = s.rejected_messages.get(&Reject::Malformed).copied().unwrap_or(0);
    assert!(garbage > 0, "agent 3's login's garbage never reached the world: {:?}", s.rejected_messages);
    Ok(())
}

#[test]
fn a_wrong_password_or_no_login_cannot_open_a_session_and_the_agent_names_its_credentials() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let goal_swap = scenario("goal_swap.toml");
    let run = run_id("login");
    let (creds, out) = (dir.path().join("creds"), dir.path().join("out"));
    credentials(&goal_swap, &run, &creds)?;

    // Credentials made for another run are refused before the world opens its session.
    let o = launch(
        &["world", goal_swap.to_str().unwrap(), "--out", out.to_str().unwrap(), "--run", "other-run"]
            .into_iter()
            .chain(["--endpoint", "tcp/127.0.0.1:0", "--secure", creds.to_str().unwrap()])
            .collect::<Vec<_>>(),
        TIMEOUT,
    )?;
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("made for run \"{run}\"")), "{err}");

    let (_world, endpoint) = secure_world(&run, &goal_swap, &out, &creds)?;
    // The world is up and takes a good login …
    let good = session_as(&endpoint, &creds, 0).context("agent 0's own login")?;
    drop(good);
    // … but not a session without one …
    let anonymous = BusOptions { endpoint: Some(endpoint.clone()), ..BusOptions::default() };
    let opened = zenoh::open(bus::agent_config(&anonymous, Duration::from_secs(2))?).wait();
    assert!(opened.is_err(), "a session without credentials was accepted");
    // … nor agent 1 with a tampered password; the agent says which file it used.
    let file = swarm_common::secure::agent_file(&creds, 1);
    let text = std::fs::read_to_string(&file)?;
    let password = swarm_common::secure::load_login(&creds, 1)?.password;
    std::fs::write(&file, text.replace(&password, "not-the-password"))?;
    let args = [
        "agent",
        "--run",
        &run,
        "--endpoint",
        &endpoint,
        "--secure",
        creds.to_str().unwrap(),
        "--id",
        "1",
        "--join-timeout",
        "2",
    ];
    let o = launch(&args, TIMEOUT)?;
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("did not accept the login of agent 1") && err.contains("agent-1.json5"), "{err}");
    assert!(!out.join(SUMMARY_FILE).exists(), "no run started");
    Ok(())
}

#[test]
fn launch_run_secure_writes_private_credentials_and_the_same_trajectory() -> Result<()> {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir()?;
    let goal_swap = scenario("goal_swap.toml");
    let expected = reference(&goal_swap, &dir.path().join("reference"))?;
    let out = dir.path().join("out");
    let o =
        launch(&["run", goal_swap.to_str().unwrap(), "--out", out.to_str().unwrap(), "--secure", "--quiet"], TIMEOUT)?;
    assert!(o.status.success(), "{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert_eq!(summary(&out)?.status, Status::Success);
    assert!(std::fs::read(out.join(TRAJECTORY_FILE))? == expected, "secure mode changed the trajectory");
    let creds = out.join("secure");
    let mut files: Vec<String> = Vec::new();
    for entry in std::fs::read_dir(&creds)? {
        let entry = entry?;
        assert_eq!(entry.metadata()?.permissions().mode() & 0o777, 0o600, "{}", entry.path().display());
        files.push(entry.file_name().to_string_lossy().into_owned());
    }
    files.sort();
    assert_eq!(files, ["access.json", "agent-0.json5", "agent-1.json5", "dictionary.txt"]);
    Ok(())
}
