//! The paper scenario with no bus: the world's tick and five onboard loops called in one
//! process. What is left of a run's wall time after this is the cost of the bus.

use std::time::Instant;

use swarm_agent::onboard::Onboard;
use swarm_common::protocol::AgentConfig;
use swarm_common::scenario::Scenario;
use swarm_world::sim::WorldSim;

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper.toml");
    let scenario = Scenario::load(std::path::Path::new(path)).expect("paper scenario");
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let mut sim = WorldSim::new(&scenario);
        let mut agents: Vec<Onboard> =
            scenario.uavs.iter().map(|u| Onboard::new(AgentConfig::for_uav(&scenario, u.id, u.start))).collect();
        let started = Instant::now();
        let (mut observe, mut decide, mut integrate) = (0.0, 0.0, 0.0);
        while sim.ending().is_none() {
            let t0 = Instant::now();
            let observations = sim.observations();
            let t1 = Instant::now();
            for (agent, obs) in agents.iter_mut().zip(&observations) {
                let command = agent.on_observation(obs);
                sim.set_command(command).expect("an onboard command is valid");
            }
            let t2 = Instant::now();
            std::hint::black_box(sim.advance());
            observe += (t1 - t0).as_secs_f64();
            decide += (t2 - t1).as_secs_f64();
            integrate += t2.elapsed().as_secs_f64();
        }
        let wall = started.elapsed().as_secs_f64();
        best = best.min(wall);
        let ticks = sim.tick() as f64;
        println!(
            "paper in process: {} after {} ticks in {wall:.3} s; per tick: observations {:.1} µs, \
             5 onboard loops {:.1} µs, world advance {:.1} µs",
            sim.ending().map_or("?", |e| e.status.as_str()),
            sim.tick(),
            observe / ticks * 1e6,
            decide / ticks * 1e6,
            integrate / ticks * 1e6
        );
    }
    println!("best of 5: {best:.3} s");
}
