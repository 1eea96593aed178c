//! The run as Foxglove sees it: `<out>/run.mcap`, written as the run goes, and, with
//! `--live`, the same channels served over the Foxglove WebSocket protocol.
//!
//! Both sinks hang off one local [`foxglove::Context`] (not the SDK's global one, so several
//! recorders in one process never mix). Log time is simulated time (t seconds → t·10⁹ ns from
//! the epoch), so scrubbing the timeline in Foxglove moves through the run.
//!
//! Channels (Foxglove well-known schemas, protobuf, unless noted):
//! - `/room` `foxglove.SceneUpdate`: the room's outline and floor, one cube per obstacle cell;
//!   once at t = 0, and to every live client when it subscribes.
//! - `/tf` `foxglove.FrameTransforms`: world → `uav<k>` for every UAV, every control tick.
//! - `/uav<k>/pose` `foxglove.PoseInFrame`: the state of each `trajectory.csv` row.
//! - `/uavs` `foxglove.SceneUpdate`: bodies and sensing spheres (in the UAVs' own frames),
//!   goals, temporary goals, A* plans, flown cells; whenever they change, at most every
//!   0.1 s of simulated time, each update complete; to live clients also when they subscribe.
//! - `/uav<k>/metrics` JSON (`swarm.UavMetrics`): position and attitude error, speed, thrust,
//!   moments, waits, temporary goals, mode, every control tick.
//!
//! # Layout
//! - [`scene`]: the messages, built from the scenario and each tick's rows and commands.
//! - this file: the context, the MCAP file, the WebSocket server.

pub mod scene;

use std::fs::{self, File};
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::SyncSender;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use foxglove::messages::{FrameTransforms, PoseInFrame, SceneUpdate};
use foxglove::websocket::{Capability, ChannelView, Client, ServerListener};
use foxglove::{
    Channel, Context, McapWriteOptions, McapWriterHandle, PartialMetadata, RawChannel, Schema, WebSocketServerHandle,
};
use swarm_common::intent::UavId;
use swarm_common::protocol::Command;
use swarm_common::scenario::Scenario;
use tracing::{info, warn};

use crate::sim::{TrajectoryRow, WorldSim};
use scene::Scene;

/// The recording's file name in the output folder.
pub use swarm_common::run_folder::RECORDING_FILE;

/// The `/uavs` scene is refreshed at most this often, in simulated time [ns].
const SCENE_PERIOD_NS: u64 = 100_000_000;

/// What a run records and serves.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordOptions {
    /// Write `<out>/run.mcap`.
    pub file: bool,
    /// Serve the Foxglove WebSocket protocol on this `host:port`.
    pub live: Option<LiveAddr>,
}

impl Default for RecordOptions {
    fn default() -> Self {
        Self { file: true, live: None }
    }
}

/// Where the live view listens: a host name or address and a port (0: any free port).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveAddr {
    pub host: String,
    pub port: u16,
}

impl LiveAddr {
    /// Parses `host:port` (`127.0.0.1:8765`, `localhost:8765`, `[::1]:8765`).
    pub fn parse(s: &str) -> Result<Self, String> {
        let (host, port) = s.rsplit_once(':').ok_or_else(|| format!("{s:?} is not host:port (e.g. 127.0.0.1:8765)"))?;
        let port = port.parse().map_err(|_| format!("{port:?} in {s:?} is not a port number (0-65535)"))?;
        let host = host.strip_prefix('[').and_then(|h| h.strip_suffix(']')).unwrap_or(host);
        if host.is_empty() {
            return Err(format!("{s:?} has no host (e.g. 127.0.0.1:8765)"));
        }
        Ok(Self { host: host.to_owned(), port })
    }
}

impl std::fmt::Display for LiveAddr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.host.contains(':') {
            write!(f, "[{}]:{}", self.host, self.port)
        } else {
            write!(f, "{}:{}", self.host, self.port)
        }
    }
}

/// The recorder the world's clock loop feeds: [`Recorder::tick`] once per control tick,
/// [`Recorder::finish`] at the end. With neither a file nor a live view it does nothing.
///
/// The clock loop only hands each tick's rows and commands over; a worker thread encodes and
/// writes them, so recording stays off the lockstep round trip.
pub struct Recorder {
    active: Option<Active>,
    /// Where the live view listens (the real port when port 0 was asked for).
    live: Option<LiveAddr>,
}

struct Active {
    ticks: SyncSender<Handoff>,
    worker: JoinHandle<Result<Duration>>,
    server: Option<WebSocketServerHandle>,
    /// Ticks not handed over yet, and when the last batch went.
    batch: Vec<TickData>,
    sent_at: Instant,
    /// Time the clock loop spent handing ticks over, and how many.
    handoff: Duration,
    count: u64,
}

