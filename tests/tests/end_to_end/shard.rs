//! `launch batch --shard I/N` and `launch batch merge` end to end: a small in-process batch run
//! whole and as 3 shards in 3 concurrent processes, the shards merged, and the merged folder
//! compared with the whole batch's byte for byte, the measured fields (wall times, parallel
//! jobs) masked; then every refusal, each naming the problem and writing nothing.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

use anyhow::{ensure, Result};
use swarm_tests::{launch, launch_bin, Guard};

const BATCH_TIMEOUT: Duration = Duration::from_secs(300);
const REFUSAL_TIMEOUT: Duration = Duration::from_secs(30);

/// 2 variants × 2 UAV counts × 3 seeds = 12 runs, in-process, one run at a time per process.
/// Every run keeps its trajectory, so that the shards' can be compared with the whole batch's.
const FLAGS: [&str; 18] = [
    "batch",
    "--room",
    "5,5,2",
    "--density",
    "0.1",
    "--uavs",
    "1,2",
    "--seeds",
    "0..3",
    "--policy",
    "paper,pibt",
    "--engine",
    "inproc",
    "--jobs",
    "1",
    "--keep",
    "all",
    "--quiet",
];
const RUNS: usize = 12;

/// The files a batch writes at the top of --out.
const TABLES: [&str; 6] =
    ["batch.csv", "results.csv", "results.md", "batch.json", "success_vs_uavs.png", "success_vs_uavs.svg"];

/// Starts `launch <args>` in `cwd`.
fn start(cwd: &Path, args: &[&str]) -> Result<Guard> {
    Guard::spawn(&format!("launch {}", args.join(" ")), Command::new(launch_bin()).args(args).current_dir(cwd))
}

