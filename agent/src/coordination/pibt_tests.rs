//! One PIBT coordinator driven tick by tick with hand-made neighbours; the multi-UAV runs live
//! in `agent/tests/pibt.rs`.

use super::*;
use swarm_common::params::PolicyKind;

use crate::coordination::{CoordInput, Coordinator, GroupSearched, NeighbourView, SearchCause};
use crate::local_map::LocalMap;
use swarm_common::intent::Directive;

/// Tick period [s]: a quarter of the default one-second turn.
const DT: f64 = 0.25;

fn c(i: i32, j: i32, k: i32) -> Cell {
    Cell::new(i, j, k)
}

fn pibt() -> PolicyParams {
    PolicyParams { kind: PolicyKind::Pibt, ..PolicyParams::default() }
}

/// A settled neighbour in `cell` acting with priority `since` (its own); [`Bench::step`] stamps
/// its intent with the tick before.
fn settled(id: UavId, cell: Cell, since: u64) -> NeighbourView {
    let priority = Priority { since, origin: id };
    let intent = Intent {
        rank: id,
        occupied: cell,
        target: None,
        proposal: None,
        mode: Mode::Holding,
        push: Some(Push::with_priority(priority)),
        trail: Trail::EMPTY,
    };
    NeighbourView { id, cell: Some(cell), intent: Some(intent), intent_tick: 0 }
}

/// The same neighbour serving `serves` (with that UAV's priority `inherited`), refusing or not.
fn serving(mut view: NeighbourView, serves: UavId, inherited: Priority, refuses: bool) -> NeighbourView {
    let intent = view.intent.as_mut().unwrap();
    intent.push = Some(Push { serves: Some(serves), refuses, ..Push::with_priority(inherited) });
    view
}

/// Drives one coordinator, which settles wherever its set-point is.
struct Bench {
    coord: Coordinator,
    map: LocalMap,
    tick: u64,
}

impl Bench {
    fn new(id: UavId, room: Room, start: Cell, goal: Cell) -> Self {
        Self::with(pibt(), id, room, start, goal)
    }

    fn with(policy: PolicyParams, id: UavId, room: Room, start: Cell, goal: Cell) -> Self {
        Self { coord: Coordinator::new(id, 0, room, start, goal, policy), map: LocalMap::new(room), tick: 0 }
    }

    /// One tick, at time tick × DT; the neighbours' intents are stamped with the tick before.
    fn step(&mut self, neighbours: &[NeighbourView]) -> CoordOutput {
        self.tick += 1;
        let neighbours: Vec<NeighbourView> =
            neighbours.iter().map(|n| NeighbourView { intent_tick: self.tick - 1, ..*n }).collect();
        let input = CoordInput {
            tick: self.tick,
            time: self.tick as f64 * DT,
            reached: Some(self.coord.setpoint()),
            trail: &[],
            map: &self.map,
            neighbours: &neighbours,
            predicted: &[],
        };
        self.coord.step(&input)
    }

    fn push(out: &CoordOutput) -> Push {
        out.intent.push.expect("a PIBT intent carries its push")
    }
}

#[test]
fn its_priority_is_the_tick_it_was_last_on_its_goal() {
    let room = Room { size: [4, 1, 1], cell: 1.0 };
    let mut on_goal = Bench::new(2, room, c(1, 0, 0), c(1, 0, 0));
    for _ in 0..3 {
        let out = on_goal.step(&[]);
        assert_eq!(Bench::push(&out).priority, Priority { since: on_goal.tick, origin: 2 });
        assert_eq!(out.intent.mode, Mode::Arrived);
    }
    // A UAV that has not been on its goal keeps the priority it started with, however long it
    // has been on its way: the longest away ranks first.
    let mut away = Bench::new(3, room, c(0, 0, 0), c(3, 0, 0));
    let blocker = settled(1, c(1, 0, 0), 0);
    for _ in 0..3 {
        let out = away.step(&[blocker]);
        assert_eq!(Bench::push(&out).priority, Priority { since: 0, origin: 3 });
        assert_eq!(out.intent.mode, Mode::Holding);
    }
}

#[test]
fn walled_off_from_its_goal_it_says_it_is_stuck_once() {
    let room = Room { size: [3, 3, 1], cell: 1.0 };
    let mut b = Bench::new(0, room, c(0, 0, 0), c(2, 2, 0));
    b.map.observe(&[c(1, 2, 0), c(2, 1, 0)]);
    let out = b.step(&[]);
    assert_eq!(out.intent.mode, Mode::Stuck(StuckReason::NoPath));
    assert_eq!(out.events, vec![CoordEvent::Stuck(StuckReason::NoPath)]);
    assert_eq!(b.coord.stats().stuck, Some(StuckReason::NoPath));
    let out = b.step(&[]);
    assert_eq!(out.intent.mode, Mode::Stuck(StuckReason::NoPath));
    assert!(out.events.is_empty(), "said once: {:?}", out.events);
}

#[test]
fn newly_sensed_obstacles_reroute_its_plan() {
    let room = Room { size: [4, 3, 1], cell: 1.0 };
    let mut b = Bench::new(0, room, c(0, 1, 0), c(3, 1, 0));
    b.step(&[]);
    assert_eq!(b.coord.plan(), [c(0, 1, 0), c(1, 1, 0), c(2, 1, 0), c(3, 1, 0)]);
    b.step(&[]);
    b.map.observe(&[c(2, 1, 0)]);
    b.step(&[]);
    let plan = b.coord.plan();
    assert!(!plan.contains(&c(2, 1, 0)), "planned through the obstacle: {plan:?}");
    // From where it is now ([1,1,0]: it went on meanwhile), round the obstacle.
    assert_eq!(b.coord.setpoint(), c(1, 1, 0));
    assert_eq!((b.coord.stats().moves, &b.coord.stats().path[..]), (1, &[c(0, 1, 0), c(1, 1, 0)][..]));
    assert_eq!((plan.first(), plan.last(), plan.len()), (Some(&c(1, 1, 0)), Some(&c(3, 1, 0)), 5), "{plan:?}");
}

/// UAV 0 in a one-cell-wide corridor asks UAV 1, settled in the cell it needs, to vacate it.
fn corridor() -> (Bench, NeighbourView) {
    let room = Room { size: [4, 1, 1], cell: 1.0 };
    (Bench::new(0, room, c(0, 0, 0), c(3, 0, 0)), settled(1, c(1, 0, 0), 5))
}

