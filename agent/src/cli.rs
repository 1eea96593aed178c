//! Command-line arguments of the agent process (also `launch agent`).

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;
use swarm_common::bus::{BusOptions, Secure};
use swarm_common::intent::UavId;
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::PROTOCOL_VERSION;

use crate::runtime::{AgentExit, AgentOptions};

#[derive(Debug, Clone, PartialEq, Args)]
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
    #[arg(long, default_value_t = JOIN_TIMEOUT_S)]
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

/// How long an agent keeps trying to join unless told otherwise [s].
pub const JOIN_TIMEOUT_S: f64 = 30.0;

impl AgentArgs {
    /// The arguments after `agent` that give exactly these (what a launcher passes to the
    /// agents it starts).
    pub fn to_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        let mut opt = |flag: &str, value: String| a.extend([flag.to_owned(), value]);
        opt("--run", self.run.to_string());
        self.id.iter().for_each(|id| opt("--id", id.to_string()));
        self.endpoint.iter().for_each(|e| opt("--endpoint", e.clone()));
        self.zenoh_config.iter().for_each(|f| opt("--zenoh-config", f.display().to_string()));
        self.secure.iter().for_each(|d| opt("--secure", d.display().to_string()));
        opt("--join-timeout", self.join_timeout.to_string());
        self.lease.iter().for_each(|l| opt("--lease", l.as_secs_f64().to_string()));
        if self.protocol_version != PROTOCOL_VERSION {
            opt("--protocol-version", self.protocol_version.to_string());
        }
        self.exit_at_tick.iter().for_each(|t| opt("--exit-at-tick", t.to_string()));
        a
    }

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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        agent: AgentArgs,
    }

    fn parsed(args: &[String]) -> AgentArgs {
        Cli::try_parse_from(std::iter::once("agent".to_owned()).chain(args.iter().cloned())).unwrap().agent
    }

    #[test]
    fn the_arguments_a_launcher_passes_parse_back_to_the_same() {
        let defaults = parsed(&[]);
        assert_eq!(parsed(&defaults.to_args()), defaults);
        let every = AgentArgs {
            run: RunId::new("r-1").unwrap(),
            id: Some(7),
            endpoint: Some("quic/127.0.0.1:7447".into()),
            zenoh_config: Some("z.json5".into()),
            secure: Some("sec dir".into()),
            join_timeout: 4.5,
            lease: Some(Duration::from_millis(1500)),
            protocol_version: PROTOCOL_VERSION + 1,
            exit_at_tick: Some(40),
        };
        let args = every.to_args();
        assert_eq!(parsed(&args), every, "{args:?}");
        assert!(!defaults.to_args().contains(&"--protocol-version".to_owned()), "the real version goes unsaid");
    }
}
