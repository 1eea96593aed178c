//! Contacts between UAVs, obstacles and the room. A UAV is a sphere of radius r about its centre
//! of mass; an obstacle is its cell's full box; the room is [0, extent] on each axis. Contact means
//! strictly overlapping: spheres whose centres are exactly 2r apart, or a sphere exactly r from a
//! box or wall, only touch and are not reported. A UAV that has left the room altogether is
//! reported against the wall it crossed, with a penetration above r.
//!
//! UAV pairs go through the [`NeighbourGrid`] with buckets of 2r, so the cost grows with the
//! number of close pairs rather than N².

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use swarm_common::grid::{Cell, Occupancy};

use crate::physics::neighbour_grid::{self, NeighbourGrid, FEW};

/// One of the room's six bounding planes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Wall {
    /// x = 0.
    XMin,
    /// x = extent.x.
    XMax,
    /// y = 0.
    YMin,
    /// y = extent.y.
    YMax,
    /// z = 0.
    Floor,
    /// z = extent.z.
    Ceiling,
}

impl Wall {
    /// The walls of axis 0, 1, 2 (x, y, z): (the one at 0, the one at the extent).
    const BY_AXIS: [(Wall, Wall); 3] =
        [(Wall::XMin, Wall::XMax), (Wall::YMin, Wall::YMax), (Wall::Floor, Wall::Ceiling)];
}

/// One contact found by [`detect`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Collision {
    /// UAVs `a < b` whose centres are `distance` [m] apart, less than 2r.
    Uavs { a: usize, b: usize, distance: f64 },
    /// UAV `uav` is `distance` [m] (less than r; 0 when its centre is inside) from obstacle
    /// `cell`'s box.
    Obstacle { uav: usize, cell: Cell, distance: f64 },
    /// UAV `uav`'s sphere reaches `penetration` [m] (> 0) beyond `wall`.
    Boundary { uav: usize, wall: Wall, penetration: f64 },
}

/// Every contact among UAV spheres of radius `radius` [m] (> 0) at `positions` [m], the obstacle
/// cells of `obstacles` and its room's walls. Sorted: UAV pairs by (a, b), then obstacle
/// contacts by (uav, cell), then boundary contacts by (uav, wall). Non-finite positions are
/// skipped (the fleet reports them as faults).
pub fn detect(positions: &[Vector3<f64>], radius: f64, obstacles: &Occupancy) -> Vec<Collision> {
    let reach = 2.0 * radius;
    let mut pairs = Vec::new();
    let push = |a, b, distance| {
        if distance < reach {
            pairs.push((a, b, distance));
        }
    };
    neighbour_grid::for_each_pair_within(positions, reach, push);
    with_static_contacts(pairs, positions, radius, obstacles)
}

/// The UAV pairs closer than 2r (`pairs`, any order) as collisions, sorted, then every UAV's
/// obstacle and wall contacts, as [`detect`] orders them.
fn with_static_contacts(
    mut pairs: Vec<(usize, usize, f64)>,
    positions: &[Vector3<f64>],
    radius: f64,
    obstacles: &Occupancy,
) -> Vec<Collision> {
    pairs.sort_unstable_by_key(|&(a, b, _)| (a, b));
    let mut found: Vec<Collision> =
        pairs.into_iter().map(|(a, b, distance)| Collision::Uavs { a, b, distance }).collect();
    // A sphere well inside a free cell touches no obstacle and no wall: most UAVs, most of the
    // time. The rest are checked box by box and wall by wall; wall contacts come after all
    // obstacle contacts.
    let extent = obstacles.room().extent();
    let mut walls = Vec::new();
    for (uav, p) in positions.iter().enumerate() {
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) || inside_free_cell(p, radius, obstacles) {
            continue;
        }
        obstacle_contacts(uav, p, radius, obstacles, &mut found);
        for (axis, (low, high)) in Wall::BY_AXIS.into_iter().enumerate() {
            for (wall, penetration) in [(low, radius - p[axis]), (high, p[axis] + radius - extent[axis])] {
                if penetration > 0.0 {
                    walls.push(Collision::Boundary { uav, wall, penetration });
                }
            }
        }
    }
    found.append(&mut walls);
    found
}

