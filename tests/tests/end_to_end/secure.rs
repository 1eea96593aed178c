//! Secure mode: mutual TLS (over QUIC by default, over TCP on request) with the run's own
//! certificates, logins, and access control at the world's router. A rogue client holding agent 2's credentials tries to command UAV 3,
//! to read other UAVs' observations, to pose as UAV 3 and as the world's join service, and a
//! second one presents agent 2's certificate with agent 3's login; every attempt is denied
//! and the run's outcome is byte for byte the one without a rogue. The same probes with
//! credentials that allow them do get through, so the checks can fail. Sessions without a
//! certificate, with one of another run's authority, or without the right login are refused;
//! and a relay on the world's port finds the run's keys in the bytes of a plain run but not
//! in the datagrams of a secure one over QUIC, nor in the bytes of one over TLS.

use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context, Result};
use swarm_common::bus::{self, BusOptions, Secure};
use swarm_common::grid::Cell;
use swarm_common::intent::{Intent, Mode, Trail, UavId};
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::report::WorldReport;
use swarm_common::protocol::{self, AgentToWorld, Command, Hello, JoinReply, PROTOCOL_VERSION};
use swarm_common::run_folder::TRAJECTORY_FILE;
use swarm_common::secure;
use swarm_common::summary::{Reject, Status};
use swarm_tests::{
    agent_process, launch, processes_mentioning, run_id, scenario, summary, world_process, world_process_on, Guard,
};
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

/// Whose certificate a test client presents.
#[derive(Clone, Copy)]
enum Cert<'a> {
    /// Agent `id`'s of the credentials folder `dir`.
    Of(&'a Path, UavId),
    /// None at all.
    Without,
}

/// A zenoh client session that logs in with agent `login`'s credentials and presents `cert`
/// (trusting the world's authority), built as an agent builds its own; `Err` when it was
/// refused within `timeout`.
fn session_with(endpoint: &str, creds: &Path, login: UavId, cert: Cert, timeout: Duration) -> Result<zenoh::Session> {
    let opts = BusOptions {
        endpoint: Some(endpoint.to_owned()),
        secure: Some(Secure::Agent { dir: creds.to_owned(), id: login }),
        ..BusOptions::default()
    };
    let mut config = bus::agent_config(&opts, timeout)?;
    let mut set = |key: &str, value: String| {
        config.insert_json5(key, &value).map_err(|e| anyhow::anyhow!("zenoh config {key}: {e}"))
    };
    match cert {
        Cert::Of(dir, id) => {
            let path = |p: std::path::PathBuf| serde_json::to_string(&std::fs::canonicalize(p).unwrap()).unwrap();
            set("transport/link/tls/connect_certificate", path(secure::agent_cert_file(dir, id)))?;
            set("transport/link/tls/connect_private_key", path(secure::agent_key_file(dir, id)))?;
        }
        Cert::Without => set("transport/link/tls/enable_mtls", "false".into())?,
    }
    zenoh::open(config).wait().map_err(|e| anyhow::anyhow!("{e}"))
}

/// A zenoh client session logged in with agent `id`'s credentials, built as an agent builds
/// its own.
fn session_as(endpoint: &str, creds: &Path, id: UavId) -> Result<zenoh::Session> {
    session_with(endpoint, creds, id, Cert::Of(creds, id), Duration::from_secs(20))
}

