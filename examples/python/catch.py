#!/usr/bin/env python3
"""The whole-arm catch (the paper's section IV, Fig. 1 bottom), scripted over Zenoh.

For each release: reset the daemon to the scenario, put the focus box at a pose above the
arms and hold it there (a pose reset every 20 ms) while the planner brings the pads under
it, then release it. A release succeeds when the box reaches the goal within `--window`
seconds of the release without any box falling, and is then held there: at the goal for
`--hold-goal` seconds without a break (or at the goal when the window ends). Falls are the
daemon's own verdict (its `episode` message); --tolerance should match episode.goal_tolerance_m.

Run the daemon with an episode long enough for hold + window, e.g.

    singulate run --set episode.duration_s=40 &
    python3 examples/python/catch.py --releases 20 --allow-arm-contact true

It talks to the daemon through the singulate_client package (clients/python), which reads
its default protobuf and, under zenoh.encoding=json, its JSON alike.

With `singulate run --timing modeled` the daemon runs on virtual time (lock-step, the
planner's compute time modeled as in benches), so the figures do not depend on the load of
the machine; every time in the script is simulated time.

Each release prints one JSON line; the last line is the summary. Heights and offsets are
drawn from --seed, so two runs release at the same poses.
"""
import argparse
import json
import math
import random
import sys
import time
from pathlib import Path

try:
    import singulate_client
except ImportError:  # not installed: this checkout's package
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "clients" / "python"))
    import singulate_client


