//! The largest message an honest peer sends, per direction and per room: the sizes the
//! world's zenoh session lets in from any one client ([`crate::bus::Door`], docs/faults.md
//! "Floods"). Anything larger is dropped by zenoh before the world decodes it.
//!
//! The bounds are computed from the encoding itself (postcard: varints for integers, 8 bytes
//! per `f64`), by encoding the largest value of every field, so that a change of a message's
//! layout moves the bound with it; the tests check that no message an agent can build in the
//! room exceeds it.

use crate::grid::Cell;
use crate::intent::{Directive, Intent, Mode, Moves, Priority, Push, StuckReason, Trail, UavId};
use crate::protocol::{encode, AgentToWorld, Command, Hello, MAX_MESSAGE_BYTES};

/// The longest reason an agent gives when it leaves [bytes]; longer ones are cut
/// ([`leave_reason`]).
pub const MAX_LEAVE_REASON_BYTES: usize = 256;

/// `reason` cut to at most [`MAX_LEAVE_REASON_BYTES`], at a character boundary.
pub fn leave_reason(mut reason: String) -> String {
    let mut end = reason.len().min(MAX_LEAVE_REASON_BYTES);
    while !reason.is_char_boundary(end) {
        end -= 1;
    }
    reason.truncate(end);
    reason
}

/// The largest join request [bytes].
pub fn max_hello_bytes() -> usize {
    encode(&Hello { protocol: u16::MAX, requested: Some(UavId::MAX) }).len()
}

/// The largest message an agent sends on its command key in a room of `size` cells [bytes]:
/// a command whose plan visits every cell of the room (an A* path never visits a cell twice),
/// or a leave; never more than [`MAX_MESSAGE_BYTES`].
pub fn max_agent_message_bytes(size: [u32; 3]) -> usize {
    let far = far_cell(size);
    let cells: u64 = size.iter().map(|&s| u64::from(s)).product();
    let without_plan = encode(&AgentToWorld::Command(largest_command(far, Vec::new()))).len();
    // The empty plan's length is one varint byte; a plan of `cells` cells takes a longer one.
    let command = (without_plan - 1) as u64 + varint_len(cells) + cells * cell_bytes(far);
    let leave = encode(&AgentToWorld::Leave { id: UavId::MAX, reason: "x".repeat(MAX_LEAVE_REASON_BYTES) }).len();
    command.max(leave as u64).min(MAX_MESSAGE_BYTES as u64) as usize
}

/// The cell one step past the room's last cell on every axis: its encoding is at least as
/// long as that of any cell an agent names (inside the room, or one step outside it, on
/// either side, when a temporary goal falls out of it).
fn far_cell(size: [u32; 3]) -> Cell {
    let coordinate = |s: u32| i32::try_from(s).unwrap_or(i32::MAX);
    Cell::new(coordinate(size[0]), coordinate(size[1]), coordinate(size[2]))
}

fn cell_bytes(cell: Cell) -> u64 {
    cell.0.iter().map(|&c| varint_len(u64::from((c << 1) as u32 ^ (c >> 31) as u32))).sum()
}

/// The length of an unsigned LEB128 varint, as postcard writes integers.
fn varint_len(v: u64) -> u64 {
    u64::from((64 - v.leading_zeros()).max(1).div_ceil(7))
}

