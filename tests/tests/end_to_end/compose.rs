//! The paper scenario under Docker Compose: one container per process on a private network,
//! from the image `docker/build-offline.sh` builds with no registry. Containers change the
//! transport, not the result: a lockstep run writes the same `trajectory.csv` bytes as
//! `launch run` on loopback. An agent container killed or cut off from the network mid-run
//! is the world failsafe's business. Across sites whose networks meet only through a chain of
//! zenoh routers, the trajectory is the same again; and in secure mode, with the compose file
//! `launch credentials --compose` writes (one service per UAV, each given only its own
//! credential files, TLS between containers). Every test brings its compose project down and
//! checks that no container, network or volume of it is left.
//!
//! Without a Docker engine these tests print why and pass, unless `SWARM_REQUIRE_DOCKER=1`
//! (CI on the development machine), where a missing engine fails them.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, ensure, Context, Result};
use swarm_common::run_folder::{SCENARIO_FILE, SUMMARY_FILE, TRAJECTORY_FILE, TRAJECTORY_PARTIAL_FILE};
use swarm_common::scenario::Scenario;
use swarm_common::summary::{Status, Summary};
use swarm_tests::{launch, repo, run_id, scenario, summary, wait_for_clock, Guard};

/// The tag the tests build and run; users' `uav-swarm:local` is left alone.
const IMAGE: &str = "uav-swarm:test";
/// The label `build-offline.sh` puts on the image: the SHA-256 of the binary it holds.
const BINARY_LABEL: &str = "org.swarm.launch-sha256";
const BUILD_TIMEOUT: Duration = Duration::from_secs(300);
const RUN_TIMEOUT: Duration = Duration::from_secs(240);
const DOWN_TIMEOUT: Duration = Duration::from_secs(60);

/// Docker and Compose are here, or the test is skipped (returns None) with the reason printed;
/// with `SWARM_REQUIRE_DOCKER=1` their absence fails the test instead.
fn docker_or_skip(test: &str) -> Option<Compose> {
    let reason = match (docker_ok(), Compose::find()) {
        (Ok(()), Ok(compose)) => return Some(compose),
        (Err(e), _) | (Ok(()), Err(e)) => e,
    };
    if std::env::var("SWARM_REQUIRE_DOCKER").as_deref() == Ok("1") {
        panic!("{test}: SWARM_REQUIRE_DOCKER=1 but {reason:#}");
    }
    eprintln!("SKIPPED {test}: {reason:#} (set SWARM_REQUIRE_DOCKER=1 to make this a failure)");
    None
}

fn docker_ok() -> Result<()> {
    let out = run(Command::new("docker").arg("info"), Duration::from_secs(30))
        .context("no Docker engine: `docker` cannot be run")?;
    ensure!(
        out.status.success(),
        "no Docker engine answers `docker info`: {}",
        String::from_utf8_lossy(&out.stderr).trim()
    );
    Ok(())
}

/// Runs a command to completion within `timeout`, capturing its output (written to files
/// while it runs, so a chatty command cannot fill a pipe and stall); kills it and fails after
/// `timeout`.
fn run(cmd: &mut Command, timeout: Duration) -> Result<Output> {
    Guard::spawn(&format!("{cmd:?}"), cmd)?.wait(timeout)
}

/// `docker <args>`, which must succeed; its stdout.
fn docker(args: &[&str]) -> Result<String> {
    let out = run(Command::new("docker").args(args), Duration::from_secs(60))?;
    ensure!(out.status.success(), "docker {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr));
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_owned())
}

