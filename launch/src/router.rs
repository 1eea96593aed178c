//! `launch router`: a bare zenoh router, for runs that share one zenoh network (several
//! runs, or agents on other machines) and outlive any one world.

use anyhow::Result;
use clap::Args;
use swarm_common::bus::{self, BusOptions};

#[derive(Debug, Args)]
pub struct RouterArgs {
    /// Endpoint to listen on.
    #[arg(long, default_value = bus::DEFAULT_ENDPOINT)]
    pub endpoint: String,
    /// Other routers to connect to; repeatable.
    #[arg(long)]
    pub connect: Vec<String>,
    /// Zenoh JSON5 configuration file to start from (access control, TLS, ...).
    #[arg(long)]
    pub zenoh_config: Option<std::path::PathBuf>,
}

/// Serves until SIGINT or SIGTERM.
pub fn run(args: RouterArgs) -> Result<i32> {
    bus::init_tracing();
    let opts = BusOptions {
        endpoint: Some(args.endpoint.clone()),
        config_file: args.zenoh_config,
        connect: args.connect,
        secure: None,
        lease: None,
    };
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build()?;
    runtime.block_on(async {
        let session = bus::open(bus::world_config(&opts)?, "router").await?;
        tracing::info!(endpoint = %args.endpoint, "zenoh router ready");
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = term.recv() => {}
        }
        session.close().await.map_err(anyhow::Error::from_boxed)?;
        Ok(0)
    })
}
