//! Priority inheritance with backtracking (PIBT, Okumura et al. 2019/2022), decided by each UAV
//! on what it senses and executed the way Causal-PIBT (Okumura et al. 2021) does: a UAV only
//! enters a cell nobody holds (`[policy] kind = "pibt"`).
//!
//! Every control tick a settled UAV ranks its candidate cells (its own, if not pushed, and its
//! face neighbours, by distance to the goal on its map), then stays, proposes a free cell
//! (committing under the paper policy's commit check), requests a cell a lower-ranked settled
//! neighbour holds (pushing it: priority inheritance), or refuses when pushed with nowhere to go
//! (backtracking, one hop a tick). The rules, the priorities, why two UAVs never claim one cell
//! and what PIBT guarantees on which rooms are in docs/coordination.md §10.

use swarm_common::graph::DistanceField;
use swarm_common::grid::{Cell, Room};
use swarm_common::intent::{Intent, Mode, Priority, Push, StuckReason, Trail, UavId};
use swarm_common::params::{PolicyKind, PolicyParams};

use super::swap::Corridor;
use super::{contested, intents_fresh, CoordEvent, CoordInput, CoordOutput, CoordStats, NeighbourView, Policy};
use crate::local_map::LocalMap;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Settled { cell: Cell },
    Moving { from: Cell, to: Cell },
}

/// What one decision chose.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Choice {
    Stay,
    Propose(Cell),
    Request(Cell),
    Refuse,
}

/// One UAV's state under PIBT.
#[derive(Debug, Clone)]
pub struct Pibt {
    id: UavId,
    room: Room,
    policy: PolicyParams,
    goal: Cell,
    phase: Phase,
    /// The tick it last left its goal (its own priority).
    since: u64,
    /// What it published last.
    intent: Intent,
    /// The tick from which the current proposal has been published unchanged.
    proposed_at: u64,
    /// Cells whose holders refused to vacate them for this UAV, under `refused_priority`.
    refused: Vec<Cell>,
    refused_priority: Priority,
    refused_since: f64,
    /// Distances to the goal over the local map, and the map's obstacle count they were made for.
    field: Option<(DistanceField, usize)>,
    /// Start of the current turn spent settled off the goal (waits count turns).
    idle_since: Option<f64>,
    consecutive_waits: u32,
    stats: CoordStats,
    plan: Vec<Cell>,
    /// `pibt_swap`: the cell it left for a neighbour to come into, kept clear of its own claims
    /// until that neighbour has come in or given up on it.
    yielded: Option<Yield>,
    /// `pibt_swap`: cells of neighbours parked on their goals that its distance field routes
    /// round, until it reaches its own goal.
    detour: Vec<Cell>,
    /// `pibt_make_way`: the neighbour it has left its goal for, and the cells it keeps out of
    /// until that neighbour has passed.
    making_way: Option<MakeWay>,
    /// `pibt_group`: what it has seen since it last came closer to its goal.
    watch: group_lead::Watch,
    /// `pibt_group`: the group plan it leads.
    lead: Option<group_lead::Lead>,
    /// `pibt_group`: the cell a group plan hands it this tick.
    directed: Option<Cell>,
}

/// Off its goal for a neighbour whose goal lies deeper in a dead end (docs/coordination.md
/// §15): its distance field leads to the nearest cell outside `clear`.
#[derive(Debug, Clone, PartialEq)]
struct MakeWay {
    to: UavId,
    /// The dead end beyond its goal: once the neighbour is in one of these, the way is made.
    beyond: Vec<Cell>,
    /// The dead end, the goal and the corridor out to the first cell with two ways on.
    clear: Vec<Cell>,
    /// Where the two were when one of them last moved, and when that was.
    seen: (Cell, Cell, f64),
    /// Moves it may still make before it gives up.
    moves_left: usize,
}

impl MakeWay {
    /// Turns without a move by either UAV after which it gives up and heads back for its goal.
    const PATIENCE_TURNS: f64 = 8.0;
}

/// The neighbour whose request for this UAV's cell it serves.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Server {
    id: UavId,
    /// The cell it holds.
    cell: Cell,
    /// Where it goes after this UAV's cell (`pibt_swap` only).
    next: Option<Cell>,
}

