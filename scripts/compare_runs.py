#!/usr/bin/env python3
"""Compares two bench JSON-lines files episode by episode (by scenario and seed): outcome,
reached_at_s, held_s and replans must be identical. Prints one line per difference and a
summary; exits 1 if any episode differs.

Usage: python3 scripts/compare_runs.py results/ladder/rung4_default.jsonl new.jsonl
"""
import json
import sys


def episodes(path):
    out = {}
    for line in open(path):
        r = json.loads(line)
        if not r.get("summary"):
            out[(r["scenario"], r["seed"])] = r
    return out


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    a, b = episodes(sys.argv[1]), episodes(sys.argv[2])
    keys = ("outcome", "reached_at_s", "held_s", "replans")
    diffs = 0
    for k in sorted(set(a) | set(b)):
        if k not in a or k not in b:
            print(f"scenario {k[0]} seed {k[1]}: only in {'the first' if k in a else 'the second'}")
            diffs += 1
            continue
        for f in keys:
            if a[k].get(f) != b[k].get(f):
                print(f"scenario {k[0]} seed {k[1]}: {f} {a[k].get(f)} vs {b[k].get(f)}")
                diffs += 1
    same = len(set(a) & set(b))
    print(f"{same} episodes in both, {diffs} differences in {', '.join(keys)}")
    sys.exit(1 if diffs else 0)


if __name__ == "__main__":
    main()
