# The conventional build, for machines that can pull images: compile in the official Rust image,
# run from Debian slim. Not tested on the development machine, which has no registry; the image
# the tests build and run is docker/Dockerfile.offline (docker/build-offline.sh). Both give the
# same entry point, so docker-compose.yml runs either:
#
#   docker build -t uav-swarm:local .
#   docker-compose up --exit-code-from world world

FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p swarm-launch \
    && strip --strip-debug -o /launch target/release/launch

FROM debian:bookworm-slim
COPY --from=build /launch /usr/local/bin/launch
ENTRYPOINT ["/usr/local/bin/launch"]
CMD ["--help"]
