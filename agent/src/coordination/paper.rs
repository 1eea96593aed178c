//! The paper's decision logic (`[policy] kind = "paper"`) as a pure state machine, one per UAV:
//! which cell to fly to next, when to wait, and the temporary-goal stalemate rule.
//!
//! Each control tick the agent passes a [`CoordInput`] (its state, its remembered obstacles,
//! the neighbours it senses with the intents the world relayed, the predicted cells) and gets
//! back the cell to fly to, the [`Intent`] to broadcast and what happened. A UAV is Holding,
//! Proposing, Moving or Arrived; it waits in turns, moves its goal to goal + e1 after more than
//! `policy.max_wait` waits, and reports a [`StuckReason`] when it cannot go on. The states, the
//! rules and why no two UAVs ever claim one cell are in docs/coordination.md §5–§7. Decisions
//! iterate neighbours in the order given and sorted cell lists, never a hash order.

use swarm_common::grid::{Cell, Room};
use swarm_common::intent::{Intent, Mode, StuckReason, Trail, UavId};
use swarm_common::params::{PolicyParams, TemporaryGoal};

use super::{contested, intents_fresh, CoordEvent, CoordInput, CoordOutput, CoordStats, Policy};
use crate::astar::Planner;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Holding { cell: Cell },
    Proposing { cell: Cell, next: Cell, tick: u64, time: f64 },
    Moving { from: Cell, to: Cell },
    Arrived { cell: Cell },
}

/// One UAV's coordination state under the paper's rules.
#[derive(Debug, Clone)]
pub struct Paper {
    id: UavId,
    rank: u32,
    room: Room,
    policy: PolicyParams,
    goal: Cell,
    temporary_goal: Option<Cell>,
    phase: Phase,
    consecutive_waits: u32,
    /// Earliest time of the next decision while Holding.
    decide_at: f64,
    stats: CoordStats,
    planner: Planner,
    /// The last A* path planned, from the cell it was planned at to the goal of that time.
    plan: Vec<Cell>,
}

impl Paper {
    /// A UAV at `start` heading for `goal` (both cells of `room`); `rank` 0 is the highest
    /// priority, ties broken by the lower id.
    pub fn new(id: UavId, rank: u32, room: Room, start: Cell, goal: Cell, policy: PolicyParams) -> Self {
        let arrived = start == goal;
        let phase = if arrived { Phase::Arrived { cell: start } } else { Phase::Holding { cell: start } };
        let stats = CoordStats { path: vec![start], arrival_time: arrived.then_some(0.0), ..CoordStats::default() };
        Self {
            id,
            rank,
            room,
            policy,
            goal,
            temporary_goal: None,
            phase,
            consecutive_waits: 0,
            decide_at: f64::NEG_INFINITY,
            stats,
            planner: Planner::new(room),
            plan: Vec::new(),
        }
    }

    /// The goal planned for right now: the temporary one while active.
    pub fn current_goal(&self) -> Cell {
        self.temporary_goal.unwrap_or(self.goal)
    }

    /// The cell whose centre the controller should fly to.
    pub fn setpoint(&self) -> Cell {
        match self.phase {
            Phase::Holding { cell } | Phase::Proposing { cell, .. } | Phase::Arrived { cell } => cell,
            Phase::Moving { to, .. } => to,
        }
    }

    /// The claim this UAV makes right now (what [`Coordinator::step`] last returned, or the
    /// initial claim before the first step).
    pub fn intent(&self) -> Intent {
        let holding = self.stats.stuck.map_or(Mode::Holding, Mode::Stuck);
        let (occupied, target, proposal, mode) = match self.phase {
            Phase::Holding { cell } => (cell, None, None, holding),
            Phase::Proposing { cell, next, .. } => (cell, None, Some(next), holding),
            Phase::Moving { from, to } => (from, Some(to), None, Mode::Moving),
            Phase::Arrived { cell } => (cell, None, None, Mode::Arrived),
        };
        Intent { rank: self.rank, occupied, target, proposal, mode, push: None, trail: Trail::EMPTY }
    }

    /// Advances the state machine by one control tick.
    pub fn step(&mut self, input: &CoordInput) -> CoordOutput {
        let mut events = Vec::new();
        if let Phase::Moving { to, .. } = self.phase {
            if input.reached == Some(to) {
                self.enter(to, input.time, &mut events);
            }
        }
        match self.phase {
            Phase::Holding { cell } if input.time >= self.decide_at => self.decide(cell, input, &mut events),
            Phase::Proposing { cell, next, tick, time } if input.tick > tick => {
                self.confirm(cell, next, tick, time, input, &mut events)
            }
            Phase::Holding { .. } | Phase::Proposing { .. } | Phase::Moving { .. } | Phase::Arrived { .. } => {}
        }
        CoordOutput { setpoint: self.setpoint(), intent: self.intent(), events }
    }

    fn enter(&mut self, cell: Cell, time: f64, events: &mut Vec<CoordEvent>) {
        self.stats.moves += 1;
        self.stats.path.push(cell);
        events.push(CoordEvent::Entered(cell));
        if self.temporary_goal.take().is_some() {
            events.push(CoordEvent::GoalRestored);
        }
        if cell == self.goal {
            self.plan.clear();
            self.phase = Phase::Arrived { cell };
            self.stats.arrival_time = Some(time);
            events.push(CoordEvent::ArrivedAtGoal);
        } else {
            // The same tick's decision plans afresh from this cell.
            self.phase = Phase::Holding { cell };
            self.decide_at = time;
        }
    }

