//! `launch credentials --compose`: the compose file of a secure run in containers, written
//! beside the credentials it mounts. One service per UAV, so that each agent container gets
//! its own UAV id and only its own credential files; the world gets its certificate, key,
//! the login dictionary and the run's authority, and no agent's key.

use std::path::Path;

use anyhow::{Context, Result};
use swarm_common::intent::UavId;
use swarm_common::secure::{self, Manifest};

/// The compose file's name in the credentials folder.
pub const COMPOSE_FILE: &str = "docker-compose.yml";
/// The world's service name, the host agents connect to (and a name of its certificate).
pub const COMPOSE_HOST: &str = "world";
/// Where the credential files are mounted in every container.
const MOUNT: &str = "/secure";
/// The zenoh port the world listens on in its container.
const PORT: u16 = 7447;

/// A YAML double-quoted scalar (JSON's string syntax is YAML's).
fn quoted(s: &str) -> String {
    serde_json::to_string(s).expect("a string serialises")
}

/// Writes `<dir>/docker-compose.yml` for the run of `manifest`, with `scenario` as the default
/// scenario and `./out` of the current folder as the default output folder.
pub fn write(dir: &Path, scenario: &Path, manifest: &Manifest) -> Result<()> {
    let scenario = std::fs::canonicalize(scenario).with_context(|| format!("locating {}", scenario.display()))?;
    let out = std::env::current_dir().context("locating the current folder")?.join("out");
    let text = render(manifest, &scenario.to_string_lossy(), &out.to_string_lossy());
    let path = dir.join(COMPOSE_FILE);
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
}

/// Bind mounts of `files` (in the credentials folder) into [`MOUNT`], read-only, relative to
/// the compose file.
fn mounts(files: &[std::path::PathBuf]) -> String {
    files
        .iter()
        .map(|f| {
            let name = f.file_name().expect("a credentials file").to_string_lossy();
            format!(
                "      - {{ type: bind, source: {}, target: {}, read_only: true }}\n",
                quoted(&format!("./{name}")),
                quoted(&format!("{MOUNT}/{name}"))
            )
        })
        .collect()
}

