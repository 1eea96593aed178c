//! `launch batch` end to end: real `launch run` processes over real zenoh sessions, the tables
//! checked against the runs' own summaries, failed runs' folders kept, bad input refused with
//! every existing file left as it was.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use swarm_common::run_folder::{FlownPath, SCENARIO_FILE, SUMMARY_FILE, TRAJECTORY_FILE, TRAJECTORY_PARTIAL_FILE};
use swarm_common::scenario::Scenario;
use swarm_tests::{launch, processes_mentioning, scenario, summary, trajectory, Guard};

const BATCH_TIMEOUT: Duration = Duration::from_secs(300);

/// One CSV row, by column name.
type Row = BTreeMap<String, String>;

/// A CSV file's rows. Fields are split at commas outside quotes, and a quoted field (batch.csv's
/// `reason` may hold commas and quotes) is unquoted (RFC 4180; no field of these files holds a
/// line break).
fn csv(path: &Path) -> Result<Vec<Row>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header = fields(lines.next().context("empty csv")?);
    lines
        .map(|line| {
            let fields = fields(line);
            assert_eq!(fields.len(), header.len(), "{}: {line}", path.display());
            Ok(header.iter().cloned().zip(fields).collect())
        })
        .collect()
}

/// The fields of one CSV line.
fn fields(line: &str) -> Vec<String> {
    let (mut fields, mut field, mut quoted) = (Vec::new(), String::new(), false);
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => fields.push(std::mem::take(&mut field)),
            (c, _) => field.push(c),
        }
    }
    fields.push(field);
    fields
}

/// The statuses results.csv counts, in its column order; their shares add up to 1.
const OUTCOMES: [&str; 7] = ["success", "deadlock", "collision", "timeout", "aborted", "livelock", "error"];

fn num(row: &Row, key: &str) -> f64 {
    row[key].parse().unwrap_or_else(|_| panic!("{key} = `{}` is not a number", row[key]))
}

