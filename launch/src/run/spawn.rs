//! The bus engine's processes: the world's and each agent's arguments, as the typed
//! argument structs of those processes, and starting them with their logs in `<out>/logs/`.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result};
use swarm_agent::cli::AgentArgs;
use swarm_common::intent::UavId;
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::PROTOCOL_VERSION;
use swarm_world::cli::WorldArgs;

use super::RunArgs;
use crate::children::Proc;

/// Where the world listens unless told otherwise: a port the OS picks, which it reports.
const WORLD_ENDPOINT: &str = "tcp/127.0.0.1:0";
/// The same in secure mode, on QUIC (TLS 1.3 over UDP).
const SECURE_WORLD_ENDPOINT: &str = "quic/127.0.0.1:0";
/// How long the certificates of `launch run --secure` are valid: the run's own, made afresh
/// for every run.
const RUN_CERTIFICATES_VALID: Duration = Duration::from_secs(86_400);

/// The processes of one bus run, before any is started.
pub(super) struct Plan {
    pub(super) world: WorldArgs,
    /// Every agent's arguments but its UAV and where it connects.
    agent: AgentArgs,
    pub(super) logs: PathBuf,
    exe: PathBuf,
}

impl Plan {
    /// The run's arguments as the world's and the agents', with a secure run's credentials
    /// made and the live view's port checked, so that nothing fails once processes run.
    pub(super) fn new(
        args: &RunArgs,
        scenario_path: &Path,
        run_id: &RunId,
        launched_at: f64,
        uavs: usize,
    ) -> Result<Self> {
        let logs = args.out.join("logs");
        std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
        // The world listens on the port it is given; with port 0 it binds a free one itself
        // and reports it, and the agents are started once it has (no port to race for).
        let endpoint = match &args.endpoint {
            Some(e) => Some(e.clone()),
            None if args.zenoh_config.is_some() => None,
            None if args.secure => Some(SECURE_WORLD_ENDPOINT.to_owned()),
            None => Some(WORLD_ENDPOINT.to_owned()),
        };
        let secure = args.secure.then(|| args.out.join("secure"));
        if let Some(dir) = &secure {
            use swarm_common::secure::{self, Existing, Options};
            secure::generate(dir, run_id, uavs, Existing::Replace, &Options::local(RUN_CERTIFICATES_VALID))?;
        }
        if let Some(addr) = args.live.as_ref().filter(|a| a.port != 0) {
            // A port already taken fails here, before any process starts, rather than in the world.
            std::net::TcpListener::bind((addr.host.as_str(), addr.port)).with_context(|| {
                format!("cannot serve the live view on {addr}: choose another with --live HOST:PORT")
            })?;
        }
        let world = WorldArgs {
            scenario: scenario_path.to_owned(),
            out: args.out.clone(),
            run: run_id.clone(),
            endpoint,
            connect: Vec::new(),
            zenoh_config: args.zenoh_config.clone(),
            secure: secure.clone(),
            realtime: args.realtime,
            speed: args.speed,
            tick_timeout: args.tick_timeout,
            lease: args.lease,
            join_timeout: swarm_world::cli::JOIN_TIMEOUT_S,
            launched_at: Some(launched_at),
            progress: true,
            live: args.live.clone(),
            no_record: args.no_record,
        };
        let agent = AgentArgs {
            run: run_id.clone(),
            id: None,
            endpoint: None,
            zenoh_config: args.zenoh_config.clone(),
            secure,
            join_timeout: swarm_agent::cli::JOIN_TIMEOUT_S,
            lease: args.lease,
            protocol_version: PROTOCOL_VERSION,
            exit_at_tick: None,
        };
        let exe = std::env::current_exe().context("locating the launch executable")?;
        Ok(Self { world, agent, logs, exe })
    }

    /// Starts the world, its stdout piped for its report lines.
    pub(super) fn world(&self) -> Result<Proc> {
        let args: Vec<String> = std::iter::once("world".to_owned()).chain(self.world.to_args()).collect();
        Proc::spawn("world", &self.exe, &args, &self.world_log(), true)
    }

    pub(super) fn world_log(&self) -> PathBuf {
        self.logs.join("world.log")
    }

    pub(super) fn agent_log(&self, i: usize) -> PathBuf {
        self.logs.join(format!("agent-{i}.log"))
    }

    /// Starts agent process `id`, which flies UAV `id` (what launch reports of a process is
    /// about that UAV), connecting to `endpoint` and leaving at `exit_at_tick` if given.
    pub(super) fn agent(&self, id: UavId, endpoint: Option<String>, exit_at_tick: Option<u64>) -> Result<Proc> {
        let agent = AgentArgs { id: Some(id), endpoint, exit_at_tick, ..self.agent.clone() };
        let args: Vec<String> = std::iter::once("agent".to_owned()).chain(agent.to_args()).collect();
        Proc::spawn(&format!("agent {id}"), &self.exe, &args, &self.agent_log(id as usize), false)
    }
}