/// A command UAV 3's own agent could send for `tick`, but with no thrust: the UAV would fall.
fn forged_command(tick: u64) -> Vec<u8> {
    let cell = Cell::new(0, 0, 0);
    let intent = Intent {
        rank: 3,
        occupied: cell,
        target: None,
        proposal: None,
        mode: Mode::Holding,
        push: None,
        trail: Trail::EMPTY,
    };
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

/// Publishes on `key` until stopped; counts the puts zenoh accepted.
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
                    let sent = publisher.put(b"\xff\xff\xff\xff not a command".to_vec()).wait().is_ok();
                    counter.fetch_add(u64::from(sent), Ordering::Relaxed);
                    std::thread::sleep(Duration::from_millis(2));
                    continue;
                }
                for tick in 0..GUESSED_TICKS {
                    let forged = publisher.put(forged_command(tick)).wait().is_ok();
                    let garbage = publisher.put(b"\xff\xff\xff\xff not a command".to_vec()).wait().is_ok();
                    counter.fetch_add(u64::from(forged) + u64::from(garbage), Ordering::Relaxed);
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

/// How long a join waits for an answer that should come, and for one that should not (the
/// world answers in milliseconds; one that answers the first answers the second as fast).
const ANSWERED: Duration = Duration::from_secs(20);
const UNANSWERED: Duration = Duration::from_secs(2);

/// Joins on `key` asking for `requested`: every reply, once all who may answer have (or
/// `timeout` passed).
fn join_replies(session: &zenoh::Session, key: &str, requested: UavId, timeout: Duration) -> Result<Vec<JoinReply>> {
    let hello = protocol::encode(&Hello { protocol: PROTOCOL_VERSION, requested: Some(requested) });
    let replies = session
        .get(key)
        .payload(hello)
        .consolidation(zenoh::query::ConsolidationMode::None)
        .timeout(timeout)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut all = Vec::new();
    while let Ok(reply) = replies.recv() {
        let sample = reply.result().map_err(|e| anyhow::anyhow!("join error reply: {e:?}"))?;
        all.push(protocol::decode::<JoinReply>(&sample.payload().to_bytes())?);
    }
    Ok(all)
}

/// The first reply to a join on `key` asking for `requested`; `None` when nothing answered
/// within `timeout`.
fn try_join(session: &zenoh::Session, key: &str, requested: UavId, timeout: Duration) -> Result<Option<JoinReply>> {
    Ok(answered_join(session, key, requested, timeout)?.into_iter().next())
}

/// [`join_replies`], asked again until someone answers or `timeout` passed: a session that
/// has just opened may not have heard of the world's join service yet, and then its query
/// ends at once, unanswered.
fn answered_join(session: &zenoh::Session, key: &str, requested: UavId, timeout: Duration) -> Result<Vec<JoinReply>> {
    let deadline = std::time::Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        let replies = join_replies(session, key, requested, left.max(Duration::from_millis(100)))?;
        if !replies.is_empty() || std::time::Instant::now() >= deadline {
            return Ok(replies);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn rogues_with_agent_2s_certificate_can_neither_command_nor_watch_other_uavs_and_the_run_is_unchanged() -> Result<()> {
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
    // Its own join key, asking for another UAV: the world refuses (the key binds the id), and
    // the world alone answers: the forger's join service was dropped at the router.
    match &answered_join(&rogue, &keys.join_uav(2), 3, ANSWERED)?[..] {
        [JoinReply::Refused { reason }] => assert!(reason.contains("must ask for UAV 2"), "{reason}"),
        other => panic!("a join on UAV 2's key asking for UAV 3 must be refused by the world alone, got {other:?}"),
    }
    // UAV 3's join key: the access control drops the query, nobody answers.
    assert_eq!(
        try_join(&rogue, &keys.join_uav(3), 3, UNANSWERED)?,
        None,
        "agent 2's login may not query UAV 3's join key"
    );
    let flood = Flood::start(&forger, keys.cmd(3), Payload::ForgedAndGarbage)?;

    // A second rogue has agent 3's login (a stolen password) but only agent 2's certificate:
    // both pass the handshake and the login, but the access control's subject for UAV 3 wants
    // both names to be agent3, so it gets nothing on UAV 3's keys either.
    let thief = session_with(&endpoint, &creds, 3, Cert::Of(&creds, 2), TIMEOUT)
        .context("agent 2's certificate with agent 3's login passes the handshake and the login")?;
    let thief_forger = session_with(&endpoint, &creds, 3, Cert::Of(&creds, 2), TIMEOUT)?;
    let (_thief_sub, thief_seen) = count_samples(&thief, keys.obs(3))?;
    assert_eq!(
        try_join(&thief, &keys.join_uav(3), 3, UNANSWERED)?,
        None,
        "a mixed certificate and login may not join as UAV 3"
    );
    let thief_flood = Flood::start(&thief_forger, keys.cmd(3), Payload::ForgedAndGarbage)?;

    let agents = secure_agents(&run, &endpoint, &creds, 4)?;
    let o = world.wait(TIMEOUT)?;
    let puts = flood.stop();
    let thief_puts = thief_flood.stop();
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
    assert!(thief_puts > GUESSED_TICKS, "the thief flooded UAV 3's command key ({thief_puts} puts)");
    assert_eq!(thief_seen.load(Ordering::Relaxed), 0, "agent 2's certificate received UAV 3's observations");
    drop((rogue, forger, thief, thief_forger));
    assert!(processes_mentioning(&run).is_empty());
    Ok(())
}

/// A liveliness token stands in for an agent only on that agent's own login. With agent 3's
/// login a token for UAV 3 makes the world count UAV 3 as flown and start its clock though only
/// agents 0–2 run; the same token from agent 2's login is dropped on its way in, and the world
/// waits for agent 3 until its join timeout.
#[test]
fn a_forged_liveliness_token_does_not_stand_in_for_an_agent_and_its_own_does() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let crossing = scenario("crossing.toml");
    for (login, counted) in [(2, false), (3, true)] {
        let run = run_id(&format!("token-{login}"));
        let keys = RunId::new(&run).unwrap();
        let (creds, out) = (dir.path().join(format!("creds-{login}")), dir.path().join(format!("out-{login}")));
        credentials(&crossing, &run, &creds)?;
        let extra = ["--secure", creds.to_str().unwrap(), "--join-timeout", "5"];
        let (mut world, endpoint) = world_process(&run, &crossing, &out, &extra)?;
        let forger = session_as(&endpoint, &creds, login)?;
        let _token = forger.liveliness().declare_token(keys.uav_alive(3)).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
        let _agents = secure_agents(&run, &endpoint, &creds, 3)?;
        if counted {
            let started = |line: &str| matches!(WorldReport::parse(line), Some(WorldReport::ClockStarted { uavs: 4 }));
            world
                .wait_for_stdout_line(started, TIMEOUT)
                .context("agent 3's own token counts for UAV 3: the clock starts with agents 0-2")?;
        } else {
            let o = world.wait(TIMEOUT)?;
            let stderr = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{stderr}");
            assert!(stderr.contains("only 3 of 4 agents joined"), "agent 2's token for UAV 3 was counted: {stderr}");
        }
    }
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
fn no_certificate_another_runs_certificate_a_wrong_password_or_plain_tcp_cannot_open_a_session() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let goal_swap = scenario("goal_swap.toml");
    let run = run_id("login");
    let (creds, out) = (dir.path().join("creds"), dir.path().join("out"));
    credentials(&goal_swap, &run, &creds)?;
    // Another run's credentials: a valid certificate of the wrong authority.
    let other = dir.path().join("other");
    credentials(&goal_swap, &run, &other)?;

    // Credentials made for another run are refused before the world opens its session.
    let o = launch(
        &["world", goal_swap.to_str().unwrap(), "--out", out.to_str().unwrap(), "--run", "other-run"]
            .into_iter()
            .chain(["--endpoint", "tls/127.0.0.1:0", "--secure", creds.to_str().unwrap()])
            .collect::<Vec<_>>(),
        TIMEOUT,
    )?;
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&format!("made for run \"{run}\"")), "{err}");
    // So is a plain endpoint.
    let o = launch(
        &["world", goal_swap.to_str().unwrap(), "--out", out.to_str().unwrap(), "--run", &run]
            .into_iter()
            .chain(["--endpoint", "tcp/127.0.0.1:0", "--secure", creds.to_str().unwrap()])
            .collect::<Vec<_>>(),
        TIMEOUT,
    )?;
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("tcp/127.0.0.1:0 is neither"), "{err}");

    let (world, endpoint) = secure_world(&run, &goal_swap, &out, &creds)?;
    // The world listens on QUIC and on nothing else.
    assert!(endpoint.starts_with("quic/127.0.0.1:"), "{endpoint}");
    let listening = world.stdout_text();
    assert!(!listening.contains("tcp/") && !listening.contains("tls/"), "{listening}");
    let refused = |cert: Cert, login: UavId| session_with(&endpoint, &creds, login, cert, Duration::from_secs(2));
    // The world is up and takes agent 0's certificate and login …
    let good = refused(Cert::Of(&creds, 0), 0).context("agent 0's own certificate and login")?;
    drop(good);
    // … but not the same login without a certificate, or with another run's (its authority
    // did not sign this run's), in the TLS handshake …
    assert!(refused(Cert::Without, 0).is_err(), "a session without a certificate was accepted");
    assert!(refused(Cert::Of(&other, 0), 0).is_err(), "another run's certificate was accepted");
    // … nor a session without a login, with a good certificate …
    let mut anonymous = bus::agent_config(
        &BusOptions { endpoint: Some(endpoint.clone()), ..BusOptions::default() },
        Duration::from_secs(2),
    )?;
    for (key, file) in [
        ("root_ca_certificate", creds.join(secure::CA_FILE)),
        ("connect_certificate", secure::agent_cert_file(&creds, 0)),
        ("connect_private_key", secure::agent_key_file(&creds, 0)),
    ] {
        let path = serde_json::to_string(&std::fs::canonicalize(file)?)?;
        anonymous.insert_json5(&format!("transport/link/tls/{key}"), &path).map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    anonymous.insert_json5("transport/link/tls/enable_mtls", "true").map_err(|e| anyhow::anyhow!("{e}"))?;
    assert!(zenoh::open(anonymous).wait().is_err(), "a session without a login was accepted");
    // … nor plain TCP, nor TLS over TCP, on the world's port …
    let plain = BusOptions { endpoint: Some(endpoint.replace("quic/", "tcp/")), ..BusOptions::default() };
    assert!(zenoh::open(bus::agent_config(&plain, Duration::from_secs(2))?).wait().is_err(), "plain TCP was accepted");
    let over_tcp = endpoint.replace("quic/", "tls/");
    assert!(
        session_with(&over_tcp, &creds, 0, Cert::Of(&creds, 0), Duration::from_secs(2)).is_err(),
        "TLS was accepted"
    );
    // … nor agent 1 with a tampered password; the agent says which files it used.
    let file = secure::agent_file(&creds, 1);
    let text = std::fs::read_to_string(&file)?;
    let password = secure::load_login(&creds, 1)?.password;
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
    assert!(err.contains("did not accept the certificate and login of agent 1"), "{err}");
    assert!(err.contains("agent-1.json5") && err.contains("agent-1.crt") && err.contains("--host"), "{err}");
    // The world took nobody in: neither the refused agent nor the probes above.
    let log = world.stderr_text();
    assert!(log.contains("waiting for agents") && !log.contains("agent joined"), "{log}");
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
    let expected = [
        "access.json",
        "agent-0.crt",
        "agent-0.json5",
        "agent-0.key",
        "agent-1.crt",
        "agent-1.json5",
        "agent-1.key",
        "ca.crt",
        "dictionary.txt",
        "world.crt",
        "world.key",
    ];
    assert_eq!(files, expected);
    let world_log = std::fs::read_to_string(out.join("logs").join("world.log"))?;
    assert!(world_log.contains("quic/127.0.0.1:"), "the world listened on QUIC: {world_log}");
    Ok(())
}

