//! Faults on the command users type, `launch run`: an agent killed or stopped mid-run, a
//! subscriber elsewhere on the bus that never returns from its callback, and a real-time run
//! on a machine whose cores are busy. Each test is bounded and checks the run's own files.

use std::path::Path;
use std::sync::mpsc;
use std::sync::Mutex;
use std::time::{Duration, SystemTime};

use anyhow::{Context, Result};
use swarm_common::run_folder::{SUMMARY_FILE, TRAJECTORY_FILE};
use swarm_common::summary::{EventKind, Status, Summary};
use swarm_tests::{processes_mentioning, run_id, scenario, summary, wait_for_ticks, Guard};
use zenoh::Wait;

/// Starts `launch run <scenario> --out <out> --run-id <run> <extra>`.
fn launch_run(scenario: &Path, out: &Path, run: &str, extra: &[&str]) -> Result<Guard> {
    let (scenario, out) = (scenario.to_str().context("UTF-8 path")?, out.to_str().context("UTF-8 path")?);
    let mut args = vec!["run", scenario, "--out", out, "--run-id", run];
    args.extend_from_slice(extra);
    Guard::launch(&format!("launch run {run}"), &args)
}

/// The pid of the agent process flying UAV `id` of run `run` (launch starts agent i as
/// `agent --run RUN --id i …`).
fn agent_pid(run: &str, id: u32) -> Result<i32> {
    let needle = format!("agent --run {run} --id {id} ");
    processes_mentioning(&needle).first().map(|&p| p as i32).with_context(|| format!("no agent process `{needle}`"))
}

fn fault_events(s: &Summary, uav: u32) -> Vec<&str> {
    s.faults.iter().filter(|e| e.uav == uav).map(|e| e.event.as_str()).collect()
}

fn others_arrived(s: &Summary, victim: u32) {
    assert!(s.collisions.is_empty(), "{:?}", s.collisions);
    for u in s.uavs.iter().filter(|u| u.id != victim) {
        assert!(u.reached, "UAV {} did not reach its goal: {}", u.id, s.reason);
    }
}

/// What [`signal_agent_1_mid_run`] leaves: launch's output, the summary, when launch ended
/// and the run folder.
struct Faulted {
    out: std::process::Output,
    summary: Summary,
    ended: SystemTime,
    dir: tempfile::TempDir,
}

