//! A uniform grid hash over points in space: which pairs lie within a distance, in time that
//! grows with the pairs near each other rather than with all pairs. Collision detection
//! ([`super::collision`]) and sensing (`crate::sim::sensing`) both search it.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hash, Hasher};

use nalgebra::Vector3;

/// A uniform grid hash over a set of points: bucket (i, j, k) holds the points p with
/// ⌊p / bucket⌋ = (i, j, k). Points closer than the bucket size are then in the same or adjacent
/// buckets, so neighbour searches look at 27 buckets instead of every point, and only occupied
/// buckets are stored, so the points may be spread over any volume.
///
/// Non-finite points are left out: they are near nothing.
#[derive(Debug, Clone)]
pub struct NeighbourGrid<'a> {
    positions: &'a [Vector3<f64>],
    bucket: f64,
    /// Indices of the finite points, grouped by bucket, buckets in key order.
    order: Vec<u32>,
    /// Each occupied bucket's key and its run `start..end` in `order`, in key order.
    runs: Vec<(BucketKey, u32, u32)>,
    /// Bucket key → index into `runs`.
    lookup: HashMap<BucketKey, u32, BuildHasherDefault<BucketHasher>>,
}

/// The 13 neighbour offsets lexicographically after (0, 0, 0): with the bucket itself they visit
/// every pair of adjacent buckets exactly once.
pub(crate) const FORWARD: [[i32; 3]; 13] = {
    let mut out = [[0; 3]; 13];
    let mut n = 0;
    let mut code = 14;
    while code < 27 {
        out[n] = [code / 9 - 1, (code / 3) % 3 - 1, code % 3 - 1];
        n += 1;
        code += 1;
    }
    out
};

/// Bucket coordinates are clamped to ±2³⁰ so that a point thrown far away still gets a bucket and
/// adding an offset of ±1 never overflows.
const KEY_LIMIT: f64 = (1u32 << 30) as f64;

impl<'a> NeighbourGrid<'a> {
    /// Indexes `positions` [m] with buckets of edge `bucket` [m] (finite, > 0).
    pub fn new(positions: &'a [Vector3<f64>], bucket: f64) -> Self {
        assert!(bucket.is_finite() && bucket > 0.0, "bucket size must be finite and positive, got {bucket}");
        let mut keyed: Vec<(BucketKey, u32)> = positions
            .iter()
            .enumerate()
            .filter(|(_, p)| p.iter().all(|c| c.is_finite()))
            .map(|(i, p)| {
                (BucketKey(p.map(|c| (c / bucket).floor().clamp(-KEY_LIMIT, KEY_LIMIT) as i32).into()), i as u32)
            })
            .collect();
        keyed.sort_unstable();
        let mut runs: Vec<(BucketKey, u32, u32)> = Vec::new();
        for (n, (key, _)) in keyed.iter().enumerate() {
            match runs.last_mut() {
                Some((last, _, end)) if last == key => *end = n as u32 + 1,
                _ => runs.push((*key, n as u32, n as u32 + 1)),
            }
        }
        let lookup = runs.iter().enumerate().map(|(n, (key, _, _))| (*key, n as u32)).collect();
        Self { positions, bucket, order: keyed.into_iter().map(|(_, i)| i).collect(), runs, lookup }
    }

    /// The bucket edge [m]: the largest radius a search may use.
    pub fn bucket(&self) -> f64 {
        self.bucket
    }

    /// Calls `visit(a, b, distance)` once for every pair of points a < b whose distance [m] is at
    /// most `radius`, which must not exceed the bucket size. The order of the calls is
    /// deterministic (bucket key order) but not sorted by id.
    pub fn for_each_pair_within(&self, radius: f64, mut visit: impl FnMut(usize, usize, f64)) {
        assert!(radius <= self.bucket, "search radius {radius} exceeds the bucket size {}", self.bucket);
        let mut check = |i: u32, j: u32| {
            let d = (self.positions[i as usize] - self.positions[j as usize]).norm();
            if d <= radius {
                visit(i.min(j) as usize, i.max(j) as usize, d);
            }
        };
        for &(key, start, end) in &self.runs {
            let members = &self.order[start as usize..end as usize];
            for (n, &i) in members.iter().enumerate() {
                for &j in &members[n + 1..] {
                    check(i, j);
                }
            }
            for offset in FORWARD {
                let Some(&run) = self.lookup.get(&key.offset(offset)) else { continue };
                let (_, s, e) = self.runs[run as usize];
                for &i in members {
                    for &j in &self.order[s as usize..e as usize] {
                        check(i, j);
                    }
                }
            }
        }
    }
}

