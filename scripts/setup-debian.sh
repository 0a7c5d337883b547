#!/usr/bin/env bash
# Installs the system packages singulate needs on Debian bookworm.
# protobuf-compiler: `protoc`, which build.rs runs (prost-build) on proto/singulate.proto.
# Used by the README's set-up command, by .ci/run and by docker/Dockerfile.
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
PKGS=(libmujoco-dev libosmesa6-dev protobuf-compiler pkg-config python3 python3-pip openssl)
missing=()
for p in "${PKGS[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
# Python client example dependency (same version as the zenoh crate).
if ! python3 -c 'import zenoh' >/dev/null 2>&1; then
  python3 -m pip install --quiet --break-system-packages eclipse-zenoh==1.10.2 2>/dev/null \
    || python3 -m pip install --quiet eclipse-zenoh==1.10.2
fi
# The test suite reads recordings with the reference MCAP reader and talks to the live
# viewer with a plain WebSocket client (tests/python/).
if ! python3 -c 'import mcap_protobuf, google.protobuf, websockets' >/dev/null 2>&1; then
  python3 -m pip install --quiet --break-system-packages mcap==1.6.0 mcap-protobuf-support==0.6.0 protobuf websockets 2>/dev/null \
    || python3 -m pip install --quiet mcap==1.6.0 mcap-protobuf-support==0.6.0 protobuf websockets
fi
