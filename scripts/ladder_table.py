#!/usr/bin/env python3
"""Prints the ladder's markdown table from bench JSON-lines files, one row per file, in the
order given: NAME=FILE ... (the summary line of each file; S with its 95 % Wilson interval,
S_hold5, S_end, AH, AR, F1, F2, T and replan Hz).

Usage: python3 scripts/ladder_table.py "rung 0: paper=results/ladder/rung0_paper.jsonl" ...
"""
import json
import sys


def summary(path):
    rows = [json.loads(l) for l in open(path) if l.strip()]
    sums = [r for r in rows if r.get("summary")]
    if len(sums) != 1:
        sys.exit(f"{path}: expected one summary line, found {len(sums)}")
    return sums[0]


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    print("| configuration | episodes | S (%) | S 95 % CI | S_hold5 (%) | S_end (%) | AH (s) "
          "| AR (s) | F1 (%) | F2 (%) | T (%) | replan Hz |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for arg in sys.argv[1:]:
        name, path = arg.rsplit("=", 1)
        s = summary(path)
        lo, hi = s["S_ci95"]
        ar = "inf" if s["AR"] is None else f"{s['AR']:.1f}"
        print(f"| {name} | {s['episodes']} | {s['S']:.0f} | {lo:.0f}–{hi:.0f} | {s['S_hold5']:.0f} "
              f"| {s['S_end']:.0f} | {s['AH']:.1f} | {ar} | {s['F1']:.0f} | {s['F2']:.0f} "
              f"| {s['T']:.0f} | {s['replan_hz']:.1f} |")


if __name__ == "__main__":
    main()