#[test]
fn a_refusal_keeps_it_from_asking_again_for_one_turn() {
    let (mut b, holder) = corridor();
    let own = Priority { since: 0, origin: 0 };
    assert_eq!(Bench::push(&b.step(&[holder])).request, Some(c(1, 0, 0)), "a lower priority is pushed");
    let refusing = serving(holder, 0, own, true);
    assert_eq!(Bench::push(&b.step(&[refusing])).request, None, "refused");
    assert_eq!(Bench::push(&b.step(&[holder])).request, None, "still refused within the turn");
    // A turn after the first decision the refusals are forgotten.
    assert_eq!(b.tick as f64 * DT, 0.75);
    assert_eq!(Bench::push(&b.step(&[holder])).request, Some(c(1, 0, 0)), "asks again");
}

#[test]
fn only_a_refusal_by_the_holder_for_this_uav_counts() {
    let own = Priority { since: 0, origin: 0 };
    let not_refused: [(&str, fn(NeighbourView) -> NeighbourView); 2] = [
        ("serving it, on its way out", |h| serving(h, 0, Priority { since: 0, origin: 0 }, false)),
        ("refusing another UAV", |h| serving(h, 7, Priority { since: 0, origin: 7 }, true)),
    ];
    for (what, answer) in not_refused {
        let (mut b, holder) = corridor();
        assert_eq!(Bench::push(&b.step(&[holder])).request, Some(c(1, 0, 0)));
        b.step(&[answer(holder)]);
        assert_eq!(Bench::push(&b.step(&[holder])).request, Some(c(1, 0, 0)), "{what}");
    }
    // A refusal from a UAV that is not in the cell asked for is not that cell's refusal.
    let (mut b, holder) = corridor();
    assert_eq!(Bench::push(&b.step(&[holder])).request, Some(c(1, 0, 0)));
    let other = serving(settled(4, c(2, 0, 0), 6), 0, own, true);
    b.step(&[holder, other]);
    assert_eq!(Bench::push(&b.step(&[holder])).request, Some(c(1, 0, 0)));
}

#[test]
fn a_new_priority_forgets_the_refusals() {
    let room = Room { size: [4, 2, 1], cell: 1.0 };
    // UAV 3 at [1,0,0] heading for [3,0,0]; UAV 5 holds [2,0,0] and refuses it.
    let mut b = Bench::new(3, room, c(1, 0, 0), c(3, 0, 0));
    let own = Priority { since: 0, origin: 3 };
    let holder = settled(5, c(2, 0, 0), 5);
    assert_eq!(Bench::push(&b.step(&[holder])).request, Some(c(2, 0, 0)));
    assert_eq!(Bench::push(&b.step(&[serving(holder, 3, own, true)])).request, None, "refused");
    // UAV 1, which outranks it, asks for its cell: it acts with UAV 1's priority now, and the
    // refusal it got under its own does not hold for that one.
    let mut pusher = settled(1, c(0, 0, 0), 0);
    let inherited = Priority { since: 0, origin: 1 };
    pusher.intent.as_mut().unwrap().push = Some(Push { request: Some(c(1, 0, 0)), ..Push::with_priority(inherited) });
    let out = b.step(&[holder, pusher]);
    assert_eq!(b.tick as f64 * DT, 0.75, "within the turn");
    let push = Bench::push(&out);
    assert_eq!((push.priority, push.serves, push.request), (inherited, Some(1), Some(c(2, 0, 0))));
}

/// The tie-break draws are part of what makes a lockstep run the same run on every build:
/// pinned here, so that a change to the hash is a deliberate one.
#[test]
fn the_tie_break_draws_are_pinned() {
    assert_eq!(tie_break(3, 17, c(1, 2, 3)), 0x85d8_8b68_db55_ec97);
    assert_eq!(tie_break(1000, 123_456, c(15, 9, 5)), 0xe3e6_477f_1cfd_441a);
    assert_eq!(tie_break(7, 1, c(0, 0, 1)), 0x1297_a7c9_851c_4973);
}

/// `view` asking for `cell` (a push) or proposing it.
fn claiming(mut view: NeighbourView, cell: Cell, request: bool) -> NeighbourView {
    let intent = view.intent.as_mut().unwrap();
    if request {
        intent.push.as_mut().unwrap().request = Some(cell);
    } else {
        intent.proposal = Some(cell);
    }
    view
}

#[test]
fn pushed_it_steps_aside_rather_than_straight_on_and_refuses_when_it_cannot() {
    let room = Room { size: [3, 3, 1], cell: 1.0 };
    let (centre, server_cell, straight_on) = (c(1, 1, 0), c(0, 1, 0), c(2, 1, 0));
    let sides = [c(1, 0, 0), c(1, 2, 0)];
    let server = claiming(settled(1, server_cell, 0), centre, true);
    let inherited = Priority { since: 0, origin: 1 };
    for tick in 0..8 {
        // On its goal, with a newer priority than the server's.
        let mut b = Bench::new(5, room, centre, centre);
        b.tick = tick;
        let out = b.step(&[server]);
        let push = Bench::push(&out);
        assert_eq!((push.priority, push.serves, push.refuses), (inherited, Some(1), false));
        let x = out.intent.proposal.expect("it makes way");
        assert!(sides.contains(&x), "tick {tick}: {x:?}, not aside");
        assert_eq!(out.intent.mode, Mode::Arrived);
    }
    let mut b = Bench::new(5, room, centre, centre);
    b.map.observe(&sides);
    assert_eq!(b.step(&[server]).intent.proposal, Some(straight_on), "the only way out");
    let mut b = Bench::new(5, room, centre, centre);
    b.map.observe(&[sides[0], sides[1], straight_on]);
    let out = b.step(&[server]);
    assert_eq!(out.intent.proposal, None);
    assert!(Bench::push(&out).refuses, "no way out");
}

#[test]
fn a_cell_a_higher_precedence_neighbour_claims_is_left_to_it() {
    let room = Room { size: [3, 2, 1], cell: 1.0 };
    let x = c(1, 0, 0);
    let choice = |neighbour: NeighbourView| {
        let mut b = Bench::new(3, room, c(0, 0, 0), c(2, 0, 0));
        let out = b.step(&[neighbour]);
        (out.intent.proposal, Bench::push(&out).request)
    };
    let above = settled(1, c(1, 1, 0), 0);
    let below = settled(4, c(1, 1, 0), 0);
    assert_eq!(choice(claiming(above, x, false)), (None, None), "proposed by a higher one: it stays");
    assert_eq!(choice(claiming(above, x, true)), (None, None), "asked for by a higher one");
    assert_eq!(choice(claiming(below, x, false)), (Some(x), None), "a lower one's proposal does not count");
    assert_eq!(choice(claiming(below, x, true)), (Some(x), None));
}