/// A cell vacated for a neighbour in a swap.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Yield {
    cell: Cell,
    to: UavId,
    /// When the retreating UAV settled in the cell it retreated to.
    since: f64,
}

impl Pibt {
    pub fn new(id: UavId, room: Room, start: Cell, goal: Cell, policy: PolicyParams) -> Self {
        let arrived = start == goal;
        let priority = Priority { since: 0, origin: id };
        let mode = if arrived { Mode::Arrived } else { Mode::Holding };
        let intent = Intent {
            rank: id,
            occupied: start,
            target: None,
            proposal: None,
            mode,
            push: Some(Push {
                goal: (policy.kind == PolicyKind::PibtGroup).then_some(goal),
                ..Push::with_priority(priority)
            }),
            trail: Trail::EMPTY,
        };
        let stats = CoordStats { path: vec![start], arrival_time: arrived.then_some(0.0), ..CoordStats::default() };
        Self {
            id,
            room,
            policy,
            goal,
            phase: Phase::Settled { cell: start },
            since: 0,
            intent,
            proposed_at: 0,
            refused: Vec::new(),
            refused_priority: priority,
            refused_since: 0.0,
            field: None,
            idle_since: None,
            consecutive_waits: 0,
            stats,
            plan: Vec::new(),
            yielded: None,
            detour: Vec::new(),
            making_way: None,
            watch: group_lead::Watch::default(),
            lead: None,
            directed: None,
        }
    }

    fn swaps(&self) -> bool {
        matches!(self.policy.kind, PolicyKind::PibtSwap | PolicyKind::PibtMakeWay | PolicyKind::PibtGroup)
    }

    fn makes_way(&self) -> bool {
        matches!(self.policy.kind, PolicyKind::PibtMakeWay | PolicyKind::PibtGroup)
    }

    fn own_priority(&self) -> Priority {
        Priority { since: self.since, origin: self.id }
    }

    fn push(&self) -> Push {
        self.intent.push.expect("a PIBT intent always carries its push")
    }

    /// The distance field for the map as it is now (rebuilt when new obstacles were sensed, or
    /// the detour changed; a detour that cuts the UAV off from its goal is dropped).
    fn refresh_field(&mut self, map: &LocalMap, cell: Cell) {
        let fresh = self.field.as_ref().is_some_and(|(_, count)| *count == map.known_count());
        if !fresh {
            if let Some(m) = &self.making_way {
                // Through the free cells but the dead end, which it never enters again (nor
                // what lies past it), to the nearest cell off the corridor.
                let (clear, beyond) = (&m.clear, &m.beyond);
                let outside: Vec<Cell> = (0..self.room.cell_count())
                    .map(|i| self.room.cell_at_index(i))
                    .filter(|c| !map.is_known_obstacle(*c) && !clear.contains(c))
                    .collect();
                let free = |c: Cell| !map.is_known_obstacle(c) && !beyond.contains(&c);
                self.field = Some((DistanceField::to_nearest(self.room, &outside, free), map.known_count()));
                self.replan(cell);
                return;
            }
            let detour = &self.detour;
            let mut field =
                DistanceField::new(self.room, self.goal, |c| !map.is_known_obstacle(c) && !detour.contains(&c));
            if !detour.is_empty() && field.steps(cell) == DistanceField::UNREACHABLE {
                self.detour.clear();
                field = DistanceField::new(self.room, self.goal, |c| !map.is_known_obstacle(c));
            }
            self.field = Some((field, map.known_count()));
            self.replan(cell);
        }
    }

    /// `pibt_swap`: when every cell one step closer is held by a neighbour parked on its goal,
    /// and pushing it would only drive it along a corridor that ends or holds this UAV's goal,
    /// route round it instead (docs/coordination.md §13).
    fn route_round_parked(&mut self, cell: Cell, input: &CoordInput) {
        let field = self.field();
        let parked = |x: Cell| {
            input.neighbours.iter().any(|n| {
                n.id != self.id
                    && n.cell == Some(x)
                    && n.intent.is_some_and(|i| i.mode == Mode::Arrived && i.occupied == x && i.target.is_none())
            })
        };
        let closer: Vec<Cell> = self.closer_cells(cell).collect();
        if closer.is_empty() || !closer.iter().all(|&x| parked(x)) {
            return;
        }
        let corridor = Corridor { room: self.room, map: input.map, parked: &parked };
        let Some(&x) = closer.iter().find(|&&x| !self.detour.contains(&x) && corridor.required(field, cell, x)) else {
            return;
        };
        self.detour.push(x);
        self.field = None;
        self.refresh_field(input.map, cell);
    }

