//! The scenario of each run of a batch, as the TOML text written to its folder. Pure: the same
//! source, UAV count and seed give the same text on every machine. Every text is parsed back
//! with [`Scenario::from_toml_str`] before it is returned, so a batch never starts a run the
//! world would refuse.
//!
//! Two sources:
//! - a base scenario file: everything is kept but `name`, `seed` and the UAVs, which become
//!   `[random] uavs = N` (any `[[uav]]` tables are dropped), and the run's variant in
//!   `[policy]`: `kind`, and `temporary_goal` for the paper's policy (dropped for any other,
//!   which does not read it); `max_wait`, `turn_time` and `stuck_after` are kept. The variant's
//!   motion is written as `[motion] kind` only when the file flies another (its other `[motion]`
//!   keys are kept), so a batch without `--motion` writes the texts it wrote before the flag.
//! - a generated room: `size` cells of 1 m, the paper's parameters, obstacles drawn from the
//!   seed (below), a `[policy]` table of the variant's `kind` (and `temporary_goal`), and a
//!   `[motion]` table of its `kind` when that is not stop (the default).
//!
//! A scenario's `name` ends with its run's name (`<N>u-seed<S>`, or `<variant>-<N>u-seed<S>`
//! when the batch has several variants), like its folder.
//!
//! # The generated obstacles
//! 1. k = round(density × cells) cells are drawn without replacement: the first k steps of a
//!    Fisher–Yates shuffle of the cell indices (x fastest), with
//!    `ChaCha8Rng::seed_from_u64(seed)` on stream [`OBSTACLE_STREAM`](swarm_common::scenario::random::OBSTACLE_STREAM) (the `[random]` draw of the
//!    UAVs uses stream 0 of the same seed, so the two are independent).
//! 2. Free cells not 6-connected to the largest free region (ties: the one holding the lowest
//!    cell index) are blocked too, so that every goal can be reached from every start: a failure
//!    is then the coordination's, not the map's. The density written in the file's header
//!    comment is the one asked; the blocked count includes these pockets.
//! 3. The blocked cells are written as `[[obstacle]]` boxes, one per run of blocked cells along x.
//!
//! The same seed gives the same room for every UAV count, so counts are compared on equal maps.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde::Serialize;
use swarm_common::grid::{Cell, Occupancy};
use swarm_common::params::{MotionKind, MotionParams, PolicyParams, TemporaryGoal};
use swarm_common::scenario::random::random_obstacles;
use swarm_common::scenario::{ObstacleBox, Scenario};

use super::plan::{Defaults, Job, Variant};

/// Where a batch's scenarios come from.
#[derive(Debug, Clone)]
pub enum Source {
    /// A base scenario file, parsed, its `[policy]` and its `[motion] kind` (the defaults
    /// where it has none).
    Base {
        path: PathBuf,
        table: toml::Table,
        policy: PolicyParams,
        motion: MotionKind,
    },
    Room {
        size: [u32; 3],
        density: f64,
    },
}

impl Source {
    /// Reads and parses a base scenario file (it is validated per run, with its UAVs replaced).
    pub fn base(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("--base {}: cannot read the file", path.display()))?;
        let table: toml::Table =
            toml::from_str(&text).with_context(|| format!("--base {}: not a TOML scenario file", path.display()))?;
        let policy = match table.get("policy") {
            None => PolicyParams::default(),
            Some(v) => v
                .clone()
                .try_into::<PolicyParams>()
                .with_context(|| format!("--base {}: its [policy] table", path.display()))?,
        };
        let motion = match table.get("motion") {
            None => MotionParams::default(),
            Some(v) => v
                .clone()
                .try_into::<MotionParams>()
                .with_context(|| format!("--base {}: its [motion] table", path.display()))?,
        };
        Ok(Source::Base { path: path.to_path_buf(), table, policy, motion: motion.kind })
    }

    /// The policy, temporary-goal reading and motion a batch runs when `--policy`,
    /// `--temporary-goal` and `--motion` are not given: the base file's, or the paper's rules
    /// with goal + e1, in stop motion.
    pub fn defaults(&self) -> Defaults {
        match self {
            Source::Base { policy, motion, .. } => {
                Defaults { kind: policy.kind, reading: policy.temporary_goal, motion: *motion }
            }
            Source::Room { .. } => {
                let paper = PolicyParams::default();
                Defaults { kind: paper.kind, reading: paper.temporary_goal, motion: MotionParams::default().kind }
            }
        }
    }

    /// A short description for messages and the results' header (the variants are said apart).
    pub fn describe(&self) -> String {
        match self {
            Source::Base { path, .. } => format!("base scenario {}", path.display()),
            Source::Room { size, density } => {
                format!("generated rooms of {}×{}×{} cells, obstacle density {density}", size[0], size[1], size[2])
            }
        }
    }
}