/// Every file under `dir` with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for entry in std::fs::read_dir(dir).unwrap().map(|e| e.unwrap()) {
            let path = entry.path();
            if path.is_dir() {
                walk(&path, out);
            } else {
                out.insert(path.clone(), std::fs::read(&path).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, &mut out);
    out
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_small_batch_writes_one_row_per_run_and_per_uav_count() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("batch");
    let o = launch(
        &[
            "batch",
            "--room",
            "5,5,2",
            "--density",
            "0.1",
            "--uavs",
            "2,1",
            "--seeds",
            "0..3",
            "--jobs",
            "2",
            "--out",
            s(&out),
            "--quiet",
        ],
        BATCH_TIMEOUT,
    )?;
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(matches!(o.status.code(), Some(0 | 1)), "{:?}: {stderr}", o.status);

    let runs = csv(&out.join("batch.csv"))?;
    let keys: Vec<(u32, u64)> = runs.iter().map(|r| (r["uavs"].parse().unwrap(), r["seed"].parse().unwrap())).collect();
    assert_eq!(keys, vec![(1, 0), (1, 1), (1, 2), (2, 0), (2, 1), (2, 2)], "one row per run, by UAV count then seed");
    // One variant: the paper's, and the folders keep the names they had before variants.
    assert!(runs.iter().all(|r| r["policy"] == "paper" && r["guarantee"].is_empty()), "{runs:?}");
    assert!(runs.iter().all(|r| r["folder"] == format!("runs/{}u-seed{}", r["uavs"], r["seed"])), "{runs:?}");
    let all_succeeded = runs.iter().all(|r| r["status"] == "success");
    assert_eq!(o.status.code(), Some(if all_succeeded { 0 } else { 1 }));
    for r in &runs {
        let folder = out.join(&r["folder"]);
        // The folder holds what is needed to replay the run: its scenario, with this seed and count.
        let scenario = Scenario::load(&folder.join(SCENARIO_FILE))?;
        assert_eq!(
            (scenario.uav_count().to_string(), scenario.seed.to_string()),
            (r["uavs"].clone(), r["seed"].clone())
        );
        assert_eq!(scenario.room.size, [5, 5, 2]);
        let sum = summary(&folder)?;
        assert_eq!(sum.status.as_str(), r["status"]);
        assert_eq!(r["waits"], sum.uavs.iter().map(|u| u.waits).sum::<u32>().to_string());
        assert_eq!(r["temporary_goals"], sum.uavs.iter().map(|u| u.temporary_goals).sum::<u32>().to_string());
        assert_eq!(num(r, "sum_grid_path_m"), sum.uavs.iter().map(|u| u.moves).sum::<u32>() as f64);
        if r["status"] == "success" {
            let last = sum.uavs.iter().filter_map(|u| u.arrival_time_s).fold(0.0, f64::max);
            assert_eq!(num(r, "makespan_s"), last);
            // A UAV occupies a cell within arrive_tol = 0.05 m of its centre, so between two 1 m
            // cells it flies at least 0.9 m; and it flies no detours.
            let (flown, grid) = (num(r, "sum_path_length_m"), num(r, "sum_grid_path_m"));
            assert!(flown >= 0.9 * grid && flown <= 1.5 * grid + 1.0, "{r:?}");
            assert!(!folder.join(TRAJECTORY_FILE).exists(), "a successful run drops its trajectory");
        } else {
            assert!(folder.join(TRAJECTORY_FILE).exists(), "a failed run keeps its trajectory: {r:?}");
        }
    }

    let results = csv(&out.join("results.csv"))?;
    assert_eq!(results.iter().map(|r| r["uavs"].as_str()).collect::<Vec<_>>(), ["1", "2"]);
    for g in &results {
        assert_eq!((g["policy"].as_str(), g["runs"].as_str()), ("paper", "3"));
        let counted: f64 = OUTCOMES.iter().map(|k| num(g, k)).sum();
        assert_eq!(counted, 3.0, "{g:?}");
        let rates: f64 = OUTCOMES.iter().map(|k| num(g, &format!("{k}_rate"))).sum();
        assert!((rates - 1.0).abs() < 1e-3, "rates add up to 1: {rates}");
        let successes = runs.iter().filter(|r| r["uavs"] == g["uavs"] && r["status"] == "success").count();
        assert_eq!(num(g, "success"), successes as f64);
    }
    let md = std::fs::read_to_string(out.join("results.md"))?;
    assert!(md.contains("--seeds 0..3") && md.contains("0..3 (3 seeds)"), "{md}");
    for n in [1, 2] {
        assert_eq!(md.lines().filter(|l| l.starts_with(&format!("| {n} | 3 | "))).count(), 1, "{md}");
    }
    for ext in ["png", "svg"] {
        let plot = out.join(format!("success_vs_uavs.{ext}"));
        assert!(std::fs::metadata(&plot).map(|m| m.len() > 1000).unwrap_or(false), "{} is drawn", plot.display());
    }
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("batch.json"))?)?;
    assert_eq!(json["runs"].as_array().unwrap().len(), 6);
    assert_eq!(processes_mentioning(s(&out)), Vec::<u32>::new(), "no process is left behind");
    Ok(())
}

/// A base file whose runs cannot finish in time: every run is a timeout.
fn short_base(dir: &Path) -> Result<PathBuf> {
    let text = std::fs::read_to_string(scenario("paper.toml"))? + "\n[sim]\nmax_time = 1.0\n";
    let path = dir.join("short.toml");
    std::fs::write(&path, text)?;
    Ok(path)
}

