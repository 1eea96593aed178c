//! Command-line arguments of the world process (also `launch world`).

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;
use swarm_common::bus::{BusOptions, Secure};
use swarm_common::protocol::keys::RunId;

use crate::record::{LiveAddr, RecordOptions};
use crate::runtime::{ClockMode, WorldOptions};

#[derive(Debug, Clone, PartialEq, Args)]
pub struct WorldArgs {
    /// Scenario file (TOML; its keys, units and defaults are in docs/files.md §1).
    pub scenario: PathBuf,
    /// Output folder for summary.json, trajectory.csv and run.mcap.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Run id: namespaces every key, so several runs can share a network.
    #[arg(long, default_value = "swarm", value_parser = RunId::new)]
    pub run: RunId,
    /// Zenoh endpoint to listen on [default: tcp/127.0.0.1:7447 (quic/127.0.0.1:7447 with
    /// --secure), or the config file's]. With --secure, tls/HOST:PORT is accepted too, but a
    /// defect of zenoh 1.10's TLS link (eclipse-zenoh/zenoh#2557) lets a client that floods
    /// large messages abort the world: prefer quic/.
    #[arg(long)]
    pub endpoint: Option<String>,
    /// Another zenoh endpoint to connect to (a router, or another run's world); repeatable.
    #[arg(long)]
    pub connect: Vec<String>,
    /// Zenoh JSON5 configuration file to start from.
    #[arg(long)]
    pub zenoh_config: Option<PathBuf>,
    /// Secure mode: listen on QUIC (or TLS) only, accept only clients with a certificate of this
    /// credentials folder's authority and one of its logins (from `launch credentials` or
    /// `launch run --secure`), and let each use only its own UAV's keys.
    #[arg(long, value_name = "DIR")]
    pub secure: Option<PathBuf>,
    /// Tick on the wall clock instead of in lockstep.
    #[arg(long)]
    pub realtime: bool,
    /// Real-time speed factor (2 = twice as fast as real time).
    #[arg(long, default_value_t = 1.0, requires = "realtime", value_parser = positive_f64)]
    pub speed: f64,
    /// Seconds a tick waits for an agent's command before that agent is marked silent: no
    /// longer waited for, its last command held, and its UAV taken over by the failsafe after
    /// [failsafe] loss_timeout of sim time (real time waits only for agents more than one
    /// tick behind).
    #[arg(long, default_value_t = 2.0, value_parser = positive_f64)]
    pub tick_timeout: f64,
    /// Zenoh lease in seconds: how long without traffic before the world drops an agent (and
    /// its liveliness token); zenoh's default is 10 s. Shorter notices a cut-off agent sooner;
    /// too short drops an agent that is only busy.
    #[arg(long, value_name = "SECONDS", value_parser = swarm_common::bus::parse_lease)]
    pub lease: Option<Duration>,
    /// Seconds to wait for every UAV to have an agent.
    #[arg(long, default_value_t = JOIN_TIMEOUT_S, value_parser = positive_f64)]
    pub join_timeout: f64,
    /// Unix time at which a launcher started the run (for startup_s).
    #[arg(long, hide = true)]
    pub launched_at: Option<f64>,
    /// Print JSON lines on stdout for a launcher: where the world listens (the real port
    /// when the endpoint's port is 0), when the clock starts, and progress.
    #[arg(long)]
    pub progress: bool,
    /// Also serve the run live over the Foxglove WebSocket protocol on HOST:PORT (e.g.
    /// 127.0.0.1:8765); open Foxglove and connect to ws://HOST:PORT.
    #[arg(long, value_name = "HOST:PORT", value_parser = LiveAddr::parse)]
    pub live: Option<LiveAddr>,
    /// Do not write run.mcap (the Foxglove recording).
    #[arg(long)]
    pub no_record: bool,
}

/// How long the world waits for every UAV to have an agent unless told otherwise [s].
pub const JOIN_TIMEOUT_S: f64 = 30.0;

fn positive_f64(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{s} must be a positive, finite number"))
    }
}

