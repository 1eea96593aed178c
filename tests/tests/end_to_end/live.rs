//! `launch run … --realtime --live ADDR`: a plain WebSocket client speaking the Foxglove
//! WebSocket protocol (foxglove.websocket.v1, now named foxglove.sdk.v1) connects while the
//! swarm flies, gets the server's info and channel advertisement, subscribes, and receives
//! poses that are the run's own trajectory.

use std::collections::BTreeMap;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use anyhow::{bail, ensure, Context, Result};
use foxglove::messages::{PoseInFrame, SceneUpdate};
use foxglove::Decode;
use serde_json::{json, Value};
use swarm_common::run_folder::RECORDING_FILE;
use swarm_common::summary::Status;
use swarm_tests::{processes_mentioning, run_id, scenario, summary, trajectory, Guard};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

/// Connects to the live view, retrying until its server answers.
fn connect(port: u16, deadline: Instant) -> Result<WebSocket<TcpStream>> {
    loop {
        match handshake(port) {
            Ok(ws) => return Ok(ws),
            Err(_) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => return Err(e.context(format!("the live view on port {port} never answered"))),
        }
    }
}

fn handshake(port: u16) -> Result<WebSocket<TcpStream>> {
    let addr = std::net::SocketAddr::from(([127, 0, 0, 1], port));
    let stream = TcpStream::connect_timeout(&addr, Duration::from_millis(500))?;
    stream.set_read_timeout(Some(Duration::from_millis(500)))?;
    let mut request = format!("ws://127.0.0.1:{port}").into_client_request()?;
    // Offered as the Foxglove app does: the protocol's old name and its current one (the
    // same protocol, renamed; the SDK's server speaks only the current name).
    request.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.websocket.v1, foxglove.sdk.v1".parse()?);
    let (ws, response) = tungstenite::client(request, stream).context("WebSocket handshake")?;
    let protocol = response.headers().get("Sec-WebSocket-Protocol").map(|v| v.to_str().unwrap_or(""));
    ensure!(protocol == Some("foxglove.sdk.v1"), "server chose subprotocol {protocol:?}");
    Ok(ws)
}

/// The next message, or an error once `deadline` has passed.
fn next(ws: &mut WebSocket<TcpStream>, deadline: Instant) -> Result<Message> {
    loop {
        ensure!(Instant::now() < deadline, "timed out waiting for the live view");
        match ws.read() {
            Ok(m) => return Ok(m),
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(e) => return Err(e.into()),
        }
    }
}

fn little_u32(b: &[u8]) -> u32 {
    u32::from_le_bytes(b[..4].try_into().unwrap())
}

fn little_u64(b: &[u8]) -> u64 {
    u64::from_le_bytes(b[..8].try_into().unwrap())
}

