//! Zenoh session settings shared by the world and the agents, and the one telemetry init.
//!
//! Defaults favour explicit, predictable networking: multicast and gossip scouting are off,
//! the world listens on one endpoint as a router and agents connect to it as clients. A
//! zenoh JSON5 file passed with `--zenoh-config` is the base instead, so the same binaries
//! run across machines (agents connecting to the world or to zenoh routers); an explicit
//! `--endpoint` still overrides its listen/connect list.
//!
//! Secure mode ([`Secure`], module [`crate::secure`]) adds mutual TLS with the run's own
//! certificates, user/password authentication and the world's access control on top of
//! either base, and refuses any endpoint that is not encrypted: QUIC (`quic/`, the default)
//! or TLS over TCP (`tls/`, on request; see [`TLS_LINK_DEFECT`]).
//!
//! In both modes the world's session lets in from any one client only messages of the sizes
//! an honest agent sends ([`Door`], docs/faults.md "Floods"): zenoh drops anything larger
//! before the world sees it.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use zenoh::Config;

use crate::intent::UavId;
use crate::protocol::keys::RunId;
use crate::protocol::limits;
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
/// The endpoint used in secure mode when none is given: QUIC, whose links keep sending and
/// receiving apart (see [`TLS_LINK_DEFECT`]).
pub const DEFAULT_SECURE_ENDPOINT: &str = "quic/127.0.0.1:7447";

/// The locator prefixes secure mode accepts: both carry TLS 1.3 with the run's certificates.
pub const ENCRYPTED_PROTOCOLS: [&str; 2] = ["quic/", "tls/"];

/// True for an endpoint secure mode accepts (one of [`ENCRYPTED_PROTOCOLS`]).
pub fn is_encrypted(endpoint: &str) -> bool {
    ENCRYPTED_PROTOCOLS.iter().any(|p| endpoint.starts_with(p))
}

/// Why secure mode defaults to QUIC, said where a user chooses `tls/` anyway.
pub const TLS_LINK_DEFECT: &str = "zenoh 1.10's tls/ link reads and writes one TLS stream from two tasks \
     (eclipse-zenoh/zenoh#2557): a client that publishes large messages while it reads can make the process abort; \
     quic/ (the default) does not share its stream and is not affected";

impl BusOptions {
    fn default_endpoint(&self) -> &'static str {
        if self.secure.is_some() {
            DEFAULT_SECURE_ENDPOINT
        } else {
            DEFAULT_ENDPOINT
        }
    }
}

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

/// A list of endpoints in the configuration; empty when there is none.
fn endpoints(config: &Config, key: &str) -> Vec<String> {
    config.get_json(key).ok().and_then(|j| serde_json::from_str::<Vec<String>>(&j).ok()).unwrap_or_default()
}

/// Refuses, in secure mode, any endpoint under `key` that is not encrypted (or a list that
/// cannot be read back, such as one per mode), so that nothing of a secure run travels in the
/// clear; warns of [`TLS_LINK_DEFECT`] for a `tls/` one.
fn only_encrypted(config: &Config, key: &str, example: &str) -> Result<()> {
    let json = config.get_json(key).map_err(|e| anyhow::anyhow!("zenoh config `{key}`: {e}"))?;
    let list: Vec<String> = serde_json::from_str(&json).map_err(|_| {
        anyhow::anyhow!(
            "secure mode cannot check zenoh config `{key}` = {json}: give it as a list of quic/ (or tls/) endpoints"
        )
    })?;
    anyhow::ensure!(!list.is_empty(), "secure mode needs an encrypted endpoint: give {example}");
    if let Some(plain) = list.iter().find(|e| !is_encrypted(e)) {
        bail!("secure mode runs over QUIC or TLS only, and {plain} is neither: give {example}");
    }
    if let Some(tls) = list.iter().find(|e| e.starts_with("tls/")) {
        tracing::warn!("{tls}: {TLS_LINK_DEFECT}");
    }
    Ok(())
}