#[test]
fn it_asks_for_a_cell_being_flown_out_of_or_held_by_a_lower_settled_uav_only() {
    let x = c(1, 0, 0);
    let answer = |neighbour: NeighbourView| {
        let (mut b, _) = corridor();
        let out = b.step(&[neighbour]);
        (out.intent.proposal, Bench::push(&out).request)
    };
    let flying = |mut view: NeighbourView, occupied: Cell, target: Cell| {
        let intent = view.intent.as_mut().unwrap();
        (intent.occupied, intent.target, intent.mode) = (occupied, Some(target), Mode::Moving);
        view
    };
    // Corridor: UAV 0 (priority 0, the highest) at [0,0,0] heading for [3,0,0].
    let higher = Priority { since: 0, origin: 0 };
    let above = |view: NeighbourView| serving(view, 9, higher, false);
    assert_eq!(answer(flying(above(settled(1, x, 0)), x, c(2, 0, 0))), (None, Some(x)), "flying out of it");
    assert_eq!(answer(above(settled(1, x, 0))), (None, None), "settled with a priority as high");
    assert_eq!(answer(settled(1, x, 5)), (None, Some(x)), "settled, lower");
    let mut elsewhere = settled(1, x, 5);
    elsewhere.cell = Some(c(2, 0, 0));
    assert_eq!(answer(elsewhere), (None, None), "not in the cell it holds yet");
    let mut into = flying(settled(1, c(2, 0, 0), 5), c(2, 0, 0), x);
    into.cell = Some(c(2, 0, 0));
    assert_eq!(answer(into), (None, None), "flying into it");
    let mut behind = settled(1, c(2, 0, 0), 5);
    behind.intent.as_mut().unwrap().trail = Trail::from_cells(&[x]).unwrap();
    assert_eq!(answer(behind), (None, Some(x)), "only a trail cell: its sphere is leaving it");
    let mut ahead = flying(settled(1, c(2, 0, 0), 5), c(2, 0, 0), c(3, 0, 0));
    ahead.intent.as_mut().unwrap().trail = Trail::from_cells(&[x]).unwrap();
    assert_eq!(answer(ahead), (None, Some(x)), "a trail cell behind a UAV flying on");
    let silent = NeighbourView { intent: None, ..settled(1, x, 5) };
    assert_eq!(answer(silent), (None, None), "in it, before its first intent");
}

#[test]
fn a_proposal_commits_a_tick_later_under_the_same_priority() {
    let room = Room { size: [3, 2, 1], cell: 1.0 };
    let mut b = Bench::new(3, room, c(0, 0, 0), c(2, 0, 0));
    assert_eq!(b.step(&[]).intent.proposal, Some(c(1, 0, 0)));
    b.tick -= 1;
    let again = b.step(&[]);
    assert_eq!((again.intent.proposal, &again.events[..]), (Some(c(1, 0, 0)), &[][..]), "not in the same tick");
    let out = b.step(&[]);
    assert_eq!(out.events, vec![CoordEvent::Committed(c(1, 0, 0))]);
    assert_eq!((out.intent.occupied, out.intent.target, out.intent.mode), (c(0, 0, 0), Some(c(1, 0, 0)), Mode::Moving));
    assert_eq!(out.setpoint, c(1, 0, 0));
    assert_eq!(b.coord.plan(), [c(1, 0, 0), c(2, 0, 0)], "the path ahead, from the cell it flies to");

    // Pushed meanwhile, it proposes the same cell with another priority: a new proposal.
    let mut b = Bench::new(3, room, c(0, 0, 0), c(2, 0, 0));
    assert_eq!(b.step(&[]).intent.proposal, Some(c(1, 0, 0)));
    let server = claiming(settled(1, c(0, 1, 0), 0), c(0, 0, 0), true);
    let out = b.step(&[server]);
    assert_eq!((out.intent.proposal, &out.events[..]), (Some(c(1, 0, 0)), &[][..]));
    b.tick -= 1;
    let again = b.step(&[server]);
    assert_eq!((again.intent.proposal, &again.events[..]), (Some(c(1, 0, 0)), &[][..]), "not in the same tick");
    let out = b.step(&[server]);
    assert_eq!(out.events, vec![CoordEvent::Committed(c(1, 0, 0))]);
    assert_eq!(Bench::push(&out).serves, Some(1));
}

#[test]
fn held_back_off_its_goal_it_counts_a_wait_a_turn() {
    let room = Room { size: [4, 1, 1], cell: 1.0 };
    // UAV 3 behind UAV 1, which outranks it: it stays.
    let mut b = Bench::new(3, room, c(0, 0, 0), c(3, 0, 0));
    let blocker = settled(1, c(1, 0, 0), 0);
    let mut waited = Vec::new();
    for _ in 0..9 {
        let out = b.step(&[blocker]);
        assert_eq!(out.intent.proposal, None);
        waited.extend(out.events.iter().map(|e| (b.tick, *e)));
    }
    // Idle from tick 1 (0.25 s): a turn of 1 s later, and again a turn after that.
    assert_eq!(waited, vec![(5, CoordEvent::Waited { turns: 1 }), (9, CoordEvent::Waited { turns: 2 })]);
    assert_eq!(b.coord.stats().waits, 2);
    // On its goal it never waits.
    let mut b = Bench::new(3, room, c(0, 0, 0), c(0, 0, 0));
    for _ in 0..9 {
        assert!(b.step(&[blocker]).events.is_empty());
    }
    assert_eq!(b.coord.stats().waits, 0);
}

fn swapping() -> PolicyParams {
    PolicyParams { kind: PolicyKind::PibtSwap, ..PolicyParams::default() }
}

/// The room of `scenarios/dead_end.toml`: a dead-end corridor along y = 1 from x = 0 to 3,
/// opening into the cells x = 4, 5. UAV 3 heads for the end from `start`.
fn dead_end(policy: PolicyParams, start: Cell) -> Bench {
    let room = Room { size: [6, 3, 1], cell: 1.0 };
    let mut b = Bench::with(policy, 3, room, start, c(0, 1, 0));
    let walls: Vec<Cell> = (0..4).flat_map(|x| [c(x, 0, 0), c(x, 2, 0)]).collect();
    b.map.observe(&walls);
    b
}

