//! The batch's tables: one row per variant and UAV count from the runs' records, the makespans
//! of the variants compared on the seeds they all solved, and their CSV, Markdown and JSON
//! forms. Pure functions of the records.

use std::fmt::Write;

use serde::Serialize;
use swarm_common::summary::Status;

use super::plan::{names, Variant};
use super::record::{Outcome, RunRecord};
use super::shard::ShardSpec;

/// The statuses a table counts, in column order: the run's statuses in [`Status::ALL`] order,
/// then `error`; the rates of a row add up to 1.
pub const OUTCOMES: [Outcome; 7] = [
    Outcome::Run(Status::Success),
    Outcome::Run(Status::Deadlock),
    Outcome::Run(Status::Collision),
    Outcome::Run(Status::Timeout),
    Outcome::Run(Status::Aborted),
    Outcome::Run(Status::Livelock),
    Outcome::Error,
];

/// One variant and UAV count of a batch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Group {
    /// The variant (`paper`, `paper-position`, `pibt`).
    pub policy: Variant,
    pub uavs: u32,
    /// Runs counted (interrupted ones are not).
    pub runs: u32,
    pub success: u32,
    pub deadlock: u32,
    pub collision: u32,
    pub timeout: u32,
    pub aborted: u32,
    pub livelock: u32,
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
    /// Summed over every run that wrote a summary.
    pub containment_violations: Option<u64>,
    /// The largest over every run that wrote a summary [m].
    pub max_excursion_m: Option<f64>,
    pub tracking_error_p99_m: Option<f64>,
}