/// The scenario text of `job` (its variant, UAV count and seed), validated.
pub fn scenario_text(source: &Source, job: &Job) -> Result<String> {
    let text = match source {
        Source::Base { path, table, motion, .. } => from_base(path, table, *motion, job)?,
        Source::Room { size, density } => generated(*size, *density, job)?,
    };
    Scenario::from_toml_str(&text).with_context(|| {
        format!("the scenario for {} UAVs and seed {} (policy {})", job.uavs, job.seed, job.variant)
    })?;
    Ok(text)
}

fn from_base(path: &Path, table: &toml::Table, base_motion: MotionKind, job: &Job) -> Result<String> {
    let (uavs, seed) = (job.uavs, job.seed);
    let mut t = table.clone();
    let name = t.get("name").and_then(|v| v.as_str()).unwrap_or("unnamed").to_owned();
    t.insert("name".into(), format!("{name}-{}", job.name()).into());
    t.insert("seed".into(), toml::Value::Integer(seed as i64));
    t.remove("uav");
    let mut random = toml::Table::new();
    random.insert("uavs".into(), toml::Value::Integer(uavs as i64));
    t.insert("random".into(), random.into());
    let entry = t.entry("policy").or_insert_with(|| toml::Table::new().into());
    let Some(policy_table) = entry.as_table_mut() else {
        bail!("--base {}: `policy` is not a table", path.display());
    };
    policy_table.insert("kind".into(), job.variant.kind.as_str().into());
    match job.variant.temporary_goal {
        Some(reading) => policy_table.insert("temporary_goal".into(), reading.as_str().into()),
        None => policy_table.remove("temporary_goal"),
    };
    let motion = job.variant.motion;
    if motion != base_motion {
        let entry = t.entry("motion").or_insert_with(|| toml::Table::new().into());
        let Some(motion_table) = entry.as_table_mut() else {
            bail!("--base {}: `motion` is not a table", path.display());
        };
        motion_table.insert("kind".into(), motion.as_str().into());
    }
    let body = toml::to_string(&t).context("writing the scenario as TOML")?;
    Ok(format!(
        "# launch batch: {} with seed {seed} and {uavs} random UAVs (its [[uav]] tables, if any, dropped), policy {}{}\n{body}",
        path.display(),
        job.variant.policy(),
        motion_note(motion, base_motion)
    ))
}

/// What the header of a run's scenario adds when the run's motion is not its source's.
fn motion_note(motion: MotionKind, source: MotionKind) -> String {
    if motion == source {
        String::new()
    } else {
        format!(", {} motion", motion.as_str())
    }
}

#[derive(Serialize)]
struct GeneratedFile {
    name: String,
    seed: u64,
    room: RoomTable,
    obstacle: Vec<ObstacleBox>,
    random: RandomTable,
    policy: PolicyTable,
    #[serde(skip_serializing_if = "Option::is_none")]
    motion: Option<MotionTable>,
}

#[derive(Serialize)]
struct MotionTable {
    kind: &'static str,
}

#[derive(Serialize)]
struct RoomTable {
    size: [u32; 3],
    cell: f64,
}

#[derive(Serialize)]
struct RandomTable {
    uavs: u32,
}

#[derive(Serialize)]
struct PolicyTable {
    kind: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    temporary_goal: Option<&'static str>,
}

impl PolicyTable {
    fn of(variant: Variant) -> Self {
        Self {
            kind: variant.kind.as_str().to_owned(),
            temporary_goal: variant.temporary_goal.map(TemporaryGoal::as_str),
        }
    }
}