    /// `pibt_make_way`: settled on its goal, with a neighbour next to it that wants the goal
    /// cell, and beyond the goal (seen from that neighbour) a dead end one cell wide: the
    /// neighbour's goal lies in it, and it can get there only with this UAV out of the corridor.
    /// Then it leaves for the nearest cell off the corridor (docs/coordination.md §15).
    fn consider_making_way(&mut self, cell: Cell, input: &CoordInput) {
        let others = || input.neighbours.iter().filter(|n| n.id != self.id);
        let parked = |x: Cell| parked_on_goal(input.neighbours, self.id, x);
        let corridor = Corridor { room: self.room, map: input.map, parked: &parked };
        let mut asking: Vec<(&NeighbourView, Intent)> = others()
            .filter_map(|n| Some((n, n.intent?)))
            .filter(|(n, i)| {
                n.cell == Some(i.occupied)
                    && i.target.is_none()
                    && cell.neighbours6().contains(&i.occupied)
                    && i.push.is_some_and(|p| p.wants == Some(cell) || p.request == Some(cell))
            })
            .collect();
        asking.sort_by_key(|(n, i)| i.precedence(n.id));
        for (n, i) in asking {
            let Some(beyond) = corridor.dead_end_beyond(i.occupied, cell) else { continue };
            let Some(lane) = corridor.lane_out(cell, i.occupied) else { continue };
            let clear: Vec<Cell> = beyond.iter().copied().chain(std::iter::once(cell)).chain(lane).collect();
            let moves_left = 2 * clear.len() + 8;
            self.making_way =
                Some(MakeWay { to: n.id, beyond, clear, seen: (cell, i.occupied, input.time), moves_left });
            self.field = None;
            self.refresh_field(input.map, cell);
            return;
        }
    }

    /// Ends making way once the neighbour is in the dead end or out of sight, or when neither
    /// of the two has moved for [`MakeWay::PATIENCE_TURNS`] turns, or this UAV has used up its
    /// moves (twice the cells it keeps clear, and eight).
    fn forget_making_way(&mut self, cell: Cell, input: &CoordInput) {
        let Some(m) = &mut self.making_way else { return };
        let passed = match input.neighbours.iter().find(|n| n.id == m.to).and_then(|n| n.intent) {
            Some(i) => {
                if (cell, i.occupied) != (m.seen.0, m.seen.1) {
                    m.moves_left = m.moves_left.saturating_sub(usize::from(cell != m.seen.0));
                    m.seen = (cell, i.occupied, input.time);
                }
                i.held_cells().any(|c| m.beyond.contains(&c))
            }
            None => true,
        };
        let patience = input.time >= m.seen.2 + MakeWay::PATIENCE_TURNS * self.policy.turn_time;
        if passed || patience || m.moves_left == 0 {
            self.stop_making_way(input.map, cell);
        }
    }

    /// Back from making way to the field to its goal.
    fn stop_making_way(&mut self, map: &LocalMap, cell: Cell) {
        self.making_way = None;
        self.field = None;
        self.refresh_field(map, cell);
    }

    fn field(&self) -> &DistanceField {
        &self.field.as_ref().expect("the field is refreshed before each decision").0
    }

    fn replan(&mut self, cell: Cell) {
        self.plan =
            if cell == self.goal && self.making_way.is_none() { Vec::new() } else { self.field().descent(cell) };
    }

