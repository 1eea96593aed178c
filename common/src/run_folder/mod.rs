//! The run folder (docs/files.md §2): the names of the files a run leaves in its output folder,
//! their formats, and the one place that writes them and reads them back.
//!
//! - `trajectory.csv` (§4): [`TrajectoryWriter`] streams it while the run goes, through
//!   `trajectory.csv.partial` and a rename at the end; [`TrajectoryReader`] reads it back row by
//!   row into [`TrajectoryRow`]s, checking the header and every row.
//! - `events.csv` (§5): [`write_events`], [`read_events`].
//! - `summary.json` (§3): [`write_summary`], [`read_summary`].
//! - `scenario.toml`: [`write_scenario`].
//!
//! Every file written whole goes through [`write_atomic`]: a temporary name and a rename, so a
//! reader never sees a half-written file and an earlier run's files stay intact until the new
//! ones are complete.

use std::fs::{self, File};
use std::io::{self, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc;

use nalgebra::{Matrix3, Vector3};

use crate::intent::UavId;
use crate::state::{RigidBodyState, Wrench};
use crate::summary::{EventKind, EventRecord, Summary};

mod decimal;

/// The scenario copy: the scenario file as read, byte for byte.
pub const SCENARIO_FILE: &str = "scenario.toml";
/// Every UAV's state tick by tick (docs/files.md §4).
pub const TRAJECTORY_FILE: &str = "trajectory.csv";
/// `trajectory.csv` while the run goes; renamed to [`TRAJECTORY_FILE`] when complete.
pub const TRAJECTORY_PARTIAL_FILE: &str = "trajectory.csv.partial";
/// What each agent was told of its own state, tick by tick, when `[estimate] record` asks for it
/// (docs/files.md §4): the columns of `trajectory.csv` with the estimate in place of the truth.
pub const ESTIMATES_FILE: &str = "estimates.csv";
/// `estimates.csv` while the run goes.
pub const ESTIMATES_PARTIAL_FILE: &str = "estimates.csv.partial";
/// What happened to each UAV, in order (docs/files.md §5).
pub const EVENTS_FILE: &str = "events.csv";
/// How the run ended (docs/files.md §3).
pub const SUMMARY_FILE: &str = "summary.json";
/// The Foxglove recording.
pub const RECORDING_FILE: &str = "run.mcap";
/// What a file's name ends with while it is being written.
pub const PARTIAL_SUFFIX: &str = ".partial";

/// The header of `trajectory.csv`; its columns are part of the file format (docs/files.md §4).
pub const TRAJECTORY_HEADER: &str =
    "t,id,x,y,z,vx,vy,vz,r11,r12,r13,r21,r22,r23,r31,r32,r33,wx,wy,wz,f,m1,m2,m3,xd,yd,zd";
/// The number of columns of `trajectory.csv`.
pub const TRAJECTORY_COLUMNS: usize = 27;
/// The header of `events.csv`.
pub const EVENTS_HEADER: &str = "t,id,event,detail";

/// What went wrong writing or reading a run folder's file. Every message names the file, and
/// a row's the line.
#[derive(Debug, thiserror::Error)]
pub enum RunFolderError {
    /// The file system refused (`context` says what was being done to which file).
    #[error("{context}")]
    Io {
        context: String,
        #[source]
        source: io::Error,
    },
    /// A file that is not what this module writes, as a whole.
    #[error("{}: {problem}", .path.display())]
    File { path: PathBuf, problem: String },
    /// A line of a file that is not what this module writes.
    #[error("{} line {line}: {problem}", .path.display())]
    Line { path: PathBuf, line: u64, problem: String },
    /// `summary.json` does not (de)serialise.
    #[error("{context}")]
    Json {
        context: String,
        #[source]
        source: serde_json::Error,
    },
    /// The trajectory writer's thread is gone.
    #[error("writing {}: {problem}", .path.display())]
    Writer { path: PathBuf, problem: &'static str },
}

pub type Result<T, E = RunFolderError> = std::result::Result<T, E>;

fn io_error(context: impl FnOnce() -> String) -> impl FnOnce(io::Error) -> RunFolderError {
    move |source| RunFolderError::Io { context: context(), source }
}

/// `<path>.partial`.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut partial = path.as_os_str().to_owned();
    partial.push(PARTIAL_SUFFIX);
    PathBuf::from(partial)
}

/// One row of `trajectory.csv`: a UAV's state at a tick, what its rotors produced over the
/// following interval, and its set-point. The last row of each UAV is its state when the run
/// ended, with the wrench and set-point of the interval before, as held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryRow {
    pub time: f64,
    pub id: UavId,
    pub state: RigidBodyState,
    pub applied: Wrench,
    pub setpoint: Vector3<f64>,
}