/// Sets `key` to the absolute path of `path`, which must exist: zenoh reads it when the
/// session opens, from wherever the process runs.
fn set_path(config: &mut Config, key: &str, path: &std::path::Path, what: &str) -> Result<()> {
    let absolute = secure::required_file(path, what)?;
    let absolute = absolute.to_str().with_context(|| format!("the path of {what} is not UTF-8"))?;
    set(config, key, &serde_json::to_string(absolute)?)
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
    if let Some(endpoint) = opts.endpoint.as_deref().or((!from_file).then_some(opts.default_endpoint())) {
        set(&mut config, "listen/endpoints", &endpoint_list(endpoint)?)?;
    }
    if !opts.connect.is_empty() {
        let list: Vec<String> = opts.connect.iter().map(|e| endpoint_list(e)).collect::<Result<_>>()?;
        let joined = list.iter().map(|l| l.trim_matches(['[', ']'])).collect::<Vec<_>>().join(",");
        set(&mut config, "connect/endpoints", &format!("[{joined}]"))?;
    }
    // A configuration file shared with the agents lists the world's own endpoint under
    // `connect`; the world does not connect to itself.
    let listen = endpoints(&config, "listen/endpoints");
    let connect = endpoints(&config, "connect/endpoints");
    if connect.iter().any(|c| listen.contains(c)) {
        let kept: Vec<String> = connect.into_iter().filter(|c| !listen.contains(c)).collect();
        set(&mut config, "connect/endpoints", &serde_json::to_string(&kept)?)?;
    }
    match &opts.secure {
        None => {}
        Some(Secure::World(dir)) => {
            let manifest = secure::load_manifest(dir)?;
            let run = RunId::new(&manifest.run).map_err(anyhow::Error::msg).context("the credentials' run id")?;
            for (key, file, what) in [
                ("transport/auth/usrpwd/dictionary_file", secure::DICTIONARY_FILE, "the login dictionary"),
                ("transport/link/tls/root_ca_certificate", secure::CA_FILE, "the run's authority"),
                ("transport/link/tls/listen_certificate", secure::WORLD_CERT_FILE, "the world's certificate"),
                ("transport/link/tls/listen_private_key", secure::WORLD_KEY_FILE, "the world's key"),
            ] {
                set_path(&mut config, key, &dir.join(file), what)?;
            }
            set(&mut config, "transport/link/tls/enable_mtls", "true")?;
            let acl = serde_json::to_string(&secure::access_control(&run, manifest.uavs))?;
            set(&mut config, "access_control", &acl)?;
            only_encrypted(&config, "listen/endpoints", "--endpoint quic/0.0.0.0:7447")?;
            anyhow::ensure!(
                endpoints(&config, "connect/endpoints").is_empty(),
                "secure mode does not connect the world to other routers (--connect, or connect/endpoints of \
                 --zenoh-config): the run's traffic would leave its encrypted links and access control; let the \
                 agents connect to the world itself"
            );
        }
        Some(Secure::Agent { id, .. }) => bail!("agent {id}'s credentials given to the world's session"),
    }
    Ok(config)
}

/// What the world's session lets in from any one client, in every mode: per key, messages
/// no larger than an honest peer of the run sends ([`limits`]), checked by zenoh's low-pass
/// filter on every link before routing, so an oversized message never reaches the world's
/// subscribers (nor, through the world's router, an agent); and a reassembly limit, so zenoh
/// drops a message fragmented past the largest of them while its fragments arrive, without
/// assembling it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Door {
    /// The run whose keys are guarded.
    pub run: RunId,
    /// The largest message an agent publishes on its command key [bytes].
    pub command_bytes: usize,
    /// The largest join request [bytes].
    pub join_bytes: usize,
}

/// What zenoh adds around a message's payload when it fragments it (key expression, message
/// and fragment headers), well above what it needs for this project's keys [bytes].
pub const FRAGMENT_OVERHEAD: usize = 4096;

impl Door {
    /// The door of run `run` in a room of `room_size` cells.
    pub fn for_room(run: RunId, room_size: [u32; 3]) -> Self {
        Self { run, command_bytes: limits::max_agent_message_bytes(room_size), join_bytes: limits::max_hello_bytes() }
    }

    /// The largest message zenoh reassembles from fragments for the world [bytes].
    pub fn max_message_bytes(&self) -> usize {
        self.command_bytes.max(self.join_bytes) + FRAGMENT_OVERHEAD
    }