/// Up to this many points, looking at every pair is faster than building a grid (collisions
/// are checked after every physics sub-step, sensing every tick). Both give the same distances,
/// bit for bit.
pub const FEW: usize = 16;

/// Calls `visit(a, b, distance)` for every pair a < b of finite points, computing the distance
/// as [`NeighbourGrid::for_each_pair_within`] does.
pub fn for_each_pair(positions: &[Vector3<f64>], mut visit: impl FnMut(usize, usize, f64)) {
    let finite = |p: &Vector3<f64>| p.x.is_finite() && p.y.is_finite() && p.z.is_finite();
    for (a, pa) in positions.iter().enumerate().filter(|(_, p)| finite(p)) {
        for (b, pb) in positions.iter().enumerate().skip(a + 1).filter(|(_, p)| finite(p)) {
            visit(a, b, (pa - pb).norm());
        }
    }
}

/// Calls `visit(a, b, distance)` for every pair a < b of finite points at most `radius` (> 0)
/// apart: every pair for [`FEW`] points or fewer, else through a grid with buckets of `radius`.
/// The calls come in a deterministic order, not sorted.
pub fn for_each_pair_within(positions: &[Vector3<f64>], radius: f64, mut visit: impl FnMut(usize, usize, f64)) {
    if positions.len() <= FEW {
        for_each_pair(positions, |a, b, d| {
            if d <= radius {
                visit(a, b, d);
            }
        });
    } else {
        NeighbourGrid::new(positions, radius).for_each_pair_within(radius, visit);
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct BucketKey([i32; 3]);

impl BucketKey {
    fn offset(self, d: [i32; 3]) -> Self {
        BucketKey([self.0[0] + d[0], self.0[1] + d[1], self.0[2] + d[2]])
    }
}

impl Hash for BucketKey {
    fn hash<H: Hasher>(&self, state: &mut H) {
        let [i, j, k] = self.0.map(|c| c as u32 as u64);
        state.write_u64(i ^ j.rotate_left(21) ^ k.rotate_left(42));
    }
}

/// SplitMix64's finaliser over the one word a [`BucketKey`] writes: neighbouring buckets land far
/// apart in both the low and high bits the hash table uses. (The standard SipHash would cost
/// more than the distance checks it guards.)
#[derive(Default)]
struct BucketHasher(u64);

impl Hasher for BucketHasher {
    /// Only [`BucketKey`] is hashed, through `write_u64`; this makes any other key work too.
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = self.0.rotate_left(8) ^ b as u64;
        }
    }

    fn write_u64(&mut self, v: u64) {
        self.0 ^= v;
    }

    fn finish(&self) -> u64 {
        let mut z = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_4d1c_e4e5_b9b5);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn sorted_pairs(mut pairs: Vec<(usize, usize, f64)>) -> Vec<(usize, usize, u64)> {
        pairs.sort_by(|x, y| (x.0, x.1).cmp(&(y.0, y.1)));
        pairs.into_iter().map(|(a, b, d)| (a, b, d.to_bits())).collect()
    }

    proptest! {
        /// A few points looked at pair by pair give the grid's pairs and distances, bit for bit,
        /// at the inclusive limit too (points on a 0.25 m lattice put many pairs exactly at it).
        #[test]
        fn a_few_points_give_the_grids_pairs(
            points in prop::collection::vec((0..12u8, 0..12u8, 0..4u8), 0..=FEW),
            radius in prop::sample::select(vec![0.25, 0.5, 0.75, 1.0, 0.3]),
            lost in prop::option::of(0..FEW),
        ) {
            let mut p: Vec<Vector3<f64>> =
                points.iter().map(|&(x, y, z)| Vector3::new(x as f64, y as f64, z as f64) * 0.25).collect();
            if let Some(i) = lost.filter(|&i| i < p.len()) {
                p[i].y = f64::NAN;
            }
            let mut few = Vec::new();
            for_each_pair_within(&p, radius, |a, b, d| few.push((a, b, d)));
            let mut grid = Vec::new();
            NeighbourGrid::new(&p, radius).for_each_pair_within(radius, |a, b, d| grid.push((a, b, d)));
            prop_assert_eq!(sorted_pairs(few), sorted_pairs(grid));
        }
    }
}