/// Builds the offline image from the `launch` binary these tests run, unless the image
/// already holds exactly that binary. Tests run in parallel processes (nextest), so the
/// build is serialised by a file lock and done once.
fn ensure_image() -> Result<()> {
    let bin = swarm_tests::launch_bin();
    let sha = String::from_utf8(run(Command::new("sha256sum").arg(&bin), Duration::from_secs(60))?.stdout)?;
    let sha = sha.split_whitespace().next().context("sha256sum printed nothing")?.to_owned();
    // target/ (or $CARGO_TARGET_DIR): the folder that holds `release/launch`.
    let target = bin.parent().and_then(std::path::Path::parent).context("target/<profile>/launch")?.to_path_buf();
    let lock_path = target.join("docker-offline.lock");
    let lock = std::fs::File::create(&lock_path).with_context(|| format!("creating {}", lock_path.display()))?;
    // SAFETY: flock(2) on a descriptor this function owns; released when `lock` is dropped.
    ensure!(
        unsafe { libc::flock(std::os::fd::AsRawFd::as_raw_fd(&lock), libc::LOCK_EX) } == 0,
        "locking {}",
        lock_path.display()
    );
    let held = run(
        Command::new("docker")
            .args(["image", "inspect", "-f", &format!("{{{{index .Config.Labels {BINARY_LABEL:?}}}}}")])
            .arg(IMAGE),
        Duration::from_secs(30),
    )?;
    if held.status.success() && String::from_utf8_lossy(&held.stdout).trim() == sha {
        return Ok(());
    }
    let started = Instant::now();
    let out = run(
        Command::new(repo().join("docker/build-offline.sh"))
            .env("SWARM_IMAGE", IMAGE)
            .env("SWARM_LAUNCH_BIN", &bin)
            .env("SWARM_STAGE_DIR", target.join("docker-offline-test")),
        BUILD_TIMEOUT,
    )?;
    ensure!(
        out.status.success(),
        "docker/build-offline.sh failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!(
        "built {IMAGE} in {:.1} s: {}",
        started.elapsed().as_secs_f64(),
        String::from_utf8_lossy(&out.stdout).trim()
    );
    Ok(())
}

/// The Compose command line this machine has: `docker-compose` (v1, what docs/containers.md shows),
/// else the `docker compose` plugin.
#[derive(Clone)]
struct Compose {
    program: &'static str,
    prefix: &'static [&'static str],
}

impl Compose {
    fn find() -> Result<Self> {
        for (program, prefix) in [("docker-compose", &[][..]), ("docker", &["compose"][..])] {
            let ok = Command::new(program)
                .args(prefix)
                .arg("version")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success());
            if ok {
                return Ok(Self { program, prefix });
            }
        }
        bail!("neither `docker-compose` nor `docker compose` is installed")
    }
}

/// One compose project of one test: its own name, run id and output folder. Dropping it
/// brings the project down, whatever happened.
struct Stack {
    compose: Compose,
    project: String,
    run: String,
    scenario: PathBuf,
    out: PathBuf,
    user: String,
    files: Vec<PathBuf>,
    env: Vec<(&'static str, String)>,
    /// Set once `down` has run and found nothing left, so the guard need not run it again.
    down_clean: std::cell::Cell<bool>,
}

impl Stack {
    fn new(compose: Compose, test: &str, dir: &Path) -> Result<Self> {
        let run = run_id(test);
        let project = format!("swarm-test-{}", run.trim_start_matches("t-")).to_lowercase();
        let out = dir.join("compose");
        std::fs::create_dir_all(&out)?;
        // As root, run the containers as another user, so the test shows that the output
        // belongs to the uid given, not to whoever the container would default to.
        // SAFETY: getuid/getgid cannot fail.
        let (uid, gid) = unsafe { (libc::getuid(), libc::getgid()) };
        let (uid, gid) = if uid == 0 { (4321, 4321) } else { (uid, gid) };
        std::os::unix::fs::chown(&out, Some(uid), Some(gid))?;
        Ok(Self {
            compose,
            project,
            run,
            scenario: scenario("paper.toml"),
            out,
            user: format!("{uid}:{gid}"),
            files: vec![repo().join("docker-compose.yml")],
            env: Vec::new(),
            down_clean: std::cell::Cell::new(false),
        })
    }

    fn uid(&self) -> u32 {
        self.user.split(':').next().and_then(|u| u.parse().ok()).expect("uid:gid")
    }

    fn command(&self, args: &[&str]) -> Command {
        let mut cmd = Command::new(self.compose.program);
        cmd.args(self.compose.prefix).arg("-p").arg(&self.project);
        for f in &self.files {
            cmd.arg("-f").arg(f);
        }
        cmd.args(args)
            .current_dir(repo())
            .env("SWARM_IMAGE", IMAGE)
            .env("SWARM_SCENARIO", &self.scenario)
            .env("SWARM_OUT", &self.out)
            .env("SWARM_USER", &self.user)
            .env("SWARM_RUN", &self.run)
            .env_remove("SWARM_UAVS")
            .env_remove("SWARM_UAVS_A")
            .env_remove("SWARM_UAVS_B")
            .env_remove("SWARM_UAVS_C")
            .env_remove("SWARM_ROUTER_PORT")
            .env_remove("SWARM_JOIN_TIMEOUT")
            .env_remove("RUST_LOG");
        cmd.envs(self.env.iter().map(|(k, v)| (k, v)));
        cmd
    }