fn with(extra: &[&str]) -> Vec<String> {
    FLAGS.iter().chain(extra).map(|s| s.to_string()).collect()
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn finished(o: &Output, what: &str) -> Result<()> {
    ensure!(matches!(o.status.code(), Some(0 | 1)), "{what}: {:?}: {}", o.status, String::from_utf8_lossy(&o.stderr));
    Ok(())
}

/// `text` without the CSV column `column` (no field of these rows holds a comma but `reason`,
/// which comes after the measured columns and holds none in these runs).
fn drop_column(text: &str, column: &str) -> String {
    let index = text.lines().next().unwrap().split(',').position(|c| c == column).expect(column);
    text.lines()
        .map(|line| {
            let mut fields: Vec<&str> = line.split(',').collect();
            fields.remove(index);
            fields.join(",") + "\n"
        })
        .collect()
}

/// A table with what differs between any two runs of one batch masked: the wall times and the
/// number of parallel jobs.
fn masked(name: &str, bytes: &[u8]) -> Vec<u8> {
    let text = || String::from_utf8(bytes.to_vec()).unwrap();
    match name {
        "batch.csv" => drop_column(&text(), "wall_time_s").into_bytes(),
        "results.csv" => drop_column(&text(), "wall_time_mean_s").into_bytes(),
        "results.md" => text()
            .lines()
            .map(|line| match (line.find(" runs in "), line.find(", lockstep.")) {
                (Some(a), Some(b)) if a < b => format!("{} runs in … s with … jobs{}\n", &line[..a], &line[b..]),
                _ => format!("{line}\n"),
            })
            .collect::<String>()
            .into_bytes(),
        "batch.json" => text()
            .lines()
            .map(|line| {
                let key = line.trim_start();
                if ["\"wall_time_s\":", "\"wall_time_mean_s\":", "\"jobs\":"].iter().any(|k| key.starts_with(k)) {
                    format!("{}: …\n", &line[..line.find(':').unwrap()])
                } else {
                    format!("{line}\n")
                }
            })
            .collect::<String>()
            .into_bytes(),
        _ => bytes.to_vec(),
    }
}

/// Every file under `dir`, by path relative to it, with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for entry in std::fs::read_dir(dir).unwrap().map(|e| e.unwrap()) {
            let path = entry.path();
            if path.is_dir() {
                walk(root, &path, out);
            } else {
                out.insert(path.strip_prefix(root).unwrap().to_path_buf(), std::fs::read(&path).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

fn data_rows(csv: &[u8]) -> Vec<String> {
    String::from_utf8_lossy(csv).lines().skip(1).map(str::to_owned).collect()
}

#[test]
fn three_shards_merged_write_the_tables_of_the_whole_batch() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (whole_dir, shards_dir, merged_dir) =
        (dir.path().join("whole"), dir.path().join("shards"), dir.path().join("merged"));
    for d in [&whole_dir, &shards_dir, &merged_dir] {
        std::fs::create_dir(d)?;
    }
    // The whole batch and the merge both write to `batch` in their own folder, so their
    // commands, which the tables begin with, are the same words.
    let whole_args = with(&["--out", "batch"]);
    let mut running = vec![("whole batch".to_owned(), start(&whole_dir, &strs(&whole_args))?)];
    for i in 0..3 {
        let spec = format!("{i}/3");
        let args = with(&["--shard", &spec, "--out", &format!("shard-{i}")]);
        running.push((format!("shard {spec}"), start(&shards_dir, &strs(&args))?));
    }
    for (what, guard) in running {
        finished(&guard.wait(BATCH_TIMEOUT)?, &what)?;
    }
    let whole = whole_dir.join("batch");
    let shards: Vec<PathBuf> = (0..3).map(|i| shards_dir.join(format!("shard-{i}"))).collect();

    // Each shard: a third of the runs, its own tables of them, and its manifest.
    let whole_rows = data_rows(&masked("batch.csv", &std::fs::read(whole.join("batch.csv"))?));
    let mut shard_rows = Vec::new();
    for (i, shard) in shards.iter().enumerate() {
        let rows = data_rows(&masked("batch.csv", &std::fs::read(shard.join("batch.csv"))?));
        assert_eq!(rows.len(), RUNS / 3, "shard {i}/3 runs a third: {rows:?}");
        assert_eq!(std::fs::read_dir(shard.join("runs"))?.count(), RUNS / 3);
        let md = std::fs::read_to_string(shard.join("results.md"))?;
        assert!(md.contains(&format!("--shard {i}/3")), "{md}");
        assert!(md.contains(&format!("**Shard {i}/3** of a batch of {RUNS} runs")), "{md}");
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(shard.join("batch.json"))?)?;
        assert_eq!(json["shard"]["shard"], format!("{i}/3"));
        let manifest: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(shard.join("shard.json"))?)?;
        assert_eq!((manifest["shard"].as_str(), manifest["batch_runs"].as_u64()), (Some(&*format!("{i}/3")), Some(12)));
        assert_eq!(manifest["batch"]["seeds"], "0..3");
        shard_rows.extend(rows);
    }
    shard_rows.sort();
    let mut sorted_whole = whole_rows.clone();
    sorted_whole.sort();
    assert_eq!(shard_rows, sorted_whole, "the shards' rows are the whole batch's, each once");
    assert!(!whole.join("shard.json").exists(), "a whole batch writes no shard.json");

    // Merged, shards given in any order.
    let merge_args: Vec<String> = ["batch", "merge"]
        .iter()
        .map(|s| s.to_string())
        .chain([2, 0, 1].map(|i| shards[i].display().to_string()))
        .chain(["--out".into(), "batch".into(), "--quiet".into()])
        .collect();
    let o = start(&merged_dir, &strs(&merge_args))?.wait(BATCH_TIMEOUT)?;
    finished(&o, "launch batch merge")?;
    let merged = merged_dir.join("batch");
    for name in TABLES {
        let (a, b) = (std::fs::read(whole.join(name))?, std::fs::read(merged.join(name))?);
        assert!(
            masked(name, &a) == masked(name, &b),
            "{name} differs:\n--- whole\n{}\n--- merged\n{}",
            String::from_utf8_lossy(&masked(name, &a)),
            String::from_utf8_lossy(&masked(name, &b))
        );
    }
    let md = std::fs::read_to_string(merged.join("results.md"))?;
    let whole_md = std::fs::read_to_string(whole.join("results.md"))?;
    assert_eq!(md.lines().next(), whole_md.lines().next(), "the same command: the unsharded one");
    assert!(!md.contains("--shard") && !md.contains("Shard"), "{md}");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(merged.join("batch.json"))?)?;
    let jobs = json["jobs"].as_u64().unwrap();
    assert!((1..=3).contains(&jobs), "3 shards of 1 job each ran at most 3 at a time: {jobs}");
    assert!(json["wall_time_s"].as_f64().unwrap() > 0.0);
    assert!(json.get("shard").is_none(), "a merged batch is not a shard");

    // The run folders: the same files as the whole batch's, the deterministic ones byte for byte.
    let (whole_runs, merged_runs) = (snapshot(&whole.join("runs")), snapshot(&merged.join("runs")));
    assert_eq!(whole_runs.keys().collect::<Vec<_>>(), merged_runs.keys().collect::<Vec<_>>());
    let mut compared = 0;
    for (path, bytes) in &whole_runs {
        let name = path.file_name().unwrap().to_string_lossy();
        if ["scenario.toml", "events.csv", "trajectory.csv"].contains(&&*name) {
            assert!(bytes == &merged_runs[path], "{} differs", path.display());
            compared += 1;
        }
    }
    assert_eq!(compared, 3 * RUNS, "every run's scenario.toml, events.csv and trajectory.csv");
    let merge_manifest: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(merged.join("merge.json"))?)?;
    assert_eq!(merge_manifest["shards"].as_array().map(Vec::len), Some(3));

    refusals(dir.path(), &whole, &shards)
}

/// Runs `launch <args>` (from `cwd`), expecting exit 2 and `expected` in its stderr.
fn refused(cwd: &Path, args: &[&str], expected: &str) -> Result<()> {
    let o = start(cwd, args)?.wait(REFUSAL_TIMEOUT)?;
    let stderr = String::from_utf8_lossy(&o.stderr);
    ensure!(o.status.code() == Some(2), "{args:?}: exit {:?}: {stderr}", o.status);
    ensure!(stderr.contains(expected), "{args:?}: expected `{expected}` in: {stderr}");
    Ok(())
}