impl Group {
    pub fn count(&self, o: Outcome) -> u32 {
        match o {
            Outcome::Run(Status::Success) => self.success,
            Outcome::Run(Status::Deadlock) => self.deadlock,
            Outcome::Run(Status::Collision) => self.collision,
            Outcome::Run(Status::Timeout) => self.timeout,
            Outcome::Run(Status::Aborted) => self.aborted,
            Outcome::Run(Status::Livelock) => self.livelock,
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

/// One row per variant and UAV count that has a counted run: the variants in the batch's
/// order, the counts ascending within each; interrupted runs are left out.
pub fn groups(records: &[RunRecord], variants: &[Variant]) -> Vec<Group> {
    let mut counts: Vec<u32> = records.iter().map(|r| r.uavs).collect();
    counts.sort_unstable();
    counts.dedup();
    variants
        .iter()
        .flat_map(|&policy| counts.iter().map(move |&uavs| (policy, uavs)))
        .map(|(policy, uavs)| {
            let rows: Vec<&RunRecord> = records
                .iter()
                .filter(|r| r.policy == policy && r.uavs == uavs && r.status != Outcome::Interrupted)
                .collect();
            let n = |o: Outcome| rows.iter().filter(|r| r.status == o).count() as u32;
            let ok: Vec<&&RunRecord> = rows.iter().filter(|r| r.succeeded()).collect();
            let mut makespans: Vec<f64> = ok.iter().filter_map(|r| r.makespan_s).collect();
            let success = n(Outcome::Run(Status::Success));
            Group {
                policy,
                uavs,
                runs: rows.len() as u32,
                success,
                deadlock: n(Outcome::Run(Status::Deadlock)),
                collision: n(Outcome::Run(Status::Collision)),
                timeout: n(Outcome::Run(Status::Timeout)),
                aborted: n(Outcome::Run(Status::Aborted)),
                livelock: n(Outcome::Run(Status::Livelock)),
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
                containment_violations: rows.iter().filter_map(|r| r.containment_violations).reduce(|a, b| a + b),
                max_excursion_m: rows.iter().filter_map(|r| r.max_excursion_m).reduce(f64::max),
                tracking_error_p99_m: rows.iter().filter_map(|r| r.tracking_error_p99_m).reduce(f64::max),
            }
        })
        .filter(|g| g.runs > 0)
        .collect()
}

/// One UAV count of the comparison on common seeds: the seeds at that count that every
/// variant solved (its run succeeded, with a makespan), and each variant's median makespan
/// over them. Comparing medians over each variant's own successes would favour a variant that
/// fails the hard seeds; over the common seeds every variant flies the same scenarios.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CommonSeeds {
    pub uavs: u32,
    /// How many seeds every variant solved at this count.
    pub seeds: u32,
    /// One per variant, in the batch's order; `None` when no seed is common.
    pub makespan_median_s: Vec<VariantMedian>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantMedian {
    pub policy: Variant,
    pub makespan_median_s: Option<f64>,
}

/// The comparison on common seeds, one row per UAV count that has a counted run, ascending.
pub fn common_seeds(records: &[RunRecord], variants: &[Variant]) -> Vec<CommonSeeds> {
    let mut counts: Vec<u32> = records.iter().filter(|r| r.status != Outcome::Interrupted).map(|r| r.uavs).collect();
    counts.sort_unstable();
    counts.dedup();
    let makespan = |policy: Variant, uavs: u32, seed: u64| {
        records
            .iter()
            .find(|r| r.policy == policy && r.uavs == uavs && r.seed == seed && r.succeeded())
            .and_then(|r| r.makespan_s)
    };
    counts
        .into_iter()
        .map(|uavs| {
            let mut seeds: Vec<u64> = records.iter().filter(|r| r.uavs == uavs).map(|r| r.seed).collect();
            seeds.sort_unstable();
            seeds.dedup();
            seeds.retain(|&seed| variants.iter().all(|&v| makespan(v, uavs, seed).is_some()));
            let makespan_median_s = variants
                .iter()
                .map(|&policy| {
                    let mut values: Vec<f64> = seeds.iter().filter_map(|&seed| makespan(policy, uavs, seed)).collect();
                    VariantMedian { policy, makespan_median_s: median(&mut values) }
                })
                .collect();
            CommonSeeds { uavs, seeds: seeds.len() as u32, makespan_median_s }
        })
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
    "uavs,policy,seed,status,makespan_s,sum_path_length_m,sum_grid_path_m,waits,temporary_goals,\
collisions,min_separation_m,sim_time_s,wall_time_s,folder,reason,guarantee,motion,containment_violations,\
max_excursion_m,tracking_error_p99_m";

/// The `guarantee` column: whether the policy's guarantee applies to the run's scenario, empty
/// for a policy without one (or a run without a summary).
fn guarantee_word(applies: Option<bool>) -> &'static str {
    match applies {
        Some(true) => "applies",
        Some(false) => "does not apply",
        None => "",
    }
}

/// `batch.csv`: one row per run, in the order given (the batch's: by variant, UAV count, then
/// seed). `policy` is the run's variant, whose name carries its motion; `motion`, the last
/// column, says the motion alone (`stop`, `continuous`).
pub fn batch_csv(records: &[RunRecord]) -> String {
    let mut out = format!("{BATCH_CSV_HEADER}\n");
    let num = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    let int = |v: Option<u32>| v.map_or(String::new(), |v| v.to_string());
    for r in records {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{:.3},{},{},{},{},{},{},{}",
            r.uavs,
            r.policy,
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
            csv_field(&r.reason),
            guarantee_word(r.guarantee),
            r.policy.motion.as_str(),
            r.containment_violations.map_or(String::new(), |c| c.to_string()),
            num(r.max_excursion_m),
            num(r.tracking_error_p99_m)
        );
    }
    out
}

pub const RESULTS_CSV_HEADER: &str = "policy,uavs,runs,success,deadlock,collision,timeout,aborted,livelock,error,\
success_rate,deadlock_rate,collision_rate,timeout_rate,aborted_rate,livelock_rate,error_rate,success_ci95_low,\
success_ci95_high,makespan_mean_s,makespan_median_s,sum_path_length_mean_m,sum_grid_path_mean_m,waits_mean,\
temporary_goals_mean,min_separation_m,wall_time_mean_s,containment_violations,max_excursion_m,tracking_error_p99_m";

/// `results.csv`: one row per variant and UAV count.
pub fn results_csv(groups: &[Group]) -> String {
    let mut out = format!("{RESULTS_CSV_HEADER}\n");
    for g in groups {
        let counts: Vec<String> = OUTCOMES.iter().map(|&o| g.count(o).to_string()).collect();
        let rates: Vec<String> = OUTCOMES.iter().map(|&o| format!("{:.4}", g.rate(o))).collect();
        let _ = writeln!(
            out,
            "{},{},{},{},{},{:.4},{:.4},{},{},{},{},{},{},{},{:.3},{},{},{}",
            g.policy,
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
            g.wall_time_mean_s,
            g.containment_violations.map_or(String::new(), |c| c.to_string()),
            opt(g.max_excursion_m, 4),
            opt(g.tracking_error_p99_m, 4)
        );
    }
    out
}

/// What `results.md` says above and below the table.
pub struct Context<'a> {
    /// The command as typed, for anyone to reproduce the table.
    pub command: &'a str,
    pub source: &'a str,
    /// The batch's variants, in its order.
    pub variants: &'a [Variant],
    pub seeds: &'a str,
    pub jobs: usize,
    pub wall_time_s: f64,
    /// Runs finished of runs planned, when the batch was interrupted.
    pub interrupted: Option<(usize, usize)>,
    /// For a shard's tables: which shard, and how many runs the whole batch has.
    pub shard: Option<(ShardSpec, usize)>,
}

/// Most runs that did not succeed listed by name under the table.
const LISTED_FAILURES: usize = 30;

/// `results.md`: the command, the table (with a `policy` column first when the batch has
/// several variants), the runs that did not succeed and, with several variants, the makespans
/// on the seeds every variant solved.
pub fn results_md(groups: &[Group], common: &[CommonSeeds], records: &[RunRecord], cx: &Context) -> String {
    let mut out = String::new();
    let several = cx.variants.len() > 1;
    let runs: u32 = groups.iter().map(|g| g.runs).sum();
    let _ = writeln!(out, "`{}`\n", cx.command);
    let policies = if several {
        format!("variants {}, each on the same seeds", names(cx.variants))
    } else {
        format!("policy {}", names(cx.variants))
    };
    let _ = writeln!(
        out,
        "{}; {policies}; seeds {}; {runs} runs in {:.1} s of wall time with {} parallel job{}, lockstep.\n",
        cx.source,
        cx.seeds,
        cx.wall_time_s,
        cx.jobs,
        if cx.jobs == 1 { "" } else { "s" }
    );
    if let Some((shard, batch_runs)) = cx.shard {
        let _ = writeln!(
            out,
            "**Shard {shard}** of a batch of {batch_runs} runs: this table counts only this shard's runs; \
             `launch batch merge` makes the batch's tables from the folders of all {} shards ({}).\n",
            shard.count,
            super::shard::all_of(shard.count)
        );
    }
    if let Some((done, planned)) = cx.interrupted {
        let _ = writeln!(out, "**Interrupted**: {done} of {planned} runs finished; the table counts only those.\n");
    }
    let (policy_head, policy_rule) = if several { ("| policy ", "|---") } else { ("", "") };
    let _ = writeln!(
        out,
        "{policy_head}| UAVs | runs | success [95 % CI] | deadlock | collision | timeout | aborted | livelock | error | \
         makespan mean / median [s] | path length [m] | waits | temp. goals | min separation [m] | \
         containment violations | tracking p99 [m] |"
    );
    let _ =
        writeln!(out, "{policy_rule}|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let pct = |r: f64| format!("{:.1} %", 100.0 * r).replace(".0 %", " %");
    let dash = |v: Option<f64>, d: usize| v.map_or("–".into(), |v| format!("{v:.d$}"));
    for g in groups {
        let makespan = match (g.makespan_mean_s, g.makespan_median_s) {
            (Some(a), Some(b)) => format!("{a:.1} / {b:.1}"),
            _ => "–".into(),
        };
        let others: Vec<String> = OUTCOMES[1..].iter().map(|&o| pct(g.rate(o))).collect();
        let policy = if several { format!("| {} ", g.policy) } else { String::new() };
        let _ = writeln!(
            out,
            "{policy}| {} | {} | {} [{}, {}] | {} | {makespan} | {} | {} | {} | {} | {} | {} |",
            g.uavs,
            g.runs,
            pct(g.rate(OUTCOMES[0])),
            pct(g.success_ci95[0]),
            pct(g.success_ci95[1]),
            others.join(" | "),
            dash(g.sum_path_length_mean_m, 1),
            dash(g.waits_mean, 2),
            dash(g.temporary_goals_mean, 2),
            dash(g.min_separation_m, 2),
            g.containment_violations.map_or("–".into(), |c| c.to_string()),
            dash(g.tracking_error_p99_m, 4),
        );
    }
    out.push_str(
        "\nMakespan (the last arrival, simulated time) and path length (the distance flown, summed over the UAVs, \
         from trajectory.csv at the control rate) are means over the successful runs; waits and temporary goals are \
         per run, summed over its UAVs, over every run that wrote a summary; min separation is the smallest distance \
         between two UAV centres in any run. Containment violations are the times a UAV's collision sphere left the \
         cells it held, summed over the runs; tracking p99 is the largest of the UAVs' 99th-percentile distances from \
         their references in any run. Rates are of the runs counted; the interval is Wilson's.\n",
    );
    let failed: Vec<&RunRecord> =
        records.iter().filter(|r| !r.succeeded() && r.status != Outcome::Interrupted).collect();
    if !failed.is_empty() {
        let _ = writeln!(out, "\nRuns that did not succeed ({}), each folder kept for replay:\n", failed.len());
        for r in failed.iter().take(LISTED_FAILURES) {
            let _ = writeln!(out, "- {}: {} — {} (`{}`)", r.describe(several), r.status.as_str(), r.reason, r.folder);
        }
        if failed.len() > LISTED_FAILURES {
            let _ = writeln!(out, "- … and {} more, see batch.csv", failed.len() - LISTED_FAILURES);
        }
    }
    if several && !common.is_empty() {
        out.push_str(
            "\nMakespan on the seeds every variant solved: at each UAV count, the seeds whose runs succeeded under \
             every variant, and each variant's median makespan [s] over those seeds (the same scenarios for all).\n\n",
        );
        let heads: Vec<String> = cx.variants.iter().map(Variant::to_string).collect();
        let _ = writeln!(out, "| UAVs | seeds | {} |", heads.join(" | "));
        let _ = writeln!(out, "|---:|---:|{}", "---:|".repeat(heads.len()));
        for row in common {
            let medians: Vec<String> = row.makespan_median_s.iter().map(|m| dash(m.makespan_median_s, 1)).collect();
            let _ = writeln!(out, "| {} | {} | {} |", row.uavs, row.seeds, medians.join(" | "));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use swarm_common::params::{MotionKind, PolicyKind, TemporaryGoal};

    use super::super::plan::Job;
    use super::*;

    const STOP: MotionKind = MotionKind::Stop;
    const PAPER: Variant = Variant { kind: PolicyKind::Paper, temporary_goal: Some(TemporaryGoal::Goal), motion: STOP };
    const POSITION: Variant =
        Variant { kind: PolicyKind::Paper, temporary_goal: Some(TemporaryGoal::Position), motion: STOP };
    const PIBT: Variant = Variant { kind: PolicyKind::Pibt, temporary_goal: None, motion: STOP };

    fn run(
        variant: Variant,
        tagged: bool,
        uavs: u32,
        seed: u64,
        status: Outcome,
        makespan: Option<f64>,
        waits: Option<u32>,
    ) -> RunRecord {
        let job = Job { variant, uavs, seed, tagged };
        let mut r = RunRecord::failed(&job, status, "why, \"quoted\"".into(), 1.5);
        r.makespan_s = makespan;
        r.waits = waits;
        r.sum_path_length_m = makespan.map(|m| m * 2.0);
        r.min_separation_m = waits.map(|w| 1.0 + w as f64);
        r
    }

    /// A run of a batch of one variant, the paper's.
    fn record(uavs: u32, seed: u64, status: Outcome, makespan: Option<f64>, waits: Option<u32>) -> RunRecord {
        run(PAPER, false, uavs, seed, status, makespan, waits)
    }

    const OK: Outcome = Outcome::Run(Status::Success);

    fn sample() -> Vec<RunRecord> {
        vec![
            record(2, 0, OK, Some(10.0), Some(1)),
            record(2, 1, OK, Some(20.0), Some(0)),
            record(2, 2, Outcome::Run(Status::Deadlock), None, Some(9)),
            record(2, 3, Outcome::Error, None, None),
            record(2, 4, Outcome::Interrupted, None, None),
            record(4, 0, OK, Some(30.0), Some(2)),
        ]
    }

    #[test]
    fn the_columns_are_every_status_then_error() {
        let expected: Vec<Outcome> = Status::ALL.iter().map(|&s| Outcome::Run(s)).chain([Outcome::Error]).collect();
        assert_eq!(OUTCOMES.to_vec(), expected);
    }

    #[test]
    fn groups_count_rates_that_add_up() {
        let g = groups(&sample(), &[PAPER]);
        assert_eq!(g.len(), 2);
        let two = &g[0];
        assert_eq!((two.policy, two.uavs, two.runs, two.success, two.deadlock, two.error), (PAPER, 2, 4, 2, 1, 1));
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

    fn context<'a>(variants: &'a [Variant]) -> Context<'a> {
        Context {
            command: "launch batch",
            source: "s",
            variants,
            seeds: "0..5",
            jobs: 2,
            wall_time_s: 3.0,
            interrupted: None,
            shard: None,
        }
    }

    #[test]
    fn tables_have_a_row_per_run_and_per_count() {
        let records = sample();
        let csv = batch_csv(&records);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 1 + records.len());
        assert_eq!(lines[0], BATCH_CSV_HEADER);
        assert!(lines[1].starts_with("2,paper,0,success,10,20.000,"), "{}", lines[1]);
        assert!(lines[1].ends_with(",runs/2u-seed0,\"why, \"\"quoted\"\"\",,stop,,,"), "no guarantee: {}", lines[1]);
        let g = groups(&records, &[PAPER]);
        let results = results_csv(&g);
        assert_eq!(results.lines().count(), 3);
        assert_eq!(results.lines().nth(1).unwrap().split(',').count(), RESULTS_CSV_HEADER.split(',').count());
        assert!(results.lines().nth(1).unwrap().starts_with("paper,2,4,2,1,0,0,0,0,1,0.5000,"), "{results}");
        let md = results_md(&g, &common_seeds(&records, &[PAPER]), &records, &context(&[PAPER]));
        assert!(md.contains("s; policy paper; seeds 0..5; 5 runs in 3.0 s"), "{md}");
        assert!(
            md.contains(
                "\n| UAVs | runs | success [95 % CI] | deadlock | collision | timeout | aborted | livelock | error |"
            ),
            "one variant: no policy column: {md}"
        );
        assert!(
            md.contains("| 2 | 4 | 50 % [15 %, 85 %] | 25 % | 0 % | 0 % | 0 % | 0 % | 25 % | 15.0 / 15.0 |"),
            "{md}"
        );
        assert!(md.contains("Runs that did not succeed (2)") && md.contains("- 2 UAVs, seed 2: deadlock"), "{md}");
        assert!(!md.contains("seed 4"), "interrupted runs are not listed: {md}");
        assert!(!md.contains("every variant solved"), "one variant: no comparison: {md}");
        assert!(!md.contains("Shard"), "{md}");
        let shard = Context { shard: Some((ShardSpec { index: 1, count: 3 }, 15)), ..context(&[PAPER]) };
        let sharded = results_md(&g, &common_seeds(&records, &[PAPER]), &records, &shard);
        assert!(sharded.contains("\n**Shard 1/3** of a batch of 15 runs: this table counts only this shard's runs;"));
        assert!(sharded.contains("all 3 shards (0/3, 1/3, 2/3)"), "{sharded}");
        for line in md.lines().filter(|l| l.starts_with('|')) {
            assert_eq!(line.matches('|').count(), 17, "every row has the header's columns: {line}");
        }
    }

    #[test]
    fn the_guarantee_column_says_whether_it_applies() {
        let mut records = vec![record(2, 0, OK, Some(1.0), Some(0)), record(2, 1, OK, Some(1.0), Some(0))];
        records[0].guarantee = Some(true);
        records[1].guarantee = Some(false);
        let csv = batch_csv(&records);
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[1].ends_with("\",applies,stop,,,") && lines[2].ends_with("\",does not apply,stop,,,"), "{csv}");
    }

    /// Three variants on seeds 0..4 of 2 UAVs and seed 0 of 3: the records in the batch's order.
    fn several() -> Vec<RunRecord> {
        let deadlock = Outcome::Run(Status::Deadlock);
        let livelock = Outcome::Run(Status::Livelock);
        let mut records = Vec::new();
        // (seed, paper, paper-position, pibt): makespans, None where the run failed.
        let table = [
            (0, Some(10.0), Some(12.0), Some(8.0)),
            (1, Some(20.0), None, Some(18.0)),
            (2, Some(30.0), Some(33.0), Some(26.0)),
            (3, None, Some(40.0), Some(44.0)),
        ];
        for (variant, pick) in [(PAPER, 1), (POSITION, 2), (PIBT, 3)] {
            for &(seed, a, b, c) in &table {
                let makespan = [a, b, c][pick - 1];
                let failure = if variant == PIBT { livelock } else { deadlock };
                records.push(run(variant, true, 2, seed, makespan.map_or(failure, |_| OK), makespan, Some(0)));
            }
            records.push(run(variant, true, 3, 0, if variant == PIBT { livelock } else { OK }, None, Some(1)));
        }
        records[4].makespan_s = Some(50.0);
        records[9].makespan_s = Some(55.0);
        records
    }

    #[test]
    fn several_variants_have_a_row_per_variant_and_count() {
        let records = several();
        let variants = [PAPER, POSITION, PIBT];
        let g = groups(&records, &variants);
        let keys: Vec<(String, u32, u32, u32)> =
            g.iter().map(|g| (g.policy.to_string(), g.uavs, g.runs, g.success)).collect();
        let expected =
            [("paper", 2, 4, 3), ("paper", 3, 1, 1), ("paper-position", 2, 4, 3), ("paper-position", 3, 1, 1)];
        let mut expected: Vec<(String, u32, u32, u32)> =
            expected.iter().map(|&(v, u, r, s)| (v.to_owned(), u, r, s)).collect();
        expected.extend([("pibt".to_owned(), 2, 4, 4), ("pibt".to_owned(), 3, 1, 0)]);
        assert_eq!(keys, expected);
        assert_eq!((g[5].livelock, g[5].rate(Outcome::Run(Status::Livelock))), (1, 1.0));

        let csv = batch_csv(&records);
        assert!(csv.lines().nth(1).unwrap().starts_with("2,paper,0,success,"), "{csv}");
        assert!(
            csv.lines().any(|l| l.starts_with("3,pibt,0,livelock,") && l.contains(",runs/pibt-3u-seed0,")),
            "{csv}"
        );
        let results = results_csv(&g);
        let policies: Vec<&str> = results.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
        assert_eq!(policies, ["paper", "paper", "paper-position", "paper-position", "pibt", "pibt"]);
        let json = serde_json::to_value(&g[2]).unwrap();
        assert_eq!((json["policy"].as_str(), json["livelock"].as_u64()), (Some("paper-position"), Some(0)));

        let md = results_md(&g, &common_seeds(&records, &variants), &records, &context(&variants));
        assert!(md.contains("; variants paper, paper-position, pibt, each on the same seeds;"), "{md}");
        assert!(md.contains("\n| policy | UAVs | runs | success"), "{md}");
        assert!(md.contains("\n| paper-position | 2 | 4 | 75 % ["), "{md}");
        assert!(
            md.contains("\n| pibt | 3 | 1 | 0 % [0 %, 79.3 %] | 0 % | 0 % | 0 % | 0 % | 100 % | 0 % | – |"),
            "{md}"
        );
        assert!(md.contains("- pibt, 3 UAVs, seed 0: livelock"), "failures name the variant: {md}");
        for line in md.lines().filter(|l| l.starts_with("| p") || l.starts_with("|---|")) {
            assert_eq!(line.matches('|').count(), 18, "{line}");
        }
    }

    #[test]
    fn makespans_are_compared_on_the_seeds_every_variant_solved() {
        let records = several();
        let variants = [PAPER, POSITION, PIBT];
        let common = common_seeds(&records, &variants);
        assert_eq!(common.len(), 2);
        // 2 UAVs: seeds 0 and 2 are solved by all three (1 fails paper-position, 3 fails paper).
        assert_eq!((common[0].uavs, common[0].seeds), (2, 2));
        let medians: Vec<Option<f64>> = common[0].makespan_median_s.iter().map(|m| m.makespan_median_s).collect();
        assert_eq!(medians, [Some(20.0), Some(22.5), Some(17.0)]);
        // 3 UAVs: pibt solved none, so no seed is common.
        assert_eq!((common[1].uavs, common[1].seeds), (3, 0));
        assert!(common[1].makespan_median_s.iter().all(|m| m.makespan_median_s.is_none()));
        // Two of the three: seed 1 joins (paper and pibt solved it), seed 3 does not.
        let pair = common_seeds(&records, &[PAPER, PIBT]);
        assert_eq!(pair[0].seeds, 3);
        assert_eq!(pair[0].makespan_median_s[1].makespan_median_s, Some(18.0));

        let md = results_md(&groups(&records, &variants), &common, &records, &context(&variants));
        let tail = &md[md.find("Makespan on the seeds every variant solved").expect("the comparison")..];
        assert!(
            tail.contains("| UAVs | seeds | paper | paper-position | pibt |\n|---:|---:|---:|---:|---:|\n"),
            "{tail}"
        );
        assert!(tail.contains("| 2 | 2 | 20.0 | 22.5 | 17.0 |\n| 3 | 0 | – | – | – |\n"), "{tail}");
        assert!(tail.ends_with("| 3 | 0 | – | – | – |\n"), "the comparison ends the file: {tail}");
    }

    #[test]
    fn each_motion_of_a_policy_is_a_variant_of_its_own() {
        let continuous = PIBT.with_motion(MotionKind::Continuous);
        let variants = [PIBT, continuous];
        let mut records = Vec::new();
        for variant in variants {
            for seed in 0..2 {
                let makespan = if variant == PIBT { 20.0 + seed as f64 } else { 10.0 + seed as f64 };
                records.push(run(variant, true, 3, seed, OK, Some(makespan), Some(0)));
            }
        }
        records[3].status = Outcome::Run(Status::Deadlock);
        for (i, r) in records.iter_mut().enumerate() {
            let continuous = i >= 2;
            r.containment_violations = Some(if continuous { 2 } else { 0 });
            r.max_excursion_m = Some(if continuous { 0.25 * (i - 1) as f64 } else { 0.0 });
            r.tracking_error_p99_m = Some(0.125 * (i + 1) as f64);
        }
        records[1].tracking_error_p99_m = None;
        let csv = batch_csv(&records);
        let rows: Vec<&str> = csv.lines().skip(1).collect();
        assert!(
            csv.starts_with("uavs,policy,seed,status,")
                && csv
                    .lines()
                    .next()
                    .unwrap()
                    .ends_with(",guarantee,motion,containment_violations,max_excursion_m,tracking_error_p99_m")
        );
        assert!(rows[0].starts_with("3,pibt,0,success,") && rows[0].ends_with(",stop,0,0,0.125"), "{csv}");
        assert!(
            rows[2].starts_with("3,pibt-continuous,0,success,") && rows[2].ends_with(",continuous,2,0.25,0.375"),
            "{csv}"
        );
        assert!(rows[2].contains(",runs/pibt-continuous-3u-seed0,"), "{csv}");
        for row in &rows {
            assert_eq!(
                row.split(',').count(),
                BATCH_CSV_HEADER.split(',').count() + 1,
                "reason holds one comma: {row}"
            );
        }

        let g = groups(&records, &variants);
        let keys: Vec<(String, u32, u32)> = g.iter().map(|g| (g.policy.to_string(), g.runs, g.success)).collect();
        assert_eq!(keys, [("pibt".to_owned(), 2, 2), ("pibt-continuous".to_owned(), 2, 1)]);
        let air: Vec<_> =
            g.iter().map(|g| (g.containment_violations, g.max_excursion_m, g.tracking_error_p99_m)).collect();
        assert_eq!(
            air,
            [(Some(0), Some(0.0), Some(0.125)), (Some(4), Some(0.5), Some(0.5))],
            "summed, largest, largest"
        );
        let results = results_csv(&g);
        let policies: Vec<&str> = results.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
        assert_eq!(policies, ["pibt", "pibt-continuous"]);
        let common = common_seeds(&records, &variants);
        assert_eq!((common[0].seeds, common[0].makespan_median_s[1].makespan_median_s), (1, Some(10.0)));
        let md = results_md(&g, &common, &records, &context(&variants));
        assert!(md.contains("; variants pibt, pibt-continuous, each on the same seeds;"), "{md}");
        assert!(md.contains("\n| pibt-continuous | 3 | 2 | 50 % ["), "{md}");
        assert!(md.contains(" | 4 | 0.5000 |\n"), "violations and tracking p99 end the row: {md}");
        assert!(md.contains("- pibt-continuous, 3 UAVs, seed 1: deadlock"), "{md}");
        assert!(md.contains("| UAVs | seeds | pibt | pibt-continuous |\n"), "{md}");
    }
}
