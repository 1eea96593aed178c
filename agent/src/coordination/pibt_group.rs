//! `pibt_group` (docs/coordination.md §16): a UAV that sees the same configuration of itself
//! and its neighbours come back, without having come closer to its goal in between, is cycling
//! with them; one that, off its goal, sees nothing in its region move for 20 turns is stuck
//! with them. Either searches a joint plan for the UAVs it can see inside the cells round it
//! ([`super::super::group::search`]) and hands it out one step at a time in its intent; a UAV
//! listed in a neighbour's step flies to its cell instead of deciding by PIBT. When there is
//! no plan, or the plan stalls, PIBT goes on as before.

use swarm_common::grid::Cell;
use swarm_common::intent::{Directive, Moves, UavId};
use swarm_common::params::PolicyKind;

use super::super::group::{search_growing, Bounds, Member, Outcome};
use super::super::{CoordEvent, CoordInput, GroupSearched, SearchCause};
use super::Pibt;

/// What a UAV has seen since it last came closer to its goal.
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct Watch {
    /// The fewest steps to its goal it has ever been (none yet: `None`).
    best: Option<u32>,
    /// The configurations of the UAVs in its region, oldest first, each different from the one
    /// before.
    seen: Vec<Vec<(UavId, Cell)>>,
    /// When the last of them was first seen [s].
    since: f64,
    /// No search before this time [s].
    quiet_until: f64,
}

/// A group plan this UAV leads.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Lead {
    /// The members, this UAV among them, in the plan's order.
    ids: Vec<UavId>,
    plan: Vec<Vec<Cell>>,
    /// The configuration handed out (from 1).
    step: usize,
    /// When it was handed out [s].
    since: f64,
}

/// How far the region reaches from the leader: cells whose centres lie within this many cell
/// edges of its own (squared: √6 ≈ 2.45, inside the default sensing range of 3 m).
const REGION_RADIUS_SQUARED: i32 = 6;
/// Configurations remembered.
const HISTORY: usize = 64;
/// Turns with every member settled and the step not done after which the leader gives the plan
/// up (a move in stop motion takes several turns: flying counts as progress).
const STALL_TURNS: f64 = 4.0;
/// Turns after a search or a plan before the next search.
const QUIET_TURNS: f64 = 4.0;
/// Turns off its goal with nothing in its region moving after which a UAV searches as if it
/// were cycling (a move in stop motion takes about five turns).
const STILL_TURNS: f64 = 20.0;

fn in_region(centre: Cell, c: Cell) -> bool {
    let d = centre.delta(c);
    d.iter().map(|v| v * v).sum::<i32>() <= REGION_RADIUS_SQUARED
}

impl Pibt {
    pub(super) fn groups(&self) -> bool {
        self.policy.kind == PolicyKind::PibtGroup
    }

    /// The goal it publishes for a leader to plan with (`pibt_group` only).
    pub(super) fn published_goal(&self) -> Option<Cell> {
        self.groups().then_some(self.goal)
    }

    /// The step of its plan it hands out.
    pub(super) fn directive(&self) -> Option<Directive> {
        let lead = self.lead.as_ref()?;
        let moves: Vec<(UavId, Cell)> = lead.ids.iter().copied().zip(lead.plan[lead.step].iter().copied()).collect();
        Some(Directive {
            step: u16::try_from(lead.step).unwrap_or(u16::MAX),
            moves: Moves::from_slice(&moves).expect("a group has at most Moves::CAPACITY members"),
        })
    }

