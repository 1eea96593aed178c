//! The runtime's contracts on the bus: id assignment, protocol versions, run isolation.

use std::time::Duration;

use anyhow::{Context, Result};
use swarm_common::run_folder::{SUMMARY_FILE, TRAJECTORY_FILE};
use swarm_common::summary::Status;
use swarm_tests::{agent_process, launch, processes_mentioning, run_id, scenario, summary, world_process, Guard};
use zenoh::Wait;

const TIMEOUT: Duration = Duration::from_secs(120);

#[test]
fn agents_without_an_id_are_each_given_a_different_uav() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let run = run_id("join");
    let crossing = scenario("crossing.toml");
    let (w, endpoint) = world_process(&run, &crossing, dir.path(), &[])?;
    let agents: Vec<Guard> = (0..4).map(|_| agent_process(&run, &endpoint, &[])).collect::<Result<_>>()?;
    let out = w.wait(TIMEOUT)?;
    let mut ids = Vec::new();
    for a in agents {
        let out = a.wait(Duration::from_secs(10))?;
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        let log = String::from_utf8_lossy(&out.stderr).to_string();
        let line = log.lines().find(|l| l.contains("joined run")).expect("the agent logs its UAV").to_owned();
        let id: u32 = line.split("uav=").nth(1).and_then(|r| r.split_whitespace().next()).unwrap().parse()?;
        ids.push(id);
    }
    ids.sort();
    assert_eq!(ids, vec![0, 1, 2, 3], "each agent flew a different UAV");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(summary(dir.path())?.status, Status::Success);
    assert!(processes_mentioning(&run).is_empty());
    Ok(())
}

#[test]
fn an_agent_of_another_protocol_version_is_refused_with_a_message_that_says_so() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let run = run_id("version");
    let goal_swap = scenario("goal_swap.toml");
    let (_w, endpoint) = world_process(&run, &goal_swap, dir.path(), &["--join-timeout", "30"])?;
    let out = agent_process(&run, &endpoint, &["--protocol-version", "99"])?.wait(TIMEOUT)?;
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("protocol version 99"), "{err}");
    assert!(!dir.path().join(SUMMARY_FILE).exists(), "no run started");
    Ok(())
}

/// A zenoh router opened in this process as `launch router` opens its own (the world's
/// configuration, in router mode), on a port it binds itself, and the endpoint it listens on.
/// (`launch router` does not report the port it got, so it cannot be started on port 0.)
fn router() -> Result<(zenoh::Session, String)> {
    let opts = swarm_common::bus::BusOptions { endpoint: Some("tcp/127.0.0.1:0".into()), ..Default::default() };
    let session = zenoh::open(swarm_common::bus::world_config(&opts)?).wait().map_err(|e| anyhow::anyhow!("{e}"))?;
    let locators: Vec<String> = session.info().locators().wait().iter().map(|l| l.to_string()).collect();
    let endpoint = locators
        .iter()
        .find(|l| l.starts_with("tcp/127.0.0.1:"))
        .with_context(|| format!("the router listens on {locators:?}"))?
        .clone();
    Ok((session, endpoint))
}

#[test]
fn two_runs_on_one_zenoh_network_do_not_disturb_each_other() -> Result<()> {
    // Reference: each scenario alone.
    let dir = tempfile::tempdir()?;
    let (solo_a, solo_b) = (dir.path().join("solo-a"), dir.path().join("solo-b"));
    let (crossing, gap) = (scenario("crossing.toml"), scenario("narrow_gap.toml"));
    for (s, out) in [(&crossing, &solo_a), (&gap, &solo_b)] {
        let o = launch(&["run", s.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"], TIMEOUT)?;
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    }
    // Together: both worlds and every agent meet on one zenoh router.
    let (run_a, run_b) = (run_id("share-a"), run_id("share-b"));
    let (_router, router_ep) = router()?;
    let (out_a, out_b) = (dir.path().join("a"), dir.path().join("b"));
    let (wa, _) = world_process(&run_a, &crossing, &out_a, &["--connect", &router_ep])?;
    let (wb, _) = world_process(&run_b, &gap, &out_b, &["--connect", &router_ep])?;
    let mut agents = Vec::new();
    for _ in 0..4 {
        agents.push(agent_process(&run_a, &router_ep, &[])?);
    }
    for _ in 0..2 {
        agents.push(agent_process(&run_b, &router_ep, &[])?);
    }
    let (oa, ob) = (wa.wait(TIMEOUT)?, wb.wait(TIMEOUT)?);
    assert_eq!(oa.status.code(), Some(0), "{}", String::from_utf8_lossy(&oa.stderr));
    assert_eq!(ob.status.code(), Some(0), "{}", String::from_utf8_lossy(&ob.stderr));
    for (solo, shared) in [(&solo_a, &out_a), (&solo_b, &out_b)] {
        let same = std::fs::read(solo.join(TRAJECTORY_FILE))? == std::fs::read(shared.join(TRAJECTORY_FILE))?;
        assert!(same, "{} differs from the run alone", shared.display());
    }
    drop(agents);
    Ok(())
}

/// A loopback endpoint only a zenoh config file names: an address of 127.0.0.0/8 other than
/// 127.0.0.1 (where every other test's world listens) and a port outside the kernel's
/// ephemeral range (which port-0 binds and outgoing connections draw from), so nothing else
/// holds it and no process defaults to it.
fn endpoint_only_a_config_names() -> String {
    let pid = std::process::id();
    format!("tcp/127.{}.{}.{}:17447", 1 + (pid >> 16) % 254, (pid >> 8) % 256, 1 + pid % 254)
}

/// The file carries the only endpoint of the run: had the world ignored it, it would listen
/// on the default 127.0.0.1:7447 (which `launch` reports) and the agents would find nobody
/// at the file's endpoint; had the agents ignored it, they would connect to the default
/// endpoint, where nobody listens, and never join.
#[test]
fn a_zenoh_config_file_is_passed_through_to_the_world_and_the_agents() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let endpoint = endpoint_only_a_config_names();
    assert_ne!(endpoint, swarm_common::bus::DEFAULT_ENDPOINT);
    // One file for every process: the world listens on the endpoint, the agents connect to it.
    let config = dir.path().join("zenoh.json5");
    std::fs::write(
        &config,
        format!(
            "{{ mode: \"router\", listen: {{ endpoints: [\"{endpoint}\"] }}, connect: {{ endpoints: [\"{endpoint}\"] }},\n  \
             scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }}, delay: 0 }} }}\n"
        ),
    )?;
    let out = dir.path().join("out");
    let goal_swap = scenario("goal_swap.toml");
    let args = [
        "run",
        goal_swap.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--zenoh-config",
        config.to_str().unwrap(),
    ];
    let o = launch(&args, TIMEOUT)?;
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert_eq!(summary(&out)?.status, Status::Success);
    let listening =
        err.lines().find(|l| l.contains("world listening on")).expect("launch says where the world listens");
    assert!(listening.contains(&format!("world listening on {endpoint};")), "the world ignored the file: {listening}");
    let world_log = std::fs::read_to_string(out.join("logs/world.log"))?;
    assert!(!world_log.contains("CONNECTION_TO_SELF"), "the world tried to connect to itself:\n{world_log}");
    Ok(())
}