    /// The documented command (docs/containers.md), `up --exit-code-from world world`, with `uavs` agents; its
    /// output goes to `compose-up.log` beside the output folder.
    fn up(&self, uavs: usize) -> Result<Guard> {
        self.up_scaled(&[("agent", uavs)])
    }

    /// [`Stack::up`] with `--scale service=N` for each agent service given.
    fn up_scaled(&self, scales: &[(&str, usize)]) -> Result<Guard> {
        let scales: Vec<String> = scales.iter().map(|(service, n)| format!("{service}={n}")).collect();
        let mut args = vec!["up", "--no-color", "--exit-code-from", "world"];
        for scale in &scales {
            args.extend(["--scale", scale.as_str()]);
        }
        args.push("world");
        let mut cmd = self.command(&args);
        Guard::spawn_logged(&format!("compose up ({})", self.project), &mut cmd, &self.up_log())
    }

    fn up_log(&self) -> PathBuf {
        self.out.with_file_name("compose-up.log")
    }

    /// The ids of this project's containers of `service` (running or stopped).
    fn containers(&self, service: &str) -> Result<Vec<String>> {
        let ids = docker(&[
            "ps",
            "-aq",
            "--filter",
            &format!("label=com.docker.compose.project={}", self.project),
            "--filter",
            &format!("label=com.docker.compose.service={service}"),
        ])?;
        Ok(ids.lines().map(str::to_owned).collect())
    }

