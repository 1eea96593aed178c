//! `<out>/run.mcap`, read back with an independent MCAP reader: the channels and their
//! schemas, how many messages each holds, and that every pose, transform and metric is the
//! run's own `trajectory.csv` at the tick's simulated time. The recording has one pose per
//! integrated tick; `trajectory.csv` has those rows and one more per UAV, the state at the end.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result};
use foxglove::messages::{FrameTransforms, PoseInFrame, Quaternion, SceneUpdate};
use foxglove::Decode;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use swarm_common::grid::Cell;
use swarm_common::run_folder::{TrajectoryRow, RECORDING_FILE, TRAJECTORY_FILE};
use swarm_common::scenario::Scenario;
use swarm_common::summary::{Status, Summary};
use swarm_tests::{launch, scenario, summary, trajectory};

fn run(file: &Path, out: &Path, extra: &[&str]) -> Result<Summary> {
    let mut args = vec!["run", file.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    args.push("--quiet");
    let o = launch(&args, Duration::from_secs(120))?;
    let s = summary(out)?;
    assert!(o.status.success(), "{}: {} ({})", file.display(), s.status, s.reason);
    assert_eq!(s.status, Status::Success);
    Ok(s)
}

/// One message of the recording, with its channel's description.
struct Recorded {
    topic: String,
    log_time: u64,
    data: Vec<u8>,
}

fn read_messages(bytes: &[u8]) -> Result<Vec<Recorded>> {
    mcap::MessageStream::new(bytes)?
        .map(|m| {
            let m = m?;
            Ok(Recorded { topic: m.channel.topic.clone(), log_time: m.log_time, data: m.data.into_owned() })
        })
        .collect()
}

/// The number at `key` of a flat JSON object, parsed from its text by Rust's own (exact)
/// float parser: serde_json's default one may be one ulp off the shortest round-trip form.
fn json_number(text: &str, key: &str) -> Result<f64> {
    let at = text.find(&format!("\"{key}\":")).with_context(|| format!("no {key} in {text}"))?;
    let rest = &text[at + key.len() + 3..];
    let end = rest.find([',', '}']).unwrap_or(rest.len());
    rest[..end].trim().parse().with_context(|| format!("{key} in {text}"))
}

/// The tick's simulated time [s] as the recording's log time [ns].
fn nanos(t: f64) -> u64 {
    (t * 1e9).round() as u64
}

fn rotation(q: &Quaternion) -> Matrix3<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)).to_rotation_matrix().into_inner()
}

/// The position and attitude of a recorded pose equal the trajectory row: the position bit
/// for bit, the attitude to rounding (a quaternion holds it, not the matrix).
fn assert_pose_is_row(
    position: &foxglove::messages::Vector3,
    orientation: &Quaternion,
    row: &TrajectoryRow,
    what: &str,
) {
    let at = row.time;
    assert_eq!(Vector3::new(position.x, position.y, position.z), row.state.x, "{what}: position at t = {at}");
    let norm = (orientation.w.powi(2) + orientation.x.powi(2) + orientation.y.powi(2) + orientation.z.powi(2)).sqrt();
    assert!((norm - 1.0).abs() < 1e-12, "{what}: |q| = {norm}");
    let err = (rotation(orientation) - row.state.r).abs().max();
    assert!(err < 1e-12, "{what}: attitude at t = {at} differs from r11..r33 by {err}");
}

