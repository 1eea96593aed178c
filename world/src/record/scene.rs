//! What the recording shows, as Foxglove well-known messages built from the scenario and each
//! tick's trajectory rows and commands. Plain functions and one small bookkeeping struct: no
//! file, no socket, no clock (time arrives as the tick's simulated time).
//!
//! Every `/uavs` update is complete (all UAVs, all their entities): Foxglove shows the latest
//! message of a topic before the playhead after a seek, so an update that only carried what
//! changed would lose the rest whenever the user scrubs the timeline.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3 as V3};
use serde::Serialize;
use swarm_common::controller::{Controller, Setpoint};
use swarm_common::grid::{Cell, Room};
use swarm_common::intent::{Mode, UavId};
use swarm_common::protocol::Command;
use swarm_common::scenario::Scenario;

use foxglove::messages::{
    line_primitive, scene_entity_deletion, Color, CubePrimitive, CylinderPrimitive, FrameTransform, FrameTransforms,
    LinePrimitive, Point3, Pose, PoseInFrame, Quaternion, SceneEntity, SceneEntityDeletion, SceneUpdate,
    SpherePrimitive, TextPrimitive, Timestamp, Vector3,
};

use crate::sim::TrajectoryRow;

/// The fixed frame everything is drawn in: the room's corner, z up (docs/model.md §1).
pub const WORLD_FRAME: &str = "world";

/// The body frame of UAV `id`, as named in `/tf`.
pub fn uav_frame(id: UavId) -> String {
    format!("uav{id}")
}

/// Simulated time [s] as the recording's log time [ns]: the tick's time, rounded to the
/// nanosecond (exact for every control rate whose period is a whole number of nanoseconds).
pub fn nanos(time: f64) -> u64 {
    (time * 1e9).round() as u64
}

pub fn timestamp(ns: u64) -> Timestamp {
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

/// The unit quaternion of a rotation matrix (body to world).
pub fn quaternion(r: &Matrix3<f64>) -> Quaternion {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }
}

fn vec3(v: &V3<f64>) -> Vector3 {
    Vector3 { x: v.x, y: v.y, z: v.z }
}

fn point(v: &V3<f64>) -> Point3 {
    Point3 { x: v.x, y: v.y, z: v.z }
}

fn pose_at(x: f64, y: f64, z: f64) -> Option<Pose> {
    Some(Pose { position: Some(Vector3 { x, y, z }), orientation: Some(Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }) })
}

fn cube(centre: &V3<f64>, size: f64, color: Color) -> CubePrimitive {
    CubePrimitive {
        pose: pose_at(centre.x, centre.y, centre.z),
        size: Some(Vector3 { x: size, y: size, z: size }),
        color: Some(color),
    }
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// A colour per UAV (matplotlib's tab10, repeated past ten UAVs).
fn uav_color(id: UavId, alpha: f64) -> Color {
    const TAB10: [[f64; 3]; 10] = [
        [0.122, 0.467, 0.706],
        [1.000, 0.498, 0.055],
        [0.173, 0.627, 0.173],
        [0.839, 0.153, 0.157],
        [0.580, 0.404, 0.741],
        [0.549, 0.337, 0.294],
        [0.890, 0.467, 0.761],
        [0.498, 0.498, 0.498],
        [0.737, 0.741, 0.133],
        [0.090, 0.745, 0.812],
    ];
    let [r, g, b] = TAB10[id as usize % TAB10.len()];
    rgba(r, g, b, alpha)
}

fn label(text: String, at: (f64, f64, f64), size: f64) -> TextPrimitive {
    TextPrimitive {
        pose: pose_at(at.0, at.1, at.2),
        billboard: true,
        font_size: size,
        scale_invariant: false,
        color: Some(rgba(1.0, 1.0, 1.0, 0.9)),
        text,
    }
}

fn entity(id: String, frame_id: String, ns: u64) -> SceneEntity {
    SceneEntity { timestamp: Some(timestamp(ns)), frame_id, id, ..Default::default() }
}

/// `/tf`: one transform world → `uav<k>` per UAV, all in one message per tick, so the latest
/// message alone places every UAV.
pub fn transforms(rows: &[TrajectoryRow], ns: u64) -> FrameTransforms {
    FrameTransforms {
        transforms: rows
            .iter()
            .map(|row| FrameTransform {
                timestamp: Some(timestamp(ns)),
                parent_frame_id: WORLD_FRAME.into(),
                child_frame_id: uav_frame(row.id),
                translation: Some(vec3(&row.state.x)),
                rotation: Some(quaternion(&row.state.r)),
            })
            .collect(),
    }
}

/// `/uav<k>/pose`: the state of `trajectory.csv`'s row, position and attitude.
pub fn pose(row: &TrajectoryRow, ns: u64) -> PoseInFrame {
    PoseInFrame {
        timestamp: Some(timestamp(ns)),
        frame_id: WORLD_FRAME.into(),
        pose: Some(Pose { position: Some(vec3(&row.state.x)), orientation: Some(quaternion(&row.state.r)) }),
    }
}

/// `/uav<k>/metrics`: one UAV's plottable numbers at a tick (JSON, see [`METRICS_SCHEMA`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    pub position_error: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub attitude_error: Option<f64>,
    pub speed: f64,
    pub thrust: f64,
    pub m1: f64,
    pub m2: f64,
    pub m3: f64,
    pub waits: u32,
    pub temporary_goals: u32,
    pub mode: &'static str,
}

