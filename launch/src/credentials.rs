//! `launch credentials`: a secure run's credentials folder, made ahead of time for a run
//! whose world and agents start separately (across machines). `launch run --secure` makes
//! its own in `<out>/secure/`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use swarm_common::protocol::keys::RunId;
use swarm_common::scenario::Scenario;
use swarm_common::secure::{self, Existing};

#[derive(Debug, Args)]
pub struct CredentialsArgs {
    /// Scenario file: one login per UAV.
    pub scenario: PathBuf,
    /// The run id the world and the agents will use (`--run`).
    #[arg(long, value_parser = RunId::new)]
    pub run: RunId,
    /// Folder to create; one that already holds credentials is refused.
    #[arg(long)]
    pub out: PathBuf,
}

/// Writes fresh random credentials and says which file goes where.
pub fn run(args: CredentialsArgs) -> Result<i32> {
    let scenario = Scenario::load(&args.scenario)?;
    let n = scenario.uav_count();
    secure::generate(&args.out, &args.run, n, Existing::Keep)?;
    let dir = args.out.display();
    println!("wrote credentials for run {} ({n} UAVs) to {dir}", args.run);
    println!("  world:   launch world {} --run {} --secure {dir} ...", args.scenario.display(), args.run);
    println!(
        "  agent k: copy {} to its machine, then launch agent --run {} --secure <folder> --id k ...",
        secure::agent_file(&args.out, 0).display().to_string().replace("agent-0", "agent-<k>"),
        args.run
    );
    Ok(0)
}