#[test]
fn failed_runs_keep_their_folders_and_bad_input_leaves_every_file_intact() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let base = short_base(dir.path())?;
    let out = dir.path().join("batch");
    let o = launch(&["batch", "--base", s(&base), "--uavs", "2", "--seeds", "0..2", "--out", s(&out)], BATCH_TIMEOUT)?;
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let runs = csv(&out.join("batch.csv"))?;
    assert_eq!(runs.len(), 2);
    for r in &runs {
        assert_eq!(r["status"], "timeout", "{r:?}");
        assert_eq!(r["makespan_s"], "", "no makespan without every arrival");
        let folder = out.join(&r["folder"]);
        for kept in [SCENARIO_FILE, SUMMARY_FILE, TRAJECTORY_FILE, "logs/world.log", "launch.log"] {
            assert!(folder.join(kept).exists(), "{} keeps {kept}", folder.display());
        }
        let replay = Scenario::load(&folder.join(SCENARIO_FILE))?;
        assert_eq!((replay.sim.max_time, replay.obstacle_boxes.len()), (1.0, 2), "the base's room and parameters");
    }
    let results = csv(&out.join("results.csv"))?;
    assert_eq!((results[0]["timeout_rate"].as_str(), results[0]["success_rate"].as_str()), ("1.0000", "0.0000"));
    let md = std::fs::read_to_string(out.join("results.md"))?;
    assert!(md.contains("Runs that did not succeed (2)") && md.contains("runs/2u-seed1"), "{md}");

    let before = snapshot(&out);
    let foreign = dir.path().join("foreign");
    std::fs::create_dir(&foreign)?;
    std::fs::write(foreign.join("notes.txt"), "mine")?;
    let file = dir.path().join("a-file");
    std::fs::write(&file, "")?;
    let under_file = file.join("out");
    let missing = dir.path().join("missing.toml");
    let (b, o) = (s(&base), s(&out));
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--base", b, "--uavs", "2", "--seeds", "5..5", "--out", o], "empty"),
        (vec!["--base", b, "--uavs", "2", "--seeds", "9..3", "--out", o], "reversed"),
        (vec!["--base", b, "--uavs", "0", "--seeds", "0..2", "--out", o], "at least 1"),
        (vec!["--base", b, "--uavs", "2,2", "--seeds", "0..2", "--out", o], "twice"),
        (vec!["--base", b, "--uavs", "2000", "--seeds", "0..2", "--out", o], "random.uavs"),
        (vec!["--room", "2,2,1", "--uavs", "3", "--seeds", "0..2", "--out", o], "3 UAVs need 6"),
        (vec!["--room", "6,6,2", "--density", "1.5", "--uavs", "2", "--seeds", "0..2", "--out", o], "[0, 1)"),
        (vec!["--base", b, "--policy", "greedy", "--uavs", "2", "--seeds", "0..2", "--out", o], "`paper`"),
        (vec!["--base", s(&missing), "--uavs", "2", "--seeds", "0..2", "--out", o], "cannot read"),
        (vec!["--base", b, "--uavs", "2", "--seeds", "0..2", "--out", o], "--force"),
        (vec!["--base", b, "--uavs", "2", "--seeds", "0..2", "--out", s(&foreign)], "holds no batch"),
        (vec!["--base", b, "--uavs", "2", "--seeds", "0..2", "--out", s(&under_file)], "cannot create"),
    ];
    for (args, expected) in cases {
        let mut all = vec!["batch"];
        all.extend(&args);
        let r = launch(&all, Duration::from_secs(30))?;
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: expected `{expected}` in: {stderr}");
        assert_eq!(snapshot(&out), before, "{args:?} changed the earlier batch");
    }
    assert_eq!(std::fs::read_to_string(foreign.join("notes.txt"))?, "mine");
    assert_eq!(std::fs::read_dir(&foreign)?.count(), 1);
    let fresh = dir.path().join("never-made");
    let r =
        launch(&["batch", "--base", b, "--uavs", "2", "--seeds", "3..3", "--out", s(&fresh)], Duration::from_secs(30))?;
    assert_eq!(r.status.code(), Some(2));
    assert!(!fresh.exists(), "bad input creates no folder");

    // --force replaces the earlier batch whole: its other runs go too.
    let r = launch(
        &["batch", "--base", b, "--uavs", "2", "--seeds", "1", "--out", o, "--force", "--quiet"],
        BATCH_TIMEOUT,
    )?;
    assert_eq!(r.status.code(), Some(1), "{}", String::from_utf8_lossy(&r.stderr));
    let runs = csv(&out.join("batch.csv"))?;
    assert_eq!(runs.iter().map(|r| r["seed"].as_str()).collect::<Vec<_>>(), ["1"]);
    assert!(!out.join("runs/2u-seed0").exists());
    Ok(())
}