#[test]
fn run_mcap_holds_the_scene_and_every_pose_of_the_trajectory() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("out");
    let file = scenario("narrow_gap.toml");
    let s = run(&file, &out, &[])?;
    let scenario = Scenario::load(&file)?;
    let n = scenario.uav_count();
    let rows = trajectory(&out)?;
    assert!(!out.join("run.mcap.partial").exists(), "the partial file was renamed");
    let bytes = std::fs::read(out.join(RECORDING_FILE)).context("reading run.mcap")?;

    // Channels and schemas, from the summary section.
    let summary = mcap::Summary::read(&bytes)?.context("run.mcap has a summary section")?;
    let channels: BTreeMap<String, (String, String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let schema = c.schema.as_ref().expect("every channel has a schema");
            (c.topic.clone(), (schema.name.clone(), schema.encoding.clone(), c.message_encoding.clone()))
        })
        .collect();
    let protobuf = |name: &str| (name.to_owned(), "protobuf".to_owned(), "protobuf".to_owned());
    let mut expected = BTreeMap::from([
        ("/room".to_owned(), protobuf("foxglove.SceneUpdate")),
        ("/uavs".to_owned(), protobuf("foxglove.SceneUpdate")),
        ("/tf".to_owned(), protobuf("foxglove.FrameTransforms")),
    ]);
    for k in 0..n {
        expected.insert(format!("/uav{k}/pose"), protobuf("foxglove.PoseInFrame"));
        expected.insert(format!("/uav{k}/metrics"), ("swarm.UavMetrics".into(), "jsonschema".into(), "json".into()));
    }
    assert_eq!(channels, expected);

    // Message counts: one pose, one metrics message per UAV per tick; one /tf per tick. The
    // trajectory's final rows (the state at the end) have no message.
    let messages = read_messages(&bytes)?;
    let mut counts: BTreeMap<&str, u64> = BTreeMap::new();
    for m in &messages {
        *counts.entry(m.topic.as_str()).or_default() += 1;
    }
    let ticks = s.ticks;
    assert_eq!(rows.len() as u64, (ticks + 1) * n as u64);
    let at_the_end = rows[rows.len() - n..].iter().all(|r| (r.time - s.sim_time_s).abs() < 1e-9);
    assert!(at_the_end, "the final rows are at sim_time_s (to serde_json's parsing)");
    assert_eq!(counts["/tf"], ticks);
    assert_eq!(counts["/room"], 1);
    for k in 0..n {
        assert_eq!(counts[format!("/uav{k}/pose").as_str()], ticks, "UAV {k}");
        assert_eq!(counts[format!("/uav{k}/metrics").as_str()], ticks, "UAV {k}");
    }
    // The scene is sent when it changes, at most every 0.1 s of simulated time.
    let scene_updates = counts["/uavs"];
    assert!(scene_updates >= 2 && scene_updates <= (s.sim_time_s / 0.1) as u64 + 2, "{scene_updates} /uavs updates");
    let stats = summary.stats.context("run.mcap has statistics")?;
    assert_eq!(stats.message_count, messages.len() as u64);

    // Every pose, transform and metric against trajectory.csv, in order, at the row's time.
    let by_uav: Vec<Vec<&TrajectoryRow>> = (0..n as u32).map(|k| rows.iter().filter(|r| r.id == k).collect()).collect();
    let tick_times: Vec<f64> = by_uav[0].iter().map(|r| r.time).collect();
    let mut next = vec![0usize; n];
    let mut next_tf = 0usize;
    let mut next_metrics = vec![0usize; n];
    let mut last_log_time = 0u64;
    for m in &messages {
        assert!(m.log_time >= last_log_time, "log times never go back ({} after {last_log_time})", m.log_time);
        last_log_time = m.log_time;
        if let Some(k) = m.topic.strip_prefix("/uav").and_then(|r| r.strip_suffix("/pose")) {
            let k: usize = k.parse()?;
            let row = by_uav[k][next[k]];
            next[k] += 1;
            let pose = PoseInFrame::decode(m.data.as_slice())?;
            assert_eq!(m.log_time, nanos(row.time), "log time is sim time");
            let ts = pose.timestamp.unwrap();
            assert_eq!(ts.total_nanos(), m.log_time);
            assert_eq!(pose.frame_id, "world");
            let p = pose.pose.unwrap();
            assert_pose_is_row(&p.position.unwrap(), &p.orientation.unwrap(), row, &format!("UAV {k} pose"));
        } else if m.topic == "/tf" {
            let tf = FrameTransforms::decode(m.data.as_slice())?;
            assert_eq!(m.log_time, nanos(tick_times[next_tf]));
            assert_eq!(tf.transforms.len(), n);
            for (k, t) in tf.transforms.iter().enumerate() {
                assert_eq!((t.parent_frame_id.as_str(), t.child_frame_id.clone()), ("world", format!("uav{k}")));
                let row = by_uav[k][next_tf];
                assert_pose_is_row(&t.translation.unwrap(), &t.rotation.unwrap(), row, &format!("UAV {k} /tf"));
            }
            next_tf += 1;
        } else if let Some(k) = m.topic.strip_prefix("/uav").and_then(|r| r.strip_suffix("/metrics")) {
            let k: usize = k.parse()?;
            let row = by_uav[k][next_metrics[k]];
            next_metrics[k] += 1;
            assert_eq!(m.log_time, nanos(row.time));
            let v: serde_json::Value = serde_json::from_slice(&m.data)?;
            let text = std::str::from_utf8(&m.data)?;
            let get = |key: &str| json_number(text, key);
            let e = (row.state.x - row.setpoint).norm();
            assert!((get("position_error")? - e).abs() < 1e-12, "{v} vs |x - xd| = {e}");
            let (f, m) = (row.applied.thrust, row.applied.moment);
            assert_eq!([get("thrust")?, get("m1")?, get("m2")?, get("m3")?], [f, m.x, m.y, m.z]);
            let psi = get("attitude_error")?;
            assert!((-1e-12..=2.0).contains(&psi), "Ψ ∈ [0, 2] up to rounding: {v}");
            if next_metrics[k] == ticks as usize {
                assert_eq!(v["waits"].as_u64(), Some(s.uavs[k].waits as u64), "the last metrics hold the final waits");
            }
        }
    }
    assert_eq!(next, vec![ticks as usize; n], "one pose per row");

    // The room: one cube per obstacle cell, at the cells' centres, at t = 0.
    let room = messages.iter().find(|m| m.topic == "/room").unwrap();
    assert_eq!(room.log_time, 0);
    let room = SceneUpdate::decode(room.data.as_slice())?;
    let obstacles = room.entities.iter().find(|e| e.id == "obstacles").context("an obstacles entity")?;
    let drawn: BTreeSet<[i64; 3]> = obstacles
        .cubes
        .iter()
        .map(|c| {
            let p = c.pose.unwrap().position.unwrap();
            [p.x, p.y, p.z].map(|v| (v - 0.5).round() as i64)
        })
        .collect();
    let blocked: BTreeSet<[i64; 3]> =
        scenario.room.cells().filter(|&c| scenario.obstacles.is_blocked(c)).map(|c| c.0.map(i64::from)).collect();
    assert_eq!(obstacles.cubes.len(), blocked.len());
    assert_eq!(drawn, blocked);

    // The last scene: each UAV's body in its own frame, its goal, and the cells it flew,
    // which are the world's path of cells (the agent reports its last cell a tick after the
    // world sees it, so the last one may be missing when the run ends on that arrival).
    let last = messages.iter().rev().find(|m| m.topic == "/uavs").unwrap();
    let last = SceneUpdate::decode(last.data.as_slice())?;
    for (k, u) in s.uavs.iter().enumerate() {
        let body = last.entities.iter().find(|e| e.id == format!("uav{k}/body")).context("a body")?;
        assert!(body.frame_locked && body.frame_id == format!("uav{k}"));
        let sensing = last.entities.iter().find(|e| e.id == format!("uav{k}/sensing")).context("a sensing sphere")?;
        assert_eq!(sensing.spheres[0].size.unwrap().x, 2.0 * scenario.sensing.range);
        let goal = last.entities.iter().find(|e| e.id == format!("uav{k}/goal")).context("a goal")?;
        let g = goal.cubes[0].pose.unwrap().position.unwrap();
        assert_eq!([g.x, g.y, g.z], u.goal.0.map(|c| c as f64 + 0.5));
        let flown = last.entities.iter().find(|e| e.id == format!("uav{k}/flown")).context("flown cells")?;
        let cells: Vec<Cell> = flown
            .cubes
            .iter()
            .map(|c| {
                let p = c.pose.unwrap().position.unwrap();
                Cell::new((p.x - 0.5).round() as i32, (p.y - 0.5).round() as i32, (p.z - 0.5).round() as i32)
            })
            .collect();
        assert!(cells.len() + 1 >= u.path.len() && u.path.starts_with(&cells), "UAV {k}: {cells:?} vs {:?}", u.path);
    }
    Ok(())
}

