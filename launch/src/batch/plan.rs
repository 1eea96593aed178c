//! What a batch runs: its variants (a coordination policy and, for the paper's rules, a reading
//! of the temporary goal) and its jobs (every variant × every UAV count × every seed), with the
//! names of their run folders.
//!
//! The variants, in the order they are run and tabled: for each policy of `--policy` in order,
//! the paper's once per reading of `--temporary-goal` (in that flag's order), any other policy
//! once, since the temporary goal is a rule of the paper's policy only. Every variant runs the
//! same seeds, so a seed gives the same room and the same starts and goals to each.
//!
//! A batch of one variant names its runs `<N>u-seed<S>`, as batches did before variants
//! existed; a batch of several names them `<variant>-<N>u-seed<S>`.

use std::fmt;

use anyhow::{bail, Result};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use swarm_common::params::{PolicyKind, TemporaryGoal};

use super::args::{parse_policy, parse_temporary_goal, policy_name, SeedRange};
use super::output::RUNS_DIR;

/// The rules one part of a batch flies by: the scenario's `[policy] kind` and, for the paper's
/// rules only, its `[policy] temporary_goal`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Variant {
    pub kind: PolicyKind,
    /// `Some` exactly when `kind` is [`PolicyKind::Paper`]: no other policy reads the key.
    pub temporary_goal: Option<TemporaryGoal>,
}

impl Variant {
    /// `kind`, with `reading` of the temporary goal when it is the paper's policy.
    pub fn new(kind: PolicyKind, reading: TemporaryGoal) -> Self {
        Self { kind, temporary_goal: (kind == PolicyKind::Paper).then_some(reading) }
    }
}

/// Its name in the tables, folders and messages: the policy's name as the scenario file writes
/// it (`paper`, `pibt`), and `-position` for the paper's rules with the temporary goal read as
/// the UAV's own cell (the paper's rules with goal + e1 are just `paper`).
impl fmt::Display for Variant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&policy_name(self.kind))?;
        match self.temporary_goal {
            None | Some(TemporaryGoal::Goal) => Ok(()),
            Some(reading) => write!(f, "-{}", reading.as_str()),
        }
    }
}

/// Written as its name (`batch.json` `policy`).
impl Serialize for Variant {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// Read back from its name (`shard.json`): the inverse of its `Display`.
impl<'de> Deserialize<'de> for Variant {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        Variant::from_name(&name).map_err(serde::de::Error::custom)
    }
}

impl Variant {
    /// The variant named `name` (`paper`, `paper-position`, `pibt`).
    pub fn from_name(name: &str) -> Result<Self, String> {
        let variant = match parse_policy(name) {
            Ok(kind) => Variant::new(kind, TemporaryGoal::Goal),
            Err(_) => {
                let Some((kind, reading)) = name.rsplit_once('-') else {
                    return Err(format!("`{name}` is not a variant of a batch (e.g. paper, paper-position, pibt)"));
                };
                let (kind, reading) = (parse_policy(kind)?, parse_temporary_goal(reading)?);
                Variant { kind, temporary_goal: (kind == PolicyKind::Paper).then_some(reading) }
            }
        };
        if variant.to_string() != name {
            return Err(format!("`{name}` is not a variant of a batch (e.g. paper, paper-position, pibt)"));
        }
        Ok(variant)
    }
}