def parse_bool(s):
    if s.lower() in ("true", "1", "yes"):
        return True
    if s.lower() in ("false", "0", "no"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {s!r}")


class Daemon:
    """The newest state and every episode result, from a singulate_client.Client."""

    def __init__(self, client, timeout):
        self.c, self.timeout = client, timeout
        self.state = None
        self.episodes = []
        self.sub = client.subscribe("state", self._on_state)
        self.esub = client.subscribe("episode", self.episodes.append)

    def _on_state(self, st):
        self.state = st

    def wait(self, cond, what):
        deadline = time.time() + self.timeout
        while time.time() < deadline:
            st = self.state
            if st is not None and cond(st):
                return st
            time.sleep(0.002)
        raise SystemExit(f"catch: timed out waiting for {what}")


def focus(st):
    return st["boxes"][st["scenario"]]["pos"]


def release(d, a, k, rng):
    """One release; returns its result object."""
    rid = d.c.reset(scenario=a.scenario)
    st = d.wait(lambda s: s.get("last_cmd_id", 0) >= rid and s["episode_s"] < 1.0, "the reset")
    g = st["goal"]
    h = rng.uniform(*a.height)
    dx, dy = rng.uniform(-a.offset, a.offset), rng.uniform(-a.offset, a.offset)
    pos = [g[0] + dx, g[1] + dy, g[2] + h]
    body = f"box{a.scenario}"
    seen_episodes = len(d.episodes)  # an episode that ends from here on is this release's
    # Held for --hold-s of simulated time (a pose reset every 20 ms of wall time), so that a
    # lock-step daemon (`run --timing modeled`) holds it as long as a realtime one.
    t_end = st["episode_s"] + a.hold_s
    while (d.state or st)["episode_s"] < t_end:
        pid = d.c.perturb(body, pos=pos, quat=[1, 0, 0, 0], linvel=[0, 0, 0], angvel=[0, 0, 0])
        time.sleep(0.02)
    st = d.wait(lambda s: s.get("last_cmd_id", 0) >= pid, "the last hold")
    t0, goal, last = st["episode_s"], st["goal"], st
    held = focus(st)  # where the box is measured at the release, not where it was put
    reached, streak, held_long, verdict = None, 0.0, False, None
    lowest = math.inf  # the lowest the box is measured after the release
    while True:
        st = d.wait(lambda s: s["episode_s"] != last["episode_s"] or s.get("outcome"), "a new state")
        if st.get("outcome") or st["episode_s"] < last["episode_s"] or len(d.episodes) > seen_episodes:
            # The daemon's episode ended (a fall, or an episode shorter than hold + window):
            # its own verdict decides, judged on the last state of that episode.
            deadline = time.time() + 5.0
            while len(d.episodes) == seen_episodes and time.time() < deadline:
                time.sleep(0.01)
            verdict = d.episodes[-1] if len(d.episodes) > seen_episodes else {"outcome": st.get("outcome")}
            break
        t, p = st["episode_s"], focus(st)
        lowest = min(lowest, p[2])
        if math.dist(p, goal) <= a.tolerance:
            reached = t - t0 if reached is None else reached
            streak += t - last["episode_s"]
        else:
            streak = 0.0
        last = st
        if streak >= a.hold_goal:
            held_long = True
            break
        if t - t0 >= a.window:
            break
    outcome = verdict.get("outcome") if verdict else None
    fell = outcome in ("focus_fell", "other_fell")
    at_end = not fell and math.dist(focus(last), goal) <= a.tolerance
    ok = reached is not None and not fell and (held_long or at_end)
    return {"release": k, "pos": [round(v, 4) for v in pos], "success": ok, "reached_s": reached,
            "fell": fell, "held_streak_s": round(streak, 3), "held_z": round(held[2], 4),
            "lowest_z": round(lowest, 4) if lowest < math.inf else None,
            "watched_s": round(last["episode_s"] - t0, 3), "episode_ended": verdict is not None,
            "daemon_outcome": outcome}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--connect", default="tcp/127.0.0.1:7447")
    ap.add_argument("--prefix", default="singulate/sim0")
    ap.add_argument("--scenario", type=int, default=0)
    ap.add_argument("--releases", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--height", type=float, nargs=2, default=[0.12, 0.25],
                    help="release height above the goal, drawn from [lo, hi] (m)")
    ap.add_argument("--offset", type=float, default=0.05,
                    help="release offset from above the goal in x and y, drawn from [-o, o] (m)")
    ap.add_argument("--hold-s", type=float, default=3.0, help="simulated seconds the box is held before its release")
    ap.add_argument("--window", type=float, default=30.0, help="seconds after the release to reach the goal")
    ap.add_argument("--hold-goal", type=float, default=5.0, help="unbroken seconds at the goal that end a success early")
    ap.add_argument("--tolerance", type=float, default=0.05, help="goal tolerance (m), as episode.goal_tolerance_m")
    ap.add_argument("--allow-arm-contact", type=parse_bool, default=None,
                    help="set cost.careful_allow_arm_focus_contact live before the releases")
    ap.add_argument("--timeout", type=float, default=20.0, help="seconds to wait for any one answer")
    a = ap.parse_args()
    if a.releases < 1 or a.hold_s < 0 or a.window <= 0 or a.height[0] > a.height[1]:
        ap.error("need --releases >= 1, --hold-s >= 0, --window > 0 and --height LO <= HI")

    with singulate_client.Client(a.connect, a.prefix, timeout=a.timeout) as client:
        d = Daemon(client, a.timeout)
        d.wait(lambda s: True, "a state (is `singulate run` up?)")
        if a.allow_arm_contact is not None:
            flag = "true" if a.allow_arm_contact else "false"
            try:
                answer = client.params_set(f"cost.careful_allow_arm_focus_contact={flag}")
            except singulate_client.DaemonError as e:
                raise SystemExit(f"catch: params: {e}")
            if not answer.get("ok"):
                raise SystemExit(f"catch: the daemon refused the setting: {answer.get('reason')}")
            # It stays set after the script: the daemon's live configuration is the daemon's.
            print(f"catch: cost.careful_allow_arm_focus_contact = {flag}: {json.dumps(answer)}", file=sys.stderr)
        rng = random.Random(a.seed)
        results = []
        for k in range(a.releases):
            r = release(d, a, k, rng)
            results.append(r)
            print(json.dumps(r), flush=True)
        wins = [r for r in results if r["success"]]
        reach = [r["reached_s"] for r in wins]
        print(json.dumps({"summary": True, "releases": len(results), "successes": len(wins),
                          "S": 100.0 * len(wins) / len(results),
                          "fell": sum(r["fell"] for r in results),
                          "AR_s": sum(reach) / len(reach) if reach else None,
                          "allow_arm_contact": a.allow_arm_contact, "seed": a.seed}))
        return 0


if __name__ == "__main__":
    sys.exit(main())
