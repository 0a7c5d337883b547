#!/usr/bin/env bash
# Installs Debian's Slurm (slurm-wlm: slurmctld, slurmd and the client commands) and munge,
# which the tests with `slurm` in their names need: they start a single-node cluster of their
# own (tests/offline/slurm.rs) from a generated slurm.conf, so nothing is configured or
# started here, and the packages' own services are not left running.
# Called by scripts/setup-debian.sh in its default (development) mode, so .ci/run gets it;
# runnable alone. Idempotent; runs from any working directory.
set -euo pipefail
case "${1:-}" in
  "") ;;
  -h|--help) sed -n '2,7p' "${BASH_SOURCE[0]}"; exit 0 ;;
  *) echo "setup-slurm.sh: no options (got $1)" >&2; exit 2 ;;
esac
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
PKGS=(slurm-wlm munge)
missing=()
for p in "${PKGS[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  $SUDO apt-get update -qq
  # The packages' init scripts would start munged/slurmd/slurmctld with the system config;
  # the tests start their own, so installing must not start any (policy-rc.d exit 101).
  pol=/usr/sbin/policy-rc.d
  made=""
  if [ ! -e "$pol" ]; then
    printf '#!/bin/sh\nexit 101\n' | $SUDO tee "$pol" >/dev/null
    $SUDO chmod +x "$pol"
    made=1
  fi
  trap '[ -n "$made" ] && $SUDO rm -f "$pol"' EXIT
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
