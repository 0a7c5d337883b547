#!/usr/bin/env bash
# Installs what singulate needs on Debian bookworm.
#   scripts/setup-debian.sh            building and testing: the -dev packages, protoc, the
#                                      Python packages of the tests, the Python client
#                                      package (clients/python, when the checkout has it),
#                                      and Slurm and munge for the `slurm` tests
#                                      (scripts/setup-slurm.sh)
#   scripts/setup-debian.sh --runtime  running the daemon binary only: the shared libraries
#                                      it links (MuJoCo 2.2.2, OSMesa), nothing else
# protobuf-compiler: `protoc`, which build.rs runs (prost-build) on proto/singulate.proto and
# clients/python/setup.py runs (--python_out) to generate the client's protobuf module.
# Used by the README's set-up command, by .ci/run and by docker/Dockerfile. Idempotent; runs
# from any working directory.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
MODE=dev
case "${1:-}" in
  "") ;;
  --runtime) MODE=runtime ;;
  -h|--help) sed -n '2,13p' "${BASH_SOURCE[0]}"; exit 0 ;;
  *) echo "setup-debian.sh: unknown option $1 (--runtime, or none)" >&2; exit 2 ;;
esac
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
if [ "$MODE" = runtime ]; then
  # What `ldd singulate` needs beyond libc: libmujoco.so.2.2.2 and libOSMesa.so.8.
  PKGS=(libmujoco2.2.2 libosmesa6)
else
  PKGS=(libmujoco-dev libosmesa6-dev protobuf-compiler pkg-config python3 python3-pip openssl)
fi
missing=()
for p in "${PKGS[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
if [ "$MODE" = runtime ]; then
  exit 0
fi
# The tests with `slurm` in their names start a single-node cluster from these packages.
# Skipped where the script is not there (docker/Dockerfile's build stage copies this script
# alone, and builds without testing).
if [ -f "$ROOT/scripts/setup-slurm.sh" ]; then
  "$ROOT/scripts/setup-slurm.sh"
fi
# pip into the system Python (Debian marks it externally managed), else plainly.
pip_install() {
  python3 -m pip install --quiet --break-system-packages "$@" 2>/dev/null \
    || python3 -m pip install --quiet "$@"
}
# Python client dependency (same version as the zenoh crate).
if ! python3 -c 'import zenoh' >/dev/null 2>&1; then
  pip_install eclipse-zenoh==1.10.2
fi
# The test suite reads recordings with the reference MCAP reader and talks to the live
# viewer with a plain WebSocket client (tests/python/).
if ! python3 -c 'import mcap_protobuf, google.protobuf, websockets' >/dev/null 2>&1; then
  pip_install mcap==1.6.0 mcap-protobuf-support==0.6.0 protobuf websockets
fi
# The Python client package, singulate_client (clients/python; its protobuf module is
# generated from proto/ by protoc as it is built). Installed when the installed one was
# built from other sources (its digest of proto/ and clients/python differs), so a checkout
# that changed either gets the new one. Built with Debian's setuptools and wheel first
# (no download), else in pip's isolated build environment.
PKG="$ROOT/clients/python"
if [ -f "$PKG/setup.py" ]; then
  want="$(python3 "$PKG/setup.py" --source-digest)"
  have="$(cd / && python3 -c 'from singulate_client._build_info import SOURCE_SHA256; print(SOURCE_SHA256)' 2>/dev/null || true)"
  if [ "$want" != "$have" ]; then
    pip_install --no-build-isolation "$PKG" 2>/dev/null || pip_install "$PKG"
    rm -rf "$PKG/build" "$PKG"/*.egg-info
  fi
fi