    /// Settled in `cell`: the cell a group plan hands it this tick (its own plan, or the
    /// highest-ranked neighbour's that lists it), or `None` to decide by PIBT.
    pub(super) fn group_step(&mut self, cell: Cell, input: &CoordInput, events: &mut Vec<CoordEvent>) -> Option<Cell> {
        let me = self.own_priority();
        let me_key = (me.since, me.origin, self.id);
        let others = || input.neighbours.iter().filter(|n| n.id != self.id);
        // The steps the neighbours hand out, each with its leader's precedence.
        let handed: Vec<((u64, UavId, UavId), Directive)> = others()
            .filter_map(|n| {
                let i = n.intent?;
                Some((i.precedence(n.id), i.push?.group?))
            })
            .collect();
        if let Some(lead) = &self.lead {
            // A higher-ranked leader planning for this UAV or one of its members wins.
            let overruled = handed
                .iter()
                .any(|(key, d)| *key < me_key && d.moves.as_slice().iter().any(|(id, _)| lead.ids.contains(id)));
            if overruled {
                self.lead = None;
                events.push(CoordEvent::GroupPlanEnded { completed: false });
            } else {
                return self.lead_step(cell, input, events);
            }
        }
        let followed = handed.iter().filter_map(|(key, d)| Some((*key, d.cell_of(self.id)?))).min_by_key(|&(k, _)| k);
        if let Some((_, c)) = followed {
            if c == cell || cell.neighbours6().contains(&c) {
                self.watch.seen.clear();
                return Some(c);
            }
        }
        if let Some(cause) = self.stalled(cell, input) {
            return self.start_lead(cell, input, cause, events);
        }
        None
    }

    /// Remembers the configuration of its region; whether to search: when one seen before
    /// comes back, or when off its goal it has seen the same one for [`STILL_TURNS`].
    fn stalled(&mut self, cell: Cell, input: &CoordInput) -> Option<SearchCause> {
        let steps = self.field().steps(cell);
        let still_for = STILL_TURNS * self.policy.turn_time;
        let off_goal = cell != self.goal;
        let watch = &mut self.watch;
        if watch.best.is_none_or(|b| steps < b) {
            watch.best = Some(steps);
            watch.seen.clear();
        }
        let mut config: Vec<(UavId, Cell)> = input
            .neighbours
            .iter()
            .filter(|n| n.id != self.id)
            .filter_map(|n| Some((n.id, n.intent?.occupied)))
            .filter(|&(_, c)| in_region(cell, c))
            .chain(std::iter::once((self.id, cell)))
            .collect();
        config.sort_unstable();
        let quiet = input.time < watch.quiet_until;
        if watch.seen.last() == Some(&config) {
            let still = off_goal && input.time >= watch.since + still_for;
            return (still && !quiet).then_some(SearchCause::Still);
        }
        let again = watch.seen.contains(&config);
        if watch.seen.len() == HISTORY {
            watch.seen.remove(0);
        }
        watch.seen.push(config);
        watch.since = input.time;
        (again && !quiet).then_some(SearchCause::Cycle)
    }

