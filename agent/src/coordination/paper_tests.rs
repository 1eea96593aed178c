//! One coordinator driven tick by tick with hand-made neighbours; the multi-UAV runs live in
//! `agent/tests/coordination.rs`.

use super::*;
use nalgebra::Vector3;

use crate::coordination::{CoordInput, Coordinator, NeighbourView};
use crate::local_map::LocalMap;

const ROOM: Room = Room { size: [6, 6, 1], cell: 1.0 };
const TOL: f64 = 0.05;

fn c(i: i32, j: i32, k: i32) -> Cell {
    Cell::new(i, j, k)
}

/// A neighbour that holds `cell` and says so in an intent published at `tick`.
fn holder(id: UavId, rank: u32, cell: Cell, tick: u64) -> NeighbourView {
    let intent = Intent {
        rank,
        occupied: cell,
        target: None,
        proposal: None,
        mode: Mode::Holding,
        push: None,
        trail: Trail::EMPTY,
    };
    NeighbourView { id, cell: Some(cell), intent: Some(intent), intent_tick: tick }
}

fn proposing(id: UavId, rank: u32, cell: Cell, next: Cell, tick: u64) -> NeighbourView {
    let mut view = holder(id, rank, cell, tick);
    view.intent.as_mut().unwrap().proposal = Some(next);
    view
}

/// Drives one coordinator; the UAV sits at the centre of its set-point, at rest.
struct Bench {
    coord: Coordinator,
    map: LocalMap,
    tick: u64,
    position: Vector3<f64>,
    velocity: Vector3<f64>,
}

impl Bench {
    fn new(id: UavId, rank: u32, start: Cell, goal: Cell, policy: PolicyParams) -> Self {
        Self {
            coord: Coordinator::new(id, rank, ROOM, start, goal, policy),
            map: LocalMap::new(ROOM),
            tick: 0,
            position: ROOM.centre(start),
            velocity: Vector3::zeros(),
        }
    }

    /// One tick at time = tick seconds.
    fn step(&mut self, neighbours: &[NeighbourView], predicted: &[Cell]) -> CoordOutput {
        self.tick += 1;
        let input = CoordInput {
            tick: self.tick,
            time: self.tick as f64,
            reached: ROOM.settled_cell(&self.position, &self.velocity, TOL),
            map: &self.map,
            neighbours,
            predicted,
            trail: &[],
        };
        self.coord.step(&input)
    }

    fn fly_to_setpoint(&mut self) {
        self.position = ROOM.centre(self.coord.setpoint());
    }
}

#[test]
fn start_at_the_goal_is_arrival_at_time_zero() {
    let mut b = Bench::new(0, 0, c(1, 1, 0), c(1, 1, 0), PolicyParams::default());
    assert_eq!(b.coord.stats().arrival_time, Some(0.0));
    let out = b.step(&[], &[]);
    assert_eq!(
        out.intent,
        Intent {
            rank: 0,
            occupied: c(1, 1, 0),
            target: None,
            proposal: None,
            mode: Mode::Arrived,
            push: None,
            trail: Trail::EMPTY
        }
    );
    assert!(out.events.is_empty());
}

