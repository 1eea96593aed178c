//! Throughput of the world's physics core: the integrator (target ≥ 5 M UAV-steps/s per core),
//! a fleet tick for 5 and 1000 UAVs, and sensing, collision detection and the containment check
//! for 1000 UAVs in a big room (target ≤ 1 ms per tick for sensing).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use nalgebra::Vector3;
use swarm_common::geometry::so3_exp;
use swarm_common::grid::{Cell, Occupancy, Room};
use swarm_common::params::{SensingParams, SimParams, VehicleParams};
use swarm_common::state::{RigidBodyState, Wrench};
use swarm_common::GRAVITY;
use swarm_world::physics::collision::{detect, min_separation};
use swarm_world::physics::dynamics::BodyParams;
use swarm_world::physics::fleet::Fleet;
use swarm_world::physics::integrator::step;
use swarm_world::sim::containment::excursion;
use swarm_world::sim::sensing::{ObstacleColumns, Sensing};

/// SplitMix64: a reproducible stream of uniform numbers in [0, 1) without a rand dependency.
struct Uniform(u64);

impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_4d1c_e4e5_b9b5);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn tumbling(rng: &mut Uniform, position: Vector3<f64>) -> RigidBodyState {
    let mut spread = || Vector3::new(rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5);
    RigidBodyState { x: position, v: spread(), r: so3_exp(&(spread() * 4.0)), omega: spread() * 6.0 }
}

/// A 100 × 100 × 20 m room with 10 % of its cells blocked and `n` UAVs scattered through it.
fn big_room(n: usize) -> (Occupancy, Vec<Vector3<f64>>) {
    let room = Room { size: [100, 100, 20], cell: 1.0 };
    let mut rng = Uniform(7);
    let mut occ = Occupancy::empty(room);
    for c in room.cells() {
        if rng.next() < 0.1 {
            occ.block(c);
        }
    }
    let e = room.extent();
    let positions = (0..n).map(|_| Vector3::new(rng.next() * e.x, rng.next() * e.y, rng.next() * e.z)).collect();
    (occ, positions)
}

fn integrator(c: &mut Criterion) {
    let vehicle = VehicleParams::default();
    let body = BodyParams::new(&vehicle);
    let start = tumbling(&mut Uniform(1), Vector3::new(5.0, 5.0, 5.0));
    let wrench = Wrench { thrust: vehicle.mass * GRAVITY, moment: Vector3::new(0.01, -0.02, 0.005) };
    let steps = 1000;
    let mut group = c.benchmark_group("integrator");
    group.throughput(Throughput::Elements(steps));
    group.bench_function("rkmk4_step_x1000", |b| {
        b.iter(|| {
            let mut s = black_box(start);
            for _ in 0..steps {
                s = step(&s, black_box(&wrench), &body, 1e-3);
            }
            s
        })
    });
    group.finish();
}

fn fleet(c: &mut Criterion) {
    let vehicle = VehicleParams::default();
    let sim = SimParams::default();
    let steps = sim.steps_per_tick();
    let mut group = c.benchmark_group("fleet_advance");
    for n in [5usize, 1000] {
        let mut rng = Uniform(3);
        let starts: Vec<_> = (0..n).map(|i| tumbling(&mut rng, Vector3::new(i as f64, 0.0, 5.0))).collect();
        let commands = vec![Wrench { thrust: vehicle.mass * GRAVITY, moment: Vector3::zeros() }; n];
        let mut fleet = Fleet::new(starts, &vehicle);
        group.throughput(Throughput::Elements(n as u64 * steps as u64));
        group.bench_with_input(BenchmarkId::new("uavs", n), &n, |b, _| {
            b.iter(|| fleet.advance(black_box(&commands), steps, sim.dt))
        });
    }
    group.finish();
}

fn sensing(c: &mut Criterion) {
    let (occ, positions) = big_room(1000);
    let columns = ObstacleColumns::new(&occ);
    let sensing = Sensing::new(SensingParams::default().range);
    let seen = sensing.perceive(&positions, &columns);
    let obstacles: usize = seen.iter().map(|p| p.obstacles.len()).sum();
    let neighbours: usize = seen.iter().map(|p| p.neighbours.len()).sum();
    eprintln!("sensing 1000 UAVs: {obstacles} obstacle cells and {neighbours} neighbours seen in all");
    let mut group = c.benchmark_group("sensing_1000_uavs_100x100x20");
    group.bench_function("obstacle_columns", |b| b.iter(|| sensing.perceive(black_box(&positions), &columns)));
    group.bench_function("occupancy", |b| b.iter(|| sensing.perceive(black_box(&positions), &occ)));
    group.bench_function("build_obstacle_columns", |b| b.iter(|| ObstacleColumns::new(black_box(&occ))));
    group.finish();
}

fn collision(c: &mut Criterion) {
    let (occ, positions) = big_room(1000);
    let radius = VehicleParams::default().collision_radius();
    eprintln!("collision 1000 UAVs: {} contacts", detect(&positions, radius, &occ).len());
    c.bench_function("collision/detect_1000_uavs_100x100x20", |b| {
        b.iter(|| detect(black_box(&positions), radius, &occ))
    });
    c.bench_function("collision/min_separation_1000_uavs", |b| b.iter(|| min_separation(black_box(&positions))));
}

/// One physics step's containment check for 1000 UAVs, each holding the cell it is in and the
/// next one along x (as a UAV flying between two cells does): scattered anywhere in those
/// cells (many poke out), and flying inside them, on the line between their centres.
fn containment(c: &mut Criterion) {
    let (occ, scattered) = big_room(1000);
    let room = *occ.room();
    let radius = VehicleParams::default().collision_radius();
    let held: Vec<[Cell; 2]> = scattered
        .iter()
        .map(|p| room.cell_containing(p).map(|c| [c, c.step(0, 1)]).expect("inside the room"))
        .collect();
    let mut rng = Uniform(11);
    let flying: Vec<Vector3<f64>> = held.iter().map(|[a, _]| room.centre(*a) + Vector3::x() * rng.next()).collect();
    let check = |positions: &[Vector3<f64>]| -> f64 {
        positions.iter().zip(&held).map(|(p, h)| excursion(p, radius, h, &room)).sum()
    };
    eprintln!("containment 1000 UAVs: {:.1} m scattered, {:.1} m flying", check(&scattered), check(&flying));
    let mut group = c.benchmark_group("containment_1000_uavs");
    group.bench_function("scattered", |b| b.iter(|| check(black_box(&scattered))));
    group.bench_function("flying", |b| b.iter(|| check(black_box(&flying))));
    group.finish();
}

criterion_group!(benches, integrator, fleet, sensing, collision, containment);
criterion_main!(benches);
