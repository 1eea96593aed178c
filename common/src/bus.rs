//! Zenoh session settings shared by the world and the agents, and the one telemetry init.
//!
//! Defaults favour explicit, predictable networking: multicast and gossip scouting are off,
//! the world listens on one endpoint as a router and agents connect to it as clients. A
//! zenoh JSON5 file passed with `--zenoh-config` is the base instead, so the same binaries
//! run across machines (agents connecting to the world or to zenoh routers); an explicit
//! `--endpoint` still overrides its listen/connect list.
//!
//! Secure mode ([`Secure`], module [`crate::secure`]) adds user/password authentication and
//! the world's access control on top of either base.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use zenoh::Config;

use crate::intent::UavId;
use crate::protocol::keys::RunId;
use crate::secure;

/// Where a process meets the bus.
#[derive(Debug, Clone, Default)]
pub struct BusOptions {
    /// A zenoh endpoint such as `tcp/127.0.0.1:7447`.
    pub endpoint: Option<String>,
    /// A zenoh JSON5 configuration file used as the base configuration.
    pub config_file: Option<PathBuf>,
    /// Further endpoints the world connects to (other worlds' or zenoh routers), so
    /// several runs or machines share one zenoh network.
    pub connect: Vec<String>,
    /// Secure mode: which credentials of a secure run's folder this process uses.
    pub secure: Option<Secure>,
    /// The zenoh lease: a peer that sends nothing (not even a keep-alive) for this long is
    /// dropped, and with it its liveliness tokens. Zenoh's default is 10 s.
    pub lease: Option<Duration>,
}

/// The shortest lease accepted: zenoh sends four keep-alives per lease, so a shorter one
/// would drop peers that are merely busy for a few milliseconds.
pub const MIN_LEASE: Duration = Duration::from_millis(200);

/// A process's part in a secure run (see [`crate::secure`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Secure {
    /// The world: it accepts only the logins of the folder's dictionary and enforces the
    /// access control of the folder's run.
    World(PathBuf),
    /// The agent flying UAV `id`: it logs in with its own credentials from the folder.
    Agent { dir: PathBuf, id: UavId },
}

/// The endpoint used when none is given.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

fn base(opts: &BusOptions) -> Result<(Config, bool)> {
    match &opts.config_file {
        Some(path) => {
            let config = Config::from_file(path)
                .map_err(|e| anyhow::anyhow!("{e}"))
                .with_context(|| format!("reading zenoh config {}", path.display()))?;
            Ok((config, true))
        }
        None => {
            let mut config = Config::default();
            set(&mut config, "scouting/multicast/enabled", "false")?;
            set(&mut config, "scouting/gossip/enabled", "false")?;
            // With scouting off there is nobody to wait for: zenoh's default 500 ms scouting
            // delay would only make `open` slow.
            set(&mut config, "scouting/delay", "0")?;
            Ok((config, false))
        }
    }
}

/// Parses a `--lease SECONDS` argument (at least [`MIN_LEASE`]).
pub fn parse_lease(s: &str) -> std::result::Result<Duration, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number of seconds"))?;
    let min = MIN_LEASE.as_secs_f64();
    if v.is_finite() && v >= min {
        Ok(Duration::from_secs_f64(v))
    } else {
        Err(format!("{s} s is not a usable lease: give at least {min} s"))
    }
}

/// The lease and its keep-alive rate, on top of either base.
fn set_lease(config: &mut Config, lease: Option<Duration>) -> Result<()> {
    if let Some(lease) = lease {
        anyhow::ensure!(
            lease >= MIN_LEASE,
            "--lease {:.3} s is too short: use at least {:.1} s (a peer is dropped after a lease without traffic)",
            lease.as_secs_f64(),
            MIN_LEASE.as_secs_f64()
        );
        set(config, "transport/link/tx/lease", &lease.as_millis().to_string())?;
        set(config, "transport/link/tx/keep_alive", "4")?;
    }
    Ok(())
}

fn set(config: &mut Config, key: &str, json5: &str) -> Result<()> {
    config.insert_json5(key, json5).map_err(|e| anyhow::anyhow!("zenoh config `{key}` = {json5}: {e}"))
}

