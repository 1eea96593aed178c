//! Rooms a batch in docs/batch/ once lost, run again through the command that made them
//! (`launch batch` on generated 10 × 10 × 4 rooms with 15 % obstacle cells, in process): each
//! must now succeed, with no collision and no sphere outside its cells.

use std::time::Duration;

use anyhow::{ensure, Result};
use swarm_common::summary::Status;
use swarm_tests::{launch, summary};

const TIMEOUT: Duration = Duration::from_secs(300);

/// A dense room of a recorded batch: UAVs, seed, the policy and motion it must now succeed
/// with, and how the run the batch recorded ended.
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
    Lost { uavs: 60, seed: 15, policy: "pibt", motion: "continuous", then: "livelock" },
    Lost { uavs: 60, seed: 24, policy: "pibt", motion: "continuous", then: "livelock" },
    Lost { uavs: 40, seed: 8, policy: "pibt", motion: "continuous", then: "livelock" },
];

/// Plain PIBT in stop motion, docs/batch/policies/dense-40-80: two UAVs taking turns on
/// neighbouring goals, or a UAV pushing another into a dead end; `pibt_swap` passes them.
const PIBT_LOST_AT_60_AND_80: [Lost; 5] = [
    Lost { uavs: 60, seed: 16, policy: "pibt_swap", motion: "stop", then: "pibt: livelock" },
    Lost { uavs: 80, seed: 12, policy: "pibt_swap", motion: "stop", then: "pibt: livelock" },
    Lost { uavs: 80, seed: 13, policy: "pibt_swap", motion: "stop", then: "pibt: livelock" },
    Lost { uavs: 80, seed: 16, policy: "pibt_swap", motion: "stop", then: "pibt: livelock" },
    Lost { uavs: 80, seed: 28, policy: "pibt_swap", motion: "stop", then: "pibt: deadlock" },
];

/// The same, docs/batch/policies/dense-80-pibt (seeds 30–129), all but the two that
/// `pibt_swap` still loses (52 and 124: two goals in a dead end reached in the wrong order).
const PIBT_LOST_AT_80: [Lost; 6] = [
    Lost { uavs: 80, seed: 30, policy: "pibt_swap", motion: "stop", then: "pibt: livelock" },
    Lost { uavs: 80, seed: 88, policy: "pibt_swap", motion: "stop", then: "pibt: deadlock" },
    Lost { uavs: 80, seed: 89, policy: "pibt_swap", motion: "stop", then: "pibt: livelock" },
    Lost { uavs: 80, seed: 95, policy: "pibt_swap", motion: "stop", then: "pibt: livelock" },
    Lost { uavs: 80, seed: 99, policy: "pibt_swap", motion: "stop", then: "pibt: livelock" },
    Lost { uavs: 80, seed: 113, policy: "pibt_swap", motion: "stop", then: "pibt: deadlock" },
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

#[test]
fn dense_rooms_plain_pibt_lost_at_60_and_80_uavs_succeed_under_pibt_swap() -> Result<()> {
    run_all(&PIBT_LOST_AT_60_AND_80)
}

#[test]
fn dense_rooms_plain_pibt_lost_in_the_hundred_seeds_at_80_uavs_succeed_under_pibt_swap() -> Result<()> {
    run_all(&PIBT_LOST_AT_80)
}