/// The JSON schema of [`Metrics`], for Foxglove's Plot and State Transitions panels.
pub const METRICS_SCHEMA: &str = r#"{
  "title": "swarm.UavMetrics",
  "type": "object",
  "properties": {
    "position_error": { "type": "number", "description": "|x - x_d| [m]" },
    "attitude_error": { "type": "number", "description": "Psi = 1/2 tr(I - Rc^T R) of the commanded attitude Rc, in [0, 2]; absent before the first command" },
    "speed": { "type": "number", "description": "|v| [m/s]" },
    "thrust": { "type": "number", "description": "collective thrust f the rotors produced over the tick (after saturation) [N]" },
    "m1": { "type": "number", "description": "body moment M1 the rotors produced [N m]" },
    "m2": { "type": "number", "description": "body moment M2 [N m]" },
    "m3": { "type": "number", "description": "body moment M3 [N m]" },
    "waits": { "type": "integer", "description": "turns waited so far" },
    "temporary_goals": { "type": "integer", "description": "temporary goals taken so far" },
    "mode": { "type": "string", "enum": ["none", "holding", "moving", "arrived", "stuck"], "description": "the agent's coordination mode" }
  }
}"#;

/// The name of [`METRICS_SCHEMA`] in the recording.
pub const METRICS_SCHEMA_NAME: &str = "swarm.UavMetrics";

fn mode_name(mode: Option<Mode>) -> &'static str {
    match mode {
        None => "none",
        Some(Mode::Holding) => "holding",
        Some(Mode::Moving) => "moving",
        Some(Mode::Arrived) => "arrived",
        Some(Mode::Stuck(_)) => "stuck",
    }
}

/// Per-UAV state the scene draws that changes during a run.
#[derive(Debug, Clone, PartialEq)]
struct UavTrack {
    goal: Cell,
    /// The cells the agent reported it occupied, in order (its intent's `occupied`).
    flown: Vec<Cell>,
    plan: Vec<Cell>,
    /// The command's goal while it differs from the scenario's: a temporary goal.
    temporary_goal: Option<Cell>,
}

/// The scene of one run: the static room and the UAVs' changing plans, flown cells and goals.
pub struct Scene {
    room: Room,
    obstacle_cells: Vec<Cell>,
    sensing_range: f64,
    radius: f64,
    arm: f64,
    controller: Controller,
    heading: V3<f64>,
    tracks: Vec<UavTrack>,
    changed: bool,
}

impl Scene {
    pub fn new(scenario: &Scenario) -> Self {
        let room = scenario.room;
        Self {
            room,
            obstacle_cells: room.cells().filter(|&c| scenario.obstacles.is_blocked(c)).collect(),
            sensing_range: scenario.sensing.range,
            radius: scenario.vehicle.collision_radius(),
            arm: scenario.vehicle.arm,
            controller: Controller::new(&scenario.vehicle, &scenario.controller),
            heading: V3::from(scenario.controller.heading).normalize(),
            tracks: scenario
                .uavs
                .iter()
                .map(|u| UavTrack { goal: u.goal, flown: vec![u.start], plan: Vec::new(), temporary_goal: None })
                .collect(),
            changed: true,
        }
    }

