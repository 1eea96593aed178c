//! `launch`: the command line. What each command does is in the library (`src/lib.rs` has the
//! layout); this file only parses the arguments and maps results to exit codes.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use swarm_agent::cli::AgentArgs;
use swarm_world::cli::WorldArgs;

use swarm_launch::{batch, bench, credentials, plot, router, run};

#[derive(Parser)]
#[command(
    name = "launch",
    version,
    about = "Runs decentralised multi-UAV scenarios: one world process and one process per UAV, or all in one"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario: a world and one agent process per UAV on loopback.
    Run(run::RunArgs),
    /// Run only the world process (agents join it from anywhere on the network).
    World(WorldArgs),
    /// Run only one agent process.
    Agent(AgentArgs),
    /// Write a secure run's credentials (a certificate authority, the world's certificate, one
    /// certificate and login per UAV) for `world --secure` and `agent --secure`.
    Credentials(credentials::CredentialsArgs),
    /// Draw the paper's figures (Fig. 5a/5b paths, Fig. 6 one step, a timeline) from a run folder,
    /// or with `speed` the UAVs' speed over time of one or more runs side by side.
    Plot(plot::PlotArgs),
    /// Run a bare zenoh router that worlds and agents of several runs or machines share.
    Router(router::RouterArgs),
    /// Run many random scenarios (UAV counts × seeds) in parallel; tables of success, deadlock and
    /// collision rates, makespan, path lengths, and a plot of success against UAV count.
    Batch(batch::BatchArgs),
    /// Measure the tick round trip beside a bare zenoh loop, start-up, memory and the paper run.
    Bench(bench::BenchArgs),
    /// One echo process of `launch bench`'s bare loop.
    #[command(hide = true)]
    BenchEcho(bench::EchoArgs),
}

fn main() -> ExitCode {
    let code = match Cli::parse().command {
        Command::Run(args) => match run::run(args) {
            Ok(code) => code,
            Err(e) => {
                eprintln!("error: {e:#}");
                2
            }
        },
        Command::World(args) => swarm_world::cli::main_with(args),
        Command::Agent(args) => swarm_agent::cli::main_with(args),
        Command::Batch(args) => match batch::run(args) {
            Ok(code) => code,
            Err(e) => {
                eprintln!("error: {e:#}");
                2
            }
        },
        Command::Bench(args) => match bench::run(args) {
            Ok(code) => code,
            Err(e) => {
                eprintln!("error: {e:#}");
                2
            }
        },
        Command::BenchEcho(args) => bench::echo(args),
        Command::Credentials(args) => match credentials::run(args) {
            Ok(code) => code,
            Err(e) => {
                eprintln!("error: {e:#}");
                2
            }
        },
        Command::Plot(args) => match plot::run(args) {
            Ok(code) => code,
            Err(e) => {
                eprintln!("error: {e:#}");
                2
            }
        },
        Command::Router(args) => match router::run(args) {
            Ok(code) => code,
            Err(e) => {
                eprintln!("error: {e:#}");
                2
            }
        },
    };
    ExitCode::from(code.clamp(0, 255) as u8)
}