/// A settled neighbour of lower priority than UAV 3's own that wants `wants` next.
fn wanting(id: UavId, cell: Cell, wants: Cell) -> NeighbourView {
    let mut view = settled(id, cell, 5);
    view.intent.as_mut().unwrap().push.as_mut().unwrap().wants = Some(wants);
    view
}

#[test]
fn in_a_dead_end_it_backs_out_for_the_one_that_must_leave_and_keeps_the_cell_for_it() {
    let leaving = wanting(1, c(0, 1, 0), c(1, 1, 0));
    // Plain PIBT pushes the one in the end deeper, where it cannot go.
    let mut plain = dead_end(pibt(), c(1, 1, 0));
    let out = plain.step(&[leaving]);
    assert_eq!((out.intent.proposal, Bench::push(&out).request), (None, Some(c(0, 1, 0))));
    assert_eq!(Bench::push(&out).wants, None, "plain PIBT says nothing of where it goes");
    // With the swap it backs out instead, saying it wants the end next.
    let mut b = dead_end(swapping(), c(1, 1, 0));
    let out = b.step(&[leaving]);
    assert_eq!((out.intent.proposal, Bench::push(&out).request), (Some(c(2, 1, 0)), None));
    assert_eq!(Bench::push(&out).wants, Some(c(0, 1, 0)));
    assert_eq!(b.step(&[leaving]).intent.target, Some(c(2, 1, 0)), "committed a tick later");
    // Settled a cell back, it leaves the cell it came from to the one following it.
    let following = claiming(leaving, c(1, 1, 0), true);
    let out = b.step(&[following]);
    assert_eq!(b.coord.setpoint(), c(2, 1, 0));
    assert_eq!((out.intent.proposal, Bench::push(&out).request), (None, None), "it keeps off [1,1,0]");
    // Once the other is in, it backs out again: the corridor ahead still ends behind it.
    let out = b.step(&[wanting(1, c(1, 1, 0), c(2, 1, 0))]);
    assert_eq!(out.intent.proposal, Some(c(3, 1, 0)));
}

#[test]
fn it_swaps_only_with_a_lower_neighbour_that_wants_its_cell_where_the_way_behind_opens() {
    let proposal = |start: Cell, neighbour: NeighbourView, walls: &[Cell]| {
        let mut b = dead_end(swapping(), start);
        b.map.observe(walls);
        let out = b.step(&[neighbour]);
        (out.intent.proposal, Bench::push(&out).request)
    };
    let retreat = (Some(c(2, 1, 0)), None);
    let push = (None, Some(c(0, 1, 0)));
    assert_eq!(proposal(c(1, 1, 0), wanting(1, c(0, 1, 0), c(1, 1, 0)), &[]), retreat);
    // Asking for its cell counts as wanting it.
    assert_eq!(proposal(c(1, 1, 0), claiming(settled(1, c(0, 1, 0), 5), c(1, 1, 0), true), &[]), retreat);
    // A neighbour that wants to go elsewhere, or says nothing, is pushed as in plain PIBT.
    assert_eq!(proposal(c(1, 1, 0), wanting(1, c(0, 1, 0), c(0, 1, 1)), &[]), push);
    assert_eq!(proposal(c(1, 1, 0), settled(1, c(0, 1, 0), 5), &[]), push);
    // A higher one (away from its goal as long, with a lower id) is not pushed and not swapped
    // with: it waits.
    let mut higher = wanting(1, c(0, 1, 0), c(1, 1, 0));
    higher.intent.as_mut().unwrap().push.as_mut().unwrap().priority = Priority { since: 0, origin: 1 };
    assert_eq!(proposal(c(1, 1, 0), higher, &[]), (None, None));
    // With the mouth walled off, no way behind opens: no swap (and nowhere to go but the push).
    let mouth = [c(4, 0, 0), c(4, 2, 0), c(5, 1, 0)];
    assert_eq!(proposal(c(1, 1, 0), wanting(1, c(0, 1, 0), c(1, 1, 0)), &mouth), push);
}

#[test]
fn pushed_under_pibt_swap_it_keeps_off_the_cell_its_server_goes_to_next() {
    let room = Room { size: [3, 3, 1], cell: 1.0 };
    let (centre, server_cell) = (c(1, 1, 0), c(0, 1, 0));
    let sides = [c(1, 0, 0), c(1, 2, 0)];
    for next in sides {
        let mut server = claiming(settled(1, server_cell, 0), centre, true);
        server.intent.as_mut().unwrap().push.as_mut().unwrap().wants = Some(next);
        for tick in 0..8 {
            let mut b = Bench::with(swapping(), 5, room, centre, centre);
            b.tick = tick;
            let x = b.step(&[server]).intent.proposal.expect("it makes way");
            assert!(sides.contains(&x) && x != next, "tick {tick}: {x:?} with the server going on to {next:?}");
        }
    }
}

/// A neighbour settled on its own goal.
fn parked(id: UavId, cell: Cell) -> NeighbourView {
    let mut view = settled(id, cell, 40);
    view.intent.as_mut().unwrap().mode = Mode::Arrived;
    view
}

#[test]
fn a_neighbour_parked_in_a_corridor_holding_its_goal_is_routed_round_if_there_is_a_way() {
    // A ring of twelve cells round the walls (1..4, 1, 0); the goal two cells along, past a UAV
    // parked on its own goal: pushing it would drive it round the ring ahead of this one.
    let room = Room { size: [5, 3, 1], cell: 1.0 };
    let walls = [c(1, 1, 0), c(2, 1, 0), c(3, 1, 0)];
    let decide = |policy: PolicyParams, walls: &[Cell], neighbour: NeighbourView| {
        let mut b = Bench::with(policy, 3, room, c(0, 0, 0), c(2, 0, 0));
        b.map.observe(walls);
        let out = b.step(&[neighbour]);
        (out.intent.proposal, Bench::push(&out).request, b.coord.plan().len())
    };
    assert_eq!(decide(pibt(), &walls, parked(1, c(1, 0, 0))), (None, Some(c(1, 0, 0)), 3), "plain PIBT pushes");
    assert_eq!(decide(swapping(), &walls, parked(1, c(1, 0, 0))), (Some(c(0, 1, 0)), None, 11), "the long way");
    // One that is not on its goal is pushed, as in the open a parked one is: it can step aside.
    assert_eq!(decide(swapping(), &walls, settled(1, c(1, 0, 0), 40)).1, Some(c(1, 0, 0)));
    assert_eq!(decide(swapping(), &[], parked(1, c(1, 0, 0))).1, Some(c(1, 0, 0)));
    // With the ring cut there is no way round: it pushes after all.
    let cut = [walls.as_slice(), &[c(4, 1, 0)]].concat();
    assert_eq!(decide(swapping(), &cut, parked(1, c(1, 0, 0))).1, Some(c(1, 0, 0)));
}

