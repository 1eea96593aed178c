//! Floods: a client on the world's bus, with one agent's own credentials in secure mode,
//! publishes large messages on the command key it may use while it is subscribed to that
//! UAV's observations, for the whole of a lockstep paper run. The run must end as a clean run
//! does, byte for byte, in plain mode and in secure mode on its default transport (QUIC).
//! The world's door (docs/faults.md "Floods") is shown to the byte: a message of the largest
//! size an agent sends in the room reaches the world, one byte more does not.
//!
//! The long version, run by hand (it is ignored in the suite), repeats the flooded secure run
//! on QUIC and on TLS and counts the runs that did not end as the clean run did:
//!
//! ```sh
//! SWARM_FLOOD_RUNS=10 cargo nextest run --release -p swarm-tests --run-ignored only -E 'test(flood_repeated)'
//! ```

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use swarm_common::bus::{self, BusOptions, Secure};
use swarm_common::intent::UavId;
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::limits;
use swarm_common::protocol::{self, Hello, JoinReply, PROTOCOL_VERSION};
use swarm_common::run_folder::TRAJECTORY_FILE;
use swarm_common::scenario::Scenario;
use swarm_common::summary::{Reject, Status};
use swarm_tests::{agent_process, launch, run_id, scenario, summary, world_process, world_process_on, Guard};
use zenoh::Wait;

const TIMEOUT: Duration = Duration::from_secs(180);
/// The size of each flood message: the decoder's own limit, far above any command.
const FLOOD_BYTES: usize = protocol::MAX_MESSAGE_BYTES;
/// The UAV whose agent's credentials the flooding client holds.
const FLOODER: UavId = 1;

/// How the world is reached: plain TCP, or secure mode on one of its transports.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    Plain,
    Secure(&'static str),
}

/// A world and one agent per UAV, in `mode`; the flood client connects before the agents.
struct Run {
    run: String,
    out: std::path::PathBuf,
    creds: std::path::PathBuf,
    endpoint: String,
    world: Guard,
}

impl Run {
    fn start(mode: Mode, scenario_file: &Path, dir: &Path, name: &str) -> Result<Self> {
        let run = run_id(name);
        let (out, creds) = (dir.join(format!("{run}-out")), dir.join(format!("{run}-creds")));
        let (world, endpoint) = match mode {
            Mode::Plain => world_process(&run, scenario_file, &out, &[])?,
            Mode::Secure(protocol) => {
                let args = ["credentials", scenario_file.to_str().unwrap(), "--run", &run];
                let o = launch(&[&args[..], &["--out", creds.to_str().unwrap()]].concat(), TIMEOUT)?;
                anyhow::ensure!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
                world_process_on(protocol, &run, scenario_file, &out, &["--secure", creds.to_str().unwrap()])?
            }
        };
        Ok(Self { run, out, creds, endpoint, world })
    }

    /// A client session as agent `id` would open one (its certificate and login in secure
    /// mode).
    fn client(&self, mode: Mode, id: UavId) -> Result<zenoh::Session> {
        let secure = matches!(mode, Mode::Secure(_)).then(|| Secure::Agent { dir: self.creds.clone(), id });
        let opts = BusOptions { endpoint: Some(self.endpoint.clone()), secure, ..BusOptions::default() };
        zenoh::open(bus::agent_config(&opts, Duration::from_secs(20))?).wait().map_err(|e| anyhow::anyhow!("{e}"))
    }

    fn agents(&self, mode: Mode, n: usize) -> Result<Vec<Guard>> {
        (0..n)
            .map(|k| {
                let id = k.to_string();
                match mode {
                    Mode::Plain => agent_process(&self.run, &self.endpoint, &["--id", &id]),
                    Mode::Secure(_) => agent_process(
                        &self.run,
                        &self.endpoint,
                        &["--id", &id, "--secure", self.creds.to_str().unwrap()],
                    ),
                }
            })
            .collect()
    }
}

/// Publishes `payload` on `key` as fast as the session takes it until stopped, while
/// counting the samples of `listen` it receives; counts the puts zenoh accepted.
struct Flood {
    stop: Arc<AtomicBool>,
    puts: Arc<AtomicU64>,
    heard: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

impl Flood {
    fn start(session: &zenoh::Session, key: String, listen: String, payload: Vec<u8>) -> Result<Self> {
        let heard = Arc::new(AtomicU64::new(0));
        let count = heard.clone();
        let subscriber = session
            .declare_subscriber(listen)
            .callback(move |_| {
                count.fetch_add(1, Ordering::Relaxed);
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let publisher = session.declare_publisher(key).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
        let payload = zenoh::bytes::ZBytes::from(payload);
        let (stop, puts) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicU64::new(0)));
        let (stopping, counter) = (stop.clone(), puts.clone());
        let thread = std::thread::spawn(move || {
            while !stopping.load(Ordering::Relaxed) {
                if publisher.put(payload.clone()).wait().is_ok() {
                    counter.fetch_add(1, Ordering::Relaxed);
                }
            }
        });
        Ok(Self { stop, puts, heard, thread: Some(thread), _subscriber: subscriber })
    }

