#!/bin/bash
# Starts `singulate run` N times, sends SIGINT at a random moment 2-3 s in, and counts the
# daemons that did not exit within 5 s. Usage: scripts/sigint_soak.sh [BIN] [N] [PORT]
# (defaults: target/release/singulate, 20, 17999). Run it beside a CPU load to widen the race.
set -u
BIN=${1:-target/release/singulate}; N=${2:-20}; PORT=${3:-17999}; lost=0
for i in $(seq 1 "$N"); do
  "$BIN" run --listen "tcp/127.0.0.1:$PORT" --set zenoh.state_rate_hz=500 \
    --set 'zenoh.config="/nonexistent"' -q --duration-s 60 >/dev/null 2>&1 &
  pid=$!
  sleep "$(python3 -c 'import random; print(2 + random.random())')"
  kill -INT "$pid"
  stopped=0
  for _ in $(seq 1 50); do
    sleep 0.1
    if ! kill -0 "$pid" 2>/dev/null; then stopped=1; break; fi
  done
  if [ "$stopped" = 0 ]; then lost=$((lost + 1)); kill -9 "$pid"; fi
  wait "$pid" 2>/dev/null
done
echo "$BIN: $lost of $N did not stop on SIGINT within 5 s"
[ "$lost" = 0 ]