#[test]
fn a_yield_lasts_while_the_neighbour_claims_the_cell_and_a_turn_while_it_only_wants_it() {
    // Backed out of [1,1,0] for UAV 1 and settled in [2,1,0]; how long it keeps off [1,1,0].
    let retreated = || {
        let mut b = dead_end(swapping(), c(1, 1, 0));
        let leaving = wanting(1, c(0, 1, 0), c(1, 1, 0));
        b.step(&[leaving]);
        assert_eq!(b.step(&[leaving]).intent.target, Some(c(2, 1, 0)));
        b
    };
    let claims_back = |out: CoordOutput| out.intent.proposal.or(out.intent.target) == Some(c(1, 1, 0));
    // Proposing it, as requesting it, keeps it clear.
    let mut b = retreated();
    let proposing = claiming(wanting(1, c(0, 1, 0), c(1, 1, 0)), c(1, 1, 0), false);
    for _ in 0..8 {
        assert!(!claims_back(b.step(&[proposing])), "t = {}", b.tick as f64 * DT);
    }
    // Only wanting it keeps it clear for a turn after settling, then no longer.
    let mut b = retreated();
    let only_wanting = wanting(1, c(0, 1, 0), c(1, 1, 0));
    let kept: Vec<bool> = (0..6).map(|_| !claims_back(b.step(&[only_wanting]))).collect();
    assert_eq!(kept, [true, true, true, true, false, false], "settled at the first step, a turn is four");
    // Neither claiming nor wanting it: it is forgotten at once.
    let mut b = retreated();
    let elsewhere = wanting(1, c(0, 1, 0), c(0, 1, 1));
    assert!(claims_back(b.step(&[elsewhere])));
}

fn making_way() -> PolicyParams {
    PolicyParams { kind: PolicyKind::PibtMakeWay, ..PolicyParams::default() }
}

/// UAV 3 settled on its goal [1,1,0] in the dead end of `scenarios/dead_end.toml`, one cell
/// from its end [0,1,0].
fn parked_at_the_mouth_of_the_end(policy: PolicyParams) -> Bench {
    parked_at_the_mouth_in(policy, 1)
}

/// The same, `layers` cells high (the walls only in the first layer).
fn parked_at_the_mouth_in(policy: PolicyParams, layers: u32) -> Bench {
    let room = Room { size: [6, 3, layers], cell: 1.0 };
    let mut b = Bench::with(policy, 3, room, c(1, 1, 0), c(1, 1, 0));
    let walls: Vec<Cell> = (0..4).flat_map(|x| [c(x, 0, 0), c(x, 2, 0)]).collect();
    b.map.observe(&walls);
    b
}

#[test]
fn on_its_goal_before_a_dead_end_it_makes_way_for_a_neighbour_that_wants_its_cell() {
    let coming = wanting(1, c(2, 1, 0), c(1, 1, 0));
    // pibt_swap stays on its goal, arrived.
    let mut swap = parked_at_the_mouth_of_the_end(swapping());
    let out = swap.step(&[coming]);
    assert_eq!((out.intent.mode, Bench::push(&out).wants), (Mode::Arrived, None));
    // pibt_make_way gives the goal up: no longer arrived, it wants out, through the neighbour's
    // cell, and its plan leads off the corridor to the first cell beside its mouth.
    let mut b = parked_at_the_mouth_of_the_end(making_way());
    let out = b.step(&[coming]);
    let push = Bench::push(&out);
    assert_eq!((out.intent.mode, push.request, push.wants), (Mode::Holding, Some(c(2, 1, 0)), Some(c(3, 1, 0))));
    assert_eq!(b.coord.plan().first(), Some(&c(1, 1, 0)));
    let end = *b.coord.plan().last().unwrap();
    assert!(end.0[0] >= 4 && end != c(4, 1, 0), "{:?}", b.coord.plan());
    // Its priority stops being refreshed on its goal: the tick before it decided to leave.
    let since = Bench::push(&out).priority.since;
    assert_eq!(since, 0, "never refreshed before");
    assert_eq!(Bench::push(&b.step(&[coming])).priority.since, since);
    // A neighbour that wants elsewhere, or asks for nothing, does not make it leave.
    for other in [wanting(1, c(2, 1, 0), c(3, 1, 0)), settled(1, c(2, 1, 0), 5)] {
        let mut b = parked_at_the_mouth_of_the_end(making_way());
        assert_eq!(b.step(&[other]).intent.mode, Mode::Arrived);
    }
    // Asking for its cell counts as wanting it.
    let mut b = parked_at_the_mouth_of_the_end(making_way());
    let asking = claiming(settled(1, c(2, 1, 0), 5), c(1, 1, 0), true);
    assert_eq!(b.step(&[asking]).intent.mode, Mode::Holding);
    // Only a settled neighbour next to it counts: not one flying elsewhere, not one further out.
    let mut moving = wanting(1, c(2, 1, 0), c(1, 1, 0));
    moving.intent.as_mut().unwrap().target = Some(c(3, 1, 0));
    moving.intent.as_mut().unwrap().mode = Mode::Moving;
    for other in [moving, wanting(1, c(3, 1, 0), c(1, 1, 0))] {
        let mut b = parked_at_the_mouth_of_the_end(making_way());
        assert_eq!(b.step(&[other]).intent.mode, Mode::Arrived, "{other:?}");
    }
}

#[test]
fn it_makes_way_only_before_a_dead_end_one_cell_wide_with_a_way_out_behind() {
    let coming = wanting(1, c(2, 1, 0), c(1, 1, 0));
    let mode = |walls: &[Cell]| {
        let mut b = parked_at_the_mouth_of_the_end(making_way());
        b.map.observe(walls);
        b.step(&[coming]).intent.mode
    };
    assert_eq!(mode(&[]), Mode::Holding);
    // Nothing beyond its goal: the neighbour's goal is not past it.
    assert_eq!(mode(&[c(0, 1, 0)]), Mode::Arrived);
    // The far end opens (a room above): the neighbour can be let past inside.
    let mut b = parked_at_the_mouth_in(making_way(), 2);
    let out = b.step(&[coming]);
    assert_eq!(out.intent.mode, Mode::Arrived, "a corridor with cells above it is no dead end");
    // The corridor behind the neighbour ends too (its mouth walled off): nowhere to make way to.
    assert_eq!(mode(&[c(4, 0, 0), c(4, 2, 0), c(5, 1, 0)]), Mode::Arrived);
}

