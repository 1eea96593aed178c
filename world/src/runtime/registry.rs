//! Which agent flies which UAV: the join handshake's id assignment and the liveliness of
//! each agent. Plain data; the runtime feeds it queries and liveliness events.

use std::time::{Duration, Instant};

use swarm_common::intent::UavId;
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::{Hello, PROTOCOL_VERSION};

/// How long an id handed out by a join stays reserved for an agent whose liveliness token
/// has not appeared yet.
pub const RESERVATION: Duration = Duration::from_secs(10);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    Free,
    /// Assigned by a join at this instant; liveliness not seen yet.
    Reserved(Instant),
    Alive,
    /// Was alive, its liveliness token is gone.
    Lost,
}

#[derive(Debug)]
pub struct Registry {
    slots: Vec<Slot>,
    /// Once the clock runs, only UAVs whose agent was lost are admitted (a rejoin).
    closed: bool,
}

impl Registry {
    pub fn new(uavs: usize) -> Self {
        Self { slots: vec![Slot::Free; uavs], closed: false }
    }

    /// Admits no more new agents, only rejoins of lost UAVs (the clock has started).
    pub fn close(&mut self) {
        self.closed = true;
    }

    pub fn slot(&self, id: UavId) -> Option<Slot> {
        self.slots.get(id as usize).copied()
    }

    fn available(slot: Slot, now: Instant) -> bool {
        match slot {
            Slot::Free | Slot::Lost => true,
            Slot::Reserved(at) => now.duration_since(at) > RESERVATION,
            Slot::Alive => false,
        }
    }

    /// Answers a join: the requested id if it is free, else the lowest free one.
    pub fn join(&mut self, hello: &Hello, now: Instant) -> Result<UavId, String> {
        if hello.protocol != PROTOCOL_VERSION {
            return Err(format!(
                "protocol version mismatch: the agent speaks protocol version {}, this world speaks {}; \
                 run binaries built from the same release",
                hello.protocol, PROTOCOL_VERSION
            ));
        }
        let n = self.slots.len();
        if self.closed {
            // Once the clock runs, only a UAV whose agent was lost can be flown again: the
            // new agent starts from where the failsafe holds it.
            let lost: Vec<usize> = (0..n).filter(|&i| self.slots[i] == Slot::Lost).collect();
            let id = match hello.requested {
                Some(id) if lost.contains(&(id as usize)) => id,
                None if !lost.is_empty() => lost[0] as UavId,
                _ => {
                    return Err(format!(
                        "the run has started: only a UAV whose agent was lost can be joined again (lost now: {lost:?})"
                    ))
                }
            };
            self.slots[id as usize] = Slot::Reserved(now);
            return Ok(id);
        }
        let id = match hello.requested {
            Some(id) if id as usize >= n => {
                return Err(format!("UAV {id} does not exist: this scenario has UAVs 0..={}", n - 1));
            }
            Some(id) if !Self::available(self.slots[id as usize], now) => {
                return Err(format!("UAV {id} is already flown by another agent"));
            }
            Some(id) => id,
            None => match (0..n).find(|&i| Self::available(self.slots[i], now)) {
                Some(i) => i as UavId,
                None => return Err(format!("all {n} UAVs of this scenario already have an agent")),
            },
        };
        self.slots[id as usize] = Slot::Reserved(now);
        Ok(id)
    }

    /// A liveliness token appeared (`alive`) or vanished.
    pub fn liveliness(&mut self, id: UavId, alive: bool) {
        if let Some(slot) = self.slots.get_mut(id as usize) {
            *slot = if alive { Slot::Alive } else { Slot::Lost };
        }
    }

    pub fn alive_count(&self) -> usize {
        self.slots.iter().filter(|s| **s == Slot::Alive).count()
    }

    pub fn is_alive(&self, id: UavId) -> bool {
        self.slot(id) == Some(Slot::Alive)
    }
}

