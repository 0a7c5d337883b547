# syntax=docker/dockerfile:1
# singulate images (Debian bookworm). Build from the repository root:
#   docker build -f docker/Dockerfile -t singulate .                      # the daemon (runtime)
#   docker build -f docker/Dockerfile --target client -t singulate-client .
# or both with docker/compose.yaml. Stages:
#   build    the Rust toolchain, the -dev packages and protoc (scripts/setup-debian.sh)
#   wheel    the Python client package's wheel (clients/python; protoc generates its
#            protobuf module from proto/ here)
#   client   Python, eclipse-zenoh, protobuf and singulate_client, with examples/python
#   runtime  the daemon binary and config, with the shared libraries it links only
#            (scripts/setup-debian.sh --runtime): no -dev, build or test packages

FROM rust:1-bookworm AS build
WORKDIR /src
# The script alone first, so that its layer stays cached while the sources change (it skips
# the client package, which is not copied yet).
COPY scripts/setup-debian.sh scripts/setup-debian.sh
RUN ./scripts/setup-debian.sh && rm -rf /var/lib/apt/lists/*
COPY . .
RUN cargo build --release --bin singulate

FROM debian:bookworm-slim AS wheel
# python3-pip brings Debian's setuptools and wheel, so the build needs no download.
RUN apt-get update -qq \
 && apt-get install -y -qq --no-install-recommends protobuf-compiler python3-pip \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY proto proto
COPY clients/python clients/python
RUN python3 -m pip wheel --no-deps --no-build-isolation -w /wheels ./clients/python

FROM debian:bookworm-slim AS client
RUN apt-get update -qq \
 && apt-get install -y -qq --no-install-recommends python3 python3-pip \
 && rm -rf /var/lib/apt/lists/*
COPY --from=wheel /wheels /wheels
# The wheel's dependencies (eclipse-zenoh==1.10.2, protobuf) come from PyPI.
RUN python3 -m pip install --no-cache-dir --break-system-packages /wheels/*.whl && rm -rf /wheels
COPY examples/python /opt/singulate/examples/python
WORKDIR /opt/singulate
# The daemon's service name in docker/compose.yaml.
CMD ["python3", "examples/python/client.py", "--connect", "tcp/singulate:7447"]

FROM debian:bookworm-slim AS runtime
COPY scripts/setup-debian.sh /opt/singulate/scripts/setup-debian.sh
RUN /opt/singulate/scripts/setup-debian.sh --runtime && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/target/release/singulate /usr/local/bin/singulate
COPY config /opt/singulate/config
WORKDIR /opt/singulate
EXPOSE 7447 8765
# Inside a container the listener must bind the container's interface, not loopback; the
# same for the live view: add `--viewer 0.0.0.0:8765` to watch it in Foxglove or Lichtblick
# (docker/compose.yaml does).
CMD ["singulate", "run", "--listen", "tcp/0.0.0.0:7447"]