/// Streams `trajectory.csv`. The rows are formatted and written on a thread of their own, so
/// the tick loop only hands them over (formatting floats is most of the writing's work), a few
/// ticks at a time.
pub struct TrajectoryWriter {
    rows: Option<mpsc::SyncSender<Vec<Vec<TrajectoryRow>>>>,
    /// Ticks handed over but not yet sent to the thread, and how many rows they hold.
    pending: (Vec<Vec<TrajectoryRow>>, usize),
    thread: Option<std::thread::JoinHandle<Result<()>>>,
    partial: PathBuf,
    target: PathBuf,
}

/// How many sends may wait for the writer thread before the tick loop waits for it.
const QUEUED_SENDS: usize = 64;
/// Rows gathered before they are sent to the writer thread: a few ticks of a small swarm
/// (whole ticks always), so the thread is not woken for every tick.
const ROWS_PER_SEND: usize = 256;

impl TrajectoryWriter {
    /// Creates `<dir>/trajectory.csv.partial`; [`TrajectoryWriter::finish`] renames it.
    pub fn create(dir: &Path) -> Result<Self> {
        Self::create_as(dir, TRAJECTORY_FILE, TRAJECTORY_PARTIAL_FILE)
    }

    /// Creates `<dir>/estimates.csv.partial`: rows of [`TrajectoryRow`] whose state is an
    /// agent's estimate, in the same columns.
    pub fn create_estimates(dir: &Path) -> Result<Self> {
        Self::create_as(dir, ESTIMATES_FILE, ESTIMATES_PARTIAL_FILE)
    }

    fn create_as(dir: &Path, name: &'static str, partial_file: &str) -> Result<Self> {
        let target = dir.join(name);
        let partial = dir.join(partial_file);
        let file = File::create(&partial).map_err(io_error(|| format!("creating {}", partial.display())))?;
        // A small buffer reaches the disk often: if the world dies, `launch` keeps every complete
        // tick that made it there.
        let mut out = BufWriter::with_capacity(64 << 10, file);
        writeln!(out, "{TRAJECTORY_HEADER}").map_err(io_error(|| format!("writing {}", partial.display())))?;
        let (rows, queue) = mpsc::sync_channel::<Vec<Vec<TrajectoryRow>>>(QUEUED_SENDS);
        let path = partial.clone();
        let thread = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || -> Result<()> {
                let mut format = RowFormat::default();
                for ticks in queue {
                    for rows in &ticks {
                        format.rows(rows);
                        out.write_all(&format.text).map_err(io_error(|| format!("writing {}", path.display())))?;
                    }
                }
                out.flush().map_err(io_error(|| format!("writing {}", path.display())))
            })
            .map_err(io_error(|| format!("starting the writer thread of {}", partial.display())))?;
        Ok(Self { rows: Some(rows), pending: (Vec::new(), 0), thread: Some(thread), partial, target })
    }

    /// Appends one tick's rows; numbers use Rust's shortest round-trip form, so the file can be
    /// checked against the model independently.
    pub fn write(&mut self, rows: Vec<TrajectoryRow>) -> Result<()> {
        self.pending.1 += rows.len();
        self.pending.0.push(rows);
        if self.pending.1 >= ROWS_PER_SEND {
            self.send()?;
        }
        Ok(())
    }

    fn send(&mut self) -> Result<()> {
        let (ticks, _) = std::mem::take(&mut self.pending);
        if ticks.is_empty() {
            return Ok(());
        }
        let sent = self.rows.as_ref().is_some_and(|tx| tx.send(ticks).is_ok());
        if !sent {
            // The writer stopped on an error: report it.
            self.join()?;
            return Err(RunFolderError::Writer { path: self.partial.clone(), problem: "the writer stopped" });
        }
        Ok(())
    }

    fn join(&mut self) -> Result<()> {
        self.rows = None;
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(result)) => result,
            Some(Err(_)) => {
                Err(RunFolderError::Writer { path: self.partial.clone(), problem: "the writer thread panicked" })
            }
            None => Ok(()),
        }
    }

    /// Waits for every row to be written and renames the file into place.
    pub fn finish(mut self) -> Result<()> {
        self.send()?;
        self.join()?;
        fs::rename(&self.partial, &self.target).map_err(io_error(|| format!("renaming into {}", self.target.display())))
    }
}