/// The batch's variants from `--policy` and `--temporary-goal` (module docs). An empty list
/// is the flag not given: `default_kind` and `default_reading` (the base file's, or paper and
/// goal) stand in for it. A word listed twice is refused, and so is `--temporary-goal` when
/// no paper policy runs.
pub fn variants(
    policies: &[PolicyKind],
    readings: &[TemporaryGoal],
    default_kind: PolicyKind,
    default_reading: TemporaryGoal,
) -> Result<Vec<Variant>> {
    if let Some(twice) = policies.iter().enumerate().find_map(|(i, p)| policies[..i].contains(p).then_some(p)) {
        bail!("--policy lists {} twice: give each policy once", policy_name(*twice));
    }
    if let Some(twice) = readings.iter().enumerate().find_map(|(i, r)| readings[..i].contains(r).then_some(r)) {
        bail!("--temporary-goal lists {} twice: give each reading once", twice.as_str());
    }
    let given = !policies.is_empty();
    let policies = if given { policies.to_vec() } else { vec![default_kind] };
    if !readings.is_empty() && !policies.contains(&PolicyKind::Paper) {
        let runs: Vec<String> = policies.iter().map(|&p| policy_name(p)).collect();
        bail!(
            "--temporary-goal applies only to the paper policy, and this batch runs {} ({}): add paper to --policy \
             or drop --temporary-goal",
            runs.join(", "),
            if given { "--policy" } else { "the base file's [policy] kind" }
        );
    }
    let readings = if readings.is_empty() { vec![default_reading] } else { readings.to_vec() };
    Ok(policies
        .iter()
        .flat_map(|&kind| {
            let per_kind: &[TemporaryGoal] = if kind == PolicyKind::Paper { &readings } else { &readings[..1] };
            per_kind.iter().map(move |&reading| Variant::new(kind, reading))
        })
        .collect())
}

/// One run of the batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Job {
    pub variant: Variant,
    pub uavs: u32,
    pub seed: u64,
    /// Whether the batch has several variants: then the run's name carries its variant's.
    pub tagged: bool,
}

impl Job {
    /// The run's name: `<N>u-seed<S>`, or `<variant>-<N>u-seed<S>` in a batch of several variants.
    pub fn name(&self) -> String {
        if self.tagged {
            format!("{}-{}u-seed{}", self.variant, self.uavs, self.seed)
        } else {
            format!("{}u-seed{}", self.uavs, self.seed)
        }
    }

    /// The run's folder, relative to `--out`.
    pub fn folder(&self) -> String {
        format!("{RUNS_DIR}/{}", self.name())
    }
}

/// Every job, seed by seed, every UAV count for each seed and every variant for each count: an
/// interrupted batch still has rows for every count and every variant, on the same seeds.
pub fn jobs(variants: &[Variant], counts: &[u32], seeds: SeedRange) -> Vec<Job> {
    let tagged = variants.len() > 1;
    seeds
        .iter()
        .flat_map(|seed| {
            counts
                .iter()
                .flat_map(move |&uavs| variants.iter().map(move |&variant| Job { variant, uavs, seed, tagged }))
        })
        .collect()
}

/// How messages name a run: `pibt, 5 UAVs, seed 3`, without the variant when the batch has one.
pub fn describe(variant: Variant, uavs: u32, seed: u64, tagged: bool) -> String {
    if tagged {
        format!("{variant}, {uavs} UAVs, seed {seed}")
    } else {
        format!("{uavs} UAVs, seed {seed}")
    }
}

