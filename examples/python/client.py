#!/usr/bin/env python3
"""A small singulate client with the singulate_client package (clients/python; installed by
scripts/setup-debian.sh, or taken from this checkout's clients/python when not installed).

Sets a goal, applies a perturbation and prints the state stream. It reads the daemon's
default protobuf and, when the daemon runs with --set zenoh.encoding=json, its JSON alike;
commands go out as protobuf, as `singulate client` sends them.

    singulate run &
    python3 examples/python/client.py --connect tcp/127.0.0.1:7447 --count 20

The default goal (scenario 0's side of the layer, a little above and inside the configured
goal) lies within the reach config/default.toml states for scene.goal_pos_m (|y| <= ~0.17
at z ~ 0.95).
"""
import argparse
import json
import sys
import time
from pathlib import Path

try:
    import singulate_client
except ImportError:  # not installed: this checkout's package (its protobuf module is
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "clients" / "python"))
    import singulate_client  # generated with protoc on first import)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447")
    ap.add_argument("--prefix", default="singulate/sim0")
    ap.add_argument("--count", type=int, default=20, help="state messages to print")
    ap.add_argument("--goal", type=float, nargs=3, default=[-0.0705, -0.16, 0.90])
    ap.add_argument("--timeout", type=float, default=20.0)
    a = ap.parse_args()

    with singulate_client.Client(a.connect, a.prefix, timeout=a.timeout) as c:
        states = c.states()
        deadline = time.time() + a.timeout
        if states.next(a.timeout) is None:
            print("no state received: is `singulate run` up?", file=sys.stderr)
            return 1
        goal_id, perturb_id = c.next_id(), c.next_id()
        # One command at a time: the daemon reads its command topics concurrently, so two
        # commands sent at once may be applied in either order; state echoes the last one.
        c.goal(*a.goal, id=goal_id)
        printed, seen_goal, seen_perturb = 0, False, False
        while time.time() < deadline and (printed < a.count or not (seen_goal and seen_perturb)):
            m = states.next(max(0.0, deadline - time.time()))
            if m is None:
                break
            printed += 1
            cmd = m["last_cmd_id"]
            if cmd >= goal_id and not seen_goal:
                seen_goal = True
                c.perturb("box0", force=[0.0, 0.0, 2.0], duration_s=0.05, id=perturb_id)
            seen_perturb |= cmd >= perturb_id
            print(json.dumps({"tick": m["tick"], "episode_s": round(m["episode_s"], 3),
                              "goal": m["goal"], "last_cmd_id": cmd, "plan_age_s": m["plan_age_s"]}))
        states.close()
        if not (seen_goal and seen_perturb):
            print("the daemon did not echo both commands in time", file=sys.stderr)
            return 1
        print(json.dumps({"ok": True, "states": printed}))
        return 0


if __name__ == "__main__":
    sys.exit(main())
