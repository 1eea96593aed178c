//! Key expressions, namespaced by a run id so that several runs can share one network.
//!
//! ```text
//! swarm/<run>/join              queryable (world): Hello → JoinReply, any free UAV
//! swarm/<run>/join/<id>         the same for UAV <id> (secure mode lets only agent <id> ask here)
//! swarm/<run>/world/alive       liveliness token of the world
//! swarm/<run>/uav/<id>/alive    liveliness token of agent <id>
//! swarm/<run>/uav/<id>/obs      world → agent <id>: WorldToAgent
//! swarm/<run>/uav/<id>/cmd      agent <id> → world: AgentToWorld
//! ```
//! An agent subscribes only to its own `obs` key: what it may know is decided by the
//! world's sensing model, never by which topics it reads.

use crate::intent::UavId;

/// A validated run id: 1–64 characters of `[A-Za-z0-9_-]`, so it is one key chunk with no
/// wildcard or separator in it.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

impl RunId {
    pub fn new(id: &str) -> Result<Self, String> {
        let ok =
            !id.is_empty() && id.len() <= 64 && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if ok {
            Ok(RunId(id.to_owned()))
        } else {
            Err(format!("run id {id:?} must be 1–64 characters of letters, digits, '-' or '_'"))
        }
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    pub fn join(&self) -> String {
        format!("swarm/{}/join", self.0)
    }

    /// The join key of one UAV: secure mode's access control lets only that UAV's agent
    /// query it, and the world answers it only for a [`crate::protocol::Hello`] that asks
    /// for that UAV.
    pub fn join_uav(&self, id: UavId) -> String {
        format!("swarm/{}/join/{id}", self.0)
    }

    /// Every join key, the plain one included (`**` matches zero chunks too).
    pub fn join_any(&self) -> String {
        format!("swarm/{}/join/**", self.0)
    }

    /// The UAV a join key names: `None` for the plain key, `Some(id)` for
    /// [`RunId::join_uav`]; an error for any other key.
    pub fn join_key_uav(&self, key: &str) -> Result<Option<UavId>, String> {
        let plain = self.join();
        match key.strip_prefix(plain.as_str()) {
            Some("") => Ok(None),
            Some(rest) => rest
                .strip_prefix('/')
                .and_then(|id| id.parse().ok())
                .map(Some)
                .ok_or_else(|| format!("{key} is not a join key: join on {plain} or {plain}/<uav id>")),
            None => Err(format!("{key} is not a join key of run {}", self.0)),
        }
    }

    pub fn world_alive(&self) -> String {
        format!("swarm/{}/world/alive", self.0)
    }

    pub fn uav_alive(&self, id: UavId) -> String {
        format!("swarm/{}/uav/{id}/alive", self.0)
    }

    /// All agents' liveliness tokens.
    pub fn uav_alive_all(&self) -> String {
        format!("swarm/{}/uav/*/alive", self.0)
    }

    pub fn obs(&self, id: UavId) -> String {
        format!("swarm/{}/uav/{id}/obs", self.0)
    }

    /// All agents' observation keys.
    pub fn obs_all(&self) -> String {
        format!("swarm/{}/uav/*/obs", self.0)
    }

    pub fn cmd(&self, id: UavId) -> String {
        format!("swarm/{}/uav/{id}/cmd", self.0)
    }

    /// All agents' command keys.
    pub fn cmd_all(&self) -> String {
        format!("swarm/{}/uav/*/cmd", self.0)
    }

    /// The UAV id in a `swarm/<run>/uav/<id>/...` key of this run, if it is one.
    pub fn uav_of_key(&self, key: &str) -> Option<UavId> {
        let rest = key.strip_prefix("swarm/")?.strip_prefix(self.0.as_str())?.strip_prefix("/uav/")?;
        rest.split('/').next()?.parse().ok()
    }
}

impl std::fmt::Display for RunId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every key, spelled out: they are the bus's interface (the module's table), and secure
    /// mode's access-control rules name them.
    #[test]
    fn the_keys_are_those_of_the_table() {
        let run = RunId::new("r-1").unwrap();
        assert_eq!(run.as_str(), "r-1");
        assert_eq!(run.to_string(), "r-1");
        let keys = [
            (run.join(), "swarm/r-1/join"),
            (run.join_uav(3), "swarm/r-1/join/3"),
            (run.join_any(), "swarm/r-1/join/**"),
            (run.world_alive(), "swarm/r-1/world/alive"),
            (run.uav_alive(3), "swarm/r-1/uav/3/alive"),
            (run.uav_alive_all(), "swarm/r-1/uav/*/alive"),
            (run.obs(3), "swarm/r-1/uav/3/obs"),
            (run.obs_all(), "swarm/r-1/uav/*/obs"),
            (run.cmd(3), "swarm/r-1/uav/3/cmd"),
            (run.cmd_all(), "swarm/r-1/uav/*/cmd"),
        ];
        for (key, spelled) in keys {
            assert_eq!(key, spelled);
        }
    }

    #[test]
    fn keys_are_namespaced_and_parse_back() {
        let run = RunId::new("paper-1").unwrap();
        assert_eq!(run.obs(3), "swarm/paper-1/uav/3/obs");
        assert_eq!(run.uav_of_key(&run.cmd(12)), Some(12));
        assert_eq!(run.uav_of_key("swarm/other/uav/1/cmd"), None);
        assert_eq!(run.uav_of_key("swarm/paper-1/uav/x/cmd"), None);
    }

    #[test]
    fn join_keys_name_their_uav_or_none() {
        let run = RunId::new("r").unwrap();
        assert_eq!(run.join_key_uav(&run.join()), Ok(None));
        assert_eq!(run.join_key_uav(&run.join_uav(7)), Ok(Some(7)));
        assert_eq!(run.join_uav(7), "swarm/r/join/7");
        for bad in ["swarm/r/join/x", "swarm/r/join/1/2", "swarm/r/joined", "swarm/other/join/1"] {
            assert!(run.join_key_uav(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn run_ids_with_separators_or_wildcards_are_refused() {
        for bad in ["", "a/b", "*", "a b", &"x".repeat(65)] {
            let err = RunId::new(bad).unwrap_err();
            assert!(err.contains("run id"), "{err}");
        }
    }
}
