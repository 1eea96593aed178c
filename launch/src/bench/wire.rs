//! What the bench's bare world and its echo processes agree on: key expressions, the frame
//! layout, the QoS, and frame sizes taken from real protocol messages.
//!
//! The bare loop must have the project's shape and nothing else: the same number of
//! messages per tick, of the same sizes, on the same kind of sessions with the same QoS.
//! Its frames are therefore padded to the length of a representative encoded
//! [`Observation`] and [`Command`], and carry only what matching a reply to its tick needs.

use anyhow::{ensure, Result};
use swarm_common::grid::Cell;
use swarm_common::intent::{Intent, Mode, Trail};
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::world_to_agent::StateMsg;
use swarm_common::protocol::{self, AgentToWorld, Command, Neighbour, Observation, WorldToAgent};

/// The real publishers' QoS (`swarm_common::bus::tick_publisher`), applied to
/// every `bench/**` publisher through zenoh's per-key QoS overwrite: `launch` does not
/// depend on zenoh directly, so it cannot name the QoS types the builder methods take.
pub const QOS_OVERWRITE: &str = r#"[{ key_exprs: ["bench/**"],
    config: { congestion_control: "drop", priority: "real_time", express: true } }]"#;

/// Checks a publisher's `{:?}` for the project's QoS, so that a zenoh release that ignored
/// the overwrite could not silently make the comparison unfair.
pub fn check_qos(publisher_debug: &str) -> Result<()> {
    for field in ["congestion_control: Drop", "priority: RealTime", "is_express: true"] {
        ensure!(
            publisher_debug.contains(field),
            "a bench publisher lacks the project's QoS (`{field}`): {publisher_debug}"
        );
    }
    Ok(())
}

pub fn obs_key(run: &RunId, id: u32) -> String {
    format!("bench/{run}/obs/{id}")
}

pub fn cmd_key(run: &RunId, id: u32) -> String {
    format!("bench/{run}/cmd/{id}")
}

pub fn cmd_all(run: &RunId) -> String {
    format!("bench/{run}/cmd/*")
}

/// An echo's liveliness token, declared after its subscriber, as an agent's is.
pub fn alive_key(run: &RunId, id: u32) -> String {
    format!("bench/{run}/echo/{id}/alive")
}

pub fn alive_all(run: &RunId) -> String {
    format!("bench/{run}/echo/*/alive")
}

const HEADER: usize = 12;

/// A tick's frame for (or from) echo `id`: the tick and the id, zero-padded to `len` bytes.
pub fn frame(tick: u64, id: u32, len: usize) -> Vec<u8> {
    let mut bytes = vec![0u8; len.max(HEADER)];
    bytes[..8].copy_from_slice(&tick.to_le_bytes());
    bytes[8..HEADER].copy_from_slice(&id.to_le_bytes());
    bytes
}

/// The (tick, id) of a frame; `None` for the empty end-of-run frame (or anything too short).
pub fn parse(bytes: &[u8]) -> Option<(u64, u32)> {
    let tick = u64::from_le_bytes(bytes.get(..8)?.try_into().ok()?);
    let id = u32::from_le_bytes(bytes.get(8..HEADER)?.try_into().ok()?);
    Some((tick, id))
}

/// Encoded length of an observation as a UAV in a cluttered spot receives it: 30 obstacle
/// cells and two neighbours with their intents.
pub fn observation_len() -> usize {
    let intent = |rank| Intent {
        rank,
        occupied: Cell::new(5, 6, 2),
        target: Some(Cell::new(6, 6, 2)),
        proposal: None,
        mode: Mode::Moving,
        push: None,
        trail: Trail::EMPTY,
    };
    let neighbour = |id| Neighbour {
        id,
        position: [5.43, 6.51, 2.49],
        velocity: [0.31, -0.02, 0.01],
        cell: Some(Cell::new(5, 6, 2)),
        intent: Some(intent(id)),
        intent_tick: 1233,
    };
    let obs = Observation {
        id: 3,
        tick: 1234,
        time: 12.34,
        state: StateMsg {
            x: [4.51, 4.49, 2.5],
            v: [0.12, 0.0, -0.01],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            omega: [0.01, 0.02, 0.0],
        },
        obstacles: (0..30).map(|i| Cell::new(i % 6, 2 + i / 6, 1)).collect(),
        neighbours: vec![neighbour(1), neighbour(7)],
    };
    protocol::encode(&WorldToAgent::Observation(obs)).len()
}

/// Encoded length of one tick's command, intent included.
pub fn command_len() -> usize {
    let command = Command {
        id: 3,
        tick: 1234,
        thrust: 42.58,
        moment: [0.012, -0.003, 0.0004],
        setpoint: [5.5, 4.5, 2.5],
        intent: Intent {
            rank: 3,
            occupied: Cell::new(4, 4, 2),
            target: Some(Cell::new(5, 4, 2)),
            proposal: None,
            mode: Mode::Moving,
            push: None,
            trail: Trail::EMPTY,
        },
        waits: 2,
        temporary_goals: 0,
        goal: Cell::new(9, 4, 2),
        plan: (4..10).map(|x| Cell::new(x, 4, 2)).collect(),
    };
    protocol::encode(&AgentToWorld::Command(command)).len()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_carry_tick_and_id_at_the_messages_sizes() {
        let (obs, cmd) = (observation_len(), command_len());
        assert!(obs > 300 && cmd > 60 && obs > cmd, "observation {obs} B, command {cmd} B");
        let bytes = frame(1_234_567, 15, obs);
        assert_eq!(bytes.len(), obs);
        assert_eq!(parse(&bytes), Some((1_234_567, 15)));
        assert_eq!(parse(&[]), None);
    }

    #[test]
    fn a_publisher_without_the_projects_qos_is_refused() {
        let ours = "Publisher { congestion_control: Drop, priority: RealTime, is_express: true, .. }";
        assert!(check_qos(ours).is_ok());
        let batched = "Publisher { congestion_control: Drop, priority: RealTime, is_express: false, .. }";
        let err = check_qos(batched).unwrap_err().to_string();
        assert!(err.contains("is_express: true"), "{err}");
        let blocking = "Publisher { congestion_control: Block, priority: RealTime, is_express: true, .. }";
        assert!(check_qos(blocking).unwrap_err().to_string().contains("congestion_control: Drop"));
        assert!(check_qos("Publisher { congestion_control: Drop, priority: Data, is_express: true }").is_err());
    }
}