/// True when the sphere about the finite point `p` lies inside the cell containing `p`, at least
/// `radius` and a hair (1e-9 of a cell, above the rounding of the box corners' arithmetic) from
/// each of its faces, and that cell is free: it then overlaps no obstacle box (every other box
/// is beyond one of those faces) and no wall (the cell is in the room).
fn inside_free_cell(p: &Vector3<f64>, radius: f64, obstacles: &Occupancy) -> bool {
    let cell = obstacles.room().cell;
    let clearance = radius + 1e-9 * cell;
    let mut index = [0i32; 3];
    for axis in 0..3 {
        // Any cell guess will do: a wrong one fails the clearance test below.
        let i = (p[axis] / cell).floor();
        let (lo, hi) = (i * cell, (i + 1.0) * cell);
        if !(p[axis] - lo >= clearance && hi - p[axis] >= clearance) {
            return false;
        }
        index[axis] = i as i32;
    }
    obstacles.is_free(Cell(index))
}

/// Pushes UAV `uav`'s contacts with obstacle boxes, looking only at the cells the sphere's
/// bounding box overlaps, in ascending cell order.
fn obstacle_contacts(uav: usize, p: &Vector3<f64>, radius: f64, obstacles: &Occupancy, found: &mut Vec<Collision>) {
    let room = obstacles.room();
    let cell = room.cell;
    let span = |axis: usize| {
        // Widened by 1e-9 of a cell so that rounding cannot drop a box the sphere just reaches.
        let first = ((p[axis] - radius) / cell - 1e-9).floor().max(0.0);
        let last = ((p[axis] + radius) / cell + 1e-9).floor().min(room.size[axis] as f64 - 1.0);
        (first as i32)..=(last as i32)
    };
    for i in span(0) {
        for j in span(1) {
            for k in span(2) {
                let c = Cell::new(i, j, k);
                if !obstacles.is_blocked(c) {
                    continue;
                }
                let low = Vector3::new(i as f64, j as f64, k as f64) * cell;
                let closest = p.zip_zip_map(&low, &low.add_scalar(cell), |x, lo, hi| x.clamp(lo, hi));
                let distance = (p - closest).norm();
                if distance < radius {
                    found.push(Collision::Obstacle { uav, cell: c, distance });
                }
            }
        }
    }
}