#[test]
fn making_way_it_never_goes_deeper_and_comes_back_once_the_neighbour_is_in_the_end() {
    let mut b = parked_at_the_mouth_of_the_end(making_way());
    // The neighbour pushes: it would have to go deeper, which it will not: it refuses.
    let pushing = claiming(wanting(1, c(2, 1, 0), c(1, 1, 0)), c(1, 1, 0), true);
    let mut pushing_higher = pushing;
    pushing_higher.intent.as_mut().unwrap().push.as_mut().unwrap().priority = Priority { since: 0, origin: 1 };
    let out = b.step(&[pushing_higher]);
    assert_eq!(out.intent.mode, Mode::Holding);
    let out = b.step(&[pushing_higher]);
    assert!(Bench::push(&out).refuses, "{out:?}");
    assert_eq!(out.intent.proposal, None);
    // The neighbour retreats: it follows out.
    let retreated = wanting(1, c(3, 1, 0), c(2, 1, 0));
    let out = b.step(&[retreated]);
    assert_eq!(out.intent.proposal, Some(c(2, 1, 0)));
    // Once the neighbour is in the end, the way is made: it heads for its goal again.
    let mut b = parked_at_the_mouth_of_the_end(making_way());
    b.step(&[wanting(1, c(2, 1, 0), c(1, 1, 0))]);
    let mut into_the_end = settled(1, c(1, 1, 1), 5);
    into_the_end.intent.as_mut().unwrap().target = Some(c(0, 1, 0));
    into_the_end.intent.as_mut().unwrap().mode = Mode::Moving;
    let out = b.step(&[into_the_end]);
    assert_eq!(out.intent.mode, Mode::Arrived, "back to its goal");
    // Out of sight ends it too.
    let mut b = parked_at_the_mouth_of_the_end(making_way());
    b.step(&[wanting(1, c(2, 1, 0), c(1, 1, 0))]);
    assert_eq!(b.step(&[]).intent.mode, Mode::Arrived);
}

#[test]
fn making_way_ends_after_eight_turns_in_which_neither_moved() {
    // It leaves the corridor; the neighbour, still in sight, stays where it is: eight turns after
    // its own last move it heads for its goal again.
    let mut b = parked_at_the_mouth_of_the_end(making_way());
    b.step(&[wanting(1, c(2, 1, 0), c(1, 1, 0))]);
    let elsewhere = wanting(1, c(5, 2, 0), c(5, 1, 0));
    let mut last_move = b.tick;
    let mut at = b.coord.setpoint();
    while b.coord.plan().last() != Some(&c(1, 1, 0)) {
        b.step(&[elsewhere]);
        if b.coord.setpoint() != at {
            (at, last_move) = (b.coord.setpoint(), b.tick);
        }
        assert!(b.tick < 1000);
    }
    assert!(at.0[0] >= 4, "it left the corridor meanwhile: {at:?}");
    let t = (b.tick - last_move) as f64 * DT;
    assert!((8.0..8.0 + 2.0 * DT).contains(&t), "{t} s");
    // A neighbour that keeps moving keeps it waiting: sixteen turns of it moving about.
    let mut b = parked_at_the_mouth_of_the_end(making_way());
    b.step(&[wanting(1, c(2, 1, 0), c(1, 1, 0))]);
    for k in 0..64 {
        let around = wanting(1, if k % 8 < 4 { c(5, 2, 0) } else { c(4, 2, 0) }, c(5, 1, 0));
        b.step(&[around]);
        if b.tick > 30 {
            assert_ne!(b.coord.plan().last(), Some(&c(1, 1, 0)), "tick {}", b.tick);
        }
    }
}

#[test]
fn making_way_ends_once_it_has_used_up_its_moves() {
    // Pushed on and on by a higher neighbour following it, it moves every turn: after 2·5 + 8 =
    // 18 moves it heads for its goal again, though the UAV it made way for (still in sight,
    // moving about) has not passed.
    let mut b = parked_at_the_mouth_of_the_end(making_way());
    b.step(&[wanting(1, c(2, 1, 0), c(1, 1, 0))]);
    let mut moves = 0;
    let (mut at, mut behind) = (b.coord.setpoint(), c(0, 1, 0));
    for k in 0..400 {
        if b.coord.plan().last() == Some(&c(1, 1, 0)) {
            break;
        }
        // UAV 1 moves about in sight, out of the way (a bench: where does not matter, only that
        // it moves); UAV 2, higher, asks for this UAV's cell from the cell it last left.
        let wanderer = wanting(1, if k % 2 == 0 { c(0, 0, 1) } else { c(1, 0, 1) }, c(2, 0, 1));
        let mut pusher = claiming(settled(2, behind, 0), at, true);
        pusher.intent.as_mut().unwrap().push.as_mut().unwrap().priority = Priority { since: 0, origin: 2 };
        b.step(&[wanderer, pusher]);
        if b.coord.setpoint() != at {
            moves += 1;
            (behind, at) = (at, b.coord.setpoint());
        }
    }
    assert_eq!(b.coord.plan().last(), Some(&c(1, 1, 0)), "it gave up after {moves} moves");
    assert_eq!(moves, 18);
}

fn grouping() -> PolicyParams {
    PolicyParams { kind: PolicyKind::PibtGroup, ..PolicyParams::default() }
}

/// A settled `pibt_group` neighbour in `cell` that publishes its `goal`.
fn with_goal(id: UavId, cell: Cell, goal: Cell) -> NeighbourView {
    let mut view = settled(id, cell, 5);
    view.intent.as_mut().unwrap().push.as_mut().unwrap().goal = Some(goal);
    view
}

/// The same neighbour handing out `moves` as step `step` of a plan it leads.
fn leading(mut view: NeighbourView, step: u16, moves: &[(UavId, Cell)]) -> NeighbourView {
    let push = view.intent.as_mut().unwrap().push.as_mut().unwrap();
    push.group = Some(Directive { step, moves: swarm_common::intent::Moves::from_slice(moves).unwrap() });
    view
}

fn group_events(out: &CoordOutput) -> Vec<CoordEvent> {
    out.events
        .iter()
        .copied()
        .filter(|e| matches!(e, CoordEvent::GroupSearch { .. } | CoordEvent::GroupPlanEnded { .. }))
        .collect()
}

