//! How each UAV decides where to fly next, among the UAVs it senses: a policy is a pure state
//! machine, one per UAV, stepped once a control tick with what that UAV was sent (its state,
//! its remembered obstacles, its neighbours with the intents the world relayed) and its own
//! memory. It answers with the cell to fly to and the [`Intent`] to broadcast. The world
//! relays and integrates; it decides nothing for a UAV.
//!
//! The policies, one file each, chosen by `[policy] kind`:
//! - [`paper`]: the paper's turn-based priorities and temporary-goal stalemate rule
//!   (docs/coordination.md §5–§7).
//! - [`pibt`]: priority inheritance with backtracking, decided locally
//!   (docs/coordination.md §10), and with `pibt_swap` its swap operation ([`swap`], §13).
//!
//! A new policy implements [`Policy`] in its own file and gets one arm in
//! [`Coordinator::new`].

use swarm_common::grid::{Cell, Room};
use swarm_common::intent::{Intent, StuckReason, UavId};
use swarm_common::params::{PolicyKind, PolicyParams};

use crate::local_map::LocalMap;

pub mod group;
pub mod paper;
pub mod pibt;
pub mod swap;

/// What every coordination policy offers its UAV's onboard loop.
pub trait Policy: Send {
    /// Advances the policy by one control tick.
    fn step(&mut self, input: &CoordInput) -> CoordOutput;
    /// The claim the UAV makes right now (what `step` last returned, or the initial claim).
    fn intent(&self) -> Intent;
    /// The cell whose centre the controller flies to.
    fn setpoint(&self) -> Cell;
    /// The real goal.
    fn goal(&self) -> Cell;
    /// The goal planned for right now (a temporary one while active).
    fn current_goal(&self) -> Cell;
    fn stats(&self) -> &CoordStats;
    /// The path the UAV expects to fly from the cell it occupies or flies to (for recordings).
    fn plan(&self) -> &[Cell];
    fn boxed_clone(&self) -> Box<dyn Policy>;
}

/// One UAV's coordination, under the policy its scenario names.
pub struct Coordinator {
    id: UavId,
    policy: Box<dyn Policy>,
}

impl Clone for Coordinator {
    fn clone(&self) -> Self {
        Self { id: self.id, policy: self.policy.boxed_clone() }
    }
}

impl std::fmt::Debug for Coordinator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Coordinator").field("id", &self.id).field("intent", &self.policy.intent()).finish()
    }
}

impl Coordinator {
    /// A UAV at `start` heading for `goal` (both cells of `room`); `rank` 0 is the highest
    /// static priority, ties broken by the lower id.
    pub fn new(id: UavId, rank: u32, room: Room, start: Cell, goal: Cell, policy: PolicyParams) -> Self {
        let policy: Box<dyn Policy> = match policy.kind {
            PolicyKind::Paper => Box::new(paper::Paper::new(id, rank, room, start, goal, policy)),
            PolicyKind::Pibt | PolicyKind::PibtSwap | PolicyKind::PibtMakeWay | PolicyKind::PibtGroup => {
                Box::new(pibt::Pibt::new(id, room, start, goal, policy))
            }
        };
        Self { id, policy }
    }

    pub fn id(&self) -> UavId {
        self.id
    }

    pub fn step(&mut self, input: &CoordInput) -> CoordOutput {
        self.policy.step(input)
    }

    pub fn intent(&self) -> Intent {
        self.policy.intent()
    }

    pub fn setpoint(&self) -> Cell {
        self.policy.setpoint()
    }

    pub fn goal(&self) -> Cell {
        self.policy.goal()
    }

    pub fn current_goal(&self) -> Cell {
        self.policy.current_goal()
    }

    pub fn stats(&self) -> &CoordStats {
        self.policy.stats()
    }

    pub fn plan(&self) -> &[Cell] {
        self.policy.plan()
    }
}

/// The first half of the commit check both policies make (docs/coordination.md §5): every
/// neighbour that sends intents has one from the tick before `tick` at least, and none older
/// than the proposal's tick `proposed`. Then two UAVs that commit in the same tick have both
/// seen each other's proposals of that previous tick. An older intent (a late command in real
/// time, a missed lockstep deadline) cannot tell whether the neighbour has since proposed the
/// same cell, so it blocks the commit.
pub(crate) fn intents_fresh(neighbours: &[NeighbourView], me: UavId, proposed: u64, tick: u64) -> bool {
    let needed = proposed.max(tick.saturating_sub(1));
    neighbours.iter().filter(|n| n.id != me).all(|n| n.intent.is_none() || n.intent_tick >= needed)
}

