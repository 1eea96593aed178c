//! The air of docs/model.md §8 with the controller of §6 and §9, flown on the world's plant the
//! way `WorldSim::advance` does it (100 Hz commands held over 1 ms physics steps): hover and a
//! one-cell step in a steady wind with and without integral action, a level body blown along
//! against its closed-form drift, two UAVs stacked in one column with and without the downwash
//! model, and the same bytes from the same seed with gusts and noisy estimates.

use nalgebra::Vector3;
use swarm_common::controller::{limit_yaw, Controller, FeedForward, Integral, Setpoint};
use swarm_common::intent::{Intent, Mode, Trail};
use swarm_common::params::{ControllerGains, SimParams, VehicleParams};
use swarm_common::protocol::Command;
use swarm_common::scenario::Scenario;
use swarm_common::state::{RigidBodyState, Wrench};
use swarm_common::GRAVITY;
use swarm_world::air::drag::Drag;
use swarm_world::air::Air;
use swarm_world::physics::fleet::{Fleet, InAir};
use swarm_world::sim::WorldSim;

const DENSITY: f64 = 1.225;

/// One UAV of the default vehicle at `start` flown for `duration` s to the set-point `sp(t)`
/// through the steady wind `wind`, with or without integral action; the position every tick.
fn fly_in_wind(
    controller: &Controller,
    limit: bool,
    integral: Option<&mut Integral>,
    start: Vector3<f64>,
    sp: impl Fn(f64) -> Vector3<f64>,
    wind: Vector3<f64>,
    duration: f64,
) -> Vec<(f64, Vector3<f64>)> {
    let vehicle = VehicleParams::default();
    let sim = SimParams::default();
    let drag = Drag::new(vehicle.drag_area_or_default(), DENSITY);
    let mut fleet = Fleet::new(vec![RigidBodyState::at_rest(start)], &vehicle);
    let mut integral = integral;
    let mut out = Vec::new();
    let ticks = (duration / sim.tick_period()).round() as usize;
    for k in 0..ticks {
        let t = k as f64 * sim.tick_period();
        let setpoint = Setpoint::hold(sp(t), Vector3::x());
        let state = *fleet.state(0);
        out.push((t, state.x));
        let mut command = match integral.as_deref_mut() {
            None => controller.update(&state, &setpoint).wrench,
            Some(i) => controller.update_integral(&state, &setpoint, i, sim.tick_period()).wrench,
        };
        if limit {
            command = limit_yaw(&command, &vehicle);
        }
        let acts = fleet.actuate(&[command]);
        let velocities = [wind];
        for _ in 0..sim.steps_per_tick() {
            fleet.step_held_in_air(&acts, &InAir { drag: &drag, velocities: &velocities }, sim.dt);
        }
    }
    out
}

/// The push [N] of a steady wind along x on a level default vehicle: ½ ρ (C_D·A)₁ U².
fn push(speed: f64) -> f64 {
    0.5 * DENSITY * VehicleParams::DEFAULT_DRAG_AREA[0] * speed * speed
}

