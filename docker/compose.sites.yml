# Overlay: the swarm spread over sites (buildings, campuses) whose networks are joined only
# through a chain of zenoh routers. Each site is its own bridge network; a router sits on its
# site's network and on the link to the next site, and no other container is on two networks:
#
#   site A (`swarm`)        link-ab         site B         link-bc        site C
#   world, agent ×A ── router-a ──── router-b ── agent-b ×B ── router-c ── agent-c ×C
#
#   docker-compose -f docker-compose.yml -f docker/compose.sites.yml up --exit-code-from world world
#   docker-compose -f docker-compose.yml -f docker/compose.sites.yml down
#
# Site A is the main file's `swarm` network, so the world stays where it is: it listens there
# as before and connects to router-a. Router B connects to router A, router C to router B;
# those `--connect`s are the only links between sites. Scouting (multicast and gossip) is off
# in every process, so no router learns another's address and none connects around the chain
# (nor could it: a site's network reaches only its own routers). A tick's observations to
# site C and commands back cross router-a, router-b and router-c, both ways.
#
#   SWARM_UAVS_A   agents on site A, behind router A (the main file's `agent` service) [0]
#   SWARM_UAVS_B   agents on site B, behind router B [2]
#   SWARM_UAVS_C   agents on site C, behind router C [3]
#                  The three must add up to the scenario's UAV count (`--scale agent-b=N`
#                  does the same as SWARM_UAVS_B).
#
# With all agents on one site, the tick crosses 1 (A), 2 (B) or 3 (C) routers: that is how
# docker/measure-hops.sh measures the cost of a hop (docs/containers.md).

x-router: &router
  image: ${SWARM_IMAGE:-uav-swarm:local}
  pull_policy: never
  user: ${SWARM_USER:-0:0}
  restart: "no"
  environment:
    RUST_LOG: ${RUST_LOG:-info,zenoh=warn,zenoh_transport=warn}

services:
  world:
    command:
      - world
      - /scenario/scenario.toml
      - --out
      - /out
      - --run
      - ${SWARM_RUN:-compose}
      - --endpoint
      - tcp/0.0.0.0:7447
      - --connect
      - tcp/router-a:7447
      - --lease
      - ${SWARM_LEASE:-2}
    depends_on: [router-a, agent-b, agent-c]

  # Site A's agents: the main file's service, now behind router A.
  agent:
    scale: ${SWARM_UAVS_A:-0}
    command: [agent, --run, "${SWARM_RUN:-compose}", --endpoint, "tcp/router-a:7447", --lease, "${SWARM_LEASE:-2}"]
    depends_on: [router-a]

  router-a:
    <<: *router
    command: [router, --endpoint, "tcp/0.0.0.0:7447"]
    networks: [swarm, link-ab]

  router-b:
    <<: *router
    command: [router, --endpoint, "tcp/0.0.0.0:7447", --connect, "tcp/router-a:7447"]
    networks: [link-ab, site-b, link-bc]
    depends_on: [router-a]

  router-c:
    <<: *router
    command: [router, --endpoint, "tcp/0.0.0.0:7447", --connect, "tcp/router-b:7447"]
    networks: [link-bc, site-c]
    depends_on: [router-b]

  agent-b:
    <<: *router
    scale: ${SWARM_UAVS_B:-2}
    command: [agent, --run, "${SWARM_RUN:-compose}", --endpoint, "tcp/router-b:7447", --lease, "${SWARM_LEASE:-2}"]
    networks: [site-b]
    depends_on: [router-b]

  agent-c:
    <<: *router
    scale: ${SWARM_UAVS_C:-3}
    command: [agent, --run, "${SWARM_RUN:-compose}", --endpoint, "tcp/router-c:7447", --lease, "${SWARM_LEASE:-2}"]
    networks: [site-c]
    depends_on: [router-c]

# Bridge networks of this project alone, like `swarm` (not `internal: true`, for the same
# reason: a name Docker's DNS does not know yet takes 10 s to fail on an internal network).
networks:
  link-ab: {}
  site-b: {}
  link-bc: {}
  site-c: {}
