//! `launch credentials`: a secure run's credentials folder, made ahead of time for a run
//! whose world and agents start separately (across machines, or in containers with
//! `--compose`). `launch run --secure` makes its own in `<out>/secure/`.

mod compose;

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Result;
use clap::Args;
use swarm_common::protocol::keys::RunId;
use swarm_common::scenario::Scenario;
use swarm_common::secure::{self, Existing, Options};

pub use compose::{COMPOSE_FILE, COMPOSE_HOST};

#[derive(Debug, Args)]
pub struct CredentialsArgs {
    /// Scenario file: one login and one certificate per UAV.
    pub scenario: PathBuf,
    /// The run id the world and the agents will use (`--run`).
    #[arg(long, value_parser = RunId::new)]
    pub run: RunId,
    /// Folder to create; one that already holds credentials is refused.
    #[arg(long)]
    pub out: PathBuf,
    /// A name or address of the world's machine that agents connect to, written into the
    /// world's certificate (which always names localhost, 127.0.0.1 and ::1); repeat it for
    /// several. An agent's `--endpoint quic/<host>:<port>` must use one of them.
    #[arg(long = "host", value_name = "NAME")]
    pub hosts: Vec<String>,
    /// Days the certificates are valid from now.
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u32).range(1..=3650))]
    pub valid_days: u32,
    /// Also write <out>/docker-compose.yml: the world and one container per UAV, each given
    /// only its own credential files (adds `world` to the hosts).
    #[arg(long)]
    pub compose: bool,
}

/// Writes fresh random credentials and says which file goes where.
pub fn run(args: CredentialsArgs) -> Result<i32> {
    let scenario = Scenario::load(&args.scenario)?;
    let n = scenario.uav_count();
    let mut hosts = args.hosts.clone();
    if args.compose && !hosts.iter().any(|h| h == COMPOSE_HOST) {
        hosts.push(COMPOSE_HOST.into());
    }
    let options = Options { hosts, valid_for: Duration::from_secs(u64::from(args.valid_days) * 86_400) };
    let manifest = secure::generate(&args.out, &args.run, n, Existing::Keep, &options)?;
    if args.compose {
        compose::write(&args.out, &args.scenario, &manifest)?;
    }
    let dir = args.out.display();
    println!(
        "wrote credentials for run {} ({n} UAVs, valid {} days) to {dir}; the world's certificate names {}",
        args.run,
        args.valid_days,
        manifest.hosts.join(", ")
    );
    println!(
        "  world:   launch world {} --run {} --secure {dir} --endpoint quic/0.0.0.0:7447 ...",
        args.scenario.display(),
        args.run
    );
    let files: Vec<String> = secure::agent_files(&args.out, 0)
        .iter()
        .map(|f| f.file_name().map(|n| n.to_string_lossy().replace("agent-0", "agent-<k>")).unwrap_or_default())
        .collect();
    println!(
        "  agent k: copy {} from {dir} into a folder of its machine, then launch agent --run {} --secure <folder> \
         --id k --endpoint quic/<one of the names above>:7447 ...",
        files.join(", "),
        args.run
    );
    if args.compose {
        let file = args.out.join(COMPOSE_FILE);
        println!("  compose: docker-compose -f {} up --exit-code-from world world", file.display());
    }
    Ok(0)
}