#[test]
fn propose_then_commit_then_enter() {
    let mut b = Bench::new(3, 2, c(0, 0, 0), c(2, 0, 0), PolicyParams::default());
    let out = b.step(&[], &[]);
    assert_eq!(out.intent.proposal, Some(c(1, 0, 0)));
    assert_eq!((out.intent.occupied, out.intent.target, out.intent.mode), (c(0, 0, 0), None, Mode::Holding));
    assert_eq!(out.setpoint, c(0, 0, 0));
    let out = b.step(&[], &[]);
    assert_eq!(out.events, vec![CoordEvent::Committed(c(1, 0, 0))]);
    assert_eq!((out.intent.target, out.intent.proposal, out.intent.mode), (Some(c(1, 0, 0)), None, Mode::Moving));
    assert_eq!(out.setpoint, c(1, 0, 0));
    // Not settled yet: still moving.
    b.position = ROOM.centre(c(1, 0, 0)) - Vector3::new(0.06, 0.0, 0.0);
    assert!(b.step(&[], &[]).events.is_empty());
    b.fly_to_setpoint();
    b.velocity = Vector3::new(0.0, 0.11, 0.0);
    assert!(b.step(&[], &[]).events.is_empty(), "too fast to count as settled");
    b.velocity = Vector3::new(0.0, 0.09, 0.0);
    let out = b.step(&[], &[]);
    assert_eq!(out.events, vec![CoordEvent::Entered(c(1, 0, 0))]);
    assert_eq!(out.intent.proposal, Some(c(2, 0, 0)), "decides again in the tick it enters");
    assert_eq!(b.coord.stats().path, vec![c(0, 0, 0), c(1, 0, 0)]);
    assert_eq!(b.coord.stats().moves, 1);
    assert_eq!(b.coord.plan(), [c(1, 0, 0), c(2, 0, 0)], "the path still ahead, from the cell entered");
    // On to the goal: arrived, nothing ahead.
    b.velocity = Vector3::zeros();
    assert_eq!(b.step(&[], &[]).events, vec![CoordEvent::Committed(c(2, 0, 0))]);
    b.fly_to_setpoint();
    let out = b.step(&[], &[]);
    assert_eq!(out.events, vec![CoordEvent::Entered(c(2, 0, 0)), CoordEvent::ArrivedAtGoal]);
    assert_eq!(out.intent.mode, Mode::Arrived);
    assert!(b.coord.plan().is_empty(), "{:?}", b.coord.plan());
    assert_eq!(b.coord.stats().arrival_time, Some(b.tick as f64));
}

#[test]
fn a_proposal_is_confirmed_at_a_later_tick_only() {
    // Stepped twice in one tick (an observation sent again), it does not commit before its
    // neighbours could have seen the proposal.
    let mut b = Bench::new(3, 2, c(0, 0, 0), c(2, 0, 0), PolicyParams::default());
    assert_eq!(b.step(&[], &[]).intent.proposal, Some(c(1, 0, 0)));
    b.tick -= 1;
    let again = b.step(&[], &[]);
    assert!(again.events.is_empty(), "{:?}", again.events);
    assert_eq!(again.intent.proposal, Some(c(1, 0, 0)));
    assert_eq!(b.step(&[], &[]).events, vec![CoordEvent::Committed(c(1, 0, 0))]);
}

#[test]
fn a_commit_waits_for_intents_published_at_or_after_the_proposal() {
    let policy = PolicyParams { turn_time: 3.0, ..PolicyParams::default() };
    let mut b = Bench::new(0, 0, c(0, 0, 0), c(2, 0, 0), policy);
    let far = |tick| holder(1, 1, c(5, 5, 0), tick);
    b.step(&[far(0)], &[]);
    // Ticks 2 and 3: the neighbour's intent is still the one of tick 0, older than the proposal.
    for _ in 0..2 {
        let out = b.step(&[far(0)], &[]);
        assert_eq!(out.intent.proposal, Some(c(1, 0, 0)));
        assert!(out.events.is_empty());
    }
    // Tick 4 = proposal time + turn_time: the proposal is given up as a wait.
    assert_eq!(b.step(&[far(0)], &[]).events, vec![CoordEvent::Waited { turns: 1 }]);
    // The next decision (tick 7) proposes again; a fresh intent lets it commit at tick 8.
    for _ in 0..2 {
        assert_eq!(b.step(&[far(4)], &[]).intent.proposal, None);
    }
    assert_eq!(b.step(&[far(6)], &[]).intent.proposal, Some(c(1, 0, 0)));
    assert_eq!(b.step(&[far(7)], &[]).events, vec![CoordEvent::Committed(c(1, 0, 0))]);
}