fn endpoint_list(endpoint: &str) -> Result<String> {
    anyhow::ensure!(
        endpoint.contains('/') && !endpoint.contains('"'),
        "endpoint {endpoint:?} is not a zenoh locator such as tcp/127.0.0.1:7447"
    );
    Ok(format!("[\"{endpoint}\"]"))
}

/// The world's session: a router listening on the endpoint.
pub fn world_config(opts: &BusOptions) -> Result<Config> {
    let (mut config, from_file) = base(opts)?;
    set_lease(&mut config, opts.lease)?;
    if !from_file {
        set(&mut config, "mode", "\"router\"")?;
    }
    if let Some(endpoint) = opts.endpoint.as_deref().or((!from_file).then_some(DEFAULT_ENDPOINT)) {
        set(&mut config, "listen/endpoints", &endpoint_list(endpoint)?)?;
    }
    if !opts.connect.is_empty() {
        let list: Vec<String> = opts.connect.iter().map(|e| endpoint_list(e)).collect::<Result<_>>()?;
        let joined = list.iter().map(|l| l.trim_matches(['[', ']'])).collect::<Vec<_>>().join(",");
        set(&mut config, "connect/endpoints", &format!("[{joined}]"))?;
    }
    // A configuration file shared with the agents lists the world's own endpoint under
    // `connect`; the world does not connect to itself.
    let endpoints = |key: &str| -> Vec<String> {
        config.get_json(key).ok().and_then(|j| serde_json::from_str::<Vec<String>>(&j).ok()).unwrap_or_default()
    };
    let listen = endpoints("listen/endpoints");
    let connect = endpoints("connect/endpoints");
    if connect.iter().any(|c| listen.contains(c)) {
        let kept: Vec<String> = connect.into_iter().filter(|c| !listen.contains(c)).collect();
        set(&mut config, "connect/endpoints", &serde_json::to_string(&kept)?)?;
    }
    match &opts.secure {
        None => {}
        Some(Secure::World(dir)) => {
            let manifest = secure::load_manifest(dir)?;
            let run = RunId::new(&manifest.run).map_err(anyhow::Error::msg).context("the credentials' run id")?;
            let dictionary = dir.join(secure::DICTIONARY_FILE);
            // Zenoh reads the dictionary when the session opens, from wherever the process runs.
            let dictionary = std::fs::canonicalize(&dictionary)
                .with_context(|| format!("reading the login dictionary {}", dictionary.display()))?;
            let dictionary = dictionary.to_str().context("the dictionary's path is not UTF-8")?;
            set(&mut config, "transport/auth/usrpwd/dictionary_file", &serde_json::to_string(dictionary)?)?;
            let acl = serde_json::to_string(&secure::access_control(&run, manifest.uavs))?;
            set(&mut config, "access_control", &acl)?;
        }
        Some(Secure::Agent { id, .. }) => bail!("agent {id}'s credentials given to the world's session"),
    }
    Ok(config)
}

/// An agent's session: a client connecting to the endpoint, retrying for `connect_timeout`
/// so that agents may start before the world.
pub fn agent_config(opts: &BusOptions, connect_timeout: Duration) -> Result<Config> {
    let (mut config, from_file) = base(opts)?;
    set_lease(&mut config, opts.lease)?;
    // An agent is a client even when it shares a configuration file with its world: it must
    // not run as a router or listen on the world's port.
    set(&mut config, "mode", "\"client\"")?;
    set(&mut config, "listen/endpoints", "[]")?;
    if let Some(endpoint) = opts.endpoint.as_deref().or((!from_file).then_some(DEFAULT_ENDPOINT)) {
        set(&mut config, "connect/endpoints", &endpoint_list(endpoint)?)?;
    }
    set(&mut config, "connect/timeout_ms", &connect_timeout.as_millis().to_string())?;
    // An agent started together with its world retries quickly: the default first retry
    // after 1 s would dominate a run's start-up.
    set(&mut config, "connect/retry", "{ period_init_ms: 50, period_max_ms: 1000, period_increase_factor: 2 }")?;
    match &opts.secure {
        None => {}
        Some(Secure::Agent { dir, id }) => {
            let login = secure::load_login(dir, *id)?;
            set(&mut config, "transport/auth/usrpwd/user", &serde_json::to_string(&login.user)?)?;
            set(&mut config, "transport/auth/usrpwd/password", &serde_json::to_string(&login.password)?)?;
        }
        Some(Secure::World(dir)) => bail!("the world's credentials folder {} given to an agent", dir.display()),
    }
    Ok(config)
}

