//! What each UAV observes (docs/coordination.md §2): the obstacle cells whose centre lies within
//! `range` of its position and the other UAVs within `range`. "Within" is inclusive: a centre at
//! exactly `range` is seen.
//!
//! Both searches cost what a UAV's neighbourhood holds, not what the room or the fleet holds:
//! UAVs go through a [`NeighbourGrid`](neighbour_grid::NeighbourGrid) (a uniform grid hash with
//! buckets as large as the range, so every neighbour sits in one of the 27 buckets around a UAV's
//! own; a few UAVs are simply compared pair by pair, with the same distances), and obstacles are looked
//! up only in the cells of the sensing ball, column by column. The lookup works on an
//! [`Occupancy`] as it stands; a world whose obstacles do not move builds [`ObstacleColumns`]
//! once, which lists each column's obstacle layers and skips the free cells altogether.

use std::ops::Range;

use nalgebra::Vector3;
use swarm_common::grid::{Cell, Occupancy, Room};

use crate::physics::fleet::PARALLEL_CHUNK;
use crate::physics::neighbour_grid;

/// What one UAV perceives this tick. Plain data, sorted, so that runs are reproducible.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Perception {
    /// Obstacle cells whose centre is within range, in ascending [`Cell`] order.
    pub obstacles: Vec<Cell>,
    /// Ids of the other UAVs within range, ascending.
    pub neighbours: Vec<usize>,
}

/// The sensing model: one range for every UAV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensing {
    range: f64,
}

impl Sensing {
    /// Sensing with radius `range` [m] (finite, > 0; SensingParams::range, default 3).
    pub fn new(range: f64) -> Self {
        assert!(range.is_finite() && range > 0.0, "sensing range must be finite and positive, got {range}");
        Self { range }
    }

    /// The sensing radius [m].
    pub fn range(&self) -> f64 {
        self.range
    }

    /// True when a point at `target` is seen from `position` (both in metres, world frame).
    #[inline]
    pub fn sees(&self, position: &Vector3<f64>, target: &Vector3<f64>) -> bool {
        (target - position).norm() <= self.range
    }

    /// What every UAV at `positions` (indexed by id, [m]) perceives in a room with `obstacles`
    /// (an [`Occupancy`], or the faster [`ObstacleColumns`] built from it).
    /// A UAV with a non-finite position perceives nothing and is seen by no one.
    pub fn perceive(&self, positions: &[Vector3<f64>], obstacles: &impl ObstacleLookup) -> Vec<Perception> {
        // One scratch list grows once; each UAV's list is then allocated at its final length.
        let mut scratch = Vec::new();
        let mut perceptions: Vec<Perception> = positions
            .iter()
            .map(|p| {
                scratch.clear();
                self.obstacles_near(p, obstacles, &mut scratch);
                Perception { obstacles: scratch.clone(), neighbours: Vec::new() }
            })
            .collect();
        self.add_neighbours(positions, &mut perceptions);
        perceptions
    }

    /// [`Sensing::perceive`] with each UAV's obstacle cells gathered on the threads of the rayon
    /// pool it is called from. Every UAV's list is its own, so the result is the same for any
    /// number of threads.
    pub fn perceive_parallel<O: ObstacleLookup + Sync>(
        &self,
        positions: &[Vector3<f64>],
        obstacles: &O,
    ) -> Vec<Perception> {
        use rayon::prelude::*;
        let mut perceptions: Vec<Perception> = positions
            .par_iter()
            .with_min_len(PARALLEL_CHUNK)
            .map_init(Vec::new, |scratch, p| {
                scratch.clear();
                self.obstacles_near(p, obstacles, scratch);
                Perception { obstacles: scratch.clone(), neighbours: Vec::new() }
            })
            .collect();
        self.add_neighbours(positions, &mut perceptions);
        perceptions
    }

    /// Every pair within range, each in the other's list, in ascending order.
    fn add_neighbours(&self, positions: &[Vector3<f64>], perceptions: &mut [Perception]) {
        neighbour_grid::for_each_pair_within(positions, self.range, |a, b, _| {
            perceptions[a].neighbours.push(b);
            perceptions[b].neighbours.push(a);
        });
        for p in perceptions {
            p.neighbours.sort_unstable();
        }
    }

