//! The harness of the end-to-end tests: it finds the real binaries, gives each test a
//! unique run id, starts worlds on a loopback port they bind themselves and report, runs
//! processes with a timeout on every wait, and stops whatever a test started, even when the
//! test fails.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use swarm_common::protocol::report::WorldReport;
use swarm_common::run_folder::{self, TrajectoryRow, TRAJECTORY_FILE, TRAJECTORY_PARTIAL_FILE};
use swarm_common::summary::Summary;

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ sits in the repository").to_path_buf()
}

/// A scenario file of the repository's `scenarios/` folder.
pub fn scenario(name: &str) -> PathBuf {
    repo().join("scenarios").join(name)
}

/// The `launch` binary built beside this test executable (`cargo test --workspace` and
/// `cargo nextest run --workspace` build it, because the launch package has integration
/// tests of its own).
pub fn launch_bin() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let profile_dir = exe.parent().and_then(Path::parent).expect("target/<profile>/deps/<test>");
    let bin = profile_dir.join("launch");
    assert!(
        bin.exists(),
        "{} is missing: run the tests with `cargo nextest run --workspace` (or cargo test --workspace)",
        bin.display()
    );
    bin
}

/// A unique run id for a test: the test's name, this process and a counter.
pub fn run_id(test: &str) -> String {
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    format!("t-{test}-{}-{n}", std::process::id())
}

/// A child process that is killed and reaped when dropped. Its stdout and stderr go to files
/// (by default in a folder the guard owns), so a child that logs a lot never blocks on a full
/// pipe, and a test can read what it has printed so far.
pub struct Guard {
    pub child: Child,
    pub name: String,
    stdout: PathBuf,
    stderr: PathBuf,
    /// The folder of `stdout` and `stderr` when the guard made them; removed with the guard.
    _files: Option<tempfile::TempDir>,
}

impl Guard {
    /// Starts `launch <args>`, with stdout and stderr written to the guard's files.
    pub fn launch(name: &str, args: &[&str]) -> Result<Self> {
        Self::spawn(name, Command::new(launch_bin()).args(args))
    }

    /// Starts `cmd`, with stdout and stderr written to the guard's files.
    pub fn spawn(name: &str, cmd: &mut Command) -> Result<Self> {
        let files = tempfile::Builder::new().prefix("swarm-test-output-").tempdir()?;
        let (stdout, stderr) = (files.path().join("stdout"), files.path().join("stderr"));
        let child = cmd
            .stdin(Stdio::null())
            .stdout(create(&stdout)?)
            .stderr(create(&stderr)?)
            .spawn()
            .with_context(|| format!("starting {name}"))?;
        Ok(Self { child, name: name.to_owned(), stdout, stderr, _files: Some(files) })
    }

    /// Starts `cmd`, with stdout and stderr both written to `log`, which outlives the guard.
    pub fn spawn_logged(name: &str, cmd: &mut Command, log: &Path) -> Result<Self> {
        let file = create(log)?;
        let child = cmd
            .stdin(Stdio::null())
            .stdout(file.try_clone()?)
            .stderr(file)
            .spawn()
            .with_context(|| format!("starting {name}"))?;
        Ok(Self { child, name: name.to_owned(), stdout: log.to_owned(), stderr: log.to_owned(), _files: None })
    }

    /// What the process has written to stdout so far.
    pub fn stdout_text(&self) -> String {
        String::from_utf8_lossy(&self.read(Stream::Stdout)).into_owned()
    }

    /// What the process has written to stderr so far.
    pub fn stderr_text(&self) -> String {
        String::from_utf8_lossy(&self.read(Stream::Stderr)).into_owned()
    }

    fn read(&self, stream: Stream) -> Vec<u8> {
        let path = match stream {
            Stream::Stdout => &self.stdout,
            Stream::Stderr => &self.stderr,
        };
        std::fs::read(path).unwrap_or_default()
    }

    /// Waits until the process has printed a complete stdout line for which `pred` holds and
    /// returns that line; fails when the process exits first or after `timeout`.
    pub fn wait_for_stdout_line(&mut self, pred: impl FnMut(&str) -> bool, timeout: Duration) -> Result<String> {
        self.wait_for_line(Stream::Stdout, pred, timeout)
    }

