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