    /// Stops the flood: the puts accepted and the samples heard.
    fn stop(mut self) -> (u64, u64) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = self.thread.take().map(|t| t.join());
        (self.puts.load(Ordering::Relaxed), self.heard.load(Ordering::Relaxed))
    }
}

/// What one flooded run gave.
struct Flooded {
    status: Option<i32>,
    trajectory: Option<Vec<u8>>,
    wall_s: f64,
    puts: u64,
    heard: u64,
    stderr: String,
}

/// The paper run in `mode` with a flood of [`FLOOD_BYTES`] messages on UAV [`FLOODER`]'s
/// command key from a client holding that agent's credentials.
fn flooded_paper_run(mode: Mode, dir: &Path, name: &str) -> Result<Flooded> {
    let paper = scenario("paper.toml");
    let n = Scenario::load(&paper)?.uav_count();
    let run = Run::start(mode, &paper, dir, name)?;
    let keys = RunId::new(&run.run).unwrap();
    let client = run.client(mode, FLOODER).context("the flooding client holds agent 1's credentials")?;
    let flood = Flood::start(&client, keys.cmd(FLOODER), keys.obs(FLOODER), vec![0xA5; FLOOD_BYTES])?;
    let started = Instant::now();
    let agents = run.agents(mode, n)?;
    let o = run.world.wait(TIMEOUT)?;
    let wall_s = started.elapsed().as_secs_f64();
    let (puts, heard) = flood.stop();
    drop(agents);
    drop(client);
    let trajectory = std::fs::read(run.out.join(TRAJECTORY_FILE)).ok();
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    Ok(Flooded { status: o.status.code(), trajectory, wall_s, puts, heard, stderr })
}

/// The clean paper run's trajectory, from `launch run`.
fn clean_paper_trajectory(dir: &Path) -> Result<Vec<u8>> {
    let out = dir.join("clean");
    let o =
        launch(&["run", scenario("paper.toml").to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], TIMEOUT)?;
    anyhow::ensure!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    Ok(std::fs::read(out.join(TRAJECTORY_FILE))?)
}

fn assert_survived(mode: Mode, flooded: &Flooded, clean: &[u8]) {
    assert_eq!(flooded.status, Some(0), "{mode:?}: the flooded world ended badly\n{}", flooded.stderr);
    assert!(flooded.trajectory.as_deref() == Some(clean), "{mode:?}: the flood changed the trajectory");
    // The flood was real: zenoh took hundreds of large messages from the client, and the
    // client's session stayed up, receiving UAV 1's observations, for the whole run.
    assert!(flooded.puts > 100, "{mode:?}: only {} flood messages were sent", flooded.puts);
    assert!(flooded.heard > 1000, "{mode:?}: the flooding client heard only {} observations", flooded.heard);
    eprintln!("{mode:?}: {} flood messages of {FLOOD_BYTES} bytes, run {:.2} s wall", flooded.puts, flooded.wall_s);
}

#[test]
fn a_flood_of_large_messages_with_an_agents_credentials_leaves_a_secure_run_unchanged() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let clean = clean_paper_trajectory(dir.path())?;
    let mode = Mode::Secure("quic");
    assert_survived(mode, &flooded_paper_run(mode, dir.path(), "flood-quic")?, &clean);
    Ok(())
}

#[test]
fn a_flood_of_large_messages_leaves_a_plain_run_unchanged() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let clean = clean_paper_trajectory(dir.path())?;
    assert_survived(Mode::Plain, &flooded_paper_run(Mode::Plain, dir.path(), "flood-plain")?, &clean);
    Ok(())
}

