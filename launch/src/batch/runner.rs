//! Runs a batch's scenarios, `jobs` at a time, each as its own `launch run` process (which
//! picks its own free loopback port and unique run id, so parallel runs do not meet on the
//! bus; with `--engine inproc` it opens no bus at all). A run that fails becomes an error row; nothing a run does stops the batch.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use swarm_common::run_folder::{self, write_atomic, SCENARIO_FILE};
use swarm_common::scenario::Scenario;
use swarm_common::summary::Summary;

use super::generate::{scenario_text, Source};
use super::output::{slim, Keep};
use super::plan::Job;
use super::progress::Progress;
use super::record::{Outcome, RunRecord};
use crate::run::{Engine, RunArgs};

pub struct Runner<'a> {
    pub exe: PathBuf,
    pub out: &'a Path,
    pub source: &'a Source,
    pub keep: Keep,
    pub engine: Engine,
    pub interrupted: &'a AtomicBool,
}

impl Runner<'_> {
    /// Runs every job on `workers` threads; the records come back in job order.
    pub fn run_all(&self, jobs: &[Job], workers: usize, progress: &mut Progress) -> Vec<RunRecord> {
        let next = AtomicUsize::new(0);
        let (tx, rx) = mpsc::channel::<(usize, RunRecord)>();
        let mut records: Vec<Option<RunRecord>> = vec![None; jobs.len()];
        std::thread::scope(|scope| {
            for _ in 0..workers.min(jobs.len()) {
                let tx = tx.clone();
                let next = &next;
                scope.spawn(move || loop {
                    if self.interrupted.load(Ordering::SeqCst) {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(job) = jobs.get(i) else { break };
                    if tx.send((i, self.run_one(*job))).is_err() {
                        break;
                    }
                });
            }
            drop(tx);
            for (i, record) in rx {
                progress.finished(&record);
                records[i] = Some(record);
            }
        });
        records.into_iter().flatten().collect()
    }

    fn run_one(&self, job: Job) -> RunRecord {
        let started = Instant::now();
        match self.try_run(&job) {
            Ok(record) => record,
            Err(e) => RunRecord::failed(&job, Outcome::Error, format!("{e:#}"), started.elapsed().as_secs_f64()),
        }
    }

    fn try_run(&self, job: &Job) -> Result<RunRecord> {
        let dir = self.out.join(job.folder());
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let scenario = dir.join(SCENARIO_FILE);
        let text = scenario_text(self.source, job)?;
        let cell = Scenario::from_toml_str(&text)?.room.cell;
        write_atomic(&scenario, text.as_bytes())?;
        let log_path = dir.join("launch.log");
        // Screening in-process writes no trajectory.csv for a run whose folder will not keep it;
        // a run that fails is run again with it (lockstep gives the same run).
        let screening = self.engine == Engine::Inproc && self.keep != Keep::All;
        let started = Instant::now();
        let status = self.launch_run(&scenario, &dir, &log_path, screening)?;
        let wall = started.elapsed().as_secs_f64();
        let interrupted = self.interrupted.load(Ordering::SeqCst);
        let Some(summary) = written_summary(&dir, status) else {
            let outcome = if interrupted { Outcome::Interrupted } else { Outcome::Error };
            let reason = format!("launch run failed ({status}): {}", error_line(&log_path));
            return Ok(RunRecord::failed(job, outcome, reason, wall));
        };
        let mut record = RunRecord::from_summary(&summary, job, cell, wall);
        if interrupted && !record.succeeded() {
            record.status = Outcome::Interrupted;
        }
        if screening && self.keep == Keep::Failed && !interrupted && !record.succeeded() {
            if let Err(e) = self.replay_with_trajectory(&scenario, &dir, &log_path, &summary) {
                let reason = format!("{e:#}");
                return Ok(RunRecord::failed(job, Outcome::Error, reason, wall));
            }
        }
        if (record.succeeded() && self.keep == Keep::Failed) || self.keep == Keep::None {
            slim(&dir)?;
        }
        Ok(record)
    }

    /// Runs a screened run again, writing its trajectory.csv too, and checks that it is the
    /// same run (summary.json timing fields aside).
    fn replay_with_trajectory(&self, scenario: &Path, dir: &Path, log_path: &Path, first: &Summary) -> Result<()> {
        let status = self.launch_run(scenario, dir, log_path, false)?;
        let Some(replay) = written_summary(dir, status) else {
            bail!("the replay that writes trajectory.csv failed ({status}): {}", error_line(log_path));
        };
        if without_timing(&replay) != without_timing(first) {
            bail!(
                "the replay that writes trajectory.csv differs from the screened run ({} vs {}): the in-process \
                 engine should be deterministic; please report this with the run folder",
                replay.status,
                first.status
            );
        }
        Ok(())
    }

    /// One `launch run` of `scenario` into `dir`, its output in `log_path` (appended to), to
    /// its exit. With `screening`, no trajectory.csv.
    fn launch_run(&self, scenario: &Path, dir: &Path, log_path: &Path, screening: bool) -> Result<ExitStatus> {
        let log = File::options()
            .create(true)
            .append(true)
            .open(log_path)
            .with_context(|| format!("creating {}", log_path.display()))?;
        // In the batch's own process group: a Ctrl-C at the terminal reaches every `launch run`,
        // which then stops its world gracefully (the run ends as aborted, its files written).
        let inproc = self.engine == Engine::Inproc;
        let run = RunArgs {
            out: dir.to_owned(),
            engine: self.engine,
            quiet: true,
            // Screening in-process writes no recording: replaying the run makes the same one.
            // Several runs go at once, one core each.
            no_record: inproc,
            threads: inproc.then_some(1),
            no_trajectory: screening,
            ..RunArgs::new(scenario.to_owned())
        };
        // Started from this worker thread, which waits for it: a batch killed outright takes
        // its runs with it.
        let mut child = crate::children::stop_with_parent(&mut Command::new(&self.exe))
            .arg("run")
            .args(run.to_args())
            .stdin(Stdio::null())
            .stdout(Stdio::from(log.try_clone()?))
            .stderr(Stdio::from(log))
            .spawn()
            .with_context(|| format!("starting {} run", self.exe.display()))?;
        let mut signalled = false;
        loop {
            if let Some(status) = child.try_wait()? {
                return Ok(status);
            }
            if self.interrupted.load(Ordering::SeqCst) && !signalled {
                // An interrupt that did not come from the terminal (SIGTERM to the batch alone).
                // SAFETY: kill(2) with a pid we own and a valid signal number has no memory effects.
                unsafe {
                    libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
                }
                signalled = true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// The summary a `launch run` that ended with `status` left in `dir`: only one that exited 0 or 1
/// (the run's status) wrote a complete one.
fn written_summary(dir: &Path, status: ExitStatus) -> Option<Summary> {
    run_folder::read_summary(dir).ok().filter(|_| matches!(status.code(), Some(0 | 1)))
}

/// A summary with the fields that measure the machine rather than the run cleared.
fn without_timing(s: &Summary) -> Summary {
    Summary {
        wall_time_s: 0.0,
        startup_s: 0.0,
        tick_rtt_us: Default::default(),
        achieved_speed: 0.0,
        clock_wait_s: 0.0,
        run_id: String::new(),
        ..s.clone()
    }
}

/// The line of `launch run`'s output that says what went wrong: its `error:` line, else its
/// last non-empty line.
fn error_line(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .find(|l| l.starts_with("error:"))
        .or_else(|| text.lines().rev().find(|l| !l.trim().is_empty()))
        .map_or_else(|| format!("no output in {}", path.display()), str::to_owned)
}