    fn step(&mut self, input: &CoordInput) -> CoordOutput {
        let mut events = Vec::new();
        if let Phase::Moving { to, .. } = self.phase {
            if input.reached == Some(to) {
                self.enter(to, input, &mut events);
            }
        }
        if let Phase::Settled { cell } = self.phase {
            if self.makes_way() {
                self.forget_making_way(cell, input);
                if self.making_way.is_none() && cell == self.goal {
                    self.consider_making_way(cell, input);
                }
            }
            // Making way, it has given up its goal: its priority ages from the tick before; so
            // it does from the tick a group plan first directed it.
            if cell == self.goal && self.making_way.is_none() && self.directed.is_none() {
                self.since = input.tick;
            }
            self.refresh_field(input.map, cell);
            self.directed = if self.groups() { self.group_step(cell, input, &mut events) } else { None };
            if self.directed.is_some() && self.making_way.is_some() {
                // A group plan takes over from making way.
                self.stop_making_way(input.map, cell);
            }
            if self.swaps() && self.making_way.is_none() && self.directed.is_none() {
                self.route_round_parked(cell, input);
            }
            self.decide(cell, input, &mut events);
        }
        CoordOutput { setpoint: self.setpoint(), intent: self.intent, events }
    }

    fn enter(&mut self, cell: Cell, input: &CoordInput, events: &mut Vec<CoordEvent>) {
        self.phase = Phase::Settled { cell };
        self.stats.moves += 1;
        self.stats.path.push(cell);
        self.refused.clear();
        events.push(CoordEvent::Entered(cell));
        if cell == self.goal {
            self.stats.arrival_time = Some(input.time);
            events.push(CoordEvent::ArrivedAtGoal);
        }
        self.idle_since = None;
        if self.field.is_some() {
            self.replan(cell);
        }
        if let Some(y) = &mut self.yielded {
            y.since = input.time;
        }
        if cell == self.goal && !self.detour.is_empty() {
            self.detour.clear();
            self.field = None;
        }
    }

    fn decide(&mut self, cell: Cell, input: &CoordInput, events: &mut Vec<CoordEvent>) {
        let others = || input.neighbours.iter().filter(|n| n.id != self.id);
        let own = self.own_priority();
        // 1. The highest neighbour asking for this cell, if it outranks the UAV's own priority
        //    (none while a group plan directs it).
        let server = others()
            .filter(|_| self.directed.is_none())
            .filter_map(|n| Some((n, claims(n)?)))
            .filter(|(n, p)| {
                p.request == Some(cell) && p.priority < own && n.intent.is_some_and(|i| i.occupied != cell)
            })
            .min_by_key(|(n, p)| (p.priority, n.id));
        let (priority, server) = match server {
            Some((n, p)) => {
                let at = n.intent.map(|i| Server { id: n.id, cell: i.occupied, next: p.wants });
                (p.priority, at)
            }
            None => (own, None),
        };
        let serves = server.map(|s| s.id);
        // Refusals: forget them on a change of priority and once a turn; learn new ones.
        if priority != self.refused_priority || input.time >= self.refused_since + self.policy.turn_time {
            self.refused.clear();
            self.refused_priority = priority;
            self.refused_since = input.time;
        }
        let asked = self.push().request;
        if let Some(asked) = asked {
            let refused_by_holder = others().any(|n| {
                claims(n).is_some_and(|p| p.serves == Some(self.id) && p.refuses)
                    && n.intent.is_some_and(|i| i.occupied == asked)
            });
            if refused_by_holder && !self.refused.contains(&asked) {
                self.refused.push(asked);
            }
        }
        let me_key = (priority.since, priority.origin, self.id);
        self.forget_yield(input);
        let (choice, retreat_for) = match self.directed {
            Some(x) if x == cell => (Choice::Stay, None),
            Some(x) => (Choice::Propose(x), None),
            None => self.choose(cell, priority, me_key, server, input),
        };

        // 3. Publish, and commit a proposal that was published unchanged the tick before.
        let published = self.intent;
        let (proposal, request, refuses) = match choice {
            Choice::Stay => (None, None, false),
            Choice::Propose(x) => (Some(x), None, false),
            Choice::Request(x) => (None, Some(x), false),
            Choice::Refuse => (None, None, true),
        };
        if let Choice::Propose(x) = choice {
            let unchanged = published.proposal == Some(x)
                && published.push.is_some_and(|p| p.priority == priority)
                && self.proposed_at < input.tick;
            if unchanged && self.may_commit(x, &published, input) {
                self.commit(cell, x, priority, serves, retreat_for, events);
                return;
            }
            if published.proposal != Some(x) || published.push.is_some_and(|p| p.priority != priority) {
                self.proposed_at = input.tick;
            }
        }
        let mode = if cell == self.goal && self.making_way.is_none() {
            Mode::Arrived
        } else if self.field().steps(cell) == DistanceField::UNREACHABLE {
            Mode::Stuck(StuckReason::NoPath)
        } else {
            Mode::Holding
        };
        let wants = if self.swaps() { self.next_on_path(request.unwrap_or(cell)) } else { None };
        if let Mode::Stuck(reason) = mode {
            if self.stats.stuck != Some(reason) {
                self.stats.stuck = Some(reason);
                events.push(CoordEvent::Stuck(reason));
            }
        }
        self.intent = Intent {
            rank: self.id,
            occupied: cell,
            target: None,
            proposal,
            mode,
            push: Some(Push {
                priority,
                request,
                serves,
                refuses,
                wants,
                making_way: self.making_way.as_ref().map(|m| m.to),
                goal: self.published_goal(),
                group: self.directive(),
            }),
            trail: Trail::EMPTY,
        };
        self.count_waits(cell, input.time, events);
    }

