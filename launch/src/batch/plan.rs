//! What a batch runs: its variants (a coordination policy, for the paper's rules a reading of
//! the temporary goal, and a motion) and its jobs (every variant × every UAV count × every seed),
//! with the names of their run folders.
//!
//! The variants, in the order they are run and tabled: for each policy of `--policy` in order,
//! the paper's once per reading of `--temporary-goal` (in that flag's order), any other policy
//! once, since the temporary goal is a rule of the paper's policy only; and each of those once
//! per motion of `--motion`, in that flag's order. Every variant runs the same seeds, so a seed
//! gives the same room and the same starts and goals to each.
//!
//! A batch of one variant names its runs `<N>u-seed<S>`, as batches did before variants
//! existed; a batch of several names them `<variant>-<N>u-seed<S>`.

use std::fmt;

use anyhow::{bail, Result};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use swarm_common::params::{MotionKind, PolicyKind, TemporaryGoal};

use super::args::{parse_policy, parse_temporary_goal, SeedRange};
use super::output::RUNS_DIR;

/// The rules one part of a batch flies by: the scenario's `[policy] kind`, for the paper's
/// rules only its `[policy] temporary_goal`, and its `[motion] kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Variant {
    pub kind: PolicyKind,
    /// `Some` exactly when `kind` is [`PolicyKind::Paper`]: no other policy reads the key.
    pub temporary_goal: Option<TemporaryGoal>,
    pub motion: MotionKind,
}

impl Variant {
    /// `kind`, with `reading` of the temporary goal when it is the paper's policy, flown with
    /// stop motion (the paper's).
    pub fn new(kind: PolicyKind, reading: TemporaryGoal) -> Self {
        Self { kind, temporary_goal: (kind == PolicyKind::Paper).then_some(reading), motion: MotionKind::Stop }
    }

    /// The same rules flown with `motion`.
    pub fn with_motion(self, motion: MotionKind) -> Self {
        Self { motion, ..self }
    }

    /// The coordination part of its name: `paper`, `paper-position`, `pibt`.
    pub fn policy(&self) -> String {
        let name = self.kind.as_str();
        match self.temporary_goal {
            None | Some(TemporaryGoal::Goal) => name.to_owned(),
            Some(reading) => format!("{name}-{}", reading.as_str()),
        }
    }
}

/// Its name in the tables, folders and messages: the policy's name as the scenario file writes
/// it (`paper`, `pibt`), `-position` for the paper's rules with the temporary goal read as the
/// UAV's own cell (the paper's rules with goal + e1 are just `paper`), and `-continuous` for
/// continuous motion (stop motion, the paper's, adds nothing): `pibt-continuous`.
impl fmt::Display for Variant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.policy())?;
        match self.motion {
            MotionKind::Stop => Ok(()),
            MotionKind::Continuous => write!(f, "-{}", self.motion.as_str()),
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
    /// The variant named `name` (`paper`, `paper-position`, `pibt`, `pibt-continuous`, …).
    pub fn from_name(name: &str) -> Result<Self, String> {
        let not_one = || format!("`{name}` is not a variant of a batch (e.g. paper, paper-position, pibt-continuous)");
        let continuous = format!("-{}", MotionKind::Continuous.as_str());
        let (policy, motion) = match name.strip_suffix(&continuous) {
            Some(policy) => (policy, MotionKind::Continuous),
            None => (name, MotionKind::Stop),
        };
        let variant = match parse_policy(policy) {
            Ok(kind) => Variant::new(kind, TemporaryGoal::Goal),
            Err(_) => {
                let Some((kind, reading)) = policy.rsplit_once('-') else { return Err(not_one()) };
                let (kind, reading) = (parse_policy(kind)?, parse_temporary_goal(reading)?);
                Variant::new(kind, reading)
            }
        }
        .with_motion(motion);
        if variant.to_string() != name {
            return Err(not_one());
        }
        Ok(variant)
    }
}

/// What a batch runs when a flag of [`variants`] is not given: the base file's, or the paper's
/// rules with goal + e1, in stop motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Defaults {
    pub kind: PolicyKind,
    pub reading: TemporaryGoal,
    pub motion: MotionKind,
}

