# singulate daemon image (Debian bookworm). Build from the repository root:
#   docker build -f docker/Dockerfile -t singulate .
# The system packages come from the same script the README and CI use.
FROM rust:1-bookworm AS build
WORKDIR /src
COPY scripts/setup-debian.sh scripts/setup-debian.sh
RUN ./scripts/setup-debian.sh
COPY . .
RUN cargo build --release --bin singulate

FROM debian:bookworm-slim
COPY scripts/setup-debian.sh /opt/singulate/scripts/setup-debian.sh
RUN /opt/singulate/scripts/setup-debian.sh && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/target/release/singulate /usr/local/bin/singulate
COPY config /opt/singulate/config
WORKDIR /opt/singulate
EXPOSE 7447 8765
# Inside a container the listener must bind the container's interface, not loopback; the
# same for the live view: add `--viewer 0.0.0.0:8765` to watch it in Foxglove or Lichtblick.
CMD ["singulate", "run", "--listen", "tcp/0.0.0.0:7447"]