    fn decide(&mut self, cell: Cell, input: &CoordInput, events: &mut Vec<CoordEvent>) {
        if self.temporary_goal == Some(cell) {
            self.temporary_goal = None;
            events.push(CoordEvent::GoalRestored);
        }
        match self.first_step(cell, input) {
            Some(next) => self.phase = Phase::Proposing { cell, next, tick: input.tick, time: input.time },
            None => self.wait(cell, input, events),
        }
    }

    fn confirm(
        &mut self,
        cell: Cell,
        next: Cell,
        t0: u64,
        proposed_at: f64,
        input: &CoordInput,
        events: &mut Vec<CoordEvent>,
    ) {
        if !intents_fresh(input.neighbours, self.id, t0, input.tick) {
            if input.time >= proposed_at + self.policy.turn_time {
                self.wait(cell, input, events);
            }
            return;
        }
        let contested = contested(input.neighbours, self.id, &self.intent(), next, self.policy.downwash_clearance);
        if contested || self.first_step(cell, input) != Some(next) {
            self.wait(cell, input, events);
        } else {
            self.phase = Phase::Moving { from: cell, to: next };
            self.consecutive_waits = 0;
            self.stats.stuck = None;
            events.push(CoordEvent::Committed(next));
        }
    }

    /// The first step of a path from `cell` to the current goal around everything in the
    /// way, or `None` when there is no such path.
    fn first_step(&mut self, cell: Cell, input: &CoordInput) -> Option<Cell> {
        let me = self.intent();
        let mut in_the_way: Vec<Cell> = input.predicted.to_vec();
        in_the_way.extend_from_slice(input.trail);
        for n in input.neighbours.iter().filter(|n| n.id != self.id) {
            in_the_way.extend(n.cell);
            if let Some(i) = n.intent {
                in_the_way.extend(i.held_cells());
                if i.outranks(n.id, &me, self.id) {
                    in_the_way.extend(i.proposal);
                }
            }
        }
        in_the_way.sort_unstable();
        in_the_way.dedup();
        let map = input.map;
        let blocked = |c: Cell| map.is_known_obstacle(c) || in_the_way.binary_search(&c).is_ok();
        match self.planner.plan(cell, self.current_goal(), blocked) {
            Ok(path) => {
                self.plan = path;
                self.plan.get(1).copied()
            }
            Err(_) => {
                self.plan.clear();
                None
            }
        }
    }

    fn wait(&mut self, cell: Cell, input: &CoordInput, events: &mut Vec<CoordEvent>) {
        self.phase = Phase::Holding { cell };
        self.decide_at = input.time + self.policy.turn_time;
        self.stats.waits += 1;
        self.consecutive_waits += 1;
        events.push(CoordEvent::Waited { turns: self.consecutive_waits });

        let map = input.map;
        let reason = if self.temporary_goal.is_some_and(|t| map.is_known_obstacle(t)) {
            self.temporary_goal = None;
            events.push(CoordEvent::GoalRestored);
            Some(StuckReason::TemporaryGoalInObstacle)
        } else if self.planner.plan(cell, self.current_goal(), |c| map.is_known_obstacle(c)).is_err() {
            Some(StuckReason::NoPath)
        } else if self.consecutive_waits > self.policy.max_wait && self.temporary_goal.is_none() {
            let candidate = match self.policy.temporary_goal {
                TemporaryGoal::Goal => self.goal.step(0, 1),
                TemporaryGoal::Position => cell.step(0, 1),
            };
            if !self.room.contains(candidate) {
                Some(StuckReason::TemporaryGoalOutOfRoom)
            } else if map.is_known_obstacle(candidate) {
                Some(StuckReason::TemporaryGoalInObstacle)
            } else {
                self.temporary_goal = Some(candidate);
                self.stats.temporary_goals += 1;
                events.push(CoordEvent::TemporaryGoal { goal: candidate });
                None
            }
        } else {
            None
        };
        let reason = reason.or_else(|| {
            let no_progress = self.consecutive_waits >= self.policy.stuck_after;
            no_progress.then_some(self.stats.stuck.unwrap_or(StuckReason::NoProgress))
        });
        if let Some(reason) = reason {
            if self.stats.stuck != Some(reason) {
                self.stats.stuck = Some(reason);
                events.push(CoordEvent::Stuck(reason));
            }
        }
    }
}

impl Policy for Paper {
    fn step(&mut self, input: &CoordInput) -> CoordOutput {
        Paper::step(self, input)
    }

    fn intent(&self) -> Intent {
        Paper::intent(self)
    }

    fn setpoint(&self) -> Cell {
        Paper::setpoint(self)
    }

    fn goal(&self) -> Cell {
        self.goal
    }

    fn current_goal(&self) -> Cell {
        Paper::current_goal(self)
    }

    fn stats(&self) -> &CoordStats {
        &self.stats
    }

    /// The A* path last planned, from the cell the UAV occupies (the one it flies from while
    /// moving): the cells still ahead of it as it knows them now (empty before the first plan,
    /// once arrived, or when no path was found).
    fn plan(&self) -> &[Cell] {
        &self.plan
    }

    fn boxed_clone(&self) -> Box<dyn Policy> {
        Box::new(self.clone())
    }
}

#[cfg(test)]
#[path = "paper_tests.rs"]
mod tests;