#[test]
fn listed_in_a_neighbours_plan_it_flies_to_its_cell_instead_of_deciding() {
    let room = Room { size: [5, 2, 1], cell: 1.0 };
    let bench = || Bench::with(grouping(), 0, room, c(1, 0, 0), c(3, 0, 0));
    // It publishes its goal (only under pibt_group).
    assert_eq!(Bench::push(&bench().step(&[])).goal, Some(c(3, 0, 0)));
    let plain = Bench::with(making_way(), 0, room, c(1, 0, 0), c(3, 0, 0)).step(&[]);
    assert_eq!(Bench::push(&plain).goal, None);
    // In its way, a neighbour asks nothing: PIBT pushes it.
    let ahead = with_goal(1, c(2, 0, 0), c(2, 0, 0));
    let out = bench().step(&[ahead]);
    assert_eq!((out.intent.proposal, Bench::push(&out).request), (None, Some(c(2, 0, 0))));
    // The same neighbour handing it [1,1,0], off its way: it proposes that cell, then commits.
    let plan = leading(ahead, 1, &[(1, c(2, 0, 0)), (0, c(1, 1, 0))]);
    let mut b = bench();
    let out = b.step(&[plan]);
    assert_eq!((out.intent.proposal, Bench::push(&out).request), (Some(c(1, 1, 0)), None));
    assert_eq!(b.step(&[plan]).intent.target, Some(c(1, 1, 0)));
    // Handed the cell it is in, it stays, and serves no push meanwhile.
    let stay = leading(ahead, 1, &[(1, c(2, 0, 0)), (0, c(1, 0, 0))]);
    let asking = claiming(settled(2, c(0, 0, 0), 0), c(1, 0, 0), true);
    let out = bench().step(&[stay, asking]);
    assert_eq!((out.intent.proposal, Bench::push(&out).request, Bench::push(&out).serves), (None, None, None));
    // A plan for others, or one handing it a cell it cannot fly to in one step, is ignored.
    for other in [leading(ahead, 1, &[(1, c(2, 1, 0))]), leading(ahead, 1, &[(0, c(3, 1, 0))])] {
        let out = bench().step(&[other]);
        assert_eq!(Bench::push(&out).request, Some(c(2, 0, 0)), "{other:?}");
    }
    // Listed by two, it follows the higher-ranked leader (the one away from its goal longer).
    let mut older = with_goal(3, c(1, 1, 0), c(4, 1, 0));
    older.intent.as_mut().unwrap().push.as_mut().unwrap().priority.since = 1;
    let older = leading(older, 1, &[(3, c(1, 1, 0)), (0, c(0, 0, 0))]);
    let out = bench().step(&[plan, older]);
    assert_eq!(out.intent.proposal, Some(c(0, 0, 0)));
}

/// UAV 5 in the corridor of the two-UAV test in agent/tests/pibt.rs, on the cell of the other's
/// goal [4,0,0] with its own goal [3,0,0] next to it, held by UAV 1, whose goal is [4,0,0]. The
/// side pocket off [5,0,0] (when `pocket`) is the only way past.
fn corridor_pair(pocket: bool) -> Bench {
    corridor_pair_with(grouping(), pocket)
}

fn corridor_pair_with(policy: PolicyParams, pocket: bool) -> Bench {
    let room = Room { size: [7, 2, 1], cell: 1.0 };
    let mut b = Bench::with(policy, 5, room, c(4, 0, 0), c(3, 0, 0));
    let walls: Vec<Cell> = (0..7).filter(|&x| x != 1 && (x != 5 || !pocket)).map(|x| c(x, 1, 0)).collect();
    b.map.observe(&walls);
    b
}

#[test]
fn seeing_the_same_configuration_come_back_it_searches_a_plan_and_hands_it_out() {
    let mut b = corridor_pair(true);
    let (here, there) = (with_goal(1, c(3, 0, 0), c(4, 0, 0)), with_goal(1, c(2, 0, 0), c(4, 0, 0)));
    assert!(group_events(&b.step(&[here])).is_empty());
    assert!(group_events(&b.step(&[there])).is_empty(), "a new configuration");
    // The first again: it is cycling with UAV 1.
    let out = b.step(&[here]);
    let searched = group_events(&out);
    assert!(
        matches!(searched[..], [CoordEvent::GroupSearch { cause: SearchCause::Cycle, members: 2, outcome: GroupSearched::Plan { steps } }] if steps >= 5),
        "{searched:?}"
    );
    let d = Bench::push(&out).group.expect("it leads");
    assert_eq!(d.step, 1);
    assert_eq!(d.moves.as_slice().iter().map(|m| m.0).collect::<Vec<_>>(), [5, 1], "itself first");
    // Nobody follows another into its cell in a step, nor swaps.
    let (mine, theirs) = (d.cell_of(5).unwrap(), d.cell_of(1).unwrap());
    assert!(mine != c(3, 0, 0) && theirs != c(4, 0, 0), "nobody follows: {d:?}");
    assert_eq!(out.intent.proposal, (mine != c(4, 0, 0)).then_some(mine));
    // UAV 1 never follows: after four turns without the step done, the plan is given up and
    // PIBT decides again.
    let stalled = (0..64).map(|_| b.step(&[here])).find(|out| !group_events(out).is_empty()).expect("given up");
    assert_eq!(group_events(&stalled), [CoordEvent::GroupPlanEnded { completed: false }]);
    assert_eq!(Bench::push(&stalled).group, None);
}

#[test]
fn with_no_way_past_inside_its_region_it_says_so_and_pibt_goes_on() {
    let mut b = corridor_pair(false);
    let (here, there) = (with_goal(1, c(3, 0, 0), c(4, 0, 0)), with_goal(1, c(2, 0, 0), c(4, 0, 0)));
    b.step(&[here]);
    b.step(&[there]);
    let out = b.step(&[here]);
    assert_eq!(
        group_events(&out),
        [CoordEvent::GroupSearch { cause: SearchCause::Cycle, members: 2, outcome: GroupSearched::NoPlan }]
    );
    assert_eq!(Bench::push(&out).group, None);
    // PIBT as before: it asks UAV 1 for its goal cell.
    assert_eq!(Bench::push(&out).request, Some(c(3, 0, 0)));
    // And it does not search again for four turns, however often the configuration comes back;
    // then it does.
    let again = (0..40)
        .map(|tick| (tick, group_events(&b.step(&[if tick % 2 == 0 { there } else { here }]))))
        .find(|(_, events)| !events.is_empty())
        .expect("it searches again");
    assert_eq!(
        again.1,
        [CoordEvent::GroupSearch { cause: SearchCause::Cycle, members: 2, outcome: GroupSearched::NoPlan }]
    );
    // Searched at 0.75 s, quiet until 4.75 s: the 19th tick, the 15th of this loop.
    assert_eq!(again.0, 15, "searched again after {} ticks", again.0 + 1);
}