/// Every bad `--shard` and every bad merge: refused, naming the problem, nothing written.
fn refusals(dir: &Path, whole: &Path, shards: &[PathBuf]) -> Result<()> {
    let before: Vec<_> = shards.iter().chain([&whole.to_path_buf()]).map(|d| snapshot(d)).collect();
    let fresh = dir.join("never-made");
    let fresh_text = fresh.display().to_string();
    for (spec, expected) in [
        ("3/3", "shard 3/3 is out of range: shards are counted from 0, so 3 shards are 0/3, 1/3, 2/3"),
        ("4/3", "shard 4/3 is out of range"),
        ("1/0", "`1/0` has 0 shards"),
        ("a/b", "`a` in `a/b` is not a shard index"),
        ("1", "`1` is not a shard: give I/N"),
        ("0/13", "this batch has 12 runs, so some of 13 shards would run none: split it into at most 12"),
    ] {
        let args = with(&["--shard", spec, "--out", &fresh_text]);
        refused(dir, &strs(&args), expected)?;
        if spec != "0/13" {
            refused(dir, &strs(&args), "--shard <I/N>")?;
        }
        assert!(!fresh.exists(), "--shard {spec} created its --out");
    }

    // Shards of other batches: other seeds, and the same batch split in two.
    let other = dir.join("other-seeds");
    let mut other_args = with(&["--shard", "1/3", "--out", &other.display().to_string()]);
    other_args.iter_mut().filter(|a| *a == "0..3").for_each(|a| *a = "0..4".into());
    let o = launch(&strs(&other_args), BATCH_TIMEOUT)?;
    finished(&o, "the shard of another batch")?;
    let halves = dir.join("half");
    let o = launch(&strs(&with(&["--shard", "1/2", "--out", &halves.display().to_string()])), BATCH_TIMEOUT)?;
    finished(&o, "a shard of a split in two")?;
    let empty = dir.join("empty");
    std::fs::create_dir(&empty)?;
    let foreign = dir.join("foreign");
    std::fs::create_dir(&foreign)?;
    std::fs::write(foreign.join("notes.txt"), "mine")?;

    let p = |d: &Path| d.display().to_string();
    let (s0, s1, s2) = (p(&shards[0]), p(&shards[1]), p(&shards[2]));
    let cases: Vec<(Vec<String>, String, &str)> = vec![
        (
            vec![s0.clone(), s2.clone()],
            fresh_text.clone(),
            "shard 1/3 of 3 is missing: a merge needs every one of 0/3, 1/3, 2/3",
        ),
        (vec![s0.clone(), s1.clone(), s0.clone(), s2.clone()], fresh_text.clone(), "shard 0/3 is given twice"),
        (vec![s0.clone(), p(&other), s2.clone()], fresh_text.clone(), "(shard 1/3) is of a different batch than"),
        (vec![s0.clone(), p(&other), s2.clone()], fresh_text.clone(), "--seeds: 0..3 against 0..4"),
        (vec![s0.clone(), p(&halves)], fresh_text.clone(), "split a batch into different numbers of shards"),
        (
            vec![s0.clone(), s1.clone(), s2.clone(), p(whole)],
            fresh_text.clone(),
            "is not a shard of a batch: it holds a whole batch",
        ),
        (vec![s0.clone(), p(&empty)], fresh_text.clone(), "is not a shard of a batch: it has no shard.json"),
        (vec![p(&dir.join("nowhere"))], fresh_text.clone(), "no such folder"),
        (vec![s0.clone(), s1.clone(), s2.clone()], p(whole), "already holds a batch's results: pass --force"),
        (vec![s0.clone(), s1.clone(), s2.clone()], p(&foreign), "holds no batch"),
        (vec![s0.clone(), s1.clone(), s2.clone()], s1.clone(), "is the folder of"),
    ];
    for (dirs, out, expected) in cases {
        let mut args: Vec<String> = vec!["batch".into(), "merge".into()];
        args.extend(dirs);
        args.extend(["--out".into(), out.clone()]);
        refused(dir, &strs(&args), expected)?;
        if out == s1 {
            // Not even with --force: preparing it would remove the shard being merged.
            args.push("--force".into());
            refused(dir, &strs(&args), expected)?;
        }
        assert!(!fresh.exists(), "{args:?} created its --out");
    }
    refused(dir, &["batch", "merge", "--out", &fresh_text], "<DIR>")?;
    let after: Vec<_> = shards.iter().chain([&whole.to_path_buf()]).map(|d| snapshot(d)).collect();
    assert!(before == after, "a refusal changed a shard or the whole batch");
    assert_eq!(std::fs::read_dir(&foreign)?.count(), 1);
    assert_eq!(std::fs::read_dir(&empty)?.count(), 0);
    Ok(())
}