/// In-process screening writes trajectory.csv only where the folder keeps it: a successful run
/// writes none, a failed one is run again with it, and that file gives the summary's distance.
#[test]
fn an_in_process_batch_writes_the_trajectory_of_the_runs_that_keep_it() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (ok, failed) = (dir.path().join("ok"), dir.path().join("failed"));
    let args = ["--room", "5,5,2", "--uavs", "1", "--seeds", "0..2", "--engine", "inproc", "--quiet", "--out"];
    let o = launch(&[&["batch"][..], &args, &[s(&ok)]].concat(), BATCH_TIMEOUT)?;
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    for r in &csv(&ok.join("batch.csv"))? {
        let folder = ok.join(&r["folder"]);
        assert_eq!(r["status"], "success", "{r:?}");
        assert!(!folder.join(TRAJECTORY_FILE).exists() && !folder.join(TRAJECTORY_PARTIAL_FILE).exists());
        assert_eq!(r["sum_path_length_m"], format!("{:.3}", summary(&folder)?.flown_m));
    }

    let base = short_base(dir.path())?;
    let args = ["batch", "--base", s(&base), "--uavs", "2", "--seeds", "0..2", "--engine", "inproc", "--out"];
    let o = launch(&[&args[..], &[s(&failed)]].concat(), BATCH_TIMEOUT)?;
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    for r in &csv(&failed.join("batch.csv"))? {
        assert_eq!(r["status"], "timeout", "{r:?}");
        let folder = failed.join(&r["folder"]);
        let (sum, rows) = (summary(&folder)?, trajectory(&folder)?);
        assert_eq!(rows.len() as u64, (sum.ticks + 1) * 2, "the whole trajectory: {}", folder.display());
        let mut flown = FlownPath::default();
        flown.add(&rows);
        assert_eq!(sum.flown_m.to_bits(), flown.total().to_bits());
        assert_eq!(r["sum_path_length_m"], format!("{:.3}", flown.total()));
    }

    // `--keep none`: the same failed runs, and no folder keeps (or ever wrote) a trajectory.
    let none = dir.path().join("none");
    let args = ["batch", "--base", s(&base), "--uavs", "2", "--seeds", "0..2", "--engine", "inproc", "--keep", "none"];
    let o = launch(&[&args[..], &["--out", s(&none)]].concat(), BATCH_TIMEOUT)?;
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    for r in &csv(&none.join("batch.csv"))? {
        assert_eq!(r["status"], "timeout", "{r:?}");
        let folder = none.join(&r["folder"]);
        assert!(!folder.join(TRAJECTORY_FILE).exists() && !folder.join(TRAJECTORY_PARTIAL_FILE).exists());
        assert!(summary(&folder)?.flown_m > 0.0);
    }
    Ok(())
}