impl Drop for TrajectoryWriter {
    /// A run that stops on an error still leaves every row it handed over in the partial file.
    fn drop(&mut self) {
        let _ = self.send();
        let _ = self.join();
    }
}

/// The distance flown, as the polyline through the positions of `trajectory.csv`'s rows: fed
/// the rows in the file's order (while they are written, or read back), it gives each UAV's
/// length and the total, added segment by segment in that order (`summary.json` `flown_m`,
/// `batch.csv` `sum_path_length_m`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FlownPath {
    last: Vec<Option<Vector3<f64>>>,
    per_uav: Vec<f64>,
    total: f64,
}

impl FlownPath {
    pub fn add(&mut self, rows: &[TrajectoryRow]) {
        for row in rows {
            let (id, x) = (row.id as usize, row.state.x);
            if self.last.len() <= id {
                self.last.resize(id + 1, None);
                self.per_uav.resize(id + 1, 0.0);
            }
            if let Some(p) = self.last[id] {
                let segment = ((x[0] - p[0]).powi(2) + (x[1] - p[1]).powi(2) + (x[2] - p[2]).powi(2)).sqrt();
                self.total += segment;
                self.per_uav[id] += segment;
            }
            self.last[id] = Some(x);
        }
    }

    /// UAV `id`'s length [m] (0 before its second row).
    pub fn of(&self, id: UavId) -> f64 {
        self.per_uav.get(id as usize).copied().unwrap_or(0.0)
    }

    /// Every UAV's, added segment by segment in the rows' order [m].
    pub fn total(&self) -> f64 {
        self.total
    }
}

/// Formats rows as lines of `trajectory.csv`, reusing its buffers.
#[derive(Default)]
struct RowFormat {
    text: Vec<u8>,
    digits: ryu::Buffer,
    /// The last time formatted: every UAV's row of a tick has the same.
    time: Option<(u64, Vec<u8>)>,
    /// Each UAV's last set-point, formatted (`,xd,yd,zd`): it changes when the UAV moves on.
    setpoints: Vec<Option<([u64; 3], Vec<u8>)>>,
}

impl RowFormat {
    /// Replaces `text` with `rows`' lines.
    fn rows(&mut self, rows: &[TrajectoryRow]) {
        self.text.clear();
        for row in rows {
            self.row(row);
        }
    }

    fn row(&mut self, row: &TrajectoryRow) {
        let (s, r, m) = (&row.state, &row.state.r, &row.applied.moment);
        let digits = &mut self.digits;
        remembered(&mut self.time, row.time.to_bits(), &mut self.text, |t| decimal::push_f64(t, row.time, digits));
        self.text.push(b',');
        self.text.extend_from_slice(itoa::Buffer::new().format(row.id).as_bytes());
        let numbers = [
            s.x.x,
            s.x.y,
            s.x.z,
            s.v.x,
            s.v.y,
            s.v.z,
            r[(0, 0)],
            r[(0, 1)],
            r[(0, 2)],
            r[(1, 0)],
            r[(1, 1)],
            r[(1, 2)],
            r[(2, 0)],
            r[(2, 1)],
            r[(2, 2)],
            s.omega.x,
            s.omega.y,
            s.omega.z,
            row.applied.thrust,
            m.x,
            m.y,
            m.z,
        ];
        for v in numbers {
            self.text.push(b',');
            decimal::push_f64(&mut self.text, v, &mut self.digits);
        }
        let id = row.id as usize;
        if self.setpoints.len() <= id {
            self.setpoints.resize(id + 1, None);
        }
        let bits: [u64; 3] = row.setpoint.map(f64::to_bits).into();
        let digits = &mut self.digits;
        remembered(&mut self.setpoints[id], bits, &mut self.text, |t| {
            for v in row.setpoint.iter() {
                t.push(b',');
                decimal::push_f64(t, *v, digits);
            }
        });
        self.text.push(b'\n');
    }
}

