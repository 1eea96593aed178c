//! The agent process: `agent [--run ID] [--id N] [--endpoint E] ...`.

use clap::Parser;
use swarm_agent::cli::AgentArgs;

#[derive(Parser)]
#[command(
    name = "agent",
    version,
    about = "Flies one UAV of a swarm run: local map, A*, coordination, geometric controller"
)]
struct Cli {
    #[command(flatten)]
    args: AgentArgs,
}

fn main() {
    std::process::exit(swarm_agent::cli::main_with(Cli::parse().args));
}