/// A join on a UAV's own key (`swarm/<run>/join/<k>`, the only join key secure mode lets
/// agent k query) must ask for that UAV: the key binds the login to the id.
pub fn check_join_key(run: &RunId, key: &str, hello: &Hello) -> Result<(), String> {
    match (run.join_key_uav(key)?, hello.requested) {
        (None, _) => Ok(()),
        (Some(k), Some(id)) if k == id => Ok(()),
        (Some(k), requested) => Err(format!(
            "a join on {key} must ask for UAV {k}, this one asked for {}",
            requested.map_or_else(|| "any free UAV".to_owned(), |id| format!("UAV {id}"))
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hello(requested: Option<UavId>) -> Hello {
        Hello { protocol: PROTOCOL_VERSION, requested }
    }

    #[test]
    fn anonymous_joins_get_distinct_ids_until_none_is_left() {
        let mut reg = Registry::new(3);
        let now = Instant::now();
        let ids: Vec<UavId> = (0..3).map(|_| reg.join(&hello(None), now).unwrap()).collect();
        assert_eq!(ids, vec![0, 1, 2]);
        let err = reg.join(&hello(None), now).unwrap_err();
        assert!(err.contains("all 3 UAVs"), "{err}");
    }

    #[test]
    fn requested_ids_are_checked_and_lost_ones_can_be_taken_again() {
        let mut reg = Registry::new(2);
        let now = Instant::now();
        assert_eq!(reg.join(&hello(Some(1)), now), Ok(1));
        assert!(reg.join(&hello(Some(1)), now).unwrap_err().contains("already flown"));
        assert!(reg.join(&hello(Some(5)), now).unwrap_err().contains("does not exist"));
        reg.liveliness(1, true);
        reg.liveliness(1, false);
        assert_eq!(reg.join(&hello(Some(1)), now), Ok(1), "a lost UAV can be rejoined");
        assert_eq!(reg.join(&hello(Some(0)), now - RESERVATION), Ok(0));
        assert_eq!(reg.join(&hello(None), now), Err("all 2 UAVs of this scenario already have an agent".into()));
        assert_eq!(reg.join(&hello(None), now + RESERVATION * 2), Ok(0), "a stale reservation expires");
    }

    #[test]
    fn a_join_on_a_uav_key_must_ask_for_that_uav() {
        let run = RunId::new("r").unwrap();
        assert_eq!(check_join_key(&run, &run.join(), &hello(None)), Ok(()));
        assert_eq!(check_join_key(&run, &run.join(), &hello(Some(2))), Ok(()));
        assert_eq!(check_join_key(&run, &run.join_uav(2), &hello(Some(2))), Ok(()));
        let err = check_join_key(&run, &run.join_uav(2), &hello(Some(3))).unwrap_err();
        assert!(err.contains("must ask for UAV 2") && err.contains("asked for UAV 3"), "{err}");
        let err = check_join_key(&run, &run.join_uav(2), &hello(None)).unwrap_err();
        assert!(err.contains("any free UAV"), "{err}");
        assert!(check_join_key(&run, "swarm/r/join/2/x", &hello(Some(2))).is_err());
    }

    #[test]
    fn once_the_clock_runs_only_lost_uavs_are_admitted() {
        let mut reg = Registry::new(3);
        let now = Instant::now();
        for id in 0..3 {
            reg.join(&hello(Some(id)), now).unwrap();
            reg.liveliness(id, true);
        }
        reg.close();
        let err = reg.join(&hello(None), now).unwrap_err();
        assert!(err.contains("the run has started") && err.contains("lost now: []"), "{err}");
        reg.liveliness(1, false);
        let err = reg.join(&hello(Some(2)), now).unwrap_err();
        assert!(err.contains("lost now: [1]"), "{err}");
        assert_eq!(reg.join(&hello(None), now), Ok(1));
        assert_eq!(reg.slot(1), Some(Slot::Reserved(now)));
        reg.liveliness(1, true);
        assert!(reg.is_alive(1));
    }

    #[test]
    fn a_foreign_protocol_version_is_refused_with_both_versions() {
        let mut reg = Registry::new(1);
        let err = reg.join(&Hello { protocol: PROTOCOL_VERSION + 1, requested: None }, Instant::now()).unwrap_err();
        assert!(err.contains("protocol version mismatch"), "{err}");
        assert!(err.contains(&format!("{}", PROTOCOL_VERSION + 1)), "{err}");
    }
}
