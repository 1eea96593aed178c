//! The batch's tables: one row per UAV count from the runs' records, and their CSV, Markdown
//! and JSON forms. Pure functions of the records.

use std::fmt::Write;

use serde::Serialize;
use swarm_common::summary::Status;

use super::record::{Outcome, RunRecord};

/// The statuses a table counts, in column order; the rates of a row add up to 1.
pub const OUTCOMES: [Outcome; 6] = [
    Outcome::Run(Status::Success),
    Outcome::Run(Status::Deadlock),
    Outcome::Run(Status::Collision),
    Outcome::Run(Status::Timeout),
    Outcome::Run(Status::Aborted),
    Outcome::Error,
];

/// One UAV count of a batch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Group {
    pub uavs: u32,
    /// Runs counted (interrupted ones are not).
    pub runs: u32,
    pub success: u32,
    pub deadlock: u32,
    pub collision: u32,
    pub timeout: u32,
    pub aborted: u32,
    pub error: u32,
    /// Wilson score interval of the success rate, 95 %.
    pub success_ci95: [f64; 2],
    /// Over the successful runs.
    pub makespan_mean_s: Option<f64>,
    pub makespan_median_s: Option<f64>,
    pub sum_path_length_mean_m: Option<f64>,
    pub sum_grid_path_mean_m: Option<f64>,
    /// Per run (summed over its UAVs), over every run that wrote a summary.
    pub waits_mean: Option<f64>,
    pub temporary_goals_mean: Option<f64>,
    /// The smallest over every run that wrote a summary.
    pub min_separation_m: Option<f64>,
    pub wall_time_mean_s: f64,
}

impl Group {
    pub fn count(&self, o: Outcome) -> u32 {
        match o {
            Outcome::Run(Status::Success) => self.success,
            Outcome::Run(Status::Deadlock) => self.deadlock,
            Outcome::Run(Status::Collision) => self.collision,
            Outcome::Run(Status::Timeout) => self.timeout,
            Outcome::Run(Status::Aborted) => self.aborted,
            Outcome::Error => self.error,
            Outcome::Interrupted => 0,
        }
    }

    pub fn rate(&self, o: Outcome) -> f64 {
        if self.runs == 0 {
            0.0
        } else {
            self.count(o) as f64 / self.runs as f64
        }
    }
}

/// One row per UAV count that has a counted run, ascending; interrupted runs are left out.
pub fn groups(records: &[RunRecord]) -> Vec<Group> {
    let mut counts: Vec<u32> = records.iter().map(|r| r.uavs).collect();
    counts.sort_unstable();
    counts.dedup();
    counts
        .into_iter()
        .map(|uavs| {
            let rows: Vec<&RunRecord> =
                records.iter().filter(|r| r.uavs == uavs && r.status != Outcome::Interrupted).collect();
            let n = |o: Outcome| rows.iter().filter(|r| r.status == o).count() as u32;
            let ok: Vec<&&RunRecord> = rows.iter().filter(|r| r.succeeded()).collect();
            let mut makespans: Vec<f64> = ok.iter().filter_map(|r| r.makespan_s).collect();
            let success = n(Outcome::Run(Status::Success));
            Group {
                uavs,
                runs: rows.len() as u32,
                success,
                deadlock: n(Outcome::Run(Status::Deadlock)),
                collision: n(Outcome::Run(Status::Collision)),
                timeout: n(Outcome::Run(Status::Timeout)),
                aborted: n(Outcome::Run(Status::Aborted)),
                error: n(Outcome::Error),
                success_ci95: wilson(success, rows.len() as u32),
                makespan_mean_s: mean(makespans.iter().copied()),
                makespan_median_s: median(&mut makespans),
                sum_path_length_mean_m: mean(ok.iter().filter_map(|r| r.sum_path_length_m)),
                sum_grid_path_mean_m: mean(ok.iter().filter_map(|r| r.sum_grid_path_m)),
                waits_mean: mean(rows.iter().filter_map(|r| r.waits.map(f64::from))),
                temporary_goals_mean: mean(rows.iter().filter_map(|r| r.temporary_goals.map(f64::from))),
                min_separation_m: rows.iter().filter_map(|r| r.min_separation_m).reduce(f64::min),
                wall_time_mean_s: mean(rows.iter().map(|r| r.wall_time_s)).unwrap_or(0.0),
            }
        })
        .filter(|g| g.runs > 0)
        .collect()
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let m = values.len() / 2;
    Some(if values.len() % 2 == 1 { values[m] } else { (values[m - 1] + values[m]) / 2.0 })
}

/// The Wilson score interval for `k` successes in `n` trials at 95 % (z = 1.96), as rates.
pub fn wilson(k: u32, n: u32) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (n, p, z) = (n as f64, k as f64 / n as f64, 1.959_963_984_540_054);
    let denominator = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denominator;
    let half = z / denominator * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or(String::new(), |v| format!("{v:.digits$}"))
}

/// A CSV field: quoted when it holds a comma, a quote or a line break (RFC 4180).
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