/// Appends to `out` the text made for `key`: the one `memo` keeps if it was made for the same
/// key, else `make`'s, which `memo` then keeps.
fn remembered<K: PartialEq>(
    memo: &mut Option<(K, Vec<u8>)>,
    key: K,
    out: &mut Vec<u8>,
    make: impl FnOnce(&mut Vec<u8>),
) {
    match memo {
        Some((held, text)) if *held == key => out.extend_from_slice(text),
        _ => {
            let mut text = Vec::new();
            make(&mut text);
            out.extend_from_slice(&text);
            *memo = Some((key, text));
        }
    }
}

/// Reads `trajectory.csv` back, one [`TrajectoryRow`] at a time (the file of a long run is tens
/// of MB): the header must be [`TRAJECTORY_HEADER`] and every row [`TRAJECTORY_COLUMNS`]
/// numbers wide. A bad row is an error naming the file and the line; the rows after it can still
/// be read. Empty lines are skipped.
pub struct TrajectoryReader<R: Read = File> {
    path: PathBuf,
    csv: csv::Reader<R>,
    record: csv::ByteRecord,
    done: bool,
}

impl TrajectoryReader<File> {
    /// Opens a `trajectory.csv` (or its partial file) and checks its header.
    pub fn open(path: &Path) -> Result<Self> {
        let file = File::open(path).map_err(io_error(|| format!("opening {}", path.display())))?;
        Self::from_reader(path, file)
    }
}

impl<R: Read> TrajectoryReader<R> {
    /// Reads a trajectory from `reader`; `path` is the file it names in its errors.
    pub fn from_reader(path: &Path, reader: R) -> Result<Self> {
        let mut csv = csv_reader(reader);
        let mut record = csv::ByteRecord::new();
        let path = path.to_path_buf();
        if !csv.read_byte_record(&mut record).map_err(|e| csv_error(&path, e))? {
            return Err(RunFolderError::File { path, problem: "empty file, no header".into() });
        }
        check_header(&path, &record, TRAJECTORY_HEADER)?;
        Ok(Self { path, csv, record, done: false })
    }

    fn parse(&self) -> Result<TrajectoryRow> {
        let record = &self.record;
        let line = record.position().map_or(0, |p| p.line());
        let bad = |problem: String| RunFolderError::Line { path: self.path.clone(), line, problem };
        if record.len() != TRAJECTORY_COLUMNS {
            return Err(bad(format!("{} fields, the header has {TRAJECTORY_COLUMNS}", record.len())));
        }
        let columns = || TRAJECTORY_HEADER.split(',');
        let text = |i: usize| {
            std::str::from_utf8(&record[i])
                .map_err(|_| bad(format!("column `{}` is not UTF-8", columns().nth(i).unwrap_or("?"))))
        };
        let id_text = text(1)?;
        let id: UavId = id_text.parse().map_err(|_| bad(format!("column `id`: `{id_text}` is not a UAV id")))?;
        let mut v = [0.0; TRAJECTORY_COLUMNS];
        for (i, name) in columns().enumerate().filter(|&(i, _)| i != 1) {
            let field = text(i)?;
            v[i] = field.parse().map_err(|_| bad(format!("column `{name}`: `{field}` is not a number")))?;
        }
        Ok(TrajectoryRow {
            time: v[0],
            id,
            state: RigidBodyState {
                x: Vector3::new(v[2], v[3], v[4]),
                v: Vector3::new(v[5], v[6], v[7]),
                // r11 … r33 are R by rows, the order `Matrix3::new` takes.
                r: Matrix3::new(v[8], v[9], v[10], v[11], v[12], v[13], v[14], v[15], v[16]),
                omega: Vector3::new(v[17], v[18], v[19]),
            },
            applied: Wrench { thrust: v[20], moment: Vector3::new(v[21], v[22], v[23]) },
            setpoint: Vector3::new(v[24], v[25], v[26]),
        })
    }
}

impl<R: Read> Iterator for TrajectoryReader<R> {
    type Item = Result<TrajectoryRow>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.csv.read_byte_record(&mut self.record) {
            Ok(true) => Some(self.parse()),
            Ok(false) => {
                self.done = true;
                None
            }
            Err(e) => {
                // The file cannot be read further.
                self.done = true;
                Some(Err(csv_error(&self.path, e)))
            }
        }
    }
}