    /// Adds the door to the world's configuration, after any low-pass filters it has.
    pub fn apply(&self, config: &mut Config) -> Result<()> {
        let run = &self.run;
        let filter = |id: &str, messages: &[&str], key: String, size_limit: usize| {
            serde_json::json!({
                "id": format!("swarm-door-{id}"),
                "flows": ["ingress"],
                "messages": messages,
                "key_exprs": [key],
                "size_limit": size_limit,
            })
        };
        let mut filters: Vec<serde_json::Value> =
            config.get_json("low_pass_filter").ok().and_then(|j| serde_json::from_str(&j).ok()).unwrap_or_default();
        filters.extend([
            filter("commands", &["put"], run.cmd_all(), self.command_bytes),
            filter("joins", &["query"], run.join_any(), self.join_bytes),
            // Observations are the world's to publish: nothing may come in on their keys.
            filter("observations", &["put", "delete", "reply"], run.obs_all(), 0),
        ]);
        set(config, "low_pass_filter", &serde_json::to_string(&filters)?)?;
        set(config, "transport/link/rx/max_message_size", &self.max_message_bytes().to_string())
    }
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
    if let Some(endpoint) = opts.endpoint.as_deref().or((!from_file).then_some(opts.default_endpoint())) {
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
            let [_, cert, key, ca] = secure::agent_files(dir, *id);
            let whose = |what: &str| format!("agent {id}'s {what}");
            set_path(&mut config, "transport/link/tls/root_ca_certificate", &ca, "the run's authority")?;
            set_path(&mut config, "transport/link/tls/connect_certificate", &cert, &whose("certificate"))?;
            set_path(&mut config, "transport/link/tls/connect_private_key", &key, &whose("key"))?;
            set(&mut config, "transport/link/tls/enable_mtls", "true")?;
            only_encrypted(&config, "connect/endpoints", "--endpoint quic/<world's host>:7447")?;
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
    fn secure_mode_adds_tls_the_dictionary_and_access_control_to_the_world_and_tls_and_a_login_to_the_agent() {
        let dir = std::env::temp_dir().join(format!("swarm-bus-secure-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let run = RunId::new("sec").unwrap();
        let options = secure::Options::local(Duration::from_secs(3600));
        secure::generate(&dir, &run, 2, secure::Existing::Keep, &options).unwrap();
        let world_opts = BusOptions { secure: Some(Secure::World(dir.clone())), ..BusOptions::default() };
        let world = world_config(&world_opts).unwrap();
        assert!(world.get_json("transport/auth/usrpwd/dictionary_file").unwrap().contains("dictionary.txt"));
        assert_eq!(world.get_json("access_control/enabled").unwrap(), "true");
        assert!(world.get_json("access_control/rules").unwrap().contains("swarm/sec/uav/1/cmd"));
        assert!(world.get_json("access_control/subjects").unwrap().contains("cert_common_names"));
        assert_eq!(world.get_json("listen/endpoints").unwrap(), r#"["quic/127.0.0.1:7447"]"#, "QUIC by default");
        assert_eq!(world.get_json("transport/link/tls/enable_mtls").unwrap(), "true");
        let absolute = |json: String, file: &str| {
            let path: String = serde_json::from_str(&json).unwrap();
            assert!(path.starts_with('/') && path.ends_with(file), "{path}");
        };
        absolute(world.get_json("transport/link/tls/root_ca_certificate").unwrap(), "ca.crt");
        absolute(world.get_json("transport/link/tls/listen_certificate").unwrap(), "world.crt");
        absolute(world.get_json("transport/link/tls/listen_private_key").unwrap(), "world.key");

        let opts = BusOptions { secure: Some(Secure::Agent { dir: dir.clone(), id: 1 }), ..BusOptions::default() };
        let agent = agent_config(&opts, Duration::from_secs(1)).unwrap();
        assert_eq!(agent.get_json("transport/auth/usrpwd/user").unwrap(), "\"agent1\"");
        let password = secure::load_login(&dir, 1).unwrap().password;
        assert_eq!(agent.get_json("transport/auth/usrpwd/password").unwrap(), format!("\"{password}\""));
        assert_eq!(agent.get_json("connect/endpoints").unwrap(), r#"["quic/127.0.0.1:7447"]"#);
        absolute(agent.get_json("transport/link/tls/connect_certificate").unwrap(), "agent-1.crt");
        absolute(agent.get_json("transport/link/tls/connect_private_key").unwrap(), "agent-1.key");
        absolute(agent.get_json("transport/link/tls/root_ca_certificate").unwrap(), "ca.crt");
        assert!(world_config(&opts).is_err(), "an agent's login is not the world's");

        // Nothing of a secure run in the clear: plain endpoints and connections to other
        // routers are refused, naming the fix.
        let plain = BusOptions { endpoint: Some("tcp/127.0.0.1:7447".into()), ..opts.clone() };
        let err = agent_config(&plain, Duration::from_secs(1)).unwrap_err().to_string();
        assert!(err.contains("tcp/127.0.0.1:7447 is neither") && err.contains("--endpoint quic/"), "{err}");
        let plain = BusOptions { endpoint: Some("tcp/0.0.0.0:7447".into()), ..world_opts.clone() };
        let err = world_config(&plain).unwrap_err().to_string();
        assert!(err.contains("is neither") && err.contains("quic/0.0.0.0:7447"), "{err}");
        let file = dir.join("plain.json5");
        std::fs::write(&file, r#"{ mode: "router", listen: { endpoints: ["tcp/0.0.0.0:7447"] } }"#).unwrap();
        let from_file = BusOptions { config_file: Some(file), ..world_opts.clone() };
        let err = world_config(&from_file).unwrap_err().to_string();
        assert!(err.contains("tcp/0.0.0.0:7447 is neither"), "a config file's plain endpoint: {err}");
        // TLS over TCP is still taken where it is asked for, on both sides.
        let tls = BusOptions { endpoint: Some("tls/127.0.0.1:7447".into()), ..world_opts.clone() };
        assert_eq!(world_config(&tls).unwrap().get_json("listen/endpoints").unwrap(), r#"["tls/127.0.0.1:7447"]"#);
        let tls = BusOptions { endpoint: Some("tls/127.0.0.1:7447".into()), ..opts.clone() };
        let agent_tls = agent_config(&tls, Duration::from_secs(1)).unwrap();
        assert_eq!(agent_tls.get_json("connect/endpoints").unwrap(), r#"["tls/127.0.0.1:7447"]"#);
        let routed = BusOptions { connect: vec!["quic/10.0.0.1:7447".into()], ..world_opts.clone() };
        let err = world_config(&routed).unwrap_err().to_string();
        assert!(err.contains("does not connect the world to other routers"), "{err}");
        // An agent's folder holding only its login, not its certificate, is refused naming the file.
        std::fs::remove_file(secure::agent_key_file(&dir, 1)).unwrap();
        let err = format!("{:#}", agent_config(&opts, Duration::from_secs(1)).unwrap_err());
        assert!(err.contains("agent 1's key") && err.contains("agent-1.key"), "{err}");

        let plain = world_config(&BusOptions::default()).unwrap();
        assert_eq!(plain.get_json("access_control/enabled").unwrap(), "false", "the default has no access control");
        assert_eq!(plain.get_json("listen/endpoints").unwrap(), r#"["tcp/127.0.0.1:7447"]"#);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_door_bounds_each_key_the_world_takes_in_by_what_an_honest_peer_sends() {
        let run = RunId::new("door").unwrap();
        let door = Door::for_room(run.clone(), [10, 10, 3]);
        assert_eq!(door.command_bytes, limits::max_agent_message_bytes([10, 10, 3]));
        assert_eq!(door.join_bytes, limits::max_hello_bytes());
        let file = std::env::temp_dir().join(format!("swarm-bus-door-{}.json5", std::process::id()));
        let theirs = r#"{ id: "theirs", flows: ["egress"], messages: ["put"], key_exprs: ["a/**"], size_limit: 9 }"#;
        std::fs::write(&file, format!("{{ mode: \"router\", low_pass_filter: [{theirs}] }}")).unwrap();
        for opts in [BusOptions::default(), BusOptions { config_file: Some(file.clone()), ..BusOptions::default() }] {
            let mut config = world_config(&opts).unwrap();
            door.apply(&mut config).unwrap();
            let filters: serde_json::Value =
                serde_json::from_str(&config.get_json("low_pass_filter").unwrap()).unwrap();
            let by_id = |id: &str| filters.as_array().unwrap().iter().find(|f| f["id"] == id).cloned();
            let commands = by_id("swarm-door-commands").unwrap();
            assert_eq!(commands["key_exprs"], serde_json::json!(["swarm/door/uav/*/cmd"]));
            assert_eq!(commands["size_limit"], door.command_bytes);
            assert_eq!(
                (&commands["flows"], &commands["messages"]),
                (&serde_json::json!(["ingress"]), &serde_json::json!(["put"]))
            );
            let joins = by_id("swarm-door-joins").unwrap();
            assert_eq!(
                (&joins["key_exprs"][0], &joins["size_limit"]),
                (&serde_json::json!("swarm/door/join/**"), &serde_json::json!(door.join_bytes))
            );
            assert_eq!(joins["messages"], serde_json::json!(["query"]));
            let observations = by_id("swarm-door-observations").unwrap();
            assert_eq!(
                (&observations["key_exprs"][0], &observations["size_limit"]),
                (&serde_json::json!("swarm/door/uav/*/obs"), &serde_json::json!(0))
            );
            let max = config.get_json("transport/link/rx/max_message_size").unwrap();
            assert_eq!(max, (door.command_bytes + FRAGMENT_OVERHEAD).to_string());
            assert_eq!(by_id("theirs").is_some(), opts.config_file.is_some(), "a config file's own filters are kept");
        }
        std::fs::remove_file(&file).unwrap();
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