fn largest_command(far: Cell, plan: Vec<Cell>) -> Command {
    let priority = Priority { since: u64::MAX, origin: UavId::MAX };
    let push = Push {
        priority,
        request: Some(far),
        serves: Some(UavId::MAX),
        refuses: true,
        wants: Some(far),
        making_way: Some(UavId::MAX),
        goal: Some(far),
        group: Some(Directive {
            step: u16::MAX,
            moves: Moves::from_slice(&[(UavId::MAX, far); Moves::CAPACITY]).expect("a full group"),
        }),
    };
    let intent = Intent {
        rank: u32::MAX,
        occupied: far,
        target: Some(far),
        proposal: Some(far),
        mode: Mode::Stuck(StuckReason::NoPath),
        push: Some(push),
        trail: Trail::from_cells(&[far; Trail::CAPACITY]).expect("a full trail"),
    };
    Command {
        id: UavId::MAX,
        tick: u64::MAX,
        thrust: f64::MAX,
        moment: [f64::MAX; 3],
        setpoint: [f64::MAX; 3],
        intent,
        waits: u32::MAX,
        temporary_goals: u32::MAX,
        goal: far,
        plan,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_bound_is_the_size_of_the_largest_command_exactly() {
        for size in [[1, 1, 1], [4, 3, 2], [10, 10, 3], [130, 2, 1]] {
            let far = far_cell(size);
            let cells = size.iter().product::<u32>() as usize;
            let largest = encode(&AgentToWorld::Command(largest_command(far, vec![far; cells]))).len();
            assert_eq!(max_agent_message_bytes(size), largest.max(leave_bytes()), "{size:?}");
        }
        assert_eq!(max_agent_message_bytes([4096, 4096, 1]), MAX_MESSAGE_BYTES, "capped at the decoder's limit");
    }

    fn leave_bytes() -> usize {
        encode(&AgentToWorld::Leave { id: UavId::MAX, reason: "x".repeat(MAX_LEAVE_REASON_BYTES) }).len()
    }

    #[test]
    fn a_command_naming_cells_one_step_outside_the_room_fits_where_the_varints_grow() {
        // 64 and 8192 are the first coordinates whose encoding takes one byte more.
        for size in [[63, 1, 1], [64, 2, 1], [8191, 1, 1], [8192, 1, 1]] {
            let cells = size.iter().product::<u32>() as usize;
            for outside in [Cell::new(size[0] as i32, 0, 0), Cell::new(-1, -1, -1)] {
                let command = largest_command(outside, vec![outside; cells]);
                let len = encode(&AgentToWorld::Command(command)).len();
                assert!(len <= max_agent_message_bytes(size), "{size:?} {outside:?}: {len}");
            }
        }
    }

    #[test]
    fn varints_are_as_long_as_postcard_writes_them() {
        for v in [0u64, 1, 127, 128, 16_383, 16_384, u64::from(u32::MAX), u64::MAX] {
            assert_eq!(varint_len(v) as usize, postcard::to_stdvec(&v).unwrap().len(), "{v}");
        }
        for c in [0i32, -1, 63, -64, 64, 4097, i32::MAX, i32::MIN] {
            let cell = Cell::new(c, 0, 0);
            let encoded = postcard::to_stdvec(&cell).unwrap().len() as u64;
            assert_eq!(cell_bytes(cell), encoded, "{c}");
        }
    }

    #[test]
    fn a_leave_reason_is_cut_at_a_character_boundary() {
        assert_eq!(leave_reason("short".into()), "short");
        let exactly = "x".repeat(MAX_LEAVE_REASON_BYTES);
        assert_eq!(leave_reason(exactly.clone() + "y"), exactly);
        assert_eq!(leave_reason(exactly.clone()), exactly);
        let long = "é".repeat(MAX_LEAVE_REASON_BYTES);
        let cut = leave_reason(long);
        assert!(cut.len() <= MAX_LEAVE_REASON_BYTES && cut.len() >= MAX_LEAVE_REASON_BYTES - 1, "{}", cut.len());
        assert!(cut.chars().all(|c| c == 'é'));
        // A cut that falls inside a character moves back to the character's start.
        let odd = format!("a{}", "é".repeat(MAX_LEAVE_REASON_BYTES));
        let cut = leave_reason(odd);
        assert_eq!(cut.len(), MAX_LEAVE_REASON_BYTES - 1, "the last whole character before the limit");
        assert!(cut.starts_with('a') && cut[1..].chars().all(|c| c == 'é'));
        assert_eq!(max_hello_bytes(), encode(&Hello { protocol: u16::MAX, requested: Some(UavId::MAX) }).len());
        assert!(max_hello_bytes() <= 16, "a join request is a few bytes: {}", max_hello_bytes());
    }

    fn cell_in(size: [u32; 3]) -> impl Strategy<Value = Cell> {
        (-1..=size[0] as i32, -1..=size[1] as i32, -1..=size[2] as i32).prop_map(|(i, j, k)| Cell::new(i, j, k))
    }

    /// A room, and cells in it (or one step outside) for every cell field and for a plan as
    /// long as the room has cells, or shorter.
    fn room_and_cells() -> impl Strategy<Value = ([u32; 3], [Cell; 5], Vec<Cell>)> {
        (1u32..40, 1u32..40, 1u32..8).prop_flat_map(|(a, b, c)| {
            let size = [a, b, c];
            let cells = (a * b * c) as usize;
            let five = [cell_in(size), cell_in(size), cell_in(size), cell_in(size), cell_in(size)];
            (Just(size), five, proptest::collection::vec(cell_in(size), 0..=cells))
        })
    }

    proptest! {
        #[test]
        fn no_command_an_agent_builds_in_the_room_exceeds_the_bound(
            (size, [a, b, c, d, e], plan) in room_and_cells(),
            tick in any::<u64>(),
            since in any::<u64>(),
            waits in any::<u32>(),
            stuck in any::<bool>(),
        ) {
            let intent = Intent {
                rank: waits,
                occupied: a,
                target: Some(b),
                proposal: stuck.then_some(c),
                mode: if stuck { Mode::Stuck(StuckReason::NoProgress) } else { Mode::Moving },
                push: Some(Push {
                    priority: Priority { since, origin: waits },
                    request: Some(d),
                    serves: Some(waits),
                    refuses: stuck,
                    wants: Some(e),
                    making_way: Some(waits),
                    goal: Some(d),
                    group: Some(Directive { step: waits as u16, moves: Moves::from_slice(&[(waits, a), (waits, e)]).unwrap() }),
                }),
                trail: Trail::from_cells(&[a, b, c, d, e]).unwrap(),
            };
            let command = Command {
                id: waits,
                tick,
                thrust: -f64::MAX,
                moment: [f64::MIN_POSITIVE; 3],
                setpoint: [1.5; 3],
                intent,
                waits,
                temporary_goals: waits,
                goal: e,
                plan,
            };
            let len = encode(&AgentToWorld::Command(command)).len();
            prop_assert!(len <= max_agent_message_bytes(size), "{len} > {}", max_agent_message_bytes(size));
        }
    }
}