/// The environment variable zenoh reads its runtime threads from, once, at its first use
/// in a process (a RON string, see the `zenoh-runtime` crate).
pub const ZENOH_RUNTIME_ENV: &str = "ZENOH_RUNTIME";

/// Zenoh's runtime threads for a process whose zenoh work is one message at a time, as an
/// agent's is (one session, one link, a reply per observation): all five of zenoh's
/// runtimes handed over to one with a single worker thread, instead of six worker threads
/// across five runtimes. An observation's delivery, its command and the command's send then
/// run on one thread, without waking another in between: with 20 to 100 agent processes on
/// two cores, that takes a third off an agent's CPU time per tick and shortens the lockstep
/// tick (docs/measured.md). Messages and their order are unchanged.
pub const SINGLE_THREAD_ZENOH_RUNTIME: &str =
    "(app: (worker_threads: 1), acc: (handover: app), tx: (handover: app), rx: (handover: app), net: (handover: app))";

/// Runs this process's zenoh on [`SINGLE_THREAD_ZENOH_RUNTIME`], unless `ZENOH_RUNTIME` is
/// set already (the user's choice wins). Call it before the process's first zenoh call:
/// zenoh reads the variable once; afterwards this changes nothing.
pub fn use_single_thread_zenoh_runtime() {
    if std::env::var_os(ZENOH_RUNTIME_ENV).is_none() {
        std::env::set_var(ZENOH_RUNTIME_ENV, SINGLE_THREAD_ZENOH_RUNTIME);
    }
}

/// A publisher for one UAV's messages of a tick (observations, commands): real-time priority,
/// express (not batched), and dropped rather than blocked when a link is congested, so a
/// subscriber that stops reading (a stuck monitor, a debugger on `swarm/<run>/**`) loses its
/// own samples and cannot stall the clock. A lost observation is published again while its
/// tick waits, and the agent answers a repeated tick with the same command, so lockstep stays
/// reproducible.
pub async fn tick_publisher(session: &zenoh::Session, key: String) -> Result<zenoh::pubsub::Publisher<'static>> {
    session
        .declare_publisher(key)
        .congestion_control(zenoh::qos::CongestionControl::Drop)
        .priority(zenoh::qos::Priority::RealTime)
        .express(true)
        .await
        .map_err(anyhow::Error::from_boxed)
}

/// Completes on SIGINT or SIGTERM: the shutdown signal the world and agent processes hand to
/// their run loops.
pub async fn shutdown_signal() {
    #[cfg(unix)]
    {
        let mut term =
            tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).expect("SIGTERM handler");
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = term.recv() => {}
        }
    }
    #[cfg(not(unix))]
    let _ = tokio::signal::ctrl_c().await;
}

/// Opens a session, with the endpoint in the error when it fails.
pub async fn open(config: Config, what: &str) -> Result<zenoh::Session> {
    zenoh::open(config)
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| format!("opening the {what}'s zenoh session"))
}

