#!/usr/bin/env python3
"""A small singulate client with the eclipse-zenoh Python package (same version as the crate).

Sets a goal, applies a perturbation and prints the state stream. Commands are sent as JSON
(Zenoh encoding application/json), which the daemon reads as the same protobuf message.
To read `state` as JSON too, run the daemon with  --set zenoh.encoding=json

    python3 examples/python/client.py --connect tcp/127.0.0.1:7447 --count 20
"""
import argparse
import json
import sys
import time

import zenoh


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447")
    ap.add_argument("--prefix", default="singulate/sim0")
    ap.add_argument("--count", type=int, default=20, help="state messages to print")
    ap.add_argument("--goal", type=float, nargs=3, default=[0.0, 0.32, 0.95])
    ap.add_argument("--timeout", type=float, default=20.0)
    a = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([a.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    try:
        states = []
        sub = session.declare_subscriber(f"{a.prefix}/state", lambda s: states.append(s))
        deadline = time.time() + a.timeout
        while not states and time.time() < deadline:
            time.sleep(0.05)
        if not states:
            print("no state received: is `singulate run` up?", file=sys.stderr)
            return 1
        goal_id, perturb_id = 1001, 1002
        # One command at a time: the daemon reads its command topics concurrently, so two
        # commands sent at once may be applied in either order; state echoes the last one.
        session.put(f"{a.prefix}/cmd/goal", json.dumps({"id": goal_id, "pos": a.goal}),
                    encoding=zenoh.Encoding.APPLICATION_JSON)
        printed, seen_goal, seen_perturb = 0, False, False
        start = len(states)
        while time.time() < deadline and (printed < a.count or not (seen_goal and seen_perturb)):
            if len(states) <= start + printed:
                time.sleep(0.005)
                continue
            s = states[start + printed]
            printed += 1
            try:
                m = json.loads(s.payload.to_bytes())
            except ValueError:
                print(f"state #{printed}: {len(s.payload.to_bytes())} bytes (protobuf; run the daemon with zenoh.encoding=json to decode here)")
                continue
            cmd = m.get("last_cmd_id", 0)
            if cmd >= goal_id and not seen_goal:
                seen_goal = True
                session.put(f"{a.prefix}/cmd/perturb",
                            json.dumps({"id": perturb_id, "body": "box0", "force": [0.0, 0.0, 2.0],
                                        "duration_s": 0.05}),
                            encoding=zenoh.Encoding.APPLICATION_JSON)
            seen_perturb |= cmd >= perturb_id
            print(json.dumps({"tick": m.get("tick"), "episode_s": round(m.get("episode_s", 0.0), 3),
                              "goal": m.get("goal"), "last_cmd_id": cmd, "plan_age_s": m.get("plan_age_s")}))
        sub.undeclare()
        if not (seen_goal and seen_perturb):
            print("the daemon did not echo both commands in time", file=sys.stderr)
            return 1
        print(json.dumps({"ok": True, "states": printed}))
        return 0
    finally:
        session.close()


if __name__ == "__main__":
    sys.exit(main())