    /// [`Guard::wait_for_stdout_line`] on stderr, where the processes log.
    pub fn wait_for_stderr_line(&mut self, pred: impl FnMut(&str) -> bool, timeout: Duration) -> Result<String> {
        self.wait_for_line(Stream::Stderr, pred, timeout)
    }

    fn wait_for_line(
        &mut self,
        stream: Stream,
        mut pred: impl FnMut(&str) -> bool,
        timeout: Duration,
    ) -> Result<String> {
        let deadline = Instant::now() + timeout;
        loop {
            let exited = self.child.try_wait()?;
            let text = String::from_utf8_lossy(&self.read(stream)).into_owned();
            // Only lines with their newline are complete: the last one may be half written.
            let complete = text.rfind('\n').map_or("", |end| &text[..end]);
            if let Some(line) = complete.lines().find(|l| pred(l)) {
                return Ok(line.to_owned());
            }
            if let Some(status) = exited {
                bail!(
                    "{} exited ({status}) before printing the {stream} line waited for; stdout:\n{}\nstderr:\n{}",
                    self.name,
                    self.stdout_text(),
                    self.stderr_text()
                );
            }
            if Instant::now() >= deadline {
                bail!(
                    "{} did not print the {stream} line waited for within {timeout:?}; stdout:\n{}\nstderr:\n{}",
                    self.name,
                    self.stdout_text(),
                    self.stderr_text()
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Waits for the process to exit within `timeout`, returning its output; kills it and
    /// fails when it does not.
    pub fn wait(mut self, timeout: Duration) -> Result<Output> {
        let deadline = Instant::now() + timeout;
        let status = loop {
            if let Some(status) = self.child.try_wait()? {
                break status;
            }
            if Instant::now() >= deadline {
                let _ = self.child.kill();
                let _ = self.child.wait();
                bail!("{} did not finish within {:?}; stderr:\n{}", self.name, timeout, self.stderr_text());
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        Ok(Output { status, stdout: self.read(Stream::Stdout), stderr: self.read(Stream::Stderr) })
    }
}

#[derive(Debug, Clone, Copy)]
enum Stream {
    Stdout,
    Stderr,
}

impl std::fmt::Display for Stream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Stream::Stdout => "stdout",
            Stream::Stderr => "stderr",
        })
    }
}

fn create(path: &Path) -> Result<File> {
    File::create(path).with_context(|| format!("creating {}", path.display()))
}

impl Drop for Guard {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Runs `launch <args>` to completion within `timeout`.
pub fn launch(args: &[&str], timeout: Duration) -> Result<Output> {
    Guard::launch(&format!("launch {}", args.join(" ")), args)?.wait(timeout)
}

/// Waits until the world writing to `out` has started its clock (it creates
/// `trajectory.csv.partial` just before the first tick); fails after `timeout`.
pub fn wait_for_clock(out: &Path, timeout: Duration) {
    let deadline = Instant::now() + timeout;
    while !out.join(TRAJECTORY_PARTIAL_FILE).exists() {
        assert!(Instant::now() < deadline, "the world at {} never started its clock", out.display());
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Waits until the world writing to `out` has written at least `ticks` complete ticks of
/// `uavs` UAVs to `trajectory.csv.partial` (one row per UAV per tick; rows reach the file in
/// the writer's buffered chunks, so it may be further on); fails after `timeout`.
pub fn wait_for_ticks(out: &Path, uavs: usize, ticks: usize, timeout: Duration) -> Result<()> {
    let deadline = Instant::now() + timeout;
    let partial = out.join(TRAJECTORY_PARTIAL_FILE);
    loop {
        let text = std::fs::read(&partial).unwrap_or_default();
        // Complete rows end with their newline; the first line is the header.
        let rows = text.iter().filter(|&&b| b == b'\n').count().saturating_sub(1);
        if rows >= uavs * ticks {
            return Ok(());
        }
        if Instant::now() >= deadline {
            bail!(
                "the world at {} wrote {rows} rows within {timeout:?}, not {ticks} ticks of {uavs} UAVs",
                out.display()
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Reads `<dir>/summary.json`.
pub fn summary(dir: &Path) -> Result<Summary> {
    Ok(run_folder::read_summary(dir)?)
}

/// Reads `<dir>/trajectory.csv`, checking the header and every row.
pub fn trajectory(dir: &Path) -> Result<Vec<TrajectoryRow>> {
    Ok(run_folder::read_trajectory(&dir.join(TRAJECTORY_FILE))?)
}

/// Processes whose command line mentions `needle` (a run id or an output folder): a test
/// that started processes checks that none is left behind.
pub fn processes_mentioning(needle: &str) -> Vec<u32> {
    let me = std::process::id();
    let Ok(entries) = std::fs::read_dir("/proc") else { return Vec::new() };
    entries
        .filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|&pid| pid != me)
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .map(|c| String::from_utf8_lossy(&c).replace('\0', " ").contains(needle))
                .unwrap_or(false)
        })
        .collect()
}

/// How long a world may take to open its session and report where it listens.
const LISTEN_TIMEOUT: Duration = Duration::from_secs(30);

/// Starts `launch world <scenario> --out <out> --run <run> --endpoint tcp/127.0.0.1:0
/// --progress <extra>` and waits for its `listening` report: the world binds a free port
/// itself (no port is picked and released first, which another process could take), and
/// the endpoint returned is the one it reported, for agents to connect to.
///
/// With `--secure` among `extra` the world listens on `quic/127.0.0.1:0` instead, secure
/// mode's default ([`world_process_on`] for another protocol).
pub fn world_process(run: &str, scenario: &Path, out: &Path, extra: &[&str]) -> Result<(Guard, String)> {
    let protocol = if extra.contains(&"--secure") { "quic" } else { "tcp" };
    world_process_on(protocol, run, scenario, out, extra)
}

/// [`world_process`] listening on `<protocol>/127.0.0.1:0`.
pub fn world_process_on(
    protocol: &str,
    run: &str,
    scenario: &Path,
    out: &Path,
    extra: &[&str],
) -> Result<(Guard, String)> {
    let (scenario, out) = (scenario.to_str().context("UTF-8 path")?, out.to_str().context("UTF-8 path")?);
    let listen = format!("{protocol}/127.0.0.1:0");
    let mut args = vec!["world", scenario, "--out", out, "--run", run, "--endpoint", &listen, "--progress"];
    args.extend_from_slice(extra);
    let mut world = Guard::launch(&format!("world {run}"), &args)?;
    let mut endpoints = Vec::new();
    let listening = |line: &str| match WorldReport::parse(line) {
        Some(WorldReport::Listening { endpoints: reported }) => {
            endpoints = reported;
            true
        }
        _ => false,
    };
    world.wait_for_stdout_line(listening, LISTEN_TIMEOUT)?;
    let endpoint = endpoints
        .iter()
        .find(|e| e.starts_with(&format!("{protocol}/127.0.0.1:")))
        .with_context(|| format!("world {run} listens on {endpoints:?}, none of them {protocol}/127.0.0.1"))?
        .clone();
    Ok((world, endpoint))
}

/// Starts `launch agent --run <run> --endpoint <endpoint> --join-timeout 20 <extra>`.
pub fn agent_process(run: &str, endpoint: &str, extra: &[&str]) -> Result<Guard> {
    let mut args = vec!["agent", "--run", run, "--endpoint", endpoint, "--join-timeout", "20"];
    args.extend_from_slice(extra);
    Guard::launch(&format!("agent {run} {}", extra.join(" ")), &args)
}

/// Each UAV's last row of `rows` is at `s.sim_time_s` and, for a UAV that reached its goal,
/// within the arrival tolerance of it: the file shows what the summary claims.
pub fn ends_where_the_summary_says(
    s: &Summary,
    scenario: &swarm_common::scenario::Scenario,
    rows: &[TrajectoryRow],
) -> Result<()> {
    for u in &s.uavs {
        let last = rows.iter().rfind(|r| r.id == u.id).context("rows of every UAV")?;
        let off = (last.state.x - scenario.room.centre(u.goal)).norm();
        anyhow::ensure!(
            (last.time - s.sim_time_s).abs() < 1e-9,
            "{}: UAV {} ends at {}, the run at {}",
            s.scenario,
            u.id,
            last.time,
            s.sim_time_s
        );
        anyhow::ensure!(
            !u.reached || off < scenario.sim.arrive_tol,
            "{}: UAV {} arrived but ends {off} m from its goal",
            s.scenario,
            u.id
        );
    }
    Ok(())
}