pub const BATCH_CSV_HEADER: &str =
    "uavs,seed,status,makespan_s,sum_path_length_m,sum_grid_path_m,waits,temporary_goals,\
collisions,min_separation_m,sim_time_s,wall_time_s,folder,reason";

/// `batch.csv`: one row per run, ordered by UAV count, then seed.
pub fn batch_csv(records: &[RunRecord]) -> String {
    let mut out = format!("{BATCH_CSV_HEADER}\n");
    let num = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    let int = |v: Option<u32>| v.map_or(String::new(), |v| v.to_string());
    for r in records {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{:.3},{},{}",
            r.uavs,
            r.seed,
            r.status.as_str(),
            num(r.makespan_s),
            opt(r.sum_path_length_m, 3),
            num(r.sum_grid_path_m),
            int(r.waits),
            int(r.temporary_goals),
            r.collisions.map_or(String::new(), |c| c.to_string()),
            num(r.min_separation_m),
            num(r.sim_time_s),
            r.wall_time_s,
            csv_field(&r.folder),
            csv_field(&r.reason)
        );
    }
    out
}

pub const RESULTS_CSV_HEADER: &str = "uavs,runs,success,deadlock,collision,timeout,aborted,error,success_rate,\
deadlock_rate,collision_rate,timeout_rate,aborted_rate,error_rate,success_ci95_low,success_ci95_high,makespan_mean_s,\
makespan_median_s,sum_path_length_mean_m,sum_grid_path_mean_m,waits_mean,temporary_goals_mean,min_separation_m,\
wall_time_mean_s";

/// `results.csv`: one row per UAV count.
pub fn results_csv(groups: &[Group]) -> String {
    let mut out = format!("{RESULTS_CSV_HEADER}\n");
    for g in groups {
        let counts: Vec<String> = OUTCOMES.iter().map(|&o| g.count(o).to_string()).collect();
        let rates: Vec<String> = OUTCOMES.iter().map(|&o| format!("{:.4}", g.rate(o))).collect();
        let _ = writeln!(
            out,
            "{},{},{},{},{:.4},{:.4},{},{},{},{},{},{},{},{:.3}",
            g.uavs,
            g.runs,
            counts.join(","),
            rates.join(","),
            g.success_ci95[0],
            g.success_ci95[1],
            opt(g.makespan_mean_s, 3),
            opt(g.makespan_median_s, 3),
            opt(g.sum_path_length_mean_m, 3),
            opt(g.sum_grid_path_mean_m, 3),
            opt(g.waits_mean, 3),
            opt(g.temporary_goals_mean, 3),
            opt(g.min_separation_m, 3),
            g.wall_time_mean_s
        );
    }
    out
}

/// What `results.md` says above and below the table.
pub struct Context<'a> {
    /// The command as typed, for anyone to reproduce the table.
    pub command: &'a str,
    pub source: &'a str,
    pub seeds: &'a str,
    pub jobs: usize,
    pub wall_time_s: f64,
    /// Runs finished of runs planned, when the batch was interrupted.
    pub interrupted: Option<(usize, usize)>,
}

/// Most runs that did not succeed listed by name under the table.
const LISTED_FAILURES: usize = 30;