fn render(manifest: &Manifest, scenario: &str, out: &str) -> String {
    let run = quoted(&manifest.run);
    let here = Path::new(".");
    let agents: Vec<String> = (0..manifest.uavs).map(|k| format!("agent-{k}")).collect();
    let mut text = format!(
        "# A secure run in containers, written by `launch credentials --compose` for run {run}
# ({uavs} UAVs) beside the credentials it mounts. Every process is a container of its own on
# a private network; each is given only its own credential files: the world its certificate,
# key, the login dictionary and the run's authority; agent k its login, certificate and key
# and the authority. The world listens on QUIC only (TLS 1.3 over UDP, quic/0.0.0.0:{PORT});
# agents connect to quic/{COMPOSE_HOST}:{PORT}, a name the world's certificate carries.
#
#   docker-compose -f <this file> up --exit-code-from world world   # the run, into SWARM_OUT
#   docker-compose -f <this file> down
#
# The image is built locally first (docker/build-offline.sh). Settings, as for the project's
# docker-compose.yml (the run id and the UAVs are the credentials'):
#   SWARM_SCENARIO   scenario file [the one the credentials were made from]
#   SWARM_OUT        output folder on the host [./out of the folder `launch credentials` ran in]
#   SWARM_USER       uid:gid the processes run as; it must be able to read these files, which
#                    are their owner's only: \"$(id -u):$(id -g)\" of that owner, or root [0:0]
#   SWARM_IMAGE      image to run [uav-swarm:local]
#   SWARM_LEASE      zenoh lease in seconds [2]
#   RUST_LOG         log filter [info, zenoh at warn]

x-swarm: &swarm
  image: ${{SWARM_IMAGE:-uav-swarm:local}}
  pull_policy: never
  user: ${{SWARM_USER:-0:0}}
  restart: \"no\"
  environment:
    RUST_LOG: ${{RUST_LOG:-info,zenoh=warn,zenoh_transport=warn}}
  networks: [swarm]

services:
  world:
    <<: *swarm
    command: [world, /scenario/scenario.toml, --out, /out, --run, {run}, --endpoint, \"quic/0.0.0.0:{PORT}\",
              --lease, \"${{SWARM_LEASE:-2}}\", --secure, {MOUNT}]
    volumes:
      - {{ type: bind, source: {scenario}, target: /scenario/scenario.toml, read_only: true }}
      - {out}
{world_mounts}    depends_on: [{depends}]
",
        uavs = manifest.uavs,
        scenario = quoted(&format!("${{SWARM_SCENARIO:-{scenario}}}")),
        out = quoted(&format!("${{SWARM_OUT:-{out}}}:/out")),
        world_mounts = mounts(&secure::world_files(here)),
        depends = agents.join(", "),
    );
    for (k, name) in agents.iter().enumerate() {
        text.push_str(&format!(
            "
  {name}:
    <<: *swarm
    command: [agent, --run, {run}, --id, \"{k}\", --endpoint, \"quic/{COMPOSE_HOST}:{PORT}\",
              --lease, \"${{SWARM_LEASE:-2}}\", --secure, {MOUNT}]
    volumes:
{mounts}",
            mounts = mounts(&secure::agent_files(here, k as UavId)),
        ));
    }
    text.push_str(
        "
networks:
  # A bridge network of this run alone; nothing is published on the host.
  swarm: {}
",
    );
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_uav_has_its_own_service_with_only_its_own_files() {
        let manifest = Manifest { run: "demo".into(), uavs: 3, hosts: vec!["world".into()], expires: 0 };
        let text = render(&manifest, "/s/paper.toml", "/o/out");
        // The top-level keys and the services (and the network) under them.
        let top: Vec<&str> = text.lines().filter(|l| l.ends_with(':') && !l.starts_with([' ', '#'])).collect();
        assert_eq!(top, ["services:", "networks:"]);
        let services: Vec<&str> = text
            .lines()
            .filter(|l| l.starts_with("  ") && !l.starts_with("   ") && l.ends_with(':') && !l.contains('#'))
            .collect();
        assert_eq!(services, ["  environment:", "  world:", "  agent-0:", "  agent-1:", "  agent-2:"]);
        let service = |name: &str| -> String {
            let start = text.find(&format!("\n  {name}:\n")).unwrap() + 1;
            let rest = &text[start + name.len() + 4..];
            let end = rest.find("\n  a").or_else(|| rest.find("\nnetworks")).unwrap();
            rest[..end].to_owned()
        };
        let agent1 = service("agent-1");
        assert!(agent1.contains(r#"--id, "1""#) && agent1.contains(r#""quic/world:7447""#), "{agent1}");
        for file in ["agent-1.json5", "agent-1.crt", "agent-1.key", "ca.crt"] {
            assert!(agent1.contains(&format!("source: \"./{file}\", target: \"/secure/{file}\"")), "{file}: {agent1}");
        }
        for other in ["agent-0", "agent-2", "world.key", "dictionary.txt", "access.json"] {
            assert!(!agent1.contains(other), "agent 1 is given {other}: {agent1}");
        }
        let world = service("world");
        for file in ["access.json", "dictionary.txt", "world.crt", "world.key", "ca.crt"] {
            assert!(world.contains(&format!("\"./{file}\"")), "{file}: {world}");
        }
        assert!(!world.contains(".key\", target: \"/secure/agent"), "the world is given no agent's key: {world}");
        assert!(world.contains(r#"--run, "demo""#) && world.contains("depends_on: [agent-0, agent-1, agent-2]"));
        assert!(world.contains(r#"source: "${SWARM_SCENARIO:-/s/paper.toml}""#), "{world}");
        assert!(world.contains(r#"- "${SWARM_OUT:-/o/out}:/out""#), "{world}");
    }
}