fn generated(size: [u32; 3], density: f64, job: &Job) -> Result<String> {
    let (uavs, seed) = (job.uavs, job.seed);
    let obstacles = random_obstacles(size, density, seed);
    let free = obstacles.free_count();
    if free < 2 * uavs as usize {
        bail!(
            "seed {seed}: the room of {size:?} cells with obstacle density {density} leaves {free} connected free cells, \
             but {uavs} UAVs need {} (distinct starts and goals); use fewer UAVs, a larger --room or a lower --density",
            2 * uavs
        );
    }
    let file = GeneratedFile {
        name: format!("room{}x{}x{}-d{density}-{}", size[0], size[1], size[2], job.name()),
        seed,
        room: RoomTable { size, cell: 1.0 },
        obstacle: x_runs(&obstacles),
        random: RandomTable { uavs },
        policy: PolicyTable::of(job.variant),
        motion: (job.variant.motion != MotionKind::Stop).then(|| MotionTable { kind: job.variant.motion.as_str() }),
    };
    let body = toml::to_string(&file).context("writing the scenario as TOML")?;
    let blocked = obstacles.room().cell_count() - free;
    Ok(format!(
        "# launch batch: a generated room, obstacle density {density} asked, {blocked} of {} cells blocked (isolated \
         pockets included), seed {seed}, {uavs} random UAVs, policy {}{}\n{body}",
        obstacles.room().cell_count(),
        job.variant.policy(),
        motion_note(job.variant.motion, MotionKind::Stop)
    ))
}