    /// The cell after `cell` on its shortest path to the goal (none on the goal or cut off):
    /// what `pibt_swap` publishes as [`Push::wants`], after the cell it asks for if it asks.
    fn next_on_path(&self, cell: Cell) -> Option<Cell> {
        self.closer_cells(cell).next()
    }

    /// The face neighbours of `cell` one step closer to the goal on its map, in `neighbours6`
    /// order (none on the goal or cut off from it).
    fn closer_cells(&self, cell: Cell) -> impl Iterator<Item = Cell> + '_ {
        let field = self.field();
        let here = field.steps(cell);
        cell.neighbours6().into_iter().filter(move |&x| field.steps(x).checked_add(1) == Some(here))
    }

    /// Ends a yield once the neighbour it was for is in the cell or no longer claims it (a turn
    /// after the retreat, merely wanting it is not enough).
    fn forget_yield(&mut self, input: &CoordInput) {
        let Some(y) = self.yielded else { return };
        let still = input.neighbours.iter().find(|n| n.id == y.to).and_then(|n| n.intent).is_some_and(|i| {
            let push = i.push;
            let claims = i.target == Some(y.cell)
                || i.proposal == Some(y.cell)
                || push.is_some_and(|p| p.request == Some(y.cell));
            let wants = push.is_some_and(|p| p.wants == Some(y.cell)) && input.time < y.since + self.policy.turn_time;
            i.occupied != y.cell && (claims || wants)
        });
        if !still {
            self.yielded = None;
        }
    }

    /// lacam3's swap test: the best cell is held by a settled neighbour of lower precedence that
    /// wants this UAV's cell, the corridor ahead leaves no room to push it aside, and the one
    /// behind widens before it ends. Then the UAV retreats and the neighbour follows.
    fn swap_partner(&self, cell: Cell, best: Cell, me_key: (u64, UavId, UavId), input: &CoordInput) -> Option<UavId> {
        if best == cell {
            return None;
        }
        let others = || input.neighbours.iter().filter(|n| n.id != self.id);
        let j = others().find(|n| {
            n.cell == Some(best)
                && n.intent.is_some_and(|i| {
                    i.occupied == best
                        && i.target.is_none()
                        && i.precedence(n.id) > me_key
                        && i.push.is_some_and(|p| {
                            (p.wants == Some(cell) || p.request == Some(cell)) && p.serves.is_none_or(|s| s == self.id)
                        })
                })
        })?;
        // Making way for this UAV (`pibt_make_way`), it has walked the corridor on its own map,
        // which knows the dead end: back out for it.
        if claims(j).is_some_and(|p| p.making_way == Some(self.id)) {
            return Some(j.id);
        }
        let parked = |x: Cell| parked_on_goal(input.neighbours, self.id, x);
        let corridor = Corridor { room: self.room, map: input.map, parked: &parked };
        (corridor.required(self.field(), cell, best) && corridor.possible(best, cell)).then_some(j.id)
    }

    /// Step 2 and 3 of the module docs: the first usable candidate.
    fn choose(
        &self,
        cell: Cell,
        priority: Priority,
        me_key: (u64, UavId, UavId),
        server: Option<Server>,
        input: &CoordInput,
    ) -> (Choice, Option<UavId>) {
        let server_cell = server.map(|s| s.cell);
        let others = || input.neighbours.iter().filter(|n| n.id != self.id);
        let holder =
            |x: Cell| others().find(|n| n.cell == Some(x) || n.intent.is_some_and(|i| i.held_cells().any(|h| h == x)));
        let field = self.field();
        // Pushed from the server's cell s into c, the cell straight on, c + (c − s), is where
        // the server is likely heading next: among equally good ways out, step aside instead.
        let straight_on = server_cell.map(|s| cell.offset(cell.delta(s)));
        // Under `pibt_swap` the server says where it goes after this cell: step elsewhere first.
        let server_next = server.and_then(|s| s.next);
        let mut candidates: Vec<(u32, bool, bool, bool, u64, Cell)> = cell
            .neighbours6()
            .into_iter()
            .enumerate()
            .filter(|&(_, x)| {
                Some(x) != server_cell
                    && !input.map.is_known_obstacle(x)
                    && !input.trail.contains(&x)
                    && self.yielded.is_none_or(|y| y.cell != x)
                    && self.making_way.as_ref().is_none_or(|m| !m.beyond.contains(&x))
            })
            .map(|(_, x)| {
                let key = (Some(x) == server_next, Some(x) == straight_on, holder(x).is_some());
                (field.steps(x), key.0, key.1, key.2, tie_break(self.id, input.tick, x), x)
            })
            .filter(|&(d, ..)| d != DistanceField::UNREACHABLE)
            .collect();
        if server.is_none() {
            // Making way, any cell off the corridor will do: once off it, it stays put.
            let draw = if self.making_way.is_some() { 0 } else { tie_break(self.id, input.tick, cell) };
            candidates.push((field.steps(cell), false, false, false, draw, cell));
        }
        candidates.sort_unstable();
        let swap = match candidates.first() {
            Some(&(.., best)) if self.swaps() => self.swap_partner(cell, best, me_key, input),
            _ => None,
        };
        if swap.is_some() {
            // Retreat: the cells furthest from the goal first, otherwise in the same order.
            candidates.sort_unstable_by_key(|&(d, a, b, c, t, x)| (std::cmp::Reverse(d), a, b, c, t, x));
        }
        let retreat = |choice: Choice| (choice, swap);
        for (.., x) in candidates {
            if x == cell {
                return (Choice::Stay, None);
            }
            let reserved = others().any(|n| {
                n.intent.is_some_and(|i| {
                    let claimed = i.proposal == Some(x) || i.push.is_some_and(|p| p.request == Some(x));
                    claimed && i.precedence(n.id) < me_key
                })
            });
            if reserved {
                continue;
            }
            match holder(x) {
                None => return retreat(Choice::Propose(x)),
                Some(n) => {
                    let Some(i) = n.intent else { continue };
                    // A UAV flying out of x, or holding it only as a trail cell its sphere
                    // is leaving (continuous motion), frees it soon: ask for it, which keeps
                    // lower ranks off it meanwhile (the one leaving pays no attention).
                    let leaving = i.target.is_some_and(|t| t != x) && i.occupied == x;
                    if leaving || i.trail.as_slice().contains(&x) {
                        return retreat(Choice::Request(x));
                    }
                    let Some(p) = i.push else { continue };
                    let settled = i.target.is_none() && i.mode != Mode::Moving && n.cell == Some(i.occupied);
                    // One ranking below, or the one already pushed for this UAV (it acts with
                    // this UAV's priority now), that has not refused.
                    let pushable = p.priority > priority || p.serves == Some(self.id);
                    if settled && i.occupied == x && pushable && !self.refused.contains(&x) {
                        return retreat(Choice::Request(x));
                    }
                }
            }
        }
        if server.is_some() {
            (Choice::Refuse, None)
        } else {
            (Choice::Stay, None)
        }
    }

    /// The paper's commit check (docs/coordination.md §5), with the intent published last tick.
    fn may_commit(&self, x: Cell, published: &Intent, input: &CoordInput) -> bool {
        intents_fresh(input.neighbours, self.id, self.proposed_at, input.tick)
            && !contested(input.neighbours, self.id, published, x, self.policy.downwash_clearance)
    }

    fn commit(
        &mut self,
        from: Cell,
        to: Cell,
        priority: Priority,
        serves: Option<UavId>,
        retreat_for: Option<UavId>,
        events: &mut Vec<CoordEvent>,
    ) {
        self.phase = Phase::Moving { from, to };
        self.consecutive_waits = 0;
        self.idle_since = None;
        self.stats.stuck = None;
        if let Some(at) = self.plan.iter().position(|&c| c == to) {
            self.plan.drain(..at);
        } else {
            self.plan = self.field().descent(to);
        }
        self.intent = Intent {
            rank: self.id,
            occupied: from,
            target: Some(to),
            proposal: None,
            mode: Mode::Moving,
            push: Some(Push {
                priority,
                request: None,
                serves,
                refuses: false,
                wants: None,
                making_way: self.making_way.as_ref().map(|m| m.to),
                goal: self.published_goal(),
                group: self.directive(),
            }),
            trail: Trail::EMPTY,
        };
        // A retreat for a swap: keep the cell left clear for the neighbour it was for.
        if let Some(j) = retreat_for {
            self.yielded = Some(Yield { cell: from, to: j, since: f64::INFINITY });
        }
        events.push(CoordEvent::Committed(to));
    }

    /// A turn settled off the goal without a commit is a wait.
    fn count_waits(&mut self, cell: Cell, time: f64, events: &mut Vec<CoordEvent>) {
        if cell == self.goal {
            self.idle_since = None;
            return;
        }
        let since = *self.idle_since.get_or_insert(time);
        if time >= since + self.policy.turn_time {
            self.idle_since = Some(since + self.policy.turn_time);
            self.stats.waits += 1;
            self.consecutive_waits += 1;
            events.push(CoordEvent::Waited { turns: self.consecutive_waits });
        }
    }
}

