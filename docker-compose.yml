# The paper scenario in containers: one container per process, each with its own address on a
# private network, as if every UAV were its own machine.
#
#   docker/build-offline.sh                                # once: builds the uav-swarm:local image
#   docker-compose up --exit-code-from world world         # runs scenarios/paper.toml into ./out
#   docker-compose down                                    # removes the stopped containers and the network
#
# `world` depends on `agent`, so naming `world` starts the agents first (they retry joining
# until the world answers) and attaches only the world: the command ends when the world does,
# with its exit code (0 success, 1 another status, 2 an error), and an agent container that
# dies mid-run does not stop the stack (the world's failsafe deals with it). Every agent leaves
# by itself when the world ends the run.
#
# Settings (environment variables or an .env file beside this file):
#   SWARM_SCENARIO   scenario file on the host (relative paths: to this folder) [./scenarios/paper.toml]
#   SWARM_UAVS       agent containers, the scenario's UAV count (or `--scale agent=N`) [5]
#   SWARM_OUT        output folder on the host: summary.json, trajectory.csv, the recording
#                    run.mcap, events.csv and scenario.toml [./out]
#   SWARM_USER       uid:gid the processes run as, so the files are yours: "$(id -u):$(id -g)" [0:0]
#   SWARM_RUN        run id that namespaces every zenoh key [compose]
#   SWARM_IMAGE      image to run [uav-swarm:local]
#   SWARM_LEASE      zenoh lease in seconds: a container cut off from the network (or paused)
#                    is dropped after this long and the world's failsafe takes over its UAV [2]
#   RUST_LOG         log filter [info, zenoh at warn]
#
# Zenoh: scouting is off and endpoints are explicit (multicast does not cross Docker networks):
# the world listens on tcp/0.0.0.0:7447 of its container, agents connect to tcp/world:7447
# through Docker's DNS. docker/compose.router.yml adds a zenoh router for agents on other hosts.

x-swarm: &swarm
  image: ${SWARM_IMAGE:-uav-swarm:local}
  # Built locally (docker/build-offline.sh or the top-level Dockerfile), never pulled. Compose
  # v2 honours this; docker-compose 1.29 ignores it and tries to pull a missing image, which
  # fails ("Pulling agent (uav-swarm:local)..."): build the image first.
  pull_policy: never
  user: ${SWARM_USER:-0:0}
  restart: "no"
  environment:
    RUST_LOG: ${RUST_LOG:-info,zenoh=warn,zenoh_transport=warn}
  networks: [swarm]

services:
  world:
    <<: *swarm
    command:
      - world
      - /scenario/scenario.toml
      - --out
      - /out
      - --run
      - ${SWARM_RUN:-compose}
      - --endpoint
      - tcp/0.0.0.0:7447
      - --lease
      - ${SWARM_LEASE:-2}
    volumes:
      - type: bind
        source: ${SWARM_SCENARIO:-./scenarios/paper.toml}
        target: /scenario/scenario.toml
        read_only: true
      - ${SWARM_OUT:-./out}:/out
    depends_on: [agent]

  agent:
    <<: *swarm
    scale: ${SWARM_UAVS:-5}
    command:
      - agent
      - --run
      - ${SWARM_RUN:-compose}
      - --endpoint
      - tcp/world:7447
      - --lease
      - ${SWARM_LEASE:-2}

networks:
  # A bridge network of this project alone; nothing is published on the host. (Not
  # `internal: true`: on an internal network a name Docker's DNS does not know yet, such as
  # `world` before its container exists, takes 10 s to fail instead of 2 ms, which delays
  # the agents' start by seconds.)
  swarm: {}