/// A TCP relay in front of the world's port that keeps every byte it passes, both ways.
struct Relay {
    port: u16,
    seen: Arc<Mutex<Vec<u8>>>,
    stop: Arc<AtomicBool>,
    acceptor: Option<std::thread::JoinHandle<()>>,
}

impl Relay {
    fn start(world_port: u16) -> Result<Self> {
        let listener = TcpListener::bind("127.0.0.1:0")?;
        let port = listener.local_addr()?.port();
        let (seen, stop) = (Arc::new(Mutex::new(Vec::new())), Arc::new(AtomicBool::new(false)));
        let (kept, stopping) = (seen.clone(), stop.clone());
        let acceptor = std::thread::spawn(move || {
            for client in listener.incoming() {
                if stopping.load(Ordering::SeqCst) {
                    break;
                }
                let (Ok(client), Ok(world)) = (client, TcpStream::connect(("127.0.0.1", world_port))) else { continue };
                for (mut from, mut to) in [
                    (client.try_clone().unwrap(), world.try_clone().unwrap()),
                    (world.try_clone().unwrap(), client.try_clone().unwrap()),
                ] {
                    let kept = kept.clone();
                    std::thread::spawn(move || {
                        let mut buf = [0u8; 16 * 1024];
                        while let Ok(n @ 1..) = from.read(&mut buf) {
                            kept.lock().unwrap().extend_from_slice(&buf[..n]);
                            if to.write_all(&buf[..n]).is_err() {
                                break;
                            }
                        }
                        let _ = to.shutdown(Shutdown::Write);
                    });
                }
            }
        });
        Ok(Self { port, seen, stop, acceptor: Some(acceptor) })
    }