/// `--policy paper,pibt --temporary-goal goal,position` on the same seeds: three variants
/// (paper, paper-position, pibt), each run in a folder named after its variant, with a row per
/// run in batch.csv and a row per variant in results.csv. Whether the runs succeed is the
/// policies' business; this checks the batch's structure.
#[test]
fn a_batch_of_several_policies_runs_each_variant_on_the_same_seeds() -> Result<()> {
    let dir = tempfile::tempdir()?;
    // goal_swap's small room, its two [[uav]] tables replaced by 2 random UAVs; a short limit so
    // that a run that cannot finish ends soon.
    let base = dir.path().join("goal_swap.toml");
    std::fs::write(&base, std::fs::read_to_string(scenario("goal_swap.toml"))? + "\n[sim]\nmax_time = 120.0\n")?;
    let out = dir.path().join("batch");
    let o = launch(
        &[
            "batch",
            "--base",
            s(&base),
            "--uavs",
            "2",
            "--seeds",
            "0..2",
            "--policy",
            "paper,pibt",
            "--temporary-goal",
            "goal,position",
            "--engine",
            "inproc",
            "--out",
            s(&out),
        ],
        BATCH_TIMEOUT,
    )?;
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(matches!(o.status.code(), Some(0 | 1)), "{:?}: {stderr}", o.status);
    assert!(
        stderr.contains("3 variants (paper, paper-position, pibt) × 1 UAV count × 2 seeds"),
        "the progress names the variants: {stderr}"
    );

    let variants = ["paper", "paper-position", "pibt"];
    let runs = csv(&out.join("batch.csv"))?;
    let keys: Vec<(&str, &str, &str)> =
        runs.iter().map(|r| (r["policy"].as_str(), r["uavs"].as_str(), r["seed"].as_str())).collect();
    let expected: Vec<(&str, &str, &str)> = variants.iter().flat_map(|&v| [(v, "2", "0"), (v, "2", "1")]).collect();
    assert_eq!(keys, expected, "one row per run, by variant, then seed");
    let header = std::fs::read_to_string(out.join("batch.csv"))?;
    assert!(header.starts_with("uavs,policy,seed,status,"), "the policy column follows uavs");
    for r in &runs {
        let folder = format!("runs/{}-2u-seed{}", r["policy"], r["seed"]);
        assert_eq!(r["folder"], folder, "{r:?}");
        let dir = out.join(&folder);
        let scenario = Scenario::load(&dir.join(SCENARIO_FILE))?;
        let (kind, reading) = (scenario.policy.kind, scenario.policy.temporary_goal);
        let kind_word = serde_json::to_value(kind)?;
        assert_eq!(kind_word, if r["policy"] == "pibt" { "pibt" } else { "paper" }, "{folder}");
        if r["policy"].starts_with("paper") {
            let reading_word = if r["policy"] == "paper" { "goal" } else { "position" };
            assert_eq!(reading.as_str(), reading_word, "{folder}");
        }
        // The same seed gives every variant the same scenario but for its [policy].
        let paper = Scenario::load(&out.join(format!("runs/paper-2u-seed{}", r["seed"])).join(SCENARIO_FILE))?;
        assert_eq!((&scenario.uavs, &scenario.obstacles), (&paper.uavs, &paper.obstacles), "{folder}");
        let sum = summary(&dir)?;
        assert_eq!(sum.status.as_str(), r["status"], "{folder}");
        assert_eq!(sum.policy.kind, kind, "{folder}");
        let guarantee = match sum.policy.guarantee.map(|g| g.applies) {
            Some(true) => "applies",
            Some(false) => "does not apply",
            None => "",
        };
        assert_eq!(r["guarantee"], guarantee, "{folder}");
    }
    let on_disk: Vec<String> = {
        let mut names: Vec<String> = std::fs::read_dir(out.join("runs"))?
            .map(|e| Ok(e?.file_name().to_string_lossy().into_owned()))
            .collect::<Result<_>>()?;
        names.sort();
        names
    };
    assert_eq!(
        on_disk,
        [
            "paper-2u-seed0",
            "paper-2u-seed1",
            "paper-position-2u-seed0",
            "paper-position-2u-seed1",
            "pibt-2u-seed0",
            "pibt-2u-seed1"
        ]
    );

    let results = csv(&out.join("results.csv"))?;
    assert_eq!(results.iter().map(|g| g["policy"].as_str()).collect::<Vec<_>>(), variants, "a row per variant");
    for g in &results {
        assert_eq!((g["uavs"].as_str(), g["runs"].as_str()), ("2", "2"), "{g:?}");
        let counted: f64 = OUTCOMES.iter().map(|k| num(g, k)).sum();
        assert_eq!(counted, 2.0, "{g:?}");
        let successes = runs.iter().filter(|r| r["policy"] == g["policy"] && r["status"] == "success").count();
        assert_eq!(num(g, "success"), successes as f64, "{g:?}");
    }
    let md = std::fs::read_to_string(out.join("results.md"))?;
    assert!(md.contains("variants paper, paper-position, pibt, each on the same seeds"), "{md}");
    for v in variants {
        assert_eq!(md.lines().filter(|l| l.starts_with(&format!("| {v} | 2 | 2 | "))).count(), 1, "{md}");
    }
    assert!(
        md.contains("Makespan on the seeds every variant solved") && md.contains("| UAVs | seeds | paper |"),
        "{md}"
    );
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("batch.json"))?)?;
    assert_eq!(json["groups"].as_array().map(Vec::len), Some(3));
    assert_eq!(json["runs"].as_array().map(Vec::len), Some(6));
    for ext in ["png", "svg"] {
        assert!(out.join(format!("success_vs_uavs.{ext}")).exists());
    }

    // Runs that cannot finish: the line for each names its variant, and so does results.md.
    let short = dir.path().join("short");
    std::fs::write(&base, std::fs::read_to_string(scenario("goal_swap.toml"))? + "\n[sim]\nmax_time = 1.0\n")?;
    let args = ["batch", "--base", s(&base), "--uavs", "2", "--seeds", "0", "--policy", "paper,pibt", "--engine"];
    let o = launch(&[&args[..], &["inproc", "--out", s(&short)]].concat(), BATCH_TIMEOUT)?;
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    let md = std::fs::read_to_string(short.join("results.md"))?;
    for v in ["paper", "pibt"] {
        let line = format!("{v}, 2 UAVs, seed 0: timeout");
        assert!(stderr.contains(&line), "expected `{line}` in: {stderr}");
        assert!(md.contains(&format!("- {line}")) && md.contains(&format!("(`runs/{v}-2u-seed0`)")), "{md}");
    }
    Ok(())
}