/// One tick as the clock loop hands it over.
struct TickData {
    ns: u64,
    rows: Vec<TrajectoryRow>,
    commands: Vec<Option<Command>>,
}

/// What the clock loop hands the worker.
enum Handoff {
    /// Ticks go in batches: waking the worker for each tick would cost about as much as the
    /// recording itself on a busy machine.
    Ticks(Vec<TickData>),
    /// The run ended normally: close the file and rename it into place. Without it (the world
    /// failed) the worker closes `run.mcap.partial` and leaves it under that name.
    Finish,
}

/// The worker's side: the scene, the channels and the file.
struct Worker {
    /// Kept so the channels stay attached to their sinks until the worker is done.
    _context: Arc<Context>,
    scene: Scene,
    tf: Channel<FrameTransforms>,
    poses: Vec<Channel<PoseInFrame>>,
    metrics: Vec<Arc<RawChannel>>,
    /// What a live client that subscribes late is sent, shared with the server's listener.
    latest: Arc<Latest>,
    next_scene_ns: u64,
    last_ns: u64,
    file: Option<McapFile>,
    busy: Duration,
}

struct McapFile {
    handle: McapWriterHandle<BufWriter<File>>,
    partial: PathBuf,
    target: PathBuf,
}

/// The static and the latest `/uavs` scene, for clients that subscribe after they were sent.
struct Latest {
    now_ns: AtomicU64,
    room_channel: Channel<SceneUpdate>,
    room: SceneUpdate,
    uavs_channel: Channel<SceneUpdate>,
    uavs: Mutex<Option<SceneUpdate>>,
}

impl ServerListener for Latest {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let meta = PartialMetadata::with_log_time(self.now_ns.load(Ordering::Relaxed));
        if channel.id() == self.room_channel.id() {
            self.room_channel.log_with_meta_to_sink(&self.room, meta, client.sink_id());
        } else if channel.id() == self.uavs_channel.id() {
            if let Some(uavs) = self.uavs.lock().expect("scene lock").as_ref() {
                self.uavs_channel.log_with_meta_to_sink(uavs, meta, client.sink_id());
            }
        }
    }
}

/// Batches the worker may fall behind by before the clock loop waits for it.
const HANDOFF_CAPACITY: usize = 64;
/// A batch goes when it holds this many ticks …
const BATCH_TICKS: usize = 50;
/// … or when the last one went this long ago (so the live view stays smooth).
const BATCH_AGE: Duration = Duration::from_millis(20);

