//! Agent → world, on `swarm/<run>/uav/<id>/cmd`: the thrust/moment command for one tick,
//! with the intent the world relays to the UAVs in range.

use serde::{Deserialize, Serialize};

use crate::grid::Cell;
use crate::intent::{Intent, UavId};
use crate::state::Wrench;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum AgentToWorld {
    Command(Command),
    /// The agent is leaving on purpose (it was told the run ended, or it is shutting down).
    Leave {
        id: UavId,
        reason: String,
    },
}

/// One tick's command from one agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Command {
    pub id: UavId,
    /// The observation tick this command answers.
    pub tick: u64,
    /// Collective thrust f [N].
    pub thrust: f64,
    /// Body moment M [N·m].
    pub moment: [f64; 3],
    /// The position set-point x_d the controller flies to [m] (for the trajectory file).
    pub setpoint: [f64; 3],
    pub intent: Intent,
    /// Turns waited so far.
    pub waits: u32,
    /// Temporary goals taken so far.
    pub temporary_goals: u32,
    /// The goal planned for now: the temporary goal while one is active, else the real goal.
    pub goal: Cell,
    /// The A* path as the agent knows it now, from the cell it occupies (or flies to) to
    /// `goal`; empty when it has no path or has arrived. For recordings and figures only.
    pub plan: Vec<Cell>,
}

impl Command {
    pub fn wrench(&self) -> Wrench {
        Wrench { thrust: self.thrust, moment: self.moment.into() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::intent::{Directive, Mode, Moves, Priority, Push, StuckReason, Trail};
    use crate::protocol::{decode, encode, golden::hex};

    #[test]
    fn command_golden_bytes() {
        let cmd = AgentToWorld::Command(Command {
            id: 3,
            tick: 1,
            thrust: 42.5754,
            moment: [0.0, -0.5, 0.0],
            setpoint: [1.5, 0.5, 0.5],
            intent: Intent {
                rank: 3,
                occupied: Cell::new(1, 0, 0),
                target: Some(Cell::new(2, 0, 0)),
                proposal: None,
                mode: Mode::Moving,
                push: None,
                trail: Trail::from_cells(&[Cell::new(0, 0, 0)]).unwrap(),
            },
            waits: 2,
            temporary_goals: 1,
            goal: Cell::new(3, 0, 0),
            plan: vec![Cell::new(1, 0, 0), Cell::new(2, 0, 0), Cell::new(3, 0, 0)],
        });
        let bytes = encode(&cmd);
        assert_eq!(decode::<AgentToWorld>(&bytes), Ok(cmd));
        let zero = "0000000000000000";
        let half = "000000000000e03f";
        let expected = [
            "0a", // envelope version
            "00",
            "03",
            "01",
            "280f0bb5a6494540", // thrust 42.5754
            zero,
            "000000000000e0bf",
            zero,
            "000000000000f83f",
            half,
            half,
            "03",
            "020000",
            "01",
            "040000",
            "00",
            "01", // intent: Moving is variant 1
            "00", // no push (the paper's rules)
            "01",
            "000000", // trail: 1 cell, [0, 0, 0]
            "02",
            "01",
            "060000", // goal [3, 0, 0], zig-zag varints
            "03",     // plan: 3 cells
            "020000",
            "040000",
            "060000",
        ]
        .concat();
        assert_eq!(hex(&bytes), expected);
        let stuck = Intent {
            mode: Mode::Stuck(StuckReason::TemporaryGoalOutOfRoom),
            ..Intent {
                rank: 0,
                occupied: Cell::new(0, 0, 0),
                target: None,
                proposal: None,
                mode: Mode::Holding,
                push: None,
                trail: Trail::EMPTY,
            }
        };
        // envelope, rank 0, occupied [0,0,0], no target, no proposal, Stuck (3) of TemporaryGoalOutOfRoom (1),
        // no push, empty trail
        assert_eq!(hex(&encode(&stuck)), ["0a", "00", "000000", "00", "00", "03", "01", "00", "00"].concat());
        // A PIBT intent: pushed by UAV 2, it acts with UAV 2's priority (away from its goal since
        // tick 300) and asks for the cell [1,1,0] to be vacated.
        let pushed = Intent {
            push: Some(Push {
                priority: Priority { since: 300, origin: 2 },
                request: Some(Cell::new(1, 1, 0)),
                serves: Some(2),
                refuses: false,
                wants: Some(Cell::new(0, 1, 0)),
                making_way: Some(2),
                goal: Some(Cell::new(2, 1, 0)),
                group: Some(Directive { step: 1, moves: Moves::from_slice(&[(2, Cell::new(1, 1, 0))]).unwrap() }),
            }),
            ..Intent {
                rank: 0,
                occupied: Cell::new(0, 0, 0),
                target: None,
                proposal: None,
                mode: Mode::Holding,
                push: None,
                trail: Trail::EMPTY,
            }
        };
        let expected = [
            "0a", "00", "000000", "00", "00", "00", // envelope, rank 0, occupied, no target or proposal, Holding
            "01", "ac02", "02", // push: priority since 300, origin 2
            "01", "020200", // request [1,1,0]
            "01", "02", // serves UAV 2
            "00", // does not refuse
            "01", "000200", // wants [0,1,0]
            "01", "02", // makes way for UAV 2
            "01", "040200", // goal [2,1,0]
            "01", "01", "01", "02", "020200", // leads a group: step 1, one move: UAV 2 to [1,1,0]
            "00",     // empty trail
        ];
        assert_eq!(hex(&encode(&pushed)), expected.concat());
        assert_eq!(decode::<Intent>(&encode(&pushed)), Ok(pushed));
        let leave = AgentToWorld::Leave { id: 1, reason: "bye".into() };
        assert_eq!(hex(&encode(&leave)), "0a010103627965");
    }
}