#[test]
fn the_live_view_advertises_the_channels_and_streams_the_trajectory() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("out");
    let file = scenario("crossing.toml");
    let run_id = run_id("live");
    let mut run = Guard::launch(
        "launch run --live",
        &[
            "run",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--run-id",
            &run_id,
            "--realtime",
            "--live",
            "127.0.0.1:0",
            "--quiet",
        ],
    )?;
    // Port 0: the live view binds a free port and launch reports it.
    let line = run.wait_for_stderr_line(|l| l.starts_with("live view on ws://"), Duration::from_secs(60))?;
    let port: u16 = line
        .strip_prefix("live view on ws://127.0.0.1:")
        .and_then(|rest| rest.split(':').next())
        .and_then(|p| p.parse().ok())
        .with_context(|| format!("no port in {line:?}"))?;
    assert_ne!(port, 0, "the reported port is the real one");
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut ws = match connect(port, deadline) {
        Ok(ws) => ws,
        Err(e) => {
            let ended = run.wait(Duration::from_secs(1));
            let stderr =
                ended.map(|o| String::from_utf8_lossy(&o.stderr).into_owned()).unwrap_or_else(|e| e.to_string());
            bail!("{e:#}; launch: {stderr}");
        }
    };

    // serverInfo first, then the advertisement of every channel (in one or more messages).
    let Message::Text(text) = next(&mut ws, deadline)? else { bail!("the first message is not text") };
    let info: Value = serde_json::from_str(&text)?;
    assert_eq!(info["op"], "serverInfo", "{info}");
    assert!(info["capabilities"].as_array().is_some_and(|c| c.contains(&json!("time"))), "{info}");
    let n = 4;
    let mut channels: BTreeMap<String, (u64, String, String)> = BTreeMap::new();
    while !(0..n).all(|k| channels.contains_key(&format!("/uav{k}/pose"))) || !channels.contains_key("/room") {
        if let Message::Text(text) = next(&mut ws, deadline)? {
            let m: Value = serde_json::from_str(&text)?;
            if m["op"] == "advertise" {
                for c in m["channels"].as_array().context("advertise lists channels")? {
                    let topic = c["topic"].as_str().context("topic")?.to_owned();
                    let schema = c["schemaName"].as_str().unwrap_or_default().to_owned();
                    let encoding = c["encoding"].as_str().unwrap_or_default().to_owned();
                    channels.insert(topic, (c["id"].as_u64().context("channel id")?, schema, encoding));
                }
            }
        }
    }
    for k in 0..n {
        let (_, schema, encoding) = &channels[&format!("/uav{k}/pose")];
        assert_eq!((schema.as_str(), encoding.as_str()), ("foxglove.PoseInFrame", "protobuf"));
    }
    assert_eq!(channels["/tf"].1, "foxglove.FrameTransforms");
    assert_eq!(channels["/uavs"].1, "foxglove.SceneUpdate");
    assert_eq!(channels["/uav0/metrics"].2, "json");

    // Subscribe to UAV 0's pose and to the room, which was sent before this client came:
    // a late subscriber is sent it on subscription.
    let subscribe = json!({"op": "subscribe", "subscriptions": [
        {"id": 1, "channelId": channels["/uav0/pose"].0},
        {"id": 2, "channelId": channels["/room"].0},
    ]});
    ws.send(Message::text(subscribe.to_string()))?;
    let mut poses: Vec<(u64, PoseInFrame)> = Vec::new();
    let mut room = None;
    let mut server_time = None;
    while poses.len() < 3 || room.is_none() {
        if let Message::Binary(data) = next(&mut ws, deadline)? {
            match data.first() {
                // Message data: subscription id, log time [ns], payload.
                Some(0x01) => {
                    let (subscription, log_time, payload) =
                        (little_u32(&data[1..]), little_u64(&data[5..]), &data[13..]);
                    match subscription {
                        1 => poses.push((log_time, PoseInFrame::decode(payload)?)),
                        2 => room = Some(SceneUpdate::decode(payload)?),
                        other => bail!("data for a subscription never made: {other}"),
                    }
                }
                // Time: the simulated clock.
                Some(0x02) => server_time = Some(little_u64(&data[1..])),
                _ => {}
            }
        }
    }
    let room = room.unwrap();
    assert!(room.entities.iter().any(|e| e.id == "room"), "the room arrives on subscription");
    assert!(server_time.is_some(), "the server publishes its (simulated) time");
    drop(ws);

    // Stop the run; the poses received are rows of its trajectory.
    // SAFETY: kill(2) on the pid of a child this test started.
    unsafe { libc::kill(run.child.id() as libc::pid_t, libc::SIGINT) };
    let output = run.wait(Duration::from_secs(20))?;
    assert_eq!(output.status.code(), Some(1), "{}", String::from_utf8_lossy(&output.stderr));
    assert_eq!(summary(&out)?.status, Status::Aborted);
    let rows = trajectory(&out)?;
    for (log_time, pose) in &poses {
        assert_eq!(pose.timestamp.unwrap().total_nanos(), *log_time);
        assert_eq!(pose.frame_id, "world");
        let row = rows
            .iter()
            .find(|r| r.id == 0 && (r.time * 1e9).round() as u64 == *log_time)
            .with_context(|| format!("no trajectory row of UAV 0 at {log_time} ns"))?;
        let p = pose.pose.unwrap().position.unwrap();
        assert_eq!(nalgebra::Vector3::new(p.x, p.y, p.z), row.state.x);
    }
    assert!(out.join(RECORDING_FILE).exists(), "an interrupted run still closes its recording");
    assert!(processes_mentioning(&run_id).is_empty(), "a child outlived launch");
    Ok(())
}