#[test]
fn off_its_goal_with_nothing_moving_round_it_for_twenty_turns_it_searches() {
    // UAV 1 never moves: no configuration comes back, so nothing is cycling; standing still
    // off its goal is the cause. Turns of half a second: twenty of them are 10 s.
    let turn_time = 0.5;
    let policy = PolicyParams { turn_time, ..grouping() };
    let mut b = corridor_pair_with(policy, true);
    let here = with_goal(1, c(3, 0, 0), c(4, 0, 0));
    let (tick, searched) = (1..400u64)
        .map(|tick| (tick, group_events(&b.step(&[here]))))
        .find(|(_, events)| !events.is_empty())
        .expect("it searches");
    assert!(
        matches!(
            searched[..],
            [CoordEvent::GroupSearch { cause: SearchCause::Still, members: 2, outcome: GroupSearched::Plan { .. } }]
        ),
        "{searched:?}"
    );
    let turns = tick as f64 * DT / turn_time;
    assert!((20.0..21.0).contains(&turns), "searched after {turns} turns");
    // On its goal, it never does.
    let mut settled_on_goal = Bench::with(grouping(), 5, Room { size: [7, 2, 1], cell: 1.0 }, c(4, 0, 0), c(4, 0, 0));
    assert!((0..400).all(|_| group_events(&settled_on_goal.step(&[here])).is_empty()));
}

#[test]
fn a_leader_gives_its_plan_up_to_a_higher_ranked_one_planning_for_its_members() {
    let mut b = corridor_pair(true);
    let (here, there) = (with_goal(1, c(3, 0, 0), c(4, 0, 0)), with_goal(1, c(2, 0, 0), c(4, 0, 0)));
    b.step(&[here]);
    b.step(&[there]);
    assert!(Bench::push(&b.step(&[here])).group.is_some());
    // UAV 2, away from its goal since tick 0 as UAV 5 is, outranks it (the lower id) and plans
    // for UAV 1.
    let mut senior = with_goal(2, c(6, 0, 0), c(0, 0, 0));
    senior.intent.as_mut().unwrap().push.as_mut().unwrap().priority.since = 0;
    let senior = leading(senior, 1, &[(2, c(6, 0, 0)), (1, c(2, 0, 0))]);
    let out = b.step(&[here, senior]);
    assert_eq!(group_events(&out), [CoordEvent::GroupPlanEnded { completed: false }]);
    assert_eq!(Bench::push(&out).group, None);
}

#[test]
fn a_member_flying_to_its_cell_is_progress_however_long_the_flight() {
    let mut b = corridor_pair(true);
    let (here, there) = (with_goal(1, c(3, 0, 0), c(4, 0, 0)), with_goal(1, c(2, 0, 0), c(4, 0, 0)));
    b.step(&[here]);
    b.step(&[there]);
    let d = Bench::push(&b.step(&[here])).group.expect("it leads");
    // Wherever the plan sends UAV 1 first (its own cell if it stays), it is seen flying there
    // (from [3,0,0]) for six turns: the plan holds.
    let mut flying = here;
    let to = d.cell_of(1).unwrap();
    let intent = flying.intent.as_mut().unwrap();
    (intent.target, intent.mode) = (Some(if to == c(3, 0, 0) { c(2, 0, 0) } else { to }), Mode::Moving);
    for tick in 0..24 {
        let out = b.step(&[flying]);
        assert!(group_events(&out).is_empty() && Bench::push(&out).group.is_some(), "tick {tick}: {out:?}");
    }
}

#[test]
fn a_member_out_of_sight_ends_the_plan_at_once() {
    let mut b = corridor_pair(true);
    let (here, there) = (with_goal(1, c(3, 0, 0), c(4, 0, 0)), with_goal(1, c(2, 0, 0), c(4, 0, 0)));
    b.step(&[here]);
    b.step(&[there]);
    assert!(Bench::push(&b.step(&[here])).group.is_some(), "it leads");
    let out = b.step(&[]);
    assert_eq!(group_events(&out), [CoordEvent::GroupPlanEnded { completed: false }]);
    assert_eq!(Bench::push(&out).group, None);
}

#[test]
fn making_way_when_it_starts_to_lead_it_leaves_the_making_way_field_for_its_goal() {
    // The UAV of `corridor_pair(true)`, driven as a `Pibt` to see its fields.
    let bench = corridor_pair(true);
    let (room, map) = (Room { size: [7, 2, 1], cell: 1.0 }, bench.map);
    let mut uav = Pibt::new(5, room, c(4, 0, 0), c(3, 0, 0), grouping());
    let step = |uav: &mut Pibt, tick: u64, neighbour: NeighbourView| {
        let neighbours = [NeighbourView { intent_tick: tick - 1, ..neighbour }];
        let input = CoordInput {
            tick,
            time: tick as f64 * DT,
            reached: Some(uav.setpoint()),
            trail: &[],
            map: &map,
            neighbours: &neighbours,
            predicted: &[],
        };
        uav.step(&input)
    };
    let (here, there) = (with_goal(1, c(3, 0, 0), c(4, 0, 0)), with_goal(1, c(2, 0, 0), c(4, 0, 0)));
    step(&mut uav, 1, here);
    step(&mut uav, 2, there);
    // Making way out of the whole corridor for UAV 1, as if its goal lay past a dead end.
    let corridor: Vec<Cell> = (0..7).map(|x| c(x, 0, 0)).collect();
    let seen = (c(4, 0, 0), c(3, 0, 0), 3.0 * DT);
    uav.making_way = Some(MakeWay { to: 1, beyond: vec![c(0, 0, 0)], clear: corridor, seen, moves_left: 20 });
    uav.field = None;
    // The configuration comes back: it searches, leads, and the plan takes over from making way.
    let out = step(&mut uav, 3, here);
    assert!(Bench::push(&out).group.is_some(), "it leads: {out:?}");
    assert_eq!(uav.making_way, None);
    assert_eq!(uav.field().steps(c(3, 0, 0)), 0, "its field leads to its goal again");
}