/// Reads a whole `trajectory.csv` ([`TrajectoryReader`]), failing on the first bad row.
pub fn read_trajectory(path: &Path) -> Result<Vec<TrajectoryRow>> {
    TrajectoryReader::open(path)?.collect()
}

fn csv_reader<R: Read>(reader: R) -> csv::Reader<R> {
    // Widths are checked here, with messages naming the line.
    csv::ReaderBuilder::new().has_headers(false).flexible(true).buffer_capacity(64 << 10).from_reader(reader)
}

fn csv_error(path: &Path, e: csv::Error) -> RunFolderError {
    let line = e.position().map_or(0, |p| p.line());
    let problem = e.to_string();
    match e.into_kind() {
        csv::ErrorKind::Io(source) => RunFolderError::Io { context: format!("reading {}", path.display()), source },
        _ => RunFolderError::Line { path: path.to_path_buf(), line, problem },
    }
}

fn check_header(path: &Path, record: &csv::ByteRecord, expected: &str) -> Result<()> {
    if record.iter().eq(expected.split(',').map(str::as_bytes)) {
        return Ok(());
    }
    let found: Vec<String> = record.iter().map(|f| String::from_utf8_lossy(f).into_owned()).collect();
    Err(RunFolderError::Line {
        path: path.to_path_buf(),
        line: record.position().map_or(1, |p| p.line()),
        problem: format!("the header is `{}`, expected `{expected}`", found.join(",")),
    })
}

/// One row of `events.csv`, as read back.
#[derive(Debug, Clone, PartialEq)]
pub struct EventRow {
    /// Simulated time of the tick at which the world noted the event [s].
    pub time: f64,
    pub id: UavId,
    /// What happened (`wait`, `arrived`, `lost`, …: docs/files.md §5).
    pub event: EventKind,
    pub detail: String,
}

/// The text of `events.csv`: `t,id,event,detail`, one row per event in order (detail is quoted
/// when it holds a comma, a quote or a line break, which becomes a space).
pub fn events_csv(events: &[EventRecord]) -> String {
    let mut text = String::from(EVENTS_HEADER);
    text.push('\n');
    for e in events {
        let detail = if e.detail.contains([',', '"', '\n']) {
            format!("\"{}\"", e.detail.replace('"', "\"\"").replace('\n', " "))
        } else {
            e.detail.clone()
        };
        text.push_str(&format!("{},{},{},{}\n", e.time_s, e.uav, e.event, detail));
    }
    text
}

/// Writes `<dir>/events.csv` atomically ([`events_csv`]).
pub fn write_events(dir: &Path, events: &[EventRecord]) -> Result<()> {
    write_atomic(&dir.join(EVENTS_FILE), events_csv(events).as_bytes())
}

/// Reads an `events.csv`: the header must be [`EVENTS_HEADER`]. A detail with commas that is not
/// quoted (files from before details were quoted) is joined back.
pub fn read_events(path: &Path) -> Result<Vec<EventRow>> {
    let file = File::open(path).map_err(io_error(|| format!("opening {}", path.display())))?;
    read_events_from(path, file)
}

/// [`read_events`] from `reader`; `path` is the file it names in its errors.
pub fn read_events_from(path: &Path, reader: impl Read) -> Result<Vec<EventRow>> {
    let mut csv = csv_reader(reader);
    let mut record = csv::StringRecord::new();
    let csv_err = |e: csv::Error| csv_error(path, e);
    if !csv.read_record(&mut record).map_err(csv_err)? {
        return Err(RunFolderError::File { path: path.to_path_buf(), problem: "empty file, no header".into() });
    }
    check_header(path, record.as_byte_record(), EVENTS_HEADER)?;
    let mut events = Vec::new();
    while csv.read_record(&mut record).map_err(csv_err)? {
        let line = record.position().map_or(0, |p| p.line());
        let bad = |problem: String| RunFolderError::Line { path: path.to_path_buf(), line, problem };
        if record.len() < 4 {
            return Err(bad(format!("{} fields, expected 4", record.len())));
        }
        let time = record[0].parse().map_err(|_| bad(format!("column `t`: `{}` is not a time", &record[0])))?;
        let id = record[1].parse().map_err(|_| bad(format!("column `id`: `{}` is not a UAV id", &record[1])))?;
        let event = record[2].parse().map_err(|e| bad(format!("column `event`: {e}")))?;
        let detail = record.iter().skip(3).collect::<Vec<_>>().join(",");
        events.push(EventRow { time, id, event, detail });
    }
    Ok(events)
}

