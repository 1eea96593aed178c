//! World → agent, on `swarm/<run>/uav/<id>/obs`: each tick, what that UAV observes.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::grid::Cell;
use crate::intent::{Intent, UavId};
use crate::state::RigidBodyState;
use crate::summary::Status;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum WorldToAgent {
    Observation(Observation),
    /// The run is over; the agent stops commanding and exits.
    End(RunEnd),
}

/// One UAV's observation at one tick: its own state, the obstacle cells and the other
/// UAVs within its sensing range, and those UAVs' relayed intents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    pub id: UavId,
    pub tick: u64,
    /// Simulated time at this tick [s].
    pub time: f64,
    pub state: StateMsg,
    /// Obstacle cells whose centre lies within sensing range, in cell order.
    pub obstacles: Vec<Cell>,
    /// Other UAVs within sensing range, by id.
    pub neighbours: Vec<Neighbour>,
}

/// Another UAV as observed, with the intent it last broadcast (relayed by the world).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Neighbour {
    pub id: UavId,
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    /// The cell containing its position.
    pub cell: Option<Cell>,
    pub intent: Option<Intent>,
    /// The tick of the command that carried `intent`.
    pub intent_tick: u64,
}

/// Why the run ended, sent to every agent at the end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunEnd {
    pub tick: u64,
    /// The status `summary.json` will have (docs/files.md §3).
    pub status: Status,
}

/// A rigid-body state in plain arrays (R row-major).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StateMsg {
    pub x: [f64; 3],
    pub v: [f64; 3],
    pub r: [f64; 9],
    pub omega: [f64; 3],
}

impl From<&RigidBodyState> for StateMsg {
    fn from(s: &RigidBodyState) -> Self {
        let r = s.r;
        StateMsg {
            x: s.x.into(),
            v: s.v.into(),
            r: [r[(0, 0)], r[(0, 1)], r[(0, 2)], r[(1, 0)], r[(1, 1)], r[(1, 2)], r[(2, 0)], r[(2, 1)], r[(2, 2)]],
            omega: s.omega.into(),
        }
    }
}

impl From<&StateMsg> for RigidBodyState {
    fn from(m: &StateMsg) -> Self {
        RigidBodyState {
            x: Vector3::from(m.x),
            v: Vector3::from(m.v),
            r: Matrix3::from_row_slice(&m.r),
            omega: Vector3::from(m.omega),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::intent::{Mode, Trail};
    use crate::protocol::{decode, encode, golden::hex};

    #[test]
    fn state_converts_both_ways() {
        let s = RigidBodyState {
            x: Vector3::new(1.0, 2.0, 3.0),
            v: Vector3::new(0.1, 0.2, 0.3),
            r: Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
            omega: Vector3::new(-1.0, 0.0, 2.0),
        };
        let m = StateMsg::from(&s);
        assert_eq!(m.r[1], -1.0, "row-major");
        assert_eq!(RigidBodyState::from(&m), s);
    }

    #[test]
    fn observation_golden_bytes() {
        let obs = WorldToAgent::Observation(Observation {
            id: 1,
            tick: 300,
            time: 3.0,
            state: StateMsg::from(&RigidBodyState::at_rest(Vector3::new(0.5, 0.5, 0.5))),
            obstacles: vec![Cell::new(3, 2, 0)],
            neighbours: vec![Neighbour {
                id: 4,
                position: [1.5, 0.5, 0.5],
                velocity: [0.0; 3],
                cell: Some(Cell::new(1, 0, 0)),
                intent: Some(Intent {
                    rank: 4,
                    occupied: Cell::new(1, 0, 0),
                    target: None,
                    proposal: Some(Cell::new(2, 0, 0)),
                    mode: Mode::Holding,
                    push: None,
                    trail: Trail::EMPTY,
                }),
                intent_tick: 299,
            }],
        });
        let bytes = encode(&obs);
        assert_eq!(decode::<WorldToAgent>(&bytes), Ok(obs));
        let half = "000000000000e03f";
        let one = "000000000000f03f";
        let zero = "0000000000000000";
        let expected = [
            "0a",               // envelope version
            "00",               // Observation
            "01",               // id
            "ac02",             // tick 300
            "0000000000000840", // time 3.0
            half,
            half,
            half,
            zero,
            zero,
            zero,
            one,
            zero,
            zero,
            zero,
            one,
            zero,
            zero,
            zero,
            one,
            zero,
            zero,
            zero,
            "01",
            "060400", // one obstacle [3,2,0]
            "01",
            "04", // one neighbour, id 4
            "000000000000f83f",
            half,
            half,
            zero,
            zero,
            zero,
            "01",
            "020000", // cell Some([1,0,0])
            "01",
            "04",
            "020000",
            "00",
            "01",
            "040000",
            "00",   // intent: rank 4, occupied, no target, proposal, Holding
            "00",   // no push
            "00",   // empty trail
            "ab02", // intent_tick 299
        ]
        .concat();
        assert_eq!(hex(&bytes), expected);
        let end = WorldToAgent::End(RunEnd { tick: 5, status: Status::Success });
        assert_eq!(hex(&encode(&end)), "0a010500" /* End, tick 5, Success is variant 0 */);
        let end = WorldToAgent::End(RunEnd { tick: 300, status: Status::Aborted });
        assert_eq!(hex(&encode(&end)), "0a01ac0204" /* End, tick 300, Aborted is variant 4 */);
        assert_eq!(decode::<WorldToAgent>(&encode(&end)), Ok(end));
    }
}