    /// Everything relayed so far.
    fn bytes(&self) -> Vec<u8> {
        self.seen.lock().unwrap().clone()
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        let _ = TcpStream::connect(("127.0.0.1", self.port));
        let _ = self.acceptor.take().map(|t| t.join());
    }
}

/// A UDP relay in front of the world's QUIC port that keeps every datagram it passes, both
/// ways: one socket towards the world per client address, as a NAT would.
struct UdpRelay {
    port: u16,
    seen: Arc<Mutex<Vec<Vec<u8>>>>,
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl UdpRelay {
    fn start(world_port: u16) -> Result<Self> {
        let front = Arc::new(UdpSocket::bind("127.0.0.1:0")?);
        front.set_read_timeout(Some(Duration::from_millis(50)))?;
        let port = front.local_addr()?.port();
        let (seen, stop) = (Arc::new(Mutex::new(Vec::new())), Arc::new(AtomicBool::new(false)));
        let (kept, stopping) = (seen.clone(), stop.clone());
        let acceptor = std::thread::spawn(move || {
            let mut upstreams: std::collections::HashMap<SocketAddr, Arc<UdpSocket>> = Default::default();
            let mut answers = Vec::new();
            let mut buf = vec![0u8; 65_536];
            while !stopping.load(Ordering::SeqCst) {
                let Ok((n, client)) = front.recv_from(&mut buf) else { continue };
                kept.lock().unwrap().push(buf[..n].to_vec());
                let upstream = upstreams.entry(client).or_insert_with(|| {
                    let socket = Arc::new(UdpSocket::bind("127.0.0.1:0").unwrap());
                    socket.connect(("127.0.0.1", world_port)).unwrap();
                    socket.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
                    let (back, front, kept, stopping) = (socket.clone(), front.clone(), kept.clone(), stopping.clone());
                    answers.push(std::thread::spawn(move || {
                        let mut buf = vec![0u8; 65_536];
                        while !stopping.load(Ordering::SeqCst) {
                            let Ok(n) = back.recv(&mut buf) else { continue };
                            kept.lock().unwrap().push(buf[..n].to_vec());
                            let _ = front.send_to(&buf[..n], client);
                        }
                    }));
                    socket
                });
                let _ = upstream.send(&buf[..n]);
            }
            answers.into_iter().for_each(|t| {
                let _ = t.join();
            });
        });
        Ok(Self { port, seen, stop, threads: vec![acceptor] })
    }

    /// Every datagram relayed so far.
    fn datagrams(&self) -> Vec<Vec<u8>> {
        self.seen.lock().unwrap().clone()
    }
}

impl Drop for UdpRelay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        self.threads.drain(..).for_each(|t| {
            let _ = t.join();
        });
    }
}