/// The batch's variants from `--policy`, `--temporary-goal` and `--motion` (module docs). An
/// empty list is the flag not given: `defaults` stand in for it. A word listed twice is
/// refused, and so is `--temporary-goal` when no paper policy runs.
pub fn variants(
    policies: &[PolicyKind],
    readings: &[TemporaryGoal],
    motions: &[MotionKind],
    defaults: Defaults,
) -> Result<Vec<Variant>> {
    let Defaults { kind: default_kind, reading: default_reading, motion: default_motion } = defaults;
    if let Some(twice) = policies.iter().enumerate().find_map(|(i, p)| policies[..i].contains(p).then_some(p)) {
        bail!("--policy lists {} twice: give each policy once", twice.as_str());
    }
    if let Some(twice) = readings.iter().enumerate().find_map(|(i, r)| readings[..i].contains(r).then_some(r)) {
        bail!("--temporary-goal lists {} twice: give each reading once", twice.as_str());
    }
    if let Some(twice) = motions.iter().enumerate().find_map(|(i, m)| motions[..i].contains(m).then_some(m)) {
        bail!("--motion lists {} twice: give each motion once", twice.as_str());
    }
    let given = !policies.is_empty();
    let policies = if given { policies.to_vec() } else { vec![default_kind] };
    if !readings.is_empty() && !policies.contains(&PolicyKind::Paper) {
        let runs: Vec<String> = policies.iter().map(|p| p.as_str().to_owned()).collect();
        bail!(
            "--temporary-goal applies only to the paper policy, and this batch runs {} ({}): add paper to --policy \
             or drop --temporary-goal",
            runs.join(", "),
            if given { "--policy" } else { "the base file's [policy] kind" }
        );
    }
    let readings = if readings.is_empty() { vec![default_reading] } else { readings.to_vec() };
    let motions = if motions.is_empty() { vec![default_motion] } else { motions.to_vec() };
    Ok(policies
        .iter()
        .flat_map(|&kind| {
            let per_kind: &[TemporaryGoal] = if kind == PolicyKind::Paper { &readings } else { &readings[..1] };
            per_kind.iter().map(move |&reading| Variant::new(kind, reading))
        })
        .flat_map(|rules| motions.iter().map(move |&motion| rules.with_motion(motion)))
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
    const STOP: MotionKind = MotionKind::Stop;
    const CONTINUOUS: MotionKind = MotionKind::Continuous;

    fn named(v: &[Variant]) -> Vec<String> {
        v.iter().map(Variant::to_string).collect()
    }

    /// The variants of `--policy` and `--temporary-goal` without `--motion`, on a base that
    /// stops in every cell.
    fn policies(
        p: &[PolicyKind],
        r: &[TemporaryGoal],
        kind: PolicyKind,
        reading: TemporaryGoal,
    ) -> Result<Vec<Variant>> {
        variants(p, r, &[], Defaults { kind, reading, motion: STOP })
    }

    #[test]
    fn variants_cross_the_readings_with_the_paper_policy_only() {
        let v = policies(&[PAPER, PIBT], &[GOAL, POSITION], PAPER, GOAL).unwrap();
        assert_eq!(named(&v), ["paper", "paper-position", "pibt"]);
        assert_eq!(v[1], Variant { kind: PAPER, temporary_goal: Some(POSITION), motion: STOP });
        assert_eq!(v[2], Variant { kind: PIBT, temporary_goal: None, motion: STOP });
        // The listed order is kept, for policies and readings alike.
        let v = policies(&[PIBT, PAPER], &[POSITION, GOAL], PAPER, GOAL).unwrap();
        assert_eq!(named(&v), ["pibt", "paper-position", "paper"]);
        assert_eq!(named(&policies(&[PAPER, PIBT], &[], PAPER, POSITION).unwrap()), ["paper-position", "pibt"]);
    }

    #[test]
    fn flags_not_given_take_the_base_files_policy() {
        assert_eq!(named(&policies(&[], &[], PAPER, GOAL).unwrap()), ["paper"]);
        assert_eq!(named(&policies(&[], &[], PAPER, POSITION).unwrap()), ["paper-position"]);
        assert_eq!(named(&policies(&[], &[], PIBT, POSITION).unwrap()), ["pibt"]);
        assert_eq!(named(&policies(&[], &[GOAL, POSITION], PAPER, POSITION).unwrap()), ["paper", "paper-position"]);
        assert_eq!(named(&policies(&[PIBT], &[], PAPER, GOAL).unwrap()), ["pibt"]);
    }

    #[test]
    fn a_temporary_goal_without_the_paper_policy_and_repeated_words_are_refused() {
        let e = policies(&[PIBT], &[POSITION], PAPER, GOAL).unwrap_err().to_string();
        assert!(
            e.contains("--temporary-goal applies only to the paper policy") && e.contains("runs pibt (--policy)"),
            "{e}"
        );
        let e = policies(&[], &[GOAL], PIBT, GOAL).unwrap_err().to_string();
        assert!(e.contains("the base file's [policy] kind"), "{e}");
        let e = policies(&[PAPER, PIBT, PAPER], &[], PAPER, GOAL).unwrap_err().to_string();
        assert!(e.contains("--policy lists paper twice"), "{e}");
        let e = policies(&[PAPER], &[GOAL, GOAL], PAPER, GOAL).unwrap_err().to_string();
        assert!(e.contains("--temporary-goal lists goal twice"), "{e}");
    }

    #[test]
    fn one_variant_keeps_the_old_folder_names_several_carry_the_variant() {
        let seeds = SeedRange { start: 3, end: 5 };
        let one = jobs(&[Variant::new(PAPER, GOAL)], &[2, 4], seeds);
        let folders: Vec<String> = one.iter().map(Job::folder).collect();
        assert_eq!(folders, ["runs/2u-seed3", "runs/4u-seed3", "runs/2u-seed4", "runs/4u-seed4"]);
        let several = policies(&[PAPER, PIBT], &[GOAL, POSITION], PAPER, GOAL).unwrap();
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

    #[test]
    fn every_policy_variant_runs_once_per_motion() {
        let d = Defaults { kind: PAPER, reading: GOAL, motion: STOP };
        let v = variants(&[PAPER, PIBT], &[GOAL, POSITION], &[STOP, CONTINUOUS], d).unwrap();
        assert_eq!(
            named(&v),
            ["paper", "paper-continuous", "paper-position", "paper-position-continuous", "pibt", "pibt-continuous"]
        );
        assert_eq!(v[3], Variant { kind: PAPER, temporary_goal: Some(POSITION), motion: CONTINUOUS });
        assert_eq!((v[3].policy(), v[5].policy()), ("paper-position".to_owned(), "pibt".to_owned()));
        // The flag's order is kept; without it, the base file's motion.
        assert_eq!(named(&variants(&[PIBT], &[], &[CONTINUOUS, STOP], d).unwrap()), ["pibt-continuous", "pibt"]);
        let continuous_base = Defaults { motion: CONTINUOUS, ..d };
        assert_eq!(named(&variants(&[], &[], &[], continuous_base).unwrap()), ["paper-continuous"]);
        assert_eq!(named(&variants(&[], &[], &[STOP], continuous_base).unwrap()), ["paper"]);
        let e = variants(&[], &[], &[CONTINUOUS, STOP, CONTINUOUS], d).unwrap_err().to_string();
        assert!(e.contains("--motion lists continuous twice"), "{e}");
        // Every variant on the same seeds, a folder each.
        let all = jobs(&variants(&[PIBT], &[], &[STOP, CONTINUOUS], d).unwrap(), &[3], SeedRange { start: 0, end: 2 });
        let folders: Vec<String> = all.iter().map(Job::folder).collect();
        assert_eq!(
            folders,
            [
                "runs/pibt-3u-seed0",
                "runs/pibt-continuous-3u-seed0",
                "runs/pibt-3u-seed1",
                "runs/pibt-continuous-3u-seed1"
            ]
        );
        for variant in v {
            let name = variant.to_string();
            assert_eq!(Variant::from_name(&name), Ok(variant), "{name}");
            assert_eq!(serde_json::from_str::<Variant>(&serde_json::to_string(&variant).unwrap()).unwrap(), variant);
        }
        for bad in ["continuous", "pibt-stop", "paper-continuous-position", "pibt-continuous-continuous"] {
            assert!(Variant::from_name(bad).is_err(), "{bad}");
        }
    }
}