#[test]
fn an_interrupted_batch_writes_the_tables_of_the_runs_it_finished() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("batch");
    let paper = scenario("paper.toml");
    let guard = Guard::launch(
        "launch batch",
        &["batch", "--base", s(&paper), "--uavs", "5", "--seeds", "0..4", "--jobs", "1", "--out", s(&out), "--quiet"],
    )?;
    let deadline = Instant::now() + Duration::from_secs(60);
    while !out.join("runs/5u-seed0/trajectory.csv.partial").exists() {
        assert!(Instant::now() < deadline, "the first run never started its clock");
        std::thread::sleep(Duration::from_millis(10));
    }
    // SAFETY: kill(2) on the pid of a child this test owns.
    unsafe {
        libc::kill(guard.child.id() as libc::pid_t, libc::SIGINT);
    }
    let o = guard.wait(Duration::from_secs(60))?;
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let runs = csv(&out.join("batch.csv"))?;
    assert_eq!(runs.len(), 1, "no run starts after the interrupt: {runs:?}");
    assert_eq!(runs[0]["status"], "interrupted");
    let md = std::fs::read_to_string(out.join("results.md"))?;
    assert!(md.contains("**Interrupted**: 0 of 4 runs finished"), "{md}");
    assert!(!out.join("runs/5u-seed1").exists());
    assert_eq!(processes_mentioning(s(&out)), Vec::<u32>::new(), "no process is left behind");
    Ok(())
}