impl Recorder {
    /// Opens `<out>/run.mcap.partial` (renamed by [`Recorder::finish`]) and starts the live
    /// server, as `options` ask; logs the room at t = 0.
    pub async fn start(scenario: &Scenario, out: &Path, options: &RecordOptions) -> Result<Self> {
        if !options.file && options.live.is_none() {
            return Ok(Self { active: None, live: None });
        }
        let context = Context::new();
        let n = scenario.uav_count() as UavId;
        let room_channel = context.channel_builder("/room").build::<SceneUpdate>();
        let tf = context.channel_builder("/tf").build::<FrameTransforms>();
        let uavs_channel = context.channel_builder("/uavs").build::<SceneUpdate>();
        let poses = (0..n).map(|id| context.channel_builder(format!("/uav{id}/pose")).build::<PoseInFrame>()).collect();
        let metrics = (0..n)
            .map(|id| {
                context
                    .channel_builder(format!("/uav{id}/metrics"))
                    .message_encoding("json")
                    .schema(Schema::new(scene::METRICS_SCHEMA_NAME, "jsonschema", scene::METRICS_SCHEMA.as_bytes()))
                    .build_raw()
                    .context("creating a metrics channel")
            })
            .collect::<Result<_>>()?;
        let scene = Scene::new(scenario);
        let latest = Arc::new(Latest {
            now_ns: AtomicU64::new(0),
            room: scene.room_update(0),
            room_channel,
            uavs_channel,
            uavs: Mutex::new(None),
        });

        let file = if options.file {
            let target = out.join(RECORDING_FILE);
            let partial = out.join(format!("{RECORDING_FILE}.partial"));
            let writer =
                BufWriter::new(File::create(&partial).with_context(|| format!("creating {}", partial.display()))?);
            // Compression is chosen here, not by the mcap crate's feature defaults, so the file
            // is the same whichever features another crate of the build switches on.
            let options = McapWriteOptions::new().compression(None);
            let handle = context
                .mcap_writer_with_options(options)
                .create(writer)
                .with_context(|| format!("starting the recording {}", partial.display()))?;
            Some(McapFile { handle, partial, target })
        } else {
            None
        };

        let server = match &options.live {
            Some(addr) => {
                let handle = context
                    .websocket_server()
                    .name(format!("swarm: {}", scenario.name))
                    .bind(addr.host.clone(), addr.port)
                    .capabilities([Capability::Time])
                    .listener(latest.clone())
                    .message_backlog_size(8192)
                    .start()
                    .await
                    .with_context(|| {
                        format!(
                            "cannot serve the live view on {addr} (is another run using it? choose --live HOST:PORT)"
                        )
                    })?;
                let bound = LiveAddr { host: addr.host.clone(), port: handle.port() };
                info!("live view: open Foxglove and connect to ws://{bound}");
                Some((handle, bound))
            }
            None => None,
        };
        let (server, live) = server.map_or((None, None), |(handle, bound)| (Some(handle), Some(bound)));

        latest.room_channel.log_with_time(&latest.room, 0u64);
        let mut worker = Worker {
            _context: context,
            scene,
            tf,
            poses,
            metrics,
            latest,
            next_scene_ns: 0,
            last_ns: 0,
            file,
            busy: Duration::ZERO,
        };
        let (ticks, handoffs) = std::sync::mpsc::sync_channel(HANDOFF_CAPACITY);
        let worker = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || {
                for handoff in handoffs {
                    match handoff {
                        Handoff::Ticks(batch) => {
                            for tick in &batch {
                                worker.record(tick.ns, &tick.rows, &tick.commands)?;
                            }
                        }
                        Handoff::Finish => return worker.close(true),
                    }
                }
                worker.close(false)
            })
            .context("starting the recorder thread")?;
        let active = Active {
            ticks,
            worker,
            server,
            batch: Vec::with_capacity(BATCH_TICKS),
            sent_at: Instant::now(),
            handoff: Duration::ZERO,
            count: 0,
        };
        Ok(Self { active: Some(active), live })
    }

    /// Where the live view listens, if it was asked for.
    pub fn live_addr(&self) -> Option<&LiveAddr> {
        self.live.as_ref()
    }

    /// Records one control tick: `rows` as written to `trajectory.csv` (state at the tick's
    /// start), with the commands `sim` held over it.
    pub fn tick(&mut self, rows: &[TrajectoryRow], sim: &WorldSim) -> Result<()> {
        let Some(a) = self.active.as_mut() else { return Ok(()) };
        let Some(first) = rows.first() else { return Ok(()) };
        let started = Instant::now();
        let ns = scene::nanos(first.time);
        if let Some(server) = &a.server {
            server.broadcast_time(ns);
        }
        let commands = rows.iter().map(|row| sim.command(row.id).cloned()).collect();
        a.batch.push(TickData { ns, rows: rows.to_vec(), commands });
        a.count += 1;
        if a.batch.len() >= BATCH_TICKS || a.sent_at.elapsed() >= BATCH_AGE {
            let batch = std::mem::replace(&mut a.batch, Vec::with_capacity(BATCH_TICKS));
            a.sent_at = Instant::now();
            if a.ticks.send(Handoff::Ticks(batch)).is_err() {
                bail!("the recorder thread stopped: {}", recorder_failure(&mut self.active));
            }
        }
        a.handoff += started.elapsed();
        Ok(())
    }

    /// Closes the recording and renames it into place, then stops the live server.
    pub async fn finish(mut self) -> Result<()> {
        let Some(mut a) = self.active.take() else { return Ok(()) };
        // A failed send means the worker has stopped; joining it tells why.
        let _ = a.ticks.send(Handoff::Ticks(std::mem::take(&mut a.batch)));
        let _ = a.ticks.send(Handoff::Finish);
        let joined = tokio::task::spawn_blocking(move || a.worker.join()).await?;
        let busy = match joined {
            Ok(result) => result?,
            Err(_) => bail!("the recorder thread panicked"),
        };
        let per_tick_us = |d: Duration| d.as_secs_f64() * 1e6 / a.count.max(1) as f64;
        info!(
            ticks = a.count,
            handoff_us_per_tick = per_tick_us(a.handoff),
            worker_us_per_tick = per_tick_us(busy),
            "recording closed"
        );
        if let Some(server) = a.server {
            if tokio::time::timeout(Duration::from_secs(2), server.stop().wait()).await.is_err() {
                warn!("the live view's server did not stop within 2 s");
            }
        }
        Ok(())
    }
}

impl Drop for Recorder {
    /// A run that failed before [`Recorder::finish`]: the worker closes `run.mcap.partial`
    /// (valid up to the last tick) before the process exits.
    fn drop(&mut self) {
        if let Some(a) = self.active.take() {
            drop(a.ticks);
            let _ = a.worker.join();
        }
    }
}

/// Why the worker stopped, once it has.
fn recorder_failure(active: &mut Option<Active>) -> String {
    match active.take().map(|a| a.worker.join()) {
        Some(Ok(Err(e))) => format!("{e:#}"),
        Some(Ok(Ok(_))) => "it ended early".into(),
        Some(Err(_)) => "it panicked".into(),
        None => "it is gone".into(),
    }
}

