//! Command-line arguments of the agent process (also `launch agent`).

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;
use swarm_common::bus::{BusOptions, Secure};
use swarm_common::intent::UavId;
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::PROTOCOL_VERSION;

use crate::runtime::{AgentExit, AgentOptions};

#[derive(Debug, Clone, Args)]
pub struct AgentArgs {
    /// Run id of the world to join.
    #[arg(long, default_value = "swarm", value_parser = RunId::new)]
    pub run: RunId,
    /// UAV to fly; without it the world assigns a free one (not in secure mode).
    #[arg(long)]
    pub id: Option<UavId>,
    /// Zenoh endpoint of the world or of a zenoh router [default: tcp/127.0.0.1:7447
    /// (quic/127.0.0.1:7447 with --secure), or the config file's]. With --secure, use the
    /// protocol the world listens on: quic/ (its default) or tls/.
    #[arg(long)]
    pub endpoint: Option<String>,
    /// Zenoh JSON5 configuration file to start from.
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// Secure mode: connect over QUIC (or TLS) with UAV <ID>'s certificate and log in with its
    /// password, from this folder (it needs `agent-<ID>.json5`, `agent-<ID>.crt`,
    /// `agent-<ID>.key` and `ca.crt`, nothing else).
    #[arg(long, value_name = "DIR", requires = "id")]
    pub secure: Option<PathBuf>,
    /// Seconds to keep trying to reach the world and join.
    #[arg(long, default_value_t = 30.0)]
    pub join_timeout: f64,
    /// Zenoh lease in seconds: how long without traffic before the world and this agent
    /// drop each other (zenoh's default is 10 s). Shorter notices a cut-off peer sooner;
    /// too short drops a peer that is only busy.
    #[arg(long, value_name = "SECONDS", value_parser = swarm_common::bus::parse_lease)]
    pub lease: Option<Duration>,
    /// Protocol version to announce (for testing version checks).
    #[arg(long, hide = true, default_value_t = PROTOCOL_VERSION)]
    pub protocol_version: u16,
    /// Fault injection: at this tick, stop answering, withdraw the liveliness token and exit
    /// with code 6, as a killed agent would (`launch run --lose-agent`).
    #[arg(long, hide = true, value_name = "TICK")]
    pub exit_at_tick: Option<u64>,
}

impl AgentArgs {
    pub fn options(&self) -> AgentOptions {
        AgentOptions {
            run_id: self.run.clone(),
            bus: BusOptions {
                endpoint: self.endpoint.clone(),
                config_file: self.zenoh_config.clone(),
                connect: Vec::new(),
                secure: self.secure.clone().zip(self.id).map(|(dir, id)| Secure::Agent { dir, id }),
                lease: self.lease,
            },
            id: self.id,
            join_timeout: Duration::from_secs_f64(self.join_timeout.max(0.1)),
            protocol: self.protocol_version,
            exit_at_tick: self.exit_at_tick,
        }
    }
}

/// Runs the agent process and returns its exit code: 0 the run ended, 2 an error,
/// 3 the world refused the join, 4 the world was lost, 5 interrupted, 6 left at a tick as told.
pub fn main_with(args: AgentArgs) -> i32 {
    // While this is the process's only thread: zenoh reads it at its first use, and setting
    // the environment is safe only before other threads start.
    swarm_common::bus::use_single_thread_zenoh_runtime();
    swarm_common::bus::init_tracing();
    let runtime = match tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: cannot start the async runtime: {e}");
            return 2;
        }
    };
    match runtime.block_on(crate::runtime::run(args.options())) {
        Ok(exit) => {
            match &exit {
                AgentExit::RunEnded(status) => tracing::info!("run ended: {status}"),
                AgentExit::Refused(reason) => eprintln!("error: the world refused this agent: {reason}"),
                AgentExit::WorldLost => eprintln!("error: the world disappeared; stopped commanding"),
                AgentExit::Interrupted => eprintln!("interrupted"),
                AgentExit::LeftAtTick(tick) => eprintln!("left the run at tick {tick}, as told (--exit-at-tick)"),
            }
            exit.code()
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            2
        }
    }
}