#[test]
fn the_temporary_goal_and_the_plans_are_drawn() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("out");
    let file = scenario("goal_swap.toml");
    let s = run(&file, &out, &[])?;
    let bytes = std::fs::read(out.join(RECORDING_FILE))?;
    let scenes: Vec<(u64, SceneUpdate)> = read_messages(&bytes)?
        .into_iter()
        .filter(|m| m.topic == "/uavs")
        .map(|m| Ok((m.log_time, SceneUpdate::decode(m.data.as_slice())?)))
        .collect::<Result<_>>()?;
    let (k, u) =
        s.uavs.iter().enumerate().find(|(_, u)| u.temporary_goals >= 1).expect("goal_swap takes a temporary goal");
    let id = format!("uav{k}/temporary_goal");
    let shown: Vec<u64> =
        scenes.iter().filter(|(_, scene)| scene.entities.iter().any(|e| e.id == id)).map(|(t, _)| *t).collect();
    assert!(!shown.is_empty(), "UAV {k}'s temporary goal is never drawn");
    let (_, scene) = scenes.iter().find(|(t, _)| *t == shown[0]).unwrap();
    let temporary = scene.entities.iter().find(|e| e.id == id).unwrap();
    let p = temporary.cubes[0].pose.unwrap().position.unwrap();
    // goal + e1 (the paper's stalemate rule), drawn at the cell's centre.
    assert_eq!([p.x, p.y, p.z], [u.goal.0[0] as f64 + 1.5, u.goal.0[1] as f64 + 0.5, u.goal.0[2] as f64 + 0.5]);
    let last = &scenes.last().unwrap().1;
    assert!(last.deletions.iter().any(|d| d.id == id), "the temporary goal is gone once the goal is restored");
    // Some update shows a plan through neighbouring cells' centres.
    let plan = scenes
        .iter()
        .flat_map(|(_, scene)| scene.entities.iter())
        .find(|e| e.id.ends_with("/plan") && !e.lines.is_empty())
        .context("a plan is drawn")?;
    let points = &plan.lines[0].points;
    assert!(points.len() >= 2);
    for w in points.windows(2) {
        let d = (w[0].x - w[1].x).abs() + (w[0].y - w[1].y).abs() + (w[0].z - w[1].z).abs();
        assert!((d - 1.0).abs() < 1e-12, "plan steps are single cells: {points:?}");
    }
    Ok(())
}

#[test]
fn no_record_leaves_no_recording() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("out");
    run(&scenario("goal_swap.toml"), &out, &["--no-record"])?;
    assert!(out.join(TRAJECTORY_FILE).exists());
    assert!(!out.join(RECORDING_FILE).exists() && !out.join("run.mcap.partial").exists());
    Ok(())
}