fn contains(haystack: &[u8], needle: &str) -> bool {
    haystack.windows(needle.len()).any(|w| w == needle.as_bytes())
}

/// How a relayed run reaches its world.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Wire {
    Plain,
    Quic,
    Tls,
}

/// Runs goal_swap with its agents connecting through a relay (UDP for QUIC, TCP otherwise);
/// returns the run id and what was relayed, one entry per datagram (or one in all for TCP).
fn relayed_run(wire: Wire, dir: &Path) -> Result<(String, Vec<Vec<u8>>)> {
    let goal_swap = scenario("goal_swap.toml");
    let run = run_id(&format!("wire-{wire:?}").to_lowercase());
    let (creds, out) = (dir.join(format!("{run}-creds")), dir.join(&run));
    let (world, endpoint) = match wire {
        Wire::Plain => world_process(&run, &goal_swap, &out, &[])?,
        Wire::Quic | Wire::Tls => {
            credentials(&goal_swap, &run, &creds)?;
            let protocol = if wire == Wire::Quic { "quic" } else { "tls" };
            world_process_on(protocol, &run, &goal_swap, &out, &["--secure", creds.to_str().unwrap()])?
        }
    };
    let port: u16 = endpoint.rsplit(':').next().unwrap().parse()?;
    let (tcp, udp) = match wire {
        Wire::Quic => (None, Some(UdpRelay::start(port)?)),
        Wire::Plain | Wire::Tls => (Some(Relay::start(port)?), None),
    };
    let relay_port = tcp.as_ref().map(|r| r.port).or(udp.as_ref().map(|r| r.port)).unwrap();
    let through = endpoint.replace(&format!(":{port}"), &format!(":{relay_port}"));
    let agents: Vec<Guard> = match wire {
        Wire::Plain => {
            (0..2).map(|i| agent_process(&run, &through, &["--id", &i.to_string()])).collect::<Result<_>>()?
        }
        Wire::Quic | Wire::Tls => secure_agents(&run, &through, &creds, 2)?,
    };
    let o = world.wait(TIMEOUT)?;
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    for a in agents {
        let o = a.wait(Duration::from_secs(10))?;
        assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    }
    assert_eq!(summary(&out)?.status, Status::Success);
    let relayed = match (tcp, udp) {
        (Some(tcp), _) => vec![tcp.bytes()],
        (_, Some(udp)) => udp.datagrams(),
        (None, None) => unreachable!("a relay of one kind or the other"),
    };
    Ok((run, relayed))
}

