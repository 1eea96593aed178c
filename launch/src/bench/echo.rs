//! `launch bench-echo`: one process of the bench's bare loop. It stands where an agent
//! stands (a zenoh client from [`bus::agent_config`], one subscriber, one publisher, a token
//! declared last, a 1-thread runtime, zenoh's runtimes on one thread) and answers every
//! frame at once with a frame of a command's size, doing none of an agent's work.

use std::time::Duration;

use anyhow::{anyhow, bail, Result};
use clap::Args;
use swarm_common::bus::{self, BusOptions};
use swarm_common::protocol::keys::RunId;

use super::wire;

#[derive(Debug, Args)]
pub struct EchoArgs {
    /// Run id of the bench's bare loop.
    #[arg(long, value_parser = RunId::new)]
    pub run: RunId,
    /// The bench's zenoh endpoint.
    #[arg(long)]
    pub endpoint: String,
    /// This echo's index.
    #[arg(long)]
    pub id: u32,
    /// Size of each reply [bytes]: an encoded command's.
    #[arg(long)]
    pub reply_bytes: usize,
    /// Seconds without a frame after which the echo gives up (the bench is gone).
    #[arg(long, default_value_t = 30.0)]
    pub idle_timeout: f64,
}

/// Runs until the end frame and returns the exit code: 0 after the end frame, 2 on an error.
pub fn echo(args: EchoArgs) -> i32 {
    // Zenoh's threads as an agent's (agent/src/cli.rs), set before any other thread starts.
    bus::use_single_thread_zenoh_runtime();
    bus::init_tracing();
    // Sized like the agent process's runtime (agent/src/cli.rs).
    let result = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .map_err(anyhow::Error::from)
        .and_then(|runtime| runtime.block_on(serve(&args)));
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e:#}");
            2
        }
    }
}

async fn serve(args: &EchoArgs) -> Result<()> {
    let idle = Duration::from_secs_f64(args.idle_timeout.max(0.1));
    let opts = BusOptions { endpoint: Some(args.endpoint.clone()), ..BusOptions::default() };
    let mut config = bus::agent_config(&opts, idle)?;
    config.insert_json5("qos/publication", wire::QOS_OVERWRITE).map_err(|e| anyhow!("zenoh QoS overwrite: {e}"))?;
    let session = bus::open(config, "bench echo").await?;
    let frames =
        session.declare_subscriber(wire::obs_key(&args.run, args.id)).await.map_err(anyhow::Error::from_boxed)?;
    let replies =
        session.declare_publisher(wire::cmd_key(&args.run, args.id)).await.map_err(anyhow::Error::from_boxed)?;
    wire::check_qos(&format!("{replies:?}"))?;
    let _alive = session
        .liveliness()
        .declare_token(wire::alive_key(&args.run, args.id))
        .await
        .map_err(anyhow::Error::from_boxed)?;
    loop {
        let sample = match tokio::time::timeout(idle, frames.recv_async()).await {
            Ok(Ok(sample)) => sample,
            Ok(Err(e)) => bail!("the frame subscriber closed: {e}"),
            Err(_) => bail!("no frame for {idle:?}: the bench is gone"),
        };
        let Some((tick, id)) = wire::parse(&sample.payload().to_bytes()) else { break };
        replies.put(wire::frame(tick, id, args.reply_bytes)).await.map_err(anyhow::Error::from_boxed)?;
    }
    session.close().await.map_err(anyhow::Error::from_boxed)?;
    Ok(())
}