/// `results.md`: the command, the table and the runs that did not succeed.
pub fn results_md(groups: &[Group], records: &[RunRecord], cx: &Context) -> String {
    let mut out = String::new();
    let runs: u32 = groups.iter().map(|g| g.runs).sum();
    let _ = writeln!(out, "`{}`\n", cx.command);
    let _ = writeln!(
        out,
        "{}; seeds {}; {runs} runs in {:.1} s of wall time with {} parallel job{}, lockstep.\n",
        cx.source,
        cx.seeds,
        cx.wall_time_s,
        cx.jobs,
        if cx.jobs == 1 { "" } else { "s" }
    );
    if let Some((done, planned)) = cx.interrupted {
        let _ = writeln!(out, "**Interrupted**: {done} of {planned} runs finished; the table counts only those.\n");
    }
    out.push_str(
        "| UAVs | runs | success [95 % CI] | deadlock | collision | timeout | aborted | error | makespan mean / median \
         [s] | path length [m] | waits | temp. goals | min separation [m] |\n",
    );
    out.push_str("|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    let pct = |r: f64| format!("{:.1} %", 100.0 * r).replace(".0 %", " %");
    for g in groups {
        let makespan = match (g.makespan_mean_s, g.makespan_median_s) {
            (Some(a), Some(b)) => format!("{a:.1} / {b:.1}"),
            _ => "–".into(),
        };
        let dash = |v: Option<f64>, d: usize| v.map_or("–".into(), |v| format!("{v:.d$}"));
        let _ = writeln!(
            out,
            "| {} | {} | {} [{}, {}] | {} | {} | {} | {} | {} | {makespan} | {} | {} | {} | {} |",
            g.uavs,
            g.runs,
            pct(g.rate(OUTCOMES[0])),
            pct(g.success_ci95[0]),
            pct(g.success_ci95[1]),
            pct(g.rate(OUTCOMES[1])),
            pct(g.rate(OUTCOMES[2])),
            pct(g.rate(OUTCOMES[3])),
            pct(g.rate(OUTCOMES[4])),
            pct(g.rate(OUTCOMES[5])),
            dash(g.sum_path_length_mean_m, 1),
            dash(g.waits_mean, 2),
            dash(g.temporary_goals_mean, 2),
            dash(g.min_separation_m, 2),
        );
    }
    out.push_str(
        "\nMakespan (the last arrival, simulated time) and path length (the distance flown, summed over the UAVs, \
         from trajectory.csv at the control rate) are means over the successful runs; waits and temporary goals are \
         per run, summed over its UAVs, over every run that wrote a summary; min separation is the smallest distance \
         between two UAV centres in any run. Rates are of the runs counted; the interval is Wilson's.\n",
    );
    let failed: Vec<&RunRecord> =
        records.iter().filter(|r| !r.succeeded() && r.status != Outcome::Interrupted).collect();
    if !failed.is_empty() {
        let _ = writeln!(out, "\nRuns that did not succeed ({}), each folder kept for replay:\n", failed.len());
        for r in failed.iter().take(LISTED_FAILURES) {
            let _ = writeln!(
                out,
                "- {} UAVs, seed {}: {} — {} (`{}`)",
                r.uavs,
                r.seed,
                r.status.as_str(),
                r.reason,
                r.folder
            );
        }
        if failed.len() > LISTED_FAILURES {
            let _ = writeln!(out, "- … and {} more, see batch.csv", failed.len() - LISTED_FAILURES);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(uavs: u32, seed: u64, status: Outcome, makespan: Option<f64>, waits: Option<u32>) -> RunRecord {
        let mut r =
            RunRecord::failed(uavs, seed, status, "why, \"quoted\"".into(), 1.5, format!("runs/{uavs}u-seed{seed}"));
        r.makespan_s = makespan;
        r.waits = waits;
        r.sum_path_length_m = makespan.map(|m| m * 2.0);
        r.min_separation_m = waits.map(|w| 1.0 + w as f64);
        r
    }

    fn sample() -> Vec<RunRecord> {
        let ok = Outcome::Run(Status::Success);
        vec![
            record(2, 0, ok, Some(10.0), Some(1)),
            record(2, 1, ok, Some(20.0), Some(0)),
            record(2, 2, Outcome::Run(Status::Deadlock), None, Some(9)),
            record(2, 3, Outcome::Error, None, None),
            record(2, 4, Outcome::Interrupted, None, None),
            record(4, 0, ok, Some(30.0), Some(2)),
        ]
    }

    #[test]
    fn groups_count_rates_that_add_up() {
        let g = groups(&sample());
        assert_eq!(g.len(), 2);
        let two = &g[0];
        assert_eq!((two.uavs, two.runs, two.success, two.deadlock, two.error), (2, 4, 2, 1, 1));
        assert_eq!(OUTCOMES.iter().map(|&o| two.rate(o)).sum::<f64>(), 1.0);
        assert_eq!((two.makespan_mean_s, two.makespan_median_s), (Some(15.0), Some(15.0)));
        assert_eq!(two.sum_path_length_mean_m, Some(30.0));
        assert_eq!(two.waits_mean, Some(10.0 / 3.0));
        assert_eq!(two.min_separation_m, Some(1.0));
        assert_eq!((g[1].uavs, g[1].runs, g[1].makespan_median_s), (4, 1, Some(30.0)));
    }

    #[test]
    fn wilson_intervals() {
        let [lo, hi] = wilson(100, 100);
        assert!((lo - 0.963).abs() < 1e-3 && hi == 1.0, "{lo} {hi}");
        let [lo, hi] = wilson(5, 10);
        assert!((lo - 0.2366).abs() < 1e-3 && (hi - 0.7634).abs() < 1e-3, "{lo} {hi}");
        assert_eq!(wilson(0, 0), [0.0, 1.0]);
    }

    #[test]
    fn tables_have_a_row_per_run_and_per_count() {
        let records = sample();
        let csv = batch_csv(&records);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 1 + records.len());
        assert_eq!(lines[0], BATCH_CSV_HEADER);
        assert!(lines[1].starts_with("2,0,success,10,20.000,"), "{}", lines[1]);
        assert!(lines[1].ends_with(",runs/2u-seed0,\"why, \"\"quoted\"\"\""), "{}", lines[1]);
        let g = groups(&records);
        let results = results_csv(&g);
        assert_eq!(results.lines().count(), 3);
        assert_eq!(results.lines().nth(1).unwrap().split(',').count(), RESULTS_CSV_HEADER.split(',').count());
        let cx = Context {
            command: "launch batch",
            source: "s",
            seeds: "0..5",
            jobs: 2,
            wall_time_s: 3.0,
            interrupted: None,
        };
        let md = results_md(&g, &records, &cx);
        assert!(md.contains("| 2 | 4 | 50 % [15 %, 85 %] | 25 % | 0 % | 0 % | 0 % | 25 % | 15.0 / 15.0 |"), "{md}");
        assert!(md.contains("Runs that did not succeed (2)"), "{md}");
        assert!(!md.contains("seed 4"), "interrupted runs are not listed: {md}");
    }
}
