# Overlay: a zenoh router between the world and the agents, published on the host, for agents
# on other hosts (or several runs sharing one zenoh network). The world connects to the router
# and the agents join through it:
#
#   docker-compose -f docker-compose.yml -f docker/compose.router.yml up --exit-code-from world world
#
# Agents elsewhere join the same run through the router's published port, e.g. on host B:
#
#   docker run --rm uav-swarm:local agent --run compose --endpoint tcp/<host A>:7447
#
# with `--scale agent=K` here for the K agents that run on this host, and SWARM_JOIN_TIMEOUT
# (seconds the world waits for every UAV to have an agent) long enough to start the others.
#
#   SWARM_ROUTER_PORT   host port the router is published on [7447]
#   SWARM_JOIN_TIMEOUT  [120]

services:
  router:
    image: ${SWARM_IMAGE:-uav-swarm:local}
    pull_policy: never
    user: ${SWARM_USER:-0:0}
    restart: "no"
    environment:
      RUST_LOG: ${RUST_LOG:-info,zenoh=warn,zenoh_transport=warn}
    command: [router, --endpoint, tcp/0.0.0.0:7447]
    ports:
      - ${SWARM_ROUTER_PORT:-7447}:7447
    networks: [swarm]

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
      - tcp/router:7447
      - --join-timeout
      - ${SWARM_JOIN_TIMEOUT:-120}
    depends_on: [router]

  agent:
    command:
      - agent
      - --run
      - ${SWARM_RUN:-compose}
      - --endpoint
      - tcp/router:7447
      - --join-timeout
      - ${SWARM_JOIN_TIMEOUT:-120}