/// Logs to stderr; `RUST_LOG` overrides the default of `info` for this project and `warn`
/// for zenoh.
pub fn init_tracing() {
    use tracing_subscriber::EnvFilter;
    let filter =
        EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info,zenoh=warn,zenoh_transport=warn"));
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(ansi)
        .with_target(false)
        .try_init();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_listen_and_connect_on_the_default_endpoint_with_scouting_off() {
        let world = world_config(&BusOptions::default()).unwrap();
        assert_eq!(world.get_json("mode").unwrap(), "\"router\"");
        assert!(world.get_json("listen/endpoints").unwrap().contains("127.0.0.1:7447"));
        assert_eq!(world.get_json("scouting/multicast/enabled").unwrap(), "false");
        let agent = agent_config(&BusOptions::default(), Duration::from_secs(3)).unwrap();
        assert_eq!(agent.get_json("mode").unwrap(), "\"client\"");
        assert_eq!(agent.get_json("connect/timeout_ms").unwrap(), "3000");
        let opts =
            BusOptions { connect: vec!["tcp/127.0.0.1:1".into(), "tcp/127.0.0.1:2".into()], ..BusOptions::default() };
        let world = world_config(&opts).unwrap();
        let connect = world.get_json("connect/endpoints").unwrap();
        assert!(connect.contains("127.0.0.1:1") && connect.contains("127.0.0.1:2"), "{connect}");
        let opts = BusOptions {
            endpoint: Some("tcp/127.0.0.1:3".into()),
            connect: vec!["tcp/127.0.0.1:3".into()],
            ..BusOptions::default()
        };
        let connect = world_config(&opts).unwrap().get_json("connect/endpoints").unwrap();
        assert!(!connect.contains("127.0.0.1:3"), "the world does not connect to itself: {connect}");
    }

    #[test]
    fn secure_mode_adds_the_dictionary_and_access_control_to_the_world_and_a_login_to_the_agent() {
        let dir = std::env::temp_dir().join(format!("swarm-bus-secure-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let run = RunId::new("sec").unwrap();
        secure::generate(&dir, &run, 2, secure::Existing::Keep).unwrap();
        let world =
            world_config(&BusOptions { secure: Some(Secure::World(dir.clone())), ..BusOptions::default() }).unwrap();
        assert!(world.get_json("transport/auth/usrpwd/dictionary_file").unwrap().contains("dictionary.txt"));
        assert_eq!(world.get_json("access_control/enabled").unwrap(), "true");
        assert!(world.get_json("access_control/rules").unwrap().contains("swarm/sec/uav/1/cmd"));
        let opts = BusOptions { secure: Some(Secure::Agent { dir: dir.clone(), id: 1 }), ..BusOptions::default() };
        let agent = agent_config(&opts, Duration::from_secs(1)).unwrap();
        assert_eq!(agent.get_json("transport/auth/usrpwd/user").unwrap(), "\"agent1\"");
        let password = secure::load_login(&dir, 1).unwrap().password;
        assert_eq!(agent.get_json("transport/auth/usrpwd/password").unwrap(), format!("\"{password}\""));
        assert!(world_config(&opts).is_err(), "an agent's login is not the world's");
        let plain = world_config(&BusOptions::default()).unwrap();
        assert_eq!(plain.get_json("access_control/enabled").unwrap(), "false", "the default has no access control");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_lease_sets_zenohs_lease_and_keep_alive_and_a_too_short_one_is_refused() {
        let opts = BusOptions { lease: Some(Duration::from_millis(1500)), ..BusOptions::default() };
        for config in [world_config(&opts).unwrap(), agent_config(&opts, Duration::from_secs(1)).unwrap()] {
            assert_eq!(config.get_json("transport/link/tx/lease").unwrap(), "1500");
            assert_eq!(config.get_json("transport/link/tx/keep_alive").unwrap(), "4");
        }
        let default = world_config(&BusOptions::default()).unwrap();
        assert_eq!(default.get_json("transport/link/tx/lease").unwrap(), "10000", "zenoh's default without --lease");
        let opts = BusOptions { lease: Some(Duration::from_millis(50)), ..BusOptions::default() };
        let err = agent_config(&opts, Duration::from_secs(1)).unwrap_err().to_string();
        assert!(err.contains("--lease 0.050 s is too short"), "{err}");
    }

    #[test]
    fn a_malformed_endpoint_is_refused_with_an_example() {
        let opts = BusOptions { endpoint: Some("127.0.0.1".into()), ..BusOptions::default() };
        let err = world_config(&opts).unwrap_err().to_string();
        assert!(err.contains("tcp/127.0.0.1:7447"), "{err}");
        let opts = BusOptions { config_file: Some("/nonexistent/z.json5".into()), ..BusOptions::default() };
        let err = format!("{:#}", world_config(&opts).unwrap_err());
        assert!(err.contains("/nonexistent/z.json5"), "{err}");
    }
}
