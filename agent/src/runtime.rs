//! The agent process: joins a run, then answers each observation of its UAV with a
//! command until the world says the run is over or the world disappears.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{bail, Result};
use swarm_common::bus::{self, BusOptions, Secure};
use swarm_common::intent::UavId;
use swarm_common::protocol::keys::RunId;
use swarm_common::protocol::{self, AgentConfig, AgentToWorld, Hello, JoinReply, WorldToAgent};
use swarm_common::summary::Status;
use tokio::sync::mpsc;
use tokio::time::Instant;
use tracing::{info, warn};
use zenoh::sample::SampleKind;
use zenoh::Wait;

use crate::onboard::Onboard;

#[derive(Debug, Clone)]
pub struct AgentOptions {
    pub run_id: RunId,
    pub bus: BusOptions,
    /// The UAV to fly; `None` asks the world for any free one.
    pub id: Option<UavId>,
    /// How long to keep trying to reach the world and join.
    pub join_timeout: Duration,
    /// The protocol version announced in the hello (only tests change it).
    pub protocol: u16,
    /// Fault injection: at the first observation of this tick or later, stop answering,
    /// withdraw the liveliness token and exit, as a killed agent would (`launch run --lose-agent`).
    pub exit_at_tick: Option<u64>,
}

/// How an agent's run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum AgentExit {
    /// The world announced the end of the run with this status.
    RunEnded(Status),
    /// The world's liveliness token vanished.
    WorldLost,
    /// The world refused the join.
    Refused(String),
    /// SIGINT/SIGTERM.
    Interrupted,
    /// Left on purpose at this tick (`exit_at_tick`).
    LeftAtTick(u64),
}

impl AgentExit {
    /// 0 run ended, 3 join refused, 4 world lost, 5 interrupted, 6 left at a tick as told
    /// (2 is an error).
    pub fn code(&self) -> i32 {
        match self {
            AgentExit::RunEnded(_) => 0,
            AgentExit::Refused(_) => 3,
            AgentExit::WorldLost => 4,
            AgentExit::Interrupted => 5,
            AgentExit::LeftAtTick(_) => 6,
        }
    }
}

