//! The onboard loop with the world simulation, in one process and no bus: what a UAV's
//! `Onboard` reports of its own decisions over a whole run.

use swarm_agent::onboard::{GroupSearches, Onboard};
use swarm_common::params::PolicyKind;
use swarm_common::protocol::AgentConfig;
use swarm_common::scenario::Scenario;
use swarm_common::summary::Status;
use swarm_world::sim::WorldSim;

fn side_pockets(policy: PolicyKind) -> Scenario {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/side_pockets.toml");
    let mut s = Scenario::load(std::path::Path::new(path)).unwrap();
    s.policy.kind = policy;
    s
}

/// Runs the scenario to its end; returns how it ended and each UAV's group searches.
fn run(s: &Scenario) -> (Status, Vec<GroupSearches>) {
    let mut sim = WorldSim::new(s);
    let mut agents: Vec<Onboard> =
        s.uavs.iter().map(|u| Onboard::new(AgentConfig::for_uav(s, u.id, u.start))).collect();
    while sim.ending().is_none() {
        for (agent, obs) in agents.iter_mut().zip(&sim.observations()) {
            sim.set_command(agent.on_observation(obs)).expect("onboard commands are valid");
        }
        sim.advance();
    }
    (sim.ending().unwrap().status, agents.iter().map(Onboard::group_searches).collect())
}

#[test]
fn in_the_side_pockets_a_pibt_group_uav_counts_the_searches_that_bring_both_past_each_other() {
    let (status, searches) = run(&side_pockets(PolicyKind::PibtGroup));
    assert_eq!(status, Status::Success);
    // One UAV of the two finds itself beside the other with goals to swap and searches once;
    // the plan it finds brings both home, so nobody searches again.
    let one_plan = GroupSearches { plans: 1, ..GroupSearches::default() };
    assert_eq!(searches, [GroupSearches::default(), one_plan]);
}

#[test]
fn under_plain_pibt_nobody_searches() {
    let (status, searches) = run(&side_pockets(PolicyKind::Pibt));
    assert_eq!(status, Status::Livelock);
    assert!(searches.iter().all(|s| *s == GroupSearches::default()), "{searches:?}");
}