#[test]
fn a_relay_on_the_wire_reads_the_run_id_and_keys_of_a_plain_run_but_nothing_of_a_secure_one() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (plain_run, plain) = relayed_run(Wire::Plain, dir.path())?;
    let plain = plain.concat();
    // The plain run went through the relay: hundreds of ticks of observations and commands.
    assert!(plain.len() > 100_000, "the plain run relayed only {} bytes", plain.len());
    let plain_key = format!("swarm/{plain_run}/uav/0");
    assert!(contains(&plain, &plain_run) && contains(&plain, &plain_key), "the plain run's keys are on the wire");
    for wire in [Wire::Quic, Wire::Tls] {
        let (secure_run, relayed) = relayed_run(wire, dir.path())?;
        let bytes = relayed.concat();
        assert!(bytes.len() > 100_000, "the {wire:?} run relayed only {} bytes", bytes.len());
        match wire {
            // QUIC: the first datagram is a client's Initial packet (long header, type 0),
            // padded to at least 1200 bytes as RFC 9000 §14.1 requires.
            Wire::Quic => {
                assert_eq!(relayed[0][0] & 0xf0, 0xc0, "the first datagram is a QUIC Initial packet");
                assert!(relayed[0].len() >= 1200, "an Initial datagram of {} bytes", relayed[0].len());
            }
            // TLS: the first bytes are a TLS handshake record (0x16 0x03 …).
            Wire::Tls => assert_eq!(&bytes[..2], &[0x16, 0x03], "the first bytes relayed are a TLS handshake record"),
            Wire::Plain => unreachable!(),
        }
        // Nothing of the run can be read in them: not its id, its keys, nor the agents' user names.
        for needle in [secure_run.as_str(), "swarm/", "agent0", "agent1"] {
            assert!(!contains(&bytes, needle), "{needle:?} is readable on the wire of a {wire:?} run");
        }
    }
    Ok(())
}