    /// Appends the obstacle cells seen from `position` to `seen`, in ascending order. Walks the
    /// (x, y) columns of cells whose centre can be in range (the disc the ball casts on the floor)
    /// and, in each, only the z layers the ball reaches there (or, for a lookup that visits
    /// obstacle cells only, the ball's whole z range: a square root per column would cost more
    /// than the few extra candidates). The bounds are widened by a hair (1e-9 of a cell, far above
    /// the rounding of the arithmetic within 10⁶ cells of the origin) and every candidate is
    /// confirmed with [`Sensing::sees`], so the result is exactly the definition.
    fn obstacles_near<O: ObstacleLookup>(&self, position: &Vector3<f64>, obstacles: &O, seen: &mut Vec<Cell>) {
        if !position.iter().all(|c| c.is_finite()) {
            return;
        }
        let room = obstacles.room();
        let cell = room.cell;
        let per_cell = 1.0 / cell;
        let r = self.range;
        // Cell indices k whose centre (k + ½)·cell lies in [lo, hi], clipped to the room's n cells.
        // The arguments are clamped to [−1, n] before the conversion, so `as` neither saturates
        // nor truncates towards zero on a negative value.
        let span = |lo: f64, hi: f64, n: u32| {
            let first = (lo * per_cell - 0.5 - 1e-9).clamp(-1.0, n as f64);
            let last = (hi * per_cell - 0.5 + 1e-9).clamp(-1.0, n as f64);
            let first = first as i32 + ((first as i32 as f64) < first) as i32;
            let last = last as i32 - ((last as i32 as f64) > last) as i32;
            first.max(0)..last.min(n as i32 - 1) + 1
        };
        let slack = 1e-9 * r * r;
        let ball_layers = span(position.z - r, position.z + r, room.size[2]);
        for i in span(position.x - r, position.x + r, room.size[0]) {
            let dx = (i as f64 + 0.5) * cell - position.x;
            let rest_x = r * r - dx * dx + slack;
            if rest_x < 0.0 {
                continue;
            }
            let half_width = rest_x.sqrt();
            for j in span(position.y - half_width, position.y + half_width, room.size[1]) {
                let layers = if O::VISITS_ONLY_BLOCKED {
                    ball_layers.clone()
                } else {
                    let dy = (j as f64 + 0.5) * cell - position.y;
                    let half_height = (rest_x - dy * dy).max(0.0).sqrt();
                    span(position.z - half_height, position.z + half_height, room.size[2])
                };
                obstacles.for_each_blocked_in_column(i, j, layers, |k| {
                    // Room::centre's own arithmetic, inlined (it sits in another crate).
                    let centre = Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * cell;
                    if self.sees(position, &centre) {
                        seen.push(Cell::new(i, j, k));
                    }
                });
            }
        }
    }
}

/// Where [`Sensing`] looks obstacle cells up, one (x, y) column of cells at a time.
pub trait ObstacleLookup {
    /// True when [`ObstacleLookup::for_each_blocked_in_column`] costs what the column's obstacle
    /// cells cost, not what its free cells cost.
    const VISITS_ONLY_BLOCKED: bool;

    /// The room the obstacles are in.
    fn room(&self) -> &Room;

    /// Calls `visit(k)` for every obstacle cell (i, j, k) with k in `layers`, in ascending k.
    /// `i` and `j` are inside the room and `layers` lies within 0..nz.
    fn for_each_blocked_in_column(&self, i: i32, j: i32, layers: Range<i32>, visit: impl FnMut(i32));
}

impl ObstacleLookup for Occupancy {
    const VISITS_ONLY_BLOCKED: bool = false;

    fn room(&self) -> &Room {
        Occupancy::room(self)
    }

    fn for_each_blocked_in_column(&self, i: i32, j: i32, layers: Range<i32>, mut visit: impl FnMut(i32)) {
        for k in layers {
            if self.is_blocked(Cell::new(i, j, k)) {
                visit(k);
            }
        }
    }
}

/// The obstacle cells of an [`Occupancy`] as one bit mask per (x, y) column, bit k set when
/// cell (i, j, k) is blocked. Built once for obstacles that do not change (the world's ground
/// truth); sensing then finds a column's obstacle layers with a mask and a bit scan, without
/// touching free cells or branching on each one.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleColumns {
    room: Room,
    /// 64-bit words per column: ⌈nz / 64⌉.
    words: usize,
    /// Column (i, j) is `masks[(i + nx·j)·words ..][..words]`, layer k in bit k % 64 of word k / 64.
    masks: Vec<u64>,
}

