//! The clock's rules, sans-io: what a command offered at a tick does, which agents a tick
//! still waits for, what a missed deadline does, and what counts as a late command. The
//! shell ([`crate::runtime`]) owns the wall clock and the bus and asks this module.
//!
//! Both clocks wait; they differ in what they wait for.
//! - **Lockstep**: a tick is integrated once every expected agent has answered *that* tick.
//!   Reproducible bit for bit: the result never depends on timing.
//! - **Real time**: ticks follow the wall clock and the plant flies the latest command each
//!   agent sent. An answer may be up to [`Clock::late_bound`] ticks old when its tick is
//!   integrated (a *late* command, counted); an agent further behind is waited for, and
//!   the achieved speed drops below the requested one instead of the plant flying stale
//!   commands, as a simulator's real-time factor does under load.
//!
//! In both, an agent that does not answer within the tick deadline (a wall-clock bound the
//! shell measures) is marked *silent*: no longer waited for, its last command held until
//! the world's failsafe takes over after `[failsafe] loss_timeout` of sim time. It is waited
//! for again once it answers in time. Lost agents (liveliness) and UAVs the failsafe flies
//! are not *expected*: the caller says which are.

use std::cmp::Ordering;

use swarm_common::summary::Reject;

/// Which clock runs the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClockMode {
    /// Each tick waits for every live agent's command (with a deadline): reproducible.
    Lockstep,
    /// Ticks follow the wall clock, `speed` times real time; the latest command is applied,
    /// and an agent more than one tick behind is waited for.
    Realtime { speed: f64 },
}

impl ClockMode {
    /// The clock as `summary.json` names it.
    pub fn kind(self) -> swarm_common::summary::ClockKind {
        match self {
            ClockMode::Lockstep => swarm_common::summary::ClockKind::Lockstep,
            ClockMode::Realtime { .. } => swarm_common::summary::ClockKind::Realtime,
        }
    }
}

/// What to do with a command offered while the world is at some tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Offer {
    /// Hand it to the simulation (which may still refuse it), then report with
    /// [`Clock::answered`].
    Apply,
    /// The agent already answered this tick.
    Duplicate,
    /// For a tick older than the newest one it answered (or, in lockstep, than this tick).
    Stale,
    /// For a tick the world has not published yet.
    Future,
}

impl Offer {
    /// The reason counted in `summary.json` `rejected_messages` for a refused offer.
    pub fn reason(self) -> Option<Reject> {
        match self {
            Offer::Apply => None,
            Offer::Duplicate => Some(Reject::Duplicate),
            Offer::Stale => Some(Reject::StaleTick),
            Offer::Future => Some(Reject::FutureTick),
        }
    }
}

/// The clock's memory of each agent: the newest tick it answered and whether it is silent.
#[derive(Debug, Clone)]
pub struct Clock {
    mode: ClockMode,
    answered: Vec<Option<u64>>,
    silent: Vec<bool>,
}

impl Clock {
    pub fn new(mode: ClockMode, uavs: usize) -> Self {
        Self { mode, answered: vec![None; uavs], silent: vec![false; uavs] }
    }

    pub fn mode(&self) -> ClockMode {
        self.mode
    }

    /// How many ticks old a command may be when its UAV's tick is integrated before the
    /// clock waits for a newer one: 0 in lockstep, one control period in real time.
    pub fn late_bound(&self) -> u64 {
        match self.mode {
            ClockMode::Lockstep => 0,
            ClockMode::Realtime { .. } => 1,
        }
    }

    /// A command from `id` for `command_tick` arrives while the world is at `tick`.
    /// `awaits_agent`: the UAV's failsafe waits for a rejoined agent's first command, which
    /// takes back even if it repeats a tick.
    pub fn offer(&self, tick: u64, id: usize, command_tick: u64, awaits_agent: bool) -> Offer {
        let last = self.answered[id];
        match self.mode {
            ClockMode::Lockstep if command_tick < tick => Offer::Stale,
            ClockMode::Lockstep if command_tick > tick => Offer::Future,
            ClockMode::Lockstep if last == Some(tick) => Offer::Duplicate,
            ClockMode::Lockstep => Offer::Apply,
            ClockMode::Realtime { .. } if command_tick > tick => Offer::Future,
            ClockMode::Realtime { .. } if awaits_agent => Offer::Apply,
            ClockMode::Realtime { .. } => match last.map(|l| command_tick.cmp(&l)) {
                Some(Ordering::Equal) => Offer::Duplicate,
                Some(Ordering::Less) => Offer::Stale,
                Some(Ordering::Greater) | None => Offer::Apply,
            },
        }
    }

    /// The agent flying `id` answered `command_tick` (after [`Offer::Apply`], whether or not
    /// the simulation took the command: a refused answer is an answer). An answer within
    /// the late bound of `tick` makes a silent agent waited for again.
    pub fn answered(&mut self, tick: u64, id: usize, command_tick: u64) {
        self.answered[id] = Some(self.answered[id].map_or(command_tick, |l| l.max(command_tick)));
        if command_tick + self.late_bound() >= tick {
            self.silent[id] = false;
        }
    }

    /// The agents integrating `tick` still waits for: expected, not silent, and further
    /// behind than the late bound. `expected[i]`: UAV `i` has a live agent whose commands
    /// fly it (not lost, not taken over by the failsafe).
    pub fn pending(&self, tick: u64, expected: &[bool]) -> Vec<usize> {
        let needed = tick.saturating_sub(self.late_bound());
        (0..self.answered.len())
            .filter(|&i| expected[i] && !self.silent[i] && self.answered[i].is_none_or(|a| a < needed))
            .collect()
    }

