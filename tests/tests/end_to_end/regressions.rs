//! Rooms a batch in docs/batch/ once lost, run again through the command that made them
//! (`launch batch` on generated 10 × 10 × 4 rooms with 15 % obstacle cells, in process): each
//! must now succeed, with no collision and no sphere outside its cells.

use std::time::Duration;

use anyhow::{ensure, Result};
use swarm_common::summary::Status;
use swarm_tests::{launch, summary};

const TIMEOUT: Duration = Duration::from_secs(300);

/// A dense room of a recorded batch: UAVs, seed, policy, motion, and what ended it then.
struct Lost {
    uavs: u32,
    seed: u64,
    policy: &'static str,
    motion: &'static str,
    then: &'static str,
}

/// Plain PIBT in continuous motion: a pushed UAV gave its push up while the one it pushed was
/// still leaving the cell (its sphere in the cell, the cell in its trail), and the third UAV
/// of the chain flew back into it, again and again.
const TRAIL_PUSHES: [Lost; 3] = [
    Lost { uavs: 60, seed: 15, policy: "pibt", motion: "continuous", then: "livelock: UAVs 18 keep moving" },
    Lost { uavs: 60, seed: 24, policy: "pibt", motion: "continuous", then: "livelock: UAVs 6 keep moving" },
    Lost { uavs: 40, seed: 8, policy: "pibt", motion: "continuous", then: "livelock: UAVs 5, 33 keep moving" },
];

fn run_all(lost: &[Lost]) -> Result<()> {
    let dir = tempfile::tempdir()?;
    for l in lost {
        let out = dir.path().join(format!("{}-{}-{}u-seed{}", l.policy, l.motion, l.uavs, l.seed));
        let (uavs, seed) = (l.uavs.to_string(), l.seed.to_string());
        let args = [
            "batch",
            "--room",
            "10,10,4",
            "--density",
            "0.15",
            "--uavs",
            &uavs,
            "--seeds",
            &seed,
            "--policy",
            l.policy,
            "--motion",
            l.motion,
            "--engine",
            "inproc",
            "--jobs",
            "1",
            "--keep",
            "failed",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ];
        let output = launch(&args, TIMEOUT)?;
        let name = format!("{} {} motion, {} UAVs, seed {} (then: {})", l.policy, l.motion, l.uavs, l.seed, l.then);
        let stderr = String::from_utf8_lossy(&output.stderr);
        let s = summary(&out.join("runs").join(format!("{}u-seed{}", l.uavs, l.seed)))
            .map_err(|e| anyhow::anyhow!("{name}: no summary ({e}); launch said: {stderr}"))?;
        ensure!(s.status == Status::Success, "{name}: {} ({})", s.status, s.reason);
        ensure!(output.status.success(), "{name}: {stderr}");
        ensure!(s.collisions.is_empty(), "{name}: {:?}", s.collisions);
        ensure!(s.containment.violations == 0, "{name}: {:?}", s.containment);
    }
    Ok(())
}

#[test]
fn dense_rooms_lost_to_a_push_given_up_while_its_cell_was_being_left_now_succeed() -> Result<()> {
    run_all(&TRAIL_PUSHES)
}