    pub fn uav_count(&self) -> usize {
        self.tracks.len()
    }

    /// Takes a UAV's held command into the scene; a later [`Scene::take_update`] says whether
    /// anything drawn changed.
    pub fn observe(&mut self, id: UavId, command: &Command) {
        let track = &mut self.tracks[id as usize];
        let occupied = command.intent.occupied;
        let temporary_goal = (command.goal != track.goal).then_some(command.goal);
        if track.flown.last() != Some(&occupied) {
            track.flown.push(occupied);
            self.changed = true;
        }
        if track.plan != command.plan {
            track.plan.clone_from(&command.plan);
            self.changed = true;
        }
        if track.temporary_goal != temporary_goal {
            track.temporary_goal = temporary_goal;
            self.changed = true;
        }
    }

    /// The `/uavs` update at `ns` when something changed since the last one.
    pub fn take_update(&mut self, ns: u64) -> Option<SceneUpdate> {
        std::mem::take(&mut self.changed).then(|| self.uavs_update(ns))
    }

    /// One UAV's metrics for a tick's row and the command that was held over it. The attitude
    /// error is that of the commanded attitude Rc the shared controller computes from the
    /// row's state and the command's set-point: exactly what the agent flew, since it runs the
    /// same controller on the same state (docs/model.md §6, hover set-points with heading b1d).
    pub fn metrics(&self, row: &TrajectoryRow, command: Option<&Command>) -> Metrics {
        let attitude_error =
            command.map(|_| self.controller.update(&row.state, &Setpoint::hold(row.setpoint, self.heading)).psi);
        Metrics {
            position_error: (row.state.x - row.setpoint).norm(),
            attitude_error,
            speed: row.state.v.norm(),
            thrust: row.applied.thrust,
            m1: row.applied.moment.x,
            m2: row.applied.moment.y,
            m3: row.applied.moment.z,
            waits: command.map_or(0, |c| c.waits),
            temporary_goals: command.map_or(0, |c| c.temporary_goals),
            mode: mode_name(command.map(|c| c.intent.mode)),
        }
    }

    /// `/room`: the room's outline and floor and one cube per obstacle cell, at `ns`.
    pub fn room_update(&self, ns: u64) -> SceneUpdate {
        let e = self.room.extent();
        let corners = |i: usize| V3::new(e.x * (i & 1) as f64, e.y * ((i >> 1) & 1) as f64, e.z * (i >> 2) as f64);
        // The 12 edges of the box: pairs of corners that differ in one coordinate.
        let mut edges = Vec::with_capacity(24);
        for a in 0..8usize {
            for bit in [1, 2, 4] {
                if a & bit == 0 {
                    edges.push(point(&corners(a)));
                    edges.push(point(&corners(a | bit)));
                }
            }
        }
        let mut room = entity("room".into(), WORLD_FRAME.into(), ns);
        room.lines.push(LinePrimitive {
            r#type: line_primitive::Type::LineList as i32,
            pose: pose_at(0.0, 0.0, 0.0),
            thickness: 0.03,
            scale_invariant: false,
            points: edges,
            color: Some(rgba(0.8, 0.8, 0.8, 1.0)),
            ..Default::default()
        });
        room.cubes.push(CubePrimitive {
            pose: pose_at(e.x / 2.0, e.y / 2.0, -0.005),
            size: Some(Vector3 { x: e.x, y: e.y, z: 0.01 }),
            color: Some(rgba(0.35, 0.35, 0.4, 0.5)),
        });
        let mut obstacles = entity("obstacles".into(), WORLD_FRAME.into(), ns);
        let cell = self.room.cell;
        obstacles.cubes = self
            .obstacle_cells
            .iter()
            .map(|&c| cube(&self.room.centre(c), 0.96 * cell, rgba(0.55, 0.55, 0.6, 0.85)))
            .collect();
        SceneUpdate { deletions: Vec::new(), entities: vec![room, obstacles] }
    }

