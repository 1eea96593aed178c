//! The world's failsafe with the real onboard software, in one process and no bus: the world
//! simulation ticks, each agent answers its observation, and a test drops one agent to see
//! what the failsafe does and what the others do around it.

use swarm_agent::onboard::Onboard;
use swarm_common::grid::Cell;
use swarm_common::intent::UavId;
use swarm_common::protocol::AgentConfig;
use swarm_common::scenario::Scenario;
use swarm_common::summary::{EventKind, Reject, Status};
use swarm_world::sim::WorldSim;

fn paper() -> Scenario {
    Scenario::load(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper.toml"))).unwrap()
}

/// Runs the scenario; `drop_at(tick)` says which agent stops answering at that tick, and
/// `lost` whether the world is told it is gone (killed) or not (hung).
fn run(s: &Scenario, victim: UavId, drop_tick: u64, lost: bool, rejoin_tick: Option<u64>) -> WorldSim {
    let mut sim = WorldSim::new(s);
    let mut agents: Vec<Option<Onboard>> =
        s.uavs.iter().map(|u| Some(Onboard::new(AgentConfig::for_uav(s, u.id, u.start)))).collect();
    while sim.ending().is_none() && sim.tick() < 200_000 {
        let tick = sim.tick();
        if tick == drop_tick {
            agents[victim as usize] = None;
            if lost {
                sim.agent_lost(victim);
            }
        }
        if Some(tick) == rejoin_tick {
            let start = sim.resume_cell(victim);
            agents[victim as usize] = Some(Onboard::new(AgentConfig::for_uav(s, victim, start)));
            sim.agent_rejoined(victim);
        }
        let observations = sim.observations();
        for (agent, obs) in agents.iter_mut().zip(&observations) {
            if let Some(agent) = agent {
                sim.set_command(agent.on_observation(obs)).expect("onboard commands are valid");
            }
        }
        sim.advance();
    }
    sim
}

fn events_of(sim: &WorldSim, id: UavId) -> Vec<String> {
    sim.events().iter().filter(|e| e.uav == id).map(|e| e.event.to_string()).collect()
}

#[test]
fn a_lost_agent_is_held_then_landed_and_the_others_reach_their_goals() {
    let s = paper();
    // UAV 1 is the last to arrive (88.7 s): drop it at 10 s, mid-flight.
    let sim = run(&s, 1, 1000, true, None);
    let ending = sim.ending().unwrap();
    assert_eq!(ending.status, Status::Aborted, "{}", ending.reason);
    assert!(
        ending.reason.contains("4 of 5 UAVs reached") && ending.reason.contains("UAV 1 landed"),
        "{}",
        ending.reason
    );
    assert!(sim.collisions().is_empty(), "{:?}", sim.collisions());
    let uavs = sim.uav_summaries();
    for u in &uavs {
        assert_eq!(u.reached, u.id != 1, "UAV {}", u.id);
    }
    assert_eq!(uavs[1].failsafe.as_deref(), Some("landed"));
    let ev = events_of(&sim, 1);
    assert_eq!(&ev[..2], ["lost", "failsafe"], "{ev:?}");
    assert!(ev.iter().any(|e| e == "descend") && ev.last().unwrap() == "landed", "{ev:?}");
    let lost = sim.events().iter().find(|e| e.uav == 1 && e.event == EventKind::Lost).unwrap();
    let fs = sim.events().iter().find(|e| e.uav == 1 && e.event == EventKind::Failsafe).unwrap();
    assert_eq!(lost.time_s, fs.time_s, "a lost agent is taken over at once");
    let descend = sim.events().iter().find(|e| e.uav == 1 && e.event == EventKind::Descend).unwrap();
    assert!(descend.time_s >= fs.time_s + s.failsafe.hold_time - 1e-9, "held for hold_time first");
    // It landed in the lowest free cell of its column: the floor, or on top of an obstacle.
    let landed = sim.events().iter().rfind(|e| e.uav == 1 && e.event == EventKind::Landed).unwrap();
    let k: Vec<i32> = landed.detail.trim_matches(['[', ']']).split(',').map(|v| v.parse().unwrap()).collect();
    let cell = Cell::new(k[0], k[1], k[2]);
    assert!(cell.0[2] == 0 || s.obstacles.is_blocked(cell.step(2, -1)), "{landed:?}");
    assert!((sim.states()[1].x - s.room.centre(cell)).norm() < s.sim.arrive_tol, "settled there");
}

#[test]
fn a_silent_agent_is_held_for_the_loss_timeout_then_the_failsafe_takes_over() {
    let s = paper();
    let sim = run(&s, 1, 1000, false, None);
    let fs = sim.events().iter().find(|e| e.uav == 1 && e.event == EventKind::Failsafe).expect("failsafe engaged");
    // The last command answered tick 999 (t = 9.99 s); the failsafe takes over loss_timeout later.
    assert!((fs.time_s - (9.99 + s.failsafe.loss_timeout)).abs() < 1e-6, "{fs:?}");
    assert!(fs.detail.contains("no command for"), "{fs:?}");
    assert!(sim.collisions().is_empty());
    assert!(sim.uav_summaries().iter().filter(|u| u.id != 1).all(|u| u.reached));
}

#[test]
fn a_rejoined_agent_takes_back_from_the_failsafe_and_reaches_its_goal() {
    let s = paper();
    let sim = run(&s, 1, 1000, true, Some(1300));
    let ending = sim.ending().unwrap();
    assert_eq!(ending.status, Status::Success, "{}", ending.reason);
    assert!(sim.collisions().is_empty());
    let ev = events_of(&sim, 1);
    let order: Vec<&str> =
        ev.iter().map(String::as_str).filter(|e| ["lost", "failsafe", "rejoined", "released"].contains(e)).collect();
    assert_eq!(order, ["lost", "failsafe", "rejoined", "released"], "{ev:?}");
    assert_eq!(sim.uav_summaries()[1].failsafe, None);
}

#[test]
fn commands_beyond_the_vehicle_limits_and_for_a_failsafe_uav_never_reach_the_plant() {
    let s = paper();
    let mut sim = WorldSim::new(&s);
    let mut agent = Onboard::new(AgentConfig::for_uav(&s, 0, s.uavs[0].start));
    let obs = sim.observations();
    let mut cmd = agent.on_observation(&obs[0]);
    let good = cmd.clone();
    cmd.thrust = 1e9;
    assert_eq!(sim.set_command(cmd.clone()), Err(Reject::BeyondLimits));
    cmd.thrust = good.thrust;
    cmd.moment = [0.0, -1e7, 0.0];
    assert_eq!(sim.set_command(cmd), Err(Reject::BeyondLimits));
    assert_eq!(sim.set_command(good.clone()), Ok(()));
    sim.agent_lost(0);
    assert_eq!(sim.set_command(good), Err(Reject::FailsafeActive));
}