#[test]
fn stale_intents_never_let_two_uavs_commit_to_one_cell() {
    // A (rank 1) and B (rank 0) both want X = [1, 0, 0]; their intents reach each other late,
    // as in real time when commands miss their tick.
    let policy = PolicyParams { turn_time: 10.0, ..PolicyParams::default() };
    let x = c(1, 0, 0);
    let mut a = Bench::new(1, 1, c(0, 0, 0), c(2, 0, 0), policy.clone());
    let mut b = Bench::new(0, 0, c(1, 1, 0), c(1, 0, 0), policy);
    let (a_cell, b_cell) = (c(0, 0, 0), c(1, 1, 0));
    a.tick = 9;
    b.tick = 10;
    // Tick 10: A proposes X, seeing B's tick-9 intent.
    assert_eq!(a.step(&[holder(0, 0, b_cell, 9)], &[]).intent.proposal, Some(x));
    // Tick 11: B, still seeing A's tick-9 intent, proposes X too; A sees B's tick-9 intent only.
    assert_eq!(b.step(&[holder(1, 1, a_cell, 9)], &[]).intent.proposal, Some(x));
    assert!(a.step(&[holder(0, 0, b_cell, 9)], &[]).events.is_empty(), "no commit on a stale intent");
    // Tick 12: A sees B's tick-10 intent (before B proposed): still older than tick 11, so no
    // commit; B sees A's tick-11 proposal and, outranking it, commits.
    let out_a = a.step(&[holder(0, 0, b_cell, 10)], &[]);
    let out_b = b.step(&[proposing(1, 1, a_cell, x, 11)], &[]);
    assert_eq!(out_b.events, vec![CoordEvent::Committed(x)]);
    assert!(!out_a.events.contains(&CoordEvent::Committed(x)), "{:?}", out_a.events);
    // Tick 13: A sees B's target and gives up X.
    let mut b_moving = holder(0, 0, b_cell, 12);
    b_moving.intent.as_mut().unwrap().target = Some(x);
    let out_a = a.step(&[b_moving], &[]);
    assert!(!out_a.events.contains(&CoordEvent::Committed(x)));
    assert_ne!(out_a.intent.target, Some(x));
}

#[test]
fn of_two_proposals_for_one_cell_only_the_higher_rank_commits() {
    // Both shortest paths run through x and only through x.
    let (x, a, b) = (c(1, 1, 0), c(1, 0, 0), c(0, 1, 0));
    let mut high = Bench::new(0, 0, a, c(1, 2, 0), PolicyParams::default());
    let mut low = Bench::new(1, 1, b, c(2, 1, 0), PolicyParams::default());
    // Tick 1: neither sees a proposal (intents of tick 0) and both ask for x.
    let high1 = high.step(&[holder(1, 1, b, 0)], &[]);
    let low1 = low.step(&[holder(0, 0, a, 0)], &[]);
    assert_eq!((high1.intent.proposal, low1.intent.proposal), (Some(x), Some(x)));
    // Tick 2: each sees the other's proposal of tick 1.
    let high2 = high.step(&[proposing(1, 1, b, x, 1)], &[]);
    let low2 = low.step(&[proposing(0, 0, a, x, 1)], &[]);
    assert_eq!(high2.events, vec![CoordEvent::Committed(x)]);
    assert_eq!(low2.events, vec![CoordEvent::Waited { turns: 1 }]);
    assert_eq!(low2.intent.target, None);
}

#[test]
fn ties_in_rank_go_to_the_lower_id() {
    let (x, a, b) = (c(1, 1, 0), c(1, 0, 0), c(0, 1, 0));
    let mut low = Bench::new(4, 7, b, c(2, 1, 0), PolicyParams::default());
    assert_eq!(low.step(&[holder(2, 7, a, 0)], &[]).intent.proposal, Some(x));
    assert_eq!(low.step(&[proposing(2, 7, a, x, 1)], &[]).events, vec![CoordEvent::Waited { turns: 1 }]);
}

#[test]
fn a_committed_or_held_cell_is_never_taken() {
    let x = c(1, 0, 0);
    for (target_of_neighbour, occupied) in [(Some(x), c(1, 1, 0)), (None, x)] {
        let mut b = Bench::new(0, 0, c(0, 0, 0), c(2, 0, 0), PolicyParams::default());
        b.step(&[], &[]);
        let mut n = holder(1, 5, occupied, 1);
        n.intent.as_mut().unwrap().target = target_of_neighbour;
        n.cell = Some(occupied);
        let out = b.step(&[n], &[]);
        assert_eq!(out.events, vec![CoordEvent::Waited { turns: 1 }], "lower-ranked holder of {x} still wins it");
    }
}

#[test]
fn outranking_proposals_and_predicted_cells_are_avoided_when_planning() {
    let (start, goal) = (c(0, 0, 0), c(0, 3, 0));
    let straight = c(0, 1, 0);
    let plan_with = |neighbours: &[NeighbourView], predicted: &[Cell]| {
        let mut b = Bench::new(1, 1, start, goal, PolicyParams::default());
        b.step(neighbours, predicted).intent.proposal
    };
    assert_eq!(plan_with(&[], &[]), Some(straight));
    assert_eq!(plan_with(&[], &[straight]), Some(c(1, 0, 0)));
    assert_eq!(plan_with(&[proposing(0, 0, c(1, 1, 0), straight, 0)], &[]), Some(c(1, 0, 0)));
    assert_eq!(plan_with(&[proposing(2, 2, c(1, 1, 0), straight, 0)], &[]), Some(straight), "lower rank: ignored");
    // A neighbour with no intent is an obstacle at its cell.
    let silent = NeighbourView { id: 2, cell: Some(straight), intent: None, intent_tick: 0 };
    assert_eq!(plan_with(&[silent], &[]), Some(c(1, 0, 0)));
}