    /// `/uavs`: every UAV's body and sensing sphere (drawn in its own frame, so they follow
    /// `/tf`), its goal, its temporary goal while one is active, its plan and its flown cells.
    fn uavs_update(&self, ns: u64) -> SceneUpdate {
        let mut update = SceneUpdate::default();
        let cell = self.room.cell;
        for (i, track) in self.tracks.iter().enumerate() {
            let id = i as UavId;
            let frame = uav_frame(id);

            let mut body = entity(format!("uav{id}/body"), frame.clone(), ns);
            body.frame_locked = true;
            body.cubes = vec![
                CubePrimitive {
                    pose: pose_at(0.0, 0.0, 0.0),
                    size: Some(Vector3 { x: 2.0 * self.arm, y: 0.03, z: 0.02 }),
                    color: Some(uav_color(id, 1.0)),
                },
                CubePrimitive {
                    pose: pose_at(0.0, 0.0, 0.0),
                    size: Some(Vector3 { x: 0.03, y: 2.0 * self.arm, z: 0.02 }),
                    color: Some(uav_color(id, 1.0)),
                },
                CubePrimitive {
                    pose: pose_at(0.0, 0.0, 0.0),
                    size: Some(Vector3 { x: 0.12, y: 0.12, z: 0.05 }),
                    color: Some(rgba(0.15, 0.15, 0.15, 1.0)),
                },
            ];
            // Rotor 1 sits on +b1 (forward): drawn red, so the heading shows.
            let rotors = [(self.arm, 0.0), (0.0, self.arm), (-self.arm, 0.0), (0.0, -self.arm)];
            body.cylinders = rotors
                .iter()
                .enumerate()
                .map(|(k, &(x, y))| CylinderPrimitive {
                    pose: pose_at(x, y, 0.02),
                    size: Some(Vector3 { x: 0.16, y: 0.16, z: 0.01 }),
                    bottom_scale: 1.0,
                    top_scale: 1.0,
                    color: Some(if k == 0 { rgba(0.9, 0.1, 0.1, 0.9) } else { rgba(0.2, 0.2, 0.2, 0.8) }),
                })
                .collect();
            body.spheres.push(SpherePrimitive {
                pose: pose_at(0.0, 0.0, 0.0),
                size: Some(Vector3 { x: 2.0 * self.radius, y: 2.0 * self.radius, z: 2.0 * self.radius }),
                color: Some(uav_color(id, 0.15)),
            });
            body.texts.push(label(format!("UAV {id}"), (0.0, 0.0, 0.45), 0.25));

            let mut sensing = entity(format!("uav{id}/sensing"), frame, ns);
            sensing.frame_locked = true;
            let d = 2.0 * self.sensing_range;
            sensing.spheres.push(SpherePrimitive {
                pose: pose_at(0.0, 0.0, 0.0),
                size: Some(Vector3 { x: d, y: d, z: d }),
                color: Some(uav_color(id, 0.06)),
            });

            let mut goal = entity(format!("uav{id}/goal"), WORLD_FRAME.into(), ns);
            let g = self.room.centre(track.goal);
            goal.cubes.push(cube(&g, 0.9 * cell, uav_color(id, 0.3)));
            goal.texts.push(label(format!("goal {id}"), (g.x, g.y, g.z + 0.6 * cell), 0.2));

            let mut plan = entity(format!("uav{id}/plan"), WORLD_FRAME.into(), ns);
            if track.plan.len() >= 2 {
                plan.lines.push(LinePrimitive {
                    r#type: line_primitive::Type::LineStrip as i32,
                    pose: pose_at(0.0, 0.0, 0.0),
                    thickness: 0.05,
                    scale_invariant: false,
                    points: track.plan.iter().map(|&c| point(&self.room.centre(c))).collect(),
                    color: Some(uav_color(id, 0.9)),
                    ..Default::default()
                });
            }

            let mut flown = entity(format!("uav{id}/flown"), WORLD_FRAME.into(), ns);
            flown.cubes =
                track.flown.iter().map(|&c| cube(&self.room.centre(c), 0.3 * cell, uav_color(id, 0.45))).collect();
            if track.flown.len() >= 2 {
                flown.lines.push(LinePrimitive {
                    r#type: line_primitive::Type::LineStrip as i32,
                    pose: pose_at(0.0, 0.0, 0.0),
                    thickness: 0.02,
                    scale_invariant: false,
                    points: track.flown.iter().map(|&c| point(&self.room.centre(c))).collect(),
                    color: Some(uav_color(id, 0.45)),
                    ..Default::default()
                });
            }

            update.entities.extend([body, sensing, goal, plan, flown]);
            let temporary_id = format!("uav{id}/temporary_goal");
            match track.temporary_goal {
                Some(c) => {
                    let mut temporary = entity(temporary_id, WORLD_FRAME.into(), ns);
                    let t = self.room.centre(c);
                    temporary.cubes.push(cube(&t, 0.6 * cell, rgba(1.0, 0.6, 0.0, 0.6)));
                    temporary.texts.push(label(format!("temporary goal {id}"), (t.x, t.y, t.z + 0.5 * cell), 0.2));
                    update.entities.push(temporary);
                }
                None => update.deletions.push(SceneEntityDeletion {
                    timestamp: Some(timestamp(ns)),
                    r#type: scene_entity_deletion::Type::MatchingId as i32,
                    id: temporary_id,
                }),
            }
        }
        update
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_common::geometry::so3_exp;
    use swarm_common::intent::{Intent, Trail};
    use swarm_common::state::{RigidBodyState, Wrench};

    const TOML: &str = r#"
        name = "scene"
        [room]
        size = [6, 5, 3]
        [[obstacle]]
        min = [0, 0, 0]
        max = [1, 2, 1]
        [[uav]]
        start = [2, 2, 1]
        goal = [4, 2, 1]
    "#;

    fn command(occupied: Cell, goal: Cell, plan: Vec<Cell>) -> Command {
        Command {
            id: 0,
            tick: 0,
            thrust: 42.0,
            moment: [0.0; 3],
            setpoint: [2.5, 2.5, 1.5],
            intent: Intent {
                rank: 0,
                occupied,
                target: None,
                proposal: None,
                mode: Mode::Moving,
                push: None,
                trail: Trail::EMPTY,
            },
            waits: 3,
            temporary_goals: 1,
            goal,
            plan,
        }
    }

    fn entity_ids(update: &SceneUpdate) -> Vec<&str> {
        update.entities.iter().map(|e| e.id.as_str()).collect()
    }

    #[test]
    fn quaternion_reproduces_the_rotation() {
        for w in [V3::new(0.3, -1.2, 2.5), V3::new(3.1, 0.0, 0.0), V3::new(0.0, 0.0, 0.0), V3::new(-0.4, 3.0, 0.1)] {
            let r = so3_exp(&w);
            let q = quaternion(&r);
            let back = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z));
            assert!((back.to_rotation_matrix().into_inner() - r).norm() < 1e-14, "{w}");
            assert!(((q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z) - 1.0).abs() < 1e-15);
        }
    }

    #[test]
    fn nanoseconds_of_tick_times_are_exact() {
        assert_eq!(nanos(0.0), 0);
        assert_eq!(nanos(88.73), 88_730_000_000);
        assert_eq!(nanos(3.0 * 0.01), 30_000_000);
        let ts = timestamp(88_730_000_001);
        assert_eq!((ts.sec(), ts.nsec()), (88, 730_000_001));
    }

    #[test]
    fn room_has_one_cube_per_obstacle_cell_and_twelve_edges() {
        let scene = Scene::new(&Scenario::from_toml_str(TOML).unwrap());
        let room = scene.room_update(0);
        assert_eq!(entity_ids(&room), ["room", "obstacles"]);
        assert_eq!(room.entities[0].lines[0].points.len(), 24);
        let cubes = &room.entities[1].cubes;
        assert_eq!(cubes.len(), 2);
        let centre = cubes[1].pose.unwrap().position.unwrap();
        assert_eq!((centre.x, centre.y, centre.z), (0.5, 1.5, 0.5));
    }

    #[test]
    fn uavs_update_follows_plan_flown_cells_and_temporary_goal() {
        let mut scene = Scene::new(&Scenario::from_toml_str(TOML).unwrap());
        let first = scene.take_update(0).expect("the first update is always sent");
        assert_eq!(entity_ids(&first), ["uav0/body", "uav0/sensing", "uav0/goal", "uav0/plan", "uav0/flown"]);
        assert_eq!(first.deletions.len(), 1, "no temporary goal: its entity is deleted");
        assert_eq!(first.entities[1].spheres[0].size.unwrap().x, 6.0, "sensing sphere of range 3 m");
        assert!(first.entities[0].frame_locked && first.entities[0].frame_id == "uav0");
        assert!(scene.take_update(1).is_none(), "nothing changed");

        let plan = vec![Cell::new(2, 2, 1), Cell::new(3, 2, 1), Cell::new(4, 2, 1)];
        scene.observe(0, &command(Cell::new(2, 2, 1), Cell::new(4, 2, 1), plan.clone()));
        let update = scene.take_update(2).expect("the plan changed");
        let line = &update.entities[3].lines[0];
        let xs: Vec<f64> = line.points.iter().map(|p| p.x).collect();
        assert_eq!(xs, [2.5, 3.5, 4.5]);
        assert_eq!(update.entities[4].cubes.len(), 1, "still in the start cell");

        scene.observe(0, &command(Cell::new(3, 2, 1), Cell::new(5, 2, 1), plan));
        let update = scene.take_update(3).expect("moved and took a temporary goal");
        assert_eq!(update.entities[4].cubes.len(), 2);
        assert_eq!(update.entities.last().unwrap().id, "uav0/temporary_goal");
        let t = update.entities.last().unwrap().cubes[0].pose.unwrap().position.unwrap();
        assert_eq!((t.x, t.y, t.z), (5.5, 2.5, 1.5));
        assert!(update.deletions.is_empty());
    }

    #[test]
    fn metrics_of_a_hovering_uav_on_its_set_point() {
        let scene = Scene::new(&Scenario::from_toml_str(TOML).unwrap());
        let state = RigidBodyState::at_rest(V3::new(2.5, 2.5, 1.2));
        let row = TrajectoryRow {
            time: 0.0,
            id: 0,
            state,
            applied: Wrench { thrust: 42.5, moment: V3::new(0.1, -0.2, 0.3) },
            setpoint: V3::new(2.5, 2.5, 1.5),
        };
        let none = scene.metrics(&row, None);
        assert_eq!(none.attitude_error, None);
        assert_eq!(none.mode, "none");
        let with = scene.metrics(&row, Some(&command(Cell::new(2, 2, 1), Cell::new(4, 2, 1), Vec::new())));
        assert!((with.position_error - 0.3).abs() < 1e-12);
        // Straight below its set-point, level: Rc = I, so Ψ = 0.
        assert!(with.attitude_error.unwrap().abs() < 1e-15);
        assert_eq!((with.thrust, with.m1, with.m2, with.m3), (42.5, 0.1, -0.2, 0.3));
        assert_eq!((with.waits, with.temporary_goals, with.mode), (3, 1, "moving"));
        let tilted = RigidBodyState { r: so3_exp(&V3::new(0.2, 0.0, 0.0)), ..state };
        let psi = scene.metrics(
            &TrajectoryRow { state: tilted, ..row },
            Some(&command(Cell::new(2, 2, 1), Cell::new(4, 2, 1), Vec::new())),
        );
        assert!((psi.attitude_error.unwrap() - (1.0 - 0.2f64.cos())).abs() < 1e-12);
        let json = serde_json::to_value(&with).unwrap();
        for key in ["position_error", "attitude_error", "thrust", "m1", "m2", "m3", "waits", "temporary_goals"] {
            assert!(json.get(key).is_some(), "{key}");
        }
        let schema: serde_json::Value = serde_json::from_str(METRICS_SCHEMA).unwrap();
        for key in json.as_object().unwrap().keys() {
            assert!(schema["properties"].get(key).is_some(), "{key} is in the schema");
        }
    }
}