/// Puts `count` messages of `len` bytes of garbage on `key`, each queued for delivery (the
/// publisher blocks rather than drops when its link is busy), once the session knows that
/// the world subscribes to it: a session that has just opened sends nothing to a key it
/// knows no subscriber of.
fn put_garbage(session: &zenoh::Session, key: &str, len: usize, count: usize) -> Result<()> {
    let publisher = session
        .declare_publisher(key.to_owned())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let deadline = Instant::now() + Duration::from_secs(20);
    while !publisher.matching_status().wait().map_err(|e| anyhow::anyhow!("{e}"))?.matching() {
        anyhow::ensure!(Instant::now() < deadline, "the world's subscriber on {key} was not seen within 20 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    for _ in 0..count {
        publisher.put(vec![0xff; len]).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    Ok(())
}

/// A join on `key` for a UAV it does not name, which the world refuses: its answer comes
/// after every message the session sent before it. Asked again while unanswered: a session
/// that has just opened may not have heard of the world's join service yet.
fn refused_join(session: &zenoh::Session, key: &str) -> Result<String> {
    let hello = protocol::encode(&Hello { protocol: PROTOCOL_VERSION, requested: Some(FLOODER + 1) });
    let deadline = Instant::now() + Duration::from_secs(20);
    let reply = loop {
        let replies = session
            .get(key)
            .payload(hello.clone())
            .timeout(Duration::from_secs(10))
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        match replies.recv() {
            Ok(reply) => break reply,
            Err(_) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(20)),
            Err(e) => anyhow::bail!("no answer to the join within 20 s: {e}"),
        }
    };
    let sample = reply.result().map_err(|e| anyhow::anyhow!("join error reply: {e:?}"))?;
    match protocol::decode::<JoinReply>(&sample.payload().to_bytes())? {
        JoinReply::Refused { reason } => Ok(reason),
        JoinReply::Welcome(_) => anyhow::bail!("a join for another UAV's key was welcomed"),
    }
}

#[test]
fn the_door_lets_in_a_message_of_the_largest_size_an_agent_sends_and_drops_one_byte_more() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let goal_swap = scenario("goal_swap.toml");
    let room = Scenario::load(&goal_swap)?.room.size;
    let largest = limits::max_agent_message_bytes(room);
    for mode in [Mode::Plain, Mode::Secure("quic")] {
        let run = Run::start(mode, &goal_swap, dir.path(), "door")?;
        let keys = RunId::new(&run.run).unwrap();
        let client = run.client(mode, FLOODER)?;
        // Before any agent joins: the world counts what it rejects while it admits them.
        let (at_limit, over) = (7, 11);
        put_garbage(&client, &keys.cmd(FLOODER), largest + 1, over)?;
        put_garbage(&client, &keys.cmd(FLOODER), largest, at_limit)?;
        put_garbage(&client, &keys.cmd(FLOODER), FLOOD_BYTES, over)?;
        let reason = refused_join(&client, &keys.join_uav(FLOODER))?;
        assert!(reason.contains(&format!("must ask for UAV {FLOODER}")), "{reason}");
        let agents = run.agents(mode, 2)?;
        let o = run.world.wait(TIMEOUT)?;
        drop(agents);
        assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
        let s = summary(&run.out)?;
        assert_eq!(s.status, Status::Success, "{}", s.reason);
        let malformed = s.rejected_messages.get(&Reject::Malformed).copied().unwrap_or(0);
        assert_eq!(
            malformed, at_limit as u64,
            "{mode:?}: {largest}-byte garbage reached the world, one byte more did not"
        );
        assert_eq!(s.rejected_messages.get(&Reject::Oversized), None, "{mode:?}: {:?}", s.rejected_messages);
    }
    Ok(())
}

/// The long version: the flooded secure paper run `SWARM_FLOOD_RUNS` times (default 3) on
/// each transport, and how many did not end as the clean run did.
#[test]
#[ignore = "by hand: minutes of flooding (see the module header)"]
fn flood_repeated_on_each_secure_transport() -> Result<()> {
    let runs: usize = std::env::var("SWARM_FLOOD_RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(3);
    let dir = tempfile::tempdir()?;
    let clean = clean_paper_trajectory(dir.path())?;
    let mut failed_quic = 0;
    for i in 0..runs {
        for protocol in ["tls", "quic"] {
            let f = flooded_paper_run(Mode::Secure(protocol), dir.path(), &format!("flood-{protocol}-{i}"))?;
            let ok = f.status == Some(0) && f.trajectory.as_deref() == Some(&clean[..]);
            let last = f.stderr.lines().filter(|l| !l.trim().is_empty()).last().unwrap_or("").to_owned();
            println!(
                "flood {protocol} run {i}: {} exit {:?}, {:.2} s wall, {} puts, {} heard{}",
                if ok { "ok" } else { "FAILED" },
                f.status,
                f.wall_s,
                f.puts,
                f.heard,
                if ok { String::new() } else { format!(": {last}") }
            );
            failed_quic += usize::from(!ok && protocol == "quic");
        }
    }
    assert_eq!(failed_quic, 0, "secure mode's default transport failed under the flood");
    Ok(())
}
