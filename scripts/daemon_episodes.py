#!/usr/bin/env python3
"""Collects the episodes a running daemon publishes on <prefix>/episode and prints each as
one JSON line, then a summary (S, AR, AH, F1, F2, T) -- how realtime (or lock-step daemon)
episodes are measured:

    singulate run --set zenoh.encoding=json &
    python3 scripts/daemon_episodes.py --count 4 > realtime.jsonl

The daemon runs scenarios in turn (episode.auto_reset); the first episode may be partial if
the script starts late, so start it right after the daemon.
"""
import argparse
import json
import sys
import time

from daemon_link import add_daemon_args, open_session


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_daemon_args(ap)
    ap.add_argument("--count", type=int, default=4, help="episodes to collect")
    ap.add_argument("--timeout", type=float, default=600.0, help="give up after this many seconds")
    a = ap.parse_args()

    session = open_session(a.connect)
    got = []
    try:
        sub = session.declare_subscriber(f"{a.prefix}/episode", lambda s: got.append(s))
        deadline = time.time() + a.timeout
        done = 0
        results = []
        while done < a.count and time.time() < deadline:
            if len(got) <= done:
                time.sleep(0.1)
                continue
            s = got[done]
            done += 1
            try:
                m = json.loads(s.payload.to_bytes())
            except ValueError:
                print("episode message is not JSON: run the daemon with --set zenoh.encoding=json", file=sys.stderr)
                return 1
            r = json.loads(m["json"])
            results.append(r)
            print(json.dumps(r), flush=True)
            print(f"episode {done}/{a.count}: scenario {r['scenario']} {r['outcome']}", file=sys.stderr)
        sub.undeclare()
    finally:
        session.close()
    if not results:
        print("no episode received", file=sys.stderr)
        return 1
    n = len(results)
    pct = lambda k: 100.0 * sum(1 for r in results if r["outcome"] == k) / n
    succ = [r for r in results if r["success"]]
    mean = lambda v: sum(v) / len(v) if v else None
    # As the contract's bench summary: AH 0 and AR null (the paper's inf) without successes.
    print(json.dumps({
        "episodes": n,
        "S": pct("success"),
        "AR": mean([r["reached_at_s"] for r in succ]),
        "AH": mean([r["held_s"] for r in succ]) or 0.0,
        "F1": pct("focus_fell"),
        "F2": pct("other_fell"),
        "T": pct("timeout"),
        "replan_hz": mean([r["replan_hz"] for r in results]),
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