/// The variants' names, comma-separated: `paper, paper-position, pibt`.
pub fn names(variants: &[Variant]) -> String {
    variants.iter().map(Variant::to_string).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: PolicyKind = PolicyKind::Paper;
    const PIBT: PolicyKind = PolicyKind::Pibt;
    const GOAL: TemporaryGoal = TemporaryGoal::Goal;
    const POSITION: TemporaryGoal = TemporaryGoal::Position;

    fn named(v: &[Variant]) -> Vec<String> {
        v.iter().map(Variant::to_string).collect()
    }

    #[test]
    fn variants_cross_the_readings_with_the_paper_policy_only() {
        let v = variants(&[PAPER, PIBT], &[GOAL, POSITION], PAPER, GOAL).unwrap();
        assert_eq!(named(&v), ["paper", "paper-position", "pibt"]);
        assert_eq!(v[1], Variant { kind: PAPER, temporary_goal: Some(POSITION) });
        assert_eq!(v[2], Variant { kind: PIBT, temporary_goal: None });
        // The listed order is kept, for policies and readings alike.
        let v = variants(&[PIBT, PAPER], &[POSITION, GOAL], PAPER, GOAL).unwrap();
        assert_eq!(named(&v), ["pibt", "paper-position", "paper"]);
        assert_eq!(named(&variants(&[PAPER, PIBT], &[], PAPER, POSITION).unwrap()), ["paper-position", "pibt"]);
    }

    #[test]
    fn flags_not_given_take_the_base_files_policy() {
        assert_eq!(named(&variants(&[], &[], PAPER, GOAL).unwrap()), ["paper"]);
        assert_eq!(named(&variants(&[], &[], PAPER, POSITION).unwrap()), ["paper-position"]);
        assert_eq!(named(&variants(&[], &[], PIBT, POSITION).unwrap()), ["pibt"]);
        assert_eq!(named(&variants(&[], &[GOAL, POSITION], PAPER, POSITION).unwrap()), ["paper", "paper-position"]);
        assert_eq!(named(&variants(&[PIBT], &[], PAPER, GOAL).unwrap()), ["pibt"]);
    }

    #[test]
    fn a_temporary_goal_without_the_paper_policy_and_repeated_words_are_refused() {
        let e = variants(&[PIBT], &[POSITION], PAPER, GOAL).unwrap_err().to_string();
        assert!(
            e.contains("--temporary-goal applies only to the paper policy") && e.contains("runs pibt (--policy)"),
            "{e}"
        );
        let e = variants(&[], &[GOAL], PIBT, GOAL).unwrap_err().to_string();
        assert!(e.contains("the base file's [policy] kind"), "{e}");
        let e = variants(&[PAPER, PIBT, PAPER], &[], PAPER, GOAL).unwrap_err().to_string();
        assert!(e.contains("--policy lists paper twice"), "{e}");
        let e = variants(&[PAPER], &[GOAL, GOAL], PAPER, GOAL).unwrap_err().to_string();
        assert!(e.contains("--temporary-goal lists goal twice"), "{e}");
    }

    #[test]
    fn one_variant_keeps_the_old_folder_names_several_carry_the_variant() {
        let seeds = SeedRange { start: 3, end: 5 };
        let one = jobs(&[Variant::new(PAPER, GOAL)], &[2, 4], seeds);
        let folders: Vec<String> = one.iter().map(Job::folder).collect();
        assert_eq!(folders, ["runs/2u-seed3", "runs/4u-seed3", "runs/2u-seed4", "runs/4u-seed4"]);
        let several = variants(&[PAPER, PIBT], &[GOAL, POSITION], PAPER, GOAL).unwrap();
        let all = jobs(&several, &[2], seeds);
        let folders: Vec<String> = all.iter().map(Job::folder).collect();
        assert_eq!(
            folders,
            [
                "runs/paper-2u-seed3",
                "runs/paper-position-2u-seed3",
                "runs/pibt-2u-seed3",
                "runs/paper-2u-seed4",
                "runs/paper-position-2u-seed4",
                "runs/pibt-2u-seed4",
            ]
        );
        assert_eq!(describe(all[2].variant, 2, 3, true), "pibt, 2 UAVs, seed 3");
        assert_eq!(describe(all[2].variant, 2, 3, false), "2 UAVs, seed 3");
        assert_eq!(names(&several), "paper, paper-position, pibt");
        assert_eq!(serde_json::to_string(&several[1]).unwrap(), "\"paper-position\"");
        for v in &several {
            assert_eq!(serde_json::from_str::<Variant>(&serde_json::to_string(v).unwrap()).unwrap(), *v);
        }
        for bad in ["pibt-position", "paper-goal", "greedy", "paper-sideways", ""] {
            assert!(Variant::from_name(bad).is_err(), "{bad}");
        }
    }
}
