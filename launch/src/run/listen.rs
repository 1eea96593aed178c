//! Waiting for the world to listen: its report lines read off its stdout, and the endpoint
//! the agents connect to once it has said where it listens.

use std::io::{BufRead, BufReader};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use swarm_common::protocol::report::WorldReport;

use super::progress::Progress;
use crate::children::{log_tail, Proc};

/// How long the world may take to open its session and report where it listens.
const LISTEN_TIMEOUT: Duration = Duration::from_secs(30);

/// Reads the world's report lines on a thread of their own: progress goes to `progress`, the
/// other reports to the receiver returned.
pub(super) fn read_reports(world: &mut Proc, progress: Progress) -> (mpsc::Receiver<WorldReport>, JoinHandle<()>) {
    let stdout = world.child.stdout.take().expect("world stdout is piped");
    let (reports_tx, reports) = mpsc::channel::<WorldReport>();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            match WorldReport::parse(&line) {
                Some(WorldReport::Progress { sim_time_s, arrived, uavs, .. }) => {
                    progress.update(sim_time_s, arrived, uavs)
                }
                Some(report) => {
                    let _ = reports_tx.send(report);
                }
                None => {}
            }
        }
        progress.finish();
    });
    (reports, reader)
}

/// The locators the world reports it listens on; an error if it exits, is interrupted or
/// takes longer than [`LISTEN_TIMEOUT`] from `started`.
pub(super) fn wait(
    world: &mut Proc,
    reports: &mpsc::Receiver<WorldReport>,
    world_log: &std::path::Path,
    interrupted: &AtomicBool,
    started: Instant,
) -> Result<Vec<String>> {
    loop {
        if let Ok(WorldReport::Listening { endpoints }) = reports.recv_timeout(Duration::from_millis(20)) {
            return Ok(endpoints);
        }
        if let Some(status) = world.child.try_wait()? {
            bail!("the world process failed to start ({status}); its log ends:\n{}", log_tail(world_log));
        }
        if interrupted.load(Ordering::SeqCst) {
            bail!("interrupted before the run started");
        }
        if started.elapsed() > LISTEN_TIMEOUT {
            bail!(
                "the world did not open its zenoh session within {} s; its log ends:\n{}",
                LISTEN_TIMEOUT.as_secs(),
                log_tail(world_log)
            );
        }
    }
}

/// The endpoint agents connect to: the one asked for, or, when its port was 0, the world's
/// reported locator on that protocol and host (any of that protocol when the host was
/// unspecified, such as 0.0.0.0, which the world reports as its interfaces' addresses).
pub(super) fn agent_endpoint(asked: &str, listening: &[String]) -> Result<String> {
    let Some(prefix) = asked.strip_suffix(":0") else { return Ok(asked.to_owned()) };
    let protocol = prefix.split_once('/').map_or(prefix, |(p, _)| p);
    let same_host = |l: &&String| l.strip_prefix(prefix).is_some_and(|rest| rest.starts_with(':'));
    let same_protocol = |l: &&String| l.strip_prefix(protocol).is_some_and(|rest| rest.starts_with('/'));
    // Of the interfaces of an unspecified host, loopback first: the agents run on this machine,
    // and a secure run's certificate names 127.0.0.1 but not the machine's other addresses.
    let loopback = |l: &&String| same_protocol(l) && l.starts_with(&format!("{protocol}/127.0.0.1:"));
    let found = listening.iter().find(same_host).or_else(|| listening.iter().find(loopback));
    found.or_else(|| listening.iter().find(same_protocol)).cloned().with_context(|| {
        format!("the world was asked to listen on {asked} but reports {listening:?}: give --endpoint with a port")
    })
}

#[cfg(test)]
mod tests {
    use super::agent_endpoint;

    #[test]
    fn agents_connect_where_the_world_reports_it_listens_when_it_was_given_port_0() {
        let listening = vec!["tcp/10.0.0.5:41000".to_owned(), "tcp/127.0.0.1:40123".to_owned()];
        assert_eq!(agent_endpoint("tcp/127.0.0.1:0", &listening).unwrap(), "tcp/127.0.0.1:40123");
        assert_eq!(agent_endpoint("tcp/0.0.0.0:0", &listening).unwrap(), "tcp/127.0.0.1:40123", "loopback first");
        assert_eq!(agent_endpoint("tcp/0.0.0.0:0", &listening[..1]).unwrap(), "tcp/10.0.0.5:41000");
        assert_eq!(agent_endpoint("tcp/127.0.0.1:7447", &listening).unwrap(), "tcp/127.0.0.1:7447");
        let err = agent_endpoint("udp/127.0.0.1:0", &listening).unwrap_err().to_string();
        assert!(err.contains("give --endpoint with a port"), "{err}");
    }
}