#[test]
fn hover_in_a_steady_wind_converges_with_integral_action_and_keeps_an_offset_without() {
    let v = VehicleParams::default();
    let g = ControllerGains::default();
    let here = Vector3::new(5.5, 5.5, 5.5);
    let wind = Vector3::new(4.0, 0.0, 0.0);
    let force = push(4.0);
    let offset = |flight: &[(f64, Vector3<f64>)]| flight.last().unwrap().1 - here;
    // The paper's controller with the feed-forward off: the textbook offset F / k_x downwind.
    let plain = Controller::new(&v, &g).with_feed_forward(FeedForward::Off);
    let off = offset(&fly_in_wind(&plain, false, None, here, |_| here, wind, 30.0));
    assert!((off.x / (force / g.kx) - 1.0).abs() < 0.01, "{off} vs {}", force / g.kx);
    // With the analytic feed-forward, which predicts the rotors' acceleration only, the attitude
    // loop also holds a tilt error k_Ω Ω_c / k_R, Ω_c = k_v F / (m ‖F_d‖): the offset grows by
    // 1 + k_Ω k_v / (k_R m) (1.46 with the paper's gains).
    let paper = Controller::new(&v, &g);
    let off = offset(&fly_in_wind(&paper, false, None, here, |_| here, wind, 30.0));
    let factor = 1.0 + g.k_omega * g.kv / (g.k_r * v.mass);
    eprintln!(
        "4 m/s: push {force:.3} N, offset {:.2} cm without integral action (F/k_x = {:.2} cm)",
        off.x * 100.0,
        force / g.kx * 100.0
    );
    assert!((off.x / (factor * force / g.kx) - 1.0).abs() < 0.02, "{off}");
    // With integral action the offset dies out.
    let mut integral = Integral::new(v.mass, &g);
    let flight = fly_in_wind(&paper, false, Some(&mut integral), here, |_| here, wind, 60.0);
    let off = offset(&flight);
    eprintln!(
        "with integral action: {:.2e} m after 60 s; bias {:.3} N",
        off.norm(),
        (-g.ki * integral.errors().0).norm()
    );
    assert!(off.norm() < 1e-3, "{off}");
    let bias = -g.ki * integral.errors().0;
    assert!((bias.x + force).abs() < 0.05 * force, "the bias balances the push: {bias}");
}

#[test]
fn a_one_cell_step_in_a_4_m_s_crosswind_settles_within_2_cm_with_integral_action() {
    let v = VehicleParams::default();
    let g = ControllerGains::default();
    let start = Vector3::new(1.5, 1.5, 1.5);
    let goal = start + Vector3::x();
    let wind = Vector3::new(0.0, 4.0, 0.0);
    let controller = Controller::new(&v, &g);
    // The wind rises at t = 0 and the set-point jumps a cell at t = 0, as in stop motion.
    let settle = |flight: &[(f64, Vector3<f64>)], within: f64| match flight
        .iter()
        .rposition(|(_, x)| (x - goal).norm() >= within)
    {
        None => Some(0.0),
        Some(k) => flight.get(k + 1).map(|f| f.0),
    };
    let mut integral = Integral::new(v.mass, &g);
    // Flown as an agent in air does (docs/model.md §9): yaw given up first.
    let with = fly_in_wind(&controller, true, Some(&mut integral), start, |_| goal, wind, 40.0);
    let without = fly_in_wind(&controller, true, None, start, |_| goal, wind, 40.0);
    let arrive = |flight: &[(f64, Vector3<f64>)]| flight.iter().find(|(_, x)| (x - goal).norm() < 0.05).map(|f| f.0);
    let end = |flight: &[(f64, Vector3<f64>)]| (flight.last().unwrap().1 - goal).norm();
    eprintln!(
        "one-cell step in a 4 m/s crosswind: with integral action arrives (5 cm) at {:?} s, within 2 cm for good from \
         {:?} s, {:.1e} m at 40 s; without: arrives at {:?} s, within 2 cm for good from {:?}, {:.2} cm at 40 s",
        arrive(&with),
        settle(&with, 0.02),
        end(&with),
        arrive(&without),
        settle(&without, 0.02),
        end(&without) * 100.0
    );
    let t = settle(&with, 0.02).expect("it settles");
    assert!(t < 15.0, "{t}");
    assert!(end(&with) < 1e-3);
    assert!(end(&without) > 0.02, "without integral action the wind keeps it more than 2 cm off");
    assert_eq!(settle(&without, 0.02), None);
    assert!(arrive(&without).is_some() && arrive(&with).is_some());
    // Left to the rotors' clamping, the yaw that the crosswind's roll and the step's pitch couple
    // into saturates them, and the step is lost.
    let clamped = fly_in_wind(&controller, false, None, start, |_| goal, wind, 10.0);
    let worst = clamped.iter().map(|(_, x)| (x - goal).norm()).fold(0.0, f64::max);
    eprintln!("without yaw limiting: {worst:.2} m from the goal at worst");
    assert!(worst > 1.5, "{worst}");
}

