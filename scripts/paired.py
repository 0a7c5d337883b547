#!/usr/bin/env python3
"""Two arms of a study on the same episodes (bench JSON lines, matched by scenario and seed):
each arm's S with its Wilson 95 % interval, S_hold5, S_end and F (focus or other box fell),
then the paired counts on the episodes both hold: gained (the second succeeds where the first
does not), lost, and the two-sided exact sign-test p on the discordant pairs; then the
reach times (reached_at_s) on the episodes both arms reach: each arm's mean, how many the
second reaches sooner, later or at the same time, and the mean of the paired differences with
a 95 % bootstrap interval (4000 resamples, seeded: the same files print the same figures).

With [adapt] rows it also prints the mass estimate's relative error (estimate / true − 1)
once the box had been held 1, 2 and 5 s and at the end: the median and the 90th percentile
of its size, over the episodes held that long.

Several files per arm are joined with commas: A1.jsonl,A2.jsonl B1.jsonl,B2.jsonl.

Usage: python3 scripts/paired.py results/robustness/mismatch_default_s1.jsonl \
           results/adaptation/median_mm_s1.jsonl
"""
import json
import math
import random
import statistics
import sys


def episodes(paths):
    out = {}
    for path in paths.split(","):
        for line in open(path):
            r = json.loads(line)
            if r.get("summary"):
                continue
            key = (r["scenario"], r["seed"])
            if key in out:
                sys.exit(f"{path}: scenario {key[0]} seed {key[1]} twice (one configuration per arm)")
            out[key] = r
    return out


def wilson(k, n, z=1.96):
    if n == 0:
        return (0.0, 100.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (100 * max(c - h, 0.0), 100 * min(c + h, 1.0))


def arm(name, e):
    n = len(e)
    k = sum(r["success"] for r in e.values())
    hold5 = sum(r["success"] and r["longest_hold_s"] >= 5.0 for r in e.values())
    end = sum(r["outcome"] == "success" and r["at_goal_end"] for r in e.values())
    fell = sum(r["outcome"] in ("focus_fell", "other_fell") for r in e.values())
    lo, hi = wilson(k, n)
    pct = lambda c: 100 * c / max(n, 1)
    print(f"{name}: {n} episodes, S {pct(k):.1f} % ({lo:.0f}-{hi:.0f}), "
          f"S_hold5 {pct(hold5):.1f} %, S_end {pct(end):.1f} %, F {pct(fell):.1f} %")
    errors(e)


def quantile(v, q):
    """Nearest rank: the smallest value with at least a share q of the values at or below it."""
    v = sorted(v)
    return v[max(0, math.ceil(q * len(v)) - 1)]


def errors(e):
    rows = [r["adapt"] for r in e.values() if r.get("adapt")]
    if not rows:
        return
    marks = [("held 1 s", 0), ("held 2 s", 1), ("held 5 s", 2)]
    out = []
    for label, i in marks + [("end", None)]:
        errs = []
        for a in rows:
            m = a["mass_kg"] if i is None else (a.get("held_kg") or [None] * 3)[i]
            if m is not None:
                errs.append(m / a["true_kg"] - 1)
        if errs:
            med = statistics.median(errs)
            p90 = quantile([abs(x) for x in errs], 0.9)
            out.append(f"{label}: median {100 * med:+.0f} %, |error| p90 {100 * p90:.0f} % (n {len(errs)})")
    print("  mass estimate: " + "; ".join(out))


def sign_p(g, l):
    n = g + l
    if n == 0:
        return 1.0
    k = min(g, l)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n
    return min(1.0, 2 * tail)


def reach(a, b, both):
    keys = [k for k in both if a[k]["reached_at_s"] is not None and b[k]["reached_at_s"] is not None]
    if not keys:
        return
    d = [b[k]["reached_at_s"] - a[k]["reached_at_s"] for k in keys]
    mean = lambda v: sum(v) / len(v)
    rng = random.Random(0)
    boot = sorted(mean(rng.choices(d, k=len(d))) for _ in range(4000))
    sooner, later = sum(x < -1e-9 for x in d), sum(x > 1e-9 for x in d)
    print(f"reach times on the {len(keys)} both reach: AR {mean([a[k]['reached_at_s'] for k in keys]):.2f} "
          f"against {mean([b[k]['reached_at_s'] for k in keys]):.2f} s; sooner {sooner}, later {later}, "
          f"the same {len(d) - sooner - later}; paired difference {mean(d):+.2f} s "
          f"(95 % bootstrap {boot[100]:+.2f} to {boot[3899]:+.2f})")


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    a, b = episodes(sys.argv[1]), episodes(sys.argv[2])
    both = sorted(set(a) & set(b))
    arm(sys.argv[1], {k: a[k] for k in both})
    arm(sys.argv[2], {k: b[k] for k in both})
    g = sum(b[k]["success"] and not a[k]["success"] for k in both)
    l = sum(a[k]["success"] and not b[k]["success"] for k in both)
    print(f"paired on {len(both)}: gained {g}, lost {l}, sign-test p {sign_p(g, l):.3f}")
    reach(a, b, both)
    only = len(set(a) ^ set(b))
    if only:
        print(f"({only} episodes in one file only, left out)")


if __name__ == "__main__":
    main()