/// The second half: some neighbour is in `cell`, holds it, or proposes it and outranks `intent`,
/// the claim this UAV published (as `me`). With a downwash clearance of k cells
/// (`[policy] downwash_clearance`, docs/coordination.md §14), a neighbour's cell k or fewer
/// cells straight above or below `cell` counts as `cell` itself: no UAV commits into another's
/// wake, nor over another.
pub(crate) fn contested(neighbours: &[NeighbourView], me: UavId, intent: &Intent, cell: Cell, clearance: u32) -> bool {
    let covers =
        |c: Cell| c == cell || (c.0[0] == cell.0[0] && c.0[1] == cell.0[1] && c.0[2].abs_diff(cell.0[2]) <= clearance);
    neighbours.iter().filter(|n| n.id != me).any(|n| {
        n.cell.is_some_and(covers)
            || n.intent.is_some_and(|i| {
                i.held_cells().any(covers) || (i.proposal.is_some_and(covers) && i.outranks(n.id, intent, me))
            })
    })
}

/// One sensed neighbour, as the world relayed it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeighbourView {
    pub id: UavId,
    /// The cell containing its position (`None` outside the room).
    pub cell: Option<Cell>,
    /// Its latest relayed intent, if any has arrived.
    pub intent: Option<Intent>,
    /// The tick at which `intent` was published.
    pub intent_tick: u64,
}

/// What the coordinator sees at one control tick.
#[derive(Debug, Clone, Copy)]
pub struct CoordInput<'a> {
    pub tick: u64,
    /// Simulated time [s].
    pub time: f64,
    /// The cell the UAV has reached, as its motion decides (docs/coordination.md §11): in stop
    /// motion the cell it has settled in ([`Room::settled_cell`]); in continuous motion also a
    /// cell it is still flying to, once it may hold cells beyond it. A policy flying to a cell
    /// enters it when it is `reached`.
    pub reached: Option<Cell>,
    /// Continuous motion: cells the UAV may not fly into (empty in stop motion): those it still
    /// holds behind the one it occupies ([`Intent::trail`]) and those it released a tick or two
    /// ago ([`crate::motion::Motion::barred`]).
    pub trail: &'a [Cell],
    pub map: &'a LocalMap,
    pub neighbours: &'a [NeighbourView],
    /// Predicted next cells of neighbours (see [`crate::prediction`]), avoided when planning.
    pub predicted: &'a [Cell],
}

/// The coordinator's answer for one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct CoordOutput {
    /// The cell whose centre the controller flies to.
    pub setpoint: Cell,
    /// The claim to broadcast, stamped with this tick by the caller.
    pub intent: Intent,
    pub events: Vec<CoordEvent>,
}

/// Something worth logging or counting that happened during a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CoordEvent {
    /// Settled in a new cell.
    Entered(Cell),
    /// The cell entered is the real goal.
    ArrivedAtGoal,
    /// Waited a turn; `turns` is the number of consecutive waits so far.
    Waited { turns: u32 },
    /// The stalemate rule moved the goal temporarily to `goal`.
    TemporaryGoal { goal: Cell },
    /// The real goal is the goal again.
    GoalRestored,
    /// The UAV reports it cannot make progress (emitted when the reason changes).
    Stuck(StuckReason),
    /// Committed to fly to this cell.
    Committed(Cell),
    /// `pibt_group`: it found itself cycling, or standing still off its goal, and searched a
    /// joint plan for `members` UAVs.
    GroupSearch { cause: SearchCause, members: u32, outcome: GroupSearched },
    /// `pibt_group`: the plan it led is done (`completed`) or given up.
    GroupPlanEnded { completed: bool },
}

/// Why a UAV searched a group plan (docs/coordination.md §16).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SearchCause {
    /// A configuration of its region came back without it coming closer to its goal.
    Cycle,
    /// Off its goal, it saw nothing in its region move for a while.
    Still,
}

/// What a group search found (docs/coordination.md §16).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GroupSearched {
    /// A plan of this many steps (none: everybody with a goal in the region is on it).
    Plan { steps: u32 },
    /// None inside the region: PIBT goes on.
    NoPlan,
    /// None within the budget of expansions: PIBT goes on.
    OverBudget,
}

/// Counters for the run summary (docs/files.md §3).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CoordStats {
    pub moves: u32,
    pub waits: u32,
    pub temporary_goals: u32,
    /// The cells occupied, in order, start first.
    pub path: Vec<Cell>,
    /// Simulated time [s] of settling in the goal.
    pub arrival_time: Option<f64>,
    /// Why the UAV is stuck right now (cleared by its next commit).
    pub stuck: Option<StuckReason>,
}

#[cfg(test)]
mod tests {
    use swarm_common::intent::{Mode, Trail};

    use super::*;

    fn c(i: i32) -> Cell {
        Cell::new(i, 0, 0)
    }

    fn intent(rank: u32, occupied: Cell, target: Option<Cell>, proposal: Option<Cell>) -> Intent {
        Intent { rank, occupied, target, proposal, mode: Mode::Holding, push: None, trail: Trail::EMPTY }
    }

    fn view(id: UavId, cell: Option<Cell>, intent: Option<Intent>, intent_tick: u64) -> NeighbourView {
        NeighbourView { id, cell, intent, intent_tick }
    }

