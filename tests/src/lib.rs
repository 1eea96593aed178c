//! The harness of the end-to-end tests: it finds the real binaries, gives each test a
//! unique loopback port and output folder, runs processes with a timeout on every wait,
//! and stops whatever a test started, even when the test fails.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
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

/// A free TCP port on 127.0.0.1 as a zenoh endpoint.
pub fn free_endpoint() -> String {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind 127.0.0.1:0");
    format!("tcp/127.0.0.1:{}", listener.local_addr().expect("local addr").port())
}

/// A unique run id for a test: the test's name, this process and a counter.
pub fn run_id(test: &str) -> String {
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    format!("t-{test}-{}-{n}", std::process::id())
}

/// A child process that is killed and reaped when dropped.
pub struct Guard {
    pub child: Child,
    pub name: String,
}

impl Guard {
    /// Starts `launch <args>`, with stdout and stderr captured.
    pub fn launch(name: &str, args: &[&str]) -> Result<Self> {
        let child = Command::new(launch_bin())
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("starting {name}"))?;
        Ok(Self { child, name: name.to_owned() })
    }

    /// Waits for the process to exit within `timeout`, returning its output; kills it and
    /// fails when it does not.
    pub fn wait(mut self, timeout: Duration) -> Result<Output> {
        let deadline = Instant::now() + timeout;
        loop {
            if self.child.try_wait()?.is_some() {
                break;
            }
            if Instant::now() >= deadline {
                let _ = self.child.kill();
                let out = self.collect()?;
                bail!(
                    "{} did not finish within {:?}; stderr:\n{}",
                    self.name,
                    timeout,
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        self.collect()
    }

    fn collect(&mut self) -> Result<Output> {
        use std::io::Read;
        let status: ExitStatus = self.child.wait()?;
        let mut stdout = Vec::new();
        let mut stderr = Vec::new();
        if let Some(mut s) = self.child.stdout.take() {
            s.read_to_end(&mut stdout)?;
        }
        if let Some(mut s) = self.child.stderr.take() {
            s.read_to_end(&mut stderr)?;
        }
        Ok(Output { status, stdout, stderr })
    }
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
    while !out.join("trajectory.csv.partial").exists() {
        assert!(Instant::now() < deadline, "the world at {} never started its clock", out.display());
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Reads `<dir>/summary.json`.
pub fn summary(dir: &Path) -> Result<Summary> {
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// One parsed row of `trajectory.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub t: f64,
    pub id: u32,
    pub x: [f64; 3],
    pub v: [f64; 3],
    pub r: [f64; 9],
    pub w: [f64; 3],
    pub f: f64,
    pub m: [f64; 3],
    pub xd: [f64; 3],
}

/// Reads `<dir>/trajectory.csv`, checking the header and every row's width.
pub fn trajectory(dir: &Path) -> Result<Vec<Row>> {
    let path = dir.join("trajectory.csv");
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header = lines.next().context("empty trajectory")?;
    anyhow::ensure!(
        header == "t,id,x,y,z,vx,vy,vz,r11,r12,r13,r21,r22,r23,r31,r32,r33,wx,wy,wz,f,m1,m2,m3,xd,yd,zd",
        "unexpected header {header}"
    );
    lines
        .enumerate()
        .map(|(i, line)| {
            let v: Vec<f64> = line
                .split(',')
                .map(|c| c.parse::<f64>())
                .collect::<std::result::Result<_, _>>()
                .with_context(|| format!("row {} of {}: {line}", i + 2, path.display()))?;
            anyhow::ensure!(v.len() == 27, "row {} has {} columns", i + 2, v.len());
            let a3 = |k: usize| [v[k], v[k + 1], v[k + 2]];
            Ok(Row {
                t: v[0],
                id: v[1] as u32,
                x: a3(2),
                v: a3(5),
                r: std::array::from_fn(|k| v[8 + k]),
                w: a3(17),
                f: v[20],
                m: a3(21),
                xd: a3(24),
            })
        })
        .collect()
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

/// Starts `launch world <scenario> --out <out> --run <run> --endpoint <endpoint> <extra>`.
pub fn world_process(run: &str, endpoint: &str, scenario: &Path, out: &Path, extra: &[&str]) -> Result<Guard> {
    let (scenario, out) = (scenario.to_str().expect("UTF-8 path"), out.to_str().expect("UTF-8 path"));
    let mut args = vec!["world", scenario, "--out", out, "--run", run, "--endpoint", endpoint];
    args.extend_from_slice(extra);
    Guard::launch(&format!("world {run}"), &args)
}

/// Starts `launch agent --run <run> --endpoint <endpoint> --join-timeout 20 <extra>`.
pub fn agent_process(run: &str, endpoint: &str, extra: &[&str]) -> Result<Guard> {
    let mut args = vec!["agent", "--run", run, "--endpoint", endpoint, "--join-timeout", "20"];
    args.extend_from_slice(extra);
    Guard::launch(&format!("agent {run} {}", extra.join(" ")), &args)
}