/// `--motion stop,continuous` runs every seed once per motion: a folder, a batch.csv row (its
/// `motion` column) and a results row per variant, a curve each in the plot. Without the flag a
/// batch flies the base file's motion and writes the scenarios it wrote before the flag existed.
#[test]
fn a_batch_of_two_motions_runs_each_on_the_same_seeds() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let base = dir.path().join("goal_swap.toml");
    std::fs::write(&base, std::fs::read_to_string(scenario("goal_swap.toml"))? + "\n[sim]\nmax_time = 120.0\n")?;
    let out = dir.path().join("batch");
    let args = ["batch", "--base", s(&base), "--uavs", "2", "--seeds", "0..2", "--engine", "inproc", "--quiet"];
    let o = launch(&[&args[..], &["--motion", "stop,continuous", "--out", s(&out)]].concat(), BATCH_TIMEOUT)?;
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", String::from_utf8_lossy(&o.stderr));

    let runs = csv(&out.join("batch.csv"))?;
    let keys: Vec<(&str, &str, &str)> =
        runs.iter().map(|r| (r["policy"].as_str(), r["motion"].as_str(), r["seed"].as_str())).collect();
    let expected = [
        ("paper", "stop", "0"),
        ("paper", "stop", "1"),
        ("paper-continuous", "continuous", "0"),
        ("paper-continuous", "continuous", "1"),
    ];
    assert_eq!(keys, expected, "one row per run, by variant, then seed");
    let header = std::fs::read_to_string(out.join("batch.csv"))?;
    assert!(
        header
            .lines()
            .next()
            .unwrap()
            .ends_with(",guarantee,motion,containment_violations,max_excursion_m,tracking_error_p99_m"),
        "the motion column, then the containment check's"
    );
    for r in &runs {
        let folder = out.join(&r["folder"]);
        assert_eq!(r["folder"], format!("runs/{}-2u-seed{}", r["policy"], r["seed"]));
        let flown = Scenario::load(&folder.join(SCENARIO_FILE))?;
        assert_eq!(flown.motion.kind.as_str(), r["motion"], "{}", r["folder"]);
        let stop = Scenario::load(&out.join(format!("runs/paper-2u-seed{}", r["seed"])).join(SCENARIO_FILE))?;
        assert_eq!(
            (&flown.uavs, &flown.obstacles),
            (&stop.uavs, &stop.obstacles),
            "the same scenario but for [motion]"
        );
        let s = summary(&folder)?;
        assert_eq!(s.status.as_str(), r["status"]);
        assert_eq!(r["containment_violations"], "0", "{}: every sphere inside its held cells", r["folder"]);
        let p99 = s.uavs.iter().filter_map(|u| u.tracking_error_m.map(|t| t.p99)).fold(0.0, f64::max);
        assert_eq!(r["tracking_error_p99_m"].parse::<f64>()?, p99, "{}: the largest p99", r["folder"]);
    }
    let results = csv(&out.join("results.csv"))?;
    assert_eq!(results.iter().map(|g| g["policy"].as_str()).collect::<Vec<_>>(), ["paper", "paper-continuous"]);
    let md = std::fs::read_to_string(out.join("results.md"))?;
    assert!(md.contains("variants paper, paper-continuous, each on the same seeds"), "{md}");
    let svg = std::fs::read_to_string(out.join("success_vs_uavs.svg"))?;
    let texts: Vec<&str> =
        svg.split("<text").skip(1).filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim())).collect();
    for name in ["paper", "paper-continuous"] {
        assert!(texts.contains(&name), "the legend names {name}: {texts:?}");
    }

    // Without --motion: the base file's (stop), and the scenarios a batch wrote before the flag.
    let plain = dir.path().join("plain");
    let o = launch(&[&args[..], &["--out", s(&plain)]].concat(), BATCH_TIMEOUT)?;
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", String::from_utf8_lossy(&o.stderr));
    let runs = csv(&plain.join("batch.csv"))?;
    assert!(runs.iter().all(|r| r["policy"] == "paper" && r["motion"] == "stop"), "{runs:?}");
    for r in &runs {
        let text = std::fs::read_to_string(plain.join(&r["folder"]).join(SCENARIO_FILE))?;
        assert!(!text.contains("motion"), "{text}");
        let stop = std::fs::read_to_string(out.join(format!("runs/paper-2u-seed{}", r["seed"])).join(SCENARIO_FILE))?;
        let renamed = stop.replace(&format!("paper-2u-seed{}", r["seed"]), &format!("2u-seed{}", r["seed"]));
        assert_eq!(text, renamed, "stop with --motion is the text without it, but for the run's name");
    }
    Ok(())
}