impl Worker {
    fn record(&mut self, ns: u64, rows: &[TrajectoryRow], commands: &[Option<Command>]) -> Result<()> {
        let started = Instant::now();
        self.latest.now_ns.store(ns, Ordering::Relaxed);
        self.last_ns = ns;
        self.tf.log_with_time(&scene::transforms(rows, ns), ns);
        let mut json = Vec::with_capacity(256);
        for (row, command) in rows.iter().zip(commands) {
            if let Some(c) = command {
                self.scene.observe(row.id, c);
            }
            self.poses[row.id as usize].log_with_time(&scene::pose(row, ns), ns);
            json.clear();
            serde_json::to_writer(&mut json, &self.scene.metrics(row, command.as_ref()))?;
            self.metrics[row.id as usize].log_with_meta(&json, PartialMetadata::with_log_time(ns));
        }
        if ns >= self.next_scene_ns {
            if let Some(update) = self.scene.take_update(ns) {
                self.latest.uavs_channel.log_with_time(&update, ns);
                *self.latest.uavs.lock().expect("scene lock") = Some(update);
                self.next_scene_ns = ns + SCENE_PERIOD_NS;
            }
        }
        self.busy += started.elapsed();
        Ok(())
    }

    /// Logs the final scene and closes the file; renames it into place when the run
    /// `completed`. Returns the time spent recording.
    fn close(mut self, completed: bool) -> Result<Duration> {
        // What changed since the last throttled update: the run's final scene.
        if let Some(update) = self.scene.take_update(self.last_ns) {
            self.latest.uavs_channel.log_with_time(&update, self.last_ns);
        }
        if let Some(file) = self.file {
            file.handle.close().with_context(|| format!("closing {}", file.partial.display()))?;
            if completed {
                fs::rename(&file.partial, &file.target)
                    .with_context(|| format!("renaming into {}", file.target.display()))?;
            }
        }
        Ok(self.busy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The MCAP magic a complete file starts and ends with.
    const MAGIC: &[u8] = b"\x89MCAP0\r\n";

    fn record_ticks(dir: &Path, ticks: usize) -> Recorder {
        let scenario =
            Scenario::from_toml_str("[room]\nsize = [4, 4, 2]\n[[uav]]\nstart = [0, 0, 0]\ngoal = [3, 3, 1]\n")
                .expect("scenario");
        let runtime = tokio::runtime::Builder::new_current_thread().build().expect("runtime");
        let mut recorder =
            runtime.block_on(Recorder::start(&scenario, dir, &RecordOptions::default())).expect("recorder starts");
        let mut sim = WorldSim::new(&scenario);
        for _ in 0..ticks {
            let rows = sim.advance();
            recorder.tick(&rows, &sim).expect("tick recorded");
        }
        recorder
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("swarm-record-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).expect("scratch folder");
        dir
    }

    #[test]
    fn finish_renames_a_complete_file_and_a_failed_run_leaves_a_closed_partial_one() {
        let done = scratch("done");
        let recorder = record_ticks(&done, 120);
        let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("runtime");
        runtime.block_on(recorder.finish()).expect("finish");
        let bytes = fs::read(done.join(RECORDING_FILE)).expect("run.mcap");
        assert!(bytes.starts_with(MAGIC) && bytes.ends_with(MAGIC) && bytes.len() > 10_000, "{} bytes", bytes.len());
        assert!(!done.join("run.mcap.partial").exists());

        let failed = scratch("failed");
        drop(record_ticks(&failed, 120));
        let bytes = fs::read(failed.join("run.mcap.partial")).expect("the partial file stays");
        assert!(bytes.starts_with(MAGIC) && bytes.ends_with(MAGIC), "closed, so readable");
        assert!(!failed.join(RECORDING_FILE).exists());
        for dir in [done, failed] {
            let _ = fs::remove_dir_all(dir);
        }
    }

    #[test]
    fn live_addresses_parse_with_a_clear_error() {
        assert_eq!(LiveAddr::parse("127.0.0.1:8765"), Ok(LiveAddr { host: "127.0.0.1".into(), port: 8765 }));
        assert_eq!(LiveAddr::parse("localhost:0"), Ok(LiveAddr { host: "localhost".into(), port: 0 }));
        let v6 = LiveAddr::parse("[::1]:9000").unwrap();
        assert_eq!(v6, LiveAddr { host: "::1".into(), port: 9000 });
        assert_eq!(v6.to_string(), "[::1]:9000");
        assert!(LiveAddr::parse("8765").unwrap_err().contains("host:port"));
        assert!(LiveAddr::parse("localhost:99999").unwrap_err().contains("port number"));
        assert!(LiveAddr::parse(":8765").unwrap_err().contains("no host"));
    }
}
