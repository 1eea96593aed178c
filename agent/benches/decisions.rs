//! How long one UAV's decision takes in a crowd: every call of the onboard loop (local map,
//! neighbour tracking, coordination, continuous motion's chain and reference, controller) timed
//! while 100 UAVs fly dense 10 × 10 × 4 rooms with 15 % obstacle cells, the rooms
//! `launch batch --room 10,10,4 --density 0.15` generates for the same seeds, under each PIBT
//! policy in both motions. The world's tick runs in this process, untimed, as in the in-process
//! engine. Prints the median, p99, p99.9 and the largest time of one call over all the calls of
//! all the runs of a row, and how each run ended; then the same for only the calls in which a
//! `pibt_group` UAV searched a group plan (docs/coordination.md §16), with what the searches found.
//!
//! `cargo bench -p swarm-agent --bench decisions -- [UAVS [SEEDS]] [POLICY…]` (default 100 UAVs,
//! seeds 0..3, every PIBT policy). Timings depend on the machine and what else it runs: compare
//! rows measured together.

use std::time::Instant;

use swarm_agent::onboard::{GroupSearches, Onboard};
use swarm_common::protocol::AgentConfig;
use swarm_common::scenario::random::random_obstacles;
use swarm_common::scenario::Scenario;
use swarm_world::sim::WorldSim;

const SIZE: [u32; 3] = [10, 10, 4];
const DENSITY: f64 = 0.15;

/// The scenario `launch batch` runs for this room, UAV count, seed, policy and motion.
fn scenario(uavs: u32, seed: u64, policy: &str, motion: &str) -> Scenario {
    let obstacles = random_obstacles(SIZE, DENSITY, seed);
    let [x, y, z] = SIZE;
    let mut text =
        format!("name = \"decisions-{uavs}u-seed{seed}\"\nseed = {seed}\n\n[room]\nsize = [{x}, {y}, {z}]\n");
    for c in obstacles.blocked_cells() {
        let [i, j, k] = c.0;
        text += &format!("\n[[obstacle]]\nmin = [{i}, {j}, {k}]\nmax = [{}, {}, {}]\n", i + 1, j + 1, k + 1);
    }
    text += &format!("\n[random]\nuavs = {uavs}\n\n[policy]\nkind = \"{policy}\"\n\n[motion]\nkind = \"{motion}\"\n");
    Scenario::from_toml_str(&text).expect("a generated scenario is valid")
}

/// One row's calls: the time of every onboard call [ns], and of those in which a UAV searched a
/// group plan, with what the searches found.
#[derive(Default)]
struct Timed {
    all: Vec<u64>,
    searching: Vec<u64>,
    searches: GroupSearches,
}

/// Runs the scenario to its end, adding its calls to `timed`; returns how it ended.
fn timed_run(scenario: &Scenario, timed: &mut Timed) -> String {
    let mut sim = WorldSim::new(scenario);
    let mut agents: Vec<Onboard> =
        scenario.uavs.iter().map(|u| Onboard::new(AgentConfig::for_uav(scenario, u.id, u.start))).collect();
    while sim.ending().is_none() {
        for (agent, obs) in agents.iter_mut().zip(&sim.observations()) {
            let searched_before = agent.group_searches();
            let started = Instant::now();
            let command = std::hint::black_box(agent.on_observation(obs));
            let ns = started.elapsed().as_nanos() as u64;
            timed.all.push(ns);
            if agent.group_searches() != searched_before {
                timed.searching.push(ns);
            }
            sim.set_command(command).expect("an onboard command is valid");
        }
        sim.advance();
    }
    for agent in &agents {
        let s = agent.group_searches();
        timed.searches.plans += s.plans;
        timed.searches.no_plans += s.no_plans;
        timed.searches.over_budget += s.over_budget;
    }
    let ending = sim.ending().expect("the loop ran to the end");
    format!("{} at {:.1} s", ending.status.as_str(), sim.time())
}

fn percentile(sorted: &[u64], p: f64) -> f64 {
    let at = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[at] as f64 / 1e3
}

fn main() {
    // `cargo bench` passes `--bench`; the numbers and policy names after `--` are ours.
    const POLICIES: [&str; 4] = ["pibt", "pibt_swap", "pibt_make_way", "pibt_group"];
    let (mut numbers, mut policies): (Vec<u64>, Vec<&str>) = (Vec::new(), Vec::new());
    for a in std::env::args().skip(1).filter(|a| a != "--bench") {
        match (a.parse(), POLICIES.iter().find(|p| **p == a)) {
            (Ok(n), _) if policies.is_empty() => numbers.push(n),
            (_, Some(p)) => policies.push(p),
            _ => panic!("decisions: expected `-- [UAVS [SEEDS]] [POLICY…]`, a policy one of {POLICIES:?}; got {a:?}"),
        }
    }
    if policies.is_empty() {
        policies = POLICIES.to_vec();
    }
    let uavs = numbers.first().copied().unwrap_or(100) as u32;
    let seeds = numbers.get(1).copied().unwrap_or(3);
    assert!(uavs >= 1 && seeds >= 1, "decisions: at least one UAV and one seed, got {uavs} UAVs and {seeds} seeds");
    println!(
        "{uavs} UAVs in {}×{}×{} rooms, {} % obstacle cells, seeds 0..{seeds}\n",
        SIZE[0],
        SIZE[1],
        SIZE[2],
        DENSITY * 100.0
    );
    println!("| policy | motion | calls | median [µs] | p99 [µs] | p99.9 [µs] | max [µs] | runs |");
    println!("|---|---|---:|---:|---:|---:|---:|---|");
    let mut rows = Vec::new();
    for policy in policies {
        for motion in ["stop", "continuous"] {
            let mut timed = Timed::default();
            let mut endings = Vec::new();
            for seed in 0..seeds {
                let ending = timed_run(&scenario(uavs, seed, policy, motion), &mut timed);
                endings.push(format!("{seed}: {ending}"));
            }
            timed.all.sort_unstable();
            let all = &timed.all;
            println!(
                "| {policy} | {motion} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {} |",
                all.len(),
                percentile(all, 0.5),
                percentile(all, 0.99),
                percentile(all, 0.999),
                percentile(all, 1.0),
                endings.join("; ")
            );
            rows.push((policy, motion, timed));
        }
    }
    println!("\nOnly the calls in which a UAV searched a group plan:\n");
    println!("| policy | motion | calls | plans / no plan / over budget | median [µs] | p99 [µs] | max [µs] |");
    println!("|---|---|---:|---|---:|---:|---:|");
    for (policy, motion, mut timed) in rows.into_iter().filter(|(_, _, t)| !t.searching.is_empty()) {
        timed.searching.sort_unstable();
        let (s, calls) = (timed.searches, &timed.searching);
        println!(
            "| {policy} | {motion} | {} | {} / {} / {} | {:.1} | {:.1} | {:.1} |",
            calls.len(),
            s.plans,
            s.no_plans,
            s.over_budget,
            percentile(calls, 0.5),
            percentile(calls, 0.99),
            percentile(calls, 1.0)
        );
    }
}