#[test]
fn a_commit_ends_a_stall() {
    let policy = PolicyParams { max_wait: 100, stuck_after: 3, turn_time: 1.0, ..PolicyParams::default() };
    let (start, goal) = (c(0, 0, 0), c(1, 0, 0));
    let mut b = Bench::new(0, 0, start, goal, policy);
    let squatter = [holder(1, 1, goal, 0)];
    let mut events = Vec::new();
    for _ in 0..3 {
        events.extend(b.step(&squatter, &[]).events);
    }
    let turns = |turns| CoordEvent::Waited { turns };
    assert_eq!(events, vec![turns(1), turns(2), turns(3), CoordEvent::Stuck(StuckReason::NoProgress)]);
    assert_eq!(b.coord.intent().mode, Mode::Stuck(StuckReason::NoProgress));
    // The squatter leaves: propose (still stuck), commit (not any more), arrive.
    let gone = [holder(1, 1, c(3, 3, 0), 3)];
    assert_eq!(b.step(&gone, &[]).intent.mode, Mode::Stuck(StuckReason::NoProgress));
    let out = b.step(&[holder(1, 1, c(3, 3, 0), 4)], &[]);
    assert_eq!((out.intent.mode, b.coord.stats().stuck), (Mode::Moving, None));
    b.fly_to_setpoint();
    let out = b.step(&gone, &[]);
    assert_eq!(out.events, vec![CoordEvent::Entered(goal), CoordEvent::ArrivedAtGoal]);
    assert_eq!(out.intent.mode, Mode::Arrived);
    assert_eq!(b.coord.stats().arrival_time, Some(6.0));
    assert_eq!(b.coord.stats().waits, 3);
}

#[test]
fn a_temporary_goal_on_the_own_cell_is_restored_at_the_next_decision() {
    // Goal (0, 0, 0) is held; goal + e1 is the start cell itself.
    let policy = PolicyParams { max_wait: 0, ..PolicyParams::default() };
    let (start, goal) = (c(1, 0, 0), c(0, 0, 0));
    let mut b = Bench::new(0, 0, start, goal, policy);
    let squatter = [holder(1, 1, goal, 0)];
    let first = b.step(&squatter, &[]).events;
    assert_eq!(first, vec![CoordEvent::Waited { turns: 1 }, CoordEvent::TemporaryGoal { goal: start }]);
    assert_eq!(b.coord.current_goal(), start);
    assert_eq!(b.coord.stats().temporary_goals, 1);
    // The next decision plans for the real goal again (and, still blocked, waits).
    let second = b.step(&squatter, &[]).events;
    assert_eq!(second[..2], [CoordEvent::GoalRestored, CoordEvent::Waited { turns: 2 }]);
    assert_eq!(b.coord.stats().moves, 0);
}

#[test]
fn a_temporary_goal_later_sensed_as_an_obstacle_is_dropped_and_reported() {
    let policy = PolicyParams { max_wait: 0, ..PolicyParams::default() };
    let (start, goal) = (c(0, 0, 0), c(1, 0, 0));
    let mut b = Bench::new(0, 0, start, goal, policy);
    let squatter = [holder(1, 1, goal, 0)];
    let unexplored = c(2, 0, 0);
    assert_eq!(b.step(&squatter, &[]).events[1], CoordEvent::TemporaryGoal { goal: unexplored });
    b.map.observe(&[unexplored]);
    let events = b.step(&squatter, &[]).events;
    let reason = StuckReason::TemporaryGoalInObstacle;
    assert_eq!(events, vec![CoordEvent::Waited { turns: 2 }, CoordEvent::GoalRestored, CoordEvent::Stuck(reason)]);
    assert_eq!(b.coord.current_goal(), goal);
    assert_eq!(b.coord.intent().mode, Mode::Stuck(reason));
}