async fn join(session: &zenoh::Session, opts: &AgentOptions) -> Result<std::result::Result<AgentConfig, String>> {
    let deadline = Instant::now() + opts.join_timeout;
    let hello = Hello { protocol: opts.protocol, requested: opts.id };
    let payload = protocol::encode_as(opts.protocol, &hello);
    // A UAV asked for by id is joined on its own key: the only one secure mode's access
    // control lets this agent query.
    let key = opts.id.map_or_else(|| opts.run_id.join(), |id| opts.run_id.join_uav(id));
    loop {
        let replies = session
            .get(&key)
            .payload(payload.clone())
            .timeout(Duration::from_millis(500))
            .await
            .map_err(anyhow::Error::from_boxed)?;
        if let Ok(reply) = replies.recv_async().await {
            match reply.result() {
                Ok(sample) => {
                    return match protocol::decode::<JoinReply>(&sample.payload().to_bytes()) {
                        Ok(JoinReply::Welcome(config)) => Ok(Ok(config)),
                        Ok(JoinReply::Refused { reason }) => Ok(Err(reason)),
                        Err(e) => Ok(Err(format!("the world's join reply does not decode: {e}"))),
                    }
                }
                // Zenoh's own reply when the world answered later than the query's timeout, as
                // when a hundred agents join at once on a busy machine: asked again, as when
                // nobody answered (an id the world reserved for the lost answer is freed again).
                Err(e) if e.payload().to_bytes().as_ref() == b"Timeout" => {}
                Err(e) => bail!("join failed: {:?}", e.payload().to_bytes()),
            }
        }
        if Instant::now() >= deadline {
            bail!(
                "no world answered on run {} within {:.1} s: is the world running, on this run id and endpoint?",
                opts.run_id,
                opts.join_timeout.as_secs_f64()
            );
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

pub async fn run(opts: AgentOptions) -> Result<AgentExit> {
    let session = match bus::open(bus::agent_config(&opts.bus, opts.join_timeout)?, "agent").await {
        Ok(session) => session,
        Err(e) => match &opts.bus.secure {
            // A refused login and an unreachable world look the same from here: name both.
            Some(Secure::Agent { dir, id }) => {
                return Err(e.context(format!(
                    "secure mode: the world did not accept the certificate and login of agent {id} from {} within \
                     {:.1} s, or is not reachable: check that these files come from the credentials folder the \
                     world was started with (--secure), that the world runs, and that the endpoint's host is one \
                     of the names its certificate carries (`launch credentials --host`)",
                    swarm_common::secure::agent_files(dir, *id)
                        .iter()
                        .map(|f| f.display().to_string())
                        .collect::<Vec<_>>()
                        .join(", "),
                    opts.join_timeout.as_secs_f64()
                )))
            }
            _ => return Err(e),
        },
    };
    let run = opts.run_id.clone();
    let config = match join(&session, &opts).await? {
        Ok(config) => config,
        Err(reason) => {
            session.close().await.map_err(anyhow::Error::from_boxed)?;
            return Ok(AgentExit::Refused(reason));
        }
    };
    let id = config.id;
    info!(uav = id, start = %config.start, goal = %config.goal, "joined run {run}");
    let onboard = Mutex::new(Onboard::new(config));

    // Dropped rather than blocked on a congested link ([`bus::tick_publisher`]): a command lost
    // on the way is covered by the world's resend of the observation, answered the same again.
    let commands = Arc::new(bus::tick_publisher(&session, run.cmd(id)).await?);
    // Observations are answered inside zenoh's delivery callback: no hop through a channel
    // and another thread, which is most of a tick's latency on a busy machine.
    let (exit_tx, mut exits) = mpsc::unbounded_channel::<AgentExit>();
    let publisher = commands.clone();
    let mut rejected = 0u64;
    let (exit_at_tick, mut left) = (opts.exit_at_tick, false);
    let _observations = session
        .declare_subscriber(run.obs(id))
        .callback_mut(move |sample| match protocol::decode::<WorldToAgent>(&sample.payload().to_bytes()) {
            Ok(WorldToAgent::Observation(_)) if left => {}
            Ok(WorldToAgent::Observation(obs)) if exit_at_tick.is_some_and(|t| obs.tick >= t) => {
                left = true;
                warn!(uav = id, tick = obs.tick, "leaving without an answer, as told (--exit-at-tick)");
                let _ = exit_tx.send(AgentExit::LeftAtTick(obs.tick));
            }
            Ok(WorldToAgent::Observation(obs)) if obs.id == id => {
                let command = onboard.lock().expect("onboard lock").on_observation(&obs);
                if let Err(e) = publisher.put(protocol::encode(&AgentToWorld::Command(command))).wait() {
                    warn!(uav = id, "could not publish a command: {e}");
                }
            }
            Ok(WorldToAgent::Observation(obs)) => {
                rejected += 1;
                warn!(uav = id, other = obs.id, "dropped an observation addressed to another UAV");
            }
            Ok(WorldToAgent::End(end)) => {
                let _ = exit_tx.send(AgentExit::RunEnded(end.status));
            }
            Err(e) => {
                rejected += 1;
                if rejected.is_power_of_two() {
                    warn!(uav = id, rejected, "dropped an observation: {e}");
                }
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)?;
    let world = session
        .liveliness()
        .declare_subscriber(run.world_alive())
        .history(true)
        .await
        .map_err(anyhow::Error::from_boxed)?;
    // Declared last: when the world sees this token, the subscription above is in place.
    let alive = session.liveliness().declare_token(run.uav_alive(id)).await.map_err(anyhow::Error::from_boxed)?;

    let mut stop = std::pin::pin!(bus::shutdown_signal());
    let exit = loop {
        tokio::select! {
            exit = exits.recv() => break exit.unwrap_or(AgentExit::WorldLost),
            sample = world.recv_async() => match sample {
                Ok(s) if s.kind() == SampleKind::Delete => break AgentExit::WorldLost,
                Ok(_) => {}
                Err(_) => break AgentExit::WorldLost,
            },
            _ = &mut stop => break AgentExit::Interrupted,
        }
    };
    if let AgentExit::LeftAtTick(_) = exit {
        // As a killed agent: no goodbye, the token withdrawn at once.
        alive.undeclare().await.map_err(anyhow::Error::from_boxed)?;
    } else if exit != AgentExit::WorldLost {
        let leave = AgentToWorld::Leave { id, reason: protocol::limits::leave_reason(format!("{exit:?}")) };
        let _ = commands.put(protocol::encode(&leave)).await;
    }
    // The run's outcome is known by now. A link cut off from the world may not close within
    // zenoh's close timeout: that is said, and the exit stays what happened.
    if let Err(e) = session.close().await {
        tracing::warn!(error = %e, ?exit, "closing the agent's session did not finish cleanly");
    }
    Ok(exit)
}