/// The smallest distance [m] between the centres of any two UAVs, or `None` with fewer than two
/// finite positions. Searches the [`NeighbourGrid`] with buckets of a guessed spacing, doubling
/// them until a pair lies within one bucket: the closest pair found then is the closest of all,
/// since any closer pair would be within a bucket too.
pub fn min_separation(positions: &[Vector3<f64>]) -> Option<f64> {
    if positions.len() <= FEW {
        let mut closest = None;
        neighbour_grid::for_each_pair(positions, |_, _, d| closest = Some(closest.map_or(d, |c: f64| c.min(d))));
        return closest;
    }
    let finite: Vec<&Vector3<f64>> = positions.iter().filter(|p| p.iter().all(|c| c.is_finite())).collect();
    if finite.len() < 2 {
        return None;
    }
    let (lo, hi) = finite.iter().fold((*finite[0], *finite[0]), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    let spread = (hi - lo).max();
    if spread == 0.0 {
        return Some(0.0);
    }
    // About one point per bucket when the points fill their bounding box, an axis along which
    // they barely spread counting as one bucket thick.
    let n = finite.len() as f64;
    let volume: f64 = (hi - lo).iter().map(|e| e.max(spread / n.cbrt())).product();
    let mut bucket = (volume / n).cbrt();
    loop {
        let mut closest = f64::INFINITY;
        NeighbourGrid::new(positions, bucket).for_each_pair_within(bucket, |_, _, d| closest = closest.min(d));
        if closest.is_finite() {
            return Some(closest);
        }
        bucket *= 2.0;
    }
}

/// What [`detect`] and [`min_separation`] say after each physics sub-step of one control tick,
/// from every sub-step's positions at once: `steps[s]` are the positions after sub-step s, and
/// `start` those the tick started from. The answers are those of calling the two at each
/// sub-step, bit for bit, found with one neighbour search instead of two per sub-step.
///
/// Why the pairs searched are enough: let D be the farthest any UAV gets from its start within
/// the tick. A pair's distance then changes by at most 2D, so the closest pair at any sub-step
/// is at most d₀ + 2D apart (d₀: the closest at the start), and a pair at most T = max(2r,
/// d₀ + 2D) apart at some sub-step was at most T + 2D apart at the start. Only the pairs that
/// close at the start are measured at each sub-step; the distance of each is computed as the
/// per-sub-step search computes it. With a non-finite position anywhere, or few UAVs, it falls
/// back to the two calls per sub-step.
pub fn sweep_tick(
    start: &[Vector3<f64>],
    steps: &[Vec<Vector3<f64>>],
    radius: f64,
    obstacles: &Occupancy,
) -> Vec<(Vec<Collision>, Option<f64>)> {
    let finite = |p: &Vector3<f64>| p.x.is_finite() && p.y.is_finite() && p.z.is_finite();
    let all_finite = start.iter().all(finite) && steps.iter().all(|ps| ps.iter().all(finite));
    let per_step = || steps.iter().map(|ps| (detect(ps, radius, obstacles), min_separation(ps))).collect();
    if start.len() <= FEW || !all_finite {
        return per_step();
    }
    let reach = 2.0 * radius;
    let drift = steps.iter().flat_map(|ps| ps.iter().zip(start).map(|(p, p0)| (p - p0).norm())).fold(0.0, f64::max);
    let Some(closest) = min_separation(start) else { return per_step() };
    let within = reach.max(closest + 2.0 * drift) + 2.0 * drift;
    // Widened by a hair, so that rounding in the bound cannot drop a pair.
    let within = within * (1.0 + 1e-9) + 1e-9;
    if !within.is_finite() {
        return per_step();
    }
    let mut candidates: Vec<(u32, u32)> = Vec::new();
    NeighbourGrid::new(start, within).for_each_pair_within(within, |a, b, _| candidates.push((a as u32, b as u32)));
    steps
        .iter()
        .map(|ps| {
            let mut nearest = f64::INFINITY;
            let mut pairs = Vec::new();
            for &(a, b) in &candidates {
                let (a, b) = (a as usize, b as usize);
                let d = (ps[a] - ps[b]).norm();
                nearest = nearest.min(d);
                if d < reach {
                    pairs.push((a, b, d));
                }
            }
            (with_static_contacts(pairs, ps, radius, obstacles), Some(nearest))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use swarm_common::grid::Room;

    const ROOM: Room = Room { size: [5, 5, 5], cell: 2.0 };

    fn room_with(cells: &[Cell]) -> Occupancy {
        let mut occ = Occupancy::empty(ROOM);
        for c in cells {
            occ.block(*c);
        }
        occ
    }

    #[test]
    fn spheres_collide_below_twice_the_radius_and_only_touch_at_it() {
        let occ = room_with(&[]);
        let r = 0.25;
        let at = |dx: f64| [Vector3::new(3.0, 3.0, 3.0), Vector3::new(3.0 + dx, 3.0, 3.0)];
        assert_eq!(detect(&at(0.5), r, &occ), vec![]);
        match detect(&at(0.5 - 1e-12), r, &occ)[..] {
            [Collision::Uavs { a: 0, b: 1, distance }] => assert!((distance - 0.5).abs() < 2e-12),
            ref other => panic!("{other:?}"),
        }
        assert_eq!(detect(&at(0.0), r, &occ), vec![Collision::Uavs { a: 0, b: 1, distance: 0.0 }]);
    }

    #[test]
    fn obstacle_corner_contact_at_exactly_the_radius_is_not_a_collision() {
        // Cell (1, 1, 1) spans [2, 4]³; its corner (2, 2, 2) is 0.625 m from this centre
        // (a 0.375-0.5 right triangle, exact in binary).
        let occ = room_with(&[Cell::new(1, 1, 1)]);
        let p = [Vector3::new(1.625, 1.5, 2.0)];
        assert_eq!(detect(&p, 0.625, &occ), vec![]);
        assert_eq!(
            detect(&p, 0.625 + 1e-12, &occ),
            vec![Collision::Obstacle { uav: 0, cell: Cell::new(1, 1, 1), distance: 0.625 }]
        );
    }

    #[test]
    fn obstacle_edge_and_face_contacts_measure_to_the_box() {
        let occ = room_with(&[Cell::new(1, 1, 1)]);
        // Off the edge x = y = 2, level with the box's middle.
        let edge = [Vector3::new(1.75, 1.75, 3.0)];
        let d = (2.0f64 * 0.25 * 0.25).sqrt();
        assert_eq!(
            detect(&edge, 0.36, &occ),
            vec![Collision::Obstacle { uav: 0, cell: Cell::new(1, 1, 1), distance: d }]
        );
        assert_eq!(detect(&edge, 0.35, &occ), vec![]);
        // Facing the x = 4 face, 0.2 m away; and inside the box.
        let face = [Vector3::new(4.2, 3.0, 3.0), Vector3::new(3.0, 3.0, 3.0)];
        assert_eq!(
            detect(&face, 0.3, &occ),
            vec![
                Collision::Obstacle { uav: 0, cell: Cell::new(1, 1, 1), distance: 0.20000000000000018 },
                Collision::Obstacle { uav: 1, cell: Cell::new(1, 1, 1), distance: 0.0 },
            ]
        );
    }

    #[test]
    fn a_sphere_in_a_corner_of_three_obstacles_touches_all_in_cell_order() {
        let occ = room_with(&[Cell::new(1, 1, 1), Cell::new(2, 1, 1), Cell::new(1, 2, 1)]);
        let p = [Vector3::new(4.0, 4.1, 3.0)];
        let cells: Vec<Cell> = detect(&p, 0.2, &occ)
            .into_iter()
            .map(|c| match c {
                Collision::Obstacle { cell, .. } => cell,
                other => panic!("{other:?}"),
            })
            .collect();
        assert_eq!(cells, vec![Cell::new(1, 1, 1), Cell::new(1, 2, 1), Cell::new(2, 1, 1)]);
    }

    #[test]
    fn walls_floor_and_ceiling_including_a_uav_that_left_the_room() {
        let occ = room_with(&[]);
        let r = 0.25;
        let positions = [
            Vector3::new(0.25, 5.0, 5.0),  // touches x = 0: not a collision
            Vector3::new(0.2, 5.0, 9.9),   // x = 0 and the ceiling at z = 10
            Vector3::new(5.0, 10.5, 0.25), // outside y = 10, touching the floor
        ];
        let found = detect(&positions, r, &occ);
        let expected = [(1, Wall::XMin, 0.05), (1, Wall::Ceiling, 0.15), (2, Wall::YMax, 0.75)];
        assert_eq!(found.len(), expected.len(), "{found:?}");
        for (got, (uav, wall, penetration)) in found.iter().zip(expected) {
            match *got {
                Collision::Boundary { uav: u, wall: w, penetration: p } => {
                    assert_eq!((u, w), (uav, wall));
                    assert!((p - penetration).abs() < 1e-12, "{p}");
                }
                other => panic!("{other:?}"),
            }
        }
    }

    #[test]
    fn results_are_sorted_by_kind_then_ids() {
        let occ = room_with(&[Cell::new(0, 0, 0)]);
        let positions = [
            Vector3::new(6.0, 6.0, 6.0),
            Vector3::new(1.0, 1.0, 2.1),
            Vector3::new(6.1, 6.0, 6.0),
            Vector3::new(6.0, 6.1, 6.0),
        ];
        let kinds: Vec<String> = detect(&positions, 0.2, &occ)
            .iter()
            .map(|c| match c {
                Collision::Uavs { a, b, .. } => format!("u{a}{b}"),
                Collision::Obstacle { uav, .. } => format!("o{uav}"),
                Collision::Boundary { uav, .. } => format!("b{uav}"),
            })
            .collect();
        assert_eq!(kinds, ["u02", "u03", "u23", "o1"]);
    }

    #[test]
    fn min_separation_handles_the_degenerate_cases() {
        assert_eq!(min_separation(&[]), None);
        assert_eq!(min_separation(&[Vector3::new(1.0, 2.0, 3.0), Vector3::new(f64::NAN, 0.0, 0.0)]), None);
        assert_eq!(min_separation(&[Vector3::new(1.0, 2.0, 3.0); 3]), Some(0.0));
        // Two far apart and two in a line: the spacing guess is far too small at first.
        let line = [Vector3::new(0.0, 0.0, 0.0), Vector3::new(1000.0, 0.0, 0.0), Vector3::new(400.0, 0.0, 0.0)];
        assert_eq!(min_separation(&line), Some(400.0));
    }

    fn brute_min(p: &[Vector3<f64>]) -> Option<f64> {
        let mut best: Option<f64> = None;
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let d = (p[i] - p[j]).norm();
                best = Some(best.map_or(d, |b| b.min(d)));
            }
        }
        best
    }

    fn brute_pairs(p: &[Vector3<f64>], r: f64) -> Vec<Collision> {
        let mut out = Vec::new();
        for a in 0..p.len() {
            for b in a + 1..p.len() {
                let distance = (p[a] - p[b]).norm();
                if distance < 2.0 * r {
                    out.push(Collision::Uavs { a, b, distance });
                }
            }
        }
        out
    }

    /// Every obstacle and wall contact, checking every blocked cell and every wall.
    fn brute_static(p: &[Vector3<f64>], r: f64, occ: &Occupancy) -> Vec<Collision> {
        let room = occ.room();
        let mut out = Vec::new();
        for (uav, q) in p.iter().enumerate() {
            for c in occ.blocked_cells() {
                let low = Vector3::new(c.0[0] as f64, c.0[1] as f64, c.0[2] as f64) * room.cell;
                let closest = q.zip_zip_map(&low, &low.add_scalar(room.cell), |x, lo, hi| x.clamp(lo, hi));
                let distance = (q - closest).norm();
                if distance < r {
                    out.push(Collision::Obstacle { uav, cell: c, distance });
                }
            }
        }
        out.sort_by_key(|c| match c {
            Collision::Obstacle { uav, cell, .. } => (*uav, *cell),
            _ => unreachable!(),
        });
        let extent = room.extent();
        for (uav, q) in p.iter().enumerate() {
            for (axis, (low, high)) in Wall::BY_AXIS.into_iter().enumerate() {
                for (wall, penetration) in [(low, r - q[axis]), (high, q[axis] + r - extent[axis])] {
                    if penetration > 0.0 {
                        out.push(Collision::Boundary { uav, wall, penetration });
                    }
                }
            }
        }
        out
    }

    proptest! {
        /// A tick's sweep says what a search at every sub-step says: the same contacts in the
        /// same order and the same closest approach, bit for bit, for swarms that drift apart,
        /// together and through each other.
        #[test]
        fn a_ticks_sweep_equals_a_search_at_every_sub_step(
            starts in prop::collection::vec((0.0..12.0f64, 0.0..12.0f64, 0.0..6.0f64), 17..60),
            velocities in prop::collection::vec((-8.0..8.0f64, -8.0..8.0f64, -8.0..8.0f64), 60),
            steps in 1usize..12,
            r in 0.1..0.6f64,
        ) {
            let room = Room { size: [12, 12, 6], cell: 1.0 };
            let mut occ = Occupancy::empty(room);
            for c in [Cell::new(3, 3, 1), Cell::new(8, 2, 4), Cell::new(5, 9, 0)] {
                occ.block(c);
            }
            let start: Vec<Vector3<f64>> = starts.iter().map(|&(x, y, z)| Vector3::new(x, y, z)).collect();
            let trail: Vec<Vec<Vector3<f64>>> = (1..=steps)
                .map(|s| {
                    start.iter().zip(&velocities).map(|(p, &(u, v, w))| p + Vector3::new(u, v, w) * (0.01 * s as f64)).collect()
                })
                .collect();
            let expected: Vec<(Vec<Collision>, Option<f64>)> =
                trail.iter().map(|ps| (detect(ps, r, &occ), min_separation(ps))).collect();
            let swept = sweep_tick(&start, &trail, r, &occ);
            prop_assert_eq!(swept.len(), expected.len());
            for (s, (got, want)) in swept.iter().zip(&expected).enumerate() {
                prop_assert_eq!(&got.0, &want.0, "contacts after sub-step {}", s);
                prop_assert_eq!(got.1.map(f64::to_bits), want.1.map(f64::to_bits), "closest after sub-step {}", s);
            }
        }

        /// Points near cell faces and corners too, where the test of a sphere well inside its
        /// free cell must not skip a contact.
        #[test]
        fn obstacle_and_wall_contacts_match_brute_force(
            cell in prop::sample::select(vec![0.3, 0.5, 1.0, 2.0, 0.7]),
            blocked in prop::collection::vec((0..5i32, 0..5i32, 0..3i32), 0..20),
            points in prop::collection::vec(((0..5i32, 0..5i32, 0..3i32), (0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64), 0..4u8), 1..6),
            r in 0.05..0.6f64,
        ) {
            let room = Room { size: [5, 5, 3], cell };
            let mut occ = Occupancy::empty(room);
            for (i, j, k) in blocked {
                occ.block(Cell::new(i, j, k));
            }
            // A point in a cell, or exactly r (give or take a rounding) from one of its faces.
            let p: Vec<Vector3<f64>> = points
                .into_iter()
                .map(|((i, j, k), (u, v, w), snap)| {
                    let mut q = Vector3::new((i as f64 + u) * cell, (j as f64 + v) * cell, (k as f64 + w) * cell);
                    if snap > 0 {
                        let axis = (snap - 1) as usize;
                        let lo = [i, j, k][axis] as f64 * cell;
                        q[axis] = if u < 0.5 { lo + r } else { lo + cell - r };
                    }
                    q
                })
                .collect();
            let statics: Vec<Collision> =
                detect(&p, r, &occ).into_iter().filter(|c| !matches!(c, Collision::Uavs { .. })).collect();
            prop_assert_eq!(statics, brute_static(&p, r, &occ));
        }

        #[test]
        fn pairs_and_min_separation_match_brute_force(
            points in prop::collection::vec((0.0..10.0f64, 0.0..10.0f64, 0.0..3.0f64), 0..80),
            r in 0.05..1.5f64,
        ) {
            let p: Vec<Vector3<f64>> = points.into_iter().map(|(x, y, z)| Vector3::new(x, y, z)).collect();
            let uav_pairs: Vec<Collision> = detect(&p, r, &Occupancy::empty(Room { size: [1, 1, 1], cell: 100.0 }))
                .into_iter()
                .filter(|c| matches!(c, Collision::Uavs { .. }))
                .collect();
            prop_assert_eq!(uav_pairs, brute_pairs(&p, r));
            prop_assert_eq!(min_separation(&p), brute_min(&p));
        }
    }
}