/// Runs `launch run <scenario> <extra>`, sends `signal` to UAV 1's agent once `ticks` ticks
/// of `uavs` UAVs are written, and returns what it left, having checked
/// what every such fault must give: exit code 1, the other UAVs arrived with no collision,
/// and no process of the run left behind.
fn signal_agent_1_mid_run(
    name: &str,
    scenario_file: &str,
    extra: &[&str],
    (uavs, ticks): (usize, usize),
    signal: libc::c_int,
) -> Result<Faulted> {
    let dir = tempfile::tempdir()?;
    let run = run_id(name);
    let launch = launch_run(&scenario(scenario_file), dir.path(), &run, extra)?;
    wait_for_ticks(dir.path(), uavs, ticks, Duration::from_secs(60))?;
    // SAFETY: kill(2) on a process this test's launch started; launch reaps or kills it.
    assert_eq!(unsafe { libc::kill(agent_pid(&run, 1)?, signal) }, 0);
    let out = launch.wait(Duration::from_secs(120))?;
    let s = summary(dir.path())?;
    assert_eq!(out.status.code(), Some(1), "exit code follows the run's status: {}", stderr(&out));
    others_arrived(&s, 1);
    assert!(processes_mentioning(&run).is_empty(), "launch left processes of run {run} behind");
    Ok(Faulted { out, summary: s, ended: SystemTime::now(), dir })
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn launch_run_survives_a_killed_agent_the_failsafe_lands_its_uav_and_the_others_arrive() -> Result<()> {
    // UAV 1 is the last to arrive in the paper scenario (88.7 s of sim time).
    let f = signal_agent_1_mid_run("launch-kill", "paper.toml", &[], (5, 150), libc::SIGKILL)?;
    let s = &f.summary;
    assert_eq!(s.status, Status::Aborted, "{}", s.reason);
    assert!(s.reason.contains("4 of 5 UAVs reached their goals"), "{}", s.reason);
    let events = fault_events(s, 1);
    assert_eq!(&events[..2], ["lost", "failsafe"], "{:?}", s.faults);
    assert_eq!(events.last(), Some(&"landed"), "{:?}", s.faults);
    assert!(stderr(&f.out).contains("agent 1 exited mid-run"), "launch reports the dead agent: {}", stderr(&f.out));
    Ok(())
}

#[test]
fn launch_run_survives_a_stopped_agent_and_ends_promptly_after_the_world() -> Result<()> {
    let f = signal_agent_1_mid_run("launch-stop", "paper.toml", &["--tick-timeout", "0.5"], (5, 150), libc::SIGSTOP)?;
    let s = &f.summary;
    let events = fault_events(s, 1);
    assert_eq!(&events[..2], ["silent", "failsafe"], "{:?}", s.faults);
    assert_eq!(s.uavs[1].failsafe.as_deref(), Some("landed"), "{:?}", s.faults);
    // The world wrote its summary as it finished; launch does not wait for the stopped agent
    // (it used to keep launch alive 6 s longer).
    let written = std::fs::metadata(f.dir.path().join(SUMMARY_FILE))?.modified()?;
    let after_world = f.ended.duration_since(written).unwrap_or_default();
    assert!(after_world < Duration::from_secs(2), "launch ended {after_world:?} after the world's summary");
    Ok(())
}

/// A zenoh client on `endpoint` subscribed to `key` whose callback never returns until
/// `release` is dropped: it stops reading its link after the first sample.
struct StuckSubscriber {
    _subscriber: zenoh::pubsub::Subscriber<()>,
    session: zenoh::Session,
    release: Option<mpsc::Sender<()>>,
    delivered: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl StuckSubscriber {
    /// Without credentials, on all of run `run`'s keys.
    fn connect(endpoint: &str, run: &str) -> Result<Self> {
        let opts = swarm_common::bus::BusOptions { endpoint: Some(endpoint.to_owned()), ..Default::default() };
        Self::connect_with(&opts, format!("swarm/{run}/**"))
    }

    /// With the session options `opts` (credentials among them), on `key`.
    fn connect_with(opts: &swarm_common::bus::BusOptions, key: String) -> Result<Self> {
        Self::connect_config(swarm_common::bus::agent_config(opts, Duration::from_secs(10))?, key)
    }

    /// With the zenoh configuration `config`, on `key`.
    fn connect_config(config: zenoh::Config, key: String) -> Result<Self> {
        let session = zenoh::open(config).wait().map_err(|e| anyhow::anyhow!("the stuck subscriber's session: {e}"))?;
        let (release, blocked) = mpsc::channel::<()>();
        let blocked = Mutex::new(blocked);
        let delivered = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
        let count = delivered.clone();
        let subscriber = session
            .declare_subscriber(key)
            .callback(move |_sample| {
                count.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                // Blocks until the test drops `release`.
                let _ = blocked.lock().expect("lock").recv();
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(Self { _subscriber: subscriber, session, release: Some(release), delivered })
    }
}

impl Drop for StuckSubscriber {
    fn drop(&mut self) {
        self.release.take();
        let _ = self.session.close().wait();
    }
}

/// The endpoint `launch run` reports for its world on stderr.
fn reported_endpoint(launch: &mut Guard, timeout: Duration) -> Result<String> {
    let line = launch.wait_for_stderr_line(|l| l.contains("world listening on "), timeout)?;
    let rest = line.split("world listening on ").nth(1).unwrap_or_default();
    Ok(rest.chars().take_while(|c| !c.is_whitespace() && *c != ';' && *c != ',').collect())
}

fn clean_paper_trajectory(extra: &[&str]) -> Result<Vec<u8>> {
    let dir = tempfile::tempdir()?;
    let out = launch_run(&scenario("paper.toml"), dir.path(), &run_id("stuck-clean"), extra)?
        .wait(Duration::from_secs(120))?;
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    Ok(std::fs::read(dir.path().join(TRAJECTORY_FILE))?)
}

#[test]
fn a_subscriber_that_never_returns_cannot_stall_a_default_mode_run() -> Result<()> {
    let clean = clean_paper_trajectory(&["--no-record"])?;
    let dir = tempfile::tempdir()?;
    let run = run_id("stuck");
    let mut launch = launch_run(&scenario("paper.toml"), dir.path(), &run, &["--no-record"])?;
    let endpoint = reported_endpoint(&mut launch, Duration::from_secs(30))?;
    let stuck = StuckSubscriber::connect(&endpoint, &run)?;
    let out = launch.wait(Duration::from_secs(120))?;
    let s = summary(dir.path())?;
    assert!(
        stuck.delivered.load(std::sync::atomic::Ordering::SeqCst) >= 1,
        "the stuck subscriber never got a sample: the test did not test anything"
    );
    drop(stuck);
    assert_eq!(out.status.code(), Some(0), "{}: {}", s.reason, stderr(&out));
    assert_eq!(s.status, Status::Success, "{}", s.reason);
    assert!(s.faults.is_empty(), "{:?}", s.faults);
    assert_eq!(s.late_commands, 0);
    assert!(std::fs::read(dir.path().join(TRAJECTORY_FILE))? == clean, "the stuck subscriber changed the run");
    Ok(())
}

#[test]
fn a_subscriber_without_credentials_cannot_reach_a_secure_run_and_one_with_them_cannot_stall_it() -> Result<()> {
    let clean = clean_paper_trajectory(&["--no-record"])?;
    let dir = tempfile::tempdir()?;
    let run = run_id("stuck-secure");
    let mut launch = launch_run(&scenario("paper.toml"), dir.path(), &run, &["--no-record", "--secure"])?;
    let endpoint = reported_endpoint(&mut launch, Duration::from_secs(30))?;
    // A stuck client with agent 0's certificate and login gets in, and is given UAV 0's
    // observations (which its access allows), but cannot stall the run; the same client,
    // trusting the run's authority and logging in as agent 0 but with no certificate of its
    // own, is refused (mutual TLS), and so is one with no TLS settings at all.
    let creds = dir.path().join("secure");
    let opts = swarm_common::bus::BusOptions {
        endpoint: Some(endpoint.clone()),
        secure: Some(swarm_common::bus::Secure::Agent { dir: creds, id: 0 }),
        ..Default::default()
    };
    let keys = swarm_common::protocol::keys::RunId::new(&run).map_err(anyhow::Error::msg)?;
    let stuck = StuckSubscriber::connect_with(&opts, keys.obs(0)).context("agent 0's credentials")?;
    let mut no_certificate = swarm_common::bus::agent_config(&opts, Duration::from_secs(10))?;
    no_certificate
        .insert_json5("transport/link/tls/enable_mtls", "false")
        .map_err(|e| anyhow::anyhow!("zenoh config: {e}"))?;
    let refused = StuckSubscriber::connect_config(no_certificate, format!("swarm/{run}/**"));
    assert!(refused.is_err(), "a client with agent 0's login but no certificate opened a session on the secure world");
    let refused = StuckSubscriber::connect(&endpoint, &run);
    assert!(refused.is_err(), "a client without TLS settings opened a session on the secure world");
    let out = launch.wait(Duration::from_secs(120))?;
    let s = summary(dir.path())?;
    assert!(
        stuck.delivered.load(std::sync::atomic::Ordering::SeqCst) >= 1,
        "the credentialed stuck subscriber never got a sample: the test did not test anything"
    );
    drop(stuck);
    assert_eq!(out.status.code(), Some(0), "{}: {}", s.reason, stderr(&out));
    assert!(std::fs::read(dir.path().join(TRAJECTORY_FILE))? == clean, "a secure run differs from a plain one");
    Ok(())
}

/// One process per core spinning for as long as the guard lives.
struct BusyCores(Vec<std::process::Child>);

impl BusyCores {
    fn start() -> Result<Self> {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let spin = || std::process::Command::new("sh").args(["-c", "while :; do :; done"]).spawn();
        Ok(Self((0..cores).map(|_| spin()).collect::<std::io::Result<_>>()?))
    }
}

impl Drop for BusyCores {
    fn drop(&mut self) {
        for child in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

#[test]
fn real_time_on_busy_cores_slows_down_instead_of_crashing() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let busy = BusyCores::start()?;
    let out = launch_run(
        &scenario("crossing.toml"),
        dir.path(),
        &run_id("rt-busy"),
        &["--realtime", "--speed", "4", "--no-record"],
    )?
    .wait(Duration::from_secs(180))?;
    drop(busy);
    let s = summary(dir.path())?;
    assert_eq!(out.status.code(), Some(0), "{}: {}", s.reason, stderr(&out));
    assert_eq!(s.status, Status::Success, "{}", s.reason);
    assert!(s.collisions.is_empty(), "{:?}", s.collisions);
    assert!(s.uavs.iter().all(|u| u.reached));
    assert_eq!(s.clock, swarm_common::summary::ClockKind::Realtime);
    assert_eq!(s.requested_speed, Some(4.0));
    // The achieved factor is sim time over wall time, and the clock never runs ahead.
    assert!((s.achieved_speed - s.sim_time_s / s.wall_time_s).abs() < 1e-9, "{} vs {}", s.achieved_speed, s.sim_time_s);
    assert!(s.achieved_speed > 0.0 && s.achieved_speed <= 4.0 * 1.05, "achieved {}", s.achieved_speed);
    assert!(s.clock_wait_s >= 0.0 && s.clock_wait_s <= s.wall_time_s, "{}", s.clock_wait_s);
    assert!(s.faults.is_empty(), "a slow host is not a fault: {:?}", s.faults);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("of 4× asked"), "the readable summary names the requested speed: {text}");
    Ok(())
}

#[test]
fn with_a_short_lease_a_stopped_agent_is_dropped_by_zenoh_and_counted_lost() -> Result<()> {
    // A tick deadline far longer than the lease: the loss can only come from the lease.
    let extra = ["--lease", "2", "--tick-timeout", "30"];
    let f = signal_agent_1_mid_run("launch-lease", "paper.toml", &extra, (5, 150), libc::SIGSTOP)?;
    let s = &f.summary;
    let events = fault_events(s, 1);
    assert_eq!(&events[..2], ["lost", "failsafe"], "the lease, not the deadline, noticed it: {:?}", s.faults);
    assert_eq!(s.late_commands, 0, "no tick waited out its deadline");
    Ok(())
}

#[test]
fn a_world_that_cannot_listen_stops_launch_run_before_any_agent_with_the_reason() -> Result<()> {
    let dir = tempfile::tempdir()?;
    // A port this test holds: the world cannot listen there.
    let taken = std::net::TcpListener::bind("127.0.0.1:0")?;
    let endpoint = format!("tcp/127.0.0.1:{}", taken.local_addr()?.port());
    let run = run_id("launch-no-listen");
    let out = launch_run(&scenario("paper.toml"), dir.path(), &run, &["--endpoint", &endpoint])?
        .wait(Duration::from_secs(60))?;
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(err.contains("the world process failed to start"), "{err}");
    assert!(err.contains(&endpoint[4..]) || err.to_lowercase().contains("address"), "names the endpoint: {err}");
    assert!(!dir.path().join("logs/agent-0.log").exists(), "no agent was started");
    assert!(processes_mentioning(&run).is_empty());
    Ok(())
}

#[test]
fn in_real_time_a_stopped_agent_is_marked_silent_and_the_failsafe_flies_its_uav() -> Result<()> {
    let extra = ["--realtime", "--speed", "4", "--tick-timeout", "0.5", "--no-record"];
    let f = signal_agent_1_mid_run("launch-rt-stop", "crossing.toml", &extra, (4, 100), libc::SIGSTOP)?;
    let s = &f.summary;
    let events = fault_events(s, 1);
    assert_eq!(&events[..2], ["silent", "failsafe"], "{:?}", s.faults);
    // The clock waited for the stopped agent once, up to the deadline, then flew on.
    assert!(s.clock_wait_s >= 0.5, "clock waited {} s", s.clock_wait_s);
    Ok(())
}

#[test]
fn in_continuous_motion_a_stopped_agent_is_taken_over_at_once_and_its_uav_stays_in_its_cells() -> Result<()> {
    // Holding the stopped agent's last wrench for [failsafe] loss_timeout (1 s), as in stop
    // motion, flies a UAV cruising between cells out of them; here the failsafe flies it
    // two control ticks after its last command.
    let extra = ["--motion", "continuous", "--tick-timeout", "0.5", "--no-record"];
    let f = signal_agent_1_mid_run("launch-stop-continuous", "paper.toml", &extra, (5, 500), libc::SIGSTOP)?;
    let s = &f.summary;
    let events = fault_events(s, 1);
    assert_eq!(&events[..2], ["silent", "failsafe"], "{:?}", s.faults);
    let engaged = s.faults.iter().find(|e| e.uav == 1 && e.event == EventKind::Failsafe).unwrap();
    assert!(engaged.detail.contains("(continuous motion: 2 control ticks)"), "{}", engaged.detail);
    assert_eq!(s.containment.violations, 0, "{:?}", s.containment);
    Ok(())
}
