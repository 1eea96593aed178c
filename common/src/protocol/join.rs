//! The join handshake: an agent asks the world's `join` queryable for a UAV (a given id or
//! any free one) and receives everything its onboard software needs, or a refusal that says why.

use serde::{Deserialize, Serialize};

use crate::grid::{Cell, Room};
use crate::intent::UavId;
use crate::params::{ControllerGains, MotionParams, PolicyParams, VehicleParams};
use crate::scenario::Scenario;

/// Agent → world, as the payload of a query on `swarm/<run>/join`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// The protocol version the agent speaks; it is also in the envelope, and repeated here
    /// so that a world can explain a mismatch even when the envelope layout changed.
    pub protocol: u16,
    /// The UAV the agent wants to fly, or `None` for any free one.
    pub requested: Option<UavId>,
}

/// World → agent, the reply to a [`Hello`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum JoinReply {
    Welcome(AgentConfig),
    Refused { reason: String },
}

/// What one agent is told when it joins: its UAV, its mission and its parameters. It is
/// told nothing about obstacles or other UAVs: those it learns only by observation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentConfig {
    pub id: UavId,
    /// Priority rank (0 highest).
    pub rank: u32,
    pub room_size: [u32; 3],
    pub cell: f64,
    pub start: Cell,
    pub goal: Cell,
    pub vehicle: VehicleParams,
    pub controller: ControllerGains,
    pub policy: PolicyParams,
    /// SimParams::arrive_tol [m].
    pub arrive_tol: f64,
    /// Control period [s] (simulated time between ticks).
    pub tick_period: f64,
    /// SensingParams::range [m]: how far the UAVs whose claims it sees may be.
    pub sensing_range: f64,
    pub motion: MotionParams,
}

impl AgentConfig {
    /// What the agent of UAV `id` of `scenario` is told: `start` is the UAV's start cell before
    /// the clock runs, and the cell the failsafe holds it at for a rejoin.
    pub fn for_uav(scenario: &Scenario, id: UavId, start: Cell) -> Self {
        let uav = &scenario.uavs[id as usize];
        AgentConfig {
            id,
            rank: id,
            room_size: scenario.room.size,
            cell: scenario.room.cell,
            start,
            goal: uav.goal,
            vehicle: scenario.vehicle.clone(),
            controller: scenario.controller.clone(),
            policy: scenario.policy.clone(),
            arrive_tol: scenario.sim.arrive_tol,
            tick_period: scenario.sim.tick_period(),
            sensing_range: scenario.sensing.range,
            motion: scenario.motion.clone(),
        }
    }

    pub fn room(&self) -> Room {
        Room { size: self.room_size, cell: self.cell }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{decode, encode, golden::hex};

    #[test]
    fn hello_golden_bytes() {
        let bytes = encode(&Hello { protocol: 1, requested: Some(3) });
        assert_eq!(
            hex(&bytes),
            "0a01" /* envelope v10, protocol 1 */
                .to_owned()
                + "0103"
        );
        assert_eq!(hex(&encode(&Hello { protocol: 1, requested: None })), "0a0100");
    }

    #[test]
    fn welcome_golden_bytes_and_round_trip() {
        let config = AgentConfig {
            id: 2,
            rank: 2,
            room_size: [12, 12, 12],
            cell: 1.0,
            start: Cell::new(0, 1, 0),
            goal: Cell::new(11, 10, 5),
            vehicle: VehicleParams::default(),
            controller: ControllerGains::default(),
            policy: PolicyParams::default(),
            arrive_tol: 0.05,
            tick_period: 0.01,
            sensing_range: 3.0,
            motion: MotionParams::default(),
        };
        let reply = JoinReply::Welcome(config);
        let bytes = encode(&reply);
        assert_eq!(decode::<JoinReply>(&bytes), Ok(reply));
        assert_eq!(
            hex(&bytes),
            concat!(
                "0a", // envelope version
                "00", // Welcome
                "02",
                "02",               // id, rank
                "0c0c0c",           // room size
                "000000000000f03f", // cell = 1.0
                "000200",
                "16140a",           // start [0,1,0], goal [11,10,5] (zigzag)
                "5c8fc2f5285c1140", // mass 4.34
                "cba145b6f3fdb43f",
                "6f1283c0caa1b53f",
                "aa60545227a0c13f", // inertia
                "295c8fc2f528d43f", // arm 0.315
                "c39a6fe93d3a4a3f", // torque_coeff 8.004e-4
                "9a9999999999b93f", // rotor_radius 0.1
                "00",               // radius None: arm + rotor_radius
                "00",               // max_rotor_thrust None
                "00",               // reversible_rotors false
                "00",               // drag_area None
                "00",               // downwash false
                "0000000000003940",
                "0000000000004440",
                "0000000000004940",
                "0000000000000440", // gains
                "000000000000f03f",
                "0000000000000000",
                "0000000000000000", // heading e1
                "00",               // integral None (resolved by the scenario)
                "0000000000001040", // ki 4
                "0000000000003040", // ki_limit 16
                "000000000000f03f", // kI 1
                "9a9999999999c93f", // kI_limit 0.2
                "00",               // velocity_filter None (resolved by the scenario)
                "00",               // limit_yaw None (resolved by the scenario)
                "00",
                "02",
                "000000000000f03f",
                "14",               // policy: paper, max_wait 2, turn_time 1, stuck_after 20
                "00",               // temporary_goal: goal (+ e1)
                "00",               // downwash_clearance 0
                "9a9999999999a93f", // arrive_tol 0.05
                "7b14ae47e17a843f", // tick_period 0.01
                "0000000000000840", // sensing_range 3
                "00",               // motion: stop
                "0000000000000040", // max_speed 2
                "00",               // max_accel None: from the rotors
                "03",               // lookahead 3
            )
        );
        let refused = JoinReply::Refused { reason: "no".into() };
        assert_eq!(hex(&encode(&refused)), "0a01026e6f");
    }
}