    #[test]
    fn with_a_downwash_clearance_a_neighbour_straight_above_or_below_contests_the_cell() {
        let at = |z: i32| Cell::new(3, 3, z);
        let target = at(4);
        let mine = intent(5, Cell::new(2, 3, 4), None, Some(target));
        let contested = |n: NeighbourView, k: u32| contested(&[n], 1, &mine, target, k);
        let settled = |cell: Cell| view(2, Some(cell), Some(intent(9, cell, None, None)), 0);
        for (z, k, expected) in [
            (5, 0, false),
            (5, 1, true),
            (3, 1, true),
            (6, 1, false),
            (6, 2, true),
            (2, 2, true),
            (1, 2, false),
            (7, 3, true),
        ] {
            assert_eq!(contested(settled(at(z)), k), expected, "neighbour at z = {z}, clearance {k}");
        }
        assert!(!contested(settled(Cell::new(4, 3, 5)), 3), "a column aside is clear");
        assert!(!contested(settled(Cell::new(3, 4, 4)), 3), "so is the cell beside");
        // A cell it holds ahead or proposes with precedence counts as well, and one it flies from.
        assert!(contested(view(2, Some(at(7)), Some(intent(9, at(7), Some(at(6)), None)), 0), 2), "flying to it");
        assert!(
            contested(view(2, Some(at(7)), Some(intent(4, at(7), None, Some(at(5)))), 0), 1),
            "proposed, outranking"
        );
        assert!(
            !contested(view(2, Some(at(7)), Some(intent(6, at(7), None, Some(at(5)))), 0), 1),
            "proposed, outranked"
        );
        assert!(contested(view(2, None, Some(intent(9, at(5), None, None)), 0), 1), "out of the room but holding");
    }

    #[test]
    fn a_cell_is_contested_by_a_neighbour_in_it_holding_it_or_proposing_it_with_precedence() {
        let mine = intent(5, c(0), None, Some(c(3)));
        let contested = |n: NeighbourView| contested(&[n], 1, &mine, c(3), 0);
        assert!(!contested(view(2, Some(c(6)), Some(intent(0, c(6), None, None)), 0)), "far away");
        assert!(contested(view(2, Some(c(3)), None, 0)), "in it, with no intent yet");
        assert!(contested(view(2, Some(c(4)), Some(intent(9, c(3), None, None)), 0)), "it occupies the cell");
        assert!(contested(view(2, Some(c(4)), Some(intent(9, c(4), Some(c(3)), None)), 0)), "flying to it");
        let trail = Trail::from_cells(&[c(3)]).unwrap();
        assert!(contested(view(2, Some(c(4)), Some(Intent { trail, ..intent(9, c(4), None, None) }), 0)), "behind it");
        assert!(contested(view(2, Some(c(4)), Some(intent(4, c(4), None, Some(c(3)))), 0)), "proposed, outranking");
        assert!(!contested(view(2, Some(c(4)), Some(intent(6, c(4), None, Some(c(3)))), 0)), "proposed, outranked");
        assert!(
            !contested(view(1, Some(c(3)), Some(intent(0, c(3), None, None)), 0)),
            "its own echo is not a neighbour"
        );
    }

    #[test]
    fn a_commit_needs_every_neighbours_intent_from_the_tick_before_and_the_proposals_tick() {
        let i = Some(intent(0, c(4), None, None));
        let fresh = |tick: u64, proposed: u64, ns: &[NeighbourView]| intents_fresh(ns, 1, proposed, tick);
        assert!(fresh(10, 9, &[view(2, Some(c(4)), i, 9)]));
        assert!(!fresh(10, 9, &[view(2, Some(c(4)), i, 8)]), "two ticks old");
        assert!(!fresh(10, 10, &[view(2, Some(c(4)), i, 9)]), "older than the proposal");
        assert!(fresh(10, 9, &[view(2, Some(c(4)), None, 0)]), "a neighbour with no intent yet");
        assert!(fresh(10, 9, &[view(1, Some(c(4)), i, 0)]), "its own echo");
        assert!(fresh(0, 0, &[view(2, Some(c(4)), i, 0)]), "at tick 0");
    }

    #[test]
    fn a_coordinator_answers_for_its_policy() {
        let room = Room { size: [4, 1, 1], cell: 1.0 };
        for kind in [PolicyKind::Paper, PolicyKind::Pibt] {
            let coord = Coordinator::new(7, 0, room, c(0), c(3), PolicyParams { kind, ..PolicyParams::default() });
            assert_eq!(coord.id(), 7);
            assert_eq!((coord.goal(), coord.current_goal(), coord.setpoint()), (c(3), c(3), c(0)));
            assert_eq!(coord.intent().occupied, c(0));
            assert_eq!(coord.stats().path, vec![c(0)]);
            let debug = format!("{coord:?}");
            assert!(debug.contains("Coordinator") && debug.contains("id: 7") && debug.contains("intent"), "{debug}");
            assert_eq!(format!("{:?}", coord.clone()), debug);
            let mut coord = coord;
            let map = LocalMap::new(room);
            let input = CoordInput {
                tick: 0,
                time: 0.0,
                reached: Some(c(0)),
                trail: &[],
                map: &map,
                neighbours: &[],
                predicted: &[],
            };
            coord.step(&input);
            assert_eq!(coord.plan().last(), Some(&c(3)), "{kind:?}: {:?}", coord.plan());
        }
    }
}
