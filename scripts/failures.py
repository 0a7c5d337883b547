#!/usr/bin/env python3
"""Lists the failed episodes of bench JSON-lines files, one line each: scenario, seed,
outcome, when the goal was reached (if ever), the focus box's highest lift and its closest
approach to the goal. A first look before tracing one with `singulate episode --trace`.

Usage: python3 scripts/failures.py FILE.jsonl ...
"""
import json
import sys


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    for path in sys.argv[1:]:
        rows = [json.loads(l) for l in open(path) if l.strip()]
        eps = [r for r in rows if not r.get("summary")]
        bad = [r for r in eps if not r["success"]]
        print(f"{path}: {len(bad)} of {len(eps)} failed")
        for r in bad:
            reached = r.get("reached_at_s")
            reached = "never" if reached is None else f"{reached:.1f} s"
            print(f"  scenario {r['scenario']} seed {r['seed']}: {r['outcome']}, reached {reached}, "
                  f"lift {100 * r.get('max_lift_m', 0):.1f} cm, "
                  f"closest {100 * r.get('min_goal_dist_m', float('nan')):.1f} cm "
                  f"of {100 * r.get('start_goal_dist_m', float('nan')):.1f} cm")


if __name__ == "__main__":
    main()
