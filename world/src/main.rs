//! The world process: `world <scenario.toml> [--out DIR] [--run ID] [--endpoint E] ...`.

use clap::Parser;
use swarm_world::cli::WorldArgs;

#[derive(Parser)]
#[command(
    name = "world",
    version,
    about = "Integrates every UAV of a scenario and serves their observations over zenoh"
)]
struct Cli {
    #[command(flatten)]
    args: WorldArgs,
}

fn main() {
    std::process::exit(swarm_world::cli::main_with(Cli::parse().args));
}