/// Writes `<dir>/summary.json` atomically: pretty JSON and a final newline.
pub fn write_summary(dir: &Path, summary: &Summary) -> Result<()> {
    let path = dir.join(SUMMARY_FILE);
    let text = serde_json::to_string_pretty(summary)
        .map_err(|source| RunFolderError::Json { context: format!("serialising {}", path.display()), source })?;
    write_atomic(&path, (text + "\n").as_bytes())
}

/// Reads `<dir>/summary.json`.
pub fn read_summary(dir: &Path) -> Result<Summary> {
    let path = dir.join(SUMMARY_FILE);
    let text = fs::read_to_string(&path).map_err(io_error(|| format!("reading {}", path.display())))?;
    serde_json::from_str(&text).map_err(|source| RunFolderError::Json {
        context: format!("{} is not a summary.json of this version", path.display()),
        source,
    })
}

/// Copies the scenario's text to `<dir>/scenario.toml`, so the folder holds what is needed to
/// replay the run (`launch run <dir>/scenario.toml`) and to draw it (`launch plot <dir>`).
pub fn write_scenario(dir: &Path, text: &str) -> Result<()> {
    write_atomic(&dir.join(SCENARIO_FILE), text.as_bytes())
}

/// Writes `target` through `<target>.partial` and a rename, so a reader never sees half a file
/// and an earlier version stays whole until the new one is complete.
pub fn write_atomic(target: &Path, bytes: &[u8]) -> Result<()> {
    let partial = partial_path(target);
    fs::write(&partial, bytes).map_err(io_error(|| format!("writing {}", partial.display())))?;
    fs::rename(&partial, target).map_err(io_error(|| format!("renaming into {}", target.display())))
}

