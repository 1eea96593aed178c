//! One `Controller::update` call at a generic point of Lee 2010's helix (tilted, rotating,
//! analytic feed-forward on): the work an agent does per control tick.

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use swarm_agent::controller::{Controller, Setpoint};
use swarm_common::geometry::so3_exp;
use swarm_common::params::{ControllerGains, VehicleParams};
use swarm_common::state::RigidBodyState;

fn update(c: &mut Criterion) {
    let vehicle = VehicleParams::default();
    let controller = Controller::new(&vehicle, &ControllerGains::lee2010(vehicle.mass));
    let state = RigidBodyState {
        x: Vector3::new(0.31, -0.22, -0.48),
        v: Vector3::new(0.38, -1.1, 0.7),
        r: so3_exp(&Vector3::new(0.2, -0.35, 0.9)),
        omega: Vector3::new(0.4, -0.8, -3.0),
    };
    let (s, co) = (0.7 * PI).sin_cos();
    let w = PI;
    let sp = Setpoint {
        x: Vector3::new(0.28, -0.4 * s, -0.6 * co),
        v: Vector3::new(0.4, -0.4 * w * co, 0.6 * w * s),
        a: Vector3::new(0.0, 0.4 * w * w * s, 0.6 * w * w * co),
        jerk: Vector3::new(0.0, 0.4 * w.powi(3) * co, -0.6 * w.powi(3) * s),
        snap: Vector3::new(0.0, -0.4 * w.powi(4) * s, -0.6 * w.powi(4) * co),
        b1d: Vector3::new(co, -s, 0.0),
        b1d_dot: Vector3::new(-w * s, -w * co, 0.0),
        b1d_ddot: Vector3::new(-w * w * co, w * w * s, 0.0),
    };
    c.bench_function("controller_update", |b| b.iter(|| controller.update(black_box(&state), black_box(&sp))));
}

criterion_group!(benches, update);
criterion_main!(benches);
