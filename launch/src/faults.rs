//! Fault injection for `launch run`: `--lose-agent UAV@TICK` makes the agent flying UAV stop
//! at that tick as a killed agent would (it answers nothing and its liveliness ends). In
//! lockstep the loss then lands on the same tick every time, on either engine, so a fault
//! case is reproducible and the two engines can be compared on it (docs/faults.md, "Injected faults").

use std::fmt;
use std::str::FromStr;

use anyhow::{bail, Result};
use swarm_common::intent::UavId;

/// The agent of `uav` is lost at `tick`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoseAgent {
    pub uav: UavId,
    pub tick: u64,
}

impl LoseAgent {
    /// Refuses a UAV the scenario does not have.
    pub fn check(&self, uavs: usize) -> Result<()> {
        if self.uav as usize >= uavs {
            bail!("--lose-agent {self}: the scenario has UAVs 0 to {} only", uavs.saturating_sub(1));
        }
        Ok(())
    }
}

impl FromStr for LoseAgent {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let (uav, tick) = s
            .split_once('@')
            .ok_or_else(|| format!("`{s}` is not UAV@TICK (for instance 1@500: UAV 1's agent is lost at tick 500)"))?;
        let uav = uav.trim().parse().map_err(|_| format!("`{uav}` in `{s}` is not a UAV id (a whole number ≥ 0)"))?;
        let tick = tick.trim().parse().map_err(|_| format!("`{tick}` in `{s}` is not a tick (a whole number ≥ 0)"))?;
        Ok(Self { uav, tick })
    }
}

impl fmt::Display for LoseAgent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}@{}", self.uav, self.tick)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_loss_is_uav_at_tick_and_bad_ones_are_named() {
        assert_eq!("1@500".parse::<LoseAgent>(), Ok(LoseAgent { uav: 1, tick: 500 }));
        assert_eq!(LoseAgent { uav: 3, tick: 7 }.to_string(), "3@7");
        assert!("1".parse::<LoseAgent>().unwrap_err().contains("not UAV@TICK"));
        assert!("x@5".parse::<LoseAgent>().unwrap_err().contains("`x` in `x@5` is not a UAV id"));
        assert!("1@-5".parse::<LoseAgent>().unwrap_err().contains("is not a tick"));
        let err = LoseAgent { uav: 5, tick: 0 }.check(5).unwrap_err().to_string();
        assert!(err.contains("UAVs 0 to 4 only"), "{err}");
        assert!(LoseAgent { uav: 4, tick: 0 }.check(5).is_ok());
    }
}
