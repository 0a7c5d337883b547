#!/usr/bin/env python3
"""Listens to a running daemon's <prefix>/metrics (1 Hz) for a while and prints a summary of
the plant's timing and the planner's rate as one JSON line: missed ticks over the window,
the per-second tick-lateness p99 (median and worst) and max, the mean replan rate.

    singulate run --set zenoh.encoding=json --duration-s 45 &
    python3 scripts/daemon_metrics.py --seconds 42

The first 3 messages (start-up) are left out.
"""
import argparse
import json
import sys
import time

from daemon_link import add_daemon_args, open_session


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_daemon_args(ap)
    ap.add_argument("--seconds", type=float, default=30.0, help="how long to listen")
    a = ap.parse_args()

    session = open_session(a.connect)
    got = []
    try:
        sub = session.declare_subscriber(f"{a.prefix}/metrics", lambda s: got.append(s.payload.to_bytes()))
        time.sleep(a.seconds)
        sub.undeclare()
    finally:
        session.close()
    ms = []
    for b in got:
        try:
            m = json.loads(b)
        except ValueError:
            print("metrics message is not JSON: run the daemon with --set zenoh.encoding=json", file=sys.stderr)
            return 1
        ms.append(json.loads(m["json"]) if "json" in m else m)
    ms = ms[3:]
    if len(ms) < 2:
        print("fewer than 2 metrics messages after start-up: is the daemon running?", file=sys.stderr)
        return 1
    p99 = sorted(m["tick_lateness_p99_s"] for m in ms)
    print(json.dumps({
        "messages": len(ms),
        "missed_ticks": ms[-1]["missed_ticks"] - ms[0]["missed_ticks"],
        "lateness_p99_median_ms": round(p99[len(p99) // 2] * 1e3, 3),
        "lateness_p99_worst_ms": round(p99[-1] * 1e3, 3),
        "lateness_max_ms": round(max(m["tick_lateness_max_s"] for m in ms) * 1e3, 3),
        "replan_hz": round(sum(m["replan_hz"] for m in ms) / len(ms), 2),
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