impl ObstacleColumns {
    /// Indexes the obstacle cells of `obstacles` (one pass over the room).
    pub fn new(obstacles: &Occupancy) -> Self {
        let room = *obstacles.room();
        let [nx, ny, nz] = room.size.map(|n| n as usize);
        let words = nz.div_ceil(64);
        let mut masks = vec![0u64; nx * ny * words];
        for c in obstacles.blocked_cells() {
            let [i, j, k] = c.0.map(|v| v as usize);
            masks[(i + nx * j) * words + k / 64] |= 1 << (k % 64);
        }
        Self { room, words, masks }
    }
}

impl ObstacleLookup for ObstacleColumns {
    const VISITS_ONLY_BLOCKED: bool = true;

    fn room(&self) -> &Room {
        &self.room
    }

    fn for_each_blocked_in_column(&self, i: i32, j: i32, layers: Range<i32>, mut visit: impl FnMut(i32)) {
        if layers.is_empty() {
            return;
        }
        let column = (i as usize + self.room.size[0] as usize * j as usize) * self.words;
        let (lo, hi) = (layers.start as usize, layers.end as usize);
        for word in lo / 64..=(hi - 1) / 64 {
            let mut mask = self.masks[column + word];
            let first = lo.saturating_sub(word * 64);
            let end = hi - word * 64;
            mask &= !0u64 << first;
            if end < 64 {
                mask &= (1u64 << end) - 1;
            }
            while mask != 0 {
                visit((word * 64) as i32 + mask.trailing_zeros() as i32);
                mask &= mask - 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::neighbour_grid::{NeighbourGrid, FORWARD};
    use proptest::prelude::*;
    use swarm_common::grid::Room;

    fn brute_force(positions: &[Vector3<f64>], obstacles: &Occupancy, range: f64) -> Vec<Perception> {
        let s = Sensing::new(range);
        let room = obstacles.room();
        positions
            .iter()
            .enumerate()
            .map(|(i, p)| Perception {
                obstacles: {
                    let mut seen: Vec<Cell> =
                        obstacles.blocked_cells().filter(|&c| s.sees(p, &room.centre(c))).collect();
                    seen.sort_unstable();
                    seen
                },
                neighbours: (0..positions.len()).filter(|&j| j != i && s.sees(p, &positions[j])).collect(),
            })
            .collect()
    }

    #[test]
    fn forward_offsets_are_the_13_after_the_origin() {
        assert_eq!(FORWARD[0], [0, 0, 1]);
        assert_eq!(FORWARD[12], [1, 1, 1]);
        for o in FORWARD {
            assert!(!FORWARD.contains(&o.map(|c| -c)), "{o:?} and its opposite both listed");
        }
    }

    #[test]
    fn range_boundary_is_inclusive() {
        let room = Room { size: [10, 10, 10], cell: 1.0 };
        let mut occ = Occupancy::empty(room);
        // Seen from the centre of (1, 1, 1): (4, 1, 1) is at exactly 3 m, (4, 2, 1) at √10 m.
        occ.block(Cell::new(4, 1, 1));
        occ.block(Cell::new(4, 2, 1));
        occ.block(Cell::new(1, 1, 4));
        let positions = [Vector3::new(1.5, 1.5, 1.5), Vector3::new(4.5, 1.5, 1.5), Vector3::new(4.5, 1.5, 4.5)];
        let seen = Sensing::new(3.0).perceive(&positions, &occ);
        assert_eq!(seen[0].obstacles, vec![Cell::new(1, 1, 4), Cell::new(4, 1, 1)]);
        assert_eq!(seen[0].neighbours, vec![1]);
        assert_eq!(seen[1].neighbours, vec![0, 2]);
        assert_eq!(seen[2].neighbours, vec![1], "√18 m is out of range");
        assert_eq!(Sensing::new(3.0).perceive(&positions, &ObstacleColumns::new(&occ)), seen);
        let shorter = Sensing::new(3.0 - 1e-12).perceive(&positions, &occ);
        assert!(shorter[0].obstacles.is_empty() && shorter[0].neighbours.is_empty());
    }

    #[test]
    fn obstacle_columns_taller_than_one_mask_word_match_brute_force() {
        let room = Room { size: [3, 2, 140], cell: 0.5 };
        let mut occ = Occupancy::empty(room);
        for k in [0, 1, 62, 63, 64, 65, 100, 127, 128, 129, 139] {
            occ.block(Cell::new(1, 1, k));
            occ.block(Cell::new(2, 0, k));
        }
        let positions: Vec<Vector3<f64>> = (0..=285).map(|n| Vector3::new(0.8, 0.6, n as f64 * 0.25 - 0.4)).collect();
        for range in [0.3, 1.3, 2.6] {
            let expected = brute_force(&positions, &occ, range);
            assert!(expected.iter().filter(|p| !p.obstacles.is_empty()).count() >= 5, "range {range}");
            assert_eq!(
                Sensing::new(range).perceive(&positions, &ObstacleColumns::new(&occ)),
                expected,
                "range {range}"
            );
        }
    }

    #[test]
    fn a_uav_does_not_see_itself_and_a_lost_one_is_invisible() {
        let occ = Occupancy::empty(Room { size: [4, 4, 4], cell: 1.0 });
        let positions = [Vector3::new(1.0, 1.0, 1.0), Vector3::new(1.0, 1.0, 1.0), Vector3::new(f64::NAN, 1.0, 1.0)];
        let seen = Sensing::new(3.0).perceive(&positions, &occ);
        assert_eq!(seen[0].neighbours, vec![1]);
        assert_eq!(seen[1].neighbours, vec![0]);
        assert_eq!(seen[2], Perception::default());
    }

    #[test]
    fn pairs_far_outside_the_room_are_still_found() {
        let far = [Vector3::new(-1e12, 3.0, 1e15), Vector3::new(-1e12, 3.0, 1e15), Vector3::new(5.0, 5.0, 5.0)];
        let mut pairs = Vec::new();
        NeighbourGrid::new(&far, 1.0).for_each_pair_within(1.0, |a, b, d| pairs.push((a, b, d)));
        assert_eq!(pairs, vec![(0, 1, 0.0)]);
    }

    #[test]
    fn pairs_about_one_bucket_apart_match_brute_force() {
        // A thousand pairs whose rounded distance is within an ulp or two of the bucket size,
        // some just inside and some just outside the inclusive limit.
        let radius = 0.3;
        let points: Vec<Vector3<f64>> = (0..2000)
            .flat_map(|i| {
                let a = i as f64 * 0.1 + 0.05;
                [Vector3::new(a, 7.0 * a, 0.5), Vector3::new(a + radius, 7.0 * a, 0.5)]
            })
            .collect();
        let mut fast = Vec::new();
        NeighbourGrid::new(&points, radius).for_each_pair_within(radius, |a, b, _| fast.push((a, b)));
        fast.sort_unstable();
        let mut slow = Vec::new();
        for a in 0..points.len() {
            for b in a + 1..points.len() {
                if (points[a] - points[b]).norm() <= radius {
                    slow.push((a, b));
                }
            }
        }
        assert!(slow.len() > 500 && slow.len() < 2000, "{} of 2000 pairs within range", slow.len());
        assert_eq!(fast, slow);
    }

    fn fleet_and_room() -> impl Strategy<Value = (Vec<Vector3<f64>>, Occupancy, f64)> {
        let room = (2u32..9, 2u32..9, 2u32..6, prop_oneof![Just(1.0), Just(0.5), Just(1.7)]);
        room.prop_flat_map(|(nx, ny, nz, cell)| {
            let room = Room { size: [nx, ny, nz], cell };
            let extent = room.extent();
            // Some UAVs a little outside the room, too.
            let position = (-1.0..extent.x + 1.0, -1.0..extent.y + 1.0, -1.0..extent.z + 1.0)
                .prop_map(|(x, y, z)| Vector3::new(x, y, z));
            let cells = room.cell_count();
            (
                prop::collection::vec(position, 0..60),
                // About one cell in four is an obstacle.
                prop::collection::vec(prop::bool::weighted(0.25), cells..=cells),
                0.3f64..4.0,
            )
                .prop_map(move |(positions, blocked, range)| {
                    let mut occ = Occupancy::empty(room);
                    for (i, _) in blocked.iter().enumerate().filter(|(_, &b)| b) {
                        occ.block(room.cell_at_index(i));
                    }
                    (positions, occ, range)
                })
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

        #[test]
        fn perception_matches_brute_force((positions, occ, range) in fleet_and_room()) {
            let expected = brute_force(&positions, &occ, range);
            prop_assert_eq!(&Sensing::new(range).perceive(&positions, &occ), &expected);
            prop_assert_eq!(&Sensing::new(range).perceive(&positions, &ObstacleColumns::new(&occ)), &expected);
            let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
            let parallel = pool.install(|| Sensing::new(range).perceive_parallel(&positions, &ObstacleColumns::new(&occ)));
            prop_assert_eq!(&parallel, &expected);
        }
    }
}