/// PIBT breaks ties between equally good cells at random, which keeps two UAVs from pushing
/// each other round the same cycle for ever; here the draw is a hash of (UAV, tick, cell), so
/// a lockstep run is still the same run every time.
fn tie_break(id: UavId, tick: u64, cell: Cell) -> u64 {
    let [i, j, k] = cell.0.map(|v| u64::from(v as u32));
    let mut z = (u64::from(id) << 32 ^ tick).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (i | j << 21 | k << 42);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Whether a neighbour (other than `me`) sits settled in `x` on its own goal: a wall at a dead
/// end for the corridor walks (docs/coordination.md §13).
fn parked_on_goal(neighbours: &[NeighbourView], me: UavId, x: Cell) -> bool {
    neighbours
        .iter()
        .filter(|n| n.id != me)
        .any(|n| n.intent.is_some_and(|i| i.mode == Mode::Arrived && i.occupied == x && i.target.is_none()))
}

/// A neighbour's PIBT claims, if it makes any.
fn claims(n: &NeighbourView) -> Option<Push> {
    n.intent?.push
}

impl Policy for Pibt {
    fn step(&mut self, input: &CoordInput) -> CoordOutput {
        Pibt::step(self, input)
    }

    fn intent(&self) -> Intent {
        self.intent
    }

    fn setpoint(&self) -> Cell {
        match self.phase {
            Phase::Settled { cell } => cell,
            Phase::Moving { to, .. } => to,
        }
    }

    fn goal(&self) -> Cell {
        self.goal
    }

    fn current_goal(&self) -> Cell {
        self.goal
    }

    fn stats(&self) -> &CoordStats {
        &self.stats
    }

    fn plan(&self) -> &[Cell] {
        &self.plan
    }

    fn boxed_clone(&self) -> Box<dyn Policy> {
        Box::new(self.clone())
    }
}

#[path = "pibt_group.rs"]
mod group_lead;

#[cfg(test)]
#[path = "pibt_tests.rs"]
mod tests;
