//! `--shard I/N`: which runs of a batch one of N processes (one task of a SLURM job array, one
//! pod of a Kubernetes Indexed Job, one machine) runs, so that N of them together run the whole
//! batch once, and `launch batch merge` can put their folders back together.
//!
//! Shards are numbered **from 0**: `0/N` to `N-1/N`, the numbering of Kubernetes'
//! `$JOB_COMPLETION_INDEX`, and of SLURM's `$SLURM_ARRAY_TASK_ID` under `--array=0-(N-1)`; so
//! either index is passed as it is, with no arithmetic (the container image has no shell).
//!
//! The assignment is a pure function of the plan: the runs in the order of the tables (by
//! variant in the batch's order, UAV count ascending, then seed), and the k-th of them goes to
//! shard k mod N. Each variant and UAV count is then dealt out evenly: every shard gets ⌊S/N⌋ or
//! ⌈S/N⌉ of its S seeds, so no shard gets all the largest swarms, and the shards' totals differ
//! by at most one run. Dealing in the running order (seed by seed) instead would give every run
//! of one UAV count to one shard whenever N is the number of variants × counts.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::plan::{Job, Variant};

/// Shard `index` of `count`, 0 ≤ index < count.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ShardSpec {
    pub index: u32,
    pub count: u32,
}

/// `I/N`, as `--shard` takes it.
impl fmt::Display for ShardSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The values of `I` that `count` shards take, for messages: `0/3, 1/3, 2/3`.
pub fn all_of(count: u32) -> String {
    let all: Vec<String> = (0..count).map(|index| ShardSpec { index, count }.to_string()).collect();
    if count <= 6 {
        all.join(", ")
    } else {
        format!("{}, {}, … {}", all[0], all[1], all[count as usize - 1])
    }
}

/// Parses `I/N` (0 ≤ I < N), the value of `--shard`.
pub fn parse_shard(text: &str) -> Result<ShardSpec, String> {
    let usage = "give I/N, shard I of N counted from 0 (e.g. 0/4 … 3/4: SLURM `--array=0-3` with \
                 `--shard $SLURM_ARRAY_TASK_ID/4`, Kubernetes `--shard $(JOB_COMPLETION_INDEX)/4`)";
    let Some((i, n)) = text.split_once('/') else {
        return Err(format!("`{text}` is not a shard: {usage}"));
    };
    let number = |s: &str, what: &str| -> Result<u32, String> {
        s.trim().parse::<u32>().map_err(|_| format!("`{s}` in `{text}` is not a {what} (a whole number): {usage}"))
    };
    let (index, count) = (number(i, "shard index")?, number(n, "number of shards")?);
    if count == 0 {
        return Err(format!("`{text}` has 0 shards: a batch is split into at least 1"));
    }
    if index >= count {
        return Err(format!(
            "shard {text} is out of range: shards are counted from 0, so {count} shard{} {} {}",
            if count == 1 { "" } else { "s" },
            if count == 1 { "is" } else { "are" },
            all_of(count)
        ));
    }
    Ok(ShardSpec { index, count })
}

impl FromStr for ShardSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        parse_shard(s)
    }
}

/// Written as `I/N` (`shard.json`, `batch.json`).
impl Serialize for ShardSpec {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for ShardSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        parse_shard(&text).map_err(serde::de::Error::custom)
    }
}

/// The shard of every job of `jobs` (in `jobs`' order) when the batch is split into `count`
/// shards: the k-th job in table order goes to shard k mod `count` (module docs).
pub fn assign(jobs: &[Job], variants: &[Variant], count: u32) -> Vec<u32> {
    let mut table_order: Vec<usize> = (0..jobs.len()).collect();
    table_order.sort_by_key(|&i| {
        let j = &jobs[i];
        (variants.iter().position(|&v| v == j.variant), j.uavs, j.seed)
    });
    let mut shard_of = vec![0; jobs.len()];
    for (k, &i) in table_order.iter().enumerate() {
        shard_of[i] = (k % count as usize) as u32;
    }
    shard_of
}

