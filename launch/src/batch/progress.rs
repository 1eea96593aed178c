//! Progress of a batch on stderr: a bar with an ETA on an interactive terminal, a plain line
//! every few seconds otherwise, and one line for every run that does not succeed. In a batch
//! of several variants, each line names the run's variant and the progress counts say how many
//! runs of each variant succeeded so far.
//!
//! The ETA weighs each run by its UAV count: a run of 20 UAVs has 4 times the processes of a run
//! of 5 and usually more ticks, so counting runs alone would promise the end far too early in a
//! batch of several counts.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

use super::plan::{Job, Variant};
use super::record::RunRecord;

/// Seconds between two plain progress lines.
const PLAIN_EVERY: Duration = Duration::from_secs(10);

pub struct Progress {
    bar: Option<ProgressBar>,
    plain: bool,
    total: usize,
    done: usize,
    /// Sum of the UAV counts of all runs, and of the finished ones.
    total_weight: u64,
    done_weight: u64,
    succeeded: usize,
    /// With several variants: each one's finished and successful runs, in the batch's order.
    per_variant: Vec<(Variant, usize, usize)>,
    started: Instant,
    last_line: Instant,
}

impl Progress {
    pub fn new(enabled: bool, jobs: &[Job]) -> Self {
        let interactive = enabled && std::io::stderr().is_terminal();
        let total_weight: u64 = jobs.iter().map(|j| j.uavs as u64).sum();
        let bar = interactive.then(|| {
            let bar = ProgressBar::new(total_weight);
            bar.set_style(
                ProgressStyle::with_template("{bar:30} {msg} [{elapsed_precise}, ETA {eta}]")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar.set_message(format!("0/{} runs", jobs.len()));
            bar.enable_steady_tick(Duration::from_millis(500));
            bar
        });
        let now = Instant::now();
        let mut per_variant: Vec<(Variant, usize, usize)> = Vec::new();
        for job in jobs.iter().filter(|j| j.tagged) {
            if !per_variant.iter().any(|(v, _, _)| *v == job.variant) {
                per_variant.push((job.variant, 0, 0));
            }
        }
        Self {
            bar,
            plain: enabled && !interactive,
            total: jobs.len(),
            done: 0,
            total_weight,
            done_weight: 0,
            succeeded: 0,
            per_variant,
            started: now,
            last_line: now,
        }
    }

    pub fn finished(&mut self, r: &RunRecord) {
        self.done += 1;
        self.done_weight += r.uavs as u64;
        self.succeeded += usize::from(r.succeeded());
        if let Some((_, done, succeeded)) = self.per_variant.iter_mut().find(|(v, _, _)| *v == r.policy) {
            *done += 1;
            *succeeded += usize::from(r.succeeded());
        }
        let failed = self.done - self.succeeded;
        let tagged = !self.per_variant.is_empty();
        if !r.succeeded() && (self.bar.is_some() || self.plain) {
            let line = format!("{}: {} — {} ({})", r.describe(tagged), r.status.as_str(), r.reason, r.folder);
            match &self.bar {
                Some(bar) => bar.println(line),
                None => eprintln!("{line}"),
            }
        }
        if let Some(bar) = &self.bar {
            bar.set_message(format!(
                "{}/{} runs, {} succeeded, {failed} not{}",
                self.done,
                self.total,
                self.succeeded,
                self.by_variant()
            ));
            bar.inc(r.uavs as u64);
        } else if self.plain && (self.last_line.elapsed() >= PLAIN_EVERY || self.done == self.total) {
            self.last_line = Instant::now();
            let elapsed = self.started.elapsed().as_secs_f64();
            let eta = elapsed / self.done_weight as f64 * (self.total_weight - self.done_weight) as f64;
            eprintln!(
                "batch: {}/{} runs ({} succeeded, {failed} not{}), {elapsed:.0} s elapsed, ETA {eta:.0} s",
                self.done,
                self.total,
                self.succeeded,
                self.by_variant()
            );
        }
    }

    /// `; succeeded: paper 3 of 4, pibt 2 of 4` with several variants, else nothing.
    fn by_variant(&self) -> String {
        if self.per_variant.is_empty() {
            return String::new();
        }
        let parts: Vec<String> =
            self.per_variant.iter().map(|(v, done, succeeded)| format!("{v} {succeeded} of {done}")).collect();
        format!("; succeeded: {}", parts.join(", "))
    }

    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