#[test]
fn a_level_body_blown_along_by_a_steady_wind_drifts_as_the_closed_form_says() {
    // Hover thrust, no moment, level: v̇ = k (U − v)², k = ½ρ(C_D·A)₁/m, so from rest
    // v(t) = U − U/(1 + kUt) and x(t) = U t − ln(1 + kUt)/k.
    let v = VehicleParams::default();
    let sim = SimParams::default();
    let drag = Drag::new(v.drag_area_or_default(), DENSITY);
    let u = 5.0;
    let k = 0.5 * DENSITY * VehicleParams::DEFAULT_DRAG_AREA[0] / v.mass;
    let mut fleet = Fleet::new(vec![RigidBodyState::at_rest(Vector3::zeros())], &v);
    let acts = fleet.actuate(&[Wrench { thrust: v.mass * GRAVITY, moment: Vector3::zeros() }]);
    let velocities = [Vector3::new(u, 0.0, 0.0)];
    let steps = 10_000;
    for _ in 0..steps {
        fleet.step_held_in_air(&acts, &InAir { drag: &drag, velocities: &velocities }, sim.dt);
    }
    let t = steps as f64 * sim.dt;
    let x = u * t - (1.0 + k * u * t).ln() / k;
    let vel = u - u / (1.0 + k * u * t);
    let s = fleet.state(0);
    eprintln!(
        "after {t} s in a {u} m/s wind: x = {:.9} m (closed form {x:.9}), v = {:.9} m/s ({vel:.9})",
        s.x.x, s.v.x
    );
    assert!((s.x.x - x).abs() < 1e-9, "{} vs {x}", s.x.x);
    assert!((s.v.x - vel).abs() < 1e-10);
    assert!(s.x.yz().norm() < 1e-12, "level, hover thrust: nothing but the wind moves it");
}

fn scenario(text: &str) -> Scenario {
    Scenario::from_toml_str(text).expect("a valid scenario")
}

/// Two default UAVs hovering at the centres of (5, 5, 6) and (5, 5, 5), the upper one's wake on
/// the lower one as `vehicle` says; the lower one's steady vertical offset [m] after `duration`.
fn stacked(vehicle: &str, integral: bool, duration: f64) -> f64 {
    let s = scenario(&format!(
        "[vehicle]\n{vehicle}\n[[uav]]\nstart = [5, 5, 6]\ngoal = [5, 5, 6]\n[[uav]]\nstart = [5, 5, 5]\ngoal = [5, 5, 5]\n"
    ));
    let air = Air::of(&s).expect("a scenario with drag");
    let g = ControllerGains::default();
    let controller = Controller::new(&s.vehicle, &g);
    let mut integrals = [Integral::new(s.vehicle.mass, &g), Integral::new(s.vehicle.mass, &g)];
    let mut fleet = Fleet::new(s.uavs.iter().map(|u| u.initial).collect(), &s.vehicle);
    let sim = &s.sim;
    let centres: Vec<Vector3<f64>> = s.uavs.iter().map(|u| s.room.centre(u.start)).collect();
    for k in 0..(duration / sim.tick_period()).round() as u64 {
        let commands: Vec<Wrench> = (0..2)
            .map(|i| {
                let sp = Setpoint::hold(centres[i], Vector3::x());
                let state = fleet.state(i);
                if integral {
                    controller.update_integral(state, &sp, &mut integrals[i], sim.tick_period()).wrench
                } else {
                    controller.update(state, &sp).wrench
                }
            })
            .collect();
        let acts = fleet.actuate(&commands);
        let thrusts: Vec<f64> = acts.iter().map(|a| a.applied.thrust).collect();
        let velocities = air.velocities(fleet.states(), &thrusts, k as f64 * sim.tick_period());
        for _ in 0..sim.steps_per_tick() {
            fleet.step_held_in_air(&acts, &InAir { drag: air.drag(), velocities: &velocities }, sim.dt);
        }
    }
    fleet.state(1).x.z - centres[1].z
}