    /// The tick deadline passed with `pending` unanswered: they are silent from now on.
    pub fn deadline_missed(&mut self, pending: &[usize]) {
        for &i in pending {
            self.silent[i] = true;
        }
    }

    pub fn is_silent(&self, id: usize) -> bool {
        self.silent[id]
    }

    /// Commands missing when `tick` is integrated: expected agents that have not answered
    /// `tick` itself (real time flies their previous command, at most the late bound old).
    /// Silent agents were counted when they missed the deadline. Always 0 in lockstep, which
    /// integrates only answered ticks.
    pub fn late_at(&self, tick: u64, expected: &[bool]) -> u64 {
        (0..self.answered.len()).filter(|&i| expected[i] && !self.silent[i] && self.answered[i] != Some(tick)).count()
            as u64
    }

    /// True when every expected agent has answered `tick` itself.
    pub fn all_answered(&self, tick: u64, expected: &[bool]) -> bool {
        (0..self.answered.len()).all(|i| !expected[i] || self.answered[i] == Some(tick))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RT: ClockMode = ClockMode::Realtime { speed: 4.0 };

    #[test]
    fn lockstep_applies_only_this_ticks_first_answer() {
        let mut c = Clock::new(ClockMode::Lockstep, 2);
        assert_eq!(c.offer(5, 0, 4, false), Offer::Stale);
        assert_eq!(c.offer(5, 0, 6, false), Offer::Future);
        assert_eq!(c.offer(5, 0, 5, false), Offer::Apply);
        c.answered(5, 0, 5);
        assert_eq!(c.offer(5, 0, 5, false), Offer::Duplicate);
        assert_eq!(c.offer(5, 1, 5, false), Offer::Apply, "another agent's answer is its own");
        assert_eq!(Offer::Duplicate.reason(), Some(Reject::Duplicate));
    }

    #[test]
    fn lockstep_waits_for_every_expected_agent_until_the_deadline_marks_it_silent() {
        let mut c = Clock::new(ClockMode::Lockstep, 3);
        let expected = [true, true, false];
        assert_eq!(c.pending(0, &expected), vec![0, 1], "a lost agent (2) is not waited for");
        c.answered(0, 0, 0);
        assert_eq!(c.pending(0, &expected), vec![1]);
        c.deadline_missed(&[1]);
        assert!(c.pending(0, &expected).is_empty());
        assert!(c.pending(1, &expected).contains(&0) && !c.pending(1, &expected).contains(&1));
        // An answer for an old tick does not make it waited for again; one in time does.
        c.answered(3, 1, 2);
        assert!(c.is_silent(1));
        c.answered(3, 1, 3);
        assert!(!c.is_silent(1));
        assert_eq!(c.late_at(3, &expected), 1, "agent 0 has not answered tick 3");
    }

    #[test]
    fn real_time_flies_a_command_one_tick_old_and_waits_for_one_older() {
        let mut c = Clock::new(RT, 2);
        let expected = [true, true];
        assert_eq!(c.pending(0, &expected), vec![0, 1], "tick 0 waits for the first answers");
        c.answered(0, 0, 0);
        c.answered(0, 1, 0);
        assert!(c.pending(0, &expected).is_empty());
        c.answered(1, 0, 1);
        // Agent 1 answered tick 0 only: at tick 1 it is one tick behind, late but flown.
        assert!(c.pending(1, &expected).is_empty());
        assert_eq!(c.late_at(1, &expected), 1);
        // At tick 2 it is two behind: the clock waits for it.
        c.answered(2, 0, 2);
        assert_eq!(c.pending(2, &expected), vec![1]);
        c.answered(2, 1, 1);
        assert!(c.pending(2, &expected).is_empty(), "one tick behind again is within the bound");
        assert_eq!(c.late_at(2, &expected), 1);
        assert!(!c.all_answered(2, &expected));
        c.answered(2, 1, 2);
        assert!(c.all_answered(2, &expected));
        assert_eq!(c.late_at(2, &expected), 0);
    }

    #[test]
    fn real_time_takes_the_newest_answer_and_a_rejoined_agents_first_one() {
        let mut c = Clock::new(RT, 1);
        c.answered(4, 0, 4);
        assert_eq!(c.offer(5, 0, 4, false), Offer::Duplicate);
        assert_eq!(c.offer(5, 0, 3, false), Offer::Stale);
        assert_eq!(c.offer(5, 0, 5, false), Offer::Apply);
        assert_eq!(c.offer(5, 0, 6, false), Offer::Future);
        assert_eq!(c.offer(5, 0, 4, true), Offer::Apply, "a rejoined agent takes back with its first command");
    }

    #[test]
    fn a_silent_agent_in_real_time_is_waited_for_again_once_within_the_bound() {
        let mut c = Clock::new(RT, 1);
        let expected = [true];
        c.answered(0, 0, 0);
        assert_eq!(c.pending(9, &expected), vec![0]);
        c.deadline_missed(&[0]);
        assert!(c.pending(9, &expected).is_empty());
        assert_eq!(c.late_at(9, &expected), 0, "a silent agent was counted at its deadline");
        c.answered(12, 0, 10);
        assert!(c.is_silent(0), "two ticks behind is not in time");
        c.answered(12, 0, 11);
        assert!(!c.is_silent(0));
        assert!(c.pending(12, &expected).is_empty());
    }
}