    /// The agent container flying `uav` (from its "joined run" log line).
    fn agent_flying(&self, uav: u32, timeout: Duration) -> Result<String> {
        let deadline = Instant::now() + timeout;
        loop {
            for id in self.containers("agent")? {
                let logs = run(Command::new("docker").args(["logs", &id]), Duration::from_secs(30))?;
                let text = String::from_utf8_lossy(&logs.stderr);
                if text.lines().any(|l| l.contains("joined run") && l.contains(&format!("uav={uav} "))) {
                    return Ok(id);
                }
            }
            ensure!(Instant::now() < deadline, "no agent container logged joining as UAV {uav}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Every container's exit code, waiting up to `timeout` for each to stop by itself.
    fn exit_codes(&self, service: &str, timeout: Duration) -> Result<Vec<(String, i32)>> {
        let mut codes = Vec::new();
        for id in self.containers(service)? {
            let out = run(Command::new("docker").args(["wait", &id]), timeout)
                .with_context(|| format!("{service} container {id} still running after {timeout:?}"))?;
            ensure!(out.status.success(), "docker wait {id}: {}", String::from_utf8_lossy(&out.stderr));
            codes.push((id, String::from_utf8_lossy(&out.stdout).trim().parse()?));
        }
        Ok(codes)
    }

    /// What `compose up` printed and every service's logs, for failure messages.
    fn logs(&self) -> String {
        let up = std::fs::read_to_string(self.up_log()).unwrap_or_default();
        match run(&mut self.command(&["logs", "--no-color"]), Duration::from_secs(60)) {
            Ok(out) => {
                format!("{up}{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
            }
            Err(e) => format!("{up}(no service logs: {e:#})"),
        }
    }

    /// `down -v --remove-orphans`, then what of the project is left (must be nothing).
    fn down(&self) -> Result<Vec<String>> {
        let out = run(&mut self.command(&["down", "-v", "--remove-orphans", "--timeout", "5"]), DOWN_TIMEOUT)?;
        ensure!(out.status.success(), "compose down: {}", String::from_utf8_lossy(&out.stderr));
        let label = format!("label=com.docker.compose.project={}", self.project);
        let mut left = Vec::new();
        for (kind, args) in [
            ("container", vec!["ps", "-aq", "--filter", &label]),
            ("network", vec!["network", "ls", "-q", "--filter", &label]),
            ("volume", vec!["volume", "ls", "-q", "--filter", &label]),
        ] {
            left.extend(docker(&args)?.lines().map(|id| format!("{kind} {id}")));
        }
        self.down_clean.set(left.is_empty());
        Ok(left)
    }
}

impl Drop for Stack {
    fn drop(&mut self) {
        if self.down_clean.get() {
            return;
        }
        match self.down() {
            Ok(left) if left.is_empty() => {}
            Ok(left) => eprintln!("compose project {} left behind: {left:?}", self.project),
            Err(e) => eprintln!("bringing compose project {} down failed: {e:#}", self.project),
        }
    }
}

/// Waits for the compose run to end and returns the world's exit code.
fn finish(stack: &Stack, up: Guard) -> Result<i32> {
    let out = up.wait(RUN_TIMEOUT).with_context(|| stack.logs())?;
    out.status.code().with_context(|| format!("compose up killed by a signal\n{}", stack.logs()))
}

/// Waits until the world has simulated `t` seconds (the last complete row of the partial
/// trajectory file).
fn wait_for_sim_time(out: &Path, t: f64, timeout: Duration) -> Result<()> {
    let deadline = Instant::now() + timeout;
    loop {
        let text = std::fs::read_to_string(out.join(TRAJECTORY_PARTIAL_FILE)).unwrap_or_default();
        let last = text.lines().rev().nth(1).and_then(|l| l.split(',').next()?.parse::<f64>().ok());
        if last.is_some_and(|now| now >= t) {
            return Ok(());
        }
        ensure!(Instant::now() < deadline, "the world did not reach t = {t} s within {timeout:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn owned_by(path: &Path, uid: u32) -> Result<()> {
    use std::os::unix::fs::MetadataExt;
    let owner = std::fs::metadata(path).with_context(|| format!("reading {}", path.display()))?.uid();
    ensure!(owner == uid, "{} belongs to uid {owner}, not to {uid} (SWARM_USER)", path.display());
    Ok(())
}

/// Runs the same scenario with `launch run` on loopback and checks that the compose run wrote
/// the same `trajectory.csv` bytes (and the same recording, when there is one). Returns the
/// loopback run's wall time from start to exit, its summary and the trajectory's size.
fn same_files_as_on_loopback(stack: &Stack, dir: &Path) -> Result<(Duration, Summary, usize)> {
    let loopback = dir.join("loopback");
    let paper = stack.scenario.to_str().unwrap();
    let started = Instant::now();
    let out = launch(&["run", paper, "--out", loopback.to_str().unwrap(), "--quiet"], RUN_TIMEOUT)?;
    let wall = started.elapsed();
    ensure!(out.status.success(), "launch run on loopback failed: {}", String::from_utf8_lossy(&out.stderr));
    let a = std::fs::read(stack.out.join(TRAJECTORY_FILE))?;
    let b = std::fs::read(loopback.join(TRAJECTORY_FILE))?;
    if a != b {
        let (la, lb) = (String::from_utf8_lossy(&a), String::from_utf8_lossy(&b));
        let first = la.lines().zip(lb.lines()).position(|(x, y)| x != y);
        bail!(
            "trajectory.csv differs between compose ({} bytes) and loopback ({} bytes), first at line {:?}",
            a.len(),
            b.len(),
            first.map(|i| i + 1)
        );
    }
    let recordings: Vec<_> = std::fs::read_dir(&loopback)?
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|name| name.ends_with(".mcap"))
        .collect();
    for name in &recordings {
        let compose = std::fs::read(stack.out.join(name)).with_context(|| format!("the compose run has no {name}"))?;
        ensure!(compose == std::fs::read(loopback.join(name))?, "{name} differs between compose and loopback");
    }
    Ok((wall, summary(&loopback)?, a.len()))
}

#[test]
fn the_paper_scenario_in_compose_succeeds_and_writes_the_same_trajectory_as_on_loopback() -> Result<()> {
    let Some(compose) = docker_or_skip("compose paper") else { return Ok(()) };
    ensure_image()?;
    let dir = tempfile::tempdir()?;
    let stack = Stack::new(compose, "compose-paper", dir.path())?;
    let uavs = Scenario::load(&stack.scenario)?.uav_count();

    let started = Instant::now();
    let code = finish(&stack, stack.up(uavs)?)?;
    let compose_wall = started.elapsed();
    assert_eq!(code, 0, "world's exit code\n{}", stack.logs());
    let world = stack.exit_codes("world", Duration::from_secs(10))?;
    assert_eq!(world.len(), 1);
    // The agents leave by themselves when the world ends the run.
    let agents = stack.exit_codes("agent", Duration::from_secs(20))?;
    assert_eq!(agents.len(), uavs, "one agent container per UAV");
    assert!(agents.iter().all(|(_, c)| *c == 0), "agent exit codes {agents:?}\n{}", stack.logs());

    let s: Summary = summary(&stack.out)?;
    assert_eq!(s.status, Status::Success, "{}", s.reason);
    assert_eq!(s.run_id, stack.run);
    assert_eq!(s.clock, swarm_common::summary::ClockKind::Lockstep);
    assert!(s.uavs.iter().all(|u| u.reached));
    for file in [SUMMARY_FILE, TRAJECTORY_FILE, SCENARIO_FILE] {
        owned_by(&stack.out.join(file), stack.uid())?;
    }
    assert!(!stack.out.join(TRAJECTORY_PARTIAL_FILE).exists());

    let (loopback_wall, l, bytes) = same_files_as_on_loopback(&stack, dir.path())?;
    eprintln!(
        "compose: {:.2} s from `up` to its exit (run {:.2} s wall, world start-up {:.2} s, tick p50/p99 {:.0}/{:.0} µs); \
         loopback `launch run`: {:.2} s (run {:.2} s wall, tick p50/p99 {:.0}/{:.0} µs); {bytes} identical trajectory bytes",
        compose_wall.as_secs_f64(),
        s.wall_time_s,
        s.startup_s,
        s.tick_rtt_us.p50,
        s.tick_rtt_us.p99,
        loopback_wall.as_secs_f64(),
        l.wall_time_s,
        l.tick_rtt_us.p50,
        l.tick_rtt_us.p99,
    );

    let left = stack.down()?;
    assert!(left.is_empty(), "left behind after down: {left:?}");
    Ok(())
}

/// The mount points inside a container.
fn mounts_of(id: &str) -> Result<BTreeSet<String>> {
    let text = docker(&["inspect", "-f", "{{range .Mounts}}{{.Destination}} {{end}}", id])?;
    Ok(text.split_whitespace().map(str::to_owned).collect())
}

#[test]
fn a_secure_paper_run_in_compose_with_a_service_per_uav_succeeds_and_writes_the_same_trajectory_as_on_loopback(
) -> Result<()> {
    let Some(compose) = docker_or_skip("compose secure") else { return Ok(()) };
    ensure_image()?;
    let dir = tempfile::tempdir()?;
    let mut stack = Stack::new(compose, "compose-secure", dir.path())?;
    let uavs = Scenario::load(&stack.scenario)?.uav_count();
    let creds = dir.path().join("creds");
    let args = ["credentials", stack.scenario.to_str().unwrap(), "--run", &stack.run, "--out", creds.to_str().unwrap()];
    let o = launch(&[&args[..], &["--compose"]].concat(), Duration::from_secs(60))?;
    ensure!(o.status.success(), "launch credentials --compose: {}", String::from_utf8_lossy(&o.stderr));
    // The processes run as SWARM_USER, who must be able to read the owner-only files: here
    // they belong to that user, as they would to a user who made them.
    let gid = stack.user.split(':').nth(1).and_then(|g| g.parse().ok());
    for path in std::iter::once(creds.clone()).chain(std::fs::read_dir(&creds)?.map(|e| e.unwrap().path())) {
        std::os::unix::fs::chown(&path, Some(stack.uid()), gid)?;
    }
    stack.files = vec![creds.join("docker-compose.yml")];

    let code = finish(&stack, stack.up_scaled(&[])?)?;
    assert_eq!(code, 0, "world's exit code\n{}", stack.logs());
    let s: Summary = summary(&stack.out)?;
    assert_eq!(s.status, Status::Success, "{}", s.reason);
    assert_eq!(s.run_id, stack.run);
    let logs = stack.logs();
    assert!(logs.contains("quic/"), "the world listened on QUIC\n{logs}");
    // Each UAV's own service, which joined as that UAV, left by itself, and was given only
    // its own credential files; the world none of the agents' keys.
    for k in 0..uavs {
        let codes = stack.exit_codes(&format!("agent-{k}"), Duration::from_secs(20))?;
        assert_eq!(codes.len(), 1, "one container for agent {k}");
        assert_eq!(codes[0].1, 0, "agent {k}'s exit code\n{logs}");
        let expected: BTreeSet<String> = ["json5", "crt", "key"]
            .iter()
            .map(|ext| format!("/secure/agent-{k}.{ext}"))
            .chain(["/secure/ca.crt".to_owned()])
            .collect();
        assert_eq!(mounts_of(&codes[0].0)?, expected, "agent {k}'s mounts");
    }
    let world = stack.containers("world")?;
    let mounts = mounts_of(&world[0])?;
    let expected: BTreeSet<String> = ["access.json", "dictionary.txt", "world.crt", "world.key", "ca.crt"]
        .iter()
        .map(|f| format!("/secure/{f}"))
        .chain(["/scenario/scenario.toml".to_owned(), "/out".to_owned()])
        .collect();
    assert_eq!(mounts, expected, "the world's mounts");

    let (_, l, bytes) = same_files_as_on_loopback(&stack, dir.path())?;
    eprintln!(
        "secure compose: run {:.2} s wall, start-up {:.2} s, tick p50/p99 {:.0}/{:.0} µs; loopback plain run tick p50 \
         {:.0} µs; {bytes} identical trajectory bytes",
        s.wall_time_s, s.startup_s, s.tick_rtt_us.p50, s.tick_rtt_us.p99, l.tick_rtt_us.p50
    );
    let left = stack.down()?;
    assert!(left.is_empty(), "left behind after down: {left:?}");
    Ok(())
}

#[test]
fn through_the_router_overlay_an_agent_on_the_host_joins_the_containers_and_the_trajectory_is_the_same() -> Result<()> {
    let Some(compose) = docker_or_skip("compose router") else { return Ok(()) };
    ensure_image()?;
    let dir = tempfile::tempdir()?;
    let mut stack = Stack::new(compose, "compose-router", dir.path())?;
    // Two UAVs, one in a container and one on the host; a short scenario, since every tick
    // crosses the router both ways (the paper scenario in compose is the test above).
    stack.scenario = scenario("goal_swap.toml");
    stack.files.push(repo().join("docker/compose.router.yml"));
    let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
    stack.env.push(("SWARM_ROUTER_PORT", format!("127.0.0.1:{port}")));
    let uavs = Scenario::load(&stack.scenario)?.uav_count();

    // Every agent but one in a container, the last a process on the host, as an agent on
    // another machine would be: it reaches the router through the port published on the host.
    let up = stack.up(uavs - 1)?;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let host_agent = Guard::launch(
        "agent on the host",
        &["agent", "--run", &stack.run, "--endpoint", &endpoint, "--join-timeout", "120"],
    )?;
    let code = finish(&stack, up)?;
    assert_eq!(code, 0, "world's exit code\n{}", stack.logs());
    let host = host_agent.wait(Duration::from_secs(30))?;
    assert!(host.status.success(), "the agent on the host: {}", String::from_utf8_lossy(&host.stderr));
    assert!(String::from_utf8_lossy(&host.stderr).contains("joined run"));
    assert_eq!(stack.containers("agent")?.len(), uavs - 1);
    let s: Summary = summary(&stack.out)?;
    assert_eq!(s.status, Status::Success, "{}", s.reason);
    let (_, _, bytes) = same_files_as_on_loopback(&stack, dir.path())?;
    eprintln!("through the router: run {:.2} s wall, {bytes} identical trajectory bytes", s.wall_time_s);

    // The router is meant to outlive runs; `down` takes it away with the rest.
    assert_eq!(stack.containers("router")?.len(), 1);
    let left = stack.down()?;
    assert!(left.is_empty(), "left behind after down: {left:?}");
    Ok(())
}

/// The compose networks (`swarm`, `site-b`, …) a container of the project is attached to.
fn networks_of(stack: &Stack, id: &str) -> Result<BTreeSet<String>> {
    let names = docker(&["inspect", "-f", "{{range $name, $_ := .NetworkSettings.Networks}}{{$name}} {{end}}", id])?;
    let prefix = format!("{}_", stack.project);
    names
        .split_whitespace()
        .map(|name| {
            let network = name.strip_prefix(&prefix).map(str::to_owned);
            network.with_context(|| format!("container {id} is on {name}, not a network of this project"))
        })
        .collect()
}

/// An agent in a container of its own on the project's `network`, trying `endpoint` for one
/// second with the stack's run id: where a process on that site can get to.
fn probe_from(stack: &Stack, network: &str, endpoint: &str) -> Result<Guard> {
    let network = format!("{}_{network}", stack.project);
    let args = ["run", "--rm", "--network", &network, IMAGE, "agent", "--run", &stack.run, "--endpoint", endpoint];
    Guard::spawn(
        &format!("probe of {endpoint} from {network}"),
        Command::new("docker").args(args).args(["--join-timeout", "1"]),
    )
}

#[test]
fn across_sites_joined_only_by_a_chain_of_routers_the_trajectory_is_the_same_as_on_loopback() -> Result<()> {
    let Some(compose) = docker_or_skip("compose sites") else { return Ok(()) };
    ensure_image()?;
    let dir = tempfile::tempdir()?;
    let mut stack = Stack::new(compose, "compose-sites", dir.path())?;
    stack.files.push(repo().join("docker/compose.sites.yml"));
    let uavs = Scenario::load(&stack.scenario)?.uav_count();
    // The world on site A, some agents two routers away (site B), the rest three (site C).
    let (on_b, on_c) = (uavs / 2, uavs - uavs / 2);

    let started = Instant::now();
    let up = stack.up_scaled(&[("agent", 0), ("agent-b", on_b), ("agent-c", on_c)])?;
    wait_for_clock(&stack.out, Duration::from_secs(120));
    // While the world runs, a process on site C cannot reach it by name or by address, only
    // through the routers: there, the world answers and refuses the join (every UAV flies).
    let world = stack.containers("world")?;
    ensure!(world.len() == 1, "world containers {world:?}");
    let address = docker(&["inspect", "-f", "{{range .NetworkSettings.Networks}}{{.IPAddress}}{{end}}", &world[0]])?;
    let probes = [
        probe_from(&stack, "site-c", "tcp/world:7447")?,
        probe_from(&stack, "site-c", &format!("tcp/{address}:7447"))?,
        probe_from(&stack, "site-c", "tcp/router-c:7447")?,
    ];
    let [by_name, by_address, through_routers] =
        probes.map(|probe| probe.wait(Duration::from_secs(60)).with_context(|| stack.logs()));
    for (what, out) in [("by name", by_name?), ("by address", by_address?)] {
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains("opening the agent's zenoh session"),
            "an agent on site C reached the world {what} ({address}): {}\n{err}",
            out.status
        );
    }
    let out = through_routers?;
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.code() == Some(3) && err.contains("the run has started"),
        "an agent on site C did not reach the world through the routers: {}\n{err}",
        out.status
    );

    let code = finish(&stack, up)?;
    let compose_wall = started.elapsed();
    assert_eq!(code, 0, "world's exit code\n{}", stack.logs());
    assert!(stack.containers("agent")?.is_empty(), "no agent on the world's site");
    for (service, count) in [("agent-b", on_b), ("agent-c", on_c)] {
        let agents = stack.exit_codes(service, Duration::from_secs(20))?;
        assert_eq!(agents.len(), count, "{service} containers");
        assert!(agents.iter().all(|(_, c)| *c == 0), "{service} exit codes {agents:?}\n{}", stack.logs());
    }

    // The topology is the one docker/compose.sites.yml draws: only the routers are on two
    // networks, and each site's network holds its own containers and its routers.
    let expected: [(&str, &[&str]); 6] = [
        ("world", &["swarm"]),
        ("agent-b", &["site-b"]),
        ("agent-c", &["site-c"]),
        ("router-a", &["swarm", "link-ab"]),
        ("router-b", &["link-ab", "site-b", "link-bc"]),
        ("router-c", &["link-bc", "site-c"]),
    ];
    for (service, networks) in expected {
        let containers = stack.containers(service)?;
        ensure!(!containers.is_empty(), "no {service} container");
        for id in containers {
            let expected: BTreeSet<String> = networks.iter().map(|n| (*n).to_owned()).collect();
            assert_eq!(networks_of(&stack, &id)?, expected, "networks of {service} container {id}");
        }
    }

    let s: Summary = summary(&stack.out)?;
    assert_eq!(s.status, Status::Success, "{}", s.reason);
    assert_eq!(s.clock, swarm_common::summary::ClockKind::Lockstep);
    let (_, l, bytes) = same_files_as_on_loopback(&stack, dir.path())?;
    eprintln!(
        "across sites: {:.2} s from `up` to its exit (run {:.2} s wall, world start-up {:.2} s, tick p50/p99 \
         {:.0}/{:.0} µs; loopback {:.0}/{:.0} µs); {bytes} identical trajectory bytes",
        compose_wall.as_secs_f64(),
        s.wall_time_s,
        s.startup_s,
        s.tick_rtt_us.p50,
        s.tick_rtt_us.p99,
        l.tick_rtt_us.p50,
        l.tick_rtt_us.p99,
    );
    let left = stack.down()?;
    assert!(left.is_empty(), "left behind after down: {left:?}");
    Ok(())
}

/// The UAV whose agent the fault tests take away: UAV 1 has the longest flight of the paper
/// scenario (it arrives last, at 88.7 s), so it is still flying when its agent goes.
const VICTIM: u32 = 1;

/// What the fault tests ask of the outcome: the run went on without the lost agent, the
/// other UAVs arrived, and the summary says what happened to the victim.
fn assert_the_others_arrived_and_the_summary_records(stack: &Stack, code: i32, events: &[&str]) -> Result<()> {
    let s: Summary = summary(&stack.out)?;
    let log = || format!("{}\n{}", serde_json::to_string_pretty(&s).unwrap_or_default(), stack.logs());
    assert!(code == 0 || code == 1, "world exit code {code} (an error)\n{}", log());
    assert_eq!(code == 0, s.status == Status::Success, "the exit code tells success: {code}, {}", s.status);
    assert!(s.collisions.is_empty(), "collisions {:?}\n{}", s.collisions, log());
    for u in &s.uavs {
        if u.id == VICTIM {
            assert!(u.failsafe.is_some(), "UAV {VICTIM} has no failsafe state in the summary\n{}", log());
        } else {
            assert!(u.reached, "UAV {} did not reach its goal without UAV {VICTIM}'s agent\n{}", u.id, log());
        }
    }
    let recorded: Vec<&str> = s.faults.iter().filter(|f| f.uav == VICTIM).map(|f| f.event.as_str()).collect();
    assert!(
        events.iter().any(|e| recorded.contains(e)),
        "summary faults of UAV {VICTIM} are {recorded:?}, expected one of {events:?}\n{}",
        log()
    );
    assert!(recorded.contains(&"failsafe"), "the failsafe taking over is not recorded: {recorded:?}\n{}", log());
    Ok(())
}

#[test]
fn an_agent_container_killed_mid_run_is_handled_by_the_failsafe_and_the_others_arrive() -> Result<()> {
    let Some(compose) = docker_or_skip("compose agent killed") else { return Ok(()) };
    ensure_image()?;
    let dir = tempfile::tempdir()?;
    let stack = Stack::new(compose, "compose-kill", dir.path())?;
    let up = stack.up(Scenario::load(&stack.scenario)?.uav_count())?;
    wait_for_clock(&stack.out, Duration::from_secs(60));
    let victim = stack.agent_flying(VICTIM, Duration::from_secs(10))?;
    wait_for_sim_time(&stack.out, 5.0, Duration::from_secs(60))?;
    docker(&["kill", &victim])?;
    let code = finish(&stack, up)?;
    assert_the_others_arrived_and_the_summary_records(&stack, code, &["lost"])?;
    for (id, c) in stack.exit_codes("agent", Duration::from_secs(20))? {
        let expected = if id == victim { 137 } else { 0 };
        assert_eq!(c, expected, "agent container {id}\n{}", stack.logs());
    }
    let left = stack.down()?;
    assert!(left.is_empty(), "left behind after down: {left:?}");
    Ok(())
}

#[test]
fn an_agent_container_cut_off_from_the_network_is_handled_by_the_failsafe_and_the_others_arrive() -> Result<()> {
    let Some(compose) = docker_or_skip("compose agent disconnected") else { return Ok(()) };
    ensure_image()?;
    let dir = tempfile::tempdir()?;
    let stack = Stack::new(compose, "compose-disconnect", dir.path())?;
    let up = stack.up(Scenario::load(&stack.scenario)?.uav_count())?;
    wait_for_clock(&stack.out, Duration::from_secs(60));
    let victim = stack.agent_flying(VICTIM, Duration::from_secs(10))?;
    let network = docker(&[
        "network",
        "ls",
        "--format",
        "{{.Name}}",
        "--filter",
        &format!("label=com.docker.compose.project={}", stack.project),
    ])?;
    ensure!(network.lines().count() == 1, "expected one network of the project, found {network:?}");
    wait_for_sim_time(&stack.out, 5.0, Duration::from_secs(60))?;
    let cut_at = Instant::now();
    docker(&["network", "disconnect", &network, &victim])?;
    let code = finish(&stack, up)?;
    // Cut off, the world is silent for the agent: lockstep's deadline or the zenoh lease
    // makes the world treat it as silent or lost.
    assert_the_others_arrived_and_the_summary_records(&stack, code, &["silent", "lost"])?;
    // The cut-off agent notices that the world is gone (its zenoh lease expires) and stops
    // by itself with its "world lost" code; the others leave when the run ends.
    for (id, c) in stack.exit_codes("agent", Duration::from_secs(30))? {
        let expected = if id == victim { 4 } else { 0 };
        assert_eq!(c, expected, "agent container {id}\n{}", stack.logs());
    }
    eprintln!("the cut-off agent's container had stopped {:.1} s after the cut", cut_at.elapsed().as_secs_f64());
    let left = stack.down()?;
    assert!(left.is_empty(), "left behind after down: {left:?}");
    Ok(())
}
