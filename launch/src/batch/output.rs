//! The batch's output folder: refusing one that holds something else or an earlier batch
//! (unless `--force`), atomic writes, and what a successful run's folder keeps.

use std::fs;
use std::path::Path;

use anyhow::{bail, Context, Result};
use swarm_common::run_folder::{RECORDING_FILE, TRAJECTORY_FILE};

/// The folder of all runs, inside `--out`.
pub const RUNS_DIR: &str = "runs";
/// A shard's manifest, at the top of its `--out`.
pub const SHARD_FILE: &str = "shard.json";
/// A merged batch's provenance, at the top of the merge's `--out`.
pub const MERGE_FILE: &str = "merge.json";
/// The files a batch writes at the top of `--out`: its tables and plot, and the manifest of a
/// shard (`shard.json`) or of a merge (`merge.json`).
pub const BATCH_FILES: [&str; 8] = [
    "batch.csv",
    "results.csv",
    "results.md",
    "batch.json",
    "success_vs_uavs.png",
    "success_vs_uavs.svg",
    SHARD_FILE,
    MERGE_FILE,
];

/// Checks `--out` before anything is written: it may be missing, empty, or (with `force`) hold
/// an earlier batch. Returns whether it holds an earlier batch, which [`prepare`] then removes.
pub fn check(out: &Path, force: bool) -> Result<bool> {
    if !out.exists() {
        return Ok(false);
    }
    if !out.is_dir() {
        bail!("--out {} is not a folder: choose a new or empty folder", out.display());
    }
    let mut entries: Vec<String> = fs::read_dir(out)
        .with_context(|| format!("--out {}: cannot list the folder", out.display()))?
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .collect();
    if entries.is_empty() {
        return Ok(false);
    }
    entries.sort();
    let is_batch = entries.iter().any(|e| e == RUNS_DIR || BATCH_FILES.contains(&e.as_str()));
    if !is_batch {
        bail!(
            "--out {} is not empty and holds no batch ({} …): choose a new or empty folder",
            out.display(),
            entries[0]
        );
    }
    if !force {
        bail!(
            "--out {} already holds a batch's results: pass --force to replace them, or choose another folder",
            out.display()
        );
    }
    Ok(true)
}

/// Creates `--out` (and `runs/`), checks it is writable and, when `replace`, removes the
/// earlier batch's files and runs. Called only once every input has been checked.
pub fn prepare(out: &Path, replace: bool) -> Result<()> {
    fs::create_dir_all(out).with_context(|| format!("--out {}: cannot create the folder", out.display()))?;
    let probe = out.join(".write-test");
    fs::write(&probe, b"").with_context(|| format!("--out {}: the folder is not writable", out.display()))?;
    fs::remove_file(&probe).ok();
    if replace {
        let runs = out.join(RUNS_DIR);
        if runs.exists() {
            fs::remove_dir_all(&runs).with_context(|| format!("removing the earlier batch's {}", runs.display()))?;
        }
        for name in BATCH_FILES {
            let path = out.join(name);
            if path.exists() {
                fs::remove_file(&path).with_context(|| format!("removing the earlier batch's {}", path.display()))?;
            }
        }
    }
    let runs = out.join(RUNS_DIR);
    fs::create_dir_all(&runs).with_context(|| format!("creating {}", runs.display()))?;
    Ok(())
}

/// What a run's folder keeps once the run has been recorded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Keep {
    /// Everything, for every run.
    All,
    /// Everything for runs that did not succeed; successful runs drop trajectory.csv and
    /// run.mcap and keep the rest (scenario.toml, summary.json, events.csv, logs/, launch.log):
    /// replaying the scenario in lockstep writes the same trajectory.csv again, bit for bit.
    Failed,
    /// No run keeps trajectory.csv or run.mcap, not even one that did not succeed (replay its
    /// scenario.toml to get them): for large batches, where a failed run of 80 UAVs leaves
    /// hundreds of megabytes. In-process, no run writes them at all.
    None,
}

/// The bulky files of a run's folder: the paper scenario (seed 7) writes 23 MB of
/// trajectory.csv and 24 MB of run.mcap, and about 2 kB of logs.
const BULKY_FILES: [&str; 2] = [TRAJECTORY_FILE, RECORDING_FILE];

/// Drops the bulky files of a successful run's folder: its trajectory and its recording.
pub fn slim(run_dir: &Path) -> Result<()> {
    for name in BULKY_FILES {
        let path = run_dir.join(name);
        if path.exists() {
            fs::remove_file(&path).with_context(|| format!("removing {}", path.display()))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_folders_are_refused_unless_new_empty_or_a_forced_batch() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("b");
        assert!(!check(&out, false).unwrap(), "missing is fine");
        fs::create_dir(&out).unwrap();
        assert!(!check(&out, false).unwrap(), "empty is fine");
        fs::write(out.join("notes.txt"), "mine").unwrap();
        let e = check(&out, true).unwrap_err().to_string();
        assert!(e.contains("holds no batch") && e.contains("notes.txt"), "{e}");
        fs::remove_file(out.join("notes.txt")).unwrap();
        fs::write(out.join("results.md"), "old").unwrap();
        assert!(check(&out, false).unwrap_err().to_string().contains("--force"));
        assert!(check(&out, true).unwrap());
        prepare(&out, true).unwrap();
        assert!(!out.join("results.md").exists() && out.join(RUNS_DIR).is_dir());
        let file = dir.path().join("f");
        fs::write(&file, "").unwrap();
        assert!(check(&file, false).unwrap_err().to_string().contains("not a folder"));
        assert!(prepare(&file.join("sub"), false).unwrap_err().to_string().contains("cannot create"));
    }
}