/// The jobs of `shard`, in the batch's running order.
pub fn select(jobs: &[Job], variants: &[Variant], shard: ShardSpec) -> Vec<Job> {
    jobs.iter().zip(assign(jobs, variants, shard.count)).filter(|&(_, s)| s == shard.index).map(|(j, _)| *j).collect()
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use swarm_common::params::{MotionKind, PolicyKind, TemporaryGoal};

    use super::super::args::SeedRange;
    use super::super::plan;
    use super::*;

    #[test]
    fn specs_are_counted_from_zero() {
        assert_eq!(parse_shard("0/3"), Ok(ShardSpec { index: 0, count: 3 }));
        assert_eq!(parse_shard("2/3"), Ok(ShardSpec { index: 2, count: 3 }));
        assert_eq!(parse_shard(" 0 / 1 "), Ok(ShardSpec { index: 0, count: 1 }));
        assert_eq!(ShardSpec { index: 2, count: 3 }.to_string(), "2/3");
        let e = parse_shard("3/3").unwrap_err();
        assert!(e.contains("out of range") && e.contains("counted from 0") && e.contains("0/3, 1/3, 2/3"), "{e}");
        assert!(parse_shard("4/3").unwrap_err().contains("out of range"));
        assert!(parse_shard("1/0").unwrap_err().contains("0 shards"));
        assert!(parse_shard("0/0").unwrap_err().contains("0 shards"));
        let e = parse_shard("a/b").unwrap_err();
        assert!(e.contains("`a` in `a/b` is not a shard index") && e.contains("JOB_COMPLETION_INDEX"), "{e}");
        assert!(parse_shard("1/b").unwrap_err().contains("not a number of shards"));
        assert!(parse_shard("1").unwrap_err().contains("`1` is not a shard: give I/N"));
        assert!(parse_shard("-1/3").is_err());
        assert!(parse_shard("1/3/5").is_err());
        assert!(parse_shard("").is_err());
        let e = parse_shard("12/10").unwrap_err();
        assert!(e.contains("0/10, 1/10, … 9/10"), "{e}");
        assert!(parse_shard("1/1").unwrap_err().contains("1 shard is 0/1"));
    }

    #[test]
    fn specs_round_trip_through_json() {
        let spec = ShardSpec { index: 1, count: 4 };
        let text = serde_json::to_string(&spec).unwrap();
        assert_eq!(text, "\"1/4\"");
        assert_eq!(serde_json::from_str::<ShardSpec>(&text).unwrap(), spec);
        assert!(serde_json::from_str::<ShardSpec>("\"4/4\"").is_err());
    }

    fn batch(counts: &[u32], seeds: u64) -> (Vec<Variant>, Vec<Job>) {
        let paper = plan::Defaults { kind: PolicyKind::Paper, reading: TemporaryGoal::Goal, motion: MotionKind::Stop };
        let variants = plan::variants(&[PolicyKind::Paper, PolicyKind::Pibt], &[], &[], paper).unwrap();
        let jobs = plan::jobs(&variants, counts, SeedRange { start: 0, end: seeds });
        (variants, jobs)
    }

    #[test]
    fn every_job_goes_to_exactly_one_shard_and_the_same_one_every_time() {
        let (variants, jobs) = batch(&[2, 5, 9], 7);
        for count in 1..=jobs.len() as u32 {
            let shards: Vec<Vec<Job>> =
                (0..count).map(|index| select(&jobs, &variants, ShardSpec { index, count })).collect();
            let mut all: Vec<Job> = shards.concat();
            assert_eq!(all.len(), jobs.len(), "{count} shards");
            all.sort_by_key(|j| jobs.iter().position(|k| k == j));
            assert_eq!(all, jobs, "{count} shards: each job once");
            let sizes: Vec<usize> = shards.iter().map(Vec::len).collect();
            assert!(sizes.iter().max().unwrap() - sizes.iter().min().unwrap() <= 1, "{count}: {sizes:?}");
            for shard in &shards {
                let positions: Vec<usize> = shard.iter().map(|j| jobs.iter().position(|k| k == j).unwrap()).collect();
                assert!(positions.windows(2).all(|w| w[0] < w[1]), "a shard runs its jobs in the batch's order");
            }
        }
        assert_eq!(assign(&jobs, &variants, 4), assign(&jobs, &variants, 4));
    }

    #[test]
    fn every_variant_and_uav_count_is_dealt_out_evenly() {
        // 2 variants × 3 counts = 6 groups: dealing in running order with 6 shards would give
        // each shard one group only.
        let (variants, jobs) = batch(&[2, 5, 9], 10);
        for count in [2, 3, 4, 6] {
            let shard_of = assign(&jobs, &variants, count);
            let mut per_group: BTreeMap<(String, u32), Vec<u32>> = BTreeMap::new();
            for (job, &s) in jobs.iter().zip(&shard_of) {
                let counts = per_group.entry((job.variant.to_string(), job.uavs)).or_insert_with(|| vec![0; 6]);
                counts[s as usize] += 1;
            }
            for (group, counts) in per_group {
                let used = &counts[..count as usize];
                let (lo, hi) = (used.iter().min().unwrap(), used.iter().max().unwrap());
                assert!(hi - lo <= 1, "{count} shards, {group:?}: {used:?}");
            }
        }
    }

    #[test]
    fn the_assignment_is_the_table_order_dealt_round() {
        let (variants, jobs) = batch(&[1, 2], 2);
        // Running order: seed 0 (paper 1, pibt 1, paper 2, pibt 2), then seed 1.
        // Table order: paper 1u s0, paper 1u s1, paper 2u s0, paper 2u s1, pibt 1u s0, …
        let names: Vec<String> =
            select(&jobs, &variants, ShardSpec { index: 0, count: 3 }).iter().map(Job::name).collect();
        assert_eq!(names, ["paper-1u-seed0", "pibt-2u-seed0", "paper-2u-seed1"]);
        let names: Vec<String> =
            select(&jobs, &variants, ShardSpec { index: 2, count: 3 }).iter().map(Job::name).collect();
        assert_eq!(names, ["paper-2u-seed0", "pibt-1u-seed1"]);
    }
}
