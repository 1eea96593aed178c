//! The bare loop the project's tick is compared with: the bench process plays a world that
//! does nothing but publish one frame per echo process and wait for every reply, tick after
//! tick. It has the world's shape (a zenoh router session from [`bus::world_config`], one
//! publisher per UAV, one subscriber on every reply, a 2-thread runtime, the same resend and
//! deadline rules) and none of its work (no sensing, encoding, bookkeeping or physics).

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, ensure, Context, Result};
use swarm_common::bus::{self, BusOptions};
use swarm_common::protocol::keys::RunId;
use swarm_common::summary::Percentiles;

use super::memory::wait_with_usage;
use super::wire;
use crate::children::Proc;
use crate::children::{free_loopback_endpoint, log_tail};

/// One bare loop's numbers.
pub struct BareRun {
    pub ticks: u64,
    pub tick_rtt_us: Percentiles,
    /// Frames published again because a reply had not come within 100 ms.
    pub resends: u64,
    /// From starting the first echo process to every echo's token seen [s].
    pub startup_s: f64,
    /// From the first tick's frames to the last tick's replies [s].
    pub wall_s: f64,
    /// Peak resident memory of each echo process [MiB]: what a bare zenoh client costs.
    pub echo_rss_mib: Vec<f64>,
    /// CPU time of all echo processes together, start-up and shutdown included [s].
    pub echoes_cpu_s: f64,
}

/// As long as the world's default lockstep deadline: a tick missing a reply this long is a failure.
const TICK_TIMEOUT: Duration = Duration::from_secs(2);
/// As the world: a frame lost before a subscription propagated is published again.
const RESEND_AFTER: Duration = Duration::from_millis(100);
/// How long the echo processes have to start and declare their tokens.
const READY_TIMEOUT: Duration = Duration::from_secs(30);

/// The echo processes and their logs.
struct Echoes {
    procs: Vec<Proc>,
    logs: Vec<PathBuf>,
}

impl Echoes {
    /// Fails, with its log's tail, when an echo has exited before its end frame.
    fn check_running(&mut self) -> Result<()> {
        for (i, p) in self.procs.iter_mut().enumerate() {
            if let Some(status) = p.child.try_wait()? {
                bail!("echo {i} exited early ({status}); its log ends:\n{}", log_tail(&self.logs[i]));
            }
        }
        Ok(())
    }

    /// Waits for every echo to exit after its end frame; their peak memory [MiB] and their
    /// CPU time together [s].
    fn wait_all(&mut self) -> Result<(Vec<f64>, f64)> {
        let (mut rss, mut cpu_s) = (Vec::with_capacity(self.procs.len()), 0.0);
        for (i, p) in self.procs.iter_mut().enumerate() {
            match wait_with_usage(&mut p.child, Duration::from_secs(5))? {
                Some(usage) if usage.status.success() => {
                    rss.push(usage.peak_rss_mib);
                    cpu_s += usage.cpu_s;
                }
                Some(usage) => {
                    bail!("echo {i} failed ({}); its log ends:\n{}", usage.status, log_tail(&self.logs[i]))
                }
                None => bail!("echo {i} did not exit after the end frame; its log ends:\n{}", log_tail(&self.logs[i])),
            }
        }
        Ok((rss, cpu_s))
    }
}

/// Runs `ticks` ticks of the bare loop with `n` echo processes; logs go to `dir/logs`.
pub fn run(exe: &Path, n: usize, ticks: u64, dir: &Path) -> Result<BareRun> {
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let run = RunId::new(&format!("bare-{}-{n}", std::process::id())).expect("a valid run id");
    // Sized like the world process's runtime (world/src/cli.rs).
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let mut echoes = Echoes { procs: Vec::with_capacity(n), logs: Vec::with_capacity(n) };
    runtime.block_on(bare_world(exe, &run, n, ticks, &logs, &mut echoes))
}