/// Makes sure `dir` exists and is writable before a run starts, so a bad `--out` fails
/// before any process is spawned.
pub fn prepare_dir(dir: &Path) -> Result<()> {
    fs::create_dir_all(dir).map_err(io_error(|| format!("creating output folder {}", dir.display())))?;
    let probe = dir.join(".write-test");
    fs::write(&probe, b"").map_err(io_error(|| format!("output folder {} is not writable", dir.display())))?;
    fs::remove_file(&probe).ok();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(time: f64, id: UavId, k: f64) -> TrajectoryRow {
        TrajectoryRow {
            time,
            id,
            state: RigidBodyState {
                x: Vector3::new(1e-300, -0.0, 0.1 + 0.2),
                v: Vector3::new(k, -k / 3.0, f64::MIN_POSITIVE),
                r: Matrix3::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0 + k),
                omega: Vector3::new(f64::MAX, -f64::MAX, 5e-324),
            },
            applied: Wrench { thrust: 1.0 / 3.0, moment: Vector3::new(-1e-300, 123456789.123, -0.0) },
            setpoint: Vector3::new(2.5, 0.5 + k, 1e22),
        }
    }

    fn bits(r: &TrajectoryRow) -> Vec<u64> {
        let s = &r.state;
        [r.time]
            .iter()
            .chain(s.x.iter())
            .chain(s.v.iter())
            .chain(s.r.iter())
            .chain(s.omega.iter())
            .chain([r.applied.thrust].iter())
            .chain(r.applied.moment.iter())
            .chain(r.setpoint.iter())
            .map(|v| v.to_bits())
            .chain([r.id as u64])
            .collect()
    }

    #[test]
    fn trajectory_rows_read_back_bit_for_bit() {
        let dir = tempfile::tempdir().unwrap();
        let rows: Vec<TrajectoryRow> = (0..4).map(|i| row(i as f64 * 0.01, i % 2, i as f64 + 0.1)).collect();
        let mut writer = TrajectoryWriter::create(dir.path()).unwrap();
        writer.write(rows[..2].to_vec()).unwrap();
        writer.write(rows[2..].to_vec()).unwrap();
        writer.finish().unwrap();
        assert!(!dir.path().join(TRAJECTORY_PARTIAL_FILE).exists());

        let text = fs::read_to_string(dir.path().join(TRAJECTORY_FILE)).unwrap();
        assert!(text.starts_with(&format!("{TRAJECTORY_HEADER}\n")));
        assert!(!text.contains('e'), "plain decimal notation: {text}");
        let back = read_trajectory(&dir.path().join(TRAJECTORY_FILE)).unwrap();
        assert_eq!(back.len(), rows.len());
        for (a, b) in rows.iter().zip(&back) {
            assert_eq!(bits(a), bits(b));
        }
        assert!(back[0].state.x.y.is_sign_negative(), "-0 stays -0");
    }

    #[test]
    fn a_row_is_its_numbers_as_display_prints_them() {
        let mut rows: Vec<TrajectoryRow> = (0..6).map(|i| row(0.01 * (i / 3) as f64, i % 3, i as f64 * 0.7)).collect();
        // UAV 0 holds its set-point, UAV 1 moves on: the formatter's memory of each is checked.
        rows[3].setpoint = rows[0].setpoint;
        rows[4].setpoint = rows[1].setpoint + Vector3::new(0.0, 1.0, 0.0);
        let mut format = RowFormat::default();
        format.rows(&rows);
        // R by rows, as the header names r11 … r33.
        let by_rows = |r: &TrajectoryRow| {
            let s = &r.state;
            let m = &r.applied.moment;
            let mut v = vec![r.time.to_string(), r.id.to_string()];
            v.extend(s.x.iter().chain(s.v.iter()).map(f64::to_string));
            v.extend((0..3).flat_map(|i| (0..3).map(move |j| (i, j))).map(|(i, j)| s.r[(i, j)].to_string()));
            v.extend(
                s.omega
                    .iter()
                    .chain([r.applied.thrust].iter())
                    .chain(m.iter())
                    .chain(r.setpoint.iter())
                    .map(f64::to_string),
            );
            v.join(",") + "\n"
        };
        let expected: String = rows.iter().map(by_rows).collect();
        assert_eq!(String::from_utf8(format.text).unwrap(), expected);
    }

    #[test]
    fn the_flown_path_follows_each_uav_separately_in_row_order() {
        let at = |time: f64, id: UavId, x: [f64; 3]| TrajectoryRow {
            time,
            id,
            state: RigidBodyState::at_rest(Vector3::from(x)),
            applied: Wrench { thrust: 0.0, moment: Vector3::zeros() },
            setpoint: Vector3::zeros(),
        };
        let mut flown = FlownPath::default();
        flown.add(&[at(0.0, 0, [0.0, 0.0, 0.0]), at(0.0, 1, [5.0, 5.0, 5.0])]);
        flown.add(&[at(0.01, 0, [3.0, 4.0, 0.0]), at(0.01, 1, [5.0, 5.0, 6.0])]);
        flown.add(&[at(0.02, 0, [3.0, 4.0, 1.0])]);
        assert_eq!((flown.of(0), flown.of(1), flown.of(7)), (6.0, 1.0, 0.0));
        assert_eq!(flown.total(), 5.0 + 1.0 + 1.0);
    }

    #[test]
    fn a_foreign_header_is_refused_naming_the_file() {
        let text = TRAJECTORY_HEADER.replace(",f,", ",thrust,") + "\n";
        let err = TrajectoryReader::from_reader(Path::new("run/trajectory.csv"), text.as_bytes()).err().unwrap();
        let message = err.to_string();
        assert!(message.starts_with("run/trajectory.csv line 1: the header is `t,id,"), "{message}");
        let err = TrajectoryReader::from_reader(Path::new("run/trajectory.csv"), &b""[..]).err().unwrap();
        assert_eq!(err.to_string(), "run/trajectory.csv: empty file, no header");
    }

    #[test]
    fn a_short_or_bad_row_is_refused_naming_the_line() {
        let full = "0,0,1,2,3,4,5,6,1,0,0,0,1,0,0,0,1,0,0,0,9.81,0,0,0,1,2,3";
        let text = format!("{TRAJECTORY_HEADER}\n{full}\n{full}\n0.2,0,oops\n{}\n", full.replace("9.81", "x"));
        let path = Path::new("out/trajectory.csv");
        let rows: Vec<_> = TrajectoryReader::from_reader(path, text.as_bytes()).unwrap().collect();
        assert_eq!(rows.len(), 4);
        assert!(rows[0].is_ok() && rows[1].is_ok());
        assert_eq!(rows[0].as_ref().unwrap().state.r, Matrix3::identity());
        let short = rows[2].as_ref().unwrap_err().to_string();
        assert_eq!(short, "out/trajectory.csv line 4: 3 fields, the header has 27");
        let nan = rows[3].as_ref().unwrap_err().to_string();
        assert_eq!(nan, "out/trajectory.csv line 5: column `f`: `x` is not a number");
        let fractional_id = format!("{TRAJECTORY_HEADER}\n{}\n", full.replacen(",0,", ",0.5,", 1));
        let err = TrajectoryReader::from_reader(path, fractional_id.as_bytes()).unwrap().next().unwrap().unwrap_err();
        assert!(err.to_string().contains("line 2: column `id`: `0.5` is not a UAV id"), "{err}");
    }

    fn event(time_s: f64, uav: u32, event: &str, detail: &str) -> EventRecord {
        // Through JSON, the form summary.json's `faults` keep.
        serde_json::from_value(serde_json::json!({ "time_s": time_s, "uav": uav, "event": event, "detail": detail }))
            .unwrap()
    }

    #[test]
    fn events_read_back_with_commas_and_quotes_in_details() {
        let dir = tempfile::tempdir().unwrap();
        let events = [
            event(0.5, 2, "temporary_goal", "[3,4,5]"),
            event(1.25, 0, "failsafe", "agent \"lost\", holding at [1,2,3]"),
            event(2.0, 1, "arrived", ""),
            event(3.0, 3, "stuck", "NoPath"),
            event(4.0, 4, "released", "two\nlines"),
        ];
        write_events(dir.path(), &events).unwrap();
        let text = fs::read_to_string(dir.path().join(EVENTS_FILE)).unwrap();
        assert_eq!(
            text,
            "t,id,event,detail\n0.5,2,temporary_goal,\"[3,4,5]\"\n\
             1.25,0,failsafe,\"agent \"\"lost\"\", holding at [1,2,3]\"\n2,1,arrived,\n3,3,stuck,NoPath\n\
             4,4,released,\"two lines\"\n"
        );
        let back = read_events(&dir.path().join(EVENTS_FILE)).unwrap();
        assert_eq!(back.len(), events.len());
        for (e, b) in events.iter().zip(&back) {
            assert_eq!((b.time, b.id, b.event), (e.time_s, e.uav, e.event));
        }
        let details: Vec<&str> = back.iter().map(|b| b.detail.as_str()).collect();
        assert_eq!(details, ["[3,4,5]", "agent \"lost\", holding at [1,2,3]", "", "NoPath", "two lines"]);
        assert!(!dir.path().join("events.csv.partial").exists());
    }

    #[test]
    fn events_from_before_quoting_and_bad_events_files() {
        let path = Path::new("events.csv");
        let old = "t,id,event,detail\n2,0,temporary_goal,[1,2,3]\n";
        assert_eq!(read_events_from(path, old.as_bytes()).unwrap()[0].detail, "[1,2,3]");
        let err = read_events_from(path, "a,b\n".as_bytes()).unwrap_err();
        assert_eq!(err.to_string(), "events.csv line 1: the header is `a,b`, expected `t,id,event,detail`");
        let err = read_events_from(path, "t,id,event,detail\n1,2\n".as_bytes()).unwrap_err();
        assert_eq!(err.to_string(), "events.csv line 2: 2 fields, expected 4");
        let err = read_events_from(path, "t,id,event,detail\n1,2,landing,x\n".as_bytes()).unwrap_err();
        assert!(err.to_string().starts_with("events.csv line 2: column `event`: `landing` is none of wait,"), "{err}");
    }

    #[test]
    fn atomic_writes_leave_no_partial_file() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join(SCENARIO_FILE);
        fs::write(&target, "old").unwrap();
        write_atomic(&target, b"new").unwrap();
        assert_eq!(fs::read_to_string(&target).unwrap(), "new");
        assert!(!partial_path(&target).exists());
        write_scenario(dir.path(), "name = \"x\"\n").unwrap();
        assert_eq!(fs::read_to_string(&target).unwrap(), "name = \"x\"\n");
        let names: Vec<_> = fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, [SCENARIO_FILE]);
        // A folder that cannot take the file keeps nothing half-written either.
        let err = write_atomic(&dir.path().join("missing").join(SUMMARY_FILE), b"{}").unwrap_err();
        assert!(err.to_string().starts_with("writing "), "{err}");
    }
}