/// The blocked cells as boxes, one per maximal run along x.
fn x_runs(occupancy: &Occupancy) -> Vec<ObstacleBox> {
    let [sx, sy, sz] = occupancy.room().size.map(|s| s as i32);
    let mut boxes = Vec::new();
    for k in 0..sz {
        for j in 0..sy {
            let mut i = 0;
            while i < sx {
                if occupancy.is_blocked(Cell::new(i, j, k)) {
                    let start = i;
                    while i < sx && occupancy.is_blocked(Cell::new(i, j, k)) {
                        i += 1;
                    }
                    boxes.push(ObstacleBox { min: [start, j, k], max: [i, j + 1, k + 1] });
                } else {
                    i += 1;
                }
            }
        }
    }
    boxes
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_common::grid::Room;
    use swarm_common::params::PolicyKind;
    use swarm_common::scenario::random::keep_largest_free_region;

    /// Whether the free cells form one 6-connected region (filling pockets changes nothing).
    fn connected(o: &Occupancy) -> bool {
        let mut filled = o.clone();
        keep_largest_free_region(&mut filled);
        &filled == o
    }

    const PAPER: Variant =
        Variant { kind: PolicyKind::Paper, temporary_goal: Some(TemporaryGoal::Goal), motion: MotionKind::Stop };

    /// A run of a batch of one variant, the paper's rules with goal + e1.
    fn job(uavs: u32, seed: u64) -> Job {
        Job { variant: PAPER, uavs, seed, tagged: false }
    }

    fn room(size: [u32; 3], density: f64) -> Source {
        Source::Room { size, density }
    }

    #[test]
    fn generated_rooms_are_valid_connected_and_repeatable() {
        for seed in 0..40 {
            for density in [0.0, 0.1, 0.3] {
                let text = scenario_text(&room([8, 7, 5], density), &job(4, seed)).unwrap();
                let s = Scenario::from_toml_str(&text).unwrap();
                assert_eq!(s.uav_count(), 4);
                assert_eq!(s.seed, seed);
                assert!(connected(&s.obstacles), "seed {seed}, density {density}: one free region");
                let asked = (density * s.room.cell_count() as f64).round() as usize;
                let blocked = s.room.cell_count() - s.obstacles.free_count();
                assert!(blocked >= asked, "at least the cells drawn are blocked: {blocked} < {asked}");
                let again = scenario_text(&room([8, 7, 5], density), &job(4, seed)).unwrap();
                assert_eq!(text, again);
            }
        }
    }

    #[test]
    fn the_map_depends_on_the_seed_not_on_the_uav_count() {
        let source = room([10, 10, 4], 0.2);
        let map =
            |uavs, seed| Scenario::from_toml_str(&scenario_text(&source, &job(uavs, seed)).unwrap()).unwrap().obstacles;
        assert_eq!(map(2, 3), map(6, 3));
        assert_ne!(map(2, 3), map(2, 4));
    }

    #[test]
    fn pockets_are_filled() {
        // A wall at x = 2 splits a 5×1×1 room into 2 and 2 free cells; the first region stays.
        let mut o = Occupancy::empty(Room { size: [5, 1, 1], cell: 1.0 });
        o.block(Cell::new(2, 0, 0));
        keep_largest_free_region(&mut o);
        let free: Vec<i32> = (0..5).filter(|&i| o.is_free(Cell::new(i, 0, 0))).collect();
        assert_eq!(free, vec![0, 1]);
        assert_eq!(x_runs(&o), vec![ObstacleBox { min: [2, 0, 0], max: [5, 1, 1] }]);
    }

    #[test]
    fn a_room_too_full_for_the_uavs_is_refused_naming_the_seed() {
        let e = scenario_text(&room([3, 3, 1], 0.5), &job(3, 11)).unwrap_err().to_string();
        assert!(e.contains("seed 11") && e.contains("3 UAVs need 6"), "{e}");
    }

    #[test]
    fn a_base_file_keeps_its_room_and_takes_the_seed_and_uavs() {
        let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/goal_swap.toml"));
        let source = Source::base(path).unwrap();
        let paper = Defaults { kind: PolicyKind::Paper, reading: TemporaryGoal::Goal, motion: MotionKind::Stop };
        assert_eq!(source.defaults(), paper, "no [policy], no [motion]: the paper's");
        let base = Scenario::load(path).unwrap();
        let s = Scenario::from_toml_str(&scenario_text(&source, &job(3, 42)).unwrap()).unwrap();
        assert_eq!((s.seed, s.uav_count(), s.name.as_str()), (42, 3, "goal_swap-3u-seed42"));
        assert_eq!((s.room, &s.obstacles, &s.sim), (base.room, &base.obstacles, &base.sim));
        let e = scenario_text(&source, &job(10_000, 1)).unwrap_err();
        assert!(format!("{e:#}").contains("random.uavs"), "{e:#}");
    }

    /// Each variant sets `kind` and (the paper's only) `temporary_goal`; the base file's other
    /// `[policy]` keys stay, and its policy is the batch's default.
    #[test]
    fn the_variant_sets_the_policy_and_keeps_the_other_keys() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("base.toml");
        std::fs::write(
            &path,
            "name = \"b\"\n[room]\nsize = [6, 5, 3]\n[random]\nuavs = 2\n\
             [policy]\nkind = \"pibt\"\nmax_wait = 4\nturn_time = 0.5\nstuck_after = 9\ntemporary_goal = \"position\"\n",
        )
        .unwrap();
        let source = Source::base(&path).unwrap();
        let base = Defaults { kind: PolicyKind::Pibt, reading: TemporaryGoal::Position, motion: MotionKind::Stop };
        assert_eq!(source.defaults(), base);
        let variants = [
            PAPER,
            Variant::new(PolicyKind::Paper, TemporaryGoal::Position),
            Variant::new(PolicyKind::Pibt, TemporaryGoal::Goal),
        ];
        for variant in variants {
            let job = Job { variant, uavs: 2, seed: 5, tagged: true };
            let text = scenario_text(&source, &job).unwrap();
            let s = Scenario::from_toml_str(&text).unwrap();
            assert_eq!(s.name, format!("b-{variant}-2u-seed5"));
            assert_eq!(s.policy.kind, variant.kind);
            assert_eq!((s.policy.max_wait, s.policy.turn_time, s.policy.stuck_after), (4, 0.5, 9), "{text}");
            let table: toml::Table = toml::from_str(&text).unwrap();
            let written = table["policy"].get("temporary_goal").and_then(|v| v.as_str());
            assert_eq!(written, variant.temporary_goal.map(TemporaryGoal::as_str), "{text}");
            if let Some(reading) = variant.temporary_goal {
                assert_eq!(s.policy.temporary_goal, reading);
            }
        }
        let pibt = Job { variant: variants[2], uavs: 2, seed: 5, tagged: true };
        let text = scenario_text(&room([6, 6, 2], 0.1), &pibt).unwrap();
        let table: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(table["policy"].as_table().unwrap().len(), 1, "pibt: kind alone: {text}");
        let s = Scenario::from_toml_str(&text).unwrap();
        assert_eq!((s.policy.kind, s.name.as_str()), (PolicyKind::Pibt, "room6x6x2-d0.1-pibt-2u-seed5"));
        let position = Job { variant: variants[1], ..pibt };
        let s = Scenario::from_toml_str(&scenario_text(&room([6, 6, 2], 0.1), &position).unwrap()).unwrap();
        assert_eq!((s.policy.kind, s.policy.temporary_goal), (PolicyKind::Paper, TemporaryGoal::Position));

        std::fs::write(&path, "[room]\nsize = [6, 5, 3]\n[policy]\nkind = \"greedy\"\n").unwrap();
        let e = format!("{:#}", Source::base(&path).unwrap_err());
        assert!(e.contains("[policy]") && e.contains("greedy"), "{e}");
    }

    /// The variant's motion is written only where the source flies another, so a batch without
    /// `--motion` writes the texts it wrote before the flag existed; the base's other `[motion]`
    /// keys stay.
    #[test]
    fn the_motion_is_written_only_where_the_source_flies_another() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("base.toml");
        std::fs::write(&path, "name = \"b\"\n[room]\nsize = [6, 5, 3]\n[random]\nuavs = 2\n[motion]\nlookahead = 2\n")
            .unwrap();
        let source = Source::base(&path).unwrap();
        assert_eq!(source.defaults().motion, MotionKind::Stop, "no kind: stop");
        let continuous = PAPER.with_motion(MotionKind::Continuous);
        let run = |variant: Variant, source: &Source| {
            let text = scenario_text(source, &Job { variant, uavs: 2, seed: 5, tagged: true }).unwrap();
            let table: toml::Table = toml::from_str(&text).unwrap();
            (
                text.lines().next().unwrap().to_owned(),
                table.get("motion").cloned(),
                Scenario::from_toml_str(&text).unwrap(),
            )
        };
        let header = format!(
            "# launch batch: {} with seed 5 and 2 random UAVs (its [[uav]] tables, if any, dropped), policy paper",
            path.display()
        );
        let (first, motion, s) = run(PAPER, &source);
        assert_eq!(first, header, "stop on a stopping base: the text of a batch without --motion");
        assert_eq!(motion, Some(toml::toml! { lookahead = 2 }.into()), "the base's [motion] as it was");
        assert_eq!((s.motion.kind, s.name.as_str()), (MotionKind::Stop, "b-paper-2u-seed5"));
        let (first, motion, s) = run(continuous, &source);
        assert_eq!(first, format!("{header}, continuous motion"));
        assert_eq!(motion, Some(toml::toml! { lookahead = 2 kind = "continuous" }.into()));
        assert_eq!((s.motion.kind, s.motion.lookahead), (MotionKind::Continuous, 2));
        assert_eq!(s.name, "b-paper-continuous-2u-seed5");

        std::fs::write(&path, "[room]\nsize = [6, 5, 3]\n[random]\nuavs = 2\n[motion]\nkind = \"continuous\"\n")
            .unwrap();
        let flowing = Source::base(&path).unwrap();
        assert_eq!(flowing.defaults().motion, MotionKind::Continuous, "the base's kind is the default");
        let (first, _, s) = run(continuous, &flowing);
        assert!(first.ends_with("policy paper"), "the base's own motion is not a change: {first}");
        assert_eq!(s.motion.kind, MotionKind::Continuous);
        let (first, motion, s) = run(PAPER, &flowing);
        assert!(first.ends_with("policy paper, stop motion"), "{first}");
        assert_eq!((motion, s.motion.kind), (Some(toml::toml! { kind = "stop" }.into()), MotionKind::Stop));

        let generated = room([6, 6, 2], 0.1);
        assert_eq!(generated.defaults().motion, MotionKind::Stop);
        let (first, motion, _) = run(PAPER, &generated);
        assert!(first.ends_with("policy paper") && motion.is_none(), "stop: no [motion] table, as before: {first}");
        let (first, motion, s) = run(continuous, &generated);
        assert!(first.ends_with("policy paper, continuous motion"), "{first}");
        assert_eq!((motion, s.motion.kind), (Some(toml::toml! { kind = "continuous" }.into()), MotionKind::Continuous));

        std::fs::write(&path, "[room]\nsize = [6, 5, 3]\n[motion]\nkind = \"smooth\"\n").unwrap();
        let e = format!("{:#}", Source::base(&path).unwrap_err());
        assert!(e.contains("[motion]") && e.contains("smooth"), "{e}");
    }
}