#[test]
fn a_uav_one_cell_below_another_sinks_in_its_wake_unless_the_integral_holds_it() {
    let still = stacked("drag_area = [0.06, 0.06, 0.10]", false, 20.0);
    let wake = stacked("downwash = true", false, 20.0);
    let held = stacked("downwash = true", true, 60.0);
    eprintln!(
        "lower UAV of two stacked one cell apart: offset {:.2e} m without downwash, {:.3} m with it, {:.2e} m with \
         integral action",
        still, wake, held
    );
    assert!(still.abs() < 1e-9, "drag alone does not move a hovering UAV: {still}");
    // 13.8 N down at 1 m below; it sinks, out of the 0.085 m its sphere has to spare.
    assert!(wake < -0.3, "{wake}");
    assert!(held.abs() < 0.005, "{held}");
}

/// The trajectory of `scenario` flown by hover commands at every UAV's start for 300 ticks: the
/// world's own bytes (observations built, so the estimates are drawn).
fn world_bytes(text: &str) -> Vec<String> {
    let s = scenario(text);
    let mut sim = WorldSim::new(&s);
    let controller = Controller::new(&s.vehicle, &s.controller);
    let mut rows = Vec::new();
    for _ in 0..300 {
        let observations = sim.observations();
        for (u, obs) in s.uavs.iter().zip(&observations) {
            let state = RigidBodyState::from(&obs.state);
            let centre = s.room.centre(u.start);
            let out = controller.update(&state, &Setpoint::hold(centre, Vector3::x()));
            sim.set_command(Command {
                id: u.id,
                tick: obs.tick,
                thrust: out.wrench.thrust,
                moment: out.wrench.moment.into(),
                setpoint: centre.into(),
                intent: Intent {
                    rank: u.id,
                    occupied: u.start,
                    target: None,
                    proposal: None,
                    mode: Mode::Holding,
                    push: None,
                    trail: Trail::EMPTY,
                },
                waits: 0,
                temporary_goals: 0,
                goal: u.goal,
                plan: Vec::new(),
            })
            .unwrap();
        }
        rows.extend(sim.advance().into_iter().map(|r| format!("{r:?}")));
    }
    rows
}

#[test]
fn gusts_and_noise_give_the_same_bytes_for_the_same_seed_and_others_for_another() {
    let text = |seed: u64| {
        format!(
            "seed = {seed}\n[wind]\nmean = [2, 0, 0]\ngust = 1\n[estimate]\nposition = 0.01\nvelocity = 0.02\n\
             [[uav]]\nstart = [1, 1, 1]\ngoal = [3, 1, 1]\n[[uav]]\nstart = [5, 5, 5]\ngoal = [5, 7, 5]\n"
        )
    };
    let a = world_bytes(&text(7));
    assert_eq!(a, world_bytes(&text(7)), "same seed, same bytes");
    let b = world_bytes(&text(8));
    assert_ne!(a, b, "another seed, other bytes");
}

#[test]
fn estimates_are_kept_for_estimates_csv_only_when_the_scenario_asks() {
    let text = |record: bool| {
        format!(
            "[estimate]\nposition = 0.01\nrecord = {record}\n[[uav]]\nstart = [1, 1, 1]\ngoal = [3, 1, 1]\n\
             [[uav]]\nstart = [5, 5, 5]\ngoal = [5, 7, 5]\n"
        )
    };
    for record in [true, false] {
        let s = scenario(&text(record));
        let mut sim = WorldSim::new(&s);
        let observations = sim.observations();
        let told: Vec<RigidBodyState> = observations.iter().map(|o| RigidBodyState::from(&o.state)).collect();
        let rows = sim.advance();
        let kept = sim.estimate_rows(&rows);
        assert_eq!(kept.len(), rows.len());
        for ((k, r), t) in kept.iter().zip(&rows).zip(&told) {
            assert_eq!((k.time, k.id, k.applied, k.setpoint), (r.time, r.id, r.applied, r.setpoint));
            if record {
                assert_eq!(k.state, *t, "the estimate the agent was told");
                assert_ne!(k.state, r.state);
            } else {
                assert_eq!(k.state, r.state, "nothing kept: the truth");
            }
        }
        // A tick integrated without new observations has no estimates of its own: its rows stay.
        let later = sim.advance();
        assert_eq!(sim.estimate_rows(&later), later, "no stale estimates on a later tick");
    }
}