async fn bare_world(
    exe: &Path,
    run: &RunId,
    n: usize,
    ticks: u64,
    logs: &Path,
    echoes: &mut Echoes,
) -> Result<BareRun> {
    let endpoint = free_loopback_endpoint()?;
    let mut config = bus::world_config(&BusOptions { endpoint: Some(endpoint.clone()), ..BusOptions::default() })?;
    config.insert_json5("qos/publication", wire::QOS_OVERWRITE).map_err(|e| anyhow!("zenoh QoS overwrite: {e}"))?;
    let session = bus::open(config, "bench world").await?;
    let replies = session.declare_subscriber(wire::cmd_all(run)).await.map_err(anyhow::Error::from_boxed)?;
    let alive = session
        .liveliness()
        .declare_subscriber(wire::alive_all(run))
        .history(true)
        .await
        .map_err(anyhow::Error::from_boxed)?;
    let mut publishers = Vec::with_capacity(n);
    for id in 0..n as u32 {
        let publisher = session.declare_publisher(wire::obs_key(run, id)).await.map_err(anyhow::Error::from_boxed)?;
        wire::check_qos(&format!("{publisher:?}"))?;
        publishers.push(publisher);
    }

    let reply_bytes = wire::command_len().to_string();
    let started = Instant::now();
    for i in 0..n {
        let args: Vec<String> = vec![
            "bench-echo".into(),
            "--run".into(),
            run.to_string(),
            "--endpoint".into(),
            endpoint.clone(),
            "--id".into(),
            i.to_string(),
            "--reply-bytes".into(),
            reply_bytes.clone(),
        ];
        let log = logs.join(format!("echo-{i}.log"));
        echoes.procs.push(Proc::spawn(&format!("echo {i}"), exe, &args, &log, false)?);
        echoes.logs.push(log);
    }

    // Ready when every echo's token is seen; a token is declared after its subscriber, and
    // one that vanishes later shows up as a missing reply, not here.
    let ready_by = Instant::now() + READY_TIMEOUT;
    let mut ready = HashSet::new();
    while ready.len() < n {
        tokio::select! {
            sample = alive.recv_async() => {
                let sample = sample.map_err(|e| anyhow!("the liveliness subscriber closed: {e}"))?;
                ready.insert(sample.key_expr().as_str().to_owned());
            }
            _ = tokio::time::sleep(Duration::from_millis(100)) => {
                echoes.check_running()?;
                let (seen, limit) = (ready.len(), READY_TIMEOUT);
                ensure!(Instant::now() < ready_by, "only {seen} of {n} echo processes were ready within {limit:?}");
            }
        }
    }

    let startup_s = started.elapsed().as_secs_f64();

    let obs_len = wire::observation_len();
    let clock_started = Instant::now();
    let mut rtts = Vec::with_capacity(ticks as usize);
    let mut resends = 0u64;
    for tick in 0..ticks {
        let published = Instant::now();
        for (id, publisher) in publishers.iter().enumerate() {
            publisher.put(wire::frame(tick, id as u32, obs_len)).await.map_err(anyhow::Error::from_boxed)?;
        }
        let mut answered = vec![false; n];
        let mut pending = n;
        let deadline = tokio::time::Instant::now() + TICK_TIMEOUT;
        let mut resend = tokio::time::interval_at(tokio::time::Instant::now() + RESEND_AFTER, RESEND_AFTER);
        while pending > 0 {
            tokio::select! {
                sample = replies.recv_async() => {
                    let sample = sample.map_err(|e| anyhow!("the reply subscriber closed: {e}"))?;
                    // Anything else is a late reply to a frame published twice.
                    if let Some((t, id)) = wire::parse(&sample.payload().to_bytes()) {
                        if t == tick && answered.get(id as usize) == Some(&false) {
                            answered[id as usize] = true;
                            pending -= 1;
                        }
                    }
                }
                _ = resend.tick() => {
                    for id in (0..n).filter(|&i| !answered[i]) {
                        resends += 1;
                        let frame = wire::frame(tick, id as u32, obs_len);
                        publishers[id].put(frame).await.map_err(anyhow::Error::from_boxed)?;
                    }
                }
                _ = tokio::time::sleep_until(deadline) => {
                    echoes.check_running()?;
                    let missing: Vec<usize> = (0..n).filter(|&i| !answered[i]).collect();
                    let tail = log_tail(&echoes.logs[missing[0]]);
                    bail!(
                        "echo processes {missing:?} did not answer tick {tick} within {TICK_TIMEOUT:?}; \
                         echo {} log ends:\n{tail}",
                        missing[0]
                    );
                }
            }
        }
        rtts.push(published.elapsed().as_secs_f64() * 1e6);
    }
    let wall_s = clock_started.elapsed().as_secs_f64();

    for publisher in &publishers {
        publisher.put(Vec::<u8>::new()).await.map_err(anyhow::Error::from_boxed)?;
    }
    // The session stays open until the echoes are gone, so that no end frame is lost with it.
    let (echo_rss_mib, echoes_cpu_s) = tokio::task::block_in_place(|| echoes.wait_all())?;
    session.close().await.map_err(anyhow::Error::from_boxed)?;
    Ok(BareRun {
        ticks,
        tick_rtt_us: Percentiles::of(&mut rtts),
        resends,
        startup_s,
        wall_s,
        echo_rss_mib,
        echoes_cpu_s,
    })
}