    /// Searches a plan for the settled UAVs of its region and, if there is one that moves
    /// anybody, leads it.
    fn start_lead(
        &mut self,
        cell: Cell,
        input: &CoordInput,
        cause: SearchCause,
        events: &mut Vec<CoordEvent>,
    ) -> Option<Cell> {
        let room = self.room;
        let others = || input.neighbours.iter().filter(|n| n.id != self.id);
        // Members: this UAV, the settled `pibt_group` neighbours on its own shortest path in
        // the region (nearest first), then the nearest others.
        let on_path = |c: Cell| self.plan.iter().take_while(|&&p| in_region(cell, p)).position(|&p| p == c);
        let mut candidates: Vec<((bool, usize, i32), UavId, Cell, Cell)> = others()
            .filter_map(|n| {
                let i = n.intent?;
                let goal = i.push?.goal?;
                // Not flying to a cell (in continuous motion it may still be leaving the cells of its
                // trail: the commit check waits for them).
                let settled = i.target.is_none();
                let d: i32 = cell.delta(i.occupied).iter().map(|v| v.abs()).sum();
                let rank = match on_path(i.occupied) {
                    Some(at) => (false, at, d),
                    None => (true, 0, d),
                };
                (settled && in_region(cell, i.occupied)).then_some((rank, n.id, i.occupied, goal))
            })
            .collect();
        candidates.sort_unstable();
        candidates.truncate(Moves::CAPACITY - 1);
        // A goal outside the region: the member may end anywhere in it.
        let member = |id, start, goal: Cell| Member { id, start, goal: in_region(cell, goal).then_some(goal) };
        let mut members = vec![member(self.id, cell, self.goal)];
        members.extend(candidates.iter().map(|&(_, id, start, goal)| member(id, start, goal)));
        // Everybody else, and whatever it holds, is in the way.
        let blocked: Vec<Cell> = others()
            .filter(|n| !members.iter().any(|m| m.id == n.id))
            .flat_map(|n| {
                n.cell.into_iter().chain(n.intent.into_iter().flat_map(|i| i.held_cells().collect::<Vec<_>>()))
            })
            .collect();
        let map = input.map;
        let region = |c: Cell| in_region(cell, c) && !map.is_known_obstacle(c) && !blocked.contains(&c);
        // The UAVs in its way first, then one more at a time.
        let in_the_way = candidates.iter().take_while(|c| !c.0 .0).count();
        let (outcome, planned) = search_growing(room, &region, &members, 1 + in_the_way.max(1), Bounds::DEFAULT);
        members.truncate(planned);
        self.watch.seen.clear();
        self.watch.quiet_until = input.time + QUIET_TURNS * self.policy.turn_time;
        let searched = match &outcome {
            Outcome::Plan(plan) => GroupSearched::Plan { steps: plan.len() as u32 - 1 },
            Outcome::NoPlan => GroupSearched::NoPlan,
            Outcome::OverBudget => GroupSearched::OverBudget,
        };
        events.push(CoordEvent::GroupSearch { cause, members: planned as u32, outcome: searched });
        match outcome {
            Outcome::Plan(plan) if plan.len() > 1 => {
                let ids = members.iter().map(|m| m.id).collect();
                self.lead = Some(Lead { ids, plan, step: 1, since: input.time });
                self.lead_step(cell, input, events)
            }
            _ => None,
        }
    }

    /// Leading: moves on to the next step once every member is in its cell, ends the plan
    /// after the last, and gives it up when a member is out of sight or a step stalls.
    fn lead_step(&mut self, cell: Cell, input: &CoordInput, events: &mut Vec<CoordEvent>) -> Option<Cell> {
        let lead = self.lead.as_mut().expect("leading");
        // Where each member is settled (`None` while it flies), or `None` when out of sight.
        let at = |id: UavId| -> Option<Option<Cell>> {
            if id == self.id {
                return Some(Some(cell));
            }
            let n = input.neighbours.iter().find(|n| n.id == id)?;
            let i = n.intent?;
            let settled = i.target.is_none();
            Some(settled.then_some(i.occupied))
        };
        let (mut lost, mut arrived, mut flying) = (false, true, false);
        for (k, &id) in lead.ids.iter().enumerate() {
            match at(id) {
                None => lost = true,
                Some(None) => (arrived, flying) = (false, true),
                Some(Some(c)) => arrived &= c == lead.plan[lead.step][k],
            }
        }
        // A member on its way is progress: a step stalls only while all are settled.
        if flying {
            lead.since = input.time;
        }
        if arrived {
            lead.step += 1;
            lead.since = input.time;
            if lead.step == lead.plan.len() {
                self.lead = None;
                self.watch.quiet_until = input.time + QUIET_TURNS * self.policy.turn_time;
                events.push(CoordEvent::GroupPlanEnded { completed: true });
                return None;
            }
        } else if lost || input.time >= lead.since + STALL_TURNS * self.policy.turn_time {
            self.lead = None;
            self.watch.quiet_until = input.time + QUIET_TURNS * self.policy.turn_time;
            events.push(CoordEvent::GroupPlanEnded { completed: false });
            return None;
        }
        let me = lead.ids.iter().position(|&id| id == self.id).expect("the leader is a member");
        Some(lead.plan[lead.step][me])
    }
}
