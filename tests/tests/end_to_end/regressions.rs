//! Rooms a batch in docs/batch/ once lost, run again through the command that made them
//! (`launch batch` on generated 10 × 10 × 4 rooms with 15 % obstacle cells, in process): each
//! must now succeed, with no collision and no sphere outside its cells.

use std::time::Duration;

use anyhow::{ensure, Result};
use swarm_common::summary::Status;
use swarm_tests::{launch, summary};

const TIMEOUT: Duration = Duration::from_secs(600);

/// A dense room of a recorded batch: UAVs, seed, and how the run the batch recorded ended.
struct Lost {
    uavs: u32,
    seed: u64,
    then: &'static str,
}

const fn lost(uavs: u32, seed: u64, then: &'static str) -> Lost {
    Lost { uavs, seed, then }
}

/// Plain PIBT in continuous motion: a pushed UAV gave its push up while the one it pushed was
/// still leaving the cell (its sphere in the cell, the cell in its trail), and the third UAV
/// of the chain flew back into it, again and again. They must succeed under `pibt`.
const TRAIL_PUSHES: [Lost; 3] = [lost(60, 15, "livelock"), lost(60, 24, "livelock"), lost(40, 8, "livelock")];

/// Plain PIBT in stop motion, docs/batch/policies/dense-40-80: two UAVs taking turns on
/// neighbouring goals, or a UAV pushing another into a dead end; `pibt_swap` passes them.
const PIBT_LOST_AT_60_AND_80: [Lost; 5] = [
    lost(60, 16, "pibt: livelock"),
    lost(80, 12, "pibt: livelock"),
    lost(80, 13, "pibt: livelock"),
    lost(80, 16, "pibt: livelock"),
    lost(80, 28, "pibt: deadlock"),
];

/// The same, docs/batch/policies/dense-80-pibt (seeds 30–129), all but the two that
/// `pibt_swap` still loses (52 and 124: two goals in a dead end reached in the wrong order).
const PIBT_LOST_AT_80: [Lost; 6] = [
    lost(80, 30, "pibt: livelock"),
    lost(80, 88, "pibt: deadlock"),
    lost(80, 89, "pibt: livelock"),
    lost(80, 95, "pibt: livelock"),
    lost(80, 99, "pibt: livelock"),
    lost(80, 113, "pibt: deadlock"),
];

/// `pibt_swap` in stop motion, docs/batch/policies/dense-80-swap and dense-100: two goals one
/// behind the other in a dead end, the UAV of the outer one there first; `pibt_make_way`
/// passes them (all but seed 10 at 100 UAVs, three goals in a dead end behind a junction,
/// docs/batch.md).
const PIBT_SWAP_LOST: [Lost; 3] =
    [lost(80, 52, "pibt_swap: livelock"), lost(80, 124, "pibt_swap: livelock"), lost(100, 28, "pibt_swap: livelock")];

/// Runs each room under `policy` in `motion`; each must succeed.
fn run_all(policy: &str, motion: &str, rooms: &[Lost]) -> Result<()> {
    let dir = tempfile::tempdir()?;
    for l in rooms {
        let out = dir.path().join(format!("{policy}-{motion}-{}u-seed{}", l.uavs, l.seed));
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
            policy,
            "--motion",
            motion,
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
        let name = format!("{policy} {motion} motion, {} UAVs, seed {} (then: {})", l.uavs, l.seed, l.then);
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
    run_all("pibt", "continuous", &TRAIL_PUSHES)
}

#[test]
fn dense_rooms_plain_pibt_lost_at_60_and_80_uavs_succeed_under_pibt_swap() -> Result<()> {
    run_all("pibt_swap", "stop", &PIBT_LOST_AT_60_AND_80)
}

#[test]
fn dense_rooms_plain_pibt_lost_in_the_hundred_seeds_at_80_uavs_succeed_under_pibt_swap() -> Result<()> {
    run_all("pibt_swap", "stop", &PIBT_LOST_AT_80)
}

#[test]
fn dense_rooms_pibt_swap_lost_at_80_and_100_uavs_succeed_under_pibt_make_way() -> Result<()> {
    run_all("pibt_make_way", "stop", &PIBT_SWAP_LOST)
}

/// `pibt_make_way` in stop motion, docs/batch/policies/dense-100-make-way: three goals in a dead
/// end behind a junction, the UAV of the deepest one outside; `pibt_group` passes it.
const PIBT_MAKE_WAY_LOST: [Lost; 1] = [lost(100, 10, "pibt_make_way: livelock")];

#[test]
fn dense_rooms_pibt_make_way_lost_at_100_uavs_succeed_under_pibt_group() -> Result<()> {
    run_all("pibt_group", "stop", &PIBT_MAKE_WAY_LOST)
}

/// `pibt_make_way` toward the wall, docs/batch/policies/dense-curve-make-way: half the free cells
/// holding a UAV, a deadlock; `pibt_group` finishes it (docs/batch/policies/dense-curve-group-170).
const PIBT_MAKE_WAY_LOST_AT_THE_WALL: [Lost; 1] = [lost(170, 3, "pibt_make_way: deadlock")];

#[test]
fn a_dense_room_pibt_make_way_lost_at_half_the_free_cells_succeeds_under_pibt_group() -> Result<()> {
    run_all("pibt_group", "stop", &PIBT_MAKE_WAY_LOST_AT_THE_WALL)
}

/// Half the free cells holding a UAV again: twelve UAVs in a jam where nobody moves, so no
/// configuration comes back and nobody is cycling; only a UAV standing still off its goal
/// searches (docs/coordination.md §16), and `pibt_group` finishes it
/// (docs/batch/policies/dense-curve-group-170).
const PIBT_GROUP_LOST_AT_THE_WALL: [Lost; 1] = [lost(170, 7, "pibt_group: deadlock")];

#[test]
fn a_dense_room_pibt_group_lost_to_a_jam_where_nobody_moved_succeeds() -> Result<()> {
    run_all("pibt_group", "stop", &PIBT_GROUP_LOST_AT_THE_WALL)
}