impl WorldArgs {
    /// The arguments after `world` that give exactly these (what a launcher passes to the
    /// world it starts).
    pub fn to_args(&self) -> Vec<String> {
        let mut a = vec![self.scenario.display().to_string()];
        let mut opt = |flag: &str, value: String| a.extend([flag.to_owned(), value]);
        opt("--out", self.out.display().to_string());
        opt("--run", self.run.to_string());
        self.endpoint.iter().for_each(|e| opt("--endpoint", e.clone()));
        self.connect.iter().for_each(|c| opt("--connect", c.clone()));
        self.zenoh_config.iter().for_each(|f| opt("--zenoh-config", f.display().to_string()));
        self.secure.iter().for_each(|d| opt("--secure", d.display().to_string()));
        if self.realtime {
            opt("--speed", self.speed.to_string());
        }
        opt("--tick-timeout", self.tick_timeout.to_string());
        self.lease.iter().for_each(|l| opt("--lease", l.as_secs_f64().to_string()));
        opt("--join-timeout", self.join_timeout.to_string());
        self.launched_at.iter().for_each(|t| opt("--launched-at", t.to_string()));
        self.live.iter().for_each(|l| opt("--live", l.to_string()));
        let flags = [("--realtime", self.realtime), ("--progress", self.progress), ("--no-record", self.no_record)];
        a.extend(flags.iter().filter(|(_, on)| *on).map(|(flag, _)| (*flag).to_owned()));
        a
    }

    pub fn options(&self) -> WorldOptions {
        WorldOptions {
            scenario: self.scenario.clone(),
            out: self.out.clone(),
            run_id: self.run.clone(),
            bus: BusOptions {
                endpoint: self.endpoint.clone(),
                config_file: self.zenoh_config.clone(),
                connect: self.connect.clone(),
                secure: self.secure.clone().map(Secure::World),
                lease: self.lease,
            },
            clock: if self.realtime { ClockMode::Realtime { speed: self.speed } } else { ClockMode::Lockstep },
            tick_timeout: Duration::from_secs_f64(self.tick_timeout),
            join_timeout: Duration::from_secs_f64(self.join_timeout),
            launched_at: self.launched_at,
            progress: self.progress,
            record: RecordOptions { file: !self.no_record, live: self.live.clone() },
        }
    }
}

/// Runs the world process to completion and returns its exit code: 0 success, 1 a run that
/// ended otherwise (deadlock, collision, timeout, aborted), 2 an error before or during the run.
pub fn main_with(args: WorldArgs) -> i32 {
    swarm_common::bus::init_tracing();
    let runtime = match tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: cannot start the async runtime: {e}");
            return 2;
        }
    };
    match runtime.block_on(crate::runtime::run(args.options())) {
        Ok(summary) => crate::runtime::exit_code(summary.status),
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
        world: WorldArgs,
    }

    fn parsed(args: &[String]) -> WorldArgs {
        Cli::try_parse_from(std::iter::once("world".to_owned()).chain(args.iter().cloned())).unwrap().world
    }

    #[test]
    fn the_arguments_a_launcher_passes_parse_back_to_the_same() {
        let defaults = parsed(&["s.toml".to_owned()]);
        assert_eq!(parsed(&defaults.to_args()), defaults);
        let every = WorldArgs {
            scenario: "a b/s.toml".into(),
            out: "o".into(),
            run: RunId::new("r-1").unwrap(),
            endpoint: Some("quic/127.0.0.1:0".into()),
            connect: vec!["tcp/10.0.0.1:7447".into(), "tcp/10.0.0.2:7447".into()],
            zenoh_config: Some("z.json5".into()),
            secure: Some("sec".into()),
            realtime: true,
            speed: 2.5,
            tick_timeout: 0.75,
            lease: Some(Duration::from_millis(1500)),
            join_timeout: 12.0,
            launched_at: Some(1_766_000_000.125),
            progress: true,
            live: Some(LiveAddr::parse("127.0.0.1:8765").unwrap()),
            no_record: true,
        };
        let args = every.to_args();
        assert_eq!(parsed(&args), every, "{args:?}");
        assert_eq!(args[0], "a b/s.toml", "the scenario first, as one word");
    }
}
